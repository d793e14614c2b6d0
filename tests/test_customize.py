"""customize (the fit's stages end to end): a synthetic subject fitted, the .face file, bad
input and the CLI."""

from __future__ import annotations

import json
import zipfile
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
import pytest
from facers.cli import main
from facers.errors import FacersIOError, InputError
from facers.face import Face
from facers.facefile import FACE_FORMAT, load
from facers.fit import customize
from facers.fit.deformation import _planar_component
from facers.fit.files import fit_outputs
from facers.fit.truth import subject_keypoints, subject_truth
from subject_files import write_photos

SIZE = 512


def _rms(a: Any, b: Any) -> float:
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(3, size=SIZE)


@pytest.fixture(scope="module")
def keypoints(subject: facers.SyntheticSubject) -> dict[str, Any]:
    return subject_keypoints(subject)


@pytest.fixture(scope="module")
def face(subject: facers.SyntheticSubject, keypoints: dict[str, Any]) -> Face:
    return customize(subject.front, subject.left, subject.right, keypoints=keypoints)


@pytest.fixture(scope="module")
def eq1(subject: facers.SyntheticSubject, keypoints: dict[str, Any]) -> Face:
    """Eq. 1 alone (benches/bench_customize.py's baseline ``EQ1_ONLY``): nothing interpolated,
    no snakes, no shape prior (with the default prior and snakes the "eq. 1" fit took in the
    prior's MAP fit to the snake rows: 0.0136 against 0.0092 here)."""
    return customize(
        subject.front, subject.left, subject.right, keypoints=keypoints, landmarks=False,
        silhouettes=False, ears=False, snake_lines=(), prior="none", texture=False,
    )  # fmt: skip


def test_face_is_a_head(face: Face) -> None:
    generic = facers.load_generic()
    assert isinstance(face, facers.Head)
    assert face.vertices.shape == generic.vertices.shape and face.vertices.dtype == np.float32
    assert np.isfinite(face.vertices).all()
    assert np.array_equal(face.triangles, generic.triangles)
    assert face.pose("happy").shape == face.vertices.shape
    img = facers.render(face.vertices, face.triangles, view="front", size=64)
    assert img.shape == (64, 64, 3)
    assert set(face.photos) == {"front", "left", "right"}


def test_eq1_beats_the_generic_head(subject: facers.SyntheticSubject, eq1: Face) -> None:
    truth = subject_truth(eq1, subject)
    generic = facers.load_generic().vertices
    assert _rms(eq1.vertices, truth) < _rms(generic, truth)
    # within 1.5 % of the head height (measured 0.5 %)
    assert _rms(eq1.vertices, truth) < 0.015 * np.ptp(truth[:, 1])


def test_projection_maps_landmarks_near_the_truth(
    subject: facers.SyntheticSubject, face: Face
) -> None:
    for view in ("front", "left", "right"):
        true = subject.landmark_pixels(view)
        names = [n for n in face.landmarks if not n.endswith("_R" if view == "left" else "_L")]
        if view == "front":
            names = list(face.landmarks)
        got = face.project(view, face.vertices[[face.landmarks[n] for n in names]])
        err = np.hypot(*(got - np.array([true[n] for n in names])).T)
        assert err.mean() < 0.015 * SIZE, (view, err.mean())  # measured ≈ 3 px at 512²


def test_feature_lines_land_near_their_true_projections(
    subject: facers.SyntheticSubject, face: Face
) -> None:
    for view, names in (("front", ("eye_L", "mouth", "brow_R")), ("left", ("side_contour",))):
        for name in names:
            ids = face.feature_lines[name]
            got = face.project(view, face.vertices[ids])
            err = np.hypot(*(got - subject.project(view, subject.mesh[ids])).T).mean()
            assert err < 6.0, (view, name, err)  # measured 1.6–4.4 px at 512²


