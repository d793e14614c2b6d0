"""The snakes of the fit's constraint stage (facers.fit.constraints): a front line's snake starts
where the keypoints put it, a closed line pinned at its corners keeps them, the profile's snake
runs on the face only, and the default lines are the ones SNAKE_LINES names."""

from __future__ import annotations

import cv2
import facers
import numpy as np
import pytest
from facers.fit import Fit
from facers.fit.constraints import PROFILE_FROM, SNAKE_ANCHORS, SNAKE_LINES, _anchored, _snake_line

SIZE = 384


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(3, size=SIZE)


@pytest.fixture(scope="module")
def fitted(subject: facers.SyntheticSubject) -> Fit:
    fit = Fit(subject.front, subject.left, subject.right, texture=False)
    fit.run()
    return fit


def _almond(half_width: float, half_height: float, n: int = 40) -> np.ndarray:
    """An eye-like closed outline about (100, 100): two arcs meeting in sharp corners."""
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    lids = half_height * np.sin(t) * np.abs(np.sin(t))  # meet at the corners at an angle
    return np.stack([100 + half_width * np.cos(t), 100 - lids], axis=1)


def test_a_pinned_closed_line_keeps_its_corners_and_finds_the_contour() -> None:
    image = np.full((200, 200), 200, np.uint8)
    truth = _almond(50, 14, 400)
    cv2.fillPoly(image, [np.round(truth).astype(np.int32)], 60)
    init = _almond(50, 22)  # the same corners, lids 8 px too far out
    pins = np.array([0, 20])  # the two corners (t = 0 and π)
    pinned, residual, _, _ = _snake_line(image, init, True, 16.0, pins)
    free, _, _, _ = _snake_line(image, init, True, 16.0)
    assert np.array_equal(pinned[pins], init[pins])
    assert np.hypot(*(free[pins] - init[pins]).T).max() > 0.5  # a free closed snake rounds them
    # the lids found: every point within 2 px of the true outline
    dist = np.min(np.hypot(*(pinned[:, None, :] - truth[None]).transpose(2, 0, 1)), axis=1)
    assert dist.max() < 2.0 and residual < 1.0


def test_a_front_snake_starts_at_its_keypoints(fitted: Fit) -> None:
    aligned = fitted.result("align")
    cons = fitted.result("constraints").constraints
    kp = cons.of("learned_keypoints") + cons.of("keypoints") + cons.of("user_keypoints")
    head, proj = aligned.head, aligned.projection
    for line in ("eye_L", "mouth"):
        ids = head.feature_lines[line]
        start = proj.normalized("front", aligned.vertices[ids])
        init, owned = _anchored(line, "front", start, ids, aligned, kp)
        corners = [head.landmarks[lm] for lm in SNAKE_ANCHORS[line]]
        assert owned.sum() == len(corners) and set(ids[owned]) == set(corners)
        for i in corners:
            row = np.flatnonzero((kp.ids == i) & (kp.view == "front"))[0]
            t = kp.targets[row]
            want = (proj.cols["front"] + proj.scale * t[0], proj.rows["front"] - proj.scale * t[1])
            assert np.allclose(init[np.flatnonzero(ids == i)[0]], want, atol=1e-9)
        # a similarity: the line keeps its shape
        d0, d1 = np.diff(start, axis=0), np.diff(init, axis=0)
        ratio = np.hypot(*d1.T) / np.maximum(np.hypot(*d0.T), 1e-12)
        assert np.ptp(ratio[np.hypot(*d0.T) > 1e-6]) < 1e-6
    # a profile snake is not anchored to the front keypoints
    ids = head.feature_lines["side_contour"]
    start = proj.normalized("left", aligned.vertices[ids])
    init, owned = _anchored("side_contour", "left", start, ids, aligned, kp)
    assert init is start and not owned.any()


def test_the_default_lines_run_and_only_those(fitted: Fit) -> None:
    assert fitted.options.constraints.snake_lines == SNAKE_LINES
    face = fitted.face
    assert set(face.report["lines"]) == set(SNAKE_LINES)
    cons = fitted.result("constraints").constraints
    snake_rows = cons.of("snakes")
    assert (len(snake_rows) > 0) == bool(SNAKE_LINES)
    line_ids = {int(i) for n in SNAKE_LINES for i in face.feature_lines[n]}
    assert set(snake_rows.ids.tolist()) <= line_ids
    # the eye corners are the keypoints' rows, not the snake's
    corners = {face.landmarks[lm] for n in SNAKE_LINES for lm in SNAKE_ANCHORS.get(n, ())}
    assert not corners & set(snake_rows.ids.tolist())


def test_the_profile_snake_runs_on_the_face_only(subject: facers.SyntheticSubject) -> None:
    fit = Fit(subject.front, subject.left, subject.right, texture=False,
              snake_lines=("side_contour",))  # fmt: skip
    report = fit.run().report["lines"]["side_contour"]
    head, v = fit.head, fit.result("align").vertices
    ids = head.feature_lines["side_contour"]
    front = int((v[ids, 2] >= v[head.landmarks[PROFILE_FROM], 2]).sum())
    assert 0 < front < len(ids)
    assert report["left"]["points"] == report["right"]["points"] == front
    rows = fit.result("constraints").constraints.of("snakes")
    assert (v[rows.ids, 2] >= v[head.landmarks[PROFILE_FROM], 2]).all()


def test_snake_anchors_off_starts_at_eq1(subject: facers.SyntheticSubject) -> None:
    fit = Fit(subject.front, subject.left, subject.right, texture=False,
              snake_lines=("mouth",), snake_anchors=False)  # fmt: skip
    fit.run()
    rows = fit.result("constraints").constraints.of("snakes")
    corners = {fit.head.landmarks[lm] for lm in SNAKE_ANCHORS["mouth"]}
    assert corners <= set(rows.ids.tolist())  # unanchored, the corners take snake rows too
