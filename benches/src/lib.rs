//! softcatch-benches: shared pieces of the timing harnesses.
//!
//! Every harness reports the same figures — median, tail percentiles and the worst case — so
//! that numbers from different binaries can be compared; [`Summary`] computes them.
#![forbid(unsafe_code)]
#![deny(missing_docs)]

pub mod clarabel_ref;
pub mod instructions;
pub mod replay;
pub mod sequences;

/// The planner's axes in its order, as the harnesses print them.
pub const AXIS_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

/// Order statistics of a set of measurements (any unit; the harnesses use µs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Summary {
    /// Number of samples.
    pub count: usize,
    /// Smallest sample.
    pub min: f64,
    /// Median (nearest rank).
    pub median: f64,
    /// 99th percentile (nearest rank).
    pub p99: f64,
    /// 99.9th percentile (nearest rank).
    pub p999: f64,
    /// Largest sample: the worst case observed.
    pub max: f64,
    /// Arithmetic mean.
    pub mean: f64,
}

impl Summary {
    /// Summarises `samples`; `None` if there are none or any is NaN.
    pub fn of(samples: &[f64]) -> Option<Self> {
        if samples.is_empty() || samples.iter().any(|x| x.is_nan()) {
            return None;
        }
        let mut sorted = samples.to_vec();
        sorted.sort_by(f64::total_cmp);
        let n = sorted.len();
        Some(Self {
            count: n,
            min: sorted[0],
            median: nearest_rank(&sorted, 0.5),
            p99: nearest_rank(&sorted, 0.99),
            p999: nearest_rank(&sorted, 0.999),
            max: sorted[n - 1],
            mean: sorted.iter().sum::<f64>() / n as f64,
        })
    }
}

/// The nearest-rank percentile: the smallest sample with at least a fraction `p` of the
/// samples at or below it. Never interpolates, so every figure reported was actually measured.
fn nearest_rank(sorted: &[f64], p: f64) -> f64 {
    let rank = (p * sorted.len() as f64).ceil() as usize;
    sorted[rank.clamp(1, sorted.len()) - 1]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_percentiles() {
        let xs: Vec<f64> = (1..=1000).rev().map(f64::from).collect();
        let s = Summary::of(&xs).unwrap();
        assert_eq!((s.count, s.min, s.max), (1000, 1.0, 1000.0));
        assert_eq!(s.median, 500.0);
        assert_eq!(s.p99, 990.0);
        assert_eq!(s.p999, 999.0);
        assert_eq!(s.mean, 500.5);
        let one = Summary::of(&[7.0]).unwrap();
        assert_eq!((one.median, one.p999, one.max), (7.0, 7.0, 7.0));
        assert_eq!(Summary::of(&[]), None);
        assert_eq!(Summary::of(&[1.0, f64::NAN]), None);
    }
}
