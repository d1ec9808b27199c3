//! One simulated catch on the fixture: the core's [`Catcher`] in closed loop with the simulated
//! Panda ([`softcatch_fixtures::Plant`]), the per-tick log, the paper's metrics and figures.
//!
//! The object information is the paper's release trigger: the ball is let go at rest from a
//! known position at t = 0 (the trigger and the robot start together, paper §IV). Each tick
//! the host hands the core the known free fall from that release
//! ([`ObjectObservation::released`]), re-stamped at the tick so that it is never stale — the
//! trigger's information does not age. Until contact is declared only; the core ignores it
//! afterwards.
//!
//! The controller is told the object it catches (mass and radius, as in the paper's setup):
//! the scenario's ball overrides the configuration's `object_mass`, `restitution` and
//! `object_radius`. The contact detector is given the fixture's plate (mass and centre of
//! mass), as a user would enter their own plate's.
//!
//! What a run reports — the outcome in words, the table, the JSON — is [`report`]'s, shared
//! with `sim --ipc`.
//!
//! A scenario may carry [`Disturbances`]: what differs between the world and what the
//! controller is told or sees (model mismatch, friction, sensor drift and latency, a late or
//! misplaced release trigger, lost object frames). Their default is none, and a scenario
//! without them runs exactly as before. `softcatch campaign` draws them; [`replay`] writes and
//! reads a scenario so that one run can be repeated alone.

pub mod replay;
pub mod report;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};
use softcatch_core::Wrench;
use softcatch_core::catcher::{
    Catcher, CatcherConfig, CatcherError, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_core::contact::ContactConfig;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::limits::{CollisionThresholds, RobotLimits, RobotModel};
use softcatch_core::shock::ContactLaw;
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::joints::JointModel;
use softcatch_fixtures::metrics::{self, Metrics, MetricsConfig, Sample};
use softcatch_fixtures::panda::ModelScale;
use softcatch_fixtures::plant::{JointFriction, catch_pose};
use softcatch_fixtures::sensor::NetFtFilter;
use softcatch_fixtures::{Observation, Plant, PlantConfig, RunStatus};

pub use self::report::{
    ControllerReport, IpcFigures, Outcome, PlantEnd, PlantReport, Report, outcome,
};
use crate::learn::plot::{self, Line, Panel};
use crate::thresholds::{self, DesignDrop, ForecastThresholds};

/// The shipped post-catch model (learned from the committed demonstrations).
pub const SHIPPED_MODEL: &str = include_str!("../../fixtures/models/post_catch.json");

/// What to simulate. Every field has a default: the paper's 27 cm drop of its 0.5 kg ball,
/// the rubber ball of the catalogue, elastic joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Catching method.
    pub method: Method,
    /// The arm: its inertials, limits and catching pose (plant and controller). Default
    /// Panda.
    pub robot: RobotModel,
    /// Drop height: ball's lowest point above the plate, m. Default 0.27 (paper).
    pub height: f64,
    /// The ball preset: its contact law's exponent and friction, its inertia; the four fields
    /// below start at its values ([`Scenario::with_ball`]) and may be changed one by one.
    pub ball: BallPreset,
    /// Ball mass, kg. Default 0.5 (paper).
    pub ball_mass: f64,
    /// Ball radius, m. Default 0.0475 (paper).
    pub ball_radius: f64,
    /// Ball–plate coefficient of restitution. Default: the preset's.
    pub restitution: f64,
    /// Ball–plate Hunt–Crossley stiffness, N/m^n. Default: the preset's.
    pub contact_stiffness: f64,
    /// The plant's joints. Default: elastic ([`softcatch_fixtures::joints`]).
    pub joints: JointModel,
    /// The Net F/T box's low-pass filter setting. Default: none.
    pub ft_filter: NetFtFilter,
    /// Release point relative to the plate centre, x, m. Default 0.
    pub offset_x: f64,
    /// Release point relative to the plate centre, y, m. Default 0.
    pub offset_y: f64,
    /// F/T sensor force noise (standard deviation per axis), N. Default: the fixture's.
    pub noise: f64,
    /// Seed of the sensor noise.
    pub seed: u64,
    /// Simulated time, s. Default 2.
    pub duration: f64,
    /// What differs between the world and what the controller is told or sees. Default none.
    pub disturbances: Disturbances,
}

