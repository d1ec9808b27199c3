//! Solver settings and setup errors.

use core::fmt;

use crate::error::{InputError, in_range, positive};

/// Step sizes ρ of the ADMM penalty, one per constraint class (per-row ρ, OSQP §5.2).
///
/// The classes differ by orders of magnitude in how often they are active and how stiff they
/// are: in a catching plan the acceleration (rate) rows are active over the first part of the
/// horizon, the velocity rows over the rest, and the workspace (position) rows almost never.
/// A single ρ must then be a poor compromise; see the module docs for what was measured.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rho {
    /// ρ of the rate rows `v_k − v_{k−1}` (m/s).
    pub rate: f64,
    /// ρ of the velocity rows `v_k` (m/s).
    pub velocity: f64,
    /// ρ of the position rows `p_k` (m).
    pub position: f64,
}

/// Measured, not assumed, on three sets (`Settings::default()` otherwise; iteration cap 400 in
/// the catches, 4000 on the random instances):
///
/// | ρ (rate, velocity, position) | cold first ticks of 12 varied catches: iterations (max) | 500 random instances: converged | 6 noisy 27 cm catches: unconverged solves, cold iterations |
/// |---|---|---|---|
/// | 10, 1, 0.001 | 2120 (150) | 476 | 0, 800 |
/// | **300, 0.1, 0.01** | 1100 (80) | 488 | 0, 375 |
/// | 1000, 1, 0.01 | 955 (90) | 478 | 0, 340 |
/// | 3000, 0.1, 0.01 | 825 (70) | 492 | 1, 310 |
///
/// The rate rows (m/s per step, bounds of a few mm/s) want a stiff penalty, the velocity rows a
/// soft one; the stiffest choice left a warm solve unconverged, so the default is the second.
impl Default for Rho {
    fn default() -> Self {
        Self {
            rate: 300.0,
            velocity: 0.1,
            position: 1e-2,
        }
    }
}

impl Rho {
    /// The three values as an array, in row-class order (rate, velocity, position).
    pub fn as_array(&self) -> [f64; 3] {
        [self.rate, self.velocity, self.position]
    }

    /// From an array in row-class order.
    pub fn from_array(a: [f64; 3]) -> Self {
        Self {
            rate: a[0],
            velocity: a[1],
            position: a[2],
        }
    }
}

/// How ρ adapts during a solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum AdaptiveRho {
    /// ρ stays at its current value.
    Off,
    /// OSQP's rule (Stellato et al. 2020, §5.2), per class: every `interval` iterations each
    /// class's ρ is scaled by √(relative primal residual of the class / relative dual
    /// residual), and the factorisation is redone if some class changes by more than a factor
    /// `tolerance`, at most `max_updates` times per solve (each update costs one Riccati
    /// recursion, so the cap bounds the work).
    Balanced {
        /// Iterations between adaptation checks.
        interval: u32,
        /// Smallest change factor worth a refactorisation.
        tolerance: f64,
        /// Refactorisations allowed per solve.
        max_updates: u32,
    },
}

/// When solution polishing (OSQP §5.4) is attempted.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Polish {
    /// Never: the answer is the ADMM iterate.
    Off,
    /// After ADMM has converged, as in OSQP.
    AtTermination,
    /// Before the first iteration (on the warm-start active set, unless the warm start is an
    /// unconverged iterate: the last solve ended at the iteration cap or the work budget),
    /// then whenever ADMM's active-set guess has stayed the same over a check interval and
    /// was not polished yet, and at convergence; the solve ends at the first polish that
    /// passes the optimality checks.
    Eager,
}

