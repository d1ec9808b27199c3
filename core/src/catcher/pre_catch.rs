//! PreCatch: the velocity-matching plan with bounds from the arm, the desired motion ramped
//! between plans, and the joint-speed bound before contact.

use nalgebra::{UnitQuaternion, Vector3};

use crate::capacity::{
    JointBounds, PlanBoundsConfig, Redundancy, reserved_bounds, vertical_bounds,
};
use crate::plan::{AXES, AxisBoundsHook, PlanStatus};
use crate::qp::fmax;
use crate::types::{RobotState, Twist, Vector7};

use super::{Catcher, Method, Phase};

impl Catcher {
    /// One PreCatch tick: re-plan every `replan_period` ticks (for `FpIc`, only the impact
    /// forecast), ramp the desired velocity towards the plan's, bound the joint speed, and
    /// integrate the desired pose over `dt` (s).
    pub(super) fn pre_catch(&mut self, s: &RobotState, dt: f64) {
        if self.config.method == Method::FpIc {
            self.desired = self.initial;
            if self.ticks_since_plan >= self.replan_period {
                self.ticks_since_plan = 0;
                self.impact = self.forecast_at_rest(s);
            }
            self.ticks_since_plan = self.ticks_since_plan.saturating_add(1);
            return;
        }
        let step = self.config.planner.dt;
        if self.ticks_since_plan >= self.replan_period {
            self.ticks_since_plan = 0;
            if let Some(o) = self.last_object {
                let hook = self.arm_bounds();
                // Planned from the desired state: the impedance law lags the plan (docs/decisions.md).
                let v = &self.velocity;
                let commanded = Twist {
                    linear: Vector3::new(v[0], v[1], v[2]),
                    angular: Vector3::new(v[3], v[4], v[5]),
                };
                let (pose, ball) = (self.desired, o.ballistic);
                let plan = *match hook {
                    Some(mut h) => self
                        .planner
                        .plan_with(s.time, &pose, &commanded, &ball, o.time, &mut h),
                    None => self.planner.plan(s.time, &pose, &commanded, &ball, o.time),
                };
                self.plans = self.plans.wrapping_add(1);
                let next = match plan.status {
                    PlanStatus::Planned | PlanStatus::Degraded => plan.velocity,
                    // Nothing left to plan (the object is gone, or an input is bad): brake to
                    // rest within the acceleration bounds, never in one step.
                    _ => self.braking_step(),
                };
                self.impact = plan.catching_point.and_then(|c| {
                    let object = o.ballistic.state_at(c.time - o.time).position;
                    self.forecast(s, &(c.object_velocity - c.velocity), &(object - c.position))
                });
                self.ramp = (self.velocity, next);
                self.ramp_start = s.time;
            }
        }
        // The plan's velocities hold for one planner step each; the desired velocity moves
        // linearly from one to the next over the step, reaching it on the step's last tick
        // (each tick's command holds for one control period), and that slope is the
        // acceleration fed forward.
        let period = self.config.controller.period;
        let elapsed = s.time - self.ramp_start + period;
        let progress = (elapsed / step).clamp(0.0, 1.0);
        let moving = elapsed <= step + 1e-9;
        let previous = self.velocity;
        for k in 0..6 {
            let (from, to) = (self.ramp.0[k], self.ramp.1[k]);
            self.velocity[k] = from + (to - from) * progress;
            self.acceleration[k] = if moving { (to - from) / step } else { 0.0 };
        }
        let scale = self.limit_joint_speed();
        for a in &mut self.acceleration {
            *a *= scale;
        }
        self.ticks_since_plan = self.ticks_since_plan.saturating_add(1);
        // Trapezoidal integration of the ramp.
        let v = |k: usize| 0.5 * (previous[k] + self.velocity[k]);
        let lin = Vector3::new(v(0), v(1), v(2));
        let ang = Vector3::new(v(3), v(4), v(5));
        self.desired.position += lin * dt;
        self.desired.orientation =
            UnitQuaternion::from_scaled_axis(ang * dt) * self.desired.orientation;
    }