/// Joint friction of the plant at `friction = 1` ([`Disturbances::friction`]): smoothed
/// Coulomb only, per joint about half the amplitude φ₁ of the sigmoid friction Gaz et al.
/// (RA-L 2019) identified on a Panda (φ₁ ≈ 0.3–1.3 Nm, so ±0.15–0.65 Nm at speed), rounded;
/// smoothing velocity 0.1 rad/s, of the order of their 1/φ₂. No viscous term: theirs has none.
pub const NOMINAL_FRICTION: JointFriction = JointFriction {
    viscous: [0.0; 7],
    coulomb: [0.3, 0.4, 0.3, 0.6, 0.4, 0.15, 0.3],
    smoothing_velocity: 0.1,
};

/// What differs between the world and what the controller is told or sees, as realised
/// values (a campaign draws them; a replay file stores them). [`Default`] is none of them: a
/// scenario with the default runs exactly as one without.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Disturbances {
    /// The plate mass the controller is told, as a multiple of the plant's. Default 1.
    #[serde(with = "replay::exact")]
    pub plate_mass_told: f64,
    /// The plant's link and tool masses as a multiple of the robot's model. Default 1.
    #[serde(with = "replay::exact")]
    pub plant_mass_scale: f64,
    /// The plant's link and tool inertias as a multiple of the robot's model. Default 1.
    #[serde(with = "replay::exact")]
    pub plant_inertia_scale: f64,
    /// Joint friction as a multiple of [`NOMINAL_FRICTION`]; 0 (default): frictionless, the
    /// fixture's default.
    #[serde(with = "replay::exact")]
    pub friction: f64,
    /// Drift of the F/T force offset after the tare, sensor frame, N/s. Default 0.
    #[serde(with = "replay::exact::triple")]
    pub ft_bias_drift: [f64; 3],
    /// The F/T sample reaches the controller this many ticks late, with its own stamp.
    /// Default 0.
    pub ft_latency_ticks: u32,
    /// The release trigger's time minus the true release time (t = 0), s. Default 0.
    #[serde(with = "replay::exact")]
    pub release_time_error: f64,
    /// The release trigger's position minus the true release point, m. Default 0.
    #[serde(with = "replay::exact::triple")]
    pub release_position_error: [f64; 3],
    /// Probability that a PreCatch tick gets no object information (a lost camera frame),
    /// decided per tick from the scenario's seed. Default 0.
    #[serde(with = "replay::exact")]
    pub object_dropout: f64,
}

impl Default for Disturbances {
    fn default() -> Self {
        Self {
            plate_mass_told: 1.0,
            plant_mass_scale: 1.0,
            plant_inertia_scale: 1.0,
            friction: 0.0,
            ft_bias_drift: [0.0; 3],
            ft_latency_ticks: 0,
            release_time_error: 0.0,
            release_position_error: [0.0; 3],
            object_dropout: 0.0,
        }
    }
}

impl Disturbances {
    /// Checks the ranges; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        check("plate_mass_told", self.plate_mass_told, 0.1, 10.0)?;
        check("plant_mass_scale", self.plant_mass_scale, 0.1, 10.0)?;
        check("plant_inertia_scale", self.plant_inertia_scale, 0.1, 10.0)?;
        check("friction", self.friction, 0.0, 100.0)?;
        for d in self.ft_bias_drift {
            check("ft_bias_drift", d, -100.0, 100.0)?;
        }
        check(
            "ft_latency_ticks",
            f64::from(self.ft_latency_ticks),
            0.0,
            f64::from(FT_LATENCY_MAX_TICKS),
        )?;
        check("release_time_error", self.release_time_error, -1.0, 1.0)?;
        for e in self.release_position_error {
            check("release_position_error", e, -0.5, 0.5)?;
        }
        check("object_dropout", self.object_dropout, 0.0, 1.0)?;
        Ok(())
    }

    /// Whether tick `tick` of a PreCatch with seed `seed` loses its object information.
    fn object_lost(&self, seed: u64, tick: u64) -> bool {
        self.object_dropout > 0.0
            && unit(splitmix64(seed ^ 0x0b5e_55ed_d60f_u64.wrapping_add(tick)))
                < self.object_dropout
    }
}

