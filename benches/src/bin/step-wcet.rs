//! Wall time of one `Catcher::step` call in closed loop on the fixture, per method and per
//! phase: full simulated catches of the 27 cm drop of a 0.5 kg ball (`PlantConfig::default()`,
//! the sensor seed and the ball's start varied by up to ±1 cm across repetitions), repeated
//! until each method has at least 10⁵ timed calls. Each call is timed with `Instant` and filed
//! under the phase the catcher was in when the tick began; the plant's step and the building of
//! the tick input stay outside the timed region. One whole catch per method runs first, untimed,
//! as a warm-up (caches, branch predictors, page faults of the planner's working memory).
//!
//! Prints per method and phase: ticks, median, p99, p99.9 and worst µs and the worst as a share
//! of the ~300 µs budget of a Franka control callback, with the number of calls over 1 ms (on a
//! shared machine, preemptions rather than the code); the worst tick median: for each tick
//! index of a catch the median over the catches, the largest over the tick indices (the
//! costliest tick of a catch, e.g. the cold first plan, with a preemption of one catch's tick
//! voted out); and `size_of::<Catcher>()`. With `--json` it prints one JSON object instead:
//! `{"fp-ic":{"idle":{"median_us":..,"p99_us":..,"p999_us":..,"max_us":..,
//! "worst_tick_median_us":..,"worst_tick_index":..,"ticks":..},..},.., "catcher_bytes":..}` (phase keys `idle`,
//! `precatch`, `postcatch`, `hold`, `fault`; a phase that was never timed is left out).
//!
//! The worst case on a shared, non-real-time machine is the scheduler's as much as the code's:
//! run it pinned to one core, e.g.
//! `taskset -c 0 cargo run --release -p softcatch-benches --bin step-wcet [--json] [--planner-dt S]`
//! (`--planner-dt` overrides the catcher's planner step, s; the JSON then says `planner_dt_s`;
//! `--work-budget N` the planner's work budget, `PlannerConfig::work_budget`, and the JSON says
//! `work_budget`).
//! `--prime`: the arm waits 50 ms at rest before each release with the nominal release point
//! announced (`CatcherConfig::expected_release`), so the catcher plans the catch in Idle; those
//! Idle ticks are timed too (the JSON says `primed`). `--wait`: the same wait with nothing
//! announced, as on a real arm, where Idle lasts until the release (the JSON says `waited`).
//! `--no-warm-up` turns off the Idle ticks' warm-ups (`CatcherConfig::warm_up`; the JSON
//! says `warm_up`), which only run where the arm waits.
//!
//! `--instructions` adds exact figures beside the wall clock: the nominal catch of each method
//! (`PlantConfig::default()`, the catch `mcu-replay` runs on the emulated Cortex-M7) is replayed
//! under Valgrind's callgrind (`softcatch_benches::instructions`), and each phase gets the
//! median and the worst instruction count of `step`, with the worst tick's index and what it
//! did (its plan, polish rounds and ADMM iterations); in the JSON `median_instructions`,
//! `max_instructions`, `max_instructions_tick` and `max_instructions_cause`. Identical from run
//! to run for the same binary.

use std::collections::BTreeMap;
use std::time::Instant;

use nalgebra::Vector3;
use softcatch_benches::Summary;
use softcatch_benches::instructions::{Counts, count_calls, valgrind_available};
use softcatch_benches::replay::{
    METHODS, PHASES, Setup, closed_loop, encode, method_named, phase_index, record, replay,
    work_budget_arg,
};
use softcatch_core::catcher::{Catcher, CatcherConfig};
use softcatch_fixtures::{PlantConfig, RunStatus};
use softcatch_replay::Recording;

/// Timed calls per method, at least.
const MIN_TICKS: usize = 100_000;
/// The FCI callback budget, µs.
const BUDGET_US: f64 = 300.0;
/// A call this slow was most likely preempted (the planner's solves stay well below), µs.
const SLOW_US: f64 = 1000.0;

