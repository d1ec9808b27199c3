//! The failure taxonomy: what a run's report says happened, as a cause with a machine name
//! (`dropped/impact/bounced_off`, `safety_stop/joint_collision_j3`, …), and the Wilson score
//! interval of a success rate.

use softcatch_core::catcher::{FaultReason, Phase, Status};
use softcatch_core::limits::LimitKind;
use softcatch_fixtures::RunStatus;
use softcatch_fixtures::safety::StopReason;

use crate::sim::{Outcome, SimRun, outcome};

/// Above this speed relative to the plate at the end, m/s, a ball on the plate is still
/// rolling: it would leave during a long hold, so the run does not count as a catch.
pub const ROLLING_SPEED: f64 = 0.01;

/// When a dropped ball left the plate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropWhen {
    /// It never touched the plate.
    NeverTouched,
    /// Before Hold: in the impact or its bounces.
    Impact,
    /// After the catcher entered Hold.
    Hold,
}

/// What happened in a run, for the taxonomy.
#[derive(Debug, Clone, PartialEq)]
pub enum Cause {
    /// Caught and held, the ball at rest on the plate.
    Caught,
    /// The ball is on the plate in Hold but still moving relative to it.
    RollingAtEnd,
    /// The ball is gone: when, and whether it went over the edge (rolled or slid off) rather
    /// than bouncing off the face.
    Dropped {
        /// When it left.
        when: DropWhen,
        /// Over the edge (else bounced off).
        over_edge: bool,
    },
    /// The robot's safety stopped the run; the rule's name.
    SafetyStop(String),
    /// The catcher faulted; the reason's name.
    ControllerFault(&'static str),
    /// The run ended before the catch did; the catcher's phase then.
    Unfinished(Phase),
    /// The drop was not released: its impact forecast trips the thresholds set from the
    /// design drop (`crate::thresholds`).
    Refused,
}

impl Cause {
    /// The cause's machine name (the CSV's `cause`, the JSON's `failures` keys).
    pub fn key(&self) -> String {
        match self {
            Self::Caught => "caught".into(),
            Self::RollingAtEnd => "rolling_at_end".into(),
            Self::Dropped { when, over_edge } => {
                let how = if *over_edge {
                    "rolled_off"
                } else {
                    "bounced_off"
                };
                match when {
                    DropWhen::NeverTouched => "dropped/never_touched".into(),
                    DropWhen::Impact => format!("dropped/impact/{how}"),
                    DropWhen::Hold => format!("dropped/hold/{how}"),
                }
            }
            Self::SafetyStop(rule) => format!("safety_stop/{rule}"),
            Self::ControllerFault(reason) => format!("controller_fault/{reason}"),
            Self::Unfinished(phase) => {
                format!("unfinished/{}", format!("{phase:?}").to_lowercase())
            }
            Self::Refused => "refused_before_release".into(),
        }
    }

    /// Whether the run is a catch.
    pub fn caught(&self) -> bool {
        *self == Self::Caught
    }
}

/// The rule's name of a stop reason: `joint_collision_j3`, `cartesian_collision_fz`,
/// `measured_torque_j6`, `joint_velocity_limit_j4`, `joint_torque_rate_limit_j1`, ….
pub fn stop_rule(reason: &StopReason) -> String {
    const AXES: [&str; 6] = ["fx", "fy", "fz", "mx", "my", "mz"];
    match reason {
        StopReason::Limit(v) => {
            let kind = match v.kind {
                LimitKind::Position => "position",
                LimitKind::Velocity => "velocity",
                LimitKind::Torque => "torque",
                LimitKind::TorqueRate => "torque_rate",
            };
            format!("joint_{kind}_limit_j{}", v.joint + 1)
        }
        StopReason::JointCollision { joint, .. } => format!("joint_collision_j{}", joint + 1),
        StopReason::CartesianCollision { axis, .. } => format!(
            "cartesian_collision_{}",
            AXES.get(*axis).copied().unwrap_or("?")
        ),
        StopReason::MeasuredTorque { joint, .. } => format!("measured_torque_j{}", joint + 1),
        StopReason::CommunicationLost { .. } => "communication_lost".into(),
        StopReason::SimulationDiverged => "simulation_diverged".into(),
    }
}

/// The name of a controller fault.
pub fn fault_name(status: Option<Status>) -> &'static str {
    match status {
        Some(Status::Fault(reason)) => match reason {
            FaultReason::Input(_) => "bad_input",
            FaultReason::TimeNotIncreasing { .. } => "time_not_increasing",
            FaultReason::TimeGap { .. } => "time_gap",
            FaultReason::StaleWrench { .. } => "stale_wrench",
            FaultReason::StaleObject { .. } => "stale_object",
            FaultReason::Control(_) => "control",
        },
        _ => "unknown",
    }
}

