"""The learned front-face landmark detector (facers.landmarks).

Real photos come from ../shared/faces/frll (skipped when absent). The shipped model was trained
on FRLL's 50-subject set, which holds these four people: detecting them is a smoke test that the
shipped model works, not a measure of its accuracy (``benches/eval_landmarks.py`` measures that
by cross-validation over people).
"""

from __future__ import annotations

import json
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from facers import FacersError, FacersIOError, InputError, ShapeError
from facers.fit import HeuristicDetector, customize
from facers.fit.constraints import SMOOTHING
from facers.fit.keypoints import FRONT_LANDMARKS, FRONT_POINTS, detect_keypoints
from facers.fit.options import (
    DEFAULT_DETECTOR,
    HEURISTIC_DETECTOR,
    LEARNED_DETECTOR,
    FitOptions,
    cli_arguments,
    json_defaults,
    json_value,
)
from facers.fit.photos import NoFaceError, Photo, load_photo
from facers.landmarks import (
    CONTOURS,
    DEFAULT_MODEL,
    FIT_POINTS,
    POINTS,
    LandmarkDetector,
    LandmarkModelError,
    LearnedDetector,
    Stage,
    TrainOptions,
    cheeks,
    load_frl_folder,
    read_tem,
    train,
)
from numpy.typing import NDArray

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
needs_frll = pytest.mark.skipif(not (FRLL / "001").is_dir(), reason=f"{FRLL} not present")
KEY = (
    "right_eye_outer",
    "right_eye_inner",
    "left_eye_inner",
    "left_eye_outer",
    "right_mouth",
    "left_mouth",
    "nose_tip",
    "chin",
)


@pytest.fixture(scope="module")
def shipped() -> LandmarkDetector:
    return LandmarkDetector.load()


def _iod_errors(found: dict[str, tuple[float, float]], tem: NDArray[np.float64]) -> NDArray[Any]:
    iod = float(np.linalg.norm(tem[0] - tem[1]))
    return np.array([np.hypot(*np.subtract(found[n], tem[POINTS[n]])) / iod for n in KEY])


# ---------------------------------------------------------------------------------------------
# The point set


def test_points_cover_the_front_keypoints_and_mirror() -> None:
    # every front keypoint but the skull top (not in the template) and the cheeks (read off
    # the outline) is a template point
    assert set(FRONT_POINTS) - set(POINTS) == {"head_top", "right_cheek", "left_cheek"}
    assert len(set(POINTS.values())) == len(POINTS) == 90
    for name in POINTS:
        other = name.replace("right_", "@").replace("left_", "right_").replace("@", "left_")
        assert other in POINTS, name
    assert [n for c in CONTOURS.values() for n in c] == list(POINTS)


def test_cheeks_cross_the_outline_at_the_row_between_nose_and_mouth() -> None:
    pts = {n: (0.0, 0.0) for n in POINTS}
    pts["nose_tip"], pts["right_mouth"], pts["left_mouth"] = (50.0, 100.0), (40, 140), (60, 140)
    for side, sign in (("right", -1), ("left", 1)):
        for k, n in enumerate(CONTOURS[f"{side}_outline"]):  # a straight slanted outline
            pts[n] = (50.0 + sign * (60.0 - 2.0 * k), 40.0 + 15.0 * k)
    got = cheeks(pts)
    row = 120.0
    at = (row - 40.0) / 15.0
    assert got["right_cheek"] == pytest.approx((50.0 - (60.0 - 2.0 * at), row))
    assert got["left_cheek"] == pytest.approx((50.0 + (60.0 - 2.0 * at), row))
    del pts[CONTOURS["left_outline"][0]]
    assert cheeks(pts) == {}


# ---------------------------------------------------------------------------------------------
# The shipped model


def test_shipped_model_is_valid(shipped: LandmarkDetector) -> None:
    assert DEFAULT_MODEL.is_file()
    assert DEFAULT_MODEL.stat().st_size < 3_000_000
    assert shipped.names == tuple(POINTS)
    assert shipped.mean.shape == (len(POINTS), 2)
    # pupils at (∓0.5, 0): the canonical frame
    np.testing.assert_allclose(shipped.mean[[0, 1]], [[-0.5, 0.0], [0.5, 0.0]], atol=1e-9)
    assert len(shipped.regressors) == len(shipped.stages) > 0
    assert "Face Research Lab London Set" in shipped.meta["data"]
    assert "CC BY 4.0" in shipped.meta["data"]
    assert len(shipped.meta["subjects"]) == 50


