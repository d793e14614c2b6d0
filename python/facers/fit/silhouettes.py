"""The silhouette constraints (beyond the paper's snakes), matched pass by pass in the
deformation stage (:mod:`facers.fit.deformation`).

The plain background makes each photo's foreground mask exact (:func:`facers.fit.photos.
refine_mask`: 0.7 px mean error at 512²), and the outline of the projected mesh is a contour of
the head in every view — the front's cheeks, jaw, ears and crown, the sides' profile, crown,
back of the head and neck. Each rim vertex of the mesh's outline (one per
:data:`SILHOUETTE_CELL_RATIO` × head height) is matched to the mask's boundary along its row
(giving x in the front photo, z in a side one) where the outline runs up and down, along its
column (giving y) where it runs across, never at corners or where the photo's outline runs
another way there; matches farther than the silhouette reach and the mesh's open edges (the
neck cut) do not count. Parts of the silhouette that are not head are left out
(:func:`match_view`): the neck more than :data:`NECK_RATIO` head heights below the chin
(clothing), the cranium where the view's head top was bounded by proportions (hair), the back
of the head where its depth was. This replaces the profile snake: it measures the same contour
against the exact mask, not the image's edges.

Hair hanging beside the cheeks widens the front silhouette at the jaw, and the jaw followed it
(FRLL 087: 10–15 % of the face's width on each side; at ±45° the far cheek and jaw bulged
beyond the three-quarter photo's). Where the keypoints carry the face's outline (the learned
front detector predicts it: :attr:`facers.fit.keypoints.Keypoints.outline`), the jaw's rows
take their width from it wherever the silhouette lies beyond it (:func:`face_outline_rows`).
Measured with 5-fold cross-validated landmark models (no subject's own photos in its model;
``benches/eval_novel_view.py``'s measures), 2026-12-23: on ten FRLL-50 subjects (001 005 011
021 025 041 045 068 087 104) the far-side outline at ±45° went 2.45 → 2.29 % of the head height
without 021 (whose right view the evaluation places off the head either way; 087 L 4.4 → 1.2 %,
025 R 1.6 → 0.8 %). Over all 50, with the front's silhouette top kept for the normalization
(the same day's fix), on the 94 views the evaluation places on the head in both runs: outline
3.23 → 2.85 % (median 2.70 → 2.41 %), IoU 0.792 → 0.815.

**The profile line** (issue 17: ``benches/eval_frll_fit.py``'s measure, the projected
``side_contour`` against the side photo's silhouette edge on its rows, brows to chin). The fitted
profile lay behind the photo's nearly everywhere (FRLL-50, 2026-12-24, by stretch: forehead
and nasion −2.1 % of the head height, lips −3.7 %, under the nose −3.4 %), for two reasons:

- where a view's head top was bounded by proportions (the hair's outline is above the skull;
  52 of the 100 profiles, their head tops taken from the front's), nothing above the eyes was
  matched, the forehead and brows included: it stayed a mean 3.1 % behind (1.1 % where the
  top is the silhouette's). :func:`keep_rows` now keeps a profile's rows from
  :data:`PROFILE_FOREHEAD_RATIO` head heights above the eye corner, and
  :func:`behind_forehead` drops the part of them that is not in front of the eye (the
  cranium: hair as often as skull);
- the rim's matches (one per cell, the photo's normal within 14° of the mesh's) missed the
  lips' and the nasion's bends, where the mesh's outline runs another way than the photo's
  until it is already there. :func:`profile_rows` matches the profile line's own vertices (the
  midline: the profile's outline from the forehead to the chin) to the silhouette's edge on
  their rows instead, wherever both run up and down, within
  :data:`PROFILE_LINE_REACH_RATIO`.

Chosen on the first 25 of the sorted FRLL-50 subjects (001–037; ``benches/eval_frll_fit.py
--models``, cross-validated front keypoints): profile line 1.78 → 1.55 % of the head height
with the forehead alone, → 1.22 % with the profile line's rows too (:data:`PROFILE_FOREHEAD_RATIO`
0.1 / 0.15 / 0.2: 1.24 / 1.22 / 1.22 %; :data:`PROFILE_LINE_REACH_RATIO` 0.04 instead of
0.1: 1.47 %); confirmed on the other 25 (039–135): 2.12 → 1.37 %, worst profile 3.79 → 2.73 %,
eight profiles above 3 % → none; landmarks 2.52 → 2.50 % IOD. All 50: 1.95 → 1.30 % (median
1.85 → 1.24 %). What is left is mostly under the nose and at the lips: the fitted subnasale
lies a mean 6.5 % of the head height above and 4.9 % behind the profile's (ten subjects; the
front keypoint ``nose_tip``, FRL's bottom of the nose, holds its row; its depth taken from the
profile's concavity under the nose measured worse, 1.22 → 1.28 % on the first 25), and the
row-wise measure counts the columella's run along the rows under the nose.

**The skull inside the silhouettes.** Hair only adds to a photo's silhouette, so the fitted
head never belongs outside it; but the matches' reach (:data:`SILHOUETTE_REACH_RATIO`) and the
parts left out as hair (the cranium above the eyes where the head top was bounded by
proportions, the back of the head behind the ear) let a head fitted too wide stay so. FRLL-50
021 (bald): eq. 1's head, scaled by cheek keypoints at the ear lobes' row, lay 27 % outside
the front silhouette and the fit left 14 % there (the cranium 6-9 % of the head height beyond
it on each side; 070 and 082 alike), the shape prior then widened the back of the head beyond
the profiles'. Now a rim vertex that projects outside the silhouette is matched from
:data:`SILHOUETTE_OUTSIDE_REACH_RATIO` away with the relaxed tests, in every part of the
outline (:func:`outside_rows` for the parts left out; inside them nothing is matched: the
hair's outline is not the skull's), and once more after the shape prior
(:func:`outside_view`), but not on a profile's face side nor below the chin
(:func:`face_side`: matched from outside, the rim under the nose, at the lips and the neck
dragged the profile line behind the photo's, 1.31 → 1.53 % of the head height). 021's
projection is now 1-3 % outside its silhouettes; over the 30 input views of ten subjects
(068 099 045 096 087 021 003 082 010 044) the fitted head's silhouette IoU with the photo's
went 0.922 → 0.944 (021's front 0.852 → 0.973, 082's 0.854 → 0.979). At ±45° (all 50,
``benches/eval_novel_view.py``, 2026-12-24) the IoU at the best translation
(:func:`facers.evaluate.best_shift_iou`, the shape's agreement whatever the alignment) went
0.912 → 0.916 (median 0.913 → 0.918; 30 of 100 views better by more than 0.005, one worse:
003 R, −0.006; 070 L, 021, 061 L, 044 R +0.03), the placed IoU 0.885 → 0.888 (median
0.891 → 0.897) and the far-side outline 2.79 → 2.60 %; landmarks 2.39 % IOD as before, the
profile line 1.31 → 1.34 % of the head height (``benches/eval_frll_fit.py --models``; none
above 3 %). The deformation costs about 0.5-1.5 CPU seconds more (one more match and eq. 3
after the prior, larger solves; a loaded machine: rough).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..head import Head
from ..projection import Projection
from .constraints import targets
from .keypoints import Keypoints, eye_row
from .mesh import open_boundary
from .normalize import Normalized
from .photos import fill_holes, fill_triangles

__all__ = [
    "FACE_OUTLINE_SPAN",
    "FACE_OUTLINE_TOLERANCE",
    "NECK_RATIO",
    "PROFILE_FOREHEAD_RATIO",
    "PROFILE_LINE_COS",
    "PROFILE_LINE_REACH_RATIO",
    "SILHOUETTE_CELL_RATIO",
    "SILHOUETTE_COS",
    "SILHOUETTE_DOMINANCE",
    "SILHOUETTE_MAX_PASSES",
    "SILHOUETTE_OUTSIDE_REACH_RATIO",
    "SILHOUETTE_REACH_RATIO",
    "SILHOUETTE_RELAXED",
    "SILHOUETTE_SPARSE",
    "SILHOUETTE_WIDE_REACH_RATIO",
    "Outline",
    "behind_ear",
    "behind_forehead",
    "face_outline_rows",
    "face_side",
    "keep_rows",
    "mask_normals",
    "match_view",
    "mesh_outline",
    "outside_rows",
    "outside_view",
    "profile_rows",
    "ramp",
    "reread_rows",
    "silhouette_rows",
    "soft_profile_rows",
    "view_outline",
]


#: The farthest a silhouette match may be from the mesh's outline (fraction of the head
#: height). 0.1 measured better on FRLL (profile 2.15 % against 2.9 %) but worse on synthetic
#: subjects (0.49 of eq. 1's error against 0.42: matches on neighbouring bends).
SILHOUETTE_REACH_RATIO = 0.04


#: A profile view where fewer than this fraction of the rim vertices tried find a match is
#: sparse (the generic outline far from the photo's: 0.13–0.37 on the FRLL profiles, 0.66–0.74
#: on synthetic subjects): it is matched with :data:`SILHOUETTE_WIDE_REACH_RATIO` and
#: :data:`SILHOUETTE_RELAXED`, and again from each pass's fit, up to
#: :data:`SILHOUETTE_MAX_PASSES`.
SILHOUETTE_SPARSE = 0.5


SILHOUETTE_MAX_PASSES = 3


#: A sparse profile view is matched with this reach instead (fraction of the head height)...
SILHOUETTE_WIDE_REACH_RATIO = 0.1


#: ... and this (dominance, cosine) instead of :data:`SILHOUETTE_DOMINANCE`, :data:`SILHOUETTE_COS`.
SILHOUETTE_RELAXED = (1.0, 0.9)


#: A rim vertex that projects outside the photo's silhouette is matched this far (fraction of
#: the head height) with :data:`SILHOUETTE_RELAXED`'s tests, in every view and pass: the
#: silhouette holds the head and its hair, so the skull never lies outside it, and walking in
#: from outside meets the head's own edge first.
SILHOUETTE_OUTSIDE_REACH_RATIO = 0.15


#: Silhouette constraints stop this many head heights (pixels) below the chin: further down a
#: real photo shows clothing.
NECK_RATIO = 0.2


#: The stretch of the face's outline (:attr:`facers.fit.keypoints.Keypoints.outline`, indices
#: into a side's points, temple = 0, chin = 8) where it is the front silhouette's edge when no
#: hair hangs beside the face: below the ear lobe to the jaw's angle. Above it the ears stand
#: out beyond the face's outline (15–50 % of the inter-pupil distance on FRLL), below it the
#: jaw runs in front of the neck.
FACE_OUTLINE_SPAN = (5, 6)


#: The front silhouette may lie this far (fraction of the head height) beyond the face's
#: outline before it counts as hair (:func:`face_silhouette`): about the outline's own error.
FACE_OUTLINE_TOLERANCE = 0.01


#: Where a profile's head top was bounded by proportions (hair above the skull), its outline
#: above the eyes is still matched in front of the outer eye corner (the forehead, brows and
#: nasion: skin, or a fringe lying on it), up to this many head heights above the eye corner's
#: row (:func:`keep_rows`, :func:`behind_forehead`). Without it the fitted forehead and nasion
#: lay a mean 3.1 % of the head height behind the photo's (FRLL-50, the 52 such profiles).
PROFILE_FOREHEAD_RATIO = 0.15


#: In a profile, the profile line's vertices (``side_contour``, the midline, which is the
#: profile's outline from the forehead to the chin) in front of the outer eye corner are matched
#: to the silhouette's edge on their row (:func:`profile_rows`) within this reach (fraction of the
#: head height), in place of the rim's matches of them: the rim's cells and normal test missed
#: the lips and the nasion's bends. None: not matched (the rim's matches only).
PROFILE_LINE_REACH_RATIO: float | None = 0.1


#: ... where the photo's outline there faces the same way as the line (its normal within
#: acos(this) of the line's). 0: the same half-plane; measured on ten of FRLL-50's first 25
#: subjects (001 005 010 013 017 021 025 031 044 045; profile line, % of the head height):
#: 1.40 at 0, 1.74 at 0.9 (26°: the lips' bends stayed unmatched, 3.9 % behind), 1.73 with the
#: rim's matches only.
PROFILE_LINE_COS = 0.0


#: One silhouette constraint per cell of this size (fraction of the head height, pixels).
SILHOUETTE_CELL_RATIO = 0.012


#: A silhouette point is matched along its row (column) only where the outline's normal is this
#: many times more horizontal (vertical) than vertical (horizontal)...
SILHOUETTE_DOMINANCE = 1.5


#: ... and where the photo's outline there has a normal within acos(this) (14°) of the mesh's.
#: Measured (vertex error / eq. 1's, 1024², true keypoints, subjects 0–4 and 5–9; automatic
#: keypoints, subjects 0–5): 0.97: 0.764, 0.718; 0.802. 0.9: 0.786, 0.763; 0.830. 0.7: 0.899 on
#: 0–4. A looser test lets a row match a neighbouring bend of the outline (the jaw's corner for
#: the neck). Dominance 2.5 with it: 0.759, 0.723; 0.811; 1.0 alone 0.802 on 0–4. One match
#: per cell: 0.006 × head height 0.897, 0.02 × 0.808 (0.786 at 0.012) on 0–4.
SILHOUETTE_COS = 0.97


def _mask_crossing(line: NDArray[np.bool_], start: float, outward: int, reach: int) -> float:
    """Along a row or column of a mask, the boundary nearest ``start``: walking towards
    ``outward`` (±1) from inside, or against it from outside, the first change of state, at
    the pixel edge between the two; NaN if none within ``reach`` pixels."""
    n = len(line)
    i = round(start)
    if not 0 <= i < n:
        return float("nan")
    inside = bool(line[i])
    step = outward if inside else -outward
    for d in range(1, reach + 1):
        j = i + step * d
        if not 0 <= j < n:
            return float("nan")
        if bool(line[j]) != inside:
            return float(j - 0.5 * step)
    return float("nan")


@dataclass(frozen=True)
class Outline:
    """The mesh's outline in one view (:func:`mesh_outline`): the projected vertices ``p``
    (N, 2), their rounded ``rows`` and ``cols``, the rim vertices ``ids`` with the outline's
    outward normal (``nx``, ``ny``, its length ``norm``) there, and ``pick``, the rim vertices
    kept (one per cell), as indices into ``ids``; ``bound``, further rim vertices (one per
    cell, indices into ``ids``) of the parts :func:`match_view` leaves out (hair as often as
    skull), matched only where they lie outside the silhouette (:func:`outside_rows`)."""

    p: NDArray[np.float64]
    rows: NDArray[np.int64]
    cols: NDArray[np.int64]
    ids: NDArray[np.int64]
    nx: NDArray[Any]
    ny: NDArray[Any]
    norm: NDArray[Any]
    pick: NDArray[np.int64]
    bound: NDArray[np.int64] = field(default_factory=lambda: np.zeros(0, np.int64))


def mesh_outline(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    shape: tuple[int, int],
    keep_rows: tuple[float, float],
    cell: float,
) -> Outline | None:
    """The rim vertices of the mesh ``v`` seen from ``view`` (:func:`silhouette_rows`), in a
    photo of ``shape`` (H, W); None when there are none."""
    p = proj.normalized(view, v)
    h, w = shape
    sel = np.ones(len(v), bool)
    if view == "left":
        sel = v[:, 0] >= -1e-6
    elif view == "right":
        sel = v[:, 0] <= 1e-6
    tri = head.triangles[sel[head.triangles].all(axis=1)]
    # The triangles facing the camera cover the projection once but for folds (ears, nostrils);
    # fillPoly's even-odd rule cuts holes where they overlap, and hole filling closes them.
    # (fillPoly, not the Rust rasterizer: it also sets the pixels its edges cross, so the
    # slivers at a profile's outline, seen edge-on, keep the outline where the vertices are;
    # pixel centres alone moved it inwards and cost seed 4's fit 40 % more error.)
    normal = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    towards = {"front": (0.0, 0.0, 1.0), "left": (1.0, 0.0, 0.0), "right": (-1.0, 0.0, 0.0)}
    facing = normal @ np.array(towards[view]) > 0
    # The mesh's outline is rasterized in its bounding box (plus the blur's reach) only.
    lo = np.floor(p[sel].min(0)).astype(np.int64) - 8
    hi = np.ceil(p[sel].max(0)).astype(np.int64) + 9
    x0, y0 = int(max(lo[0], 0)), int(max(lo[1], 0))
    x1, y1 = int(min(max(hi[0], x0 + 1), w)), int(min(max(hi[1], y0 + 1), h))
    if x1 <= x0 or y1 <= y0:  # the mesh projects outside the photo: no outline to match
        return None
    shift = 2
    poly = np.round((p[tri[facing]] - [x0, y0]) * (1 << shift)).astype(np.int32)
    mesh = fill_holes(fill_triangles((y1 - y0, x1 - x0), poly, tri[facing], shift))
    soft = cv2.GaussianBlur(mesh.astype(np.float32), (0, 0), 2.0)
    gx = cv2.Sobel(soft, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(soft, cv2.CV_32F, 0, 1, ksize=3)
    rim = mesh - cv2.erode(mesh, np.ones((3, 3), np.uint8))
    edge: NDArray[np.bool_] = cv2.dilate(rim, np.ones((3, 3), np.uint8)) > 0
    cols = np.clip(np.round(p[:, 0]).astype(np.int64), 0, w - 1)
    rows = np.clip(np.round(p[:, 1]).astype(np.int64), 0, h - 1)
    inside = (cols >= x0) & (cols < x1) & (rows >= y0) & (rows < y1)
    lc, lr = np.clip(cols - x0, 0, x1 - x0 - 1), np.clip(rows - y0, 0, y1 - y0 - 1)
    cand = sel & inside & ~open_boundary(head) & edge[lr, lc]
    cand &= (p[:, 1] >= keep_rows[0]) & (p[:, 1] <= keep_rows[1])
    ids = np.flatnonzero(cand)
    if len(ids) == 0:
        return None
    # One vertex per cell of outline: the one farthest out along the outline's normal.
    nx, ny = -gx[lr[ids], lc[ids]], -gy[lr[ids], lc[ids]]
    norm = np.hypot(nx, ny)
    ok = norm > 1e-6
    ids, nx, ny, norm = ids[ok], nx[ok], ny[ok], norm[ok]
    out_dist = (p[ids, 0] * nx + p[ids, 1] * ny) / norm
    key = np.floor(p[ids, 0] / cell).astype(np.int64) * 1_000_003 + np.floor(
        p[ids, 1] / cell
    ).astype(np.int64)
    order = np.lexsort((-out_dist, key))
    first = np.ones(len(order), bool)
    first[1:] = key[order][1:] != key[order][:-1]
    return Outline(p, rows, cols, ids, nx, ny, norm, order[first])


def silhouette_rows(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    limit: float,
    keep_rows: tuple[float, float],
    cell: float,
    dominance: float = SILHOUETTE_DOMINANCE,
    min_cos: float = SILHOUETTE_COS,
    normals: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
    outline: Outline | None = None,
    outside_limit: float | None = None,
    hold: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], int]:
    """Eq. 2 at the mesh's occluding contour in one view, against the photo's silhouette
    (``normals``: :func:`mask_normals` of ``mask``, computed when not given; ``outline``:
    :func:`mesh_outline`, computed when not given).

    The mesh's projection (the half a side photo sees, x ≥ 0 in ``left``, x ≤ 0 in ``right``)
    is filled; its outline's vertices (rim vertices, one per ``cell`` pixels of outline) are
    matched to the photo's foreground mask **across** the outline only: where the outline's
    normal is more horizontal than vertical, the mask's boundary along the vertex's row gives
    the column (x in the front photo, z in a side one); otherwise along its column, the row
    (y). Only rim vertices with a row in ``keep_rows`` (normalized pixels; the neck below the
    chin ends in clothing on real photos) and a match within ``limit`` pixels count; the mesh's
    open edges (the neck cut) do not. A rim vertex that projects outside the silhouette is
    matched within ``outside_limit`` pixels instead (default ``limit``), with the looser tests
    of :data:`SILHOUETTE_RELAXED` (:data:`SILHOUETTE_OUTSIDE_REACH_RATIO`), where ``hold``
    (N,) allows it (default everywhere). Returns (ids,
    (n, 3) targets, NaN where unseen, and the number of rim vertices tried)."""
    h, w = mask.shape
    if outline is None:
        outline = mesh_outline(view, head, v, proj, (h, w), keep_rows, cell)
    if outline is None:
        return np.zeros(0, np.int64), np.zeros((0, 3)), 0
    p, rows, cols, ids = outline.p, outline.rows, outline.cols, outline.ids
    nx, ny, norm, pick = outline.nx, outline.ny, outline.norm, outline.pick
    hx, hy = mask_normals(mask) if normals is None else normals
    reach = max(1, math.ceil(limit))
    out_reach = max(reach, math.ceil(limit if outside_limit is None else outside_limit))
    out_ids: list[int] = []
    fitted: list[tuple[float, float]] = []
    across_col: list[bool] = []
    for j in pick:
        i = int(ids[j])
        c, r = float(p[i, 0]), float(p[i, 1])
        n_mesh = np.array([nx[j], ny[j]]) / norm[j]
        # outside the silhouette (hair only adds to it): matched farther, with looser tests
        outside = not bool(mask[int(rows[i]), int(cols[i])]) and (hold is None or hold[i])
        dom, cos, far = dominance, min_cos, reach
        if outside:
            dom, cos = min(dom, SILHOUETTE_RELAXED[0]), min(cos, SILHOUETTE_RELAXED[1])
            far = out_reach
        if abs(n_mesh[0]) >= dom * abs(n_mesh[1]):
            hit = _mask_crossing(mask[int(rows[i])], c, 1 if nx[j] > 0 else -1, far)
            at = (hit, r)
        elif abs(n_mesh[1]) > dom * abs(n_mesh[0]):
            hit = _mask_crossing(mask[:, int(cols[i])], r, 1 if ny[j] > 0 else -1, far)
            at = (c, hit)
        else:  # a corner of the outline: no direction to match along
            continue
        if not math.isfinite(hit):
            continue
        # The photo's outline must run like the mesh's there (not a neighbouring bend of it).
        ci = min(max(round(at[0]), 0), w - 1)
        ri = min(max(round(at[1]), 0), h - 1)
        n_img = np.array([hx[ri, ci], hy[ri, ci]], np.float64)
        if float(n_img @ n_mesh) < cos * float(np.hypot(*n_img)):
            continue
        out_ids.append(i)
        fitted.append(at)
        across_col.append(at[1] == r)
    if not out_ids:
        return np.zeros(0, np.int64), np.zeros((0, 3)), len(pick)
    oid = np.array(out_ids, np.int64)
    t = targets(view, np.array(fitted), proj)
    col_axis = 0 if view == "front" else 2
    a = np.array(across_col)
    t[a, 1] = np.nan
    t[~a, col_axis] = np.nan
    return oid, t, len(pick)


def mask_normals(mask: NDArray[np.bool_]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The outward normal field (unnormalized) of a silhouette mask: minus the gradient of the
    mask blurred by 2 px."""
    img = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    hx = np.asarray(-cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3), np.float32)
    hy = np.asarray(-cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3), np.float32)
    return hx, hy


