//! `softcatch run` against franka-sim, the MuJoCo FR3 serving libfranka's protocol (feature
//! `robot`; run under `fixtures/franka-sim/with-franka-sim`, which starts the simulator and
//! sets `SOFTCATCH_FRANKA_SIM`). One client at a time: the tests take a lock.
//!
//! (a) hold the start pose for 2 s, (b) a PreCatch run against a virtual falling object,
//! (c) a sensor stream that stops → the core's safe hold, no reflex, (d) a robot in reflex is
//! refused until recovery is asked for, (e) Ctrl-C finishes the motion cleanly.
//!
//! Injected faults, each with its outcome (the simulator runs with
//! `--enforce-comm-constraints`): a control loop that stalls for fewer than 20 cycles (held,
//! no reflex) and for more (the robot's `communication_constraints_violation` reflex, exit 7);
//! the sensor killed mid-catch (the core's safe hold, exit 8); a tracker whose position jumps
//! (accepted and re-planned, no fault); a second publisher on the wrench channel (refused);
//! the logger killed mid-run (the run goes on and counts the records nobody received). Every
//! run ends with its processes exited and its shared-memory services gone.
#![cfg(feature = "robot")]

mod common;

use std::process::{Output, Stdio};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use common::{col, fake_wrench, logger, read_log, softcatch, softcatch_realtime, temp_dir};
use softcatch_shm::ipc::{Channels, services_under, unique_test_prefix};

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
    /// The second `fake-wrench` of [`Sensor::SecondPublisherAfter`].
    second: Option<Output>,
    /// The tracker's observations and the host time of its jump, ns ([`Extras::tracker`]).
    tracker: Option<(u64, u64)>,
    /// The run's tick count (its last `host_status`) when the [`Sensor`] event happened.
    event_tick: u64,
}

/// What happens during the run, after this many ticks of the catching loop (as the run's
/// `host_status` reports them, every 100 ms; or the run ends first, and its exit code and
/// stderr then say why).
#[derive(Clone, Copy)]
enum Sensor {
    /// Nothing: the stand-in sensor publishes throughout.
    Live,
    /// The stand-in sensor is killed (a sensor bridge that dies mid-run).
    DiesAfter(usize),
    /// `softcatch run` gets a SIGINT (Ctrl-C).
    InterruptAfter(usize),
    /// The logger is killed.
    LoggerDiesAfter(usize),
    /// A second `softcatch fake-wrench` (50 N up) starts on the same wrench channel.
    SecondPublisherAfter(usize),
}

/// A stand-in tracker the test publishes on the object channel at 250 Hz: an object released
/// at rest `height` above the plate, whose reported position jumps by `jump` (m) `jump_after`
/// s after the release and stays off by that much.
#[derive(Clone, Copy)]
struct Tracker {
    height: f64,
    jump_after: f64,
    jump: [f64; 3],
}

/// More of a run's setup: the environment of `softcatch run`, lines added to the dry-run
/// configuration's `[catcher]` section, a tracker.
#[derive(Default)]
struct Extras<'a> {
    env: &'a [(&'a str, &'a str)],
    catcher: &'a str,
    tracker: Option<Tracker>,
}

/// Whether the child process `pid` has exited (without reaping it).
fn exited(pid: u32) -> bool {
    // /proc/PID/stat's third field is the state; Z is a zombie (exited, not yet reaped).
    std::fs::read_to_string(format!("/proc/{pid}/stat"))
        .map(|stat| {
            stat.rsplit_once(") ")
                .is_some_and(|(_, rest)| rest.starts_with('Z'))
        })
        .unwrap_or(true)
}

/// `softcatch run` on the simulator with a stand-in sensor and the logger recording; returns
/// the report and the log.
fn run(name: &str, sensor: Sensor, args: &[&str]) -> Run {
    run_with(name, sensor, args, &Extras::default())
}

