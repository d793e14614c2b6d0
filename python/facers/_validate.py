"""Input coercion at the API boundary: one place that turns user input into the arrays the Rust
core expects, with messages that name the argument.

The conventions (see ``facers.conventions`` and the README) are: vertices and 2D points as
float32 (float64 for RBF data), triangles as ``(T, 3)`` uint32 indices, images as ``(H, W, C)``
uint8 C-contiguous. Inputs that convert without loss (int vertices, read-only or strided arrays)
are converted; inputs that do not (complex, object, float indices) raise.
"""

from __future__ import annotations

import math
import re
import weakref
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from .errors import (
    DTypeError,
    IndexRangeError,
    InputError,
    NonFiniteError,
    ShapeError,
    SizeError,
)

__all__ = [
    "MAX_INPUT_SIDE",
    "MAX_OUTPUT_SIDE",
    "allocating",
    "as_finite",
    "as_float_array",
    "as_image",
    "as_indices",
    "as_positive",
    "as_real_array",
    "as_unit_interval",
    "check_output_size",
    "frozen",
    "human_bytes",
    "shape_str",
    "size_error",
]


def human_bytes(n: int) -> str:
    """``1.5 GiB``, ``512.0 KiB``, ``17 bytes``: the Rust core's wording (``error::Bytes``)."""
    if n < 1024:
        return f"{n} bytes"
    value, unit = n / 1024.0, 0
    units = ("KiB", "MiB", "GiB", "TiB", "PiB", "EiB")
    while value >= 1024.0 and unit + 1 < len(units):
        value /= 1024.0
        unit += 1
    return f"{value:.1f} {units[unit]}"


def size_error(
    name: str, what: str, elements: int, nbytes: int, reason: str = "out of memory"
) -> SizeError:
    """The :class:`~facers.SizeError` of an allocation, worded as the Rust core's:
    ``{name}: {what} would need {nbytes} bytes ({human}, {elements} elements): {reason}``."""
    return SizeError(
        f"{name}: {what} would need {nbytes} bytes ({human_bytes(nbytes)}, {elements} elements): "
        f"{reason}",
        argument=name,
        elements=elements,
        nbytes=nbytes,
    )


#: Largest side, in pixels, of an image the kernels make (a render, a warp's output, a morphed
#: texture): 16384, i.e. at most 2^28 pixels (768 MiB of RGB). Larger requests are refused with
#: a :class:`~facers.SizeError` before anything is allocated.
MAX_OUTPUT_SIDE: int = _core.MAX_OUTPUT_SIDE

#: Largest side, in pixels, of an image the kernels read (2^24: every pixel coordinate is exact
#: in float32, which the samplers use).
MAX_INPUT_SIDE: int = _core.MAX_INPUT_SIDE


def check_output_size(name: str, what: str, width: int, height: int, bytes_per_pixel: int) -> None:
    """Refuses an output image beyond :data:`MAX_OUTPUT_SIDE` pixels a side with the Rust
    core's :class:`~facers.SizeError` (before numbers too large for it reach the core)."""
    if width > MAX_OUTPUT_SIDE or height > MAX_OUTPUT_SIDE:
        nbytes = width * height * bytes_per_pixel
        raise size_error(
            name,
            f"{what} of {width} x {height} pixels",
            nbytes,
            nbytes,
            f"more than the limit of {MAX_OUTPUT_SIDE} pixels a side",
        )


def _from_memory_error(exc: MemoryError, name: str, what: str) -> SizeError:
    """A numpy ``MemoryError`` (which carries the shape and dtype it was asked for) as a
    :class:`~facers.SizeError` naming ``name``."""
    shape = getattr(exc, "shape", None)
    dtype = getattr(exc, "dtype", None)
    if shape is not None and dtype is not None:
        elements = math.prod(int(d) for d in shape)
        nbytes = elements * np.dtype(dtype).itemsize
        return size_error(name, f"{what} ({shape_str(shape)} {np.dtype(dtype)})", elements, nbytes)
    return SizeError(f"{name}: {what}: out of memory ({exc})", argument=name)


@contextmanager
def allocating(name: str, what: str) -> Iterator[None]:
    """Turns a ``MemoryError`` raised inside (by numpy, or by OpenCV as ``cv2.error``
    "Insufficient memory") into a :class:`~facers.SizeError` naming the argument ``name``
    whose size asked for it; ``what`` says what was being made ("the float32 copy")."""
    try:
        yield
    except SizeError:
        raise
    except MemoryError as exc:
        raise _from_memory_error(exc, name, what) from None
    except Exception as exc:
        # cv2.error of StsNoMem (-4: "Failed to allocate N bytes"), without importing cv2 here.
        if type(exc).__name__ == "error" and getattr(exc, "code", None) == -4:
            asked = re.search(r"allocate (\d+) bytes", str(exc))
            if asked is not None:
                nbytes = int(asked.group(1))
                raise SizeError(
                    f"{name}: {what}: a further {nbytes} bytes ({human_bytes(nbytes)}) could not "
                    "be allocated: out of memory",
                    argument=name,
                    nbytes=nbytes,
                ) from None
            raise SizeError(f"{name}: {what}: out of memory", argument=name) from None
        raise


