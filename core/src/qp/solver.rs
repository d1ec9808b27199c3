//! The ADMM solver (OSQP's algorithm) for one axis of the velocity-matching QP.

use super::chain;
use super::info::{Info, PolishStatus, Status};
use super::problem::{AxisConfig, AxisData, POSITION, RATE, VELOCITY, objective, stage_cost};
use super::riccati::{CostToGo, GainTable, Stage, StageWeights, polish_backward};
use super::settings::{AdaptiveRho, Polish, Settings, SetupError};

/// Number of row classes (rate, velocity, position).
const CLASSES: usize = 3;
/// The bits of `AxisState::strong` that mark strong-ρ rows, one per class.
const STRONG_BITS: u8 = (1 << CLASSES) - 1;
/// Stages at the start of the horizon whose free laws the polish check keeps to extend a
/// rate ramp in one round, and whose active set each polish round searches on its own first.
const RAMP_WINDOW: usize = 12;
/// Most active-set corrections of the first [`RAMP_WINDOW`] stages within one polish round.
const PREFIX_ROUNDS: usize = 4;
/// Pieces the projection may move per stage on average before it gives up (it moves about
/// one).
const CHAIN_MOVES_PER_STAGE: usize = 8;

/// Residuals and the norms OSQP scales its tolerances with.
#[derive(Debug, Clone, Copy, Default)]
struct Residuals {
    prim: f64,
    dual: f64,
    /// Per-class primal residual relative to its scale, for ρ adaptation.
    prim_rel: [f64; CLASSES],
    dual_rel: f64,
    eps_prim: f64,
    eps_dual: f64,
}

/// The memory of one solve that does not outlive it: the Riccati gains, the x-step's
/// feed-forward terms, δy and the polish's laws, multipliers, stage treatments and chains
/// (7·N doubles and 2·N bytes; the projection that starts a vertical solve keeps its plan in
/// `kappa` and its pieces in the gains and δy rows before any of them is written). Every solve
/// writes what it reads, so the axes of a planner, which solve one after another, share one.
#[derive(Debug, Clone)]
pub struct Workspace<const N: usize> {
    table: GainTable<N>,
    /// Feed-forward terms of the x-step; polished velocities.
    kappa: [f64; N],
    /// δy (infeasibility), polish gains and multipliers, constraint values.
    scratch: [[f64; N]; CLASSES],
    /// Stage treatments of the polishing solve (see [`encode`]).
    modes: [u8; N],
    /// Stages whose velocity a double pin further on fixes (set by the polishing solve).
    chain: [bool; N],
    /// The polishing solve's laws (kp, kappa) of the first stages, kept for the ramp check.
    prefix_law: [[f64; 2]; RAMP_WINDOW],
    /// The polishing solve's cost-to-go from stage [`RAMP_WINDOW`] on.
    tail: CostToGo,
    /// Largest magnitude among the polished solution's constraint values (tolerance scale).
    polish_scale: f64,
    /// Largest stationarity term of the last full check (tolerance scale).
    dual_scale: f64,
    /// p_T of the polished solution.
    polish_end: f64,
    /// The largest violation of a row by the projection [`AxisState::start_projected`] set
    /// up (its scale and p_T in `polish_scale` and `polish_end`).
    projected_viol: f64,
    /// Whether this solve started warm. Only then does the polish search the first stages'
    /// active set on its own (the later stages' active set is worth searching against) and
    /// use all of `Settings::polish_rounds`.
    warm_start: bool,
}

impl<const N: usize> Workspace<N> {
    /// A zeroed workspace.
    pub const fn new() -> Self {
        Self {
            table: GainTable::zeroed(),
            kappa: [0.0; N],
            scratch: [[0.0; N]; CLASSES],
            modes: [0; N],
            chain: [false; N],
            prefix_law: [[0.0; 2]; RAMP_WINDOW],
            tail: CostToGo::ZERO,
            polish_scale: 0.0,
            dual_scale: 0.0,
            polish_end: 0.0,
            projected_viol: 0.0,
            warm_start: false,
        }
    }
}

/// A [`Workspace`]'s state besides its per-stage arrays, which every solve writes before it
/// reads them ([`Workspace::scalars`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct WorkspaceScalars {
    prefix_law: [[f64; 2]; RAMP_WINDOW],
    tail: CostToGo,
    polish_scale: f64,
    dual_scale: f64,
    polish_end: f64,
    warm_start: bool,
}

impl<const N: usize> Workspace<N> {
    /// What a later solve may read of this workspace besides what it writes first: with
    /// [`Self::restore_scalars`], a solve can be run and forgotten.
    pub(crate) fn scalars(&self) -> WorkspaceScalars {
        WorkspaceScalars {
            prefix_law: self.prefix_law,
            tail: self.tail,
            polish_scale: self.polish_scale,
            dual_scale: self.dual_scale,
            polish_end: self.polish_end,
            warm_start: self.warm_start,
        }
    }

    /// Puts back what [`Self::scalars`] kept.
    pub(crate) fn restore_scalars(&mut self, k: &WorkspaceScalars) {
        self.prefix_law = k.prefix_law;
        self.tail = k.tail;
        self.polish_scale = k.polish_scale;
        self.dual_scale = k.dual_scale;
        self.polish_end = k.polish_end;
        self.warm_start = k.warm_start;
    }
}

impl<const N: usize> Default for Workspace<N> {
    fn default() -> Self {
        Self::new()
    }
}

/// An [`AxisState`] with a [`Workspace`] of its own: one axis's solver, standalone.
#[derive(Debug, Clone)]
pub struct AxisSolver<const N: usize> {
    state: AxisState<N>,
    workspace: Workspace<N>,
}

impl<const N: usize> AxisSolver<N> {
    /// A solver for `config` with `settings`, both validated here.
    pub fn new(config: AxisConfig, settings: Settings) -> Result<Self, SetupError> {
        Ok(Self {
            state: AxisState::new(config, settings)?,
            workspace: Workspace::new(),
        })
    }

    /// Solves the QP for `data` ([`AxisState::solve`] in its own workspace).
    pub fn solve(&mut self, data: &AxisData<'_>) -> &Info {
        self.state.solve(data, &mut self.workspace)
    }
}

impl<const N: usize> core::ops::Deref for AxisSolver<N> {
    type Target = AxisState<N>;

    fn deref(&self) -> &AxisState<N> {
        &self.state
    }
}

impl<const N: usize> core::ops::DerefMut for AxisSolver<N> {
    fn deref_mut(&mut self) -> &mut AxisState<N> {
        &mut self.state
    }
}

/// OSQP-style ADMM solver for one axis with capacity for horizons of up to `N` steps: the
/// state that carries from one solve to the next (the iterates, the active rows, ρ, the
/// report; 4·N doubles and N bytes). A solve works in a [`Workspace`] the caller lends it;
/// `solve` neither allocates nor panics, and its cost is bounded: at most `settings.max_iter`
/// iterations of O(T) work, one O(T) termination check and gain rebuild per `check_interval`
/// iterations, and `polish_rounds` O(T) rounds per polish attempt.
#[derive(Debug, Clone)]
pub struct AxisState<const N: usize> {
    settings: Settings,
    config: AxisConfig,
    /// Class ρ (rate, velocity, position): the value of rows at a bound.
    rho: [f64; CLASSES],
    /// ρ of rows away from their bounds, `rho · settings.rho_inactive_ratio`.
    rho_weak: [f64; CLASSES],
    /// Per stage, bit c set if row c is treated as active (strong ρ); the high nibble holds
    /// the stage's mode in the carried polish working set ([`Self::carried`]).
    strong: [u8; N],
    lo: [f64; CLASSES],
    hi: [f64; CLASSES],
    /// Primal iterate: the velocities.
    x: [f64; N],
    /// The slack and dual iterates of each row as one number, s = z + y/ρ (the
    /// Douglas–Rachford form of OSQP's iteration): after every update z = Π(s), the
    /// projection on the row's bounds, and y = ρ(s − Π(s)), so y > 0 exactly when s is above
    /// the upper bound (OSQP's sign convention). Where a row's ρ changes, s is rescaled to keep
    /// y ([`Self::rescale`]).
    s: [[f64; N]; CLASSES],
    /// Fingerprint of the active set the last polish started from.
    guess_signature: u32,
    /// The work budget stopped the last solve in its polish, whose next working set (the
    /// corrected active set) is kept per stage in `strong`'s high nibble: the resumed solve's
    /// polish goes on from it instead of guessing again from the unconverged iterate.
    carried: bool,
    /// What a solve without work ([`Self::set_work_budget`] 0) left stored, for the next.
    left: Left,
    /// The stored solution is its problem's KKT point to rounding (a polish accepted it, or
    /// it is the tail of one that was, kept by [`Self::solve`]'s tail certificate) and still
    /// satisfies the current bounds.
    exact: bool,
    /// The caller's word that the next solve's reference is the stored one's tail
    /// ([`Self::set_tail`]).
    tail: bool,
    /// The state (p, v) the stored solution starts from: the measured one of its solve,
    /// moved along the plan by [`Self::shift`].
    start: (f64, f64),
    /// Length of the stored solution (0: cold).
    horizon: usize,
    info: Info,
}

/// An [`AxisState`]'s state besides its per-stage arrays, which a cold solve writes before it
/// reads them ([`AxisState::cold_start`]): its ρ, bounds, flags, start and report.
#[derive(Debug, Clone, Copy)]
pub(crate) struct AxisScalars {
    rho: [f64; CLASSES],
    rho_weak: [f64; CLASSES],
    lo: [f64; CLASSES],
    hi: [f64; CLASSES],
    guess_signature: u32,
    carried: bool,
    left: Left,
    exact: bool,
    tail: bool,
    start: (f64, f64),
    horizon: usize,
    info: Info,
}

impl<const N: usize> AxisState<N> {
    /// A solver for `config` with `settings`, both validated here.
    pub fn new(config: AxisConfig, settings: Settings) -> Result<Self, SetupError> {
        if N == 0 {
            return Err(SetupError::ZeroCapacity);
        }
        config.validate()?;
        settings.validate()?;
        let (lo, hi) = config.bounds();
        let rho = settings.rho.as_array();
        let s = Self {
            settings,
            config,
            rho,
            rho_weak: rho.map(|r| r * settings.rho_inactive_ratio),
            strong: [0; N],
            lo,
            hi,
            x: [0.0; N],
            s: [[0.0; N]; CLASSES],
            guess_signature: 0,
            carried: false,
            left: Left::Solve,
            exact: false,
            tail: false,
            start: (0.0, 0.0),
            horizon: 0,
            info: Info::default(),
        };
        Ok(s)
    }

    /// The configuration.
    pub fn config(&self) -> &AxisConfig {
        &self.config
    }

    /// The settings.
    pub fn settings(&self) -> &Settings {
        &self.settings
    }

    /// The current per-class ρ (rate, velocity, position).
    pub fn rho(&self) -> [f64; CLASSES] {
        self.rho
    }

    /// The report of the last solve.
    pub fn info(&self) -> &Info {
        &self.info
    }

    /// The planned velocities v_0 … v_{T−1} of the last solve (empty before the first).
    pub fn solution(&self) -> &[f64] {
        &self.x[..self.horizon]
    }

