"""The texture mosaic of a customized face (SPEC §2, steps 1–4).

Layout
------
The mosaic has the normalized front photo's height ``H`` and rows: mosaic row ``r`` shows the
model height ``y = (rows["front"] − r) / s`` in every strip (the side photos are shifted
vertically by their own row offsets, :class:`facers.projection.Projection`). Its columns are::

    [ right strip (w2) | front crop f1 .. f2 (w1) | left strip (w3) ]

``f1``/``f2`` are the front photo's columns of the fitted mesh's eye corners
``eye_outer_R``/``eye_outer_L`` (rounded), ``w1 = f2 − f1``. The front crop is the front photo
unchanged (a column gather, no resampling). The strip widths are the widest row's depth span at
the photos' scale (about one texel per photo pixel there).

Side warps (§2.1)
-----------------
Each side strip is its side photo warped horizontally, **row by row**: strip column ↔ strip
parameter ``t`` (0 at the outer edge, 1 at the join) ↔ depth ``z`` ↔ side-photo column
(``cr + s·z`` right, ``cl − s·z`` left). Four **control columns** per row, from the fitted mesh:

* ``t = 0``: the **back-of-head boundary** ``z_b(r)``, the mesh's smallest depth on the row (the
  back silhouette in the side photo);
* the **ear's back and front edges** (the ear feature line's smallest and largest depth on the
  row); they land on fixed strip columns (their median fractions over the ear's rows), so the
  ear's edges become straight mosaic columns — the "deformation feature lines" mapped onto
  lines. Beyond the ear's rows these two controls sit on their own columns (the map is linear
  there), reached smoothly over :data:`SMOOTH_ROWS` rows;
* ``t = 1``: the **eye-corner vertical** as that side photo sees it: the depth ``z_c(r)`` of the
  front-facing skin on the plane ``x = x_eye``, the 3D curve the front photo sees as the vertical
  through the eye corner. It lands on the join, so a vertex on it gets the same mosaic column
  from both views.

**Join correction.** Where the fit report has the photos' eye-corner keypoints (front and
side), the side photo is sampled ``delta`` deeper than the mesh at the join: the depth the
side keypoint shows minus the mesh's depth under the front keypoint (:func:`_join_delta`),
fading linearly to 0 at the ear's front edge, so the ear and the back of the head keep their
registration. Without it, a mesh whose eye region sits in front of the person's shows the side
photo's eye just outside the join: a second eye at the temple (FRLL 037: delta −0.10, 41 px).
The uv keep the mesh's depths; the side renders then overlay their photos a little less
exactly near the join (FRLL median side-view PSNR −0.7 to −1 dB, synthetic unchanged).
**Per-row registration** (:func:`_join_profile`) then refines that correction row by row from
the temples to the chin: the depth at which the side photo shows the colour the front photo
shows at the join (a Viterbi path with a prior towards the keypoints' correction). Where the
fitted cheeks lie in front of the person's, the side strip otherwise showed the lips' and
chin's profile next to the join, a "second profile" on the far cheek in three-quarter views
(FRLL 025), and under a fringe the background (pale wedges at FRLL 005's temples).

Between the controls the map t → depth fraction ``(z − z_b)/(z_c − z_b)`` is a **monotone
cubic** (PCHIP) — the smooth variant §2.1 allows instead of piecewise-linear pieces, which
``warp="linear"`` gives (:data:`SIDE_WARPS`; synthetic seeds 3, 5, 7 at 512², worst view
within 0.05 dB of the cubic's; the cubic has no kinks at the ear's edges); beyond
[0, 1] it continues linearly, so each warped image holds sensible content past its join, which
the spline needs. The curves are filled across rows the mesh misses and box-smoothed over
:data:`SMOOTH_ROWS` rows. The warp runs through the Rust piecewise-affine kernel
(:func:`facers.warp_piecewise_affine`) on a grid: nodes every :data:`GRID_ROWS` rows, at
:data:`T_SAMPLES` values of ``t`` inside the strip and every :data:`GRID_COLS` columns outside.

Joins (§2.3)
------------
The three full-width images are joined by :func:`facers.blend.blend_mosaic`; its weights are the
strips with each join ramped linearly over :data:`JOIN_RAMP` of the height, and its levels keep
its reach (≈ ``3 · 2^levels`` px) within the narrowest strip, so the front crop keeps the front
photo's low frequencies. ``Mosaic.plain`` is the hard join (Fig. 4a), the seam reference of
:func:`seam_ratios`. The mosaic's two ends meet at the back of the head (x = 0); there each
strip's outer :data:`BACK_FADE` mixes in the other side photo sampled at the same depths, half
and half at the edge (:func:`_fade_back_seam`), so the back of the head shows no seam (a
feature only one photo has, a mole on the neck, then shows faintly on both sides).

Texture coordinates (eq. 4)
---------------------------
A vertex between the eye corners' x that faces the front camera (its unit normal's z above
:data:`FRONT_MIN_NZ`: not the crown, which the front photo sees edge-on) or, below the brows,
lies in front of the eye-corner curve (under the nose, under the chin: a side strip would clamp
it to its join column, a streak) takes its front-photo column shifted into the front crop —
unless the front photo shows the background there (the fitted mesh wider than the person: the
jaw's underside, the neck; a colour test against each row's border colour, :data:`BG_DISTANCE`);
any other takes the side photo of its half (``x < 0``: ``right``) **through the same warp**: its
depth fraction at its row, inverted through that row's cubic (a table of :data:`T_SAMPLES`
values), clamped to [0, 1] (a vertex behind the back-of-head boundary lands on the strip's outer
edge). The row is the vertex's mosaic row, clamped to the image. Coordinates are normalized to
[0, 1], origin top-left, v down (pixel centres: ``u = (col + 0.5) / W``).

The two ends of the mosaic meet at the back of the head (x = 0, z < 0): a triangle straddling it
would span the whole mosaic. :func:`apply_texture` therefore sets ``face.uv`` to (3N + 1, 2):
the per-vertex uv (rows 0 … N−1) followed by every vertex's uv forced into the right and the
left strip (and the mouth patch's row, below), and ``face.uv_triangles`` (T, 3) indexes it per
corner; a triangle whose corners span more than :data:`MAX_UV_SPAN` of the mosaic's width (it
straddles the back-of-head seam, or the crown where the two strips meet above the front crop)
uses the copies of its centroid's side.

**Inside the mouth** no photo sees the surface (the front photo shows the lips in front of it):
vertices in the front crop, strictly between the mouth corners' x (a margin beyond them painted
the skin folding in at the corners dark, visible from three-quarter views) near the lips and
hidden from the front camera (a z-buffer test, :data:`HIDDEN_TOL`) are inside; triangles with
all corners inside take one extra uv row (``face.uv[3N]``) at a :data:`MOUTH_PATCH`-pixel block
painted below the mesh's lowest row (texels no vertex uses) in the lips' median colour times
:data:`MOUTH_SHADE`, so an open jaw shows a dark mouth, not stretched lips. (On FRLL 001 the
fitted mouth is wider than the person's: thin dark lines then show at the mouth corners even
with the jaw closed.)

``facers.render``, the OBJ writer (``vt`` table, ``f v/vt/vn``) and the .glb writer (vertices
split at the seam) all use the per-corner table.

Measured (``benches/bench_texture.py``; 2 shared cores)
-------------------------------------------------------
* **Time**: the whole stage (:func:`apply_texture`) on FRLL faces at 1350²: median 0.36–0.54 s
  over the four subjects in three runs (0.31–0.56 s, the machine's speed varying; ~60 ms of it
  the light estimate and the choice, ~35 ms the join registration); target < 1 s. The two
  full-width side warps (Rust) take about 25 ms each, the spline 90 ms.
* **Seams** (:func:`seam_ratios`, rows head top to chin, against the photos' own hard join —
  Fig. 4a — also for a de-lit mosaic): synthetic seeds 3, 5, 7 at 512², with and without
  per-view exposure, 0.12–0.22; FRLL 0.12–0.25; target ≤ 1/3. (Against the de-lit photos' hard
  join, ``shading["seam_ratio_vs_delit_plain"]``, up to 0.57: de-lighting already removes most
  of the step, and what the blend leaves, 5–7 grey levels, is 6–12 % below the baked mosaic's.)
* **Faithfulness** (:func:`faithfulness`: renders through each photo's camera with
  :func:`photo_light`, PSNR in the face region: chin to above the brows, in front of the ears):
  synthetic seeds 3, 5, 7 at 512², de-lit, worst view 31.1–33.1 dB (median 32.8; 28.3–31.2
  before the fit's smoothing and eye-corner changes of 2026-12-17); baked 20.2–25.8 (seed 3
  worst).
  With the *ground-truth* mesh and cameras the de-lit mosaic gives 32.8–36.4 dB (baked 20.3–28.2):
  the rest is the fit's. FRLL (baked, inside the fitted silhouette): medians front 18.6, left
  21.5, right 20.1 dB (18.8 / 21.1 / 19.7 before those changes; 21.2 and 20.3 with the
  strips' outer edge at the mesh's back boundary, which reproduced the photos' background
  where the fitted head reaches behind the person's, and showed it as a pale stripe down the
  back of the head: :func:`_back_inset`). There the
  fitted mesh is the limit: it is wider than the person in the front photo (its eye corners
  project 20–40 px outside the photo's, its ears and jaw lie outside the face outline, where
  the front render shows the side photos or the background). The per-row join registration
  took the synthetic median worst view from 29.2 to 29.7 dB and FRLL's silhouette medians
  from 18.6 / 21.2 / 20.3 to 18.8 / 21.2 / 20.3 (front / left / right, before the back inset)
  — and the second profile and the temple wedges out of the FRLL renders, which is what it
  is for.

Tried and dropped
-----------------
* Joining at the photos' own eye-corner keypoints (front and side) instead of the mesh's: the
  front crop narrows and the side strips then show the side photo's eye next to the front
  photo's (worse to look at on FRLL, front PSNR −1 dB).
* The join correction over the whole strip (not faded towards the ear): side views' PSNR down
  by up to 3 dB on FRLL.
* Moving the vertices the side photo cannot see behind the ear (z-buffer test) to the column
  just behind the ear's back edge: the ear's back then shows horizontal streaks (one colour per
  row), worse than the copy of the ear's front it shows otherwise.
* Clamping the strips to the person's silhouette in the side photos (a background test): it
  rarely clamps, slows the stage (full-image colour-distance passes) and lowered the side views'
  PSNR on FRLL by 1–1.5 dB.

Not done: vertices the chosen side photo does not see because something else is in front
(behind the ears) take whatever that photo shows there (the ear) rather than an inpainted
colour; the ears seen from the front are streaked (their rims are edge-on to the side
cameras); de-lighting assumes one white directional light plus ambient and no shadows (no
per-channel exposure: the blend hides those).
"""

