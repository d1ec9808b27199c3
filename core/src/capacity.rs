//! What a redundant 7-joint arm can do along a task direction at its current configuration.
//!
//! The velocity-matching planner needs the EE speed and acceleration the joint limits allow
//! (DESIGN §4): bounds taken from a Cartesian datasheet belong to a robot we don't have. With a
//! 6×7 Jacobian of full rank every joint rate that produces the task rate `r·d` is
//!
//! ```text
//! q̇(r, s) = r·a + s·n,   a = J⁺d = Jᵀ(JJᵀ)⁻¹d,   n ∈ ker J, |n| = 1
//! ```
//!
//! so the largest `r` whose `q̇` fits per-joint bounds `lower ≤ q̇ ≤ upper` is a linear programme
//! in two unknowns (r, s). [`capacity`] solves it exactly: for a fixed `r` each joint confines
//! `s` to an interval, and the intervals meet iff every lower end lies below every upper end —
//! 49 linear conditions on `r`, so the optimum is the smallest of their roots. The cost is fixed
//! (a 6×6 Cholesky and 7×7 divisions), whatever the data, which is what a 1 kHz loop needs.
//!
//! Using the null direction is what the redundancy buys: [`resolve`] distributes a twist over
//! the joints with the smallest peak ratio max_i |q̇_i|/limit_i (the same programme with
//! symmetric bounds, scaled), never more than the minimum-norm J⁺ẋ needs, often much less.
//! The same functions bound accelerations (q̈ against the joint acceleration limits, the
//! velocity-dependent J̇q̇ left to the margin the caller keeps).

#![allow(clippy::needless_range_loop)] // joint and axis loops over parallel arrays

use nalgebra::{Cholesky, SMatrix};

use crate::limits::RobotLimits;
use crate::types::{JOINTS, Matrix6x7, Vector6, Vector7};

/// Null-direction components below this magnitude leave `s` unconstrained by their joint.
const NULL_EPS: f64 = 1e-9;

/// Per-joint bounds on a joint rate (velocity, rad/s, or acceleration, rad/s²), with
/// `lower ≤ 0 ≤ upper`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct JointBounds {
    /// Lowest admissible rate per joint (≤ 0).
    pub lower: [f64; JOINTS],
    /// Highest admissible rate per joint (≥ 0).
    pub upper: [f64; JOINTS],
}

impl JointBounds {
    /// `±fraction·limit` per joint.
    pub fn symmetric(limit: &[f64; JOINTS], fraction: f64) -> Self {
        Self {
            lower: limit.map(|l| -fraction * l),
            upper: limit.map(|l| fraction * l),
        }
    }

    /// The bounds scaled by `fraction` (0–1).
    pub fn scaled(&self, fraction: f64) -> Self {
        Self {
            lower: self.lower.map(|l| l * fraction),
            upper: self.upper.map(|u| u * fraction),
        }
    }

    /// The limits of `limits` at joint positions `q`: the joint velocity limits there
    /// ([`RobotLimits::velocity_limits_at`]) and the acceleration limits.
    pub fn at(limits: &RobotLimits, q: &Vector7) -> (Self, Self) {
        let (lower, upper) = limits.velocity_limits_at(q);
        (
            Self { lower, upper },
            Self::symmetric(&limits.joint.ddq_max, 1.0),
        )
    }

    /// Bounds for a motion that shares the joints with others taking `usage` (either sign) and
    /// is followed by a joint-velocity `jump` (an impact) that must also fit: a joint loses
    /// |usage| on both sides, the jump's size on the side it pushes towards and `rebound` (0–1)
    /// of it on the other (an elastic joint's link swings back past its motor after the jump).
    /// No bound is cut below `floor` (0–1) of its size in `self`, so a forecast never freezes
    /// the arm.
    pub fn tightened(&self, usage: &Vector7, jump: &Vector7, rebound: f64, floor: f64) -> Self {
        let mut b = *self;
        for i in 0..JOINTS {
            let (u, d) = (libm::fabs(usage[i]), jump[i]);
            let (up, down) = (d.max(0.0), -d.min(0.0));
            b.upper[i] = (self.upper[i] - u - up - rebound * down).max(floor * self.upper[i]);
            b.lower[i] = (self.lower[i] + u + down + rebound * up).min(floor * self.lower[i]);
        }
        b
    }

