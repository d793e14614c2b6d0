"""Photo loading, foreground segmentation, automatic keypoints and normalization (SPEC §1.1).

A photo goes through four steps here, each usable on its own:

1. :func:`load_photo` reads a path or takes an array and returns an ``(H, W, 3)`` uint8 RGB
   image (grayscale is replicated, RGBA is composited over a plain grey, 16-bit is scaled down).
2. :func:`segment_foreground` separates the subject from a plain background: the background
   colour is a smooth (quadratic) surface fitted robustly to the image border, so vignetting and
   gradients in studio backdrops are tolerated; pixels far from it are foreground; a morphological
   opening and closing, hole filling and the largest connected component give the silhouette.
3. :func:`detect_keypoints` finds the keypoints of one view (see :data:`FRONT_POINTS` and
   :data:`SIDE_POINTS`) in the original photo's pixels, ``(col, row)``:

   - front: Haar face and eye detection (OpenCV's cascades, shipped in ``cv2.data`` by
     opencv-contrib-python-headless 5.1; 5.0.0.93 ships none) locate the eyes; the pupil is the
     darkest iris-sized blob in each eye box. The eye corners are the ends of the eye opening:
     pixels whose CIELAB colour is far (Otsu threshold) from the cheek's, in the band of rows
     where corners lie, walked outwards from the pupil; the colour edge overshoots the outer
     canthus (lashes) and stops short of the inner one (caruncle), corrected by
     :data:`CANTHUS_SHIFT`. ``nose_tip`` (front) is the bottom of the nose on the midline, at the
     nostrils (the darkest row of a central band), as the FRL template places it; the mouth line
     is the darkest-and-reddest row below it and the mouth corners the ends of that line; the chin
     (menton) is the strongest light-to-dark step (lit chin, shadowed neck) on the midline, weighted
     towards :data:`CHIN_BELOW_MOUTH` IOD below the mouth; the cheeks are where the skin ends
     at the row between nose and mouth (:func:`_skin_end`: long hair falling beside the face is
     foreground, so the silhouette's run alone put the FRLL cheeks up to 0.3 IOD out), taken
     from the silhouette's run through the face where that ends there too (or the run between
     is the skin in shadow, :func:`_shaded_skin`), else the strongest
     vertical edge 0.7–1.3 IOD from the midline. Measured on FRLL: the front render's PSNR
     inside the fitted silhouette 12.8 → 17.0 dB (025), 13.9 → 19.3 dB (001). A face rolled
     by more than :data:`ROLL_LEVEL_DEG` is levelled first.
   - side: the profile silhouette. The side whose contour is bumpier over the middle of the head
     is the face (:func:`facing`). The nose tip is the most protruding face-side point between 30 %
     and 90 % of the way from the silhouette top to the neck (its narrowest row); the chin
     (menton) is found walking up the contour from the neck: past the flat underside of the jaw,
     where the contour turns steep; the eye corner is the posterior end of the strongest small
     dark feature (black-hat: lashes and iris) in the region where proportions put the eye, or
     of the eye's white behind it (:func:`_sclera_end`; the eye is the dark feature the white
     follows, if one does) (when
     the two profiles' eyes disagree, :func:`normalize` looks for the higher one again about the
     other's height: a brow can be that feature, :data:`EYE_SIDE_DISAGREEMENT`); the back of head
     is the most posterior silhouette point between the skull top and the nose.

   **Hair is not skull.** The silhouette includes hair, so a bun, curls or volume would make the
   head too tall or too long. Anthropometric ratios bound the skull: the vertex lies at most
   :data:`SKULL_TOP_RATIO` × (eye-to-chin distance) above the eye row (a profile's
   :data:`SKULL_TOP_RATIO_SIDE` above its outer eye corner), and the back of the head
   at most :data:`SKULL_DEPTH_RATIO` × (head height) behind the nose tip. Where the silhouette
   goes beyond a bound it is hair, which hides the skull: the typical proportion is used instead
   (:data:`SKULL_TOP_TYPICAL`, :data:`SKULL_DEPTH_TYPICAL`) and the keypoint's source says
   ``"anthropometric"`` (and :attr:`Normalized.report` says so); otherwise the source is
   ``"silhouette"``. Hair within the bounds (short hair, some volume) is taken as head; correct
   it with a user keypoint if needed. When only the front's head top was bounded and both
   profiles' tops are silhouette points that agree, the front's top is taken from the profiles
   instead (source ``"profiles"``): their top-to-eye height, scaled by the ratio of the views'
   eye-to-chin heights (:data:`PROFILE_TOP_AGREEMENT`).
4. :func:`normalize` scales the three photos so the head (top to chin) has the same height in
   each and translates them so the eye corners share one row, returning the normalized photos,
   the per-view similarity transforms and the measures l_x, l_y, l_z.

Sides are the subject's own (SPEC §0): in the front photo the subject's left eye appears on the
image's **right**; the ``left`` photo shows the subject's left cheek with the nose pointing to the
image's **left**, the ``right`` photo the other way. A side photo whose nose points the wrong
way is reported (a :class:`OrientationWarning` and an entry in :attr:`Normalized.report`) and, with
``fix_orientation=True``, mirrored (one wrong photo) or swapped with the other side (both wrong).

User keypoints
--------------
Any keypoint can be given by the user, as a dict or a JSON file of this form (original photo
pixels, ``[col, row]``; any subset of views and names)::

    {
      "front": {"chin": [672, 995], "left_eye_outer": [823, 631]},
      "left":  {"nose_tip": [402, 610]},
      "right": {}
    }

A user keypoint replaces the automatic one before the dependent ones are derived from it (e.g.
a corrected chin moves the anthropometric skull top). Unknown views or names, values that are
not two finite numbers and points outside the image raise :class:`KeypointsError`. If a view's
points are all given, no detection runs on it.
"""

from __future__ import annotations

import json
import os
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy import ndimage

from ._validate import as_image
from .errors import FacersIOError, InputError
from .projection import Similarity

__all__ = [
    "CANTHUS_SHIFT",
    "CHIN_BELOW_MOUTH",
    "FRONT_POINTS",
    "MAX_BACKGROUND_NOISE",
    "MAX_HEIGHT_RATIO",
    "MIN_PLAIN_BORDER",
    "MIN_SIDE",
    "MOUTH_REDNESS",
    "ROLL_LEVEL_DEG",
    "SIDE_POINTS",
    "SKULL_DEPTH_RATIO",
    "SKULL_DEPTH_TYPICAL",
    "SKULL_TOP_RATIO",
    "SKULL_TOP_RATIO_SIDE",
    "SKULL_TOP_TYPICAL",
    "VIEWS",
    "ImageTooSmallError",
    "Keypoints",
    "KeypointsError",
    "NoFaceError",
    "Normalized",
    "OrientationWarning",
    "Similarity",
    "UnreadableImageError",
    "detect_keypoints",
    "facing",
    "fill_holes",
    "load_keypoints",
    "load_photo",
    "normalize",
    "segment_foreground",
]

VIEWS = ("front", "left", "right")

#: The smallest accepted photo side in pixels: below it the eyes are a few pixels wide and the
#: cascades and the corner refinement cannot work.
MIN_SIDE = 200

#: Front keypoint names (subject's own sides: ``left_*`` appear on the image's right).
FRONT_POINTS = (
    "head_top",
    "chin",
    "right_eye_outer",
    "right_eye_inner",
    "left_eye_inner",
    "left_eye_outer",
    "right_cheek",
    "left_cheek",
    "right_mouth",
    "left_mouth",
    "nose_tip",
)

#: Side keypoint names; ``eye_corner`` is the outer corner visible in profile.
SIDE_POINTS = ("head_top", "chin", "nose_tip", "back_of_head", "eye_corner")

