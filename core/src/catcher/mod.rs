//! The catching phase machine: one [`Catcher::step`] per 1 kHz tick (paper §II, DESIGN §6–§7).
//!
//! Phases: [`Phase::Idle`] holds the initial pose at the pre-catch stiffness; the first object
//! information starts [`Phase::PreCatch`]; the contact trigger (|F| > 3 N with the plate's own
//! inertial load removed, [`crate::contact`]) starts [`Phase::PostCatch`]; a slow EE for
//! [`CatcherConfig::hold_time`] ends in [`Phase::Hold`], which keeps the last desired pose and
//! stiffness with zero twist. Any bad input latches [`Phase::Fault`]: the last valid measured
//! pose is held compliantly through the same impedance law, so the torque stays finite and
//! rate-limited, and the status says why.
//!
//! Methods ([`Method`]):
//! - `FpIc`, the paper's baseline: hold the initial pose at constant stiffness throughout;
//! - `VmIc`: velocity matching before contact (the QP planner), then the KMP trajectory
//!   adapted at the measured contact state, constant stiffness;
//! - `VmVic`: as `VmIc`, but after contact the stiffness comes from the learned HVS against the
//!   displacement since contact (clamped by the HVS to its per-axis maximum, 750 N/m).
//!
//! The choices that hold (the measurements behind them: `docs/decisions.md`, catcher):
//! - Plan bounds from the arm: before each plan the velocity and acceleration bounds of every
//!   axis come from the joint limits at the measured configuration
//!   ([`CatcherConfig::plan_bounds`], [`crate::capacity`]): x, y and the rotations get their
//!   reservations, z — solved last — what their plans leave, less the joint-velocity jump the
//!   last impact forecast predicts ([`ImpactForecast::joint_velocity_change`]). The plan the QP
//!   returns is one the arm can follow; a joint-speed safety net (the same resolution) scales
//!   any twist that would still need more.
//! - Redundancy: the null space follows the joint rates of the desired twist with the smallest
//!   peak ratio to the limits and the posture they integrate to
//!   ([`CatcherConfig::follow_null_space`]), the distribution the bounds assume.
//! - Planning: the planner runs with its own step Δt (default 1 ms, the control period T) and
//!   is re-solved every Δt / T ticks: every tick by default. With a longer step (4 ms,
//!   `planner.dt = 0.004`, a quarter of the horizon's stages) the desired velocity moves
//!   linearly between solves to the plan's first velocity, reaching it on the step's last tick;
//!   the slope is fed forward as the desired acceleration, and the desired pose integrates the
//!   ramp. `Planner<PLANNER_CAPACITY>` holds a 1 ms planner's horizon of a 0.45 m drop. Without
//!   a plan (the object gone) the plate brakes at its bounds.
//! - Each solve starts from the *desired* state (the integrated pose and the velocity last
//!   commanded), not the measured one. The measured pose enters once, on entering PreCatch.
//! - Worst-case planning time: a planning tick's solves share the planner's work budget,
//!   [`PLANNER_WORK_BUDGET`] = 4 iteration equivalents by default, the least, two polish rounds
//!   ([`PlannerConfig::work_budget`]); while a solve is unfinished the plan is
//!   [`PlanStatus::Degraded`], its bound-respecting iterate is executed, and the next plan
//!   continues from it: ADMM from its iterate, or the polish from its working set where the
//!   budget stopped the polish. There is no preparation solve in Idle, which may last a single
//!   tick.
//! - After contact the KMP (adapted at the measured contact state) is followed along its own
//!   path with a time scaling: a phase σ replaces the time since contact and advances at a
//!   rate r ∈ (0, 1], dσ/dt = r. The desired position is the KMP's mean position at σ and the
//!   desired velocity r times its velocity there, so slowing down never bends the path. The
//!   desired velocity starts at the measured one, and r keeps its change per tick within
//!   [`CatcherConfig::max_downward_acceleration`] downwards (the object rests on the plate by
//!   gravity alone) and the arm's vertical acceleration capacity upwards, within the
//!   joint-speed bound and a recovery slew of [`CatcherConfig::rate_recovery`] towards 1.
//! - Impact forecast: each plan's catching point (for `FpIc`, the object's predicted arrival
//!   at the plate with the plate at rest) goes through the impact model ([`crate::impact`])
//!   with the current J and M, for [`CatcherConfig::impact_duration`] and a half-sine pulse.
//!   [`TickOutput::impact`] carries it, and flags a catch whose impact torque alone would
//!   exceed τ_max on some joint.
//!
//! One file per role: `pre_catch`, `post_catch` (and Hold), `joint_speed` (the bound both
//! phases share), `forecast`, `log` (the flat per-tick record); the transitions are here.

use core::fmt;

use nalgebra::{Matrix3, Matrix6, UnitQuaternion, Vector3, Vector6};

