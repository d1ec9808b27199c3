//! The C ABI over the softcatch core, for C and C++ processes on libfranka.
//!
//! Three kinds of call:
//! - **setup** ([`softcatch_config_default`], [`softcatch_catcher_new`]): fill a
//!   configuration with the core's defaults, change what the rig differs in, and create the
//!   catcher from it and the post-catch model file's bytes. These may allocate and take
//!   milliseconds: call them before the control loop starts.
//! - **the tick** ([`softcatch_step`]): one 1 kHz step from a robot state laid out like
//!   libfranka's `RobotState` and `Model` outputs. It never allocates, never blocks and never
//!   panics: a bad input is a status, and the core then holds the arm compliantly.
//! - **teardown and messages** ([`softcatch_catcher_free`], [`softcatch_fault_message`]).
//!
//! Ownership: the caller owns every struct it passes; a catcher is owned by the caller from
//! [`softcatch_catcher_new`] until [`softcatch_catcher_free`]. Threading: a catcher belongs to
//! one thread at a time; `softcatch_step` is not re-entrant on the same catcher. Every struct
//! starts with `version`, which must be [`SOFTCATCH_ABI_VERSION`]: a caller built against
//! another layout gets [`SOFTCATCH_ERR_VERSION`] instead of misread memory.
#![allow(unsafe_code)] // the ABI boundary: raw pointers from C, checked before use

use core::ffi::c_char;
use core::fmt::Write as _;

use nalgebra::Vector3;
use softcatch_core::catcher::{
    Catcher, CatcherConfig, FaultReason, Method, ObjectObservation, Phase, Status, TickInput,
    TickOutput,
};
use softcatch_core::limits::{CollisionThresholds, RobotLimits, RobotModel};
use softcatch_core::plan::PlanStatus;
use softcatch_core::predict::{Ballistic, GRAVITY};
use softcatch_core::shock::ContactLaw;
use softcatch_core::types::{Matrix6x7, Matrix7, Pose, RobotState, Wrench};
use softcatch_core::{InputError, Vector7};

/// Layout version of every struct of this ABI.
pub const SOFTCATCH_ABI_VERSION: u32 = 3;

/// The tick ran the phase's law.
pub const SOFTCATCH_OK: i32 = 0;
/// The catcher is in its safe hold (an input was bad or stale, see
/// [`softcatch_fault_message`]); the output torque is the hold's and is safe to send.
pub const SOFTCATCH_FAULT: i32 = 1;
/// A required pointer was null; nothing was read or written.
pub const SOFTCATCH_ERR_NULL: i32 = -1;
/// A struct's `version` is not [`SOFTCATCH_ABI_VERSION`]; nothing was read or written.
pub const SOFTCATCH_ERR_VERSION: i32 = -2;
/// The configuration was refused; the message names the field.
pub const SOFTCATCH_ERR_CONFIG: i32 = -3;
/// The model file was refused; the message names the field by its path in the file.
pub const SOFTCATCH_ERR_MODEL: i32 = -4;

/// Method: fixed position, impedance control.
pub const SOFTCATCH_METHOD_FP_IC: u32 = 0;
/// Method: velocity matching, constant stiffness.
pub const SOFTCATCH_METHOD_VM_IC: u32 = 1;
/// Method: velocity matching and the human variable stiffness.
pub const SOFTCATCH_METHOD_VM_VIC: u32 = 2;
/// Robot: Franka Emika Panda (FER).
pub const SOFTCATCH_ROBOT_PANDA: u32 = 0;
/// Robot: Franka Research 3.
pub const SOFTCATCH_ROBOT_FR3: u32 = 1;
/// Object sample: none this tick (the catcher keeps what it had).
pub const SOFTCATCH_OBJECT_NONE: u32 = 0;
/// Object sample: released at rest from `position` at `time`. Send it once: on the ticks
/// after it that carry no sample, the catcher follows the free fall from it (what a perfect
/// tracker would report), as `softcatch run` does with its release trigger.
pub const SOFTCATCH_OBJECT_RELEASED: u32 = 1;
/// Object sample: a tracker's estimate, `position` and `velocity` at `time`.
pub const SOFTCATCH_OBJECT_TRACKED: u32 = 2;

