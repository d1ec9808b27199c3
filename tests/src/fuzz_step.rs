//! Seeded fuzzing of `Catcher::step` over random and garbage inputs: the harness behind
//! `tests/tests/catcher_properties.rs` (CI-sized) and the `fuzz-step` binary (10⁷ ticks in
//! release).
//!
//! Over [`Config::ticks`] ticks, for every method, each tick is checked and every broken
//! property is counted by [`Violation`] (never a panic of the harness):
//! - `step` neither panics nor allocates;
//! - the torque is finite, within the controller's torque limit and within one rate step of
//!   the previous tick's (zero before a catcher's first tick, the controller's initial command);
//! - the reported phase agrees with the status (Fault phase ⇔ `Status::Fault`) and with
//!   `Catcher::phase`; the fault is latched;
//! - a tick spoiled by garbage of a known [`Garbage`] kind that faults the catcher names a
//!   reason the kind implies ([`Garbage::accepts`]), and garbage that the input check must
//!   refuse (NaN/∞, a stale wrench, time going back, …) faults on that very tick;
//! - every phase is visited by every method.
//!
//! A fresh catcher starts every few hundred ticks (an episode, seeded `seed + index`), or a few
//! ticks after a fault. Episodes come in three kinds:
//! - scripted: robot states from the fixture's own model (FK, J, M, C·q̇) at joint
//!   configurations around `CATCH_POSE`, following a catch's script — idle, a ballistic object
//!   above the plate (now and then an absurd one), a contact-sized wrench, a slow arm under the
//!   ball's weight for long enough to reach Hold;
//! - chaos: a random configuration, velocity, wrench and object every tick;
//! - closed loop: the fixture's plant driven by the catcher, its observation perturbed.
//!
//! In every kind, each tick is spoiled with a per-episode probability by one garbage input:
//! NaN/∞, huge or denormal values in any field, time going backwards, repeating or jumping far
//! ahead, stale or future wrench and object times, singular Jacobians, mass matrices that are
//! not symmetric positive definite, non-unit quaternions, absurd objects, force spikes, joint
//! velocities far beyond the limits.
//!
//! The reason a spoiled tick may fault with is the set its kind implies, widened by the reason
//! (if any) a clone of the catcher faults with on the same tick's clean input: garbage that the
//! input check does not see (a huge joint velocity) must not hide a fault the clean tick would
//! have caused anyway (an absurd object the episode was already following).

use std::collections::BTreeMap;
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
use softcatch_core::control::{ControlFault, ControlStatus};
use softcatch_core::error::InputError;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::limits::RobotLimits;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::{Pose, RobotState, Vector7, Wrench};
use softcatch_fixtures::panda::ArmModel;
use softcatch_fixtures::{CATCH_POSE, Observation, Plant, PlantConfig, RunStatus};

use crate::alloc::count_allocations;
use crate::random;

/// Slack on the torque bounds for the rounding of `last ± step`, Nm.
const TOLERANCE: f64 = 1e-12;
/// Control period, s.
const DT: f64 = 1e-3;
/// Examples kept per violation kind.
const EXAMPLES: usize = 3;

/// The methods, in report order.
pub const METHODS: [Method; 3] = [Method::FpIc, Method::VmIc, Method::VmVic];
/// The phases, in report order.
pub const PHASES: [Phase; 5] = [
    Phase::Idle,
    Phase::PreCatch,
    Phase::PostCatch,
    Phase::Hold,
    Phase::Fault,
];

/// What to run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Config {
    /// Ticks over all methods, at least (the last episode runs to its end).
    pub ticks: usize,
    /// Master seed; episode `e` uses `seed + e`.
    pub seed: u64,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            ticks: 100_000,
            seed: 0x5eed_ca7c_0000,
        }
    }
}