    fn contains_zero(&self) -> bool {
        self.lower
            .iter()
            .zip(&self.upper)
            .all(|(l, u)| l.is_finite() && u.is_finite() && *l <= 0.0 && *u >= 0.0)
    }
}

/// The largest rate along a direction and the joint rates that achieve it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Capacity {
    /// Largest r ≥ 0 such that some joint rate within the bounds produces r·d.
    pub rate: f64,
    /// Joint rates producing `rate`·d within the bounds.
    pub joint_rates: Vector7,
    /// The joint whose bound stops the rate (0-based).
    pub binding_joint: usize,
}

/// The pseudo-inverse J⁺ = Jᵀ(JJᵀ)⁻¹ and the unit null direction n of a full-rank 6×7
/// Jacobian: factorised once per configuration and shared by every capacity and resolution
/// there (a 6×6 Cholesky; the rest are products).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Redundancy {
    pinv: SMatrix<f64, JOINTS, 6>,
    null: Vector7,
}

impl Redundancy {
    /// `None` where JJᵀ is not positive definite (a singular configuration) or `jacobian` is
    /// not finite.
    pub fn new(jacobian: &Matrix6x7) -> Option<Self> {
        if !jacobian.iter().all(|x| x.is_finite()) {
            return None;
        }
        let chol = Cholesky::new(jacobian * jacobian.transpose())?;
        let pinv = chol.solve(jacobian).transpose();
        // I − J⁺J = n·nᵀ: its largest diagonal entry n_i² picks a well-conditioned column.
        let projector = pinv * jacobian;
        let (mut best, mut best_value) = (0, f64::NEG_INFINITY);
        for i in 0..JOINTS {
            let d = 1.0 - projector[(i, i)];
            if d > best_value {
                (best, best_value) = (i, d);
            }
        }
        if best_value <= 1e-12 {
            return None;
        }
        let mut n = -projector.column(best).into_owned();
        n[best] += 1.0;
        let norm = n.norm();
        (norm > 0.0).then(|| Self {
            pinv,
            null: n / norm,
        })
    }

    /// J⁺ (7×6): column k the minimum-norm joint rates per unit rate along axis k.
    pub fn pseudo_inverse(&self) -> &SMatrix<f64, JOINTS, 6> {
        &self.pinv
    }

    /// The unit null direction n (J·n = 0).
    pub fn null_direction(&self) -> &Vector7 {
        &self.null
    }

    /// J⁺·`direction` and n; `None` for a non-finite direction.
    fn split(&self, direction: &Vector6) -> Option<(Vector7, Vector7)> {
        direction
            .iter()
            .all(|x| x.is_finite())
            .then(|| (self.pinv * direction, self.null))
    }
}

/// The largest rate r along `direction` (a twist direction, [linear; angular], any length) that
/// joint rates within `bounds` can produce at a configuration with `jacobian`, and those rates.
/// `None` at a singular configuration, for non-finite inputs, a zero direction, or bounds that
/// do not contain zero.
pub fn capacity(
    jacobian: &Matrix6x7,
    direction: &Vector6,
    bounds: &JointBounds,
) -> Option<Capacity> {
    Redundancy::new(jacobian)?.capacity(direction, bounds)
}

impl Redundancy {
    /// [`capacity`] at this configuration.
    pub fn capacity(&self, direction: &Vector6, bounds: &JointBounds) -> Option<Capacity> {
        if !bounds.contains_zero() || direction.norm_squared() == 0.0 {
            return None;
        }
        let (a, n) = self.split(direction)?;
        optimum(&a, &n, bounds)
    }

    /// The largest rate along `direction` that the minimum-norm joint rates J⁺·d allow within
    /// `bounds` (what [`Self::capacity`] improves on by the null direction); infinite if no
    /// joint moves.
    pub fn minimum_norm_rate(&self, direction: &Vector6, bounds: &JointBounds) -> f64 {
        let a = self.pinv * direction;
        (0..JOINTS)
            .map(|i| {
                let room = if a[i] > 0.0 {
                    bounds.upper[i]
                } else {
                    -bounds.lower[i]
                };
                if a[i] == 0.0 {
                    f64::INFINITY
                } else {
                    room / libm::fabs(a[i])
                }
            })
            .fold(f64::INFINITY, f64::min)
    }

