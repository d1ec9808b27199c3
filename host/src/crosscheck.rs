//! The same catch on a second physics engine: what `fixtures/franka-sim/catch` needs from the
//! product to build its MuJoCo scene, configure `softcatch run` for it, and judge the run with
//! the fixture's own metric code.
//!
//! - [`scene`]: the scene's description (`softcatch scene --json`): the FR3 catching posture,
//!   the tool (mount, plate, sensing frame) and its load, the ball of a [`Scenario`], and that
//!   ball's impact on a fixed plate under the fixture's contact law, which the scene's contact
//!   parameters are calibrated against.
//! - [`run_config`]: the `softcatch run` configuration that tells the controller about the
//!   same ball and plate, as `softcatch sim` tells it ([`Scenario::catcher_config`]).
//! - [`read_trace`] and [`trace_report`]: the scene's per-tick trace ([`TRACE_COLUMNS`]) turned
//!   into [`Sample`]s and the paper's metrics by [`softcatch_fixtures::metrics::compute`],
//!   reported with the field names of `softcatch sim --json` (`softcatch metrics --trace`).

use core::fmt;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use softcatch_core::Vector7;
use softcatch_core::limits::{RobotLimits, RobotModel};
use softcatch_core::predict::GRAVITY;
use softcatch_core::types::JOINTS;
use softcatch_fixtures::RunStatus;
use softcatch_fixtures::ball::{ContactParams, drop_on_fixed_plate};
use softcatch_fixtures::metrics::{self, MetricsConfig, Sample};
use softcatch_fixtures::plant::catch_pose;
use softcatch_fixtures::tool::ToolParams;

use crate::sim::Scenario;
use crate::sim::report::{PlantEnd, PlantReport};

/// The description of the MuJoCo catch scene for `scenario` (its ball and drop), as JSON.
///
/// `fixed_plate` is the ball's impact on a fixed plate at the speed of this drop, under the
/// fixture's law with gravity (`drop_on_fixed_plate`, 1 µs RK4): the target the scene's contact
/// parameters are fitted to. Errors when the scenario is out of range.
pub fn scene(scenario: &Scenario) -> Result<serde_json::Value, String> {
    scenario.validate().map_err(|e| e.to_string())?;
    let tool = ToolParams::default();
    let load = tool.load();
    let ball = scenario.ball.ball();
    let contact = contact_of(scenario);
    let g = GRAVITY.norm();
    let speed = (2.0 * g * scenario.height).sqrt();
    let ball_params = softcatch_fixtures::ball::BallParams {
        mass: scenario.ball_mass,
        radius: scenario.ball_radius,
        ..ball
    };
    let fixed = drop_on_fixed_plate(&ball_params, &contact, speed, g, 1e-6)
        .map_err(|e| format!("the ball's impact on a fixed plate: {e}"))?;
    let impact = fixed.map(|i| {
        serde_json::json!({
            "closing_speed_mps": speed,
            "duration_s": i.duration,
            "peak_force_n": i.peak_force,
            "max_depth_m": i.max_depth,
            "restitution": i.rebound_speed / speed,
        })
    });
    Ok(serde_json::json!({
        "robot": match scenario.robot {
            RobotModel::Panda => "panda",
            RobotModel::Fr3 => "fr3",
        },
        "catch_pose": catch_pose(scenario.robot),
        "tool": {
            "mount_mass": tool.mount_mass,
            "mount_radius": tool.mount_radius,
            "mount_height": tool.mount_height,
            "plate_mass": tool.plate_mass,
            "plate_side": tool.plate_side,
            "plate_thickness": tool.plate_thickness,
        },
        "load": {
            "mass": load.mass,
            "com": [load.com.x, load.com.y, load.com.z],
            "inertia": load.inertia.as_slice(),
        },
        "ball": {
            "preset": scenario.ball.name(),
            "mass": scenario.ball_mass,
            "radius": scenario.ball_radius,
            "inertia_factor": ball.inertia_factor,
            "contact_stiffness": contact.stiffness,
            "contact_exponent": contact.exponent,
            "restitution": contact.restitution,
            "friction": contact.friction,
        },
        "drop": {
            "height": scenario.height,
            "offset": [scenario.offset_x, scenario.offset_y],
        },
        "fixed_plate": impact,
    }))
}

