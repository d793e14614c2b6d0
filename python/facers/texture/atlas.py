"""A fixed texture atlas for a head's topology: the same uv layout for every face fitted on it.

Every fitted face of the generic head shares the generic head's triangles, so one layout made
from the generic mesh serves them all (:func:`atlas_for`): eq. 9's morph then pairs two faces'
texture coordinates trivially, and a texel is the same point of the face on every person.

How the layout is made (:func:`make_atlas`, deterministic)
---------------------------------------------------------
1. **Charts by direction.** Each triangle takes the one of six directions — front (+z), the
   subject's left (+x) and right (−x), back (−z), top (+y), bottom (−y) — its normal is
   closest to; :data:`SMOOTHING_PASSES` majority votes among edge neighbours remove specks
   (a vote is taken only where the triangle still faces the new direction by
   :data:`MIN_FACING`). So the face is one chart seen as the front photo sees it, each side
   one chart seen as its profile, and the crown, the back and the underside of the chin their
   own.
2. **Islands.** The connected triangles of one direction form an island, projected
   orthographically along its direction (front: x right, y up; the sides as their profile
   photos show them; the top seen from above with the face down; the bottom from below).
   Every triangle of an island faces its direction, so none is flipped; an island whose
   outline crosses itself (a fold, the helix of an ear) is cut in two across its longer
   side, again, until none does (:func:`_self_overlaps`). Islands do not share texels.
3. **Packing.** Islands are placed upright on shelves, tallest first, at one density
   (:data:`DENSITY` texels per model unit) with :data:`PADDING` texels between them, in a
   rectangle about as wide as it is high.

The texel density is uniform: a texel covers about the same area of skin everywhere (the
photos sample the head about uniformly too). A face's texture is the layout at the density of
its photos (:func:`texture_size`).

The generic head's islands (steps 1 and 2, the slow part: about 0.4 s) ship with the package
(:data:`GENERIC_LAYOUT`, 10 kB, written by ``python -m facers.texture``), with a digest of the
mesh and the constants they were made from: :func:`atlas_for` packs them (step 3) in a few
milliseconds, and makes them anew if the generic head or the constants changed (a test checks
that the shipped layout is :func:`make_atlas`'s).
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._memo import Memo
from ..errors import InputError

__all__ = [
    "DENSITY",
    "DIRECTIONS",
    "GENERIC_LAYOUT",
    "PADDING",
    "Atlas",
    "atlas_for",
    "make_atlas",
    "texture_size",
    "write_generic_layout",
]

#: The chart directions: front, left (+x, the subject's left), right, back, top, bottom.
DIRECTIONS: dict[str, tuple[float, float, float]] = {
    "front": (0.0, 0.0, 1.0),
    "left": (1.0, 0.0, 0.0),
    "right": (-1.0, 0.0, 0.0),
    "back": (0.0, 0.0, -1.0),
    "top": (0.0, 1.0, 0.0),
    "bottom": (0.0, -1.0, 0.0),
}
#: Per direction, the model axes of an island's columns and rows (rows grow downwards): each
#: chart looks as a camera on that side sees the head, upright.
_AXES = {
    "front": ((1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),
    "left": ((0.0, 0.0, -1.0), (0.0, -1.0, 0.0)),
    "right": ((0.0, 0.0, 1.0), (0.0, -1.0, 0.0)),
    "back": ((-1.0, 0.0, 0.0), (0.0, -1.0, 0.0)),
    "top": ((1.0, 0.0, 0.0), (0.0, 0.0, 1.0)),
    "bottom": ((1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),
}
#: Majority votes among edge neighbours that smooth the chart labels.
SMOOTHING_PASSES = 4
#: A triangle joins a neighbour's chart only if its unit normal's component along that chart's
#: direction is at least this (the projection then shrinks it at most 1 / MIN_FACING-fold).
MIN_FACING = 0.35
#: Texels per model unit of the layout (uv are normalized; a face's texture scales it).
DENSITY = 256.0
#: Texels between islands at :data:`DENSITY` (a face at twice the density gets twice as many).
PADDING = 3
#: Deepest recursion of the island splits (2^depth pieces at most).
_MAX_SPLITS = 12


@dataclass(frozen=True, eq=False)
class Atlas:
    """A texture layout for one topology.

    Attributes
    ----------
    uv : (M, 2) float32
        Texture coordinates in [0, 1] (origin top-left, v down; pixel ``x = u·W − ½``), M ≥ N:
        row ``i < N`` is vertex ``i`` in the first island holding it, further rows are the
        copies of vertices on an island's border in the other islands.
    uv_triangles : (T, 3) int64
        Per-corner rows of ``uv``.
    island : (T,) int32
        The island of each triangle.
    chart : (T,) int8
        Its direction, an index into :data:`DIRECTIONS`.
    vertex : (M,) int64
        The mesh vertex of each row of ``uv``.
    width, height : int
        The layout's size in texels at :data:`DENSITY`.
    """

    uv: NDArray[np.float32]
    uv_triangles: NDArray[np.int64]
    island: NDArray[np.int32]
    chart: NDArray[np.int8]
    vertex: NDArray[np.int64]
    width: int
    height: int

    def __post_init__(self) -> None:
        for a in (self.uv, self.uv_triangles, self.island, self.chart, self.vertex):
            a.setflags(write=False)

    @property
    def islands(self) -> int:
        """How many islands the layout has."""
        return int(self.island.max()) + 1 if len(self.island) else 0


def texture_size(atlas: Atlas, density: float, limit: int = 4096) -> tuple[int, int]:
    """(width, height) of a texture holding ``atlas`` at ``density`` texels per model unit,
    scaled down so that neither side exceeds ``limit``."""
    k = min(density / DENSITY, limit / max(atlas.width, atlas.height))
    return max(16, round(atlas.width * k)), max(16, round(atlas.height * k))


def _edge_pairs(t: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """(E, 2) pairs of triangles sharing an edge (a manifold edge: exactly two triangles)."""
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    key = e[:, 0] * n + e[:, 1]
    owner = np.tile(np.arange(len(t)), 3)
    order = np.argsort(key, kind="stable")
    k, o = key[order], owner[order]
    same = np.flatnonzero(k[1:] == k[:-1])
    # an edge of three or more triangles (non-manifold) pairs its first two only
    out: NDArray[np.int64] = np.stack([o[same], o[same + 1]], axis=1)
    return out


def _components(pairs: NDArray[np.int64], keep: NDArray[np.bool_], count: int) -> NDArray[Any]:
    """Connected components of ``count`` triangles joined by the ``pairs`` where ``keep``."""
    p = pairs[keep]
    graph = coo_matrix((np.ones(len(p)), (p[:, 0], p[:, 1])), shape=(count, count))
    _, labels = connected_components(graph, directed=False)
    return np.asarray(labels)


def _segments_cross(a0: Any, a1: Any, b0: Any, b1: Any) -> NDArray[np.bool_]:
    """Whether segments a0a1 and b0b1 (broadcast, (..., 2)) cross properly."""

    def orient(p: Any, q: Any, r: Any) -> Any:
        return (q[..., 0] - p[..., 0]) * (r[..., 1] - p[..., 1]) - (q[..., 1] - p[..., 1]) * (
            r[..., 0] - p[..., 0]
        )

    d1, d2 = orient(a0, a1, b0), orient(a0, a1, b1)
    d3, d4 = orient(b0, b1, a0), orient(b0, b1, a1)
    out: NDArray[np.bool_] = (d1 * d2 < 0) & (d3 * d4 < 0)
    return out


def _self_overlaps(t: NDArray[np.int64], xy: NDArray[np.float64], n: int) -> bool:
    """Whether an island's outline (its edges used by one of its triangles) crosses itself. Its
    triangles all face one way, so an outline without crossings means no two overlap."""
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    s = np.sort(e, axis=1)
    key = s[:, 0] * n + s[:, 1]
    uniq, counts = np.unique(key, return_counts=True)
    border = uniq[counts == 1]
    if len(border) < 4:
        return False
    a, b = border // n, border % n
    p0, p1 = xy[a], xy[b]
    chunk = max(1, 4_000_000 // len(border))
    for i in range(0, len(border), chunk):
        sl = slice(i, i + chunk)
        cross = _segments_cross(p0[sl, None], p1[sl, None], p0[None], p1[None])
        shared = (
            (a[sl, None] == a[None]) | (a[sl, None] == b[None])
            | (b[sl, None] == a[None]) | (b[sl, None] == b[None])
        )  # fmt: skip
        if (cross & ~shared).any():
            return True
    return False


def _split(
    tris: NDArray[np.int64], t: NDArray[np.int64], xy: NDArray[np.float64], n: int, depth: int
) -> list[NDArray[np.int64]]:
    """The island of triangles ``tris`` (indices into ``t``), cut across its longer side until
    no piece's outline crosses itself."""
    if depth >= _MAX_SPLITS or len(tris) <= 1 or not _self_overlaps(t[tris], xy, n):
        return [tris]
    c = xy[t[tris]].mean(axis=1)
    span = c.max(axis=0) - c.min(axis=0)
    axis = int(np.argmax(span))
    cut = np.median(c[:, axis])
    lo = c[:, axis] <= cut
    if lo.all() or not lo.any():
        return [tris]
    return _split(tris[lo], t, xy, n, depth + 1) + _split(tris[~lo], t, xy, n, depth + 1)


