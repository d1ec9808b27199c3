//! `softcatch run` against franka-sim, the MuJoCo FR3 serving libfranka's protocol (feature
//! `robot`; run under `fixtures/franka-sim/with-franka-sim`, which starts the simulator and
//! sets `SOFTCATCH_FRANKA_SIM`). One client at a time: the tests take a lock.
//!
//! (a) hold the start pose for 2 s, (b) a PreCatch run against a virtual falling object,
//! (c) a sensor stream that stops → the core's safe hold, no reflex, (d) a robot in reflex is
//! refused until recovery is asked for, (e) Ctrl-C finishes the motion cleanly.
#![cfg(feature = "robot")]

mod common;

use std::process::Stdio;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use common::{col, fake_wrench, logger, read_log, softcatch_realtime, temp_dir};
use softcatch_shm::ipc::unique_test_prefix;

static ONE_CLIENT: Mutex<()> = Mutex::new(());

fn sim_address() -> String {
    std::env::var("SOFTCATCH_FRANKA_SIM").unwrap_or_else(|_| {
        panic!(
            "SOFTCATCH_FRANKA_SIM is not set: run these tests under \
             fixtures/franka-sim/with-franka-sim"
        )
    })
}

struct Run {
    code: Option<i32>,
    report: serde_json::Value,
    stderr: String,
    header: Vec<String>,
    rows: Vec<Vec<f64>>,
}

/// When the stand-in sensor stops.
#[derive(Clone, Copy)]
enum Sensor {
    /// Publishes throughout.
    Live,
    /// Killed once the logger has written this many records of the catching loop (a sensor
    /// bridge that dies mid-run).
    DiesAfter(usize),
    /// Publishes throughout; `softcatch run` gets a SIGINT (Ctrl-C) after this many records.
    InterruptAfter(usize),
}

/// Whether the guarded process has exited (without reaping it).
fn exited(guard: &common::Guard) -> bool {
    let Some(child) = guard.0.as_ref() else {
        return true;
    };
    // /proc/PID/stat's third field is the state; Z is a zombie (exited, not yet reaped).
    std::fs::read_to_string(format!("/proc/{}/stat", child.id()))
        .map(|stat| {
            stat.rsplit_once(") ")
                .is_some_and(|(_, rest)| rest.starts_with('Z'))
        })
        .unwrap_or(true)
}

fn log_lines(path: &std::path::Path) -> usize {
    std::fs::read_to_string(path)
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

/// `softcatch run` on the simulator with a stand-in sensor and the logger recording; returns
/// the report and the log.
fn run(name: &str, sensor: Sensor, args: &[&str]) -> Run {
    let _one = ONE_CLIENT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir(name);
    let prefix = unique_test_prefix();
    let log_path = dir.join("log.csv");
    let logger = logger(&prefix, &log_path);
    let mut fake = Some(fake_wrench(&prefix, 300.0));
    let dry_run = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/franka-sim/dry-run.toml"
    );
    let child = softcatch_realtime()
        .args([
            "run",
            "--robot",
            &sim_address(),
            "--realtime",
            "ignore",
            "--json",
        ])
        .args(["--prefix", &prefix, "--config", dry_run])
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let run = common::Guard(Some(child));
    if let Sensor::DiesAfter(records) | Sensor::InterruptAfter(records) = sensor {
        let start = Instant::now();
        // Until the loop has logged `records` ticks — or the run has ended without (its exit
        // code and stderr then say why).
        while log_lines(&log_path) < records
            && !exited(&run)
            && start.elapsed() < Duration::from_secs(120)
        {
            std::thread::sleep(Duration::from_millis(5));
        }
        if let Sensor::DiesAfter(_) = sensor {
            drop(fake.take());
        } else {
            let pid = run.0.as_ref().expect("running").id().to_string();
            let killed = std::process::Command::new("kill")
                .args(["-INT", &pid])
                .status()
                .expect("kill");
            assert!(killed.success());
        }
    }
    let o = run.wait(Duration::from_secs(180));
    drop(fake);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let report = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    println!("{name}: exit {:?}\n{report:#}\n{stderr}", o.status.code());
    // The logger ends 2 s after the last record; a run that never started logging leaves it
    // waiting for a first one.
    let (logged, _) = logger.wait_or_kill(Duration::from_secs(10));
    println!("logger: {}", String::from_utf8_lossy(&logged.stdout));
    let (header, rows) = read_log(&log_path);
    Run {
        code: o.status.code(),
        report,
        stderr,
        header,
        rows,
    }
}

impl Run {
    fn column(&self, name: &str) -> Vec<f64> {
        let c = col(&self.header, name);
        self.rows.iter().map(|r| r[c]).collect()
    }

