//! `softcatch sim --ipc`: the simulated catch with the real data path (feature `ipc`).
//!
//! Three processes, as on a real set-up:
//! - **the fixture** (`softcatch sim-fixture`, started by the controller): the simulated robot
//!   and its sensors. It publishes the F/T sensor's wrench samples and the object information
//!   (the release trigger's known free fall, [`ObservationSource::Simulation`]) on the
//!   shared-memory channels — the Net F/T bridge and the tracker of a real set-up — and plays
//!   the robot's side of the 1 kHz link over a pipe: it writes the robot state and reads the
//!   torque command, as FCI does over UDP;
//! - **the controller** (`softcatch sim --ipc`): per tick it reads the robot state from the
//!   pipe, takes the *freshest* wrench and object samples from the channels without blocking
//!   ([`Subscriber::latest`]; staleness comes from their stamps, so a silent publisher makes the
//!   core fault and hold), runs `Catcher::step` and publishes the log record;
//! - **the logger** (`softcatch log`): records the controller log channel to CSV.
//!
//! Stamps: the fixture stamps samples with the simulated robot clock (ns), the clock the
//! controller compares them with; on hardware both are CLOCK_MONOTONIC.
//!
//! The link's frames (little-endian f64): fixture → controller `b'S'` + [`STATE_VALUES`] values
//! (time, q, dq, τ_J, EE position, EE quaternion (x, y, z, w), J column-major, M column-major,
//! coriolis, gravity), or `b'E'` + u32 length + the fixture's half of the report ([`PlantReport`], JSON)
//! at the end; controller → fixture 7 torques. The metrics are computed by the fixture, which
//! alone knows the ground truth; the controller never sees it. The controller completes the
//! report with its own half, so `sim --ipc` prints what `sim` prints ([`Report`]), plus the
//! data path's figures.

use std::io::{BufReader, BufWriter, Read, Write};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use softcatch_core::catcher::{
    CatcherConfig, LogRecord, Method, ObjectObservation, Phase, TickInput, TickOutput,
};
use softcatch_core::plan::PlanStatus;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::{Matrix6x7, Pose, RobotState, Vector7, Wrench};
use softcatch_fixtures::metrics::{self, MetricsConfig, Sample};
use softcatch_fixtures::{Plant, RunStatus};
use softcatch_shm::ipc::Channels;
use softcatch_shm::{ControllerLog, Header, ObservationSource, WrenchSample};

use crate::sim::{
    ControllerReport, IpcFigures, Model, PlantReport, Report, Scenario, SimError, build_catcher,
};

/// Values in one robot-state frame.
pub const STATE_VALUES: usize = 1 + 7 * 3 + 3 + 4 + 42 + 49 + 7 + 7;

fn io(what: &str) -> impl Fn(std::io::Error) -> SimError + '_ {
    move |e| SimError::Output(format!("{what}: {e}"))
}

fn ipc_err(e: softcatch_shm::ipc::IpcError) -> SimError {
    SimError::Output(format!("shared memory: {e}"))
}

fn stamp(time: f64) -> u64 {
    (time.max(0.0) * 1e9).round() as u64
}

/// The robot state as a frame's values.
pub fn encode_state(s: &RobotState) -> [f64; STATE_VALUES] {
    let mut v = [0.0; STATE_VALUES];
    let mut i = 0;
    let mut put = |x: f64| {
        if let Some(slot) = v.get_mut(i) {
            *slot = x;
        }
        i += 1;
    };
    put(s.time);
    s.q.iter()
        .chain(s.dq.iter())
        .chain(s.tau_j.iter())
        .for_each(|x| put(*x));
    s.ee_pose.position.iter().for_each(|x| put(*x));
    let q = s.ee_pose.orientation.quaternion();
    [q.i, q.j, q.k, q.w].into_iter().for_each(&mut put);
    s.jacobian
        .iter()
        .chain(s.mass.iter())
        .chain(s.coriolis.iter())
        .chain(s.gravity.iter())
        .for_each(|x| put(*x));
    v
}

/// The robot state from a frame's values (the inverse of [`encode_state`]).
pub fn decode_state(v: &[f64; STATE_VALUES]) -> RobotState {
    let seven = |at: usize| Vector7::from_fn(|r, _| v[at + r]);
    let position = Vector3::new(v[22], v[23], v[24]);
    let orientation = UnitQuaternion::new_unchecked(Quaternion::new(v[28], v[25], v[26], v[27]));
    RobotState {
        time: v[0],
        q: seven(1),
        dq: seven(8),
        tau_j: seven(15),
        ee_pose: Pose {
            position,
            orientation,
        },
        jacobian: Matrix6x7::from_column_slice(&v[29..71]),
        mass: softcatch_core::Matrix7::from_column_slice(&v[71..120]),
        coriolis: seven(120),
        gravity: seven(127),
    }
}

