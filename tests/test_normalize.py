"""Photo loading, segmentation, keypoints and normalization (the fit's first stages,
facers.fit.photos, .keypoints, .front_keypoints, .side_keypoints, .normalize; SPEC §1.1).

Real photos come from ../shared/faces/frll (skipped when absent); synthetic heads are drawn here.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest
from facers import FacersError, FacersIOError, InputError
from facers.fit import Fit, OrientationError
from facers.fit.keypoints import (
    FRONT_POINTS,
    Keypoints,
    KeypointsError,
    OrientationWarning,
    detect_keypoints,
    load_keypoints,
    smooth1,
)
from facers.fit.normalize import Normalized
from facers.fit.photos import (
    MIN_SIDE,
    ImageTooSmallError,
    NoFaceError,
    UnreadableImageError,
    judge_backdrop,
    load_photo,
    segment_foreground,
)
from facers.fit.side_keypoints import facing
from facers.projection import Similarity
from numpy.typing import NDArray

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
from eval_keypoints import EYE_CORNERS, TEM_INDEX, errors, read_tem  # noqa: E402

BG = (200, 200, 200)


def normalize(front: Any, left: Any, right: Any, **options: Any) -> Normalized:
    """The fit's stages up to the normalization (photos, keypoints, normalize)."""
    keypoints = options.pop("keypoints", None)
    return Fit(front, left, right, keypoints=keypoints, **options).result(  # type: ignore[no-any-return]
        "normalize"
    )


SKIN = (190, 140, 120)


# ---------------------------------------------------------------------------------------------
# Synthetic heads


def profile_head(*, bun: bool = False, size: int = 600) -> tuple[NDArray[np.uint8], dict[str, Any]]:
    """A profile head facing the image's left (a ``left`` photo) with adult proportions (vertex
    80, eye 240, nose tip 312, menton 420), and its true points."""
    img = np.full((size, size, 3), BG, np.uint8)
    cx, cy, a, b = 330, 230, 125, 150
    cv2.rectangle(img, (290, 380), (400, size - 1), SKIN, -1)  # neck
    cv2.ellipse(img, (cx, cy), (a, b), 0, 0, 360, SKIN, -1)  # skull
    nose_tip = (165, 312)
    face = [(230, 140), (206, 200), (206, 240), nose_tip, (205, 330), (200, 350), (208, 372)]
    face += [(202, 392), (215, 415), (235, 422), (300, 410), (330, 230)]
    cv2.fillPoly(img, [np.array(face, np.int32)], SKIN)
    cv2.ellipse(img, (237, 240), (12, 6), 0, 0, 360, (40, 30, 30), -1)  # eye
    truth = {
        "nose_tip": nose_tip,
        "head_top": (cx, cy - b),
        "back_of_head": (cx + a, cy),
        "eye_corner": (249, 240),
        "chin": (230, 420),
    }
    if bun:
        cv2.circle(img, (cx + 40, 60), 55, (50, 35, 25), -1)
    return img, truth


def front_head(size: int = 600) -> tuple[NDArray[np.uint8], dict[str, list[float]]]:
    """A drawn frontal head (no face a cascade would find) with a full set of user keypoints."""
    img = np.full((size, size, 3), BG, np.uint8)
    cv2.rectangle(img, (250, 380), (350, size - 1), SKIN, -1)
    cv2.ellipse(img, (300, 250), (110, 160), 0, 0, 360, SKIN, -1)
    pts = {
        "head_top": [300, 90],
        "chin": [300, 410],
        "right_eye_outer": [230, 225],
        "right_eye_inner": [275, 227],
        "left_eye_inner": [325, 227],
        "left_eye_outer": [370, 225],
        "right_cheek": [195, 300],
        "left_cheek": [405, 300],
        "right_mouth": [265, 340],
        "left_mouth": [335, 340],
        "nose_tip": [300, 290],
    }
    return img, {k: [float(v[0]), float(v[1])] for k, v in pts.items()}


