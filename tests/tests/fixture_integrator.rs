//! The fixture's integrator against a run with 10× finer physics steps (100 kHz), on the
//! standard drop caught by a joint hold: the documented error of the default 10 kHz plant.

use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::sensor::SensorParams;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

/// Per tick: ball position, joint positions, contact force on the ball, sensor F_z.
type Trace = Vec<([f64; 3], [f64; 7], f64, f64)>;

fn trace(substeps: u32, ticks: usize) -> Trace {
    let config = PlantConfig {
        substeps,
        sensor: SensorParams {
            force_noise: 0.0,
            torque_noise: 0.0,
            ..SensorParams::default()
        },
        ..PlantConfig::default()
    };
    let mut plant = Plant::new(config).unwrap();
    let mut hold = JointHold::new(config.q0, config.limits);
    let mut out = Vec::with_capacity(ticks);
    for _ in 0..ticks {
        let s = plant.observation().robot;
        let tau = hold.command(&s.q, &s.dq);
        let obs = plant.step(Some(&tau));
        assert_eq!(obs.status, RunStatus::Running);
        let b = obs.truth.ball.position;
        out.push((
            [b.x, b.y, b.z],
            obs.robot.q.into(),
            obs.truth.contact_force.norm(),
            obs.wrench.force.z,
        ));
    }
    out
}

fn max_diff(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn ten_khz_against_hundred_khz() {
    // 0.5 s: the fall (235 ms), the impact and the first rebound.
    let ticks = 500;
    let (coarse, fine) = (trace(10, ticks), trace(100, ticks));
    let (mut ball, mut q, mut peak_c, mut peak_f) = (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
    let mut sensor = 0.0_f64;
    for (c, f) in coarse.iter().zip(&fine) {
        ball = ball.max(max_diff(&c.0, &f.0));
        q = q.max(max_diff(&c.1, &f.1));
        peak_c = peak_c.max(c.2);
        peak_f = peak_f.max(f.2);
        sensor = sensor.max((c.3 - f.3).abs());
    }
    let peak_rel = (peak_c - peak_f).abs() / peak_f;
    println!(
        "10 kHz vs 100 kHz over {ticks} ms: ball position {ball:.2e} m, joints {q:.2e} rad, \
         peak contact force {peak_c:.1} vs {peak_f:.1} N ({peak_rel:.2e} relative), \
         sensor F_z worst tick {sensor:.2e} N"
    );
    assert!(peak_f > 50.0, "the ball must hit the plate: {peak_f}");
    // Documented bounds for the default plant (measured values are printed above).
    assert!(ball < 1e-3, "{ball:.3e}");
    assert!(q < 1e-4, "{q:.3e}");
    assert!(peak_rel < 0.02, "{peak_rel:.3e}");
    // At the impact the force rises by ~10⁵ N/s, so a contact onset shifted within one
    // 0.1 ms step moves a single tick's reading by several newtons.
    assert!(sensor < 0.05 * peak_f, "{sensor:.3e}");
}
