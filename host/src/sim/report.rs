//! What `softcatch sim` reports about a run: the outcome in words, the table and the JSON
//! object, one rendering for the in-process run and for `sim --ipc`.
//!
//! A report has two halves. The fixture's ([`PlantReport`]: the metrics and where the ball
//! ended) comes from the ground truth, which only the fixture knows; with `--ipc` the fixture
//! process sends it over the robot link at the end of the run, so it is plain data that
//! serialises. The controller's ([`ControllerReport`]) is read off the catcher's outputs, tick
//! by tick, by the loop that runs it. [`outcome`] decides what happened from the two.

use std::fmt::{self, Write as _};

use serde::{Deserialize, Serialize};
use softcatch_core::catcher::{FaultReason, ForecastTrip, Phase, Status, TickOutput};
use softcatch_core::types::JOINTS;
use softcatch_fixtures::metrics::{Metrics, Sample};
use softcatch_fixtures::{Observation, PlantConfig, RunStatus};

use super::{Scenario, method_name};
use crate::thresholds::ForecastThresholds;

/// How the plant ended a run: its [`RunStatus`], the stop reason in words.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub enum PlantEnd {
    /// The robot was under control to the end.
    #[default]
    Running,
    /// The ball reached the floor.
    BallOnFloor,
    /// The robot's safety stopped the run; the reason (the fixture's `StopReason`).
    Stopped(String),
}

impl From<RunStatus> for PlantEnd {
    fn from(s: RunStatus) -> Self {
        match s {
            RunStatus::Running => Self::Running,
            RunStatus::BallOnFloor => Self::BallOnFloor,
            RunStatus::Stopped(reason) => Self::Stopped(reason.to_string()),
        }
    }
}

/// The fixture's half of a report: the metrics ([`Metrics`], same names and units) and where
/// the ball ended, from the ground truth.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PlantReport {
    /// How the plant ended the run.
    pub end: PlantEnd,
    /// Time of the last sample (the run's end), s.
    pub end_time: f64,
    /// When the ball last left the plate (the first sample without contact after the last one
    /// with it), s; `None` if it never touched the plate or touches it at the end.
    pub ball_left_plate: Option<f64>,
    /// Whether the ball's centre is over the plate and above its face at the end: it may still
    /// land on it.
    pub ball_above_plate: bool,
    /// Whether the ball ended the run on the plate.
    pub ball_on_plate: bool,
    /// Largest `|F_z|`, N.
    pub f_max: f64,
    /// Lift-off index, N·s.
    pub loi: Option<f64>,
    /// Damping ratio index.
    pub dri: Option<f64>,
    /// Bouncing time index from the force, s.
    pub bti: Option<f64>,
    /// Bouncing time from the contact flag, s.
    pub bti_contact: Option<f64>,
    /// Energy the arm took from ball and plate, J.
    pub energy: Option<f64>,
    /// Closing speed of plate and ball just before impact, m/s.
    pub impact_relative_velocity: Option<f64>,
    /// EE velocity along the base z axis at the first tick of contact, m/s (negative: down).
    pub plate_velocity_at_contact: Option<f64>,
    /// Per joint, the largest `|τ_c,i| / τ_max,i` of the set-point (command + gravity).
    pub peak_normalised_torque: [f64; JOINTS],
    /// Per joint, the largest `|τ_J,i| / τ_max,i` of the measured link-side torque.
    pub peak_normalised_tau_j: [f64; JOINTS],
    /// Duration of the first impact's contact, s.
    pub contact_duration: Option<f64>,
    /// Settling time, s.
    pub settling_time: Option<f64>,
    /// Impact time, s.
    pub impact_time: Option<f64>,
}

impl PlantReport {
    /// The report of the run `samples` with its `metrics`, ending at the observation `last` of
    /// the plant made from `plant`.
    pub fn new(
        metrics: &Metrics,
        samples: &[Sample],
        last: &Observation,
        plant: &PlantConfig,
    ) -> Self {
        let last_contact = samples.iter().rposition(|s| s.ball_in_contact);
        let ball_left_plate = last_contact
            .and_then(|k| samples.get(k + 1))
            .map(|s| s.time);
        Self {
            end: last.status.into(),
            end_time: last.robot.time,
            ball_left_plate,
            ball_above_plate: ball_above_plate(last, plant),
            ..Self::from_metrics(metrics)
        }
    }

