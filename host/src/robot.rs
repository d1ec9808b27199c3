//! `softcatch run`: the catching controller on a Franka robot over FCI (franka-rs).
//!
//! The order of a run, each step checked before the next:
//! 1. The configuration and the post-catch model were validated by the caller.
//! 2. The shared-memory channels are opened and a fresh wrench sample is awaited (no motion
//!    without a live F/T stream).
//! 3. Connect ([`franka::Robot`]; FR3 over FCI v10, Panda/FER over v5), read one state and
//!    refuse a robot that is not idle — with `--recover`, a reflex is cleared first; build the
//!    controller with that robot's limits and load its model.
//! 4. Collision thresholds for catching, the tool's load.
//! 5. A gentle joint motion to the start pose (franka-rs's jerk-limited [`franka::MultiOtg`]
//!    under the robot's joint impedance controller).
//! 6. The 1 kHz torque loop: [`Catcher::step`] inside [`franka::Robot::control_torques`], with
//!    franka-rs's torque rate limiter on. The callback allocates nothing, takes no lock and
//!    makes no blocking call: it reads the freshest wrench, object and release samples with
//!    [`Subscriber::latest`], builds the core's input from the robot state and the model
//!    evaluated at the plate (flange ∘ the configured tool transform — never the robot's own
//!    `O_T_EE`, whose frame differs between robots and franka-sim), and hands the log record
//!    to a wait-free queue that a normal-priority forwarder publishes on the controller log
//!    channel, with the callback's health on `host_status`.
//! 7. The motion ends cleanly (`motion_finished`) on Ctrl-C, at `--duration`, or when the core
//!    has been in its safe hold for `fault_timeout`; a reflex or control exception is reported
//!    with the robot's reasons.
//!
//! Test hook: `SOFTCATCH_TEST_STALL=SECONDS:MILLIS` makes the callback sleep MILLIS ms once,
//! at SECONDS of loop time — a control loop that stalls and loses packets, for the fault tests
//! against franka-sim. Refused with `--realtime enforce` (a real robot); otherwise it costs the
//! callback one branch on an `Option`.
//!
//! Times: the core runs on the robot's clock (`RobotState::time`). Sensor stamps are the
//! host's CLOCK_MONOTONIC; each is mapped to robot time by its age on the host clock at the
//! tick (`t_sample = t_robot − (now − stamp)`), which stays right when the robot's clock runs
//! at another rate than the host's (franka-sim's can run slower than wall time).

use std::fmt;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU32, AtomicU64, Ordering};
use std::time::{Duration, Instant};

use franka::{
    ControllerMode, FciVersion, Frame, FrankaError, JointPositions, MultiOtg, OtgLimits,
    RealtimeConfig, Robot, RobotMode, RobotOptions, Torques,
};
use softcatch_core::catcher::{
    Catcher, CatcherConfig, FaultReason, ForecastTrip, Method, ObjectObservation, Phase, Status,
    TickInput, TickOutput,
};
use softcatch_core::learn::{HumanVariableStiffness, Kmp};
use softcatch_core::limits::{RobotLimits, RobotModel};
use softcatch_core::{Matrix6x7, Matrix7, Pose, RobotState, Vector7, Wrench};
use softcatch_shm::ipc::{self, Channels, Subscriber};
use softcatch_shm::{ControllerLog, HostState, HostStatus, ReleaseTrigger, WrenchSample};

use crate::config::RobotConfig;
use crate::netft::{Clock, MonotonicClock};
use crate::sim_ipc::{controller_log, core_object, core_wrench};

/// How the control thread is scheduled (franka-rs's [`RealtimeConfig`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Realtime {
    /// `SCHED_FIFO` at the highest priority on a real-time kernel; refuse to run otherwise.
    Enforce,
    /// Run on any kernel (franka-sim, exploratory work): cycles will be missed under load.
    Ignore,
}

/// A falling object the bridge makes up: released `height` above the plate's top centre,
/// `after` seconds into the catching loop (a rehearsal without a ball; nothing touches the
/// plate, so the catcher stays in PreCatch).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct VirtualDrop {
    /// Release height above the plate's top centre, m.
    pub height: f64,
    /// Loop time of the release, s.
    pub after: f64,
}

/// Everything `softcatch run` needs, validated by the caller.
#[derive(Debug, Clone)]
pub struct RunOptions {
    /// Robot address, `HOST` or `HOST:PORT`.
    pub address: String,
    /// Scheduling of the control thread.
    pub realtime: Realtime,
    /// The controller (its method included).
    pub catcher: CatcherConfig,
    /// The `[robot]` section: start pose, tool, thresholds.
    pub robot: RobotConfig,
    /// The post-catch model (VM methods).
    pub model: Option<(Kmp, HumanVariableStiffness)>,
    /// Service name prefix of the shared-memory channels.
    pub prefix: String,
    /// End the motion after this long in the catching loop, s (`None`: until Ctrl-C).
    pub duration: Option<f64>,
    /// Clear a reflex with automatic error recovery before starting.
    pub recover: bool,
    /// A made-up falling object.
    pub virtual_drop: Option<VirtualDrop>,
    /// How long to wait for the first wrench sample before refusing to move.
    pub sensor_timeout: Duration,
}

/// Why a run ended before or during the motion; each kind has its own exit code.
#[derive(Debug)]
pub enum RunError {
    /// The shared-memory channels could not be opened or read.
    Channels(String),
    /// No usable wrench sample arrived in time: the arm was not moved.
    NoSensor(String),
    /// The robot could not be reached or speaks another protocol.
    Connect(String),
    /// The robot is not ready to be commanded (wrong mode, user stop, errors).
    NotReady(String),
    /// The robot refused a command (collision behaviour, load, recovery, a motion).
    Refused(String),
    /// The robot aborted the motion: a reflex or a control exception, with its reasons.
    Control(String),
    /// Ctrl-C during the start move: it was finished where it was and no catching loop ran.
    Interrupted,
}

impl RunError {
    /// The process exit code: 3 channels, 4 sensor, 5 connection, 6 robot not ready or a
    /// refused command, 7 reflex or control exception, 130 interrupted before the catching loop
    /// (1 is any other error, 2 bad usage or configuration, 8 a run that ended in the core's
    /// safe hold).
    pub fn exit_code(&self) -> u8 {
        match self {
            Self::Channels(_) => 3,
            Self::NoSensor(_) => 4,
            Self::Connect(_) => 5,
            Self::NotReady(_) | Self::Refused(_) => 6,
            Self::Control(_) => 7,
            Self::Interrupted => 130,
        }
    }
}

impl fmt::Display for RunError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Channels(m) => write!(f, "shared-memory channels: {m}"),
            Self::NoSensor(m) => write!(f, "F/T sensor: {m}"),
            Self::Connect(m) => write!(f, "cannot connect to the robot: {m}"),
            Self::NotReady(m) => write!(f, "robot not ready: {m}"),
            Self::Refused(m) => write!(f, "the robot refused a command: {m}"),
            Self::Control(m) => write!(f, "the robot aborted the motion: {m}"),
            Self::Interrupted => write!(
                f,
                "interrupted during the start move (finished where it was; no catching loop ran)"
            ),
        }
    }
}