    /// [`resolve`] at this configuration.
    pub fn resolve(&self, twist: &Vector6, limit: &[f64; JOINTS]) -> Option<Resolution> {
        let size = twist.norm();
        if size == 0.0 {
            return twist.iter().all(|x| x.is_finite()).then(|| Resolution {
                joint_rates: Vector7::zeros(),
                peak_ratio: 0.0,
            });
        }
        let c = self.capacity(&(twist / size), &JointBounds::symmetric(limit, 1.0))?;
        if c.rate <= 0.0 {
            return None;
        }
        let scale = size / c.rate;
        Some(Resolution {
            joint_rates: c.joint_rates * scale,
            peak_ratio: scale,
        })
    }
}

/// The two-variable programme: the largest r with `lower ≤ r·a + s·n ≤ upper` for some s.
fn optimum(a: &Vector7, n: &Vector7, bounds: &JointBounds) -> Option<Capacity> {
    // For a given r, joint i confines s to [α_i + β_i r, γ_i + δ_i r] (or bounds r directly
    // where n_i ≈ 0).
    let mut lo = [(0.0, 0.0); JOINTS];
    let mut hi = [(0.0, 0.0); JOINTS];
    let mut free = [false; JOINTS];
    let mut rate = f64::INFINITY;
    let mut binding = 0;
    for i in 0..JOINTS {
        let (l, u) = (bounds.lower[i], bounds.upper[i]);
        if libm::fabs(n[i]) < NULL_EPS {
            free[i] = true;
            let r = if a[i] > 0.0 {
                u / a[i]
            } else if a[i] < 0.0 {
                l / a[i]
            } else {
                f64::INFINITY
            };
            if r < rate {
                (rate, binding) = (r, i);
            }
            continue;
        }
        let (from, to) = if n[i] > 0.0 { (l, u) } else { (u, l) };
        lo[i] = (from / n[i], -a[i] / n[i]);
        hi[i] = (to / n[i], -a[i] / n[i]);
    }
    // Every lower end below every upper end: α_i + β_i r ≤ γ_j + δ_j r.
    for i in 0..JOINTS {
        if free[i] {
            continue;
        }
        for j in 0..JOINTS {
            if free[j] || i == j {
                continue;
            }
            let slope = lo[i].1 - hi[j].1;
            if slope > 0.0 {
                let r = (hi[j].0 - lo[i].0) / slope;
                if r < rate {
                    let binds = if libm::fabs(a[i]) > libm::fabs(a[j]) {
                        i
                    } else {
                        j
                    };
                    (rate, binding) = (r, binds);
                }
            }
        }
    }
    if !rate.is_finite() {
        return None;
    }
    let rate = rate.max(0.0);
    // The s interval at the optimum (a point unless the optimum is degenerate): its middle.
    let (mut s_lo, mut s_hi) = (f64::NEG_INFINITY, f64::INFINITY);
    for i in 0..JOINTS {
        if !free[i] {
            s_lo = s_lo.max(lo[i].0 + lo[i].1 * rate);
            s_hi = s_hi.min(hi[i].0 + hi[i].1 * rate);
        }
    }
    let s = if s_lo.is_finite() && s_hi.is_finite() {
        0.5 * (s_lo + s_hi)
    } else {
        0.0
    };
    Some(Capacity {
        rate,
        joint_rates: a * rate + n * s,
        binding_joint: binding,
    })
}

/// A twist resolved into joint rates with the smallest peak ratio to the limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Resolution {
    /// Joint rates q̇ with J·q̇ = the twist, rad/s.
    pub joint_rates: Vector7,
    /// max_i |q̇_i| / limit_i: above 1 the twist cannot be followed within the limits.
    pub peak_ratio: f64,
}

/// Resolves `twist` into the joint rates of smallest peak ratio to `limit` (per joint, > 0) at
/// a configuration with `jacobian`; `None` where [`capacity`] is.
pub fn resolve(jacobian: &Matrix6x7, twist: &Vector6, limit: &[f64; JOINTS]) -> Option<Resolution> {
    Redundancy::new(jacobian)?.resolve(twist, limit)
}

/// The default [`PlanBoundsConfig::impact_rebound`].
const REBOUND: f64 = 0.5;

