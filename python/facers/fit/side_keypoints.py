"""A profile photo's keypoints, found by image processing (the default detector's side views,
:class:`facers.fit.heuristic.HeuristicDetector`).

Everything starts from the profile silhouette (:attr:`facers.fit.photos.Photo.mask`) and the
skin along it. The face is the edge whose band is skin (:func:`profile_facing`: hair, a
ponytail or a bun make the other; the silhouette's shape, :func:`facing`, decides where it is
unambiguous or the photo shows no colour). The nose tip is the face side's most protruding skin
row (a fringe or a quiff may stick out further); the neck the face side's deepest skin row below
it (not a T-shirt's collar; :func:`_face_side_rows`: nothing behind the head plays a part, so a
ponytail hanging to the shoulders does not move it); the chin (menton) is found walking up the
contour from the neck: past the flat underside of the jaw, where the contour turns steep; the
eye corner is the posterior end of the strongest small dark feature (black-hat: lashes and
iris) in the region where proportions put the eye, or of the eye's white behind it
(:func:`_sclera_end`; the eye is the dark feature the white follows, if one does) (when the two
profiles' eyes disagree, :func:`redetect_eye` looks for the higher one again about the other's
height: a brow can be that feature, :data:`EYE_SIDE_DISAGREEMENT`); the back of head is the
most posterior silhouette point between the skull top and the nose (:func:`side_skull`).

**Hair is not skull.** The skull top lies at most :data:`SKULL_TOP_RATIO_SIDE` × (eye-to-chin
distance) above the outer eye corner, and the back of the head at most
:data:`SKULL_DEPTH_RATIO` × (head height) behind the nose tip; beyond a bound the silhouette is
hair, and the typical proportion is used instead (:data:`facers.fit.front_keypoints.
SKULL_TOP_TYPICAL`, :data:`SKULL_DEPTH_TYPICAL`; source ``"anthropometric"``). In a fit the
profiles' head tops then come from the front's (:func:`facers.fit.keypoints.
side_tops_from_front`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .._validate import as_image
from .front_keypoints import SKULL_TOP_TYPICAL
from .keypoints import Keypoints, Point, PointCollector, median1, smooth1
from .photos import NoFaceError, Photo, segment_foreground, silhouette_top, work_scale

__all__ = [
    "EDGE_BAND",
    "EYE_SIDE_BAND",
    "EYE_SIDE_DISAGREEMENT",
    "FACING_MIN_REDNESS",
    "FACING_SHAPE_DECISIVE",
    "FACING_SKIN_MARGIN",
    "GREY_SKIN_LIGHTNESS",
    "LIP_LINE_DRIFT",
    "LIP_LINE_MIN_CONTRAST",
    "LIP_LINE_MIN_DARKNESS",
    "LIP_LINE_REACH",
    "MOUTH_CORNER_DEPTH",
    "MOUTH_CORNER_TYPICAL",
    "NEUTRAL_CHROMA_MAX",
    "NOSE_SKIN_FRACTION",
    "SKIN_HUE_LIMIT",
    "SKIN_REDNESS_CAP",
    "SKIN_ROWS",
    "SKULL_DEPTH_RATIO",
    "SKULL_DEPTH_TYPICAL",
    "SKULL_TOP_RATIO_SIDE",
    "MouthCorner",
    "ProfileFacing",
    "detect_side",
    "disagreeing_eye",
    "face_outline",
    "facing",
    "mouth_corner",
    "photo_facing",
    "profile_facing",
    "redetect_eye",
    "side_skull",
]


#: The same bound in a profile, from its outer eye corner (lower than the front's mean corner
#: row, so the ratio is larger): the silhouette top sits at 0.96–1.11 eye-to-chin distances on
#: synthetic subjects 0–19, 0.91–0.98 on FRLL 037 and 1.16–1.90 where FRLL's hair rises above
#: the skull (005, 025, 001); the bound lies between.
SKULL_TOP_RATIO_SIDE = 1.135


#: Skull depth bound: nose tip to back of head at most this many head heights (vertex–menton).
#: Adult head length (g–op) is about 0.8–0.95 head heights and the nose adds about 0.1; hair
#: beyond this (a bun, a ponytail, curls) is cut off at the bound.
SKULL_DEPTH_RATIO = 1.08


#: The nose-tip-to-back-of-head depth used where the silhouette is beyond the bound (hair), in
#: head heights (1.01–1.02 on the FRLL subjects with short hair or none).
SKULL_DEPTH_TYPICAL = 1.0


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
    width = smooth1(np.nan_to_num(right - left + 1.0, nan=0.0), 3.0)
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
    """Which way the nose points in a profile silhouette, from its shape alone: ``"left"`` or
    ``"right"`` (image sides).

    The face side of a profile is bumpy (nose, lips, chin) and the back of the head smooth: over
    the middle of the head, the side whose contour has the sharper protrusion is the face. Hair
    fools it (a ponytail or a bun protrudes more than a nose: 14 of the 100 frll50 profiles);
    :func:`profile_facing` looks at the skin first and falls back on this only where the photo
    shows no colour to tell skin from hair by.
    """
    score = _protrusions(mask)
    return "left" if score[0] >= score[1] else "right"


#: Skin along a profile's edge (:func:`profile_facing`): the band of the silhouette this far
#: inside its left and right edges, in units of the head's width, is looked at row by row.
EDGE_BAND = (0.02, 0.08)

#: A row of the band is skin-coloured when its CIELAB a* exceeds the backdrop's (a neutral
#: reference, whatever the white balance) and its b* excess is at most this many times the a*
#: one (hue angle at most 68°): the faces of the frll50 profiles lie at 0.6-1.6, blond hair above
#: 3, the ginger ponytail of 019 at 2-2.5 (where the bound halves its weight). Its redness counts
#: up to :data:`SKIN_REDNESS_CAP`; black and brown hair have next to none.
SKIN_HUE_LIMIT = 2.5
SKIN_REDNESS_CAP = 15.0

#: The skin evidence decides which way a profile faces when one edge's mean redness exceeds the
#: other's by at least this fraction of the larger (the face side's exceeds the back's by
#: 24-87 % on the 100 frll50 profiles) and by :data:`FACING_MIN_REDNESS` a* units; otherwise
#: (a grey photo, a bald head lit evenly) the silhouette's shape decides (:func:`facing`).
FACING_SKIN_MARGIN = 0.12
FACING_MIN_REDNESS = 1.0

#: The silhouette's shape decides first when one side's sharpest protrusion is at least this
#: many times the other's: no hair bumps the back of the head, and the nose dwarfs all there is
#: (2.6 at most the wrong way round on the 100 frll50 profiles, a ponytail against a small
#: nose; up to 16 the right way; 7-8 on synthetic and rendered heads, whose uniformly coloured
#: or yellow-skinned heads lit from one side can make the back the redder edge).
FACING_SHAPE_DECISIVE = 4.0


@dataclass(frozen=True)
class ProfileFacing:
    """Which way the nose points in a profile photo, and what that was judged from
    (:func:`profile_facing`).

    Attributes
    ----------
    nose : {"left", "right"}
        The image side the nose points to.
    skin : (float, float)
        Mean redness (CIELAB a* above the backdrop's, hue-limited, :data:`SKIN_HUE_LIMIT`) of
        the band inside the silhouette's left and right edges over the head's rows: the face
        is skin, the back of the head hair (or a paler, shaded scalp).
    protrusion : (float, float)
        The sharpest protrusion of the silhouette's left and right contour, in head heights
        (:func:`facing`'s evidence).
    by : {"skin", "shape", "grain"}
        Which evidence decided: the shape when it is unambiguous, the skin when it is clear
        (:data:`FACING_SKIN_MARGIN`); where no colour tells skin by, the smoother edge when it
        is clearly smoother (:data:`FACING_GRAIN_DECISIVE`), else the shape.
    decisive : bool
        False when nothing was clear: no colour to tell skin by (a grey photo, a bald head
        evenly lit), a silhouette that is not decisive (:data:`FACING_SHAPE_DECISIVE`; curls
        or a bun against a small nose), and a grain that does not agree with it. Then
        :func:`detect_side` takes the photo to face the way the view it is given as says, and
        the orientation test does when the other profile faces as named
        (:func:`facers.fit.orientation.check_orientation`).
    grain : (float, float) or None
        The fine grain of the left and right edge's band (:func:`_edge_grain`), where it was
        looked at (colour did not decide).
    """

    nose: str
    skin: tuple[float, float]
    protrusion: tuple[float, float]
    by: str
    decisive: bool = True
    grain: tuple[float, float] | None = None

    def describe(self) -> str:
        """What was seen, as a phrase: e.g. "the nose points to the image's left (skin along
        the silhouette's left edge, hair along its right)"."""
        other = "right" if self.nose == "left" else "left"
        if self.by == "skin":
            why = f"skin along the silhouette's {self.nose} edge, hair along its {other}"
        elif self.by == "grain":
            why = (
                f"no colour tells skin from hair, but the silhouette's {self.nose} edge is "
                f"smooth like skin and its {other} grainy like hair"
                + ("" if self.decisive else ", against the silhouette's shape")
            )
        elif self.decisive:
            why = f"the silhouette's sharpest protrusion is on its {self.nose}"
        elif self.nose == ("left" if self.protrusion[0] >= self.protrusion[1] else "right"):
            why = (
                f"the silhouette's sharpest protrusion is on its {self.nose}, not by much, and "
                "no colour tells skin from hair"
            )
        else:
            why = "as its view says: neither colour nor the silhouette's shape tells"
        return f"the nose points to the image's {self.nose} ({why})"


def _head_band(mask: NDArray[np.bool_]) -> tuple[int, int, float]:
    """(top, bottom, width): the silhouette's first row, the last row of the head's band
    (top + width, within the image) and the head's width: the widest row in the upper half of
    the silhouette (a ponytail or a bun widens it, which only deepens the band)."""
    left, right = _boundaries(mask)
    rows = np.flatnonzero(np.isfinite(left))
    if len(rows) == 0:
        raise NoFaceError("no head silhouette found")
    top, last = int(rows[0]), int(rows[-1])
    widths = np.nan_to_num(right - left + 1.0, nan=0.0)
    width = float(np.max(widths[top : top + max(1, (last - top) // 2)]))
    return top, min(last, top + int(width)), width


def _edge_band(
    mask: NDArray[np.bool_], rows: NDArray[np.intp], width: float, side: str
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """The band :data:`EDGE_BAND` (in units of the head's ``width``) inside the silhouette's
    ``side`` edge (``"left"`` or ``"right"``) on each of ``rows``: its columns
    ``(len(rows), depth)`` and which of them are foreground (none on an empty row)."""
    left, right = _boundaries(mask)
    edge, inward = (left, 1) if side == "left" else (right, -1)
    depth = np.arange(max(1, round(EDGE_BAND[0] * width)), max(2, round(EDGE_BAND[1] * width)))
    e = edge[rows]
    ok = np.isfinite(e)
    cols = np.clip(
        np.nan_to_num(e, nan=0.0).astype(np.intp)[:, None] + inward * depth, 0, mask.shape[1] - 1
    )
    return cols, mask[rows[:, None], cols] & ok[:, None]


def _fine_grain(lab: NDArray[np.float32]) -> NDArray[np.float32]:
    """The photo's fine grain: the absolute difference of its CIELAB lightness and that
    lightness blurred by :data:`GRAIN_SIGMA`."""
    light = np.ascontiguousarray(lab[..., 0])
    return _f32(np.abs(light - cv2.GaussianBlur(light, (0, 0), GRAIN_SIGMA)))


def _edge_redness(
    lab: NDArray[np.float32],
    neutral: NDArray[np.float32],
    mask: NDArray[np.bool_],
    rows: NDArray[np.intp],
    width: float,
) -> NDArray[np.float64]:
    """Per row of ``rows`` and per side (left, right), the skin redness of the band
    :data:`EDGE_BAND` inside the silhouette's edge: the median a* and b* of the band's
    foreground pixels less the ``neutral`` (backdrop) colour's, the a* excess clipped to
    [0, :data:`SKIN_REDNESS_CAP`] and weighted down where b*'s is more than
    :data:`SKIN_HUE_LIMIT` times it (yellow: blond or ginger hair). ``(len(rows), 2)``; NaN
    where the band holds under three foreground pixels."""
    out = np.full((len(rows), 2), np.nan)
    for k, side in enumerate(("left", "right")):
        cols, inside = _edge_band(mask, rows, width, side)
        rr = rows[:, None]
        ab = np.where(inside[..., None], lab[rr, cols, 1:] - neutral[1:], np.nan)
        enough = inside.sum(axis=1) >= 3
        med = np.full((len(rows), 2), np.nan)
        if enough.any():
            med[enough] = np.nanmedian(ab[enough], axis=1)
        a = np.clip(med[:, 0], 0.0, SKIN_REDNESS_CAP)
        yellow = med[:, 1] / np.maximum(med[:, 0], 1e-6)
        weight = np.clip(2.0 - yellow / SKIN_HUE_LIMIT, 0.0, 1.0)  # 1 up to the limit, 0 at twice
        out[:, k] = np.where(enough, a * weight, np.nan)
    return out


#: The backdrop's chroma (CIELAB (a*, b*) radius) :func:`_profile_lab` takes as the neutral
#: reference up to: a grey backdrop under the camera's white balance (within 1.6 of neutral on
#: the 100 frll50 profiles). Beyond it the backdrop is coloured (light blue, say), not grey,
#: and the reference is the point at this radius in its direction: a blue backdrop taken as
#: neutral made every hair on the profile's edges read as red skin. A grey backdrop under a
#: white balance that is off is tinted too: the synthetic studio's (226, 228, 231) under each
#: view's gains (:data:`facers.synthetic.studio.GAIN_RANGE`; nothing else lies outside its
#: silhouettes) has a chroma of 0.4-7.2 on the 40 profiles of seeds 0-19, 16 of them above
#: this radius. The skin tests measure against the face's own skin (:data:`SKIN_ROWS`), which
#: the same offset moves, so their keypoints do not hang on where the radius lies (with none
#: of the tint taken as the white balance, up to this radius, or all of it, on five tinted
#: backdrops of chroma 1.7-6.8, each chin of seeds 0-19's 40 profiles is found within 20 px
#: of the true one; with the band's 80th percentile as the skin, three were 116-181 px off).
NEUTRAL_CHROMA_MAX = 3.0


def _profile_lab(
    image: NDArray[np.uint8], mask: NDArray[np.bool_]
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.bool_]]:
    """The photo in CIELAB and its mask at :func:`facers.fit.photos.work_scale`, and the
    backdrop's colour there (the median of the pixels outside the silhouette: a neutral
    reference; its chroma at most :data:`NEUTRAL_CHROMA_MAX`)."""
    h, w = mask.shape
    s = work_scale(mask.shape)
    size = (max(1, round(w * s)), max(1, round(h * s)))
    small = cv2.resize(image, size, interpolation=cv2.INTER_AREA)
    lab = _f32(cv2.cvtColor(small.astype(np.float32) / 255.0, cv2.COLOR_RGB2Lab))
    m = cv2.resize(mask.astype(np.uint8), size, interpolation=cv2.INTER_NEAREST) > 0
    outside = lab[~m]
    neutral = _f32(np.median(outside, axis=0)) if len(outside) else _f32([50.0, 0.0, 0.0])
    chroma = float(np.hypot(neutral[1], neutral[2]))
    if chroma > NEUTRAL_CHROMA_MAX:
        neutral[1:] *= NEUTRAL_CHROMA_MAX / chroma
    return lab, neutral, m


def profile_facing(
    image: NDArray[np.uint8], mask: NDArray[np.bool_] | None = None
) -> ProfileFacing:
    """Which way the nose points in a profile photo, from the face: the skin.

    In profile the face (forehead, nose, lips, chin) makes one edge of the head's silhouette,
    and it is skin; the other edge is the back of the head: hair, or a paler, shaded scalp, and
    a ponytail, a bun or curls add hair there, never skin. So the edge whose band is redder
    (CIELAB a* above the backdrop's, not yellow: :func:`_edge_redness`), over the head's rows,
    is the face. The silhouette's shape (:func:`facing`) decides instead where it is
    unambiguous (:data:`FACING_SHAPE_DECISIVE`: nothing at the back of the head protrudes a
    quarter as sharply as the nose). Where neither edge is clearly redder
    (:data:`FACING_SKIN_MARGIN`: a grey photo, a bald head evenly lit), the smoother edge is
    the face when it is clearly smoother (:func:`_edge_grain`, :data:`FACING_GRAIN_DECISIVE`:
    skin against hair's strands), else the shape (not decisive).

    On the 100 profiles of frll50 (and their mirror images) the skin decides all, each
    correctly; the shape alone was wrong for 14 (ponytails, buns). Made grey, 53 are decided
    (shape or grain), all correctly; of the 47 left to the shape, 5 point the wrong way
    (14 of 80 without the grain); the orientation test then accepts 49 of the 50 grey pairs
    (not 082) and refuses 47 of them swapped (not 045, 082, 104), against 45 and 41 without
    the grain.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB
    mask : (H, W) bool, optional
        The silhouette (default :func:`segment_foreground`).

    Raises
    ------
    NoFaceError
        No silhouette was found (see :func:`segment_foreground`).
    """
    img = as_image(image, "image", channels=(3,))
    full = segment_foreground(img) if mask is None else np.asarray(mask, bool)
    lab, neutral, m = _profile_lab(img, full)
    top, bottom, width = _head_band(m)
    red = _edge_redness(lab, neutral, m, np.arange(top, bottom + 1), width)
    skin = (float(np.nanmean(red[:, 0])), float(np.nanmean(red[:, 1])))
    skin = (np.nan_to_num(skin[0]), np.nan_to_num(skin[1]))
    try:
        prot = _protrusions(full)
    except NoFaceError:
        prot = (0.0, 0.0)
    lo, hi = sorted(skin)
    shape = "left" if prot[0] >= prot[1] else "right"
    redness = (float(skin[0]), float(skin[1]))
    if max(prot) >= FACING_SHAPE_DECISIVE * max(min(prot), 1e-9):
        nose, by = shape, "shape"
    elif hi - lo >= max(FACING_SKIN_MARGIN * hi, FACING_MIN_REDNESS):
        nose, by = ("left" if skin[0] > skin[1] else "right"), "skin"
    else:
        # no colour to tell skin by: the skin is smoother than hair
        grain = _edge_grain(lab, m, np.arange(top, bottom + 1), width)
        lo_g, hi_g = sorted(grain)
        if hi_g >= FACING_GRAIN_DECISIVE * lo_g and hi_g - lo_g >= FACING_GRAIN_MIN:
            smooth = "left" if grain[0] < grain[1] else "right"
            return ProfileFacing(smooth, redness, prot, "grain", smooth == shape, grain)
        return ProfileFacing(shape, redness, prot, "shape", False, grain)
    return ProfileFacing(nose, redness, prot, by)


#: The photo's fine grain (:func:`_edge_grain`): its lightness less its blur by a Gaussian of
#: this many pixels at :func:`facers.fit.photos.work_scale` (about 1.8 px of a 1350² photo).
GRAIN_SIGMA = 0.8

#: Where colour does not decide (a grey photo), the edge whose band is smoother by at least
#: this factor is the face (skin against hair): on the 100 frll50 profiles in grey, 58 reach
#: it and 3 of those point the wrong way (045 right, 092 both, all three against a silhouette
#: that is decisive); the result is the same for factors 1.4-1.6. It is decisive only where
#: the silhouette's shape agrees (a smooth face and a sharper protrusion on the same side).
FACING_GRAIN_DECISIVE = 1.5
#: ... and by at least this many CIELAB L* units: a drawn or rendered head has no grain at all
#: (a photo's skin has 0.5-1.3: its pores, the sensor's noise, JPEG's blocks).
FACING_GRAIN_MIN = 0.2


def _edge_grain(
    lab: NDArray[np.float32], mask: NDArray[np.bool_], rows: NDArray[np.intp], width: float
) -> tuple[float, float]:
    """Per side (left, right), the median over ``rows`` of the mean fine grain (the absolute
    difference of CIELAB lightness and its blur by :data:`GRAIN_SIGMA`) in the band
    :data:`EDGE_BAND` inside the silhouette's edge: hair (strands, curls) is grainy, skin
    smooth. Rows whose band holds no foreground pixel are left out; ``inf`` for a side with
    none."""
    fine = _fine_grain(lab)
    out = []
    for side in ("left", "right"):
        cols, inside = _edge_band(mask, rows, width, side)
        rr = rows[:, None]
        n = inside.sum(axis=1)
        per = np.where(inside, fine[rr, cols], 0.0).sum(axis=1)[n > 0] / n[n > 0]
        out.append(float(np.median(per)) if len(per) else float("inf"))
    return out[0], out[1]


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


def _eye_corner(
    image: NDArray[np.uint8], gray: NDArray[np.float32], mask: NDArray[np.bool_],
    box: tuple[int, int, int, int], sign: float, d: float,
) -> Point | None:  # fmt: skip
    """A profile's eye corner in ``box`` (r0, r1, c0, c1): the posterior end of the strongest
    small dark feature (black-hat) whose white follows it, else of the strongest one."""
    r0, r1, c0, c1 = box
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
    return chosen or first


#: The profile's nose tip is looked for among the face side's rows whose edge band is at
#: least this fraction as red as the face side's skin (:data:`SKIN_ROWS`): not the hair of a
#: fringe or a quiff (which protrudes beyond the nose on frll50's 026, 045, 092), not the
#: T-shirt below the chin.
NOSE_SKIN_FRACTION = 0.5

#: The face side's skin, the reference of the skin tests of :func:`_face_side_rows` (its
#: redness in a colour photo, its lightness and grain in a grey one): the median over the
#: lowest this fraction of the head's band (nose, lips), which is skin whatever the hair does
#: above it. It was the redness's 80th percentile over the whole band (forehead to chin is
#: skin on 40-60 % of frll50's rows), which is the hair's where hair is the redder: auburn
#: hair over a tanned skin that its hue (:data:`SKIN_HUE_LIMIT`) weighs half (synthetic 15's
#: right profile: hair 7.8, skin 2-4), so that the skin below the chin stood at the
#: threshold and a shift of the backdrop's chroma by 0.3 (its white balance) lost the neck
#: and the chin (181 px off). On frll50's 100 profiles the two references give the same
#: keypoints (068's right chin moves 1 px).
SKIN_ROWS = 0.3


def photo_facing(photo: Photo) -> ProfileFacing:
    """:func:`profile_facing` of a photo with its mask (cached with the photo)."""
    return photo.derived("profile_facing", lambda img: profile_facing(img, photo.mask))


def _f32(a: object) -> NDArray[np.float32]:
    return np.asarray(a, dtype=np.float32)


def _face_side_rows(
    image: NDArray[np.uint8], mask: NDArray[np.bool_], front_e: NDArray[np.float64], nose: str
) -> tuple[int, int, int]:
    """(top, nose, neck) rows of a profile from its face-side contour ``front_e`` (columns
    towards the nose; hair behind the head plays no part): the silhouette's top; the nose tip,
    the most protruding point of the face side among its skin rows (:data:`NOSE_SKIN_FRACTION`)
    in the head's band; the neck, the face side's deepest point below the chin (the throat:
    the first row within :data:`NECK_WIDTH_TOLERANCE` head widths of it), between 0.25 and 1.2
    times the top-to-nose height below the nose."""
    lab, neutral, m = _profile_lab(image, mask)
    s = m.shape[0] / mask.shape[0]
    top_s, bottom_s, width_s = _head_band(m)
    rows_s = np.arange(top_s, min(m.shape[0], bottom_s + round(0.5 * width_s)))
    red = _edge_redness(lab, neutral, m, rows_s, width_s)[:, 0 if nose == "left" else 1]
    head = rows_s <= bottom_s
    low = head & (rows_s >= bottom_s - SKIN_ROWS * (bottom_s - top_s)) & np.isfinite(red)
    skin_ref = float(np.median(red[low])) if low.any() else 0.0
    skin = np.zeros(mask.shape[0], bool)
    if skin_ref >= FACING_MIN_REDNESS:
        is_skin = np.nan_to_num(red, nan=0.0) >= NOSE_SKIN_FRACTION * skin_ref
    else:  # no colour (a grey photo, whose skin's median redness is 0): as light as its skin
        is_skin = _skin_lightness(lab, m, rows_s, width_s, nose, bottom_s)
    for r in rows_s[is_skin]:
        skin[round(r / s) : round((r + 1) / s)] = True  # a working row is 1/s photo rows
    if not is_skin.any():
        skin[:] = True
    top = int(np.flatnonzero(mask.any(axis=1))[0])
    bottom = min(mask.shape[0] - 1, round(bottom_s / s))
    rows = np.arange(top, bottom + 1)
    if skin[rows].any():
        rows = rows[skin[rows]]
    tip = int(rows[np.argmax(front_e[rows])])
    up = max(10, tip - top)
    last = int(np.flatnonzero(mask.any(axis=1))[-1])
    lo, hi = tip + int(0.25 * up), min(last - int(0.03 * up), tip + int(1.2 * up))
    if hi <= lo:
        return top, tip, min(last, tip + up)
    # the throat among the skin rows: not the collar of a T-shirt, which recedes further
    rows = np.arange(lo, hi + 1)
    if skin[rows].any():
        rows = rows[skin[rows]]
    band = front_e[lo : hi + 1]
    fe = smooth1(np.where(band > -1e8, band, np.max(band)), 2.0)[rows - lo]
    deepest = float(np.min(fe))
    neck = int(rows[np.argmax(fe <= deepest + NECK_WIDTH_TOLERANCE * width_s / s)])
    return top, tip, neck


#: In a photo without colour, a profile's face-side row is skin when the lightness (CIELAB L*)
#: of its edge band (:data:`EDGE_BAND`) lies within this many L* units of the skin's: the
#: median of the band's over the lowest :data:`SKIN_ROWS` of the head's band (nose, lips:
#: skin). A fringe or a quiff protruding beyond the nose differs (045 in grey: the fringe was
#: taken for the nose tip, 200 px above it).
GREY_SKIN_LIGHTNESS = 12.0
#: ... and whose band's fine grain (:func:`_edge_grain`'s, per row) is at most this many times
#: the skin's there: hair as light as skin is grainier (curls, a fringe: 2-3.5 L* units on
#: 092, 101, 104 in grey, whose nose tips were found in them, 300-450 px above the nose; skin
#: 0.4-0.9, the lips' edges up to 1.4).
GREY_SKIN_GRAIN = 2.5
#: The rows (working scale, about 20 photo rows at 1350²) the grain's median is taken over.
GREY_GRAIN_ROWS = 9


def _skin_lightness(
    lab: NDArray[np.float32], m: NDArray[np.bool_], rows: NDArray[np.intp], width: float,
    nose: str, bottom: int,
) -> NDArray[np.bool_]:  # fmt: skip
    """Per row of ``rows`` (working scale), whether the face side's edge band has the skin's
    lightness (:data:`GREY_SKIN_LIGHTNESS`); all False when the band holds too few pixels."""
    cols, inside = _edge_band(m, rows, width, nose)
    light = np.where(inside, lab[rows[:, None], cols, 0], np.nan)
    grainy = np.where(inside, _fine_grain(lab)[rows[:, None], cols], np.nan)
    enough = inside.sum(axis=1) >= 3
    med = np.full(len(rows), np.nan)
    grain = np.full(len(rows), np.nan)
    if enough.any():
        med[enough] = np.nanmedian(light[enough], axis=1)
        grain[enough] = np.nanmean(grainy[enough], axis=1)
    top = int(rows[0])
    low = (rows >= bottom - SKIN_ROWS * (bottom - top)) & (rows <= bottom) & enough
    if not low.any():
        return np.zeros(len(rows), bool)
    ref = float(np.median(med[low]))
    # the rows' median over a few rows: one row of a curl's band can be as smooth as skin
    rough = median1(np.nan_to_num(grain, nan=np.inf), GREY_GRAIN_ROWS)
    smooth = rough <= GREY_SKIN_GRAIN * float(np.median(grain[low]))
    return np.asarray((np.abs(np.nan_to_num(med, nan=-1e3) - ref) <= GREY_SKIN_LIGHTNESS) & smooth)


def detect_side(
    photo: Photo,
    view: str,
    user: Mapping[str, Point],
    eye_band: tuple[float, float] = EYE_SIDE_BAND,
) -> Keypoints:
    """The keypoints of a profile photo (module docstring), the user's points kept and the
    others derived from them; ``eye_band``: where to look for the eye, above the nose tip in
    units of nose tip to chin."""
    image = photo.image
    mask = photo.mask
    gray = photo.gray
    h, w = mask.shape
    P = PointCollector(view, user)
    facing = photo_facing(photo)
    # a photo that does not say which way it faces faces the way its view does
    nose_dir = facing.nose if facing.decisive or view not in ("left", "right") else view
    left, right = _boundaries(mask)
    sign = -1.0 if nose_dir == "left" else 1.0  # the nose's direction along columns
    front_e = np.nan_to_num(sign * (left if nose_dir == "left" else right), nan=-1e9)
    top, nr, neck = photo.derived(
        f"face_side_rows_{nose_dir}", lambda img: _face_side_rows(img, mask, front_e, nose_dir)
    )
    span = neck - top
    P.set("nose_tip", (sign * front_e[nr], float(nr)), "silhouette")
    nose_c, nose_row = P.points["nose_tip"]
    nr = round(nose_row)
    # Chin (menton): walking up the face-side contour from the neck, the throat is steep, the
    # underside of the jaw flat (the contour recedes more than a pixel per row), and the menton is
    # where it turns steep again onto the front of the chin.
    fe = smooth1(front_e, max(1.0, 0.01 * span))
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
        corner = _eye_corner(image, gray, mask, (r0, r1, c0, c1), sign, d)
        P.set("eye_corner", corner or est, "detected")
    else:
        P.set("eye_corner", est, "estimated")
    eye_row = P.points["eye_corner"][1]
    # Head top: the silhouette top, unless it is beyond the skull's bound (hair is not skull).
    bound = eye_row - SKULL_TOP_RATIO_SIDE * (chin_row - eye_row)
    if top < bound:
        typical = max(0.0, eye_row - SKULL_TOP_TYPICAL * (chin_row - eye_row))
        side_skull(P, mask, sign, typical, "anthropometric")
    else:
        side_skull(P, mask, sign, float(top), "silhouette")
    return P.keypoints(silhouette_top(mask))


def side_skull(
    P: PointCollector, mask: NDArray[np.bool_], sign: float, top_row: float, src: str
) -> None:
    """A profile's head top at ``top_row`` (its source ``src``: ``"silhouette"``, the
    silhouette's own top, where its columns' middle is the point; otherwise above the ear, half
    a head height behind the nose tip, as the vertex sits) and the back of the head: the most
    posterior silhouette point between the head top and the nose row, unless it lies more than
    :data:`SKULL_DEPTH_RATIO` head heights behind the nose tip (hair: then
    :data:`SKULL_DEPTH_TYPICAL` behind it, 0.4 head heights below the top). ``P`` holds the
    nose tip and chin already."""
    nose_c, nose_row = P.points["nose_tip"]
    chin_row = P.points["chin"][1]
    left, right = _boundaries(mask)
    back_e = np.nan_to_num(-sign * (right if sign < 0 else left), nan=-1e9)
    if src == "silhouette":
        row = min(max(round(top_row), 0), mask.shape[0] - 1)
        cols = np.flatnonzero(mask[row])
        col = float(cols.mean()) if len(cols) else nose_c - sign * 0.5 * (chin_row - top_row)
        P.set("head_top", (col, top_row), src)
    else:
        P.set("head_top", (nose_c - sign * 0.5 * (chin_row - top_row), top_row), src)
    top_row = P.points["head_top"][1]
    height = chin_row - top_row
    rows = np.arange(max(0, int(top_row)), round(nose_row))
    if len(rows) and np.max(back_e[rows]) > -1e8:
        br = int(rows[np.argmax(back_e[rows])])
        if abs(nose_c - (-sign * back_e[br])) <= SKULL_DEPTH_RATIO * height:
            P.set("back_of_head", (-sign * back_e[br], float(br)), "silhouette")
        else:
            depth = SKULL_DEPTH_TYPICAL * height
            P.set("back_of_head", (nose_c - sign * depth, top_row + 0.4 * height), "anthropometric")
    else:
        P.set("back_of_head", (nose_c - sign * SKULL_DEPTH_TYPICAL * height, nose_row), "estimated")


def _eye_height(kp: Keypoints) -> float:
    """A profile's eye corner above its nose tip, in units of nose tip to chin (rows)."""
    nose, chin = kp["nose_tip"][1], kp["chin"][1]
    return (nose - kp["eye_corner"][1]) / max(chin - nose, 1.0)


def disagreeing_eye(kps: Mapping[str, Keypoints]) -> list[str]:
    """The profile whose detected eye corner sits higher than the other's by more than
    :data:`EYE_SIDE_DISAGREEMENT`'s first number (none if they agree or one was given)."""
    sides = ("left", "right")
    if any(kps[v].source.get("eye_corner") != "detected" for v in sides):
        return []
    h = {v: _eye_height(kps[v]) for v in sides}
    if abs(h["left"] - h["right"]) <= EYE_SIDE_DISAGREEMENT[0]:
        return []
    return [max(sides, key=lambda v: h[v])]


def redetect_eye(photo: Photo, kps: Mapping[str, Keypoints], view: str) -> Keypoints:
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
    again = detect_side(photo, view, given, eye_band=band)
    if abs(_eye_height(again) - _eye_height(other)) <= EYE_SIDE_DISAGREEMENT[1]:
        return again
    return kps[view]


# --------------------------------------------------------------------------------------------
# The mouth's corner in profile (the lip rows of the fit, :mod:`facers.fit.constraints`)


#: In profile the line between the lips runs from the face's outline back to the mouth's
#: corner, behind the lips by this much in units of nose tip to chin: (least, most) for a
#: found corner to be believed. On FRLL-50's profiles where it is found (light skin, no
#: beard) it lies 0.21-0.44 behind the most protruding lip; the generic head's, after eq. 1,
#: 0.01-0.11: the fitted mouth came out flat, and each profile photo's own lip line, seen
#: further back, landed on the fitted cheek beside the front photo's mouth (a second lip line
#: at ±45°).
MOUTH_CORNER_DEPTH = (0.15, 0.6)
#: The depth used where the corner is not found (dark skin, where the line is faint; a beard,
#: whose stubble the line runs on into): the median of the corners found on FRLL-50's
#: profiles (:func:`mouth_corner`, measured 2026-12-24).
MOUTH_CORNER_TYPICAL = 0.34
#: The lip line is searched for this far behind the lips and this far above and below the
#: mouth's row (units of nose tip to chin; in the profile the lips often sit lower than the
#: front photo's mouth row puts them, by up to a quarter: FRLL 005), ...
LIP_LINE_REACH = (0.9, 0.05, 0.35)
#: ... followed back from the lips while it stays within this of its first row (it never
#: turns up into the nasolabial fold, which meets it at the corner), ...
LIP_LINE_DRIFT = 0.1
#: ... and believed only where its dark line (a black-hat of grey levels) is at least this
#: strong where it leaves the lips, grey levels, ...
LIP_LINE_MIN_CONTRAST = 15.0
#: ... and where, behind the lips (beyond :data:`MOUTH_CORNER_DEPTH`'s least), it is a line:
#: darker than the skin this far above and below it (units of nose tip to chin) by at least
#: this fraction of the brighter of the two, in the median over its columns (a Weber
#: contrast: the fissure's shadow, whatever the exposure or the skin's tone). A black-hat
#: alone also answers a broad shading, which fades back from the lips as a line would: on the
#: synthetic heads (:func:`facers.synthetic_subject`), whose painted lip line ends at their
#: flat mouth's corner 0.03-0.09 behind the lips, it "found" corners 0.26-0.32 behind on 20 of
#: 40 profiles (seeds 1, 3, ...: 0.09-0.11 model units too deep), where the skin above and
#: below the traced line is as dark as the line (median -4 to +2 %); on FRLL-50's 100
#: profiles the lines found had 3-46 % (measured 2026-12-24: 83 of the 88 found kept; the 5
#: below, 025 L and R, 031 L, 036 L, 103 L, traced the lower lip's edge or stubble).
LIP_LINE_MIN_DARKNESS = (0.05, 0.03)


def face_outline(
    mask: NDArray[np.bool_], view: str, rows: NDArray[np.float64]
) -> NDArray[np.float64]:  # fmt: skip
    """A profile's face outline at ``rows``: per row (rounded) the first person column from the
    nose's side (the image's left in ``"left"``), NaN on rows outside the image or without
    the person."""
    h, w = mask.shape
    r = np.round(np.asarray(rows, np.float64)).astype(np.int64)
    inside = (r >= 0) & (r < h)
    out = np.full(len(r), np.nan)
    sub = mask[r[inside]]
    any_ = sub.any(axis=1)
    first = sub.argmax(axis=1) if view == "left" else w - 1 - sub[:, ::-1].argmax(axis=1)
    out[np.flatnonzero(inside)[any_]] = first[any_]
    return out


@dataclass(frozen=True)
class MouthCorner:
    """A profile's mouth corner (:func:`mouth_corner`).

    Attributes
    ----------
    point : (col, row)
        The corner in the photo (found) or where the typical depth puts it.
    depth : float
        Behind the most protruding lip at the mouth's row, in units of nose tip to chin.
    contrast : float
        The lip line's strength where it leaves the lips (grey levels of its black-hat).
    found : bool
        Found in the photo; else the photo shows no lip line with the evidence
        :func:`mouth_corner` asks for, ``point`` is where :data:`MOUTH_CORNER_TYPICAL` would put
        it and the fit takes no row from it (:mod:`facers.fit.constraints`).
    darkness : float
        The line's median Weber contrast behind the lips (:data:`LIP_LINE_MIN_DARKNESS`; 0
        where it was not followed).
    """

    point: Point
    depth: float
    contrast: float
    found: bool
    darkness: float = 0.0


def mouth_corner(
    photo: Photo, view: str, row: float, d: float
) -> MouthCorner | None:  # fmt: skip
    """The mouth's corner in the profile photo ``view`` (the nose to the image's left in
    ``"left"``, as a normalized profile has it) near ``row`` (the mouth's row, e.g. the front
    photo's mouth corners'), ``d``: nose tip to chin, rows.

    The line between the lips is the strongest thin dark feature (a morphological black-hat
    of :data:`LIP_LINE_REACH`'s size) just behind the face's outline near ``row`` (a Gaussian
    preference around it); it is followed back from there, column by column, a row up or down
    at a time and within :data:`LIP_LINE_DRIFT` of where it started, while it keeps a third of
    its first strength; its end is the corner, believed when it lies within
    :data:`MOUTH_CORNER_DEPTH`, the line is :data:`LIP_LINE_MIN_CONTRAST` strong where it
    leaves the lips and, behind them, darker than the skin above and below it
    (:data:`LIP_LINE_MIN_DARKNESS`). Otherwise ``found`` is False (the point where
    :data:`MOUTH_CORNER_TYPICAL` behind the lips at ``row`` would put it, for a caller that
    shows it: nothing in the photo says where the corner is). None where the photo shows no
    face outline near ``row``."""
    mask = photo.mask
    h, w = mask.shape
    d = max(10.0, float(d))
    sign = -1.0 if view == "left" else 1.0  # the nose's direction along columns
    reach, above, below = LIP_LINE_REACH
    r0, r1 = int(max(0, row - above * d)), int(min(h, row + below * d + 1))
    if r1 - r0 < 3:
        return None
    sub = mask[r0:r1]
    any_ = sub.any(axis=1)
    if not any_.any():
        return None
    # per row, the face's outline (the first person column from the nose's side)
    first = np.where(sign < 0, sub.argmax(axis=1), w - 1 - sub[:, ::-1].argmax(axis=1))
    outline = np.where(any_, first, np.nan).astype(np.float64)
    front = float(np.nanmin(outline)) if sign < 0 else float(np.nanmax(outline))
    back = front - sign * reach * d
    ca, cb = int(max(0, min(front, back))), int(min(w, max(front, back) + 1))
    if cb - ca < 4:
        return None
    k = max(3, int(0.12 * d)) | 1
    ker = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    roi = np.ascontiguousarray(photo.gray[r0:r1, ca:cb])
    bh = cv2.GaussianBlur(
        cv2.morphologyEx(roi, cv2.MORPH_BLACKHAT, ker), (0, 0), max(1.0, 0.012 * d)
    )
    inside = cv2.erode(sub[:, ca:cb].astype(np.uint8), ker) > 0
    bh = np.where(inside, bh, 0.0).astype(np.float64)
    if sign > 0:
        bh = bh[:, ::-1]  # columns from the lips backwards
    n_rows, n_cols = bh.shape
    lips = front if sign < 0 else float(w - 1 - front)  # the lips' column in bh's order
    lips -= ca if sign < 0 else (w - cb)
    behind = np.nan_to_num(np.abs(outline - front), nan=float(n_cols)).astype(np.int64)
    behind += round(lips)
    # where the line leaves the lips: 0.03-0.2 d behind each row's outline
    a, b = int(0.03 * d), max(int(0.03 * d) + 1, int(0.2 * d))
    cols = np.clip(behind[:, None] + np.arange(a, b)[None, :], 0, n_cols - 1)
    leaving = bh[np.arange(n_rows)[:, None], cols].mean(axis=1)
    leaving[behind + b >= n_cols] = 0.0
    rows = np.arange(n_rows) + r0
    prefer = np.exp(-0.5 * ((rows - row - 0.1 * d) / (0.15 * d)) ** 2)
    i0 = int(np.argmax(leaving * prefer))
    contrast = float(leaving[i0])

    def lips_at(r: float) -> int:
        """The most protruding lip within 0.1 d of row ``r`` (bh's column)."""
        near = np.abs(rows - r) <= 0.1 * d
        return int(behind[near].min()) if near.any() else int(behind.min())

    def typical() -> MouthCorner:
        j = lips_at(row) + MOUTH_CORNER_TYPICAL * d
        col = ca + j if sign < 0 else cb - 1 - j
        return MouthCorner((float(col), float(row)), MOUTH_CORNER_TYPICAL, contrast, False)

    if contrast < LIP_LINE_MIN_CONTRAST:
        return typical()
    drift = max(1, int(LIP_LINE_DRIFT * d))
    start = int(behind[i0]) + b
    i, last, last_row, weak = i0, start, i0, 0
    path = [(j, i0) for j in range(int(behind[i0]) + a, start)]  # the part where it leaves
    for j in range(start, n_cols):
        lo, hi = max(0, i - 1, i0 - drift), min(n_rows, i + 2, i0 + drift + 1)
        i = lo + int(np.argmax(bh[lo:hi, j]))
        path.append((j, i))
        if bh[i, j] >= contrast / 3.0:
            last, last_row, weak = j, i, 0
        else:
            weak += 1
            if weak > max(2, 0.04 * d):
                break
    lip = lips_at(rows[i0])
    depth = (last - lip) / d
    if not MOUTH_CORNER_DEPTH[0] <= depth <= MOUTH_CORNER_DEPTH[1]:
        return typical()
    deep = lip + MOUTH_CORNER_DEPTH[0] * d
    dark = _line_darkness(photo.gray, path, last, deep, r0, ca, cb, d, sign)
    if not dark >= LIP_LINE_MIN_DARKNESS[1]:
        found = typical()
        return MouthCorner(found.point, found.depth, contrast, False, dark)
    col = ca + last if sign < 0 else cb - 1 - last
    return MouthCorner((float(col), float(r0 + last_row)), float(depth), contrast, True, dark)


def _line_darkness(
    gray: NDArray[np.float32], path: list[tuple[int, int]], last: int, behind: float,
    r0: int, ca: int, cb: int, d: float, sign: float,
) -> float:  # fmt: skip
    """:func:`mouth_corner`'s evidence for its line: over the ``path`` (columns counted back
    from the lips, rows from ``r0``) up to ``last`` and from ``behind`` back, the median of the
    line's Weber contrast against the grey levels :data:`LIP_LINE_MIN_DARKNESS`'s first number
    above and below it (their darker minus the line, over their brighter); NaN where no column
    has both."""
    h = gray.shape[0]
    off = max(2, round(LIP_LINE_MIN_DARKNESS[0] * d))
    js = np.array([j for j, _ in path if behind <= j <= last], np.int64)
    rs = np.array([r0 + i for j, i in path if behind <= j <= last], np.int64)
    keep = (rs - off >= 0) & (rs + off < h)
    js, rs = js[keep], rs[keep]
    if not len(js):
        return float("nan")
    cols = ca + js if sign < 0 else cb - 1 - js
    line = gray[rs, cols].astype(np.float64)
    up = gray[rs - off, cols].astype(np.float64)
    down = gray[rs + off, cols].astype(np.float64)
    weber = (np.minimum(up, down) - line) / np.maximum(np.maximum(up, down), 1.0)
    return float(np.median(weber))
