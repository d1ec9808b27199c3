//! The fixture's arm + plate models against reference values from Pinocchio (cross-checked
//! against MuJoCo by the script that wrote them): fixtures/reference/make_reference.py. The
//! Panda reference is built from the fixture's own numbers, the FR3 reference from the FR3's
//! URDF (fixtures/reference/fr3.urdf) by each library's URDF parser.

use serde_json::Value;
use softcatch_core::limits::RobotModel;
use softcatch_core::predict::GRAVITY;
use softcatch_core::types::JOINTS;
use softcatch_core::{Matrix7, Vector7};
use softcatch_fixtures::panda::{ArmModel, ModelScale};
use softcatch_fixtures::tool::ToolParams;

const PANDA_REFERENCE: &str = include_str!("../../fixtures/reference/panda_reference.json");
const FR3_REFERENCE: &str = include_str!("../../fixtures/reference/fr3_reference.json");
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

fn model(robot: RobotModel) -> ArmModel {
    let tool = ToolParams::default();
    ArmModel::for_model(robot, &tool.load(), &tool.ee_in_flange())
}

fn reference(robot: RobotModel) -> Value {
    let text = match robot {
        RobotModel::Panda => PANDA_REFERENCE,
        RobotModel::Fr3 => FR3_REFERENCE,
    };
    serde_json::from_str(text).unwrap()
}

const QUANTITIES: [&str; 8] = [
    "link origins",
    "link rotations",
    "fk position",
    "fk rotation",
    "jacobian",
    "mass",
    "gravity",
    "coriolis",
];

/// The worst relative error of `model` against `reference`, per quantity of [`QUANTITIES`].
fn worst_errors(model: &ArmModel, reference: &Value) -> [f64; 8] {
    let configs = reference["configurations"].as_array().unwrap();
    assert!(configs.len() >= 6);
    let mut worst = [0.0_f64; 8];
    for c in configs {
        let q: Vector7 = matrix(&c["q"]);
        let dq: Vector7 = matrix(&c["dq"]);
        let kin = model.kinematics(&q);
        let (mut origins, mut rotations) = (0.0_f64, 0.0_f64);
        for i in 0..JOINTS {
            let origin = matrix::<3, 1>(&c["link_origins"][i]);
            let rotation = matrix::<3, 3>(&c["link_rotations"][i]);
            origins = origins.max(relative_error(&kin.origin[i], &origin));
            rotations = rotations.max(relative_error(&kin.rotation[i], &rotation));
        }
        let errors = [
            origins,
            rotations,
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
    worst
}

fn assert_matches_reference(robot: RobotModel) {
    let worst = worst_errors(&model(robot), &reference(robot));
    for (name, w) in QUANTITIES.iter().zip(worst) {
        println!("{robot:?} {name:14} max relative error {w:.3e}");
    }
    for (name, w) in QUANTITIES.iter().zip(worst) {
        assert!(w <= TOLERANCE, "{robot:?} {name}: {w:.3e} > {TOLERANCE:e}");
    }
}

/// The file was written for the default tool and our gravity, and its two references agreed.
fn assert_made_for_this_tool_and_gravity(r: &Value) {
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
    for (k, v) in r["mujoco_vs_pinocchio_max_relative"].as_object().unwrap() {
        assert!(v.as_f64().unwrap() < 1e-11, "{k}");
    }
}

#[test]
fn references_were_made_for_this_tool_and_gravity() {
    assert_made_for_this_tool_and_gravity(&reference(RobotModel::Panda));
    assert_made_for_this_tool_and_gravity(&reference(RobotModel::Fr3));
}

#[test]
fn fr3_reference_confirms_the_shared_kinematics() {
    // The URDF's joint and flange placements are the Panda's DH table, its fixed links carry no
    // mass and its link inertials are in the link frames: what `ArmModel::fr3` assumes.
    let urdf = &reference(RobotModel::Fr3)["urdf"];
    assert!(urdf["placements_vs_dh_max_abs"].as_f64().unwrap() < 1e-12);
    assert_eq!(urdf["fixed_links_with_inertial"], Value::Array(vec![]));
    assert_eq!(urdf["rotated_inertials"], Value::Array(vec![]));
}

#[test]
fn panda_model_matches_reference_values() {
    assert_matches_reference(RobotModel::Panda);
}

#[test]
fn fr3_model_matches_reference_values() {
    assert_matches_reference(RobotModel::Fr3);
}

#[test]
fn comparison_detects_a_wrong_model() {
    // The same check on a model with 1 % more mass fails: the tolerance is not vacuous.
    let r = reference(RobotModel::Panda);
    let scaled = model(RobotModel::Panda).scaled(&ModelScale {
        mass: 1.01,
        inertia: 1.0,
    });
    let c = &r["configurations"][1];
    let kin = scaled.kinematics(&matrix(&c["q"]));
    let m: Matrix7 = matrix(&c["mass"]);
    assert!(relative_error(&scaled.mass_matrix(&kin), &m) > 1e-4);
}

#[test]
fn the_two_arms_differ_in_dynamics_only() {
    // The Panda model against the FR3 reference: same kinematics, different inertials.
    let worst = worst_errors(&model(RobotModel::Panda), &reference(RobotModel::Fr3));
    for (name, w) in QUANTITIES.iter().zip(worst) {
        println!("Panda vs FR3 reference {name:14} {w:.3e}");
    }
    assert!(worst[..5].iter().all(|&w| w <= TOLERANCE));
    assert!(worst[5..].iter().all(|&w| w > 1e-2));
}
