//! The host process's health, published periodically for monitors and the logger.

use crate::{Header, impl_message, layout::impl_layout};

wire_enum! {
    /// The host's life-cycle state; on the wire as `u32`.
    pub enum HostState {
        /// Connecting to the robot and the sensors, loading the model.
        #[default]
        Starting = 0,
        /// The control loop runs.
        Running = 1,
        /// Shutting down on request.
        Stopping = 2,
        /// Stopped by a fault (see `faults`).
        Fault = 3,
    }
}

/// Health counters of the host, cumulative since it started.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct HostStatus {
    /// Stamp (when the counters were read) and sequence number.
    pub header: Header,
    /// [`HostState`] as `u32`.
    pub state: u32,
    /// `FAULT_*` bits currently raised.
    pub faults: u32,
    /// Control ticks run.
    pub ticks: u64,
    /// Ticks whose step overran its deadline.
    pub deadline_misses: u64,
    /// Messages lost on the host's subscriptions (sequence gaps and overflows).
    pub lost_messages: u64,
    /// Longest controller step so far, ns.
    pub worst_step_ns: u64,
    /// Process id of the host, to tell a restarted host from a running one.
    pub pid: u32,
    /// Zero; keeps the record free of padding.
    pub reserved: u32,
}

const _: () = assert!(size_of::<HostStatus>() == 64);
const _: () = assert!(align_of::<HostStatus>() == 8);

impl_layout!(HostStatus {
    header: Header,
    state: u32,
    faults: u32,
    ticks: u64,
    deadline_misses: u64,
    lost_messages: u64,
    worst_step_ns: u64,
    pid: u32,
    reserved: u32,
} constants {
    STATE_STARTING = HostState::Starting as u32,
    STATE_RUNNING = HostState::Running as u32,
    STATE_STOPPING = HostState::Stopping as u32,
    STATE_FAULT = HostState::Fault as u32,
    FAULT_ROBOT = HostStatus::FAULT_ROBOT,
    FAULT_SENSOR_STALE = HostStatus::FAULT_SENSOR_STALE,
    FAULT_OBJECT_STALE = HostStatus::FAULT_OBJECT_STALE,
    FAULT_LOG_OVERFLOW = HostStatus::FAULT_LOG_OVERFLOW,
});

impl_message!(HostStatus, "softcatch/HostStatus/v1", |_m| true);

impl HostStatus {
    /// The robot connection reported an error or stopped.
    pub const FAULT_ROBOT: u32 = 1 << 0;
    /// Wrench samples are older than their deadline.
    pub const FAULT_SENSOR_STALE: u32 = 1 << 1;
    /// Object observations are older than their deadline.
    pub const FAULT_OBJECT_STALE: u32 = 1 << 2;
    /// The log channel overflowed: the logger missed records.
    pub const FAULT_LOG_OVERFLOW: u32 = 1 << 3;

    /// The state; `None` for a wire value this version does not know.
    pub const fn state(&self) -> Option<HostState> {
        HostState::from_u32(self.state)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Message;

    #[test]
    fn state_round_trips() {
        for v in 0..4 {
            assert_eq!(HostState::from_u32(v).map(|s| s as u32), Some(v));
        }
        assert_eq!(HostState::from_u32(4), None);
        let s = HostStatus {
            state: HostState::Running as u32,
            ..HostStatus::default()
        };
        assert_eq!(s.state(), Some(HostState::Running));
        assert!(s.is_finite(), "integers only");
    }
}