def test_profile_silhouette_keypoints() -> None:
    img, truth = profile_head()
    kp = detect_keypoints(img, "left")
    for name in ("nose_tip", "head_top", "back_of_head"):
        got = np.array(kp[name])
        want = np.array(truth[name])
        # the back of the head: any point of the skull's rear within a few rows of its extreme
        tol = np.array([6.0, 6.0]) if name == "nose_tip" else np.array([12.0, 40.0])
        assert np.all(np.abs(got - want) <= tol), (name, got, want)
    assert kp.source["head_top"] == "silhouette"
    assert kp.source["back_of_head"] == "silhouette"
    assert np.all(np.abs(np.array(kp["chin"]) - truth["chin"]) <= (25, 12)), kp["chin"]
    assert np.all(np.abs(np.array(kp["eye_corner"]) - truth["eye_corner"]) <= 8), kp["eye_corner"]


def test_hair_is_not_skull() -> None:
    img, truth = profile_head(bun=True)
    kp = detect_keypoints(img, "left")
    assert kp.source["head_top"] == "anthropometric"
    # the bun reaches row 5; the skull top stays near the real one (row 80)
    assert kp["head_top"][1] > truth["head_top"][1] - 40


def test_facing_and_mirror() -> None:
    img, _ = profile_head()
    assert facing(segment_foreground(img)) == "left"
    assert facing(segment_foreground(np.ascontiguousarray(img[:, ::-1]))) == "right"


def _views() -> tuple[
    NDArray[np.uint8], dict[str, list[float]], NDArray[np.uint8], NDArray[np.uint8]
]:
    front, fpts = front_head()
    left, _ = profile_head()
    right = np.ascontiguousarray(left[:, ::-1])
    return front, fpts, left, right


def test_normalize_equal_heights_and_eye_rows() -> None:
    front, fpts, left, right = _views()
    small = cv2.resize(right, (450, 450))  # views of different sizes
    fit = Fit(front, left, small, keypoints={"front": fpts})
    res = fit.result("normalize")
    assert fit.result("keypoints").orientation.ok
    heights = {v: k["chin"][1] - k["head_top"][1] for v, k in res.normalized_keypoints.items()}
    eyes = {
        "front": np.mean([res.normalized_keypoints["front"][n][1] for n in EYE_CORNERS]),
        "left": res.normalized_keypoints["left"]["eye_corner"][1],
        "right": res.normalized_keypoints["right"]["eye_corner"][1],
    }
    for v in ("left", "right"):
        assert heights[v] == pytest.approx(heights["front"], abs=1e-6)
        assert eyes[v] == pytest.approx(eyes["front"], abs=1e-6)
        assert res.photos[v].shape == res.photos["front"].shape
    assert res.l_y == pytest.approx(320.0)
    assert res.l_x == pytest.approx(210.0)
    assert res.l_z > 0.5 * res.l_y
    # the transforms map the original keypoints to the normalized ones, and back
    t = res.transforms["right"]
    p = res.keypoints["right"].array()
    np.testing.assert_allclose(t.apply(p), res.normalized_keypoints["right"].array())
    np.testing.assert_allclose(t.inverse().apply(t.apply(p)), p, atol=1e-9)


def test_very_different_head_sizes() -> None:
    front, fpts, left, right = _views()
    tiny = np.full_like(right, BG)
    tiny[420:600, 300:480] = cv2.resize(right, (180, 180), interpolation=cv2.INTER_AREA)
    with pytest.raises(InputError, match=r"differs .*-fold between the photos"):
        normalize(front, left, tiny, keypoints={"front": fpts})


def test_mirrored_side_is_refused_and_fixed() -> None:
    front, fpts, left, _ = _views()
    fit = Fit(front, left, left, keypoints={"front": fpts})
    with pytest.raises(OrientationError, match=r"right photo looks mirrored.*--fix-orientation"):
        fit.result("normalize")
    with pytest.warns(OrientationWarning, match="mirrored.*fixed.*right photo mirrored"):
        fit = Fit(front, left, left, keypoints={"front": fpts}, fix_orientation=True)
        res = fit.result("normalize")
    orientation = fit.result("keypoints").orientation
    assert orientation.mirrored == ("right",) and not orientation.swapped and orientation.fixed
    assert orientation.assignment == {"front": ("front", False), "left": ("left", False),
                                      "right": ("right", True)}  # fmt: skip
    kp = res.keypoints["right"]
    assert kp["nose_tip"][0] > kp["back_of_head"][0]


