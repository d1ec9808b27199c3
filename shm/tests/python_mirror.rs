//! The Python `ctypes` mirror (`shm/python/softcatch_msgs.py`) against the Rust layouts.
//!
//! Rust writes its layout description; the mirror compares it line by line with its own. A
//! machine without `python3` skips the check and says so; one with `python3` fails on any
//! difference.

use std::io::Write;
use std::path::PathBuf;
use std::process::{Command, Stdio};

fn rust_description() -> String {
    let mut s = String::new();
    softcatch_shm::layout::describe(&mut s).expect("writing to a String cannot fail");
    s
}

fn mirror() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("python/softcatch_msgs.py")
}

/// Runs `softcatch_msgs.py check -` on `description`; `None` if there is no `python3`.
fn python_check(description: &str) -> Option<(bool, String)> {
    let child = Command::new("python3")
        .arg("-I") // isolated: standard library only, no user site or PYTHON* variables
        .arg(mirror())
        .args(["check", "-"])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn();
    let mut child = match child {
        Ok(c) => c,
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
            eprintln!(
                "SKIPPED: python3 not found on PATH; the Python mirror {} was NOT checked",
                mirror().display()
            );
            return None;
        }
        Err(e) => panic!("could not start python3: {e}"),
    };
    child
        .stdin
        .take()
        .expect("stdin is piped")
        .write_all(description.as_bytes())
        .expect("write the description to python3");
    let out = child.wait_with_output().expect("wait for python3");
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    Some((out.status.success(), text))
}

#[test]
fn python_mirror_matches_the_rust_layouts() {
    let Some((ok, report)) = python_check(&rust_description()) else {
        return;
    };
    println!("{report}");
    assert!(
        ok,
        "the Python mirror disagrees with the Rust layouts:\n{report}"
    );
    assert!(report.contains("agrees"), "{report}");
}

/// The check must fail on a layout that differs in any one fact, so that a mirror left behind
/// after a layout change is caught.
#[test]
fn python_check_refuses_a_changed_layout() {
    let description = rust_description();
    let tamperings = [
        (
            "field ControllerLog tau 232 56 f64[7]",
            "field ControllerLog tau 232 48 f64[6]",
        ),
        ("softcatch/WrenchSample/v1", "softcatch/WrenchSample/v2"),
        (
            "field ObjectObservation valid 124 4 u32",
            "field ObjectObservation valid 128 4 u32",
        ),
        (
            "const HostStatus FAULT_LOG_OVERFLOW 8",
            "const HostStatus FAULT_LOG_OVERFLOW 16",
        ),
        (
            "type ReleaseTrigger softcatch/ReleaseTrigger/v1 56 8",
            "type ReleaseTrigger softcatch/ReleaseTrigger/v1 64 8",
        ),
    ];
    for (from, to) in tamperings {
        assert!(
            description.contains(from),
            "{from:?} not in the description"
        );
        let Some((ok, report)) = python_check(&description.replace(from, to)) else {
            return;
        };
        assert!(!ok, "the check accepted {to:?} for {from:?}:\n{report}");
        assert!(
            report.contains(to),
            "the report does not name {to:?}:\n{report}"
        );
    }
    // A line missing on the Rust side (a field the mirror has but Rust lost) is caught too.
    let missing = description.replace("field HostStatus pid 56 4 u32\n", "");
    if let Some((ok, report)) = python_check(&missing) {
        assert!(
            !ok && report.contains("python only: field HostStatus pid"),
            "{report}"
        );
    }
}
