"""Mesh geometry the shape prior's registration and transfer need: closest points on triangles
(with barycentric coordinates), normals, mirror maps, edges and mesh Laplacians."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

if TYPE_CHECKING:
    from scipy.spatial import cKDTree

F = NDArray[np.float64]
Idx = NDArray[np.int64]

__all__ = [
    "boundary_vertices",
    "closest_on_triangles",
    "edges",
    "fibonacci_directions",
    "mirror_map",
    "quads_to_triangles",
    "uniform_laplacian",
    "vertex_normals",
    "visible_vertices",
]


def quads_to_triangles(quads: NDArray[np.integer]) -> Idx:
    """(F, 4) quads (corners counter-clockwise) → (2F, 3) triangles, each quad split along its
    0–2 diagonal; triangle ``f`` and ``F + f`` come from quad ``f``."""
    q = np.asarray(quads, np.int64)
    return np.concatenate([q[:, [0, 1, 2]], q[:, [0, 2, 3]]])


def edges(triangles: Idx) -> Idx:
    """(E, 2) unique undirected edges (smaller id first) of a triangle mesh."""
    t = np.asarray(triangles, np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    out: Idx = np.unique(e, axis=0)
    return out


def boundary_vertices(triangles: Idx, n: int) -> NDArray[np.bool_]:
    """(n,) bool: vertices on an edge used by one triangle only (an open boundary)."""
    t = np.asarray(triangles, np.int64)
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    key, count = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    single = key[count == 1]
    out = np.zeros(n, bool)
    out[single // n] = True
    out[single % n] = True
    return out


def vertex_normals(vertices: F, triangles: Idx) -> F:
    """(n, 3) unit area-weighted vertex normals (zero for unused vertices)."""
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64)
    fn = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    out = np.zeros_like(v)
    for k in range(3):
        np.add.at(out, t[:, k], fn)
    norm = np.linalg.norm(out, axis=1, keepdims=True)
    return np.divide(out, norm, out=np.zeros_like(out), where=norm > 0)  # type: ignore[no-any-return]


def uniform_laplacian(triangles: Idx, n: int) -> sparse.csr_matrix:
    """(n, n) graph Laplacian L = D − A of the mesh's edges (rows sum to 0)."""
    e = edges(triangles)
    a = sparse.coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    a = (a + a.T).tocsr()
    deg = np.asarray(a.sum(axis=1)).ravel()
    return (sparse.diags(deg) - a).tocsr()


def mirror_map(vertices: F, tolerance: float) -> Idx:
    """For each vertex the id of the vertex nearest its mirror image (x → −x); −1 where that is
    farther than ``tolerance``."""
    from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.1 s to import

    v = np.asarray(vertices, np.float64)
    dist, idx = cKDTree(v).query(v * [-1.0, 1.0, 1.0])
    out = np.asarray(idx, np.int64)
    out[dist > tolerance] = -1
    return out


def _closest_on_each(p: F, a: F, b: F, c: F) -> tuple[F, F]:
    """Closest point to p on triangle (a, b, c), elementwise over leading axes (Ericson,
    *Real-Time Collision Detection* §5.1.5). Returns the barycentric coordinates (..., 3) and
    the point (..., 3)."""
    ab, ac, ap = b - a, c - a, p - a
    d1 = np.einsum("...i,...i", ab, ap)
    d2 = np.einsum("...i,...i", ac, ap)
    bp = p - b
    d3 = np.einsum("...i,...i", ab, bp)
    d4 = np.einsum("...i,...i", ac, bp)
    cp = p - c
    d5 = np.einsum("...i,...i", ab, cp)
    d6 = np.einsum("...i,...i", ac, cp)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v_in = vb / denom
        w_in = vc / denom
        t_ab = d1 / (d1 - d3)
        t_ac = d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    shape = d1.shape
    bary = np.empty((*shape, 3))
    bary[...] = np.stack([1 - v_in - w_in, v_in, w_in], axis=-1)
    # Voronoi regions, in the order of the reference algorithm (later ones win where they hold).
    regions = [
        ((va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0), np.stack([0 * t_bc, 1 - t_bc, t_bc], -1)),
        ((vb <= 0) & (d2 >= 0) & (d6 <= 0), np.stack([1 - t_ac, 0 * t_ac, t_ac], -1)),
        ((d6 >= 0) & (d5 <= d6), np.stack([0 * d1, 0 * d1, 1 + 0 * d1], -1)),
        ((vc <= 0) & (d1 >= 0) & (d3 <= 0), np.stack([1 - t_ab, t_ab, 0 * t_ab], -1)),
        ((d3 >= 0) & (d4 <= d3), np.stack([0 * d1, 1 + 0 * d1, 0 * d1], -1)),
        ((d1 <= 0) & (d2 <= 0), np.stack([1 + 0 * d1, 0 * d1, 0 * d1], -1)),
    ]
    for mask, value in regions:
        bary[mask] = value[mask]
    bary = np.nan_to_num(bary, nan=1.0 / 3.0)
    point = bary[..., :1] * a + bary[..., 1:2] * b + bary[..., 2:] * c
    return bary, point


