//! The receding-horizon velocity-matching planner: six axis QPs re-solved every tick, and the
//! catching point they imply (paper §II-B, DESIGN §4).
//!
//! Each call to [`Planner::plan`] predicts the object's flight from its latest estimate, sets
//! the horizon to the time the object needs to reach the floor (so it shrinks as the object
//! falls; storage stays at the capacity `N` and the tail is simply not used), warm-starts each
//! axis from its previous solution shifted by the time elapsed, and solves.
//!
//! Where an axis's new problem is the tail of its last one (the same reference, and the axis
//! where its plan said it would be), the shifted plan is still optimal (Bellman): an exact
//! one (polished) is kept after O(1) work unless the bounds moved onto its rows
//! ([`AxisState::set_tail`]); otherwise it is checked against the termination criteria before
//! anything else and returned if it meets them ([`Settings::warm_check`]), two sweeps instead
//! of a polish round.
//!
//! The six solves of one plan share [`PlannerConfig::work_budget`], so a plan's time is
//! bounded by the configuration, not by the data. A solve that runs out of budget returns its
//! bound-respecting iterate (the plan is [`PlanStatus::Degraded`]) and the next plan continues
//! the iteration from it, shifted like any warm start: a cold solve that needs more than one
//! plan's budget is spread over several plans (a real-time iteration scheme).
//!
//! Axes 0–2 are the EE position in the base frame; z (axis 2) carries the height reward γ and
//! tracks the object's lowest point (centre minus radius), x and y track its centre. Axes 3–5
//! are the rotation vector of the EE orientation relative to the orientation at [`Planner::reset`]
//! (a small-angle chart, exact to second order): their reference is zero, so the rotations
//! hold unless disturbed.

#![allow(clippy::needless_range_loop)] // axis and stage loops over parallel arrays

use core::fmt;

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{InputError, all_finite, finite, non_negative, positive};
use crate::predict::{Ballistic, Crossing};
use crate::qp::{
    AxisConfig, AxisData, AxisLimits, AxisState, Info, Settings, SetupError, Weights, Workspace,
};
use crate::types::{Pose, Twist};

/// Number of planned axes: three translations and three rotations.
pub const AXES: usize = 6;

/// Planner configuration. Every field has a default from the paper or a stated choice.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlannerConfig {
    /// Planner step Δt, s. Default 1 ms (one control tick).
    pub dt: f64,
    /// Weights of x and y (paper: α = 0.15, β = 1, γ = 0).
    pub weights_horizontal: Weights,
    /// Weights of z (paper: α = 0.15, β = 1, γ = 1).
    pub weights_vertical: Weights,
    /// Weights of the rotation axes (hold: α = 0.15, β = 1, γ = 0).
    pub weights_rotation: Weights,
    /// Translational speed bound, m/s (paper: 1.0).
    pub velocity_max: f64,
    /// Translational acceleration bound, m/s² (paper: 6.0).
    pub acceleration_max: f64,
    /// Rotational speed bound, rad/s (paper: 2.5).
    pub angular_velocity_max: f64,
    /// Rotational acceleration bound, rad/s² (paper: 25.0).
    pub angular_acceleration_max: f64,
    /// Lower corner of the EE workspace box in the base frame, m. Default (0.2, −0.4, 0.15):
    /// in front of a Panda, the plate at least 15 cm above the base plane.
    pub workspace_min: [f64; 3],
    /// Upper corner of the workspace box, m. Default (0.8, 0.4, 0.9).
    pub workspace_max: [f64; 3],
    /// Largest rotation away from the reset orientation per axis, rad. Default 0.5.
    pub rotation_range: f64,
    /// Height of the floor in the base frame, m: the horizon ends when the object's lowest
    /// point gets there. Default 0 (the base plane, as the paper).
    pub floor_height: f64,
    /// Object radius, m (centre to lowest point). Default 0.0475 (the paper's ball).
    pub object_radius: f64,
    /// Work one plan may spend on its six axis solves together, in the iteration equivalents
    /// of [`Settings::work_budget`] (an ADMM iteration or check 1, a polish round 2). Before
    /// the solves, the budget is granted one polish round (2) at a time: to the vertical axis
    /// (the catch's) first, then to the other axes that have waited longest for work (the solve
    /// order breaking ties), so from 2·[`AXES`] = 12 on each axis has its round, and below each
    /// gets one at least once in five plans. Each axis in turn may then
    /// use what the axes before it left, less the grants of the axes after it, and never more
    /// than `settings.work_budget`; so a plan's solves cost at most this many units, whatever
    /// the data. An axis that runs out ends with [`crate::qp::Status::MaxIterations`] (one
    /// left without a unit keeps its shifted plan, made bound-respecting: O(T) light work),
    /// the plan is [`PlanStatus::Degraded`] and the next plan continues from the shifted
    /// iterate (see the module docs). At least 4. Default `u32::MAX` (no shared bound).
    pub work_budget: u32,
    /// Solver settings shared by the six axes. Default [`Settings::default()`] but for
    /// [`Settings::objective`], off: nothing in a plan reads an axis's objective, and its sweep
    /// would be most of the work of an axis whose plan is kept.
    pub settings: Settings,
}

