"""The mouth corners' depth from the profile photos (issue 19: no second lip line at ±45°).

After eq. 1 the generic head's mouth is nearly flat: its corners sit a few pixels behind the
lips in a profile, where the profile photo shows them far behind, and that photo's own lip line
then lands on the fitted cheek beside the front photo's mouth. The fit finds each profile's
corner (:func:`facers.fit.side_keypoints.mouth_corner`) and constrains its depth
(``mouth_corners``, off by default; ``facers fit --mouth-corners`` turns it on), and each
profile photo textures its side of the mouth (:func:`facers.texture.views.mouth_sides`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from facers.fit import Fit
from facers.fit.constraints import SIDE_MOUTH_CORNER
from facers.fit.options import ConstraintOptions, FitOptions, cli_arguments
from facers.fit.photos import Photo
from facers.fit.side_keypoints import MOUTH_CORNER_DEPTH, MOUTH_CORNER_TYPICAL, mouth_corner

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
PHOTOS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")

pytestmark = pytest.mark.skipif(
    not (FRLL / "001" / "front.jpg").is_file(), reason="FRLL photos not present"
)


def _fit(subject: str, **options: object) -> Fit:
    return Fit(*(FRLL / subject / p for p in PHOTOS), texture=False, **options)


def _profile_depth(fit: Fit, vertices: np.ndarray, view: str) -> tuple[float, float]:
    """The fitted corner's column behind the fitted upper lip's in profile ``view``, in units
    of that profile's nose tip to chin, and the photo's corner's (both + behind)."""
    c = fit.result("constraints")
    proj, head = c.aligned.projection, c.aligned.head
    kp = c.aligned.normalized.normalized_keypoints[view]
    d = kp["chin"][1] - kp["nose_tip"][1]
    sign = 1.0 if view == "left" else -1.0  # behind the face along columns
    lm = head.landmarks
    lip = proj.normalized(view, vertices[[lm["upper_lip_mid"]]])[0, 0]
    corner = proj.normalized(view, vertices[[lm[SIDE_MOUTH_CORNER[view]]]])[0, 0]
    found = c.mouth_corners[view].point[0]
    return sign * (corner - lip) / d, sign * (found - lip) / d


@pytest.mark.parametrize("subject", ["001", "005"])
def test_each_profile_shows_its_mouth_corner_behind_the_lips(subject: str) -> None:
    fit = _fit(subject, mouth_corners=True)
    norm = fit.result("normalize")
    for view in ("left", "right"):
        kp = norm.normalized_keypoints[view]
        d = kp["chin"][1] - kp["nose_tip"][1]
        # the row: the mouth's, a little below the nose tip by FRLL's proportions
        row = kp["nose_tip"][1] + 0.4 * d
        found = mouth_corner(norm.photos[view], view, row, d)
        assert found is not None and found.found, (subject, view, found)
        assert MOUTH_CORNER_DEPTH[0] + 0.05 <= found.depth <= 0.5, (subject, view, found)
        # the corner is behind the lips: to the right of the nose in the left profile
        nose_c = kp["nose_tip"][0]
        assert (found.point[0] - nose_c) * (1 if view == "left" else -1) > 0.2 * d


def test_the_fitted_mouth_corners_lie_where_the_profiles_show_them() -> None:
    """Without the rows each fitted corner stays far in front of its profile's corner, near the
    lips (the flat mouth); with them it goes more than half of the way back to it."""
    with_rows = _fit("001", mouth_corners=True)
    without = _fit("001", mouth_corners=False)
    v1 = np.asarray(with_rows.result("deformation").vertices, np.float64)
    v0 = np.asarray(without.result("deformation").vertices, np.float64)
    for view in ("left", "right"):
        fitted, photo = _profile_depth(with_rows, v1, view)
        flat, _ = _profile_depth(with_rows, v0, view)
        assert photo > 0.2, (view, photo)
        assert photo - flat > 0.12, (view, flat, photo)
        assert fitted - flat > 0.5 * (photo - flat), (view, flat, fitted, photo)
        assert fitted < photo + 0.05, (view, fitted, photo)
    assert "left" not in without.result("constraints").mouth_corners


def test_no_lip_line_gives_the_typical_depth() -> None:
    """A profile whose lips show no line between them (a smooth face edge, no dark feature)
    takes the typical depth, not a corner found in noise."""
    h = w = 400
    img = np.full((h, w, 3), 225, np.uint8)  # a plain light backdrop
    cols = np.arange(w)[None, :]
    rows = np.arange(h)[:, None]
    edge = 120 + 0.0005 * (rows - 200) ** 2  # a smooth face side, the nose to the left
    img[(cols >= edge) & (rows > 20) & (rows < 380)] = (190, 140, 120)
    photo = Photo.of(img)
    found = mouth_corner(photo, "left", 220.0, 120.0)
    assert found is not None and not found.found
    assert found.depth == MOUTH_CORNER_TYPICAL
    lips = 120 + 0.0005 * (220 - 200) ** 2
    assert found.point[0] == pytest.approx(lips + MOUTH_CORNER_TYPICAL * 120.0, abs=2.0)


def test_mouth_corners_are_off_by_default_and_the_cli_turns_them_on() -> None:
    assert ConstraintOptions().mouth_corners is False
    assert FitOptions().constraints.mouth_corners is False
    flags = {a.flag: a for a in cli_arguments() if a.name == "mouth_corners"}
    assert list(flags) == ["--mouth-corners"]
    assert flags["--mouth-corners"].value(True) is True
