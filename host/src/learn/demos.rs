//! Reading demonstrations (the CSV schema of `fixtures/demos/README.md`) and aligning them at
//! contact.

use std::path::{Path, PathBuf};

use nalgebra::Vector3;
use softcatch_core::learn::ArmMarkers;

/// Column names of a recording, in order.
pub const COLUMNS: [&str; 21] = [
    "time",
    "right_shoulder_x",
    "right_shoulder_y",
    "right_shoulder_z",
    "right_elbow_x",
    "right_elbow_y",
    "right_elbow_z",
    "right_hand_x",
    "right_hand_y",
    "right_hand_z",
    "left_shoulder_x",
    "left_shoulder_y",
    "left_shoulder_z",
    "left_elbow_x",
    "left_elbow_y",
    "left_elbow_z",
    "left_hand_x",
    "left_hand_y",
    "left_hand_z",
    "right_biceps",
    "left_biceps",
];

/// A problem with a demonstration file, with where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct DemoError {
    /// The file.
    pub path: PathBuf,
    /// 1-based line, if the problem is on one line.
    pub line: Option<usize>,
    /// What is wrong (names the column where there is one).
    pub message: String,
}

impl std::fmt::Display for DemoError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.line {
            Some(l) => write!(f, "{}:{l}: {}", self.path.display(), self.message),
            None => write!(f, "{}: {}", self.path.display(), self.message),
        }
    }
}

impl std::error::Error for DemoError {}

/// One sample of a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DemoSample {
    /// Time since the start of the recording, s.
    pub time: f64,
    /// Right arm markers, m.
    pub right: ArmMarkers,
    /// Left arm markers, m.
    pub left: ArmMarkers,
    /// Normalised biceps activation, right arm.
    pub right_biceps: f64,
    /// Normalised biceps activation, left arm.
    pub left_biceps: f64,
}

impl DemoSample {
    /// The "end effector" of the two hands: their midpoint, m.
    pub fn hands(&self) -> Vector3<f64> {
        (self.right.hand + self.left.hand) * 0.5
    }
}

/// One recorded trial.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Where it was read from.
    pub path: PathBuf,
    /// The samples, in time order.
    pub samples: Vec<DemoSample>,
}

/// One row of `trials.csv`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct TrialEntry {
    /// Trial number.
    pub trial: usize,
    /// Whether it is used for learning.
    pub selected: bool,
    /// Free text.
    pub note: String,
}

