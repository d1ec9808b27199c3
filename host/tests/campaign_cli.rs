//! `softcatch campaign` end to end on a small campaign (12 runs of 1 s): one JSON object of the
//! documented shape whose counts add up; the same results for one and two worker threads; a
//! replay file that `softcatch sim --replay` reruns to the same metrics, bit for bit; bad
//! flags and replay files refused with a message that names them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use serde_json::Value;

fn softcatch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(args)
        .output()
        .expect("the softcatch binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "softcatch-campaign-test-{}-{name}",
        std::process::id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A 12-run campaign of 1 s runs into `out` with `jobs` threads; its JSON and CSV.
fn campaign(out: &Path, jobs: &str, extra: &[&str]) -> (Value, String) {
    let mut args = vec![
        "campaign",
        "--runs",
        "12",
        "--seed",
        "5",
        "--duration",
        "1",
        "--jobs",
        jobs,
        "--json",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = softcatch(&args);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let stdout = String::from_utf8(o.stdout).unwrap();
    assert_eq!(
        stdout.trim().lines().count(),
        1,
        "one JSON object: {stdout}"
    );
    let json: Value = serde_json::from_str(stdout.trim()).unwrap();
    let csv = std::fs::read_to_string(out.join("campaign.csv")).unwrap();
    (json, csv)
}

/// The CSV without the wall-time column (the last).
fn without_wall_time(csv: &str) -> Vec<String> {
    csv.lines()
        .map(|l| l.rsplit_once(',').map_or(l, |(a, _)| a).to_owned())
        .collect()
}

#[test]
fn json_shape_counts_and_jobs_independence() {
    let (one, csv_one) = campaign(&scratch("jobs1"), "1", &[]);
    let (two, csv_two) = campaign(&scratch("jobs2"), "2", &[]);
    assert_eq!(one["runs"], 12);
    assert_eq!(one["seed"], 5);
    assert!(one["wall_time_s"].as_f64().unwrap() > 0.0);
    let methods = one["methods"].as_object().unwrap();
    assert_eq!(methods.len(), 3);
    let mut total = 0;
    for name in ["fp-ic", "vm-ic", "vm-vic"] {
        let m = &methods[name];
        let runs = m["runs"].as_u64().unwrap();
        let caught = m["caught"].as_u64().unwrap();
        assert_eq!(runs, 4, "{name}");
        let failures: u64 = m["failures"]
            .as_object()
            .unwrap()
            .values()
            .map(|v| v.as_u64().unwrap())
            .sum();
        assert_eq!(caught + failures, runs, "{name}: {m}");
        let rate = m["success_rate"].as_f64().unwrap();
        assert!((rate - caught as f64 / runs as f64).abs() < 1e-12);
        let ci = m["ci95"].as_array().unwrap();
        let (lo, hi) = (ci[0].as_f64().unwrap(), ci[1].as_f64().unwrap());
        assert!(
            0.0 <= lo && lo <= rate && rate <= hi && hi <= 1.0,
            "{name}: {ci:?}"
        );
        let e = &m["in_envelope"];
        assert!(e["caught"].as_u64().unwrap() <= e["runs"].as_u64().unwrap());
        assert!(e["runs"].as_u64().unwrap() <= runs);
        total += runs;
    }
    assert_eq!(total, 12);
    // The same runs, whatever the number of threads.
    assert_eq!(one["methods"], two["methods"]);
    assert_eq!(without_wall_time(&csv_one), without_wall_time(&csv_two));
    assert_eq!(csv_one.lines().count(), 13);
}

#[test]
fn a_replay_reruns_the_same_run() {
    let out = scratch("replay");
    let (_, csv) = campaign(&out, "2", &["--keep-all", "--methods", "vm-vic"]);
    let header: Vec<&str> = csv.lines().next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    // A run that touched the plate: its metrics are not trivially zero.
    let row: Vec<&str> = csv
        .lines()
        .skip(1)
        .map(|l| l.split(',').collect::<Vec<_>>())
        .find(|r| !r[col("impact_rel_velocity_mps")].is_empty())
        .expect("some run hit the plate");
    let file = out.join("replay").join(format!("{}.json", row[col("id")]));
    let o = softcatch(&[
        "sim",
        "--replay",
        file.to_str().unwrap(),
        "--json",
        "--no-plots",
        "--out",
        out.join("sim").to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8(o.stdout).unwrap();
    let sim: Value = serde_json::from_str(&text).unwrap();
    assert_eq!(sim["outcome"], row[col("outcome")]);
    let exact = |json: &str, csv: &str| {
        let a = raw_numbers(&text, json).into_iter().fold(0.0, f64::max);
        let b: f64 = row[col(csv)].parse().unwrap();
        assert_eq!(a.to_bits(), b.to_bits(), "{json}: {a} vs {b}");
    };
    exact("fmax_n", "fmax_n");
    exact("impact_rel_velocity_mps", "impact_rel_velocity_mps");
    exact("peak_norm_tau_j", "peak_tau_j_ratio");
}

/// The number (or array of numbers) of `key` in the JSON text `text`, read with Rust's exact
/// parser: serde_json's default one may be an ulp off, which a bit-for-bit check would see.
fn raw_numbers(text: &str, key: &str) -> Vec<f64> {
    let start = text.find(&format!("\"{key}\":")).unwrap() + key.len() + 3;
    let rest = text[start..].trim_start();
    let end = if rest.starts_with('[') {
        rest.find(']').unwrap() + 1
    } else {
        rest.find([',', '}']).unwrap()
    };
    rest[..end]
        .trim_matches(['[', ']'])
        .split(',')
        .map(|x| x.trim().parse().unwrap())
        .collect()
}

fn fails_naming(args: &[&str], needle: &str) {
    let o = softcatch(args);
    assert!(!o.status.success(), "{args:?} should fail");
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains(needle), "{args:?}: `{needle}` not in: {err}");
}

#[test]
fn bad_input_is_refused_by_name() {
    let out = scratch("errors");
    let o = out.to_str().unwrap();
    fails_naming(&["campaign", "--runs", "0", "--out", o], "--runs");
    fails_naming(
        &["campaign", "--runs", "3", "--jobs", "0", "--out", o],
        "--jobs",
    );
    fails_naming(
        &["campaign", "--runs", "3", "--duration", "0", "--out", o],
        "--duration",
    );
    fails_naming(
        &["campaign", "--runs", "3", "--methods", "vm-x", "--out", o],
        "vm-x",
    );
    let file = out.join("a-file");
    std::fs::write(&file, "not a folder").unwrap();
    let under_file = file.join("out");
    fails_naming(
        &[
            "campaign",
            "--runs",
            "3",
            "--out",
            under_file.to_str().unwrap(),
        ],
        "--out",
    );
    let replay = out.join("bad.json");
    std::fs::write(&replay, r#"{"version": 1, "method": "vm-vic"}"#).unwrap();
    fails_naming(
        &["sim", "--replay", replay.to_str().unwrap(), "--out", o],
        "height",
    );
    std::fs::write(&replay, "{").unwrap();
    fails_naming(
        &["sim", "--replay", replay.to_str().unwrap(), "--out", o],
        "bad.json",
    );
}
