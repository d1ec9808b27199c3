//! Cartesian impedance control with variable stiffness (paper §III-C, DESIGN §7).
//!
//! Each tick [`CartesianImpedance::compute`] turns the measured state, a desired pose and twist
//! and the stiffness to apply into joint torques for a Franka torque controller (without
//! gravity, which the robot adds from its own model):
//!
//! ```text
//! e      = [p_d − p ; log(q_d ⊗ q⁻¹)]       pose error in O, m and rad (short way: q_d·q ≥ 0)
//! ė      = ẋ_d − J·q̇                         twist error, m/s and rad/s
//! F      = K·e + D·ė + Λ·ẍ_d                  commanded wrench at the EE origin, N and Nm,
//!                                             with the target's acceleration fed forward
//! τ_null = (I − Jᵀ Λ J M⁻¹)·(k_n (q_n − q) + d_n (q̇_n − q̇))   posture torque in the
//!                                             dynamically consistent null space, Λ = (J M⁻¹ Jᵀ)⁻¹
//! τ      = Jᵀ F + τ_null + C(q, q̇)q̇
//! ```
//!
//! followed by saturation to a fraction of τ_max — of the command plus the gravity torque the
//! robot adds (the state's `gravity`), since the joints carry both — and, against the last
//! commanded torque, to a fraction of the robot's torque-rate limit — the same chain as franka_example_controllers'
//! Cartesian impedance example (error → wrench → Jᵀ → null space → Coriolis → saturation), with
//! fixed-size matrices and no locks.
//!
//! Choices the paper leaves open, and why:
//! - **Orientation error** is the rotation vector θ·u of q_d ⊗ q⁻¹ (axis-angle in `O`), not the
//!   quaternion's vector part sin(θ/2)·u that the Franka example uses: with θ·u the rotational
//!   stiffness is what it says (Nm/rad) at small angles instead of half of it.
//! - **Rotational stiffness** defaults to [`Gains::DEFAULT_ROTATIONAL_STIFFNESS`] (see there);
//!   the paper gives only the translational 750 N/m.
//! - **Damping**: the paper writes diag(D) = 2ζ·√diag(K), ζ = 0.707 (it calls this a "double
//!   diagonal" method, but the formula is element-wise). For a non-diagonal K (the learned HVS
//!   is a full SPD 3×3) we read it literally: D is diagonal with D_ii = 2ζ√K_ii and zero off the
//!   diagonal. It assumes unit mass per axis, so the achieved damping ratio depends on the
//!   robot's inertia. [`DampingDesign::DoubleDiagonalisation`] (Albu-Schäffer et al. 2003) uses
//!   the operational inertia Λ instead and gives every mode of the pair (Λ, K) the ratio ζ.
//! - **Null space**: the projector is the dynamically consistent one, so the posture torque
//!   produces no EE acceleration (J M⁻¹ τ_null = 0): it cannot disturb the impedance during an
//!   impact. It needs Λ, which this law has at hand anyway (it is factorised once per tick and
//!   shared with the double-diagonalisation damping). The Franka example's Jᵀ·pinv(Jᵀ) form
//!   projects with the identity metric and leaks posture torques into EE accelerations.
//!   Near a singularity (Λ⁻¹ ill-conditioned) the posture term is dropped and the damping falls
//!   back to element-wise; the status says so.
//! - **Bad input** (NaN/∞, a non-unit quaternion, a stiffness that is not symmetric positive
//!   semi-definite, a mass matrix that is not positive definite, an overflowing result) never
//!   reaches the robot: the last command is ramped towards zero at the rate limit, i.e. the
//!   arm is left floating in the robot's gravity compensation, and the status names the cause.
//!   Zero is the one command that does not rely on the state that just proved untrustworthy.

use core::fmt;

use nalgebra::{Cholesky, Const, Matrix3, Matrix6, SymmetricEigen, UnitQuaternion, Vector3};

use crate::error::{InputError, all_finite, in_range};
use crate::impact::mobility_matrices;
use crate::limits::{CONTROL_PERIOD, RobotLimits};
use crate::types::{JOINTS, Pose, ROTATION_TOLERANCE, RobotState, Twist, Vector6, Vector7};

