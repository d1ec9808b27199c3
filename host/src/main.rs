//! `softcatch`: impact-friendly catching of falling objects with a Franka arm.
//!
//! The host binary keeps I/O at the edges: it parses the command line and configuration, and
//! hands data to the real-time core in `softcatch-core`.
#![forbid(unsafe_code)]

use std::process::ExitCode;

use clap::{Parser, Subcommand, ValueEnum};
use softcatch_core::limits::{RobotLimits, RobotModel};

/// Impact-friendly catching of falling objects with a Franka Panda or FR3: velocity-matching
/// pre-catch planning, learned post-catch trajectories and variable impedance control.
#[derive(Debug, Parser)]
#[command(name = "softcatch", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Print the joint and Cartesian limits the robot enforces, with their source.
    Limits {
        /// Which arm.
        #[arg(long, value_enum, default_value_t = Arm::Panda)]
        robot: Arm,
    },
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum Arm {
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

fn print_limits(l: &RobotLimits) {
    let j = &l.joint;
    let row = |name: &str, unit: &str, v: &[f64; 7]| {
        let cells: Vec<String> = v.iter().map(|x| format!("{x:>9.4}")).collect();
        println!("{name:<12} {unit:<7} {}", cells.join(" "));
    };
    println!("{:?} limits — {}", l.model, l.source);
    println!(
        "{:<12} {:<7} {}",
        "joint",
        "",
        (1..=7)
            .map(|i| format!("{i:>9}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    row("q_min", "rad", &j.q_min);
    row("q_max", "rad", &j.q_max);
    row("dq_max", "rad/s", &j.dq_max);
    row("ddq_max", "rad/s²", &j.ddq_max);
    row("dddq_max", "rad/s³", &j.dddq_max);
    row("tau_max", "Nm", &j.tau_max);
    row("dtau_max", "Nm/s", &j.dtau_max);
    let c = &l.cartesian;
    println!(
        "translation  {} m/s, {} m/s², {} m/s³",
        c.translational_velocity, c.translational_acceleration, c.translational_jerk
    );
    println!(
        "rotation     {} rad/s, {} rad/s², {} rad/s³",
        c.rotational_velocity, c.rotational_acceleration, c.rotational_jerk
    );
    println!(
        "elbow        {} rad/s, {} rad/s², {} rad/s³",
        c.elbow_velocity, c.elbow_acceleration, c.elbow_jerk
    );
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    match cli.command {
        Command::Limits { robot } => print_limits(RobotLimits::for_model(robot.into())),
    }
    ExitCode::SUCCESS
}
