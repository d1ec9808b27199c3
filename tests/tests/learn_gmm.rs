//! EM against scikit-learn's `GaussianMixture` on the same data and initialisation
//! (tests/reference/gmm: the script and its committed output), and GMR: the core's precomputed
//! form against a one-component closed form and against the host's dense evaluation.

use std::path::PathBuf;

use nalgebra::{DMatrix, DVector, Matrix3, SMatrix, SVector};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::Value;
use softcatch_core::learn::{GaussianComponent, Gmr};
use softcatch_host::learn::gmm::{EmSettings, Gmm};
use softcatch_tests::alloc::assert_no_alloc;

fn vector(v: &Value) -> DVector<f64> {
    DVector::from_vec(
        v.as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect(),
    )
}

fn matrix(v: &Value) -> DMatrix<f64> {
    let rows: Vec<DVector<f64>> = v.as_array().unwrap().iter().map(vector).collect();
    DMatrix::from_fn(rows.len(), rows[0].len(), |i, j| rows[i][j])
}

fn gmm(v: &Value) -> Gmm {
    Gmm {
        weights: vector(&v["weights"]).iter().copied().collect(),
        means: v["means"].as_array().unwrap().iter().map(vector).collect(),
        covariances: v["covariances"]
            .as_array()
            .unwrap()
            .iter()
            .map(matrix)
            .collect(),
    }
}

fn max_param_difference(a: &Gmm, b: &Gmm) -> f64 {
    let mut d = 0.0_f64;
    for k in 0..a.weights.len() {
        d = d.max((a.weights[k] - b.weights[k]).abs());
        d = d.max((&a.means[k] - &b.means[k]).amax());
        d = d.max((&a.covariances[k] - &b.covariances[k]).amax());
    }
    d
}

#[test]
fn em_matches_scikit_learn() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("reference/gmm/reference.json");
    let reference: Value = serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for case in reference["cases"].as_array().unwrap() {
        let name = case["name"].as_str().unwrap();
        let data: Vec<DVector<f64>> = case["data"]
            .as_array()
            .unwrap()
            .iter()
            .map(vector)
            .collect();
        let k = case["components"].as_u64().unwrap() as usize;
        let settings = EmSettings {
            max_iterations: case["max_iterations"].as_u64().unwrap() as usize,
            tolerance: case["tolerance"].as_f64().unwrap(),
            regularisation: case["regularisation"].as_f64().unwrap(),
        };
        // Our bin initialisation is the one the script gave scikit-learn.
        let init = Gmm::from_input_bins(&data, k, settings.regularisation).unwrap();
        let d_init = max_param_difference(&init, &gmm(&case["init"]));
        assert!(d_init < 1e-12, "{name}: initialisation differs by {d_init}");
        let fit = Gmm::fit(&data, init, &settings).unwrap();
        let sk = &case["result"];
        let d = max_param_difference(&fit.gmm, &gmm(sk));
        let dll = (fit.log_likelihood - sk["log_likelihood"].as_f64().unwrap()).abs();
        let sk_iter = sk["iterations"].as_u64().unwrap() as usize;
        println!(
            "{name}: {} iterations (scikit-learn {sk_iter}), max parameter difference {d:.2e}, \
             log-likelihood difference {dll:.2e}",
            fit.iterations
        );
        assert!(fit.converged && sk["converged"].as_bool().unwrap());
        assert!(
            fit.iterations.abs_diff(sk_iter) <= 1,
            "{name}: iteration counts differ"
        );
        assert!(d < 1e-9, "{name}: parameters differ by {d}");
        assert!(dll < 1e-9, "{name}: log-likelihoods differ by {dll}");
    }
}

/// A random GMM over `[s; 6 outputs]` with `k` components spread over `s ∈ [0, 0.6]`.
fn random_gmm(rng: &mut StdRng, k: usize) -> Gmm {
    let mut weights: Vec<f64> = (0..k).map(|_| rng.random_range(0.2..1.0)).collect();
    let total: f64 = weights.iter().sum();
    weights.iter_mut().for_each(|w| *w /= total);
    let means = (0..k)
        .map(|i| {
            let mut m = DVector::from_fn(7, |_, _| rng.random_range(-1.0..1.0));
            m[0] = 0.6 * (i as f64 + 0.5) / k as f64;
            m
        })
        .collect();
    let covariances = (0..k)
        .map(|_| {
            let a = DMatrix::from_fn(7, 7, |_, _| rng.random_range(-0.3..0.3));
            let mut c: DMatrix<f64> = &a * a.transpose() + DMatrix::identity(7, 7) * 0.01;
            c[(0, 0)] = c[(0, 0)].max(0.003);
            c
        })
        .collect();
    Gmm {
        weights,
        means,
        covariances,
    }
}

#[test]
fn core_gmr_matches_the_dense_host_evaluation() {
    let mut rng = StdRng::seed_from_u64(11);
    let mut worst = 0.0_f64;
    for k in [1, 2, 5, 16] {
        for _ in 0..20 {
            let g = random_gmm(&mut rng, k);
            let comps = g.components::<6>().unwrap();
            let core = assert_no_alloc("Gmr::new", || Gmr::<6>::new(&comps).unwrap());
            for i in 0..40 {
                let s = -0.2 + 1.0 * i as f64 / 39.0;
                let (m, c) = g.regress(s);
                let o = core.evaluate(s).unwrap();
                let scale = 1.0 + m.amax();
                worst = worst.max((o.mean - &m).amax() / scale);
                worst = worst.max((o.covariance - &c).amax() / (scale * scale));
            }
        }
    }
    assert!(worst < 1e-9, "core and dense GMR differ by {worst}");
}

#[test]
fn one_component_gmr_is_the_conditional_gaussian() {
    // [s; y] with y ∈ R³: E[y|s] = μ_y + Σ_ys/σ²·(s − μ_s), Cov = Σ_yy − Σ_ys·Σ_ysᵀ/σ².
    let mut rng = StdRng::seed_from_u64(12);
    for _ in 0..100 {
        let a = SMatrix::<f64, 4, 4>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let joint = a * a.transpose() + SMatrix::<f64, 4, 4>::identity() * 0.1;
        let mean = SVector::<f64, 4>::from_fn(|_, _| rng.random_range(-1.0..1.0));
        let c = GaussianComponent::<3> {
            weight: 1.0,
            input_mean: mean[0],
            input_variance: joint[(0, 0)],
            output_mean: mean.fixed_rows::<3>(1).into_owned(),
            cross_covariance: joint.fixed_view::<3, 1>(1, 0).into_owned(),
            output_covariance: joint.fixed_view::<3, 3>(1, 1).into_owned(),
        };
        let g = Gmr::new(&[c]).unwrap();
        let s: f64 = rng.random_range(-3.0..3.0);
        let o = assert_no_alloc("Gmr::evaluate", || g.evaluate(s).unwrap());
        // Closed form via the precision matrix: Cov = (Λ_yy)⁻¹, E = μ_y − Λ_yy⁻¹Λ_ys(s − μ_s).
        let p = joint.try_inverse().unwrap();
        let pyy: Matrix3<f64> = p.fixed_view::<3, 3>(1, 1).into_owned();
        let cov = pyy.try_inverse().unwrap();
        let expected = c.output_mean - cov * p.fixed_view::<3, 1>(1, 0) * (s - mean[0]);
        assert!((o.mean - expected).amax() < 1e-9);
        assert!((o.covariance - cov).amax() < 1e-9);
    }
}