/// A broken property.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Violation {
    /// `step` panicked.
    Panic,
    /// `step` allocated.
    Allocation,
    /// A torque is NaN or ∞.
    NonFiniteTorque,
    /// A torque is beyond the controller's torque limit.
    TorqueLimit,
    /// A torque moved by more than one rate step.
    RateLimit,
    /// Fault phase without `Status::Fault`, or the converse.
    PhaseStatus,
    /// `TickOutput::phase` differs from `Catcher::phase`.
    PhaseReport,
    /// The status changed after a fault.
    NotLatched,
    /// A spoiled tick faulted with a reason its garbage does not imply.
    WrongReason,
    /// Garbage the input check must refuse did not fault the tick.
    MissedFault,
    /// A method never reached a phase over the whole run.
    PhaseNeverVisited,
}

impl Violation {
    /// Every kind, in report order.
    pub const ALL: [Self; 11] = [
        Self::Panic,
        Self::Allocation,
        Self::NonFiniteTorque,
        Self::TorqueLimit,
        Self::RateLimit,
        Self::PhaseStatus,
        Self::PhaseReport,
        Self::NotLatched,
        Self::WrongReason,
        Self::MissedFault,
        Self::PhaseNeverVisited,
    ];

    /// The report's key.
    pub fn name(self) -> &'static str {
        match self {
            Self::Panic => "panic",
            Self::Allocation => "allocation",
            Self::NonFiniteTorque => "non_finite_torque",
            Self::TorqueLimit => "torque_limit",
            Self::RateLimit => "rate_limit",
            Self::PhaseStatus => "phase_status",
            Self::PhaseReport => "phase_report",
            Self::NotLatched => "not_latched",
            Self::WrongReason => "wrong_reason",
            Self::MissedFault => "missed_fault",
            Self::PhaseNeverVisited => "phase_never_visited",
        }
    }
}

/// A field of the tick input that garbage can be put into.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Field {
    /// `robot.time`.
    Time,
    /// `robot.q`.
    Q,
    /// `robot.dq`.
    Dq,
    /// `robot.tau_j`.
    TauJ,
    /// `robot.ee_pose.position`.
    EePosition,
    /// `robot.ee_pose.orientation` (one quaternion component).
    EeOrientation,
    /// `robot.jacobian`.
    Jacobian,
    /// `robot.mass`.
    Mass,
    /// `robot.coriolis`.
    Coriolis,
    /// `wrench.force`.
    Force,
    /// `wrench.torque`.
    Torque,
    /// `wrench_time`.
    WrenchTime,
    /// `object.time`.
    ObjectTime,
}

impl Field {
    const ALL: [Self; 13] = [
        Self::Time,
        Self::Q,
        Self::Dq,
        Self::TauJ,
        Self::EePosition,
        Self::EeOrientation,
        Self::Jacobian,
        Self::Mass,
        Self::Coriolis,
        Self::Force,
        Self::Torque,
        Self::WrenchTime,
        Self::ObjectTime,
    ];

    /// The name the input check gives the field in `InputError::NonFinite`.
    pub fn checked_as(self) -> &'static str {
        match self {
            Self::Time => "robot_state.time",
            Self::Q => "robot_state.q",
            Self::Dq => "robot_state.dq",
            Self::TauJ => "robot_state.tau_j",
            Self::EePosition | Self::EeOrientation => "robot_state.ee_pose",
            Self::Jacobian => "robot_state.jacobian",
            Self::Mass => "robot_state.mass",
            Self::Coriolis => "robot_state.coriolis",
            Self::Force => "wrench.force",
            Self::Torque => "wrench.torque",
            Self::WrenchTime => "wrench_time",
            Self::ObjectTime => "object.time",
        }
    }

    fn is_time(self) -> bool {
        matches!(self, Self::Time | Self::WrenchTime | Self::ObjectTime)
    }
}

/// The kind of garbage a spoiled tick carries.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Garbage {
    /// NaN or ±∞ in one field.
    NonFinite(Field),
    /// A finite value of magnitude 10⁶…10³⁰⁰ in one field.
    Huge(Field),
    /// Subnormal values in one field (not the clocks).
    Denormal(Field),
    /// The robot time repeats or goes back (the other clocks follow).
    TimeBackwards {
        /// The time sent on the previous tick (NaN on an episode's first tick).
        previous: f64,
    },
    /// The robot time jumps ahead for good (the other clocks follow).
    TimeJump {
        /// This tick's time minus the previous tick's, s (NaN on an episode's first tick).
        gap: f64,
    },
    /// The wrench sample is stale or from the future.
    StaleWrench,
    /// The object information is stale or from the future.
    StaleObject,
    /// A zero, rank-one, row-less or huge-column Jacobian.
    SingularJacobian,
    /// A mass matrix that is not symmetric positive definite (or is scaled to 10⁻³⁰⁰).
    NotSpdMass,
    /// A quaternion scaled away from unit length (or zeroed).
    NonUnitQuaternion {
        /// Its norm.
        norm: f64,
    },
    /// A finite but absurd object, freshly timed.
    AbsurdObject,
    /// A force spike, contact-sized to absurd.
    ForceSpike,
    /// Joint velocities far beyond the limits.
    FastJoints,
}

