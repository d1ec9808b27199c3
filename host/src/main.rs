//! `softcatch`: impact-friendly catching of falling objects with a Franka arm.
//!
//! The host binary keeps I/O at the edges: it parses the command line and configuration, and
//! hands data to the real-time core in `softcatch-core`.
#![forbid(unsafe_code)]

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use clap::{Parser, Subcommand, ValueEnum};
use softcatch_core::catcher::{CatcherConfig, Method};
use softcatch_core::limits::RobotLimits;
use softcatch_fixtures::ball::BallPreset;
use softcatch_fixtures::joints::{ElasticJoints, ElasticJointsExt, JointModel};
use softcatch_fixtures::sensor::NetFtFilter;
use softcatch_host::cli::Arm;
use softcatch_host::experiment;
use softcatch_host::learn::demos::recording_csv;
use softcatch_host::learn::motive::{AxisMap, MarkerNames, merge, read_emg, read_motive};
use softcatch_host::learn::{LearnSettings, learn_with_data, plot};
use softcatch_host::sim::{Report, Scenario, load_model, method_name, simulate};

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
    /// Simulate one catch on the built-in fixture (simulated Panda, plate, F/T sensor, ball):
    /// print the paper's metrics, write a per-tick CSV log and figures.
    Sim(SimArgs),
    /// The fixture process of `sim --ipc` (started by it; not for direct use).
    #[command(hide = true)]
    SimFixture(SimArgs),
    /// The paper's study on the fixture: FP-IC, VM-IC and VM-VIC at 27 cm and VM-VIC at 37 cm
    /// (VM trials averaged over 3 seeds), our numbers beside the paper's Table I, which of its
    /// findings hold here, and every run's log and figures.
    Experiment {
        /// Folder for report.md and the runs' logs and figures.
        #[arg(long, default_value = "target/softcatch-experiment")]
        out: PathBuf,
        /// Print one JSON object instead of the report.
        #[arg(long)]
        json: bool,
        /// Controller configuration (TOML).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Post-catch model file (default: the shipped model).
        #[arg(long)]
        model: Option<PathBuf>,
        /// Skip the figures.
        #[arg(long)]
        no_plots: bool,
        /// Run the study on this ball only [default: every preset, one table each].
        #[arg(long, value_enum)]
        ball: Option<BallArg>,
    },
    /// Sweep simulated catches over ranges (comma-separated lists) of method, height, release
    /// offset, ball mass and contact parameters, with seeds; a CSV of every run and a summary
    /// per method.
    Sweep(SweepArgs),
    /// A Monte-Carlo reliability campaign: conditions drawn from documented distributions
    /// (drop, ball, model mismatch, sensor and trigger errors), each run with every method;
    /// success rates with Wilson intervals, a failure taxonomy, figures and replay files.
    Campaign(softcatch_host::campaign::CampaignArgs),
    /// Search the redundant arm's plate-up configurations for the best catching posture (speed
    /// and acceleration capacity down, reflected mass along the normal, impact forecast,
    /// margins, room to travel) and print its figures beside the current default's.
    Pose(softcatch_host::pose::PoseArgs),
    /// Print the joint and Cartesian limits the robot enforces, with their source.
    Limits {
        /// Which arm.
        #[arg(long, value_enum, default_value_t = Arm::Panda)]
        robot: Arm,
    },
    /// Learn the post-catch model (trajectory GMM, human variable stiffness, KMP tables) from
    /// human demonstrations and write it as one model file.
    Learn {
        /// Folder with `trials.csv` and `trial_NN_<rate>hz.csv` (schema: fixtures/demos/README.md).
        #[arg(long)]
        demos: PathBuf,
        /// Model file to write (JSON).
        #[arg(long)]
        out: PathBuf,
        /// Recording rate to learn from, Hz.
        #[arg(long, default_value_t = LearnSettings::default().rate_hz)]
        rate_hz: u32,
        /// Also write PNG figures of the demonstrations, the learned stiffness and an adapted
        /// KMP into this folder.
        #[arg(long)]
        plot: Option<PathBuf>,
    },
    /// Convert an OptiTrack Motive CSV marker export plus an EMG file into one demonstration
    /// recording (the schema of fixtures/demos/README.md).
    ImportMotive {
        /// Motive CSV export with the header enabled.
        #[arg(long)]
        markers: PathBuf,
        /// EMG CSV `time,right_biceps,left_biceps` on the same clock, normalised to [0, 1].
        #[arg(long)]
        emg: PathBuf,
        /// Motive marker names: `right_shoulder=NAME,right_elbow=NAME,right_hand=NAME,
        /// left_shoulder=NAME,left_elbow=NAME,left_hand=NAME`.
        #[arg(long)]
        map: String,
        /// Demonstration axes from Motive axes (Motive's default is y up).
        #[arg(long, default_value = "x=z,y=x,z=y")]
        axes: String,
        /// Longest occlusion gap, in frames, filled by linear interpolation.
        #[arg(long, default_value_t = 5)]
        max_gap: usize,
        /// Recording to write, e.g. `trial_01_120hz.csv`.
        #[arg(long)]
        out: PathBuf,
    },
    /// Stream an ATI Net F/T box (RDT over UDP) and print the rate, the losses and the latest
    /// wrench once per second; built with the `ipc` feature, also publish every sample on the
    /// shared-memory wrench channel. Ctrl-C or SIGTERM stops the stream cleanly.
    Netft(NetftArgs),
    /// Record the controller log channel (and optionally the wrench channel) to CSV, every
    /// record in order, losses counted and reported (`ipc` builds only); Ctrl-C or SIGTERM ends
    /// the recording cleanly.
    Log(LogArgs),
    /// Catch on a Franka robot (`robot` builds): connect over FCI, set the collision
    /// thresholds and load, move gently to the start pose, then run the 1 kHz torque loop with
    /// the wrench, object and release samples from the shared-memory channels; Ctrl-C ends the
    /// motion cleanly. Exit codes: 0 done, 2 bad usage or configuration, 3 channels, 4 no
    /// sensor stream, 5 connection, 6 robot not ready or a refused command, 7 reflex or control
    /// exception, 8 finished in the controller's safe hold, 130 interrupted during the start
    /// move.
    Run(RunArgs),
    /// Publish a constant wrench on the wrench channel at a fixed rate: a stand-in sensor for
    /// dry runs of `softcatch run` without an F/T sensor and for tests (`ipc` builds). Run
    /// `run` with `--config fixtures/franka-sim/dry-run.toml` (a massless plate) beside it, or
    /// the plate's own inertia, which a constant reading never shows, looks like a contact.
    FakeWrench(FakeWrenchArgs),
    /// Describe the franka-sim catch scene of a drop (JSON on stdout: posture, tool, load,
    /// ball and its fixed-plate impact) and write the `run` configuration for it
    /// (`fixtures/franka-sim/catch` calls this).
    #[command(hide = true)]
    Scene(SceneArgs),
    /// The paper's metrics of a recorded trace (the franka-sim catch scene's schema,
    /// `softcatch_host::crosscheck::TRACE_COLUMNS`), by the fixture's metric code: one JSON
    /// object with the field names of `sim --json`.
    Metrics {
        /// The trace (CSV with a header line).
        #[arg(long)]
        trace: PathBuf,
        /// Mass of the ball, kg.
        #[arg(long)]
        ball_mass: f64,
    },
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
struct SceneArgs {
    /// Drop height: the ball's lowest point above the plate, m.
    #[arg(long, default_value_t = Scenario::default().height)]
    height: f64,
    /// Ball preset.
    #[arg(long, value_enum, default_value_t = BallArg::Rubber)]
    ball: BallArg,
    /// Release point relative to the plate centre along the base x axis, m.
    #[arg(long, default_value_t = 0.0)]
    offset_x: f64,
    /// Release point relative to the plate centre along the base y axis, m.
    #[arg(long, default_value_t = 0.0)]
    offset_y: f64,
    /// Also write the `softcatch run` configuration for this ball and plate here (TOML).
    #[arg(long)]
    run_config: Option<PathBuf>,
}

