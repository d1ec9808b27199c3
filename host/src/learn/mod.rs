//! The offline learning chain (DESIGN §2, §5–§6): demonstrations → arm stiffness per sample →
//! vech encoding → GMM/GMR for the post-catch trajectory (versus time since contact) and for the
//! stiffness (versus displacement since contact) → KMP tables → one model file.
//!
//! - [`demos`]: the demonstration CSV reader and the alignment at contact;
//! - [`motive`]: import of OptiTrack Motive marker exports plus EMG;
//! - [`gmm`]: EM (scikit-learn's loop) and dense GMR;
//! - [`kmp`]: the KMP precomputation through a via point at `s = 0`;
//! - [`model`]: the versioned JSON model file and its validated loading;
//! - [`plot`]: the `--plot` figures.

pub mod demos;
mod font;
pub mod gmm;
pub mod kmp;
pub mod model;
pub mod motive;
pub mod plot;

use std::path::Path;

use nalgebra::{DVector, Vector3};
use serde::{Deserialize, Serialize};
use softcatch_core::learn::stiffness::bimanual_stiffness;
use softcatch_core::learn::{StiffnessParams, encode_stiffness};
use softcatch_core::limits::RobotLimits;

use self::demos::{AlignedTrial, Recording, align, read_manifest, read_recording};
use self::gmm::{EmReport, EmSettings, Gmm};
use self::kmp::KmpSettings;
use self::model::{KmpFile, ModelFile, Provenance, StiffnessFile};

/// Settings of the whole chain; every field has a default.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LearnSettings {
    /// Which recordings to read, Hz (`trial_NN_<rate>hz.csv`).
    pub rate_hz: u32,
    /// Post-catch window learned, s after contact.
    pub window: f64,
    /// Downward hand speed that marks contact, m/s.
    pub contact_speed_threshold: f64,
    /// GMM components of the trajectory model.
    pub trajectory_components: usize,
    /// GMM components of the stiffness model.
    pub stiffness_components: usize,
    /// EM settings (both models).
    pub em: EmSettings,
    /// KMP settings.
    pub kmp: KmpSettings,
    /// Per-axis stiffness limit, N/m (paper: 750).
    pub stiffness_max: f64,
    /// Desired-speed limit of the KMP output, m/s (the Panda's Cartesian limit).
    pub velocity_limit: f64,
}

impl Default for LearnSettings {
    fn default() -> Self {
        Self {
            rate_hz: 250,
            window: 0.6,
            contact_speed_threshold: 0.5,
            trajectory_components: 6,
            stiffness_components: 4,
            em: EmSettings::default(),
            kmp: KmpSettings::default(),
            stiffness_max: 750.0,
            velocity_limit: RobotLimits::PANDA.cartesian.translational_velocity,
        }
    }
}

impl LearnSettings {
    /// Checks every field; the error names it.
    pub fn validate(&self) -> Result<(), LearnFailure> {
        let bad = |field: &str, why: &str| Err(LearnFailure(format!("`{field}` {why}")));
        let positive = |field: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                bad(field, "must be finite and > 0")
            }
        };
        if self.rate_hz == 0 {
            return bad("rate_hz", "must be > 0");
        }
        positive("window", self.window)?;
        positive("contact_speed_threshold", self.contact_speed_threshold)?;
        for (field, k) in [
            ("trajectory_components", self.trajectory_components),
            ("stiffness_components", self.stiffness_components),
        ] {
            if !(1..=softcatch_core::learn::GMR_CAPACITY).contains(&k) {
                return bad(field, "must lie in 1..=16 (the core's GMR capacity)");
            }
        }
        if self.em.max_iterations == 0 {
            return bad("em.max_iterations", "must be > 0");
        }
        positive("em.tolerance", self.em.tolerance)?;
        if !(self.em.regularisation >= 0.0 && self.em.regularisation.is_finite()) {
            return bad("em.regularisation", "must be finite and ≥ 0");
        }
        if !(2..=softcatch_core::learn::KMP_CAPACITY).contains(&self.kmp.points) {
            return bad("kmp.points", "must lie in 2..=64 (the core's KMP capacity)");
        }
        positive("kmp.kernel_width", self.kmp.kernel_width)?;
        positive("kmp.lambda_mean", self.kmp.lambda_mean)?;
        positive("kmp.lambda_covariance", self.kmp.lambda_covariance)?;
        positive("kmp.via_variance", self.kmp.via_variance)?;
        positive("stiffness_max", self.stiffness_max)?;
        positive("velocity_limit", self.velocity_limit)
    }
}