    /// The figures of `metrics`; where the run and the ball ended at their defaults.
    pub fn from_metrics(metrics: &Metrics) -> Self {
        Self {
            ball_on_plate: metrics.ball_on_plate,
            f_max: metrics.f_max,
            loi: metrics.loi,
            dri: metrics.dri,
            bti: metrics.bti,
            bti_contact: metrics.bti_contact,
            energy: metrics.energy,
            impact_relative_velocity: metrics.impact_relative_velocity,
            plate_velocity_at_contact: metrics.plate_velocity_at_contact,
            peak_normalised_torque: metrics.peak_normalised_torque,
            peak_normalised_tau_j: metrics.peak_normalised_tau_j,
            contact_duration: metrics.contact_duration,
            settling_time: metrics.settling_time,
            impact_time: metrics.impact_time,
            ..Self::default()
        }
    }

    /// The plant's half of `softcatch sim --json`: the metrics and how the run ended, under
    /// the same names wherever a report of a run is printed.
    pub fn json_fields(&self) -> serde_json::Map<String, serde_json::Value> {
        let safety_reason = match &self.end {
            PlantEnd::Stopped(reason) => Some(reason.clone()),
            _ => None,
        };
        let mut map = serde_json::Map::new();
        for (key, value) in [
            ("safety_stop", safety_reason.is_some().into()),
            ("safety_reason", safety_reason.into()),
            ("ball_on_plate", self.ball_on_plate.into()),
            ("loi_ns", json_number(self.loi)),
            ("dri", json_number(self.dri)),
            ("bti_ms", json_number(self.bti.map(|b| b * 1e3))),
            (
                "bti_contact_ms",
                json_number(self.bti_contact.map(|b| b * 1e3)),
            ),
            ("energy_j", json_number(self.energy)),
            ("fmax_n", self.f_max.into()),
            (
                "impact_rel_velocity_mps",
                json_number(self.impact_relative_velocity),
            ),
            (
                "plate_velocity_at_contact_mps",
                json_number(self.plate_velocity_at_contact),
            ),
            (
                "peak_norm_torque",
                self.peak_normalised_torque.to_vec().into(),
            ),
            (
                "peak_norm_tau_j",
                self.peak_normalised_tau_j.to_vec().into(),
            ),
            (
                "contact_duration_ms",
                json_number(self.contact_duration.map(|d| (d * 1e3).round())),
            ),
            ("settle_time_s", json_number(self.settling_time)),
            ("impact_time_s", json_number(self.impact_time)),
        ] {
            map.insert(key.to_owned(), value);
        }
        map
    }
}

/// Whether the ball's centre is over the plate (within its square face) and above it.
fn ball_above_plate(obs: &Observation, plant: &PlantConfig) -> bool {
    let plate = &obs.truth.ee_pose;
    let local = plate.orientation.inverse() * (obs.truth.ball.position - plate.position);
    let half = 0.5 * plant.tool.plate_side;
    local.z > 0.0 && local.x.abs() <= half && local.y.abs() <= half
}

/// The controller's half of a report, recorded tick by tick from the catcher's outputs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerReport {
    /// The catcher's phase after the last tick.
    pub final_phase: Phase,
    /// The catcher's last non-nominal status, if any.
    pub fault: Option<Status>,
    /// Time of the first tick in Fault, s.
    pub fault_time: Option<f64>,
    /// Predicted catching time (robot clock) of the last plan before contact, s.
    pub predicted_catch_time: Option<f64>,
    /// Predicted relative velocity (z) at contact of the last plan, m/s.
    pub predicted_relative_velocity: Option<f64>,
    /// The impact forecast's largest measured-torque ratio |τ_J,i|/τ_max,i before contact,
    /// and its joint (1-based).
    pub impact_forecast: Option<(f64, usize)>,
    /// The first robot rule the last forecast before contact said the impact would trip.
    pub impact_trip: Option<ForecastTrip>,
    /// Time the contact was declared, s.
    pub contact_time: Option<f64>,
    /// Time Hold was entered, s.
    pub hold_time: Option<f64>,
}