#: Skull top bound: at most this many eye-to-chin distances above the eye row. Adults' vertex–
#: endocanthion height is about 0.9–1.05 times the endocanthion–menton height (Farkas's norms); the
#: bound leaves room for short hair and cuts buns and volume off. Measured with the detected eye
#: row and chin, the silhouette top sits at 0.98–1.12 eye-to-chin distances on synthetic subjects
#: 0–19 (no hair volume; the bound cuts 3 and 17), 0.99 on FRLL 037 (short hair), 1.10 on 005
#: (some hair: taking it as skull makes the fit worse, 9.7 % IOD against 7.8 %), 1.39 and 1.70 on
#: 025 and 001 (buns): no bound separates them all.
SKULL_TOP_RATIO = 1.1

#: The same bound in a profile, from its outer eye corner (lower than the front's mean corner
#: row, so the ratio is larger): the silhouette top sits at 0.96–1.11 eye-to-chin distances on
#: synthetic subjects 0–19, 0.91–0.98 on FRLL 037 and 1.16–1.90 where FRLL's hair rises above
#: the skull (005, 025, 001); the bound lies between.
SKULL_TOP_RATIO_SIDE = 1.135

#: The profiles' head tops stand in for a bounded front one only if their top-to-eye heights, in
#: units of their eye-to-chin heights, differ by at most this fraction.
PROFILE_TOP_AGREEMENT = 0.05

#: The skull top used where the silhouette is beyond the bound (hair): this many eye-to-chin
#: distances above the eye row (0.9–1.0 on the FRLL subjects with short hair or none).
SKULL_TOP_TYPICAL = 1.0

#: Skull depth bound: nose tip to back of head at most this many head heights (vertex–menton).
#: Adult head length (g–op) is about 0.8–0.95 head heights and the nose adds about 0.1; hair
#: beyond this (a bun, a ponytail, curls) is cut off at the bound.
SKULL_DEPTH_RATIO = 1.08

#: The nose-tip-to-back-of-head depth used where the silhouette is beyond the bound (hair), in
#: head heights (1.01–1.02 on the FRLL subjects with short hair or none).
SKULL_DEPTH_TYPICAL = 1.0

#: Eye-corner correction (in IOD): the eye opening's colour edge overshoots the outer canthus by
#: the lashes and undershoots the inner one by the caruncle; measured on the FRLL sample (4
#: subjects, 0.03–0.06 IOD each way), so it is a systematic, not a per-face, correction.
CANTHUS_SHIFT = 0.04

#: Cheeks (:func:`_skin_end`): a colour distance (CIELAB, lightness weighted 0.3) beyond which a
#: column is not the cheek's skin, the run of such columns that ends the cheek (IOD), and how
#: far (IOD) the silhouette's end may lie beyond the skin's and still be taken as the cheek.
SKIN_DISTANCE = 12.0
SKIN_LIGHTNESS_WEIGHT = 0.3
SKIN_RUN = 0.03
SKIN_END_TOLERANCE = 0.05
#: A run beyond the skin's end that is the skin's colour in shadow (darker, its CIELAB a*/L* and
#: b*/L* within this fraction of the cheek's) is still cheek: the light falling off where the
#: cheek turns away (measured: 6-13 % off on synthetic subjects' shaded cheeks; 25-47 % for the
#: ears and hair beside FRLL's faces).
SHADED_SKIN_CHROMA = 0.18

#: Menton below the mouth line, in IOD (0.66–0.72 on FRLL; adult norms sto–gn ≈ 0.7 IOD).
CHIN_BELOW_MOUTH = 0.7

#: Largest accepted ratio between the head's heights (top to chin, pixels) in the three photos;
#: beyond it the photos hardly come from one session, or a keypoint is wrong.
MAX_HEIGHT_RATIO = 3.0

#: Head roll (eye line tilt, degrees) above which the front photo is levelled before the
#: mouth, nose, chin and cheeks are looked for along rows and columns.
ROLL_LEVEL_DEG = 2.0

#: Smallest fraction of the image border that must fit one smooth background colour (the
#: subject and clothing may cover the rest).
MIN_PLAIN_BORDER = 0.4

#: Largest robust spread (grey levels) of the border's colour around the fitted background
#: (1.3–7 on the FRLL photos, where clothing at the bottom bends the fit).
MAX_BACKGROUND_NOISE = 15.0

#: Weight of redness (CIELAB a*) against grey level when looking for the line between the lips.
MOUTH_REDNESS = 2.0


class UnreadableImageError(FacersIOError):
    """A photo file is missing, unreadable or not an image."""


class ImageTooSmallError(InputError):
    """A photo is smaller than :data:`MIN_SIDE` pixels on a side."""


class NoFaceError(InputError):
    """No head or face was found in a photo (blank image, no face, unplain background)."""


class KeypointsError(InputError):
    """User keypoints are malformed: an unknown view or name, or a point outside the image."""


class OrientationWarning(UserWarning):
    """A side photo looks mirrored, or left and right look swapped."""


# --------------------------------------------------------------------------------------------
# Loading


def load_photo(
    photo: str | os.PathLike[str] | NDArray[Any], name: str = "photo"
) -> NDArray[np.uint8]:
    """Read a photo as an ``(H, W, 3)`` uint8 RGB, C-contiguous image.

    Parameters
    ----------
    photo : path or array
        A file OpenCV can decode (JPEG, PNG, TIFF, ...) or an array ``(H, W)``, ``(H, W, 1)``,
        ``(H, W, 3)`` (RGB) or ``(H, W, 4)`` (RGBA) of uint8.
    name : str
        What to call the photo in error messages (e.g. ``"front"``).

    Grayscale is replicated to three channels; an alpha channel is composited over a plain light
    grey (a transparent background becomes a plain one); 16-bit files are scaled to 8 bits.

    Raises
    ------
    UnreadableImageError
        The file is missing, a folder, unreadable or not an image.
    ImageTooSmallError
        A side is shorter than :data:`MIN_SIDE` pixels.
    """
    if isinstance(photo, (str, os.PathLike)):
        path = Path(photo)
        if not path.exists():
            raise UnreadableImageError(f"{name}: {path}: no such file")
        if path.is_dir():
            raise UnreadableImageError(f"{name}: {path}: is a directory, expected an image file")
        try:
            data = np.fromfile(path, dtype=np.uint8)
        except OSError as exc:
            raise UnreadableImageError(f"{name}: {path}: cannot be read ({exc})") from None
        # JPEGs (no alpha) are decoded so that their EXIF orientation is applied, as a photo
        # viewer shows them; other formats unchanged, to keep an alpha channel.
        jpeg = data.size > 2 and data[0] == 0xFF and data[1] == 0xD8
        flags = cv2.IMREAD_ANYCOLOR | cv2.IMREAD_ANYDEPTH if jpeg else cv2.IMREAD_UNCHANGED
        arr = cv2.imdecode(data, flags) if data.size else None
        if arr is None:
            raise UnreadableImageError(
                f"{name}: {path}: not an image OpenCV can decode (JPEG, PNG, TIFF, BMP, ...)"
            )
        if arr.dtype == np.uint16:
            arr = (arr.astype(np.float32) / 257.0).round().astype(np.uint8)
        elif arr.dtype != np.uint8:
            raise UnreadableImageError(f"{name}: {path}: unsupported pixel type {arr.dtype}")
        if arr.ndim == 3 and arr.shape[2] == 3:
            arr = arr[:, :, ::-1]
        elif arr.ndim == 3 and arr.shape[2] == 4:
            arr = arr[:, :, [2, 1, 0, 3]]
        label = f"{name} ({path})"
    else:
        arr = photo
        label = name
    img = as_image(arr, label)
    h, w, c = img.shape
    if min(h, w) < MIN_SIDE:
        raise ImageTooSmallError(
            f"{label}: image is {w} x {h} pixels; facers needs at least {MIN_SIDE} pixels on "
            "each side (the eyes must be several pixels wide)"
        )
    if c == 1:
        img = np.repeat(img, 3, axis=2)
    elif c == 2:  # grey + alpha
        img = _composite(np.repeat(img[:, :, :1], 3, axis=2), img[:, :, 1])
    elif c == 4:
        img = _composite(img[:, :, :3], img[:, :, 3])
    return np.asarray(np.ascontiguousarray(img), dtype=np.uint8)


