"""The fit report (``face.report``, ``NAME.report.json``) and the notes for people, made once,
here, from the stages' typed results.

The report is JSON: what each stage measured and decided (keypoints and their sources, the
orientation, pitch, alignment, constraints per source, silhouettes, ears, snakes, eq. 3's
parameters, measures, timings). The notes (:func:`notes`) are the few sentences a user should
read: a photo that faced the wrong way, keypoints taken from facial proportions; the CLI prints
them, the overlays mark the same points in magenta.

:func:`residuals` measures a fitted face against its photos, one row per thing a user can look
at in the overlays, worst first (the studio lists them beside the photos):

- ``"line"``: each feature line in each view where it is a contour (the overlays' rule,
  :func:`facers.overlay.contour_lines`), the median distance from the fitted line to the
  nearest edge of the photo: the edges a snake on that line is pulled to (:class:`facers.snake.
  ForceField`, over the region a fit's snake would search; the square root of the paper's
  external energy, §1.3.1). On a contour of the head (the face's outline, the profile) it is
  the line's offset; inside the face, where painted features crowd the edges, a line moved
  onto a neighbouring feature's edge (a lid onto the iris) measures small: the keypoint rows
  locate those features;
- ``"keypoint"``: each keypoint against the fitted landmark it locates, in the components it
  observes (the head top's row, the back of the head's column);
- ``"silhouette"``: each view's fitted mesh outline (its rim vertices, as the silhouette
  constraints pick them, without the parts they leave out: hair, clothing) against the photo's
  silhouette: the median distance over the outline that has the silhouette within reach
  (:data:`facers.fit.silhouettes.SILHOUETTE_WIDE_REACH_RATIO` head heights; elsewhere the
  photo's silhouette is hair or clothing, which the fit does not match either).

Distances are in the pixels of the face's (normalized) photos, ``face.photos``: one head height
in every view (``head_px``).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..face import Face
from ..overlay import contour_lines
from ..projection import PHOTO_VIEWS
from ..snake import ForceField
from .constraints import FORCE_MARGIN_RATIO, Constrained
from .deformation import Deformed
from .keypoints import ONLY_COL, ONLY_ROW, Detected, Keypoints, landmark_table
from .photos import Photo
from .silhouettes import (
    SILHOUETTE_CELL_RATIO,
    SILHOUETTE_WIDE_REACH_RATIO,
    behind_ear,
    behind_forehead,
    keep_rows,
    mesh_outline,
)

__all__ = [
    "RESIDUAL_KINDS",
    "Residual",
    "fit_report",
    "keypoints_of",
    "normalized_keypoints",
    "notes",
    "proportion_points",
    "residuals",
]


def keypoint_report(kps: Mapping[str, Keypoints]) -> dict[str, dict[str, Any]]:
    """Per view and keypoint its point (original pixels) and source."""
    return {
        view: {
            k: {"point": [float(p[0]), float(p[1])], "source": kp.source.get(k, "detected")}
            for k, p in kp.points.items()
        }
        for view, kp in kps.items()
    }


def proportion_points(detected: Detected) -> list[str]:
    """``"view name"`` of the keypoints taken from facial proportions."""
    out = []
    for view in PHOTO_VIEWS:
        kp = detected.keypoints[view]
        out += [f"{view} {k}" for k in kp.points if kp.from_proportions(k)]
    return out


def notes(detected: Detected) -> list[str]:
    """What the user should know about a fit, one sentence each (empty for a clean one)."""
    out = []
    message = detected.orientation.message()
    if message:
        out.append(message)
    points = proportion_points(detected)
    if points:
        out.append(
            f"estimated from facial proportions where hair hides the skull (or detection "
            f"failed): {', '.join(points)}; check them in the overlays (magenta crosses) and "
            "correct them with --keypoints (facers fit --help shows the format)"
        )
    return out


def fit_report(
    detected: Detected, constrained: Constrained, deformed: Deformed,
    timings: Mapping[str, float],
) -> dict[str, Any]:  # fmt: skip
    """The JSON report of a fit (without the texture's, which the texture stage adds)."""
    aligned = constrained.aligned
    posed, norm = aligned.posed, aligned.normalized
    snakes = {
        line: {view: r.to_json() for view, r in per_view.items()}
        for line, per_view in constrained.snakes.items()
    }
    return {
        "lines": snakes,
        "keypoints": keypoint_report(norm.keypoints),
        "keypoint_constraints": list(constrained.keypoints_used),
        "keypoints_rejected": list(constrained.keypoints_rejected),
        "silhouette_constraints": dict(deformed.silhouette_counts),
        "silhouette_passes": deformed.passes,
        "ears": {view: r.to_json() for view, r in constrained.ears.items()},
        "pitch_deg": {
            "measured": posed.measured, "applied": posed.applied,
            "profiles_turned": {v: round(a, 3) for v, a in posed.turned.items()},
        },
        "alignment_rms_px": dict(aligned.rms),
        "interpolation": {
            "sigma": deformed.sigma, "smoothing": dict(constrained.smoothing),
            "affine": deformed.affine,
        },
        "prior": ({"model": "ict", **deformed.prior.to_json()} if deformed.prior is not None
                  else {"model": "none"}),
        "orientation": detected.orientation.to_json(),
        "notes": notes(detected),
        "measures": {
            "l_px": [norm.l_x, norm.l_y, norm.l_z], "L_generic": list(aligned.generic),
            "px_per_unit": aligned.projection.scale, "cheek_row_fraction": aligned.cheek_fraction,
        },
        "constraints": {
            **constrained.constraints.counts(), **deformed.silhouettes.counts(),
        },
        "timings_s": {k: round(v, 4) for k, v in timings.items()},
    }  # fmt: skip


# --------------------------------------------------------------------------------------------
# Residuals

#: The kinds of :class:`Residual` rows, in the order :func:`residuals` makes them.
RESIDUAL_KINDS = ("line", "keypoint", "silhouette")


@dataclass(frozen=True)
class Residual:
    """One measured distance between a fitted face and its photos (:func:`residuals`).

    Attributes
    ----------
    kind : str
        ``"line"``, ``"keypoint"`` or ``"silhouette"`` (:data:`RESIDUAL_KINDS`).
    name : str
        The feature line, the keypoint, or ``"outline"``.
    view : str
        The photo: ``front``, ``left`` or ``right``.
    px : float
        The distance in the face's normalized photos' pixels (module docstring).
    detail : mapping
        What else was measured: a line's ``points`` and ``p90_px``; a keypoint's ``source``,
        ``rejected`` (too far from its landmark to constrain it) and ``components``; an
        outline's ``points``, ``p90_px`` and ``near_fraction`` (of its points, those with the
        silhouette within reach).
    """

    kind: str
    name: str
    view: str
    px: float
    detail: Mapping[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {"kind": self.kind, "name": self.name, "view": self.view,
                "px": round(self.px, 3), **dict(self.detail)}  # fmt: skip


def keypoints_of(face: Face) -> dict[str, Keypoints]:
    """A fitted face's keypoints (``face.report["keypoints"]``, :func:`keypoint_report`) as
    :class:`Keypoints` per view, in the pixels of the photos the fit was given."""
    out: dict[str, Keypoints] = {}
    for view, points in face.report.get("keypoints", {}).items():
        pts = {k: (float(e["point"][0]), float(e["point"][1])) for k, e in points.items()}
        out[view] = Keypoints(view, pts, {k: str(e.get("source", "detected"))
                                          for k, e in points.items()})  # fmt: skip
    return out


def normalized_keypoints(face: Face) -> dict[str, Keypoints]:
    """:func:`keypoints_of` mapped into the face's own (normalized) photos, ``face.photos``."""
    out = {}
    for view, kp in keypoints_of(face).items():
        at = face.projection.transforms[view].apply(kp.array())
        pts = {k: (float(c), float(r)) for k, (c, r) in zip(kp.points, at, strict=True)}
        out[view] = Keypoints(view, pts, dict(kp.source))
    return out


def _spread(d: NDArray[np.float64]) -> tuple[float, dict[str, Any]]:
    return float(np.median(d)), {"points": len(d), "p90_px": round(float(np.percentile(d, 90)), 3)}


def _line_residuals(face: Face, view: str, photo: Photo, margin: float) -> list[Residual]:
    v = np.asarray(face.vertices, np.float64)
    out = []
    for name, ids, _closed in contour_lines(face, view):
        pts = face.projection.normalized(view, v[ids])
        keep = np.ones(len(pts), bool)
        keep[1:] = np.any(np.abs(np.diff(pts, axis=0)) > 1e-6, axis=1)
        pts = pts[keep]
        if len(pts) < 2:
            continue
        try:  # the field a snake on this line gets (facers.fit.constraints)
            force = ForceField.around(photo.image, pts, margin=margin)
        except InputError:  # the line lies outside the photo
            continue
        if len(force.edge_points) == 0:
            continue
        px, detail = _spread(np.hypot(*force.sample(pts).T))
        out.append(Residual("line", name, view, px, detail))
    return out


def _keypoint_residuals(face: Face, view: str, kp: Keypoints) -> list[Residual]:
    v = np.asarray(face.vertices, np.float64)
    rejected = set(face.report.get("keypoints_rejected", []))
    out = []
    for name, landmark in landmark_table(view).items():
        if name not in kp.points:
            continue
        at = face.projection.normalized(view, v[face.landmarks[landmark]])[0]
        d = np.asarray(kp[name]) - at
        components = "row" if name in ONLY_ROW else "col" if name in ONLY_COL else "both"
        px = (
            abs(d[1]) if components == "row" else abs(d[0]) if components == "col" else np.hypot(*d)
        )
        detail = {"source": kp.source.get(name, "detected"),
                  "rejected": f"{view}:{name}" in rejected, "components": components}  # fmt: skip
        out.append(Residual("keypoint", name, view, float(px), detail))
    return out


def _silhouette_residual(
    face: Face, view: str, photo: Photo, kp: Keypoints, l_y: float, l_z: float
) -> Residual | None:
    try:
        mask = photo.silhouette
    except InputError:  # no plain background (NoFaceError): no silhouette to measure against
        return None
    v = np.asarray(face.vertices, np.float64)
    outline = mesh_outline(view, face, v, face.projection, photo.shape, keep_rows(kp, l_y),
                           SILHOUETTE_CELL_RATIO * l_y)  # fmt: skip
    if outline is None:
        return None
    ids = outline.ids[outline.pick]
    pts = outline.p[ids]
    pts = pts[~(behind_ear(view, pts, kp, l_z) | behind_forehead(view, pts, kp))]
    if not len(pts):
        return None
    dist = photo.derived("silhouette_boundary_distance", lambda _: _boundary_distance(mask))
    h, w = dist.shape
    c = np.clip(np.round(pts[:, 0]).astype(np.int64), 0, w - 1)
    r = np.clip(np.round(pts[:, 1]).astype(np.int64), 0, h - 1)
    d = dist[r, c].astype(np.float64)
    # Where the photo's silhouette is hair or clothing the fit matched nothing (its reach): the
    # residual is over the outline that has the silhouette within reach.
    near = d <= SILHOUETTE_WIDE_REACH_RATIO * l_y
    if not near.any():
        return None
    px, detail = _spread(d[near])
    detail["near_fraction"] = round(float(near.mean()), 3)
    return Residual("silhouette", "outline", view, px, detail)


def _boundary_distance(mask: NDArray[np.bool_]) -> NDArray[np.float32]:
    """Each pixel's distance to the mask's boundary (its pixels next to the outside)."""
    m = mask.astype(np.uint8)
    edge = m - cv2.erode(m, np.ones((3, 3), np.uint8), borderType=cv2.BORDER_CONSTANT,
                         borderValue=0)  # fmt: skip
    return np.asarray(cv2.distanceTransform((edge == 0).astype(np.uint8), cv2.DIST_L2, 5),
                      np.float32)  # fmt: skip


def residuals(face: Face, views: tuple[str, ...] = PHOTO_VIEWS) -> list[Residual]:
    """A fitted face measured against its photos (module docstring), worst first.

    Parameters
    ----------
    face : Face
        A fitted face (:func:`facers.customize`, :class:`facers.Fit`, :func:`facers.load`).
    views : tuple of str
        The photos to measure (default all three).

    Returns
    -------
    list of Residual
        Sorted by ``px``, largest first. A photo with no plain background has no silhouette
        row; a line with no edge near it in its photo has no line row.

    Examples
    --------
    >>> for r in residuals(face)[:3]:                                  # doctest: +SKIP
    ...     print(r.kind, r.name, r.view, f"{r.px:.1f} px")
    line neck front 9.3 px
    keypoint chin left 4.1 px
    silhouette outline right 2.2 px
    """
    if not isinstance(face, Face):
        raise InputError(f"face: expected a fitted facers.Face, got {type(face).__name__}")
    l_y = float(face.report.get("measures", {}).get("l_px", [0, 0, 0])[1])
    l_z = float(face.report.get("measures", {}).get("l_px", [0, 0, 0])[2])
    if not (math.isfinite(l_y) and l_y > 0):  # an older report: the fitted head's height
        y = np.asarray(face.vertices[:, 1], np.float64)
        l_y = float(np.ptp(y)) * face.projection.scale
        l_z = 0.6 * l_y
    kps = normalized_keypoints(face)
    margin = max(FORCE_MARGIN_RATIO * l_y, 4.0)

    def one(view: str) -> list[Residual]:
        photo = Photo.of(face.photos[view])
        out = _line_residuals(face, view, photo, margin)
        if view in kps:
            out += _keypoint_residuals(face, view, kps[view])
            sil = _silhouette_residual(face, view, photo, kps[view], l_y, l_z)
            if sil is not None:
                out.append(sil)
        return out

    # the views in threads (edge detection and rasterization release the GIL)
    with ThreadPoolExecutor(max_workers=min(len(views), os.cpu_count() or 1) or 1) as pool:
        rows = [r for part in pool.map(one, views) for r in part]
    rows.sort(key=lambda r: -r.px)
    return rows
