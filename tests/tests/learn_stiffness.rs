//! Invariants of the human-arm stiffness model (Wu et al. 2020, eq. 10–12) and of the vech
//! encoding, over seeded random arm configurations.

use nalgebra::{Matrix3, SymmetricEigen, Vector3, Vector6};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::learn::stiffness::{arm_stiffness_ellipsoid, bimanual_stiffness};
use softcatch_core::learn::{
    ArmMarkers, StiffnessParams, arm_endpoint_stiffness, decode_stiffness, encode_stiffness,
};
use softcatch_tests::alloc::assert_no_alloc;

fn unit(rng: &mut StdRng) -> Vector3<f64> {
    loop {
        let v = Vector3::from_fn(|_, _| rng.random_range(-1.0..1.0));
        if v.norm() > 0.1 && v.norm() < 1.0 {
            return v.normalize();
        }
    }
}

/// A right arm: upper arm 0.25–0.35 m, forearm 0.3–0.4 m, elbow bent 20–150°.
fn arm(rng: &mut StdRng) -> ArmMarkers {
    let shoulder =
        Vector3::new(0.0, -0.19, 1.4) + Vector3::from_fn(|_, _| rng.random_range(-0.05..0.05));
    let upper = unit(rng) * rng.random_range(0.25..0.35);
    let bend: f64 = rng.random_range(20f64.to_radians()..150f64.to_radians());
    // Forearm direction: rotate the upper-arm direction by `bend` about a random perpendicular.
    let axis = upper.cross(&unit(rng)).normalize();
    let fore = nalgebra::Rotation3::from_axis_angle(&nalgebra::Unit::new_normalize(axis), bend)
        * upper.normalize()
        * rng.random_range(0.3..0.4);
    ArmMarkers {
        shoulder,
        elbow: shoulder + upper,
        hand: shoulder + upper + fore,
    }
}

#[test]
fn stiffness_is_symmetric_positive_definite_with_the_defined_axes() {
    let mut rng = StdRng::seed_from_u64(21);
    let p = StiffnessParams::default();
    for _ in 0..2000 {
        let a = arm(&mut rng);
        let act = rng.random_range(0.0..1.0);
        let k = assert_no_alloc("arm_endpoint_stiffness", || {
            arm_endpoint_stiffness(&a, act, &p).unwrap()
        });
        let scale = k.amax();
        assert!((k - k.transpose()).amax() <= 1e-12 * scale, "not symmetric");
        let eig = SymmetricEigen::new(k);
        assert!(eig.eigenvalues.min() > 0.0, "not positive definite");
        // The axes as the paper defines them, computed here independently.
        let l = a.hand - a.shoulder;
        let r = a.elbow - a.shoulder;
        let major = l.normalize();
        let minor = r.cross(&l).normalize();
        let median = minor.cross(&major);
        let frame = Matrix3::from_columns(&[major, median, minor]);
        let kf = frame.transpose() * k * frame;
        let lambda1 = kf[(0, 0)];
        for (i, j) in [(0, 1), (0, 2), (1, 2)] {
            assert!(kf[(i, j)].abs() <= 1e-9 * scale, "axes are not principal");
        }
        // Distance of the elbow from the shoulder–hand line, by projection.
        let d2 = (r - major * r.dot(&major)).norm();
        assert!((kf[(1, 1)] / lambda1 - p.alpha1 / l.norm()).abs() < 1e-9);
        assert!((kf[(2, 2)] / lambda1 - p.alpha2 * d2).abs() < 1e-9);
        // The shape has unit determinant: the volume is the co-contraction's alone.
        let det = kf[(0, 0)] * kf[(1, 1)] * kf[(2, 2)];
        assert!((det / (p.c1 * act + p.c2).powi(3) - 1.0).abs() < 1e-9);
    }
}

#[test]
fn activation_scales_the_volume_not_the_shape() {
    let mut rng = StdRng::seed_from_u64(22);
    let p = StiffnessParams::default();
    for _ in 0..500 {
        let a = arm(&mut rng);
        let (lo, hi) = (rng.random_range(0.0..0.5), rng.random_range(0.5..1.0));
        let klo = arm_endpoint_stiffness(&a, lo, &p).unwrap();
        let khi = arm_endpoint_stiffness(&a, hi, &p).unwrap();
        let ratio = (p.c1 * hi + p.c2) / (p.c1 * lo + p.c2);
        assert!((khi - klo * ratio).amax() < 1e-9 * khi.amax());
        assert!(khi.determinant() > klo.determinant());
        let e = arm_stiffness_ellipsoid(&a, hi, &p).unwrap();
        assert!(
            (e.eigenvalues.iter().product::<f64>() - khi.determinant()).abs()
                < 1e-6 * khi.determinant()
        );
    }
}

