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
//! rotational_stiffness = 110.0    # Nm/rad
//! joint_speed_fraction = 0.75     # of the joint velocity limits, impact jump included
//! impact_rebound = 0.5             # of the impact jump also kept free on its other side
//! post_catch_speed_fraction = 0.65 # of the joint velocity limits after contact
//! kmp_lateral = false
//! expected_release = [0.45, 0.0, 0.8175] # m, in O: plan the catch before the release
//! warm_up = true                 # plan a made-up catch on Idle ticks to keep the code warm
//!
//! [planner]
//! dt = 0.001                      # s, a whole number of controller periods (0.004: 4 ms)
//! velocity_max = 1.7              # m/s, a cap on the bounds the joint limits give
//! work_budget = 4                 # a plan's solves together, in iteration equivalents (at least 4)
//!
//! [controller]
//! damping = "double-diagonalisation"   # or "element-wise" (the paper's)
//! damping_ratio = 0.707
//!
//! [contact]
//! threshold = 3.0                 # N
//!
//! [level]                         # after contact: level the plate, keep the object centred
//! enabled = true
//! frequency = 2.5                 # rad/s, the centring loop
//! max_tilt = 0.05                 # rad
//!
//! [impact]                        # the impact forecast (softcatch_core::shock)
//! contact_stiffness = 3.9e5       # N/m^n: the object's Hunt–Crossley law on the plate
//! contact_exponent = 1.5          #   (without them: a half-sine of catcher.impact_duration)
//! rigid_joints = false            # true: the forecast's joints are rigid
//! joint_stiffness = [1.5e4, 1.5e4, 1.5e4, 1.5e4, 5e3, 5e3, 5e3]   # Nm/rad
//! joint_damping = [42.4, 42.4, 42.4, 42.4, 14.1, 14.1, 14.1]      # Nm·s/rad
//! motor_inertia = [0.3, 0.3, 0.3, 0.3, 0.1, 0.1, 0.1]             # kg·m², reflected
//! torque_gain = 3.0               # the robot's joint torque loop
//! motor_damping_ratio = 0.7
//! ```
//!
//! `softcatch sim` tells the forecast the fixture's ball and joints; these keys are for a real
//! robot, where both are assumptions until a recorded impact calibrates them.

use std::fmt;
use std::path::Path;

use serde::Deserialize;
use softcatch_core::catcher::{CatcherConfig, CatcherError};
use softcatch_core::control::DampingDesign;
use softcatch_core::plan::PlanError;
use softcatch_core::qp::SetupError;
use softcatch_core::shock::{ContactLaw, JointElasticity};

use crate::thresholds::DesignDrop;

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
    /// A value of the `[robot]` section is out of range.
    Robot {
        /// The file.
        path: String,
        /// What is wrong, naming the key.
        message: String,
    },
}

impl fmt::Display for ConfigError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Read { path, source } => write!(f, "cannot read config file {path}: {source}"),
            Self::Parse { path, message } => write!(f, "config file {path}: {message}"),
            Self::Invalid { path, source } => match planner_key(source).or(impact_key(source)) {
                Some(key) => write!(f, "config file {path}: {source} (key `{key}`)"),
                None => write!(f, "config file {path}: {source}"),
            },
            Self::Robot { path, message } => write!(f, "config file {path}: {message}"),
        }
    }
}

impl std::error::Error for ConfigError {}

/// The `[impact]` key behind an error of the forecast's contact law or joints, which the core
/// names by its own fields (`contact_law.exponent`, `joint_elasticity.stiffness`).
fn impact_key(e: &CatcherError) -> Option<&'static str> {
    let CatcherError::Invalid(i) = e else {
        return None;
    };
    Some(match i.field() {
        "contact_law.stiffness" => "impact.contact_stiffness",
        "contact_law.exponent" => "impact.contact_exponent",
        "joint_elasticity.stiffness" => "impact.joint_stiffness",
        "joint_elasticity.damping" => "impact.joint_damping",
        "joint_elasticity.motor_inertia" => "impact.motor_inertia",
        "joint_elasticity.torque_gain" => "impact.torque_gain",
        "joint_elasticity.motor_damping_ratio" => "impact.motor_damping_ratio",
        _ => return None,
    })
}

