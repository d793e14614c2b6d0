//! Fallible allocation: every buffer whose size an input decides is allocated here, so that a
//! request the machine cannot satisfy comes back as [`CoreError::Size`] (naming the argument, the
//! elements and the bytes) instead of aborting the process.
//!
//! Rust's `vec![x; n]`, `Vec::with_capacity`, `collect` and `push` abort on allocation failure
//! ("memory allocation of N bytes failed"); `Vec::try_reserve_exact` returns an error instead.
//! The helpers below are that, plus the error. Buffers of a size fixed by the code (a clipped
//! triangle's corners, a chunk's few kilobytes of scratch) are left to the ordinary calls: if
//! those fail, nothing could be done anyway.
//!
//! Costs: one capacity check per buffer, or per push where a buffer grows ([`push`]); the
//! zeroed buffers keep `calloc`'s lazily zeroed pages ([`zeroed`]), as `vec![0; n]` does.

use rayon::prelude::*;

use crate::error::{CoreError, Result, SizeReason};

/// The error for `elements` values of `T` that could not be allocated.
pub fn out_of_memory<T>(arg: &'static str, what: &str, elements: usize) -> CoreError {
    CoreError::size(
        arg,
        what,
        elements as u128,
        std::mem::size_of::<T>(),
        SizeReason::OutOfMemory,
    )
}

/// The product of `dims` (a buffer's extents), or a [`CoreError::Size`] when it overflows the
/// address space; `item` is the element size, for the message.
pub fn elements(arg: &'static str, what: &str, dims: &[usize], item: usize) -> Result<usize> {
    let total: u128 = dims.iter().fold(1u128, |n, &d| n.saturating_mul(d as u128));
    let fits = total
        .checked_mul(item as u128)
        .is_some_and(|b| b <= isize::MAX as u128);
    if fits {
        // `total ≤ isize::MAX` since the bytes are.
        Ok(total as usize)
    } else {
        Err(CoreError::size(
            arg,
            what,
            total,
            item,
            SizeReason::Limit("more than the address space can hold".into()),
        ))
    }
}

/// An empty vector with room for exactly `len` values.
pub fn with_capacity<T>(arg: &'static str, what: &str, len: usize) -> Result<Vec<T>> {
    let mut v = Vec::new();
    v.try_reserve_exact(len)
        .map_err(|_| out_of_memory::<T>(arg, what, len))?;
    Ok(v)
}

/// `len` copies of `value` (`vec![value; len]`).
pub fn filled<T: Clone>(arg: &'static str, what: &str, len: usize, value: T) -> Result<Vec<T>> {
    let mut v = with_capacity(arg, what, len)?;
    v.resize(len, value);
    Ok(v)
}

/// A copy of `src` (`src.to_vec()`).
pub fn copied<T: Copy>(arg: &'static str, what: &str, src: &[T]) -> Result<Vec<T>> {
    let mut v = with_capacity(arg, what, src.len())?;
    v.extend_from_slice(src);
    Ok(v)
}

/// The values of `iter`, of which there are at most `bound` (room for `bound` is reserved
/// first; a filtering iterator leaves some unused).
pub fn collect<T>(
    arg: &'static str,
    what: &str,
    bound: usize,
    iter: impl Iterator<Item = T>,
) -> Result<Vec<T>> {
    let mut v = with_capacity(arg, what, bound)?;
    for item in iter {
        push(&mut v, arg, what, item)?;
    }
    Ok(v)
}

/// The values of an indexed parallel iterator, in order (`par_iter.collect()`).
pub fn par_collect<T: Send>(
    arg: &'static str,
    what: &str,
    iter: impl IndexedParallelIterator<Item = T>,
) -> Result<Vec<T>> {
    let mut v = with_capacity(arg, what, iter.len())?;
    // rayon's `par_extend` of an indexed iterator reserves its length, which is there already,
    // and writes the items in place.
    v.par_extend(iter);
    Ok(v)
}

/// Pushes `item`, growing the vector fallibly (amortized doubling, as `Vec::push`).
#[inline]
pub fn push<T>(v: &mut Vec<T>, arg: &'static str, what: &str, item: T) -> Result<()> {
    if v.len() == v.capacity() {
        grow(v, arg, what)?;
    }
    v.push(item);
    Ok(())
}

#[cold]
#[inline(never)]
fn grow<T>(v: &mut Vec<T>, arg: &'static str, what: &str) -> Result<()> {
    v.try_reserve(1)
        .map_err(|_| out_of_memory::<T>(arg, what, v.len().saturating_mul(2).max(v.len() + 1)))
}

/// Types whose all-zero bytes are a valid value, zero (primitive numbers and arrays of them).
///
/// # Safety
///
/// Implement it only for types for which every bit of an all-zero value is valid.
#[allow(unsafe_code)]
pub unsafe trait Zeroable: Copy {}

macro_rules! zeroable {
    ($($t:ty),*) => {
        $(
            // SAFETY: zero bytes are the integer or float 0, or `false`.
            #[allow(unsafe_code)]
            unsafe impl Zeroable for $t {}
        )*
    };
}

zeroable!(u8, u16, u32, usize, f32, f64, bool);

// SAFETY: an array of zero values is all zero bytes.
#[allow(unsafe_code)]
unsafe impl<T: Zeroable, const N: usize> Zeroable for [T; N] {}

