//! The planner's memory: its six axes solve one after another, so they share one solve's
//! scratch (`qp::Workspace`: the Riccati gains, the x-step's feed-forward terms, δy and the
//! polish's working arrays), and each keeps only what carries to its next solve
//! (`qp::AxisState`: the velocities, one shadow s = z + y/ρ per row, the active rows).
//! Measured: `Planner<512>` 159 824 bytes, 156.1 KiB (163 824 with the rotations' zero
//! reference an array of its own; 159.6 KiB before the polish kept its first 12 stages' laws
//! for the ramp check; 235.6 with z and y stored apart, 400.6 with a workspace per axis),
//! `Catcher` 209.6 KiB with its `Planner<512>` (a 1 ms planner's horizon for a 0.45 m drop).

use softcatch_core::catcher::Catcher;
use softcatch_core::plan::Planner;
use softcatch_core::qp::{AxisState, Workspace};

#[test]
fn the_six_axes_share_one_workspace() {
    const N: usize = 512;
    let planner = size_of::<Planner<N>>();
    let (state, workspace) = (size_of::<AxisState<N>>(), size_of::<Workspace<N>>());
    // Per axis: the velocities and three shadows (4·N doubles), the active rows (N bytes), and
    // the settings, configuration and report.
    assert!(
        state <= 4 * 8 * N + N + 1024,
        "AxisState<{N}> is {state} bytes"
    );
    // The object's predicted velocities and positions (3 axes each): 6·N doubles; nothing else
    // of size N (the last plan and the configuration; the rotations' zero reference is a
    // constant).
    let object = 6 * 8 * N;
    assert!(
        planner <= 6 * state + workspace + object + 2048,
        "Planner<{N}> is {planner} bytes: more than six axis states ({state} bytes), one \
         workspace ({workspace}) and the object data ({object})"
    );
    assert!(planner <= 160 * 1024, "Planner<{N}> is {planner} bytes");
    let catcher = size_of::<Catcher>();
    println!(
        "Planner<{N}> {planner} bytes, AxisState {state}, Workspace {workspace}, Catcher {catcher}"
    );
    assert!(catcher <= 256 * 1024, "Catcher is {catcher} bytes");
}

/// The catcher's planner capacity holds a 1 ms planner's whole horizon for a 0.45 m drop onto
/// a plate at 0.5 m: the plan is not cut short.
#[test]
fn a_one_millisecond_planner_sees_a_45_cm_drop_to_the_floor() {
    use nalgebra::{UnitQuaternion, Vector3};
    use softcatch_core::catcher::{CatcherConfig, PLANNER_CAPACITY};
    use softcatch_core::predict::Ballistic;
    use softcatch_core::{Pose, Twist};

    let mut config = CatcherConfig::default().planner;
    config.dt = 1e-3;
    let mut planner = Box::new(Planner::<PLANNER_CAPACITY>::new(config).expect("valid planner"));
    planner.reset(UnitQuaternion::identity());
    let plate = Vector3::new(0.45, 0.0, 0.5);
    let ball = Ballistic::free_fall(plate + Vector3::new(0.0, 0.0, 0.45 + config.object_radius))
        .expect("finite release");
    let pose = Pose::new(plate, UnitQuaternion::identity());
    let plan = *planner.plan(0.0, &pose, &Twist::default(), &ball, 0.0);
    // The ball's lowest point falls 0.95 m to the floor: √(2·0.95/g) ≈ 0.44 s.
    assert!(!plan.truncated, "{plan:?}");
    assert!(
        (430..=450).contains(&plan.horizon),
        "horizon {}",
        plan.horizon
    );
}