fn run_scene(a: &SceneArgs) -> Result<(), Box<dyn std::error::Error>> {
    let scenario = Scenario {
        robot: softcatch_core::limits::RobotModel::Fr3,
        height: a.height,
        offset_x: a.offset_x,
        offset_y: a.offset_y,
        ..Scenario::default()
    }
    .with_ball(a.ball.into());
    let scene = softcatch_host::crosscheck::scene(&scenario)?;
    if let Some(path) = &a.run_config {
        std::fs::write(path, softcatch_host::crosscheck::run_config(&scenario)?)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))?;
    }
    println!("{scene}");
    Ok(())
}

fn run_metrics(trace: &Path, ball_mass: f64) -> Result<(), Box<dyn std::error::Error>> {
    use softcatch_host::crosscheck::{read_trace, trace_report};
    let text = std::fs::read_to_string(trace)
        .map_err(|e| format!("cannot read {}: {e}", trace.display()))?;
    let t = read_trace(&text).map_err(|e| format!("{}: {e}", trace.display()))?;
    let report = trace_report(&t, ball_mass).map_err(|e| format!("{}: {e}", trace.display()))?;
    let mut fields = report.json_fields();
    fields.insert("samples".into(), t.samples.len().into());
    fields.insert("end_time_s".into(), report.end_time.into());
    println!("{}", serde_json::Value::Object(fields));
    Ok(())
}

#[derive(Debug, Clone, Copy, ValueEnum)]
enum RealtimeArg {
    /// Real-time kernel and SCHED_FIFO required (a real robot).
    Enforce,
    /// Any kernel (simulators only).
    Ignore,
}

