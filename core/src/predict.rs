//! Object prediction: ballistic flight under constant gravity.
//!
//! The paper predicts the falling object from its initial height alone ("thanks to its simple
//! free-falling kinematics", §II-B); we keep the same model but in 3D, from any position and
//! velocity, so an object tossed sideways or observed mid-flight is handled too. Air drag is
//! neglected: for the paper's 0.5 kg, r = 47.5 mm ball after a 0.27 m drop it changes the
//! velocity by well under 1 % (drag acceleration ≈ ½ρC_dA v²/m ≈ 0.04 m/s² at 2.3 m/s).
//!
//! All states are evaluated in closed form from the epoch state, so a sampled trajectory
//! accumulates no integration error however long the horizon.

use core::fmt;

use heapless::Vec;
use nalgebra::Vector3;

use crate::error::{InputError, all_finite, finite, positive};

/// Standard gravity in the robot base frame, m/s² (libfranka's default `{0, 0, −9.81}`).
pub const GRAVITY: Vector3<f64> = Vector3::new(0.0, 0.0, -9.81);

/// Errors of the predictor.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum PredictError {
    /// A value is NaN, infinite or not positive where it must be.
    Input(InputError),
    /// More samples were requested than the output buffer can hold.
    HorizonExceedsCapacity {
        /// Samples requested.
        requested: usize,
        /// Buffer capacity.
        capacity: usize,
    },
}

impl From<InputError> for PredictError {
    fn from(e: InputError) -> Self {
        Self::Input(e)
    }
}

impl fmt::Display for PredictError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Input(e) => e.fmt(f),
            Self::HorizonExceedsCapacity {
                requested,
                capacity,
            } => write!(
                f,
                "`steps` = {requested} exceeds the trajectory buffer capacity {capacity}"
            ),
        }
    }
}

impl core::error::Error for PredictError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Input(e) => Some(e),
            Self::HorizonExceedsCapacity { .. } => None,
        }
    }
}

/// Position and velocity of the object at a time relative to the predictor's epoch.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObjectState {
    /// Time since the epoch, s.
    pub time: f64,
    /// Position of the object's centre in `O`, m.
    pub position: Vector3<f64>,
    /// Velocity in `O`, m/s.
    pub velocity: Vector3<f64>,
}

/// Which crossing of a height [`Ballistic::time_to_height`] looks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Crossing {
    /// The first time at or after the epoch at which the height is reached, going up or down.
    First,
    /// The first time at or after the epoch at which the height is reached while not rising
    /// (ż ≤ 0): where a falling object meets a plate or the floor.
    #[default]
    Descending,
}

/// How a sampled horizon ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HorizonEnd {
    /// The object reaches the stop height after `steps` samples (the last sample is the first
    /// one at or below it).
    ReachedHeight {
        /// Number of samples written.
        steps: usize,
    },
    /// The buffer filled before the object reached the stop height.
    CapacityReached {
        /// Number of samples written (the capacity).
        steps: usize,
    },
}

impl HorizonEnd {
    /// Number of samples written.
    pub fn steps(self) -> usize {
        match self {
            Self::ReachedHeight { steps } | Self::CapacityReached { steps } => steps,
        }
    }
}

/// Ballistic motion from a known state: p(t) = p₀ + v₀t + ½gt², v(t) = v₀ + gt.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ballistic {
    position: Vector3<f64>,
    velocity: Vector3<f64>,
    gravity: Vector3<f64>,
}

impl Ballistic {
    /// Flight from position `position` (m) and velocity `velocity` (m/s) at the epoch under the
    /// acceleration `gravity` (m/s², in `O`; usually [`GRAVITY`]).
    pub fn new(
        position: Vector3<f64>,
        velocity: Vector3<f64>,
        gravity: Vector3<f64>,
    ) -> Result<Self, PredictError> {
        all_finite("object.position", position.iter())?;
        all_finite("object.velocity", velocity.iter())?;
        all_finite("gravity", gravity.iter())?;
        Ok(Self {
            position,
            velocity,
            gravity,
        })
    }

