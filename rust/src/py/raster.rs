//! Bindings of the raster-based kernels: texture morph (eq. 9), piecewise-affine warp,
//! constrained Delaunay triangulation, an atlas's texels and values interpolated at them, a
//! per-pixel gain and PNG encoding. Each borrows its inputs, runs the kernel with the GIL
//! released and moves the result into a new numpy array.

use numpy::ndarray::{Array2, Array3};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::prelude::*;

use super::arrays::{rows, slice};
use super::errors::{IntoPyResult, internal, to_pyerr};
use crate::error::CoreError;
use crate::image::ImageRef;
use crate::mem::guarded;
use crate::warp::Rendered;

type ImageAndMask<'py> = (Bound<'py, PyArray3<u8>>, Option<Bound<'py, PyArray2<bool>>>);

fn image<'a>(arg: &'static str, array: &'a PyReadonlyArray3<'_, u8>) -> Result<ImageRef<'a>, CoreError> {
    let (data, shape) = slice(arg, array, &[None, None, None], "(H, W, C)")?;
    ImageRef::new(arg, data, shape[0], shape[1], shape[2])
}

fn into_arrays(py: Python<'_>, r: Rendered, with_mask: bool) -> PyResult<ImageAndMask<'_>> {
    let img = Array3::from_shape_vec((r.height, r.width, r.channels), r.data)
        .map_err(|e| to_pyerr(py, internal("the image's shape", e)))?;
    let mask = if with_mask {
        let m = Array2::from_shape_vec((r.height, r.width), r.mask)
            .map_err(|e| to_pyerr(py, internal("the mask's shape", e)))?;
        // The mask holds 0 and 1: viewed as bool in place, not converted into a second buffer.
        let view = m.into_pyarray(py).call_method1("view", ("bool",))?;
        Some(view.cast_into::<PyArray2<bool>>()?)
    } else {
        None
    };
    Ok((img.into_pyarray(py), mask))
}

/// Texture morph (eq. 9). `tex_a`, `tex_b`: (H, W, C) uint8; `uv_a`, `uv_b`: (V, 2) float32 in
/// [0, 1]; `triangles`: (T, 3) uint32; `t` in [0, 1]. Returns the image and, if `with_mask`,
/// the (H, W) bool coverage mask.
#[pyfunction]
#[pyo3(signature = (tex_a, uv_a, tex_b, uv_b, triangles, t, with_mask=false))]
#[allow(clippy::too_many_arguments)]
fn morph_texture<'py>(
    py: Python<'py>,
    tex_a: PyReadonlyArray3<'py, u8>,
    uv_a: PyReadonlyArray2<'py, f32>,
    tex_b: PyReadonlyArray3<'py, u8>,
    uv_b: PyReadonlyArray2<'py, f32>,
    triangles: PyReadonlyArray2<'py, u32>,
    t: f32,
    with_mask: bool,
) -> PyResult<ImageAndMask<'py>> {
    let a = image("tex_a", &tex_a).into_py_result(py)?;
    let b = image("tex_b", &tex_b).into_py_result(py)?;
    let uv_a = rows::<f32, 2>("uv_a", &uv_a, "(V, 2)").into_py_result(py)?;
    let uv_b = rows::<f32, 2>("uv_b", &uv_b, "(V, 2)").into_py_result(py)?;
    let tris = rows::<u32, 3>("triangles", &triangles, "(T, 3)").into_py_result(py)?;
    let out = py
        .detach(|| {
            guarded("morph_texture", || {
                crate::morph::morph_texture(&a, uv_a, &b, uv_b, tris, t)
            })
        })
        .into_py_result(py)?;
    into_arrays(py, out, with_mask)
}

/// Piecewise-affine warp. `image`: (H, W, C) uint8; `src_points`, `dst_points`: (P, 2) float32
/// pixel coordinates (col, row); `triangles`: (T, 3) uint32; output `width × height`; `fill`:
/// C bytes for uncovered pixels.
#[pyfunction]
#[pyo3(signature = (image, src_points, dst_points, triangles, width, height, fill, with_mask=false))]
#[allow(clippy::too_many_arguments)]
fn warp_piecewise_affine<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
    src_points: PyReadonlyArray2<'py, f32>,
    dst_points: PyReadonlyArray2<'py, f32>,
    triangles: PyReadonlyArray2<'py, u32>,
    width: usize,
    height: usize,
    fill: Vec<u8>,
    with_mask: bool,
) -> PyResult<ImageAndMask<'py>> {
    let img = self::image("image", &image).into_py_result(py)?;
    let src = rows::<f32, 2>("src_points", &src_points, "(P, 2)").into_py_result(py)?;
    let dst = rows::<f32, 2>("dst_points", &dst_points, "(P, 2)").into_py_result(py)?;
    let tris = rows::<u32, 3>("triangles", &triangles, "(T, 3)").into_py_result(py)?;
    let out = py
        .detach(|| {
            guarded("warp_piecewise_affine", || {
                crate::warp::warp_piecewise_affine(&img, src, dst, tris, width, height, &fill)
            })
        })
        .into_py_result(py)?;
    into_arrays(py, out, with_mask)
}

