//! Human-arm endpoint stiffness from arm geometry and muscle activation (Wu et al., Sensors
//! 2020; the paper's eq. (10)–(12)).
//!
//! The stiffness ellipsoid's major axis points from the shoulder to the hand (`l`), its minor
//! axis is normal to the arm triangle (`n = r × l`, `r` from shoulder to elbow), and the median
//! axis `m = (r × l) × l` completes the frame (eq. 10). The axis ratios are `λ₂/λ₁ = α₁/d₁` with
//! `d₁ = ‖l‖` and `λ₃/λ₁ = α₂·d₂` with `d₂` the elbow's distance from the major axis. As printed,
//! `d₂ = r·m/‖m‖` is negative for every real arm (`m` points away from the elbow), so we use its
//! magnitude (DESIGN §6). The shape `D_s` is normalised to unit determinant and the volume comes
//! from co-contraction, `A_cc(p) = c₁·p + c₂` (eq. 11), so `det K = A_cc³` (eq. 12:
//! `K = V·A_cc·D_s·Vᵀ`).
//!
//! Both arms are measured; the left arm is mirrored into the right arm's frame with
//! [`ArmMarkers::mirrored`] before the two stiffnesses are averaged.

use nalgebra::{Matrix3, Vector3};

use crate::error::{InputError, all_finite, in_range, positive};

/// Shortest admissible segment and arm-triangle size, m: below it the geometry is degenerate.
pub const MIN_ARM_GEOMETRY: f64 = 1e-3;

/// Marker positions of one arm, m, in the demonstration frame (x forward from the subject, y to
/// the subject's left, z up).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArmMarkers {
    /// Centre of the shoulder joint.
    pub shoulder: Vector3<f64>,
    /// Centre of the elbow joint.
    pub elbow: Vector3<f64>,
    /// The hand (palm centre).
    pub hand: Vector3<f64>,
}

impl ArmMarkers {
    /// The same arm reflected in the sagittal plane (y ↦ −y): a left arm becomes a right arm.
    ///
    /// Stiffness depends only on marker differences, so where the plane lies does not matter.
    pub fn mirrored(&self) -> Self {
        let m = |v: Vector3<f64>| Vector3::new(v.x, -v.y, v.z);
        Self {
            shoulder: m(self.shoulder),
            elbow: m(self.elbow),
            hand: m(self.hand),
        }
    }
}

/// Parameters of the stiffness model.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessParams {
    /// Slope of the co-contraction term `A_cc(p) = c₁·p + c₂`, N/m per unit activation.
    pub c1: f64,
    /// Offset of the co-contraction term, N/m.
    pub c2: f64,
    /// Median-to-major axis ratio times `d₁`, m.
    pub alpha1: f64,
    /// Minor-to-major axis ratio per metre of `d₂`, 1/m.
    pub alpha2: f64,
}

impl Default for StiffnessParams {
    /// The averages of the four subjects identified by Wu et al. 2020, as used by the paper
    /// (§II-D): c₁ = 2033.325, c₂ = 140.606, α₁ = 0.255, α₂ = 2.815.
    fn default() -> Self {
        Self {
            c1: 2033.325,
            c2: 140.606,
            alpha1: 0.255,
            alpha2: 2.815,
        }
    }
}

impl StiffnessParams {
    /// Checks that every parameter is finite and positive.
    pub fn validate(&self) -> Result<(), InputError> {
        positive("stiffness.c1", self.c1)?;
        positive("stiffness.c2", self.c2)?;
        positive("stiffness.alpha1", self.alpha1)?;
        positive("stiffness.alpha2", self.alpha2)?;
        Ok(())
    }

    /// Co-contraction (ellipsoid volume) term `A_cc(p)`, N/m (eq. 11).
    pub fn co_contraction(&self, activation: f64) -> f64 {
        self.c1 * activation + self.c2
    }
}

/// The principal frame and eigenvalues of one arm's endpoint stiffness.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessEllipsoid {
    /// Columns: major (shoulder→hand), median (in the arm plane) and minor (normal) axes.
    pub axes: Matrix3<f64>,
    /// Eigenvalues along `axes`, N/m.
    pub eigenvalues: Vector3<f64>,
}

impl StiffnessEllipsoid {
    /// `V·diag(λ)·Vᵀ`, N/m.
    pub fn matrix(&self) -> Matrix3<f64> {
        self.axes * Matrix3::from_diagonal(&self.eigenvalues) * self.axes.transpose()
    }
}