    /// An object released at rest from `position` under standard gravity.
    pub fn free_fall(position: Vector3<f64>) -> Result<Self, PredictError> {
        Self::new(position, Vector3::zeros(), GRAVITY)
    }

    /// The gravity vector, m/s².
    pub fn gravity(&self) -> Vector3<f64> {
        self.gravity
    }

    /// Whether `other` (epoch `other_epoch`) predicts this flight (epoch `epoch`): the same
    /// gravity and, at time `at`, the same position and velocity to rounding (1e-12 relative),
    /// hence the same parabola. A tracker that re-sends its estimate at every sample gives a new
    /// epoch each time, not a new flight.
    pub fn same_flight(&self, epoch: f64, other: &Ballistic, other_epoch: f64, at: f64) -> bool {
        self.same_flight_axes(epoch, other, other_epoch, at)
            .iter()
            .all(|&same| same)
    }

    /// [`Self::same_flight`] along each axis of `O` on its own: the motion along an axis
    /// depends only on its own components of the state and of gravity, so an estimate that
    /// moves along z alone (a new height, or an integrator's rounding of the fall) is still
    /// the same flight along x and y.
    pub fn same_flight_axes(
        &self,
        epoch: f64,
        other: &Ballistic,
        other_epoch: f64,
        at: f64,
    ) -> [bool; 3] {
        let (a, b) = (self.state_at(at - epoch), other.state_at(at - other_epoch));
        let close = |p: f64, q: f64| libm::fabs(p - q) <= 1e-12 * (1.0 + libm::fabs(q));
        core::array::from_fn(|i| {
            self.gravity[i] == other.gravity[i]
                && close(a.position[i], b.position[i])
                && close(a.velocity[i], b.velocity[i])
        })
    }

    /// The state `t` seconds after the epoch (t may be negative: the past of the same flight).
    pub fn state_at(&self, t: f64) -> ObjectState {
        ObjectState {
            time: t,
            position: self.position + self.velocity * t + self.gravity * (0.5 * t * t),
            velocity: self.velocity + self.gravity * t,
        }
    }

    /// The earliest time t ≥ 0 at which the object's centre is at height `z` (m, in `O`), or
    /// `None` if it never gets there (closed form, no iteration).
    pub fn time_to_height(&self, z: f64, crossing: Crossing) -> Option<f64> {
        if !z.is_finite() {
            return None;
        }
        // ½g_z t² + v_z t + (z₀ − z) = 0.
        let (a, b, c) = (0.5 * self.gravity.z, self.velocity.z, self.position.z - z);
        let accept = |t: f64| {
            t >= 0.0
                && match crossing {
                    Crossing::First => true,
                    Crossing::Descending => b + 2.0 * a * t <= 0.0,
                }
        };
        let mut roots = [f64::NAN; 2];
        if a == 0.0 {
            if b != 0.0 {
                roots[0] = -c / b;
            } else if c == 0.0 {
                roots[0] = 0.0;
            }
        } else {
            let mut disc = b * b - 4.0 * a * c;
            // A height touched only at the apex gives disc = 0 exactly, which rounding can turn
            // into a tiny negative number: accept it as the tangent it is.
            let rounding = 8.0 * f64::EPSILON * (b * b + (4.0 * a * c).abs());
            if disc < -rounding {
                return None;
            }
            disc = disc.max(0.0);
            // The cancellation-free pair: q = −(b + sign(b)√disc)/2, roots q/a and c/q.
            let q = -0.5 * (b + libm::copysign(libm::sqrt(disc), b));
            roots[0] = q / a;
            roots[1] = if q != 0.0 { c / q } else { roots[0] };
            if roots[1] < roots[0] {
                roots.swap(0, 1);
            }
        }
        roots.into_iter().find(|&t| accept(t))
    }

