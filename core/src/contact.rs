//! Contact detection from the wrist force/torque sensor, with the plate's own inertial load
//! removed (DESIGN §1: the post-catch phase starts when |F| exceeds 3 N).
//!
//! A tared sensor between flange and plate reads, in its own frame `S`, the change since the
//! tare of the force the plate exerts on it: the object's push, the plate's weight and the
//! plate's inertial reaction −m·a. With the plate's mass m, the acceleration a of its centre
//! of mass and the orientation R₀ at which the sensor was tared (at rest), the force the object
//! exerts on the plate, in `O`, is
//!
//! ```text
//! F_c = R·F_s + m·[(R·R₀ᵀ − I)·g + a]          R = orientation of S in O
//! ```
//!
//! so a plate that accelerates with the robot, or tilts, does not trigger contact. The
//! acceleration is the backward difference of the centre-of-mass velocity v + ω × (R·r)
//! over the last tick (the robot gives velocities, not accelerations). Torque commands are
//! held for the whole tick, so the acceleration is nearly constant within a tick and jumps
//! between ticks: the difference over the last tick is the acceleration under the command the
//! sensor sample at its end also saw. A second-order difference mixes in the previous command
//! and did worse on the fixture (0.66 N against 0.24 N of residual on an 8 cm step at
//! 750 N/m). Call [`ContactDetector::update`] every tick, the first one included, so that the
//! history starts at rest.
//!
//! The sensor's axes are taken to be those of the EE frame (as on the fixture and in the
//! paper's setup, a sensor mounted coaxially under the plate); a rotated mount must be rotated
//! by the caller.

use nalgebra::{UnitQuaternion, Vector3};

use crate::error::{InputError, all_finite, finite, positive};
use crate::predict::GRAVITY;
use crate::types::{RobotState, Wrench};

/// What the sensor weighs and how contact is declared.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactConfig {
    /// Mass beyond the sensing face (the plate), kg. Default 0.35 (the fixture's plate).
    pub plate_mass: f64,
    /// The plate's centre of mass in the EE frame, m. Default (0, 0, −0.004): the middle of
    /// the fixture's 8 mm plate below its top face.
    pub plate_com: Vector3<f64>,
    /// Contact is declared when |F_c| exceeds this, N. Default 3 (paper §IV).
    pub threshold: f64,
    /// Gravity in `O`, m/s². Default [`GRAVITY`].
    pub gravity: Vector3<f64>,
}

impl Default for ContactConfig {
    fn default() -> Self {
        Self {
            plate_mass: 0.35,
            plate_com: Vector3::new(0.0, 0.0, -0.004),
            threshold: 3.0,
            gravity: GRAVITY,
        }
    }
}

impl ContactConfig {
    /// Mass non-negative, threshold positive, vectors finite; the error names the field.
    pub fn validate(&self) -> Result<(), InputError> {
        crate::error::in_range("contact.plate_mass", self.plate_mass, 0.0, 100.0)?;
        all_finite("contact.plate_com", self.plate_com.iter())?;
        positive("contact.threshold", self.threshold)?;
        all_finite("contact.gravity", self.gravity.iter())?;
        Ok(())
    }
}

/// How an update went.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum ContactStatus {
    /// The estimate used a fresh acceleration.
    #[default]
    Estimated,
    /// First update, or time did not advance: the acceleration was taken as zero.
    NoAcceleration,
    /// The wrench or the state was not finite: no estimate, no contact.
    InvalidInput(InputError),
}

/// One update's result.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ContactEstimate {
    /// Force the object exerts on the plate, in `O`, N (zero on invalid input).
    pub force: Vector3<f64>,
    /// The plate's inertial and tilt correction m·[(R·R₀ᵀ − I)·g + a] that was added, N.
    pub correction: Vector3<f64>,
    /// |force| > threshold.
    pub in_contact: bool,
    /// How the update went.
    pub status: ContactStatus,
}

/// The contact detector: the tare orientation and the last centre-of-mass velocity.
#[derive(Debug, Clone)]
pub struct ContactDetector {
    config: ContactConfig,
    tare: UnitQuaternion<f64>,
    last: Option<(f64, Vector3<f64>)>,
}

impl ContactDetector {
    /// A detector whose sensor was tared at rest with the EE at orientation `tare`.
    pub fn new(config: ContactConfig, tare: UnitQuaternion<f64>) -> Result<Self, InputError> {
        config.validate()?;
        if !tare.coords.iter().all(|x| x.is_finite()) {
            return Err(InputError::NonFinite {
                field: "contact.tare",
            });
        }
        Ok(Self {
            config,
            tare,
            last: None,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &ContactConfig {
        &self.config
    }

    /// Forgets the last velocity (e.g. after a gap in the data).
    pub fn reset(&mut self) {
        self.last = None;
    }

    /// Estimates the contact force from the robot state and the sensor sample `wrench` (sensor
    /// frame, bias removed) taken at the state's time.
    pub fn update(&mut self, state: &RobotState, wrench: &Wrench) -> ContactEstimate {
        if let Err(e) = Self::check(state, wrench) {
            self.reset();
            return ContactEstimate {
                status: ContactStatus::InvalidInput(e),
                ..ContactEstimate::default()
            };
        }
        let rotation = state.ee_pose.orientation;
        let twist = state.ee_twist();
        let lever = rotation * self.config.plate_com;
        let com_velocity = twist.linear + twist.angular.cross(&lever);
        let (accel, status) = match self.last {
            Some((t, v)) if state.time > t => (
                (com_velocity - v) / (state.time - t),
                ContactStatus::Estimated,
            ),
            _ => (Vector3::zeros(), ContactStatus::NoAcceleration),
        };
        self.last = Some((state.time, com_velocity));
        let g = self.config.gravity;
        let tilt = (rotation * self.tare.inverse()) * g - g;
        let correction = (tilt + accel) * self.config.plate_mass;
        let force = rotation * wrench.force + correction;
        ContactEstimate {
            force,
            correction,
            in_contact: force.norm() > self.config.threshold,
            status,
        }
    }

    fn check(state: &RobotState, wrench: &Wrench) -> Result<(), InputError> {
        finite("robot_state.time", state.time)?;
        if !state.ee_pose.is_finite() {
            return Err(InputError::NonFinite {
                field: "robot_state.ee_pose",
            });
        }
        all_finite("robot_state.jacobian", state.jacobian.iter())?;
        all_finite("robot_state.dq", state.dq.iter())?;
        all_finite("wrench.force", wrench.force.iter())?;
        Ok(())
    }
}
