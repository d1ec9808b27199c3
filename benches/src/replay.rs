//! Whole catches on the fixture, driven in closed loop and recorded for replay.
//!
//! [`closed_loop`] runs one catch of the fixture's 27 cm drop (a 0.5 kg ball) with the ball's
//! true flight as the object information while the catcher is in flight (a perfect tracker, as
//! in `tests/tests/catcher_closed_loop.rs`); `step-wcet` times it. [`record`] keeps every
//! tick's input of the nominal catch (`PlantConfig::default()`), and [`replay`] feeds a
//! recording back tick by tick through one non-inlined function, [`counted_step`], so that an
//! instruction counter can be scoped to it: on the host under Valgrind, on the emulated
//! Cortex-M7 (`benches/mcu`) by QEMU's virtual clock.

use softcatch_core::catcher::{
    Catcher, CatcherConfig, Method, ObjectObservation, Phase, Status, TickInput, TickOutput,
};
use softcatch_core::plan::Plan;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_fixtures::{Observation, Plant, PlantConfig, RunStatus};
use softcatch_replay::{CatchView, FormatError};

/// Simulated length of one catch, ticks of 1 ms: flight (≈ 0.24 s), impact and a hold.
pub const RUN_TICKS: usize = 1500;
/// Ticks the arm waits at rest before the release when primed: 50 ms.
pub const PRIME_TICKS: usize = 50;

/// The methods, with the names the harnesses print.
pub const METHODS: [(Method, &str); 3] = [
    (Method::FpIc, "fp-ic"),
    (Method::VmIc, "vm-ic"),
    (Method::VmVic, "vm-vic"),
];

/// The phases, with the names the harnesses print.
pub const PHASES: [(Phase, &str); 5] = [
    (Phase::Idle, "idle"),
    (Phase::PreCatch, "precatch"),
    (Phase::PostCatch, "postcatch"),
    (Phase::Hold, "hold"),
    (Phase::Fault, "fault"),
];

/// The method named `name` (`fp-ic`, `vm-ic`, `vm-vic`).
pub fn method_named(name: &str) -> Option<Method> {
    METHODS.iter().find(|(_, n)| *n == name).map(|(m, _)| *m)
}

/// The printed name of `method`.
pub fn method_name(method: Method) -> &'static str {
    METHODS
        .iter()
        .find(|(m, _)| *m == method)
        .map_or("?", |(_, n)| n)
}

/// The position of `phase` in [`PHASES`].
pub fn phase_index(phase: Phase) -> usize {
    PHASES.iter().position(|(p, _)| *p == phase).unwrap_or(0)
}

/// How a catch is run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Setup {
    /// The method.
    pub method: Method,
    /// The planner step, s (`None`: the default).
    pub planner_dt: Option<f64>,
    /// The planner's work budget (`None`: the default).
    pub work_budget: Option<u32>,
    /// The arm waits [`PRIME_TICKS`] at rest before the release, with the nominal release
    /// point announced ([`CatcherConfig::expected_release`]).
    pub prime: bool,
    /// The arm waits [`PRIME_TICKS`] at rest before the release with nothing announced (on a
    /// real arm Idle lasts until the release); implied by `prime`.
    pub wait: bool,
    /// [`CatcherConfig::warm_up`].
    pub warm_up: bool,
}

impl Setup {
    /// The catcher's configuration for the plant `plant`.
    pub fn config(&self, plant: &PlantConfig) -> CatcherConfig {
        let mut config = CatcherConfig {
            method: self.method,
            contact: plant.tool.contact_config(),
            ..CatcherConfig::default()
        };
        if let Some(dt) = self.planner_dt {
            config.planner.dt = dt;
        }
        if let Some(b) = self.work_budget {
            config.planner.work_budget = b;
        }
        config.warm_up = self.warm_up;
        if self.prime {
            // The dropper's announced point: the nominal release, not this plant's.
            config.expected_release = Some(PlantConfig::default().ball0.position.into());
        }
        config
    }
}

