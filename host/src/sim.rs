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

pub mod report;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

use nalgebra::Vector3;
use softcatch_core::catcher::{
    Catcher, CatcherConfig, CatcherError, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_core::contact::ContactConfig;
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::joints::JointModel;
use softcatch_fixtures::metrics::{self, Metrics, MetricsConfig, Sample};
use softcatch_fixtures::sensor::NetFtFilter;
use softcatch_fixtures::{Plant, PlantConfig, RunStatus};

pub use self::report::{
    ControllerReport, IpcFigures, Outcome, PlantEnd, PlantReport, Report, outcome,
};
use crate::learn::plot::{self, Line, Panel};

/// The shipped post-catch model (learned from the committed demonstrations).
pub const SHIPPED_MODEL: &str = include_str!("../../fixtures/models/post_catch.json");

/// What to simulate. Every field has a default: the paper's 27 cm drop of its 0.5 kg ball,
/// the rubber ball of the catalogue, elastic joints.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scenario {
    /// Catching method.
    pub method: Method,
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
}

impl Default for Scenario {
    fn default() -> Self {
        let p = PlantConfig::default();
        Self {
            method: Method::VmVic,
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
}

impl std::fmt::Display for SimError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Scenario(m) => write!(f, "invalid scenario: {m}"),
            Self::Catcher(e) => write!(f, "{e}"),
            Self::Model(m) => write!(f, "model: {m}"),
            Self::Output(m) => write!(f, "output: {m}"),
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
    /// F/T force (sensor frame), N.
    pub force: Vector3<f64>,
    /// F/T torque (sensor frame), Nm.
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
    /// Wall time of the simulation loop, s.
    pub wall_time: f64,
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
        Ok(())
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
        let model =
            softcatch_fixtures::panda::ArmModel::panda(&p.tool.load(), &p.tool.ee_in_flange());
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
        c.object.object_mass = self.ball_mass;
        c.object.restitution = self.restitution;
        c.planner.object_radius = self.ball_radius;
        let plate = plant.tool.contact_config();
        c.contact = ContactConfig {
            plate_mass: plate.plate_mass,
            plate_com: plate.plate_com,
            ..config.contact
        };
        c.level.sensor_offset = plant.tool.sensor_in_ee();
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

/// Runs one catch. `model` may be `None` for `FpIc`.
pub fn simulate(
    scenario: &Scenario,
    config: &CatcherConfig,
    model: Option<Model>,
) -> Result<SimRun, SimError> {
    let plant_config = scenario.plant_config()?;
    let mut catcher = build_catcher(scenario, config, &plant_config, model)?;
    let mut plant =
        Plant::new(plant_config).map_err(|e| SimError::Scenario(format!("fixture: {e}")))?;
    let trigger = ObjectObservation::released(plant_config.ball0.position, 0.0)
        .map_err(|e| SimError::Scenario(format!("release: {e}")))?;
    let ticks = (scenario.duration / softcatch_core::limits::CONTROL_PERIOD).round() as usize;
    let mut rows = Vec::with_capacity(ticks);
    let mut samples = Vec::with_capacity(ticks + 1);
    let mut out = TickOutput::default();
    let mut controller = ControllerReport::default();
    let start = Instant::now();
    let mut obs = *plant.observation();
    samples.push(Sample::from_observation(&obs));
    for _ in 0..ticks {
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let object = if in_flight {
            trigger.at(obs.robot.time)
        } else {
            None
        };
        let input = TickInput {
            robot: obs.robot,
            wrench: obs.wrench,
            wrench_time: obs.robot.time,
            object,
        };
        let status = catcher.step(&input, &mut out);
        controller.record(obs.robot.time, in_flight, status, &out);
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
            force: obs.wrench.force,
            torque: obs.wrench.torque,
            tau: out.torque.into(),
            tau_j: obs.robot.tau_j.into(),
            ball_position: t.ball.position,
            ball_velocity: t.ball.velocity,
            in_contact: t.in_contact,
        });
        obs = *plant.step(Some(&out.torque));
        samples.push(Sample::from_observation(&obs));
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
        &MetricsConfig::default(),
    )
    .map_err(|e| SimError::Output(format!("metrics: {e}")))?;
    Ok(SimRun {
        scenario: *scenario,
        rows,
        plant: PlantReport::new(&metrics, &samples, &obs, &plant_config),
        metrics,
        run_status: obs.status,
        controller,
        wall_time,
    })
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
        let limits = softcatch_core::limits::RobotLimits::PANDA.joint.tau_max;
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