/// The fixture's contact law of the scenario's ball (its preset with the scenario's values).
fn contact_of(scenario: &Scenario) -> ContactParams {
    ContactParams {
        stiffness: scenario.contact_stiffness,
        restitution: scenario.restitution,
        ..scenario.ball.contact()
    }
}

/// The `softcatch run` configuration (TOML) for the scene of `scenario`: the controller told
/// about its ball and plate as `softcatch sim` tells it, where the scene will let the ball go
/// (so the catch is planned while the ball is held), and a wrench age limit of 20 ms (the
/// scene's box is a Python thread beside the simulator on a loaded machine).
/// Errors when the scenario is out of range.
pub fn run_config(scenario: &Scenario) -> Result<String, String> {
    let plant = scenario.plant_config().map_err(|e| e.to_string())?;
    let told = scenario.catcher_config(&Default::default(), &plant);
    let law = told
        .impact_contact
        .unwrap_or(softcatch_core::shock::ContactLaw {
            stiffness: scenario.contact_stiffness,
            exponent: contact_of(scenario).exponent,
        });
    let v = |x: &Vector3<f64>| format!("[{:?}, {:?}, {:?}]", x.x, x.y, x.z);
    Ok(format!(
        "# softcatch run on the franka-sim catch scene: the {preset} ball, as `softcatch sim` \
         tells the controller.\n\
         [catcher]\nwrench_max_age = 0.02\nobject_mass = {mass:?}\nrestitution = {e:?}\n\
         expected_release = {release}\n\n\
         [planner]\nobject_radius = {radius:?}\n\n\
         [contact]\nplate_mass = {plate_mass:?}\nplate_com = {plate_com}\n\n\
         [level]\nsensor_offset = {sensor}\n\n\
         [impact]\ncontact_stiffness = {k:?}\ncontact_exponent = {n:?}\n",
        preset = scenario.ball.name(),
        release = v(&plant.ball0.position),
        mass = told.object.object_mass,
        e = told.object.restitution,
        radius = told.planner.object_radius,
        plate_mass = told.contact.plate_mass,
        plate_com = v(&told.contact.plate_com),
        sensor = v(&told.level.sensor_offset),
        k = law.stiffness,
        n = law.exponent,
    ))
}

/// The columns of the scene's trace, one row per 1 ms control tick of the catching loop:
/// time (s, the simulator's), the ball (`ball_*`: position and velocity in `O`, m and m/s),
/// `in_contact` and `contact_force` (ball–plate, N), `on_floor` (ball–floor), the F/T sample
/// as the box sent it (`f*`, `t*`: sensor frame, bias removed, compression negative, N and
/// Nm), the sensor-to-base rotation (`q*`, w first), the plate's velocity in `O` (`ee_v*`),
/// `tau_j*` (what the simulator reports as `tau_J`) and `tau_c*` (the command plus the
/// simulator's gravity compensation), Nm. Flags are 0 or 1.
pub const TRACE_COLUMNS: [&str; 38] = [
    "time",
    "released",
    "ball_x",
    "ball_y",
    "ball_z",
    "ball_vx",
    "ball_vy",
    "ball_vz",
    "in_contact",
    "contact_force",
    "on_floor",
    "fx",
    "fy",
    "fz",
    "tx",
    "ty",
    "tz",
    "qw",
    "qx",
    "qy",
    "qz",
    "ee_vx",
    "ee_vy",
    "ee_vz",
    "tau_j1",
    "tau_j2",
    "tau_j3",
    "tau_j4",
    "tau_j5",
    "tau_j6",
    "tau_j7",
    "tau_c1",
    "tau_c2",
    "tau_c3",
    "tau_c4",
    "tau_c5",
    "tau_c6",
    "tau_c7",
];

/// A trace that cannot be read: the line (1-based) and what is wrong with it.
#[derive(Debug, Clone, PartialEq)]
pub struct TraceError {
    /// Line of the file, 1-based (0: the file as a whole).
    pub line: usize,
    /// What is wrong.
    pub reason: String,
}

impl fmt::Display for TraceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.line == 0 {
            write!(f, "{}", self.reason)
        } else {
            write!(f, "line {}: {}", self.line, self.reason)
        }
    }
}

impl std::error::Error for TraceError {}

