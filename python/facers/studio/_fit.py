"""Everything the studio takes from facers' fit, in one place, and the fitter of one face.

The studio fits with the library's staged fit (:class:`facers.Fit`): one Fit per face of the
library, kept for as long as the studio runs, so that a dragged keypoint re-runs only the
stages downstream of it (:meth:`facers.Fit.set_keypoint`). A face the studio fitted has the Fit
of its photos; a loaded ``.face`` gets one of its own (normalized) photos when it is first
edited (:func:`facers.fit.fit_of_face`, which says what a ``.face`` cannot give back).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Mapping
from typing import Any

from numpy.typing import NDArray

from ..face import Face
from ..facefile import load
from ..fit import Fit, Residual, fit_of_face, residuals
from ..fit.keypoints import landmark_table, load_keypoints, point_names
from ..fit.photos import Photo, load_photo
from ..fit.report import keypoints_of
from ..overlay import contour_lines, is_doubtful
from ..projection import PHOTO_VIEWS as VIEWS
from ..projection import Similarity
from ..texture import photo_camera

__all__ = [
    "VIEWS",
    "Face",
    "Fitter",
    "Photo",
    "Residual",
    "Similarity",
    "contour_lines",
    "is_doubtful",
    "keypoints_of",
    "landmark_table",
    "load",
    "load_keypoints",
    "load_photo",
    "photo_camera",
    "point_names",
    "residuals",
]

#: User keypoints as the studio keeps them: view -> name -> [col, row] in the Fit's photos.
UserPoints = Mapping[str, Mapping[str, Any]]


class Fitter:
    """The :class:`facers.Fit` of one face's photos, made when first needed.

    Parameters
    ----------
    make : callable
        Makes the Fit (``Fit(front, left, right)``, or :func:`facers.fit.fit_of_face`).

    The Fit's methods hold its own lock; :meth:`mesh` and :meth:`face` are called from worker
    threads, one fit at a time (:attr:`facers.studio.session.Session.fit_lock`).
    """

    def __init__(self, make: Callable[[], Fit]) -> None:
        self._make = make
        self._fit: Fit | None = None
        self._lock = threading.Lock()

    @classmethod
    def of_photos(cls, photos: Mapping[str, NDArray[Any]]) -> Fitter:
        """The fitter of three photos (front, left, right), as given."""
        p = dict(photos)
        return cls(lambda: Fit(p["front"], p["left"], p["right"]))

    @classmethod
    def of_face(cls, face: Face) -> Fitter:
        """The fitter of a loaded face's own photos (:func:`facers.fit.fit_of_face`)."""
        return cls(lambda: fit_of_face(face))

    @property
    def made(self) -> bool:
        """Whether the Fit exists yet."""
        return self._fit is not None

    @property
    def fit(self) -> Fit:
        """The Fit (made on first use)."""
        with self._lock:
            if self._fit is None:
                self._fit = self._make()
            return self._fit

    def edit(self, user: UserPoints) -> list[str]:
        """Make the Fit's user keypoints ``user``, one :meth:`facers.Fit.set_keypoint` per
        changed point; returns the stages the next run computes."""
        fit = self.fit
        have = fit.keypoints
        for view in VIEWS:
            want = {k: (float(p[0]), float(p[1])) for k, p in (user.get(view) or {}).items()}
            for name in sorted(set(have[view]) | set(want)):
                if name not in want:
                    fit.set_keypoint(view, name, None)
                elif have[view].get(name) != want[name]:
                    fit.set_keypoint(view, name, want[name])
        return fit.stale()

    def mesh(self, user: UserPoints) -> Face:
        """The fitted face with the user's keypoints ``user``, before its texture (the stages
        up to ``face``)."""
        self.edit(user)
        return self.fit.result("face")  # type: ignore[no-any-return]

    def face(self, user: UserPoints) -> Face:
        """The fitted, textured face with the user's keypoints ``user``."""
        self.edit(user)
        return self.fit.run()

    def timings(self) -> dict[str, float]:
        """Seconds of each stage when it last ran."""
        return self.fit.timings if self.made else {}
