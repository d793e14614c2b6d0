"""Synthetic subjects: the generic head reshaped into a random identity, painted and photographed.

:func:`synthetic_subject` gives three orthographic "studio photos" (``front``, ``left``, ``right``;
SPEC §0: the ``left`` photo's camera stands at +x and the nose points to the image's left) of a
head whose ground truth is known exactly: the mesh (the generic head's topology, deformed), the
cameras that took the photos, the texture and texture coordinates that painted it. Tests and the
accuracy benchmark fit :func:`facers.customize` to the photos and compare with ``.mesh``.

Identity (``params``)
---------------------
Every parameter is drawn uniformly from :data:`PARAM_RANGES` (the generic head is ``0`` for the
displacements and ``1`` for the factors; units are the model's, the face is about 1 wide and the
head 2.09 tall from the neck cut to the crown, so 0.03 ≈ 5 mm on a real head). The ranges keep the
face within ordinary adult proportions (roughly ±1.5 standard deviations of Farkas' head and face
measurements for the factors):

========================  ==================  =================================================
name                      range               what it does
========================  ==================  =================================================
``face_width``            0.92 … 1.08         x scale of the whole head
``face_height``           −0.07 … 0.07        relative vertical stretch of the face between
                                              the brows and the chin (full over y = −0.5 …
                                              0.3, fading out by 0.5 and −0.7); neck follows
``nose_length``           −0.035 … 0.035      tip and columella down (+) / up, a little forward
``nose_width``            −0.12 … 0.18        relative widening of the nose and alae
``nose_projection``       −0.04 … 0.04        nose forward (+) / back
``brow_ridge``            −0.015 … 0.03       supraorbital ridges forward (+) / back
``cheekbones``            −0.015 … 0.03       zygomatic prominences outward and forward
``jaw_width``             −0.04 … 0.04        jaw angles (gonion) outward (+) / inward, per side
``chin_projection``       −0.035 … 0.035      chin forward (+) / back
``chin_height``           −0.03 … 0.03        chin down (+) / up
``lip_fullness``          −0.2 … 0.3          relative vertical thickening and protrusion of
                                              the lips (about the lip line)
``ear_size``              0.9 … 1.1           scale of each ear about its root
``ear_height``            −0.035 … 0.035      ears up (+) / down
``ear_depth``             −0.025 … 0.025      ears back (+) / forward
========================  ==================  =================================================

How the mesh is deformed. Each local parameter moves its region by ``amount · w(p)`` with
``w`` a Wendland C² bump (``(1 − r)⁴ (4r + 1)``, ``r`` an ellipsoidal distance from the region's
centre, zero beyond ``r = 1``), placed from the generic head's anatomy and mirrored for paired
regions, so the head stays exactly symmetric and every displacement is C² and local. All local
displacements are evaluated on the generic positions and summed; then the face-height stretch
(a smooth monotone map of y) and the width scale follow. For the ranges above the displacement
field's Jacobian has a spectral norm below 0.55 (measured at the corners of the parameter box;
``tests/test_synthetic.py`` checks < 0.75), so
``p ↦ p + d(p)`` is injective on all of space: no triangle flips, and separate parts (eyeballs,
ears, lips a hair apart) cannot come to intersect.

Appearance (``appearance``)
---------------------------
A procedural texture atlas (1280 × 2048 RGB): rows 0–1023 are a cylindrical projection of the
skin around the y axis (column ∝ azimuth atan2(x, z) over −π − δ … π + δ, row ∝ y from the crown
to the neck cut), so per-corner coordinates can unwrap the seam at the back of the head and the
poles; the band below holds islands for the two eyeballs (sclera, iris, pupil; orthographic
projection along +z about the eye centre), the ears (projection along x) and the eye sockets
(the skin inside the lid opening, which shows in its corners beyond the eyeball: painted as the
eye's white with a pink caruncle inwards, so the visible fissure runs from corner to corner).
Brows, lips, lash lines, cheeks and the hairline are painted from the generic head's feature
lines and landmarks projected into the atlas, so they sit on the right geometry, and move with
it. Per seed: skin tone (light to dark), hair, brow, iris and lip colours, hairline height,
low-frequency blotches and fine noise. Each view gets its own exposure (0.92 … 1.08) and white
balance (0.975 … 1.025 per channel), the product clipped to per-channel gains in 0.9 … 1.1 and
applied to the whole photo (background included), to exercise seam blending. Lighting is a
studio set-up (mostly ambient, a soft key light from the camera's upper left).

Notes for fitting. Hair is only painted on the scalp (a short cut), never modelled: silhouettes
are the skull's. The rig's feature lines are shortest paths on the mesh grid and zigzag by about
a grid step (≈ 0.01); the painted brows, lips and lash lines follow smooth least-squares fits of
them (brows centred on the brow line, lips filling the mouth contour, lash lines on the edge of
the lid opening), so image contours lie within about a grid step of the lines' projections.
The three cameras share one scale (pixels per model unit), chosen so the largest of the three
projected extents fills the photo less a 6 % margin; each view is centred on its own box, so
the head spans the same rows in every photo.

Everything depends only on ``seed`` (NumPy's PCG64 streams), so the same seed gives the same
subject, bit for bit.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from functools import lru_cache
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .head import Head, Jaw, load_generic
from .headgen.anatomy import _almond
from .render import Camera, Light, render, view_rotation

__all__ = ["PARAM_RANGES", "PHOTO_VIEWS", "SyntheticSubject", "deform", "synthetic_subject"]

F64 = NDArray[np.float64]

#: The three photos, in the order of :attr:`SyntheticSubject.cameras`.
PHOTO_VIEWS: tuple[str, ...] = ("front", "left", "right")

#: Identity parameters and their (low, high) ranges; see the module docstring.
PARAM_RANGES: Mapping[str, tuple[float, float]] = MappingProxyType(
    {
        "face_width": (0.92, 1.08),
        "face_height": (-0.07, 0.07),
        "nose_length": (-0.035, 0.035),
        "nose_width": (-0.12, 0.18),
        "nose_projection": (-0.04, 0.04),
        "brow_ridge": (-0.015, 0.03),
        "cheekbones": (-0.015, 0.03),
        "jaw_width": (-0.04, 0.04),
        "chin_projection": (-0.035, 0.035),
        "chin_height": (-0.03, 0.03),
        "lip_fullness": (-0.2, 0.3),
        "ear_size": (0.9, 1.1),
        "ear_height": (-0.035, 0.035),
        "ear_depth": (-0.025, 0.025),
    }
)

#: The generic head's parameter values (no deformation).
NEUTRAL: Mapping[str, float] = MappingProxyType(
    {k: (1.0 if k in ("face_width", "ear_size") else 0.0) for k in PARAM_RANGES}
)

#: Per-view gain range (exposure × white balance, per channel).
GAIN_RANGE = (0.9, 1.1)
#: Plain studio background (before the per-view gain).
BACKGROUND = (226, 228, 231)
#: Studio light: mostly ambient, a soft key light from the camera's upper left and front.
STUDIO_LIGHT = Light(direction=(-0.35, -0.45, -1.0), ambient=0.58, diffuse=0.47)
#: Free border around the head in each photo, as a fraction of the image side.
MARGIN = 0.06

# --- the deformation ----------------------------------------------------------------------------

# Regions: (centre of the subject's-left copy, ellipsoid radii). Placed on the generic head
# (headgen's anatomy: cheekbone at x ≈ 0.45, y ≈ 0.1; gonion at x ≈ 0.39, y ≈ −0.4; ear root at
# x ≈ 0.49, y ≈ 0.17).
_NOSE = ((0.0, 0.0, 0.8), (0.25, 0.26, 0.3))
_NOSE_WING = ((0.0, -0.01, 0.62), (0.25, 0.14, 0.25))
_BROW = ((0.18, 0.43, 0.6), (0.3, 0.14, 0.22))
_CHEEK = ((0.41, 0.12, 0.42), (0.17, 0.14, 0.2))
_JAW = ((0.38, -0.4, 0.1), (0.2, 0.22, 0.32))
_CHIN = ((0.0, -0.47, 0.5), (0.28, 0.22, 0.28))
_LIPS = ((0.0, -0.18, 0.62), (0.26, 0.12, 0.16))
_LIP_LINE_Y = -0.18
_EAR_ROOT = (0.49, 0.17, -0.02)
_EAR_RADII = (0.16, 0.27, 0.17)
#: The ear region moves rigidly up to this ellipsoidal radius, then fades out by _EAR_FADE.
_EAR_PLATEAU, _EAR_FADE = 1.0, 2.7
#: The face-height stretch acts fully between these heights, fading out over _FH_FADE.
_FH_TOP, _FH_BOTTOM, _FH_FADE = 0.3, -0.5, 0.2


def _wendland(r: F64) -> F64:
    """Wendland's C² function: 1 at 0, 0 from 1 on, max |w'| = 2.1 (at r = 1/4)."""
    s = np.clip(1.0 - r, 0.0, None)
    out: F64 = s**4 * (4.0 * r + 1.0)
    return out


def _radius(p: F64, centre: tuple[float, ...], radii: tuple[float, ...]) -> F64:
    d = (p - np.asarray(centre)) / np.asarray(radii)
    return np.sqrt(np.einsum("ij,ij->i", d, d))  # type: ignore[no-any-return]


def _bump(p: F64, region: tuple[tuple[float, ...], tuple[float, ...]]) -> F64:
    return _wendland(_radius(p, *region))


def _pair(p: F64, region: tuple[tuple[float, ...], tuple[float, ...]]) -> tuple[F64, F64]:
    """Weights of a region and of its mirror image (x → −x): (left, right)."""
    (cx, cy, cz), radii = region
    return _bump(p, ((cx, cy, cz), radii)), _bump(p, ((-cx, cy, cz), radii))


def _ear_weights(p: F64) -> tuple[F64, F64, F64, F64]:
    """Plateau weights of the two ear regions and the offsets from each ear root."""
    out = []
    for sx in (1.0, -1.0):
        root = (sx * _EAR_ROOT[0], _EAR_ROOT[1], _EAR_ROOT[2])
        r = _radius(p, root, _EAR_RADII)
        w = _wendland(np.clip((r - _EAR_PLATEAU) / (_EAR_FADE - _EAR_PLATEAU), 0.0, None))
        out.append(w)
    return out[0], out[1], p - np.array(_EAR_ROOT), p - np.array([-_EAR_ROOT[0], *_EAR_ROOT[1:]])


def _face_height_offset(y: F64, amount: float) -> F64:
    """y-offset of the face-height stretch: dy/dy' = 1 + amount·window(y), window a smooth
    plateau on [_FH_BOTTOM, _FH_TOP]; zero above the window, constant below it."""
    grid = np.linspace(-1.5, 1.5, 3001)
    up = np.clip((_FH_TOP + _FH_FADE - grid) / _FH_FADE, 0.0, 1.0)
    down = np.clip((grid - (_FH_BOTTOM - _FH_FADE)) / _FH_FADE, 0.0, 1.0)
    window = (up * up * (3 - 2 * up)) * (down * down * (3 - 2 * down))
    # offset(y) = −amount·∫_y^∞ window (offset 0 above the window, negative below for amount > 0)
    step = grid[1] - grid[0]
    tail = np.concatenate([np.cumsum(window[::-1])[::-1][1:], [0.0]]) * step
    tail += 0.5 * window * step  # trapezoid correction
    return -amount * np.interp(y, grid, tail)  # type: ignore[no-any-return]


def deform(points: Any, params: Mapping[str, float]) -> F64:
    """Apply a synthetic identity to points of the generic head's frame.

    Parameters
    ----------
    points : (n, 3) float
        Points in the model frame (SPEC §0), e.g. the generic head's vertices or rig points.
    params : mapping
        Values for :data:`PARAM_RANGES` (missing names take their :data:`NEUTRAL` value).

    Returns
    -------
    (n, 3) float64
        The deformed points. The map is smooth, symmetric under x → −x and, for parameters
        within their ranges, injective (see the module docstring).
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    q = {**NEUTRAL, **params}
    d = np.zeros_like(p)
    # nose: length (down and a little forward), projection (forward), width (x scale)
    w = _bump(p, _NOSE)
    d[:, 1] -= q["nose_length"] * w
    d[:, 2] += (q["nose_projection"] + 0.3 * q["nose_length"]) * w
    d[:, 0] += q["nose_width"] * p[:, 0] * _bump(p, _NOSE_WING)
    # brow ridge (forward), cheekbones (outward and forward), jaw angles (outward)
    wl, wr = _pair(p, _BROW)
    d[:, 2] += q["brow_ridge"] * (wl + wr)
    wl, wr = _pair(p, _CHEEK)
    d[:, 0] += 0.7 * q["cheekbones"] * (wl - wr)
    d[:, 2] += 0.7 * q["cheekbones"] * (wl + wr)
    wl, wr = _pair(p, _JAW)
    d[:, 0] += q["jaw_width"] * (wl - wr)
    # chin
    w = _bump(p, _CHIN)
    d[:, 1] -= q["chin_height"] * w
    d[:, 2] += q["chin_projection"] * w
    # lips: vertical scale about the lip line, and protrusion
    w = _bump(p, _LIPS)
    d[:, 1] += q["lip_fullness"] * (p[:, 1] - _LIP_LINE_Y) * w
    d[:, 2] += 0.06 * q["lip_fullness"] * w
    # ears: scale about the root, then move; the skin around follows smoothly
    wl, wr, ol, orr = _ear_weights(p)
    s = q["ear_size"] - 1.0
    move = np.array([0.0, q["ear_height"], -q["ear_depth"]])
    d += (s * ol + move) * wl[:, None] + (s * orr + move) * wr[:, None]
    out = p + d
    out[:, 1] += _face_height_offset(out[:, 1], q["face_height"])
    out[:, 0] *= q["face_width"]
    return out


