"""evaluate: novel-view metrics on constructed masks and images with known answers, the outline
and feature alignment, and a synthetic subject seen at ±45° through the camera (its ground truth
against itself, a wrong yaw, the fitted face)."""

from __future__ import annotations

import copy
import math
import types

import cv2
import facers
import numpy as np
import pytest
from facers import evaluate as ev
from facers.errors import InputError, ShapeError
from facers.face import Face
from facers.fit import customize
from facers.fit.truth import subject_keypoints
from facers.render import render, view_rotation
from facers.synthetic import BACKGROUND, STUDIO_LIGHT

SIZE = 384
#: A subject whose texture the fit de-lights (as tests/test_texture.py's): its renders can
#: match a photo's shading; a baked one keeps the side photos' head-on light on the cheeks.
SEED = 3


# --- constructed masks and images -------------------------------------------------------------


def ellipse(shape: tuple[int, int], centre: tuple[int, int], axes: tuple[int, int]) -> np.ndarray:
    m = np.zeros(shape, np.uint8)
    cv2.ellipse(m, centre, axes, 0, 0, 360, 1, -1)
    return m.astype(bool)


def head_mask(shape: tuple[int, int], at: tuple[int, int]) -> np.ndarray:
    """A head-like silhouette looking left: a skull, a nose and a chin on its left side."""
    x, y = at
    m = ellipse(shape, (x, y), (60, 80))
    m |= ellipse(shape, (x - 58, y + 5), (14, 9))  # nose
    m |= ellipse(shape, (x - 40, y + 62), (16, 14))  # chin
    m[y + 60 : y + 140, x - 30 : x + 35] = True  # neck
    return m


