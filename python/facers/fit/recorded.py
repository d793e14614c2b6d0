"""A :class:`facers.Fit` of a fitted face's own photos: editing a loaded ``.face``.

A ``.face`` file keeps the normalized photos (``face.photos``), the projections and the fit
report, with every keypoint and its source; it does not keep the photos as they were given.
:func:`fit_of_face` makes a :class:`Fit` of the normalized photos that starts from the face's
keypoints (:class:`RecordedDetector` replays them, mapped into those photos:
:func:`facers.fit.report.normalized_keypoints`; the user's stay the
user's) so that moving one keypoint re-fits from it, as in a Fit of the original photos.

It does not reconstruct the original fit exactly; what the file lacks:

- the photos as given: the side photos in the file are resampled to the front's size (and
  turned a few degrees to the profiles' mean pitch), so the normalization and the pose stage
  run again on resampled images (scale 1 and no turn, to rounding);
- the options and the generic head of the fit (not in the file: the defaults are used unless
  given here);
- the detector's work on the originals: a view is detected again (by ``detector``, default the
  heuristic) only once the user moves one of its keypoints; until then its recorded keypoints
  stand (so the points derived from the moved one, such as a skull top from facial
  proportions, follow it only in the view it was moved in).

``tests/test_fit_residuals.py`` measures the difference of the unedited re-fit from the loaded
face (a few thousandths of the head's height).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..errors import InputError
from ..face import Face
from ..head import Head
from ..projection import PHOTO_VIEWS, SIDE_VIEWS
from .graph import Fit
from .keypoints import KeypointDetector, Keypoints, Point
from .options import FitOptions
from .photos import Photo, Photos
from .report import normalized_keypoints

__all__ = ["RecordedDetector", "fit_of_face"]


class RecordedDetector:
    """A :class:`facers.fit.keypoints.KeypointDetector` that gives recorded keypoints for the
    views whose user points are the recorded user points, and asks ``inner`` for the others.

    Parameters
    ----------
    recorded : mapping of view -> Keypoints
        Every view's keypoints, in the pixels of the photos the fit is given.
    inner : KeypointDetector, optional
        For a view whose user points differ from the recorded ones (default
        :class:`facers.fit.HeuristicDetector`).
    """

    def __init__(
        self, recorded: Mapping[str, Keypoints], inner: KeypointDetector | None = None
    ) -> None:
        missing = [v for v in PHOTO_VIEWS if v not in recorded]
        if missing:
            raise InputError(f"recorded: no keypoints for {', '.join(missing)}")
        if inner is None:
            from .heuristic import HeuristicDetector

            inner = HeuristicDetector()
        self.recorded = dict(recorded)
        self.inner = inner

    def user_points(self, view: str) -> dict[str, Point]:
        """The recorded keypoints of ``view`` that the user gave."""
        kp = self.recorded[view]
        return {k: p for k, p in kp.points.items() if kp.source.get(k) == "user"}

    def detect(self, photo: Photo, view: str, user: Mapping[str, Point]) -> Keypoints:
        """The recorded keypoints of ``view`` while its user points are the recorded ones, else
        ``inner``'s."""
        if dict(user) == self.user_points(view):
            return self.recorded[view]
        return self.inner.detect(photo, view, user)

    def reconcile(self, photos: Photos, keypoints: Mapping[str, Keypoints]) -> dict[str, Keypoints]:
        """``inner``'s cross-view check once a profile was detected again (recorded profiles
        were checked when they were fitted)."""
        if all(keypoints[v].token == self.recorded[v].token for v in SIDE_VIEWS):
            return {}
        reconcile = getattr(self.inner, "reconcile", None)
        return dict(reconcile(photos, keypoints)) if callable(reconcile) else {}

    def __repr__(self) -> str:
        return f"RecordedDetector(inner={self.inner!r})"


def fit_of_face(
    face: Face,
    *,
    head: Head | None = None,
    options: FitOptions | None = None,
    detector: KeypointDetector | None = None,
    **flat: Any,
) -> Fit:
    """A :class:`Fit` of ``face``'s own photos that starts from its keypoints (module
    docstring).

    Parameters
    ----------
    face : Face
        A fitted face (e.g. :func:`facers.load` of a ``.face``).
    head, options, **flat
        As :class:`Fit` takes them (the file does not say which were used: the defaults).
    detector : KeypointDetector, optional
        Detects a view again once the user moves one of its keypoints (default the heuristic).

    Returns
    -------
    Fit
        Its photos are ``face.photos``: user keypoints (:meth:`Fit.set_keypoint`) are given in
        their pixels.

    Examples
    --------
    >>> fit = fit_of_face(facers.load("person.face"))           # doctest: +SKIP
    >>> fit.set_keypoint("front", "chin", (652.0, 970.0))
    >>> face = fit.run()
    """
    if not isinstance(face, Face):
        raise InputError(f"face: expected a fitted facers.Face, got {type(face).__name__}")
    recorded = normalized_keypoints(face)
    replay = RecordedDetector(recorded, detector)
    user = {v: {k: list(p) for k, p in replay.user_points(v).items()} for v in PHOTO_VIEWS}
    photos = face.photos
    opts = FitOptions.of(options, **flat).replace(detector=replay)
    return Fit(photos["front"], photos["left"], photos["right"], keypoints=user, head=head,
               options=opts)  # fmt: skip
