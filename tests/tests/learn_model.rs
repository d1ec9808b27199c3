//! The shipped default model is what `softcatch learn` makes from the committed
//! demonstrations, and loading refuses corrupted model files, naming the field.
//!
//! `SOFTCATCH_BLESS=1 cargo test -p softcatch-tests --test learn_model -- default`
//! rewrites fixtures/models/post_catch.json after a deliberate change of the chain.

use std::path::PathBuf;

use serde_json::Value;
use softcatch_host::learn::model::ModelFile;
use softcatch_host::learn::{LearnSettings, learn};

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn default_model_text() -> String {
    std::fs::read_to_string(root().join("fixtures/models/post_catch.json")).unwrap()
}

/// Largest relative difference between two JSON trees; `None` if their shapes or non-numeric
/// values differ.
fn max_difference(a: &Value, b: &Value) -> Option<f64> {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64()?, y.as_f64()?);
            Some((x - y).abs() / x.abs().max(y.abs()).max(1e-12))
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .map(|(p, q)| max_difference(p, q))
            .try_fold(0.0_f64, |m, d| d.map(|d| m.max(d))),
        (Value::Object(x), Value::Object(y)) if x.len() == y.len() => x
            .iter()
            .map(|(k, p)| max_difference(p, y.get(k)?))
            .try_fold(0.0_f64, |m, d| d.map(|d| m.max(d))),
        _ => (a == b).then_some(0.0),
    }
}

#[test]
fn default_model_is_regenerated_from_the_committed_demonstrations() {
    let start = std::time::Instant::now();
    let model = learn(&root().join("fixtures/demos"), &LearnSettings::default()).unwrap();
    let elapsed = start.elapsed().as_secs_f64();
    println!("learn on the committed demonstrations: {elapsed:.3} s (test profile)");
    // Target: `softcatch learn` ≤ 2 s; the test profile is slower than a release build.
    assert!(elapsed < 2.0, "learning took {elapsed} s");
    let path = root().join("fixtures/models/post_catch.json");
    if std::env::var_os("SOFTCATCH_BLESS").is_some() {
        std::fs::write(&path, model.to_json()).unwrap();
    }
    let mut fresh: Value = serde_json::from_str(&model.to_json()).unwrap();
    let mut shipped: Value = serde_json::from_str(&default_model_text()).unwrap();
    // The writer's version is provenance, not content.
    for v in [&mut fresh, &mut shipped] {
        v["provenance"]["softcatch"] = Value::Null;
    }
    let d = max_difference(&fresh, &shipped).expect("the model files differ in shape or text");
    assert!(
        d < 1e-9,
        "the shipped model differs from a fresh one by {d:e} (relative)"
    );
    ModelFile::from_json(&default_model_text())
        .unwrap()
        .build()
        .unwrap();
}

/// Applies `corrupt` to the parsed default model and returns the field the loader blames.
fn blamed_text(corrupt: impl FnOnce(&mut Value)) -> String {
    let mut v: Value = serde_json::from_str(&default_model_text()).unwrap();
    corrupt(&mut v);
    let text = serde_json::to_string(&v).unwrap();
    match ModelFile::from_json(&text).and_then(|f| f.build()) {
        Ok(_) => panic!("a corrupted model was accepted"),
        Err(e) => e.field,
    }
}

/// Applies `corrupt` to the typed default model (for values JSON cannot hold, such as NaN).
fn blamed_typed(corrupt: impl FnOnce(&mut ModelFile)) -> String {
    let mut f = ModelFile::from_json(&default_model_text()).unwrap();
    corrupt(&mut f);
    f.build().expect_err("a corrupted model was accepted").field
}