def view_outline(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, norm: Normalized
) -> Outline | None:
    """:func:`mesh_outline` of one view as :func:`match_view` matches it (the rows it keeps,
    its cell size; the rim above the rows it keeps and behind the forehead as ``bound``):
    computed once when a view is matched twice (plain, then relaxed)."""
    kp = norm.normalized_keypoints[view]
    top, bottom = _keep_rows(view, norm)
    outline = mesh_outline(view, head, v, proj, norm.photos[view].shape, (-math.inf, bottom),
                           SILHOUETTE_CELL_RATIO * norm.l_y)  # fmt: skip
    if outline is None:
        return None
    pts = outline.p[outline.ids[outline.pick]]
    hair = (pts[:, 1] < top) | behind_forehead(view, pts, kp)
    if not hair.any():
        return outline
    return replace(outline, pick=outline.pick[~hair], bound=outline.pick[hair])


def _keep_rows(view: str, norm: Normalized) -> tuple[float, float]:
    return keep_rows(norm.normalized_keypoints[view], norm.l_y)


def keep_rows(kp: Keypoints, l_y: float) -> tuple[float, float]:
    """The rows (normalized pixels) of a view's outline that are head (:func:`match_view`):
    where the head top was bounded by proportions (hair), from the eyes down in the front, from
    :data:`PROFILE_FOREHEAD_RATIO` head heights (``l_y``) above the eye corner in a profile
    (whose outline there is the forehead's only in front of the eye: :func:`behind_forehead`);
    else from the top; down to :data:`NECK_RATIO` head heights below the chin."""
    chin = kp["chin"][1]
    top = -math.inf
    if kp.source.get("head_top") == "anthropometric":
        top = eye_row(kp) - (0.0 if kp.view == "front" else PROFILE_FOREHEAD_RATIO * l_y)
    return (top, chin + NECK_RATIO * l_y)


