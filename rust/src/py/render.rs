//! Bindings of [`crate::render`]: `render_mesh`.
//!
//! The camera crosses the boundary as plain numbers (Python's `facers.Camera` holds them); the
//! light direction is already in the camera frame. The optional `texture_b`, `uv_b`,
//! `uv_triangles_b` and `t` blend a second texture in before shading ([`render::render_blend`]).

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use super::arrays::slice;
use super::errors::IntoPyResult;
use crate::image::ImageRef;
use crate::render::{self, Blend, Camera, Light, Mesh, Projection, Style, Texture};

/// The image and depth map of a render.
type Rendered<'py> = (Bound<'py, PyArray3<u8>>, Bound<'py, PyArray2<f32>>);

/// `render_mesh(...)`: see `facers._core.render_mesh` in `_core.pyi`.
// The camera, light and colours are flat numbers on purpose: the Python wrapper owns the types.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (
    vertices, triangles, normals, texture, uv, uv_triangles,
    rotation, translation, focal, principal, width, height, perspective, near,
    light_direction, ambient, diffuse, background, base_color, cull_backfaces,
    texture_b=None, uv_b=None, uv_triangles_b=None, t=0.0,
))]
fn render_mesh<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    triangles: PyReadonlyArray2<'py, u32>,
    normals: Option<PyReadonlyArray2<'py, f32>>,
    texture: Option<PyReadonlyArray3<'py, u8>>,
    uv: Option<PyReadonlyArray2<'py, f32>>,
    uv_triangles: Option<PyReadonlyArray2<'py, u32>>,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    focal: f64,
    principal: [f64; 2],
    width: usize,
    height: usize,
    perspective: bool,
    near: f64,
    light_direction: [f32; 3],
    ambient: f32,
    diffuse: f32,
    background: [u8; 3],
    base_color: [u8; 3],
    cull_backfaces: bool,
    texture_b: Option<PyReadonlyArray3<'py, u8>>,
    uv_b: Option<PyReadonlyArray2<'py, f32>>,
    uv_triangles_b: Option<PyReadonlyArray2<'py, u32>>,
    t: f32,
) -> PyResult<Rendered<'py>> {
    let (v, _) = slice("vertices", &vertices, &[None, Some(3)], "(N, 3)").into_py_result(py)?;
    let (tris, _) = slice("triangles", &triangles, &[None, Some(3)], "(T, 3)").into_py_result(py)?;
    let n = match &normals {
        Some(a) => Some(
            slice("normals", a, &[None, Some(3)], "(N, 3)")
                .into_py_result(py)?
                .0,
        ),
        None => None,
    };
    let ut = match &uv_triangles {
        Some(a) => Some(
            slice("uv_triangles", a, &[None, Some(3)], "(T, 3)")
                .into_py_result(py)?
                .0,
        ),
        None => None,
    };
    let tex = match (&texture, &uv) {
        (Some(img), Some(uv)) => {
            let (data, shape) = slice("texture", img, &[None, None, None], "(H, W, C)").into_py_result(py)?;
            let image = ImageRef::new("texture", data, shape[0], shape[1], shape[2]).into_py_result(py)?;
            let (uv, _) = slice("uv", uv, &[None, Some(2)], "(M, 2)").into_py_result(py)?;
            Some(Texture {
                image,
                uv,
                uv_triangles: ut,
            })
        }
        (None, None) => None,
        (Some(_), None) => {
            return Err(crate::CoreError::value(
                "uv",
                "a texture needs texture coordinates",
            ))
            .into_py_result(py);
        }
        (None, Some(_)) => {
            return Err(crate::CoreError::value(
                "texture",
                "texture coordinates were given without a texture",
            ))
            .into_py_result(py);
        }
    };
    let ut_b = match &uv_triangles_b {
        Some(a) => Some(
            slice("uv_triangles_b", a, &[None, Some(3)], "(T, 3)")
                .into_py_result(py)?
                .0,
        ),
        None => None,
    };
    let blend = match (&texture_b, &uv_b) {
        (Some(img), Some(uv)) => {
            let (data, shape) =
                slice("texture_b", img, &[None, None, None], "(H, W, C)").into_py_result(py)?;
            let image = ImageRef::new("texture_b", data, shape[0], shape[1], shape[2]).into_py_result(py)?;
            let (uv, _) = slice("uv_b", uv, &[None, Some(2)], "(M, 2)").into_py_result(py)?;
            Some(Blend {
                texture: Texture {
                    image,
                    uv,
                    uv_triangles: ut_b,
                },
                t,
            })
        }
        (None, None) if ut_b.is_none() => None,
        (Some(_), None) | (None, None) => {
            return Err(crate::CoreError::value(
                "uv_b",
                "a second texture needs its texture coordinates (texture_b and uv_b)",
            ))
            .into_py_result(py);
        }
        (None, Some(_)) => {
            return Err(crate::CoreError::value(
                "texture_b",
                "texture coordinates uv_b were given without texture_b",
            ))
            .into_py_result(py);
        }
    };
    let camera = Camera {
        rotation,
        translation,
        focal,
        principal,
        width,
        height,
        projection: if perspective {
            Projection::Perspective { near }
        } else {
            Projection::Orthographic
        },
    };
    let light = Light {
        direction: light_direction,
        ambient,
        diffuse,
    };
    let style = Style {
        background,
        base_color,
        light,
        cull_backfaces,
    };
    let mesh = Mesh {
        vertices: v,
        triangles: tris,
        normals: n,
    };
    let out = py
        .detach(|| render::render_blend(&mesh, tex.as_ref(), blend.as_ref(), &camera, &style))
        .into_py_result(py)?;
    let image = Array3::from_shape_vec((out.height, out.width, 3), out.image)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    let depth = Array2::from_shape_vec((out.height, out.width), out.depth)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))?;
    Ok((image.into_pyarray(py), depth.into_pyarray(py)))
}

/// Adds the renderer's bindings to `facers._core`.
pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render_mesh, m)?)?;
    m.add("RENDER_MAX_SIDE", render::MAX_SIDE)?;
    Ok(())
}
