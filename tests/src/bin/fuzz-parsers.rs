//! The host's parsers fuzzed at scale (`softcatch_tests::fuzz_parsers`, the harness of
//! `tests/tests/parsers_fuzz.rs`), single-threaded and deterministic for a seed.
//!
//! Usage: `cargo run --release -p softcatch-tests --bin fuzz-parsers -- [--inputs N]
//! [--model-divisor D] [--motive-divisor D] [--seed S] [--target NAME]… [--json]` (default
//! 10⁶ inputs per target, a tenth of them for `model`, whose 168 kB file takes about 3 ms per
//! input, and a fifth for `motive`, which writes and reads two files per input; targets
//! `config`, `model`, `motive`, `rdt`, `shm`, all by default).
//!
//! Prints per target the inputs run, Ok/Err counts (also by mutation kind), violations by kind
//! with the first examples and wall time; with `--json` one JSON object instead. Exits with
//! status 1 if there was any violation.

use softcatch_tests::fuzz_parsers::{self, Config, TARGETS};

fn value(flag: &str, v: Option<String>) -> String {
    v.unwrap_or_else(|| {
        eprintln!("fuzz-parsers: {flag} needs a value");
        std::process::exit(2);
    })
}

fn number(flag: &str, v: Option<String>) -> u64 {
    let v = value(flag, v).replace('_', "");
    let parsed = match v.strip_prefix("0x") {
        Some(hex) => u64::from_str_radix(hex, 16),
        None => v.parse(),
    };
    parsed.unwrap_or_else(|_| {
        eprintln!("fuzz-parsers: {flag} must be a whole number, got `{v}`");
        std::process::exit(2);
    })
}

fn main() {
    let mut config = Config {
        inputs: 1_000_000,
        targets: Vec::new(),
        ..Config::default()
    };
    let mut json = false;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--inputs" => config.inputs = number("--inputs", args.next()) as usize,
            "--model-divisor" => {
                config.model_divisor = number("--model-divisor", args.next()) as usize
            }
            "--motive-divisor" => {
                config.motive_divisor = number("--motive-divisor", args.next()) as usize
            }
            "--seed" => config.seed = number("--seed", args.next()),
            "--target" => {
                let t = value("--target", args.next());
                match TARGETS.iter().find(|n| **n == t) {
                    Some(n) => config.targets.push(n),
                    None => {
                        eprintln!(
                            "fuzz-parsers: unknown target `{t}` ({})",
                            TARGETS.join(", ")
                        );
                        std::process::exit(2);
                    }
                }
            }
            "--json" => json = true,
            other => {
                eprintln!(
                    "fuzz-parsers: unknown argument `{other}` (--inputs N, --model-divisor D, \
                     --motive-divisor D, --seed S, --target NAME, --json)"
                );
                std::process::exit(2);
            }
        }
    }
    if config.targets.is_empty() {
        config.targets = TARGETS.to_vec();
    }
    let report = fuzz_parsers::run(&config);
    if json {
        println!("{}", fuzz_parsers::json(&report));
    } else {
        print!("{}", fuzz_parsers::summary(&report));
    }
    if report.violation_count() > 0 {
        std::process::exit(1);
    }
}
