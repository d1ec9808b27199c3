//! The offline KMP precomputation (DESIGN §5): reference from GMR, via point at `s = 0`, the
//! weights as an affine map of the catching point, the posterior covariance per point.

use nalgebra::{DMatrix, DVector, Matrix6, Vector6};
use serde::{Deserialize, Serialize};
use softcatch_core::learn::kmp::kernel_blocks;

use super::gmm::Gmm;

/// KMP settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KmpSettings {
    /// Points in the table, the via point included (≤ the core's capacity, 64).
    pub points: usize,
    /// Kernel parameter `h` of `exp(−h(a − b)²)`, 1/s². 1000 gives a correlation time
    /// `1/√h` ≈ 32 ms, short enough to follow a post-catch motion of a few hundred ms.
    pub kernel_width: f64,
    /// `λ₁` of the mean (eq. 8).
    pub lambda_mean: f64,
    /// `λ₂` of the covariance (eq. 9).
    pub lambda_covariance: f64,
    /// Variance of the via point. DESIGN §5 suggests 1e-6; against the pull of the human's
    /// contact velocity (≈ 2.5 m/s where the robot's is ≤ 1.5 m/s) that holds the via point
    /// only to ≈ 2e-4 m, and lowering λ₁ instead makes the weights large (1e4) and the velocity
    /// ripple; 1e-8 holds it to ≈ 2e-6 m with λ₁ = 1.
    pub via_variance: f64,
}

impl Default for KmpSettings {
    fn default() -> Self {
        Self {
            points: 51,
            kernel_width: 1000.0,
            lambda_mean: 1.0,
            lambda_covariance: 1.0,
            via_variance: 1e-8,
        }
    }
}

/// The tables the core's [`softcatch_core::learn::Kmp`] is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct KmpTablesOwned {
    /// `s_i`, s.
    pub inputs: Vec<f64>,
    /// `α₀,i`.
    pub weight_offset: Vec<Vector6<f64>>,
    /// `G_i`.
    pub weight_gain: Vec<Matrix6<f64>>,
    /// Posterior covariance at `s_i`.
    pub covariance: Vec<Matrix6<f64>>,
}

/// The 6N × 6N kernel matrix over `[x; ẋ]` (blocks `[k, ∂_b k; ∂_a k, ∂_a∂_b k] ⊗ I₃`).
fn kernel_matrix(h: f64, s: &[f64]) -> DMatrix<f64> {
    let n = s.len();
    let mut k = DMatrix::zeros(6 * n, 6 * n);
    for (i, a) in s.iter().enumerate() {
        for (j, b) in s.iter().enumerate() {
            let [kk, kb, ka, kab] = kernel_blocks(h, *a, *b);
            for d in 0..3 {
                k[(6 * i + d, 6 * j + d)] = kk;
                k[(6 * i + d, 6 * j + 3 + d)] = kb;
                k[(6 * i + 3 + d, 6 * j + d)] = ka;
                k[(6 * i + 3 + d, 6 * j + 3 + d)] = kab;
            }
        }
    }
    k
}

/// Why the precomputation failed.
#[derive(Debug, Clone, PartialEq)]
pub struct KmpError(pub String);

impl std::fmt::Display for KmpError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for KmpError {}

/// Precomputes the KMP over `[0, duration]` from a trajectory GMM over
/// `[s, Δx (3), ẋ (3)]` (positions relative to the contact point).
///
/// The reference mean at `s_i` is the GMR mean with the position shifted by the catching point
/// `x_c`; point 0 is replaced by the via point `[x_c; ẋ_c]` with variance `via_variance`. The
/// mean weights `(K + λ₁Σ)⁻¹μ` are linear in `(1, x_c, ẋ_c)`, so they are solved for the seven
/// right-hand sides `μ(c = 0)` and `μ(c = e_j) − μ(c = 0)`.
pub fn precompute(
    trajectory: &Gmm,
    duration: f64,
    settings: &KmpSettings,
) -> Result<KmpTablesOwned, KmpError> {
    let n = settings.points;
    if !(2..=softcatch_core::learn::KMP_CAPACITY).contains(&n) {
        return Err(KmpError(format!("kmp.points = {n} must lie in 2..=64")));
    }
    if trajectory.dimension() != 7 {
        return Err(KmpError("the trajectory GMM must be over [s, x, ẋ]".into()));
    }
    let inputs: Vec<f64> = (0..n)
        .map(|i| duration * i as f64 / (n - 1) as f64)
        .collect();
    let mut sigma = DMatrix::zeros(6 * n, 6 * n);
    let mut mu0 = DVector::zeros(6 * n);
    for (i, s) in inputs.iter().enumerate() {
        if i == 0 {
            for d in 0..6 {
                sigma[(d, d)] = settings.via_variance;
            }
            continue;
        }
        let (m, c) = trajectory.regress(*s);
        mu0.rows_mut(6 * i, 6).copy_from(&m);
        sigma.view_mut((6 * i, 6 * i), (6, 6)).copy_from(&c);
    }
    let k = kernel_matrix(settings.kernel_width, &inputs);
    let mut rhs = DMatrix::zeros(6 * n, 7);
    rhs.column_mut(0).copy_from(&mu0);
    for i in 0..n {
        for d in 0..3 {
            rhs[(6 * i + d, 1 + d)] = 1.0; // x_c shifts every reference position
        }
    }
    for d in 0..3 {
        rhs[(3 + d, 4 + d)] = 1.0; // ẋ_c is the via point's velocity only
    }
    let a1 = &k + &sigma * settings.lambda_mean;
    let lu = a1.lu();
    let w = lu
        .solve(&rhs)
        .ok_or_else(|| KmpError("K + λ₁Σ is singular".into()))?;
    let a2 = &k + &sigma * settings.lambda_covariance;
    let b = a2
        .lu()
        .solve(&k)
        .ok_or_else(|| KmpError("K + λ₂Σ is singular".into()))?;
    let kbk = &k * &b;
    let scale = n as f64 / settings.lambda_covariance;
    let mut tables = KmpTablesOwned {
        inputs,
        weight_offset: Vec::with_capacity(n),
        weight_gain: Vec::with_capacity(n),
        covariance: Vec::with_capacity(n),
    };
    for i in 0..n {
        let r = 6 * i;
        tables
            .weight_offset
            .push(Vector6::from_fn(|d, _| w[(r + d, 0)]));
        tables
            .weight_gain
            .push(Matrix6::from_fn(|d, j| w[(r + d, 1 + j)]));
        let c = Matrix6::from_fn(|p, q| scale * (k[(r + p, r + q)] - kbk[(r + p, r + q)]));
        tables.covariance.push((c + c.transpose()) * 0.5);
    }
    Ok(tables)
}
