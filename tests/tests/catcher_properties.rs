//! Seeded property test of the catching phase machine: over ≥ 10⁵ `Catcher::step` ticks of
//! random and garbage inputs, for every method, every tick's torque is finite, within the
//! controller's torque limit and within one rate step of the previous tick's (zero before a
//! catcher's first tick, the controller's initial command), `step` neither panics nor
//! allocates, the fault is latched, and the reported phase agrees with the status (Fault phase
//! ⇔ `Status::Fault`). Every phase must have been visited by every method.
//!
//! A fresh catcher starts every few hundred ticks (an episode), or a few ticks after a fault.
//! Episodes come in three kinds:
//! - scripted: robot states from the fixture's own model (FK, J, M, C·q̇) at joint
//!   configurations around `CATCH_POSE`, following a catch's script — idle, a ballistic object
//!   above the plate (now and then an absurd one), a contact-sized wrench, a slow arm under the
//!   ball's weight for long enough to reach Hold;
//! - chaos: a random configuration, velocity, wrench and object every tick;
//! - closed loop: the fixture's plant driven by the catcher, its observation perturbed.
//!
//! In every kind, each tick is spoiled with a per-episode probability by one garbage input:
//! NaN/∞ or huge values in any field, time going backwards, repeating or jumping far ahead,
//! stale or future wrench and object times, singular Jacobians, mass matrices that are not
//! symmetric positive definite, non-unit quaternions, absurd objects, force spikes.
//!
//! A failure names the episode's seed, method, kind and tick and prints the input.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::Instant;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::catcher::{
    Catcher, CatcherConfig, FaultReason, Method, ObjectObservation, Phase, Status, TickInput,
    TickOutput,
};
use softcatch_core::contact::ContactConfig;
use softcatch_core::control::ControlStatus;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::limits::RobotLimits;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::{Pose, RobotState, Vector7, Wrench};
use softcatch_fixtures::panda::ArmModel;
use softcatch_fixtures::{CATCH_POSE, Observation, Plant, PlantConfig, RunStatus};
use softcatch_tests::alloc::count_allocations;
use softcatch_tests::random;

/// Ticks over all methods, at least (about 8 s of CPU at the test profile's opt-level 1).
const TOTAL_TICKS: usize = 400_000;
/// Master seed; episode `e` uses `SEED + e`.
const SEED: u64 = 0x5eed_ca7c_0000;
/// Slack on the torque bounds for the rounding of `last ± step`, Nm.
const TOLERANCE: f64 = 1e-12;
/// Control period, s.
const DT: f64 = 1e-3;

const METHODS: [Method; 3] = [Method::FpIc, Method::VmIc, Method::VmVic];
const PHASES: [Phase; 5] = [
    Phase::Idle,
    Phase::PreCatch,
    Phase::PostCatch,
    Phase::Hold,
    Phase::Fault,
];

fn model() -> (Kmp, HumanVariableStiffness) {
    softcatch_host::sim::load_model(None).expect("the shipped post-catch model loads")
}

/// The fixture's plate as the contact detector's configuration.
fn contact_for(plant: &PlantConfig) -> ContactConfig {
    plant.tool.contact_config()
}

/// What every episode shares: the robot's model, the learned model and the catcher settings.
struct Setup {
    arm: ArmModel,
    model: (Kmp, HumanVariableStiffness),
    contact: ContactConfig,
    limits: RobotLimits,
}

impl Setup {
    fn new() -> Self {
        let plant = PlantConfig::default();
        let tool = plant.tool;
        Self {
            arm: ArmModel::panda(&tool.load(), &tool.ee_in_flange()),
            model: model(),
            contact: contact_for(&plant),
            limits: plant.limits,
        }
    }

    fn catcher(&self, method: Method) -> Box<Catcher> {
        let config = CatcherConfig {
            method,
            contact: self.contact,
            ..CatcherConfig::default()
        };
        let model = (method != Method::FpIc).then(|| self.model.clone());
        Box::new(Catcher::new(config, model).unwrap())
    }

