"""The novel view's measures on masks and images (:mod:`facers.evaluate`'s docstring,
"Metrics"): silhouette IoU, the far-side outline, appearance NCC, and the band-pass the
alignment's feature stage correlates."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .._validate import as_image, as_positive
from ..errors import InputError, ShapeError

#: Pixels the common silhouette is eroded by for the appearance NCC (as
#: :func:`facers.texture.faithfulness` erodes its region).
NCC_ERODE = 3

#: The band-pass of the feature stage (:func:`bandpass`): Gaussian σ of its fine and its coarse
#: scale, fractions of the head height (about 2 and 13 pixels on FRLL's 650-pixel heads).
BANDPASS_SIGMAS = (0.003, 0.02)

BoolImage = NDArray[np.bool_]


def _mask(value: Any, name: str) -> BoolImage:
    arr = np.asarray(value)
    if arr.ndim != 2 or arr.size == 0:
        raise ShapeError(f"{name}: expected a non-empty (H, W) mask, got shape {arr.shape}")
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "biu":
            raise InputError(f"{name}: expected a boolean mask, got dtype {arr.dtype}")
        arr = arr != 0
    return arr


def _pair(a: Any, b: Any, names: tuple[str, str]) -> tuple[BoolImage, BoolImage]:
    ma, mb = _mask(a, names[0]), _mask(b, names[1])
    if ma.shape != mb.shape:
        raise ShapeError(f"{names[1]}: shape {mb.shape} differs from {names[0]}'s {ma.shape}")
    return ma, mb


def _row_range(rows: tuple[float, float], height: int) -> tuple[int, int]:
    """Image rows ``(first, last)`` (inclusive, rounded) as a clipped half-open range."""
    try:
        r0, r1 = (float(r) for r in rows)
    except (TypeError, ValueError):
        raise InputError(f"rows: expected (first, last), got {rows!r}") from None
    if not (math.isfinite(r0) and math.isfinite(r1)) or r1 < r0:
        raise InputError(f"rows: expected finite rows with first ≤ last, got {rows!r}")
    return min(max(round(r0), 0), height), min(max(round(r1) + 1, 0), height)


def _side(side: Any) -> int:
    if side not in (-1, 1) or isinstance(side, bool):
        raise InputError(f"side: expected -1 (image left) or +1 (image right), got {side!r}")
    return int(side)


def silhouette_iou(render_mask: Any, photo_mask: Any, rows: tuple[float, float]) -> float:
    """|A ∩ B| / |A ∪ B| of two (H, W) masks on the image rows ``rows = (first, last)``
    (inclusive, rounded). 0 when both are empty there."""
    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    lo, hi = _row_range(rows, a.shape[0])
    a, b = a[lo:hi], b[lo:hi]
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0


#: :func:`best_shift_iou`'s search: shifts within this fraction of the head height of the
#: given placement, first on masks reduced by :data:`BEST_SHIFT_REDUCTION`, then exact around
#: the best.
BEST_SHIFT_WINDOW = 0.25
BEST_SHIFT_REDUCTION = 4


def best_shift_iou(
    render_mask: Any, photo_mask: Any, chin: float, head_height: float,
    window: float = BEST_SHIFT_WINDOW,
) -> tuple[float, tuple[int, int]]:  # fmt: skip
    """The highest :func:`silhouette_iou` on rows ``(0, chin + dy)`` over the translations
    ``(dx, dy)`` of ``render_mask`` (placed, with its chin at row ``chin``) within ``window`` ×
    ``head_height`` pixels: the silhouettes' agreement when the alignment is not to blame (a
    diagnostic; the evaluation's IoU is the placed one). Returns (IoU, (dx, dy)).

    Every shift is scored at once on masks reduced :data:`BEST_SHIFT_REDUCTION` times (the
    intersection is a correlation, computed by FFT; the union follows from the row sums), then
    the best reduced shift is refined exactly over the full-resolution shifts it stands for."""
    from scipy.signal import fftconvolve

    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    h, w = a.shape
    a = a.copy()
    a[max(0, min(h, math.floor(chin) + 1)) :] = False
    if not a.any():
        return 0.0, (0, 0)
    f = BEST_SHIFT_REDUCTION
    size = (max(1, w // f), max(1, h // f))
    ra = np.asarray(cv2.resize(a.astype(np.float32), size, interpolation=cv2.INTER_AREA))
    rb = np.asarray(cv2.resize(b.astype(np.float32), size, interpolation=cv2.INTER_AREA))
    inter = fftconvolve(rb, ra[::-1, ::-1], mode="full")  # [i, j]: shift (j - (W-1), i - (H-1))
    sh, sw = ra.shape
    reach = max(1, round(window * head_height / f))
    dys = np.arange(-reach, reach + 1)
    dxs = np.arange(-reach, reach + 1)
    sub = inter[np.ix_(dys + sh - 1, dxs + sw - 1)]
    below = np.concatenate([[0.0], np.cumsum(rb.sum(axis=1))])  # photo pixels above each row
    last = np.clip(np.floor(chin / f).astype(np.int64) + dys + 1, 0, sh)
    union = ra.sum() + below[last][:, None] - sub
    score = np.where(union > 0, sub / np.maximum(union, 1e-9), 0.0)
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    cy, cx = int(dys[i]) * f, int(dxs[j]) * f
    best, at = -1.0, (0, 0)
    rows = np.flatnonzero(a.any(axis=1))
    cols = np.flatnonzero(a.any(axis=0))
    crop = a[rows[0] : rows[-1] + 1, cols[0] : cols[-1] + 1]
    for dy in range(cy - f, cy + f + 1):
        for dx in range(cx - f, cx + f + 1):
            moved = np.zeros_like(a)
            r0, c0 = rows[0] + dy, cols[0] + dx
            rs, cs = max(r0, 0), max(c0, 0)
            re, ce = min(r0 + crop.shape[0], h), min(c0 + crop.shape[1], w)
            if rs >= re or cs >= ce:
                continue
            moved[rs:re, cs:ce] = crop[rs - r0 : re - r0, cs - c0 : ce - c0]
            got = silhouette_iou(moved, b, (0, chin + dy))
            if got > best:
                best, at = got, (dx, dy)
    return max(best, 0.0), at


#: :func:`silhouette_losses`' bands of rows and of columns.
LOSS_ROWS = ("crown", "top", "face")
LOSS_COLUMNS = ("front", "ear", "back")


def silhouette_losses(
    render_mask: Any, photo_mask: Any, rows: Mapping[str, float], ear: tuple[float, float],
    side: int,
) -> dict[str, float]:  # fmt: skip
    """Where the IoU of :func:`silhouette_iou` on rows ``(0, rows["chin"])`` is lost: the
    pixels of one silhouette but not the other, per region, as fractions of that union (they
    add up to 1 − IoU).

    Regions: the rows above ``rows["head_top"]`` (``crown``: hair piled on the skull), from it
    to ``rows["brow"]`` (``top``) and from there to the chin (``face``), each cut into the
    columns beyond ``ear = (column, half width)`` towards ``side`` (``front``: the nose's side,
    −1 image left), within it (``ear``) and behind it (``back``). Keys ``"<row>/<column>/
    render"`` (the render outside the photo's silhouette) and ``"<row>/<column>/photo"`` (the
    photo's silhouette outside the render)."""
    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    s = _side(side)
    try:
        top, brow, chin = (float(rows[k]) for k in ("head_top", "brow", "chin"))
        col, half = (float(e) for e in ear)
    except (KeyError, TypeError, ValueError):
        raise InputError(
            f"rows, ear: expected head_top, brow and chin rows and (column, half width), got "
            f"{rows!r}, {ear!r}"
        ) from None
    lo, hi = _row_range((0.0, chin), a.shape[0])
    a, b = a[lo:hi], b[lo:hi]
    union = int(np.count_nonzero(a | b))
    whose = ("render", "photo")
    out = {f"{r}/{c}/{w}": 0.0 for r in LOSS_ROWS for c in LOSS_COLUMNS for w in whose}
    if not union:
        return out
    r_idx = np.arange(lo, hi)[:, None]
    rel = (np.arange(a.shape[1])[None, :] - col) * s
    bands = {"crown": r_idx < top, "top": (r_idx >= top) & (r_idx < brow), "face": r_idx >= brow}
    cols = {"front": rel > half, "ear": np.abs(rel) <= half, "back": rel < -half}
    only = {"render": a & ~b, "photo": b & ~a}
    for rn, rm in bands.items():
        for cn, cm in cols.items():
            for wn, wm in only.items():
                out[f"{rn}/{cn}/{wn}"] = int(np.count_nonzero(wm & rm & cm)) / union
    return out


