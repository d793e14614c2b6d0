"""3D morphs between two customized faces (paper §4): texture metamorphosis (eq. 9).

Both faces share the generic mesh's topology, so a morph interpolates vertex by vertex; the
texture morph below does the same for texture coordinates and pixels. Texture coordinates are
``(u, v) ∈ [0, 1]²`` with the origin at the image's top-left and v growing downwards (as glTF);
``(u, v)`` is pixel ``(u·W − ½, v·H − ½)`` (u = 0 is the image's left edge, not the centre of its
first column).
"""

from __future__ import annotations

from typing import Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._validate import as_float_array, as_image, as_indices, as_unit_interval, shape_str
from .errors import InputError, ShapeError

__all__ = ["morph_texture"]


def _as_uv(value: ArrayLike, name: str) -> NDArray[np.float32]:
    uv = as_float_array(value, name, ("V", 2))
    bad = np.flatnonzero((uv < 0.0) | (uv > 1.0))
    if bad.size:
        raise InputError(
            f"{name}: texture coordinates must lie in [0, 1]; element {int(bad[0])} is "
            f"{uv.flat[bad[0]]}"
        )
    return uv


@overload
def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: Literal[False] = ...,
) -> NDArray[np.uint8]: ...


@overload
def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: Literal[True],
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]: ...


def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: bool = False,
) -> NDArray[np.uint8] | tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """The intermediate texture of a morph from face A to face B at ``t`` (eq. 9).

    The output has the linearly interpolated size ``round((1 - t)·size_A + t·size_B)`` (halves
    away from zero) and texture coordinates ``uv(t) = (1 - t)·uv_a + t·uv_b``. Each output pixel
    whose centre lies in a triangle of the ``uv(t)`` mesh, with barycentric weights
    ``(u, v, w)`` there, is
    ``(1 - t)·C_A(u·P1A + v·P2A + w·P3A) + t·C_B(u·P1B + v·P2B + w·P3B)``, sampling both
    textures bilinearly (clamped to the border) and rounding to nearest. Pixels on an edge shared
    by two triangles are written exactly once; where triangles of ``uv(t)`` overlap (a folded
    mesh), the later one wins.

    **Pixels covered by no triangle** (outside the uv charts) cross-dissolve the two textures at
    the same normalized position: pixel centre ``(u, v)`` of the output is sampled in both
    textures and blended with the same weights. So ``t = 0`` and ``t = 1`` reproduce ``tex_a``
    and ``tex_b`` everywhere (exactly, up to float rounding of the barycentric mapping).

    Parameters
    ----------
    tex_a : (H_a, W_a, C) or (H_a, W_a) uint8
        Texture of face A (C = 1..4).
    uv_a : (V, 2) float
        Texture coordinates of A's vertices in [0, 1] (float32 inside).
    tex_b : (H_b, W_b, C) or (H_b, W_b) uint8
        Texture of face B, with the same number of channels.
    uv_b : (V, 2) float
        Texture coordinates of B's vertices in [0, 1].
    triangles : (T, 3) int
        The shared triangles (vertex indices).
    t : float
        Morph parameter in [0, 1].
    return_mask : bool, default False
        Also return the (H, W) bool mask of pixels covered by a triangle.

    Returns
    -------
    texture : (H, W, C) uint8, or (H, W) if both textures were 2D
    mask : (H, W) bool
        Only if ``return_mask``.
    """
    was_2d = np.ndim(tex_a) == 2 and np.ndim(tex_b) == 2
    a = as_image(tex_a, "tex_a")
    b = as_image(tex_b, "tex_b")
    if a.shape[2] != b.shape[2]:
        raise ShapeError(f"tex_b: has {b.shape[2]} channels but tex_a has {a.shape[2]}")
    ua = _as_uv(uv_a, "uv_a")
    ub = _as_uv(uv_b, "uv_b")
    if ua.shape != ub.shape:
        raise ShapeError(
            f"uv_b: expected shape {shape_str(ua.shape)} (like uv_a), got {shape_str(ub.shape)}"
        )
    tris = as_indices(triangles, "triangles", ("T", 3), ua.shape[0])
    tt = as_unit_interval(t, "t")
    out, mask = _core.morph_texture(a, ua, b, ub, tris, tt, return_mask)
    if was_2d:
        out = out[:, :, 0]
    if return_mask:
        assert mask is not None
        return out, mask
    return out
