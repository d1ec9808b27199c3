//! The limits a Franka arm enforces, with their sources.
//!
//! The robot aborts a motion (a "reflex") when a command or the resulting motion violates these
//! limits, so a controller must stay inside them with margin. Values are those published by
//! Franka Robotics in the FCI documentation, "Robot and interface specifications" (section
//! "Limits for Panda" and "Limits for Franka Research 3"); the Panda values are also the
//! `kMax*` constants of libfranka's `rate_limiting.h`.
//!
//! The planning limits of the paper (1.0 m/s, 6 m/s² …) are tighter choices of the planner and
//! live with it, not here.

use crate::types::{JOINTS, Vector7};

/// The control period of the Franka Control Interface, s (1 kHz).
pub const CONTROL_PERIOD: f64 = 1e-3;

/// Consecutive lost command packets after which the robot aborts the motion
/// (FCI documentation, "Minimum system and network requirements").
pub const MAX_CONSECUTIVE_LOST_PACKETS: u32 = 20;

/// Which arm the limits describe.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RobotModel {
    /// Franka Emika Panda (FER), FCI v5 and earlier.
    #[default]
    Panda,
    /// Franka Research 3 (FR3).
    Fr3,
}

/// Per-joint limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointLimits {
    /// Lower joint position limit, rad.
    pub q_min: [f64; JOINTS],
    /// Upper joint position limit, rad.
    pub q_max: [f64; JOINTS],
    /// Joint velocity limit (symmetric), rad/s.
    pub dq_max: [f64; JOINTS],
    /// Joint acceleration limit (symmetric), rad/s².
    pub ddq_max: [f64; JOINTS],
    /// Joint jerk limit (symmetric), rad/s³.
    pub dddq_max: [f64; JOINTS],
    /// Joint torque limit (symmetric), Nm.
    pub tau_max: [f64; JOINTS],
    /// Joint torque-rate limit (symmetric), Nm/s.
    pub dtau_max: [f64; JOINTS],
}

/// Limits on the end-effector and elbow motion.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CartesianLimits {
    /// Translational velocity, m/s.
    pub translational_velocity: f64,
    /// Translational acceleration, m/s².
    pub translational_acceleration: f64,
    /// Translational jerk, m/s³.
    pub translational_jerk: f64,
    /// Rotational velocity, rad/s.
    pub rotational_velocity: f64,
    /// Rotational acceleration, rad/s².
    pub rotational_acceleration: f64,
    /// Rotational jerk, rad/s³.
    pub rotational_jerk: f64,
    /// Elbow velocity, rad/s.
    pub elbow_velocity: f64,
    /// Elbow acceleration, rad/s².
    pub elbow_acceleration: f64,
    /// Elbow jerk, rad/s³.
    pub elbow_jerk: f64,
}

/// Position-dependent joint velocity limits: near a position limit the velocity towards it is
/// limited to what the joint can brake from before reaching it,
/// `upper(q) = min(dq_max, max(0, −offset + √(2·deceleration·(q_max − q))))` and symmetrically
/// below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VelocityEnvelope {
    /// Velocity offset per joint, rad/s.
    pub offset: [f64; JOINTS],
    /// Deceleration limit per joint, rad/s².
    pub deceleration: [f64; JOINTS],
}

/// The complete limits table of one arm.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotLimits {
    /// The arm.
    pub model: RobotModel,
    /// Joint-space limits.
    pub joint: JointLimits,
    /// The position-dependent joint velocity limits the robot enforces, if any.
    pub velocity_envelope: Option<VelocityEnvelope>,
    /// Cartesian limits.
    pub cartesian: CartesianLimits,
    /// Where the numbers come from.
    pub source: &'static str,
}

/// Which limit a value broke.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LimitKind {
    /// Joint position outside `[q_min, q_max]`.
    Position,
    /// |dq| above `dq_max`.
    Velocity,
    /// |τ| above `tau_max`.
    Torque,
    /// |Δτ|/Δt above `dtau_max`.
    TorqueRate,
}

/// A run-time limit violation: which joint (0-based), which limit, the value and the bound.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LimitViolation {
    /// Joint index, 0..7.
    pub joint: usize,
    /// The limit that was exceeded.
    pub kind: LimitKind,
    /// The offending value (rad, rad/s, Nm or Nm/s).
    pub value: f64,
    /// The bound it exceeded, same unit.
    pub limit: f64,
}

