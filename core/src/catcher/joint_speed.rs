//! The joint-speed bound both phases share: the largest scale of a desired twist whose joint
//! rates, resolved with the smallest peak ratio ([`crate::capacity`]), stay within a fraction
//! of each joint's velocity limit ([`PlanBoundsConfig::joint_speed_fraction`] before contact,
//! [`super::CatcherConfig::post_catch_speed_fraction`] after it).
//!
//! [`PlanBoundsConfig::joint_speed_fraction`]: crate::capacity::PlanBoundsConfig::joint_speed_fraction

use nalgebra::Vector6;

use crate::types::Vector7;

use super::Catcher;

impl Catcher {
    /// The largest factor (≤ 1) by which `twist` can be executed after contact with joint
    /// rates within [`CatcherConfig::post_catch_speed_fraction`] of the velocity limits.
    /// Near a singularity 1: the controller handles that case.
    ///
    /// [`CatcherConfig::post_catch_speed_fraction`]: super::CatcherConfig::post_catch_speed_fraction
    pub(super) fn post_catch_speed_scale(&self, twist: &[f64; 6]) -> f64 {
        self.speed_scale(
            twist,
            self.config.post_catch_speed_fraction,
            &Vector7::zeros(),
        )
    }

    /// The largest factor (≤ 1) by which `twist` can be executed before contact with joint
    /// rates within the plan's joint-speed fraction, such that a joint-velocity jump `jump`
    /// (rad/s) added to the scaled motion stays within the bound too: a joint keeps |jump_i| free on the side the
    /// jump pushes and [`crate::capacity::PlanBoundsConfig::impact_rebound`] of it on the other
    /// (down to [`crate::capacity::PlanBoundsConfig::floor`] of the bound).
    pub(super) fn joint_speed_scale_with(&self, twist: &[f64; 6], jump: &Vector7) -> f64 {
        self.speed_scale(twist, self.config.plan_bounds.joint_speed_fraction, jump)
    }

    fn speed_scale(&self, twist: &[f64; 6], fraction: f64, jump: &Vector7) -> f64 {
        let v = Vector6::from_row_slice(twist);
        let size = v.norm();
        if size == 0.0 {
            return 1.0;
        }
        let cfg = &self.config.plan_bounds;
        let bounds = self.joint_limits.0.scaled(fraction).tightened(
            &Vector7::zeros(),
            jump,
            cfg.impact_rebound,
            cfg.floor,
        );
        match self
            .redundancy
            .and_then(|r| r.capacity(&(v / size), &bounds))
        {
            Some(c) => (c.rate / size).min(1.0),
            None => 1.0,
        }
    }
}
