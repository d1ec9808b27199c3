//! Wall time of one `CartesianImpedance::compute` call in closed loop on the fixture: the
//! Panda at the catch pose driven to a target 5.4 cm away with the paper's 750 N/m, for each
//! damping design. Prints median, p99, p99.9 and worst µs over ≥ 10⁵ calls and the share of
//! the ~300 µs budget of a Franka control callback (the catcher adds the planner on top).
//!
//! `cargo run --release -p softcatch-benches --bin control-timing [runs]`

use std::time::Instant;

use nalgebra::Vector3;
use softcatch_benches::Summary;
use softcatch_core::Pose;
use softcatch_core::control::{
    CartesianImpedance, ControlStatus, ControllerConfig, DampingDesign, Gains, Target,
};
use softcatch_fixtures::ball::BallState;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

/// Ticks per run, 1 ms each.
const TICKS: usize = 3000;
/// A call this slow was interrupted, µs.
const SLOW_US: f64 = 50.0;
/// The FCI callback budget, µs.
const BUDGET_US: f64 = 300.0;

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("runs must be a whole number"))
        .unwrap_or(40);
    let plant_config = PlantConfig {
        ball0: BallState {
            position: Vector3::new(-3.0, -3.0, 100.0),
            ..BallState::default()
        },
        ..PlantConfig::default()
    };
    println!("control-timing: {runs} runs × {TICKS} ticks per damping design");
    for damping in [
        DampingDesign::ElementWise,
        DampingDesign::DoubleDiagonalisation,
    ] {
        let mut us = Vec::with_capacity(runs * TICKS);
        let mut not_nominal = 0;
        for run in 0..runs {
            let mut plant = Plant::new(PlantConfig {
                seed: run as u64,
                ..plant_config
            })
            .expect("valid configuration");
            let mut control = CartesianImpedance::new(ControllerConfig {
                damping,
                ..ControllerConfig::default()
            })
            .expect("valid configuration");
            let s0 = plant.observation().robot;
            let target = Target {
                pose: Pose::new(
                    s0.ee_pose.position + Vector3::new(0.03, -0.02, 0.04),
                    s0.ee_pose.orientation,
                ),
                posture: s0.q,
                ..Target::default()
            };
            let gains = Gains::default();
            for _ in 0..TICKS {
                let state = plant.observation().robot;
                let t0 = Instant::now();
                let out = control.compute(&state, &target, &gains);
                us.push(t0.elapsed().as_secs_f64() * 1e6);
                not_nominal += usize::from(out.status != ControlStatus::Nominal);
                let status = plant.step(Some(&out.torque)).status;
                assert_eq!(status, RunStatus::Running, "the robot stopped the run");
            }
        }
        let s = Summary::of(&us).expect("at least one call");
        // On a shared, non-real-time machine the worst case is the scheduler's; say how rare.
        let slow = us.iter().filter(|&&t| t > SLOW_US).count();
        println!(
            "{damping:?}: {} calls, median {:.2} µs, p99 {:.2} µs, p99.9 {:.2} µs, worst {:.2} µs \
             ({:.1} % of {BUDGET_US:.0} µs), {slow} calls over {SLOW_US:.0} µs; \
             {not_nominal} calls not nominal",
            s.count,
            s.median,
            s.p99,
            s.p999,
            s.max,
            100.0 * s.max / BUDGET_US
        );
    }
}
