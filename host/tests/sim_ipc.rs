//! `softcatch sim --ipc` (feature `ipc`): the catch with the fixture, the controller and the
//! logger in three processes and the wrench, object and log data in shared memory gives the
//! in-process run's result and report (the same JSON fields, the same table), logs every tick,
//! and a sensor bridge that stops publishing makes the controller fault and hold without
//! tripping the robot.
#![cfg(feature = "ipc")]

use std::collections::BTreeSet;
use std::process::Command;

use softcatch_shm::ipc::unique_test_prefix;

/// What `sim --ipc` adds to `sim`'s JSON object.
const IPC_FIELDS: [&str; 4] = [
    "ipc_ticks",
    "controller_tick_median_us",
    "controller_tick_max_us",
    "logger",
];

/// `softcatch sim` with `extra` flags: its standard output.
fn sim_output(extra: &[&str]) -> String {
    let out = std::env::temp_dir().join(format!("softcatch-sim-ipc-{}", std::process::id()));
    let prefix = unique_test_prefix();
    let o = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["sim", "--no-plots", "--prefix", &prefix, "--out"])
        .arg(&out)
        .args(extra)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    String::from_utf8(o.stdout).unwrap()
}

fn sim(extra: &[&str]) -> serde_json::Value {
    let text = sim_output(&[&["--json"], extra].concat());
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("not one JSON object ({e}): {text}"))
}

fn keys(v: &serde_json::Value) -> BTreeSet<String> {
    v.as_object().unwrap().keys().cloned().collect()
}

/// The row labels of a table, in order (the title and the `wrote` lines left out).
fn labels(table: &str) -> Vec<String> {
    table
        .lines()
        .skip(1)
        .filter(|l| !l.starts_with("  wrote "))
        .map(|l| l.chars().take(30).collect::<String>().trim().to_owned())
        .collect()
}

#[test]
fn the_channels_give_the_in_process_result() {
    let local = sim(&[]);
    let ipc = sim(&["--ipc"]);
    println!("in process: {local}\nipc: {ipc}");
    let mut expected = keys(&local);
    expected.extend(IPC_FIELDS.map(str::to_owned));
    assert_eq!(
        keys(&ipc),
        expected,
        "sim --ipc --json has sim --json's fields"
    );
    assert_eq!(ipc["outcome"], "caught");
    assert_eq!(ipc["outcome_text"], local["outcome_text"]);
    assert_eq!(ipc["final_phase"], "Hold");
    assert_eq!(ipc["fault"], serde_json::Value::Null);
    assert_eq!(ipc["safety_stop"], false);
    assert_eq!(ipc["ball_on_plate"], true);
    assert_eq!(ipc["hold_s"], local["hold_s"]);
    assert_eq!(ipc["contact_declared_s"], local["contact_declared_s"]);
    // Object and wrench times travel as integer nanoseconds, so the plans differ in the last
    // bits; the catch must not.
    for key in [
        "fmax_n",
        "loi_ns",
        "energy_j",
        "impact_rel_velocity_mps",
        "plate_velocity_at_contact_mps",
        "predicted_rel_velocity_mps",
        "impact_forecast_worst_ratio",
    ] {
        let (a, b) = (local[key].as_f64().unwrap(), ipc[key].as_f64().unwrap());
        assert!(
            (a - b).abs() <= 0.01 * a.abs(),
            "{key}: in process {a}, ipc {b}"
        );
    }
    assert_eq!(ipc["ipc_ticks"], 2000);
    let logger = ipc["logger"].as_str().unwrap();
    assert!(logger.contains("2000 records, 0 lost"), "{logger}");
}

#[test]
fn the_table_is_sims_table_with_the_data_path_added() {
    let local = sim_output(&[]);
    let ipc = sim_output(&["--ipc"]);
    println!("in process:\n{local}\nipc:\n{ipc}");
    assert_eq!(ipc.lines().next(), local.lines().next(), "the same title");
    let first = ipc.lines().nth(1).unwrap_or_default();
    assert!(
        first.starts_with("  outcome ") && first.contains("caught and held (Hold at "),
        "{first}"
    );
    let mut expected = labels(&local);
    expected.extend(["channels", "controller tick", "logger"].map(str::to_owned));
    assert_eq!(labels(&ipc), expected);
    // Figures print as the table prints them, not as raw floats.
    let f_max = ipc
        .lines()
        .find_map(|l| l.strip_prefix("  F_max"))
        .map(str::trim)
        .unwrap_or_default();
    assert!(
        f_max.ends_with(" N") && f_max.split('.').nth(1).is_some_and(|d| d.len() == 3),
        "{f_max}"
    );
}

#[test]
fn a_silent_sensor_bridge_makes_the_controller_hold() {
    let run = sim(&["--ipc", "--stop-wrench-after", "1.5"]);
    println!("{run}");
    assert_eq!(run["final_phase"], "Fault");
    let fault = run["fault"].as_str().unwrap();
    assert!(fault.contains("StaleWrench"), "{fault}");
    assert_eq!(run["outcome"], "controller_fault");
    let words = run["outcome_text"].as_str().unwrap();
    assert!(
        words.starts_with("controller fault at 1.5") && words.contains("stale wrench"),
        "{words}"
    );
    assert_eq!(
        run["safety_stop"], false,
        "the hold must not trip the robot"
    );
    let logger = run["logger"].as_str().unwrap();
    assert!(logger.contains("2000 records, 0 lost"), "{logger}");
}
