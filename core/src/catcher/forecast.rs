//! The impact forecast: each plan's catching point (for `FpIc`, the object's predicted arrival
//! at the plate with the plate at rest) goes through the impact model ([`crate::impact`]) with
//! the current J and M, and its impulse through the contact law and the joints
//! ([`crate::shock`]): the peak force, the joint torques and EE wrench the robot's collision
//! estimate reads (`τ_ext_hat = Jᵀ·η·F`, `F_ext_hat = η·F`), and the measured torques τ_J the
//! joints' springs pass. [`TickOutput::impact`] carries it, with the first rule it would trip
//! ([`ForecastTrip`]) against the thresholds the robot was given and τ_max. Before contact its
//! joint-velocity jump is kept free of the joint-speed bound (`joint_speed`).
//!
//! [`TickOutput::impact`]: super::TickOutput::impact

use nalgebra::Vector3;

use crate::impact::{ContactNormal, PulseShape, predict_impact};
use crate::predict::Crossing;
use crate::types::{JOINTS, Matrix7, RobotState, Vector6, Vector7};

use super::{Catcher, Phase};
use crate::limits::CollisionThresholds;

/// A robot rule the forecast impact would break, the first found in this order: the joint
/// collision thresholds, the Cartesian ones (both forecast within a few per cent on the
/// fixture), the measured torque τ_J against τ_max (an upper bound, up to 2× on the wrist).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ForecastTrip {
    /// `tau_J_range_violation`: |τ_J| would exceed τ_max on `joint` (0-based).
    MeasuredTorque {
        /// Joint, 0-based.
        joint: usize,
        /// Forecast |τ_J|, Nm.
        value: f64,
        /// τ_max, Nm.
        limit: f64,
    },
    /// `joint_reflex`: the external-torque estimate would exceed the threshold on `joint`.
    JointCollision {
        /// Joint, 0-based.
        joint: usize,
        /// Forecast |τ_ext_hat|, Nm.
        value: f64,
        /// Its threshold, Nm.
        threshold: f64,
    },
    /// `cartesian_reflex`: the external-wrench estimate would exceed the threshold on `axis`
    /// (`[Fx, Fy, Fz, Mx, My, Mz]`).
    CartesianCollision {
        /// Component, 0-based.
        axis: usize,
        /// Forecast |F_ext_hat| component, N or Nm.
        value: f64,
        /// Its threshold.
        threshold: f64,
    },
}

/// The impact model's forecast for the planned (or, for `FpIc`, the expected) contact.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImpactForecast {
    /// Closing speed along the plate normal (object towards plate), m/s.
    pub closing_speed: f64,
    /// Impulse exchanged, N·s.
    pub impulse: f64,
    /// Peak contact force, N: from the contact law if configured, else a half-sine of
    /// [`CatcherConfig::impact_duration`].
    ///
    /// [`CatcherConfig::impact_duration`]: super::CatcherConfig::impact_duration
    pub peak_force: f64,
    /// Duration of the half-sine with this peak and impulse, s.
    pub duration: f64,
    /// Peak joint torques of the impact alone, |τ_i|, Nm: what `tau_ext_hat` reads.
    pub peak_torque: Vector7,
    /// Peak EE wrench of the impact, |component|, N and Nm: what `O_F_ext_hat_K` reads.
    pub peak_wrench: Vector6,
    /// Peak measured joint torques |τ_J| during and after the impact, Nm: today's |τ_J| plus
    /// the joints' spring response (rigid joints: the rotors' share of the impact torque).
    pub peak_tau_j: Vector7,
    /// Joint-velocity jump of the impact Δq̇, rad/s (the impact model's −M⁻¹Jᵀη·impulse).
    pub joint_velocity_change: Vector7,
    /// Largest |τ_J| / τ_max over the joints.
    pub worst_ratio: f64,
    /// The joint (0-based) of `worst_ratio`.
    pub worst_joint: usize,
    /// Some joint's forecast |τ_J| exceeds τ_max.
    pub exceeds_torque_limit: bool,
    /// The first robot rule the impact would trip, if any.
    pub trip: Option<ForecastTrip>,
}

impl Catcher {
    /// The impact forecast of an object arriving at `relative` velocity (object minus plate,
    /// m/s, in `O`) `offset` (m) from the plate centre on the arm in state `s`, as the catcher
    /// makes it in flight: for a host that sets the robot's collision thresholds or checks a
    /// drop before it releases the object. `None` if an input is unusable.
    pub fn forecast_impact(
        &self,
        s: &RobotState,
        relative: &Vector3<f64>,
        offset: &Vector3<f64>,
    ) -> Option<ImpactForecast> {
        self.forecast(s, relative, offset)
    }