    /// An Idle tick with [`super::CatcherConfig::expected_release`] set: the plan for an object
    /// let go there, from the pose PreCatch will start at (the measured position, the held
    /// orientation) and at rest, with the arm's bounds as the first plan will take them, and
    /// its impact forecast (reported in Idle as the announced drop's). Idle stops priming once
    /// a plan is solved with its own forecast's bounds, or when the release point is no flight
    /// (at or below the floor).
    pub(super) fn prime(&mut self, s: &RobotState) {
        let Some(release) = self.config.expected_release else {
            return;
        };
        if self.primed || self.config.method == Method::FpIc || self.last_object.is_some() {
            return;
        }
        let Ok(ball) = crate::predict::Ballistic::free_fall(Vector3::from(release)) else {
            self.primed = true;
            return;
        };
        let pose = crate::types::Pose::new(s.ee_pose.position, self.initial.orientation);
        let rest = Twist::default();
        // The bounds take the impact's joint-velocity jump from the last prime's forecast, as a
        // plan in flight does from the last plan's.
        let consistent = self.impact.is_some();
        let plan = *match self.arm_bounds() {
            Some(mut h) => self.planner.prime_with(&pose, &rest, &ball, &mut h),
            None => self.planner.prime_with(&pose, &rest, &ball, &mut ()),
        };
        self.plans = self.plans.wrapping_add(1);
        // The forecast of the announced drop (its epoch, the release, is at time 0).
        self.impact = plan.catching_point.and_then(|c| {
            let object = ball.state_at(c.time).position;
            self.forecast(s, &(c.object_velocity - c.velocity), &(object - c.position))
        });
        self.primed = match plan.status {
            PlanStatus::Planned => consistent || self.impact.is_none(),
            PlanStatus::Degraded => false,
            _ => true,
        };
    }

    /// Sets the planner's bounds of the axes other than z from the joint limits at the measured
    /// configuration ([`reserved_bounds`]) and returns the hook that bounds z from what their
    /// plans leave; `None` at a singular configuration, which keeps the last bounds.
    fn arm_bounds(&mut self) -> Option<ArmBounds> {
        let (others, hook) = self.arm_limits()?;
        for k in [0, 1, 3, 4, 5] {
            if let Some(&(v, a)) = others.get(k) {
                // Positive and finite by construction; a refusal keeps the last bounds.
                let _ = self.planner.set_rate_limits(k, v, a);
            }
        }
        Some(hook)
    }

    /// What [`Self::arm_bounds`] sets, the bounds of the axes other than z (z's entry unused),
    /// and its hook, without setting them.
    fn arm_limits(&self) -> Option<([(f64, f64); 6], ArmBounds)> {
        let cfg = self.config.plan_bounds;
        let arm = self.redundancy?;
        let (speed, acceleration) = self.joint_limits;
        let b = reserved_bounds(&arm, &speed, &acceleration, &cfg)?;
        let caps = self.rate_caps();
        let mut others = caps;
        for k in [0, 1, 3, 4, 5] {
            if let (Some(o), Some(&c)) = (others.get_mut(k), caps.get(k)) {
                *o = feasible(
                    b.velocity[k],
                    b.acceleration[k],
                    c,
                    self.velocity[k],
                    self.config.planner.dt,
                );
            }
        }
        let v_now = self.velocity[2];
        let hook = ArmBounds {
            arm,
            speed,
            acceleration,
            config: cfg,
            jump: self
                .impact
                .map_or(Vector7::zeros(), |i| i.joint_velocity_change),
            caps: caps[2],
            v_now,
            dt: self.config.planner.dt,
            others: None,
        };
        Some((others, hook))
    }