@needs_frll
@pytest.mark.parametrize("subject", ["001", "037"])
def test_shipped_model_finds_a_training_face(shipped: LandmarkDetector, subject: str) -> None:
    """Smoke test on a photo the model was trained on (see the module docstring)."""
    d = FRLL / subject
    found = shipped.detect(d / "front.jpg")
    tem = read_tem(d / "front.tem")
    err = _iod_errors(found, tem)
    assert err.mean() < 0.05 and err.max() < 0.12, dict(zip(KEY, err.round(3), strict=True))
    assert set(found) == set(POINTS) | {"right_cheek", "left_cheek"}
    # sides are the subject's own: the right eye is on the image's left
    assert found["right_eye_outer"][0] < found["right_eye_inner"][0] < found["left_eye_inner"][0]
    assert found["right_cheek"][0] < found["right_eye_outer"][0]
    assert shipped.detect(d / "front.jpg") == found  # deterministic


@needs_frll
def test_detection_follows_the_face_when_the_photo_moves(shipped: LandmarkDetector) -> None:
    img = load_frl_folder_one("001")
    base = shipped.detect_array(img)
    shifted = np.zeros_like(img)
    shifted[:, 60:] = img[:, :-60]  # 60 px to the right, same backdrop colour at the edge
    shifted[:, :60] = img[:, :1]
    moved = shipped.detect_array(shifted)
    key = [list(POINTS).index(n) for n in KEY]
    assert np.abs(moved[key] - base[key] - [60.0, 0.0]).max() < 6.0


def load_frl_folder_one(subject: str) -> NDArray[np.uint8]:
    return load_photo(FRLL / subject / "front.jpg")


def test_no_face_is_a_clear_error(shipped: LandmarkDetector) -> None:
    with pytest.raises(NoFaceError, match="no face found"):
        shipped.detect(np.full((400, 400, 3), 128, np.uint8))


@pytest.mark.parametrize(
    ("box", "match"),
    [
        ((1, 2, 3), "four numbers"),
        ((0, 0, -5, 10), "w, h > 0"),
        ((0, 0, float("nan"), 1), "finite"),
    ],
)
def test_bad_face_box(shipped: LandmarkDetector, box: tuple[float, ...], match: str) -> None:
    with pytest.raises(InputError, match=f"face_box.*{match}"):
        shipped.detect(np.full((400, 400, 3), 128, np.uint8), face_box=box)


def test_bad_image(shipped: LandmarkDetector, tmp_path: Path) -> None:
    with pytest.raises(FacersError, match="image"):
        shipped.detect(np.zeros((400, 400, 3), np.float64) + np.nan)
    with pytest.raises(FacersIOError, match="no such file"):
        shipped.detect(tmp_path / "missing.jpg")


# ---------------------------------------------------------------------------------------------
# Model files


def test_save_and_load_round_trip(shipped: LandmarkDetector, tmp_path: Path) -> None:
    path = shipped.save(tmp_path / "copy.npz")
    again = LandmarkDetector.load(path)
    assert again.names == shipped.names and again.stages == shipped.stages
    for a, b in zip(again.regressors, shipped.regressors, strict=True):
        np.testing.assert_array_equal(a.weights, b.weights)  # float16 both times
    assert again.meta == shipped.meta


def _rewrite(src: Path, dst: Path, change: dict[str, object]) -> Path:
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    for k, v in change.items():
        if v is None:
            del arrays[k]
        else:
            arrays[k] = v
    np.savez(dst, **arrays)
    return dst


