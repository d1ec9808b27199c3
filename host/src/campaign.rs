//! `softcatch campaign`: a Monte-Carlo reliability campaign on the fixture. It draws
//! conditions, runs each with every method (a paired comparison: same ball, same
//! disturbances, same noise seed), classifies every run ([`classify`]) and reports success
//! rates with Wilson 95 % intervals, inside and outside an envelope fixed before any run.
//!
//! # What a condition draws
//! Each condition has its own seed, SplitMix64 of (master seed, condition index)
//! ([`draw::condition_seed`]), so a run's result depends on neither `--jobs` nor the runs
//! before it. The seed drives the draw, the sensor noise and the object dropouts.
//!
//! | quantity | distribution | why |
//! |---|---|---|
//! | drop height (ball's lowest point above the plate) | U(0.15, 0.45) m | the paper's 27 and 37 cm drops inside a band of ±10 cm around them |
//! | release offset x, y | U(−0.03, 0.03) m each | a guided release misplaced by up to 3 cm |
//! | ball mass | U(0.3, 0.7) kg | the paper's 0.5 kg ± 40 % |
//! | ball radius | U(0.040, 0.055) m | the paper's 47.5 mm ± 7.5 mm |
//! | ball preset | rubber or soft, ½ each | the catalogue (`softcatch_fixtures::ball::BallPreset`) |
//! | restitution | preset's × U(0.8, 1.2) | ±20 %: neither preset's e is measured |
//! | contact stiffness | preset's × log-U(0.5, 2) | Hertz's k ∝ E*·√R: a factor 2 in modulus is a change of rubber grade |
//! | F/T force noise σ | fixture's 0.05 N × log-U(0.5, 4) | from a quiet Mini45 to a noisy cable and box |
//! | plate mass told to the controller | plant's × U(0.9, 1.1) | a plate weighed or estimated to ±10 % |
//! | plant masses, inertias vs the robot's model | × U(0.95, 1.05) each | identified parameters (Gaz et al.) good to a few % |
//! | joint friction | `sim::NOMINAL_FRICTION` × U(0.5, 2) | friction varies with temperature and unit |
//! | F/T bias drift | U(0, 0.1) N/s, uniform direction | an exaggerated thermal drift after the tare: 0.3 N in 3 s |
//! | F/T latency | 0–3 ticks, uniform | a Net F/T box's UDP path; the sample keeps its stamp, so the core sees its age |
//! | release-time error of the trigger | U(−5, 5) ms | a trigger's switch and timestamp jitter |
//! | release-position error of the trigger | N(0, 2 mm) per axis | where the ball is believed to hang |
//! | object dropouts | each PreCatch tick lost with p ~ U(0, 0.2) | lost frames of an object tracker |
//!
//! A run lasts 3 s by default (`--duration`): ~0.25–0.35 s of fall and impact, then Hold long
//! enough for a ball that rolls to leave the 20 cm plate.
//!
//! # Envelope
//! Fixed from the arm and the plate, before any run ([`draw::Envelope`]): a draw is *in the
//! envelope* when (a) the ball's silhouette is on the plate at first contact,
//! |offset_x|, |offset_y| ≤ plate_side/2 − radius, and (b) the impact is within the arm's
//! capacity: the impact speed √(2gh) less the downward plate speed the plan may reach at the
//! catch pose (the catcher's plan bounds, `softcatch_core::capacity::plan_bounds` with no
//! impact jump reserved, reached no later than the fall time at the plan's acceleration bound)
//! leaves a residual speed whose impact on a rigid plate (the preset's contact law with the
//! drawn parameters, `drop_on_fixed_plate` without gravity) peaks below the robot's Cartesian
//! collision threshold along z. The plate is taken as rigid and immovable (the arm's reflected
//! mass of ~3.6 kg would lower the peak): the rule errs towards excluding a draw. With the
//! drawn ranges (a) always holds (30 mm < 100 mm − 55 mm). The rule knows only the Cartesian
//! threshold, not the joint collision thresholds (a joint's external torque depends on the
//! contact point and the posture, not on the arm's capacity alone). The rule is the same for every method: it says what the arm could do.
//!
//! # Classification
//! `caught` (Hold, ball at rest on the plate); `rolling_at_end` (held but still moving more
//! than 1 cm/s relative to the plate: it would leave during a long hold, so not a catch);
//! `dropped/never_touched`, `dropped/impact/{bounced_off,rolled_off}` (left before Hold),
//! `dropped/hold/…` (left during Hold); `safety_stop/<rule>` (the fixture's stop reason:
//! `joint_collision_j3`, `cartesian_collision_fz`, `measured_torque_j6`,
//! `joint_velocity_limit_j4`, …); `controller_fault/<reason>`; `unfinished/<phase>`.
//!
//! A campaign run keeps no per-tick log ([`crate::sim::simulate_with`]); every failing run
//! (every run with `--keep-all`) writes a replay file that `softcatch sim --replay` reruns.

