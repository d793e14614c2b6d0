"""Piecewise-affine image warps and constrained Delaunay triangulation (Rust kernels).

Coordinates are pixel coordinates ``(col, row)`` with pixel centres at integers (the OpenCV /
scikit-image convention): the image spans ``[-0.5, W - 0.5] × [-0.5, H - 0.5]``.

A warp maps each destination triangle affinely onto its source triangle: every output pixel
whose centre lies inside a triangle of ``dst_points`` takes the bilinear sample of the source at
the point with the same barycentric coordinates in the triangle of ``src_points``. Pixels on an
edge shared by two triangles are written exactly once (top-left fill rule of the shared raster
core). The kernels release the GIL and run in parallel (rayon) over row bands; they are safe to
call from several Python threads at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._validate import (
    MAX_OUTPUT_SIDE,
    as_float_array,
    as_image,
    as_indices,
    check_output_size,
    shape_str,
)
from .errors import DTypeError, InputError, ShapeError

__all__ = ["MAX_SIDE", "triangulate", "warp_piecewise_affine"]

#: Largest side of a warp's output, in pixels (16384; larger ``out_size`` raises
#: :class:`~facers.SizeError` before anything is allocated). The source image may be larger,
#: up to 2^24 pixels a side.
MAX_SIDE: int = MAX_OUTPUT_SIDE


def triangulate(points: ArrayLike, constraints: ArrayLike | None = None) -> NDArray[np.int32]:
    """Constrained Delaunay triangulation of 2D points (spade).

    Parameters
    ----------
    points : (P, 2) float
        At least 3 distinct points, not all on one line. Converted to float64.
    constraints : (E, 2) int, optional
        Index pairs of edges that must appear in the triangulation. A constraint that passes
        exactly through another point is split there (both halves appear). Constraints must not
        cross each other.

    Returns
    -------
    triangles : (T, 3) int32
        Indices into ``points``. Every point is a corner of some triangle. Each triangle
        ``[i, j, k]`` has positive signed area ``(pj - pi) × (pk - pi) > 0`` in the coordinates
        as given: counter-clockwise with y up, which for image points ``(col, row)`` (y down) is
        clockwise on screen.

    Raises
    ------
    InputError
        Fewer than 3 points, duplicate points (the message names both indices), all points
        collinear, a constraint joining a point to itself, constraints that cross (both named).
    NonFiniteError, ShapeError, DTypeError, IndexRangeError
        For NaN/inf, wrong shapes or dtypes, constraint indices out of range.
    SizeError
        More points than memory allows (the triangulation takes about 500 bytes a point at its
        peak, checked before it starts).
    """
    pts = as_float_array(points, "points", ("P", 2), np.float64)
    if pts.shape[0] < 3:
        raise InputError(f"points: need at least 3 points, got {pts.shape[0]}")
    if constraints is None:
        cons = np.zeros((0, 2), np.uint32)
    else:
        cons = as_indices(
            constraints, "constraints", ("E", 2), pts.shape[0], what="points", allow_empty=True
        )
    return _core.triangulate(pts, cons)


def _fill_values(fill: Any, channels: int) -> list[int]:
    arr = np.asarray(fill)
    if arr.dtype.kind not in "biuf":
        raise DTypeError(f"fill: expected a number or {channels} numbers, got dtype {arr.dtype}")
    values = np.broadcast_to(arr, (channels,)) if arr.ndim == 0 else arr
    if values.shape != (channels,):
        raise ShapeError(
            f"fill: expected a number or {channels} values (one per channel), "
            f"got shape {shape_str(arr.shape)}"
        )
    if not (np.isfinite(values).all() and (values >= 0).all() and (values <= 255).all()):
        raise InputError(f"fill: values must lie in [0, 255], got {values.tolist()}")
    return [round(float(v)) for v in values]


def _out_size(out_size: Any, default: tuple[int, int]) -> tuple[int, int]:
    if out_size is None:
        return default
    try:
        width, height = (_integral(v) for v in out_size)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"out_size: expected (width, height), got {out_size!r}") from None
    if width <= 0 or height <= 0:
        raise InputError(
            f"out_size: expected two positive integers (width, height), got {out_size!r}"
        )
    return width, height


def _integral(value: Any) -> int:
    """An int from an int or an integral float (``ValueError`` for anything else)."""
    if isinstance(value, (bool, np.bool_)):
        raise ValueError(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    as_float = float(value)
    if not as_float.is_integer():
        raise ValueError(value)
    return int(as_float)


def _check_out_size(width: int, height: int, channels: int) -> None:
    # The image and its mask, channels + 1 bytes a pixel (as the core words it).
    check_output_size("out_size", "the warped image", width, height, channels + 1)


@overload
def warp_piecewise_affine(
    image: ArrayLike,
    src_points: ArrayLike,
    dst_points: ArrayLike,
    triangles: ArrayLike | None = ...,
    out_size: Sequence[int] | None = ...,
    *,
    fill: float | Sequence[float] = ...,
    return_mask: Literal[False] = ...,
) -> NDArray[np.uint8]: ...


@overload
def warp_piecewise_affine(
    image: ArrayLike,
    src_points: ArrayLike,
    dst_points: ArrayLike,
    triangles: ArrayLike | None = ...,
    out_size: Sequence[int] | None = ...,
    *,
    fill: float | Sequence[float] = ...,
    return_mask: Literal[True],
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]: ...


def warp_piecewise_affine(
    image: ArrayLike,
    src_points: ArrayLike,
    dst_points: ArrayLike,
    triangles: ArrayLike | None = None,
    out_size: Sequence[int] | None = None,
    *,
    fill: float | Sequence[float] = 0,
    return_mask: bool = False,
) -> NDArray[np.uint8] | tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """Warp ``image`` so that ``src_points`` land on ``dst_points``, triangle by triangle.

    Parameters
    ----------
    image : (H, W, C) or (H, W) uint8
        The source image (C = 1..4), at most 2^24 pixels a side. A 2D image gives a 2D result.
    src_points, dst_points : (P, 2) float
        Corresponding points, pixel coordinates ``(col, row)``, pixel centres at integers.
        Converted to float32.
    triangles : (T, 3) int, optional
        Triangles over the point indices; default ``triangulate(dst_points)``. Destination
        triangles of zero area are skipped; where destination triangles overlap, the later wins.
    out_size : (width, height), optional
        Size of the output; default the input's size. At most :data:`MAX_SIDE` (16384) pixels a
        side.
    fill : number or C numbers, default 0
        Value of output pixels covered by no destination triangle (outside the mesh).
    return_mask : bool, default False
        Also return the (H_out, W_out) bool mask of pixels covered by a triangle.

    Notes
    -----
    Coverage follows the top-left rule: a pixel centre exactly on the mesh's right or bottom
    outer edge is not covered (it gets ``fill``). To cover a whole ``W × H`` output, put the
    outer points on the image border ``(-0.5, -0.5) … (W - 0.5, H - 0.5)`` rather than on the
    outermost pixel centres. Where scikit-image counts such boundary pixels as inside, facers
    may fill them.

    Destination points may lie anywhere (finite): triangles reaching far outside the output
    are clipped to the rasterizer's range (about a million pixels around the origin) and drawn
    where they cross the output, not dropped.

    Returns
    -------
    warped : (H_out, W_out, C) or (H_out, W_out) uint8
        Bilinear samples (clamped to the source's border), rounded to nearest.
    mask : (H_out, W_out) bool
        Only if ``return_mask``.

    Raises
    ------
    SizeError
        ``out_size`` beyond :data:`MAX_SIDE` a side (refused before allocating), or the output
        cannot be allocated (out of memory); the message names the argument and the bytes.
    InputError, ShapeError, DTypeError, NonFiniteError, IndexRangeError
        Bad images, points, triangles, ``fill`` or ``out_size``; the message names the argument.
    """
    was_2d = np.ndim(image) == 2
    img = as_image(image, "image")
    src = as_float_array(src_points, "src_points", ("P", 2))
    dst = as_float_array(dst_points, "dst_points", ("P", 2))
    if src.shape != dst.shape:
        raise ShapeError(
            f"dst_points: expected shape {shape_str(src.shape)} (like src_points), "
            f"got {shape_str(dst.shape)}"
        )
    if triangles is None:
        tris = triangulate(dst).astype(np.uint32)
    else:
        tris = as_indices(triangles, "triangles", ("T", 3), src.shape[0], what="points")
    width, height = _out_size(out_size, (img.shape[1], img.shape[0]))
    _check_out_size(width, height, img.shape[2])
    fill_values = _fill_values(fill, img.shape[2])
    out, mask = _core.warp_piecewise_affine(
        img, src, dst, tris, width, height, fill_values, return_mask
    )
    if was_2d:
        out = out[:, :, 0]
    if return_mask:
        assert mask is not None
        return out, mask
    return out