/// Why learning failed.
#[derive(Debug)]
pub struct LearnFailure(pub String);

impl std::fmt::Display for LearnFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for LearnFailure {}

fn fail(e: impl std::fmt::Display) -> LearnFailure {
    LearnFailure(e.to_string())
}

/// The selected recordings of a demonstration folder, with their trial numbers.
pub fn read_selected(dir: &Path, rate_hz: u32) -> Result<Vec<(usize, Recording)>, LearnFailure> {
    let manifest = read_manifest(&dir.join("trials.csv")).map_err(fail)?;
    let selected: Vec<usize> = manifest
        .iter()
        .filter(|t| t.selected)
        .map(|t| t.trial)
        .collect();
    if selected.is_empty() {
        return Err(fail(format!("{}: no trial is selected", dir.display())));
    }
    selected
        .into_iter()
        .map(|n| {
            let path = dir.join(format!("trial_{n:02}_{rate_hz}hz.csv"));
            read_recording(&path).map(|r| (n, r)).map_err(fail)
        })
        .collect()
}

/// The training sets of one trial.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainingRows {
    /// `[s, Δx, ẋ]` over the post-catch window.
    pub trajectory: Vec<DVector<f64>>,
    /// `[d, vech(L)]` from contact to the lowest point.
    pub stiffness: Vec<DVector<f64>>,
    /// Displacement at the lowest point, m.
    pub lowest: f64,
}

/// The training rows of one aligned trial.
pub fn training_rows(
    rec: &Recording,
    aligned: &AlignedTrial,
    window: f64,
    params: &StiffnessParams,
) -> Result<TrainingRows, LearnFailure> {
    let down = Vector3::new(0.0, 0.0, -1.0);
    let post: Vec<usize> = (aligned.first_after..rec.samples.len())
        .filter(|&i| rec.samples[i].time - aligned.contact_time <= window)
        .collect();
    let mut trajectory = Vec::with_capacity(post.len());
    let mut lowest = (0.0, aligned.first_after);
    for &i in &post {
        let s = &rec.samples[i];
        let dx = s.hands() - aligned.contact_position;
        let v = aligned.velocities[i];
        trajectory.push(DVector::from_vec(vec![
            s.time - aligned.contact_time,
            dx.x,
            dx.y,
            dx.z,
            v.x,
            v.y,
            v.z,
        ]));
        let d = dx.dot(&down);
        if d > lowest.0 {
            lowest = (d, i);
        }
    }
    let mut stiffness = Vec::new();
    for i in aligned.first_after..=lowest.1 {
        let s = &rec.samples[i];
        let k = bimanual_stiffness(&s.right, s.right_biceps, &s.left, s.left_biceps, params)
            .map_err(|e| fail(format!("{}: sample {i}: {e}", rec.path.display())))?;
        let v = encode_stiffness("stiffness", &k).map_err(fail)?;
        let d = (s.hands() - aligned.contact_position).dot(&down).max(0.0);
        let mut row = vec![d];
        row.extend(v.iter());
        stiffness.push(DVector::from_vec(row));
    }
    Ok(TrainingRows {
        trajectory,
        stiffness,
        lowest: lowest.0,
    })
}

/// Fewest samples per component: twice the number of free means plus one, so that each
/// initial bin's full covariance is estimated from more points than it has dimensions.
fn samples_per_component(dim: usize) -> usize {
    2 * (dim + 1)
}

/// EM with at most `components` components, fewer if the rows cannot support them (a 50 Hz
/// recording gives only ~5 samples per trial from contact to the lowest point). Returns the
/// fit and a note when the count was reduced.
fn fit(
    what: &str,
    rows: &[DVector<f64>],
    components: usize,
    em: &EmSettings,
) -> Result<(EmReport, Option<String>), LearnFailure> {
    let dim = rows.first().map_or(1, |r| r.len());
    let supported = (rows.len() / samples_per_component(dim)).max(1);
    let k = components.min(supported);
    let note = (k < components).then(|| {
        format!(
            "{what}: {} samples support only {k} of the {components} requested components",
            rows.len()
        )
    });
    let init = Gmm::from_input_bins(rows, k, em.regularisation).map_err(fail)?;
    Ok((Gmm::fit(rows, init, em).map_err(fail)?, note))
}

