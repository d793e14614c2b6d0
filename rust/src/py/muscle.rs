//! Bindings of [`crate::muscle`]: `muscle_displace`, `jaw_rotate` and the `MusclePlayer` class.
//!
//! Muscles cross the boundary as a `(M, 10)` float64 array (skin, bone, Rs, Rf, Ω in degrees,
//! K per row); Python's `facers.muscles` builds it from `facers.Muscle` objects.

use numpy::ndarray::Array2;
use numpy::{
    IntoPyArray, PyArray2, PyArrayMethods, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods,
};
use pyo3::prelude::*;

use super::arrays::{check_writable, slice};
use super::errors::{IntoPyResult, internal, to_pyerr};
use crate::error::CoreError;
use crate::mem::guarded;
use crate::muscle::{self, MUSCLE_FIELDS, MuscleParams, Player, Rule};

fn vertices_slice<'a>(arg: &'static str, v: &'a PyReadonlyArray2<'_, f32>) -> Result<&'a [f32], CoreError> {
    slice(arg, v, &[None, Some(3)], "(N, 3)").map(|(s, _)| s)
}

fn muscles_vec(m: &PyReadonlyArray2<'_, f64>) -> Result<Vec<MuscleParams>, CoreError> {
    let (flat, _) = slice("muscles", m, &[None, Some(MUSCLE_FIELDS)], "(M, 10)")?;
    muscle::muscles_from_flat(flat)
}

fn to_array(py: Python<'_>, flat: Vec<f32>) -> PyResult<Bound<'_, PyArray2<f32>>> {
    let n = flat.len() / 3;
    let array =
        Array2::from_shape_vec((n, 3), flat).map_err(|e| to_pyerr(py, internal("the vertices' shape", e)))?;
    Ok(array.into_pyarray(py))
}

/// The muscles' sides for the midline split: `None` (from their geometry) or `(M,)` of −1, 0, 1.
fn sides_slice<'a>(sides: Option<&'a PyReadonlyArray1<'_, f64>>) -> Result<&'a [f64], CoreError> {
    match sides {
        None => Ok(&[]),
        Some(s) => Ok(slice("sides", s, &[None], "(M,)")?.0),
    }
}

/// `muscle_displace(vertices, muscles, contractions, rule, midline=0.0, sides=None)`: the direct
/// path.
#[pyfunction]
#[pyo3(signature = (vertices, muscles, contractions, rule, midline = 0.0, sides = None))]
fn muscle_displace<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    muscles: PyReadonlyArray2<'py, f64>,
    contractions: PyReadonlyArray1<'py, f64>,
    rule: &str,
    midline: f64,
    sides: Option<PyReadonlyArray1<'py, f64>>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let sides = sides_slice(sides.as_ref()).into_py_result(py)?;
    let rule = Rule::parse(rule).into_py_result(py)?;
    let v = vertices_slice("vertices", &vertices).into_py_result(py)?;
    let m = muscles_vec(&muscles).into_py_result(py)?;
    let (c, _) = slice("contractions", &contractions, &[None], "(M,)").into_py_result(py)?;
    let out = py
        .detach(|| {
            guarded("muscle_displace", || {
                muscle::displace(v, &m, c, rule, midline, sides)
            })
        })
        .into_py_result(py)?;
    to_array(py, out)
}

/// `jaw_rotate(vertices, weights, pivot, angle_deg)`: eq. 8.
#[pyfunction]
fn jaw_rotate<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    weights: PyReadonlyArray1<'py, f32>,
    pivot: [f64; 3],
    angle_deg: f64,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let v = vertices_slice("vertices", &vertices).into_py_result(py)?;
    let (w, _) = slice("weights", &weights, &[None], "(N,)").into_py_result(py)?;
    let out = py
        .detach(|| guarded("jaw_rotate", || muscle::jaw_rotate(v, w, pivot, angle_deg)))
        .into_py_result(py)?;
    to_array(py, out)
}

/// The playback path: unit-contraction fields precomputed once; frames are sparse sums.
///
/// Immutable once built (`frozen`), so frames may be computed from several threads at once.
#[pyclass(frozen, module = "facers._core", name = "MusclePlayer")]
struct PyMusclePlayer {
    inner: Player,
}