impl std::error::Error for RunError {}

/// The exit code of a run that finished its motion cleanly but in the core's safe hold.
pub const EXIT_FAULT_HOLD: u8 = 8;

/// Why the catching loop finished its motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum EndReason {
    /// `--duration` elapsed.
    Duration,
    /// Ctrl-C (or SIGTERM).
    Interrupted,
    /// The core was in its safe hold for `fault_timeout`.
    FaultTimeout,
}

/// The test hook's environment variable (see the module docs).
pub const TEST_STALL_VAR: &str = "SOFTCATCH_TEST_STALL";

/// A stall the callback makes once (the `SOFTCATCH_TEST_STALL` test hook).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Stall {
    /// Loop time of the stall, s.
    pub at: f64,
    /// How long the callback sleeps.
    pub duration: Duration,
}

impl Stall {
    /// Parses `SECONDS:MILLIS`, e.g. `1.0:10`.
    pub fn parse(text: &str) -> Result<Self, String> {
        let bad = || format!("{TEST_STALL_VAR} must be SECONDS:MILLIS (e.g. 1.0:10), got {text:?}");
        let (at, ms) = text.split_once(':').ok_or_else(bad)?;
        let at: f64 = at.trim().parse().map_err(|_| bad())?;
        let ms: u64 = ms.trim().parse().map_err(|_| bad())?;
        if !(at.is_finite() && at >= 0.0) || ms == 0 || ms > 10_000 {
            return Err(bad());
        }
        Ok(Self {
            at,
            duration: Duration::from_millis(ms),
        })
    }

    /// The stall the environment asks for, if any; refused on a real-time (robot) run.
    fn from_env(realtime: Realtime) -> Result<Option<Self>, RunError> {
        let Some(text) = std::env::var_os(TEST_STALL_VAR) else {
            return Ok(None);
        };
        let text = text.to_string_lossy();
        if realtime == Realtime::Enforce {
            return Err(RunError::Refused(format!(
                "{TEST_STALL_VAR} is a test hook for simulators (--realtime ignore); \
                 unset it to drive a robot"
            )));
        }
        Stall::parse(&text).map(Some).map_err(RunError::Refused)
    }
}

/// A release trigger older than this when first seen is from before the run and ignored, s.
const RELEASE_MAX_AGE: f64 = 1.0;

/// Callback durations in 1 µs bins up to 2 ms (the last bin collects the rest).
const HISTOGRAM_BINS: usize = 2001;

/// What the catching loop measured.
#[derive(Debug, Clone)]
pub struct RunReport {
    /// Negotiated protocol.
    pub fci_version: &'static str,
    /// Callbacks run.
    pub ticks: u64,
    /// Robot time the loop covered, s.
    pub robot_time: f64,
    /// Wall time the loop took, s.
    pub wall_time: f64,
    /// Callback duration (state in to torque out, this process), µs: median, p99, max.
    pub callback_us: (f64, f64, f64),
    /// Ticks whose period was more than one control period (the robot saw lost commands).
    pub late_ticks: u64,
    /// `control_command_success_rate` over the loop (after its first 100 ticks): mean, min.
    pub success_rate: (f64, f64),
    /// Phase after the last tick.
    pub final_phase: Phase,
    /// The core's fault, if it entered its safe hold.
    pub fault: Option<FaultReason>,
    /// Why the motion finished.
    pub end: EndReason,
    /// Controller log records the callback queued, and ones the full queue dropped.
    pub log_records: (u64, u64),
    /// Records the forwarder published on the controller log channel.
    pub log_published: u64,
    /// Published records no logger received: sent while no subscriber was connected (a
    /// logger that was never started or has died; a dead one counts as connected until its
    /// node is cleaned up, within [`STATUS_PERIOD`], so this is a lower bound of the loss).
    pub log_undelivered: u64,
    /// Reflexes: the robot's `last_motion_errors` after the motion (empty: none).
    pub reflexes: Vec<&'static str>,
    /// Robot mode after the motion.
    pub final_mode: String,
    /// Largest |q − start_q| when the loop started, rad.
    pub start_error: f64,
    /// The reflex thresholds set from the impact forecast, as printed (`None`: the configured
    /// ones, `from_forecast = false`).
    pub collision_thresholds: Option<String>,
    /// The rule the last forecast before contact said the impact would trip, if any.
    pub impact_forecast_trip: Option<String>,
}

impl RunReport {
    /// The process exit code: 0, or [`EXIT_FAULT_HOLD`] when the core faulted.
    pub fn exit_code(&self) -> u8 {
        if self.fault.is_some() {
            EXIT_FAULT_HOLD
        } else {
            0
        }
    }

    /// One JSON object.
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "fci_version": self.fci_version,
            "ticks": self.ticks,
            "robot_time_s": self.robot_time,
            "wall_time_s": self.wall_time,
            "callback_median_us": self.callback_us.0,
            "callback_p99_us": self.callback_us.1,
            "callback_max_us": self.callback_us.2,
            "late_ticks": self.late_ticks,
            "command_success_rate_mean": self.success_rate.0,
            "command_success_rate_min": self.success_rate.1,
            "final_phase": format!("{:?}", self.final_phase),
            "fault": self.fault.map(|f| format!("{f:?}")),
            "end": format!("{:?}", self.end),
            "log_records": self.log_records.0,
            "log_dropped": self.log_records.1,
            "log_published": self.log_published,
            "log_undelivered": self.log_undelivered,
            "reflexes": self.reflexes,
            "final_mode": self.final_mode,
            "start_error_rad": self.start_error,
            "collision_thresholds": self.collision_thresholds,
            "impact_forecast_trip": self.impact_forecast_trip,
        })
    }
}

fn franka_err(e: &FrankaError) -> String {
    match e {
        FrankaError::Control(c) => {
            let mut m = c.message.clone();
            if let Some(s) = c.move_status {
                m.push_str(&format!(" (move status {s:?})"));
            }
            let names = c.last_motion_errors.names();
            if !names.is_empty() {
                m.push_str(&format!("; reasons: {}", names.join(", ")));
            }
            m
        }
        other => other.to_string(),
    }
}

/// A command the robot answered with an error: a refusal, or a lost connection.
fn refused(what: &str) -> impl Fn(FrankaError) -> RunError + '_ {
    move |e| match e {
        FrankaError::Network(_) | FrankaError::Protocol(_) => {
            RunError::Connect(format!("{what}: {}", franka_err(&e)))
        }
        FrankaError::Control(_) => RunError::Control(format!("{what}: {}", franka_err(&e))),
        _ => RunError::Refused(format!("{what}: {}", franka_err(&e))),
    }
}

fn ipc_err(e: ipc::IpcError) -> RunError {
    RunError::Channels(e.to_string())
}