/// Largest F/T latency a scenario may ask for, ticks.
pub const FT_LATENCY_MAX_TICKS: u32 = 16;

/// SplitMix64 (Steele, Lea and Flood, OOPSLA 2014): a counter-based mix, so the value for any
/// counter is known without drawing the ones before it.
pub fn splitmix64(x: u64) -> u64 {
    let mut z = x.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// The top 53 bits of `x` as a uniform number in [0, 1).
pub fn unit(x: u64) -> f64 {
    (x >> 11) as f64 / (1u64 << 53) as f64
}

impl Default for Scenario {
    fn default() -> Self {
        let p = PlantConfig::default();
        Self {
            method: Method::VmVic,
            robot: RobotModel::Panda,
            height: 0.27,
            ball: BallPreset::Rubber,
            ball_mass: p.ball.mass,
            ball_radius: p.ball.radius,
            restitution: p.contact.restitution,
            contact_stiffness: p.contact.stiffness,
            joints: p.joints,
            ft_filter: p.sensor.filter,
            offset_x: 0.0,
            offset_y: 0.0,
            noise: p.sensor.force_noise,
            seed: 0,
            duration: 2.0,
            disturbances: Disturbances::default(),
        }
    }
}

/// Errors of a simulated run; each names what is wrong.
#[derive(Debug)]
pub enum SimError {
    /// A scenario value is out of range.
    Scenario(String),
    /// The catcher refused its configuration or model.
    Catcher(CatcherError),
    /// The model file could not be read or built.
    Model(String),
    /// Writing an output failed.
    Output(String),
    /// The drop was refused before its release: its impact forecast trips a reflex.
    Refused(String),
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Scenario(m) => write!(f, "invalid scenario: {m}"),
            Self::Catcher(e) => write!(f, "{e}"),
            Self::Model(m) => write!(f, "model: {m}"),
            Self::Output(m) => write!(f, "output: {m}"),
            Self::Refused(m) => write!(f, "refused before release: {m}"),
        }
    }
}

impl std::error::Error for SimError {}

/// The learned post-catch model as the core needs it.
pub type Model = (Kmp, HumanVariableStiffness);

/// Loads a model file, or the shipped model for `None`.
pub fn load_model(path: Option<&Path>) -> Result<Model, SimError> {
    let (_, m) = match path {
        Some(p) => crate::learn::model::ModelFile::load(p)
            .map_err(|e| SimError::Model(format!("{}: {e}", p.display())))?,
        None => {
            let file = crate::learn::model::ModelFile::from_json(SHIPPED_MODEL)
                .map_err(|e| SimError::Model(format!("shipped model: {e}")))?;
            let built = file
                .build()
                .map_err(|e| SimError::Model(format!("shipped model: {e}")))?;
            (file, built)
        }
    };
    Ok((*m.kmp, *m.stiffness))
}

/// One logged tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Row {
    /// Robot time, s.
    pub time: f64,
    /// Catcher phase after the tick.
    pub phase: Phase,
    /// Measured EE position, m.
    pub ee_position: Vector3<f64>,
    /// Measured EE linear velocity, m/s.
    pub ee_velocity: Vector3<f64>,
    /// Desired EE position, m.
    pub desired_position: Vector3<f64>,
    /// Desired EE linear velocity, m/s.
    pub desired_velocity: Vector3<f64>,
    /// Translational stiffness diagonal, N/m.
    pub stiffness: Vector3<f64>,
    /// F/T force as the controller got it (sensor frame; late and drifted under disturbances), N.
    pub force: Vector3<f64>,
    /// F/T torque as the controller got it (sensor frame), Nm.
    pub torque: Vector3<f64>,
    /// Commanded torque (gravity excluded), Nm.
    pub tau: [f64; 7],
    /// Measured joint torque τ_J, Nm.
    pub tau_j: [f64; 7],
    /// Ball centre, m (ground truth).
    pub ball_position: Vector3<f64>,
    /// Ball velocity, m/s (ground truth).
    pub ball_velocity: Vector3<f64>,
    /// Ball–plate contact (ground truth).
    pub in_contact: bool,
}

