"""The generic head's rig: feature lines as shortest paths on the mesh, landmarks, the
muscles' skin vertices and the jaw weights (step 6 of :mod:`facers.headgen`'s docstring).
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np

from .anatomy import EYE_CENTRE, EYE_RADIUS, LID_RADII, MOUTH_Y, F, Idx, _almond_midline
from .mesh import _other_diagonals

#: Feature lines (SPEC §1.2) with the views in which each is a contour (SPEC §1.6) and whether
#: it is closed.
FEATURE_LINES: dict[str, tuple[tuple[str, ...], bool]] = {
    "nose_wing": (("front",), False),
    "mouth": (("front",), True),
    "neck": (("front", "side"), False),
    "side_contour": (("side",), False),
    "front_contour": (("front",), False),
    "eye_L": (("front",), True),
    "eye_R": (("front",), True),
    "brow_L": (("front",), False),
    "brow_R": (("front",), False),
    "ear_L": (("side",), True),
    "ear_R": (("side",), True),
}


class _Graph:
    """Shortest paths over mesh edges (edge length weights) restricted to some triangles."""

    def __init__(self, v: F, t: Idx) -> None:
        from scipy.sparse import coo_matrix

        e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
        e = np.unique(np.sort(e, axis=1), axis=0)
        w = np.linalg.norm(v[e[:, 0]] - v[e[:, 1]], axis=1)
        n = len(v)
        self.m = coo_matrix(
            (
                np.concatenate([w, w]),
                (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])),
            ),
            shape=(n, n),
        ).tocsr()

    def path(self, a: int, b: int) -> list[int]:
        from scipy.sparse.csgraph import dijkstra

        if a == b:
            return [a]
        _, pred = dijkstra(self.m, indices=a, return_predecessors=True)
        out = [b]
        while out[-1] != a:
            nxt = int(pred[out[-1]])
            if nxt < 0:
                raise RuntimeError(f"no path from vertex {a} to {b}")
            out.append(nxt)
        return out[::-1]

    def through(self, stops: list[int], closed: bool) -> list[int]:
        seq = [*stops, stops[0]] if closed else stops
        line = [seq[0]]
        for a, b in itertools.pairwise(seq):
            line += self.path(a, b)[1:]
        return line[:-1] if closed else line


def _nearest(v: F, candidates: Idx, point: Any) -> int:
    d = ((v[candidates] - np.asarray(point, dtype=np.float64)) ** 2).sum(axis=1)
    return int(candidates[int(np.argmin(d))])


def _mirror_line(line: list[int], mirror: Idx) -> list[int]:
    return [int(mirror[i]) for i in line]


#: Where the jaw weight is pinned to 1: the chin's front below y (for 0.08), in front of z,
#: within |x|; and the lower lip (to the chin) within |x|.
JAW_CORE = (-0.36, 0.44, 0.06, 0.06)


#: Smoothing passes over the harmonic jaw weights.
JAW_RELAX = 30
#: Relaxed weights at or above this become 1 (the chin and lower lip move rigidly).
JAW_LIFT = 0.9


def _jaw_weights(v: F, t: Idx, info: dict[str, Any], n: int) -> F:
    """Harmonic weights on the skin and mouth pocket: 1 on the chin, lower lip and lower pocket;
    0 on the upper lip, everything above the mouth, behind the jaw joint and on the lower neck."""
    from scipy.sparse import coo_matrix, diags
    from scipy.sparse.linalg import spsolve

    n_skin = int(info["n_skin_all"])
    ts = t[(t < n_skin).all(axis=1)]
    e = np.concatenate([ts[:, [0, 1]], ts[:, [1, 2]], ts[:, [2, 0]], _other_diagonals(info)])
    e = np.unique(np.sort(e, axis=1), axis=0)
    w_adj = coo_matrix(
        (
            np.ones(2 * len(e)),
            (np.concatenate([e[:, 0], e[:, 1]]), np.concatenate([e[:, 1], e[:, 0]])),
        ),
        shape=(n_skin, n_skin),
    ).tocsr()
    lap = diags(np.asarray(w_adj.sum(axis=1)).ravel()) - w_adj
    p = v[:n_skin]
    fixed = np.full(n_skin, np.nan)
    x, y, z = p[:, 0], p[:, 1], p[:, 2]
    fixed[(y > MOUTH_Y + 0.075) | (z < -0.06) | (y < -0.78)] = 0.0
    grid = info["grid"]
    m = int(info["mouth_row"])
    upper_rows = grid[: m + 1].ravel()
    sel = np.zeros(n_skin, bool)
    sel[upper_rows] = True
    fixed[sel] = 0.0  # the lip-line row (corners included) and every row above it
    # the front of the chin (not its underside, where the rotation moves vertices along the
    # surface and a pinned patch would fold its neighbours)
    chin = (y < JAW_CORE[0]) & (y > JAW_CORE[0] - 0.08) & (z > JAW_CORE[1])
    fixed[chin & (np.abs(x) < JAW_CORE[2])] = 1.0
    lower = info["lower"]
    # the lower lip follows the jaw fully in its middle; towards the corners it is free, so the
    # opening tapers to the corners instead of tearing them
    fixed[lower[np.abs(x[lower]) < JAW_CORE[3]]] = 1.0
    # and the lower lip's body below them, down to the chin, moves as one piece
    below_rows = grid[m + 1 :].ravel()
    band = below_rows[(np.abs(x[below_rows]) < JAW_CORE[3]) & (z[below_rows] > JAW_CORE[1])
                      & (y[below_rows] > JAW_CORE[0] - 0.08)]  # fmt: skip
    fixed[band] = 1.0
    pocket_up, pocket_lo = info["pocket_upper"], info["pocket_lower"]
    fixed[pocket_up] = 0.0
    fixed[pocket_lo[np.abs(x[pocket_lo]) < JAW_CORE[3]]] = 1.0
    known = ~np.isnan(fixed)
    free = np.flatnonzero(~known)
    kn = np.flatnonzero(known)
    rhs = -lap[free][:, kn] @ fixed[kn]
    sol = spsolve(lap[free][:, free].tocsc(), rhs)
    out = np.zeros(n)
    out[kn] = fixed[kn]
    out[free] = np.clip(sol, 0.0, 1.0)
    # relax the pinned 1-patches too (their edges would fold neighbours when the jaw turns),
    # keeping the zeros; then scale the lower lip's middle back to exactly 1
    keep = known & (fixed == 0.0)
    keep[lower] = True  # the lips' edge and the pocket keep their harmonic values
    keep[info["pocket"]] = True
    avg = diags(1.0 / np.asarray(w_adj.sum(axis=1)).ravel()) @ w_adj
    ws = out[:n_skin].copy()
    for _ in range(JAW_RELAX):
        ws = np.where(keep, ws, avg @ ws)
    out[:n_skin] = np.clip(ws / JAW_LIFT, 0.0, 1.0)
    return out


def _snap_xy(v: F, points: list[tuple[float, float]], cand: Idx) -> list[int]:
    """The candidate nearest each (x, y) seen from the front, the frontmost on ties."""
    out = []
    for x, y in points:
        d = (v[cand, 0] - x) ** 2 + (v[cand, 1] - y) ** 2 - 1e-4 * v[cand, 2]
        out.append(int(cand[int(np.argmin(d))]))
    return out


def _eye_line(v: F, face: Idx, skin_tris: Idx) -> list[int]:
    """The left eye's lid margin: just outside the eyeball along the almond opening's edge, on
    the visible lid (the socket behind the eyeball left out)."""
    cx, cy, cz = EYE_CENTRE
    eye_dist = np.linalg.norm(v - np.asarray(EYE_CENTRE), axis=1)
    lid = face[eye_dist[face] > EYE_RADIUS + 0.004]
    lid_graph = _Graph(v, skin_tris[np.isin(skin_tris, lid).all(axis=1)])
    stops = []
    for k in np.linspace(0.0, 2.0 * np.pi, 12, endpoint=False):
        uu = np.cos(k) * 0.96
        half_h = 0.036 * (1.0 - uu * uu) ** 0.7 * (1.0 + 0.12 * uu)
        px, py = _almond_midline(uu)
        py += half_h if np.sin(k) >= 0 else -0.85 * half_h
        rx, ry, rz = LID_RADII
        pz = cz + rz * np.sqrt(max(1.0 - ((px - cx) / rx) ** 2 - ((py - cy) / ry) ** 2, 0.0))
        stops.append(_nearest(v, lid, (px, py, pz)))
    return lid_graph.through(stops, closed=True)


def feature_lines(
    v: F, t: Idx, info: dict[str, Any], mirror: Idx, skin_surface: Idx, ear_r: Idx
) -> dict[str, list[int]]:
    """The 11 feature lines (:data:`FEATURE_LINES`) of the assembled mesh: shortest paths
    through anatomical waypoints; each line on the right is the mirror of the left one."""
    from scipy.spatial import ConvexHull

    skin_tris = t[np.isin(t, skin_surface).all(axis=1)]
    graph = _Graph(v, skin_tris)
    grid_ids = info["grid"]
    front, m = int(info["front"]), int(info["mouth_row"])
    lines: dict[str, list[int]] = {}
    face = skin_surface[v[skin_surface, 2] > 0.35]  # the front-facing skin
    lines["eye_L"] = _eye_line(v, face, skin_tris)
    lines["eye_R"] = _mirror_line(lines["eye_L"], mirror)
    # brows: along the top of the brow ridge, inner to outer end
    brow = _snap_xy(v, [(0.075, 0.395), (0.16, 0.43), (0.26, 0.445), (0.35, 0.42)], face)
    lines["brow_L"] = graph.through(brow, closed=False)
    lines["brow_R"] = _mirror_line(lines["brow_L"], mirror)
    # mouth: the outer contour of the lips (vermilion border), closed through both corners
    corner_l = int(info["corners"][1])
    up = _snap_xy(v, [(0.16, -0.163), (0.10, -0.145), (0.045, -0.132)], face)
    lo_ = _snap_xy(v, [(0.045, -0.236), (0.11, -0.226), (0.165, -0.203)], face)
    midline = np.concatenate([grid_ids[:, front], info["lower"][len(info["lower"]) // 2 :][:1]])
    midline = midline[v[midline, 2] > 0.35]
    mid_up = _snap_xy(v, [(0.0, -0.137)], midline)
    mid_lo = _snap_xy(v, [(0.0, -0.24)], midline)
    half_up = graph.through([corner_l, *up, *mid_up], closed=False)
    half_lo = graph.through([*mid_lo, *lo_, corner_l], closed=False)
    # left corner → upper border → right corner → lower border → (back to the left corner)
    lines["mouth"] = [
        *half_up,
        *_mirror_line(half_up[::-1], mirror)[1:],
        *_mirror_line(half_lo[::-1], mirror)[1:],
        *half_lo[1:-1],
    ]
    # nose wings: from the left alar crease around the wing and under the nose to the right
    wing = _snap_xy(v, [(0.095, 0.01), (0.115, -0.035), (0.075, -0.066), (0.02, -0.068)], face)
    mid_sn = _snap_xy(v, [(0.0, -0.068)], midline)
    half_w = graph.through([*wing, *mid_sn], closed=False)
    lines["nose_wing"] = [*half_w, *_mirror_line(half_w[::-1], mirror)[1:]]
    # neck line: the lower border of the mandible, from the jaw angle under the chin
    jaw_pts = [(0.39, -0.30, -0.02), (0.30, -0.45, 0.18), (0.15, -0.53, 0.36)]
    stops_j = [_nearest(v, skin_surface, p) for p in jaw_pts]
    mid_j = _nearest(v, grid_ids[:, front], (0.0, -0.56, 0.40))
    half_j = graph.through([*stops_j, mid_j], closed=False)
    lines["neck"] = [*half_j, *_mirror_line(half_j[::-1], mirror)[1:]]
    # side contour: the mid-sagittal profile from the neck cut at the front, over the top,
    # down to the neck cut at the back; at the lips it steps from the upper to the lower lip
    col_f = [int(i) for i in grid_ids[:, front]]
    col_f.insert(m + 1, int(info["lower"][len(info["lower"]) // 2]))
    col_f.reverse()
    col_b = [int(i) for i in grid_ids[:, 0]]
    lines["side_contour"] = [*col_f, int(info["pole"]), *col_b]
    # front contour: the outermost vertex of each grid row on each side, joined by paths
    right_half = grid_ids[:, : grid_ids.shape[1] // 2]
    far = [int(r[int(np.argmin(v[r, 0]))]) for r in right_half]
    half_f = graph.through([*far[::-1], int(info["pole"])], closed=False)
    lines["front_contour"] = [*half_f, *_mirror_line(half_f[::-1], mirror)[1:]]
    # ears: the outline of the ear seen from the side (convex hull of its projection)
    ear_graph = _Graph(v, t[np.isin(t, ear_r).all(axis=1)])
    hull = ConvexHull(v[ear_r][:, 1:])
    lines["ear_R"] = ear_graph.through([int(ear_r[i]) for i in hull.vertices], closed=True)
    lines["ear_L"] = _mirror_line(lines["ear_R"], mirror)
    return {name: lines[name] for name in FEATURE_LINES}


def landmarks(v: F, lines: dict[str, list[int]], info: dict[str, Any]) -> dict[str, int]:
    """The rig's landmarks, picked from the skin grid and from the feature lines."""
    grid_ids = info["grid"]
    front, m = int(info["front"]), int(info["mouth_row"])
    corner_r, corner_l = (int(c) for c in info["corners"])
    fc = grid_ids[:, front]
    nose_row = int(np.argmax(v[fc, 2]))
    sn_rows = np.arange(nose_row + 1, m)
    subnasale = int(fc[sn_rows[int(np.argmin(v[fc[sn_rows], 2]))]])
    chin_cand = fc[v[fc, 2] > v[fc, 2][m:].max() - 0.12]
    chin_cand = chin_cand[v[chin_cand, 1] < MOUTH_Y]
    mid_all = np.concatenate([[info["pole"]], grid_ids[:, front], grid_ids[:, 0]])
    lm: dict[str, int] = {
        "head_top": int(mid_all[int(np.argmax(v[mid_all, 1]))]),
        "chin": int(chin_cand[int(np.argmin(v[chin_cand, 1]))]),
        "nose_tip": int(fc[nose_row]),
        "subnasale": subnasale,
        "back_of_head": int(grid_ids[int(np.argmin(v[grid_ids[:, 0], 2])), 0]),
        "upper_lip_mid": int(fc[m]),
        "lower_lip_mid": int(info["lower"][len(info["lower"]) // 2]),
        "mouth_corner_L": corner_l,
        "mouth_corner_R": corner_r,
    }
    for side in ("L", "R"):
        # the eye corners: the line's vertices nearest the opening's corners (the line's extreme
        # columns are zigzag steps of the grid, up to a grid step beyond and above them)
        eye = np.array(lines[f"eye_{side}"])
        sx = 1.0 if side == "L" else -1.0
        for name, u in (("inner", -1.0), ("outer", 1.0)):
            cx_u, cy_u = _almond_midline(u)
            d = (v[eye, 0] - sx * cx_u) ** 2 + (v[eye, 1] - cy_u) ** 2
            lm[f"eye_{name}_{side}"] = int(eye[int(np.argmin(d))])
        lm[f"brow_inner_{side}"] = lines[f"brow_{side}"][0]
        lm[f"brow_outer_{side}"] = lines[f"brow_{side}"][-1]
        ear = np.array(lines[f"ear_{side}"])
        lm[f"ear_top_{side}"] = int(ear[int(np.argmax(v[ear, 1]))])
        lm[f"ear_bottom_{side}"] = int(ear[int(np.argmin(v[ear, 1]))])
    return lm
