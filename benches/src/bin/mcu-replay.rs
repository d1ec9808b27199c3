//! The core on an emulated Cortex-M7, checked against the host, with instruction counts.
//!
//! 1. Records the nominal 27 cm catch of each method on the fixture (`replay::record`) into
//!    `target/mcu-replay/recording.bin`.
//! 2. Builds the firmware `benches/mcu` (release, `thumbv7em-none-eabihf`, `-C
//!    target-cpu=cortex-m7`) with the recording embedded.
//! 3. Runs it in QEMU (`qemu-system-arm -M mps2-an500`, semihosting) with `-icount
//!    shift=10,sleep=off`: the virtual clock advances exactly 2¹⁰ ns per executed guest
//!    instruction and device reads see it exactly, so the board's 25 MHz timer read before and
//!    after each `step` gives that step's instructions (25.6 timer ticks per instruction, so
//!    the division recovers an exact integer; checked on every tick). The count is of guest
//!    instructions (Thumb-2, each counted once), not cycles: QEMU models no pipeline or memory
//!    timing.
//! 4. Replays the same recording on the host and compares every tick's phase, status and
//!    torque with the firmware's: the same code on the same inputs in IEEE-754 double
//!    precision, with the same `libm` for the transcendental functions (nalgebra's
//!    `libm-force`, set for the workspace), so they should agree to the bit, and do; the check
//!    allows round-off, |Δτ| ≤ 1e-9 Nm per joint, and reports the largest difference and the
//!    bit-identical ticks.
//!
//! Prints per method and phase the ticks and the median and worst instructions per step, with
//! the worst tick's index and what it did (its plan, polish rounds and iterations, from the
//! host's replay of that tick), then the firmware's sections, its stack high-water marks and
//! the catcher's size. `--json` prints one object instead. Exits 1 on a mismatch.
//!
//! Usage: `cargo run --release -p softcatch-benches --bin mcu-replay -- [--method M]…
//! [--planner-dt S] [--work-budget N] [--prime] [--json]` (methods `fp-ic`, `vm-ic`, `vm-vic`; all by default).
//! Needs `qemu-system-arm` and the `thumbv7em-none-eabihf` target.

use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};

use softcatch_benches::instructions::Counts;
use softcatch_benches::replay::{
    PHASES, Setup, TickTrace, encode, method_name, method_named, phase_index, record, replay,
    work_budget_arg,
};
use softcatch_core::catcher::{Method, Status};
use softcatch_replay::Recording;

/// QEMU's icount shift: 2^SHIFT ns of virtual time per instruction.
const SHIFT: u32 = 10;
/// The timer's period, ns (the MPS2's 25 MHz SYSCLK).
const TIMER_NS: f64 = 40.0;
/// The largest torque difference allowed between target and host, Nm.
const TORQUE_TOLERANCE: f64 = 1e-9;

fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("benches is inside the workspace")
        .to_path_buf()
}

fn target_dir() -> PathBuf {
    std::env::var_os("CARGO_TARGET_DIR").map_or_else(|| workspace().join("target"), PathBuf::from)
}

struct Args {
    methods: Vec<Method>,
    planner_dt: Option<f64>,
    work_budget: Option<u32>,
    prime: bool,
    json: bool,
}

fn parse_args() -> Result<Args, String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut out = Args {
        methods: Vec::new(),
        planner_dt: None,
        work_budget: None,
        prime: false,
        json: false,
    };
    let mut i = 0;
    while i < args.len() {
        match args[i].as_str() {
            "--method" => {
                i += 1;
                let m = args
                    .get(i)
                    .and_then(|m| method_named(m))
                    .ok_or("--method needs fp-ic, vm-ic or vm-vic".to_owned())?;
                if !out.methods.contains(&m) {
                    out.methods.push(m);
                }
            }
            "--planner-dt" => {
                i += 1;
                match args.get(i).and_then(|v| v.parse::<f64>().ok()) {
                    Some(dt) if dt > 0.0 => out.planner_dt = Some(dt),
                    _ => return Err("--planner-dt needs a period in seconds, e.g. 0.001".into()),
                }
            }
            "--work-budget" => {
                i += 1;
                out.work_budget = Some(work_budget_arg(args.get(i))?);
            }
            "--prime" => out.prime = true,
            "--json" => out.json = true,
            other => return Err(format!("unknown argument `{other}`")),
        }
        i += 1;
    }
    if out.methods.is_empty() {
        out.methods = vec![Method::FpIc, Method::VmIc, Method::VmVic];
    }
    Ok(out)
}

