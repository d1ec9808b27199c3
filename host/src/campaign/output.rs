//! What a campaign writes: `campaign.csv` (one row per run), `summary.md`, the figures, the
//! replay files, and the JSON object of `--json`.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use softcatch_core::catcher::Method;

use super::classify::wilson;
use super::{Campaign, RunRecord};
use crate::learn::plot::{self, Line, Panel};
use crate::sim::report::number;
use crate::sim::{SimError, method_name, replay};

/// The CSV header: the run, every drawn parameter, the envelope, the outcome and the figures.
pub const CSV_HEADER: &str = "id,condition,method,seed,ball,height_m,offset_x_m,offset_y_m,\
ball_mass_kg,ball_radius_m,restitution,contact_stiffness,ft_noise_n,plate_mass_told,\
plant_mass_scale,plant_inertia_scale,friction_scale,ft_drift_x_nps,ft_drift_y_nps,\
ft_drift_z_nps,ft_latency_ticks,release_time_error_s,release_error_x_m,release_error_y_m,\
release_error_z_m,object_dropout,in_envelope,envelope_residual_mps,envelope_peak_n,outcome,\
cause,fmax_n,peak_tau_j_ratio,impact_rel_velocity_mps,end_slip_mps,wall_time_s";

/// One CSV row; numbers in full (shortest round-trip) precision.
fn csv_row(r: &RunRecord) -> String {
    let s = r.scenario();
    let d = &s.disturbances;
    let mut row = format!(
        "{},{},{},{},{}",
        r.id,
        r.condition.index,
        method_name(r.method),
        s.seed,
        s.ball.name()
    );
    for v in [
        s.height,
        s.offset_x,
        s.offset_y,
        s.ball_mass,
        s.ball_radius,
        s.restitution,
        s.contact_stiffness,
        s.noise,
        d.plate_mass_told,
        d.plant_mass_scale,
        d.plant_inertia_scale,
        d.friction,
    ]
    .iter()
    .chain(&d.ft_bias_drift)
    {
        let _ = write!(row, ",{v}");
    }
    let _ = write!(row, ",{},{}", d.ft_latency_ticks, d.release_time_error);
    for v in d.release_position_error {
        let _ = write!(row, ",{v}");
    }
    let _ = write!(
        row,
        ",{},{},{},{},{},{},{},{},{},{},{}",
        d.object_dropout,
        u8::from(r.envelope.inside),
        r.envelope.residual_speed,
        r.envelope.peak_force,
        r.outcome,
        r.cause.key(),
        r.f_max,
        r.peak_tau_j,
        r.impact_relative_velocity
            .map_or_else(String::new, |v| v.to_string()),
        r.end_slip_speed,
        r.wall_time,
    );
    row
}

/// Per-method counts.
#[derive(Debug, Clone, Default)]
struct Tally {
    runs: usize,
    caught: usize,
    envelope_runs: usize,
    envelope_caught: usize,
    failures: BTreeMap<String, usize>,
}

impl Campaign {
    fn tally(&self, method: Method) -> Tally {
        let mut t = Tally::default();
        for r in self.runs.iter().filter(|r| r.method == method) {
            let caught = r.cause.caught();
            t.runs += 1;
            t.caught += usize::from(caught);
            if r.envelope.inside {
                t.envelope_runs += 1;
                t.envelope_caught += usize::from(caught);
            }
            if !caught {
                *t.failures.entry(r.cause.key()).or_default() += 1;
            }
        }
        t
    }

    /// The campaign as one JSON object: runs, seed, wall time and per method the success
    /// rate, its Wilson 95 % interval, the in-envelope figures and the failure causes.
    pub fn to_json(&self) -> serde_json::Value {
        let mut methods = serde_json::Map::new();
        for &m in &self.methods {
            let t = self.tally(m);
            let (lo, hi) = wilson(t.caught, t.runs);
            methods.insert(
                method_name(m).into(),
                serde_json::json!({
                    "runs": t.runs,
                    "caught": t.caught,
                    "success_rate": if t.runs > 0 { t.caught as f64 / t.runs as f64 } else { 0.0 },
                    "ci95": [lo, hi],
                    "in_envelope": {"runs": t.envelope_runs, "caught": t.envelope_caught},
                    "failures": t.failures,
                }),
            );
        }
        serde_json::json!({
            "runs": self.runs.len(),
            "seed": self.seed,
            "wall_time_s": self.wall_time,
            "methods": methods,
        })
    }