    /// Tells the catcher the collision thresholds the robot was given (its forecasts' trips
    /// compare with them). Refused (`false`) unless Idle or if a threshold is not positive.
    pub fn set_collision_thresholds(&mut self, thresholds: CollisionThresholds) -> bool {
        if self.phase != Phase::Idle || thresholds.validate().is_err() {
            return false;
        }
        self.config.collision = thresholds;
        true
    }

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
        let (peak_force, duration) = match &self.impact_response {
            Some(r) => {
                let f = r.peak_force(impact.effective_mass, impact.closing_speed);
                // The half-sine of this peak and the impulse (for the joints' response).
                let t = if f > 0.0 {
                    PulseShape::HalfSine.peak_factor() * impact.impulse / f
                } else {
                    self.config.impact_duration
                };
                (f, t)
            }
            None => {
                let t = self.config.impact_duration;
                (impact.peak_force(t, PulseShape::HalfSine).ok()?, t)
            }
        };
        let eta = contact.as_vector();
        let load = s.jacobian.transpose() * eta * peak_force;
        let peak_torque = load.abs();
        let peak_wrench = (eta * peak_force).abs();
        let peak_tau_j = self.forecast_tau_j(s, &load, duration)?;
        let limits = &self.config.controller.limits.joint;
        let (worst_joint, worst_ratio) = peak_tau_j
            .iter()
            .zip(&limits.tau_max)
            .map(|(t, m)| t / m)
            .enumerate()
            .fold(
                (0, 0.0),
                |best, (i, r)| if r > best.1 { (i, r) } else { best },
            );
        let k = &self.config.collision;
        let trip = first_over(peak_torque.as_slice(), &k.joint_torque)
            .map(|(joint, value, threshold)| ForecastTrip::JointCollision {
                joint,
                value,
                threshold,
            })
            .or_else(|| {
                first_over(peak_wrench.as_slice(), &k.cartesian).map(|(axis, value, threshold)| {
                    ForecastTrip::CartesianCollision {
                        axis,
                        value,
                        threshold,
                    }
                })
            })
            .or_else(|| {
                first_over(peak_tau_j.as_slice(), &limits.tau_max).map(|(joint, value, limit)| {
                    ForecastTrip::MeasuredTorque {
                        joint,
                        value,
                        limit,
                    }
                })
            });
        Some(ImpactForecast {
            closing_speed: impact.closing_speed,
            impulse: impact.impulse,
            peak_force,
            duration,
            peak_torque,
            peak_wrench,
            peak_tau_j,
            joint_velocity_change: impact.joint_velocity_change,
            worst_ratio,
            worst_joint,
            exceeds_torque_limit: worst_ratio > 1.0,
            trip,
        })
    }

    /// |τ_J| now plus each joint's spring response to the half-sine `load` (peak joint
    /// torques, Nm) of `duration` s, on the link inertia 1/(M⁻¹)ᵢᵢ (`crate::shock`). Rigid
    /// joints pass the rotors' share of it, B'/(I + B'), at the default rotor inertias.
    fn forecast_tau_j(&self, s: &RobotState, load: &Vector7, duration: f64) -> Option<Vector7> {
        let minv_diag = inverse_diagonal(&s.mass)?;
        let inertia: [f64; JOINTS] = core::array::from_fn(|i| 1.0 / minv_diag[i]);
        let load: [f64; JOINTS] = core::array::from_fn(|i| load[i]);
        let spring = match &self.config.joint_elasticity {
            Some(j) => j.peak_spring_torques(&inertia, &load, duration),
            None => {
                let rotors = crate::shock::JointElasticity::default();
                core::array::from_fn(|i| rotors.rigid_share(i, inertia[i], load[i]))
            }
        };
        let out = Vector7::from_fn(|i, _| libm::fabs(s.tau_j[i]) + spring[i]);
        out.iter().all(|x| x.is_finite()).then_some(out)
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

/// The diagonal of M⁻¹ (positive for an SPD M), or `None` if M is not SPD.
fn inverse_diagonal(mass: &Matrix7) -> Option<Vector7> {
    let sym = (mass + mass.transpose()) * 0.5;
    let chol = sym.cholesky()?;
    let mut d = Vector7::zeros();
    for i in 0..JOINTS {
        let mut e = Vector7::zeros();
        e[i] = 1.0;
        d[i] = chol.solve(&e)[i];
    }
    d.iter().all(|x| *x > 0.0 && x.is_finite()).then_some(d)
}

/// The first index whose value exceeds its bound, with both.
fn first_over(values: &[f64], bounds: &[f64]) -> Option<(usize, f64, f64)> {
    values
        .iter()
        .zip(bounds)
        .enumerate()
        .find(|(_, (v, b))| **v > **b)
        .map(|(i, (v, b))| (i, *v, *b))
}