from __future__ import annotations

import time
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import minimum_filter1d

from ..blend import blend_mosaic, default_levels
from ..errors import InputError
from ..export import vertex_normals
from ..face import Face
from ..fit.mesh import skin as _skin
from ..warp import warp_piecewise_affine
from .delight import (
    hidden_from_photo,
    shading_choice,
)

__all__ = [
    "SIDE_WARPS",
    "Mosaic",
    "apply_mosaic",
    "build_mosaic",
    "face_rows",
    "pchip",
    "seam_ratios",
    "texture_face",
]

#: Rows over which the per-row control depths are smoothed (box filter).
SMOOTH_ROWS = 31
#: The smallest depth (model units) a side strip spans at any row.
MIN_SPAN = 0.1
#: Samples of the strip parameter t ∈ [0, 1] per row in the warp's tables (and grid columns).
T_SAMPLES = 65
#: Rows between the warp grid's nodes (the per-row map is smooth over SMOOTH_ROWS rows).
GRID_ROWS = 4
#: Columns between the warp grid's nodes outside the strips (linear there).
GRID_COLS = 32
#: RGB distance from a row's background colour below which a photo pixel may be background.
BG_DISTANCE = 24.0
#: Columns at each border of a photo that give each row's background colour.
BG_COLUMNS = 16
#: The fraction of each strip (from its outer edge) over which the back-of-head seam fades.
BACK_FADE = 0.08
#: The smallest z of a vertex's unit normal for the front photo to serve it (between the eye
#: corners; below the brows also any vertex in front of the eye-corner curve). Above 0 so the
#: crown, which the front camera sees edge-on, takes the side photos (no vertical streaks over
#: the top of the head); 0.25 would also move part of the forehead (front PSNR −2 dB).
FRONT_MIN_NZ = 0.15
#: The largest u span of a triangle's corners (a fraction of the mosaic's width) that keeps its
#: own uv; wider ones (the back-of-head seam, the crown between the strips) take the copies of
#: their side. A triangle of the generic mesh spans well under 1 % where its region is
#: continuous.
MAX_UV_SPAN = 0.05
#: Side in pixels of the mouth-inside colour patch painted below the mesh's rows.
MOUTH_PATCH = 16
#: The mouth's inside colour as a fraction of the lips' median colour.
MOUTH_SHADE = 0.35
#: Half-width in pixels of the band each side of a join in :func:`seam_ratios`.
SEAM_BAND = 3
#: Width of the linear ramp of the spline's weights across each join, as a fraction of the
#: height (seam measure at 512², synthetic seeds 3/5/7 with exposure: 0.23–0.32 of the plain
#: join without it, 0.17–0.26 with 0.012; with the per-row join registration, which makes the
#: plain join's step smaller, 0.22–0.34 with 0.012 and 0.12–0.22 with this; PSNR unchanged).
JOIN_RAMP = 0.024
#: The smallest gap between two control fractions (keeps the cubic strictly monotone).
_MIN_GAP = 0.03

_SIDES = (("right", "eye_outer_R", "ear_R"), ("left", "eye_outer_L", "ear_L"))
#: The fit report's keypoint names of the outer eye corners, per side photo.
_FRONT_KEYPOINT = {"right": "right_eye_outer", "left": "left_eye_outer"}
#: The largest distance (model units) between a photo's eye-corner keypoint and the fitted
#: mesh's at which the side warp still trusts the keypoints (beyond: a bad detection).
MAX_KEYPOINT_SHIFT = 0.15


class Mosaic:
    """A mosaic and how to map into it.

    Attributes
    ----------
    image : (H, W, 3) uint8
        The blended mosaic.
    plain : (H, W, 3) uint8
        The same strips joined without blending (the seam reference, Fig. 4a).
    images : list of 3 (H, W, 3) uint8
        The right, front and left images warped into the mosaic frame (full width).
    masks : list of 3 (H, W) bool
        The strips (a partition of unity).
    weights : list of 3 (H, W) float32
        The blend's weights: the strips ramped across each join (:data:`JOIN_RAMP`).
    levels : int
        The spline's pyramid levels (its reach, about ``3 · 2^levels`` px, within the
        narrowest strip).
    w2, w1, w3 : int
        Widths of the right strip, the front crop and the left strip.
    f1, f2 : int
        The front photo's columns of the eye-corner verticals.
    x_eye : dict side -> float
        The eye corners' x (model units).
    zc, zb : dict side -> (H,) float64
        Per mosaic row, the eye-corner-curve and back-of-head depths (model units).
    knots : dict side -> (4,) float64
        The strip parameters t of the control columns: back of head 0, ear back, ear front,
        eye-corner join 1.
    warp : {"cubic", "linear"}
        How the depth fraction runs between the control columns (:data:`SIDE_WARPS`).
    back_inset : dict side -> (H,) float64
        Per row, how far in front of the back boundary the strip's outer edge samples the side
        photo (:func:`_back_inset`).
    fractions : dict side -> (H, 4) float64
        Per row, the depth fractions ``(z − zb) / (zc − zb)`` of the control curves.
    table : dict side -> (H, T_SAMPLES) float64
        Per row, the depth fraction at ``t = linspace(0, 1, T_SAMPLES)`` (the monotone cubic).
    delta : dict side -> (H,) float64
        Per row, the join's depth correction (model units) in that side photo: the photo is
        sampled ``delta`` deeper than the mesh at the join, fading to 0 at the ear's front edge
        (:func:`_join_delta`, then :func:`_join_profile`).
    """

    def __init__(self) -> None:
        self.image: NDArray[np.uint8] = np.zeros((0, 0, 3), np.uint8)
        self.plain: NDArray[np.uint8] = np.zeros((0, 0, 3), np.uint8)
        self.images: list[NDArray[np.uint8]] = []
        self.masks: list[NDArray[np.bool_]] = []
        self.weights: list[NDArray[np.float32]] = []
        self.levels = 0
        self.w2 = self.w1 = self.w3 = self.f1 = self.f2 = 0
        self.x_eye: dict[str, float] = {}
        self.zc: dict[str, NDArray[np.float64]] = {}
        self.zb: dict[str, NDArray[np.float64]] = {}
        self.knots: dict[str, NDArray[np.float64]] = {}
        self.fractions: dict[str, NDArray[np.float64]] = {}
        self.table: dict[str, NDArray[np.float64]] = {}
        self.delta: dict[str, NDArray[np.float64]] = {}
        self.warp: str = "cubic"
        self.back_inset: dict[str, NDArray[np.float64]] = {}


