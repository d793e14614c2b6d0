"""The fit as stages (facers.fit): a Fit re-runs only what an edit invalidates and gives what a
fresh fit gives; options are declared once and checked; the CLI flags and the batch schema are
generated from them; the keypoint detector is pluggable; the stages' results are typed."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import facers
import numpy as np
import pytest
from facers.cli import build_parser
from facers.errors import InputError
from facers.fit import STAGES, ConstraintSet, Fit, FitOptions
from facers.fit.constraints import SNAKE_LINES, SOURCES
from facers.fit.heuristic import HeuristicDetector
from facers.fit.keypoints import Keypoints, Point
from facers.fit.options import cli_arguments, json_defaults, json_value, option_names
from facers.fit.orientation import Orientation
from facers.fit.photos import Photo
from facers.fit.truth import subject_keypoints

SIZE = 384


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(5, size=SIZE)


@pytest.fixture(scope="module")
def fitted(subject: facers.SyntheticSubject) -> Fit:
    fit = Fit(subject.front, subject.left, subject.right)
    fit.run()
    return fit


def _moved(fit: Fit, view: str, name: str, d: tuple[float, float]) -> tuple[float, float]:
    col, row = fit.result("keypoints").keypoints[view][name]
    return (col + d[0], row + d[1])


@pytest.mark.parametrize(
    ("view", "name", "delta"), [("front", "chin", (0.0, 4.0)), ("left", "nose_tip", (-3.0, 1.0))]
)
def test_a_moved_keypoint_reruns_downstream_and_equals_a_fresh_fit(
    subject: facers.SyntheticSubject, view: str, name: str, delta: tuple[float, float]
) -> None:
    fit = Fit(subject.front, subject.left, subject.right)
    first = fit.run()
    assert fit.stale() == [] and fit.run() is first  # nothing to do: the same face
    others = {v: fit.result(f"detect_{v}") for v in ("front", "left", "right") if v != view}
    point = _moved(fit, view, name, delta)
    fit.set_keypoint(view, name, point)
    # only that view's detection and what follows it
    assert fit.stale() == [f"detect_{view}", *STAGES[STAGES.index("keypoints") :]]
    face = fit.run()
    for v, kp in others.items():
        assert fit.result(f"detect_{v}") is kp  # reused, not detected again
    assert fit.result("keypoints").keypoints[view][name] == point
    fresh = Fit(subject.front, subject.left, subject.right, keypoints={view: {name: point}}).run()
    assert np.array_equal(face.vertices, fresh.vertices)
    assert face.texture is not None and fresh.texture is not None
    assert np.array_equal(face.texture, fresh.texture)
    assert np.array_equal(face.uv, fresh.uv)
    assert not np.array_equal(face.vertices, first.vertices)
    # taking the point back gives the first fit again
    fit.set_keypoint(view, name, None)
    assert np.array_equal(fit.run().vertices, first.vertices)


def test_an_option_reruns_from_its_stage(subject: facers.SyntheticSubject) -> None:
    fit = Fit(subject.front, subject.left, subject.right, texture=False)
    fit.run()
    fit.set_options(sigma=0.08)
    assert fit.stale() == ["deformation", "hair", "face", "texture", "result"]
    face = fit.run()
    fresh = facers.customize(subject.front, subject.left, subject.right, sigma=0.08, texture=False)
    assert np.array_equal(face.vertices, fresh.vertices)
    assert face.texture is None and fit.result("texture") is None
    fit.set_options(hair="none")
    assert fit.stale() == ["hair", "face", "texture", "result"]
    bald = fit.run()
    assert bald.hair is None and np.array_equal(bald.vertices, face.skull)
    fit.set_options(texture=True)
    assert fit.stale() == ["texture", "result"]
    assert fit.run().texture is not None
    fit.set_options(FitOptions())  # all options back to their defaults
    assert "deformation" in fit.stale()


def test_customize_is_the_whole_fit(subject: facers.SyntheticSubject, fitted: Fit) -> None:
    """customize() textures unless asked not to, and gives what a Fit gives."""
    face = facers.customize(subject.front, subject.left, subject.right)
    assert face.texture is not None and face.uv is not None and face.uv_triangles is not None
    assert np.array_equal(face.vertices, fitted.face.vertices)
    assert np.array_equal(face.texture, fitted.face.texture)
    bare = facers.customize(subject.front, subject.left, subject.right, texture=False)
    assert bare.texture is None and bare.uv is None and "texture" not in bare.report
    assert np.array_equal(bare.vertices, face.vertices)


def test_stage_results_are_typed_and_frozen(fitted: Fit) -> None:
    detected = fitted.result("keypoints")
    assert isinstance(detected.orientation, Orientation) and detected.orientation.ok
    assert detected.orientation.swapped is False and detected.orientation.mirrored == ()
    assert isinstance(detected.photos["front"], Photo)
    assert not detected.photos["front"].image.flags.writeable
    kp = detected.keypoints["front"]
    assert isinstance(kp, Keypoints) and isinstance(kp["chin"], tuple)
    with pytest.raises(dataclasses.FrozenInstanceError):
        kp.view = "left"  # type: ignore[misc]
    with pytest.raises(TypeError):
        kp.points["chin"] = (0.0, 0.0)  # type: ignore[index]
    cons = fitted.result("constraints").constraints
    assert isinstance(cons, ConstraintSet) and len(cons) > 0
    n = len(cons)
    assert cons.ids.shape == (n,) and cons.targets.shape == (n, 3) and cons.noise.shape == (n,)
    assert set(cons.source) <= set(SOURCES) and set(cons.view) <= {"front", "left", "right"}
    assert not cons.targets.flags.writeable
    # a front row observes x and y, a side row y and z: NaN where unobserved
    front = cons.view == "front"
    assert np.isnan(cons.targets[front, 2]).all() and np.isnan(cons.targets[~front, 0]).all()
    deformed = fitted.result("deformation")
    assert set(deformed.silhouettes.source) == {"silhouettes"}
    assert deformed.silhouette_counts == fitted.face.report["silhouette_constraints"]
    base = fitted.result("align").vertices
    u = cons.displacements(base)
    assert np.allclose(np.asarray(u.values), cons.targets - base[cons.ids], equal_nan=True)


def test_snakes_run_only_on_the_lines_asked_for(subject: facers.SyntheticSubject) -> None:
    """The snake option is the set of lines: SNAKE_LINES by default (measured), the lines asked
    for otherwise, none with ()."""
    plain = Fit(subject.front, subject.left, subject.right, texture=False)
    assert plain.options.constraints.snake_lines == SNAKE_LINES
    assert set(plain.run().report["lines"]) == set(SNAKE_LINES)
    plain.set_options(snake_lines=())
    assert plain.run().report["lines"] == {}
    assert "snakes" not in set(plain.result("constraints").constraints.source)
    plain.set_options(snake_lines=("side_contour",))
    report = plain.run().report
    assert set(report["lines"]) == {"side_contour"}
    assert set(report["lines"]["side_contour"]) == {"left", "right"}
    assert "snakes" in set(plain.result("constraints").constraints.source)


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"max_move": float("nan")}, r"^max_move: expected a finite number > 0"),
        ({"max_move": -1}, r"^max_move: expected a finite number > 0 or None, got -1"),
        ({"max_move": 0}, r"^max_move: expected a finite number > 0"),
        ({"silhouette_passes": "two"}, r"^silhouette_passes: expected an integer >= 1"),
        ({"silhouette_passes": 0}, r"^silhouette_passes: expected an integer >= 1"),
        ({"sigma": float("inf")}, r"^sigma: expected a finite number > 0"),
        ({"sigma": True}, r"^sigma: expected a finite number"),
        ({"head_height": 2.0}, r"^head_height: expected a finite number >= 16"),
        ({"smoothing": -1}, r"^smoothing: expected a number >= 0"),
        ({"smoothing": {"ears": float("nan")}}, r"^smoothing: ears must be a number >= 0"),
        ({"smoothing": {"ear": 1.0}}, r"^smoothing: unknown source\(s\) ear"),
        ({"snake_lines": "side_contour"}, r"^snake_lines: expected a sequence of names"),
        ({"snake_lines": ["nose"]}, r"^snake_lines: unknown feature line\(s\) nose"),
        ({"landmarks": "all"}, r"^landmarks: expected one of True, 'user', False"),
        ({"affine": "linear"}, r"^affine: expected one of 'none'"),
        ({"warp": "spline"}, r"^warp: expected one of 'cubic', 'linear'"),
        ({"delight": "auto"}, r"^delight: expected one of None, True, False"),
        ({"pose": 1}, r"^pose: expected True or False, got 1"),
        ({"detector": object()}, r"^detector: expected an object with a detect"),
        ({"snakes": True}, r"^unknown fit option\(s\) snakes; the options are"),
    ],
)
def test_options_are_checked_where_they_are_given(
    subject: facers.SyntheticSubject, options: dict[str, Any], message: str
) -> None:
    with pytest.raises(InputError, match=message):
        FitOptions.of(**options)
    with pytest.raises(InputError, match=message):
        facers.customize(subject.front, subject.left, subject.right, **options)


def test_the_head_must_be_a_head(subject: facers.SyntheticSubject) -> None:
    with pytest.raises(InputError, match=r"^head: expected a facers.Head .*got str"):
        facers.customize(subject.front, subject.left, subject.right, head="generic")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="options: expected a FitOptions"):
        Fit(subject.front, subject.left, subject.right, options={"sigma": 1})  # type: ignore[arg-type]


def test_set_keypoint_checks_names_and_values(fitted: Fit) -> None:
    with pytest.raises(InputError, match="unknown keypoint 'nose'"):
        fitted.set_keypoint("front", "nose", (1.0, 2.0))
    with pytest.raises(InputError, match="two finite numbers"):
        fitted.set_keypoint("front", "chin", (1.0, float("nan")))
    with pytest.raises(InputError, match="view: expected one of front, left, right"):
        fitted.set_keypoint("top", "chin", (1.0, 2.0))
    assert fitted.stale() == []  # nothing changed


def test_every_option_is_a_fit_flag_and_a_batch_field() -> None:
    """One declaration per option: the CLI's flags and the batch's fields are generated."""
    names = option_names(cli_only=True)
    assert set(names) == set(option_names())  # the detector by its words (heuristic, learned)
    fit_parser = next(
        a
        for a in build_parser()._subparsers._group_actions[0].choices.items()  # type: ignore[union-attr]
        if a[0] == "fit"
    )[1]
    dests = {a.dest for a in fit_parser._actions}
    assert set(names) <= dests
    assert {a.name for a in cli_arguments()} == set(names)
    assert set(json_defaults()) == set(names)
    assert "--side-warp" in {a.flag for a in cli_arguments()}
    from facers.jobs import _schema

    fit_fields = set(_schema()["fit"])
    assert fit_fields == set(names) | {"front", "left", "right", "keypoints", "output"}
    # the CLI's words and the JSON values reach the same options
    args = fit_parser.parse_args(
        ["--front", "f", "--left", "l", "--right", "r", "-o", "p.face", "--side-warp", "linear",
         "--landmarks", "user", "--delight", "off", "--no-ears", "--snake-lines",
         "side_contour,mouth", "--silhouette-passes", "2", "--smoothing", "0.5"]
    )  # fmt: skip
    flat = {a.name: a.value(getattr(args, a.name)) for a in cli_arguments()}
    flat = {k: v for k, v in flat.items() if v is not None}
    assert FitOptions.of(**flat) == FitOptions.of(
        warp="linear", landmarks="user", delight=False, ears=False,
        snake_lines=("side_contour", "mouth"), silhouette_passes=2, smoothing=0.5,
    )  # fmt: skip
    assert json_value("snake_lines", ["mouth"]) == ("mouth",)
    assert json_value("delight", "off") is False and json_value("sigma", 1) == 1.0


class ShiftedChin(HeuristicDetector):
    """The heuristic detector, but the front chin 3 px lower (a detector of one's own)."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def detect(self, photo: Photo, view: str, user: Mapping[str, Point]) -> Keypoints:
        self.calls.append(view)
        kp = super().detect(photo, view, user)
        if view != "front" or "chin" in user:
            return kp
        col, row = kp["chin"]
        return Keypoints("front", {**kp.points, "chin": (col, row + 3.0)}, kp.source,
                         {"chin": 0.5})  # fmt: skip


def test_the_keypoint_detector_is_pluggable(subject: facers.SyntheticSubject, fitted: Fit) -> None:
    detector = ShiftedChin()
    fit = Fit(subject.front, subject.left, subject.right, detector=detector, texture=False)
    face = fit.run()
    assert sorted(detector.calls) == ["front", "left", "right"]
    heuristic = Fit(subject.front, subject.left, subject.right, detector=HeuristicDetector())
    base = heuristic.result("keypoints").keypoints["front"]["chin"]
    got = fit.result("keypoints").keypoints["front"]
    assert got["chin"] == (base[0], base[1] + 3.0) and got.confidence == {"chin": 0.5}
    assert face.report["keypoints"]["front"]["chin"]["point"] == [base[0], base[1] + 3.0]
    # another detector object is another key: everything is detected again
    fit.set_options(detector=ShiftedChin())
    assert fit.stale()[:3] == ["detect_front", "detect_left", "detect_right"]
    # the user's points win whatever a detector does with them
    fit.set_keypoint("front", "chin", (base[0], base[1] - 2.0))
    assert fit.result("keypoints").keypoints["front"]["chin"] == (base[0], base[1] - 2.0)


def test_true_keypoints_given_detect_nothing(subject: facers.SyntheticSubject) -> None:
    detector = ShiftedChin()
    fit = Fit(subject.front, subject.left, subject.right, keypoints=subject_keypoints(subject),
              detector=detector, texture=False)  # fmt: skip
    fit.result("keypoints")
    assert detector.calls == []  # every point given: no detector runs


def test_swapped_sides_are_refused_and_fixed_with_a_warning_at_the_callers_line(
    subject: facers.SyntheticSubject,
) -> None:
    """A swapped pair is refused with the option that fixes it named; with it, the fit warns
    once per computation, at the user's line (not a stage's)."""
    from facers.fit import OrientationError, OrientationWarning

    fit = Fit(subject.front, subject.right, subject.left, texture=False)
    with pytest.raises(OrientationError, match=r"look swapped.*--fix-orientation") as info:
        fit.result("keypoints")
    assert info.value.orientation.swapped and not info.value.orientation.ok
    with pytest.warns(OrientationWarning, match="look swapped.*fixed") as record:
        fit = Fit(subject.front, subject.right, subject.left, texture=False, fix_orientation=True)
        fit.result("keypoints")
    assert len(record) == 1 and record[0].filename == __file__
    assert fit.result("keypoints").orientation.swapped


def test_a_profile_given_as_the_front_is_refused_and_rearranged(
    subject: facers.SyntheticSubject,
) -> None:
    """The front given as the left and the left as the front: refused, saying what each shows;
    fixed, the keypoints of the photos in order."""
    from facers.fit import OrientationError, OrientationWarning

    front, left, right = subject.front, subject.left, subject.right
    with pytest.raises(OrientationError, match="the front photo shows a profile") as info:
        Fit(left, front, right).result("keypoints")
    assert info.value.orientation.misplaced == ("front", "left")
    with pytest.warns(OrientationWarning, match="the left photo as the front view"):
        fixed = Fit(left, front, right, fix_orientation=True).result("keypoints")
    plain = Fit(front, left, right).result("keypoints")
    for v in ("front", "left", "right"):
        assert fixed.keypoints[v].points == plain.keypoints[v].points
    with pytest.raises(OrientationError, match="one frontal photo and two profiles"):
        Fit(front, front, right, fix_orientation=True).result("keypoints")
