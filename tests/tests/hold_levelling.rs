//! A caught ball stays on the plate: 10 s after the drop, over off-centre releases of both
//! ball presets, light and heavy, the ball is still on the plate, near its centre and at rest
//! (the catcher's levelling, `softcatch_core::catcher::LevelConfig`). The levelling's estimate
//! of where the ball sits (read from the wrist wrench) is checked against the fixture's ground
//! truth, and one case is rerun with the levelling off to show that the ball then leaves the
//! plate — the property is the controller's, not the fixture's.
//!
//! The cases avoid the heavy 45 cm drops, whose impact trips the wrist's velocity limit before
//! any hold (a separate failure, counted by `softcatch campaign`).

use softcatch_core::catcher::{
    CatcherConfig, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::{Plant, RunStatus};
use softcatch_host::sim::{self, Scenario};

/// Simulated time of every case, s.
const DURATION: f64 = 10.0;

/// What a long catch ended with.
#[derive(Debug)]
struct Held {
    status: RunStatus,
    phase: Phase,
    /// Ball centre relative to the plate centre at the end, horizontal, m.
    offset: f64,
    /// Ball speed at the end, m/s.
    speed: f64,
    /// Largest horizontal distance of the ball from the plate centre after contact, m.
    widest: f64,
    /// Largest error of the levelling's ball-position estimate in Hold, m, and readings.
    estimate_error: f64,
    readings: usize,
}

fn hold(scenario: &Scenario, config: &CatcherConfig) -> Held {
    let plant_config = scenario.plant_config().unwrap();
    let model = sim::load_model(None).unwrap();
    let mut catcher = sim::build_catcher(scenario, config, &plant_config, Some(model)).unwrap();
    let mut plant = Plant::new(plant_config).unwrap();
    let trigger = ObjectObservation::released(plant_config.ball0.position, 0.0).unwrap();
    let mut out = TickOutput::default();
    let mut obs = *plant.observation();
    let (mut widest, mut estimate_error, mut readings) = (0.0f64, 0.0f64, 0);
    let ticks = (DURATION / 1e-3).round() as usize;
    for _ in 0..ticks {
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let input = TickInput {
            robot: obs.robot,
            wrench: obs.wrench,
            wrench_time: obs.robot.time,
            object: if in_flight {
                trigger.at(obs.robot.time)
            } else {
                None
            },
        };
        catcher.step(&input, &mut out);
        let t = &obs.truth;
        let rel = t.ball.position - t.ee_pose.position;
        if !in_flight {
            widest = widest.max(rel.xy().norm());
        }
        if out.phase == Phase::Hold
            && let Some(l) = out.level.filter(|l| l.measured)
        {
            estimate_error = estimate_error.max((l.position - rel.xy()).norm());
            readings += 1;
        }
        obs = *plant.step(Some(&out.torque));
        if obs.status != RunStatus::Running {
            break;
        }
    }
    let t = &obs.truth;
    Held {
        status: obs.status,
        phase: catcher.phase(),
        offset: (t.ball.position - t.ee_pose.position).xy().norm(),
        speed: t.ball.velocity.norm(),
        widest,
        estimate_error,
        readings,
    }
}

fn scenario(
    method: Method,
    ball: BallPreset,
    mass: f64,
    height: f64,
    offset: (f64, f64),
) -> Scenario {
    Scenario {
        method,
        height,
        ball_mass: mass,
        offset_x: offset.0,
        offset_y: offset.1,
        duration: DURATION,
        ..Scenario::default().with_ball(ball)
    }
}

#[test]
fn caught_balls_stay_centred_through_a_ten_second_hold() {
    let cases = [
        (Method::VmVic, BallPreset::Rubber, 0.5, 0.27, (0.0, 0.0)),
        (Method::VmVic, BallPreset::Rubber, 0.7, 0.25, (0.03, 0.03)),
        (Method::VmVic, BallPreset::Rubber, 0.3, 0.45, (-0.03, 0.03)),
        (Method::VmVic, BallPreset::Soft, 0.7, 0.35, (0.03, -0.03)),
        (Method::VmIc, BallPreset::Soft, 0.4, 0.20, (-0.03, -0.02)),
        (Method::FpIc, BallPreset::Rubber, 0.5, 0.27, (0.03, -0.03)),
    ];
    for (method, ball, mass, height, offset) in cases {
        let s = scenario(method, ball, mass, height, offset);
        let h = hold(&s, &CatcherConfig::default());
        let name = format!("{method:?} {ball:?} {mass} kg from {height} m at {offset:?}: {h:?}");
        assert_eq!(h.status, RunStatus::Running, "{name}");
        assert_eq!(h.phase, Phase::Hold, "{name}");
        // Never within 1 cm of the 20 cm plate's edge, back near its centre and at rest.
        assert!(h.widest < 0.09, "{name}");
        assert!(h.offset < 0.005, "{name}");
        assert!(h.speed < 0.005, "{name}");
        // The estimate from the wrench follows the fixture's ball within 8 mm, transients of
        // the observer (5 rad/s) on a ball rolling at several cm/s included; at rest it agrees
        // to a fraction of a millimetre (the end offset above is steered from it).
        assert!(h.readings > 5_000, "{name}");
        assert!(h.estimate_error < 0.008, "{name}");
    }
}

#[test]
fn without_levelling_the_same_ball_rolls_off() {
    let s = scenario(Method::VmVic, BallPreset::Rubber, 0.7, 0.25, (0.03, 0.03));
    let mut config = CatcherConfig::default();
    config.level.enabled = false;
    let h = hold(&s, &config);
    assert!(h.widest > 0.1, "{h:?}");
    assert_ne!(h.status, RunStatus::Running, "{h:?}");
}
