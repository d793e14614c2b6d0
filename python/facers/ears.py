"""Ear registration in a profile photo (the ear constraints of :mod:`facers.fit.constraints`).

An ear is not a silhouette in any of the three photos, and its snake finds the helix and the
concha alike (:data:`facers.fit.constraints.SNAKE_LINES`), so the generic ear would stay where eq. 1
and the alignment put it: on real faces 50–110 px (7–15 % of the head height) in front of the
person's ear in a profile photo at 1350². Instead the mesh's ear is registered as a picture:

1. The aligned mesh is rendered (grey, Lambert-shaded, :func:`facers.render`) into the photo's
   frame around the ear, so the template has the ear's folds where the mesh has them; once per
   rotation of :data:`EAR_ANGLES` (the mesh turned about the ear's centre in the photo's plane:
   the generic ear leans back more than most people's, :func:`facers.fit.constraints.ear_angles`).
2. Both images become an **orientation field**: the smoothed gradient (g_x, g_y) as its
   doubled-angle vector (g_x² − g_y², 2·g_x·g_y) / |g|. Edges count by their strength and
   direction, not by their polarity, which depends on the light (a fold lit from the front in
   one image is dark in the other).
3. Each template, scaled about its centre by each of :data:`EAR_SCALES`, is matched over
   translations up to ``reach`` pixels, or over a box of them (the fit searches far behind
   the face and little ahead: :func:`facers.fit.constraints.ear_reach`), by normalized
   cross-correlation (:func:`cv2.matchTemplate`, both channels) at half resolution (with
   several angles every :data:`COARSE_SCALE_STEP`-th scale); the best scale and its
   neighbours are matched again at full resolution within :data:`FINE_REACH` pixels of that
   peak, and the best peak is refined to sub-pixel by a parabola through its neighbours. The
   rotation with the best peak wins.

The result (:class:`EarMatch`) is a similarity in the photo's plane (rotation and scale about
the ear's centre and a shift); the fit's constraint stage turns it into eq. 2 targets (y
and z) of the ear line's vertices, which eq. 3 spreads to the ear and the skin around it.
A match whose correlation is below :data:`EAR_MIN_SCORE` is not used (hair over the ear, a
blurred photo) and is reported as such.

Measured at 1024² on synthetic subjects 0–3 (true keypoints): the found shift is within 1 px
and the scale within 0.03 of the truth (correlation 0.5–0.9). On the FRLL profiles the peaks
are 0.25–0.35 and land on the ears (overlays looked at); scales beyond 0.88–1.16 were tried
and rejected: at 0.8 the template locks onto the antihelix inside a larger ear (with rotations,
up to 1.28 and ±25° symmetric: more false peaks, e.g. FRLL 126 R a lobe far below the ear's).

Without rotations (before 2026-12-24) the helix's back and top matched and the generic ear's
lobe stayed behind the person's: on the FRLL-50 fits of main, the person's ear (this search
with ±20° run on the fitted faces) was turned forward by a mean 12°, its lobe a median 4.7 %
of the head height ahead of the fitted lobe, its top 2.7 % behind; and 21 of the 100 profiles
(082, 096, 003, 041, 092, … : dark skin, hair, low contrast) had no usable match at all and
kept eq. 1's ear, 7–15 % of the head height ahead of the person's. Seen from 45° the photo's
lobe and concha, textured onto the skin in front of the fitted ear, made a second, flat ear
(005 L, 068 R). With the rotations, 082's and 101's ears are found (overlays looked at), the
lobes of 001, 013, 021, 045, 068 R lie on the person's; 005 and 126 R still short of it. The
fit searches none by default yet (:data:`facers.fit.constraints.EAR_TURN_FORWARD`: the
profile line's cost).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .render import Camera, render

__all__ = [
    "EAR_ANGLES", "EAR_MIN_SCORE", "EAR_SCALES", "EarMatch", "best_match", "orientation_field",
    "register_ear", "search_ear",
]  # fmt: skip

#: Scales of the generic ear (about its centre, in the photo's plane) that are tried. Adult ear
#: length varies by about ±10 % against head height; eq. 1 already scaled the head.
EAR_SCALES: tuple[float, ...] = (0.88, 0.92, 0.96, 1.0, 1.04, 1.08, 1.12, 1.16)

#: Rotations of the generic ear (degrees, in the photo's plane about its centre) that are tried.
EAR_ANGLES: tuple[float, ...] = tuple(float(a) for a in range(-20, 21, 5))

#: Matches with a lower normalized cross-correlation are not used.
EAR_MIN_SCORE = 0.2

#: The fine search's reach (pixels) around the half-resolution peak.
FINE_REACH = 6

#: With several angles, the coarse search tries every this-many-th of the scales (the fine
#: stage their neighbours): 0.13 s of CPU per ear for 7 angles instead of 0.2 (one angle:
#: 0.03 s, every scale).
COARSE_SCALE_STEP = 2

#: The template is the ear's bounding box grown by this fraction on every side.
TEMPLATE_MARGIN = 0.15


@dataclass(frozen=True)
class EarMatch:
    """The similarity that takes the mesh's ear onto the photo's, in pixels of the photo.

    ``centre`` is the (col, row) the rotation and scale are about (the mesh ear's box centre);
    a point ``q`` of the mesh's ear maps to ``centre + scale·R(angle)·(q − centre) + shift``,
    ``R(angle)`` the rotation by ``angle`` degrees (clockwise on the screen: rows point down).
    ``score`` is the peak normalized cross-correlation in [−1, 1]."""

    centre: tuple[float, float]
    scale: float
    shift: tuple[float, float]
    score: float
    angle: float = 0.0

    @property
    def usable(self) -> bool:
        """Whether the correlation is high enough to use (:data:`EAR_MIN_SCORE`)."""
        return self.score >= EAR_MIN_SCORE

    def apply(self, points: Any) -> NDArray[np.float64]:
        """(n, 2) pixel points of the mesh's ear → where the photo shows them."""
        q = np.asarray(points, np.float64).reshape(-1, 2)
        c = np.asarray(self.centre)
        rot = _rotation(self.angle)
        out: NDArray[np.float64] = c + self.scale * (q - c) @ rot.T + np.asarray(self.shift)
        return out

    def to_json(self) -> dict[str, Any]:
        return {
            "score": round(float(self.score), 4), "scale": round(float(self.scale), 4),
            "angle_deg": round(float(self.angle), 2),
            "shift_px": [round(float(self.shift[0]), 2), round(float(self.shift[1]), 2)],
            "used": self.usable,
        }  # fmt: skip


def orientation_field(image: NDArray[np.uint8], blur: float) -> NDArray[np.float32]:
    """(H, W, 2) float32 doubled-angle gradient field of an RGB or grey uint8 image, smoothed
    by a Gaussian of ``blur`` pixels first (module docstring, step 2)."""
    grey = image if image.ndim == 2 else cv2.cvtColor(image, cv2.COLOR_RGB2GRAY)
    g = cv2.GaussianBlur(grey.astype(np.float32), (0, 0), blur)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1)
    norm = np.hypot(gx, gy) + 1e-3
    return np.dstack([(gx * gx - gy * gy) / norm, 2.0 * gx * gy / norm]).astype(np.float32)