def _composite(rgb: NDArray[np.uint8], alpha: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if alpha.min() == 255:
        return np.ascontiguousarray(rgb)
    a = alpha.astype(np.float32)[:, :, None] / 255.0
    out = rgb.astype(np.float32) * a + 205.0 * (1.0 - a)
    return np.asarray(out.round(), dtype=np.uint8)


# --------------------------------------------------------------------------------------------
# Segmentation


def _work_scale(shape: tuple[int, ...], target: int = 600) -> float:
    return min(1.0, target / max(shape[0], shape[1]))


def fill_holes(mask: NDArray[Any]) -> NDArray[np.uint8]:
    """A 0/1 mask with its holes filled: every pixel the background cannot reach from the
    border (a flood fill; as ``scipy.ndimage.binary_fill_holes``, several times faster)."""
    h, w = mask.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = np.asarray(mask) > 0
    cv2.floodFill(pad, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 2)
    return np.asarray(pad[1:-1, 1:-1] != 2, np.uint8)


def segment_foreground(
    image: NDArray[np.uint8], *, threshold: float | None = None
) -> NDArray[np.bool_]:
    """The subject's silhouette on a plain background: ``(H, W)`` bool, True = foreground.

    The background is modelled per channel as a quadratic surface in (col, row), fitted by
    iteratively trimmed least squares to a strip along the image border (samples that the
    subject or clothing cover are trimmed as outliers). A pixel is foreground when its colour
    differs from the surface by more than ``threshold`` (default: 6 robust standard deviations of
    the border residual, at least 18 grey levels). An opening removes stray hair strands and
    noise, a closing and hole filling make the head solid, and the largest component is kept.

    Raises
    ------
    NoFaceError
        Nothing stands out from the background, or the background is not plain (the border's
        colour varies by more than :data:`MAX_BACKGROUND_NOISE` around a smooth surface).
    """
    img = as_image(image, "image", channels=(3,))
    h, w = img.shape[:2]
    s = _work_scale(img.shape)
    small = cv2.resize(
        img, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA
    )
    sh, sw = small.shape[:2]
    f = cv2.GaussianBlur(small.astype(np.float32), (0, 0), 1.5)
    b = max(3, round(0.02 * max(sh, sw)))
    border = np.zeros((sh, sw), bool)
    border[:b] = border[-b:] = True
    border[:, :b] = border[:, -b:] = True
    rr, cc = np.nonzero(border)
    step = max(1, len(rr) // 4000)  # a few thousand samples fit six coefficients well
    rr, cc = rr[::step], cc[::step]
    u, v = cc / sw - 0.5, rr / sh - 0.5
    basis = np.stack([np.ones_like(u), u, v, u * u, u * v, v * v], axis=1)
    samples = f[rr, cc]
    keep = np.ones(len(rr), bool)
    coef = np.zeros((6, 3))
    for _ in range(4):
        coef, *_ = np.linalg.lstsq(basis[keep], samples[keep], rcond=None)
        res = np.linalg.norm(samples - basis @ coef, axis=1)
        cut = max(3.0 * np.median(res[keep]) * 1.4826, 4.0)
        keep = res < cut
    if keep.mean() < MIN_PLAIN_BORDER:
        raise NoFaceError(
            f"image: the background does not look plain: only {100 * keep.mean():.0f} % of the "
            f"border fits one smooth colour (at least {100 * MIN_PLAIN_BORDER:.0f} % needed); "
            "facers needs photos against a plain backdrop"
        )
    # The noise level from the upper part only: clothing at the bottom bends the fit there.
    upper = keep & (rr < 0.6 * sh)
    noise = float(np.median(res[upper]) * 1.4826) if upper.any() else float(np.median(res[keep]))
    if noise > MAX_BACKGROUND_NOISE:
        raise NoFaceError(
            f"image: the background does not look plain: its colour varies by ±{noise:.0f} grey "
            f"levels along the border (at most ±{MAX_BACKGROUND_NOISE:g}); facers needs photos "
            "against a plain backdrop"
        )
    # The surface, channel by channel: a column part, a row part and the u·v term (float32).
    uu = (np.arange(sw) / sw - 0.5).astype(np.float32)
    vv = (np.arange(sh) / sh - 0.5).astype(np.float32)
    sq = np.zeros((sh, sw), np.float32)
    for ch in range(3):
        c = coef[:, ch].astype(np.float32)
        surface = (c[0] + c[2] * vv + c[5] * vv * vv)[:, None] + (c[1] * uu + c[3] * uu * uu)
        surface += (c[4] * vv)[:, None] * uu
        sq += (f[..., ch] - surface) ** 2
    thr = threshold if threshold is not None else max(6.0 * noise, 18.0)
    k = max(3, round(0.008 * max(sh, sw))) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    fg = cv2.morphologyEx((sq > thr * thr).astype(np.uint8), cv2.MORPH_OPEN, kernel)
    fg = cv2.morphologyEx(
        fg, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3 * k, 3 * k))
    )
    n, lab, stats, _ = cv2.connectedComponentsWithStats(fill_holes(fg), connectivity=4)
    if n <= 1:
        raise NoFaceError("image: no foreground found: the image looks blank (a plain background)")
    sizes = stats[1:, cv2.CC_STAT_AREA]
    big = int(np.argmax(sizes)) + 1
    if sizes[big - 1] < 0.02 * sh * sw:
        raise NoFaceError("image: no subject found: nothing large stands out from the background")
    mask = cv2.resize((lab == big).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    return np.asarray(mask > 0.5)


# --------------------------------------------------------------------------------------------
# Keypoints


@dataclass
class Keypoints:
    """The keypoints of one view in the original photo's pixels.

    Attributes
    ----------
    view : str
        ``"front"``, ``"left"`` or ``"right"``.
    points : dict of str to (float, float)
        ``name -> (col, row)``; names from :data:`FRONT_POINTS` or :data:`SIDE_POINTS`.
    source : dict of str to str
        ``name -> "user" | "detected" | "silhouette" | "anthropometric" | "estimated" |
        "profiles"``: how each point was obtained (``"estimated"`` = from facial proportions
        after detection failed; ``"profiles"``: the front's head top from the side photos).
    """

    view: str
    points: dict[str, tuple[float, float]]
    source: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, name: str) -> tuple[float, float]:
        return self.points[name]

    def array(self, names: tuple[str, ...] | None = None) -> NDArray[np.float64]:
        """The points as an ``(n, 2)`` float64 array of (col, row), in ``names`` order."""
        keys = names if names is not None else tuple(self.points)
        return np.array([self.points[k] for k in keys], dtype=np.float64).reshape(-1, 2)

    def to_dict(self) -> dict[str, list[float]]:
        """``{name: [col, row]}``, the JSON override format of one view."""
        return {k: [float(v[0]), float(v[1])] for k, v in self.points.items()}


def _names(view: str) -> tuple[str, ...]:
    return FRONT_POINTS if view == "front" else SIDE_POINTS