use crate::capacity::{JointBounds, PlanBoundsConfig, Redundancy};
use crate::contact::{ContactConfig, ContactDetector};
use crate::control::{
    CartesianImpedance, ControlError, ControlFault, ControlStatus, ControllerConfig, DampingDesign,
    Gains, Target,
};
use crate::error::{InputError, all_finite, positive};
use crate::impact::ImpactParams;
use crate::learn::{HumanVariableStiffness, Kmp};
use crate::limits::CollisionThresholds;
use crate::plan::{CatchingPoint, Plan, PlanError, PlanStatus, Planner, PlannerConfig};
use crate::predict::Ballistic;
use crate::shock::{ContactLaw, ContactResponse, JointElasticity};
use crate::types::{Pose, RobotState, Twist, Vector7, Wrench};

mod forecast;
mod joint_speed;
mod level;
mod log;
mod post_catch;
mod pre_catch;

pub use forecast::{ForecastTrip, ImpactForecast};
pub use level::{LevelConfig, LevelState};
pub use log::{LogRecord, log_flags};

/// Horizon capacity of the planner, stages (of [`PlannerConfig::dt`] each): 512, so a 1 ms
/// planner still sees a 0.45 m drop's whole flight to the floor (0.45 s from a plate at 0.5 m)
/// and a 4 ms one drops of several metres; `size_of::<Catcher>()` stays near 213 KiB.
pub const PLANNER_CAPACITY: usize = 512;

/// The catcher's weights of the vertical axis: α = 0.15 as the paper, β = γ = 2 instead of 1.
/// With bounds from the arm the paper's α/β makes the plan descend early and meet the object
/// low and fast (`docs/decisions.md`); a height reward twice as strong brings the planned
/// closing speed within a few percent of the best the bounds allow over 17–45 cm drops.
pub const VERTICAL_WEIGHTS: crate::qp::Weights = crate::qp::Weights {
    alpha: 0.15,
    beta: 2.0,
    gamma: 2.0,
};

/// The default [`PlannerConfig::work_budget`] of the catcher's planner (module docs): the
/// least the planner takes, the vertical axis's polish round and one more, so that a plan fits
/// within the 1 ms tick it was asked in. Where every estimate is a new flight (a tracker's),
/// x and y then take the second round in turns. A 4 ms planner (`planner.dt = 0.004`) has room
/// for [`PLANNER_WORK_BUDGET_4MS`].
pub const PLANNER_WORK_BUDGET: u32 = 4;

/// The work budget a 4 ms planner (`planner.dt = 0.004`) has room for: every axis's polish
/// rounds of a cold plan within a tick's time.
pub const PLANNER_WORK_BUDGET_4MS: u32 = 30;

/// Standard gravity, m/s².
const STANDARD_GRAVITY: f64 = 9.806_65;

/// The default [`CatcherConfig::post_catch_speed_fraction`].
const POST_CATCH_SPEED_FRACTION: f64 = 0.65;

/// Which catching strategy to run (paper §IV).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Method {
    /// Fixed position, impedance control: hold the initial pose at constant stiffness.
    FpIc,
    /// Velocity matching (QP) and the KMP after contact, constant stiffness.
    VmIc,
    /// Velocity matching, the KMP and the human variable stiffness after contact.
    #[default]
    VmVic,
}

