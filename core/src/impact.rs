//! Rigid-body impact model between the robot's end effector and a point-mass object
//! (paper eq. 3–4, evaluated along the contact normal as in DESIGN §3).
//!
//! For an instantaneous impact along the unit contact direction η (a six-vector, see
//! [`ContactNormal`]) between a robot with inverse operational inertia Λ⁻¹ = J M⁻¹ Jᵀ and an
//! object of mass m_o:
//!
//! ```text
//! w_r   = ηᵀ Λ⁻¹ η                       robot mobility along η, 1/kg (reflected mass m_r = 1/w_r)
//! m_eff = 1 / (w_r + 1/m_o)              effective mass of the two-body collision, kg
//! c     = (ẋ − ẋ_o)ᵀ η                   closing speed before impact, m/s (> 0: approaching)
//! F̂     = (1 + e) · m_eff · c            impulse magnitude, N·s (0 when c ≤ 0)
//! ẋ_o⁺  = ẋ_o + F̂/m_o · n                object velocity after impact
//! δq̇    = −M⁻¹ Jᵀ η F̂                    robot joint-velocity jump; EE twist after = J (q̇ + δq̇)
//! τ̂     = −Jᵀ η F̂                        joint torque impulse on the robot, N·m·s
//! ```
//!
//! so that the relative normal velocity after impact is −e·c (Newton's restitution law, eq. 3).
//! The Panda's J is 6×7: the model never inverts J, only factorises M (Cholesky). Where J loses
//! rank along η (w_r = 0) the robot acts as a rigid wall: the formulas stay finite, the object
//! returns with −e times its closing speed, and [`Mobility::singular`] reports the condition.
//!
//! The impulse does not depend on the controller's stiffness: an impact lasts a few
//! milliseconds, too short for any controller to act (paper §II-A). [`Impact::peak_force`]
//! turns the impulse into a force peak for an assumed contact duration and pulse shape.

use core::fmt;

use nalgebra::{Cholesky, Matrix6, SMatrix, Vector3};

use crate::error::{InputError, all_finite, in_range, positive};
use crate::types::{JOINTS, Matrix6x7, Matrix7, Twist, Vector6, Vector7};

/// Ratio of w_r to its largest possible value |η|²·tr(Λ⁻¹) at or below which the direction is
/// reported singular: the robot cannot move along η at all, up to rounding.
pub const SINGULAR_RATIO: f64 = 1e-9;

/// Errors of the impact model: inputs that cannot describe a physical impact.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ImpactError {
    /// A value is NaN, infinite or out of range.
    Input(InputError),
    /// The contact normal has zero length.
    ZeroNormal,
    /// The mass matrix is not symmetric positive definite (Cholesky failed).
    MassNotPositiveDefinite,
}

impl From<InputError> for ImpactError {
    fn from(e: InputError) -> Self {
        Self::Input(e)
    }
}

impl fmt::Display for ImpactError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::ZeroNormal => f.write_str("`contact.normal` has zero length"),
            Self::MassNotPositiveDefinite => {
                f.write_str("`mass` (joint-space mass matrix) is not positive definite")
            }
        }
    }
}

impl core::error::Error for ImpactError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            _ => None,
        }
    }
}

/// Properties of the object and of the collision.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpactParams {
    /// Object mass m_o, kg. Default 0.5 kg (the paper's ball).
    pub object_mass: f64,
    /// Coefficient of restitution e ∈ [0, 1]: 0 plastic, 1 elastic. Default 0.5.
    pub restitution: f64,
}

impl Default for ImpactParams {
    fn default() -> Self {
        Self {
            object_mass: 0.5,
            restitution: 0.5,
        }
    }
}

impl ImpactParams {
    /// Checks `object_mass > 0` and `0 ≤ restitution ≤ 1`.
    pub fn validate(&self) -> Result<(), ImpactError> {
        positive("object_mass", self.object_mass)?;
        in_range("restitution", self.restitution, 0.0, 1.0)?;
        Ok(())
    }
}

