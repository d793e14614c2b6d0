//! Bindings of [`crate::render`]: `render_mesh`, `render_depth`.
//!
//! The camera crosses the boundary as plain numbers (Python's `facers.Camera` holds them); the
//! light direction is already in the camera frame. The optional `texture_b`, `uv_b`,
//! `uv_triangles_b` and `t` blend a second texture in before shading ([`render::render_blend`]).

use numpy::ndarray::{Array2, Array3};
use numpy::{IntoPyArray, PyArray2, PyArray3, PyReadonlyArray2, PyReadonlyArray3};
use pyo3::prelude::*;

use super::arrays::slice;
use super::errors::{IntoPyResult, internal, to_pyerr};
use crate::image::ImageRef;
use crate::mem::guarded;
use crate::render::{self, Blend, Camera, Light, Mesh, Projection, Style, Texture};

/// The image and depth map of a render, and how many triangles had an area on screen.
type Rendered<'py> = (Bound<'py, PyArray3<u8>>, Bound<'py, PyArray2<f32>>, usize);

/// `render_mesh(...)`: see `facers._core.render_mesh` in `_core.pyi`.
// The camera, light and colours are flat numbers on purpose: the Python wrapper owns the types.
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (
    vertices, triangles, normals, texture, uv, uv_triangles,
    rotation, translation, focal, principal, width, height, perspective, near,
    light_direction, ambient, diffuse, background, base_color, cull_backfaces,
    texture_b=None, uv_b=None, uv_triangles_b=None, t=0.0, specular=0.0, shininess=1, tinted=false,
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
    specular: f32,
    shininess: u32,
    tinted: bool,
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
    let tex =
        texture_arg(["texture", "uv", "uv_triangles"], &texture, &uv, &uv_triangles).into_py_result(py)?;
    let blend = texture_arg(
        ["texture_b", "uv_b", "uv_triangles_b"],
        &texture_b,
        &uv_b,
        &uv_triangles_b,
    )
    .into_py_result(py)?
    .map(|texture| Blend { texture, t });
    let camera = camera(
        rotation,
        translation,
        focal,
        principal,
        [width, height],
        perspective,
        near,
    );
    let light = Light {
        direction: light_direction,
        ambient,
        diffuse,
        specular,
        shininess,
        tinted,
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
        .detach(|| {
            guarded("render_mesh", || {
                render::render_blend(&mesh, tex.as_ref(), blend.as_ref(), &camera, &style)
            })
        })
        .into_py_result(py)?;
    let image = Array3::from_shape_vec((out.height, out.width, 3), out.image)
        .map_err(|e| to_pyerr(py, internal("the image's shape", e)))?;
    let depth = Array2::from_shape_vec((out.height, out.width), out.depth)
        .map_err(|e| to_pyerr(py, internal("the depth map's shape", e)))?;
    Ok((image.into_pyarray(py), depth.into_pyarray(py), out.drawable))
}

/// `render_depth(...)`: see `facers._core.render_depth` in `_core.pyi` (the depth map of
/// `render_mesh` alone, [`render::depth_map`]).
#[allow(clippy::too_many_arguments)]
#[pyfunction]
#[pyo3(signature = (
    vertices, triangles, rotation, translation, focal, principal, width, height, perspective, near,
))]
fn render_depth<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f32>,
    triangles: PyReadonlyArray2<'py, u32>,
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    focal: f64,
    principal: [f64; 2],
    width: usize,
    height: usize,
    perspective: bool,
    near: f64,
) -> PyResult<Bound<'py, PyArray2<f32>>> {
    let (v, _) = slice("vertices", &vertices, &[None, Some(3)], "(N, 3)").into_py_result(py)?;
    let (tris, _) = slice("triangles", &triangles, &[None, Some(3)], "(T, 3)").into_py_result(py)?;
    let camera = camera(
        rotation,
        translation,
        focal,
        principal,
        [width, height],
        perspective,
        near,
    );
    let mesh = Mesh {
        vertices: v,
        triangles: tris,
        normals: None,
    };
    let depth = py
        .detach(|| guarded("render_depth", || render::depth_map(&mesh, &camera)))
        .into_py_result(py)?;
    let depth = Array2::from_shape_vec((height, width), depth)
        .map_err(|e| to_pyerr(py, internal("the depth map's shape", e)))?;
    Ok(depth.into_pyarray(py))
}

/// The camera the bindings receive as plain numbers (`size`: width, height).
fn camera(
    rotation: [[f64; 3]; 3],
    translation: [f64; 3],
    focal: f64,
    principal: [f64; 2],
    size: [usize; 2],
    perspective: bool,
    near: f64,
) -> Camera {
    Camera {
        rotation,
        translation,
        focal,
        principal,
        width: size[0],
        height: size[1],
        projection: if perspective {
            Projection::Perspective { near }
        } else {
            Projection::Orthographic
        },
    }
}

/// Adds the renderer's bindings to `facers._core`.
/// One texture argument set (image, uv and optional per-corner indices, named by `names`),
/// shape-checked; `None` when none is given. Any of them without the others is an error.
fn texture_arg<'a>(
    names: [&'static str; 3],
    texture: &'a Option<PyReadonlyArray3<'_, u8>>,
    uv: &'a Option<PyReadonlyArray2<'_, f32>>,
    uv_triangles: &'a Option<PyReadonlyArray2<'_, u32>>,
) -> crate::Result<Option<Texture<'a>>> {
    let [tex_name, uv_name, ut_name] = names;
    let (img, uv) = match (texture, uv) {
        (Some(img), Some(uv)) => (img, uv),
        (None, None) if uv_triangles.is_none() => return Ok(None),
        (Some(_), None) => {
            return Err(crate::CoreError::value(
                uv_name,
                "a texture needs texture coordinates",
            ));
        }
        (None, _) => {
            return Err(crate::CoreError::value(
                tex_name,
                "texture coordinates were given without a texture",
            ));
        }
    };
    let (data, shape) = slice(tex_name, img, &[None, None, None], "(H, W, C)")?;
    let image = ImageRef::new(tex_name, data, shape[0], shape[1], shape[2])?;
    let (uv, _) = slice(uv_name, uv, &[None, Some(2)], "(M, 2)")?;
    let uv_triangles = match uv_triangles {
        Some(a) => Some(slice(ut_name, a, &[None, Some(3)], "(T, 3)")?.0),
        None => None,
    };
    Ok(Some(Texture {
        image,
        uv,
        uv_triangles,
    }))
}

pub fn register(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_function(wrap_pyfunction!(render_mesh, m)?)?;
    m.add_function(wrap_pyfunction!(render_depth, m)?)?;
    m.add("RENDER_MAX_SIDE", render::MAX_SIDE)?;
    Ok(())
}