def behind_forehead(view: str, pts: NDArray[np.float64], kp: Keypoints) -> NDArray[np.bool_]:
    """Which outline points ``pts`` (n, 2, normalized pixels) of a profile whose head top was
    bounded by proportions lie above its eye corner and not in front of it (towards the nose):
    the cranium, hair as often as skull, left out of the match (:func:`keep_rows` keeps the
    forehead's rows). None in the front view or where the head top is the silhouette's."""
    if view == "front" or kp.source.get("head_top") != "anthropometric" or not len(pts):
        return np.zeros(len(pts), bool)
    ec, er = kp["eye_corner"]
    sign = 1.0 if kp["nose_tip"][0] > ec else -1.0  # towards the nose, in columns
    return np.asarray((pts[:, 1] < er) & ((pts[:, 0] - ec) * sign <= 0), bool)


def behind_ear(view: str, pts: NDArray[np.float64], kp: Keypoints, l_z: float) -> NDArray[np.bool_]:
    """Which outline points ``pts`` (n, 2, normalized pixels) of a profile are the back of the
    head above the chin, left out of :func:`match_view` where the back of the head was bounded
    by proportions (none otherwise, and none in the front view)."""
    if view == "front" or kp.source.get("back_of_head") != "anthropometric" or not len(pts):
        return np.zeros(len(pts), bool)
    behind = np.abs(pts[:, 0] - kp["nose_tip"][0]) > 0.5 * l_z
    return np.asarray(behind & (pts[:, 1] < kp["chin"][1]), bool)