/// `Control` faults the law itself can raise on finite inputs: a mass matrix it cannot invert,
/// an overflow, or a target the phase made non-finite from absurd (finite) inputs.
fn law_fault(r: &FaultReason) -> bool {
    match r {
        FaultReason::Control(ControlFault::MassNotPositiveDefinite)
        | FaultReason::Control(ControlFault::NonFiniteResult) => true,
        FaultReason::Control(ControlFault::Input(e)) => e.field().starts_with("target."),
        _ => false,
    }
}

impl Garbage {
    /// The report's key.
    pub fn name(&self) -> String {
        match self {
            Self::NonFinite(f) => format!("non_finite:{}", f.checked_as()),
            Self::Huge(f) => format!("huge:{f:?}"),
            Self::Denormal(f) => format!("denormal:{f:?}"),
            Self::TimeBackwards { .. } => "time_backwards".into(),
            Self::TimeJump { .. } => "time_jump".into(),
            Self::StaleWrench => "stale_wrench".into(),
            Self::StaleObject => "stale_object".into(),
            Self::SingularJacobian => "singular_jacobian".into(),
            Self::NotSpdMass => "not_spd_mass".into(),
            Self::NonUnitQuaternion { .. } => "non_unit_quaternion".into(),
            Self::AbsurdObject => "absurd_object".into(),
            Self::ForceSpike => "force_spike".into(),
            Self::FastJoints => "fast_joints".into(),
        }
    }

    /// Whether a tick carrying this garbage may fault with `r` (the mapping from garbage to
    /// reasons). Where the input check sees the garbage, the reason is exactly the check's; where
    /// only the law can (a finite but unusable state), any fault the law raises on finite inputs
    /// ([`law_fault`]) is legitimate, since which of overflow, a non-invertible Λ⁻¹ or a
    /// non-finite target comes first depends on the values. A huge robot time can be seen as a
    /// step back, a gap, or a stale wrench or object, depending on its sign and the phase.
    pub fn accepts(&self, r: &FaultReason, config: &CatcherConfig) -> bool {
        match *self {
            Self::NonFinite(f) => {
                *r == FaultReason::Input(InputError::NonFinite {
                    field: f.checked_as(),
                })
            }
            Self::Huge(Field::Time) => matches!(
                r,
                FaultReason::TimeNotIncreasing { .. }
                    | FaultReason::TimeGap { .. }
                    | FaultReason::StaleWrench { .. }
                    | FaultReason::StaleObject { .. }
            ),
            Self::Huge(Field::WrenchTime) => matches!(r, FaultReason::StaleWrench { .. }),
            Self::Huge(Field::ObjectTime) | Self::StaleObject => {
                matches!(r, FaultReason::StaleObject { .. })
            }
            Self::Huge(_) | Self::Denormal(_) => {
                law_fault(r)
                    || matches!(
                        r,
                        FaultReason::Control(ControlFault::Input(InputError::Malformed {
                            field: "robot_state.ee_pose.orientation",
                            ..
                        }))
                    )
            }
            Self::TimeBackwards { previous } => {
                if previous.is_finite() {
                    matches!(r, FaultReason::TimeNotIncreasing { .. })
                } else {
                    // On an episode's first tick "the previous time" is NaN.
                    *r == FaultReason::Input(InputError::NonFinite {
                        field: "robot_state.time",
                    })
                }
            }
            Self::TimeJump { gap } => {
                if gap > config.max_tick_gap {
                    matches!(r, FaultReason::TimeGap { .. })
                } else {
                    // The last object information ages with the jump.
                    matches!(r, FaultReason::StaleObject { .. })
                }
            }
            Self::StaleWrench => matches!(r, FaultReason::StaleWrench { .. }),
            Self::NonUnitQuaternion { .. } => {
                *r == FaultReason::Control(ControlFault::Input(InputError::Malformed {
                    field: "robot_state.ee_pose.orientation",
                    reason: "quaternion is not of unit length",
                }))
            }
            Self::SingularJacobian
            | Self::NotSpdMass
            | Self::AbsurdObject
            | Self::ForceSpike
            | Self::FastJoints => law_fault(r),
        }
    }