def shape_str(shape: Sequence[int | None]) -> str:
    """``(N, 3)``-style text for an expected or actual shape (None prints as the given letter)."""
    parts = ["?" if s is None else str(s) for s in shape]
    return f"({parts[0]},)" if len(parts) == 1 else "(" + ", ".join(parts) + ")"


def _asarray(value: Any, name: str) -> NDArray[Any]:
    try:
        with allocating(name, "the array"):
            return np.asarray(value)
    except (TypeError, ValueError) as exc:
        if isinstance(exc, SizeError):
            raise
        raise InputError(f"{name}: cannot be read as an array ({exc})") from None


def _check_shape(arr: NDArray[Any], name: str, shape: Sequence[int | str]) -> None:
    ok = arr.ndim == len(shape) and all(
        isinstance(want, str) or want == got for want, got in zip(shape, arr.shape, strict=False)
    )
    if not ok:
        want = "(" + ", ".join(str(s) for s in shape) + ("," if len(shape) == 1 else "") + ")"
        raise ShapeError(f"{name}: expected shape {want}, got {shape_str(arr.shape)}")


def as_real_array(value: Any, name: str) -> NDArray[Any]:
    """``value`` as a real-valued numeric array, as it is (no copy, no shape check): for
    arguments whose shape decides how they are read (1-D or 2-D coefficients)."""
    arr = _asarray(value, name)
    if arr.dtype.kind not in "biuf":
        raise DTypeError(f"{name}: expected a real-valued numeric array, got dtype {arr.dtype}")
    return arr


def as_float_array(
    value: Any,
    name: str,
    shape: Sequence[int | str],
    dtype: type[np.floating[Any]] = np.float32,
    *,
    allow_empty: bool = False,
    finite: bool = True,
    core_checks: bool = False,
) -> NDArray[Any]:
    """Coerce to a C-contiguous float array of ``dtype`` with the given shape.

    ``shape`` holds ints for fixed extents and letters (``"N"``) for free ones. With
    ``core_checks``, the Rust kernel the array goes to checks that it is finite, with the same
    error and message, so the scan is not done twice.
    """
    arr = _asarray(value, name)
    if arr.dtype.kind not in "biuf":
        raise DTypeError(f"{name}: expected a real-valued numeric array, got dtype {arr.dtype}")
    _check_shape(arr, name, shape)
    if not allow_empty and arr.size == 0:
        raise InputError(f"{name}: array is empty (shape {shape_str(arr.shape)})")
    with allocating(name, f"the C-contiguous {np.dtype(dtype)} copy"):
        out = np.ascontiguousarray(arr, dtype=dtype)
        if finite and not core_checks and out.size and not np.isfinite(out).all():
            bad = int(np.flatnonzero(~np.isfinite(out))[0])
            raise NonFiniteError(f"{name}: element {bad} is not finite ({out.flat[bad]})")
    return out


# Frozen index arrays (a Head's and a Face's triangles, made by `frozen`) cannot change: their
# checked uint32 copies are kept while they live, so that a head rendered every frame is not
# converted and scanned every frame (about 0.4 ms a render of the generic head). id → (the
# array, the least valid bound, the copy, or None when the array is uint32 already: holding it
# here would keep it alive).
#
# "Read-only" is not enough: an array that owns its memory can be made writeable again
# (`a.flags.writeable = True`), changed and frozen again, and numpy cannot tell that it ever
# was. So only arrays whose memory belongs to an immutable `bytes` object are trusted: numpy
# refuses to make those writeable, ever. A content key (a digest per call) would cost about
# what the cache saves.
_FROZEN_INDICES: dict[int, tuple[weakref.ref[NDArray[Any]], int, NDArray[np.uint32] | None]] = {}


def frozen(value: Any) -> NDArray[Any]:
    """A C-contiguous, truly immutable copy of an array: its memory is a ``bytes`` object, so
    ``flags.writeable`` can never be set again (numpy refuses). Index arrays made so are
    checked once and their checked copies kept (:func:`as_indices`); use it for arrays that
    are shared and must not change (a Head's). A read-only view of it is as immutable, and
    such an array is returned as it is (a new Head of a head's triangles shares them: no
    copy, and what is cached by the array, its checks and mesh facts, is found again)."""
    arr = np.ascontiguousarray(value)
    if arr.flags.c_contiguous and _is_frozen(arr):
        return arr
    out: NDArray[Any] = np.frombuffer(arr.tobytes(), dtype=arr.dtype).reshape(arr.shape)
    return out


def _is_frozen(arr: NDArray[Any]) -> bool:
    """Whether ``arr`` can never change: read-only, its memory owned by ``bytes``."""
    if arr.flags.writeable:
        return False
    owner = arr.base
    while isinstance(owner, np.ndarray):
        owner = owner.base
    return isinstance(owner, bytes)