def match_view(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    norm: Normalized,
    limit: float,
    relaxed: bool = False,
    outline: Outline | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], float]:
    """:func:`silhouette_rows` for one view against its photo's silhouette (:attr:`facers.fit.
    photos.Photo.silhouette`, cached with the photo; with :data:`SILHOUETTE_RELAXED`'s
    dominance and normal test when ``relaxed``), with the parts of the photo's silhouette that
    are not head left out: below the chin by more than :data:`NECK_RATIO` head heights
    (clothing); above the eyes where the view's head top was bounded by proportions (hair hides
    the skull: ``"anthropometric"`` source; in a profile the forehead in front of the eye
    stays, :func:`keep_rows`, :func:`behind_forehead`), and behind the ear above the chin where
    the back of the head was. In a profile the profile line's vertices are matched on their
    rows instead (:func:`profile_rows`). Returns (ids, targets, the fraction of the rim
    vertices tried that matched: the profile line's rows not counted)."""
    kp = norm.normalized_keypoints[view]
    photo = norm.photos[view]
    mask = photo.silhouette
    normals = photo.derived("silhouette_normals", lambda _: mask_normals(mask))
    if outline is None:
        outline = view_outline(view, head, v, proj, norm)
        if outline is None:
            return np.zeros(0, np.int64), np.zeros((0, 3)), 0.0
    ids, t, tried = silhouette_rows(
        view, head, v, proj, mask, limit, _keep_rows(view, norm),
        SILHOUETTE_CELL_RATIO * norm.l_y,
        *(SILHOUETTE_RELAXED if relaxed else (SILHOUETTE_DOMINANCE, SILHOUETTE_COS)),
        normals=normals, outline=outline,
        outside_limit=max(limit, SILHOUETTE_OUTSIDE_REACH_RATIO * norm.l_y),
        hold=(hold := ~face_side(view, outline.p, kp)),
    )  # fmt: skip
    if len(ids):
        back = behind_ear(view, proj.normalized(view, v[ids]), kp, norm.l_z)
        keep = ~back | (_outside(outline, mask, ids) & hold[ids])
        ids, t = ids[keep], t[keep]
    bid, bt = outside_rows(view, head, v, proj, mask, normals, outline, limit, norm.l_y, hold)
    if len(bid):
        keep = ~np.isin(bid, ids)
        ids, t = np.concatenate([ids, bid[keep]]), np.vstack([t, bt[keep]])
    if view == "front" and kp.outline:
        ids, t = face_outline_rows(ids, t, outline, kp.outline, proj, norm.l_y)
    matched = len(ids) / max(tried, 1)
    if view != "front" and PROFILE_LINE_REACH_RATIO is not None:
        pid, pt = profile_rows(view, head, v, proj, mask, normals, kp, _keep_rows(view, norm)[0],
                               PROFILE_LINE_REACH_RATIO * norm.l_y, relaxed)  # fmt: skip
        if len(pid):
            keep = ~np.isin(ids, pid)
            ids, t = np.concatenate([ids[keep], pid]), np.vstack([t[keep], pt])
    return ids, t, matched


