//! Command-line argument types shared by several `softcatch` subcommands.

use clap::ValueEnum;
use softcatch_core::limits::RobotModel;

/// Which Franka arm (`--robot`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Arm {
    /// Franka Emika Panda (FER).
    Panda,
    /// Franka Research 3.
    Fr3,
}

impl From<Arm> for RobotModel {
    fn from(a: Arm) -> Self {
        match a {
            Arm::Panda => RobotModel::Panda,
            Arm::Fr3 => RobotModel::Fr3,
        }
    }
}