def as_indices(
    value: Any,
    name: str,
    shape: Sequence[int | str],
    bound: int,
    *,
    what: str = "vertices",
    allow_empty: bool = False,
    core_checks: bool = False,
) -> NDArray[np.uint32]:
    """Coerce an integer index array (e.g. triangles) to C-contiguous uint32, checking
    ``0 <= index < bound``. With ``core_checks``, a uint32 array's range is left to the Rust
    kernel it goes to, which raises the same error (other dtypes are checked here: their
    values could wrap in the conversion)."""
    arr = _asarray(value, name)
    if arr.dtype.kind not in "biu":
        raise DTypeError(f"{name}: expected an integer array, got dtype {arr.dtype}")
    _check_shape(arr, name, shape)
    if not allow_empty and arr.size == 0:
        raise InputError(f"{name}: array is empty (shape {shape_str(arr.shape)})")
    is_frozen = _is_frozen(arr)
    if is_frozen:
        kept = _FROZEN_INDICES.get(id(arr))
        if kept is not None and kept[0]() is arr and kept[1] <= bound:
            return arr if kept[2] is None else kept[2]
    # The copy is allocated first: an array too large for memory (a broadcast view, say) fails
    # at once rather than after a scan of all its values.
    out = arr
    if arr.dtype != np.uint32 or not arr.flags.c_contiguous:
        with allocating(name, "the uint32 copy"):
            out = np.empty(arr.shape, np.uint32)
    hi = -1
    if arr.size and not (core_checks and arr.dtype == np.uint32 and not is_frozen):
        lo, hi = int(arr.min()), int(arr.max())
        if lo < 0 or hi >= bound:
            bad_value = lo if lo < 0 else hi
            pos = int(np.flatnonzero(arr.ravel() == bad_value)[0])
            raise IndexRangeError(
                f"{name}: index {bad_value} at position {pos} is out of range for {bound} {what}"
            )
    if out is not arr:
        np.copyto(out, arr, casting="unsafe")  # in range: no value wraps
    if is_frozen:
        if out is not arr:
            out.flags.writeable = False
        key = id(arr)

        def forget(_: weakref.ref[NDArray[Any]]) -> None:
            _FROZEN_INDICES.pop(key, None)

        _FROZEN_INDICES[key] = (weakref.ref(arr, forget), hi + 1, None if out is arr else out)
    return out


def as_image(value: Any, name: str, *, channels: Sequence[int] = (1, 2, 3, 4)) -> NDArray[np.uint8]:
    """Coerce to a C-contiguous ``(H, W, C)`` uint8 image; ``(H, W)`` becomes ``(H, W, 1)``.

    Only uint8 (or bool) images are accepted: a float image's range (0..1 or 0..255) is
    ambiguous, so convert it yourself, e.g. ``(img * 255).round().astype(np.uint8)``.
    """
    arr = _asarray(value, name)
    if arr.dtype == np.bool_:
        with allocating(name, "the uint8 copy"):
            arr = arr.astype(np.uint8) * 255
    if arr.dtype != np.uint8:
        raise DTypeError(
            f"{name}: expected a uint8 image, got dtype {arr.dtype} "
            "(convert floats in [0, 1] with (img * 255).round().astype(np.uint8))"
        )
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3:
        raise ShapeError(f"{name}: expected shape (H, W) or (H, W, C), got {shape_str(arr.shape)}")
    h, w, c = arr.shape
    if h == 0 or w == 0:
        raise InputError(f"{name}: image is empty ({h} x {w} pixels)")
    if c not in channels:
        allowed = ", ".join(str(k) for k in channels)
        raise ShapeError(f"{name}: expected {allowed} channels, got {c}")
    with allocating(name, "the C-contiguous copy"):
        return np.ascontiguousarray(arr)


def as_finite(value: Any, name: str) -> float:
    """A finite float (bools are refused: ``True`` is rarely meant as 1.0)."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name}: expected a number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not np.isfinite(x):
        raise InputError(f"{name}: must be finite, got {x}")
    return x


def as_unit_interval(value: Any, name: str) -> float:
    """A finite float in [0, 1] (bools are refused)."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name}: expected a number in [0, 1], got {value!r}")
    try:
        t = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number in [0, 1], got {value!r}") from None
    if not 0.0 <= t <= 1.0:  # also rejects NaN
        raise InputError(f"{name}: must lie in [0, 1], got {t}")
    return t


def as_positive(value: Any, name: str) -> float:
    """A finite float > 0 (bools are refused)."""
    if isinstance(value, (bool, np.bool_)):
        raise InputError(f"{name}: expected a positive number, got {value!r}")
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {value!r}") from None
    if not (x > 0.0 and np.isfinite(x)):
        raise InputError(f"{name}: must be a finite number > 0, got {x}")
    return x