    /// Whether the catcher must fault on this tick (if it was not faulted already): garbage the
    /// input check or the law's own check refuses whatever the rest of the input.
    pub fn must_fault(&self, config: &CatcherConfig, phase_before: Phase) -> bool {
        match *self {
            Self::NonFinite(_) | Self::StaleWrench => true,
            Self::TimeBackwards { .. } => true,
            Self::TimeJump { gap } => gap > config.max_tick_gap,
            Self::StaleObject => matches!(phase_before, Phase::Idle | Phase::PreCatch),
            Self::NonUnitQuaternion { norm } => {
                (norm - 1.0).abs() > softcatch_core::types::ROTATION_TOLERANCE
            }
            _ => false,
        }
    }
}

/// The report's key of a fault reason.
pub fn reason_name(r: &FaultReason) -> String {
    match r {
        FaultReason::Input(e) => format!("input:{}", e.field()),
        FaultReason::TimeNotIncreasing { .. } => "time_not_increasing".into(),
        FaultReason::TimeGap { .. } => "time_gap".into(),
        FaultReason::StaleWrench { .. } => "stale_wrench".into(),
        FaultReason::StaleObject { .. } => "stale_object".into(),
        FaultReason::Control(ControlFault::Input(e)) => format!("control:input:{}", e.field()),
        FaultReason::Control(ControlFault::MassNotPositiveDefinite) => {
            "control:mass_not_positive_definite".into()
        }
        FaultReason::Control(ControlFault::NonFiniteResult) => "control:non_finite_result".into(),
    }
}

/// The counts of one run.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// The configuration run.
    pub config: Config,
    /// Ticks stepped.
    pub ticks: usize,
    /// Ticks that carried garbage.
    pub spoiled: usize,
    /// Ticks the controller reported near-singular.
    pub near_singular: usize,
    /// Episodes per method ([`METHODS`] order).
    pub episodes: [usize; 3],
    /// Ticks per method and phase after the tick ([`METHODS`] × [`PHASES`]).
    pub phase_ticks: [[usize; 5]; 3],
    /// Faults by reason ([`reason_name`]).
    pub faults: BTreeMap<String, usize>,
    /// Spoiled ticks by garbage kind ([`Garbage::name`]).
    pub garbage: BTreeMap<String, usize>,
    /// Allocations by `step` over the run (each one is also a violation).
    pub allocations: u64,
    /// Violations by kind (every kind listed, most 0).
    pub violations: BTreeMap<Violation, usize>,
    /// The first few violations of each kind, each naming seed, episode, method and tick.
    pub examples: Vec<String>,
    /// Wall time, s.
    pub seconds: f64,
}

impl Report {
    /// Violations over all kinds.
    pub fn violation_count(&self) -> usize {
        self.violations.values().sum()
    }

    fn violate(&mut self, v: Violation, what: impl FnOnce() -> String) {
        let n = self.violations.entry(v).or_default();
        *n += 1;
        if *n <= EXAMPLES {
            self.examples.push(format!("{}: {}", v.name(), what()));
        }
    }
}

