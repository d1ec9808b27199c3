//! OptiTrack Motive import: a committed demonstration written out in Motive's CSV layout
//! (y up, millimetres, extra assets, an occlusion gap) and imported back is the same recording.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use softcatch_host::learn::demos::{Recording, read_recording, recording_csv};
use softcatch_host::learn::motive::{AxisMap, MarkerNames, merge, read_emg, read_motive};

const NAMES: [&str; 6] = [
    "Subject:RShoulder",
    "Subject:RElbow",
    "Subject:RHand",
    "Subject:LShoulder",
    "Subject:LElbow",
    "Subject:LHand",
];
const MAP: &str = "right_shoulder=Subject:RShoulder,right_elbow=Subject:RElbow,\
                   right_hand=Subject:RHand,left_shoulder=Subject:LShoulder,\
                   left_elbow=Subject:LElbow,left_hand=Subject:LHand";

fn original() -> Recording {
    let path =
        PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../fixtures/demos/trial_02_250hz.csv");
    read_recording(&path).unwrap()
}

fn points(rec: &Recording, i: usize) -> [Vector3<f64>; 6] {
    let s = &rec.samples[i];
    [
        s.right.shoulder,
        s.right.elbow,
        s.right.hand,
        s.left.shoulder,
        s.left.elbow,
        s.left.hand,
    ]
}

/// Motive's layout: metadata, blank, type/name/ID/kind rows, then `Frame,Time (Seconds),…`.
/// A rigid body comes first and the markers in a shuffled order; marker 2 (right hand) is
/// blank on frames `gap`.
fn motive_text(rec: &Recording, gap: std::ops::Range<usize>) -> String {
    let order = [4, 2, 0, 5, 1, 3];
    let mut s = String::from(
        "Format Version,1.23,Take Name,catch_02,Capture Frame Rate,250.000000,Export Frame Rate,\
         250.000000,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n",
    );
    let mut rows = [
        String::from(
            ",,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body,Rigid Body",
        ),
        String::from(",,Box,Box,Box,Box,Box,Box,Box"),
        String::from(",,1,1,1,1,1,1,1"),
        String::from(",,Rotation,Rotation,Rotation,Rotation,Position,Position,Position"),
        String::from("Frame,Time (Seconds),X,Y,Z,W,X,Y,Z"),
    ];
    for &m in &order {
        for axis in ["X", "Y", "Z"] {
            for (row, cell) in rows
                .iter_mut()
                .zip(["Marker", NAMES[m], "7", "Position", axis])
            {
                let _ = write!(row, ",{cell}");
            }
        }
    }
    for r in rows {
        let _ = writeln!(s, "{r}");
    }
    for (i, x) in rec.samples.iter().enumerate() {
        let _ = write!(s, "{i},{:.6},0,0,0,1,100.0,200.0,300.0", x.time);
        let p = points(rec, i);
        for &m in &order {
            // Demonstration (x forward, y left, z up) → Motive (x = our y, y = our z, z = our x).
            let q = p[m] * 1000.0;
            if m == 2 && gap.contains(&i) {
                s.push_str(",,,");
            } else {
                let _ = write!(s, ",{:.4},{:.4},{:.4}", q.y, q.z, q.x);
            }
        }
        s.push('\n');
    }
    s
}

fn emg_text(rec: &Recording) -> String {
    let mut s = String::from("time,right_biceps,left_biceps\n");
    for x in &rec.samples {
        let _ = writeln!(s, "{:.6},{},{}", x.time, x.right_biceps, x.left_biceps);
    }
    s
}

fn write_tmp(name: &str, text: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("softcatch-motive-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap();
    p
}

fn import(markers: &Path, emg: &Path, max_gap: usize) -> Result<Recording, String> {
    let names = MarkerNames::parse(MAP)?;
    let axes = AxisMap::parse("x=z,y=x,z=y")?;
    let frames = read_motive(markers, &names, &axes, max_gap).map_err(|e| e.to_string())?;
    merge(markers, &frames, &read_emg(emg).map_err(|e| e.to_string())?).map_err(|e| e.to_string())
}

#[test]
fn a_motive_export_imports_back_to_the_recording() {
    let rec = original();
    let markers = write_tmp("take.csv", &motive_text(&rec, 150..153));
    let emg = write_tmp("emg.csv", &emg_text(&rec));
    let back = import(&markers, &emg, 5).unwrap();
    assert_eq!(back.samples.len(), rec.samples.len());
    let (mut worst, mut worst_gap) = (0.0_f64, 0.0_f64);
    for i in 0..rec.samples.len() {
        let (a, b) = (points(&rec, i), points(&back, i));
        for m in 0..6 {
            let d = (a[m] - b[m]).norm();
            if m == 2 && (150..153).contains(&i) {
                worst_gap = worst_gap.max(d);
            } else {
                worst = worst.max(d);
            }
        }
        assert!((rec.samples[i].right_biceps - back.samples[i].right_biceps).abs() < 1e-12);
    }
    assert!(worst < 1e-6, "import differs by {worst} m");
    assert!(
        worst_gap > 0.0 && worst_gap < 2e-3,
        "gap filled {worst_gap} m off"
    );
    // What the importer writes, the demonstration reader reads.
    let out = write_tmp("trial_01_250hz.csv", &recording_csv(&back, "imported"));
    assert_eq!(
        read_recording(&out).unwrap().samples.len(),
        rec.samples.len()
    );
}

#[test]
fn bad_imports_say_what_is_wrong() {
    let rec = original();
    let emg = write_tmp("emg2.csv", &emg_text(&rec));
    let long_gap = write_tmp("gap.csv", &motive_text(&rec, 100..120));
    let e = import(&long_gap, &emg, 5).unwrap_err();
    assert!(
        e.contains("Subject:RHand") && e.contains("20 frames"),
        "{e}"
    );
    let renamed = write_tmp(
        "renamed.csv",
        &motive_text(&rec, 0..0).replace("Subject:LElbow", "S:LE"),
    );
    let e = import(&renamed, &emg, 5).unwrap_err();
    assert!(e.contains("names all six"), "{e}");
    assert!(
        AxisMap::parse("x=z,y=-x,z=y").is_err(),
        "a mirror must be refused"
    );
    assert!(AxisMap::parse("x=z,y=z,z=y").is_err());
    assert!(
        MarkerNames::parse("right_shoulder=a")
            .unwrap_err()
            .contains("right_elbow")
    );
}
