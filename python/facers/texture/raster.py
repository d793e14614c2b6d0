"""Texels of an atlas as points of the mesh: for each texel, the triangle it lies in and its
barycentric weights there (:func:`texel_raster`), and per-corner values interpolated to the
texels (:meth:`TexelRaster.interpolate`).

The triangle under each texel is the one the Rust renderer draws there (the uv triangles as a
mesh at depths by their index: the rasterizer's top-left rule, as the warps that fill the
texture use), the weights come from the texel centre's position in the triangle's uv corners:
one Rust kernel (``facers._core.texel_raster``, ``rust/src/texel.rs``), bit for bit the numpy
formulation :func:`reference_texel_raster` (a render's depth map, then the weights in numpy;
``benches/bench_texture.py`` compares the two). The raster depends on the layout and the
texture size only, so it is also cached.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._memo import Memo
from .._validate import as_float_array, as_indices
from ..render import Camera, render
from .atlas import Atlas
from .fill import _nearest_labels, island_padding

__all__ = ["TexelRaster", "reference_interpolate", "reference_texel_raster", "texel_raster"]


@dataclass(frozen=True, eq=False)
class TexelRaster:
    """The covered texels of an atlas at one size.

    Attributes
    ----------
    size : (width, height)
    flat : (K,) int64
        The covered texels' flat indices (row-major).
    triangle : (K,) int32
        The triangle under each.
    rows : (K, 3) int32
        Its three corners' rows of the atlas's ``uv`` table.
    bary : (K, 3) float32
        The texel centre's barycentric weights in it.
    """

    size: tuple[int, int]
    flat: NDArray[np.int64]
    triangle: NDArray[np.int32]
    rows: NDArray[np.int32]
    bary: NDArray[np.float32]
    _padding: list[NDArray[np.int64] | None] = field(default_factory=list, repr=False)
    _padding_lock: threading.Lock = field(default_factory=threading.Lock, repr=False)

    @property
    def covered(self) -> NDArray[np.bool_]:
        """(H, W) bool: the texels some triangle covers."""
        w, h = self.size
        out = np.zeros(h * w, bool)
        out[self.flat] = True
        return out.reshape(h, w)

    def interpolate(self, values: Any) -> NDArray[np.float32]:
        """(K, C) float32: per-row values (M, C) of the atlas's ``uv`` table (or (M,)),
        interpolated linearly at the covered texels: ``v[r0]·b0 + v[r1]·b1 + v[r2]·b2`` in
        float32, left to right (one Rust pass, ``facers._core.interpolate_texels``: the same
        bits as numpy corner by corner, :func:`reference_interpolate`, in about a quarter of
        the time: 1.19 million texels of 3 values 33 ms by numpy, 8-10 ms here)."""
        v = np.asarray(values, np.float32)
        flat = v.ndim == 1
        v2 = np.ascontiguousarray(v[:, None] if flat else v)
        rows = np.ascontiguousarray(self.rows, np.int32)
        bary = np.ascontiguousarray(self.bary, np.float32)
        out: NDArray[np.float32] = _core.interpolate_texels(v2, rows, bary)
        return out

    @property
    def padding(self) -> NDArray[np.int64] | None:
        """(H·W,) for every texel the covered texel (an index into ``flat``) whose value it
        takes in :meth:`padded`: itself where covered, the nearest covered one in the gutters
        between islands (:func:`facers.texture.fill.island_padding`); None when every texel
        is covered or none is. Computed once per raster (a thread asking for it while another
        computes it waits)."""
        with self._padding_lock:
            if not self._padding:
                self._padding.append(self._make_padding())
            return self._padding[0]

    def _make_padding(self) -> NDArray[np.int64] | None:
        w, h = self.size
        if len(self.flat) in (0, h * w):
            return None
        if len(self.flat) < 2 or bool(np.all(self.flat[1:] > self.flat[:-1])):
            # the covered texels in row-major order (as the kernel gives them): the labels of
            # island_padding's distance transform are their ranks, plus 1
            out: NDArray[np.int64] = _nearest_labels(self.covered) - 1
        else:
            src = island_padding(self.covered)
            assert src is not None
            rank = np.zeros(h * w, np.int64)
            rank[self.flat] = np.arange(len(self.flat))
            out = rank[src]
        out.setflags(write=False)
        return out

    def padded(self, values: NDArray[Any]) -> NDArray[Any]:
        """(H, W, C) image of per-texel values (K, C), the gutters between islands given the
        nearest covered texel's value (:attr:`padding`): so bilinear samples at an island's
        border, and mip-maps, see the island's own colours. Keeps the dtype."""
        pad = self.padding
        w, h = self.size
        if pad is None:
            if len(self.flat) == h * w:
                return values.reshape(h, w, -1)
            return self.image(values)
        # np.take, not values[pad]: the same rows, about three times faster (rows of 3 values)
        return np.take(values.reshape(len(self.flat), -1), pad, axis=0).reshape(h, w, -1)

    def image(self, values: NDArray[Any], fill: float = 0.0) -> NDArray[np.float32]:
        """(H, W, C) float32 image of per-texel values (K, C), ``fill`` where uncovered."""
        w, h = self.size
        c = values.shape[1] if values.ndim == 2 else 1
        out = np.full((h * w, c), fill, np.float32)
        out[self.flat] = values.reshape(len(self.flat), c)
        return out.reshape(h, w, c)


