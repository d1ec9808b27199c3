//! The exact solution of an axis whose position enters its cost linearly (β = γ, the paper's
//! vertical axis), but for its position bounds.
//!
//! With p_{k+1} = p_now + Δt Σ_{j≤k} v_j the cost ½[α Σ(v_k − v_o,k)² − 2β Σ p_{k+1} p_o,k] is
//! ½α Σ(v_k − w_k)² plus a constant, with w_k = v_o,k + (βΔt/α) Σ_{j≥k} p_o,j: the plan is the
//! projection of w onto the rate and velocity bounds, a chain. A forward dynamic programme
//! solves it exactly: the derivative of the cost-to-come F_k(v) (the least cost of stages
//! 0..=k ending at v_k = v) is continuous, increasing and piecewise linear, and the step to the
//! next stage, min over v_{k−1} ∈ [v − Δv, v + Δv] of F_{k−1}, moves its part left of the
//! minimiser m_k by −Δv, its part right of it by +Δv, and puts a flat piece in between (the
//! derivative-knot recursion of Johnson, "A dynamic programming algorithm for the fused lasso
//! and L0-segmentation", J. Comput. Graph. Stat. 22(2), 2013, here for bounded differences).
//! The pieces are kept by length, so that the shifts cost nothing, in two stacks on either side
//! of the minimiser; each stage pops the pieces its minimiser moves across. Backward,
//! v_{k−1} = clamp(m_{k−1}, v_k − Δv, v_k + Δv).
//!
//! The solver takes its active set as the cold polish's first guess, on which one round confirms
//! the optimum where the position bounds are slack.

/// Bounds of one projection: the rate bound Δv per step and the velocity bound, both > 0.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChainBounds {
    /// Rate bound.
    pub(crate) rate: f64,
    /// Velocity bound.
    pub(crate) velocity: f64,
}

/// Relative distance from a rate bound, in rate bounds, within which a stage's step counts as on
/// it.
const TIE: f64 = 1e-9;

/// Which rate row of a stage the projection leaves on its bound.
pub(crate) const RATE_LOWER: u8 = 1;
/// See [`RATE_LOWER`].
pub(crate) const RATE_UPPER: u8 = 2;

/// The pieces of the derivative on either side of the minimiser, in one ring: the left stack
/// from `left_start` up to `left_top` (exclusive), the right one from `right_top` up to
/// `right_end` (exclusive), every index kept wrapped so that a push or a pop moves one by one
/// step. A piece of positive length is a linear piece, its slope the number of stages since
/// `birth` (the stage before whose term it was made flat); one of negative length −J is a jump
/// of the derivative by J > 0 (where a stage's minimiser was at a kink of its cost-to-come or at
/// the domain's end).
struct Pieces<'a> {
    length: &'a mut [f64],
    birth: &'a mut [f64],
    left_start: usize,
    left_top: usize,
    left: usize,
    right_top: usize,
    right_end: usize,
    right: usize,
}

impl Pieces<'_> {
    fn next(&self, i: usize) -> usize {
        if i + 1 == self.length.len() { 0 } else { i + 1 }
    }

    fn prev(&self, i: usize) -> usize {
        if i == 0 { self.length.len() - 1 } else { i - 1 }
    }

    /// Pushes a piece next to the minimiser, on its left; nothing if `length` is 0. `false` if
    /// the ring is full.
    fn push_left(&mut self, length: f64, birth: f64) -> bool {
        if length == 0.0 {
            return true;
        }
        if self.left + self.right >= self.length.len() {
            return false;
        }
        let i = self.left_top;
        self.length[i] = length;
        self.birth[i] = birth;
        self.left_top = self.next(i);
        self.left += 1;
        true
    }

    /// Pushes a piece next to the minimiser, on its right.
    fn push_right(&mut self, length: f64, birth: f64) -> bool {
        if length == 0.0 {
            return true;
        }
        if self.left + self.right >= self.length.len() {
            return false;
        }
        let i = self.prev(self.right_top);
        self.length[i] = length;
        self.birth[i] = birth;
        self.right_top = i;
        self.right += 1;
        true
    }

    /// The piece next to the minimiser on its left, taken off (the stack is not empty).
    fn pop_left(&mut self) -> (f64, f64) {
        let i = self.prev(self.left_top);
        self.left_top = i;
        self.left -= 1;
        (self.length[i], self.birth[i])
    }

    /// The piece next to the minimiser on its right, taken off.
    fn pop_right(&mut self) -> (f64, f64) {
        let i = self.right_top;
        self.right_top = self.next(i);
        self.right -= 1;
        (self.length[i], self.birth[i])
    }

    /// Cuts `amount` off the left stack's outer end (jumps there go with it).
    fn trim_left(&mut self, mut amount: f64) {
        while self.left > 0 {
            let i = self.left_start;
            let length = self.length[i];
            if length > amount {
                self.length[i] -= amount;
                return;
            }
            amount -= length.max(0.0);
            self.left_start = self.next(i);
            self.left -= 1;
        }
    }

    /// Cuts `amount` off the right stack's outer end.
    fn trim_right(&mut self, mut amount: f64) {
        while self.right > 0 {
            let i = self.prev(self.right_end);
            let length = self.length[i];
            if length > amount {
                self.length[i] -= amount;
                return;
            }
            amount -= length.max(0.0);
            self.right_end = i;
            self.right -= 1;
        }
    }
}

