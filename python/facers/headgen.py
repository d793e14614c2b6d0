"""The generator of facers' generic head: a neutral adult human head in the paper's frame (SPEC §0).

``python -m facers.headgen`` rewrites the packaged asset (``facers/data/generic_head.obj`` and
``generic_head.rig.json``); ``tests/test_head.py`` checks that the asset is what this module makes,
so everything here is deterministic (no randomness, fixed iteration counts).

How the head is built
---------------------
1. **Skin.** A signed-distance function composed of anatomical parts (cranium, forehead, glabella,
   eye sockets and lids, nose bridge, tip, alae and nostril pits, cheekbones, cheeks, lips, chin,
   jaw, neck), all symmetric in x. The skin is a grid with the topology of a sphere: each grid
   vertex is the outermost zero of the SDF along one ray. Rows near the top are rays from a centre
   inside the skull; lower rows slide their origin down the neck axis and turn horizontal, so the
   last row is the neck's clean cut at ``NECK_CUT_Y``, closed by a flat cap. Columns are denser at
   the face than at the back of the head, rows denser between the brows and the chin.
2. **Mouth.** One grid row runs along the lip line (stomion). Its vertices between the mouth
   corners are split into an upper-lip and a lower-lip copy, so the lips are separate, and the
   slit's loop is extruded into a closed pocket behind the lips (the mouth cavity). The jaw can
   open without tearing anything.
3. **Eyes.** The lids are a shell slightly outside the eyeball, cut away inside an almond-shaped
   opening where the socket is recessed behind the eyeball; the eyeballs (spheres with a corneal
   bulge) are separate components, so the eye shows through the opening. As on people the
   opening's midline lies below the pupil (:data:`FISSURE_DROP`): the upper lid covers the top of
   the iris; the midline bends down to corners below the pupil's row, the inner one lower
   (:data:`CORNER_DROP`, FRLL's proportions).
4. **Ears.** One ear is an SDF (rounded plate, helix rim, scapha, concha, lobule) meshed with
   marching cubes, placed against the head at the subject's right and mirrored to the left.
5. **Smoothing and fit to Table 1.** A few Taubin passes round off the steps where neighbouring
   rays land on different parts (lid margins, alar creases). Then a Gaussian radial-basis
   correction moves the skin so that each of Table 1's 36 muscle ends lies on it: the vertex
   nearest an end moves onto it (ends that share a vertex move it to their mean); widths grow
   from 0.06 at the mouth to 0.13 on the forehead. Ends come in mirror pairs and every vertex is
   finally averaged with its mirror image, so the head is symmetric to float precision.
6. **Rig.** Feature lines are shortest paths on the mesh through anatomical waypoints, so their
   consecutive vertices share mesh edges (the profile steps once from the upper to the lower
   lip, 0.004 apart); a line on one side is the mirror image of the other (the triangulation is
   mirror-symmetric). Landmarks are picked from the grid and from those lines; each muscle end
   is attached to its nearest skin vertex. Jaw weights solve a Laplace equation on the skin and
   mouth pocket (1 on the front of the chin, the middle of the lower lip and the lower pocket;
   0 on the lip-line row and everything above it, behind z = −0.06 and below y = −0.78), are
   relaxed by a few smoothing passes (pinned patches would fold their neighbours when the jaw
   turns) and lifted so that values ≥ 0.9 become 1. Rotating the jaw by 10° flips no triangle;
   from about 13° the lower lip's edge near the corners starts to fold.

Measured on the result (tests/test_head.py checks these): 26 331 vertices, 52 666 triangles in 5
closed, consistently wound components (skin with its mouth pocket, two eyeballs, two ears).
Proportions follow published anthropometry (Farkas, *Anthropometry of the Head and Face*): brow
y ≈ 0.41, subnasale −0.04, menton −0.52 (middle : lower third = 0.93), head top 1.11 (vertex to
menton 1.63 face-widths); eye opening 0.224 from corner to corner against an inter-eye gap of
0.216 (between the corner landmarks, on the lid margin a grid step outside the opening: 0.206
and 0.248); mouth width 0.405 against an inter-pupil distance of 0.455; ears from y = 0.41
down to −0.065; nose tip 0.22 in front of the subnasale. The forehead is as flat and far forward
as Table 1 puts it (z ≈ 0.68 up to y = 0.75), which gives the head a high, upright forehead.
"""

from __future__ import annotations

import itertools
from typing import Any

import numpy as np
from numpy.typing import NDArray

F = NDArray[np.float64]
Idx = NDArray[np.int64]

#: Height of the neck's clean cut.
NECK_CUT_Y = -0.98
#: The lip line (stomion) and the mouth corners' half width.
MOUTH_Y = -0.18
MOUTH_HALF_WIDTH = 0.2027
#: Eyeball centre (subject's left; the right one is mirrored) and radius.
EYE_CENTRE = (0.22, 0.30, 0.45)
EYE_RADIUS = 0.083
#: The lids' shell around the eyeball: wider than the eye, so the fissure can be as wide as the
#: gap between the eyes (Farkas: ex–en ≈ en–en).
LID_RADII = (0.118, 0.091, 0.091)
#: The lid opening's midline lies this far below the eyeball's centre, as on people: the upper
#: lid covers the top of the iris, the lower one meets its bottom.
FISSURE_DROP = 0.016
#: The eye corners lie below the pupil, the inner one lower than the outer (canthal tilt): FRLL's
#: hand-placed corners sit 0.035 (outer) and 0.06 (inner) inter-pupil distances below it, i.e.
#: 0.0154 and 0.0264 here (IPD 0.44). The midline bends down towards them (quadratically in u),
#: so the opening's middle, and the lids over the iris, stay where FISSURE_DROP puts them.
CORNER_DROP = (0.0264, 0.0154)
#: The jaw pivot: between the jaw joints (condyles), just in front of the ear canals.
JAW_PIVOT = (0.0, 0.08, 0.06)


