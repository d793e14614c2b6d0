"""The novel view's alignment by translation (:mod:`facers.evaluate`'s docstring,
"Alignment"): the silhouette stage (an oriented, truncated chamfer distance over every shift,
:func:`outline_candidates`) and the feature stage (:func:`refine_by_features`)."""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import minimum_filter

from .._validate import as_image, as_positive
from ..errors import InputError, ShapeError
from .metrics import BANDPASS_SIGMAS, BoolImage, _mask, _row_range, _side, bandpass

#: The silhouette stage's truncation of outline distances (:func:`align_outline`), a fraction
#: of the head height.
CHAMFER_TRUNCATION = 0.05

#: The silhouette stage's candidates the feature stage chooses among: how many, how far apart
#: at least (a fraction of the head height), and how much worse than the best their outline
#: distance may be (a fraction of the truncation). Measured: the best outline put FRLL 105's
#: and 045's right views on the neck or above the head, 0.04 worse the head's place (where the
#: features correlate 0.22 and 0.15 against 0.07 and 0.10); a synthetic fit seen at the wrong
#: yaw sign had a candidate 0.29 worse whose features happened to correlate best.
OUTLINE_CANDIDATES = 3
CANDIDATE_SEPARATION = 0.2
CANDIDATE_COST = 0.2

#: How far the feature stage may move the render from the silhouette stage's shift
#: (:func:`refine_by_features`), a fraction of the head height.
FEATURE_RADIUS = 0.1

#: The feature stage's second region: the render's pixels within this many head heights of
#: either eye's centre (:func:`facers.evaluate.evaluate_view`: the candidate is chosen by the
#: face from the brows to the chin, the shift around it by the face and the eyes together).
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

#: The studio's window for the silhouette stage (:func:`facers.evaluate.evaluate_three_quarter`):
#: how far (columns, rows; fractions of the head height) the skull's box centre may land from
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
    a = _mask(render_mask, "render_mask")
    b = _mask(photo_mask, "photo_mask")
    tau = as_positive(truncation, "truncation")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"count: expected an integer ≥ 1, got {count!r}")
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
    photo_edges = _photo_edges(b)
    rr, cc = np.nonzero(edges)
    eb = bins[rr, cc]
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


def refine_by_features(
    render_image: Any,
    region: Any,
    photo: Any,
    start: tuple[int, int],
    radius: int,
    head_height: float,
) -> tuple[tuple[int, int], float]:
    """The feature stage of the alignment: the shift within ``radius`` pixels (each way) of
    ``start`` at which the render's band-passed grey levels (:func:`bandpass`) inside
    ``region`` (h, w) correlate best with the photo's, and that correlation (zero-mean,
    normalized over ``region``; :func:`cv2.matchTemplate`'s ``TM_CCOEFF_NORMED``). ``region``
    may be a sequence of such masks: then the mean of their correlations decides (each
    normalized over its own pixels, so a small region counts as much as a large one).
    ``start`` itself where nothing can be compared (a region outside the photo, or flat)."""
    img = as_image(render_image, "render_image", channels=(3,))
    ph = as_image(photo, "photo", channels=(3,))
    hh = as_positive(head_height, "head_height")
    masks = [region] if isinstance(region, np.ndarray) or not isinstance(region, (list, tuple)) \
        else list(region)  # fmt: skip
    regs = [_mask(m, "region") for m in masks]
    if not regs:
        raise InputError("region: expected a mask or a non-empty sequence of masks")
    for reg in regs:
        if reg.shape != img.shape[:2]:
            raise ShapeError(f"region: shape {reg.shape} differs from render_image's")
    x0, y0 = int(start[0]), int(start[1])
    rad = max(0, int(radius))
    boxes = []
    for reg in regs:
        if reg.any():
            rr, cc = np.nonzero(reg)
            boxes.append((reg, int(rr.min()), int(rr.max()) + 1, int(cc.min()), int(cc.max()) + 1))
    if not boxes:
        return (x0, y0), math.nan
    # the photo, band-passed where any region's placements reach (with room for the blurs)
    h, w = ph.shape[:2]
    ya = y0 + min(b[1] for b in boxes) - rad
    yb = y0 + max(b[2] for b in boxes) + rad
    xa = x0 + min(b[3] for b in boxes) - rad
    xb = x0 + max(b[4] for b in boxes) + rad
    ys, ye, xs, xe = max(ya, 0), min(yb, h), max(xa, 0), min(xb, w)
    if ys >= ye or xs >= xe:
        return (x0, y0), math.nan
    m = math.ceil(4 * BANDPASS_SIGMAS[1] * hh)
    py, px = max(ys - m, 0), max(xs - m, 0)
    bp = bandpass(ph[py : min(ye + m, h), px : min(xe + m, w)], hh)
    win = np.zeros((yb - ya, xb - xa), np.float32)
    win[ys - ya : ye - ya, xs - xa : xe - xa] = bp[ys - py : ye - py, xs - px : xe - px]
    total: NDArray[np.float32] | None = None
    for reg, r0, r1, c0, c1 in boxes:
        tpl = bandpass(img, hh, mask=reg)[r0:r1, c0:c1]
        tmask = reg[r0:r1, c0:c1].astype(np.float32)
        # every placement of this template's top-left within the radius
        oy, ox = y0 + r0 - rad - ya, x0 + c0 - rad - xa
        sub = win[oy : oy + (r1 - r0) + 2 * rad, ox : ox + (c1 - c0) + 2 * rad]
        score = np.asarray(
            cv2.matchTemplate(sub, tpl, cv2.TM_CCOEFF_NORMED, mask=tmask), np.float32
        )
        score[~np.isfinite(score)] = -np.inf
        total = score if total is None else np.asarray(total + score, np.float32)
    assert total is not None
    if not np.isfinite(total).any():
        return (x0, y0), math.nan
    i, j = np.unravel_index(int(np.argmax(total)), total.shape)
    return (x0 + int(j) - rad, y0 + int(i) - rad), float(total[i, j]) / len(boxes)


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
