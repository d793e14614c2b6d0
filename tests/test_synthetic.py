"""Synthetic subjects: reproducible, varied, correctly oriented, and true to their ground truth."""

from __future__ import annotations

from typing import Any

import facers
import numpy as np
import pytest
from facers import synthetic as syn
from numpy.typing import NDArray
from scipy.spatial import cKDTree

SIZE = 512


@pytest.fixture(scope="module")
def subjects() -> dict[int, facers.SyntheticSubject]:
    return {s: facers.synthetic_subject(s, size=SIZE) for s in (0, 1, 2)}


def _foreground(sub: facers.SyntheticSubject, view: str) -> NDArray[np.bool_]:
    img = sub.photo(view).astype(np.int32)
    bg = img[2, 2]  # a corner: the plain background (after this view's gain)
    return np.abs(img - bg).max(axis=2) > 6  # type: ignore[no-any-return]


def _luma(img: NDArray[np.uint8], xy: Any) -> NDArray[np.float64]:
    c, r = np.round(np.asarray(xy)).astype(int).T
    px = img[r, c].astype(np.float64)
    return px @ np.array([0.299, 0.587, 0.114])  # type: ignore[no-any-return]


def _normals(v: NDArray[Any], t: NDArray[np.int64]) -> NDArray[np.float64]:
    v = np.asarray(v, dtype=np.float64)
    return np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # type: ignore[no-any-return]


def test_same_seed_same_subject() -> None:
    a = facers.synthetic_subject(5, size=128)
    b = facers.synthetic_subject(5, size=128)
    for name in ("front", "left", "right", "mesh", "texture", "uv", "uv_triangles"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert dict(a.params) == dict(b.params)
    assert a.appearance["skin_rgb"] == b.appearance["skin_rgb"]
    for view in syn.PHOTO_VIEWS:
        np.testing.assert_array_equal(a.cameras[view].principal, b.cameras[view].principal)
        assert a.cameras[view].focal == b.cameras[view].focal


def test_different_seeds_differ(subjects: dict[int, facers.SyntheticSubject]) -> None:
    a, b = subjects[0], subjects[1]
    assert dict(a.params) != dict(b.params)
    assert np.abs(a.mesh - b.mesh).max() > 0.02
    assert not np.array_equal(a.front, b.front)
    assert a.appearance["skin_rgb"] != b.appearance["skin_rgb"]


def test_outputs_shapes_and_topology(subjects: dict[int, facers.SyntheticSubject]) -> None:
    generic = facers.load_generic()
    sub = subjects[0]
    for view in syn.PHOTO_VIEWS:
        img = sub.photo(view)
        assert img.shape == (SIZE, SIZE, 3) and img.dtype == np.uint8
        assert img.flags.c_contiguous and not img.flags.writeable
        assert sub.cameras[view].size == (SIZE, SIZE)
        assert sub.cameras[view].projection == "orthographic"
    assert sub.mesh.shape == generic.vertices.shape and sub.mesh.dtype == np.float32
    np.testing.assert_array_equal(sub.triangles, generic.triangles)
    np.testing.assert_array_equal(sub.head.vertices, sub.mesh)
    assert sub.head.feature_lines.keys() == generic.feature_lines.keys()
    assert sub.uv.shape[0] >= len(sub.mesh) and sub.uv.dtype == np.float32
    assert sub.uv_triangles.shape == sub.triangles.shape
    assert (sub.uv >= 0).all() and (sub.uv <= 1).all()
    # texture coordinates are the same table for every subject (the atlas layout is fixed)
    np.testing.assert_array_equal(sub.uv, subjects[1].uv)


def test_texture_is_periodic_across_the_seam(subjects: dict[int, facers.SyntheticSubject]) -> None:
    tex = subjects[0].texture
    period = round(syn.TEX_W * 2 * np.pi / (2 * np.pi + 2 * syn.SEAM_PAD))
    band = syn.TEX_W - period
    # the same azimuths (θ and θ + 2π) have the same colour: the seam's corners see no jump
    np.testing.assert_array_equal(tex[: syn.CYL_H, period:], tex[: syn.CYL_H, :band])


def test_neutral_params_give_the_generic_head() -> None:
    sub = facers.synthetic_subject(0, size=64, params=syn.NEUTRAL)
    np.testing.assert_array_equal(sub.mesh, facers.load_generic().vertices)


def test_params_override_and_move_the_right_region() -> None:
    generic = facers.load_generic()
    tip = generic.landmarks["nose_tip"]
    base = dict(syn.NEUTRAL)
    out = syn.deform(generic.vertices, {**base, "nose_projection": 0.04})
    assert out[tip, 2] - generic.vertices[tip, 2] == pytest.approx(0.04, abs=0.004)
    ear = generic.landmarks["ear_top_L"]
    assert abs(out[ear] - generic.vertices[ear]).max() < 1e-9  # far away: untouched
    sub = facers.synthetic_subject(3, size=64, params={"jaw_width": 0.04})
    assert sub.params["jaw_width"] == 0.04
    assert sub.params["nose_length"] == facers.synthetic_subject(3, size=64).params["nose_length"]


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"params": {"nose_size": 0.1}}, "unknown parameter 'nose_size'"),
        ({"params": {"ear_size": 2.0}}, r"outside its range \[0.9, 1.1\]"),
        ({"params": {"chin_height": "high"}}, "expected a number"),
        ({"size": 8}, "size"),
    ],
)
def test_bad_arguments(kwargs: dict[str, Any], match: str) -> None:
    with pytest.raises(facers.InputError, match=match):
        facers.synthetic_subject(0, **kwargs)


