//! The controller's per-tick log record.
//!
//! The layout is fixed here; what goes into each field is the control issue's to fill (the
//! core's `Catcher::step` produces the record, the host publishes it every 1 ms tick). Fields
//! the controller has no value for stay at their `Default` (zero).

use crate::{Header, all_finite, impl_message, layout::impl_layout};

wire_enum! {
    /// The catcher's phase; on the wire as `u32` (DESIGN.md §3: Idle → PreCatch → PostCatch →
    /// Hold, and Fault).
    pub enum Phase {
        /// Waiting for a release.
        #[default]
        Idle = 0,
        /// Velocity matching towards the catching point (PRC).
        PreCatch = 1,
        /// After contact: KMP trajectory with human variable stiffness (POC).
        PostCatch = 2,
        /// Holding the caught object.
        Hold = 3,
        /// A fault; the controller holds safely.
        Fault = 4,
    }
}

wire_enum! {
    /// The planner's outcome in a tick; on the wire as `u32`. Mirrors softcatch-core's
    /// `PlanStatus` without its payload (this crate does not depend on the core).
    pub enum PlannerCode {
        /// No plan (also: the planner did not run this tick).
        #[default]
        Idle = 0,
        /// Every axis solved.
        Planned = 1,
        /// At least one axis did not solve.
        Degraded = 2,
        /// The object's lowest point is at or below the floor.
        ObjectGone = 3,
        /// An input was NaN, infinite or inconsistent.
        InvalidInput = 4,
    }
}

/// What the controller did in one 1 kHz tick: enough to plot a catch and compute the paper's
/// metrics offline (DESIGN.md §9) without the robot's full state.
///
/// Positions and velocities are in the base frame `O` (translational part only; the
/// orientation is held during a catch). `header.stamp_ns` is when the tick's robot state was
/// measured; `header.sequence` counts ticks from 1.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ControllerLog {
    /// Stamp (robot state measured) and tick number.
    pub header: Header,
    /// Robot time, s (libfranka's `time`).
    pub time: f64,
    /// [`Phase`] as `u32`.
    pub phase: u32,
    /// [`PlannerCode`] as `u32`.
    pub planner_status: u32,
    /// Solver iterations this tick, summed over the planned axes.
    pub planner_iterations: u32,
    /// `FLAG_*` bits.
    pub flags: u32,
    /// Measured EE position in `O`, m.
    pub ee_position: [f64; 3],
    /// Measured EE linear velocity in `O`, m/s.
    pub ee_velocity: [f64; 3],
    /// Desired EE position in `O`, m.
    pub desired_position: [f64; 3],
    /// Desired EE linear velocity in `O`, m/s.
    pub desired_velocity: [f64; 3],
    /// Diagonal of the Cartesian stiffness `[x, y, z, rx, ry, rz]`, N/m and Nm/rad.
    pub stiffness: [f64; 6],
    /// Contact force the controller used (tool load removed), sensor frame, N.
    pub force: [f64; 3],
    /// Contact torque the controller used (tool load removed), sensor frame, Nm.
    pub torque: [f64; 3],
    /// Commanded joint torques (without gravity, which the robot adds), Nm.
    pub tau: [f64; 7],
    /// Estimated object centre in `O`, m.
    pub object_position: [f64; 3],
    /// Estimated object velocity in `O`, m/s.
    pub object_velocity: [f64; 3],
    /// Time from this tick to the planned catching point, s (with `FLAG_CATCHING_POINT`).
    pub catch_time: f64,
    /// Planned catching point (EE position at first contact) in `O`, m.
    pub catch_position: [f64; 3],
    /// Wall time the controller's step took, ns (saturates at `u32::MAX`).
    pub step_ns: u32,
    /// Zero; keeps the record free of padding and the size a multiple of 8.
    pub reserved: u32,
}

const _: () = assert!(size_of::<ControllerLog>() == 376);
const _: () = assert!(align_of::<ControllerLog>() == 8);

impl_layout!(ControllerLog {
    header: Header,
    time: f64,
    phase: u32,
    planner_status: u32,
    planner_iterations: u32,
    flags: u32,
    ee_position: [f64; 3],
    ee_velocity: [f64; 3],
    desired_position: [f64; 3],
    desired_velocity: [f64; 3],
    stiffness: [f64; 6],
    force: [f64; 3],
    torque: [f64; 3],
    tau: [f64; 7],
    object_position: [f64; 3],
    object_velocity: [f64; 3],
    catch_time: f64,
    catch_position: [f64; 3],
    step_ns: u32,
    reserved: u32,
} constants {
    PHASE_IDLE = Phase::Idle as u32,
    PHASE_PRE_CATCH = Phase::PreCatch as u32,
    PHASE_POST_CATCH = Phase::PostCatch as u32,
    PHASE_HOLD = Phase::Hold as u32,
    PHASE_FAULT = Phase::Fault as u32,
    PLANNER_IDLE = PlannerCode::Idle as u32,
    PLANNER_PLANNED = PlannerCode::Planned as u32,
    PLANNER_DEGRADED = PlannerCode::Degraded as u32,
    PLANNER_OBJECT_GONE = PlannerCode::ObjectGone as u32,
    PLANNER_INVALID_INPUT = PlannerCode::InvalidInput as u32,
    FLAG_CONTACT = ControllerLog::FLAG_CONTACT,
    FLAG_CATCHING_POINT = ControllerLog::FLAG_CATCHING_POINT,
    FLAG_TORQUE_SATURATED = ControllerLog::FLAG_TORQUE_SATURATED,
    FLAG_RATE_SATURATED = ControllerLog::FLAG_RATE_SATURATED,
    FLAG_STALE_INPUT = ControllerLog::FLAG_STALE_INPUT,
});