/// How the damping matrix is derived from the stiffness.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum DampingDesign {
    /// The paper's D = diag(2ζ√K_ii): per axis, as if every axis had unit mass.
    #[default]
    ElementWise,
    /// Double diagonalisation with the operational inertia Λ (Albu-Schäffer et al., ICRA 2003):
    /// Λ = LLᵀ, L⁻¹KL⁻ᵀ = UΣUᵀ, D = 2ζ·L·U·√Σ·Uᵀ·Lᵀ. Falls back to element-wise where Λ is
    /// ill-conditioned.
    DoubleDiagonalisation,
}

/// Controller configuration, validated once by [`CartesianImpedance::new`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControllerConfig {
    /// The arm whose torque and torque-rate limits bound the command. Default: Panda.
    pub limits: RobotLimits,
    /// Control period, s. Default 1 ms (the FCI rate); the rate limit scales with it.
    pub period: f64,
    /// Damping ratio ζ. Default 0.707 (paper, after Ott 2008).
    pub damping_ratio: f64,
    /// Damping design. Default [`DampingDesign::ElementWise`] (the paper's).
    pub damping: DampingDesign,
    /// Null-space posture stiffness k_n, Nm/rad. Default 10: enough to keep the elbow from
    /// drifting over a catch, small beside the task torques (≈ 750 N/m × 0.5 m lever).
    pub null_space_stiffness: f64,
    /// Null-space posture damping d_n, Nm·s/rad. Default 2√k_n ≈ 6.3 (critical for unit
    /// inertia).
    pub null_space_damping: f64,
    /// Commanded torques are clamped to this fraction of τ_max. Default 0.95.
    pub torque_fraction: f64,
    /// Torque changes per period are clamped to this fraction of dτ_max·period, strictly below
    /// one. Default 0.95, i.e. 0.95 Nm per 1 ms tick: the FR3 protocol quantises torques to f32
    /// (a relative error of 6e-8, ≤ 1e-5 Nm at 87 Nm), so 0.05 Nm covers the rounding of two
    /// consecutive commands many times over.
    pub torque_rate_fraction: f64,
    /// Λ⁻¹ counts as ill-conditioned when its smallest Cholesky pivot squared falls below this
    /// fraction of its trace. Default 1e-6 (a reflected mass a million times the lightest
    /// direction's).
    pub singular_ratio: f64,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        Self {
            limits: RobotLimits::PANDA,
            period: CONTROL_PERIOD,
            damping_ratio: 0.707,
            damping: DampingDesign::ElementWise,
            null_space_stiffness: 10.0,
            null_space_damping: 2.0 * libm::sqrt(10.0),
            torque_fraction: 0.95,
            torque_rate_fraction: 0.95,
            singular_ratio: 1e-6,
        }
    }
}

impl ControllerConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), ControlError> {
        in_range("control.period", self.period, 1e-4, 1e-2)?;
        in_range("control.damping_ratio", self.damping_ratio, 0.0, 2.0)?;
        in_range(
            "control.null_space_stiffness",
            self.null_space_stiffness,
            0.0,
            1e3,
        )?;
        in_range(
            "control.null_space_damping",
            self.null_space_damping,
            0.0,
            1e3,
        )?;
        in_range("control.torque_fraction", self.torque_fraction, 0.0, 1.0)?;
        if self.torque_fraction <= 0.0 {
            return Err(InputError::NotPositive {
                field: "control.torque_fraction",
                value: self.torque_fraction,
            }
            .into());
        }
        // Strictly inside (0, 1): the robot's own limit must never be reached.
        in_range(
            "control.torque_rate_fraction",
            self.torque_rate_fraction,
            f64::MIN_POSITIVE,
            1.0 - 1e-6,
        )?;
        in_range(
            "control.singular_ratio",
            self.singular_ratio,
            f64::MIN_POSITIVE,
            0.1,
        )?;
        for (&t, &r) in self
            .limits
            .joint
            .tau_max
            .iter()
            .zip(&self.limits.joint.dtau_max)
        {
            crate::error::positive("control.limits.tau_max", t)?;
            crate::error::positive("control.limits.dtau_max", r)?;
        }
        Ok(())
    }

    /// The torque bound per joint, Nm.
    pub fn torque_limit(&self) -> Vector7 {
        self.limits.tau_max() * self.torque_fraction
    }

    /// The largest torque change per joint in one period, Nm.
    pub fn torque_step(&self) -> Vector7 {
        self.limits.torque_step(self.period) * self.torque_rate_fraction
    }
}

/// Configuration errors of the controller.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum ControlError {
    /// A configuration field is invalid.
    Invalid(InputError),
}

impl From<InputError> for ControlError {
    fn from(e: InputError) -> Self {
        Self::Invalid(e)
    }
}

