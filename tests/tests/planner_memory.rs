//! The planner's memory: its six axes solve one after another, so they share one solve's
//! scratch (`qp::Workspace`: the Riccati gains, the x-step's feed-forward terms, δy and the
//! polish's working arrays) and each keeps only what carries to its next solve
//! (`qp::AxisState`). Measured: `Planner<512>` 235.6 KiB (400.6 with a workspace per axis),
//! `Planner<128>` 61.6 KiB (102.9), `Catcher` 115.1 KiB (156.3).

use softcatch_core::catcher::Catcher;
use softcatch_core::plan::Planner;
use softcatch_core::qp::{AxisState, Workspace};

#[test]
fn the_six_axes_share_one_workspace() {
    let planner = size_of::<Planner<512>>();
    let (state, workspace) = (size_of::<AxisState<512>>(), size_of::<Workspace<512>>());
    assert!(
        planner < 6 * state + 2 * workspace,
        "Planner<512> is {planner} bytes: more than six axis states and one workspace \
         ({state} and {workspace} bytes) and the object data"
    );
    assert!(planner <= 240 * 1024, "Planner<512> is {planner} bytes");
    let catcher = size_of::<Catcher>();
    assert!(catcher <= 128 * 1024, "Catcher is {catcher} bytes");
}
