"""facers.fit.residuals: a fitted face measured against its photos, line by line; and
facers.fit.fit_of_face: a Fit of a loaded face's own photos."""

from __future__ import annotations

from pathlib import Path

import facers
import numpy as np
import pytest
from facers.fit import RecordedDetector, fit_of_face, residuals
from facers.fit.report import normalized_keypoints
from facers.fit.truth import subject_keypoints
from facers.overlay import contour_lines

SIZE = 320


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(3, size=SIZE)


@pytest.fixture(scope="module")
def fitted(subject: facers.SyntheticSubject) -> facers.Face:
    """Fitted with the subject's true keypoints (all the user's)."""
    return facers.customize(
        subject.front, subject.left, subject.right, keypoints=subject_keypoints(subject),
        texture=False,
    )  # fmt: skip


@pytest.fixture(scope="module")
def detected(subject: facers.SyntheticSubject) -> facers.Face:
    """Fitted with the detector's keypoints, the user's chin on the front photo."""
    chin = subject_keypoints(subject)["front"]["chin"]
    return facers.customize(
        subject.front, subject.left, subject.right, keypoints={"front": {"chin": chin}},
        texture=False,
    )  # fmt: skip


def _shifted(face: facers.Face, dx: float) -> facers.Face:
    """The face moved by ``dx`` model units along x (the front photo sees it; the profiles do
    not)."""
    moved = face.with_vertices(face.vertices + np.array([dx, 0.0, 0.0], np.float32))
    return facers.Face(moved, face.photos, face.projection, face.report)


def test_rows_cover_every_drawn_line_and_keypoint(fitted: facers.Face) -> None:
    rows = residuals(fitted)
    assert [r.px for r in rows] == sorted((r.px for r in rows), reverse=True)
    assert {r.kind for r in rows} == {"line", "keypoint", "silhouette"}
    for view in ("front", "left", "right"):
        lines = {r.name for r in rows if r.kind == "line" and r.view == view}
        assert lines == {name for name, _, _ in contour_lines(fitted, view)}, view
        assert sum(r.kind == "silhouette" and r.view == view for r in rows) == 1
    # the synthetic photos' edges are where the fitted lines are: a few pixels at most
    eyes = [r for r in rows if r.kind == "line" and r.name in ("eye_L", "eye_R", "mouth")]
    assert max(r.px for r in eyes) < 3.0
    assert all(r.px < 3.0 for r in rows if r.kind == "silhouette")


def test_keypoint_rows_are_the_distance_to_their_landmark(fitted: facers.Face) -> None:
    rows = {(r.view, r.name): r for r in residuals(fitted) if r.kind == "keypoint"}
    kp = normalized_keypoints(fitted)
    at = fitted.projection.normalized("front", fitted.vertices[fitted.landmarks["chin"]])[0]
    assert rows["front", "chin"].px == pytest.approx(
        np.hypot(*(np.array(kp["front"]["chin"]) - at))
    )
    assert rows["front", "chin"].detail["source"] == "user"
    top = fitted.projection.normalized("left", fitted.vertices[fitted.landmarks["head_top"]])[0]
    assert rows["left", "head_top"].detail["components"] == "row"
    assert rows["left", "head_top"].px == pytest.approx(abs(kp["left"]["head_top"][1] - top[1]))
    assert ("front", "right_cheek") not in rows  # no landmark: nothing to measure


def test_a_shifted_face_shows_in_the_front_rows_only(fitted: facers.Face) -> None:
    shift_px = 6.0
    moved = _shifted(fitted, shift_px / fitted.projection.scale)
    before = {(r.kind, r.view, r.name): r.px for r in residuals(fitted)}
    after = {(r.kind, r.view, r.name): r.px for r in residuals(moved)}
    assert after["silhouette", "front", "outline"] == pytest.approx(shift_px, abs=1.5)
    assert (
        after["keypoint", "front", "left_eye_inner"]
        > before["keypoint", "front", "left_eye_inner"] + 3
    )
    # a line's residual: the distance to the nearest edge (the face's outline, here)
    assert after["line", "front", "front_contour"] > before["line", "front", "front_contour"] + 4
    for key in before:
        # x is not seen from the side (but the neck and the outline are cut at x = 0 there)
        if key[1] != "front" and key[2] not in ("neck", "outline"):
            assert after[key] == pytest.approx(before[key], abs=1e-6), key


def test_residuals_want_a_fitted_face() -> None:
    with pytest.raises(facers.InputError, match=r"fitted facers\.Face"):
        residuals(facers.load_generic())  # type: ignore[arg-type]


def test_fit_of_a_loaded_face_starts_from_its_keypoints(
    detected: facers.Face, tmp_path: Path
) -> None:
    face = facers.load(detected.save(tmp_path / "d.face"))
    fit = fit_of_face(face)
    # the user's keypoints stay the user's, in the face's own photos' pixels
    assert list(fit.keypoints["front"]) == ["chin"] and fit.keypoints["left"] == {}
    unedited = fit.result("face")
    height = float(np.ptp(face.vertices[:, 1]))
    err = np.linalg.norm(unedited.vertices - face.vertices, axis=1) / height
    assert np.median(err) < 0.003 and err.max() < 0.03, (np.median(err), err.max())
    recorded = normalized_keypoints(face)
    assert fit.result("detect_left").token == recorded["left"].token  # replayed, not detected
    # A moved keypoint: that view is detected again (by the heuristic), the others replayed,
    # and the Fit gives what a fresh fit of those photos with those keypoints gives.
    chin = fit.keypoints["front"]["chin"]
    fit.set_keypoint("front", "nose_tip", recorded["front"]["nose_tip"])
    fit.set_keypoint("front", "chin", (chin[0], chin[1] + 6.0))
    assert fit.stale()[0] == "detect_front"
    assert fit.result("detect_left").token == recorded["left"].token
    moved = fit.result("face")
    assert fit.result("detect_front").source["chin"] == "user"
    detector = fit.options.keypoints.detector
    assert isinstance(detector, RecordedDetector)
    p = face.photos
    fresh = facers.customize(
        p["front"], p["left"], p["right"], keypoints=fit.keypoints, detector=detector,
        texture=False,
    )  # fmt: skip
    np.testing.assert_array_equal(moved.vertices, fresh.vertices)
    assert not np.array_equal(moved.vertices, unedited.vertices)


def test_recorded_detector_checks_its_views(detected: facers.Face) -> None:
    recorded = normalized_keypoints(detected)
    with pytest.raises(facers.InputError, match="no keypoints for left"):
        RecordedDetector({"front": recorded["front"], "right": recorded["right"]})
    with pytest.raises(facers.InputError, match=r"fitted facers\.Face"):
        fit_of_face(facers.load_generic())  # type: ignore[arg-type]
    # a recorded view is given back as it was while its user points are the recorded ones
    d = RecordedDetector(recorded)
    photo = facers.fit.Photo.of(detected.photos["left"])
    assert d.detect(photo, "left", {}) is recorded["left"]
    other = d.detect(photo, "left", {"chin": (recorded["left"]["chin"][0], 200.0)})
    assert other["chin"] == (recorded["left"]["chin"][0], 200.0)
    assert other.source["chin"] == "user"
