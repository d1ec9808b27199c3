//! The fixture's plant API: determinism, the controller's model under mismatch, gravity
//! compensation, and parameter errors that name the field.

use nalgebra::Vector3;
use softcatch_core::Vector7;
use softcatch_core::predict::GRAVITY;
use softcatch_fixtures::ball::{BallParams, BallState, ContactParams};
use softcatch_fixtures::panda::ModelScale;
use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{Observation, Plant, PlantConfig, RunStatus};

fn held_run(config: PlantConfig, ticks: usize) -> Vec<Observation> {
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    (0..ticks)
        .map(|_| {
            let s = plant.observation().robot;
            let tau = hold.command(&s.q, &s.dq);
            *plant.step(Some(&tau))
        })
        .collect()
}

#[test]
fn same_seed_same_run_other_seed_other_noise() {
    let config = PlantConfig {
        seed: 42,
        ..PlantConfig::default()
    };
    let a = held_run(config, 400);
    let b = held_run(config, 400);
    assert_eq!(a, b);
    let c = held_run(PlantConfig { seed: 43, ..config }, 400);
    assert_ne!(a[10].wrench, c[10].wrench);
    // Noise only: the physics does not depend on the seed.
    assert_eq!(a[399].truth.ball, c[399].truth.ball);
}

#[test]
fn robot_state_is_consistent_and_time_advances() {
    let obs = held_run(PlantConfig::default(), 300);
    for (k, o) in obs.iter().enumerate() {
        o.robot.validate().unwrap();
        assert!((o.robot.time - (k + 1) as f64 * 1e-3).abs() < 1e-12);
        // Without mismatch the controller's EE twist is the plant's.
        assert!((o.robot.ee_twist().linear - o.truth.ee_twist.linear).norm() < 1e-12);
    }
    // Without mismatch the robot's external-torque estimate is the true contact torque.
    for o in &obs {
        assert!((o.tau_ext_hat - o.truth.tau_ext).amax() < 1e-9);
    }
    // The ball arrives on the plate, and the sensor sees it.
    let hit = obs.iter().position(|o| o.truth.in_contact).unwrap();
    assert!((230..250).contains(&hit), "{hit}");
    assert!(obs[hit..hit + 10].iter().any(|o| o.wrench.force.z < -20.0));
}

#[test]
fn mismatched_plant_differs_from_the_controllers_model() {
    let nominal = PlantConfig {
        ball0: BallState {
            position: Vector3::new(-3.0, 0.0, 50.0),
            ..BallState::default()
        },
        ..PlantConfig::default()
    };
    let heavy = PlantConfig {
        plant_scale: ModelScale {
            mass: 1.2,
            inertia: 1.2,
        },
        ..nominal
    };
    let zero = Vector7::zeros();
    let mut a = Plant::new(nominal).unwrap();
    let mut b = Plant::new(heavy).unwrap();
    for _ in 0..100 {
        a.step(Some(&zero));
        b.step(Some(&zero));
    }
    // The robot's model is the same published one for both.
    let (oa, ob) = (a.observation(), b.observation());
    let kin = b.robot_model().kinematics(&ob.robot.q);
    assert!((ob.robot.mass - b.robot_model().mass_matrix(&kin)).amax() < 1e-12);
    let plant_mass = b.plant_model().mass_matrix(&kin);
    assert!((plant_mass - ob.robot.mass).amax() > 0.01);
    // Exact gravity compensation holds the nominal arm still; a 20 % heavier arm sags and
    // the robot reads the unmodelled weight as an external torque.
    assert!(oa.robot.dq.amax() < 1e-9 && oa.tau_ext_hat.amax() < 1e-9);
    assert!(ob.robot.dq.amax() > 0.01);
    let g_err = b.plant_model().gravity_torques(&kin, &GRAVITY)
        - b.robot_model().gravity_torques(&kin, &GRAVITY);
    assert!(g_err.amax() > 1.0);
    assert!(ob.tau_ext_hat.amax() > 0.5);
    assert_eq!(ob.status, RunStatus::Running);
}

#[test]
fn bad_parameters_name_their_field() {
    let d = PlantConfig::default();
    let field = |c: PlantConfig| Plant::new(c).unwrap_err().field();
    assert_eq!(field(PlantConfig { substeps: 0, ..d }), "substeps");
    assert_eq!(field(PlantConfig { substeps: 5, ..d }), "substeps"); // 5 kHz is too coarse
    assert_eq!(
        field(PlantConfig {
            ball: BallParams {
                mass: -0.5,
                ..d.ball
            },
            ..d
        }),
        "ball.mass"
    );
    assert_eq!(
        field(PlantConfig {
            contact: ContactParams {
                restitution: 0.0,
                ..d.contact
            },
            ..d
        }),
        "contact.restitution"
    );
    let mut q0 = d.q0;
    q0[3] = 0.1; // joint 4 must stay negative
    assert_eq!(field(PlantConfig { q0, ..d }), "q0");
    let mut sensor = d.sensor;
    sensor.sample_rate = 3000.0; // 10 kHz is not a whole multiple
    assert_eq!(field(PlantConfig { sensor, ..d }), "sensor.sample_rate");
    assert_eq!(
        field(PlantConfig {
            plant_scale: ModelScale {
                mass: 0.0,
                inertia: 1.0
            },
            ..d
        }),
        "model_scale.mass"
    );
    // And the error says what is wrong in words.
    let msg = Plant::new(PlantConfig { substeps: 0, ..d })
        .unwrap_err()
        .to_string();
    assert!(msg.contains("substeps"), "{msg}");
}