/// The plant for repetition `rep`: sensor seed `rep`, ball start moved by up to ±1 cm in x and y.
fn plant_config(rep: usize) -> PlantConfig {
    let base = PlantConfig::default();
    // A low-discrepancy walk over the ±1 cm square, so that neighbouring repetitions differ.
    let golden = 0.618_033_988_749_894_9;
    let u = (rep as f64 * golden).fract();
    let v = (rep as f64 * golden * golden).fract();
    let mut ball0 = base.ball0;
    ball0.position += Vector3::new(0.02 * u - 0.01, 0.02 * v - 0.01, 0.0);
    PlantConfig {
        seed: rep as u64,
        ball0,
        ..base
    }
}

/// Timings of one phase: every call's µs, and the calls by tick index within a catch.
#[derive(Default)]
struct PhaseTimes {
    all: Vec<f64>,
    by_tick: BTreeMap<usize, Vec<f64>>,
}

impl PhaseTimes {
    fn push(&mut self, tick: usize, us: f64) {
        self.all.push(us);
        self.by_tick.entry(tick).or_default().push(us);
    }

    /// The largest median over the tick indices seen in at least half of the catches, and its
    /// tick index (from the start of the catch, the wait before a primed release included).
    fn worst_tick_median(&self, catches: usize) -> Option<(usize, f64)> {
        self.by_tick
            .iter()
            .filter(|(_, v)| 2 * v.len() >= catches)
            .filter_map(|(&k, v)| Summary::of(v).map(|s| (k, s.median)))
            .reduce(|a, b| if b.1 > a.1 { b } else { a })
    }
}

/// One catch; pushes the µs of each `step` into `us[phase at the start of the tick]` if timed.
/// Returns the final plant status.
fn run(setup: &Setup, rep: usize, us: &mut [PhaseTimes; 5], timed: bool) -> RunStatus {
    closed_loop(setup, plant_config(rep), |k, catcher, tick, out| {
        let phase = catcher.phase();
        let t0 = Instant::now();
        catcher.step(tick, out);
        let dt = t0.elapsed();
        if timed {
            us[phase_index(phase)].push(k, dt.as_secs_f64() * 1e6);
        }
    })
}

/// `--count-child`: replays the nominal catch of `setup` through `counted_step` and prints one
/// line per tick, `index<TAB>phase index<TAB>what it did`. Run under callgrind by [`counts`].
fn count_child(setup: &Setup) {
    let bytes = encode(&[record(setup)]);
    let recording = Recording::parse(&bytes).expect("a recording just written parses");
    let model = recording.model().expect("the recorded model builds");
    let catch = recording.catches().next().expect("one catch");
    let traces = replay(catch, model).expect("the recorded ticks decode");
    for (k, t) in traces.iter().enumerate() {
        println!("{k}\t{}\t{}", phase_index(t.phase_before), t.describe());
    }
}

/// Per phase of one nominal catch: each tick's instructions, with its index and description.
type PhaseCounts = [Vec<(u64, usize, String)>; 5];

