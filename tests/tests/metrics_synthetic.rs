//! The catching metrics (`softcatch_fixtures::metrics`) on synthetic traces with known answers
//! — a damped oscillation (DRI = its damping ratio), a square loss of contact (BTI to the
//! tick), constant power (E), an exponential decay (LOI, steady state), torques, errors — and
//! on one run of the real fixture (invariants; the figures are printed).

use nalgebra::{UnitQuaternion, Vector3};
use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use softcatch_core::Vector7;
use softcatch_core::limits::LimitViolation;
use softcatch_fixtures::metrics::{MetricsConfig, MetricsError, PeakReference, Sample, compute};
use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus, StopReason};

const DT: f64 = 1e-3;
const MASS: f64 = 0.5;
/// F_w = −m·g, N.
const WEIGHT: f64 = -MASS * 9.81;

/// A trace of `n` ticks with `F_z = fz(t)` in the sensor frame, the ball in contact where
/// `contact(t)`, everything else at rest and the sensor aligned with the base.
fn trace(n: usize, fz: impl Fn(f64) -> f64, contact: impl Fn(f64) -> bool) -> Vec<Sample> {
    (1..=n)
        .map(|k| {
            let t = k as f64 * DT;
            Sample {
                time: t,
                force: Vector3::new(0.0, 0.0, fz(t)),
                sensor_to_base: UnitQuaternion::identity(),
                ee_velocity: Vector3::zeros(),
                tau_j: Vector7::zeros(),
                tau_set_point: Vector7::zeros(),
                contact_force: if contact(t) { (-fz(t)).max(0.0) } else { 0.0 },
                ball_in_contact: contact(t),
                ball_velocity: Vector3::zeros(),
            }
        })
        .collect()
}