/// Catcher settings. Every field has a documented default.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatcherConfig {
    /// The catching strategy. Default [`Method::VmVic`].
    pub method: Method,
    /// The velocity-matching planner. Its velocity and acceleration bounds are caps on the
    /// bounds each plan takes from the arm ([`CatcherConfig::plan_bounds`]). Default:
    /// [`PlannerConfig::default`] with `dt` = 1 ms, `work_budget` = [`PLANNER_WORK_BUDGET`]
    /// (module docs) and the caps at the Panda's Cartesian limits (1.7 m/s, 13 m/s², 2.5 rad/s,
    /// 25 rad/s²) instead of the paper's planning constants.
    pub planner: PlannerConfig,
    /// The impedance controller. Default: [`ControllerConfig::default`] (1 ms period) with
    /// [`DampingDesign::DoubleDiagonalisation`] instead of the paper's element-wise damping,
    /// which assumes unit inertia and is unstable at [`CatcherConfig::rotational_stiffness`] on
    /// the plate's small rotational inertia (`docs/decisions.md`).
    pub controller: ControllerConfig,
    /// Rotational stiffness per axis in every phase but Fault, Nm/rad. Default 110: the plate
    /// must stay level while it moves through the post-catch trajectory, and an off-centre
    /// impact at the matched speed must not spin it (the ball then rolls off the plate); 80
    /// lost balls to both on the fixture, 120 and more trip the wrist's velocity limits with
    /// heavy balls (`docs/decisions.md`).
    pub rotational_stiffness: f64,
    /// The contact trigger. Default [`ContactConfig::default`] (3 N).
    pub contact: ContactConfig,
    /// Constant translational stiffness before contact (and after it for `FpIc`/`VmIc`), N/m.
    /// Default 750 (paper §IV).
    pub pre_catch_stiffness: f64,
    /// Translational stiffness of the fault hold, N/m. Default 250: compliant, but a 0.5 kg
    /// ball on the plate sags it by only 2 cm.
    pub fault_stiffness: f64,
    /// Largest age of the wrench sample relative to the robot state, s. Default 5 ms.
    pub wrench_max_age: f64,
    /// Largest forward step of the robot clock from one tick to the next, s; a longer gap
    /// faults the tick ([`FaultReason::TimeGap`]). Default 20 ms: libfranka aborts control
    /// after 20 lost 1 ms packets in a row (DESIGN §7), so a longer gap means the robot is no
    /// longer being controlled; and a gap is integrated into the desired pose as it is (at
    /// 1 m/s, 20 ms moves the target by 2 cm).
    pub max_tick_gap: f64,
    /// Largest age of the object information during PreCatch, s. Default 20 ms (a camera at
    /// 100 Hz or faster, one or two frames of delay).
    pub object_max_age: f64,
    /// How the joint limits bound the plan and every desired twist: each plan's velocity and
    /// acceleration bounds come from the joint limits at the current configuration
    /// ([`crate::capacity::plan_bounds`]), and a desired twist whose joint rates (resolved with
    /// the smallest peak ratio) would exceed `joint_speed_fraction` of the velocity limits is
    /// scaled down, direction kept. Default [`PlanBoundsConfig::default`].
    pub plan_bounds: PlanBoundsConfig,
    /// Whether the null space follows the joint rates of the desired twist with the smallest
    /// peak ratio to the limits (and the posture they integrate to) instead of holding the
    /// initial posture. Default `true`: the joint-speed bounds assume that distribution.
    pub follow_null_space: bool,
    /// After contact, the post-catch motion's joint rates stay within this fraction of the
    /// velocity limits (the time-scaling rate slows it). Default 0.65, below the plan's 0.75:
    /// the arm then also carries the object's momentum and the impedance's tracking error
    /// (`docs/decisions.md`).
    pub post_catch_speed_fraction: f64,
    /// The EE counts as slow below this speed, m/s. Default 0.02.
    pub hold_speed: f64,
    /// How long the EE must stay slow in PostCatch before Hold, s. Default 0.2.
    pub hold_time: f64,
    /// Whether the KMP's horizontal components are followed after contact. Default `false`:
    /// only its vertical component (the impact direction of a falling object — the paper
    /// treats the fall as a 1-DoF motion) is followed and the plate holds the contact point
    /// horizontally. The demonstrations' horizontal motion is the human pulling the box
    /// towards the body; on a flat plate it rolls the ball off (`docs/decisions.md`).
    pub kmp_lateral: bool,
    /// Largest downward acceleration of the plate after contact, m/s². Default 0.7·g
    /// (6.87 m/s²): the object rests on the plate by gravity alone and lifts off above 1 g.
    pub max_downward_acceleration: f64,
    /// How fast the post-catch time-scaling rate may recover towards 1, per second. Default 20
    /// (from 0 to 1 in 50 ms); decreases are immediate.
    pub rate_recovery: f64,
    /// The object and the collision for the impact forecast. Default
    /// [`ImpactParams::default`] (0.5 kg, restitution 0.5).
    pub object: ImpactParams,
    /// Assumed duration of the impact pulse for the forecast's peak force and torques when no
    /// contact law is given ([`Self::impact_contact`]), s. Default 5 ms: deliberately short
    /// (conservative) — the fixture's ball–plate contacts last 13–52 ms on a fixed plate;
    /// calibrate it from a recorded impact on the real plate.
    pub impact_duration: f64,
    /// The object's contact law with the plate: the forecast's peak force and pulse duration
    /// then follow from it, the effective mass and the closing speed ([`crate::shock`]).
    /// Default `None`: a half-sine of [`Self::impact_duration`].
    pub impact_contact: Option<ContactLaw>,
    /// The joints' elasticity, for the forecast of the measured torques τ_J the robot checks
    /// against τ_max ([`crate::shock`]). Default [`JointElasticity::default`], an assumption
    /// (Franka publishes none); `None`: rigid joints.
    pub joint_elasticity: Option<JointElasticity>,
    /// The collision thresholds the robot was given, for the forecast to say whether an
    /// impact trips them. Default [`CollisionThresholds::catching`]; the host sets them from
    /// the forecast of its design drop and tells the catcher.
    pub collision: CollisionThresholds,
    /// After contact: the plate levelled under the object's load and steered to keep the object
    /// near its centre ([`level`](LevelConfig)). Default [`LevelConfig::default`] (on).
    pub level: LevelConfig,
    /// Where the object will be let go, if known before it is (m, in `O`; e.g. a dropper's
    /// fixed release point): the velocity-matching methods then solve the catch's plan on the
    /// Idle ticks before any object information ([`crate::plan::Planner::prime_with`], within
    /// the work budget, until it is solved), so the first PreCatch plan starts warm instead of
    /// cold. The release itself still comes as object information. Default `None`.
    pub expected_release: Option<[f64; 3]>,
    /// Warm up on the Idle ticks: the velocity-matching methods plan a short made-up catch
    /// every planner period while nothing is planned, and forget it
    /// ([`crate::plan::Planner::warm_up_with`]), so that the first real plan finds the
    /// planner's code in the caches and costs a warm plan's time. The plans are the same to
    /// the bit with or without it; an Idle tick costs a short plan more. Default `true`.
    pub warm_up: bool,
}