impl Default for PlannerConfig {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            weights_horizontal: Weights::PAPER_XY,
            weights_vertical: Weights::PAPER_Z,
            weights_rotation: Weights::PAPER_XY,
            velocity_max: 1.0,
            acceleration_max: 6.0,
            angular_velocity_max: 2.5,
            angular_acceleration_max: 25.0,
            workspace_min: [0.2, -0.4, 0.15],
            workspace_max: [0.8, 0.4, 0.9],
            rotation_range: 0.5,
            floor_height: 0.0,
            object_radius: 0.0475,
            work_budget: u32::MAX,
            settings: Settings {
                objective: false,
                ..Settings::default()
            },
        }
    }
}

const AXIS_NAMES: [&str; AXES] = ["x", "y", "z", "rx", "ry", "rz"];

/// The order in which a plan solves the axes: the vertical one last ([`Planner::plan_with`]).
const SOLVE_ORDER: [usize; AXES] = [0, 1, 3, 4, 5, 2];

/// Supplies an axis's velocity and acceleration bounds just before the planner solves it
/// ([`Planner::plan_with`]).
pub trait AxisBoundsHook {
    /// The bounds (velocity, acceleration; m/s and m/s² or rad/s and rad/s²) for `axis`, given
    /// the velocities this tick's plan has found so far (`solved[i]`, empty for an axis not yet
    /// solved) and every axis's initial velocity v₋₁; `None` keeps the current bounds.
    fn bounds(
        &mut self,
        axis: usize,
        solved: &[&[f64]; AXES],
        initial: &[f64; AXES],
    ) -> Option<(f64, f64)>;
}

/// No hook: every axis keeps the bounds last set.
impl AxisBoundsHook for () {
    fn bounds(&mut self, _: usize, _: &[&[f64]; AXES], _: &[f64; AXES]) -> Option<(f64, f64)> {
        None
    }
}

/// Work units of one polish round ([`Settings::work_budget`]).
const POLISH_ROUND_WORK: u32 = 2;

/// Smallest [`PlannerConfig::work_budget`]: the vertical axis's polish round and one more,
/// so that every axis gets work within a bounded number of plans.
const MIN_WORK_BUDGET: u32 = 2 * POLISH_ROUND_WORK;

/// The axis whose plan is the catch's: granted work first ([`PlannerConfig::work_budget`]).
const VERTICAL: usize = 2;

impl PlannerConfig {
    /// The QP configuration of axis `i` (0–5).
    pub fn axis(&self, i: usize) -> AxisConfig {
        let (weights, limits) = if i < 3 {
            (
                if i == 2 {
                    self.weights_vertical
                } else {
                    self.weights_horizontal
                },
                AxisLimits {
                    position_min: self.workspace_min[i],
                    position_max: self.workspace_max[i],
                    velocity_max: self.velocity_max,
                    acceleration_max: self.acceleration_max,
                },
            )
        } else {
            (
                self.weights_rotation,
                AxisLimits {
                    position_min: -self.rotation_range,
                    position_max: self.rotation_range,
                    velocity_max: self.angular_velocity_max,
                    acceleration_max: self.angular_acceleration_max,
                },
            )
        };
        AxisConfig {
            weights,
            limits,
            dt: self.dt,
        }
    }