/// Adds seeded Gaussian noise of standard deviation `sigma` to every force axis.
fn add_noise(samples: &mut [Sample], sigma: f64, seed: u64) {
    let mut rng = StdRng::seed_from_u64(seed);
    for s in samples {
        for f in s.force.iter_mut() {
            let u1: f64 = 1.0 - rng.random::<f64>();
            let u2: f64 = rng.random::<f64>();
            *f += sigma * (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos();
        }
    }
}

fn metrics(samples: &[Sample]) -> softcatch_fixtures::metrics::Metrics {
    compute(samples, MASS, RunStatus::Running, &MetricsConfig::default()).unwrap()
}

/// Impact at 0.1 s, then `F_z = F_w − A·e^{−ζωt}·sin(ω_d·t)`: successive compression peaks
/// about the weight are one damped period apart, so δ = 2πζ/√(1−ζ²) and DRI = ζ exactly.
fn damped(zeta: f64) -> Vec<Sample> {
    let (t0, amplitude, omega) = (0.1, 50.0, 2.0 * std::f64::consts::PI * 8.0);
    let omega_d = omega * (1.0 - zeta * zeta).sqrt();
    trace(
        1500,
        |t| {
            if t < t0 - 1e-9 {
                0.0
            } else {
                let s = t - t0;
                // The step to the weight marks the impact; the oscillation rides on it.
                WEIGHT - amplitude * (-zeta * omega * s).exp() * (omega_d * s).sin()
            }
        },
        |t| t >= t0 - 1e-9,
    )
}

#[test]
fn dri_of_a_damped_oscillation_is_its_damping_ratio() {
    for zeta in [0.1, 0.2, 0.4] {
        let m = metrics(&damped(zeta));
        assert!((m.impact_time.unwrap() - 0.1).abs() < 1e-9);
        let (p1, p2) = (m.first_peak.unwrap(), m.second_peak.unwrap());
        // One damped period apart (8 Hz): 125 ms / √(1−ζ²).
        let period = 0.125 / (1.0 - zeta * zeta).sqrt();
        assert!((p2.time - p1.time - period).abs() < 1.5e-3, "{p1:?} {p2:?}");
        let dri = m.dri.unwrap();
        assert!((dri - zeta).abs() < 2e-3, "ζ {zeta}: DRI {dri}");
    }
}

#[test]
fn dri_survives_sensor_noise() {
    for (zeta, seed) in [(0.1, 1), (0.2, 2), (0.4, 3)] {
        let mut samples = damped(zeta);
        add_noise(&mut samples, 0.05, seed);
        let m = metrics(&samples);
        assert!((m.impact_time.unwrap() - 0.1).abs() < 1e-9);
        let dri = m.dri.unwrap();
        assert!((dri - zeta).abs() < 0.01, "ζ {zeta}: DRI {dri}");
    }
}

#[test]
fn dri_from_zero_reads_the_raw_peaks() {
    let samples = damped(0.2);
    let config = MetricsConfig {
        peak_reference: PeakReference::Zero,
        ..MetricsConfig::default()
    };
    let m = compute(&samples, MASS, RunStatus::Running, &config).unwrap();
    let weighted = metrics(&samples);
    let (w1, w2) = (weighted.first_peak.unwrap(), weighted.second_peak.unwrap());
    let (z1, z2) = (m.first_peak.unwrap(), m.second_peak.unwrap());
    // Same peaks, shifted by the weight.
    assert_eq!((z1.time, z2.time), (w1.time, w2.time));
    assert!((z1.value - w1.value + WEIGHT).abs() < 1e-9);
    let delta = (z1.value / z2.value).ln();
    assert!((m.log_decrement.unwrap() - delta).abs() < 1e-12);
    assert!(m.dri.unwrap() < weighted.dri.unwrap());
}

#[test]
fn fewer_than_two_peaks_leave_dri_undefined() {
    // A single impact spike, then the ball rests.
    let samples = trace(
        600,
        |t| match t {
            t if t < 0.1 - 1e-9 => 0.0,
            t if t < 0.105 - 1e-9 => -30.0,
            _ => WEIGHT,
        },
        |t| t >= 0.1 - 1e-9,
    );
    let m = metrics(&samples);
    assert!(m.first_peak.is_some());
    assert_eq!((m.second_peak, m.log_decrement, m.dri), (None, None, None));
}

/// Impact at 0.1 s (5 ms at 20 N), resting, contact lost over [0.15, 0.2) s (50 ticks), resting.
fn bounce(t: f64) -> f64 {
    match t {
        t if t < 0.1 - 1e-9 => 0.0,
        t if t < 0.105 - 1e-9 => -20.0,
        t if (0.15 - 1e-9..0.2 - 1e-9).contains(&t) => 0.0,
        _ => WEIGHT,
    }
}

fn bounce_contact(t: f64) -> bool {
    bounce(t) != 0.0
}

#[test]
fn bti_of_a_square_loss_of_contact_is_exact_to_the_tick() {
    let mut samples = trace(800, bounce, bounce_contact);
    for seed in [0, 1] {
        if seed == 1 {
            add_noise(&mut samples, 0.05, 11);
        }
        let m = metrics(&samples);
        assert!((m.bti.unwrap() - 0.050).abs() < 1e-9, "{:?}", m.bti);
        assert!((m.bti_contact.unwrap() - 0.050).abs() < 1e-9);
        // Steady from the first sample whose smoothing window lies wholly after the loss.
        assert!((m.steady_state_time.unwrap() - 0.201).abs() < 1e-9);
        assert!((m.settling_time.unwrap() - 0.101).abs() < 1e-9);
        assert_eq!(m.window_end, m.steady_state_time);
        assert!(m.ball_on_plate);
    }
}

#[test]
fn relative_velocity_is_read_the_tick_before_contact() {
    let mut samples = trace(400, bounce, bounce_contact);
    // Plate normal along base −y (sensor turned 90° about x): the ball falls along −n.
    let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    for s in &mut samples {
        s.sensor_to_base = rot;
        s.ball_velocity = Vector3::new(0.3, 2.3, 0.0);
        s.ee_velocity = Vector3::new(0.0, 0.5, 0.0);
    }
    // Only the last tick before contact counts.
    samples[99].ball_velocity = Vector3::new(0.3, 2.0, 0.0);
    assert!(!samples[98].ball_in_contact && samples[99].ball_in_contact);
    let m = metrics(&samples);
    let v = m.impact_relative_velocity.unwrap();
    // n = −y: (ẋ − v_ball)·n = −(0.5 − 2.3) = 1.8 m/s closing.
    assert!((v - 1.8).abs() < 1e-12, "{v}");
}

#[test]
fn energy_and_loi_of_constant_force_and_velocity() {
    // A constant 10 N compression from 0.1 s to 0.5 s (never the weight: no steady state).
    let mut samples = trace(500, |t| if t < 0.1 - 1e-9 { 0.0 } else { -10.0 }, |_| true);
    // Sensor z along base −y; the EE moves at (0.2, 0.4, −0.1) m/s.
    let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2);
    let v = Vector3::new(0.2, 0.4, -0.1);
    for s in &mut samples {
        s.sensor_to_base = rot;
        s.ee_velocity = v;
    }
    let m = metrics(&samples);
    assert_eq!(m.steady_state_time, None);
    assert_eq!(m.window_end, Some(0.5));
    let duration = 0.5 - 0.1;
    // Base-frame force (0, 10, 0) N: power 10 × 0.4 = 4 W.
    let e = m.energy.unwrap();
    assert!((e - 4.0 * duration).abs() < 1e-9, "{e}");
    let loi = m.loi.unwrap();
    assert!((loi - (10.0 + WEIGHT) * duration).abs() < 1e-9, "{loi}");
    // A constant force has no peak.
    assert_eq!(m.first_peak, None);
}

