//! `softcatch sim` end to end: each method on the default scenario prints one JSON object with
//! every documented field and values that obey the physics' invariants; the table leads with
//! the outcome in words, stays aligned and never prints a negative zero; bad flags, config and
//! model files are refused with a message that names them.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn softcatch(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(args)
        .output()
        .expect("the softcatch binary runs")
}

fn scratch(name: &str) -> PathBuf {
    let dir =
        std::env::temp_dir().join(format!("softcatch-sim-test-{}-{name}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

const FIELDS: [&str; 30] = [
    "method",
    "ft_filter",
    "ball",
    "joints",
    "peak_norm_tau_j",
    "contact_duration_ms",
    "height_m",
    "outcome",
    "outcome_text",
    "safety_stop",
    "safety_reason",
    "ball_on_plate",
    "loi_ns",
    "dri",
    "bti_ms",
    "energy_j",
    "fmax_n",
    "impact_rel_velocity_mps",
    "plate_velocity_at_contact_mps",
    "peak_norm_torque",
    "settle_time_s",
    "impact_time_s",
    "bti_contact_ms",
    "wall_time_s",
    "final_phase",
    "fault",
    "predicted_rel_velocity_mps",
    "impact_forecast_worst_ratio",
    "contact_declared_s",
    "hold_s",
];

#[test]
fn each_method_prints_valid_json_with_every_field() {
    let out = scratch("json");
    for method in ["fp-ic", "vm-ic", "vm-vic"] {
        let o = softcatch(&[
            "sim",
            "--method",
            method,
            "--json",
            "--no-plots",
            "--out",
            out.to_str().unwrap(),
        ]);
        let stdout = String::from_utf8_lossy(&o.stdout);
        assert!(
            o.status.success(),
            "{method}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        let v: serde_json::Value = serde_json::from_str(stdout.trim())
            .unwrap_or_else(|e| panic!("{method}: not one JSON object ({e}): {stdout}"));
        println!("{v}");
        for f in FIELDS {
            assert!(v.get(f).is_some(), "{method}: field {f} missing: {v}");
        }
        assert_eq!(v["method"], method);
        assert_eq!(
            v["height_m"].as_f64(),
            Some(softcatch_host::sim::Scenario::default().height)
        );
        let weight = 0.5 * 9.81;
        let fmax = v["fmax_n"].as_f64().unwrap();
        assert!(
            fmax >= weight,
            "{method}: F_max {fmax} below the ball's weight"
        );
        let bti = v["bti_ms"].as_f64().unwrap();
        assert!(bti >= 0.0, "{method}: BTI {bti}");
        assert!(v["energy_j"].as_f64().unwrap().is_finite(), "{method}");
        let torques = v["peak_norm_torque"].as_array().unwrap();
        assert_eq!(torques.len(), 7);
        for t in torques {
            let t = t.as_f64().unwrap();
            assert!((0.0..=1.0).contains(&t), "{method}: normalised torque {t}");
        }
        // The default scenario is caught by every method on this fixture (checked in detail by
        // tests/tests/catcher_closed_loop.rs): no safety stop, the ball on the plate.
        assert_eq!(v["safety_stop"], false, "{method}: {v}");
        assert!(v["safety_reason"].is_null(), "{method}: {v}");
        assert_eq!(v["ball_on_plate"], true, "{method}: {v}");
        assert_eq!(v["outcome"], "caught", "{method}: {v}");
        let text = v["outcome_text"].as_str().unwrap();
        let hold = v["hold_s"].as_f64().unwrap();
        assert_eq!(
            text,
            format!("caught and held (Hold at {hold:.2} s)"),
            "{method}"
        );
        let rel = v["impact_rel_velocity_mps"].as_f64().unwrap();
        assert!(rel > 0.0 && rel < 2.5, "{method}: closing speed {rel}");
        // FP-IC waits where it is; velocity matching moves the plate down with the ball.
        let plate = v["plate_velocity_at_contact_mps"].as_f64().unwrap();
        assert!(plate.is_finite(), "{method}: plate velocity {plate}");
        if method == "fp-ic" {
            assert!(plate.abs() < 0.02, "{method}: plate velocity {plate}");
        } else {
            assert!(plate < -0.05, "{method}: plate velocity {plate}");
        }
        // The robot's reflex thresholds, from the forecast, never below the fixed ones.
        let k = &v["collision_thresholds"];
        let floor = softcatch_core::limits::CollisionThresholds::catching();
        for (key, floor) in [
            ("joint_torque_nm", &floor.joint_torque[..]),
            ("cartesian", &floor.cartesian[..]),
        ] {
            let t = k[key]
                .as_array()
                .unwrap_or_else(|| panic!("{method}: {key}: {k}"));
            assert_eq!(t.len(), floor.len());
            for (t, f) in t.iter().zip(floor) {
                assert!(t.as_f64().unwrap() >= *f, "{method}: {key} {t} below {f}");
            }
        }
        let csv = std::fs::read_to_string(out.join(format!("{method}_log.csv"))).unwrap();
        let mut lines = csv.lines();
        let header = lines.next().unwrap();
        assert!(header.starts_with("time,phase,ee_x"), "{header}");
        let columns = header.split(',').count();
        let rows: Vec<_> = lines.collect();
        assert_eq!(rows.len(), 2000, "{method}: one row per 1 ms tick over 2 s");
        assert!(rows.iter().all(|r| r.split(',').count() == columns));
    }
}

#[test]
fn the_table_and_figures_are_written() {
    let out = scratch("plots");
    let o = softcatch(&["sim", "--duration", "1", "--out", out.to_str().unwrap()]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    for row in ["F_max", "LOI", "DRI", "BTI", "safety stop", "wall time"] {
        assert!(text.contains(row), "{row} missing from\n{text}");
    }
    for f in [
        "vm-vic_force_stiffness.png",
        "vm-vic_velocity_position.png",
        "vm-vic_joint_torques.png",
    ] {
        let bytes = std::fs::read(out.join(f)).unwrap();
        assert_eq!(&bytes[1..4], b"PNG", "{f}");
    }
}

/// Tokens of `text` that are a zero written with a minus sign (`-0`, `-0.00`).
fn negative_zeros(text: &str) -> Vec<&str> {
    text.split_whitespace()
        .map(|t| t.trim_matches(|c: char| matches!(c, '(' | ')' | ',' | ';' | ':')))
        .filter(|t| t.starts_with('-') && t.parse::<f64>().is_ok_and(|x| x == 0.0))
        .collect()
}

#[test]
fn the_table_leads_with_the_outcome_and_never_prints_minus_zero() {
    let out = scratch("table");
    // A nearly dead ball on a plate held still never leaves it: both BTIs are zero, which the
    // metrics sum to −0.
    let o = softcatch(&[
        "sim",
        "--method",
        "fp-ic",
        "--height",
        "0.17",
        "--restitution",
        "0.05",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let text = String::from_utf8_lossy(&o.stdout);
    println!("{text}");
    let lines: Vec<&str> = text.lines().collect();
    assert!(lines[0].starts_with("softcatch sim — fp-ic"), "{text}");
    let first = lines[1];
    assert!(
        first.starts_with("  outcome ") && first.contains("caught and held (Hold at "),
        "the first row must say what happened: {first}"
    );
    let bti = lines
        .iter()
        .find_map(|l| l.strip_prefix("  BTI (F_z ≥ 0)"))
        .and_then(|v| v.trim().strip_suffix(" ms"))
        .and_then(|v| v.parse::<f64>().ok());
    assert_eq!(
        bti,
        Some(0.0),
        "this run is meant to have a zero BTI:\n{text}"
    );
    assert!(!text.contains("-0 "), "{text}");
    assert_eq!(negative_zeros(&text), Vec::<&str>::new(), "{text}");
    // Every row's value starts in the same column.
    for l in &lines[1..] {
        let chars: Vec<char> = l.chars().collect();
        if l.starts_with("  wrote ") {
            continue;
        }
        assert!(
            chars.len() > 31 && chars[30] == ' ' && chars[31] != ' ',
            "misaligned row: {l:?}"
        );
    }
    let plate = lines
        .iter()
        .find(|l| l.starts_with("  plate velocity at contact "))
        .unwrap_or_else(|| panic!("no plate velocity row:\n{text}"));
    assert!(plate.ends_with(" m/s (down)"), "{plate}");
}

#[test]
fn a_ball_released_beside_the_plate_is_reported_dropped() {
    let out = scratch("dropped");
    let args = [
        "sim",
        "--offset-x",
        "0.2",
        "--duration",
        "1",
        "--no-plots",
        "--out",
        out.to_str().unwrap(),
    ];
    let o = softcatch(&[&args[..], &["--json"]].concat());
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    println!("{v}");
    assert_eq!(v["outcome"], "dropped", "{v}");
    let words = v["outcome_text"].as_str().unwrap();
    assert!(
        words.starts_with("dropped: ball missed the plate, hit the floor at "),
        "{words}"
    );
    assert!(v["plate_velocity_at_contact_mps"].is_null(), "{v}");
    assert_eq!(v["ball_on_plate"], false);
    let o = softcatch(&args);
    let text = String::from_utf8_lossy(&o.stdout);
    let first = text.lines().nth(1).unwrap_or_default();
    assert_eq!(first, format!("  {:<28} {words}", "outcome"));
    assert!(
        text.contains("  plate velocity at contact    —\n"),
        "{text}"
    );
    assert_eq!(negative_zeros(&text), Vec::<&str>::new(), "{text}");
}

fn refused(args: &[&str], names: &[&str]) {
    let o = softcatch(args);
    let stderr = String::from_utf8_lossy(&o.stderr);
    println!("{args:?} -> {stderr}");
    assert!(!o.status.success(), "{args:?} was accepted");
    for n in names {
        assert!(stderr.contains(n), "{args:?}: `{n}` not named in: {stderr}");
    }
}

#[test]
fn a_drop_the_thresholds_were_not_set_for_is_refused_before_release() {
    // The thresholds cover drops up to 0.45 m; the forecast of one from 0.8 m trips joint 2's.
    let out = scratch("refused");
    let dir = out.to_str().unwrap();
    refused(
        &["sim", "--height", "0.8", "--no-plots", "--out", dir],
        &[
            "refused before release",
            "joint 2 external torque",
            "collision threshold",
            "from up to 0.45 m",
        ],
    );
    assert!(
        !out.join("vm-vic_log.csv").exists(),
        "a refused drop wrote its log"
    );
    // At the design drop itself, off-centre, the ball is released and caught.
    let o = softcatch(&[
        "sim",
        "--height",
        "0.45",
        "--offset-x",
        "0.03",
        "--offset-y",
        "0.03",
        "--json",
        "--no-plots",
        "--out",
        dir,
    ]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["safety_stop"], false, "{v}");
}

#[test]
fn bad_flag_values_are_refused_by_name() {
    refused(&["sim", "--height", "-1"], &["height"]);
    refused(&["sim", "--height", "tall"], &["--height"]);
    refused(&["sim", "--restitution", "1.5"], &["restitution"]);
    refused(&["sim", "--ball-mass", "NaN"], &["ball-mass"]);
    refused(&["sim", "--method", "juggle"], &["--method"]);
}

#[test]
fn bad_config_and_model_files_are_refused_by_name() {
    let dir = scratch("files");
    let missing = dir.join("absent.toml");
    refused(
        &["sim", "--config", missing.to_str().unwrap()],
        &["absent.toml"],
    );
    let typo = dir.join("typo.toml");
    std::fs::write(&typo, "[catcher]\npre_catch_stifness = 750.0\n").unwrap();
    refused(
        &["sim", "--config", typo.to_str().unwrap()],
        &["typo.toml", "pre_catch_stifness"],
    );
    let range = dir.join("range.toml");
    std::fs::write(&range, "[catcher]\njoint_speed_fraction = 3.0\n").unwrap();
    refused(
        &["sim", "--config", range.to_str().unwrap()],
        &["range.toml", "joint_speed_fraction"],
    );
    let tilt = dir.join("tilt.toml");
    std::fs::write(&tilt, "[level]\nmax_tilt = 2.0\n").unwrap();
    refused(
        &["sim", "--config", tilt.to_str().unwrap()],
        &["tilt.toml", "catcher.level.max_tilt"],
    );
    let level_typo = dir.join("level.toml");
    std::fs::write(&level_typo, "[level]\nfrequncy = 1.0\n").unwrap();
    refused(
        &["sim", "--config", level_typo.to_str().unwrap()],
        &["level.toml", "frequncy"],
    );
    let model = dir.join("model.json");
    std::fs::write(&model, "{ \"format\": ").unwrap();
    refused(
        &["sim", "--model", model.to_str().unwrap()],
        &["model.json"],
    );
}

/// `sim --method fp-ic --json` for `duration` seconds with `extra` flags, writing into `out`.
fn fp_ic_json(out: &Path, duration: &str, extra: &[&str]) -> serde_json::Value {
    let out = out.to_str().unwrap();
    let mut args = vec![
        "sim",
        "--method",
        "fp-ic",
        "--json",
        "--no-plots",
        "--duration",
        duration,
        "--out",
        out,
    ];
    args.extend_from_slice(extra);
    let o = softcatch(&args);
    assert!(
        o.status.success(),
        "{extra:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    serde_json::from_slice(&o.stdout).unwrap()
}

#[test]
fn a_valid_config_changes_the_run() {
    let dir = scratch("config");
    let soft = dir.join("soft.toml");
    std::fs::write(
        &soft,
        "[catcher]\npre_catch_stiffness = 300.0\n[controller]\ndamping = \"element-wise\"\n",
    )
    .unwrap();
    let run = |extra: &[&str]| fp_ic_json(&dir.join("out"), "1", extra);
    let base = run(&[]);
    let softer = run(&["--config", soft.to_str().unwrap()]);
    println!(
        "F_max default {} / softer {}",
        base["fmax_n"], softer["fmax_n"]
    );
    assert_ne!(base["fmax_n"], softer["fmax_n"]);
}

#[test]
fn the_ball_preset_and_the_joints_change_the_run() {
    let dir = scratch("presets");
    let run = |extra: &[&str]| fp_ic_json(&dir.join("out"), "0.6", extra);
    let rubber = run(&[]);
    let soft = run(&["--ball", "soft"]);
    let duration = |v: &serde_json::Value| v["contact_duration_ms"].as_f64().unwrap();
    let fmax = |v: &serde_json::Value| v["fmax_n"].as_f64().unwrap();
    println!(
        "rubber: {} ms, {} N; soft: {} ms, {} N",
        duration(&rubber),
        fmax(&rubber),
        duration(&soft),
        fmax(&soft)
    );
    assert_eq!(
        (rubber["ball"].as_str(), soft["ball"].as_str()),
        (Some("rubber"), Some("soft"))
    );
    // The deformable ball's impact lasts longer and pushes less.
    assert!(duration(&soft) >= 20.0 && duration(&soft) > 2.0 * duration(&rubber));
    assert!(fmax(&soft) < 0.7 * fmax(&rubber));
    // Rigid joints measure the set-point (no friction here); elastic ones their springs.
    let torques = |v: &serde_json::Value, key: &str| -> Vec<f64> {
        v[key]
            .as_array()
            .unwrap()
            .iter()
            .map(|x| x.as_f64().unwrap())
            .collect()
    };
    let rigid = run(&["--joints", "rigid"]);
    assert_eq!(rigid["joints"], "rigid");
    assert_eq!(rubber["joints"], "elastic");
    for (a, b) in torques(&rigid, "peak_norm_tau_j")
        .iter()
        .zip(torques(&rigid, "peak_norm_torque"))
    {
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
    }
    let elastic_gap = torques(&rubber, "peak_norm_tau_j")
        .iter()
        .zip(torques(&rubber, "peak_norm_torque"))
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    assert!(elastic_gap > 1e-3, "{elastic_gap}");
    // A configuration's [ball] section picks the preset; --ball overrides it.
    let file = dir.join("ball.toml");
    std::fs::write(&file, "[ball]\npreset = \"soft\"\nmass = 0.4\n").unwrap();
    let from_file = run(&["--config", file.to_str().unwrap()]);
    assert_eq!(from_file["ball"], "soft");
    let overridden = run(&["--config", file.to_str().unwrap(), "--ball", "rubber"]);
    assert_eq!(overridden["ball"], "rubber");
    let bad = dir.join("bad_ball.toml");
    std::fs::write(&bad, "[ball]\npreset = \"glass\"\n").unwrap();
    refused(
        &["sim", "--config", bad.to_str().unwrap()],
        &["bad_ball.toml", "ball.preset", "glass"],
    );
    refused(&["sim", "--joint-stiffness", "0"], &["joint-stiffness"]);
    // The Net F/T box's 35 Hz filter smooths the spike the sensor reports.
    let filtered = run(&["--ft-filter", "35"]);
    assert_eq!(filtered["ft_filter"], "35");
    assert!(
        fmax(&filtered) < 0.7 * fmax(&rubber),
        "{} vs {}",
        fmax(&filtered),
        fmax(&rubber)
    );
    refused(&["sim", "--ft-filter", "40"], &["40", "838"]);
}
