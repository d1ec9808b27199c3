//! Instances of the velocity-matching QP for cross-checks: closed-loop catching sequences and
//! seeded random box-QPs of the same structure.

use rand::Rng;
use softcatch_benches::sequences::{AxisRecord, EstimateNoise, Scenario, run};
use softcatch_core::qp::{AxisConfig, AxisLimits, AxisSolver, Settings, Weights};

/// Horizon capacity of the test solvers.
pub const CAPACITY: usize = 512;

/// A solver with the default settings but a generous iteration cap (4000), for instances
/// solved cold where the test is about the answer rather than the time.
pub fn patient_solver(config: AxisConfig) -> Box<AxisSolver<CAPACITY>> {
    let settings = Settings {
        max_iter: 4000,
        ..Settings::default()
    };
    Box::new(AxisSolver::new(config, settings).expect("valid test configuration"))
}

/// Problems recorded from closed-loop catches with random drop heights (0.15–0.45 m), lateral
/// offsets (±5 cm), initial EE velocities (±0.3 m/s), half of them with the noisy object
/// estimate; every `stride`-th tick, the three translational axes.
pub fn closed_loop(
    rng: &mut impl Rng,
    scenarios: usize,
    stride: usize,
) -> Vec<(String, AxisRecord)> {
    let mut out = Vec::new();
    for i in 0..scenarios {
        let mut sc = Scenario::paper_drop(&format!("closed-loop {i}"), 1e-3);
        sc.drop_height = rng.random_range(0.15..0.45);
        sc.offset = [rng.random_range(-0.05..0.05), rng.random_range(-0.05..0.05)];
        sc.initial_velocity = [
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
            rng.random_range(-0.3..0.3),
        ];
        if i % 2 == 1 {
            sc.noise = Some(EstimateNoise {
                position_std: 0.002,
                velocity_std: 0.02,
                seed: rng.random(),
            });
        }
        let mut n = 0;
        run(&sc, true, |tick| {
            if n % stride == 0 {
                for (axis, rec) in tick.axes.into_iter().take(3).enumerate() {
                    out.push((format!("{} tick {n} axis {axis}", sc.name), rec));
                }
            }
            n += 1;
        });
    }
    out
}

/// A random feasible instance (its `solution` empty): random weights (α > 0, 0 ≤ γ ≤ β), Δt, horizon, limits,
/// references, and an initial state from which the box can be respected (the stopping distance
/// fits inside the margin to the nearer bound).
pub fn random_box_qp(rng: &mut impl Rng) -> AxisRecord {
    random_box_qp_with_noise(rng, 0.0)
}

/// As [`random_box_qp`], with white noise of amplitude `noise` (m/s on v_o, noise/5 m on p_o)
/// added to the references each step.
pub fn random_box_qp_with_noise(rng: &mut impl Rng, noise: f64) -> AxisRecord {
    let beta = rng.random_range(0.0..2.0);
    let weights = Weights {
        alpha: rng.random_range(0.01..1.0),
        beta,
        gamma: rng.random_range(0.0..=beta),
    };
    let dt = rng.random_range(5e-4..5e-3);
    let limits = AxisLimits {
        position_min: rng.random_range(-0.5..0.2),
        position_max: rng.random_range(0.4..1.0),
        velocity_max: rng.random_range(0.2..2.0),
        acceleration_max: rng.random_range(1.0..20.0),
    };
    let config = AxisConfig {
        weights,
        limits,
        dt,
    };
    let t = rng.random_range(1..=250);
    // Start inside the box, moving no faster towards the nearer bound ahead than lets the
    // robot stop before it (stopping distance v²/2a plus two steps of margin).
    let margin = 2.0 * dt * limits.velocity_max;
    let p0 = rng.random_range(limits.position_min + margin..limits.position_max - margin);
    let up = rng.random_bool(0.5);
    let room = if up {
        limits.position_max - p0
    } else {
        p0 - limits.position_min
    } - margin;
    let v_stop = (2.0 * limits.acceleration_max * room.max(0.0)).sqrt();
    let speed = rng.random_range(0.0..=limits.velocity_max.min(v_stop));
    let v0 = if up { speed } else { -speed };
    // References: a constant-acceleration flight (like a thrown or falling object) with an
    // optional white-noise component.
    let mut vo = Vec::with_capacity(t);
    let mut po = Vec::with_capacity(t);
    let (mut pr, mut vr) = (rng.random_range(-0.5..1.5), rng.random_range(-3.0..3.0));
    let acc = rng.random_range(-10.0..10.0);
    let mut jitter = |scale: f64| {
        if noise > 0.0 {
            rng.random_range(-scale..scale)
        } else {
            0.0
        }
    };
    for _ in 0..t {
        vo.push(vr + jitter(noise));
        pr += dt * vr;
        vr += dt * acc;
        po.push(pr + jitter(noise / 5.0));
    }
    AxisRecord {
        config,
        position: p0,
        velocity: v0,
        object_velocity: vo,
        object_position: po,
        solution: Vec::new(),
    }
}
