"""Stage 4 of the fit: the head's pose in the profile photos (beyond the paper).

People hold their heads pitched differently from the generic head — 4–14° on the FRLL profiles
(the rotation that takes the generic's nose tip, chin and outer eye corner onto the photo's,
the same in both profiles: :func:`side_pitch`). The mean of the two profiles' pitch, when at
least :data:`PITCH_MIN_DEG`, rotates the generic head (rig and all, :func:`pitched`) before the
rest of the fit, so the fitted face keeps the photos' pose and ``render(face, view=...)`` still
shows what each camera saw. Measured on FRLL: the profile line's error 3.7 → 2.8 % of the head
height. Profiles pitched differently from each other (by :data:`PROFILE_LEVEL_MIN_DEG` or more)
are first turned in their planes to the mean pitch (:func:`level_profiles`; the photo's
transform then has an angle).

:func:`pose` is the stage (``PoseOptions.pose=False`` leaves head and photos as they are).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..head import Head, Jaw
from ..projection import SIDE_VIEWS, Similarity
from .keypoints import Keypoints
from .normalize import Normalized
from .photos import Photo, Photos

if TYPE_CHECKING:
    from .options import PoseOptions

__all__ = [
    "PITCH_MIN_DEG",
    "PROFILE_LEVEL_MIN_DEG",
    "Posed",
    "level_profiles",
    "pitched",
    "pose",
    "side_pitch",
]


#: The profile photos' pitch against the generic head's pose (:func:`side_pitch`, the mean of
#: the two views) is applied when it is at least this many degrees: below it is within what
#: the faces' shapes alone give. On the synthetic subjects, whose pose is the generic's, that is
#: up to 2.2° with true keypoints and 3.7° with detected ones (subject 12: a long chin, and a
#: detected chin and eye corner a few pixels off); the FRLL profiles measure 4.4–12.6°.
PITCH_MIN_DEG = 4.0


#: When the two profiles' pitches differ by at least this many degrees, each profile photo is
#: turned in its plane, about its eye corner, to their mean (:func:`level_profiles`): one head
#: pitch cannot match both, and the two halves of the face would follow photos that disagree
#: (a kink down the chin's midline). The three-point estimate differs by up to 0.8° between
#: the synthetic subjects' profiles, which share one pose; the FRLL profiles are 1.3–3.7° apart.
#: Turning them took the FRLL profile line from 1.82 to 1.71 % of the head height; 025's pair,
#: 1.3° apart, fitted worse turned (2.8 → 3.5 % on its right profile) and stays below the bound.
PROFILE_LEVEL_MIN_DEG = 1.5


def side_pitch(head: Head, norm: Normalized, view: str) -> float | None:
    """The head's pitch in one profile photo against the generic head's pose, degrees: the
    rotation about the x axis (positive turns the nose down) that best takes the generic's nose
    tip, chin and outer eye corner onto the photo's (2-D Procrustes in the photo's plane), or
    None without those three keypoints (or with one from proportions)."""
    kp = norm.normalized_keypoints[view]
    names = {"nose_tip": "nose_tip", "chin": "chin", "eye_corner": f"eye_outer_{view[0].upper()}"}
    if any(
        k not in kp.points or kp.source.get(k) in ("anthropometric", "estimated") for k in names
    ):
        return None
    photo = np.array([kp[k] for k in names], np.float64)
    model = head.vertices[[head.landmarks[lm] for lm in names.values()]].astype(np.float64)
    # The model's (y, z) as the view's image axes: left (col, row) ∝ (−z, −y), right (z, −y).
    flat = np.stack([(-1.0 if view == "left" else 1.0) * model[:, 2], -model[:, 1]], axis=1)
    a, b = photo - photo.mean(0), flat - flat.mean(0)
    phi = math.degrees(math.atan2(float(np.sum(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0])),
                                  float(np.sum(a * b))))  # fmt: skip
    # An image rotation by phi is a pitch of −phi in the left photo and +phi in the right one.
    return -phi if view == "left" else phi


def level_profiles(head: Head, norm: Normalized) -> tuple[Normalized, dict[str, float]]:
    """``norm`` with each profile photo turned in its plane about its outer eye corner so that
    both have the mean of their pitches (:func:`side_pitch`), when those differ by at least
    :data:`PROFILE_LEVEL_MIN_DEG`; and the angles turned (``cv2`` convention, degrees)."""
    pitch = {v: side_pitch(head, norm, v) for v in SIDE_VIEWS}
    p_left, p_right = pitch["left"], pitch["right"]
    if p_left is None or p_right is None or abs(p_left - p_right) < PROFILE_LEVEL_MIN_DEG:
        return norm, {}
    mean = 0.5 * (p_left + p_right)
    # An image rotation by +a (counter-clockwise on the screen) raises the left photo's pitch by
    # a and lowers the right one's by a (see _side_pitch).
    angles = {"left": mean - p_left, "right": p_right - mean}
    photos, transforms = dict(norm.photos.items()), dict(norm.transforms)
    nkps = dict(norm.normalized_keypoints)
    for view, angle in angles.items():
        kp = nkps[view]
        cx, cy = kp["eye_corner"]
        turn = Similarity(1.0, 0.0, 0.0, angle)
        tx, ty = np.array([cx, cy]) - turn.apply([[cx, cy]])[0]
        turn = Similarity(1.0, float(tx), float(ty), angle)
        h, w = photos[view].shape
        turned = cv2.warpAffine(
            photos[view].image, turn.matrix, (w, h), flags=cv2.INTER_CUBIC,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        photos[view] = Photo.of(np.ascontiguousarray(turned), copy=False)
        transforms[view] = transforms[view].then(turn)
        moved = turn.apply(kp.array())
        nkps[view] = Keypoints(
            view, {k: (float(q[0]), float(q[1])) for k, q in zip(kp.points, moved, strict=True)},
            dict(kp.source), kp.confidence,
        )  # fmt: skip
    l_z_views = {v: abs(nkps[v]["nose_tip"][0] - nkps[v]["back_of_head"][0]) for v in SIDE_VIEWS}
    levelled = dataclasses.replace(
        norm, photos=Photos(**photos), transforms=transforms, normalized_keypoints=nkps,
        l_z=float(np.mean(list(l_z_views.values()))), l_z_views=l_z_views,
    )  # fmt: skip
    return levelled, angles


def pitched(head: Head, degrees: float) -> Head:
    """The head rotated about the x axis through its bounding-box centre (positive: the nose
    turns down), rig and all."""
    t = math.radians(degrees)
    c, s_ = math.cos(t), math.sin(t)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])
    v = head.vertices.astype(np.float64)
    centre = 0.5 * (v.min(0) + v.max(0))

    def turn(p: Any) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (np.asarray(p, np.float64) - centre) @ rot.T + centre
        return out

    specs = [
        m._replace(skin=tuple(map(float, turn(m.skin))), bone=tuple(map(float, turn(m.bone))))  # type: ignore[arg-type]
        for m in head.muscle_specs
    ]
    return Head(
        turn(v).astype(np.float32), head.triangles, head.feature_lines, head.feature_line_views,
        head.feature_line_closed, head.landmarks, specs,
        Jaw(pivot=turn(head.jaw.pivot), weights=head.jaw.weights),
    )  # fmt: skip


@dataclass(frozen=True)
class Posed:
    """Stage 4's result.

    Attributes
    ----------
    normalized : Normalized
        The normalized photos, the profiles turned to their mean pitch where they differed
        (``turned``).
    head : Head
        The generic head, pitched by ``applied`` degrees.
    measured : float
        The profiles' mean pitch against the generic head (degrees, positive: nose down; 0
        without the keypoints to measure it).
    applied : float
        ``measured`` if the pitch was applied (``pose`` and at least :data:`PITCH_MIN_DEG`),
        else 0.
    turned : mapping of view -> float
        The angle each profile photo was turned by (``cv2`` convention, degrees); empty if
        none was.
    """

    normalized: Normalized
    head: Head
    measured: float
    applied: float
    turned: Mapping[str, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "turned", MappingProxyType(dict(self.turned)))


def pose(normalized: Normalized, head: Head, options: PoseOptions) -> Posed:
    """Stage 4 (module docstring): level the profiles, measure their pitch, pitch the head."""
    levelled: dict[str, float] = {}
    norm = normalized
    if options.pose:
        norm, levelled = level_profiles(head, norm)
    pitches = [p for p in (side_pitch(head, norm, view) for view in SIDE_VIEWS) if p is not None]
    pitch = float(np.mean(pitches)) if pitches else 0.0
    used = options.pose and abs(pitch) >= PITCH_MIN_DEG
    return Posed(norm, pitched(head, pitch) if used else head, pitch, pitch if used else 0.0,
                 levelled)  # fmt: skip
