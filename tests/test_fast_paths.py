"""The fit's faster equivalents of numpy/scipy expressions give the same numbers, bit for bit
(issue 17: ``facers fit``'s CPU time, its outputs unchanged)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import facers
import numpy as np
import pytest
from facers.fit import hair
from facers.fit.keypoints import median1
from facers.fit.photos import _sq, fill_triangles, row_norm
from facers.rbf import pairwise_distances
from scipy.ndimage import median_filter

ROOT = Path(__file__).resolve().parents[1]
#: Where the facers these tests import lives (the source tree with its built extension, or an
#: installed package): the subprocess must run the same one.
PACKAGE_ROOT = str(Path(facers.__file__).resolve().parents[1])


@pytest.mark.parametrize("size", [1, 2, 3, 4, 9, 14])
def test_median1_is_scipys_median_filter(size: int) -> None:
    rng = np.random.default_rng(size)
    for n in (1, 2, 5, 40):
        x = rng.normal(size=n)
        x[rng.random(n) < 0.3] = np.inf  # the caller's NaN stand-in
        got, want = median1(x, size), median_filter(x, size=size, mode="nearest")
        assert got.dtype == want.dtype
        np.testing.assert_array_equal(got, want)
    ints = rng.integers(0, 50, size=30).astype(np.int32)
    np.testing.assert_array_equal(median1(ints, size),
                                  median_filter(ints, size=size, mode="nearest"))  # fmt: skip


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("shape", [(500, 2), (500, 3), (20, 30, 3)])
def test_row_norm_and_squared_lengths_are_numpys(dtype: type, shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(len(shape))
    x = (rng.normal(size=shape) * 300).astype(dtype)
    got = row_norm(x)
    assert got.dtype == np.linalg.norm(x, axis=-1).dtype
    np.testing.assert_array_equal(got, np.linalg.norm(x, axis=-1))
    if len(shape) == 3:
        f = x.astype(np.float32)
        np.testing.assert_array_equal(_sq(f), np.einsum("ijk,ijk->ij", f, f))


@pytest.mark.parametrize("m", [1, 2, 7, 300])
def test_pairwise_distances_are_the_broadcast_sum(m: int) -> None:
    p = np.random.default_rng(m).normal(size=(m, 3)) * 5
    broadcast = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(-1))
    np.testing.assert_array_equal(pairwise_distances(p), broadcast)


def _clearance_marching_every_ray(mask, start, direction, steps):  # type: ignore[no-untyped-def]
    """The hair march as it was: every ray sampled to its end."""
    h, w = mask.shape
    k = np.arange(steps + 1, dtype=np.float64) * hair.STEP_PX
    cols = np.rint(start[:, None, 0] + direction[:, None, 0] * k).astype(np.int64)
    rows = np.rint(start[:, None, 1] + direction[:, None, 1] * k).astype(np.int64)
    inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
    hit = np.zeros(cols.shape, bool)
    hit[inside] = mask[rows[inside], cols[inside]]
    out = ~hit
    first = np.where(out.any(axis=1), out.argmax(axis=1), steps + 1)
    d = np.where(first > steps, steps * hair.STEP_PX, (first - 0.5) * hair.STEP_PX)
    return np.where(first == 0, 0.0, d)


def test_the_hair_march_stops_rays_that_left_with_the_same_distances() -> None:
    rng = np.random.default_rng(3)
    yy, xx = np.mgrid[0:200, 0:240]
    mask = ((xx - 120) ** 2 / 90.0**2 + (yy - 100) ** 2 / 70.0**2) < 1.0
    mask[90:110, 150:230] = True  # a thin arm reaching the image's edge: rays leave the image
    start = rng.uniform([-10, -10], [250, 210], size=(400, 2))
    angle = rng.uniform(0, 2 * np.pi, 400)
    direction = np.stack([np.cos(angle), np.sin(angle)], axis=1)
    for steps in (1, 7, 8, 9, 60, 300):
        np.testing.assert_array_equal(hair._clearance(mask, start, direction, steps),
                                      _clearance_marching_every_ray(mask, start, direction,
                                                                    steps))  # fmt: skip


def _fill_poly(shape: tuple[int, int], fixed: np.ndarray, shift: int) -> np.ndarray:
    img = np.zeros(shape, np.uint8)
    return cv2.fillPoly(img, list(fixed), 1, lineType=cv2.LINE_8, shift=shift)


@pytest.mark.parametrize("seed", range(6))
def test_fill_triangles_is_fillpolys_fill_of_a_folded_grid(seed: int) -> None:
    """A grid of triangles, randomly perturbed and folded over itself (a fold makes rows where
    an edge two triangles share lies in an even-odd hole), with vertices on the same fixed
    coordinates and sliver triangles: the same pixels as one ``cv2.fillPoly`` call."""
    rng = np.random.default_rng(seed)
    n = 40
    gx, gy = np.meshgrid(np.linspace(0, 1, n), np.linspace(0, 1, n))
    x = gx + 0.3 * np.sin(3 * np.pi * gy) * gx  # folds rows over each other
    y = gy + 0.02 * rng.normal(size=gy.shape)
    xy = np.stack([x.ravel(), y.ravel()], 1) * [150, 120] + [20, 10]
    xy[rng.random(len(xy)) < 0.05] = xy[0]  # vertices that coincide
    i = np.arange(n * n).reshape(n, n)
    quads = np.stack([i[:-1, :-1], i[:-1, 1:], i[1:, 1:], i[1:, :-1]], -1).reshape(-1, 4)
    ids = np.concatenate([quads[:, [0, 1, 2]], quads[:, [0, 2, 3]]])
    ids = ids[rng.permutation(len(ids))[: int(0.9 * len(ids))]]  # holes in the mesh
    for shift in (1, 2, 4):
        fixed = np.round(xy[ids] * (1 << shift)).astype(np.int32)
        shape = (150, 230)
        np.testing.assert_array_equal(fill_triangles(shape, fixed, ids, shift),
                                      _fill_poly(shape, fixed, shift))  # fmt: skip


def test_fill_triangles_is_fillpolys_fill_of_the_generic_head() -> None:
    """The generic head projected from the three photo views and obliquely, both facing sets
    and all triangles (as the outlines and the hair stage draw them): the same pixels."""
    from facers.head import load_generic

    head = load_generic()
    v = np.asarray(head.vertices, np.float64)
    tri = np.asarray(head.triangles, np.int64)
    for yaw in (0.0, 90.0, -90.0, 30.0, -55.0):
        c, s = np.cos(np.radians(yaw)), np.sin(np.radians(yaw))
        rot = v @ np.array([[c, 0, -s], [0, 1, 0], [s, 0, c]])
        px = (rot[:, :2] - rot[:, :2].min(0)) / np.ptp(rot[:, :2], 0).max() * [600, -600]
        px += [10 - px[:, 0].min(), 10 - px[:, 1].min()]
        fixed = np.round(px[tri] * 4).astype(np.int32)
        e1, e2 = px[tri[:, 1]] - px[tri[:, 0]], px[tri[:, 2]] - px[tri[:, 0]]
        facing = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0
        for side in (facing, ~facing, np.ones(len(tri), bool)):
            shape = (625, 625)
            np.testing.assert_array_equal(fill_triangles(shape, fixed[side], tri[side], 2),
                                          _fill_poly(shape, fixed[side], 2))  # fmt: skip


def test_python_m_facers_fit_exits_with_mains_status_and_its_message() -> None:
    """``facers fit`` ends without the interpreter's teardown: the status and what it printed
    are still the command's."""
    proc = subprocess.run(
        [sys.executable, "-m", "facers", "fit", "--front", "no-such.jpg", "--left", "no.jpg",
         "--right", "no.jpg", "-o", "out.face"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
        env={"PYTHONPATH": PACKAGE_ROOT, "PATH": "/usr/bin:/bin"},
    )  # fmt: skip
    assert proc.returncode == 2
    assert "facers: error:" in proc.stderr and "no-such.jpg" in proc.stderr


FRLL50 = ROOT.parent / "shared" / "faces" / "frll50"


@pytest.mark.skipif(not (FRLL50 / "018").is_dir(), reason="frll50 subject 018 not present")
def test_each_cascade_runs_once_per_photo(monkeypatch: pytest.MonkeyPatch) -> None:
    """The orientation test, the front detector and the learned landmarks' start share one run
    of each OpenCV cascade per photo (``Photo.derived``'s ``face_box`` and ``front_eyes``): no
    cascade sees the same image twice in a fit's keypoints. (Photos flipped so that no earlier
    test's cache answers for them.)"""
    import hashlib

    import cv2
    from facers.fit import Fit
    from facers.fit import front_keypoints as fk
    from facers.fit.photos import load_photo

    runs: list[tuple[str, str]] = []
    detect = fk._detect_with

    def counted(name: str, image: np.ndarray, *args: object, **kwargs: object) -> object:
        runs.append((name, hashlib.sha256(np.ascontiguousarray(image).tobytes()).hexdigest()))
        return detect(name, image, *args, **kwargs)

    monkeypatch.setattr(fk, "_detect_with", counted)
    names = ("front.jpg", "profile_right.jpg", "profile_left.jpg")  # mirrored: left is right
    photos = [cv2.flip(load_photo(FRLL50 / "018" / n), 1) for n in names]
    Fit(*photos).result("keypoints")
    assert runs, "no cascade ran"
    assert len(set(runs)) == len(runs), sorted(runs)
    faces = [r for r in runs if "frontalface_default" in r[0]]
    assert len(faces) == 3, runs  # one per photo


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_seam_samples_of_the_whole_blur_are_the_crops_samples(seed: int) -> None:
    # atlas_seam_ratios blurs the texture once, whole, in place of a crop per join's side
    from facers.texture.measure import _blurred, _blurred_samples, _sample

    rng = np.random.default_rng(seed)
    h, w = 300 + 37 * seed, 260 + 53 * seed
    image = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    sigma = 1.5 * (1.0 + 0.7 * seed)
    whole = _blurred(image, sigma)
    for lo, hi in (((0, 0), (w, h)), ((40, 30), (120, 200)), ((w - 50, h - 60), (w + 5, h + 3))):
        px = rng.uniform(lo, hi, (400, 2))
        assert np.array_equal(_sample(whole, px), _blurred_samples(image, px, sigma))


def test_padded_by_take_is_the_fancy_index_of_the_padding() -> None:
    from facers.texture.raster import TexelRaster

    rng = np.random.default_rng(5)
    w, h = 97, 61
    covered = np.zeros((h, w), bool)
    covered[5:30, 4:40] = True
    covered[35:58, 50:90] = True
    flat = np.flatnonzero(covered.ravel())
    k = len(flat)
    raster = TexelRaster((w, h), flat, np.zeros(k, np.int32), np.zeros((k, 3), np.int32),
                         np.full((k, 3), 1 / 3, np.float32))  # fmt: skip
    for values in (rng.random((k, 3), dtype=np.float32), rng.integers(0, 256, (k, 3), np.uint8)):
        pad = raster.padding
        assert pad is not None
        want = values.reshape(k, -1)[pad].reshape(h, w, -1)
        got = raster.padded(values)
        assert got.dtype == want.dtype and np.array_equal(got, want)


def test_detail_terms_take_and_scatter_add_are_the_fancy_index_expressions() -> None:
    # compose._detail_terms' gather and compose's adding of the terms to the texels
    rng = np.random.default_rng(6)
    warped = rng.integers(0, 256, (5000, 3), np.uint8)
    flat = np.sort(rng.choice(5000, 3000, replace=False))
    on = np.flatnonzero(rng.random(3000) > 0.4)
    want = warped[flat[on]].astype(np.float32) - 128.0
    got = np.take(warped, np.take(flat, on), axis=0).astype(np.float32) - 128.0
    assert np.array_equal(got, want)
    image = rng.random((3000, 3), dtype=np.float32)
    terms = rng.normal(size=(len(on), 3)).astype(np.float32)
    expected = image.copy()
    expected[on] += terms
    g = np.take(image, on, axis=0)
    g += terms
    image[on] = g
    assert np.array_equal(image, expected)


def test_mesh_normals_are_vertex_normals_by_the_meshs_content() -> None:
    # the shading plan and the views' sampling share one computation of the normals
    from types import SimpleNamespace

    from facers.export import vertex_normals
    from facers.texture.delight import mesh_normals

    rng = np.random.default_rng(7)
    v = rng.normal(size=(40, 3))
    t = np.stack([rng.permutation(40)[:3] for _ in range(60)]).astype(np.int32)
    got = mesh_normals(SimpleNamespace(vertices=v, triangles=t))
    assert np.array_equal(got, vertex_normals(v, t)) and not got.flags.writeable
    assert mesh_normals(SimpleNamespace(vertices=v.copy(), triangles=t.copy())) is got
    moved = v.copy()
    moved[3] += 0.5
    again = mesh_normals(SimpleNamespace(vertices=moved, triangles=t))
    assert np.array_equal(again, vertex_normals(moved, t)) and not np.array_equal(again, got)


_REUSE = """
import resource, sys
import numpy as np
from facers.cli import _keep_freed_memory
if sys.argv[1] == "keep":
    assert _keep_freed_memory()
def faults(n):
    before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    a = np.ones(n, np.float32)  # written through: every page touched
    del a
    return resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before
n = 48 << 18  # 48 MB of float32, above glibc's largest mmap threshold
faults(n)
print(min(faults(n) for _ in range(3)))
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's allocator")
def test_a_fit_process_reuses_the_memory_it_frees_without_page_faults() -> None:
    """``facers fit``'s allocator settings (:func:`facers.cli._keep_freed_memory`): a freed
    photo-sized array's memory serves the next one without the kernel faulting (and zeroing)
    its pages in again, as it does by default for every array above glibc's mmap threshold."""

    def faults(mode: str) -> int:
        out = subprocess.run([sys.executable, "-c", _REUSE, mode], capture_output=True,
                             text=True, cwd=PACKAGE_ROOT, check=True)  # fmt: skip
        return int(out.stdout.split()[-1])

    default, kept = faults("default"), faults("keep")
    assert default >= 20  # 48 MB in 2 MB huge pages at the fewest
    assert kept <= default // 10, (default, kept)