/// A scene trace: the metric samples, and the ball's state per sample.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Trace {
    /// One sample per tick.
    pub samples: Vec<Sample>,
    /// Whether the ball had been released at each sample.
    pub released: Vec<bool>,
    /// Whether the ball touched the floor at each sample.
    pub on_floor: Vec<bool>,
}

/// Reads a trace in the [`TRACE_COLUMNS`] schema (any column order, a header line first).
/// Errors name the line and the column: a missing column, a cell that is not a finite number,
/// a row of the wrong width, no rows.
pub fn read_trace(text: &str) -> Result<Trace, TraceError> {
    let err = |line: usize, reason: String| TraceError { line, reason };
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines
        .next()
        .ok_or_else(|| err(0, "the trace is empty".into()))?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut index = [0usize; TRACE_COLUMNS.len()];
    for (slot, column) in index.iter_mut().zip(TRACE_COLUMNS) {
        *slot = names
            .iter()
            .position(|n| *n == column)
            .ok_or_else(|| err(1, format!("no column `{column}` in the header")))?;
    }
    let mut trace = Trace::default();
    for (k, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(err(
                k + 1,
                format!("{} cells, the header has {}", cells.len(), names.len()),
            ));
        }
        let mut row = [0.0; TRACE_COLUMNS.len()];
        for ((value, &i), column) in row.iter_mut().zip(&index).zip(TRACE_COLUMNS) {
            *value = cells[i]
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| {
                    err(
                        k + 1,
                        format!("`{column}` is {:?}, not a finite number", cells[i]),
                    )
                })?;
        }
        let q = Quaternion::new(row[17], row[18], row[19], row[20]);
        if (q.norm() - 1.0).abs() > 1e-6 {
            return Err(err(
                k + 1,
                format!("the rotation (qw, qx, qy, qz) has norm {}, not 1", q.norm()),
            ));
        }
        let seven = |first: usize| Vector7::from_fn(|j, _| row[first + j]);
        trace.samples.push(Sample {
            time: row[0],
            force: Vector3::new(row[11], row[12], row[13]),
            sensor_to_base: UnitQuaternion::from_quaternion(q),
            ee_velocity: Vector3::new(row[21], row[22], row[23]),
            tau_j: seven(24),
            tau_set_point: seven(24 + JOINTS),
            contact_force: row[9],
            ball_in_contact: row[8] != 0.0,
            ball_velocity: Vector3::new(row[5], row[6], row[7]),
        });
        trace.released.push(row[1] != 0.0);
        trace.on_floor.push(row[10] != 0.0);
    }
    if trace.samples.is_empty() {
        return Err(err(0, "the trace has a header but no rows".into()));
    }
    Ok(trace)
}