/// [`softcatch_struct_size`]: `SoftcatchConfig`.
pub const SOFTCATCH_STRUCT_CONFIG: u32 = 0;
/// [`softcatch_struct_size`]: `SoftcatchInput`.
pub const SOFTCATCH_STRUCT_INPUT: u32 = 1;
/// [`softcatch_struct_size`]: `SoftcatchOutput`.
pub const SOFTCATCH_STRUCT_OUTPUT: u32 = 2;

/// What the catcher is told about the rig. [`softcatch_config_default`] fills every field
/// with the core's defaults; change what your rig differs in. Units SI, frames as in the
/// core: `O` the robot base, EE the plate's top centre.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftcatchConfig {
    /// [`SOFTCATCH_ABI_VERSION`].
    pub version: u32,
    /// `SOFTCATCH_METHOD_*`.
    pub method: u32,
    /// `SOFTCATCH_ROBOT_*`: whose limits bound the plans and torques.
    pub robot: u32,
    /// 1: the object's contact law below is known (the impact forecast uses it).
    pub has_contact_law: u32,
    /// Object mass, kg.
    pub object_mass: f64,
    /// Object radius, m.
    pub object_radius: f64,
    /// Object–plate coefficient of restitution.
    pub object_restitution: f64,
    /// Hunt–Crossley stiffness of the object on the plate, N/m^n.
    pub contact_stiffness: f64,
    /// Its exponent `n`.
    pub contact_exponent: f64,
    /// Mass the F/T sensor weighs (the plate), kg.
    pub plate_mass: f64,
    /// The plate's centre of mass in the EE frame, m.
    pub plate_com: [f64; 3],
    /// The sensing frame's origin in the EE frame, m.
    pub sensor_offset: [f64; 3],
    /// Compression that declares contact, N.
    pub contact_threshold: f64,
    /// Oldest wrench sample accepted, s.
    pub wrench_max_age: f64,
    /// Oldest object sample accepted in PreCatch, s.
    pub object_max_age: f64,
    /// Largest step of the robot clock accepted between ticks, s.
    pub max_tick_gap: f64,
    /// The robot's upper collision thresholds as set on it (joint torques, Nm).
    pub collision_joint_torque: [f64; 7],
    /// The robot's upper Cartesian collision thresholds (force N, torque Nm).
    pub collision_cartesian: [f64; 6],
    /// 1: `expected_release` is where the object will be let go, known before it is (e.g. a
    /// dropper's fixed point): the velocity-matching methods then plan the catch on the ticks
    /// before any object sample, so the first plan in flight starts warm.
    pub has_expected_release: u32,
    /// Zero.
    pub reserved: u32,
    /// The release point, m, in `O` (read when `has_expected_release` is 1).
    pub expected_release: [f64; 3],
    /// The planner's step, s: a whole number of 1 ms ticks. The default re-plans every tick;
    /// 0.004 with `planner_work_budget` 30 is the 4 ms planner, for a processor that cannot
    /// afford a plan every tick.
    pub planner_dt: f64,
    /// Work units a plan may spend (a polish round 2, an ADMM iteration or check 1), at least
    /// 4: it bounds every tick's plan. 6 suits a tracker's estimate, which moves every frame.
    pub planner_work_budget: u32,
    /// 1: plan a short made-up catch on the Idle ticks and forget it, so that the first real
    /// plan finds its code warm (the plans are the same to the bit); 0: not.
    pub warm_up: u32,
}