impl Default for CatcherConfig {
    fn default() -> Self {
        let cartesian = crate::limits::RobotLimits::PANDA.cartesian;
        Self {
            method: Method::default(),
            planner: PlannerConfig {
                dt: 1e-3,
                work_budget: PLANNER_WORK_BUDGET,
                weights_vertical: VERTICAL_WEIGHTS,
                velocity_max: cartesian.translational_velocity,
                acceleration_max: cartesian.translational_acceleration,
                angular_velocity_max: cartesian.rotational_velocity,
                angular_acceleration_max: cartesian.rotational_acceleration,
                ..PlannerConfig::default()
            },
            controller: ControllerConfig {
                damping: DampingDesign::DoubleDiagonalisation,
                ..ControllerConfig::default()
            },
            rotational_stiffness: 110.0,
            contact: ContactConfig::default(),
            pre_catch_stiffness: Gains::PAPER_TRANSLATIONAL_STIFFNESS,
            fault_stiffness: 250.0,
            wrench_max_age: 5e-3,
            max_tick_gap: 20e-3,
            object_max_age: 20e-3,
            plan_bounds: PlanBoundsConfig::default(),
            follow_null_space: true,
            post_catch_speed_fraction: POST_CATCH_SPEED_FRACTION,
            hold_speed: 0.02,
            hold_time: 0.2,
            kmp_lateral: false,
            max_downward_acceleration: 0.7 * STANDARD_GRAVITY,
            rate_recovery: 20.0,
            object: ImpactParams::default(),
            impact_duration: 5e-3,
            impact_contact: None,
            joint_elasticity: Some(JointElasticity::default()),
            collision: CollisionThresholds::catching(),
            level: LevelConfig::default(),
            expected_release: None,
            warm_up: true,
        }
    }
}

impl CatcherConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), CatcherError> {
        self.planner.validate().map_err(CatcherError::Planner)?;
        self.controller
            .validate()
            .map_err(CatcherError::Controller)?;
        self.contact.validate()?;
        positive("catcher.pre_catch_stiffness", self.pre_catch_stiffness)?;
        positive("catcher.fault_stiffness", self.fault_stiffness)?;
        positive("catcher.rotational_stiffness", self.rotational_stiffness)?;
        positive("catcher.wrench_max_age", self.wrench_max_age)?;
        positive("catcher.object_max_age", self.object_max_age)?;
        positive("catcher.max_tick_gap", self.max_tick_gap)?;
        self.plan_bounds.validate()?;
        crate::error::in_range(
            "catcher.post_catch_speed_fraction",
            self.post_catch_speed_fraction,
            1e-3,
            1.0,
        )?;
        positive("catcher.hold_speed", self.hold_speed)?;
        positive("catcher.hold_time", self.hold_time)?;
        positive(
            "catcher.max_downward_acceleration",
            self.max_downward_acceleration,
        )?;
        positive("catcher.rate_recovery", self.rate_recovery)?;
        positive("catcher.object.object_mass", self.object.object_mass)?;
        crate::error::in_range(
            "catcher.object.restitution",
            self.object.restitution,
            0.0,
            1.0,
        )?;
        positive("catcher.impact_duration", self.impact_duration)?;
        if let Some(law) = &self.impact_contact {
            law.validate()?;
            // Fails for a contact too plastic to end (restitution below 0.01).
            ContactResponse::new(law, self.object.restitution.max(0.01))?;
        }
        if let Some(j) = &self.joint_elasticity {
            j.validate()?;
        }
        self.collision.validate()?;
        self.level.validate()?;
        if let Some(p) = &self.expected_release {
            all_finite("catcher.expected_release", p.iter())?;
        }
        self.replan_period()?;
        Ok(())
    }

    /// Ticks per planner step: `planner.dt` must be a whole number (1–1000) of control periods.
    fn replan_period(&self) -> Result<u32, CatcherError> {
        let ratio = self.planner.dt / self.controller.period;
        let n = libm::round(ratio);
        if !(1.0..=1000.0).contains(&n) || libm::fabs(ratio - n) > 1e-6 {
            return Err(CatcherError::Invalid(InputError::Malformed {
                field: "planner.dt",
                reason: "must be a whole number (1 to 1000) of controller periods",
            }));
        }
        Ok(n as u32)
    }
}

