//! PreCatch: the velocity-matching plan, the desired pose integrated from it, and the
//! joint-speed bound before contact.

use nalgebra::{UnitQuaternion, Vector3};

use crate::plan::PlanStatus;
use crate::types::{RobotState, Twist, Vector7};

use super::{Catcher, Method, Phase};

impl Catcher {
    /// One PreCatch tick: re-plan every `replan_period` ticks (for `FpIc`, only the impact
    /// forecast), bound the joint speed, and integrate the desired pose over `dt` (s).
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
        if self.ticks_since_plan >= self.replan_period {
            self.ticks_since_plan = 0;
            if let Some(o) = self.last_object {
                // Planned from the desired state: the impedance law lags the plan (docs/decisions.md).
                let v = &self.velocity;
                let commanded = Twist {
                    linear: Vector3::new(v[0], v[1], v[2]),
                    angular: Vector3::new(v[3], v[4], v[5]),
                };
                let plan =
                    self.planner
                        .plan(s.time, &self.desired, &commanded, &o.ballistic, o.time);
                self.velocity = match plan.status {
                    PlanStatus::Planned | PlanStatus::Degraded => plan.velocity,
                    _ => [0.0; 6],
                };
                let relative = plan.catching_point.map(|c| c.object_velocity - c.velocity);
                self.impact = relative.and_then(|v| self.forecast(s, &v));
            }
        }
        self.limit_joint_speed(s);
        self.ticks_since_plan = self.ticks_since_plan.saturating_add(1);
        let v = Vector3::new(self.velocity[0], self.velocity[1], self.velocity[2]);
        let w = Vector3::new(self.velocity[3], self.velocity[4], self.velocity[5]);
        self.desired.position += v * dt;
        self.desired.orientation =
            UnitQuaternion::from_scaled_axis(w * dt) * self.desired.orientation;
    }

    /// Scales the desired twist down to the joint-speed bound ([`Self::joint_speed_scale`]).
    /// Before contact the bound keeps the forecast impact's joint-velocity jump free
    /// ([`ImpactForecast::joint_velocity_change`]): the plate must still be within the joint
    /// limits after the impact has pushed it.
    ///
    /// [`ImpactForecast::joint_velocity_change`]: super::ImpactForecast::joint_velocity_change
    fn limit_joint_speed(&mut self, s: &RobotState) {
        let jump = match (self.phase, self.impact) {
            (Phase::PreCatch, Some(i)) => i.joint_velocity_change,
            _ => Vector7::zeros(),
        };
        let scale = self.joint_speed_scale_with(s, &self.velocity, &jump);
        if scale < 1.0 {
            for x in &mut self.velocity {
                *x *= scale;
            }
            self.twist_scale = self.twist_scale.min(scale);
        }
    }
}