def test_a_profile_eye_corner_places_its_landmark(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any], face: Face
) -> None:
    """The profile's eye corner constrains the outer eye corner's depth (and height): moved by
    the user, the fitted corner follows it in that photo."""
    moved = {view: dict(points) for view, points in keypoints.items()}
    col, row = moved["left"]["eye_corner"]
    moved["left"]["eye_corner"] = [col + 8.0, row]  # further back (the nose points left)
    fit = customize(subject.front, subject.left, subject.right, keypoints=moved, texture=False)
    corner = face.landmarks["eye_outer_L"]
    before = face.project("left", face.vertices[[corner]])[0]
    after = fit.project("left", fit.vertices[[corner]])[0]
    target = np.array([col + 8.0, row])
    assert np.hypot(*(after - target)) < 0.5 * np.hypot(*(before - target))
    assert after[0] - before[0] > 5.0


def test_profile_snake_on_request(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any]
) -> None:
    """The profile's snake runs when asked for (not by default, see SNAKE_LINES)."""
    face = customize(
        subject.front, subject.left, subject.right, keypoints=keypoints,
        snake_lines=("side_contour",), texture=False,
    )  # fmt: skip
    assert face.report["lines"]["side_contour"]["left"]["residual_px"] < 2.0


def test_silhouette_mask_is_exact_to_a_pixel(subject: facers.SyntheticSubject) -> None:
    from facers.fit.photos import refine_mask as _refined_mask
    from facers.fit.photos import segment_foreground

    for view in ("front", "left"):
        photo = subject.photo(view)
        coarse = segment_foreground(photo)
        mask = _refined_mask(photo, coarse)
        p = subject.project(view)
        true = np.zeros(mask.shape, np.uint8)
        for tri in np.round(p[subject.head.triangles] * 4).astype(np.int32):
            cv2.fillConvexPoly(true, tri, 1, shift=2)
        errs: dict[str, list[int]] = {"refined": [], "coarse": []}
        for r in np.flatnonzero(true.any(axis=1)):
            want = np.flatnonzero(true[r])
            for name, m in (("refined", mask), ("coarse", coarse)):
                got = np.flatnonzero(m[r])
                if len(got) == 0:  # the last row of the neck cut
                    continue
                errs[name] += [abs(got.min() - want.min()), abs(got.max() - want.max())]
        # measured at 512²: 0.67 px mean (1.8–2.0 px before refinement)
        assert np.mean(errs["refined"]) < 1.0 < np.mean(errs["coarse"]), view


def test_silhouettes_help(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any], face: Face
) -> None:
    """The silhouette constraints are many and bring the fit closer to the truth: by 10 % or
    more in eq. 3 from eq. 1's mesh (the paper's path: no prior, no mouth corners' depth),
    and still with the shape prior (the default; fitted to fewer rows, the prior alone
    already gets closer to the truth)."""
    assert sum(face.report["silhouette_constraints"].values()) > 100
    photos = (subject.front, subject.left, subject.right)
    fits = {
        (prior, sil): customize(
            *photos,
            keypoints=keypoints,
            silhouettes=sil,
            prior=prior,
            texture=False,
            mouth_corners=prior != "none",
        )
        for prior, sil in (("none", True), ("none", False), ("ict", False))
    }
    fits[("ict", True)] = face
    err = {k: _rms(f.vertices, subject_truth(f, subject)) for k, f in fits.items()}
    assert err[("none", True)] < 0.9 * err[("none", False)]
    assert err[("ict", True)] < err[("ict", False)]


