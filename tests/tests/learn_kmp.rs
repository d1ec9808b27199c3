//! KMP through the catching point, on the default model learned from the committed
//! demonstrations: passes through the via point, returns to the GMR reference away from it,
//! its velocity is the derivative of its position, and the run-time calls do not allocate.

use std::path::PathBuf;

use nalgebra::Vector3;
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::learn::{CatchingPoint, PhaseWindow};
use softcatch_host::learn::model::{ModelFile, PostCatchModel};
use softcatch_tests::alloc::assert_no_alloc;

fn model() -> PostCatchModel {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/models/post_catch.json");
    ModelFile::load(&path).unwrap().1
}

/// Catching points a velocity-matching plan produces: plate 0.3–0.6 m up, moving down at up to
/// 1.5 m/s, a little sideways.
fn catching_point(rng: &mut StdRng) -> CatchingPoint {
    CatchingPoint {
        position: Vector3::new(
            rng.random_range(0.3..0.6),
            rng.random_range(-0.2..0.2),
            rng.random_range(0.3..0.6),
        ),
        velocity: Vector3::new(
            rng.random_range(-0.1..0.1),
            rng.random_range(-0.1..0.1),
            rng.random_range(-1.5..0.0),
        ),
    }
}

#[test]
fn passes_through_the_catching_point() {
    let mut m = model();
    let mut rng = StdRng::seed_from_u64(4);
    let (mut worst_x, mut worst_v) = (0.0_f64, 0.0_f64);
    for _ in 0..200 {
        let c = catching_point(&mut rng);
        m.kmp.adapt(&c).unwrap();
        let o = m.kmp.evaluate(0.0).unwrap();
        assert_eq!(o.window, PhaseWindow::Within);
        worst_x = worst_x.max((o.position - c.position).norm());
        worst_v = worst_v.max((o.velocity - c.velocity).norm());
    }
    println!(
        "KMP via point: worst position error {worst_x:.3e} m, velocity error {worst_v:.3e} m/s"
    );
    assert!(worst_x <= 1e-4, "position error {worst_x} m");
    assert!(worst_v <= 1e-3, "velocity error {worst_v} m/s");
}

#[test]
fn returns_to_the_reference_away_from_the_via_point() {
    let mut m = model();
    let mut rng = StdRng::seed_from_u64(5);
    let end = m.kmp.duration();
    // The catching point the demonstrations themselves would give: the reference at s = 0.
    let r0 = m.trajectory.evaluate(0.0).unwrap().mean;
    let human = CatchingPoint {
        position: Vector3::zeros(),
        velocity: r0.fixed_rows::<3>(3).into_owned(),
    };
    m.kmp.adapt(&human).unwrap();
    let nominal: Vec<_> = (0..60)
        .map(|i| m.kmp.evaluate(0.2 + 0.005 * i as f64).unwrap())
        .collect();
    let (mut worst_sigma, mut worst_change) = (0.0_f64, 0.0_f64);
    for _ in 0..50 {
        let c = catching_point(&mut rng);
        m.kmp.adapt(&c).unwrap();
        // Away from the via point (≥ 6 kernel correlation times) and from the window's end.
        for (i, nom) in nominal.iter().enumerate() {
            let s = 0.2 + 0.005 * i as f64;
            if s > end - 0.1 {
                break;
            }
            let o = m.kmp.evaluate(s).unwrap();
            let r = m.trajectory.evaluate(s).unwrap();
            let d = o.position - c.position - r.mean.fixed_rows::<3>(0);
            for a in 0..3 {
                worst_sigma = worst_sigma.max(d[a].abs() / r.covariance[(a, a)].sqrt());
            }
            worst_change = worst_change.max((o.position - c.position - nom.position).norm());
        }
    }
    println!(
        "KMP away from the via point: within {worst_sigma:.2} σ of the GMR reference; \
         differs from the unadapted KMP by {worst_change:.2e} m"
    );
    assert!(
        worst_sigma < 1.0,
        "KMP strays {worst_sigma} σ from the reference"
    );
    assert!(
        worst_change < 1e-3,
        "the via point still acts at s ≥ 0.2 s: {worst_change} m"
    );
}

#[test]
fn velocity_is_the_derivative_of_position() {
    let mut m = model();
    let mut rng = StdRng::seed_from_u64(6);
    let h = 1e-6;
    let mut worst = 0.0_f64;
    for _ in 0..20 {
        m.kmp.adapt(&catching_point(&mut rng)).unwrap();
        let mut s = 0.001;
        while s < m.kmp.duration() - 0.001 {
            let o = m.kmp.evaluate(s).unwrap();
            if !o.velocity_clamped {
                let fd = (m.kmp.evaluate(s + h).unwrap().position
                    - m.kmp.evaluate(s - h).unwrap().position)
                    / (2.0 * h);
                worst = worst.max((fd - o.velocity).norm());
            }
            s += 0.0037;
        }
    }
    assert!(
        worst < 1e-5,
        "velocity differs from d/ds position by {worst} m/s"
    );
}

#[test]
fn velocity_is_clamped_and_the_window_is_held() {
    let mut m = model();
    m.kmp
        .adapt(&CatchingPoint {
            position: Vector3::new(0.4, 0.0, 0.5),
            velocity: Vector3::new(0.0, 0.0, -5.0),
        })
        .unwrap();
    let o = m.kmp.evaluate(0.0).unwrap();
    assert!(o.velocity_clamped);
    assert!((o.velocity.norm() - 1.7).abs() < 1e-12);
    assert!((o.velocity.normalize() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-6);
    let end = m.kmp.evaluate(m.kmp.duration()).unwrap();
    let after = m.kmp.evaluate(m.kmp.duration() + 1.0).unwrap();
    assert_eq!(after.window, PhaseWindow::AfterEnd);
    assert_eq!(after.position, end.position);
    assert_eq!(after.velocity, Vector3::zeros());
    assert_eq!(
        m.kmp.evaluate(-0.1).unwrap().window,
        PhaseWindow::BeforeStart
    );
    assert!(m.kmp.evaluate(f64::NAN).is_err());
}

#[test]
fn covariance_is_tight_at_the_via_point_and_spd_everywhere() {
    let m = model();
    let at = |s: f64| m.kmp.evaluate(s).unwrap().covariance;
    let via = at(0.0);
    let away = at(0.1);
    assert!(
        via[(2, 2)] < 1e-2 * away[(2, 2)],
        "{} vs {}",
        via[(2, 2)],
        away[(2, 2)]
    );
    assert!(
        via[(5, 5)] < 1e-2 * away[(5, 5)],
        "{} vs {}",
        via[(5, 5)],
        away[(5, 5)]
    );
    for i in 0..=130 {
        let c = at(f64::from(i) * 0.005);
        assert!(
            c.cholesky().is_some(),
            "covariance at {} s is not SPD",
            f64::from(i) * 0.005
        );
    }
}

#[test]
fn run_time_calls_do_not_allocate() {
    let mut m = model();
    let c = CatchingPoint {
        position: Vector3::new(0.4, 0.0, 0.5),
        velocity: Vector3::new(0.0, 0.0, -1.0),
    };
    assert_no_alloc("Kmp::adapt", || m.kmp.adapt(&c).unwrap());
    assert_no_alloc("Kmp::evaluate", || m.kmp.evaluate(0.1).unwrap());
    assert_no_alloc("Gmr::evaluate", || m.trajectory.evaluate(0.1).unwrap());
    assert_no_alloc("HumanVariableStiffness::evaluate", || {
        m.stiffness.evaluate(0.05).unwrap()
    });
}
