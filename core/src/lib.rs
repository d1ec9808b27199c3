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
//! - [`capacity`]: the EE speed and acceleration the joint limits allow along a direction, and
//!   the joint rates of a twist with the smallest peak ratio (the redundancy used).
//! - [`impact`]: the rigid-body impact model (reflected mass, impulse, post-impact velocities).
//! - [`predict`]: ballistic object prediction.
//! - [`qp`]: the velocity-matching QP and its OSQP-style ADMM solver.
//! - [`plan`]: the receding-horizon planner over six axes and the catching point.
//! - [`control`]: the Cartesian impedance law with variable stiffness, damping design, null-space
//!   posture term and torque/torque-rate saturation.
//! - [`contact`]: contact detection from the wrist F/T sensor, the plate's inertial load removed.
//! - [`catcher`]: the catching phase machine (Idle → PreCatch → PostCatch → Hold, Fault) and
//!   its three methods FP-IC, VM-IC and VM-VIC, one `step` per 1 kHz tick.
//! - [`learn`]: learning from human demonstrations: arm stiffness, vech encoding, GMR, KMP.
//! - [`error`]: the error and status conventions shared by every module.
//!
//! # Example: how hard will the ball hit?
//!
//! ```
//! use nalgebra::Vector3;
//! use softcatch_core::impact::{predict_impact, ContactNormal, ImpactParams, PulseShape};
//! use softcatch_core::predict::{Ballistic, Crossing};
//! use softcatch_core::{Matrix6x7, Matrix7, Vector7};
//!
//! // The paper's drop: a 0.5 kg ball released 0.27 m above a plate held at 0.5 m.
//! let ball = Ballistic::free_fall(Vector3::new(0.45, 0.0, 0.77 + 0.0475))?;
//! let t = ball.time_to_height(0.5 + 0.0475, Crossing::Descending).unwrap();
//! let v_ball = ball.state_at(t).velocity; // ≈ −2.3 m/s
//!
//! // A toy robot whose joint 3 moves the plate vertically with 4 kg of reflected mass.
//! let mut j = Matrix6x7::zeros();
//! j[(2, 2)] = 1.0;
//! let m = Matrix7::identity() * 4.0;
//! let mut dq = Vector7::zeros();
//! dq[2] = -1.0; // plate moving down at 1 m/s: velocity matching
//! let up = ContactNormal::at_origin(Vector3::z())?;
//! let params = ImpactParams { object_mass: 0.5, restitution: 0.5 };
//! let impact = predict_impact(&params, &j, &m, &dq, &up, &v_ball)?;
//! assert!((impact.closing_speed - 1.30).abs() < 0.01);
//! let peak = impact.peak_force(0.01, PulseShape::HalfSine)?; // N, over a 10 ms contact
//! assert!(peak > 0.0 && peak < 200.0);
//! # Ok::<(), Box<dyn core::error::Error>>(())
//! ```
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

pub mod capacity;
pub mod catcher;
pub mod contact;
pub mod control;
pub mod error;
pub mod impact;
pub mod learn;
pub mod limits;
pub mod plan;
pub mod predict;
pub mod qp;
pub mod shock;
pub mod types;

pub use error::InputError;
pub use types::{Matrix6x7, Matrix7, Pose, RobotState, Twist, Vector6, Vector7, Wrench};
