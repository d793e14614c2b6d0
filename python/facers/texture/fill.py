"""Filling what no photo shows: smooth extensions of known values into unknown ones."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, diags, identity
from scipy.sparse.linalg import splu

__all__ = [
    "diffuse",
    "fill_from_valid",
    "fill_image",
    "pad_islands",
    "screened_fill",
    "smoother",
    "vertex_graph",
]


def fill_from_valid(image: NDArray[np.float32], valid: NDArray[np.bool_]) -> NDArray[np.float32]:
    """``image`` (H, W) with its invalid pixels replaced by a smooth extension of the valid ones
    (push-pull: a pyramid of valid-weighted means, each level filling the finer one's gaps)."""
    if valid.all() or not valid.any():
        return image
    w0 = valid.astype(np.float32)
    levels: list[tuple[NDArray[Any], NDArray[Any]]] = [(image * w0, w0)]
    while min(levels[-1][1].shape) > 1 and (levels[-1][1] <= 0).any():
        c, w = levels[-1]
        size = (max(1, (w.shape[1] + 1) // 2), max(1, (w.shape[0] + 1) // 2))
        levels.append(
            (cv2.resize(c, size, interpolation=cv2.INTER_AREA),
             cv2.resize(w, size, interpolation=cv2.INTER_AREA))
        )  # fmt: skip
    c, w = levels[-1]
    fill = c / np.maximum(w, 1e-12)
    for c, w in reversed(levels[:-1]):
        up = cv2.resize(fill, (w.shape[1], w.shape[0]), interpolation=cv2.INTER_LINEAR)
        a = np.clip(w, 0.0, 1.0)
        fill = a * (c / np.maximum(w, 1e-12)) + (1.0 - a) * up
    out: NDArray[np.float32] = np.where(valid, image, fill).astype(np.float32)
    return out



def fill_image(image: NDArray[np.float32], valid: NDArray[np.bool_]) -> NDArray[np.float32]:
    """:func:`fill_from_valid` of every channel of ``image`` (H, W, C)."""
    if valid.all() or not valid.any():
        return image
    chans = [fill_from_valid(np.ascontiguousarray(image[:, :, c]), valid)
             for c in range(image.shape[2])]  # fmt: skip
    return np.stack(chans, axis=2)


def vertex_graph(triangles: NDArray[np.int64], n: int) -> csr_matrix:
    """(n, n) symmetric 0/1 adjacency of the mesh's vertices (edges of its triangles)."""
    t = np.asarray(triangles, np.int64)
    i = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
    j = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
    a = coo_matrix((np.ones(len(i)), (i, j)), shape=(n, n)).tocsr()
    a.data[:] = 1.0
    return a


def smoother(adjacency: csr_matrix) -> csr_matrix:
    """The averaging operator ``(I + A) / (1 + degree)`` of a vertex graph: one step of
    :func:`diffuse`."""
    n = adjacency.shape[0]
    m = adjacency + identity(n, format="csr")
    deg = np.asarray(m.sum(axis=1)).ravel()
    out: csr_matrix = diags(1.0 / np.maximum(deg, 1.0)) @ m
    return out.tocsr()


def diffuse(values: NDArray[Any], step: csr_matrix, iterations: int) -> NDArray[np.float64]:
    """``values`` (n,) or (n, C) averaged over mesh neighbours ``iterations`` times (a heat
    diffusion: after k steps a vertex's value is a weighted mean over about √k rings)."""
    out = np.asarray(values, np.float64)
    for _ in range(iterations):
        out = step @ out
    return out


def screened_fill(
    adjacency: csr_matrix, values: NDArray[Any], confidence: NDArray[Any], smoothness: float
) -> NDArray[np.float64]:
    """Per-vertex values (n, C) that follow ``values`` where ``confidence`` (n,) is high and
    continue smoothly where it is 0: the minimizer of
    ``Σ_i c_i |x_i − y_i|² + smoothness · Σ_edges |x_i − x_j|²`` (a screened Poisson problem
    on the mesh graph; one sparse factorization, every channel solved with it). Vertices of a
    component with no confidence anywhere take the mean of the confident values."""
    y = np.asarray(values, np.float64)
    c = np.clip(np.asarray(confidence, np.float64), 0.0, None)
    n = len(c)
    deg = np.asarray(adjacency.sum(axis=1)).ravel()
    lap = diags(deg) - adjacency
    # a tiny screen everywhere keeps the system regular where a component has no confidence
    mean = (c[:, None] * y).sum(axis=0) / max(float(c.sum()), 1e-12)
    eps = 1e-6
    system = (diags(c + eps) + smoothness * lap).tocsc()
    rhs = c[:, None] * y + eps * mean[None, :]
    solve = splu(system).solve
    out = np.column_stack([solve(rhs[:, k]) for k in range(y.shape[1])])
    return out.reshape(n, -1)


#: Texels the islands' colours are spread into the gutters by :func:`pad_islands`.
PAD_TEXELS = 4


def pad_islands(image: NDArray[np.float32], covered: NDArray[np.bool_]) -> NDArray[np.float32]:
    """``image`` (H, W, C) with the texels no island covers filled: :data:`PAD_TEXELS` rings
    around the islands from their neighbours' mean (so bilinear samples at an island's border,
    and mip-maps a little, see the island's own colours), the rest from a coarse push–pull
    (:func:`fill_image` at an eighth of the size)."""
    if covered.all():
        return image
    img = np.where(covered[:, :, None], image, 0.0).astype(np.float32)
    w = covered.astype(np.float32)
    for _ in range(PAD_TEXELS):
        num = cv2.blur(img * w[:, :, None], (3, 3))
        den = cv2.blur(w, (3, 3))
        grow = (w == 0) & (den > 0)
        img[grow] = num[grow] / den[grow][:, None]
        w = np.where(grow, 1.0, w).astype(np.float32)
    rest = w == 0
    if rest.any():
        h, wd = covered.shape
        small = (max(1, wd // 8), max(1, h // 8))
        sw = cv2.resize(w, small, interpolation=cv2.INTER_AREA)
        simg = cv2.resize(img * w[:, :, None], small, interpolation=cv2.INTER_AREA)
        simg = simg / np.maximum(sw, 1e-6)[:, :, None]
        coarse = fill_image(simg.astype(np.float32), sw > 0.5)
        up = cv2.resize(coarse, (wd, h), interpolation=cv2.INTER_LINEAR)
        img[rest] = up[rest]
    return img
