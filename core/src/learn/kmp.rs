//! Kernelized movement primitive through the catching point (Huang et al., IJRR 2019; the
//! paper's eq. (8)–(9); DESIGN §5).
//!
//! Output `ξ(s) = [x; ẋ]` (position and velocity, 6 outputs) over the time since contact `s`.
//! With the kernel `k(a, b) = exp(−h(a − b)²)` the velocity rows use the kernel's derivatives,
//! so the KMP mean at `s` is `Σ_i [k, ∂_b k; ∂_a k, ∂_a∂_b k](s, s_i) ⊗ I₃ · α_i` and its velocity
//! is exactly the time derivative of its position.
//!
//! The reference points `s_i` come from GMR of the demonstrations (positions relative to the
//! contact point, shifted to the catching point), and point 0, at `s = 0`, is replaced by the
//! catching point itself with a tiny covariance. The weights `α = (K + λΣ)⁻¹μ` are then affine
//! in the catching point `c = [x_c; ẋ_c]`: `α_i = α₀,i + G_i·c`. The host computes `α₀`, `G`
//! and the posterior covariance at every `s_i` (eq. 9; it does not depend on `c`) offline;
//! [`Kmp::adapt`] forms `α` once at impact and [`Kmp::evaluate`] is a fixed sum over at most
//! [`KMP_CAPACITY`] points.

use nalgebra::{SMatrix, Vector3, Vector6};

use crate::error::{InputError, all_finite, finite, in_range, positive};
use crate::learn::{LearnError, count, is_spd};
use crate::limits::RobotLimits;

/// Largest number of KMP points (the via point plus the reference points).
pub const KMP_CAPACITY: usize = 64;

/// A 6×6 matrix over `[position; velocity]`.
pub type Matrix6 = SMatrix<f64, 6, 6>;

/// The kernel and its derivatives at `(a, b)`: `[k, ∂k/∂b, ∂k/∂a, ∂²k/∂a∂b]` for
/// `k(a, b) = exp(−h(a − b)²)`.
pub fn kernel_blocks(h: f64, a: f64, b: f64) -> [f64; 4] {
    let r = a - b;
    let k = libm::exp(-h * r * r);
    [
        k,
        2.0 * h * r * k,
        -2.0 * h * r * k,
        (2.0 * h - 4.0 * h * h * r * r) * k,
    ]
}

/// The catching point in the robot base frame: where and how fast the plate meets the object.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct CatchingPoint {
    /// EE position at contact, m.
    pub position: Vector3<f64>,
    /// EE velocity at contact, m/s.
    pub velocity: Vector3<f64>,
}

impl CatchingPoint {
    /// `[x_c; ẋ_c]`.
    pub fn stacked(&self) -> Vector6<f64> {
        Vector6::new(
            self.position.x,
            self.position.y,
            self.position.z,
            self.velocity.x,
            self.velocity.y,
            self.velocity.z,
        )
    }
}

/// The offline tables of a KMP, as the host computes them.
#[derive(Debug, Clone, Copy)]
pub struct KmpTables<'a> {
    /// Kernel parameter `h`, 1/s².
    pub kernel_width: f64,
    /// `s_i`, s: strictly increasing, `s_0 = 0` (the via point).
    pub inputs: &'a [f64],
    /// `α₀,i`: the weights for the catching point `c = 0`.
    pub weight_offset: &'a [Vector6<f64>],
    /// `G_i = ∂α_i/∂c`.
    pub weight_gain: &'a [Matrix6],
    /// Posterior covariance of `ξ(s_i)` (eq. 9), SPD. As eq. 9 is written (factor `N/λ₂`), it
    /// is about `N` times the reference covariance where the reference dominates.
    pub covariance: &'a [Matrix6],
    /// Largest desired translational speed, m/s (the robot's Cartesian limit), in (0, 3].
    pub velocity_limit: f64,
}

/// Where an evaluation fell relative to the learned post-catch window.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum PhaseWindow {
    /// `s < 0`: evaluated at the catching point.
    BeforeStart,
    /// `0 ≤ s ≤ s_last`.
    #[default]
    Within,
    /// `s > s_last`: the final position is held with zero velocity.
    AfterEnd,
}

/// The desired post-catch state at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct KmpOutput {
    /// Desired position, m.
    pub position: Vector3<f64>,
    /// Desired velocity, m/s, after the speed limit.
    pub velocity: Vector3<f64>,
    /// Covariance of `[x; ẋ]` (interpolated between the table points).
    pub covariance: Matrix6,
    /// The velocity exceeded the limit and was scaled down to it.
    pub velocity_clamped: bool,
    /// Where `s` fell.
    pub window: PhaseWindow,
}

