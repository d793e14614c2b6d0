"""The mouth corners' depth from the profile photos (issue 19: no second lip line at ±45°).

After eq. 1 the generic head's mouth is nearly flat: its corners sit a few pixels behind the
lips in a profile, where the profile photo shows them far behind, and that photo's own lip line
then lands on the fitted cheek beside the front photo's mouth. The fit finds each profile's
corner (:func:`facers.fit.side_keypoints.mouth_corner`) and constrains its depth
(``mouth_corners``, on by default; ``facers fit --no-mouth-corners`` turns it off) where the
profile shows a lip line with evidence (darker than the skin above and below it: a synthetic
head's flat mouth shows none, and keeps eq. 1's depth), and each profile photo textures its
side of the mouth (:func:`facers.texture.views.mouth_sides`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from facers.fit import Fit
from facers.fit.constraints import SIDE_MOUTH_CORNER
from facers.fit.options import ConstraintOptions, FitOptions, cli_arguments
from facers.fit.photos import Photo
from facers.fit.side_keypoints import (
    LIP_LINE_MIN_CONTRAST,
    LIP_LINE_MIN_DARKNESS,
    MOUTH_CORNER_DEPTH,
    MOUTH_CORNER_TYPICAL,
    mouth_corner,
)

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
PHOTOS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")

needs_frll = pytest.mark.skipif(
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


@needs_frll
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
        assert found.darkness >= LIP_LINE_MIN_DARKNESS[1], (subject, view, found)
        # the corner is behind the lips: to the right of the nose in the left profile
        nose_c = kp["nose_tip"][0]
        assert (found.point[0] - nose_c) * (1 if view == "left" else -1) > 0.2 * d


@needs_frll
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


def test_mouth_corners_are_on_by_default_and_the_cli_turns_them_off() -> None:
    assert ConstraintOptions().mouth_corners is True
    assert FitOptions().constraints.mouth_corners is True
    flags = {a.flag: a for a in cli_arguments() if a.name == "mouth_corners"}
    assert list(flags) == ["--no-mouth-corners"]
    assert flags["--no-mouth-corners"].value(True) is False


def _lined_profile(line: float) -> tuple[Photo, float, float]:
    """A profile (the nose to the left) whose lips protrude, with a thin lip line ``line`` grey
    levels dark running 0.35 of nose tip to chin back from the lips. Returns the photo, the
    mouth's row and nose tip to chin (rows)."""
    h = w = 480
    d, row = 140.0, 240.0
    rows, cols = np.mgrid[0:h, 0:w].astype(np.float64)
    edge = 140 + 0.004 * (rows - row) ** 2  # the lips in front at the mouth's row
    grey = np.full((h, w), 200.0)
    behind = cols - edge
    grey[(np.abs(rows - row) <= 1.5) & (behind >= 0) & (behind <= 0.35 * d)] -= line
    img = np.full((h, w, 3), 235, np.uint8)  # a plain light backdrop
    face = (cols >= edge) & (rows > 20) & (rows < h - 20)
    img[face] = np.stack([grey, 0.8 * grey, 0.7 * grey], axis=-1)[face].astype(np.uint8)
    return Photo.of(img), row, d


def test_a_lip_line_gives_the_corner_at_its_end() -> None:
    lined, row, d = _lined_profile(40.0)
    found = mouth_corner(lined, "left", row, d)
    assert found is not None and found.found, found
    assert found.darkness >= LIP_LINE_MIN_DARKNESS[1]
    assert found.depth == pytest.approx(0.35, abs=0.05)
    assert found.point[1] == pytest.approx(row, abs=2.0)


