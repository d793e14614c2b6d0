//! Bindings of the RBF interpolant of eq. 3 (`crate::rbf`).

use numpy::{IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::prelude::*;

use super::arrays;
use super::errors::IntoPyResult;
use crate::error::CoreError;
use crate::mem::guarded;
use crate::rbf::{self, Simd};

/// [`arrays::slice`] for a 2-D array that must be C-contiguous: `as_slice` also accepts
/// Fortran-ordered arrays, whose memory order would be misread as row-major.
fn c_slice<'a>(
    arg: &'static str,
    array: &'a PyReadonlyArray2<'_, f64>,
    dims: &[Option<usize>],
    expected: &str,
) -> Result<(&'a [f64], Vec<usize>), CoreError> {
    let (data, shape) = arrays::slice(arg, array, dims, expected)?;
    if !array.is_c_contiguous() {
        return Err(CoreError::value(
            arg,
            "array must be C-contiguous (use np.ascontiguousarray)",
        ));
    }
    Ok((data, shape))
}

/// `rbf_eval(points, centers, coeffs, affine, sigma, simd=None)`: eq. 3 at `(N, 3)` points for
/// `(n, 3)` centres, `(n, k)` coefficients and a `(4, k)` affine block, all C-contiguous float64;
/// returns `(N, k)` float64. `simd` forces an instruction set (`"avx512"`, `"avx2-fma"`,
/// `"portable"`; default: the best this CPU has).
#[pyfunction]
#[pyo3(signature = (points, centers, coeffs, affine, sigma, simd = None))]
fn rbf_eval<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    centers: PyReadonlyArray2<'py, f64>,
    coeffs: PyReadonlyArray2<'py, f64>,
    affine: PyReadonlyArray2<'py, f64>,
    sigma: f64,
    simd: Option<&str>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let simd = match simd {
        None => Simd::detect(),
        Some(name) => Simd::from_name(name)
            .ok_or_else(|| CoreError::value("simd", format!("unknown instruction set {name:?}")))
            .into_py_result(py)?,
    };
    let (p, p_shape) = c_slice("points", &points, &[None, Some(3)], "(N, 3)").into_py_result(py)?;
    let (c, c_shape) = c_slice("centers", &centers, &[None, Some(3)], "(n, 3)").into_py_result(py)?;
    let n = c_shape[0];
    let (w, w_shape) =
        c_slice("coeffs", &coeffs, &[Some(n), None], &format!("({n}, k)")).into_py_result(py)?;
    let k = w_shape[1];
    let (a, _) = c_slice("affine", &affine, &[Some(4), Some(k)], &format!("(4, {k})")).into_py_result(py)?;
    // The kernel reads the borrowed buffers with the GIL released; it allocates its output.
    let values = py
        .detach(|| guarded("rbf_eval", || rbf::eval_with(simd, p, c, w, a, k, sigma)))
        .into_py_result(py)?;
    values.into_pyarray(py).reshape([p_shape[0], k])
}

/// `rbf_simd() -> str`: the instruction set `rbf_eval` uses on this CPU by default.
#[pyfunction]
fn rbf_simd() -> &'static str {
    Simd::detect().name()
}

/// Adds this file's functions to `facers._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(rbf_eval, m)?)?;
    m.add_function(wrap_pyfunction!(rbf_simd, m)?)?;
    Ok(())
}