/// Constrained Delaunay triangulation. `points`: (P, 2) float64; `constraints`: (E, 2) uint32.
/// Returns (T, 3) int32 indices, each triangle with positive signed area.
#[pyfunction]
fn triangulate<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    constraints: PyReadonlyArray2<'py, u32>,
) -> PyResult<Bound<'py, PyArray2<i32>>> {
    let pts = rows::<f64, 2>("points", &points, "(P, 2)").into_py_result(py)?;
    let cons = rows::<u32, 2>("constraints", &constraints, "(E, 2)").into_py_result(py)?;
    if pts.len() > i32::MAX as usize {
        return Err(to_pyerr(
            py,
            CoreError::value("points", "too many points for int32 indices"),
        ));
    }
    let tris = py
        .detach(|| guarded("triangulate", || crate::triangulate::triangulate(pts, cons)))
        .into_py_result(py)?;
    // Indices below P ≤ i32::MAX: the u32 values are the int32 ones, viewed in place.
    let n = tris.len();
    let arr = Array2::from_shape_vec((n, 3), tris.into_flattened())
        .map_err(|e| to_pyerr(py, internal("the triangles' shape", e)))?;
    let view = arr.into_pyarray(py).call_method1("view", ("int32",))?;
    Ok(view.cast_into::<PyArray2<i32>>()?)
}

/// The covered texels: flat indices, triangles, their uv rows and the barycentric weights.
type TexelArrays<'py> = (
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<i32>>,
    Bound<'py, PyArray2<i32>>,
    Bound<'py, PyArray2<f32>>,
);

/// The texels of an atlas ([`crate::texel::texel_raster`]). `uv`: (M, 2) float32; `uv_triangles`:
/// (T, 3) uint32 rows of `uv`; the texture's `width` and `height`. Returns the covered texels'
/// flat indices (K,) int64, their triangles (K,) int32, those triangles' rows (K, 3) int32 and
/// the weights (K, 3) float32.
#[pyfunction]
fn texel_raster<'py>(
    py: Python<'py>,
    uv: PyReadonlyArray2<'py, f32>,
    uv_triangles: PyReadonlyArray2<'py, u32>,
    width: usize,
    height: usize,
) -> PyResult<TexelArrays<'py>> {
    let (uv, _) = slice("uv", &uv, &[None, Some(2)], "(M, 2)").into_py_result(py)?;
    let (tris, _) = slice("uv_triangles", &uv_triangles, &[None, Some(3)], "(T, 3)").into_py_result(py)?;
    let out = py
        .detach(|| {
            guarded("texel_raster", || {
                crate::texel::texel_raster(uv, tris, width, height)
            })
        })
        .into_py_result(py)?;
    let k = out.flat.len();
    let rows = Array2::from_shape_vec((k, 3), out.rows.into_flattened())
        .map_err(|e| to_pyerr(py, internal("the rows' shape", e)))?;
    let bary = Array2::from_shape_vec((k, 3), out.bary.into_flattened())
        .map_err(|e| to_pyerr(py, internal("the weights' shape", e)))?;
    Ok((
        out.flat.into_pyarray(py),
        out.triangle.into_pyarray(py),
        rows.into_pyarray(py),
        bary.into_pyarray(py),
    ))
}

/// Per-row values of a uv table interpolated at texels ([`crate::texel::interpolate`]).
/// `values`: (M, C) float32; `rows`: (K, 3) int32 rows of it; `bary`: (K, 3) float32.
/// Returns (K, C) float32.
#[pyfunction]
fn interpolate_texels<'py>(
    py: Python<'py>,
    values: PyReadonlyArray2<'py, f32>,
    rows: PyReadonlyArray2<'py, i32>,
    bary: PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (vals, shape) = slice("values", &values, &[None, None], "(M, C)").into_py_result(py)?;
    let r = self::rows::<i32, 3>("rows", &rows, "(K, 3)").into_py_result(py)?;
    let b = self::rows::<f32, 3>("bary", &bary, "(K, 3)").into_py_result(py)?;
    let c = shape[1];
    let out = py
        .detach(|| guarded("interpolate_texels", || crate::texel::interpolate(vals, c, r, b)))
        .into_py_result(py)?;
    let arr = Array2::from_shape_vec((r.len(), c), out)
        .map_err(|e| to_pyerr(py, internal("the texels' shape", e)))?;
    Ok(arr.into_pyarray(py))
}