/// Errors of building a [`Catcher`].
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum CatcherError {
    /// A catcher setting is out of range; the field is named.
    Invalid(InputError),
    /// The planner configuration is invalid.
    Planner(PlanError),
    /// The controller configuration is invalid.
    Controller(ControlError),
    /// The method needs the learned post-catch model (KMP and HVS) and none was given.
    MissingModel {
        /// The method that needs it.
        method: Method,
    },
}

impl From<InputError> for CatcherError {
    fn from(e: InputError) -> Self {
        Self::Invalid(e)
    }
}

impl fmt::Display for CatcherError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(e) => write!(f, "invalid catcher setting: {e}"),
            Self::Planner(e) => write!(f, "invalid planner setting: {e}"),
            Self::Controller(e) => write!(f, "invalid controller setting: {e}"),
            Self::MissingModel { method } => write!(
                f,
                "`model`: method {method:?} needs the learned post-catch model (KMP and HVS)"
            ),
        }
    }
}

impl core::error::Error for CatcherError {}

/// Where the catcher is in a catch.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Phase {
    /// Holding the initial pose, waiting for the object.
    #[default]
    Idle,
    /// The object is in flight: planning and tracking the catch.
    PreCatch,
    /// Contact declared: absorbing the impact.
    PostCatch,
    /// The object is at rest on the plate: holding.
    Hold,
    /// A bad input was seen: holding the last valid pose compliantly (latched).
    Fault,
}

/// Why the catcher went to [`Phase::Fault`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FaultReason {
    /// An input is NaN/∞; the field is named.
    Input(InputError),
    /// The robot time did not increase since the last tick, s.
    TimeNotIncreasing {
        /// Time of the last tick.
        previous: f64,
        /// Time of this tick.
        now: f64,
    },
    /// The robot time advanced by more than [`CatcherConfig::max_tick_gap`] since the last
    /// tick (lost ticks, a paused process or a corrupted clock), s.
    TimeGap {
        /// Time of the last tick.
        previous: f64,
        /// Time of this tick.
        now: f64,
    },
    /// The wrench sample is older than [`CatcherConfig::wrench_max_age`] (or from the future).
    StaleWrench {
        /// Robot time minus wrench time, s.
        age: f64,
    },
    /// The object information is older than [`CatcherConfig::object_max_age`] in PreCatch (or
    /// from the future).
    StaleObject {
        /// Robot time minus object time, s.
        age: f64,
    },
    /// The impedance law could not be evaluated.
    Control(ControlFault),
}

/// How a tick went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Status {
    /// The phase's law was applied.
    #[default]
    Nominal,
    /// In fault: the reason it was entered (repeated every tick until a new catcher is made).
    Fault(FaultReason),
}

/// Object information: a ballistic estimate and the time of its epoch state (robot clock).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectObservation {
    /// The flight from the estimated state.
    pub ballistic: Ballistic,
    /// Time of the estimate, s.
    pub time: f64,
}

impl ObjectObservation {
    /// The object information of a release trigger: an object let go at rest from a known
    /// `position` (m, in `O`) at `time` (robot clock), falling under standard gravity.
    pub fn released(position: Vector3<f64>, time: f64) -> Result<Self, InputError> {
        crate::error::finite("release.time", time)?;
        let ballistic = Ballistic::free_fall(position).map_err(|_| InputError::NonFinite {
            field: "release.position",
        })?;
        Ok(Self { ballistic, time })
    }

    /// The same flight with its epoch moved to `time`: what a perfect tracker would report
    /// then. `None` if the propagated state is not finite.
    pub fn at(&self, time: f64) -> Option<Self> {
        let state = self.ballistic.state_at(time - self.time);
        let ballistic =
            Ballistic::new(state.position, state.velocity, self.ballistic.gravity()).ok()?;
        Some(Self { ballistic, time })
    }
}

/// One tick's inputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickInput {
    /// The robot state (its `time` is the tick's clock).
    pub robot: RobotState,
    /// The latest wrist F/T sample, sensor frame, bias removed, N and Nm.
    pub wrench: Wrench,
    /// Time of the wrench sample, s.
    pub wrench_time: f64,
    /// The latest object information, if any arrived (may repeat the previous one).
    pub object: Option<ObjectObservation>,
}