#[derive(Debug, clap::Args)]
struct RunArgs {
    /// Robot address: HOST or HOST:PORT (FCI command port 1337 by default).
    #[arg(long)]
    robot: String,
    /// Configuration (TOML): the controller's sections and `[robot]` (start pose, tool,
    /// collision thresholds); see the softcatch_host::config docs.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Post-catch model file (default: the shipped model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Catching method.
    #[arg(long, value_enum, default_value_t = MethodArg::VmVic)]
    method: MethodArg,
    /// Scheduling of the control thread.
    #[arg(long, value_enum, default_value_t = RealtimeArg::Enforce)]
    realtime: RealtimeArg,
    /// Clear a reflex with the robot's automatic error recovery before starting.
    #[arg(long)]
    recover: bool,
    /// End the motion after this many seconds of the catching loop (default: Ctrl-C).
    #[arg(long)]
    duration: Option<f64>,
    /// Rehearse without a ball: a virtual object released this high above the plate, m.
    #[arg(long)]
    virtual_drop: Option<f64>,
    /// Loop time of the virtual release, s.
    #[arg(long, default_value_t = 0.5)]
    virtual_drop_after: f64,
    /// Seconds to wait for a live wrench stream before refusing to move.
    #[arg(long, default_value_t = 2.0)]
    sensor_timeout: f64,
    /// Service name prefix of the shared-memory channels.
    #[arg(long, default_value = "softcatch")]
    prefix: String,
    /// Print the report as one JSON object.
    #[arg(long)]
    json: bool,
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
struct FakeWrenchArgs {
    /// Force, sensor frame, N: FX,FY,FZ.
    #[arg(long, value_delimiter = ',', default_value = "0,0,0")]
    force: Vec<f64>,
    /// Samples per second.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Stop after this many seconds (default: until killed).
    #[arg(long)]
    duration: Option<f64>,
    /// Service name prefix of the shared-memory channels.
    #[arg(long, default_value = "softcatch")]
    prefix: String,
}

#[cfg(feature = "ipc")]
fn positive_seconds(flag: &str, v: f64) -> Result<std::time::Duration, Box<dyn std::error::Error>> {
    if v.is_finite() && v > 0.0 {
        Ok(std::time::Duration::from_secs_f64(v))
    } else {
        Err(format!("{flag} must be a positive number of seconds, got {v}").into())
    }
}

#[cfg(feature = "robot")]
fn run_robot(a: &RunArgs) -> ExitCode {
    use softcatch_host::robot::{self, Realtime, RunOptions, VirtualDrop};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    // Everything is validated before anything connects.
    let options = (|| -> Result<RunOptions, Box<dyn std::error::Error>> {
        let method: Method = a.method.into();
        let mut catcher = catcher_config(a.config.as_deref())?;
        catcher.method = method;
        let robot_config = match &a.config {
            Some(p) => softcatch_host::config::load_robot(p)?,
            None => softcatch_host::config::RobotConfig::default(),
        };
        let model = match method {
            Method::FpIc => None,
            _ => Some(load_model(a.model.as_deref())?),
        };
        if let Some(d) = a.duration {
            positive_seconds("--duration", d)?;
        }
        let virtual_drop = match a.virtual_drop {
            Some(h) if h.is_finite() && h > 0.0 && h <= 2.0 => Some(VirtualDrop {
                height: h,
                after: positive_seconds("--virtual-drop-after", a.virtual_drop_after)?
                    .as_secs_f64(),
            }),
            Some(h) => return Err(format!("--virtual-drop must be in (0, 2] m, got {h}").into()),
            None => None,
        };
        Ok(RunOptions {
            address: a.robot.clone(),
            realtime: match a.realtime {
                RealtimeArg::Enforce => Realtime::Enforce,
                RealtimeArg::Ignore => Realtime::Ignore,
            },
            catcher,
            robot: robot_config,
            model,
            prefix: a.prefix.clone(),
            duration: a.duration,
            recover: a.recover,
            virtual_drop,
            sensor_timeout: positive_seconds("--sensor-timeout", a.sensor_timeout)?,
        })
    })();
    let options = match options {
        Ok(o) => o,
        Err(e) => {
            eprintln!("softcatch run: {e}");
            return ExitCode::from(2);
        }
    };
    let stop = Arc::new(AtomicBool::new(false));
    let flag = Arc::clone(&stop);
    if let Err(e) = ctrlc::set_handler(move || flag.store(true, Ordering::Relaxed)) {
        eprintln!("softcatch run: cannot install the Ctrl-C handler: {e}");
        return ExitCode::FAILURE;
    }
    match robot::run(options, stop) {
        Ok(report) => {
            if a.json {
                println!("{}", report.to_json());
            } else {
                println!("softcatch run — {} ({})", a.robot, report.fci_version);
                for (key, value) in report.to_json().as_object().into_iter().flatten() {
                    println!("  {key:<28} {value}");
                }
            }
            if let Some(f) = report.fault {
                eprintln!(
                    "softcatch run: the controller faulted ({f:?}) and held the arm until the \
                     motion was finished"
                );
            }
            if !report.reflexes.is_empty() {
                eprintln!("softcatch run: reflexes: {}", report.reflexes.join(", "));
                return ExitCode::from(7);
            }
            ExitCode::from(report.exit_code())
        }
        Err(e) => {
            eprintln!("softcatch run: {e}");
            ExitCode::from(e.exit_code())
        }
    }
}

#[cfg(not(feature = "robot"))]
fn run_robot(_: &RunArgs) -> ExitCode {
    eprintln!(
        "softcatch run: this build has no robot support; build with \
         `cargo build --release -p softcatch-host --features robot`"
    );
    ExitCode::from(2)
}

#[cfg(feature = "ipc")]
fn run_fake_wrench(a: &FakeWrenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    use softcatch_host::netft::{Clock, MonotonicClock};
    use softcatch_shm::{Header, WrenchSample};
    let force: [f64; 3] = a
        .force
        .as_slice()
        .try_into()
        .map_err(|_| format!("--force needs 3 values FX,FY,FZ, got {}", a.force.len()))?;
    if force.iter().any(|f| !f.is_finite()) {
        return Err(format!("--force must be finite, got {force:?}").into());
    }
    if !(a.rate.is_finite() && a.rate > 0.0) {
        return Err(format!(
            "--rate must be a positive number of samples per second, got {}",
            a.rate
        )
        .into());
    }
    let period = std::time::Duration::from_secs_f64(1.0 / a.rate);
    let duration = a
        .duration
        .map(|d| positive_seconds("--duration", d))
        .transpose()?;
    let channels = softcatch_shm::ipc::Channels::new(&a.prefix, "softcatch-fake-wrench")?;
    let mut publisher = channels.wrench()?.publisher()?;
    let clock = MonotonicClock;
    let start = Instant::now();
    let mut next = start;
    let mut sequence = 0u64;
    loop {
        sequence += 1;
        let mut sample = WrenchSample::new(Header::new(clock.now_ns(), sequence), force, [0.0; 3]);
        sample.status = WrenchSample::STATUS_TARED;
        publisher.publish(sample)?;
        if duration.is_some_and(|d| start.elapsed() >= d) {
            break;
        }
        next += period;
        if let Some(wait) = next.checked_duration_since(Instant::now()) {
            std::thread::sleep(wait);
        }
    }
    eprintln!("softcatch fake-wrench: published {sequence} samples");
    Ok(())
}

#[cfg(not(feature = "ipc"))]
fn run_fake_wrench(_: &FakeWrenchArgs) -> Result<(), Box<dyn std::error::Error>> {
    Err("fake-wrench needs a build with the ipc feature".into())
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
struct SimArgs {
    /// The arm: inertials, limits and catching pose of the fixture and the controller.
    #[arg(long, value_enum, default_value_t = Arm::Panda)]
    robot: Arm,
    /// Drop height: the ball's lowest point above the plate, m.
    #[arg(long, default_value_t = Scenario::default().height)]
    height: f64,
    /// Catching method.
    #[arg(long, value_enum, default_value_t = MethodArg::VmVic)]
    method: MethodArg,
    /// Ball preset (`rubber`: a lively solid rubber ball; `soft`: a deformable, strongly
    /// damped one); the four flags below override its values one by one.
    /// [default: the configuration's `[ball]` preset, else rubber]
    #[arg(long, value_enum)]
    ball: Option<BallArg>,
    /// Ball mass, kg [default: the preset's].
    #[arg(long)]
    ball_mass: Option<f64>,
    /// Ball radius, m [default: the preset's].
    #[arg(long)]
    ball_radius: Option<f64>,
    /// Ball–plate coefficient of restitution [default: the preset's].
    #[arg(long)]
    restitution: Option<f64>,
    /// Ball–plate Hunt–Crossley contact stiffness, N/m^n [default: the preset's].
    #[arg(long)]
    contact_stiffness: Option<f64>,
    /// The fixture's joints: elastic (motor, gear spring, the robot's torque controller) or
    /// rigid.
    #[arg(long, value_enum, default_value_t = JointsArg::Elastic)]
    joints: JointsArg,
    /// Elastic joints' stiffness as a multiple of the documented default (its range is ×0.3
    /// to ×3).
    #[arg(long, default_value_t = 1.0)]
    joint_stiffness: f64,
    /// The Net F/T box's low-pass filter: none, 838, 326, 152, 73, 35, 18, 8 or 5 (Hz).
    #[arg(long, default_value = "none", value_parser = ft_filter)]
    ft_filter: NetFtFilter,
    /// Release point relative to the plate centre along x, m.
    #[arg(long, default_value_t = 0.0)]
    offset_x: f64,
    /// Release point relative to the plate centre along y, m.
    #[arg(long, default_value_t = 0.0)]
    offset_y: f64,
    /// F/T sensor force noise, standard deviation per axis, N.
    #[arg(long, default_value_t = Scenario::default().noise)]
    noise: f64,
    /// Seed of the sensor noise.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Simulated time, s.
    #[arg(long, default_value_t = Scenario::default().duration)]
    duration: f64,
    /// Controller configuration (TOML; every key optional, see the softcatch_host::config docs).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Rerun the scenario of a replay file (`softcatch campaign` writes them): every scenario
    /// flag above is taken from the file instead.
    #[arg(long)]
    replay: Option<PathBuf>,
    /// Post-catch model file (default: the shipped model learned from fixtures/demos).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Folder for the CSV log and the figures.
    #[arg(long, default_value = "target/softcatch-sim")]
    out: PathBuf,
    /// Print one JSON object instead of the table.
    #[arg(long)]
    json: bool,
    /// Skip the figures (the CSV log is still written).
    #[arg(long)]
    no_plots: bool,
    /// Run through the shared-memory channels (`ipc` builds): the fixture in its own process
    /// publishes the wrench and object samples, the controller reads them from the channels,
    /// `softcatch log` records the controller log.
    #[arg(long)]
    ipc: bool,
    /// Service name prefix for `--ipc` (default: one of this run's own).
    #[arg(long)]
    prefix: Option<String>,
    /// With `--ipc`: the fixture stops publishing wrench samples at this simulated time, s (a
    /// sensor bridge that died: the controller must fault and hold).
    #[arg(long)]
    stop_wrench_after: Option<f64>,
}

impl SimArgs {
    fn scenario(&self) -> Result<Scenario, Box<dyn std::error::Error>> {
        if let Some(path) = &self.replay {
            return Ok(softcatch_host::sim::replay::read(path)?);
        }
        let file = match &self.config {
            Some(path) => softcatch_host::config::load_ball(path)?,
            None => softcatch_host::config::BallConfig::default(),
        };
        let preset = self
            .ball
            .map(BallPreset::from)
            .or(file.preset)
            .unwrap_or_default();
        let mut s = Scenario {
            method: self.method.into(),
            robot: self.robot.into(),
            height: self.height,
            joints: self.joints.model(self.joint_stiffness),
            ft_filter: self.ft_filter,
            offset_x: self.offset_x,
            offset_y: self.offset_y,
            noise: self.noise,
            seed: self.seed,
            duration: self.duration,
            ..Scenario::default()
        }
        .with_ball(preset);
        let overrides = [
            (&mut s.ball_mass, self.ball_mass.or(file.mass)),
            (&mut s.ball_radius, self.ball_radius.or(file.radius)),
            (&mut s.restitution, self.restitution.or(file.restitution)),
            (
                &mut s.contact_stiffness,
                self.contact_stiffness.or(file.contact_stiffness),
            ),
        ];
        for (field, value) in overrides {
            if let Some(v) = value {
                *field = v;
            }
        }
        Ok(s)
    }
}

/// `sim --ipc`: the report and the files written (the logger's CSV).
#[cfg(feature = "ipc")]
fn run_sim_ipc(
    a: &SimArgs,
    scenario: &Scenario,
) -> Result<(Report, Vec<PathBuf>), Box<dyn std::error::Error>> {
    let config = catcher_config(a.config.as_deref())?;
    let model = load_model(a.model.as_deref())?;
    let prefix = a
        .prefix
        .clone()
        .unwrap_or_else(|| format!("softcatch-sim/{}", std::process::id()));
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let log_path = a
        .out
        .join(format!("{}_ipc_log.csv", method_name(scenario.method)));
    let mut args: Vec<String> = vec![
        "--robot".into(),
        match scenario.robot {
            softcatch_core::limits::RobotModel::Panda => "panda",
            softcatch_core::limits::RobotModel::Fr3 => "fr3",
        }
        .into(),
        "--method".into(),
        method_name(scenario.method).into(),
        "--ball".into(),
        scenario.ball.name().into(),
        "--joints".into(),
        scenario.joints.name().into(),
        "--ft-filter".into(),
        scenario.ft_filter.name().into(),
    ];
    for (flag, v) in [
        ("--height", a.height),
        ("--ball-mass", scenario.ball_mass),
        ("--ball-radius", scenario.ball_radius),
        ("--restitution", scenario.restitution),
        ("--contact-stiffness", scenario.contact_stiffness),
        ("--joint-stiffness", a.joint_stiffness),
        ("--offset-x", a.offset_x),
        ("--offset-y", a.offset_y),
        ("--noise", a.noise),
        ("--duration", a.duration),
    ] {
        args.push(flag.into());
        args.push(format!("{v:e}"));
    }
    args.push("--seed".into());
    args.push(a.seed.to_string());
    if let Some(t) = a.stop_wrench_after {
        args.push("--stop-wrench-after".into());
        args.push(format!("{t:e}"));
    }
    let exe = std::env::current_exe()?;
    let report = softcatch_host::sim_ipc::run_controller(
        &exe,
        scenario,
        &args,
        &config,
        Some(model),
        &prefix,
        &log_path,
    )?;
    Ok((report, vec![log_path]))
}

#[cfg(not(feature = "ipc"))]
fn run_sim_ipc(
    _: &SimArgs,
    _: &Scenario,
) -> Result<(Report, Vec<PathBuf>), Box<dyn std::error::Error>> {
    Err("--ipc needs a build with the ipc feature: `cargo run --release -p softcatch-host --features ipc -- sim --ipc`".into())
}

#[cfg(feature = "ipc")]
fn run_sim_fixture(a: &SimArgs) -> Result<(), Box<dyn std::error::Error>> {
    let prefix = a.prefix.as_deref().ok_or("sim-fixture needs --prefix")?;
    softcatch_host::sim_ipc::run_fixture(
        &a.scenario()?,
        prefix,
        a.stop_wrench_after,
        std::io::stdin().lock(),
        std::io::stdout().lock(),
    )?;
    Ok(())
}

#[cfg(not(feature = "ipc"))]
fn run_sim_fixture(_: &SimArgs) -> Result<(), Box<dyn std::error::Error>> {
    Err("sim-fixture needs a build with the ipc feature".into())
}

#[derive(Debug, clap::Args)]
#[command(allow_negative_numbers = true)]
struct SweepArgs {
    /// Methods.
    #[arg(
        long,
        value_enum,
        value_delimiter = ',',
        default_value = "fp-ic,vm-ic,vm-vic"
    )]
    methods: Vec<MethodArg>,
    /// Drop heights, m.
    #[arg(long, value_delimiter = ',', default_value = "0.17,0.27,0.37")]
    heights: Vec<f64>,
    /// Release offsets along x, m.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    offsets_x: Vec<f64>,
    /// Release offsets along y, m.
    #[arg(long, value_delimiter = ',', default_value = "0")]
    offsets_y: Vec<f64>,
    /// Ball presets.
    #[arg(long, value_enum, value_delimiter = ',', default_value = "rubber")]
    ball: Vec<BallArg>,
    /// Ball masses, kg [default: each preset's].
    #[arg(long, value_delimiter = ',')]
    ball_masses: Vec<f64>,
    /// Contact stiffnesses, N/m^n [default: each preset's].
    #[arg(long, value_delimiter = ',')]
    contact_stiffness: Vec<f64>,
    /// Restitution coefficients [default: each preset's].
    #[arg(long, value_delimiter = ',')]
    restitution: Vec<f64>,
    /// The fixture's joints.
    #[arg(long, value_enum, default_value_t = JointsArg::Elastic)]
    joints: JointsArg,
    /// Elastic joints' stiffness as multiples of the documented default (its range is ×0.3
    /// to ×3).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    joint_stiffness: Vec<f64>,
    /// Seeds per combination (trials: seeded sensor noise and release jitter).
    #[arg(long, default_value_t = 3)]
    seeds: u64,
    /// Simulated time per run, s.
    #[arg(long, default_value_t = Scenario::default().duration)]
    duration: f64,
    /// Controller configuration (TOML).
    #[arg(long)]
    config: Option<PathBuf>,
    /// Post-catch model file (default: the shipped model).
    #[arg(long)]
    model: Option<PathBuf>,
    /// Folder for sweep.csv and summary.md.
    #[arg(long, default_value = "target/softcatch-sweep")]
    out: PathBuf,
    /// No progress bar.
    #[arg(long)]
    quiet: bool,
}

