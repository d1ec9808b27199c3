//! Foundation types: poses, twists, wrenches and the per-tick robot state.
//!
//! Frames: `O` is the robot base frame (z up, against gravity), `EE` the end-effector frame at
//! the top centre of the catching plate. Six-vectors are ordered `[linear; angular]`, the row
//! order of libfranka's zero Jacobian, so `twist = J · dq` holds without reordering.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, UnitQuaternion, Vector3};

use crate::error::{InputError, all_finite};

/// Number of joints of a Franka arm.
pub const JOINTS: usize = 7;

/// A six-vector `[linear; angular]`.
pub type Vector6 = SVector<f64, 6>;
/// A joint-space vector.
pub type Vector7 = SVector<f64, JOINTS>;
/// The 6×7 zero Jacobian: maps joint velocities (rad/s) to the EE twist in `O`.
pub type Matrix6x7 = SMatrix<f64, 6, JOINTS>;
/// A 7×7 joint-space matrix (the mass matrix, kg·m²).
pub type Matrix7 = SMatrix<f64, JOINTS, JOINTS>;

/// Largest deviation from orthonormality accepted in a rotation block read from the robot.
///
/// libfranka sends `O_T_EE` as doubles computed on the robot; 1e-6 accepts its rounding and the
/// f32 quantisation of some protocol versions while refusing a corrupt or transposed matrix.
pub const ROTATION_TOLERANCE: f64 = 1e-6;

/// An end-effector pose in the base frame `O`: position (m) and orientation (unit quaternion
/// rotating `EE` coordinates into `O`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pose {
    /// Position of the EE origin in `O`, m.
    pub position: Vector3<f64>,
    /// Orientation of `EE` relative to `O`.
    pub orientation: UnitQuaternion<f64>,
}

impl Default for Pose {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl Pose {
    /// The pose at the origin of `O` with axes aligned.
    pub const IDENTITY: Self = Self {
        position: Vector3::new(0.0, 0.0, 0.0),
        orientation: UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(1.0, 0.0, 0.0, 0.0)),
    };

    /// A pose from a position (m) and an orientation.
    pub fn new(position: Vector3<f64>, orientation: UnitQuaternion<f64>) -> Self {
        Self {
            position,
            orientation,
        }
    }

    /// Reads a homogeneous transform in libfranka's layout (4×4, column-major, as `O_T_EE`).
    ///
    /// Refuses non-finite entries, a last row other than `[0 0 0 1]`, and a rotation block that
    /// is not orthonormal with determinant +1 within [`ROTATION_TOLERANCE`].
    pub fn from_column_major(field: &'static str, m: &[f64; 16]) -> Result<Self, InputError> {
        all_finite(field, m)?;
        let last_row = [m[3], m[7], m[11], m[15]];
        if last_row != [0.0, 0.0, 0.0, 1.0] {
            return Err(InputError::Malformed {
                field,
                reason: "last row of a homogeneous transform must be [0 0 0 1]",
            });
        }
        let r = Matrix3::new(m[0], m[4], m[8], m[1], m[5], m[9], m[2], m[6], m[10]);
        let orthonormality = (r.transpose() * r - Matrix3::identity()).amax();
        if orthonormality > ROTATION_TOLERANCE || (r.determinant() - 1.0).abs() > ROTATION_TOLERANCE
        {
            return Err(InputError::Malformed {
                field,
                reason: "rotation block is not orthonormal with determinant +1",
            });
        }
        let orientation =
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r));
        Ok(Self {
            position: Vector3::new(m[12], m[13], m[14]),
            orientation,
        })
    }

    /// Writes the pose as a homogeneous transform in libfranka's layout (column-major 4×4).
    #[rustfmt::skip]
    pub fn to_column_major(&self) -> [f64; 16] {
        let r = self.orientation.to_rotation_matrix();
        let r = r.matrix();
        let p = &self.position;
        [
            r[(0, 0)], r[(1, 0)], r[(2, 0)], 0.0,
            r[(0, 1)], r[(1, 1)], r[(2, 1)], 0.0,
            r[(0, 2)], r[(1, 2)], r[(2, 2)], 0.0,
            p.x, p.y, p.z, 1.0,
        ]
    }

    /// `true` if position and quaternion are finite.
    pub fn is_finite(&self) -> bool {
        self.position.iter().all(|x| x.is_finite())
            && self.orientation.coords.iter().all(|x| x.is_finite())
    }
}

