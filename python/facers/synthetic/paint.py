"""Painting the texture atlas of one appearance (:func:`_paint_texture`): skin, cheeks, hair,
brows, lips, eye sockets, lash lines and the eyeball and ear islands, placed from the generic
head's feature lines and landmarks projected into the atlas (:mod:`facers.synthetic.atlas`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..head import load_generic
from ..headgen.anatomy import _almond
from .atlas import (
    CYL_H,
    CYL_Y_BOTTOM,
    CYL_Y_TOP,
    EAR_ISLAND,
    EYE_ISLANDS,
    IRIS_R,
    PUPIL_R,
    SEAM_PAD,
    SOCKET_ISLAND,
    SOCKET_SPAN,
    SOCKET_X,
    SOCKET_Y,
    TEX_H,
    TEX_W,
    _texel,
)

F64 = NDArray[np.float64]
F32 = NDArray[np.float32]
#: The generic head's vertices (float64), landmarks and feature lines, as painting reads them.
_Rig = tuple[F64, Mapping[str, int], Mapping[str, Any]]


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
    rig: _Rig = (head.vertices.astype(np.float64), head.landmarks, head.feature_lines)
    rng = np.random.default_rng(appearance["noise_seed"])
    skin = np.asarray(appearance["skin_rgb"], dtype=np.float32)
    tex = _paint_skin(rng, skin)
    strands = _paint_hair(tex, rng, appearance)
    _paint_brows(tex, rig, appearance, strands)
    _paint_lips(tex, rig, appearance)
    # eyes: the socket behind the lids, which shows in the opening's corners beyond the eyeball,
    # painted as the eye's white (a pinker caruncle inwards), so that the visible fissure runs
    # from corner to corner of the opening, as on a person, and not just across the eyeball
    _paint_sockets(tex, skin)
    _paint_lash_lines(tex, rig, skin)
    _make_periodic(tex)
    _paint_eyeballs(tex, appearance)
    # ear island: skin, a little redder
    c0, r0, size = EAR_ISLAND
    tex[r0 : r0 + size, c0 : c0 + size] *= np.array([1.01, 0.93, 0.93], dtype=np.float32)
    tex += 0.5
    return np.ascontiguousarray(np.clip(tex, 0, 255).astype(np.uint8))


def _paint_skin(rng: np.random.Generator, skin: F32) -> F32:
    """The skin: its colour with low-frequency blotches (±2.5 %) and fine grain (±2 %), the
    cheeks a little redder."""
    shade = 1.0 + 0.025 * _smooth_noise(rng, (TEX_H, TEX_W), (14, 24))
    shade += 0.02 * rng.standard_normal((TEX_H, TEX_W), dtype=np.float32)
    tex: F32 = shade[..., None] * skin
    blush = np.zeros((TEX_H, TEX_W), np.float32)
    for sx in (1.0, -1.0):
        c = _texel(np.array([[sx * 0.3, 0.05, 0.58]]))[0]
        r0, r1, c0, c1 = int(c[1]) - 100, int(c[1]) + 100, int(c[0]) - 150, int(c[0]) + 150
        yy, xx = np.mgrid[r0:r1, c0:c1].astype(np.float32)
        blush[r0:r1, c0:c1] = 0.12 * np.exp(-(((xx - c[0]) / 60) ** 2 + ((yy - c[1]) / 40) ** 2))
    _blend(tex, blush, skin * np.array([1.02, 0.8, 0.8]))
    return tex


def _paint_hair(tex: F32, rng: np.random.Generator, appearance: Mapping[str, Any]) -> F32:
    """Hair above a hairline that runs across the forehead, back along the temples, down to the
    sideburns, over the ears and down to the nape (azimuth in degrees from the front → y).
    Returns the strands' brightness (TEX_H, TEX_W), which the brows share."""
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
    strands: F32 = 1.0 + 0.12 * cv2.GaussianBlur(
        rng.standard_normal((TEX_H, TEX_W), dtype=np.float32), (0, 0), 1.0, sigmaY=3.0
    )
    hair_col = np.asarray(appearance["hair_rgb"], dtype=np.float32)
    tex *= (1.0 - hair)[..., None]
    tex += (hair * strands)[..., None] * hair_col
    return strands


def _paint_brows(tex: F32, rig: _Rig, appearance: Mapping[str, Any], strands: F32) -> None:
    """Brows centred on (a smooth fit of) the brow feature line; a full head at the inner end,
    a thin tail."""
    v, lm, fl = rig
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


def _paint_lips(tex: F32, rig: _Rig, appearance: Mapping[str, Any]) -> None:
    """Lips: smooth fits of the upper and lower vermilion outlines, a darker lip line between."""
    v, lm, fl = rig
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


def _paint_lash_lines(tex: F32, rig: _Rig, skin: F32) -> None:
    """Lash lines along the upper lid margin (darker, thicker outwards), a faint lower one."""
    v, lm, fl = rig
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


def _paint_eyeballs(tex: F32, appearance: Mapping[str, Any]) -> None:
    """The eyeball islands: sclera, iris with a darker rim and radial streaks, pupil."""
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
