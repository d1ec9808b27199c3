//! Replay recordings: whole catches' tick inputs, recorded on the fixture, with each catch's
//! configuration and the post-catch model, as little-endian `f64` words. The host writes them
//! ([`write`], feature `std`); a target reads them without allocation ([`Recording`]), so the
//! same catch runs tick by tick on the host and on a microcontroller and their outputs can be
//! compared.
//!
//! Layout, in words after the 8-byte [`MAGIC`]: the number of catches; a model flag and, if
//! set, the model in the model file's own order (the KMP's kernel width, speed limit, table
//! length n, then its n inputs, n weight offsets of 6, n gains and n covariances of 36, rows
//! first; the HVS's displacement and stiffness maxima, component count m, then per component
//! its weight, mean (7) and covariance (49, rows first)); then per catch its method, its
//! contact configuration (plate mass, plate centre of mass, threshold, gravity), its planner
//! step (0: the default), its planner's work budget (0: the default), its announced release point (a flag and the point), its number of
//! ticks and [`TICK_WORDS`] words per tick. Integers are stored as `f64`, exact below 2⁵³.
//! Everything else of the configuration is the core's default on both sides.
#![no_std]
#![forbid(unsafe_code)]
#![deny(missing_docs)]

#[cfg(feature = "std")]
extern crate std;

use nalgebra::{Quaternion, SMatrix, SVector, UnitQuaternion, Vector3, Vector6};
use softcatch_core::Vector7;
use softcatch_core::catcher::{CatcherConfig, Method, ObjectObservation, TickInput};
use softcatch_core::contact::ContactConfig;
use softcatch_core::learn::kmp::Matrix6;
use softcatch_core::learn::{
    GMR_CAPACITY, GaussianComponent, Gmr, HumanVariableStiffness, KMP_CAPACITY, Kmp, KmpTables,
    LearnError,
};
use softcatch_core::predict::Ballistic;
use softcatch_core::types::{Matrix6x7, Matrix7, Pose, RobotState, Wrench};

/// The first bytes of every recording.
pub const MAGIC: [u8; 8] = *b"SCRPLAY2";
/// Words per tick: the robot state (time, q, dq, τ_J, pose, Jacobian, mass matrix, Coriolis,
/// gravity: 134), the wrench and its time (7), the object flag, position, velocity, gravity
/// and time (11).
pub const TICK_WORDS: usize = 152;
/// Catches one recording holds, at most (one per method).
pub const MAX_CATCHES: usize = 3;
/// Words of one GMM component over `[input; 6 outputs]`: weight, mean (7), covariance (7 × 7).
const COMPONENT_WORDS: usize = 1 + 7 + 49;

/// What is wrong with a recording.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum FormatError {
    /// It does not start with [`MAGIC`].
    Magic,
    /// It ends inside the named part.
    Truncated(&'static str),
    /// The named count or code is out of range.
    Invalid(&'static str),
    /// The model's tables were refused by the core.
    Model(LearnError),
}

impl core::fmt::Display for FormatError {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        match self {
            Self::Magic => write!(f, "replay recording: not a recording (bad magic)"),
            Self::Truncated(part) => write!(f, "replay recording: truncated in `{part}`"),
            Self::Invalid(part) => write!(f, "replay recording: `{part}` is out of range"),
            Self::Model(e) => write!(f, "replay recording: the model: {e}"),
        }
    }
}

/// The method's code in a recording.
pub fn method_code(method: Method) -> u32 {
    match method {
        Method::FpIc => 0,
        Method::VmIc => 1,
        Method::VmVic => 2,
    }
}

fn method_of(code: f64) -> Option<Method> {
    match code {
        0.0 => Some(Method::FpIc),
        1.0 => Some(Method::VmIc),
        2.0 => Some(Method::VmVic),
        _ => None,
    }
}

/// A cursor over little-endian words.
#[derive(Debug, Clone, Copy)]
struct Words<'a> {
    bytes: &'a [u8],
}

impl<'a> Words<'a> {
    fn len(&self) -> usize {
        self.bytes.len() / 8
    }

