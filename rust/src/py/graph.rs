//! Bindings of the mesh-graph kernels (`crate::graph`): heat diffusion of per-vertex values.

use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray2, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::prelude::*;

use super::arrays::slice;
use super::errors::{IntoPyResult, internal, to_pyerr};
use crate::mem::guarded;

/// `diffuse(indptr, indices, data, values, iterations)`: `values` (n, C) float64 after
/// `iterations` products with the (n, n) CSR matrix (`indptr` (n + 1,) int32, `indices` and
/// `data` (nnz,) int32 / float64), bit for bit scipy's `step @ col` repeated per column
/// ([`crate::graph::diffuse`]). Returns (n, C) float64.
#[pyfunction]
fn diffuse<'py>(
    py: Python<'py>,
    indptr: PyReadonlyArray1<'py, i32>,
    indices: PyReadonlyArray1<'py, i32>,
    data: PyReadonlyArray1<'py, f64>,
    values: PyReadonlyArray2<'py, f64>,
    iterations: usize,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (indptr, _) = slice("indptr", &indptr, &[None], "(n + 1,)").into_py_result(py)?;
    let (indices, _) = slice("indices", &indices, &[None], "(nnz,)").into_py_result(py)?;
    let (data, _) = slice("data", &data, &[None], "(nnz,)").into_py_result(py)?;
    let n = indptr.len().saturating_sub(1);
    let (vals, shape) =
        slice("values", &values, &[Some(n), None], &format!("({n}, C)")).into_py_result(py)?;
    let out = py
        .detach(|| {
            guarded("diffuse", || {
                let step = crate::graph::Csr::new("step", indptr, indices, data)?;
                crate::graph::diffuse(&step, vals, shape[1], iterations)
            })
        })
        .into_py_result(py)?;
    let arr = Array2::from_shape_vec((shape[0], shape[1]), out)
        .map_err(|e| to_pyerr(py, internal("the values' shape", e)))?;
    Ok(arr.into_pyarray(py))
}

/// Adds this domain's functions to `facers._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(diffuse, m)?)?;
    Ok(())
}