    /// The robot state the fixture would report at `q`, `dq` (the controller's model).
    fn state(&self, time: f64, q: &Vector7, dq: &Vector7, rng: &mut impl Rng) -> RobotState {
        let kin = self.arm.kinematics(q);
        RobotState {
            time,
            q: *q,
            dq: *dq,
            tau_j: random::uniform_matrix(rng, 20.0),
            ee_pose: Pose::new(kin.ee.translation.vector, kin.ee.rotation),
            jacobian: self.arm.ee_jacobian(&kin),
            mass: self.arm.mass_matrix(&kin),
            coriolis: self.arm.coriolis(&kin, dq),
            gravity: Vector7::zeros(),
        }
    }
}

/// How an episode's inputs are made.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Scripted,
    Chaos,
    ClosedLoop,
}

/// The stages of a scripted catch, with their lengths in ticks.
#[derive(Debug, Clone, Copy)]
struct Script {
    idle: usize,
    flight: usize,
    contact: usize,
    impact: usize,
    quiet: usize,
    after: usize,
}

impl Script {
    fn random(rng: &mut impl Rng) -> Self {
        Self {
            idle: rng.random_range(1..=20),
            flight: rng.random_range(1..=120),
            contact: rng.random_range(1..=5),
            impact: rng.random_range(0..=40),
            quiet: rng.random_range(150..=280),
            after: rng.random_range(0..=60),
        }
    }

    fn len(&self) -> usize {
        self.idle + self.flight + self.contact + self.impact + self.quiet + self.after
    }
}

/// The scripted generator's state between ticks.
struct Arm {
    q: Vector7,
    dq: Vector7,
}

fn random_f(rng: &mut impl Rng) -> f64 {
    match rng.random_range(0..3) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        _ => f64::NEG_INFINITY,
    }
}

fn huge(rng: &mut impl Rng) -> f64 {
    let x = 10f64.powf(rng.random_range(6.0..300.0));
    if rng.random_bool(0.5) { x } else { -x }
}

/// A plausible flight: from up to 0.5 m above the plate at `plate`, falling or thrown gently.
fn flight(plate: &Vector3<f64>, rng: &mut impl Rng) -> Ballistic {
    let p = plate
        + Vector3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(0.05..0.5),
        );
    let v = Vector3::new(
        rng.random_range(-0.3..0.3),
        rng.random_range(-0.3..0.3),
        rng.random_range(-3.0..0.5),
    );
    Ballistic::new(p, v, GRAVITY).unwrap()
}

/// A finite but absurd flight: far away, under the plate, shot upwards, without or against
/// gravity, at astronomical scale.
fn absurd_flight(plate: &Vector3<f64>, rng: &mut impl Rng) -> Ballistic {
    let (p, v, g) = match rng.random_range(0..6) {
        0 => (
            plate + random::uniform_matrix::<3, 1>(rng, 1e6),
            Vector3::zeros(),
            GRAVITY,
        ),
        1 => (
            plate - Vector3::new(0.0, 0.0, rng.random_range(0.01..2.0)),
            Vector3::new(0.0, 0.0, -1.0),
            GRAVITY,
        ),
        2 => (
            plate + Vector3::new(0.0, 0.0, 0.2),
            Vector3::new(0.0, 0.0, rng.random_range(10.0..1e4)),
            GRAVITY,
        ),
        3 => (
            plate + Vector3::new(0.0, 0.0, 0.2),
            Vector3::zeros(),
            -GRAVITY,
        ),
        4 => (
            plate + Vector3::new(0.0, 0.0, 0.2),
            random::uniform_matrix::<3, 1>(rng, 1.0),
            Vector3::zeros(),
        ),
        _ => (
            Vector3::new(huge(rng), huge(rng), huge(rng)),
            Vector3::new(huge(rng), huge(rng), huge(rng)),
            Vector3::new(huge(rng), huge(rng), huge(rng)),
        ),
    };
    Ballistic::new(p, v, g).unwrap()
}

/// The flight `b` (at its epoch at `t0`) as re-estimated at `t_obs`.
fn observed(b: &Ballistic, t0: f64, t_obs: f64) -> ObjectObservation {
    let s = b.state_at(t_obs - t0);
    let ballistic = Ballistic::new(s.position, s.velocity, b.gravity()).unwrap_or(*b);
    ObjectObservation {
        ballistic,
        time: t_obs,
    }
}