/// Builds the firmware with `recording` embedded; returns the ELF's path.
fn build_firmware(recording: &Path) -> Result<PathBuf, String> {
    let dir = workspace().join("benches/mcu");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let status = Command::new(cargo)
        .current_dir(&dir)
        .args(["build", "--release", "--locked"])
        .env("SOFTCATCH_REPLAY", recording)
        .env("CARGO_TARGET_DIR", target_dir())
        // The host build's flags are not the firmware's.
        .env_remove("RUSTFLAGS")
        .env_remove("CARGO_ENCODED_RUSTFLAGS")
        .status()
        .map_err(|e| format!("cargo does not run: {e}"))?;
    if !status.success() {
        return Err(format!("the firmware build failed ({status})"));
    }
    Ok(target_dir().join("thumbv7em-none-eabihf/release/softcatch-mcu"))
}

/// Runs the firmware in QEMU; returns its semihosting output.
fn run_qemu(elf: &Path) -> Result<String, String> {
    let out = Command::new("qemu-system-arm")
        .args(["-M", "mps2-an500", "-cpu", "cortex-m7"])
        .args(["-display", "none", "-monitor", "none", "-serial", "none"])
        .args(["-semihosting-config", "enable=on,target=native"])
        .args(["-icount", &format!("shift={SHIFT},sleep=off")])
        .arg("-kernel")
        .arg(elf)
        .output()
        .map_err(|e| {
            format!("qemu-system-arm does not run ({e}); install it (apt install qemu-system-arm)")
        })?;
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    if !out.status.success() {
        return Err(format!(
            "the firmware failed ({}):\n{}\n{}",
            out.status,
            stdout.lines().rev().take(5).collect::<Vec<_>>().join("\n"),
            String::from_utf8_lossy(&out.stderr)
        ));
    }
    Ok(stdout)
}

/// One tick as the firmware reported it.
struct TargetTick {
    instructions: u64,
    phase: usize,
    fault: bool,
    torque: [f64; 7],
}

/// What the firmware printed.
struct TargetRun {
    catches: Vec<(u32, Vec<TargetTick>)>,
    sections: Vec<(String, u64)>,
}

/// Timer ticks to instructions, refusing a reading that is not a whole number of them.
fn instructions(ticks: u64) -> Result<u64, String> {
    let n = ticks as f64 * TIMER_NS / f64::from(1u32 << SHIFT);
    let whole = n.round();
    if (n - whole).abs() > 0.1 {
        return Err(format!(
            "{ticks} timer ticks are {n:.3} instructions, not a whole number: is -icount \
             shift={SHIFT} in effect?"
        ));
    }
    Ok(whole as u64)
}

fn parse_target(text: &str) -> Result<TargetRun, String> {
    let mut run = TargetRun {
        catches: Vec::new(),
        sections: Vec::new(),
    };
    let mut overhead = None;
    for line in text.lines() {
        let mut f = line.split_whitespace();
        let bad = || format!("unreadable firmware line `{line}`");
        match f.next() {
            Some("C") => {
                let t: u64 = f.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
                overhead = Some(instructions(t)?);
            }
            Some("B") => {
                let code: u32 = f.next().and_then(|t| t.parse().ok()).ok_or_else(bad)?;
                run.catches.push((code, Vec::new()));
            }
            Some("T") => {
                let v: Vec<&str> = f.collect();
                if v.len() != 11 {
                    return Err(bad());
                }
                let num = |s: &str| s.parse::<u64>().map_err(|_| bad());
                let ticks = num(v[1])?;
                let base = overhead.ok_or("no calibration line before the ticks")?;
                let mut torque = [0.0; 7];
                for (t, s) in torque.iter_mut().zip(&v[4..]) {
                    *t = f64::from_bits(u64::from_str_radix(s, 16).map_err(|_| bad())?);
                }
                let tick = TargetTick {
                    instructions: instructions(ticks)?.saturating_sub(base),
                    phase: num(v[2])? as usize,
                    fault: num(v[3])? != 0,
                    torque,
                };
                run.catches.last_mut().ok_or_else(bad)?.1.push(tick);
            }
            Some("S") => {
                for kv in f {
                    let (k, v) = kv.split_once('=').ok_or_else(bad)?;
                    run.sections
                        .push((k.to_owned(), v.parse().map_err(|_| bad())?));
                }
            }
            Some("E") => return Err(format!("the firmware reported: {line}")),
            _ => {}
        }
    }
    if run.sections.is_empty() {
        return Err("the firmware did not finish (no `S` line)".to_owned());
    }
    Ok(run)
}