pub mod classify;
pub mod draw;
mod output;

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::time::Instant;

use rayon::prelude::*;
use softcatch_core::catcher::{CatcherConfig, Method};

use self::classify::{Cause, classify};
use self::draw::{Condition, Envelope, EnvelopeCheck};
use crate::sim::{Model, Scenario, SimError, method_from_name, method_name, simulate_with};

/// Default simulated time of a campaign run, s.
pub const DEFAULT_DURATION: f64 = 3.0;

/// `softcatch campaign`'s arguments.
#[derive(Debug, clap::Args)]
pub struct CampaignArgs {
    /// Total simulated catches: ⌈runs / methods⌉ conditions, each run with every method.
    #[arg(long)]
    pub runs: u64,
    /// Master seed of the draws.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Worker threads [default: the machine's cores].
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Folder for campaign.csv, summary.md, the figures and the replay files.
    #[arg(long, default_value = "target/softcatch-campaign")]
    pub out: PathBuf,
    /// Print one JSON object (the per-method figures) instead of the summary.
    #[arg(long)]
    pub json: bool,
    /// Methods, comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "fp-ic,vm-ic,vm-vic", value_parser = parse_method)]
    pub methods: Vec<Method>,
    /// Simulated time of each run, s.
    #[arg(long, default_value_t = DEFAULT_DURATION)]
    pub duration: f64,
    /// Write a replay file for every run, not only the failing ones.
    #[arg(long)]
    pub keep_all: bool,
    /// Controller configuration (TOML).
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Post-catch model file (default: the shipped model).
    #[arg(long)]
    pub model: Option<PathBuf>,
    /// Skip the figures.
    #[arg(long)]
    pub no_plots: bool,
}

fn parse_method(name: &str) -> Result<Method, String> {
    method_from_name(name).ok_or_else(|| format!("unknown method `{name}`: fp-ic, vm-ic or vm-vic"))
}

/// One run of the campaign, what the outputs need of it.
#[derive(Debug, Clone)]
pub struct RunRecord {
    /// `c<condition>-<method>`.
    pub id: String,
    /// The condition it ran.
    pub condition: Condition,
    /// Its method.
    pub method: Method,
    /// The envelope check of its draw.
    pub envelope: EnvelopeCheck,
    /// What happened.
    pub cause: Cause,
    /// The report's outcome key.
    pub outcome: &'static str,
    /// Largest |F_z|, N.
    pub f_max: f64,
    /// Largest measured |τ_J,i| / τ_max,i.
    pub peak_tau_j: f64,
    /// Closing speed at impact, m/s.
    pub impact_relative_velocity: Option<f64>,
    /// The ball's speed relative to the plate at the end, m/s.
    pub end_slip_speed: f64,
    /// Wall time of the run, s.
    pub wall_time: f64,
}

impl RunRecord {
    /// The run's scenario.
    pub fn scenario(&self) -> Scenario {
        self.condition.scenario(self.method)
    }
}

/// A finished campaign.
#[derive(Debug, Clone)]
pub struct Campaign {
    /// Master seed.
    pub seed: u64,
    /// Methods, in the order given.
    pub methods: Vec<Method>,
    /// The envelope every draw was checked against.
    pub envelope: Envelope,
    /// Every run: condition by condition, the methods in order.
    pub runs: Vec<RunRecord>,
    /// Wall time of the whole campaign, s.
    pub wall_time: f64,
}

/// The run id of condition `index` with `method`.
pub fn run_id(index: usize, method: Method) -> String {
    format!("c{index:05}-{}", method_name(method))
}

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignSpec {
    /// Master seed.
    pub seed: u64,
    /// Conditions to draw.
    pub conditions: usize,
    /// Methods each condition runs with.
    pub methods: Vec<Method>,
    /// Simulated time of a run, s.
    pub duration: f64,
    /// Worker threads.
    pub jobs: usize,
}

