//! Kernels of facers, in plain Rust: no Python types appear outside `py` (the bindings, behind
//! the `python` feature).
//!
//! The pipeline's heavy numerical work lives here, one module per kernel:
//!
//! - [`muscle`]: Waters-style linear muscles (paper eqs. 5–7), the playback path and the jaw (eq. 8).
//! - [`rbf`]: evaluation of the exponential RBF plus affine interpolant (eq. 3).
//! - [`raster`]: the one triangle rasterizer (fixed point, top-left fill rule) that the three
//!   image kernels below share.
//! - [`morph`]: triangle-based barycentric texture metamorphosis (eq. 9).
//! - [`warp`]: piecewise-affine image warps; [`triangulate`]: constrained Delaunay triangulation.
//! - [`render`]: the z-buffered preview renderer; [`texel`]: an atlas's texels as points of
//!   its mesh (the renderer's coverage); [`render::depth_map`]: the renderer's depth alone.
//! - [`gain`]: a per-pixel gain on an image (the texture's de-lighting); [`png`]: PNG encoding.
//! - [`band`]: the texture's detail band and its image from the texels, one pass each.
//! - [`graph`]: heat diffusion of per-vertex values over a mesh's vertex graph (the texture's
//!   band masks).
//!
//! Images are borrowed as [`image::ImageRef`] (row-major, interleaved channels, `u8`).
//! Every input that Python can reach is validated and reported as [`error::CoreError`];
//! nothing here panics on bad input. Buffers whose size an input decides are allocated through
//! [`mem`], fallibly: a request the machine cannot meet is a [`error::CoreError::Size`], not an
//! abort; output images are limited to [`image::MAX_OUTPUT_SIDE`] pixels a side.

pub mod band;
pub mod error;
pub mod gain;
pub mod graph;
pub mod image;
pub mod mem;
pub mod morph;
pub mod muscle;
pub mod png;
pub mod raster;
pub mod rbf;
pub mod render;
pub mod texel;
pub mod triangulate;
pub mod warp;

#[cfg(feature = "python")]
mod py;

pub use error::{CoreError, Result};
