//! PostCatch: entering it at the contact trigger, following the KMP with a time scaling, and
//! the transition to Hold.

use nalgebra::Vector3;

use crate::learn::{HumanVariableStiffness, kmp};
use crate::types::{Pose, RobotState};

use super::{Catcher, Contact, Method, Phase};

/// Step of the finite difference that gives the KMP's acceleration, s.
const KMP_ACCELERATION_STEP: f64 = 2e-3;

impl Catcher {
    /// The contact trigger: record the contact state, adapt the KMP at the measured contact
    /// position and velocity, and set the desired pose (the contact position; for `FpIc`, the
    /// initial pose).
    pub(super) fn enter_post_catch(&mut self, s: &RobotState) {
        self.phase = Phase::PostCatch;
        self.kmp_phase = 0.0;
        self.kmp_rate = 1.0;
        let position = s.ee_pose.position;
        self.contact = Some(Contact {
            time: s.time,
            position,
        });
        self.velocity = [0.0; 6];
        self.slow_since = None;
        if let Some((kmp, _)) = &mut self.model {
            let point = kmp::CatchingPoint {
                position,
                velocity: s.ee_twist().linear,
            };
            // Finite by the tick's validation; on failure the KMP keeps its last adaptation.
            let _ = kmp.adapt(&point);
        }
        self.desired = match self.config.method {
            Method::FpIc => self.initial,
            _ => Pose::new(position, self.initial.orientation),
        };
    }

    /// One PostCatch tick: follow the KMP at the time-scaling rate (catcher module docs), take the HVS
    /// stiffness (`VmVic`), and enter Hold once the EE has been slow for `hold_time`.
    pub(super) fn post_catch(&mut self, s: &RobotState, dt: f64) {
        let Some(contact) = self.contact else {
            return;
        };
        let method = self.config.method;
        if method != Method::FpIc
            && let Some((kmp, hvs)) = &self.model
        {
            if let (Ok(k), Ok(ahead)) = (
                kmp.evaluate(self.kmp_phase),
                kmp.evaluate(self.kmp_phase + KMP_ACCELERATION_STEP),
            ) {
                let (mut position, mut velocity, mut ahead_velocity) =
                    (k.position, k.velocity, ahead.velocity);
                if !self.config.kmp_lateral {
                    position.x = contact.position.x;
                    position.y = contact.position.y;
                    velocity.x = 0.0;
                    velocity.y = 0.0;
                    ahead_velocity.x = 0.0;
                    ahead_velocity.y = 0.0;
                }
                let acceleration = (ahead_velocity - velocity) / KMP_ACCELERATION_STEP;
                let rate = self.post_catch_rate(s, &velocity, &acceleration, dt);
                self.kmp_rate = rate;
                self.kmp_phase += rate * dt;
                self.desired.position = position;
                let v = velocity * rate;
                self.velocity = [v.x, v.y, v.z, 0.0, 0.0, 0.0];
                self.twist_scale = rate;
            }
            if method == Method::VmVic {
                let d = HumanVariableStiffness::relative_distance(
                    &s.ee_pose.position,
                    &contact.position,
                    &-Vector3::z(),
                );
                if let Ok(k) = hvs.evaluate(d) {
                    self.stiffness = k.stiffness;
                }
            }
        }
        let speed = s.ee_twist().linear.norm();
        if speed < self.config.hold_speed {
            let since = *self.slow_since.get_or_insert(s.time);
            if s.time - since >= self.config.hold_time {
                self.phase = Phase::Hold;
                self.velocity = [0.0; 6];
            }
        } else {
            self.slow_since = None;
        }
    }

    /// The post-catch time-scaling rate for the KMP velocity `v` and acceleration `a` at the
    /// current phase (catcher module docs): joint-speed bound, recovery slew, keep-on-plate bound.
    fn post_catch_rate(&self, s: &RobotState, v: &Vector3<f64>, a: &Vector3<f64>, dt: f64) -> f64 {
        /// The phase always advances (a rate of zero would stop the catch for good).
        const MIN_RATE: f64 = 0.05;
        let twist = [v.x, v.y, v.z, 0.0, 0.0, 0.0];
        let speed_bound = self.joint_speed_scale(s, &twist);
        let r = self.kmp_rate;
        let mut next = (r + self.config.rate_recovery * dt).min(1.0);
        if dt > 0.0 {
            // Desired vertical acceleration under the scaling: ṙ·v_z + r²·a_z ≥ −a_max.
            let a_max = self.config.max_downward_acceleration;
            let slack = a_max + r * r * a.z;
            if v.z < -1e-6 {
                next = next.min(r + dt * slack / -v.z);
            } else if v.z > 1e-6 && slack > 0.0 {
                next = next.max(r - dt * slack / v.z);
            }
            if a.z < 0.0 {
                next = next.min(libm::sqrt(a_max / -a.z));
            }
        }
        next.min(speed_bound).clamp(MIN_RATE, 1.0)
    }
}
