//! The release of the object: the moment the drop starts.

use crate::{Header, all_finite, impl_message, layout::impl_layout};

wire_enum! {
    /// Who released the object; on the wire as `u32`.
    pub enum ReleaseSource {
        /// Not set; a receiver should refuse it.
        #[default]
        Unknown = 0,
        /// A person pressed the release button (or let go by hand and said so).
        Operator = 1,
        /// An electromechanical dropper whose release the rig measures.
        Dropper = 2,
        /// The simulated fixture.
        Simulation = 3,
        /// Inferred from tracking (the object started to fall).
        Tracker = 4,
    }
}

/// The object was released: the catcher arms its pre-catch phase from this.
///
/// `header.stamp_ns` is when the trigger was detected; `release_ns` when the object actually
/// left its holder, if the rig knows better (a dropper with a known delay), else the same.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReleaseTrigger {
    /// Stamp (detection time) and sequence number.
    pub header: Header,
    /// CLOCK_MONOTONIC time of the release itself, ns.
    pub release_ns: u64,
    /// Release position of the object's centre in `O`, m (meaningful with `VALID_POSITION`).
    pub position: [f64; 3],
    /// [`ReleaseSource`] as `u32`.
    pub source: u32,
    /// `VALID_*` flags.
    pub valid: u32,
}

const _: () = assert!(size_of::<ReleaseTrigger>() == 56);
const _: () = assert!(align_of::<ReleaseTrigger>() == 8);

impl_layout!(ReleaseTrigger {
    header: Header,
    release_ns: u64,
    position: [f64; 3],
    source: u32,
    valid: u32,
} constants {
    SOURCE_UNKNOWN = ReleaseSource::Unknown as u32,
    SOURCE_OPERATOR = ReleaseSource::Operator as u32,
    SOURCE_DROPPER = ReleaseSource::Dropper as u32,
    SOURCE_SIMULATION = ReleaseSource::Simulation as u32,
    SOURCE_TRACKER = ReleaseSource::Tracker as u32,
    VALID_POSITION = ReleaseTrigger::VALID_POSITION,
});

impl_message!(ReleaseTrigger, "softcatch/ReleaseTrigger/v1", |m| {
    all_finite(&m.position)
});

impl Default for ReleaseTrigger {
    fn default() -> Self {
        Self {
            header: Header::default(),
            release_ns: 0,
            position: [0.0; 3],
            source: ReleaseSource::Unknown as u32,
            valid: 0,
        }
    }
}

impl ReleaseTrigger {
    /// `position` carries data.
    pub const VALID_POSITION: u32 = 1 << 0;

    /// A trigger detected at `header.stamp_ns` for a release at the same instant.
    pub const fn now(header: Header, source: ReleaseSource) -> Self {
        Self {
            header,
            release_ns: header.stamp_ns,
            position: [0.0; 3],
            source: source as u32,
            valid: 0,
        }
    }

    /// The source; `None` for a wire value this version does not know.
    pub const fn source(&self) -> Option<ReleaseSource> {
        ReleaseSource::from_u32(self.source)
    }

    /// `true` if the source is known and set, the release is not after its detection, and a
    /// flagged position is finite.
    pub fn is_valid(&self) -> bool {
        matches!(self.source(), Some(s) if s != ReleaseSource::Unknown)
            && self.release_ns <= self.header.stamp_ns
            && (self.valid & Self::VALID_POSITION == 0 || all_finite(&self.position))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn validity() {
        let mut t = ReleaseTrigger::now(Header::new(1_000, 1), ReleaseSource::Dropper);
        assert!(t.is_valid());
        assert_eq!(t.release_ns, 1_000);
        t.release_ns = 1_001;
        assert!(!t.is_valid(), "a release after its detection mixes clocks");
        t.release_ns = 900;
        t.position = [f64::INFINITY, 0.0, 1.0];
        assert!(t.is_valid(), "position not flagged");
        t.valid = ReleaseTrigger::VALID_POSITION;
        assert!(!t.is_valid());
        assert!(!ReleaseTrigger::default().is_valid());
        for v in 0..5 {
            assert_eq!(ReleaseSource::from_u32(v).map(|s| s as u32), Some(v));
        }
        assert_eq!(ReleaseSource::from_u32(5), None);
    }
}