    /// Number of control steps of `dt` seconds until the object descends to height `z`:
    /// ⌈t(z)/dt⌉, or `None` if it never does.
    pub fn steps_to_height(&self, z: f64, dt: f64) -> Result<Option<usize>, PredictError> {
        positive("dt", dt)?;
        finite("z", z)?;
        Ok(self.time_to_height(z, Crossing::Descending).map(|t| {
            let steps = libm::ceil(t / dt);
            // Saturate rather than wrap for absurd horizons (t/dt beyond usize).
            if steps >= usize::MAX as f64 {
                usize::MAX
            } else {
                steps as usize
            }
        }))
    }

    /// Writes `steps` samples at t = t₀ + k·dt, k = 0..steps, into `out` (cleared first).
    pub fn sample<const N: usize>(
        &self,
        t0: f64,
        dt: f64,
        steps: usize,
        out: &mut Vec<ObjectState, N>,
    ) -> Result<(), PredictError> {
        finite("t0", t0)?;
        positive("dt", dt)?;
        if steps > N {
            return Err(PredictError::HorizonExceedsCapacity {
                requested: steps,
                capacity: N,
            });
        }
        out.clear();
        for k in 0..steps {
            // Cannot fail: steps ≤ N was checked above.
            let _ = out.push(self.state_at(t0 + k as f64 * dt));
        }
        Ok(())
    }