# --- identity and appearance --------------------------------------------------------------------

#: Skin tones from light to dark (sRGB), interpolated per seed.
_SKIN_TONES = np.array(
    [[246, 222, 204], [238, 200, 172], [224, 178, 142], [200, 150, 110], [170, 118, 82],
     [130, 88, 60], [92, 60, 42]], dtype=np.float64,
)  # fmt: skip
_HAIR = np.array(
    [[28, 22, 20], [52, 36, 28], [88, 60, 40], [140, 100, 62], [196, 160, 110], [150, 146, 140]],
    dtype=np.float64,
)
_IRIS = np.array(
    [[74, 46, 28], [110, 74, 40], [120, 110, 60], [70, 110, 150], [90, 120, 90], [110, 118, 128]],
    dtype=np.float64,
)


def _sample_params(seed: int) -> dict[str, float]:
    rng = np.random.default_rng([seed, 0])
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PARAM_RANGES.items()}


def _sample_appearance(seed: int) -> dict[str, Any]:
    rng = np.random.default_rng([seed, 1])
    t = rng.uniform(0.0, len(_SKIN_TONES) - 1.0)
    i = min(int(t), len(_SKIN_TONES) - 2)
    skin = _SKIN_TONES[i] + (t - i) * (_SKIN_TONES[i + 1] - _SKIN_TONES[i])
    skin = skin * rng.uniform(0.97, 1.03, 3)  # a little hue variation
    # dark skin mostly with dark hair and eyes
    dark = t / (len(_SKIN_TONES) - 1)
    hair_p = [0.55, 0.4, 0, 0, 0, 0.05] if dark > 0.5 else [0.2, 0.3, 0.2, 0.1, 0.12, 0.08]
    hair_k = int(rng.choice(len(_HAIR), p=hair_p))
    iris_k = int(rng.integers(0, 2)) if dark > 0.5 else int(rng.integers(0, len(_IRIS)))
    hair = _HAIR[hair_k] * rng.uniform(0.9, 1.1)
    brow = np.minimum(hair, _HAIR[hair_k] * 0.8 + 10.0)
    lip = skin * np.array([0.86, 0.6, 0.62]) + np.array([18.0, 0.0, 4.0])
    gains = rng.uniform(0.92, 1.08, (3, 1)) * rng.uniform(0.975, 1.025, (3, 3))
    gains = np.clip(gains, *GAIN_RANGE)
    return {
        "skin_rgb": tuple(float(c) for c in np.clip(skin, 0, 255)),
        "hair_rgb": tuple(float(c) for c in np.clip(hair, 0, 255)),
        "brow_rgb": tuple(float(c) for c in np.clip(brow, 0, 255)),
        "iris_rgb": tuple(float(c) for c in _IRIS[iris_k] * rng.uniform(0.9, 1.1)),
        "lip_rgb": tuple(float(c) for c in np.clip(lip, 0, 255)),
        "hairline": float(rng.uniform(0.74, 0.84)),
        "brow_thickness": float(rng.uniform(0.03, 0.045)),
        "gains": {v: tuple(float(g) for g in gains[k]) for k, v in enumerate(PHOTO_VIEWS)},
        "noise_seed": int(rng.integers(0, 2**31)),
    }


