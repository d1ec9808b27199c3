//! Seeded, structure-aware fuzzing of the host's parsers and the checks of received messages:
//! the harness behind `tests/tests/parsers_fuzz.rs` (CI-sized) and the `fuzz-parsers` binary.
//!
//! Every target starts from valid inputs and applies one mutation per input, chosen at random:
//! at field level (delete or duplicate a key, change its type, set a number to NaN/∞/huge/
//! negative/zero, an empty or wrong-length array, a bad cell) or at byte level (truncate, flip
//! bytes, insert garbage). The properties, each broken one counted as a [`Violation`]:
//! - the parser never panics (`catch_unwind`);
//! - after a field-level mutation an `Err` names the field: its key, or for JSON type errors
//!   the line of the mutated value (serde_json names no key there; its "at line L column C" is
//!   the location of the bad value). Syntax errors after byte-level mutations name a line and
//!   column, which is the right answer there, and are not checked further;
//! - a mutation that is invalid whatever the rest (a NaN where a finite number is required, a
//!   type change of a number) gives `Err`; a value changed within range may give `Ok`;
//! - a target read through a file path reads from a fresh temporary directory, which holds only
//!   the inputs afterwards (nothing written to disk).
//!
//! Targets:
//! - `config`: the controller configuration TOML (`config::parse`, `parse_ball`, `parse_robot`
//!   on text; `load`, `load_ball`, `load_robot` on every 16th input through a file), from a file
//!   setting every key and the committed `fixtures/franka-sim/dry-run.toml`;
//! - `model`: `ModelFile::from_json` and `build` from `fixtures/models/post_catch.json`;
//! - `motive`: `read_motive`, `read_emg` and `merge` from a generated Motive export and EMG file;
//! - `rdt`: `RdtRecord::decode` (`Ok` exactly for 36 bytes, `Malformed` naming the length),
//!   `to_wrench` (finite, device fault flagged) and `SequenceTracker::accept`;
//! - `shm`: the checks a subscriber applies to received messages (`WrenchSample::is_usable`,
//!   `ObjectObservation::is_valid`, `ReleaseTrigger::is_valid`, the wire enums' `from_u32`,
//!   `Header::age_ns`/`lost_since`): the messages are plain `#[repr(C)]` data received by
//!   iceoryx2 without decoding, so their fields are set to arbitrary bit patterns and each check
//!   is compared with an oracle written from its documentation.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::Instant;

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use serde_json::Value;
use softcatch_core::catcher::CatcherConfig;
use softcatch_host::learn::model::ModelFile;
use softcatch_host::learn::motive::{AxisMap, MarkerNames, merge, read_emg, read_motive};
use softcatch_host::netft::{CountsPerUnit, RECORD_LEN, RdtRecord, SequenceTracker};
use softcatch_shm::{
    Header, ObjectObservation, ObservationSource, ReleaseSource, ReleaseTrigger, WrenchSample,
};

/// Examples kept per target and violation kind.
const EXAMPLES: usize = 3;

/// The targets, in report order.
pub const TARGETS: [&str; 5] = ["config", "model", "motive", "rdt", "shm"];

/// What to run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Config {
    /// Inputs per target, but see the divisors.
    pub inputs: usize,
    /// Divides `inputs` for the `model` target (its 168 kB file takes ~3 ms an input).
    pub model_divisor: usize,
    /// Divides `inputs` for the `motive` target (two files written and read per input).
    pub motive_divisor: usize,
    /// Master seed; target `k` uses `seed + k`.
    pub seed: u64,
    /// The targets to run (names from [`TARGETS`]).
    pub targets: Vec<&'static str>,
}

impl Default for Config {
    fn default() -> Self {
        Self {
            inputs: 2_000,
            model_divisor: 10,
            motive_divisor: 5,
            seed: 0x5eed_f022,
            targets: TARGETS.to_vec(),
        }
    }
}

/// A broken property.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Violation {
    /// The parser panicked.
    Panic,
    /// A field-level mutation gave an error that does not name the field.
    FieldNotNamed,
    /// An input invalid whatever the rest was accepted.
    Accepted,
    /// A check disagrees with its documented oracle.
    Oracle,
    /// The temporary directory holds something besides the inputs.
    WroteToDisk,
}

impl Violation {
    /// Every kind, in report order.
    pub const ALL: [Self; 5] = [
        Self::Panic,
        Self::FieldNotNamed,
        Self::Accepted,
        Self::Oracle,
        Self::WroteToDisk,
    ];

    /// The report's key.
    pub fn name(self) -> &'static str {
        match self {
            Self::Panic => "panic",
            Self::FieldNotNamed => "field_not_named",
            Self::Accepted => "accepted_invalid",
            Self::Oracle => "oracle",
            Self::WroteToDisk => "wrote_to_disk",
        }
    }
}

/// The counts of one target.
#[derive(Debug, Clone, Default)]
pub struct TargetReport {
    /// Inputs run.
    pub inputs: usize,
    /// Inputs accepted.
    pub ok: usize,
    /// Inputs refused.
    pub err: usize,
    /// `(ok, err)` by mutation kind.
    pub by_mutation: BTreeMap<&'static str, (usize, usize)>,
    /// Violations by kind (every kind listed).
    pub violations: BTreeMap<Violation, usize>,
    /// The first few violations of each kind, with the mutation and the input's seed.
    pub examples: Vec<String>,
    /// Wall time, s.
    pub seconds: f64,
}

impl TargetReport {
    fn new() -> Self {
        Self {
            violations: Violation::ALL.iter().map(|v| (*v, 0)).collect(),
            ..Self::default()
        }
    }

    fn violate(&mut self, v: Violation, what: impl FnOnce() -> String) {
        let n = self.violations.entry(v).or_default();
        *n += 1;
        if *n <= EXAMPLES {
            self.examples.push(format!("{}: {}", v.name(), what()));
        }
    }
}

/// The counts of a run.
#[derive(Debug, Clone, Default)]
pub struct Report {
    /// Per target, in [`TARGETS`] order.
    pub targets: BTreeMap<&'static str, TargetReport>,
}

impl Report {
    /// Violations over all targets and kinds.
    pub fn violation_count(&self) -> usize {
        self.targets
            .values()
            .flat_map(|t| t.violations.values())
            .sum()
    }
}

/// What a mutation promises about the parser's answer.
#[derive(Debug, Clone, Default)]
struct Expect {
    /// The mutation's kind (report key).
    kind: &'static str,
    /// An `Err` must contain one of these (the field's key, or `line L` of the mutated value).
    names: Vec<String>,
    /// The input is invalid whatever the rest: `Ok` is a violation.
    must_err: bool,
}

