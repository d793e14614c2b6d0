//! The one mapping from [`CoreError`] to Python exceptions. The exception classes are defined in
//! Python (`facers/errors.py`, all subclasses of `facers.FacersError`) so that Python code can
//! raise and catch the same types.

use pyo3::prelude::*;
use pyo3::types::{PyDict, PyModule};

use crate::error::CoreError;

fn class_name(err: &CoreError) -> &'static str {
    match err {
        CoreError::Shape { .. } => "ShapeError",
        CoreError::Value { .. } => "InputError",
        CoreError::Index { .. } => "IndexRangeError",
        CoreError::NonFinite { .. } => "NonFiniteError",
        CoreError::Size { .. } => "SizeError",
        CoreError::Internal { .. } => "InternalError",
    }
}

/// Converts a core error into the matching `facers.errors` exception. A `SizeError` also gets
/// the argument, the elements and the bytes as attributes.
pub fn to_pyerr(py: Python<'_>, err: CoreError) -> PyErr {
    let message = err.to_string();
    let class = PyModule::import(py, "facers.errors").and_then(|m| m.getattr(class_name(&err)));
    let instance = class.and_then(|class| match &err {
        CoreError::Size {
            arg, elements, bytes, ..
        } => {
            let kwargs = PyDict::new(py);
            kwargs.set_item("argument", *arg)?;
            kwargs.set_item("elements", *elements)?;
            kwargs.set_item("nbytes", *bytes)?;
            class.call((message,), Some(&kwargs))
        }
        _ => class.call1((message,)),
    });
    match instance {
        Ok(instance) => PyErr::from_value(instance),
        Err(e) => e,
    }
}

/// A bug's error, for the bindings' own "cannot happen" cases (a result whose shape does not
/// match its buffer).
pub fn internal(context: &'static str, message: impl std::fmt::Display) -> CoreError {
    CoreError::Internal {
        context,
        message: message.to_string(),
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