@pytest.mark.parametrize("seed", [-1, 1.5, True, "3"])
def test_bad_seed(seed: Any) -> None:
    with pytest.raises(facers.InputError, match="seed"):
        facers.synthetic_subject(seed)


def test_parameter_ranges_respected_and_used() -> None:
    draws = np.array([[syn._sample_params(s)[k] for k in syn.PARAM_RANGES] for s in range(300)])
    lo = np.array([r[0] for r in syn.PARAM_RANGES.values()])
    hi = np.array([r[1] for r in syn.PARAM_RANGES.values()])
    assert (draws >= lo).all() and (draws <= hi).all()
    # the draws spread over the ranges (not stuck near the neutral head)
    assert (draws.min(axis=0) < lo + 0.1 * (hi - lo)).all()
    assert (draws.max(axis=0) > hi - 0.1 * (hi - lo)).all()
    for s in range(50):
        gains = syn._sample_appearance(s)["gains"]
        g = np.array(list(gains.values()))
        assert (g >= syn.GAIN_RANGE[0]).all() and (g <= syn.GAIN_RANGE[1]).all()


def _extreme_params(rng: np.random.Generator) -> dict[str, float]:
    return {k: float(r[int(rng.integers(0, 2))]) for k, r in syn.PARAM_RANGES.items()}


def test_no_flipped_triangles_at_the_extremes() -> None:
    generic = facers.load_generic()
    t = generic.triangles
    n0 = _normals(generic.vertices, t)
    area0 = np.linalg.norm(n0, axis=1)
    ok = area0 > 1e-12
    rng = np.random.default_rng(0)
    cases = [{k: r[0] for k, r in syn.PARAM_RANGES.items()}]
    cases += [{k: r[1] for k, r in syn.PARAM_RANGES.items()}]
    cases += [_extreme_params(rng) for _ in range(12)]
    for params in cases:
        n1 = _normals(syn.deform(generic.vertices, params), t)
        cos = (n0 * n1).sum(1)[ok] / (area0[ok] * np.linalg.norm(n1[ok], axis=1))
        assert cos.min() > 0.5, params  # no flips; no triangle turns by more than 60°


