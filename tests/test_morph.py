"""Texture metamorphosis (eq. 9): reference parity, end points, seams, bad input, threads."""

from __future__ import annotations

import importlib
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import facers
import numpy as np
import pytest
from facers.render import UNLIT, view_rotation
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray
from raster_reference import barycentric, bilinear, grid_triangles, texture

# ---------------------------------------------------------------------------------------------
# A slow, readable reference of eq. 9.


def morph_reference(
    ta: NDArray[Any], uva: NDArray[Any], tb: NDArray[Any], uvb: NDArray[Any], tris: Any, t: float
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Eq. 9 pixel by pixel. Returns the unrounded image and a status per pixel: 1 inside a
    triangle, 0 outside every triangle, -1 too close to a triangle edge to call (skipped)."""
    ha, wa = ta.shape[:2]
    hb, wb = tb.shape[:2]
    w = int(np.floor((1 - t) * wa + t * wb + 0.5))
    h = int(np.floor((1 - t) * ha + t * hb + 0.5))
    uvm = (1 - t) * uva.astype(np.float64) + t * uvb.astype(np.float64)
    mid = uvm * [w, h] - 0.5
    pa = uva.astype(np.float64) * [wa, ha] - 0.5
    pb = uvb.astype(np.float64) * [wb, hb] - 0.5
    out = np.zeros((h, w, ta.shape[2]))
    status = np.zeros((h, w), np.int8)
    for y in range(h):
        for x in range(w):
            found = None
            near_edge = False
            for tri in tris:
                (ex, ey), (fx, fy) = mid[tri[1:]] - mid[tri[0]]
                if abs(ex * fy - ey * fx) < 1e-9:
                    continue
                bary = barycentric([x, y], mid[tri])
                if bary.min() > 1e-4:
                    found = (tri, bary)
                    break
                if bary.min() > -1e-4:
                    near_edge = True
            if found is not None:
                tri, bary = found
                sa, sb = bary @ pa[tri], bary @ pb[tri]
                out[y, x] = (1 - t) * bilinear(ta, *sa) + t * bilinear(tb, *sb)
                status[y, x] = 1
            elif near_edge:
                status[y, x] = -1
            else:
                u, v = (x + 0.5) / w, (y + 0.5) / h
                out[y, x] = (1 - t) * bilinear(ta, u * wa - 0.5, v * ha - 0.5) + t * bilinear(
                    tb, u * wb - 0.5, v * hb - 0.5
                )
    return out, status


# ---------------------------------------------------------------------------------------------
# Fixtures, generated in code.


def uv_grid(n: int, rng: np.random.Generator | None, amount: float = 0.2) -> NDArray[np.float64]:
    """An n × n grid over the unit square; interior vertices jittered by < amount of a cell
    (0.2 cannot fold a cell)."""
    g = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(g, g)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    if rng is not None:
        inner = (uv > 0) & (uv < 1)
        uv = uv + np.where(inner, rng.uniform(-amount, amount, uv.shape) / n, 0.0)
    return uv


def check_parity(got: NDArray[np.uint8], ref: NDArray[np.float64], status: NDArray[Any]) -> None:
    ok = status >= 0
    diff = np.abs(got.astype(np.float64) - ref)[ok]
    # Within rounding of bilinear sampling (float32 positions vs float64 reference).
    assert diff.max() <= 1.0, diff.max()
    assert ok.mean() > 0.8


# ---------------------------------------------------------------------------------------------
# Parity and end points.


@pytest.mark.parametrize("t", [0.0, 0.5, 1.0, 0.3])
def test_matches_the_reference(t: float) -> None:
    rng = np.random.default_rng(1)
    n = 4
    uva, uvb = uv_grid(n, rng), uv_grid(n, rng)
    tris = grid_triangles(n)
    ta, tb = texture(24, 30, 3, 0), texture(18, 26, 3, 5)
    got = facers.morph_texture(ta, uva, tb, uvb, tris, t)
    ref, status = morph_reference(ta, uva, tb, uvb, tris, t)
    assert got.shape == ref.shape
    check_parity(got, ref, status)


def test_partial_coverage_matches_the_reference_and_cross_dissolves_outside() -> None:
    rng = np.random.default_rng(2)
    # A chart covering only the middle of the texture.
    uva = 0.2 + 0.6 * uv_grid(3, rng)
    uvb = 0.1 + 0.5 * uv_grid(3, rng)
    tris = grid_triangles(3)
    ta, tb = texture(20, 20, 4, 1), texture(28, 22, 4, 2)
    got, mask = facers.morph_texture(ta, uva, tb, uvb, tris, 0.5, return_mask=True)
    ref, status = morph_reference(ta, uva, tb, uvb, tris, 0.5)
    check_parity(got, ref, status)
    assert mask.dtype == np.bool_ and mask.shape == got.shape[:2]
    assert (mask[status == 1]).all() and not mask[status == 0].any()


def test_end_points_reproduce_the_inputs() -> None:
    rng = np.random.default_rng(3)
    uva, uvb = uv_grid(5, rng), uv_grid(5, rng)
    tris = grid_triangles(5)
    ta, tb = texture(33, 40, 3, 3), texture(21, 17, 3, 4)
    np.testing.assert_array_equal(facers.morph_texture(ta, uva, tb, uvb, tris, 0.0), ta)
    np.testing.assert_array_equal(facers.morph_texture(ta, uva, tb, uvb, tris, 1), tb)
    # Also with charts that do not cover everything (the fill reproduces the rest).
    np.testing.assert_array_equal(facers.morph_texture(ta, 0.3 + 0.4 * uva, tb, uvb, tris, 0.0), ta)


def test_size_interpolates_and_rounds() -> None:
    uv = uv_grid(1, None)
    tris = grid_triangles(1)
    ta, tb = texture(10, 100, 1, 0), texture(20, 201, 1, 1)
    assert facers.morph_texture(ta, uv, tb, uv, tris, 0.5).shape == (15, 151, 1)
    assert facers.morph_texture(ta[:, :, 0], uv, tb[:, :, 0], uv, tris, 0.25).shape == (
        13,
        125,
    )  # 12.5 rounds up


def test_identical_faces_give_the_texture_at_every_t() -> None:
    rng = np.random.default_rng(4)
    uv = uv_grid(6, rng)
    tris = grid_triangles(6)
    ta = texture(32, 32, 3, 7)
    for t in (0.2, 0.5, 0.9):
        np.testing.assert_array_equal(facers.morph_texture(ta, uv, ta, uv, tris, t), ta)


# ---------------------------------------------------------------------------------------------
# Seams: constant colours over random meshes show any hole or double write.


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 9),
    seed=st.integers(0, 2**32 - 1),
    t=st.floats(0.0, 1.0),
    size_a=st.tuples(st.integers(5, 60), st.integers(5, 60)),
    size_b=st.tuples(st.integers(5, 60), st.integers(5, 60)),
)
def test_constant_colours_leave_no_seams(
    n: int, seed: int, t: float, size_a: tuple[int, int], size_b: tuple[int, int]
) -> None:
    rng = np.random.default_rng(seed)
    uva, uvb = uv_grid(n, rng), uv_grid(n, rng)
    ta = np.full((*size_a, 3), 30, np.uint8)
    tb = np.full((*size_b, 3), 230, np.uint8)
    got, mask = facers.morph_texture(ta, uva, tb, uvb, grid_triangles(n), t, return_mask=True)
    assert mask.all()
    want = np.floor((1 - np.float32(t)) * np.float32(30) + np.float32(t) * np.float32(230) + 0.5)
    assert np.abs(got.astype(np.float64) - want).max() <= 1
    assert (got == got.flat[0]).all()


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), t=st.floats(0.0, 1.0))
def test_random_meshes_match_the_reference(seed: int, t: float) -> None:
    rng = np.random.default_rng(seed)
    uva, uvb = uv_grid(3, rng), uv_grid(3, rng)
    tris = grid_triangles(3)
    ta, tb = texture(12, 14, 2, seed % 7), texture(10, 16, 2, seed % 5)
    got = facers.morph_texture(ta, uva, tb, uvb, tris, t)
    ref, status = morph_reference(ta, uva, tb, uvb, tris, t)
    check_parity(got, ref, status)


# ---------------------------------------------------------------------------------------------
# Input handling.


def _args() -> dict[str, Any]:
    uv = uv_grid(2, None)
    return {
        "tex_a": texture(8, 8, 3, 0),
        "uv_a": uv,
        "tex_b": texture(6, 9, 3, 1),
        "uv_b": uv,
        "triangles": grid_triangles(2),
        "t": 0.5,
    }


@pytest.mark.parametrize(
    ("name", "value", "error"),
    [
        ("tex_a", np.zeros((8, 8, 3), np.float32), facers.DTypeError),
        ("tex_a", np.zeros((8, 8, 3), np.uint16), facers.DTypeError),
        ("tex_b", np.zeros((0, 8, 3), np.uint8), facers.InputError),
        ("tex_a", np.zeros((8, 8, 3, 1), np.uint8), facers.ShapeError),
        ("tex_b", np.zeros((8, 8, 5), np.uint8), facers.ShapeError),
        ("tex_b", np.zeros((8, 8, 4), np.uint8), facers.ShapeError),  # mismatched channels
        ("uv_a", np.zeros((9, 3)), facers.ShapeError),
        ("uv_b", np.zeros((8, 2)), facers.ShapeError),  # fewer vertices than uv_a
        ("uv_a", np.full((9, 2), 1.5), facers.InputError),
        ("uv_b", np.full((9, 2), -0.1), facers.InputError),
        ("uv_a", np.full((9, 2), np.nan), facers.NonFiniteError),
        ("uv_b", np.full((9, 2), "a"), facers.DTypeError),
        ("triangles", np.array([[0, 1, 9]]), facers.IndexRangeError),
        ("triangles", np.array([[0, -1, 2]]), facers.IndexRangeError),
        ("triangles", np.array([[0.0, 1.0, 2.0]]), facers.DTypeError),
        ("triangles", np.zeros((2, 4), np.int64), facers.ShapeError),
        ("triangles", np.zeros((0, 3), np.int64), facers.InputError),
        ("t", 1.5, facers.InputError),
        ("t", -0.01, facers.InputError),
        ("t", float("nan"), facers.InputError),
        ("t", "half", facers.InputError),
    ],
)
def test_bad_input_raises_naming_the_argument(name: str, value: Any, error: type) -> None:
    args = _args()
    args[name] = value
    with pytest.raises(error, match=name):
        facers.morph_texture(**args)


def test_every_error_is_a_facers_error() -> None:
    args = _args()
    args["t"] = 2.0
    with pytest.raises(facers.FacersError):
        facers.morph_texture(**args)


def test_non_contiguous_and_read_only_inputs_work() -> None:
    args = _args()
    want = facers.morph_texture(**args)
    big = np.zeros((16, 16, 3), np.uint8)
    big[::2, ::2] = args["tex_a"]
    strided = big[::2, ::2]
    assert not strided.flags.c_contiguous
    ro = args["tex_b"].copy()
    ro.flags.writeable = False
    uv = np.asfortranarray(args["uv_a"].astype(np.float32))
    uv.flags.writeable = False
    tris = args["triangles"].astype(np.int32)[::-1][::-1]
    got = facers.morph_texture(strided, uv, ro, args["uv_b"].tolist(), tris, 0.5)
    np.testing.assert_array_equal(got, want)


def test_concurrent_calls_from_threads_are_correct() -> None:
    rng = np.random.default_rng(9)
    n = 8
    tris = grid_triangles(n)
    cases = [
        (texture(90, 110, 3, k), uv_grid(n, rng), texture(70, 95, 3, k + 1), uv_grid(n, rng))
        for k in range(6)
    ]
    ts = [0.1, 0.35, 0.5, 0.65, 0.8, 0.95]
    serial = [
        facers.morph_texture(a, ua, b, ub, tris, t)
        for (a, ua, b, ub), t in zip(cases, ts, strict=True)
    ]
    with ThreadPoolExecutor(max_workers=6) as pool:
        for _ in range(3):
            results = list(
                pool.map(
                    lambda c_t: facers.morph_texture(
                        c_t[0][0], c_t[0][1], c_t[0][2], c_t[0][3], tris, c_t[1]
                    ),
                    zip(cases, ts, strict=True),
                )
            )
            for got, want in zip(results, serial, strict=True):
                np.testing.assert_array_equal(got, want)


# ---------------------------------------------------------------------------------------------
# Morphing two faces (facers.morph, morph_sequence, write_morph, `facers morph`).

FACE_SIZE = 256  # photos; textures are then 256 rows by ~360 columns


@pytest.fixture(scope="module")
def faces() -> tuple[facers.Face, facers.Face]:
    from facers.fit import customize
    from facers.fit.truth import subject_keypoints
    from facers.texture import apply_texture

    out = []
    for seed in (1, 2):
        sub = facers.synthetic_subject(seed, size=FACE_SIZE)
        face = customize(
            sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
        )
        # the paper's mosaic: each face its own per-corner layout (the seam copies), the case
        # eq. 9's shared corner table is for (atlas faces share one layout: test_texture_atlas);
        # the photos' shading kept (de-lit, seed 2's texture has a texel edge where the
        # two-texture render and the single one sample 8 grey levels apart at one pixel)
        out.append(apply_texture(face, method="mosaic", delight=False))
    return out[0], out[1]


def test_morph_interpolates_shape_and_rig(faces: tuple[facers.Face, facers.Face]) -> None:
    a, b = faces
    t = 0.3
    m = facers.morph(a, b, t)
    assert isinstance(m, facers.Face)
    want = (1 - np.float32(t)) * a.vertices + np.float32(t) * b.vertices
    np.testing.assert_allclose(m.vertices, want, rtol=0, atol=1e-6)
    np.testing.assert_array_equal(m.triangles, a.triangles)
    np.testing.assert_allclose(m.jaw.pivot, 0.7 * a.jaw.pivot + 0.3 * b.jaw.pivot, atol=1e-12)
    for mm, ma, mb in zip(m.muscle_specs, a.muscle_specs, b.muscle_specs, strict=True):
        np.testing.assert_allclose(mm.skin, 0.7 * np.array(ma.skin) + 0.3 * np.array(mb.skin))
        np.testing.assert_allclose(mm.bone, 0.7 * np.array(ma.bone) + 0.3 * np.array(mb.bone))
        assert mm.skin_vertex == ma.skin_vertex
    assert m.landmarks == a.landmarks
    # The nearer face's photos; the end points are the faces themselves.
    assert m.report["morph"]["photos_from"] == "face_a"
    np.testing.assert_array_equal(facers.morph(a, b, 0.0).vertices, a.vertices)
    np.testing.assert_array_equal(facers.morph(a, b, 1.0).vertices, b.vertices)
    assert facers.morph(a, b, 0.8).report["morph"]["photos_from"] == "face_b"


def test_morph_texture_end_points_reproduce_the_faces(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    for t, face in ((0.0, a), (1.0, b)):
        m = facers.morph(a, b, t)
        assert m.texture is not None and face.texture is not None and m.uv is not None
        assert m.texture.shape == face.texture.shape
        np.testing.assert_array_equal(m.uv, face.uv)
        # Each covered pixel samples its own face at itself through the barycentric map in
        # float32: the sample point lands within float32 error of the texel centre (more in
        # sliver triangles), so the value is the texel's but for a rounding that error tips: at
        # most 1 level, on a handful of values (measured: none at t = 0, 1 of 285 000 channel
        # values at t = 1).
        diff = np.abs(m.texture.astype(int) - face.texture)
        assert diff.max() <= 1
        assert (diff > 0).mean() < 1e-4


def _deepest_inside(
    a: facers.Face, b: facers.Face, corners: NDArray[Any], t: float, shape: tuple[int, ...],
    x: int, y: int,
) -> float:  # fmt: skip
    """The largest smallest-barycentric weight of pixel (x, y)'s centre over all triangles of
    the intermediate texture: > 0 inside one, ≈ 0 on an edge, < 0 outside all."""
    assert a.uv is not None and b.uv is not None
    h, w = shape[:2]
    mid = ((1 - t) * a.uv.astype(np.float64) + t * b.uv.astype(np.float64)) * [w, h] - 0.5
    tri = mid[corners]
    e0, e1 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    den = e0[:, 0] * e1[:, 1] - e1[:, 0] * e0[:, 1]
    live = np.abs(den) > 1e-9
    d = np.array([x, y], np.float64) - tri[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        v = (d[:, 0] * e1[:, 1] - e1[:, 0] * d[:, 1]) / den
        ww = (e0[:, 0] * d[:, 1] - d[:, 0] * e0[:, 1]) / den
        low = np.where(live, np.minimum(np.minimum(1 - v - ww, v), ww), -np.inf)
    return float(low.max())


def _face_reference(
    a: facers.Face, b: facers.Face, corners: NDArray[Any], t: float, n_pixels: int, seed: int
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.int8], tuple[int, int]]:
    """Eq. 9 at ``n_pixels`` random pixels of the intermediate texture, pixel by pixel: the
    triangle holding the pixel centre (the last one, where a folded uv mesh overlaps itself, as
    the kernel), its barycentric weights, and the bilinear samples of both textures. Returns
    the pixels (n, 2) as (x, y), their unrounded colours, a status (1 inside a triangle, 0
    outside all, -1 within 1e-3 of an edge: not called) and the texture size (h, w)."""
    assert a.texture is not None and b.texture is not None
    assert a.uv is not None and b.uv is not None
    ta, tb = a.texture, b.texture
    (ha, wa), (hb, wb) = ta.shape[:2], tb.shape[:2]
    w = int(np.floor((1 - t) * wa + t * wb + 0.5))
    h = int(np.floor((1 - t) * ha + t * hb + 0.5))
    ua, ub = a.uv.astype(np.float64), b.uv.astype(np.float64)
    mid = ((1 - t) * ua + t * ub) * [w, h] - 0.5
    pa, pb = ua * [wa, ha] - 0.5, ub * [wb, hb] - 0.5
    tri = mid[corners]  # (T, 3, 2)
    e0, e1 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    den = e0[:, 0] * e1[:, 1] - e1[:, 0] * e0[:, 1]
    live = np.abs(den) > 1e-6
    rng = np.random.default_rng(seed)
    pix = np.stack([rng.integers(0, w, n_pixels), rng.integers(0, h, n_pixels)], axis=1)
    colours = np.zeros((n_pixels, ta.shape[2]))
    status = np.zeros(n_pixels, np.int8)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, (x, y) in enumerate(pix):
            d = np.array([x, y], np.float64) - tri[:, 0]
            v = (d[:, 0] * e1[:, 1] - e1[:, 0] * d[:, 1]) / den
            ww = (e0[:, 0] * d[:, 1] - d[:, 0] * e0[:, 1]) / den
            low = np.where(live, np.minimum(np.minimum(1 - v - ww, v), ww), -np.inf)
            inside = np.flatnonzero(low > 1e-3)
            close = np.flatnonzero(low > -1e-3)
            if close.size and (not inside.size or close[-1] != inside[-1]):
                status[k] = -1  # the winning triangle is not clear-cut at float precision
                continue
            if inside.size:
                i = inside[-1]
                bary = barycentric([x, y], tri[i])
                sa, sb = bary @ pa[corners[i]], bary @ pb[corners[i]]
                colours[k] = (1 - t) * bilinear(ta, *sa) + t * bilinear(tb, *sb)
                status[k] = 1
            else:  # outside the charts: cross-dissolve at the same normalized position
                u_, v_ = (x + 0.5) / w, (y + 0.5) / h
                colours[k] = (1 - t) * bilinear(ta, u_ * wa - 0.5, v_ * ha - 0.5) + t * bilinear(
                    tb, u_ * wb - 0.5, v_ * hb - 0.5
                )
    return pix, colours, status, (h, w)


def test_morph_texture_at_half_matches_the_per_pixel_reference(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    m = facers.morph(a, b, 0.5)
    assert m.texture is not None and m.uv_triangles is not None
    corners = np.asarray(m.uv_triangles)
    pix, ref, status, size = _face_reference(a, b, corners, 0.5, 300, seed=0)
    assert m.texture.shape[:2] == size
    got = m.texture[pix[:, 1], pix[:, 0]].astype(np.float64)
    ok = status >= 0
    assert ok.mean() > 0.9 and (status == 1).sum() > 150
    # The kernel samples in float32 (the AVX2 path with 14-bit weights): within 1 level.
    assert np.abs(got - ref)[ok].max() <= 1.0
    # The same texture as the kernel on the shared table.
    assert a.texture is not None and b.texture is not None
    direct = facers.morph_texture(a.texture, a.uv, b.texture, b.uv, corners, 0.5)
    np.testing.assert_array_equal(direct, m.texture)
    # Interpolated size, rounded half up (Python's round() rounds half to even).
    half_up = int(np.floor(0.5 * a.texture.shape[1] + 0.5 * b.texture.shape[1] + 0.5))
    assert m.texture.shape[1] == half_up


def test_morph_texture_leaves_no_holes_along_shared_edges(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    assert a.texture is not None and b.texture is not None
    m = facers.morph(a, b, 0.5)
    corners = np.asarray(m.uv_triangles)
    for t in (0.5, 0.27):
        _, mask = facers.morph_texture(
            a.texture, a.uv, b.texture, b.uv, corners, t, return_mask=True
        )
        # A pixel left uncovered with all eight neighbours covered is a crack between two
        # triangles unless its centre lies clearly outside every triangle: the charts do have
        # sub-pixel gaps (the lip slit's two rows of vertices, 0.002 units apart, whose pocket
        # maps elsewhere), and those must stay uncovered.
        covered = np.pad(mask, 1).astype(int)
        neighbours = sum(
            covered[1 + dy : covered.shape[0] - 1 + dy, 1 + dx : covered.shape[1] - 1 + dx]
            for dy in (-1, 0, 1)
            for dx in (-1, 0, 1)
            if dy or dx
        )
        ys, xs = np.nonzero(~mask & (neighbours == 8))
        for x, y in zip(xs, ys, strict=True):
            assert _deepest_inside(a, b, corners, t, mask.shape, x, y) < -1e-6, (x, y)
        # Every pixel the reference finds strictly inside a triangle is covered.
        pix, _, status, _ = _face_reference(a, b, corners, t, 150, seed=1)
        assert mask[pix[status == 1, 1], pix[status == 1, 0]].all()


def test_shared_corner_table_takes_copies_from_either_face(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    assert a.uv_triangles is not None and b.uv_triangles is not None
    shared = np.asarray(facers.morph(a, b, 0.5).uv_triangles)
    tris = np.asarray(a.triangles)
    a_copy = (a.uv_triangles != tris).any(axis=1)
    b_copy = (b.uv_triangles != tris).any(axis=1)
    assert (a_copy != b_copy).any()  # the faces straddle the seam differently
    np.testing.assert_array_equal(shared[a_copy], a.uv_triangles[a_copy])
    np.testing.assert_array_equal(shared[~a_copy], b.uv_triangles[~a_copy])


def test_a_morph_poses_saves_and_loads(
    faces: tuple[facers.Face, facers.Face], tmp_path: Any
) -> None:
    a, b = faces
    m = facers.morph(a, b, 0.5)
    happy = m.pose("happy")
    moved = np.linalg.norm(happy - m.vertices, axis=1)
    assert happy.shape == m.vertices.shape and moved.max() > 0.03
    # Close to the lerp of the two posed faces (what morph_sequence renders): the muscle fields
    # are recomputed on the intermediate mesh, a few percent of the largest displacement apart
    # (measured on these two fits: 6.6 % for happy; the more the faces differ, the more).
    lerp = 0.5 * a.pose("happy") + 0.5 * b.pose("happy")
    assert np.linalg.norm(happy - lerp, axis=1).max() < 0.1 * moved.max()
    path = m.save(tmp_path / "half.face")
    back = facers.load(path)
    np.testing.assert_array_equal(back.vertices, m.vertices)
    np.testing.assert_array_equal(back.pose("surprise"), m.pose("surprise"))
    if back.texture is not None:  # the face file stores the texture (format version 2)
        np.testing.assert_array_equal(back.texture, m.texture)
        np.testing.assert_array_equal(back.uv_triangles, m.uv_triangles)


def test_untextured_faces_morph_the_shape_only(faces: tuple[facers.Face, facers.Face]) -> None:
    a, b = faces
    a0, b0 = facers.morph(a, b, 0.0), facers.morph(a, b, 1.0)
    for f in (a0, b0):
        f.texture = f.uv = f.uv_triangles = None
    m = facers.morph(a0, b0, 0.5)
    assert m.texture is None and m.uv is None
    frames = list(facers.morph_sequence(a0, b0, 2, size=32))
    assert frames[0].shape == (32, 32, 3)
    with pytest.raises(facers.InputError, match="face_b: has no texture"):
        facers.morph(a, b0, 0.5)
    with pytest.raises(facers.InputError, match="kind"):
        facers.morph_sequence(a0, b0, 3, kind="texture")


def _other_topology(face: facers.Face, *, extra_vertex: bool) -> facers.Face:
    v = np.asarray(face.vertices)
    t = np.asarray(face.triangles)
    if extra_vertex:
        v = np.vstack([v, v[:1]])
        w = np.append(face.jaw.weights, 0.0)
    else:
        t = t.copy()
        t[[0, 1]] = t[[1, 0]]
        w = face.jaw.weights
    head = facers.Head(
        v, t, face.feature_lines, face.feature_line_views, face.feature_line_closed,
        face.landmarks, face.muscle_specs, face.jaw._replace(weights=w),
    )  # fmt: skip
    return facers.Face(head, face.photos, face.projection, {})


@pytest.mark.parametrize("extra_vertex", [True, False])
def test_different_topology_is_refused(
    faces: tuple[facers.Face, facers.Face], extra_vertex: bool
) -> None:
    a, _ = faces
    other = _other_topology(a, extra_vertex=extra_vertex)
    with pytest.raises(facers.InputError, match="different topology"):
        facers.morph(a, other, 0.5)
    with pytest.raises(facers.InputError, match="different topology"):
        facers.morph_sequence(other, a, 10)


@pytest.mark.parametrize("t", [-0.1, 1.0001, float("nan"), float("inf"), "half", None])
def test_t_outside_the_unit_interval_is_refused(
    faces: tuple[facers.Face, facers.Face], t: Any
) -> None:
    with pytest.raises(facers.InputError, match=r"^t: "):
        facers.morph(*faces, t)


@pytest.mark.parametrize("frames", [1, 0, -3, 2.5, "10", True, None])
def test_bad_frame_counts_are_refused_at_the_call(
    faces: tuple[facers.Face, facers.Face], frames: Any
) -> None:
    with pytest.raises(facers.InputError, match=r"^frames: "):
        facers.morph_sequence(*faces, frames)  # raises before the first frame is asked for


def test_bad_sequence_options_are_refused(faces: tuple[facers.Face, facers.Face]) -> None:
    a, b = faces
    with pytest.raises(facers.InputError, match="kind"):
        facers.morph_sequence(a, b, 3, kind="video")  # type: ignore[call-overload]
    with pytest.raises(facers.InputError, match="preset"):
        facers.morph_sequence(a, b, 3, preset="smug")
    with pytest.raises(facers.InputError, match="view"):
        facers.morph_sequence(a, b, 3, view="under")
    with pytest.raises(facers.InputError, match="preset"):
        facers.morph_sequence(a, b, 3, kind="face", preset="happy")
    with pytest.raises(facers.InputError, match="face_b"):
        facers.morph(a, a.vertices, 0.5)  # type: ignore[arg-type]


def test_sequence_kinds(faces: tuple[facers.Face, facers.Face]) -> None:
    a, b = faces
    assert a.texture is not None and b.texture is not None
    textures = list(facers.morph_sequence(a, b, 3, kind="texture"))
    np.testing.assert_array_equal(textures[1], facers.morph(a, b, 0.5).texture)
    meshes = list(facers.morph_sequence(a, b, 5, kind="mesh", preset="sad"))
    assert len(meshes) == 5 and meshes[0].dtype == np.float32
    np.testing.assert_allclose(meshes[0], a.pose("sad"), atol=1e-6)
    np.testing.assert_allclose(meshes[-1], b.pose("sad"), atol=1e-6)
    np.testing.assert_allclose(meshes[2], 0.5 * a.pose("sad") + 0.5 * b.pose("sad"), atol=1e-6)
    got = list(facers.morph_sequence(a, b, 3, kind="face"))
    assert [f.report["morph"]["t"] for f in got] == [0.0, 0.5, 1.0]


def test_image_sequence_uses_one_camera_and_renders_the_morph(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    seq = facers.morph_sequence(a, b, 4, size=96, view="three_quarter", preset="happy",
                                method="texture")  # fmt: skip
    assert not isinstance(seq, list)
    frames = list(seq)
    assert len(frames) == 4 and all(f.shape == (96, 96, 3) for f in frames)
    # The camera frames both faces, neutral and posed, once for the whole sequence.
    pa, pb = a.pose("happy"), b.pose("happy")
    both = np.concatenate([a.vertices, b.vertices, pa, pb])
    cam = facers.Camera.for_view("three_quarter", both, size=96, margin=0.05)
    for i, frame in ((0, frames[0]), (3, frames[3])):
        face = (a, b)[i // 3]
        want = facers.render(
            (pa, pb)[i // 3], face.triangles, texture=face.texture, uv=face.uv,
            uv_triangles=facers.morph(a, b, i / 3).uv_triangles, camera=cam,
            fade=facers.neck_fade(face),
        )  # fmt: skip
        assert np.abs(frame.astype(int) - want).max() <= 1
    # Prefetching the next texture in a thread changes nothing.
    same = list(facers.morph_sequence(a, b, 4, size=96, view="three_quarter", preset="happy",
                                      method="texture", prefetch=False))  # fmt: skip
    for x, y in zip(frames, same, strict=True):
        np.testing.assert_array_equal(x, y)


def test_direct_method_evaluates_eq9_at_the_render_samples(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    a, b = faces
    kw: dict[str, Any] = {"size": 128, "view": "three_quarter", "preset": "happy"}
    tex = list(facers.morph_sequence(a, b, 3, method="texture", **kw))
    direct = list(facers.morph_sequence(a, b, 3, method="direct", **kw))
    # The default for images is the direct method.
    for x, y in zip(direct, facers.morph_sequence(a, b, 3, **kw), strict=True):
        np.testing.assert_array_equal(x, y)
    # The end points are single renders of one face: the same image as through its texture.
    for i in (0, 2):
        assert np.abs(tex[i].astype(int) - direct[i]).max() <= 1
    # In between they differ by the intermediate texture's resampling, and where the uv mesh
    # folds (eyeballs under the lids, the inner lips) the texture keeps one triangle's colours:
    # measured mean 0.4 levels, 99th percentile 4 at 256².
    diff = np.abs(tex[1].astype(int) - direct[1])
    assert diff.mean() < 1.5 and np.percentile(diff, 95) <= 6
    with pytest.raises(facers.InputError, match="method"):
        facers.morph_sequence(a, b, 3, method="fast")


def test_direct_frames_are_the_blend_of_two_renders(
    faces: tuple[facers.Face, facers.Face],
) -> None:
    # One two-texture render per frame equals the two renders blended, within rounding: one
    # level where the neck's fade leaves the image alone, 1.5 where each render rounds a second
    # time after it.
    a, b = faces
    both = np.concatenate([a.vertices, b.vertices])
    cam = facers.Camera.for_view("front", both, size=96, margin=0.05)
    corners = facers.morph(a, b, 0.0).uv_triangles
    frames = list(facers.morph_sequence(a, b, 4, camera=cam, method="direct"))
    for i, frame in enumerate(frames):
        t = i / 3
        v = (1 - t) * a.vertices + t * b.vertices
        # the neck fades as the morph's (both faces' heights interpolated)
        (ta, ba), (tb, bb) = facers.neck_fade(a), facers.neck_fade(b)
        fade = ((1 - t) * ta + t * tb, (1 - t) * ba + t * bb)
        ra, rb = (
            facers.render(v, a.triangles, texture=f.texture, uv=f.uv, uv_triangles=corners,
                          camera=cam, fade=fade).astype(float)
            for f in (a, b)
        )  # fmt: skip
        plain = [
            facers.render(v, a.triangles, texture=f.texture, uv=f.uv, uv_triangles=corners,
                          camera=cam, fade=False).astype(float)
            for f in (a, b)
        ]  # fmt: skip
        untouched = ((ra == plain[0]) & (rb == plain[1])).all(axis=2)
        err = np.abs(frame - ((1 - t) * ra + t * rb)).max(axis=2)
        assert err[untouched].max() <= 1.0, t
        assert (~untouched).any() and err.max() <= 1.5, t


def test_two_texture_render_is_the_render_of_the_eq9_texture() -> None:
    # A simple case: a quad, smooth textures, uv meshes of different shapes. Rendering the eq. 9
    # texture resamples once more; rendering both textures directly does not.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], np.float32)
    tris = np.array([[0, 1, 2], [0, 2, 3]], np.uint32)
    yy, xx = np.mgrid[0:128, 0:128].astype(float)
    tex_a = np.stack([xx * 2, yy * 2, 255 - xx], -1).clip(0, 255).astype(np.uint8)
    tex_b = np.stack([255 - yy * 2, 128 + 0 * xx, xx + yy], -1).clip(0, 255).astype(np.uint8)
    uv_a = np.array([[0.1, 0.9], [0.9, 0.9], [0.9, 0.1], [0.1, 0.1]], np.float32)
    uv_b = np.array([[0.2, 0.8], [0.95, 0.95], [0.7, 0.05], [0.0, 0.3]], np.float32)
    cam = facers.Camera(view_rotation("front"), (0, 0, 3), 30.0, (31.5, 31.5), 64, 64)
    for t in (0.25, 0.5, 0.8):
        texture = facers.morph_texture(tex_a, uv_a, tex_b, uv_b, tris, t)
        uv_t = (1 - t) * uv_a + t * uv_b
        via = facers.render(v, tris, texture=texture, uv=uv_t, camera=cam, light=UNLIT)
        direct = facers.render(v, tris, texture=tex_a, uv=uv_a, texture_b=tex_b, uv_b=uv_b, t=t,
                               camera=cam, light=UNLIT)  # fmt: skip
        diff = np.abs(via.astype(int) - direct)
        assert diff.max() <= 3 and diff.mean() < 1.0, (t, diff.max(), diff.mean())


def test_abandoned_sequence_stops_its_worker(faces: tuple[facers.Face, facers.Face]) -> None:
    import threading

    seq = facers.morph_sequence(*faces, 30, size=32, method="texture")
    next(seq)
    seq.close()  # type: ignore[attr-defined]
    assert not any(t.name.startswith("facers-morph") for t in threading.enumerate())


# --- writing and the command line ---------------------------------------------------------


@pytest.fixture(scope="module")
def face_files(faces: tuple[facers.Face, facers.Face], tmp_path_factory: Any) -> tuple[Any, Any]:
    folder = tmp_path_factory.mktemp("faces")
    return faces[0].save(folder / "a.face"), faces[1].save(folder / "b.face")


def _video_frames(path: Any) -> list[NDArray[np.uint8]]:
    import cv2

    cap = cv2.VideoCapture(str(path))
    assert cap.isOpened()
    out = []
    while True:
        ok, frame = cap.read()
        if not ok:
            break
        out.append(frame)
    cap.release()
    return out


def test_cli_morph_writes_a_video(face_files: tuple[Any, Any], tmp_path: Any) -> None:
    from facers.cli import main

    out = tmp_path / "morph.mp4"
    code = main(["morph", str(face_files[0]), str(face_files[1]), "--frames", "7",
                 "--size", "64", "--view", "three_quarter", "--preset", "happy",
                 "--intensity", "0.5", "--fps", "12", "-o", str(out)])  # fmt: skip
    assert code == 0
    frames = _video_frames(out)
    assert len(frames) == 7 and frames[0].shape == (64, 64, 3)
    assert frames[3].std() > 10  # a head, not an empty frame
    assert sorted(p.name for p in tmp_path.iterdir()) == ["morph.mp4"]  # no temporary left


def test_cli_morph_writes_png_frames(face_files: tuple[Any, Any], tmp_path: Any) -> None:
    import cv2
    from facers.cli import main

    folder = tmp_path / "frames"
    assert main(["morph", str(face_files[0]), str(face_files[1]), "--frames", "3",
                 "--size", "48", "-o", f"{folder}/"]) == 0  # fmt: skip
    names = sorted(p.name for p in folder.iterdir())
    assert names == ["frame_0000.png", "frame_0001.png", "frame_0002.png"]
    assert cv2.imread(str(folder / names[1])).shape == (48, 48, 3)
    pattern = tmp_path / "m_%02d.png"
    assert main(["morph", str(face_files[0]), str(face_files[1]), "--frames", "2",
                 "--size", "32", "-o", str(pattern)]) == 0  # fmt: skip
    assert (tmp_path / "m_00.png").is_file() and (tmp_path / "m_01.png").is_file()
    via_texture = tmp_path / "d"
    assert main(["morph", str(face_files[0]), str(face_files[1]), "--frames", "2",
                 "--size", "32", "--method", "texture", "-o", str(via_texture)]) == 0  # fmt: skip
    assert len(list(via_texture.iterdir())) == 2
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_write_morph_into_an_existing_folder_and_bad_targets(
    faces: tuple[facers.Face, facers.Face], tmp_path: Any
) -> None:
    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "keep.txt").write_text("x")
    got = facers.write_morph(*faces, folder, frames=2, size=32)
    assert got == folder
    assert sorted(p.name for p in folder.iterdir()) == [
        "frame_0000.png", "frame_0001.png", "keep.txt"
    ]  # fmt: skip
    for bad in ("m.gif", "m.png", str(tmp_path / "missing" / "m.mp4")):
        with pytest.raises(facers.FacersIOError, match="path"):
            facers.write_morph(*faces, bad, frames=2, size=32)
    with pytest.raises(facers.InputError, match="fps"):
        facers.write_morph(*faces, tmp_path / "m.mp4", frames=2, fps=0)


def test_write_morph_failing_midway_leaves_nothing(
    faces: tuple[facers.Face, facers.Face], tmp_path: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    # ``facers.morph`` is the function; the module is reached through the import system.
    morph_module = importlib.import_module("facers.morph")
    calls = {"n": 0}
    real = morph_module._Pair.texture

    def flaky(self: Any, t: float) -> NDArray[np.uint8]:
        calls["n"] += 1
        if calls["n"] > 2:
            raise facers.InputError("texture: simulated failure")
        return real(self, t)

    monkeypatch.setattr(morph_module._Pair, "texture", flaky)
    for target in (tmp_path / "m.mp4", tmp_path / "frames"):
        calls["n"] = 0
        with pytest.raises(facers.InputError, match="simulated"):
            facers.write_morph(*faces, target, frames=5, size=32, method="texture")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("damage", ["corrupt", "truncated", "missing"])
def test_cli_morph_refuses_a_bad_face_file(
    face_files: tuple[Any, Any], tmp_path: Any, damage: str, capsys: pytest.CaptureFixture[str]
) -> None:
    from facers.cli import main

    bad = tmp_path / "bad.face"
    data = face_files[0].read_bytes()
    if damage == "corrupt":
        bad.write_bytes(data[:200] + bytes(4096) + data[4296:])
    elif damage == "truncated":
        bad.write_bytes(data[: len(data) // 2])
    out = tmp_path / "morph.mp4"
    assert main(["morph", str(bad), str(face_files[1]), "--size", "32", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("facers: error: ") and "bad.face" in err
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == (["bad.face"] if damage != "missing" else [])


def test_cli_morph_refuses_bad_numbers(
    face_files: tuple[Any, Any], tmp_path: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    from facers.cli import main

    out = tmp_path / "morph.mp4"
    args = ["morph", str(face_files[0]), str(face_files[1]), "-o", str(out)]
    assert main([*args, "--frames", "1"]) == 2
    assert "frames" in capsys.readouterr().err
    assert not out.exists()