#[test]
fn loi_and_steady_state_of_an_exponential_decay() {
    // F_z = F_w − A·e^{−(t−t0)/τ} from t0: LOI = A·τ·(1 − e^{−T/τ}) up to steady state, which
    // begins where A·e^{−s/τ} falls into the 0.5 N band: s = τ·ln(A/0.5).
    let (t0, a, tau) = (0.1, 20.0, 0.05);
    let fz = |t: f64| {
        if t < t0 - 1e-9 {
            0.0
        } else {
            WEIGHT - a * (-(t - t0) / tau).exp()
        }
    };
    let mut samples = trace(1000, fz, |t| t >= t0 - 1e-9);
    let m = metrics(&samples);
    let settle = m.settling_time.unwrap();
    assert!(
        (settle - tau * (a / 0.5_f64).ln()).abs() < 1.5e-3,
        "{settle}"
    );
    let loi = m.loi.unwrap();
    let expected = a * tau * (1.0 - (-settle / tau).exp());
    assert!(
        (loi - expected).abs() < 1e-3 * expected,
        "{loi} vs {expected}"
    );
    assert!((m.f_max - (a - WEIGHT)).abs() < 1e-9);
    // With noise the steady state moves by a few ticks at most.
    add_noise(&mut samples, 0.05, 5);
    let noisy = metrics(&samples);
    assert!((noisy.settling_time.unwrap() - settle).abs() < 5e-3);
    assert!((noisy.loi.unwrap() - loi).abs() < 0.01);
}

#[test]
fn f_max_is_the_largest_magnitude_of_either_sign() {
    let mut samples = trace(300, bounce, bounce_contact);
    assert_eq!(metrics(&samples).f_max, 20.0);
    samples[250].force.z = 31.5; // a tension spike
    let m = metrics(&samples);
    assert_eq!((m.f_max, m.f_max_time), (31.5, 0.251));
}

#[test]
fn peak_normalised_torque_per_joint() {
    let mut samples = trace(300, bounce, bounce_contact);
    samples[10].tau_j = Vector7::from([43.5, -60.0, 0.0, 10.0, -9.0, 3.0, 1.2]);
    samples[20].tau_j = Vector7::from([-87.0, 30.0, 0.0, 0.0, 6.0, -6.0, 0.0]);
    // The set-point peaks elsewhere: each peak is read from its own signal.
    samples[30].tau_set_point = Vector7::from([0.0, 0.0, 43.5, 0.0, 0.0, 0.0, -12.0]);
    let m = metrics(&samples);
    let expected = [1.0, 60.0 / 87.0, 0.0, 10.0 / 87.0, 0.75, 0.5, 0.1];
    for (got, want) in m.peak_normalised_tau_j.iter().zip(expected) {
        assert!((got - want).abs() < 1e-12, "{:?}", m.peak_normalised_tau_j);
    }
    let expected = [0.0, 0.0, 0.5, 0.0, 0.0, 0.0, 1.0];
    for (got, want) in m.peak_normalised_torque.iter().zip(expected) {
        assert!((got - want).abs() < 1e-12, "{:?}", m.peak_normalised_torque);
    }
    assert_eq!(m.peak_torque_joint, 6);
}