/// The fixture process: runs the plant for `scenario`, publishes wrench and object samples
/// under `prefix`, serves the robot link on `input`/`output`. `stop_wrench_after`: stop
/// publishing wrench samples from this simulated time on (a sensor bridge that died).
pub fn run_fixture(
    scenario: &Scenario,
    prefix: &str,
    stop_wrench_after: Option<f64>,
    input: impl Read,
    output: impl Write,
) -> Result<(), SimError> {
    let mut plant_config = scenario.plant_config()?;
    // The forecast's inputs are the scenario's (object, contact law, joints), not the post-catch
    // model: the controller process, with its own configuration, sets the same thresholds.
    let fp_ic = Scenario {
        method: Method::FpIc,
        ..*scenario
    };
    let mut forecaster = build_catcher(&fp_ic, &CatcherConfig::default(), &plant_config, None)?;
    crate::sim::forecast_setup(scenario, &mut forecaster, &mut plant_config)?;
    let mut plant =
        Plant::new(plant_config).map_err(|e| SimError::Scenario(format!("fixture: {e}")))?;
    let channels = Channels::new(prefix, "softcatch-sim-fixture").map_err(ipc_err)?;
    let mut wrench_pub = channels
        .wrench()
        .map_err(ipc_err)?
        .publisher()
        .map_err(ipc_err)?;
    let mut object_pub = channels
        .object()
        .map_err(ipc_err)?
        .publisher()
        .map_err(ipc_err)?;
    let release = plant_config.ball0.position;
    let trigger = ObjectObservation::released(release, 0.0)
        .map_err(|e| SimError::Scenario(format!("release: {e}")))?;
    let mut input = BufReader::new(input);
    let mut output = BufWriter::new(output);
    let ticks = (scenario.duration / softcatch_core::limits::CONTROL_PERIOD).round() as usize;
    let mut samples = vec![Sample::from_observation(plant.observation())];
    let mut torque_bytes = [0u8; 56];
    for _ in 0..ticks {
        let obs = *plant.observation();
        let now = obs.robot.time;
        if stop_wrench_after.is_none_or(|t| now < t) {
            let w = WrenchSample {
                header: Header::new(stamp(now), 0),
                force: obs.wrench.force.into(),
                torque: obs.wrench.torque.into(),
                status: WrenchSample::STATUS_TARED,
                device_status: 0,
            };
            wrench_pub.publish(w).map_err(ipc_err)?;
        }
        let state = trigger.ballistic.state_at(now - trigger.time);
        let o = softcatch_shm::ObjectObservation {
            header: Header::new(stamp(now), 0),
            position: state.position.into(),
            velocity: state.velocity.into(),
            source: ObservationSource::Simulation as u32,
            valid: softcatch_shm::ObjectObservation::VALID_POSITION
                | softcatch_shm::ObjectObservation::VALID_VELOCITY,
            ..softcatch_shm::ObjectObservation::default()
        };
        object_pub.publish(o).map_err(ipc_err)?;
        output.write_all(b"S").map_err(io("robot link"))?;
        for x in encode_state(&obs.robot) {
            output
                .write_all(&x.to_le_bytes())
                .map_err(io("robot link"))?;
        }
        output.flush().map_err(io("robot link"))?;
        if input.read_exact(&mut torque_bytes).is_err() {
            break; // The controller hung up: end of the run.
        }
        let torque = Vector7::from_fn(|r, _| {
            let mut b = [0u8; 8];
            b.copy_from_slice(&torque_bytes[r * 8..r * 8 + 8]);
            f64::from_le_bytes(b)
        });
        let obs = *plant.step(Some(&torque));
        samples.push(Sample::from_observation(&obs));
        if obs.status != RunStatus::Running {
            break;
        }
    }
    let last = plant.observation();
    let m = metrics::compute(
        &samples,
        scenario.ball_mass,
        last.status,
        &MetricsConfig {
            limits: plant_config.limits,
            ..MetricsConfig::default()
        },
    )
    .map_err(|e| SimError::Output(format!("metrics: {e}")))?;
    let report = PlantReport::new(&m, &samples, last, &plant_config);
    let json = serde_json::to_string(&report)
        .map_err(|e| SimError::Output(format!("fixture report: {e}")))?;
    output.write_all(b"E").map_err(io("robot link"))?;
    output
        .write_all(&(json.len() as u32).to_le_bytes())
        .map_err(io("robot link"))?;
    output
        .write_all(json.as_bytes())
        .map_err(io("robot link"))?;
    output.flush().map_err(io("robot link"))
}

