//! Seeded property test of the catching phase machine: 10⁵ `Catcher::step` ticks of random
//! and garbage inputs over all methods, every property of `softcatch_tests::fuzz_step` checked
//! (finite torques within τ_max and the rate limit, no panic, no allocation, the fault latched
//! with the reason its garbage implies, phase/status agreement, every phase visited by every
//! method). A failure lists the first violations of each kind, each naming the episode's seed,
//! method, kind, tick and input.
//!
//! The same harness runs 10⁷ ticks in release:
//! `cargo run --release -p softcatch-tests --bin fuzz-step -- --ticks 10000000`.

use softcatch_tests::fuzz_step::{self, Config};

/// Ticks over all methods, at least: about 4 s of CPU at the test profile's opt-level 1 (400 000
/// took four times as long for no phase the shorter run misses), enough for
/// every method to reach every phase; the 10⁷-tick runs are the binary's.
const TOTAL_TICKS: usize = 100_000;

#[test]
fn step_keeps_its_invariants_on_random_and_garbage_inputs() {
    let report = fuzz_step::run(Config {
        ticks: TOTAL_TICKS,
        ..Config::default()
    });
    print!("{}", fuzz_step::summary(&report));
    assert_eq!(
        report.violation_count(),
        0,
        "violations: {:?}\n{}",
        report.violations,
        report.examples.join("\n")
    );
}
