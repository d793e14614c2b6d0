"""The FRL template's points: names, contours, mirror permutation, and the roll constants."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

MODEL_FORMAT = "facers-landmarks"
MODEL_VERSION = 1


# Each contour's FRL template indices, in order. Paired contours run the same way on both
# sides (from the midline outwards, or top to bottom), so that a name's mirror image is the
# same name with ``right`` and ``left`` exchanged.
_CONTOUR_INDICES: dict[str, tuple[int, ...]] = {
    "right_pupil": (0,),
    "left_pupil": (1,),
    # eye corners (inner, outer) with the lids between them, from the inner corner outwards
    "right_eye_upper": (22, 21, 20, 19, 18),
    "right_eye_lower": (30, 29, 28),
    "left_eye_upper": (23, 24, 25, 26, 27),
    "left_eye_lower": (31, 32, 33),
    # brows, upper edge and lower edge, from the inner end outwards
    "right_brow_upper": (76, 75, 74, 73, 72, 71),
    "right_brow_lower": (84, 83),
    "left_brow_upper": (77, 78, 79, 80, 81, 82),
    "left_brow_lower": (85, 86),
    # nose: each wing from the side of the nose down round the nostril to the columella
    "right_nose_wing": (61, 62, 63, 64, 65, 179, 180),
    "left_nose_wing": (66, 67, 68, 69, 70, 182, 181),
    "subnasale": (55,),
    # lips, each line from the corner in to the midline (the corners are the upper line's)
    "right_lip_upper_outer": (87, 88, 89),
    "left_lip_upper_outer": (93, 92, 91),
    "lip_upper_outer_mid": (90,),
    "right_lip_upper_inner": (94, 95),
    "left_lip_upper_inner": (98, 97),
    "lip_upper_inner_mid": (96,),
    "right_lip_lower_inner": (99, 100),
    "left_lip_lower_inner": (103, 102),
    "lip_lower_inner_mid": (101,),
    "right_lip_lower_outer": (104, 105),
    "left_lip_lower_outer": (108, 107),
    "lip_lower_outer_mid": (106,),
    # the face's outline from the temple (beside the eye) down to the chin
    "right_outline": (109, 185, 110, 186, 111, 125, 126, 127, 128),
    "left_outline": (112, 187, 113, 188, 114, 133, 132, 131, 130),
    "chin": (129,),
}

# facers.fit.keypoints' names for the template points it uses (FRONT_POINTS).
_KEYPOINT_NAMES = {
    22: "right_eye_inner",
    18: "right_eye_outer",
    23: "left_eye_inner",
    27: "left_eye_outer",
    87: "right_mouth",
    93: "left_mouth",
    55: "nose_tip",
    129: "chin",
}


def _point_names() -> dict[str, int]:
    out: dict[str, int] = {}
    for contour, ids in _CONTOUR_INDICES.items():
        for k, i in enumerate(ids):
            name = _KEYPOINT_NAMES.get(i, contour if len(ids) == 1 else f"{contour}_{k}")
            out[name] = i
    return out


#: Point name → FRL template index, in the detector's order.
POINTS: Mapping[str, int] = _point_names()
_NAMES = tuple(POINTS)
_INDEX = {n: k for k, n in enumerate(_NAMES)}
_TEM = np.array([POINTS[n] for n in _NAMES], np.int64)

#: Contour name → its point names in order (see :data:`POINTS`).
CONTOURS: Mapping[str, tuple[str, ...]] = {
    c: tuple(n for n in _NAMES if POINTS[n] in ids) for c, ids in _CONTOUR_INDICES.items()
}


def _mirror_name(name: str) -> str:
    if name.startswith("right_"):
        return "left_" + name[len("right_") :]
    if name.startswith("left_"):
        return "right_" + name[len("left_") :]
    return name


# Index permutation of a horizontally mirrored shape.
_MIRROR = np.array([_INDEX[_mirror_name(n)] for n in _NAMES], np.int64)
_PUPILS = (_INDEX["right_pupil"], _INDEX["left_pupil"])


#: Turns of the photo (degrees, counter-clockwise as OpenCV's) tried when the face cascade
#: finds no face in it: it finds few faces rolled by 20° or more (13 of 25 FRLL photos at 20°,
#: none at 30°), and the stages follow a start within about 10° of the face's roll.
ROLL_TRIES = (20.0, -20.0, 40.0, -40.0)

#: A face found rolled by more than this (degrees) is detected again from a start turned as
#: the first result (FRLL's rolls lie within ±4.5°).
ROLL_RESTART_DEG = 6.0
