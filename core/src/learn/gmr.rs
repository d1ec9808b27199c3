//! Gaussian mixture regression with one input (time or displacement since contact).
//!
//! A GMM over `[s; y]` conditioned on the input `s` gives (Calinon's GMR):
//! `h_k(s) ∝ π_k·N(s; μ_s,k, σ²_k)`, `m_k(s) = μ_y,k + Σ_ys,k/σ²_k·(s − μ_s,k)`,
//! mean `Σ h_k·m_k` and covariance `Σ h_k·(Σ_y|s,k + (m_k − mean)(m_k − mean)ᵀ)` with the
//! conditional `Σ_y|s,k = Σ_yy,k − Σ_ys,k·Σ_ys,kᵀ/σ²_k`. Everything that does not depend on `s`
//! is precomputed in [`Gmr::new`]; an evaluation costs a fixed number of products per component.

use nalgebra::{Matrix3, SMatrix, SVector, Vector3, Vector6};

use crate::error::{InputError, finite, in_range, positive};
use crate::learn::vech::decode_stiffness;
use crate::learn::{LearnError, count, is_spd};

/// Largest number of mixture components a [`Gmr`] holds.
pub const GMR_CAPACITY: usize = 16;

/// Tolerance on the mixture weights summing to one.
pub const WEIGHT_SUM_TOLERANCE: f64 = 1e-6;

/// One component of a GMM over `[input; output]`, split into its input and output blocks.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GaussianComponent<const O: usize> {
    /// Mixture weight `π_k`, in (0, 1] (to [`WEIGHT_SUM_TOLERANCE`]).
    pub weight: f64,
    /// Input mean `μ_s`.
    pub input_mean: f64,
    /// Input variance `σ²`.
    pub input_variance: f64,
    /// Output mean `μ_y`.
    pub output_mean: SVector<f64, O>,
    /// Output–input covariance `Σ_ys`.
    pub cross_covariance: SVector<f64, O>,
    /// Output covariance `Σ_yy`.
    pub output_covariance: SMatrix<f64, O, O>,
}

/// Mean and covariance of the output at one input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GmrOutput<const O: usize> {
    /// Conditional mean.
    pub mean: SVector<f64, O>,
    /// Conditional covariance (symmetric positive semi-definite).
    pub covariance: SMatrix<f64, O, O>,
}

/// A GMR model with `O` outputs and at most [`GMR_CAPACITY`] components.
#[derive(Debug, Clone, PartialEq)]
pub struct Gmr<const O: usize> {
    len: usize,
    /// `ln π_k − ½·ln(2π·σ²_k)`.
    log_scale: [f64; GMR_CAPACITY],
    input_mean: [f64; GMR_CAPACITY],
    inverse_variance: [f64; GMR_CAPACITY],
    output_mean: [SVector<f64, O>; GMR_CAPACITY],
    slope: [SVector<f64, O>; GMR_CAPACITY],
    conditional_covariance: [SMatrix<f64, O, O>; GMR_CAPACITY],
}

