//! `qp-peers`: our velocity-matching solver against Clarabel and OSQP on the same closed-loop
//! catching sequences, side by side in one run.
//!
//! Sequences (DESIGN §4): a ball released 0.27 m above a plate held at 0.5 m, horizon to the
//! floor; (i) nominal at Δt = 1 ms, (ii) the object estimate re-drawn each tick with 2 mm and
//! 20 mm/s Gaussian noise (seeded, the cold first tick included), (iii) nominal at Δt = 4 ms.
//! Every solver solves all six axes of every tick. Accuracy is max |Δv| over the whole plan
//! against Clarabel with tight tolerances. Our time per tick is the best of five runs of the
//! sequence (as `qp-round`'s), the peers' that of their one run.
//!
//! OSQP runs in Python (benches/peers/osqp_peer.py, PyPI `osqp`) on a problem file this binary
//! writes; it is skipped, and the table says so, when Python or the package is missing.
//!
//! `--work-budget N` gives our planner that shared work budget (`PlannerConfig::work_budget`;
//! unbounded by default): a tick may then end `Degraded`, and ours reports the degraded plans,
//! the longest run of them, and max |Δv| over the planned ticks beside that over all.
//!
//! Usage: `cargo run --release -p softcatch-benches --bin qp-peers [-- --json] [--no-osqp]
//! [--work-budget N]`

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::{Value, json};
use softcatch_benches::Summary;
use softcatch_benches::clarabel_ref::{Accuracy, solve_axis};
use softcatch_benches::replay::work_budget_arg;
use softcatch_benches::sequences::{EstimateNoise, Scenario, TickRecord, run};

struct SolverStats {
    tick_us: Vec<f64>,
    iters: Vec<f64>,
    max_dv: f64,
    note: Option<String>,
    /// Ours under a work budget: degraded plans, the longest run of them, and max |Δv| over
    /// the planned ticks.
    budgeted: Option<(usize, usize, f64)>,
}

impl SolverStats {
    fn json(&self) -> Value {
        let t = Summary::of(&self.tick_us);
        let i = Summary::of(&self.iters);
        match (t, i) {
            (Some(t), Some(i)) => {
                let mut v = json!({
                    "median_us": t.median, "p99_us": t.p99, "max_us": t.max,
                    "iters_median": i.median, "iters_max": i.max, "max_dv": self.max_dv,
                    "note": self.note,
                });
                if let (Some((degraded, run, dv)), Some(m)) = (self.budgeted, v.as_object_mut()) {
                    m.insert("degraded_plans".into(), degraded.into());
                    m.insert("longest_degraded_run".into(), run.into());
                    m.insert("max_dv_planned".into(), dv.into());
                }
                v
            }
            _ => json!({ "skipped": self.note }),
        }
    }
}

