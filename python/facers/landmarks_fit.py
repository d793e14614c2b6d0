"""The learned landmark detector in the fit: :class:`LearnedDetector`, a
:class:`facers.fit.keypoints.KeypointDetector` whose front view is :mod:`facers.landmarks`' model.

Use it as ``detector=LearnedDetector()`` (API: :func:`facers.fit.customize`, :class:`facers.Fit`,
``FitOptions(keypoints=KeypointOptions(detector=...))``) or ``--detector learned`` (``facers
fit``, a batch fit job's ``"detector": "learned"``). The model is read on first use, so
importing this module (the fit's options do) costs nothing.

What it changes, measured by ``benches/eval_landmarks_fit.py`` with 5-fold cross-validation over
FRLL-50's people (each person fitted with a model trained without them): see
:mod:`facers.landmarks` for the figures.
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .fit.front_keypoints import face_box
from .fit.heuristic import HeuristicDetector
from .fit.keypoints import Keypoints, Point
from .fit.photos import NoFaceError, Photo

if TYPE_CHECKING:
    from .landmarks import LandmarkDetector

__all__ = ["DEFAULT_MODEL", "FIT_POINTS", "LearnedDetector"]

#: The shipped model, trained on all 50 people of FRLL's 50-subject set.
DEFAULT_MODEL = Path(__file__).with_name("data") / "frl_landmarks.npz"

#: The front keypoints the learned detector gives the fit (:data:`facers.fit.keypoints.
#: FRONT_POINTS` that are template points); the skull top and the cheeks are the heuristic
#: detector's, derived from these.
FIT_POINTS = (
    "right_eye_outer",
    "right_eye_inner",
    "left_eye_inner",
    "left_eye_outer",
    "right_mouth",
    "left_mouth",
    "nose_tip",
    "chin",
)

#: The cheeks read off the predicted outline (``cheeks=True``).
CHEEKS = ("right_cheek", "left_cheek")

#: The models read from files, by path, with their digests (read once per process).
_LOADED: dict[Path, tuple[LandmarkDetector, str]] = {}
_LOAD_LOCK = threading.Lock()


class LearnedDetector(HeuristicDetector):
    """The fit's keypoint detector with the learned front view.

    The front photo's :data:`FIT_POINTS` come from a :class:`facers.landmarks.LandmarkDetector`
    (by default the shipped model, read on first use and shared), with source ``"learned"``
    (eq. 3 smooths them with ``smoothing["learned_keypoints"]``); the user's points win, and the
    skull top and the cheeks are then derived from them by the heuristic detector as from user
    points. The profiles are the heuristic detector's. A front photo in which the learned
    detector finds no face is left to the heuristic detector (which then raises its own clear
    error, or uses the user's eye corners).

    Parameters
    ----------
    model : LandmarkDetector or path, optional
        The model (default :data:`DEFAULT_MODEL`). A path is read on first use.
    cheeks : bool
        Also the cheeks, from the predicted outline (:func:`facers.landmarks.cheeks`).
    """

    def __init__(
        self, model: LandmarkDetector | str | os.PathLike[str] | None = None, *,
        cheeks: bool = False,
    ) -> None:  # fmt: skip
        self.cheeks = cheeks
        given = model is not None and not isinstance(model, (str, os.PathLike))
        self._model: LandmarkDetector | None = model if given else None  # type: ignore[assignment]
        self._path = None if given else Path(model or DEFAULT_MODEL)  # type: ignore[arg-type]
        self._digest: str | None = None

    @property
    def model(self) -> LandmarkDetector:
        """The landmark model (read on first use; raises
        :class:`facers.landmarks.LandmarkModelError`)."""
        if self._model is None:
            from .landmarks import LandmarkDetector

            assert self._path is not None
            key = self._path.resolve()
            with _LOAD_LOCK:  # (a thread reading it ahead: the others wait for it)
                if key not in _LOADED:
                    model = LandmarkDetector.load(key)
                    _LOADED[key] = (model, model.digest)
                self._model, self._digest = _LOADED[key]
        return self._model

    def preload(self, photo: Photo | None = None) -> None:
        """Read the model now (and, given a front ``photo``, find its points: cached with the
        photo, :meth:`front_points`), e.g. in a thread while the photos are examined; what
        fails is left for the fit to raise."""
        with contextlib.suppress(Exception):
            self.model  # noqa: B018
            if photo is not None:
                self.front_points(photo)

    def detect(self, photo: Photo, view: str, user: Mapping[str, Point]) -> Keypoints:
        """The keypoints of ``view`` in ``photo`` (class docstring)."""
        if view != "front":
            return super().detect(photo, view, user)
        found = self.front_points(photo)
        if found is None:
            return super().detect(photo, view, user)
        h, w = photo.shape
        learned = {
            n: (min(max(found[n][0], 0.0), w - 1.0), min(max(found[n][1], 0.0), h - 1.0))
            for n in FIT_POINTS + (CHEEKS if self.cheeks else ())
            if n not in user and n in found
        }
        kp = super().detect(photo, view, {**learned, **user})
        source = {n: ("learned" if n in learned else s) for n, s in kp.source.items()}
        return Keypoints(view, kp.points, source, kp.confidence, kp.silhouette_top,
                         _outline(found, w, h))  # fmt: skip

    def front_points(self, photo: Photo) -> Mapping[str, Point] | None:
        """The model's points in the front ``photo`` (cached with the photo), None where it
        finds no face."""
        model = self.model
        if self._digest is None:
            self._digest = model.digest

        def points(_: Any) -> Mapping[str, Point]:
            # model.detect(photo.image), from the grey levels and face box the fit has cached
            return model._named(model._detect_found(photo.gray, face_box(photo)))

        try:
            return photo.derived(f"landmarks:{self._digest}", points)
        except NoFaceError:
            return None

    def __getstate__(self) -> dict[str, Any]:
        # a worker reads the model again (from its path) rather than receive its arrays
        if self._path is not None:
            return {**self.__dict__, "_model": None, "_digest": None}
        return dict(self.__dict__)

    def __repr__(self) -> str:
        if self._path == DEFAULT_MODEL:
            return "LearnedDetector()"
        if self._path is not None:
            return f"LearnedDetector({str(self._path)!r})"
        return f"LearnedDetector(<model {self.model.digest[:12]}>)"


def _outline(found: Mapping[str, Point], w: int, h: int) -> dict[str, tuple[Point, ...]]:
    """The face's outline per side (:attr:`facers.fit.keypoints.Keypoints.outline`) from the
    model's points, clipped to the image; a side the points lack is left out."""
    from .landmarks import CONTOURS

    out = {}
    for side in ("right", "left"):
        names = CONTOURS[f"{side}_outline"]
        if all(n in found for n in names):
            out[side] = tuple(
                (min(max(found[n][0], 0.0), w - 1.0), min(max(found[n][1], 0.0), h - 1.0))
                for n in names
            )
    return out
