"""Texture metamorphosis (eq. 9): reference parity, end points, seams, bad input, threads."""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from typing import Any

import facers
import numpy as np
import pytest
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