/// Runs the fuzzer.
pub fn run(config: Config) -> Report {
    let start = Instant::now();
    let setup = Setup::new();
    let mut report = Report {
        config,
        violations: Violation::ALL.iter().map(|v| (*v, 0)).collect(),
        ..Report::default()
    };
    let mut e = 0;
    while report.ticks < config.ticks {
        report.ticks += episode(&setup, config.seed, e, &mut report);
        e += 1;
    }
    for (mi, method) in METHODS.iter().enumerate() {
        for (k, phase) in PHASES.iter().enumerate() {
            if report.phase_ticks[mi][k] == 0 {
                report.violate(Violation::PhaseNeverVisited, || {
                    format!("{method:?} never reached {phase:?}")
                });
            }
        }
    }
    report.seconds = start.elapsed().as_secs_f64();
    report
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
        let model = match softcatch_host::sim::load_model(None) {
            Ok(m) => m,
            Err(e) => panic!("the shipped post-catch model loads: {e}"),
        };
        Self {
            arm: ArmModel::panda(&tool.load(), &tool.ee_in_flange()),
            model,
            contact: plant.tool.contact_config(),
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
        match Catcher::new(config, model) {
            Ok(c) => Box::new(c),
            Err(e) => panic!("the default catcher configuration is valid: {e}"),
        }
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

fn non_finite(rng: &mut impl Rng) -> f64 {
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

/// A subnormal number of either sign.
fn denormal(rng: &mut impl Rng) -> f64 {
    let x = f64::from_bits(rng.random_range(1..1u64 << 52));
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
    ballistic(p, v, GRAVITY)
}

/// A flight from finite values (always accepted by `Ballistic::new`).
fn ballistic(p: Vector3<f64>, v: Vector3<f64>, g: Vector3<f64>) -> Ballistic {
    match Ballistic::new(p, v, g) {
        Ok(b) => b,
        Err(e) => panic!("a finite flight is accepted: {e}"),
    }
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
    ballistic(p, v, g)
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

fn default_object(time: f64) -> ObjectObservation {
    ObjectObservation {
        ballistic: ballistic(Vector3::new(0.4, 0.0, 0.8), Vector3::zeros(), GRAVITY),
        time,
    }
}

/// Puts `value(rng)` into one entry of `field` (every entry of it for denormals, now and then).
fn put(
    r: &mut StdRng,
    i: &mut TickInput,
    field: Field,
    all: bool,
    value: impl Fn(&mut StdRng) -> f64,
) {
    let j = r.random_range(0..7);
    let (row, col) = (r.random_range(0..6), r.random_range(0..7));
    let s = &mut i.robot;
    match field {
        Field::Time => s.time = value(r),
        Field::Q if all => s.q = s.q.map(|_| value(r)),
        Field::Q => s.q[j] = value(r),
        Field::Dq if all => s.dq = s.dq.map(|_| value(r)),
        Field::Dq => s.dq[j] = value(r),
        Field::TauJ => s.tau_j[j] = value(r),
        Field::EePosition => s.ee_pose.position[j % 3] = value(r),
        Field::EeOrientation => {
            let mut c = s.ee_pose.orientation.into_inner().coords;
            c[j % 4] = value(r);
            s.ee_pose.orientation = UnitQuaternion::new_unchecked(Quaternion::from(c));
        }
        Field::Jacobian if all => s.jacobian = s.jacobian.map(|_| value(r)),
        Field::Jacobian => s.jacobian[(row, col)] = value(r),
        Field::Mass if all => s.mass = s.mass.map(|x| x * value(r).abs()),
        Field::Mass => s.mass[(row, col)] = value(r),
        Field::Coriolis => s.coriolis[j] = value(r),
        Field::Force => i.wrench.force[j % 3] = value(r),
        Field::Torque => i.wrench.torque[j % 3] = value(r),
        Field::WrenchTime => i.wrench_time = value(r),
        Field::ObjectTime => {
            let mut o = i.object.unwrap_or(default_object(s.time));
            o.time = value(r);
            i.object = Some(o);
        }
    }
}

/// Spoils one tick's input in one of many ways and says how. `previous` is the time sent last
/// tick; `clock` the nominal time, moved when time jumps ahead for good.
fn spoil(rng: &mut impl Rng, i: &mut TickInput, previous: f64, clock: &mut f64) -> Garbage {
    let mut r = StdRng::seed_from_u64(rng.random());
    let r = &mut r;
    match rng.random_range(0..13) {
        0 => {
            let f = Field::ALL[r.random_range(0..Field::ALL.len())];
            put(r, i, f, false, non_finite);
            Garbage::NonFinite(f)
        }
        1 => {
            let f = Field::ALL[r.random_range(0..Field::ALL.len())];
            put(r, i, f, false, huge);
            Garbage::Huge(f)
        }
        2 => {
            let fields: Vec<Field> = Field::ALL.into_iter().filter(|f| !f.is_time()).collect();
            let f = fields[r.random_range(0..fields.len())];
            let all = r.random_bool(0.3);
            put(r, i, f, all, denormal);
            Garbage::Denormal(f)
        }
        // Time backwards or repeating (the other clocks follow, so only the order is wrong).
        3 => {
            let t = if r.random_bool(0.5) {
                previous
            } else {
                previous - r.random_range(1e-9..1.0)
            };
            set_time(i, t);
            Garbage::TimeBackwards { previous }
        }
        // Time jumping far ahead, for good (beyond `max_tick_gap` it faults as a time gap).
        4 => {
            *clock += 10f64.powf(r.random_range(-2.0..12.0));
            set_time(i, *clock);
            Garbage::TimeJump {
                gap: *clock - previous,
            }
        }
        5 => {
            i.wrench_time = if r.random_bool(0.7) {
                i.robot.time - r.random_range(5.01e-3..10.0)
            } else {
                i.robot.time + r.random_range(1e-6..1.0)
            };
            Garbage::StaleWrench
        }
        6 => {
            let mut o = i.object.unwrap_or(default_object(i.robot.time));
            o.time = if r.random_bool(0.7) {
                i.robot.time - r.random_range(20.01e-3..100.0)
            } else {
                i.robot.time + r.random_range(1e-6..1.0)
            };
            i.object = Some(o);
            Garbage::StaleObject
        }
        7 => {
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
            Garbage::SingularJacobian
        }
        8 => {
            let m = &mut i.robot.mass;
            match r.random_range(0..5) {
                0 => *m = -*m,
                1 => m.fill(0.0),
                2 => m[(r.random_range(0..7), r.random_range(0..7))] = -r.random_range(0.0..1e3),
                3 => m[(0, 6)] += r.random_range(1.0..1e3),
                _ => *m *= 1e-300,
            }
            Garbage::NotSpdMass
        }
        9 => {
            let c = i.robot.ee_pose.orientation.into_inner().coords;
            let c = if r.random_bool(0.2) {
                c * 0.0
            } else {
                c * r.random_range(0.5..2.0)
            };
            i.robot.ee_pose.orientation = UnitQuaternion::new_unchecked(Quaternion::from(c));
            Garbage::NonUnitQuaternion { norm: c.norm() }
        }
        10 => {
            i.object = Some(ObjectObservation {
                ballistic: absurd_flight(&i.robot.ee_pose.position, r),
                time: i.robot.time,
            });
            Garbage::AbsurdObject
        }
        11 => {
            i.wrench.force = random::unit_vector(r) * 10f64.powf(r.random_range(0.5..6.0));
            Garbage::ForceSpike
        }
        _ => {
            let scale = 10f64.powf(r.random_range(1.0..8.0));
            i.robot.dq = random::uniform_matrix(r, scale);
            Garbage::FastJoints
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

/// Runs episode `e` and checks every tick; returns its tick count.
fn episode(setup: &Setup, master_seed: u64, e: usize, report: &mut Report) -> usize {
    let seed = master_seed.wrapping_add(e as u64);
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
    let mut twin_out = TickOutput::default();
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
        match Plant::new(PlantConfig {
            seed,
            ball0,
            ..base
        }) {
            Ok(p) => p,
            Err(e) => panic!("a moved ball is a valid plant: {e}"),
        }
    });
    let mut obs: Option<Observation> = plant.as_ref().map(|p| *p.observation());

    let mut n = 0;
    for tick in 0..ticks {
        let mut input = match (&obs, kind) {
            (_, Kind::Scripted) => scripted(setup, rng, &script, tick, clock, &mut arm, |t| {
                observed(&object, object_t0, t)
            }),
            (Some(o), Kind::ClosedLoop) => {
                let mut i = tick_input(o.robot, o.wrench, o.robot.time, None);
                i.robot.time += t0;
                i.wrench_time += t0;
                if matches!(c.phase(), Phase::Idle | Phase::PreCatch) && rng.random_bool(0.9) {
                    let b = ballistic(o.truth.ball.position, o.truth.ball.velocity, GRAVITY);
                    i.object = Some(ObjectObservation {
                        ballistic: b,
                        time: i.robot.time,
                    });
                }
                i
            }
            _ => chaos(setup, rng, clock, &plate0),
        };
        let phase_before = c.phase();
        let clean = input;
        let spoiled = rng
            .random_bool(garbage)
            .then(|| spoil(rng, &mut input, previous, &mut clock));
        if let Some(g) = &spoiled {
            report.spoiled += 1;
            *report.garbage.entry(g.name()).or_default() += 1;
        }
        // What the same catcher would have done with the clean input.
        let twin_reason = match (&spoiled, latched) {
            (Some(_), None) => {
                let mut twin = c.clone();
                match twin.step(&clean, &mut twin_out) {
                    Status::Fault(r) => Some(r),
                    Status::Nominal => None,
                }
            }
            _ => None,
        };

        let (stepped, allocations) =
            count_allocations(|| catch_unwind(AssertUnwindSafe(|| c.step(&input, &mut out))));
        let context = |status: Option<Status>, out: &TickOutput| {
            format!(
                "episode {e} (seed {seed:#x}), {method:?}, {kind:?}, tick {tick}, garbage \
                 {spoiled:?}: status {status:?}, phase {:?}, torque {:?}, previous {last:?}, \
                 input {input:?}",
                out.phase, out.torque
            )
        };
        let status = match stepped {
            Ok(s) => s,
            Err(_) => {
                report.violate(Violation::Panic, || context(None, &out));
                break;
            }
        };
        report.allocations += allocations;
        if allocations > 0 {
            report.violate(Violation::Allocation, || context(Some(status), &out));
        }
        let t = out.torque;
        if !t.iter().all(|x| x.is_finite()) {
            report.violate(Violation::NonFiniteTorque, || context(Some(status), &out));
        }
        if (0..7).any(|j| t[j].abs() > tau_max[j] + TOLERANCE) {
            report.violate(Violation::TorqueLimit, || context(Some(status), &out));
        }
        if (0..7).any(|j| (t[j] - last[j]).abs() > step_max[j] + TOLERANCE) {
            report.violate(Violation::RateLimit, || context(Some(status), &out));
        }
        let faulted = matches!(status, Status::Fault(_));
        if faulted != (out.phase == Phase::Fault) {
            report.violate(Violation::PhaseStatus, || context(Some(status), &out));
        }
        if out.phase != c.phase() {
            report.violate(Violation::PhaseReport, || context(Some(status), &out));
        }
        if let Some(l) = latched {
            if status != l {
                report.violate(Violation::NotLatched, || context(Some(status), &out));
            }
        } else if let Status::Fault(r) = status {
            latched = Some(status);
            *report.faults.entry(reason_name(&r)).or_default() += 1;
            linger = Some(tick + rng.random_range(1..100));
            if let Some(g) = &spoiled
                && !g.accepts(&r, &cfg)
                && twin_reason != Some(r)
            {
                report.violate(Violation::WrongReason, || {
                    format!(
                        "{} (the clean input: {twin_reason:?})",
                        context(Some(status), &out)
                    )
                });
            }
        } else if let Some(g) = &spoiled
            && g.must_fault(&cfg, phase_before)
        {
            report.violate(Violation::MissedFault, || context(Some(status), &out));
        }
        report.near_singular += usize::from(out.control_status == ControlStatus::NearSingular);
        last = t;
        n += 1;
        if let Some(k) = PHASES.iter().position(|p| *p == out.phase) {
            report.phase_ticks[mi][k] += 1;
        }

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
    report.episodes[mi] += 1;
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

/// The report as text lines (what `fuzz-step` prints without `--json`).
pub fn summary(r: &Report) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "fuzz-step: {} ticks ({} spoiled, {} near-singular), seed {:#x}, {:.1} s ({:.2} µs/tick)",
        r.ticks,
        r.spoiled,
        r.near_singular,
        r.config.seed,
        r.seconds,
        r.seconds * 1e6 / r.ticks.max(1) as f64
    );
    let _ = writeln!(
        s,
        "ticks per phase (Idle, PreCatch, PostCatch, Hold, Fault):"
    );
    for (mi, m) in METHODS.iter().enumerate() {
        let total: usize = r.phase_ticks[mi].iter().sum();
        let _ = writeln!(
            s,
            "  {:<6} {total:>9} ticks in {:>6} episodes: {:?}",
            format!("{m:?}"),
            r.episodes[mi],
            r.phase_ticks[mi]
        );
    }
    let _ = writeln!(s, "faults by reason:");
    for (k, v) in &r.faults {
        let _ = writeln!(s, "  {k:<48} {v:>8}");
    }
    let _ = writeln!(s, "spoiled ticks by garbage kind:");
    for (k, v) in &r.garbage {
        let _ = writeln!(s, "  {k:<48} {v:>8}");
    }
    let _ = writeln!(s, "allocations in step: {}", r.allocations);
    let _ = writeln!(s, "violations: {}", r.violation_count());
    for (k, v) in &r.violations {
        let _ = writeln!(s, "  {:<48} {v:>8}", k.name());
    }
    for e in &r.examples {
        let _ = writeln!(s, "  example: {e}");
    }
    s
}

/// The report as one JSON object (what `fuzz-step --json` prints).
pub fn json(r: &Report) -> serde_json::Value {
    let phases = |mi: usize| {
        PHASES
            .iter()
            .zip(r.phase_ticks[mi])
            .map(|(p, n)| (format!("{p:?}").to_lowercase(), serde_json::json!(n)))
            .collect::<serde_json::Map<_, _>>()
    };
    let methods: serde_json::Map<_, _> = METHODS
        .iter()
        .enumerate()
        .map(|(mi, m)| {
            (
                format!("{m:?}").to_lowercase(),
                serde_json::json!({
                    "episodes": r.episodes[mi],
                    "ticks": r.phase_ticks[mi].iter().sum::<usize>(),
                    "phases": phases(mi),
                }),
            )
        })
        .collect();
    let violations: serde_json::Map<_, _> = r
        .violations
        .iter()
        .map(|(k, v)| (k.name().to_owned(), serde_json::json!(v)))
        .collect();
    serde_json::json!({
        "ticks": r.ticks,
        "seed": r.config.seed,
        "spoiled": r.spoiled,
        "near_singular": r.near_singular,
        "methods": methods,
        "faults": r.faults,
        "garbage": r.garbage,
        "allocations": r.allocations,
        "violations": violations,
        "violation_count": r.violation_count(),
        "examples": r.examples,
        "wall_s": r.seconds,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_mapping_refuses_other_reasons() {
        let c = CatcherConfig::default();
        let nan_q = FaultReason::Input(InputError::NonFinite {
            field: "robot_state.q",
        });
        assert!(Garbage::NonFinite(Field::Q).accepts(&nan_q, &c));
        assert!(!Garbage::NonFinite(Field::Dq).accepts(&nan_q, &c));
        assert!(!Garbage::StaleWrench.accepts(&nan_q, &c));
        let gap = FaultReason::TimeGap {
            previous: 0.0,
            now: 1.0,
        };
        assert!(Garbage::TimeJump { gap: 1.0 }.accepts(&gap, &c));
        assert!(!Garbage::TimeJump { gap: 0.01 }.accepts(&gap, &c));
        assert!(!Garbage::TimeBackwards { previous: 0.0 }.accepts(&gap, &c));
        let spd = FaultReason::Control(ControlFault::MassNotPositiveDefinite);
        assert!(Garbage::NotSpdMass.accepts(&spd, &c));
        assert!(!Garbage::NonUnitQuaternion { norm: 2.0 }.accepts(&spd, &c));
        assert!(Garbage::TimeJump { gap: 1.0 }.must_fault(&c, Phase::Hold));
        assert!(!Garbage::StaleObject.must_fault(&c, Phase::PostCatch));
        assert!(Garbage::StaleObject.must_fault(&c, Phase::PreCatch));
    }
}