impl<const O: usize> Gmr<O> {
    /// Validates the components (weights in (0, 1] summing to one, finite means, SPD joint
    /// covariances) and precomputes the regression.
    pub fn new(components: &[GaussianComponent<O>]) -> Result<Self, LearnError> {
        count("components", components.len(), 1, GMR_CAPACITY)?;
        let mut g = Self {
            len: components.len(),
            log_scale: [0.0; GMR_CAPACITY],
            input_mean: [0.0; GMR_CAPACITY],
            inverse_variance: [0.0; GMR_CAPACITY],
            output_mean: [SVector::zeros(); GMR_CAPACITY],
            slope: [SVector::zeros(); GMR_CAPACITY],
            conditional_covariance: [SMatrix::zeros(); GMR_CAPACITY],
        };
        let mut weight_sum = 0.0;
        for (k, c) in components.iter().enumerate() {
            let at = LearnError::at(k);
            positive("components.weight", c.weight).map_err(&at)?;
            in_range(
                "components.weight",
                c.weight,
                0.0,
                1.0 + WEIGHT_SUM_TOLERANCE,
            )
            .map_err(&at)?;
            finite("components.input_mean", c.input_mean).map_err(&at)?;
            positive("components.input_variance", c.input_variance).map_err(&at)?;
            crate::error::all_finite("components.output_mean", c.output_mean.iter())
                .map_err(&at)?;
            crate::error::all_finite("components.cross_covariance", c.cross_covariance.iter())
                .map_err(&at)?;
            crate::error::all_finite("components.output_covariance", c.output_covariance.iter())
                .map_err(&at)?;
            let slope = c.cross_covariance / c.input_variance;
            let conditional = c.output_covariance - slope * c.cross_covariance.transpose();
            // The joint covariance is SPD iff σ² > 0 and its Schur complement is SPD.
            if !is_spd(&c.output_covariance) || !is_spd(&conditional) {
                return Err(LearnError::NotPositiveDefinite {
                    field: "components.covariance",
                    index: Some(k),
                });
            }
            weight_sum += c.weight;
            g.log_scale[k] = libm::log(c.weight)
                - 0.5 * libm::log(2.0 * core::f64::consts::PI * c.input_variance);
            g.input_mean[k] = c.input_mean;
            g.inverse_variance[k] = 1.0 / c.input_variance;
            g.output_mean[k] = c.output_mean;
            g.slope[k] = slope;
            g.conditional_covariance[k] = (conditional + conditional.transpose()) * 0.5;
        }
        in_range(
            "components.weight (sum)",
            weight_sum,
            1.0 - WEIGHT_SUM_TOLERANCE,
            1.0 + WEIGHT_SUM_TOLERANCE,
        )?;
        Ok(g)
    }

    /// Number of components.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `false`: a validated model has at least one component.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// The conditional mean and covariance of the output at `input`.
    ///
    /// Responsibilities are normalised in the log domain, so an input far outside the data
    /// still gives the nearest component's regression rather than 0/0.
    pub fn evaluate(&self, input: f64) -> Result<GmrOutput<O>, InputError> {
        finite("input", input)?;
        let n = self.len;
        let mut log_h = [f64::NEG_INFINITY; GMR_CAPACITY];
        let mut max = f64::NEG_INFINITY;
        for (k, lh) in log_h.iter_mut().enumerate().take(n) {
            let d = input - self.input_mean[k];
            *lh = self.log_scale[k] - 0.5 * d * d * self.inverse_variance[k];
            max = max.max(*lh);
        }
        let mut h = [0.0; GMR_CAPACITY];
        let mut total = 0.0;
        for (hk, lh) in h.iter_mut().zip(log_h.iter()).take(n) {
            *hk = libm::exp(*lh - max);
            total += *hk;
        }
        let mut local = [SVector::<f64, O>::zeros(); GMR_CAPACITY];
        let mut mean = SVector::<f64, O>::zeros();
        for k in 0..n {
            h[k] /= total;
            local[k] = self.output_mean[k] + self.slope[k] * (input - self.input_mean[k]);
            mean += local[k] * h[k];
        }
        let mut covariance = SMatrix::<f64, O, O>::zeros();
        for k in 0..n {
            let d = local[k] - mean;
            covariance += (self.conditional_covariance[k] + d * d.transpose()) * h[k];
        }
        Ok(GmrOutput { mean, covariance })
    }
}

/// The learned human variable stiffness (HVS): GMR from the displacement since contact to the
/// vech encoding of the stiffness, decoded and limited per axis (DESIGN §6).
#[derive(Debug, Clone, PartialEq)]
pub struct HumanVariableStiffness {
    gmr: Gmr<6>,
    displacement_max: f64,
    stiffness_max: f64,
}

/// The stiffness to command at one displacement.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StiffnessOutput {
    /// Translational stiffness, N/m, SPD.
    pub stiffness: Matrix3<f64>,
    /// The displacement was outside `[0, displacement_max]` and was saturated.
    pub input_saturated: bool,
    /// At least one diagonal element exceeded the per-axis maximum and was scaled down.
    pub limited: bool,
}