    /// Validates every field (each axis's QP configuration included).
    pub fn validate(&self) -> Result<(), PlanError> {
        positive("planner.dt", self.dt)?;
        finite("planner.floor_height", self.floor_height)?;
        non_negative("planner.object_radius", self.object_radius)?;
        positive("planner.rotation_range", self.rotation_range)?;
        all_finite("planner.workspace_min", &self.workspace_min)?;
        all_finite("planner.workspace_max", &self.workspace_max)?;
        for i in 0..AXES {
            self.axis(i).validate().map_err(|error| PlanError::Axis {
                axis: AXIS_NAMES[i],
                error,
            })?;
        }
        if self.work_budget < MIN_WORK_BUDGET {
            return Err(InputError::OutOfRange {
                field: "planner.work_budget",
                value: f64::from(self.work_budget),
                min: f64::from(MIN_WORK_BUDGET),
                max: f64::from(u32::MAX),
            }
            .into());
        }
        self.settings.validate().map_err(PlanError::Settings)?;
        Ok(())
    }
}

/// Planner setup errors.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum PlanError {
    /// A planner field is invalid.
    Invalid(InputError),
    /// The QP configuration of an axis is invalid.
    Axis {
        /// `x`, `y`, `z`, `rx`, `ry` or `rz`.
        axis: &'static str,
        /// What is wrong.
        error: SetupError,
    },
    /// The solver settings are invalid.
    Settings(SetupError),
}

impl From<InputError> for PlanError {
    fn from(e: InputError) -> Self {
        Self::Invalid(e)
    }
}

impl fmt::Display for PlanError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(e) => e.fmt(f),
            Self::Axis { axis, error } => write!(f, "axis {axis}: {error}"),
            Self::Settings(e) => write!(f, "solver settings: {e}"),
        }
    }
}

impl core::error::Error for PlanError {}

/// Where and how the plan meets the object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatchingPoint {
    /// Steps from now to contact.
    pub step: usize,
    /// Contact time t_c, s (planner clock).
    pub time: f64,
    /// Planned EE position at contact x_c, m.
    pub position: Vector3<f64>,
    /// Planned EE velocity at contact ẋ_c, m/s.
    pub velocity: Vector3<f64>,
    /// Predicted object velocity at contact, m/s.
    pub object_velocity: Vector3<f64>,
}

impl CatchingPoint {
    /// Predicted relative velocity at contact (EE minus object), m/s.
    pub fn relative_velocity(&self) -> Vector3<f64> {
        self.velocity - self.object_velocity
    }
}

/// Outcome of one planning tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum PlanStatus {
    /// No plan yet.
    #[default]
    Idle,
    /// Every axis solved.
    Planned,
    /// At least one axis did not solve (see [`Plan::axes`]); the plan holds each axis's
    /// bound-respecting best iterate, which the caller may execute or not.
    Degraded,
    /// The object's lowest point is at or below the floor: nothing left to plan.
    ObjectGone,
    /// An input was NaN, infinite or inconsistent; the previous plan is kept and not valid.
    InvalidInput(InputError),
}

/// The result of a planning tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Plan {
    /// Status.
    pub status: PlanStatus,
    /// Horizon used, steps.
    pub horizon: usize,
    /// `true` if the object reaches the floor later than the capacity allows: the horizon was
    /// cut at `N`.
    pub truncated: bool,
    /// Per-axis solver reports (x, y, z, rx, ry, rz).
    pub axes: [Info; AXES],
    /// The first planned velocity [v; ω], the command for the coming step.
    pub velocity: [f64; AXES],
    /// The catching point, if the plan meets the object within the horizon.
    pub catching_point: Option<CatchingPoint>,
}

/// The receding-horizon velocity-matching planner with horizon capacity `N`.
#[derive(Debug, Clone)]
pub struct Planner<const N: usize> {
    config: PlannerConfig,
    solvers: [AxisState<N>; AXES],
    /// One solve's scratch, lent to each axis in turn.
    workspace: Workspace<N>,
    object_velocity: [[f64; N]; 3],
    object_position: [[f64; N]; 3],
    reference_orientation: UnitQuaternion<f64>,
    last_time: Option<f64>,
    /// The object estimate and its epoch of the last plan.
    last_object: Option<(Ballistic, f64)>,
    /// Set by [`Planner::prime_with`]: the next plan's warm start is that plan shifted by the
    /// time since its object's epoch, not since the last plan.
    primed: bool,
    /// Per axis, the plans in a row it was left unsolved without a polish round's share of
    /// the work budget ([`PlannerConfig::work_budget`]).
    waited: [u8; AXES],
    plan: Plan,
}