def _peak_offset(res: NDArray[np.float32], x: int, y: int) -> tuple[float, float]:
    """Sub-pixel offset of a correlation peak: a parabola through it and its neighbours."""

    def vertex(a: float, b: float, c: float) -> float:
        den = a - 2.0 * b + c
        return 0.0 if den >= 0 else float(np.clip(0.5 * (a - c) / den, -0.5, 0.5))

    h, w = res.shape
    dx = vertex(res[y, x - 1], res[y, x], res[y, x + 1]) if 0 < x < w - 1 else 0.0
    dy = vertex(res[y - 1, x], res[y, x], res[y + 1, x]) if 0 < y < h - 1 else 0.0
    return dx, dy


def _reach_box(reach: float | tuple[float, float, float, float]) -> tuple[float, ...]:
    """``register_ear``'s ``reach`` as a box of shifts (dx_min, dx_max, dy_min, dy_max)."""
    if isinstance(reach, tuple):
        if len(reach) != 4 or not reach[0] <= reach[1] or not reach[2] <= reach[3]:
            raise InputError(f"reach: expected (dx_min, dx_max, dy_min, dy_max), got {reach!r}")
        return tuple(float(v) for v in reach)
    r = float(reach)
    return (-r, r, -r, r)


def register_ear(
    photo: NDArray[np.uint8],
    points: NDArray[np.float64],
    depth: NDArray[np.float64],
    triangles: NDArray[np.int64],
    ear: NDArray[np.int64],
    reach: float | tuple[float, float, float, float],
    *,
    scales: tuple[float, ...] = EAR_SCALES,
    angles: tuple[float, ...] = EAR_ANGLES,
    blur: float = 2.0,
) -> EarMatch:
    """Register a mesh's ear in a photo: the best of :func:`search_ear`'s matches (the same
    parameters)."""
    return best_match(
        search_ear(
            photo, points, depth, triangles, ear, reach, scales=scales, angles=angles, blur=blur
        )
    )