    /// The dual variables of row class `class` (0 rate, 1 velocity, 2 position) of the last
    /// solve, stage by stage, OSQP's sign convention: positive where the upper bound is active
    /// (empty for a class past 2; zero after a cold solve without work, whose rollout has no
    /// multipliers).
    pub fn dual(&self, class: usize) -> impl Iterator<Item = f64> + '_ {
        let t = if class < CLASSES { self.horizon } else { 0 };
        let rollout = self.left == Left::Rollout;
        (0..t).map(move |k| if rollout { 0.0 } else { self.y_at(class, k) })
    }

    /// The slack z of row `c` at stage `k`: Π(s).
    #[inline(always)]
    fn z_at(&self, c: usize, k: usize) -> f64 {
        fclamp(self.s[c][k], self.lo[c], self.hi[c])
    }

    /// The multiplier y of row `c` at stage `k`: ρ(s − Π(s)).
    #[inline(always)]
    fn y_at(&self, c: usize, k: usize) -> f64 {
        let s = self.s[c][k];
        self.rho_at(c, k) * (s - fclamp(s, self.lo[c], self.hi[c]))
    }

    /// Keeps row (c, k)'s z and y when its ρ is divided by `ratio` (old ρ / new ρ):
    /// s − Π(s) = y/ρ scales by it.
    #[inline(always)]
    fn rescale_row(&mut self, c: usize, k: usize, ratio: f64) {
        let s = self.s[c][k];
        let z = fclamp(s, self.lo[c], self.hi[c]);
        self.s[c][k] = z + (s - z) * ratio;
    }

    /// Keeps every row's (z, y) across a change of ρ: `old(c, k)` is the ρ row (c, k) had, and
    /// `self.rho_at` gives the new one.
    fn rescale(&mut self, old: impl Fn(usize, usize) -> f64) {
        for k in 0..self.horizon {
            for c in 0..CLASSES {
                let new = self.rho_at(c, k);
                let was = old(c, k);
                if new != was {
                    self.rescale_row(c, k, was / new);
                }
            }
        }
    }

    /// Forgets the stored solution: the next solve starts cold (see `extend_warm_start`, which
    /// writes every stage it uses, so nothing is cleared here: O(1) instead of the whole
    /// capacity's arrays).
    pub fn cold_start(&mut self) {
        self.horizon = 0;
        self.exact = false;
        self.carried = false;
        self.left = Left::Solve;
    }

    /// What a cold solve may read of this state besides what it writes first: kept while the
    /// state is cold and put back with [`Self::restore_scalars`], a solve can be run and
    /// forgotten.
    pub(crate) fn scalars(&self) -> AxisScalars {
        AxisScalars {
            rho: self.rho,
            rho_weak: self.rho_weak,
            lo: self.lo,
            hi: self.hi,
            guess_signature: self.guess_signature,
            carried: self.carried,
            left: self.left,
            exact: self.exact,
            tail: self.tail,
            start: self.start,
            horizon: self.horizon,
            info: self.info,
        }
    }

    /// Puts back what [`Self::scalars`] kept.
    pub(crate) fn restore_scalars(&mut self, k: &AxisScalars) {
        self.rho = k.rho;
        self.rho_weak = k.rho_weak;
        self.lo = k.lo;
        self.hi = k.hi;
        self.guess_signature = k.guess_signature;
        self.carried = k.carried;
        self.left = k.left;
        self.exact = k.exact;
        self.tail = k.tail;
        self.start = k.start;
        self.horizon = k.horizon;
        self.info = k.info;
    }

    /// Shifts the stored solution `steps` steps forward in time, the warm start for the next
    /// tick of a receding horizon: entry k takes entry k + steps.
    pub fn shift(&mut self, steps: usize) {
        if steps == 0 {
            return;
        }
        // A rollout no solve worked on is no warm start: the next solve rolls out again.
        if steps >= self.horizon || self.left == Left::Rollout {
            self.cold_start();
            return;
        }
        let t = self.horizon.min(N);
        let (mut p, mut v) = self.start;
        for &u in &self.x[..steps] {
            p += self.config.dt * u;
            v = u;
        }
        self.start = (p, v);
        self.x.copy_within(steps..t, 0);
        self.strong.copy_within(steps..t, 0);
        for c in 0..CLASSES {
            self.s[c].copy_within(steps..t, 0);
        }
        self.horizon = t - steps;
    }

    /// Changes the class ρ (clamped to the settings' bounds); the Riccati gains follow at the
    /// next solve or ρ update.
    pub fn set_rho(&mut self, rho: [f64; CLASSES]) {
        let (old, old_weak, strong) = (self.rho, self.rho_weak, self.strong);
        for (r, new) in self.rho.iter_mut().zip(rho) {
            if new.is_finite() {
                *r = new.clamp(self.settings.rho_min, self.settings.rho_max);
            }
        }
        self.rho_weak = self.rho.map(|r| r * self.settings.rho_inactive_ratio);
        self.rescale(|c, k| {
            if strong[k] & (1 << c) != 0 {
                old[c]
            } else {
                old_weak[c]
            }
        });
    }

    /// Changes the velocity and acceleration bounds of the following solves (m/s and m/s², or
    /// rad/s and rad/s²): a run-time setting, since the Riccati gains do not depend on the
    /// bounds — a planner re-derives them from the arm's configuration before each solve.
    /// A bound that is not finite and positive is refused and nothing changes.
    pub fn set_rate_limits(
        &mut self,
        velocity_max: f64,
        acceleration_max: f64,
    ) -> Result<(), SetupError> {
        let mut config = self.config;
        config.limits.velocity_max = velocity_max;
        config.limits.acceleration_max = acceleration_max;
        config.validate()?;
        self.config = config;
        let (old_lo, old_hi) = (self.lo, self.hi);
        (self.lo, self.hi) = config.bounds();
        // The warm start keeps its active set: a slack (and a velocity) at an old bound moves
        // to the new one, so the eager polish guesses the same rows as active. An exact
        // solution stays exact only if no row moves and every other row (whose s is its
        // constraint value there) is within the new bounds.
        // A rollout no solve worked on has no rows (the next solve rolls out again).
        let rows = if self.left == Left::Rollout {
            0
        } else {
            self.horizon
        };
        for c in [RATE, VELOCITY] {
            if (old_lo[c], old_hi[c]) == (self.lo[c], self.hi[c]) {
                continue;
            }
            let tol = 1e-9 * old_hi[c];
            let (old_lo, old_hi) = (old_lo[c], old_hi[c]);
            // z = Π_old(s) is within `tol` of an old bound exactly when s is.
            let (top, bottom) = (old_hi - tol, old_lo + tol);
            let (lo, hi) = (self.lo[c], self.hi[c]);
            // Most rows are within both bounds' tolerances: their range alone says whether one
            // is now outside, in a scan without branches.
            let (least, most) = range(&self.s[c][..rows]);
            if least > bottom && most < top {
                if least < lo || most > hi {
                    self.exact = false;
                }
                continue;
            }
            // The other rows' range, for whether one of them is now outside.
            let (mut least, mut most) = (f64::INFINITY, f64::NEG_INFINITY);
            let mut moved_any = false;
            let x = &mut self.x[..rows];
            for (k, slot) in self.s[c][..rows].iter_mut().enumerate() {
                let s = *slot;
                let (z, moved) = if s >= top {
                    (fmin(s, old_hi), hi)
                } else if s <= bottom {
                    (fmax(s, old_lo), lo)
                } else {
                    least = fmin(least, s);
                    most = fmax(most, s);
                    continue;
                };
                moved_any = true;
                // y/ρ = s − z stays.
                *slot = moved + (s - z);
                if c == VELOCITY {
                    x[k] = moved;
                }
            }
            if moved_any || least < lo || most > hi {
                self.exact = false;
            }
        }
        Ok(())
    }

    /// Turns the warm-start check of the following solves on or off ([`Settings::warm_check`]):
    /// a run-time setting, so a receding-horizon caller can ask for it where the new problem is
    /// the tail of the last one.
    pub fn set_warm_check(&mut self, on: bool) {
        self.settings.warm_check = on;
    }

    /// Tells the following solves whether their reference (the object's velocities and
    /// positions) is the stored solution's, shifted with it: the caller's word, which the
    /// solver cannot check without keeping the last reference. Where it is, the state is where
    /// the plan put it and the stored solution was exact, that solution is still optimal
    /// (Bellman), and [`Self::solve`] returns it after O(1) work (see `keep_tail`).
    pub fn set_tail(&mut self, on: bool) {
        self.tail = on;
    }

    /// The state (p, v) the stored solution starts from: the measured state of its solve,
    /// moved along the plan by each [`Self::shift`]. A receding-horizon caller compares it with
    /// the measured state to tell whether the axis got where its plan said.
    pub fn start(&self) -> (f64, f64) {
        self.start
    }

    /// Sets the work budget of the following solves ([`Settings::work_budget`]): a run-time
    /// setting, so a caller can share one budget among several solvers. With 0 a solve does no
    /// work: it keeps its warm start (after the tail certificate's O(1) check), made
    /// bound-respecting, and ends with [`Status::MaxIterations`].
    pub fn set_work_budget(&mut self, budget: u32) {
        self.settings.work_budget = budget;
    }

    /// ρ of row `c` at stage `k`.
    #[inline(always)]
    fn rho_at(&self, c: usize, k: usize) -> f64 {
        if self.strong[k] & (1 << c) != 0 {
            self.rho[c]
        } else {
            self.rho_weak[c]
        }
    }

    /// Marks the rows whose slack sits on a bound as active (strong ρ); `true` if the pattern
    /// changed.
    fn classify_rows(&mut self) -> bool {
        let mut changed = false;
        for k in 0..self.horizon {
            let mut bits = 0;
            for c in 0..CLASSES {
                let s = self.s[c][k];
                if s <= self.lo[c] || s >= self.hi[c] {
                    bits |= 1 << c;
                }
            }
            let old = self.strong[k] & STRONG_BITS;
            if bits != old {
                changed = true;
                self.strong[k] = (self.strong[k] & !STRONG_BITS) | bits;
                // Keep y across the row's new ρ.
                for c in 0..CLASSES {
                    let (was, now) = (old & (1 << c) != 0, bits & (1 << c) != 0);
                    if was != now {
                        let (r_old, r_new) = if now {
                            (self.rho_weak[c], self.rho[c])
                        } else {
                            (self.rho[c], self.rho_weak[c])
                        };
                        self.rescale_row(c, k, r_old / r_new);
                    }
                }
            }
        }
        changed
    }

    /// Recomputes the Riccati gains for the current per-row ρ: about 20·T flops.
    fn refactor(&mut self, ws: &mut Workspace<N>) {
        let sw = StageWeights::new(&self.config, self.settings.sigma);
        let (strong, rho, weak) = (&self.strong, self.rho, self.rho_weak);
        ws.table.build(&sw, self.horizon, |k| {
            let bits = strong[k];
            [0, 1, 2].map(|c| {
                if bits & (1 << c) != 0 {
                    rho[c]
                } else {
                    weak[c]
                }
            })
        });
    }

    /// Solves the QP for `data` in `ws`, warm-started from the stored solution (shifted by the
    /// caller), and returns the report.
    pub fn solve(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> &Info {
        // Continuing an unconverged iterate (the last solve ran out of iterations or budget):
        // its active set is no guess worth an eager polish, but a working set the budget
        // stopped the polish in is worth going on from.
        let left = core::mem::replace(&mut self.left, Left::Solve);
        if left == Left::Rollout {
            self.cold_start();
        }
        let resumed =
            self.horizon > 0 && self.info.status == Status::MaxIterations && left != Left::Guess;
        let carried = core::mem::take(&mut self.carried) && resumed;
        let last = core::mem::take(&mut self.info);
        let exact = core::mem::take(&mut self.exact);
        if let Err(e) = data.validate(N) {
            self.info.status = Status::InvalidInput(e);
            return &self.info;
        }
        let t = data.horizon();
        let warm = self.horizon > 0;
        let start = core::mem::replace(&mut self.start, (data.position, data.velocity));
        let stored = self.horizon;
        ws.warm_start = warm;
        // An exact plan whose problem is its tail is kept in O(1) below; at rest or not.
        if !(self.tail && exact) && self.settle_at_rest(data, t) {
            self.horizon = t;
            return &self.info;
        }
        if self.settings.work_budget == 0 && !warm {
            // Cold without work: the rollout alone, no rows (the next solve starts cold).
            self.horizon = t;
            self.idle(data, false, resumed, carried);
            return &self.info;
        }
        let started = self.extend_warm_start(data, t, ws);
        let mut projected = started == WarmStart::Projected;
        self.horizon = t;
        // The cold rollout's rows are written where the solve goes on past a polish that
        // starts from its guess, or has none.
        let eager = self.settings.polish == Polish::Eager && (!resumed || carried);
        let mut rows_pending = started == WarmStart::RolledOut;
        if rows_pending && !eager {
            self.write_rollout_rows(data);
            rows_pending = false;
        }
        if self.tail && exact && self.keep_tail(data, &last, start, stored) {
            return &self.info;
        }
        if self.settings.work_budget == 0 {
            self.idle(data, true, resumed, carried);
            return &self.info;
        }
        // Only where the budget leaves a polish round after the check.
        if self.settings.warm_check
            && warm
            && !resumed
            && self.settings.work_budget > POLISH_ROUND_WORK
            && self.spend(1)
        {
            let res = self.residuals(data);
            if res.prim <= res.eps_prim && res.dual <= res.eps_dual {
                self.finish(data, Status::Solved, res);
                return &self.info;
            }
        }

        let mut last_polish_signature = None;
        let mut previous_signature = None;
        // Cold, the first guess is the active set of the projection or of the bound-respecting
        // rollout that follows the object (see `extend_warm_start`); the rounds correct it.
        // Resumed, the polish goes on from its carried working set, if the last solve stopped
        // in it.
        if eager {
            // A new reference for an axis the projection solves: its optimum without the
            // position bounds is a nearer first guess than the shifted plan's active set.
            if warm && !carried {
                projected = self.start_projected(data, t, ws);
            }
            let start = if carried {
                PolishStart::Carried
            } else if projected {
                PolishStart::Prepared
            } else if rows_pending {
                PolishStart::RolledOut
            } else {
                PolishStart::Guess
            };
            let end = self.try_polish(data, start, ws);
            if rows_pending && !matches!(end, RoundsEnd::Accepted) {
                self.write_rollout_rows(data);
            }
            match end {
                RoundsEnd::Accepted => return &self.info,
                // The budget ends the solve in the polish. Its last round's solution, made
                // bound-respecting, is a better plan to execute than the iterate it started
                // from (cold: the rollout that follows the object down, where the optimum
                // first rises); the next solve goes on from the working set.
                RoundsEnd::OutOfBudget { solved } => {
                    if solved {
                        let t = self.horizon;
                        self.x[..t].copy_from_slice(&ws.kappa[..t]);
                    }
                    let res = self.project_residuals(data, ws);
                    self.finish(data, Status::MaxIterations, res);
                    return &self.info;
                }
                RoundsEnd::GaveUp | RoundsEnd::OutOfRounds => {}
            }
            last_polish_signature = Some(self.guess_signature);
        }

        if self.info.work >= self.settings.work_budget {
            // Not one iteration left: no factorisation for it.
            let res = self.project_residuals(data, ws);
            self.finish(data, Status::MaxIterations, res);
            return &self.info;
        }
        self.classify_rows();
        self.refactor(ws);
        let interval = self.settings.check_interval;
        let mut iter = 0;
        while iter < self.settings.max_iter && self.spend(1) {
            iter += 1;
            let track_dy = iter.is_multiple_of(interval);
            self.iterate(data, track_dy, ws);
            self.info.iterations = iter;
            if !track_dy && iter != self.settings.max_iter {
                continue;
            }
            if !self.spend(1) {
                break;
            }
            let res = self.residuals(data);
            if !(res.prim.is_finite() && res.dual.is_finite()) {
                self.cold_start();
                self.info.status = Status::NumericalError;
                return &self.info;
            }
            let converged = res.prim <= res.eps_prim && res.dual <= res.eps_dual;
            let polish_now = match self.settings.polish {
                Polish::Off => false,
                Polish::AtTermination => converged,
                Polish::Eager => {
                    // Polish once ADMM has settled on an active set: the same guess at two
                    // checks in a row, and not the one polished last.
                    let sig = self.active_signature(t);
                    let stable = previous_signature == Some(sig);
                    previous_signature = Some(sig);
                    let fresh = last_polish_signature != Some(sig);
                    if stable && fresh {
                        last_polish_signature = Some(sig);
                    }
                    converged || (stable && fresh)
                }
            };
            if polish_now
                && matches!(
                    self.try_polish(data, PolishStart::Guess, ws),
                    RoundsEnd::Accepted
                )
            {
                return &self.info;
            }
            if converged {
                self.finish(data, Status::Solved, res);
                return &self.info;
            }
            if track_dy && self.primal_infeasible(data, ws) {
                let res = self.project_residuals(data, ws);
                self.finish(data, Status::PrimalInfeasible, res);
                return &self.info;
            }
            self.adapt_rho(iter, &res, ws);
            if self.classify_rows() {
                self.refactor(ws);
            }
        }
        self.info.iterations = iter;
        let res = self.project_residuals(data, ws);
        self.finish(data, Status::MaxIterations, res);
        &self.info
    }

    /// The tail certificate: the stored solution (`stored` stages, shifted) was a KKT point
    /// of its problem to within (`last.prim_res`, `last.dual_res`), its reference is this
    /// one's shifted (the caller's [`Self::set_tail`]) and the bounds changed nowhere near its
    /// rows (`exact`), so by Bellman's principle it solves this problem but for three
    /// differences, each bounded here in O(1) or O(added stages):
    /// - the state's distance from `start`, where the plan put it: δv and δp move the first rate
    ///   row and the position rows by at most max(δp, δv), and δp each stationarity term by at
    ///   most Δt·T·|β − γ|·δp;
    /// - a shorter horizon T: the dropped stages' pull D on every earlier stationarity term is
    ///   the old stage T−1's term less its own parts (K), so the terms move by at most
    ///   |K| + `last.dual_res`, and the new last stage's term is K + y_rate,T exactly;
    /// - a longer one: the added stages (the last velocity held, `extend_warm_start`) add
    ///   their pull E to the earlier terms, and their own terms and position rows are
    ///   evaluated.
    ///
    /// Kept if both residual bounds are within `eps_abs`: the solve then returns it, with the
    /// bounds as its residuals, after no work but the objective's sweep where
    /// [`Settings::objective`] asks for it.
    fn keep_tail(
        &mut self,
        data: &AxisData<'_>,
        last: &Info,
        start: (f64, f64),
        stored: usize,
    ) -> bool {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        let w = self.config.weights;
        let c_p = w.beta - w.gamma;
        let (mut prim, mut dual) = (last.prim_res, last.dual_res);
        if t < stored {
            let k = t - 1;
            let p_t = self.z_at(POSITION, k);
            let own = w.alpha * (self.x[k] - data.object_velocity[k])
                + dt * (c_p * p_t - w.beta * data.object_position[k] + self.y_at(POSITION, k))
                + self.y_at(RATE, k)
                + self.y_at(VELOCITY, k);
            // K: the old stage T−1's term without the dropped stages' pull.
            let kk = own - self.y_at(RATE, t);
            let earlier = 2.0 * dual + libm::fabs(kk) + dt * libm::fabs(c_p) * prim;
            dual = earlier.max(libm::fabs(own));
        } else if t > stored {
            // The added rows' own terms, back from the end, and their sum E.
            let mut p = self.z_at(POSITION, stored - 1);
            let (lo, hi) = (self.lo[POSITION], self.hi[POSITION]);
            for k in stored..t {
                p += dt * self.x[k];
                prim = prim.max(lo - p).max(p - hi);
            }
            let (mut pull, mut added) = (0.0, 0.0_f64);
            for k in (stored..t).rev() {
                pull += dt * (c_p * p - w.beta * data.object_position[k]);
                added = added.max(libm::fabs(
                    w.alpha * (self.x[k] - data.object_velocity[k]) + pull,
                ));
                p -= dt * self.x[k];
            }
            dual = (dual + libm::fabs(pull) + dt * libm::fabs(c_p) * prim).max(added);
        }
        let (dp, dv) = (
            libm::fabs(data.position - start.0),
            libm::fabs(data.velocity - start.1),
        );
        prim += dp.max(dv);
        dual += dt * t as f64 * libm::fabs(c_p) * dp;
        let eps = self.settings.eps_abs;
        if !(prim <= eps && dual <= eps) {
            return false;
        }
        self.info.status = Status::Solved;
        self.info.prim_res = prim;
        self.info.dual_res = dual;
        self.info.objective = self.objective(data, t);
        self.exact = true;
        true
    }

    /// Installs x ≡ 0 where it is the exact optimum: the axis at rest (v_now = 0) strictly
    /// inside its bounds, on a zero reference, and its position costing nothing to keep
    /// (p_now = 0 or β = γ). The cost's gradient then vanishes at x ≡ 0 and no row is on a
    /// bound, so every multiplier is 0: a KKT point found without work, in one scan of the
    /// reference and one of the rows written (a held rotation's usual problem). `false`,
    /// nothing changed, otherwise.
    fn settle_at_rest(&mut self, data: &AxisData<'_>, t: usize) -> bool {
        let t = t.min(N);
        let w = self.config.weights;
        let p = data.position;
        let inside = |c: usize, x: f64| self.lo[c] < x && x < self.hi[c];
        if data.velocity != 0.0
            || !(inside(RATE, 0.0) && inside(VELOCITY, 0.0) && inside(POSITION, p))
            || (p != 0.0 && w.beta != w.gamma)
        {
            return false;
        }
        let zero = |r: &[f64]| r.iter().all(|&x| x == 0.0);
        if !(zero(&data.object_velocity[..t]) && zero(&data.object_position[..t])) {
            return false;
        }
        self.x[..t].fill(0.0);
        self.strong[..t].fill(0);
        self.s[RATE][..t].fill(0.0);
        self.s[VELOCITY][..t].fill(0.0);
        self.s[POSITION][..t].fill(p);
        self.info.status = Status::Solved;
        self.info.prim_res = 0.0;
        self.info.dual_res = 0.0;
        self.info.objective = self.objective(data, t);
        self.exact = true;
        true
    }

    /// A solve without work: the warm start (`warm`; cold, the rollout that follows the object,
    /// as [`Self::extend_warm_start`] starts it) made bound-respecting in one light sweep that
    /// also adds up its primal residual (and its objective, [`Settings::objective`]); its dual
    /// residual is not evaluated (∞). The next solve starts as this one would have: from the
    /// same kind of warm start, and a rollout again from its own state (so a cold one writes no
    /// rows here).
    fn idle(&mut self, data: &AxisData<'_>, warm: bool, resumed: bool, carried: bool) {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        let w = self.config.weights;
        let (da, vmax) = (self.hi[RATE], self.hi[VELOCITY]);
        let (lo_p, hi_p) = (self.lo[POSITION], self.hi[POSITION]);
        let (mut vprev, mut p) = (data.velocity, data.position);
        let (mut viol, mut cost) = (0.0_f64, 0.0);
        let objective = self.settings.objective;
        // The cost term of the last stage if it was at rest on a zero reference (v, v_o and p_o
        // all +0, p not −0; a held rotation's usual stage): a next stage asked to stay there is
        // the same stage, whose p and residual do not move, so only its term is added (in order,
        // as the sweep would).
        let mut rest = None;
        let zero = |x: f64| x.to_bits() == 0;
        let reference = data.object_velocity.iter().zip(data.object_position);
        for (x, (&vo, &po)) in self.x[..t].iter_mut().zip(reference) {
            let from = if warm { *x } else { vo };
            if let Some(term) = rest
                && zero(from)
                && zero(vo)
                && zero(po)
            {
                *x = 0.0;
                if objective {
                    cost += term;
                }
                continue;
            }
            let v = fclamp(fclamp(from, -vmax, vmax), vprev - da, vprev + da);
            *x = v;
            p += dt * v;
            viol = fmax(fmax(fmax(viol, lo_p - p), p - hi_p), v.abs() - vmax);
            let term = stage_cost(&w, v, vo, p, po);
            if objective {
                cost += term;
            }
            rest = (zero(v) && zero(vo) && zero(po) && p.to_bits() != (-0.0_f64).to_bits())
                .then_some(term);
            vprev = v;
        }
        self.info.status = Status::MaxIterations;
        self.info.prim_res = viol;
        self.info.dual_res = f64::INFINITY;
        self.info.objective = objective.then_some(0.5 * cost);
        self.left = if !warm {
            Left::Rollout
        } else if resumed {
            Left::Solve
        } else {
            Left::Guess
        };
        self.carried = carried;
    }

    /// Takes `units` from the solve's work budget ([`Settings::work_budget`]); `false`, and
    /// nothing taken, if they are not left.
    fn spend(&mut self, units: u32) -> bool {
        match self.info.work.checked_add(units) {
            Some(w) if w <= self.settings.work_budget => {
                self.info.work = w;
                true
            }
            _ => false,
        }
    }

    fn finish(&mut self, data: &AxisData<'_>, status: Status, res: Residuals) {
        self.info.status = status;
        self.info.prim_res = res.prim;
        self.info.dual_res = res.dual;
        if self.info.polish == PolishStatus::NotAttempted && self.info.polish_attempts > 0 {
            self.info.polish = PolishStatus::Failed;
        }
        self.info.objective = self.objective(data, self.horizon);
    }

    /// The objective of the first `t` stages of x if [`Settings::objective`] asks for it.
    fn objective(&self, data: &AxisData<'_>, t: usize) -> Option<f64> {
        self.settings
            .objective
            .then(|| objective(&self.config, data, &self.x[..t.min(N)]))
    }

    /// Makes the stored iterate cover `t` steps. Entries past the stored horizon repeat the
    /// last velocity, with z on its constraint values and y = 0. A cold start instead starts
    /// from the optimum without position bounds where the position enters the cost linearly
    /// ([`Self::start_projected`]), and otherwise from the rollout that follows the object's
    /// velocity as closely as the rate and velocity bounds allow (the shape of a bang-bang plan):
    /// the rows that plan leaves on a bound are the first polish's active set, put in
    /// `ws.modes`, and its rows (with a vanishing multiplier on those) are written only for a
    /// solve that goes on past the polish ([`Self::write_rollout_rows`]).
    fn extend_warm_start(
        &mut self,
        data: &AxisData<'_>,
        t: usize,
        ws: &mut Workspace<N>,
    ) -> WarmStart {
        let t = t.min(N);
        let from = self.horizon.min(t);
        if from == t {
            return WarmStart::Extended;
        }
        if from == 0 && self.start_projected(data, t, ws) {
            return WarmStart::Projected;
        }
        let (da, vmax) = (self.hi[RATE], self.hi[VELOCITY]);
        let mut v_last = if from == 0 {
            data.velocity
        } else {
            self.x[from - 1]
        };
        let vo = &data.object_velocity[..t];
        for k in from..t {
            if from == 0 {
                let target = fclamp(vo[k], -vmax, vmax);
                v_last = fclamp(target, v_last - da, v_last + da);
            }
            self.x[k] = v_last;
            // Cold, every row weak; added stages are free in a carried working set.
            self.strong[k] = if from == 0 {
                0
            } else {
                self.strong[k] & STRONG_BITS
            };
        }
        let (mut vprev, mut p) = (data.velocity, data.position);
        if from == 0 {
            // The guess the rollout's rows would give, without writing them: the polish
            // rounds read only the working set, and most cold solves end in them.
            // Most stages have no row on its bound: their rows are not made.
            let (lo, hi) = (self.lo, self.hi);
            for k in 0..t {
                let v = self.x[k];
                p += self.config.dt * v;
                let vals = [v - vprev, v, p];
                let on_bound = (0..CLASSES).any(|c| {
                    let z = fclamp(vals[c], lo[c], hi[c]);
                    z >= hi[c] || z <= lo[c]
                });
                ws.modes[k] = if on_bound {
                    self.guess_from(k, self.rollout_rows(vals).0)
                } else {
                    0
                };
                vprev = v;
            }
            return WarmStart::RolledOut;
        }
        for k in 0..t {
            let v = self.x[k];
            p += self.config.dt * v;
            if k >= from {
                let vals = [v - vprev, v, p];
                for c in 0..CLASSES {
                    self.s[c][k] = fclamp(vals[c], self.lo[c], self.hi[c]);
                }
            }
            vprev = v;
        }
        WarmStart::Extended
    }

    /// The rows s of a cold rollout's stage with constraint values `vals`: on the values, with
    /// a vanishing multiplier (s one ulp past the bound) where a row is on its bound, which
    /// the second value says of some row.
    #[inline(always)]
    fn rollout_rows(&self, vals: [f64; CLASSES]) -> ([f64; CLASSES], bool) {
        let mut at_bound = false;
        let mut rows = vals;
        for c in 0..CLASSES {
            let z = fclamp(vals[c], self.lo[c], self.hi[c]);
            rows[c] = if z >= self.hi[c] {
                at_bound = true;
                z.next_up()
            } else if z <= self.lo[c] {
                at_bound = true;
                z.next_down()
            } else {
                z
            };
        }
        (rows, at_bound)
    }

    /// Writes the rows of the cold rollout in `x` ([`Self::rollout_rows`]), which
    /// [`Self::extend_warm_start`] left for a solve that goes on past its polish.
    fn write_rollout_rows(&mut self, data: &AxisData<'_>) {
        let t = self.horizon.min(N);
        let (mut vprev, mut p) = (data.velocity, data.position);
        for k in 0..t {
            let v = self.x[k];
            p += self.config.dt * v;
            let (rows, _) = self.rollout_rows([v - vprev, v, p]);
            for c in 0..CLASSES {
                self.s[c][k] = rows[c];
            }
            vprev = v;
        }
    }

    /// Starts the iterate from the optimum without position bounds of an axis whose position
    /// enters its cost linearly ([`Self::projection`]), with the rows it leaves on a bound
    /// active and a vanishing multiplier, every row weak, and that active set in `ws.modes` for
    /// the polish (a stage whose ramp ends on the velocity bound pins both rows; one past a
    /// position bound, that row alone). `false`, and the iterate unchanged, where the
    /// projection does not apply.
    fn start_projected(&mut self, data: &AxisData<'_>, t: usize, ws: &mut Workspace<N>) -> bool {
        let t = t.min(N);
        if !self.projection(data, t, ws) {
            return false;
        }
        let (lo, hi) = (self.lo, self.hi);
        let (mut vprev, mut p) = (data.velocity, data.position);
        let (mut viol, mut scale) = (0.0_f64, 0.0_f64);
        for k in 0..t {
            let v = fclamp(ws.kappa[k], lo[VELOCITY], hi[VELOCITY]);
            self.x[k] = v;
            self.strong[k] = 0;
            p += self.config.dt * v;
            let vals = [v - vprev, v, p];
            let mut rows = [None; CLASSES];
            for c in 0..CLASSES {
                viol = fmax(fmax(viol, lo[c] - vals[c]), vals[c] - hi[c]);
                scale = fmax(scale, vals[c].abs());
                let z = fclamp(vals[c], lo[c], hi[c]);
                // The projection's rate rows are on their bounds where it says, whatever the
                // rounding of v_k − v_{k−1}.
                let (upper, lower) = if c == RATE {
                    (
                        ws.modes[k] == chain::RATE_UPPER,
                        ws.modes[k] == chain::RATE_LOWER,
                    )
                } else {
                    (z >= hi[c], z <= lo[c])
                };
                // A vanishing multiplier: s one ulp past the bound.
                self.s[c][k] = if upper {
                    hi[c].next_up()
                } else if lower {
                    lo[c].next_down()
                } else {
                    z
                };
                if upper || lower {
                    rows[c] = Some((c, upper));
                }
            }
            ws.modes[k] = match rows {
                [_, _, Some(pin)] => encode_rows([Some(pin), None]),
                [rate, velocity, None] => encode_rows([rate, velocity]),
            };
            vprev = v;
        }
        ws.projected_viol = viol;
        ws.polish_scale = scale;
        ws.polish_end = p;
        true
    }

    /// Installs the projection in `self.x` ([`Self::start_projected`], its rows on a bound in
    /// `ws.modes`) as the solution if it is a KKT point of the whole problem: every row within
    /// its bounds, no position row (which the projection does not see) on one, and
    /// multipliers of the right signs on the rows on a bound that make every stationarity term
    /// g_k + y_rate,k − y_rate,k+1 + y_vel,k vanish (y_rate,T = 0). They are not unique where a
    /// stage has both rows on a bound or the first rate row is on one, so a backward sweep
    /// carries the interval of each y_rate,k that the later stages allow, and a forward one
    /// picks the multipliers nearest zero in them. `false`, nothing installed, where a row is
    /// violated or no such multipliers exist within tolerance: the polish decides.
    fn accept_projection(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> bool {
        let t = self.horizon.min(N);
        let eps = self.settings;
        if t == 0 || ws.projected_viol > eps.eps_abs + eps.eps_rel * ws.polish_scale {
            return false;
        }
        let (vo, po) = (&data.object_velocity[..t], &data.object_position[..t]);
        let dt = self.config.dt;
        let w = self.config.weights;
        let c_p = w.beta - w.gamma;
        // Backward: y_rate,k + y_vel,k = y_rate,k+1 − g_k, each within its row's sign set
        // (OSQP: ≥ 0 on an upper bound, ≤ 0 on a lower one, 0 off it). An interval emptied by
        // rounding is closed at its middle, its width the residual it leaves.
        let (mut p_next, mut s) = (ws.polish_end, 0.0);
        let (mut y_lo, mut y_hi) = (0.0_f64, 0.0_f64);
        let (mut grad_norm, mut gap) = (0.0_f64, 0.0_f64);
        for k in (0..t).rev() {
            s += c_p * p_next - w.beta * po[k];
            let grad = w.alpha * (self.x[k] - vo[k]) + dt * s;
            grad_norm = fmax(grad_norm, grad.abs());
            p_next -= dt * self.x[k];
            let sides = sides(ws.modes[k]);
            if sides[POSITION] != 0 {
                return false;
            }
            let (mut a, mut b) = (y_lo - grad, y_hi - grad);
            match sides[VELOCITY] {
                1 => a = f64::NEG_INFINITY,
                -1 => b = f64::INFINITY,
                _ => {}
            }
            match sides[RATE] {
                1 => a = fmax(a, 0.0),
                -1 => b = fmin(b, 0.0),
                _ => (a, b) = (fmax(a, 0.0), fmin(b, 0.0)),
            }
            if a > b {
                gap = fmax(gap, a - b);
                let mid = if sides[RATE] == 0 { 0.0 } else { 0.5 * (a + b) };
                (a, b) = (mid, mid);
            }
            ws.table.gains[k] = [a, b, grad];
            (y_lo, y_hi) = (a, b);
        }
        let eps_dual = eps.eps_abs + eps.eps_rel * grad_norm;
        if gap > eps_dual {
            return false;
        }
        // Forward: y_rate,k+1 = g_k + y_rate,k + y_vel,k within its interval, and the shadows
        // of the rows on a bound (the free rows' are the projection's already).
        let objective = eps.objective;
        let mut cost = 0.0;
        let (mut p, mut vprev) = (data.position, data.velocity);
        let mut y_rate = fclamp(0.0, y_lo, y_hi);
        let mut dual = gap;
        for k in 0..t {
            let u = self.x[k];
            p += dt * u;
            if objective {
                cost += stage_cost(&w, u, vo[k], p, po[k]);
            }
            let grad = ws.table.gains[k][2];
            let (n_lo, n_hi) = match ws.table.gains.get(k + 1) {
                Some(&[a, b, _]) if k + 1 < t => (a, b),
                _ => (0.0, 0.0),
            };
            let code = ws.modes[k];
            let sides = sides(code);
            let (mut c, mut d) = (n_lo - grad - y_rate, n_hi - grad - y_rate);
            match sides[VELOCITY] {
                1 => c = fmax(c, 0.0),
                -1 => d = fmin(d, 0.0),
                _ => (c, d) = (0.0, 0.0),
            }
            let y_vel = if c <= d {
                fclamp(0.0, c, d)
            } else {
                0.5 * (c + d)
            };
            for (c, value, y) in [(RATE, u - vprev, y_rate), (VELOCITY, u, y_vel)] {
                if sides[c] != 0 {
                    self.s[c][k] = self.shadow(c, k, value, y, sides[c]);
                }
            }
            let next = grad + y_rate + y_vel;
            let kept = fclamp(next, n_lo, n_hi);
            dual = fmax(dual, (next - kept).abs());
            y_rate = kept;
            vprev = u;
        }
        ws.dual_scale = grad_norm;
        self.info.status = Status::Solved;
        self.info.polish = PolishStatus::Success;
        self.exact = true;
        self.info.prim_res = ws.projected_viol;
        self.info.dual_res = dual;
        self.info.objective = objective.then_some(0.5 * cost);
        true
    }

    /// The plan of an axis whose position enters its cost linearly (β = γ): the exact optimum
    /// without the position bounds ([`chain::project`]) into `ws.kappa` (so that a warm start
    /// survives a projection that gives up), its rate rows' activity into `ws.modes`. `false`
    /// where it does not apply or does not finish within O(T) moves.
    fn projection(&mut self, data: &AxisData<'_>, t: usize, ws: &mut Workspace<N>) -> bool {
        let w = self.config.weights;
        if w.beta != w.gamma {
            return false;
        }
        // w_k = v_o,k + (βΔt/α) Σ_{j≥k} p_o,j.
        let gain = w.beta * self.config.dt / w.alpha;
        let mut sum = 0.0;
        for k in (0..t).rev() {
            sum += data.object_position[k];
            ws.kappa[k] = data.object_velocity[k] + gain * sum;
        }
        let bounds = chain::ChainBounds {
            rate: self.hi[RATE],
            velocity: self.hi[VELOCITY],
        };
        chain::project(
            &mut ws.kappa[..t],
            &mut ws.modes[..t],
            data.velocity,
            bounds,
            ws.table.gains.as_flattened_mut(),
            ws.scratch.as_flattened_mut(),
            CHAIN_MOVES_PER_STAGE * t,
        )
    }

    /// One ADMM iteration (OSQP Algorithm 1): the x̃/z̃ step by Riccati recursion
    /// (`update_xz_tilde`), then relaxation and the x, z and y updates fused in the rollout.
    /// If `track_dy`, δy = y⁺ − y is kept in `scratch` for the infeasibility check.
    fn iterate(&mut self, data: &AxisData<'_>, track_dy: bool, ws: &mut Workspace<N>) {
        let t = data.horizon();
        let w = self.config.weights;
        let dt = self.config.dt;
        let sigma = self.settings.sigma;

        // Backward pass: feed-forward terms κ_k of the x-step for the current (z, y, x).
        let (mut pp, mut pv) = (0.0, 0.0);
        for k in (0..t).rev() {
            let [inv_h, kp, _] = ws.table.gains[k];
            let (rho_a, rho_v, rho_p) = (
                self.rho_at(RATE, k),
                self.rho_at(VELOCITY, k),
                self.rho_at(POSITION, k),
            );
            // ρz − y = ρ(2Π(s) − s).
            let twice = |c: usize| {
                let s = self.s[c][k];
                2.0 * fclamp(s, self.lo[c], self.hi[c]) - s
            };
            let rw = rho_a * twice(RATE);
            let g = w.alpha * data.object_velocity[k] + sigma * self.x[k] + rho_v * twice(VELOCITY);
            let h = w.beta * data.object_position[k] + rho_p * twice(POSITION);
            let q_p = pp + h;
            let r = g + rw + dt * q_p + pv;
            let kappa = r * inv_h;
            ws.kappa[k] = kappa;
            pp = q_p + kp * r;
            pv = rho_a * kappa - rw;
        }

        // Forward rollout of x̃ with z̃ = A x̃ + c, then relaxation and the updates.
        let a = self.settings.relaxation;
        let (mut p, mut vprev) = (data.position, data.velocity);
        for k in 0..t {
            let [_, kp, kv] = ws.table.gains[k];
            let u = ws.kappa[k] + kp * p + kv * vprev;
            p += dt * u;
            let z_tilde = [u - vprev, u, p];
            vprev = u;
            self.x[k] = a * u + (1.0 - a) * self.x[k];
            // s ← s + a(z̃ − Π(s)): OSQP's relaxed z and y updates in one.
            for c in 0..CLASSES {
                let (lo, hi) = (self.lo[c], self.hi[c]);
                let s = self.s[c][k];
                let z = fclamp(s, lo, hi);
                let s_new = s + a * (z_tilde[c] - z);
                self.s[c][k] = s_new;
                if track_dy {
                    let dy = self.rho_at(c, k) * ((s_new - fclamp(s_new, lo, hi)) - (s - z));
                    ws.scratch[c][k] = dy;
                }
            }
        }
    }

    /// Primal and dual residuals of the current iterate (`check_termination`).
    fn residuals(&mut self, data: &AxisData<'_>) -> Residuals {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        let mut prim = [0.0_f64; CLASSES];
        let mut ax_norm = [0.0_f64; CLASSES];
        let mut z_norm = [0.0_f64; CLASSES];
        let (mut vprev, mut p) = (data.velocity, data.position);
        for k in 0..t {
            let v = self.x[k];
            p += dt * v;
            let vals = [v - vprev, v, p];
            vprev = v;
            for c in 0..CLASSES {
                let z = self.z_at(c, k);
                prim[c] = fmax(prim[c], (vals[c] - z).abs());
                ax_norm[c] = fmax(ax_norm[c], vals[c].abs());
                z_norm[c] = fmax(z_norm[c], z.abs());
            }
        }
        self.residuals_from(data, p, prim, ax_norm, z_norm, |k| {
            (
                self.y_at(RATE, k),
                self.y_at(VELOCITY, k),
                self.y_at(POSITION, k),
            )
        })
    }

    /// The residuals from the forward sweep's primal residuals and norms per class, with
    /// `p_end` = p_T, the dual residual ∇f(x) + Aᵀy by suffix sums over the position rows;
    /// `y(k)` gives stage k's multipliers (rate, velocity, position).
    fn residuals_from(
        &self,
        data: &AxisData<'_>,
        p_end: f64,
        prim: [f64; CLASSES],
        ax_norm: [f64; CLASSES],
        z_norm: [f64; CLASSES],
        y: impl Fn(usize) -> (f64, f64, f64),
    ) -> Residuals {
        let t = self.horizon.min(N);
        let w = self.config.weights;
        let dt = self.config.dt;
        let c_p = w.beta - w.gamma;
        let (mut s_px, mut s_q, mut s_y) = (0.0, 0.0, 0.0);
        let (mut dual, mut px_norm, mut q_norm, mut aty_norm) =
            (0.0_f64, 0.0_f64, 0.0_f64, 0.0_f64);
        // p holds p_T now; the sweep walks it back.
        let mut p = p_end;
        let mut y_rate_next = 0.0;
        for k in (0..t).rev() {
            // p currently holds p_{k+1}.
            let (y_rate, y_velocity, y_position) = y(k);
            s_px += c_p * (p - data.position);
            s_q += c_p * data.position - w.beta * data.object_position[k];
            s_y += y_position;
            let px = w.alpha * self.x[k] + dt * s_px;
            let q = -w.alpha * data.object_velocity[k] + dt * s_q;
            let aty = y_rate - y_rate_next + y_velocity + dt * s_y;
            y_rate_next = y_rate;
            dual = fmax(dual, (px + q + aty).abs());
            px_norm = fmax(px_norm, px.abs());
            q_norm = fmax(q_norm, q.abs());
            aty_norm = fmax(aty_norm, aty.abs());
            p -= dt * self.x[k];
        }
        let eps = &self.settings;
        let prim_all = prim.iter().fold(0.0_f64, |m, &x| m.max(x));
        let scale_p = ax_norm
            .iter()
            .chain(z_norm.iter())
            .fold(0.0_f64, |m, &x| m.max(x));
        let scale_d = px_norm.max(q_norm).max(aty_norm);
        let mut prim_rel = [0.0; CLASSES];
        for c in 0..CLASSES {
            prim_rel[c] = prim[c] / ax_norm[c].max(z_norm[c]).max(1e-12);
        }
        Residuals {
            prim: prim_all,
            dual,
            prim_rel,
            dual_rel: dual / scale_d.max(1e-12),
            eps_prim: eps.eps_abs + eps.eps_rel * scale_p,
            eps_dual: eps.eps_abs + eps.eps_rel * scale_d,
        }
    }

    /// OSQP's primal infeasibility certificate on δy (kept in `scratch` by the last
    /// iteration): ‖Aᵀδy‖∞ ≤ ε‖δy‖∞ and uᵀδy₊ + lᵀδy₋ < −ε‖δy‖∞, bounds shifted by the
    /// constant parts of the rows (v_now in the first rate row, p_now in the position rows).
    fn primal_infeasible(&self, data: &AxisData<'_>, ws: &Workspace<N>) -> bool {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        let dy = &ws.scratch;
        let mut dy_norm = 0.0_f64;
        let mut support = 0.0;
        for k in 0..t {
            for c in 0..CLASSES {
                let d = dy[c][k];
                dy_norm = fmax(dy_norm, d.abs());
                let offset = match c {
                    RATE if k == 0 => -data.velocity,
                    POSITION => data.position,
                    _ => 0.0,
                };
                let bound = if d > 0.0 {
                    self.hi[c] - offset
                } else {
                    self.lo[c] - offset
                };
                support += bound * d;
            }
        }
        if dy_norm <= 0.0 {
            return false;
        }
        let eps = self.settings.eps_prim_inf * dy_norm;
        let mut s_y = 0.0;
        let mut next_rate = 0.0;
        for k in (0..t).rev() {
            s_y += dy[POSITION][k];
            let aty = dy[RATE][k] - next_rate + dy[VELOCITY][k] + dt * s_y;
            next_rate = dy[RATE][k];
            if aty.abs() > eps {
                return false;
            }
        }
        support < -eps
    }

    /// OSQP's ρ update per class (`adapt_rho`): ρ_c ← ρ_c √(r_prim,c / r_dual), relative
    /// residuals, applied when some class changes by more than the tolerance.
    fn adapt_rho(&mut self, iter: u32, res: &Residuals, ws: &mut Workspace<N>) {
        let AdaptiveRho::Balanced {
            interval,
            tolerance,
            max_updates,
        } = self.settings.adaptive_rho
        else {
            return;
        };
        if !iter.is_multiple_of(interval) || self.info.rho_updates >= max_updates {
            return;
        }
        let mut new = self.rho;
        let mut worth = false;
        for c in 0..CLASSES {
            let f = libm::sqrt(res.prim_rel[c].max(1e-12) / res.dual_rel.max(1e-12));
            let r = (self.rho[c] * f).clamp(self.settings.rho_min, self.settings.rho_max);
            if r > self.rho[c] * tolerance || r < self.rho[c] / tolerance {
                worth = true;
            }
            new[c] = r;
        }
        if worth {
            self.set_rho(new);
            self.refactor(ws);
            self.info.rho_updates += 1;
        }
    }

    /// OSQP's active-set guess for stage k as a stage code ([`encode`]): a row is
    /// lower-active if z − l < −y, upper-active if u − z < y; of several, the one with the
    /// largest |y| wins. With z = Π(s) and y = ρ(s − Π(s)) that is: s outside the row's
    /// bounds, on the side it is out.
    #[inline(always)]
    fn guess(&self, k: usize) -> u8 {
        self.guess_from(
            k,
            [self.s[RATE][k], self.s[VELOCITY][k], self.s[POSITION][k]],
        )
    }

    /// [`Self::guess`] of stage `k` with rows `s`.
    #[inline(always)]
    fn guess_from(&self, k: usize, s: [f64; CLASSES]) -> u8 {
        // Most stages are free: every s within its bounds.
        let outside = (0..CLASSES).any(|c| s[c] < self.lo[c] || s[c] > self.hi[c]);
        if !outside {
            return 0;
        }
        let mut best = 0;
        let mut best_y = 0.0;
        for c in 0..CLASSES {
            let s = s[c];
            let d = s - fclamp(s, self.lo[c], self.hi[c]);
            if d != 0.0 {
                let y = libm::fabs(self.rho_at(c, k) * d);
                if y > best_y {
                    best_y = y;
                    best = encode_pin(c, d > 0.0);
                }
            }
        }
        best
    }

    /// A cheap fingerprint of the active-set guess, so an unchanged guess is not re-polished.
    fn active_signature(&self, t: usize) -> u32 {
        (0..t).fold(SIGNATURE_SEED, |h, k| signature_step(h, self.guess(k)))
    }

    /// Solution polishing (OSQP §5.4), refined by primal–dual active-set rounds: guess the
    /// active set from (z, y); solve the equality-constrained problem on it exactly (Riccati
    /// with pinned stages); recover the multipliers; if some active row has a wrong-signed
    /// multiplier or some inactive row is violated, correct those stages and solve again, at
    /// most `polish_rounds` times (Hintermüller, Ito & Kunisch, SIAM J. Optim. 2002). A result
    /// is accepted only when it is primal feasible with correctly signed multipliers, both
    /// within tolerance. On success the iterate is replaced and `info` is final.
    fn try_polish(
        &mut self,
        data: &AxisData<'_>,
        start: PolishStart,
        ws: &mut Workspace<N>,
    ) -> RoundsEnd {
        let t = self.horizon.min(N);
        let mut h: u32 = SIGNATURE_SEED;
        for k in 0..t {
            let code = match start {
                PolishStart::Guess => self.guess(k),
                PolishStart::Carried => self.strong[k] >> 4,
                PolishStart::Prepared | PolishStart::RolledOut => ws.modes[k],
            };
            ws.modes[k] = code;
            h = signature_step(h, code);
        }
        self.guess_signature = h;
        // A projection is the optimum itself wherever the position rows it does not see are
        // slack: the first round checks that before it solves anything.
        let prepaid = start == PolishStart::Prepared && self.spend(POLISH_ROUND_WORK);
        if prepaid {
            self.info.polish_attempts += 1;
            if self.accept_projection(data, ws) {
                return RoundsEnd::Accepted;
            }
        }
        if start != PolishStart::Guess && start != PolishStart::RolledOut {
            // Chains the shift and the new state made inconsistent, or whose ramps the
            // projection's rounding left a step off the rate bound.
            self.repair_chains(data.velocity, t, ws);
        }
        // Where the work budget stops the rounds unfinished, the working set they would go on
        // from is carried to the next solve; where they spend their rounds, ADMM goes on
        // instead (those rounds were not settling).
        let end = self.polish_rounds(data, ws, prepaid);
        if matches!(end, RoundsEnd::OutOfBudget { .. }) {
            for k in 0..t {
                self.strong[k] = (self.strong[k] & STRONG_BITS) | (ws.modes[k] << 4);
            }
            self.carried = true;
        }
        end
    }

    /// The polish rounds from the working set in `ws.modes`; the first one's work already
    /// spent if `prepaid` (by [`Self::accept_projection`]'s check).
    fn polish_rounds(
        &mut self,
        data: &AxisData<'_>,
        ws: &mut Workspace<N>,
        prepaid: bool,
    ) -> RoundsEnd {
        let mut solved = false;
        // From a cold start's guess (the bound-respecting rollout) the rounds rarely settle,
        // and where a work budget is tight they are better spent on ADMM.
        let rounds = if ws.warm_start {
            self.settings.polish_rounds
        } else {
            self.settings.polish_rounds.min(COLD_POLISH_ROUNDS)
        };
        for round in 0..rounds {
            if !(prepaid && round == 0) {
                if !self.spend(POLISH_ROUND_WORK) {
                    return RoundsEnd::OutOfBudget { solved };
                }
                self.info.polish_attempts += 1;
            }
            if !self.polish_solve(data, ws) {
                solved = false;
                self.repair_chains(data.velocity, self.horizon, ws);
                continue;
            }
            solved = true;
            let check = match self.free_check(data, ws) {
                Some(check) => check,
                None => self.polish_check(data, ws, self.horizon, None),
            };
            match check {
                PolishCheck::Accept { viol, dual } => {
                    self.polish_accept(data, viol, dual, ws);
                    return RoundsEnd::Accepted;
                }
                // The corrections may leave a chain inconsistent: repaired now, the next
                // round's solve is not spent finding that out.
                PolishCheck::Changed => self.repair_chains(data.velocity, self.horizon, ws),
                PolishCheck::GiveUp => return RoundsEnd::GaveUp,
            }
        }
        RoundsEnd::OutOfRounds
    }

    /// Makes the double pins whose chains are inconsistent consistent. A chain must end at a
    /// free stage. Where the ramp behind a double pin runs back to a fixed velocity (v_now or a
    /// velocity pin), the ramp's length is set in closed form so that its last step fits the
    /// rate bound: a ramp straight from the fixed velocity ends one partial step later, with the
    /// velocity pinned alone there ([`ramp_end`]); a ramp that turns (up from the fixed
    /// velocity, then down to the pin) turns at the one free stage where both ramps meet within
    /// the rate bounds ([`ramp_peak`]). Otherwise the turning stage is freed, or the double pin
    /// keeps only its velocity row.
    /// Only the first `end` stages are looked at and changed.
    fn repair_chains(&mut self, v_now: f64, end: usize, ws: &mut Workspace<N>) {
        let t = end.min(N);
        let (lo, hi) = (self.lo, self.hi);
        for k in 0..t {
            let Stage::Double {
                rate,
                rate_upper,
                velocity,
                velocity_upper,
            } = decode(ws.modes[k], &lo, &hi)
            else {
                continue;
            };
            // Consistent where the chain of rate pins behind it ends at a free stage.
            let mut bottom = k;
            while bottom > 0 && is_rate_pin(ws.modes[bottom - 1]) {
                bottom -= 1;
            }
            if bottom > 0 && ws.modes[bottom - 1] == 0 {
                continue;
            }
            let same = encode_pin(RATE, rate_upper);
            let opposite = encode_pin(RATE, !rate_upper);
            // The same-side ramp behind the double pin: stages j..k.
            let mut j = k;
            while j > 0 && ws.modes[j - 1] == same {
                j -= 1;
            }
            if j > 0 && ws.modes[j - 1] == opposite {
                // The opposite ramp before it: stages i..j.
                let mut i = j - 1;
                while i > 0 && ws.modes[i - 1] == opposite {
                    i -= 1;
                }
                let start = self.fixed_velocity(v_now, i, ws);
                let r_opposite = if rate_upper { lo[RATE] } else { hi[RATE] };
                match start.and_then(|v0| {
                    ramp_peak(v0, i, rate, r_opposite, velocity, k, [lo[RATE], hi[RATE]])
                }) {
                    Some(peak) => {
                        ws.modes[i..peak].fill(opposite);
                        ws.modes[peak] = 0;
                        ws.modes[peak + 1..k].fill(same);
                    }
                    None => ws.modes[j - 1] = 0,
                }
                continue;
            }
            let velocity_pin = encode_pin(VELOCITY, velocity_upper);
            match self
                .fixed_velocity(v_now, j, ws)
                .and_then(|v0| ramp_end(v0, j, rate, velocity, t))
            {
                Some(q) => {
                    ws.modes[j..q].fill(same);
                    ws.modes[q] = velocity_pin;
                    if q < k {
                        ws.modes[q + 1..=k].fill(velocity_pin);
                    }
                }
                None => ws.modes[k] = velocity_pin,
            }
        }
    }

    /// The velocity fixed before stage `i` by the active set: v_now at the start, or the
    /// velocity of a stage `i − 1` that pins it; `None` if that stage leaves it free.
    fn fixed_velocity(&self, v_now: f64, i: usize, ws: &Workspace<N>) -> Option<f64> {
        if i == 0 {
            return Some(v_now);
        }
        match decode(ws.modes[i - 1], &self.lo, &self.hi) {
            Stage::Pinned {
                class: VELOCITY,
                bound,
                ..
            } => Some(bound),
            Stage::Double { velocity, .. } => Some(velocity),
            _ => None,
        }
    }

    /// The exact solve on the active set in `modes`: velocities into `kappa`. `false` if the
    /// active set is inconsistent. Between the backward pass and the rollout, the active set of
    /// the first [`RAMP_WINDOW`] stages is corrected on its own against the cost-to-go of the
    /// rest ([`AxisState::prefix_search`]).
    fn polish_solve(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> bool {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        if !self.polish_laws(data, t, CostToGo::ZERO, ws) {
            // Nothing to roll out: the caller repairs the active set and solves again.
            return false;
        }
        let search = ws.warm_start && t >= 4 * RAMP_WINDOW && ws.tail.required.is_none();
        if search && !self.prefix_search(data, ws) {
            return false;
        }
        let [kp, kv, kap] = &ws.scratch;
        let (mut p, mut vprev) = (data.position, data.velocity);
        let mut scale = 0.0_f64;
        for k in 0..t {
            let u = kp[k] * p + kv[k] * vprev + kap[k];
            p += dt * u;
            scale = fmax(fmax(fmax(scale, u.abs()), p.abs()), (u - vprev).abs());
            vprev = u;
            ws.kappa[k] = u;
        }
        ws.polish_scale = scale;
        ws.polish_end = p;
        true
    }

    /// The backward pass of the polishing solve over stages `0..end`, the cost-to-go of the
    /// stages after them being `tail`: laws into `scratch`, chains into `chain`, and (over the
    /// whole horizon) the cost-to-go from stage [`RAMP_WINDOW`] on into `ws.tail`.
    fn polish_laws(
        &self,
        data: &AxisData<'_>,
        end: usize,
        tail: CostToGo,
        ws: &mut Workspace<N>,
    ) -> bool {
        let [kp, kv, kap] = &mut ws.scratch;
        let (modes, lo, hi) = (&ws.modes, &self.lo, &self.hi);
        let mut recorded = ws.tail;
        let consistent = polish_backward(
            &self.config,
            &data.object_velocity[..end],
            &data.object_position[..end],
            data.velocity,
            |k| decode(modes[k], lo, hi),
            &mut kp[..end],
            &mut kv[..end],
            &mut kap[..end],
            &mut ws.chain[..end],
            tail,
            if end == self.horizon {
                RAMP_WINDOW
            } else {
                usize::MAX
            },
            &mut recorded,
        );
        ws.tail = recorded;
        consistent
    }

    /// Corrects the active set of the first [`RAMP_WINDOW`] stages against the cost-to-go of
    /// the rest (`ws.tail`, the rest's active set held): rollout, multipliers and corrections
    /// of those stages alone, and their laws solved again, at most [`PREFIX_ROUNDS`] times,
    /// each O(`RAMP_WINDOW`). Only a guess: the round's full check verifies it. `false` if the
    /// corrected active set is inconsistent.
    fn prefix_search(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> bool {
        let dt = self.config.dt;
        let tail = ws.tail;
        for _ in 0..PREFIX_ROUNDS {
            let (mut p, mut vprev) = (data.position, data.velocity);
            for k in 0..RAMP_WINDOW {
                let u = ws.scratch[0][k] * p + ws.scratch[1][k] * vprev + ws.scratch[2][k];
                p += dt * u;
                vprev = u;
                ws.kappa[k] = u;
            }
            let costate = tail.gradient(p, vprev);
            // The check writes its multipliers over the laws.
            let laws: [[f64; RAMP_WINDOW]; CLASSES] =
                core::array::from_fn(|c| core::array::from_fn(|k| ws.scratch[c][k]));
            let check = self.polish_check(data, ws, RAMP_WINDOW, Some((p, costate)));
            if !matches!(check, PolishCheck::Changed) {
                for (row, law) in ws.scratch.iter_mut().zip(&laws) {
                    row[..RAMP_WINDOW].copy_from_slice(law);
                }
                break;
            }
            self.repair_chains(data.velocity, RAMP_WINDOW, ws);
            if !self.polish_laws(data, RAMP_WINDOW, tail, ws) {
                return false;
            }
        }
        true
    }

    /// Checks the polished velocities in `kappa`: recovers the multipliers (into `scratch`)
    /// by a backward sweep of the stationarity conditions (with a short forward solve along
    /// each chain of a [`Stage::Double`]), and corrects `modes` where an active row's
    /// multiplier has the wrong sign or an inactive row is violated. A rate violation on the
    /// first free stage after kept pins starts a ramp, extended at once where the laws predict
    /// it goes on ([`AxisState::extend_ramp`]). A rate ramp run past a velocity bound ends on
    /// it: the velocity pin replaces the rate pin, and the stages after are checked from there.
    ///
    /// `end` is the number of stages checked: the horizon, or the first stages alone with
    /// `tail` = (p_end, ∇V) the state after them and the costate of the rest.
    fn polish_check(
        &mut self,
        data: &AxisData<'_>,
        ws: &mut Workspace<N>,
        end: usize,
        tail: Option<(f64, (f64, f64))>,
    ) -> PolishCheck {
        let t = end.min(N);
        if t > N {
            return PolishCheck::GiveUp;
        }
        let (vo, po) = (&data.object_velocity[..t], &data.object_position[..t]);
        let dt = self.config.dt;
        let w = self.config.weights;
        let c_p = w.beta - w.gamma;

        let eps_prim = self.settings.eps_abs + self.settings.eps_rel * ws.polish_scale;
        // The first stages' laws (kp, κ), before the multipliers overwrite them.
        for k in 0..t.min(RAMP_WINDOW) {
            ws.prefix_law[k] = [ws.scratch[0][k], ws.scratch[2][k]];
        }

        // Backward: g_k = ∇f_k + Δt Σ_{j≥k} y_p,j (the stationarity terms other than the rate
        // and velocity multipliers of stages k and k + 1), then the multipliers.
        // Past the stages checked: the position costate and the rate multiplier of the next
        // stage (−∂V/∂v_{end−1}).
        let (mut p_next, (mut s, mut y_rate_next)) = match tail {
            Some((p_end, (lambda_p, lambda_v))) => (p_end, (lambda_p, -lambda_v)),
            None => (ws.polish_end, (0.0, 0.0)),
        };
        let mut s_y = 0.0;
        let mut grad_norm = if tail.is_some() {
            ws.dual_scale
        } else {
            0.0_f64
        };
        // The first stages alone correct only their rate rows: the start ramp's direction and
        // length. Velocity and position rows there are left to the full check.
        let rates_only = tail.is_some();
        // An open chain: (top stage, y_rate of the stage after the top).
        let mut open: Option<(usize, f64)> = None;
        for k in (0..t).rev() {
            s += c_p * p_next - w.beta * po[k];
            let grad = w.alpha * (ws.kappa[k] - vo[k]) + dt * s;
            grad_norm = fmax(grad_norm, grad.abs());
            p_next -= dt * ws.kappa[k];
            let g = grad + dt * s_y;
            for c in 0..CLASSES {
                ws.scratch[c][k] = 0.0;
            }
            let code = ws.modes[k];
            if code == 0 && open.is_none() {
                y_rate_next = 0.0;
                continue;
            }
            let stage = decode(code, &self.lo, &self.hi);
            if let Some((top, y_after)) = open {
                // A chain's stages have no position multiplier: that row keeps their g until
                // the chain is solved.
                ws.scratch[POSITION][k] = g;
                let bottom = !ws.chain[k] || matches!(stage, Stage::Free);
                if bottom {
                    if !matches!(stage, Stage::Free) || !ws.chain[k] {
                        return PolishCheck::GiveUp;
                    }
                    // eq_j: g_j + y_r,j − y_r,j+1 (+ y_v,top at the top) = 0, y_r,bottom = 0.
                    let mut y_r = 0.0;
                    for j in k..top {
                        y_r += ws.scratch[POSITION][j];
                        ws.scratch[POSITION][j] = 0.0;
                        ws.scratch[RATE][j + 1] = y_r;
                    }
                    let g_top = ws.scratch[POSITION][top];
                    ws.scratch[POSITION][top] = 0.0;
                    ws.scratch[VELOCITY][top] = -(g_top + y_r - y_after);
                    open = None;
                    y_rate_next = 0.0;
                }
                continue;
            }
            match stage {
                Stage::Double { .. } => {
                    ws.scratch[POSITION][k] = g;
                    open = Some((k, y_rate_next));
                }
                Stage::Pinned { class, .. } => {
                    let base = g - y_rate_next;
                    let y = if class == POSITION { -base / dt } else { -base };
                    ws.scratch[class][k] = y;
                    if class == POSITION {
                        s_y += y;
                    }
                    y_rate_next = ws.scratch[RATE][k];
                }
                Stage::Free => y_rate_next = 0.0,
            }
        }
        if open.is_some() {
            // A chain back to v_now: its multipliers are not unique; let ADMM decide.
            return PolishCheck::GiveUp;
        }
        ws.dual_scale = grad_norm;
        let eps_dual = self.settings.eps_abs + self.settings.eps_rel * grad_norm;

        // Active-set corrections, stage by stage.
        let mut changed = false;
        let (mut viol_max, mut dual_max) = (0.0_f64, 0.0_f64);
        let (mut p, mut vprev) = (data.position, data.velocity);
        let mut skip_to = 0;
        // Every stage so far is pinned, and keeps its pin this round.
        let mut prefix_kept = true;
        for k in 0..t {
            let u = ws.kappa[k];
            let (p_k, v_prev) = (p, vprev);
            p += dt * u;
            let vals = [u - vprev, u, p];
            vprev = u;
            if k < skip_to {
                continue;
            }
            let code = ws.modes[k];
            // The violated row of this stage to activate, if any: a violated rate row first,
            // since a velocity or position the rate bound cannot reach in this step is no
            // target for a pin; otherwise the most violated.
            let mut worst = (0.0, 0, false);
            let mut most = 0.0_f64;
            for c in 0..CLASSES {
                most = fmax(fmax(most, self.lo[c] - vals[c]), vals[c] - self.hi[c]);
            }
            viol_max = fmax(viol_max, most);
            // Unless some row is violated beyond tolerance (rarely), nothing to activate.
            if most > eps_prim {
                let sides = sides(code);
                for c in 0..CLASSES {
                    let below = self.lo[c] - vals[c];
                    let above = vals[c] - self.hi[c];
                    let (amount, upper) = if above > below {
                        (above, true)
                    } else {
                        (below, false)
                    };
                    let rate_taken = worst.1 == RATE && worst.0 > eps_prim;
                    if sides[c] == 0
                        && (c == RATE || !rates_only)
                        && ((c == RATE && amount > eps_prim) || (!rate_taken && amount > worst.0))
                    {
                        worst = (amount, c, upper);
                    }
                }
            }
            if code == 0 {
                // A free stage has no multiplier to check.
                let kept = prefix_kept;
                prefix_kept = false;
                if worst.0 > eps_prim {
                    changed = true;
                    ws.modes[k] = encode_pin(worst.1, worst.2);
                    // Only where every earlier stage keeps its pin: then this stage's state
                    // is the next solve's, and so are the laws after it.
                    if worst.1 == RATE && kept {
                        skip_to = self.extend_ramp(ws, k, p_k, v_prev, worst.2, eps_prim);
                    }
                }
                continue;
            }
            if is_single_pin(code) && most <= eps_prim {
                // The common active stage, one row pinned and nothing violated: kept unless
                // its multiplier has the wrong sign (as below, in fewer steps).
                let (class, upper) = (usize::from((code - 1) / 2), (code - 1) % 2 == 1);
                let y = ws.scratch[class][k];
                let wrong = (if upper { -y } else { y }) * if class == POSITION { dt } else { 1.0 };
                dual_max = fmax(dual_max, wrong);
                let new_code = if wrong > eps_dual && (class == RATE || !rates_only) {
                    changed = true;
                    0
                } else {
                    code
                };
                prefix_kept &= new_code == code;
                ws.modes[k] = new_code;
                continue;
            }
            let active = active_rows(decode(code, &self.lo, &self.hi));
            // Wrong-signed multipliers of the active rows (OSQP: y ≥ 0 upper, y ≤ 0 lower).
            let mut keep = [None; 2];
            for (slot, row) in keep.iter_mut().zip(active) {
                if let Some((c, upper)) = row {
                    let y = ws.scratch[c][k];
                    let wrong = (if upper { -y } else { y }) * if c == POSITION { dt } else { 1.0 };
                    dual_max = fmax(dual_max, wrong);
                    if wrong > eps_dual && (c == RATE || !rates_only) {
                        changed = true;
                    } else {
                        *slot = Some((c, upper));
                    }
                }
            }
            if worst.0 > eps_prim {
                changed = true;
                let (class, upper) = (worst.1, worst.2);
                keep = if class == VELOCITY
                    && code == encode_pin(RATE, upper)
                    && v_prev >= self.lo[VELOCITY]
                    && v_prev <= self.hi[VELOCITY]
                {
                    // A ramp run past the velocity bound from within it: the step onto the
                    // bound is within the rate bound, so the velocity pin replaces the rate
                    // pin. The stages after are checked from the pinned velocity.
                    let bound = if upper {
                        self.hi[VELOCITY]
                    } else {
                        self.lo[VELOCITY]
                    };
                    p += dt * (bound - u);
                    vprev = bound;
                    [Some((VELOCITY, upper)), None]
                } else {
                    add_row(keep, (class, upper))
                };
            }
            let new_code = encode_rows(keep);
            prefix_kept &= new_code == code;
            ws.modes[k] = new_code;
        }
        if changed {
            PolishCheck::Changed
        } else {
            PolishCheck::Accept {
                viol: viol_max,
                dual: dual_max,
            }
        }
    }

    /// [`Self::polish_check`] of an empty working set (the unconstrained optimum, e.g. of a held
    /// axis), in two light sweeps: with no active row there is no multiplier to recover or
    /// check, so it accepts exactly where no row is violated beyond tolerance, with the same
    /// figures (and the same gradient scale for later checks). `None` where some stage is
    /// active or some row is violated: the full check decides.
    fn free_check(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> Option<PolishCheck> {
        let t = self.horizon.min(N);
        if ws.modes[..t].iter().any(|&m| m != 0) {
            return None;
        }
        let (vo, po) = (&data.object_velocity[..t], &data.object_position[..t]);
        let dt = self.config.dt;
        let w = self.config.weights;
        let c_p = w.beta - w.gamma;
        let eps_prim = self.settings.eps_abs + self.settings.eps_rel * ws.polish_scale;
        let (lo, hi) = (self.lo, self.hi);
        let mut viol_max = 0.0_f64;
        let (mut p, mut vprev) = (data.position, data.velocity);
        for &u in &ws.kappa[..t] {
            p += dt * u;
            let vals = [u - vprev, u, p];
            vprev = u;
            let mut most = 0.0_f64;
            for c in 0..CLASSES {
                most = fmax(fmax(most, lo[c] - vals[c]), vals[c] - hi[c]);
            }
            viol_max = fmax(viol_max, most);
        }
        if viol_max > eps_prim {
            return None;
        }
        // The stationarity terms' scale, as the full check's backward sweep finds it.
        let (mut p_next, mut s) = (ws.polish_end, 0.0);
        let mut grad_norm = 0.0_f64;
        for k in (0..t).rev() {
            s += c_p * p_next - w.beta * po[k];
            let grad = w.alpha * (ws.kappa[k] - vo[k]) + dt * s;
            grad_norm = fmax(grad_norm, grad.abs());
            p_next -= dt * ws.kappa[k];
        }
        ws.dual_scale = grad_norm;
        Some(PolishCheck::Accept {
            viol: viol_max,
            dual: 0.0,
        })
    }

    /// A free stage `k` runs over its rate bound (the side `upper`): the ramp the pin starts
    /// goes on as long as the free law of the next stage, on the ramp's state, would run over
    /// too. Pins those stages at once (one round instead of one per stage) and returns the
    /// stage after the ramp. The laws are the polishing solve's, kept for the first
    /// [`RAMP_WINDOW`] stages; the next round checks the prediction like any other guess.
    fn extend_ramp(
        &self,
        ws: &mut Workspace<N>,
        k: usize,
        p_k: f64,
        v_prev: f64,
        upper: bool,
        eps: f64,
    ) -> usize {
        let dt = self.config.dt;
        let rate = if upper { self.hi[RATE] } else { self.lo[RATE] };
        let mut v = v_prev + rate;
        let mut p = p_k + dt * v;
        let mut j = k + 1;
        let end = self.horizon.min(RAMP_WINDOW);
        while j < end && ws.modes[j] == 0 && !ws.chain[j] {
            let next = v + rate;
            if next > self.hi[VELOCITY] || next < self.lo[VELOCITY] {
                break;
            }
            let [kp, kappa] = ws.prefix_law[j];
            let jump = kp * p + kappa - v;
            let over = if upper { jump - rate } else { rate - jump };
            if over <= eps {
                break;
            }
            ws.modes[j] = encode_pin(RATE, upper);
            v = next;
            p += dt * v;
            j += 1;
        }
        j
    }

    /// Installs the polished solution: x = velocities, y = multipliers (wrong-signed ones
    /// within tolerance clipped to zero), z = constraint values.
    fn polish_accept(&mut self, data: &AxisData<'_>, viol: f64, dual: f64, ws: &mut Workspace<N>) {
        let t = self.horizon.min(N);
        let (vo, po) = (&data.object_velocity[..t], &data.object_position[..t]);
        let dt = self.config.dt;
        let w = self.config.weights;
        let objective = self.settings.objective;
        let mut cost = 0.0;
        let (mut vprev, mut p) = (data.velocity, data.position);
        for k in 0..t {
            let u = ws.kappa[k];
            self.x[k] = u;
            p += dt * u;
            if objective {
                cost += stage_cost(&w, u, vo[k], p, po[k]);
            }
            let vals = [u - vprev, u, p];
            vprev = u;
            let code = ws.modes[k];
            if code == 0 {
                // A free stage: no multiplier, s on the constraint values.
                for c in 0..CLASSES {
                    self.s[c][k] = fclamp(vals[c], self.lo[c], self.hi[c]);
                }
                continue;
            }
            let sides = sides(code);
            for c in 0..CLASSES {
                self.s[c][k] = self.shadow(c, k, vals[c], ws.scratch[c][k], sides[c]);
            }
        }
        self.info.status = Status::Solved;
        self.info.polish = PolishStatus::Success;
        self.exact = true;
        self.info.prim_res = viol;
        self.info.dual_res = dual;
        self.info.objective = objective.then_some(0.5 * cost);
    }

    /// The shadow s = z + y/ρ of row `c` of stage `k` with constraint value `value` and
    /// multiplier `y` on the row's `side` (1 upper, −1 lower, 0 free): a wrong-signed y (within
    /// the check's tolerance) is clipped to 0, and a row without one keeps s = z.
    fn shadow(&self, c: usize, k: usize, value: f64, y: f64, side: i8) -> f64 {
        let z = fclamp(value, self.lo[c], self.hi[c]);
        let y = match side {
            1 => y.max(0.0),
            -1 => y.min(0.0),
            _ => 0.0,
        };
        if y != 0.0 {
            z + y / self.rho_at(c, k)
        } else {
            z
        }
    }

    /// Makes the iterate executable and returns its residuals: a rollout that keeps every rate
    /// and velocity bound (velocity where the rate bound allows reaching it), following x as
    /// closely as they permit, with z put on its constraint values and y kept, so that the
    /// residuals describe the rollout. Position bounds are not enforced; their violation shows
    /// in `prim`. One forward sweep (the rollout, its rows and the primal residual) and one
    /// backward sweep (the dual residual, from the multipliers the forward one left in
    /// `ws.scratch`) instead of [`Self::residuals`]' two after a separate rollout.
    fn project_residuals(&mut self, data: &AxisData<'_>, ws: &mut Workspace<N>) -> Residuals {
        let t = self.horizon.min(N);
        let dt = self.config.dt;
        let (lo, hi) = (self.lo, self.hi);
        let (da, vmax) = (hi[RATE], hi[VELOCITY]);
        let mut prim = [0.0_f64; CLASSES];
        let mut ax_norm = [0.0_f64; CLASSES];
        let mut z_norm = [0.0_f64; CLASSES];
        let (mut vprev, mut p) = (data.velocity, data.position);
        for k in 0..t {
            let v = fclamp(fclamp(self.x[k], -vmax, vmax), vprev - da, vprev + da);
            self.x[k] = v;
            p += dt * v;
            let vals = [v - vprev, v, p];
            vprev = v;
            for c in 0..CLASSES {
                let old = self.s[c][k];
                let on_values = fclamp(vals[c], lo[c], hi[c]);
                let z = if old >= lo[c] && old <= hi[c] {
                    // y = 0 (most rows): s on the constraint value.
                    self.s[c][k] = on_values;
                    ws.scratch[c][k] = 0.0;
                    on_values
                } else {
                    let rho = self.rho_at(c, k);
                    let y = rho * (old - fclamp(old, lo[c], hi[c]));
                    let s = on_values + y / rho;
                    self.s[c][k] = s;
                    // (z, y) as the stored row gives them back.
                    let z = fclamp(s, lo[c], hi[c]);
                    ws.scratch[c][k] = rho * (s - z);
                    z
                };
                prim[c] = fmax(prim[c], (vals[c] - z).abs());
                ax_norm[c] = fmax(ax_norm[c], vals[c].abs());
                z_norm[c] = fmax(z_norm[c], z.abs());
            }
        }
        let [y_rate, y_velocity, y_position] = &ws.scratch;
        self.residuals_from(data, p, prim, ax_norm, z_norm, |k| {
            (y_rate[k], y_velocity[k], y_position[k])
        })
    }
}

/// What a solve without work left stored ([`AxisState::solve`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Left {
    /// A solve's result: the next goes on from it by its status.
    Solve,
    /// A warm start that was a good guess (not an unfinished iterate), still one.
    Guess,
    /// A cold start's rollout no solve has worked on: the next starts cold again, from its own
    /// state.
    Rollout,
}

/// max(m, x) for an accumulator `m` that is never NaN: a NaN `x` leaves it, as with
/// `f64::max`, in one instruction instead of `f64::max`'s NaN ordering.
#[inline(always)]
pub(crate) fn fmax(m: f64, x: f64) -> f64 {
    if x > m { x } else { m }
}

/// The least and the largest of `values` (NaN skipped; ±∞ reversed if empty), in four
/// independent lanes so the scan is not one long chain of dependent comparisons.
fn range(values: &[f64]) -> (f64, f64) {
    let mut least = [f64::INFINITY; 4];
    let mut most = [f64::NEG_INFINITY; 4];
    let mut quads = values.chunks_exact(4);
    for quad in &mut quads {
        for l in 0..4 {
            least[l] = fmin(least[l], quad[l]);
            most[l] = fmax(most[l], quad[l]);
        }
    }
    for &v in quads.remainder() {
        least[0] = fmin(least[0], v);
        most[0] = fmax(most[0], v);
    }
    (
        fmin(fmin(least[0], least[1]), fmin(least[2], least[3])),
        fmax(fmax(most[0], most[1]), fmax(most[2], most[3])),
    )
}

/// min(m, x) for `m` never NaN, the counterpart of [`fmax`].
#[inline(always)]
fn fmin(m: f64, x: f64) -> f64 {
    if x < m { x } else { m }
}

/// `x` clamped to [lo, hi], lo ≤ hi (validated bounds), NaN kept: `f64::clamp` without its
/// assertion of lo ≤ hi, which the hot loops would otherwise evaluate at every row. Raised to
/// lo, then lowered to hi, as `f64::clamp` does: two comparisons that compile to a max and a
/// min, where testing hi only below lo needs blends.
#[inline(always)]
fn fclamp(x: f64, lo: f64, hi: f64) -> f64 {
    let x = if x < lo { lo } else { x };
    if x > hi { hi } else { x }
}

/// Most polish rounds of a solve from a cold start.
const COLD_POLISH_ROUNDS: u32 = 8;

/// Work units of one polish round ([`Settings::work_budget`]).
const POLISH_ROUND_WORK: u32 = 2;

const SIGNATURE_SEED: u32 = 0x811c_9dc5;

/// One FNV-1a step over a stage code.
fn signature_step(h: u32, code: u8) -> u32 {
    (h ^ u32::from(code)).wrapping_mul(0x0100_0193)
}

/// What a polish check concluded.
enum PolishCheck {
    /// Feasible with correctly signed multipliers: accept.
    Accept { viol: f64, dual: f64 },
    /// Some stage's treatment was corrected: solve again.
    Changed,
    /// The active set has a structure the polish does not resolve: leave it to ADMM.
    GiveUp,
}

/// Where a polish's first working set comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum PolishStart {
    /// OSQP's guess from the iterate ([`AxisState::guess`]).
    Guess,
    /// The working set the budget stopped the last solve's polish in.
    Carried,
    /// Already in `Workspace::modes` (the projection's, [`AxisState::start_projected`]).
    Prepared,
    /// Already in `Workspace::modes`: the guess of the cold rollout's rows, which are not
    /// written ([`AxisState::extend_warm_start`]).
    RolledOut,
}

/// How [`AxisState::extend_warm_start`] started the iterate.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum WarmStart {
    /// From the stored solution, extended to the horizon.
    Extended,
    /// Cold, from the projection ([`AxisState::start_projected`]).
    Projected,
    /// Cold, from the rollout that follows the object, its guess in `Workspace::modes` and
    /// its rows not written ([`AxisState::write_rollout_rows`]).
    RolledOut,
}

/// How a solve's polish rounds ended.
enum RoundsEnd {
    Accepted,
    GaveUp,
    OutOfRounds,
    /// `solved`: the last round's exact solve succeeded (its velocities are in `ws.kappa`).
    OutOfBudget {
        solved: bool,
    },
}

/// The active rows of a stage as (class, upper) pairs.
fn active_rows(stage: Stage) -> [Option<(usize, bool)>; 2] {
    match stage {
        Stage::Free => [None, None],
        Stage::Pinned { class, upper, .. } => [Some((class, upper)), None],
        Stage::Double {
            rate_upper,
            velocity_upper,
            ..
        } => [Some((RATE, rate_upper)), Some((VELOCITY, velocity_upper))],
    }
}

/// Adds an active row to a stage: a rate and a velocity row make a double pin; any other
/// combination keeps the newcomer only (one row decides the stage's velocity).
fn add_row(rows: [Option<(usize, bool)>; 2], new: (usize, bool)) -> [Option<(usize, bool)>; 2] {
    let other = rows.iter().flatten().find(|&&(c, _)| c != new.0).copied();
    match other {
        // Only a ramp that lands on the limit it is heading for: opposite sides would need
        // v_{k−1} beyond the velocity bound.
        Some(o)
            if o.1 == new.1
                && ((o.0 == RATE && new.0 == VELOCITY) || (o.0 == VELOCITY && new.0 == RATE)) =>
        {
            [Some(o), Some(new)]
        }
        _ => [Some(new), None],
    }
}

/// Number of stage codes. A stage's treatment is one byte: 0 free; 1 + 2·class + upper single;
/// 7 + 2·rate_upper + velocity_upper double.
const STAGE_CODES: usize = 11;

/// Per stage code, the side each row class is active on: 1 upper, −1 lower, 0 inactive.
const SIDES: [[i8; CLASSES]; STAGE_CODES] = {
    let mut table = [[0; CLASSES]; STAGE_CODES];
    let mut code = 1;
    while code < STAGE_CODES {
        if code <= 6 {
            let class = (code - 1) / 2;
            table[code][class] = if (code - 1) % 2 == 1 { 1 } else { -1 };
        } else {
            let bits = code - 7;
            table[code][RATE] = if bits & 2 != 0 { 1 } else { -1 };
            table[code][VELOCITY] = if bits & 1 != 0 { 1 } else { -1 };
        }
        code += 1;
    }
    table
};

/// The active side of each row class of a stage code ([`SIDES`]; none for a code past them).
fn sides(code: u8) -> [i8; CLASSES] {
    SIDES
        .get(usize::from(code))
        .copied()
        .unwrap_or([0; CLASSES])
}

/// The stage where a ramp at `rate` per stage from the fixed velocity `v0` (before stage `j`)
/// reaches `target`, its last step partial: the stages `j..q` are at the rate bound and stage
/// `q` steps onto the target within it. `None` if the ramp heads away from the target or ends
/// past the horizon `t`.
fn ramp_end(v0: f64, j: usize, rate: f64, target: f64, t: usize) -> Option<usize> {
    let steps = libm::ceil((target - v0) / rate);
    // At least one step, and a whole number of stages within the horizon.
    if !(steps >= 1.0 && steps <= (t - j) as f64) {
        return None;
    }
    Some(j + steps as usize - 1)
}

/// The free stage `p` of a ramp that turns: from the fixed velocity `v0` (before stage `i`) at
/// `r_up` per stage over `i..p`, then at `r_down` per stage over `p + 1..=k` onto `target` at
/// stage `k`. Stage p's own step, v_p − v_{p−1}, must lie within `rate` (the rate bounds):
/// that leaves one p. `None` if it is not in `i..k`.
fn ramp_peak(
    v0: f64,
    i: usize,
    r_down: f64,
    r_up: f64,
    target: f64,
    k: usize,
    rate: [f64; 2],
) -> Option<usize> {
    // v_p − v_{p−1} = c + p·d.
    let d = r_down - r_up;
    let c = target - v0 - k as f64 * r_down + i as f64 * r_up;
    let from = if d > 0.0 { rate[0] } else { rate[1] };
    let p = libm::ceil((from - c) / d);
    if !(p >= i as f64 && p < k as f64) {
        return None;
    }
    Some(p as usize)
}

/// Whether `code` pins the rate row alone.
/// One row pinned ([`encode_pin`]'s codes).
fn is_single_pin(code: u8) -> bool {
    (1..=6).contains(&code)
}

fn is_rate_pin(code: u8) -> bool {
    code == encode_pin(RATE, false) || code == encode_pin(RATE, true)
}

fn encode_pin(class: usize, upper: bool) -> u8 {
    1 + 2 * class as u8 + u8::from(upper)
}

fn encode_rows(rows: [Option<(usize, bool)>; 2]) -> u8 {
    match rows {
        [None, None] => 0,
        [Some((c, up)), None] | [None, Some((c, up))] => 1 + 2 * c as u8 + u8::from(up),
        [Some(a), Some(b)] => {
            let (r, v) = if a.0 == RATE { (a, b) } else { (b, a) };
            7 + 2 * u8::from(r.1) + u8::from(v.1)
        }
    }
}

fn decode(code: u8, lo: &[f64; CLASSES], hi: &[f64; CLASSES]) -> Stage {
    let side = |c: usize, upper: bool| if upper { hi[c] } else { lo[c] };
    match code {
        0 => Stage::Free,
        1..=6 => {
            let class = usize::from((code - 1) / 2);
            let upper = (code - 1) % 2 == 1;
            Stage::Pinned {
                class,
                bound: side(class, upper),
                upper,
            }
        }
        _ => {
            let bits = code.saturating_sub(7);
            let (rate_upper, velocity_upper) = (bits & 2 != 0, bits & 1 != 0);
            Stage::Double {
                rate: side(RATE, rate_upper),
                rate_upper,
                velocity: side(VELOCITY, velocity_upper),
                velocity_upper,
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::qp::{AxisLimits, Weights};

    /// A ball falling onto a plate at rest, planned over `t` stages of 1 ms.
    fn fall(t: usize) -> ([f64; 400], [f64; 400]) {
        let (mut vo, mut po) = ([0.0; 400], [0.0; 400]);
        for k in 0..t {
            let time = (k + 1) as f64 * 1e-3;
            vo[k] = -9.81 * k as f64 * 1e-3;
            po[k] = 0.8 - 0.5 * 9.81 * time * time;
        }
        (vo, po)
    }

    /// The first stages' multipliers from the cost-to-go of the rest are the whole sweep's:
    /// the prefix search checks the same conditions as the full check, on fewer stages.
    #[test]
    fn the_prefix_check_recovers_the_full_checks_multipliers() {
        let t = 380;
        let config = AxisConfig {
            weights: Weights::PAPER_Z,
            limits: AxisLimits {
                position_min: 0.15,
                position_max: 0.9,
                velocity_max: 1.0,
                acceleration_max: 6.0,
            },
            dt: 1e-3,
        };
        let (vo, po) = fall(t);
        let data = AxisData {
            position: 0.5,
            velocity: 0.0,
            object_velocity: &vo[..t],
            object_position: &po[..t],
        };
        let mut state = AxisState::<400>::new(config, Settings::default()).unwrap();
        let mut ws = Workspace::new();
        assert!(state.solve(&data, &mut ws).status.is_solved());
        for k in 0..t {
            ws.modes[k] = state.guess(k);
        }
        let active = (0..RAMP_WINDOW).filter(|&k| ws.modes[k] != 0).count();
        assert!(active > 0, "the plan's start is on a bound");

        // The full check at the solution: no change.
        assert!(state.polish_laws(&data, t, CostToGo::ZERO, &mut ws));
        let (mut p, mut v) = (data.position, data.velocity);
        for k in 0..t {
            let [kp, kv, kap] = [ws.scratch[0][k], ws.scratch[1][k], ws.scratch[2][k]];
            let u = kp * p + kv * v + kap;
            p += 1e-3 * u;
            v = u;
            ws.kappa[k] = u;
        }
        ws.polish_end = p;
        let tail = ws.tail;
        assert!(matches!(
            state.polish_check(&data, &mut ws, t, None),
            PolishCheck::Accept { .. }
        ));
        let full: [[f64; RAMP_WINDOW]; CLASSES] =
            core::array::from_fn(|c| core::array::from_fn(|k| ws.scratch[c][k]));

        // The first stages alone, against the rest's cost-to-go.
        assert!(state.polish_laws(&data, RAMP_WINDOW, tail, &mut ws));
        let (mut p, mut v) = (data.position, data.velocity);
        for k in 0..RAMP_WINDOW {
            let u = ws.scratch[0][k] * p + ws.scratch[1][k] * v + ws.scratch[2][k];
            p += 1e-3 * u;
            v = u;
            ws.kappa[k] = u;
        }
        let costate = tail.gradient(p, v);
        assert!(matches!(
            state.polish_check(&data, &mut ws, RAMP_WINDOW, Some((p, costate))),
            PolishCheck::Accept { .. }
        ));
        for c in 0..CLASSES {
            for k in 0..RAMP_WINDOW {
                let (a, b) = (full[c][k], ws.scratch[c][k]);
                assert!(
                    (a - b).abs() <= 1e-9 * (1.0 + a.abs()),
                    "row {c} of stage {k}: {b} from the cost-to-go, {a} from the whole sweep"
                );
            }
        }
    }

    /// The empty working set's check decides as the full one: over seeded held and tracking
    /// axes, some within their bounds and some driven past them, it accepts exactly where the
    /// full check does, with the same figures and gradient scale, and otherwise leaves the
    /// decision to it (which then corrects the working set).
    #[test]
    fn the_free_check_decides_as_the_full_check() {
        let mut seed = 0x2545_f491_4f6c_dd1d_u64;
        let mut uniform = move || {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed >> 11) as f64 / (1u64 << 53) as f64
        };
        let (mut accepted, mut left) = (0, 0);
        for case in 0..300 {
            let t = 20 + (uniform() * 380.0) as usize;
            let config = AxisConfig {
                weights: Weights::PAPER_XY,
                limits: AxisLimits {
                    position_min: -0.5 - uniform(),
                    position_max: 0.5 + uniform(),
                    velocity_max: 0.2 + 2.0 * uniform(),
                    acceleration_max: 1.0 + 20.0 * uniform(),
                },
                dt: if case % 2 == 0 { 1e-3 } else { 4e-3 },
            };
            // Held (zero reference) or tracking a drifting point; the state near rest or not.
            let scale = if case % 3 == 0 { 0.0 } else { 0.3 * uniform() };
            let drift = uniform() - 0.5;
            let (mut vo, mut po) = ([0.0; 400], [0.0; 400]);
            for k in 0..t {
                vo[k] = scale * drift;
                po[k] = scale * (1.0 + drift * k as f64 * config.dt);
            }
            let moving = if case % 4 == 0 { 1.0 } else { 1e-3 };
            let data = AxisData {
                position: moving * (uniform() - 0.5),
                velocity: moving * (uniform() - 0.5),
                object_velocity: &vo[..t],
                object_position: &po[..t],
            };
            let mut state = AxisState::<400>::new(config, Settings::default()).unwrap();
            state.horizon = t;
            let mut ws = Workspace::new();
            ws.modes[..t].fill(0);
            assert!(state.polish_solve(&data, &mut ws), "case {case}");
            let mut full_ws = ws.clone();
            let full = state.clone().polish_check(&data, &mut full_ws, t, None);
            match (state.free_check(&data, &mut ws), full) {
                (
                    Some(PolishCheck::Accept { viol, dual }),
                    PolishCheck::Accept {
                        viol: full_viol,
                        dual: full_dual,
                    },
                ) => {
                    assert_eq!((viol, dual), (full_viol, full_dual), "case {case}");
                    assert_eq!(ws.dual_scale, full_ws.dual_scale, "case {case}");
                    accepted += 1;
                }
                (None, PolishCheck::Changed) => left += 1,
                (free, _) => panic!(
                    "case {case}: the free check {} where the full one does not",
                    if free.is_some() { "accepts" } else { "defers" }
                ),
            }
        }
        assert!(
            accepted >= 30 && left >= 30,
            "{accepted} accepted, {left} left"
        );
    }
}