/// The nominal catch of `setup` replayed under callgrind: per phase, each tick's instructions.
fn counts(setup: &Setup, name: &str) -> Result<PhaseCounts, String> {
    let exe = std::env::current_exe().map_err(|e| e.to_string())?;
    let mut args = vec!["--count-child".to_owned(), name.to_owned()];
    if let Some(dt) = setup.planner_dt {
        args.extend(["--planner-dt".to_owned(), dt.to_string()]);
    }
    if let Some(b) = setup.work_budget {
        args.extend(["--work-budget".to_owned(), b.to_string()]);
    }
    if setup.prime {
        args.push("--prime".to_owned());
    }
    if setup.wait {
        args.push("--wait".to_owned());
    }
    if !setup.warm_up {
        args.push("--no-warm-up".to_owned());
    }
    let dir = std::env::temp_dir().join(format!("step-wcet-{}-{name}", std::process::id()));
    let (stdout, calls) = count_calls(&exe, &args, &dir)?;
    let lines: Vec<&str> = stdout.lines().collect();
    if lines.len() != calls.len() {
        return Err(format!(
            "{} ticks replayed but {} calls counted",
            lines.len(),
            calls.len()
        ));
    }
    let mut out: PhaseCounts = Default::default();
    for (line, n) in lines.iter().zip(calls) {
        let mut f = line.splitn(3, '\t');
        let (Some(k), Some(p), Some(what)) = (f.next(), f.next(), f.next()) else {
            return Err(format!("bad replay line `{line}`"));
        };
        let (k, p): (usize, usize) = (
            k.parse().map_err(|_| format!("bad tick in `{line}`"))?,
            p.parse().map_err(|_| format!("bad phase in `{line}`"))?,
        );
        out.get_mut(p)
            .ok_or_else(|| format!("bad phase in `{line}`"))?
            .push((n, k, what.to_owned()));
    }
    Ok(out)
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let json = args.iter().any(|a| a == "--json");
    let planner_dt = match args.iter().position(|a| a == "--planner-dt") {
        Some(i) => match args.get(i + 1).and_then(|v| v.parse::<f64>().ok()) {
            Some(dt) if dt > 0.0 => Some(dt),
            _ => {
                eprintln!("step-wcet: --planner-dt needs a period in seconds, e.g. 0.001");
                std::process::exit(2);
            }
        },
        None => None,
    };
    let planner_dt_used = planner_dt.unwrap_or(CatcherConfig::default().planner.dt);
    let work_budget = match args.iter().position(|a| a == "--work-budget") {
        Some(i) => match work_budget_arg(args.get(i + 1)) {
            Ok(b) => Some(b),
            Err(e) => {
                eprintln!("step-wcet: {e}");
                std::process::exit(2);
            }
        },
        None => None,
    };
    let work_budget_used = work_budget.unwrap_or(CatcherConfig::default().planner.work_budget);
    let prime = args.iter().any(|a| a == "--prime");
    let wait = args.iter().any(|a| a == "--wait");
    let warm_up = !args.iter().any(|a| a == "--no-warm-up");
    if let Some(i) = args.iter().position(|a| a == "--count-child") {
        let Some(method) = args.get(i + 1).and_then(|m| method_named(m)) else {
            eprintln!("step-wcet: --count-child needs a method (fp-ic, vm-ic, vm-vic)");
            std::process::exit(2);
        };
        count_child(&Setup {
            method,
            planner_dt,
            work_budget,
            prime,
            wait,
            warm_up,
        });
        return;
    }
    let instructions = args.iter().any(|a| a == "--instructions");
    if instructions && !valgrind_available() {
        eprintln!("step-wcet: --instructions needs valgrind (apt install valgrind)");
        std::process::exit(2);
    }
    let catcher_bytes = size_of::<Catcher>();
    let mut report = serde_json::Map::new();
    if !json {
        println!(
            "step-wcet: Catcher::step wall time on the fixture's 27 cm catch, ≥ {MIN_TICKS} \
             timed calls per method, planner step {:.0} ms, work budget {work_budget_used}{}; \
             Idle warm-ups {}; size_of::<Catcher>() = {catcher_bytes} bytes ({:.1} KiB)",
            planner_dt_used * 1e3,
            match (prime, wait) {
                (true, _) => ", primed during 50 ms at rest",
                (false, true) => ", after 50 ms at rest",
                _ => "",
            },
            if warm_up { "on" } else { "off" },
            catcher_bytes as f64 / 1024.0
        );
        println!(
            "{:<7} {:<10} {:>7} {:>10} {:>10} {:>10} {:>10} {:>8} {:>8} {:>13} {:>6}",
            "method",
            "phase",
            "ticks",
            "median µs",
            "p99 µs",
            "p99.9 µs",
            "max µs",
            "max/300",
            "> 1 ms",
            "worst tick µs",
            "tick"
        );
        if instructions {
            println!(
                "instructions: one nominal catch per method replayed under callgrind (Ir of \
                 Catcher::step, exact); worst tick by instructions named below each method"
            );
        }
    }
    for (method, name) in METHODS {
        let mut us: [PhaseTimes; 5] = Default::default();
        let setup = Setup {
            method,
            planner_dt,
            work_budget,
            prime,
            wait,
            warm_up,
        };
        let counted = if instructions {
            match counts(&setup, name) {
                Ok(c) => Some(c),
                Err(e) => {
                    eprintln!("step-wcet: {name}: instruction counts: {e}");
                    std::process::exit(1);
                }
            }
        } else {
            None
        };
        run(&setup, usize::MAX / 2, &mut us, false);
        let mut outcomes: BTreeMap<String, usize> = BTreeMap::new();
        let mut rep = 0;
        while us.iter().map(|p| p.all.len()).sum::<usize>() < MIN_TICKS {
            let status = run(&setup, rep, &mut us, true);
            *outcomes.entry(format!("{status:?}")).or_default() += 1;
            rep += 1;
        }
        let mut phases = serde_json::Map::new();
        let mut causes = Vec::new();
        for (p, ((_, phase), samples)) in PHASES.iter().zip(&us).enumerate() {
            let Some(s) = Summary::of(&samples.all) else {
                continue;
            };
            // The phase's counts, and what its worst tick did.
            let counted = counted.as_ref().and_then(|c| {
                let n = Counts::of(c[p].iter().map(|t| (t.0, t.1)))?;
                let what = c[p].iter().find(|t| t.1 == n.max_tick)?.2.as_str();
                Some((n, what))
            });
            let (worst_index, worst_tick) = samples
                .worst_tick_median(rep)
                .map_or((None, f64::NAN), |(k, us)| (Some(k), us));
            if let Some((n, what)) = counted {
                causes.push(format!(
                    "{name:<7} {phase:<10} instructions median {:>9}, max {:>9} @{}: {what}",
                    n.median, n.max, n.max_tick
                ));
            }
            if json {
                let mut entry = serde_json::json!({
                    "median_us": s.median,
                    "p99_us": s.p99,
                    "p999_us": s.p999,
                    "max_us": s.max,
                    "worst_tick_median_us": worst_tick,
                    "worst_tick_index": worst_index,
                    "ticks": s.count,
                });
                if let Some((n, what)) = counted {
                    entry["median_instructions"] = n.median.into();
                    entry["max_instructions"] = n.max.into();
                    entry["max_instructions_tick"] = n.max_tick.into();
                    entry["max_instructions_cause"] = what.into();
                }
                phases.insert((*phase).to_owned(), entry);
            } else {
                let slow = samples.all.iter().filter(|&&t| t > SLOW_US).count();
                println!(
                    "{name:<7} {phase:<10} {:>7} {:>10.2} {:>10.2} {:>10.2} {:>10.2} {:>7.1} % \
                     {slow:>8} {worst_tick:>13.2} {:>6}",
                    s.count,
                    s.median,
                    s.p99,
                    s.p999,
                    s.max,
                    100.0 * s.max / BUDGET_US,
                    worst_index.map_or("-".to_owned(), |k| format!("@{k}"))
                );
            }
        }
        if json {
            report.insert(name.to_owned(), serde_json::Value::Object(phases));
        } else {
            println!("{name:<7} {rep} catches, plant outcomes {outcomes:?}");
            for c in &causes {
                println!("  {c}");
            }
        }
    }
    if json {
        report.insert("catcher_bytes".to_owned(), catcher_bytes.into());
        report.insert("planner_dt_s".to_owned(), planner_dt_used.into());
        report.insert("work_budget".to_owned(), work_budget_used.into());
        report.insert("primed".to_owned(), prime.into());
        report.insert("waited".to_owned(), wait.into());
        report.insert("warm_up".to_owned(), warm_up.into());
        println!("{}", serde_json::Value::Object(report));
    }
}