def search_ear(
    photo: NDArray[np.uint8],
    points: NDArray[np.float64],
    depth: NDArray[np.float64],
    triangles: NDArray[np.int64],
    ear: NDArray[np.int64],
    reach: float | tuple[float, float, float, float],
    *,
    scales: tuple[float, ...] = EAR_SCALES,
    angles: tuple[float, ...] = EAR_ANGLES,
    blur: float = 2.0,
) -> tuple[EarMatch, ...]:
    """Search a mesh's ear in a photo (module docstring): the best match at each of
    ``angles``, in their order.

    Parameters
    ----------
    photo : (H, W, 3) uint8
        The profile photo (normalized, as the projection maps into it).
    points : (N, 2) float64
        Every mesh vertex projected into ``photo`` (col, row).
    depth : (N,) float64
        Each vertex's distance from the camera along its axis, in pixels (larger is farther).
    triangles : (T, 3) int
        The mesh's triangles.
    ear : (m,) int
        The ear's vertices (its mesh component).
    reach : float or (float, float, float, float)
        Largest shift searched, pixels (per axis); or the box of shifts searched,
        ``(dx_min, dx_max, dy_min, dy_max)`` (the fit searches farther behind the face than
        in front of it: :data:`facers.fit.constraints.EAR_REACH`).
    scales : tuple of float
        Template scales tried.
    angles : tuple of float
        Template rotations tried, degrees in the photo's plane about the ear's centre.
    blur : float
        Gaussian σ (pixels) before the gradients.
    """
    if len(ear) < 3:
        raise InputError("ear: expected at least 3 vertices")
    h, w = photo.shape[:2]
    q = points[ear]
    lo, hi = q.min(0), q.max(0)
    centre = 0.5 * (lo + hi)
    box = _reach_box(reach)
    angles = tuple(float(a) for a in angles) or (0.0,)
    # Per angle, the mesh rotated about the ear's centre (in the photo's plane) and its box
    # about that centre: the template's half-extents, the margin around the rotated ear.
    rotated: list[tuple[float, NDArray[np.float64], NDArray[np.float64]]] = []
    for a in angles:
        rot = _rotation(a)
        pts = centre + (points - centre) @ rot.T
        half_a = np.abs(pts[ear] - centre).max(0) * (1.0 + 2.0 * TEMPLATE_MARGIN)
        rotated.append((a, pts, half_a))
    half = np.max([r[2] for r in rotated], axis=0)
    # The window searched: the largest template box plus the shifts, clipped to the photo.
    big = half * max(scales) + 2
    x0 = int(np.floor(max(centre[0] + box[0] - big[0], 0)))
    y0 = int(np.floor(max(centre[1] + box[2] - big[1], 0)))
    x1 = int(np.ceil(min(centre[0] + box[1] + big[0], w)))
    y1 = int(np.ceil(min(centre[1] + box[3] + big[1], h)))
    sizes = [tuple(round(2 * float(v)) for v in half_a) for _, _, half_a in rotated]
    for tw, th in sizes:
        if x1 - x0 <= tw * max(scales) or y1 - y0 <= th * max(scales) or tw < 8 or th < 8:
            raise InputError("ear: its projection is too small or too close to the photo's edge")
    window = orientation_field(photo[y0:y1, x0:x1], blur)
    half_win = np.asarray(
        cv2.resize(window, None, fx=0.5, fy=0.5, interpolation=cv2.INTER_AREA), np.float32
    )
    templates = [
        _template(pts, depth, triangles, centre, tw, th, blur)
        for (_, pts, _), (tw, th) in zip(rotated, sizes, strict=True)
    ]
    step = COARSE_SCALE_STEP if len(angles) > 1 else 1
    return tuple(
        _search_angle(window, half_win, t, scales, centre, box, (x0, y0), angle, step)
        for t, angle in zip(templates, angles, strict=True)
    )