def test_swapped_sides_are_refused_and_fixed() -> None:
    front, fpts, left, right = _views()
    with pytest.raises(OrientationError, match=r"swapped.*--fix-orientation") as info:
        Fit(front, right, left, keypoints={"front": fpts}).result("keypoints")
    assert info.value.orientation.swapped
    with pytest.warns(OrientationWarning, match="swapped"):
        fit = Fit(front, right, left, keypoints={"front": fpts}, fix_orientation=True)
        res = fit.result("normalize")
    orientation = fit.result("keypoints").orientation
    assert orientation.swapped and orientation.fixed and orientation.mirrored == ()
    assert res.keypoints["left"]["nose_tip"][0] < res.keypoints["left"]["back_of_head"][0]
    assert res.keypoints["right"]["nose_tip"][0] > res.keypoints["right"]["back_of_head"][0]


# ---------------------------------------------------------------------------------------------
# User keypoints


def test_user_keypoints_override(tmp_path: Path) -> None:
    img, _ = profile_head()
    kp = detect_keypoints(img, "left", {"nose_tip": [140, 300]})
    assert kp["nose_tip"] == (140.0, 300.0) and kp.source["nose_tip"] == "user"
    assert kp.source["chin"] != "user"
    path = tmp_path / "k.json"
    path.write_text(json.dumps({"left": {"chin": [250, 380]}, "front": {}}))
    user = load_keypoints(path)
    assert detect_keypoints(img, "left", user["left"])["chin"] == (250.0, 380.0)


def test_full_user_keypoints_skip_detection() -> None:
    blank = np.full((300, 300, 3), 128, np.uint8)
    pts = {n: [150.0, 100.0 + i] for i, n in enumerate(FRONT_POINTS)}
    kp = detect_keypoints(blank, "front", pts)
    assert set(kp.source.values()) == {"user"}


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"left": {"nose": [1, 2]}}, "unknown keypoint 'nose'"),
        ({"top": {}}, "unknown view 'top'"),
        (
            {"front": {"left_eye_outer": [1, 2]}, "left": {"left_eye_outer": [1, 2]}},
            "left: unknown",
        ),
        ([1, 2], "expected an object"),
    ],
)
def test_bad_keypoint_names(data: Any, match: str) -> None:
    with pytest.raises(KeypointsError, match=match):
        load_keypoints(data)


@pytest.mark.parametrize(
    ("value", "match"),
    [
        ([700, 10], "outside the 600 x 600 image"),
        ([10, -1], "outside"),
        ([1], "two finite"),
        ("ab", "two finite"),
    ],
)
def test_bad_keypoint_values(value: Any, match: str) -> None:
    img, _ = profile_head()
    with pytest.raises(KeypointsError, match=match):
        detect_keypoints(img, "left", {"chin": value})


