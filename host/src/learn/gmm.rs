//! Gaussian mixture models fitted by expectation–maximisation, and dense GMR.
//!
//! The EM loop follows scikit-learn's `GaussianMixture` (full covariances) step for step, so the
//! two can be compared on the same data and initialisation (tests/reference/gmm): E-step with the
//! current parameters, M-step, stop when the mean log-likelihood per sample changed by less than
//! the tolerance. Every M-step adds `regularisation·I` to each covariance.

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};
use softcatch_core::learn::GaussianComponent;

/// A GMM with full covariances.
#[derive(Debug, Clone, PartialEq)]
pub struct Gmm {
    /// Mixture weights, summing to one.
    pub weights: Vec<f64>,
    /// Component means.
    pub means: Vec<DVector<f64>>,
    /// Component covariances, SPD.
    pub covariances: Vec<DMatrix<f64>>,
}

/// Settings of EM.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EmSettings {
    /// Largest number of iterations.
    pub max_iterations: usize,
    /// Stop when the mean log-likelihood per sample changes by less than this.
    pub tolerance: f64,
    /// Added to each covariance's diagonal in every M-step (and at initialisation).
    pub regularisation: f64,
}

impl Default for EmSettings {
    fn default() -> Self {
        Self {
            max_iterations: 500,
            tolerance: 1e-6,
            regularisation: 1e-6,
        }
    }
}

/// What EM did.
#[derive(Debug, Clone, PartialEq)]
pub struct EmReport {
    /// The fitted model.
    pub gmm: Gmm,
    /// Iterations run.
    pub iterations: usize,
    /// Mean log-likelihood per sample at the last E-step.
    pub log_likelihood: f64,
    /// Whether the tolerance was reached before the iteration cap.
    pub converged: bool,
}

/// Why a GMM could not be fitted.
#[derive(Debug, Clone, PartialEq)]
pub enum FitError {
    /// Fewer samples than needed for the requested components.
    TooFewSamples {
        /// Samples given.
        samples: usize,
        /// Components requested.
        components: usize,
    },
    /// A covariance lost positive definiteness (component index).
    Degenerate(usize),
}

impl std::fmt::Display for FitError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::TooFewSamples {
                samples,
                components,
            } => write!(
                f,
                "{samples} samples are too few for {components} components"
            ),
            Self::Degenerate(k) => write!(f, "the covariance of component {k} is not SPD"),
        }
    }
}

impl std::error::Error for FitError {}

fn log_sum_exp(v: &[f64]) -> f64 {
    let m = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    if m == f64::NEG_INFINITY {
        return m;
    }
    m + v.iter().map(|x| (x - m).exp()).sum::<f64>().ln()
}

impl Gmm {
    /// Dimension of the data.
    pub fn dimension(&self) -> usize {
        self.means.first().map_or(0, |m| m.len())
    }

    /// `ln(w_k·N(x; μ_k, Σ_k))` for every sample (rows) and component (columns).
    fn weighted_log_densities(&self, data: &[DVector<f64>]) -> Result<DMatrix<f64>, FitError> {
        let d = self.dimension() as f64;
        let mut out = DMatrix::zeros(data.len(), self.weights.len());
        for (k, (mean, cov)) in self.means.iter().zip(&self.covariances).enumerate() {
            let chol = cov.clone().cholesky().ok_or(FitError::Degenerate(k))?;
            let log_det: f64 = 2.0
                * chol
                    .l_dirty()
                    .diagonal()
                    .iter()
                    .map(|x| x.ln())
                    .sum::<f64>();
            let c = self.weights[k].ln() - 0.5 * (d * (2.0 * std::f64::consts::PI).ln() + log_det);
            for (i, x) in data.iter().enumerate() {
                let mut z = x - mean;
                chol.l_dirty().solve_lower_triangular_mut(&mut z);
                out[(i, k)] = c - 0.5 * z.norm_squared();
            }
        }
        Ok(out)
    }

    /// Mean log-likelihood per sample and the responsibilities.
    pub fn e_step(&self, data: &[DVector<f64>]) -> Result<(f64, DMatrix<f64>), FitError> {
        let mut r = self.weighted_log_densities(data)?;
        let mut total = 0.0;
        for mut row in r.row_iter_mut() {
            let v: Vec<f64> = row.iter().copied().collect();
            let lse = log_sum_exp(&v);
            total += lse;
            for x in row.iter_mut() {
                *x = (*x - lse).exp();
            }
        }
        Ok((total / data.len() as f64, r))
    }

