//! softcatch-core: the real-time mathematics of impact-friendly, non-prehensile catching.
//!
//! Everything here runs inside a robot's 1 kHz torque-control callback, so the crate is
//! `#![no_std]`, allocates nothing, never panics on data, and has a bounded, data-independent
//! cost per call. Time and measurements come in as arguments: the core reads no clock and
//! performs no I/O.
//!
//! Units are SI throughout (m, s, kg, N, Nm, rad). Unless a field says otherwise, poses,
//! twists, wrenches and Jacobians are expressed in the robot base frame `O` (libfranka's
//! naming: `O_T_EE`, the "zero Jacobian"), with the end-effector frame `EE` at the top centre
//! of the catching plate.
//!
//! Modules:
//! - [`types`]: poses, twists, wrenches and the per-tick robot state.
//! - [`limits`]: the Franka Panda and FR3 limits with their sources.
//! - [`impact`]: the rigid-body impact model (reflected mass, impulse, post-impact velocities).
//! - [`predict`]: ballistic object prediction.
//! - [`error`]: the error and status conventions shared by every module.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]
// Tests may unwrap; the library itself may not.
#![cfg_attr(
    not(test),
    deny(clippy::unwrap_used, clippy::expect_used, clippy::panic)
)]

#[cfg(test)]
extern crate std;

pub mod error;
pub mod impact;
pub mod limits;
pub mod predict;
pub mod types;

pub use error::InputError;
pub use types::{Matrix6x7, Matrix7, Pose, RobotState, Twist, Vector6, Vector7, Wrench};
