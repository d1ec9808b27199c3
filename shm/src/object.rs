//! Observations of the falling object (the ball) from a tracker or a simulation.

use crate::{Header, all_finite, impl_message, layout::impl_layout};

wire_enum! {
    /// Where an [`ObjectObservation`] comes from; on the wire as `u32`.
    pub enum ObservationSource {
        /// Not set; a receiver should refuse it.
        #[default]
        Unknown = 0,
        /// A marker-based motion-capture system (the paper's OptiTrack).
        MotionCapture = 1,
        /// A camera-based tracker.
        Camera = 2,
        /// The simulated fixture.
        Simulation = 3,
        /// A model's prediction, not a measurement (e.g. ballistic extrapolation over a dropout).
        Prediction = 4,
    }
}

/// The state of the object in the robot base frame `O`, as one tracker frame measured it.
///
/// Only the parts named in `valid` carry data; the others are zero (orientation: identity).
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ObjectObservation {
    /// Stamp (when the tracker exposed the frame) and sequence number.
    pub header: Header,
    /// Position of the object's centre in `O`, m.
    pub position: [f64; 3],
    /// Orientation of the object relative to `O`, unit quaternion `[x, y, z, w]`.
    pub orientation: [f64; 4],
    /// Linear velocity of the centre in `O`, m/s.
    pub velocity: [f64; 3],
    /// Angular velocity in `O`, rad/s.
    pub angular_velocity: [f64; 3],
    /// [`ObservationSource`] as `u32`.
    pub source: u32,
    /// Which parts carry data, `VALID_*` flags.
    pub valid: u32,
}

const _: () = assert!(size_of::<ObjectObservation>() == 128);
const _: () = assert!(align_of::<ObjectObservation>() == 8);

impl_layout!(ObjectObservation {
    header: Header,
    position: [f64; 3],
    orientation: [f64; 4],
    velocity: [f64; 3],
    angular_velocity: [f64; 3],
    source: u32,
    valid: u32,
} constants {
    SOURCE_UNKNOWN = ObservationSource::Unknown as u32,
    SOURCE_MOTION_CAPTURE = ObservationSource::MotionCapture as u32,
    SOURCE_CAMERA = ObservationSource::Camera as u32,
    SOURCE_SIMULATION = ObservationSource::Simulation as u32,
    SOURCE_PREDICTION = ObservationSource::Prediction as u32,
    VALID_POSITION = ObjectObservation::VALID_POSITION,
    VALID_ORIENTATION = ObjectObservation::VALID_ORIENTATION,
    VALID_VELOCITY = ObjectObservation::VALID_VELOCITY,
    VALID_ANGULAR_VELOCITY = ObjectObservation::VALID_ANGULAR_VELOCITY,
});

impl_message!(ObjectObservation, "softcatch/ObjectObservation/v1", |m| {
    all_finite(&m.position)
        && all_finite(&m.orientation)
        && all_finite(&m.velocity)
        && all_finite(&m.angular_velocity)
});

impl Default for ObjectObservation {
    fn default() -> Self {
        Self {
            header: Header::default(),
            position: [0.0; 3],
            orientation: [0.0, 0.0, 0.0, 1.0],
            velocity: [0.0; 3],
            angular_velocity: [0.0; 3],
            source: ObservationSource::Unknown as u32,
            valid: 0,
        }
    }
}

impl ObjectObservation {
    /// `position` carries data.
    pub const VALID_POSITION: u32 = 1 << 0;
    /// `orientation` carries data (a ball's usually does not).
    pub const VALID_ORIENTATION: u32 = 1 << 1;
    /// `velocity` carries data.
    pub const VALID_VELOCITY: u32 = 1 << 2;
    /// `angular_velocity` carries data.
    pub const VALID_ANGULAR_VELOCITY: u32 = 1 << 3;
    /// What the catching planner needs: position and velocity.
    pub const VALID_FOR_PLANNING: u32 = Self::VALID_POSITION | Self::VALID_VELOCITY;