impl fmt::Display for ControlError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(e) => e.fmt(f),
        }
    }
}

impl core::error::Error for ControlError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Invalid(e) => Some(e),
        }
    }
}

/// Where the controller should take the EE, and the posture for the null space.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Target {
    /// Desired EE pose x_d in `O`.
    pub pose: Pose,
    /// Desired EE twist ẋ_d in `O`, m/s and rad/s.
    pub twist: Twist,
    /// Desired EE acceleration ẍ_d in `O`, m/s² and rad/s²: fed forward as Λ·ẍ_d, so the EE
    /// follows an accelerating target without the lag K·e = Λ·ẍ_d would otherwise need. Zero
    /// for none.
    pub acceleration: Twist,
    /// Desired joint posture q_n for the null-space term, rad.
    pub posture: Vector7,
    /// Desired joint velocity q̇_n for the null-space term, rad/s: the self-motion the null
    /// space damps towards (zero damps all self-motion).
    pub joint_velocity: Vector7,
}

/// The stiffness to apply this tick. Damping follows from it (see [`DampingDesign`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Gains {
    /// Translational stiffness K_t, N/m: symmetric positive semi-definite, possibly full (the
    /// learned HVS).
    pub translational: Matrix3<f64>,
    /// Rotational stiffness K_r, Nm/rad: symmetric positive semi-definite.
    pub rotational: Matrix3<f64>,
}

impl Gains {
    /// The paper's constant stiffness, 750 N/m per axis (§IV).
    pub const PAPER_TRANSLATIONAL_STIFFNESS: f64 = 750.0;

    /// Default rotational stiffness per axis, Nm/rad. The paper gives none; 20 Nm/rad is our
    /// choice. It holds the plate level under the ball: a 0.5 kg ball resting 5 cm off-centre
    /// (0.25 Nm) tilts it by 0.7°, a 25 N impact peak there (1.25 Nm) by 3.6° — small enough
    /// that the ball does not roll off. Much stiffer costs stability: with the paper's
    /// element-wise damping (2ζ√20 ≈ 6.3 Nm·s/rad, unit inertia assumed) acting on the
    /// plate's ≈ 0.007 kg·m² about the last joint, the 1 ms discrete damping step D·T/I is
    /// already ≈ 0.9 (unstable at 2).
    pub const DEFAULT_ROTATIONAL_STIFFNESS: f64 = 20.0;

    /// `translational` with the default rotational stiffness.
    pub fn new(translational: Matrix3<f64>) -> Self {
        Self {
            translational,
            rotational: Matrix3::identity() * Self::DEFAULT_ROTATIONAL_STIFFNESS,
        }
    }

    /// `k` N/m on every translational axis, default rotational stiffness.
    pub fn isotropic(k: f64) -> Self {
        Self::new(Matrix3::identity() * k)
    }

    /// The 6×6 block-diagonal stiffness [K_t 0; 0 K_r].
    pub fn stiffness(&self) -> Matrix6<f64> {
        let mut k = Matrix6::zeros();
        k.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.translational);
        k.fixed_view_mut::<3, 3>(3, 3).copy_from(&self.rotational);
        k
    }

    /// Refuses a block that is not finite, not symmetric (to 1e-9 relative) or not positive
    /// semi-definite, naming it.
    pub fn validate(&self) -> Result<(), InputError> {
        check_psd("gains.translational", &self.translational)?;
        check_psd("gains.rotational", &self.rotational)
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::isotropic(Self::PAPER_TRANSLATIONAL_STIFFNESS)
    }
}

fn check_psd(field: &'static str, k: &Matrix3<f64>) -> Result<(), InputError> {
    all_finite(field, k.iter())?;
    let scale = k.amax().max(1.0);
    if (k - k.transpose()).amax() > 1e-9 * scale {
        return Err(InputError::Malformed {
            field,
            reason: "stiffness must be symmetric",
        });
    }
    // A tiny shift lets a singular (e.g. zero) stiffness pass and refuses a negative one.
    if Cholesky::new(k + Matrix3::identity() * (1e-12 * scale)).is_none() {
        return Err(InputError::Malformed {
            field,
            reason: "stiffness must be positive semi-definite",
        });
    }
    Ok(())
}

/// Why a tick's command was not computed from the law.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ControlFault {
    /// An input is NaN/∞ or malformed; the field is named.
    Input(InputError),
    /// The model's mass matrix is not positive definite.
    MassNotPositiveDefinite,
    /// The law overflowed (finite but absurd inputs) and produced NaN or ∞.
    NonFiniteResult,
}

