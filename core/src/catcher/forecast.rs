//! The impact forecast: each plan's catching point (for `FpIc`, the object's predicted arrival
//! at the plate with the plate at rest) goes through the impact model ([`crate::impact`]) with
//! the current J and M: the closing speed, impulse, peak force and peak joint torques for
//! [`CatcherConfig::impact_duration`] and a half-sine pulse. [`TickOutput::impact`] carries it,
//! and flags a catch whose impact torque alone would exceed τ_max on some joint. Before contact
//! its joint-velocity jump is kept free of the joint-speed bound (`joint_speed`).
//!
//! [`CatcherConfig::impact_duration`]: super::CatcherConfig::impact_duration
//! [`TickOutput::impact`]: super::TickOutput::impact

use nalgebra::Vector3;

use crate::impact::{ContactNormal, PulseShape, predict_impact};
use crate::predict::Crossing;
use crate::types::{RobotState, Vector7};

use super::Catcher;

/// The impact model's forecast for the planned (or, for `FpIc`, the expected) contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImpactForecast {
    /// Closing speed along the plate normal (object towards plate), m/s.
    pub closing_speed: f64,
    /// Impulse exchanged, N·s.
    pub impulse: f64,
    /// Peak contact force for [`CatcherConfig::impact_duration`] (half-sine pulse), N.
    ///
    /// [`CatcherConfig::impact_duration`]: super::CatcherConfig::impact_duration
    pub peak_force: f64,
    /// Peak joint torques of the impact alone, |τ_i|, Nm.
    pub peak_torque: Vector7,
    /// Joint-velocity jump of the impact Δq̇, rad/s (the impact model's −M⁻¹Jᵀη·impulse).
    pub joint_velocity_change: Vector7,
    /// Largest |τ_i| / τ_max,i over the joints.
    pub worst_ratio: f64,
    /// The joint (0-based) of `worst_ratio`.
    pub worst_joint: usize,
    /// Some joint's impact torque alone exceeds τ_max.
    pub exceeds_torque_limit: bool,
}

impl Catcher {
    /// The impact forecast for an object arriving at `relative` velocity (object minus plate,
    /// m/s) on the plate as it is now (normal: the EE z axis), `offset` (m, in `O`) from the
    /// plate centre: an off-centre impact also turns the plate, and the joints with it.
    pub(super) fn forecast(
        &self,
        s: &RobotState,
        relative: &Vector3<f64>,
        offset: &Vector3<f64>,
    ) -> Option<ImpactForecast> {
        let normal = s.ee_pose.orientation * Vector3::z();
        // The contact point lies in the plate's surface, below the object's centre.
        let lever = offset - normal * normal.dot(offset);
        let contact = ContactNormal::new(normal, lever).ok()?;
        let impact = predict_impact(
            &self.config.object,
            &s.jacobian,
            &s.mass,
            &Vector7::zeros(),
            &contact,
            relative,
        )
        .ok()?;
        let duration = self.config.impact_duration;
        let shape = PulseShape::HalfSine;
        let peak_force = impact.peak_force(duration, shape).ok()?;
        let peak_torque = impact.peak_joint_torques(duration, shape).ok()?.abs();
        let limit = self.config.controller.limits.joint.tau_max;
        let (worst_joint, worst_ratio) = peak_torque
            .iter()
            .zip(&limit)
            .map(|(t, m)| t / m)
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (i, r)| if r > best.1 { (i, r) } else { best },
            );
        Some(ImpactForecast {
            closing_speed: impact.closing_speed,
            impulse: impact.impulse,
            peak_force,
            peak_torque,
            joint_velocity_change: impact.joint_velocity_change,
            worst_ratio,
            worst_joint,
            exceeds_torque_limit: worst_ratio > 1.0,
        })
    }

    /// The forecast for the plate held where it is (`FpIc`): the object's predicted velocity
    /// when its lowest point reaches the plate.
    pub(super) fn forecast_at_rest(&self, s: &RobotState) -> Option<ImpactForecast> {
        let o = self.last_object?;
        let height = s.ee_pose.position.z + self.config.planner.object_radius;
        let t = o.ballistic.time_to_height(height, Crossing::Descending)?;
        let arrival = o.ballistic.state_at(t);
        self.forecast(
            s,
            &arrival.velocity,
            &(arrival.position - s.ee_pose.position),
        )
    }
}