/// The cause of `run`: the report's [`outcome`], refined by when and how a dropped ball left
/// and by whether a held ball is still rolling.
pub fn classify(run: &SimRun) -> Cause {
    match outcome(&run.plant, &run.controller) {
        Outcome::SafetyStop { .. } => match run.run_status {
            RunStatus::Stopped(reason) => Cause::SafetyStop(stop_rule(&reason)),
            _ => Cause::SafetyStop("unknown".into()),
        },
        Outcome::Dropped { left_plate, .. } => {
            let when = match (left_plate, run.controller.hold_time) {
                (None, _) => DropWhen::NeverTouched,
                (Some(left), Some(hold)) if left >= hold => DropWhen::Hold,
                _ => DropWhen::Impact,
            };
            Cause::Dropped {
                when,
                over_edge: run.departure.is_some_and(|d| d.over_edge),
            }
        }
        Outcome::ControllerFault { .. } => Cause::ControllerFault(fault_name(run.controller.fault)),
        Outcome::Caught { .. } if run.end_slip_speed > ROLLING_SPEED => Cause::RollingAtEnd,
        Outcome::Caught { .. } => Cause::Caught,
        Outcome::Unfinished { phase, .. } => Cause::Unfinished(phase),
    }
}

/// The Wilson score interval of `successes` in `n` trials at 95 % (z = 1.959964), as
/// (low, high); (0, 1) for no trials.
pub fn wilson(successes: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    const Z: f64 = 1.959_963_984_540_054;
    let (k, n) = (successes as f64, n as f64);
    let p = k / n;
    let z2 = Z * Z;
    let centre = (p + z2 / (2.0 * n)) / (1.0 + z2 / n);
    let half = Z / (1.0 + z2 / n) * (p * (1.0 - p) / n + z2 / (4.0 * n * n)).sqrt();
    // At 0 and n successes the bound is exactly 0 (1); rounding would leave ±1e-18.
    let lo = if successes == 0 {
        0.0
    } else {
        (centre - half).max(0.0)
    };
    let hi = if successes as f64 == n {
        1.0
    } else {
        (centre + half).min(1.0)
    };
    (lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// References by hand from the score interval
    /// (p̂ + z²/2n ± z·√(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n), z = 1.959964, z² = 3.841459;
    /// statsmodels `proportion_confint(k, n, method="wilson")` gives the same.
    #[test]
    fn wilson_matches_hand_computed_references() {
        let close = |a: (f64, f64), b: (f64, f64)| {
            assert!(
                (a.0 - b.0).abs() < 1e-6 && (a.1 - b.1).abs() < 1e-6,
                "{a:?} vs {b:?}"
            );
        };
        // 0/10: centre = (0 + 0.192073)/1.384146 = 0.138766, half the same: [0, 0.277533].
        close(wilson(0, 10), (0.0, 0.277_533));
        // 10/10: the mirror image: [0.722467, 1].
        close(wilson(10, 10), (0.722_467, 1.0));
        // 5/10: centre 0.5; half = 1.959964·√(0.025 + 0.009604)/1.384146
        // = 1.416011·0.186021 = 0.263407.
        close(wilson(5, 10), (0.236_593, 0.763_407));
        assert_eq!(wilson(0, 0), (0.0, 1.0));
    }
}