def _search_angle(
    window: NDArray[np.float32], half_win: NDArray[np.float32], template: NDArray[np.float32],
    scales: tuple[float, ...], centre: NDArray[np.float64], box: tuple[float, ...],
    origin: tuple[int, int], angle: float, coarse_step: int = 1,
) -> EarMatch:  # fmt: skip
    """The best match of one rotated template: every scale at half resolution over the whole
    window, then the best scale and its neighbours at full resolution, a few pixels around
    that peak (module docstring, step 3)."""
    x0, y0 = origin
    th, tw = template.shape[:2]
    coarse: tuple[float, int, float, float] | None = None  # peak, scale, centre col, row
    # with several angles every other scale: the fine stage tries each one's neighbours
    for j, sc in list(enumerate(scales))[::coarse_step]:
        sw, sh = max(2, round(0.5 * tw * sc)), max(2, round(0.5 * th * sc))
        if sw >= half_win.shape[1] or sh >= half_win.shape[0]:
            continue
        tpl = cv2.resize(template, (sw, sh), interpolation=cv2.INTER_AREA)
        res = np.asarray(cv2.matchTemplate(half_win, tpl, cv2.TM_CCOEFF_NORMED), np.float32)
        # only the shifts of the box compete (a template centre at 2·p + s of the window)
        sx = x0 + 2.0 * np.arange(res.shape[1]) + sw - centre[0]
        sy = y0 + 2.0 * np.arange(res.shape[0]) + sh - centre[1]
        outside = ((sy < box[2] - 2) | (sy > box[3] + 2))[:, None] | (
            (sx < box[0] - 2) | (sx > box[1] + 2)
        )[None, :]
        res[outside | ~np.isfinite(res)] = -2.0
        _, peak, _, (px, py) = cv2.minMaxLoc(res)
        if peak > -2.0 and (coarse is None or peak > coarse[0]):
            coarse = (float(peak), j, 2.0 * (px + 0.5 * sw), 2.0 * (py + 0.5 * sh))
    best = (-2.0, 1.0, 0.0, 0.0)  # peak, scale, shift col, row
    if coarse is not None:
        _, j0, ccol, crow = coarse
        for sc in scales[max(0, j0 - 1) : j0 + 2]:
            sw, sh = round(tw * sc), round(th * sc)
            tpl = cv2.resize(template, (sw, sh), interpolation=cv2.INTER_LINEAR)
            ax = int(max(0, round(ccol - 0.5 * sw) - FINE_REACH))
            ay = int(max(0, round(crow - 0.5 * sh) - FINE_REACH))
            sub = window[ay : ay + sh + 2 * FINE_REACH, ax : ax + sw + 2 * FINE_REACH]
            if sub.shape[0] < sh or sub.shape[1] < sw:
                continue
            res = np.asarray(cv2.matchTemplate(sub, tpl, cv2.TM_CCOEFF_NORMED), np.float32)
            _, peak, _, (px, py) = cv2.minMaxLoc(res)
            if not np.isfinite(peak) or peak <= best[0]:  # a flat window has no correlation
                continue
            dx, dy = _peak_offset(res, px, py)
            # The scaled template's centre in the photo, against the mesh ear's centre.
            cx = x0 + ax + px + dx + 0.5 * sw
            cy = y0 + ay + py + dy + 0.5 * sh
            best = (float(peak), sw / tw, cx - centre[0], cy - centre[1])
    score, scale, sx, sy = best
    # A peak beyond the box is no peak: the ear is farther than searched.
    if not (box[0] - 1 <= sx <= box[1] + 1 and box[2] - 1 <= sy <= box[3] + 1):
        score = min(score, -1.0)
    return EarMatch((float(centre[0]), float(centre[1])), float(scale), (sx, sy), score, angle)


def best_match(matches: Sequence[EarMatch]) -> EarMatch:
    """The match of highest correlation among :func:`search_ear`'s (one per angle)."""
    if not matches:
        raise InputError("matches: expected at least one")
    return max(matches, key=lambda m: m.score)


def _rotation(degrees: float) -> NDArray[np.float64]:
    """The 2 × 2 rotation by ``degrees`` in the photo's (col, row) plane (clockwise on screen,
    rows pointing down)."""
    a = np.deg2rad(degrees)
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s], [s, c]])


def _template(
    points: NDArray[np.float64], depth: NDArray[np.float64], triangles: NDArray[np.int64],
    centre: NDArray[np.float64], tw: int, th: int, blur: float,
) -> NDArray[np.float32]:  # fmt: skip
    """The orientation field of the mesh rendered (grey, shaded) into the ``tw`` × ``th`` box
    about ``centre``: pixel-frame vertices, identity camera."""
    tx0, ty0 = centre[0] - 0.5 * tw, centre[1] - 0.5 * th
    verts = np.column_stack([points[:, 0] - tx0, points[:, 1] - ty0, depth - depth.min() + 1.0])
    cam = Camera(
        rotation=np.eye(3), translation=np.zeros(3), focal=1.0, principal=np.zeros(2),
        width=tw, height=th,
    )  # fmt: skip
    shaded = render(verts.astype(np.float32), triangles, camera=cam, background=(0, 0, 0))
    return orientation_field(shaded, blur)
