"""Build the packaged shape prior from the ICT Face Model Light (``python -m facers.prior build``).

The prior is the ICT Face Model Light's 100 identity modes (USC ICT, MIT licence; ``LICENSE`` in
``facers/data/``), moved onto the generic head's own vertices, so that ``generic + Σ wᵢ·Bᵢ`` with
``wᵢ ~ N(0, 1)`` is a plausible person on facers' mesh, with its feature lines, landmarks, muscles
and jaw. The source is read from the folder that holds ``ict_skin.npz`` (by default the shared
data folder beside the repository); only the derived arrays ship (:mod:`facers.prior.asset`).

How it is made
--------------
1. **Similarity (cm → model units).** ICT's 68 Multi-PIE landmarks include 15 that the generic
   head names (:data:`LANDMARK_PAIRS`: eye and mouth corners, lip midpoints, nose tip,
   subnasale, chin, brow ends). Their least-squares similarity (Umeyama 1991; rotation, one
   scale, translation) takes ICT's neutral into the model frame. Both frames are SPEC §0's
   (+y up, +z out of the face, +x the subject's left): the rotation is a proper one close to the
   identity (a pitch of a few degrees: the two heads hold their chins differently).
2. **Non-rigid registration** (:func:`register`): optimal-step non-rigid ICP (Amberg, Romdhani
   and Vetter, CVPR 2007): one affine transform per ICT vertex, a stiffness term on the
   differences of neighbours' transforms, and a stiffness schedule from stiff to supple
   (:data:`SCHEDULE`), each step a sparse linear least-squares solve. Its data terms:

   - each visible ICT vertex to its closest point on the generic head's outer skin (rejected
     beyond a distance that shrinks with the stiffness, or where the normals disagree by more
     than 60°), and each vertex of that skin to its closest point on ICT (both ways, so that
     neither surface keeps parts the other does not cover);
   - the 15 landmark pairs; ICT's eye openings (its skin is open at the eyes) to the generic
     head's lid margins (``eye_L``, ``eye_R``); ICT's inner-lip landmarks (60–67) to the
     generic head's lip slit;
   - the ears: ICT's ear (found as what stands out of a quadratic fit of the head's side,
     :func:`ict_ears`) registered to the generic head's ear as a whole, by an affine ICP, and
     its vertices held there: the generic ear is a separate, simpler shape, to which a
     vertex-wise fit would fold ICT's.

   The registration is made mirror-symmetric (each transform averaged with its mirror's).
   Where ICT lies beyond the generic head (its neck continues into the shoulders below the
   generic neck cut, ``facers.headgen.NECK_CUT_Y``) it just follows the stiffness.
3. **Transfer** (:func:`transfer`): each skin vertex of the generic head takes the mode
   offsets of its closest point on the registered ICT's outer skin (not its ears, not the
   insides of its nostrils and lips: :func:`ict_outer`), interpolated barycentrically on ICT's
   quads split into triangles, scaled and rotated by step 1's similarity. Near the lips, a
   vertex of the lower lip (jaw weight ≥ ½) looks only at ICT's lower lip and chin (those that
   ICT's ``jawOpen`` moves by more than 2 cm) and an upper-lip vertex only at the rest. A
   vertex is *known* where that closest point is within :data:`REACH` (three times closer if it
   lies on one of ICT's openings) and faces the same way, the vertex is seen from outside, not
   on the neck's cap and more than :data:`EAR_ROOT` from an ear, in a known region of at least
   :data:`KNOWN_ISLAND` vertices; a known vertex's row is averaged with its known neighbours'
   (closest points jump a little where the surfaces differ most). The rest — the mouth pocket,
   the sockets behind the eyeballs, the skin under and around the ears, the spots where the
   registration is farther off (the sides of the nose, the forehead) — takes the **harmonic
   extension** of the known offsets (smooth inside, continuous at its edge: a blend of doubtful
   closest points folded the skin). At the lip slit the two lips' copies share their mean
   offset, blending out over :data:`LIP_SEAL`, so no identity opens or crosses the lips. The
   eyeballs move with their lid margins (the mean offset of the ``eye_L`` / ``eye_R`` vertices:
   a translation, so they stay spheres), the neck's cap by the affine map that best fits its
   rim's offsets, and each ear by the affine map that best fits the offsets of ICT's ear (so
   it keeps its shape and its place against the head). Finally the offsets fade out
   (:data:`FADE_FROM_Y`) towards the neck's cut, where ICT's neck becomes its shoulders.
4. **The mean mode**: ICT's neutral (its mean person) after step 1's similarity minus the
   registered ICT (which lies on the generic head), at the same ICT vertices, moved onto the
   head by step 3's map like a mode (member ``mean_mode``, float16: 3.7e-5 model units at most
   from the float32 offset; :class:`facers.prior.ShapePrior`'s ``mean="ict"``).

Measured (the asset's header, ``"registration"`` and ``"transfer"``; model units, the head is
2.09 high): after the similarity alone the 15 landmarks are 0.057 apart (mean; 2.7 % of the
head height); registered, 0.0049 (0.24 %; at most 0.012, the brows' ends). The head's skin lies
0.0041 from the registered ICT on average (0.20 %; median 0.0012, 95 % within 0.0086) and ICT's
visible skin 0.0093 from the head (median 0.0019; ICT reaches where the head does not). 16 755
of the skin's 19 627 vertices are known, 2 872 extended.

Everything here is deterministic (fixed iteration counts, no randomness): ``tests/test_prior.py``
checks that the packaged asset is what this module makes from the shared data.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from ..errors import FacersIOError
from ..head import Head, load_generic
from . import asset as asset_mod
from ._geometry import (
    boundary_vertices,
    closest_on_triangles,
    mirror_map,
    uniform_laplacian,
    vertex_normals,
)
from .register import (
    DEFAULT_SOURCE,
    ICT_FILE,
    LANDMARK_PAIRS,
    HeadParts,
    IctModel,
    Registration,
    _stats,
    head_parts,
    ict_outer,
    load_ict,
    register,
    similarity,
)

F = NDArray[np.float64]
Idx = NDArray[np.int64]

__all__ = [
    "DEFAULT_SOURCE",
    "ICT_FILE",
    "LANDMARK_PAIRS",
    "IctModel",
    "Registration",
    "build",
    "load_ict",
    "main",
    "register",
    "similarity",
    "transfer",
]

#: A generic-head vertex farther than this (model units) from the registered ICT (three times
#: closer where its closest point lies on one of ICT's openings) takes no offset of its own from
#: ICT: its offsets are the harmonic extension of its covered neighbours'.
REACH = 0.01

#: The skin this close to a generic ear (model units) takes the extension of its neighbours'
#: offsets, not ICT's there (ICT's ear and its root are left out of the skin's matches).
EAR_ROOT = 0.12

#: The offsets fade out (smoothstep) from this height (model units, a little below the chin at
#: −0.51) to zero at the neck's cut (−0.98, :data:`facers.headgen.NECK_CUT_Y`): there ICT's
#: neck turns into its shoulders, whose variation (up to 2.6 cm at 3 σ at the generic's cut)
#: is not the neck's, and the photos show clothing.
FADE_FROM_Y = -0.62

#: How many times the known rows are averaged with their known neighbours'.
SMOOTH_RINGS = 1

#: Islands of known vertices (that take ICT's offsets) smaller than this become unknown.
KNOWN_ISLAND = 50

#: ICT's lower lip and chin: vertices that ICT's ``jawOpen`` moves by more than this (cm; its
#: lower lip moves 4.0, its upper lip 0.25).
JAW_OPEN_CM = 2.0

#: The lips' neighbourhood where the lower/upper rule of the transfer applies (model units
#: from the generic head's lip slit).
LIP_REACH = 0.06

#: Within this distance of the lip slit (model units) the lips' rows blend into their common
#: mean (fully at the slit), so the lips stay closed whatever the identity.
LIP_SEAL = 0.03


# --------------------------------------------------------------------------------------------
# Transfer


@dataclass
class TransferMap:
    """How the generic head's vertices take ICT's mode offsets (module docstring, step 3), in
    the stages of :func:`facers.prior.asset.apply_map`: ``rows`` (ICT vertices → head vertices),
    then the blocks (head vertices → head vertices: the harmonic extension adds to the rows'
    values, the eyeballs and the neck's cap follow their sources), then the ICT-level parts
    (the ears' affine maps).

    Attributes
    ----------
    rows : (N, V) scipy.sparse.csr_matrix
        Each skin vertex's own closest point on ICT (barycentric weights), times its
        reliability.
    blocks : list of (name, mode, targets (n,) int64, sources (m,) int64, matrix (n, m))
        ``mode`` ``"add"``: ``B[targets] += matrix @ B[sources]``; ``"set"``: ``=``.
    parts : list of (name, ids (n,) int64, ict (m,) int64, operator (4, m) float64)
        ``B[ids] = [x, y, z, 1] @ (operator @ M[ict])``.
    reliability : (N,) float64
        1 where a skin vertex takes its own closest point's offsets, 0 where it takes the
        harmonic extension of its neighbours'.
    fade : (N,) float64
        The factor the offsets are finally multiplied by (:data:`FADE_FROM_Y`).
    report : dict
    """

    rows: sparse.csr_matrix
    blocks: list[tuple[str, str, Idx, Idx, F]]
    parts: list[tuple[str, Idx, Idx, F]]
    reliability: F
    fade: F
    report: dict[str, Any]

    def apply(self, modes: NDArray[Any], vertices: F) -> NDArray[np.float32]:
        """(N, 3, K) float32 offsets on the head's vertices of ``modes`` (V, 3, K) given at
        ICT's vertices (model units); ``vertices`` (N, 3) are the head's (for the parts)."""
        blocks = [(mode, tg, sc, mat) for _, mode, tg, sc, mat in self.blocks]
        parts = [(ids, ict, op) for _, ids, ict, op in self.parts]
        return asset_mod.apply_map(self.rows, blocks, parts, self.fade, modes, vertices)


def _lower_lip(ict: IctModel) -> NDArray[np.bool_]:
    """ICT's lower lip and chin: the vertices ``jawOpen`` moves more than :data:`JAW_OPEN_CM`."""
    out: NDArray[np.bool_] = np.linalg.norm(ict.jaw_open, axis=1) > JAW_OPEN_CM
    return out


def _harmonic_blocks(
    lap: sparse.csr_matrix, unknown: NDArray[np.bool_], known: NDArray[np.bool_]
) -> list[tuple[Idx, Idx, F]]:
    """The harmonic extension (L u = 0 on the unknowns, the known values fixed) as one dense
    block per connected part of the unknowns: (unknown ids, the known ids next to them, the
    (n, m) weights; rows sum to 1)."""
    u_ids = np.flatnonzero(unknown)
    adj = lap[u_ids][:, u_ids]
    _, label = connected_components(adj, directed=False)
    out = []
    for c in range(int(label.max()) + 1 if len(u_ids) else 0):
        ids = u_ids[label == c]
        sub = lap[ids]
        border = np.unique(sub.nonzero()[1])
        border = border[known[border]]
        luu = sub[:, ids].toarray()
        lub = sub[:, border].toarray()
        out.append((ids, border, -np.linalg.solve(luu, lub)))
    return out


def transfer(
    ict: IctModel, reg: Registration, head: Head, parts: HeadParts | None = None
) -> TransferMap:
    """The map from ICT's mode offsets to the generic head's vertices (module docstring, 3)."""
    parts = head_parts(head) if parts is None else parts
    v = head.vertices.astype(np.float64)
    t = head.triangles
    n = len(v)
    skin, own, reliability, dist = _own_rows(ict, reg, head, parts)
    # An isolated known vertex among unknown ones is noise the extension would turn into a
    # spike: islands of fewer than KNOWN_ISLAND known vertices become unknown.
    lap = uniform_laplacian(t[parts.skin[t].all(axis=1)], n)
    adj = (lap != 0).astype(np.int64)
    known = parts.skin & (reliability >= 1.0)
    sub = adj[known][:, known]
    _, label = connected_components(sub, directed=False)
    sizes = np.bincount(label)
    kid = np.flatnonzero(known)
    known[kid[sizes[label] < KNOWN_ISLAND]] = False
    reliability = known.astype(np.float64)
    # Closest points on a surface registered to another one jump a little from vertex to
    # vertex where the two differ most (the nose's sides): each known row is averaged with its
    # known neighbours' (SMOOTH_RINGS times), which blurs the offsets by about an edge.
    kd = sparse.diags(reliability)
    hop = kd @ (adj + sparse.identity(n, format="csr")) @ kd
    deg = np.asarray(hop.sum(axis=1)).ravel()
    hop = sparse.diags(np.divide(1.0, deg, out=np.zeros(n), where=deg > 0)) @ hop
    for _ in range(SMOOTH_RINGS):
        own = (hop @ own + sparse.diags(1.0 - reliability) @ own).tocsr()
    own = _seal_lips(head, parts, skin, own)
    reliability[parts.slit] = 1.0
    kd = sparse.diags(reliability)
    rows = (kd @ own).tocsr()
    rows.eliminate_zeros()
    # The harmonic extension of the known (reliability 1) vertices' offsets into the rest.
    unknown = parts.skin & (reliability < 1.0)
    blocks: list[tuple[str, str, Idx, Idx, F]] = []
    for ids, border, h in _harmonic_blocks(lap, unknown, parts.skin & ~unknown):
        blocks.append(("extension", "add", ids, border, (1.0 - reliability[ids])[:, None] * h))
    followers, part_list = _followers(head, parts, reg)
    blocks += followers
    set_rows = np.zeros(n, bool)
    for _, mode, ids, _, _ in blocks:
        if mode == "set":
            set_rows[ids] = True
    for _, ids, _, _ in part_list:
        set_rows[ids] = True
    rows = (sparse.diags((~set_rows).astype(np.float64)) @ rows).tocsr()
    rows.eliminate_zeros()
    report = {
        "skin_vertices": len(skin),
        "own": int((reliability[skin] >= 1.0).sum()),
        "extended": int((reliability[skin] <= 0).sum()),
        "distance": _stats(dist),
        "distance_own": _stats(dist[reliability[skin] >= 1.0]),
    }
    y = v[:, 1]
    tt = np.clip((y - y.min()) / (FADE_FROM_Y - y.min()), 0.0, 1.0)
    fade = tt * tt * (3.0 - 2.0 * tt)
    return TransferMap(rows, blocks, part_list, reliability, fade, report)


def _own_rows(
    ict: IctModel, reg: Registration, head: Head, parts: HeadParts
) -> tuple[Idx, sparse.csr_matrix, F, F]:
    """Each skin vertex's own closest point on ICT's outer skin (:func:`transfer`): the skin's
    vertex ids, the (N, V) barycentric rows, the reliability (1: near and facing the same
    way; mirror-symmetric) and the distances."""
    v = head.vertices.astype(np.float64)
    t = head.triangles
    n = len(v)
    st = ict.triangles
    nv = len(reg.vertices)
    cur = reg.vertices
    open_ict = boundary_vertices(st, nv)
    lower = _lower_lip(ict)
    lower_t = lower[st].sum(axis=1) >= 2
    ear_ict = np.zeros(nv, bool)
    for side in "LR":
        ear_ict[reg.ears[side]] = True
    # The skin matches ICT's outer skin, not its ears (the generic ears are parts of their own).
    outer_t = ict_outer(reg.aligned, st)[st].all(axis=1) & ~ear_ict[st].any(axis=1)
    skin = np.flatnonzero(parts.skin)
    # Closest points, with the lips kept apart near the slit.
    near_lips = cKDTree(v[parts.slit]).query(v[skin])[0] < LIP_REACH
    jaw_side = head.jaw.weights[skin] >= 0.5
    tri = np.empty(len(skin), np.int64)
    bary = np.empty((len(skin), 3))
    dist = np.empty(len(skin))
    for sel, tris in ((~near_lips, np.flatnonzero(outer_t)),
                      (near_lips & jaw_side, np.flatnonzero(lower_t & outer_t)),
                      (near_lips & ~jaw_side, np.flatnonzero(~lower_t & outer_t))):  # fmt: skip
        if sel.any():
            tr, b, _, d = closest_on_triangles(v[skin[sel]], cur, st[tris], k=16)
            tri[sel], bary[sel], dist[sel] = tris[tr], b, d
    corners = st[tri]
    # The closest point on an opening's edge (its nonzero corners all on the boundary) means
    # the vertex lies beyond ICT there (a socket, the mouth pocket): it fades three times faster.
    on_edge = np.where(bary > 1e-9, open_ict[corners], True).all(axis=1)
    fn = np.cross(cur[corners[:, 1]] - cur[corners[:, 0]], cur[corners[:, 2]] - cur[corners[:, 0]])
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-18)
    cos = (fn * vertex_normals(v, t)[skin]).sum(axis=1)
    d_eff = dist * np.where(on_edge, 3.0, 1.0)
    # A vertex takes its closest point's offsets only where that is near and faces the same
    # way: blending a doubtful closest point in part would carry its noise (the skin by the
    # ears' roots folded when it did); the extension meets the known values continuously.
    r = ((d_eff <= REACH) & (cos >= 0.5)).astype(np.float64)
    # What no camera sees (the mouth pocket, the sockets behind the eyeballs, the skin under
    # the ears), the skin by the ears' roots (where ICT's ear, left out, leaves a hole) and the
    # neck's cap follow their neighbours: a harmonic extension is smooth where closest points
    # on ICT would jump between unrelated parts.
    ears_xyz = v[parts.ears["L"] | parts.ears["R"]]
    by_ear = cKDTree(ears_xyz).query(v[skin])[0] < EAR_ROOT
    r[parts.cap[skin] | ~parts.visible[skin] | by_ear] = 0.0
    reliability = np.zeros(n)
    reliability[skin] = r
    own = sparse.coo_matrix((bary.ravel(), (np.repeat(skin, 3), corners.ravel())),
                            shape=(n, nv)).tocsr()  # fmt: skip
    # Mirror-symmetric: each row averaged with its mirror vertex's, mirrored, and known only
    # where both are (the head's triangulation is mirror-symmetric, so the extension below is
    # too).
    fmir = mirror_map(v, 1e-5)
    imir = mirror_map(cur, 1e-3)
    if (fmir < 0).any() or (imir < 0).any():
        raise FacersIOError("the generic head or the registration is not mirror-symmetric")
    perm_ict = sparse.coo_matrix((np.ones(nv), (imir, np.arange(nv))), shape=(nv, nv)).tocsr()
    own = (0.5 * (own + own[fmir] @ perm_ict)).tocsr()
    return skin, own, np.minimum(reliability, reliability[fmir]), dist


def _seal_lips(
    head: Head, parts: HeadParts, skin: Idx, own: sparse.csr_matrix
) -> sparse.csr_matrix:
    """The rows ``own`` with the lips closed where they meet (:func:`transfer`)."""
    v = head.vertices.astype(np.float64)
    n = len(v)
    # The lips stay closed where they meet (after the averaging, which would open them): each
    # slit vertex takes the mean of its and its other lip's copy, and is known (the extension
    # into the mouth pocket starts there); near the slit the rows blend into that mean (fully
    # at the slit, not at all LIP_SEAL away).
    jaw = head.jaw.weights
    upper_s = parts.slit[jaw[parts.slit] < 0.5]
    lower_s = parts.slit[jaw[parts.slit] >= 0.5]
    d_up, i_up = cKDTree(v[upper_s]).query(v[skin])
    d_lo, i_lo = cKDTree(v[lower_s]).query(v[skin])
    d_slit = np.minimum(d_up, d_lo)
    near = d_slit < LIP_SEAL
    beta = np.clip(1.0 - d_slit[near] / LIP_SEAL, 0.0, 1.0)
    seal = 0.5 * (own[upper_s[i_up[near]]] + own[lower_s[i_lo[near]]])
    ids_near = skin[near]
    keep = np.ones(n)
    keep[ids_near] = 1.0 - beta
    mix = sparse.csr_matrix((beta, (ids_near, np.arange(len(ids_near)))),
                            shape=(n, len(ids_near)))  # fmt: skip
    out: sparse.csr_matrix = (sparse.diags(keep) @ own + mix @ seal).tocsr()
    return out


def _followers(
    head: Head, parts: HeadParts, reg: Registration
) -> tuple[list[tuple[str, str, Idx, Idx, F]], list[tuple[str, Idx, Idx, F]]]:
    """The parts that follow others as wholes (:func:`transfer`): the eyeballs' and the neck
    cap's blocks, the ears' ICT-level parts."""
    v = head.vertices.astype(np.float64)
    t = head.triangles
    n = len(v)
    cur = reg.vertices
    blocks: list[tuple[str, str, Idx, Idx, F]] = []
    # The eyeballs move with their lid margins' mean offset (a translation).
    for side in "LR":
        line = np.asarray(head.feature_lines[f"eye_{side}"], np.int64)
        ids = np.flatnonzero(parts.eyeballs[side])
        blocks.append((f"eyeball_{side}", "set", ids, line,
                       np.full((len(ids), len(line)), 1.0 / len(line))))  # fmt: skip
    # The neck's cap: the affine map that best fits its rim's offsets (a plane stays a plane).
    rim = np.flatnonzero(parts.cap & np.isin(np.arange(n), t[(~parts.cap[t]).any(axis=1)]))
    inner = np.flatnonzero(parts.cap & ~np.isin(np.arange(n), rim))
    phi = np.hstack([v[rim], np.ones((len(rim), 1))])
    local = np.hstack([v[inner], np.ones((len(inner), 1))])
    blocks.append(("neck_cap", "set", inner, rim, local @ np.linalg.pinv(phi)))
    # Each ear: the affine map that best fits the offsets of ICT's ear.
    part_list: list[tuple[str, Idx, Idx, F]] = []
    for side in "LR":
        ict_ids = reg.ears[side].astype(np.int64)
        phi = np.hstack([cur[ict_ids], np.ones((len(ict_ids), 1))])
        part_list.append((f"ear_{side}", np.flatnonzero(parts.ears[side]), ict_ids,
                          np.linalg.pinv(phi)))  # fmt: skip
    return blocks, part_list


# --------------------------------------------------------------------------------------------
# The asset


@dataclass
class Built:
    """What :func:`build` makes: the archive's header and members, and the intermediate
    results (for inspection and the benchmarks; ``modes`` (V, 3, K) float64 at all of ICT's
    vertices, model units)."""

    header: dict[str, Any]
    arrays: dict[str, NDArray[Any]]
    registration: Registration
    transfer: TransferMap
    modes: NDArray[np.float64]


def build(
    source: str | Path = DEFAULT_SOURCE,
    *,
    n_modes: int | None = None,
    encoding: str = "int8",
    verbose: bool = False,
) -> Built:
    """Make the packaged prior from the ICT model in ``source`` (module docstring).

    Parameters
    ----------
    source : path
        The folder holding ``ict_skin.npz``.
    n_modes : int, optional
        Keep the first this many identity modes (default: all 100).
    encoding : {"int8", "float16", "float32"}
        How the modes are stored (:func:`facers.prior.asset.encode_modes`).
    """
    ict = load_ict(source)
    head = load_generic()
    parts = head_parts(head)
    reg = register(ict, head, parts, verbose=verbose)
    tmap = transfer(ict, reg, head, parts)
    k = len(ict.identity) if n_modes is None else int(n_modes)
    # ICT's offsets in model units, (V, 3, K): scaled and rotated as the neutral was (step 1).
    modes = reg.scale * np.einsum("kvd,ed->vek", ict.identity[:k].astype(np.float64),
                                  reg.rotation)  # fmt: skip
    used = np.unique(np.concatenate([tmap.rows.indices] + [p[2] for p in tmap.parts]))
    if len(used) >= 65536:
        raise FacersIOError("more than 65535 ICT vertices used: the format's uint16 indices")
    remap = np.full(len(ict.neutral), -1, np.int64)
    remap[used] = np.arange(len(used))
    stored, scale = asset_mod.encode_modes(modes[used], encoding)
    # The mean mode: ICT's mean person (its neutral, similarity-aligned) minus the registered
    # ICT (which lies on the generic head), at the same vertices, moved by the same map.
    mean_mode = (reg.aligned - reg.vertices)[used].astype(np.float16)
    rows = tmap.rows.tocsr()
    rows.sort_indices()
    index_dtype = np.uint16
    arrays: dict[str, NDArray[Any]] = {
        "modes": stored,
        "mode_scale": scale,
        "rows_indptr": rows.indptr.astype(np.int32),
        "rows_indices": remap[rows.indices].astype(index_dtype),
        "rows_weights": rows.data.astype(np.float32),
        "fade": tmap.fade.astype(np.float32),
        "mean_mode": mean_mode,
    }
    for i, (_, _, targets, sources, mat) in enumerate(tmap.blocks):
        arrays[f"block{i}_targets"] = targets.astype(np.int32)
        arrays[f"block{i}_sources"] = sources.astype(np.int32)
        arrays[f"block{i}_matrix"] = mat.astype(np.float16)  # weights in [0, 1]: 5e-4 relative
    for i, (_, ids, ict_ids, op) in enumerate(tmap.parts):
        arrays[f"part{i}_vertices"] = ids.astype(np.int32)
        arrays[f"part{i}_ict"] = remap[ict_ids].astype(index_dtype)
        arrays[f"part{i}_operator"] = op.astype(np.float32)
    tri_digest, vert_digest = asset_mod.head_digests(head.vertices, head.triangles)
    header = {
        "format": asset_mod.ASSET_FORMAT,
        "version": asset_mod.ASSET_VERSION,
        "generator": "facers.prior.build",
        "n_vertices": head.n_vertices,
        "triangles_digest": tri_digest,
        "vertices_digest": vert_digest,
        "n_modes": k,
        "encoding": encoding,
        "parts": [p[0] for p in tmap.parts],
        "blocks": [{"name": b[0], "mode": b[1]} for b in tmap.blocks],
        "attribution": asset_mod.ATTRIBUTION,
        "license_file": asset_mod.LICENSE_FILE,
        "source": asset_mod.SOURCE,
        "similarity": {"scale_per_cm": reg.scale, "rotation": reg.rotation.tolist(),
                       "translation": reg.translation.tolist()},
        "registration": _rounded(reg.residuals),
        "transfer": _rounded(tmap.report),
    }  # fmt: skip
    return Built(header, arrays, reg, tmap, modes)


def _rounded(d: Any) -> Any:
    if isinstance(d, dict):
        return {k: _rounded(x) for k, x in d.items()}
    if isinstance(d, float):
        return float(f"{d:.6g}")
    return d


def write_asset(built: Built, path: str | Path) -> Path:
    """Write :func:`build`'s result to ``path`` (an ``.npz``)."""
    target = Path(path)
    asset_mod.write(target, built.header, built.arrays)
    return target


def main(argv: list[str] | None = None) -> int:
    """``python -m facers.prior build [--source DIR] [-o FILE]``: regenerate the packaged prior
    (by default ``facers/data/ict_prior.npz`` next to the package) from the ICT model."""
    parser = argparse.ArgumentParser(prog="python -m facers.prior", description=main.__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="regenerate the packaged shape prior from the ICT model")
    b.add_argument("--source", default=str(DEFAULT_SOURCE),
                   help=f"the folder holding {ICT_FILE} (default: %(default)s)")  # fmt: skip
    out_default = Path(__file__).resolve().parents[1] / "data" / asset_mod.ASSET_FILE
    b.add_argument("-o", "--output", default=str(out_default), help="default: %(default)s")
    b.add_argument("--modes", type=int, default=None, help="keep the first N modes (default all)")
    b.add_argument("--encoding", choices=("int8", "float16", "float32"), default="int8")
    b.add_argument("-q", "--quiet", action="store_true")
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    built = build(args.source, n_modes=args.modes, encoding=args.encoding, verbose=not args.quiet)
    out = write_asset(built, args.output)
    res = built.header["registration"]
    print(f"wrote {out} ({out.stat().st_size / 1e6:.2f} MB, {built.header['n_modes']} modes, "
          f"{built.header['encoding']}) in {time.perf_counter() - t0:.0f} s; registration "
          f"ICT→head mean {res['ict_to_head']['mean']:.4f}, head→ICT mean "
          f"{res['head_to_ict']['mean']:.4f} model units")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