# --- SDF primitives (approximate distances, good enough for ray casting) -------------------


def _smin(a: F, b: F, k: float) -> F:
    """Polynomial smooth minimum (union) of two distances with blend radius ``k``."""
    h = np.clip(0.5 + 0.5 * (b - a) / k, 0.0, 1.0)
    return b * (1.0 - h) + a * h - k * h * (1.0 - h)


def _smax(a: F, b: F, k: float) -> F:
    """Smooth maximum (intersection); ``_smax(a, -b, k)`` carves ``b`` out of ``a``."""
    return -_smin(-a, -b, k)


def _ellipsoid(p: F, centre: tuple[float, float, float], radii: tuple[float, float, float]) -> F:
    q = p - np.asarray(centre)
    r = np.asarray(radii)
    k0 = np.linalg.norm(q / r, axis=-1)
    k1 = np.linalg.norm(q / (r * r), axis=-1)
    return k0 * (k0 - 1.0) / np.maximum(k1, 1e-12)  # type: ignore[no-any-return]


def _cone(
    p: F, a: tuple[float, float, float], b: tuple[float, float, float], ra: float, rb: float
) -> F:
    """A capsule from ``a`` to ``b`` whose radius goes linearly from ``ra`` to ``rb``."""
    pa = p - np.asarray(a)
    ba = np.asarray(b) - np.asarray(a)
    t = np.clip(pa @ ba / (ba @ ba), 0.0, 1.0)
    return np.linalg.norm(pa - t[..., None] * ba, axis=-1) - (ra + (rb - ra) * t)  # type: ignore[no-any-return]


def _sym(p: F) -> F:
    """Fold x onto x ≥ 0, so a part placed once appears on both sides (exactly symmetric)."""
    q = p.copy()
    q[..., 0] = np.abs(q[..., 0])
    return q  # type: ignore[no-any-return]


#: Half the eye opening's width: its corners at x = 0.108 and 0.332.
ALMOND_HALF_WIDTH = 0.112


def _almond_midline(u: Any) -> tuple[Any, Any]:
    """(x, y) of the left eye opening's midline at u ∈ [−1, 1] (inner to outer corner): its
    middle :data:`FISSURE_DROP` below the eyeball's centre (y = cy + 0.006 − FISSURE_DROP at
    u = 0), its corners :data:`CORNER_DROP` below it, the outer one higher (canthal tilt). The
    opening's outline, its feature line and its corner landmarks all come from here."""
    cx, cy, _ = EYE_CENTRE
    mid = 0.006 - FISSURE_DROP
    inner, outer = -CORNER_DROP[0] - mid, -CORNER_DROP[1] - mid  # the corners' rise over u = 0
    a, b = 0.5 * (outer + inner), 0.5 * (outer - inner)  # y = mid + b·u + a·u²
    return cx + ALMOND_HALF_WIDTH * u, cy + mid + b * u + a * u * u


def _almond(x: F, y: F) -> F:
    """Signed 2D distance (roughly) to the eye opening of the subject's left eye, folded to both."""
    u = (np.abs(x) - EYE_CENTRE[0]) / ALMOND_HALF_WIDTH
    v = y - _almond_midline(u)[1]
    half_h = 0.036 * np.clip(1.0 - u * u, 0.0, None) ** 0.7 * (1.0 + 0.12 * u)
    upper = v - half_h
    lower = -v - 0.85 * half_h
    out: F = np.maximum(np.maximum(upper, lower), (np.abs(u) - 1.0) * ALMOND_HALF_WIDTH)
    return out


def _super_ellipsoid(
    p: F, centre: tuple[float, float, float], radii: tuple[float, float, float]
) -> F:
    """An ellipsoid flattened across x (|x/rx|⁴): a broad, flat forehead."""
    q = (p - np.asarray(centre)) / np.asarray(radii)
    k = np.sqrt(np.abs(q[..., 0]) ** FOREHEAD_POWER + q[..., 1] ** 2 + q[..., 2] ** 2)
    return (k - 1.0) * min(radii)  # type: ignore[no-any-return]


CRANIUM_Z = -0.07
FOREHEAD_C = (0.0, 0.64, 0.10)
FOREHEAD_R = (0.54, 0.38, 0.58)
FOREHEAD_POWER = 3.0