/// The core's wrench from a wrench-channel sample (sensor frame, N and Nm).
pub fn core_wrench(w: &WrenchSample) -> Wrench {
    Wrench {
        force: Vector3::from(w.force),
        torque: Vector3::from(w.torque),
    }
}

/// The core's object observation from an object-channel sample, as estimated at `time` (s, on
/// the core's clock); `None` for a state the predictor refuses (non-finite).
pub fn core_object(o: &softcatch_shm::ObjectObservation, time: f64) -> Option<ObjectObservation> {
    Ballistic::new(
        Vector3::from(o.position),
        Vector3::from(o.velocity),
        GRAVITY,
    )
    .ok()
    .map(|ballistic| ObjectObservation { ballistic, time })
}

/// The core's log record as the shared-memory message. Flags beyond the message's own
/// (`FLAG_*`) keep the core's bit positions (`log_flags`). The contact force is rotated into
/// the sensor (EE) frame with `ee_orientation`.
pub fn controller_log(
    r: &LogRecord,
    ee_orientation: &UnitQuaternion<f64>,
    stamp_ns: u64,
    step_ns: u32,
) -> ControllerLog {
    let planner_status = match r.planner_status {
        PlanStatus::Idle => 0,
        PlanStatus::Planned => 1,
        PlanStatus::Degraded => 2,
        PlanStatus::ObjectGone => 3,
        PlanStatus::InvalidInput(_) => 4,
    };
    let phase = match r.phase {
        Phase::Idle => 0,
        Phase::PreCatch => 1,
        Phase::PostCatch => 2,
        Phase::Hold => 3,
        Phase::Fault => 4,
    };
    let f = ee_orientation.inverse() * Vector3::from(r.contact_force);
    ControllerLog {
        header: Header::new(stamp_ns, 0),
        time: r.time,
        phase,
        planner_status,
        planner_iterations: r.planner_iterations,
        flags: r.flags,
        ee_position: r.ee_position,
        ee_velocity: r.ee_velocity,
        desired_position: r.desired_position,
        desired_velocity: r.desired_velocity,
        stiffness: r.stiffness,
        force: [f.x, f.y, f.z],
        torque: [0.0; 3],
        tau: r.tau,
        object_position: r.object_position,
        object_velocity: r.object_velocity,
        catch_time: r.catch_time,
        catch_position: r.catch_position,
        step_ns,
        reserved: 0,
    }
}

