//! Seeded random generators of robot-like data for property tests.

use nalgebra::{SMatrix, Vector3};
use rand::Rng;
use softcatch_core::{Matrix6x7, Matrix7, Vector7};

/// A uniform sample in `[-scale, scale]` for each entry.
pub fn uniform_matrix<const R: usize, const C: usize>(
    rng: &mut impl Rng,
    scale: f64,
) -> SMatrix<f64, R, C> {
    SMatrix::from_fn(|_, _| rng.random_range(-scale..=scale))
}

/// A random 7×7 symmetric positive definite matrix with eigenvalues of order `scale`:
/// AᵀA plus a diagonal floor of `0.05·scale`, like a manipulator's mass matrix (kg·m²).
pub fn spd_mass(rng: &mut impl Rng, scale: f64) -> Matrix7 {
    let a: Matrix7 = uniform_matrix(rng, 1.0);
    (a.transpose() * a) * (scale / 7.0) + Matrix7::identity() * (0.05 * scale)
}

/// A random 6×7 Jacobian with entries in `[-1, 1]` (m/rad for the linear rows).
pub fn jacobian(rng: &mut impl Rng) -> Matrix6x7 {
    uniform_matrix(rng, 1.0)
}

/// A random joint velocity vector with entries in `[-scale, scale]` rad/s.
pub fn joint_velocity(rng: &mut impl Rng, scale: f64) -> Vector7 {
    uniform_matrix(rng, scale)
}

/// A random unit vector, uniform on the sphere.
pub fn unit_vector(rng: &mut impl Rng) -> Vector3<f64> {
    loop {
        let v: Vector3<f64> = uniform_matrix(rng, 1.0);
        let n = v.norm();
        if n > 1e-3 && n <= 1.0 {
            return v / n;
        }
    }
}