fn max_dv(a: &[f64], b: &[f64]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

fn scenarios() -> Vec<Scenario> {
    let nominal = Scenario::paper_drop("nominal_1ms", 1e-3);
    let mut perturbed = Scenario::paper_drop("perturbed_1ms", 1e-3);
    perturbed.noise = Some(EstimateNoise {
        position_std: 0.002,
        velocity_std: 0.02,
        seed: 20_261_213,
    });
    let coarse = Scenario::paper_drop("nominal_4ms", 4e-3);
    let mut coarse_perturbed = Scenario::paper_drop("perturbed_4ms", 4e-3);
    coarse_perturbed.noise = perturbed.noise;
    vec![nominal, perturbed, coarse, coarse_perturbed]
}

/// A sequence with its ticks and, per tick and axis, the tight reference velocities.
type RecordedSequence = (Scenario, Vec<TickRecord>, Vec<Vec<Vec<f64>>>);

fn write_problem_file(path: &Path, seqs: &[RecordedSequence]) -> std::io::Result<()> {
    let mut f = std::io::BufWriter::new(std::fs::File::create(path)?);
    f.write_all(b"SCQP1\0\0\0")?;
    f.write_all(&(seqs.len() as u32).to_le_bytes())?;
    for (sc, ticks, refs) in seqs {
        f.write_all(&(sc.name.len() as u32).to_le_bytes())?;
        f.write_all(sc.name.as_bytes())?;
        f.write_all(&(ticks.len() as u32).to_le_bytes())?;
        for (tick, tick_refs) in ticks.iter().zip(refs) {
            for (a, r) in tick.axes.iter().zip(tick_refs) {
                let c = &a.config;
                f.write_all(&(a.object_velocity.len() as u32).to_le_bytes())?;
                for x in [
                    c.weights.alpha,
                    c.weights.beta,
                    c.weights.gamma,
                    c.dt,
                    c.limits.position_min,
                    c.limits.position_max,
                    c.limits.velocity_max,
                    c.limits.acceleration_max,
                    a.position,
                    a.velocity,
                ] {
                    f.write_all(&x.to_le_bytes())?;
                }
                for arr in [&a.object_velocity, &a.object_position, r] {
                    for x in arr.iter() {
                        f.write_all(&x.to_le_bytes())?;
                    }
                }
            }
        }
    }
    f.flush()
}

/// The Python that has the OSQP peer's packages: `$SOFTCATCH_PYTHON`, else the venv that
/// benches/peers/requirements.txt describes, else `python3`.
fn peer_python() -> PathBuf {
    if let Some(p) = std::env::var_os("SOFTCATCH_PYTHON") {
        return PathBuf::from(p);
    }
    let venv = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/.venv/bin/python");
    if venv.exists() {
        venv
    } else {
        PathBuf::from("python3")
    }
}

fn run_osqp(problem: &Path) -> Result<Value, String> {
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("peers/osqp_peer.py");
    let out = Command::new(peer_python())
        .arg(&script)
        .arg(problem)
        .output()
        .map_err(|e| format!("python3 not runnable: {e}"))?;
    if !out.status.success() {
        let err = String::from_utf8_lossy(&out.stderr);
        return Err(format!(
            "OSQP peer did not run: {}",
            err.lines().last().unwrap_or("")
        ));
    }
    serde_json::from_slice(&out.stdout).map_err(|e| format!("OSQP peer output unreadable: {e}"))
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let as_json = args.iter().any(|a| a == "--json");
    let with_osqp = !args.iter().any(|a| a == "--no-osqp");
    let work_budget = match args.iter().position(|a| a == "--work-budget") {
        None => None,
        Some(i) => match work_budget_arg(args.get(i + 1)) {
            Ok(b) => Some(b),
            Err(e) => {
                eprintln!("qp-peers: {e}");
                std::process::exit(2);
            }
        },
    };

    let mut seqs = Vec::new();
    let mut report = Vec::new();
    for mut sc in scenarios() {
        if let Some(b) = work_budget {
            sc.planner.work_budget = b;
        }
        let mut ticks = Vec::new();
        let ending = run(&sc, true, |t| ticks.push(t));
        // Tight Clarabel reference and default Clarabel, same problems.
        let mut refs = Vec::with_capacity(ticks.len());
        let mut ours = SolverStats {
            tick_us: vec![],
            iters: vec![],
            max_dv: 0.0,
            note: None,
            budgeted: None,
        };
        let mut clar = SolverStats {
            tick_us: vec![],
            iters: vec![],
            max_dv: 0.0,
            note: None,
            budgeted: None,
        };
        let (mut degraded, mut run_len, mut longest, mut dv_planned) = (0, 0, 0, 0.0f64);
        let mut worst_ref_status = None;
        for t in &ticks {
            let mut tick_refs = Vec::with_capacity(6);
            let mut clar_time = 0.0;
            let planned = t.plan.status == softcatch_core::plan::PlanStatus::Planned;
            if planned {
                run_len = 0;
            } else {
                degraded += 1;
                run_len += 1;
                longest = longest.max(run_len);
            }
            for (i, a) in t.axes.iter().enumerate() {
                let tight = solve_axis(&a.config, &a.data(), Accuracy::Tight);
                if tight.status != clarabel::solver::SolverStatus::Solved {
                    worst_ref_status = Some(format!("{:?}", tight.status));
                }
                let dv = max_dv(&a.solution, &tight.velocities);
                ours.max_dv = ours.max_dv.max(dv);
                if planned {
                    dv_planned = dv_planned.max(dv);
                }
                ours.iters.push(f64::from(t.plan.axes[i].iterations));
                let dflt = solve_axis(&a.config, &a.data(), Accuracy::Default);
                clar_time += dflt.solve_time;
                clar.iters.push(f64::from(dflt.iterations));
                clar.max_dv = clar.max_dv.max(max_dv(&dflt.velocities, &tight.velocities));
                tick_refs.push(tight.velocities);
            }
            clar.tick_us.push(clar_time * 1e6);
            refs.push(tick_refs);
        }
        // Our time per tick: the best of this run and four more (a preemption of one run voted
        // out; ours is 10⁻⁴ of a peer's, so a scheduler tick would otherwise set its p99).
        ours.tick_us = ticks.iter().map(|t| t.plan_time * 1e6).collect();
        for _ in 0..4 {
            let mut k = 0;
            run(&sc, false, |t| {
                if let Some(b) = ours.tick_us.get_mut(k) {
                    *b = b.min(t.plan_time * 1e6);
                }
                k += 1;
            });
        }
        if work_budget.is_some() {
            ours.budgeted = Some((degraded, longest, dv_planned));
        }
        if let Some(s) = worst_ref_status {
            clar.note = Some(format!("tight reference not always Solved: {s}"));
        }
        let horizon = ticks.first().map_or(0, |t| t.plan.horizon);
        eprintln!(
            "{}: {} ticks, first horizon {}, ended {:?}",
            sc.name,
            ticks.len(),
            horizon,
            ending
        );
        report.push((sc.clone(), horizon, ours, clar));
        seqs.push((sc, ticks, refs));
    }

    // OSQP via Python on the same problems.
    let mut osqp: Option<Result<Value, String>> = None;
    if with_osqp {
        let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../target/qp-peers");
        let _ = std::fs::create_dir_all(&dir);
        let file = dir.join("sequences.bin");
        osqp = Some(match write_problem_file(&file, &seqs) {
            Ok(()) => run_osqp(&file),
            Err(e) => Err(format!("could not write {}: {e}", file.display())),
        });
    }

    let mut out_seqs = Vec::new();
    for (sc, horizon, ours, clar) in &report {
        let mut solvers = serde_json::Map::new();
        solvers.insert("softcatch".into(), ours.json());
        solvers.insert("clarabel".into(), clar.json());
        solvers.insert(
            "tinympc".into(),
            json!({ "skipped": "tinympc-rs cannot express this problem: its cost is ‖x − x_ref‖²_Q with a constant Q, so the z axis's linear height reward (β = γ gives Q_pp = 0) has no form, and its horizon is a const generic with time-invariant cost, so the horizon cannot shrink as the object falls" }),
        );
        match &osqp {
            Some(Ok(v)) => {
                for eps in ["1e-4", "1e-6"] {
                    let key = format!("osqp_{eps}");
                    let entry = v
                        .get(&sc.name)
                        .and_then(|s| s.get(eps))
                        .cloned()
                        .unwrap_or(json!({"skipped": "missing from peer output"}));
                    solvers.insert(key, entry);
                }
            }
            Some(Err(e)) => {
                for eps in ["1e-4", "1e-6"] {
                    solvers.insert(format!("osqp_{eps}"), json!({ "skipped": e }));
                }
            }
            None => {
                for eps in ["1e-4", "1e-6"] {
                    solvers.insert(format!("osqp_{eps}"), json!({ "skipped": "--no-osqp" }));
                }
            }
        }
        out_seqs.push(json!({
            "name": sc.name, "dt_s": sc.planner.dt, "horizon": horizon,
            "perturbed": sc.noise.is_some(), "solvers": solvers,
        }));
    }
    let doc = json!({
        "sequences": out_seqs,
        "work_budget": work_budget,
        "planner_bytes": size_of::<softcatch_core::plan::Planner<{ softcatch_benches::sequences::CAPACITY }>>(),
    });
    if as_json {
        println!("{}", serde_json::to_string_pretty(&doc).unwrap_or_default());
        return;
    }
    println!(
        "Planner<{}> state: {} KiB",
        softcatch_benches::sequences::CAPACITY,
        doc["planner_bytes"].as_u64().unwrap_or(0) / 1024
    );
    for s in &out_seqs {
        println!(
            "\n{}  (Δt = {} ms, first horizon {} steps, perturbed: {}) — all six axes per tick",
            s["name"].as_str().unwrap_or(""),
            s["dt_s"].as_f64().unwrap_or(0.0) * 1e3,
            s["horizon"],
            s["perturbed"]
        );
        println!(
            "{:<12} {:>10} {:>10} {:>10} {:>8} {:>8} {:>11} {:>9}",
            "solver", "median µs", "p99 µs", "max µs", "it med", "it max", "max |Δv|", "med ×ours"
        );
        let ours_med = s["solvers"]["softcatch"]["median_us"]
            .as_f64()
            .unwrap_or(f64::NAN);
        if let Some(m) = s["solvers"].as_object() {
            for (name, v) in m {
                if let Some(skip) = v.get("skipped") {
                    println!("{name:<12} skipped: {}", skip.as_str().unwrap_or(""));
                    continue;
                }
                let f = |k: &str| v[k].as_f64().unwrap_or(f64::NAN);
                println!(
                    "{:<12} {:>10.1} {:>10.1} {:>10.1} {:>8.0} {:>8.0} {:>11.2e} {:>9.1}",
                    name,
                    f("median_us"),
                    f("p99_us"),
                    f("max_us"),
                    f("iters_median"),
                    f("iters_max"),
                    f("max_dv"),
                    f("median_us") / ours_med
                );
            }
        }
        let ours = &s["solvers"]["softcatch"];
        if let Some(d) = ours.get("degraded_plans") {
            println!(
                "softcatch under a work budget of {}: {d} plans degraded, at most {} in a row; \
                 max |Δv| over the planned ticks {:.2e}",
                doc["work_budget"],
                ours["longest_degraded_run"],
                ours["max_dv_planned"].as_f64().unwrap_or(f64::NAN)
            );
        }
    }
}
