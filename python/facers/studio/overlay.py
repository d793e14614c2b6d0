"""The fit drawn over the photos, as shapes in the shown photos' pixels, and its residuals.

What :func:`facers.customize.overlay` rasterizes, as vectors the page can draw and edit: the
fitted feature lines (each in the views where it is a contour, a profile's lines on the side it
sees), the landmarks, the keypoints (with their source: detected, user, or from facial
proportions), and two outlines: the photo's silhouette (:func:`facers.normalize
.segment_foreground`, what the fit matched) and the fitted mesh's (:func:`facers.render` through
the photo's camera, :func:`facers.texture.photo_camera`). Residuals, worst first: each keypoint
against its fitted landmark, each snake-fitted line from the fit report, each view's outline
against the photo's silhouette.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import FacersError
from ..render import render
from ._fit import VIEWS, Face, landmark_table, photo_camera, segment_foreground
from .session import Entry

__all__ = ["residuals", "shapes"]

#: Points kept per drawn outline (the page draws them as SVG polylines).
MAX_POINTS = 600


def _polylines(mask: NDArray[np.bool_]) -> list[NDArray[np.float64]]:
    """The outer contours of a mask, simplified to about a pixel, largest first."""
    contours, _ = cv2.findContours(mask.astype(np.uint8), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_NONE)
    out = []
    for c in sorted(contours, key=cv2.contourArea, reverse=True)[:2]:
        if cv2.contourArea(c) < 0.001 * mask.size:
            continue
        c = cv2.approxPolyDP(c, 1.0, True).reshape(-1, 2).astype(np.float64)
        step = max(1, len(c) // MAX_POINTS)
        out.append(np.vstack([c[::step], c[:1]]))
    return out


def _line_views(face: Face, view: str) -> list[tuple[str, NDArray[np.int64], bool]]:
    """The feature lines seen as contours in ``view`` (the rule of facers.customize.overlay)."""
    v = np.asarray(face.vertices)
    kind = "front" if view == "front" else "side"
    out = []
    for name, ids in face.feature_lines.items():
        if kind not in face.feature_line_views[name]:
            continue
        if view != "front" and name != "side_contour":  # the profile is seen by both sides
            if name.endswith("_R" if view == "left" else "_L"):
                continue
            ids = ids[v[ids, 0] >= 0] if view == "left" else ids[v[ids, 0] < 0]
        if len(ids) >= 2:
            closed = face.feature_line_closed[name] and len(ids) == len(face.feature_lines[name])
            out.append((name, np.asarray(ids, np.int64), closed))
    return out


class _Cache:
    """Per photo (by identity: a photo does not change, a fit does): its silhouette's outline
    and the distance to the silhouette's boundary."""

    def __init__(self) -> None:
        self._items: dict[
            int, tuple[Any, list[NDArray[np.float64]], NDArray[np.float32] | None]
        ] = {}

    def _get(
        self, photo: NDArray[np.uint8]
    ) -> tuple[list[NDArray[np.float64]], NDArray[np.float32] | None]:
        hit = self._items.get(id(photo))
        if hit is not None and hit[0] is photo:
            return hit[1], hit[2]
        try:
            mask = segment_foreground(photo)
        except FacersError:  # no plain background: nothing to draw or measure
            lines: list[NDArray[np.float64]] = []
            dist = None
        else:
            lines = _polylines(mask)
            m = mask.astype(np.uint8)
            edge = m - cv2.erode(m, np.ones((3, 3), np.uint8))
            dist = cv2.distanceTransform((edge == 0).astype(np.uint8), cv2.DIST_L2, 3)
        if len(self._items) > 32:
            self._items.clear()
        self._items[id(photo)] = (photo, lines, dist)
        return lines, dist

    def silhouette(self, photo: NDArray[np.uint8]) -> list[NDArray[np.float64]]:
        """The outline of the photo's silhouette (its largest parts)."""
        return self._get(photo)[0]

    def boundary_distance(self, photo: NDArray[np.uint8]) -> NDArray[np.float32] | None:
        """Each pixel's distance to the silhouette's boundary (None: no silhouette)."""
        return self._get(photo)[1]


_CACHE = _Cache()