/// The file's key behind a planner axis error: the core names the axis's own fields
/// (`axis rx: limits.velocity_max`), the file sets them through shared keys
/// (`angular_velocity_max`).
fn planner_key(e: &CatcherError) -> Option<&'static str> {
    let CatcherError::Planner(PlanError::Axis { axis, error }) = e else {
        return None;
    };
    let field = match error {
        SetupError::Invalid(i) => i.field(),
        SetupError::EmptyBounds { field } => field,
        SetupError::NonConvex { .. } => "gamma",
        _ => return None,
    };
    let rotation = axis.starts_with('r');
    Some(match (field.rsplit('.').next()?, rotation, *axis == "z") {
        ("velocity_max", false, _) => "planner.velocity_max",
        ("velocity_max", true, _) => "planner.angular_velocity_max",
        ("acceleration_max", false, _) => "planner.acceleration_max",
        ("acceleration_max", true, _) => "planner.angular_acceleration_max",
        ("position_min" | "position_max", false, _) => "planner.workspace_min/workspace_max",
        ("alpha", false, true) => "planner.vertical_alpha",
        ("beta", false, true) => "planner.vertical_beta",
        ("gamma", false, true) if matches!(error, SetupError::NonConvex { .. }) => {
            "planner.vertical_gamma/vertical_beta"
        }
        ("gamma", false, true) => "planner.vertical_gamma",
        _ => return None,
    })
}

/// `Some([f64; N])` from a TOML array of exactly `N` numbers: serde's fixed-size arrays take
/// the first `N` elements of a longer one and ignore the rest.
fn exact<'de, D: serde::Deserializer<'de>, const N: usize>(
    d: D,
) -> Result<Option<[f64; N]>, D::Error> {
    let Some(v) = Option::<Vec<f64>>::deserialize(d)? else {
        return Ok(None);
    };
    let n = v.len();
    v.try_into().map(Some).map_err(|_| {
        serde::de::Error::invalid_length(n, &format!("an array of {N} numbers").as_str())
    })
}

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
    #[serde(default)]
    level: LevelSection,
    #[serde(default)]
    impact: ImpactSection,
    #[serde(default)]
    robot: RobotSection,
    #[serde(default)]
    ball: BallSection,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct ImpactSection {
    contact_stiffness: Option<f64>,
    contact_exponent: Option<f64>,
    rigid_joints: Option<bool>,
    #[serde(default, deserialize_with = "exact")]
    joint_stiffness: Option<[f64; 7]>,
    #[serde(default, deserialize_with = "exact")]
    joint_damping: Option<[f64; 7]>,
    #[serde(default, deserialize_with = "exact")]
    motor_inertia: Option<[f64; 7]>,
    torque_gain: Option<f64>,
    motor_damping_ratio: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct BallSection {
    preset: Option<String>,
    mass: Option<f64>,
    radius: Option<f64>,
    restitution: Option<f64>,
    contact_stiffness: Option<f64>,
}

/// The `[ball]` section: the simulated fixture's ball for `softcatch sim` (its `--ball` and
/// ball flags override it; `experiment` and `sweep` take theirs from the command line). Every
/// key optional.
///
/// ```toml
/// [ball]
/// preset = "soft"              # "rubber" (default) or "soft" (softcatch_fixtures::ball)
/// mass = 0.5                   # kg  (default: the preset's)
/// radius = 0.0475              # m
/// restitution = 0.2
/// contact_stiffness = 3.9e4    # N/m^n
/// ```
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct BallConfig {
    /// The preset, if the file names one.
    pub preset: Option<softcatch_fixtures::ball::BallPreset>,
    /// Mass, kg.
    pub mass: Option<f64>,
    /// Radius, m.
    pub radius: Option<f64>,
    /// Coefficient of restitution.
    pub restitution: Option<f64>,
    /// Hunt–Crossley stiffness, N/m^n.
    pub contact_stiffness: Option<f64>,
}

/// The whole file's schema, every section checked; `origin` names the source in errors.
fn parse_file(text: &str, origin: &str) -> Result<File, ConfigError> {
    toml::from_str(text).map_err(|e| ConfigError::Parse {
        path: origin.to_owned(),
        message: e.to_string().trim_end().to_owned(),
    })
}

/// A configuration file's text and its name for errors.
fn read(path: &Path) -> Result<(String, String), ConfigError> {
    let shown = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Read {
        path: shown.clone(),
        source,
    })?;
    Ok((text, shown))
}