/// The contact direction as a unit wrench direction at the EE origin: η = [n; r × n], with n
/// the unit plate normal pointing from the plate into the object and r the contact point
/// relative to the EE origin, both in `O`.
///
/// ηᵀ·twist is the normal velocity of the plate's material point at the contact, and η·F is the
/// wrench at the EE origin of a force F along n applied at the contact point.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactNormal {
    eta: Vector6,
}

impl ContactNormal {
    /// A contact at `lever_arm` (m, from the EE origin, in `O`) with normal direction `normal`
    /// (any non-zero length; it is normalised).
    pub fn new(normal: Vector3<f64>, lever_arm: Vector3<f64>) -> Result<Self, ImpactError> {
        all_finite("contact.normal", normal.iter())?;
        all_finite("contact.lever_arm", lever_arm.iter())?;
        let len = normal.norm();
        if len <= 0.0 {
            return Err(ImpactError::ZeroNormal);
        }
        let n = normal / len;
        let m = lever_arm.cross(&n);
        Ok(Self {
            eta: Vector6::new(n.x, n.y, n.z, m.x, m.y, m.z),
        })
    }

    /// A contact at the EE origin: η = [n; 0].
    pub fn at_origin(normal: Vector3<f64>) -> Result<Self, ImpactError> {
        Self::new(normal, Vector3::zeros())
    }

    /// The six-vector η.
    pub fn as_vector(&self) -> &Vector6 {
        &self.eta
    }

    /// The unit normal n.
    pub fn normal(&self) -> Vector3<f64> {
        self.eta.fixed_rows::<3>(0).into_owned()
    }
}

/// How easily the robot's EE yields along a contact direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Mobility {
    /// w_r = ηᵀ Λ⁻¹ η, 1/kg. The reflected mass is its reciprocal.
    pub inverse_mass: f64,
    /// w_r / (|η|² tr Λ⁻¹) ∈ [0, 1]: how far the direction is from the robot's singular ones.
    pub ratio: f64,
    /// `ratio ≤ SINGULAR_RATIO`: the robot cannot move along η; it behaves as a rigid wall.
    pub singular: bool,
}

impl Mobility {
    /// The reflected mass m_r = 1/w_r in kg, or `None` where the direction is singular.
    pub fn reflected_mass(&self) -> Option<f64> {
        if self.singular {
            None
        } else {
            Some(1.0 / self.inverse_mass)
        }
    }
}

/// Assumed time course of the contact force, to turn an impulse into a peak force.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PulseShape {
    /// Constant force over the contact: peak = impulse / duration.
    Rectangular,
    /// Half a sine period, the profile of Hertzian and Hunt–Crossley impacts:
    /// peak = π/2 · impulse / duration.
    #[default]
    HalfSine,
    /// Linear rise and fall: peak = 2 · impulse / duration.
    Triangular,
}

impl PulseShape {
    /// Peak force over mean force for this shape.
    pub fn peak_factor(self) -> f64 {
        match self {
            Self::Rectangular => 1.0,
            Self::HalfSine => core::f64::consts::FRAC_PI_2,
            Self::Triangular => 2.0,
        }
    }
}

/// Outcome of an impact prediction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Impact {
    /// Closing speed c = (ẋ − ẋ_o)ᵀη before impact, m/s; ≤ 0 means the bodies separate and no
    /// impulse is exchanged.
    pub closing_speed: f64,
    /// The robot's mobility along η.
    pub mobility: Mobility,
    /// Effective collision mass 1/(w_r + 1/m_o), kg.
    pub effective_mass: f64,
    /// Impulse magnitude F̂ ≥ 0, N·s: +F̂·n on the object, −F̂·η on the robot.
    pub impulse: f64,
    /// Object velocity right after impact, m/s.
    pub object_velocity: Vector3<f64>,
    /// EE twist right after impact, in `O`.
    pub ee_twist: Twist,
    /// Jump of the joint velocities δq̇, rad/s.
    pub joint_velocity_change: Vector7,
    /// Joint torque impulse on the robot −Jᵀη F̂, N·m·s.
    pub joint_torque_impulse: Vector7,
}

