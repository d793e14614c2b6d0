"""The texture atlas's layout (:mod:`facers.synthetic`'s docstring, "Appearance"): the
cylindrical skin map, the eye, ear and socket islands, and the generic head's texture
coordinates in it with per-corner copies at the seam (:func:`_layout`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import NDArray

from ..head import load_generic
from ..headgen.anatomy import _almond

F64 = NDArray[np.float64]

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