/// libfranka's state and model outputs the tick needs, in libfranka's layouts: `O_T_EE` and
/// `zero_jacobian` for the end effector set to the plate's top centre (`Robot::setEE`),
/// column-major as `std::array` holds them.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
#[allow(non_snake_case)] // libfranka's field names
pub struct SoftcatchRobotState {
    /// `RobotState::O_T_EE`, column-major 4×4.
    pub O_T_EE: [f64; 16],
    /// `Model::zeroJacobian(Frame::kEndEffector, state)`, column-major 6×7.
    pub zero_jacobian: [f64; 42],
    /// `Model::mass(state)`, column-major 7×7.
    pub mass: [f64; 49],
    /// `Model::coriolis(state)`, Nm.
    pub coriolis: [f64; 7],
    /// `Model::gravity(state)`, Nm (the robot adds it to the command).
    pub gravity: [f64; 7],
    /// `RobotState::tau_J`, Nm.
    pub tau_J: [f64; 7],
    /// `RobotState::q`, rad.
    pub q: [f64; 7],
    /// `RobotState::dq`, rad/s.
    pub dq: [f64; 7],
    /// `RobotState::time`, s.
    pub time: f64,
}

/// The latest F/T sample: sensor frame, bias removed, compression negative.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftcatchWrench {
    /// Force, N.
    pub force: [f64; 3],
    /// Torque, Nm.
    pub torque: [f64; 3],
    /// When it was measured, on the robot's clock, s.
    pub time: f64,
}

/// Object information this tick, if any.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftcatchObject {
    /// `SOFTCATCH_OBJECT_*`.
    pub kind: u32,
    /// Padding, 0.
    pub reserved: u32,
    /// Centre of the object in `O`, m.
    pub position: [f64; 3],
    /// Its velocity in `O`, m/s (`SOFTCATCH_OBJECT_TRACKED` only).
    pub velocity: [f64; 3],
    /// Time of the sample on the robot's clock, s.
    pub time: f64,
}

/// One tick's inputs.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftcatchInput {
    /// [`SOFTCATCH_ABI_VERSION`].
    pub version: u32,
    /// Padding, 0.
    pub reserved: u32,
    /// The robot.
    pub robot: SoftcatchRobotState,
    /// The F/T sensor.
    pub wrench: SoftcatchWrench,
    /// The object.
    pub object: SoftcatchObject,
}

/// One tick's outputs.
#[repr(C)]
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SoftcatchOutput {
    /// [`SOFTCATCH_ABI_VERSION`] (the caller sets it).
    pub version: u32,
    /// Phase after the tick: 0 Idle, 1 PreCatch, 2 PostCatch, 3 Hold, 4 Fault.
    pub phase: u32,
    /// Last plan: 0 none, 1 planned, 2 degraded, 3 object gone, 4 invalid input.
    pub planner_status: u32,
    /// Largest ADMM iteration count of the last plan.
    pub planner_iterations: u32,
    /// The core's log flags (bit 0 contact, 1 catching point, 2 torque saturated, 3 rate
    /// saturated, 5 twist scaled, 6 impact torque, 7 fault).
    pub flags: u32,
    /// Padding, 0.
    pub reserved: u32,
    /// Joint torques to command, gravity excluded (`franka::Torques`), Nm.
    pub tau_d: [f64; 7],
    /// Desired EE position in `O`, m.
    pub desired_position: [f64; 3],
    /// Desired EE velocity in `O`, m/s.
    pub desired_velocity: [f64; 3],
    /// Active stiffness (x, y, z N/m; rx, ry, rz Nm/rad).
    pub stiffness: [f64; 6],
    /// Estimated contact force on the plate in `O`, N.
    pub contact_force: [f64; 3],
    /// Predicted catching time of the last plan (robot clock), s; NaN without one.
    pub catch_time: f64,
    /// Predicted catching point of the last plan in `O`, m; NaN without one.
    pub catch_position: [f64; 3],
}

/// A catcher: opaque to C.
#[derive(Debug)]
pub struct SoftcatchCatcher {
    catcher: Catcher,
    /// The last fault, for [`softcatch_fault_message`].
    fault: Option<FaultReason>,
    /// The last release, followed in flight on ticks without an object sample.
    release: Option<ObjectObservation>,
}