/// What a simulated catch produced.
#[derive(Debug, Clone)]
pub struct SimRun {
    /// The scenario.
    pub scenario: Scenario,
    /// Per-tick log.
    pub rows: Vec<Row>,
    /// The paper's metrics and companions.
    pub metrics: Metrics,
    /// The plant's final status.
    pub run_status: RunStatus,
    /// The fixture's half of the report: the metrics and where the ball ended.
    pub plant: PlantReport,
    /// What the catcher did: final phase, fault, plan, contact and hold times.
    pub controller: ControllerReport,
    /// The ball's speed relative to the plate at the end, m/s (ground truth).
    pub end_slip_speed: f64,
    /// How the ball last left the plate, if it did.
    pub departure: Option<Departure>,
    /// Wall time of the simulation loop, s.
    pub wall_time: f64,
    /// The collision thresholds the fixture's robot was given, from the impact forecast.
    pub collision: ForecastThresholds,
}

fn check(name: &str, v: f64, lo: f64, hi: f64) -> Result<(), SimError> {
    if v.is_finite() && (lo..=hi).contains(&v) {
        Ok(())
    } else {
        Err(SimError::Scenario(format!(
            "`{name}` = {v} is outside [{lo}, {hi}]"
        )))
    }
}

impl Scenario {
    /// This scenario with the ball `preset`: its mass, radius, restitution and stiffness.
    pub fn with_ball(mut self, preset: BallPreset) -> Self {
        let (ball, contact) = (preset.ball(), preset.contact());
        self.ball = preset;
        self.ball_mass = ball.mass;
        self.ball_radius = ball.radius;
        self.restitution = contact.restitution;
        self.contact_stiffness = contact.stiffness;
        self
    }

    /// Checks the ranges; the error names the field.
    pub fn validate(&self) -> Result<(), SimError> {
        check("height", self.height, 0.01, 2.0)?;
        check("ball-mass", self.ball_mass, 0.01, 5.0)?;
        check("ball-radius", self.ball_radius, 0.005, 0.2)?;
        check("restitution", self.restitution, 0.0, 1.0)?;
        check("contact-stiffness", self.contact_stiffness, 1e3, 1e10)?;
        check("offset-x", self.offset_x, -0.5, 0.5)?;
        check("offset-y", self.offset_y, -0.5, 0.5)?;
        check("noise", self.noise, 0.0, 100.0)?;
        check("duration", self.duration, 0.1, 60.0)?;
        check("joint-stiffness", self.joint_stiffness_scale(), 0.01, 100.0)?;
        self.disturbances.validate()
    }

    /// The elastic joints' largest stiffness as a multiple of the default (1 for rigid ones).
    pub fn joint_stiffness_scale(&self) -> f64 {
        match self.joints {
            JointModel::Rigid => 1.0,
            JointModel::Elastic(e) => {
                let d = softcatch_fixtures::joints::ElasticJoints::default();
                e.stiffness
                    .iter()
                    .zip(&d.stiffness)
                    .map(|(k, k0)| k / k0)
                    .fold(f64::NEG_INFINITY, f64::max)
            }
        }
    }

    /// The fixture for this scenario.
    pub fn plant_config(&self) -> Result<PlantConfig, SimError> {
        self.validate()?;
        let mut p = PlantConfig {
            seed: self.seed,
            limits: *RobotLimits::for_model(self.robot),
            q0: catch_pose(self.robot).into(),
            ..PlantConfig::default()
        };
        p.ball = self.ball.ball();
        p.contact = self.ball.contact();
        p.ball.mass = self.ball_mass;
        p.ball.radius = self.ball_radius;
        p.contact.restitution = self.restitution;
        p.contact.stiffness = self.contact_stiffness;
        p.joints = self.joints;
        p.sensor.filter = self.ft_filter;
        // Stiffer joints ring faster: the physics step shrinks with √K, 10 kHz at the default.
        p.substeps = (10.0 * self.joint_stiffness_scale().max(1.0).sqrt()).ceil() as u32;
        p.sensor.force_noise = self.noise;
        let d = &self.disturbances;
        p.plant_scale = ModelScale {
            mass: d.plant_mass_scale,
            inertia: d.plant_inertia_scale,
        };
        if d.friction > 0.0 {
            p.friction = JointFriction {
                coulomb: NOMINAL_FRICTION.coulomb.map(|c| c * d.friction),
                ..NOMINAL_FRICTION
            };
        }
        let model = softcatch_fixtures::panda::ArmModel::for_model(
            self.robot,
            &p.tool.load(),
            &p.tool.ee_in_flange(),
        );
        let plate = model.kinematics(&p.q0).ee.translation.vector;
        p.ball0.position =
            plate + Vector3::new(self.offset_x, self.offset_y, self.height + self.ball_radius);
        p.validate()
            .map_err(|e| SimError::Scenario(format!("fixture: {e}")))?;
        Ok(p)
    }

