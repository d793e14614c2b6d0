"""The front photo's keypoints, found by image processing (the default detector's front view,
:class:`facers.fit.heuristic.HeuristicDetector`).

Haar face and eye detection (OpenCV's cascades, shipped in ``cv2.data`` by
opencv-contrib-python-headless 5.1; 5.0.0.93 ships none) locate the eyes; the pupil is the
darkest iris-sized blob in each eye box. The eye corners are the ends of the eye opening:
pixels whose CIELAB colour is far (Otsu threshold) from the cheek's, in the band of rows where
corners lie, walked outwards from the pupil; the colour edge overshoots the outer canthus
(lashes) and stops short of the inner one (caruncle), corrected by :data:`CANTHUS_SHIFT`.
``nose_tip`` (front) is the bottom of the nose on the midline, at the nostrils (the darkest row
of a central band), as the FRL template places it; the mouth line is the darkest-and-reddest
row below it and the mouth corners the ends of that line; the chin (menton) is the strongest
light-to-dark step (lit chin, shadowed neck) on the midline, weighted towards
:data:`CHIN_BELOW_MOUTH` IOD below the mouth; the cheeks are where the skin ends at the row
between nose and mouth (:func:`_skin_end`: long hair falling beside the face is foreground, so
the silhouette's run alone put the FRLL cheeks up to 0.3 IOD out), taken from the silhouette's
run through the face where that ends there too (or the run between is the skin in shadow,
:func:`_shaded_skin`), else the strongest vertical edge 0.7–1.3 IOD from the midline. Measured
on FRLL: the front render's PSNR inside the fitted silhouette 12.8 → 17.0 dB (025), 13.9 →
19.3 dB (001). A face rolled by more than :data:`ROLL_LEVEL_DEG` is levelled first.

**Hair is not skull.** The silhouette includes hair, so a bun, curls or volume would make the
head too tall. Anthropometric ratios bound the skull: the vertex lies at most
:data:`SKULL_TOP_RATIO` × (eye-to-chin distance) above the eye row. Where the silhouette goes
beyond the bound it is hair, which hides the skull: the typical proportion is used instead
(:data:`SKULL_TOP_TYPICAL`) and the keypoint's source says ``"anthropometric"``; otherwise
the source is ``"silhouette"``. Hair within the bound (short hair, some volume) is taken as
head; correct it with a user keypoint if needed.

The face and eye boxes and the pupils depend on the pixels alone and are cached with the photo
(:meth:`facers.fit.photos.Photo.derived`); what follows them is derived again from the user's
points on every call.
"""

from __future__ import annotations

import threading
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import FacersIOError
from .keypoints import Keypoints, Point, PointCollector, smooth1
from .photos import NoFaceError, Photo, silhouette_top, work_scale

__all__ = [
    "CANTHUS_SHIFT",
    "CHIN_BELOW_MOUTH",
    "MOUTH_REDNESS",
    "ROLL_LEVEL_DEG",
    "SKULL_TOP_RATIO",
    "SKULL_TOP_TYPICAL",
    "detect_front",
    "face_box",
]

#: A box (x, y, w, h) in pixels.
_Box = tuple[float, float, float, float]


#: Skull top bound: at most this many eye-to-chin distances above the eye row. Adults' vertex–
#: endocanthion height is about 0.9–1.05 times the endocanthion–menton height (Farkas's norms); the
#: bound leaves room for short hair and cuts buns and volume off. Measured with the detected eye
#: row and chin, the silhouette top sits at 0.98–1.12 eye-to-chin distances on synthetic subjects
#: 0–19 (no hair volume; the bound cuts 3 and 17), 0.99 on FRLL 037 (short hair), 1.10 on 005
#: (some hair: taking it as skull makes the fit worse, 9.7 % IOD against 7.8 %), 1.39 and 1.70 on
#: 025 and 001 (buns): no bound separates them all.
SKULL_TOP_RATIO = 1.1


#: The skull top used where the silhouette is beyond the bound (hair): this many eye-to-chin
#: distances above the eye row (0.9–1.0 on the FRLL subjects with short hair or none).
SKULL_TOP_TYPICAL = 1.0


#: Eye-corner correction (in IOD): the eye opening's colour edge overshoots the outer canthus by
#: the lashes and undershoots the inner one by the caruncle; measured on the FRLL sample (4
#: subjects, 0.03–0.06 IOD each way), so it is a systematic, not a per-face, correction.
CANTHUS_SHIFT = 0.04