/// The comparison of one catch.
struct Compared {
    max_torque_diff: f64,
    identical_ticks: usize,
    mismatches: Vec<String>,
}

fn compare(host: &[TickTrace], target: &[TargetTick]) -> Compared {
    let mut c = Compared {
        max_torque_diff: 0.0,
        identical_ticks: 0,
        mismatches: Vec::new(),
    };
    if host.len() != target.len() {
        c.mismatches.push(format!(
            "{} ticks on the host, {} on the target",
            host.len(),
            target.len()
        ));
    }
    for (k, (h, t)) in host.iter().zip(target).enumerate() {
        // A NaN on either side is a difference of its own, larger than any other.
        let diff = h
            .output
            .torque
            .iter()
            .zip(&t.torque)
            .map(|(a, b)| (a - b).abs())
            .map(|d| if d.is_nan() { f64::INFINITY } else { d })
            .fold(0.0, f64::max);
        let same_bits = h
            .output
            .torque
            .iter()
            .zip(&t.torque)
            .all(|(a, b)| a.to_bits() == b.to_bits());
        c.identical_ticks += usize::from(same_bits);
        c.max_torque_diff = c
            .max_torque_diff
            .max(if diff.is_nan() { f64::INFINITY } else { diff });
        let host_fault = h.status != Status::Nominal;
        if phase_index(h.output.phase) != t.phase
            || host_fault != t.fault
            || diff > TORQUE_TOLERANCE
        {
            c.mismatches.push(format!(
                "tick {k}: host {:?}/{} τ {:?}, target phase {} fault {} τ {:?}",
                h.output.phase,
                if host_fault { "fault" } else { "nominal" },
                h.output.torque.as_slice(),
                t.phase,
                t.fault,
                t.torque
            ));
        }
    }
    c
}

fn main() -> ExitCode {
    let args = match parse_args() {
        Ok(a) => a,
        Err(e) => {
            eprintln!("mcu-replay: {e}");
            return ExitCode::from(2);
        }
    };
    match run(&args) {
        Ok(true) => ExitCode::SUCCESS,
        Ok(false) => ExitCode::FAILURE,
        Err(e) => {
            eprintln!("mcu-replay: {e}");
            ExitCode::FAILURE
        }
    }
}

