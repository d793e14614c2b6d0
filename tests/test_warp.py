"""Piecewise-affine warps and constrained Delaunay triangulation."""

from __future__ import annotations

import itertools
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
# A per-pixel reference warp.


def warp_reference(
    img: NDArray[Any], src: NDArray[Any], dst: NDArray[Any], tris: Any, size: tuple[int, int]
) -> tuple[NDArray[np.float64], NDArray[np.int8]]:
    """Unrounded warp and a status per pixel (1 inside, 0 outside, -1 on an edge: skipped)."""
    w, h = size
    out = np.zeros((h, w, img.shape[2]))
    status = np.zeros((h, w), np.int8)
    for y in range(h):
        for x in range(w):
            for tri in tris:
                bary = barycentric([x, y], dst[tri])
                if bary.min() > 1e-4:
                    out[y, x] = bilinear(img, *(bary @ src[tri].astype(np.float64)))
                    status[y, x] = 1
                    break
                if bary.min() > -1e-4:
                    status[y, x] = -1
    return out, status


def jittered_grid(n: int, w: float, h: float, rng: np.random.Generator) -> NDArray[np.float64]:
    g = np.linspace(0.0, 1.0, n + 1)
    u, v = np.meshgrid(g, g)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    inner = (uv > 0) & (uv < 1)
    uv = uv + np.where(inner, rng.uniform(-0.2, 0.2, uv.shape) / n, 0.0)
    return uv * [w, h]


def test_matches_the_reference() -> None:
    rng = np.random.default_rng(0)
    img = texture(30, 40, 3, 1)
    src = jittered_grid(4, 39, 29, rng)
    dst = jittered_grid(4, 33, 25, rng) + np.array([2, 1])
    tris = grid_triangles(4)
    got = facers.warp_piecewise_affine(img, src, dst, tris, out_size=(37, 28))
    ref, status = warp_reference(img, src, dst, tris, (37, 28))
    assert got.shape == (28, 37, 3)
    ok = status >= 0
    assert np.abs(got[ok] - ref[ok]).max() <= 1.0
    assert (got[status == 0] == 0).all()


def test_matches_skimage_inside_the_hull() -> None:
    skt = pytest.importorskip("skimage.transform")
    rng = np.random.default_rng(1)
    img = texture(48, 64, 3, 2)
    # Keep the source points a pixel inside the image: skimage reads zeros past the border,
    # facers clamps.
    src = 2 + rng.uniform(0, 1, (25, 2)) * [59, 43]
    dst = src + rng.normal(0, 1.5, src.shape)
    corners = np.array([[1, 1], [62, 1], [62, 46], [1, 46]], float)
    src, dst = np.vstack([src, corners]), np.vstack([dst, corners])
    # The inverse map: output (dst) -> input (src).
    tform = skt.PiecewiseAffineTransform.from_estimate(dst, src)
    assert tform
    want = skt.warp(img, tform, order=1, preserve_range=True, output_shape=img.shape[:2])
    tris = tform._tesselation.simplices
    got, mask = facers.warp_piecewise_affine(img, src, dst, tris, return_mask=True)
    # Compare away from the hull boundary (the two differ only in which boundary pixels count
    # as inside).
    _, status = warp_reference(img, src, dst, tris, (64, 48))
    inside = status == 1
    assert inside.sum() > 0.7 * inside.size
    assert np.abs(got[inside].astype(float) - want[inside]).max() <= 1.0
    assert mask[inside].all() and not mask[status == 0].any()
    # Our own triangulation of dst gives the same result (Delaunay is unique here), up to the
    # float rounding of the vertex order.
    own = facers.warp_piecewise_affine(img, src, dst)
    assert np.abs(own[inside].astype(int) - got[inside]).max() <= 1


def test_identity_and_integer_translation_are_exact() -> None:
    img = texture(20, 30, 1, 3)[:, :, 0]
    box = np.array([[-0.5, -0.5], [29.5, -0.5], [29.5, 19.5], [-0.5, 19.5]])
    np.testing.assert_array_equal(facers.warp_piecewise_affine(img, box, box), img)
    out = facers.warp_piecewise_affine(img, box, box + np.array([3, 2]), fill=7)
    np.testing.assert_array_equal(out[2:, 3:], img[:-2, :-3])
    assert (out[:2] == 7).all() and (out[:, :3] == 7).all()