    /// `config` with what the controller is told about this scenario's object and plate.
    pub fn catcher_config(&self, config: &CatcherConfig, plant: &PlantConfig) -> CatcherConfig {
        let mut c = *config;
        c.method = self.method;
        c.controller.limits = plant.limits;
        c.object.object_mass = self.ball_mass;
        c.object.restitution = self.restitution;
        c.planner.object_radius = self.ball_radius;
        let plate = plant.tool.contact_config();
        c.contact = ContactConfig {
            plate_mass: plate.plate_mass * self.disturbances.plate_mass_told,
            plate_com: plate.plate_com,
            ..config.contact
        };
        c.level.sensor_offset = plant.tool.sensor_in_ee();
        // The forecast knows the ball's contact law and the joints, as it knows the mass.
        c.impact_contact = Some(ContactLaw {
            stiffness: plant.contact.stiffness,
            exponent: plant.contact.exponent,
        });
        c.joint_elasticity = match plant.joints {
            JointModel::Rigid => None,
            JointModel::Elastic(e) => Some(e),
        };
        c
    }
}

/// The catcher for `scenario` on `plant`: `config` told about the object and plate
/// ([`Scenario::catcher_config`]); the model is dropped for `FpIc`, which needs none.
pub fn build_catcher(
    scenario: &Scenario,
    config: &CatcherConfig,
    plant: &PlantConfig,
    model: Option<Model>,
) -> Result<Box<Catcher>, SimError> {
    let config = scenario.catcher_config(config, plant);
    let model = if scenario.method == Method::FpIc {
        None
    } else {
        model
    };
    Ok(Box::new(
        Catcher::new(config, model).map_err(SimError::Catcher)?,
    ))
}

/// The robot's collision thresholds for `scenario` from `catcher`'s impact forecast at the
/// catching pose, as `softcatch run` sets them (the default [`DesignDrop`], raising the fixed
/// [`CollisionThresholds::catching`] where its impact needs more): written into `plant` and
/// told to `catcher` (Idle). A drop whose own forecast trips them is refused before its
/// release.
pub fn forecast_setup(
    scenario: &Scenario,
    catcher: &mut Catcher,
    plant: &mut PlantConfig,
) -> Result<ForecastThresholds, SimError> {
    let at_pose = Plant::new(*plant)
        .map_err(|e| SimError::Scenario(format!("fixture: {e}")))?
        .observation()
        .robot;
    let collision = thresholds::from_forecast(
        catcher,
        &at_pose,
        &DesignDrop::default(),
        &CollisionThresholds::catching(),
    )
    .map_err(SimError::Scenario)?;
    plant.collision = collision.thresholds;
    if !catcher.set_collision_thresholds(collision.thresholds) {
        return Err(SimError::Scenario(
            "the catcher took no thresholds (not idle)".into(),
        ));
    }
    if let Some(trip) = thresholds::check_drop(
        catcher,
        &at_pose,
        scenario.height,
        (scenario.offset_x, scenario.offset_y),
    ) {
        return Err(SimError::Refused(format!(
            "the forecast of this drop trips the robot's reflex ({}); {collision}",
            thresholds::describe(&trip)
        )));
    }
    Ok(collision)
}

/// Runs one catch with its per-tick log. `model` may be `None` for `FpIc`.
pub fn simulate(
    scenario: &Scenario,
    config: &CatcherConfig,
    model: Option<Model>,
) -> Result<SimRun, SimError> {
    simulate_with(scenario, config, model, true)
}