/// The stiffness ellipsoid of one arm (eq. 10–11) for a normalised biceps activation
/// `activation ∈ [0, 1]`.
pub fn arm_stiffness_ellipsoid(
    markers: &ArmMarkers,
    activation: f64,
    params: &StiffnessParams,
) -> Result<StiffnessEllipsoid, InputError> {
    params.validate()?;
    all_finite("markers.shoulder", markers.shoulder.iter())?;
    all_finite("markers.elbow", markers.elbow.iter())?;
    all_finite("markers.hand", markers.hand.iter())?;
    in_range("activation", activation, 0.0, 1.0)?;
    let l = markers.hand - markers.shoulder;
    let r = markers.elbow - markers.shoulder;
    let n = r.cross(&l);
    let m = n.cross(&l);
    let d1 = l.norm();
    if d1 < MIN_ARM_GEOMETRY || r.norm() < MIN_ARM_GEOMETRY {
        return Err(InputError::Malformed {
            field: "markers",
            reason: "a segment is shorter than 1 mm",
        });
    }
    // ‖r × l‖/‖l‖ is the elbow's distance from the major axis, i.e. |d₂|.
    let d2 = n.norm() / d1;
    if d2 < MIN_ARM_GEOMETRY {
        return Err(InputError::Malformed {
            field: "markers",
            reason: "the arm is straight: the elbow lies on the shoulder-hand line",
        });
    }
    let axes = Matrix3::from_columns(&[l / d1, m / m.norm(), n / n.norm()]);
    let ratio2 = params.alpha1 / d1;
    let ratio3 = params.alpha2 * d2;
    let norm = libm::cbrt(ratio2 * ratio3);
    let a_cc = params.co_contraction(activation);
    Ok(StiffnessEllipsoid {
        axes,
        eigenvalues: Vector3::new(1.0, ratio2, ratio3) * (a_cc / norm),
    })
}

/// Endpoint stiffness `K = V·A_cc(p)·D_s·Vᵀ` of one arm, N/m (eq. 12).
pub fn arm_endpoint_stiffness(
    markers: &ArmMarkers,
    activation: f64,
    params: &StiffnessParams,
) -> Result<Matrix3<f64>, InputError> {
    arm_stiffness_ellipsoid(markers, activation, params).map(|e| e.matrix())
}

/// The mean of the right arm's stiffness and the mirrored left arm's, in the right arm's frame,
/// N/m: the per-sample human stiffness the paper learns (§III-A).
pub fn bimanual_stiffness(
    right: &ArmMarkers,
    right_activation: f64,
    left: &ArmMarkers,
    left_activation: f64,
    params: &StiffnessParams,
) -> Result<Matrix3<f64>, InputError> {
    let kr = arm_endpoint_stiffness(right, right_activation, params)?;
    let kl = arm_endpoint_stiffness(&left.mirrored(), left_activation, params)?;
    Ok((kr + kl) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn right_arm() -> ArmMarkers {
        ArmMarkers {
            shoulder: Vector3::new(0.0, -0.19, 1.40),
            elbow: Vector3::new(0.04, -0.20, 1.11),
            hand: Vector3::new(0.38, -0.17, 1.12),
        }
    }

    #[test]
    fn eigen_structure_matches_the_construction() {
        let p = StiffnessParams::default();
        let e = arm_stiffness_ellipsoid(&right_arm(), 0.4, &p).unwrap();
        let k = e.matrix();
        for i in 0..3 {
            let v = e.axes.column(i);
            assert!((k * v - v * e.eigenvalues[i]).norm() < 1e-9 * e.eigenvalues[0]);
        }
        let det = e.eigenvalues.iter().product::<f64>();
        assert!((det / p.co_contraction(0.4).powi(3) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn straight_arm_and_bad_activation_are_refused() {
        let mut a = right_arm();
        a.elbow = (a.shoulder + a.hand) * 0.5;
        let p = StiffnessParams::default();
        assert_eq!(
            arm_endpoint_stiffness(&a, 0.5, &p).unwrap_err().field(),
            "markers"
        );
        assert_eq!(
            arm_endpoint_stiffness(&right_arm(), 1.5, &p)
                .unwrap_err()
                .field(),
            "activation"
        );
    }
}
