"""Everything the studio takes from facers' fit, in one place.

The fit's modules are being reorganized into stages (``facers.fit``, with a ``Fit`` that
re-runs only what an edit invalidates); when that lands, this module and :class:`WholeFit` are
what change (ARCHITECTURE.md, "the studio and the staged fit").
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from numpy.typing import NDArray

from ..customize import Face, customize, landmark_table, load
from ..normalize import VIEWS, Similarity, load_keypoints, load_photo, segment_foreground
from ..texture import apply_texture, photo_camera

__all__ = [
    "VIEWS",
    "Face",
    "Similarity",
    "WholeFit",
    "apply_texture",
    "fit_photos",
    "landmark_table",
    "load",
    "load_keypoints",
    "load_photo",
    "photo_camera",
    "segment_foreground",
]


def fit_photos(front: Any, left: Any, right: Any, keypoints: Any = None) -> Face:
    """The studio's fit of three photos: :func:`facers.customize`, then the texture mosaic."""
    return apply_texture(customize(front, left, right, keypoints=keypoints))


class WholeFit:
    """Fits one set of photos again and again with changing user keypoints.

    Phase 1: every call runs the whole fit (:func:`fit_photos`). With the staged fit this
    becomes a ``facers.Fit`` of the photos: ``fit.set_keypoints(user); fit.run()``, which
    re-runs only the stages downstream of the moved keypoints.

    Parameters
    ----------
    photos : mapping of view -> (H, W, 3) uint8
        The photos the keypoints are given in.
    """

    def __init__(self, photos: Mapping[str, NDArray[Any]]) -> None:
        self.photos = dict(photos)

    def __call__(self, user: Mapping[str, Mapping[str, Any]] | None) -> Face:
        """The fit with the user's keypoints ``user`` (view -> name -> [col, row])."""
        p = self.photos
        return fit_photos(p["front"], p["left"], p["right"], dict(user) if user else None)