/// [`run`] with more setup. Checks that every process it started ended (the run and the
/// logger by themselves, unless the test killed the logger) and that no shared-memory service
/// of the run's prefix is left.
fn run_with(name: &str, sensor: Sensor, args: &[&str], extras: &Extras<'_>) -> Run {
    let _one = ONE_CLIENT.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir(name);
    let prefix = unique_test_prefix();
    let log_path = dir.join("log.csv");
    let mut logger = logger(&prefix, &log_path);
    let mut fake = Some(fake_wrench(&prefix, 300.0));
    let dry_run = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../fixtures/franka-sim/dry-run.toml"
    );
    let config = dir.join("config.toml");
    let text = std::fs::read_to_string(dry_run).expect("dry-run.toml");
    let text = text.replacen(
        "[catcher]\n",
        &format!("[catcher]\n{}\n", extras.catcher),
        1,
    );
    std::fs::write(&config, text).expect("write the configuration");
    let child = softcatch_realtime()
        .args([
            "run",
            "--robot",
            &sim_address(),
            "--realtime",
            "ignore",
            "--json",
        ])
        .args(["--prefix", &prefix, "--config"])
        .arg(&config)
        .args(args)
        .envs(extras.env.iter().copied())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run");
    let run = common::Guard(Some(child));
    let pid = run.0.as_ref().expect("running").id();
    let stop_tracker = AtomicBool::new(false);
    let (o, second, tracker, logger_killed, event_tick) = std::thread::scope(|scope| {
        let (prefix, stop) = (&prefix, &stop_tracker);
        let tracker = extras
            .tracker
            .map(|t| scope.spawn(move || track(prefix, &t, stop, pid)));
        let (mut second, mut logger_killed) = (None, false);
        let mut event_tick = 0;
        if let Sensor::DiesAfter(records)
        | Sensor::InterruptAfter(records)
        | Sensor::LoggerDiesAfter(records)
        | Sensor::SecondPublisherAfter(records) = sensor
        {
            event_tick = wait_for_ticks(prefix, records as u64, pid);
            match sensor {
                Sensor::DiesAfter(_) => drop(fake.take()),
                Sensor::InterruptAfter(_) => {
                    let killed = std::process::Command::new("kill")
                        .args(["-INT", &pid.to_string()])
                        .status()
                        .expect("kill");
                    assert!(killed.success());
                }
                Sensor::LoggerDiesAfter(_) => {
                    let child = logger.0.as_mut().expect("logger running");
                    child.kill().expect("kill the logger");
                    logger_killed = true;
                }
                Sensor::SecondPublisherAfter(_) => {
                    let child = softcatch()
                        .args(["fake-wrench", "--prefix", prefix, "--force", "0,0,50"])
                        .args(["--duration", "1"])
                        .stdout(Stdio::piped())
                        .stderr(Stdio::piped())
                        .spawn()
                        .expect("spawn the second fake-wrench");
                    second = Some(common::Guard(Some(child)).wait(Duration::from_secs(20)));
                }
                Sensor::Live => {}
            }
        }
        let o = run.wait(Duration::from_secs(180));
        stop_tracker.store(true, Ordering::Relaxed);
        let tracker = tracker.map(|t| t.join().expect("the tracker thread"));
        (o, second, tracker, logger_killed, event_tick)
    });
    drop(fake);
    let stderr = String::from_utf8_lossy(&o.stderr).into_owned();
    let report = serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
    println!("{name}: exit {:?}\n{report:#}\n{stderr}", o.status.code());
    assert!(
        !stderr.contains("panicked"),
        "softcatch run panicked: {stderr}"
    );
    // The logger ends 2 s after the last record; a run that never started logging leaves it
    // waiting for a first one.
    let (logged, killed) = logger.wait_or_kill(Duration::from_secs(10));
    println!("logger: {}", String::from_utf8_lossy(&logged.stdout));
    if !logger_killed && o.status.code().is_some_and(|c| c == 0 || c >= 7) {
        assert!(
            !killed,
            "the logger did not end by itself: {}",
            String::from_utf8_lossy(&logged.stderr)
        );
    }
    assert_services_freed(&prefix);
    let (header, rows) = read_log(&log_path);
    Run {
        code: o.status.code(),
        report,
        stderr,
        header,
        rows,
        second,
        tracker,
        event_tick,
    }
}

