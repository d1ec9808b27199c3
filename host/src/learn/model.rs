//! The model file as the learning chain writes it: [`softcatch_model`]'s format with the
//! chain's [`LearnSettings`] recorded in it, and the conversions between its GMMs and the
//! dense [`Gmm`] the chain fits.

pub use softcatch_model::{
    ComponentFile, FORMAT, GmmFile, KmpFile, ModelError, PostCatchModel, Provenance, StiffnessFile,
    VERSION,
};

use super::LearnSettings;
use super::gmm::Gmm;

/// The model file with the settings it was learned with.
pub type ModelFile = softcatch_model::ModelFile<LearnSettings>;

/// The stored form of a fitted GMM.
pub fn gmm_file(gmm: &Gmm, input: &str, outputs: &[&str], iterations: usize, ll: f64) -> GmmFile {
    GmmFile {
        input: input.into(),
        outputs: outputs.iter().map(|s| s.to_string()).collect(),
        components: gmm
            .weights
            .iter()
            .zip(&gmm.means)
            .zip(&gmm.covariances)
            .map(|((w, m), c)| ComponentFile {
                weight: *w,
                mean: m.iter().copied().collect(),
                covariance: c.row_iter().map(|r| r.iter().copied().collect()).collect(),
            })
            .collect(),
        iterations,
        log_likelihood: ll,
    }
}

/// The dense GMM of a stored one (for plotting and cross-checks).
pub fn dense_gmm(file: &GmmFile) -> Gmm {
    Gmm {
        weights: file.components.iter().map(|c| c.weight).collect(),
        means: file
            .components
            .iter()
            .map(|c| nalgebra::DVector::from_vec(c.mean.clone()))
            .collect(),
        covariances: file
            .components
            .iter()
            .map(|c| {
                let n = c.covariance.len();
                nalgebra::DMatrix::from_fn(n, n, |i, j| {
                    c.covariance[i].get(j).copied().unwrap_or(f64::NAN)
                })
            })
            .collect(),
    }
}