/// Settings of the ADMM solver. Validated once by [`Settings::validate`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Settings {
    /// Initial per-class ρ.
    pub rho: Rho,
    /// Bounds every adapted ρ stays within.
    pub rho_min: f64,
    /// Bounds every adapted ρ stays within.
    pub rho_max: f64,
    /// ρ adaptation rule.
    pub adaptive_rho: AdaptiveRho,
    /// ρ of a row away from its bound, as a fraction of its class's ρ. OSQP gives rows that
    /// cannot be active ρ_min; rows that are merely inactive now get this fraction, and are
    /// switched back to the full ρ when their slack reaches a bound (checked at every
    /// termination check; the Riccati gains are rebuilt then, ≈ 20·T flops).
    pub rho_inactive_ratio: f64,
    /// Proximal weight σ > 0 on x (OSQP default 1e-6).
    pub sigma: f64,
    /// Over-relaxation α ∈ (0, 2) (OSQP default 1.6).
    pub relaxation: f64,
    /// Absolute tolerance on the primal and dual residuals.
    pub eps_abs: f64,
    /// Relative tolerance on the primal and dual residuals.
    pub eps_rel: f64,
    /// Tolerance of the primal infeasibility certificate.
    pub eps_prim_inf: f64,
    /// Hard cap on ADMM iterations per solve.
    pub max_iter: u32,
    /// Iterations between termination checks (each costs about one iteration).
    pub check_interval: u32,
    /// Polishing policy.
    pub polish: Polish,
    /// Check first whether the warm start already meets the termination criteria, and return
    /// it if it does (one residual evaluation, 1 work unit; [`super::Status::Solved`] with
    /// [`super::PolishStatus::NotAttempted`]). In a receding horizon whose new problem is the
    /// tail of the last one (the same object estimate, the state reached as planned, the same
    /// bounds), the shifted solution is still optimal (Bellman), so the solve costs two sweeps
    /// instead of a polish round. Default `true`.
    pub warm_check: bool,
    /// Evaluate the returned solution's objective into [`super::Info::objective`]: one more
    /// sweep over the horizon where the solve ends without one (a kept tail, ADMM), about as
    /// long as the O(1) bound of a kept tail's optimality. With `false` it is `None` and
    /// [`super::objective`] computes it from the solution when wanted. Default `true`; the
    /// planner, which never reads it, turns it off ([`crate::plan::PlannerConfig`]).
    pub objective: bool,
    /// Active-set correction rounds per polish (1 is OSQP's single polish); a solve from a cold
    /// start polishes at most 8 rounds at a time. Default 12.
    pub polish_rounds: u32,
    /// Cap on the work of one solve, in iteration equivalents: an ADMM iteration or a
    /// termination check counts 1, a polish round 2 (≈ 100·T flops against ≈ 50·T; a ρ
    /// refactorisation, ≈ 20·T, rides on the check that triggers it). `max_iter` and
    /// `polish_rounds` bound the iterations and the rounds of one polish, but not how often a
    /// solve polishes; this bounds the whole solve, so its time is at most
    /// `work_budget` × (the cost of one unit at horizon T) whatever the data. When it runs
    /// out the solve ends as at the iteration cap ([`super::Status::MaxIterations`], the
    /// iterate made bound-respecting), and a receding-horizon caller continues from that
    /// iterate at its next solve. Default `u32::MAX` (no cap beyond the other two).
    pub work_budget: u32,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            rho: Rho::default(),
            rho_min: 1e-6,
            rho_max: 1e6,
            adaptive_rho: AdaptiveRho::Balanced {
                interval: 25,
                tolerance: 5.0,
                max_updates: 16,
            },
            rho_inactive_ratio: 1e-3,
            sigma: 1e-6,
            relaxation: 1.6,
            eps_abs: 1e-6,
            eps_rel: 1e-6,
            eps_prim_inf: 1e-6,
            max_iter: 400,
            check_interval: 5,
            polish: Polish::Eager,
            warm_check: true,
            objective: true,
            polish_rounds: 12,
            work_budget: u32::MAX,
        }
    }
}