/// Runs the chain on a demonstration folder.
pub fn learn(dir: &Path, settings: &LearnSettings) -> Result<ModelFile, LearnFailure> {
    learn_with_data(dir, settings).map(|l| l.model)
}

/// The model and the training rows it was learned from (trial number, rows), for plotting.
#[derive(Debug, Clone)]
pub struct Learned {
    /// The model file.
    pub model: ModelFile,
    /// The training rows per selected trial.
    pub trials: Vec<(usize, TrainingRows)>,
    /// What the chain had to adapt (e.g. fewer components than requested).
    pub notes: Vec<String>,
}

/// Runs the chain and keeps the training rows.
pub fn learn_with_data(dir: &Path, settings: &LearnSettings) -> Result<Learned, LearnFailure> {
    settings.validate()?;
    let params = StiffnessParams::default();
    let trials = read_selected(dir, settings.rate_hz)?;
    let mut per_trial = Vec::with_capacity(trials.len());
    for (n, rec) in &trials {
        let aligned = align(rec, settings.contact_speed_threshold).map_err(fail)?;
        per_trial.push((*n, training_rows(rec, &aligned, settings.window, &params)?));
    }
    let trajectory: Vec<DVector<f64>> = per_trial
        .iter()
        .flat_map(|(_, r)| r.trajectory.iter().cloned())
        .collect();
    let stiffness: Vec<DVector<f64>> = per_trial
        .iter()
        .flat_map(|(_, r)| r.stiffness.iter().cloned())
        .collect();
    let lowest: Vec<f64> = per_trial.iter().map(|(_, r)| r.lowest).collect();
    let (traj, traj_note) = fit(
        "trajectory GMM",
        &trajectory,
        settings.trajectory_components,
        &settings.em,
    )?;
    let (stiff, stiff_note) = fit(
        "stiffness GMM",
        &stiffness,
        settings.stiffness_components,
        &settings.em,
    )?;
    let tables = kmp::precompute(&traj.gmm, settings.window, &settings.kmp).map_err(fail)?;
    let rows6 = |m: &nalgebra::Matrix6<f64>| -> Vec<Vec<f64>> {
        m.row_iter().map(|r| r.iter().copied().collect()).collect()
    };
    let model = ModelFile {
        format: model::FORMAT.into(),
        version: model::VERSION,
        provenance: Provenance {
            softcatch: env!("CARGO_PKG_VERSION").into(),
            trials: trials.iter().map(|(n, _)| *n).collect(),
            rate_hz: settings.rate_hz,
            frame: "demonstration frame: x forward from the subject, y left, z up; positions \
                    relative to the hands' midpoint at contact"
                .into(),
        },
        settings: *settings,
        trajectory: model::gmm_file(
            &traj.gmm,
            "time since contact, s",
            &["dx m", "dy m", "dz m", "vx m/s", "vy m/s", "vz m/s"],
            traj.iterations,
            traj.log_likelihood,
        ),
        stiffness: StiffnessFile {
            gmm: model::gmm_file(
                &stiff.gmm,
                "displacement along -z since contact, m",
                &["ln L00", "L10", "L20", "ln L11", "L21", "ln L22"],
                stiff.iterations,
                stiff.log_likelihood,
            ),
            displacement_max: lowest.iter().sum::<f64>() / lowest.len() as f64,
            stiffness_max: settings.stiffness_max,
        },
        kmp: KmpFile {
            kernel_width: settings.kmp.kernel_width,
            velocity_limit: settings.velocity_limit,
            inputs: tables.inputs.clone(),
            weight_offset: tables
                .weight_offset
                .iter()
                .map(|v| v.iter().copied().collect())
                .collect(),
            weight_gain: tables.weight_gain.iter().map(rows6).collect(),
            covariance: tables.covariance.iter().map(rows6).collect(),
        },
    };
    Ok(Learned {
        model,
        trials: per_trial,
        notes: traj_note.into_iter().chain(stiff_note).collect(),
    })
}
