//! `fixtures/franka-sim/catch`: a whole catch on a second physics engine through the product
//! chain (feature `robot`; the script starts its own franka-sim, so run these tests outside
//! `with-franka-sim`, one at a time: they take a lock).
//!
//! (a) VM-VIC catches the rubber ball dropped from 27 cm on MuJoCo and keeps it, with no
//! reflex, meeting it at a closing speed within 0.2 m/s of the fixture's for the same drop,
//! on a contact that lasts and rebounds on a fixed plate as the fixture's law does;
//! (b) the bad states of the run — a scene that cannot be built, a Net F/T that never
//! streams (so `run` refuses to move), a ball that is never let go — each end in exit 3 with
//! a message that names it, and leave no process, port or shared-memory service behind.
#![cfg(feature = "robot")]

mod common;

use std::net::{TcpListener, UdpSocket};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;

use common::temp_dir;
use softcatch_shm::ipc::{services_under, unique_test_prefix};

static ONE_SIMULATOR: Mutex<()> = Mutex::new(());

fn script() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../fixtures/franka-sim/catch")
}

struct Catch {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    prefix: String,
}

fn catch(name: &str, args: &[&str]) -> Catch {
    let prefix = unique_test_prefix();
    let out = temp_dir(&format!("catch-{name}"));
    let output = Command::new(script())
        .args([
            "--softcatch",
            env!("CARGO_BIN_EXE_softcatch"),
            "--prefix",
            &prefix,
        ])
        .arg("--out")
        .arg(&out)
        .args(args)
        .env("IOX2_LOG_LEVEL", "Error")
        .output()
        .expect("fixtures/franka-sim/catch runs");
    let c = Catch {
        code: output.status.code(),
        stdout: String::from_utf8_lossy(&output.stdout).into_owned(),
        stderr: String::from_utf8_lossy(&output.stderr).into_owned(),
        prefix,
    };
    eprintln!("--- catch {name}: exit {:?}\n{}", c.code, c.stderr);
    c
}

/// Nothing of the run outlives it: the FCI and Net F/T ports are free, no service is left.
fn assert_nothing_left(c: &Catch) {
    TcpListener::bind("127.0.0.1:1337").expect("the FCI port is free after the run");
    UdpSocket::bind("127.0.0.1:49152").expect("the Net F/T port is free after the run");
    let left = services_under(&c.prefix).expect("list the services");
    assert!(left.is_empty(), "services left behind: {left:?}");
}

fn number(v: &serde_json::Value, key: &str) -> f64 {
    v[key]
        .as_f64()
        .unwrap_or_else(|| panic!("`{key}` is not a number in {v}"))
}

#[test]
fn vm_vic_catches_and_keeps_the_ball_as_the_fixture_does() {
    let _one = ONE_SIMULATOR.lock().unwrap_or_else(|e| e.into_inner());
    let c = catch(
        "vm-vic-27",
        &["--method", "vm-vic", "--height", "0.27", "--json"],
    );
    assert_eq!(c.code, Some(0), "{}", c.stderr);
    let both: serde_json::Value = serde_json::from_str(c.stdout.trim()).expect("one JSON object");
    let (mujoco, fixture) = (&both["mujoco"], &both["fixture"]);
    assert_eq!(mujoco["ball_on_plate"], true, "{mujoco}");
    assert_eq!(mujoco["safety_stop"], false, "{mujoco}");
    assert_eq!(mujoco["reflexes"], serde_json::json!([]), "{mujoco}");
    assert_eq!(fixture["ball_on_plate"], true, "{fixture}");
    let run = &mujoco["controller"];
    assert!(
        number(run, "command_success_rate_mean") >= 0.95,
        "the loop kept its deadlines: {run}"
    );
    assert_eq!(run["fault"], serde_json::Value::Null, "{run}");
    // The closing speed at the first contact, from each engine's own trace (the same metric
    // code): the plan met the ball the same way on both.
    let (m, f) = (
        number(mujoco, "impact_rel_velocity_mps"),
        number(fixture, "impact_rel_velocity_mps"),
    );
    assert!(
        m > 0.5 && f > 0.5,
        "both plates met a falling ball: {m}, {f}"
    );
    assert!(
        (m - f).abs() <= 0.2,
        "closing speed at impact: MuJoCo {m:.3} m/s, fixture {f:.3} m/s"
    );
    // The trigger went out with the release, not after the ball had landed.
    let delay = number(&mujoco["release"], "publish_delay_ms");
    assert!(
        delay < 20.0,
        "the release was published {delay} ms after it"
    );
    // The scene's contact was fitted to the fixture's law on a fixed plate: it lasts as long
    // and rebounds as fast there.
    let fit = &mujoco["contact_fit"];
    let (law_t, law_e) = (
        number(&fit["law"], "duration_s"),
        number(&fit["law"], "restitution"),
    );
    assert!(
        (number(fit, "duration_s") / law_t - 1.0).abs() <= 0.05,
        "contact duration on a fixed plate: {fit}"
    );
    assert!(
        (number(fit, "restitution") - law_e).abs() <= 0.02,
        "restitution on a fixed plate: {fit}"
    );
    // Velocity matching moved the plate down with the ball on MuJoCo too.
    assert!(
        number(mujoco, "plate_velocity_at_contact_mps") < -0.3,
        "{mujoco}"
    );
    assert_nothing_left(&c);
}

#[test]
fn each_bad_state_is_named_and_leaves_nothing_behind() {
    let _one = ONE_SIMULATOR.lock().unwrap_or_else(|e| e.into_inner());
    let dir = temp_dir("bad-scene-description");
    let bad = dir.join("scene.json");
    std::fs::write(&bad, r#"{"catch_pose": [0, 0, 0, -1.57, 0, 1.57, 0.785]}"#).unwrap();
    let bad = bad.to_str().unwrap().to_owned();
    let cases: [(&str, Vec<&str>, &str); 3] = [
        (
            "bad-scene",
            vec!["--scene", &bad],
            "the scene could not be built: ",
        ),
        (
            "silent-sensor",
            vec!["--fault", "silent-sensor"],
            "no live sensor stream",
        ),
        (
            "no-release",
            vec!["--fault", "no-release", "--duration", "2"],
            "the ball was never released",
        ),
    ];
    for (name, args, expected) in cases {
        let c = catch(name, &args);
        assert_eq!(c.code, Some(3), "{name}: {}", c.stderr);
        assert!(
            c.stderr.contains(expected),
            "{name}: stderr does not say {expected:?}:\n{}",
            c.stderr
        );
        if name == "bad-scene" {
            assert!(
                c.stderr.contains("no `tool`"),
                "names the missing key: {}",
                c.stderr
            );
        }
        assert_nothing_left(&c);
    }
}