/// The F/T samples of the last ticks, so that one can reach the controller late.
#[derive(Debug, Clone, Copy)]
struct WrenchDelay {
    /// Samples and their stamps, a ring indexed by tick.
    ring: [(Wrench, f64); FT_LATENCY_MAX_TICKS as usize + 1],
    latency: usize,
    tick: usize,
}

impl WrenchDelay {
    fn new(latency: u32, first: &Observation) -> Self {
        Self {
            ring: [(first.wrench, first.robot.time); FT_LATENCY_MAX_TICKS as usize + 1],
            latency: latency as usize,
            tick: 0,
        }
    }

    /// Stores this tick's sample and returns the one `latency` ticks old (the oldest there is
    /// at the start).
    fn push(&mut self, obs: &Observation) -> (Wrench, f64) {
        let n = self.ring.len();
        self.ring[self.tick % n] = (obs.wrench, obs.robot.time);
        let old = self.tick.saturating_sub(self.latency);
        self.tick += 1;
        self.ring[old % n]
    }
}

/// Runs one catch; `log`: keep the per-tick log ([`SimRun::rows`], empty otherwise — a
/// campaign needs only the metrics and the ending).
pub fn simulate_with(
    scenario: &Scenario,
    config: &CatcherConfig,
    model: Option<Model>,
    log: bool,
) -> Result<SimRun, SimError> {
    let mut plant_config = scenario.plant_config()?;
    let mut catcher = build_catcher(scenario, config, &plant_config, model)?;
    let collision = forecast_setup(scenario, &mut catcher, &mut plant_config)?;
    let mut plant =
        Plant::new(plant_config).map_err(|e| SimError::Scenario(format!("fixture: {e}")))?;
    let d = scenario.disturbances;
    let trigger = ObjectObservation::released(
        plant_config.ball0.position + Vector3::from(d.release_position_error),
        d.release_time_error,
    )
    .map_err(|e| SimError::Scenario(format!("release: {e}")))?;
    let ticks = (scenario.duration / softcatch_core::limits::CONTROL_PERIOD).round() as usize;
    let mut rows = Vec::with_capacity(if log { ticks } else { 0 });
    let mut samples = Vec::with_capacity(ticks + 1);
    let mut out = TickOutput::default();
    let mut controller = ControllerReport::default();
    let start = Instant::now();
    let mut obs = *plant.observation();
    samples.push(Sample::from_observation(&obs));
    let mut delay = WrenchDelay::new(d.ft_latency_ticks, &obs);
    let drift = Vector3::from(d.ft_bias_drift);
    let half_side = 0.5 * plant_config.tool.plate_side;
    let mut departure = None;
    for tick in 0..ticks {
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let lost = catcher.phase() == Phase::PreCatch && d.object_lost(scenario.seed, tick as u64);
        let object = if in_flight && !lost {
            trigger.at(obs.robot.time)
        } else {
            None
        };
        let (mut wrench, wrench_time) = delay.push(&obs);
        if drift != Vector3::zeros() {
            wrench.force += drift * wrench_time;
        }
        let input = TickInput {
            robot: obs.robot,
            wrench,
            wrench_time,
            object,
        };
        let status = catcher.step(&input, &mut out);
        controller.record(obs.robot.time, in_flight, status, &out);
        if log {
            let t = &obs.truth;
            let k = out.stiffness;
            rows.push(Row {
                time: obs.robot.time,
                phase: out.phase,
                ee_position: t.ee_pose.position,
                ee_velocity: t.ee_twist.linear,
                desired_position: out.desired_pose.position,
                desired_velocity: out.desired_twist.linear,
                stiffness: Vector3::new(k[(0, 0)], k[(1, 1)], k[(2, 2)]),
                force: wrench.force,
                torque: wrench.torque,
                tau: out.torque.into(),
                tau_j: obs.robot.tau_j.into(),
                ball_position: t.ball.position,
                ball_velocity: t.ball.velocity,
                in_contact: t.in_contact,
            });
        }
        let was_in_contact = obs.truth.in_contact;
        obs = *plant.step(Some(&out.torque));
        samples.push(Sample::from_observation(&obs));
        if was_in_contact && !obs.truth.in_contact {
            departure = Some(Departure {
                time: obs.robot.time,
                over_edge: !over_plate(&obs, half_side),
            });
        }
        if obs.status != RunStatus::Running {
            break;
        }
    }
    let wall_time = start.elapsed().as_secs_f64();
    controller.final_phase = catcher.phase();
    let metrics = metrics::compute(
        &samples,
        scenario.ball_mass,
        obs.status,
        &MetricsConfig {
            limits: plant_config.limits,
            ..MetricsConfig::default()
        },
    )
    .map_err(|e| SimError::Output(format!("metrics: {e}")))?;
    Ok(SimRun {
        scenario: *scenario,
        rows,
        plant: PlantReport::new(&metrics, &samples, &obs, &plant_config),
        metrics,
        run_status: obs.status,
        controller,
        end_slip_speed: slip_speed(&obs),
        departure,
        wall_time,
        collision,
    })
}