/// The robot's state at the plate: the model's flange pose and Jacobian composed with the
/// tool transform, the mass matrix and Coriolis with the robot's own load. A pose that fails
/// the orthonormality check becomes NaN, so the core faults naming `robot_state.ee_pose`.
fn core_state(
    model: &franka::Model,
    s: &franka::RobotState,
    ee_in_flange: &[f64; 16],
) -> RobotState {
    use franka::robot_state::IDENTITY_TRANSFORM as IDENTITY;
    let pose = model.pose_q(Frame::EndEffector, &s.q, ee_in_flange, &IDENTITY);
    let jacobian = model.zero_jacobian_q(Frame::EndEffector, &s.q, ee_in_flange, &IDENTITY);
    let ee_pose = Pose::from_column_major("robot_state.ee_pose", &pose).unwrap_or_else(|_| {
        Pose::new(
            nalgebra::Vector3::repeat(f64::NAN),
            nalgebra::UnitQuaternion::identity(),
        )
    });
    RobotState {
        time: s.time.as_secs_f64(),
        q: Vector7::from(s.q),
        dq: Vector7::from(s.dq),
        tau_j: Vector7::from(s.tau_J),
        ee_pose,
        jacobian: Matrix6x7::from_column_slice(&jacobian),
        mass: Matrix7::from_column_slice(&model.mass(s)),
        coriolis: Vector7::from(model.coriolis(s)),
        gravity: Vector7::from(model.gravity(s)),
    }
}

/// Seconds between a stamp and now on the host clock (negative: from the future).
fn age(now_ns: u64, stamp_ns: u64) -> f64 {
    (now_ns as f64 - stamp_ns as f64) * 1e-9
}

#[derive(Debug)]
struct Timing {
    histogram: Box<[u32; HISTOGRAM_BINS]>,
    max_ns: u64,
    ticks: u64,
}

impl Timing {
    fn record(&mut self, ns: u64) {
        let bin = ((ns / 1000) as usize).min(HISTOGRAM_BINS - 1);
        self.histogram[bin] = self.histogram[bin].saturating_add(1);
        self.max_ns = self.max_ns.max(ns);
        self.ticks += 1;
    }

    /// The bin midpoint of quantile `p`, µs.
    fn quantile(&self, p: f64) -> f64 {
        let target = (p * self.ticks as f64).ceil().max(1.0) as u64;
        let mut seen = 0u64;
        for (i, &n) in self.histogram.iter().enumerate() {
            seen += u64::from(n);
            if seen >= target {
                return i as f64 + 0.5;
            }
        }
        self.max_ns as f64 * 1e-3
    }
}