def test_bad_keypoint_files(tmp_path: Path) -> None:
    with pytest.raises(FacersIOError, match="no such file"):
        load_keypoints(tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(KeypointsError, match=r"bad\.json.*not valid JSON"):
        load_keypoints(bad)


# ---------------------------------------------------------------------------------------------
# Loading and bad input


def test_load_photo_conversions(tmp_path: Path) -> None:
    gray = np.full((250, 260), 77, np.uint8)
    out = load_photo(gray, "front")
    assert out.shape == (250, 260, 3) and out.dtype == np.uint8 and np.all(out == 77)
    rgba = np.zeros((250, 260, 4), np.uint8)
    rgba[..., 0] = 255
    rgba[:100, :, 3] = 255  # opaque red top, transparent bottom
    out = load_photo(rgba, "front")
    assert tuple(out[0, 0]) == (255, 0, 0) and tuple(out[-1, -1]) == (205, 205, 205)
    path = tmp_path / "p.png"
    bgr = np.zeros((220, 230, 3), np.uint8)
    bgr[..., 2] = 200  # red in OpenCV's BGR order
    cv2.imwrite(str(path), bgr)
    assert tuple(load_photo(path)[5, 5]) == (200, 0, 0)
    cv2.imwrite(str(path), np.full((220, 230), 9, np.uint8))
    assert load_photo(str(path)).shape == (220, 230, 3)


def test_load_photo_errors(tmp_path: Path) -> None:
    with pytest.raises(UnreadableImageError, match=r"front: .*nope\.jpg: no such file"):
        load_photo(tmp_path / "nope.jpg", "front")
    junk = tmp_path / "junk.jpg"
    junk.write_bytes(b"this is not an image" * 10)
    with pytest.raises(UnreadableImageError, match=r"junk\.jpg: not an image"):
        load_photo(junk, "left")
    (tmp_path / "empty.png").write_bytes(b"")
    with pytest.raises(FacersIOError, match="not an image"):
        load_photo(tmp_path / "empty.png")
    with pytest.raises(UnreadableImageError, match="is a directory"):
        load_photo(tmp_path)
    with pytest.raises(ImageTooSmallError, match=f"at least {MIN_SIDE} pixels"):
        load_photo(np.zeros((100, 400, 3), np.uint8), "right")
    with pytest.raises(InputError, match="uint8"):
        load_photo(np.zeros((300, 300, 3), np.float32))
    assert issubclass(UnreadableImageError, FacersError)


def test_blank_and_faceless_images() -> None:
    blank = np.full((400, 400, 3), 180, np.uint8)
    with pytest.raises(NoFaceError, match="blank"):
        detect_keypoints(blank, "left")
    img, _ = profile_head()
    with pytest.raises(NoFaceError, match="no face found"):
        detect_keypoints(img, "front")
    with pytest.raises(InputError, match="view"):
        detect_keypoints(img, "top")


def test_background_not_plain() -> None:
    rng = np.random.default_rng(0)
    busy = rng.integers(0, 256, (400, 400, 3), dtype=np.uint8)
    with pytest.raises(NoFaceError, match="background does not look plain: its colour varies"):
        detect_keypoints(busy, "left")
    # a room behind the head: shelves of coloured books along most of the border
    img, _ = profile_head()
    room = img.copy()
    for y in range(0, 600, 75):
        cv2.rectangle(room, (0, y), (599, y + 8), (120, 80, 50), -1)  # a shelf
        for x in range(0, 600, 16):
            colour = tuple(int(c) for c in rng.integers(30, 230, 3))
            cv2.rectangle(room, (x, y + 9), (x + 13, y + 74), colour, -1)
    head = np.any(img != BG, axis=2)
    room[head] = img[head]
    assert not judge_backdrop(room).plain
    with pytest.raises(NoFaceError, match="background does not look plain"):
        detect_keypoints(room, "left")


def vignetted(img: NDArray[np.uint8], depth: float = 0.25) -> NDArray[np.uint8]:
    """The photo with a studio backdrop's fall-off: darker towards the corners, and lit from above
    left."""
    h, w = img.shape[:2]
    yy, xx = np.mgrid[0:h, 0:w]
    r2 = ((xx - 0.45 * w) / w) ** 2 + ((yy - 0.4 * h) / h) ** 2
    gain = (1.0 - depth * r2 / 0.5) * (1.0 + 0.05 * (0.5 - xx / w))
    return np.asarray(np.clip(img * gain[..., None], 0, 255).round(), np.uint8)


def test_subject_touching_the_border_is_not_backdrop() -> None:
    """A white T-shirt over the whole bottom edge and up both sides, and a ponytail over the
    right edge, on a vignetted backdrop: the backdrop is judged from what is backdrop."""
    img, _ = profile_head()
    cv2.rectangle(img, (0, 470), (599, 599), (245, 245, 245), -1)  # T-shirt
    cv2.ellipse(img, (300, 470), (320, 60), 0, 180, 360, (245, 245, 245), -1)  # shoulders
    cv2.ellipse(img, (520, 330), (110, 55), 30, 0, 360, (40, 28, 20), -1)  # ponytail
    photo = vignetted(img)
    backdrop = judge_backdrop(photo)
    assert backdrop.plain, backdrop.describe()
    assert backdrop.noise < 2.0
    assert 0.45 < backdrop.plain_fraction < 0.75
    # the fitted surface is the backdrop's, not bent towards the T-shirt (the segmentation
    # threshold is 18 grey levels; beneath the T-shirt the surface is an extrapolation)
    clean = cv2.GaussianBlur(vignetted(np.full_like(img, BG)).astype(np.float32), (0, 0), 1.5)
    err = np.abs(backdrop.surface(600, 600) - clean).max(axis=2)
    assert float(np.percentile(err[:300], 95)) < 2.0
    assert float(np.percentile(err, 95)) < 5.0
    mask = segment_foreground(photo)
    assert mask[300, 200] and mask[100, 330]  # the face and the skull
    assert not mask[150, 50] and not mask[60, 560]  # the backdrop in the corners


def test_similarity() -> None:
    t = Similarity(2.0, 3.0, -1.0)
    np.testing.assert_allclose(t.apply([[1, 1]]), [[5.0, 1.0]])
    np.testing.assert_allclose(t.matrix @ [1, 1, 1], [5.0, 1.0])


# ---------------------------------------------------------------------------------------------
# Real photos (FRLL)

frll = pytest.mark.skipif(not FRLL.is_dir(), reason=f"{FRLL} not present")
SUBJECTS = (
    sorted(p.name for p in FRLL.iterdir() if (p / "front.tem").is_file()) if FRLL.is_dir() else []
)


@pytest.fixture(scope="module")
def front_errors() -> dict[str, dict[str, float]]:
    out = {}
    for s in SUBJECTS:
        kp = detect_keypoints(FRLL / s / "front.jpg", "front")
        out[s] = errors(kp, read_tem(FRLL / s / "front.tem"))
    return out


@frll
def test_frll_eye_corners(front_errors: dict[str, dict[str, float]]) -> None:
    eyes = [[e[k] for k in EYE_CORNERS] for e in front_errors.values()]
    assert float(np.mean(eyes)) <= 0.05, eyes
    assert float(np.max(eyes)) <= 0.10, eyes


@frll
def test_frll_other_points(front_errors: dict[str, dict[str, float]]) -> None:
    for name in TEM_INDEX:
        if name in EYE_CORNERS:
            continue
        errs = [e[name] for e in front_errors.values()]
        assert float(np.mean(errs)) <= 0.10, (name, errs)


@frll
def test_frll_profiles_face_the_right_way() -> None:
    s = SUBJECTS[0]
    for view, fname in (("left", "profile_left.jpg"), ("right", "profile_right.jpg")):
        img = load_photo(FRLL / s / fname)
        kp = detect_keypoints(img, view)
        # the nose points the photo's way, ahead of the eye corner; the chin is below the nose
        assert (kp["nose_tip"][0] < kp["back_of_head"][0]) == (view == "left"), (s, view)
        assert (kp["nose_tip"][0] < kp["eye_corner"][0]) == (view == "left")
        assert kp["chin"][1] > kp["nose_tip"][1] > kp["eye_corner"][1] > kp["head_top"][1]
        # hair: 001's bun does not count as skull
        assert kp.source["head_top"] == "anthropometric"


def test_rendered_generic_head_follows_the_side_convention() -> None:
    """facers.render's left/right views (SPEC §0) read back as left/right photos, with the
    profile's chin on the front's chin row (all orthographic, same scale)."""
    import facers

    head = facers.load_generic()
    opts: dict[str, Any] = {"size": 400, "background": BG, "color": SKIN}
    kps = {v: detect_keypoints(facers.render(head, view=v, **opts), v) for v in ("left", "right")}
    assert kps["left"]["nose_tip"][0] < kps["left"]["back_of_head"][0]
    assert kps["right"]["nose_tip"][0] > kps["right"]["back_of_head"][0]
    assert abs(kps["left"]["chin"][1] - kps["right"]["chin"][1]) <= 4
    assert abs(kps["left"]["nose_tip"][1] - kps["right"]["nose_tip"][1]) <= 4


@frll
def test_frll_tilted_head_is_levelled() -> None:
    """A head rolled by 8 degrees: the front is levelled for detection, points come back in the
    photo's own pixels."""
    s = SUBJECTS[0]
    img = load_photo(FRLL / s / "front.jpg")
    tem = read_tem(FRLL / s / "front.tem")
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), 8.0, 1.0)
    rot = cv2.warpAffine(img, m, (w, h), borderMode=cv2.BORDER_REPLICATE)
    tem_rot = np.c_[tem, np.ones(len(tem))] @ m.T
    err = errors(detect_keypoints(rot, "front"), tem_rot)
    assert float(np.mean([err[k] for k in EYE_CORNERS])) <= 0.07, err
    assert err["chin"] <= 0.1 and err["nose_tip"] <= 0.1, err


