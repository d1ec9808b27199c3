//! The linear-system step of the ADMM as a Riccati recursion, and the polishing solve.
//!
//! Both minimise a quadratic in the velocities v_0 … v_{T−1} whose Hessian, written densely,
//! would be T×T and full (positions are prefix sums of velocities). As a dynamic programme over
//! the state s_k = (p_k, v_{k−1}) with input v_k and dynamics p_{k+1} = p_k + Δt·v_k the same
//! minimisation costs O(T): a backward pass for the cost-to-go V_k(s) = ½sᵀP_k s − p_kᵀs and
//! a forward rollout.
//!
//! The ADMM step's matrix part (P_k and the gains, [`GainTable`]) depends only on the weights,
//! σ, Δt and the per-row ρ; its recursion costs about 20 flops per stage, less than one ADMM
//! iteration, so it is simply rerun at the start of each solve and whenever a ρ changes.

use super::problem::{AxisConfig, RATE, VELOCITY};

/// Riccati gains by stage k: `[1/H, K_p, K_v]`, so that the optimal velocity of stage k is
/// v_k = κ_k + K_p·p_k + K_v·v_{k−1}.
#[derive(Debug, Clone)]
pub(crate) struct GainTable<const N: usize> {
    pub(crate) gains: [[f64; 3]; N],
}

/// The quadratic coefficients of the ADMM x-step (OSQP's P + σI + AᵀRA) that do not depend
/// on the stage; the per-row ρ are added stage by stage.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StageWeights {
    /// Weight on v_k² without ρ: α + σ.
    pub(crate) c_v: f64,
    /// Weight on p_{k+1}² without ρ: β − γ.
    pub(crate) c_p: f64,
    /// Δt.
    pub(crate) dt: f64,
}

impl StageWeights {
    pub(crate) fn new(config: &AxisConfig, sigma: f64) -> Self {
        let w = &config.weights;
        Self {
            c_v: w.alpha + sigma,
            c_p: w.beta - w.gamma,
            dt: config.dt,
        }
    }
}

impl<const N: usize> GainTable<N> {
    pub(crate) const fn zeroed() -> Self {
        Self {
            gains: [[0.0; 3]; N],
        }
    }

    /// Runs the matrix Riccati recursion backwards over the `t` stages, with `rho(k)` the
    /// (rate, velocity, position) ρ of stage k's rows:
    /// P̃ = P_{k+1} + diag(c_p + ρ_p, 0); H = c_v + ρ_v + ρ_a + BᵀP̃B;
    /// G = (Δt P̃_pp + P̃_pv, −ρ_a); P_k = diag(P̃_pp, ρ_a) − GᵀG/H. About 20 flops per stage,
    /// less than one ADMM iteration, so it is rerun whenever a ρ changes.
    pub(crate) fn build(&mut self, sw: &StageWeights, t: usize, rho: impl Fn(usize) -> [f64; 3]) {
        let dt = sw.dt;
        let (mut p_pp, mut p_pv, mut p_vv) = (0.0, 0.0, 0.0);
        for (k, g) in self.gains.iter_mut().enumerate().take(t).rev() {
            let [rho_a, rho_v, rho_p] = rho(k);
            let t_pp = p_pp + sw.c_p + rho_p;
            let h = sw.c_v + rho_v + rho_a + dt * dt * t_pp + 2.0 * dt * p_pv + p_vv;
            let gp = dt * t_pp + p_pv;
            let inv_h = 1.0 / h;
            *g = [inv_h, -gp * inv_h, rho_a * inv_h];
            p_pp = t_pp - gp * gp * inv_h;
            p_pv = gp * rho_a * inv_h;
            p_vv = rho_a - rho_a * rho_a * inv_h;
        }
    }
}

/// How a stage is treated by the polishing solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Stage {
    /// No constraint active: v_k is free.
    Free,
    /// Row `class` is active at `bound`; `upper` tells which side.
    Pinned {
        class: usize,
        bound: f64,
        upper: bool,
    },
    /// Both the rate and the velocity row are active (a degenerate vertex: the end of an
    /// acceleration ramp that lands exactly on the velocity limit). Then v_k = `velocity` and
    /// v_{k−1} = `velocity − rate`: the earlier stages of the ramp are fixed back to the first
    /// free stage, which loses its freedom (a chain).
    Double {
        rate: f64,
        rate_upper: bool,
        velocity: f64,
        velocity_upper: bool,
    },
}