def test_fill_per_channel_and_out_size() -> None:
    img = texture(10, 10, 3, 4)
    tri = np.array([[0, 0], [5, 0], [0, 5]], float)
    out, mask = facers.warp_piecewise_affine(
        img, tri, tri, [[0, 1, 2]], (12, 8), fill=[1, 2, 3], return_mask=True
    )
    assert out.shape == (8, 12, 3)
    assert (out[~mask] == [1, 2, 3]).all()
    assert mask[1, 1] and not mask[7, 11]


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(2, 8), seed=st.integers(0, 2**32 - 1), w=st.integers(6, 50), h=st.integers(6, 50)
)
def test_constant_image_leaves_no_seams(n: int, seed: int, w: int, h: int) -> None:
    rng = np.random.default_rng(seed)
    dst = jittered_grid(n, w, h, rng) - 0.5
    src = rng.uniform(0, 9, dst.shape)
    img = np.full((h, w, 2), 99, np.uint8)
    out, mask = facers.warp_piecewise_affine(img, src, dst, grid_triangles(n), return_mask=True)
    assert out.shape == (h, w, 2)
    assert mask.all() and (out == 99).all()
    small = np.full((10, 10, 2), 99, np.uint8)
    big, mask = facers.warp_piecewise_affine(
        small, src, dst, grid_triangles(n), (w, h), return_mask=True
    )
    assert mask.all() and (big == 99).all()


# ---------------------------------------------------------------------------------------------
# Triangulation.


def in_circle(a: Any, b: Any, c: Any, d: Any) -> float:
    """> 0 when d lies inside the circle through a, b, c (counter-clockwise)."""
    m = np.array(
        [[p[0] - d[0], p[1] - d[1], (p[0] - d[0]) ** 2 + (p[1] - d[1]) ** 2] for p in (a, b, c)]
    )
    return float(np.linalg.det(m))


def signed_area2(p: NDArray[Any], tris: NDArray[Any]) -> NDArray[np.float64]:
    a, b, c = p[tris[:, 0]], p[tris[:, 1]], p[tris[:, 2]]
    return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])


def edges(tris: NDArray[Any]) -> set[tuple[int, int]]:
    out = set()
    for t in tris.tolist():
        for i, j in ((t[0], t[1]), (t[1], t[2]), (t[2], t[0])):
            out.add((min(i, j), max(i, j)))
    return out