/// Spoils one tick's input in one of many ways. `previous` is the time sent last tick;
/// `clock` the nominal time, moved when time jumps ahead for good.
fn spoil(rng: &mut impl Rng, i: &mut TickInput, previous: f64, clock: &mut f64) {
    let bad = |rng: &mut StdRng, huge_value: bool| {
        if huge_value { huge(rng) } else { random_f(rng) }
    };
    let mut r = StdRng::seed_from_u64(rng.random());
    let r = &mut r;
    match rng.random_range(0..12) {
        // NaN/∞ or a huge value in one field.
        k @ (0 | 1) => {
            let h = k == 1;
            let j = r.random_range(0..7);
            let (row, col) = (r.random_range(0..6), r.random_range(0..7));
            let s = &mut i.robot;
            match r.random_range(0..13) {
                0 => s.time = bad(r, h),
                1 => s.q[j] = bad(r, h),
                2 => s.dq[j] = bad(r, h),
                3 => s.tau_j[j] = bad(r, h),
                4 => s.ee_pose.position[j % 3] = bad(r, h),
                5 => {
                    let mut c = s.ee_pose.orientation.into_inner().coords;
                    c[j % 4] = bad(r, h);
                    s.ee_pose.orientation = UnitQuaternion::new_unchecked(Quaternion::from(c));
                }
                6 => s.jacobian[(row, col)] = bad(r, h),
                7 => s.mass[(row, col)] = bad(r, h),
                8 => s.coriolis[j] = bad(r, h),
                9 => i.wrench.force[j % 3] = bad(r, h),
                10 => i.wrench.torque[j % 3] = bad(r, h),
                11 => i.wrench_time = bad(r, h),
                _ => {
                    let b = Ballistic::free_fall(s.ee_pose.position).unwrap_or_else(|_| {
                        Ballistic::free_fall(Vector3::new(0.4, 0.0, 0.8)).unwrap()
                    });
                    let mut o = i.object.unwrap_or(ObjectObservation {
                        ballistic: b,
                        time: s.time,
                    });
                    o.time = bad(r, h);
                    i.object = Some(o);
                }
            }
        }
        // Time backwards or repeating (the other clocks follow, so only the order is wrong).
        2 => {
            let t = if r.random_bool(0.5) {
                previous
            } else {
                previous - r.random_range(1e-9..1.0)
            };
            set_time(i, t);
        }
        // Time jumping far ahead, for good (beyond `max_tick_gap` it faults as a time gap).
        3 => {
            *clock += 10f64.powf(r.random_range(-2.0..12.0));
            set_time(i, *clock);
        }
        // A stale or future wrench.
        4 => {
            i.wrench_time = if r.random_bool(0.7) {
                i.robot.time - r.random_range(5.01e-3..10.0)
            } else {
                i.robot.time + r.random_range(1e-6..1.0)
            };
        }
        // Stale or future object information.
        5 => {
            let b = Ballistic::free_fall(Vector3::new(0.4, 0.0, 0.8)).unwrap();
            let mut o = i.object.unwrap_or(ObjectObservation {
                ballistic: b,
                time: i.robot.time,
            });
            o.time = if r.random_bool(0.7) {
                i.robot.time - r.random_range(20.01e-3..100.0)
            } else {
                i.robot.time + r.random_range(1e-6..1.0)
            };
            i.object = Some(o);
        }
        // A singular or degenerate Jacobian.
        6 => {
            let j = &mut i.robot.jacobian;
            match r.random_range(0..4) {
                0 => j.fill(0.0),
                1 => {
                    let c = j.column(0).into_owned();
                    for mut col in j.column_iter_mut() {
                        col.copy_from(&c);
                    }
                }
                2 => j.row_mut(r.random_range(0..6)).fill(0.0),
                _ => {
                    let k = r.random_range(0..7);
                    let x = huge(r);
                    j.column_mut(k).fill(x);
                }
            }
        }
        // A mass matrix that is not symmetric positive definite.
        7 => {
            let m = &mut i.robot.mass;
            match r.random_range(0..5) {
                0 => *m = -*m,
                1 => m.fill(0.0),
                2 => m[(r.random_range(0..7), r.random_range(0..7))] = -r.random_range(0.0..1e3),
                3 => m[(0, 6)] += r.random_range(1.0..1e3),
                _ => *m *= 1e-300,
            }
        }
        // A non-unit (or zero) quaternion.
        8 => {
            let c = i.robot.ee_pose.orientation.into_inner().coords;
            let c = if r.random_bool(0.2) {
                c * 0.0
            } else {
                c * r.random_range(0.5..2.0)
            };
            i.robot.ee_pose.orientation = UnitQuaternion::new_unchecked(Quaternion::from(c));
        }
        // An absurd object, freshly timed.
        9 => {
            i.object = Some(ObjectObservation {
                ballistic: absurd_flight(&i.robot.ee_pose.position, r),
                time: i.robot.time,
            });
        }
        // A force spike, contact-sized to absurd.
        10 => {
            i.wrench.force = random::unit_vector(r) * 10f64.powf(r.random_range(0.5..6.0));
        }
        // Joint velocities far beyond the limits.
        _ => {
            let scale = 10f64.powf(r.random_range(1.0..8.0));
            i.robot.dq = random::uniform_matrix(r, scale);
        }
    }
}