def skin_sdf(p: F) -> F:
    """Signed distance (negative inside, roughly Euclidean) of the skin surface without the ears."""
    s = _sym(p)
    # cranium and a broad forehead (Table 1 puts it at z ≈ 0.68 for y in 0.59..0.75, |x| ≤ 0.24)
    d = _ellipsoid(p, (0.0, 0.50, CRANIUM_Z), (0.55, 0.60, 0.69))
    d = _smin(d, _super_ellipsoid(p, FOREHEAD_C, FOREHEAD_R), 0.15)
    # glabella: the ridge between the brows, above the nasal bridge
    d = _smin(d, _ellipsoid(p, (0.0, 0.41, 0.575), (0.05, 0.09, 0.065)), 0.04)
    # upper face mass (maxilla), lower face, and the mandible's body out to the jaw angles
    d = _smin(d, _ellipsoid(p, (0.0, 0.14, 0.19), (0.44, 0.40, 0.44)), 0.08)
    d = _smin(d, _ellipsoid(p, (0.0, -0.15, 0.12), (0.41, 0.36, 0.47)), 0.12)
    d = _smin(d, _ellipsoid(p, (0.0, -0.33, 0.16), (0.40, 0.18, 0.30)), 0.12)
    # chin
    d = _smin(d, _ellipsoid(p, (0.0, -0.445, 0.405), (0.15, 0.12, 0.145)), 0.10)
    # cheekbones, the fat below the eyes, and the cheeks
    d = _smin(d, _ellipsoid(s, (0.34, 0.13, 0.42), (0.11, 0.075, 0.13)), 0.10)
    d = _smin(d, _ellipsoid(s, (0.22, 0.20, 0.49), (0.12, 0.06, 0.09)), 0.06)
    d = _smin(d, _ellipsoid(s, (0.24, -0.03, 0.42), (0.17, 0.18, 0.16)), 0.14)
    # eye sockets, carved under the brow
    cx, cy, cz = EYE_CENTRE
    d = _smax(d, -_ellipsoid(s, (cx, cy, cz + 0.085), (0.12, 0.075, 0.09)), 0.04)
    # lids: a shell just outside the eyeball (wider than it, so the corners wrap round it),
    # cut away inside the almond opening
    lids = _smax(
        _ellipsoid(s, EYE_CENTRE, LID_RADII),
        -_almond(p[..., 0], p[..., 1]),
        0.006,
    )
    d = _smin(d, lids, 0.025)
    # nose: bridge, tip, alae; nostril pits carved from below
    nose = _cone(p, (0.0, 0.31, 0.575), (0.0, 0.03, 0.745), 0.028, 0.05)
    nose = _smin(nose, _ellipsoid(p, (0.0, -0.005, 0.745), (0.06, 0.055, 0.06)), 0.05)
    nose = _smin(nose, _ellipsoid(s, (0.075, -0.03, 0.665), (0.048, 0.042, 0.05)), 0.04)
    d = _smin(d, nose, 0.05)
    d = _smax(d, -_ellipsoid(s, (0.032, -0.06, 0.72), (0.018, 0.012, 0.03)), 0.008)
    # lips: upper and lower vermilion, with a crease at the lip line
    d = _smin(d, _ellipsoid(p, (0.0, -0.145, 0.59), (0.205, 0.042, 0.065)), 0.04)
    d = _smin(d, _ellipsoid(p, (0.0, -0.222, 0.57), (0.175, 0.045, 0.065)), 0.04)
    # neck, down to below the cut, flaring a little towards the shoulders
    q = p - np.asarray((0.0, 0.0, -0.12))
    flare = 1.0 + 0.25 * np.clip(-0.78 - p[..., 1], 0.0, None) ** 2 / 0.06
    neck = np.sqrt((q[..., 0] / (0.37 * flare)) ** 2 + (q[..., 2] / 0.35) ** 2) * 0.35 - 0.35
    neck = np.maximum(neck, p[..., 1] - 0.1)
    d = _smin(d, neck, 0.16)
    return d


# --- the skin grid --------------------------------------------------------------------------

#: Ray centre for the upper rows (inside the skull) and the neck axis for the lower rows.
_CENTRE = np.array([0.0, 0.22, 0.0])
_NECK_AXIS_Z = -0.12
#: Grid size: columns (even, so that column j and its mirror nu - j both exist), rows.
N_COLS = 144
N_ROWS_HEAD = 118
N_ROWS_NECK = 16


def _sdf_chunked(p: F, chunk: int = 65536) -> F:
    return np.concatenate([skin_sdf(p[i : i + chunk]) for i in range(0, len(p), chunk)])


def _last_inside(origins: F, dirs: F, r_max: float, steps: int = 90) -> F:
    """Distance along each ray to the outermost zero of :func:`skin_sdf` (bisection refined)."""
    r = np.linspace(0.0, r_max, steps)
    pts = origins[:, None, :] + r[None, :, None] * dirs[:, None, :]
    inside = _sdf_chunked(pts.reshape(-1, 3)).reshape(len(origins), steps) < 0.0
    last = steps - 1 - np.argmax(inside[:, ::-1], axis=1)
    lo = r[last]
    hi = r[np.minimum(last + 1, steps - 1)]
    for _ in range(26):
        mid = 0.5 * (lo + hi)
        ins = _sdf_chunked(origins + mid[:, None] * dirs) < 0.0
        lo = np.where(ins, mid, lo)
        hi = np.where(ins, hi, mid)
    return 0.5 * (lo + hi)  # type: ignore[no-any-return]


def _azimuths() -> F:
    """Column azimuths u (0 = facing +z, +π/2 = +x), denser at the face: u = πt − β sin πt."""
    t = -1.0 + 2.0 * np.arange(N_COLS) / N_COLS
    u = np.pi * t - 0.55 * np.sin(np.pi * t)
    return u


def _row_fractions() -> F:
    """Polar fractions of the head rows in (0, 1], denser over the face (fraction 0.33..1)."""
    f = np.linspace(0.0, 1.0, 2001)
    density = 1.0 + 1.6 / (1.0 + np.exp(-(f - 0.36) / 0.03))
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(f))])
    cum /= cum[-1]
    return np.interp(np.arange(1, N_ROWS_HEAD + 1) / N_ROWS_HEAD, cum, f)


def _polar_max(u: F) -> F:
    """The last head row's polar angle per column: far under the chin at the front, less at
    the back, where the neck starts higher."""
    return np.radians(118.0 + 47.0 * 0.5 * (1.0 + np.cos(u)))