impl_message!(ControllerLog, "softcatch/ControllerLog/v1", |m| {
    m.time.is_finite()
        && m.catch_time.is_finite()
        && [
            &m.ee_position[..],
            &m.ee_velocity,
            &m.desired_position,
            &m.desired_velocity,
            &m.stiffness,
            &m.force,
            &m.torque,
            &m.tau,
            &m.object_position,
            &m.object_velocity,
            &m.catch_position,
        ]
        .iter()
        .all(|v| all_finite(v))
});

impl ControllerLog {
    /// The contact trigger has fired (|F| above threshold, DESIGN.md §1).
    pub const FLAG_CONTACT: u32 = 1 << 0;
    /// `catch_time` and `catch_position` hold a planned catching point.
    pub const FLAG_CATCHING_POINT: u32 = 1 << 1;
    /// At least one joint torque was clipped to τ_max.
    pub const FLAG_TORQUE_SATURATED: u32 = 1 << 2;
    /// At least one joint torque was clipped by the torque-rate limit.
    pub const FLAG_RATE_SATURATED: u32 = 1 << 3;
    /// A sensor or object input was older than its deadline this tick.
    pub const FLAG_STALE_INPUT: u32 = 1 << 4;

    /// The phase; `None` for a wire value this version does not know.
    pub const fn phase(&self) -> Option<Phase> {
        Phase::from_u32(self.phase)
    }

    /// The planner's outcome; `None` for a wire value this version does not know.
    pub const fn planner_status(&self) -> Option<PlannerCode> {
        PlannerCode::from_u32(self.planner_status)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Message;

    #[test]
    fn codes_round_trip() {
        for v in 0..5 {
            assert_eq!(Phase::from_u32(v).map(|p| p as u32), Some(v));
            assert_eq!(PlannerCode::from_u32(v).map(|p| p as u32), Some(v));
        }
        assert_eq!(Phase::from_u32(5), None);
        assert_eq!(PlannerCode::from_u32(5), None);
        let log = ControllerLog {
            phase: Phase::PostCatch as u32,
            planner_status: 7,
            ..ControllerLog::default()
        };
        assert_eq!(log.phase(), Some(Phase::PostCatch));
        assert_eq!(log.planner_status(), None);
    }

    #[test]
    fn every_float_field_is_checked() {
        // Poison each f64 of the record in turn (through the layout description, so a field
        // added later is covered) and expect `is_finite` to notice.
        use crate::layout::{Kind, Layout};
        let mut poisoned = 0;
        for field in ControllerLog::FIELDS {
            let Kind::F64(n) = field.kind else { continue };
            for i in 0..n {
                let mut log = ControllerLog::default();
                assert!(log.is_finite());
                let slot = f64_at(&mut log, field.offset + 8 * i);
                *slot = f64::NAN;
                assert!(!log.is_finite(), "{}[{i}] not checked", field.name);
                poisoned += 1;
            }
        }
        assert_eq!(poisoned, 2 + 3 * 9 + 6 + 7);
    }

    /// The f64 at byte `offset` of the log, found by matching field addresses (no unsafe).
    fn f64_at(log: &mut ControllerLog, offset: usize) -> &mut f64 {
        let base = log as *const ControllerLog as usize;
        let ControllerLog {
            time,
            ee_position,
            ee_velocity,
            desired_position,
            desired_velocity,
            stiffness,
            force,
            torque,
            tau,
            object_position,
            object_velocity,
            catch_time,
            catch_position,
            ..
        } = log;
        let scalars = [time, catch_time].into_iter();
        let arrays = [
            &mut ee_position[..],
            ee_velocity,
            desired_position,
            desired_velocity,
            stiffness,
            force,
            torque,
            tau,
            object_position,
            object_velocity,
            catch_position,
        ]
        .into_iter()
        .flat_map(|a| a.iter_mut());
        scalars
            .chain(arrays)
            .find(|v| (&**v as *const f64 as usize) - base == offset)
            .unwrap_or_else(|| panic!("no f64 at offset {offset}"))
    }
}