fn set_time(i: &mut TickInput, t: f64) {
    i.robot.time = t;
    i.wrench_time = t;
    if let Some(o) = &mut i.object {
        o.time = t;
    }
}

/// Counts over the whole run.
#[derive(Debug, Default)]
struct Tally {
    ticks: usize,
    spoiled: usize,
    near_singular: usize,
    episodes: [usize; 3],
    phase_ticks: [[usize; 5]; 3],
    faults: [usize; 5],
}

fn fault_kind(r: &FaultReason) -> usize {
    match r {
        FaultReason::Input(_) => 0,
        FaultReason::TimeNotIncreasing { .. } | FaultReason::TimeGap { .. } => 1,
        FaultReason::StaleWrench { .. } => 2,
        FaultReason::StaleObject { .. } => 3,
        FaultReason::Control(_) => 4,
    }
}

/// Runs one episode and checks every tick; returns its tick count.
fn episode(setup: &Setup, e: usize, tally: &mut Tally) -> usize {
    let seed = SEED + e as u64;
    let rng = &mut StdRng::seed_from_u64(seed);
    let mi = e % METHODS.len();
    let method = METHODS[mi];
    let kind = match rng.random_range(0..20) {
        0..=13 => Kind::Scripted,
        14..=16 => Kind::Chaos,
        _ => Kind::ClosedLoop,
    };
    let garbage = [0.0, 0.0, 0.001, 0.003, 0.01, 0.05, 0.3][rng.random_range(0..7)];
    let absurd_object = rng.random_bool(0.1);
    let script = Script::random(rng);
    let ticks = match kind {
        Kind::Scripted => script.len(),
        Kind::Chaos => rng.random_range(20..300),
        Kind::ClosedLoop => rng.random_range(300..900),
    };

    let mut c = setup.catcher(method);
    let cfg = *c.config();
    let tau_max = cfg.controller.torque_limit();
    let step_max = cfg.controller.torque_step();
    // The controller starts from zero torque (`CartesianImpedance::new`, and `reset` to zero
    // on the catcher's first valid tick).
    let mut last = Vector7::zeros();
    let mut out = TickOutput::default();
    let mut latched: Option<Status> = None;
    let mut linger = None;

    let t0 = rng.random_range(-10.0..1000.0);
    let mut clock = t0;
    let mut previous = f64::NAN;
    let q_offset: Vector7 = random::uniform_matrix(rng, 0.2);
    let mut arm = Arm {
        q: Vector7::from(CATCH_POSE) + q_offset,
        dq: Vector7::zeros(),
    };
    let plate0 = setup.state(0.0, &arm.q, &arm.dq, rng).ee_pose.position;
    let object = if absurd_object {
        absurd_flight(&plate0, rng)
    } else {
        flight(&plate0, rng)
    };
    let object_t0 = t0 + script.idle as f64 * DT;
    let mut plant = (kind == Kind::ClosedLoop).then(|| {
        let base = PlantConfig::default();
        let mut ball0 = base.ball0;
        ball0.position += Vector3::new(
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.03..0.03),
            rng.random_range(-0.1..0.1),
        );
        Plant::new(PlantConfig {
            seed,
            ball0,
            ..base
        })
        .unwrap()
    });
    let mut obs: Option<Observation> = plant.as_ref().map(|p| *p.observation());

    let mut n = 0;
    for tick in 0..ticks {
        let mut input = match kind {
            Kind::Scripted => scripted(setup, rng, &script, tick, clock, &mut arm, |t| {
                observed(&object, object_t0, t)
            }),
            Kind::Chaos => chaos(setup, rng, clock, &plate0),
            Kind::ClosedLoop => {
                let o = obs.as_ref().unwrap();
                let mut i = tick_input(o.robot, o.wrench, o.robot.time, None);
                i.robot.time += t0;
                i.wrench_time += t0;
                if matches!(c.phase(), Phase::Idle | Phase::PreCatch) && rng.random_bool(0.9) {
                    let b = Ballistic::new(o.truth.ball.position, o.truth.ball.velocity, GRAVITY)
                        .unwrap();
                    i.object = Some(ObjectObservation {
                        ballistic: b,
                        time: i.robot.time,
                    });
                }
                i
            }
        };
        if rng.random_bool(garbage) {
            spoil(rng, &mut input, previous, &mut clock);
            tally.spoiled += 1;
        }

        let stepped =
            count_allocations(|| catch_unwind(AssertUnwindSafe(|| c.step(&input, &mut out))));
        let (status, allocations) = match stepped {
            (Ok(s), a) => (s, a),
            (Err(_), _) => panic!(
                "step panicked: episode {e} (seed {seed:#x}), {method:?}, {kind:?}, tick \
                 {tick}, input {input:?}"
            ),
        };
        let context = || {
            format!(
                "episode {e} (seed {seed:#x}), {method:?}, {kind:?}, tick {tick}: status \
                 {status:?}, phase {:?}, torque {:?}, previous {:?}, input {input:?}",
                out.phase, out.torque, last
            )
        };
        assert_eq!(allocations, 0, "step allocated: {}", context());
        let t = out.torque;
        assert!(t.iter().all(|x| x.is_finite()), "{}", context());
        for j in 0..7 {
            assert!(t[j].abs() <= tau_max[j] + TOLERANCE, "τ_max: {}", context());
            assert!(
                (t[j] - last[j]).abs() <= step_max[j] + TOLERANCE,
                "rate limit: {}",
                context()
            );
        }
        let faulted = matches!(status, Status::Fault(_));
        assert_eq!(faulted, out.phase == Phase::Fault, "{}", context());
        assert_eq!(out.phase, c.phase(), "{}", context());
        if let Some(l) = latched {
            assert_eq!(status, l, "the fault is latched: {}", context());
        } else if let Status::Fault(r) = status {
            latched = Some(status);
            tally.faults[fault_kind(&r)] += 1;
            linger = Some(tick + rng.random_range(1..100));
        }
        tally.near_singular += usize::from(out.control_status == ControlStatus::NearSingular);
        last = t;
        n += 1;
        let k = PHASES.iter().position(|p| *p == out.phase).unwrap();
        tally.phase_ticks[mi][k] += 1;

        previous = input.robot.time;
        clock += DT;
        if let (Some(p), Some(o)) = (&mut plant, &mut obs) {
            *o = *p.step(Some(&t));
            if o.status != RunStatus::Running {
                break;
            }
        }
        if linger.is_some_and(|end| tick >= end) {
            break;
        }
    }
    tally.episodes[mi] += 1;
    n
}