def _head_dirs(frac: F, u: F) -> F:
    theta = frac[:, None] * _polar_max(u)[None, :]
    return np.stack([np.sin(theta) * np.sin(u), np.cos(theta), np.sin(theta) * np.cos(u)], axis=-1)


def _mouth_fraction(u0: float = 0.0) -> float:
    """The polar fraction whose ray at the front column hits the lip line y = MOUTH_Y."""
    lo, hi = 0.7, 0.95
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        d = _head_dirs(np.array([mid]), np.array([u0]))[0]
        r = _last_inside(_CENTRE[None, :], d, 1.3)
        y = _CENTRE[1] + r[0] * d[0, 1]
        lo, hi = (mid, hi) if y > MOUTH_Y else (lo, mid)
    return 0.5 * (lo + hi)


class SkinGrid:
    """The skin as a (rows, cols) grid of points, plus its top pole and the neck cap centre."""

    def __init__(self) -> None:
        u = _azimuths()
        frac = _row_fractions()
        fm = _mouth_fraction()
        self.mouth_row = int(np.argmin(np.abs(frac - fm)))
        frac[self.mouth_row] = fm
        dirs = _head_dirs(frac, u)  # (R, C, 3)
        rows, cols = dirs.shape[:2]
        origins = np.broadcast_to(_CENTRE, (rows * cols, 3))
        r = _last_inside(origins, dirs.reshape(-1, 3), 1.35)
        head = _CENTRE + r[:, None] * dirs.reshape(-1, 3)
        head = head.reshape(rows, cols, 3)
        # neck rows: horizontal rays from the neck axis, from just below the last head row
        top = head[-1, :, 1] - 0.035
        s = (np.arange(1, N_ROWS_NECK + 1) / N_ROWS_NECK) ** 1.15
        ys = top[None, :] + (NECK_CUT_Y - top[None, :]) * s[:, None]  # (N, C)
        ndirs = np.stack([np.sin(u), np.zeros_like(u), np.cos(u)], axis=-1)
        nd = np.broadcast_to(ndirs, (N_ROWS_NECK, cols, 3)).reshape(-1, 3)
        no = np.stack([np.zeros(ys.size), ys.ravel(), np.full(ys.size, _NECK_AXIS_Z)], axis=-1)
        rn = _last_inside(no, nd, 0.9)
        neck = (no + rn[:, None] * nd).reshape(N_ROWS_NECK, cols, 3)
        self.points: F = np.concatenate([head, neck], axis=0)
        top_r = _last_inside(_CENTRE[None, :], np.array([[0.0, 1.0, 0.0]]), 1.35)[0]
        self.pole: F = _CENTRE + np.array([0.0, top_r, 0.0])
        self.cap: F = np.array([0.0, NECK_CUT_Y, float(self.points[-1, :, 2].mean())])
        self.u = u
        self.cols = cols
        self.rows = self.points.shape[0]


# --- mesh assembly ----------------------------------------------------------------------------


class _Builder:
    """Vertices, triangles and the mirror map (vertex i ↔ mirror[i] under x → −x)."""

    def __init__(self) -> None:
        self.verts: list[F] = []
        self.tris: list[Idx] = []
        self.mirror: list[Idx] = []
        self.n = 0

    def add_verts(self, v: F) -> Idx:
        ids = np.arange(self.n, self.n + len(v))
        self.verts.append(np.asarray(v, dtype=np.float64).reshape(-1, 3))
        self.n += len(v)
        return ids

    def add_tris(self, t: Any) -> None:
        self.tris.append(np.asarray(t, dtype=np.int64).reshape(-1, 3))

    def arrays(self) -> tuple[F, Idx]:
        return np.concatenate(self.verts), np.concatenate(self.tris)


def _tube(b: _Builder, loop_a: Idx, loop_b: Idx) -> None:
    """Quads between two closed loops of equal length (same ordering)."""
    a1, b1 = np.roll(loop_a, -1), np.roll(loop_b, -1)
    b.add_tris(np.stack([loop_a, a1, b1], axis=1))
    b.add_tris(np.stack([loop_a, b1, loop_b], axis=1))


