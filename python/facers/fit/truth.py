"""Ground truth of synthetic subjects (:func:`facers.synthetic_subject`) in the fit's terms: the
keypoints a perfect user would give, and the true mesh in a fitted face's model frame. For
tests and benchmarks that measure the fit apart from the keypoint detection.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..face import Face
from ..projection import PHOTO_VIEWS
from .keypoints import FRONT_LANDMARKS, landmark_table
from .mesh import skin as skin_of

__all__ = ["subject_keypoints", "subject_truth"]


def subject_keypoints(subject: Any) -> dict[str, dict[str, list[float]]]:
    """The true keypoints of a :class:`facers.SyntheticSubject`, in the user-keypoints format
    (:mod:`facers.fit.keypoints`): what a user who corrected every keypoint would give. For tests
    and benchmarks that separate the fit from the keypoint detection."""
    head = subject.head
    out: dict[str, dict[str, list[float]]] = {}
    lp = {view: subject.landmark_pixels(view) for view in PHOTO_VIEWS}
    front = {k: list(lp["front"][lm]) for k, lm in FRONT_LANDMARKS.items()}
    # Cheeks: the extreme columns of the skin's projection at the row between nose and mouth.
    row = 0.5 * (lp["front"]["subnasale"][1] + lp["front"]["mouth_corner_L"][1])
    v = np.asarray(subject.mesh, np.float64)
    skin = skin_of(head)
    px = subject.project("front", v)
    nose, back = v[head.landmarks["nose_tip"]], v[head.landmarks["back_of_head"]]
    sel = skin & (np.abs(px[:, 1] - row) < 1.5) & (v[:, 2] > 0.5 * (nose[2] + back[2]))
    front["right_cheek"] = [float(px[sel, 0].min()), row]
    front["left_cheek"] = [float(px[sel, 0].max()), row]
    out["front"] = front
    for view in ("left", "right"):
        out[view] = {k: list(lp[view][lm]) for k, lm in landmark_table(view).items()}
    return {view: {k: [float(p[0]), float(p[1])] for k, p in d.items()} for view, d in out.items()}


def subject_truth(face: Face, subject: Any) -> NDArray[np.float64]:
    """A synthetic subject's true vertices (N, 3) float64 in ``face``'s model frame: seen through
    the photos (its cameras) and read back through ``face``'s projections (x, y from the front
    photo, z from the ``left`` one). The fit is in the generic head's units (s = l_y / L_y px
    per unit), so this, not ``subject.mesh``, is what the fitted vertices should equal."""
    p = face.projection
    front = p.transforms["front"].apply(subject.project("front"))
    side = p.transforms["left"].apply(subject.project("left"))
    x = (front[:, 0] - p.cols["front"]) / p.scale
    y = (p.rows["front"] - front[:, 1]) / p.scale
    z = (p.cols["left"] - side[:, 0]) / p.scale
    return np.stack([x, y, z], axis=1)