def test_fit_beats_eq1(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any], face: Face, eq1: Face
) -> None:
    eq1_err = _rms(eq1.vertices, subject_truth(eq1, subject))
    # the paper's path (prior="none", no mouth corners' depth): measured 0.55 of eq. 1's error
    # (subject 3, 512², true keypoints; 0.436 over 20 subjects at 1024² in
    # benches/bench_customize.py)
    paper = customize(subject.front, subject.left, subject.right, keypoints=keypoints,
                      prior="none", mouth_corners=False, texture=False)  # fmt: skip
    assert _rms(paper.vertices, subject_truth(paper, subject)) < 0.65 * eq1_err
    # With the shape prior (the default) the rows choose none of its modes: this synthetic
    # identity is the generic head with local bumps, not one of the prior's people (fitted with
    # all of them it measured 0.74; 0.445 against the paper's 0.436 over the 20 at 1024²;
    # facers.fit.deformation). The fit is then the one without the prior. (The default's mouth
    # corners' depth from the profiles costs this subject: its mouth is the generic head's,
    # flat, where real profiles show the corners deep: 0.0085 against 0.0050.)
    assert face.report["prior"]["modes"] == 0
    no_prior = customize(subject.front, subject.left, subject.right, keypoints=keypoints,
                         prior="none", texture=False)  # fmt: skip
    np.testing.assert_array_equal(face.vertices, no_prior.vertices)


def test_smoothing_beats_exact_interpolation(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any], face: Face
) -> None:
    """Eq. 3 through every measured displacement follows their noise: measured 0.0076 with
    ``smoothing=0`` against 0.0050 with the default (subject 3, 512²)."""
    exact = customize(subject.front, subject.left, subject.right, keypoints=keypoints,
                      smoothing=0, texture=False)  # fmt: skip
    truth = subject_truth(face, subject)
    assert _rms(face.vertices, truth) < 0.8 * _rms(exact.vertices, truth)
    # The user's keypoints are followed closely (λ = SMOOTHING["user_keypoints"]).
    pairs = (("front", "left_mouth", "mouth_corner_L"), ("left", "nose_tip", "nose_tip"))
    for view, name, lm in pairs:
        px = face.project(view, face.vertices[[face.landmarks[lm]]])[0]
        assert np.hypot(*(px - keypoints[view][name])) < 3.0, (view, name)


@pytest.mark.xfail(
    reason="the issue's target (≤ 30 % of eq. 1's error) is not met: 44.0 % with true keypoints, "
    "79.6 % automatic with the default learned front detector and the prior's mean mode "
    "(2026-12-25; 78.6 % without the mean mode; true front keypoints with detected profiles: "
    "54.7 %), 57.8 % with the heuristic one "
    "(20 subjects, 1024², the default prior; the paper's path 43.6 / 77.6 / 56.5 %); with true "
    "keypoints what is left is what no view observes (eq. 3 fed the true displacement at every "
    "constrained vertex: 34 %) and the rows' own error; automatically, keypoint misses (the "
    "learned detector, trained on real photos, stays near its mean face on a synthetic render: "
    "mouth and chin ~20 px low); subject 3 here: 0.55 (its rows choose none of the prior's "
    "modes); see benches/bench_customize.py",
    strict=True,  # when the target is met this fails: then remove the marker
)
def test_fit_meets_the_issue_target(
    subject: facers.SyntheticSubject, face: Face, eq1: Face
) -> None:
    fit_err = _rms(face.vertices, subject_truth(face, subject))
    assert fit_err <= 0.3 * _rms(eq1.vertices, subject_truth(eq1, subject))


def test_planar_component_interpolates() -> None:
    rng = np.random.default_rng(0)
    v = rng.normal(size=(200, 3))
    ids = np.flatnonzero(np.abs(v[:, 0]) < 0.3)[:30]
    flat = v.copy()
    flat[ids, 0] = 0.0  # the centres lie in the plane x = 0
    values = np.sin(flat[ids, 1]) + 0.1 * flat[ids, 2]
    out = _planar_component(flat, ids, values, 0.5)
    assert out.shape == (200,)
    assert np.allclose(out[ids], values, atol=1e-8)