/// How the joint limits are shared among the six planned axes (see [`plan_bounds`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanBoundsConfig {
    /// Fraction of each joint's velocity limit the plan may use, impact jump included.
    pub joint_speed_fraction: f64,
    /// Fraction of each joint's acceleration limit the plan may use.
    pub joint_acceleration_fraction: f64,
    /// Speed kept for each horizontal axis (x, y), m/s.
    pub lateral_speed: f64,
    /// Acceleration kept for each horizontal axis, m/s².
    pub lateral_acceleration: f64,
    /// Speed kept for each rotation axis, rad/s.
    pub angular_speed: f64,
    /// Acceleration kept for each rotation axis, rad/s².
    pub angular_acceleration: f64,
    /// No joint bound is cut below this fraction of itself by the reservations and the impact
    /// jump (0–1).
    pub floor: f64,
    /// Fraction (0–1) of the impact's joint-velocity jump also kept free on the side opposite
    /// to it: after the jump an elastic joint's link swings back past its motor, by about the
    /// jump's size less the joint's damping.
    pub impact_rebound: f64,
}

impl Default for PlanBoundsConfig {
    /// 75 % of the joint velocity limits, 100 % of the joint acceleration limits; 0.2 m/s and
    /// 2 m/s² kept for each horizontal axis, 0.3 rad/s and 3 rad/s² for each rotation; no
    /// joint bound cut below 20 %.
    fn default() -> Self {
        Self {
            joint_speed_fraction: 0.75,
            joint_acceleration_fraction: 1.0,
            lateral_speed: 0.2,
            lateral_acceleration: 2.0,
            angular_speed: 0.3,
            angular_acceleration: 3.0,
            floor: 0.2,
            impact_rebound: REBOUND,
        }
    }
}

impl PlanBoundsConfig {
    /// Checks every field; the error names the first bad one.
    pub fn validate(&self) -> Result<(), crate::InputError> {
        use crate::error::{in_range, non_negative};
        in_range(
            "plan_bounds.joint_speed_fraction",
            self.joint_speed_fraction,
            1e-3,
            1.0,
        )?;
        in_range(
            "plan_bounds.joint_acceleration_fraction",
            self.joint_acceleration_fraction,
            1e-3,
            1.0,
        )?;
        non_negative("plan_bounds.lateral_speed", self.lateral_speed)?;
        non_negative(
            "plan_bounds.lateral_acceleration",
            self.lateral_acceleration,
        )?;
        non_negative("plan_bounds.angular_speed", self.angular_speed)?;
        non_negative(
            "plan_bounds.angular_acceleration",
            self.angular_acceleration,
        )?;
        in_range("plan_bounds.floor", self.floor, 1e-3, 1.0)?;
        in_range("plan_bounds.impact_rebound", self.impact_rebound, 0.0, 1.0)?;
        Ok(())
    }
}

/// Velocity and acceleration bounds of the six planned axes [x, y, z, rx, ry, rz].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AxisBounds {
    /// Velocity bound of each axis, m/s or rad/s.
    pub velocity: [f64; 6],
    /// Acceleration bound of each axis, m/s² or rad/s².
    pub acceleration: [f64; 6],
}

/// The bounds of the axes other than z at the configuration of `arm`: each gets its
/// reserved speed and acceleration (or what the joints give along it alone, if less), all of
/// them scaled down together if, resolved by J⁺, they would take more than `1 − floor` of some
/// joint. The z entries are zero here: they come from [`vertical_bounds`]. `None` for
/// non-finite bounds.
pub fn reserved_bounds(
    arm: &Redundancy,
    speed_limits: &JointBounds,
    acceleration_limits: &JointBounds,
    config: &PlanBoundsConfig,
) -> Option<AxisBounds> {
    let speed = speed_limits.scaled(config.joint_speed_fraction);
    let acceleration = acceleration_limits.scaled(config.joint_acceleration_fraction);
    let mut bounds = AxisBounds {
        velocity: [0.0; 6],
        acceleration: [0.0; 6],
    };
    let (mut used_velocity, mut used_acceleration) = (Vector7::zeros(), Vector7::zeros());
    for k in [0, 1, 3, 4, 5] {
        let e = Vector6::from_fn(|i, _| if i == k { 1.0 } else { 0.0 });
        let column = arm.pinv.column(k).into_owned();
        let (v, a) = if k < 3 {
            (config.lateral_speed, config.lateral_acceleration)
        } else {
            (config.angular_speed, config.angular_acceleration)
        };
        bounds.velocity[k] = within(arm, &e, &column, &speed, v)?;
        bounds.acceleration[k] = within(arm, &e, &column, &acceleration, a)?;
        used_velocity += column.abs() * bounds.velocity[k];
        used_acceleration += column.abs() * bounds.acceleration[k];
    }
    let floor = config.floor;
    let share = |used: &Vector7, bound: &JointBounds| {
        (0..JOINTS)
            .map(|i| {
                let room = bound.upper[i].min(-bound.lower[i]);
                if used[i] > 0.0 {
                    ((1.0 - floor) * room / used[i]).max(0.0)
                } else {
                    1.0
                }
            })
            .fold(1.0_f64, f64::min)
    };
    let (sv, sa) = (
        share(&used_velocity, &speed),
        share(&used_acceleration, &acceleration),
    );
    for k in [0, 1, 3, 4, 5] {
        bounds.velocity[k] *= sv;
        bounds.acceleration[k] *= sa;
    }
    Some(bounds)
}