/// `len` zeros (`vec![0; len]`): from `alloc_zeroed` (calloc), so that large buffers are fresh
/// zero pages the kernel writes in parallel, rather than memory zeroed by one thread first
/// (`try_reserve_exact` and `resize` would add a serial pass over the whole buffer: about 0.2 ms
/// for the 2.4 MB of a 100k-point RBF evaluation, against its 15 ms).
pub fn zeroed<T: Zeroable>(arg: &'static str, what: &str, len: usize) -> Result<Vec<T>> {
    if len == 0 || std::mem::size_of::<T>() == 0 {
        return filled(arg, what, len, zero());
    }
    let layout = std::alloc::Layout::array::<T>(len).map_err(|_| {
        CoreError::size(
            arg,
            what,
            len as u128,
            std::mem::size_of::<T>(),
            SizeReason::Limit("more than the address space can hold".into()),
        )
    })?;
    #[allow(unsafe_code)]
    // SAFETY: the layout has a non-zero size (len > 0 and T is not zero-sized).
    let ptr = unsafe { std::alloc::alloc_zeroed(layout) }.cast::<T>();
    if ptr.is_null() {
        return Err(out_of_memory::<T>(arg, what, len));
    }
    #[allow(unsafe_code)]
    // SAFETY: `ptr` comes from the global allocator with the layout of `[T; len]` (T's alignment,
    // `len · size_of::<T>()` bytes), which is what a `Vec<T>` of capacity `len` holds and frees;
    // all `len` values are initialized, to zero bytes, a valid `T` (`Zeroable`).
    Ok(unsafe { Vec::from_raw_parts(ptr, len, len) })
}

/// The zero of a [`Zeroable`] type, for the empty case of [`zeroed`].
fn zero<T: Zeroable>() -> T {
    #[allow(unsafe_code)]
    // SAFETY: all-zero bytes are a valid `T` (`Zeroable`).
    unsafe {
        std::mem::zeroed()
    }
}

/// Checks that the allocator could give `bytes` bytes now, by allocating and freeing them:
/// for library code that allocates what it needs itself and aborts when it cannot (spade's
/// triangulation). Untouched memory costs no page; a failure is a [`CoreError::Size`].
pub fn probe(arg: &'static str, what: &str, elements: usize, item: usize) -> Result<()> {
    let bytes = elements.saturating_mul(item);
    let mut v: Vec<u8> = Vec::new();
    v.try_reserve_exact(bytes)
        .map_err(|_| CoreError::size(arg, what, elements as u128, item, SizeReason::OutOfMemory))?;
    Ok(())
}

/// Runs `f`, turning a panic (a bug) into [`CoreError::Internal`] so that it never unwinds
/// into the caller (Python): the bindings wrap every kernel in it.
pub fn guarded<T>(context: &'static str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
        Ok(result) => result,
        Err(payload) => {
            let message = if let Some(s) = payload.downcast_ref::<&str>() {
                (*s).to_string()
            } else if let Some(s) = payload.downcast_ref::<String>() {
                s.clone()
            } else {
                "a panic without a message".to_string()
            };
            Err(CoreError::Internal { context, message })
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impossible_sizes_are_errors_not_aborts() {
        let err = zeroed::<f64>("points", "the output", usize::MAX / 4).unwrap_err();
        let text = err.to_string();
        assert!(text.starts_with("points: the output would need"), "{text}");
        assert!(matches!(err, CoreError::Size { .. }));
        // Larger than the address space: refused before asking.
        let err = elements("size", "the image", &[1 << 40, 1 << 40, 3], 1).unwrap_err();
        assert!(
            err.to_string().contains("3626777458843887524118528 elements"),
            "{err}"
        );
        assert!(err.to_string().contains("address space"), "{err}");
        // Fits in the address space, but no allocator gives 2^62 bytes.
        let err = with_capacity::<u8>("out_size", "the warp", 1 << 62).unwrap_err();
        assert!(err.to_string().contains("out of memory"), "{err}");
        assert!(filled("a", "b", 1 << 61, 0u16).is_err());
        assert!(probe("points", "the triangulation", 1 << 60, 64).is_err());
    }

    #[test]
    fn helpers_match_the_standard_ones() {
        assert_eq!(zeroed::<f32>("a", "b", 5).unwrap(), vec![0.0; 5]);
        assert_eq!(zeroed::<[u32; 3]>("a", "b", 0).unwrap(), Vec::<[u32; 3]>::new());
        assert_eq!(
            filled("a", "b", 3, f32::INFINITY).unwrap(),
            vec![f32::INFINITY; 3]
        );
        assert_eq!(copied("a", "b", &[1, 2, 3]).unwrap(), vec![1, 2, 3]);
        assert_eq!(
            collect("a", "b", 4, (0..10).filter(|i| i % 3 == 0)).unwrap(),
            vec![0, 3, 6, 9]
        );
        let doubled = par_collect("a", "b", (0..1000).into_par_iter().map(|i| 2 * i)).unwrap();
        assert_eq!(doubled, (0..1000).map(|i| 2 * i).collect::<Vec<_>>());
        let mut v = Vec::new();
        for i in 0..100 {
            push(&mut v, "a", "b", i).unwrap();
        }
        assert_eq!(v, (0..100).collect::<Vec<_>>());
    }

    #[test]
    #[allow(clippy::panic)]
    fn panics_become_internal_errors() {
        let err = guarded::<()>("render_mesh", || panic!("index out of bounds")).unwrap_err();
        assert_eq!(
            err.to_string(),
            "internal error in render_mesh (a bug in facers, please report it): index out of bounds"
        );
        let err = guarded::<()>("rbf_eval", || {
            (0..4).into_par_iter().for_each(|i| assert!(i < 3, "lane {i}"));
            Ok(())
        })
        .unwrap_err();
        assert!(err.to_string().contains("lane 3"), "{err}");
        assert_eq!(guarded("ok", || Ok(3)).unwrap(), 3);
    }
}
