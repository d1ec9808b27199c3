//! Without the `ipc` feature `softcatch log` refuses clearly instead of pretending to record.
#![cfg(not(feature = "ipc"))]

#[test]
fn log_needs_the_ipc_feature() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["log", "--out", "unused.csv"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--features ipc"), "{e}");
    assert!(!std::path::Path::new("unused.csv").exists());
}

#[test]
fn sim_ipc_needs_the_ipc_feature() {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_softcatch"))
        .args(["sim", "--ipc"])
        .output()
        .unwrap();
    assert!(!o.status.success());
    let e = String::from_utf8_lossy(&o.stderr);
    assert!(e.contains("--features ipc"), "{e}");
}