/// Parses the `[ball]` section of a configuration (the rest is checked too).
pub fn parse_ball(text: &str, origin: &str) -> Result<BallConfig, ConfigError> {
    let file = parse_file(text, origin)?;
    let b = &file.ball;
    let preset = match &b.preset {
        None => None,
        Some(name) => Some(
            softcatch_fixtures::ball::BallPreset::from_name(name).ok_or_else(|| {
                ConfigError::Parse {
                    path: origin.to_owned(),
                    message: format!("ball.preset: unknown preset `{name}` (rubber or soft)"),
                }
            })?,
        ),
    };
    let ball = BallConfig {
        preset,
        mass: b.mass,
        radius: b.radius,
        restitution: b.restitution,
        contact_stiffness: b.contact_stiffness,
    };
    ball.validate().map_err(|message| ConfigError::Parse {
        path: origin.to_owned(),
        message,
    })?;
    Ok(ball)
}

impl BallConfig {
    /// The values the file sets, on top of its preset (or the default one), as the fixture
    /// checks them; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        let preset = self.preset.unwrap_or_default();
        let ball = softcatch_fixtures::ball::BallParams {
            mass: self.mass.unwrap_or(preset.ball().mass),
            radius: self.radius.unwrap_or(preset.ball().radius),
            ..preset.ball()
        };
        let contact = softcatch_fixtures::ball::ContactParams {
            stiffness: self.contact_stiffness.unwrap_or(preset.contact().stiffness),
            restitution: self.restitution.unwrap_or(preset.contact().restitution),
            ..preset.contact()
        };
        let key = |field: &str| match field {
            "ball.mass" => "ball.mass",
            "ball.radius" => "ball.radius",
            "contact.stiffness" => "ball.contact_stiffness",
            "contact.restitution" => "ball.restitution",
            _ => "ball.preset",
        };
        ball.validate()
            .and_then(|()| contact.validate())
            .map_err(|e| format!("{}: {e}", key(e.field())))
    }
}

