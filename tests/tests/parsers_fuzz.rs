//! Seeded, structure-aware fuzzing of the host's parsers (configuration TOML, model JSON,
//! Motive and EMG CSV, Net F/T RDT records) and of the checks applied to received shared-memory
//! messages: no panic, errors that name the mutated field, invalid inputs refused, nothing
//! written to disk (`softcatch_tests::fuzz_parsers`). CI-sized; the big runs are the binary's:
//! `cargo run --release -p softcatch-tests --bin fuzz-parsers -- --inputs 1000000`.

use softcatch_tests::fuzz_parsers::{self, Config};

#[test]
fn parsers_survive_mutated_inputs_and_name_the_field() {
    let report = fuzz_parsers::run(&Config::default());
    print!("{}", fuzz_parsers::summary(&report));
    assert_eq!(
        report.violation_count(),
        0,
        "{}",
        fuzz_parsers::summary(&report)
    );
}

/// The parser fixes the fuzzer led to, one case each.
mod found {
    use std::path::PathBuf;

    use softcatch_core::catcher::CatcherConfig;
    use softcatch_host::config;
    use softcatch_host::learn::model::ModelFile;
    use softcatch_host::learn::motive::{AxisMap, MarkerNames, read_emg, read_motive};

    fn config_error(text: &str) -> String {
        let base = CatcherConfig::default();
        let e = config::parse(text, "t.toml", base)
            .err()
            .or_else(|| config::parse_ball(text, "t.toml").err())
            .or_else(|| config::parse_robot(text, "t.toml").err());
        match e {
            Some(e) => e.to_string(),
            None => panic!("refused: {text}"),
        }
    }

    #[test]
    fn ball_values_are_checked_when_the_file_is_read() {
        // Were accepted unchecked (a NaN or infinite radius reached the simulation).
        for (text, key) in [
            ("[ball]\nradius = inf", "ball.radius"),
            ("[ball]\nmass = -0.5", "ball.mass"),
            ("[ball]\nrestitution = nan", "ball.restitution"),
            ("[ball]\ncontact_stiffness = 0.0", "ball.contact_stiffness"),
        ] {
            let e = config_error(text);
            assert!(e.contains(key), "{text}: {e}");
        }
        assert!(config::parse_ball("[ball]\npreset = \"soft\"\nmass = 0.2", "t").is_ok());
    }

    #[test]
    fn arrays_must_have_exactly_their_length() {
        // serde's fixed-size arrays took the first three of four values and ignored the rest.
        let e = config_error("[planner]\nworkspace_min = [0.2, -0.6, 0.1, 5.0]");
        assert!(
            e.contains("workspace_min") && e.contains("invalid length 4"),
            "{e}"
        );
        let e = config_error("[robot]\nstart_q = [0.0, 0.0]");
        assert!(e.contains("start_q"), "{e}");
    }

    #[test]
    fn planner_axis_errors_name_the_file_key() {
        // The core names the axis's fields (`axis rx: limits.velocity_max`).
        for (text, key) in [
            (
                "[planner]\nangular_velocity_max = nan",
                "angular_velocity_max",
            ),
            ("[planner]\nvertical_gamma = inf", "vertical_gamma"),
            ("[planner]\nvertical_beta = 0.0", "vertical_beta"),
            (
                "[planner]\nworkspace_max = [0.8, 0.6, -1.0]",
                "workspace_max",
            ),
        ] {
            let e = config_error(text);
            assert!(e.contains(key), "{text}: {e}");
        }
    }

    fn model_value() -> serde_json::Value {
        let path =
            PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/models/post_catch.json");
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn model_type_errors_name_the_line() {
        // Were reported without any location (`invalid type: string, expected f64`).
        let mut v = model_value();
        v["stiffness"]["stiffness_max"] = serde_json::json!("fuzz");
        let text = serde_json::to_string_pretty(&v).unwrap();
        let line = text.lines().position(|l| l.contains("\"fuzz\"")).unwrap() + 1;
        let e = ModelFile::from_json(&text).unwrap_err().to_string();
        assert!(e.contains(&format!("line {line} ")), "line {line}: {e}");
    }

    #[test]
    fn a_kmp_list_of_the_wrong_length_names_the_inputs_too() {
        let mut v = model_value();
        v["kmp"]["inputs"].as_array_mut().unwrap().pop();
        let text = serde_json::to_string(&v).unwrap();
        let e = ModelFile::from_json(&text).unwrap().build().unwrap_err();
        assert!(e.to_string().contains("kmp.inputs"), "{e}");
    }

    #[test]
    fn a_component_error_names_the_file_key() {
        // Was named by the core's split of the component (`input_variance`), a key the file
        // does not have.
        let mut v = model_value();
        v["stiffness"]["gmm"]["components"][2]["covariance"][0][0] = serde_json::json!(0.0);
        let text = serde_json::to_string(&v).unwrap();
        let e = ModelFile::from_json(&text).unwrap().build().unwrap_err();
        assert_eq!(
            e.field, "stiffness.gmm.components[2].covariance[0][0]",
            "{e}"
        );
    }

    const NAMES: &str = "right_shoulder=A,right_elbow=B,right_hand=C,left_shoulder=D,\
                         left_elbow=E,left_hand=F";

    fn motive(rows: &[&str]) -> String {
        let mut s = String::from("Format Version,1.23,Length Units,Meters\n,,");
        let markers: Vec<String> = "ABCDEF"
            .chars()
            .flat_map(|m| [m.to_string(), m.to_string(), m.to_string()])
            .collect();
        s.push_str(&markers.join(","));
        s.push_str("\n,,");
        s.push_str(&vec!["Position"; 18].join(","));
        s.push_str("\nFrame,Time (Seconds),");
        s.push_str(&["X", "Y", "Z"].repeat(6).join(","));
        s.push('\n');
        for r in rows {
            s.push_str(r);
            s.push('\n');
        }
        s
    }

    fn write(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("softcatch-found-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        p
    }

    #[test]
    fn motive_and_emg_refuse_non_finite_and_unordered_values() {
        let names = MarkerNames::parse(NAMES).unwrap();
        let axes = AxisMap::parse("x=z,y=x,z=y").unwrap();
        let row = |frame: usize, t: &str, first: &str| {
            format!("{frame},{t},{first}{}", ",1.0".repeat(17))
        };
        let ok = motive(&[&row(0, "0.0", "1.0"), &row(1, "0.004", "1.0")]);
        assert!(read_motive(&write("ok.csv", &ok), &names, &axes, 3).is_ok());
        // `f64::from_str` reads "NaN" and "inf": both were accepted as marker positions and
        // times.
        for (i, (t, x)) in [
            ("0.004", "NaN"),
            ("0.004", "inf"),
            ("inf", "1.0"),
            ("-1.0", "1.0"),
        ]
        .into_iter()
        .enumerate()
        {
            let text = motive(&[&row(0, "0.0", "1.0"), &row(1, t, x)]);
            let e = read_motive(&write(&format!("bad{i}.csv"), &text), &names, &axes, 3)
                .unwrap_err()
                .to_string();
            let named = if x == "1.0" {
                "Time (Seconds)"
            } else {
                "`A` X"
            };
            assert!(e.contains(named) && e.contains(":6:"), "{t} {x}: {e}");
        }
        let emg = "time,right_biceps,left_biceps\n0.0,0.1,0.2\n0.004,0.1,0.2\n0.002,0.1,0.2\n";
        let e = read_emg(&write("emg.csv", emg)).unwrap_err().to_string();
        assert!(e.contains(":4:") && e.contains("does not increase"), "{e}");
    }
}