impl RobotLimits {
    /// Franka Emika Panda.
    pub const PANDA: Self = Self {
        model: RobotModel::Panda,
        joint: JointLimits {
            q_min: [
                -2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973,
            ],
            q_max: [2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973],
            dq_max: [2.1750, 2.1750, 2.1750, 2.1750, 2.6100, 2.6100, 2.6100],
            ddq_max: [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0],
            dddq_max: [7500.0, 3750.0, 5000.0, 6250.0, 7500.0, 10000.0, 10000.0],
            tau_max: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
            dtau_max: [1000.0; JOINTS],
        },
        velocity_envelope: None,
        cartesian: CartesianLimits {
            translational_velocity: 1.7,
            translational_acceleration: 13.0,
            translational_jerk: 6500.0,
            rotational_velocity: 2.5,
            rotational_acceleration: 25.0,
            rotational_jerk: 12500.0,
            elbow_velocity: 2.175,
            elbow_acceleration: 10.0,
            elbow_jerk: 5000.0,
        },
        source: "Franka Control Interface documentation, Robot and interface specifications: \
                 Limits for Panda (= libfranka rate_limiting.h kMax* constants)",
    };

    /// Franka Research 3.
    pub const FR3: Self = Self {
        model: RobotModel::Fr3,
        joint: JointLimits {
            q_min: [-2.7437, -1.7837, -2.9007, -3.0421, -2.8065, 0.5445, -3.0159],
            q_max: [2.7437, 1.7837, 2.9007, -0.1518, 2.8065, 4.5169, 3.0159],
            dq_max: [2.62, 2.62, 2.62, 2.62, 5.26, 4.18, 5.26],
            ddq_max: [10.0; JOINTS],
            dddq_max: [5000.0; JOINTS],
            tau_max: [87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0],
            dtau_max: [1000.0; JOINTS],
        },
        // The `position_based_velocity_limits` of Franka's FR3 description (the URDF the robot
        // serves, as libfranka's joint_velocity_limits reads it): offsets and deceleration limits.
        velocity_envelope: Some(VelocityEnvelope {
            offset: [0.30, 0.20, 0.20, 0.30, 0.35, 0.35, 0.35],
            deceleration: [6.0, 2.585, 3.5, 4.0, 17.0, 5.5, 17.0],
        }),
        cartesian: CartesianLimits {
            translational_velocity: 3.0,
            translational_acceleration: 9.0,
            translational_jerk: 4500.0,
            rotational_velocity: 2.5,
            rotational_acceleration: 17.0,
            rotational_jerk: 8500.0,
            elbow_velocity: 2.62,
            elbow_acceleration: 10.0,
            elbow_jerk: 5000.0,
        },
        source: "Franka Control Interface documentation, Robot and interface specifications: \
                 Limits for Franka Research 3",
    };

