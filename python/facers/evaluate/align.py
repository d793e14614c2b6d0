"""The novel view's alignment by translation (:mod:`facers.evaluate`'s docstring,
"Alignment"): the face-side outline's closeness (an oriented, truncated chamfer distance:
:func:`outline_costs` at every shift of a window, :func:`outline_candidates` over every shift)
and the features' correlation (:func:`feature_scores`, :func:`refine_by_features`), combined
into one score whose best shift in the window is the placement (:func:`place`)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import minimum_filter

from .._validate import as_image, as_positive
from ..errors import InputError, ShapeError
from .metrics import BANDPASS_SIGMAS, BoolImage, _mask, _row_range, _side, bandpass

#: The truncation of the face-side outline's chamfer distances (:func:`outline_costs`,
#: :func:`outline_candidates`), a fraction of the head height.
CHAMFER_TRUNCATION = 0.05

#: Without a placement window (:func:`facers.evaluate.evaluate_view` without ``anchor``): the
#: outline's best places whose neighbourhoods (:data:`FEATURE_RADIUS`) the placement searches:
#: how many, how far apart at least (a fraction of the head height), and how much worse than the
#: best their outline distance may be (a fraction of the truncation). Measured: the best outline
#: put FRLL 105's and 045's right views on the neck or above the head, 0.04 worse the head's
#: place (where the features correlate 0.22 and 0.15 against 0.07 and 0.10); a synthetic fit
#: seen at the wrong yaw sign had a candidate 0.29 worse whose features happened to correlate
#: best.
OUTLINE_CANDIDATES = 3
CANDIDATE_SEPARATION = 0.2
CANDIDATE_COST = 0.2

#: Without a placement window: how far from each of the outline's candidates the placement
#: may lie, a fraction of the head height (:data:`OUTLINE_CANDIDATES`).
FEATURE_RADIUS = 0.1

#: The features' second region: the render's pixels within this many head heights of either
#: eye's centre (:func:`facers.evaluate.evaluate_view`: the placement's features are the mean of
#: the face's, brows to chin, and the eyes' correlations; until 2026-12-25 the face alone chose
#: among the outline's candidates and the face and the eyes together placed around it).
#: The eyes are where a fitted face and the photo agree best at ±45°: the face alone let a
#: fitted mouth and jaw that protrude more than the person's, and the shading, move FRLL
#: 096's, 099's and 003 R's renders 0.07–0.09 head heights off the photo's eyes; the eyes
#: alone took the brows for the eyes (010 L, 033 L: 0.17–0.25 head heights too high).
#: Judged by OpenCV's Haar eye cascade on the 100 three-quarter photos of FRLL-50
#: (``benches/eval_novel_view.py --check-eyes``, 2026-12-24, the same fits of main 41707d4;
#: 94 views with an eye found near the render's): the render's eyes lie a mean 2.38 % of the
#: head height from the photo's (median 1.84 %, 7 views above 5 %) against 3.11 % (2.55 %,
#: 11) with the face alone; IoU 0.888 → 0.895, far-side outline 2.6 → 2.2 %, NCC 0.603 →
#: 0.584 (the face alone chose the shift at which the face's grey levels agree best).
EYE_PATCH = 0.1

#: The placement's weight of the outline (:func:`place`): the score of a shift is the mean of
#: the face's and the eyes' feature correlations minus this times the face-side outline's
#: chamfer distance there as a fraction of its truncation (0 on the photo's outline, 1 nowhere
#: near it). One score over the whole window, so no stage's candidates can be swapped for
#: another's by a small change of the render (before: the silhouette's best three places, the
#: one whose neighbourhood the face correlated best, then the face and eyes around it; a small
#: fit change moved FRLL 126 L and 068 R by 0.1 head heights). Chosen by where the placement
#: puts the eyes, never by the IoU, outline or NCC it reports, two ways (2026-12-25):
#:
#: * synthetic subjects (seeds 0–2, 1024²), the truth rendered at 30° onto its 45° photo (the
#:   FRLL photos lie anywhere from 25° to 54°): up to 0.2 the features place it (its eyes a
#:   mean 2.7 % of the head height from where the 45° render puts them, IoU 0.79); at 0.3 the
#:   outline pulls it onto the photo's face side (eyes 4.9 % off, IoU 0.92: a flattered
#:   figure);
#: * FRLL-50's 100 three-quarter views (main 0dc7448's fits) against OpenCV's eye detector
#:   (``benches/eval_novel_view.py --check-eyes``): the eyes a mean 2.24 % off at 0.2 (2.26 %
#:   at 0.1, 2.14 % at 0.3; the stages before: 2.33 %; the features alone: 2.63 %, 8 views above
#:   5 %, on a cheek or the hair: 126 R, 025 L, 007 L, 067 L at 11–13 %).
#:
#: The outline term lowers the far-side outline figure (both see the face side's edge): 2.9 %
#: with the features alone, 1.87 % at 0.2, 1.65 % at 0.3, 1.30 % at 1 (the stages: 1.96 %).
PLACEMENT_OUTLINE_WEIGHT = 0.2

#: How far (a fraction of the head height) a shift must lie from the placement to count as a
#: rival (:attr:`Placement.margin`: the best score's lead over the best rival's; a diagnostic).
RIVAL_DISTANCE = 0.1

#: The studio's placement window (:func:`facers.evaluate.evaluate_three_quarter`): how far
#: (columns, rows; fractions of the head height) the skull's box centre may land from
#: where the profile photo of the same camera shows it. The three-quarter photos share the
#: profiles' camera height and distance (the scale already assumes it). Measured on the 96 of
#: 100 FRLL-50 views whose placement was right without a window (2026-12-23): the row's offset
#: has a standard deviation of 0.03 head heights (at most 0.10), the column's 0.06 about a
#: side's median of +0.06 (left) and −0.03 (right). Without it the best outline put FRLL 021's
#: right view on the shoulder, 0.75 head heights below the head.
PLACEMENT_WINDOW = (0.3, 0.15)

#: Outline directions (bins of the outward normal's angle) the silhouette stage tells apart;
#: a photo outline pixel serves render pixels :data:`_BIN_REACH` bins either side of its own
#: (normals within ±67.5°); the coarse search's grid step in pixels.
_BINS = 8
_BIN_REACH = 1
_COARSE = 2


def mask_outline(mask: Any, *, image_border: bool = False) -> BoolImage:
    """The boundary pixels of ``mask`` (H, W): foreground pixels with a background
    4-neighbour. Pixels on the image's border count only with ``image_border`` (a photo's
    silhouette leaves the image at the shoulders: that is no outline)."""
    m = _mask(mask, "mask").astype(np.uint8)
    k = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)
    inner = cv2.erode(m, k, borderValue=0 if image_border else 1)
    out: BoolImage = (m > 0) & (inner == 0)
    return out


def _outline_bins(mask: BoolImage, edges: BoolImage) -> NDArray[np.int64]:
    """The direction bin (0 … 7: the outward normal's angle in steps of 45°, 0 = image right,
    2 = image down) of every pixel of ``edges`` (−1 elsewhere), from the smoothed mask."""
    m = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    gx = cv2.Sobel(m, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(m, cv2.CV_32F, 0, 1, ksize=3)
    angle = np.arctan2(-gy, -gx)  # outward: down the mask's gradient
    bins = np.round(angle / (2 * np.pi / _BINS)).astype(np.int64) % _BINS
    out = np.full(mask.shape, -1, np.int64)
    out[edges] = bins[edges]
    return out


def _photo_edges(photo_mask: BoolImage) -> list[BoolImage]:
    """Per direction bin: the photo's outline pixels whose direction lies within
    :data:`_BIN_REACH` bins of it (those a render outline pixel of that bin may match)."""
    edges = mask_outline(photo_mask)
    bins = _outline_bins(photo_mask, edges)
    return [
        np.isin(bins, [(b + k) % _BINS for k in range(-_BIN_REACH, _BIN_REACH + 1)])
        for b in range(_BINS)
    ]


def _distances(edges: BoolImage, tau: float, step: int = 1) -> NDArray[np.float32]:
    """Distance (pixels, truncated at ``tau``) to the nearest pixel of ``edges``; with
    ``step`` > 1 on a grid of that step (an edge anywhere in a cell marks the cell), in full
    pixels, within a cell's size of the exact distance."""
    if step > 1:
        h, w = (edges.shape[0] // step) * step, (edges.shape[1] // step) * step
        cells = np.zeros((h // step, w // step), bool)
        for i in range(step):
            for j in range(step):
                cells |= edges[i:h:step, j:w:step]
        edges = cells
    if not edges.any():
        return np.full(edges.shape, np.float32(tau))
    d = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    out: NDArray[np.float32] = np.minimum(np.asarray(d, np.float32) * step, np.float32(tau))
    return out


def _outline_pixels(
    render_mask: Any, photo_mask: Any, rows: tuple[float, float], side: int | None
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.int64], list[BoolImage]]:
    """The render's outline pixels the chamfer distance averages over (rows, columns, direction
    bins: :func:`outline_candidates`) and the photo's outline per direction bin."""
    a = _mask(render_mask, "render_mask")
    b = _mask(photo_mask, "photo_mask")
    lo, hi = _row_range(rows, a.shape[0])
    edges = mask_outline(a, image_border=True)
    edges[:lo] = False
    edges[hi:] = False
    bins = _outline_bins(a, edges)
    if side is not None:
        s = _side(side)
        edges &= np.cos(bins * (2 * np.pi / _BINS)) * s >= 0.3
    if not edges.any() or not b.any():
        raise InputError("render_mask, photo_mask: no outline to align on those rows")
    rr, cc = np.nonzero(edges)
    return rr, cc, bins[rr, cc], _photo_edges(b)


def _shift_range(shifts: Any) -> tuple[int, int, int, int]:
    """``shifts = ((dx_min, dx_max), (dy_min, dy_max))``, inclusive whole pixels, checked."""
    try:
        (x0, x1), (y0, y1) = ((int(a), int(b)) for a, b in shifts)
    except (TypeError, ValueError, OverflowError):
        raise InputError(
            f"shifts: expected ((dx_min, dx_max), (dy_min, dy_max)), got {shifts!r}"
        ) from None
    if x0 > x1 or y0 > y1:
        raise InputError(f"shifts: expected ordered ranges, got {shifts!r}")
    return x0, x1, y0, y1


def outline_costs(
    render_mask: Any,
    photo_mask: Any,
    rows: tuple[float, float],
    shifts: tuple[tuple[int, int], tuple[int, int]],
    *,
    truncation: float,
    side: int | None = None,
) -> NDArray[np.float32]:
    """:func:`outline_candidates`' chamfer distance (pixels, each outline pixel's distance
    truncated at ``truncation``) at every whole-pixel shift of ``shifts = ((dx_min, dx_max),
    (dy_min, dy_max))`` (inclusive), exactly (full-resolution distances, one correlation per
    direction bin): ``[dy - dy_min, dx - dx_min]``. Outline pixels that a shift puts outside
    the photo count as ``truncation``."""
    tau = as_positive(truncation, "truncation")
    x0, x1, y0, y1 = _shift_range(shifts)
    rr, cc, eb, photo_edges = _outline_pixels(render_mask, photo_mask, rows, side)
    h, w = photo_edges[0].shape
    top, left = int(rr.min()), int(cc.min())
    th, tw = int(rr.max()) - top + 1, int(cc.max()) - left + 1
    ny, nx = y1 - y0 + 1, x1 - x0 + 1
    # the photo's pixels the shifts reach: the template's (0, 0) at (left + dx, top + dy)
    ya, xa = y0 + top, x0 + left
    ys, ye, xs, xe = max(ya, 0), min(ya + ny + th - 1, h), max(xa, 0), min(xa + nx + tw - 1, w)
    total = np.zeros((ny, nx), np.float32)
    for bi in np.unique(eb):
        sel = eb == bi
        tpl = np.zeros((th, tw), np.float32)
        np.add.at(tpl, (rr[sel] - top, cc[sel] - left), 1.0)
        near = np.full((ny + th - 1, nx + tw - 1), np.float32(tau))
        if ys < ye and xs < xe:
            d = _distances(photo_edges[int(bi)][max(ys - math.ceil(tau) - 1, 0) :
                                                min(ye + math.ceil(tau) + 1, h),
                                                max(xs - math.ceil(tau) - 1, 0) :
                                                min(xe + math.ceil(tau) + 1, w)], tau)  # fmt: skip
            oy, ox = ys - max(ys - math.ceil(tau) - 1, 0), xs - max(xs - math.ceil(tau) - 1, 0)
            near[ys - ya : ye - ya, xs - xa : xe - xa] = d[oy : oy + ye - ys, ox : ox + xe - xs]
        total += np.asarray(cv2.matchTemplate(near, tpl, cv2.TM_CCORR), np.float32)
    out: NDArray[np.float32] = total / np.float32(len(rr))
    return out


def outline_candidates(
    render_mask: Any,
    photo_mask: Any,
    rows: tuple[float, float],
    *,
    truncation: float,
    side: int | None = None,
    count: int = 1,
    separation: float = 0.0,
    bounds: tuple[tuple[float, float], tuple[float, float]] | None = None,
) -> list[tuple[tuple[int, int], float]]:
    """The silhouette stage of the alignment: the ``count`` best integer shifts ``(dx, dy)``
    — each the best within ``separation`` pixels of itself — that put ``render_mask`` (h, w;
    its pixel (0, 0) at the photo's (dx, dy)) where its outline lies closest to
    ``photo_mask``'s (H, W), with that closeness in pixels, best first.

    An oriented, truncated chamfer distance: each of the render's outline pixels on its rows
    ``rows = (first, last)`` — with ``side``, only those whose outward normal points that way
    (x component ≥ 0.3 towards it) — at its distance to the nearest photo outline pixel that
    faces the same way (outward normals within ±67.5°: a face's profile never matches the
    hair's back edge, which curves alike but faces the other way), truncated at
    ``truncation`` pixels, averaged. Every shift at which the two overlap is tried on a
    2-pixel grid (distances from a 2-pixel grid, one correlation per direction, by DFT:
    :func:`cv2.matchTemplate`), then every shift within 4 pixels of each candidate exactly.
    With ``bounds = ((dx_min, dx_max), (dy_min, dy_max))`` only placements inside them compete
    on the coarse grid (:class:`InputError` if none is); the exact step may then move a
    candidate up to 4 pixels past them.
    """
    tau = as_positive(truncation, "truncation")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"count: expected an integer ≥ 1, got {count!r}")
    rr, cc, eb, photo_edges = _outline_pixels(render_mask, photo_mask, rows, side)
    used = [int(bi) for bi in np.unique(eb)]
    top, left = int(rr.min()), int(cc.min())
    k = _COARSE
    th = (int(rr.max()) - top) // k + 1
    tw = (int(cc.max()) - left) // k + 1
    total: NDArray[np.float32] | None = None
    for bi in used:
        sel = eb == bi
        tpl = np.zeros((th, tw), np.float32)
        np.add.at(tpl, ((rr[sel] - top) // k, (cc[sel] - left) // k), 1.0)
        coarse = _distances(photo_edges[bi], tau, k)
        padded = np.full((coarse.shape[0] + 2 * th, coarse.shape[1] + 2 * tw), np.float32(tau))
        padded[th : th + coarse.shape[0], tw : tw + coarse.shape[1]] = coarse
        part = np.asarray(cv2.matchTemplate(padded, tpl, cv2.TM_CCORR), np.float32)
        total = part if total is None else np.asarray(total + part, np.float32)
    assert total is not None  # edges is not empty
    if bounds is not None:
        total = _bounded(total, bounds, (tw, th), (left, top), k)
    # placement (i, j): the template's (0, 0) on the coarse photo pixel (j - tw, i - th);
    # candidates: the lowest costs that are the lowest within the separation around them
    size = max(1, 2 * round(float(separation) / (2 * k)) + 1)
    lowest = minimum_filter(total, size=size, mode="nearest")
    ii, jj = np.nonzero((total <= lowest) & np.isfinite(total))
    order = np.argsort(total[ii, jj], kind="stable")[:count]
    out = [
        _exact_shift(rr, cc, eb, used, photo_edges, tau,
                     (int(jj[o]) - tw) * k - left, (int(ii[o]) - th) * k - top)
        for o in order
    ]  # fmt: skip
    return sorted(out, key=lambda t: t[1])


def _bounded(
    total: NDArray[np.float32], bounds: tuple[tuple[float, float], tuple[float, float]],
    size: tuple[int, int], corner: tuple[int, int], k: int,
) -> NDArray[np.float32]:  # fmt: skip
    """``total`` (the coarse costs by placement) with every placement whose shift lies outside
    ``bounds`` set to infinity (:func:`outline_candidates`)."""
    try:
        (x0, x1), (y0, y1) = ((float(a), float(b)) for a, b in bounds)
    except (TypeError, ValueError):
        raise InputError(
            f"bounds: expected ((dx_min, dx_max), (dy_min, dy_max)), got {bounds!r}"
        ) from None
    if not all(map(math.isfinite, (x0, x1, y0, y1))) or x0 > x1 or y0 > y1:
        raise InputError(f"bounds: expected finite, ordered ranges, got {bounds!r}")
    (tw, th), (left, top) = size, corner
    dx = (np.arange(total.shape[1]) - tw) * k - left
    dy = (np.arange(total.shape[0]) - th) * k - top
    inside = ((dy >= y0) & (dy <= y1))[:, None] & ((dx >= x0) & (dx <= x1))[None, :]
    if not inside.any():
        raise InputError(f"bounds: no shift {bounds!r} puts the render over the photo")
    out: NDArray[np.float32] = np.where(inside, total, np.float32(np.inf)).astype(np.float32)
    return out


def _exact_shift(
    rr: NDArray[np.intp], cc: NDArray[np.intp], eb: NDArray[np.int64], used: list[int],
    photo_edges: list[BoolImage], tau: float, dx0: int, dy0: int,
) -> tuple[tuple[int, int], float]:  # fmt: skip
    """The best shift within 4 pixels of (dx0, dy0), by full-resolution distances in the part
    of the photo those shifts reach (with every edge pixel within ``tau`` of it)."""
    reach = 2 * _COARSE
    h, w = photo_edges[0].shape
    pad = reach + math.ceil(tau) + 1
    y0, y1 = max(0, int(rr.min()) + dy0 - pad), min(h, int(rr.max()) + dy0 + pad + 1)
    x0, x1 = max(0, int(cc.min()) + dx0 - pad), min(w, int(cc.max()) + dx0 + pad + 1)
    if y0 >= y1 or x0 >= x1:  # the placement lies outside the photo: nothing near it
        return (dx0, dy0), tau
    near = {bi: _distances(photo_edges[bi][y0:y1, x0:x1], tau) for bi in used}
    best = (math.inf, dx0, dy0)
    for dy in range(dy0 - reach, dy0 + reach + 1):
        for dx in range(dx0 - reach, dx0 + reach + 1):
            r, c = rr + dy - y0, cc + dx - x0
            inside = (r >= 0) & (r < y1 - y0) & (c >= 0) & (c < x1 - x0)
            vals = np.full(len(rr), tau)
            for bi in used:
                sel = inside & (eb == bi)
                vals[sel] = near[bi][r[sel], c[sel]]
            val = float(vals.mean())
            if val < best[0]:
                best = (val, dx, dy)
    return (best[1], best[2]), best[0]


def align_outline(
    render_mask: Any,
    photo_mask: Any,
    rows: tuple[float, float],
    *,
    truncation: float,
    side: int | None = None,
) -> tuple[tuple[int, int], float]:
    """The best shift of :func:`outline_candidates` and its closeness in pixels."""
    return outline_candidates(render_mask, photo_mask, rows, truncation=truncation, side=side)[0]


def _regions(region: Any, shape: tuple[int, ...]) -> list[BoolImage]:
    masks = [region] if isinstance(region, np.ndarray) or not isinstance(region, (list, tuple)) \
        else list(region)  # fmt: skip
    regs = [_mask(m, "region") for m in masks]
    if not regs:
        raise InputError("region: expected a mask or a non-empty sequence of masks")
    for reg in regs:
        if reg.shape != shape[:2]:
            raise ShapeError(f"region: shape {reg.shape} differs from render_image's")
    return regs


def feature_scores(
    render_image: Any,
    region: Any,
    photo: Any,
    shifts: tuple[tuple[int, int], tuple[int, int]],
    head_height: float,
) -> NDArray[np.float32]:
    """How well the render's band-passed grey levels (:func:`bandpass`) inside ``region``
    (h, w) correlate with the photo's at every whole-pixel shift of ``shifts = ((dx_min,
    dx_max), (dy_min, dy_max))`` (inclusive; the render's (0, 0) on the photo's (dx, dy)):
    ``[dy - dy_min, dx - dx_min]``, zero-mean and normalized over ``region``
    (:func:`cv2.matchTemplate`'s ``TM_CCOEFF_NORMED``; the photo counts as flat outside
    itself). ``region`` may be a sequence of such masks: then the mean of their correlations
    (each normalized over its own pixels, so a small region counts as much as a large one;
    empty ones are left out). −inf where nothing can be compared (a flat photo window, or every
    region empty)."""
    img = as_image(render_image, "render_image", channels=(3,))
    ph = as_image(photo, "photo", channels=(3,))
    hh = as_positive(head_height, "head_height")
    regs = _regions(region, img.shape)
    x0, x1, y0, y1 = _shift_range(shifts)
    ny, nx = y1 - y0 + 1, x1 - x0 + 1
    boxes = []
    for reg in regs:
        if reg.any():
            rr, cc = np.nonzero(reg)
            boxes.append((reg, int(rr.min()), int(rr.max()) + 1, int(cc.min()), int(cc.max()) + 1))
    if not boxes:
        return np.full((ny, nx), -np.inf, np.float32)
    # the photo, band-passed where any region's placements reach (with room for the blurs)
    h, w = ph.shape[:2]
    ya, yb = y0 + min(b[1] for b in boxes), y1 + max(b[2] for b in boxes)
    xa, xb = x0 + min(b[3] for b in boxes), x1 + max(b[4] for b in boxes)
    ys, ye, xs, xe = max(ya, 0), min(yb, h), max(xa, 0), min(xb, w)
    if ys >= ye or xs >= xe:  # every placement outside the photo
        return np.full((ny, nx), -np.inf, np.float32)
    win = np.zeros((yb - ya, xb - xa), np.float32)
    m = math.ceil(4 * BANDPASS_SIGMAS[1] * hh)
    py, px = max(ys - m, 0), max(xs - m, 0)
    bp = bandpass(ph[py : min(ye + m, h), px : min(xe + m, w)], hh)
    win[ys - ya : ye - ya, xs - xa : xe - xa] = bp[ys - py : ye - py, xs - px : xe - px]
    total = np.zeros((ny, nx), np.float32)
    for reg, r0, r1, c0, c1 in boxes:
        tpl = bandpass(img, hh, mask=reg)[r0:r1, c0:c1]
        oy, ox = y0 + r0 - ya, x0 + c0 - xa
        sub = win[oy : oy + (r1 - r0) + ny - 1, ox : ox + (c1 - c0) + nx - 1]
        score = np.asarray(
            cv2.matchTemplate(sub, tpl, cv2.TM_CCOEFF_NORMED,
                              mask=reg[r0:r1, c0:c1].astype(np.float32)), np.float32,
        )  # fmt: skip
        score[~np.isfinite(score)] = -np.inf
        total += score
    out: NDArray[np.float32] = total / np.float32(len(boxes))
    return out


def refine_by_features(
    render_image: Any,
    region: Any,
    photo: Any,
    start: tuple[int, int],
    radius: int,
    head_height: float,
) -> tuple[tuple[int, int], float]:
    """The shift within ``radius`` pixels (each way) of ``start`` at which the render's
    features inside ``region`` correlate best with the photo's (:func:`feature_scores`), and
    that correlation; ``start`` itself (and NaN) where nothing can be compared (a region
    outside the photo, or flat)."""
    x0, y0 = int(start[0]), int(start[1])
    rad = max(0, int(radius))
    total = feature_scores(
        render_image, region, photo, ((x0 - rad, x0 + rad), (y0 - rad, y0 + rad)), head_height
    )
    if not np.isfinite(total).any():
        return (x0, y0), math.nan
    i, j = np.unravel_index(int(np.argmax(total)), total.shape)
    return (x0 + int(j) - rad, y0 + int(i) - rad), float(total[i, j])


@dataclass(frozen=True)
class Placement:
    """Where :func:`place` puts the render, and why.

    Attributes
    ----------
    shift : (int, int)
        The render's (0, 0) on the photo, (dx, dy).
    score : float
        The combined score there (:data:`PLACEMENT_OUTLINE_WEIGHT`).
    features : float
        The feature correlation there (the mean over the regions; NaN where none could be
        compared and the outline alone placed the render).
    outline : float
        The face-side outline's chamfer distance there, pixels.
    margin : float
        The score's lead over the best shift at least :data:`RIVAL_DISTANCE` head heights
        away (NaN if the window holds none): small where two places score alike and a small
        change of the render could move the placement from one to the other.
    """

    shift: tuple[int, int]
    score: float
    features: float
    outline: float
    margin: float


def place(
    render_image: Any,
    render_mask: Any,
    regions: Any,
    photo: Any,
    photo_mask: Any,
    outline_rows: tuple[float, float],
    shifts: tuple[tuple[int, int], tuple[int, int]],
    *,
    head_height: float,
    truncation: float,
    side: int | None = None,
    allowed: Any = None,
    weight: float = PLACEMENT_OUTLINE_WEIGHT,
) -> Placement:
    """The alignment's placement: of the whole-pixel shifts ``shifts = ((dx_min, dx_max),
    (dy_min, dy_max))`` (with ``allowed``, an (ny, nx) bool array, only those it marks), the
    one with the best score :func:`feature_scores` (of ``regions`` against ``photo``) −
    ``weight`` × :func:`outline_costs` (of ``render_mask``'s outline on ``outline_rows``,
    facing ``side``, against ``photo_mask``'s) / ``truncation``. Where no feature can be
    compared, the outline alone decides (:attr:`Placement.features` NaN). Nothing of the
    silhouettes' overlap (the IoU) plays a part."""
    hh = as_positive(head_height, "head_height")
    tau = as_positive(truncation, "truncation")
    x0, _, y0, _ = _shift_range(shifts)
    cost = outline_costs(render_mask, photo_mask, outline_rows, shifts,
                         truncation=tau, side=side)  # fmt: skip
    feat = feature_scores(render_image, regions, photo, shifts, hh)
    ok = np.ones(cost.shape, bool) if allowed is None else np.asarray(allowed, bool)
    if ok.shape != cost.shape:
        raise ShapeError(f"allowed: shape {ok.shape}, expected {cost.shape}")
    if not ok.any():
        raise InputError("allowed: marks no shift")
    compared = bool((np.isfinite(feat) & ok).any())
    score = (feat if compared else np.float32(0.0)) - np.float32(weight / tau) * cost
    score = np.where(ok & np.isfinite(score), score, -np.inf)
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    best = float(score[i, j])
    # the best rival: at least RIVAL_DISTANCE head heights from the placement
    yy, xx = np.ogrid[: score.shape[0], : score.shape[1]]
    far = (yy - i) ** 2 + (xx - j) ** 2 >= (RIVAL_DISTANCE * hh) ** 2
    rival = score[far & np.isfinite(score)]
    return Placement(
        shift=(x0 + int(j), y0 + int(i)), score=best,
        features=float(feat[i, j]) if compared else math.nan, outline=float(cost[i, j]),
        margin=best - float(rival.max()) if rival.size else math.nan,
    )  # fmt: skip


def _place(src: NDArray[Any], shape: tuple[int, ...], dx: int, dy: int, fill: Any) -> Any:
    """``src`` pasted with its (0, 0) at (dx, dy) into a new array of ``shape`` (clipped)."""
    out = np.empty(shape, src.dtype)
    out[...] = fill
    h, w = shape[:2]
    r0, r1 = max(dy, 0), min(dy + src.shape[0], h)
    c0, c1 = max(dx, 0), min(dx + src.shape[1], w)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = src[r0 - dy : r1 - dy, c0 - dx : c1 - dx]
    return out
