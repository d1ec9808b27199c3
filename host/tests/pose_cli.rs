//! `softcatch pose`: the search's JSON, the shipped catching poses against a fresh search, and
//! clear errors for bad arguments.

use std::process::{Command, Output};

use softcatch_core::limits::RobotModel;
use softcatch_host::pose::{Arm7, PostureSpec, evaluate, search, violations};

fn softcatch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(args)
        .output()
        .expect("the softcatch binary runs")
}

#[test]
fn json_has_the_posture_and_its_figures() {
    let o = softcatch(&["pose", "--robot", "panda", "--samples", "3000", "--json"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let q = v["q"].as_array().unwrap();
    assert_eq!(q.len(), 7);
    let speed = v["speed_capacity_mps"].as_f64().unwrap();
    let min_norm = v["speed_capacity_min_norm_mps"].as_f64().unwrap();
    let mass = v["reflected_mass_kg"].as_f64().unwrap();
    assert!(speed >= min_norm && min_norm > 0.0, "{v}");
    assert!((1.0..10.0).contains(&mass), "{v}");
    assert!(v["closing_speed_mps"].as_f64().unwrap() < (2.0 * 9.81 * 0.27_f64).sqrt());
    assert_eq!(v["default"]["violations"], serde_json::json!([]), "{v}");
}

/// The shipped poses pass every check, and a fresh search (another seed) finds nothing much
/// better: the committed figures are what the search gives, not a lucky draw.
#[test]
fn the_shipped_catching_poses_are_feasible_and_near_the_best_found() {
    for robot in [RobotModel::Panda, RobotModel::Fr3] {
        let arm = Arm7::new(robot);
        let spec = PostureSpec::new(robot);
        let q = softcatch_core::Vector7::from(softcatch_fixtures::plant::catch_pose(robot));
        let shipped = evaluate(&arm, &spec, &q).unwrap_or_else(|r| panic!("{robot:?}: {r:?}"));
        assert!(violations(&arm, &spec, &shipped).is_empty());
        let fresh = search(&arm, &spec, 20_000, 7).expect("a feasible posture");
        println!(
            "{robot:?}: shipped impulse {:.3} N·s, closing {:.2} m/s; seed 7: {:.3}, {:.2}",
            shipped.impulse, shipped.closing_speed, fresh.best.impulse, fresh.best.closing_speed
        );
        assert!(
            shipped.impulse <= fresh.best.impulse * 1.05,
            "{robot:?}: a search found {:.3} N·s against the shipped {:.3}",
            fresh.best.impulse,
            shipped.impulse
        );
    }
}

#[test]
fn the_redundancy_is_used_and_the_capacity_bounds_the_plan() {
    let arm = Arm7::new(RobotModel::Panda);
    let spec = PostureSpec::new(RobotModel::Panda);
    let q = softcatch_core::Vector7::from(softcatch_fixtures::plant::CATCH_POSE);
    let p = evaluate(&arm, &spec, &q).unwrap();
    assert!(p.speed_capacity > p.speed_capacity_min_norm, "{p:?}");
    // The plan may use at most the speed fraction of the capacity, less the impact's reserve.
    let f = spec.plan.joint_speed_fraction;
    assert!(p.plan_speed <= f * p.speed_capacity + 1e-9, "{p:?}");
    assert!(
        p.plan_acceleration <= p.acceleration_capacity + 1e-9,
        "{p:?}"
    );
    assert!(p.travel >= spec.travel && p.joint_margin.0 >= spec.joint_margin);
}

#[test]
fn bad_arguments_are_refused_by_name() {
    for (args, needle) in [
        (&["pose", "--region", "0.6,0.3,-0.2,0.2"][..], "--region"),
        (&["pose", "--region", "0.3,0.6"][..], "--region needs 4"),
        (&["pose", "--plate-height=0"][..], "--plate-height"),
        (&["pose", "--q", "0,0,0"][..], "--q needs 7"),
        (
            &["pose", "--samples", "50", "--region", "2.0,2.1,-0.1,0.1"][..],
            "no catching posture",
        ),
    ] {
        let o = softcatch(args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(!o.status.success(), "{args:?} succeeded");
        assert!(err.contains(needle), "{args:?}: {err}");
    }
}
