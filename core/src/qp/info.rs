//! What a solve reports.

use crate::error::InputError;

/// Outcome of a solve (run-time status, never an `Err`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub enum Status {
    /// No solve has run yet.
    #[default]
    Unsolved,
    /// Converged: primal and dual residuals within tolerance (polished or not, see
    /// [`Info::polish`]).
    Solved,
    /// The iteration cap or the work budget ([`super::Settings::work_budget`]) was reached; the solution is the last iterate made feasible for the
    /// rate and velocity bounds (position bounds best effort, see [`Info::prim_res`]).
    MaxIterations,
    /// A certificate of primal infeasibility was found: no plan satisfies all bounds (e.g. a
    /// position bound the acceleration limit cannot respect in time). The solution is the
    /// bound-respecting rollout of the last iterate.
    PrimalInfeasible,
    /// The problem data held NaN, infinity or inconsistent sizes; nothing was solved and the
    /// previous solution was kept (and is not valid for this data).
    InvalidInput(InputError),
    /// The iterates stopped being finite (cannot happen on validated data; kept as a guard).
    /// The solver was reset to a cold start.
    NumericalError,
}

impl Status {
    /// `true` for [`Status::Solved`].
    pub fn is_solved(&self) -> bool {
        matches!(self, Self::Solved)
    }
}

/// Outcome of solution polishing.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PolishStatus {
    /// Polishing was off or never reached.
    #[default]
    NotAttempted,
    /// A polish passed the optimality checks; the solution is exact up to rounding.
    Success,
    /// Every polish attempted was rejected (wrong active set); the solution is the ADMM
    /// iterate.
    Failed,
}

/// Report of one solve.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Info {
    /// Status.
    pub status: Status,
    /// ADMM iterations run.
    pub iterations: u32,
    /// Primal residual ‖Ax − z‖∞ of the returned solution (constraint violation for a polished
    /// or projected one).
    pub prim_res: f64,
    /// Dual residual ‖Px + q + Aᵀy‖∞ of the returned solution; ∞ (not evaluated) for a solve
    /// without work ([`super::AxisState::set_work_budget`] 0).
    pub dual_res: f64,
    /// ρ refactorisations done in this solve.
    pub rho_updates: u32,
    /// Polishing outcome.
    pub polish: PolishStatus,
    /// Polishes attempted (each costs about two iterations).
    pub polish_attempts: u32,
    /// Objective of the returned solution, [`super::objective`] (eq. 5, constants included);
    /// `None` where [`super::Settings::objective`] is off.
    pub objective: Option<f64>,
    /// Work done, in the iteration equivalents of [`super::Settings::work_budget`].
    pub work: u32,
}
