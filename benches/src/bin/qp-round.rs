//! `qp-round`: what one polish round costs per stage on this machine, the unit the planner's
//! work budget is counted in (`Settings::work_budget`: a polish round is 2 units).
//!
//! Records the benchmark drop of `qp-peers` at Δt = 1 ms (DESIGN §4; `--noisy` re-draws the
//! object estimate every tick with 2 mm / 20 mm/s noise, as `qp-peers`' perturbed sequence),
//! then re-solves tick 10's six axis problems warm from their own solutions, where one
//! polish round confirms the optimum: best of 20 batches of 200 solves. Then the plan time of
//! the whole sequence (the planner's own timing, six axes per tick; each tick's best of 5 runs):
//! median, p99 and max, the degraded plans, and per axis where the work went (polish rounds,
//! ADMM iterations, solves the warm-start check ended).
//!
//! Options: `--noisy`; `--no-warm-check` (plans without `Settings::warm_check`);
//! `--work-budget U` (the planner's shared budget, units); `--sequence-only` (record the
//! sequence and stop, for an instruction counter: wall clocks on a shared VM move by tens of
//! percent between runs, instruction counts do not). Pin it to one core:
//! `taskset -c 1 cargo run --release -p softcatch-benches --bin qp-round [-- --noisy]`, or count:
//! `valgrind --tool=callgrind --toggle-collect='*plan_with*' target/release/qp-round --noisy
//! --sequence-only` (instructions inside `Planner::plan_with` over the 294 ticks).

use std::time::Instant;

use softcatch_benches::replay::work_budget_arg;
use softcatch_benches::sequences::{CAPACITY, EstimateNoise, Scenario, TickRecord, run};
use softcatch_benches::{AXIS_NAMES, Summary};
use softcatch_core::qp::{AxisSolver, Settings};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let noisy = args.iter().any(|a| a == "--noisy");
    let mut scenario = Scenario::paper_drop("drop_1ms", 1e-3);
    scenario.planner.settings.warm_check = !args.iter().any(|a| a == "--no-warm-check");
    if let Some(i) = args.iter().position(|a| a == "--work-budget") {
        match work_budget_arg(args.get(i + 1)) {
            Ok(b) => scenario.planner.work_budget = b,
            Err(e) => {
                eprintln!("qp-round: {e}");
                std::process::exit(2);
            }
        }
    }
    if noisy {
        scenario.noise = Some(EstimateNoise {
            position_std: 0.002,
            velocity_std: 0.02,
            seed: 20_261_213,
        });
    }
    let mut ticks: Vec<TickRecord> = Vec::new();
    run(&scenario, true, |t| ticks.push(t));
    if args.iter().any(|a| a == "--sequence-only") {
        // One pass of the sequence and nothing else, for instruction counters (e.g. callgrind
        // with `--toggle-collect='*plan_with*'`).
        println!("{} ticks", ticks.len());
        return;
    }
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
    // Per tick, the best of 5 runs (a preemption of one run voted out).
    let mut best: Vec<f64> = ticks.iter().map(|t| t.plan_time * 1e6).collect();
    for _ in 0..4 {
        let mut k = 0;
        run(&scenario, false, |t| {
            if let Some(b) = best.get_mut(k) {
                *b = b.min(t.plan_time * 1e6);
            }
            k += 1;
        });
    }
    let Some(summary) = Summary::of(&best) else {
        eprintln!("qp-round: no plan times");
        std::process::exit(1);
    };
    println!(
        "plan time over the sequence (six axes, each tick's best of 5 runs): median {:.1} µs, \
         p99 {:.1} µs, max {:.1} µs (tick {})",
        summary.median,
        summary.p99,
        summary.max,
        best.iter().position(|&b| b == summary.max).unwrap_or(0)
    );
    // The slowest ticks and what their solves did.
    let mut order: Vec<usize> = (0..best.len()).collect();
    order.sort_by(|&a, &b| best[b].total_cmp(&best[a]));
    for &k in order.iter().take(8) {
        let work: Vec<String> = ticks[k]
            .plan
            .axes
            .iter()
            .map(|a| format!("{}/{}", a.polish_attempts, a.iterations))
            .collect();
        println!(
            "  tick {k:>3}: {:>7.1} µs, rounds/iterations {}",
            best[k],
            work.join(" ")
        );
    }
    // Degraded plans (a solve out of budget) and the longest run of them.
    let (mut degraded, mut run_len, mut longest) = (0, 0, 0);
    for t in &ticks {
        if t.plan.status == softcatch_core::plan::PlanStatus::Degraded {
            degraded += 1;
            run_len += 1;
            longest = longest.max(run_len);
        } else {
            run_len = 0;
        }
    }
    println!(
        "degraded plans: {degraded} of {} ticks, at most {longest} in a row",
        ticks.len()
    );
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