def _outside(
    outline: Outline, mask: NDArray[np.bool_], ids: NDArray[np.int64]
) -> NDArray[np.bool_]:
    """Which vertices ``ids`` (of ``outline``'s projection) lie outside ``mask``."""
    return np.asarray(~mask[outline.rows[ids], outline.cols[ids]], bool)


def outside_rows(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    normals: tuple[NDArray[np.float32], NDArray[np.float32]],
    outline: Outline,
    limit: float,
    l_y: float,
    hold: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The silhouette rows of ``outline``'s ``bound`` rim (the parts :func:`match_view` leaves
    out: hair as often as skull) where it lies **outside** the photo's silhouette: the
    silhouette holds the head with its hair, so a skull beyond it is too big whatever the hair
    (FRLL-50 021, 070, 082: cranium 4-9 % of the head height beyond the front silhouette on
    each side, and beyond the profiles' at the back). Inside it, nothing (the hair's outline
    is not the skull's). Matched as :func:`silhouette_rows` matches an outside vertex, where
    ``hold`` (N,) allows it (default everywhere)."""
    if not len(outline.bound):
        return np.zeros(0, np.int64), np.zeros((0, 3))
    out = _outside(outline, mask, outline.ids[outline.bound])
    if hold is not None:
        out &= hold[outline.ids[outline.bound]]
    if not out.any():
        return np.zeros(0, np.int64), np.zeros((0, 3))
    part = replace(outline, pick=outline.bound[out], bound=np.zeros(0, np.int64))
    far = max(limit, SILHOUETTE_OUTSIDE_REACH_RATIO * l_y)
    ids, t, _ = silhouette_rows(view, head, v, proj, mask, limit, (-math.inf, math.inf), 1.0,
                                *SILHOUETTE_RELAXED, normals=normals, outline=part,
                                outside_limit=far, hold=hold)  # fmt: skip
    return ids, t


def outside_view(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, norm: Normalized,
    skip: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:  # fmt: skip
    """The rows of one view's whole rim (every part, down to :data:`NECK_RATIO` below the chin)
    where the mesh ``v`` lies outside the photo's silhouette (:func:`outside_rows`), but for
    the vertices ``skip``: the check the deformation makes once more after the shape prior
    has reshaped the head (its cranium can come out beyond the silhouettes the passes held it
    in)."""
    outline = view_outline(view, head, v, proj, norm)
    if outline is None:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    photo = norm.photos[view]
    mask = photo.silhouette
    normals = photo.derived("silhouette_normals", lambda _: mask_normals(mask))
    every = np.concatenate([outline.pick, outline.bound])
    if skip is not None and len(skip):
        every = every[~np.isin(outline.ids[every], skip)]
    whole = replace(outline, pick=np.zeros(0, np.int64), bound=every)
    hold = ~face_side(view, outline.p, norm.normalized_keypoints[view])
    return outside_rows(view, head, v, proj, mask, normals, whole,
                        SILHOUETTE_REACH_RATIO * norm.l_y, norm.l_y, hold)  # fmt: skip


def face_side(view: str, pts: NDArray[np.float64], kp: Keypoints) -> NDArray[np.bool_]:
    """Which points ``pts`` (n, 2, normalized pixels) the outside rule leaves alone: below the
    chin's row (the neck: pulled in, it dragged the chin behind the photo's) and, in a
    profile, in front of the outer eye corner (towards the nose: the face's profile, which the
    profile line's rows match, :func:`profile_rows`). Matched from farther with looser tests,
    the rim under the nose, at the lips and under the chin was pulled behind the photo's:
    profile line 1.31 → 1.53 % of the head height on FRLL-50 (061 L 1.9 → 4.2 %)."""
    below = np.asarray(pts[:, 1] > kp["chin"][1], bool) if len(pts) else np.zeros(0, bool)
    if view == "front" or not len(pts):
        return below
    ec = kp["eye_corner"][0]
    sign = 1.0 if kp["nose_tip"][0] > ec else -1.0
    return np.asarray(below | ((pts[:, 0] - ec) * sign > 0), bool)


def face_outline_rows(
    ids: NDArray[np.int64],
    t: NDArray[np.float64],
    outline: Outline,
    face: Mapping[str, tuple[tuple[float, float], ...]],
    proj: Projection,
    l_y: float,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """The front view's silhouette rows ``ids``, ``t`` with the jaw's width taken from the
    face's outline (:attr:`facers.fit.keypoints.Keypoints.outline`, normalized pixels) where
    the silhouette beside the jaw is hair.

    On the rows of each side's :data:`FACE_OUTLINE_SPAN`, a rim vertex of the mesh's front
    ``outline`` whose normal runs across the rows (:data:`SILHOUETTE_DOMINANCE`) and outwards
    on that side is put at the face's outline (its x; within
    :data:`SILHOUETTE_WIDE_REACH_RATIO` × ``l_y`` of it) when the silhouette gave it no row or
    one more than :data:`FACE_OUTLINE_TOLERANCE` × ``l_y`` beyond the outline. Where the
    silhouette's edge is the face's (no hair), its rows stay as they were."""
    if len(face) < 2:
        return ids, t
    mids = {k: float(np.mean([p[0] for p in v])) for k, v in face.items()}
    centre = float(np.mean(list(mids.values())))
    tol, reach = FACE_OUTLINE_TOLERANCE * l_y, SILHOUETTE_WIDE_REACH_RATIO * l_y
    a, b = FACE_OUTLINE_SPAN
    have = {int(i): k for k, i in enumerate(ids) if np.isfinite(t[k, 0])}
    drop: list[int] = []
    add_ids: list[int] = []
    add_px: list[tuple[float, float]] = []
    p = outline.p
    s_, c0 = proj.scale, proj.cols["front"]
    for side, pts in face.items():
        sign = 1.0 if mids[side] > centre else -1.0  # outwards, in columns
        line = np.array(pts[a : b + 1], np.float64)
        if len(line) < 2 or not np.all(np.diff(line[:, 1]) > 0):
            continue
        for j in outline.pick:
            i = int(outline.ids[j])
            c, r = float(p[i, 0]), float(p[i, 1])
            nx, ny = float(outline.nx[j]), float(outline.ny[j])
            if not (line[0, 1] <= r <= line[-1, 1]) or (c - centre) * sign <= 0:
                continue
            if abs(nx) < SILHOUETTE_DOMINANCE * abs(ny) or nx * sign <= 0:
                continue
            col = float(np.interp(r, line[:, 1], line[:, 0]))
            k = have.get(i)
            if k is not None and (c0 + s_ * t[k, 0] - col) * sign <= tol:
                continue  # the silhouette's edge is the face's
            if abs(col - c) > reach:
                continue
            if k is not None:
                drop.append(k)
            add_ids.append(i)
            add_px.append((col, r))
    if not add_ids:
        return ids, t
    keep = np.ones(len(ids), bool)
    keep[drop] = False
    extra = targets("front", np.array(add_px), proj)
    extra[:, 1] = np.nan
    return (np.concatenate([ids[keep], np.array(add_ids, np.int64)]),
            np.vstack([t[keep], extra]))  # fmt: skip


def profile_rows(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    normals: tuple[NDArray[np.float32], NDArray[np.float32]],
    kp: Keypoints,
    top: float,
    limit: float,
    relaxed: bool = False,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """A profile's profile line (``side_contour``) against the silhouette's edge on its rows.

    The line's vertices in front of the outer eye corner (towards the nose), from row ``top``
    (normalized pixels) to the chin, where the projected line runs up and down
    (:data:`SILHOUETTE_DOMINANCE`), are put at the mask's boundary on their row nearest them
    within ``limit`` pixels, where the photo's outline there runs up and down too and like the
    line (its normal within acos(:data:`PROFILE_LINE_COS`) of the line's; the relaxed test's
    when ``relaxed`` and looser). Returns (ids, (n, 3) targets: z only)."""
    frame = _line_frame(view, head, v, proj, kp)
    if frame is None:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    line, p, d, ec, sign = frame
    dominance = SILHOUETTE_RELAXED[0] if relaxed else SILHOUETTE_DOMINANCE
    min_cos = min(PROFILE_LINE_COS, SILHOUETTE_RELAXED[1]) if relaxed else PROFILE_LINE_COS
    h, w = mask.shape
    hx, hy = normals
    sel = (p[:, 1] >= top) & (p[:, 1] <= kp["chin"][1]) & ((p[:, 0] - ec) * sign > 0)
    sel &= np.abs(d[:, 1]) >= SILHOUETTE_DOMINANCE * np.abs(d[:, 0])
    reach = max(1, math.ceil(limit))
    out_ids: list[int] = []
    fitted: list[tuple[float, float]] = []
    for k in np.flatnonzero(sel):
        c, r = float(p[k, 0]), float(p[k, 1])
        ri = min(max(round(r), 0), h - 1)
        hit = _mask_crossing(mask[ri], c, sign, reach)
        if not math.isfinite(hit):
            continue
        ci = min(max(round(hit), 0), w - 1)
        n_img = np.array([hx[ri, ci], hy[ri, ci]], np.float64)
        if abs(n_img[0]) < dominance * abs(n_img[1]) or n_img[0] * sign <= 0:
            continue  # the photo's outline runs across the row there (under the nose, the chin)
        if float(n_img @ _line_normal(d[k], sign)) < min_cos * float(np.hypot(*n_img)):
            continue
        out_ids.append(int(line[k]))
        fitted.append((hit, r))
    if not out_ids:
        return np.zeros(0, np.int64), np.zeros((0, 3))
    ids, t, first = _depth_targets(view, out_ids, fitted, proj)
    return ids, t[first]


def _line_frame(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, kp: Keypoints
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64], float, int] | None:
    """The profile line (``side_contour``) as :func:`profile_rows` and
    :func:`soft_profile_rows` walk it: its vertices, their normalized pixels in ``view``,
    the pixels' gradient along the line, the eye corner's column and the nose's side (+1: the
    nose towards higher columns); None for a line of fewer than 3 vertices."""
    line = np.asarray(head.feature_lines["side_contour"], np.int64)
    if len(line) < 3:
        return None
    p = proj.normalized(view, v[line])
    ec = float(kp["eye_corner"][0])
    return line, p, np.gradient(p, axis=0), ec, 1 if kp["nose_tip"][0] > ec else -1


def _line_normal(d: NDArray[np.float64], sign: int) -> NDArray[np.float64]:
    """The profile line's unit normal towards the nose's side ``sign`` where its direction
    along the line is ``d`` (2,)."""
    tangent = d / max(float(np.hypot(*d)), 1e-12)
    return np.array([abs(tangent[1]) * sign, -tangent[0] * np.sign(tangent[1]) * sign])


def _depth_targets(
    view: str, out_ids: list[int], fitted: list[tuple[float, float]], proj: Projection
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int64]]:
    """The profile line's rows as eq. 2 targets (z only) of ``out_ids`` at the photo pixels
    ``fitted``: the distinct ids, every row's target, and each distinct id's first row."""
    t = targets(view, np.array(fitted), proj)
    t[:, 1] = np.nan
    ids, first = np.unique(np.array(out_ids, np.int64), return_index=True)
    return ids, t, first


def reread_rows(
    view: str,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    normals: tuple[NDArray[np.float32], NDArray[np.float32]],
    ids: NDArray[np.int64],
    t: NDArray[np.float64],
    reach: float,
) -> NDArray[np.float64]:
    """A profile's silhouette targets ``t`` (n, 3) of vertices ``ids`` read again on the mesh
    ``v``: a row-matched one (z, y NaN) at the silhouette's edge on the vertex's row now, a
    column-matched one (y, z NaN) on its column now (when :data:`REREAD_COLUMNS`), the edge
    tracked from the old target's (the crossing of the same orientation nearest it within
    ``reach`` pixels), linearly between the two pixel rows (columns) around the vertex's
    (continuous in ``v``). The set of rows and their directions stay; a row whose edge is not
    found keeps its target. The front view's rows are returned as they were."""
    out = np.array(t, np.float64)
    if view == "front" or not len(ids):
        return out
    h, w = mask.shape
    hx, hy = normals
    s, c0, r0 = proj.scale, proj.cols[view], proj.rows[view]
    sgn = -1.0 if view == "left" else 1.0  # column = c0 + sgn * s * z
    p = proj.normalized(view, v[ids])
    far = max(1, math.ceil(reach))
    along_row = np.isfinite(out[:, 2]) & np.isnan(out[:, 1])
    along_col = np.isfinite(out[:, 1]) & np.isnan(out[:, 2]) & REREAD_COLUMNS
    for k in np.flatnonzero(along_row | along_col):
        c, r = float(p[k, 0]), float(p[k, 1])
        if not (math.isfinite(c) and math.isfinite(r)):
            continue
        if along_row[k]:
            old = c0 + sgn * s * out[k, 2]
            ri, ci = min(max(round(r), 0), h - 1), min(max(round(old), 0), w - 1)
            g = float(hx[ri, ci])
        else:
            old = r0 - s * out[k, 1]
            ri, ci = min(max(round(old), 0), h - 1), min(max(round(c), 0), w - 1)
            g = float(hy[ri, ci])
        outward = 1 if g > 0 else -1 if g < 0 else 0
        if not outward:
            continue
        if along_row[k]:
            col = _row_edge(mask, r, old - 0.5 * outward, outward, far)
            if math.isfinite(col):
                out[k, 2] = sgn * (col - c0) / s
        else:
            row = _row_edge(mask.T, c, old - 0.5 * outward, outward, far)
            if math.isfinite(row):
                out[k, 1] = (r0 - row) / s
    return out