def test_profile_tops_are_placed_as_the_fronts() -> None:
    """Each profile's head top sits at the front's fraction of the silhouette's top-to-chin
    height (the same two points of the head from every side), whatever the front's top is:
    moved down by the user (hair), the profiles' follow, marked as taken from the front."""
    front, fpts, left, right = _views()

    def fraction(kp: Keypoints) -> float:
        assert kp.silhouette_top is not None
        return (kp["chin"][1] - kp["head_top"][1]) / (kp["chin"][1] - kp.silhouette_top[1])

    for shift in (0.0, 30.0):
        # all but a cheek given: the front is detected, so its silhouette's top is known
        given = {k: p for k, p in fpts.items() if k != "left_cheek"}
        pts = {**given, "head_top": [fpts["head_top"][0], fpts["head_top"][1] + shift]}
        kps = Fit(front, left, right, keypoints={"front": pts}).result("keypoints").keypoints
        for v in ("left", "right"):
            assert fraction(kps[v]) == pytest.approx(fraction(kps["front"]), abs=1e-6)
            assert kps[v].source["head_top"] == "front"
            assert kps[v]["head_top"][1] < kps[v]["back_of_head"][1] < kps[v]["chin"][1]
    assert fraction(kps["front"]) < 0.95


def test_outer_eye_corners_of_a_pale_subject_with_blue_eyes() -> None:
    """On pale skin a blue iris takes the eye box's colour threshold for itself; the outer
    corners still come from the white (a second threshold below the first), not the iris's edge
    (0.09-0.11 of the corner-to-corner width off before)."""
    import facers
    from facers.fit.truth import subject_keypoints

    sub = facers.synthetic_subject(8, size=768)  # pale skin, blue eyes
    truth = subject_keypoints(sub)["front"]
    kp = detect_keypoints(sub.front, "front")
    width = truth["left_eye_outer"][0] - truth["right_eye_outer"][0]
    for name in ("right_eye_outer", "left_eye_outer"):
        err = float(np.hypot(*np.subtract(kp[name], truth[name])))
        assert err < 0.06 * width, (name, err / width)


