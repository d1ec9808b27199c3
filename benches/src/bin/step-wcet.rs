//! Wall time of one `Catcher::step` call in closed loop on the fixture, per method and per
//! phase: full simulated catches of the 27 cm drop of a 0.5 kg ball (`PlantConfig::default()`,
//! the sensor seed and the ball's start varied by up to ±1 cm across repetitions), repeated
//! until each method has at least 10⁵ timed calls. Each call is timed with `Instant` and filed
//! under the phase the catcher was in when the tick began; the plant's step and the building of
//! the tick input stay outside the timed region. One whole catch per method runs first, untimed,
//! as a warm-up (caches, branch predictors, page faults of the planner's working memory).
//!
//! Prints per method and phase: ticks, median, p99, p99.9 and worst µs and the worst as a share
//! of the ~300 µs budget of a Franka control callback, with the number of calls over 1 ms (on a
//! shared machine, preemptions rather than the code); the worst tick median: for each tick
//! index of a catch the median over the catches, the largest over the tick indices (the
//! costliest tick of a catch, e.g. the cold first plan, with a preemption of one catch's tick
//! voted out); and `size_of::<Catcher>()`. With `--json` it prints one JSON object instead:
//! `{"fp-ic":{"idle":{"median_us":..,"p99_us":..,"p999_us":..,"max_us":..,
//! "worst_tick_median_us":..,"worst_tick_index":..,"ticks":..},..},.., "catcher_bytes":..}` (phase keys `idle`,
//! `precatch`, `postcatch`, `hold`, `fault`; a phase that was never timed is left out).
//!
//! The worst case on a shared, non-real-time machine is the scheduler's as much as the code's:
//! run it pinned to one core, e.g.
//! `taskset -c 0 cargo run --release -p softcatch-benches --bin step-wcet [--json] [--planner-dt S]`
//! (`--planner-dt` overrides the catcher's planner step, s; the JSON then says `planner_dt_s`).
//! `--prime`: the arm waits 50 ms at rest before each release with the nominal release point
//! announced (`CatcherConfig::expected_release`), so the catcher plans the catch in Idle; those
//! Idle ticks are timed too (the JSON says `primed`).

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::Vector3;
use softcatch_benches::Summary;
use softcatch_core::catcher::{
    Catcher, CatcherConfig, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_core::contact::ContactConfig;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_fixtures::{Observation, Plant, PlantConfig, RunStatus};

/// Timed calls per method, at least.
const MIN_TICKS: usize = 100_000;
/// Simulated length of one catch, ticks of 1 ms: flight (≈ 0.24 s), impact and a hold.
const RUN_TICKS: usize = 1500;
/// The FCI callback budget, µs.
const BUDGET_US: f64 = 300.0;
/// A call this slow was most likely preempted (the planner's solves stay well below), µs.
const SLOW_US: f64 = 1000.0;

const METHODS: [(Method, &str); 3] = [
    (Method::FpIc, "fp-ic"),
    (Method::VmIc, "vm-ic"),
    (Method::VmVic, "vm-vic"),
];

const PHASES: [(Phase, &str); 5] = [
    (Phase::Idle, "idle"),
    (Phase::PreCatch, "precatch"),
    (Phase::PostCatch, "postcatch"),
    (Phase::Hold, "hold"),
    (Phase::Fault, "fault"),
];

fn model() -> (Kmp, HumanVariableStiffness) {
    softcatch_host::sim::load_model(None).expect("the shipped post-catch model loads")
}

/// The fixture's plate as the contact detector's configuration.
fn contact_for(plant: &PlantConfig) -> ContactConfig {
    plant.tool.contact_config()
}

/// The tick input from an observation; the ball's true state as object information while the
/// catcher is in flight (a perfect tracker, as in `tests/tests/catcher_closed_loop.rs`).
fn input(obs: &Observation, in_flight: bool) -> TickInput {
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

/// The plant for repetition `rep`: sensor seed `rep`, ball start moved by up to ±1 cm in x and y.
fn plant_config(rep: usize) -> PlantConfig {
    let base = PlantConfig::default();
    // A low-discrepancy walk over the ±1 cm square, so that neighbouring repetitions differ.
    let golden = 0.618_033_988_749_894_9;
    let u = (rep as f64 * golden).fract();
    let v = (rep as f64 * golden * golden).fract();
    let mut ball0 = base.ball0;
    ball0.position += Vector3::new(0.02 * u - 0.01, 0.02 * v - 0.01, 0.0);
    PlantConfig {
        seed: rep as u64,
        ball0,
        ..base
    }
}

/// Timings of one phase: every call's µs, and the calls by tick index within a catch.
#[derive(Default)]
struct PhaseTimes {
    all: Vec<f64>,
    by_tick: BTreeMap<usize, Vec<f64>>,
}

impl PhaseTimes {
    fn push(&mut self, tick: usize, us: f64) {
        self.all.push(us);
        self.by_tick.entry(tick).or_default().push(us);
    }

    /// The largest median over the tick indices seen in at least half of the catches, and its
    /// tick index (from the start of the catch, the wait before a primed release included).
    fn worst_tick_median(&self, catches: usize) -> Option<(usize, f64)> {
        self.by_tick
            .iter()
            .filter(|(_, v)| 2 * v.len() >= catches)
            .filter_map(|(&k, v)| Summary::of(v).map(|s| (k, s.median)))
            .reduce(|a, b| if b.1 > a.1 { b } else { a })
    }
}

/// Ticks the arm waits at rest before the release with `--prime`: 50 ms.
const PRIME_TICKS: usize = 50;

/// One catch; pushes the µs of each `step` into `us[phase at the start of the tick]` if timed.
/// Returns the final plant status.
fn run(
    method: Method,
    planner_dt: Option<f64>,
    prime: bool,
    rep: usize,
    us: &mut [PhaseTimes; 5],
    timed: bool,
) -> RunStatus {
    let plant_config = plant_config(rep);
    let mut plant = Plant::new(plant_config).expect("valid plant configuration");
    let mut config = CatcherConfig {
        method,
        contact: contact_for(&plant_config),
        ..CatcherConfig::default()
    };
    if let Some(dt) = planner_dt {
        config.planner.dt = dt;
    }
    if prime {
        // The dropper's announced point: the nominal release, not this repetition's.
        config.expected_release = Some(PlantConfig::default().ball0.position.into());
    }
    let model = (method != Method::FpIc).then(model);
    let mut catcher = Box::new(Catcher::new(config, model).expect("valid catcher configuration"));
    let mut out = TickOutput::default();
    let mut obs = *plant.observation();
    let time = |k: usize, phase: Phase, us: &mut [PhaseTimes; 5], dt: std::time::Duration| {
        if timed {
            let k_phase = PHASES
                .iter()
                .position(|(p, _)| *p == phase)
                .expect("every phase is listed");
            us[k_phase].push(k, dt.as_secs_f64() * 1e6);
        }
    };
    // With `prime`, the arm first waits at rest (the clock running, no object information)
    // and the catch's clock is shifted by the wait.
    let wait_ticks = if prime { PRIME_TICKS } else { 0 };
    let wait = wait_ticks as f64 * 1e-3;
    for k in 0..wait_ticks {
        let mut tick_input = input(&obs, false);
        tick_input.robot.time = k as f64 * 1e-3;
        tick_input.wrench_time = tick_input.robot.time;
        let phase = catcher.phase();
        let t0 = Instant::now();
        catcher.step(&tick_input, &mut out);
        time(k, phase, us, t0.elapsed());
    }
    for tick in 0..RUN_TICKS {
        let phase = catcher.phase();
        let mut tick_input = input(&obs, matches!(phase, Phase::Idle | Phase::PreCatch));
        tick_input.robot.time += wait;
        tick_input.wrench_time += wait;
        if let Some(o) = &mut tick_input.object {
            o.time += wait;
        }
        let t0 = Instant::now();
        catcher.step(&tick_input, &mut out);
        time(wait_ticks + tick, phase, us, t0.elapsed());
        obs = *plant.step(Some(&out.torque));
        if obs.status != RunStatus::Running {
            break;
        }
    }
    obs.status
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let planner_dt = match args.iter().position(|a| a == "--planner-dt") {
        Some(i) => match args.get(i + 1).and_then(|v| v.parse::<f64>().ok()) {
            Some(dt) if dt > 0.0 => Some(dt),
            _ => {
                eprintln!("step-wcet: --planner-dt needs a period in seconds, e.g. 0.001");
                std::process::exit(2);
            }
        },
        None => None,
    };
    let planner_dt_used = planner_dt.unwrap_or(CatcherConfig::default().planner.dt);
    let prime = args.iter().any(|a| a == "--prime");
    let catcher_bytes = size_of::<Catcher>();
    let mut report = serde_json::Map::new();
    if !json {
        println!(
            "step-wcet: Catcher::step wall time on the fixture's 27 cm catch, ≥ {MIN_TICKS} \
             timed calls per method, planner step {:.0} ms{}; size_of::<Catcher>() = \
             {catcher_bytes} bytes ({:.1} KiB)",
            planner_dt_used * 1e3,
            if prime {
                ", primed during 50 ms at rest"
            } else {
                ""
            },
            catcher_bytes as f64 / 1024.0
        );
        println!(
            "{:<7} {:<10} {:>7} {:>10} {:>10} {:>10} {:>10} {:>8} {:>8} {:>13} {:>6}",
            "method",
            "phase",
            "ticks",
            "median µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "max/300",
            "> 1 ms",
            "worst tick µs",
            "tick"
        );
    }
    for (method, name) in METHODS {
        let mut us: [PhaseTimes; 5] = Default::default();
        run(method, planner_dt, prime, usize::MAX / 2, &mut us, false);
        let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
        let mut rep = 0;
        while us.iter().map(|p| p.all.len()).sum::<usize>() < MIN_TICKS {
            let status = run(method, planner_dt, prime, rep, &mut us, true);
            *outcomes.entry(format!("{status:?}")).or_default() += 1;
            rep += 1;
        }
        let mut phases = serde_json::Map::new();
        for ((_, phase), samples) in PHASES.iter().zip(&us) {
            let Some(s) = Summary::of(&samples.all) else {
                continue;
            };
            let (worst_index, worst_tick) = samples
                .worst_tick_median(rep)
                .map_or((None, f64::NAN), |(k, us)| (Some(k), us));
            if json {
                phases.insert(
                    (*phase).to_owned(),
                    serde_json::json!({
                        "median_us": s.median,
                        "p99_us": s.p99,
                        "p999_us": s.p999,
                        "max_us": s.max,
                        "worst_tick_median_us": worst_tick,
                        "worst_tick_index": worst_index,
                        "ticks": s.count,
                    }),
                );
            } else {
                let slow = samples.all.iter().filter(|&&t| t > SLOW_US).count();
                println!(
                    "{name:<7} {phase:<10} {:>7} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>7.1} % \
                     {slow:>8} {worst_tick:>13.2} {:>6}",
                    s.count,
                    s.median,
                    s.p99,
                    s.p999,
                    s.max,
                    100.0 * s.max / BUDGET_US,
                    worst_index.map_or("-".to_owned(), |k| format!("@{k}"))
                );
            }
        }
        if json {
            report.insert(name.to_owned(), serde_json::Value::Object(phases));
        } else {
            println!("{name:<7} {rep} catches, plant outcomes {outcomes:?}");
        }
    }
    if json {
        report.insert("catcher_bytes".to_owned(), catcher_bytes.into());
        report.insert("planner_dt_s".to_owned(), planner_dt_used.into());
        report.insert("primed".to_owned(), prime.into());
        println!("{}", serde_json::Value::Object(report));
    }
}