/// Whether the ball's centre is within the plate's square face (in the plate's plane).
fn over_plate(obs: &Observation, half_side: f64) -> bool {
    let plate = &obs.truth.ee_pose;
    let local = plate.orientation.inverse() * (obs.truth.ball.position - plate.position);
    local.x.abs() <= half_side && local.y.abs() <= half_side
}

/// The ball's speed relative to the plate point under its centre, m/s (ground truth).
fn slip_speed(obs: &Observation) -> f64 {
    let t = &obs.truth;
    let lever = t.ball.position - t.ee_pose.position;
    let plate = t.ee_twist.linear + t.ee_twist.angular.cross(&lever);
    (t.ball.velocity - plate).norm()
}

/// How the ball last left the plate.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Departure {
    /// First sample without contact, s.
    pub time: f64,
    /// Whether its centre was beyond the plate's edge then (it rolled or slid off) rather
    /// than over the face (it bounced off).
    pub over_edge: bool,
}

/// The method called `name` ([`method_name`]'s spelling), if any.
pub fn method_from_name(name: &str) -> Option<Method> {
    [Method::FpIc, Method::VmIc, Method::VmVic]
        .into_iter()
        .find(|m| method_name(*m) == name)
}

/// The command-line name of a method.
pub fn method_name(m: Method) -> &'static str {
    match m {
        Method::FpIc => "fp-ic",
        Method::VmIc => "vm-ic",
        Method::VmVic => "vm-vic",
    }
}

impl SimRun {
    /// The run's report: outcome, table and JSON.
    pub fn report(&self) -> Report {
        Report {
            scenario: self.scenario,
            plant: self.plant.clone(),
            controller: self.controller,
            wall_time: self.wall_time,
            ipc: None,
            collision: Some(self.collision),
        }
    }

    /// The run as one JSON object (the fields of `softcatch sim --json`).
    pub fn to_json(&self) -> serde_json::Value {
        self.report().to_json()
    }

    /// A readable table of the run.
    pub fn table(&self) -> String {
        self.report().table()
    }

    /// Writes the per-tick CSV log.
    pub fn write_csv(&self, path: &Path) -> Result<(), SimError> {
        let mut s = String::with_capacity(self.rows.len() * 400);
        s.push_str(
            "time,phase,ee_x,ee_y,ee_z,ee_vx,ee_vy,ee_vz,des_x,des_y,des_z,des_vx,des_vy,des_vz,\
             k_x,k_y,k_z,f_x,f_y,f_z,m_x,m_y,m_z,tau_1,tau_2,tau_3,tau_4,tau_5,tau_6,tau_7,\
             tau_j_1,tau_j_2,tau_j_3,tau_j_4,tau_j_5,tau_j_6,tau_j_7,ball_x,ball_y,ball_z,\
             ball_vx,ball_vy,ball_vz,in_contact\n",
        );
        for r in &self.rows {
            let _ = write!(s, "{:.4},{:?}", r.time, r.phase);
            for v in [
                r.ee_position,
                r.ee_velocity,
                r.desired_position,
                r.desired_velocity,
                r.stiffness,
                r.force,
                r.torque,
            ] {
                for x in v.iter() {
                    let _ = write!(s, ",{x:.6}");
                }
            }
            for x in r.tau.iter().chain(&r.tau_j) {
                let _ = write!(s, ",{x:.4}");
            }
            for v in [r.ball_position, r.ball_velocity] {
                for x in v.iter() {
                    let _ = write!(s, ",{x:.6}");
                }
            }
            let _ = writeln!(s, ",{}", u8::from(r.in_contact));
        }
        std::fs::write(path, s).map_err(|e| SimError::Output(format!("{}: {e}", path.display())))
    }

