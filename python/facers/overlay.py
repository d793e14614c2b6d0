"""The fit drawn on its photos (``facers fit`` writes one per view: ``NAME.front.png`` …).

Colours (a legend in the top-left corner of every overlay says the same):

- green lines: the fitted face's feature lines that are contours in that view;
- red dots: the fitted face's landmarks;
- yellow crosses: the keypoints the fit used (detected, from the silhouette, or yours);
- magenta crosses: keypoints from facial proportions (hair hiding the skull, a failed
  detection) or rejected as too far from their landmark: the ones to check and, if wrong,
  correct with a keypoints JSON (``facers fit --help``).

A keypoint far from its red landmark is one the fit could not follow.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray

from .face import Face
from .fit.keypoints import FROM_PROPORTIONS
from .head import Head
from .projection import check_view

__all__ = ["LEGEND", "contour_lines", "is_doubtful", "overlay"]

# BGR, as OpenCV draws.
_GREEN = (0, 220, 0)
_RED = (0, 0, 255)
_YELLOW = (0, 230, 255)
_MAGENTA = (255, 0, 255)

#: The legend's entries: (mark, BGR colour, text).
LEGEND: tuple[tuple[str, tuple[int, int, int], str], ...] = (
    ("line", _GREEN, "fitted feature lines"),
    ("dot", _RED, "fitted landmarks"),
    ("cross", _YELLOW, "keypoints used"),
    ("cross", _MAGENTA, "keypoints from proportions or rejected"),
)


def contour_lines(face: Head, view: str) -> list[tuple[str, NDArray[np.int64], bool]]:
    """The feature lines drawn in ``view``: ``(name, vertex ids, closed)`` of each line that is a
    contour there (its ``feature_line_views``: the front photo shows the front lines; a profile
    shows the side lines of its own side, ``side_contour`` in both, and the part of a line
    crossing the face's middle, the neck, on its own side of x = 0). A part of a closed line is
    open. What :func:`overlay` draws, the studio draws and :func:`facers.fit.report.residuals`
    measures."""
    check_view(view)
    v = np.asarray(face.vertices)
    kind = "front" if view == "front" else "side"
    out = []
    for name, ids in face.feature_lines.items():
        if kind not in face.feature_line_views[name]:
            continue
        if view != "front" and name != "side_contour":  # the profile is seen by both
            if name.endswith("_R" if view == "left" else "_L"):
                continue
            ids = ids[v[ids, 0] >= 0] if view == "left" else ids[v[ids, 0] < 0]
        if len(ids) < 2:
            continue
        closed = face.feature_line_closed[name] and len(ids) == len(face.feature_lines[name])
        out.append((name, np.asarray(ids, np.int64), bool(closed)))
    return out


def is_doubtful(source: str, rejected: bool) -> bool:
    """Whether a keypoint is drawn as one to check (magenta): taken from facial proportions
    (:data:`facers.fit.keypoints.FROM_PROPORTIONS`) or rejected as too far from its landmark."""
    return rejected or source in FROM_PROPORTIONS


def overlay(face: Face, view: str, photo: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """``photo`` (the **original** photo of ``view``, as the fit saw it) with the fit drawn on
    it (module docstring) and a legend; (H, W, 3) uint8 RGB."""
    img = np.asarray(
        cv2.cvtColor(np.ascontiguousarray(photo[:, :, :3]), cv2.COLOR_RGB2BGR), np.uint8
    )
    thick = max(1, round(img.shape[0] / 500))
    v = face.vertices.astype(np.float64)
    for _name, ids, closed in contour_lines(face, view):
        pts = np.round(face.project(view, v[ids])).astype(np.int32)
        cv2.polylines(img, [pts.reshape(-1, 1, 2)], closed, _GREEN, thick, cv2.LINE_AA)
    lm = np.round(face.project(view, v[list(face.landmarks.values())])).astype(np.int32)
    for c, r in lm:
        cv2.circle(img, (int(c), int(r)), 2 * thick + 1, _RED, -1, cv2.LINE_AA)
    rejected = set(face.report.get("keypoints_rejected", []))
    for name, entry in face.report.get("keypoints", {}).get(view, {}).items():
        c, r = (round(float(x)) for x in entry["point"])
        doubtful = is_doubtful(entry.get("source", "detected"), f"{view}:{name}" in rejected)
        color = _MAGENTA if doubtful else _YELLOW
        cv2.drawMarker(img, (c, r), color, cv2.MARKER_CROSS, 8 * thick + 4, thick, cv2.LINE_AA)
    _legend(img, thick)
    return np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), np.uint8)


def _legend(img: NDArray[np.uint8], thick: int) -> None:
    """Draw :data:`LEGEND` in the top-left corner of ``img`` (BGR, in place), on a dark box."""
    scale = max(0.35, img.shape[0] / 1800)
    font = cv2.FONT_HERSHEY_SIMPLEX
    line_h = round(28 * scale) + 4
    mark = round(24 * scale) + 4
    width = max(cv2.getTextSize(text, font, scale, thick)[0][0] for _, _, text in LEGEND)
    pad = round(8 * scale) + 2
    box = (pad + mark + pad + width + pad, pad + line_h * len(LEGEND) + pad // 2)
    x1, y1 = min(box[0], img.shape[1]), min(box[1], img.shape[0])
    img[:y1, :x1] = (0.35 * img[:y1, :x1]).astype(np.uint8)
    for i, (shape, color, text) in enumerate(LEGEND):
        cy = pad + line_h * i + line_h // 2
        cx = pad + mark // 2
        if shape == "line":
            cv2.line(img, (pad, cy), (pad + mark, cy), color, thick, cv2.LINE_AA)
        elif shape == "dot":
            cv2.circle(img, (cx, cy), 2 * thick + 1, color, -1, cv2.LINE_AA)
        else:
            cv2.drawMarker(img, (cx, cy), color, cv2.MARKER_CROSS, mark, thick, cv2.LINE_AA)
        base = cy + cv2.getTextSize(text, font, scale, thick)[0][1] // 2
        cv2.putText(img, text, (pad + mark + pad, base), font, scale, (255, 255, 255), thick,
                    cv2.LINE_AA)  # fmt: skip
