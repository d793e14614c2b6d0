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
    """Eq. 1 and the alignment only: the mesh the ears are registered on (the constraints
    stage registers them before the shape prior, so no prior here: with the prior's mean mode
    the few keypoint rows left move the ears off the generic's, which the synthetic ears are)."""
    return customize(
        subject.front, subject.left, subject.right, keypoints=subject_keypoints(subject),
        landmarks=False, silhouettes=False, ears=False, mouth_corners=False, texture=False,
        prior="none",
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


def _rendered_photo(face: Face, view: str, turn: float) -> tuple[Any, Any, Any, Any]:
    """The mesh itself rendered (grey, shaded) as ``view``'s photo with its ear turned by
    ``turn`` degrees about the ear's box centre in the photo's plane; the unturned points,
    depths and ear for :func:`register_ear`."""
    from facers.render import Camera, render

    v = face.vertices.astype(np.float64)
    proj = face.projection
    pts = proj.normalized(view, v)
    depth = (-1.0 if view == "left" else 1.0) * proj.scale * v[:, 0]
    ear = _ear(face, view)
    lo, hi = pts[ear].min(0), pts[ear].max(0)
    c = 0.5 * (lo + hi)
    a = np.deg2rad(turn)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = pts.copy()
    moved[ear] = c + (pts[ear] - c) @ rot.T
    h, w = face.photos[view].shape[:2]
    cam = Camera(
        rotation=np.eye(3), translation=np.zeros(3), focal=1.0, principal=np.zeros(2),
        width=w, height=h,
    )  # fmt: skip
    verts = np.column_stack([moved, depth - depth.min() + 1.0]).astype(np.float32)
    photo = render(verts, face.triangles, camera=cam, background=(0, 0, 0))
    return photo, pts, depth, ear


def test_register_ear_finds_a_turned_ear(aligned: Face) -> None:
    """An ear turned in the photo's plane is found turned (the nearest angle searched), and
    the match maps the mesh's ear onto it; with no turn searched it is found worse."""
    photo, pts, depth, ear = _rendered_photo(aligned, "left", 10.0)
    reach = 10.0
    turned = register_ear(photo, pts, depth, aligned.triangles, ear, reach)
    upright = register_ear(photo, pts, depth, aligned.triangles, ear, reach, angles=(0.0,))
    assert turned.angle == 10.0 and abs(turned.scale - 1.0) < 0.05
    assert turned.score > upright.score
    lo, hi = pts[ear].min(0), pts[ear].max(0)
    c = 0.5 * (lo + hi)
    a = np.deg2rad(10.0)
    truth = c + (pts[ear] - c) @ np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]).T
    err = float(np.sqrt(np.mean(np.sum((turned.apply(pts[ear]) - truth) ** 2, axis=1))))
    assert err < 2.0
    # the angles searched are reported
    assert turned.to_json()["angle_deg"] == 10.0


def test_search_ear_gives_one_match_per_angle(aligned: Face) -> None:
    from facers.ears import best_match, search_ear

    photo, pts, depth, ear = _rendered_photo(aligned, "left", 0.0)
    found = search_ear(photo, pts, depth, aligned.triangles, ear, 10.0, angles=(-5.0, 0.0, 5.0))
    assert [m.angle for m in found] == [-5.0, 0.0, 5.0]
    assert best_match(found).angle == 0.0
    with pytest.raises(InputError, match="matches"):
        best_match(())


def test_ear_angles_turn_the_lobe_forward_in_both_profiles() -> None:
    """Forward (the lobe towards the face) is clockwise on the screen in the left profile and
    anticlockwise in the right: the right's angles are the left's negated, and reach farther
    forward than back."""
    from facers.fit.constraints import ear_angles

    left, right = ear_angles("left", 25.0, 5.0), ear_angles("right", 25.0, 5.0)
    assert right == tuple(-a for a in left) and 0.0 in left
    assert max(left) == 25.0 and min(left) == -5.0
    # a clockwise turn (positive angle) moves a point below the centre to the image's left
    m = EarMatch((0.0, 0.0), 1.0, (0.0, 0.0), 1.0, angle=max(left))
    assert m.apply([[0.0, 10.0]])[0, 0] < 0
