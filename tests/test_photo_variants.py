"""Photos as users take them (issue 17, "real photos of anyone"): EXIF orientation, bit depth,
alpha, greyscale, size, crop, exposure, backdrop colour, roll. Each case is made on the fly from
a fixture photo of ../shared/faces/frll (skipped when absent) or drawn here;
``benches/eval_photo_variants.py`` runs every variant on FRLL-50 subjects."""

from __future__ import annotations

import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from facers.fit.heuristic import HeuristicDetector
from facers.fit.photos import Photo, load_photo
from PIL import Image, ImageOps

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
frll = pytest.mark.skipif(not FRLL.is_dir(), reason=f"{FRLL} not present")


def _pattern() -> np.ndarray:
    """A 240 x 320 RGB image no turn or mirror leaves unchanged."""
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    return np.asarray(np.kron(img, np.ones((8, 8, 1), np.uint8)), np.uint8)


@pytest.mark.parametrize("fmt", ["png", "webp", "jpg", "tiff"])
@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_is_applied_in_every_format(
    fmt: str, orientation: int, tmp_path: Path
) -> None:
    """A photo stored turned or mirrored with an EXIF Orientation tag loads as a viewer shows
    it (as Pillow's ``exif_transpose``), in PNG and WebP too, whose orientation OpenCV's
    decoder ignores when it keeps alpha and bit depth."""
    path = tmp_path / f"p.{fmt}"
    im = Image.fromarray(_pattern())
    exif = im.getexif()
    exif[0x0112] = orientation
    im.save(path, exif=exif, **({"lossless": True} if fmt == "webp" else {"quality": 95}))
    with Image.open(path) as stored:
        shown = np.asarray(ImageOps.exif_transpose(stored).convert("RGB"))
    got = load_photo(path, "front")
    assert got.shape == shown.shape
    assert np.abs(got.astype(int) - shown.astype(int)).mean() < 3.0


def test_a_16_bit_array_is_scaled_like_a_16_bit_file(tmp_path: Path) -> None:
    img = np.random.default_rng(1).integers(0, 65536, (210, 220, 3)).astype(np.uint16)
    path = tmp_path / "p16.png"
    cv2.imwrite(str(path), img[:, :, ::-1])
    from_file = load_photo(path)
    from_array = load_photo(img)
    assert from_array.dtype == np.uint8 and np.array_equal(from_file, from_array)
    assert np.array_equal(load_photo(np.full((210, 220), 65535, np.uint16)), 255 + 0 * from_file)


# ---------------------------------------------------------------------------------------------
# Real photos made into what users' photos look like (FRLL 001: curls, a bun)

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
from eval_photo_variants import _recolour  # noqa: E402


def _jpeg(rgb: np.ndarray, folder: Path, quality: int = 95) -> np.ndarray:
    """``rgb`` saved as a JPEG file and loaded again."""
    path = folder / "photo.jpg"
    cv2.imwrite(
        str(path), np.ascontiguousarray(rgb[:, :, ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality]
    )
    return load_photo(path)


@frll
def test_a_light_blue_backdrop_is_not_the_neutral_of_skin(tmp_path: Path) -> None:
    """A profile on a light-blue backdrop (recoloured by its silhouette, saved as a JPEG) finds
    the keypoints it finds on the grey one: the backdrop was the skin test's neutral, so that
    hair read as skin (001's left profile: chin 100 px, back of head 220 px off)."""
    img = load_photo(FRLL / "001" / "profile_left.jpg")
    blue = _jpeg(_recolour(img, (170.0, 200.0, 235.0)), tmp_path)
    det = HeuristicDetector()
    a = det.detect(Photo.of(img), "left", {})
    b = det.detect(Photo.of(blue), "left", {})
    for name in ("nose_tip", "chin", "eye_corner", "back_of_head"):
        assert np.hypot(*np.subtract(a[name], b[name])) <= 6.0, (name, a[name], b[name])


@frll
def test_a_grey_photos_cheeks_are_not_its_hair() -> None:
    """The front made grey: its cheeks lie where the colour photo's do (within 6 % of the outer
    eye corners' distance, 19 px), not out in the curls beside the face (97 and 82 px before
    grey photos weighed lightness more)."""
    img = load_photo(FRLL / "001" / "front.jpg")
    grey = np.repeat(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)[:, :, None], 3, axis=2)
    det = HeuristicDetector()
    a = det.detect(Photo.of(img), "front", {})
    b = det.detect(Photo.of(grey), "front", {})
    span = abs(a["left_eye_outer"][0] - a["right_eye_outer"][0])
    for name in ("left_cheek", "right_cheek"):
        assert abs(a[name][0] - b[name][0]) <= 0.06 * span, (name, a[name], b[name])


