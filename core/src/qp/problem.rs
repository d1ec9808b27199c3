//! The per-axis velocity-matching problem (paper eq. 5, DESIGN §4).

use crate::error::{InputError, all_finite_slice, finite, non_negative, positive};

use super::settings::SetupError;

/// Cost weights of eq. (5).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Weights {
    /// α > 0: velocity matching, weight on (v_k − v_o,k)².
    pub alpha: f64,
    /// β ≥ 0: position tracking, weight on (p_k − p_o,k)².
    pub beta: f64,
    /// 0 ≤ γ ≤ β: height reward, weight on −p_k² (the paper applies it to z only).
    pub gamma: f64,
}

impl Weights {
    /// The paper's weights for the vertical axis: α = 0.15, β = 1, γ = 1.
    pub const PAPER_Z: Self = Self {
        alpha: 0.15,
        beta: 1.0,
        gamma: 1.0,
    };
    /// The paper's weights for the other axes: α = 0.15, β = 1, γ = 0.
    pub const PAPER_XY: Self = Self {
        alpha: 0.15,
        beta: 1.0,
        gamma: 0.0,
    };
}

/// Bounds of one axis.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisLimits {
    /// Lowest admissible position p_min (m or rad), in the base frame.
    pub position_min: f64,
    /// Highest admissible position p_max.
    pub position_max: f64,
    /// Velocity bound |v_k| ≤ v_max (m/s or rad/s).
    pub velocity_max: f64,
    /// Acceleration bound |v_k − v_{k−1}| ≤ Δt·a_max (m/s² or rad/s²).
    pub acceleration_max: f64,
}

/// Everything about one axis that is fixed between solves.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisConfig {
    /// Cost weights.
    pub weights: Weights,
    /// Bounds.
    pub limits: AxisLimits,
    /// Planner step Δt, s.
    pub dt: f64,
}

impl AxisConfig {
    /// Checks the configuration: α > 0, 0 ≤ γ ≤ β, Δt > 0, positive limits, p_min < p_max.
    pub fn validate(&self) -> Result<(), SetupError> {
        let w = &self.weights;
        positive("weights.alpha", w.alpha)?;
        non_negative("weights.beta", w.beta)?;
        non_negative("weights.gamma", w.gamma)?;
        if w.gamma > w.beta {
            return Err(SetupError::NonConvex {
                gamma: w.gamma,
                beta: w.beta,
            });
        }
        positive("dt", self.dt)?;
        let l = &self.limits;
        finite("limits.position_min", l.position_min)?;
        finite("limits.position_max", l.position_max)?;
        if l.position_min >= l.position_max {
            return Err(SetupError::EmptyBounds {
                field: "limits.position_min",
            });
        }
        positive("limits.velocity_max", l.velocity_max)?;
        positive("limits.acceleration_max", l.acceleration_max)?;
        Ok(())
    }
}

/// The data of one solve: the measured state and the predicted object trajectory.
///
/// The horizon length T is `object_velocity.len()`; the decision variables are the velocities
/// v_0 … v_{T−1} and the positions are p_k = p_now + Δt Σ_{j<k} v_j for k = 1 … T.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisData<'a> {
    /// Measured position p_now (m or rad).
    pub position: f64,
    /// Measured velocity v_now = v_{−1} (m/s or rad/s), the start of the rate constraint.
    pub velocity: f64,
    /// Object velocity v_o,k at step k = 0 … T−1.
    pub object_velocity: &'a [f64],
    /// Object position p_o,k+1 at step k + 1, for k = 0 … T−1 (same length).
    pub object_position: &'a [f64],
}

impl AxisData<'_> {
    /// The horizon length T.
    pub fn horizon(&self) -> usize {
        self.object_velocity.len()
    }

    /// Checks finiteness and sizes against a capacity `n`.
    pub fn validate(&self, n: usize) -> Result<(), InputError> {
        finite("data.position", self.position)?;
        finite("data.velocity", self.velocity)?;
        let t = self.object_velocity.len();
        if self.object_position.len() != t {
            return Err(InputError::Malformed {
                field: "data.object_position",
                reason: "length differs from data.object_velocity",
            });
        }
        if t == 0 || t > n {
            return Err(InputError::OutOfRange {
                field: "data.object_velocity",
                value: t as f64,
                min: 1.0,
                max: n as f64,
            });
        }
        all_finite_slice("data.object_velocity", self.object_velocity)?;
        all_finite_slice("data.object_position", self.object_position)?;
        Ok(())
    }
}

/// Row classes of the constraint matrix, in storage order.
pub const RATE: usize = 0;
/// Velocity rows.
pub const VELOCITY: usize = 1;
/// Position rows.
pub const POSITION: usize = 2;

impl AxisConfig {
    /// Lower and upper bound of each row class (rate, velocity, position).
    pub fn bounds(&self) -> ([f64; 3], [f64; 3]) {
        let l = &self.limits;
        let da = self.dt * l.acceleration_max;
        (
            [-da, -l.velocity_max, l.position_min],
            [da, l.velocity_max, l.position_max],
        )
    }
}

/// The cost of eq. (5) for velocities `v` (constants included):
/// ½[α Σ(v_k − v_o,k)² + β Σ(p_k − p_o,k)² − γ Σ p_k²].
pub fn objective(config: &AxisConfig, data: &AxisData<'_>, v: &[f64]) -> f64 {
    let mut p = data.position;
    let mut cost = 0.0;
    for ((&vk, &vo), &po) in v.iter().zip(data.object_velocity).zip(data.object_position) {
        p += config.dt * vk;
        cost += stage_cost(&config.weights, vk, vo, p, po);
    }
    0.5 * cost
}

/// Twice stage k's term of [`objective`]: α(v − v_o)² + β(p − p_o)² − γp², with p = p_{k+1}.
/// The solver's sweeps that already walk the rollout add it up on the way.
#[inline(always)]
pub(crate) fn stage_cost(w: &Weights, v: f64, vo: f64, p: f64, po: f64) -> f64 {
    let (dv, dp) = (v - vo, p - po);
    w.alpha * dv * dv + w.beta * dp * dp - w.gamma * p * p
}