/// A KMP adapted to a catching point; fixed-size storage.
#[derive(Debug, Clone, PartialEq)]
pub struct Kmp {
    len: usize,
    duration: f64,
    kernel_width: f64,
    velocity_limit: f64,
    inputs: [f64; KMP_CAPACITY],
    weight_offset: [Vector6<f64>; KMP_CAPACITY],
    weight_gain: [Matrix6; KMP_CAPACITY],
    covariance: [Matrix6; KMP_CAPACITY],
    weights: [Vector6<f64>; KMP_CAPACITY],
    catching_point: CatchingPoint,
}

impl Kmp {
    /// Validates the tables and stores them; the model starts adapted to `c = 0`.
    pub fn new(t: &KmpTables<'_>) -> Result<Self, LearnError> {
        let n = t.inputs.len();
        count("kmp.inputs", n, 2, KMP_CAPACITY)?;
        for (field, len) in [
            ("kmp.weight_offset", t.weight_offset.len()),
            ("kmp.weight_gain", t.weight_gain.len()),
            ("kmp.covariance", t.covariance.len()),
        ] {
            if len != n {
                return Err(LearnError::LengthMismatch {
                    field,
                    given: len,
                    expected: n,
                });
            }
        }
        positive("kmp.kernel_width", t.kernel_width)?;
        // No Franka arm allows more than the FR3's 3 m/s; a larger limit is a corrupt file.
        in_range(
            "kmp.velocity_limit",
            t.velocity_limit,
            f64::MIN_POSITIVE,
            RobotLimits::FR3.cartesian.translational_velocity,
        )?;
        let mut kmp = Self {
            len: n,
            duration: 0.0,
            kernel_width: t.kernel_width,
            velocity_limit: t.velocity_limit,
            inputs: [0.0; KMP_CAPACITY],
            weight_offset: [Vector6::zeros(); KMP_CAPACITY],
            weight_gain: [Matrix6::zeros(); KMP_CAPACITY],
            covariance: [Matrix6::zeros(); KMP_CAPACITY],
            weights: [Vector6::zeros(); KMP_CAPACITY],
            catching_point: CatchingPoint::default(),
        };
        let mut previous = f64::NEG_INFINITY;
        for i in 0..n {
            let at = LearnError::at(i);
            let (s, offset, gain, cov) = match (
                t.inputs.get(i),
                t.weight_offset.get(i),
                t.weight_gain.get(i),
                t.covariance.get(i),
            ) {
                (Some(s), Some(o), Some(g), Some(c)) => (*s, o, g, c),
                _ => break,
            };
            finite("kmp.inputs", s).map_err(&at)?;
            let first = i == 0;
            if (first && s != 0.0) || (!first && s <= previous) {
                return Err(LearnError::Input {
                    index: Some(i),
                    error: InputError::Malformed {
                        field: "kmp.inputs",
                        reason: "must start at 0 (the via point) and increase strictly",
                    },
                });
            }
            previous = s;
            all_finite("kmp.weight_offset", offset.iter()).map_err(&at)?;
            all_finite("kmp.weight_gain", gain.iter()).map_err(&at)?;
            all_finite("kmp.covariance", cov.iter()).map_err(&at)?;
            if !is_spd(cov) {
                return Err(LearnError::NotPositiveDefinite {
                    field: "kmp.covariance",
                    index: Some(i),
                });
            }
            kmp.inputs[i] = s;
            kmp.weight_offset[i] = *offset;
            kmp.weight_gain[i] = *gain;
            kmp.covariance[i] = *cov;
            kmp.weights[i] = *offset;
            kmp.duration = s;
        }
        Ok(kmp)
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.len
    }

    /// `false`: a validated KMP has at least two points.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// End of the learned window, s.
    pub fn duration(&self) -> f64 {
        self.duration
    }

    /// The catching point the model is adapted to.
    pub fn catching_point(&self) -> CatchingPoint {
        self.catching_point
    }

    /// Passes the trajectory through a new catching point: `α = α₀ + G·c` (at impact; a fixed
    /// `6 × 6` product per point).
    pub fn adapt(&mut self, catching_point: &CatchingPoint) -> Result<(), InputError> {
        all_finite("catching_point.position", catching_point.position.iter())?;
        all_finite("catching_point.velocity", catching_point.velocity.iter())?;
        let c = catching_point.stacked();
        for ((w, o), g) in self
            .weights
            .iter_mut()
            .zip(&self.weight_offset)
            .zip(&self.weight_gain)
            .take(self.len)
        {
            *w = o + g * c;
        }
        self.catching_point = *catching_point;
        Ok(())
    }

