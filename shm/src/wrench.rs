//! Force/torque samples from the wrist sensor between flange and plate.

use crate::{Header, all_finite, impl_message, layout::impl_layout};

/// One sample of the wrist force/torque sensor (the paper's ATI Mini45), in the sensor frame.
///
/// Force and torque are in the sensor's own frame, torque about the sensor origin, as the
/// device reports them after conversion from counts; the tool's inertial load is not removed
/// here (the controller does that). Compression of the plate is negative `force[2]`.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WrenchSample {
    /// Stamp (when the device measured, as well as the bridge can tell) and sequence number.
    pub header: Header,
    /// Force `[fx, fy, fz]`, N, sensor frame.
    pub force: [f64; 3],
    /// Torque `[tx, ty, tz]`, Nm, sensor frame, about the sensor origin.
    pub torque: [f64; 3],
    /// Bridge status flags, `STATUS_*`.
    pub status: u32,
    /// The device's own status word, passed through unchanged (ATI RDT: 0 is healthy).
    pub device_status: u32,
}

const _: () = assert!(size_of::<WrenchSample>() == 72);
const _: () = assert!(align_of::<WrenchSample>() == 8);

impl_layout!(WrenchSample {
    header: Header,
    force: [f64; 3],
    torque: [f64; 3],
    status: u32,
    device_status: u32,
} constants {
    STATUS_TARED = WrenchSample::STATUS_TARED,
    STATUS_SATURATED = WrenchSample::STATUS_SATURATED,
    STATUS_DEVICE_FAULT = WrenchSample::STATUS_DEVICE_FAULT,
    STATUS_GAP_BEFORE = WrenchSample::STATUS_GAP_BEFORE,
});

impl_message!(WrenchSample, "softcatch/WrenchSample/v1", |m| all_finite(
    &m.force
)
    && all_finite(&m.torque));

impl WrenchSample {
    /// The bias was removed (tared) since the bridge started.
    pub const STATUS_TARED: u32 = 1 << 0;
    /// At least one gauge was at the end of its range: the values are clipped.
    pub const STATUS_SATURATED: u32 = 1 << 1;
    /// The device reported an error (see `device_status`).
    pub const STATUS_DEVICE_FAULT: u32 = 1 << 2;
    /// The device's own sequence numbers show samples lost just before this one.
    pub const STATUS_GAP_BEFORE: u32 = 1 << 3;
    /// Flags under which the values must not be trusted.
    pub const STATUS_UNUSABLE: u32 = Self::STATUS_SATURATED | Self::STATUS_DEVICE_FAULT;

    /// A sample of force (N) and torque (Nm), with no status flags.
    pub const fn new(header: Header, force: [f64; 3], torque: [f64; 3]) -> Self {
        Self {
            header,
            force,
            torque,
            status: 0,
            device_status: 0,
        }
    }

    /// `[fx, fy, fz, tx, ty, tz]`, the `[f; τ]` order of softcatch-core's `Wrench`.
    pub const fn to_array(&self) -> [f64; 6] {
        let (f, t) = (self.force, self.torque);
        [f[0], f[1], f[2], t[0], t[1], t[2]]
    }

    /// `true` if the values are finite, not saturated and the device reports no fault.
    pub fn is_usable(&self) -> bool {
        crate::Message::is_finite(self)
            && self.status & Self::STATUS_UNUSABLE == 0
            && self.device_status == 0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Message;

    #[test]
    fn usable_only_when_finite_and_healthy() {
        let mut s = WrenchSample::new(Header::new(5, 1), [0.1, -0.2, -4.9], [0.0; 3]);
        assert!(s.is_finite() && s.is_usable());
        assert_eq!(s.to_array(), [0.1, -0.2, -4.9, 0.0, 0.0, 0.0]);
        s.status = WrenchSample::STATUS_TARED | WrenchSample::STATUS_GAP_BEFORE;
        assert!(s.is_usable(), "informational flags keep a sample usable");
        s.status |= WrenchSample::STATUS_SATURATED;
        assert!(!s.is_usable());
        s.status = 0;
        s.device_status = 0x8000;
        assert!(!s.is_usable());
        s.device_status = 0;
        s.torque[1] = f64::NAN;
        assert!(!s.is_finite() && !s.is_usable());
    }

    #[test]
    fn default_is_zero_and_unpublished() {
        let s = WrenchSample::default();
        assert_eq!(s.header.sequence, 0);
        assert_eq!(s.to_array(), [0.0; 6]);
        assert!(s.is_usable());
    }
}
