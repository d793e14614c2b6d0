"""The multiresolution spline of Burt and Adelson (1983) that hides the seams of the texture mosaic.

Each image is split into a Laplacian pyramid (band-pass levels ``L_l``, the coarsest level a
low-pass image), the mask that says where each image belongs into a Gaussian pyramid ``G_l``, and
the levels are blended one by one and collapsed::

    LS_l = G_l · LA_l + (1 − G_l) · LB_l          (Burt & Adelson 1983, the spline's blend)
    result = collapse(LS) = LS_0 + expand(LS_1 + expand(LS_2 + ...))

so low frequencies are mixed over a wide transition and fine detail over a narrow one: a seam
between photos of different exposure disappears without blurring the texture.

Implementation notes
--------------------
* **Linearity.** The Laplacian pyramid, the collapse and the per-level blend are linear in the
  images, so with ``D = A − B``: ``collapse(LS) = B + collapse(G_l · L_l(D))``. One Laplacian
  pyramid (of the difference) is built instead of two, which halves the work and leaves the
  result exact where it should be: blending an image with itself gives ``D = 0`` and returns it
  bit for bit; a mask of all ones gives ``B + (A − B)``, i.e. ``A`` to float32 rounding (~1e-5 of
  the value range). For N images with masks ``M_i`` that sum to one, the same identity reads
  ``I_0 + collapse(Σ_{i≥1} G_l(M_i) · L_l(I_i − I_0))``.
* **Any size.** No padding: every ``pyrDown`` halves with ``dstsize = (⌈w/2⌉, ⌈h/2⌉)`` and every
  ``pyrUp`` is told the exact size of the finer level (OpenCV allows the one-pixel shortfall of an
  odd side). Each band-pass level is defined as ``G_l − expand(G_{l+1})`` with that same expand,
  so the collapse inverts the analysis exactly whatever the size and the border rule (OpenCV's
  reflect-101).
* **Levels.** By default the image is halved while its smaller side is at least 16 pixels, so the
  coarsest level's smaller side is 8–15 pixels (a 1024² image gets 7 levels; 37 × 53 gets 2). An
  image thinner than 16 pixels (down to 1 × n) counts its levels along the longer side instead
  (a side of one pixel stays one pixel). The blend
  reaches about ``3 · 2^levels`` pixels either side of a join; beyond that the result equals the
  input that the mask selects.
* **Precision.** float32 throughout (the pyramids are bandwidth-bound); inputs keep their scale
  (uint8 becomes 0..255 floats).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import cv2
import numpy as np
from numpy.typing import DTypeLike, NDArray

from ._validate import allocating, as_float_array, shape_str
from .errors import DTypeError, InputError, ShapeError

__all__ = ["blend_mosaic", "default_levels", "max_levels", "multiband_blend", "to_uint8"]

# Masks of a mosaic must sum to one within this tolerance (they are usually built in float32).
_UNITY_TOL = 1e-3


def default_levels(height: int, width: int) -> int:
    """Number of pyramid levels used when ``levels=None``: halve while the smaller side is at
    least 16 pixels (the coarsest level's smaller side is then 8–15 pixels). For images thinner
    than 16 pixels the longer side decides instead."""
    side = min(height, width) if min(height, width) >= 16 else max(height, width)
    n = 0
    while side >= 16:
        side = (side + 1) // 2
        n += 1
    return n


def max_levels(height: int, width: int) -> int:
    """Largest useful number of levels: halvings until both sides are one pixel."""
    side, n = max(height, width), 0
    while side > 1:
        side = (side + 1) // 2
        n += 1
    return n


def to_uint8(image: NDArray[Any]) -> NDArray[np.uint8]:
    """Round a 0..255 float image to uint8, clipping (a blend can overshoot by a grey level or two
    near strong edges)."""
    arr = np.asarray(image)
    out = np.empty(arr.shape, np.uint8)
    np.clip(np.rint(arr), 0, 255, out=out, casting="unsafe")
    return out


def _as_blend_image(value: Any, name: str) -> NDArray[Any]:
    """An ``(H, W)`` or ``(H, W, C)`` real image as a C-contiguous ``(H, W, C)`` array: uint8 is
    kept as it is (OpenCV converts it on the fly in the first subtraction, which is cheaper than
    a float32 copy), anything else becomes float32."""
    arr = np.asarray(value) if not isinstance(value, np.ndarray) else value
    if arr.dtype.kind not in "biuf":
        raise DTypeError(f"{name}: expected a real-valued image, got dtype {arr.dtype}")
    if arr.ndim == 2:
        arr = arr[:, :, None]
    if arr.ndim != 3:
        raise ShapeError(f"{name}: expected shape (H, W) or (H, W, C), got {shape_str(arr.shape)}")
    h, w, c = arr.shape
    if h == 0 or w == 0 or c == 0:
        raise InputError(f"{name}: image is empty (shape {shape_str(arr.shape)})")
    if arr.dtype == np.uint8:
        return np.ascontiguousarray(arr)
    # Integers are always finite; only float inputs pay for the check.
    return as_float_array(arr, name, ("H", "W", "C"), finite=arr.dtype.kind == "f")


def _as_mask(value: Any, name: str, hw: tuple[int, int]) -> NDArray[np.float32]:
    """A weight map in [0, 1] (bool or real) of shape ``(H, W)`` or ``(H, W, 1)`` as float32."""
    arr = np.asarray(value) if not isinstance(value, np.ndarray) else value
    if arr.dtype.kind not in "biuf":
        raise DTypeError(f"{name}: expected a real-valued or bool mask, got dtype {arr.dtype}")
    if arr.ndim == 3 and arr.shape[2] == 1:
        arr = arr[:, :, 0]
    if arr.shape != hw:
        raise ShapeError(
            f"{name}: expected shape {shape_str(hw)} (the image's height and width), "
            f"got {shape_str(arr.shape)}"
        )
    m = as_float_array(arr, name, ("H", "W"), finite=arr.dtype.kind == "f")
    lo, hi = float(m.min()), float(m.max())
    if lo < 0.0 or hi > 1.0:
        bad = int(np.flatnonzero((m < 0.0) | (m > 1.0))[0])
        y, x = divmod(bad, hw[1])
        raise InputError(f"{name}: weights must lie in [0, 1], got {m[y, x]} at pixel ({y}, {x})")
    return m


def _check_levels(levels: Any, hw: tuple[int, int]) -> int:
    if levels is None:
        return default_levels(*hw)
    if isinstance(levels, (bool, np.bool_)) or not isinstance(levels, (int, np.integer)):
        raise InputError(f"levels: expected an int or None, got {levels!r}")
    top = max_levels(*hw)
    if not 0 <= int(levels) <= top:
        raise InputError(
            f"levels: must lie in [0, {top}] for a {hw[0]} x {hw[1]} image, got {int(levels)}"
        )
    return int(levels)


def _check_out_dtype(out_dtype: DTypeLike) -> np.dtype[Any]:
    try:
        dt = np.dtype(out_dtype)
    except TypeError:
        raise DTypeError(f"out_dtype: expected float32 or uint8, got {out_dtype!r}") from None
    if dt not in (np.dtype(np.float32), np.dtype(np.uint8)):
        raise DTypeError(f"out_dtype: expected float32 or uint8, got {dt}")
    return dt


def _spline(
    base: NDArray[Any],
    others: Sequence[NDArray[Any]],
    masks: Sequence[NDArray[np.float32]],
    levels: int,
) -> NDArray[np.float32]:
    """``base + collapse(Σ_i G_l(masks[i]) · L_l(others[i] − base))`` (see the module notes).

    Images are ``(H, W, C)`` uint8 or float32, masks ``(H, W)`` float32. OpenCV drops a trailing
    axis of one channel, so single-channel work is done on 2D views and reshaped at the end. The
    mask pyramid is built with C channels (one ``cv2.merge`` at full size) so that the per-level
    products are OpenCV's vectorised same-shape multiplies rather than numpy broadcasts, which
    are several times slower here.
    """
    h, w, c = base.shape
    if not others:
        alone: NDArray[np.float32] = np.array(base, np.float32)
        return alone
    sizes = [(w, h)]
    for _ in range(levels):
        sw, sh = sizes[-1]
        sizes.append(((sw + 1) // 2, (sh + 1) // 2))

    flat = base[:, :, 0] if c == 1 else base
    acc: list[NDArray[Any]] = []
    for k, (img, mask) in enumerate(zip(others, masks, strict=True)):
        cur: NDArray[Any] = cv2.subtract(img[:, :, 0] if c == 1 else img, flat, dtype=cv2.CV_32F)
        g: NDArray[Any] = mask if c == 1 else cv2.merge([mask] * c)
        for lv in range(levels + 1):
            if lv < levels:
                down = cv2.pyrDown(cur, dstsize=sizes[lv + 1])
                # L_l = G_l − expand(G_{l+1}), in place: cur is not needed afterwards.
                band = cv2.subtract(cur, cv2.pyrUp(down, dstsize=sizes[lv]), dst=cur)
            else:
                band = cur  # the coarsest level is the low-pass residual itself
            cv2.multiply(band, g, dst=band)
            if k == 0:
                acc.append(band)
            else:
                cv2.add(acc[lv], band, dst=acc[lv])
            if lv < levels:
                g = cv2.pyrDown(g, dstsize=sizes[lv + 1])
                cur = down
    # Collapse: R_N = LS_N; R_l = LS_l + expand(R_{l+1}); then add the reference image back.
    r: NDArray[Any] = acc[levels]
    for lv in range(levels - 1, -1, -1):
        r = cv2.add(acc[lv], cv2.pyrUp(r, dstsize=sizes[lv]), dst=acc[lv])
    out = cv2.add(r, flat, dst=r, dtype=cv2.CV_32F)
    result: NDArray[np.float32] = np.ascontiguousarray(out.reshape(h, w, c))
    return result


def _finish(result: NDArray[np.float32], dt: np.dtype[Any]) -> NDArray[Any]:
    return to_uint8(result) if dt == np.dtype(np.uint8) else result


def multiband_blend(
    image_a: Any,
    image_b: Any,
    mask: Any,
    *,
    levels: int | None = None,
    out_dtype: DTypeLike = np.float32,
) -> NDArray[Any]:
    """Join two images with the Burt–Adelson multiresolution spline.

    Parameters
    ----------
    image_a, image_b : (H, W, C) or (H, W) uint8 or float
        The images, in the same value scale (uint8 is read as 0..255).
    mask : (H, W) float in [0, 1] or bool
        The weight of ``image_a`` at each pixel (``1 − mask`` is that of ``image_b``); usually a
        hard step at the join, which the spline turns into a transition per frequency band.
    levels : int, optional
        Number of pyramid halvings (0 is a plain per-pixel mix). Default :func:`default_levels`.
    out_dtype : float32 or uint8
        float32 (default) returns the spline exactly (to float32 rounding): blending an image
        with itself returns it, a mask of all ones returns ``image_a``, all zeros ``image_b``.
        uint8 rounds and clips the 0..255 result (see :func:`to_uint8`).

    Returns
    -------
    (H, W, C) float32 or uint8

    Raises
    ------
    SizeError
        The pyramids (about five float32 copies of the image) cannot be allocated; the message
        names ``image_a``. Images of any size are accepted otherwise.
    InputError, ShapeError, DTypeError, NonFiniteError
        Bad images, mask, ``levels`` or ``out_dtype``; the message names the argument.
    """
    a = _as_blend_image(image_a, "image_a")
    b = _as_blend_image(image_b, "image_b")
    if b.shape[:2] != a.shape[:2]:
        raise ShapeError(
            f"image_b: expected {a.shape[0]} x {a.shape[1]} pixels like image_a, "
            f"got {b.shape[0]} x {b.shape[1]}"
        )
    if b.shape[2] != a.shape[2]:
        raise ShapeError(f"image_b: expected {a.shape[2]} channels like image_a, got {b.shape[2]}")
    hw = (a.shape[0], a.shape[1])
    m = _as_mask(mask, "mask", hw)
    n = _check_levels(levels, hw)
    dt = _check_out_dtype(out_dtype)
    with allocating("image_a", _working_set(a.shape)):
        return _finish(_spline(b, [a], [m], n), dt)


def _working_set(shape: tuple[int, ...]) -> str:
    """What the spline allocates, for a :class:`~facers.SizeError`: float32 pyramids of the
    difference, the masks and the sums, about five times the image in float32."""
    h, w, c = shape
    return f"the float32 pyramids of the {h} x {w} x {c} spline (about {20 * h * w * c} bytes)"


def blend_mosaic(
    images: Sequence[Any],
    masks: Sequence[Any],
    *,
    levels: int | None = None,
    out_dtype: DTypeLike = np.float32,
) -> NDArray[Any]:
    """Join N images whose masks form a partition of unity (the texture mosaic: right | front |
    left) with one multiresolution spline.

    Parameters
    ----------
    images : sequence of N (H, W, C) or (H, W) uint8 or float
        The images, all the same size, channel count and value scale. Each must hold sensible
        content a little beyond its own mask (about ``3 · 2^levels`` pixels at the coarsest band),
        since the spline mixes neighbours over that reach; the warped side photos do.
    masks : sequence of N (H, W) float in [0, 1] or bool
        The weight of each image; they must sum to 1 at every pixel (within 1e-3).
    levels, out_dtype
        As in :func:`multiband_blend`.

    Returns
    -------
    (H, W, C) float32 or uint8
        ``collapse(Σ_i G_l(masks[i]) · L_l(images[i]))``.
    """
    imgs = list(images)
    mks = list(masks)
    if not imgs:
        raise InputError("images: expected at least one image, got none")
    if len(mks) != len(imgs):
        raise ShapeError(f"masks: expected {len(imgs)} masks (one per image), got {len(mks)}")
    first = _as_blend_image(imgs[0], "images[0]")
    hw = (first.shape[0], first.shape[1])
    arrays = [first]
    for i, img in enumerate(imgs[1:], start=1):
        arr = _as_blend_image(img, f"images[{i}]")
        if arr.shape != first.shape:
            raise ShapeError(
                f"images[{i}]: expected shape {shape_str(first.shape)} like images[0], "
                f"got {shape_str(arr.shape)}"
            )
        arrays.append(arr)
    weights = [_as_mask(mk, f"masks[{i}]", hw) for i, mk in enumerate(mks)]
    with allocating("masks", "their sum"):
        total = np.zeros(hw, np.float32)
    for wt in weights:
        total += wt
    off = np.abs(total - 1.0)
    if not float(off.max()) <= _UNITY_TOL:
        bad = int(np.argmax(off))
        y, x = divmod(bad, hw[1])
        raise InputError(
            f"masks: must sum to 1 at every pixel (a partition of unity), "
            f"got {total[y, x]} at pixel ({y}, {x})"
        )
    n = _check_levels(levels, hw)
    dt = _check_out_dtype(out_dtype)
    # Image 0's weight is implicitly 1 − Σ_{i≥1} masks[i] (see the module notes).
    with allocating("images", _working_set(first.shape)):
        return _finish(_spline(arrays[0], arrays[1:], weights[1:], n), dt)
