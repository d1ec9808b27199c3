//! After contact: keeping a caught object on the plate.
//!
//! A ball resting on a flat plate is neutrally stable at best: any residual speed carries it to
//! the edge, and the plate's compliance makes it worse — the ball's moment about the plate
//! centre tilts the plate (110 Nm/rad against 0.25 Nm for a 0.5 kg ball 5 cm out: 0.13°),
//! which rolls the ball further out, which tilts the plate more. On the fixture a centred
//! 27 cm catch left the plate 3.2 s after the drop this way.
//!
//! From the contact trigger on (PostCatch and Hold) the plate is therefore steered, as a
//! ball-and-plate balancer:
//! - **where the ball is**: its contact point follows from the wrist wrench (the centre of
//!   pressure: the moment about the sensing frame divided by the normal force, with the
//!   tangential force's lever over the plate's thickness), read only while the normal load is
//!   that of a resting object — at least [`LevelConfig::min_load_fraction`] and at most twice
//!   its weight (an impact or a bounce gives no reading; after 50 ms without one the plate
//!   returns to level);
//! - **how it moves**: a two-state observer per horizontal axis (position, velocity) driven by
//!   the rolling acceleration the *measured* plate tilt gives, `a = k·g_t` with `g_t` gravity's
//!   component in the plate and `k` [`LevelConfig::rolling_factor`] (5/7 for a solid sphere
//!   rolling without slip);
//! - **where to tilt**: the acceleration `−ω²x̂ − 2ζω·v̂` towards the plate centre, as a tilt
//!   of the level plate (gravity's level, not the initial orientation), within
//!   [`LevelConfig::max_tilt`];
//! - **holding that tilt under the load**: the ball's measured moment about the plate centre,
//!   divided by the rotational stiffness, is fed forward into the desired orientation so the
//!   impedance's sag is cancelled before it happens, and an integral of the measured tilt error
//!   ([`LevelConfig::integral_rate`]) removes what the model of the arm leaves (gravity model
//!   errors, friction). The sum moves the desired orientation by at most
//!   [`LevelConfig::max_tilt_rate`].
//!
//! Yaw is left as the initial orientation has it. Everything is fixed-size and bounded per
//! tick.

use nalgebra::{UnitQuaternion, Vector2, Vector3};

use crate::error::{InputError, in_range, positive};
use crate::types::{RobotState, Wrench};

/// Standard gravity, m/s².
const GRAVITY: f64 = 9.806_65;
/// A normal load above this multiple of the object's weight is an impact, not a resting object.
const MAX_LOAD: f64 = 2.0;
/// Without a contact-point reading for this long (a bounce, a lifted object) the plate returns
/// to level, s.
const READING_TIMEOUT: f64 = 0.05;

/// Settings of the Hold phase's plate levelling and object centring (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LevelConfig {
    /// Whether the plate is steered after contact (`false`: it keeps the initial orientation).
    /// Default `true`.
    pub enabled: bool,
    /// Natural frequency of the centring loop, rad/s. Default 2.5: a ball 5 cm out returns in
    /// about 2 s with a peak tilt of 1.3°, well below the observer's bandwidth.
    pub frequency: f64,
    /// Damping ratio of the centring loop. Default 1.
    pub damping_ratio: f64,
    /// Bandwidth of the position/velocity observer, rad/s (critically damped). Default 5.
    pub observer_frequency: f64,
    /// Largest tilt away from level, rad. Default 0.05 (2.9°).
    pub max_tilt: f64,
    /// Largest rate of change of the commanded tilt, rad/s. Default 0.3.
    pub max_tilt_rate: f64,
    /// Rate of the integral on the measured tilt error, 1/s. Default 2.
    pub integral_rate: f64,
    /// Rolling acceleration per unit of gravity's in-plane component: 1 / (1 + I/(m·r²)).
    /// Default 5/7 (a solid sphere rolling without slip).
    pub rolling_factor: f64,
    /// Origin of the F/T sensing frame in the EE frame (the plate's top centre), m; axes are
    /// the EE's. Default (0, 0, −0.008): the default tool's 8 mm plate.
    pub sensor_offset: Vector3<f64>,
    /// The contact point is read only while the normal load is at least this fraction of the
    /// object's weight (a bouncing or lifted ball gives none). Default 0.5.
    pub min_load_fraction: f64,
}