fn catcher_config(path: Option<&Path>) -> Result<CatcherConfig, Box<dyn std::error::Error>> {
    Ok(match path {
        Some(path) => softcatch_host::config::load(path, CatcherConfig::default())?,
        None => CatcherConfig::default(),
    })
}

fn run_experiment(
    out: &Path,
    json: bool,
    config: Option<&Path>,
    model: Option<&Path>,
    plots: bool,
    ball: Option<BallPreset>,
) -> Result<(), Box<dyn std::error::Error>> {
    let config = catcher_config(config)?;
    let model = load_model(model)?;
    let balls = ball.map_or_else(|| BallPreset::ALL.to_vec(), |b| vec![b]);
    let start = Instant::now();
    let mut studies = Vec::new();
    for ball in balls {
        studies.push(experiment::run_study(&config, model.clone(), ball)?);
    }
    let report = experiment::write_studies(&studies, out, plots)?;
    if json {
        let studies: Vec<_> = studies.iter().map(experiment::Study::to_json).collect();
        println!(
            "{}",
            serde_json::json!({"studies": studies, "wall_time_s": start.elapsed().as_secs_f64()})
        );
    } else {
        for study in &studies {
            println!("## The {} ball\n\n{}", study.ball.name(), study.markdown());
        }
        println!(
            "wrote {} and the runs' logs{}",
            report.display(),
            if plots { " and figures" } else { "" }
        );
    }
    Ok(())
}