    fn take(&mut self, n: usize, part: &'static str) -> Result<Words<'a>, FormatError> {
        if self.len() < n {
            return Err(FormatError::Truncated(part));
        }
        let (head, tail) = self.bytes.split_at(8 * n);
        self.bytes = tail;
        Ok(Words { bytes: head })
    }

    fn array<const N: usize>(&mut self, part: &'static str) -> Result<[f64; N], FormatError> {
        let w = self.take(N, part)?;
        let mut out = [0.0; N];
        for (x, b) in out.iter_mut().zip(w.bytes.chunks_exact(8)) {
            let mut le = [0u8; 8];
            le.copy_from_slice(b);
            *x = f64::from_le_bytes(le);
        }
        Ok(out)
    }

    fn word(&mut self, part: &'static str) -> Result<f64, FormatError> {
        Ok(self.array::<1>(part)?[0])
    }

    fn count(&mut self, part: &'static str, max: usize) -> Result<usize, FormatError> {
        let w = self.word(part)?;
        if !(0.0..=max as f64).contains(&w) || (w as usize) as f64 != w {
            return Err(FormatError::Invalid(part));
        }
        Ok(w as usize)
    }
}

/// One tick's input as its [`TICK_WORDS`] words (matrices column-major, the quaternion as
/// `[x, y, z, w]`).
pub fn tick_words(input: &TickInput) -> [f64; TICK_WORDS] {
    let mut w = [0.0; TICK_WORDS];
    let mut k = 0;
    let mut put = |xs: &[f64]| {
        w[k..k + xs.len()].copy_from_slice(xs);
        k += xs.len();
    };
    let r = &input.robot;
    put(&[r.time]);
    put(r.q.as_slice());
    put(r.dq.as_slice());
    put(r.tau_j.as_slice());
    put(r.ee_pose.position.as_slice());
    put(r.ee_pose.orientation.coords.as_slice());
    put(r.jacobian.as_slice());
    put(r.mass.as_slice());
    put(r.coriolis.as_slice());
    put(r.gravity.as_slice());
    put(input.wrench.force.as_slice());
    put(input.wrench.torque.as_slice());
    put(&[input.wrench_time]);
    match &input.object {
        Some(o) => {
            let s = o.ballistic.state_at(0.0);
            put(&[1.0]);
            put(s.position.as_slice());
            put(s.velocity.as_slice());
            put(o.ballistic.gravity().as_slice());
            put(&[o.time]);
        }
        None => put(&[0.0; 11]),
    }
    w
}

/// The tick input of [`tick_words`]' words.
pub fn tick_from_words(w: &[f64; TICK_WORDS]) -> Result<TickInput, FormatError> {
    let mut k = 0;
    let mut take = |n: usize| {
        let s = &w[k..k + n];
        k += n;
        s
    };
    let time = take(1)[0];
    let q = Vector7::from_column_slice(take(7));
    let dq = Vector7::from_column_slice(take(7));
    let tau_j = Vector7::from_column_slice(take(7));
    let position = Vector3::from_column_slice(take(3));
    let c = take(4);
    let orientation = UnitQuaternion::new_unchecked(Quaternion::new(c[3], c[0], c[1], c[2]));
    let jacobian = Matrix6x7::from_column_slice(take(42));
    let mass = Matrix7::from_column_slice(take(49));
    let coriolis = Vector7::from_column_slice(take(7));
    let gravity = Vector7::from_column_slice(take(7));
    let force = Vector3::from_column_slice(take(3));
    let torque = Vector3::from_column_slice(take(3));
    let wrench_time = take(1)[0];
    let flag = take(1)[0];
    let p = Vector3::from_column_slice(take(3));
    let v = Vector3::from_column_slice(take(3));
    let g = Vector3::from_column_slice(take(3));
    let object_time = take(1)[0];
    let object = match flag {
        0.0 => None,
        1.0 => Some(ObjectObservation {
            ballistic: Ballistic::new(p, v, g).map_err(|_| FormatError::Invalid("tick.object"))?,
            time: object_time,
        }),
        _ => return Err(FormatError::Invalid("tick.object")),
    };
    Ok(TickInput {
        robot: RobotState {
            time,
            q,
            dq,
            tau_j,
            ee_pose: Pose {
                position,
                orientation,
            },
            jacobian,
            mass,
            coriolis,
            gravity,
        },
        wrench: Wrench { force, torque },
        wrench_time,
        object,
    })
}

/// One recorded catch: its configuration and its ticks.
#[derive(Debug, Clone, Copy)]
pub struct CatchView<'a> {
    /// The method.
    pub method: Method,
    /// The contact detector's configuration (the fixture's plate).
    pub contact: ContactConfig,
    /// The planner step, s, if not the default.
    pub planner_dt: Option<f64>,
    /// The planner's work budget ([`softcatch_core::plan::PlannerConfig::work_budget`]), if
    /// not the default.
    pub work_budget: Option<u32>,
    /// [`CatcherConfig::expected_release`].
    pub expected_release: Option<[f64; 3]>,
    ticks: Words<'a>,
    len: usize,
}