impl Expect {
    fn syntax(kind: &'static str) -> Self {
        Self {
            kind,
            ..Self::default()
        }
    }

    fn field(kind: &'static str, name: impl Into<String>, must_err: bool) -> Self {
        Self {
            kind,
            names: vec![name.into()],
            must_err,
        }
    }
}

/// Runs one input: the parser under `catch_unwind`, then the checks of `expect`.
fn check(
    report: &mut TargetReport,
    expect: &Expect,
    context: impl Fn() -> String,
    parse: impl FnOnce() -> Result<(), String>,
) {
    report.inputs += 1;
    let counts = report.by_mutation.entry(expect.kind).or_default();
    match catch_unwind(AssertUnwindSafe(parse)) {
        Err(_) => report.violate(Violation::Panic, || {
            format!("{}: {}", expect.kind, context())
        }),
        Ok(Ok(())) => {
            counts.0 += 1;
            report.ok += 1;
            if expect.must_err {
                report.violate(Violation::Accepted, || {
                    format!("{} {:?}: {}", expect.kind, expect.names, context())
                });
            }
        }
        Ok(Err(message)) => {
            counts.1 += 1;
            report.err += 1;
            if !expect.names.is_empty() && !expect.names.iter().any(|n| message.contains(n)) {
                report.violate(Violation::FieldNotNamed, || {
                    format!(
                        "{} {:?}: error `{message}` does not name it; {}",
                        expect.kind,
                        expect.names,
                        context()
                    )
                });
            }
        }
    }
}

/// Runs the fuzzer.
pub fn run(config: &Config) -> Report {
    let mut report = Report::default();
    for (k, name) in TARGETS.iter().enumerate() {
        if !config.targets.contains(name) {
            continue;
        }
        let seed = config.seed.wrapping_add(k as u64);
        let start = Instant::now();
        let mut t = TargetReport::new();
        match *name {
            "config" => fuzz_config(&mut t, seed, config.inputs),
            "model" => fuzz_model(&mut t, seed, config.inputs / config.model_divisor.max(1)),
            "motive" => fuzz_motive(&mut t, seed, config.inputs / config.motive_divisor.max(1)),
            "rdt" => fuzz_rdt(&mut t, seed, config.inputs),
            _ => fuzz_shm(&mut t, seed, config.inputs),
        }
        t.seconds = start.elapsed().as_secs_f64();
        report.targets.insert(name, t);
    }
    report
}

fn repo(path: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(path)
}

fn read_repo(path: &str) -> String {
    match std::fs::read_to_string(repo(path)) {
        Ok(s) => s,
        Err(e) => panic!("{path} is committed: {e}"),
    }
}

/// A fresh, empty temporary directory for one target.
fn temp_dir(target: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!(
        "softcatch-fuzz-{target}-{}-{:?}",
        std::process::id(),
        std::thread::current().id()
    ));
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = std::fs::create_dir_all(&dir) {
        panic!("cannot create {}: {e}", dir.display());
    }
    dir
}

/// Violates `WroteToDisk` if `dir` holds anything besides `inputs`.
fn check_dir(report: &mut TargetReport, dir: &Path, inputs: &[&str]) {
    let extra: Vec<String> = std::fs::read_dir(dir)
        .map(|it| {
            it.filter_map(Result::ok)
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| !inputs.contains(&n.as_str()))
                .collect()
        })
        .unwrap_or_default();
    if !extra.is_empty() {
        report.violate(Violation::WroteToDisk, || {
            format!("{} holds {extra:?}", dir.display())
        });
    }
}

/// A number that is never valid where a finite one is required, as TOML spells it.
fn toml_non_finite(rng: &mut impl Rng) -> &'static str {
    ["nan", "+nan", "-nan", "inf", "+inf", "-inf"][rng.random_range(0..6)]
}

/// A number that may or may not be in range.
fn odd_number(rng: &mut impl Rng) -> String {
    match rng.random_range(0..7) {
        0 => "0.0".into(),
        1 => "-0.0".into(),
        2 => format!("-{}", rng.random_range(0.001..1e3)),
        3 => format!("{:e}", 10f64.powf(rng.random_range(6.0..308.0))),
        4 => "5e-324".into(),
        5 => format!("{}", rng.random_range(-2.0..2.0)),
        _ => format!("{}", rng.random_range(0..100_000)),
    }
}

/// Flips, deletes or inserts a few bytes; the result is made UTF-8 again (lossily).
fn byte_noise(rng: &mut impl Rng, text: &[u8]) -> Vec<u8> {
    let mut b = text.to_vec();
    for _ in 0..rng.random_range(1..=4) {
        if b.is_empty() {
            break;
        }
        let i = rng.random_range(0..b.len());
        match rng.random_range(0..3) {
            0 => b[i] ^= 1 << rng.random_range(0..8),
            1 => {
                b.remove(i);
            }
            _ => b.insert(i, rng.random()),
        }
    }
    b
}

fn lossy(b: &[u8]) -> String {
    String::from_utf8_lossy(b).into_owned()
}

/// Cuts `text` at a random char boundary.
fn truncate(rng: &mut impl Rng, text: &str) -> String {
    let mut cut = rng.random_range(0..=text.len());
    while !text.is_char_boundary(cut) {
        cut -= 1;
    }
    text[..cut].to_owned()
}

/// The first line where `text` differs from `base` (1-based), for reports.
fn first_difference(base: &str, text: &str) -> String {
    let mut b = base.lines();
    for (i, l) in text.lines().enumerate() {
        if b.next() != Some(l) {
            return format!("line {}: `{l}`", i + 1);
        }
    }
    "a truncated last line".into()
}

// ---- config -----------------------------------------------------------------------------

/// A configuration setting every key of every section (the documented defaults or values near
/// them), so that each key can be mutated.
const FULL_CONFIG: &str = r#"# every key of the controller configuration
[catcher]
pre_catch_stiffness = 750.0
rotational_stiffness = 110.0
fault_stiffness = 250.0
wrench_max_age = 0.005
max_tick_gap = 0.02
object_max_age = 0.02
joint_speed_fraction = 0.75
joint_acceleration_fraction = 0.75
lateral_speed = 1.0
lateral_acceleration = 10.0
angular_speed = 2.0
angular_acceleration = 20.0
follow_null_space = true
hold_speed = 0.02
hold_time = 0.2
kmp_lateral = false
max_downward_acceleration = 6.87
rate_recovery = 10.0
impact_duration = 0.01
object_mass = 0.5
restitution = 0.2