    /// Largest |‖q‖ − 1| accepted for a valid orientation; trackers send f32-rounded
    /// quaternions, 1e-6 accepts that and refuses anything unnormalised.
    pub const QUATERNION_TOLERANCE: f64 = 1e-6;

    /// An observation of position (m) and velocity (m/s) in `O` from `source`.
    pub const fn position_velocity(
        header: Header,
        source: ObservationSource,
        position: [f64; 3],
        velocity: [f64; 3],
    ) -> Self {
        Self {
            header,
            position,
            orientation: [0.0, 0.0, 0.0, 1.0],
            velocity,
            angular_velocity: [0.0; 3],
            source: source as u32,
            valid: Self::VALID_POSITION | Self::VALID_VELOCITY,
        }
    }

    /// The source; `None` for a wire value this version does not know.
    pub const fn source(&self) -> Option<ObservationSource> {
        ObservationSource::from_u32(self.source)
    }

    /// `true` if every flag in `flags` is set in `valid`.
    pub const fn has(&self, flags: u32) -> bool {
        self.valid & flags == flags
    }

    /// `true` if the source is known and set, every part flagged valid is finite, and a valid
    /// orientation is a unit quaternion within [`Self::QUATERNION_TOLERANCE`].
    pub fn is_valid(&self) -> bool {
        let known = matches!(self.source(), Some(s) if s != ObservationSource::Unknown);
        let part = |flag: u32, values: &[f64]| !self.has(flag) || all_finite(values);
        let unit = !self.has(Self::VALID_ORIENTATION) || {
            let n2: f64 = self.orientation.iter().map(|q| q * q).sum();
            // |‖q‖² − 1| ≈ 2 |‖q‖ − 1| near 1.
            (n2 - 1.0).abs() <= 2.0 * Self::QUATERNION_TOLERANCE
        };
        known
            && part(Self::VALID_POSITION, &self.position)
            && part(Self::VALID_ORIENTATION, &self.orientation)
            && part(Self::VALID_VELOCITY, &self.velocity)
            && part(Self::VALID_ANGULAR_VELOCITY, &self.angular_velocity)
            && unit
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Message;

    #[test]
    fn source_round_trips_and_refuses_unknown_values() {
        for v in 0..5 {
            assert_eq!(ObservationSource::from_u32(v).map(|s| s as u32), Some(v));
        }
        assert_eq!(ObservationSource::from_u32(5), None);
        let o = ObjectObservation {
            source: 99,
            ..ObjectObservation::default()
        };
        assert_eq!(o.source(), None);
        assert!(!o.is_valid());
    }

    #[test]
    fn validity_follows_the_flags() {
        let h = Header::new(10, 1);
        let mut o = ObjectObservation::position_velocity(
            h,
            ObservationSource::MotionCapture,
            [0.5, 0.0, 0.9],
            [0.0, 0.0, -1.2],
        );
        assert!(o.is_valid() && o.has(ObjectObservation::VALID_FOR_PLANNING));
        // NaN in a part that is not flagged valid is ignored by `is_valid`, not by `is_finite`.
        o.angular_velocity[0] = f64::NAN;
        assert!(o.is_valid() && !o.is_finite());
        o.valid |= ObjectObservation::VALID_ANGULAR_VELOCITY;
        assert!(!o.is_valid());
        o.angular_velocity[0] = 0.0;
        o.valid |= ObjectObservation::VALID_ORIENTATION;
        o.orientation = [0.0, 0.0, 0.0, 1.0 + 1e-5];
        assert!(!o.is_valid(), "unnormalised quaternion");
        let s = core::f64::consts::FRAC_1_SQRT_2;
        o.orientation = [0.0, 0.0, s as f32 as f64, s as f32 as f64];
        assert!(o.is_valid(), "an f32-rounded unit quaternion is accepted");
        o.source = ObservationSource::Unknown as u32;
        assert!(!o.is_valid());
    }

    #[test]
    fn default_is_identity_and_invalid() {
        let o = ObjectObservation::default();
        assert_eq!(o.orientation, [0.0, 0.0, 0.0, 1.0]);
        assert_eq!(o.valid, 0);
        assert!(o.is_finite() && !o.is_valid());
    }
}
