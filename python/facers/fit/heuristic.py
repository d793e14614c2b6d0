"""The default keypoint detector: image processing, no learned model
(:mod:`facers.fit.front_keypoints`, :mod:`facers.fit.side_keypoints`).

Measured on FRLL (``benches/eval_keypoints.py``): eye corners within 4.6 % of the inter-ocular
distance. What depends on the pixels alone (face and eye boxes, masks, colour conversions) is
cached with the photo, so detecting again after the user moved a point redoes only what
follows from that point.
"""

from __future__ import annotations

from collections.abc import Mapping

from .front_keypoints import detect_front
from .keypoints import Keypoints, Point
from .photos import Photo, Photos
from .side_keypoints import detect_side, disagreeing_eye, redetect_eye

__all__ = ["HeuristicDetector"]


class HeuristicDetector:
    """A :class:`facers.fit.keypoints.KeypointDetector` for all three views.

    ``detect(photo, view, user)``: the front detector or the profile detector (the user's
    points kept, the others derived from them). ``reconcile(photos, keypoints)``: when the two
    profiles' eye corners disagree, the higher one is looked for again about the other's height
    (:func:`facers.fit.side_keypoints.redetect_eye`).

    Subclass it to replace one view's detector (override :meth:`detect`, call ``super()`` for
    the others).
    """

    def detect(self, photo: Photo, view: str, user: Mapping[str, Point]) -> Keypoints:
        """The keypoints of ``view`` in ``photo``."""
        if view == "front":
            return detect_front(photo, user)
        return detect_side(photo, view, user)

    def reconcile(self, photos: Photos, keypoints: Mapping[str, Keypoints]) -> dict[str, Keypoints]:
        """The profiles' keypoints after the eye-corner check (the views it changed only)."""
        return {v: redetect_eye(photos[v], keypoints, v) for v in disagreeing_eye(keypoints)}

    def __repr__(self) -> str:
        return "HeuristicDetector()"