    fn xyz(&self, prefix: &str) -> Vec<[f64; 3]> {
        let [x, y, z] = ["x", "y", "z"].map(|a| col(&self.header, &format!("{prefix}{a}")));
        self.rows.iter().map(|r| [r[x], r[y], r[z]]).collect()
    }

    /// |ee − desired| per row, m.
    fn tracking_errors(&self) -> Vec<f64> {
        self.xyz("ee_")
            .iter()
            .zip(self.xyz("des_"))
            .map(|(a, b)| {
                ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2) + (a[2] - b[2]).powi(2)).sqrt()
            })
            .collect()
    }

    /// Every tick logged: one record per callback, sequences without gaps, robot time
    /// strictly increasing.
    fn assert_every_tick_logged(&self) {
        let ticks = self.report["ticks"].as_u64().expect("ticks");
        assert_eq!(self.rows.len() as u64, ticks, "log rows vs callbacks");
        let seq = self.column("sequence");
        assert!(
            seq.windows(2).all(|w| w[1] == w[0] + 1.0),
            "sequence gaps in the log"
        );
        let t = self.column("time");
        assert!(
            t.windows(2).all(|w| w[1] > w[0]),
            "robot time not increasing in the log"
        );
    }

    /// The core's command stays within the torque-rate step of both arms (1000 Nm/s) and the
    /// FR3's torque limits.
    fn assert_torque_within_limits(&self) {
        let limits = softcatch_core::limits::RobotLimits::FR3.joint;
        let taus: Vec<usize> = (1..=7)
            .map(|j| col(&self.header, &format!("tau_{j}")))
            .collect();
        for w in self.rows.windows(2) {
            let dt = w[1][col(&self.header, "time")] - w[0][col(&self.header, "time")];
            for (j, &c) in taus.iter().enumerate() {
                let step = (w[1][c] - w[0][c]).abs();
                assert!(
                    step <= limits.dtau_max[j] * dt.max(1e-3) + 1e-9,
                    "joint {} torque step {step} Nm in {dt} s",
                    j + 1
                );
                assert!(w[1][c].abs() <= limits.tau_max[j], "joint {} torque", j + 1);
            }
        }
    }

    fn assert_no_reflex(&self) {
        assert_eq!(
            self.report["reflexes"],
            serde_json::json!([]),
            "{}",
            self.stderr
        );
        assert_eq!(self.report["final_mode"], "Idle", "{}", self.stderr);
    }
}

/// Phase codes of the log (softcatch_shm::ControllerLog).
const IDLE: f64 = 0.0;
const PRE_CATCH: f64 = 1.0;
const FAULT: f64 = 4.0;

