//! The fixture's robot safety: each rule stops a run built to break it, with the right reason,
//! and stays silent on the matching nominal run.

use softcatch_core::Vector7;
use softcatch_core::limits::{LimitKind, MAX_CONSECUTIVE_LOST_PACKETS};
use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{CollisionThresholds, Plant, PlantConfig, RunStatus, StopReason};

/// Runs `ticks` ticks with commands from `command(tick, plant)`; returns the status and the
/// 1-based tick at which the run stopped, if it did.
fn run(
    config: PlantConfig,
    ticks: usize,
    mut command: impl FnMut(usize, &Plant) -> Option<Vector7>,
) -> (RunStatus, Option<usize>) {
    let mut plant = Plant::new(config).unwrap();
    for tick in 1..=ticks {
        let cmd = command(tick, &plant);
        let status = plant.step(cmd.as_ref()).status;
        if let RunStatus::Stopped(_) = status {
            return (status, Some(tick));
        }
    }
    (plant.observation().status, None)
}

fn limit_kind(status: RunStatus) -> Option<(usize, LimitKind)> {
    match status {
        RunStatus::Stopped(StopReason::Limit(v)) => Some((v.joint, v.kind)),
        _ => None,
    }
}

/// A torque on one joint ramped by `step` Nm per tick up to `peak`.
fn ramp(joint: usize, step: f64, peak: f64) -> impl FnMut(usize, &Plant) -> Option<Vector7> {
    move |tick, _| {
        let mut tau = Vector7::zeros();
        tau[joint] = (step * tick as f64).min(peak);
        Some(tau)
    }
}

fn clamped() -> PlantConfig {
    PlantConfig {
        clamp_arm: true,
        ..PlantConfig::default()
    }
}

/// The standard drop caught by a joint hold.
fn held_drop(config: PlantConfig, ticks: usize) -> (RunStatus, Option<usize>) {
    let mut hold = JointHold::new(config.q0, config.limits);
    run(config, ticks, move |_, p| {
        let s = &p.observation().robot;
        Some(hold.command(&s.q, &s.dq))
    })
}

#[test]
fn nominal_catch_runs_without_a_stop() {
    let (status, stop) = held_drop(PlantConfig::default(), 800);
    assert_eq!(stop, None, "{status:?}");
}

#[test]
fn torque_above_tau_max_stops() {
    // Joint 5 (index 4) allows 12 Nm; 0.9 Nm per tick reaches 12.6 Nm at tick 14.
    let (status, stop) = run(clamped(), 40, ramp(4, 0.9, 20.0));
    assert_eq!(limit_kind(status), Some((4, LimitKind::Torque)));
    assert_eq!(stop, Some(14));
    let (status, stop) = run(clamped(), 40, ramp(4, 0.9, 11.7));
    assert_eq!((status, stop), (RunStatus::Running, None));
}

#[test]
fn torque_rate_above_1000_nm_per_s_stops() {
    let (status, stop) = run(clamped(), 10, ramp(0, 1.2, 5.0));
    assert_eq!(limit_kind(status), Some((0, LimitKind::TorqueRate)));
    assert_eq!(stop, Some(1));
    let (status, _) = run(clamped(), 10, ramp(0, 0.9, 5.0));
    assert_eq!(status, RunStatus::Running);
}

#[test]
fn joint_position_limit_stops() {
    // Joint 4 must stay below −0.0698 rad; start 30 mrad inside, moving towards the limit.
    let mut q0 = PlantConfig::default().q0;
    q0[3] = -0.1;
    let towards = |v: f64| {
        let mut dq = Vector7::zeros();
        dq[3] = v;
        PlantConfig {
            q0,
            dq0: dq,
            ..PlantConfig::default()
        }
    };
    let zero = |_: usize, _: &Plant| Some(Vector7::zeros());
    let (status, stop) = run(towards(0.5), 200, zero);
    assert_eq!(limit_kind(status), Some((3, LimitKind::Position)));
    assert!(stop.unwrap() > 20, "{stop:?}"); // ≈ 60 ms at 0.5 rad/s
    let (status, _) = run(towards(-0.5), 200, zero);
    assert_eq!(status, RunStatus::Running);
}

#[test]
fn joint_velocity_limit_stops() {
    // Joint 7 allows 2.61 rad/s; it starts at 2.4 and is pushed.
    let mut dq0 = Vector7::zeros();
    dq0[6] = 2.4;
    let config = PlantConfig {
        dq0,
        ..PlantConfig::default()
    };
    let (status, _) = run(config, 50, ramp(6, 0.9, 3.0));
    assert_eq!(limit_kind(status), Some((6, LimitKind::Velocity)));
    let (status, _) = run(config, 50, |_, _| Some(Vector7::zeros()));
    assert_eq!(status, RunStatus::Running);
}

/// The standard drop with libfranka's example thresholds on the joints or on the EE wrench,
/// the other check disarmed.
fn drop_with_example_thresholds(on_joints: bool) -> (RunStatus, Option<usize>) {
    let mut collision = CollisionThresholds::default();
    if on_joints {
        collision.cartesian = [1e6; 6];
    } else {
        collision.joint_torque = [1e6; 7];
    }
    held_drop(
        PlantConfig {
            collision,
            ..PlantConfig::default()
        },
        800,
    )
}

#[test]
fn collision_thresholds_stop_an_impact() {
    // Not before the ball arrives: 0.27 m of free fall takes 235 ms.
    let (status, stop) = drop_with_example_thresholds(true);
    assert!(
        matches!(status, RunStatus::Stopped(StopReason::JointCollision { value, threshold, .. }) if value.abs() > threshold),
        "{status:?}"
    );
    assert!(stop.unwrap() > 230, "{stop:?}");
    let (status, stop) = drop_with_example_thresholds(false);
    assert!(
        matches!(
            status,
            RunStatus::Stopped(StopReason::CartesianCollision { axis: 2, value, threshold }) if value.abs() > threshold
        ),
        "{status:?}"
    );
    assert!(stop.unwrap() > 230, "{stop:?}");
}

#[test]
fn twenty_lost_commands_in_a_row_stop() {
    let n = MAX_CONSECUTIVE_LOST_PACKETS as usize;
    // Nineteen missing, one arriving, nineteen missing again: still running.
    let (status, _) = run(clamped(), 2 * n - 1, move |tick, _| {
        (tick == n).then(Vector7::zeros)
    });
    assert_eq!(status, RunStatus::Running);
    let (status, stop) = run(clamped(), 3 * n, |_, _| None);
    assert_eq!(
        status,
        RunStatus::Stopped(StopReason::CommunicationLost { missed: 20 })
    );
    assert_eq!(stop, Some(n));
}

#[test]
fn a_stopped_arm_is_braked() {
    let (status, _) = run(clamped(), 5, ramp(0, 2.0, 5.0));
    assert!(matches!(status, RunStatus::Stopped(_)));
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let mut tau = Vector7::zeros();
    tau[1] = 1.5; // a torque-rate violation on the first tick
    assert!(matches!(
        plant.step(Some(&tau)).status,
        RunStatus::Stopped(_)
    ));
    for _ in 0..50 {
        let obs = plant.step(Some(&Vector7::zeros()));
        assert!(matches!(obs.status, RunStatus::Stopped(_)));
        assert_eq!(obs.robot.dq, Vector7::zeros());
        assert_eq!(obs.robot.q, config.q0);
    }
}