def outline_columns(mask: Any, rows: tuple[float, float], side: int) -> NDArray[np.float64]:
    """Per row of ``rows = (first, last)`` (inclusive): the outermost foreground column of
    ``mask`` towards ``side`` (−1: the leftmost, +1: the rightmost); NaN on empty rows."""
    m = _mask(mask, "mask")
    s = _side(side)
    lo, hi = _row_range(rows, m.shape[0])
    band = m[lo:hi]
    if s < 0:
        col = np.argmax(band, axis=1).astype(np.float64)
    else:
        col = (band.shape[1] - 1 - np.argmax(band[:, ::-1], axis=1)).astype(np.float64)
    col[~band.any(axis=1)] = np.nan
    out: NDArray[np.float64] = col
    return out


def far_side_outline(
    render_mask: Any, photo_mask: Any, rows: tuple[float, float], side: int
) -> tuple[float, float]:
    """The two silhouettes' edges towards ``side`` (the nose's: −1 image left) compared row by
    row over ``rows``: (mean |render − photo|, mean signed difference) in pixels over the rows
    where both masks have foreground; (nan, nan) where there are none.

    A positive signed value means the render reaches beyond the photo, towards ``side``."""
    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    s = _side(side)
    ca, cb = outline_columns(a, rows, s), outline_columns(b, rows, s)
    ok = np.isfinite(ca) & np.isfinite(cb)
    if not ok.any():
        return math.nan, math.nan
    d = (ca[ok] - cb[ok]) * s
    return float(np.mean(np.abs(d))), float(np.mean(d))