/// Waits until the run's `host_status` reports `ticks` ticks of the loop, or the run has
/// ended. (The logger's CSV is no clock: it is written in 1 MB batches.)
fn wait_for_ticks(prefix: &str, ticks: u64, pid: u32) -> u64 {
    let channels = Channels::new(prefix, "softcatch-test-watch").expect("a node");
    let mut status = channels.host_status().unwrap().subscriber().unwrap();
    let start = Instant::now();
    let mut seen = 0;
    while seen < ticks && !exited(pid) && start.elapsed() < Duration::from_secs(120) {
        if let Some(s) = status.latest().expect("host status") {
            seen = s.ticks;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    seen
}

/// Every process of the run has ended (the stand-in sensor was killed): once dead nodes are
/// cleaned up, no service is left under `prefix`.
fn assert_services_freed(prefix: &str) {
    drop(Channels::new(prefix, "softcatch-test-check").expect("a node for the clean-up"));
    let left = services_under(prefix).expect("list services");
    assert!(left.is_empty(), "services left under {prefix}: {left:?}");
}

/// The stand-in tracker of [`Extras::tracker`]: waits for the loop's 100th record on the
/// controller log channel, takes the plate's position from it, releases the object above it
/// and publishes its observations until `stop`. Returns the observations published and the
/// jump's host time, ns.
fn track(prefix: &str, t: &Tracker, stop: &AtomicBool, pid: u32) -> (u64, u64) {
    use softcatch_host::netft::{Clock, MonotonicClock};
    use softcatch_shm::{Header, ObjectObservation};
    let channels = Channels::new(prefix, "softcatch-test-tracker").expect("tracker node");
    let mut publisher = channels.object().unwrap().publisher().unwrap();
    let mut log = channels.controller_log().unwrap().subscriber().unwrap();
    let start = Instant::now();
    let plate = loop {
        if let Some(r) = log.latest().expect("controller log")
            && r.header.sequence >= 100
        {
            break r.ee_position;
        }
        if exited(pid) || start.elapsed() > Duration::from_secs(120) {
            return (0, 0);
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    drop(log);
    let clock = MonotonicClock;
    let release = clock.now_ns();
    let jump_ns = release + (t.jump_after * 1e9) as u64;
    let mut published = 0;
    while !stop.load(Ordering::Relaxed) {
        let now = clock.now_ns();
        let dt = (now - release) as f64 * 1e-9;
        let off = if now >= jump_ns { t.jump } else { [0.0; 3] };
        let g = 9.81;
        let observation = ObjectObservation {
            header: Header::new(now, 0),
            position: [
                plate[0] + off[0],
                plate[1] + off[1],
                plate[2] + t.height - 0.5 * g * dt * dt + off[2],
            ],
            velocity: [0.0, 0.0, -g * dt],
            source: softcatch_shm::ObservationSource::MotionCapture as u32,
            valid: ObjectObservation::VALID_POSITION | ObjectObservation::VALID_VELOCITY,
            ..Default::default()
        };
        publisher
            .publish(observation)
            .expect("publish an observation");
        published += 1;
        std::thread::sleep(Duration::from_millis(4));
    }
    (published, jump_ns)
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
    // The reflex thresholds were set from the impact forecast at the catching pose, and said.
    assert!(
        r.stderr
            .contains("collision thresholds from the impact forecast")
            && r.stderr.contains("from up to 0.45 m"),
        "{}",
        r.stderr
    );
    assert!(
        r.report["collision_thresholds"]
            .as_str()
            .is_some_and(|t| t.contains("impact forecast")),
        "{}",
        r.report
    );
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

/// The robot's time between consecutive log records, s: the largest gap and where it is.
fn largest_time_gap(r: &Run) -> (f64, usize) {
    let t = r.column("time");
    t.windows(2)
        .map(|w| w[1] - w[0])
        .enumerate()
        .fold(
            (0.0, 0),
            |best, (i, g)| if g > best.0 { (g, i) } else { best },
        )
}

/// Connects to the simulator once the run has ended: its mode and last motion errors, after
/// which a reflex is cleared (the next test needs an idle robot). franka-sim resets its state
/// for each new client, so unlike a robot it is Idle again once the client that caused a
/// reflex has disconnected.
fn robot_mode_then_recover() -> (franka::RobotMode, Vec<&'static str>) {
    use softcatch_host::robot::{Realtime, connect, ensure_ready};
    let _one = ONE_CLIENT.lock().unwrap_or_else(|e| e.into_inner());
    let address = sim_address();
    let robot = connect(&address, Realtime::Ignore).expect("connect");
    let state = robot.read_once().expect("read state");
    ensure_ready(&robot, &address, true).expect("recovered");
    (state.robot_mode, state.last_motion_errors.names())
}

/// A 10 ms stall of the callback loses about 10 command cycles, fewer than the 20 in a row
/// after which the FCI stops the motion: the robot reuses the last torques meanwhile
/// (libfranka's packet handling), the run goes on holding, no fault, no reflex.
#[test]
fn a_stall_of_fewer_than_20_cycles_is_held_without_a_reflex() {
    let r = run_with(
        "sim-stall-short",
        Sensor::Live,
        &["--duration", "2"],
        &Extras {
            env: &[("SOFTCATCH_TEST_STALL", "1.0:10")],
            ..Extras::default()
        },
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    assert_eq!(r.report["end"], "Duration");
    r.assert_every_tick_logged();
    let callback_max = r.report["callback_max_us"].as_f64().unwrap();
    assert!(callback_max >= 10_000.0, "the stall took {callback_max} µs");
    assert!(r.report["late_ticks"].as_u64().unwrap() >= 1);
    // The robot's clock went on while the callback slept: the cycles it lost.
    let (gap, at) = largest_time_gap(&r);
    let t = r.column("time");
    println!(
        "stall: {:.0} ms of robot time without a command at {:.3} s",
        gap * 1e3,
        t[at] - t[0]
    );
    assert!((0.004..0.02).contains(&gap), "robot time gap {gap} s");
    assert!(
        (0.95..1.2).contains(&(t[at] - t[0])),
        "the gap is not the stall"
    );
    let rate = r.report["command_success_rate_min"].as_f64().unwrap();
    assert!(
        (0.5..0.97).contains(&rate),
        "the lost cycles show in control_command_success_rate: {rate}"
    );
    assert!(r.column("phase").iter().all(|&p| p == IDLE));
    let worst = r.tracking_errors().into_iter().fold(0.0, f64::max);
    println!("stall: worst pose error {:.1} µm", worst * 1e6);
    assert!(worst < 0.005, "held within {worst} m (bound 5 mm)");
    r.assert_torque_within_limits();
}

/// A 100 ms stall loses far more than 20 cycles in a row: the robot stops the motion with its
/// `communication_constraints_violation` reflex, and `softcatch run` ends at once with exit
/// code 7 and the robot's reason, without a panic or a hang.
#[test]
fn a_stall_of_more_than_20_cycles_ends_in_the_communication_reflex() {
    let start = Instant::now();
    let r = run_with(
        "sim-stall-long",
        Sensor::Live,
        &["--duration", "30"],
        &Extras {
            env: &[("SOFTCATCH_TEST_STALL", "1.0:100")],
            ..Extras::default()
        },
    );
    let took = start.elapsed();
    assert_eq!(r.code, Some(7), "exit code of a reflex: {}", r.stderr);
    assert!(
        r.stderr.contains("the robot aborted the motion")
            && r.stderr.contains("communication_constraints_violation"),
        "the message names the reflex: {}",
        r.stderr
    );
    assert_eq!(
        r.report,
        serde_json::Value::Null,
        "no report after a reflex"
    );
    // The loop ran until the stall and stopped there, not at --duration.
    assert!(took < Duration::from_secs(25), "took {took:?}");
    let ticks = r.rows.len();
    assert!((900..1300).contains(&ticks), "{ticks} ticks logged");
    let (mode, reasons) = robot_mode_then_recover();
    println!("after the reflex, a new client sees: {mode:?} {reasons:?}");
    assert!(
        mode == franka::RobotMode::Idle
            || (mode == franka::RobotMode::Reflex
                && reasons == ["communication_constraints_violation"]),
        "{mode:?} {reasons:?}"
    );
}

/// The stand-in sensor dies while the catcher is in PreCatch against a virtual falling object:
/// the core's stale-wrench fault takes the safe hold mid-catch, the motion is finished after
/// `fault_timeout`, exit code 8, no reflex. The plate was moving (0.5 m/s down): the soft hold
/// (`fault_stiffness`) brakes it within centimetres and settles it near the pose of the fault.
#[test]
fn a_sensor_killed_mid_catch_ends_in_the_safe_hold_without_a_reflex() {
    let r = run(
        "sim-stale-precatch",
        Sensor::DiesAfter(450),
        &[
            "--duration",
            "30",
            "--virtual-drop",
            "0.27",
            "--virtual-drop-after",
            "0.3",
        ],
    );
    assert_eq!(r.code, Some(8), "{}", r.stderr);
    r.assert_no_reflex();
    let fault = r.report["fault"].as_str().expect("a fault");
    assert!(fault.contains("StaleWrench"), "{fault}");
    assert!(
        r.stderr.contains("the controller faulted (StaleWrench"),
        "{}",
        r.stderr
    );
    assert_eq!(r.report["end"], "FaultTimeout");
    r.assert_every_tick_logged();
    let phase = r.column("phase");
    let first = phase.iter().position(|&p| p == FAULT).expect("Fault");
    assert_eq!(phase[first - 1], PRE_CATCH, "the fault came mid-catch");
    assert!(
        phase[first..].iter().all(|&p| p == FAULT),
        "the fault latches"
    );
    let ee = r.xyz("ee_");
    let des = r.xyz("des_");
    let hold = des[first];
    assert!(
        des[first..].iter().all(|d| *d == hold),
        "the hold target is fixed"
    );
    let off = |p: &[f64; 3]| {
        ((p[0] - hold[0]).powi(2) + (p[1] - hold[1]).powi(2) + (p[2] - hold[2]).powi(2)).sqrt()
    };
    let overshoot = ee[first..].iter().map(off).fold(0.0, f64::max);
    let settled = off(ee.last().unwrap());
    let speed = r.xyz("ee_v").last().map_or(f64::NAN, |v| {
        (v[0].powi(2) + v[1].powi(2) + v[2].powi(2)).sqrt()
    });
    println!(
        "stale mid-catch: braked within {:.1} mm of the hold, settled {:.1} mm from it at \
         {:.2} mm/s",
        overshoot * 1e3,
        settled * 1e3,
        speed * 1e3
    );
    // 4-7 cm measured: the hold's 250 N/m (`fault_stiffness`) is soft by design.
    assert!(overshoot < 0.12, "overshot the hold by {overshoot} m");
    assert!(settled < 0.01, "settled {settled} m from the hold");
    assert!(speed < 0.005, "still moving at {speed} m/s");
    r.assert_torque_within_limits();
}

/// A tracker whose reported position jumps 5 cm sideways mid-flight, 0.13 s before the catch:
/// the core does not judge an observation against the last one; it takes the new flight and
/// re-plans at its next planner step, so the catching point and the desired velocity turn
/// towards the jump at once, as far as the plan's bounds allow in the time left (5 cm is out
/// of reach: the plan is `Degraded`), and the desired motion stays continuous. No fault, no
/// reflex.
#[test]
fn a_tracker_that_jumps_is_re_planned_without_a_fault() {
    let jump = 0.05;
    let r = run_with(
        "sim-tracker-jump",
        Sensor::Live,
        &["--duration", "1.5"],
        &Extras {
            // The stand-in tracker is a thread of this test at normal priority: 100 ms keeps
            // a loaded machine's scheduling gaps from faulting the object as stale.
            catcher: "object_max_age = 0.1",
            tracker: Some(Tracker {
                height: 0.27,
                jump_after: 0.1,
                jump: [jump, 0.0, 0.0],
            }),
            ..Extras::default()
        },
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    r.assert_every_tick_logged();
    let (published, jump_ns) = r.tracker.expect("the tracker ran");
    assert!(published > 100, "{published} observations");
    let stamp = r.column("stamp_ns");
    let at = stamp
        .iter()
        .position(|&s| s >= jump_ns as f64)
        .expect("ticks after the jump");
    let phase = r.column("phase");
    assert_eq!(phase[at], PRE_CATCH, "in flight at the jump");
    assert!(phase[at..].iter().all(|&p| p == PRE_CATCH), "no fault");
    // The object the core used jumped by 5 cm in x within a few ticks.
    let obj_x = r.column("obj_x");
    let seen = (at.saturating_sub(5)..(at + 20).min(obj_x.len() - 1))
        .map(|i| obj_x[i + 1] - obj_x[i])
        .fold(0.0, f64::max);
    assert!((seen - jump).abs() < 0.005, "object x stepped by {seen} m");
    // Re-planned: the catching point and the desired velocity turned towards +x within a few
    // planner steps.
    let catch_x = r.column("catch_x");
    let des_vx = r.column("des_vx");
    let (before, after) = (catch_x[at - 5], catch_x[at + 30]);
    println!(
        "jump: catching point x {:.1} -> {:.1} mm, desired vx up to {:.1} mm/s, planner \
         status {} after",
        before * 1e3,
        after * 1e3,
        des_vx[at..at + 60].iter().fold(0.0_f64, |m, v| m.max(*v)) * 1e3,
        r.column("planner_status")[at + 30]
    );
    let furthest = catch_x[at..at + 60].iter().fold(f64::MIN, |m, &x| m.max(x));
    assert!(
        furthest > before + 5e-4,
        "the catching point did not move towards the jump ({} m)",
        furthest - before
    );
    assert!(
        des_vx[at..at + 60].iter().any(|&v| v > 0.01),
        "the desired motion did not turn towards the jump"
    );
    let status = r.column("planner_status")[at + 30];
    assert!(status == 1.0 || status == 2.0, "planner status {status}");
    // Continuous: the desired position moves at under 2 m/s between ticks (0.8 m/s measured;
    // ticks after lost cycles are further apart); the 5 cm jump passed on as a step would be
    // 50 m/s.
    let des = r.xyz("des_");
    let time = r.column("time");
    let speed = des
        .windows(2)
        .zip(time.windows(2))
        .map(|(w, t)| {
            let step = ((w[1][0] - w[0][0]).powi(2)
                + (w[1][1] - w[0][1]).powi(2)
                + (w[1][2] - w[0][2]).powi(2))
            .sqrt();
            step / (t[1] - t[0]).max(1e-3)
        })
        .fold(0.0, f64::max);
    assert!(speed < 2.0, "the desired position moved at {speed} m/s");
    r.assert_torque_within_limits();
}

/// A second publisher on the wrench channel (a stale bridge, a wrong start script) is refused
/// by the channel (one publisher per service) with an error that names the channel; the run
/// never sees its 50 N, and goes on without a fault or a reflex.
#[test]
fn a_second_wrench_publisher_is_refused_and_the_run_goes_on() {
    let r = run(
        "sim-second-publisher",
        Sensor::SecondPublisherAfter(500),
        &["--duration", "2"],
    );
    let second = r.second.as_ref().expect("the second publisher ran");
    let err = String::from_utf8_lossy(&second.stderr);
    println!("second publisher: {:?} {err}", second.status.code());
    assert_eq!(second.status.code(), Some(1));
    assert!(
        err.contains("create publisher on") && err.contains("/wrench"),
        "names the channel: {err}"
    );
    assert!(err.contains("ExceedsMaxSupportedPublishers"), "{err}");
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    r.assert_every_tick_logged();
    // 50 N would have been a contact: the catcher would have left Idle.
    assert!(r.column("phase").iter().all(|&p| p == IDLE));
    let f = r.column("f_z");
    let worst = f.iter().fold(0.0_f64, |m, v| m.max(v.abs()));
    assert!(worst < 3.0, "contact force up to {worst} N");
}

/// The logger killed mid-run: logging is not real-time critical, so the loop goes on to its
/// duration with every record queued and published; the records nobody received after the
/// logger's node was cleaned up are reported as `log_undelivered`. What the logger had not
/// yet written (it writes in 1 MB batches) dies with it.
#[test]
fn a_logger_killed_mid_run_costs_its_records_not_the_run() {
    let r = run(
        "sim-logger-dies",
        Sensor::LoggerDiesAfter(1000),
        &["--duration", "3"],
    );
    assert_eq!(r.code, Some(0), "{}", r.stderr);
    r.assert_no_reflex();
    assert_eq!(r.report["fault"], serde_json::Value::Null);
    assert_eq!(r.report["end"], "Duration");
    let ticks = r.report["ticks"].as_u64().unwrap();
    let robot_time = r.report["robot_time_s"].as_f64().unwrap();
    assert!(robot_time >= 3.0, "controlled for {robot_time} s");
    assert_eq!(r.report["log_records"].as_u64(), Some(ticks));
    assert_eq!(r.report["log_dropped"].as_u64(), Some(0));
    assert_eq!(r.report["log_published"].as_u64(), Some(ticks));
    let undelivered = r.report["log_undelivered"].as_u64().unwrap();
    let logged = r.rows.len() as u64;
    println!(
        "logger killed at about tick {}: {logged} rows written, {undelivered} undelivered of \
         {ticks}, {} unaccounted (buffered in the dead logger or sent before its clean-up)",
        r.event_tick,
        ticks.saturating_sub(logged + undelivered)
    );
    // Killed when host_status said `killed_at` ticks (it is published every 100 ms), its node
    // cleaned up within the forwarder's next status period: everything after that is counted.
    let killed_at = r.event_tick;
    assert!(killed_at >= 1000);
    assert!(logged <= killed_at + 200, "{logged} rows");
    assert!(
        undelivered + killed_at <= ticks && undelivered + killed_at + 400 >= ticks,
        "{undelivered} of {ticks} reported undelivered, killed at about {killed_at}"
    );
}
