//! `softcatch run`'s refusals that need no robot (feature `robot`): bad configuration before
//! anything connects, no sensor stream before anything moves, and robots that cannot be
//! reached — each with a message naming what is wrong and its own exit code.
#![cfg(feature = "robot")]

mod common;

use common::{fake_wrench, softcatch, temp_dir};
use softcatch_shm::ipc::unique_test_prefix;

fn run(args: &[&str]) -> (Option<i32>, String) {
    let o = softcatch().arg("run").args(args).output().expect("run");
    (
        o.status.code(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

#[test]
fn a_bad_robot_section_is_refused_by_key_before_connecting() {
    let dir = temp_dir("run-config");
    let cases = [
        ("[robot]\nstart_speed = 0.9\n", "robot.start_speed"),
        (
            "[robot]\nstart_q = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]\n",
            "robot.start_q[3]",
        ),
        ("[robot]\nload_mass = -1.0\n", "robot.load_mass"),
        (
            "[robot.collision]\nupper_force = [1.0, 500.0, 500.0, 100.0, 100.0, 100.0]\n",
            "upper_force[0]",
        ),
        ("[robot]\nstart_speeed = 0.1\n", "start_speeed"),
        ("[robot.collision]\nmargin = 0.5\n", "margin"),
        (
            "[robot.collision]\ndesign_drop_height = -0.2\n",
            "design_drop_height",
        ),
        (
            "[robot.collision]\nfrom_forecast = \"yes\"\n",
            "from_forecast",
        ),
        (
            "[catcher]\npre_catch_stiffness = -5.0\n",
            "pre_catch_stiffness",
        ),
    ];
    for (i, (text, needle)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{i}.toml"));
        std::fs::write(&path, text).unwrap();
        // The address would fail too; the configuration must be refused first.
        let (code, err) = run(&["--robot", "127.0.0.1:1", "--config", path.to_str().unwrap()]);
        assert_eq!(code, Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: expected {needle} in: {err}");
    }
}

#[test]
fn no_wrench_stream_refuses_to_move() {
    let prefix = unique_test_prefix();
    let (code, err) = run(&[
        "--robot",
        "127.0.0.1:1",
        "--prefix",
        &prefix,
        "--sensor-timeout",
        "0.3",
    ]);
    assert_eq!(code, Some(4), "{err}");
    assert!(err.contains("no wrench sample arrived"), "{err}");
    assert!(err.contains(&format!("{prefix}/wrench")), "{err}");
    assert!(err.contains("not moved"), "{err}");
}

#[test]
fn unreachable_robots_give_connection_errors() {
    let prefix = unique_test_prefix();
    let _sensor = fake_wrench(&prefix, 30.0);
    for address in ["127.0.0.1:1", "no-such-robot.invalid"] {
        let (code, err) = run(&[
            "--robot",
            address,
            "--prefix",
            &prefix,
            "--realtime",
            "ignore",
        ]);
        assert_eq!(code, Some(5), "{address}: {err}");
        assert!(
            err.contains("cannot connect to the robot") && err.contains(address),
            "{address}: {err}"
        );
    }
}

/// The stall test hook is for simulators: with `--realtime enforce` (a robot) it is refused
/// before anything connects; a malformed value is refused too.
#[test]
fn the_stall_test_hook_is_refused_on_a_robot_and_when_malformed() {
    let prefix = unique_test_prefix();
    for (realtime, value, needle) in [
        ("enforce", "1.0:10", "test hook for simulators"),
        ("ignore", "soon", "SECONDS:MILLIS"),
    ] {
        let o = softcatch()
            .args(["run", "--robot", "127.0.0.1:1", "--prefix", &prefix])
            .args(["--realtime", realtime])
            .env("SOFTCATCH_TEST_STALL", value)
            .output()
            .expect("run");
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(6), "{value}: {err}");
        assert!(
            err.contains("SOFTCATCH_TEST_STALL") && err.contains(needle),
            "{value}: {err}"
        );
    }
}
