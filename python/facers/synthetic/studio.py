"""The synthetic studio: the three views, the per-view gains' range, the backdrop, the light
and the cameras that photograph a synthetic subject (:mod:`facers.synthetic`)."""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..render import Camera, Light, view_rotation

F64 = NDArray[np.float64]

#: The three photos, in the order of :attr:`SyntheticSubject.cameras`.
PHOTO_VIEWS: tuple[str, ...] = ("front", "left", "right")

#: Per-view gain range (exposure × white balance, per channel).
GAIN_RANGE = (0.9, 1.1)
#: Plain studio background (before the per-view gain).
BACKGROUND = (226, 228, 231)
#: Studio light: mostly ambient, a soft key light from the camera's upper left and front.
STUDIO_LIGHT = Light(direction=(-0.35, -0.45, -1.0), ambient=0.58, diffuse=0.47)
#: Free border around the head in each photo, as a fraction of the image side.
MARGIN = 0.06


def _cameras(vertices: F64, size: int) -> dict[str, Camera]:
    """Orthographic cameras for the photos, with one shared scale (pixels per model unit)."""
    boxes = {}
    for view in PHOTO_VIEWS:
        rot = view_rotation(view)
        q = vertices @ rot.T
        boxes[view] = (rot, q.min(axis=0), q.max(axis=0))
    extent = max(float(np.max((hi - lo)[:2])) for _, lo, hi in boxes.values())
    focal = (1.0 - 2.0 * MARGIN) * size / extent
    principal = np.array([(size - 1) / 2, (size - 1) / 2])
    out = {}
    for view, (rot, lo, hi) in boxes.items():
        centre = (lo + hi) / 2
        diag = float(np.linalg.norm(hi - lo))
        t = np.array([-centre[0], -centre[1], diag - lo[2]])
        out[view] = Camera(rot, t, focal, principal, size, size, "orthographic")
    return out