# --- the texture atlas --------------------------------------------------------------------------

TEX_W, TEX_H = 2048, 1280
#: Rows of the cylindrical skin map; the band below holds the eye and ear islands.
CYL_H = 1024
#: Extra azimuth on each side of ±π, so per-corner coordinates can unwrap the seam.
SEAM_PAD = math.radians(12.0)
CYL_Y_TOP, CYL_Y_BOTTOM = 1.13, -1.0
#: Islands: (col0, row0, side) in texels.
EYE_ISLANDS = {"L": (0, CYL_H, 256), "R": (256, CYL_H, 256)}
EAR_ISLAND = (512, CYL_H, 256)
#: The eye sockets (the skin inside the lid opening, behind the lids), both folded onto x ≥ 0 and
#: projected along z: the cylindrical map folds them onto the lids in front of them.
SOCKET_ISLAND = (768, CYL_H, 256)
SOCKET_X, SOCKET_Y, SOCKET_SPAN = 0.08, 0.42, 0.28
#: Iris and pupil radii, as sines of the angle from the eyeball's front pole.
IRIS_R, PUPIL_R = 0.5, 0.2


def _theta_to_u(theta: F64) -> F64:
    out: F64 = (theta + math.pi + SEAM_PAD) / (2 * math.pi + 2 * SEAM_PAD)
    return out


