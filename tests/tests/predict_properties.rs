//! Seeded property tests of the ballistic predictor against brute-force scans.

use heapless::Vec as FixedVec;
use nalgebra::Vector3;
use rand::{Rng, SeedableRng, rngs::StdRng};
use softcatch_core::predict::{Ballistic, Crossing, GRAVITY, ObjectState};

/// Signs of z(t) − h on a fine grid over [0, t_end): the number of sign changes seen.
fn sign_changes(b: &Ballistic, h: f64, t_end: f64) -> usize {
    let n = 20_000;
    let mut changes = 0;
    let mut prev = b.state_at(0.0).position.z - h;
    for k in 1..n {
        let d = b.state_at(t_end * k as f64 / n as f64).position.z - h;
        if d.signum() != prev.signum() && d != 0.0 && prev != 0.0 {
            changes += 1;
        }
        prev = d;
    }
    changes
}

#[test]
fn time_to_height_is_the_earliest_crossing() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0003);
    let mut found = 0;
    for case in 0..500 {
        let p = Vector3::new(0.0, 0.0, rng.random_range(0.2..1.5));
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            0.0,
            rng.random_range(-3.0..3.0),
        );
        let b = Ballistic::new(p, v, GRAVITY).unwrap();
        let h = rng.random_range(0.0..1.8);
        match b.time_to_height(h, Crossing::First) {
            Some(t) => {
                found += 1;
                let s = b.state_at(t);
                assert!((s.position.z - h).abs() < 1e-9, "case {case}");
                // No crossing strictly before t (grid slightly short of t).
                assert_eq!(sign_changes(&b, h, t * 0.999), 0, "case {case}");
                let d = b.time_to_height(h, Crossing::Descending).unwrap();
                assert!(d >= t && b.state_at(d).velocity.z <= 1e-12, "case {case}");
            }
            None => {
                assert_eq!(sign_changes(&b, h, 5.0), 0, "case {case}");
                assert_eq!(
                    b.time_to_height(h, Crossing::Descending),
                    None,
                    "case {case}"
                );
            }
        }
    }
    assert!(found > 100 && found < 500, "{found}");
}

#[test]
fn samples_agree_with_state_at_and_stop_at_the_floor() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0004);
    let mut buf: FixedVec<ObjectState, 1024> = FixedVec::new();
    for _ in 0..200 {
        let p = Vector3::new(rng.random_range(-0.5..0.5), 0.0, rng.random_range(0.3..1.2));
        let v = Vector3::new(
            0.0,
            rng.random_range(-0.5..0.5),
            rng.random_range(-1.0..1.0),
        );
        let b = Ballistic::new(p, v, GRAVITY).unwrap();
        let dt = rng.random_range(5e-4..4e-3);
        let t0 = rng.random_range(0.0..0.05);
        let end = b.sample_until_height(t0, dt, 0.0, &mut buf).unwrap();
        assert_eq!(end.steps(), buf.len());
        for (k, s) in buf.iter().enumerate() {
            let r = b.state_at(t0 + k as f64 * dt);
            assert_eq!(s, &r);
        }
        let last = buf.last().unwrap();
        if let softcatch_core::predict::HorizonEnd::ReachedHeight { steps } = end {
            assert!(last.position.z <= 0.0);
            assert!(
                buf[..steps - 1]
                    .iter()
                    .all(|s| s.position.z > 0.0 || s.velocity.z > 0.0)
            );
        }
    }
}

/// An estimate re-based on a later epoch (a tracker re-sending the flight) is the same flight;
/// one whose state differs by a micrometre or a micrometre per second, or under other gravity,
/// is not, and along the other axes it still is.
#[test]
fn a_re_based_estimate_is_the_same_flight_and_a_moved_one_is_not() {
    let mut rng = StdRng::seed_from_u64(0x5eed_0011);
    for case in 0..500 {
        let p = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(0.2..1.5),
        );
        let v = Vector3::new(
            rng.random_range(-1.0..1.0),
            rng.random_range(-1.0..1.0),
            rng.random_range(-3.0..3.0),
        );
        let epoch = rng.random_range(-1.0..1.0);
        let b = Ballistic::new(p, v, GRAVITY).unwrap();
        // The same flight seen `later` seconds on, and the time of the comparison.
        let later = rng.random_range(0.0..0.5);
        let now = epoch + later + rng.random_range(0.0..0.01);
        let s = b.state_at(later);
        let resent = Ballistic::new(s.position, s.velocity, GRAVITY).unwrap();
        assert!(
            b.same_flight(epoch, &resent, epoch + later, now),
            "case {case}"
        );
        assert!(
            resent.same_flight(epoch + later, &b, epoch, now),
            "case {case}"
        );
        let axis = rng.random_range(0..3);
        let mut nudge = Vector3::zeros();
        nudge[axis] = 1e-6;
        let moved = Ballistic::new(s.position + nudge, s.velocity, GRAVITY).unwrap();
        let faster = Ballistic::new(s.position, s.velocity + nudge, GRAVITY).unwrap();
        let other_g = Ballistic::new(s.position, s.velocity, GRAVITY * 0.999).unwrap();
        assert_eq!(
            b.same_flight_axes(epoch, &resent, epoch + later, now),
            [true; 3],
            "case {case}"
        );
        // Moved along one axis, it is another flight along that axis alone; under other
        // gravity (vertical), along z alone.
        let along = |i: usize| core::array::from_fn::<bool, 3, _>(|j| j != i);
        for (what, o, differs) in [
            ("moved", moved, axis),
            ("faster", faster, axis),
            ("other gravity", other_g, 2),
        ] {
            assert!(
                !b.same_flight(epoch, &o, epoch + later, now),
                "case {case}: {what}"
            );
            assert_eq!(
                b.same_flight_axes(epoch, &o, epoch + later, now),
                along(differs),
                "case {case}: {what} along axis {axis}"
            );
        }
    }
}
