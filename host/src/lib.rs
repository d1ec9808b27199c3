//! softcatch-host: the std side of softcatch. The `softcatch` binary is a thin CLI over it.
//!
//! - [`learn`]: the offline learning chain from human demonstrations to a model file.
//! - [`cli`]: argument types shared by several subcommands.
//! - [`config`]: the controller configuration file (TOML).
//! - [`crosscheck`]: the franka-sim catch scene's description, run configuration and metrics.
//! - [`sim`]: one simulated catch on the fixture, its log, metrics and figures.
//! - [`experiment`]: the paper's study and parameter sweeps over simulated catches.
//! - [`campaign`]: `softcatch campaign`, a Monte-Carlo reliability campaign on the fixture.
//! - `logger` (feature `ipc`): `softcatch log`, the controller log channel to CSV.
//! - `sim_ipc` (feature `ipc`): `softcatch sim --ipc`, the catch through the channels.
//! - `robot` (feature `robot`): `softcatch run`, the catching loop on a Franka robot (franka-rs).
//! - [`pose`]: `softcatch pose`, the catching posture searched and scored.
//! - [`netft`]: the bridge from an ATI Net F/T box (RDT over UDP) to wrench samples.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod campaign;
pub mod cli;
pub mod config;
pub mod crosscheck;
pub mod experiment;
pub mod learn;
#[cfg(feature = "ipc")]
pub mod logger;
pub mod netft;
pub mod pose;
#[cfg(feature = "robot")]
pub mod robot;
pub mod sim;
#[cfg(feature = "ipc")]
pub mod sim_ipc;
pub mod thresholds;