impl Stage {
    /// The affine law v_k = k_p·p_k + k_v·v_{k−1} + κ that the pinned row imposes.
    fn law(class: usize, bound: f64, dt: f64) -> (f64, f64, f64) {
        match class {
            RATE => (0.0, 1.0, bound),
            VELOCITY => (0.0, 0.0, bound),
            _ => (-1.0 / dt, 0.0, bound / dt), // p_{k+1} = p_k + Δt v_k = bound
        }
    }
}

/// The polishing solve's cost-to-go of the stages from some k on, as a function of the state
/// s = (p_k, v_{k−1}): V(s) = ½sᵀPs − qᵀs + const; and the velocity a chain through those
/// stages requires of v_{k−1} (see [`Stage::Double`]).
#[derive(Debug, Clone, Copy)]
pub(crate) struct CostToGo {
    pub(crate) p_pp: f64,
    pub(crate) p_pv: f64,
    pub(crate) p_vv: f64,
    pub(crate) q_p: f64,
    pub(crate) q_v: f64,
    pub(crate) required: Option<f64>,
}

impl CostToGo {
    /// No cost: past the horizon.
    pub(crate) const ZERO: Self = Self {
        p_pp: 0.0,
        p_pv: 0.0,
        p_vv: 0.0,
        q_p: 0.0,
        q_v: 0.0,
        required: None,
    };

    /// ∇V at (p, v): the costate of the state.
    pub(crate) fn gradient(&self, p: f64, v: f64) -> (f64, f64) {
        (
            self.p_pp * p + self.p_pv * v - self.q_p,
            self.p_pv * p + self.p_vv * v - self.q_v,
        )
    }
}