#[test]
fn corrupted_files_are_refused_naming_the_field() {
    assert_eq!(blamed_text(|v| v["version"] = 2.into()), "version");
    assert_eq!(blamed_text(|v| v["format"] = "gmm".into()), "format");
    assert_eq!(
        blamed_text(|v| v
            .as_object_mut()
            .unwrap()
            .remove("kmp")
            .map(|_| ())
            .unwrap()),
        "<file>"
    );
    assert_eq!(
        blamed_text(|v| {
            v["trajectory"]["components"][2]["mean"]
                .as_array_mut()
                .unwrap()
                .pop();
        }),
        "trajectory.components[2].mean"
    );
    assert_eq!(
        blamed_text(|v| v["trajectory"]["components"][1]["covariance"][3][3] = (-1.0).into()),
        "trajectory.components[1].covariance"
    );
    assert_eq!(
        blamed_text(|v| v["stiffness"]["gmm"]["components"][0]["weight"] = 0.9.into()),
        "stiffness.gmm.components.weight (sum)"
    );
    assert_eq!(
        blamed_text(|v| v["stiffness"]["displacement_max"] = (-0.1).into()),
        "stiffness.displacement_max"
    );
    assert_eq!(
        blamed_text(|v| v["kmp"]["inputs"][5] = 0.0.into()),
        "kmp.inputs[5]"
    );
    assert_eq!(
        blamed_text(|v| {
            v["kmp"]["weight_gain"][4][2]
                .as_array_mut()
                .unwrap()
                .push(0.0.into());
        }),
        "kmp.weight_gain[4][2]"
    );
    assert_eq!(
        blamed_text(|v| v["kmp"]["covariance"][3][0][0] = (-1.0).into()),
        "kmp.covariance[3]"
    );
    assert_eq!(
        blamed_text(|v| {
            let c = v["trajectory"]["components"][0].clone();
            let list = v["trajectory"]["components"].as_array_mut().unwrap();
            list.extend(std::iter::repeat_n(c, 17));
        }),
        "trajectory.components"
    );
    assert_eq!(
        blamed_typed(|f| f.trajectory.components[4].mean[6] = f64::NAN),
        "trajectory.components[4].mean"
    );
    assert_eq!(
        blamed_typed(|f| f.kmp.weight_offset[7][1] = f64::INFINITY),
        "kmp.weight_offset[7]"
    );
    assert_eq!(
        blamed_typed(|f| f.kmp.kernel_width = 0.0),
        "kmp.kernel_width"
    );
    let truncated = &default_model_text()[..1000];
    assert_eq!(ModelFile::from_json(truncated).unwrap_err().field, "<file>");
}

#[test]
fn figures_are_written_as_png() {
    let learned = softcatch_host::learn::learn_with_data(
        &root().join("fixtures/demos"),
        &LearnSettings::default(),
    )
    .unwrap();
    let model = learned.model.build().unwrap();
    let dir = std::env::temp_dir().join(format!("softcatch-plots-{}", std::process::id()));
    let files = softcatch_host::learn::plot::write_figures(
        &dir,
        &model,
        &learned.trials,
        learned.model.settings.window,
    )
    .unwrap();
    assert_eq!(files.len(), 3);
    for f in &files {
        let bytes = std::fs::read(f).unwrap();
        assert!(
            bytes.starts_with(b"\x89PNG\r\n\x1a\n"),
            "{} is not a PNG",
            f.display()
        );
        assert!(bytes.len() > 10_000, "{} is nearly empty", f.display());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn learn_settings_are_validated_naming_the_field() {
    let dir = root().join("fixtures/demos");
    let s = LearnSettings {
        trajectory_components: 17,
        ..LearnSettings::default()
    };
    assert!(
        learn(&dir, &s)
            .unwrap_err()
            .0
            .contains("`trajectory_components`")
    );
    let mut s = LearnSettings::default();
    s.kmp.points = 65;
    assert!(learn(&dir, &s).unwrap_err().0.contains("`kmp.points`"));
    let mut s = LearnSettings::default();
    s.kmp.via_variance = f64::NAN;
    assert!(
        learn(&dir, &s)
            .unwrap_err()
            .0
            .contains("`kmp.via_variance`")
    );
    assert_eq!(
        blamed_typed(|f| f.kmp.velocity_limit = 5.0),
        "kmp.velocity_limit"
    );
}

#[test]
fn the_papers_50_hz_recordings_learn_a_valid_smaller_model() {
    let s = LearnSettings {
        rate_hz: 50,
        ..LearnSettings::default()
    };
    let learned =
        softcatch_host::learn::learn_with_data(&root().join("fixtures/demos"), &s).unwrap();
    let m = &learned.model;
    m.build().unwrap();
    assert_eq!(m.trajectory.components.len(), s.trajectory_components);
    assert!(m.stiffness.gmm.components.len() < s.stiffness_components);
    assert!(learned.notes.iter().any(|n| n.starts_with("stiffness GMM")));
}
