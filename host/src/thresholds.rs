//! The robot's collision thresholds from the impact forecast, and the check of a drop before
//! its release.
//!
//! The reflexes compare the estimated external joint torques and EE wrench with the upper
//! collision thresholds. The catcher forecasts both for an impact ([`Catcher::forecast_impact`]:
//! the impulse through the object's contact law, `τ_ext_hat = Jᵀ·η·F`); on the fixture the
//! forecast meets the measured peaks within a few per cent (`tests/tests/impact_forecast.rs`).
//! So the thresholds are set from the forecast of the *design drop* — the heaviest impact the
//! catch is configured for: the object straight down from [`DesignDrop::height`] onto the plate
//! at rest (no velocity matching, the worst case of every method), at the centre and
//! [`DesignDrop::offset`] off it along both axes — times [`DesignDrop::margin`], and never below
//! the configured thresholds (the floor: the forecast raises them where the design drop needs
//! it, and keeps them where a sustained push must still trip them). A drop whose own forecast
//! would trip them is refused before its release ([`check_drop`]).

use std::fmt;

use nalgebra::Vector3;
use softcatch_core::catcher::{Catcher, ForecastTrip};
use softcatch_core::limits::CollisionThresholds;
use softcatch_core::predict::GRAVITY;
use softcatch_core::types::RobotState;

/// The largest drop the thresholds are set for.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DesignDrop {
    /// Drop height of the object's lowest point above the plate, m. Default 0.45.
    pub height: f64,
    /// Largest offset of the object from the plate centre along each horizontal axis, m.
    /// Default 0.03.
    pub offset: f64,
    /// Factor on the forecast peaks. Default 1.25: the forecast's error on the fixture
    /// (≤ 5 %) and a ±10 % error in the robot's mass model.
    pub margin: f64,
}

impl Default for DesignDrop {
    fn default() -> Self {
        Self {
            height: 0.45,
            offset: 0.03,
            margin: 1.25,
        }
    }
}

impl DesignDrop {
    /// Height and margin positive (margin ≥ 1), offset ≥ 0.
    pub fn validate(&self) -> Result<(), String> {
        let ok = |v: f64, lo: f64, hi: f64| v.is_finite() && (lo..=hi).contains(&v);
        if !ok(self.height, 1e-3, 10.0) {
            return Err(format!(
                "design_drop_height = {} (expected 0.001..10 m)",
                self.height
            ));
        }
        if !ok(self.offset, 0.0, 1.0) {
            return Err(format!("design_offset = {} (expected 0..1 m)", self.offset));
        }
        if !ok(self.margin, 1.0, 10.0) {
            return Err(format!("margin = {} (expected 1..10)", self.margin));
        }
        Ok(())
    }
}

/// Thresholds set from the forecast, with what they were set from.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ForecastThresholds {
    /// The thresholds to give the robot and the catcher.
    pub thresholds: CollisionThresholds,
    /// The design drop.
    pub design: DesignDrop,
    /// The object mass the catcher was told, kg.
    pub object_mass: f64,
    /// Forecast peaks over the design drop's impacts: joints (Nm) and EE wrench (N, Nm).
    pub peak_torque: [f64; 7],
    /// See `peak_torque`.
    pub peak_wrench: [f64; 6],
    /// Forecast peak contact force, N.
    pub peak_force: f64,
}

impl fmt::Display for ForecastThresholds {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let list = |v: &[f64]| {
            v.iter()
                .map(|x| format!("{x:.0}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        let d = &self.design;
        write!(
            f,
            "collision thresholds from the impact forecast ({:.2} kg from up to {:.2} m, up to \
             {:.1} cm off-centre, plate at rest: {:.0} N peak; x{:.2}): joints [{}] Nm, \
             Cartesian [{}] N/Nm",
            self.object_mass,
            d.height,
            d.offset * 100.0,
            self.peak_force,
            d.margin,
            list(&self.thresholds.joint_torque),
            list(&self.thresholds.cartesian),
        )
    }
}

/// The speed of an object falling from `height` (m) at rest, m/s.
fn fall_speed(height: f64) -> f64 {
    (2.0 * GRAVITY.norm() * height.max(0.0)).sqrt()
}

/// Thresholds for `catcher` on the arm in state `state` (at its catching pose): the design
/// drop's forecast peaks times the margin, at least `floor` (the configured thresholds).
pub fn from_forecast(
    catcher: &Catcher,
    state: &RobotState,
    design: &DesignDrop,
    floor: &CollisionThresholds,
) -> Result<ForecastThresholds, String> {
    design.validate()?;
    let v = Vector3::new(0.0, 0.0, -fall_speed(design.height));
    let o = design.offset;
    let offsets = [(0.0, 0.0), (o, o), (o, -o), (-o, o), (-o, -o)];
    let (mut torque, mut wrench, mut force) = ([0.0f64; 7], [0.0f64; 6], 0.0f64);
    for (x, y) in offsets {
        let f = catcher
            .forecast_impact(state, &v, &Vector3::new(x, y, 0.0))
            .ok_or("the impact forecast failed at the catching pose (singular arm or bad state)")?;
        for (t, p) in torque.iter_mut().zip(f.peak_torque.iter()) {
            *t = t.max(*p);
        }
        for (w, p) in wrench.iter_mut().zip(f.peak_wrench.iter()) {
            *w = w.max(*p);
        }
        force = force.max(f.peak_force);
    }
    let mut thresholds = *floor;
    for (t, p) in thresholds.joint_torque.iter_mut().zip(&torque) {
        *t = t.max(design.margin * p);
    }
    for (t, p) in thresholds.cartesian.iter_mut().zip(&wrench) {
        *t = t.max(design.margin * p);
    }
    Ok(ForecastThresholds {
        thresholds,
        design: *design,
        object_mass: catcher.config().object.object_mass,
        peak_torque: torque,
        peak_wrench: wrench,
        peak_force: force,
    })
}

/// The collision rule the drop of an object from `height` (m) at `offset` (m, horizontal)
/// from the plate centre would trip with the plate at rest, against the thresholds the
/// catcher was told; `None` if it trips none. The measured-torque forecast is not a reason to
/// refuse: it bounds τ_J from above by a factor of up to 2 on the fixture's wrist joints.
pub fn check_drop(
    catcher: &Catcher,
    state: &RobotState,
    height: f64,
    offset: (f64, f64),
) -> Option<ForecastTrip> {
    let v = Vector3::new(0.0, 0.0, -fall_speed(height));
    let f = catcher.forecast_impact(state, &v, &Vector3::new(offset.0, offset.1, 0.0))?;
    f.trip
        .filter(|t| !matches!(t, ForecastTrip::MeasuredTorque { .. }))
}

/// One line naming a forecast trip.
pub fn describe(trip: &ForecastTrip) -> String {
    const AXES: [&str; 6] = ["Fx", "Fy", "Fz", "Mx", "My", "Mz"];
    match *trip {
        ForecastTrip::MeasuredTorque {
            joint,
            value,
            limit,
        } => format!(
            "joint {} measured torque tau_J {value:.1} Nm over tau_max {limit:.1}",
            joint + 1
        ),
        ForecastTrip::JointCollision {
            joint,
            value,
            threshold,
        } => format!(
            "joint {} external torque {value:.1} Nm over its collision threshold {threshold:.1}",
            joint + 1
        ),
        ForecastTrip::CartesianCollision {
            axis,
            value,
            threshold,
        } => format!(
            "Cartesian {} = {value:.1} over its collision threshold {threshold:.1}",
            AXES.get(axis).copied().unwrap_or("?")
        ),
    }
}