/// One scripted tick: the arm's state at the stage of the script `tick` is in.
fn scripted(
    setup: &Setup,
    rng: &mut StdRng,
    s: &Script,
    tick: usize,
    time: f64,
    arm: &mut Arm,
    object: impl Fn(f64) -> ObjectObservation,
) -> TickInput {
    let in_flight = tick >= s.idle && tick < s.idle + s.flight;
    let contact_start = s.idle + s.flight;
    let impact_start = contact_start + s.contact;
    let quiet_start = impact_start + s.impact;
    let after_start = quiet_start + s.quiet;
    // Joint velocity as a random walk, smooth enough before contact that the plate's inertial
    // load stays under the trigger; fast on impact; nearly still under the ball.
    let (walk, bound) = if tick < contact_start {
        (0.003, 0.5)
    } else if tick < quiet_start {
        (0.05, 1.0)
    } else if tick < after_start {
        (0.0, 0.0)
    } else {
        (0.01, 0.3)
    };
    let step: Vector7 = random::uniform_matrix(rng, walk);
    arm.dq = (arm.dq + step).map(|x| x.clamp(-bound, bound));
    if (quiet_start..after_start).contains(&tick) {
        arm.dq = random::uniform_matrix(rng, 1e-4);
    }
    arm.q += arm.dq * DT;
    let robot = setup.state(time, &arm.q, &arm.dq, rng);
    let noise: Vector3<f64> = random::uniform_matrix(rng, 0.3);
    let force = if tick < contact_start {
        // Now and then a contact-sized push before the script's contact.
        if rng.random_bool(0.002) {
            random::unit_vector(rng) * rng.random_range(3.0..60.0)
        } else {
            noise
        }
    } else if tick < impact_start {
        Vector3::new(
            rng.random_range(-5.0..5.0),
            rng.random_range(-5.0..5.0),
            -rng.random_range(5.0..150.0),
        )
    } else if tick < quiet_start {
        Vector3::new(0.0, 0.0, -rng.random_range(0.0..60.0)) + noise * 10.0
    } else {
        Vector3::new(0.0, 0.0, -4.9) + noise
    };
    let wrench = Wrench {
        force,
        torque: random::uniform_matrix(rng, if tick < contact_start { 0.05 } else { 2.0 }),
    };
    let wrench_time = time - rng.random_range(0.0..4e-3);
    let object =
        (in_flight && rng.random_bool(0.8)).then(|| object(time - rng.random_range(0.0..5e-3)));
    tick_input(robot, wrench, wrench_time, object)
}

