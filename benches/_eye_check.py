"""The three-quarter views' placement judged by the eyes (``eval_novel_view.py --check-eyes``).

An independent check of :func:`facers.evaluate.evaluate_three_quarter`'s alignment: OpenCV's
Haar eye cascade (``haarcascade_eye.xml``, shipped with OpenCV) finds eyes in the photo, and
each of the aligned render's eyes (the centre of its two corners, through the aligned camera)
is measured to the nearest detection of a plausible size (half to three times the eye's width
in the render) within :data:`EYE_SEARCH` head heights; an eye without one is not counted. The
cascade's boxes are centred on the eye to about a fiftieth of the head height: the figure tells
a placement on the eyes from one a tenth of the head height off them, not finer."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np

#: How far (head heights) a detection may lie from the render's eye to count as that eye.
EYE_SEARCH = 0.15
_CORNERS = (("eye_outer_L", "eye_inner_L"), ("eye_outer_R", "eye_inner_R"))
_CASCADE: Any = None


def _cascade() -> Any:
    global _CASCADE
    if _CASCADE is None:
        path = Path(cv2.data.haarcascades) / "haarcascade_eye.xml"
        cascade = cv2.CascadeClassifier(str(path))
        if cascade.empty():
            raise RuntimeError(f"{path}: OpenCV's eye cascade could not be read")
        _CASCADE = cascade
    return _CASCADE


def detect_eyes(photo: np.ndarray) -> list[tuple[float, float, float]]:
    """The photo's (H, W, 3) uint8 RGB eye detections: (column, row, box width), pixels."""
    grey = cv2.equalizeHist(cv2.cvtColor(photo, cv2.COLOR_RGB2GRAY))
    boxes = _cascade().detectMultiScale(grey, 1.05, 5, minSize=(30, 30), maxSize=(220, 220))
    return [(x + w / 2, y + h / 2, float(w)) for x, y, w, h in boxes]


def eye_placement(face: Any, cmp: Any, photo: np.ndarray) -> list[float | None]:
    """Per eye (left, right): the distance, a fraction of the head height, from the aligned
    render's eye (``cmp``: a :class:`facers.evaluate.ViewComparison`) to the photo's nearest
    eye detection, or None where none is near (module docstring)."""
    hh = float(cmp.head_height)
    v = np.asarray(face.vertices, np.float64)
    found = detect_eyes(photo)
    out: list[float | None] = []
    for a, b in _CORNERS:
        px = cmp.camera.project(v[[face.landmarks[a], face.landmarks[b]]])
        centre, width = px.mean(axis=0), float(np.hypot(*(px[0] - px[1])))
        best = math.inf
        for x, y, w in found:
            if 0.5 * width <= w <= 3.0 * max(width, 0.05 * hh):
                best = min(best, math.hypot(x - centre[0], y - centre[1]) / hh)
        out.append(best if best < EYE_SEARCH else None)
    return out