/// Writes `msg` into the caller's buffer, truncated and NUL-terminated; nothing if null.
///
/// # Safety
/// `buf` is null or valid for `len` bytes.
unsafe fn write_message(buf: *mut c_char, len: usize, msg: &str) {
    if buf.is_null() || len == 0 {
        return;
    }
    let n = msg.len().min(len - 1);
    // SAFETY: the caller gives `len` writable bytes at `buf`; `n + 1 <= len`.
    unsafe {
        core::ptr::copy_nonoverlapping(msg.as_ptr(), buf.cast::<u8>(), n);
        *buf.add(n) = 0;
    }
}

/// A fixed buffer for messages formatted without allocating.
struct Message {
    bytes: [u8; 256],
    len: usize,
}

impl Message {
    fn new() -> Self {
        Self {
            bytes: [0; 256],
            len: 0,
        }
    }

    fn as_str(&self) -> &str {
        // Whole UTF-8 characters only are ever written (see write_str).
        core::str::from_utf8(&self.bytes[..self.len]).unwrap_or("")
    }
}

impl core::fmt::Write for Message {
    fn write_str(&mut self, s: &str) -> core::fmt::Result {
        for c in s.chars() {
            let mut utf8 = [0u8; 4];
            let e = c.encode_utf8(&mut utf8).as_bytes();
            if self.len + e.len() > self.bytes.len() {
                return Ok(()); // truncated
            }
            self.bytes[self.len..self.len + e.len()].copy_from_slice(e);
            self.len += e.len();
        }
        Ok(())
    }
}

fn describe(reason: &FaultReason, m: &mut Message) {
    let _ = match reason {
        FaultReason::Input(e) => write!(m, "bad input: {e}"),
        FaultReason::TimeNotIncreasing { previous, now } => write!(
            m,
            "robot_state.time: {now} s is not after the last tick's {previous} s"
        ),
        FaultReason::TimeGap { previous, now } => write!(
            m,
            "robot_state.time: {:.4} s since the last tick, more than max_tick_gap",
            now - previous
        ),
        FaultReason::StaleWrench { age } => write!(
            m,
            "wrench.time: the sample is {:.4} s old, more than wrench_max_age",
            age
        ),
        FaultReason::StaleObject { age } => write!(
            m,
            "object.time: the sample is {:.4} s old, more than object_max_age",
            age
        ),
        FaultReason::Control(c) => write!(m, "controller: {c:?}"),
    };
}

fn robot_model(code: u32) -> Option<RobotModel> {
    match code {
        SOFTCATCH_ROBOT_PANDA => Some(RobotModel::Panda),
        SOFTCATCH_ROBOT_FR3 => Some(RobotModel::Fr3),
        _ => None,
    }
}