#[test]
fn run_status_gives_the_safety_stop_and_the_ball_on_the_plate() {
    let samples = trace(300, bounce, bounce_contact);
    let config = MetricsConfig::default();
    let reason = StopReason::Limit(LimitViolation {
        joint: 5,
        kind: softcatch_core::limits::LimitKind::Torque,
        value: 12.5,
        limit: 12.0,
    });
    let stopped = compute(&samples, MASS, RunStatus::Stopped(reason), &config).unwrap();
    assert_eq!(stopped.safety_stop, Some(reason));
    let dropped = compute(&samples, MASS, RunStatus::BallOnFloor, &config).unwrap();
    assert_eq!(dropped.safety_stop, None);
    assert!(!dropped.ball_on_plate);
    // Out of contact over the last 20 ms: gone. Losing contact on single samples, the last
    // one among them (a penalty contact's chatter): still on the plate.
    let n = samples.len();
    let mut gone = samples.clone();
    gone[n - 21..]
        .iter_mut()
        .for_each(|s| s.ball_in_contact = false);
    assert!(!metrics(&gone).ball_on_plate);
    let mut chatter = samples.clone();
    for s in chatter[n - 30..].iter_mut().rev().step_by(3) {
        s.ball_in_contact = false;
    }
    assert!(!chatter[n - 1].ball_in_contact);
    assert!(metrics(&chatter).ball_on_plate);
    assert!(metrics(&samples).ball_on_plate);
}

#[test]
fn no_impact_is_not_an_error() {
    let mut samples = trace(300, |_| 0.0, |_| false);
    add_noise(&mut samples, 0.05, 9);
    let m = metrics(&samples);
    assert_eq!(m.impact_time, None);
    assert_eq!((m.loi, m.dri, m.bti, m.energy), (None, None, None, None));
    assert_eq!(
        (m.steady_state_time, m.impact_relative_velocity),
        (None, None)
    );
    assert!(m.f_max < 0.5);
}

/// Makes one field of a sample non-finite.
type Spoil = fn(&mut Sample);

#[test]
fn bad_input_errors_name_the_field() {
    let good = trace(50, bounce, bounce_contact);
    let config = MetricsConfig::default();
    let err = |samples: &[Sample], mass: f64, config: &MetricsConfig| {
        compute(samples, mass, RunStatus::Running, config).unwrap_err()
    };
    assert_eq!(err(&[], MASS, &config), MetricsError::EmptyTrace);
    assert_eq!(err(&[], MASS, &config).field(), "samples");

    let mut late = good.clone();
    late[3].time = late[2].time;
    assert_eq!(
        err(&late, MASS, &config),
        MetricsError::TimeNotIncreasing { index: 3 }
    );
    assert_eq!(err(&late, MASS, &config).field(), "samples.time");

    let cases: [(&str, Spoil); 6] = [
        ("samples.time", |s| s.time = f64::NAN),
        ("samples.force", |s| s.force.y = f64::INFINITY),
        ("samples.sensor_to_base", |s| {
            s.sensor_to_base =
                UnitQuaternion::new_unchecked(nalgebra::Quaternion::new(f64::NAN, 0.0, 0.0, 0.0))
        }),
        ("samples.ee_velocity", |s| s.ee_velocity.x = f64::NAN),
        ("samples.tau_j", |s| s.tau_j[6] = f64::NEG_INFINITY),
        ("samples.ball_velocity", |s| s.ball_velocity.z = f64::NAN),
    ];
    for (field, spoil) in cases {
        let mut bad = good.clone();
        spoil(&mut bad[7]);
        assert_eq!(
            err(&bad, MASS, &config),
            MetricsError::NonFinite { field, index: 7 }
        );
    }

    assert_eq!(err(&good, 0.0, &config).field(), "ball_mass");
    assert_eq!(err(&good, f64::NAN, &config).field(), "ball_mass");
    let bad_configs: [(&str, MetricsConfig); 8] = [
        (
            "smoothing_samples",
            MetricsConfig {
                smoothing_samples: 4,
                ..config
            },
        ),
        (
            "smoothing_samples",
            MetricsConfig {
                smoothing_samples: 0,
                ..config
            },
        ),
        (
            "impact_force",
            MetricsConfig {
                impact_force: -1.0,
                ..config
            },
        ),
        (
            "peak_prominence",
            MetricsConfig {
                peak_prominence: 0.0,
                ..config
            },
        ),
        (
            "contact_loss_margin",
            MetricsConfig {
                contact_loss_margin: -0.1,
                ..config
            },
        ),
        (
            "steady_band",
            MetricsConfig {
                steady_band: f64::NAN,
                ..config
            },
        ),
        (
            "steady_hold",
            MetricsConfig {
                steady_hold: 0.0,
                ..config
            },
        ),
        (
            "end_window",
            MetricsConfig {
                end_window: -0.01,
                ..config
            },
        ),
    ];
    for (field, bad) in bad_configs {
        assert_eq!(bad.validate().unwrap_err().field(), field);
        assert_eq!(err(&good, MASS, &bad).field(), field);
    }
    let mut limits = config.limits;
    limits.joint.tau_max[4] = 0.0;
    let bad = MetricsConfig { limits, ..config };
    assert_eq!(err(&good, MASS, &bad).field(), "limits.joint.tau_max");
    assert!(config.validate().is_ok());
}

