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
    /// An input asks for more memory than a documented limit allows, or than the allocator
    /// could give: refused before allocating or allocated fallibly, never an abort.
    #[error("{arg}: {what} would need {bytes} bytes ({}, {elements} elements): {reason}", Bytes(*.bytes))]
    Size {
        /// The argument whose size asked for it.
        arg: &'static str,
        /// What was to be allocated ("the output image", "the depth map").
        what: String,
        /// How many elements (values, pixels' bytes, entries) were asked for.
        elements: u128,
        /// How many bytes that is.
        bytes: u128,
        /// Refused by a limit, or the allocation failed.
        reason: SizeReason,
    },
    /// A bug: a kernel panicked (the bindings catch it so that it never unwinds into Python).
    #[error("internal error in {context} (a bug in facers, please report it): {message}")]
    Internal {
        /// The kernel or binding.
        context: &'static str,
        /// The panic's message.
        message: String,
    },
}

/// Why a [`CoreError::Size`] was raised.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SizeReason {
    /// The allocation failed: the machine, or the process's address-space limit
    /// (`ulimit -v`), has not that much memory left.
    OutOfMemory,
    /// Beyond a documented limit, stated in the text (e.g. "more than 16384 pixels a side").
    Limit(String),
}

impl fmt::Display for SizeReason {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SizeReason::OutOfMemory => write!(f, "out of memory"),
            SizeReason::Limit(limit) => write!(f, "{limit}"),
        }
    }
}

/// A byte count for people: `1.5 GiB`, `512 KiB`, `17 bytes`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Bytes(pub u128);

impl fmt::Display for Bytes {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        const UNITS: [&str; 6] = ["KiB", "MiB", "GiB", "TiB", "PiB", "EiB"];
        if self.0 < 1024 {
            return write!(f, "{} bytes", self.0);
        }
        let mut value = self.0 as f64 / 1024.0;
        let mut unit = 0;
        while value >= 1024.0 && unit + 1 < UNITS.len() {
            value /= 1024.0;
            unit += 1;
        }
        write!(f, "{value:.1} {}", UNITS[unit])
    }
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

    /// A [`CoreError::Size`]: `elements` values of `item` bytes each.
    pub fn size(
        arg: &'static str,
        what: impl Into<String>,
        elements: u128,
        item: usize,
        reason: SizeReason,
    ) -> Self {
        CoreError::Size {
            arg,
            what: what.into(),
            elements,
            bytes: elements.saturating_mul(item as u128),
            reason,
        }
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

/// Checks that every index is in `0..len` (unsigned or signed indices). The test runs first as
/// one pass without an early exit, which vectorizes; only a failing array is searched again
/// for the first offending position.
pub fn check_indices<T: Copy + Into<i64>>(
    arg: &'static str,
    indices: &[T],
    len: usize,
    what: &'static str,
) -> Result<()> {
    let n = i64::try_from(len).unwrap_or(i64::MAX);
    let inside = |i: T| {
        let i: i64 = i.into();
        (i >= 0) & (i < n)
    };
    if indices.iter().fold(true, |ok, &i| ok & inside(i)) {
        return Ok(());
    }
    let position = indices.iter().position(|&i| !inside(i)).unwrap_or(0);
    Err(CoreError::Index {
        arg,
        index: indices[position].into(),
        position,
        len,
        what,
    })
}

/// The number of rows of `channels` values in `values` (a flattened `(K, C)` array). Errors:
/// `channels` 0 or `values` not whole rows ([`CoreError::Value`] naming `arg`).
pub fn rows_of<T>(arg: &'static str, values: &[T], channels: usize) -> Result<usize> {
    if channels == 0 || !values.len().is_multiple_of(channels) {
        return Err(CoreError::value(
            arg,
            format!(
                "expected (K, C) values with C >= 1, got {} values for C = {channels}",
                values.len()
            ),
        ));
    }
    Ok(values.len() / channels)
}
