//! Learning from human demonstrations, run-time side (DESIGN §5–§6).
//!
//! The host learns offline (EM, KMP precomputation) and writes one model file; this module holds
//! what the 1 kHz loop evaluates from it, in fixed-size storage:
//! - [`stiffness`]: the human-arm endpoint stiffness model of Wu et al. (Sensors 2020), eq. (10)–(12)
//!   of the paper, used offline to turn markers and EMG into a stiffness per sample;
//! - [`vech`]: the Cholesky (vech) encoding of a stiffness matrix, whose every decoding is SPD;
//! - [`gmr`]: Gaussian mixture regression with one input and a fixed capacity of
//!   [`GMR_CAPACITY`] components, returning mean and covariance; [`gmr::HumanVariableStiffness`]
//!   wraps it into the stiffness-versus-displacement map;
//! - [`kmp`]: the kernelized movement primitive through the catching point, as a precomputed
//!   affine map of the catching point.
//!
//! Construction (`new`) validates everything once and returns a [`LearnError`] naming the field;
//! evaluation never allocates and never panics.

pub mod gmr;
pub mod kmp;
pub mod stiffness;
pub mod vech;

use core::fmt;

use crate::error::InputError;

pub use gmr::{GMR_CAPACITY, GaussianComponent, Gmr, GmrOutput, HumanVariableStiffness};
pub use kmp::{CatchingPoint, KMP_CAPACITY, Kmp, KmpOutput, KmpTables, PhaseWindow};
pub use stiffness::{ArmMarkers, StiffnessParams, arm_endpoint_stiffness};
pub use vech::{decode_stiffness, encode_stiffness};

/// Errors of building a learned model from its parameters.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum LearnError {
    /// A value is NaN, infinite or out of range; `index` is the element (component, point) it
    /// belongs to, if the field is a list.
    Input {
        /// Element of the list the value belongs to.
        index: Option<usize>,
        /// What is wrong, with the field's name.
        error: InputError,
    },
    /// A list is empty or longer than the fixed capacity.
    Count {
        /// Name of the list.
        field: &'static str,
        /// Number of elements given.
        given: usize,
        /// Smallest admissible number.
        min: usize,
        /// Capacity of the fixed-size storage.
        capacity: usize,
    },
    /// Two lists that must have the same length do not.
    LengthMismatch {
        /// Name of the shorter or longer list.
        field: &'static str,
        /// Its length.
        given: usize,
        /// The length it must have.
        expected: usize,
    },
    /// A matrix that must be symmetric positive definite is not.
    NotPositiveDefinite {
        /// Name of the matrix.
        field: &'static str,
        /// Element of the list the matrix belongs to.
        index: Option<usize>,
    },
}

impl LearnError {
    /// The name of the field this error is about.
    pub fn field(&self) -> &'static str {
        match *self {
            Self::Input { error, .. } => error.field(),
            Self::Count { field, .. }
            | Self::LengthMismatch { field, .. }
            | Self::NotPositiveDefinite { field, .. } => field,
        }
    }

    /// The element of the list the error is about, if any.
    pub fn index(&self) -> Option<usize> {
        match *self {
            Self::Input { index, .. } | Self::NotPositiveDefinite { index, .. } => index,
            Self::Count { .. } | Self::LengthMismatch { .. } => None,
        }
    }

    /// Attaches a list index to an [`InputError`].
    pub(crate) fn at(index: usize) -> impl Fn(InputError) -> Self {
        move |error| Self::Input {
            index: Some(index),
            error,
        }
    }
}

impl From<InputError> for LearnError {
    fn from(error: InputError) -> Self {
        Self::Input { index: None, error }
    }
}

impl fmt::Display for LearnError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::Input { index, error } => match index {
                Some(i) => write!(f, "element {i}: {error}"),
                None => error.fmt(f),
            },
            Self::Count {
                field,
                given,
                min,
                capacity,
            } => write!(
                f,
                "`{field}` has {given} elements, must have between {min} and {capacity}"
            ),
            Self::LengthMismatch {
                field,
                given,
                expected,
            } => write!(f, "`{field}` has {given} elements, expected {expected}"),
            Self::NotPositiveDefinite { field, index } => match index {
                Some(i) => write!(
                    f,
                    "`{field}` of element {i} is not symmetric positive definite"
                ),
                None => write!(f, "`{field}` is not symmetric positive definite"),
            },
        }
    }
}

impl core::error::Error for LearnError {
    fn source(&self) -> Option<&(dyn core::error::Error + 'static)> {
        match self {
            Self::Input { error, .. } => Some(error),
            _ => None,
        }
    }
}

/// Checks that `n` lies in `min..=capacity`.
pub(crate) fn count(
    field: &'static str,
    n: usize,
    min: usize,
    capacity: usize,
) -> Result<(), LearnError> {
    if (min..=capacity).contains(&n) {
        Ok(())
    } else {
        Err(LearnError::Count {
            field,
            given: n,
            min,
            capacity,
        })
    }
}

/// Relative tolerance of the symmetry check of a covariance or stiffness matrix.
pub const SYMMETRY_TOLERANCE: f64 = 1e-9;

/// `true` if `m` is symmetric (to [`SYMMETRY_TOLERANCE`] relative to its largest entry) and its
/// Cholesky factorisation succeeds.
pub(crate) fn is_spd<const N: usize>(m: &nalgebra::SMatrix<f64, N, N>) -> bool {
    let scale = m.amax();
    if !scale.is_finite() || scale <= 0.0 {
        return false;
    }
    if (m - m.transpose()).amax() > SYMMETRY_TOLERANCE * scale {
        return false;
    }
    nalgebra::linalg::Cholesky::new(*m).is_some()
}
