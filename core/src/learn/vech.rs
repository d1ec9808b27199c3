//! Cholesky (vech) encoding of a stiffness matrix (Abu-Dakka et al. 2018, as cited by the paper).
//!
//! `K = L·Lᵀ` with `L` lower triangular; the six free entries of `L` are stacked column by column,
//! `[ln L₀₀, L₁₀, L₂₀, ln L₁₁, L₂₁, ln L₂₂]`. Storing the logarithm of the diagonal (a
//! log-Cholesky parametrisation) makes every finite vector decode to a symmetric positive
//! definite `K`: GMR may interpolate and extrapolate the encoding freely. The diagonal logarithm
//! is clamped to ±[`MAX_LOG_DIAGONAL`] so that the decoding stays finite.

use nalgebra::{Matrix3, Vector6};

use crate::error::{InputError, all_finite};
use crate::learn::is_spd;

/// Largest magnitude of a diagonal logarithm used by [`decode_stiffness`]: `e^±30` keeps `K`
/// between 1e-26 and 1e26 N/m, finite and well away from f64 under/overflow.
pub const MAX_LOG_DIAGONAL: f64 = 30.0;

/// The encoding of an SPD matrix: `Err` names `field` if it is not finite, not symmetric or not
/// positive definite.
pub fn encode_stiffness(field: &'static str, k: &Matrix3<f64>) -> Result<Vector6<f64>, InputError> {
    all_finite(field, k.iter())?;
    if !is_spd(k) {
        return Err(InputError::Malformed {
            field,
            reason: "not symmetric positive definite",
        });
    }
    let Some(chol) = nalgebra::linalg::Cholesky::new(*k) else {
        return Err(InputError::Malformed {
            field,
            reason: "not symmetric positive definite",
        });
    };
    let l = chol.l();
    Ok(Vector6::new(
        libm::log(l[(0, 0)]),
        l[(1, 0)],
        l[(2, 0)],
        libm::log(l[(1, 1)]),
        l[(2, 1)],
        libm::log(l[(2, 2)]),
    ))
}

/// The SPD matrix `L·Lᵀ` encoded by `v`; `Err` if `v` is not finite.
pub fn decode_stiffness(v: &Vector6<f64>) -> Result<Matrix3<f64>, InputError> {
    all_finite("stiffness_encoding", v.iter())?;
    let d = |x: f64| libm::exp(x.clamp(-MAX_LOG_DIAGONAL, MAX_LOG_DIAGONAL));
    let l = Matrix3::new(d(v[0]), 0.0, 0.0, v[1], d(v[3]), 0.0, v[2], v[4], d(v[5]));
    let k = l * l.transpose();
    // L·Lᵀ is symmetric up to rounding; make it exactly so for downstream checks.
    Ok((k + k.transpose()) * 0.5)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_any_vector_decodes_spd() {
        let k = Matrix3::new(700.0, 50.0, -20.0, 50.0, 300.0, 10.0, -20.0, 10.0, 150.0);
        let v = encode_stiffness("k", &k).unwrap();
        assert!((decode_stiffness(&v).unwrap() - k).amax() < 1e-10);
        let wild = Vector6::new(-10.0, 100.0, -100.0, 5.0, 0.0, 8.0);
        assert!(is_spd(&decode_stiffness(&wild).unwrap()));
        assert!(encode_stiffness("k", &-k).is_err());
        assert!(decode_stiffness(&Vector6::repeat(f64::NAN)).is_err());
    }
}
