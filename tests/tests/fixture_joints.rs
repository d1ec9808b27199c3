//! The elastic joints (`softcatch_fixtures::joints`): one joint against its analytic
//! frequencies and static deflection, the plant's loaded start, and the rigid limit.

use softcatch_core::Vector7;
use softcatch_core::limits::CONTROL_PERIOD;
use softcatch_fixtures::joints::{ElasticJoint, ElasticJoints, ElasticJointsExt, JointModel};
use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus, StopReason};

/// A joint of the default wrist with the torque controller's gain `k_t`, undamped.
fn wrist(k_t: f64) -> ElasticJoint {
    let j = ElasticJoints {
        torque_gain: k_t,
        motor_damping_ratio: 0.0,
        damping: [0.0; 7],
        ..ElasticJoints::default()
    };
    j.joints()[5]
}

/// One joint driving a rigid link of inertia `link` (`None`: the link is held), integrated
/// like the plant (semi-implicit Euler); returns `θ − q` every `dt` for `steps` steps after a
/// step of the set-point to `set_point`.
fn deflection(
    joint: &ElasticJoint,
    link: Option<f64>,
    set_point: f64,
    dt: f64,
    steps: usize,
) -> Vec<f64> {
    let (mut q, mut dq, mut theta, mut dtheta) = (0.0, 0.0, 0.0, 0.0);
    let mut out = Vec::with_capacity(steps);
    for _ in 0..steps {
        let tau_j = joint.torque(theta, dtheta, q, dq);
        let ddtheta = joint.motor_acceleration(set_point, tau_j, dtheta, dq, 0.0);
        let ddq = link.map_or(0.0, |i| tau_j / i);
        dq += ddq * dt;
        dtheta += ddtheta * dt;
        q += dq * dt;
        theta += dtheta * dt;
        out.push(theta - q);
    }
    out
}

/// The oscillation's angular frequency from the mean spacing of upward crossings of `mean`.
fn frequency(x: &[f64], mean: f64, dt: f64) -> f64 {
    let ups: Vec<usize> = (1..x.len())
        .filter(|&k| x[k - 1] < mean && x[k] >= mean)
        .collect();
    assert!(ups.len() >= 3, "no oscillation: {} crossings", ups.len());
    let period = (ups[ups.len() - 1] - ups[0]) as f64 * dt / (ups.len() - 1) as f64;
    2.0 * core::f64::consts::PI / period
}

#[test]
fn one_joint_rings_at_its_analytic_frequencies_and_deflects_by_tau_over_k() {
    let dt = 1e-6;
    for k_t in [0.0, 3.0] {
        let j = wrist(k_t);
        let set_point = 2.0;
        // Link held: the motor rings about θ = τ/K at ω² = (1 + K_T)·K / B.
        let x = deflection(&j, None, set_point, dt, 200_000);
        let static_deflection = set_point / j.stiffness;
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let mean = 0.5 * (lo + hi);
        let held = ((1.0 + k_t) * j.stiffness / j.motor_inertia).sqrt();
        let w = frequency(&x, static_deflection, dt);
        println!(
            "K_T {k_t}: held link ω {w:.2} rad/s, analytic {held:.2}; mean θ−q {mean:.4e} vs τ/K {static_deflection:.4e}"
        );
        assert!((w - held).abs() < 2e-3 * held, "{w} vs {held}");
        assert!((mean - static_deflection).abs() < 2e-3 * static_deflection);
        // A free link of 0.02 kg·m²: the two inertias ring against each other at
        // ω² = K·((1 + K_T)/B + 1/I), about zero deflection on average.
        let link = 0.02;
        let x = deflection(&j, Some(link), set_point, dt, 200_000);
        let free = (j.stiffness * ((1.0 + k_t) / j.motor_inertia + 1.0 / link)).sqrt();
        let (lo, hi) = x
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
                (a.min(v), b.max(v))
            });
        let w = frequency(&x, 0.5 * (lo + hi), dt);
        println!("K_T {k_t}: free link ω {w:.2} rad/s, analytic {free:.2}");
        assert!((w - free).abs() < 2e-3 * free, "{w} vs {free}");
        // With the default damping the held joint settles at exactly τ/K.
        let damped = ElasticJoints {
            torque_gain: k_t,
            ..ElasticJoints::default()
        }
        .joints()[5];
        let x = deflection(&damped, None, set_point, 1e-5, 100_000);
        let last = x[x.len() - 1];
        assert!(
            (last - static_deflection).abs() < 1e-9,
            "{last} vs {static_deflection}"
        );
    }
}

#[test]
fn the_elastic_arm_starts_loaded_and_at_rest() {
    let config = PlantConfig {
        ball0: softcatch_fixtures::ball::BallState {
            position: nalgebra::Vector3::new(-0.6, 0.3, 0.8),
            ..Default::default()
        },
        ..PlantConfig::default()
    };
    let JointModel::Elastic(e) = config.joints else {
        panic!("the default joints are elastic");
    };
    let mut plant = Plant::new(config).unwrap();
    let gravity = plant.observation().robot.gravity;
    // 0.3 s: before the ball, out of the way, reaches the floor.
    for _ in 0..300 {
        let obs = plant.step(Some(&Vector7::zeros()));
        assert_eq!(obs.status, RunStatus::Running);
    }
    let obs = plant.observation();
    let deflection = obs.truth.motor_position - obs.robot.q;
    for i in 0..7 {
        // The springs carry the weight: θ − q = g/K, and nothing moves.
        assert!((obs.robot.tau_j[i] - gravity[i]).abs() < 1e-9, "joint {i}");
        assert!(
            (deflection[i] - gravity[i] / e.stiffness[i]).abs() < 1e-12,
            "joint {i}"
        );
        assert!(
            obs.robot.dq[i].abs() < 1e-9,
            "joint {i}: {}",
            obs.robot.dq[i]
        );
    }
}