[planner]
dt = 0.004
vertical_alpha = 1.0
vertical_beta = 1.0
vertical_gamma = 1.0
velocity_max = 1.7
acceleration_max = 13.0
angular_velocity_max = 2.5
angular_acceleration_max = 25.0
workspace_min = [0.2, -0.6, 0.1]
workspace_max = [0.8, 0.6, 1.2]
floor_height = 0.0
object_radius = 0.0475

[controller]
damping = "double-diagonalisation"
damping_ratio = 0.707

[contact]
threshold = 3.0
plate_mass = 0.35
plate_com = [0.0, 0.0, 0.01]

[robot]
start_q = [1.094, 0.973, -1.108, -1.696, -2.176, 1.119, 2.101]
start_speed = 0.2
start_tolerance = 0.01
ee_translation = [0.0, 0.0, 0.038]
ee_rpy = [0.0, 0.0, 0.0]
load_mass = 0.47
load_com = [0.0, 0.0, 0.029]
load_inertia = [0.001, 0.0, 0.0, 0.0, 0.001, 0.0, 0.0, 0.0, 0.001]
set_load = true
fault_timeout = 5.0
cutoff_frequency = 1000.0

[robot.collision]
lower_torque = [20.0, 20.0, 18.0, 18.0, 16.0, 14.0, 12.0]
upper_torque = [200.0, 200.0, 200.0, 200.0, 80.0, 80.0, 80.0]
lower_force = [20.0, 20.0, 20.0, 25.0, 25.0, 25.0]
upper_force = [500.0, 500.0, 500.0, 100.0, 100.0, 100.0]

[ball]
preset = "soft"
mass = 0.5
radius = 0.0475
restitution = 0.2
contact_stiffness = 3.9e4
"#;

/// Every parser of the configuration file on `text`; the first error's message.
fn parse_config(text: &str) -> Result<(), String> {
    use softcatch_host::config;
    let base = CatcherConfig::default();
    config::parse(text, "fuzz.toml", base).map_err(|e| e.to_string())?;
    config::parse_ball(text, "fuzz.toml").map_err(|e| e.to_string())?;
    config::parse_robot(text, "fuzz.toml").map_err(|e| e.to_string())?;
    Ok(())
}

/// The same through files in `dir`.
fn load_config(dir: &Path, text: &str) -> Result<(), String> {
    use softcatch_host::config;
    let path = dir.join("input.toml");
    std::fs::write(&path, text).map_err(|e| format!("fuzz harness: {e}"))?;
    config::load(&path, CatcherConfig::default()).map_err(|e| e.to_string())?;
    config::load_ball(&path).map_err(|e| e.to_string())?;
    config::load_robot(&path).map_err(|e| e.to_string())?;
    Ok(())
}

/// `key = value` lines as (line index, key, value).
fn key_lines(text: &str) -> Vec<(usize, String, String)> {
    text.lines()
        .enumerate()
        .filter_map(|(i, l)| {
            let (k, v) = l.split_once('=')?;
            (!l.trim_start().starts_with('#')).then(|| (i, k.trim().to_owned(), v.trim().into()))
        })
        .collect()
}

fn replace_line(text: &str, index: usize, new: Option<&str>) -> String {
    let mut out = String::with_capacity(text.len() + 32);
    for (i, l) in text.lines().enumerate() {
        if i == index {
            if let Some(n) = new {
                out.push_str(n);
                out.push('\n');
            }
        } else {
            out.push_str(l);
            out.push('\n');
        }
    }
    out
}

/// One mutation of a configuration text.
fn mutate_config(rng: &mut StdRng, base: &str) -> (String, Expect) {
    let keys = key_lines(base);
    let (line, key, value) = keys[rng.random_range(0..keys.len())].clone();
    let is_number = value.parse::<f64>().is_ok();
    let is_array = value.starts_with('[');
    let elements = value.matches(',').count() + 1;
    match rng.random_range(0..12) {
        0 => (replace_line(base, line, None), Expect::syntax("delete_key")),
        1 => {
            // Both copies in the same section: the copy right after the original.
            let mut out = String::new();
            for (i, l) in base.lines().enumerate() {
                out.push_str(l);
                out.push('\n');
                if i == line {
                    let _ = writeln!(out, "{key} = {value}");
                }
            }
            (out, Expect::field("duplicate_key", key, true))
        }
        2 => {
            let candidates = [
                "\"fuzz\"",
                "true",
                "{ a = 1 }",
                "1979-05-27",
                "[\"x\"]",
                "12",
            ];
            let new = candidates[rng.random_range(0..candidates.len())];
            // The TOML type of a value, as far as the schema tells them apart (an integer
            // where a float is expected is accepted).
            let type_of = |v: &str| match v.as_bytes().first() {
                Some(b'"') => "string",
                Some(b'[') => "array",
                Some(b'{') => "table",
                _ if v == "true" || v == "false" => "bool",
                _ if v.contains('-') && !v.starts_with('-') => "datetime",
                _ => "number",
            };
            let wrong_type = type_of(new) != type_of(&value);
            let kind = if wrong_type {
                "change_type"
            } else {
                "change_value"
            };
            (
                replace_line(base, line, Some(&format!("{key} = {new}"))),
                Expect::field(kind, key, wrong_type),
            )
        }
        3 if is_number => (
            replace_line(
                base,
                line,
                Some(&format!("{key} = {}", toml_non_finite(rng))),
            ),
            Expect::field("non_finite", key, true),
        ),
        4 if is_number => (
            replace_line(base, line, Some(&format!("{key} = {}", odd_number(rng)))),
            Expect::field("odd_number", key, false),
        ),
        5 if is_array => {
            let n = rng.random_range(0..elements + 3);
            let items: Vec<String> = (0..n).map(|_| odd_number(rng)).collect();
            let wrong_len = n != elements;
            (
                replace_line(base, line, Some(&format!("{key} = [{}]", items.join(", ")))),
                Expect::field(
                    if wrong_len {
                        "array_length"
                    } else {
                        "array_values"
                    },
                    key,
                    wrong_len,
                ),
            )
        }
        6 if is_array => {
            let mut items: Vec<String> = value
                .trim_matches(|c| c == '[' || c == ']')
                .split(',')
                .map(|s| s.trim().to_owned())
                .collect();
            let k = rng.random_range(0..items.len());
            items[k] = toml_non_finite(rng).into();
            (
                replace_line(base, line, Some(&format!("{key} = [{}]", items.join(", ")))),
                Expect::field("array_non_finite", key, true),
            )
        }
        7 => {
            let unknown = format!("{key}_typo");
            (
                replace_line(base, line, Some(&format!("{unknown} = {value}"))),
                Expect::field("unknown_key", unknown, true),
            )
        }
        8 => (truncate(rng, base), Expect::syntax("truncate")),
        9 => (
            lossy(&byte_noise(rng, base.as_bytes())),
            Expect::syntax("bytes"),
        ),
        10 => {
            let garbage = [
                "= =",
                "[[",
                "key",
                "\"unterminated",
                "[section",
                "x = 1 2",
                "\u{0}",
            ][rng.random_range(0..7)];
            (
                replace_line(
                    base,
                    line,
                    Some(&format!(
                        "{}\n{garbage}",
                        base.lines().nth(line).unwrap_or("")
                    )),
                ),
                Expect::syntax("garbage_line"),
            )
        }
        _ => {
            // Rename a section header.
            let headers: Vec<(usize, &str)> = base
                .lines()
                .enumerate()
                .filter(|(_, l)| l.starts_with('['))
                .collect();
            if headers.is_empty() {
                return (base.to_owned(), Expect::syntax("unchanged"));
            }
            let (i, h) = headers[rng.random_range(0..headers.len())];
            let name = h.trim_matches(|c| c == '[' || c == ']');
            let last = name.rsplit('.').next().unwrap_or(name);
            let renamed = format!("{last}x");
            let header = format!("[{}]", name.replacen(last, &renamed, 1));
            (
                replace_line(base, i, Some(&header)),
                Expect::field("unknown_section", renamed, true),
            )
        }
    }
}