def _rolled(img: np.ndarray, degrees: float) -> np.ndarray:
    h, w = img.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2, h / 2), degrees, 1.0)
    out = cv2.warpAffine(img, m, (w, h), flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    return np.asarray(out, np.uint8)


@frll
def test_a_rolled_front_is_levelled_by_the_normalization() -> None:
    """A front rolled by 7°: the normalization turns it level about the eyes (the fit's head is
    level; the face still projects onto the rolled photo), a studio front (001: 2.6°) is left
    as it is."""
    from facers.fit import Fit
    from facers.fit.normalize import FRONT_LEVEL_MIN_DEG, front_roll

    paths = [FRLL / "001" / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    plain = Fit(*paths).result("normalize")
    assert plain.transforms["front"].angle == 0.0
    assert abs(front_roll(plain.keypoints["front"])) < FRONT_LEVEL_MIN_DEG
    front = _rolled(load_photo(paths[0]), 7.0)
    norm = Fit(front, *paths[1:]).result("normalize")
    t = norm.transforms["front"]
    # cv2's 7° turns the photo counter-clockwise: levelling it turns it back
    assert abs(t.angle - (front_roll(plain.keypoints["front"]) - 7.0)) < 1.0, t
    assert abs(front_roll(norm.normalized_keypoints["front"])) < 1e-6
    # the normalized front is the rolled photo turned level: its eyes lie where the plain one's
    # do, its chin on their row (the plain one's 2.6° turn it sideways, 15 px)
    for name in ("right_eye_outer", "left_eye_outer", "chin"):
        a, b = plain.normalized_keypoints["front"][name], norm.normalized_keypoints["front"][name]
        assert abs(a[1] - b[1]) < 10.0 and abs(a[0] - b[0]) < (10.0 if "eye" in name else 25.0)


FRLL50 = FRLL.parent / "frll50"


@pytest.mark.skipif(not (FRLL50 / "013").is_dir(), reason="frll50 subject 013 not present")
def test_grey_profiles_of_curls_face_the_way_they_are_named() -> None:
    """013's profiles made grey: no colour tells skin from hair, and the curls make the right
    profile's silhouette protrude most at the back (shape alone: nose to the left), which was
    refused as mirrored (and ``fix_orientation`` would have mirrored a correct photo). A lone
    profile facing against its name on such evidence is taken as named, and its keypoints are
    found facing that way; the same photo given as both profiles is still refused."""
    from facers.fit import Fit, OrientationError

    names = ("front.jpg", "profile_left.jpg", "profile_right.jpg")
    grey = [cv2.cvtColor(load_photo(FRLL50 / "013" / n), cv2.COLOR_RGB2GRAY) for n in names]
    fit = Fit(*grey)
    kps = fit.result("keypoints")
    assert kps.orientation.ok
    for view in ("left", "right"):
        kp = kps.keypoints[view]
        towards_left = kp["nose_tip"][0] < kp["back_of_head"][0]
        assert towards_left == (view == "left"), (view, kp["nose_tip"], kp["back_of_head"])
    with pytest.raises(OrientationError, match="right photo looks mirrored"):
        Fit(grey[0], grey[1], grey[1]).result("keypoints")


GREY_FRINGES = (
    ("101", "right"),
    ("104", "left"),
    ("104", "right"),
    ("092", "left"),
    ("092", "right"),
)


@pytest.mark.skipif(
    not all((FRLL50 / s).is_dir() for s, _ in GREY_FRINGES), reason="frll50 subjects not present"
)
@pytest.mark.parametrize(("subject", "view"), GREY_FRINGES)
def test_a_grey_profiles_nose_tip_is_not_hair_as_light_as_skin(subject: str, view: str) -> None:
    """In grey, hair as light as skin (above a dark fringe: 101, 104; curls: 092) had been
    counted among the face's skin rows and the nose tip found in it, 330-650 px above the nose
    (the fit then refused the head as a third of its height); hair is grainier than skin."""
    det = HeuristicDetector()
    img = load_photo(FRLL50 / subject / f"profile_{view}.jpg")
    grey = np.repeat(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)[:, :, None], 3, axis=2)
    a = det.detect(Photo.of(img), view, {})
    b = det.detect(Photo.of(grey), view, {})
    assert np.hypot(*np.subtract(a["nose_tip"], b["nose_tip"])) <= 25.0, (a, b)
    assert abs(a["chin"][1] - b["chin"][1]) <= 40.0, (a, b)


GREY_BUNS = ("003", "009", "026", "064")


@pytest.mark.skipif(
    not all((FRLL50 / s).is_dir() for s in GREY_BUNS), reason="frll50 subjects not present"
)
@pytest.mark.parametrize("subject", GREY_BUNS)
def test_grey_profiles_with_a_bun_face_the_way_they_are_named(subject: str) -> None:
    """Grey profiles with a bun or a ponytail (003, 009, 026, 064): the hair protrudes more
    than the nose, so the silhouette's shape alone pointed both the wrong way and the pair was
    refused as swapped. The face's edge is smooth skin and the back of the head grainy hair:
    each faces as named again, and the same photos given swapped are still refused."""
    from facers.fit.orientation import OrientationError, Oriented, examine_photo, orient
    from facers.fit.photos import Photos, as_photo

    names = ("front.jpg", "profile_left.jpg", "profile_right.jpg")
    grey = [
        as_photo(cv2.cvtColor(load_photo(FRLL50 / subject / n), cv2.COLOR_RGB2GRAY)) for n in names
    ]
    for view, photo in zip(("left", "right"), grey[1:], strict=True):
        seen = examine_photo(photo)
        assert seen.facing is not None and seen.facing.by == "grain", seen.describe()
        assert seen.nose == view, seen.describe()
    oriented = orient(Photos(grey[0], grey[1], grey[2]), {}, fix=False)
    assert isinstance(oriented, Oriented) and oriented.orientation.ok
    with pytest.raises(OrientationError, match="look swapped"):
        orient(Photos(grey[0], grey[2], grey[1]), {}, fix=False)


def test_a_drawn_head_has_no_grain_to_judge_by() -> None:
    """A flat-coloured drawn head in grey: neither edge has a photo's grain, so the shape
    decides (the eye's edge inside the face's band is not taken for hair)."""
    from facers.fit.side_keypoints import profile_facing

    img = np.full((600, 600, 3), 200, np.uint8)
    cv2.ellipse(img, (330, 230), (125, 150), 0, 0, 360, (120, 120, 120), -1)
    cv2.rectangle(img, (290, 380), (400, 599), (120, 120, 120), -1)
    face = [(230, 140), (206, 200), (206, 240), (165, 312), (205, 330), (215, 415), (330, 230)]
    cv2.fillPoly(img, [np.array(face, np.int32)], (120, 120, 120))
    cv2.ellipse(img, (222, 240), (12, 6), 0, 0, 360, (30, 30, 30), -1)
    for image, nose in ((img, "left"), (np.ascontiguousarray(img[:, ::-1]), "right")):
        got = profile_facing(image)
        assert got.by == "shape" and got.nose == nose, got


@frll
def test_a_grey_profiles_nose_tip_is_not_its_hair() -> None:
    """In a grey photo the profile's skin rows are told by lightness (no colour): 001's nose
    tip was taken 30 px off in both profiles (curls beside the face counted as skin), 045's
    fringe for the nose (frll50, 318 px)."""
    det = HeuristicDetector()
    for view in ("left", "right"):
        img = load_photo(FRLL / "001" / f"profile_{view}.jpg")
        grey = np.repeat(cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)[:, :, None], 3, axis=2)
        a = det.detect(Photo.of(img), view, {})
        b = det.detect(Photo.of(grey), view, {})
        assert np.hypot(*np.subtract(a["nose_tip"], b["nose_tip"])) <= 8.0, (view, a, b)
        assert np.hypot(*np.subtract(a["chin"], b["chin"])) <= 8.0, (view, a, b)