    /// Writes the figures (paper Fig. 5 and Fig. 7 style) into `dir`; returns their paths.
    pub fn write_plots(&self, dir: &Path) -> Result<Vec<PathBuf>, SimError> {
        let name = method_name(self.scenario.method);
        let series = |f: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
            self.rows.iter().map(|r| (r.time, f(r))).collect()
        };
        let line = |points, color, label: &str| Line {
            points,
            color,
            width: 2,
            label: Some(label.to_owned()),
        };
        let mark = |v: Option<f64>, rows: &dyn Fn(&Row) -> f64| -> Vec<(f64, f64)> {
            v.and_then(|t| self.rows.iter().find(|r| r.time >= t).map(|r| (t, rows(r))))
                .into_iter()
                .collect()
        };
        let fig5a = [
            Panel {
                title: format!("{name}: wrist force F_z (sensor frame)"),
                x_label: "time [s]",
                y_label: "F_z [N]",
                bands: vec![],
                lines: vec![line(series(&|r| r.force.z), plot::BLUE, "F_z")],
                markers: vec![],
            },
            Panel {
                title: format!("{name}: stiffness"),
                x_label: "time [s]",
                y_label: "K_z [N/m]",
                bands: vec![],
                lines: vec![line(series(&|r| r.stiffness.z), plot::ORANGE, "K_z")],
                markers: vec![],
            },
        ];
        let catch = self.controller.predicted_catch_time;
        let fig5b = [
            Panel {
                title: format!("{name}: EE velocity z (marker: predicted catching point)"),
                x_label: "time [s]",
                y_label: "v_z [m/s]",
                bands: vec![],
                lines: vec![
                    line(series(&|r| r.ee_velocity.z), plot::BLUE, "measured"),
                    line(series(&|r| r.desired_velocity.z), plot::ORANGE, "desired"),
                    line(series(&|r| r.ball_velocity.z), plot::GREEN, "ball"),
                ],
                markers: mark(catch, &|r| r.desired_velocity.z),
            },
            Panel {
                title: format!("{name}: EE position z (marker: predicted catching point)"),
                x_label: "time [s]",
                y_label: "z [m]",
                bands: vec![],
                lines: vec![
                    line(series(&|r| r.ee_position.z), plot::BLUE, "measured"),
                    line(series(&|r| r.desired_position.z), plot::ORANGE, "desired"),
                ],
                markers: mark(catch, &|r| r.desired_position.z),
            },
        ];
        let limits = RobotLimits::for_model(self.scenario.robot).joint.tau_max;
        let colors = [
            plot::BLUE,
            plot::ORANGE,
            plot::GREEN,
            plotters::style::RGBColor(200, 40, 40),
            plotters::style::RGBColor(120, 80, 180),
            plotters::style::RGBColor(140, 90, 60),
            plotters::style::RGBColor(90, 90, 90),
        ];
        let fig7 = [Panel {
            title: format!("{name}: normalised joint torques |tau_J,i| / tau_max,i"),
            x_label: "time [s]",
            y_label: "|tau|/tau_max",
            bands: vec![],
            lines: (0..7)
                .map(|i| {
                    line(
                        series(&|r| r.tau_j[i].abs() / limits[i]),
                        colors[i],
                        &format!("joint {}", i + 1),
                    )
                })
                .collect(),
            markers: vec![],
        }];
        std::fs::create_dir_all(dir)
            .map_err(|e| SimError::Output(format!("{}: {e}", dir.display())))?;
        let mut files = Vec::new();
        for (file, panels) in [
            (format!("{name}_force_stiffness.png"), &fig5a[..]),
            (format!("{name}_velocity_position.png"), &fig5b[..]),
            (format!("{name}_joint_torques.png"), &fig7[..]),
        ] {
            let path = dir.join(file);
            plot::figure(&path, panels)
                .map_err(|e| SimError::Output(format!("{}: {}", path.display(), e.0)))?;
            files.push(path);
        }
        Ok(files)
    }
}