/// `rate` along the unit axis `e`, or less if the joints cannot give that much: the
/// programme is solved only when the minimum-norm rates `column` (J⁺e) do not already fit.
fn within(
    arm: &Redundancy,
    e: &Vector6,
    column: &Vector7,
    bounds: &JointBounds,
    rate: f64,
) -> Option<f64> {
    // The reservation is used both ways.
    let fits = (0..JOINTS).all(|i| {
        let r = libm::fabs(column[i]) * rate;
        r <= bounds.upper[i] && -r >= bounds.lower[i]
    });
    if fits {
        Some(rate)
    } else {
        Some(arm.capacity(e, bounds)?.rate.min(rate))
    }
}

/// The vertical speed and acceleration bounds of the plan (the catch's direction, planned
/// downwards) at the configuration of `arm`: what the joint limits `speed_limits` and
/// `acceleration_limits` leave after the joint rates the other axes' plans take
/// (`used_velocity`, `used_acceleration`, rad/s and rad/s², magnitudes) and after the
/// impact's joint-velocity `jump` (rad/s) on the side it pushes.
/// Returns (speed, acceleration); `None` for non-finite inputs.
pub fn vertical_bounds(
    arm: &Redundancy,
    speed_limits: &JointBounds,
    acceleration_limits: &JointBounds,
    config: &PlanBoundsConfig,
    used_velocity: &Vector7,
    used_acceleration: &Vector7,
    jump: &Vector7,
) -> Option<(f64, f64)> {
    let down = Vector6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0);
    let floor = config.floor;
    let speed = speed_limits.scaled(config.joint_speed_fraction).tightened(
        used_velocity,
        jump,
        config.impact_rebound,
        floor,
    );
    let acceleration = acceleration_limits
        .scaled(config.joint_acceleration_fraction)
        .tightened(used_acceleration, &Vector7::zeros(), 0.0, floor);
    let v = arm.capacity(&down, &speed)?;
    let a = arm.capacity(&down, &acceleration)?;
    Some((v.rate, a.rate))
}

