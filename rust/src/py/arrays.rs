//! Borrowing numpy arrays as slices, with the argument's name in every error.

use numpy::{Element, PyReadonlyArray, PyUntypedArrayMethods};

use crate::error::CoreError;

/// Borrows a C-contiguous array as a slice, checking its number of dimensions and, where
/// `dims[i]` is `Some`, its extent. Returns the slice and the shape.
pub fn slice<'a, T: Element, D: numpy::ndarray::Dimension>(
    arg: &'static str,
    array: &'a PyReadonlyArray<'_, T, D>,
    dims: &[Option<usize>],
    expected: &str,
) -> Result<(&'a [T], Vec<usize>), CoreError> {
    let shape = array.shape().to_vec();
    if shape.len() != dims.len()
        || dims
            .iter()
            .zip(&shape)
            .any(|(want, &got)| want.is_some_and(|w| w != got))
    {
        return Err(CoreError::shape(arg, expected, &shape));
    }
    // `as_slice` also accepts Fortran order, which the kernels would read transposed.
    if !array.is_c_contiguous() {
        return Err(CoreError::value(
            arg,
            "array must be C-contiguous (use np.ascontiguousarray)",
        ));
    }
    let data = array
        .as_slice()
        .map_err(|_| CoreError::value(arg, "array must be C-contiguous (use np.ascontiguousarray)"))?;
    Ok((data, shape))
}

/// Checks that an array handed over to be written (an `out=` buffer) is C-contiguous; numpy's
/// own borrow checking rejects read-only ones.
pub fn check_writable<T: Element, D: numpy::ndarray::Dimension>(
    arg: &'static str,
    array: &pyo3::Bound<'_, numpy::PyArray<T, D>>,
) -> Result<(), CoreError> {
    if !array.is_contiguous() {
        return Err(CoreError::value(arg, "output array must be C-contiguous"));
    }
    Ok(())
}

/// Borrows a C-contiguous `(len, N)` array as rows of `N` (no copy), checking its shape.
pub fn rows<'a, T: Element, const N: usize>(
    arg: &'static str,
    array: &'a PyReadonlyArray<'_, T, numpy::Ix2>,
    expected: &str,
) -> Result<&'a [[T; N]], CoreError> {
    let (data, _) = slice(arg, array, &[None, Some(N)], expected)?;
    // The shape check makes the length a multiple of N: no remainder.
    Ok(data.as_chunks::<N>().0)
}