/// Runs the campaign `spec` with `config` and `model`; `progress` is told of each finished
/// run. The runs are the same, in the same order, whatever `spec.jobs`.
pub fn run_campaign(
    spec: &CampaignSpec,
    config: &CatcherConfig,
    model: &Model,
    progress: &indicatif::ProgressBar,
) -> Result<Campaign, SimError> {
    let CampaignSpec {
        seed,
        conditions,
        ref methods,
        duration,
        jobs,
    } = *spec;
    let start = Instant::now();
    let envelope = Envelope::of_fixture()?;
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| SimError::Scenario(format!("--jobs {jobs}: {e}")))?;
    let m = methods.len();
    let runs: Result<Vec<RunRecord>, SimError> = pool.install(|| {
        (0..conditions * m)
            .into_par_iter()
            .map(|i| {
                let condition = draw::draw(seed, i / m, duration);
                let method = methods[i % m];
                let scenario = condition.scenario(method);
                let envelope = envelope.check(&scenario);
                let id = run_id(condition.index, method);
                let run = match simulate_with(&scenario, config, Some(model.clone()), false) {
                    Err(SimError::Refused(_)) => {
                        progress.inc(1);
                        return Ok(RunRecord {
                            id,
                            condition,
                            method,
                            envelope,
                            outcome: "refused",
                            cause: Cause::Refused,
                            f_max: 0.0,
                            peak_tau_j: 0.0,
                            impact_relative_velocity: None,
                            end_slip_speed: 0.0,
                            wall_time: 0.0,
                        });
                    }
                    other => other?,
                };
                let cause = classify(&run);
                progress.inc(1);
                Ok(RunRecord {
                    id,
                    condition,
                    method,
                    envelope,
                    outcome: run.report().outcome().key(),
                    cause,
                    f_max: run.metrics.f_max,
                    peak_tau_j: run
                        .metrics
                        .peak_normalised_tau_j
                        .iter()
                        .copied()
                        .fold(0.0, f64::max),
                    impact_relative_velocity: run.metrics.impact_relative_velocity,
                    end_slip_speed: run.end_slip_speed,
                    wall_time: run.wall_time,
                })
            })
            .collect()
    });
    Ok(Campaign {
        seed,
        methods: methods.to_vec(),
        envelope,
        runs: runs?,
        wall_time: start.elapsed().as_secs_f64(),
    })
}

/// `softcatch campaign`.
pub fn run(a: &CampaignArgs) -> Result<(), Box<dyn std::error::Error>> {
    if a.runs == 0 {
        return Err("--runs 0: a campaign needs at least one run".into());
    }
    let jobs = match a.jobs {
        Some(0) => return Err("--jobs 0: at least one worker thread is needed".into()),
        Some(j) => j,
        None => std::thread::available_parallelism().map_or(1, usize::from),
    };
    if a.methods.is_empty() {
        return Err("--methods: give at least one method".into());
    }
    let mut methods: Vec<Method> = Vec::new();
    for &m in &a.methods {
        if !methods.contains(&m) {
            methods.push(m);
        }
    }
    if !(a.duration.is_finite() && (0.1..=60.0).contains(&a.duration)) {
        return Err(format!("--duration {}: must lie in [0.1, 60] s", a.duration).into());
    }
    let replay_dir = a.out.join("replay");
    std::fs::create_dir_all(&replay_dir)
        .map_err(|e| format!("--out {}: cannot create it: {e}", a.out.display()))?;
    let config = match &a.config {
        Some(path) => crate::config::load(path, CatcherConfig::default())?,
        None => CatcherConfig::default(),
    };
    let model = crate::sim::load_model(a.model.as_deref())?;
    let m = methods.len() as u64;
    let conditions = usize::try_from(a.runs.div_ceil(m))?;
    let bar = if a.json || !std::io::stderr().is_terminal() {
        indicatif::ProgressBar::hidden()
    } else {
        indicatif::ProgressBar::new(conditions as u64 * m)
    };
    let spec = CampaignSpec {
        seed: a.seed,
        conditions,
        methods,
        duration: a.duration,
        jobs,
    };
    let campaign = run_campaign(&spec, &config, &model, &bar)?;
    bar.finish_and_clear();
    let files = output::write(&campaign, &a.out, a.keep_all, !a.no_plots)?;
    if a.json {
        println!("{}", campaign.to_json());
    } else {
        print!("{}", campaign.summary());
        for f in files {
            println!("  wrote {}", f.display());
        }
    }
    Ok(())
}