fn run(args: &Args) -> Result<bool, String> {
    let setups: Vec<Setup> = args
        .methods
        .iter()
        .map(|&method| Setup {
            method,
            planner_dt: args.planner_dt,
            work_budget: args.work_budget,
            prime: args.prime,
            wait: false,
            warm_up: true,
        })
        .collect();
    let recorded: Vec<_> = setups.iter().map(record).collect();
    let bytes = encode(&recorded);
    let dir = target_dir().join("mcu-replay");
    std::fs::create_dir_all(&dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let path = dir.join("recording.bin");
    std::fs::write(&path, &bytes).map_err(|e| format!("{}: {e}", path.display()))?;
    let elf = build_firmware(&path)?;
    let started = std::time::Instant::now();
    let text = run_qemu(&elf)?;
    let emulated_s = started.elapsed().as_secs_f64();
    std::fs::write(dir.join("qemu.txt"), &text).map_err(|e| e.to_string())?;
    let target = parse_target(&text)?;

    let recording = Recording::parse(&bytes).map_err(|e| e.to_string())?;
    let model = recording.model().map_err(|e| e.to_string())?;
    let mut ok = target.catches.len() == setups.len();
    let mut report = serde_json::Map::new();
    if !args.json {
        println!(
            "mcu-replay: the nominal 27 cm catch on QEMU mps2-an500 (Cortex-M7, FPv5-D16), \
             -icount shift={SHIFT}: guest instructions per Catcher::step; {emulated_s:.1} s \
             emulated"
        );
        println!(
            "{:<7} {:<10} {:>6} {:>13} {:>13} {:>6}  worst tick",
            "method", "phase", "ticks", "median instr", "max instr", "tick"
        );
    }
    for (catch, (code, ticks)) in recording.catches().zip(&target.catches) {
        let name = method_name(catch.method);
        if *code != softcatch_replay::method_code(catch.method) {
            return Err(format!("the firmware replayed method {code} for {name}"));
        }
        let host = replay(catch, model.clone()).map_err(|e| e.to_string())?;
        let cmp = compare(&host, ticks);
        ok &= cmp.mismatches.is_empty();
        let mut phases = serde_json::Map::new();
        for (p, (_, phase)) in PHASES.iter().enumerate() {
            let in_phase: Vec<(u64, usize)> = ticks
                .iter()
                .enumerate()
                .filter(|(k, _)| {
                    host.get(*k)
                        .is_some_and(|h| phase_index(h.phase_before) == p)
                })
                .map(|(k, t)| (t.instructions, k))
                .collect();
            let count = in_phase.len();
            let Some(Counts {
                median,
                max,
                max_tick: k,
            }) = Counts::of(in_phase)
            else {
                continue;
            };
            let cause = host[k].describe();
            if args.json {
                phases.insert(
                    (*phase).to_owned(),
                    serde_json::json!({
                        "ticks": count,
                        "median_instructions": median,
                        "max_instructions": max,
                        "max_instructions_tick": k,
                        "max_instructions_cause": cause,
                    }),
                );
            } else {
                println!(
                    "{name:<7} {phase:<10} {:>6} {median:>13} {max:>13} {:>6}  {cause}",
                    count,
                    format!("@{k}")
                );
            }
        }
        if args.json {
            report.insert(
                name.to_owned(),
                serde_json::json!({
                    "phases": phases,
                    "max_torque_difference_nm": cmp.max_torque_diff,
                    "bit_identical_ticks": cmp.identical_ticks,
                    "ticks": ticks.len(),
                    "mismatches": cmp.mismatches.len(),
                }),
            );
        } else {
            println!(
                "{name:<7} outputs: {} of {} ticks bit-identical to the host, max |Δτ| = \
                 {:.1e} Nm (allowed {TORQUE_TOLERANCE:.0e}); {} mismatches",
                cmp.identical_ticks,
                ticks.len(),
                cmp.max_torque_diff,
                cmp.mismatches.len()
            );
        }
        for m in cmp.mismatches.iter().take(5) {
            eprintln!("mcu-replay: {name}: {m}");
        }
    }
    if args.json {
        let sections: serde_json::Map<String, serde_json::Value> = target
            .sections
            .iter()
            .map(|(k, v)| (k.clone(), (*v).into()))
            .collect();
        report.insert("memory_bytes".to_owned(), sections.into());
        report.insert("icount_shift".to_owned(), SHIFT.into());
        report.insert("ok".to_owned(), ok.into());
        println!("{}", serde_json::Value::Object(report));
    } else {
        let line: Vec<String> = target
            .sections
            .iter()
            .map(|(k, v)| format!("{k} {v} B ({:.1} KiB)", *v as f64 / 1024.0))
            .collect();
        println!("firmware: {}", line.join(", "));
    }
    if target.catches.len() != setups.len() {
        eprintln!(
            "mcu-replay: the firmware replayed {} of {} catches",
            target.catches.len(),
            setups.len()
        );
    }
    Ok(ok)
}