impl ControllerReport {
    /// Records the tick at robot time `time` (s) that returned `status` and `out`; `in_flight`:
    /// the catcher was in Idle or PreCatch before it (its plan and forecast count).
    pub fn record(&mut self, time: f64, in_flight: bool, status: Status, out: &TickOutput) {
        if status != Status::Nominal {
            self.fault = Some(status);
        }
        if in_flight {
            if let Some(c) = out.catching_point {
                self.predicted_catch_time = Some(c.time);
                self.predicted_relative_velocity = Some(c.relative_velocity().z);
            }
            if let Some(i) = out.impact {
                self.impact_forecast = Some((i.worst_ratio, i.worst_joint + 1));
                self.impact_trip = i.trip;
            }
        }
        let first = |at: &mut Option<f64>, phase| {
            if out.phase == phase && at.is_none() {
                *at = Some(time);
            }
        };
        first(&mut self.contact_time, Phase::PostCatch);
        first(&mut self.hold_time, Phase::Hold);
        first(&mut self.fault_time, Phase::Fault);
        self.final_phase = out.phase;
    }
}

/// What `sim --ipc` adds: the data path's own figures.
#[derive(Debug, Clone, PartialEq)]
pub struct IpcFigures {
    /// The channels' service name prefix.
    pub prefix: String,
    /// Ticks the controller ran.
    pub ticks: usize,
    /// Controller tick (read channels, step, publish log), median, µs.
    pub tick_median_us: f64,
    /// Controller tick, max, µs.
    pub tick_max_us: f64,
    /// What the logger reported.
    pub logger: String,
}

/// What happened in a run; [`outcome`] decides it, `Display` says it in words.
#[derive(Debug, Clone, PartialEq)]
pub enum Outcome {
    /// The ball is on the plate and the catcher holds it; Hold from `hold_time`, s.
    Caught {
        /// When Hold was entered, s.
        hold_time: Option<f64>,
    },
    /// The ball is gone: off the plate and not above it, or on the floor.
    Dropped {
        /// When it last left the plate, s; `None`: it never touched the plate.
        left_plate: Option<f64>,
        /// When it hit the floor, s; `None`: not by the end of the run.
        floor: Option<f64>,
    },
    /// The robot's safety stopped the run.
    SafetyStop {
        /// When, s.
        time: f64,
        /// Why (the fixture's stop reason).
        reason: String,
    },
    /// The catcher went to Fault and holds where it was.
    ControllerFault {
        /// When, s.
        time: Option<f64>,
        /// Why, in words.
        reason: String,
        /// Whether the ball is on the plate at the end.
        ball_on_plate: bool,
    },
    /// The run ended before the catch did.
    Unfinished {
        /// The catcher's phase at the end.
        phase: Phase,
        /// The run's end, s.
        end_time: f64,
        /// Whether the ball is on the plate (else in the air above it).
        ball_on_plate: bool,
    },
}

impl Outcome {
    /// The outcome's machine name (the JSON's `outcome`).
    pub fn key(&self) -> &'static str {
        match self {
            Self::Caught { .. } => "caught",
            Self::Dropped { .. } => "dropped",
            Self::SafetyStop { .. } => "safety_stop",
            Self::ControllerFault { .. } => "controller_fault",
            Self::Unfinished { .. } => "unfinished",
        }
    }
}

impl fmt::Display for Outcome {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = |t: f64| format!("{} s", number(t, 2));
        match self {
            Self::Caught { hold_time: Some(t) } => write!(f, "caught and held (Hold at {})", s(*t)),
            Self::Caught { hold_time: None } => write!(f, "caught and held"),
            Self::Dropped { left_plate, floor } => {
                match left_plate {
                    Some(t) => write!(f, "dropped: ball left the plate at {}", s(*t))?,
                    None => write!(f, "dropped: ball missed the plate")?,
                }
                match floor {
                    Some(t) => write!(f, ", hit the floor at {}", s(*t)),
                    None => Ok(()),
                }
            }
            Self::SafetyStop { time, reason } => write!(f, "safety stop at {}: {reason}", s(*time)),
            Self::ControllerFault {
                time,
                reason,
                ball_on_plate,
            } => write!(
                f,
                "controller fault{} ({reason}): holding where it was, ball {} the plate",
                time.map_or_else(String::new, |t| format!(" at {}", s(t))),
                if *ball_on_plate { "on" } else { "not on" }
            ),
            Self::Unfinished {
                phase,
                end_time,
                ball_on_plate,
            } => write!(
                f,
                "still in {phase:?} at the end of the run ({}), ball {}",
                s(*end_time),
                if *ball_on_plate {
                    "on the plate"
                } else {
                    "in the air above the plate"
                }
            ),
        }
    }
}