def test_report_is_json(face: Face) -> None:
    text = json.dumps(face.report)
    back = json.loads(text)
    assert set(back["keypoints"]) == {"front", "left", "right"}
    assert back["keypoints"]["front"]["chin"]["source"] == "user"
    assert set(back["silhouette_constraints"]) == set(back["alignment_rms_px"]) == {
        "front", "left", "right",
    }  # fmt: skip
    from facers.deform import DEFAULT_SIGMA_RATIO
    from facers.fit.constraints import SMOOTHING

    interp = back["interpolation"]
    assert interp["smoothing"] == dict(SMOOTHING) and interp["affine"] == "none"
    assert interp["sigma"] == pytest.approx(
        DEFAULT_SIGMA_RATIO * np.ptp(facers.load_generic().vertices[:, 1]), rel=0.02
    )


def test_save_load_round_trip(face: Face, tmp_path: Path) -> None:
    path = face.save(tmp_path / "p.face")
    back = load(path)
    assert isinstance(back, Face)
    assert np.array_equal(back.vertices, face.vertices)
    assert np.array_equal(back.triangles, face.triangles)
    assert back.landmarks == face.landmarks
    for k, ids in face.feature_lines.items():
        assert np.array_equal(back.feature_lines[k], ids)
    for view in ("front", "left", "right"):
        assert np.array_equal(back.photos[view], face.photos[view])
        assert np.allclose(back.project(view), face.project(view))
    assert back.report == json.loads(json.dumps(face.report))
    assert np.allclose(back.pose("happy"), face.pose("happy"), atol=1e-6)
    assert facers.load(path).n_vertices == face.n_vertices


def _rewrite(src: Path, dst: Path, header: dict[str, Any] | None, drop: str | None = None) -> None:
    with np.load(src, allow_pickle=False) as z:
        members = {k: z[k] for k in z.files if k != drop}
    if header is not None:
        members["header"] = np.frombuffer(json.dumps(header).encode(), np.uint8)
    with open(dst, "wb") as fh:
        np.savez(fh, allow_pickle=False, **members)


