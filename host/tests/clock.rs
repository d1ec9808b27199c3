//! The stamps of `softcatch netft` are the kernel's CLOCK_MONOTONIC, the same clock in every
//! process: another process's reading (Python's `time.monotonic_ns`, which is CLOCK_MONOTONIC on
//! Linux) taken between two of ours lies between them.

use softcatch_host::netft::{Clock, EpochClock, MonotonicClock};

#[test]
fn stamps_are_the_machine_wide_monotonic_clock() {
    let clock = MonotonicClock;
    let before = clock.now_ns();
    let out = std::process::Command::new("python3")
        .args(["-c", "import time; print(time.monotonic_ns())"])
        .output();
    let after = clock.now_ns();
    let Ok(out) = out else {
        println!("skipped: no python3 to read CLOCK_MONOTONIC from another process");
        return;
    };
    let theirs: u64 = String::from_utf8_lossy(&out.stdout).trim().parse().unwrap();
    println!("ours {before} .. {after}, another process {theirs}");
    assert!(
        before <= theirs && theirs <= after,
        "{before} {theirs} {after}"
    );
    // The epoch clock is process-local: it starts near zero instead.
    assert!(EpochClock::new().now_ns() < before);
}
