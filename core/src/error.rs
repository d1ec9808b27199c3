//! Error and status conventions.
//!
//! softcatch separates two kinds of outcome, as OSQP and Clarabel do:
//! - **errors** — something the caller must fix: a setting out of range, a model that is not
//!   positive definite, a NaN in an input. They are `#[non_exhaustive]` enums implementing
//!   [`core::error::Error`], returned as `Err` before any work is done, and each one names the
//!   offending field;
//! - **statuses** — how a correct call turned out at run time (solved, iteration cap reached,
//!   object separating, direction singular, …). They are plain `Copy` enums or flags in the
//!   result, never `Err`, and a caller on the real-time path acts on them (usually by degrading
//!   to a safe hold) rather than propagating them.
//!
//! [`InputError`] is the shared vocabulary for bad values; each module's own error type wraps it
//! and adds what only that module can detect. The checks [`finite`], [`all_finite`],
//! [`positive`], [`non_negative`] and [`in_range`] build it, here and in the host-side crates.

use core::fmt;

/// A value handed to the core that cannot be used, with the name of the field that held it.
///
/// `field` is a path such as `"robot_state.mass"` or `"object_mass"`, so that an operator reading
/// a log knows exactly what to fix.
#[derive(Debug, Clone, Copy, PartialEq)]
#[non_exhaustive]
pub enum InputError {
    /// The field holds NaN or ±∞.
    NonFinite {
        /// Name of the offending field.
        field: &'static str,
    },
    /// The field must be strictly positive.
    NotPositive {
        /// Name of the offending field.
        field: &'static str,
        /// The value that was given.
        value: f64,
    },
    /// The field must lie in the closed interval `[min, max]`.
    OutOfRange {
        /// Name of the offending field.
        field: &'static str,
        /// The value that was given.
        value: f64,
        /// Smallest admissible value.
        min: f64,
        /// Largest admissible value.
        max: f64,
    },
    /// The field has the right type but not the required structure (e.g. a rotation block that
    /// is not orthonormal, a homogeneous transform whose last row is not `[0 0 0 1]`).
    Malformed {
        /// Name of the offending field.
        field: &'static str,
        /// What is wrong with it.
        reason: &'static str,
    },
}

impl InputError {
    /// The name of the field this error is about.
    pub fn field(&self) -> &'static str {
        match *self {
            Self::NonFinite { field }
            | Self::NotPositive { field, .. }
            | Self::OutOfRange { field, .. }
            | Self::Malformed { field, .. } => field,
        }
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match *self {
            Self::NonFinite { field } => write!(f, "`{field}` contains NaN or infinity"),
            Self::NotPositive { field, value } => {
                write!(f, "`{field}` must be > 0, got {value}")
            }
            Self::OutOfRange {
                field,
                value,
                min,
                max,
            } => write!(f, "`{field}` must lie in [{min}, {max}], got {value}"),
            Self::Malformed { field, reason } => write!(f, "`{field}` is malformed: {reason}"),
        }
    }
}

impl core::error::Error for InputError {}

/// `Ok(x)` if `x` is finite.
pub fn finite(field: &'static str, x: f64) -> Result<f64, InputError> {
    if x.is_finite() {
        Ok(x)
    } else {
        Err(InputError::NonFinite { field })
    }
}

/// `Ok(())` if every element is finite.
pub fn all_finite<'a>(
    field: &'static str,
    values: impl IntoIterator<Item = &'a f64>,
) -> Result<(), InputError> {
    if values.into_iter().all(|x| x.is_finite()) {
        Ok(())
    } else {
        Err(InputError::NonFinite { field })
    }
}

/// [`all_finite`] for a long slice (a horizon's worth): one pass without an early exit, the
/// exponent bits all set (∞ or NaN) or-ed up, which compiles to wide integer operations instead
/// of a branch per element. The slices it checks are finite but for faults.
pub fn all_finite_slice(field: &'static str, values: &[f64]) -> Result<(), InputError> {
    const EXPONENT: u64 = 0x7ff0_0000_0000_0000;
    let non_finite = values
        .iter()
        .fold(false, |any, x| any | ((x.to_bits() & EXPONENT) == EXPONENT));
    if non_finite {
        Err(InputError::NonFinite { field })
    } else {
        Ok(())
    }
}

/// `Ok(x)` if `x` is finite and strictly positive.
pub fn positive(field: &'static str, x: f64) -> Result<f64, InputError> {
    finite(field, x)?;
    if x > 0.0 {
        Ok(x)
    } else {
        Err(InputError::NotPositive { field, value: x })
    }
}

/// `Ok(x)` if `x` is finite and not negative.
pub fn non_negative(field: &'static str, x: f64) -> Result<f64, InputError> {
    in_range(field, x, 0.0, f64::MAX)
}

/// `Ok(x)` if `x` is finite and `min ≤ x ≤ max`.
pub fn in_range(field: &'static str, x: f64, min: f64, max: f64) -> Result<f64, InputError> {
    finite(field, x)?;
    if (min..=max).contains(&x) {
        Ok(x)
    } else {
        Err(InputError::OutOfRange {
            field,
            value: x,
            min,
            max,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::string::ToString;

    #[test]
    fn checks_name_the_field_and_value() {
        assert_eq!(
            finite("a.b", f64::NAN),
            Err(InputError::NonFinite { field: "a.b" })
        );
        assert_eq!(finite("a.b", 2.0), Ok(2.0));
        assert_eq!(
            positive("mass", 0.0),
            Err(InputError::NotPositive {
                field: "mass",
                value: 0.0
            })
        );
        assert_eq!(
            positive("mass", f64::INFINITY),
            Err(InputError::NonFinite { field: "mass" })
        );
        let e = in_range("restitution", 1.5, 0.0, 1.0).unwrap_err();
        assert_eq!(e.field(), "restitution");
        assert_eq!(e.to_string(), "`restitution` must lie in [0, 1], got 1.5");
        assert!(all_finite("q", &[1.0, 2.0]).is_ok());
        assert!(all_finite("q", &[1.0, f64::NEG_INFINITY]).is_err());
        // The slice check: every kind of finite value passes; every infinity and NaN (quiet,
        // signalling, either sign) fails, wherever it sits, as the element-wise check says.
        let finite = [
            0.0,
            -0.0,
            5e-324,
            -f64::MIN_POSITIVE,
            f64::MAX,
            f64::MIN,
            1.5,
        ];
        let mut values = [0.25; 97];
        values[..finite.len()].copy_from_slice(&finite);
        assert!(all_finite_slice("v", &values).is_ok());
        let bad = [
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001),
            f64::from_bits(0xfff8_0000_0000_0001),
        ];
        for (n, &x) in bad.iter().enumerate() {
            for at in [0, 1, 31, 96] {
                let mut v = values;
                v[at] = x;
                let e = Err(InputError::NonFinite { field: "v" });
                assert_eq!(all_finite_slice("v", &v), e, "bad value {n} at {at}");
                assert_eq!(all_finite("v", &v), e, "bad value {n} at {at}");
            }
        }
    }
}