def test_orbit_rotation_matches_the_named_views() -> None:
    for view, yaw in (("front", 0), ("left", 90), ("right", -90), ("back", 180),
                      ("three_quarter", 40), ("three_quarter_right", -40)):  # fmt: skip
        np.testing.assert_allclose(ev.orbit_rotation(yaw), view_rotation(view), atol=1e-12)
    rot = ev.orbit_rotation(45, -20)
    np.testing.assert_allclose(rot @ rot.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(rot) == pytest.approx(1.0)
    assert rot[2, 1] > 0.3  # from below: the camera looks up (+y)
    assert rot[1, 1] < 0  # image down is still mostly model −y
    with pytest.raises(InputError, match="pitch"):
        ev.orbit_rotation(0, 90)


def test_orbit_camera_frames_the_vertices_at_the_scale() -> None:
    v = np.random.default_rng(0).normal(size=(200, 3))
    cam = ev.orbit_camera(v, 30, -10, scale=57.0)
    px, depth = cam.project(v, return_depth=True)
    assert cam.focal == 57.0 and (depth >= 1 - 1e-9).all()
    assert px.min() == pytest.approx(4.0) and (px[:, 0] <= cam.width - 4).all()
    assert (px[:, 1] <= cam.height - 4).all()


def test_silhouette_iou_known_answers() -> None:
    a = np.zeros((100, 100), bool)
    b = np.zeros((100, 100), bool)
    a[10:50, 10:50] = True  # 1600
    b[30:70, 10:50] = True  # 1600, overlapping 20 rows: 800
    assert ev.silhouette_iou(a, b, (0, 99)) == pytest.approx(800 / 2400)
    assert ev.silhouette_iou(a, b, (30, 49)) == pytest.approx(1.0)  # only the common rows
    assert ev.silhouette_iou(a, b, (80, 99)) == 0.0
    assert ev.silhouette_iou(a, a, (0, 99)) == 1.0
    with pytest.raises(ShapeError, match="photo_mask"):
        ev.silhouette_iou(a, b[:50], (0, 99))


def test_far_side_outline_measures_a_shifted_edge() -> None:
    a = head_mask((300, 300), (150, 110))
    b = a.copy()
    # the photo's face side 7 px further left on rows 100..179, nothing else changed
    b[100:180] |= np.roll(a[100:180], -7, axis=1)
    dist, signed = ev.far_side_outline(a, b, (100, 179), -1)
    assert dist == pytest.approx(7.0) and signed == pytest.approx(-7.0)  # render inside
    dist, signed = ev.far_side_outline(b, a, (100, 179), -1)
    assert signed == pytest.approx(7.0)  # render beyond the photo, towards the nose
    assert ev.far_side_outline(a, a, (0, 299), -1) == (0.0, 0.0)
    # the other side (the back of the head) did not move
    assert ev.far_side_outline(a, b, (100, 179), 1)[0] == 0.0
    cols = ev.outline_columns(a, (0, 5), -1)
    assert np.isnan(cols).all()
    assert np.isnan(ev.far_side_outline(a, b, (0, 5), -1)[0])


def test_silhouette_losses_add_up_to_the_lost_iou_by_region() -> None:
    a = head_mask((300, 300), (150, 110))  # the render, looking left (the nose on side −1)
    b = a.copy()
    b[40:60, 200:230] = True  # the photo's hair behind the skull, crown to brows (rows 30..80)
    a[150:170, 60:90] = True  # the render's cheek beyond the photo's, on the face's rows
    rows = {"head_top": 30.0, "brow": 80.0, "chin": 190.0}
    got = ev.silhouette_losses(a, b, rows, (150.0, 20.0), -1)
    assert set(got) == {f"{r}/{c}/{w}" for r in ev.LOSS_ROWS for c in ev.LOSS_COLUMNS
                        for w in ("render", "photo")}  # fmt: skip
    assert sum(got.values()) == pytest.approx(1 - ev.silhouette_iou(a, b, (0, 190)))
    union = np.count_nonzero((a | b)[:191])
    only_b, only_a = np.count_nonzero(b & ~a), np.count_nonzero(a & ~b)
    assert got["top/back/photo"] == pytest.approx(only_b / union)
    assert got["face/front/render"] == pytest.approx(only_a / union)
    assert sum(v for k, v in got.items() if k not in ("top/back/photo", "face/front/render")) == 0
    # the other way round: the nose to the right, so the cheek is behind and the hair in front
    flip = ev.silhouette_losses(a[:, ::-1], b[:, ::-1], rows, (149.0, 20.0), 1)
    assert flip["top/back/photo"] == pytest.approx(got["top/back/photo"])
    assert ev.silhouette_losses(a, a, rows, (150.0, 20.0), -1)["face/ear/render"] == 0.0
    with pytest.raises(InputError, match="rows"):
        ev.silhouette_losses(a, b, {"chin": 190.0}, (150.0, 20.0), -1)


def test_appearance_ncc_known_answers() -> None:
    rng = np.random.default_rng(1)
    g = rng.integers(20, 200, (64, 64)).astype(np.uint8)
    a = np.dstack([g] * 3)
    inside = np.ones((64, 64), bool)
    b = np.dstack([np.clip(g.astype(int) // 2 + 30, 0, 255).astype(np.uint8)] * 3)
    assert ev.appearance_ncc(a, b, inside, (0, 63)) == pytest.approx(1.0, abs=0.01)
    assert ev.appearance_ncc(a, 255 - a, inside, (0, 63)) == pytest.approx(-1.0)
    noise = rng.integers(0, 255, (64, 64, 3)).astype(np.uint8)
    assert abs(ev.appearance_ncc(a, noise, inside, (0, 63))) < 0.1
    assert math.isnan(ev.appearance_ncc(a, np.full_like(a, 9), inside, (0, 63)))
    # only the rows asked for, inside the eroded region
    c = a.copy()
    c[:32] = 255 - c[:32]
    assert ev.appearance_ncc(a, c, inside, (40, 63)) == pytest.approx(1.0)
    assert ev.appearance_ncc(a, c, inside, (0, 63), erode=0) < 0.1
    assert math.isnan(ev.appearance_ncc(a, a, inside, (0, 63), erode=40))
    with pytest.raises(InputError, match="erode"):
        ev.appearance_ncc(a, a, inside, (0, 63), erode=-1)


def test_appearance_ncc_regions_finds_the_region_that_loses_it() -> None:
    """The split of :func:`appearance_ncc` by regions: on the metric's own pixels (the
    eroded mask, the rows), the region whose render is noise has the lowest local NCC, pulls
    the whole figure down (``without`` > 0) and is worth the most when matched; a region
    rendered right is not."""
    rng = np.random.default_rng(2)
    yy, xx = np.mgrid[0:80, 0:80]
    g = (60 + xx + 0.5 * yy + rng.normal(0, 8, (80, 80))).clip(0, 255).astype(np.uint8)
    photo = np.dstack([g] * 3)
    render = photo.copy()
    regions = np.where(xx < 40, 0, 1)
    regions[:10] = -1  # no region: left out of the split, kept in the metric
    bad = (xx >= 40) & (yy > 30)
    render[bad] = rng.integers(0, 255, (int(bad.sum()), 1)).astype(np.uint8)
    regions[bad] = 2
    inside = np.ones((80, 80), bool)
    inside[:, 75:] = False
    rows = (5.0, 70.0)
    whole = ev.appearance_ncc(render, photo, inside, rows)
    got = ev.appearance_ncc_regions(render, photo, inside, rows, regions)
    assert set(got) == {0, 1, 2}
    assert got[2]["local"] < 0.2 < 0.95 < got[0]["local"]
    assert got[2]["without"] > 0.1 and got[0]["without"] < 0.0
    assert got[2]["matched"] > max(got[0]["matched"], got[1]["matched"]) and got[2]["matched"] > 0.1
    assert got[0]["difference"] == pytest.approx(0.0)
    # the shares are of the metric's pixels: eroded by NCC_ERODE, rows 5..70 only
    kept = np.zeros((80, 80), bool)
    kept[5:71, 3:72] = True
    share = (kept & (regions == 2)).sum() / kept.sum()
    assert got[2]["share"] == pytest.approx(share)
    assert sum(v["share"] for v in got.values()) == pytest.approx(1 - 5 * 69 / kept.sum())
    # the metric is the same: a region split changes nothing of it
    assert ev.appearance_ncc(render, photo, inside, rows) == whole
    with pytest.raises(ShapeError, match="regions"):
        ev.appearance_ncc_regions(render, photo, inside, rows, regions[:-1])
    with pytest.raises(InputError, match="regions"):
        ev.appearance_ncc_regions(render, photo, inside, rows, regions.astype(float))


def test_align_outline_recovers_a_shift_despite_hair() -> None:
    render_mask = head_mask((300, 260), (140, 110))
    photo = np.zeros((500, 600), bool)
    photo[37:337, 111:371] = render_mask  # the true shift: (111, 37)
    rows = (60.0, 180.0)
    shift, cost = ev.align_outline(render_mask, photo, rows, truncation=10.0, side=-1)
    assert shift == (111, 37) and cost == pytest.approx(0.0, abs=0.5)
    # hair: a mass over the crown and behind the head, larger than the skull
    hair = photo.copy()
    hair |= ellipse(hair.shape, (111 + 175, 37 + 80), (95, 110))
    hair &= ~(np.arange(600)[None, :] < 111 + 85)  # hair stays behind the face
    hair |= photo
    assert ev.align_outline(render_mask, hair, rows, truncation=10.0, side=-1)[0] == (111, 37)
    # the IoU does not know where the head is inside the hair: a shift into it is as good
    inside = np.zeros_like(hair)
    inside[37:337, 141:401] = render_mask
    rows_all = (0, 37 + 180)
    assert (
        ev.silhouette_iou(inside & hair, hair, rows_all)
        >= ev.silhouette_iou(photo, hair, rows_all) - 0.02
    )
    # candidates: the best first, the others at least the separation away from it
    cands = ev.outline_candidates(
        render_mask, hair, rows, truncation=10.0, side=-1, count=3, separation=40.0
    )
    assert cands[0][0] == (111, 37) and len(cands) == 3
    assert [c for _, c in cands] == sorted(c for _, c in cands)
    assert all(max(abs(s[0] - 111), abs(s[1] - 37)) >= 20 for s, _ in cands[1:])
    with pytest.raises(InputError, match="no outline"):
        ev.align_outline(render_mask, photo, (0, 5), truncation=10.0)
    with pytest.raises(InputError, match="count"):
        ev.outline_candidates(render_mask, photo, rows, truncation=10.0, count=0)


def test_outline_candidates_within_bounds() -> None:
    """Two copies of the head in the photo, the second one's outline a little worse (a notch in
    its face side): without bounds the first wins, with bounds around the second it does;
    bounds that reach no placement are refused."""
    render_mask = head_mask((300, 260), (140, 110))
    photo = np.zeros((500, 900), bool)
    photo[37:337, 111:371] = render_mask
    photo[150:450, 560:820] = render_mask
    photo[150 + 100 : 150 + 130, 560 : 560 + 100] = False  # the nose
    rows = (60.0, 280.0)
    best = ev.outline_candidates(render_mask, photo, rows, truncation=10.0, side=-1)[0]
    assert best[0] == (111, 37)
    near = ev.outline_candidates(
        render_mask, photo, rows, truncation=10.0, side=-1, bounds=((500, 600), (120, 180))
    )[0]
    assert near[0] == (560, 150) and near[1] > best[1]
    with pytest.raises(InputError, match="bounds"):
        ev.outline_candidates(render_mask, photo, rows, truncation=10.0,
                              bounds=((5000, 6000), (0, 10)))  # fmt: skip
    with pytest.raises(InputError, match="bounds"):
        ev.outline_candidates(render_mask, photo, rows, truncation=10.0,
                              bounds=((10, 0), (0, 10)))  # fmt: skip


def test_refine_by_features_recovers_a_small_shift_within_its_radius() -> None:
    rng = np.random.default_rng(2)
    texture = cv2.GaussianBlur(rng.uniform(0, 255, (400, 400)).astype(np.float32), (0, 0), 3)
    photo = np.dstack([np.clip(texture, 0, 255).astype(np.uint8)] * 3)
    render_image = photo[150:250, 120:240].copy()  # at (120, 150) in the photo
    region = np.ones(render_image.shape[:2], bool)
    got, score = ev.refine_by_features(render_image, region, photo, (124, 147), 6, 300.0)
    assert got == (120, 150) and score > 0.9
    got, _ = ev.refine_by_features(render_image, region, photo, (130, 150), 4, 300.0)
    assert got[0] >= 126  # the radius bounds the search
    assert ev.refine_by_features(render_image, ~region, photo, (5, 6), 4, 300.0)[0] == (5, 6)
    # two regions: each correlation normalized over its own pixels, their mean decides; a
    # small region the photo contradicts (its pixels replaced) outweighs its size
    top, rest = region.copy(), region.copy()
    top[20:], rest[:20] = False, False
    got, score = ev.refine_by_features(render_image, [top, rest], photo, (124, 147), 6, 300.0)
    assert got == (120, 150) and score > 0.9
    other = photo.copy()
    other[150:170, 120:240] = photo[153:173, 122:242]  # the top rows seen 2 px left, 3 up
    alone, _ = ev.refine_by_features(render_image, rest, other, (124, 147), 6, 300.0)
    both, _ = ev.refine_by_features(render_image, [top, rest], other, (124, 147), 6, 300.0)
    assert alone == (120, 150) and both != alone
    with pytest.raises(InputError, match="region"):
        ev.refine_by_features(render_image, [], photo, (124, 147), 6, 300.0)


def test_outline_costs_are_the_candidates_costs_at_every_shift() -> None:
    """outline_costs: the chamfer distance of outline_candidates at every shift of a window, its
    index [dy - dy_min, dx - dx_min]; lowest (0) at the true shift."""
    render_mask = head_mask((300, 260), (140, 110))
    photo = np.zeros((500, 600), bool)
    photo[37:337, 111:371] = render_mask
    hair = ellipse(photo.shape, (111 + 175, 37 + 80), (95, 110))
    photo |= hair & ~(np.arange(600)[None, :] < 111 + 85)  # hair behind the head
    rows = (60.0, 180.0)
    shifts = ((90, 140), (20, 60))
    costs = ev.outline_costs(render_mask, photo, rows, shifts, truncation=10.0, side=-1)
    assert costs.shape == (41, 51)
    i, j = np.unravel_index(int(np.argmin(costs)), costs.shape)
    assert (90 + j, 20 + i) == (111, 37) and costs[i, j] < 1.0
    assert costs.max() <= 10.0 + 1e-4
    for (dx, dy), cost in ev.outline_candidates(render_mask, photo, rows, truncation=10.0,
                                                side=-1, count=3, separation=20.0):  # fmt: skip
        if 90 <= dx <= 140 and 20 <= dy <= 60:
            assert costs[dy - 20, dx - 90] == pytest.approx(cost, abs=0.05)
    with pytest.raises(InputError, match="shifts"):
        ev.outline_costs(render_mask, photo, rows, ((5, 1), (0, 1)), truncation=10.0)


def _textured_head(seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A head-like render (image, mask) with a random texture, and an 'eye' patch inside it."""
    rng = np.random.default_rng(seed)
    mask = head_mask((300, 260), (140, 110))
    tex = cv2.GaussianBlur(rng.uniform(0, 255, mask.shape).astype(np.float32), (0, 0), 2.0)
    tex = (tex - tex.mean()) * 4 + 128
    image = np.dstack([np.clip(tex, 0, 255).astype(np.uint8)] * 3)
    image[~mask] = (24, 24, 28)
    eye = np.zeros(mask.shape, bool)
    eye[80:120, 90:140] = True
    return image, mask, eye


def test_place_keeps_to_the_outline_against_a_decoy_feature() -> None:
    """A photo that shows the render's head at (111, 37) with its features blurred and noisy
    (a fit's texture is not the photo), and the render's eye patch itself, exactly, 50 pixels
    lower and 30 to the right (on the cheek): the features alone go to the decoy; with the
    outline's weight the placement stays on the head, its lead over the decoy the margin."""
    image, mask, eye = _textured_head(5)
    rng = np.random.default_rng(6)
    true, decoy = (111, 37), (141, 87)
    photo = np.full((500, 600, 3), 200, np.uint8)
    photo_mask = np.zeros((500, 600), bool)
    photo_mask[37:337, 111:371] = mask
    seen = cv2.GaussianBlur(image, (0, 0), 1.5).astype(np.float32)
    seen += rng.normal(0, 25, seen.shape[:2])[..., None]
    photo[37:337, 111:371][mask] = np.clip(seen, 0, 255).astype(np.uint8)[mask]
    photo[87 + 80 : 87 + 120, 141 + 90 : 141 + 140] = image[80:120, 90:140]
    args = (image, mask, [eye], photo, photo_mask, (60.0, 280.0), ((61, 161), (0, 100)))
    kw = dict(head_height=200.0, truncation=10.0, side=-1)
    alone = ev.place(*args, **kw, weight=0.0)
    assert alone.shift == decoy and alone.features > 0.95
    got = ev.place(*args, **kw)
    assert got.shift == true and got.outline < 0.5 and 0.3 < got.features < alone.features
    assert got.score == pytest.approx(got.features - ev.PLACEMENT_OUTLINE_WEIGHT * got.outline / 10)
    assert 0 < got.margin < got.score - (alone.features - ev.PLACEMENT_OUTLINE_WEIGHT)
    # stable: the render moved by one pixel inside its image moves the placement by one pixel
    moved = ev.place(np.roll(image, 1, axis=1), np.roll(mask, 1, axis=1),
                     [np.roll(eye, 1, axis=1)], *args[3:], **kw)  # fmt: skip
    assert moved.shift == (true[0] - 1, true[1])
    # with nothing to compare (a flat photo) the outline alone places it
    flat = ev.place(image, mask, [eye], np.full_like(photo, 200), *args[4:], **kw)
    assert flat.shift == true and math.isnan(flat.features)
    allowed = np.zeros((101, 101), bool)
    allowed[80:, :] = True  # dy ≥ 80 only
    assert ev.place(*args, **kw, allowed=allowed).shift[1] >= 80
    with pytest.raises(ShapeError, match="allowed"):
        ev.place(*args, **kw, allowed=np.ones((3, 3), bool))


def test_draw_outline_draws_the_boundary_only() -> None:
    img = np.zeros((50, 50, 3), np.uint8)
    m = np.zeros((50, 50), bool)
    m[10:40, 10:40] = True
    out = ev.draw_outline(img, m, (255, 0, 255), 2)
    drawn = (out == (255, 0, 255)).all(axis=2)
    assert drawn[10, 20] and drawn[11, 20] and not drawn[12, 20] and not drawn[25, 25]
    assert not drawn[9, 20] and not img.any()


# --- a synthetic subject at ±45° --------------------------------------------------------------


def three_quarter_photo(sub: facers.SyntheticSubject, view: str, offset=(3.3, -2.6)) -> np.ndarray:
    """The subject's three-quarter photo (ev.synthetic_photo: the head turned in front of the
    front camera), off the pixel grid by a fraction of a pixel."""
    return ev.synthetic_photo(sub, 45.0 * ev.THREE_QUARTER_VIEWS[view][0], offset=offset)


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(SEED, size=SIZE)


@pytest.fixture(scope="module")
def truth(subject: facers.SyntheticSubject) -> types.SimpleNamespace:
    """The ground truth as a textured head render() and the metrics accept."""
    return types.SimpleNamespace(
        vertices=subject.mesh, triangles=subject.triangles, landmarks=subject.head.landmarks,
        texture=subject.texture, uv=subject.uv, uv_triangles=subject.uv_triangles,
    )  # fmt: skip


@pytest.fixture(scope="module")
def photos(subject: facers.SyntheticSubject) -> dict[str, np.ndarray]:
    return {view: three_quarter_photo(subject, view) for view in ev.THREE_QUARTER_VIEWS}


@pytest.fixture(scope="module")
def fitted(subject: facers.SyntheticSubject) -> Face:
    # customize textures the face, as apply_texture would
    return customize(subject.front, subject.left, subject.right,
                     keypoints=subject_keypoints(subject))  # fmt: skip


def test_photo_silhouette_is_exact_on_a_synthetic_photo(
    subject: facers.SyntheticSubject, photos: dict[str, np.ndarray]
) -> None:
    photo = photos["three_quarter_left"]
    truth_mask = np.abs(photo.astype(int) - BACKGROUND).sum(axis=2) > 0
    got = ev.photo_silhouette(photo)
    assert ev.silhouette_iou(got, truth_mask, (0, SIZE - 1)) > 0.99


@pytest.mark.parametrize("view", list(ev.THREE_QUARTER_VIEWS))
def test_the_truth_against_itself(
    truth: types.SimpleNamespace, subject: facers.SyntheticSubject,
    photos: dict[str, np.ndarray], view: str,
) -> None:  # fmt: skip
    sign = ev.THREE_QUARTER_VIEWS[view][0]
    f = subject.cameras["left"].focal
    right = ev.evaluate_view(truth, photos[view], sign * 45, scale=f, light=STUDIO_LIGHT)
    assert right.iou > 0.99 and right.iou_from_crown > 0.99
    assert right.outline < 0.004 and right.ncc > 0.95  # a sub-pixel offset: not 1
    # a wrong yaw sign (the other three-quarter view) and a wrong yaw are measurably worse
    wrong = ev.evaluate_view(truth, photos[view], -sign * 45, scale=f, light=STUDIO_LIGHT)
    assert wrong.iou < right.iou - 0.15
    assert wrong.outline > right.outline + 0.01 and wrong.ncc < right.ncc - 0.4
    less = ev.evaluate_view(truth, photos[view], sign * 30, scale=f, light=STUDIO_LIGHT)
    assert less.iou < right.iou - 0.08 and less.outline > right.outline + 0.01
    assert less.ncc < right.ncc - 0.1
    # moving the photo's content moves the alignment, not the figures
    moved = three_quarter_photo(subject, view, offset=(3.3 + 17.0, -2.6 - 9.0))
    again = ev.evaluate_view(truth, moved, sign * 45, scale=f, light=STUDIO_LIGHT)
    assert np.subtract(again.shift, right.shift).tolist() == [17, -9]
    assert again.iou == pytest.approx(right.iou, abs=2e-3)
    assert again.ncc == pytest.approx(right.ncc, abs=5e-3)
    # an anchor: the head's centre expected where it is (a window of 0.05 head heights) finds
    # the same shift; expected 0.4 head heights lower, the window keeps the search there
    centre = (truth.vertices.min(axis=0) + truth.vertices.max(axis=0)) / 2
    at = right.camera.project(centre[None])[0]
    same = ev.evaluate_view(truth, photos[view], sign * 45, scale=f, light=STUDIO_LIGHT,
                            anchor=(centre, at), window=(0.05, 0.05))  # fmt: skip
    assert same.shift == right.shift
    low = ev.evaluate_view(truth, photos[view], sign * 45, scale=f, light=STUDIO_LIGHT,
                           anchor=(centre, at + np.array([0, 0.4 * right.head_height])),
                           window=(0.05, 0.05), features=False)  # fmt: skip
    assert low.shift[1] - right.shift[1] >= 0.34 * right.head_height
    with pytest.raises(InputError, match="window"):
        ev.evaluate_view(truth, photos[view], sign * 45, scale=f, anchor=(centre, at),
                         window=(-1.0, 0.1))  # fmt: skip
    # the moved camera redraws the render where the comparison put it
    img = render(truth, camera=right.camera, light=STUDIO_LIGHT)
    assert (np.abs(img.astype(int) - right.image).max(axis=2) > 40)[right.render_mask].mean() < 0.01


def test_the_eyes_decide_the_placement(
    truth: types.SimpleNamespace, photos: dict[str, np.ndarray], subject: facers.SyntheticSubject,
) -> None:  # fmt: skip
    """A lower face that lies elsewhere than the render's (the photo's mouth and jaw moved down
    by 2 % of the head height, as a fitted jaw that protrudes or sags differs) leaves the
    placement on the eyes: the feature stage compares only the pixels near the eyes."""
    view = "three_quarter_left"
    f = subject.cameras["left"].focal
    right = ev.evaluate_view(truth, photos[view], 45, scale=f, light=STUDIO_LIGHT)
    cut = round(right.rows["eye"] + 0.35 * (right.rows["chin"] - right.rows["eye"]))
    drop = round(0.02 * right.head_height)
    sagged = photos[view].copy()
    sagged[cut + drop :] = photos[view][cut : len(sagged) - drop]
    got = ev.evaluate_view(truth, sagged, 45, scale=f, light=STUDIO_LIGHT)
    assert abs(got.shift[0] - right.shift[0]) <= 1 and abs(got.shift[1] - right.shift[1]) <= 1
    # the region: both eyes' neighbourhoods inside the render, nothing near the mouth
    nr = ev.render_novel(truth, 45, scale=f, light=STUDIO_LIGHT)
    region = ev.view._eye_region(truth, nr.camera, nr.mask, nr.head_height)
    rows = np.nonzero(region.any(axis=1))[0]
    assert region.any() and not (region & ~nr.mask).any()
    assert rows.max() < nr.rows["eye"] + ev.EYE_PATCH * nr.head_height + 1
    assert rows.min() > nr.rows["eye"] - ev.EYE_PATCH * nr.head_height - 1


@pytest.mark.parametrize("view", list(ev.THREE_QUARTER_VIEWS))
def test_the_fitted_face(fitted: Face, photos: dict[str, np.ndarray], view: str) -> None:
    cmp = ev.evaluate_three_quarter(fitted, photos[view], view)
    assert fitted.report["texture"]["shading"]["mode"] == "delit"
    assert cmp.iou > 0.97 and cmp.outline < 0.01 and cmp.ncc > 0.8
    assert cmp.rows["top"] < cmp.rows["eye"] < cmp.rows["chin"]
    assert cmp.image.shape == photos[view].shape and cmp.render_mask.shape == (SIZE, SIZE)
    sign, side = ev.THREE_QUARTER_VIEWS[view]
    wrong = ev.evaluate_view(fitted, photos[view], -sign * 45, scale=ev.photo_scale(fitted),
                             light=facers.texture.photo_light(fitted, side))  # fmt: skip
    assert wrong.iou < cmp.iou - 0.15 and wrong.ncc < cmp.ncc - 0.5
    # the mirrored render's face side placed on the photo's back of the head, whose outline it
    # follows (the far-side outline hardly tells), on features that agree nowhere: no place
    # leads the others
    assert wrong.outline > cmp.outline
    assert wrong.placement_margin < 0.2 * cmp.placement_margin
    js = cmp.to_json()
    assert set(js) >= {"iou", "iou_from_crown", "outline", "ncc", "shift", "rows", "losses"}
    assert sum(cmp.losses.values()) == pytest.approx(1 - cmp.iou)


def test_photo_scale_is_the_profiles(fitted: Face, subject: facers.SyntheticSubject) -> None:
    p = fitted.projection
    assert ev.photo_scale(fitted, ("left",)) == pytest.approx(p.scale / p.transforms["left"].scale)
    # the fit's units are the generic head's: its scale is the photos' up to the fit's size error
    assert ev.photo_scale(fitted) == pytest.approx(subject.cameras["left"].focal, rel=0.05)
    with pytest.raises(InputError, match="views"):
        ev.photo_scale(fitted, ("three_quarter",))
    with pytest.raises(InputError, match="fitted"):
        ev.photo_scale(object())


def test_bad_input(
    fitted: Face, photos: dict[str, np.ndarray], truth: types.SimpleNamespace
) -> None:
    photo = photos["three_quarter_left"]
    with pytest.raises(InputError, match="view"):
        ev.evaluate_three_quarter(fitted, photo, "left")
    with pytest.raises(InputError, match="far side"):
        ev.evaluate_view(fitted, photo, 0.0, scale=100.0)
    with pytest.raises(InputError, match="landmarks"):
        ev.evaluate_view(types.SimpleNamespace(vertices=truth.vertices, triangles=truth.triangles),
                         photo, 45.0, scale=100.0)  # fmt: skip
    with pytest.raises(ShapeError, match="photo_mask"):
        ev.evaluate_view(truth, photo, 45.0, scale=100.0, photo_mask=np.ones((5, 5), bool))
    with pytest.raises(InputError, match="scale"):
        ev.evaluate_view(truth, photo, 45.0, scale=-1.0)
    untextured = copy.copy(fitted)
    untextured.texture = None
    with pytest.raises(InputError, match="not textured"):
        ev.evaluate_three_quarter(untextured, photo, "three_quarter_left")
