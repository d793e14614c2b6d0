"""The fit drawn over the photos, as shapes in the shown photos' pixels, and its residuals.

What :func:`facers.overlay.overlay` rasterizes, as vectors the page can draw and edit, by the
same rules (:func:`facers.overlay.contour_lines`: which feature lines a view shows;
:func:`facers.overlay.is_doubtful`: which keypoints are magenta): the fitted feature lines, the
landmarks, the keypoints (with their source: detected, user, or from facial proportions), and
two outlines: the photo's silhouette (:attr:`facers.fit.photos.Photo.silhouette`, what the fit
matched) and the fitted mesh's (:func:`facers.render` through the photo's camera,
:func:`facers.texture.photo_camera`). The residuals are :func:`facers.fit.residuals`, in the
shown photos' pixels and as a fraction of the head's height.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import FacersError
from ..projection import Similarity
from ..render import render
from ._fit import Face, Photo, contour_lines, is_doubtful, photo_camera, residuals

__all__ = ["residual_rows", "shapes"]

#: Points kept per drawn outline (the page draws them as SVG polylines).
MAX_POINTS = 600

_IDENTITY = Similarity(1.0, 0.0, 0.0, 0.0)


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


def _silhouette(photo: NDArray[np.uint8]) -> list[NDArray[np.float64]]:
    """The outline of the photo's silhouette (cached with the photo's content)."""
    p = Photo.of(photo)
    try:
        mask = p.silhouette
    except FacersError:  # no plain background: nothing to draw
        return []
    return p.derived("studio_silhouette_lines", lambda _: _polylines(mask))


def _outline(face: Face, view: str, display: Similarity) -> list[NDArray[np.float64]]:
    """The fitted mesh's outline through the photo's camera, in shown-photo pixels."""
    camera = photo_camera(face, view)  # the normalized photo's camera
    _, depth = render(face.vertices, face.triangles, camera=camera, return_depth=True)
    back = face.projection.transforms[view].inverse()  # normalized → the face's photo pixels
    return [display.apply(back.apply(p)) for p in _polylines(np.isfinite(depth))]


def shapes(
    face: Face,
    keypoints: Mapping[str, Mapping[str, Any]],
    display: Mapping[str, Similarity],
    photo: NDArray[np.uint8],
    view: str,
) -> dict[str, Any]:
    """The fit over the shown photo ``view`` (module docstring), JSON for the page.

    ``keypoints`` are :meth:`facers.studio.session.Entry.keypoints` (shown-photo pixels of the
    view), ``display`` maps the face's photo pixels to the shown ones.
    """
    v = np.asarray(face.vertices, np.float64)
    sim = display.get(view, _IDENTITY)

    def shown(points: NDArray[np.float64]) -> list[list[float]]:
        return np.round(sim.apply(face.project(view, points)), 1).tolist()  # type: ignore[no-any-return]

    lines = []
    for name, ids, closed in contour_lines(face, view):
        pts = shown(v[ids])
        if closed:
            pts.append(pts[0])
        lines.append({"name": name, "points": pts})
    return {
        "lines": lines,
        "landmarks": shown(v[list(face.landmarks.values())]),
        "keypoints": [
            {
                "name": n,
                "x": k["point"][0],
                "y": k["point"][1],
                "source": k["source"],
                "doubtful": is_doubtful(k["source"], k["rejected"]),
            }
            for n, k in keypoints.get(view, {}).items()
        ],
        "silhouette": [np.round(p, 1).tolist() for p in _silhouette(photo)],
        "outline": [np.round(p, 1).tolist() for p in _outline(face, view, sim)],
    }


_KINDS = {"line": "line", "keypoint": "keypoint", "silhouette": "outline"}


def residual_rows(face: Face, display: Mapping[str, Similarity]) -> list[dict[str, Any]]:
    """:func:`facers.fit.residuals` of ``face``, worst first, as the page's table rows: what,
    kind, view, the distance in the shown photo's pixels and in % of the head's height."""
    l_y = float(face.report.get("measures", {}).get("l_px", [0.0, 1.0])[1]) or 1.0
    rows = []
    for r in residuals(face):
        # normalized photo → the face's photo pixels → the shown photo's
        scale = display.get(r.view, _IDENTITY).scale / face.projection.transforms[r.view].scale
        kind = _KINDS.get(r.kind, r.kind)
        if r.kind == "keypoint":
            kind += f" ({r.detail.get('source', 'detected')}"
            kind += ", rejected)" if r.detail.get("rejected") else ")"
        elif r.kind == "silhouette":
            kind += f" ({100 * float(r.detail.get('near_fraction', 1.0)):.0f} % near)"
        rows.append(
            {
                "key": f"{r.kind}:{r.view}:{r.name}",
                "name": r.name,
                "kind": kind,
                "view": r.view,
                "px": round(r.px * scale, 1),
                "head": round(100 * r.px / l_y, 2),
            }
        )
    return rows
