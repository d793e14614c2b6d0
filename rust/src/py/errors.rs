//! The one mapping from [`CoreError`] to Python exceptions. The exception classes are defined in
//! Python (`facers/errors.py`, all subclasses of `facers.FacersError`) so that Python code can
//! raise and catch the same types.

use pyo3::prelude::*;
use pyo3::types::PyModule;

use crate::error::CoreError;

fn class_name(err: &CoreError) -> &'static str {
    match err {
        CoreError::Shape { .. } => "ShapeError",
        CoreError::Value { .. } => "InputError",
        CoreError::Index { .. } => "IndexRangeError",
        CoreError::NonFinite { .. } => "NonFiniteError",
    }
}

/// Converts a core error into the matching `facers.errors` exception.
pub fn to_pyerr(py: Python<'_>, err: CoreError) -> PyErr {
    let message = err.to_string();
    let class = PyModule::import(py, "facers.errors").and_then(|m| m.getattr(class_name(&err)));
    match class {
        Ok(class) => match class.call1((message,)) {
            Ok(instance) => PyErr::from_value(instance),
            Err(e) => e,
        },
        Err(e) => e,
    }
}

/// `Result<T, CoreError>` into `PyResult<T>`.
pub trait IntoPyResult<T> {
    /// Maps the error with [`to_pyerr`].
    fn into_py_result(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> IntoPyResult<T> for Result<T, CoreError> {
    fn into_py_result(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_pyerr(py, e))
    }
}