def test_a_synthetic_heads_flat_mouth_takes_no_row() -> None:
    """A synthetic head's painted lip line ends at its flat mouth's corner, a few pixels behind
    the lips: no profile shows a line behind that (the black-hat answers the shading that
    fades back from the lips, which was taken for one), and the fit keeps eq. 1's depth (the
    fit with the default is the fit without the mouth corners)."""
    import facers
    from facers.fit.truth import subject_keypoints

    sub = facers.synthetic_subject(3, size=512)
    kp = subject_keypoints(sub)
    on = Fit(sub.front, sub.left, sub.right, keypoints=kp, texture=False)
    corners = on.result("constraints").mouth_corners
    assert set(corners) == {"left", "right"}
    # the black-hat sees a line leave the lips (the shading fading back from them) ...
    assert max(m.contrast for m in corners.values()) >= LIP_LINE_MIN_CONTRAST, dict(corners)
    # ... but the skin above and below it is as dark as it: no line, no corner
    assert all(not m.found for m in corners.values()), dict(corners)
    assert all(m.darkness < LIP_LINE_MIN_DARKNESS[1] for m in corners.values()), dict(corners)
    off = Fit(sub.front, sub.left, sub.right, keypoints=kp, texture=False, mouth_corners=False)
    np.testing.assert_array_equal(
        on.result("deformation").vertices, off.result("deformation").vertices
    )


def test_the_mouths_rows_are_local_after_the_prior() -> None:
    """After the shape prior the mouth's keypoint rows (the front's corners in x, a profile's
    in z) are interpolated with half eq. 3's kernel, the other rows near them held
    (:func:`facers.fit.deformation._interpolate_local`): the corners go as far as with eq. 3
    alone, the cheek beside them (what the three-quarter views' outline is) moves far less,
    and the rows held stay put."""
    from facers.fit import deformation as deformation_mod
    from facers.fit.constraints import ConstraintSet
    from facers.head import load_generic

    head = load_generic()
    v = head.vertices.astype(np.float64)
    sig = 0.1 * float(np.ptp(v[:, 1]))
    corners = [head.landmarks["mouth_corner_L"], head.landmarks["mouth_corner_R"]]
    held = [head.landmarks[k] for k in ("chin", "nose_tip", "subnasale", "upper_lip_mid")]
    ids = np.array(corners + corners + held, np.int64)
    t = np.full((len(ids), 3), np.nan)
    t[:2, 0] = v[corners, 0] * 0.85  # the front's corners 15 % nearer the midline
    t[2:4, 2] = v[corners, 2] - 0.06  # a profile's corners 0.06 deeper
    t[4:, :] = v[held]
    source = np.array(["learned_keypoints"] * 2 + ["keypoints"] * 6)
    view = np.array(["front"] * 2 + ["left", "right"] + ["front"] * 4)
    rows = ConstraintSet(ids, t, np.ones(len(ids)), source, view)
    local = deformation_mod._local_rows(rows, head)
    assert local[:2, 0].all() and local[2:4, 2].all() and not local[4:].any()
    plain = deformation_mod.interpolate(v, rows, sig, "none").astype(np.float64)
    mine = deformation_mod._interpolate_local(v, rows, sig, "none", head).astype(np.float64)
    for got in (plain, mine):  # the corners move inwards and back either way
        assert (np.abs(got[corners, 0]) < np.abs(v[corners, 0]) - 0.01).all()
        assert (got[corners, 2] < v[corners, 2] - 0.02).all()
    moved = lambda w: np.linalg.norm(w - v, axis=1)  # noqa: E731
    assert moved(mine)[corners].min() > 0.8 * moved(plain)[corners].min()
    skin = np.zeros(len(v), bool)
    skin[np.unique(head.triangles)] = True
    d = np.min([np.linalg.norm(v - v[c], axis=1) for c in corners], axis=0)
    cheek = skin & (d > 0.12) & (d < 0.25) & (np.abs(v[:, 0]) > np.abs(v[corners[0], 0]))
    cheek &= v[:, 2] > 0.2
    assert cheek.sum() > 50
    assert moved(mine)[cheek].mean() < 0.6 * moved(plain)[cheek].mean()
    assert moved(mine)[held].max() < moved(plain)[held].max() + 0.002
    deformation_mod.LOCAL_MOUTH, was = False, deformation_mod.LOCAL_MOUTH
    try:
        np.testing.assert_array_equal(
            deformation_mod._interpolate_local(v, rows, sig, "none", head), plain
        )
    finally:
        deformation_mod.LOCAL_MOUTH = was