/// The core configuration `c` stands for (what [`softcatch_catcher_new`] builds), for Rust
/// drivers and tests of the ABI; the error names the field.
pub fn core_config(c: &SoftcatchConfig) -> Result<CatcherConfig, &'static str> {
    let mut config = CatcherConfig {
        method: match c.method {
            SOFTCATCH_METHOD_FP_IC => Method::FpIc,
            SOFTCATCH_METHOD_VM_IC => Method::VmIc,
            SOFTCATCH_METHOD_VM_VIC => Method::VmVic,
            _ => return Err("method: not one of SOFTCATCH_METHOD_*"),
        },
        ..CatcherConfig::default()
    };
    let robot = robot_model(c.robot).ok_or("robot: not one of SOFTCATCH_ROBOT_*")?;
    config.controller.limits = *RobotLimits::for_model(robot);
    config.object.object_mass = c.object_mass;
    config.object.restitution = c.object_restitution;
    config.planner.object_radius = c.object_radius;
    config.contact.plate_mass = c.plate_mass;
    config.contact.plate_com = Vector3::from(c.plate_com);
    config.contact.threshold = c.contact_threshold;
    config.level.sensor_offset = Vector3::from(c.sensor_offset);
    config.wrench_max_age = c.wrench_max_age;
    config.object_max_age = c.object_max_age;
    config.max_tick_gap = c.max_tick_gap;
    config.collision = CollisionThresholds {
        joint_torque: c.collision_joint_torque,
        cartesian: c.collision_cartesian,
    };
    config.impact_contact = match c.has_contact_law {
        0 => None,
        1 => Some(ContactLaw {
            stiffness: c.contact_stiffness,
            exponent: c.contact_exponent,
        }),
        _ => return Err("has_contact_law: must be 0 or 1"),
    };
    config.expected_release = match (c.has_expected_release, c.reserved) {
        (0, 0) => None,
        (1, 0) => Some(c.expected_release),
        (_, 0) => return Err("has_expected_release: must be 0 or 1"),
        _ => return Err("reserved: must be 0"),
    };
    config.planner.dt = c.planner_dt;
    config.planner.work_budget = c.planner_work_budget;
    config.warm_up = match c.warm_up {
        0 => false,
        1 => true,
        _ => return Err("warm_up: must be 0 or 1"),
    };
    Ok(config)
}

/// Fills `out` with the core's defaults for `robot` (`SOFTCATCH_ROBOT_*`) and VM-VIC.
/// Returns [`SOFTCATCH_OK`], [`SOFTCATCH_ERR_NULL`] or [`SOFTCATCH_ERR_CONFIG`] (unknown
/// robot). Setup time.
///
/// # Safety
/// `out` is null or points to a writable `SoftcatchConfig`.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn softcatch_config_default(robot: u32, out: *mut SoftcatchConfig) -> i32 {
    if robot_model(robot).is_none() {
        return SOFTCATCH_ERR_CONFIG;
    }
    if out.is_null() {
        return SOFTCATCH_ERR_NULL;
    }
    let d = CatcherConfig::default();
    let c = SoftcatchConfig {
        version: SOFTCATCH_ABI_VERSION,
        method: SOFTCATCH_METHOD_VM_VIC,
        robot,
        has_contact_law: u32::from(d.impact_contact.is_some()),
        object_mass: d.object.object_mass,
        object_radius: d.planner.object_radius,
        object_restitution: d.object.restitution,
        contact_stiffness: d.impact_contact.map_or(0.0, |l| l.stiffness),
        contact_exponent: d.impact_contact.map_or(1.5, |l| l.exponent),
        plate_mass: d.contact.plate_mass,
        plate_com: d.contact.plate_com.into(),
        sensor_offset: d.level.sensor_offset.into(),
        contact_threshold: d.contact.threshold,
        wrench_max_age: d.wrench_max_age,
        object_max_age: d.object_max_age,
        max_tick_gap: d.max_tick_gap,
        collision_joint_torque: d.collision.joint_torque,
        collision_cartesian: d.collision.cartesian,
        has_expected_release: u32::from(d.expected_release.is_some()),
        reserved: 0,
        expected_release: d.expected_release.unwrap_or([0.0; 3]),
        planner_dt: d.planner.dt,
        planner_work_budget: d.planner.work_budget,
        warm_up: u32::from(d.warm_up),
    };
    // SAFETY: checked non-null; the caller gives a writable struct.
    unsafe { out.write(c) };
    SOFTCATCH_OK
}

