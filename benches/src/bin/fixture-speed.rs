//! Wall time of simulated catching runs on the fixture: 1.5 s of simulated time, 1 kHz control
//! (a joint-impedance hold, the cheapest controller, so the figure is the plant's), 10 kHz
//! physics, the ball dropped 0.27 m onto the plate. Prints median and worst wall time per run
//! over the runs, and the same figures for a single tick.
//!
//! `cargo run --release -p softcatch-benches --bin fixture-speed [runs]`

use std::time::Instant;

use softcatch_benches::Summary;
use softcatch_fixtures::scenario::JointHold;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

/// Simulated duration of one run, s.
const SIMULATED: f64 = 1.5;
/// Target wall time of one run, s.
const TARGET: f64 = 0.1;

fn main() {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse().expect("runs must be a whole number"))
        .unwrap_or(30);
    let ticks = (SIMULATED * 1000.0).round() as usize;
    let mut wall = Vec::with_capacity(runs);
    let mut tick_us = Vec::with_capacity(runs * ticks);
    let mut contact_ticks = 0;
    for seed in 0..runs as u64 {
        let config = PlantConfig {
            seed,
            ..PlantConfig::default()
        };
        let start = Instant::now();
        let mut plant = Plant::new(config).expect("default configuration is valid");
        let mut hold = JointHold::new(config.q0, config.limits);
        contact_ticks = 0;
        for _ in 0..ticks {
            let s = plant.observation().robot;
            let tau = hold.command(&s.q, &s.dq);
            let t0 = Instant::now();
            let obs = plant.step(Some(&tau));
            tick_us.push(t0.elapsed().as_secs_f64() * 1e6);
            contact_ticks += usize::from(obs.truth.in_contact);
            if obs.status != RunStatus::Running {
                eprintln!("run {seed} ended early: {:?}", obs.status);
                break;
            }
        }
        wall.push(start.elapsed().as_secs_f64());
    }
    let s = Summary::of(&wall).expect("at least one run");
    println!(
        "fixture-speed: {runs} runs of {SIMULATED} s simulated ({} physics steps/tick), ball in contact {contact_ticks} ticks",
        PlantConfig::default().substeps
    );
    println!(
        "wall time per run: median {:.2} ms, worst {:.2} ms, min {:.2} ms (target ≤ {:.0} ms): {}",
        s.median * 1e3,
        s.max * 1e3,
        s.min * 1e3,
        TARGET * 1e3,
        if s.max <= TARGET { "met" } else { "MISSED" }
    );
    let t = Summary::of(&tick_us).expect("at least one tick");
    println!(
        "one Plant::step (1 ms tick): median {:.1} µs, p99 {:.1} µs, worst {:.1} µs",
        t.median, t.p99, t.max
    );
}
