"""Stage 2 of the fit: keypoints (SPEC §1.1), found in each photo and checked across them.

The keypoints of a view are named points in its **original** photo's pixels, ``(col, row)``
(:data:`FRONT_POINTS`, :data:`SIDE_POINTS`), each with its source (:class:`Keypoints`). They
come from a **detector** (:class:`KeypointDetector`: any object with
``detect(photo, view, user) -> Keypoints``; in the fit by default
:class:`facers.landmarks_fit.LearnedDetector`, the shipped landmark model for the front photo,
else :class:`facers.fit.heuristic.HeuristicDetector`, the image-processing detector of
:mod:`facers.fit.front_keypoints` and :mod:`facers.fit.side_keypoints`, which the learned one
uses for the profiles), with the user's points given in place of detected ones.

:func:`find_keypoints` is the stage: the photos' orientation checked first
(:func:`facers.fit.orientation.orient`: a profile given as the front, left and right swapped, a
side mirrored are refused with an :class:`facers.fit.orientation.OrientationError`, or, with
``fix_orientation``, each photo used for the view it shows), each view detected
(:func:`detect_view`), then the views are checked against each other:

- the detector's own cross-view checks (``detector.reconcile``, if it has one: the heuristic
  looks for a profile's eye corner again when the two profiles disagree);
- the profiles' head tops are placed as the front's (:func:`side_tops_from_front`): the
  silhouette's highest point and the chin are the same points of the head from every side.

User keypoints
--------------
Any keypoint can be given by the user, as a dict or a JSON file of this form (original photo
pixels, ``[col, row]``; any subset of views and names)::

    {
      "front": {"head_top": [690, 232], "chin": [652, 966]},
      "left": {"head_top": [700, 276], "back_of_head": [1030, 545]},
      "right": {}
    }

A user keypoint replaces the automatic one before the dependent ones are derived from it (e.g.
a corrected chin moves the anthropometric skull top). Unknown views or names, values that are
not two finite numbers and points outside the image raise :class:`KeypointsError`. If a view's
points are all given, no detection runs on it. Points of a photo that is rearranged
(``fix_orientation``) are given for the photo as passed; they move (and are mirrored) with it.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Protocol, runtime_checkable

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..projection import PHOTO_VIEWS, SIDE_VIEWS, check_view
from .photos import NoFaceError, Photo, Photos, UnreadableImageError, as_photo

if TYPE_CHECKING:
    from .options import KeypointOptions
    from .orientation import Orientation, Oriented

__all__ = [
    "FRONT_LANDMARKS",
    "FRONT_POINTS",
    "SIDE_POINTS",
    "SOURCES",
    "Detected",
    "KeypointDetector",
    "Keypoints",
    "KeypointsError",
    "OrientationWarning",
    "Point",
    "detect_keypoints",
    "detect_view",
    "find_keypoints",
    "landmark_table",
    "load_keypoints",
    "point_names",
    "side_tops_from_front",
]

#: A point in pixels: (col, row).
Point = tuple[float, float]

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


class KeypointsError(InputError):
    """User keypoints are malformed: an unknown view or name, or a point outside the image."""


class OrientationWarning(UserWarning):
    """``fix_orientation=True`` rearranged the photos: a side photo was mirrored, left and right
    were swapped, or a photo was used for the view it shows rather than its name
    (:mod:`facers.fit.orientation`)."""


#: How a keypoint was obtained (:attr:`Keypoints.source`): ``"user"`` (given), ``"detected"``,
#: ``"learned"`` (a learned detector's, :class:`facers.landmarks.LearnedDetector`),
#: ``"silhouette"`` (a point of the photo's outline), ``"anthropometric"`` (facial proportions
#: where the silhouette is hair), ``"estimated"`` (proportions after a failed detection),
#: ``"front"`` (a profile's head top from the front's, which the user gave).
SOURCES = ("user", "detected", "learned", "silhouette", "anthropometric", "estimated", "front")
#: The sources that are facial proportions, not a measurement of this photo.
FROM_PROPORTIONS = frozenset({"anthropometric", "estimated"})


def point_names(view: str) -> tuple[str, ...]:
    """The keypoint names of ``view`` (:data:`FRONT_POINTS` or :data:`SIDE_POINTS`)."""
    return FRONT_POINTS if check_view(view) == "front" else SIDE_POINTS


@dataclass(frozen=True)
class Keypoints:
    """The keypoints of one view in the original photo's pixels.

    Attributes
    ----------
    view : str
        ``"front"``, ``"left"`` or ``"right"``.
    points : mapping of str to (float, float)
        ``name -> (col, row)``; names from :data:`FRONT_POINTS` or :data:`SIDE_POINTS`.
    source : mapping of str to str
        ``name -> "user" | "detected" | "learned" | "silhouette" | "anthropometric" |
        "estimated" | "front"`` (:data:`SOURCES`): how each point was obtained; a point
        without one is ``"detected"``.
    confidence : mapping of str to float
        A detector's confidence in [0, 1] per point, where it gives one (the heuristic
        detector gives none).
    silhouette_top : (float, float) or None
        The silhouette's highest point (hair included; None when the detector gives none):
        the same point of the head seen from any side, so :func:`facers.fit.normalize.
        normalize` compares the views' heights by it.
    outline : mapping of str to tuple of (float, float)
        The face's outline (the skin's edge, not the silhouette's: hair beside the cheeks
        is outside it) per side of the subject, ``"right"`` and ``"left"``, each from the
        temple beside the eye down to the chin, as a detector that predicts it gives it (the
        learned front detector; empty otherwise). The silhouette matching
        (:func:`facers.fit.silhouettes.match_view`) takes the jaw's width from it where the
        silhouette beside the jaw is hair.
    """

    view: str
    points: Mapping[str, Point]
    source: Mapping[str, str] = field(default_factory=dict)
    confidence: Mapping[str, float] = field(default_factory=dict)
    silhouette_top: Point | None = None
    outline: Mapping[str, tuple[Point, ...]] = field(default_factory=dict)

    def __post_init__(self) -> None:
        pts = {k: (float(p[0]), float(p[1])) for k, p in self.points.items()}
        object.__setattr__(self, "points", MappingProxyType(pts))
        line = {k: tuple((float(p[0]), float(p[1])) for p in v) for k, v in self.outline.items()}
        object.__setattr__(self, "outline", MappingProxyType(line))
        object.__setattr__(self, "source", MappingProxyType(dict(self.source)))
        object.__setattr__(self, "confidence", MappingProxyType(dict(self.confidence)))

    def __getitem__(self, name: str) -> Point:
        return self.points[name]

    def array(self, names: tuple[str, ...] | None = None) -> NDArray[np.float64]:
        """The points as an ``(n, 2)`` float64 array of (col, row), in ``names`` order."""
        keys = names if names is not None else tuple(self.points)
        return np.array([self.points[k] for k in keys], dtype=np.float64).reshape(-1, 2)

    def to_dict(self) -> dict[str, list[float]]:
        """``{name: [col, row]}``, the JSON override format of one view."""
        return {k: [float(v[0]), float(v[1])] for k, v in self.points.items()}

    def from_proportions(self, name: str) -> bool:
        """Whether ``name`` comes from facial proportions (:data:`FROM_PROPORTIONS`)."""
        return self.source.get(name) in FROM_PROPORTIONS

    @property
    def token(self) -> tuple[Any, ...]:
        """What these keypoints are, for cache keys."""
        return (self.view, tuple(self.points.items()), tuple(self.source.items()),
                tuple(self.confidence.items()), self.silhouette_top,
                tuple(self.outline.items()))  # fmt: skip


def check_point(value: Any, where: str, shape: tuple[int, int]) -> tuple[float, float]:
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
    views and names; coordinates are checked against each image in :func:`detect_view`.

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
        if view not in PHOTO_VIEWS:
            raise KeypointsError(
                f"{label}: unknown view {view!r}; expected one of {', '.join(PHOTO_VIEWS)}"
            )
        if not isinstance(pts, Mapping):
            raise KeypointsError(f"{label}: {view}: expected an object {{name: [col, row]}}")
        for key in pts:
            if key not in point_names(view):
                raise KeypointsError(
                    f"{label}: {view}: unknown keypoint {key!r}; expected one of "
                    f"{', '.join(point_names(view))}"
                )
        out[view] = dict(pts)
    return out


def smooth1(x: NDArray[np.float64], sigma: float) -> NDArray[np.float64]:
    """A 1-D profile smoothed by a Gaussian of ``sigma`` samples (at least 0.5): exactly
    ``scipy.ndimage.gaussian_filter1d(x, sigma, mode="nearest")`` (the same kernel, radius
    4σ, the edge samples repeated, the same sums in the same order and the input's dtype),
    without importing ``scipy.ndimage`` (0.1–0.2 s, before the photos' examination can
    start)."""
    a = np.asarray(x)
    sigma = max(0.5, sigma)  # a numpy scalar stays one: scipy's kernel is computed in its type
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "fiu":
        from scipy.ndimage import gaussian_filter1d

        return np.asarray(gaussian_filter1d(a, sigma, mode="nearest"))
    r = int(4.0 * float(sigma) + 0.5)
    k = np.arange(-r, r + 1)
    w = np.exp(-0.5 / (sigma * sigma) * k**2)
    w = np.asarray(w / w.sum(), np.float64)
    n = len(a)
    p = np.pad(a.astype(np.float64), r, mode="edge")
    # scipy's correlate1d of a symmetric kernel: the centre, then the pairs from the outside in
    out = p[r : r + n] * w[r]
    for j in range(r, 0, -1):
        out += (p[r - j : r - j + n] + p[r + j : r + j + n]) * w[r - j]
    return np.asarray(out.astype(a.dtype, copy=False))


def median1(x: NDArray[np.float64], size: int) -> NDArray[np.float64]:
    """A 1-D profile's running median over ``size`` samples: exactly
    ``scipy.ndimage.median_filter(x, size, mode="nearest")`` (the same window, the edge samples
    repeated, the element of rank ``size // 2`` of each window, the input's dtype), without
    importing ``scipy.ndimage`` (0.2 s of CPU per fit, most of it its array-API wrappers parsing
    docstrings)."""
    a = np.asarray(x)
    if a.ndim != 1 or a.size == 0 or a.dtype.kind not in "fiu" or size < 1:
        from scipy.ndimage import median_filter

        return np.asarray(median_filter(a, size=size, mode="nearest"))
    before = size // 2  # scipy's window with origin 0: size // 2 samples before the centre
    p = np.pad(a, (before, size - 1 - before), mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(p, size)
    return np.asarray(np.sort(windows, axis=1)[:, size // 2])


class PointCollector:
    """Collects a detector's points, letting the user's replace the automatic ones as they are
    made (so the points derived from them follow the user's)."""

    def __init__(self, view: str, user: Mapping[str, Point]) -> None:
        self.view = view
        self.user = dict(user)
        self.points: dict[str, Point] = {}
        self.source: dict[str, str] = {}

    def set(self, name: str, value: Point, source: str = "detected") -> Point:
        """Record ``name`` (the user's point instead, if given); returns the point kept."""
        if name in self.user:
            value, source = self.user[name], "user"
        self.points[name] = (float(value[0]), float(value[1]))
        self.source[name] = source
        return self.points[name]

    def keypoints(self, silhouette_top: Point | None = None) -> Keypoints:
        return Keypoints(self.view, dict(self.points), dict(self.source), {}, silhouette_top)


# --------------------------------------------------------------------------------------------
# Keypoints and the head's landmarks


# Keypoint name (normalize) → landmark name (head), per view kind. The front ``nose_tip`` keypoint
# is the bottom of the nose at the nostrils (FRL's convention): the subnasale.
FRONT_LANDMARKS = {
    "head_top": "head_top",
    "chin": "chin",
    "right_eye_outer": "eye_outer_R",
    "right_eye_inner": "eye_inner_R",
    "left_eye_inner": "eye_inner_L",
    "left_eye_outer": "eye_outer_L",
    "right_mouth": "mouth_corner_R",
    "left_mouth": "mouth_corner_L",
    "nose_tip": "subnasale",
}


SIDE_LANDMARKS = {
    "head_top": "head_top",
    "chin": "chin",
    "nose_tip": "nose_tip",
    "back_of_head": "back_of_head",
}


# A profile's ``eye_corner`` is the outer corner of the eye it shows: the subject's own side.
SIDE_EYE = {"left": "eye_outer_L", "right": "eye_outer_R"}


# Components of a keypoint that locate its landmark: the skull top and back of the head are the
# silhouette's extreme row / column only (their other coordinate slides along a flat contour).
ONLY_ROW = {"head_top"}


ONLY_COL = {"back_of_head"}


def landmark_table(view: str) -> dict[str, str]:
    """Keypoint name → the generic head's landmark it locates, in ``view``."""
    if view == "front":
        return dict(FRONT_LANDMARKS)
    return {**SIDE_LANDMARKS, "eye_corner": SIDE_EYE[view]}


# --------------------------------------------------------------------------------------------
# Detectors


@runtime_checkable
class KeypointDetector(Protocol):
    """What finds the keypoints of one photo: the seam for other detectors (a learned landmark
    model, say).

    ``detect(photo, view, user)`` returns the :class:`Keypoints` of ``view`` in ``photo``
    (``photo.image`` is the (H, W, 3) uint8 RGB image; :meth:`facers.fit.photos.Photo.derived`
    caches what the detector derives from it across re-fits), with every name of
    :func:`point_names` (``view``); ``user`` holds the user's points (checked, inside the
    image) for the detector to keep (source ``"user"``) and, if it can, to derive the others
    from. A detector may give ``confidence`` per point and may define
    ``reconcile(photos, keypoints) -> dict`` to check the views against each other (the
    heuristic's profile eye corners). To replace the front view's detector only, subclass
    :class:`facers.fit.heuristic.HeuristicDetector` and override ``detect`` for
    ``view == "front"``.

    A detector is an option of the keypoint stage (``FitOptions(keypoints=KeypointOptions(
    detector=...))`` or ``facers.customize(..., detector=...)``); the fit caches its results by
    the photo's content, the user's points and the detector object itself.
    """

    def detect(self, photo: Photo, view: str, user: Mapping[str, Point]) -> Keypoints:
        """The keypoints of ``view`` in ``photo`` (see the class docstring)."""
        ...


def _check_user(
    view: str, user: Mapping[str, Any] | None, shape: tuple[int, int]
) -> dict[str, Point]:
    names = point_names(view)
    checked: dict[str, Point] = {}
    for key, value in (user or {}).items():
        if key not in names:
            raise KeypointsError(
                f"keypoints: {view}: unknown keypoint {key!r}; expected one of {', '.join(names)}"
            )
        checked[key] = check_point(value, f"keypoints: {view}: {key}", shape)
    return checked


def detect_view(
    detector: KeypointDetector, photo: Photo, view: str, user: Mapping[str, Any] | None = None
) -> Keypoints:
    """The keypoints of one view: the user's points checked, the rest from ``detector`` (none
    runs when the user gave every point), every name present, the user's points kept.

    Raises
    ------
    NoFaceError
        The detector found no face or head, and the user did not give every point.
    KeypointsError
        A user point has an unknown name or lies outside the image; the detector left a point
        out.
    """
    names = point_names(view)
    checked = _check_user(view, user, photo.shape)
    if all(n in checked for n in names):
        return Keypoints(view, {n: checked[n] for n in names}, dict.fromkeys(names, "user"))
    try:
        kp = detector.detect(photo, view, checked)
    except NoFaceError as exc:
        missing = [n for n in names if n not in checked]
        raise NoFaceError(
            f"{view}: {exc}; points not given by the user: {', '.join(missing)}"
        ) from None
    absent = [n for n in names if n not in kp.points]
    if absent:
        raise KeypointsError(
            f"{view}: the keypoint detector {type(detector).__name__} gave no {', '.join(absent)}"
        )
    if any(kp.points[k] != p or kp.source.get(k) != "user" for k, p in checked.items()):
        # the user's points win whatever the detector made of them
        points = {**kp.points, **checked}
        kp = Keypoints(view, points, {**kp.source, **dict.fromkeys(checked, "user")},
                       kp.confidence, kp.silhouette_top, kp.outline)  # fmt: skip
    return kp


def detect_keypoints(
    image: NDArray[np.uint8] | str | os.PathLike[str] | Photo,
    view: str,
    user: Mapping[str, Any] | None = None,
    detector: KeypointDetector | None = None,
) -> Keypoints:
    """Keypoints of one photo, ``(col, row)`` in its pixels (:func:`detect_view` with the
    default :class:`facers.fit.heuristic.HeuristicDetector` unless ``detector`` is given).

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB array, path or Photo
    view : {"front", "left", "right"}
    user : dict of name -> [col, row], optional
        Points that replace the automatic ones (checked: known names, inside the image).
    detector : KeypointDetector, optional

    Raises
    ------
    NoFaceError
        No face (front) or head silhouette (side) was found and the user did not give every point.
    KeypointsError
        A user point has an unknown name or lies outside the image.
    """
    check_view(view)
    if detector is None:
        from .heuristic import HeuristicDetector

        detector = HeuristicDetector()
    return detect_view(detector, as_photo(image, view), view, user)


# --------------------------------------------------------------------------------------------
# The stage: the views checked against each other


@dataclass(frozen=True)
class Detected:
    """Stage 2's result.

    Attributes
    ----------
    photos : Photos
        The photos as the fit uses them: as passed, or rearranged (``orientation``,
        :mod:`facers.fit.orientation`).
    keypoints : mapping of view -> Keypoints
        In the pixels of ``photos``.
    orientation : facers.fit.orientation.Orientation
        What each photo given was seen to show and which view it was used as.
    """

    photos: Photos
    keypoints: Mapping[str, Keypoints]
    orientation: Orientation

    def __post_init__(self) -> None:
        object.__setattr__(self, "keypoints", MappingProxyType(dict(self.keypoints)))


def find_keypoints(
    photos: Photos,
    user: Mapping[str, Mapping[str, Any]],
    options: KeypointOptions,
    detected: Mapping[str, Keypoints] | None = None,
    oriented: Oriented | None = None,
) -> Detected:
    """Stage 2 (module docstring): the photos' orientation checked (``oriented``, when the
    caller has it: :func:`facers.fit.orientation.orient`, which refuses photos that are not the
    views they are given as unless ``options.fix_orientation``), every view's keypoints
    (``detected``, when the caller has them: :func:`detect_view` of each photo as oriented with
    its user points), the views reconciled, the profiles' head tops placed as the front's
    (:func:`side_tops_from_front`). ``user``: the user's points by the argument they were
    given for; with ``oriented``, by the view of each photo as used
    (:meth:`~facers.fit.orientation.Oriented.points`).
    """
    if oriented is None:
        from .orientation import orient

        checked = {v: _check_user(v, user.get(v), photos[v].shape) for v in PHOTO_VIEWS}
        oriented = orient(photos, checked, options.fix_orientation)
        user = oriented.points(checked)
    photos = oriented.photos
    detector = options.detector
    kps = dict(detected) if detected is not None else {
        v: detect_view(detector, photos[v], v, user.get(v)) for v in PHOTO_VIEWS
    }  # fmt: skip
    reconcile = getattr(detector, "reconcile", None)
    if callable(reconcile):
        kps.update(reconcile(photos, kps))
    kps = side_tops_from_front(photos, kps)
    return Detected(photos, kps, oriented.orientation)


def eye_row(kp: Keypoints) -> float:
    """The eye corners' row: the mean of the front's four, a profile's one."""
    if kp.view == "front":
        names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
        return float(np.mean([kp[n][1] for n in names]))
    return kp["eye_corner"][1]


def side_tops_from_front(photos: Photos, kps: Mapping[str, Keypoints]) -> dict[str, Keypoints]:
    """The profiles with their head top (and back of head, which is bounded by the head's
    height) taken from the front's: at the same fraction of the silhouette's height above the
    chin. The silhouette's highest point is the same point of the head from any side, the chin's
    lowest too, so the skull top found in the front (where the face says whether the silhouette
    above it is skull or hair) lies there in every view; a profile's own estimate, from its
    outer eye corner, differed from it by 5 % of the head's height (median over frll50) and
    its eye corner found on a brow moved it by 15 % (019, 103). Profiles whose head top the user
    gave keep it."""
    from .side_keypoints import side_skull

    front = kps["front"]
    out = dict(kps)
    if front.silhouette_top is None:
        return out
    chin_f = front["chin"][1]
    frac = (chin_f - front["head_top"][1]) / max(chin_f - front.silhouette_top[1], 1.0)
    src = front.source.get("head_top", "detected")
    for v in SIDE_VIEWS:
        kp = kps.get(v)
        if kp is None or kp.silhouette_top is None or kp.source.get("head_top") == "user":
            continue
        chin = kp["chin"][1]
        row = chin - frac * (chin - kp.silhouette_top[1])
        user = {k: p for k, p in kp.points.items() if kp.source.get(k) == "user"}
        P = PointCollector(v, user)
        for k in ("nose_tip", "chin", "eye_corner"):
            P.set(k, kp[k], kp.source[k])
        sign = -1.0 if kp["nose_tip"][0] < kp["eye_corner"][0] else 1.0
        side_src = {"silhouette": "silhouette", "anthropometric": "anthropometric"}.get(
            src, "front"
        )
        side_skull(P, photos[v].mask, sign, row, side_src)
        out[v] = P.keypoints(kp.silhouette_top)
    return out
