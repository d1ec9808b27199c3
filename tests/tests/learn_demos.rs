//! The committed demonstrations are exactly what the generator makes, the reader accepts them,
//! and contact detection finds the generator's ground-truth contact.
//!
//! `SOFTCATCH_BLESS=1 cargo test -p softcatch-tests --test learn_demos -- committed`
//! rewrites fixtures/demos after a deliberate change of the generator.

use std::path::PathBuf;

use softcatch_fixtures::demos::{self, DEFAULT_SEED};
use softcatch_host::learn::demos::{align, read_recording};

fn demos_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demos")
}

#[test]
fn committed_demonstrations_match_the_generator() {
    let dir = demos_dir();
    let files = demos::demonstration_files(DEFAULT_SEED);
    if std::env::var_os("SOFTCATCH_BLESS").is_some() {
        demos::write_demonstrations(&dir, DEFAULT_SEED).unwrap();
    }
    for (name, text) in files {
        let committed = std::fs::read_to_string(dir.join(&name))
            .unwrap_or_else(|e| panic!("{name}: {e} (run with SOFTCATCH_BLESS=1)"));
        assert!(
            committed == text,
            "{name} differs from the generator's output"
        );
    }
}

#[test]
fn contact_is_found_within_a_sample_fraction() {
    for trial in demos::generate(DEFAULT_SEED) {
        for (rate, tol) in [(250, 0.002), (50, 0.006)] {
            let path = demos_dir().join(demos::recording_file_name(trial.number, rate));
            let Ok(rec) = read_recording(&path) else {
                // The occluded trial has empty cells, which the reader refuses.
                assert_eq!(trial.artefact, demos::Artefact::Occlusion);
                continue;
            };
            let a = align(&rec, 0.5).unwrap();
            let err = (a.contact_time - trial.contact_time).abs();
            assert!(
                err < tol,
                "trial {} at {rate} Hz: contact off by {err} s",
                trial.number
            );
        }
    }
}