    /// An Idle tick's warm-up ([`super::CatcherConfig::warm_up`]): a short catch planned
    /// from where the arm is, with its bounds and forecast, then forgotten
    /// ([`crate::plan::Planner::warm_up_with`]), so that the first real plan finds the code
    /// warm and plans as without it. Every planner period while the planner is cold; before a
    /// prime, on the first Idle tick only (the prime then warms it). `true` if it warmed.
    pub(super) fn warm_up(&mut self, s: &RobotState) -> bool {
        if !self.config.warm_up
            || self.config.method == Method::FpIc
            || self.last_object.is_some()
            || !self.planner.is_cold()
        {
            return false;
        }
        let tick = self.idle_ticks;
        self.idle_ticks = self.idle_ticks.wrapping_add(1);
        let priming = self.config.expected_release.is_some() && !self.primed;
        let due = if priming {
            tick == 0
        } else {
            tick.is_multiple_of(self.replan_period)
        };
        if !due {
            return false;
        }
        let pose = crate::types::Pose::new(s.ee_pose.position, self.initial.orientation);
        let Some(ball) = warm_up_flight(&pose.position, &self.config.planner) else {
            return false;
        };
        let rest = Twist::default();
        let plan = match self.arm_limits() {
            Some((others, mut hook)) => {
                hook.others = Some(others);
                self.planner.warm_up_with(&pose, &rest, &ball, &mut hook)
            }
            None => self.planner.warm_up_with(&pose, &rest, &ball, &mut ()),
        };
        self.warm_ups = self.warm_ups.wrapping_add(u32::from(plan.is_some()));
        // The forecast that follows a plan; its figures are not kept.
        if let Some(c) = plan.and_then(|p| p.catching_point) {
            let object = ball.state_at(c.time).position;
            let _ = self.forecast(s, &(c.object_velocity - c.velocity), &(object - c.position));
        }
        true
    }

    /// The velocity one planner step of braking at each axis's acceleration bound leaves.
    fn braking_step(&self) -> [f64; 6] {
        let dt = self.config.planner.dt;
        let mut next = self.velocity;
        for (k, v) in next.iter_mut().enumerate() {
            let a = self
                .planner
                .solver(k)
                .map_or(0.0, |s| s.config().limits.acceleration_max);
            *v -= v.clamp(-a * dt, a * dt);
        }
        next
    }

    /// Per axis, the velocity and acceleration caps: the planner's configured bounds and the
    /// robot's Cartesian limits at the speed fraction.
    fn rate_caps(&self) -> [(f64, f64); 6] {
        let (c, p) = (
            &self.config.controller.limits.cartesian,
            &self.config.planner,
        );
        let f = self.config.plan_bounds.joint_speed_fraction;
        let lin = (
            p.velocity_max.min(f * c.translational_velocity),
            p.acceleration_max.min(c.translational_acceleration),
        );
        let ang = (
            p.angular_velocity_max.min(f * c.rotational_velocity),
            p.angular_acceleration_max.min(c.rotational_acceleration),
        );
        [lin, lin, lin, ang, ang, ang]
    }

    /// Scales the desired twist (and so the acceleration fed forward) down to the joint-speed
    /// bound ([`Self::joint_speed_scale_with`]) and returns the factor. Before contact the
    /// bound keeps the forecast impact's joint-velocity jump free
    /// ([`ImpactForecast::joint_velocity_change`]): the plate must still be within the joint
    /// limits after the impact has pushed it. With the plan bounded by the arm this is a
    /// safety net that rarely acts.
    ///
    /// [`ImpactForecast::joint_velocity_change`]: super::ImpactForecast::joint_velocity_change
    fn limit_joint_speed(&mut self) -> f64 {
        let jump = match (self.phase, self.impact) {
            (Phase::PreCatch, Some(i)) => i.joint_velocity_change,
            _ => Vector7::zeros(),
        };
        let scale = self.joint_speed_scale_with(&self.velocity, &jump);
        if scale < 1.0 {
            for x in &mut self.velocity {
                *x *= scale;
            }
            self.twist_scale = self.twist_scale.min(scale);
        }
        scale
    }
}