/// The controller process of `softcatch sim --ipc`: starts the fixture (`exe sim-fixture`)
/// and the logger (`exe log`) and runs the catch through the channels under `prefix`.
/// `fixture_args` are the scenario's flags for the fixture process; `log_path` the logger's
/// CSV. Returns the run's report: the fixture's half as it sent it, the controller's own.
pub fn run_controller(
    exe: &Path,
    scenario: &Scenario,
    fixture_args: &[String],
    config: &CatcherConfig,
    model: Option<Model>,
    prefix: &str,
    log_path: &Path,
) -> Result<Report, SimError> {
    let mut plant_config = scenario.plant_config()?;
    let mut catcher = build_catcher(scenario, config, &plant_config, model)?;
    let collision = crate::sim::forecast_setup(scenario, &mut catcher, &mut plant_config)?;
    let channels = Channels::new(prefix, "softcatch-sim-controller").map_err(ipc_err)?;
    let wrench_channel = channels.wrench().map_err(ipc_err)?;
    let object_channel = channels.object().map_err(ipc_err)?;
    let log_channel = channels.controller_log().map_err(ipc_err)?;
    let mut wrench_sub = wrench_channel.subscriber().map_err(ipc_err)?;
    let mut object_sub = object_channel.subscriber().map_err(ipc_err)?;
    let mut log_pub = log_channel.publisher().map_err(ipc_err)?;

    let mut logger = Command::new(exe)
        .args(["log", "--prefix", prefix, "--until-silent", "0.3", "--out"])
        .arg(log_path)
        .stdout(Stdio::piped())
        .spawn()
        .map_err(io("start the logger"))?;
    let mut logger_out = BufReader::new(
        logger
            .stdout
            .take()
            .ok_or_else(|| SimError::Output("logger: no stdout".into()))?,
    );
    let mut line = String::new();
    std::io::BufRead::read_line(&mut logger_out, &mut line).map_err(io("logger"))?;
    if !line.starts_with("logging ") {
        return Err(SimError::Output(format!("logger did not start: {line}")));
    }

    let mut fixture = Command::new(exe)
        .arg("sim-fixture")
        .args(fixture_args)
        .args(["--prefix", prefix])
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .spawn()
        .map_err(io("start the fixture"))?;
    let mut link_in = BufReader::new(
        fixture
            .stdout
            .take()
            .ok_or_else(|| SimError::Output("fixture: no stdout".into()))?,
    );
    let mut link_out = BufWriter::new(
        fixture
            .stdin
            .take()
            .ok_or_else(|| SimError::Output("fixture: no stdin".into()))?,
    );

    let mut out = TickOutput::default();
    let (mut wrench, mut object): (
        Option<WrenchSample>,
        Option<softcatch_shm::ObjectObservation>,
    ) = (None, None);
    // Sized for the whole run: no allocation in the tick loop.
    let ticks = (scenario.duration / softcatch_core::limits::CONTROL_PERIOD).round() as usize;
    let mut tick_ns = Vec::with_capacity(ticks + 1);
    let mut controller = ControllerReport::default();
    let started = Instant::now();
    let mut frame = [0u8; STATE_VALUES * 8];
    let plant = loop {
        let mut tag = [0u8; 1];
        link_in.read_exact(&mut tag).map_err(io("robot link"))?;
        if tag[0] == b'E' {
            let mut len = [0u8; 4];
            link_in.read_exact(&mut len).map_err(io("robot link"))?;
            let mut text = vec![0u8; u32::from_le_bytes(len) as usize];
            link_in.read_exact(&mut text).map_err(io("robot link"))?;
            break serde_json::from_slice::<PlantReport>(&text)
                .map_err(|e| SimError::Output(format!("fixture report: {e}")))?;
        }
        link_in.read_exact(&mut frame).map_err(io("robot link"))?;
        let t0 = Instant::now();
        let mut values = [0.0; STATE_VALUES];
        for (v, b) in values.iter_mut().zip(frame.chunks_exact(8)) {
            let mut a = [0u8; 8];
            a.copy_from_slice(b);
            *v = f64::from_le_bytes(a);
        }
        let robot = decode_state(&values);
        if let Some(w) = wrench_sub.latest().map_err(ipc_err)? {
            wrench = Some(w);
        }
        if let Some(o) = object_sub.latest().map_err(ipc_err)? {
            object = Some(o);
        }
        let in_flight = matches!(catcher.phase(), Phase::Idle | Phase::PreCatch);
        let object_info = object
            .filter(|_| in_flight)
            .and_then(|o| core_object(&o, o.header.stamp_ns as f64 * 1e-9));
        // No wrench sample yet: an ancient stamp, so the core faults rather than guess.
        let (w, wrench_time) = match wrench {
            Some(w) => (core_wrench(&w), w.header.stamp_ns as f64 * 1e-9),
            None => (Wrench::default(), -1e9),
        };
        let input = TickInput {
            robot,
            wrench: w,
            wrench_time,
            object: object_info,
        };
        let status = catcher.step(&input, &mut out);
        controller.record(robot.time, in_flight, status, &out);
        let elapsed = t0.elapsed().as_nanos().min(u128::from(u32::MAX)) as u32;
        let record = controller_log(
            &out.log,
            &robot.ee_pose.orientation,
            stamp(robot.time),
            elapsed,
        );
        log_pub.publish(record).map_err(ipc_err)?;
        tick_ns.push(t0.elapsed().as_nanos() as f64);
        for x in out.torque.iter() {
            link_out
                .write_all(&x.to_le_bytes())
                .map_err(io("robot link"))?;
        }
        link_out.flush().map_err(io("robot link"))?;
    };
    drop(link_out);
    let _ = fixture.wait();
    drop(log_pub);
    let mut rest = String::new();
    logger_out.read_to_string(&mut rest).map_err(io("logger"))?;
    let _ = logger.wait();
    let wall = started.elapsed().as_secs_f64();
    tick_ns.sort_by(f64::total_cmp);
    let median = tick_ns.get(tick_ns.len() / 2).copied().unwrap_or(0.0) * 1e-3;
    let max = tick_ns.last().copied().unwrap_or(0.0) * 1e-3;
    controller.final_phase = catcher.phase();
    Ok(Report {
        scenario: *scenario,
        plant,
        controller,
        wall_time: wall,
        collision: Some(collision),
        ipc: Some(IpcFigures {
            prefix: prefix.to_owned(),
            ticks: tick_ns.len(),
            tick_median_us: median,
            tick_max_us: max,
            logger: rest.trim().to_owned(),
        }),
    })
}
