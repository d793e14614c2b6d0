"""Facts about the generic mesh's topology that the fit asks for again and again: its connected
components (the skin, each ear, the eyeballs) and its open boundary (the neck cut, the eye
sockets' rims). They depend on the triangles alone and are kept for the last few meshes, by
the triangles' digest (a fit asks once per view and pass; a re-fit asks again).
"""

from __future__ import annotations

import hashlib
import threading
import weakref
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._validate import _is_frozen
from ..head import Head
from ..prior._geometry import boundary_vertices

__all__ = ["component", "open_boundary", "skin"]

_CACHE: dict[tuple[str, bytes, int], NDArray[np.generic]] = {}
#: The same values by (what, the id of a frozen triangles array): (a weak reference to the
#: array, the vertex count, the value); an entry goes with its array.
_Entry = tuple[weakref.ref[NDArray[np.int64]], int, NDArray[np.generic]]
_BY_ARRAY: dict[tuple[str, int], _Entry] = {}
_LOCK = threading.Lock()


def _cached(
    what: str, head: Head, compute: Callable[[NDArray[np.int64], int], NDArray[np.generic]]
) -> NDArray[np.generic]:
    tri = head.triangles
    # A Head's triangles can never change (frozen): known by the array itself, without
    # hashing their 1.3 MB again (a fit asks 26 times: 40 ms of digests)
    fixed = _is_frozen(tri)
    if fixed:
        with _LOCK:
            seen = _BY_ARRAY.get((what, id(tri)))
        if seen is not None and seen[0]() is tri and seen[1] == head.n_vertices:
            return seen[2]
    t = np.ascontiguousarray(tri, dtype=np.int64)
    key = (what, hashlib.blake2b(t.data, digest_size=16).digest(), head.n_vertices)
    with _LOCK:
        hit = _CACHE.get(key)
    if hit is None:
        hit = compute(t, head.n_vertices)
        hit.setflags(write=False)
        with _LOCK:
            if len(_CACHE) >= 8:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = hit
    if fixed:
        ident = (what, id(tri))

        def forget(_: weakref.ref[NDArray[np.int64]]) -> None:
            with _LOCK:
                _BY_ARRAY.pop(ident, None)

        with _LOCK:
            _BY_ARRAY[ident] = (weakref.ref(tri, forget), head.n_vertices, hit)
    return hit


def _labels(t: NDArray[np.int64], n: int) -> NDArray[np.generic]:
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    return np.asarray(labels)


def component(head: Head, vertex: int) -> NDArray[np.bool_]:
    """Vertices of the mesh component (connected by triangles) holding ``vertex``."""
    labels = _cached("labels", head, _labels)
    out: NDArray[np.bool_] = labels == labels[vertex]
    return out


def skin(head: Head) -> NDArray[np.bool_]:
    """Vertices of the mesh component holding the nose tip (the skin; not ears, eyeballs)."""
    return component(head, int(head.landmarks["nose_tip"]))


def open_boundary(head: Head) -> NDArray[np.bool_]:
    """Vertices on an edge with a single triangle (the neck cut, an eye socket's rim)."""
    return _cached("open_boundary", head, boundary_vertices)  # type: ignore[return-value]


#: The ears' landmarks whose mean depth is the ears' plane (:func:`ears_depth`).
EAR_LANDMARKS = ("ear_top_L", "ear_top_R", "ear_bottom_L", "ear_bottom_R")


def ears_depth(v: NDArray[np.float64], landmarks: dict[str, int]) -> float:
    """The depth (z) of the ears' plane: the mean of the ears' tops and bottoms. Behind it lie
    the nape's hair (:func:`facers.fit.hair.scalp_weights`) and the vertices the texture treats
    as the nape (:func:`facers.texture.skin.nape_skin`): the two must agree."""
    return float(np.mean([v[landmarks[k], 2] for k in EAR_LANDMARKS]))