/// Exact equality-constrained LQR backward pass of the polishing step: for each stage k either
/// minimises over v_k (free) or applies the law of its pinned row. Writes the per-stage affine
/// laws v_k = kp[k]·p_k + kv[k]·v_{k−1} + kappa[k], and marks in `chain` the stages whose
/// velocity a [`Stage::Double`] further on fixes.
///
/// `stage(k)` gives the treatment of stage k; `vo`, `po` are the object data of the stages
/// solved, `0..vo.len()`; `tail` is the cost-to-go of the stages after them; `v_now` is
/// v_{−1}. The cost-to-go from stage `record` on is written to `recorded`. Returns `false` if
/// the active set is inconsistent (a chain runs into a stage whose velocity is already fixed
/// otherwise, or back to v_{−1} with another value).
#[allow(clippy::too_many_arguments)]
pub(crate) fn polish_backward(
    config: &AxisConfig,
    vo: &[f64],
    po: &[f64],
    v_now: f64,
    stage: impl Fn(usize) -> Stage,
    kp: &mut [f64],
    kv: &mut [f64],
    kappa: &mut [f64],
    chain: &mut [bool],
    tail: CostToGo,
    record: usize,
    recorded: &mut CostToGo,
) -> bool {
    // One length for every array, so the loop indexes them without checks.
    let n = vo.len();
    if po.len() < n || kp.len() < n || kv.len() < n || kappa.len() < n || chain.len() < n {
        return false;
    }
    let (po, kp, kv, kappa, chain) = (
        &po[..n],
        &mut kp[..n],
        &mut kv[..n],
        &mut kappa[..n],
        &mut chain[..n],
    );
    let tol = 1e-9 * (1.0 + v_now.abs());
    let mut consistent = true;
    let w = &config.weights;
    let dt = config.dt;
    let c_p = w.beta - w.gamma;
    let CostToGo {
        mut p_pp,
        mut p_pv,
        mut p_vv,
        mut q_p,
        mut q_v,
        // The velocity the current stage must take because of a Double further on.
        mut required,
    } = tail;
    for k in (0..n).rev() {
        // Fold in the position cost of p_{k+1}: ½c_p p² − βp_o p.
        let (t_pp, t_pv, t_vv) = (p_pp + c_p, p_pv, p_vv);
        let (tq_p, tq_v) = (q_p + w.beta * po[k], q_v);
        let g = w.alpha * vo[k];
        let st = stage(k);
        chain[k] = required.is_some();
        // The law of this stage, and what it requires of the previous stage's velocity.
        let pinned = match (required, st) {
            (Some(d), Stage::Free) => {
                required = None;
                Some((VELOCITY, d))
            }
            (
                Some(d),
                Stage::Pinned {
                    class: RATE, bound, ..
                },
            ) => {
                required = Some(d - bound);
                Some((VELOCITY, d))
            }
            (Some(d), Stage::Double { rate, velocity, .. }) => {
                consistent &= (d - velocity).abs() <= tol;
                required = Some(d - rate);
                Some((VELOCITY, d))
            }
            (Some(d), Stage::Pinned { class, bound, .. }) => {
                // A velocity fixed twice: consistent only if it is the same value.
                consistent &= class == VELOCITY && (d - bound).abs() <= tol;
                required = None;
                Some((VELOCITY, d))
            }
            (None, Stage::Double { rate, velocity, .. }) => {
                required = Some(velocity - rate);
                Some((VELOCITY, velocity))
            }
            (None, Stage::Pinned { class, bound, .. }) => Some((class, bound)),
            (None, Stage::Free) => None,
        };
        match pinned {
            None => {
                let h = w.alpha + dt * dt * t_pp + 2.0 * dt * t_pv + t_vv;
                let gp = dt * t_pp + t_pv;
                let r = g + dt * tq_p + tq_v;
                let inv_h = 1.0 / h;
                kp[k] = -gp * inv_h;
                kv[k] = 0.0;
                kappa[k] = r * inv_h;
                p_pp = t_pp - gp * gp * inv_h;
                p_pv = 0.0;
                p_vv = 0.0;
                q_p = tq_p - gp * kappa[k];
                q_v = 0.0;
            }
            // The velocity and rate laws in closed form: (k1, k2) = (0, 0) and (0, 1) in the
            // general update below.
            Some((VELOCITY, c)) => {
                kp[k] = 0.0;
                kv[k] = 0.0;
                kappa[k] = c;
                // s' = (p + Δt c, c): P = diag(P̃_pp, 0); q = (q̃_p − P̃_pp Δt c − P̃_pv c, 0).
                p_pp = t_pp;
                p_pv = 0.0;
                p_vv = 0.0;
                q_p = tq_p - (t_pp * (dt * c) + t_pv * c);
                q_v = 0.0;
            }
            Some((RATE, c)) => {
                kp[k] = 0.0;
                kv[k] = 1.0;
                kappa[k] = c;
                // s' = F s + f with F = [[1, Δt], [0, 1]], f = (Δt c, c).
                let m12 = t_pp * dt + t_pv;
                let m22 = t_pv * dt + t_vv;
                p_pp = t_pp;
                p_pv = m12;
                p_vv = w.alpha + dt * m12 + m22;
                let r1 = tq_p - (t_pp * (dt * c) + t_pv * c);
                let r2 = tq_v - (t_pv * (dt * c) + t_vv * c);
                q_p = r1;
                q_v = g - w.alpha * c + dt * r1 + r2;
            }
            Some((class, bound)) => {
                let (k1, k2, c) = Stage::law(class, bound, dt);
                kp[k] = k1;
                kv[k] = k2;
                kappa[k] = c;
                // s' = F s + f with F = A + B K = [[1 + Δt k1, Δt k2], [k1, k2]], f = (Δt c, c).
                let (f11, f12, f21, f22) = (1.0 + dt * k1, dt * k2, k1, k2);
                let (f1, f2) = (dt * c, c);
                // M = P̃ F.
                let m11 = t_pp * f11 + t_pv * f21;
                let m12 = t_pp * f12 + t_pv * f22;
                let m21 = t_pv * f11 + t_vv * f21;
                let m22 = t_pv * f12 + t_vv * f22;
                // P = α KᵀK + Fᵀ P̃ F.
                p_pp = w.alpha * k1 * k1 + f11 * m11 + f21 * m21;
                p_pv = w.alpha * k1 * k2 + f11 * m12 + f21 * m22;
                p_vv = w.alpha * k2 * k2 + f12 * m12 + f22 * m22;
                // p = (g − αc) K + Fᵀ (q̃ − P̃ f).
                let r1 = tq_p - (t_pp * f1 + t_pv * f2);
                let r2 = tq_v - (t_pv * f1 + t_vv * f2);
                let a = g - w.alpha * c;
                q_p = a * k1 + f11 * r1 + f21 * r2;
                q_v = a * k2 + f12 * r1 + f22 * r2;
            }
        }
        if k == record {
            *recorded = CostToGo {
                p_pp,
                p_pv,
                p_vv,
                q_p,
                q_v,
                required,
            };
        }
    }
    if let Some(d) = required {
        consistent &= (d - v_now).abs() <= tol;
    }
    consistent
}