def _build_skin(b: _Builder, g: SkinGrid) -> dict[str, Any]:
    """Skin grid with the lip slit and the mouth pocket; returns the index bookkeeping."""
    rows, cols = g.rows, g.cols
    pole = int(b.add_verts(g.pole[None])[0])
    grid = b.add_verts(g.points.reshape(-1, 3)).reshape(rows, cols)
    m = g.mouth_row
    front = cols // 2  # u = 0
    j = np.arange(cols)
    j1 = (j + 1) % cols
    xm = g.points[m, :, 0]
    # the slit: columns between the mouth corners (the corner columns are those nearest ±x_c)
    half = int(np.argmin(np.abs(xm[front : front + cols // 4] - MOUTH_HALF_WIDTH)))
    corner_r, corner_l = front - half, front + half  # subject's right (−x) and left (+x)
    inner = np.arange(corner_r + 1, corner_l)
    x_in = g.points[m, inner, 0]
    gap = 0.0018 * np.sqrt(np.clip(1.0 - (x_in / MOUTH_HALF_WIDTH) ** 2, 0.0, 1.0))
    lower_pts = g.points[m, inner].copy()
    lower_pts[:, 1] -= gap
    b.verts[-1].reshape(rows, cols, 3)[m, inner, 1] += gap
    lower = b.add_verts(lower_pts)
    below = grid.copy()  # row m as seen from the row below it
    below[m, inner] = lower
    # head grid quads, outward winding (u grows towards +x, rows grow downwards)
    b.add_tris(np.stack([np.full(cols, pole), grid[0, j], grid[0, j1]], axis=1))
    # quad diagonals mirror too (so x → −x maps the mesh onto itself, feature lines included)
    a_side = j >= front
    for i in range(rows - 1):
        top = below[i] if i == m else grid[i]
        bot = grid[i + 1]
        ja, jb = j[a_side], j[~a_side]
        ja1, jb1 = j1[a_side], j1[~a_side]
        b.add_tris(np.stack([top[ja], bot[ja], top[ja1]], axis=1))
        b.add_tris(np.stack([top[ja1], bot[ja], bot[ja1]], axis=1))
        b.add_tris(np.stack([top[jb], bot[jb], bot[jb1]], axis=1))
        b.add_tris(np.stack([top[jb], bot[jb1], top[jb1]], axis=1))
    cap = int(b.add_verts(g.cap[None])[0])
    b.add_tris(np.stack([np.full(cols, cap), grid[-1, j1], grid[-1, j]], axis=1))
    # the mouth pocket: rings behind the slit, zipped shut at the back
    pts = np.concatenate(b.verts)
    corners = np.array([grid[m, corner_r], grid[m, corner_l]])
    upper_chain = np.concatenate([[corners[0]], grid[m, inner], [corners[1]]])
    lower_chain = np.concatenate([[corners[0]], lower, [corners[1]]])
    loop = np.concatenate([upper_chain, lower_chain[-2:0:-1]])
    base = pts[loop]
    side = np.concatenate([np.ones(len(upper_chain)), -np.ones(len(lower_chain) - 2)])
    prof = np.sqrt(np.clip(1.0 - (base[:, 0] / MOUTH_HALF_WIDTH) ** 2, 0.0, 1.0))
    first_pocket_tri = sum(len(x) for x in b.tris)
    rings = [loop]
    for depth, height, shrink in ((0.012, 0.006, 0.97), (0.04, 0.03, 0.9), (0.08, 0.045, 0.8),
                                  (0.12, 0.04, 0.68), (0.15, 0.016, 0.55)):  # fmt: skip
        ring = base.copy()
        ring[:, 0] *= shrink
        ring[:, 1] = MOUTH_Y + side * height * prof**0.8
        ring[:, 2] -= depth
        ids = b.add_verts(ring)
        _tube(b, rings[-1], ids)
        rings.append(ids)
    first_zip_tri = sum(len(x) for x in b.tris)
    last = rings[-1]
    n_up = len(upper_chain)
    up = last[:n_up]
    lo = np.concatenate([[last[0]], last[n_up:][::-1], [last[n_up - 1]]])
    b.add_tris([[up[0], lo[1], up[1]]])
    for k in range(1, n_up - 2):
        b.add_tris([[up[k], lo[k], lo[k + 1]], [up[k], lo[k + 1], up[k + 1]]])
    b.add_tris([[up[n_up - 2], lo[n_up - 2], up[n_up - 1]]])
    # the pocket faces the cavity (away from the head's solid): flip the tube built above
    tris = np.concatenate(b.tris)
    tris[first_pocket_tri:first_zip_tri] = tris[first_pocket_tri:first_zip_tri, ::-1]
    b.tris = [tris]
    pocket = np.concatenate(rings[1:])
    # mirror map of the skin: column j ↔ cols − j; slit and pocket by their x order
    mir = np.zeros(b.n, dtype=np.int64)
    jj = (cols - np.arange(cols)) % cols
    mir[grid] = grid[:, jj]
    mir[pole], mir[cap] = pole, cap
    mir[lower] = lower[::-1]
    for r in rings[1:]:
        mir[r[:n_up]] = r[:n_up][::-1]
        mir[r[n_up:]] = r[n_up:][::-1]
    b.mirror.append(mir)
    return {
        "pole": pole, "cap": cap, "grid": grid, "lower": lower, "inner": inner,
        "corners": corners, "upper_chain": upper_chain, "lower_chain": lower_chain,
        "pocket": pocket, "n_skin_all": b.n, "mouth_row": m, "front": front,
        "pocket_upper": np.concatenate([r[:n_up] for r in rings[2:4]]),
        "pocket_lower": np.concatenate([r[n_up:] for r in rings[2:4]]),
    }  # fmt: skip


def _eyeball(centre: F, n_lat: int = 14, n_lon: int = 24) -> tuple[F, Idx]:
    """A UV sphere looking along +z with a corneal bulge; poles on the gaze axis."""
    alpha = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    a, p = np.meshgrid(alpha, phi, indexing="ij")
    bulge = 0.011 * np.clip((np.cos(a) - np.cos(0.6)) / (1.0 - np.cos(0.6)), 0.0, 1.0) ** 0.6
    r = EYE_RADIUS + bulge
    pts = np.stack([r * np.sin(a) * np.cos(p), r * np.sin(a) * np.sin(p), r * np.cos(a)], -1)
    v = np.concatenate([[[0.0, 0.0, EYE_RADIUS + 0.011]], pts.reshape(-1, 3),
                        [[0.0, 0.0, -EYE_RADIUS]]]) + centre  # fmt: skip
    g = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    j = np.arange(n_lon)
    j1 = (j + 1) % n_lon
    tris = [np.stack([np.zeros(n_lon, np.int64), g[0, j], g[0, j1]], 1)]
    for i in range(n_lat - 2):
        tris += [np.stack([g[i, j], g[i + 1, j], g[i, j1]], 1),
                 np.stack([g[i, j1], g[i + 1, j], g[i + 1, j1]], 1)]  # fmt: skip
    tris.append(np.stack([np.full(n_lon, len(v) - 1), g[-1, j1], g[-1, j]], 1))
    return v, np.concatenate(tris)


#: The right ear's frame: root on the side of the head, and its tilt (top leaning back).
EAR_ROOT = (-0.475, 0.18, -0.02)
EAR_TILT_DEG = 14.0
EAR_FLARE = 0.32


def _ear_local(p: F) -> tuple[F, F, F]:
    """World points → the right ear's frame: a lateral (out of the head), b up, c forward."""
    q = p - np.asarray(EAR_ROOT)
    t = np.radians(EAR_TILT_DEG)
    b = q[..., 1] * np.cos(t) + q[..., 2] * np.sin(t)
    c = -q[..., 1] * np.sin(t) + q[..., 2] * np.cos(t)
    a = -q[..., 0] + EAR_FLARE * np.minimum(c, 0.0) * 0.6 - 0.02
    return a, b, c


def ear_sdf(p: F) -> F:
    """Signed distance of the subject's right ear: helix rim, antihelix plate, concha, lobule."""
    a, b, c = _ear_local(p)
    # the outline: an egg, wider at the top; e ≈ signed distance to it in the (b, c) plane
    c0 = c + 0.015
    half_w = 0.1 + 0.03 * np.clip(b / 0.2, -1.0, 1.0)
    rho = np.sqrt((c0 / half_w) ** 2 + (b / 0.2) ** 2)
    e = (rho - 1.0) * np.minimum(half_w, 0.2)
    lift = 0.06 * np.clip(1.0 - rho, 0.0, 1.0)  # the plate rises towards its rim
    rim = np.sqrt(e**2 + (a - 0.085 - lift * 0.0) ** 2) - 0.019
    plate = np.maximum(e + 0.012, np.abs(a - 0.045 - lift * 0.5) - 0.016)
    d = _smin(rim, plate, 0.02)
    # antihelix ridge and the concha bowl in front of it
    anti = _ellipsoid(np.stack([a, b, c], -1), (0.07, 0.03, -0.02), (0.02, 0.12, 0.03))
    d = _smin(d, anti, 0.02)
    bowl = _ellipsoid(np.stack([a, b, c], -1), (0.07, -0.015, 0.03), (0.045, 0.06, 0.05))
    d = _smax(d, -bowl, 0.015)
    # root into the head, lobule, tragus
    d = _smin(
        d, _ellipsoid(np.stack([a, b, c], -1), (-0.01, -0.01, 0.04), (0.06, 0.13, 0.07)), 0.03
    )
    d = _smin(
        d, _ellipsoid(np.stack([a, b, c], -1), (0.055, -0.175, 0.0), (0.022, 0.055, 0.05)), 0.03
    )
    d = _smin(
        d, _ellipsoid(np.stack([a, b, c], -1), (0.055, -0.03, 0.085), (0.02, 0.03, 0.018)), 0.012
    )
    return d


def _ear_mesh(h: float = 0.012) -> tuple[F, Idx]:
    """Marching cubes of :func:`ear_sdf` on a grid around the right ear, lightly smoothed."""
    from skimage.measure import marching_cubes

    lo = np.array([-0.68, -0.14, -0.22]) + 0.37 * h
    hi = np.array([-0.40, 0.44, 0.18])
    n = np.ceil((hi - lo) / h).astype(int) + 1
    axes = [lo[k] + h * np.arange(n[k]) for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    vol = ear_sdf(pts.reshape(-1, 3)).reshape(pts.shape[:3])
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(h, h, h), method="lewiner")  # type: ignore[no-untyped-call]
    v = verts.astype(np.float64) + lo
    f = faces.astype(np.int64)
    # Taubin smoothing (λ|μ): evens out marching-cubes slivers without shrinking the ear
    from scipy.sparse import coo_matrix, diags

    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v), len(v))).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    avg = diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
    for _ in range(6):
        v = v + 0.5 * (avg @ v - v)
        v = v - 0.53 * (avg @ v - v)
    return v, f


def _orient_components(v: F, t: Idx) -> Idx:
    """Flip any connected component whose signed volume is negative (so all face outwards)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(v)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    tl = label[t[:, 0]]
    p = v[t]
    vol6 = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    sums = np.bincount(tl, weights=vol6)
    t = t.copy()
    flip = sums[tl] < 0.0
    t[flip] = t[flip][:, ::-1]
    return t


#: Taubin smoothing passes over the skin (they round off the steps where neighbouring rays
#: land on different parts: the lid margins, the alar creases).
SKIN_SMOOTHING = 8


def _other_diagonals(info: dict[str, Any]) -> Idx:
    """Every skin-grid quad's diagonal that its two triangles do not use (the lip slit's row
    excepted). With them the smoothing stencil is the same at every grid vertex: the quads'
    diagonals mirror at x = 0, so on the midline both diagonal neighbours of a vertex lie in
    the row above, and a plain umbrella average would pull the midline up into a ridge."""
    grid = info["grid"]
    rows, cols = grid.shape
    j = np.arange(cols)
    j1 = (j + 1) % cols
    keep = np.arange(rows - 1) != info["mouth_row"]
    top, bot = grid[:-1][keep], grid[1:][keep]
    pairs = [np.stack([top[:, j].ravel(), bot[:, j1].ravel()], axis=1),
             np.stack([top[:, j1].ravel(), bot[:, j].ravel()], axis=1)]  # fmt: skip
    out: Idx = np.concatenate(pairs)
    return out


def _smooth_skin(v: F, t: Idx, skin: Idx, info: dict[str, Any]) -> F:
    """Taubin (λ|μ) smoothing of the skin surface; the lip line and the neck cut stay put."""
    from scipy.sparse import coo_matrix, diags

    n = len(v)
    ts = t[np.isin(t, skin).all(axis=1)]
    e = np.concatenate([ts[:, [0, 1]], ts[:, [1, 2]], ts[:, [2, 0]], _other_diagonals(info)])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    deg = np.asarray(adj.sum(axis=1)).ravel()
    avg = diags(1.0 / np.maximum(deg, 1.0)) @ adj
    move = np.zeros(n, bool)
    move[skin] = True
    grid = info["grid"]
    move[grid[info["mouth_row"]]] = False
    move[info["lower"]] = False
    move[grid[-1]] = False
    move[info["cap"]] = False
    move[info["pole"]] = False
    m = move[:, None]
    for _ in range(SKIN_SMOOTHING):
        v = np.where(m, v + 0.5 * (avg @ v - v), v)
        v = np.where(m, v - 0.53 * (avg @ v - v), v)
    return v


def _fit_to_table(v: F, skin: Idx, targets: F) -> tuple[F, Idx]:
    """Move the skin smoothly so every target lies on it (Gaussian RBF on the displacements).

    Each target claims its nearest skin vertex; targets that claim the same vertex move it to
    their mean. Each basis function's width grows with height (0.06 around the mouth and
    eyes, 0.13 on the forehead, where the table's points are far apart and a narrow bump would
    show). Returns the moved vertices and the claimed vertex of each target.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(v[skin])
    _, near = tree.query(targets)
    claimed = skin[near]
    uniq, inv = np.unique(claimed, return_inverse=True)
    goal = np.zeros((len(uniq), 3))
    np.add.at(goal, inv, targets)
    goal /= np.bincount(inv)[:, None]
    centres = v[uniq]
    delta = goal - centres
    sigma = 0.06 + 0.07 * np.clip((centres[:, 1] - 0.3) / 0.3, 0.0, 1.0)
    phi = np.exp(-(((centres[:, None] - centres[None]) ** 2).sum(-1)) / sigma[None] ** 2)
    coef = np.linalg.solve(phi, delta)
    out = v.copy()
    w = np.exp(-(((v[skin][:, None] - centres[None]) ** 2).sum(-1)) / sigma[None] ** 2)
    out[skin] += w @ coef
    out[uniq] = goal  # exact (the solve already is, up to rounding)
    return out, claimed