def grey(image: Any) -> NDArray[np.float64]:
    """(H, W) float64 luma (ITU-R 601: 0.299 R + 0.587 G + 0.114 B) of an (H, W, 3) uint8
    image; a one-channel image as it is."""
    img = as_image(image, "image", channels=(1, 3))
    if img.shape[2] == 1:
        return img[:, :, 0].astype(np.float64)
    return np.asarray(img.astype(np.float64) @ np.array([0.299, 0.587, 0.114]), np.float64)


def _erode(mask: BoolImage, pixels: int) -> BoolImage:
    if pixels <= 0:
        return mask
    k = np.ones((2 * pixels + 1, 2 * pixels + 1), np.uint8)
    out: BoolImage = cv2.erode(mask.astype(np.uint8), k, borderValue=0).astype(bool)
    return out


def _ncc_pixels(
    render_image: Any, photo_image: Any, inside: Any, rows: tuple[float, float], erode: Any
) -> tuple[NDArray[np.float64], NDArray[np.float64], tuple[int, int], BoolImage]:
    """The grey levels (render's, photo's) that :func:`appearance_ncc` correlates, the row
    range ``(lo, hi)`` and the band's mask ``(hi − lo, W)`` selecting them (validated)."""
    a = as_image(render_image, "render_image", channels=(1, 3))
    b = as_image(photo_image, "photo_image", channels=(1, 3))
    if a.shape[:2] != b.shape[:2]:
        raise ShapeError(f"photo_image: shape {b.shape} differs from render_image's {a.shape}")
    m = _mask(inside, "inside")
    if m.shape != a.shape[:2]:
        raise ShapeError(f"inside: shape {m.shape} differs from the images' {a.shape[:2]}")
    if isinstance(erode, bool) or not isinstance(erode, (int, np.integer)) or erode < 0:
        raise InputError(f"erode: expected an integer ≥ 0, got {erode!r}")
    lo, hi = _row_range(rows, a.shape[0])
    # erode the band (with a margin: as the whole mask's erosion there)
    e = int(erode)
    ma = max(lo - e, 0)
    m = _erode(m[ma : hi + e], e)[lo - ma : lo - ma + (hi - lo)]
    if not m.any():
        return np.zeros(0), np.zeros(0), (lo, hi), m
    x, y = grey(a[lo:hi][m][:, None]).ravel(), grey(b[lo:hi][m][:, None]).ravel()
    return x, y, (lo, hi), m


def _ncc(x: NDArray[np.float64], y: NDArray[np.float64]) -> float:
    if len(x) < 2:
        return math.nan
    x = x - x.mean()
    y = y - y.mean()
    den = math.sqrt(float(np.dot(x, x)) * float(np.dot(y, y)))
    return float(np.dot(x, y)) / den if den > 0 else math.nan