    /// The M-step: weights, means and regularised covariances from responsibilities.
    pub fn m_step(data: &[DVector<f64>], resp: &DMatrix<f64>, regularisation: f64) -> Self {
        let n = data.len();
        let dim = data.first().map_or(0, |x| x.len());
        let mut g = Self {
            weights: Vec::new(),
            means: Vec::new(),
            covariances: Vec::new(),
        };
        for k in 0..resp.ncols() {
            let col = resp.column(k);
            // scikit-learn adds 10·ε to every component's mass.
            let nk = col.sum() + 10.0 * f64::EPSILON;
            let mut mean = DVector::zeros(dim);
            for (x, r) in data.iter().zip(col.iter()) {
                mean += x * *r;
            }
            mean /= nk;
            let mut cov = DMatrix::zeros(dim, dim);
            for (x, r) in data.iter().zip(col.iter()) {
                let z = x - &mean;
                cov += (&z * z.transpose()) * *r;
            }
            cov /= nk;
            for i in 0..dim {
                cov[(i, i)] += regularisation;
            }
            g.weights.push(nk / n as f64);
            g.means.push(mean);
            g.covariances.push(cov);
        }
        g
    }

    /// Initialisation by bins along the input (column 0): the samples are sorted by input and
    /// split into `components` bins of equal count; each bin gives a component's mean and
    /// (regularised) covariance, and its share of samples the weight.
    pub fn from_input_bins(
        data: &[DVector<f64>],
        components: usize,
        regularisation: f64,
    ) -> Result<Self, FitError> {
        let n = data.len();
        if components == 0 || n < 2 * components {
            return Err(FitError::TooFewSamples {
                samples: n,
                components,
            });
        }
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| data[a][0].total_cmp(&data[b][0]));
        let mut resp = DMatrix::zeros(n, components);
        for (rank, &i) in order.iter().enumerate() {
            resp[(i, rank * components / n)] = 1.0;
        }
        Ok(Self::m_step(data, &resp, regularisation))
    }

    /// EM from `init` until the log-likelihood settles (scikit-learn's loop and stopping rule).
    pub fn fit(
        data: &[DVector<f64>],
        init: Self,
        settings: &EmSettings,
    ) -> Result<EmReport, FitError> {
        let mut gmm = init;
        let mut previous = f64::NEG_INFINITY;
        let mut log_likelihood = previous;
        for iteration in 1..=settings.max_iterations {
            let (ll, resp) = gmm.e_step(data)?;
            gmm = Self::m_step(data, &resp, settings.regularisation);
            log_likelihood = ll;
            if (ll - previous).abs() < settings.tolerance {
                return Ok(EmReport {
                    gmm,
                    iterations: iteration,
                    log_likelihood,
                    converged: true,
                });
            }
            previous = ll;
        }
        Ok(EmReport {
            gmm,
            iterations: settings.max_iterations,
            log_likelihood,
            converged: false,
        })
    }

    /// Dense GMR on input column 0: conditional mean and covariance of the other columns.
    ///
    /// Written independently of the core's precomputed form (it conditions each component from
    /// scratch and uses `Σ h(C + m·mᵀ) − mean·meanᵀ`), so the two can check each other.
    pub fn regress(&self, input: f64) -> (DVector<f64>, DMatrix<f64>) {
        let d = self.dimension();
        let o = d - 1;
        let mut log_h = Vec::with_capacity(self.weights.len());
        let mut parts = Vec::with_capacity(self.weights.len());
        for ((w, mean), cov) in self.weights.iter().zip(&self.means).zip(&self.covariances) {
            let var = cov[(0, 0)];
            let diff = input - mean[0];
            log_h.push(
                w.ln() - 0.5 * (2.0 * std::f64::consts::PI * var).ln() - 0.5 * diff * diff / var,
            );
            let cross = cov.view((1, 0), (o, 1)).into_owned();
            let m = mean.rows(1, o).into_owned() + &cross * (diff / var);
            let c = cov.view((1, 1), (o, o)).into_owned() - &cross * cross.transpose() / var;
            parts.push((m, c));
        }
        let lse = log_sum_exp(&log_h);
        let mut mean = DVector::zeros(o);
        let mut second = DMatrix::zeros(o, o);
        for (lh, (m, c)) in log_h.iter().zip(&parts) {
            let h = (lh - lse).exp();
            mean += m * h;
            second += (c + m * m.transpose()) * h;
        }
        let cov = second - &mean * mean.transpose();
        (mean, cov)
    }

    /// The components split into input and `O` outputs for [`softcatch_core::learn::Gmr`];
    /// `None` if the dimension is not `1 + O`.
    pub fn components<const O: usize>(&self) -> Option<Vec<GaussianComponent<O>>> {
        if self.dimension() != 1 + O {
            return None;
        }
        Some(
            self.weights
                .iter()
                .zip(&self.means)
                .zip(&self.covariances)
                .map(|((w, m), c)| GaussianComponent {
                    weight: *w,
                    input_mean: m[0],
                    input_variance: c[(0, 0)],
                    output_mean: nalgebra::SVector::from_fn(|i, _| m[1 + i]),
                    cross_covariance: nalgebra::SVector::from_fn(|i, _| c[(1 + i, 0)]),
                    output_covariance: nalgebra::SMatrix::from_fn(|i, j| c[(1 + i, 1 + j)]),
                })
                .collect(),
        )
    }
}
