"""The fit report (``face.report``, ``NAME.report.json``) and the notes for people, made once,
here, from the stages' typed results.

The report is JSON: what each stage measured and decided (keypoints and their sources, the
orientation, pitch, alignment, constraints per source, silhouettes, ears, snakes, eq. 3's
parameters, measures, timings). The notes (:func:`notes`) are the few sentences a user should
read: a photo that faced the wrong way, keypoints taken from facial proportions; the CLI prints
them, the overlays mark the same points in magenta.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from ..projection import PHOTO_VIEWS
from .constraints import Constrained
from .deformation import Deformed
from .keypoints import Detected, Keypoints

__all__ = ["fit_report", "notes", "proportion_points"]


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