    /// The markdown summary: per method the success rate with its interval and the
    /// in-envelope figures, the failure taxonomy, the first failures.
    pub fn summary(&self) -> String {
        let mut s = String::from("# softcatch campaign\n\n");
        let conditions = self.runs.len() / self.methods.len().max(1);
        let e = &self.envelope;
        let _ = writeln!(
            s,
            "{} runs: {} conditions × {} methods, master seed {}, wall time {} s.\n\n\
             Envelope (fixed before the runs): silhouette on the plate (|offset| ≤ {} mm − \
             radius) and the impact left after velocity matching (plate {} m/s, {} m/s² at the \
             catch pose) below {} N on a rigid plate.\n",
            self.runs.len(),
            conditions,
            self.methods.len(),
            self.seed,
            number(self.wall_time, 1),
            number(e.half_side * 1e3, 0),
            number(e.plate_speed, 2),
            number(e.plate_acceleration, 1),
            number(e.force_threshold, 0),
        );
        let _ = writeln!(
            s,
            "| method | runs | caught | success rate | Wilson 95 % | in envelope: runs | caught \
             | success rate |"
        );
        let _ = writeln!(s, "|---|---|---|---|---|---|---|---|");
        let tallies: Vec<(Method, Tally)> =
            self.methods.iter().map(|&m| (m, self.tally(m))).collect();
        let rate = |k: usize, n: usize| {
            if n == 0 {
                "—".to_owned()
            } else {
                format!("{} %", number(100.0 * k as f64 / n as f64, 2))
            }
        };
        for (m, t) in &tallies {
            let (lo, hi) = wilson(t.caught, t.runs);
            let (elo, ehi) = wilson(t.envelope_caught, t.envelope_runs);
            let _ = writeln!(
                s,
                "| {} | {} | {} | {} | {}–{} % | {} | {} | {} ({}–{} %) |",
                method_name(*m),
                t.runs,
                t.caught,
                rate(t.caught, t.runs),
                number(100.0 * lo, 2),
                number(100.0 * hi, 2),
                t.envelope_runs,
                t.envelope_caught,
                rate(t.envelope_caught, t.envelope_runs),
                number(100.0 * elo, 2),
                number(100.0 * ehi, 2),
            );
        }
        let mut causes: Vec<&String> = tallies
            .iter()
            .flat_map(|(_, t)| t.failures.keys())
            .collect();
        causes.sort();
        causes.dedup();
        let _ = writeln!(s, "\nFailure taxonomy (runs per cause):\n");
        let _ = write!(s, "| cause |");
        for (m, _) in &tallies {
            let _ = write!(s, " {} |", method_name(*m));
        }
        let _ = writeln!(s, "\n|---|{}", "---|".repeat(tallies.len()));
        if causes.is_empty() {
            let _ = writeln!(s, "| none |{}", " 0 |".repeat(tallies.len()));
        }
        for c in causes {
            let _ = write!(s, "| {c} |");
            for (_, t) in &tallies {
                let _ = write!(s, " {} |", t.failures.get(c).copied().unwrap_or(0));
            }
            s.push('\n');
        }
        let failures: Vec<&RunRecord> = self.runs.iter().filter(|r| !r.cause.caught()).collect();
        if !failures.is_empty() {
            let _ = writeln!(
                s,
                "\nFirst failures (replay: `softcatch sim --replay <out>/replay/<id>.json`):\n"
            );
            let _ = writeln!(
                s,
                "| id | cause | ball | height [cm] | offset [mm] | mass [kg] | in envelope \
                 | F_max [N] | peak τ_J ratio |"
            );
            let _ = writeln!(s, "|---|---|---|---|---|---|---|---|---|");
            for r in failures.iter().take(10) {
                let sc = r.scenario();
                let _ = writeln!(
                    s,
                    "| {} | {} | {} | {} | {}, {} | {} | {} | {} | {} |",
                    r.id,
                    r.cause.key(),
                    sc.ball.name(),
                    number(sc.height * 1e2, 1),
                    number(sc.offset_x * 1e3, 0),
                    number(sc.offset_y * 1e3, 0),
                    number(sc.ball_mass, 2),
                    if r.envelope.inside { "yes" } else { "no" },
                    number(r.f_max, 1),
                    number(r.peak_tau_j, 2),
                );
            }
        }
        s
    }

    /// Success rate against `x` in `bins` equal bins over `range`, one line per method.
    fn rate_panel(
        &self,
        title: &str,
        x_label: &'static str,
        range: (f64, f64),
        x: &dyn Fn(&RunRecord) -> f64,
    ) -> Panel {
        const BINS: usize = 6;
        let width = (range.1 - range.0) / BINS as f64;
        let lines = self
            .methods
            .iter()
            .zip(COLORS.iter().cycle())
            .map(|(&m, &color)| {
                let mut counts = [(0usize, 0usize); BINS];
                for r in self.runs.iter().filter(|r| r.method == m) {
                    let bin = (((x(r) - range.0) / width).floor().max(0.0) as usize).min(BINS - 1);
                    counts[bin].0 += usize::from(r.cause.caught());
                    counts[bin].1 += 1;
                }
                let points = counts
                    .iter()
                    .enumerate()
                    .filter(|(_, (_, n))| *n > 0)
                    .map(|(i, (k, n))| {
                        (
                            range.0 + (i as f64 + 0.5) * width,
                            100.0 * *k as f64 / *n as f64,
                        )
                    })
                    .collect();
                Line {
                    points,
                    color,
                    width: 2,
                    label: Some(method_name(m).to_owned()),
                }
            })
            .collect();
        Panel {
            title: title.to_owned(),
            x_label,
            y_label: "caught [%]",
            bands: vec![],
            lines,
            markers: vec![],
        }
    }