# --- the rig --------------------------------------------------------------------------------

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


class GeneratedHead:
    """Everything :func:`generate` makes: the mesh (float64 here; the asset stores float32) and
    its rig, in the shapes of :class:`facers.Head`."""

    def __init__(self) -> None:
        self.vertices: F = np.zeros((0, 3))
        self.triangles: Idx = np.zeros((0, 3), np.int64)
        self.feature_lines: dict[str, list[int]] = {}
        self.landmarks: dict[str, int] = {}
        self.muscles: list[dict[str, Any]] = []
        self.jaw_pivot: F = np.asarray(JAW_PIVOT, dtype=np.float64)
        self.jaw_weights: F = np.zeros(0)


def generate() -> GeneratedHead:
    """Build the generic head and its rig (deterministic; takes a few seconds)."""
    from scipy.spatial import ConvexHull

    from .tables import muscle_rows

    grid = SkinGrid()
    b = _Builder()
    info = _build_skin(b, grid)
    n_skin_all = int(info["n_skin_all"])
    skin_surface = np.setdiff1d(np.arange(n_skin_all), info["pocket"])
    # eyeballs: the left one (+x) built, the right one its mirror
    ev, et = _eyeball(np.asarray(EYE_CENTRE))
    eye_l = b.add_verts(ev)
    b.add_tris(et + eye_l[0])
    eye_r = b.add_verts(ev * [-1.0, 1.0, 1.0])
    b.add_tris(et[:, ::-1] + eye_r[0])
    # ears: the right one (−x) built, the left one its mirror
    av, at = _ear_mesh()
    ear_r = b.add_verts(av)
    b.add_tris(at + ear_r[0])
    ear_l = b.add_verts(av * [-1.0, 1.0, 1.0])
    b.add_tris(at[:, ::-1] + ear_l[0])
    mirror = np.concatenate([b.mirror[0], eye_r, eye_l, ear_l, ear_r])
    v, t = b.arrays()
    t = _orient_components(v, t)
    v = _smooth_skin(v, t, skin_surface, info)
    # fit the skin to Table 1's muscle ends (given in mirror pairs)
    rows = muscle_rows()
    ends = np.array([[r.skin, r.bone] for r in rows], dtype=np.float64).reshape(-1, 3)
    v, _ = _fit_to_table(v, skin_surface, ends)
    # exact symmetry: average each vertex with its mirror image
    v = 0.5 * (v + v[mirror] * [-1.0, 1.0, 1.0])
    v = v.astype(np.float32).astype(np.float64)  # what the asset stores

    head = GeneratedHead()
    head.vertices, head.triangles = v, t
    skin_tris = t[np.isin(t, skin_surface).all(axis=1)]
    graph = _Graph(v, skin_tris)
    grid_ids = info["grid"]
    front, m = int(info["front"]), int(info["mouth_row"])
    lines: dict[str, list[int]] = {}

    def front_facing(lo_z: float) -> Idx:
        return skin_surface[v[skin_surface, 2] > lo_z]  # type: ignore[no-any-return]

    def snap_xy(points: list[tuple[float, float]], cand: Idx) -> list[int]:
        out = []
        for x, y in points:
            d = (v[cand, 0] - x) ** 2 + (v[cand, 1] - y) ** 2 - 1e-4 * v[cand, 2]
            out.append(int(cand[int(np.argmin(d))]))
        return out

    face = front_facing(0.35)
    # eyes: the lid margin, just outside the eyeball along the almond's edge
    cx, cy, cz = EYE_CENTRE
    # the lid margin runs over the visible lid: leave out the socket behind the eyeball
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
    lines["eye_L"] = lid_graph.through(stops, closed=True)
    lines["eye_R"] = _mirror_line(lines["eye_L"], mirror)
    # brows: along the top of the brow ridge, inner to outer end
    brow = snap_xy([(0.075, 0.395), (0.16, 0.43), (0.26, 0.445), (0.35, 0.42)], face)
    lines["brow_L"] = graph.through(brow, closed=False)
    lines["brow_R"] = _mirror_line(lines["brow_L"], mirror)
    # mouth: the outer contour of the lips (vermilion border), closed through both corners
    corner_r, corner_l = (int(c) for c in info["corners"])
    up = snap_xy([(0.16, -0.163), (0.10, -0.145), (0.045, -0.132)], face)
    lo_ = snap_xy([(0.045, -0.236), (0.11, -0.226), (0.165, -0.203)], face)
    midline = np.concatenate([grid_ids[:, front], info["lower"][len(info["lower"]) // 2 :][:1]])
    midline = midline[v[midline, 2] > 0.35]
    mid_up = snap_xy([(0.0, -0.137)], midline)
    mid_lo = snap_xy([(0.0, -0.24)], midline)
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
    wing = snap_xy([(0.095, 0.01), (0.115, -0.035), (0.075, -0.066), (0.02, -0.068)], face)
    mid_sn = snap_xy([(0.0, -0.068)], midline)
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
    right_half = grid_ids[:, : grid.cols // 2]
    far = [int(r[int(np.argmin(v[r, 0]))]) for r in right_half]
    half_f = graph.through([*far[::-1], int(info["pole"])], closed=False)
    lines["front_contour"] = [*half_f, *_mirror_line(half_f[::-1], mirror)[1:]]
    # ears: the outline of the ear seen from the side (convex hull of its projection)
    ear_tris = t[np.isin(t, ear_r).all(axis=1)]
    ear_graph = _Graph(v, ear_tris)
    hull = ConvexHull(v[ear_r][:, 1:])
    hv = [int(ear_r[i]) for i in hull.vertices]
    lines["ear_R"] = ear_graph.through(hv, closed=True)
    lines["ear_L"] = _mirror_line(lines["ear_R"], mirror)
    head.feature_lines = {name: lines[name] for name in FEATURE_LINES}

    # landmarks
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
    head.landmarks = lm

    # muscles: Table 1's numbers verbatim, each end attached to its nearest skin vertex
    for r in rows:
        head.muscles.append(
            {
                "name": r.name, "skin": list(r.skin), "bone": list(r.bone),
                "rs": r.rs, "rf": r.rf, "zone_deg": r.zone_deg, "k": r.k,
                "skin_vertex": _nearest(v, skin_surface, r.skin),
                "bone_vertex": _nearest(v, skin_surface, r.bone),
            }
        )  # fmt: skip
    info["n_skin_all"] = n_skin_all
    head.jaw_weights = _jaw_weights(v, t, info, len(v))
    return head


# --- the packaged asset ---------------------------------------------------------------------


def rig_document(head: GeneratedHead) -> dict[str, Any]:
    """The rig as the JSON document :func:`facers.head.load_head` reads (format version 1),
    written by :func:`facers.head.rig_document` (the jaw weights as generated, float64)."""
    from .head import Head, Jaw, MuscleSpec
    from .head import rig_document as document

    rigged = Head(
        head.vertices.astype(np.float32), head.triangles,
        {name: np.asarray(line, np.int64) for name, line in head.feature_lines.items()},
        {name: FEATURE_LINES[name][0] for name in head.feature_lines},
        {name: FEATURE_LINES[name][1] for name in head.feature_lines},
        head.landmarks, [MuscleSpec(**m) for m in head.muscles],
        Jaw(pivot=head.jaw_pivot, weights=head.jaw_weights.astype(np.float32)),
    )  # fmt: skip
    return document(rigged, weights=head.jaw_weights, generator="facers.headgen")


def write_asset(head: GeneratedHead, directory: Any) -> None:
    """Write ``generic_head.obj`` and ``generic_head.rig.json`` into ``directory``."""
    import json
    from pathlib import Path

    from .head import GENERIC_OBJ, GENERIC_RIG, write_obj

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    write_obj(d / GENERIC_OBJ, head.vertices, head.triangles)
    text = json.dumps(rig_document(head), separators=(",", ":"))
    (d / GENERIC_RIG).write_text(text + "\n", encoding="utf-8")


def main() -> None:
    """Regenerate the packaged asset next to this module (``python -m facers.headgen``)."""
    from pathlib import Path

    head = generate()
    out = Path(__file__).resolve().parent / "data"
    write_asset(head, out)
    print(f"wrote {out}: {len(head.vertices)} vertices, {len(head.triangles)} triangles")


if __name__ == "__main__":
    main()