/// One chaos tick: any configuration in the joint ranges, any velocity, wrench and object.
fn chaos(setup: &Setup, rng: &mut StdRng, time: f64, plate: &Vector3<f64>) -> TickInput {
    let j = &setup.limits.joint;
    let q = Vector7::from_fn(|i, _| rng.random_range(j.q_min[i]..j.q_max[i]));
    let dq = random::joint_velocity(rng, 2.0);
    let robot = setup.state(time, &q, &dq, rng);
    let wrench = Wrench {
        force: random::unit_vector(rng) * 10f64.powf(rng.random_range(-2.0..2.5)),
        torque: random::uniform_matrix(rng, 3.0),
    };
    let object = match rng.random_range(0..3) {
        0 => None,
        1 => Some(ObjectObservation {
            ballistic: flight(plate, rng),
            time: time - rng.random_range(0.0..0.02),
        }),
        _ => Some(ObjectObservation {
            ballistic: absurd_flight(plate, rng),
            time,
        }),
    };
    let wrench_time = time - rng.random_range(0.0..5e-3);
    tick_input(robot, wrench, wrench_time, object)
}

/// A tick input; fields added to `TickInput` later keep their defaults.
fn tick_input(
    robot: RobotState,
    wrench: Wrench,
    wrench_time: f64,
    object: Option<ObjectObservation>,
) -> TickInput {
    let mut i = TickInput {
        robot,
        wrench,
        wrench_time,
        ..TickInput::default()
    };
    i.object = object;
    i
}

#[test]
fn step_keeps_its_invariants_on_random_and_garbage_inputs() {
    let start = Instant::now();
    let setup = Setup::new();
    let mut tally = Tally::default();
    let mut e = 0;
    while tally.ticks < TOTAL_TICKS {
        tally.ticks += episode(&setup, e, &mut tally);
        e += 1;
    }
    println!(
        "{} ticks ({} spoiled, {} near-singular) in {e} episodes, {:.1} s; faults by reason \
         (input, time backwards or gap, stale wrench, stale object, control): {:?}",
        tally.ticks,
        tally.spoiled,
        tally.near_singular,
        start.elapsed().as_secs_f64(),
        tally.faults
    );
    for (mi, method) in METHODS.iter().enumerate() {
        println!(
            "{method:?}: {} episodes, ticks per phase (Idle, PreCatch, PostCatch, Hold, \
             Fault): {:?}",
            tally.episodes[mi], tally.phase_ticks[mi]
        );
        for (k, phase) in PHASES.iter().enumerate() {
            assert!(
                tally.phase_ticks[mi][k] > 0,
                "{method:?} never reached {phase:?}: {tally:?}"
            );
        }
    }
}