def _labels(
    t: NDArray[np.int64], normals: NDArray[np.float64], pairs: NDArray[np.int64]
) -> NDArray[np.int64]:
    """Each triangle's chart direction, smoothed by majority votes (module docstring)."""
    dirs = np.array(list(DIRECTIONS.values()))
    facing = normals @ dirs.T  # (T, 6)
    label = np.argmax(facing, axis=1)
    k = len(dirs)
    for _ in range(SMOOTHING_PASSES):
        votes = np.zeros((len(t), k))
        votes[np.arange(len(t)), label] += 1.5
        np.add.at(votes, (pairs[:, 0], label[pairs[:, 1]]), 1.0)
        np.add.at(votes, (pairs[:, 1], label[pairs[:, 0]]), 1.0)
        votes[facing < MIN_FACING] = -1.0
        votes[np.arange(len(t)), label] = np.maximum(votes[np.arange(len(t)), label], 0.0)
        label = np.argmax(votes, axis=1)
    out: NDArray[np.int64] = np.asarray(label, np.int64)
    return out


def make_atlas(vertices: Any, triangles: Any) -> Atlas:
    """The atlas of a mesh (module docstring): made from its shape, for its topology.

    Parameters
    ----------
    vertices : (N, 3) float
        The mesh whose shape lays the charts out (for fitted faces: the generic head).
    triangles : (T, 3) int

    Raises
    ------
    InputError
        An empty mesh, or indices outside the vertices.
    """
    v = np.asarray(vertices, np.float64)
    t = np.asarray(triangles, np.int64)
    if v.ndim != 2 or v.shape[1] != 3 or t.ndim != 2 or t.shape[1] != 3 or not len(t):
        raise InputError(f"mesh: expected (N, 3) vertices and (T, 3) triangles, got "
                         f"{v.shape} and {t.shape}")  # fmt: skip
    n = len(v)
    if t.min() < 0 or t.max() >= n:
        raise InputError("triangles: index outside the vertices")
    return _pack(v, t, *_islands(v, t))


