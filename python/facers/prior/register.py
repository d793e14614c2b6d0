"""The ICT source and its registration to the generic head (steps 1 and 2 of
:mod:`facers.prior.build`, whose docstring says how and what it measures).

:func:`load_ict` reads the source (``ict_skin.npz``); :func:`similarity` is step 1 (Umeyama's
least-squares similarity of the landmark pairs, cm → model units); :func:`register` step 2
(optimal-step non-rigid ICP, Amberg, Romdhani and Vetter 2007, with the ears registered as
wholes); :func:`head_parts`, :func:`ict_outer` and :func:`ict_ears` name the parts of the two
meshes that the registration and the transfer match.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse
from scipy.sparse.csgraph import connected_components
from scipy.sparse.linalg import splu
from scipy.spatial import cKDTree

from ..errors import FacersIOError
from ..head import Head
from ._geometry import (
    boundary_vertices,
    closest_on_triangles,
    edges,
    mirror_map,
    quads_to_triangles,
    vertex_normals,
    visible_vertices,
)

F = NDArray[np.float64]
Idx = NDArray[np.int64]

__all__ = [
    "DEFAULT_SOURCE",
    "ICT_FILE",
    "INNER_LIP",
    "LANDMARK_PAIRS",
    "SCHEDULE",
    "HeadParts",
    "IctModel",
    "Registration",
    "head_parts",
    "ict_ears",
    "ict_outer",
    "load_ict",
    "register",
    "similarity",
]

#: The source data's file name inside its folder.
ICT_FILE = "ict_skin.npz"

#: Where the source lives in a development checkout: the shared data folder beside the
#: repository (``<repo>/../shared/priors/ict-face-model-light``).
DEFAULT_SOURCE = Path(__file__).resolve().parents[4] / "shared" / "priors" / "ict-face-model-light"

#: ICT's Multi-PIE landmark (0-based) → the generic head's landmark at the same place. Sides are
#: the subject's own in both (ICT: points 36–41 are the right eye, at x < 0).
LANDMARK_PAIRS: dict[int, str] = {
    8: "chin",
    30: "nose_tip",
    33: "subnasale",
    36: "eye_outer_R",
    39: "eye_inner_R",
    42: "eye_inner_L",
    45: "eye_outer_L",
    48: "mouth_corner_R",
    54: "mouth_corner_L",
    62: "upper_lip_mid",
    66: "lower_lip_mid",
    17: "brow_outer_R",
    21: "brow_inner_R",
    22: "brow_inner_L",
    26: "brow_outer_L",
}

#: ICT's inner-lip landmarks (Multi-PIE 60–67): where its lips meet, the generic head's slit.
INNER_LIP = tuple(range(60, 68))

#: The registration's schedule: (stiffness α, weight of the landmark and line terms, farthest
#: accepted closest point in model units, iterations). α multiplies the differences of
#: neighbouring vertices' affine transforms (Amberg et al.'s α); the data terms weigh 1 per
#: correspondence.
SCHEDULE: tuple[tuple[float, float, float, int], ...] = (
    (50.0, 10.0, 0.15, 3),
    (20.0, 5.0, 0.10, 3),
    (10.0, 3.0, 0.07, 3),
    (5.0, 2.0, 0.05, 3),
    (3.0, 2.0, 0.04, 3),
    (2.0, 2.0, 0.03, 2),
    (1.5, 2.0, 0.03, 2),
)

#: The two lips' copies of a lip-line vertex lie this close (model units; 0.004 apart).
LIP_PAIR = 0.008

#: ICT's ear stands out of the head's side by more than this (cm; :func:`ict_ears`).
EAR_RELIEF_CM = 0.4


# --------------------------------------------------------------------------------------------
# The source


@dataclass(frozen=True)
class IctModel:
    """The parts of ``ict_skin.npz`` the prior uses (centimetres, SPEC §0's axes).

    Attributes
    ----------
    neutral : (V, 3) float64
    triangles : (2F, 3) int64
        The quads split along their 0–2 diagonal (:func:`quads_to_triangles`).
    identity : (K, V, 3) float32
        Mode i = one standard deviation of PCA mode i (the source's ``identityNNN.obj`` minus
        the neutral).
    landmarks68 : (68,) int64
        Vertex ids of the Multi-PIE landmarks.
    jaw_open : (V, 3) float32
        The ``jawOpen`` expression's offsets (to tell the lower lip from the upper one).
    """

    neutral: F
    triangles: Idx
    identity: NDArray[np.float32]
    landmarks68: Idx
    jaw_open: NDArray[np.float32]


def load_ict(folder: str | Path = DEFAULT_SOURCE) -> IctModel:
    """Read and check the ICT model in ``folder`` (``ict_skin.npz``, its SOURCE layout).

    Raises
    ------
    FacersIOError
        The file is missing, unreadable, or a member is missing or of the wrong shape (the
        message names the file).
    """
    path = Path(folder) / ICT_FILE
    try:
        with np.load(path, allow_pickle=False) as z:
            members = {k: z[k] for k in ("neutral", "quads", "identity", "landmarks68",
                                          "expressions", "expression_names")}  # fmt: skip
    except FileNotFoundError:
        raise FacersIOError(f"{path}: no such file (the ICT Face Model Light source)") from None
    except (OSError, ValueError, KeyError) as exc:
        raise FacersIOError(f"{path}: not a readable ICT model ({exc})") from None
    neutral = members["neutral"]
    n = len(neutral)
    quads = members["quads"]
    identity = members["identity"]
    names = [str(s) for s in members["expression_names"]]
    checks = [
        (neutral.ndim == 2 and neutral.shape[1] == 3, f"neutral {neutral.shape}"),
        (quads.ndim == 2 and quads.shape[1] == 4 and quads.min() >= 0 and quads.max() < n,
         "quads"),
        (identity.ndim == 3 and identity.shape[1:] == (n, 3), f"identity {identity.shape}"),
        (members["landmarks68"].shape == (68,), "landmarks68"),
        ("jawOpen" in names, "expression_names (no jawOpen)"),
    ]  # fmt: skip
    for ok, what in checks:
        if not ok:
            raise FacersIOError(f"{path}: malformed member {what}")
    jaw = members["expressions"][names.index("jawOpen")]
    return IctModel(
        neutral=neutral.astype(np.float64),
        triangles=quads_to_triangles(quads),
        identity=np.ascontiguousarray(identity, np.float32),
        landmarks68=members["landmarks68"].astype(np.int64),
        jaw_open=np.ascontiguousarray(jaw, np.float32),
    )


def similarity(source: F, target: F) -> tuple[float, F, F]:
    """The least-squares similarity ``target ≈ s·R·source + t`` of paired points (Umeyama 1991).

    Parameters
    ----------
    source, target : (n, 3) float64

    Returns
    -------
    s : float
    R : (3, 3) float64, a proper rotation
    t : (3,) float64
    """
    ms, mt = source.mean(0), target.mean(0)
    a, b = source - ms, target - mt
    u, sing, vt = np.linalg.svd(b.T @ a)
    d = np.sign(np.linalg.det(u @ vt))
    fix = np.array([1.0, 1.0, d])
    rot = u @ np.diag(fix) @ vt
    s = float((sing * fix).sum() / (a**2).sum())
    return s, rot, mt - s * rot @ ms


# --------------------------------------------------------------------------------------------
# Parts of the two meshes


def _components(triangles: Idx, n: int) -> Idx:
    t = np.asarray(triangles, np.int64)
    g = sparse.coo_matrix((np.ones(3 * len(t)), (t.ravel(), np.roll(t, 1, axis=1).ravel())),
                          shape=(n, n))  # fmt: skip
    return np.asarray(connected_components(g, directed=False)[1], np.int64)


@dataclass
class HeadParts:
    """The generic head's parts, as the registration and transfer see them (boolean masks)."""

    skin: NDArray[np.bool_]
    ears: dict[str, NDArray[np.bool_]]
    eyeballs: dict[str, NDArray[np.bool_]]
    cap: NDArray[np.bool_]
    visible: NDArray[np.bool_]
    slit: Idx
    slit_edges: Idx


def head_parts(head: Head) -> HeadParts:
    """Split the generic head into its skin (with the mouth pocket), ears, eyeballs, the neck's
    cap, what a camera sees from outside, and the lip slit (the two lips' copies of the lip
    line)."""
    v = head.vertices.astype(np.float64)
    t = head.triangles
    label = _components(t, len(v))
    skin = label == label[head.landmarks["nose_tip"]]
    ears = {s: label == label[head.feature_lines[f"ear_{s}"][0]] for s in "LR"}
    eyeballs: dict[str, NDArray[np.bool_]] = {}
    for s, sign in (("L", 1.0), ("R", -1.0)):
        # The eyeball is the component that is neither skin nor ear nearest the eye's corners.
        others = np.unique(label[~skin & ~ears["L"] & ~ears["R"]])
        centre = 0.5 * (v[head.landmarks[f"eye_inner_{s}"]] + v[head.landmarks[f"eye_outer_{s}"]])
        dist = [np.linalg.norm(v[label == c].mean(0) - centre) for c in others]
        eyeballs[s] = label == others[int(np.argmin(dist))]
        assert sign * v[eyeballs[s], 0].mean() > 0
    # The cap closes the neck's cut: the flat bottom (every vertex at the lowest y).
    cap = v[:, 1] <= v[:, 1].min() + 1e-4
    visible = visible_vertices(v, t) > 0
    lm = head.landmarks
    mouth = v[[lm["mouth_corner_L"], lm["mouth_corner_R"]]]
    half_width = 0.5 * float(mouth[0, 0] - mouth[1, 0])
    lip_y = float(mouth[:, 1].mean())
    # The lip slit: the upper and lower lips' copies of the lip line, a hair apart (headgen's
    # step 2), told apart by the jaw weight (1 on the lower lip, 0 on the upper one).
    box = skin & (np.abs(v[:, 0]) <= half_width + 0.01) & (np.abs(v[:, 1] - lip_y) < 0.05)
    box &= v[:, 2] > v[lm["subnasale"], 2] - 0.1
    lower = np.flatnonzero(box & (head.jaw.weights >= 0.5))
    upper = np.flatnonzero(box & (head.jaw.weights < 0.5))
    dist, near = cKDTree(v[upper]).query(v[lower])
    paired = dist < LIP_PAIR
    slit_ids = np.unique(np.concatenate([lower[paired], upper[near[paired]]]))
    slit_mask = np.zeros(len(v), bool)
    slit_mask[slit_ids] = True
    e = edges(t)
    slit_edges = e[slit_mask[e[:, 0]] & slit_mask[e[:, 1]]]
    return HeadParts(skin, ears, eyeballs, cap, visible, slit_ids, slit_edges)


#: An ICT vertex seen from at least this many of the 64 directions of
#: :func:`facers.prior._geometry.visible_vertices` is on its outer surface (not inside a
#: nostril, behind the lips or in the ear's folds).
OUTER_VIEWS = 4


def ict_outer(aligned: F, triangles: Idx) -> NDArray[np.bool_]:
    """(V,) bool: ICT's outer surface (:data:`OUTER_VIEWS`), the part the registration and the
    transfer match: its nostrils' insides have nothing like them on the generic head."""
    out: NDArray[np.bool_] = visible_vertices(aligned, triangles) >= OUTER_VIEWS
    return out


def ict_ears(neutral: F, triangles: Idx) -> dict[str, Idx]:
    """ICT's ears (vertex ids, ``"L"`` at +x): the vertices in the ear's box (y −3.5 … 7.5,
    z −4 … 4, |x| > 5 cm) that stand out by more than :data:`EAR_RELIEF_CM` of a quadratic fit
    of the head's side around it (|x| as a function of y and z), grown by two rings of
    neighbours so that the ear's root belongs to it."""
    x, y, z = np.abs(neutral[:, 0]), neutral[:, 1], neutral[:, 2]
    box = (y > -3.5) & (y < 7.5) & (z > -4.0) & (z < 4.0) & (x > 5.0)
    ring = (y > -6.0) & (y < 10.0) & (z > -6.5) & (z < 6.5) & (x > 5.0) & ~box
    basis = np.stack([np.ones_like(y), y, z, y * y, y * z, z * z], axis=1)
    coef = np.linalg.lstsq(basis[ring], x[ring], rcond=None)[0]
    ear = box & (x > basis @ coef + EAR_RELIEF_CM)
    e = edges(triangles)
    for _ in range(2):
        grown = ear.copy()
        grown[e[ear[e[:, 0]], 1]] = True
        grown[e[ear[e[:, 1]], 0]] = True
        ear = grown & box
    return {"L": np.flatnonzero(ear & (neutral[:, 0] > 0)),
            "R": np.flatnonzero(ear & (neutral[:, 0] < 0))}  # fmt: skip


# --------------------------------------------------------------------------------------------
# Registration


@dataclass
class Registration:
    """The registered ICT neutral and what the transfer needs to know about it.

    Attributes
    ----------
    vertices : (V, 3) float64
        ICT's neutral deformed onto the generic head (model units).
    aligned : (V, 3) float64
        ICT's neutral after the similarity only.
    scale, rotation, translation : float, (3, 3), (3,)
        The similarity cm → model units (``aligned = s·R·neutral + t``).
    ears : dict of str → (n,) int64
        ICT's ear vertices per side.
    residuals : dict
        Distances at the end (model units): ICT → head and head → ICT (mean, median, 95th
        percentile, max over the accepted correspondences), the landmarks'.
    """

    vertices: F
    aligned: F
    scale: float
    rotation: F
    translation: F
    ears: dict[str, Idx]
    residuals: dict[str, Any] = field(default_factory=dict)


def _segment_closest(points: F, segments: F) -> F:
    """The closest point to each of ``points`` (m, 3) on a set of segments (k, 2, 3)."""
    a, b = segments[:, 0], segments[:, 1]
    ab = b - a
    out = np.empty_like(points)
    for s in range(0, len(points), 512):
        p = points[s : s + 512]
        t = np.clip(np.einsum("mkd,kd->mk", p[:, None] - a[None], ab)
                    / np.maximum((ab * ab).sum(-1), 1e-18)[None], 0.0, 1.0)  # fmt: skip
        q = a[None] + t[..., None] * ab[None]
        best = ((q - p[:, None]) ** 2).sum(-1).argmin(axis=1)
        out[s : s + 512] = q[np.arange(len(p)), best]
    return out


def _loop_segments(v: F, ids: Idx) -> F:
    ids = np.asarray(ids, np.int64)
    return np.stack([v[ids], v[np.roll(ids, -1)]], axis=1)


def _affine_icp(source: F, target_v: F, target_t: Idx, iterations: int = 30) -> F:
    """Affine ICP: the (3, 4) map ``[A | b]`` that takes ``source`` (n, 3) onto the surface
    (target_v, target_t), started from the translation of their centroids; the symmetric
    closest points (source → surface and surface vertices → nearest mapped source point) keep
    it from shrinking the source into part of the target."""
    tree = cKDTree(target_v[target_t].mean(axis=1))
    used = np.unique(target_t)
    tgt = target_v[used]
    a = np.eye(3)
    b = tgt.mean(0) - source.mean(0)
    hom = np.hstack([source, np.ones((len(source), 1))])
    for _ in range(iterations):
        mapped = source @ a.T + b
        _, _, cp, _ = closest_on_triangles(mapped, target_v, target_t, k=12, tree=tree)
        _, near = cKDTree(mapped).query(tgt)
        lhs = np.vstack([hom, hom[near]])
        rhs = np.vstack([cp, tgt])
        sol = np.linalg.lstsq(lhs, rhs, rcond=None)[0]  # (4, 3)
        a, b = sol[:3].T, sol[3]
    return np.hstack([a, b[:, None]])


class _AffineRows:
    """Rows of Amberg's system: each a barycentric combination of up to 3 vertices' affine
    transforms applied to their source positions, ``Σ_j b_j·[x_j, 1]·X_j``."""

    def __init__(self, source: F) -> None:
        self.hom = np.hstack([source, np.ones((len(source), 1))])
        self.n = len(source)
        self.parts: list[tuple[Idx, F, F, F]] = []

    def add(self, ids: Idx, bary: F | None, target: F, weight: F | float) -> None:
        ids = np.asarray(ids, np.int64).reshape(len(target), -1)
        b = np.ones(ids.shape) if bary is None else np.asarray(bary, np.float64)
        w = np.broadcast_to(np.asarray(weight, np.float64), (len(target),)).copy()
        self.parts.append((ids, b, np.asarray(target, np.float64), w))

    def system(self) -> tuple[sparse.csr_matrix, F, F]:
        rows, cols, vals, tgts, ws = [], [], [], [], []
        offset = 0
        for ids, b, target, w in self.parts:
            m, k = ids.shape
            r = np.repeat(np.arange(offset, offset + m), k * 4)
            c = (ids[:, :, None] * 4 + np.arange(4)).reshape(-1)
            x = (self.hom[ids] * b[:, :, None]).reshape(-1)
            rows.append(r)
            cols.append(c)
            vals.append(x)
            tgts.append(target)
            ws.append(w)
            offset += m
        a = sparse.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(offset, 4 * self.n),
        )
        return a, np.vstack(tgts), np.concatenate(ws)