/// The bounds of a plan whose other axes may use all of their reservation at once
/// ([`reserved_bounds`] then [`vertical_bounds`] with the reservations' joint rates): by
/// superposition, any plan within these boxes needs at most the configured fractions of the
/// joint limits (where the impact jump had to be floored, the jump's room is what gives).
pub fn plan_bounds(
    arm: &Redundancy,
    speed_limits: &JointBounds,
    acceleration_limits: &JointBounds,
    config: &PlanBoundsConfig,
    jump: &Vector7,
) -> Option<AxisBounds> {
    let mut bounds = reserved_bounds(arm, speed_limits, acceleration_limits, config)?;
    let (mut used_velocity, mut used_acceleration) = (Vector7::zeros(), Vector7::zeros());
    for k in [0, 1, 3, 4, 5] {
        let column = arm.pinv.column(k).abs();
        used_velocity += column * bounds.velocity[k];
        used_acceleration += column * bounds.acceleration[k];
    }
    let (v, a) = vertical_bounds(
        arm,
        speed_limits,
        acceleration_limits,
        config,
        &used_velocity,
        &used_acceleration,
        jump,
    )?;
    bounds.velocity[2] = v;
    bounds.acceleration[2] = a;
    Some(bounds)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pseudo-random full-rank Jacobian (deterministic).
    fn jacobian(seed: u64) -> Matrix6x7 {
        let mut x = seed
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        Matrix6x7::from_fn(|_, _| {
            x = x
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((x >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
        })
    }

    fn limits() -> [f64; JOINTS] {
        [2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61]
    }

    /// Independent reference: the best feasible vertex among all pairwise intersections of the
    /// 14 constraint lines r·a_i + s·n_i = bound (and r = 0).
    fn vertex_enumeration(j: &Matrix6x7, d: &Vector6, b: &JointBounds) -> f64 {
        let (a, n) = Redundancy::new(j).unwrap().split(d).unwrap();
        let mut lines = std::vec::Vec::new();
        for i in 0..JOINTS {
            lines.push((a[i], n[i], b.lower[i]));
            lines.push((a[i], n[i], b.upper[i]));
        }
        lines.push((1.0, 0.0, 0.0));
        let fits = |r: f64, s: f64| {
            r >= -1e-9
                && (0..JOINTS).all(|i| {
                    let q = r * a[i] + s * n[i];
                    q >= b.lower[i] - 1e-9 && q <= b.upper[i] + 1e-9
                })
        };
        let mut best = 0.0_f64;
        for (k, &(a1, n1, c1)) in lines.iter().enumerate() {
            for &(a2, n2, c2) in &lines[k + 1..] {
                let det = a1 * n2 - a2 * n1;
                if det.abs() < 1e-14 {
                    continue;
                }
                let (r, s) = ((c1 * n2 - c2 * n1) / det, (a1 * c2 - a2 * c1) / det);
                if fits(r, s) {
                    best = best.max(r);
                }
            }
        }
        best
    }

    #[test]
    fn capacity_is_the_optimum_of_the_linear_programme() {
        for seed in 0..40 {
            let j = jacobian(seed);
            let d = Vector6::from_fn(|i, _| if i == (seed as usize % 6) { -1.0 } else { 0.1 });
            let b = JointBounds::symmetric(&limits(), 0.8).tightened(
                &Vector7::repeat(0.1),
                &Vector7::from_fn(|i, _| 0.3 * (i as f64 - 3.0)),
                0.5,
                0.2,
            );
            let c = capacity(&j, &d, &b).unwrap();
            // Feasible: J q̇ = r d and within bounds.
            let err = (j * c.joint_rates - d * c.rate).norm();
            assert!(err < 1e-9 * (1.0 + c.rate), "seed {seed}: residual {err}");
            for i in 0..JOINTS {
                assert!(
                    c.joint_rates[i] <= b.upper[i] + 1e-9,
                    "seed {seed} joint {i}"
                );
                assert!(
                    c.joint_rates[i] >= b.lower[i] - 1e-9,
                    "seed {seed} joint {i}"
                );
            }
            // Optimal: no vertex of the feasible polygon does better.
            let reference = vertex_enumeration(&j, &d, &b);
            assert!(
                (c.rate - reference).abs() <= 1e-9 * (1.0 + reference),
                "seed {seed}: {} vs vertex enumeration {reference}",
                c.rate
            );
        }
    }

    #[test]
    fn resolution_never_needs_more_than_the_minimum_norm_one() {
        let mut gained = 0;
        for seed in 100..300 {
            let j = jacobian(seed);
            let twist = Vector6::from_fn(|i, _| ((seed + i as u64) % 5) as f64 - 2.0);
            let r = resolve(&j, &twist, &limits()).unwrap();
            assert!((j * r.joint_rates - twist).norm() < 1e-9 * twist.norm());
            let peak = r
                .joint_rates
                .iter()
                .zip(&limits())
                .map(|(q, l)| q.abs() / l)
                .fold(0.0, f64::max);
            assert!((peak - r.peak_ratio).abs() < 1e-9 * peak.max(1.0));
            let arm = Redundancy::new(&j).unwrap();
            let size = twist.norm();
            let unit = JointBounds::symmetric(&limits(), 1.0);
            let mn = size / arm.minimum_norm_rate(&(twist / size), &unit);
            assert!(r.peak_ratio <= mn * (1.0 + 1e-9), "seed {seed}");
            if r.peak_ratio < 0.95 * mn {
                gained += 1;
            }
        }
        assert!(
            gained > 50,
            "the null direction helped in only {gained} of 200 cases"
        );
    }

    #[test]
    fn a_joint_outside_the_null_space_bounds_the_rate_directly() {
        // Joint 7 alone moves axis 0; the other six span the remaining five axes and one null
        // direction, so n_7 = 0 and joint 7's bound caps the rate along axis 0.
        let mut j = Matrix6x7::zeros();
        j[(0, 6)] = 0.5;
        for k in 1..6 {
            j[(k, k - 1)] = 1.0;
        }
        j[(5, 5)] = 1.0;
        let d = Vector6::new(1.0, 0.0, 0.0, 0.0, 0.0, 0.0);
        let c = capacity(&j, &d, &JointBounds::symmetric(&limits(), 1.0)).unwrap();
        assert!((c.rate - 0.5 * 2.61).abs() < 1e-12);
        assert_eq!(c.binding_joint, 6);
    }

    #[test]
    fn bad_inputs_give_none() {
        let j = jacobian(7);
        let d = Vector6::new(0.0, 0.0, -1.0, 0.0, 0.0, 0.0);
        let b = JointBounds::symmetric(&limits(), 1.0);
        assert!(capacity(&Matrix6x7::zeros(), &d, &b).is_none());
        assert!(capacity(&j, &Vector6::zeros(), &b).is_none());
        let mut nan = j;
        nan[(2, 3)] = f64::NAN;
        assert!(capacity(&nan, &d, &b).is_none());
        let mut shifted = b;
        shifted.lower[2] = 0.1; // zero outside the bounds
        assert!(capacity(&j, &d, &shifted).is_none());
        let zero = resolve(&j, &Vector6::zeros(), &limits()).unwrap();
        assert_eq!(zero.peak_ratio, 0.0);
    }

    #[test]
    fn every_plan_within_the_bounds_fits_the_joint_limits() {
        let config = PlanBoundsConfig {
            joint_speed_fraction: 0.8,
            ..PlanBoundsConfig::default()
        };
        let ddq = [15.0, 7.5, 10.0, 12.5, 15.0, 20.0, 20.0];
        for seed in 0..100 {
            let j = jacobian(seed + 1000);
            let arm = Redundancy::new(&j).unwrap();
            let b = plan_bounds(
                &arm,
                &JointBounds::symmetric(&limits(), 1.0),
                &JointBounds::symmetric(&ddq, 1.0),
                &config,
                &Vector7::zeros(),
            )
            .unwrap();
            // Corners of the velocity box: the worst case of a linear map over a box.
            for corner in 0..64u32 {
                let twist = Vector6::from_fn(|k, _| {
                    let sign = if corner & (1 << k) != 0 { 1.0 } else { -1.0 };
                    sign * b.velocity[k]
                });
                let r = resolve(&j, &twist, &limits()).unwrap();
                assert!(
                    r.peak_ratio <= config.joint_speed_fraction * (1.0 + 1e-9),
                    "seed {seed} corner {corner}: {}",
                    r.peak_ratio
                );
                let accel = Vector6::from_fn(|k, _| {
                    let sign = if corner & (1 << k) != 0 { 1.0 } else { -1.0 };
                    sign * b.acceleration[k]
                });
                let r = resolve(&j, &accel, &ddq).unwrap();
                assert!(r.peak_ratio <= 1.0 + 1e-9, "seed {seed} corner {corner}");
            }
            assert!(b.velocity[2] > 0.0 && b.acceleration[2] > 0.0);
            assert!(b.velocity[0] <= config.lateral_speed);
        }
    }

    #[test]
    fn a_jump_takes_its_room_from_the_side_it_pushes() {
        let b = JointBounds::symmetric(&limits(), 1.0);
        let jump = Vector7::from([0.5, -0.5, 0.0, 3.0, 0.0, 0.0, 0.0]);
        let t = b.tightened(&Vector7::zeros(), &jump, 0.0, 0.2);
        assert!((t.upper[0] - 1.675).abs() < 1e-12 && t.lower[0] == -2.175);
        assert!((t.lower[1] + 1.675).abs() < 1e-12 && t.upper[1] == 2.175);
        assert!((t.upper[3] - 0.2 * 2.175).abs() < 1e-12, "floored");
        // A rebound of 0.4 takes 0.4 of the jump from the other side as well.
        let r = b.tightened(&Vector7::zeros(), &jump, 0.4, 0.2);
        assert!((r.upper[0] - 1.675).abs() < 1e-12 && (r.lower[0] + 1.975).abs() < 1e-12);
        assert!((r.lower[1] + 1.675).abs() < 1e-12 && (r.upper[1] - 1.975).abs() < 1e-12);
        let u = b.tightened(&Vector7::repeat(-0.175), &Vector7::zeros(), 0.0, 0.0);
        assert!((u.upper[0] - 2.0).abs() < 1e-12 && (u.lower[0] + 2.0).abs() < 1e-12);
    }
}