impl<const N: usize> Planner<N> {
    /// The rotations' reference, zero at every stage: one constant in the program's read-only
    /// data, not an array in every planner.
    const ZEROS: &'static [f64; N] = &[0.0; N];

    /// A planner for `config`, validated here.
    pub fn new(config: PlannerConfig) -> Result<Self, PlanError> {
        config.validate()?;
        let solver = |i: usize| {
            AxisState::new(config.axis(i), config.settings).map_err(|error| PlanError::Axis {
                axis: AXIS_NAMES[i],
                error,
            })
        };
        Ok(Self {
            config,
            solvers: [
                solver(0)?,
                solver(1)?,
                solver(2)?,
                solver(3)?,
                solver(4)?,
                solver(5)?,
            ],
            workspace: Workspace::new(),
            object_velocity: [[0.0; N]; 3],
            object_position: [[0.0; N]; 3],
            reference_orientation: UnitQuaternion::identity(),
            last_time: None,
            last_object: None,
            primed: false,
            waited: [0; AXES],
            plan: Plan::default(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &PlannerConfig {
        &self.config
    }

    /// The solver of axis `i` (0–5), e.g. for its solution and duals.
    pub fn solver(&self, i: usize) -> Option<&AxisState<N>> {
        self.solvers.get(i)
    }

    /// Sets the velocity and acceleration bounds of axis `i` (0–5) for the following plans, e.g.
    /// from what the joint limits allow at the current configuration
    /// ([`crate::capacity`]); the configuration's bounds hold until then.
    pub fn set_rate_limits(
        &mut self,
        i: usize,
        velocity_max: f64,
        acceleration_max: f64,
    ) -> Result<(), PlanError> {
        let axis = AXIS_NAMES.get(i).copied().unwrap_or("?");
        let solver = self
            .solvers
            .get_mut(i)
            .ok_or(PlanError::Invalid(InputError::OutOfRange {
                field: "axis",
                value: i as f64,
                min: 0.0,
                max: (AXES - 1) as f64,
            }))?;
        solver
            .set_rate_limits(velocity_max, acceleration_max)
            .map_err(|error| PlanError::Axis { axis, error })
    }

    /// The last plan.
    pub fn last_plan(&self) -> &Plan {
        &self.plan
    }

    /// Starts a new catch: the rotations will hold `orientation`, and the next plan is cold.
    pub fn reset(&mut self, orientation: UnitQuaternion<f64>) {
        self.reference_orientation = orientation;
        self.last_time = None;
        self.last_object = None;
        self.primed = false;
        self.waited = [0; AXES];
        for s in &mut self.solvers {
            s.cold_start();
        }
        self.plan = Plan::default();
    }

    /// The rotation vector of `orientation` relative to the reset orientation, in `O`.
    fn rotation_vector(&self, orientation: &UnitQuaternion<f64>) -> Vector3<f64> {
        (orientation * self.reference_orientation.inverse()).scaled_axis()
    }

    /// The axis data of the last `plan` call (for exporting the same problems to other
    /// solvers). `None` before the first plan or for a bad axis index.
    pub fn axis_data(&self, i: usize, position: f64, velocity: f64) -> Option<AxisData<'_>> {
        let t = self.plan.horizon;
        if t == 0 || i >= AXES {
            return None;
        }
        let (vo, po) = if i < 3 {
            (&self.object_velocity[i][..t], &self.object_position[i][..t])
        } else {
            (&Self::ZEROS[..t], &Self::ZEROS[..t])
        };
        Some(AxisData {
            position,
            velocity,
            object_velocity: vo,
            object_position: po,
        })
    }

    /// The measured position of axis `i` as the planner sees it (translation, or the rotation
    /// vector relative to the reset orientation).
    pub fn axis_position(&self, pose: &Pose, i: usize) -> f64 {
        if i < 3 {
            pose.position[i]
        } else {
            self.rotation_vector(&pose.orientation)[i - 3]
        }
    }

    /// Plans from the EE `pose` and `twist` at time `now` (s) for an object in ballistic flight
    /// whose epoch state was estimated at `object_time` (s, same clock), with the bounds last
    /// set.
    pub fn plan(
        &mut self,
        now: f64,
        pose: &Pose,
        twist: &Twist,
        object: &Ballistic,
        object_time: f64,
    ) -> &Plan {
        self.plan_with(now, pose, twist, object, object_time, &mut ())
    }

    /// Plans, before an object is released, the catch of `object` as it will fall from its
    /// release: `object`'s epoch is the release, and the plan is solved as at that instant from
    /// the EE `pose` and `twist` (the state the catch will start from). The next plan of the
    /// catch — [`Self::plan_with`] once the object is in flight, with its own epoch — starts warm
    /// from this one, shifted by the time since that epoch, so its first tick is not cold. Call
    /// it on the ticks before the release, after [`Self::reset`] and before the catch's first
    /// plan: each call continues an unfinished solve within the work budget, and a plan that is
    /// [`PlanStatus::Planned`] needs no further call. A plan made after it in real time refuses
    /// it ([`PlanStatus::InvalidInput`], `now`).
    pub fn prime_with(
        &mut self,
        pose: &Pose,
        twist: &Twist,
        object: &Ballistic,
        bounds: &mut impl AxisBoundsHook,
    ) -> &Plan {
        self.plan_with(0.0, pose, twist, object, 0.0, bounds);
        self.primed = !matches!(self.plan.status, PlanStatus::InvalidInput(_));
        &self.plan
    }

    /// `true` while no plan has been made since [`Self::reset`] (or since the planner was made),
    /// so the next plan is cold.
    pub fn is_cold(&self) -> bool {
        self.last_time.is_none() && !self.primed
    }

    /// Plans `object` as [`Self::plan_with`] at time 0 from `pose` and `twist`, then forgets
    /// it: the planner is left as it was, and its next plan is the same to the bit as without
    /// the warm-up. Run on the ticks before a catch, it keeps the planner's code in the
    /// caches and its branch predictors trained, so that the catch's first plan costs a warm
    /// plan's time; a short flight keeps the warm-up itself cheap. Returns the warmed-up plan
    /// (for warming up what follows a plan), or `None` without planning unless the planner is
    /// cold ([`Self::is_cold`]): a warm start cannot be kept through a warm-up.
    pub fn warm_up_with(
        &mut self,
        pose: &Pose,
        twist: &Twist,
        object: &Ballistic,
        bounds: &mut impl AxisBoundsHook,
    ) -> Option<Plan> {
        if !self.is_cold() {
            return None;
        }
        // A cold plan writes the per-stage arrays it reads, the solvers' and the workspace's
        // (`AxisState::cold_start`): the rest is kept here and put back.
        let axes = self.solvers.each_ref().map(|s| s.scalars());
        let ws = self.workspace.scalars();
        let (last_object, waited, plan) = (self.last_object, self.waited, self.plan);
        self.plan_with(0.0, pose, twist, object, 0.0, bounds);
        let warmed = self.plan;
        for (s, k) in self.solvers.iter_mut().zip(&axes) {
            s.restore_scalars(k);
        }
        self.workspace.restore_scalars(&ws);
        self.last_time = None;
        self.last_object = last_object;
        self.primed = false;
        self.waited = waited;
        self.plan = plan;
        Some(warmed)
    }

    /// The solutions of `axes` from this tick's solves, indexed by axis (the others empty).
    fn solved_so_far(&self, axes: &[usize]) -> [&[f64]; AXES] {
        let mut out: [&[f64]; AXES] = [&[]; AXES];
        for &a in axes {
            if let (Some(slot), Some(s)) = (out.get_mut(a), self.solvers.get(a)) {
                *slot = s.solution();
            }
        }
        out
    }

    /// [`Self::plan`] with each axis's bounds asked of `bounds` just before that axis is
    /// solved. The axes are solved in the order x, y, rx, ry, rz, z: the vertical axis — the
    /// catch's — comes last, so its bounds can take what the other plans leave of the joint
    /// limits, and it gets what the shared work budget leaves.
    pub fn plan_with(
        &mut self,
        now: f64,
        pose: &Pose,
        twist: &Twist,
        object: &Ballistic,
        object_time: f64,
        bounds: &mut impl AxisBoundsHook,
    ) -> &Plan {
        if let Err(e) = self.check_inputs(now, pose, twist, object_time) {
            self.plan.status = PlanStatus::InvalidInput(e);
            return &self.plan;
        }
        let cfg = self.config;
        let dt = cfg.dt;
        let since = now - object_time;
        let bottom = |z: f64| z - cfg.object_radius;

        // Horizon: until the object's lowest point reaches the floor.
        let start = object.state_at(since);
        let floor_centre = cfg.floor_height + cfg.object_radius;
        if start.position.z <= floor_centre {
            self.plan.status = PlanStatus::ObjectGone;
            return &self.plan;
        }
        let to_floor = object
            .time_to_height(floor_centre, Crossing::Descending)
            .map(|t| t - since);
        let steps = match to_floor {
            Some(t) if t > 0.0 => libm::ceil(t / dt),
            _ => N as f64, // never reaches the floor (thrown up and away): plan the capacity
        };
        let truncated = steps > N as f64;
        let t = if truncated {
            N
        } else {
            (steps as usize).max(1)
        };

        // One state per step: step k gives v_o,k and, to the previous entry, p_o,k.
        for k in 0..=t {
            let s = object.state_at(since + k as f64 * dt);
            if k < t {
                for i in 0..3 {
                    self.object_velocity[i][k] = s.velocity[i];
                }
            }
            if k > 0 {
                for i in 0..3 {
                    self.object_position[i][k - 1] = s.position[i];
                }
                self.object_position[2][k - 1] = bottom(s.position.z);
            }
        }

        // Warm start: shift each axis by the steps elapsed since the last plan.
        // A primed plan was solved at its object's epoch (virtual time 0): it is `since` old.
        let shift = match (core::mem::take(&mut self.primed), self.last_time) {
            (true, _) if since >= 0.0 => libm::round(since / dt) as usize,
            (false, Some(last)) if now >= last => libm::round((now - last) / dt) as usize,
            _ => usize::MAX,
        };
        self.last_time = Some(now);
        let same_flight = self.last_object.map_or([false; 3], |(last, epoch)| {
            last.same_flight_axes(epoch, object, object_time, now)
        });
        self.last_object = Some((*object, object_time));
        let rotation = self.rotation_vector(&pose.orientation);
        let measured = [
            (pose.position.x, twist.linear.x),
            (pose.position.y, twist.linear.y),
            (pose.position.z, twist.linear.z),
            (rotation.x, twist.angular.x),
            (rotation.y, twist.angular.y),
            (rotation.z, twist.angular.z),
        ];
        let mut all_solved = true;
        let mut work_left = cfg.work_budget;
        let grants = self.grants(cfg.work_budget);
        let initial = measured.map(|m| m.1);
        for (n, &i) in SOLVE_ORDER.iter().enumerate() {
            if let Some((v, a)) = {
                let solved = self.solved_so_far(&SOLVE_ORDER[..n]);
                bounds.bounds(i, &solved, &initial)
            } {
                // A refused bound keeps the last ones (the hook's values are not trusted).
                let _ = self.solvers[i].set_rate_limits(v, a);
            }
            let solver = &mut self.solvers[i];
            // What the axes before left, less the grants of the axes after this one.
            let reserved: u32 = SOLVE_ORDER[n + 1..].iter().map(|&j| grants[j]).sum();
            let share = work_left
                .saturating_sub(reserved)
                .min(cfg.settings.work_budget);
            solver.set_work_budget(share);
            let warm = shift != usize::MAX && shift < solver.solution().len();
            if warm {
                solver.shift(shift);
            } else {
                solver.cold_start();
            }
            // The new problem is the old one's tail if the axis got where its plan said and its
            // reference is the same (the object's flight along the axis, for the translations,
            // however often its estimate is re-sent and whatever it does along the others; the
            // rotations' is zero): then the shifted plan is likely still optimal, and the solver
            // keeps it if it was exact (`AxisState::set_tail`), or checks it before polishing
            // (`Settings::warm_check`).
            let same_reference = i >= 3 || same_flight[i];
            let tail = same_reference && warm && as_planned(solver.start(), measured[i]);
            solver.set_tail(tail);
            solver.set_warm_check(cfg.settings.warm_check && tail);
            let (vo, po) = if i < 3 {
                (&self.object_velocity[i][..t], &self.object_position[i][..t])
            } else {
                (&Self::ZEROS[..t], &Self::ZEROS[..t])
            };
            let data = AxisData {
                position: measured[i].0,
                velocity: measured[i].1,
                object_velocity: vo,
                object_position: po,
            };
            let info = *solver.solve(&data, &mut self.workspace);
            work_left = work_left.saturating_sub(info.work);
            all_solved &= info.status.is_solved();
            self.waited[i] = if share < POLISH_ROUND_WORK && !info.status.is_solved() {
                self.waited[i].saturating_add(1)
            } else {
                0
            };
            self.plan.axes[i] = info;
            self.plan.velocity[i] = solver.solution().first().copied().unwrap_or(0.0);
        }
        self.plan.horizon = t;
        self.plan.truncated = truncated;
        self.plan.status = if all_solved {
            PlanStatus::Planned
        } else {
            PlanStatus::Degraded
        };
        self.plan.catching_point = self.catching_point(now, pose, object, since, t);
        &self.plan
    }

    /// The work of `budget` granted to each axis (module docs of
    /// [`PlannerConfig::work_budget`]): a polish round each while the budget lasts, the
    /// vertical axis first, then by longest wait (ties in solve order).
    fn grants(&self, budget: u32) -> [u32; AXES] {
        // Sorted by (not vertical, longest wait, solve order).
        let mut order: [(bool, u8, usize, usize); AXES] = core::array::from_fn(|n| {
            let i = SOLVE_ORDER[n];
            (i != VERTICAL, u8::MAX - self.waited[i], n, i)
        });
        order.sort_unstable();
        let mut grants = [0; AXES];
        let mut left = budget;
        for (.., i) in order {
            if left < POLISH_ROUND_WORK {
                break;
            }
            grants[i] = POLISH_ROUND_WORK;
            left -= POLISH_ROUND_WORK;
        }
        grants
    }

    fn check_inputs(
        &self,
        now: f64,
        pose: &Pose,
        twist: &Twist,
        object_time: f64,
    ) -> Result<(), InputError> {
        finite("now", now)?;
        finite("object_time", object_time)?;
        if !pose.is_finite() {
            return Err(InputError::NonFinite { field: "pose" });
        }
        all_finite("twist.linear", twist.linear.iter())?;
        all_finite("twist.angular", twist.angular.iter())?;
        if let Some(last) = self.last_time
            && now < last
        {
            return Err(InputError::OutOfRange {
                field: "now",
                value: now,
                min: last,
                max: f64::MAX,
            });
        }
        Ok(())
    }

    /// The first step k at which the planned plate height reaches the object's lowest point.
    fn catching_point(
        &self,
        now: f64,
        pose: &Pose,
        object: &Ballistic,
        since: f64,
        t: usize,
    ) -> Option<CatchingPoint> {
        let dt = self.config.dt;
        let v: [&[f64]; 3] = [
            self.solvers[0].solution(),
            self.solvers[1].solution(),
            self.solvers[2].solution(),
        ];
        let mut p = pose.position;
        for k in 0..t {
            let vel = Vector3::new(v[0][k], v[1][k], v[2][k]);
            p += vel * dt;
            if p.z >= self.object_position[2][k] {
                let step = k + 1;
                return Some(CatchingPoint {
                    step,
                    time: now + step as f64 * dt,
                    position: p,
                    velocity: vel,
                    object_velocity: object.state_at(since + step as f64 * dt).velocity,
                });
            }
        }
        None
    }
}

/// `true` if an axis whose shifted plan starts from (p, v) (`AxisState::start`) is at `now`,
/// to rounding.
fn as_planned((p, v): (f64, f64), now: (f64, f64)) -> bool {
    let close = |a: f64, b: f64| libm::fabs(a - b) <= 1e-9 * (1.0 + libm::fabs(b));
    close(p, now.0) && close(v, now.1)
}
