"""Stage 3 of the fit: normalization (SPEC §1.1).

The three photos are scaled so the head has the same height in each and shifted so the eye
corners lie on one row; the side photos are centred horizontally. A front whose eye line is
tilted by more than :data:`FRONT_LEVEL_MIN_DEG` (a head rolled for the photo) is turned level
about the eyes' centre: the fitted head is level, and projects onto the photo as it was
(``Face.project`` maps through the turn). On FRLL 001 rolled by 6° (all three photos,
``benches/eval_photo_variants.py``): landmarks 1.89 → 1.05 % IOD, profile line 1.27 → 1.01 %
(0.27 and 0.95 % unrolled). The front's height is its
skull top to chin; each profile is scaled so the silhouette's top to the chin is as tall as the
front's: the same two points of the head from any side (the profiles' skull tops are placed as
the front's, :func:`facers.fit.keypoints.side_tops_from_front`), where a profile's own skull
estimate from its outer eye corner is not. On frll50 (one camera at one distance: the true
scales are equal) the profiles' scales come out within 3.3 % of the front's on average, 16 %
at worst (020, whose head is pitched differently between the photos); 5.4 % and 22 % when each
view's own skull estimate set them. All three come out
at the front photo's normalized size, which is the front photo itself unless a head height is
asked for (``NormalizeOptions.head_height``). From the normalized photos: l_x = cheek-to-cheek
width (front), l_y = top of head to chin (front), l_z = nose tip to back of head (the mean of
the side photos').
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING

import cv2
import numpy as np

from ..errors import InputError
from ..projection import PHOTO_VIEWS, SIDE_VIEWS, Similarity
from .keypoints import Detected, Keypoints, eye_row
from .photos import NoFaceError, Photo, Photos

if TYPE_CHECKING:
    from .options import NormalizeOptions

__all__ = ["FRONT_LEVEL_MIN_DEG", "MAX_HEIGHT_RATIO", "Normalized", "front_roll", "normalize"]

#: Largest accepted ratio between the head's heights (top to chin, pixels) in the three photos;
#: beyond it the photos hardly come from one session, or a keypoint is wrong.
MAX_HEIGHT_RATIO = 3.0


@dataclass(frozen=True)
class Normalized:
    """Stage 3's result (and, the profiles turned to their mean pitch, the pose stage's).

    Attributes
    ----------
    photos : Photos
        The normalized photos, all of the same size.
    transforms : mapping of view -> Similarity
        Original (as the fit uses them: :attr:`Detected.photos`) to normalized pixels.
    keypoints : mapping of view -> Keypoints
        In the original photos' pixels (map them with ``transforms``).
    normalized_keypoints : mapping of view -> Keypoints
        The same in normalized pixels.
    l_x, l_y : float
        Cheek-to-cheek width and top-of-head-to-chin height in the normalized front photo.
    l_z : float
        Nose tip to back of head in the normalized side photos (the mean of both).
    l_z_views : mapping of view -> float
        l_z of each side photo.
    """

    photos: Photos
    transforms: Mapping[str, Similarity]
    keypoints: Mapping[str, Keypoints]
    normalized_keypoints: Mapping[str, Keypoints]
    l_x: float
    l_y: float
    l_z: float
    l_z_views: Mapping[str, float]

    def __post_init__(self) -> None:
        for name in ("transforms", "keypoints", "normalized_keypoints", "l_z_views"):
            object.__setattr__(self, name, MappingProxyType(dict(getattr(self, name))))


#: A front photo whose eye line is tilted by more than this (degrees: the head rolled, or the
#: camera) is turned level about the eyes' centre by the normalization; the fit's head is level.
#: FRLL's fronts are tilted by at most 4.5° (082; 3-4° on 087, 105, 068, 103, 005) and are left
#: as they are.
FRONT_LEVEL_MIN_DEG = 5.0


def _eyes_centre(kp: Keypoints) -> tuple[float, float]:
    names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
    pts = np.array([kp[n] for n in names], np.float64)
    return float(pts[:, 0].mean()), float(pts[:, 1].mean())


def front_roll(kp: Keypoints) -> float:
    """The front photo's eye line's tilt in degrees (``cv2`` convention: the turn that levels
    it, counter-clockwise on the screen for a line falling to the image's right), from the
    centres of the two eyes' corners."""
    r = np.mean([kp["right_eye_outer"], kp["right_eye_inner"]], axis=0)
    left = np.mean([kp["left_eye_inner"], kp["left_eye_outer"]], axis=0)
    return float(np.degrees(np.arctan2(left[1] - r[1], left[0] - r[0])))


def _levelled(kp: Keypoints, scale: float) -> Similarity:
    """The front's transform: ``scale``, and turned level about the eyes' centre when its roll
    exceeds :data:`FRONT_LEVEL_MIN_DEG`."""
    roll = front_roll(kp)
    if abs(roll) <= FRONT_LEVEL_MIN_DEG:
        return Similarity(scale, 0.0, 0.0)
    c = _eyes_centre(kp)
    turn = Similarity(scale, 0.0, 0.0, roll)
    tx, ty = scale * np.array(c) - turn.apply([c])[0]
    return Similarity(scale, float(tx), float(ty), roll)


def normalize(detected: Detected, options: NormalizeOptions) -> Normalized:
    """Stage 3 (module docstring).

    Raises
    ------
    NoFaceError
        A head less than a tenth of its photo tall (a keypoint gone astray).
    InputError
        Heads whose heights differ more than :data:`MAX_HEIGHT_RATIO`-fold between the photos.
    """
    kps = detected.keypoints
    imgs = detected.photos
    skull = {v: kps[v]["chin"][1] - kps[v]["head_top"][1] for v in PHOTO_VIEWS}
    for v, hv in skull.items():
        if hv < 0.1 * imgs[v].shape[0]:
            raise NoFaceError(
                f"{v}: the head is {hv:.0f} pixels tall (top row {kps[v]['head_top'][1]:.0f}, chin "
                f"row {kps[v]['chin'][1]:.0f}); expected at least a tenth of the photo: check the "
                "keypoints"
            )
    # The views' scales from the silhouette's top to the chin, the same points from every side
    # (the skull's top where a view has no silhouette top: all its points given).
    tops = [kps[v].silhouette_top for v in PHOTO_VIEWS]
    heights = {
        v: kps[v]["chin"][1] - t[1] for v, t in zip(PHOTO_VIEWS, tops, strict=True) if t is not None
    }
    if len(heights) < len(PHOTO_VIEWS) or min(heights.values()) <= 0:
        heights = skull
    ratio = max(heights.values()) / min(heights.values())
    if ratio > MAX_HEIGHT_RATIO:
        sizes = ", ".join(f"{v} {hv:.0f} px" for v, hv in heights.items())
        raise InputError(
            f"the head's height differs {ratio:.1f}-fold between the photos ({sizes}; at most "
            f"{MAX_HEIGHT_RATIO:g}-fold): are they photos of one session? Check the keypoints"
        )
    head_height = options.head_height
    target = float(head_height) if head_height is not None else skull["front"]
    s_f = target / skull["front"]
    fh, fw = imgs["front"].shape
    out_h, out_w = max(1, round(fh * s_f)), max(1, round(fw * s_f))
    front = _levelled(kps["front"], s_f)
    if front.angle == 0.0:
        eye_target = s_f * eye_row(kps["front"])
    else:
        eye_target = float(front.apply([_eyes_centre(kps["front"])])[0, 1])
    transforms: dict[str, Similarity] = {"front": front}
    for v in SIDE_VIEWS:
        s = s_f * heights["front"] / heights[v]
        ty = eye_target - s * eye_row(kps[v])
        tx = 0.5 * (out_w - s * imgs[v].shape[1])
        transforms[v] = Similarity(s, tx, ty)
    photos: dict[str, Photo] = {}
    nkps: dict[str, Keypoints] = {}
    for v in PHOTO_VIEWS:
        t = transforms[v]
        if v == "front" and s_f == 1.0 and t.angle == 0.0:
            photos[v] = imgs[v]  # unchanged: the same photo (and its cached masks)
        else:
            warped = cv2.warpAffine(
                imgs[v].image,
                t.matrix,
                (out_w, out_h),
                flags=cv2.INTER_AREA if t.scale < 1 else cv2.INTER_LINEAR,
                borderMode=cv2.BORDER_REPLICATE,
            )
            photos[v] = Photo.of(np.asarray(warped, np.uint8), copy=False)
        pts = {
            k: (float(q[0]), float(q[1]))
            for k, q in zip(kps[v].points, t.apply(kps[v].array()), strict=True)
        }
        top = kps[v].silhouette_top
        ntop = None if top is None else tuple(float(x) for x in t.apply([top])[0])
        line = {k: tuple(map(tuple, t.apply(np.array(o)))) for k, o in kps[v].outline.items()}
        nkps[v] = Keypoints(v, pts, dict(kps[v].source), kps[v].confidence, ntop, line)  # type: ignore[arg-type]
    nf = nkps["front"]
    l_x = abs(nf["left_cheek"][0] - nf["right_cheek"][0])
    l_y = nf["chin"][1] - nf["head_top"][1]
    l_z_views = {v: abs(nkps[v]["nose_tip"][0] - nkps[v]["back_of_head"][0]) for v in SIDE_VIEWS}
    l_z = float(np.mean(list(l_z_views.values())))
    return Normalized(
        Photos(**photos), transforms, kps, nkps, float(l_x), float(l_y), l_z, l_z_views
    )