def closest_on_triangles(
    points: F, vertices: F, triangles: Idx, k: int = 16, tree: cKDTree | None = None
) -> tuple[Idx, F, F, F]:
    """The closest point of a triangle mesh to each of ``points`` (m, 3).

    The candidates of a point are the ``k`` triangles with the nearest centroids (``tree``: a
    :class:`scipy.spatial.cKDTree` of those centroids, built when not given); enough on meshes
    whose triangles are small against the distances asked about.

    Returns
    -------
    tri : (m,) int64
        The triangle holding the closest point.
    bary : (m, 3) float64
        Its barycentric coordinates in that triangle (corners in ``triangles`` order).
    closest : (m, 3) float64
    dist : (m,) float64
    """
    p = np.asarray(points, np.float64)
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64)
    if tree is None:
        from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.1 s to import

        tree = cKDTree(v[t].mean(axis=1))
    k = min(k, len(t))
    tri_out = np.empty(len(p), np.int64)
    bary_out = np.empty((len(p), 3))
    for start in range(0, len(p), 4096):
        q = p[start : start + 4096]
        _, cand = tree.query(q, k=k)
        cand = np.asarray(cand, np.int64).reshape(len(q), k)
        corners = v[t[cand]]  # (m, k, 3, 3)
        bary, point = _closest_on_each(
            q[:, None, :], corners[:, :, 0], corners[:, :, 1], corners[:, :, 2]
        )
        d2 = ((point - q[:, None, :]) ** 2).sum(-1)
        best = np.argmin(d2, axis=1)
        rows = np.arange(len(q))
        tri_out[start : start + len(q)] = cand[rows, best]
        bary_out[start : start + len(q)] = bary[rows, best]
    closest = np.einsum("mk,mkd->md", bary_out, v[t[tri_out]])
    dist = np.linalg.norm(closest - p, axis=1)
    return tri_out, bary_out, closest, dist


def fibonacci_directions(n: int) -> F:
    """(n, 3) unit vectors spread evenly over the sphere (a Fibonacci lattice)."""
    i = np.arange(n) + 0.5
    phi = np.arccos(1.0 - 2.0 * i / n)
    theta = np.pi * (1.0 + 5.0**0.5) * i
    return np.stack([np.cos(theta) * np.sin(phi), np.cos(phi), np.sin(theta) * np.sin(phi)], 1)


def visible_vertices(
    vertices: F, triangles: Idx, directions: int = 64, size: int = 768, tolerance: float = 0.004
) -> NDArray[np.int64]:
    """(n,) int64: from how many of ``directions`` directions around the mesh an orthographic
    camera sees each vertex (its depth within ``tolerance`` model units of the z-buffer's).
    Zero for what lies behind closed lips or behind the eyeballs; a few for the inside of a
    nostril, seen through its opening only."""
    from ..render import Camera, render

    v = np.asarray(vertices, np.float64)
    seen = np.zeros(len(v), np.int64)
    centre = 0.5 * (v.min(0) + v.max(0))
    radius = float(np.linalg.norm(v - centre, axis=1).max())
    focal = 0.98 * size / (2 * radius)
    for d in fibonacci_directions(directions):
        fwd = -d  # the camera looks along −d, from outside at +d
        up = np.array([0.0, 1.0, 0.0]) if abs(d[1]) < 0.9 else np.array([1.0, 0.0, 0.0])
        right = np.cross(fwd, up)
        right /= np.linalg.norm(right)
        down = np.cross(fwd, right)
        rot = np.stack([right, down, fwd])
        trans = -rot @ centre + np.array([0.0, 0.0, 2 * radius])
        cam = Camera(rot, trans, focal, np.array([(size - 1) / 2] * 2), size, size)
        _, depth = render(v.astype(np.float32), triangles, camera=cam, return_depth=True)
        px, z = cam.project(v, return_depth=True)
        c = np.clip(np.round(px[:, 0]).astype(np.int64), 0, size - 1)
        r = np.clip(np.round(px[:, 1]).astype(np.int64), 0, size - 1)
        # The farthest depth of the pixel and its 4 neighbours: a vertex on an outline may round
        # to a pixel whose sample hit a nearer triangle, or none.
        near = depth[r, c]
        for dr, dc in ((0, 1), (1, 0), (0, -1), (-1, 0)):
            rr = np.clip(r + dr, 0, size - 1)
            cc = np.clip(c + dc, 0, size - 1)
            near = np.maximum(near, np.where(np.isfinite(depth[rr, cc]), depth[rr, cc], near))
        seen += z <= near + tolerance
    return seen