fn fuzz_config(report: &mut TargetReport, seed: u64, inputs: usize) {
    let bases = [
        FULL_CONFIG.to_owned(),
        read_repo("fixtures/franka-sim/dry-run.toml"),
    ];
    for base in &bases {
        if let Err(e) = parse_config(base) {
            panic!("the valid configuration is accepted: {e}\n{base}");
        }
    }
    let dir = temp_dir("config");
    let mut rng = StdRng::seed_from_u64(seed);
    for n in 0..inputs {
        let input_seed: u64 = rng.random();
        let r = &mut StdRng::seed_from_u64(input_seed);
        let base = &bases[usize::from(r.random_bool(0.2))];
        let (text, expect) = mutate_config(r, base);
        let context = || {
            format!(
                "input seed {input_seed:#x}: {}",
                first_difference(base, &text)
            )
        };
        if n % 16 == 0 {
            check(report, &expect, context, || load_config(&dir, &text));
        } else {
            check(report, &expect, context, || parse_config(&text));
        }
    }
    check_dir(report, &dir, &["input.toml"]);
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- model ------------------------------------------------------------------------------

/// A step of a path into a JSON value.
#[derive(Debug, Clone)]
enum Step {
    Key(String),
    Index(usize),
}

/// A random path from the root to some node (stopping at random depth).
fn random_path(rng: &mut impl Rng, root: &Value) -> Vec<Step> {
    let mut path = Vec::new();
    let mut v = root;
    loop {
        let next = match v {
            Value::Object(m) if !m.is_empty() => m
                .iter()
                .nth(rng.random_range(0..m.len()))
                .map(|(k, child)| (Step::Key(k.clone()), child)),
            Value::Array(a) if !a.is_empty() => {
                let i = rng.random_range(0..a.len());
                Some((Step::Index(i), &a[i]))
            }
            _ => None,
        };
        match next {
            Some((s, child)) if path.is_empty() || rng.random_bool(0.85) => {
                path.push(s);
                v = child;
            }
            _ => return path,
        }
    }
}

fn node_mut<'a>(root: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut v = root;
    for s in path {
        v = match s {
            Step::Key(k) => v.get_mut(k.as_str())?,
            Step::Index(i) => v.get_mut(*i)?,
        };
    }
    Some(v)
}

/// The last object key on the path: what a field-level error must name.
fn last_key(path: &[Step]) -> Option<&str> {
    path.iter().rev().find_map(|s| match s {
        Step::Key(k) => Some(k.as_str()),
        Step::Index(_) => None,
    })
}

/// The 1-based line of the first occurrence of `needle` in `text`.
fn line_of(text: &str, needle: &str) -> Option<usize> {
    text.lines().position(|l| l.contains(needle)).map(|i| i + 1)
}