/// What happened in a run, from how the plant ended, where the ball is and the catcher's
/// phase, in this order: a safety stop; a dropped ball (on the floor, or off the plate and not
/// above it); a controller fault; caught (ball on the plate, catcher in Hold); otherwise the
/// run ended before the catch did.
pub fn outcome(plant: &PlantReport, controller: &ControllerReport) -> Outcome {
    let dropped = |floor| Outcome::Dropped {
        left_plate: plant.ball_left_plate,
        floor,
    };
    match &plant.end {
        PlantEnd::Stopped(reason) => Outcome::SafetyStop {
            time: plant.end_time,
            reason: reason.clone(),
        },
        PlantEnd::BallOnFloor => dropped(Some(plant.end_time)),
        PlantEnd::Running if !plant.ball_on_plate && !plant.ball_above_plate => dropped(None),
        PlantEnd::Running if controller.final_phase == Phase::Fault => Outcome::ControllerFault {
            time: controller.fault_time,
            reason: controller
                .fault
                .map_or_else(|| "no reason recorded".to_owned(), fault_words),
            ball_on_plate: plant.ball_on_plate,
        },
        PlantEnd::Running if plant.ball_on_plate && controller.final_phase == Phase::Hold => {
            Outcome::Caught {
                hold_time: controller.hold_time,
            }
        }
        PlantEnd::Running => Outcome::Unfinished {
            phase: controller.final_phase,
            end_time: plant.end_time,
            ball_on_plate: plant.ball_on_plate,
        },
    }
}

/// A catcher status in words.
fn fault_words(status: Status) -> String {
    let ms = |s: f64| format!("{} ms", number(s * 1e3, 1));
    match status {
        Status::Nominal => "nominal".to_owned(),
        Status::Fault(reason) => match reason {
            FaultReason::Input(e) => format!("bad input: {e}"),
            FaultReason::TimeNotIncreasing { previous, now } => format!(
                "robot time did not increase ({} s after {} s)",
                number(now, 3),
                number(previous, 3)
            ),
            FaultReason::TimeGap { previous, now } => format!(
                "robot time jumped from {} s to {} s",
                number(previous, 3),
                number(now, 3)
            ),
            FaultReason::StaleWrench { age } => format!("stale wrench: {} old", ms(age)),
            FaultReason::StaleObject { age } => {
                format!("stale object information: {} old", ms(age))
            }
            FaultReason::Control(c) => format!("impedance law failed: {c:?}"),
        },
    }
}

/// `x` with `digits` decimals, never `-0`: a value that rounds to zero prints unsigned.
pub fn number(x: f64, digits: usize) -> String {
    let s = format!("{x:.digits$}");
    match s.strip_prefix('-') {
        Some(magnitude) if magnitude.chars().all(|c| c == '0' || c == '.') => magnitude.to_owned(),
        _ => s,
    }
}

/// [`number`] with its sign always shown (`+0.000` for zero, whatever its sign bit).
pub fn signed(x: f64, digits: usize) -> String {
    let s = number(x, digits);
    if s.starts_with('-') || !x.is_finite() {
        s
    } else {
        format!("+{s}")
    }
}

/// A table cell: `v` scaled, with `digits` decimals and `unit`; `—` when undefined.
fn cell(v: Option<f64>, scale: f64, digits: usize, unit: &str) -> String {
    match v {
        Some(x) if x.is_finite() => {
            let n = number(x * scale, digits);
            if unit.is_empty() {
                n
            } else {
                format!("{n} {unit}")
            }
        }
        _ => "—".to_owned(),
    }
}

/// A JSON number, `null` when undefined; `-0` is written as `0`.
fn json_number(v: Option<f64>) -> serde_json::Value {
    v.filter(|x| x.is_finite())
        .map_or(serde_json::Value::Null, |x| (x + 0.0).into())
}

/// Everything `softcatch sim` reports about a run, in process or through the channels.
#[derive(Debug, Clone, PartialEq)]
pub struct Report {
    /// The scenario.
    pub scenario: Scenario,
    /// The fixture's half.
    pub plant: PlantReport,
    /// The controller's half.
    pub controller: ControllerReport,
    /// Wall time of the run, s.
    pub wall_time: f64,
    /// The data path's figures of a `--ipc` run.
    pub ipc: Option<IpcFigures>,
    /// The collision thresholds the robot was given, from the impact forecast.
    pub collision: Option<ForecastThresholds>,
}