/// Errors in the solver settings or in the problem's configuration: fixed once, before any
/// solve, and each names the field.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum SetupError {
    /// A field is NaN, infinite, or outside its range.
    Invalid(InputError),
    /// γ > β makes the velocity-matching cost non-convex (the −γ‖p‖² term outweighs β‖p‖²).
    NonConvex {
        /// The configured γ.
        gamma: f64,
        /// The configured β.
        beta: f64,
    },
    /// A bound's lower end is not below its upper end.
    EmptyBounds {
        /// The field holding the lower end.
        field: &'static str,
    },
    /// The horizon capacity must be at least one step.
    ZeroCapacity,
}

impl From<InputError> for SetupError {
    fn from(e: InputError) -> Self {
        Self::Invalid(e)
    }
}

impl fmt::Display for SetupError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Invalid(e) => e.fmt(f),
            Self::NonConvex { gamma, beta } => write!(
                f,
                "`weights.gamma` = {gamma} exceeds `weights.beta` = {beta}: the problem is non-convex"
            ),
            Self::EmptyBounds { field } => write!(f, "`{field}` is not below its upper bound"),
            Self::ZeroCapacity => f.write_str("the horizon capacity must be at least one step"),
        }
    }
}

impl core::error::Error for SetupError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Invalid(e) => Some(e),
            _ => None,
        }
    }
}

impl Settings {
    /// Checks every field.
    pub fn validate(&self) -> Result<(), SetupError> {
        positive("settings.rho.rate", self.rho.rate)?;
        positive("settings.rho.velocity", self.rho.velocity)?;
        positive("settings.rho.position", self.rho.position)?;
        positive("settings.rho_min", self.rho_min)?;
        positive("settings.rho_max", self.rho_max)?;
        if self.rho_min > self.rho_max {
            return Err(SetupError::EmptyBounds {
                field: "settings.rho_min",
            });
        }
        for (field, r) in [
            ("settings.rho.rate", self.rho.rate),
            ("settings.rho.velocity", self.rho.velocity),
            ("settings.rho.position", self.rho.position),
        ] {
            in_range(field, r, self.rho_min, self.rho_max)?;
        }
        in_range(
            "settings.rho_inactive_ratio",
            self.rho_inactive_ratio,
            1e-9,
            1.0,
        )?;
        positive("settings.sigma", self.sigma)?;
        in_range("settings.relaxation", self.relaxation, 1e-3, 2.0 - 1e-3)?;
        in_range("settings.eps_abs", self.eps_abs, 0.0, 1.0)?;
        in_range("settings.eps_rel", self.eps_rel, 0.0, 1.0)?;
        positive("settings.eps_prim_inf", self.eps_prim_inf)?;
        if self.eps_abs == 0.0 && self.eps_rel == 0.0 {
            return Err(InputError::NotPositive {
                field: "settings.eps_abs",
                value: 0.0,
            }
            .into());
        }
        if self.max_iter == 0 {
            return Err(InputError::NotPositive {
                field: "settings.max_iter",
                value: 0.0,
            }
            .into());
        }
        if self.polish_rounds == 0 {
            return Err(InputError::NotPositive {
                field: "settings.polish_rounds",
                value: 0.0,
            }
            .into());
        }
        if self.work_budget == 0 {
            return Err(InputError::NotPositive {
                field: "settings.work_budget",
                value: 0.0,
            }
            .into());
        }
        if self.check_interval == 0 {
            return Err(InputError::NotPositive {
                field: "settings.check_interval",
                value: 0.0,
            }
            .into());
        }
        if let AdaptiveRho::Balanced {
            interval,
            tolerance,
            ..
        } = self.adaptive_rho
        {
            if interval == 0 {
                return Err(InputError::NotPositive {
                    field: "settings.adaptive_rho.interval",
                    value: 0.0,
                }
                .into());
            }
            in_range("settings.adaptive_rho.tolerance", tolerance, 1.0, f64::MAX)?;
        }
        Ok(())
    }
}