#: Cheeks (:func:`_skin_end`): a colour distance (CIELAB, lightness weighted 0.3) beyond which a
#: column is not the cheek's skin, the run of such columns that ends the cheek (IOD), and how
#: far (IOD) the silhouette's end may lie beyond the skin's and still be taken as the cheek.
SKIN_DISTANCE = 12.0


SKIN_LIGHTNESS_WEIGHT = 0.3

#: A cheek whose chromaticity (CIELAB (a*, b*) / L*) is below this is a grey photo's: its
#: colour cannot tell skin from hair, and lightness weighs :data:`GREY_LIGHTNESS_WEIGHT` in
#: the skin's colour distance instead of :data:`SKIN_LIGHTNESS_WEIGHT`. Measured on 12 frll50
#: fronts made grey (2026-12-24): the cheeks' mean distance to those found in colour 13.4 px
#: with 0.3 (001's curls taken for cheek, 97 and 82 px), 6.6 px with 0.6 (worst 26 px).
GREY_CHROMA = 0.05
GREY_LIGHTNESS_WEIGHT = 0.6


SKIN_RUN = 0.03


SKIN_END_TOLERANCE = 0.05


#: A run beyond the skin's end that is the skin's colour in shadow (darker, its CIELAB a*/L* and
#: b*/L* within this fraction of the cheek's) is still cheek: the light falling off where the
#: cheek turns away (measured: 6-13 % off on synthetic subjects' shaded cheeks; 25-47 % for the
#: ears and hair beside FRLL's faces).
SHADED_SKIN_CHROMA = 0.18


#: Menton below the mouth line, in IOD (0.66–0.72 on FRLL; adult norms sto–gn ≈ 0.7 IOD).
CHIN_BELOW_MOUTH = 0.7


#: Head roll (eye line tilt, degrees) above which the front photo is levelled before the
#: mouth, nose, chin and cheeks are looked for along rows and columns.
ROLL_LEVEL_DEG = 2.0


#: Weight of redness (CIELAB a*) against grey level when looking for the line between the lips.
MOUTH_REDNESS = 2.0


#: Idle classifiers by cascade name. One classifier object is not safe to run from two threads
#: at once, so a thread takes an idle one (or loads another) and gives it back: the fit's views
#: run their cascades in threads at once.
_CASCADES: dict[str, list[Any]] = {}
_CASCADE_LOCK = threading.Lock()


def _detect_with(name: str, image: NDArray[Any], *args: Any, **kwargs: Any) -> Any:
    """``detectMultiScale`` of OpenCV's cascade ``name`` (a classifier used by one thread at a
    time)."""
    with _CASCADE_LOCK:
        idle = _CASCADES.setdefault(name, [])
        clf = idle.pop() if idle else None
    if clf is None:
        clf = _cascade(name)
    try:
        return clf.detectMultiScale(image, *args, **kwargs)
    finally:
        with _CASCADE_LOCK:
            _CASCADES[name].append(clf)


def _cascade(name: str) -> Any:
    """A new classifier of OpenCV's Haar cascade ``name``."""
    data = getattr(cv2, "data", None)
    path = Path(data.haarcascades if data is not None else "") / name
    clf = cv2.CascadeClassifier(str(path))
    if clf.empty():
        raise FacersIOError(
            f"OpenCV's Haar cascade {name} is missing ({path}); install "
            "opencv-contrib-python-headless >= 5.1 (5.0.0.93 ships no cascades)"
        )
    return clf


def _f32(a: Any) -> NDArray[np.float32]:
    return np.asarray(a, dtype=np.float32)