impl CatchView<'_> {
    /// The catcher's configuration: the core's defaults with this catch's method, contact,
    /// planner step and work budget.
    pub fn config(&self) -> CatcherConfig {
        let mut config = CatcherConfig {
            method: self.method,
            contact: self.contact,
            ..CatcherConfig::default()
        };
        if let Some(dt) = self.planner_dt {
            config.planner.dt = dt;
        }
        if let Some(b) = self.work_budget {
            config.planner.work_budget = b;
        }
        config.expected_release = self.expected_release;
        config
    }

    /// Ticks recorded.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `true` if no tick was recorded.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Tick `k`'s input; `None` past the end.
    pub fn tick(&self, k: usize) -> Option<Result<TickInput, FormatError>> {
        if k >= self.len {
            return None;
        }
        let mut w = Words {
            bytes: &self.ticks.bytes[8 * TICK_WORDS * k..],
        };
        Some(
            w.array::<TICK_WORDS>("tick")
                .and_then(|a| tick_from_words(&a)),
        )
    }
}

/// A parsed recording; borrows its bytes.
#[derive(Debug, Clone, Copy)]
pub struct Recording<'a> {
    model: Option<Words<'a>>,
    catches: [Option<CatchView<'a>>; MAX_CATCHES],
}

impl<'a> Recording<'a> {
    /// Checks the layout (magic, counts, lengths) and indexes the catches.
    pub fn parse(bytes: &'a [u8]) -> Result<Self, FormatError> {
        if bytes.len() < MAGIC.len() || bytes[..MAGIC.len()] != MAGIC {
            return Err(FormatError::Magic);
        }
        let mut w = Words {
            bytes: &bytes[MAGIC.len()..],
        };
        let catches = w.count("catches", MAX_CATCHES)?;
        let model = match w.count("model", 1)? {
            0 => None,
            _ => {
                let start = w;
                skip_model(&mut w)?;
                Some(Words {
                    bytes: &start.bytes[..start.bytes.len() - w.bytes.len()],
                })
            }
        };
        let mut out = Self {
            model,
            catches: [None; MAX_CATCHES],
        };
        for slot in out.catches.iter_mut().take(catches) {
            let method =
                method_of(w.word("catch.method")?).ok_or(FormatError::Invalid("catch.method"))?;
            let [
                plate_mass,
                cx,
                cy,
                cz,
                threshold,
                gx,
                gy,
                gz,
                dt,
                budget,
                primed,
                rx,
                ry,
                rz,
            ] = w.array::<14>("catch.config")?;
            // A whole number in u32's range, 0 for the default.
            let work_budget = match budget {
                0.0 => None,
                b if (1.0..=f64::from(u32::MAX)).contains(&b) && f64::from(b as u32) == b => {
                    Some(b as u32)
                }
                _ => return Err(FormatError::Invalid("catch.work_budget")),
            };
            let len = w.count("catch.ticks", usize::MAX >> 12)?;
            let ticks = w.take(len * TICK_WORDS, "catch.ticks")?;
            *slot = Some(CatchView {
                method,
                contact: ContactConfig {
                    plate_mass,
                    plate_com: Vector3::new(cx, cy, cz),
                    threshold,
                    gravity: Vector3::new(gx, gy, gz),
                },
                planner_dt: (dt != 0.0).then_some(dt),
                work_budget,
                expected_release: (primed != 0.0).then_some([rx, ry, rz]),
                ticks,
                len,
            });
        }
        if w.len() != 0 {
            return Err(FormatError::Invalid("trailing words"));
        }
        Ok(out)
    }

    /// The recorded catches, in order.
    pub fn catches(&self) -> impl Iterator<Item = &CatchView<'a>> {
        self.catches.iter().flatten()
    }

    /// The post-catch model (KMP and HVS), built by the core's constructors; `None` if the
    /// recording has none (FP-IC only).
    pub fn model(&self) -> Result<Option<(Kmp, HumanVariableStiffness)>, FormatError> {
        let Some(mut w) = self.model else {
            return Ok(None);
        };
        read_model(&mut w).map(Some)
    }
}

fn skip_model(w: &mut Words<'_>) -> Result<(), FormatError> {
    w.take(2, "kmp")?;
    let n = w.count("kmp.inputs", KMP_CAPACITY)?;
    w.take(n * (1 + 6 + 36 + 36), "kmp")?;
    w.take(2, "stiffness")?;
    let m = w.count("stiffness.components", GMR_CAPACITY)?;
    w.take(m * COMPONENT_WORDS, "stiffness.components")?;
    Ok(())
}

/// A GMM component from the model file's `weight`, `mean` (7) and `covariance` (7 × 7, rows):
/// the first dimension is the input.
fn component(w: &mut Words<'_>) -> Result<GaussianComponent<6>, FormatError> {
    let weight = w.word("component.weight")?;
    let mean = w.array::<7>("component.mean")?;
    let cov = w.array::<49>("component.covariance")?;
    Ok(GaussianComponent {
        weight,
        input_mean: mean[0],
        input_variance: cov[0],
        output_mean: SVector::from_fn(|i, _| mean[1 + i]),
        cross_covariance: SVector::from_fn(|i, _| cov[7 * (1 + i)]),
        output_covariance: SMatrix::from_fn(|i, j| cov[7 * (1 + i) + 1 + j]),
    })
}