def _islands(
    v: NDArray[np.float64], t: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Each triangle's island and its chart direction (an index into :data:`DIRECTIONS`): the
    module docstring's steps 1 and 2."""
    n = len(v)
    cross = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    length = np.linalg.norm(cross, axis=1)
    normals = cross / np.maximum(length, 1e-20)[:, None]
    pairs = _edge_pairs(t, n)
    label = _labels(t, normals, pairs)
    comp = _components(pairs, label[pairs[:, 0]] == label[pairs[:, 1]], len(t))
    order = np.argsort(comp, kind="stable")
    bounds = np.flatnonzero(np.diff(comp[order])) + 1
    island = np.empty(len(t), np.int64)
    count = 0
    for group in np.split(order, bounds):
        xy = _projection(v, int(label[group[0]]))
        for piece in _split(np.sort(group), t, xy, n, 0):
            island[piece] = count
            count += 1
    return island, label


def _projection(v: NDArray[np.float64], direction: int) -> NDArray[np.float64]:
    """(N, 2) every vertex as the chart of ``direction`` lays it out (model units)."""
    a, b = (np.asarray(x) for x in _AXES[list(DIRECTIONS)[direction]])
    out: NDArray[np.float64] = np.stack([v @ a, v @ b], axis=1)
    return out


def _pack(
    v: NDArray[np.float64], t: NDArray[np.int64], island: NDArray[np.int64],
    chart: NDArray[np.int64],
) -> Atlas:  # fmt: skip
    """Islands (numbered from 0, each triangle's ``island`` and ``chart``) on shelves, tallest
    first (module docstring, step 3)."""
    count = int(island.max()) + 1
    proj = np.stack([_projection(v, d) for d in range(len(DIRECTIONS))])
    corner = proj[chart[:, None], t] * DENSITY  # (T, 3, 2) texels, before placing
    order = np.argsort(island, kind="stable")
    starts = np.flatnonzero(np.diff(island[order], prepend=-1))
    by_island = corner[order]
    lo = np.minimum.reduceat(by_island.min(axis=1), starts)
    hi = np.maximum.reduceat(by_island.max(axis=1), starts)
    sizes = np.ceil(hi - lo) + 1 + PADDING
    width = int(max(np.ceil(np.sqrt(1.1 * float(np.prod(sizes, axis=1).sum()))), sizes[:, 0].max()))
    # tallest first; ties (mirror-image islands) keep their order, so the packing is
    # deterministic and the two sides land alike
    place = np.zeros((count, 2))
    x = y = shelf = 0.0
    for i in sorted(range(count), key=lambda i: (-sizes[i, 1], i)):
        w, h = sizes[i]
        if x + w > width and x > 0:
            x, y, shelf = 0.0, y + shelf, 0.0
        place[i] = (x + PADDING, y + PADDING)
        x += w
        shelf = max(shelf, h)
    height = int(np.ceil(y + shelf + PADDING))
    width += PADDING
    n = len(v)
    corner_uv = corner - lo[island][:, None] + place[island][:, None]
    # one uv row per (vertex, island): the vertex's own row for its first island, copies after
    key = t * (count + 1) + island[:, None]
    uniq, first_corner, inverse = np.unique(key.ravel(), return_index=True, return_inverse=True)
    vert = uniq // (count + 1)
    own = np.zeros(len(uniq), bool)
    _, first_of_vertex = np.unique(vert, return_index=True)
    own[first_of_vertex] = True
    rows = np.empty(len(uniq), np.int64)
    rows[own] = vert[own]
    extra = np.flatnonzero(~own)
    rows[extra] = n + np.arange(len(extra))
    uv_px = np.zeros((n + len(extra), 2))
    uv_px[rows] = corner_uv.reshape(-1, 2)[first_corner]
    uv = np.stack([(uv_px[:, 0] + 0.5) / width, (uv_px[:, 1] + 0.5) / height], axis=1)
    uv_triangles = rows[inverse].reshape(-1, 3)
    vertex = np.zeros(len(uv), np.int64)
    vertex[uv_triangles] = t
    return Atlas(uv.astype(np.float32), uv_triangles, island.astype(np.int32),
                 chart.astype(np.int8), vertex, width, height)  # fmt: skip


_CACHE = Memo(4)

#: The generic head's layout as shipped (:func:`write_generic_layout`): each triangle's island
#: and chart, from which :func:`_pack` places the islands (the slow part of
#: :func:`make_atlas`, cutting the islands until none overlaps itself, is done once, here).
GENERIC_LAYOUT = "generic_atlas.npz"


def _digest(triangles: NDArray[np.int64], n: int) -> bytes:
    h = hashlib.blake2b(np.ascontiguousarray(triangles, np.int64).data, digest_size=16)
    h.update(str(n).encode())
    return h.digest()


def _layout_digest(v: NDArray[np.float64], t: NDArray[np.int64]) -> str:
    """What a shipped layout was made from: the mesh and the constants of steps 1 and 2."""
    h = hashlib.blake2b(np.ascontiguousarray(v, np.float64).data, digest_size=16)
    h.update(np.ascontiguousarray(t, np.int64).data)
    h.update(repr((DIRECTIONS, _AXES, SMOOTHING_PASSES, MIN_FACING, _MAX_SPLITS)).encode())
    return h.hexdigest()


def _layout_path() -> Any:
    from importlib.resources import files

    return files("facers") / "data" / GENERIC_LAYOUT


def write_generic_layout(path: Any = None) -> Any:
    """Write the generic head's layout (:data:`GENERIC_LAYOUT`, in the package's data unless
    ``path``): run ``python -m facers.texture`` after changing the generic head or the
    layout's constants (a test checks that the shipped one is :func:`make_atlas`'s)."""
    from ..head import load_generic

    g = load_generic()
    v, t = np.asarray(g.vertices, np.float64), np.asarray(g.triangles, np.int64)
    island, chart = _islands(v, t)
    out = _layout_path() if path is None else path
    with open(out, "wb") as f:
        np.savez_compressed(f, island=island.astype(np.uint16), chart=chart.astype(np.int8),
                            digest=np.array(_layout_digest(v, t)))  # fmt: skip
    return out


def _shipped(
    v: NDArray[np.float64], t: NDArray[np.int64]
) -> tuple[NDArray[np.int64], NDArray[np.int64]] | None:
    """:func:`_islands` as shipped, if the shipped layout was made from this mesh (else None)."""
    try:
        with _layout_path().open("rb") as f, np.load(f) as z:
            if str(z["digest"]) != _layout_digest(v, t):
                return None
            island, chart = z["island"].astype(np.int64), z["chart"].astype(np.int64)
    except (OSError, KeyError, ValueError):
        return None
    if island.shape != (len(t),) or chart.shape != (len(t),):
        return None
    return island, chart


def atlas_for(mesh: Any) -> Atlas:
    """The atlas of ``mesh``'s topology (a Face, a Head): for the generic head's triangles the
    layout made from the generic head (the same for every face fitted on it; shipped with the
    package, :data:`GENERIC_LAYOUT`), for any other topology the one made from ``mesh`` itself.
    Cached in the process by the triangles (a thread asking for it while another makes it
    waits for that one)."""
    t = np.asarray(mesh.triangles, np.int64)
    n = len(mesh.vertices)
    return _CACHE.get(_digest(t, n), lambda: _make_atlas_for(mesh, t, n))


def _make_atlas_for(mesh: Any, t: NDArray[np.int64], n: int) -> Atlas:
    from ..head import load_generic

    generic = load_generic()
    gt = np.asarray(generic.triangles, np.int64)
    if generic.n_vertices == n and gt.shape == t.shape and np.array_equal(gt, t):
        gv = np.asarray(generic.vertices, np.float64)
        shipped = _shipped(gv, gt)
        return _pack(gv, gt, *(_islands(gv, gt) if shipped is None else shipped))
    return make_atlas(mesh.vertices, t)