def appearance_ncc(
    render_image: Any,
    photo_image: Any,
    inside: Any,
    rows: tuple[float, float],
    *,
    erode: int = NCC_ERODE,
) -> float:
    """Zero-mean normalized cross-correlation of the two images' grey levels (:func:`grey`)
    over the pixels of ``inside`` (H, W), eroded by ``erode`` pixels, on ``rows``
    (inclusive). In [−1, 1]: 1 for grey levels related by a positive gain and an offset; NaN
    when fewer than 2 pixels remain or one image is flat there."""
    x, y, _, _ = _ncc_pixels(render_image, photo_image, inside, rows, erode)
    return _ncc(x, y)


def appearance_ncc_regions(
    render_image: Any,
    photo_image: Any,
    inside: Any,
    rows: tuple[float, float],
    regions: Any,
    *,
    erode: int = NCC_ERODE,
) -> dict[int, dict[str, float]]:
    """Where :func:`appearance_ncc` is lost: its pixels split by ``regions`` (H, W) integer
    labels (negative: no region), per label ≥ 0 present among them:

    * ``share``: the fraction of the NCC's pixels in the region;
    * ``local``: the NCC over the region's pixels alone (NaN when flat or fewer than 2);
    * ``without``: what the NCC gains without the region's pixels (positive: the region
      pulls the figure down by that much);
    * ``matched``: what the whole NCC gains when the region's render is replaced by the
      photo's grey levels brought to the render's mean and deviation over all the pixels
      (an upper bound of what fixing the region's appearance alone is worth);
    * ``difference``: the region's mean grey level in the render less the photo's.

    The metric itself is :func:`appearance_ncc`'s, on the same pixels."""
    x, y, (lo, hi), m = _ncc_pixels(render_image, photo_image, inside, rows, erode)
    lab = np.asarray(regions)
    if lab.shape != np.shape(inside):
        raise ShapeError(f"regions: shape {lab.shape} differs from the images' {np.shape(inside)}")
    if lab.dtype.kind not in "iu":
        raise InputError(f"regions: expected integer labels, got dtype {lab.dtype}")
    lab = lab[lo:hi][m]
    whole = _ncc(x, y)
    out: dict[int, dict[str, float]] = {}
    sx, sy = float(x.std()), float(y.std())
    for r in np.unique(lab[lab >= 0]):
        sel = lab == r
        matched = x.copy()
        if sy > 0:
            matched[sel] = x.mean() + (sx / sy) * (y[sel] - y.mean())
        out[int(r)] = {
            "share": float(sel.mean()),
            "local": _ncc(x[sel], y[sel]),
            "without": _ncc(x[~sel], y[~sel]) - whole,
            "matched": _ncc(matched, y) - whole,
            "difference": float(x[sel].mean() - y[sel].mean()),
        }
    return out


def bandpass(
    image: Any,
    head_height: float,
    *,
    mask: Any = None,
    sigmas: tuple[float, float] = BANDPASS_SIGMAS,
) -> NDArray[np.float32]:
    """(H, W) float32 band-pass of an image's grey levels: the difference of two Gaussian
    blurs, σ = ``sigmas`` × ``head_height`` pixels. With ``mask``, both blurs are normalized
    convolutions over the mask's pixels (the background outside it plays no part)."""
    g = grey(image).astype(np.float32)
    h = as_positive(head_height, "head_height")
    fine, coarse = (max(0.5, s * h) for s in sigmas)
    if mask is None:
        return np.asarray(
            cv2.GaussianBlur(g, (0, 0), fine) - cv2.GaussianBlur(g, (0, 0), coarse), np.float32
        )
    m = _mask(mask, "mask").astype(np.float32)
    if m.shape != g.shape:
        raise ShapeError(f"mask: shape {m.shape} differs from the image's {g.shape}")
    gm = g * m

    def blur(s: float) -> NDArray[np.float32]:
        num = cv2.GaussianBlur(gm, (0, 0), s)
        den = cv2.GaussianBlur(m, (0, 0), s)
        return np.asarray(num / np.maximum(den, 1e-3), np.float32)

    return np.asarray((blur(fine) - blur(coarse)) * m, np.float32)