/// Waits until a usable wrench sample younger than the core's limit arrives.
fn await_wrench(
    io: &mut TickChannels,
    max_age: f64,
    timeout: Duration,
    prefix: &str,
) -> Result<(), RunError> {
    let clock = MonotonicClock;
    let start = Instant::now();
    let mut last: Option<WrenchSample> = None;
    loop {
        while let Some(w) = io.wrench.receive().map_err(ipc_err)? {
            last = Some(w);
        }
        if let Some(w) = last
            && w.is_usable()
            && age(clock.now_ns(), w.header.stamp_ns).abs() <= max_age
        {
            return Ok(());
        }
        if start.elapsed() >= timeout {
            let what = match last {
                None => "no wrench sample arrived".to_owned(),
                Some(w) if !w.is_usable() => format!(
                    "the last wrench sample is unusable (status {:#x}, device status {:#x})",
                    w.status, w.device_status
                ),
                Some(w) => format!(
                    "the last wrench sample is {:.3} s old (the controller accepts {max_age} s)",
                    age(clock.now_ns(), w.header.stamp_ns)
                ),
            };
            return Err(RunError::NoSensor(format!(
                "{what} on {prefix}/wrench within {:.1} s; start the sensor bridge \
                 (`softcatch netft`), or `softcatch fake-wrench` for a dry run without a sensor. \
                 The arm was not moved.",
                timeout.as_secs_f64()
            )));
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// The robot's joint limits for the negotiated protocol.
fn limits_for(version: FciVersion) -> &'static RobotLimits {
    match version {
        FciVersion::V5 => RobotLimits::for_model(RobotModel::Panda),
        FciVersion::V10 => RobotLimits::for_model(RobotModel::Fr3),
    }
}

/// The start move: a synchronised jerk-limited joint profile (franka-rs's [`MultiOtg`]) at
/// `speed` of the joint velocity, acceleration and jerk limits. On a stop request it is
/// re-targeted where it is, so it brakes within the same limits instead of stopping the
/// setpoint dead (which would break the acceleration limits and trip a reflex).
struct StartMove {
    otg: MultiOtg<7>,
    goal: [f64; 7],
    target: [f64; 7],
}

impl StartMove {
    fn new(
        from: [f64; 7],
        goal: [f64; 7],
        limits: &RobotLimits,
        speed: f64,
    ) -> Result<Self, FrankaError> {
        let j = &limits.joint;
        let axis = |i: usize| OtgLimits {
            max_velocity: j.dq_max[i] * speed,
            max_acceleration: j.ddq_max[i] * speed,
            max_jerk: j.dddq_max[i] * speed,
        };
        let mut otg = MultiOtg::with_limits(from, std::array::from_fn(axis), true)?;
        otg.set_target(goal)?;
        Ok(Self {
            otg,
            goal,
            target: goal,
        })
    }

    /// The setpoint after `dt` s and whether the move is over (at rest on its target).
    fn step(&mut self, dt: f64, stop: bool) -> ([f64; 7], bool) {
        if stop && self.target == self.goal {
            self.target = self.otg.position();
            let _ = self.otg.set_target(self.target);
        }
        // A zero dt (the first call) leaves the profile where the robot is.
        let q = self.otg.step(dt);
        let at_rest = self.otg.axes().iter().all(|a| a.velocity().abs() < 1e-9);
        (q, q == self.target && at_rest)
    }
}

/// Moves to `goal` with a [`StartMove`] under the robot's joint impedance controller.
fn move_to_start(
    robot: &Robot,
    limits: &RobotLimits,
    goal: [f64; 7],
    speed: f64,
    stop: &AtomicBool,
) -> Result<(), RunError> {
    let state = robot.read_once().map_err(refused("read state"))?;
    let mut start =
        StartMove::new(state.q_d, goal, limits, speed).map_err(refused("start motion"))?;
    robot
        .control_joint_positions(
            |_, period| {
                let (q, done) = start.step(period.as_secs_f64(), stop.load(Ordering::Relaxed));
                let mut out = JointPositions::new(q);
                out.motion_finished = done;
                out
            },
            ControllerMode::JointImpedance,
            true,
            franka::DEFAULT_CUTOFF_FREQUENCY,
        )
        .map_err(refused("move to the start pose"))
}

/// Connects to the robot at `address` (FR3 over FCI v10, else Panda/FER over v5).
pub fn connect(address: &str, realtime: Realtime) -> Result<Robot, RunError> {
    let realtime = match realtime {
        Realtime::Enforce => RealtimeConfig::Enforce,
        Realtime::Ignore => RealtimeConfig::Ignore,
    };
    Robot::with_options(address, RobotOptions::new(realtime)).map_err(|e| {
        let hint = match e {
            FrankaError::Realtime(_) => {
                " (a real-time kernel and permission to set SCHED_FIFO are needed; \
                 `--realtime ignore` runs without, for simulators only)"
            }
            _ => "",
        };
        RunError::Connect(format!("{address}: {}{hint}", franka_err(&e)))
    })
}

/// Refuses a robot that is not Idle, naming its mode, its errors and what to do; with
/// `recover`, a reflex is cleared first by the robot's automatic error recovery.
pub fn ensure_ready(robot: &Robot, address: &str, recover: bool) -> Result<(), RunError> {
    let mut state = robot.read_once().map_err(refused("read state"))?;
    if state.robot_mode == RobotMode::Reflex && recover {
        robot
            .automatic_error_recovery()
            .map_err(refused("automatic error recovery"))?;
        state = robot.read_once().map_err(refused("read state"))?;
    }
    let mode = state.robot_mode;
    if mode == RobotMode::Idle {
        return Ok(());
    }
    let hint = match mode {
        RobotMode::Reflex => "run again with --recover to clear the reflex",
        RobotMode::UserStopped => "release the user stop (external enabling device)",
        RobotMode::Guiding => "leave hand-guiding mode",
        RobotMode::Move => "another motion is running; stop it first",
        _ => "bring the robot to Idle in Desk (joints unlocked, FCI active)",
    };
    let mut errors = String::new();
    for (what, list) in [
        ("current errors", state.current_errors.names()),
        ("last motion errors", state.last_motion_errors.names()),
    ] {
        if !list.is_empty() {
            errors.push_str(&format!("; {what}: {}", list.join(", ")));
        }
    }
    Err(RunError::NotReady(format!(
        "the robot at {address} is in mode {mode:?} (needs Idle){errors}; {hint}"
    )))
}

/// Connects, prepares the robot and runs the catching loop until `stop`, the duration or the
/// fault timeout. `stop` is set by the caller's signal handler.
pub fn run(options: RunOptions, stop: Arc<AtomicBool>) -> Result<RunReport, RunError> {
    let o = &options;
    let stall = Stall::from_env(o.realtime)?;
    // 2. Channels and a live sensor stream before anything moves.
    let channels = Channels::new(&o.prefix, "softcatch-run").map_err(ipc_err)?;
    let mut io = TickChannels::open(&channels)?;
    await_wrench(
        &mut io,
        o.catcher.wrench_max_age,
        o.sensor_timeout,
        &o.prefix,
    )?;

    // 3. The robot, idle.
    let robot = connect(&o.address, o.realtime)?;
    let version = robot.fci_version();
    let fci_version = match version {
        FciVersion::V5 => "v5 (Panda/FER)",
        FciVersion::V10 => "v10 (FR3)",
    };
    ensure_ready(&robot, &o.address, o.recover)?;
    // The controller with this robot's limits and the robot's model, before anything moves.
    let limits = limits_for(version);
    let mut config = o.catcher;
    config.controller.limits = *limits;
    let model = if config.method == Method::FpIc {
        None
    } else {
        o.model.clone()
    };
    let catcher = Box::new(
        Catcher::new(config, model).map_err(|e| RunError::Refused(format!("controller: {e}")))?,
    );
    let franka_model = robot
        .load_model()
        .map_err(refused("load the robot model"))?;
    let mut tick = ControlTick::new(catcher, franka_model, o);
    tick.stall = stall;

    // 4. Thresholds and load.
    let k = &o.robot.collision;
    robot
        .set_collision_behavior_simple(k.lower_torque, k.upper_torque, k.lower_force, k.upper_force)
        .map_err(refused("set collision behavior"))?;
    if o.robot.set_load {
        robot
            .set_load(o.robot.load_mass, o.robot.load_com, o.robot.load_inertia)
            .map_err(refused("set load"))?;
    }

    // 5. The start pose.
    let start_q = o
        .robot
        .start_q
        .unwrap_or_else(|| softcatch_fixtures::plant::catch_pose(limits.model));
    move_to_start(&robot, limits, start_q, o.robot.start_speed, &stop)?;
    let state = robot.read_once().map_err(refused("read state"))?;
    // 5b. The reflex thresholds from the impact forecast at the catching pose.
    let mut thresholds_said = None;
    if o.robot.collision.from_forecast.is_some() && tick.catcher.config().impact_contact.is_none() {
        // Without the object's law the forecast's assumed pulse over-predicts: keep the
        // configured thresholds rather than raise them on a guess.
        eprintln!(
            "collision thresholds as configured: setting them from the impact forecast needs the \
             object's contact law ([impact] contact_stiffness, contact_exponent)"
        );
    } else if let Some(design) = &o.robot.collision.from_forecast {
        let at_pose = core_state(&tick.model, &state, &o.robot.ee_in_flange);
        // The configured upper thresholds stay where the design drop needs no more.
        let floor = softcatch_core::limits::CollisionThresholds {
            joint_torque: k.upper_torque,
            cartesian: k.upper_force,
        };
        let f = crate::thresholds::from_forecast(&tick.catcher, &at_pose, design, &floor)
            .map_err(|e| RunError::Refused(format!("collision thresholds: {e}")))?;
        robot
            .set_collision_behavior_simple(
                k.lower_torque,
                f.thresholds.joint_torque,
                k.lower_force,
                f.thresholds.cartesian,
            )
            .map_err(refused("set collision behavior"))?;
        tick.catcher.set_collision_thresholds(f.thresholds);
        eprintln!("{f}");
        thresholds_said = Some(f.to_string());
    }
    let start_error = state
        .q
        .iter()
        .zip(&start_q)
        .map(|(a, b)| (a - b).abs())
        .fold(0.0, f64::max);
    if stop.load(Ordering::Relaxed) {
        return Err(RunError::Interrupted);
    }
    if start_error > o.robot.start_tolerance {
        return Err(RunError::Refused(format!(
            "the arm stopped {start_error:.4} rad from the start pose (tolerance {} rad)",
            o.robot.start_tolerance
        )));
    }

    // 6. The catching loop.
    // Publishers that appeared during the start move are connected here, not in the loop.
    io.update_connections()?;
    let loop_result = catching_loop(&robot, &mut tick, &mut io, &o.prefix, &stop);
    let after = robot.read_once().ok();
    let reflexes = after
        .as_ref()
        .map(|s| s.last_motion_errors.names())
        .unwrap_or_default();
    let final_mode = after
        .as_ref()
        .map(|s| format!("{:?}", s.robot_mode))
        .unwrap_or_else(|| "unknown (state not readable)".to_owned());
    let mut report = loop_result?;
    report.fci_version = fci_version;
    report.reflexes = reflexes;
    report.final_mode = final_mode;
    report.start_error = start_error;
    report.collision_thresholds = thresholds_said;
    Ok(report)
}

/// The callback's health counters, shared with the forwarder thread, which publishes them on
/// the `host_status` channel ten times a second. Plain atomics: the callback never waits.
#[derive(Debug, Default)]
pub struct Health {
    ticks: AtomicU64,
    late_ticks: AtomicU64,
    worst_step_ns: AtomicU64,
    log_dropped: AtomicU64,
    faults: AtomicU32,
    state: AtomicU32,
}

impl Health {
    /// The status record of these counters, stamped `now_ns`.
    pub fn status(&self, now_ns: u64) -> HostStatus {
        let mut faults = self.faults.load(Ordering::Relaxed);
        if self.log_dropped.load(Ordering::Relaxed) > 0 {
            faults |= HostStatus::FAULT_LOG_OVERFLOW;
        }
        HostStatus {
            header: softcatch_shm::Header::new(now_ns, 0),
            state: self.state.load(Ordering::Relaxed),
            faults,
            ticks: self.ticks.load(Ordering::Relaxed),
            deadline_misses: self.late_ticks.load(Ordering::Relaxed),
            lost_messages: self.log_dropped.load(Ordering::Relaxed),
            worst_step_ns: self.worst_step_ns.load(Ordering::Relaxed),
            pid: std::process::id(),
            reserved: 0,
        }
    }
}

/// The host-status fault bit of a core fault.
fn fault_bit(reason: &FaultReason) -> u32 {
    match reason {
        FaultReason::StaleWrench { .. } => HostStatus::FAULT_SENSOR_STALE,
        FaultReason::StaleObject { .. } => HostStatus::FAULT_OBJECT_STALE,
        _ => HostStatus::FAULT_ROBOT,
    }
}

/// The body of the 1 kHz torque callback, with everything it keeps between ticks; public so
/// it can be driven without a robot (the allocation test, benchmarks). [`ControlTick::tick`]
/// allocates nothing, takes no lock and makes no blocking call.
#[derive(Debug)]
pub struct ControlTick {
    catcher: Box<Catcher>,
    model: franka::Model,
    ee_in_flange: [f64; 16],
    object_max_age: f64,
    fault_timeout: f64,
    duration: Option<f64>,
    virtual_drop: Option<VirtualDrop>,
    stall: Option<Stall>,
    cutoff_frequency: f64,
    clock: MonotonicClock,
    timing: Timing,
    out: TickOutput,
    /// The last PreCatch forecast's trip (reported, not acted on: the catcher's plan is already
    /// its softest meeting).
    impact_trip: Option<ForecastTrip>,
    wrench: Option<WrenchSample>,
    tracked: Option<softcatch_shm::ObjectObservation>,
    trigger: Option<ObjectObservation>,
    last_release_seq: Option<u64>,
    start_time: Option<f64>,
    fault_since: Option<f64>,
    fault: Option<FaultReason>,
    end: EndReason,
    late_ticks: u64,
    rate: (f64, u64, f64),
    logs: (u64, u64),
    last_robot_time: f64,
    health: Arc<Health>,
}

/// The channels the callback reads (its log records go through a [`LogQueue`]).
#[derive(Debug)]
pub struct TickChannels {
    wrench: Subscriber<WrenchSample>,
    object: Subscriber<softcatch_shm::ObjectObservation>,
    release: Subscriber<ReleaseTrigger>,
}

impl TickChannels {
    /// Subscribers of the wrench, object and release channels under the channels' prefix,
    /// each read once so its connection to the publishers is made here (iceoryx2 maps a
    /// publisher's segment, allocating, on the first receive after it appears).
    pub fn open(channels: &Channels) -> Result<Self, RunError> {
        let io = Self {
            wrench: channels
                .wrench()
                .map_err(ipc_err)?
                .subscriber()
                .map_err(ipc_err)?,
            object: channels
                .object()
                .map_err(ipc_err)?
                .subscriber()
                .map_err(ipc_err)?,
            release: channels
                .release()
                .map_err(ipc_err)?
                .subscriber()
                .map_err(ipc_err)?,
        };
        io.update_connections()?;
        Ok(io)
    }

    /// Connects every subscriber to the publishers that exist now (see [`Self::open`]); a
    /// publisher that appears during the loop is connected, with a few allocations, by the
    /// tick's first read after it.
    pub fn update_connections(&self) -> Result<(), RunError> {
        self.wrench.update_connections().map_err(ipc_err)?;
        self.object.update_connections().map_err(ipc_err)?;
        self.release.update_connections().map_err(ipc_err)
    }
}

impl ControlTick {
    /// The callback's state for `catcher`, the robot's `model` and the run's options.
    pub fn new(catcher: Box<Catcher>, model: franka::Model, o: &RunOptions) -> Self {
        Self {
            catcher,
            model,
            ee_in_flange: o.robot.ee_in_flange,
            object_max_age: o.catcher.object_max_age,
            fault_timeout: o.robot.fault_timeout,
            duration: o.duration,
            virtual_drop: o.virtual_drop,
            stall: None,
            cutoff_frequency: o.robot.cutoff_frequency,
            clock: MonotonicClock,
            timing: Timing {
                histogram: Box::new([0; HISTOGRAM_BINS]),
                max_ns: 0,
                ticks: 0,
            },
            out: TickOutput::default(),
            impact_trip: None,
            wrench: None,
            tracked: None,
            trigger: None,
            last_release_seq: None,
            start_time: None,
            fault_since: None,
            fault: None,
            end: EndReason::Interrupted,
            late_ticks: 0,
            rate: (0.0, 0, f64::INFINITY),
            logs: (0, 0),
            last_robot_time: 0.0,
            health: Arc::new(Health::default()),
        }
    }

    /// The health counters the ticks keep up to date.
    pub fn health(&self) -> Arc<Health> {
        Arc::clone(&self.health)
    }

    /// The last tick's outputs.
    pub fn output(&self) -> &TickOutput {
        &self.out
    }

    /// One tick: the robot `state` and the `period` since the last one in, the torques out
    /// (`motion_finished` set when the run is over: `stop`, the duration or the fault timeout);
    /// the tick's log record goes into `log` (a full queue drops it and counts it).
    pub fn tick(
        &mut self,
        io: &mut TickChannels,
        log: &mut LogProducer<'_>,
        state: &franka::RobotState,
        period: franka::Duration,
        stop: bool,
    ) -> Torques {
        let t0 = Instant::now();
        let s = core_state(&self.model, state, &self.ee_in_flange);
        let t_robot = s.time;
        let loop_time = t_robot - *self.start_time.get_or_insert(t_robot);
        self.last_robot_time = t_robot;
        if let Some(stall) = self.stall
            && loop_time >= stall.at
        {
            self.stall = None;
            std::thread::sleep(stall.duration);
        }
        if period.as_millis() > 1 {
            self.late_ticks += 1;
        }
        if self.timing.ticks >= 100 {
            let r = state.control_command_success_rate;
            self.rate.0 += r;
            self.rate.1 += 1;
            self.rate.2 = self.rate.2.min(r);
        }

        // The freshest samples; a channel error keeps the previous one (it ages out).
        if let Ok(Some(w)) = io.wrench.latest()
            && w.is_usable()
        {
            self.wrench = Some(w);
        }
        let object_sample = io.object.latest();
        let release_sample = io.release.latest();
        // The host clock after the reads: every sample taken was stamped before it, so no age
        // comes out negative (a sample published between an earlier clock reading and the
        // read would look like one from the future, which the core refuses).
        let now_ns = self.clock.now_ns();
        // Samples older than the core accepts (a tracker's history from before this run) are
        // not taken: they would start a catch only to fault it.
        if let Ok(Some(x)) = object_sample
            && x.is_valid()
            && age(now_ns, x.header.stamp_ns) <= self.object_max_age
        {
            self.tracked = Some(x);
        }
        // A trigger without a position cannot say where the object falls from: ignored.
        if let Ok(Some(r)) = release_sample
            && r.is_valid()
            && r.valid & ReleaseTrigger::VALID_POSITION != 0
            && self.last_release_seq != Some(r.header.sequence)
            && age(now_ns, r.release_ns) <= RELEASE_MAX_AGE
        {
            self.last_release_seq = Some(r.header.sequence);
            self.trigger =
                ObjectObservation::released(r.position.into(), t_robot - age(now_ns, r.release_ns))
                    .ok();
        }
        if let Some(d) = self.virtual_drop
            && self.trigger.is_none()
            && loop_time >= d.after
        {
            let above = s.ee_pose.position + nalgebra::Vector3::new(0.0, 0.0, d.height);
            self.trigger = ObjectObservation::released(above, t_robot).ok();
        }

        let in_flight = matches!(self.catcher.phase(), Phase::Idle | Phase::PreCatch);
        let object = if !in_flight {
            None
        } else if let Some(x) = &self.tracked {
            core_object(x, t_robot - age(now_ns, x.header.stamp_ns))
        } else {
            self.trigger.and_then(|t| t.at(t_robot))
        };
        // No sample yet: an ancient stamp, so the core faults rather than guesses.
        let (w, wrench_time) = match &self.wrench {
            Some(w) => (core_wrench(w), t_robot - age(now_ns, w.header.stamp_ns)),
            None => (Wrench::default(), t_robot - 1e9),
        };
        let input = TickInput {
            robot: s,
            wrench: w,
            wrench_time,
            object,
        };
        let status = self.catcher.step(&input, &mut self.out);
        if let Status::Fault(reason) = status {
            self.fault.get_or_insert(reason);
        }
        if self.out.phase == Phase::PreCatch
            && let Some(i) = self.out.impact
        {
            self.impact_trip = i.trip;
        }

        let elapsed = t0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
        let record = controller_log(&self.out.log, &s.ee_pose.orientation, now_ns, elapsed);
        match log.enqueue(record) {
            Ok(()) => self.logs.0 += 1,
            Err(_) => self.logs.1 += 1,
        }

        let mut finish = false;
        if stop {
            self.end = EndReason::Interrupted;
            finish = true;
        }
        if let Some(d) = self.duration
            && loop_time >= d
        {
            self.end = EndReason::Duration;
            finish = true;
        }
        if matches!(status, Status::Fault(_)) {
            let since = *self.fault_since.get_or_insert(t_robot);
            if t_robot - since >= self.fault_timeout {
                self.end = EndReason::FaultTimeout;
                finish = true;
            }
        }
        let mut torques = Torques::new(self.out.torque.into());
        torques.motion_finished = finish;
        let step_ns = t0.elapsed().as_nanos() as u64;
        self.timing.record(step_ns);
        let h = &self.health;
        h.ticks.store(self.timing.ticks, Ordering::Relaxed);
        h.late_ticks.store(self.late_ticks, Ordering::Relaxed);
        h.worst_step_ns.fetch_max(step_ns, Ordering::Relaxed);
        h.log_dropped.store(self.logs.1, Ordering::Relaxed);
        let state = if finish {
            HostState::Stopping
        } else if let Some(reason) = &self.fault {
            h.faults.fetch_or(fault_bit(reason), Ordering::Relaxed);
            HostState::Fault
        } else {
            HostState::Running
        };
        h.state.store(state as u32, Ordering::Relaxed);
        torques
    }

    /// What the ticks so far measured (the robot-side fields left empty).
    pub fn report(&self, wall_time: f64) -> RunReport {
        let (sum, n, min) = self.rate;
        RunReport {
            fci_version: "",
            ticks: self.timing.ticks,
            robot_time: self.last_robot_time - self.start_time.unwrap_or(self.last_robot_time),
            wall_time,
            callback_us: (
                self.timing.quantile(0.5),
                self.timing.quantile(0.99),
                self.timing.max_ns as f64 * 1e-3,
            ),
            late_ticks: self.late_ticks,
            success_rate: (if n > 0 { sum / n as f64 } else { f64::NAN }, min),
            final_phase: self.catcher.phase(),
            fault: self.fault,
            end: self.end,
            log_records: self.logs,
            log_published: 0,
            log_undelivered: 0,
            reflexes: Vec::new(),
            final_mode: String::new(),
            start_error: 0.0,
            collision_thresholds: None,
            impact_forecast_trip: self.impact_trip.as_ref().map(crate::thresholds::describe),
        }
    }
}

fn catching_loop(
    robot: &Robot,
    tick: &mut ControlTick,
    io: &mut TickChannels,
    prefix: &str,
    stop: &AtomicBool,
) -> Result<RunReport, RunError> {
    let mut queue: Box<LogQueue> = Box::default();
    let (mut producer, consumer) = queue.split();
    let finished = &AtomicBool::new(false);
    let cutoff = tick.cutoff_frequency;
    let (result, wall_time, forwarded) = std::thread::scope(|scope| {
        let health = tick.health();
        let forwarder = scope.spawn(move || forward_log(consumer, &health, prefix, finished));
        let wall = Instant::now();
        let result = robot.control_torques(
            |state, period| {
                tick.tick(
                    io,
                    &mut producer,
                    state,
                    period,
                    stop.load(Ordering::Relaxed),
                )
            },
            true,
            cutoff,
        );
        let wall_time = wall.elapsed().as_secs_f64();
        finished.store(true, Ordering::Release);
        let forwarded = forwarder
            .join()
            .unwrap_or_else(|_| Err("the log forwarding thread panicked".to_owned()));
        (result, wall_time, forwarded)
    });
    result.map_err(|e| match e {
        FrankaError::Network(_) | FrankaError::Protocol(_) => {
            RunError::Connect(format!("during the catching loop: {}", franka_err(&e)))
        }
        other => RunError::Control(franka_err(&other)),
    })?;
    let mut report = tick.report(wall_time);
    (report.log_published, report.log_undelivered) = forwarded.map_err(RunError::Channels)?;
    Ok(report)
}

/// Records the callback hands to the log forwarder: 1024 absorb a 1 s stall of the forwarding
/// thread at 1 kHz.
pub const LOG_QUEUE: usize = 1024;

/// The wait-free queue between the callback and the log forwarder.
pub type LogQueue = heapless::spsc::Queue<ControllerLog, LOG_QUEUE>;

/// The callback's end of the [`LogQueue`].
pub type LogProducer<'a> = heapless::spsc::Producer<'a, ControllerLog>;

/// How often the forwarder publishes the callback's [`Health`].
pub const STATUS_PERIOD: Duration = Duration::from_millis(100);

/// The log forwarder: a thread of normal priority that moves the callback's records from the
/// queue onto the controller log channel (iceoryx2 allocates a little per sent sample, which
/// the real-time callback must not) and wakes the readers once per batch, every millisecond,
/// until `finished` and the queue is empty; it also publishes `health` on the `host_status`
/// channel every [`STATUS_PERIOD`] and once at the end. Logging is not real-time critical: a
/// logger that dies costs its records, not the run. Its node is cleaned up with the status, so
/// records after that count as undelivered. Returns the records published and undelivered.
pub fn forward_log(
    mut queue: heapless::spsc::Consumer<'_, ControllerLog>,
    health: &Health,
    prefix: &str,
    finished: &AtomicBool,
) -> Result<(u64, u64), String> {
    let channels = Channels::new(prefix, "softcatch-run-log").map_err(|e| e.to_string())?;
    let mut publisher = channels
        .controller_log()
        .and_then(|c| c.publisher())
        .map_err(|e| e.to_string())?;
    let mut status = channels
        .host_status()
        .and_then(|c| c.publisher())
        .map_err(|e| e.to_string())?;
    let clock = MonotonicClock;
    let mut last_status: Option<Instant> = None;
    let mut published = 0u64;
    loop {
        if last_status.is_none_or(|t| t.elapsed() >= STATUS_PERIOD) {
            status
                .publish(health.status(clock.now_ns()))
                .map_err(|e| e.to_string())?;
            channels.cleanup_dead_nodes();
            last_status = Some(Instant::now());
        }
        let done = finished.load(Ordering::Acquire);
        let mut batch = 0;
        while let Some(record) = queue.dequeue() {
            publisher.send(record).map_err(|e| e.to_string())?;
            batch += 1;
        }
        if batch > 0 {
            published += batch;
            publisher.notify().map_err(|e| e.to_string())?;
        }
        if done && !queue.ready() {
            status
                .publish(health.status(clock.now_ns()))
                .map_err(|e| e.to_string())?;
            return Ok((published, publisher.undelivered()));
        }
        std::thread::sleep(Duration::from_millis(1));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use softcatch_fixtures::plant::{Plant, PlantConfig};

    /// The core's FR3 velocity envelope is libfranka's (franka-rs's port of its rate limiter),
    /// never looser: the core's position limits are the FCI document's, a little inside the
    /// URDF's that libfranka uses.
    #[test]
    fn the_fr3_velocity_envelope_is_libfrankas_or_tighter() {
        use franka::rate_limiting::{
            JOINT_VELOCITY_LIMITS_TOLERANCE, compute_lower_limits_joint_velocity,
            compute_upper_limits_joint_velocity,
        };
        let limits = RobotLimits::for_model(RobotModel::Fr3);
        let mut closest = 1.0_f64;
        for k in 0..2000 {
            let q: [f64; 7] = std::array::from_fn(|i| {
                let t = ((k * 7 + i) as f64 * 0.618_033_988_75).fract();
                limits.joint.q_min[i] + t * (limits.joint.q_max[i] - limits.joint.q_min[i])
            });
            let (lo, hi) = limits.velocity_limits_at(&Vector7::from(q));
            let (flo, fhi) = (
                compute_lower_limits_joint_velocity(&q),
                compute_upper_limits_joint_velocity(&q),
            );
            for i in 0..7 {
                let tol = JOINT_VELOCITY_LIMITS_TOLERANCE[i];
                assert!(
                    hi[i] <= fhi[i] + tol + 1e-9,
                    "q {q:?} joint {i}: {} > {}",
                    hi[i],
                    fhi[i]
                );
                assert!(
                    lo[i] >= flo[i] - tol - 1e-9,
                    "q {q:?} joint {i}: {} < {}",
                    lo[i],
                    flo[i]
                );
                if fhi[i] + tol < 2.0 {
                    closest = closest.min((fhi[i] + tol) - hi[i]);
                }
            }
        }
        // Same curves: where the envelope binds, ours is at most its position-limit shift below.
        assert!(closest < 0.05, "never close to libfranka's: {closest}");
    }

    /// franka-rs's FR3 model evaluated at the plate (flange ∘ our tool transform) against the
    /// fixture's own Panda kinematics at the catching pose: the two arms share their kinematics,
    /// so pose and Jacobian must agree; the FR3's masses differ from the Panda's, so the mass
    /// matrix only has to be symmetric positive definite and of the same size.
    #[test]
    fn the_plate_frame_matches_the_fixture_kinematics() {
        let model = franka::Model::from_urdf(franka::model::FR3_URDF).unwrap();
        let plant = Plant::new(PlantConfig::default()).unwrap();
        let fixture = plant.observation().robot;
        let config = RobotConfig::default();
        let state = franka::RobotState {
            q: fixture.q.into(),
            ..Default::default()
        };
        let s = core_state(&model, &state, &config.ee_in_flange);
        let dp = (s.ee_pose.position - fixture.ee_pose.position).norm();
        let dr = s.ee_pose.orientation.angle_to(&fixture.ee_pose.orientation);
        assert!(dp < 1e-6, "plate position differs by {dp} m");
        assert!(dr < 1e-6, "plate orientation differs by {dr} rad");
        let dj = (s.jacobian - fixture.jacobian).abs().max();
        assert!(dj < 1e-6, "Jacobians differ by {dj}");
        assert!((s.mass - s.mass.transpose()).abs().max() < 1e-12);
        assert!(
            s.mass.cholesky().is_some(),
            "mass matrix not positive definite"
        );
        let ratio = s.mass.trace() / fixture.mass.trace();
        assert!(
            (0.5..2.0).contains(&ratio),
            "mass matrices of another scale: {ratio}"
        );
        // The plate faces up at the catching pose.
        let up = s.ee_pose.orientation * nalgebra::Vector3::z();
        assert!(up.z > 1.0 - 1e-6, "plate normal {up:?}");
    }

    #[test]
    fn a_non_orthonormal_pose_becomes_nan_and_faults_the_core() {
        let model = franka::Model::from_urdf(franka::model::FR3_URDF).unwrap();
        let state = franka::RobotState::default();
        let mut bad = RobotConfig::default().ee_in_flange;
        bad[0] = 2.0; // a scaled x axis
        let s = core_state(&model, &state, &bad);
        assert_eq!(
            s.validate(),
            Err(softcatch_core::InputError::NonFinite {
                field: "robot_state.ee_pose"
            })
        );
    }

    #[test]
    fn ages_map_host_stamps_onto_the_robot_clock() {
        assert_eq!(age(2_000_000_000, 1_500_000_000), 0.5);
        assert!(
            age(1_000, 2_000) < 0.0,
            "a stamp from the future has a negative age"
        );
        let mut t = Timing {
            histogram: Box::new([0; HISTOGRAM_BINS]),
            max_ns: 0,
            ticks: 0,
        };
        for us in 1..=100u64 {
            t.record(us * 1000 + 300);
        }
        t.record(5_000_000);
        assert_eq!(t.quantile(0.5), 51.5);
        assert_eq!(t.max_ns, 5_000_000);
        assert_eq!(t.quantile(1.0), (HISTOGRAM_BINS - 1) as f64 + 0.5);
    }

    /// Runs a start move at 1 ms, stopping at `stop_at` s if given; checks every setpoint
    /// against the scaled velocity and acceleration limits (finite differences) and returns
    /// the final setpoint and the time it took.
    fn start_move(stop_at: Option<f64>) -> ([f64; 7], f64) {
        let limits = RobotLimits::for_model(RobotModel::Fr3);
        let from = [0.0, 0.0, 0.0, -1.57, 0.0, 1.57, 0.785];
        let goal = softcatch_fixtures::plant::catch_pose(RobotModel::Fr3);
        let speed = 0.2;
        let mut m = StartMove::new(from, goal, limits, speed).unwrap();
        let dt = 1e-3;
        let (mut q0, _) = m.step(0.0, false);
        assert_eq!(q0, from, "the first setpoint is where the robot is");
        let mut v0 = [0.0; 7];
        let mut t = 0.0;
        loop {
            t += dt;
            assert!(t < 60.0, "the move never finished");
            let (q, done) = m.step(dt, stop_at.is_some_and(|s| t >= s));
            for j in 0..7 {
                let v = (q[j] - q0[j]) / dt;
                let a = (v - v0[j]) / dt;
                assert!(
                    v.abs() <= limits.joint.dq_max[j] * speed * 1.001,
                    "joint {j} v {v}"
                );
                assert!(
                    a.abs() <= limits.joint.ddq_max[j] * speed * 1.01 + 1e-6,
                    "joint {j} a {a}"
                );
                v0[j] = v;
            }
            q0 = q;
            if done {
                return (q, t);
            }
        }
    }

    #[test]
    fn the_start_move_reaches_the_pose_within_the_scaled_limits() {
        let (q, t) = start_move(None);
        assert_eq!(q, softcatch_fixtures::plant::catch_pose(RobotModel::Fr3));
        println!("start move: {t:.2} s");
    }

    #[test]
    fn a_stopped_start_move_brakes_within_the_limits_and_ends_at_rest() {
        let (_, full) = start_move(None);
        let (q, t) = start_move(Some(1.0));
        println!("stopped at 1 s, at rest at {t:.3} s (full move {full:.2} s)");
        assert!(t < 2.0 && t < full, "braking took until {t} s");
        assert_ne!(q, softcatch_fixtures::plant::catch_pose(RobotModel::Fr3));
    }

    /// The forwarder publishes every queued record in order and the callback's health, with the
    /// log overflow and the core's fault as status bits.
    #[test]
    fn the_forwarder_publishes_every_record_and_the_health() {
        use softcatch_shm::ipc::test_messages;
        ipc::init_logging();
        let prefix = ipc::unique_test_prefix();
        let channels = Channels::new(&prefix, "forwarder-test").unwrap();
        let mut logs = channels.controller_log().unwrap().subscriber().unwrap();
        let mut statuses = channels.host_status().unwrap().subscriber().unwrap();
        let mut queue: Box<LogQueue> = Box::default();
        let (mut producer, consumer) = queue.split();
        let health = Health::default();
        health.ticks.store(1234, Ordering::Relaxed);
        health.late_ticks.store(3, Ordering::Relaxed);
        health.log_dropped.store(2, Ordering::Relaxed);
        health
            .state
            .store(HostState::Fault as u32, Ordering::Relaxed);
        health.faults.store(
            fault_bit(&FaultReason::StaleWrench { age: 0.1 }),
            Ordering::Relaxed,
        );
        let finished = AtomicBool::new(false);
        std::thread::scope(|scope| {
            let forwarder = scope.spawn(|| forward_log(consumer, &health, &prefix, &finished));
            for i in 1..=500u64 {
                producer.enqueue(test_messages::controller_log(i)).unwrap();
                if i % 50 == 0 {
                    std::thread::sleep(Duration::from_millis(2));
                }
            }
            let (mut received, mut status, mut status_count) = (0u64, None, 0);
            let start = Instant::now();
            while (received < 500 || status_count < 3) && start.elapsed() < Duration::from_secs(5) {
                while let Some(r) = logs.receive().unwrap() {
                    received += 1;
                    let mut expected = test_messages::controller_log(received);
                    expected.header.sequence = received;
                    assert_eq!(r, expected, "record {received}");
                }
                if let Some(s) = statuses.latest().unwrap() {
                    status = Some(s);
                    status_count += 1;
                }
                std::thread::sleep(Duration::from_millis(20));
            }
            finished.store(true, Ordering::Release);
            assert_eq!(forwarder.join().unwrap(), Ok((500, 0)));
            assert_eq!(received, 500);
            assert_eq!(logs.lost(), 0);
            let s = status.expect("a host status");
            assert!(
                status_count >= 3,
                "statuses every 100 ms: {status_count} in {:?}",
                start.elapsed()
            );
            assert_eq!((s.ticks, s.deadline_misses, s.lost_messages), (1234, 3, 2));
            assert_eq!(s.state, HostState::Fault as u32);
            assert_eq!(
                s.faults,
                HostStatus::FAULT_SENSOR_STALE | HostStatus::FAULT_LOG_OVERFLOW
            );
            assert_eq!(s.pid, std::process::id());
        });
    }

    #[test]
    fn the_stall_hook_parses_seconds_and_millis() {
        assert_eq!(
            Stall::parse("1.5:10"),
            Ok(Stall {
                at: 1.5,
                duration: Duration::from_millis(10)
            })
        );
        for bad in ["", "1.5", "1.5:0", "-1:10", "x:10", "1:ten", "1:20000"] {
            assert!(Stall::parse(bad).is_err(), "{bad:?}");
        }
    }

    #[test]
    fn exit_codes_are_distinct() {
        let codes = [
            RunError::Channels(String::new()).exit_code(),
            RunError::NoSensor(String::new()).exit_code(),
            RunError::Connect(String::new()).exit_code(),
            RunError::NotReady(String::new()).exit_code(),
            RunError::Control(String::new()).exit_code(),
            RunError::Interrupted.exit_code(),
            EXIT_FAULT_HOLD,
        ];
        for (i, a) in codes.iter().enumerate() {
            assert!(*a > 2, "1 and 2 are taken by generic errors and usage");
            for b in &codes[i + 1..] {
                assert_ne!(a, b);
            }
        }
        assert_eq!(
            RunError::Refused(String::new()).exit_code(),
            RunError::NotReady(String::new()).exit_code()
        );
    }
}