    /// The unclamped KMP mean `[x; ẋ]` at `s` (no window handling).
    fn mean(&self, s: f64) -> Vector6<f64> {
        let h = self.kernel_width;
        let mut x = Vector3::zeros();
        let mut v = Vector3::zeros();
        for (si, w) in self.inputs.iter().zip(&self.weights).take(self.len) {
            let [k, kb, ka, kab] = kernel_blocks(h, s, *si);
            let wp = w.fixed_rows::<3>(0);
            let wv = w.fixed_rows::<3>(3);
            x += wp * k + wv * kb;
            v += wp * ka + wv * kab;
        }
        Vector6::new(x.x, x.y, x.z, v.x, v.y, v.z)
    }

    /// Covariance at `s`, linearly interpolated between the table points (held beyond them).
    fn covariance_at(&self, s: f64) -> Matrix6 {
        let inputs = self.inputs.get(..self.len).unwrap_or(&[]);
        let j = inputs.partition_point(|&si| si <= s);
        let point = |i: usize| match (inputs.get(i), self.covariance.get(i)) {
            (Some(si), Some(c)) => Some((*si, *c)),
            _ => None,
        };
        match (j.checked_sub(1).and_then(point), point(j)) {
            (Some((a, ca)), Some((b, cb))) => {
                let t = (s - a) / (b - a);
                ca * (1.0 - t) + cb * t
            }
            (Some((_, c)), None) | (None, Some((_, c))) => c,
            (None, None) => Matrix6::zeros(),
        }
    }

    /// The desired position, velocity and covariance at time `s` since contact (s).
    ///
    /// Before 0 it evaluates at 0; after the window it holds the final position with zero
    /// velocity. A speed above the limit is scaled down to it (direction kept).
    pub fn evaluate(&self, s: f64) -> Result<KmpOutput, InputError> {
        finite("s", s)?;
        let end = self.duration();
        let (window, at) = if s < 0.0 {
            (PhaseWindow::BeforeStart, 0.0)
        } else if s > end {
            (PhaseWindow::AfterEnd, end)
        } else {
            (PhaseWindow::Within, s)
        };
        let m = self.mean(at);
        let position = m.fixed_rows::<3>(0).into_owned();
        let mut velocity = if window == PhaseWindow::AfterEnd {
            Vector3::zeros()
        } else {
            m.fixed_rows::<3>(3).into_owned()
        };
        let speed = velocity.norm();
        let velocity_clamped = speed > self.velocity_limit;
        if velocity_clamped {
            velocity *= self.velocity_limit / speed;
        }
        Ok(KmpOutput {
            position,
            velocity,
            covariance: self.covariance_at(at),
            velocity_clamped,
            window,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn kernel_derivatives_match_finite_differences() {
        let (h, a, b, e) = (800.0, 0.13, 0.1, 1e-6);
        let k = |a: f64, b: f64| kernel_blocks(h, a, b)[0];
        let [_, kb, ka, kab] = kernel_blocks(h, a, b);
        assert!((kb - (k(a, b + e) - k(a, b - e)) / (2.0 * e)).abs() < 1e-6);
        assert!((ka - (k(a + e, b) - k(a - e, b)) / (2.0 * e)).abs() < 1e-6);
        let fd =
            (k(a + e, b + e) - k(a + e, b - e) - k(a - e, b + e) + k(a - e, b - e)) / (4.0 * e * e);
        assert!((kab - fd).abs() < 1e-3 * kab.abs().max(1.0));
    }

    #[test]
    fn tables_are_validated() {
        let inputs = [0.0, 0.1, 0.2];
        let offset = [Vector6::zeros(); 3];
        let gain = [Matrix6::identity(); 3];
        let cov = [Matrix6::identity(); 3];
        let t = KmpTables {
            kernel_width: 100.0,
            inputs: &inputs,
            weight_offset: &offset,
            weight_gain: &gain,
            covariance: &cov,
            velocity_limit: 1.7,
        };
        assert!(Kmp::new(&t).is_ok());
        let late = [0.05, 0.1, 0.2];
        let e = Kmp::new(&KmpTables { inputs: &late, ..t }).unwrap_err();
        assert_eq!((e.field(), e.index()), ("kmp.inputs", Some(0)));
        let back = [0.0, 0.2, 0.1];
        assert_eq!(
            Kmp::new(&KmpTables { inputs: &back, ..t })
                .unwrap_err()
                .index(),
            Some(2)
        );
        let e = Kmp::new(&KmpTables {
            weight_gain: &gain[..2],
            ..t
        })
        .unwrap_err();
        assert_eq!(e.field(), "kmp.weight_gain");
        let mut bad = cov;
        bad[1][(3, 3)] = -1.0;
        let e = Kmp::new(&KmpTables {
            covariance: &bad,
            ..t
        })
        .unwrap_err();
        assert_eq!((e.field(), e.index()), ("kmp.covariance", Some(1)));
    }
}
