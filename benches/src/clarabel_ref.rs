//! The velocity-matching QP of one axis solved by Clarabel, the interior-point reference.
//!
//! Clarabel gets the sparse state-space form — variables (v_0 … v_{T−1}, p_1 … p_T), the
//! dynamics p_{k+1} = p_k + Δt·v_k as equality rows, every bound as an inequality row — whose
//! KKT system is banded, rather than the dense condensed form our solver works on implicitly.
//! It is an independent formulation of the same problem, which is what a cross-check needs.
#![allow(non_snake_case)]

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, NonnegativeConeT,
    SolverStatus, SupportedConeT, ZeroConeT,
};
use softcatch_core::qp::{AxisConfig, AxisData};

/// How tightly Clarabel solves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Accuracy {
    /// Clarabel's defaults (gap and feasibility 1e-8): the configuration a user would race.
    Default,
    /// Gap and feasibility tolerances 1e-11: the reference for cross-checks.
    Tight,
}

/// Clarabel's answer.
#[derive(Debug, Clone)]
pub struct Reference {
    /// Clarabel's status.
    pub status: SolverStatus,
    /// Planned velocities v_0 … v_{T−1}.
    pub velocities: Vec<f64>,
    /// Multipliers of the inequality rows, in the order the rows were built (see
    /// [`solve_axis`]).
    pub inequality_duals: Vec<f64>,
    /// Clarabel's own solve time, s.
    pub solve_time: f64,
    /// Interior-point iterations.
    pub iterations: u32,
}

fn settings(acc: Accuracy) -> DefaultSettings<f64> {
    let mut b = DefaultSettingsBuilder::default();
    b.verbose(false).max_iter(400);
    if acc == Accuracy::Tight {
        b.tol_gap_abs(1e-11)
            .tol_gap_rel(1e-11)
            .tol_feas(1e-11)
            .tol_ktratio(1e-9);
    }
    // The builder only fails on inconsistent settings, which these are not.
    b.build().unwrap_or_default()
}

/// Solves one axis with Clarabel. Inequality rows, T each, in this order: v_k − v_{k−1} ≤ Δt a,
/// −(v_k − v_{k−1}) ≤ Δt a, v_k ≤ v_max, −v_k ≤ v_max, p_k ≤ p_max, −p_k ≤ −p_min.
pub fn solve_axis(config: &AxisConfig, data: &AxisData<'_>, acc: Accuracy) -> Reference {
    let t = data.horizon();
    let n = 2 * t; // v_k at k, p_{k+1} at t + k
    let w = &config.weights;
    let l = &config.limits;
    let dt = config.dt;

    // P (upper triangle; diagonal here) and q.
    let mut pi = Vec::with_capacity(n);
    let mut pv = Vec::with_capacity(n);
    for k in 0..t {
        pi.push(k);
        pv.push(w.alpha);
    }
    let c_p = w.beta - w.gamma;
    for k in 0..t {
        pi.push(t + k);
        pv.push(c_p);
    }
    let P = CscMatrix::new_from_triplets(n, n, pi.clone(), pi, pv);
    let mut q = vec![0.0; n];
    for k in 0..t {
        q[k] = -w.alpha * data.object_velocity[k];
        q[t + k] = -w.beta * data.object_position[k];
    }

    let (mut ri, mut ci, mut vals) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    let mut row = 0;
    let put = |r: usize,
               c: usize,
               v: f64,
               ri: &mut Vec<usize>,
               ci: &mut Vec<usize>,
               vals: &mut Vec<f64>| {
        ri.push(r);
        ci.push(c);
        vals.push(v);
    };
    // Dynamics: p_{k+1} − p_k − Δt v_k = 0 (p_0 = p_now moves to the right-hand side).
    for k in 0..t {
        put(row, t + k, 1.0, &mut ri, &mut ci, &mut vals);
        put(row, k, -dt, &mut ri, &mut ci, &mut vals);
        if k > 0 {
            put(row, t + k - 1, -1.0, &mut ri, &mut ci, &mut vals);
            b.push(0.0);
        } else {
            b.push(data.position);
        }
        row += 1;
    }
    let m_eq = row;
    let da = dt * l.acceleration_max;
    for sign in [1.0, -1.0] {
        for k in 0..t {
            put(row, k, sign, &mut ri, &mut ci, &mut vals);
            if k > 0 {
                put(row, k - 1, -sign, &mut ri, &mut ci, &mut vals);
                b.push(da);
            } else {
                b.push(da + sign * data.velocity);
            }
            row += 1;
        }
    }
    for sign in [1.0, -1.0] {
        for k in 0..t {
            put(row, k, sign, &mut ri, &mut ci, &mut vals);
            b.push(l.velocity_max);
            row += 1;
        }
    }
    for (sign, bound) in [(1.0, l.position_max), (-1.0, -l.position_min)] {
        for k in 0..t {
            put(row, t + k, sign, &mut ri, &mut ci, &mut vals);
            b.push(bound);
            row += 1;
        }
    }
    let A = CscMatrix::new_from_triplets(row, n, ri, ci, vals);
    let cones: [SupportedConeT<f64>; 2] = [ZeroConeT(m_eq), NonnegativeConeT(row - m_eq)];
    let solver = DefaultSolver::new(&P, &q, &A, &b, &cones, settings(acc));
    match solver {
        Ok(mut s) => {
            s.solve();
            Reference {
                status: s.solution.status,
                velocities: s.solution.x[..t].to_vec(),
                inequality_duals: s.solution.z[m_eq..].to_vec(),
                solve_time: s.solution.solve_time,
                iterations: s.solution.iterations,
            }
        }
        Err(_) => Reference {
            status: SolverStatus::Unsolved,
            velocities: vec![f64::NAN; t],
            inequality_duals: Vec::new(),
            solve_time: 0.0,
            iterations: 0,
        },
    }
}