/// Reads the `[ball]` section of a configuration file ([`parse_ball`]).
pub fn load_ball(path: &Path) -> Result<BallConfig, ConfigError> {
    let (text, shown) = read(path)?;
    parse_ball(&text, &shown)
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
    joint_acceleration_fraction: Option<f64>,
    impact_rebound: Option<f64>,
    lateral_speed: Option<f64>,
    lateral_acceleration: Option<f64>,
    angular_speed: Option<f64>,
    angular_acceleration: Option<f64>,
    follow_null_space: Option<bool>,
    post_catch_speed_fraction: Option<f64>,
    hold_speed: Option<f64>,
    hold_time: Option<f64>,
    kmp_lateral: Option<bool>,
    max_downward_acceleration: Option<f64>,
    rate_recovery: Option<f64>,
    expected_release: Option<[f64; 3]>,
    warm_up: Option<bool>,
    impact_duration: Option<f64>,
    object_mass: Option<f64>,
    restitution: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct PlannerSection {
    dt: Option<f64>,
    vertical_alpha: Option<f64>,
    vertical_beta: Option<f64>,
    vertical_gamma: Option<f64>,
    horizontal_alpha: Option<f64>,
    horizontal_beta: Option<f64>,
    velocity_max: Option<f64>,
    acceleration_max: Option<f64>,
    angular_velocity_max: Option<f64>,
    angular_acceleration_max: Option<f64>,
    #[serde(default, deserialize_with = "exact")]
    workspace_min: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact")]
    workspace_max: Option<[f64; 3]>,
    floor_height: Option<f64>,
    object_radius: Option<f64>,
    work_budget: Option<u32>,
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
    plate_mass: Option<f64>,
    #[serde(default, deserialize_with = "exact")]
    plate_com: Option<[f64; 3]>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct LevelSection {
    enabled: Option<bool>,
    frequency: Option<f64>,
    damping_ratio: Option<f64>,
    observer_frequency: Option<f64>,
    max_tilt: Option<f64>,
    max_tilt_rate: Option<f64>,
    integral_rate: Option<f64>,
    rolling_factor: Option<f64>,
    sensor_offset: Option<[f64; 3]>,
    min_load_fraction: Option<f64>,
}

fn set<T: Copy>(target: &mut T, value: Option<T>) {
    if let Some(v) = value {
        *target = v;
    }
}

/// Parses a configuration from TOML text on top of `base`; `origin` names the source in errors.
pub fn parse(text: &str, origin: &str, base: CatcherConfig) -> Result<CatcherConfig, ConfigError> {
    let file = parse_file(text, origin)?;
    let mut c = base;
    let k = &file.catcher;
    set(&mut c.pre_catch_stiffness, k.pre_catch_stiffness);
    set(&mut c.rotational_stiffness, k.rotational_stiffness);
    set(&mut c.fault_stiffness, k.fault_stiffness);
    set(&mut c.wrench_max_age, k.wrench_max_age);
    set(&mut c.max_tick_gap, k.max_tick_gap);
    set(&mut c.object_max_age, k.object_max_age);
    let b = &mut c.plan_bounds;
    set(&mut b.joint_speed_fraction, k.joint_speed_fraction);
    set(
        &mut b.joint_acceleration_fraction,
        k.joint_acceleration_fraction,
    );
    set(&mut b.impact_rebound, k.impact_rebound);
    set(&mut b.lateral_speed, k.lateral_speed);
    set(&mut b.lateral_acceleration, k.lateral_acceleration);
    set(&mut b.angular_speed, k.angular_speed);
    set(&mut b.angular_acceleration, k.angular_acceleration);
    set(&mut c.follow_null_space, k.follow_null_space);
    set(
        &mut c.post_catch_speed_fraction,
        k.post_catch_speed_fraction,
    );
    set(&mut c.hold_speed, k.hold_speed);
    set(&mut c.hold_time, k.hold_time);
    set(&mut c.kmp_lateral, k.kmp_lateral);
    set(
        &mut c.max_downward_acceleration,
        k.max_downward_acceleration,
    );
    set(&mut c.rate_recovery, k.rate_recovery);
    if let Some(p) = k.expected_release {
        c.expected_release = Some(p);
    }
    set(&mut c.warm_up, k.warm_up);
    set(&mut c.impact_duration, k.impact_duration);
    set(&mut c.object.object_mass, k.object_mass);
    set(&mut c.object.restitution, k.restitution);
    let i = &file.impact;
    match (i.contact_stiffness, i.contact_exponent) {
        (None, None) => {}
        (stiffness, exponent) => {
            let law = c.impact_contact.get_or_insert(ContactLaw {
                stiffness: f64::NAN,
                exponent: 1.5,
            });
            set(&mut law.stiffness, stiffness);
            set(&mut law.exponent, exponent);
        }
    }
    let joint_keys = i.joint_stiffness.is_some()
        || i.joint_damping.is_some()
        || i.motor_inertia.is_some()
        || i.torque_gain.is_some()
        || i.motor_damping_ratio.is_some();
    if i.rigid_joints == Some(true) {
        c.joint_elasticity = None;
    } else if joint_keys || i.rigid_joints == Some(false) {
        let j = c
            .joint_elasticity
            .get_or_insert_with(JointElasticity::default);
        set(&mut j.stiffness, i.joint_stiffness);
        set(&mut j.damping, i.joint_damping);
        set(&mut j.motor_inertia, i.motor_inertia);
        set(&mut j.torque_gain, i.torque_gain);
        set(&mut j.motor_damping_ratio, i.motor_damping_ratio);
    }
    let l = &file.level;
    set(&mut c.level.enabled, l.enabled);
    set(&mut c.level.frequency, l.frequency);
    set(&mut c.level.damping_ratio, l.damping_ratio);
    set(&mut c.level.observer_frequency, l.observer_frequency);
    set(&mut c.level.max_tilt, l.max_tilt);
    set(&mut c.level.max_tilt_rate, l.max_tilt_rate);
    set(&mut c.level.integral_rate, l.integral_rate);
    set(&mut c.level.rolling_factor, l.rolling_factor);
    if let Some(o) = l.sensor_offset {
        c.level.sensor_offset = o.into();
    }
    set(&mut c.level.min_load_fraction, l.min_load_fraction);
    let p = &file.planner;
    set(&mut c.planner.dt, p.dt);
    set(&mut c.planner.weights_vertical.alpha, p.vertical_alpha);
    set(&mut c.planner.weights_vertical.beta, p.vertical_beta);
    set(&mut c.planner.weights_vertical.gamma, p.vertical_gamma);
    set(&mut c.planner.weights_horizontal.alpha, p.horizontal_alpha);
    set(&mut c.planner.weights_horizontal.beta, p.horizontal_beta);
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
    set(&mut c.planner.work_budget, p.work_budget);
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
    set(&mut c.contact.plate_mass, file.contact.plate_mass);
    if let Some(com) = file.contact.plate_com {
        c.contact.plate_com = com.into();
    }
    c.validate().map_err(|source| ConfigError::Invalid {
        path: origin.to_owned(),
        source,
    })?;
    Ok(c)
}

/// Reads a configuration file on top of `base`.
pub fn load(path: &Path, base: CatcherConfig) -> Result<CatcherConfig, ConfigError> {
    let (text, shown) = read(path)?;
    parse(&text, &shown, base)
}

/// The `[robot]` section: what `softcatch run` needs beyond the controller — the start pose,
/// the tool and the robot's collision thresholds. Every key optional; the defaults are the
/// built-in fixture's tool and the connected arm's catching pose (`softcatch pose`,
/// [`softcatch_fixtures::plant::catch_pose`]).
///
/// ```toml
/// [robot]
/// start_q = [1.094, 0.973, -1.108, -1.696, -2.176, 1.119, 2.101]   # rad (default: the arm's catching pose)
/// start_speed = 0.2            # fraction of the joint velocity/acceleration/jerk limits
/// start_tolerance = 0.01       # rad: largest |q - start_q| accepted before catching
/// ee_translation = [0.0, 0.0, 0.038]   # flange -> plate top centre, m, flange axes
/// ee_rpy = [0.0, 0.0, 0.0]             # rad, roll-pitch-yaw of the EE axes in the flange
/// load_mass = 0.47             # kg: everything mounted on the flange (sensor, adapters, plate)
/// load_com = [0.0, 0.0, 0.029] # m, flange frame
/// load_inertia = [..9 values, column-major, kg m^2, about the centre of mass..]
/// set_load = true              # tell the robot about the load (its gravity compensation)
/// fault_timeout = 5.0          # s in the core's safe hold before the motion is finished
/// cutoff_frequency = 1000.0    # Hz, the robot's torque low-pass (1000 = off)
///
/// [robot.collision]            # Robot::set_collision_behavior, same for both phases
/// from_forecast = true         # upper thresholds from the impact forecast (crate::thresholds)
/// design_drop_height = 0.45    # m: the largest drop they are set for
/// design_offset = 0.03         # m: its largest offset from the plate centre, per axis
/// margin = 1.25                # factor on the forecast peaks
/// lower_torque = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0]   # Nm: contact flags only
/// upper_torque = [200.0, 200.0, 200.0, 200.0, 80.0, 80.0, 80.0]  # Nm: reflex above
/// lower_force = [20.0, 20.0, 20.0, 25.0, 25.0, 25.0]            # N, Nm
/// upper_force = [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]      # N, Nm
/// ```
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RobotConfig {
    /// Joint configuration the arm moves to before catching, rad; `None`: the connected arm's
    /// catching pose ([`softcatch_fixtures::plant::catch_pose`]).
    pub start_q: Option<[f64; 7]>,
    /// Speed of that move as a fraction of the robot's joint velocity, acceleration and jerk
    /// limits, in (0, 0.5].
    pub start_speed: f64,
    /// Largest joint deviation from `start_q` accepted when the catching loop starts, rad.
    pub start_tolerance: f64,
    /// The EE frame (the plate's top centre) in the flange frame, libfranka's column-major
    /// `F_T_EE`.
    pub ee_in_flange: [f64; 16],
    /// Mass of everything mounted on the flange, kg.
    pub load_mass: f64,
    /// Its centre of mass in the flange frame, m.
    pub load_com: [f64; 3],
    /// Its inertia about the centre of mass, column-major, kg·m².
    pub load_inertia: [f64; 9],
    /// Whether `softcatch run` tells the robot about the load (`Robot::set_load`).
    pub set_load: bool,
    /// Seconds in the core's safe hold after which the motion is finished, s.
    pub fault_timeout: f64,
    /// Cut-off frequency of the robot-side torque low-pass, Hz (1000 disables it).
    pub cutoff_frequency: f64,
    /// The robot's collision thresholds.
    pub collision: CollisionConfig,
}

/// Collision thresholds of `Robot::set_collision_behavior` (the same for the acceleration and
/// the constant-velocity phase). Between lower and upper a contact is only flagged in the
/// robot state; above upper the robot stops with a reflex.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CollisionConfig {
    /// Joint torque contact thresholds, Nm.
    pub lower_torque: [f64; 7],
    /// Joint torque reflex thresholds, Nm.
    pub upper_torque: [f64; 7],
    /// Cartesian force/torque contact thresholds, N and Nm.
    pub lower_force: [f64; 6],
    /// Cartesian force/torque reflex thresholds, N and Nm.
    pub upper_force: [f64; 6],
    /// Set the reflex thresholds from the impact forecast of this design drop once the arm is
    /// at its catching pose ([`crate::thresholds`]), raising `upper_torque`/`upper_force` where
    /// the design drop's impact needs more — when the configuration gives the object's contact
    /// law (`[impact] contact_stiffness`, `contact_exponent`); without it the forecast's assumed
    /// pulse over-predicts and the configured thresholds stay. Default: [`DesignDrop::default`] (0.45 m, 3 cm, ×1.25);
    /// `from_forecast = false` keeps the configured ones.
    pub from_forecast: Option<DesignDrop>,
}

impl CollisionConfig {
    /// Thresholds for catching. Lower: libfranka's example defaults (they only set the contact
    /// flags). Upper: the built-in fixture's [`softcatch_fixtures::safety::CollisionThresholds::catching`]
    /// — the default ball dropped 0.27 m onto a stiffly held plate peaks near 330 N at the
    /// plate and 110 Nm at joint 3 in the fixture's estimate of a few-millisecond impact, so
    /// a catch does not trip them while a sustained push into an obstacle still does. Check
    /// them on hardware with light drops first (README, "On a real robot").
    pub fn catching() -> Self {
        let upper = softcatch_fixtures::safety::CollisionThresholds::catching();
        Self {
            lower_torque: [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0],
            upper_torque: upper.joint_torque,
            lower_force: [20.0, 20.0, 20.0, 25.0, 25.0, 25.0],
            upper_force: upper.cartesian,
            from_forecast: Some(DesignDrop::default()),
        }
    }
}

impl Default for RobotConfig {
    /// The fixture's catching pose and tool ([`softcatch_fixtures::plant::CATCH_POSE`],
    /// [`softcatch_fixtures::tool::ToolParams::default`]).
    fn default() -> Self {
        let tool = softcatch_fixtures::tool::ToolParams::default();
        let load = tool.load();
        let ee = tool.ee_in_flange().to_homogeneous();
        let mut ee_in_flange = [0.0; 16];
        ee_in_flange.copy_from_slice(ee.as_slice());
        let mut load_inertia = [0.0; 9];
        load_inertia.copy_from_slice(load.inertia.as_slice());
        Self {
            start_q: None,
            start_speed: 0.2,
            start_tolerance: 0.01,
            ee_in_flange,
            load_mass: load.mass,
            load_com: load.com.into(),
            load_inertia,
            set_load: true,
            fault_timeout: 5.0,
            cutoff_frequency: 1000.0,
            collision: CollisionConfig::catching(),
        }
    }
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RobotSection {
    #[serde(default, deserialize_with = "exact")]
    start_q: Option<[f64; 7]>,
    start_speed: Option<f64>,
    start_tolerance: Option<f64>,
    #[serde(default, deserialize_with = "exact")]
    ee_translation: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact")]
    ee_rpy: Option<[f64; 3]>,
    load_mass: Option<f64>,
    #[serde(default, deserialize_with = "exact")]
    load_com: Option<[f64; 3]>,
    #[serde(default, deserialize_with = "exact")]
    load_inertia: Option<[f64; 9]>,
    set_load: Option<bool>,
    fault_timeout: Option<f64>,
    cutoff_frequency: Option<f64>,
    #[serde(default)]
    collision: CollisionSection,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct CollisionSection {
    #[serde(default, deserialize_with = "exact")]
    lower_torque: Option<[f64; 7]>,
    #[serde(default, deserialize_with = "exact")]
    upper_torque: Option<[f64; 7]>,
    #[serde(default, deserialize_with = "exact")]
    lower_force: Option<[f64; 6]>,
    #[serde(default, deserialize_with = "exact")]
    upper_force: Option<[f64; 6]>,
    from_forecast: Option<bool>,
    design_drop_height: Option<f64>,
    design_offset: Option<f64>,
    margin: Option<f64>,
}

/// Parses the `[robot]` section of a configuration (the rest is checked too: the same file
/// feeds [`parse`]). Missing keys take [`RobotConfig::default`].
pub fn parse_robot(text: &str, origin: &str) -> Result<RobotConfig, ConfigError> {
    let file = parse_file(text, origin)?;
    let r = &file.robot;
    let mut c = RobotConfig::default();
    if r.start_q.is_some() {
        c.start_q = r.start_q;
    }
    set(&mut c.start_speed, r.start_speed);
    set(&mut c.start_tolerance, r.start_tolerance);
    set(&mut c.load_mass, r.load_mass);
    set(&mut c.load_com, r.load_com);
    set(&mut c.load_inertia, r.load_inertia);
    set(&mut c.set_load, r.set_load);
    set(&mut c.fault_timeout, r.fault_timeout);
    set(&mut c.cutoff_frequency, r.cutoff_frequency);
    if r.ee_translation.is_some() || r.ee_rpy.is_some() {
        let t = r.ee_translation.unwrap_or([0.0; 3]);
        let [roll, pitch, yaw] = r.ee_rpy.unwrap_or([0.0; 3]);
        let iso = nalgebra::Isometry3::from_parts(
            nalgebra::Translation3::new(t[0], t[1], t[2]),
            nalgebra::UnitQuaternion::from_euler_angles(roll, pitch, yaw),
        );
        c.ee_in_flange
            .copy_from_slice(iso.to_homogeneous().as_slice());
    }
    let k = &r.collision;
    set(&mut c.collision.lower_torque, k.lower_torque);
    set(&mut c.collision.upper_torque, k.upper_torque);
    set(&mut c.collision.lower_force, k.lower_force);
    set(&mut c.collision.upper_force, k.upper_force);
    if k.from_forecast == Some(false) {
        c.collision.from_forecast = None;
    } else if let Some(d) = &mut c.collision.from_forecast {
        set(&mut d.height, k.design_drop_height);
        set(&mut d.offset, k.design_offset);
        set(&mut d.margin, k.margin);
    }
    c.validate().map_err(|message| ConfigError::Robot {
        path: origin.to_owned(),
        message,
    })?;
    Ok(c)
}

/// Reads the `[robot]` section of a configuration file ([`parse_robot`]).
pub fn load_robot(path: &Path) -> Result<RobotConfig, ConfigError> {
    let (text, shown) = read(path)?;
    parse_robot(&text, &shown)
}

impl RobotConfig {
    /// Every value finite and in range; the error names the key.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |key: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(format!("robot.{key} must be finite"))
            }
        };
        let start_q = self
            .start_q
            .unwrap_or(softcatch_fixtures::plant::CATCH_POSE);
        finite("start_q", &start_q)?;
        finite("ee_translation/ee_rpy", &self.ee_in_flange)?;
        finite("load_com", &self.load_com)?;
        finite("load_inertia", &self.load_inertia)?;
        let limits = softcatch_core::limits::RobotLimits::FR3;
        let panda = softcatch_core::limits::RobotLimits::PANDA;
        for (j, &q) in start_q.iter().enumerate() {
            // The start pose has to be reachable on either arm with a margin.
            let lo = limits.joint.q_min[j].max(panda.joint.q_min[j]);
            let hi = limits.joint.q_max[j].min(panda.joint.q_max[j]);
            if !(lo + 0.05..=hi - 0.05).contains(&q) {
                return Err(format!(
                    "robot.start_q[{j}] = {q} rad is within 0.05 rad of a joint limit or beyond it \
                     (Panda and FR3 joint {}: [{lo:.4}, {hi:.4}] rad)",
                    j + 1
                ));
            }
        }
        if !(self.start_speed > 0.0 && self.start_speed <= 0.5) {
            return Err(format!(
                "robot.start_speed must be in (0, 0.5], got {}",
                self.start_speed
            ));
        }
        if !(self.start_tolerance > 0.0 && self.start_tolerance <= 0.1) {
            return Err(format!(
                "robot.start_tolerance must be in (0, 0.1] rad, got {}",
                self.start_tolerance
            ));
        }
        if !(self.load_mass >= 0.0 && self.load_mass <= 3.0) {
            return Err(format!(
                "robot.load_mass must be in [0, 3] kg (the arm's payload), got {}",
                self.load_mass
            ));
        }
        if !(self.fault_timeout > 0.0 && self.fault_timeout.is_finite()) {
            return Err(format!(
                "robot.fault_timeout must be positive, got {}",
                self.fault_timeout
            ));
        }
        if !(self.cutoff_frequency > 0.0 && self.cutoff_frequency <= 1000.0) {
            return Err(format!(
                "robot.cutoff_frequency must be in (0, 1000] Hz, got {}",
                self.cutoff_frequency
            ));
        }
        let k = &self.collision;
        let sets: [(&str, &[f64], &[f64]); 2] = [
            ("torque", &k.lower_torque, &k.upper_torque),
            ("force", &k.lower_force, &k.upper_force),
        ];
        for (kind, lowers, uppers) in sets {
            for (i, (&lower, &upper)) in lowers.iter().zip(uppers).enumerate() {
                if !(lower.is_finite() && upper.is_finite() && lower > 0.0 && lower <= upper) {
                    return Err(format!(
                        "robot.collision: lower_{kind}[{i}] = {lower} and upper_{kind}[{i}] = \
                         {upper} must be finite with 0 < lower <= upper"
                    ));
                }
            }
        }
        if let Some(d) = &k.from_forecast {
            d.validate().map_err(|e| format!("robot.collision: {e}"))?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_forecast_thresholds_are_on_by_default_and_configurable() {
        let d = parse_robot("", "t.toml").unwrap();
        assert_eq!(d.collision.from_forecast, Some(DesignDrop::default()));
        let text =
            "[robot.collision]\ndesign_drop_height = 0.3\ndesign_offset = 0.01\nmargin = 1.5\n";
        let c = parse_robot(text, "t.toml").unwrap();
        assert_eq!(
            c.collision.from_forecast,
            Some(DesignDrop {
                height: 0.3,
                offset: 0.01,
                margin: 1.5
            })
        );
        let off = parse_robot("[robot.collision]\nfrom_forecast = false\n", "t.toml").unwrap();
        assert_eq!(off.collision.from_forecast, None);
    }

    #[test]
    fn the_planners_work_budget_is_read_and_checked() {
        let base = CatcherConfig::default();
        let c = parse("[planner]\nwork_budget = 12\n", "t.toml", base).unwrap();
        assert_eq!(c.planner.work_budget, 12);
        assert_eq!(
            parse("", "t.toml", base).unwrap().planner.work_budget,
            base.planner.work_budget
        );
        // Below the smallest budget (two polish rounds), negative, and not a whole number.
        for bad in ["work_budget = 3", "work_budget = -1", "work_budget = 12.5"] {
            let e = parse(&format!("[planner]\n{bad}\n"), "t.toml", base)
                .unwrap_err()
                .to_string();
            assert!(e.contains("work_budget"), "{bad}: {e}");
        }
    }

    #[test]
    fn the_expected_release_point_is_read_and_checked() {
        let base = CatcherConfig::default();
        assert_eq!(parse("", "t.toml", base).unwrap().expected_release, None);
        let c = parse(
            "[catcher]\nexpected_release = [0.45, 0.0, 0.8175]\n",
            "t.toml",
            base,
        )
        .unwrap();
        assert_eq!(c.expected_release, Some([0.45, 0.0, 0.8175]));
        let e = parse(
            "[catcher]\nexpected_release = [0.45, 0.0]\n",
            "t.toml",
            base,
        )
        .unwrap_err()
        .to_string();
        assert!(e.contains("expected_release"), "{e}");
    }

    #[test]
    fn warming_up_is_on_unless_turned_off_and_must_be_a_bool() {
        let base = CatcherConfig::default();
        assert!(parse("", "t.toml", base).unwrap().warm_up);
        let c = parse("[catcher]\nwarm_up = false\n", "t.toml", base).unwrap();
        assert!(!c.warm_up);
        let e = parse("[catcher]\nwarm_up = 1\n", "t.toml", base)
            .unwrap_err()
            .to_string();
        assert!(e.contains("warm_up"), "{e}");
    }

    #[test]
    fn the_impact_section_sets_the_forecasts_contact_and_joints() {
        let base = CatcherConfig::default();
        let text = "[impact]\ncontact_stiffness = 4e4\ncontact_exponent = 1.5\ntorque_gain = 2.0\n";
        let c = parse(text, "t.toml", base).unwrap();
        assert_eq!(
            c.impact_contact,
            Some(ContactLaw {
                stiffness: 4e4,
                exponent: 1.5
            })
        );
        assert_eq!(c.joint_elasticity.map(|j| j.torque_gain), Some(2.0));
        let rigid = parse("[impact]\nrigid_joints = true\n", "t.toml", base).unwrap();
        assert_eq!(rigid.joint_elasticity, None);
        // Untouched without the section.
        assert_eq!(parse("", "t.toml", base).unwrap(), base);
        for (text, key) in [
            (
                "[impact]\ncontact_exponent = 1.5\n",
                "contact_law.stiffness",
            ),
            (
                "[impact]\ncontact_stiffness = 4e4\ncontact_exponent = 5\n",
                "contact_law.exponent",
            ),
            (
                "[impact]\njoint_stiffness = [1.0, 2.0]\n",
                "joint_stiffness",
            ),
            (
                "[impact]\nmotor_inertia = [0.3, 0.3, 0.3, -0.3, 0.1, 0.1, 0.1]\n",
                "motor_inertia",
            ),
        ] {
            let e = parse(text, "t.toml", base).unwrap_err().to_string();
            assert!(e.contains(key), "{text}: {e}");
        }
    }
}