    /// The distribution of F_max per method: run counts in 20 N bins.
    fn f_max_panel(&self) -> Panel {
        const WIDTH: f64 = 20.0;
        let top = self.runs.iter().map(|r| r.f_max).fold(0.0, f64::max);
        let bins = ((top / WIDTH).floor() as usize + 1).clamp(1, 100);
        let lines = self
            .methods
            .iter()
            .zip(COLORS.iter().cycle())
            .map(|(&m, &color)| {
                let mut counts = vec![0usize; bins];
                for r in self.runs.iter().filter(|r| r.method == m) {
                    let bin = ((r.f_max / WIDTH).floor().max(0.0) as usize).min(bins - 1);
                    counts[bin] += 1;
                }
                Line {
                    points: counts
                        .iter()
                        .enumerate()
                        .map(|(i, &n)| ((i as f64 + 0.5) * WIDTH, n as f64))
                        .collect(),
                    color,
                    width: 2,
                    label: Some(method_name(m).to_owned()),
                }
            })
            .collect();
        Panel {
            title: "F_max distribution per method (20 N bins)".to_owned(),
            x_label: "F_max [N]",
            y_label: "runs",
            bands: vec![],
            lines,
            markers: vec![],
        }
    }

    /// Writes the figures into `dir`; returns their paths.
    fn write_figures(&self, dir: &Path) -> Result<Vec<PathBuf>, SimError> {
        let rates = [
            self.rate_panel(
                "success rate vs drop height",
                "height [m]",
                (0.15, 0.45),
                &|r| r.condition.scenario.height,
            ),
            self.rate_panel(
                "success rate vs release offset radius",
                "offset radius [m]",
                (0.0, 0.03 * std::f64::consts::SQRT_2),
                &|r| {
                    r.condition
                        .scenario
                        .offset_x
                        .hypot(r.condition.scenario.offset_y)
                },
            ),
            self.rate_panel(
                "success rate vs ball mass",
                "ball mass [kg]",
                (0.3, 0.7),
                &|r| r.condition.scenario.ball_mass,
            ),
        ];
        let mut files = Vec::new();
        for (name, panels) in [
            ("success_rates.png", &rates[..]),
            ("f_max.png", &[self.f_max_panel()][..]),
        ] {
            let path = dir.join(name);
            plot::figure(&path, panels)
                .map_err(|e| SimError::Output(format!("{}: {}", path.display(), e.0)))?;
            files.push(path);
        }
        Ok(files)
    }
}

const COLORS: [plotters::style::RGBColor; 3] = [plot::BLUE, plot::ORANGE, plot::GREEN];

/// Writes `campaign.csv`, `summary.md`, the figures (`plots`) and the replay files (of the
/// failing runs, or of all with `keep_all`) into `dir`; returns the paths of the first three.
pub fn write(
    campaign: &Campaign,
    dir: &Path,
    keep_all: bool,
    plots: bool,
) -> Result<Vec<PathBuf>, SimError> {
    let io = |p: &Path, e: std::io::Error| SimError::Output(format!("{}: {e}", p.display()));
    let mut csv = String::with_capacity(400 * (campaign.runs.len() + 1));
    csv.push_str(CSV_HEADER);
    csv.push('\n');
    let replay_dir = dir.join("replay");
    for r in &campaign.runs {
        csv.push_str(&csv_row(r));
        csv.push('\n');
        if keep_all || !r.cause.caught() {
            replay::write(
                &replay_dir.join(format!("{}.json", r.id)),
                &r.scenario(),
                &format!("softcatch campaign --seed {}: {}", campaign.seed, r.id),
            )?;
        }
    }
    let csv_path = dir.join("campaign.csv");
    std::fs::write(&csv_path, csv).map_err(|e| io(&csv_path, e))?;
    let summary_path = dir.join("summary.md");
    std::fs::write(&summary_path, campaign.summary()).map_err(|e| io(&summary_path, e))?;
    let mut files = vec![csv_path, summary_path];
    if plots {
        files.extend(campaign.write_figures(dir)?);
    }
    Ok(files)
}