def _check_point(value: Any, where: str, shape: tuple[int, int]) -> tuple[float, float]:
    try:
        col, row = (float(value[0]), float(value[1]))
        ok = len(value) == 2
    except (TypeError, ValueError, IndexError, KeyError):
        ok = False
    if not ok or not (np.isfinite(col) and np.isfinite(row)):
        raise KeypointsError(f"{where}: expected [col, row], two finite numbers, got {value!r}")
    h, w = shape
    if not (0.0 <= col <= w - 1 and 0.0 <= row <= h - 1):
        raise KeypointsError(
            f"{where}: point ({col:g}, {row:g}) lies outside the {w} x {h} image "
            f"(col in [0, {w - 1}], row in [0, {h - 1}])"
        )
    return col, row


def load_keypoints(
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None, name: str = "keypoints"
) -> dict[str, dict[str, Any]]:
    """Read user keypoints (a JSON file or a dict, format in the module docstring) and check the
    views and names; coordinates are checked against each image in :func:`detect_keypoints`.

    Raises
    ------
    UnreadableImageError
        The file is missing or unreadable.
    KeypointsError
        Not valid JSON, not an object of objects, an unknown view or point name.
    """
    if keypoints is None:
        return {}
    label = name
    if isinstance(keypoints, (str, os.PathLike)):
        path = Path(keypoints)
        label = f"{name} ({path})"
        if not path.is_file():
            raise UnreadableImageError(f"{label}: no such file")
        try:
            data: Any = json.loads(path.read_text(encoding="utf-8"))
        except OSError as exc:
            raise UnreadableImageError(f"{label}: cannot be read ({exc})") from None
        except (UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise KeypointsError(f"{label}: not valid JSON ({exc})") from None
    else:
        data = keypoints
    if not isinstance(data, Mapping):
        raise KeypointsError(f"{label}: expected an object {{view: {{name: [col, row]}}}}")
    out: dict[str, dict[str, Any]] = {}
    for view, pts in data.items():
        if view not in VIEWS:
            raise KeypointsError(
                f"{label}: unknown view {view!r}; expected one of {', '.join(VIEWS)}"
            )
        if not isinstance(pts, Mapping):
            raise KeypointsError(f"{label}: {view}: expected an object {{name: [col, row]}}")
        for key in pts:
            if key not in _names(view):
                raise KeypointsError(
                    f"{label}: {view}: unknown keypoint {key!r}; expected one of "
                    f"{', '.join(_names(view))}"
                )
        out[view] = dict(pts)
    return out


_CASCADES: dict[str, Any] = {}


def _cascade(name: str) -> Any:
    if name not in _CASCADES:
        data = getattr(cv2, "data", None)
        path = Path(data.haarcascades if data is not None else "") / name
        clf = cv2.CascadeClassifier(str(path))
        if clf.empty():
            raise FacersIOError(
                f"OpenCV's Haar cascade {name} is missing ({path}); install "
                "opencv-contrib-python-headless >= 5.1 (5.0.0.93 ships no cascades)"
            )
        _CASCADES[name] = clf
    return _CASCADES[name]


def _gray(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.float32)


def _f32(a: Any) -> NDArray[np.float32]:
    return np.asarray(a, dtype=np.float32)


def _detect_face(gray: NDArray[np.float32]) -> tuple[float, float, float, float] | None:
    """The largest frontal face (x, y, w, h) in full-resolution pixels, or None."""
    s = _work_scale(gray.shape, 480)
    g = cv2.equalizeHist(
        cv2.resize(gray, None, fx=s, fy=s, interpolation=cv2.INTER_AREA).astype(np.uint8)
    )
    best = None
    for name in ("haarcascade_frontalface_default.xml", "haarcascade_frontalface_alt2.xml"):
        faces = _cascade(name).detectMultiScale(g, 1.08, 5, minSize=(max(24, g.shape[1] // 8),) * 2)
        if len(faces):
            best = max(faces, key=lambda f: f[2] * f[3])
            break
    if best is None:
        return None
    x, y, w, h = (float(v) / s for v in best)
    return x, y, w, h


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
    eyes = _cascade("haarcascade_eye.xml").detectMultiScale(
        g, 1.05, 4, minSize=(max(8, g.shape[1] // 10),) * 2, maxSize=(g.shape[1] // 3,) * 2
    )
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


def _smooth1(x: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    return np.asarray(ndimage.gaussian_filter1d(x, max(0.5, sigma), mode="nearest"))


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


class _Points:
    """Collects points, letting the user's replace the automatic ones as they are made."""

    def __init__(self, view: str, user: Mapping[str, tuple[float, float]]) -> None:
        self.view = view
        self.user = dict(user)
        self.points: dict[str, tuple[float, float]] = {}
        self.source: dict[str, str] = {}

    def set(
        self, name: str, value: tuple[float, float], source: str = "detected"
    ) -> tuple[float, float]:
        if name in self.user:
            value, source = self.user[name], "user"
        self.points[name] = (float(value[0]), float(value[1]))
        self.source[name] = source
        return self.points[name]

    def keypoints(self) -> Keypoints:
        return Keypoints(self.view, dict(self.points), dict(self.source))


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
    if float(np.linalg.norm(ref_chroma)) < 0.05:  # a grey photo: no colour to tell skin by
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
    weight = np.array([SKIN_LIGHTNESS_WEIGHT, 1.0, 1.0], np.float32)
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


def _detect_front(
    image: NDArray[np.uint8], user: Mapping[str, tuple[float, float]], *, level: bool = True
) -> Keypoints:
    gray = _gray(image)
    lab = _f32(cv2.cvtColor(image.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab))
    h, w = gray.shape
    P = _Points("front", user)
    eye_names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
    face = _detect_face(gray)
    if face is None and not all(n in user for n in eye_names):
        raise NoFaceError(
            "no face found (OpenCV's frontal-face cascade): is this a frontal photo of a face? "
            "Give the eye corners in the keypoints JSON to skip face detection"
        )
    if face is not None:
        fx, fy, fw, fh = face
        boxes = _detect_eyes(gray, face)
        pupils: list[tuple[float, float]] = []
        for side, box in enumerate(boxes):
            if box is None:  # the eye's usual place in a Haar face box
                cx, cy, r = fx + (0.31 if side == 0 else 0.69) * fw, fy + 0.40 * fh, 0.12 * fw
            else:
                cx, cy, r = box[0] + box[2] / 2, box[1] + box[3] / 2, box[2] / 2
            pupils.append(_pupil(gray, cx, cy, r))
        iod = float(np.hypot(pupils[1][0] - pupils[0][0], pupils[1][1] - pupils[0][1]))
        if iod < 0.2 * fw:
            iod = 0.4 * fw
        roll = float(
            np.degrees(np.arctan2(pupils[1][1] - pupils[0][1], pupils[1][0] - pupils[0][0]))
        )
        if level and ROLL_LEVEL_DEG < abs(roll) < 30.0 and all(b is not None for b in boxes):
            return _detect_front_levelled(image, user, pupils, roll)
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
        float(r0 + int(np.argmin(_smooth1(prof, 0.02 * iod)))) if len(prof) else eye_row + 0.6 * iod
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

    # Chin: the strongest light-to-dark step (lit chin above, shadowed neck below) on the midline,
    # weighted by a Gaussian prior around mouth + CHIN_BELOW_MOUTH IOD so that the edges inside a
    # beard or a double chin do not win over the jaw line.
    prior = mouth_row + CHIN_BELOW_MOUTH * iod
    prof, r0 = _band_profile(
        sm, mid - 0.12 * iod, mid + 0.12 * iod, prior - 0.3 * iod, prior + 0.35 * iod, 1
    )
    if len(prof) > 4:
        k = max(1, int(0.03 * iod))
        p = _smooth1(prof, 0.01 * iod)
        step = np.zeros(len(p))
        step[k:-k] = np.maximum(p[: -2 * k] - p[2 * k :], 0.0)
        rows = r0 + np.arange(len(p))
        weight = np.exp(-0.5 * ((rows - prior) / (0.12 * iod)) ** 2)
        chin_row = float(rows[int(np.argmax(step * weight))]) if step.max() > 0 else prior
    else:
        chin_row = prior
    P.set("chin", (mid, chin_row))
    chin_row = P.points["chin"][1]

    mask = segment_foreground(image)
    top, src = _skull_top(mask, mid, 0.3 * iod, eye_row, chin_row)
    P.set("head_top", top, src)

    # Cheeks: at the row between nose and mouth (below the ears' top half), the end of the
    # silhouette's run through the midline if it lies 0.62-1.05 IOD from it; otherwise (hair or
    # ears widen the run) the strongest vertical edge 0.7-1.3 IOD from the midline on the grey
    # profile of a few rows (the cheek against hair, ear shadow or background).
    row = round(0.5 * (nose_row + mouth_row))
    row = min(max(row, 0), h - 1)
    run = mask[row]
    c = min(max(round(mid), 0), w - 1)
    ends = []
    for sign in (-1, 1):
        i = c
        while 0 <= i + sign < w and run[i + sign]:
            i += sign
        ends.append(i)
    band = sm[max(0, row - int(0.05 * iod)) : row + int(0.05 * iod) + 1].mean(axis=0)
    grad = np.abs(np.gradient(_smooth1(band.astype(np.float64), 0.01 * iod)))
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
    (lft, src_l), (rgt, src_r) = cheeks
    P.set("right_cheek", (float(lft), float(row)), src_l)
    P.set("left_cheek", (float(rgt), float(row)), src_r)
    return P.keypoints()


def detect_keypoints(
    image: NDArray[np.uint8] | str | os.PathLike[str],
    view: str,
    user: Mapping[str, Any] | None = None,
) -> Keypoints:
    """Keypoints of one view, ``(col, row)`` in the photo's pixels (method in the module docstring).

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB array or path
    view : {"front", "left", "right"}
    user : dict of name -> [col, row], optional
        Points that replace the automatic ones (checked: known names, inside the image).

    Raises
    ------
    NoFaceError
        No face (front) or head silhouette (side) was found and the user did not give every point.
    KeypointsError
        A user point has an unknown name or lies outside the image.
    """
    if view not in VIEWS:
        raise InputError(f"view: expected one of {', '.join(VIEWS)}, got {view!r}")
    img = load_photo(image, view)
    names = _names(view)
    checked: dict[str, tuple[float, float]] = {}
    for key, value in (user or {}).items():
        if key not in names:
            raise KeypointsError(
                f"keypoints: {view}: unknown keypoint {key!r}; expected one of {', '.join(names)}"
            )
        checked[key] = _check_point(value, f"keypoints: {view}: {key}", img.shape[:2])
    if all(n in checked for n in names):
        return Keypoints(view, {n: checked[n] for n in names}, dict.fromkeys(names, "user"))
    try:
        if view == "front":
            return _detect_front(img, checked)
        return _detect_side(img, view, checked)
    except NoFaceError as exc:
        missing = [n for n in names if n not in checked]
        raise NoFaceError(
            f"{view}: {exc}; points not given by the user: {', '.join(missing)}"
        ) from None


def _detect_front_levelled(
    image: NDArray[np.uint8],
    user: Mapping[str, tuple[float, float]],
    pupils: list[tuple[float, float]],
    roll: float,
) -> Keypoints:
    """Front keypoints of a tilted head: rotate the photo about the pupils' midpoint so that the
    eyes are level (the row and column profiles assume an upright face), detect, rotate back."""
    h, w = image.shape[:2]
    centre = (0.5 * (pupils[0][0] + pupils[1][0]), 0.5 * (pupils[0][1] + pupils[1][1]))
    fwd = np.asarray(cv2.getRotationMatrix2D(centre, roll, 1.0), dtype=np.float64)
    back = np.asarray(cv2.invertAffineTransform(fwd), dtype=np.float64)
    rot = np.asarray(
        cv2.warpAffine(image, fwd, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE),
        dtype=np.uint8,
    )

    def move(m: NDArray[np.float64], p: tuple[float, float]) -> tuple[float, float]:
        q = m @ np.array([p[0], p[1], 1.0])
        return float(q[0]), float(q[1])

    kp = _detect_front(rot, {k: move(fwd, v) for k, v in user.items()}, level=False)
    points = {k: (user[k] if k in user else move(back, v)) for k, v in kp.points.items()}
    # the silhouette points are clipped back into the image after the rotation
    points = {
        k: (min(max(c, 0.0), w - 1.0), min(max(r, 0.0), h - 1.0)) for k, (c, r) in points.items()
    }
    return Keypoints("front", points, dict(kp.source))


def _boundaries(mask: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per row, the leftmost and rightmost foreground column (NaN where the row is empty)."""
    w = mask.shape[1]
    any_ = mask.any(axis=1)
    left = np.where(any_, mask.argmax(axis=1), np.nan).astype(np.float64)
    right = np.where(any_, w - 1 - mask[:, ::-1].argmax(axis=1), np.nan).astype(np.float64)
    return left, right


#: Rows whose silhouette width is within this fraction of the head's width of the neck's
#: narrowest count as neck; the topmost of them is the neck row.
NECK_WIDTH_TOLERANCE = 0.02


def _head_rows(mask: NDArray[np.bool_]) -> tuple[int, int]:
    """(top, neck): the silhouette's first row and the top of its narrowest part below the
    head (:data:`NECK_WIDTH_TOLERANCE`)."""
    left, right = _boundaries(mask)
    rows = np.flatnonzero(np.isfinite(left))
    if len(rows) == 0:
        raise NoFaceError("no head silhouette found")
    top, bottom = int(rows[0]), int(rows[-1])
    width = _smooth1(np.nan_to_num(right - left + 1.0, nan=0.0), 3.0)
    span = bottom - top
    head_w = float(np.max(width[top : top + max(1, int(0.5 * span))]))
    lo = top + int(0.35 * span)
    cand = np.arange(lo, bottom + 1 - int(0.03 * span))  # not the cut-off edge at the bottom
    if len(cand) == 0 or head_w < 20:
        raise NoFaceError("no head silhouette found")
    # The neck's first row within NECK_WIDTH_TOLERANCE of its narrowest: a neck of nearly
    # constant width (a clean cut, a straight throat) has its minimum anywhere along it.
    narrow = float(np.min(width[cand]))
    neck = int(cand[np.argmax(width[cand] <= narrow + NECK_WIDTH_TOLERANCE * head_w)])
    return top, neck


def facing(mask: NDArray[np.bool_]) -> str:
    """Which way the nose points in a profile silhouette: ``"left"`` or ``"right"`` (image sides).

    The face side of a profile is bumpy (nose, lips, chin) and the back of the head smooth: over
    the middle of the head, the side whose contour has the sharper protrusion is the face.
    """
    score = _protrusions(mask)
    return "left" if score[0] >= score[1] else "right"


def _protrusions(mask: NDArray[np.bool_]) -> tuple[float, float]:
    top, neck = _head_rows(mask)
    left, right = _boundaries(mask)
    r0, r1 = top + int(0.3 * (neck - top)), top + int(0.9 * (neck - top))
    k = max(2, int(0.06 * (neck - top)))
    out = []
    for e in (-left, right):
        e = np.nan_to_num(e, nan=-1e9)
        rows = np.arange(max(r0, k), min(r1, len(e) - k))
        if len(rows) == 0:
            out.append(0.0)
            continue
        prot = e[rows] - 0.5 * (e[rows - k] + e[rows + k])
        out.append(float(np.max(prot)) / max(1.0, neck - top))
    return out[0], out[1]


#: Where the profiles' eye corners disagree (their heights above the nose tip, in units of
#: nose tip to chin, differ by more than the first number), the higher one is looked for again
#: about the other's height (:func:`_redetect_eye`): a brow can be the strongest dark feature
#: where the eye should be. The new one is kept if it agrees with the other profile's within the
#: second number.
EYE_SIDE_DISAGREEMENT = (0.12, 0.06)

#: The profile eye's search band: this far above the nose tip, in units of nose tip to chin.
EYE_SIDE_BAND = (0.3, 0.75)

#: A profile pixel is sclera-like when its red-minus-blue is below this fraction of the skin's
#: around the eye, and its brightness at least the second number times the skin's.
SCLERA = (0.5, 0.9)
#: How far (in units of nose tip to chin) the profile eye corner may move back through sclera.
SCLERA_REACH = 0.3
#: A white run at least this long (units of nose tip to chin) behind a dark feature makes it
#: the eye; up to EYE_SIDE_CANDIDATES dark features (at least half the strongest's black-hat,
#: in different rows) are tried, strongest first, and the strongest is kept if none has one.
SCLERA_MIN_RUN = 0.04
EYE_SIDE_CANDIDATES = 3


def _sclera_end(
    image: NDArray[np.uint8], corner: tuple[float, float], sign: float, d: float
) -> tuple[float, float]:
    """Follow the eye's white from the end of its dark feature back to the outer corner.

    In profile the iris is the darkest part of the eye; where lashes do not run to the corner
    (a lower-lid-less view, light lashes, or a rendered head), the white behind the iris is
    still eye. The sclera-like pixels (:data:`SCLERA`, against the median skin just behind the
    eye) connected to the dark feature's end, within :data:`SCLERA_REACH` × ``d`` behind it
    (away from the nose, ``-sign`` along columns), are the white; its most posterior column
    is the corner, at the middle of the white's rows there. Returns ``corner`` itself when no
    white touches it.
    """
    h, w = image.shape[:2]
    c, r = corner
    half = max(2, round(0.01 * d))
    gap = max(2, round(0.01 * d))
    steps = int(SCLERA_REACH * d)
    # Everything below happens behind the corner (away from the nose), within SCLERA_REACH:
    # work on that crop (the colour arithmetic on a whole photo cost 40 ms at 1350²).
    reach = steps + 1
    rows = slice(max(0, int(r) - reach - half), min(h, int(r) + reach + half + 2))
    cols = sorted((round(c), round(c - sign * max(0.35 * d, reach))))
    col0, col1 = max(0, cols[0] - 1), min(w, cols[1] + 2)
    f = image[rows, col0:col1].astype(np.float32)
    if f.size == 0:
        return corner
    gray = f.mean(axis=2)
    chroma = f[:, :, 0] - f[:, :, 2]
    row0 = rows.start
    # the skin behind the eye: 0.05-0.35 d behind the corner, 0.15 d either side of its row
    r0, r1 = max(0, int(r - 0.15 * d) - row0), max(0, int(r + 0.15 * d) + 1 - row0)
    ca, cb = int(c - sign * 0.05 * d) - col0, int(c - sign * 0.35 * d) - col0
    c0, c1 = max(0, min(ca, cb)), max(ca, cb) + 1
    skin_gray, skin_chroma = gray[r0:r1, c0:c1], chroma[r0:r1, c0:c1]
    if skin_gray.shape[0] < 3 or skin_gray.shape[1] < 3:
        return corner
    skin_g = float(np.median(skin_gray))
    skin_c = float(np.median(skin_chroma))
    if skin_c < 10.0:  # a grey or blue-cast photo: no colour contrast to go on
        return corner
    white = (chroma < SCLERA[0] * skin_c) & (gray > SCLERA[1] * skin_g)
    # The white connected to the dark feature's end (within a few pixels of it): its most
    # posterior column is the corner, at the middle of that column's white rows.
    n, labels = cv2.connectedComponents(white.astype(np.uint8), connectivity=8)
    if n <= 1:
        return corner
    cx, cy = round(c) - col0, round(r) - row0
    near = labels[max(0, cy - gap - half) : cy + gap + half + 1, max(0, cx - gap) : cx + gap + 1]
    ids = np.unique(near[near > 0])
    if len(ids) == 0:
        return corner
    ys, xs = np.nonzero(np.isin(labels, ids))
    depth = -sign * (xs - cx)  # how far behind the corner, away from the nose
    keep = (depth >= 0) & (depth <= steps)
    if not keep.any():
        return corner
    ys, xs, depth = ys[keep], xs[keep], depth[keep]
    end = depth.max()
    rows_at_end = ys[depth >= end - 1]
    return (float(xs[depth == end][0] + col0), float(np.median(rows_at_end) + row0))


def _detect_side(
    image: NDArray[np.uint8],
    view: str,
    user: Mapping[str, tuple[float, float]],
    eye_band: tuple[float, float] = EYE_SIDE_BAND,
) -> Keypoints:
    mask = segment_foreground(image)
    gray = _gray(image)
    h, w = mask.shape
    P = _Points(view, user)
    top, neck = _head_rows(mask)
    nose_dir = facing(mask)
    left, right = _boundaries(mask)
    sign = -1.0 if nose_dir == "left" else 1.0  # the nose's direction along columns
    front_e = np.nan_to_num(sign * (left if nose_dir == "left" else right), nan=-1e9)
    back_e = np.nan_to_num(-sign * (right if nose_dir == "left" else left), nan=-1e9)
    span = neck - top
    # Nose tip: the most protruding face-side point in the middle of the head.
    rows = np.arange(top + int(0.3 * span), top + int(0.9 * span))
    nr = int(rows[np.argmax(front_e[rows])])
    P.set("nose_tip", (sign * front_e[nr], float(nr)), "silhouette")
    nose_c, nose_row = P.points["nose_tip"]
    nr = round(nose_row)
    # Chin (menton): walking up the face-side contour from the neck, the throat is steep, the
    # underside of the jaw flat (the contour recedes more than a pixel per row), and the menton is
    # where it turns steep again onto the front of the chin.
    fe = _smooth1(front_e, max(1.0, 0.01 * span))
    chin_row, src = float(nr + 0.7 * (neck - nr)), "estimated"
    flat, receded = False, 0.0
    for r in range(min(neck, h - 2), nr + int(0.3 * (neck - nr)), -1):
        slope = fe[r] - fe[r + 1]
        if slope > 1.0:
            flat = True
            receded += slope
        elif flat and slope < 0.7:
            # a real jaw underside recedes by a few percent of the head; less is a ripple
            if receded >= 0.03 * span:
                chin_row, src = float(r), "silhouette"
                break
            flat, receded = False, 0.0
    cr = round(chin_row)
    P.set("chin", (sign * front_e[cr] if front_e[cr] > -1e8 else nose_c, chin_row), src)
    chin_row = P.points["chin"][1]
    d = max(10.0, chin_row - nose_row)  # pronasale to menton, about 0.55 of eye-to-chin
    # Eye corner: the eye sits 0.3-0.75 d above the nose tip and 0.35-0.9 d behind it
    # (d = nose tip to menton, rows). Its lashes and iris are the strongest small dark feature
    # there (a morphological black-hat); the corner is the posterior end of that feature, or of
    # the white behind it (_sclera_end).
    r0, r1 = int(max(0, nose_row - eye_band[1] * d)), int(max(1, nose_row - eye_band[0] * d))
    ca, cb = nose_c - sign * 0.35 * d, nose_c - sign * 0.9 * d
    c0, c1 = int(max(0, min(ca, cb))), int(min(w, max(ca, cb)))
    est = (nose_c - sign * 0.6 * d, nose_row - 0.5 * d)
    if r1 > r0 + 2 and c1 > c0 + 2:
        k = max(3, int(0.2 * d)) | 1
        ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
        roi = gray[r0:r1, c0:c1]
        bh = cv2.GaussianBlur(
            cv2.morphologyEx(roi, cv2.MORPH_BLACKHAT, ker), (0, 0), max(1.0, 0.02 * d)
        )
        # Only inside the head: the background in the silhouette's hollows is "dark" to a black-hat.
        pad = k
        sub = mask[max(0, r0 - pad) : r1 + pad, max(0, c0 - pad) : c1 + pad].astype(np.uint8)
        er = cv2.erode(sub, ker)
        oy, ox = r0 - max(0, r0 - pad), c0 - max(0, c0 - pad)
        inside = er[oy : oy + (r1 - r0), ox : ox + (c1 - c0)] > 0
        bh = np.where(inside, bh, 0.0)
        first: tuple[float, float] | None = None
        chosen: tuple[float, float] | None = None
        strongest = float(bh.max())
        for _ in range(EYE_SIDE_CANDIDATES):
            iy, ix = np.unravel_index(int(np.argmax(bh)), bh.shape)
            peak = float(bh[iy, ix])
            if first is not None and peak < 0.5 * strongest:
                break
            strong = bh[iy] >= 0.5 * peak
            c = int(ix)
            step = -int(sign)
            while 0 <= c + step < len(strong) and strong[c + step]:
                c += step
            dark_end = (float(c0 + c), float(r0 + iy))
            corner = _sclera_end(image, dark_end, sign, d)
            first = corner if first is None else first
            if abs(corner[0] - dark_end[0]) >= SCLERA_MIN_RUN * d:
                chosen = corner  # the eye's white follows this dark feature: it is the eye
                break
            bh[max(0, iy - k) : iy + k + 1, :] = 0.0  # the next candidate: other rows
        P.set("eye_corner", chosen or first or est, "detected")
    else:
        P.set("eye_corner", est, "estimated")
    eye_row = P.points["eye_corner"][1]
    # Head top: the silhouette top, unless it is beyond the skull's bound (hair is not skull).
    cols = np.flatnonzero(mask[top])
    bound = eye_row - SKULL_TOP_RATIO_SIDE * (chin_row - eye_row)
    if top < bound:
        # The vertex sits roughly above the ear, about half a head height behind the nose tip.
        typical = max(0.0, eye_row - SKULL_TOP_TYPICAL * (chin_row - eye_row))
        top_pt, tsrc = (nose_c - sign * 0.5 * (chin_row - typical), typical), "anthropometric"
    else:
        top_pt, tsrc = (float(cols.mean()), float(top)), "silhouette"
    P.set("head_top", top_pt, tsrc)
    top_row = P.points["head_top"][1]
    # Back of head: the most posterior silhouette point between the skull top and the nose row,
    # at most SKULL_DEPTH_RATIO head heights behind the nose tip.
    rows = np.arange(int(top_row), nr)
    max_depth = SKULL_DEPTH_RATIO * (chin_row - top_row)
    if len(rows):
        br = int(rows[np.argmax(back_e[rows])])
        depth = abs(nose_c - (-sign * back_e[br]))
        if depth <= max_depth:
            P.set("back_of_head", (-sign * back_e[br], float(br)), "silhouette")
        else:
            row = top_row + 0.4 * (chin_row - top_row)
            depth = SKULL_DEPTH_TYPICAL * (chin_row - top_row)
            P.set("back_of_head", (nose_c - sign * depth, row), "anthropometric")
    else:
        depth = SKULL_DEPTH_TYPICAL * (chin_row - top_row)
        P.set("back_of_head", (nose_c - sign * depth, nose_row), "estimated")
    kp = P.keypoints()
    return kp


# --------------------------------------------------------------------------------------------
# Normalization




@dataclass
class Normalized:
    """The result of :func:`normalize`.

    Attributes
    ----------
    photos : dict of view -> (H, W, 3) uint8
        The normalized photos, all of the same size.
    transforms : dict of view -> Similarity
        Original to normalized pixels, per view.
    keypoints : dict of view -> Keypoints
        In the **original** photos' pixels (map them with ``transforms``).
    normalized_keypoints : dict of view -> Keypoints
        The same in normalized pixels.
    l_x, l_y : float
        Cheek-to-cheek width and top-of-head-to-chin height in the normalized front photo.
    l_z : float
        Nose tip to back of head in the normalized side photos (the mean of both).
    l_z_views : dict of view -> float
        l_z of each side photo.
    report : list of str
        What the user should know: orientation problems, points bounded by proportions (hair).
    """

    photos: dict[str, NDArray[np.uint8]]
    transforms: dict[str, Similarity]
    keypoints: dict[str, Keypoints]
    normalized_keypoints: dict[str, Keypoints]
    l_x: float
    l_y: float
    l_z: float
    l_z_views: dict[str, float]
    report: list[str]


def _eye_row(kp: Keypoints) -> float:
    if kp.view == "front":
        names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
        return float(np.mean([kp[n][1] for n in names]))
    return kp["eye_corner"][1]


def _nose_direction(kp: Keypoints) -> str:
    return "left" if kp["nose_tip"][0] < kp["back_of_head"][0] else "right"


def _eye_height(kp: Keypoints) -> float:
    """A profile's eye corner above its nose tip, in units of nose tip to chin (rows)."""
    nose, chin = kp["nose_tip"][1], kp["chin"][1]
    return (nose - kp["eye_corner"][1]) / max(chin - nose, 1.0)


def _disagreeing_eye(kps: Mapping[str, Keypoints]) -> list[str]:
    """The profile whose detected eye corner sits higher than the other's by more than
    :data:`EYE_SIDE_DISAGREEMENT`'s first number (none if they agree or one was given)."""
    sides = ("left", "right")
    if any(kps[v].source.get("eye_corner") != "detected" for v in sides):
        return []
    h = {v: _eye_height(kps[v]) for v in sides}
    if abs(h["left"] - h["right"]) <= EYE_SIDE_DISAGREEMENT[0]:
        return []
    return [max(sides, key=lambda v: h[v])]


def _redetect_eye(image: NDArray[np.uint8], kps: Mapping[str, Keypoints], view: str) -> Keypoints:
    """The profile ``view`` with its eye corner looked for again in a band about the other
    profile's height (from 0.12 below it to half the tolerance above: the black-hat of a brow
    above the band reaches into its top rows); kept if it then agrees with the other profile's
    (:data:`EYE_SIDE_DISAGREEMENT`)."""
    other = kps["right" if view == "left" else "left"]
    h = _eye_height(other)
    band = (max(EYE_SIDE_BAND[0], h - 0.12), h + 0.5 * EYE_SIDE_DISAGREEMENT[1])
    if band[1] <= band[0] + 0.02:
        return kps[view]
    kp = kps[view]
    given = {k: p for k, p in kp.points.items() if kp.source.get(k) == "user"}  # checked already
    again = _detect_side(image, view, given, eye_band=band)
    if abs(_eye_height(again) - _eye_height(other)) <= EYE_SIDE_DISAGREEMENT[1]:
        return again
    return kps[view]


def _front_top_from_profiles(kps: Mapping[str, Keypoints]) -> Keypoints:
    """The front keypoints with a bounded (``"anthropometric"``) head top replaced by the
    profiles' when both of those are silhouette points and agree (module docstring)."""
    front = kps["front"]
    sides = [kps["left"], kps["right"]]
    if front.source.get("head_top") != "anthropometric" or any(
        k.source.get("head_top") != "silhouette" for k in sides
    ):
        return front
    # top-to-eye height of each profile in units of its eye-to-chin height
    ratios = []
    for k in sides:
        eye = k["eye_corner"][1]
        below = k["chin"][1] - eye
        if below <= 0:
            return front
        ratios.append((eye - k["head_top"][1]) / below)
    if abs(ratios[0] - ratios[1]) > PROFILE_TOP_AGREEMENT * max(float(np.mean(ratios)), 1e-6):
        return front
    eye = _eye_row(front)
    row = eye - float(np.mean(ratios)) * (front["chin"][1] - eye)
    points = dict(front.points)
    points["head_top"] = (front["head_top"][0], row)
    return Keypoints("front", points, {**front.source, "head_top": "profiles"})


def normalize(
    front: str | os.PathLike[str] | NDArray[Any],
    left: str | os.PathLike[str] | NDArray[Any],
    right: str | os.PathLike[str] | NDArray[Any],
    *,
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    head_height: float | None = None,
    fix_orientation: bool = False,
) -> Normalized:
    """Normalize three photos of a head (SPEC §1.1).

    Each photo is scaled so the head (top to chin) is ``head_height`` pixels tall (default: its
    height in the front photo, which is then only copied) and shifted so its eye corners lie on
    the front's eye row; side photos are centred horizontally. All three come out at the front
    photo's normalized size.

    Parameters
    ----------
    front, left, right : path or (H, W, 3) uint8 RGB array
        ``left`` shows the subject's left cheek (nose pointing to the image's left), ``right``
        the right cheek (SPEC §0).
    keypoints : JSON path or dict, optional
        User keypoints per view, replacing automatic ones (format in the module docstring).
    head_height : float, optional
        The normalized head height in pixels.
    fix_orientation : bool
        If a side photo's nose points the wrong way, mirror it (one photo wrong) or swap the two
        (both wrong) instead of only warning. User keypoints of a mirrored photo must be given
        for the photo as passed; they are mirrored with it.

    Warns
    -----
    OrientationWarning
        A side photo looks mirrored, or left and right look swapped (also in ``report``).
    """
    user = load_keypoints(keypoints)
    imgs = {
        "front": load_photo(front, "front"),
        "left": load_photo(left, "left"),
        "right": load_photo(right, "right"),
    }
    report: list[str] = []
    kps = {v: detect_keypoints(imgs[v], v, user.get(v)) for v in VIEWS}
    want = {"left": "left", "right": "right"}
    wrong = [v for v in ("left", "right") if _nose_direction(kps[v]) != want[v]]
    if len(wrong) == 2:
        msg = (
            "left and right photos look swapped: the nose points to the image's "
            f"{_nose_direction(kps['left'])} in the left photo and to the "
            f"{_nose_direction(kps['right'])} in the right one (the left photo must show the "
            "subject's left cheek, nose pointing left)"
        )
        if fix_orientation:
            imgs["left"], imgs["right"] = imgs["right"], imgs["left"]
            ul, ur = user.get("right"), user.get("left")
            kps["left"] = detect_keypoints(imgs["left"], "left", ul)
            kps["right"] = detect_keypoints(imgs["right"], "right", ur)
            msg += "; swapped them"
        report.append(msg)
        warnings.warn(msg, OrientationWarning, stacklevel=2)
    else:
        for v in wrong:
            msg = (
                f"{v} photo looks mirrored: the nose points to the image's "
                f"{_nose_direction(kps[v])}, expected {want[v]}"
            )
            if fix_orientation:
                w = imgs[v].shape[1]
                imgs[v] = np.ascontiguousarray(imgs[v][:, ::-1])
                flipped = {
                    k: [w - 1 - float(p[0]), float(p[1])] for k, p in (user.get(v) or {}).items()
                }
                kps[v] = detect_keypoints(imgs[v], v, flipped)
                msg += "; mirrored it"
            report.append(msg)
            warnings.warn(msg, OrientationWarning, stacklevel=2)
    for v in _disagreeing_eye(kps):
        kps[v] = _redetect_eye(imgs[v], kps, v)
    kps["front"] = _front_top_from_profiles(kps)
    for v in VIEWS:
        for name, src in kps[v].source.items():
            if src in ("anthropometric", "estimated"):
                report.append(
                    f"{v}: {name} from facial proportions ({src}): the silhouette there looked "
                    "like hair or the detection failed; give it in the keypoints JSON to correct it"
                )
            elif src == "profiles":
                report.append(
                    f"{v}: {name} from the profiles: the front silhouette's top looked like hair, "
                    "the profiles' did not; give it in the keypoints JSON to correct it"
                )
    heights = {v: kps[v]["chin"][1] - kps[v]["head_top"][1] for v in VIEWS}
    for v, hv in heights.items():
        if hv < 0.1 * imgs[v].shape[0]:
            raise NoFaceError(
                f"{v}: the head is {hv:.0f} pixels tall (top row {kps[v]['head_top'][1]:.0f}, chin "
                f"row {kps[v]['chin'][1]:.0f}); expected at least a tenth of the photo: check the "
                "keypoints"
            )
    ratio = max(heights.values()) / min(heights.values())
    if ratio > MAX_HEIGHT_RATIO:
        sizes = ", ".join(f"{v} {hv:.0f} px" for v, hv in heights.items())
        raise InputError(
            f"the head's height differs {ratio:.1f}-fold between the photos ({sizes}; at most "
            f"{MAX_HEIGHT_RATIO:g}-fold): are they photos of one session? Check the keypoints"
        )
    target = float(head_height) if head_height is not None else heights["front"]
    s_f = target / heights["front"]
    fh, fw = imgs["front"].shape[:2]
    out_h, out_w = max(1, round(fh * s_f)), max(1, round(fw * s_f))
    eye_target = s_f * _eye_row(kps["front"])
    transforms: dict[str, Similarity] = {"front": Similarity(s_f, 0.0, 0.0)}
    for v in ("left", "right"):
        s = target / heights[v]
        ty = eye_target - s * _eye_row(kps[v])
        tx = 0.5 * (out_w - s * imgs[v].shape[1])
        transforms[v] = Similarity(s, tx, ty)
    photos: dict[str, NDArray[np.uint8]] = {}
    nkps: dict[str, Keypoints] = {}
    for v in VIEWS:
        t = transforms[v]
        if v == "front" and s_f == 1.0:
            photos[v] = imgs[v].copy()
        else:
            photos[v] = np.ascontiguousarray(
                cv2.warpAffine(
                    imgs[v],
                    t.matrix,
                    (out_w, out_h),
                    flags=cv2.INTER_AREA if t.scale < 1 else cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE,
                )
            )
        pts = {
            k: (float(q[0]), float(q[1]))
            for k, q in zip(kps[v].points, t.apply(kps[v].array()), strict=True)
        }
        nkps[v] = Keypoints(v, pts, dict(kps[v].source))
    nf = nkps["front"]
    l_x = abs(nf["left_cheek"][0] - nf["right_cheek"][0])
    l_y = nf["chin"][1] - nf["head_top"][1]
    l_z_views = {
        v: abs(nkps[v]["nose_tip"][0] - nkps[v]["back_of_head"][0]) for v in ("left", "right")
    }
    l_z = float(np.mean(list(l_z_views.values())))
    return Normalized(photos, transforms, kps, nkps, float(l_x), float(l_y), l_z, l_z_views, report)