def _y_to_v(y: F64) -> F64:
    out: F64 = (CYL_Y_TOP - y) / (CYL_Y_TOP - CYL_Y_BOTTOM) * (CYL_H / TEX_H)
    return out


def _texel(points: F64) -> NDArray[np.float32]:
    """Texel (col, row) of skin points in the cylindrical map (for painting)."""
    theta = np.arctan2(points[:, 0], points[:, 2])
    return np.stack([_theta_to_u(theta) * TEX_W - 0.5, _y_to_v(points[:, 1]) * TEX_H - 0.5], 1)


@dataclass(frozen=True)
class _Layout:
    uv: NDArray[np.float32]
    uv_triangles: NDArray[np.int64]
    eye_centres: F64  # (2, 3): left, right
    ear_vertices: NDArray[np.int64]


@lru_cache(maxsize=1)
def _layout() -> _Layout:
    """Texture coordinates of the generic head (the same for every subject)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    head = load_generic()
    v = head.vertices.astype(np.float64)
    t = head.triangles
    n = len(v)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]]])
    _, label = connected_components(
        coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)), directed=False
    )
    skin_label = label[head.landmarks["nose_tip"]]
    uv = np.zeros((n, 2))
    theta = np.arctan2(v[:, 0], v[:, 2])
    uv[:, 0] = _theta_to_u(theta)
    uv[:, 1] = _y_to_v(v[:, 1])
    eye_centres = []
    ears = []
    for lab in np.unique(label):
        if lab == skin_label:
            continue
        idx = np.flatnonzero(label == lab)
        c = v[idx].mean(axis=0)
        if abs(c[0]) > 0.4:  # an ear: projected along x into the ear island
            ears.append(idx)
            c0, r0, side = EAR_ISLAND
            zz = (v[idx, 2] + 0.2) / 0.4
            yy = (0.45 - v[idx, 1]) / 0.55
            uv[idx, 0] = (c0 + side * np.clip(zz, 0, 1)) / TEX_W
            uv[idx, 1] = (r0 + side * np.clip(yy, 0, 1)) / TEX_H
        else:  # an eyeball: projected along z about its centre
            c = np.array([c[0], c[1], v[idx, 2].min() + np.ptp(v[idx, 1]) / 2])
            eye_centres.append(c)
            d = v[idx] - c
            d /= np.linalg.norm(d, axis=1, keepdims=True)
            c0, r0, side = EYE_ISLANDS["L" if c[0] > 0 else "R"]
            uv[idx, 0] = (c0 + side * (0.5 + 0.48 * d[:, 0])) / TEX_W
            uv[idx, 1] = (r0 + side * (0.5 - 0.48 * d[:, 1])) / TEX_H
    # the sockets: skin inside the lid opening
    cyl_uv = uv.copy()
    socket = (label == skin_label) & (_almond(v[:, 0], v[:, 1]) < 0.0) & (v[:, 2] > 0.0)
    c0, r0, side = SOCKET_ISLAND
    uv[socket, 0] = (c0 + side * (np.abs(v[socket, 0]) - SOCKET_X) / SOCKET_SPAN) / TEX_W
    uv[socket, 1] = (r0 + side * (SOCKET_Y - v[socket, 1]) / SOCKET_SPAN) / TEX_H
    # Per-corner coordinates where the skin's azimuth is discontinuous: the seam at the back
    # (θ = ±π) and the centres of the fans at the crown and the neck cap (the grid's poles, each
    # joined to a whole ring of 144 vertices), whose azimuth is arbitrary: there a corner takes
    # the mean azimuth of its triangle's other two corners.
    skin_tri = label[t[:, 0]] == skin_label
    corner_theta = theta[t]
    fan_centre = (np.bincount(t.ravel(), minlength=n) >= 40) & (label == skin_label)
    on_axis = fan_centre[t]
    ct = corner_theta.copy()
    ref = np.where(on_axis[:, 0], np.where(on_axis[:, 1], ct[:, 2], ct[:, 1]), ct[:, 0])
    ct = ref[:, None] + (ct - ref[:, None] + math.pi) % (2 * math.pi) - math.pi
    others = np.where(on_axis, np.nan, ct)
    mean_other = np.nanmean(np.where(np.isnan(others).all(1, keepdims=True), 0.0, others), 1)
    ct = np.where(on_axis, mean_other[:, None], ct)
    shift = np.where(ct.max(1) > math.pi + SEAM_PAD, -2 * math.pi, 0.0)
    shift = np.where(ct.min(1) < -math.pi - SEAM_PAD, 2 * math.pi, shift)
    ct = ct + shift[:, None]
    changed = skin_tri[:, None] & (np.abs(ct - corner_theta) > 1e-9)
    uv_tri = t.copy()
    rows, cols = np.nonzero(changed)
    extra = np.stack([_theta_to_u(ct[rows, cols]), uv[t[rows, cols], 1]], axis=1)
    uv_tri[rows, cols] = n + np.arange(len(rows))
    # triangles across the opening's edge keep the cylindrical map at their socket corners
    mixed = socket[t].any(axis=1) & ~socket[t].all(axis=1)
    rows, cols = np.nonzero(mixed[:, None] & socket[t] & (uv_tri < n))
    extra = np.concatenate([extra, cyl_uv[t[rows, cols]]])
    uv_tri[rows, cols] = n + len(extra) - len(rows) + np.arange(len(rows))
    uv_all = np.concatenate([uv, extra]).astype(np.float32)
    uv_all.setflags(write=False)
    uv_tri.setflags(write=False)
    order = np.argsort([-c[0] for c in eye_centres])  # left (+x) first
    return _Layout(
        uv=uv_all,
        uv_triangles=uv_tri,
        eye_centres=np.asarray(eye_centres)[order],
        ear_vertices=np.concatenate(ears),
    )


def _smooth_noise(
    rng: np.random.Generator, shape: tuple[int, int], cells: tuple[int, int]
) -> NDArray[np.float32]:
    coarse = rng.standard_normal(cells, dtype=np.float32)
    out = cv2.resize(coarse, (shape[1], shape[0]), interpolation=cv2.INTER_CUBIC)
    return np.asarray(out, dtype=np.float32)


def _blend(tex: NDArray[np.float32], mask: NDArray[np.float32], color: Any) -> None:
    """tex ← tex·(1 − mask) + color·mask, in place, over the bounding box of the mask."""
    c0, r0, w, h = cv2.boundingRect((mask > 1e-3).astype(np.uint8))
    if w == 0 or h == 0:
        return
    m = mask[r0 : r0 + h, c0 : c0 + w, None]
    roi = tex[r0 : r0 + h, c0 : c0 + w]
    roi *= 1.0 - m
    roi += m * np.asarray(color, dtype=np.float32)


def _stroke_mask(points: NDArray[np.float32], radii: F64, blur: float) -> NDArray[np.float32]:
    """A soft mask of round-capped segments through ``points`` with per-point radii (texels)."""
    mask = np.zeros((TEX_H, TEX_W), np.float32)
    for k in range(len(points) - 1):
        a, b = points[k], points[k + 1]
        r = 0.5 * (radii[k] + radii[k + 1])
        for s in np.linspace(0.0, 1.0, 4):
            c = a + s * (b - a)
            centre = (round(c[0] * 4), round(c[1] * 4))
            cv2.circle(mask, centre, round(r * 4), 1.0, -1, cv2.LINE_AA, shift=2)
    return _blur_roi(mask, blur)


def _blur_roi(mask: NDArray[np.float32], blur: float) -> NDArray[np.float32]:
    """Gaussian blur of a sparse mask, computed over its bounding box only; clipped to [0, 1]."""
    c0, r0, w, h = cv2.boundingRect((mask > 0).astype(np.uint8))
    pad = math.ceil(4 * blur) + 1
    r0, c0 = max(r0 - pad, 0), max(c0 - pad, 0)
    r1, c1 = min(r0 + h + 2 * pad, TEX_H), min(c0 + w + 2 * pad, TEX_W)
    mask[r0:r1, c0:c1] = np.clip(cv2.GaussianBlur(mask[r0:r1, c0:c1], (0, 0), blur), 0, 1)
    return mask


def _smooth_curve(points: F64, xs: F64, deg: int, even: bool = False) -> F64:
    """Points (len(xs), 3) on a least-squares polynomial fit y(x), z(x) through ``points``.

    The rig's feature lines are shortest paths on the mesh grid and zigzag by a grid step; the
    painted features follow these smooth fits instead."""
    x = points[:, 0]
    powers = np.arange(0, deg + 1, 2 if even else 1)
    basis = x[:, None] ** powers
    coef, *_ = np.linalg.lstsq(basis, points[:, 1:], rcond=None)
    out = np.empty((len(xs), 3))
    out[:, 0] = xs
    out[:, 1:] = (xs[:, None] ** powers) @ coef
    return out


def _paint_sockets(tex: NDArray[np.float32], skin: NDArray[np.float32]) -> None:
    """The socket island (:data:`SOCKET_ISLAND`): the eye's white, a pink caruncle at the inner
    corner (x ≤ 0.14) and the shadowed lid margin (half-way from skin to lash colour) at the
    very edge of the opening."""
    c0, r0, side = SOCKET_ISLAND
    xx = SOCKET_X + (np.arange(side, dtype=np.float32) + 0.5) / side * SOCKET_SPAN
    yy = SOCKET_Y - (np.arange(side, dtype=np.float32) + 0.5) / side * SOCKET_SPAN
    x, y = np.meshgrid(xx, yy)
    patch = np.empty((side, side, 3), np.float32)
    patch[:] = (232.0, 224.0, 218.0)
    caruncle = (0.7 * np.clip((0.145 - x) / 0.025, 0, 1)).astype(np.float32)
    _blend(patch, caruncle, (205.0, 140.0, 135.0))
    edge = np.clip((_almond(x, y) + 0.006) / 0.006, 0, 1).astype(np.float32)
    _blend(patch, edge, 0.5 * (skin + np.array([30.0, 24.0, 22.0], np.float32)))
    tex[r0 : r0 + side, c0 : c0 + side] = patch


def _make_periodic(tex: NDArray[np.float32]) -> None:
    """Make the two copies of the azimuths within ``SEAM_PAD`` of the back (θ = ±π) equal, so
    the seam's per-corner coordinates see the same colours as the vertex coordinates: across the
    band the shared value cross-fades from one copy to the other, staying continuous with the
    texels on either side."""
    period = round(TEX_W * 2 * math.pi / (2 * math.pi + 2 * SEAM_PAD))  # texels per 360°
    band = TEX_W - period
    w = ((np.arange(band) + 0.5) / band).astype(np.float32)[None, :, None]
    rows = slice(0, CYL_H)
    shared = (1.0 - w) * tex[rows, period:] + w * tex[rows, :band]
    tex[rows, period:] = shared
    tex[rows, :band] = shared


def _paint_texture(appearance: Mapping[str, Any]) -> NDArray[np.uint8]:
    """The atlas of one appearance (float32 painting, uint8 result)."""
    head = load_generic()
    v = head.vertices.astype(np.float64)
    lm, fl = head.landmarks, head.feature_lines
    rng = np.random.default_rng(appearance["noise_seed"])
    skin = np.asarray(appearance["skin_rgb"], dtype=np.float32)
    # skin with low-frequency blotches (±2.5 %) and fine grain (±2 %)
    shade = 1.0 + 0.025 * _smooth_noise(rng, (TEX_H, TEX_W), (14, 24))
    shade += 0.02 * rng.standard_normal((TEX_H, TEX_W), dtype=np.float32)
    tex = shade[..., None] * skin
    # cheeks: a little redder
    blush = np.zeros((TEX_H, TEX_W), np.float32)
    for sx in (1.0, -1.0):
        c = _texel(np.array([[sx * 0.3, 0.05, 0.58]]))[0]
        r0, r1, c0, c1 = int(c[1]) - 100, int(c[1]) + 100, int(c[0]) - 150, int(c[0]) + 150
        yy, xx = np.mgrid[r0:r1, c0:c1].astype(np.float32)
        blush[r0:r1, c0:c1] = 0.12 * np.exp(-(((xx - c[0]) / 60) ** 2 + ((yy - c[1]) / 40) ** 2))
    _blend(tex, blush, skin * np.array([1.02, 0.8, 0.8]))
    # hair: above a hairline that runs across the forehead, back along the temples, down to the
    # sideburns, over the ears and down to the nape (azimuth in degrees from the front → y)
    yf = appearance["hairline"]
    knots_deg = [0, 25, 45, 55, 62, 66, 70, 76, 80, 104, 112, 125, 150, 180]
    knots_y = [yf, yf + 0.015, yf - 0.02, yf - 0.06, yf - 0.1, 0.55, 0.3, 0.3, 0.46, 0.46, 0.3,
               0.08, -0.06, -0.1]  # fmt: skip
    theta = (np.arange(TEX_W) + 0.5) / TEX_W * (2 * math.pi + 2 * SEAM_PAD) - math.pi - SEAM_PAD
    line_y = np.interp(np.degrees(np.abs(np.angle(np.exp(1j * theta)))), knots_deg, knots_y)
    y_of_row = CYL_Y_TOP - (np.arange(CYL_H) + 0.5) / CYL_H * (CYL_Y_TOP - CYL_Y_BOTTOM)
    hair = np.zeros((TEX_H, TEX_W), np.float32)
    hair[:CYL_H] = np.clip((y_of_row[:, None] - line_y[None, :]) / 0.012 + 0.5, 0.0, 1.0)
    hair = np.asarray(cv2.GaussianBlur(hair, (0, 0), 1.5), dtype=np.float32)
    strands = 1.0 + 0.12 * cv2.GaussianBlur(
        rng.standard_normal((TEX_H, TEX_W), dtype=np.float32), (0, 0), 1.0, sigmaY=3.0
    )
    hair_col = np.asarray(appearance["hair_rgb"], dtype=np.float32)
    tex *= (1.0 - hair)[..., None]
    tex += (hair * strands)[..., None] * hair_col
    # brows: centred on (a smooth fit of) the brow feature line; a full head at the inner end,
    # a thin tail
    brow_thick = appearance["brow_thickness"] * CYL_H / (CYL_Y_TOP - CYL_Y_BOTTOM)
    for side in ("L", "R"):
        sx = 1.0 if side == "L" else -1.0
        line = v[fl[f"brow_{side}"]] * [sx, 1.0, 1.0]
        x0, x1 = v[lm[f"brow_inner_{side}"], 0] * sx, v[lm[f"brow_outer_{side}"], 0] * sx
        curve = _smooth_curve(line, np.linspace(x0, x1 + 0.02, 28), 2)
        s = np.linspace(0.0, 1.0, len(curve))
        curve[:, 0] *= sx
        pts = _texel(curve)
        radii = 0.5 * brow_thick * (0.85 + 0.35 * np.sin(np.pi * np.clip(s, 0, 0.5))
                                    - 0.75 * s**2)  # fmt: skip
        mask = _stroke_mask(pts, radii, 2.0)
        mask *= np.clip(0.85 * strands, 0.0, 1.0)
        _blend(tex, mask, appearance["brow_rgb"])
    # lips: smooth fits of the upper and lower vermilion outlines, a darker lip line between
    mouth = v[fl["mouth"]]
    xc = float(v[lm["mouth_corner_L"], 0])
    corners = v[[lm["mouth_corner_R"], lm["mouth_corner_L"]]]
    xs = np.linspace(-xc, xc, 41)
    y_mid = float(v[lm["mouth_corner_L"], 1])
    upper = _smooth_curve(np.concatenate([mouth[mouth[:, 1] > y_mid], corners]), xs, 4, True)
    lower = _smooth_curve(np.concatenate([mouth[mouth[:, 1] < y_mid], corners]), xs, 4, True)
    upper[:, 1] -= 0.006 * np.exp(-((xs / 0.025) ** 2))  # the cupid's bow
    lips = _texel(np.concatenate([upper, lower[::-1]]))
    mask = np.zeros((TEX_H, TEX_W), np.float32)
    cv2.fillPoly(mask, [np.round(lips * 4).astype(np.int32)], 1.0, cv2.LINE_AA, shift=2)
    mask = _blur_roi(mask, 1.8) * 0.85
    _blend(tex, mask, appearance["lip_rgb"])
    stomion = _texel(_smooth_curve(np.concatenate([corners, v[[lm["upper_lip_mid"]]]]), xs, 2))
    radii = 0.5 + 0.6 * np.cos(xs / xc * np.pi / 2)
    _blend(tex, _stroke_mask(stomion, radii, 0.8) * 0.7, np.asarray(appearance["lip_rgb"]) * 0.45)
    # eyes: the socket behind the lids, which shows in the opening's corners beyond the eyeball,
    # painted as the eye's white (a pinker caruncle inwards), so that the visible fissure runs
    # from corner to corner of the opening, as on a person, and not just across the eyeball
    _paint_sockets(tex, skin)
    # lash lines along the upper lid margin (darker, thicker outwards), a faint lower one
    for side in ("L", "R"):
        sx = 1.0 if side == "L" else -1.0
        p = v[fl[f"eye_{side}"]] * [sx, 1.0, 1.0]
        a, b = v[lm[f"eye_inner_{side}"]] * [sx, 1, 1], v[lm[f"eye_outer_{side}"]] * [sx, 1, 1]
        mid_y = a[1] + (p[:, 0] - a[0]) / (b[0] - a[0]) * (b[1] - a[1])
        ends = np.stack([a, b])
        xs = np.linspace(a[0], b[0], 30)
        for is_upper, radius, weight, color in (
            (True, 1.4 + 1.4 * np.linspace(0, 1, 30) ** 1.5, 0.9, np.array([30.0, 24.0, 22.0])),
            (False, np.full(30, 0.8), 0.35, np.asarray(skin * 0.55, dtype=np.float64)),
        ):
            sel = p[(p[:, 1] >= mid_y) if is_upper else (p[:, 1] < mid_y)]
            curve = _smooth_curve(np.concatenate([sel, ends, ends]), xs, 3)
            # through the corners exactly: the fit's misses there taken out by a linear ramp
            ramp = np.linspace(0.0, 1.0, len(xs))[:, None]
            curve -= (1.0 - ramp) * (curve[0] - a) + ramp * (curve[-1] - b)
            # the rig's margin runs a grid step outside the opening: move onto the lid's edge
            curve[:, 1] += (-0.007 if is_upper else 0.004) * np.sin(np.linspace(0, np.pi, 30))
            curve[:, 0] *= sx
            _blend(tex, _stroke_mask(_texel(curve), radius, 0.8) * weight, color)
    _make_periodic(tex)
    # eyeball islands: sclera, iris with a darker rim and radial streaks, pupil
    iris = np.asarray(appearance["iris_rgb"], dtype=np.float32)
    for side in ("L", "R"):
        c0, r0, size = EYE_ISLANDS[side]
        yy, xx = np.mgrid[0:size, 0:size].astype(np.float32)
        dx = ((xx + 0.5) / size - 0.5) / 0.48
        dy = -((yy + 0.5) / size - 0.5) / 0.48
        rr = np.hypot(dx, dy)
        patch = np.empty((size, size, 3), np.float32)
        patch[:] = (238.0, 232.0, 226.0)
        # a touch of pink towards the corners of the eye
        _blend(patch, 0.35 * np.clip((np.abs(dx) - 0.55) / 0.4, 0, 1), (220.0, 170.0, 160.0))
        ang = np.arctan2(dy, dx)
        streak = 1.0 + 0.12 * np.sin(ang * 23.0 + 3.0 * rr) * np.sin(ang * 7.0)
        iris_m = np.clip((IRIS_R - rr) * size * 0.48 + 0.5, 0, 1)
        rim = np.clip((rr - 0.75 * IRIS_R) / (0.25 * IRIS_R), 0, 1)
        iris_col = iris * (streak * (1.0 - 0.45 * rim))[..., None]
        patch += iris_m[..., None] * (iris_col - patch)
        _blend(patch, np.clip((PUPIL_R - rr) * size * 0.48 + 0.5, 0, 1), (12.0, 10.0, 10.0))
        tex[r0 : r0 + size, c0 : c0 + size] = patch
    # ear island: skin, a little redder
    c0, r0, size = EAR_ISLAND
    tex[r0 : r0 + size, c0 : c0 + size] *= np.array([1.01, 0.93, 0.93], dtype=np.float32)
    tex += 0.5
    return np.ascontiguousarray(np.clip(tex, 0, 255).astype(np.uint8))


# --- cameras and photos -------------------------------------------------------------------------


def _cameras(vertices: F64, size: int) -> dict[str, Camera]:
    """Orthographic cameras for the photos, with one shared scale (pixels per model unit)."""
    boxes = {}
    for view in PHOTO_VIEWS:
        rot = view_rotation(view)
        q = vertices @ rot.T
        boxes[view] = (rot, q.min(axis=0), q.max(axis=0))
    extent = max(float(np.max((hi - lo)[:2])) for _, lo, hi in boxes.values())
    focal = (1.0 - 2.0 * MARGIN) * size / extent
    principal = np.array([(size - 1) / 2, (size - 1) / 2])
    out = {}
    for view, (rot, lo, hi) in boxes.items():
        centre = (lo + hi) / 2
        diag = float(np.linalg.norm(hi - lo))
        t = np.array([-centre[0], -centre[1], diag - lo[2]])
        out[view] = Camera(rot, t, focal, principal, size, size, "orthographic")
    return out


@dataclass(frozen=True, eq=False)
class SyntheticSubject:
    """A synthetic person: three photos and the ground truth that made them.

    Attributes
    ----------
    seed : int
    front, left, right : (size, size, 3) uint8
        Orthographic photos on a plain background (SPEC §0: ``left`` is taken from +x, the
        nose pointing to the image's left; ``right`` from −x).
    mesh : (N, 3) float32
        Ground-truth vertices, the generic head's topology (:attr:`triangles`).
    triangles : (T, 3) int64
    cameras : mapping view → :class:`facers.Camera`
        The cameras that rendered each photo: ``cameras["left"].project(mesh)`` gives the
        pixels (col, row) where the vertices appear in ``left``.
    texture : (1280, 2048, 3) uint8
        The painted atlas (module docstring).
    uv : (M, 2) float32
        Texture coordinates (v down, as :func:`facers.render` takes them); ``uv[i]`` for
        ``i < N`` belongs to vertex ``i``, the rest are the seam's per-corner copies.
    uv_triangles : (T, 3) int64
        Per-corner indices into ``uv``.
    params : mapping str → float
        The identity (:data:`PARAM_RANGES`).
    appearance : mapping
        Skin, hair, brow, iris and lip colours (RGB 0..255), hairline height and the per-view
        gains (``appearance["gains"][view]``, per channel).
    head : :class:`facers.Head`
        The ground truth as a rigged head: ``mesh`` with the generic head's feature lines and
        landmarks; muscle ends and the jaw pivot moved by the same deformation.
    """

    seed: int
    front: NDArray[np.uint8]
    left: NDArray[np.uint8]
    right: NDArray[np.uint8]
    mesh: NDArray[np.float32]
    triangles: NDArray[np.int64]
    cameras: Mapping[str, Camera]
    texture: NDArray[np.uint8]
    uv: NDArray[np.float32]
    uv_triangles: NDArray[np.int64]
    params: Mapping[str, float]
    appearance: Mapping[str, Any]
    head: Head

    @property
    def vertices(self) -> NDArray[np.float32]:
        """Alias of :attr:`mesh` (so a subject can be passed to :func:`facers.render`)."""
        return self.mesh

    def photo(self, view: str) -> NDArray[np.uint8]:
        """The photo of ``view`` (one of :data:`PHOTO_VIEWS`)."""
        if view not in PHOTO_VIEWS:
            raise InputError(f"view: expected one of {', '.join(PHOTO_VIEWS)}, got {view!r}")
        img: NDArray[np.uint8] = getattr(self, view)
        return img

    def project(self, view: str, points: Any | None = None) -> NDArray[np.float64]:
        """Pixel coordinates (n, 2) float64 (col, row) in the photo of ``view`` of model
        points (n, 3); default: every ground-truth vertex."""
        if view not in PHOTO_VIEWS:
            raise InputError(f"view: expected one of {', '.join(PHOTO_VIEWS)}, got {view!r}")
        return self.cameras[view].project(self.mesh if points is None else points)

    def landmark_pixels(self, view: str) -> dict[str, tuple[float, float]]:
        """Each landmark's ground-truth pixel (col, row) in the photo of ``view``."""
        names = list(self.head.landmarks)
        xy = self.project(view, self.mesh[[self.head.landmarks[k] for k in names]])
        return {k: (float(c), float(r)) for k, (c, r) in zip(names, xy, strict=True)}


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def _check_params(params: Mapping[str, float] | None) -> dict[str, float]:
    if params is None:
        return {}
    if not isinstance(params, Mapping):
        raise InputError(f"params: expected a mapping of name → value, got {type(params).__name__}")
    out = {}
    for k, value in params.items():
        if k not in PARAM_RANGES:
            raise InputError(f"params: unknown parameter {k!r}; known: {', '.join(PARAM_RANGES)}")
        lo, hi = PARAM_RANGES[k]
        try:
            x = float(value)
        except (TypeError, ValueError):
            raise InputError(f"params[{k!r}]: expected a number, got {value!r}") from None
        if not lo <= x <= hi:
            raise InputError(f"params[{k!r}]: {x} is outside its range [{lo}, {hi}]")
        out[k] = x
    return out


def synthetic_subject(
    seed: int,
    *,
    size: int = 1024,
    params: Mapping[str, float] | None = None,
    exposure: bool = True,
    background: tuple[int, int, int] = BACKGROUND,
    light: Light = STUDIO_LIGHT,
) -> SyntheticSubject:
    """A synthetic person photographed from the front and both sides (module docstring).

    Parameters
    ----------
    seed : int
        Chooses the identity and appearance; the same seed gives identical output.
    size : int, default 1024
        Side of the square photos, in pixels (16 … the renderer's maximum).
    params : mapping, optional
        Override some identity parameters (names and ranges in :data:`PARAM_RANGES`); the others
        keep their seeded values. ``params=NEUTRAL`` gives the generic head's shape.
    exposure : bool, default True
        Give each view its own exposure and white balance (gains 0.9 … 1.1 per channel);
        ``False`` renders all three alike.
    background : RGB, default a light neutral grey
    light : facers.Light, default :data:`STUDIO_LIGHT`

    Returns
    -------
    SyntheticSubject

    Raises
    ------
    InputError
        A non-integer seed, a size out of range, an unknown parameter or one outside its range.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    seed = int(seed)
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not 16 <= size:
        raise InputError(f"size: expected an integer ≥ 16, got {size!r}")
    size = int(size)
    identity = {**_sample_params(seed), **_check_params(params)}
    appearance = _sample_appearance(seed)
    generic = load_generic()
    layout = _layout()
    mesh64 = deform(generic.vertices, identity)
    mesh = np.ascontiguousarray(mesh64, dtype=np.float32)
    texture = _paint_texture(appearance)
    cameras = _cameras(mesh64, size)
    photos = {}
    for view in PHOTO_VIEWS:
        img = render(mesh, generic.triangles, camera=cameras[view], texture=texture,
                     uv=layout.uv, uv_triangles=layout.uv_triangles, light=light,
                     background=background, cull_backfaces=True)  # fmt: skip
        if exposure:
            gain = np.asarray(appearance["gains"][view], dtype=np.float32)
            img = np.clip(img * gain + 0.5, 0, 255).astype(np.uint8)
        photos[view] = _readonly(np.ascontiguousarray(img))
    moved = deform(
        np.array([[*m.skin, *m.bone] for m in generic.muscle_specs]).reshape(-1, 3), identity
    ).reshape(-1, 2, 3)
    muscles = [
        m._replace(
            skin=(float(s[0]), float(s[1]), float(s[2])),
            bone=(float(b[0]), float(b[1]), float(b[2])),
        )
        for m, (s, b) in zip(generic.muscle_specs, moved, strict=True)
    ]
    head = Head(
        vertices=_readonly(mesh),
        triangles=generic.triangles,
        feature_lines=dict(generic.feature_lines),
        feature_line_views=dict(generic.feature_line_views),
        feature_line_closed=dict(generic.feature_line_closed),
        landmarks=dict(generic.landmarks),
        muscles=muscles,
        jaw=Jaw(pivot=deform(generic.jaw.pivot[None], identity)[0], weights=generic.jaw.weights),
    )
    appearance_ro = dict(appearance)
    appearance_ro["gains"] = MappingProxyType(appearance["gains"])
    return SyntheticSubject(
        seed=seed,
        front=photos["front"],
        left=photos["left"],
        right=photos["right"],
        mesh=mesh,
        triangles=generic.triangles,
        cameras=MappingProxyType(cameras),
        texture=_readonly(texture),
        uv=layout.uv,
        uv_triangles=layout.uv_triangles,
        params=MappingProxyType(identity),
        appearance=MappingProxyType(appearance_ro),
        head=head,
    )