def test_load_rejects_bad_files(face: Face, tmp_path: Path) -> None:
    good = face.save(tmp_path / "good.face")
    with np.load(good, allow_pickle=False) as z:
        header = json.loads(z["header"].tobytes())
    with pytest.raises(FacersIOError, match="no such file"):
        load(tmp_path / "missing.face")
    (tmp_path / "text.face").write_text("hello")
    with pytest.raises(FacersIOError, match=r"text\.face"):
        load(tmp_path / "text.face")
    data = good.read_bytes()
    (tmp_path / "cut.face").write_bytes(data[: len(data) // 2])
    with pytest.raises(FacersIOError, match=r"cut\.face"):
        load(tmp_path / "cut.face")
    _rewrite(good, tmp_path / "fmt.face", {**header, "format": "other"})
    with pytest.raises(FacersIOError, match=f"not a '{FACE_FORMAT}' file"):
        load(tmp_path / "fmt.face")
    _rewrite(good, tmp_path / "ver.face", {**header, "version": 99})
    with pytest.raises(FacersIOError, match="version 99"):
        load(tmp_path / "ver.face")
    _rewrite(good, tmp_path / "drop.face", None, drop="vertices")
    with pytest.raises(FacersIOError, match="member 'vertices': missing"):
        load(tmp_path / "drop.face")
    assert zipfile.is_zipfile(good)


def test_bad_input(subject: facers.SyntheticSubject, tmp_path: Path) -> None:
    with pytest.raises(FacersIOError, match="no such file"):
        customize(tmp_path / "nope.png", subject.left, subject.right)
    kp = tmp_path / "kp.json"
    kp.write_text(json.dumps({"front": {"nose_tipp": [10, 10]}}))
    with pytest.raises(InputError, match="nose_tipp"):
        customize(subject.front, subject.left, subject.right, keypoints=kp)
    with pytest.raises(InputError, match=r"snake_lines: unknown feature line\(s\) eyebrow_L"):
        customize(subject.front, subject.left, subject.right, snake_lines=("eyebrow_L",))
    with pytest.raises(InputError, match=r"^smoothing: unknown source\(s\) ear; expected"):
        customize(subject.front, subject.left, subject.right, smoothing={"ear": 1.0})
    with pytest.raises(InputError, match=r"^smoothing: silhouettes must be a number >= 0"):
        customize(subject.front, subject.left, subject.right, smoothing={"silhouettes": -1})


def test_cli_fit(
    subject: facers.SyntheticSubject, keypoints: dict[str, Any], tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
) -> None:  # fmt: skip
    photos = write_photos(subject, tmp_path)
    kp = tmp_path / "kp.json"
    kp.write_text(json.dumps(keypoints))
    out = tmp_path / "person.face"
    argv = ["fit", "--front", str(photos["front"]), "--left", str(photos["left"]),
            "--right", str(photos["right"]), "--keypoints", str(kp), "-o", str(out)]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "wrote" in printed and "person.report.json" in printed
    targets = fit_outputs(out)
    assert sorted(p.name for p in targets.values()) == sorted(
        ["person.face", "person.front.png", "person.left.png", "person.right.png",
         "person.report.json", "person.texture.png"]
    )  # fmt: skip
    for view in ("front", "left", "right"):
        img = cv2.imread(str(targets[view]))
        assert img.shape == (SIZE, SIZE, 3)
        assert np.any(img != cv2.imread(str(photos[view])))  # something was drawn
    report = json.loads(targets["report"].read_text())
    assert report["inputs"]["front"] == str(photos["front"])
    assert load(out).n_vertices == facers.load_generic().n_vertices


def test_cli_fit_bad_input_writes_nothing(
    subject: facers.SyntheticSubject, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    photos = write_photos(subject, tmp_path)
    out = tmp_path / "p.face"
    argv = ["fit", "--front", str(tmp_path / "missing.png"), "--left", str(photos["left"]),
            "--right", str(photos["right"]), "-o", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert "missing.png" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["front.png", "left.png", "right.png"]
    argv = ["fit", "--front", str(photos["front"]), "--left", str(photos["left"]),
            "--right", str(photos["right"]), "--snake-lines", "side_contour,nose",
            "-o", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert "snake_lines: unknown feature line(s) nose" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["front.png", "left.png", "right.png"]
    argv = ["fit", "--front", str(photos["front"]), "--left", str(photos["left"]),
            "--right", str(photos["right"]), "--smoothing", "-1", "-o", str(out)]  # fmt: skip
    assert main(argv) == 2
    assert "smoothing: expected a number >= 0 (one λ for every source)" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["front.png", "left.png", "right.png"]


def _side_keypoints(head: facers.Head, view: str, scale: float = 300.0) -> Any:
    """A profile's keypoints as its photo would show ``head`` (the side projection)."""
    from facers.fit.keypoints import Keypoints

    sign = -1.0 if view == "left" else 1.0
    names = {"nose_tip": "nose_tip", "chin": "chin", "eye_corner": f"eye_outer_{view[0].upper()}"}
    pts = {}
    for k, lm in names.items():
        _, y, z = head.vertices[head.landmarks[lm]].astype(np.float64)
        pts[k] = (600.0 + sign * scale * z, 600.0 - scale * y)
    return Keypoints(view, pts, {k: "detected" for k in pts})


@pytest.mark.parametrize("degrees", [-12.0, -4.0, 7.0])
def test_pitch_is_measured_from_the_profiles_and_turns_the_rig(degrees: float) -> None:
    """A head pitched by some angle shows that angle in both profiles' keypoints, and the
    pitched generic head carries its rig along (landmarks, muscle ends, jaw pivot)."""
    from facers.fit import pose as cm

    generic = facers.load_generic()
    pitched = cm.pitched(generic, degrees)
    norm = type("N", (), {})()
    norm.normalized_keypoints = {v: _side_keypoints(pitched, v) for v in ("left", "right")}
    for view in ("left", "right"):
        assert cm.side_pitch(generic, norm, view) == pytest.approx(degrees, abs=1e-4)
    # the rig turned with the mesh: distances are kept, muscle ends stay by their vertices
    v0, v1 = generic.vertices.astype(np.float64), pitched.vertices.astype(np.float64)
    i, j = generic.landmarks["nose_tip"], generic.landmarks["chin"]
    assert np.linalg.norm(v1[i] - v1[j]) == pytest.approx(np.linalg.norm(v0[i] - v0[j]), 1e-5)
    assert np.allclose(v1[:, 0], v0[:, 0], atol=1e-6)  # a pitch keeps x
    for m0, m1 in zip(generic.muscle_specs, pitched.muscle_specs, strict=True):
        d0 = np.linalg.norm(np.subtract(m0.skin, v0[m0.skin_vertex]))
        d1 = np.linalg.norm(np.subtract(m1.skin, v1[m1.skin_vertex]))
        assert d1 == pytest.approx(d0, abs=1e-5)
    p0 = np.linalg.norm(generic.jaw.pivot - v0[i])
    assert np.linalg.norm(pitched.jaw.pivot - v1[i]) == pytest.approx(p0, abs=1e-5)
    # a positive pitch turns the nose down: its tip drops relative to the chin
    rise0, rise1 = v0[i, 1] - v0[j, 1], v1[i, 1] - v1[j, 1]
    assert (rise1 - rise0) * degrees < 0


def test_an_upright_subject_is_not_pitched(face: Face) -> None:
    """The synthetic subjects stand in the generic head's pose: the measured pitch stays below
    the threshold and nothing is rotated (and the report says so)."""
    from facers.fit.pose import PITCH_MIN_DEG

    pitch = face.report["pitch_deg"]
    assert abs(pitch["measured"]) < PITCH_MIN_DEG
    assert pitch["applied"] == 0.0


def test_a_turned_profile_survives_save_and_load(face: Face, tmp_path: Path) -> None:
    """Transforms with an angle (a profile turned to the mean pitch) are stored (version 3)."""
    import dataclasses

    from facers.projection import Similarity

    turned = dict(face.projection.transforms)
    turned["left"] = turned["left"].then(Similarity(1.0, 3.0, -2.0, 2.5))
    projection = dataclasses.replace(face.projection, transforms=turned)
    f = Face(face, face.photos, projection, face.report)
    back = load(f.save(tmp_path / "t.face"))
    assert back.projection.transforms["left"].angle == pytest.approx(2.5)
    assert np.allclose(back.project("left"), f.project("left"))
    assert not np.allclose(back.project("left"), face.project("left"))


FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"


@pytest.mark.skipif(not (FRLL / "001").is_dir(), reason=f"{FRLL} not present")
def test_profiles_of_different_pitch_are_turned_to_their_mean() -> None:
    """FRLL 001's profiles are pitched about 3° apart: each is turned about its eye corner to the
    mean, its keypoints with it, and the original photo's keypoints still map onto the turned
    photo's through the view's transform."""
    from facers.fit import Fit
    from facers.fit.pose import level_profiles as _level_profiles
    from facers.fit.pose import side_pitch as _side_pitch

    d = FRLL / "001"
    fit = Fit(d / "front.jpg", d / "profile_left.jpg", d / "profile_right.jpg")
    norm = fit.result("normalize")
    head = facers.load_generic()
    before = {v: _side_pitch(head, norm, v) for v in ("left", "right")}
    assert before["left"] is not None and before["right"] is not None
    assert abs(before["left"] - before["right"]) > 2.5
    levelled, angles = _level_profiles(head, norm)
    mean = 0.5 * (before["left"] + before["right"])
    for view in ("left", "right"):
        assert _side_pitch(head, levelled, view) == pytest.approx(mean, abs=0.05)
        kp, nkp = levelled.keypoints[view], levelled.normalized_keypoints[view]
        assert np.allclose(levelled.transforms[view].apply(kp.array()), nkp.array(), atol=1e-6)
        eye = norm.normalized_keypoints[view]["eye_corner"]
        assert nkp["eye_corner"] == pytest.approx(eye)  # turned about it
        assert abs(angles[view]) > 1.0
    assert levelled.photos["front"] is norm.photos["front"]