/// How a tick went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ControlStatus {
    /// The full law was applied.
    #[default]
    Nominal,
    /// Λ⁻¹ is ill-conditioned (near a kinematic singularity): the posture term was dropped and
    /// the damping computed element-wise.
    NearSingular,
    /// The law could not be evaluated: the last command was ramped towards zero.
    Fault(ControlFault),
}

/// One tick's command and what went into it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Output {
    /// Joint torques to command (without gravity), Nm. Always finite, within the torque limit
    /// and within one rate step of the previous command.
    pub torque: Vector7,
    /// How the tick went.
    pub status: ControlStatus,
    /// Pose error e = x_d ⊖ x, m and rad (zero on a fault).
    pub pose_error: Vector6,
    /// Commanded wrench K·e + D·ė at the EE origin, N and Nm (zero on a fault).
    pub wrench: Vector6,
    /// The stiffness applied (zero on a fault).
    pub stiffness: Matrix6<f64>,
    /// The damping applied (zero on a fault).
    pub damping: Matrix6<f64>,
    /// Some joint's torque was clamped to the torque limit.
    pub torque_saturated: bool,
    /// Some joint's torque change was clamped to the rate limit.
    pub rate_limited: bool,
}

/// The Cartesian impedance controller. Owns its state: the last commanded torque.
#[derive(Debug, Clone)]
pub struct CartesianImpedance {
    config: ControllerConfig,
    torque_limit: Vector7,
    torque_step: Vector7,
    last: Vector7,
}

/// The law's result before saturation.
struct Law {
    torque: Vector7,
    pose_error: Vector6,
    wrench: Vector6,
    stiffness: Matrix6<f64>,
    damping: Matrix6<f64>,
    near_singular: bool,
}