def _fill_smooth(values: NDArray[np.float64], what: str, lower: bool) -> NDArray[np.float64]:
    """Fill rows the mesh misses (nearest), for the back boundary (``lower``) take the running
    min over :data:`SMOOTH_ROWS` rows (a row holds few vertices), then box-smooth."""
    ok = np.isfinite(values)
    if not ok.any():
        raise InputError(f"face: no mesh rows for the {what}")
    idx = np.arange(len(values))
    filled = np.interp(idx, idx[ok], values[ok])
    if lower:
        filled = minimum_filter1d(filled, SMOOTH_ROWS, mode="nearest")
    k = np.ones(SMOOTH_ROWS) / SMOOTH_ROWS
    padded = np.pad(filled, SMOOTH_ROWS // 2, mode="edge")
    out: NDArray[np.float64] = np.convolve(padded, k, mode="valid")
    if lower:
        # the smoothing must not lift the boundary above any row's mesh: a vertex behind it
        # would be clamped onto the strip's edge, a streak across the back of the head
        out = np.minimum(out, filled)
    return out


def _rows_of(face: Face, y: NDArray[np.float64]) -> NDArray[np.float64]:
    p = face.projection
    out: NDArray[np.float64] = p.rows["front"] - p.scale * y
    return out


def _front_edges(face: Face) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The end points (E, 3) and (E, 3) of the edges of the front-facing skin triangles (the
    eyeballs excluded), for :func:`_eye_curve`."""
    v = np.asarray(face.vertices, np.float64)
    t = np.asarray(face.triangles, np.int64)
    t = t[_skin(face)[t].all(axis=1)]
    n_z = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])[:, 2]
    t = t[n_z > 0]
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    return v[e[:, 0]], v[e[:, 1]]


def _eye_curve(
    face: Face, x_eye: float, height: int,
    edges: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> NDArray[np.float64]:  # fmt: skip
    """Per mosaic row, the largest z where the front-facing skin (the eyeballs excluded) crosses
    the plane x = x_eye. Front-facing only: a row may hold a crossing of the back of the head
    and none of the front (the mesh is coarser than the rows), which must not count.
    ``edges``: :func:`_front_edges` of ``face``, if already computed."""
    a, b = _front_edges(face) if edges is None else edges
    da, db = a[:, 0] - x_eye, b[:, 0] - x_eye
    cross = (da * db < 0) | (da == 0)
    a, b, da, db = a[cross], b[cross], da[cross], db[cross]
    lam = np.where(da == db, 0.0, da / np.where(da == db, 1.0, da - db))
    pts = a + lam[:, None] * (b - a)
    rows = np.round(_rows_of(face, pts[:, 1])).astype(np.int64)
    zc = np.full(height, -np.inf)
    keep = (rows >= 0) & (rows < height)
    np.maximum.at(zc, rows[keep], pts[keep, 2])
    zc[~np.isfinite(zc)] = np.nan
    return _fill_smooth(zc, "eye-corner vertical", lower=False)


def _back_curve(face: Face, height: int) -> NDArray[np.float64]:
    v = np.asarray(face.vertices, np.float64)
    rows = np.round(_rows_of(face, v[:, 1])).astype(np.int64)
    zb = np.full(height, np.inf)
    keep = (rows >= 0) & (rows < height)
    np.minimum.at(zb, rows[keep], v[keep, 2])
    zb[~np.isfinite(zb)] = np.nan
    return _fill_smooth(zb, "back-of-head boundary", lower=True)


def _ear_fractions(
    face: Face, line: str, zc: NDArray[np.float64], zb: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per row, the depth fractions of the ear's back and front edge (the ear feature line's
    smallest and largest z on that row, the closed polyline densified); NaN on rows the ear
    does not reach."""
    height = len(zc)
    pts = np.asarray(face.vertices, np.float64)[np.asarray(face.feature_lines[line])]
    nxt = np.roll(pts, -1, axis=0)
    lam = np.linspace(0.0, 1.0, 8, endpoint=False)
    dense = (pts[:, None, :] + lam[None, :, None] * (nxt - pts)[:, None, :]).reshape(-1, 3)
    rows = np.round(_rows_of(face, dense[:, 1])).astype(np.int64)
    keep = (rows >= 0) & (rows < height)
    lo, hi = np.full(height, np.inf), np.full(height, -np.inf)
    np.minimum.at(lo, rows[keep], dense[keep, 2])
    np.maximum.at(hi, rows[keep], dense[keep, 2])
    span = zc - zb
    out = [np.where(np.isfinite(z), (z - zb) / span, np.nan) for z in (lo, hi)]
    return out[0], out[1]


def _controls(
    face: Face, line: str, zc: NDArray[np.float64], zb: NDArray[np.float64]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The control columns of a side strip: knots t (4,) and per-row fractions (H, 4).

    Back of head (t = 0), the ear's back and front edges, the eye-corner join (t = 1). The ear
    edges land on the strip's columns ``t`` = their median fraction over the rows, so the
    ear's edges become straight columns of the mosaic (the "deformation feature lines" of
    §2.1); the map between the controls is a monotone cubic (PCHIP), the smooth variant §2.1
    allows instead of piecewise-linear pieces."""
    raw_back, raw_front = _ear_fractions(face, line, zc, zb)
    ok = np.isfinite(raw_back) & np.isfinite(raw_front)
    if not ok.any():
        raise InputError(f"face: the ear line {line} lies on no row of the photos")
    t_back = float(np.clip(np.median(raw_back[ok]), _MIN_GAP, 1.0 - 2 * _MIN_GAP))
    t_front = float(np.clip(np.median(raw_front[ok]), t_back + _MIN_GAP, 1.0 - _MIN_GAP))
    # beyond the ear's rows the controls sit on their own columns (the map there is linear),
    # reached smoothly: holding the ear's fractions there would squeeze or stretch the strip
    # at the crown and the neck, where the ear's depth means nothing
    f_back = _fill_smooth(np.where(ok, raw_back, t_back), f"ear line {line}", lower=False)
    f_front = _fill_smooth(np.where(ok, raw_front, t_front), f"ear line {line}", lower=False)
    f_back = np.clip(f_back, _MIN_GAP, 1.0 - 2 * _MIN_GAP)
    f_front = np.clip(f_front, f_back + _MIN_GAP, 1.0 - _MIN_GAP)
    fr = np.stack([np.zeros_like(zc), f_back, f_front, np.ones_like(zc)], axis=1)
    return np.array([0.0, t_back, t_front, 1.0]), fr


def pchip(x: Any, y: Any, at: Any) -> NDArray[np.float64]:
    """Monotone piecewise-cubic Hermite interpolation (Fritsch–Carlson, the slopes and end
    conditions of ``scipy.interpolate.PchipInterpolator``) of every row of ``y`` (R, K) on
    increasing knots ``x`` (K,), evaluated at ``at`` (n,) inside [x0, x_{K−1}] → (R, n).

    Here rather than scipy's: ``scipy.interpolate`` takes 0.3 s to import, a share of every
    ``facers fit``."""
    xk = np.asarray(x, np.float64)
    yk = np.atleast_2d(np.asarray(y, np.float64))
    q = np.asarray(at, np.float64)
    h = np.diff(xk)  # (K-1,)
    m = np.diff(yk, axis=1) / h  # (R, K-1) secant slopes
    d = np.zeros_like(yk)
    # interior: weighted harmonic mean of the neighbouring secants, 0 at a local extremum
    w1 = 2.0 * h[1:] + h[:-1]
    w2 = h[1:] + 2.0 * h[:-1]
    a, b = m[:, :-1], m[:, 1:]
    same = (np.sign(a) == np.sign(b)) & (a != 0) & (b != 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = (w1 / a + w2 / b) / (w1 + w2)
        d[:, 1:-1] = np.where(same, 1.0 / np.where(same, inv, 1.0), 0.0)

    def edge(h0: float, h1: float, m0: NDArray[np.float64], m1: NDArray[np.float64]) -> Any:
        e = ((2.0 * h0 + h1) * m0 - h0 * m1) / (h0 + h1)
        e = np.where(np.sign(e) != np.sign(m0), 0.0, e)
        return np.where((np.sign(m0) != np.sign(m1)) & (np.abs(e) > 3.0 * np.abs(m0)), 3 * m0, e)

    if len(xk) > 2:
        d[:, 0] = edge(h[0], h[1], m[:, 0], m[:, 1])
        d[:, -1] = edge(h[-1], h[-2], m[:, -1], m[:, -2])
    else:  # two knots: the line
        d[:, 0] = d[:, -1] = m[:, 0]
    i = np.clip(np.searchsorted(xk, q, side="right") - 1, 0, len(xk) - 2)
    hh = h[i]
    s = (q - xk[i]) / hh
    s2, s3 = s * s, s * s * s
    out: NDArray[np.float64] = (
        (2 * s3 - 3 * s2 + 1) * yk[:, i] + (s3 - 2 * s2 + s) * hh * d[:, i]
        + (-2 * s3 + 3 * s2) * yk[:, i + 1] + (s3 - s2) * hh * d[:, i + 1]
    )  # fmt: skip
    return out


#: The side warps' maps between the control columns: ``"cubic"`` (the default), the monotone
#: cubic (the smoother variant §2.1 allows), or ``"linear"``, the paper's piecewise-linear
#: horizontal stretch.
SIDE_WARPS = ("cubic", "linear")


def _piecewise_linear(x: Any, y: Any, at: Any) -> NDArray[np.float64]:
    """(H, n) the piecewise-linear interpolant through knots ``x`` (K,) increasing and values
    ``y`` (H, K), one per row, at ``at`` (n,) within [x[0], x[-1]]."""
    xs = np.asarray(x, np.float64)
    ys = np.asarray(y, np.float64)
    a = np.asarray(at, np.float64)
    j = np.clip(np.searchsorted(xs, a, side="right") - 1, 0, len(xs) - 2)
    lam = (a - xs[j]) / (xs[j + 1] - xs[j])
    out: NDArray[np.float64] = ys[:, j] * (1.0 - lam) + ys[:, j + 1] * lam
    return out


def _fraction_at(m: Mosaic, side: str, t: NDArray[np.float64]) -> NDArray[np.float64]:
    """(H, len(t)) depth fraction at strip parameters ``t`` per row: the map of ``m.warp``
    (:data:`SIDE_WARPS`) inside [0, 1], continued linearly (slope 1) outside it."""
    inside = np.clip(t, 0.0, 1.0)
    interp = _piecewise_linear if m.warp == "linear" else pchip
    out: NDArray[np.float64] = interp(m.knots[side], m.fractions[side], inside) + (t - inside)
    return out


def _t_of_fraction(
    m: Mosaic, side: str, rows: NDArray[np.int64], frac: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Invert the per-row cubic: the strip parameter t of depth fractions ``frac`` (clamped to
    [0, 1]) on mosaic rows ``rows`` (one per value), by linear interpolation in the row's
    table."""
    table = m.table[side]
    k = table.shape[1]
    f = np.clip(frac, 0.0, 1.0)
    # one sorted key per (row, sample): rows are 4 apart, fractions lie in [0, 1]
    keys = (4.0 * np.arange(len(table))[:, None] + table).reshape(-1)
    q = 4.0 * rows + f
    j = np.clip(np.searchsorted(keys, q, side="right") - 1, rows * k, rows * k + k - 2)
    f0, f1 = keys[j] - 4.0 * rows, keys[j + 1] - 4.0 * rows
    lam = np.clip((f - f0) / np.maximum(f1 - f0, 1e-12), 0.0, 1.0)
    out: NDArray[np.float64] = ((j - rows * k) + lam) / (k - 1)
    return out


def _strip_t(m: Mosaic, side: str, cols: NDArray[np.float64]) -> NDArray[np.float64]:
    """The strip parameter t (0 at the back-of-head edge, 1 at the join) of mosaic columns."""
    if side == "right":
        out: NDArray[np.float64] = cols / m.w2
    else:
        out = 1.0 - (cols - (m.w2 + m.w1)) / m.w3
    return out


def _keypoint(face: Face, view: str, name: str) -> NDArray[np.float64] | None:
    """A keypoint of the fit report in normalized pixels (col, row), or None."""
    try:
        point = face.report["keypoints"][view][name]["point"]
        xy = np.asarray(point, np.float64).reshape(1, 2)
    except (KeyError, TypeError, ValueError):
        return None
    if not np.isfinite(xy).all():
        return None
    out: NDArray[np.float64] = face.projection.transforms[view].apply(xy)[0]
    return out


def _join_delta(
    face: Face, m: Mosaic, side: str, mesh_name: str,
    edges: tuple[NDArray[np.float64], NDArray[np.float64]] | None = None,
) -> float:  # fmt: skip
    """How much deeper (negative: further back) the side photo shows the join than the mesh.

    The photos' eye corners (the fit report's front and side keypoints) pin one point of the
    person: the front keypoint's x on the mesh's eye-corner depth profile at its row should be
    the depth the side keypoint shows; their difference is how far the mesh's depths are off
    near the eye. 0 without keypoints or when one is more than :data:`MAX_KEYPOINT_SHIFT`
    from the mesh's; limited so the warp stays monotone."""
    p = face.projection
    s = p.scale
    height = len(m.zc[side])
    v = np.asarray(face.vertices, np.float64)[face.landmarks[mesh_name]]
    kf, ks = _keypoint(face, "front", _FRONT_KEYPOINT[side]), _keypoint(face, side, "eye_corner")
    if kf is None or ks is None:
        return 0.0
    x = (kf[0] - p.cols["front"]) / s
    row = int(np.clip(round(float(kf[1])), 0, height - 1))
    z_side = (ks[0] - p.cols[side]) / s if side == "right" else (p.cols[side] - ks[0]) / s
    if abs(x - v[0]) > MAX_KEYPOINT_SHIFT or abs(z_side - v[2]) > MAX_KEYPOINT_SHIFT:
        return 0.0
    z_mesh = float(_eye_curve(face, float(x), height, edges)[row])
    # the corrected depth must still grow with t between the ear's front edge and the join
    room = 0.5 * (1.0 - m.fractions[side][row, 2]) * (m.zc[side][row] - m.zb[side][row])
    return float(np.clip(z_side - z_mesh, -room, MAX_KEYPOINT_SHIFT))


#: The side warps' outer edge samples the person's back silhouette in the side photo
#: (:func:`_back_inset`) this far inside it, as a fraction of the photo's height, ...
BACK_MARGIN = 0.008
#: ... searching up to this far (model units, and at most half the strip's depth) in front of
#: the mesh's back boundary.
BACK_SEARCH = 0.25


def _back_inset(face: Face, m: Mosaic, side: str) -> NDArray[np.float64]:
    """Per mosaic row, how far (model units) in front of the mesh's back boundary the side
    photo ``side`` shows the person (:func:`_on_background`), plus :data:`BACK_MARGIN`; 0 on
    rows where it shows none within :data:`BACK_SEARCH`. Where the fitted head reaches behind
    the person's (hair volume, a flat-backed generic) or at the anti-aliased silhouette, the
    strip's outer edge otherwise shows the background: a pale stripe down the back of the head
    where the two ends meet (FRLL at 1350²: the outer 8 columns 20–40 grey levels paler than
    the hair; synthetic at 512²: 150 against 30)."""
    p, s = face.projection, face.projection.scale
    height = len(m.zb[side])
    steps = np.linspace(0.0, 1.0, 41)
    span = np.minimum(BACK_SEARCH, 0.5 * (m.zc[side] - m.zb[side]))
    z = m.zb[side][:, None] + steps[None, :] * span[:, None]
    cols = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
    srow = np.arange(height) + (p.rows[side] - p.rows["front"])
    pts = np.stack([cols.ravel(), np.repeat(srow, len(steps))], axis=1)
    bg = _on_background(face, side, pts).reshape(height, len(steps))
    person = ~bg
    first = np.argmax(person, axis=1)
    inset = np.where(
        person.any(axis=1), steps[first] * span + BACK_MARGIN * face.photos[side].shape[0] / s, 0.0
    )
    half = SMOOTH_ROWS // 2
    out: NDArray[np.float64] = np.convolve(
        np.pad(inset, half, mode="edge"), np.ones(SMOOTH_ROWS) / SMOOTH_ROWS, "valid"
    )
    return out


#: The per-row join registration (:func:`_join_profile`) searches the side photo from this far
#: behind the mesh's join depth to :data:`JOIN_AHEAD` in front of it (model units), ...
JOIN_BEHIND = 0.15
JOIN_AHEAD = 0.02
#: ... in this many steps, ...
JOIN_STEPS = 45
#: ... on the rows from this far above the inner brows (model units: the temples, under the
#: fringe) down to the chin; ...
JOIN_ABOVE_BROWS = 0.35
#: ... paying this much per 0.01 model units away from the keypoints' correction (the prior)
#: and this much per step between neighbouring rows (in units of the colour cost: summed
#: |log ratio| over the channels) ...
JOIN_PRIOR = 0.02
JOIN_SMOOTH = 0.05
#: ... and smoothing the result over this many rows (a box filter).
JOIN_SMOOTH_ROWS = 31


def _join_profile(
    face: Face, m: Mosaic, side: str, d0: float, photos: dict[str, NDArray[np.uint8]]
) -> NDArray[np.float64]:
    """Per row, the depth correction at the join (:attr:`Mosaic.delta`): where the side photo,
    sampled at that depth, shows the colour the front photo shows at the join.

    Both views see the same skin at the join, the vertical through the eye corner; where the
    fitted mesh puts it too far forward (the generic's cheeks are flat: at the mouth and chin
    rows of FRLL 025 its join depth lies in front of the person's cheek), the side photo there
    shows the lips' and chin's profile, which three-quarter renders then show a second time on
    the far cheek; under a fringe it shows the background (pale wedges at FRLL 005's temples).
    For each row from :data:`JOIN_ABOVE_BROWS` above the brows to the chin, the candidates from
    :data:`JOIN_BEHIND` behind to :data:`JOIN_AHEAD` in front of the mesh's join depth are
    compared by colour (5 × 5 box means; per channel |log ratio| less its median over the rows
    at the keypoints' correction ``d0``: the exposures differ), with a prior towards ``d0``
    and a smoothness cost between rows (:data:`JOIN_PRIOR`, :data:`JOIN_SMOOTH`; a Viterbi
    path), then box-smoothed (:data:`JOIN_SMOOTH_ROWS`). Other rows keep ``d0``. Measured:
    the second profile and the wedges gone from the FRLL three-quarter renders; PSNR through
    the photos' cameras within ±0.7 dB (FRLL) and ±0.7 dB (synthetic) of ``d0`` alone."""
    height = len(m.zc[side])
    out = np.full(height, d0, np.float64)
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    top = max(v[lm["brow_inner_L"], 1], v[lm["brow_inner_R"], 1]) + JOIN_ABOVE_BROWS
    r0, r1 = (round(float(r)) for r in _rows_of(face, np.array([top, v[lm["chin"], 1]])))
    rows = np.arange(max(r0, 0), min(r1, height - 1))
    if len(rows) < 2:
        return out
    p, s = face.projection, face.projection.scale
    front, photo = photos["front"], photos[side]
    jc = int(np.clip(m.f1 if side == "right" else m.f2, 0, front.shape[1] - 1))
    ref = cv2.blur(front[:, max(jc - 2, 0) : jc + 3].astype(np.float32), (5, 5))
    f = ref[rows, min(2, jc)]  # (R, 3)
    deltas = np.linspace(-JOIN_BEHIND, JOIN_AHEAD, JOIN_STEPS)
    z = m.zc[side][rows, None] + deltas[None, :]
    cols = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
    c_lo = int(np.clip(np.floor(cols.min()) - 3, 0, photo.shape[1] - 1))
    c_hi = int(np.clip(np.ceil(cols.max()) + 4, c_lo + 1, photo.shape[1]))
    srow = np.clip(np.round(rows + (p.rows[side] - p.rows["front"])), 0, photo.shape[0] - 1)
    r_lo, r_hi = int(srow.min()), int(srow.max())
    band = photo[max(r_lo - 3, 0) : r_hi + 4, c_lo:c_hi].astype(np.float32)
    box = cv2.blur(band, (5, 5))
    ri = (srow - max(r_lo - 3, 0)).astype(np.int64)
    ci = np.clip(np.round(cols) - c_lo, 0, box.shape[1] - 1).astype(np.int64)
    sample = box[ri[:, None], ci]  # (R, K, 3)
    log_ratio = np.log(sample + 8.0) - np.log(f[:, None, :] + 8.0)
    k0 = int(np.argmin(np.abs(deltas - d0)))
    gain = np.median(log_ratio[:, k0, :], axis=0)
    cost = np.abs(log_ratio - gain).sum(axis=2)
    cost += JOIN_PRIOR * np.abs(deltas - d0)[None, :] / 0.01
    k = len(deltas)
    jump = JOIN_SMOOTH * np.abs(np.arange(k)[:, None] - np.arange(k)[None, :])
    acc = cost[0].copy()
    back = np.zeros((len(rows), k), np.int64)
    for i in range(1, len(rows)):
        total = acc[:, None] + jump
        back[i] = np.argmin(total, axis=0)
        acc = total[back[i], np.arange(k)] + cost[i]
    path = np.empty(len(rows), np.int64)
    path[-1] = int(np.argmin(acc))
    for i in range(len(rows) - 1, 0, -1):
        path[i - 1] = back[i, path[i]]
    out[rows] = deltas[path]
    half = JOIN_SMOOTH_ROWS // 2
    smoothed: NDArray[np.float64] = np.convolve(
        np.pad(out, half, mode="edge"), np.ones(JOIN_SMOOTH_ROWS) / JOIN_SMOOTH_ROWS, "valid"
    )
    return smoothed


def _warp_side(
    face: Face, m: Mosaic, side: str, total: int, view: str | None = None,
    span: tuple[float, float] | None = None, photos: dict[str, NDArray[np.uint8]] | None = None,
) -> NDArray[np.uint8]:  # fmt: skip
    """The side photo warped into the mosaic frame (full width), row by row, through the Rust
    piecewise-affine kernel on a grid: nodes every :data:`GRID_ROWS` rows, at the cubic's
    table columns inside the strip and every :data:`GRID_COLS` columns beyond it.

    ``view`` samples another photo (its own projection) through ``side``'s strip geometry;
    ``span`` (the grid's first and last column, pixel edges) limits the output to the whole
    mosaic columns inside it (its column 0 is the mosaic's ``round(span[0] + 0.5)``);
    ``photos`` replaces ``face.photos`` as the images sampled (the de-lit ones)."""
    view = side if view is None else view
    height = m.image.shape[0] if m.image.size else face.photos["front"].shape[0]
    p = face.projection
    s = p.scale
    w = m.w2 if side == "right" else m.w3
    lo = 0.0 if side == "right" else float(m.w2 + m.w1)
    c0, c1 = (-0.5, total - 0.5) if span is None else span
    inside = lo + np.linspace(0.0, 1.0, T_SAMPLES) * w
    extra = np.arange(c0, c1, GRID_COLS, dtype=np.float64)
    cols = np.unique(np.concatenate([inside, extra, [c0, c1]]))
    cols = cols[(cols >= c0) & (cols <= c1)]
    rows = np.unique(np.concatenate([np.arange(0, height, GRID_ROWS), [-0.5, height - 0.5]]))
    ri = np.clip(np.round(rows), 0, height - 1).astype(np.int64)
    frac = _fraction_at(m, side, _strip_t(m, side, cols))[ri]  # (R, C)
    zc, zb = m.zc[side][ri, None], m.zb[side][ri, None]
    # the join's depth correction, fading from the join (all of it, and beyond) to the ear's
    # front edge (none, and behind): the ear and the back of the head keep their registration;
    # the mesh's depths stay for the uv
    f_ear = m.fractions[side][ri, 2][:, None]
    fade = np.clip((frac - f_ear) / (1.0 - f_ear), 0.0, 1.0)
    # per row, a correction towards the back may take at most half the depth between the ear
    # and the join (the map stays monotone where the strip is shallow, near the crown)
    d = np.asarray(m.delta[side], np.float64)
    d = d[ri, None] if d.ndim else d
    delta = np.maximum(d, -0.5 * (1.0 - f_ear) * (zc - zb)) if view == side else 0.0
    # the outer edge samples the side photo inside the person's back silhouette (_back_inset),
    # fading to none at the ear's back edge (the uv keep the mesh's depths)
    f_back = np.maximum(m.fractions[side][ri, 1][:, None], 1e-6)
    inset = m.back_inset[side][ri, None] * np.clip(1.0 - frac / f_back, 0.0, 1.0)
    z = zb + frac * (zc - zb) + delta * fade + inset
    sx = p.cols[view] + s * z if view == "right" else p.cols[view] - s * z
    sy = np.broadcast_to(rows[:, None] + (p.rows[view] - p.rows["front"]), sx.shape)
    # the output starts at the span's first whole column (the full mosaic width without span)
    first = 0 if span is None else max(0, int(np.floor(c0 + 0.5)))
    width = total if span is None else min(total, int(np.floor(c1 + 0.5))) - first
    dx, dy = np.meshgrid(cols - first, rows)
    src = np.stack([sx.ravel(), sy.ravel()], axis=1)
    dst = np.stack([dx.ravel(), dy.ravel()], axis=1)
    nr, nc = len(rows), len(cols)
    a = (np.arange(nr - 1)[:, None] * nc + np.arange(nc - 1)[None, :]).ravel()
    tris = np.concatenate(
        [np.stack([a, a + 1, a + nc + 1], 1), np.stack([a, a + nc + 1, a + nc], 1)]
    )
    out: NDArray[np.uint8] = warp_piecewise_affine(
        (face.photos if photos is None else photos)[view], src, dst, tris, out_size=(width, height)
    )
    return out


def _fade_back_seam(
    face: Face, m: Mosaic, images: dict[str, NDArray[np.uint8]],
    photos: dict[str, NDArray[np.uint8]] | None = None,
) -> None:  # fmt: skip
    """Cross-fade the two strips' outer ends, where the mosaic's ends meet at the back of the
    head (x = 0): over the first :data:`BACK_FADE` of each strip (from its outer edge) the
    other side photo, sampled at the same depths, is mixed in, half-and-half at the edge, so
    both ends show the same colours there and the back of the head has no seam. In place."""
    total = m.w2 + m.w1 + m.w3
    for side, other in (("right", "left"), ("left", "right")):
        w = m.w2 if side == "right" else m.w3
        k = max(1, round(BACK_FADE * w))
        span = (-0.5, k + 0.5) if side == "right" else (total - k - 1.5, total - 0.5)
        mixed = _warp_side(face, m, side, total, view=other, span=span, photos=photos)
        cols = np.arange(k) if side == "right" else np.arange(total - k, total)
        first = max(0, int(np.floor(span[0] + 0.5)))
        t = _strip_t(m, side, cols.astype(np.float64))
        own = 0.5 + 0.5 * np.clip(t / BACK_FADE, 0.0, 1.0)
        img = images[side]
        other_px = mixed[:, cols - first]
        blend = own[None, :, None] * img[:, cols] + (1.0 - own[None, :, None]) * other_px
        img[:, cols] = np.clip(np.round(blend), 0, 255).astype(np.uint8)


def build_mosaic(
    face: Face, *, blend: bool = True, photos: dict[str, NDArray[np.uint8]] | None = None,
    warp: str = "cubic",
) -> Mosaic:  # fmt: skip
    """The mosaic of ``face`` (module docstring), blended and plain.

    Parameters
    ----------
    face : Face
    blend : bool, default True
        Also blend the joins (else ``image`` is the plain mosaic).
    photos : dict of view -> (H, W, 3) uint8, optional
        The images to sample instead of ``face.photos`` (same sizes): the de-lit photos
        (:func:`delit_photos`). The geometry always comes from ``face``.
    warp : {"cubic", "linear"}
        The side warps' map between the control columns (:data:`SIDE_WARPS`).

    Raises
    ------
    InputError
        The normalized photos differ in size, an eye corner (or the eye-corner curve as a side
        photo sees it) falls outside its photo, or the strips would be empty.
    """
    if warp not in SIDE_WARPS:
        raise InputError(f"warp: expected one of {', '.join(SIDE_WARPS)}, got {warp!r}")
    sizes = {view: face.photos[view].shape for view in ("front", "left", "right")}
    if len({sz[:2] for sz in sizes.values()}) != 1:
        got = ", ".join(f"{k} {sz[1]} x {sz[0]}" for k, sz in sizes.items())
        raise InputError(f"face.photos: the normalized photos must have one size, got {got}")
    src = face.photos if photos is None else photos
    front = src["front"]
    height, width = front.shape[:2]
    p = face.projection
    s = p.scale
    m = Mosaic()
    m.warp = warp
    v = np.asarray(face.vertices, np.float64)
    for side, name, _ in _SIDES:
        m.x_eye[side] = float(v[face.landmarks[name], 0])
    c_r = p.cols["front"] + s * m.x_eye["right"]
    c_l = p.cols["front"] + s * m.x_eye["left"]
    for name, c in (("eye_outer_R", c_r), ("eye_outer_L", c_l)):
        if not 0 <= c <= width - 1:
            raise InputError(
                f"face: the eye corner {name} projects to column {c:.1f}, outside the front "
                f"photo (0 … {width - 1})"
            )
    m.f1, m.f2 = round(c_r), round(c_l)
    m.w1 = m.f2 - m.f1
    if m.w1 < 2:
        raise InputError(f"face: the eye corners are {m.w1} px apart in the front photo")
    zb = _back_curve(face, height)
    eye_row = round(float(_rows_of(face, v[face.landmarks["eye_outer_R"]][None, 1])[0]))
    eye_row = min(max(eye_row, 0), height - 1)
    edges = _front_edges(face)
    for side, name, ear in _SIDES:
        m.zc[side] = _eye_curve(face, m.x_eye[side], height, edges)
        # near the top of the head the two curves come close (or cross, after filling): keep
        # the strip at least MIN_SPAN deep there
        m.zb[side] = np.minimum(zb, m.zc[side] - MIN_SPAN)
        # the eye-corner curve must be inside the side photo at the face's rows
        z = m.zc[side][eye_row]
        c = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
        side_w = face.photos[side].shape[1]
        if not 0 <= c <= side_w - 1:
            raise InputError(
                f"face: the eye corner projects to column {c:.1f}, outside the {side} photo "
                f"(0 … {side_w - 1})"
            )
        m.knots[side], m.fractions[side] = _controls(face, ear, m.zc[side], m.zb[side])
        m.delta[side] = _join_profile(face, m, side, _join_delta(face, m, side, name, edges), src)
        m.back_inset[side] = _back_inset(face, m, side)
        m.table[side] = _fraction_at(m, side, np.linspace(0.0, 1.0, T_SAMPLES))
    # strip widths: the widest row's depth span at the photos' scale (about one texel per
    # photo pixel there)
    m.w2 = max(2, round(s * float(np.max(m.zc["right"] - m.zb["right"]))))
    m.w3 = max(2, round(s * float(np.max(m.zc["left"] - m.zb["left"]))))
    total = m.w2 + m.w1 + m.w3
    images: dict[str, NDArray[np.uint8]] = {}
    # the front crop is the photo itself; beyond it the edge columns repeat
    src_cols = np.clip(np.arange(total) - m.w2 + m.f1, 0, width - 1)
    images["front"] = np.ascontiguousarray(front[:, src_cols])
    for side in ("right", "left"):
        images[side] = _warp_side(face, m, side, total, photos=photos)
    _fade_back_seam(face, m, images, photos)
    strip = np.zeros(total, np.int64)
    strip[m.w2 : m.w2 + m.w1] = 1
    strip[m.w2 + m.w1 :] = 2
    m.images = [images["right"], images["front"], images["left"]]
    m.masks = [np.broadcast_to(strip[None, :] == k, (height, total)) for k in range(3)]
    # the spline reaches about 3 · 2^levels px from a join: keep that within the narrowest
    # strip, so the front crop keeps the front photo's low frequencies (measured on synthetic
    # seed 5 at 512²: worst view 24.5 dB with OpenCV-style default levels, 25.7 with these)
    narrowest = min(m.w1, m.w2, m.w3)
    m.levels = int(
        np.clip(np.floor(np.log2(max(narrowest, 6) / 3.0)), 1, default_levels(height, total))
    )
    # the spline's weights: the strips with each join ramped linearly over JOIN_RAMP of the
    # height (the finest band would otherwise switch within one pixel)
    ramp = max(1.0, JOIN_RAMP * height)
    mid = np.arange(total) + 0.5
    a = np.clip((mid - m.w2) / ramp + 0.5, 0.0, 1.0)  # 0: right image, 1: front
    b = np.clip((mid - (m.w2 + m.w1)) / ramp + 0.5, 0.0, 1.0)  # 1: left image
    m.weights = [
        np.broadcast_to(w[None, :].astype(np.float32), (height, total)) for w in (1 - a, a - b, b)
    ]
    plain = images["front"].copy()
    plain[:, : m.w2] = images["right"][:, : m.w2]
    plain[:, m.w2 + m.w1 :] = images["left"][:, m.w2 + m.w1 :]
    m.plain = plain
    if blend:
        m.image = np.asarray(
            blend_mosaic(m.images, m.weights, levels=m.levels, out_dtype=np.uint8), np.uint8
        )
    else:
        m.image = m.plain
    return m


def _on_background(face: Face, view: str, px: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Which of the normalized-photo pixels ``px`` (n, 2) (col, row) show the background.

    Background: the pixels within :data:`BG_DISTANCE` of their row's background colour (the
    median of the photo's :data:`BG_COLUMNS` outermost columns on both sides, smoothed over
    rows) that connect to the left or right border — so the whites of the eyes or a white
    collar inside the person do not count. Computed on the photo shrunk to about 360 rows."""
    photo = face.photos[view]
    h, w = photo.shape[:2]
    k = max(1, h // 360)
    small = cv2.resize(photo, (max(1, w // k), max(1, h // k)), interpolation=cv2.INTER_AREA)
    sh, sw = small.shape[:2]
    cols = max(1, BG_COLUMNS // k)
    border = np.concatenate([small[:, :cols], small[:, sw - cols :]], axis=1)
    bg = cv2.blur(np.median(border, axis=1).astype(np.float32)[:, None, :], (1, 9))
    near = (np.linalg.norm(small.astype(np.float32) - bg, axis=2) < BG_DISTANCE).astype(np.uint8)
    _, labels = cv2.connectedComponents(near, connectivity=4)
    edge = np.unique(np.concatenate([labels[:, 0], labels[:, -1]]))
    mask = np.isin(labels, edge[edge > 0])
    c = np.clip(np.round((px[:, 0] + 0.5) / k - 0.5), 0, sw - 1).astype(np.int64)
    r = np.clip(np.round((px[:, 1] + 0.5) / k - 0.5), 0, sh - 1).astype(np.int64)
    out: NDArray[np.bool_] = mask[r, c]
    return out


def _uv_pixels(
    face: Face, m: Mosaic, force: str | None = None, normals: NDArray[np.float32] | None = None
) -> NDArray[np.float64]:
    """(N, 2) mosaic pixel (col, row) of every vertex; ``force`` = "right"/"left" puts every
    vertex in that strip. ``normals``: the model-frame vertex normals, if already known."""
    v = np.asarray(face.vertices, np.float64)
    p = face.projection
    height = m.image.shape[0]
    rows = np.clip(_rows_of(face, v[:, 1]), 0, height - 1)
    ri = np.round(rows).astype(np.int64)
    out = np.empty((len(v), 2))
    out[:, 1] = rows
    side_r = v[:, 0] < 0 if force is None else np.full(len(v), force == "right")
    col = np.empty(len(v))
    in_front = np.zeros(len(v), bool)
    for side, sel in (("right", side_r), ("left", ~side_r)):
        zc, zb = m.zc[side][ri[sel]], m.zb[side][ri[sel]]
        frac = (v[sel, 2] - zb) / (zc - zb)
        t = _t_of_fraction(m, side, ri[sel], frac)  # eq. 4 carried through the side warp
        col[sel] = t * m.w2 if side == "right" else m.w2 + m.w1 + (1.0 - t) * m.w3
        in_front[sel] = frac > 1.0
    if force is None:
        between = (v[:, 0] >= m.x_eye["right"]) & (v[:, 0] <= m.x_eye["left"])
        # between the eye corners the front photo serves every vertex facing it and every
        # vertex in front of the eye-corner curve (under the nose and chin): a side strip
        # would clamp those to its join column, a streak
        if normals is None:
            normals = vertex_normals(face.vertices, face.triangles)
        n_z = normals[:, 2]
        below_brows = v[:, 1] < max(
            v[face.landmarks[k], 1] for k in ("brow_inner_L", "brow_inner_R")
        )
        # the crown is seen edge-on by the front camera: there the side photos serve (the
        # front photo would streak its top rows, background included, over the head)
        front = between & ((n_z > FRONT_MIN_NZ) | (in_front & below_brows))
        photo_col = p.cols["front"] + p.scale * v[:, 0]
        # where the fitted mesh is wider than the person (the jaw's underside, the neck), the
        # front photo shows the background: those take their side photo instead
        front &= ~_on_background(face, "front", np.stack([photo_col, rows], axis=1))
        fcol = photo_col - m.f1 + m.w2
        col = np.where(front, fcol, col)
    out[:, 0] = np.clip(col, 0, m.image.shape[1] - 1)
    return out


def _normalize(px: NDArray[np.float64], m: Mosaic) -> NDArray[np.float32]:
    h, w = m.image.shape[:2]
    return np.stack([(px[:, 0] + 0.5) / w, (px[:, 1] + 0.5) / h], axis=1).astype(np.float32)


def seam_ratios(
    m: Mosaic, rows: slice | None = None, plain: NDArray[np.uint8] | None = None
) -> dict[str, float]:
    """The seam figure at each join (issue 5, Fig. 4a): the mean absolute colour difference
    between the means of the :data:`SEAM_BAND` columns either side of the join, in the blended
    mosaic over the plain one (0: no jump left; 1: the plain join's).

    Parameters
    ----------
    m : Mosaic
    rows : slice, optional
        Rows to measure (default: all).
    plain : (H, W, 3) uint8, optional
        The plain join to compare with instead of ``m.plain`` (at least around the joins): for
        a de-lit mosaic, the photos' own plain join (:func:`_photos_plain_join`).
    """
    sel = slice(None) if rows is None else rows
    out = {}
    for side, j in (("right", m.w2), ("left", m.w2 + m.w1)):
        jumps = []
        for img in (m.image, m.plain if plain is None else plain):
            x = img[sel, j - SEAM_BAND : j + SEAM_BAND].astype(np.float64)
            a, b = x[:, :SEAM_BAND].mean(axis=1), x[:, SEAM_BAND:].mean(axis=1)
            jumps.append(float(np.abs(a - b).mean()))
        out[side] = jumps[0] / max(jumps[1], 1e-9)
    return out


def _photos_plain_join(face: Face, m: Mosaic) -> NDArray[np.uint8]:
    """``m.plain`` with the :data:`SEAM_BAND` columns each side of both joins taken from the
    photos as given (the front photo, the side photos warped): the hard join of Fig. 4a that
    :func:`seam_ratios` compares a de-lit mosaic with."""
    out: NDArray[np.uint8] = np.array(m.plain, dtype=np.uint8)
    total = m.w2 + m.w1 + m.w3
    front = face.photos["front"]
    for side, j in (("right", m.w2), ("left", m.w2 + m.w1)):
        cols = np.arange(j - SEAM_BAND, j + SEAM_BAND)
        in_crop = (cols >= m.w2) & (cols < m.w2 + m.w1)
        fc = cols[in_crop]
        out[:, fc] = front[:, np.clip(fc - m.w2 + m.f1, 0, front.shape[1] - 1)]
        sc = cols[~in_crop]
        span = (float(sc.min()) - 0.5, float(sc.max()) + 0.5)
        warped = _warp_side(face, m, side, total, span=span)
        first = max(0, int(np.floor(span[0] + 0.5)))
        out[:, sc] = warped[:, sc - first]
    return out


def face_rows(face: Face, height: int) -> slice:
    """The mosaic rows from the head-top landmark to the chin (where seams are measured)."""
    v = np.asarray(face.vertices, np.float64)
    r = _rows_of(face, v[[face.landmarks["head_top"], face.landmarks["chin"]], 1])
    r0, r1 = (int(np.clip(round(float(x)), 0, height)) for x in r)
    return slice(r0, max(r1, r0 + 1))


def texture_face(face: Face) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """The texture mosaic of ``face`` and its per-vertex texture coordinates.

    Returns
    -------
    texture : (H, W, 3) uint8
        [right strip | front crop | left strip], blended (module docstring).
    uv : (N, 2) float32
        Per vertex, in [0, 1], origin top-left, v down.

    Raises
    ------
    InputError
        Photos of different sizes, eye corners outside a photo (:func:`build_mosaic`).
    """
    m = build_mosaic(face)
    return m.image, _normalize(_uv_pixels(face, m), m)


def _mouth_inside(
    face: Face, uv_px: NDArray[np.float64], m: Mosaic, hidden: NDArray[np.bool_] | None = None
) -> NDArray[np.bool_]:
    """(N,) the vertices inside the mouth: in the front crop, behind the lips (hidden from the
    front camera: ``hidden``, :func:`_hidden_from`, if already known), within the mouth
    corners and a little above and below the lips."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    x0, x1 = v[lm["mouth_corner_R"], 0], v[lm["mouth_corner_L"], 0]
    y0, y1 = v[lm["lower_lip_mid"], 1] - 0.06, v[lm["upper_lip_mid"], 1] + 0.06
    in_crop = (uv_px[:, 0] >= m.w2) & (uv_px[:, 0] < m.w2 + m.w1)
    box = (v[:, 0] > x0) & (v[:, 0] < x1) & (v[:, 1] > y0) & (v[:, 1] < y1)
    cand: NDArray[np.bool_] = in_crop & box
    if not cand.any():
        return cand
    out: NDArray[np.bool_] = cand & (hidden_from_photo(face, "front") if hidden is None else hidden)
    return out


def _paint_mouth_patch(
    face: Face, m: Mosaic, uv_px: NDArray[np.float64], inside: NDArray[np.bool_]
) -> tuple[float, float] | None:
    """Paint the mouth's inside colour (the lips' median colour in the front photo times
    :data:`MOUTH_SHADE`) as a block into rows of the mosaic below the lowest vertex (which no
    vertex uses), in the front crop's middle; return its centre pixel, or None without room."""
    height = m.image.shape[0]
    lowest = int(np.ceil(uv_px[:, 1].max())) + 2
    rows = min(MOUTH_PATCH, height - lowest)
    if rows < 4 or not inside.any():
        return None
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    lips = ~inside & (
        np.abs(v[:, 1] - 0.5 * (v[lm["lower_lip_mid"], 1] + v[lm["upper_lip_mid"], 1])) < 0.04
    )
    lips &= (v[:, 0] > v[lm["mouth_corner_R"], 0]) & (v[:, 0] < v[lm["mouth_corner_L"], 0])
    lips &= (uv_px[:, 0] >= m.w2) & (uv_px[:, 0] < m.w2 + m.w1)
    if not lips.any():
        return None
    c = np.clip(np.round(uv_px[lips, 0]), 0, m.image.shape[1] - 1).astype(np.int64)
    r = np.clip(np.round(uv_px[lips, 1]), 0, height - 1).astype(np.int64)
    colour = np.median(m.image[r, c].astype(np.float64), axis=0) * MOUTH_SHADE
    c0 = m.w2 + m.w1 // 2 - MOUTH_PATCH // 2
    block = np.round(colour).astype(np.uint8)
    for img in (m.image, m.plain):
        img[lowest : lowest + rows, max(c0, 0) : c0 + MOUTH_PATCH] = block
    return float(c0 + MOUTH_PATCH // 2), float(lowest + rows // 2)


def apply_mosaic(face: Face, *, delight: bool | None = None, warp: str = "cubic") -> Face:
    """Give ``face`` its ``texture``, ``uv`` (3N + 1, 2; 3N without room for the mouth patch) and
    per-corner ``uv_triangles`` (module docstring; ``face.uv[:N]`` is the per-vertex uv) and
    return it; ``facers.render(face)``
    then draws it textured and ``face.export`` writes the texture.

    Parameters
    ----------
    face : Face
    delight : bool, optional
        Build the mosaic from de-lit photos (module docstring, "Shading"): ``True`` always (when
        the lights can be estimated), ``False`` never, ``None`` (default) when that makes the
        photos agree better (:func:`shading_errors`, :data:`DELIGHT_GAIN`).
    warp : {"cubic", "linear"}
        The side warps' map between their control columns: the monotone cubic (default) or
        the paper's piecewise-linear stretch (:data:`SIDE_WARPS`).

    Also sets ``face.report["texture"]``: the mosaic's ``width`` and ``height``, the strip
    widths ``w2, w1, w3``, the :func:`seam_ratios` at both joins (rows head top to chin), the
    ``shading`` (``mode`` "delit" or "baked", the :func:`shading_errors`, and when de-lit each
    photo's light for :func:`photo_light`) and the stage's ``seconds``.

    Raises
    ------
    InputError
        Photos of different sizes, eye corners outside a photo (:func:`build_mosaic`).
    """
    t0 = time.perf_counter()
    if warp not in SIDE_WARPS:
        raise InputError(f"warp: expected one of {', '.join(SIDE_WARPS)}, got {warp!r}")
    photos, shading, views = shading_choice(face, delight)
    m = build_mosaic(face, photos=photos, warp=warp)
    n = face.n_vertices
    px = _uv_pixels(face, m, normals=None if views is None else views.normals)
    uv = _normalize(px, m)
    uv_r = _normalize(_uv_pixels(face, m, "right"), m)
    uv_l = _normalize(_uv_pixels(face, m, "left"), m)
    t = np.asarray(face.triangles, np.int64)
    u = uv[t, 0]
    # a triangle whose corners lie far apart in the mosaic crosses between regions that do not
    # meet there: the back of the head (the mosaic's two ends), the crown over the front crop;
    # its corners take the copies in the strip of its centroid's side
    straddle = (u.max(axis=1) - u.min(axis=1)) > MAX_UV_SPAN
    cx = np.asarray(face.vertices, np.float64)[t, 0].mean(axis=1)
    corners = t.copy()
    corners[straddle & (cx < 0)] += n
    corners[straddle & (cx >= 0)] += 2 * n
    table = [uv, uv_r, uv_l]
    # inside the mouth no photo sees the surface: a dark patch of the lips' colour, painted
    # where no vertex samples, serves every triangle touching it (one colour, no streak)
    inside = _mouth_inside(face, px, m, None if views is None else views.hidden["front"])
    patch = _paint_mouth_patch(face, m, px, inside)
    if patch is not None:
        table.append(_normalize(np.array([patch]), m))
        corners[inside[t].all(axis=1)] = 3 * n
    face.texture = m.image
    face.uv = np.concatenate(table)
    face.uv_triangles = corners
    rows = face_rows(face, m.image.shape[0])
    if photos is None:
        seams = seam_ratios(m, rows)
    else:
        # against the photos' own hard join (Fig. 4a); against the de-lit photos' hard join the
        # ratio is larger, as de-lighting already removed much of the step
        seams = seam_ratios(m, rows, _photos_plain_join(face, m))
        shading["seam_ratio_vs_delit_plain"] = {
            k: round(val, 4) for k, val in seam_ratios(m, rows).items()
        }
    face.report["texture"] = {
        "width": int(m.image.shape[1]),
        "height": int(m.image.shape[0]),
        "w2": m.w2, "w1": m.w1, "w3": m.w3,
        "seam_ratio": {k: round(val, 4) for k, val in seams.items()},
        "shading": shading,
        "warp": warp,
        "seconds": round(time.perf_counter() - t0, 4),
    }  # fmt: skip
    return face