fn run_sweep(a: &SweepArgs) -> Result<(), Box<dyn std::error::Error>> {
    let spec = experiment::SweepSpec {
        methods: a.methods.iter().map(|&m| m.into()).collect(),
        heights: a.heights.clone(),
        offsets_x: a.offsets_x.clone(),
        offsets_y: a.offsets_y.clone(),
        balls: a.ball.iter().map(|&b| b.into()).collect(),
        ball_masses: a.ball_masses.clone(),
        contact_stiffnesses: a.contact_stiffness.clone(),
        restitutions: a.restitution.clone(),
        joints: match a.joints {
            JointsArg::Rigid => vec![JointModel::Rigid],
            JointsArg::Elastic => a
                .joint_stiffness
                .iter()
                .map(|&k| a.joints.model(k))
                .collect(),
        },
        seeds: a.seeds,
        duration: a.duration,
    };
    let scenarios = spec.scenarios();
    if scenarios.is_empty() {
        return Err("the sweep is empty: every list needs a value and --seeds must be ≥ 1".into());
    }
    for s in &scenarios {
        s.validate()?;
    }
    let config = catcher_config(a.config.as_deref())?;
    let model = load_model(a.model.as_deref())?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let bar = if a.quiet {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(scenarios.len() as u64)
    };
    let mut csv = String::from(experiment::SWEEP_HEADER);
    csv.push('\n');
    let mut runs = Vec::with_capacity(scenarios.len());
    for s in &scenarios {
        let run = simulate(s, &config, Some(model.clone()))?;
        csv.push_str(&experiment::sweep_row(&run));
        csv.push('\n');
        runs.push(run);
        bar.inc(1);
    }
    bar.finish_and_clear();
    let csv_path = a.out.join("sweep.csv");
    std::fs::write(&csv_path, csv).map_err(|e| format!("{}: {e}", csv_path.display()))?;
    let summary = experiment::sweep_summary(&runs);
    let summary_path = a.out.join("summary.md");
    std::fs::write(&summary_path, &summary)
        .map_err(|e| format!("{}: {e}", summary_path.display()))?;
    print!("{summary}");
    println!(
        "wrote {} ({} runs) and {}",
        csv_path.display(),
        runs.len(),
        summary_path.display()
    );
    Ok(())
}

