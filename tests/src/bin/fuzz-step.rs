//! `Catcher::step` fuzzed over random and garbage inputs at scale (`softcatch_tests::fuzz_step`,
//! the harness of `tests/tests/catcher_properties.rs`), single-threaded and deterministic for
//! a seed.
//!
//! Usage: `cargo run --release -p softcatch-tests --bin fuzz-step -- [--ticks N] [--seed S]
//! [--json]` (default 10⁷ ticks, the test's seed; `S` decimal or `0x…` hex).
//!
//! Prints ticks per method and phase, faults by reason, spoiled ticks by garbage kind,
//! allocations, violations by kind with the first examples, and wall time; with `--json` one
//! JSON object instead. Exits with status 1 if there was any violation.

use softcatch_tests::fuzz_step::{self, Config};

fn parse_u64(flag: &str, value: Option<String>) -> u64 {
    let Some(v) = value else {
        eprintln!("fuzz-step: {flag} needs a value");
        std::process::exit(2);
    };
    let v = v.replace('_', "");
    let parsed = match v.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => v.parse(),
    };
    parsed.unwrap_or_else(|_| {
        eprintln!("fuzz-step: {flag} must be a whole number, got `{v}`");
        std::process::exit(2);
    })
}

fn main() {
    let mut config = Config {
        ticks: 10_000_000,
        ..Config::default()
    };
    let mut json = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--ticks" => config.ticks = parse_u64("--ticks", args.next()) as usize,
            "--seed" => config.seed = parse_u64("--seed", args.next()),
            "--json" => json = true,
            other => {
                eprintln!("fuzz-step: unknown argument `{other}` (--ticks N, --seed S, --json)");
                std::process::exit(2);
            }
        }
    }
    let report = fuzz_step::run(config);
    if json {
        println!("{}", fuzz_step::json(&report));
    } else {
        print!("{}", fuzz_step::summary(&report));
    }
    if report.violation_count() > 0 {
        std::process::exit(1);
    }
}