/// A spatial velocity in `O`: linear velocity of the EE origin (m/s) and angular velocity
/// (rad/s).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3<f64>,
    /// Angular velocity, rad/s.
    pub angular: Vector3<f64>,
}

impl Twist {
    /// From a six-vector `[v; ω]`.
    pub fn from_vector(v: &Vector6) -> Self {
        Self {
            linear: v.fixed_rows::<3>(0).into_owned(),
            angular: v.fixed_rows::<3>(3).into_owned(),
        }
    }

    /// As a six-vector `[v; ω]`.
    pub fn to_vector(&self) -> Vector6 {
        let (v, w) = (&self.linear, &self.angular);
        Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
    }
}

/// A force–torque pair: force (N) and torque (Nm), in the frame and about the point that the
/// owner documents (for the robot state: `O`, about the EE origin).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3<f64>,
    /// Torque, Nm.
    pub torque: Vector3<f64>,
}

impl Wrench {
    /// From a six-vector `[f; τ]`.
    pub fn from_vector(v: &Vector6) -> Self {
        Self {
            force: v.fixed_rows::<3>(0).into_owned(),
            torque: v.fixed_rows::<3>(3).into_owned(),
        }
    }

    /// As a six-vector `[f; τ]`.
    pub fn to_vector(&self) -> Vector6 {
        let (f, t) = (&self.force, &self.torque);
        Vector6::new(f.x, f.y, f.z, t.x, t.y, t.z)
    }
}

/// What a Franka torque controller is given each 1 ms tick: the measured state and the robot's
/// own model evaluated at it (libfranka `RobotState` plus `Model`).
///
/// The model terms are the controller's model, which on a real robot (or a mismatched
/// simulation) differs from the true plant.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct RobotState {
    /// Robot time, s. Strictly increasing from tick to tick.
    pub time: f64,
    /// Measured joint positions, rad.
    pub q: Vector7,
    /// Measured joint velocities, rad/s.
    pub dq: Vector7,
    /// Measured link-side joint torques, Nm (libfranka `tau_J`).
    pub tau_j: Vector7,
    /// EE pose in `O` (flange pose composed with the tool transform).
    pub ee_pose: Pose,
    /// Zero Jacobian at the EE origin, in `O`: `[v; ω] = J · dq`.
    pub jacobian: Matrix6x7,
    /// Joint-space mass matrix M(q), kg·m². Symmetric positive definite for a healthy model.
    pub mass: Matrix7,
    /// Coriolis and centrifugal torques C(q, dq)·dq, Nm.
    pub coriolis: Vector7,
    /// Gravity torques g(q) the robot adds to the command, Nm (libfranka `Model::gravity`;
    /// zero if unknown): the joints carry command + gravity, and the torque limit bounds both.
    pub gravity: Vector7,
}

impl RobotState {
    /// Refuses a state with any NaN or infinity, naming the first offending field.
    ///
    /// Positive definiteness of `mass` is checked where it is factorised (see
    /// [`crate::impact`]), so this check stays cheap enough to run every tick.
    pub fn validate(&self) -> Result<(), InputError> {
        crate::error::finite("robot_state.time", self.time)?;
        all_finite("robot_state.q", self.q.iter())?;
        all_finite("robot_state.dq", self.dq.iter())?;
        all_finite("robot_state.tau_j", self.tau_j.iter())?;
        if !self.ee_pose.is_finite() {
            return Err(InputError::NonFinite {
                field: "robot_state.ee_pose",
            });
        }
        all_finite("robot_state.jacobian", self.jacobian.iter())?;
        all_finite("robot_state.mass", self.mass.iter())?;
        all_finite("robot_state.coriolis", self.coriolis.iter())?;
        all_finite("robot_state.gravity", self.gravity.iter())?;
        Ok(())
    }

