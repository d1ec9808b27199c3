//! PostCatch: entering it at the contact trigger, following the KMP with a time scaling, and
//! the transition to Hold; the Hold tick.

use nalgebra::Vector3;

use crate::learn::{HumanVariableStiffness, kmp};
use crate::types::{Pose, RobotState, Wrench};

use super::{Catcher, Contact, Method, Phase};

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
        // The desired velocity starts where the plate is: the time scaling keeps it continuous.
        let v = s.ee_twist().linear;
        self.velocity = if self.config.kmp_lateral {
            [v.x, v.y, v.z, 0.0, 0.0, 0.0]
        } else {
            [0.0, 0.0, v.z, 0.0, 0.0, 0.0]
        };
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
        self.leveller = super::level::Leveller::new(&self.initial.orientation);
    }

    /// One PostCatch tick: follow the KMP at the time-scaling rate (catcher module docs), take the HVS
    /// stiffness (`VmVic`), and enter Hold once the EE has been slow for `hold_time`.
    pub(super) fn post_catch(&mut self, s: &RobotState, wrench: &Wrench, dt: f64) {
        let Some(contact) = self.contact else {
            return;
        };
        let method = self.config.method;
        if method != Method::FpIc
            && let Some((kmp, hvs)) = &self.model
        {
            if let Ok(k) = kmp.evaluate(self.kmp_phase) {
                let (mut position, mut velocity) = (k.position, k.velocity);
                if !self.config.kmp_lateral {
                    position.x = contact.position.x;
                    position.y = contact.position.y;
                    velocity.x = 0.0;
                    velocity.y = 0.0;
                }
                let rate = self.post_catch_rate(&velocity, dt);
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
        self.level(s, wrench, dt);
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

    /// After contact (PostCatch and Hold), with levelling on: the desired orientation steers the
    /// plate to keep the object on it ([`super::level`]); Hold keeps the desired position.
    pub(super) fn level(&mut self, s: &RobotState, wrench: &Wrench, dt: f64) {
        let config = self.config.level;
        if !config.enabled {
            return;
        }
        let weight = self.config.object.object_mass * super::STANDARD_GRAVITY;
        self.desired.orientation = self.leveller.update(
            &config,
            s,
            wrench,
            weight,
            self.config.rotational_stiffness,
            dt,
        );
    }

    /// The post-catch time-scaling rate for the KMP velocity `v` at the current phase (catcher
    /// module docs): the desired vertical velocity r·v_z moves from the last one by at most
    /// [`CatcherConfig::max_downward_acceleration`]·dt downwards (the object rests on the plate
    /// by gravity alone) and by at most the arm's vertical acceleration capacity·dt upwards
    /// (braking harder than the joints can follow only excites the arm), within the joint-speed
    /// bound and the recovery slew.
    ///
    /// [`CatcherConfig::max_downward_acceleration`]: super::CatcherConfig::max_downward_acceleration
    fn post_catch_rate(&self, v: &Vector3<f64>, dt: f64) -> f64 {
        /// The phase always advances (a rate of zero would stop the catch for good).
        const MIN_RATE: f64 = 0.05;
        let twist = [v.x, v.y, v.z, 0.0, 0.0, 0.0];
        let speed_bound = self.post_catch_speed_scale(&twist);
        let mut next = (self.kmp_rate + self.config.rate_recovery * dt).min(1.0);
        let (mut lower, mut upper) = (MIN_RATE, next.min(speed_bound));
        if dt > 0.0 && libm::fabs(v.z) > 1e-6 {
            let down = self.config.max_downward_acceleration * dt;
            let up = self.vertical_acceleration_capacity() * dt;
            // r·v_z within [previous − down, previous + up].
            let (a, b) = (
                (self.velocity[2] - down) / v.z,
                (self.velocity[2] + up) / v.z,
            );
            let (lo, hi) = if v.z > 0.0 { (a, b) } else { (b, a) };
            upper = upper.min(hi);
            lower = lower.max(lo);
        }
        // Keeping the object on the plate and the joint speeds come before the braking bound.
        next = next.min(upper).max(lower.min(upper));
        next.clamp(MIN_RATE, 1.0)
    }

    /// The largest upward plate acceleration within the joint acceleration limits at the
    /// measured configuration (plan bounds' fraction), m/s²; the downward bound if singular.
    fn vertical_acceleration_capacity(&self) -> f64 {
        let up = nalgebra::Vector6::new(0.0, 0.0, 1.0, 0.0, 0.0, 0.0);
        let bounds = self
            .joint_limits
            .1
            .scaled(self.config.plan_bounds.joint_acceleration_fraction);
        self.redundancy
            .and_then(|r| r.capacity(&up, &bounds))
            .map_or(self.config.max_downward_acceleration, |c| c.rate)
    }
}
