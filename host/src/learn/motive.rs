//! Import of OptiTrack Motive CSV marker exports (with a separate EMG file) into the
//! demonstration schema of `fixtures/demos/README.md`.
//!
//! A Motive export (header enabled) starts with a metadata row (`Format Version,…,Length
//! Units,Meters,…`), then header rows naming each column's asset type, name, ID and kind
//! (`Position`, `Rotation`, …), and finally the row `Frame,Time (Seconds),X,Y,Z,…` above the
//! data. We read the length unit from the metadata, find the name row as the header row that
//! holds all six mapped marker names, take each marker's `Position` X/Y/Z columns, map Motive's
//! axes into the demonstration frame (x forward, y left, z up; Motive's default is y up) and
//! fill short occlusion gaps (blank cells) by linear interpolation. EMG comes from a CSV
//! `time,right_biceps,left_biceps` on the same clock and is interpolated to the marker frames.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};
use softcatch_core::learn::ArmMarkers;

use super::demos::{DemoError, DemoSample, Recording};

/// The Motive marker names of the six points, in the order right shoulder, right elbow, right
/// hand, left shoulder, left elbow, left hand.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MarkerNames(pub [String; 6]);

/// The roles of [`MarkerNames`], as the `--map` keys spell them.
pub const ROLES: [&str; 6] = [
    "right_shoulder",
    "right_elbow",
    "right_hand",
    "left_shoulder",
    "left_elbow",
    "left_hand",
];

impl MarkerNames {
    /// Parses `right_shoulder=NAME,right_elbow=NAME,…` (all six roles, any order).
    pub fn parse(spec: &str) -> Result<Self, String> {
        let mut names: [Option<String>; 6] = Default::default();
        for item in spec.split(',').filter(|s| !s.trim().is_empty()) {
            let (role, name) = item
                .split_once('=')
                .ok_or_else(|| format!("`{item}`: expected ROLE=NAME"))?;
            let i = ROLES
                .iter()
                .position(|r| *r == role.trim())
                .ok_or_else(|| {
                    format!(
                        "unknown role `{}`; roles are {}",
                        role.trim(),
                        ROLES.join(", ")
                    )
                })?;
            names[i] = Some(name.trim().to_string());
        }
        let mut out: [String; 6] = Default::default();
        for (i, n) in names.into_iter().enumerate() {
            out[i] = n.ok_or_else(|| format!("role `{}` is not mapped", ROLES[i]))?;
        }
        Ok(Self(out))
    }
}

/// How Motive's axes map into the demonstration frame: a signed permutation with determinant
/// +1 (a mirror would swap the arms).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisMap(pub Matrix3<f64>);

impl AxisMap {
    /// Parses `x=z,y=x,z=y` (the default: Motive's y up and z towards where the subject faces);
    /// each right-hand side is one of `x y z -x -y -z`.
    pub fn parse(spec: &str) -> Result<Self, String> {
        let mut m = Matrix3::<f64>::zeros();
        let mut seen = [false; 3];
        for item in spec.split(',') {
            let (lhs, rhs) = item
                .split_once('=')
                .ok_or_else(|| format!("`{item}`: expected AXIS=[-]AXIS"))?;
            let axis = |s: &str| match s.trim() {
                "x" => Some(0),
                "y" => Some(1),
                "z" => Some(2),
                _ => None,
            };
            let row = axis(lhs).ok_or_else(|| format!("`{lhs}` is not x, y or z"))?;
            let (sign, name) = match rhs.trim().strip_prefix('-') {
                Some(r) => (-1.0, r),
                None => (1.0, rhs.trim()),
            };
            let col = axis(name).ok_or_else(|| format!("`{rhs}` is not [-]x, [-]y or [-]z"))?;
            if seen[row] {
                return Err(format!("axis `{}` mapped twice", lhs.trim()));
            }
            seen[row] = true;
            m[(row, col)] = sign;
        }
        if !seen.iter().all(|s| *s) || (m.determinant() - 1.0).abs() > 1e-12 {
            return Err(
                "the axis map must be a rotation: each of x, y, z once, determinant +1".into(),
            );
        }
        Ok(Self(m))
    }
}

/// One Motive frame: time (s) and the six markers (m, demonstration frame) in [`ROLES`] order.
pub type MarkerFrame = (f64, [Vector3<f64>; 6]);

fn err(path: &Path, line: Option<usize>, message: impl Into<String>) -> DemoError {
    DemoError {
        path: path.to_path_buf(),
        line,
        message: message.into(),
    }
}