@settings(max_examples=50, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(3, 60))
def test_triangulation_is_delaunay_positive_and_uses_every_point(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    pts = rng.uniform(0, 100, (n, 2))
    tris = facers.triangulate(pts)
    assert tris.dtype == np.int32 and tris.shape[1] == 3
    assert set(tris.ravel().tolist()) == set(range(n))
    assert (signed_area2(pts, tris) > 0).all()
    # Euler: a triangulation of P points with H on the hull has 2P - H - 2 triangles.
    from scipy.spatial import ConvexHull

    assert len(tris) == 2 * n - len(ConvexHull(pts).vertices) - 2
    scale = 100.0**4
    for t in tris:
        a, b, c = pts[t]
        others = np.setdiff1d(np.arange(n), t)
        for d in pts[others]:
            assert in_circle(a, b, c, d) <= 1e-9 * scale


def test_triangulation_matches_scipy_for_points_in_general_position() -> None:
    from scipy.spatial import Delaunay

    pts = np.random.default_rng(5).uniform(0, 1, (40, 2))
    ours = {tuple(sorted(t)) for t in facers.triangulate(pts).tolist()}
    theirs = {tuple(sorted(t)) for t in Delaunay(pts).simplices.tolist()}
    assert ours == theirs


def test_constraints_appear_as_edges() -> None:
    rng = np.random.default_rng(6)
    pts = np.vstack([rng.uniform(0, 10, (30, 2)), [[-1, 5], [11, 5], [5, -1], [5, 11]]])
    cons = np.array([[30, 31], [32, 33]])[:1]  # a long horizontal chord
    tris = facers.triangulate(pts, cons)
    # The chord may be split at points exactly on it; none are, with random points.
    assert (30, 31) in edges(tris)
    assert (30, 31) not in edges(facers.triangulate(pts))
    assert set(tris.ravel().tolist()) == set(range(len(pts)))
    assert (signed_area2(pts, tris) > 0).all()


def test_constraint_through_a_point_is_split() -> None:
    pts = np.array([[0, 0], [2, 0], [4, 0], [2, 3], [2, -3]], float)
    tris = facers.triangulate(pts, [[0, 2]])
    assert {(0, 1), (1, 2)} <= edges(tris)


@pytest.mark.parametrize(
    ("points", "constraints", "error", "match"),
    [
        ([[0, 0], [1, 1]], None, facers.InputError, "points: need at least 3"),
        ([[0, 0], [1, 1], [2, 2], [5, 5]], None, facers.InputError, "points: .*one line"),
        (
            [[0, 0], [1, 0], [0, 1], [1, 0]],
            None,
            facers.InputError,
            "points 1 and 3 are duplicates",
        ),
        ([[0, 0], [1, np.nan], [0, 1]], None, facers.NonFiniteError, "points"),
        ([[0, 0, 0], [1, 0, 0], [0, 1, 0]], None, facers.ShapeError, "points"),
        ([[0, 0], [1, 0], [0, 1]], [[0, 3]], facers.IndexRangeError, "constraints"),
        ([[0, 0], [1, 0], [0, 1]], [[0, 1, 2]], facers.ShapeError, "constraints"),
        ([[0, 0], [1, 0], [0, 1]], [[1, 1]], facers.InputError, "constraints: .*itself"),
        ([[0, 0], [1, 0], [0, 1]], [[0.0, 1.0]], facers.DTypeError, "constraints"),
        (
            [[0, 0], [1, 0], [1, 1], [0, 1]],
            [[0, 2], [1, 3]],
            facers.InputError,
            r"constraint 1 \(1, 3\) crosses constraint 0 \(0, 2\)",
        ),
        ([[0, 0], [1e300, 0], [0, 1]], None, facers.InputError, "points: .*too large"),
    ],
)
def test_triangulate_bad_input(points: Any, constraints: Any, error: type, match: str) -> None:
    with pytest.raises(error, match=match):
        facers.triangulate(points, constraints)


def test_overlapping_collinear_constraints_merge() -> None:
    # Both constraints run along the x axis through points 1 and 2; they overlap on 1-2, which
    # is no conflict: the union of the two appears, split at the points on it.
    pts = np.array([[0, 0], [1, 0], [2, 0], [3, 0], [1, 1]], float)
    tris = facers.triangulate(pts, [[0, 2], [1, 3]])
    assert {(0, 1), (1, 2), (2, 3)} <= edges(tris)


# ---------------------------------------------------------------------------------------------
# Warp input handling.


def _args() -> dict[str, Any]:
    pts = np.array([[0, 0], [7, 0], [7, 7], [0, 7]], float)
    return {
        "image": texture(8, 8, 3, 0),
        "src_points": pts,
        "dst_points": pts + 0.5,
        "triangles": np.array([[0, 1, 2], [0, 2, 3]]),
    }


@pytest.mark.parametrize(
    ("name", "value", "error"),
    [
        ("image", np.zeros((8, 8, 3), np.float64), facers.DTypeError),
        ("image", np.zeros((8, 0, 3), np.uint8), facers.InputError),
        ("image", np.zeros((8,), np.uint8), facers.ShapeError),
        ("image", np.zeros((8, 8, 6), np.uint8), facers.ShapeError),
        ("src_points", np.zeros((4, 3)), facers.ShapeError),
        ("dst_points", np.zeros((5, 2)), facers.ShapeError),
        ("dst_points", np.full((4, 2), np.inf), facers.NonFiniteError),
        ("src_points", np.full((4, 2), np.nan), facers.NonFiniteError),
        ("triangles", np.array([[0, 1, 4]]), facers.IndexRangeError),
        ("triangles", np.array([[0, 1]]), facers.ShapeError),
        ("triangles", np.array([[0.5, 1, 2]]), facers.DTypeError),
        ("out_size", (0, 5), facers.InputError),
        ("out_size", (2.5, 5), facers.InputError),
        ("out_size", "big", facers.InputError),
        ("out_size", (10**6, 10**6), facers.InputError),
        ("fill", [1, 2], facers.ShapeError),
        ("fill", 300, facers.InputError),
        ("fill", "x", facers.DTypeError),
    ],
)
def test_warp_bad_input_raises_naming_the_argument(name: str, value: Any, error: type) -> None:
    args = _args()
    args[name] = value
    with pytest.raises(error, match=name):
        facers.warp_piecewise_affine(**args)


def test_warp_non_contiguous_and_read_only_inputs_work() -> None:
    args = _args()
    want = facers.warp_piecewise_affine(**args)
    img = np.ascontiguousarray(np.swapaxes(args["image"], 0, 1)).swapaxes(0, 1)
    assert not img.flags.c_contiguous
    img.flags.writeable = False
    src = args["src_points"].copy()
    src.flags.writeable = False
    got = facers.warp_piecewise_affine(
        img, src, args["dst_points"][::1], args["triangles"].T.copy().T
    )
    np.testing.assert_array_equal(got, want)


def test_warp_and_triangulate_from_threads() -> None:
    rng = np.random.default_rng(7)
    cases = []
    for k in range(6):
        img = texture(80, 100, 3, k)
        src = rng.uniform(0, 99, (40, 2)) * [1, 0.79]
        dst = src + rng.normal(0, 2, src.shape)
        cases.append((img, src, dst))
    serial = [facers.warp_piecewise_affine(*c) for c in cases]
    with ThreadPoolExecutor(max_workers=6) as pool:
        for _ in range(3):
            for got, want in zip(
                pool.map(lambda c: facers.warp_piecewise_affine(*c), cases), serial, strict=True
            ):
                np.testing.assert_array_equal(got, want)
            tri_serial = [facers.triangulate(c[2]) for c in cases]
            for got, want in zip(
                pool.map(lambda c: facers.triangulate(c[2]), cases), tri_serial, strict=True
            ):
                np.testing.assert_array_equal(got, want)


def test_cocircular_lattice_triangulates_fully() -> None:
    # A 3 x 3 lattice is full of co-circular quadruples; any choice of diagonals is Delaunay.
    pts = np.array(list(itertools.product(range(3), range(3))), float)
    tris = facers.triangulate(pts)
    assert len(tris) == 8 and (signed_area2(pts, tris) > 0).all()