#: :func:`reread_rows` reads the column-matched targets (y) again too: off (the shape prior's
#: rematch on ten FRLL-50 subjects, 061 096 021 005 070 020 007 101 103 045: profile line 1.57
#: against 1.56 % of the head height; 070 1.04 / 1.02 against 1.06 / 1.06 %).
REREAD_COLUMNS = False


def ramp(margin: float, width: float) -> float:
    """A test's soft pass: 0.5 at its threshold (``margin`` 0), 0 or 1 half ``width`` past it."""
    return min(max(0.5 + margin / width, 0.0), 1.0)


def _row_edge(mask: NDArray[np.bool_], r: float, start: float, outward: int, reach: int) -> float:
    """:func:`_mask_crossing` on the sub-pixel row ``r``: linearly between the two pixel rows
    around it (NaN if the edge is found on neither; one row's edge if on one only)."""
    h = mask.shape[0]
    r0 = math.floor(r)
    f = r - r0
    got = []
    for rr, wt in ((r0, 1.0 - f), (r0 + 1, f)):
        if 0 <= rr < h:
            e = _mask_crossing(mask[rr], start, outward, reach)
            if math.isfinite(e):
                got.append((e, wt))
    if not got:
        return float("nan")
    if len(got) == 1:
        return got[0][0]
    return got[0][0] * got[0][1] + got[1][0] * got[1][1]