def test_a_profile_eye_found_on_the_brow_is_looked_for_again(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Synthetic subject 6 at 512², its eyes' white unseen (as where a lid hides it): the right
    profile's strongest dark feature where the eye should be is the brow (0.76 nose-to-chin
    heights above the nose tip, the left eye 0.53, the truth 0.51); normalize looks again
    about the other profile's height."""
    import facers
    from facers.fit import side_keypoints
    from facers.fit.side_keypoints import _eye_height

    monkeypatch.setattr(side_keypoints, "_sclera_end", lambda image, corner, sign, d: corner)
    sub = facers.synthetic_subject(6, size=512)
    alone = detect_keypoints(sub.right, "right")
    n = normalize(sub.front, sub.left, sub.right)
    left, right = (_eye_height(n.keypoints[v]) for v in ("left", "right"))
    assert _eye_height(alone) - left > 0.12  # what the detection alone gives
    assert abs(right - left) <= 0.06
    assert n.keypoints["right"]["nose_tip"] == alone["nose_tip"]  # the rest as detected


@pytest.mark.parametrize("seed", [6, 12])
def test_the_profile_eye_is_the_dark_feature_with_white_behind_it(seed: int) -> None:
    """Synthetic subjects 6 (right profile) and 12 (both): the brow is the strongest dark
    feature in the eye's band (the corner was found 0.25 nose-to-chin heights too high on
    subject 12); the eye is the one the white follows, and its corner is where the white ends
    (the iris's edge was 0.07 nose-to-chin heights in front of it before, on every subject)."""
    import facers
    from facers.fit.truth import subject_keypoints

    sub = facers.synthetic_subject(seed, size=512)
    truth = subject_keypoints(sub)
    for view in ("left", "right"):
        kp = detect_keypoints(getattr(sub, view), view)
        d = kp["chin"][1] - kp["nose_tip"][1]
        err = np.subtract(kp["eye_corner"], truth[view]["eye_corner"])
        assert np.hypot(*err) < 0.03 * d, (view, err / d)


