//! The post-catch model file: the versioned, human-readable JSON that `softcatch learn` writes
//! and every consumer of the core reads (the `softcatch` host, the C ABI), and its validated
//! loading into the core's fixed-size structures. Setup-time code: it allocates.
//!
//! Loading checks, in order: the format tag and version, every list's length against the
//! dimensions it must have, then builds the core's fixed-size structures, whose constructors
//! check finiteness, SPD-ness and ranges. Every failure is a [`ModelError`] that names the field
//! by its path in the file, e.g. `trajectory.components[3].covariance`.

use serde::{Deserialize, Serialize};
use softcatch_core::learn::kmp::Matrix6;
use softcatch_core::learn::{
    GaussianComponent, Gmr, HumanVariableStiffness, Kmp, KmpTables, LearnError,
};

/// The format tag every model file carries.
pub const FORMAT: &str = "softcatch-post-catch-model";
/// The version this build writes and reads.
pub const VERSION: u32 = 1;

/// One GMM component over `[input; outputs]` (dimension 7).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ComponentFile {
    /// Mixture weight.
    pub weight: f64,
    /// Mean, `[input, outputs…]`.
    pub mean: Vec<f64>,
    /// Covariance, rows.
    pub covariance: Vec<Vec<f64>>,
}

/// A GMM as stored.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GmmFile {
    /// What the input is, with its unit.
    pub input: String,
    /// What the outputs are, with their units.
    pub outputs: Vec<String>,
    /// Components.
    pub components: Vec<ComponentFile>,
    /// EM iterations used (informational).
    pub iterations: usize,
    /// Mean log-likelihood per sample at convergence (informational).
    pub log_likelihood: f64,
}

/// The stiffness part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StiffnessFile {
    /// GMM over `[relative distance (m), vech(L)]`.
    pub gmm: GmmFile,
    /// Displacement at which the input saturates (the demonstrations' lowest point), m.
    pub displacement_max: f64,
    /// Per-axis maximum stiffness, N/m.
    pub stiffness_max: f64,
}

/// The KMP tables.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KmpFile {
    /// Kernel parameter `h`, 1/s².
    pub kernel_width: f64,
    /// Desired-speed limit, m/s.
    pub velocity_limit: f64,
    /// `s_i`, s.
    pub inputs: Vec<f64>,
    /// `α₀,i` (6 each).
    pub weight_offset: Vec<Vec<f64>>,
    /// `G_i` (6 × 6 each, rows).
    pub weight_gain: Vec<Vec<Vec<f64>>>,
    /// Posterior covariance at `s_i` (6 × 6 each, rows).
    pub covariance: Vec<Vec<Vec<f64>>>,
}

/// Where the model came from.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Provenance {
    /// The softcatch version that wrote the file.
    pub softcatch: String,
    /// Trials used.
    pub trials: Vec<usize>,
    /// Recording rate used, Hz.
    pub rate_hz: u32,
    /// Frame convention of positions.
    pub frame: String,
}

/// The whole model file. `S` is the learning settings it records: the learning chain's own type
/// where it writes and checks them, [`serde_json::Value`] (the default) for a reader that only
/// needs the model.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile<S = serde_json::Value> {
    /// Always [`FORMAT`].
    pub format: String,
    /// Always [`VERSION`] for this build.
    pub version: u32,
    /// Where it came from.
    pub provenance: Provenance,
    /// The settings it was learned with.
    pub settings: S,
    /// GMM over `[time since contact (s), Δx (m, 3), ẋ (m/s, 3)]`.
    pub trajectory: GmmFile,
    /// The human variable stiffness.
    pub stiffness: StiffnessFile,
    /// The KMP tables.
    pub kmp: KmpFile,
}

/// A model file that cannot be used, with the field's path.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelError {
    /// Path of the offending field in the file.
    pub field: String,
    /// What is wrong.
    pub message: String,
}

