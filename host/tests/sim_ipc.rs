//! `softcatch sim --ipc` (feature `ipc`): the catch with the fixture, the controller and the
//! logger in three processes and the wrench, object and log data in shared memory gives the
//! in-process run's result, logs every tick, and a sensor bridge that stops publishing makes
//! the controller fault and hold without tripping the robot.
#![cfg(feature = "ipc")]

use std::process::Command;

use softcatch_shm::ipc::unique_test_prefix;

fn sim(extra: &[&str]) -> serde_json::Value {
    let out = std::env::temp_dir().join(format!("softcatch-sim-ipc-{}", std::process::id()));
    let prefix = unique_test_prefix();
    let o = Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["sim", "--json", "--no-plots", "--prefix", &prefix, "--out"])
        .arg(&out)
        .args(extra)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn the_channels_give_the_in_process_result() {
    let local = sim(&[]);
    let ipc = sim(&["--ipc"]);
    println!("in process: {local}\nipc: {ipc}");
    assert_eq!(ipc["final_phase"], "Hold");
    assert_eq!(ipc["fault"], serde_json::Value::Null);
    assert_eq!(ipc["safety_stop"], false);
    assert_eq!(ipc["ball_on_plate"], true);
    // Object and wrench times travel as integer nanoseconds, so the plans differ in the last
    // bits; the catch must not.
    for key in ["fmax_n", "loi_ns", "energy_j", "impact_rel_velocity_mps"] {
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
fn a_silent_sensor_bridge_makes_the_controller_hold() {
    let run = sim(&["--ipc", "--stop-wrench-after", "0.5"]);
    println!("{run}");
    assert_eq!(run["final_phase"], "Fault");
    let fault = run["fault"].as_str().unwrap();
    assert!(fault.contains("StaleWrench"), "{fault}");
    assert_eq!(
        run["safety_stop"], false,
        "the hold must not trip the robot"
    );
    let logger = run["logger"].as_str().unwrap();
    assert!(logger.contains("2000 records, 0 lost"), "{logger}");
}