impl Default for LevelConfig {
    fn default() -> Self {
        Self {
            enabled: true,
            frequency: 2.5,
            damping_ratio: 1.0,
            observer_frequency: 5.0,
            max_tilt: 0.05,
            max_tilt_rate: 0.3,
            integral_rate: 2.0,
            rolling_factor: 5.0 / 7.0,
            sensor_offset: Vector3::new(0.0, 0.0, -0.008),
            min_load_fraction: 0.5,
        }
    }
}

impl LevelConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), InputError> {
        positive("catcher.level.frequency", self.frequency)?;
        positive("catcher.level.damping_ratio", self.damping_ratio)?;
        positive("catcher.level.observer_frequency", self.observer_frequency)?;
        in_range("catcher.level.max_tilt", self.max_tilt, 0.0, 0.5)?;
        positive("catcher.level.max_tilt_rate", self.max_tilt_rate)?;
        in_range(
            "catcher.level.integral_rate",
            self.integral_rate,
            0.0,
            100.0,
        )?;
        in_range(
            "catcher.level.rolling_factor",
            self.rolling_factor,
            0.1,
            1.0,
        )?;
        crate::error::all_finite("catcher.level.sensor_offset", self.sensor_offset.iter())?;
        if self.sensor_offset.z >= 0.0 || self.sensor_offset.norm() > 1.0 {
            return Err(InputError::Malformed {
                field: "catcher.level.sensor_offset",
                reason: "the sensing frame must lie below the plate's top surface, within 1 m",
            });
        }
        in_range(
            "catcher.level.min_load_fraction",
            self.min_load_fraction,
            0.05,
            1.0,
        )?;
        Ok(())
    }
}

/// What the levelling estimates and commands, for logs and tests.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct LevelState {
    /// Estimated object position relative to the plate centre, horizontal axes of `O`, m.
    pub position: Vector2<f64>,
    /// Estimated object velocity relative to the plate, horizontal axes of `O`, m/s.
    pub velocity: Vector2<f64>,
    /// The tilt of the plate from level that centres the object, as a rotation about the
    /// horizontal axes of `O`, rad (the desired orientation adds the load's sag and the
    /// integral, within the tilt rate).
    pub tilt: Vector2<f64>,
    /// The contact point was read from the wrench this tick.
    pub measured: bool,
}

/// The levelling's state (module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Leveller {
    /// The level plate: the initial orientation turned so that its z axis points up.
    level: UnitQuaternion<f64>,
    state: LevelState,
    /// The observer has been initialised from a first contact-point reading.
    tracking: bool,
    /// Integral of the measured tilt error, rad (horizontal axes of `O`).
    integral: Vector2<f64>,
    /// The object's moment over the rotational stiffness at the last reading, rad.
    sag: Vector2<f64>,
    /// Time since the last contact-point reading, s.
    since_reading: f64,
    /// The rotation of the desired orientation from level, rad (horizontal axes of `O`).
    command: Vector2<f64>,
}

impl Default for Leveller {
    fn default() -> Self {
        Self {
            level: UnitQuaternion::identity(),
            state: LevelState::default(),
            tracking: false,
            integral: Vector2::zeros(),
            sag: Vector2::zeros(),
            since_reading: 0.0,
            command: Vector2::zeros(),
        }
    }
}

impl Leveller {
    /// A leveller for a Hold that starts with the plate at `initial` (its yaw is kept).
    pub(super) fn new(initial: &UnitQuaternion<f64>) -> Self {
        let up = Vector3::z();
        let normal = initial * up;
        // Upside down (no unique shortest turn): keep the initial orientation.
        let turn = UnitQuaternion::rotation_between(&normal, &up).unwrap_or_default();
        Self {
            level: turn * initial,
            ..Self::default()
        }
    }

    /// The estimate and command of the last tick.
    pub(super) fn state(&self) -> LevelState {
        self.state
    }