/// The minimiser of a stage's cost-to-come and its derivative just left and just right of it
/// (both 0 inside a linear piece; they differ at a jump or the domain's end).
struct Zero {
    at: f64,
    below: f64,
    above: f64,
}

/// Projects `v` (the targets w on entry, the plan on return) onto the bounds from `v_now`;
/// `active[k]` gets [`RATE_LOWER`], [`RATE_UPPER`] or 0 for stage k's rate row. `length` and
/// `birth` are scratch of at least 2·`v.len()` + 1 entries each. At most `max_moves` pieces are
/// moved in all, so the cost is O(len + max_moves). `false`, with `v` not a plan, if the first
/// step cannot reach the velocity bounds, the scratch is too small or the moves run out.
pub(crate) fn project(
    v: &mut [f64],
    active: &mut [u8],
    v_now: f64,
    bounds: ChainBounds,
    length: &mut [f64],
    birth: &mut [f64],
    max_moves: usize,
) -> bool {
    let t = v.len();
    let (dv, vmax) = (bounds.rate, bounds.velocity);
    if t == 0 || active.len() < t || length.len() != birth.len() || length.len() <= 2 * t {
        return false;
    }
    let mut pieces = Pieces {
        length,
        birth,
        left_start: 0,
        left_top: 0,
        left: 0,
        right_top: 0,
        right_end: 0,
        right: 0,
    };
    // The derivative is 0 on the flat piece [f1, f2] (made before this stage's term), the
    // domain is [lo, hi].
    let (mut f1, mut f2) = (v_now - dv, v_now + dv);
    let (mut lo, mut hi) = (f1, f2);
    let mut moves = 0;
    for k in 0..t {
        let made = k as f64;
        let stages = made + 1.0;
        // The velocity bounds cut the domain's ends.
        if lo < -vmax {
            pieces.trim_left(-vmax - lo);
            lo = -vmax;
            f1 = f1.max(lo);
        }
        if hi > vmax {
            pieces.trim_right(hi - vmax);
            hi = vmax;
            f2 = f2.min(hi);
        }
        if f1 > f2 {
            // Only at k = 0: v_now is more than one step from the velocity bounds.
            return false;
        }
        // This stage's term adds (v − w_k) to the derivative; its zero is the minimiser.
        let w = v[k];
        let mut ok = true;
        let zero = if w < f1 {
            ok &= pieces.push_right(f2 - f1, made);
            // d: the derivative just right of x.
            let (mut x, mut d) = (f1, f1 - w);
            loop {
                if pieces.left == 0 {
                    break Zero {
                        at: lo,
                        below: 0.0,
                        above: d,
                    };
                }
                let (len, b) = pieces.pop_left();
                moves += 1;
                if len < 0.0 {
                    // A jump at x.
                    if d + len <= 0.0 {
                        break Zero {
                            at: x,
                            below: d + len,
                            above: d,
                        };
                    }
                    d += len;
                    ok &= pieces.push_right(len, b);
                    continue;
                }
                let slope = stages - b;
                let far = d - slope * len;
                if far <= 0.0 {
                    let run = d / slope;
                    ok &= pieces.push_left(len - run, b) && pieces.push_right(run, b);
                    break Zero {
                        at: x - run,
                        below: 0.0,
                        above: 0.0,
                    };
                }
                ok &= pieces.push_right(len, b);
                x -= len;
                d = far;
            }
        } else if w > f2 {
            ok &= pieces.push_left(f2 - f1, made);
            // d: the derivative just left of x.
            let (mut x, mut d) = (f2, f2 - w);
            loop {
                if pieces.right == 0 {
                    break Zero {
                        at: hi,
                        below: d,
                        above: 0.0,
                    };
                }
                let (len, b) = pieces.pop_right();
                moves += 1;
                if len < 0.0 {
                    if d - len >= 0.0 {
                        break Zero {
                            at: x,
                            below: d,
                            above: d - len,
                        };
                    }
                    d -= len;
                    ok &= pieces.push_left(len, b);
                    continue;
                }
                let slope = stages - b;
                let far = d + slope * len;
                if far >= 0.0 {
                    let run = -d / slope;
                    ok &= pieces.push_right(len - run, b) && pieces.push_left(run, b);
                    break Zero {
                        at: x + run,
                        below: 0.0,
                        above: 0.0,
                    };
                }
                ok &= pieces.push_left(len, b);
                x += len;
                d = far;
            }
        } else {
            ok &= pieces.push_left(w - f1, made) && pieces.push_right(f2 - w, made);
            Zero {
                at: w,
                below: 0.0,
                above: 0.0,
            }
        };
        // The step to the next stage puts a flat piece at the minimiser, between the
        // derivative's values either side of it: jumps where those are not 0.
        ok &= pieces.push_left(zero.below.min(0.0), made)
            && pieces.push_right(-zero.above.max(0.0), made);
        if !ok || moves > max_moves {
            return false;
        }
        // Clamped against rounding in the pieces' lengths.
        let z = zero.at.clamp(lo, hi);
        v[k] = z;
        f1 = z - dv;
        f2 = z + dv;
        lo -= dv;
        hi += dv;
    }
    // Backward: each stage's velocity as near its own minimiser as the next one's rate row
    // allows; where the minimiser is on the bound of that row, the row is active.
    // Within rounding of the bound (the pieces' lengths are sums), a row counts as active: a
    // ramp's stages are its minimisers' ties with the bound.
    let tie = TIE * dv;
    active[..t].fill(0);
    for k in (1..t).rev() {
        let next = v[k];
        let m = v[k - 1];
        if m <= next - dv + tie {
            v[k - 1] = next - dv;
            active[k] = RATE_UPPER;
        } else if m >= next + dv - tie {
            v[k - 1] = next + dv;
            active[k] = RATE_LOWER;
        }
    }
    if v[0] >= v_now + dv - tie {
        active[0] = RATE_UPPER;
    } else if v[0] <= v_now - dv + tie {
        active[0] = RATE_LOWER;
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    /// SplitMix64, for seeded cases without a dependency.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
            (z ^ (z >> 31)) as f64 / u64::MAX as f64
        }

        fn range(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * self.next()
        }
    }

    const N: usize = 300;

    /// Checks that `v` solves min ½Σ(v_k − w_k)² on the bounds by the KKT conditions, which
    /// suffice for this convex problem: feasibility, and multipliers of the right sign on the
    /// active rows alone (OSQP's convention: ≥ 0 on an upper bound, ≤ 0 on a lower one, 0 off
    /// it). Stationarity of stage k is (v_k − w_k) + y_k − y_{k+1} + μ_k = 0, y_k the
    /// multiplier of the rate row v_k − v_{k−1} and μ_k that of the velocity row, y_T = 0; so
    /// the y_k that some choice of the later multipliers allows form an interval, carried
    /// backward: (that of y_{k+1}) − (v_k − w_k) − (μ_k's sign set), cut to y_k's sign set.
    /// Multipliers exist if it is never empty.
    fn assert_optimal(v: &[f64], w: &[f64], v_now: f64, b: ChainBounds, case: usize) {
        let t = v.len();
        let on = 1e-9 * b.rate;
        let scale = w.iter().fold(1.0_f64, |m, x| m.max(x.abs())) * t as f64;
        let tol = 1e-9 * scale;
        // The sign set of a row's multiplier: the row on its upper bound, on its lower one, off.
        let signs = |x: f64, bound: f64| {
            if x >= bound - on {
                (0.0, f64::INFINITY)
            } else if x <= -bound + on {
                (f64::NEG_INFINITY, 0.0)
            } else {
                (0.0, 0.0)
            }
        };
        let (mut lo, mut hi) = (0.0_f64, 0.0_f64);
        for k in (0..t).rev() {
            let prev = if k == 0 { v_now } else { v[k - 1] };
            let step = v[k] - prev;
            assert!(
                step.abs() <= b.rate + on,
                "case {case}: rate row {k} violated: {step}"
            );
            assert!(
                v[k].abs() <= b.velocity + on,
                "case {case}: velocity row {k} violated"
            );
            let g = v[k] - w[k];
            let (mu_lo, mu_hi) = signs(v[k], b.velocity);
            let (y_lo, y_hi) = signs(step, b.rate);
            lo = (lo - g - mu_hi).max(y_lo);
            hi = (hi - g - mu_lo).min(y_hi);
            assert!(
                lo <= hi + tol,
                "case {case}: no multipliers at stage {k} ({lo} > {hi})"
            );
            // Within tolerance, the nearest point.
            if lo > hi {
                (lo, hi) = (hi, lo);
            }
        }
    }

    /// Seeded random targets (trends, ramps, steps and noise, some far outside the bounds):
    /// the projection meets the KKT conditions and reports the rate rows it leaves active.
    #[test]
    fn the_projection_is_the_optimum_of_random_chains() {
        let mut rng = Rng(20_261_224);
        let (mut length, mut birth) = ([0.0; 2 * N + 1], [0.0; 2 * N + 1]);
        for case in 0..400 {
            let t = 1 + (rng.next() * (N - 1) as f64) as usize;
            let b = ChainBounds {
                rate: rng.range(0.001, 0.05),
                velocity: rng.range(0.2, 2.0),
            };
            let v_now = rng.range(-b.velocity, b.velocity);
            let (slope, offset, noise) = (
                rng.range(-0.05, 0.05),
                rng.range(-3.0, 3.0),
                rng.range(0.0, 0.5),
            );
            let step_at = (rng.next() * t as f64) as usize;
            let step = rng.range(-2.0, 2.0);
            let mut w = [0.0; N];
            for k in 0..t {
                w[k] = offset
                    + slope * k as f64
                    + noise * (rng.next() - 0.5)
                    + if k >= step_at { step } else { 0.0 };
            }
            let mut v = w;
            let mut active = [0u8; N];
            assert!(
                project(
                    &mut v[..t],
                    &mut active[..t],
                    v_now,
                    b,
                    &mut length,
                    &mut birth,
                    8 * t + 16
                ),
                "case {case}: the projection gave up"
            );
            assert_optimal(&v[..t], &w[..t], v_now, b, case);
            let mut prev = v_now;
            for k in 0..t {
                let step = v[k] - prev;
                let expected = if (step - b.rate).abs() <= 1e-9 * b.rate {
                    RATE_UPPER
                } else if (step + b.rate).abs() <= 1e-9 * b.rate {
                    RATE_LOWER
                } else {
                    0
                };
                assert_eq!(active[k], expected, "case {case}: stage {k}'s rate row");
                prev = v[k];
            }
        }
    }

    /// Bad cases are refused, not guessed at: a first step that cannot reach the velocity
    /// bounds, scratch too small for the horizon, a move limit the data exceeds.
    #[test]
    fn the_projection_refuses_what_it_cannot_solve() {
        let b = ChainBounds {
            rate: 0.01,
            velocity: 1.0,
        };
        let (mut length, mut birth) = ([0.0; 21], [0.0; 21]);
        let mut active = [0u8; 10];
        let mut v = [0.0; 10];
        assert!(!project(
            &mut v,
            &mut active,
            1.5,
            b,
            &mut length,
            &mut birth,
            100
        ));
        assert!(!project(
            &mut v,
            &mut active,
            0.0,
            b,
            &mut length[..20],
            &mut birth[..20],
            100
        ));
        // Targets that swing across the whole domain every stage move many pieces.
        let mut swing = [0.0; 10];
        for (k, s) in swing.iter_mut().enumerate() {
            *s = if k % 2 == 0 { 5.0 } else { -5.0 };
        }
        let mut v = swing;
        assert!(!project(
            &mut v,
            &mut active,
            0.0,
            b,
            &mut length,
            &mut birth,
            2
        ));
        let mut v = swing;
        assert!(project(
            &mut v,
            &mut active,
            0.0,
            b,
            &mut length,
            &mut birth,
            1000
        ));
        assert_optimal(&v, &swing, 0.0, b, 0);
    }
}