impl std::fmt::Display for ModelError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "model file: `{}`: {}", self.field, self.message)
    }
}

impl std::error::Error for ModelError {}

fn model_err(field: impl Into<String>, message: impl Into<String>) -> ModelError {
    ModelError {
        field: field.into(),
        message: message.into(),
    }
}

/// Maps a core error to the path of its field under `prefix`: `components.covariance` with
/// index 3 becomes `prefix.components[3].covariance`.
fn core_err(prefix: &str, e: LearnError) -> ModelError {
    let field = e.field();
    let field = field.strip_prefix("kmp.").unwrap_or(field);
    let path = match (e.index(), field.split_once('.')) {
        (Some(i), Some((list, rest))) => format!("{prefix}.{list}[{i}].{rest}"),
        (Some(i), None) => format!("{prefix}.{field}[{i}]"),
        (None, _) => format!("{prefix}.{field}"),
    };
    model_err(path, e.to_string())
}

/// The validated run-time model, in the core's fixed-size structures.
#[derive(Debug, Clone)]
pub struct PostCatchModel {
    /// The reference trajectory GMR (`[Δx; ẋ]` versus time since contact).
    pub trajectory: Box<Gmr<6>>,
    /// The HVS.
    pub stiffness: Box<HumanVariableStiffness>,
    /// The KMP through the catching point.
    pub kmp: Box<Kmp>,
}

fn check_len(field: &str, len: usize, expected: usize) -> Result<(), ModelError> {
    if len == expected {
        Ok(())
    } else {
        Err(model_err(
            field,
            format!("has {len} elements, expected {expected}"),
        ))
    }
}

impl GmmFile {
    /// The core GMR, every length checked first; errors name fields under `prefix`.
    pub fn build(&self, prefix: &str) -> Result<Gmr<6>, ModelError> {
        let mut comps = Vec::with_capacity(self.components.len());
        for (k, c) in self.components.iter().enumerate() {
            let p = format!("{prefix}.components[{k}]");
            check_len(&format!("{p}.mean"), c.mean.len(), 7)?;
            check_len(&format!("{p}.covariance"), c.covariance.len(), 7)?;
            for (r, row) in c.covariance.iter().enumerate() {
                check_len(&format!("{p}.covariance[{r}]"), row.len(), 7)?;
            }
            comps.push(GaussianComponent {
                weight: c.weight,
                input_mean: c.mean[0],
                input_variance: c.covariance[0][0],
                output_mean: nalgebra::SVector::from_fn(|i, _| c.mean[1 + i]),
                cross_covariance: nalgebra::SVector::from_fn(|i, _| c.covariance[1 + i][0]),
                output_covariance: nalgebra::SMatrix::from_fn(|i, j| c.covariance[1 + i][1 + j]),
            });
            // The core checks the Schur complement; the file's own symmetry is checked here.
            for i in 0..7 {
                if (c.covariance[i][0] - c.covariance[0][i]).abs()
                    > 1e-9 * c.covariance[i][0].abs().max(c.covariance[0][0].abs())
                {
                    return Err(model_err(format!("{p}.covariance"), "is not symmetric"));
                }
            }
        }
        Gmr::new(&comps).map_err(|e| {
            // The core splits each component into input and output parts; the file keeps
            // `mean` and `covariance` whole, so the error names those.
            let mut e = core_err(prefix, e);
            for (core, file) in [
                ("input_mean", "mean[0]"),
                ("output_mean", "mean"),
                ("input_variance", "covariance[0][0]"),
                ("cross_covariance", "covariance"),
                ("output_covariance", "covariance"),
            ] {
                if let Some(path) = e.field.strip_suffix(core) {
                    e.field = format!("{path}{file}");
                }
            }
            e
        })
    }
}

