"""Filling what no photo shows: smooth extensions of known values into unknown ones."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix, csr_matrix, diags, identity
from scipy.sparse.linalg import splu

from .. import _core

__all__ = [
    "diffuse",
    "fill_from_valid",
    "fill_image",
    "island_padding",
    "pad_islands",
    "screened_fill",
    "smoother",
    "vertex_graph",
    "within_parts",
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
    diffusion: after k steps a vertex's value is a weighted mean over about √k rings).

    One Rust kernel (``facers._core.diffuse``) runs the products with all the channels at once
    and the rows in parallel, the GIL released: the same floats, bit for bit, as scipy's
    ``step @ col`` repeated column by column (per row, the products summed from 0 in the
    order the row stores them), in about 0.6 of the time (the texture's 160 steps of 3 masks
    on 26 331 vertices: 64 ms by scipy, 38 ms here; 2026-12-24, FRLL-50 011, one thread)."""
    out = np.asarray(values, np.float64)
    if iterations <= 0:
        return out
    a = step if isinstance(step, csr_matrix) else csr_matrix(step)
    if a.nnz >= 2**31 or out.ndim not in (1, 2):
        for _ in range(iterations):
            out = a @ out
        return out
    got = _core.diffuse(
        np.asarray(a.indptr, np.int32), np.asarray(a.indices, np.int32),
        np.ascontiguousarray(a.data, np.float64),
        np.ascontiguousarray(out.reshape(len(out), -1)), int(iterations),
    )  # fmt: skip
    result: NDArray[np.float64] = got[:, 0] if out.ndim == 1 else got
    return result


def within_parts(adjacency: csr_matrix, part: NDArray[np.bool_]) -> csr_matrix:
    """``adjacency`` without the edges joining a vertex of ``part`` (n,) to one outside it:
    a fill on it continues each part from its own values only (the hair's from the hair)."""
    a = adjacency.tocoo()
    keep = part[a.row] == part[a.col]
    out: csr_matrix = coo_matrix(
        (a.data[keep], (a.row[keep], a.col[keep])), shape=adjacency.shape
    ).tocsr()
    return out


def screened_fill(
    adjacency: csr_matrix, values: NDArray[Any], confidence: NDArray[Any], smoothness: float
) -> NDArray[np.float64]:
    """Per-vertex values (n, C) that keep ``values`` where ``confidence`` (n,) is 1 and
    continue smoothly where it is lower: the minimizer of
    ``Σ_i c_i |x_i − y_i|² + smoothness · Σ_edges |x_i − x_j|²`` over the vertices with
    ``c < 1``, those with ``c = 1`` held at their values (a screened Poisson problem on the
    mesh graph; one sparse factorization, every channel solved with it). A component with no
    confidence anywhere takes the mean of the confident values."""
    y = np.asarray(values, np.float64).reshape(len(confidence), -1)
    c = np.clip(np.asarray(confidence, np.float64), 0.0, 1.0)
    free = np.flatnonzero(c < 1.0)
    out: NDArray[np.float64] = y.copy()
    if not len(free):
        return out
    fixed = c >= 1.0
    mean = (c[:, None] * y).sum(axis=0) / max(float(c.sum()), 1e-12)
    a_ff = adjacency[free][:, free]
    a_fk = adjacency[free][:, np.flatnonzero(fixed)]
    deg = np.asarray(adjacency[free].sum(axis=1)).ravel()
    # a tiny screen everywhere keeps the system regular where a component has no confidence
    eps = 1e-6
    system = (diags(c[free] + eps + smoothness * deg) - smoothness * a_ff).tocsc()
    rhs = c[free, None] * y[free] + eps * mean[None, :] + smoothness * (a_fk @ y[fixed])
    solve = splu(system).solve
    out[free] = np.column_stack([solve(rhs[:, k]) for k in range(y.shape[1])])
    return out


def pad_islands(image: NDArray[np.float32], covered: NDArray[np.bool_]) -> NDArray[np.float32]:
    """``image`` (H, W, C) with the texels no island covers given the colour of the nearest
    covered texel (:func:`island_padding`), so bilinear samples at an island's border, and
    mip-maps, see the island's own colours."""
    src = island_padding(covered)
    if src is None:
        return image
    out: NDArray[np.float32] = image.reshape(-1, image.shape[2])[src].reshape(image.shape)
    return out


def island_padding(covered: NDArray[np.bool_]) -> NDArray[np.int64] | None:
    """(H·W,) for every texel of the mask ``covered`` (H, W) the flat index of the nearest
    covered texel (itself where covered; a labelled distance transform: one pass), or None
    when all or none are covered."""
    if covered.all() or not covered.any():
        return None
    flat = np.flatnonzero(covered.ravel())
    out: NDArray[np.int64] = flat[_nearest_labels(covered) - 1]
    return out


def _nearest_labels(covered: NDArray[np.bool_]) -> NDArray[np.int64]:
    """(H·W,) for every texel the label of the nearest covered texel of ``covered`` (H, W):
    the covered texels numbered in row-major order from 1 (a labelled distance transform)."""
    _, labels = cv2.distanceTransformWithLabels(
        (~covered).astype(np.uint8), cv2.DIST_L2, 3, labelType=cv2.DIST_LABEL_PIXEL
    )
    return np.asarray(labels, np.int64).ravel()