/// Catching method on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum MethodArg {
    /// Fixed position, constant impedance (the paper's baseline).
    FpIc,
    /// Velocity matching, KMP, constant impedance.
    VmIc,
    /// Velocity matching, KMP, human variable stiffness.
    VmVic,
}

/// A Net F/T filter setting by its name (`none` or the cut-off in Hz).
fn ft_filter(name: &str) -> Result<NetFtFilter, String> {
    NetFtFilter::from_name(name)
        .filter(|f| !matches!(f, NetFtFilter::Custom(_)))
        .ok_or_else(|| {
            let names: Vec<&str> = NetFtFilter::ALL.iter().map(|f| f.name()).collect();
            format!(
                "unknown Net F/T filter `{name}`: one of {}",
                names.join(", ")
            )
        })
}

/// Ball preset on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum BallArg {
    /// A lively solid rubber ball (the fixture's first ball).
    Rubber,
    /// A deformable, strongly damped ball (the paper's, as described).
    Soft,
}

impl From<BallArg> for BallPreset {
    fn from(b: BallArg) -> Self {
        match b {
            BallArg::Rubber => BallPreset::Rubber,
            BallArg::Soft => BallPreset::Soft,
        }
    }
}

/// The fixture's joint model on the command line.
#[derive(Debug, Clone, Copy, ValueEnum)]
enum JointsArg {
    /// Rigid joints: τ_J is the torque set-point.
    Rigid,
    /// Elastic joints with motors and the robot's torque controller.
    Elastic,
}

impl JointsArg {
    /// The joint model, elastic stiffness scaled by `stiffness` (× the default).
    fn model(self, stiffness: f64) -> JointModel {
        match self {
            Self::Rigid => JointModel::Rigid,
            Self::Elastic => JointModel::Elastic(ElasticJoints::default().scaled(stiffness)),
        }
    }
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::FpIc => Method::FpIc,
            MethodArg::VmIc => Method::VmIc,
            MethodArg::VmVic => Method::VmVic,
        }
    }
}

fn run_sim(a: &SimArgs) -> Result<(), Box<dyn std::error::Error>> {
    if a.replay.is_some() && a.ipc {
        // The fixture process takes its scenario from flags, which carry no disturbances.
        return Err("--replay runs in process only: drop --ipc".into());
    }
    let scenario = a.scenario()?;
    scenario.validate()?;
    let (report, files) = if a.ipc {
        run_sim_ipc(a, &scenario)?
    } else {
        run_sim_in_process(a, &scenario)?
    };
    if a.json {
        println!("{}", report.to_json());
    } else {
        print!("{}", report.table());
        for f in &files {
            println!("  wrote {}", f.display());
        }
    }
    Ok(())
}