#[test]
fn holds_the_start_pose_for_two_seconds() {
    let r = run("sim-hold", Sensor::Live, &["--duration", "2"]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    assert_eq!(r.report["final_phase"], "Idle");
    let robot_time = r.report["robot_time_s"].as_f64().unwrap();
    assert!(robot_time >= 2.0, "covered {robot_time} s");
    r.assert_every_tick_logged();
    assert!(r.column("phase").iter().all(|&p| p == IDLE));
    let worst = r.tracking_errors().into_iter().fold(0.0, f64::max);
    println!("hold: worst pose error {:.1} µm", worst * 1e6);
    assert!(
        worst < 0.005,
        "held within {worst} m of the start pose (bound 5 mm)"
    );
    r.assert_torque_within_limits();
}

#[test]
fn tracks_the_plan_against_a_virtual_falling_object() {
    let r = run(
        "sim-precatch",
        Sensor::Live,
        &[
            "--duration",
            "1.5",
            "--virtual-drop",
            "0.27",
            "--virtual-drop-after",
            "0.3",
        ],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    // No ball in the simulator: nothing touches the plate, the catcher stays in PreCatch.
    assert_eq!(r.report["final_phase"], "PreCatch");
    r.assert_every_tick_logged();
    let phase = r.column("phase");
    let first = phase
        .iter()
        .position(|&p| p == PRE_CATCH)
        .expect("PreCatch entered");
    let t = r.column("time");
    let release = t[first] - t[0];
    assert!((0.29..0.32).contains(&release), "released at {release} s");
    // The plan moves the plate: the desired position leaves the start by centimetres.
    let des = r.xyz("des_");
    let moved = des
        .iter()
        .map(|d| {
            ((d[0] - des[0][0]).powi(2) + (d[1] - des[0][1]).powi(2) + (d[2] - des[0][2]).powi(2))
                .sqrt()
        })
        .fold(0.0, f64::max);
    println!(
        "precatch: the desired position moved up to {:.1} mm",
        moved * 1e3
    );
    assert!(moved > 0.01, "the plan did not move the plate ({moved} m)");
    let errors = r.tracking_errors();
    let worst = errors[first..].iter().copied().fold(0.0, f64::max);
    println!("precatch: worst tracking error {:.2} mm", worst * 1e3);
    // The fixture's closed-loop bound for PreCatch tracking (tests/catcher_closed_loop).
    assert!(worst < 0.030, "tracked within {worst} m (bound 30 mm)");
    let rate = r.report["command_success_rate_mean"].as_f64().unwrap();
    assert!(rate >= 0.95, "control_command_success_rate {rate}");
    r.assert_torque_within_limits();
}

#[test]
fn a_dead_sensor_stream_ends_in_the_safe_hold_without_a_reflex() {
    // The stand-in sensor dies 0.5 s into the catching loop; the run would last 30 s, but
    // after `fault_timeout` (5 s) in the safe hold the motion is finished.
    let r = run("sim-stale", Sensor::DiesAfter(500), &["--duration", "30"]);
    assert_eq!(
        r.code,
        Some(8),
        "exit code of a run that ended in the safe hold: {}",
        r.stderr
    );
    r.assert_no_reflex();
    let fault = r.report["fault"].as_str().expect("a fault");
    assert!(fault.contains("StaleWrench"), "{fault}");
    let robot_time = r.report["robot_time_s"].as_f64().unwrap();
    assert!(
        (5.0..8.0).contains(&robot_time),
        "ended {robot_time} s into the loop: the fault timeout is 5 s after the fault"
    );
    assert_eq!(r.report["final_phase"], "Fault");
    assert_eq!(r.report["end"], "FaultTimeout");
    r.assert_every_tick_logged();
    let phase = r.column("phase");
    let first = phase
        .iter()
        .position(|&p| p == FAULT)
        .expect("Fault entered");
    assert!(
        first >= 400,
        "the fault came at tick {first}, before the sensor died"
    );
    assert!(
        phase[first..].iter().all(|&p| p == FAULT),
        "the fault latches"
    );
    // The hold keeps the plate where it was.
    let ee = r.xyz("ee_");
    let drift = ee[first..]
        .iter()
        .map(|p| {
            ((p[0] - ee[first][0]).powi(2)
                + (p[1] - ee[first][1]).powi(2)
                + (p[2] - ee[first][2]).powi(2))
            .sqrt()
        })
        .fold(0.0, f64::max);
    println!("stale: drift in the hold {:.2} mm", drift * 1e3);
    assert!(drift < 0.02, "drifted {drift} m in the hold");
}

/// (d) A robot in the wrong mode: the simulator's only non-Idle state a client can provoke is
/// a reflex (it has no user stop or guiding mode), here a communication-constraints violation
/// from a torque loop that stalls for 150 ms (needs `--enforce-comm-constraints`). The bridge
/// refuses it by mode and reasons, and clears it only when asked.
#[test]
fn a_robot_in_reflex_is_refused_until_recovery_is_asked_for() {
    use softcatch_host::robot::{Realtime, connect, ensure_ready};
    let _one = ONE_CLIENT.lock().unwrap_or_else(|e| e.into_inner());
    let address = sim_address();
    let robot = connect(&address, Realtime::Ignore).expect("connect");
    ensure_ready(&robot, &address, false).expect("idle at first");
    let mut ticks = 0;
    let stalled = robot.control_torques(
        |_, _| {
            ticks += 1;
            if ticks == 50 {
                std::thread::sleep(Duration::from_millis(150));
            }
            franka::Torques::new([0.0; 7])
        },
        true,
        1000.0,
    );
    let e = stalled.expect_err(
        "a 150 ms stall must abort the motion (is the simulator running with \
         --enforce-comm-constraints?)",
    );
    println!("stall: {e}");
    let e = ensure_ready(&robot, &address, false).expect_err("a robot in reflex is refused");
    let m = e.to_string();
    println!("refused: {m} (exit code {})", e.exit_code());
    assert_eq!(e.exit_code(), 6);
    assert!(m.contains("mode Reflex") && m.contains("--recover"), "{m}");
    assert!(
        m.contains("communication_constraints_violation"),
        "the reasons: {m}"
    );
    ensure_ready(&robot, &address, true).expect("recovered on request");
    assert_eq!(
        robot.read_once().unwrap().robot_mode,
        franka::RobotMode::Idle
    );
}

/// Ctrl-C ends the motion with `motion_finished` (no torque cut, no reflex), exit code 0.
#[test]
fn ctrl_c_finishes_the_motion_cleanly() {
    let r = run("sim-ctrl-c", Sensor::InterruptAfter(1000), &[]);
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["end"], "Interrupted");
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    r.assert_every_tick_logged();
    let ticks = r.report["ticks"].as_u64().unwrap();
    assert!((1000..5000).contains(&ticks), "stopped after {ticks} ticks");
}