impl Report {
    /// What happened ([`outcome`]).
    pub fn outcome(&self) -> Outcome {
        outcome(&self.plant, &self.controller)
    }

    /// The report as one JSON object (the fields of `softcatch sim --json`).
    pub fn to_json(&self) -> serde_json::Value {
        let (p, c) = (&self.plant, &self.controller);
        let outcome = self.outcome();
        let mut v = serde_json::json!({
            "method": method_name(self.scenario.method),
            "height_m": self.scenario.height,
            "outcome": outcome.key(),
            "outcome_text": outcome.to_string(),
            "ball": self.scenario.ball.name(),
            "joints": self.scenario.joints.name(),
            "ft_filter": self.scenario.ft_filter.name(),
            "final_phase": format!("{:?}", c.final_phase),
            "fault": c.fault.map(|s| format!("{s:?}")),
            "predicted_rel_velocity_mps": json_number(c.predicted_relative_velocity),
            "impact_forecast_worst_ratio": json_number(c.impact_forecast.map(|f| f.0)),
            "impact_forecast_trip": c.impact_trip.as_ref().map(crate::thresholds::describe),
            "collision_thresholds": self.collision.map(|k| serde_json::json!({
                "joint_torque_nm": k.thresholds.joint_torque,
                "cartesian": k.thresholds.cartesian,
                "design_drop_height_m": k.design.height,
                "design_offset_m": k.design.offset,
                "margin": k.design.margin,
            })),
            "contact_declared_s": json_number(c.contact_time),
            "hold_s": json_number(c.hold_time),
            "wall_time_s": self.wall_time,
        });
        if let Some(map) = v.as_object_mut() {
            map.extend(p.json_fields());
        }
        if let (Some(ipc), Some(map)) = (&self.ipc, v.as_object_mut()) {
            map.insert("ipc_ticks".into(), ipc.ticks.into());
            map.insert(
                "controller_tick_median_us".into(),
                ipc.tick_median_us.into(),
            );
            map.insert("controller_tick_max_us".into(), ipc.tick_max_us.into());
            map.insert("logger".into(), ipc.logger.clone().into());
        }
        v
    }