#[test]
fn fixture_run_held_by_a_joint_hold() {
    // The default run: a 0.5 kg ball dropped 0.27 m onto the plate held by a stiff joint hold.
    let config = PlantConfig::default();
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    let mut samples = Vec::with_capacity(1500);
    let mut status = RunStatus::Running;
    for _ in 0..1500 {
        let s = plant.observation().robot;
        let tau = hold.command(&s.q, &s.dq);
        let obs = plant.step(Some(&tau));
        samples.push(Sample::from_observation(obs));
        status = obs.status;
    }
    assert_eq!(status, RunStatus::Running);
    let m = compute(
        &samples,
        config.ball.mass,
        status,
        &MetricsConfig::default(),
    )
    .unwrap();
    println!(
        "fixture joint hold, 0.27 m: impact {:?} s, v_rel {:?} m/s, F_max {:.1} N, \
         LOI {:?} Ns, DRI {:?} (peaks {:?}, {:?}), BTI {:?} s (contact flag {:?} s), \
         E {:?} J, settling {:?} s, peak τ/τ_max {:?} (joint {}), on plate {}",
        m.impact_time,
        m.impact_relative_velocity,
        m.f_max,
        m.loi,
        m.dri,
        m.first_peak,
        m.second_peak,
        m.bti,
        m.bti_contact,
        m.energy,
        m.settling_time,
        m.peak_normalised_torque,
        m.peak_torque_joint,
        m.ball_on_plate,
    );
    let impact = m.impact_time.unwrap();
    assert!((0.23..0.25).contains(&impact), "{impact}");
    // Ball falling 0.27 m: 2.3 m/s onto a plate at rest.
    let v = m.impact_relative_velocity.unwrap();
    assert!((v - (2.0 * 9.81 * 0.27_f64).sqrt()).abs() < 0.05, "{v}");
    assert!(m.f_max >= config.ball.mass * 9.81);
    assert!(m.bti.unwrap() >= 0.0 && m.bti_contact.unwrap() >= 0.0);
    assert!(m.energy.unwrap().is_finite());
    assert!(m.loi.unwrap() > 0.0);
    let dri = m.dri.unwrap();
    assert!(dri > 0.0 && dri < 1.0);
    // A stiff hold bounces the ball: the contact flag sees it.
    assert!(m.bti_contact.unwrap() > 0.0);
    assert!(m.steady_state_time.is_some() && m.ball_on_plate);
    assert!(m.safety_stop.is_none());
    assert!(m.peak_normalised_torque.iter().all(|&p| p > 0.0 && p < 1.0));
}