@pytest.mark.parametrize("seed", [1, 6, 14])
def test_a_shaded_cheek_is_still_cheek(seed: int) -> None:
    """Synthetic subjects 1, 6 and 14 at 512²: the light falls off where the subject's left
    cheek turns away, and the skin's colour distance ended the cheek 9-10 px (5 % of the face's
    width) inside the silhouette; the run is the skin's colour in shadow, so the silhouette's
    end is the cheek."""
    import facers
    from facers.fit.truth import subject_keypoints

    sub = facers.synthetic_subject(seed, size=512)
    truth = subject_keypoints(sub)["front"]
    kp = detect_keypoints(sub.front, "front")
    for name in ("right_cheek", "left_cheek"):
        assert kp.source[name] == "silhouette"
        assert abs(kp[name][0] - truth[name][0]) < 3.0, name


def test_shaded_skin_tells_shadow_from_hair() -> None:
    from facers.fit.front_keypoints import _shaded_skin

    skin = np.array([70.0, 14.0, 22.0], np.float32)  # CIELAB
    lab = np.empty((40, 200, 3), np.float32)
    lab[:] = skin
    lab[:, 150:170] = skin * np.array([0.6, 0.6, 0.6], np.float32)  # the same skin, in shadow
    assert _shaded_skin(lab, 20, 100.0, 1, 100.0, 150, 169)
    lab[:, 150:170] = (25.0, 2.0, 8.0)  # dark hair: darker, but another chromaticity
    assert not _shaded_skin(lab, 20, 100.0, 1, 100.0, 150, 169)
    lab[:, 150:170] = skin * np.array([1.2, 1.2, 1.2], np.float32)  # lighter: not a shadow
    assert not _shaded_skin(lab, 20, 100.0, 1, 100.0, 150, 169)
    grey = np.empty_like(lab)
    grey[:] = (70.0, 0.0, 0.0)
    grey[:, 150:170] = (25.0, 0.0, 0.0)  # a grey photo: darker is all one can tell
    assert not _shaded_skin(grey, 20, 100.0, 1, 100.0, 150, 169)


@pytest.mark.parametrize("seed", [3, 17])
def test_a_tall_skull_in_profile_is_skull(seed: int) -> None:
    """Synthetic subjects 3 and 17 (no hair volume): seen from the side, measured from the outer
    eye corner, their skull tops sit 1.10-1.11 eye-to-chin distances above it: within the
    profile's bound, so the silhouette top is the head top (with the front's 1.1 both became
    "anthropometric", 28-45 px off)."""
    import facers
    from facers.fit.truth import subject_keypoints

    sub = facers.synthetic_subject(seed, size=512)
    truth = subject_keypoints(sub)
    for view in ("left", "right"):
        kp = detect_keypoints(getattr(sub, view), view)
        assert kp.source["head_top"] == "silhouette"
        assert abs(kp["head_top"][1] - truth[view]["head_top"][1]) < 3.0