/// The default drop caught by a joint hold for 0.4 s: joint positions and measured torques
/// per tick.
fn held_drop(joints: JointModel, substeps: u32) -> (Vec<Vector7>, Vec<Vector7>) {
    let config = PlantConfig {
        joints,
        substeps,
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    let (mut q, mut tau) = (Vec::new(), Vec::new());
    for _ in 0..(0.4 / CONTROL_PERIOD) as usize {
        let s = plant.observation().robot;
        let command = hold.command(&s.q, &s.dq);
        let obs = plant.step(Some(&command));
        assert_eq!(obs.status, RunStatus::Running);
        q.push(obs.robot.q);
        tau.push(obs.robot.tau_j);
    }
    (q, tau)
}

#[test]
fn stiffer_joints_converge_to_the_rigid_arm() {
    // The rigid model has no rotors: the elastic one approaches it as K grows with rotors
    // light against the links (1 g·m² against the wrist's ≈ 20 g·m²).
    let light = ElasticJoints {
        motor_inertia: [1e-3; 7],
        ..ElasticJoints::default()
    };
    let (q_rigid, tau_rigid) = held_drop(JointModel::Rigid, 200);
    let peak = tau_rigid
        .iter()
        .map(|t| (t - tau_rigid[0]).amax())
        .fold(0.0, f64::max);
    let mut last = (f64::INFINITY, f64::INFINITY);
    for (scale, substeps) in [(1.0, 200), (10.0, 400), (100.0, 1000)] {
        let joints = JointModel::Elastic(light.scaled(scale));
        let (q, tau) = held_drop(joints, substeps);
        let dq = q
            .iter()
            .zip(&q_rigid)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        let dtau = tau
            .iter()
            .zip(&tau_rigid)
            .map(|(a, b)| (a - b).amax())
            .fold(0.0, f64::max);
        println!(
            "stiffness ×{scale}: max |Δq| {dq:.3e} rad, max |Δτ_J| {dtau:.3} Nm (rigid impact change {peak:.2} Nm)"
        );
        assert!(
            dq < 0.7 * last.0 && dtau < 0.7 * last.1,
            "×{scale} does not converge"
        );
        last = (dq, dtau);
    }
    assert!(last.0 < 1e-4, "{last:?}");
    assert!(last.1 < 0.1 * peak, "{last:?}");
}

/// The robot's status after a ball of `mass` (kg) dropped `height` (m) onto the plate held by
/// a joint hold, and the largest `|τ_J|/τ_max` it measured.
fn drop_on_hold(joints: JointModel, mass: f64, height: f64) -> (RunStatus, f64) {
    let defaults = PlantConfig::default();
    let plate =
        defaults.ball0.position - nalgebra::Vector3::new(0.0, 0.0, 0.27 + defaults.ball.radius);
    let mut config = defaults;
    // Collision thresholds out of the way: only the measured-torque rule is under test.
    config.collision.joint_torque = [1e6; 7];
    config.collision.cartesian = [1e6; 6];
    config.joints = joints;
    config.ball.mass = mass;
    config.ball0.position = plate + nalgebra::Vector3::new(0.0, 0.0, height + config.ball.radius);
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    let tau_max = config.limits.joint.tau_max;
    let mut peak = 0.0_f64;
    for _ in 0..600 {
        let s = plant.observation().robot;
        let command = hold.command(&s.q, &s.dq);
        let obs = plant.step(Some(&command));
        for (tau, max) in obs.robot.tau_j.iter().zip(&tau_max) {
            peak = peak.max(tau.abs() / max);
        }
        if obs.status != RunStatus::Running {
            break;
        }
    }
    (plant.observation().status, peak)
}

#[test]
fn a_measured_torque_spike_stops_the_robot() {
    let elastic = JointModel::default();
    let (status, peak) = drop_on_hold(elastic, 0.5, 0.27);
    println!("0.5 kg from 0.27 m: peak |τ_J|/τ_max {peak:.2}, {status:?}");
    assert_eq!(status, RunStatus::Running);
    assert!(peak < 1.0);
    // A 2 kg ball from 0.45 m rings joint 6's spring past its 12 Nm.
    let (status, peak) = drop_on_hold(elastic, 2.0, 0.45);
    println!("2 kg from 0.45 m: peak |τ_J|/τ_max {peak:.2}, {status:?}");
    assert!(
        matches!(status, RunStatus::Stopped(StopReason::MeasuredTorque { joint: 5, value, limit })
            if value.abs() > limit && limit == 12.0),
        "{status:?}"
    );
    // Rigid joints measure the set-point, which the hold keeps within its limits: no spike.
    let (status, peak) = drop_on_hold(JointModel::Rigid, 2.0, 0.45);
    println!("rigid, 2 kg from 0.45 m: peak |τ_J|/τ_max {peak:.2}, {status:?}");
    assert!(
        !matches!(
            status,
            RunStatus::Stopped(StopReason::MeasuredTorque { .. })
        ),
        "{status:?}"
    );
}
