//! The Python bindings: the only code that touches pyo3 or numpy.
//!
//! Each binding borrows its numpy inputs (Python has already coerced them to C-contiguous
//! arrays of the right dtype), re-checks shapes cheaply, borrows them as plain Rust slices (rows
//! of `[T; N]` in place), releases the GIL for the kernel (`py.detach`) and moves the result into
//! a new numpy array. One file per domain.
//!
//! Every kernel runs inside [`crate::mem::guarded`]: a panic (a bug) comes back as
//! `facers.InternalError` rather than pyo3's `PanicException` (a `BaseException` that escapes
//! `except Exception`). Allocation failures are `CoreError::Size`, hence `facers.SizeError`;
//! nothing here aborts the process.

mod arrays;
mod errors;
mod graph;
mod muscle;
mod raster;
mod rbf;
mod render;

use pyo3::prelude::*;

/// `facers._core`: the Rust kernels of facers. Use the wrappers in `facers` instead; they coerce
/// and validate inputs.
#[pymodule]
#[pyo3(name = "_core")]
fn core_module(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("SUBPIXEL_BITS", crate::raster::SUBPIXEL_BITS)?;
    m.add("MAX_OUTPUT_SIDE", crate::image::MAX_OUTPUT_SIDE)?;
    m.add("MAX_INPUT_SIDE", crate::image::MAX_INPUT_SIDE)?;
    render::register(m)?;
    muscle::register(m)?;
    raster::register(m)?;
    rbf::register(m)?;
    graph::register(m)?;
    Ok(())
}