/// Creates a catcher from `config` and the post-catch model file's bytes (`model`, `len`;
/// JSON as `softcatch learn` writes it; may be null for FP-IC, which needs none). On success
/// stores it in `*out` and returns [`SOFTCATCH_OK`]; otherwise `*out` is null, a message that
/// names the field goes to `error` (`error_len` bytes, NUL-terminated; may be null), and the
/// status says which input was refused. Setup time: allocates, takes milliseconds, and builds
/// the catcher (about 215 KiB) on the calling thread's stack before moving it to the heap, so
/// call it from a thread with at least 1 MiB of stack (a process's main thread has 8 MiB).
///
/// # Safety
/// `config` is null or a valid `SoftcatchConfig`; `model` is null or valid for `len` bytes;
/// `out` is null or writable; `error` is null or valid for `error_len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn softcatch_catcher_new(
    config: *const SoftcatchConfig,
    model: *const u8,
    len: usize,
    out: *mut *mut SoftcatchCatcher,
    error: *mut c_char,
    error_len: usize,
) -> i32 {
    if out.is_null() || config.is_null() {
        // SAFETY: `error` is null or valid for `error_len` bytes (the contract).
        unsafe { write_message(error, error_len, "config and out must not be null") };
        return SOFTCATCH_ERR_NULL;
    }
    // SAFETY: checked non-null; the caller gives a writable pointer.
    unsafe { out.write(core::ptr::null_mut()) };
    // SAFETY: checked non-null; the caller gives a valid struct.
    let c = unsafe { config.read() };
    let fail = |status: i32, msg: &str| {
        // SAFETY: as above.
        unsafe { write_message(error, error_len, msg) };
        status
    };
    if c.version != SOFTCATCH_ABI_VERSION {
        return fail(
            SOFTCATCH_ERR_VERSION,
            "config.version: not SOFTCATCH_ABI_VERSION (built against another header?)",
        );
    }
    let catcher_config = match core_config(&c) {
        Ok(k) => k,
        Err(msg) => return fail(SOFTCATCH_ERR_CONFIG, msg),
    };
    let post_catch = if model.is_null() {
        None
    } else {
        // SAFETY: non-null; the caller gives `len` readable bytes.
        let bytes = unsafe { core::slice::from_raw_parts(model, len) };
        let Ok(text) = core::str::from_utf8(bytes) else {
            return fail(SOFTCATCH_ERR_MODEL, "model file: not UTF-8 text");
        };
        let built = <softcatch_model::ModelFile>::from_json(text).and_then(|f| f.build());
        match built {
            Ok(m) => Some((*m.kmp, *m.stiffness)),
            Err(e) => return fail(SOFTCATCH_ERR_MODEL, &e.to_string()),
        }
    };
    match Catcher::new(catcher_config, post_catch) {
        Ok(catcher) => {
            let boxed = Box::new(SoftcatchCatcher {
                catcher,
                fault: None,
                release: None,
            });
            // SAFETY: checked non-null above.
            unsafe { out.write(Box::into_raw(boxed)) };
            SOFTCATCH_OK
        }
        Err(e) => fail(SOFTCATCH_ERR_CONFIG, &e.to_string()),
    }
}

/// Frees a catcher from [`softcatch_catcher_new`]; null is ignored.
///
/// # Safety
/// `catcher` is null or from `softcatch_catcher_new`, not freed before and not in use.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn softcatch_catcher_free(catcher: *mut SoftcatchCatcher) {
    if !catcher.is_null() {
        // SAFETY: from Box::into_raw in softcatch_catcher_new, freed once (the contract).
        drop(unsafe { Box::from_raw(catcher) });
    }
}

/// The core's tick input of a C one, as [`softcatch_step`] converts it: a pose that is not a
/// rigid transform becomes NaN (the core then faults naming it), an object sample that is not
/// finite is dropped.
pub fn core_input(i: &SoftcatchInput) -> TickInput {
    convert(i).0
}

