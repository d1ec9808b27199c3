//! The contact trigger on the simulated fixture: the plate's own inertial load and tilt do
//! not trigger it, a ball landing on the plate does, within a tick of touching.

use nalgebra::{UnitQuaternion, Vector3};
use softcatch_core::Pose;
use softcatch_core::contact::{ContactConfig, ContactDetector, ContactStatus};
use softcatch_core::control::{DampingDesign, Gains, Target};
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};
use softcatch_tests::alloc::assert_no_alloc;
use softcatch_tests::sim::{impedance, no_ball};

/// The fixture's plate as the detector's configuration (mass and centre from its tool).
fn config_for(plant: &PlantConfig) -> ContactConfig {
    let tool = plant.tool;
    let com_in_flange = tool.plate().com;
    let ee_in_flange = tool.ee_in_flange().translation.vector;
    ContactConfig {
        plate_mass: tool.plate_mass,
        plate_com: com_in_flange - ee_in_flange,
        ..ContactConfig::default()
    }
}

/// A detector for the plate of `plant`, tared at its initial pose and fed the initial tick:
/// it sees every tick, the first one too, so its velocity history starts at rest.
fn detector_at_start(plant: &Plant) -> ContactDetector {
    let obs = plant.observation();
    let config = config_for(plant.config());
    let mut detector = ContactDetector::new(config, obs.robot.ee_pose.orientation).unwrap();
    let first = detector.update(&obs.robot, &obs.wrench);
    assert_eq!(first.status, ContactStatus::NoAcceleration);
    detector
}

/// Largest raw (rotated sensor reading) and corrected force magnitudes over a run in which
/// the impedance controller drives the plate through `targets` (pose offsets, each held for
/// `ticks`), and whether the detector ever declared contact.
fn moving_plate(offsets: &[(Vector3<f64>, Vector3<f64>)], ticks: usize) -> (f64, f64, bool) {
    let config = no_ball();
    let mut plant = Plant::new(config).unwrap();
    let s0 = plant.observation().robot;
    let mut detector = detector_at_start(&plant);
    let mut control = impedance(DampingDesign::ElementWise);
    let (mut raw_max, mut corrected_max, mut triggered) = (0.0_f64, 0.0_f64, false);
    for (offset, rotation) in offsets {
        let target = Target {
            pose: Pose::new(
                s0.ee_pose.position + offset,
                UnitQuaternion::from_scaled_axis(*rotation) * s0.ee_pose.orientation,
            ),
            posture: s0.q,
            ..Target::default()
        };
        for _ in 0..ticks {
            let out = control.compute(&plant.observation().robot, &target, &Gains::default());
            let obs = *plant.step(Some(&out.torque));
            assert_eq!(obs.status, RunStatus::Running);
            let e = detector.update(&obs.robot, &obs.wrench);
            assert_eq!(e.status, ContactStatus::Estimated);
            raw_max = raw_max.max((obs.robot.ee_pose.orientation * obs.wrench.force).norm());
            corrected_max = corrected_max.max(e.force.norm());
            triggered |= e.in_contact;
        }
    }
    (raw_max, corrected_max, triggered)
}

#[test]
fn an_accelerating_plate_does_not_trigger() {
    // Steps of 8 cm down and back at 750 N/m: the plate accelerates at several g.
    let down = Vector3::new(0.0, 0.0, -0.08);
    let zero = Vector3::zeros();
    let (raw, corrected, triggered) = moving_plate(&[(down, zero), (zero, zero)], 400);
    println!("accelerating plate: raw |F| up to {raw:.2} N, corrected up to {corrected:.2} N");
    assert!(
        raw > 3.0,
        "the uncorrected reading must exceed the threshold: {raw}"
    );
    assert!(corrected < 0.5, "{corrected}");
    assert!(!triggered);
}

#[test]
fn a_tilted_plate_does_not_read_its_weight() {
    // Tilted by 0.4 rad and held: the tared weight now pulls along another sensor axis.
    let tilt = Vector3::new(0.4, 0.0, 0.0);
    let (raw, corrected, triggered) = moving_plate(&[(Vector3::zeros(), tilt)], 2000);
    println!("tilted plate: raw |F| up to {raw:.2} N, corrected up to {corrected:.2} N");
    assert!(raw > 1.0, "{raw}");
    assert!(corrected < 0.5, "{corrected}");
    assert!(!triggered);
}

#[test]
fn a_landing_ball_triggers_within_a_tick() {
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let s0 = plant.observation().robot;
    let mut detector = detector_at_start(&plant);
    let mut control = impedance(DampingDesign::ElementWise);
    let target = Target {
        pose: s0.ee_pose,
        posture: s0.q,
        ..Target::default()
    };
    let (mut touched, mut triggered, mut last) = (None, None, None);
    for tick in 0..1500 {
        let out = control.compute(&plant.observation().robot, &target, &Gains::default());
        let obs = *plant.step(Some(&out.torque));
        let e = assert_no_alloc("ContactDetector::update", || {
            detector.update(&obs.robot, &obs.wrench)
        });
        if obs.truth.in_contact && touched.is_none() {
            touched = Some(tick);
        }
        if e.in_contact && triggered.is_none() {
            triggered = Some(tick);
            assert!(
                touched.is_some(),
                "triggered at {tick} before the ball touched"
            );
        }
        last = Some((e, obs.truth));
    }
    // Once the ball lies on the plate (rolling slowly), the estimate is its weight.
    let (e, truth) = last.unwrap();
    assert!(
        truth.in_contact && truth.ball.velocity.norm() < 0.05,
        "{truth:?}"
    );
    let weight = config.ball.mass * softcatch_core::predict::GRAVITY;
    println!(
        "resting ball: estimate {:?} N, weight {:?} N",
        e.force.as_slice(),
        weight.as_slice()
    );
    assert!((e.force - weight).norm() < 0.3, "{}", e.force);
    let (touched, triggered) = (touched.unwrap(), triggered.unwrap());
    println!("ball touched at tick {touched}, contact declared at tick {triggered}");
    assert!(triggered <= touched + 1, "{touched} → {triggered}");
}

#[test]
fn bad_input_is_no_contact_and_names_the_field() {
    let config = PlantConfig::default();
    let plant = Plant::new(config).unwrap();
    let s = plant.observation().robot;
    let mut d = ContactDetector::new(config_for(&config), s.ee_pose.orientation).unwrap();
    let mut w = plant.observation().wrench;
    w.force.z = f64::NAN;
    let e = d.update(&s, &w);
    assert!(!e.in_contact);
    assert_eq!(
        e.status,
        ContactStatus::InvalidInput(softcatch_core::InputError::NonFinite {
            field: "wrench.force"
        })
    );
    let bad = ContactConfig {
        threshold: 0.0,
        ..ContactConfig::default()
    };
    assert_eq!(
        ContactDetector::new(bad, s.ee_pose.orientation)
            .unwrap_err()
            .field(),
        "contact.threshold"
    );
}