def _header(**fields: object) -> NDArray[np.uint8]:
    with np.load(DEFAULT_MODEL) as z:
        h = json.loads(bytes(z["header"]).decode())
    h.update(fields)
    return np.frombuffer(json.dumps(h).encode(), np.uint8)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"stage0_weights": None}, "member 'stage0_weights' is missing"),
        ({"mean": np.zeros((3, 2))}, "mean has shape"),
        ({"stage1_basis": np.zeros((2, 2), np.float32)}, "stage 1's arrays have shapes"),
        ({"box_prior": np.array([0.0, 0.5, np.nan])}, "NaN"),
        ({"header": np.frombuffer(b"{not json", np.uint8)}, "header is not JSON"),
        ({"header": "HEADER_FORMAT"}, "not a facers-landmarks file"),
        ({"header": "HEADER_VERSION"}, "format version 99"),
        ({"header": "HEADER_NAMES"}, "unknown or repeated point names"),
    ],
)
def test_corrupt_model_names_the_file(
    tmp_path: Path, change: dict[str, object], match: str
) -> None:
    special = {
        "HEADER_FORMAT": _header(format="something-else"),
        "HEADER_VERSION": _header(version=99),
        "HEADER_NAMES": _header(names=["nose", "nose"]),
    }
    change = {k: special.get(v, v) if isinstance(v, str) else v for k, v in change.items()}
    path = _rewrite(DEFAULT_MODEL, tmp_path / "bad.npz", change)
    with pytest.raises(LandmarkModelError, match=match) as info:
        LandmarkDetector.load(path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize("content", [b"", b"not a zip file at all", b"PK\x03\x04truncated"])
def test_unreadable_model_names_the_file(tmp_path: Path, content: bytes) -> None:
    path = tmp_path / "broken.npz"
    path.write_bytes(content)
    with pytest.raises(LandmarkModelError, match=r"not a readable \.npz") as info:
        LandmarkDetector.load(path)
    assert str(path) in str(info.value)
    assert isinstance(info.value, FacersIOError)


def test_truncated_model_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "cut.npz"
    path.write_bytes(DEFAULT_MODEL.read_bytes()[: DEFAULT_MODEL.stat().st_size // 2])
    with pytest.raises(LandmarkModelError) as info:
        LandmarkDetector.load(path)
    assert str(path) in str(info.value)


def test_missing_model(tmp_path: Path) -> None:
    with pytest.raises(LandmarkModelError, match="no such file"):
        LandmarkDetector.load(tmp_path / "none.npz")


def test_pickled_model_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "pickle.npz"
    with zipfile.ZipFile(path, "w") as z:
        np.save(tmp := tmp_path / "obj.npy", np.array([{"a": 1}], dtype=object), allow_pickle=True)
        z.write(tmp, "header.npy")
    with pytest.raises(LandmarkModelError, match=str(path)):
        LandmarkDetector.load(path)


# ---------------------------------------------------------------------------------------------
# Training


def test_train_checks_its_inputs() -> None:
    img = np.full((300, 300, 3), 128, np.uint8)
    pts = np.zeros((len(POINTS), 2))
    with pytest.raises(InputError, match="images, points: 2 photos but 1"):
        train([img, img], [pts])
    with pytest.raises(ShapeError, match=r"points\[1\]: expected \(90, 2\)"):
        train([img, img], [pts, pts[:5]])
    with pytest.raises(InputError, match="a face was found in 0 photos"):
        train([img, img], [pts, pts])
    with pytest.raises(InputError, match="starts"):
        TrainOptions(starts=0)
    with pytest.raises(InputError, match="stages"):
        TrainOptions(stages=(Stage(0.0, 0.1),))


@needs_frll
def test_train_command_writes_a_working_model(tmp_path: Path) -> None:
    """The command that regenerates the shipped model, on the four FRLL people, quickly (one
    start per photo, two stages); its model detects a held-out person roughly."""
    folder = tmp_path / "faces"
    folder.mkdir()
    for s in ("001", "005", "025"):
        (folder / s).symlink_to(FRLL / s)
    out = tmp_path / "model.npz"
    cmd = [sys.executable, "-m", "facers.landmarks", "train", str(folder), "-o", str(out)]
    run = subprocess.run(
        [*cmd, "--starts", "2", "--stages", "2"], capture_output=True, text=True, check=False
    )
    assert run.returncode == 0, run.stderr
    det = LandmarkDetector.load(out)
    assert det.meta["subjects"] == ["001", "005", "025"] and len(det.stages) == 2
    err = _iod_errors(det.detect(FRLL / "037" / "front.jpg"), read_tem(FRLL / "037" / "front.tem"))
    assert err.mean() < 0.15  # three people, two stages: rough, but on the face


def test_train_command_refuses_a_folder_without_subjects(tmp_path: Path) -> None:
    out = tmp_path / "model.npz"
    run = subprocess.run(
        [sys.executable, "-m", "facers.landmarks", "train", str(tmp_path), "-o", str(out)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert run.returncode == 2
    assert "no sub-folders with front.jpg and front.tem" in run.stderr
    assert not out.exists()


def test_load_frl_folder_checks_templates(tmp_path: Path) -> None:
    d = tmp_path / "p1"
    d.mkdir()
    (d / "front.jpg").write_bytes(b"")
    (d / "front.tem").write_text("3\n1 2\n3 4\n5 6\n")
    with pytest.raises(FacersIOError, match="3 points, the FRL template has 189"):
        load_frl_folder(tmp_path)
    (d / "front.tem").write_text("x\n")
    with pytest.raises(FacersIOError, match=r"not a \.tem file"):
        read_tem(d / "front.tem")


# ---------------------------------------------------------------------------------------------
# In the fit: LearnedDetector


class _Fixed(LearnedDetector):
    """Fixed front points, as a learned detector's."""

    def __init__(self, points: dict[str, tuple[float, float]]) -> None:
        super().__init__()
        self.points = points

    def front_points(self, photo: Photo) -> dict[str, tuple[float, float]] | None:
        return self.points


@needs_frll
def test_front_keypoints_take_the_learned_points(shipped: LandmarkDetector) -> None:
    img = load_frl_folder_one("025")
    found = shipped.detect(img)
    det = LearnedDetector(shipped)
    kp = detect_keypoints(img, "front", {"chin": [700, 1000]}, detector=det)
    assert set(kp.points) == set(FRONT_POINTS)
    for n in FIT_POINTS:
        if n != "chin":
            assert kp[n] == pytest.approx(found[n]) and kp.source[n] == "learned"
    assert kp["chin"] == (700.0, 1000.0) and kp.source["chin"] == "user"  # the user's win
    # the skull top and cheeks are the heuristic's, derived from the learned points
    assert kp.source["head_top"] in ("silhouette", "anthropometric")
    assert kp.source["right_cheek"] not in ("learned", "user")
    # a learned point outside the photo is clipped into it
    kp = detect_keypoints(img, "front", detector=_Fixed({**found, "chin": (700.0, 5000.0)}))
    assert kp["chin"] == (700.0, img.shape[0] - 1.0)


@needs_frll
def test_learned_detector_leaves_the_profiles_to_the_heuristic() -> None:
    side = load_photo(FRLL / "001" / "profile_left.jpg")
    learned = detect_keypoints(side, "left", detector=LearnedDetector())
    assert learned == detect_keypoints(side, "left", detector=HeuristicDetector())


def test_learned_detector_without_a_face_falls_back_to_the_heuristic() -> None:
    blank = np.full((400, 400, 3), 128, np.uint8)
    with pytest.raises(NoFaceError, match="Give the eye corners"):
        detect_keypoints(blank, "front", detector=LearnedDetector())


def test_learned_detector_pickles_without_its_arrays(tmp_path: Path) -> None:
    det = LearnedDetector()
    assert det.model is LearnedDetector().model  # read once, shared
    again = pickle.loads(pickle.dumps(det))
    assert len(pickle.dumps(det)) < 1000 and repr(again) == "LearnedDetector()"
    assert again.model.digest == det.model.digest
    with pytest.raises(LandmarkModelError, match="no such file"):
        _ = LearnedDetector(tmp_path / "absent.npz").model


def test_detector_option_words() -> None:
    """``--detector learned|heuristic`` (CLI and batch); the default is the learned one."""
    assert json_value("detector", "learned") is LEARNED_DETECTOR is DEFAULT_DETECTOR
    assert json_value("detector", "heuristic") is HEURISTIC_DETECTOR
    assert isinstance(HEURISTIC_DETECTOR, HeuristicDetector)
    assert json_defaults()["detector"] == "learned"
    assert FitOptions().keypoints.detector is LEARNED_DETECTOR
    assert FitOptions.of(detector=HEURISTIC_DETECTOR).to_json()["detector"] == "heuristic"
    (arg,) = [a for a in cli_arguments() if a.name == "detector"]
    assert arg.flag == "--detector" and arg.kwargs["choices"] == ["learned", "heuristic"]
    assert arg.value("learned") is LEARNED_DETECTOR and arg.value(None) is None
    # the API takes the words too (customize(..., detector="heuristic"))
    assert FitOptions.of(detector="heuristic").keypoints.detector is HEURISTIC_DETECTOR
    assert FitOptions.of(detector="learned").keypoints.detector is LEARNED_DETECTOR
    with pytest.raises(InputError, match=r"^detector: expected 'learned', 'heuristic'"):
        FitOptions.of(detector="dlib")
    with pytest.raises(InputError, match=r"^detector: expected an object"):
        FitOptions.of(detector=3)


@needs_frll
def test_customize_fits_the_learned_keypoints() -> None:
    """A fit with the learned detector: its keypoints are the learned ones, smoothed with
    ``learned_keypoints``' λ, and the fitted landmarks follow them (a training photo: a smoke
    test of the seam, not an accuracy figure)."""
    d = FRLL / "037"
    face = customize(
        d / "front.jpg", d / "profile_left.jpg", d / "profile_right.jpg",
        detector=LEARNED_DETECTOR, texture=False,
    )  # fmt: skip
    front = face.report["keypoints"]["front"]
    assert all(front[n]["source"] == "learned" for n in FIT_POINTS)
    smoothing = face.report["interpolation"]["smoothing"]
    assert smoothing["learned_keypoints"] == SMOOTHING["learned_keypoints"]
    tem = read_tem(d / "front.tem")
    v = face.vertices.astype(np.float64)
    got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in KEY]])
    fitted = {n: (float(c), float(r)) for n, (c, r) in zip(KEY, got, strict=True)}
    assert _iod_errors(fitted, tem).mean() < 0.05


def test_digest_names_the_arrays(shipped: LandmarkDetector, tmp_path: Path) -> None:
    again = LandmarkDetector.load(shipped.save(tmp_path / "copy.npz"))
    assert again.digest == shipped.digest and len(shipped.digest) == 64
    again.regressors[0].offset[0] += 1e-3
    assert again.digest != shipped.digest


@needs_frll
def test_front_points_read_ahead_are_the_fits() -> None:
    """``facers fit`` finds the model's front points while the photos are examined (a thread
    per model read at once: the others wait for it); the fit then takes them from the photo's
    cache, the very points it would find. The user's keypoints or another detector skip it."""
    import threading

    from facers.cli import _ReadAhead
    from facers.fit.photos import clear_cache

    d = FRLL / "005"
    views = {v: str(d / f"{f}.jpg") for v, f in (("front", "front"), ("left", "profile_left"),
                                                 ("right", "profile_right"))}  # fmt: skip
    argv = [a for v, p in views.items() for a in (f"--{v}", p)]
    assert _ReadAhead.start([*argv, "--keypoints", "k.json"]).landmarks is False  # type: ignore[union-attr]
    assert _ReadAhead.start([*argv, "--detector", "heuristic"]).landmarks is False  # type: ignore[union-attr]
    clear_cache()
    ahead = _ReadAhead.start([*argv, "--detector", "learned"])
    assert ahead is not None and ahead.landmarks
    photos = ahead.photos_of(Path(views["front"]), Path(views["left"]), Path(views["right"]))
    for t in threading.enumerate():
        if t.name in ("facers-read-ahead", "facers-landmarks"):
            t.join(timeout=120)
    key = f"landmarks:{LEARNED_DETECTOR.model.digest}"
    cached = photos.front.derived(key, lambda _: pytest.fail("not read ahead"))
    fresh = LEARNED_DETECTOR.model.detect(photos.front.image)
    assert dict(cached) == {n: fresh[n] for n in cached}