/// The value of a `--work-budget` argument: a planner work budget the core accepts
/// ([`softcatch_core::plan::PlannerConfig::work_budget`]).
pub fn work_budget_arg(value: Option<&String>) -> Result<u32, String> {
    let budget = value
        .and_then(|v| v.parse::<u32>().ok())
        .ok_or("--work-budget needs a whole number of iteration equivalents, e.g. 12")?;
    let mut config = CatcherConfig::default();
    config.planner.work_budget = budget;
    config
        .validate()
        .map_err(|e| format!("--work-budget {budget}: {e}"))?;
    Ok(budget)
}

/// The shipped post-catch model, for the methods that need one.
pub fn model_for(method: Method) -> Option<softcatch_host::sim::Model> {
    (method != Method::FpIc)
        .then(|| softcatch_host::sim::load_model(None).expect("the shipped post-catch model loads"))
}

/// The tick input from an observation; the ball's true state as object information while the
/// catcher is in flight.
pub fn input(obs: &Observation, in_flight: bool) -> TickInput {
    let mut i = TickInput {
        robot: obs.robot,
        wrench: obs.wrench,
        wrench_time: obs.robot.time,
        ..TickInput::default()
    };
    if in_flight {
        i.object = Ballistic::new(obs.truth.ball.position, obs.truth.ball.velocity, GRAVITY)
            .ok()
            .map(|ballistic| ObjectObservation {
                ballistic,
                time: obs.robot.time,
            });
    }
    i
}

/// Runs one catch on `plant` for up to [`RUN_TICKS`] after the release (and the
/// [`PRIME_TICKS`] before it when primed or waiting). `step(k, catcher, input, output)` must step the
/// catcher once on tick `k`'s input (the caller times or records it). Returns the final plant
/// status.
pub fn closed_loop(
    setup: &Setup,
    plant: PlantConfig,
    mut step: impl FnMut(usize, &mut Catcher, &TickInput, &mut TickOutput),
) -> RunStatus {
    let mut sim = Plant::new(plant).expect("valid plant configuration");
    let config = setup.config(&plant);
    let mut catcher = Box::new(
        Catcher::new(config, model_for(setup.method)).expect("valid catcher configuration"),
    );
    let mut out = TickOutput::default();
    let mut obs = *sim.observation();
    // Primed or waiting, the arm first waits at rest (the clock running, no object
    // information) and the catch's clock is shifted by the wait.
    let wait_ticks = if setup.prime || setup.wait {
        PRIME_TICKS
    } else {
        0
    };
    let wait = wait_ticks as f64 * 1e-3;
    for k in 0..wait_ticks {
        let mut tick = input(&obs, false);
        tick.robot.time = k as f64 * 1e-3;
        tick.wrench_time = tick.robot.time;
        step(k, &mut catcher, &tick, &mut out);
    }
    for k in 0..RUN_TICKS {
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let mut tick = input(&obs, in_flight);
        tick.robot.time += wait;
        tick.wrench_time += wait;
        if let Some(o) = &mut tick.object {
            o.time += wait;
        }
        step(wait_ticks + k, &mut catcher, &tick, &mut out);
        obs = *sim.step(Some(&out.torque));
        if obs.status != RunStatus::Running {
            break;
        }
    }
    obs.status
}

/// One recorded catch: the setup, the plant's contact configuration and every tick's input.
#[derive(Debug, Clone)]
pub struct Recorded {
    /// How it was run.
    pub setup: Setup,
    /// The catcher's configuration it ran with.
    pub config: CatcherConfig,
    /// Every tick's input, in order.
    pub inputs: Vec<TickInput>,
    /// Every tick's output, as the closed loop computed it.
    pub outputs: Vec<TickOutput>,
}

/// Records the nominal catch (`PlantConfig::default()`) of `setup`.
pub fn record(setup: &Setup) -> Recorded {
    let plant = PlantConfig::default();
    let (mut inputs, mut outputs) = (Vec::new(), Vec::new());
    closed_loop(setup, plant, |_, catcher, tick, out| {
        catcher.step(tick, out);
        inputs.push(*tick);
        outputs.push(*out);
    });
    Recorded {
        setup: *setup,
        config: setup.config(&plant),
        inputs,
        outputs,
    }
}