    /// The table for `model`.
    pub const fn for_model(model: RobotModel) -> &'static Self {
        match model {
            RobotModel::Panda => &Self::PANDA,
            RobotModel::Fr3 => &Self::FR3,
        }
    }

    /// The joint velocity limits at the joint positions `q`, rad/s: `(lower, upper)`, with
    /// `lower ≤ 0 ≤ upper` — `∓dq_max`, tightened near the position limits by the
    /// [`VelocityEnvelope`] where the arm has one (a joint at or beyond a limit may not move
    /// further towards it). A non-finite `q` gives the constant limits.
    pub fn velocity_limits_at(&self, q: &Vector7) -> ([f64; JOINTS], [f64; JOINTS]) {
        let j = &self.joint;
        let mut lower = j.dq_max.map(|v| -v);
        let mut upper = j.dq_max;
        let Some(e) = &self.velocity_envelope else {
            return (lower, upper);
        };
        for i in 0..JOINTS {
            if !q[i].is_finite() {
                continue;
            }
            let brake = |room: f64| {
                (-e.offset[i] + libm::sqrt(2.0 * e.deceleration[i] * room.max(0.0))).max(0.0)
            };
            upper[i] = upper[i].min(brake(j.q_max[i] - q[i]));
            lower[i] = lower[i].max(-brake(q[i] - j.q_min[i]));
        }
        (lower, upper)
    }

    /// `tau_max` as a vector, Nm.
    pub fn tau_max(&self) -> Vector7 {
        Vector7::from(self.joint.tau_max)
    }

    /// The largest torque change per joint allowed in one period `dt` (s), Nm.
    pub fn torque_step(&self, dt: f64) -> Vector7 {
        Vector7::from(self.joint.dtau_max) * dt
    }

    /// The first joint whose position or velocity is outside the limits, if any.
    pub fn check_motion(&self, q: &Vector7, dq: &Vector7) -> Result<(), LimitViolation> {
        for j in 0..JOINTS {
            let (lo, hi) = (self.joint.q_min[j], self.joint.q_max[j]);
            // A NaN fails the range test and is reported as a violation, never let through.
            if !(lo..=hi).contains(&q[j]) {
                let limit = if q[j] < lo { lo } else { hi };
                return Err(violation(j, LimitKind::Position, q[j], limit));
            }
            if dq[j].is_nan() || dq[j].abs() > self.joint.dq_max[j] {
                return Err(violation(
                    j,
                    LimitKind::Velocity,
                    dq[j],
                    self.joint.dq_max[j],
                ));
            }
        }
        Ok(())
    }

    /// The first joint whose commanded torque `tau` exceeds `tau_max`, or whose change from
    /// `last_tau` over `dt` seconds exceeds `dtau_max`.
    pub fn check_torque(
        &self,
        tau: &Vector7,
        last_tau: &Vector7,
        dt: f64,
    ) -> Result<(), LimitViolation> {
        for j in 0..JOINTS {
            if tau[j].is_nan() || tau[j].abs() > self.joint.tau_max[j] {
                return Err(violation(
                    j,
                    LimitKind::Torque,
                    tau[j],
                    self.joint.tau_max[j],
                ));
            }
            let rate = (tau[j] - last_tau[j]) / dt;
            if rate.is_nan() || rate.abs() > self.joint.dtau_max[j] {
                return Err(violation(
                    j,
                    LimitKind::TorqueRate,
                    rate,
                    self.joint.dtau_max[j],
                ));
            }
        }
        Ok(())
    }
}

