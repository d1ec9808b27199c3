//! The controller configuration file (TOML) of `softcatch sim` and the robot bridge.
//!
//! Every key is optional; a missing key takes the default of
//! [`softcatch_core::catcher::CatcherConfig::default`] (documented there field by field).
//! Unknown keys are refused with their name, so a typo never silently falls back to a default.
//! After parsing, the whole configuration goes through
//! [`CatcherConfig::validate`], whose error names the first bad field.
//!
//! ```toml
//! [catcher]
//! pre_catch_stiffness = 750.0     # N/m
//! rotational_stiffness = 80.0     # Nm/rad
//! joint_speed_fraction = 0.5
//! kmp_lateral = false
//!
//! [planner]
//! dt = 0.004                      # s, a whole number of controller periods
//! velocity_max = 1.0              # m/s
//!
//! [controller]
//! damping = "double-diagonalisation"   # or "element-wise" (the paper's)
//! damping_ratio = 0.707
//!
//! [contact]
//! threshold = 3.0                 # N
//! ```

use std::fmt;
use std::path::Path;

use serde::Deserialize;
use softcatch_core::catcher::{CatcherConfig, CatcherError};
use softcatch_core::control::DampingDesign;

/// Errors of reading a configuration file; each names the file and what is wrong.
#[derive(Debug)]
pub enum ConfigError {
    /// The file could not be read.
    Read {
        /// The file.
        path: String,
        /// Why.
        source: std::io::Error,
    },
    /// The file is not valid TOML for this schema (unknown key, wrong type, …).
    Parse {
        /// The file.
        path: String,
        /// The parser's message (names the key and line).
        message: String,
    },
    /// A value is out of range.
    Invalid {
        /// The file.
        path: String,
        /// The catcher's validation error (names the field).
        source: CatcherError,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "cannot read config file {path}: {source}"),
            Self::Parse { path, message } => write!(f, "config file {path}: {message}"),
            Self::Invalid { path, source } => write!(f, "config file {path}: {source}"),
        }
    }
}

impl std::error::Error for ConfigError {}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct File {
    #[serde(default)]
    catcher: CatcherSection,
    #[serde(default)]
    planner: PlannerSection,
    #[serde(default)]
    controller: ControllerSection,
    #[serde(default)]
    contact: ContactSection,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CatcherSection {
    pre_catch_stiffness: Option<f64>,
    rotational_stiffness: Option<f64>,
    fault_stiffness: Option<f64>,
    wrench_max_age: Option<f64>,
    max_tick_gap: Option<f64>,
    object_max_age: Option<f64>,
    joint_speed_fraction: Option<f64>,
    hold_speed: Option<f64>,
    hold_time: Option<f64>,
    kmp_lateral: Option<bool>,
    max_downward_acceleration: Option<f64>,
    rate_recovery: Option<f64>,
    impact_duration: Option<f64>,
    object_mass: Option<f64>,
    restitution: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlannerSection {
    dt: Option<f64>,
    velocity_max: Option<f64>,
    acceleration_max: Option<f64>,
    angular_velocity_max: Option<f64>,
    angular_acceleration_max: Option<f64>,
    workspace_min: Option<[f64; 3]>,
    workspace_max: Option<[f64; 3]>,
    floor_height: Option<f64>,
    object_radius: Option<f64>,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "kebab-case")]
enum Damping {
    ElementWise,
    DoubleDiagonalisation,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ControllerSection {
    damping: Option<Damping>,
    damping_ratio: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ContactSection {
    threshold: Option<f64>,
}

fn set<T: Copy>(target: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *target = v;
    }
}

/// Parses a configuration from TOML text on top of `base`; `origin` names the source in errors.
pub fn parse(text: &str, origin: &str, base: CatcherConfig) -> Result<CatcherConfig, ConfigError> {
    let file: File = toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })?;
    let mut c = base;
    let k = &file.catcher;
    set(&mut c.pre_catch_stiffness, k.pre_catch_stiffness);
    set(&mut c.rotational_stiffness, k.rotational_stiffness);
    set(&mut c.fault_stiffness, k.fault_stiffness);
    set(&mut c.wrench_max_age, k.wrench_max_age);
    set(&mut c.max_tick_gap, k.max_tick_gap);
    set(&mut c.object_max_age, k.object_max_age);
    set(&mut c.joint_speed_fraction, k.joint_speed_fraction);
    set(&mut c.hold_speed, k.hold_speed);
    set(&mut c.hold_time, k.hold_time);
    set(&mut c.kmp_lateral, k.kmp_lateral);
    set(
        &mut c.max_downward_acceleration,
        k.max_downward_acceleration,
    );
    set(&mut c.rate_recovery, k.rate_recovery);
    set(&mut c.impact_duration, k.impact_duration);
    set(&mut c.object.object_mass, k.object_mass);
    set(&mut c.object.restitution, k.restitution);
    let p = &file.planner;
    set(&mut c.planner.dt, p.dt);
    set(&mut c.planner.velocity_max, p.velocity_max);
    set(&mut c.planner.acceleration_max, p.acceleration_max);
    set(&mut c.planner.angular_velocity_max, p.angular_velocity_max);
    set(
        &mut c.planner.angular_acceleration_max,
        p.angular_acceleration_max,
    );
    set(&mut c.planner.workspace_min, p.workspace_min);
    set(&mut c.planner.workspace_max, p.workspace_max);
    set(&mut c.planner.floor_height, p.floor_height);
    set(&mut c.planner.object_radius, p.object_radius);
    if let Some(d) = file.controller.damping {
        c.controller.damping = match d {
            Damping::ElementWise => DampingDesign::ElementWise,
            Damping::DoubleDiagonalisation => DampingDesign::DoubleDiagonalisation,
        };
    }
    set(
        &mut c.controller.damping_ratio,
        file.controller.damping_ratio,
    );
    set(&mut c.contact.threshold, file.contact.threshold);
    c.validate().map_err(|source| ConfigError::Invalid {
        path: origin.to_owned(),
        source,
    })?;
    Ok(c)
}

/// Reads a configuration file on top of `base`.
pub fn load(path: &Path, base: CatcherConfig) -> Result<CatcherConfig, ConfigError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: shown.clone(),
        source,
    })?;
    parse(&text, &shown, base)
}
