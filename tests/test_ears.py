"""Ear registration (facers.ears): the synthetic subjects' ears are found where they are."""

from __future__ import annotations

from typing import Any

import facers
import numpy as np
import pytest
from facers.ears import EAR_MIN_SCORE, EarMatch, orientation_field, register_ear
from facers.errors import InputError
from facers.face import Face
from facers.fit import customize
from facers.fit.mesh import component
from facers.fit.truth import subject_keypoints, subject_truth

SIZE = 512


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    # seed 0: its ears are the smallest and highest of seeds 0-4 against the generic's
    return facers.synthetic_subject(0, size=SIZE)


@pytest.fixture(scope="module")
def aligned(subject: facers.SyntheticSubject) -> Face:
    """Eq. 1 and the alignment only: the mesh the ears are registered on."""
    return customize(
        subject.front, subject.left, subject.right, keypoints=subject_keypoints(subject),
        landmarks=False, silhouettes=False, ears=False, mouth_corners=False, texture=False,
    )  # fmt: skip


def _ear(face: Face, view: str) -> Any:
    line = face.feature_lines["ear_L" if view == "left" else "ear_R"]
    return np.flatnonzero(component(face, int(line[0])))


def _register(face: Face, view: str, photo: Any = None) -> EarMatch:
    v = face.vertices.astype(np.float64)
    proj = face.projection
    depth = (-1.0 if view == "left" else 1.0) * proj.scale * v[:, 0]
    return register_ear(
        face.photos[view] if photo is None else photo, proj.normalized(view, v), depth,
        face.triangles, _ear(face, view), 0.2 * (proj.scale * float(np.ptp(v[:, 1]))),
    )  # fmt: skip


@pytest.mark.parametrize("view", ["left", "right"])
def test_register_ear_finds_the_true_ear(
    subject: facers.SyntheticSubject, aligned: Face, view: str
) -> None:
    match = _register(aligned, view)
    ear = _ear(aligned, view)
    proj = aligned.projection
    truth = proj.transforms[view].apply(subject.project(view, subject.mesh[ear]))
    mesh = proj.normalized(view, aligned.vertices[ear].astype(np.float64))
    found = match.apply(mesh)
    # the similarity puts the mesh's ear on the photo's within a pixel and a half (RMS; the
    # generic ear's shape is not the subject's), much closer than it started
    err = float(np.sqrt(np.mean(np.sum((found - truth) ** 2, axis=1))))
    before = float(np.sqrt(np.mean(np.sum((mesh - truth) ** 2, axis=1))))
    assert match.score > 0.4
    assert err < 1.5
    assert err < 0.4 * before


def test_a_blank_photo_gives_no_usable_match(aligned: Face) -> None:
    blank = np.full_like(aligned.photos["left"], 200)
    match = _register(aligned, "left", blank)
    assert match.score < EAR_MIN_SCORE
    assert not match.to_json()["used"]


def test_an_ear_off_the_photo_is_an_error(aligned: Face) -> None:
    v = aligned.vertices.astype(np.float64)
    pts = aligned.projection.normalized("left", v)
    with pytest.raises(InputError, match="ear"):
        register_ear(
            aligned.photos["left"], pts + np.array([10_000.0, 0.0]), v[:, 0], aligned.triangles,
            _ear(aligned, "left"), 20.0,
        )  # fmt: skip
    with pytest.raises(InputError, match="ear"):
        register_ear(aligned.photos["left"], pts, v[:, 0], aligned.triangles, np.arange(2), 20.0)


def test_orientation_field_ignores_polarity() -> None:
    img = np.zeros((40, 40), np.uint8)
    img[:, 20:] = 200
    a = orientation_field(img, 1.0)
    b = orientation_field(255 - img, 1.0)
    assert a.shape == (40, 40, 2)
    np.testing.assert_allclose(a, b, atol=1e-3)
    # a vertical edge: gx dominates, so the first channel is positive there
    assert a[20, 19:21, 0].min() > 0


def test_customize_reports_and_uses_the_ears(subject: facers.SyntheticSubject) -> None:
    kp = subject_keypoints(subject)
    photos = (subject.front, subject.left, subject.right)
    with_ears = customize(*photos, keypoints=kp)
    without = customize(*photos, keypoints=kp, ears=False)
    report = with_ears.report["ears"]
    assert set(report) == {"left", "right"} and all(r["used"] for r in report.values())
    assert without.report["ears"] == {}

    def err(face: Face) -> float:
        d = face.vertices - subject_truth(face, subject)
        return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))

    # measured 0.63 at 512² (subject 0, true keypoints)
    assert err(with_ears) < 0.8 * err(without)


def test_the_search_box_excludes_shifts_outside_it(aligned: Face) -> None:
    """A box of shifts that leaves out the true ear's finds no usable match; one holding it
    finds the same ear as the symmetric reach (an ear ahead of the face is not searched)."""
    v = aligned.vertices.astype(np.float64)
    proj = aligned.projection
    depth = -proj.scale * v[:, 0]
    pts = proj.normalized("left", v)
    reach = 0.2 * (proj.scale * float(np.ptp(v[:, 1])))
    args = (aligned.photos["left"], pts, depth, aligned.triangles, _ear(aligned, "left"))
    free = register_ear(*args, reach)
    sx, sy = free.shift
    assert free.usable
    held = register_ear(*args, (sx - 5.0, sx + 5.0, sy - 5.0, sy + 5.0))
    assert held.usable and np.hypot(*np.subtract(held.shift, free.shift)) < 1.0
    # the true shift lies 10+ px outside this box: its peak is beyond it
    box = (sx + 10.0, sx + 10.0 + reach, sy - reach, sy + reach)
    away = register_ear(*args, box)
    # whatever it finds lies in the box (never the true ear, outside it)
    assert box[0] - 1 <= away.shift[0] <= box[1] + 1 or away.score <= -1.0
    assert away.score < free.score
    with pytest.raises(InputError, match="reach"):
        register_ear(*args, (5.0, -5.0, 0.0, 1.0))


def test_ear_reach_searches_behind_the_face() -> None:
    """Behind the face is +x in the left profile (the nose at the image's left), −x in the
    right; the search reaches farther behind than ahead."""
    from facers.fit.constraints import ear_reach

    lo, hi, up, down = ear_reach("left", 100.0)
    assert hi > 5 * -lo > 0 and up == -down
    lo_r, hi_r, _, _ = ear_reach("right", 100.0)
    assert (lo_r, hi_r) == (-hi, -lo)
