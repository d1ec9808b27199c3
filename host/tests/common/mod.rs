//! Processes the `softcatch run` tests start around it: a stand-in F/T sensor and the logger,
//! each killed when its guard is dropped so nothing is left running after a failed assert.
#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

/// A child process killed and reaped on drop.
pub struct Guard(pub Option<Child>);

impl Drop for Guard {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

impl Guard {
    /// Waits for the process to exit by itself, at most `timeout`, then kills it; the output,
    /// and whether it had to be killed.
    pub fn wait_or_kill(mut self, timeout: Duration) -> (Output, bool) {
        let mut child = self.0.take().expect("running");
        let start = Instant::now();
        let mut exited = false;
        while !exited && start.elapsed() < timeout {
            exited = child.try_wait().expect("try_wait").is_some();
            if !exited {
                std::thread::sleep(Duration::from_millis(20));
            }
        }
        let _ = child.kill();
        (child.wait_with_output().expect("output"), !exited)
    }

    /// Waits for the process to exit by itself, at most `timeout`; panics with its stderr if
    /// it had to be killed.
    pub fn wait(self, timeout: Duration) -> Output {
        let (out, killed) = self.wait_or_kill(timeout);
        assert!(
            !killed,
            "process did not exit within {timeout:?}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        out
    }
}

pub fn softcatch() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_softcatch"));
    c.env("IOX2_LOG_LEVEL", "Error");
    c
}

/// `softcatch` at SCHED_FIFO priority 50 through `chrt` where this user may do so (root in
/// CI), as a robot's control process runs; otherwise at normal priority. On a loaded 2-core
/// machine a normal-priority loop can miss 20 cycles in a row, which the simulator (like the
/// robot) answers with a communication-constraints reflex.
pub fn softcatch_realtime() -> Command {
    static CHRT: std::sync::OnceLock<bool> = std::sync::OnceLock::new();
    let usable = *CHRT.get_or_init(|| {
        Command::new("chrt")
            .args(["-f", "50", "true"])
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .status()
            .is_ok_and(|s| s.success())
    });
    if !usable {
        return softcatch();
    }
    let mut c = Command::new("chrt");
    c.args(["-f", "50", env!("CARGO_BIN_EXE_softcatch")]);
    c.env("IOX2_LOG_LEVEL", "Error");
    c
}

/// `softcatch fake-wrench` on `prefix`, for `seconds` (then it stops: a dead sensor bridge).
pub fn fake_wrench(prefix: &str, seconds: f64) -> Guard {
    let child = softcatch_realtime()
        .args(["fake-wrench", "--prefix", prefix, "--duration"])
        .arg(seconds.to_string())
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn fake-wrench");
    Guard(Some(child))
}

/// `softcatch log` recording the controller log of `prefix` into `out`.
pub fn logger(prefix: &str, out: &Path) -> Guard {
    let child = softcatch()
        .args(["log", "--prefix", prefix, "--until-silent", "2", "--out"])
        .arg(out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("spawn logger");
    Guard(Some(child))
}

/// A fresh temporary folder for one test.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("softcatch-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("temp dir");
    d
}

/// The controller log CSV as (header, rows of numbers); empty if there is none.
pub fn read_log(path: &Path) -> (Vec<String>, Vec<Vec<f64>>) {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let mut lines = text.lines();
    // An empty file (a run that never logged): no columns, no rows; the caller's assertions on
    // the run's exit say why.
    let header: Vec<String> = lines
        .next()
        .map(|h| h.split(',').map(str::to_owned).collect())
        .unwrap_or_default();
    let rows = lines
        .map(|l| l.split(',').map(|v| v.parse().expect("number")).collect())
        .collect();
    (header, rows)
}

/// Column index by name.
pub fn col(header: &[String], name: &str) -> usize {
    header
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}