impl HumanVariableStiffness {
    /// The paper's per-axis maximum stiffness, N/m (§IV: "the empirically defined maximum of
    /// 750 N/m").
    pub const DEFAULT_STIFFNESS_MAX: f64 = 750.0;

    /// The HVS from a GMR over the encoding, the displacement at the demonstrations' lowest point
    /// (m, where the input saturates) and the per-axis maximum stiffness (N/m).
    pub fn new(gmr: Gmr<6>, displacement_max: f64, stiffness_max: f64) -> Result<Self, LearnError> {
        positive("displacement_max", displacement_max)?;
        positive("stiffness_max", stiffness_max)?;
        Ok(Self {
            gmr,
            displacement_max,
            stiffness_max,
        })
    }

    /// The regression itself.
    pub fn gmr(&self) -> &Gmr<6> {
        &self.gmr
    }

    /// Displacement at which the input saturates, m.
    pub fn displacement_max(&self) -> f64 {
        self.displacement_max
    }

    /// The displacement along the impact direction since contact ("relative distance"), m:
    /// `(x − x_c)·η` with `η` the unit impact direction (down for a falling object).
    pub fn relative_distance(
        position: &Vector3<f64>,
        contact_position: &Vector3<f64>,
        impact_direction: &Vector3<f64>,
    ) -> f64 {
        (position - contact_position).dot(impact_direction)
    }

    /// Stiffness at displacement `d` (m): `d` is saturated to `[0, displacement_max]`, the GMR
    /// mean decoded (SPD by construction), then each axis whose diagonal exceeds the maximum is
    /// scaled by the congruence `S·K·S` (S diagonal), which keeps K SPD.
    pub fn evaluate(&self, displacement: f64) -> Result<StiffnessOutput, InputError> {
        finite("displacement", displacement)?;
        let d = displacement.clamp(0.0, self.displacement_max);
        let out = self.gmr.evaluate(d)?;
        let k = decode_stiffness(&Vector6::from(out.mean))?;
        let mut s = Vector3::repeat(1.0);
        let mut limited = false;
        for i in 0..3 {
            if k[(i, i)] > self.stiffness_max {
                s[i] = libm::sqrt(self.stiffness_max / k[(i, i)]);
                limited = true;
            }
        }
        let sm = Matrix3::from_diagonal(&s);
        Ok(StiffnessOutput {
            stiffness: sm * k * sm,
            input_saturated: d != displacement,
            limited,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Matrix2, Vector2};

    fn one() -> GaussianComponent<2> {
        GaussianComponent {
            weight: 1.0,
            input_mean: 0.2,
            input_variance: 0.04,
            output_mean: Vector2::new(1.0, -1.0),
            cross_covariance: Vector2::new(0.01, 0.0),
            output_covariance: Matrix2::new(0.01, 0.001, 0.001, 0.02),
        }
    }

    #[test]
    fn single_component_is_the_conditional_gaussian() {
        let g = Gmr::new(&[one()]).unwrap();
        let o = g.evaluate(0.5).unwrap();
        assert!((o.mean[0] - (1.0 + 0.25 * 0.3)).abs() < 1e-12);
        assert!((o.covariance[(0, 0)] - (0.01 - 0.0025)).abs() < 1e-12);
    }

    #[test]
    fn invalid_components_name_the_field() {
        let mut c = one();
        c.output_covariance[(0, 0)] = 0.001; // Schur complement indefinite
        let e = Gmr::new(&[c]).unwrap_err();
        assert_eq!(e.field(), "components.covariance");
        assert_eq!(e.index(), Some(0));
        let mut c = one();
        c.weight = 0.5;
        assert_eq!(
            Gmr::new(&[c]).unwrap_err().field(),
            "components.weight (sum)"
        );
        assert_eq!(Gmr::<2>::new(&[]).unwrap_err().field(), "components");
    }
}