def _outline(entry: Entry, view: str) -> list[NDArray[np.float64]]:
    """The fitted mesh's outline through the photo's camera, in shown-photo pixels."""
    face = entry.face
    assert isinstance(face, Face)
    camera = photo_camera(face, view)  # the normalized photo's camera
    _, depth = render(face.vertices, face.triangles, camera=camera, return_depth=True)
    back = face.projection.transforms[view].inverse()  # normalized → the face's photo pixels
    return [entry.to_display(view, back.apply(p)) for p in _polylines(np.isfinite(depth))]


def shapes(entry: Entry, view: str) -> dict[str, Any]:
    """The fit over the shown photo ``view`` (module docstring), JSON for the page."""
    face = entry.face
    if not isinstance(face, Face) or entry.photos is None:
        return {}
    v = np.asarray(face.vertices, np.float64)

    def shown(points: NDArray[np.float64]) -> list[list[float]]:
        return np.round(entry.to_display(view, face.project(view, points)), 1).tolist()  # type: ignore[no-any-return]

    lines = []
    for name, ids, closed in _line_views(face, view):
        pts = shown(v[ids])
        if closed:
            pts.append(pts[0])
        lines.append({"name": name, "points": pts})
    landmarks = shown(v[list(face.landmarks.values())])
    keypoints = [
        {
            "name": n,
            "x": k["point"][0],
            "y": k["point"][1],
            "source": k["source"],
            "rejected": k["rejected"],
        }
        for n, k in entry.keypoints().get(view, {}).items()
    ]
    return {
        "lines": lines,
        "landmarks": landmarks,
        "keypoints": keypoints,
        "silhouette": [np.round(p, 1).tolist() for p in _CACHE.silhouette(entry.photos[view])],
        "outline": [np.round(p, 1).tolist() for p in _outline(entry, view)],
    }


def residuals(
    entry: Entry, outlines: dict[str, list[list[list[float]]]] | None = None
) -> list[dict[str, Any]]:
    """The fit's residuals in shown-photo pixels, worst first (module docstring).

    Each row: ``what`` (``keypoint``, ``line`` or ``outline``), ``name``, ``view``, ``px``.
    ``outlines`` may pass the outlines :func:`shapes` drew (view → polylines), so they are not
    rendered twice.
    """
    face = entry.face
    if not isinstance(face, Face) or entry.photos is None:
        return []
    rows: list[dict[str, Any]] = []
    v = np.asarray(face.vertices, np.float64)
    kps = entry.keypoints()
    for view in VIEWS:
        table = landmark_table(view)
        for name, k in kps.get(view, {}).items():
            if name not in table:
                continue
            at = entry.to_display(view, face.project(view, v[[face.landmarks[table[name]]]]))[0]
            px = float(np.hypot(*(np.asarray(k["point"]) - at)))
            rows.append({"what": "keypoint", "name": name, "view": view, "px": px})
    for line, per_view in face.report.get("lines", {}).items():
        for view, r in per_view.items():
            if r.get("residual_px") is not None:
                scale = entry.display.get(view)
                px = float(r["residual_px"]) * (scale.scale if scale is not None else 1.0)
                rows.append({"what": "line", "name": line, "view": view, "px": px})
    for view in VIEWS:
        dist = _CACHE.boundary_distance(entry.photos[view])
        if dist is None:
            continue
        polys = (outlines or {}).get(view)
        pts = (
            np.concatenate([np.asarray(p, np.float64) for p in polys])
            if polys
            else np.concatenate(_outline(entry, view) or [np.zeros((0, 2))])
        )
        if not len(pts):
            continue
        h, w = dist.shape
        c = np.clip(np.round(pts[:, 0]).astype(int), 0, w - 1)
        r = np.clip(np.round(pts[:, 1]).astype(int), 0, h - 1)
        # The median: where hair or clothing make the photo's silhouette, the outline is far
        # from it by design (the fit leaves those parts out).
        rows.append(
            {
                "what": "outline",
                "name": "outline ↔ silhouette (median)",
                "view": view,
                "px": float(np.median(dist[r, c])),
            }
        )
    rows.sort(key=lambda row: -row["px"])
    return rows