fn err(path: &Path, line: Option<usize>, message: impl Into<String>) -> DemoError {
    DemoError {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn read(path: &Path) -> Result<String, DemoError> {
    std::fs::read_to_string(path).map_err(|e| err(path, None, e.to_string()))
}

/// Data lines (1-based number, text): blank lines and `#` comments skipped.
fn data_lines(text: &str) -> impl Iterator<Item = (usize, &str)> {
    text.lines()
        .enumerate()
        .map(|(i, l)| (i + 1, l.trim()))
        .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'))
}

/// Reads `trials.csv`: `trial,selected,note`.
pub fn read_manifest(path: &Path) -> Result<Vec<TrialEntry>, DemoError> {
    let text = read(path)?;
    let mut lines = data_lines(&text);
    match lines.next() {
        Some((_, h)) if h.replace(' ', "") == "trial,selected,note" => {}
        Some((n, _)) => return Err(err(path, Some(n), "header must be `trial,selected,note`")),
        None => return Err(err(path, None, "empty manifest")),
    }
    lines
        .map(|(n, l)| {
            let mut cells = l.splitn(3, ',');
            let trial = cells
                .next()
                .and_then(|c| c.trim().parse().ok())
                .ok_or_else(|| err(path, Some(n), "`trial` is not a number"))?;
            let selected = match cells.next().map(str::trim) {
                Some("1") | Some("true") => true,
                Some("0") | Some("false") => false,
                _ => return Err(err(path, Some(n), "`selected` must be 0 or 1")),
            };
            let note = cells.next().unwrap_or("").trim().to_string();
            Ok(TrialEntry {
                trial,
                selected,
                note,
            })
        })
        .collect()
}

/// Reads one recording; every cell must be a finite number and time must increase.
pub fn read_recording(path: &Path) -> Result<Recording, DemoError> {
    let text = read(path)?;
    let mut lines = data_lines(&text);
    let header = lines
        .next()
        .ok_or_else(|| err(path, None, "no header line"))?;
    let names: Vec<&str> = header.1.split(',').map(str::trim).collect();
    if names != COLUMNS {
        return Err(err(
            path,
            Some(header.0),
            format!("header must be `{}`", COLUMNS.join(",")),
        ));
    }
    let mut samples = Vec::new();
    for (n, line) in lines {
        let cells: Vec<&str> = line.split(',').collect();
        if cells.len() != COLUMNS.len() {
            return Err(err(
                path,
                Some(n),
                format!("{} cells, expected {}", cells.len(), COLUMNS.len()),
            ));
        }
        let mut v = [0.0; 21];
        for ((x, cell), name) in v.iter_mut().zip(&cells).zip(COLUMNS) {
            *x = cell
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| {
                    err(
                        path,
                        Some(n),
                        format!("`{name}` is missing or not a finite number"),
                    )
                })?;
        }
        let p = |i: usize| Vector3::new(v[i], v[i + 1], v[i + 2]);
        let sample = DemoSample {
            time: v[0],
            right: ArmMarkers {
                shoulder: p(1),
                elbow: p(4),
                hand: p(7),
            },
            left: ArmMarkers {
                shoulder: p(10),
                elbow: p(13),
                hand: p(16),
            },
            right_biceps: v[19],
            left_biceps: v[20],
        };
        if samples
            .last()
            .is_some_and(|s: &DemoSample| s.time >= sample.time)
        {
            return Err(err(path, Some(n), "`time` does not increase"));
        }
        samples.push(sample);
    }
    if samples.len() < 10 {
        return Err(err(path, None, "fewer than 10 samples"));
    }
    Ok(Recording {
        path: path.to_path_buf(),
        samples,
    })
}

/// A recording aligned at contact.
#[derive(Debug, Clone, PartialEq)]
pub struct AlignedTrial {
    /// Contact time in the recording's clock, s.
    pub contact_time: f64,
    /// Hands' midpoint at contact, m.
    pub contact_position: Vector3<f64>,
    /// Index of the first sample after contact.
    pub first_after: usize,
    /// Hands' midpoint velocity per sample, m/s (central differences that never straddle the
    /// contact).
    pub velocities: Vec<Vector3<f64>>,
}

/// Finds the contact and differentiates the hands' trajectory.
///
/// Contact is where the hands start to fall: the first pair of consecutive sample intervals
/// whose downward hand speed both exceed `speed_threshold` (m/s). Inside the first interval the
/// instant is interpolated assuming the hands fall at the next interval's speed right after
/// contact: `t_c = t_{j+1} − Δz_j / v_{j+1}`. The contact position is the mean of the five
/// samples before it (the hands are still then).
pub fn align(rec: &Recording, speed_threshold: f64) -> Result<AlignedTrial, DemoError> {
    let s = &rec.samples;
    let z: Vec<f64> = s.iter().map(|x| x.hands().z).collect();
    let t: Vec<f64> = s.iter().map(|x| x.time).collect();
    let fall = |j: usize| (z[j] - z[j + 1]) / (t[j + 1] - t[j]);
    let j = (1..s.len().saturating_sub(2))
        .find(|&j| fall(j) > speed_threshold && fall(j + 1) > speed_threshold)
        .ok_or_else(|| {
            err(
                &rec.path,
                None,
                format!("no contact: the hands never fall faster than {speed_threshold} m/s"),
            )
        })?;
    let frac = ((z[j] - z[j + 1]) / (fall(j + 1) * (t[j + 1] - t[j]))).clamp(0.0, 1.0);
    let contact_time = t[j + 1] - frac * (t[j + 1] - t[j]);
    let before = j.saturating_sub(4)..=j;
    let count = before.clone().count() as f64;
    let contact_position = before.map(|i| s[i].hands()).sum::<Vector3<f64>>() / count;
    let first_after = j + 1;
    let n = s.len();
    let velocities = (0..n)
        .map(|i| {
            let (a, b) = if i == 0 || i == first_after {
                (i, (i + 1).min(n - 1))
            } else if i + 1 == n || i + 1 == first_after {
                (i - 1, i)
            } else {
                (i - 1, i + 1)
            };
            (s[b].hands() - s[a].hands()) / (t[b] - t[a])
        })
        .collect();
    Ok(AlignedTrial {
        contact_time,
        contact_position,
        first_after,
        velocities,
    })
}

/// A recording as CSV text in the schema [`read_recording`] reads (positions to 1 µm,
/// activations to 1e-5).
pub fn recording_csv(rec: &Recording, comment: &str) -> String {
    use std::fmt::Write as _;
    let mut s = String::new();
    for line in comment.lines() {
        let _ = writeln!(s, "# {line}");
    }
    let _ = writeln!(s, "{}", COLUMNS.join(","));
    for x in &rec.samples {
        let _ = write!(s, "{:.6}", x.time);
        for arm in [&x.right, &x.left] {
            for p in [arm.shoulder, arm.elbow, arm.hand] {
                let _ = write!(s, ",{:.6},{:.6},{:.6}", p.x, p.y, p.z);
            }
        }
        let _ = writeln!(s, ",{:.5},{:.5}", x.right_biceps, x.left_biceps);
    }
    s
}