/// [`core_input`], and why the pose was refused if it was.
fn convert(i: &SoftcatchInput) -> (TickInput, Option<InputError>) {
    let r = &i.robot;
    let (ee_pose, pose_error) = match Pose::from_column_major("robot_state.O_T_EE", &r.O_T_EE) {
        Ok(p) => (p, None),
        // Not a rigid transform: NaN, so the core faults on the pose.
        Err(e) => (
            Pose::new(
                Vector3::repeat(f64::NAN),
                nalgebra::UnitQuaternion::identity(),
            ),
            Some(e),
        ),
    };
    let robot = RobotState {
        time: r.time,
        q: Vector7::from(r.q),
        dq: Vector7::from(r.dq),
        tau_j: Vector7::from(r.tau_J),
        ee_pose,
        jacobian: Matrix6x7::from_column_slice(&r.zero_jacobian),
        mass: Matrix7::from_column_slice(&r.mass),
        coriolis: Vector7::from(r.coriolis),
        gravity: Vector7::from(r.gravity),
    };
    let o = &i.object;
    let object = match o.kind {
        SOFTCATCH_OBJECT_RELEASED => ObjectObservation::released(o.position.into(), o.time).ok(),
        SOFTCATCH_OBJECT_TRACKED => Ballistic::new(o.position.into(), o.velocity.into(), GRAVITY)
            .ok()
            .map(|ballistic| ObjectObservation {
                ballistic,
                time: o.time,
            }),
        _ => None,
    };
    let tick = TickInput {
        robot,
        wrench: Wrench {
            force: i.wrench.force.into(),
            torque: i.wrench.torque.into(),
        },
        wrench_time: i.wrench.time,
        object,
    };
    (tick, pose_error)
}

/// The C input of a core tick input: for Rust drivers of the ABI and its tests. The object,
/// if any, goes as a tracker's sample (its ballistic state at its epoch).
pub fn c_input(t: &TickInput) -> SoftcatchInput {
    let r = &t.robot;
    let pose = r.ee_pose.to_column_major();
    let mut zero_jacobian = [0.0; 42];
    zero_jacobian.copy_from_slice(r.jacobian.as_slice());
    let mut mass = [0.0; 49];
    mass.copy_from_slice(r.mass.as_slice());
    let object = match &t.object {
        Some(o) => {
            let s = o.ballistic.state_at(0.0);
            SoftcatchObject {
                kind: SOFTCATCH_OBJECT_TRACKED,
                reserved: 0,
                position: s.position.into(),
                velocity: s.velocity.into(),
                time: o.time,
            }
        }
        None => SoftcatchObject {
            kind: SOFTCATCH_OBJECT_NONE,
            reserved: 0,
            position: [0.0; 3],
            velocity: [0.0; 3],
            time: 0.0,
        },
    };
    SoftcatchInput {
        version: SOFTCATCH_ABI_VERSION,
        reserved: 0,
        robot: SoftcatchRobotState {
            O_T_EE: pose,
            zero_jacobian,
            mass,
            coriolis: r.coriolis.into(),
            gravity: r.gravity.into(),
            tau_J: r.tau_j.into(),
            q: r.q.into(),
            dq: r.dq.into(),
            time: r.time,
        },
        wrench: SoftcatchWrench {
            force: t.wrench.force.into(),
            torque: t.wrench.torque.into(),
            time: t.wrench_time,
        },
        object,
    }
}

/// The C output of a core tick output, as [`softcatch_step`] writes it.
pub fn c_output(out: &TickOutput, version: u32) -> SoftcatchOutput {
    let log = &out.log;
    SoftcatchOutput {
        version,
        phase: log.phase as u32,
        planner_status: match log.planner_status {
            PlanStatus::Idle => 0,
            PlanStatus::Planned => 1,
            PlanStatus::Degraded => 2,
            PlanStatus::ObjectGone => 3,
            PlanStatus::InvalidInput(_) => 4,
        },
        planner_iterations: log.planner_iterations,
        flags: log.flags,
        reserved: 0,
        tau_d: out.torque.into(),
        desired_position: log.desired_position,
        desired_velocity: log.desired_velocity,
        stiffness: log.stiffness,
        contact_force: log.contact_force,
        catch_time: log.catch_time,
        catch_position: log.catch_position,
    }
}