    /// The report as a readable table: the scenario, then the outcome, then the figures.
    pub fn table(&self) -> String {
        let (p, c, sc) = (&self.plant, &self.controller, &self.scenario);
        let mut s = String::new();
        let _ = writeln!(
            s,
            "softcatch sim — {} catching a {} kg {} ball (r {} mm) dropped {} cm \
             (offset {}, {} m), {} joints, seed {}",
            method_name(sc.method),
            number(sc.ball_mass, 2),
            sc.ball.name(),
            number(sc.ball_radius * 1e3, 1),
            number(sc.height * 1e2, 0),
            signed(sc.offset_x, 3),
            signed(sc.offset_y, 3),
            sc.joints.name(),
            sc.seed
        );
        let safety_stop = match &p.end {
            PlantEnd::Stopped(reason) => format!("yes — {reason}"),
            _ => "no".to_owned(),
        };
        let plate_velocity = match p.plate_velocity_at_contact.filter(|v| v.is_finite()) {
            Some(v) => {
                let n = number(v, 2);
                let direction = if n.starts_with('-') {
                    " (down)"
                } else if n.chars().all(|c| c == '0' || c == '.') {
                    ""
                } else {
                    " (up)"
                };
                format!("{n} m/s{direction}")
            }
            None => "—".to_owned(),
        };
        let peaks = |peak: &[f64; JOINTS]| {
            let (joint, max) =
                peak.iter()
                    .enumerate()
                    .fold(
                        (0, f64::NEG_INFINITY),
                        |a, (i, &v)| if v > a.1 { (i, v) } else { a },
                    );
            format!(
                "{} (joint {}); all: {}",
                number(max, 2),
                joint + 1,
                peak.iter()
                    .map(|&x| number(x, 2))
                    .collect::<Vec<_>>()
                    .join(" ")
            )
        };
        let mut rows: Vec<(&str, String)> = vec![
            ("outcome", self.outcome().to_string()),
            ("safety stop", safety_stop),
            (
                "ball on plate at end",
                if p.ball_on_plate { "yes" } else { "no" }.to_owned(),
            ),
            ("F_max", cell(Some(p.f_max), 1.0, 1, "N")),
            ("LOI", cell(p.loi, 1.0, 2, "N·s")),
            ("DRI", cell(p.dri, 1.0, 3, "")),
            ("BTI (F_z ≥ 0)", cell(p.bti, 1e3, 0, "ms")),
            ("BTI (contact flag)", cell(p.bti_contact, 1e3, 0, "ms")),
            ("E", cell(p.energy, 1.0, 2, "J")),
            (
                "relative velocity at impact",
                format!(
                    "{} (planned {})",
                    cell(p.impact_relative_velocity, 1.0, 2, "m/s"),
                    cell(c.predicted_relative_velocity.map(f64::abs), 1.0, 2, "m/s")
                ),
            ),
            ("plate velocity at contact", plate_velocity),
            ("first contact", cell(p.contact_duration, 1e3, 0, "ms")),
            (
                "peak |τ_J|/τ_max (measured)",
                peaks(&p.peak_normalised_tau_j),
            ),
            (
                "peak |τ_c|/τ_max (set-point)",
                peaks(&p.peak_normalised_torque),
            ),
            ("settling time", cell(p.settling_time, 1.0, 3, "s")),
            ("wall time", cell(Some(self.wall_time), 1.0, 3, "s")),
        ];
        if let Some((ratio, joint)) = c.impact_forecast {
            rows.push((
                "impact forecast (pre-catch)",
                format!(
                    "τ_J up to {} of τ_max on joint {joint}{}",
                    number(ratio, 2),
                    match &c.impact_trip {
                        Some(t) => format!(" — would trip: {}", crate::thresholds::describe(t)),
                        None => String::new(),
                    }
                ),
            ));
        }
        if let Some(k) = &self.collision {
            rows.push(("reflexes", k.to_string()));
        }
        if let Some(ipc) = &self.ipc {
            rows.push((
                "channels",
                format!(
                    "{} (fixture, controller and logger in 3 processes)",
                    ipc.prefix
                ),
            ));
            rows.push((
                "controller tick",
                format!(
                    "{} ticks, median {} µs, max {} µs",
                    ipc.ticks,
                    number(ipc.tick_median_us, 1),
                    number(ipc.tick_max_us, 1)
                ),
            ));
            rows.push(("logger", ipc.logger.clone()));
        }
        for (k, v) in rows {
            let _ = writeln!(s, "  {k:<28} {v}");
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn caught_plant() -> PlantReport {
        PlantReport {
            end_time: 2.0,
            ball_above_plate: true,
            ball_on_plate: true,
            ..PlantReport::default()
        }
    }

    fn holding() -> ControllerReport {
        ControllerReport {
            final_phase: Phase::Hold,
            contact_time: Some(0.246),
            hold_time: Some(1.431),
            ..ControllerReport::default()
        }
    }

    #[test]
    fn a_ball_on_the_plate_with_the_catcher_holding_is_caught() {
        let o = outcome(&caught_plant(), &holding());
        assert_eq!(
            o,
            Outcome::Caught {
                hold_time: Some(1.431)
            }
        );
        assert_eq!(o.key(), "caught");
        assert_eq!(o.to_string(), "caught and held (Hold at 1.43 s)");
    }

    #[test]
    fn a_safety_stop_wins_over_everything_else() {
        let plant = PlantReport {
            end: PlantEnd::Stopped("joint 6 collision: external torque 81.2 Nm".into()),
            end_time: 0.3125,
            ..caught_plant()
        };
        let o = outcome(&plant, &holding());
        assert_eq!(o.key(), "safety_stop");
        assert_eq!(
            o.to_string(),
            "safety stop at 0.31 s: joint 6 collision: external torque 81.2 Nm"
        );
    }

    #[test]
    fn a_ball_on_the_floor_or_gone_from_the_plate_is_dropped() {
        let floor = PlantReport {
            end: PlantEnd::BallOnFloor,
            end_time: 0.803,
            ball_left_plate: Some(0.412),
            ball_above_plate: false,
            ball_on_plate: false,
            ..PlantReport::default()
        };
        let o = outcome(&floor, &holding());
        assert_eq!(o.key(), "dropped");
        assert_eq!(
            o.to_string(),
            "dropped: ball left the plate at 0.41 s, hit the floor at 0.80 s"
        );
        let gone = PlantReport {
            end: PlantEnd::Running,
            ..floor.clone()
        };
        assert_eq!(
            outcome(&gone, &holding()).to_string(),
            "dropped: ball left the plate at 0.41 s"
        );
        let missed = PlantReport {
            ball_left_plate: None,
            ..floor
        };
        let pre = ControllerReport {
            final_phase: Phase::PreCatch,
            ..ControllerReport::default()
        };
        assert_eq!(
            outcome(&missed, &pre).to_string(),
            "dropped: ball missed the plate, hit the floor at 0.80 s"
        );
    }

    #[test]
    fn a_faulted_catcher_is_a_controller_fault_unless_the_ball_is_gone() {
        let faulted = ControllerReport {
            final_phase: Phase::Fault,
            fault: Some(Status::Fault(FaultReason::StaleWrench { age: 0.0205 })),
            fault_time: Some(0.52),
            ..holding()
        };
        let o = outcome(&caught_plant(), &faulted);
        assert_eq!(o.key(), "controller_fault");
        assert_eq!(
            o.to_string(),
            "controller fault at 0.52 s (stale wrench: 20.5 ms old): holding where it was, \
             ball on the plate"
        );
        let gone = PlantReport {
            ball_on_plate: false,
            ball_above_plate: false,
            ball_left_plate: Some(0.6),
            ..caught_plant()
        };
        assert_eq!(outcome(&gone, &faulted).key(), "dropped");
    }

    #[test]
    fn a_run_that_ends_mid_catch_is_unfinished() {
        let bouncing = PlantReport {
            end_time: 0.3,
            ball_on_plate: false,
            ball_above_plate: true,
            ball_left_plate: Some(0.251),
            ..caught_plant()
        };
        let post = ControllerReport {
            final_phase: Phase::PostCatch,
            hold_time: None,
            ..holding()
        };
        let o = outcome(&bouncing, &post);
        assert_eq!(o.key(), "unfinished");
        assert_eq!(
            o.to_string(),
            "still in PostCatch at the end of the run (0.30 s), ball in the air above the plate"
        );
        // Holding with the ball in the air (bounced in Hold) is not a catch yet either.
        assert_eq!(outcome(&bouncing, &holding()).key(), "unfinished");
        // On the plate but not yet holding.
        let resting = PlantReport {
            end_time: 3.0,
            ..caught_plant()
        };
        assert_eq!(
            outcome(&resting, &post).to_string(),
            "still in PostCatch at the end of the run (3.00 s), ball on the plate"
        );
    }

    #[test]
    fn no_number_prints_as_minus_zero() {
        assert_eq!(number(-0.0, 0), "0");
        assert_eq!(number(-0.0004, 3), "0.000");
        assert_eq!(number(-0.0005001, 3), "-0.001");
        assert_eq!(number(-2.5, 1), "-2.5");
        assert_eq!(number(218.0, 0), "218");
        assert_eq!(signed(-0.0, 3), "+0.000");
        assert_eq!(signed(-0.01, 3), "-0.010");
        assert_eq!(signed(0.02, 3), "+0.020");
        assert_eq!(cell(Some(-0.0), 1e3, 0, "ms"), "0 ms");
        assert_eq!(cell(Some(0.183), 1.0, 3, ""), "0.183");
        assert_eq!(cell(None, 1.0, 3, "s"), "—");
        assert_eq!(json_number(Some(-0.0)).to_string(), "0.0");
    }

    #[test]
    fn the_table_has_no_minus_zero_and_leads_with_the_outcome() {
        let report = Report {
            scenario: Scenario {
                offset_x: -0.0,
                ..Scenario::default()
            },
            plant: PlantReport {
                bti: Some(-0.0),
                bti_contact: Some(0.0),
                plate_velocity_at_contact: Some(-0.0004),
                energy: Some(-1e-9),
                ..caught_plant()
            },
            controller: holding(),
            wall_time: 0.05,
            ipc: None,
            collision: None,
        };
        let table = report.table();
        println!("{table}");
        assert!(!table.contains("-0 ") && !table.contains("-0.0"), "{table}");
        let first = table.lines().nth(1).unwrap_or_default();
        assert_eq!(
            first,
            "  outcome                      caught and held (Hold at 1.43 s)"
        );
        assert!(
            table.contains("plate velocity at contact    0.00 m/s\n"),
            "{table}"
        );
        assert!(
            table.contains("BTI (F_z ≥ 0)                0 ms\n"),
            "{table}"
        );
    }
}