/// The shipped model file, as the recording stores it.
pub fn shipped_model_file() -> softcatch_model::ModelFile {
    softcatch_model::ModelFile::from_json(softcatch_host::sim::SHIPPED_MODEL)
        .expect("the shipped model file parses")
}

/// The recording of `catches`; the model is included if any of them needs it.
pub fn encode(catches: &[Recorded]) -> Vec<u8> {
    let model = catches
        .iter()
        .any(|c| c.setup.method != Method::FpIc)
        .then(shipped_model_file);
    let views: Vec<softcatch_replay::Catch<'_>> = catches
        .iter()
        .map(|c| softcatch_replay::Catch {
            method: c.setup.method,
            contact: c.config.contact,
            planner_dt: c.setup.planner_dt,
            work_budget: c.setup.work_budget,
            expected_release: c.config.expected_release,
            ticks: &c.inputs,
        })
        .collect();
    softcatch_replay::write(model.as_ref(), &views)
}

/// One step, never inlined: the call an instruction counter is scoped to.
#[inline(never)]
pub fn counted_step(catcher: &mut Catcher, input: &TickInput, out: &mut TickOutput) -> Status {
    catcher.step(input, out)
}

/// [`counted_step`] inside a frame of its own, never inlined, so that callgrind can collect
/// inside this frame only and still dump as the inner call returns (see
/// [`crate::instructions`]).
#[inline(never)]
pub fn collected_step(catcher: &mut Catcher, input: &TickInput, out: &mut TickOutput) -> Status {
    counted_step(catcher, input, out)
}

/// What one replayed tick did: enough to name the cause of its cost.
#[derive(Debug, Clone, Copy)]
pub struct TickTrace {
    /// The phase when the tick began.
    pub phase_before: Phase,
    /// The output.
    pub output: TickOutput,
    /// The status.
    pub status: Status,
    /// The number of the plan this tick solved (1 = the first), if it planned.
    pub plan: Option<u32>,
    /// The planner's last plan after the tick.
    pub last_plan: Plan,
}

impl TickTrace {
    /// One line on what the tick did: the phase, and the plan it solved if any with the axis
    /// that worked most (its polish rounds and ADMM iterations).
    pub fn describe(&self) -> String {
        let phase = PHASES[phase_index(self.phase_before)].1;
        let Some(n) = self.plan else {
            return format!("{phase}, no plan");
        };
        let p = &self.last_plan;
        let (axis, info) = p
            .axes
            .iter()
            .enumerate()
            .max_by_key(|(_, a)| a.work)
            .expect("six axes");
        let rounds: u32 = p.axes.iter().map(|a| a.polish_attempts).sum();
        format!(
            "{phase}, plan #{n} ({:?}, horizon {}): {} polish rounds in all; most work on {} \
             ({} polish rounds, {} ADMM iterations)",
            p.status,
            p.horizon,
            rounds,
            crate::AXIS_NAMES[axis],
            info.polish_attempts,
            info.iterations
        )
    }
}

/// Replays `catch` of a recording through [`counted_step`], with `model` as the recording
/// builds it.
pub fn replay(
    catch: &CatchView<'_>,
    model: Option<softcatch_host::sim::Model>,
) -> Result<Vec<TickTrace>, FormatError> {
    let mut catcher =
        Box::new(Catcher::new(catch.config(), model).expect("the recorded configuration is valid"));
    let mut out = TickOutput::default();
    let mut traces = Vec::with_capacity(catch.len());
    for k in 0..catch.len() {
        let input = catch.tick(k).expect("within the recording")?;
        let (phase_before, plans) = (catcher.phase(), catcher.plans());
        let status = collected_step(&mut catcher, &input, &mut out);
        traces.push(TickTrace {
            phase_before,
            output: out,
            status,
            plan: (catcher.plans() != plans).then(|| catcher.plans()),
            last_plan: *catcher.last_plan(),
        });
    }
    Ok(traces)
}
