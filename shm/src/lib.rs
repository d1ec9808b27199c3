//! softcatch-shm: the messages that cross process boundaries (wrench samples, object
//! observations, release triggers, controller logs, host status) and, behind the `ipc` feature,
//! their iceoryx2 shared-memory channels.
//!
//! Every message is `#[repr(C)]` plain data built only from `u32`, `u64` and `f64` (scalars and
//! fixed arrays), without padding, so that its bytes mean the same in every process and every
//! language that mirrors it (`shm/python/softcatch_msgs.py`). Each starts with a [`Header`]: a
//! CLOCK_MONOTONIC stamp and a per-publisher sequence number, so a subscriber judges staleness
//! from stamps and counts losses from sequence gaps.
//!
//! Layouts are fixed by const assertions beside each type; a change to a layout must bump the
//! version at the end of [`Message::TYPE_NAME`], so that a process built against the old
//! layout refuses to connect instead of misreading bytes.
//!
//! Frames: `O` is the robot base frame (z up), as in softcatch-core; quaternions are stored
//! `[x, y, z, w]` (the order of nalgebra's `coords` and of Eigen's storage).
//!
//! Feature `ipc` adds `ipc`, the iceoryx2 channels (std). Building it needs libclang
//! (Debian: `libclang-dev`), since iceoryx2's POSIX layer generates bindings at build time;
//! test it with `cargo test -p softcatch-shm --features ipc`. The default build has neither.
#![no_std]
// With `ipc`, the workspace's `deny(unsafe_code)` applies and one module allows it for
// iceoryx2's `unsafe trait ZeroCopySend` (see `ipc`); without it, nothing may.
#![cfg_attr(not(feature = "ipc"), forbid(unsafe_code))]
#![deny(missing_docs)]

#[cfg(any(test, feature = "ipc"))]
extern crate std;

/// Defines a `#[repr(u32)]` enum carried in a `u32` message field, with `from_u32` (which
/// refuses values this version does not know) and `ALL`, every variant in wire order.
macro_rules! wire_enum {
    (
        $(#[$meta:meta])*
        pub enum $name:ident {
            $( $(#[$vmeta:meta])* $variant:ident = $value:literal ),+ $(,)?
        }
    ) => {
        $(#[$meta])*
        #[repr(u32)]
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
        pub enum $name {
            $( $(#[$vmeta])* $variant = $value ),+
        }

        impl $name {
            /// Every variant, in wire order.
            pub const ALL: &'static [Self] = &[$(Self::$variant),+];

            /// The variant for a wire value; `None` for a value this version does not know.
            pub const fn from_u32(value: u32) -> Option<Self> {
                match value {
                    $( $value => Some(Self::$variant), )+
                    _ => None,
                }
            }
        }
    };
}

#[cfg(feature = "ipc")]
pub mod ipc;
pub mod layout;
mod log;
mod object;
mod release;
mod status;
mod wrench;

pub use log::{ControllerLog, Phase, PlannerCode};
pub use object::{ObjectObservation, ObservationSource};
pub use release::{ReleaseSource, ReleaseTrigger};
pub use status::{HostState, HostStatus};
pub use wrench::WrenchSample;

/// The first field of every message: when the data was measured and which message it is.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Header {
    /// CLOCK_MONOTONIC time at which the data was measured (not sent), ns. Comparable across
    /// the processes of one machine, not across machines or reboots. 0 means never stamped.
    pub stamp_ns: u64,
    /// Per-publisher message counter: 1 for the first message, +1 for each next one, so a gap
    /// is a lost message. 0 means never published (the `Default`).
    pub sequence: u64,
}

const _: () = assert!(size_of::<Header>() == 16);
const _: () = assert!(align_of::<Header>() == 8);

layout::impl_layout!(Header { stamp_ns: u64, sequence: u64 } constants {});

impl Header {
    /// A header with the given stamp (ns) and sequence number.
    pub const fn new(stamp_ns: u64, sequence: u64) -> Self {
        Self { stamp_ns, sequence }
    }

    /// Age of the data at `now_ns` (CLOCK_MONOTONIC, ns); `None` if the stamp lies in the
    /// future, which means clocks from different sources were mixed.
    pub const fn age_ns(&self, now_ns: u64) -> Option<u64> {
        now_ns.checked_sub(self.stamp_ns)
    }

    /// Messages lost between `previous` and this one (0 when consecutive); `None` if this one
    /// is not newer (a restarted publisher or a reordering).
    pub const fn lost_since(&self, previous: &Header) -> Option<u64> {
        match self.sequence.checked_sub(previous.sequence) {
            Some(d) if d > 0 => Some(d - 1),
            _ => None,
        }
    }
}

/// A message type of softcatch's shared-memory channels.
pub trait Message:
    layout::Layout + Copy + Default + PartialEq + core::fmt::Debug + 'static
{
    /// Versioned name, `softcatch/<Type>/v<N>`: the channel's type identity across processes
    /// and languages. Bumped on any layout change.
    const TYPE_NAME: &'static str;

    /// The common header.
    fn header(&self) -> &Header;

    /// The common header, to stamp and number a message before it is sent.
    fn header_mut(&mut self) -> &mut Header;

    /// `true` if every floating-point field is finite (no NaN, no infinity).
    fn is_finite(&self) -> bool;
}

/// `true` if every element is finite.
fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

/// Implements [`Message`]'s header accessors and type name; the type supplies `is_finite`.
macro_rules! impl_message {
    ($s:ident, $name:literal, |$m:ident| $finite:expr) => {
        impl $crate::Message for $s {
            const TYPE_NAME: &'static str = $name;
            fn header(&self) -> &$crate::Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut $crate::Header {
                &mut self.header
            }
            fn is_finite(&self) -> bool {
                let $m = self;
                $finite
            }
        }
    };
}
pub(crate) use impl_message;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_age_and_losses() {
        let a = Header::new(1_000, 7);
        let b = Header::new(3_500, 10);
        assert_eq!(b.age_ns(4_000), Some(500));
        assert_eq!(b.age_ns(3_000), None);
        assert_eq!(b.lost_since(&a), Some(2));
        assert_eq!(Header::new(0, 8).lost_since(&a), Some(0));
        assert_eq!(a.lost_since(&b), None);
        assert_eq!(a.lost_since(&a), None);
    }
}