    /// Writes samples at t = t₀ + k·dt until the first one whose centre is at or below
    /// `stop_height` (included), or until `out` is full.
    pub fn sample_until_height<const N: usize>(
        &self,
        t0: f64,
        dt: f64,
        stop_height: f64,
        out: &mut Vec<ObjectState, N>,
    ) -> Result<HorizonEnd, PredictError> {
        finite("t0", t0)?;
        positive("dt", dt)?;
        finite("stop_height", stop_height)?;
        out.clear();
        for k in 0..N {
            let s = self.state_at(t0 + k as f64 * dt);
            let _ = out.push(s);
            if s.position.z <= stop_height && s.velocity.z <= 0.0 {
                return Ok(HorizonEnd::ReachedHeight { steps: k + 1 });
            }
        }
        Ok(HorizonEnd::CapacityReached { steps: N })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn free_fall_matches_the_textbook() {
        // The paper's drop: 0.27 m above the plate reaches √(2 g h) ≈ 2.30 m/s.
        let b = Ballistic::free_fall(Vector3::new(0.4, 0.0, 0.77)).unwrap();
        let t = b.time_to_height(0.5, Crossing::Descending).unwrap();
        assert!(close(t, libm::sqrt(2.0 * 0.27 / 9.81), 1e-15));
        let s = b.state_at(t);
        assert!(close(s.velocity.z, -libm::sqrt(2.0 * 9.81 * 0.27), 1e-12));
        assert!(close(s.position.z, 0.5, 1e-15));
        assert_eq!((s.position.x, s.velocity.x), (0.4, 0.0));
        // Never reaches a height above the release point.
        assert_eq!(b.time_to_height(0.8, Crossing::First), None);
        // Already at the height: t = 0.
        assert_eq!(b.time_to_height(0.77, Crossing::First), Some(0.0));
    }

    #[test]
    fn thrown_up_object_crosses_twice() {
        // z(t) = 1 + 4.905 t − 4.905 t²: crosses z = 1 at t = 0 (rising) and t = 1 (falling).
        let b = Ballistic::new(
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(0.0, 0.0, 4.905),
            GRAVITY,
        )
        .unwrap();
        assert_eq!(b.time_to_height(1.0, Crossing::First), Some(0.0));
        assert!(close(
            b.time_to_height(1.0, Crossing::Descending).unwrap(),
            1.0,
            1e-15
        ));
        // Apex at t = 0.5, z = 2.22625: reached exactly once (a tangent, disc = 0).
        let apex = 1.0 + 4.905 * 0.5 - 4.905 * 0.25;
        let t = b.time_to_height(apex, Crossing::First).unwrap();
        assert!(close(t, 0.5, 1e-7));
        assert_eq!(b.time_to_height(apex + 1e-6, Crossing::First), None);
        // z = 1.5 is crossed symmetrically about the apex.
        let up = b.time_to_height(1.5, Crossing::First).unwrap();
        let down = b.time_to_height(1.5, Crossing::Descending).unwrap();
        assert!(up < 0.5 && down > 0.5 && close(up + down, 1.0, 1e-12));
        assert!(close(b.state_at(up).position.z, 1.5, 1e-12));
        assert!(close(b.state_at(down).position.z, 1.5, 1e-12));
    }

    #[test]
    fn sideways_gravity_and_no_gravity() {
        // Without vertical gravity the motion along z is linear.
        let b = Ballistic::new(
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(1.0, 0.0, -0.5),
            Vector3::new(-9.81, 0.0, 0.0),
        )
        .unwrap();
        assert!(close(
            b.time_to_height(0.0, Crossing::Descending).unwrap(),
            2.0,
            1e-15
        ));
        let s = b.state_at(2.0);
        assert!(close(s.position.x, 2.0 - 0.5 * 9.81 * 4.0, 1e-12));
        let at_rest = Ballistic::new(Vector3::zeros(), Vector3::zeros(), Vector3::zeros()).unwrap();
        assert_eq!(at_rest.time_to_height(0.0, Crossing::First), Some(0.0));
        assert_eq!(at_rest.time_to_height(1.0, Crossing::First), None);
    }

    #[test]
    fn sampled_trajectory_is_exact_and_bounded() {
        let b = Ballistic::free_fall(Vector3::new(0.0, 0.0, 0.77)).unwrap();
        let mut buf: Vec<ObjectState, 512> = Vec::new();
        b.sample(0.0, 1e-3, 300, &mut buf).unwrap();
        assert_eq!(buf.len(), 300);
        for (k, s) in buf.iter().enumerate() {
            let t = k as f64 * 1e-3;
            assert!(close(s.position.z, 0.77 - 0.5 * 9.81 * t * t, 1e-15));
            assert!(close(s.velocity.z, -9.81 * t, 1e-15));
        }
        assert_eq!(
            b.sample(0.0, 1e-3, 513, &mut buf),
            Err(PredictError::HorizonExceedsCapacity {
                requested: 513,
                capacity: 512
            })
        );
        // To the floor: t = √(2·0.77/9.81) = 0.39621 s, so ⌈396.21⌉ = 397 steps, and the first
        // sample at or below the floor is k = 397, the 398th.
        let end = b.sample_until_height(0.0, 1e-3, 0.0, &mut buf).unwrap();
        assert_eq!(end, HorizonEnd::ReachedHeight { steps: 398 });
        assert_eq!(b.steps_to_height(0.0, 1e-3).unwrap(), Some(397));
        assert!(buf[396].position.z > 0.0 && buf[397].position.z <= 0.0);
        let mut small: Vec<ObjectState, 100> = Vec::new();
        let end = b.sample_until_height(0.0, 1e-3, 0.0, &mut small).unwrap();
        assert_eq!(end, HorizonEnd::CapacityReached { steps: 100 });
    }

    #[test]
    fn bad_inputs_are_errors() {
        assert_eq!(
            Ballistic::free_fall(Vector3::new(0.0, f64::NAN, 0.0)),
            Err(PredictError::Input(InputError::NonFinite {
                field: "object.position"
            }))
        );
        let b = Ballistic::free_fall(Vector3::new(0.0, 0.0, 1.0)).unwrap();
        let mut buf: Vec<ObjectState, 8> = Vec::new();
        assert!(matches!(
            b.sample(0.0, 0.0, 4, &mut buf),
            Err(PredictError::Input(InputError::NotPositive {
                field: "dt",
                ..
            }))
        ));
        assert!(b.steps_to_height(f64::NAN, 1e-3).is_err());
        assert_eq!(b.time_to_height(f64::INFINITY, Crossing::First), None);
    }
}