def test_local_deformation_is_a_contraction_perturbation() -> None:
    """‖∂d/∂p‖₂ < 1 for the local displacement field d, so p ↦ p + d(p) is injective on all of
    space (separate parts cannot come to intersect); the width and height maps are monotone."""
    generic = facers.load_generic()
    rng = np.random.default_rng(1)
    lo, hi = generic.vertices.min(0), generic.vertices.max(0)
    pts = np.concatenate([generic.vertices, rng.uniform(lo, hi, (20000, 3))]).astype(np.float64)
    h = 1e-5
    worst = 0.0
    for _ in range(6):
        params = {**_extreme_params(rng), "face_width": 1.0, "face_height": 0.0}
        jac = np.empty((len(pts), 3, 3))
        for k in range(3):
            e = np.zeros(3)
            e[k] = h
            jac[:, :, k] = (syn.deform(pts + e, params) - syn.deform(pts - e, params)) / (2 * h)
        jac -= np.eye(3)
        worst = max(worst, float(np.linalg.norm(jac, ord=2, axis=(1, 2)).max()))
    assert worst < 0.75


def test_symmetric(subjects: dict[int, facers.SyntheticSubject]) -> None:
    mesh = subjects[1].mesh.astype(np.float64)
    dist, _ = cKDTree(mesh).query(mesh * [-1.0, 1.0, 1.0])
    assert dist.max() < 1e-5


def test_views_orientation(subjects: dict[int, facers.SyntheticSubject]) -> None:
    for sub in subjects.values():
        tip = sub.mesh[sub.head.landmarks["nose_tip"]][None]
        for view, sign in (("left", -1), ("right", 1)):
            cols = sub.project(view)[:, 0]
            centre = (cols.min() + cols.max()) / 2
            tip_col = sub.project(view, tip)[0, 0]
            assert sign * (tip_col - centre) > 0.25 * (cols.max() - cols.min()), view
            # the photo agrees: the nose tip is the foreground's extreme column on its row
            fg = _foreground(sub, view)
            row = round(sub.project(view, tip)[0, 1])
            on = np.flatnonzero(fg[row])
            extreme = on.min() if sign < 0 else on.max()
            assert abs(extreme - tip_col) < 3
        # front: the subject's left eye (+x) on the image's right
        lm = sub.landmark_pixels("front")
        assert lm["eye_outer_L"][0] > lm["eye_outer_R"][0]


def test_same_scale_and_head_height_in_all_views(
    subjects: dict[int, facers.SyntheticSubject],
) -> None:
    for sub in subjects.values():
        focals = {sub.cameras[v].focal for v in syn.PHOTO_VIEWS}
        assert len(focals) == 1
        spans = []
        for view in syn.PHOTO_VIEWS:
            rows = np.flatnonzero(_foreground(sub, view).any(axis=1))
            spans.append((rows.min(), rows.max()))
        tops, bottoms = zip(*spans, strict=True)
        assert max(tops) - min(tops) <= 2 and max(bottoms) - min(bottoms) <= 2
        assert (bottoms[0] - tops[0]) > 0.8 * SIZE


def test_landmarks_land_on_the_face(subjects: dict[int, facers.SyntheticSubject]) -> None:
    front_names = [k for k in facers.load_generic().landmarks if not k.startswith("ear")]
    front_names = [k for k in front_names if k not in ("back_of_head",)]
    for sub in subjects.values():
        fg = _foreground(sub, "front")
        lm = sub.landmark_pixels("front")
        for name in front_names:
            # head_top is on the silhouette's edge: look a pixel inside
            c, r = np.round(lm[name]).astype(int) + ([0, 2] if name == "head_top" else 0)
            assert fg[r, c], name
        for view, side in (("left", "L"), ("right", "R")):
            fg = _foreground(sub, view)
            lm = sub.landmark_pixels(view)
            inward = 2 if view == "left" else -2  # nose tip, chin: on the silhouette's edge
            for name in (f"ear_top_{side}", f"ear_bottom_{side}", "nose_tip", "chin"):
                c, r = np.round(lm[name]).astype(int)
                c += inward if name in ("nose_tip", "chin") else 0
                assert fg[r, c], (view, name)