def test_sclera_end_is_the_tip_of_the_white() -> None:
    """A dark iris, then a white wedge narrowing away from the nose and sloping down: the corner
    is the wedge's tip; in a photo without the white, or without colour, it stays put."""
    from facers.fit.side_keypoints import _sclera_end

    img = np.empty((200, 300, 3), np.uint8)
    img[:] = (200, 150, 120)  # skin
    cv2.circle(img, (100, 100), 12, (40, 30, 30), -1)  # iris (the nose is to the left)
    wedge = np.array([[112, 90], [112, 110], [170, 112]], np.int32)  # tip at (170, 112)
    cv2.fillPoly(img, [wedge], (235, 235, 232))
    end = _sclera_end(img, (111.0, 100.0), -1.0, 200.0)
    assert abs(end[0] - 170) <= 2 and abs(end[1] - 111) <= 2.5, end
    bare = np.empty_like(img)
    bare[:] = (200, 150, 120)
    cv2.circle(bare, (100, 100), 12, (40, 30, 30), -1)
    assert _sclera_end(bare, (111.0, 100.0), -1.0, 200.0) == (111.0, 100.0)
    # a white whose back edge runs nearly vertical, its tip low (as the synthetic eye in
    # profile): the tip is found, not the end of the iris's row
    blunt = bare.copy()
    cv2.fillPoly(blunt, [np.array([[112, 88], [112, 112], [150, 118], [154, 110], [149, 88]])],
                 (235, 235, 232))  # fmt: skip
    end = _sclera_end(blunt, (111.0, 100.0), -1.0, 200.0)
    assert abs(end[0] - 154) <= 1 and abs(end[1] - 110) <= 2, end
    grey = cv2.cvtColor(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)
    assert _sclera_end(grey, (111.0, 100.0), -1.0, 200.0) == (111.0, 100.0)  # no colour: stay


def test_similarity_with_an_angle_matches_opencv() -> None:
    """A turned similarity: cv2's matrix convention, exact inverse and composition."""
    a = Similarity(1.3, 5.0, -7.0, 12.0)
    b = Similarity(0.8, -2.0, 3.0, -5.0)
    p = np.random.default_rng(0).normal(size=(6, 2)) * 100
    m = cv2.getRotationMatrix2D((0.0, 0.0), 12.0, 1.3)
    assert np.allclose(a.matrix[:, :2], m[:, :2]) and np.allclose(a.matrix[:, 2], [5.0, -7.0])
    assert np.allclose(a.inverse().apply(a.apply(p)), p)
    assert np.allclose(a.then(b).apply(p), b.apply(a.apply(p)))
    assert np.allclose(Similarity(2.0, 1.0, 2.0).apply([[3.0, 4.0]]), [[7.0, 10.0]])


def test_smooth1_is_scipys_gaussian_filter1d() -> None:
    """The profiles' smoothing is scipy's ``gaussian_filter1d(mode="nearest")`` bit for bit (it
    is written out so that the photos' examination does not wait for scipy.ndimage's import):
    float64, float32 and integer profiles, numpy and Python sigmas, short and long."""
    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(7)
    for t in range(300):
        n = int(rng.integers(1, 300))
        sigma: Any = float(rng.choice([rng.uniform(0.05, 30.0), 0.3, 1.0, 2.0]))
        sigma = (sigma, np.float32(sigma), np.float64(sigma))[t % 3]
        x = rng.normal(size=n) * 10 ** rng.uniform(-3, 3)
        if t % 4 == 1:
            x = x.astype(np.float32)
        elif t % 4 == 2:
            x = (x * 50).astype(np.int64)
        want = gaussian_filter1d(x, max(0.5, sigma), mode="nearest")
        got = smooth1(x, sigma)
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