/// One tick's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TickOutput {
    /// Joint torques to command (gravity excluded), Nm: finite, within τ_max and the rate limit.
    pub torque: Vector7,
    /// Desired EE pose.
    pub desired_pose: Pose,
    /// Desired EE twist, m/s and rad/s.
    pub desired_twist: Twist,
    /// Active translational stiffness, N/m.
    pub stiffness: Matrix3<f64>,
    /// Damping the controller applied (6×6, N·s/m and Nm·s/rad; zero on a controller fault).
    pub damping: Matrix6<f64>,
    /// Phase after this tick.
    pub phase: Phase,
    /// Status of the last plan (Idle before the first).
    pub planner_status: PlanStatus,
    /// Largest ADMM iteration count over the six axes of the last plan.
    pub planner_iterations: u32,
    /// The controller's status.
    pub control_status: ControlStatus,
    /// Predicted catching point of the last plan, if any.
    pub catching_point: Option<CatchingPoint>,
    /// Predicted relative velocity at contact (EE minus object) of the last plan, m/s.
    pub relative_velocity: Option<Vector3<f64>>,
    /// Estimated contact force on the plate, in `O`, N.
    pub contact_force: Vector3<f64>,
    /// The desired twist was scaled down to the joint-speed bound
    /// ([`crate::capacity::PlanBoundsConfig::joint_speed_fraction`]), by this factor (1 = not scaled). In PostCatch:
    /// the KMP's time-scaling rate r (see the module docs).
    pub twist_scale: f64,
    /// KMP phase σ (time along the post-catch trajectory), s; 0 before contact.
    pub kmp_phase: f64,
    /// The impact forecast of the last plan, if the object's arrival is predicted.
    pub impact: Option<ImpactForecast>,
    /// After contact with [`LevelConfig::enabled`]: where the object is estimated to be and the
    /// plate's commanded tilt.
    pub level: Option<LevelState>,
    /// This tick as one flat, fixed-size record (for logs and shared memory).
    pub log: LogRecord,
}

/// State captured at the contact trigger.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Contact {
    time: f64,
    position: Vector3<f64>,
}

/// The catching phase machine. Owns all of its working memory.
#[derive(Debug, Clone)]
pub struct Catcher {
    config: CatcherConfig,
    replan_period: u32,
    planner: Planner<PLANNER_CAPACITY>,
    controller: CartesianImpedance,
    detector: ContactDetector,
    model: Option<(Kmp, HumanVariableStiffness)>,
    phase: Phase,
    fault: Option<FaultReason>,
    started: bool,
    last_time: f64,
    ticks_since_plan: u32,
    /// Plans solved since construction, priming included.
    plans: u32,
    /// The plan for [`CatcherConfig::expected_release`] is solved (or cannot be).
    primed: bool,
    /// Idle ticks counted for the warm-ups ([`CatcherConfig::warm_up`]).
    idle_ticks: u32,
    warm_ups: u32,
    initial: Pose,
    posture: Vector7,
    desired: Pose,
    velocity: [f64; 6],
    /// The desired acceleration fed forward, [linear; angular].
    acceleration: [f64; 6],
    /// The desired velocity ramps from `ramp.0` to `ramp.1` over one planner step from
    /// `ramp_start` (s).
    ramp: ([f64; 6], [f64; 6]),
    ramp_start: f64,
    /// Joint rates of the desired twist (the null space's velocity reference), rad/s.
    joint_velocity: Vector7,
    /// J⁺ and the null direction at this tick's configuration (`None`: singular).
    redundancy: Option<Redundancy>,
    /// The robot's joint velocity limits at this tick's joint positions (position-dependent
    /// on an FR3) and its acceleration limits.
    joint_limits: (JointBounds, JointBounds),
    contact: Option<Contact>,
    twist_scale: f64,
    slow_since: Option<f64>,
    stiffness: Matrix3<f64>,
    last_valid_pose: Pose,
    /// The fault hold's pose is one the arm had (false after a fault before any valid tick,
    /// until a tick brings a finite pose).
    hold_set: bool,
    last_object: Option<ObjectObservation>,
    kmp_phase: f64,
    kmp_rate: f64,
    impact: Option<ImpactForecast>,
    /// The contact law's scale-free impact, computed once from the configuration.
    impact_response: Option<ContactResponse>,
    leveller: level::Leveller,
}