#[test]
fn the_mirrored_left_arm_agrees_with_the_right_arm() {
    let mut rng = StdRng::seed_from_u64(23);
    let p = StiffnessParams::default();
    for _ in 0..200 {
        let right = arm(&mut rng);
        let left = right.mirrored();
        let act = rng.random_range(0.0..1.0);
        let kr = arm_endpoint_stiffness(&right, act, &p).unwrap();
        let both = bimanual_stiffness(&right, act, &left, act, &p).unwrap();
        assert!((both - kr).amax() < 1e-9 * kr.amax());
        // Without mirroring the left arm's stiffness is the reflection S·K·S.
        let s = Matrix3::from_diagonal(&Vector3::new(1.0, -1.0, 1.0));
        let kl = arm_endpoint_stiffness(&left, act, &p).unwrap();
        assert!((kl - s * kr * s).amax() < 1e-9 * kr.amax());
    }
}

#[test]
fn vech_round_trips_and_every_decoding_is_spd() {
    let mut rng = StdRng::seed_from_u64(24);
    for _ in 0..2000 {
        let a = Matrix3::from_fn(|_, _| rng.random_range(-30.0..30.0));
        let k = a * a.transpose() + Matrix3::identity() * rng.random_range(1.0..100.0);
        let v = assert_no_alloc("encode_stiffness", || encode_stiffness("k", &k).unwrap());
        let back = assert_no_alloc("decode_stiffness", || decode_stiffness(&v).unwrap());
        assert!((back - k).amax() < 1e-10 * k.amax());
        let w = Vector6::from_fn(|i, _| {
            if matches!(i, 0 | 3 | 5) {
                rng.random_range(-5.0..8.0)
            } else {
                rng.random_range(-100.0..100.0)
            }
        });
        let kd = decode_stiffness(&w).unwrap();
        assert_eq!(kd, kd.transpose());
        assert!(kd.cholesky().is_some(), "decoded {w:?} is not SPD");
        // Re-encoding is exact where K is reasonably conditioned.
        let moderate =
            Vector6::from_fn(|i, _| w[i] * if matches!(i, 0 | 3 | 5) { 0.5 } else { 0.2 });
        let again = encode_stiffness("k", &decode_stiffness(&moderate).unwrap()).unwrap();
        assert!((again - moderate).amax() < 1e-8 * (1.0 + moderate.amax()));
    }
}

#[test]
fn learned_hvs_is_limited_spd_and_follows_the_demonstrations() {
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR"))
        .join("../fixtures/models/post_catch.json");
    let (file, model) = softcatch_host::learn::model::ModelFile::load(&path).unwrap();
    let hvs = &model.stiffness;
    let d_max = hvs.displacement_max();
    let kz = |d: f64| hvs.evaluate(d).unwrap().stiffness[(2, 2)];
    for i in 0..=100 {
        let d = -0.05 + 0.3 * f64::from(i) / 100.0;
        let o = assert_no_alloc("HumanVariableStiffness::evaluate", || {
            hvs.evaluate(d).unwrap()
        });
        assert!(o.stiffness.cholesky().is_some());
        assert!(
            (0..3).all(|a| o.stiffness[(a, a)] <= file.stiffness.stiffness_max * (1.0 + 1e-12))
        );
        assert_eq!(o.input_saturated, !(0.0..=d_max).contains(&d));
    }
    // The generator's subject co-contracts before contact, lets go at contact and stiffens
    // again towards the lowest point: the learned map dips in between.
    let dip = (1..10)
        .map(|i| kz(d_max * f64::from(i) / 10.0))
        .fold(f64::INFINITY, f64::min);
    assert!(
        dip < 0.8 * kz(0.0) && dip < 0.9 * kz(d_max),
        "no dip: {dip} vs {} and {}",
        kz(0.0),
        kz(d_max)
    );
    assert_eq!(kz(d_max + 1.0), kz(d_max));
}