/// `sim`: the report and the files written (the CSV log, the figures).
fn run_sim_in_process(
    a: &SimArgs,
    scenario: &Scenario,
) -> Result<(Report, Vec<PathBuf>), Box<dyn std::error::Error>> {
    let config = catcher_config(a.config.as_deref())?;
    let model = load_model(a.model.as_deref())?;
    let run = simulate(scenario, &config, Some(model))?;
    std::fs::create_dir_all(&a.out)
        .map_err(|e| format!("cannot create {}: {e}", a.out.display()))?;
    let csv = a
        .out
        .join(format!("{}_log.csv", method_name(scenario.method)));
    run.write_csv(&csv)?;
    let mut files = vec![csv];
    if !a.no_plots {
        files.extend(run.write_plots(&a.out)?);
    }
    Ok((run.report(), files))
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

fn run_learn(
    demos: &Path,
    out: &Path,
    rate_hz: u32,
    plot_dir: Option<&Path>,
) -> Result<(), Box<dyn std::error::Error>> {
    let start = Instant::now();
    let settings = LearnSettings {
        rate_hz,
        ..LearnSettings::default()
    };
    let learned = learn_with_data(demos, &settings)?;
    let model = &learned.model;
    // Refuse to write a file this build could not load back.
    let runtime = model.build()?;
    std::fs::write(out, model.to_json())?;
    println!(
        "learned from trials {:?} at {} Hz: trajectory GMM {} components ({} EM iterations), \
         stiffness GMM {} components ({} iterations), KMP {} points; wrote {} in {:.3} s",
        model.provenance.trials,
        rate_hz,
        model.trajectory.components.len(),
        model.trajectory.iterations,
        model.stiffness.gmm.components.len(),
        model.stiffness.gmm.iterations,
        model.kmp.inputs.len(),
        out.display(),
        start.elapsed().as_secs_f64()
    );
    for note in &learned.notes {
        println!("note: {note}");
    }
    if let Some(dir) = plot_dir {
        let start = Instant::now();
        let files = plot::write_figures(dir, &runtime, &learned.trials, settings.window)?;
        for f in &files {
            println!("wrote {}", f.display());
        }
        println!("figures in {:.3} s", start.elapsed().as_secs_f64());
    }
    Ok(())
}

fn run_import(
    markers: &Path,
    emg: &Path,
    map: &str,
    axes: &str,
    max_gap: usize,
    out: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let names = MarkerNames::parse(map)?;
    let axes = AxisMap::parse(axes)?;
    let frames = read_motive(markers, &names, &axes, max_gap)?;
    let rec = merge(markers, &frames, &read_emg(emg)?)?;
    let comment = format!(
        "imported from {} and {} by softcatch {}",
        markers.display(),
        emg.display(),
        env!("CARGO_PKG_VERSION")
    );
    std::fs::write(out, recording_csv(&rec, &comment))?;
    println!("wrote {} ({} samples)", out.display(), rec.samples.len());
    Ok(())
}

#[derive(Debug, clap::Args)]
struct LogArgs {
    /// CSV file for the controller log.
    #[arg(long)]
    out: PathBuf,
    /// Also record the wrench channel into this CSV file.
    #[arg(long)]
    wrench: Option<PathBuf>,
    /// Stop after this many seconds.
    #[arg(long)]
    duration: Option<f64>,
    /// Stop once the controller log has been silent this many seconds after its first record.
    #[arg(long, default_value_t = 1.0)]
    until_silent: f64,
    /// Service name prefix of the shared-memory channels.
    #[arg(long, default_value = "softcatch")]
    prefix: String,
}

#[cfg(feature = "ipc")]
fn run_log(a: &LogArgs) -> Result<(), Box<dyn std::error::Error>> {
    use softcatch_host::logger::{LogSettings, record};
    // Ctrl-C and SIGTERM end the recording cleanly: the files are complete and the
    // subscribers dropped.
    static STOP: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(false);
    ctrlc::set_handler(|| STOP.store(true, std::sync::atomic::Ordering::Relaxed))
        .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
    let settings = LogSettings {
        stop: Some(&STOP),
        duration: a
            .duration
            .map(|d| positive_seconds("--duration", d))
            .transpose()?,
        until_silent: positive_seconds("--until-silent", a.until_silent)?,
    };
    let (log, wrench) = record(&a.prefix, &a.out, a.wrench.as_deref(), &settings, |name| {
        println!("logging {name}");
    })?;
    let line = |what: &str, path: &Path, s: &softcatch_host::logger::ChannelSummary| {
        println!(
            "{what}: {} records, {} lost, sequences {:?} -> {}",
            s.records,
            s.lost,
            s.sequences,
            path.display()
        );
    };
    line("controller log", &a.out, &log);
    if let (Some(w), Some(path)) = (wrench, &a.wrench) {
        line("wrench", path, &w);
    }
    Ok(())
}

#[cfg(not(feature = "ipc"))]
fn run_log(_: &LogArgs) -> Result<(), Box<dyn std::error::Error>> {
    Err("built without the ipc feature: rebuild with `--features ipc` to record channels".into())
}

#[derive(Debug, clap::Args)]
struct NetftArgs {
    /// IP address of the Net F/T box (its factory setting is 192.168.1.1).
    #[arg(long)]
    address: std::net::IpAddr,
    /// RDT UDP port of the box.
    #[arg(long, default_value_t = softcatch_host::netft::RDT_PORT)]
    port: u16,
    /// The RDT output rate set on the box's configuration page, Hz (RDT cannot set it):
    /// samples are stale after ten periods without one.
    #[arg(long, default_value_t = 1000.0)]
    rate: f64,
    /// Counts per N, from the box's configuration page.
    #[arg(long, default_value_t = softcatch_host::netft::CountsPerUnit::default().counts_per_force)]
    counts_per_force: f64,
    /// Counts per Nm, from the box's configuration page.
    #[arg(long, default_value_t = softcatch_host::netft::CountsPerUnit::default().counts_per_torque)]
    counts_per_torque: f64,
    /// Set the software bias (tare) before streaming: the current load reads zero.
    #[arg(long)]
    tare: bool,
    /// Stop after this many seconds (default: run until interrupted; an interrupted run sends
    /// no stop, the box streams until its next request).
    #[arg(long)]
    duration: Option<f64>,
    /// Service name prefix of the shared-memory channels (`ipc` builds only).
    #[arg(long, default_value = "softcatch")]
    prefix: String,
}

fn run_netft(a: &NetftArgs) -> Result<(), Box<dyn std::error::Error>> {
    use softcatch_host::netft::{CountsPerUnit, NetFtClient, NetFtSettings, report_line};
    use std::time::Duration;
    if !(a.rate.is_finite() && a.rate > 0.0) {
        return Err(format!("--rate must be positive, got {}", a.rate).into());
    }
    let duration = match a.duration {
        Some(s) if s.is_finite() && s > 0.0 => Some(Duration::from_secs_f64(s)),
        Some(s) => return Err(format!("--duration must be positive, got {s}").into()),
        None => None,
    };
    let counts = CountsPerUnit {
        counts_per_force: a.counts_per_force,
        counts_per_torque: a.counts_per_torque,
    };
    if counts.validate().is_err() {
        return Err(format!(
            "--counts-per-force and --counts-per-torque must be positive, got {} and {}",
            a.counts_per_force, a.counts_per_torque
        )
        .into());
    }
    let settings = NetFtSettings {
        address: std::net::SocketAddr::new(a.address, a.port),
        counts,
        stale_after: Duration::from_secs_f64(10.0 / a.rate),
    };
    #[cfg(feature = "ipc")]
    let channels = softcatch_shm::ipc::Channels::new(&a.prefix, "softcatch-netft")?;
    #[cfg(feature = "ipc")]
    let wrench = channels.wrench()?;
    #[cfg(feature = "ipc")]
    let mut publisher = wrench.publisher()?;
    #[cfg(feature = "ipc")]
    println!("publishing on {}", wrench.name());
    #[cfg(not(feature = "ipc"))]
    println!(
        "built without the ipc feature: printing only, nothing is published (prefix {} unused)",
        a.prefix
    );
    // Ctrl-C and SIGTERM end the stream cleanly: the box is told to stop and the channel's
    // publisher is dropped, so its shared-memory service goes with it.
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    #[cfg(feature = "ipc")]
    {
        let flag = std::sync::Arc::clone(&stop);
        ctrlc::set_handler(move || flag.store(true, std::sync::atomic::Ordering::Relaxed))
            .map_err(|e| format!("cannot install the Ctrl-C handler: {e}"))?;
    }
    let mut client = NetFtClient::connect(settings)?;
    if a.tare {
        client.tare()?;
    }
    client.start()?;
    println!(
        "streaming from {} (expected {} Hz)",
        settings.address, a.rate
    );
    let started = Instant::now();
    let (mut window_start, mut window) = (started, client.counters());
    loop {
        let now = Instant::now();
        let end = duration.map(|d| started + d);
        let report_at = window_start + Duration::from_secs(1);
        let wake = end.map_or(report_at, |e| e.min(report_at));
        let sample = client.next(wake.saturating_duration_since(now))?;
        #[cfg(feature = "ipc")]
        if let Some(sample) = sample {
            publisher.publish(sample)?;
        }
        #[cfg(not(feature = "ipc"))]
        let _ = sample;
        let now = Instant::now();
        let finished =
            end.is_some_and(|e| now >= e) || stop.load(std::sync::atomic::Ordering::Relaxed);
        if now >= report_at || finished {
            let seconds = (now - window_start).as_secs_f64();
            let counters = client.counters();
            let line = report_line(
                &counters.since(&window),
                seconds,
                a.rate,
                client.last().as_ref(),
            );
            println!("{:7.1} s {line}", (now - started).as_secs_f64());
            (window_start, window) = (now, counters);
        }
        if finished {
            break;
        }
    }
    client.stop()?;
    let c = client.counters();
    println!(
        "total: {} datagrams, {} samples, lost {}, reordered {}, duplicate {}, malformed {}",
        c.received, c.accepted, c.lost, c.reordered, c.duplicates, c.malformed
    );
    Ok(())
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    // iceoryx2 is quiet unless IOX2_LOG_LEVEL asks otherwise (before the first node).
    #[cfg(feature = "ipc")]
    softcatch_shm::ipc::init_logging();
    match cli.command {
        Command::Sim(args) => failed("sim", run_sim(&args)),
        Command::SimFixture(args) => failed("sim-fixture", run_sim_fixture(&args)),
        Command::Experiment {
            out,
            json,
            config,
            model,
            no_plots,
            ball,
        } => failed(
            "experiment",
            run_experiment(
                &out,
                json,
                config.as_deref(),
                model.as_deref(),
                !no_plots,
                ball.map(Into::into),
            ),
        ),
        Command::Sweep(args) => failed("sweep", run_sweep(&args)),
        Command::Campaign(args) => failed("campaign", softcatch_host::campaign::run(&args)),
        Command::Pose(args) => failed("pose", softcatch_host::pose::run(&args).map_err(Into::into)),
        Command::Limits { robot } => {
            print_limits(RobotLimits::for_model(robot.into()));
            ExitCode::SUCCESS
        }
        Command::Learn {
            demos,
            out,
            rate_hz,
            plot,
        } => failed("learn", run_learn(&demos, &out, rate_hz, plot.as_deref())),
        Command::ImportMotive {
            markers,
            emg,
            map,
            axes,
            max_gap,
            out,
        } => failed(
            "import-motive",
            run_import(&markers, &emg, &map, &axes, max_gap, &out),
        ),
        Command::Netft(args) => failed("netft", run_netft(&args)),
        Command::Log(args) => failed("log", run_log(&args)),
        Command::Scene(args) => failed("scene", run_scene(&args)),
        Command::Metrics { trace, ball_mass } => failed("metrics", run_metrics(&trace, ball_mass)),
        Command::Run(args) => run_robot(&args),
        Command::FakeWrench(args) => failed("fake-wrench", run_fake_wrench(&args)),
    }
}

/// The exit code of a subcommand's result; an error is printed as `softcatch NAME: error`.
fn failed(name: &str, result: Result<(), Box<dyn std::error::Error>>) -> ExitCode {
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("softcatch {name}: {e}");
            ExitCode::FAILURE
        }
    }
}
