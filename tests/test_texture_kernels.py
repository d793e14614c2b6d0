"""The texture stage's kernels: the renderer's depth map alone (:func:`facers.render.depth_map`),
a per-pixel gain (:func:`facers.texture.delight.apply_gain`), the heat diffusion over the mesh
graph (:func:`facers.texture.fill.diffuse`) and values interpolated at the texels
(:meth:`facers.texture.raster.TexelRaster.interpolate`), each equal, bit for bit, to what it
replaces; bad input a FacersError naming the argument."""

from __future__ import annotations

import cv2
import facers
import numpy as np
import pytest
from facers.errors import FacersError, InputError, NonFiniteError, ShapeError
from facers.render import Camera, depth_map
from facers.texture.atlas import atlas_for
from facers.texture.delight import apply_gain
from facers.texture.fill import diffuse, smoother, vertex_graph
from facers.texture.raster import reference_interpolate, texel_raster


def _spheres() -> tuple[np.ndarray, np.ndarray]:
    """Two overlapping UV spheres (occlusion, ties where they cross)."""
    n = 18
    th, ph = np.meshgrid(np.linspace(0, np.pi, n + 1), np.linspace(0, 2 * np.pi, 2 * n + 1),
                         indexing="ij")  # fmt: skip
    v = np.stack([np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)], -1).reshape(-1, 3)
    idx = np.arange((n + 1) * (2 * n + 1)).reshape(n + 1, 2 * n + 1)
    a, b, c, d = idx[:-1, :-1], idx[:-1, 1:], idx[1:, :-1], idx[1:, 1:]
    t = np.concatenate([np.stack([a, c, d], -1), np.stack([a, d, b], -1)]).reshape(-1, 3)
    v2 = np.concatenate([v, 0.5 * v + [0.4, 0.1, 0.6]])
    t2 = np.concatenate([t, t + len(v)])
    return v2.astype(np.float32), t2.astype(np.int64)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("size", [1, 9, 96, (70, 131)])
def test_depth_map_is_the_renders_depth(projection: str, size: int | tuple[int, int]) -> None:
    v, t = _spheres()
    cam = Camera.for_view("three_quarter", v, size=size, projection=projection)  # type: ignore[arg-type]
    _, want = facers.render(v, t, camera=cam, return_depth=True)
    got = depth_map(v, t, camera=cam)
    assert got.dtype == np.float32 and got.shape == want.shape
    assert got.tobytes() == want.tobytes()
    assert np.isfinite(got).any()
    assert got.size == 1 or np.isinf(got).any()  # the framing leaves a margin


def test_depth_map_of_a_head_and_out_of_view() -> None:
    head = facers.load_generic()
    cam = Camera.for_view("left", head.vertices, size=64)
    _, want = facers.render(head, camera=cam, return_depth=True)
    assert depth_map(head, camera=cam).tobytes() == want.tobytes()
    moved = np.asarray(cam.translation, np.float64) + np.array([1e4, 0.0, 0.0])
    away = Camera(cam.rotation, moved, cam.focal, cam.principal, 64, 64, "orthographic")
    assert np.isinf(depth_map(head, camera=away)).all()


def test_depth_map_bad_input() -> None:
    v, t = _spheres()
    cam = Camera.for_view("front", v, size=16)
    with pytest.raises(FacersError, match="triangles"):
        depth_map(v, np.array([[0, 1, len(v)]]), camera=cam)
    with pytest.raises(FacersError, match="vertices"):
        depth_map(np.where(np.arange(len(v))[:, None] == 3, np.nan, v), t, camera=cam)
    with pytest.raises(InputError, match="camera"):
        depth_map(v, t, camera="front")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="triangles"):
        depth_map(v, camera=cam)


def _opencv_gain(photo: np.ndarray, gain: np.ndarray) -> np.ndarray:
    scaled = cv2.multiply(photo.astype(np.float32), cv2.merge([gain] * photo.shape[2]))
    out = cv2.convertScaleAbs(scaled)
    return out.reshape(photo.shape)


@pytest.mark.parametrize("shape", [(1, 1, 3), (37, 53, 3), (40, 17, 1), (19, 23, 4)])
def test_apply_gain_is_opencvs_chain(shape: tuple[int, int, int]) -> None:
    rng = np.random.default_rng(sum(shape))
    photo = rng.integers(0, 256, shape, dtype=np.uint8)
    gain = rng.uniform(0.0, 3.0, shape[:2]).astype(np.float32)
    gain.flat[::5] = 0.5  # ties: odd values times 0.5 end in .5 (rounded to even)
    gain.flat[1::7] = 2.5
    gain.flat[2::11] = 0.0
    got = apply_gain(photo, gain)
    assert got.dtype == np.uint8 and got.shape == photo.shape
    np.testing.assert_array_equal(got, _opencv_gain(photo, gain))


def test_apply_gain_rounds_half_to_even_and_saturates() -> None:
    photo = np.array([[[1, 3, 5], [200, 7, 255]]], np.uint8)
    gain = np.array([[0.5, 2.0]], np.float32)
    np.testing.assert_array_equal(apply_gain(photo, gain), [[[0, 2, 2], [255, 14, 255]]])


def test_apply_gain_bad_input() -> None:
    photo = np.zeros((4, 5, 3), np.uint8)
    with pytest.raises(ShapeError, match="gain"):
        apply_gain(photo, np.ones((5, 4), np.float32))
    bad = np.ones((4, 5), np.float32)
    bad[2, 3] = np.inf
    with pytest.raises(NonFiniteError, match="gain"):
        apply_gain(photo, bad)
    bad[2, 3] = -1.0
    with pytest.raises(InputError, match=r"gain: .*row 2, col 3"):
        apply_gain(photo, bad)
    with pytest.raises(FacersError, match="image"):
        apply_gain(np.zeros((4, 5, 3), np.float32), np.ones((4, 5), np.float32))


