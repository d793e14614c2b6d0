"""A synthetic subject's identity: the shape parameters (:data:`PARAM_RANGES`, drawn per seed)
and the smooth, symmetric, injective deformation of the generic head they drive
(:func:`deform`; :mod:`facers.synthetic`'s docstring gives the ranges and the construction)."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError

F64 = NDArray[np.float64]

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


def _sample_params(seed: int) -> dict[str, float]:
    rng = np.random.default_rng([seed, 0])
    return {k: float(rng.uniform(lo, hi)) for k, (lo, hi) in PARAM_RANGES.items()}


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