#[pymethods]
impl PyMusclePlayer {
    #[new]
    #[pyo3(signature = (vertices, muscles, rule, midline = 0.0, sides = None))]
    fn new(
        py: Python<'_>,
        vertices: PyReadonlyArray2<'_, f32>,
        muscles: PyReadonlyArray2<'_, f64>,
        rule: &str,
        midline: f64,
        sides: Option<PyReadonlyArray1<'_, f64>>,
    ) -> PyResult<Self> {
        let sides = sides_slice(sides.as_ref()).into_py_result(py)?;
        let rule = Rule::parse(rule).into_py_result(py)?;
        let v = vertices_slice("vertices", &vertices).into_py_result(py)?;
        let m = muscles_vec(&muscles).into_py_result(py)?;
        let inner = py
            .detach(|| guarded("MusclePlayer", || Player::new(v, &m, rule, midline, sides)))
            .into_py_result(py)?;
        Ok(PyMusclePlayer { inner })
    }

    /// A new `(N, 3)` float32 frame.
    fn frame<'py>(
        &self,
        py: Python<'py>,
        contractions: PyReadonlyArray1<'py, f64>,
    ) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let (c, _) = slice("contractions", &contractions, &[None], "(M,)").into_py_result(py)?;
        let out = py
            .detach(|| guarded("MusclePlayer.frame", || self.inner.frame(c)))
            .into_py_result(py)?;
        to_array(py, out)
    }

    /// Writes the frame into `out`, a writeable C-contiguous `(N, 3)` float32 array.
    fn frame_into(
        &self,
        py: Python<'_>,
        contractions: PyReadonlyArray1<'_, f64>,
        out: &Bound<'_, PyArray2<f32>>,
    ) -> PyResult<()> {
        let (c, _) = slice("contractions", &contractions, &[None], "(M,)").into_py_result(py)?;
        check_writable("out", out).into_py_result(py)?;
        let shape = out.shape().to_vec();
        if shape != [self.inner.n_vertices(), 3] {
            let expected = format!("({}, 3)", self.inner.n_vertices());
            return Err(CoreError::shape("out", expected, &shape)).into_py_result(py);
        }
        let mut guard = out
            .try_readwrite()
            .map_err(|e| to_pyerr(py, CoreError::value("out", format!("cannot be written ({e})"))))?;
        let dst = guard
            .as_slice_mut()
            .map_err(|_| CoreError::value("out", "output array must be C-contiguous"))
            .into_py_result(py)?;
        py.detach(|| guarded("MusclePlayer.frame_into", || self.inner.frame_into(c, dst)))
            .into_py_result(py)
    }

    /// The dense `(N, 3)` float32 displacement of muscle `index` at contraction 1.
    fn unit_field<'py>(&self, py: Python<'py>, index: usize) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let out = py
            .detach(|| guarded("MusclePlayer.unit_field", || self.inner.unit_field(index)))
            .into_py_result(py)?;
        to_array(py, out)
    }

    /// Number of vertices muscle `index` moves.
    fn muscle_nnz(&self, index: usize) -> usize {
        self.inner.muscle_nnz(index)
    }

    /// The neutral vertices, `(N, 3)` float32 (a copy).
    fn base<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyArray2<f32>>> {
        let copy = crate::mem::copied("vertices", "a copy of the neutral vertices", self.inner.base())
            .into_py_result(py)?;
        to_array(py, copy)
    }

    #[getter]
    fn n_vertices(&self) -> usize {
        self.inner.n_vertices()
    }

    #[getter]
    fn n_muscles(&self) -> usize {
        self.inner.n_muscles()
    }

    #[getter]
    fn nnz(&self) -> usize {
        self.inner.nnz()
    }
}

/// Adds the muscle bindings to `facers._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(muscle_displace, m)?)?;
    m.add_function(wrap_pyfunction!(jaw_rotate, m)?)?;
    m.add_class::<PyMusclePlayer>()?;
    m.add("MUSCLE_FIELDS", MUSCLE_FIELDS)?;
    Ok(())
}