def register(
    ict: IctModel, head: Head, parts: HeadParts | None = None, *, verbose: bool = False
) -> Registration:
    """Register ICT's neutral to the generic head (module docstring, steps 1–2)."""
    parts = head_parts(head) if parts is None else parts
    v = head.vertices.astype(np.float64)
    t = head.triangles
    lm = head.landmarks
    # 1. similarity from the named landmarks
    src_lm = ict.landmarks68[list(LANDMARK_PAIRS)]
    tgt_lm = v[[lm[name] for name in LANDMARK_PAIRS.values()]]
    s, rot, trans = similarity(ict.neutral[src_lm], tgt_lm)
    aligned = s * ict.neutral @ rot.T + trans
    st = ict.triangles
    n = len(aligned)
    mirror = mirror_map(aligned, 1e-3)
    if (mirror < 0).any():
        raise FacersIOError("the ICT neutral is not mirror-symmetric to 1e-3 model units")
    open_ict = boundary_vertices(st, n)
    outer = ict_outer(aligned, st)
    outer_t = np.flatnonzero(outer[st].all(axis=1))
    ears = ict_ears(ict.neutral, st)
    ear_any = np.zeros(n, bool)
    for side in "LR":
        ear_any[ears[side]] = True
    # The eye openings: ICT's open boundary near the eyes (not the mouth's, not the neck's).
    eyes_y = aligned[ict.landmarks68[[36, 45]], 1].mean()
    eye_loop = np.flatnonzero(open_ict & (np.abs(aligned[:, 1] - eyes_y) < 0.15)
                              & (aligned[:, 2] > 0.2))  # fmt: skip
    # The generic head's outer skin and ears, the targets.
    target = (parts.skin | parts.ears["L"] | parts.ears["R"]) & parts.visible & ~parts.cap
    tt = t[target[t].all(axis=1)]
    t_normals = np.cross(v[tt[:, 1]] - v[tt[:, 0]], v[tt[:, 2]] - v[tt[:, 0]])
    t_normals /= np.linalg.norm(t_normals, axis=1, keepdims=True)
    t_tree = cKDTree(v[tt].mean(axis=1))
    skin_targets = np.flatnonzero(target & parts.skin)
    v_normals = vertex_normals(v, t)
    eye_segments = np.concatenate(
        [_loop_segments(v, head.feature_lines[f"eye_{s_}"]) for s_ in "LR"]
    )
    slit_segments = np.stack([v[parts.slit_edges[:, 0]], v[parts.slit_edges[:, 1]]], axis=1)
    # 2a. each ICT ear onto the generic ear, as a whole (the right one mirrors the left)
    ear_tt = tt[parts.ears["L"][tt].all(axis=1)]
    ear_map = _affine_icp(aligned[ears["L"]], v, ear_tt)
    ear_targets = np.zeros((n, 3))
    ear_targets[ears["L"]] = aligned[ears["L"]] @ ear_map[:, :3].T + ear_map[:, 3]
    flip = np.array([-1.0, 1.0, 1.0])
    ear_targets[ears["R"]] = ear_targets[mirror[ears["R"]]] * flip
    # Data from ICT: visible vertices off its openings, above the generic neck's cut, not ears.
    data_ict = np.flatnonzero(outer & ~open_ict & ~ear_any
                              & (aligned[:, 1] > v[:, 1].min() + 0.02))  # fmt: skip
    # 2b. Amberg's optimal-step NICP
    e = edges(st)
    inc = sparse.coo_matrix(
        (np.r_[np.ones(len(e)), -np.ones(len(e))], (np.r_[np.arange(len(e)), np.arange(len(e))],
                                                      np.r_[e[:, 0], e[:, 1]])),
        shape=(len(e), n),
    )  # fmt: skip
    stiff = sparse.kron(inc, sparse.identity(4)).tocsr()
    stiff = (stiff.T @ stiff).tocsr()
    x = np.zeros((4 * n, 3))
    x[0::4, 0] = x[1::4, 1] = x[2::4, 2] = 1.0
    hom = np.hstack([aligned, np.ones((n, 1))])
    # The mirror of a vertex's transform: x ↦ F·A·F x + F·b with F = diag(−1, 1, 1).
    fh = np.diag([-1.0, 1.0, 1.0, 1.0])

    def deformed(xx: F) -> F:
        out: F = np.einsum("nk,nkd->nd", hom, xx.reshape(n, 4, 3))
        return out

    t0 = time.perf_counter()
    for alpha, beta, reach, iterations in SCHEDULE:
        for it in range(iterations):
            cur = deformed(x)
            cur_normals = vertex_normals(cur, st)
            rows = _AffineRows(aligned)
            tri, _, cp, d = closest_on_triangles(cur[data_ict], v, tt, k=12, tree=t_tree)
            ok = (d < reach) & ((cur_normals[data_ict] * t_normals[tri]).sum(1) > 0.5)
            rows.add(data_ict[ok], None, cp[ok], 1.0)
            s_tree = cKDTree(cur[st[outer_t]].mean(axis=1))
            tri2, bary2, _, d2 = closest_on_triangles(v[skin_targets], cur, st[outer_t], k=12,
                                                      tree=s_tree)  # fmt: skip
            tri2 = outer_t[tri2]
            fn = np.cross(cur[st[tri2, 1]] - cur[st[tri2, 0]], cur[st[tri2, 2]] - cur[st[tri2, 0]])
            fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-18)
            ok2 = ((d2 < reach) & ((fn * v_normals[skin_targets]).sum(1) > 0.5)
                   & ~open_ict[st[tri2]].any(axis=1) & ~ear_any[st[tri2]].any(axis=1))  # fmt: skip
            rows.add(st[tri2[ok2]], bary2[ok2], v[skin_targets[ok2]], 1.0)
            rows.add(eye_loop, None, _segment_closest(cur[eye_loop], eye_segments), beta)
            lips = ict.landmarks68[list(INNER_LIP)]
            rows.add(lips, None, _segment_closest(cur[lips], slit_segments), beta)
            rows.add(src_lm, None, tgt_lm, 3.0 * beta)
            all_ears = np.concatenate([ears["L"], ears["R"]])
            rows.add(all_ears, None, ear_targets[all_ears], 1.0)
            a, b, w = rows.system()
            aw = a.T @ sparse.diags(w * w)
            lhs = (aw @ a + alpha * alpha * stiff).tocsc()
            x = splu(lhs).solve(aw @ b)
            # mirror symmetry: average each transform with its mirror vertex's
            xr = x.reshape(n, 4, 3)
            x = (0.5 * (xr + fh @ xr[mirror] @ fh[:3, :3])).reshape(4 * n, 3)
            if verbose:
                print(f"  α {alpha:5.1f} step {it}: ICT→head {ok.sum()} at {d[ok].mean():.4f}, "
                      f"head→ICT {ok2.sum()} at {d2[ok2].mean():.4f} "
                      f"({time.perf_counter() - t0:.0f} s)", flush=True)  # fmt: skip
    out = deformed(x)
    reg = Registration(out, aligned, s, rot, trans, ears)
    reg.residuals = _residuals(reg, ict, head, parts, data_ict, tt, t_tree, skin_targets, tgt_lm,
                               src_lm)  # fmt: skip
    return reg


def _stats(d: F) -> dict[str, float]:
    return {"mean": float(d.mean()), "median": float(np.median(d)),
            "p95": float(np.percentile(d, 95)), "max": float(d.max()), "count": len(d)}  # fmt: skip


def _residuals(
    reg: Registration, ict: IctModel, head: Head, parts: HeadParts, data_ict: Idx, tt: Idx,
    t_tree: cKDTree, skin_targets: Idx, tgt_lm: F, src_lm: Idx,
) -> dict[str, Any]:  # fmt: skip
    v = head.vertices.astype(np.float64)
    _, _, _, d = closest_on_triangles(reg.vertices[data_ict], v, tt, k=12, tree=t_tree)
    _, _, _, d2 = closest_on_triangles(v[skin_targets], reg.vertices, ict.triangles, k=12)
    height = float(np.ptp(v[:, 1]))
    return {
        "head_height": height,
        "ict_to_head": _stats(d),
        "head_to_ict": _stats(d2),
        "landmarks": _stats(np.linalg.norm(reg.vertices[src_lm] - tgt_lm, axis=1)),
        "landmarks_similarity_only": _stats(np.linalg.norm(reg.aligned[src_lm] - tgt_lm, axis=1)),
    }
