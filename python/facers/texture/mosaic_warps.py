"""The paper's mosaic (SPEC §2.1): its layout (:class:`Mosaic`) and the side warps — the per-row
control columns (back of the head, the ear's edges, the eye-corner vertical), the monotone
cubic or piecewise-linear maps between them (:func:`pchip`), the per-row registration of the
join (:func:`_join_profile`) and the warps through the Rust kernel (:func:`_warp_side`).
:mod:`facers.texture.mosaic` builds the mosaic with them; its docstring describes the method.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..face import Face
from ..fit.mesh import skin as _skin
from ..warp import warp_piecewise_affine
from .views import normalized_keypoint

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
        # here, not at the top: scipy.ndimage takes 0.2 s to import, a share of every fit's
        # texture stage, and only the mosaic needs it
        from scipy.ndimage import minimum_filter1d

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
    kf = normalized_keypoint(face, "front", _FRONT_KEYPOINT[side])
    ks = normalized_keypoint(face, side, "eye_corner")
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
