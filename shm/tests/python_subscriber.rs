//! The Python subscriber (`shm/python/subscribe.py`, PyPI iceoryx2) reads what the Rust
//! publisher sends: every wrench sample and controller log record, field for field, in order.
//!
//! The interpreter is `$SOFTCATCH_SHM_PYTHON` or `shm/python/.venv/bin/python` with the pinned
//! `shm/python/requirements.txt` installed (`.ci/run` sets that up). Without either the test
//! says so and passes outside CI; under CI (`CI` set) a missing interpreter fails it, unless
//! `.ci/run` could not install the package and said so (`SOFTCATCH_SHM_NO_PYTHON`).
#![cfg(feature = "ipc")]

use std::io::{BufRead, BufReader};
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use softcatch_shm::ipc::{Channels, test_messages as tm, unique_test_prefix};

fn python() -> Option<PathBuf> {
    let venv = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/.venv/bin/python");
    let found = std::env::var_os("SOFTCATCH_SHM_PYTHON")
        .map(PathBuf::from)
        .or_else(|| venv.exists().then_some(venv));
    if found.is_none() {
        assert!(
            std::env::var_os("CI").is_none()
                || std::env::var_os("SOFTCATCH_SHM_NO_PYTHON").is_some(),
            "CI: no Python with iceoryx2 (set SOFTCATCH_SHM_PYTHON or create shm/python/.venv)"
        );
        println!("skipped: no Python with iceoryx2 (see shm/python/requirements.txt)");
    }
    found
}

/// Kills the script if the test fails before it exits.
struct Script(Child);

impl Drop for Script {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `subscribe.py channel --json`, waits until it has subscribed, then runs `publish`
/// and returns the JSON objects the script printed.
fn round_trip(
    channel: &str,
    count: usize,
    publish: impl FnOnce(&Channels),
) -> Option<Vec<serde_json::Value>> {
    let python = python()?;
    let prefix = unique_test_prefix();
    softcatch_shm::ipc::init_logging();
    let channels = Channels::new(&prefix, "python-test").unwrap();
    let script = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/subscribe.py");
    // The service must exist before the script opens it (it never creates one): open it here.
    let opened_wrench = channels.wrench().unwrap();
    let opened_log = channels.controller_log().unwrap();
    let mut child = Script(
        Command::new(python)
            .arg(&script)
            .args([channel, "--prefix", &prefix, "--json", "--timeout", "20"])
            .args(["--count", &count.to_string()])
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start subscribe.py"),
    );
    let mut stderr = BufReader::new(child.0.stderr.take().unwrap());
    // iceoryx2 may log before the script reports; wait for the script's own line.
    let mut said = String::new();
    loop {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap() == 0 {
            panic!("subscribe.py ended before subscribing: {said}");
        }
        if line.starts_with("subscribed to") {
            break;
        }
        said.push_str(&line);
    }
    publish(&channels);
    drop((opened_wrench, opened_log));
    let out = child.0.stdout.take().unwrap();
    let start = Instant::now();
    let values: Vec<serde_json::Value> = BufReader::new(out)
        .lines()
        .map(|l| serde_json::from_str(&l.unwrap()).unwrap())
        .collect();
    let status = child.0.wait().unwrap();
    let mut rest = String::new();
    let _ = std::io::Read::read_to_string(&mut stderr, &mut rest);
    assert!(status.success(), "subscribe.py failed: {rest}");
    assert!(rest.contains(&format!("{count} samples, 0 lost")), "{rest}");
    assert!(start.elapsed() < Duration::from_secs(20));
    Some(values)
}

fn assert_f64s(json: &serde_json::Value, expected: &[f64], what: &str) {
    let got: Vec<f64> = json
        .as_array()
        .unwrap_or_else(|| panic!("{what}: {json}"))
        .iter()
        .map(|v| v.as_f64().unwrap())
        .collect();
    assert_eq!(got, expected, "{what}");
}

#[test]
fn python_reads_every_wrench_sample() {
    let n = 100;
    let Some(got) = round_trip("wrench", n, |c| {
        let mut publisher = c.wrench().unwrap().publisher().unwrap();
        for i in 0..n as u64 {
            publisher.publish(tm::wrench(i)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    }) else {
        return;
    };
    assert_eq!(got.len(), n);
    for (i, v) in got.iter().enumerate() {
        let sent = tm::wrench(i as u64);
        assert_eq!(v["header"]["sequence"], i as u64 + 1, "sample {i}");
        assert_eq!(v["header"]["stamp_ns"], sent.header.stamp_ns);
        assert_f64s(&v["force"], &sent.force, "force");
        assert_f64s(&v["torque"], &sent.torque, "torque");
        assert_eq!(v["status"], sent.status);
        assert_eq!(v["device_status"], sent.device_status);
    }
}

#[test]
fn python_reads_controller_log_records() {
    let n = 50;
    let Some(got) = round_trip("controller_log", n, |c| {
        let mut publisher = c.controller_log().unwrap().publisher().unwrap();
        for i in 0..n as u64 {
            publisher.publish(tm::controller_log(i)).unwrap();
            std::thread::sleep(Duration::from_millis(1));
        }
    }) else {
        return;
    };
    assert_eq!(got.len(), n);
    for (i, v) in got.iter().enumerate() {
        let sent = tm::controller_log(i as u64);
        assert_eq!(v["time"].as_f64().unwrap(), sent.time);
        assert_eq!(v["phase"], sent.phase);
        assert_f64s(&v["tau"], &sent.tau, "tau");
        assert_f64s(&v["catch_position"], &sent.catch_position, "catch_position");
        assert_eq!(v["step_ns"], sent.step_ns);
    }
}