fn cells(line: &str) -> Vec<&str> {
    line.split(',').map(str::trim).collect()
}

/// Reads the six markers of a Motive CSV export: `(time, positions)` per frame, in metres and
/// the demonstration frame. Gaps of at most `max_gap` frames are interpolated.
pub fn read_motive(
    path: &Path,
    names: &MarkerNames,
    axes: &AxisMap,
    max_gap: usize,
) -> Result<Vec<MarkerFrame>, DemoError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, None, e.to_string()))?;
    let lines: Vec<&str> = text.lines().collect();
    let meta = cells(lines.first().copied().unwrap_or(""));
    if meta.first().copied() != Some("Format Version") {
        return Err(err(
            path,
            Some(1),
            "not a Motive CSV export (no `Format Version` row)",
        ));
    }
    let unit = meta
        .iter()
        .position(|c| *c == "Length Units")
        .and_then(|i| meta.get(i + 1))
        .copied()
        .unwrap_or("Meters");
    let scale = match unit {
        "Meters" => 1.0,
        "Centimeters" => 0.01,
        "Millimeters" => 0.001,
        other => {
            return Err(err(
                path,
                Some(1),
                format!("unknown `Length Units` `{other}`"),
            ));
        }
    };
    let axis_row = lines
        .iter()
        .position(|l| {
            let c = cells(l);
            c.first() == Some(&"Frame") && c.get(1) == Some(&"Time (Seconds)")
        })
        .ok_or_else(|| err(path, None, "no `Frame,Time (Seconds),…` header row"))?;
    let axis = cells(lines[axis_row]);
    let kind = cells(lines.get(axis_row.wrapping_sub(1)).copied().unwrap_or(""));
    let name_row = (1..axis_row)
        .rev()
        .find(|&r| {
            let c = cells(lines[r]);
            names.0.iter().all(|n| c.contains(&n.as_str()))
        })
        .ok_or_else(|| err(path, None, "no header row names all six mapped markers"))?;
    let name_cells = cells(lines[name_row]);
    let mut columns = [[0usize; 3]; 6];
    for (m, name) in names.0.iter().enumerate() {
        for (a, axis_name) in ["X", "Y", "Z"].iter().enumerate() {
            columns[m][a] = (0..name_cells.len())
                .find(|&c| {
                    name_cells[c] == name
                        && kind.get(c) == Some(&"Position")
                        && axis.get(c) == Some(axis_name)
                })
                .ok_or_else(|| {
                    err(
                        path,
                        Some(name_row + 1),
                        format!(
                            "marker `{name}` ({}) has no Position {axis_name} column",
                            ROLES[m]
                        ),
                    )
                })?;
        }
    }
    // Raw values with gaps as None, in Motive's axes.
    let mut times = Vec::new();
    let mut raw: Vec<[[Option<f64>; 3]; 6]> = Vec::new();
    for (i, line) in lines.iter().enumerate().skip(axis_row + 1) {
        if line.trim().is_empty() {
            continue;
        }
        let c = cells(line);
        let t = c
            .get(1)
            .and_then(|s| s.parse::<f64>().ok())
            .filter(|t| t.is_finite())
            .ok_or_else(|| err(path, Some(i + 1), "`Time (Seconds)` is not a finite number"))?;
        // Interpolation and the EMG merge need the frames in time order.
        if let Some(&previous) = times.last()
            && t <= previous
        {
            return Err(err(
                path,
                Some(i + 1),
                format!("`Time (Seconds)` does not increase ({t} s after {previous} s)"),
            ));
        }
        let mut row = [[None; 3]; 6];
        for (m, cols) in columns.iter().enumerate() {
            for (a, &col) in cols.iter().enumerate() {
                row[m][a] = match c.get(col).copied().unwrap_or("") {
                    "" => None,
                    // `f64::from_str` also reads "NaN" and "inf": refused like any other word.
                    s => Some(s.parse::<f64>().ok().filter(|x| x.is_finite()).ok_or_else(
                        || {
                            err(
                                path,
                                Some(i + 1),
                                format!(
                                    "`{}` {} is not a finite number",
                                    names.0[m],
                                    ["X", "Y", "Z"][a]
                                ),
                            )
                        },
                    )?),
                };
            }
        }
        times.push(t);
        raw.push(row);
    }
    fill_gaps(path, &mut raw, max_gap, names)?;
    Ok(times
        .into_iter()
        .zip(raw)
        .map(|(t, row)| {
            let p = |m: usize| {
                let v = Vector3::from_fn(|a, _| row[m][a].unwrap_or(f64::NAN) * scale);
                axes.0 * v
            };
            (t, [p(0), p(1), p(2), p(3), p(4), p(5)])
        })
        .collect())
}

