//! Pre-catch velocity matching: the bounded QP of the paper's eq. (5) and our OSQP-style ADMM
//! solver for it.
//!
//! # Formulation (DESIGN §4)
//! Per Cartesian axis, with decision variables the velocities v_0 … v_{T−1} over a horizon of
//! T steps of Δt and positions p_k = p_now + Δt Σ_{j<k} v_j (k = 1 … T):
//!
//! ```text
//! minimise    ½ [ α Σ_k (v_k − v_o,k)² + β Σ_k (p_k − p_o,k)² − γ Σ_k p_k² ]
//! subject to  p_min ≤ p_k ≤ p_max,   |v_k| ≤ v_max,   |v_k − v_{k−1}| ≤ Δt·a_max,   v_{−1} = v_now
//! ```
//!
//! In OSQP's form min ½xᵀPx + qᵀx s.t. l ≤ Ax ≤ u, x = v ∈ ℝᵀ and A stacks three row classes
//! of T rows each: rate (a difference operator), velocity (identity) and position (Δt times a
//! prefix sum). P = αI + (β − γ)Δt²SᵀS is dense, so it is never formed: every product with
//! P, A or Aᵀ is an O(T) recurrence, and OSQP's linear system (P + σI + AᵀRA)x̃ = b is solved
//! as an LQR problem over the state (p_k, v_{k−1}) by a Riccati recursion ([`riccati`]).
//! α > 0 and γ ≤ β make P positive definite: the problem is strictly convex, has a unique
//! solution, and is never dual infeasible, so no dual-infeasibility check is needed.
//!
//! # Algorithm
//! [`AxisState`] (in [`AxisSolver`] with a workspace of its own) runs OSQP's ADMM (Stellato et
//! al., *OSQP: an operator splitting solver for quadratic programs*, Math. Prog. Comp. 2020,
//! Algorithm 1): relaxation α_r = 1.6, proximal σ,
//! one ρ per row class adapted by OSQP's residual-balancing rule, termination on the primal
//! and dual residuals with absolute and relative tolerances, OSQP's primal infeasibility
//! certificate, warm start of (x, z, y), and a hard iteration cap. Polishing (OSQP §5.4) guesses
//! the active set from (z, y), solves the equality-constrained problem exactly — again a
//! Riccati recursion, with each active stage's velocity pinned by its row — recovers the
//! multipliers by a backward sweep, and accepts only a result that is primal feasible with
//! correctly signed multipliers. Because the optimum of the catching problem is fixed by its
//! active set (bang-bang: accelerate at the limit, then hold the velocity limit), a correct
//! guess gives the exact answer, and [`Polish::Eager`] tries the warm start's active set before
//! iterating at all.
//!
//! # Cost and memory
//! Per ADMM iteration, for each of the T stages: the backward pass ≈ 16 flops, the forward
//! rollout with the three row updates ≈ 35 flops (three divisions by ρ) — about 50·T flops,
//! 20 000 for T = 400. The Riccati gain rebuild (at the start of a solve and whenever a ρ or the
//! set of strongly weighted rows changes) ≈ 20·T, a termination check ≈ 30·T, one polish round
//! (exact solve, multiplier sweep, active-set check) ≈ 100·T. A solve costs at most
//! `max_iter` iterations, `max_iter / check_interval` checks and `polish_rounds` rounds per
//! polish attempt: bounded, whatever the data. [`Settings::work_budget`] bounds the whole solve
//! in one number (iterations, checks and polish rounds together), which is what a hard
//! real-time caller needs: it caps the solve's time at the budget times the cost of one unit
//! (≈ 1.5 µs at T = 100 on the development machine), and a receding-horizon caller continues
//! from the unconverged iterate at its next solve: ADMM from its iterate, or the polish's
//! active-set rounds from the working set the budget stopped them in.
//!
//! Memory is fixed by the capacity N. What carries from one solve to the next
//! ([`AxisState`]: the velocities, one number s = z + y/ρ per row for the slack and dual
//! iterates, the active rows) is 4·N doubles and N bytes per axis, 16.9 KiB for N = 512; a
//! solve's scratch ([`Workspace`]: the gains, the x-step's terms, the polish's arrays) is 7·N
//! doubles and 2·N bytes, 29 KiB, lent by the caller, so the six axes of a
//! [`crate::plan::Planner`], which solve one after another, share one: 159.6 KiB for N = 512
//! with the object arrays. [`AxisSolver`] is one axis with a workspace of its own.
//!
//! # What was measured (`cargo run --release -p softcatch-benches --bin qp-peers`)
//! On the closed-loop catch of DESIGN §4 (six axes per tick, horizon to the floor) no tick needs
//! an ADMM iteration: the warm start's active set, corrected by at most a few polish rounds, is
//! the exact optimum (max |Δv| against tight Clarabel ≈ 1e-8 nominal, ≈ 2e-5 with a noisy object
//! estimate). The vertical axis, whose position enters the cost linearly (β = γ), starts each
//! new problem from its exact optimum without the position bounds, a chain projection solved by
//! dynamic programming in O(T) (`chain`): one polish round confirms it, cold as well (the
//! object-following rollout's active set took 50–100 ADMM iterations or a cycling polish).
//! ADMM remains the fallback (other weights, binding position bounds, rounds that do not
//! settle). A single ρ with OSQP's rule converged slowly; per-class ρ balanced by that rule, and
//! per-row ρ (a row away from its bound gets 1e-3 of its class's ρ), took 500 random instances
//! from 122 unconverged within 4000 iterations to 12 (with the measured default ρ of [`Rho`]).
//!
//! [`riccati`]: self#formulation-design-4

// The kernels walk several arrays in lock step by stage index k and row class c; index loops
// say that more plainly than zipped iterators (STYLE.md, convention 1).
#![allow(clippy::needless_range_loop)]

mod chain;
mod info;
mod problem;
mod riccati;
mod settings;
mod solver;

pub use info::{Info, PolishStatus, Status};
pub use problem::{AxisConfig, AxisData, AxisLimits, POSITION, RATE, VELOCITY, Weights, objective};
pub use settings::{AdaptiveRho, Polish, Rho, Settings, SetupError};
pub(crate) use solver::fmax;
pub use solver::{AxisSolver, AxisState, Workspace};