def soft_profile_rows(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    normals: tuple[NDArray[np.float32], NDArray[np.float32]],
    kp: Keypoints,
    top: float,
    limit: float,
    width: float,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.float64]]:
    """:func:`profile_rows` with every test soft: a line vertex's row weighs the product of
    its tests' ramps (:func:`ramp`, ``width`` pixels for the rows, the eye corner's column and
    the reach, 0.3 in log ratio for the dominance tests, 0.2 in cosine for the normal test),
    and its edge is read between the pixel rows around the vertex's (:func:`_row_edge`): the
    rows and their weights are continuous in ``v`` (a row fades in and out instead of
    appearing). Returns (ids, (n, 3) targets: z only, weights in (0, 1])."""
    frame = _line_frame(view, head, v, proj, kp)
    if frame is None:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0)
    line, p, d, ec, sign = frame
    chin = kp["chin"][1]
    h, w = mask.shape
    hx, hy = normals
    reach = max(1, math.ceil(limit + width))
    out_ids: list[int] = []
    fitted: list[tuple[float, float]] = []
    weights: list[float] = []
    log_dom = math.log(SILHOUETTE_DOMINANCE)
    for k in range(len(line)):
        c, r = float(p[k, 0]), float(p[k, 1])
        wt = ramp(r - top, width) if math.isfinite(top) else 1.0
        wt *= ramp(chin - r, width) * ramp((c - ec) * sign, width)
        dx, dy = abs(float(d[k, 0])), abs(float(d[k, 1]))
        wt *= ramp(math.log(max(dy, 1e-12) / max(dx, 1e-12)) - log_dom, 0.3)
        if wt <= 0:
            continue
        hit = _row_edge(mask, r, c, sign, reach)
        if not math.isfinite(hit):
            continue
        wt *= ramp(limit - abs(hit - c), width)
        ri = min(max(round(r), 0), h - 1)
        ci = min(max(round(hit), 0), w - 1)
        n_img = np.array([hx[ri, ci], hy[ri, ci]], np.float64)
        if n_img[0] * sign <= 0:
            continue
        wt *= ramp(math.log(abs(n_img[0]) / max(abs(n_img[1]), 1e-12)) - log_dom, 0.3)
        cos = float(n_img @ _line_normal(d[k], sign)) / max(float(np.hypot(*n_img)), 1e-12)
        wt *= ramp(cos - PROFILE_LINE_COS, 0.2)
        if wt <= 0:
            continue
        out_ids.append(int(line[k]))
        fitted.append((hit, r))
        weights.append(wt)
    if not out_ids:
        return np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0)
    ids, t, first = _depth_targets(view, out_ids, fitted, proj)
    return ids, t[first], np.asarray(weights, np.float64)[first]
