//! `qp-round`: what one polish round costs per stage on this machine, the unit the planner's
//! work budget is counted in (`Settings::work_budget`: a polish round is 2 units).
//!
//! Records the benchmark drop of `qp-peers` at Δt = 1 ms (DESIGN §4; `--noisy` re-draws the
//! object estimate every tick with 2 mm / 20 mm/s noise, as `qp-peers`' perturbed sequence),
//! then re-solves tick 10's six axis problems warm from their own solutions, where one
//! polish round confirms the optimum: best of 20 batches of 200 solves. It also prints the
//! median plan time of the whole sequence, best of 5 runs (the planner's own timing, six
//! axes per tick; `--no-warm-check` plans without `Settings::warm_check`). Pin it to one core:
//! `taskset -c 1 cargo run --release -p softcatch-benches --bin qp-round [-- --noisy]`.

use std::time::Instant;

use softcatch_benches::sequences::{CAPACITY, EstimateNoise, Scenario, TickRecord, run};
use softcatch_core::qp::{AxisSolver, Settings};

const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let noisy = args.iter().any(|a| a == "--noisy");
    let mut scenario = Scenario::paper_drop("drop_1ms", 1e-3);
    scenario.planner.settings.warm_check = !args.iter().any(|a| a == "--no-warm-check");
    if noisy {
        scenario.noise = Some(EstimateNoise {
            position_std: 0.002,
            velocity_std: 0.02,
            seed: 20_261_213,
        });
    }
    let mut ticks: Vec<TickRecord> = Vec::new();
    run(&scenario, true, |t| ticks.push(t));
    let Some(tick) = ticks.get(10) else {
        eprintln!("qp-round: the sequence ended before tick 10");
        std::process::exit(1);
    };
    println!(
        "qp-round: tick 10 of the 27 cm drop at 1 ms{}, each axis re-solved warm",
        if noisy { " (noisy estimate)" } else { "" }
    );
    println!(
        "{:<4} {:>5} {:>12} {:>8} {:>16}",
        "axis", "T", "µs / solve", "rounds", "ns / stage·round"
    );
    for (name, a) in AXIS_NAMES.iter().zip(&tick.axes) {
        let Ok(mut solver) = AxisSolver::<CAPACITY>::new(a.config, Settings::default()) else {
            eprintln!("qp-round: axis {name}: the recorded configuration is refused");
            std::process::exit(1);
        };
        solver.solve(&a.data());
        let (batch, mut best, mut rounds) = (200, f64::MAX, 0);
        for _ in 0..20 {
            rounds = 0;
            let start = Instant::now();
            for _ in 0..batch {
                solver.shift(0);
                rounds += solver.solve(&a.data()).polish_attempts;
            }
            best = best.min(start.elapsed().as_secs_f64() * 1e6 / f64::from(batch));
        }
        let per_solve = f64::from(rounds) / f64::from(batch);
        let t = a.object_velocity.len();
        println!(
            "{name:<4} {t:>5} {best:>12.2} {per_solve:>8.2} {:>16.1}",
            best * 1e3 / t as f64 / per_solve.max(1.0)
        );
    }
    let mut best = f64::MAX;
    for _ in 0..5 {
        let mut us = Vec::new();
        run(&scenario, false, |t| us.push(t.plan_time * 1e6));
        us.sort_by(f64::total_cmp);
        if let Some(&m) = us.get(us.len() / 2) {
            best = best.min(m);
        }
    }
    println!("plan median over the sequence (six axes, best of 5 runs): {best:.1} µs");
    // Where the sequence's work went, per axis: polish rounds, ADMM iterations, and solves the
    // warm-start check ended (solved without a polish or an iteration).
    println!(
        "{:<4} {:>8} {:>10} {:>12}",
        "axis", "rounds", "iterations", "warm solves"
    );
    for (i, name) in AXIS_NAMES.iter().enumerate() {
        let infos = || ticks.iter().map(move |t| t.plan.axes[i]);
        let rounds: u32 = infos().map(|a| a.polish_attempts).sum();
        let iterations: u32 = infos().map(|a| a.iterations).sum();
        let warm = infos()
            .filter(|a| a.status.is_solved() && a.polish_attempts == 0 && a.iterations == 0)
            .count();
        println!("{name:<4} {rounds:>8} {iterations:>10} {warm:>12}");
    }
}