/// One mutation of the model file; returns its text and what is expected.
fn mutate_model(rng: &mut StdRng, base: &Value, base_text: &str) -> (String, Expect) {
    let mut v = base.clone();
    let path = random_path(rng, &v);
    let key = last_key(&path).unwrap_or("").to_owned();
    let Some(node) = node_mut(&mut v, &path) else {
        return (base_text.to_owned(), Expect::syntax("unchanged"));
    };
    let is_number = node.is_number();
    let pretty = |v: &Value| serde_json::to_string_pretty(v).unwrap_or_default();
    match rng.random_range(0..10) {
        // Delete the node's key from its parent (or an element from its array).
        0 => {
            let (parent_path, last) = path.split_at(path.len().saturating_sub(1));
            if let (Some(parent), Some(last)) = (node_mut(&mut v, parent_path), last.first()) {
                match (parent, last) {
                    (Value::Object(m), Step::Key(k)) => {
                        m.remove(k);
                    }
                    (Value::Array(a), Step::Index(i)) => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
            let kind = match last.first() {
                Some(Step::Key(_)) => "delete_key",
                _ => "delete_element",
            };
            // A missing key is named by serde ("missing field `x`"); a shorter list by the
            // length check, which names the list.
            let name = match (last.first(), parent_key(&path)) {
                (Some(Step::Key(k)), _) => k.clone(),
                (_, Some(k)) => k,
                _ => String::new(),
            };
            let expect = if name.is_empty() || informational(&path) {
                Expect::syntax(kind)
            } else {
                Expect::field(kind, name, false)
            };
            (pretty(&v), expect)
        }
        // Change its type: a unique string, so that the line of a type error can be found.
        1 | 2 => {
            let marker = format!("fuzz-{:016x}", rng.random::<u64>());
            *node = match rng.random_range(0..3) {
                0 => Value::String(marker.clone()),
                1 => serde_json::json!([marker.clone()]),
                _ => serde_json::json!({ "fuzz": marker.clone() }),
            };
            let text = pretty(&v);
            let mut names = vec![key.clone()];
            if let Some(l) = line_of(&text, &marker) {
                // The marker's line, or the lines where the array or object holding it opens
                // and closes (an object's missing keys are reported at its end).
                for line in [l - 1, l, l + 1] {
                    names.push(format!("line {line} "));
                }
            }
            let expect = Expect {
                kind: "change_type",
                names: if key.is_empty() { Vec::new() } else { names },
                must_err: is_number,
            };
            (text, expect)
        }
        // A number out of range, huge, negative, zero or subnormal.
        3 | 4 if is_number => {
            let x: f64 = match rng.random_range(0..6) {
                0 => 0.0,
                1 => -node.as_f64().unwrap_or(1.0),
                2 => 10f64.powf(rng.random_range(6.0..308.0)),
                3 => -10f64.powf(rng.random_range(6.0..308.0)),
                4 => 5e-324,
                _ => node.as_f64().unwrap_or(0.0) * rng.random_range(0.5..2.0),
            };
            *node = serde_json::Number::from_f64(x)
                .map(Value::Number)
                .unwrap_or(Value::Null);
            let expect = if informational(&path) {
                Expect::syntax("odd_number")
            } else {
                Expect::field("odd_number", key.clone(), false)
            };
            (pretty(&v), expect)
        }
        // A number JSON cannot hold (1e400) or a NaN literal: syntax errors with a line.
        5 if is_number => {
            let marker = format!("fuzz-{:016x}", rng.random::<u64>());
            *node = Value::String(marker.clone());
            let bad = ["1e400", "-1e400", "NaN", "Infinity", "-"][rng.random_range(0..5)];
            let text = pretty(&v).replace(&format!("\"{marker}\""), bad);
            (text, Expect::field("non_finite", "line", true))
        }
        // Arrays: empty, one element more or less.
        6 | 7 if node.is_array() => {
            if let Value::Array(a) = node {
                match rng.random_range(0..3) {
                    0 => a.clear(),
                    1 => {
                        a.pop();
                    }
                    _ => {
                        let extra = a.last().cloned().unwrap_or(Value::Null);
                        a.push(extra);
                    }
                }
            }
            let expect = if informational(&path) {
                Expect::syntax("array_length")
            } else {
                Expect::field("array_length", key.clone(), false)
            };
            (pretty(&v), expect)
        }
        8 => (truncate(rng, base_text), Expect::syntax("truncate")),
        _ => (
            lossy(&byte_noise(rng, base_text.as_bytes())),
            Expect::syntax("bytes"),
        ),
    }
}

/// The key of the list or object holding the path's last node.
fn parent_key(path: &[Step]) -> Option<String> {
    last_key(&path[..path.len().saturating_sub(1)]).map(str::to_owned)
}

/// Paths under parts of the file that are informational (provenance, labels, the learning
/// settings, EM statistics): any value of the right type is accepted there.
fn informational(path: &[Step]) -> bool {
    let keys: Vec<&str> = path
        .iter()
        .filter_map(|s| match s {
            Step::Key(k) => Some(k.as_str()),
            Step::Index(_) => None,
        })
        .collect();
    matches!(keys.first(), Some(&"provenance") | Some(&"settings"))
        || keys
            .iter()
            .any(|k| matches!(*k, "input" | "outputs" | "iterations" | "log_likelihood"))
}

fn parse_model(text: &str) -> Result<(), String> {
    let file = ModelFile::from_json(text).map_err(|e| e.to_string())?;
    file.build().map_err(|e| e.to_string())?;
    Ok(())
}

fn fuzz_model(report: &mut TargetReport, seed: u64, inputs: usize) {
    let base_text = read_repo("fixtures/models/post_catch.json");
    let base: Value = match serde_json::from_str(&base_text) {
        Ok(v) => v,
        Err(e) => panic!("the shipped model is JSON: {e}"),
    };
    if let Err(e) = parse_model(&base_text) {
        panic!("the shipped model loads: {e}");
    }
    let mut rng = StdRng::seed_from_u64(seed);
    for _ in 0..inputs {
        let input_seed: u64 = rng.random();
        let r = &mut StdRng::seed_from_u64(input_seed);
        let (text, expect) = mutate_model(r, &base, &base_text);
        let context = || format!("input seed {input_seed:#x}");
        check(report, &expect, context, || parse_model(&text));
    }
}

// ---- motive -----------------------------------------------------------------------------

const MARKERS: [&str; 6] = [
    "Subject:RShoulder",
    "Subject:RElbow",
    "Subject:RHand",
    "Subject:LShoulder",
    "Subject:LElbow",
    "Subject:LHand",
];
const MAP: &str = "right_shoulder=Subject:RShoulder,right_elbow=Subject:RElbow,\
                   right_hand=Subject:RHand,left_shoulder=Subject:LShoulder,\
                   left_elbow=Subject:LElbow,left_hand=Subject:LHand";
/// Rows of the Motive export before the data.
const MOTIVE_HEADER_ROWS: usize = 7;
const FRAMES: usize = 40;

/// A valid Motive export (millimetres, y up, a rigid body first) and its EMG file.
fn motive_texts(rng: &mut impl Rng) -> (String, String) {
    let mut s = String::from(
        "Format Version,1.23,Take Name,fuzz,Capture Frame Rate,250.000000,Export Frame Rate,\
         250.000000,Rotation Type,Quaternion,Length Units,Millimeters,Coordinate Space,Global\n\n",
    );
    let mut rows = [
        String::from(",,Rigid Body,Rigid Body,Rigid Body"),
        String::from(",,Box,Box,Box"),
        String::from(",,1,1,1"),
        String::from(",,Position,Position,Position"),
        String::from("Frame,Time (Seconds),X,Y,Z"),
    ];
    for name in MARKERS {
        for axis in ["X", "Y", "Z"] {
            for (row, cell) in rows.iter_mut().zip(["Marker", name, "7", "Position", axis]) {
                let _ = write!(row, ",{cell}");
            }
        }
    }
    for r in rows {
        let _ = writeln!(s, "{r}");
    }
    let mut emg = String::from("time,right_biceps,left_biceps\n");
    for i in 0..FRAMES {
        let t = i as f64 * 0.004;
        let _ = write!(s, "{i},{t:.6},1.0,2.0,3.0");
        for _ in 0..18 {
            let _ = write!(s, ",{:.4}", rng.random_range(-800.0..800.0));
        }
        s.push('\n');
        let _ = writeln!(
            emg,
            "{t:.6},{:.4},{:.4}",
            rng.random_range(0.0..1.0),
            rng.random_range(0.0..1.0)
        );
    }
    (s, emg)
}

/// Replaces cell `col` of line `row`; `None` when the line has no such cell.
fn set_cell(text: &str, row: usize, col: usize, value: &str) -> Option<String> {
    let mut out = String::with_capacity(text.len() + 16);
    let mut found = false;
    for (i, l) in text.lines().enumerate() {
        if i == row {
            let mut cells: Vec<&str> = l.split(',').collect();
            if let Some(c) = cells.get_mut(col) {
                *c = value;
                found = true;
            }
            out.push_str(&cells.join(","));
        } else {
            out.push_str(l);
        }
        out.push('\n');
    }
    found.then_some(out)
}

fn bad_cell(rng: &mut impl Rng) -> (&'static str, bool) {
    // (value, never valid)
    [
        ("nan", true),
        ("NaN", true),
        ("inf", true),
        ("-inf", true),
        ("abc", true),
        ("1.0.0", true),
        ("1e999", true),
        ("", false),
        ("0", false),
        ("-1e300", false),
    ][rng.random_range(0..10)]
}

/// One mutation of the Motive export or the EMG file; `(markers, emg, expect)`.
fn mutate_motive(rng: &mut StdRng, markers: &str, emg: &str) -> (String, String, Expect) {
    let data_row = MOTIVE_HEADER_ROWS + rng.random_range(0..FRAMES);
    match rng.random_range(0..9) {
        // A marker cell.
        0 | 1 => {
            let m = rng.random_range(0..6);
            let a = rng.random_range(0..3);
            let col = 5 + 3 * m + a;
            let (value, invalid) = bad_cell(rng);
            let text = set_cell(markers, data_row, col, value).unwrap_or_else(|| markers.into());
            // A blank cell is an occlusion: named by the marker if it cannot be filled.
            (
                text,
                emg.into(),
                Expect::field("marker_cell", MARKERS[m], invalid),
            )
        }
        // The time cell.
        2 => {
            let (value, invalid) = bad_cell(rng);
            let text = set_cell(markers, data_row, 1, value).unwrap_or_else(|| markers.into());
            let must = invalid || value.is_empty();
            (
                text,
                emg.into(),
                Expect::field("time_cell", "Time (Seconds)", must),
            )
        }
        // An EMG cell.
        3 => {
            let row = 1 + rng.random_range(0..FRAMES);
            let col = rng.random_range(0..3);
            let (value, invalid) = bad_cell(rng);
            let text = set_cell(emg, row, col, value).unwrap_or_else(|| emg.into());
            let must = invalid || value.is_empty();
            // The EMG reader names the line (its columns are positional).
            (
                markers.into(),
                text,
                Expect::field("emg_cell", format!(":{}:", row + 1), must),
            )
        }
        // A header cell: a marker's name, kind or axis; the unit; the axis row.
        4 => {
            let (row, col) = match rng.random_range(0..4) {
                0 => (3, 5 + rng.random_range(0..18)),
                1 => (5, 5 + rng.random_range(0..18)),
                2 => (6, 5 + rng.random_range(0..18)),
                _ => (0, 11),
            };
            let value = ["Inches", "", "Rotation", "W", "Subject:Other"][rng.random_range(0..5)];
            let text = set_cell(markers, row, col, value).unwrap_or_else(|| markers.into());
            (text, emg.into(), Expect::syntax("header_cell"))
        }
        // Delete or duplicate a whole row.
        5 => {
            let lines: Vec<&str> = markers.lines().collect();
            let i = rng.random_range(0..lines.len());
            let dup = rng.random_bool(0.5);
            let mut out = String::new();
            for (k, l) in lines.iter().enumerate() {
                if k != i || dup {
                    out.push_str(l);
                    out.push('\n');
                }
                if k == i && dup {
                    out.push_str(l);
                    out.push('\n');
                }
            }
            (out, emg.into(), Expect::syntax("row"))
        }
        // A data row with cells missing (wrong length).
        6 => {
            let lines: Vec<&str> = markers.lines().collect();
            let mut out = String::new();
            for (k, l) in lines.iter().enumerate() {
                if k == data_row {
                    let cells: Vec<&str> = l.split(',').collect();
                    let keep = rng.random_range(0..cells.len());
                    out.push_str(&cells[..keep].join(","));
                } else {
                    out.push_str(l);
                }
                out.push('\n');
            }
            (out, emg.into(), Expect::syntax("short_row"))
        }
        7 => (
            truncate(rng, markers),
            emg.into(),
            Expect::syntax("truncate"),
        ),
        _ => {
            if rng.random_bool(0.5) {
                let b = byte_noise(rng, markers.as_bytes());
                (lossy(&b), emg.into(), Expect::syntax("bytes"))
            } else {
                let b = byte_noise(rng, emg.as_bytes());
                (markers.into(), lossy(&b), Expect::syntax("bytes"))
            }
        }
    }
}

fn import_motive(dir: &Path, markers: &str, emg: &str) -> Result<(), String> {
    let names = MarkerNames::parse(MAP)?;
    let axes = AxisMap::parse("x=z,y=x,z=y")?;
    let (mp, ep) = (dir.join("markers.csv"), dir.join("emg.csv"));
    std::fs::write(&mp, markers).map_err(|e| format!("fuzz harness: {e}"))?;
    std::fs::write(&ep, emg).map_err(|e| format!("fuzz harness: {e}"))?;
    let frames = read_motive(&mp, &names, &axes, 3).map_err(|e| e.to_string())?;
    let emg = read_emg(&ep).map_err(|e| e.to_string())?;
    let rec = merge(&mp, &frames, &emg).map_err(|e| e.to_string())?;
    // What is accepted must be usable: finite times and positions.
    let finite = rec.samples.iter().all(|s| {
        s.time.is_finite()
            && [s.right, s.left].iter().all(|a| {
                [a.shoulder, a.elbow, a.hand]
                    .iter()
                    .all(|p| p.iter().all(|x| x.is_finite()))
            })
    });
    if !finite {
        return Err(UNUSABLE.to_owned());
    }
    Ok(())
}

/// What [`import_motive`] answers for an accepted recording with a non-finite time or
/// position (a violation of its own, not a parser error).
const UNUSABLE: &str = "accepted a non-finite time or position";

fn fuzz_motive(report: &mut TargetReport, seed: u64, inputs: usize) {
    let dir = temp_dir("motive");
    let mut rng = StdRng::seed_from_u64(seed);
    let (markers, emg) = motive_texts(&mut rng);
    if let Err(e) = import_motive(&dir, &markers, &emg) {
        panic!("the generated Motive export imports: {e}");
    }
    for _ in 0..inputs {
        let input_seed: u64 = rng.random();
        let r = &mut StdRng::seed_from_u64(input_seed);
        let (m, e, expect) = mutate_motive(r, &markers, &emg);
        let context = || format!("input seed {input_seed:#x}");
        let mut unusable = false;
        check(report, &expect, context, || {
            let r = import_motive(&dir, &m, &e);
            unusable = matches!(&r, Err(s) if s == UNUSABLE);
            r
        });
        if unusable {
            report.violate(Violation::Oracle, || {
                format!(
                    "{}: a non-finite time or position was accepted (input seed \
                     {input_seed:#x})",
                    expect.kind
                )
            });
        }
    }
    check_dir(report, &dir, &["markers.csv", "emg.csv"]);
    let _ = std::fs::remove_dir_all(&dir);
}

// ---- rdt --------------------------------------------------------------------------------

fn fuzz_rdt(report: &mut TargetReport, seed: u64, inputs: usize) {
    let mut rng = StdRng::seed_from_u64(seed);
    let mut tracker = SequenceTracker::default();
    for _ in 0..inputs {
        let input_seed: u64 = rng.random();
        let r = &mut StdRng::seed_from_u64(input_seed);
        let record = RdtRecord {
            rdt_sequence: r.random(),
            ft_sequence: r.random(),
            status: if r.random_bool(0.8) { 0 } else { r.random() },
            counts: std::array::from_fn(|_| r.random()),
        };
        let mut bytes = record.encode().to_vec();
        let kind = match r.random_range(0..5) {
            0 => "valid",
            1 => {
                bytes.truncate(r.random_range(0..RECORD_LEN));
                "truncate"
            }
            2 => {
                for _ in 0..r.random_range(1..64) {
                    bytes.push(r.random());
                }
                "extend"
            }
            3 => {
                bytes = byte_noise(r, &bytes);
                "bytes"
            }
            _ => {
                bytes = (0..r.random_range(0..80)).map(|_| r.random()).collect();
                "random"
            }
        };
        let counts = CountsPerUnit {
            counts_per_force: 10f64.powf(r.random_range(-3.0..9.0)),
            counts_per_torque: 10f64.powf(r.random_range(-3.0..9.0)),
        };
        let expect = Expect::syntax(kind);
        let mut oracle: Option<String> = None;
        check(
            report,
            &expect,
            || format!("input seed {input_seed:#x}, {bytes:02x?}"),
            || {
                let decoded = RdtRecord::decode(&bytes);
                match (&decoded, bytes.len() == RECORD_LEN) {
                    (Ok(rec), true) => {
                        if rec.encode()[..] != bytes[..] {
                            oracle = Some("decode ∘ encode is not the identity".into());
                        }
                        let w = rec.to_wrench(&counts, Header::new(1, 1));
                        let faulted = w.status & WrenchSample::STATUS_DEVICE_FAULT != 0;
                        if !w.force.iter().chain(&w.torque).all(|x| x.is_finite())
                            || faulted != (rec.status != 0)
                            || w.device_status != rec.status
                        {
                            oracle = Some(format!("to_wrench: {w:?}"));
                        }
                        let _ = tracker.accept(rec.rdt_sequence);
                    }
                    (Err(m), false) if m.len == bytes.len() => {}
                    _ => oracle = Some(format!("decode of {} bytes: {decoded:?}", bytes.len())),
                }
                decoded.map(|_| ()).map_err(|m| format!("{m:?}"))
            },
        );
        if let Some(o) = oracle {
            report.violate(Violation::Oracle, || {
                format!("{kind}: {o} (input seed {input_seed:#x})")
            });
        }
    }
}

// ---- shm --------------------------------------------------------------------------------

/// An arbitrary f64 bit pattern, biased to the special values.
fn any_f64(rng: &mut impl Rng) -> f64 {
    match rng.random_range(0..8) {
        0 => f64::NAN,
        1 => f64::INFINITY,
        2 => f64::NEG_INFINITY,
        3 => f64::from_bits(rng.random_range(1..1u64 << 52)),
        4 => -0.0,
        5 => f64::from_bits(0x7ff0_0000_0000_0001 | rng.random_range(0..1u64 << 50)),
        _ => f64::from_bits(rng.random()),
    }
}

fn any_u32(rng: &mut impl Rng) -> u32 {
    match rng.random_range(0..4) {
        0 => rng.random_range(0..8),
        1 => 1 << rng.random_range(0..32),
        2 => u32::MAX,
        _ => rng.random(),
    }
}

fn any_u64(rng: &mut impl Rng) -> u64 {
    match rng.random_range(0..4) {
        0 => 0,
        1 => u64::MAX - rng.random_range(0..4),
        2 => rng.random_range(0..1_000_000),
        _ => rng.random(),
    }
}

fn finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

/// Garbage in one field of `f64` arrays, `u32` or `u64` scalars of a message.
fn spoil_f64s(rng: &mut impl Rng, fields: &mut [&mut [f64]]) {
    let k = rng.random_range(0..fields.len());
    let f = &mut fields[k];
    let i = rng.random_range(0..f.len());
    f[i] = any_f64(rng);
}

fn fuzz_shm(report: &mut TargetReport, seed: u64, inputs: usize) {
    let mut rng = StdRng::seed_from_u64(seed);
    for n in 0..inputs {
        let input_seed: u64 = rng.random();
        let r = &mut StdRng::seed_from_u64(input_seed);
        let header = Header::new(any_u64(r), any_u64(r));
        let now = any_u64(r);
        let previous = Header::new(any_u64(r), any_u64(r));
        let mut oracle: Option<String> = None;
        let kind = ["wrench", "object", "release"][n % 3];
        let expect = Expect::syntax(kind);
        check(
            report,
            &expect,
            || format!("input seed {input_seed:#x}"),
            || {
                if header.age_ns(now) != now.checked_sub(header.stamp_ns) {
                    oracle = Some("Header::age_ns".into());
                }
                let lost = header
                    .sequence
                    .checked_sub(previous.sequence)
                    .filter(|d| *d > 0);
                if header.lost_since(&previous) != lost.map(|d| d - 1) {
                    oracle = Some("Header::lost_since".into());
                }
                let valid = match kind {
                    "wrench" => {
                        let mut w = WrenchSample::new(header, [0.1, -0.2, -4.9], [0.01, 0.0, 0.0]);
                        for _ in 0..r.random_range(1..=3) {
                            match r.random_range(0..3) {
                                0 => spoil_f64s(r, &mut [&mut w.force, &mut w.torque]),
                                1 => w.status = any_u32(r),
                                _ => w.device_status = any_u32(r),
                            }
                        }
                        let expected = finite(&w.force)
                            && finite(&w.torque)
                            && w.status & WrenchSample::STATUS_UNUSABLE == 0
                            && w.device_status == 0;
                        if w.is_usable() != expected {
                            oracle = Some(format!("WrenchSample::is_usable: {w:?}"));
                        }
                        w.is_usable()
                    }
                    "object" => {
                        let mut o = ObjectObservation::position_velocity(
                            header,
                            ObservationSource::MotionCapture,
                            [0.5, 0.0, 0.9],
                            [0.0, 0.0, -1.2],
                        );
                        for _ in 0..r.random_range(1..=3) {
                            match r.random_range(0..4) {
                                0 => spoil_f64s(
                                    r,
                                    &mut [
                                        &mut o.position,
                                        &mut o.orientation,
                                        &mut o.velocity,
                                        &mut o.angular_velocity,
                                    ],
                                ),
                                1 => o.source = any_u32(r),
                                2 => o.valid = any_u32(r),
                                _ => {
                                    let s = r.random_range(0.5..1.5);
                                    o.orientation = [0.0, 0.0, 0.0, s];
                                    o.valid |= ObjectObservation::VALID_ORIENTATION;
                                }
                            }
                        }
                        let known = matches!(
                            ObservationSource::from_u32(o.source),
                            Some(s) if s != ObservationSource::Unknown
                        );
                        if ObservationSource::from_u32(o.source).map(|s| s as u32)
                            != ObservationSource::ALL
                                .iter()
                                .find(|s| **s as u32 == o.source)
                                .map(|s| *s as u32)
                        {
                            oracle = Some("ObservationSource::from_u32".into());
                        }
                        let part = |flag: u32, v: &[f64]| o.valid & flag == 0 || finite(v);
                        let norm: f64 = o.orientation.iter().map(|q| q * q).sum::<f64>().sqrt();
                        let unit = o.valid & ObjectObservation::VALID_ORIENTATION == 0
                            || (norm - 1.0).abs() <= 1.01 * ObjectObservation::QUATERNION_TOLERANCE;
                        let expected = known
                            && part(ObjectObservation::VALID_POSITION, &o.position)
                            && part(ObjectObservation::VALID_ORIENTATION, &o.orientation)
                            && part(ObjectObservation::VALID_VELOCITY, &o.velocity)
                            && part(
                                ObjectObservation::VALID_ANGULAR_VELOCITY,
                                &o.angular_velocity,
                            )
                            && unit;
                        // Within a hair of the tolerance ‖q‖² and ‖q‖ round differently.
                        let borderline = o.valid & ObjectObservation::VALID_ORIENTATION != 0
                            && ((norm - 1.0).abs() - ObjectObservation::QUATERNION_TOLERANCE).abs()
                                < 1e-8;
                        if o.is_valid() != expected && !borderline {
                            oracle = Some(format!("ObjectObservation::is_valid: {o:?}"));
                        }
                        o.is_valid()
                    }
                    _ => {
                        let mut t = ReleaseTrigger::now(header, ReleaseSource::Dropper);
                        t.valid = ReleaseTrigger::VALID_POSITION;
                        t.position = [0.4, 0.0, 0.9];
                        for _ in 0..r.random_range(1..=3) {
                            match r.random_range(0..4) {
                                0 => spoil_f64s(r, &mut [&mut t.position]),
                                1 => t.source = any_u32(r),
                                2 => t.valid = any_u32(r),
                                _ => t.release_ns = any_u64(r),
                            }
                        }
                        let known = matches!(ReleaseSource::from_u32(t.source), Some(s) if s != ReleaseSource::Unknown);
                        let expected = known
                            && t.release_ns <= t.header.stamp_ns
                            && (t.valid & ReleaseTrigger::VALID_POSITION == 0
                                || finite(&t.position));
                        if t.is_valid() != expected {
                            oracle = Some(format!("ReleaseTrigger::is_valid: {t:?}"));
                        }
                        t.is_valid()
                    }
                };
                if valid { Ok(()) } else { Err(String::new()) }
            },
        );
        if let Some(o) = oracle {
            report.violate(Violation::Oracle, || {
                format!("{o} (input seed {input_seed:#x})")
            });
        }
    }
}

// ---- output -----------------------------------------------------------------------------

/// The report as text lines (what `fuzz-parsers` prints without `--json`).
pub fn summary(r: &Report) -> String {
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<8} {:>9} {:>9} {:>9} {:>10} {:>8}",
        "target", "inputs", "ok", "err", "violations", "s"
    );
    for (name, t) in &r.targets {
        let v: usize = t.violations.values().sum();
        let _ = writeln!(
            s,
            "{name:<8} {:>9} {:>9} {:>9} {v:>10} {:>8.1}",
            t.inputs, t.ok, t.err, t.seconds
        );
    }
    for (name, t) in &r.targets {
        let _ = writeln!(s, "{name}: (ok, err) by mutation:");
        for (k, (ok, err)) in &t.by_mutation {
            let _ = writeln!(s, "  {k:<18} {ok:>9} {err:>9}");
        }
        for (k, v) in &t.violations {
            if *v > 0 {
                let _ = writeln!(s, "  violations {:<18} {v}", k.name());
            }
        }
        for e in &t.examples {
            let short: String = e.chars().take(600).collect();
            let _ = writeln!(s, "  example: {short}");
        }
    }
    let _ = writeln!(s, "violations: {}", r.violation_count());
    s
}

/// The report as one JSON object (what `fuzz-parsers --json` prints).
pub fn json(r: &Report) -> Value {
    let targets: serde_json::Map<_, _> = r
        .targets
        .iter()
        .map(|(name, t)| {
            let by: serde_json::Map<_, _> = t
                .by_mutation
                .iter()
                .map(|(k, (ok, err))| (k.to_string(), serde_json::json!({"ok": ok, "err": err})))
                .collect();
            let violations: serde_json::Map<_, _> = t
                .violations
                .iter()
                .map(|(k, v)| (k.name().to_owned(), serde_json::json!(v)))
                .collect();
            (
                name.to_string(),
                serde_json::json!({
                    "inputs": t.inputs,
                    "ok": t.ok,
                    "err": t.err,
                    "by_mutation": by,
                    "violations": violations,
                    "examples": t.examples,
                    "wall_s": t.seconds,
                }),
            )
        })
        .collect();
    serde_json::json!({ "targets": targets, "violation_count": r.violation_count() })
}
