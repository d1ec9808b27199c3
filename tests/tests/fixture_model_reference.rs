//! The fixture's Panda + plate model against reference values from Pinocchio (cross-checked
//! against MuJoCo by the script that wrote them): fixtures/reference/make_reference.py.

use serde_json::Value;
use softcatch_core::predict::GRAVITY;
use softcatch_core::{Matrix7, Vector7};
use softcatch_fixtures::panda::ArmModel;
use softcatch_fixtures::tool::ToolParams;

const REFERENCE: &str = include_str!("../../fixtures/reference/panda_reference.json");
/// Largest accepted `max|ours − reference| / max|reference|` per quantity and configuration.
const TOLERANCE: f64 = 1e-9;

fn numbers(v: &Value) -> Vec<f64> {
    match v {
        Value::Array(xs) => xs.iter().flat_map(numbers).collect(),
        Value::Number(x) => vec![x.as_f64().unwrap()],
        other => panic!("not a number: {other}"),
    }
}

/// Row-major JSON data into an R×C nalgebra matrix.
fn matrix<const R: usize, const C: usize>(v: &Value) -> nalgebra::SMatrix<f64, R, C> {
    let xs = numbers(v);
    assert_eq!(xs.len(), R * C);
    nalgebra::SMatrix::from_row_slice(&xs)
}

fn relative_error<const R: usize, const C: usize>(
    ours: &nalgebra::SMatrix<f64, R, C>,
    reference: &nalgebra::SMatrix<f64, R, C>,
) -> f64 {
    (ours - reference).amax() / reference.amax().max(1e-12)
}

#[test]
fn reference_was_made_for_this_tool_and_gravity() {
    let r: Value = serde_json::from_str(REFERENCE).unwrap();
    let t = ToolParams::default();
    let tool = &r["tool"];
    for (name, value) in [
        ("mount_mass", t.mount_mass),
        ("mount_radius", t.mount_radius),
        ("mount_height", t.mount_height),
        ("plate_mass", t.plate_mass),
        ("plate_side", t.plate_side),
        ("plate_thickness", t.plate_thickness),
    ] {
        assert_eq!(
            tool[name].as_f64(),
            Some(value),
            "tool.{name}: regenerate the reference"
        );
    }
    assert_eq!(r["gravity"].as_f64(), Some(-GRAVITY.z));
    // The two independent references agreed when the file was written.
    for (k, v) in r["mujoco_vs_pinocchio_max_relative"].as_object().unwrap() {
        assert!(v.as_f64().unwrap() < 1e-11, "{k}");
    }
}

#[test]
fn model_matches_reference_values() {
    let r: Value = serde_json::from_str(REFERENCE).unwrap();
    let tool = ToolParams::default();
    let model = ArmModel::panda(&tool.load(), &tool.ee_in_flange());
    let configs = r["configurations"].as_array().unwrap();
    assert!(configs.len() >= 6);
    let mut worst = [0.0_f64; 6];
    for c in configs {
        let q: Vector7 = matrix(&c["q"]);
        let dq: Vector7 = matrix(&c["dq"]);
        let kin = model.kinematics(&q);
        let errors = [
            relative_error(
                &kin.ee.translation.vector,
                &matrix::<3, 1>(&c["ee_position"]),
            ),
            relative_error(
                kin.ee.rotation.to_rotation_matrix().matrix(),
                &matrix::<3, 3>(&c["ee_rotation"]),
            ),
            relative_error(&model.ee_jacobian(&kin), &matrix::<6, 7>(&c["jacobian"])),
            relative_error(&model.mass_matrix(&kin), &matrix::<7, 7>(&c["mass"])),
            relative_error(
                &model.gravity_torques(&kin, &GRAVITY),
                &matrix::<7, 1>(&c["gravity_torques"]),
            ),
            relative_error(&model.coriolis(&kin, &dq), &matrix::<7, 1>(&c["coriolis"])),
        ];
        for (w, e) in worst.iter_mut().zip(errors) {
            *w = w.max(e);
        }
    }
    let names = [
        "fk position",
        "fk rotation",
        "jacobian",
        "mass",
        "gravity",
        "coriolis",
    ];
    for (name, w) in names.iter().zip(worst) {
        println!("{name:12} max relative error {w:.3e}");
    }
    for (name, w) in names.iter().zip(worst) {
        assert!(w <= TOLERANCE, "{name}: {w:.3e} > {TOLERANCE:e}");
    }
}

#[test]
fn comparison_detects_a_wrong_model() {
    // The same check on a model with 1 % more mass fails: the tolerance is not vacuous.
    let r: Value = serde_json::from_str(REFERENCE).unwrap();
    let tool = ToolParams::default();
    let model = ArmModel::panda(&tool.load(), &tool.ee_in_flange()).scaled(
        &softcatch_fixtures::panda::ModelScale {
            mass: 1.01,
            inertia: 1.0,
        },
    );
    let c = &r["configurations"][1];
    let kin = model.kinematics(&matrix(&c["q"]));
    let m: Matrix7 = matrix(&c["mass"]);
    assert!(relative_error(&model.mass_matrix(&kin), &m) > 1e-4);
}