fn read_model(w: &mut Words<'_>) -> Result<(Kmp, HumanVariableStiffness), FormatError> {
    let [kernel_width, velocity_limit] = w.array::<2>("kmp")?;
    let n = w.count("kmp.inputs", KMP_CAPACITY)?;
    let mut inputs = [0.0; KMP_CAPACITY];
    let mut offset = [Vector6::zeros(); KMP_CAPACITY];
    let mut gain = [Matrix6::zeros(); KMP_CAPACITY];
    let mut covariance = [Matrix6::zeros(); KMP_CAPACITY];
    for x in &mut inputs[..n] {
        *x = w.word("kmp.inputs")?;
    }
    for x in &mut offset[..n] {
        *x = Vector6::from(w.array::<6>("kmp.weight_offset")?);
    }
    for x in &mut gain[..n] {
        *x = Matrix6::from_row_slice(&w.array::<36>("kmp.weight_gain")?);
    }
    for x in &mut covariance[..n] {
        *x = Matrix6::from_row_slice(&w.array::<36>("kmp.covariance")?);
    }
    let kmp = Kmp::new(&KmpTables {
        kernel_width,
        inputs: &inputs[..n],
        weight_offset: &offset[..n],
        weight_gain: &gain[..n],
        covariance: &covariance[..n],
        velocity_limit,
    })
    .map_err(FormatError::Model)?;
    let [displacement_max, stiffness_max] = w.array::<2>("stiffness")?;
    let m = w.count("stiffness.components", GMR_CAPACITY)?;
    let unused = GaussianComponent {
        weight: 0.0,
        input_mean: 0.0,
        input_variance: 0.0,
        output_mean: SVector::zeros(),
        cross_covariance: SVector::zeros(),
        output_covariance: SMatrix::zeros(),
    };
    let mut comps = [unused; GMR_CAPACITY];
    for c in &mut comps[..m] {
        *c = component(w)?;
    }
    let gmr = Gmr::new(&comps[..m]).map_err(FormatError::Model)?;
    let hvs = HumanVariableStiffness::new(gmr, displacement_max, stiffness_max)
        .map_err(FormatError::Model)?;
    Ok((kmp, hvs))
}

/// One catch to record.
#[cfg(feature = "std")]
#[derive(Debug, Clone, Copy)]
pub struct Catch<'a> {
    /// The method.
    pub method: Method,
    /// The contact detector's configuration.
    pub contact: ContactConfig,
    /// The planner step, s, if not the default.
    pub planner_dt: Option<f64>,
    /// The planner's work budget, if not the default.
    pub work_budget: Option<u32>,
    /// [`CatcherConfig::expected_release`].
    pub expected_release: Option<[f64; 3]>,
    /// Every tick's input, in order.
    pub ticks: &'a [TickInput],
}

/// A recording of `catches`, with `model` (the model file) if given.
#[cfg(feature = "std")]
pub fn write(
    model: Option<&softcatch_model::ModelFile>,
    catches: &[Catch<'_>],
) -> std::vec::Vec<u8> {
    use std::vec::Vec;
    let mut out: Vec<u8> = MAGIC.to_vec();
    let mut put = |xs: &[f64]| out.extend(xs.iter().flat_map(|x| x.to_le_bytes()));
    put(&[catches.len() as f64, f64::from(u8::from(model.is_some()))]);
    if let Some(m) = model {
        let k = &m.kmp;
        put(&[k.kernel_width, k.velocity_limit, k.inputs.len() as f64]);
        put(&k.inputs);
        k.weight_offset.iter().for_each(|o| put(o));
        for table in [&k.weight_gain, &k.covariance] {
            table.iter().flatten().for_each(|row| put(row));
        }
        let s = &m.stiffness;
        put(&[
            s.displacement_max,
            s.stiffness_max,
            s.gmm.components.len() as f64,
        ]);
        for c in &s.gmm.components {
            put(&[c.weight]);
            put(&c.mean);
            c.covariance.iter().for_each(|row| put(row));
        }
    }
    for c in catches {
        let (p, g) = (&c.contact.plate_com, &c.contact.gravity);
        put(&[
            f64::from(method_code(c.method)),
            c.contact.plate_mass,
            p.x,
            p.y,
            p.z,
            c.contact.threshold,
            g.x,
            g.y,
            g.z,
            c.planner_dt.unwrap_or(0.0),
            c.work_budget.map_or(0.0, f64::from),
        ]);
        let r = c.expected_release;
        put(&[f64::from(u8::from(r.is_some()))]);
        put(&r.unwrap_or([0.0; 3]));
        put(&[c.ticks.len() as f64]);
        for t in c.ticks {
            put(&tick_words(t));
        }
    }
    out
}
