"""The generic head's shape: signed-distance functions of its skin (SPEC §0) and of an ear.

Parts of :mod:`facers.headgen` (steps 1, 3 and 4 of its docstring): every anatomical constant
and every distance here; :mod:`facers.headgen.mesh` turns them into triangles.
"""

from __future__ import annotations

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


# --- the ear ---------------------------------------------------------------------------------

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