impl Impact {
    /// Peak contact force (N) if the impulse is delivered over `duration` seconds with the
    /// given pulse shape.
    pub fn peak_force(&self, duration: f64, shape: PulseShape) -> Result<f64, ImpactError> {
        positive("duration", duration)?;
        Ok(shape.peak_factor() * self.impulse / duration)
    }

    /// Peak joint torques (Nm, signed) for a contact of `duration` seconds and the given pulse
    /// shape: the torques the joints must bear on top of the controller's, to compare with
    /// `tau_max`.
    pub fn peak_joint_torques(
        &self,
        duration: f64,
        shape: PulseShape,
    ) -> Result<Vector7, ImpactError> {
        positive("duration", duration)?;
        Ok(self.joint_torque_impulse * (shape.peak_factor() / duration))
    }
}

/// Factorises the symmetric part of `mass`, refusing a non-finite or indefinite matrix.
fn factorise(mass: &Matrix7) -> Result<Cholesky<f64, nalgebra::Const<JOINTS>>, ImpactError> {
    all_finite("mass", mass.iter())?;
    // libfranka's M(q) is symmetric only up to rounding; Cholesky reads one triangle.
    let sym = (mass + mass.transpose()) * 0.5;
    Cholesky::new(sym).ok_or(ImpactError::MassNotPositiveDefinite)
}

/// M⁻¹Jᵀ (7×6) and Λ⁻¹ = J M⁻¹ Jᵀ (6×6) for a given Jacobian and mass matrix.
pub(crate) fn mobility_matrices(
    jacobian: &Matrix6x7,
    mass: &Matrix7,
) -> Result<(SMatrix<f64, JOINTS, 6>, Matrix6<f64>), ImpactError> {
    all_finite("jacobian", jacobian.iter())?;
    let chol = factorise(mass)?;
    let minv_jt = chol.solve(&jacobian.transpose());
    let lambda_inv = jacobian * minv_jt;
    Ok((minv_jt, (lambda_inv + lambda_inv.transpose()) * 0.5))
}

/// The inverse operational-space inertia Λ⁻¹ = J M⁻¹ Jᵀ (6×6, at the EE origin, in `O`).
///
/// Well defined for any J, including singular ones; Λ itself exists only where J has full row
/// rank, which is why the model works with Λ⁻¹.
pub fn inverse_operational_inertia(
    jacobian: &Matrix6x7,
    mass: &Matrix7,
) -> Result<Matrix6<f64>, ImpactError> {
    Ok(mobility_matrices(jacobian, mass)?.1)
}

fn mobility_from(lambda_inv: &Matrix6<f64>, eta: &Vector6) -> Mobility {
    let w = (eta.transpose() * lambda_inv * eta)[0].max(0.0);
    let bound = eta.norm_squared() * lambda_inv.trace();
    let ratio = if bound > 0.0 {
        (w / bound).min(1.0)
    } else {
        0.0
    };
    Mobility {
        inverse_mass: w,
        ratio,
        singular: ratio <= SINGULAR_RATIO,
    }
}

/// The robot's mobility along `contact`: w_r = ηᵀ J M⁻¹ Jᵀ η, with its singularity flag.
pub fn mobility(
    jacobian: &Matrix6x7,
    mass: &Matrix7,
    contact: &ContactNormal,
) -> Result<Mobility, ImpactError> {
    let lambda_inv = inverse_operational_inertia(jacobian, mass)?;
    Ok(mobility_from(&lambda_inv, contact.as_vector()))
}

