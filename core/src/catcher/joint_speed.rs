//! The joint-speed bound both phases share: the largest scale of a desired twist whose
//! minimum-norm joint velocity J⁺ẋ_d stays within [`CatcherConfig::joint_speed_fraction`] of
//! each joint's velocity limit.
//!
//! [`CatcherConfig::joint_speed_fraction`]: super::CatcherConfig::joint_speed_fraction

use nalgebra::{Cholesky, Vector6};

use crate::types::{RobotState, Vector7};

use super::Catcher;

/// Smallest share of the joint-speed bound left to the plan when the impact's joint-velocity
/// jump is reserved (a reserve larger than the bound must not stop the plate altogether).
const MIN_JOINT_SPEED_SHARE: f64 = 0.2;

impl Catcher {
    /// The largest factor (≤ 1) by which `twist` can be executed with its minimum-norm joint
    /// velocity J⁺ẋ within [`CatcherConfig::joint_speed_fraction`] of each joint's limit. Near a
    /// singularity (JJᵀ not positive definite) 1: the controller handles that case.
    ///
    /// [`CatcherConfig::joint_speed_fraction`]: super::CatcherConfig::joint_speed_fraction
    pub(super) fn joint_speed_scale(&self, s: &RobotState, twist: &[f64; 6]) -> f64 {
        self.joint_speed_scale_with(s, twist, &Vector7::zeros())
    }

    /// [`Self::joint_speed_scale`] such that a joint-velocity jump `jump` (rad/s) added to the
    /// scaled motion stays within the bound too: a joint the jump speeds up keeps |jump_i| free
    /// (down to [`MIN_JOINT_SPEED_SHARE`] of the bound); one it slows down keeps the bound.
    pub(super) fn joint_speed_scale_with(
        &self,
        s: &RobotState,
        twist: &[f64; 6],
        jump: &Vector7,
    ) -> f64 {
        let v = Vector6::from_row_slice(twist);
        let j = &s.jacobian;
        let Some(c) = Cholesky::new(j * j.transpose()) else {
            return 1.0;
        };
        let dq = j.transpose() * c.solve(&v);
        let limits = &self.config.controller.limits.joint.dq_max;
        let fraction = self.config.joint_speed_fraction;
        dq.iter()
            .zip(limits)
            .zip(jump.iter())
            .map(|((d, m), j)| {
                let reserve = if d * j > 0.0 { libm::fabs(*j) } else { 0.0 };
                let bound = (fraction * m - reserve).max(MIN_JOINT_SPEED_SHARE * fraction * m);
                let need = libm::fabs(*d);
                if need > bound { bound / need } else { 1.0 }
            })
            .fold(1.0_f64, f64::min)
    }
}