def _scipy_diffuse(values: np.ndarray, step: object, iterations: int) -> np.ndarray:
    """scipy's products, column by column (what :func:`diffuse` replaced)."""
    cols = []
    for c in range(values.shape[1]):
        col = np.ascontiguousarray(values[:, c])
        for _ in range(iterations):
            col = step @ col  # type: ignore[operator]
        cols.append(col)
    return np.stack(cols, axis=1)


@pytest.mark.parametrize("channels", [1, 3, 5])
def test_diffuse_is_scipys_products_bit_for_bit(channels: int) -> None:
    _, t = _spheres()
    n = int(t.max()) + 1
    step = smoother(vertex_graph(t, n))
    rng = np.random.default_rng(channels)
    # label-like masks (0/1, the texture's) and arbitrary values with ties and signs
    values = (rng.integers(0, 3, (n, channels)) == 1).astype(np.float64)
    values[::7] = rng.normal(size=(len(values[::7]), channels))
    for iterations in (0, 1, 4, 37):
        got = diffuse(values, step, iterations)
        want = values if iterations == 0 else _scipy_diffuse(values, step, iterations)
        assert got.shape == (n, channels) and got.dtype == np.float64
        assert got.tobytes() == want.tobytes()
    # a diffusion smooths: the values' spread shrinks, a constant stays
    assert diffuse(values, step, 37).std(axis=0).max() < 0.5 * values.std(axis=0).min()
    np.testing.assert_allclose(diffuse(np.ones((n, 2)), step, 9), 1.0, rtol=0, atol=1e-12)
    one = values[:, 0].copy()
    want1 = one
    for _ in range(5):
        want1 = step @ want1
    assert diffuse(one, step, 5).tobytes() == want1.tobytes()


def test_diffuse_bad_matrix() -> None:
    with pytest.raises(FacersError, match="step"):
        facers._core.diffuse(np.array([0, 2], np.int32), np.array([0, 1], np.int32),
                             np.ones(2), np.ones((1, 1)), 1)  # fmt: skip
    with pytest.raises(FacersError, match="values"):
        facers._core.diffuse(np.array([0, 1], np.int32), np.array([0], np.int32),
                             np.ones(1), np.ones((2, 1)), 1)  # fmt: skip


def test_interpolate_is_numpys_corner_by_corner() -> None:
    atlas = atlas_for(facers.load_generic())
    raster = texel_raster(atlas, (173, 211))
    rng = np.random.default_rng(5)
    for values in (rng.uniform(0, 255, (len(atlas.uv), 3)), rng.normal(size=(len(atlas.uv), 2)),
                   rng.uniform(0, 1, len(atlas.uv))):  # fmt: skip
        got = raster.interpolate(values)
        want = reference_interpolate(raster, values)
        assert got.dtype == np.float32 and got.shape == (len(raster.flat), want.shape[1])
        assert got.tobytes() == want.tobytes()
    # a texel's value lies between its corners'
    v = rng.uniform(0, 1, len(atlas.uv))
    got = raster.interpolate(v)[:, 0]
    corners = v[raster.rows]
    assert (got >= corners.min(axis=1) - 1e-6).all() and (got <= corners.max(axis=1) + 1e-6).all()


def test_interpolate_bad_rows() -> None:
    values = np.ones((3, 2), np.float32)
    with pytest.raises(FacersError, match="rows"):
        facers._core.interpolate_texels(values, np.array([[0, 1, 3]], np.int32),
                                        np.ones((1, 3), np.float32))  # fmt: skip
    with pytest.raises(FacersError, match="bary"):
        facers._core.interpolate_texels(values, np.array([[0, 1, 2]], np.int32),
                                        np.ones((2, 3), np.float32))  # fmt: skip


def test_detail_band_is_numpys_rounded_offset_difference() -> None:
    rng = np.random.default_rng(7)
    photo = rng.uniform(-20, 280, (31, 47, 3)).astype(np.float32)
    blur = rng.uniform(0, 255, photo.shape).astype(np.float32)
    blur[::5] = photo[::5] - 0.5  # ties: x.5 rounds to even
    blur[1::7] = photo[1::7] + 140.0  # below 0 and above 255: saturated
    d = np.subtract(photo, blur, dtype=np.float32)
    d += np.float32(128.0)
    want = np.clip(np.round(d), 0, 255).astype(np.uint8)
    got = facers._core.detail_band(photo, blur)
    assert got.dtype == np.uint8 and got.tobytes() == want.tobytes()
    assert (got == 0).any() and (got == 255).any()
    with pytest.raises(FacersError, match="blur"):
        facers._core.detail_band(photo, blur[:-1])


def test_texel_image_is_the_rounded_padded_texels() -> None:
    atlas = atlas_for(facers.load_generic())
    raster = texel_raster(atlas, (97, 131))
    rng = np.random.default_rng(3)
    texel = rng.uniform(-10, 265, (len(raster.flat), 3)).astype(np.float32)
    texel[::11] = np.round(texel[::11]) + 0.5
    pad = raster.padding
    assert pad is not None
    want = raster.padded(np.clip(np.round(texel), 0, 255).astype(np.uint8))
    got = facers._core.texel_image(texel, pad, 131, 97)
    assert got.shape == (131, 97, 3) and got.tobytes() == np.ascontiguousarray(want).tobytes()
    with pytest.raises(FacersError, match="padding"):
        facers._core.texel_image(texel, np.full(131 * 97, len(texel), np.int64), 131, 97)