/// Linear interpolation over interior runs of blank cells no longer than `max_gap` frames.
fn fill_gaps(
    path: &Path,
    raw: &mut [[[Option<f64>; 3]; 6]],
    max_gap: usize,
    names: &MarkerNames,
) -> Result<(), DemoError> {
    for m in 0..6 {
        for a in 0..3 {
            let mut i = 0;
            while i < raw.len() {
                if raw[i][m][a].is_some() {
                    i += 1;
                    continue;
                }
                let start = i;
                while i < raw.len() && raw[i][m][a].is_none() {
                    i += 1;
                }
                let gap = i - start;
                let (Some(before), Some(after)) = (
                    start.checked_sub(1).and_then(|j| raw[j][m][a]),
                    raw.get(i).and_then(|r| r[m][a]),
                ) else {
                    return Err(err(
                        path,
                        None,
                        format!(
                            "marker `{}` is missing at the start or end of the take",
                            names.0[m]
                        ),
                    ));
                };
                if gap > max_gap {
                    return Err(err(
                        path,
                        None,
                        format!(
                            "marker `{}` is occluded for {gap} frames (more than {max_gap})",
                            names.0[m]
                        ),
                    ));
                }
                for (k, row) in raw[start..i].iter_mut().enumerate() {
                    let t = (k + 1) as f64 / (gap + 1) as f64;
                    row[m][a] = Some(before + (after - before) * t);
                }
            }
        }
    }
    Ok(())
}

/// Reads an EMG file `time,right_biceps,left_biceps` (header line first, `#` comments allowed).
pub fn read_emg(path: &Path) -> Result<Vec<(f64, [f64; 2])>, DemoError> {
    let text = std::fs::read_to_string(path).map_err(|e| err(path, None, e.to_string()))?;
    let mut rows = Vec::new();
    let mut header = false;
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        if !header {
            if line.replace(' ', "") != "time,right_biceps,left_biceps" {
                return Err(err(
                    path,
                    Some(i + 1),
                    "header must be `time,right_biceps,left_biceps`",
                ));
            }
            header = true;
            continue;
        }
        let v: Vec<f64> = line
            .split(',')
            .map(|c| c.trim().parse::<f64>().ok().filter(|x| x.is_finite()))
            .collect::<Option<Vec<f64>>>()
            .filter(|v| v.len() == 3)
            .ok_or_else(|| err(path, Some(i + 1), "expected three finite numbers"))?;
        // The merge interpolates between neighbours in time order.
        if let Some(&(previous, _)) = rows.last()
            && v[0] <= previous
        {
            return Err(err(
                path,
                Some(i + 1),
                format!("`time` does not increase ({} s after {previous} s)", v[0]),
            ));
        }
        rows.push((v[0], [v[1], v[2]]));
    }
    Ok(rows)
}

/// Joins markers and EMG (interpolated linearly to the marker times) into a recording.
pub fn merge(
    path: &Path,
    markers: &[MarkerFrame],
    emg: &[(f64, [f64; 2])],
) -> Result<Recording, DemoError> {
    let mut samples = Vec::with_capacity(markers.len());
    for (t, p) in markers {
        let j = emg.partition_point(|(te, _)| te <= t);
        let e = match (j.checked_sub(1).and_then(|i| emg.get(i)), emg.get(j)) {
            (Some((ta, a)), Some((tb, b))) => {
                let w = (t - ta) / (tb - ta);
                [a[0] + (b[0] - a[0]) * w, a[1] + (b[1] - a[1]) * w]
            }
            (Some((ta, a)), None) if (t - ta).abs() < 1e-9 => *a,
            _ => {
                let span = match (emg.first(), emg.last()) {
                    (Some((a, _)), Some((b, _))) => format!("the EMG covers [{a}, {b}] s"),
                    _ => "the EMG file has no rows".to_owned(),
                };
                return Err(err(
                    path,
                    None,
                    format!("no EMG around `Time (Seconds)` t = {t} s ({span})"),
                ));
            }
        };
        samples.push(DemoSample {
            time: *t,
            right: ArmMarkers {
                shoulder: p[0],
                elbow: p[1],
                hand: p[2],
            },
            left: ArmMarkers {
                shoulder: p[3],
                elbow: p[4],
                hand: p[5],
            },
            right_biceps: e[0],
            left_biceps: e[1],
        });
    }
    Ok(Recording {
        path: path.to_path_buf(),
        samples,
    })
}