impl Catcher {
    /// A catcher for `config` (validated here). `model` is the learned post-catch model; `VmIc`
    /// uses its KMP, `VmVic` its KMP and HVS, `FpIc` neither (it may be `None` then).
    pub fn new(
        config: CatcherConfig,
        model: Option<(Kmp, HumanVariableStiffness)>,
    ) -> Result<Self, CatcherError> {
        config.validate()?;
        if config.method != Method::FpIc && model.is_none() {
            return Err(CatcherError::MissingModel {
                method: config.method,
            });
        }
        let replan_period = config.replan_period()?;
        Ok(Self {
            config,
            replan_period,
            planner: Planner::new(config.planner).map_err(CatcherError::Planner)?,
            controller: CartesianImpedance::new(config.controller)
                .map_err(CatcherError::Controller)?,
            detector: ContactDetector::new(config.contact, UnitQuaternion::identity())?,
            model,
            phase: Phase::Idle,
            fault: None,
            started: false,
            last_time: 0.0,
            ticks_since_plan: 0,
            plans: 0,
            primed: false,
            idle_ticks: 0,
            warm_ups: 0,
            initial: Pose::default(),
            posture: Vector7::zeros(),
            desired: Pose::default(),
            velocity: [0.0; 6],
            acceleration: [0.0; 6],
            ramp: ([0.0; 6], [0.0; 6]),
            ramp_start: 0.0,
            joint_velocity: Vector7::zeros(),
            redundancy: None,
            joint_limits: JointBounds::at(&config.controller.limits, &Vector7::zeros()),
            contact: None,
            twist_scale: 1.0,
            slow_since: None,
            stiffness: Matrix3::identity() * config.pre_catch_stiffness,
            last_valid_pose: Pose::default(),
            hold_set: false,
            last_object: None,
            kmp_phase: 0.0,
            kmp_rate: 1.0,
            impact: None,
            impact_response: match &config.impact_contact {
                Some(law) => Some(ContactResponse::new(
                    law,
                    config.object.restitution.max(0.01),
                )?),
                None => None,
            },
            leveller: level::Leveller::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &CatcherConfig {
        &self.config
    }

    /// The current phase.
    pub fn phase(&self) -> Phase {
        self.phase
    }

    /// The planner's last plan, with each axis's solver report (iterations, polish rounds).
    pub fn last_plan(&self) -> &Plan {
        self.planner.last_plan()
    }

    /// Plans solved since construction, priming included: a tick that changed it planned,
    /// and [`Catcher::last_plan`] is that plan.
    pub fn plans(&self) -> u32 {
        self.plans
    }

    /// Warm-ups run since construction ([`CatcherConfig::warm_up`]); not among
    /// [`Self::plans`].
    pub fn warm_ups(&self) -> u32 {
        self.warm_ups
    }

    /// One control tick. Never panics, never allocates.
    pub fn step(&mut self, input: &TickInput, out: &mut TickOutput) -> Status {
        if self.fault.is_none()
            && let Err(reason) = self.check(input)
        {
            self.enter_fault(reason);
        }
        if self.fault.is_none() {
            self.advance(input, out);
        }
        if self.fault.is_some() && !self.hold_set {
            self.adopt_hold(&input.robot);
        }
        let (target, gains) = self.target();
        let control = self.controller.compute(&input.robot, &target, &gains);
        if self.fault.is_none()
            && let ControlStatus::Fault(f) = control.status
        {
            self.enter_fault(FaultReason::Control(f));
        }
        if input.robot.time.is_finite() && input.robot.time > self.last_time {
            self.last_time = input.robot.time;
        }
        out.torque = control.torque;
        out.desired_pose = target.pose;
        out.desired_twist = target.twist;
        out.stiffness = gains.translational;
        out.damping = control.damping;
        out.phase = self.phase;
        out.control_status = control.status;
        out.twist_scale = self.twist_scale;
        out.kmp_phase = self.kmp_phase;
        out.impact = self.impact;
        out.level = (matches!(self.phase, Phase::PostCatch | Phase::Hold)
            && self.config.level.enabled)
            .then(|| self.leveller.state());
        let plan = self.planner.last_plan();
        out.planner_status = plan.status;
        out.planner_iterations = plan.axes.iter().map(|a| a.iterations).max().unwrap_or(0);
        out.catching_point = plan.catching_point;
        out.relative_velocity = plan.catching_point.map(|c| c.relative_velocity());
        self.fill_log(input, &control, out);
        match self.fault {
            Some(reason) => Status::Fault(reason),
            None => Status::Nominal,
        }
    }

    /// Validates one tick's inputs against the configured ages and the last tick's time.
    fn check(&self, input: &TickInput) -> Result<(), FaultReason> {
        let s = &input.robot;
        s.validate().map_err(FaultReason::Input)?;
        all_finite("wrench.force", input.wrench.force.iter()).map_err(FaultReason::Input)?;
        all_finite("wrench.torque", input.wrench.torque.iter()).map_err(FaultReason::Input)?;
        crate::error::finite("wrench_time", input.wrench_time).map_err(FaultReason::Input)?;
        if self.started && s.time <= self.last_time {
            return Err(FaultReason::TimeNotIncreasing {
                previous: self.last_time,
                now: s.time,
            });
        }
        if self.started && s.time - self.last_time > self.config.max_tick_gap {
            return Err(FaultReason::TimeGap {
                previous: self.last_time,
                now: s.time,
            });
        }
        let age = s.time - input.wrench_time;
        if !(-1e-9..=self.config.wrench_max_age).contains(&age) {
            return Err(FaultReason::StaleWrench { age });
        }
        if let Some(o) = &input.object {
            crate::error::finite("object.time", o.time).map_err(FaultReason::Input)?;
        }
        let in_flight = self.phase == Phase::Idle || self.phase == Phase::PreCatch;
        if let Some(o) = input.object.as_ref().or(self.last_object.as_ref())
            && in_flight
        {
            let age = s.time - o.time;
            if !(-1e-9..=self.config.object_max_age).contains(&age) {
                return Err(FaultReason::StaleObject { age });
            }
        }
        Ok(())
    }

    fn enter_fault(&mut self, reason: FaultReason) {
        self.fault = Some(reason);
        self.phase = Phase::Fault;
        // Before the first valid tick there is no last valid pose (nor posture): the hold is
        // taken from the first finite state instead (`adopt_hold`), never the default pose.
        self.hold_set = self.started;
        self.desired = self.last_valid_pose;
        self.velocity = [0.0; 6];
        self.acceleration = [0.0; 6];
        self.joint_velocity = Vector7::zeros();
        self.stiffness = Matrix3::identity() * self.config.fault_stiffness;
    }

    /// A fault before any valid tick: hold where the arm is, with its joints as the posture,
    /// once a state with a finite pose and joint positions arrives. Until then the controller
    /// sees a non-finite state and ramps its torque to zero.
    fn adopt_hold(&mut self, s: &RobotState) {
        if s.ee_pose.is_finite() && s.q.iter().all(|x| x.is_finite()) {
            self.desired = s.ee_pose;
            self.last_valid_pose = s.ee_pose;
            self.posture = s.q;
            self.hold_set = true;
        }
    }

    /// The phase logic of a valid tick: transitions and the desired motion.
    fn advance(&mut self, input: &TickInput, out: &mut TickOutput) {
        let s = &input.robot;
        let now = s.time;
        if !self.started {
            self.start(s);
        }
        let dt = if self.started && now > self.last_time {
            now - self.last_time
        } else {
            0.0
        };
        self.started = true;
        self.last_valid_pose = s.ee_pose;
        self.redundancy = Redundancy::new(&s.jacobian);
        self.joint_limits = JointBounds::at(&self.config.controller.limits, &s.q);
        let estimate = self.detector.update(s, &input.wrench);
        out.contact_force = estimate.force;
        self.twist_scale = 1.0;
        if let Some(o) = input.object {
            self.last_object = Some(o);
        }

        if self.phase == Phase::Idle && self.last_object.is_some() {
            self.phase = Phase::PreCatch;
            self.desired = Pose::new(s.ee_pose.position, self.initial.orientation);
            self.ticks_since_plan = self.replan_period;
        }
        if (self.phase == Phase::Idle || self.phase == Phase::PreCatch) && estimate.in_contact {
            self.enter_post_catch(s);
        }
        self.acceleration = [0.0; 6];
        if self.phase == Phase::Idle && !self.warm_up(s) {
            self.prime(s);
        }
        match self.phase {
            Phase::Idle | Phase::Fault => {}
            Phase::PreCatch => self.pre_catch(s, dt),
            Phase::PostCatch => self.post_catch(s, &input.wrench, dt),
            Phase::Hold => self.level(s, &input.wrench, dt),
        }
        self.follow_in_null_space(dt);
    }

    /// The null space's references: the joint rates of the desired twist with the smallest
    /// peak ratio to the limits ([`crate::capacity::resolve`]), and the posture they integrate
    /// to, so the self-motion follows the distribution the joint-speed bounds assume instead of
    /// whatever the dynamics give.
    fn follow_in_null_space(&mut self, dt: f64) {
        if !self.config.follow_null_space {
            return;
        }
        let twist = Vector6::from_row_slice(&self.velocity);
        let limits = &self.config.controller.limits.joint.dq_max;
        self.joint_velocity = match self.redundancy.and_then(|r| r.resolve(&twist, limits)) {
            Some(r) => r.joint_rates,
            None => Vector7::zeros(),
        };
        self.posture += self.joint_velocity * dt;
    }

    /// First valid tick: the initial pose, posture and the detector's tare.
    fn start(&mut self, s: &RobotState) {
        self.initial = s.ee_pose;
        self.desired = s.ee_pose;
        self.posture = s.q;
        self.planner.reset(s.ee_pose.orientation);
        // The configuration was validated in `new`, and the orientation is finite here.
        if let Ok(d) = ContactDetector::new(self.config.contact, s.ee_pose.orientation) {
            self.detector = d;
        }
        self.controller.reset(&Vector7::zeros());
    }
    /// The controller's target and gains for the current phase.
    fn target(&self) -> (Target, Gains) {
        let k = match self.phase {
            Phase::Idle | Phase::PreCatch => Matrix3::identity() * self.config.pre_catch_stiffness,
            Phase::PostCatch | Phase::Hold => match self.config.method {
                Method::VmVic => self.stiffness,
                _ => Matrix3::identity() * self.config.pre_catch_stiffness,
            },
            Phase::Fault => Matrix3::identity() * self.config.fault_stiffness,
        };
        let (v, a) = (&self.velocity, &self.acceleration);
        let target = Target {
            pose: self.desired,
            twist: Twist {
                linear: Vector3::new(v[0], v[1], v[2]),
                angular: Vector3::new(v[3], v[4], v[5]),
            },
            acceleration: Twist {
                linear: Vector3::new(a[0], a[1], a[2]),
                angular: Vector3::new(a[3], a[4], a[5]),
            },
            posture: self.posture,
            joint_velocity: self.joint_velocity,
        };
        let mut gains = Gains::new(k);
        if self.phase != Phase::Fault {
            gains.rotational = Matrix3::identity() * self.config.rotational_stiffness;
        }
        (target, gains)
    }
}