impl CartesianImpedance {
    /// A controller for `config`, with a last command of zero (the robot's state before the
    /// first command).
    pub fn new(config: ControllerConfig) -> Result<Self, ControlError> {
        config.validate()?;
        Ok(Self {
            config,
            torque_limit: config.torque_limit(),
            torque_step: config.torque_step(),
            last: Vector7::zeros(),
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ControllerConfig {
        &self.config
    }

    /// The last commanded torque, Nm.
    pub fn last_torque(&self) -> &Vector7 {
        &self.last
    }

    /// Sets the torque the robot was last commanded (e.g. when taking over from another
    /// controller), clamped into the torque limit; a non-finite entry counts as zero.
    pub fn reset(&mut self, last_torque: &Vector7) {
        self.last = Vector7::from_fn(|i, _| {
            let t = last_torque[i];
            let lim = self.torque_limit[i];
            if t.is_finite() {
                t.clamp(-lim, lim)
            } else {
                0.0
            }
        });
    }

    /// One tick of the law for `state` towards `target` with `gains`. Never allocates or
    /// panics; on bad input the command is ramped towards zero and the status says why.
    pub fn compute(&mut self, state: &RobotState, target: &Target, gains: &Gains) -> Output {
        match self.law(state, target, gains) {
            Ok(law) => {
                let (torque, torque_saturated, rate_limited) =
                    self.saturate(&law.torque, &state.gravity);
                self.last = torque;
                Output {
                    torque,
                    status: if law.near_singular {
                        ControlStatus::NearSingular
                    } else {
                        ControlStatus::Nominal
                    },
                    pose_error: law.pose_error,
                    wrench: law.wrench,
                    stiffness: law.stiffness,
                    damping: law.damping,
                    torque_saturated,
                    rate_limited,
                }
            }
            Err(fault) => self.fault(fault),
        }
    }

    fn law(&self, state: &RobotState, target: &Target, gains: &Gains) -> Result<Law, ControlFault> {
        state.validate().map_err(ControlFault::Input)?;
        check_unit(
            "robot_state.ee_pose.orientation",
            &state.ee_pose.orientation,
        )?;
        validate_target(target).map_err(ControlFault::Input)?;
        gains.validate().map_err(ControlFault::Input)?;

        let p = &state.ee_pose;
        let d = &target.pose;
        let rot = orientation_error(&d.orientation, &p.orientation);
        let pt = d.position - p.position;
        let pose_error = Vector6::new(pt.x, pt.y, pt.z, rot.x, rot.y, rot.z);
        let twist_error = target.twist.to_vector() - state.jacobian * state.dq;

        let (minv_jt, lambda_inv) = mobility_matrices(&state.jacobian, &state.mass)
            .map_err(|_| ControlFault::MassNotPositiveDefinite)?;
        let inertia = Cholesky::new(lambda_inv).filter(|c| {
            let pivot_min = c.l_dirty().diagonal().min();
            pivot_min * pivot_min >= self.config.singular_ratio * lambda_inv.trace()
        });

        let stiffness = gains.stiffness();
        let zeta = self.config.damping_ratio;
        let damping = match (self.config.damping, &inertia) {
            (DampingDesign::DoubleDiagonalisation, Some(c)) => {
                double_diagonal_from_factor(&stiffness, c, zeta)
                    .unwrap_or_else(|| element_wise_damping(&stiffness, zeta))
            }
            _ => element_wise_damping(&stiffness, zeta),
        };
        let feedforward = match &inertia {
            Some(c) => c.solve(&target.acceleration.to_vector()),
            None => Vector6::zeros(),
        };
        let wrench = stiffness * pose_error + damping * twist_error;
        let jt = state.jacobian.transpose();

        let null_space = match &inertia {
            Some(c) => {
                let posture = (target.posture - state.q) * self.config.null_space_stiffness
                    + (target.joint_velocity - state.dq) * self.config.null_space_damping;
                // J M⁻¹ τ₀ = (M⁻¹Jᵀ)ᵀ τ₀ (M symmetric); Λ·y by the Cholesky factor of Λ⁻¹.
                let y = minv_jt.transpose() * posture;
                posture - jt * c.solve(&y)
            }
            None => Vector7::zeros(),
        };
        let torque = jt * (wrench + feedforward) + null_space + state.coriolis;
        if !torque.iter().all(|t| t.is_finite()) {
            return Err(ControlFault::NonFiniteResult);
        }
        Ok(Law {
            torque,
            pose_error,
            wrench,
            stiffness,
            damping,
            near_singular: inertia.is_none(),
        })
    }

    /// Clamps so that the joint carries at most the torque limit with the robot's gravity
    /// torque `gravity` added, then to one rate step from the last command (the last command is
    /// inside the command's own limit, so the rate step never breaks it).
    fn saturate(&self, raw: &Vector7, gravity: &Vector7) -> (Vector7, bool, bool) {
        let (mut saturated, mut limited) = (false, false);
        let mut out = Vector7::zeros();
        for j in 0..JOINTS {
            let (lim, step, last) = (self.torque_limit[j], self.torque_step[j], self.last[j]);
            // With more gravity than the limit (a bad model) the command's own limit remains.
            let g = gravity[j].clamp(-lim, lim);
            let t = raw[j].clamp(-lim - g, lim - g).clamp(-lim, lim);
            saturated |= t != raw[j];
            let r = t.clamp(last - step, last + step);
            limited |= r != t;
            out[j] = r.clamp(-lim, lim);
        }
        (out, saturated, limited)
    }

    /// Ramps the last command towards zero by at most one rate step.
    fn fault(&mut self, fault: ControlFault) -> Output {
        let torque = Vector7::from_fn(|j, _| {
            let step = self.torque_step[j];
            self.last[j] - self.last[j].clamp(-step, step)
        });
        self.last = torque;
        Output {
            torque,
            status: ControlStatus::Fault(fault),
            pose_error: Vector6::zeros(),
            wrench: Vector6::zeros(),
            stiffness: Matrix6::zeros(),
            damping: Matrix6::zeros(),
            torque_saturated: false,
            rate_limited: false,
        }
    }
}

fn check_unit(field: &'static str, q: &UnitQuaternion<f64>) -> Result<(), ControlFault> {
    if (q.coords.norm() - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(ControlFault::Input(InputError::Malformed {
            field,
            reason: "quaternion is not of unit length",
        }));
    }
    Ok(())
}

fn validate_target(target: &Target) -> Result<(), InputError> {
    if !target.pose.is_finite() {
        return Err(InputError::NonFinite {
            field: "target.pose",
        });
    }
    if (target.pose.orientation.coords.norm() - 1.0).abs() > ROTATION_TOLERANCE {
        return Err(InputError::Malformed {
            field: "target.pose.orientation",
            reason: "quaternion is not of unit length",
        });
    }
    all_finite("target.twist", target.twist.to_vector().iter())?;
    all_finite(
        "target.acceleration",
        target.acceleration.to_vector().iter(),
    )?;
    all_finite("target.posture", target.posture.iter())?;
    all_finite("target.joint_velocity", target.joint_velocity.iter())?;
    Ok(())
}

/// The orientation error as a rotation vector θ·u in `O` (rad): the rotation that takes
/// `current` to `desired`, q_e = q_d ⊗ q⁻¹, the short way round — q_d is negated when
/// q_d·q < 0, since q and −q are the same orientation, so θ ≤ π.
pub fn orientation_error(
    desired: &UnitQuaternion<f64>,
    current: &UnitQuaternion<f64>,
) -> Vector3<f64> {
    let mut qd = *desired.quaternion();
    if qd.coords.dot(&current.coords) < 0.0 {
        qd = -qd;
    }
    let qe = qd * current.quaternion().conjugate();
    let (v, w) = (qe.imag(), qe.w); // w = q_d·q ≥ 0 after the flip
    let n = v.norm();
    if n > 1e-12 {
        v * (2.0 * libm::atan2(n, w) / n)
    } else {
        v * 2.0 // θ·u = 2·atan2(n, w)/n · v → 2v as n → 0 with w → 1
    }
}

/// The paper's damping: D = diag(2ζ√K_ii), zero off the diagonal (negative rounding of a
/// diagonal entry counts as zero).
pub fn element_wise_damping(stiffness: &Matrix6<f64>, damping_ratio: f64) -> Matrix6<f64> {
    Matrix6::from_diagonal(
        &stiffness
            .diagonal()
            .map(|k| 2.0 * damping_ratio * libm::sqrt(k.max(0.0))),
    )
}

/// Double-diagonalisation damping (Albu-Schäffer et al. 2003) for stiffness K and inverse
/// operational inertia Λ⁻¹: D = 2ζ·L·U·√Σ·Uᵀ·Lᵀ with Λ = LLᵀ and L⁻¹KL⁻ᵀ = UΣUᵀ, so that
/// every mode of (Λ, K) gets damping ratio ζ. `None` if Λ⁻¹ is not positive definite or the
/// eigen-decomposition does not converge.
pub fn double_diagonal_damping(
    stiffness: &Matrix6<f64>,
    inverse_inertia: &Matrix6<f64>,
    damping_ratio: f64,
) -> Option<Matrix6<f64>> {
    if !stiffness
        .iter()
        .chain(inverse_inertia.iter())
        .all(|x| x.is_finite())
    {
        return None;
    }
    let sym = (inverse_inertia + inverse_inertia.transpose()) * 0.5;
    double_diagonal_from_factor(stiffness, &Cholesky::new(sym)?, damping_ratio)
}

/// Eigen-decomposition sweeps allowed (a 6×6 converges in a handful; the bound keeps the cost
/// bounded on adversarial input).
const EIGEN_MAX_ITERATIONS: usize = 200;

/// The double-diagonalisation damping from the Cholesky factor C of Λ⁻¹ = CCᵀ. With L = C⁻ᵀ
/// (Λ = LLᵀ; any factor of Λ gives the same D), L⁻¹KL⁻ᵀ = CᵀKC and D = 2ζ·C⁻ᵀ·(CᵀKC)^½·C⁻¹.
fn double_diagonal_from_factor(
    stiffness: &Matrix6<f64>,
    inverse_inertia: &Cholesky<f64, Const<6>>,
    damping_ratio: f64,
) -> Option<Matrix6<f64>> {
    let c = inverse_inertia.l();
    let kc = c.transpose() * stiffness * c;
    let kc = (kc + kc.transpose()) * 0.5;
    // nalgebra's symmetric eigen-solver unwraps on NaN: only finite matrices go in.
    if !kc.iter().all(|x| x.is_finite()) {
        return None;
    }
    let eig = SymmetricEigen::try_new(kc, f64::EPSILON, EIGEN_MAX_ITERATIONS)?;
    let root = eig.eigenvalues.map(|s| libm::sqrt(s.max(0.0)));
    let u = &eig.eigenvectors;
    let s = u * Matrix6::from_diagonal(&root) * u.transpose() * (2.0 * damping_ratio);
    // X = C⁻ᵀ S, then Dᵀ = C⁻ᵀ Xᵀ.
    let x = c.tr_solve_lower_triangular(&s)?;
    let d = c.tr_solve_lower_triangular(&x.transpose())?;
    let d = (d + d.transpose()) * 0.5;
    d.iter().all(|x| x.is_finite()).then_some(d)
}