/// The detail band of a photo ([`crate::band::detail_band`]). `image`, `blur`: (H, W, C)
/// float32. Returns `round(image - blur + 128)` saturated, (H, W, C) uint8.
#[pyfunction]
fn detail_band<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, f32>,
    blur: PyReadonlyArray3<'py, f32>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let (a, shape) = slice("image", &image, &[None, None, None], "(H, W, C)").into_py_result(py)?;
    let dims: Vec<Option<usize>> = shape.iter().map(|&d| Some(d)).collect();
    let expected = format!("({}, {}, {})", shape[0], shape[1], shape[2]);
    let (b, _) = slice("blur", &blur, &dims, &expected).into_py_result(py)?;
    let out = py
        .detach(|| guarded("detail_band", || crate::band::detail_band(a, b)))
        .into_py_result(py)?;
    let arr = Array3::from_shape_vec((shape[0], shape[1], shape[2]), out)
        .map_err(|e| to_pyerr(py, internal("the band's shape", e)))?;
    Ok(arr.into_pyarray(py))
}

/// The texture image from its texels ([`crate::band::texel_image`]). `values`: (K, C) float32;
/// `padding`: (H * W,) int64 texel per pixel; `height`, `width` with `height * width` the
/// padding's length. Returns (H, W, C) uint8.
#[pyfunction]
fn texel_image<'py>(
    py: Python<'py>,
    values: PyReadonlyArray2<'py, f32>,
    padding: PyReadonlyArray1<'py, i64>,
    height: usize,
    width: usize,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let (vals, shape) = slice("values", &values, &[None, None], "(K, C)").into_py_result(py)?;
    let n = height.saturating_mul(width);
    let (pad, _) = slice("padding", &padding, &[Some(n)], &format!("({n},)")).into_py_result(py)?;
    let c = shape[1];
    let out = py
        .detach(|| guarded("texel_image", || crate::band::texel_image(vals, c, pad)))
        .into_py_result(py)?;
    let arr = Array3::from_shape_vec((height, width, c), out)
        .map_err(|e| to_pyerr(py, internal("the image's shape", e)))?;
    Ok(arr.into_pyarray(py))
}

/// A per-pixel gain ([`crate::gain::apply_gain`]). `image`: (H, W, C) uint8; `gain`: (H, W)
/// float32, finite, >= 0. Returns `saturate(round_half_even(image · gain))`, (H, W, C) uint8.
#[pyfunction]
fn apply_gain<'py>(
    py: Python<'py>,
    image: PyReadonlyArray3<'py, u8>,
    gain: PyReadonlyArray2<'py, f32>,
) -> PyResult<Bound<'py, PyArray3<u8>>> {
    let img = self::image("image", &image).into_py_result(py)?;
    let (h, w, c) = (img.height(), img.width(), img.channels());
    let (g, _) = slice("gain", &gain, &[Some(h), Some(w)], &format!("({h}, {w})")).into_py_result(py)?;
    let out = py
        .detach(|| guarded("apply_gain", || crate::gain::apply_gain(&img, g)))
        .into_py_result(py)?;
    let arr =
        Array3::from_shape_vec((h, w, c), out).map_err(|e| to_pyerr(py, internal("the image's shape", e)))?;
    Ok(arr.into_pyarray(py))
}

/// PNG bytes of `image` (H, W, C) uint8, C = 1..4 ([`crate::png::encode_png`]).
#[pyfunction]
fn encode_png<'py>(py: Python<'py>, image: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyArray1<u8>>> {
    let img = self::image("image", &image).into_py_result(py)?;
    let out = py
        .detach(|| guarded("encode_png", || crate::png::encode_png(&img)))
        .into_py_result(py)?;
    Ok(out.into_pyarray(py))
}

/// Adds this domain's functions to `facers._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(morph_texture, m)?)?;
    m.add_function(wrap_pyfunction!(warp_piecewise_affine, m)?)?;
    m.add_function(wrap_pyfunction!(triangulate, m)?)?;
    m.add_function(wrap_pyfunction!(texel_raster, m)?)?;
    m.add_function(wrap_pyfunction!(interpolate_texels, m)?)?;
    m.add_function(wrap_pyfunction!(detail_band, m)?)?;
    m.add_function(wrap_pyfunction!(texel_image, m)?)?;
    m.add_function(wrap_pyfunction!(apply_gain, m)?)?;
    m.add_function(wrap_pyfunction!(encode_png, m)?)?;
    Ok(())
}