/// The vertical axis's bounds from the arm, computed when the planner reaches z: the joint
/// rates the other axes' plans take (bounded by each axis's largest speed and speed change
/// over its plan, resolved by J⁺) and the impact's jump come off the joint limits, and z gets
/// the rest ([`vertical_bounds`]).
#[derive(Debug, Clone, Copy)]
struct ArmBounds {
    arm: Redundancy,
    /// The joint velocity and acceleration limits at the configuration.
    speed: JointBounds,
    acceleration: JointBounds,
    config: PlanBoundsConfig,
    jump: Vector7,
    /// z's velocity and acceleration caps.
    caps: (f64, f64),
    /// z's velocity last commanded.
    v_now: f64,
    /// Planner step, s.
    dt: f64,
    /// The other axes' bounds, for a plan that must not set them beforehand (a warm-up's);
    /// `None` where [`Catcher::arm_bounds`] has set them.
    others: Option<[(f64, f64); 6]>,
}

/// Planner steps of a warm-up's flight ([`Catcher::warm_up`]).
const WARM_UP_STEPS: f64 = 32.0;

/// A warm-up's flight: an object 10 cm above `position` and 1 cm off it, thrown down so
/// that it reaches the floor in [`WARM_UP_STEPS`] planner steps; `None` if the numbers
/// are not finite.
fn warm_up_flight(
    position: &Vector3<f64>,
    planner: &crate::plan::PlannerConfig,
) -> Option<crate::predict::Ballistic> {
    let start = position + Vector3::new(0.01, -0.01, 0.1);
    let t = WARM_UP_STEPS * planner.dt;
    let floor = planner.floor_height + planner.object_radius;
    let g = crate::predict::GRAVITY;
    // start_z + u t + ½ g_z t² = floor.
    let u = (floor - start.z - 0.5 * g.z * t * t) / t;
    crate::predict::Ballistic::new(start, Vector3::new(0.0, 0.0, u), g).ok()
}

impl AxisBoundsHook for ArmBounds {
    fn bounds(
        &mut self,
        axis: usize,
        solved: &[&[f64]; AXES],
        initial: &[f64; AXES],
    ) -> Option<(f64, f64)> {
        if axis != 2 {
            return self.others.and_then(|o| o.get(axis).copied());
        }
        // Each axis's largest speed and speed change over its plan, times its J⁺ column: an
        // upper bound of the joint rates the plans take together (triangle inequality), at
        // O(T) instead of O(7·T) per axis.
        let (mut used_v, mut used_a) = (Vector7::zeros(), Vector7::zeros());
        for a in [0, 1, 3, 4, 5] {
            let (mut peak_v, mut peak_dv) = (0.0_f64, 0.0_f64);
            let mut before = initial[a];
            for &v in solved[a] {
                peak_v = fmax(peak_v, libm::fabs(v));
                peak_dv = fmax(peak_dv, libm::fabs(v - before));
                before = v;
            }
            let column = self.arm.pseudo_inverse().column(a).abs();
            used_v += column * peak_v;
            used_a += column * (peak_dv / self.dt);
        }
        let (v, a) = vertical_bounds(
            &self.arm,
            &self.speed,
            &self.acceleration,
            &self.config,
            &used_v,
            &used_a,
            &self.jump,
        )?;
        Some(feasible(v, a, self.caps, self.v_now, self.dt))
    }
}

/// Bounds `(v, a)` within `caps` (velocity, acceleration), the velocity bound kept at least the
/// speed a plate moving at `v_now` can brake to within one planner step `dt`, so the plan stays
/// feasible from the velocity last commanded.
fn feasible(v: f64, a: f64, caps: (f64, f64), v_now: f64, dt: f64) -> (f64, f64) {
    let a = a.min(caps.1);
    let v = v.min(caps.0).max(libm::fabs(v_now) - a * dt + 1e-9);
    (v, a)
}