    /// The EE twist `J · dq` in `O`.
    pub fn ee_twist(&self) -> Twist {
        Twist::from_vector(&(self.jacobian * self.dq))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn franka_transform_round_trip() {
        let q = UnitQuaternion::from_euler_angles(0.3, -1.1, 2.0);
        let pose = Pose::new(Vector3::new(0.4, -0.1, 0.6), q);
        let m = pose.to_column_major();
        // Column-major: translation in the last column, entries 12..15.
        assert_eq!(&m[12..], &[0.4, -0.1, 0.6, 1.0]);
        let back = Pose::from_column_major("o_t_ee", &m).unwrap();
        assert!((back.position - pose.position).norm() < 1e-15);
        assert!(back.orientation.angle_to(&pose.orientation) < 1e-12);
        // A point in EE coordinates maps identically through both representations.
        let r = q.to_rotation_matrix();
        let x = Vector3::new(0.0, 0.0, 1.0);
        assert!((r * x - Vector3::new(m[8], m[9], m[10])).norm() < 1e-15);
    }

    #[test]
    fn malformed_transforms_are_refused() {
        let mut m = Pose::IDENTITY.to_column_major();
        m[0] = 2.0; // a scaled axis is not a rotation
        assert!(matches!(
            Pose::from_column_major("o_t_ee", &m),
            Err(InputError::Malformed {
                field: "o_t_ee",
                ..
            })
        ));
        let mut m = Pose::IDENTITY.to_column_major();
        m[3] = 0.5; // a row-major transform read as column-major puts translation here
        assert!(Pose::from_column_major("o_t_ee", &m).is_err());
        let mut m = Pose::IDENTITY.to_column_major();
        m[0] = -1.0; // a reflection: orthonormal but det = -1
        assert!(Pose::from_column_major("o_t_ee", &m).is_err());
        let mut m = Pose::IDENTITY.to_column_major();
        m[13] = f64::NAN;
        assert_eq!(
            Pose::from_column_major("o_t_ee", &m),
            Err(InputError::NonFinite { field: "o_t_ee" })
        );
    }

    #[test]
    fn six_vector_order_is_linear_then_angular() {
        let v = Vector6::new(1.0, 2.0, 3.0, 4.0, 5.0, 6.0);
        let t = Twist::from_vector(&v);
        assert_eq!(t.linear, Vector3::new(1.0, 2.0, 3.0));
        assert_eq!(t.angular, Vector3::new(4.0, 5.0, 6.0));
        assert_eq!(t.to_vector(), v);
        assert_eq!(Wrench::from_vector(&v).to_vector(), v);
    }

    #[test]
    fn validate_names_the_bad_field() {
        let mut s = RobotState {
            mass: Matrix7::identity(),
            ..RobotState::default()
        };
        assert!(s.validate().is_ok());
        s.coriolis[3] = f64::NAN;
        assert_eq!(
            s.validate(),
            Err(InputError::NonFinite {
                field: "robot_state.coriolis"
            })
        );
        s.coriolis[3] = 0.0;
        s.jacobian[(2, 6)] = f64::INFINITY;
        assert_eq!(s.validate().unwrap_err().field(), "robot_state.jacobian");
    }

    #[test]
    fn ee_twist_is_jacobian_times_dq() {
        let mut s = RobotState::default();
        s.jacobian[(2, 1)] = 0.5; // joint 2 moves the EE along z
        s.jacobian[(3, 0)] = 1.0; // joint 1 rotates it about x
        s.dq[0] = 2.0;
        s.dq[1] = -1.0;
        let t = s.ee_twist();
        assert_eq!(t.linear, Vector3::new(0.0, 0.0, -0.5));
        assert_eq!(t.angular, Vector3::new(2.0, 0.0, 0.0));
    }
}
