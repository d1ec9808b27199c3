//! The catcher's impact forecast against the fixture's measured impact, over seeded random
//! drops (both ball presets, every method, 0.3–0.7 kg, 15–45 cm, ±3 cm off-centre, elastic
//! joints), as each run forecasts it on its last PreCatch tick:
//! - the peak contact force (the Hunt–Crossley law through the effective mass) against the
//!   peak of the robot's Cartesian estimate `F_ext_hat` along z, within 10 %;
//! - the peak joint torques `Jᵀ·η·F` against the peaks of `tau_ext_hat`, within 10 % on every
//!   joint the forecast loads with more than a tenth of its largest, within 15 % of the
//!   largest measured on the others: the ball's friction on a plate that moves sideways at
//!   contact (μ = 0.6 on the fixture) adds a few Nm the normal impact has not, up to 11 % of
//!   the largest on this set — these two are what the collision thresholds are set from
//!   (`softcatch_host::thresholds`);
//! - the measured torques τ_J, forecast as today's τ_J plus the joints' spring response: an
//!   upper bound to within 10 % while the plate is held (`FpIc`), and at most 2.5× over, on
//!   the joints the impact loads (more than a tenth of the largest `Jᵀ·η·F`); the joints'
//!   coupling, which the per-joint model leaves out, moves the others by a few Nm.
//!   Under velocity matching the controller's own braking torques after contact come on top
//!   of the impact's share, so no bound is asserted there.
//!
//! And the rule itself: with the thresholds set from the forecast, no run of the set stops on
//! a collision reflex.

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::catcher::{
    CatcherConfig, ImpactForecast, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::{Plant, RunStatus, StopReason};
use softcatch_host::sim::{self, Scenario};

/// Ticks after the first contact over which the peaks are taken.
const WINDOW: usize = 40;

/// One drop: the last forecast before contact and the measured peaks after it.
struct Measured {
    forecast: ImpactForecast,
    force: f64,
    tau_ext: [f64; 7],
    tau_j: [f64; 7],
    status: RunStatus,
}

fn drop(s: &Scenario, model: &sim::Model) -> Measured {
    let config = CatcherConfig::default();
    let mut plant_config = s.plant_config().unwrap();
    let mut catcher = sim::build_catcher(s, &config, &plant_config, Some(model.clone())).unwrap();
    sim::forecast_setup(s, &mut catcher, &mut plant_config).unwrap();
    let mut plant = Plant::new(plant_config).unwrap();
    let trigger = ObjectObservation::released(plant_config.ball0.position, 0.0).unwrap();
    let mut out = TickOutput::default();
    let mut obs = *plant.observation();
    let (mut forecast, mut contact) = (None, None);
    let (mut force, mut tau_ext, mut tau_j) = (0.0f64, [0.0f64; 7], [0.0f64; 7]);
    for tick in 0..600 {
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
        if obs.truth.in_contact && contact.is_none() {
            contact = Some(tick);
        }
        match contact {
            None => forecast = out.impact.or(forecast),
            Some(c) if tick < c + WINDOW => {
                force = force.max(obs.f_ext_hat[2].abs());
                for i in 0..7 {
                    tau_ext[i] = tau_ext[i].max(obs.tau_ext_hat[i].abs());
                    tau_j[i] = tau_j[i].max(obs.robot.tau_j[i].abs());
                }
            }
            Some(_) => break,
        }
        obs = *plant.step(Some(&out.torque));
        if obs.status != RunStatus::Running {
            break;
        }
    }
    Measured {
        forecast: forecast.expect("a forecast before contact"),
        force,
        tau_ext,
        tau_j,
        status: obs.status,
    }
}

#[test]
fn forecast_meets_the_fixtures_impact() {
    let model = sim::load_model(None).unwrap();
    let mut rng = StdRng::seed_from_u64(16);
    for case in 0..24 {
        let ball = if rng.random_bool(0.5) {
            BallPreset::Rubber
        } else {
            BallPreset::Soft
        };
        let method = [Method::FpIc, Method::VmIc, Method::VmVic][case % 3];
        let s = Scenario {
            method,
            height: rng.random_range(0.15..=0.45),
            ball_mass: rng.random_range(0.3..=0.7),
            offset_x: rng.random_range(-0.03..=0.03),
            offset_y: rng.random_range(-0.03..=0.03),
            duration: 0.6,
            ..Scenario::default().with_ball(ball)
        };
        let name = format!(
            "{ball:?} {method:?} {:.2} kg from {:.2} m at ({:.3}, {:.3})",
            s.ball_mass, s.height, s.offset_x, s.offset_y
        );
        let m = drop(&s, &model);
        assert!(
            !matches!(
                m.status,
                RunStatus::Stopped(
                    StopReason::JointCollision { .. } | StopReason::CartesianCollision { .. }
                )
            ),
            "{name}: {:?}",
            m.status
        );
        let f = &m.forecast;
        assert!(
            (f.peak_force / m.force - 1.0).abs() < 0.10,
            "{name}: force {:.1} forecast, {:.1} measured",
            f.peak_force,
            m.force
        );
        let largest = m.tau_ext.iter().copied().fold(0.0, f64::max);
        let loads = f.peak_torque.iter().copied().fold(0.0, f64::max);
        for i in 0..7 {
            let (fc, me) = (f.peak_torque[i], m.tau_ext[i]);
            if fc > 0.1 * loads {
                assert!(
                    (fc / me - 1.0).abs() < 0.10,
                    "{name}: joint {i} {fc:.1} vs {me:.1}"
                );
            } else {
                assert!(
                    (fc - me).abs() < 0.15 * largest,
                    "{name}: joint {i} {fc:.1} vs {me:.1}"
                );
            }
        }
        let loaded = f.peak_torque.iter().copied().fold(0.0, f64::max);
        if method == Method::FpIc {
            for i in 0..7 {
                let (fc, me) = (f.peak_tau_j[i], m.tau_j[i]);
                if f.peak_torque[i] > 0.1 * loaded {
                    assert!(
                        fc > 0.9 * me && fc < 2.5 * me,
                        "{name}: τ_J {i} {fc:.1} vs {me:.1}"
                    );
                }
            }
        }
    }
}
