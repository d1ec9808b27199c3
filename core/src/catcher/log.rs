//! The flat per-tick record: [`LogRecord`] and its [`log_flags`], filled from a tick's outputs.

use nalgebra::Vector3;

use crate::control::Output;
use crate::plan::PlanStatus;

use super::{Catcher, Phase, TickInput, TickOutput};

/// Bits of [`LogRecord::flags`].
pub mod log_flags {
    /// The contact trigger had fired (PostCatch or later).
    pub const CONTACT: u32 = 1 << 0;
    /// `catch_time` and `catch_position` hold a planned catching point.
    pub const CATCHING_POINT: u32 = 1 << 1;
    /// Some joint torque was clipped to τ_max.
    pub const TORQUE_SATURATED: u32 = 1 << 2;
    /// Some joint torque was clipped by the torque-rate limit.
    pub const RATE_SATURATED: u32 = 1 << 3;
    /// The desired twist was slowed (joint-speed or keep-on-plate bound).
    pub const TWIST_SCALED: u32 = 1 << 5;
    /// The impact forecast exceeds τ_max on some joint.
    pub const IMPACT_TORQUE: u32 = 1 << 6;
    /// The catcher is in Fault.
    pub const FAULT: u32 = 1 << 7;
}

/// One tick, flat: what a log line or a shared-memory sample needs. Translational parts in
/// `O`; the orientation is held during a catch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LogRecord {
    /// Robot time, s.
    pub time: f64,
    /// Phase after the tick.
    pub phase: Phase,
    /// Status of the last plan.
    pub planner_status: PlanStatus,
    /// Largest axis iteration count of the last plan.
    pub planner_iterations: u32,
    /// [`log_flags`] bits.
    pub flags: u32,
    /// Measured EE position, m.
    pub ee_position: [f64; 3],
    /// Measured EE linear velocity, m/s.
    pub ee_velocity: [f64; 3],
    /// Desired EE position, m.
    pub desired_position: [f64; 3],
    /// Desired EE linear velocity, m/s.
    pub desired_velocity: [f64; 3],
    /// Diagonal of the 6×6 stiffness, N/m and Nm/rad.
    pub stiffness: [f64; 6],
    /// Estimated contact force on the plate (tool load removed), in `O`, N.
    pub contact_force: [f64; 3],
    /// Commanded joint torques (gravity excluded), Nm.
    pub tau: [f64; 7],
    /// The last object estimate propagated to this tick: position, m.
    pub object_position: [f64; 3],
    /// The last object estimate propagated to this tick: velocity, m/s.
    pub object_velocity: [f64; 3],
    /// Time from this tick to the planned catching point, s (with `CATCHING_POINT`).
    pub catch_time: f64,
    /// Planned catching point, m (with `CATCHING_POINT`).
    pub catch_position: [f64; 3],
    /// KMP phase σ, s.
    pub kmp_phase: f64,
    /// Desired-twist scale or post-catch rate (1 = not slowed).
    pub twist_scale: f64,
}

impl Catcher {
    /// The flat log record of this tick (from the tick's outputs, which are all set here).
    pub(super) fn fill_log(&self, input: &TickInput, control: &Output, out: &mut TickOutput) {
        let s = &input.robot;
        let finite3 = |v: &Vector3<f64>| -> [f64; 3] {
            if v.iter().all(|x| x.is_finite()) {
                [v.x, v.y, v.z]
            } else {
                [0.0; 3]
            }
        };
        let ee_velocity = if s.jacobian.iter().chain(s.dq.iter()).all(|x| x.is_finite()) {
            finite3(&(s.jacobian.fixed_rows::<3>(0) * s.dq))
        } else {
            [0.0; 3]
        };
        let mut flags = 0;
        if self.contact.is_some() {
            flags |= log_flags::CONTACT;
        }
        if control.torque_saturated {
            flags |= log_flags::TORQUE_SATURATED;
        }
        if control.rate_limited {
            flags |= log_flags::RATE_SATURATED;
        }
        if self.twist_scale < 1.0 {
            flags |= log_flags::TWIST_SCALED;
        }
        if self.impact.is_some_and(|i| i.exceeds_torque_limit) {
            flags |= log_flags::IMPACT_TORQUE;
        }
        if self.fault.is_some() {
            flags |= log_flags::FAULT;
        }
        let (catch_time, catch_position) = match out.catching_point {
            Some(c) => {
                flags |= log_flags::CATCHING_POINT;
                (c.time - self.last_time, finite3(&c.position))
            }
            None => (0.0, [0.0; 3]),
        };
        let (object_position, object_velocity) = match self.last_object {
            Some(o) => {
                let st = o.ballistic.state_at(self.last_time - o.time);
                (finite3(&st.position), finite3(&st.velocity))
            }
            None => ([0.0; 3], [0.0; 3]),
        };
        let k = control.stiffness;
        out.log = LogRecord {
            time: self.last_time,
            phase: out.phase,
            planner_status: out.planner_status,
            planner_iterations: out.planner_iterations,
            flags,
            ee_position: finite3(&s.ee_pose.position),
            ee_velocity,
            desired_position: finite3(&out.desired_pose.position),
            desired_velocity: finite3(&out.desired_twist.linear),
            stiffness: [
                k[(0, 0)],
                k[(1, 1)],
                k[(2, 2)],
                k[(3, 3)],
                k[(4, 4)],
                k[(5, 5)],
            ],
            contact_force: finite3(&out.contact_force),
            tau: [
                out.torque[0],
                out.torque[1],
                out.torque[2],
                out.torque[3],
                out.torque[4],
                out.torque[5],
                out.torque[6],
            ],
            object_position,
            object_velocity,
            catch_time,
            catch_position,
            kmp_phase: self.kmp_phase,
            twist_scale: self.twist_scale,
        };
    }
}