fn matrix6(field: &str, rows: &[Vec<f64>]) -> Result<Matrix6, ModelError> {
    check_len(field, rows.len(), 6)?;
    for (r, row) in rows.iter().enumerate() {
        check_len(&format!("{field}[{r}]"), row.len(), 6)?;
    }
    Ok(Matrix6::from_fn(|i, j| rows[i][j]))
}

impl<S: serde::de::DeserializeOwned> ModelFile<S> {
    /// Parses JSON; syntax and type errors name the line and column.
    pub fn from_json(text: &str) -> Result<Self, ModelError> {
        let value: serde_json::Value =
            serde_json::from_str(text).map_err(|e| model_err("<file>", e.to_string()))?;
        match value.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            _ => return Err(model_err("format", format!("must be \"{FORMAT}\""))),
        }
        match value.get("version").and_then(|v| v.as_u64()) {
            Some(v) if v == u64::from(VERSION) => {}
            Some(v) => {
                return Err(model_err(
                    "version",
                    format!("is {v}; this build reads version {VERSION}"),
                ));
            }
            None => return Err(model_err("version", "missing or not an integer")),
        }
        // From the text, not the parsed value: a type error then names its line and column
        // (serde_json names no key for it), a missing key is named by serde.
        serde_json::from_str(text).map_err(|e| model_err("<file>", e.to_string()))
    }

    /// Reads and validates a model file.
    pub fn load(path: &std::path::Path) -> Result<(Self, PostCatchModel), ModelError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| model_err("<file>", format!("{}: {e}", path.display())))?;
        let file = Self::from_json(&text)?;
        let model = file.build()?;
        Ok((file, model))
    }

    /// Validates everything and builds the core structures.
    pub fn build(&self) -> Result<PostCatchModel, ModelError> {
        let trajectory = Box::new(self.trajectory.build("trajectory")?);
        let stiffness_gmr = self.stiffness.gmm.build("stiffness.gmm")?;
        let stiffness = Box::new(
            HumanVariableStiffness::new(
                stiffness_gmr,
                self.stiffness.displacement_max,
                self.stiffness.stiffness_max,
            )
            .map_err(|e| core_err("stiffness", e))?,
        );
        let k = &self.kmp;
        let n = k.inputs.len();
        // One entry per input: a mismatch may be in either list, so both are named.
        for (field, len) in [
            ("kmp.weight_offset", k.weight_offset.len()),
            ("kmp.weight_gain", k.weight_gain.len()),
            ("kmp.covariance", k.covariance.len()),
        ] {
            if len != n {
                return Err(model_err(
                    field,
                    format!("has {len} elements, expected {n} (one per `kmp.inputs`)"),
                ));
            }
        }
        let mut offset = Vec::with_capacity(n);
        let mut gain = Vec::with_capacity(n);
        let mut cov = Vec::with_capacity(n);
        for i in 0..n {
            let o = &k.weight_offset[i];
            check_len(&format!("kmp.weight_offset[{i}]"), o.len(), 6)?;
            offset.push(nalgebra::Vector6::from_fn(|d, _| o[d]));
            gain.push(matrix6(
                &format!("kmp.weight_gain[{i}]"),
                &k.weight_gain[i],
            )?);
            cov.push(matrix6(&format!("kmp.covariance[{i}]"), &k.covariance[i])?);
        }
        let kmp = Box::new(
            Kmp::new(&KmpTables {
                kernel_width: k.kernel_width,
                inputs: &k.inputs,
                weight_offset: &offset,
                weight_gain: &gain,
                covariance: &cov,
                velocity_limit: k.velocity_limit,
            })
            .map_err(|e| core_err("kmp", e))?,
        );
        Ok(PostCatchModel {
            trajectory,
            stiffness,
            kmp,
        })
    }
}

impl<S: Serialize> ModelFile<S> {
    /// Pretty JSON.
    pub fn to_json(&self) -> String {
        serde_json::to_string_pretty(self).unwrap_or_default() + "\n"
    }
}