_CACHE = Memo(4)


def texel_raster(atlas: Atlas, size: tuple[int, int]) -> TexelRaster:
    """The texels of ``atlas`` at ``size`` = (width, height) (module docstring); cached (a
    thread asking for it while another makes it waits for that one)."""
    w, h = int(size[0]), int(size[1])
    # the atlas by identity (an Atlas hashes so; atlas_for's are cached)
    return _CACHE.get((atlas, (w, h)), lambda: _make_raster(atlas, w, h))


def _make_raster(atlas: Atlas, w: int, h: int) -> TexelRaster:
    uv = as_float_array(atlas.uv, "uv", ("M", 2), core_checks=True)
    uvt = as_indices(
        atlas.uv_triangles, "uv_triangles", ("T", 3), len(uv), what="texture coordinates"
    )
    flat, tri, rows, bary = _core.texel_raster(uv, uvt, w, h)
    return TexelRaster((w, h), flat, tri, rows, bary)


def reference_interpolate(raster: TexelRaster, values: Any) -> NDArray[np.float32]:
    """:meth:`TexelRaster.interpolate` in numpy (corner by corner, in place): the kernel's
    reference, which its test compares with bit for bit."""
    v = np.asarray(values, np.float32)
    v2 = v[:, None] if v.ndim == 1 else v
    out = np.take(v2, raster.rows[:, 0], axis=0)
    out *= raster.bary[:, 0:1]
    tmp = np.take(v2, raster.rows[:, 1], axis=0)
    tmp *= raster.bary[:, 1:2]
    out += tmp
    np.take(v2, raster.rows[:, 2], axis=0, out=tmp)
    tmp *= raster.bary[:, 2:3]
    out += tmp
    return out


def reference_texel_raster(atlas: Atlas, size: tuple[int, int]) -> TexelRaster:
    """:func:`texel_raster` in numpy (not cached): a render of the uv triangles whose depth is
    each triangle's index, then the weights. The kernel's peer and the reference its test
    compares it with, bit for bit."""
    w, h = int(size[0]), int(size[1])
    uvt = np.asarray(atlas.uv_triangles, np.int64)
    px = np.asarray(atlas.uv, np.float64) * [w, h] - 0.5  # pixel centres at integers
    t = len(uvt)
    corners = px[uvt].reshape(-1, 2)
    # one vertex per corner, its depth the triangle's index (+1: every depth ≥ 1)
    depth_of = np.repeat(np.arange(t, dtype=np.float64) + 1.0, 3)
    pts = np.column_stack([corners, depth_of]).astype(np.float32)
    cam = Camera(np.eye(3), np.zeros(3), 1.0, np.zeros(2), w, h, "orthographic")
    _, depth = render(pts, np.arange(3 * t).reshape(t, 3), camera=cam, return_depth=True)
    d = depth.ravel()
    flat = np.flatnonzero(np.isfinite(d))
    tri = (np.round(d[flat]) - 1.0).astype(np.int64)
    ok = (tri >= 0) & (tri < t)
    flat, tri = flat[ok], tri[ok]
    p = np.stack([flat % w, flat // w], axis=1).astype(np.float64)
    a, b, c = px[uvt[tri, 0]], px[uvt[tri, 1]], px[uvt[tri, 2]]
    v0, v1, v2 = b - a, c - a, p - a
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    den = np.where(np.abs(den) < 1e-12, 1e-12, den)
    l1 = (v2[:, 0] * v1[:, 1] - v1[:, 0] * v2[:, 1]) / den
    l2 = (v0[:, 0] * v2[:, 1] - v2[:, 0] * v0[:, 1]) / den
    bary = np.clip(np.stack([1.0 - l1 - l2, l1, l2], axis=1), 0.0, 1.0)
    bary /= np.maximum(bary.sum(axis=1, keepdims=True), 1e-12)
    return TexelRaster(
        (w, h), flat, tri.astype(np.int32), uvt[tri].astype(np.int32), bary.astype(np.float32)
    )
