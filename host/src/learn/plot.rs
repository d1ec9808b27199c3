//! `softcatch learn --plot DIR`: PNG figures of what was learned.
//!
//! - `trajectory.png`: the selected demonstrations (grey) with the GMR mean ± 2σ, vertical
//!   displacement and velocity versus time since contact;
//! - `stiffness.png`: the learned stiffness (HVS) over time along the mean demonstration, from
//!   contact to the lowest point, with the per-sample human estimates (the paper's Fig. 4);
//! - `kmp.png`: the KMP adapted to an example catching point, against the shifted GMR reference.

use std::ops::Range;
use std::path::{Path, PathBuf};

use nalgebra::{Vector3, Vector6};
use plotters::coord::Shift;
use plotters::prelude::*;
use softcatch_core::learn::{CatchingPoint, decode_stiffness};

use super::TrainingRows;
use super::font;
use super::model::PostCatchModel;

/// Why a figure could not be written.
#[derive(Debug)]
pub struct PlotError(pub String);

impl std::fmt::Display for PlotError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "plot: {}", self.0)
    }
}

impl std::error::Error for PlotError {}

fn perr(e: impl std::fmt::Debug) -> PlotError {
    PlotError(format!("{e:?}"))
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;

const GREY: RGBColor = RGBColor(170, 170, 170);
pub(crate) const BLUE: RGBColor = RGBColor(31, 119, 180);
pub(crate) const ORANGE: RGBColor = RGBColor(230, 120, 20);
pub(crate) const GREEN: RGBColor = RGBColor(40, 150, 60);
const TEXT: RGBColor = RGBColor(20, 20, 20);
const SCALE: i32 = 2;

/// One line of a panel.
pub(crate) struct Line {
    pub(crate) points: Vec<(f64, f64)>,
    pub(crate) color: RGBColor,
    pub(crate) width: u32,
    pub(crate) label: Option<String>,
}

/// A shaded band between two curves sampled at the same abscissae.
pub(crate) struct Band {
    pub(crate) lower: Vec<(f64, f64)>,
    pub(crate) upper: Vec<(f64, f64)>,
    pub(crate) color: RGBColor,
    pub(crate) label: String,
}

pub(crate) struct Panel {
    pub(crate) title: String,
    pub(crate) x_label: &'static str,
    pub(crate) y_label: &'static str,
    pub(crate) bands: Vec<Band>,
    pub(crate) lines: Vec<Line>,
    pub(crate) markers: Vec<(f64, f64)>,
}

fn text(root: &Area<'_>, s: &str, at: (i32, i32), color: &RGBColor) -> Result<(), PlotError> {
    let mut result = Ok(());
    font::render(s, at, SCALE, |x, y| {
        if result.is_ok() {
            result = root.draw_pixel((x, y), color).map_err(perr);
        }
    });
    result
}

/// Tick values: a step of 1, 2 or 5 × 10ᵏ giving about five ticks, and the decimals to print.
fn ticks(r: &Range<f64>) -> (Vec<f64>, usize) {
    let raw = (r.end - r.start) / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .into_iter()
        .map(|m| m * mag)
        .find(|s| *s >= raw)
        .unwrap_or(10.0 * mag);
    let decimals = (-step.log10().floor()).max(0.0) as usize;
    let first = (r.start / step).ceil() as i64;
    let last = (r.end / step).floor() as i64;
    ((first..=last).map(|i| i as f64 * step).collect(), decimals)
}

fn bounds(panel: &Panel) -> (Range<f64>, Range<f64>) {
    let pts = panel
        .lines
        .iter()
        .flat_map(|l| l.points.iter())
        .chain(
            panel
                .bands
                .iter()
                .flat_map(|b| b.lower.iter().chain(&b.upper)),
        )
        .chain(&panel.markers);
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for (x, y) in pts.filter(|(x, y)| x.is_finite() && y.is_finite()) {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    let pad = 0.05 * (y1 - y0).max(1e-9);
    (x0..x1.max(x0 + 1e-9), (y0 - pad)..(y1 + pad))
}

fn draw_panel(root: &Area<'_>, area: &Area<'_>, panel: &Panel) -> Result<(), PlotError> {
    let (xr, yr) = bounds(panel);
    let mut chart = ChartBuilder::on(area)
        .margin(12)
        .margin_top(36)
        .margin_bottom(50)
        .margin_left(110)
        .build_cartesian_2d(xr.clone(), yr.clone())
        .map_err(perr)?;
    // Grid and frame drawn here: plotters' mesh would draw its labels with a font we do not
    // have (its fallback font panics on text).
    let (xt, xd) = ticks(&xr);
    let (yt, yd) = ticks(&yr);
    let grid = RGBColor(225, 225, 225);
    let grid_lines = xt
        .iter()
        .map(|&t| vec![(t, yr.start), (t, yr.end)])
        .chain(yt.iter().map(|&t| vec![(xr.start, t), (xr.end, t)]));
    chart
        .draw_series(grid_lines.map(|pts| PathElement::new(pts, grid)))
        .map_err(perr)?;
    let frame = vec![
        (xr.start, yr.start),
        (xr.end, yr.start),
        (xr.end, yr.end),
        (xr.start, yr.end),
        (xr.start, yr.start),
    ];
    chart
        .draw_series(std::iter::once(PathElement::new(frame, TEXT)))
        .map_err(perr)?;
    for b in &panel.bands {
        let mut pts = b.upper.clone();
        pts.extend(b.lower.iter().rev());
        chart
            .draw_series(std::iter::once(Polygon::new(
                pts,
                b.color.mix(0.25).filled(),
            )))
            .map_err(perr)?;
    }
    for l in &panel.lines {
        let style = ShapeStyle {
            color: l.color.to_rgba(),
            filled: false,
            stroke_width: l.width,
        };
        chart
            .draw_series(LineSeries::new(l.points.iter().copied(), style))
            .map_err(perr)?;
    }
    chart
        .draw_series(
            panel
                .markers
                .iter()
                .map(|p| Circle::new(*p, 6, ORANGE.filled())),
        )
        .map_err(perr)?;
    // Text: title, tick labels, axis names and legend, in the bitmap font.
    let (ox, oy) = area.get_base_pixel();
    text(root, &panel.title, (ox + 110, oy + 10), &TEXT)?;
    for t in xt {
        let (px, py) = chart.backend_coord(&(t, yr.start));
        let s = format!("{t:.xd$}");
        text(
            root,
            &s,
            (px - font::text_width(&s, SCALE) / 2, py + 8),
            &TEXT,
        )?;
    }
    for t in yt {
        let (px, py) = chart.backend_coord(&(xr.start, t));
        let s = format!("{t:.yd$}");
        text(
            root,
            &s,
            (px - 8 - font::text_width(&s, SCALE), py - 7),
            &TEXT,
        )?;
    }
    let (px, py) = chart.backend_coord(&(xr.end, yr.start));
    text(
        root,
        panel.x_label,
        (px - font::text_width(panel.x_label, SCALE), py + 26),
        &TEXT,
    )?;
    let (px, py) = chart.backend_coord(&(xr.start, yr.end));
    text(root, panel.y_label, (px + 8, py + 4), &TEXT)?;
    let legend = panel
        .bands
        .iter()
        .map(|b| (b.label.as_str(), b.color))
        .chain(
            panel
                .lines
                .iter()
                .filter_map(|l| l.label.as_deref().map(|s| (s, l.color))),
        );
    let (px, py) = chart.backend_coord(&(xr.end, yr.end));
    for (i, (label, color)) in legend.enumerate() {
        let w = font::text_width(label, SCALE);
        text(root, label, (px - w - 8, py + 6 + 18 * i as i32), &color)?;
    }
    Ok(())
}

pub(crate) fn figure(path: &Path, panels: &[Panel]) -> Result<(), PlotError> {
    let height = 420 * panels.len() as u32;
    let root = BitMapBackend::new(path, (1000, height)).into_drawing_area();
    root.fill(&WHITE).map_err(perr)?;
    let areas = root.split_evenly((panels.len(), 1));
    for (area, panel) in areas.iter().zip(panels) {
        draw_panel(&root, area, panel)?;
    }
    root.present().map_err(perr)
}

/// Samples `f` on `n + 1` points of `[a, b]`.
fn sample<T>(a: f64, b: f64, n: usize, f: impl Fn(f64) -> T) -> Vec<(f64, T)> {
    (0..=n)
        .map(|i| {
            let s = a + (b - a) * i as f64 / n as f64;
            (s, f(s))
        })
        .collect()
}

fn demo_lines(trials: &[(usize, TrainingRows)], column: usize) -> Vec<Line> {
    trials
        .iter()
        .enumerate()
        .map(|(i, (_, rows))| Line {
            points: rows.trajectory.iter().map(|r| (r[0], r[column])).collect(),
            color: GREY,
            width: 1,
            label: (i == 0).then(|| format!("DEMONSTRATIONS ({} TRIALS)", trials.len())),
        })
        .collect()
}

fn gmr_panel(
    model: &PostCatchModel,
    trials: &[(usize, TrainingRows)],
    window: f64,
    axis: usize,
    title: &str,
    y_label: &'static str,
) -> Panel {
    let pts = sample(0.0, window, 300, |s| model.trajectory.evaluate(s).ok());
    let ok: Vec<_> = pts.iter().filter_map(|(s, o)| o.map(|o| (*s, o))).collect();
    let sd = |o: &softcatch_core::learn::GmrOutput<6>| o.covariance[(axis, axis)].max(0.0).sqrt();
    Panel {
        title: title.into(),
        x_label: "TIME SINCE CONTACT (S)",
        y_label,
        bands: vec![Band {
            lower: ok
                .iter()
                .map(|(s, o)| (*s, o.mean[axis] - 2.0 * sd(o)))
                .collect(),
            upper: ok
                .iter()
                .map(|(s, o)| (*s, o.mean[axis] + 2.0 * sd(o)))
                .collect(),
            color: BLUE,
            label: "GMR MEAN +- 2 SIGMA".into(),
        }],
        lines: demo_lines(trials, axis + 1)
            .into_iter()
            .chain(std::iter::once(Line {
                points: ok.iter().map(|(s, o)| (*s, o.mean[axis])).collect(),
                color: BLUE,
                width: 3,
                label: None,
            }))
            .collect(),
        markers: vec![],
    }
}

/// Writes the three figures into `dir` and returns their paths.
pub fn write_figures(
    dir: &Path,
    model: &PostCatchModel,
    trials: &[(usize, TrainingRows)],
    window: f64,
) -> Result<Vec<PathBuf>, PlotError> {
    std::fs::create_dir_all(dir).map_err(perr)?;
    let mut written = Vec::new();

    let path = dir.join("trajectory.png");
    figure(
        &path,
        &[
            gmr_panel(
                model,
                trials,
                window,
                2,
                "POST-CATCH HAND DISPLACEMENT, VERTICAL",
                "DZ (M)",
            ),
            gmr_panel(
                model,
                trials,
                window,
                5,
                "POST-CATCH HAND VELOCITY, VERTICAL",
                "VZ (M/S)",
            ),
        ],
    )?;
    written.push(path);

    // Stiffness over time along the GMR mean displacement, contact to the lowest point.
    let d_max = model.stiffness.displacement_max();
    let along: Vec<(f64, f64)> = sample(0.0, window, 600, |s| {
        model
            .trajectory
            .evaluate(s)
            .map(|o| -o.mean[2])
            .unwrap_or(0.0)
    });
    let end = along
        .iter()
        .position(|(_, d)| *d >= d_max)
        .unwrap_or(along.len() - 1);
    let diag = |a: usize| -> Vec<(f64, f64)> {
        along[..=end]
            .iter()
            .filter_map(|(s, d)| {
                model
                    .stiffness
                    .evaluate(*d)
                    .ok()
                    .map(|o| (*s, o.stiffness[(a, a)]))
            })
            .collect()
    };
    let mut lines: Vec<Line> = trials
        .iter()
        .enumerate()
        .map(|(i, (_, rows))| Line {
            points: rows
                .stiffness
                .iter()
                .zip(&rows.trajectory)
                .filter_map(|(k, t)| {
                    let v = Vector6::from_fn(|j, _| k[1 + j]);
                    decode_stiffness(&v).ok().map(|m| (t[0], m[(2, 2)]))
                })
                .collect(),
            color: GREY,
            width: 1,
            label: (i == 0).then(|| "HUMAN KZZ PER SAMPLE".to_string()),
        })
        .collect();
    for (a, color, name) in [(0, GREEN, "KXX"), (1, ORANGE, "KYY"), (2, BLUE, "KZZ")] {
        lines.push(Line {
            points: diag(a),
            color,
            width: 3,
            label: Some(format!("LEARNED {name} (LIMITED)")),
        });
    }
    let path = dir.join("stiffness.png");
    figure(
        &path,
        &[Panel {
            title: "LEARNED HUMAN VARIABLE STIFFNESS, CONTACT TO LOWEST POINT".into(),
            x_label: "TIME SINCE CONTACT (S)",
            y_label: "STIFFNESS (N/M)",
            bands: vec![],
            lines,
            markers: vec![],
        }],
    )?;
    written.push(path);

    // KMP through an example catching point.
    let c = CatchingPoint {
        position: Vector3::new(0.45, 0.0, 0.5),
        velocity: Vector3::new(0.0, 0.0, -0.9),
    };
    let mut kmp = model.kmp.clone();
    kmp.adapt(&c).map_err(perr)?;
    let kmp_pts = sample(-0.05, window + 0.05, 400, |s| kmp.evaluate(s).ok());
    let reference = sample(0.0, window, 300, |s| model.trajectory.evaluate(s).ok());
    let mut panels = Vec::new();
    for (axis, title, label) in [
        (2, "KMP THROUGH A CATCHING POINT: HEIGHT", "Z (M)"),
        (
            5,
            "KMP THROUGH A CATCHING POINT: VERTICAL VELOCITY",
            "VZ (M/S)",
        ),
    ] {
        let offset = if axis < 3 { c.position[axis] } else { 0.0 };
        let r: Vec<_> = reference
            .iter()
            .filter_map(|(s, o)| o.map(|o| (*s, o)))
            .collect();
        let sd =
            |o: &softcatch_core::learn::GmrOutput<6>| o.covariance[(axis, axis)].max(0.0).sqrt();
        panels.push(Panel {
            title: title.into(),
            x_label: "TIME SINCE CONTACT (S)",
            y_label: label,
            bands: vec![Band {
                lower: r
                    .iter()
                    .map(|(s, o)| (*s, offset + o.mean[axis] - 2.0 * sd(o)))
                    .collect(),
                upper: r
                    .iter()
                    .map(|(s, o)| (*s, offset + o.mean[axis] + 2.0 * sd(o)))
                    .collect(),
                color: BLUE,
                label: "GMR REFERENCE +- 2 SIGMA".into(),
            }],
            lines: vec![Line {
                points: kmp_pts
                    .iter()
                    .filter_map(|(s, o)| {
                        o.map(|o| {
                            let v = if axis < 3 {
                                o.position[axis]
                            } else {
                                o.velocity[axis - 3]
                            };
                            (*s, v)
                        })
                    })
                    .collect(),
                color: TEXT,
                width: 3,
                label: Some("KMP (SPEED-LIMITED)".into()),
            }],
            markers: vec![(
                0.0,
                if axis < 3 {
                    c.position[axis]
                } else {
                    c.velocity[axis - 3]
                },
            )],
        });
    }
    let path = dir.join("kmp.png");
    figure(&path, &panels)?;
    written.push(path);
    Ok(written)
}