/// One control tick: `input` in, `output` out. Returns [`SOFTCATCH_OK`] when the phase's
/// law ran, [`SOFTCATCH_FAULT`] when the catcher is in its safe hold (a bad or stale input,
/// latched; the output is the hold's and safe to command), [`SOFTCATCH_ERR_NULL`] or
/// [`SOFTCATCH_ERR_VERSION`] without touching anything. Real-time safe: no allocation, no
/// lock, no system call, bounded work; not re-entrant on one catcher.
///
/// # Safety
/// Each pointer is null or valid: `catcher` from `softcatch_catcher_new` and used by this
/// thread only, `input` readable, `output` writable.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn softcatch_step(
    catcher: *mut SoftcatchCatcher,
    input: *const SoftcatchInput,
    output: *mut SoftcatchOutput,
) -> i32 {
    if catcher.is_null() || input.is_null() || output.is_null() {
        return SOFTCATCH_ERR_NULL;
    }
    // SAFETY: checked non-null; valid and exclusive for this call (the contract).
    let (c, input, output) = unsafe { (&mut *catcher, &*input, &mut *output) };
    if input.version != SOFTCATCH_ABI_VERSION || output.version != SOFTCATCH_ABI_VERSION {
        return SOFTCATCH_ERR_VERSION;
    }
    let (mut tick, pose_error) = convert(input);
    match input.object.kind {
        SOFTCATCH_OBJECT_RELEASED => c.release = tick.object,
        SOFTCATCH_OBJECT_NONE if matches!(c.catcher.phase(), Phase::Idle | Phase::PreCatch) => {
            tick.object = c.release.and_then(|r| r.at(tick.robot.time));
        }
        _ => {}
    }
    let mut out = TickOutput::default();
    let status = c.catcher.step(&tick, &mut out);
    *output = c_output(&out, output.version);
    match status {
        Status::Nominal => SOFTCATCH_OK,
        Status::Fault(reason) => {
            if c.fault.is_none() {
                // The first reason is the one that latched; a refused pose is told as the
                // caller's field and why, not as the NaN it was replaced by.
                c.fault = Some(match (reason, pose_error) {
                    (FaultReason::Input(_), Some(e)) => FaultReason::Input(e),
                    _ => reason,
                });
            }
            SOFTCATCH_FAULT
        }
    }
}

/// Why the catcher is in its safe hold, into `buf` (`len` bytes, NUL-terminated, truncated);
/// an empty string when it is not. Returns [`SOFTCATCH_OK`] or [`SOFTCATCH_ERR_NULL`].
/// Real-time safe (formats into a fixed buffer).
///
/// # Safety
/// `catcher` is null or from `softcatch_catcher_new`; `buf` is null or valid for `len` bytes.
#[unsafe(no_mangle)]
pub unsafe extern "C" fn softcatch_fault_message(
    catcher: *const SoftcatchCatcher,
    buf: *mut c_char,
    len: usize,
) -> i32 {
    if catcher.is_null() || buf.is_null() {
        return SOFTCATCH_ERR_NULL;
    }
    // SAFETY: checked non-null; valid (the contract).
    let c = unsafe { &*catcher };
    let mut m = Message::new();
    if let Some(reason) = &c.fault {
        describe(reason, &mut m);
    }
    // SAFETY: `buf` is valid for `len` bytes (the contract).
    unsafe { write_message(buf, len, m.as_str()) };
    SOFTCATCH_OK
}

/// The size in bytes of the struct `kind` (`SOFTCATCH_STRUCT_*`) in this build, 0 for an
/// unknown kind: for bindings in other languages (ctypes, FFI mirrors) to check their layout
/// against the library's. Real-time safe.
#[unsafe(no_mangle)]
pub extern "C" fn softcatch_struct_size(kind: u32) -> usize {
    match kind {
        SOFTCATCH_STRUCT_CONFIG => size_of::<SoftcatchConfig>(),
        SOFTCATCH_STRUCT_INPUT => size_of::<SoftcatchInput>(),
        SOFTCATCH_STRUCT_OUTPUT => size_of::<SoftcatchOutput>(),
        _ => 0,
    }
}