/// Predicts the impact of an object moving at `object_velocity` (m/s, in `O`) on the plate of a
/// robot at joint velocities `dq` with Jacobian `jacobian` and mass matrix `mass`.
pub fn predict_impact(
    params: &ImpactParams,
    jacobian: &Matrix6x7,
    mass: &Matrix7,
    dq: &Vector7,
    contact: &ContactNormal,
    object_velocity: &Vector3<f64>,
) -> Result<Impact, ImpactError> {
    params.validate()?;
    all_finite("dq", dq.iter())?;
    all_finite("object_velocity", object_velocity.iter())?;
    let (minv_jt, lambda_inv) = mobility_matrices(jacobian, mass)?;
    let eta = contact.as_vector();
    let n = contact.normal();
    let mob = mobility_from(&lambda_inv, eta);

    let twist_before = jacobian * dq;
    let closing_speed = eta.dot(&twist_before) - n.dot(object_velocity);
    let effective_mass = 1.0 / (mob.inverse_mass + 1.0 / params.object_mass);
    let impulse = if closing_speed > 0.0 {
        (1.0 + params.restitution) * effective_mass * closing_speed
    } else {
        0.0
    };
    let joint_velocity_change = minv_jt * eta * (-impulse);
    let joint_torque_impulse = jacobian.transpose() * eta * (-impulse);
    Ok(Impact {
        closing_speed,
        mobility: mob,
        effective_mass,
        impulse,
        object_velocity: object_velocity + n * (impulse / params.object_mass),
        ee_twist: Twist::from_vector(&(jacobian * (dq + joint_velocity_change))),
        joint_velocity_change,
        joint_torque_impulse,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    const Z: Vector3<f64> = Vector3::new(0.0, 0.0, 1.0);

    /// A robot whose first six joints drive the six EE coordinates one to one.
    fn decoupled_jacobian() -> Matrix6x7 {
        let mut j = Matrix6x7::zeros();
        for i in 0..6 {
            j[(i, i)] = 1.0;
        }
        j
    }

    fn diag_mass(m: [f64; 7]) -> Matrix7 {
        Matrix7::from_diagonal(&Vector7::from(m))
    }

    fn falling(v: f64) -> Vector3<f64> {
        Vector3::new(0.0, 0.0, -v)
    }

    #[test]
    fn infinitely_heavy_robot_returns_object_with_minus_e_v() {
        // A fixed base: the plate cannot move at all (J = 0). The robot is a rigid wall.
        let params = ImpactParams {
            object_mass: 0.5,
            restitution: 0.6,
        };
        let contact = ContactNormal::at_origin(Z).unwrap();
        let imp = predict_impact(
            &params,
            &Matrix6x7::zeros(),
            &Matrix7::identity(),
            &Vector7::zeros(),
            &contact,
            &falling(2.3),
        )
        .unwrap();
        assert!(imp.mobility.singular);
        assert_eq!(imp.mobility.reflected_mass(), None);
        assert!((imp.object_velocity.z - 0.6 * 2.3).abs() < 1e-12);
        assert!((imp.impulse - 1.6 * 0.5 * 2.3).abs() < 1e-12);
        assert_eq!(imp.joint_torque_impulse, Vector7::zeros());

        // The same limit approached by mass: a 1e12 kg robot is heavy, not singular.
        let heavy = predict_impact(
            &params,
            &decoupled_jacobian(),
            &(Matrix7::identity() * 1e12),
            &Vector7::zeros(),
            &contact,
            &falling(2.3),
        )
        .unwrap();
        assert!(!heavy.mobility.singular);
        assert!((heavy.object_velocity.z - 0.6 * 2.3).abs() < 1e-9);
        assert!((heavy.mobility.reflected_mass().unwrap() - 1e12).abs() < 1.0);
    }

    #[test]
    fn equal_masses_exchange_velocities_when_elastic() {
        // Reflected mass along z is M[2][2] = m_o: Newton's cradle for e = 1, shared velocity
        // for e = 0.
        let m_o = 0.5;
        let j = decoupled_jacobian();
        let m = diag_mass([3.0, 3.0, m_o, 3.0, 3.0, 3.0, 1.0]);
        let contact = ContactNormal::at_origin(Z).unwrap();
        let v = 2.0;
        let elastic = ImpactParams {
            object_mass: m_o,
            restitution: 1.0,
        };
        let imp =
            predict_impact(&elastic, &j, &m, &Vector7::zeros(), &contact, &falling(v)).unwrap();
        assert!((imp.mobility.reflected_mass().unwrap() - m_o).abs() < 1e-12);
        assert!((imp.effective_mass - m_o / 2.0).abs() < 1e-12);
        assert!(imp.object_velocity.norm() < 1e-12);
        assert!((imp.ee_twist.linear.z + v).abs() < 1e-12);
        assert!((imp.joint_velocity_change[2] + v).abs() < 1e-12);

        let plastic = ImpactParams {
            restitution: 0.0,
            ..elastic
        };
        let imp =
            predict_impact(&plastic, &j, &m, &Vector7::zeros(), &contact, &falling(v)).unwrap();
        assert!((imp.object_velocity.z + v / 2.0).abs() < 1e-12);
        assert!((imp.ee_twist.linear.z + v / 2.0).abs() < 1e-12);
        // Torque impulse on the joint that carries z: −m_o v / 2 · (1 + 0).
        assert!((imp.joint_torque_impulse[2] + m_o * v / 2.0).abs() < 1e-12);
    }

    #[test]
    fn velocity_matching_reduces_the_impulse() {
        // The robot moving down at 1 m/s under a ball falling at 2.3 m/s closes at 1.3 m/s.
        let params = ImpactParams::default();
        let j = decoupled_jacobian();
        let m = diag_mass([2.0; 7]);
        let contact = ContactNormal::at_origin(Z).unwrap();
        let mut dq = Vector7::zeros();
        let still = predict_impact(&params, &j, &m, &dq, &contact, &falling(2.3)).unwrap();
        dq[2] = -1.0;
        let matched = predict_impact(&params, &j, &m, &dq, &contact, &falling(2.3)).unwrap();
        assert!((still.closing_speed - 2.3).abs() < 1e-12);
        assert!((matched.closing_speed - 1.3).abs() < 1e-12);
        assert!((matched.impulse / still.impulse - 1.3 / 2.3).abs() < 1e-12);
        // m_eff = 1/(1/2 + 1/0.5) = 0.4 kg; F̂ = 1.5 · 0.4 · 1.3.
        assert!((matched.impulse - 1.5 * 0.4 * 1.3).abs() < 1e-12);
    }

    #[test]
    fn separating_bodies_exchange_nothing() {
        let params = ImpactParams::default();
        let contact = ContactNormal::at_origin(Z).unwrap();
        let mut dq = Vector7::zeros();
        dq[2] = -3.0; // plate retreats faster than the ball falls
        let imp = predict_impact(
            &params,
            &decoupled_jacobian(),
            &Matrix7::identity(),
            &dq,
            &contact,
            &falling(2.0),
        )
        .unwrap();
        assert!(imp.closing_speed < 0.0);
        assert_eq!(imp.impulse, 0.0);
        assert_eq!(imp.object_velocity, falling(2.0));
        assert_eq!(imp.joint_velocity_change, Vector7::zeros());
    }

    #[test]
    fn singular_jacobian_along_normal_is_reported_not_divided_by_zero() {
        // No joint moves the EE along z (row 2 of J is zero): the robot cannot yield to a
        // vertical impact, while it still moves freely in x.
        let mut j = decoupled_jacobian();
        j[(2, 2)] = 0.0;
        let m = diag_mass([2.0; 7]);
        let params = ImpactParams {
            object_mass: 0.5,
            restitution: 0.3,
        };
        let contact = ContactNormal::at_origin(Z).unwrap();
        let imp =
            predict_impact(&params, &j, &m, &Vector7::zeros(), &contact, &falling(2.0)).unwrap();
        assert!(imp.mobility.singular);
        assert_eq!(imp.mobility.inverse_mass, 0.0);
        assert!(imp.impulse.is_finite() && imp.object_velocity.iter().all(|x| x.is_finite()));
        assert!((imp.object_velocity.z - 0.3 * 2.0).abs() < 1e-12);
        assert_eq!(imp.joint_velocity_change, Vector7::zeros());

        let x = ContactNormal::at_origin(Vector3::x()).unwrap();
        let mob = mobility(&j, &m, &x).unwrap();
        assert!(!mob.singular);
        assert!((mob.reflected_mass().unwrap() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn off_centre_contact_adds_rotational_mobility() {
        // n = z at r = (a, 0, 0): η = [0 0 1 0 −a 0], so w = 1/m_z + a²/I_y.
        let a = 0.05;
        let (m_z, i_y) = (2.0, 0.02);
        let m = diag_mass([1.0, 1.0, m_z, 1.0, i_y, 1.0, 1.0]);
        let contact = ContactNormal::new(Z, Vector3::new(a, 0.0, 0.0)).unwrap();
        assert_eq!(
            contact.as_vector(),
            &Vector6::new(0.0, 0.0, 1.0, 0.0, -a, 0.0)
        );
        let mob = mobility(&decoupled_jacobian(), &m, &contact).unwrap();
        assert!((mob.inverse_mass - (1.0 / m_z + a * a / i_y)).abs() < 1e-12);
    }

    #[test]
    fn peak_force_follows_the_pulse_shape() {
        let imp = predict_impact(
            &ImpactParams {
                object_mass: 0.5,
                restitution: 0.0,
            },
            &Matrix6x7::zeros(),
            &Matrix7::identity(),
            &Vector7::zeros(),
            &ContactNormal::at_origin(Z).unwrap(),
            &falling(2.0),
        )
        .unwrap();
        // Plastic impact on a wall: F̂ = m v = 1 N·s.
        assert!((imp.impulse - 1.0).abs() < 1e-12);
        let d = 0.01;
        let f = |s| imp.peak_force(d, s).unwrap();
        assert!((f(PulseShape::Rectangular) - 100.0).abs() < 1e-9);
        assert!((f(PulseShape::HalfSine) - 50.0 * core::f64::consts::PI).abs() < 1e-9);
        assert!((f(PulseShape::Triangular) - 200.0).abs() < 1e-9);
        assert!(matches!(
            imp.peak_force(0.0, PulseShape::HalfSine),
            Err(ImpactError::Input(InputError::NotPositive {
                field: "duration",
                ..
            }))
        ));
    }

    #[test]
    fn bad_inputs_are_errors() {
        let j = decoupled_jacobian();
        let id = Matrix7::identity();
        let z7 = Vector7::zeros();
        let c = ContactNormal::at_origin(Z).unwrap();
        let v = falling(1.0);
        let p = ImpactParams::default();
        assert_eq!(
            ContactNormal::at_origin(Vector3::zeros()),
            Err(ImpactError::ZeroNormal)
        );
        let mut not_spd = id;
        not_spd[(3, 3)] = -1.0;
        assert_eq!(
            predict_impact(&p, &j, &not_spd, &z7, &c, &v),
            Err(ImpactError::MassNotPositiveDefinite)
        );
        let bad_e = ImpactParams {
            restitution: 1.2,
            ..p
        };
        assert!(matches!(
            predict_impact(&bad_e, &j, &id, &z7, &c, &v),
            Err(ImpactError::Input(InputError::OutOfRange {
                field: "restitution",
                ..
            }))
        ));
        let bad_m = ImpactParams {
            object_mass: -0.5,
            ..p
        };
        assert!(predict_impact(&bad_m, &j, &id, &z7, &c, &v).is_err());
        let mut nan_j = j;
        nan_j[(0, 0)] = f64::NAN;
        assert_eq!(
            predict_impact(&p, &nan_j, &id, &z7, &c, &v),
            Err(ImpactError::Input(InputError::NonFinite {
                field: "jacobian"
            }))
        );
        let mut nan_dq = z7;
        nan_dq[1] = f64::NAN;
        assert!(predict_impact(&p, &j, &id, &nan_dq, &c, &v).is_err());
    }
}
