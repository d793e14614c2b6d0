//! The one error type of the core. The Python bindings map each variant onto a subclass of
//! `facers.FacersError` (see `py/errors.rs`).

use std::fmt;

/// What went wrong with an input; `arg` always names the offending argument.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum CoreError {
    /// An array has the wrong shape.
    #[error("{arg}: expected shape {expected}, got {actual}")]
    Shape {
        /// The argument's name.
        arg: &'static str,
        /// The expected shape, e.g. `(N, 3)`.
        expected: String,
        /// The actual shape.
        actual: String,
    },
    /// A value is out of its domain (σ ≤ 0, t outside [0, 1], an empty array, ...).
    #[error("{arg}: {msg}")]
    Value {
        /// The argument's name.
        arg: &'static str,
        /// What is wrong with it.
        msg: String,
    },
    /// An index (a triangle corner, a vertex id) is out of range.
    #[error("{arg}: index {index} at position {position} is out of range for {len} {what}")]
    Index {
        /// The argument's name.
        arg: &'static str,
        /// The offending index.
        index: i64,
        /// Where it stands in the flattened array.
        position: usize,
        /// How many items it may index.
        len: usize,
        /// What it indexes ("vertices", "points").
        what: &'static str,
    },
    /// A float input holds NaN or infinity.
    #[error("{arg}: element {position} is not finite ({value})")]
    NonFinite {
        /// The argument's name.
        arg: &'static str,
        /// Where it stands in the flattened array.
        position: usize,
        /// The offending value.
        value: Finite,
    },
}

/// A non-finite value, printed as numpy prints it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Finite(pub f64);

impl fmt::Display for Finite {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        if self.0.is_nan() {
            write!(f, "nan")
        } else if self.0 > 0.0 {
            write!(f, "inf")
        } else {
            write!(f, "-inf")
        }
    }
}

/// Result with [`CoreError`].
pub type Result<T> = std::result::Result<T, CoreError>;

impl CoreError {
    /// A [`CoreError::Value`].
    pub fn value(arg: &'static str, msg: impl Into<String>) -> Self {
        CoreError::Value { arg, msg: msg.into() }
    }

    /// A [`CoreError::Shape`].
    pub fn shape(arg: &'static str, expected: impl Into<String>, actual: &[usize]) -> Self {
        let dims: Vec<String> = actual.iter().map(|d| d.to_string()).collect();
        let actual = if dims.len() == 1 {
            format!("({},)", dims[0])
        } else {
            format!("({})", dims.join(", "))
        };
        CoreError::Shape {
            arg,
            expected: expected.into(),
            actual,
        }
    }
}

/// Checks that every value is finite.
pub fn check_finite_f32(arg: &'static str, values: &[f32]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(position) => Err(CoreError::NonFinite {
            arg,
            position,
            value: Finite(f64::from(values[position])),
        }),
    }
}

/// Checks that every value is finite.
pub fn check_finite_f64(arg: &'static str, values: &[f64]) -> Result<()> {
    match values.iter().position(|v| !v.is_finite()) {
        None => Ok(()),
        Some(position) => Err(CoreError::NonFinite {
            arg,
            position,
            value: Finite(values[position]),
        }),
    }
}

/// Checks that every index is below `len`.
pub fn check_indices(arg: &'static str, indices: &[u32], len: usize, what: &'static str) -> Result<()> {
    match indices.iter().position(|&i| i as usize >= len) {
        None => Ok(()),
        Some(position) => Err(CoreError::Index {
            arg,
            index: i64::from(indices[position]),
            position,
            len,
            what,
        }),
    }
}