@pytest.mark.parametrize(
    ("seed", "backdrop"),
    [(15, None), (1, (236, 224, 228)), (3, (236, 224, 228))],
    ids=["15-studio", "1-pink", "3-pink"],
)
def test_a_tinted_backdrop_keeps_a_synthetic_profiles_chin(
    seed: int, backdrop: tuple[int, int, int] | None, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A synthetic right profile on a slightly tinted backdrop (the studio's under 15's white
    balance, CIELAB chroma 3.3; a pink one, 4.8) finds its chin within 20 px of the true one,
    however much of the tint the skin test takes for the white balance (none, up to
    :data:`NEUTRAL_CHROMA_MAX`, all of it): when the skin's reference was the band's 80th
    percentile (15's auburn hair) the neck's skin stood at the threshold, and each of these
    lost its chin at one of the three (116-181 px off)."""
    import facers
    from facers.fit import side_keypoints
    from facers.fit.photos import clear_cache
    from facers.fit.truth import subject_keypoints

    kw = {} if backdrop is None else {"background": backdrop}
    sub = facers.synthetic_subject(seed, size=1024, **kw)
    truth = np.asarray(subject_keypoints(sub)["right"]["chin"])
    try:
        for clip in (0.0, side_keypoints.NEUTRAL_CHROMA_MAX, np.inf):
            monkeypatch.setattr(side_keypoints, "NEUTRAL_CHROMA_MAX", clip)
            clear_cache()  # the profile's rows are cached by the photo's content
            chin = HeuristicDetector().detect(Photo.of(sub.right), "right", {})["chin"]
            assert np.hypot(*(np.asarray(chin) - truth)) <= 20.0, (clip, chin, truth)
    finally:
        clear_cache()