fn violation(joint: usize, kind: LimitKind, value: f64, limit: f64) -> LimitViolation {
    LimitViolation {
        joint,
        kind,
        value,
        limit,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tables_are_consistent() {
        for l in [RobotLimits::PANDA, RobotLimits::FR3] {
            assert_eq!(RobotLimits::for_model(l.model), &l);
            for j in 0..JOINTS {
                assert!(l.joint.q_min[j] < l.joint.q_max[j]);
                assert!(l.joint.dq_max[j] > 0.0 && l.joint.ddq_max[j] > 0.0);
                assert!(l.joint.tau_max[j] > 0.0);
            }
            // 1000 Nm/s is 1 Nm per 1 ms tick.
            assert!((l.torque_step(CONTROL_PERIOD)[0] - 1.0).abs() < 1e-12);
        }
    }

    #[test]
    fn the_fr3_velocity_envelope_closes_towards_the_position_limits() {
        let l = RobotLimits::FR3;
        let mut q = Vector7::from([0.0, 0.0, 0.0, -1.5, 0.0, 2.5, 0.0]);
        let (lo, hi) = l.velocity_limits_at(&q);
        // Far from the limits: the constant limits.
        assert_eq!(hi[0], 2.62);
        assert_eq!(lo[0], -2.62);
        // Joint 2 at 0.97 rad: −0.2 + √(2·2.585·(1.7837 − 0.97)) = 1.851 rad/s up, 2.62 down.
        q[1] = 0.97;
        let (lo, hi) = l.velocity_limits_at(&q);
        let expected = -0.2 + (2.0_f64 * 2.585 * (1.7837 - 0.97)).sqrt();
        assert!((hi[1] - expected).abs() < 1e-12 && (hi[1] - 1.851).abs() < 1e-3);
        assert_eq!(lo[1], -2.62);
        // At the limit: no further motion towards it; beyond it, still none (never negative).
        q[1] = 1.7837;
        assert_eq!(l.velocity_limits_at(&q).1[1], 0.0);
        q[1] = 1.9;
        assert_eq!(l.velocity_limits_at(&q).1[1], 0.0);
        // The Panda has none.
        let p = RobotLimits::PANDA.velocity_limits_at(&q);
        assert_eq!(p.1, RobotLimits::PANDA.joint.dq_max);
    }

    #[test]
    fn motion_check_reports_joint_and_kind() {
        let l = RobotLimits::PANDA;
        // The libfranka "ready" pose lies inside the limits.
        let q = Vector7::from([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785]);
        assert!(l.check_motion(&q, &Vector7::zeros()).is_ok());
        let mut q_bad = q;
        q_bad[3] = 0.0; // joint 4 must stay below -0.0698
        let v = l.check_motion(&q_bad, &Vector7::zeros()).unwrap_err();
        assert_eq!(
            (v.joint, v.kind, v.limit),
            (3, LimitKind::Position, -0.0698)
        );
        let mut dq = Vector7::zeros();
        dq[5] = -2.7;
        let v = l.check_motion(&q, &dq).unwrap_err();
        assert_eq!((v.joint, v.kind), (5, LimitKind::Velocity));
        dq[5] = f64::NAN;
        assert!(l.check_motion(&q, &dq).is_err());
    }

    #[test]
    fn torque_check_catches_magnitude_and_rate() {
        let l = RobotLimits::PANDA;
        let zero = Vector7::zeros();
        let mut tau = zero;
        tau[4] = 0.9; // 0.9 Nm in 1 ms = 900 Nm/s: allowed
        assert!(l.check_torque(&tau, &zero, 1e-3).is_ok());
        tau[4] = 1.1; // 1100 Nm/s
        let v = l.check_torque(&tau, &zero, 1e-3).unwrap_err();
        assert_eq!((v.joint, v.kind), (4, LimitKind::TorqueRate));
        let mut last = zero;
        last[6] = 12.5;
        let mut tau = last;
        tau[6] = 12.5; // no change, but above the 12 Nm wrist limit
        let v = l.check_torque(&tau, &last, 1e-3).unwrap_err();
        assert_eq!((v.joint, v.kind, v.limit), (6, LimitKind::Torque, 12.0));
    }
}

/// Collision thresholds: the robot stops when an estimated external joint torque
/// (`tau_ext_hat`) or EE wrench component (`O_F_ext_hat_K`) exceeds them in magnitude
/// (libfranka `setCollisionBehavior`, upper thresholds). The catcher is told the ones the robot
/// was given, to forecast whether an impact trips them.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionThresholds {
    /// Per joint, Nm.
    pub joint_torque: [f64; JOINTS],
    /// EE wrench `[Fx, Fy, Fz, Mx, My, Mz]` in `O`, N and Nm.
    pub cartesian: [f64; 6],
}

impl Default for CollisionThresholds {
    /// The values libfranka's examples set (`setDefaultBehavior` in `examples_common.cpp`):
    /// 20, 20, 18, 18, 16, 14, 12 Nm and 20, 20, 20 N, 25, 25, 25 Nm. A catch exceeds them.
    fn default() -> Self {
        Self {
            joint_torque: [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0],
            cartesian: [20.0, 20.0, 20.0, 25.0, 25.0, 25.0],
        }
    }
}

impl CollisionThresholds {
    /// Fixed thresholds for catching, our choice before the forecast sets them: the default
    /// ball dropped 0.27 m onto a stiffly held plate peaks at about 330 N at the plate and
    /// 110 Nm at joint 3 (the unfiltered estimate of a few-millisecond impact), so they sit
    /// above that, while a sustained push into an obstacle still trips them.
    pub fn catching() -> Self {
        Self {
            joint_torque: [200.0, 200.0, 200.0, 200.0, 80.0, 80.0, 80.0],
            cartesian: [500.0, 500.0, 500.0, 100.0, 100.0, 100.0],
        }
    }

    /// Every threshold finite and positive.
    pub fn validate(&self) -> Result<(), crate::InputError> {
        for &t in &self.joint_torque {
            crate::error::positive("collision.joint_torque", t)?;
        }
        for &t in &self.cartesian {
            crate::error::positive("collision.cartesian", t)?;
        }
        Ok(())
    }
}