    /// One tick after contact: updates the estimate from the state and the wrench, and returns
    /// the plate's desired orientation. `weight` is the object's weight (N),
    /// `rotational_stiffness` the impedance's (Nm/rad).
    pub(super) fn update(
        &mut self,
        config: &LevelConfig,
        s: &RobotState,
        wrench: &Wrench,
        weight: f64,
        rotational_stiffness: f64,
        dt: f64,
    ) -> UnitQuaternion<f64> {
        let rotation = s.ee_pose.orientation;
        let (f, m) = (wrench.force, wrench.torque);
        // A resting object's load: between `min_load_fraction` and `MAX_LOAD` of its weight
        // (an impact or a bounce is neither).
        let load = -f.z;
        let resting = load >= config.min_load_fraction * weight && load <= MAX_LOAD * weight;
        // The contact point on the plate's surface (EE frame), from m = (c − s) × f.
        let (o, h) = (config.sensor_offset, -config.sensor_offset.z);
        let contact = Vector3::new(
            o.x + (h * f.x - m.y) / f.z,
            o.y + (m.x + h * f.y) / f.z,
            0.0,
        );
        // Gravity's in-plane component gives the rolling acceleration (measured tilt).
        let g = Vector3::new(0.0, 0.0, -GRAVITY);
        let normal = rotation * Vector3::z();
        let g_t = g - normal * g.dot(&normal);
        let accel = Vector2::new(g_t.x, g_t.y) * config.rolling_factor;

        let st = &mut self.state;
        let p = rotation * contact;
        let measured = Vector2::new(p.x, p.y);
        // Far outside any plate: a wrench that is not a resting object's.
        st.measured = resting && measured.norm() < 1.0;
        if st.measured {
            self.since_reading = 0.0;
            // The object's moment about the plate centre (O), which the impedance yields to.
            let moment = rotation * contact.cross(&f);
            self.sag = Vector2::new(moment.x, moment.y) / rotational_stiffness;
            if self.tracking {
                let w = config.observer_frequency;
                let e = measured - st.position;
                st.position += (st.velocity + e * (2.0 * w)) * dt;
                st.velocity += (accel + e * (w * w)) * dt;
            } else {
                st.position = measured;
                st.velocity = Vector2::zeros();
                self.tracking = true;
            }
        } else {
            self.since_reading += dt;
            if self.tracking {
                st.position += st.velocity * dt;
                st.velocity += accel * dt;
            }
        }

        // The tilt that accelerates the object towards the centre (small angles):
        // a_x = k·g·δ_y, a_y = −k·g·δ_x. None without a recent reading.
        let mut wanted = Vector2::zeros();
        if self.tracking && self.since_reading <= READING_TIMEOUT {
            let (w, z) = (config.frequency, config.damping_ratio);
            let a = -st.position * (w * w) - st.velocity * (2.0 * z * w);
            let kg = config.rolling_factor * GRAVITY;
            wanted = Vector2::new(-a.y / kg, a.x / kg);
        } else {
            self.sag = Vector2::zeros();
        }
        let n = wanted.norm();
        if n > config.max_tilt {
            wanted *= config.max_tilt / n;
        }
        st.tilt = wanted;

        // The measured tilt error against the centring tilt, integrated (horizontal axes)
        // while the object rests.
        if st.measured {
            let target = UnitQuaternion::from_scaled_axis(Vector3::new(wanted.x, wanted.y, 0.0))
                * self.level;
            let error = (rotation * target.inverse()).scaled_axis();
            self.integral += Vector2::new(error.x, error.y) * (config.integral_rate * dt);
            let (limit, n) = (config.max_tilt, self.integral.norm());
            if n > limit {
                self.integral *= limit / n;
            }
        }
        // The orientation command: the centring tilt less the sag and the integral, moved by
        // at most `max_tilt_rate` per second.
        let step = wanted - self.sag - self.integral - self.command;
        let (max_step, n) = (config.max_tilt_rate * dt, step.norm());
        self.command += if n > max_step {
            step * (max_step / n)
        } else {
            step
        };
        let c = self.command;
        UnitQuaternion::from_scaled_axis(Vector3::new(c.x, c.y, 0.0)) * self.level
    }
}