def test_eyes_brows_and_lips_are_painted_where_they_belong(
    subjects: dict[int, facers.SyntheticSubject],
) -> None:
    for sub in subjects.values():
        img = sub.front
        lm = sub.landmark_pixels("front")
        head = sub.head
        # pupils: the front-most vertex of each eyeball is dark
        for side in ("L", "R"):
            ring = head.feature_lines[f"eye_{side}"]
            centre = sub.mesh[ring].mean(axis=0)
            near = np.linalg.norm(sub.mesh[:, :2] - centre[:2], axis=1) < 0.02
            pupil = int(np.flatnonzero(near)[np.argmax(sub.mesh[near, 2])])
            assert _luma(img, sub.project("front", sub.mesh[[pupil]]))[0] < 70, side
            # the brow is painted on its feature line, darker than the skin above it
            line = head.feature_lines[f"brow_{side}"]
            brow = sub.project("front", sub.mesh[line[len(line) // 2]][None])[0]
            above = brow - [0, 0.06 * sub.cameras["front"].focal]
            assert _luma(img, [brow])[0] < _luma(img, [above])[0] - 10, side
        # eye corners: where the opening ends, the outer one on the dark lash line's end, the
        # inner one at the tip of the white and caruncle (far from the cheek's colour)
        gray = img.astype(np.float64) @ np.array([0.299, 0.587, 0.114])
        for side in ("L", "R"):
            c, r = np.round(lm[f"eye_outer_{side}"]).astype(int)
            below = (r + round(0.12 * sub.cameras["front"].focal), c)  # the cheek
            assert gray[r - 2 : r + 3, c - 2 : c + 3].min() < 0.8 * gray[below], side
            c, r = np.round(lm[f"eye_inner_{side}"]).astype(int)
            window = img[r - 2 : r + 3, c - 2 : c + 3].reshape(-1, 3).astype(np.float64)
            assert np.linalg.norm(window - img[below], axis=1).max() > 100, side
        # lips: redder than the cheeks
        lip_c, lip_r = np.round(lm["lower_lip_mid"]).astype(int)
        lip = img[lip_r + 3, lip_c].astype(float)
        cheek_c, cheek_r = np.round(lm["mouth_corner_L"]).astype(int)
        cheek = img[cheek_r - 20, cheek_c + round(0.12 * sub.cameras["front"].focal)].astype(float)
        assert lip[0] / lip[1] > cheek[0] / cheek[1] + 0.1


def test_exposure_differs_per_view_and_can_be_turned_off() -> None:
    a = facers.synthetic_subject(4, size=64)
    b = facers.synthetic_subject(4, size=64, exposure=False)
    corners = {v: b.photo(v)[0, 0] for v in syn.PHOTO_VIEWS}
    assert all(np.array_equal(c, syn.BACKGROUND) for c in corners.values())
    for view in syn.PHOTO_VIEWS:
        gain = np.array(a.appearance["gains"][view])
        want = np.clip(np.array(syn.BACKGROUND) * gain + 0.5, 0, 255).astype(np.uint8)
        np.testing.assert_array_equal(a.photo(view)[0, 0], want)
    g = np.array([a.appearance["gains"][v] for v in syn.PHOTO_VIEWS])
    assert np.ptp(g, axis=0).max() > 0.01


def test_ground_truth_renders_back_into_the_photo(
    subjects: dict[int, facers.SyntheticSubject],
) -> None:
    sub = subjects[2]
    img = facers.render(
        sub, camera=sub.cameras["left"], light=syn.STUDIO_LIGHT, background=syn.BACKGROUND
    )
    gain = np.array(sub.appearance["gains"]["left"], dtype=np.float32)
    again = np.clip(img * gain + 0.5, 0, 255).astype(np.uint8)
    assert np.abs(again.astype(int) - sub.left.astype(int)).max() <= 1