/// The paper's metrics of a scene trace, by the fixture's metric code with its default
/// thresholds and the FR3's `τ_max`; the run ends as "ball on floor" once the ball touched
/// the floor. Errors when the ball was never released or the metric code refuses the trace.
pub fn trace_report(trace: &Trace, ball_mass: f64) -> Result<PlantReport, String> {
    if !trace.released.iter().any(|&r| r) {
        return Err("the ball was never released in this trace".into());
    }
    let status = if trace.on_floor.iter().any(|&f| f) {
        RunStatus::BallOnFloor
    } else {
        RunStatus::Running
    };
    let config = MetricsConfig {
        limits: RobotLimits::FR3,
        ..MetricsConfig::default()
    };
    let m = metrics::compute(&trace.samples, ball_mass, status, &config)
        .map_err(|e| format!("metrics: {e}"))?;
    let samples = &trace.samples;
    let last_contact = samples.iter().rposition(|s| s.ball_in_contact);
    Ok(PlantReport {
        end: PlantEnd::from(status),
        end_time: samples.last().map_or(0.0, |s| s.time),
        ball_left_plate: last_contact
            .and_then(|k| samples.get(k + 1))
            .map(|s| s.time),
        ball_above_plate: false,
        ..PlantReport::from_metrics(&m)
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use softcatch_fixtures::ball::BallPreset;

    fn row(time: f64, fz: f64, contact: bool, ball_vz: f64, ee_vz: f64) -> String {
        let mut cells = vec![0.0; TRACE_COLUMNS.len()];
        cells[0] = time;
        cells[1] = 1.0;
        cells[7] = ball_vz;
        cells[8] = f64::from(u8::from(contact));
        cells[9] = if contact { -fz } else { 0.0 };
        cells[13] = fz;
        cells[17] = 1.0;
        cells[23] = ee_vz;
        cells
            .iter()
            .map(|c| c.to_string())
            .collect::<Vec<_>>()
            .join(",")
    }

    /// A ball meeting a plate at 2.3 m/s closing speed, a 10 ms half-sine of 100 N, then resting.
    fn trace_text() -> String {
        let mut text = TRACE_COLUMNS.join(",");
        for k in 0..400 {
            let t = f64::from(k) * 1e-3;
            let (fz, contact, vz) = match k {
                0..100 => (0.0, false, -2.0 - 9.81 * t),
                100..110 => {
                    let s = (std::f64::consts::PI * f64::from(k - 100) / 10.0).sin();
                    (-100.0 * s - 4.9, true, -0.3)
                }
                _ => (-0.5 * 9.81, true, -0.3),
            };
            text.push('\n');
            text.push_str(&row(t, fz, contact, vz, -0.3));
        }
        text
    }

    #[test]
    fn a_trace_gives_the_metrics_of_its_impact() {
        let trace = read_trace(&trace_text()).unwrap();
        assert_eq!(trace.samples.len(), 400);
        let r = trace_report(&trace, 0.5).unwrap();
        // The last free sample: ball at −2.971 m/s, plate at −0.3 m/s.
        let closing = r.impact_relative_velocity.unwrap();
        assert!(
            (closing - (2.0 + 9.81 * 0.099 - 0.3)).abs() < 1e-9,
            "{closing}"
        );
        assert!((r.f_max - 104.9).abs() < 0.2, "{}", r.f_max);
        assert!(r.ball_on_plate);
        assert_eq!(r.end, PlantEnd::Running);
    }

    #[test]
    fn bad_traces_are_named() {
        let text = trace_text();
        let missing = text.replacen("contact_force", "contact_farce", 1);
        let e = read_trace(&missing).unwrap_err();
        assert_eq!(e.line, 1);
        assert!(e.reason.contains("`contact_force`"), "{e}");
        let nan = text.replacen("\n0,1,", "\n0,NaN,", 1);
        let e = read_trace(&nan).unwrap_err();
        assert_eq!(e.line, 2);
        assert!(e.reason.contains("`released`"), "{e}");
        let short = format!("{}\n1,2,3", TRACE_COLUMNS.join(","));
        assert!(read_trace(&short).unwrap_err().reason.contains("3 cells"));
        assert!(read_trace("").is_err());
        let header_only = TRACE_COLUMNS.join(",");
        assert!(
            read_trace(&header_only)
                .unwrap_err()
                .reason
                .contains("no rows")
        );
        let held: String = text
            .lines()
            .enumerate()
            .map(|(k, l)| {
                if k == 0 {
                    l.to_owned()
                } else {
                    let mut c: Vec<&str> = l.split(',').collect();
                    c[1] = "0";
                    c.join(",")
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        let never = read_trace(&held).unwrap();
        assert!(
            trace_report(&never, 0.5)
                .unwrap_err()
                .contains("never released")
        );
    }

    #[test]
    fn the_scene_and_config_describe_the_scenario() {
        let s = Scenario {
            height: 0.27,
            ..Scenario::default()
        }
        .with_ball(BallPreset::Soft);
        let j = scene(&s).unwrap();
        assert_eq!(j["ball"]["preset"], "soft");
        let fixed = &j["fixed_plate"];
        // The soft preset's documented impact at 2.30 m/s: 52 ms, 168 N.
        assert!((fixed["closing_speed_mps"].as_f64().unwrap() - 2.30).abs() < 0.01);
        let duration = fixed["duration_s"].as_f64().unwrap();
        assert!((duration - 0.0523).abs() < 0.003, "{duration}");
        assert!((fixed["peak_force_n"].as_f64().unwrap() - 168.0).abs() < 5.0);
        let toml = run_config(&s).unwrap();
        let c = crate::config::parse(&toml, "generated", Default::default()).unwrap();
        assert_eq!(c.object.object_mass, s.ball_mass);
        assert_eq!(c.impact_contact.unwrap().stiffness, s.contact_stiffness);
        let ball0 = s.plant_config().unwrap().ball0.position;
        assert_eq!(c.expected_release, Some(ball0.into()));
        let bad = Scenario { height: -1.0, ..s };
        assert!(scene(&bad).unwrap_err().contains("height"));
    }
}