def _detect_face(gray: NDArray[np.float32]) -> tuple[float, float, float, float] | None:
    """The largest frontal face (x, y, w, h) in full-resolution pixels, or None."""
    s = work_scale(gray.shape, 480)
    g = cv2.equalizeHist(
        cv2.resize(gray, None, fx=s, fy=s, interpolation=cv2.INTER_AREA).astype(np.uint8)
    )
    best = None
    for name in ("haarcascade_frontalface_default.xml", "haarcascade_frontalface_alt2.xml"):
        faces = _detect_with(name, g, 1.08, 5, minSize=(max(24, g.shape[1] // 8),) * 2)
        if len(faces):
            best = max(faces, key=lambda f: f[2] * f[3])
            break
    if best is None:
        return None
    x, y, w, h = (float(v) / s for v in best)
    return x, y, w, h


def face_box(photo: Photo) -> tuple[float, float, float, float] | None:
    """:func:`_detect_face` of the photo's grey levels (cached with the photo: the orientation
    test, the front detector and the learned landmarks' start share it)."""
    return photo.derived("face_box", lambda _: _detect_face(photo.gray))


def _detect_eyes(
    gray: NDArray[np.float32], face: tuple[float, float, float, float]
) -> tuple[tuple[float, float, float, float] | None, tuple[float, float, float, float] | None]:
    """Eye boxes (x, y, w, h) in the image's left and right halves of the face, or None each."""
    fx, fy, fw, fh = face
    x0, y0 = int(max(0, fx)), int(max(0, fy + 0.15 * fh))
    x1, y1 = int(min(gray.shape[1], fx + fw)), int(min(gray.shape[0], fy + 0.6 * fh))
    roi = gray[y0:y1, x0:x1]
    s = min(1.0, 320.0 / max(1, roi.shape[1]))
    g = cv2.resize(roi, None, fx=s, fy=s, interpolation=cv2.INTER_AREA).astype(np.uint8)
    eyes = _detect_with(
        "haarcascade_eye.xml", g, 1.05, 4, minSize=(max(8, g.shape[1] // 10),) * 2,
        maxSize=(g.shape[1] // 3,) * 2,
    )  # fmt: skip
    halves: list[tuple[float, float, float, float] | None] = [None, None]
    mid = fx + fw / 2
    for side in (0, 1):
        cands = []
        for ex, ey, ew, eh in eyes:
            box = (x0 + ex / s, y0 + ey / s, ew / s, eh / s)
            cx = box[0] + box[2] / 2
            if (cx < mid) == (side == 0) and abs(cx - mid) > 0.1 * fw:
                cands.append(box)
        if cands:
            halves[side] = max(cands, key=lambda b: b[2])
    return halves[0], halves[1]


def _pupil(gray: NDArray[np.float32], cx: float, cy: float, r: float) -> tuple[float, float]:
    """The darkest iris-sized blob within ``r`` of (cx, cy)."""
    h, w = gray.shape
    x0, x1 = int(max(0, cx - r)), int(min(w, cx + r))
    y0, y1 = int(max(0, cy - 0.4 * r)), int(min(h, cy + 0.4 * r))
    roi = gray[y0:y1, x0:x1]
    iris = max(1.5, 0.22 * r)
    # Darker than both its sides: the iris has the bright sclera left and right, while a brow
    # (often darker than the iris) runs on to either side, so plain darkness finds the brow.
    g = cv2.GaussianBlur(roi, (0, 0), 0.5 * iris)
    k = max(1, round(1.8 * iris))
    sides = np.full_like(g, np.inf)
    if g.shape[1] > 2 * k:
        sides[:, k:-k] = np.minimum(g[:, : -2 * k], g[:, 2 * k :])
    d = g - np.where(np.isfinite(sides), sides, g)
    # Prefer the box centre a little: eyebrows and lashes are dark too.
    yy, xx = np.mgrid[y0:y1, x0:x1]
    d = d + 20.0 * (((xx - cx) / r) ** 2 + ((yy - cy) / (0.7 * r)) ** 2)
    iy, ix = np.unravel_index(int(np.argmin(d)), d.shape)
    # The sides test is biased towards the iris's lower half (lashes darken the sides above):
    # the pupil is the darkest iris-sized spot within an iris radius of it.
    a0, a1 = max(0, iy - round(0.6 * iris)), min(d.shape[0], iy + round(0.6 * iris) + 1)
    b0, b1 = max(0, ix - round(0.5 * iris)), min(d.shape[1], ix + round(0.5 * iris) + 1)
    dark = cv2.GaussianBlur(roi, (0, 0), iris)[a0:a1, b0:b1]
    jy, jx = np.unravel_index(int(np.argmin(dark)), dark.shape)
    return float(x0 + b0 + jx), float(y0 + a0 + jy)


def _eye_corners(
    lab: NDArray[np.float32], pupil: tuple[float, float], iod: float, image_left: bool
) -> tuple[tuple[float, float], tuple[float, float]]:
    """(outer, inner) corners of one eye: the ends of the eye opening either side of the pupil.

    The opening (sclera, iris, lid margins) differs in colour from the skin: the skin reference
    is the median CIELAB colour of the cheek just below the eye, and a pixel belongs to the opening
    when its colour distance exceeds a threshold (Otsu's, over the eye's box; on the outer side,
    when nothing beyond the iris passes it, a second Otsu threshold among the pixels below it).
    Adult eye corners lie 0.18–0.27 IOD to either side of the pupil and up to 0.09 IOD below it;
    within that band of rows (leaving out the lashes and crease above), walking out from the
    pupil, a corner is the last column that still holds opening pixels, at the mean row of those
    pixels.
    """
    px, py = pupil
    h, w = lab.shape[:2]
    x0, x1 = int(max(0, px - 0.42 * iod)), int(min(w, px + 0.42 * iod))
    y0, y1 = int(max(0, py - 0.02 * iod)), int(min(h, py + 0.1 * iod + 1))
    cy0, cy1 = int(min(h - 1, py + 0.22 * iod)), int(min(h, py + 0.34 * iod))
    cheek = lab[cy0:cy1, int(max(0, px - 0.2 * iod)) : int(min(w, px + 0.2 * iod))].reshape(-1, 3)
    ref = (
        np.median(cheek, axis=0)
        if len(cheek)
        else np.median(lab[y0:y1, x0:x1].reshape(-1, 3), axis=0)
    )
    roi = cv2.GaussianBlur(lab[y0:y1, x0:x1], (0, 0), max(1.0, 0.008 * iod))
    dist = np.linalg.norm((roi - ref) * np.array([0.6, 1.0, 1.0], np.float32), axis=-1)
    d8 = np.clip(dist * (255.0 / max(1e-3, float(dist.max()))), 0, 255).astype(np.uint8)
    t, _ = cv2.threshold(d8, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
    c_p = round(px) - x0
    # A strongly coloured iris (blue on pale skin) can take Otsu's split for itself: then no
    # opening shows beyond the iris on the outer side, and a second split among the pixels below
    # the first separates the white from the skin there. (Not on the inner side: there the
    # opening of a narrow eye may end early, and a lower threshold walks on into the skin.)
    below = d8[d8 <= t]
    low = cv2.threshold(below, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)[0] if len(below) else t
    out: list[tuple[float, float]] = []
    for sign in (-1, 1):
        outer = (sign < 0) == image_left
        for thr in (t, low) if outer else (t,):
            opening = d8 > thr
            has = opening.any(axis=0)
            i = start = c_p + sign * int(0.15 * iod)
            best = i
            gap = 0
            while 0 <= i < len(has) and abs(i - c_p) < 0.32 * iod:
                if has[i]:
                    best, gap = i, 0
                else:
                    gap += 1
                    if gap > max(2, int(0.02 * iod)):
                        break
                i += sign
            if not (0 <= start < len(has)) or has[start] or best != start:
                break
        # The opening's last column is a few pixels tall and lashes bias it upwards: average its
        # row with the usual corner height (canthal tilt: inner corners lower than outer ones).
        usual = py + (0.035 if outer else 0.06) * iod
        best = min(max(best, 0), len(has) - 1)
        rows = np.flatnonzero(opening[:, best])
        row = 0.5 * (float(y0 + rows.mean()) + usual) if len(rows) else usual
        out.append((float(x0 + best), row))
    # The colour edge lies outside the outer canthus (lashes, liner) and inside the inner one (the
    # caruncle is skin-coloured): move both towards the nose by CANTHUS_SHIFT IOD.
    towards_nose = 1.0 if image_left else -1.0
    out = [(c + towards_nose * CANTHUS_SHIFT * iod, r) for c, r in out]
    left_pt, right_pt = out
    # For the eye on the image's left (subject's right), the outer corner is on the image's left.
    return (left_pt, right_pt) if image_left else (right_pt, left_pt)


def _band_profile(
    gray: NDArray[np.float32], c0: float, c1: float, r0: float, r1: float, axis: int
) -> tuple[NDArray[np.float64], int]:
    """The mean of ``gray[r0:r1, c0:c1]`` along ``axis`` (1: one value per row) and the first
    row (or column) it starts at; the box is clipped to the image."""
    h, w = gray.shape
    x0, x1 = int(max(0, c0)), int(min(w, c1))
    y0, y1 = int(max(0, r0)), int(min(h, r1))
    roi = gray[y0:y1, x0:x1].astype(np.float64)
    if roi.size == 0:
        return np.zeros(0), (y0 if axis == 1 else x0)
    return roi.mean(axis=axis), (y0 if axis == 1 else x0)


def _walk_out(
    prof: NDArray[np.float64], start: int, sign: int, lo: int, hi: int, thr: float
) -> int:
    """The last index at distance lo..hi from ``start`` (towards ``sign``) with prof <= thr."""
    best = start + sign * lo
    for d in range(lo, hi):
        i = start + sign * d
        if not 0 <= i < len(prof):
            break
        if prof[i] <= thr:
            best = i
    return min(max(best, 0), len(prof) - 1)


def _cheek_colours(
    lab: NDArray[np.float32], row: int, mid: float, sign: int, iod: float
) -> tuple[NDArray[np.float32], NDArray[np.float32], int, int] | None:
    """The mean CIELAB colour of each column over a band of rows about ``row``, the cheek's
    reference colour (their median 0.35-0.55 IOD from the midline towards ``sign``) and that
    range's columns; None when the range is too narrow."""
    h, w = lab.shape[:2]
    half = max(1, int(0.03 * iod))
    cols = lab[max(0, row - half) : min(h, row + half + 1)].mean(axis=0)
    near = [round(mid + sign * f * iod) for f in (0.35, 0.55)]
    a0, a1 = max(0, min(near)), min(w, max(near) + 1)
    if a1 - a0 < 3:
        return None
    return cols, np.median(cols[a0:a1], axis=0), a0, a1


def _shaded_skin(
    lab: NDArray[np.float32], row: int, mid: float, sign: int, iod: float, a: int, b: int
) -> bool:
    """Whether columns ``a``..``b`` of ``row`` are the cheek's skin in shadow: darker than the
    cheek 0.35-0.55 IOD from the midline, with its chromaticity (a*/L*, b*/L*) within
    :data:`SHADED_SKIN_CHROMA` of the cheek's."""
    cheek = _cheek_colours(lab, row, mid, sign, iod)
    lo, hi = max(0, min(a, b)), min(lab.shape[1], max(a, b) + 1)
    if cheek is None or hi - lo < 1:
        return False
    cols, ref, _, _ = cheek
    run = cols[lo:hi]
    if ref[0] <= 1.0 or float(run[:, 0].mean()) >= ref[0]:
        return False
    ref_chroma = ref[1:] / ref[0]
    if float(np.linalg.norm(ref_chroma)) < GREY_CHROMA:  # a grey photo: no colour to tell skin by
        return False
    run_chroma = (run[:, 1:] / np.maximum(run[:, :1], 1.0)).mean(axis=0)
    off = float(np.linalg.norm(run_chroma - ref_chroma))
    return off <= SHADED_SKIN_CHROMA * float(np.linalg.norm(ref_chroma))


def _skin_end(
    lab: NDArray[np.float32], row: int, mid: float, sign: int, iod: float, limit: int
) -> int | None:
    """Where the skin ends walking out from the cheek along ``row`` (towards ``sign``), or None.

    The skin reference is the median CIELAB colour of the cheek 0.35-0.55 IOD from the midline
    on a band of rows; a column is skin while its colour distance to it (lightness weighted
    :data:`SKIN_LIGHTNESS_WEIGHT`) stays within :data:`SKIN_DISTANCE` or 3 times the reference's own
    spread. The cheek ends at the first run of :data:`SKIN_RUN` IOD of non-skin columns (hair
    falling beside the face, an ear's shadow, the background), at most at ``limit`` (the
    silhouette's end)."""
    w = lab.shape[1]
    cheek = _cheek_colours(lab, row, mid, sign, iod)
    if cheek is None:
        return None
    cols, ref, a0, a1 = cheek
    # a grey photo has only lightness to tell skin from hair by
    grey = ref[0] > 1.0 and float(np.linalg.norm(ref[1:] / ref[0])) < GREY_CHROMA
    lightness = GREY_LIGHTNESS_WEIGHT if grey else SKIN_LIGHTNESS_WEIGHT
    weight = np.array([lightness, 1.0, 1.0], np.float32)
    dist = np.linalg.norm((cols - ref) * weight, axis=1)
    spread = float(np.median(dist[a0:a1]))
    thr = max(SKIN_DISTANCE, 3.0 * spread)
    run = max(2, int(SKIN_RUN * iod))
    i = round(mid + sign * 0.55 * iod)
    bad = 0
    while 0 <= i < w and (i - limit) * sign <= 0:
        bad = bad + 1 if dist[i] > thr else 0
        if bad >= run:
            return int(i - sign * (run - 1))
        i += sign
    return None


def _skull_top(
    mask: NDArray[np.bool_], mid: float, half: float, eye_row: float, chin_row: float
) -> tuple[tuple[float, float], str]:
    """Top of the skull above column ``mid``: the silhouette top, bounded by facial proportions."""
    w = mask.shape[1]
    c0, c1 = int(max(0, mid - half)), int(min(w, mid + half + 1))
    rows = np.flatnonzero(mask[:, c0:c1].any(axis=1))
    bound = eye_row - SKULL_TOP_RATIO * (chin_row - eye_row)
    typical = max(0.0, eye_row - SKULL_TOP_TYPICAL * (chin_row - eye_row))
    if len(rows) == 0 or rows[0] < bound:
        return (mid, typical), "anthropometric"
    return (mid, float(rows[0])), "silhouette"


def _chin_row(sm: NDArray[np.float32], mid: float, mouth_row: float, iod: float) -> float:
    """The menton's row below the mouth line (module docstring)."""
    # Chin: the strongest light-to-dark step (lit chin above, shadowed neck below) on the midline,
    # weighted by a Gaussian prior around mouth + CHIN_BELOW_MOUTH IOD so that the edges inside a
    # beard or a double chin do not win over the jaw line.
    prior = mouth_row + CHIN_BELOW_MOUTH * iod
    prof, r0 = _band_profile(
        sm, mid - 0.12 * iod, mid + 0.12 * iod, prior - 0.3 * iod, prior + 0.35 * iod, 1
    )
    if len(prof) > 4:
        k = max(1, int(0.03 * iod))
        p = smooth1(prof, 0.01 * iod)
        step = np.zeros(len(p))
        step[k:-k] = np.maximum(p[: -2 * k] - p[2 * k :], 0.0)
        rows = r0 + np.arange(len(p))
        weight = np.exp(-0.5 * ((rows - prior) / (0.12 * iod)) ** 2)
        chin_row = float(rows[int(np.argmax(step * weight))]) if step.max() > 0 else prior
    else:
        chin_row = prior
    return chin_row


def _cheeks(
    lab: NDArray[np.float32], sm: NDArray[np.float32], mask: NDArray[np.bool_], row: int,
    mid: float, iod: float,
) -> list[tuple[int, str]]:  # fmt: skip
    """The cheeks' columns on ``row`` (the image's left one first) and their sources."""
    w = mask.shape[1]
    # Cheeks: at the row between nose and mouth (below the ears' top half), the end of the
    # silhouette's run through the midline if it lies 0.62-1.05 IOD from it; otherwise (hair or
    # ears widen the run) the strongest vertical edge 0.7-1.3 IOD from the midline on the grey
    # profile of a few rows (the cheek against hair, ear shadow or background).
    run = mask[row]
    c = min(max(round(mid), 0), w - 1)
    ends = []
    for sign in (-1, 1):
        i = c
        while 0 <= i + sign < w and run[i + sign]:
            i += sign
        ends.append(i)
    band = sm[max(0, row - int(0.05 * iod)) : row + int(0.05 * iod) + 1].mean(axis=0)
    grad = np.abs(np.gradient(smooth1(band.astype(np.float64), 0.01 * iod)))
    cheeks: list[tuple[int, str]] = []
    for sign, end in zip((-1, 1), ends, strict=True):
        skin_c = _skin_end(lab, row, mid, sign, iod, end)
        if 0.62 * iod <= abs(end - mid) <= 1.05 * iod and (
            skin_c is None
            or abs(skin_c - end) <= SKIN_END_TOLERANCE * iod
            or _shaded_skin(lab, row, mid, sign, iod, skin_c, end)
        ):
            cheeks.append((end, "silhouette"))
            continue
        if skin_c is not None and 0.62 * iod <= abs(skin_c - mid) <= 1.05 * iod:
            cheeks.append((skin_c, "detected"))
            continue
        near, far = round(mid + sign * 0.7 * iod), round(mid + sign * 1.3 * iod)
        a0, a1 = max(0, min(near, far)), min(w, max(near, far) + 1)
        if a1 - a0 > 2:
            cheeks.append((a0 + int(np.argmax(grad[a0:a1])), "detected"))
        else:
            cheeks.append((round(mid + sign * 0.9 * iod), "estimated"))
    return cheeks


def _find_eyes(photo: Photo) -> tuple[_Box | None, tuple[_Box | None, _Box | None], list[Point]]:
    """The face box, the eye boxes and the pupils (:func:`_pupil`) of a front photo: what the
    front detector finds before any user point counts (cached per photo: a re-fit after a
    dragged keypoint runs no cascade)."""
    gray = photo.gray
    face = face_box(photo)
    if face is None:
        return None, (None, None), []
    fx, fy, fw, fh = face
    boxes = _detect_eyes(gray, face)
    pupils: list[Point] = []
    for side, box in enumerate(boxes):
        if box is None:  # the eye's usual place in a Haar face box
            cx, cy, r = fx + (0.31 if side == 0 else 0.69) * fw, fy + 0.40 * fh, 0.12 * fw
        else:
            cx, cy, r = box[0] + box[2] / 2, box[1] + box[3] / 2, box[2] / 2
        pupils.append(_pupil(gray, cx, cy, r))
    return face, boxes, pupils


def detect_front(photo: Photo, user: Mapping[str, Point], *, level: bool = True) -> Keypoints:
    """The front keypoints of ``photo`` (module docstring), the user's points kept and the
    others derived from them; a head rolled by more than :data:`ROLL_LEVEL_DEG` is levelled
    first (``level``)."""
    gray = photo.gray
    lab = photo.lab
    h, w = gray.shape
    P = PointCollector("front", user)
    eye_names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
    face, boxes, pupils = photo.derived("front_eyes", lambda _: _find_eyes(photo))
    if face is None and not all(n in user for n in eye_names):
        raise NoFaceError(
            "no face found (OpenCV's frontal-face cascade): is this a frontal photo of a face? "
            "Give the eye corners in the keypoints JSON to skip face detection"
        )
    if face is not None:
        fw = face[2]
        iod = float(np.hypot(pupils[1][0] - pupils[0][0], pupils[1][1] - pupils[0][1]))
        if iod < 0.2 * fw:
            iod = 0.4 * fw
        roll = float(
            np.degrees(np.arctan2(pupils[1][1] - pupils[0][1], pupils[1][0] - pupils[0][0]))
        )
        if level and ROLL_LEVEL_DEG < abs(roll) < 30.0 and all(b is not None for b in boxes):
            return _detect_front_levelled(photo, user, pupils, roll)
        ro, ri = _eye_corners(lab, pupils[0], iod, image_left=True)
        lo, li = _eye_corners(lab, pupils[1], iod, image_left=False)
        P.set("right_eye_outer", ro)
        P.set("right_eye_inner", ri)
        P.set("left_eye_inner", li)
        P.set("left_eye_outer", lo)
    else:
        for n in eye_names:
            P.set(n, user[n], "user")
    e = np.array([P.points[n] for n in eye_names])
    mid = float(e[:, 0].mean())
    eye_row = float(e[:, 1].mean())
    # Each pupil sits about midway between its eye's corners, so the inter-ocular (pupil)
    # distance is the mean of the outer-outer and inner-inner distances (also for user corners).
    iod = float(0.5 * ((e[3, 0] - e[0, 0]) + (e[2, 0] - e[1, 0])))
    if face is not None and not any(n in user for n in eye_names):
        # The detected pupils measure it directly; the detected corners are less sure (a
        # painted or made-up lash line moves the outer ones by 0.1 IOD).
        iod = float(np.hypot(pupils[1][0] - pupils[0][0], pupils[1][1] - pupils[0][1]))
    iod = max(iod, 4.0)
    sm = _f32(cv2.GaussianBlur(gray, (0, 0), max(1.0, 0.02 * iod)))

    # Nose: the nostrils are the darkest row of the central band between eyes and mouth.
    prof, r0 = _band_profile(
        sm, mid - 0.25 * iod, mid + 0.25 * iod, eye_row + 0.45 * iod, eye_row + 0.8 * iod, 1
    )
    nostril = (
        float(r0 + int(np.argmin(smooth1(prof, 0.02 * iod)))) if len(prof) else eye_row + 0.6 * iod
    )
    P.set("nose_tip", (mid, nostril + 0.03 * iod))
    nose_row = P.points["nose_tip"][1]

    # Mouth: the darkest row of a narrow central band below the nose, counting redness (CIELAB
    # a*) as lightness removed, so that the line between the lips wins over a grey beard; the
    # corners are where that dark-and-red line ends.
    ra, rb = max(eye_row + 0.82 * iod, nose_row + 0.2 * iod), eye_row + 1.22 * iod
    ya, yb = int(max(0, ra - 0.1 * iod)), int(min(h, rb + 0.1 * iod))
    a_star = lab[ya:yb, :, 1]
    lipness = sm.copy()
    if a_star.size:
        lipness[ya:yb] = sm[ya:yb] - MOUTH_REDNESS * (a_star - float(np.median(a_star)))
    lipness = _f32(cv2.GaussianBlur(lipness, (0, 0), max(1.0, 0.01 * iod)))
    prof, r0 = _band_profile(lipness, mid - 0.15 * iod, mid + 0.15 * iod, ra, rb, 1)
    mouth_row = float(r0 + int(np.argmin(prof))) if len(prof) else nose_row + 0.45 * iod
    band = lipness[int(max(0, mouth_row - 0.04 * iod)) : int(min(h, mouth_row + 0.04 * iod + 1))]
    x0 = int(max(0, mid - 0.7 * iod))
    x1 = int(min(w, mid + 0.7 * iod))
    mprof = band[:, x0:x1].min(axis=0).astype(np.float64)
    margs = band[:, x0:x1].argmin(axis=0)
    c_mid = round(mid) - x0
    line = float(np.median(mprof[max(0, c_mid - int(0.1 * iod)) : c_mid + int(0.1 * iod) + 1]))
    skin_idx = np.abs(np.arange(len(mprof)) - c_mid) > 0.55 * iod
    skin = float(np.median(mprof[skin_idx])) if skin_idx.any() else float(mprof.max())
    thr = line + 0.5 * (skin - line)
    b0 = int(max(0, mouth_row - 0.04 * iod))
    for name, sign in (("right_mouth", -1), ("left_mouth", 1)):
        i = _walk_out(mprof, c_mid, sign, int(0.15 * iod), int(0.5 * iod), thr)
        P.set(name, (float(x0 + i), float(b0 + margs[i])))
    mouth_row = float(np.mean([P.points["right_mouth"][1], P.points["left_mouth"][1]]))

    P.set("chin", (mid, _chin_row(sm, mid, mouth_row, iod)))
    chin_row = P.points["chin"][1]

    mask = photo.mask
    top, src = _skull_top(mask, mid, 0.3 * iod, eye_row, chin_row)
    P.set("head_top", top, src)

    row = min(max(round(0.5 * (nose_row + mouth_row)), 0), h - 1)
    cheeks = _cheeks(lab, sm, mask, row, mid, iod)
    (lft, src_l), (rgt, src_r) = cheeks
    P.set("right_cheek", (float(lft), float(row)), src_l)
    P.set("left_cheek", (float(rgt), float(row)), src_r)
    return P.keypoints(silhouette_top(mask))


def _detect_front_levelled(
    photo: Photo, user: Mapping[str, Point], pupils: list[Point], roll: float
) -> Keypoints:
    """Front keypoints of a tilted head: rotate the photo about the pupils' midpoint so that the
    eyes are level (the row and column profiles assume an upright face), detect, rotate back.
    (The pupils are the photo's own, so the levelled photo is cached with it.)"""
    h, w = photo.shape
    centre = (0.5 * (pupils[0][0] + pupils[1][0]), 0.5 * (pupils[0][1] + pupils[1][1]))
    fwd = np.asarray(cv2.getRotationMatrix2D(centre, roll, 1.0), dtype=np.float64)
    back = np.asarray(cv2.invertAffineTransform(fwd), dtype=np.float64)

    def levelled(image: NDArray[np.uint8]) -> Photo:
        rot = cv2.warpAffine(
            image, fwd, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
        )
        return Photo.of(np.asarray(rot, dtype=np.uint8))

    rot = photo.derived("levelled", levelled)

    def move(m: NDArray[np.float64], p: tuple[float, float]) -> tuple[float, float]:
        q = m @ np.array([p[0], p[1], 1.0])
        return float(q[0]), float(q[1])

    kp = detect_front(rot, {k: move(fwd, v) for k, v in user.items()}, level=False)
    points = {k: (user[k] if k in user else move(back, v)) for k, v in kp.points.items()}
    # the silhouette points are clipped back into the image after the rotation
    points = {
        k: (min(max(c, 0.0), w - 1.0), min(max(r, 0.0), h - 1.0)) for k, (c, r) in points.items()
    }
    top = None if kp.silhouette_top is None else move(back, kp.silhouette_top)
    return Keypoints("front", points, dict(kp.source), {}, top)
