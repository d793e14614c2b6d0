"""texture's texels and the measure's samples: the Rust texel raster against its numpy
formulation (bit for bit), its bad input, the gutters' padding, and the seam measure's
blur of the sampled boxes against the whole image's blur."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from facers import _core
from facers.errors import FacersError, IndexRangeError, InputError, NonFiniteError
from facers.head import load_generic
from facers.texture.atlas import Atlas, atlas_for, make_atlas, texture_size
from facers.texture.fill import pad_islands
from facers.texture.measure import _blurred_samples, _sample
from facers.texture.raster import TexelRaster, reference_texel_raster, texel_raster

FIELDS = ("flat", "triangle", "rows", "bary")


def _same(a: TexelRaster, b: TexelRaster) -> None:
    assert a.size == b.size
    for name in FIELDS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert np.array_equal(x, y), name


@pytest.mark.parametrize("density", [64.0, 301.7])
def test_kernel_equals_the_numpy_raster_on_the_generic_layout(density: float) -> None:
    atlas = atlas_for(load_generic())
    size = texture_size(atlas, density)
    _same(texel_raster(atlas, size), reference_texel_raster(atlas, size))


def test_kernel_equals_the_numpy_raster_where_triangles_overlap() -> None:
    """A layout of random triangles (overlapping, some degenerate, some beyond the texture):
    the same texels, triangles (the earliest where they overlap) and weights."""
    rng = np.random.default_rng(7)
    v = rng.normal(size=(60, 3))
    t = np.array([rng.choice(60, 3, replace=False) for _ in range(80)])
    t[5] = (1, 1, 2)  # degenerate
    atlas = make_atlas(v, t)
    uv = rng.uniform(-0.1, 1.1, size=atlas.uv.shape).astype(np.float32)
    messy = Atlas(uv, atlas.uv_triangles, atlas.island, atlas.chart, atlas.vertex, 40, 30)
    for size in ((40, 30), (17, 55)):
        got, want = texel_raster(messy, size), reference_texel_raster(messy, size)
        assert len(want.flat) > 100
        _same(got, want)


def test_kernel_refuses_bad_input() -> None:
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]], np.float32)
    tri = np.array([[0, 1, 2]], np.uint32)
    flat, triangle, rows, bary = _core.texel_raster(uv, tri, 8, 8)
    assert len(flat) and (triangle == 0).all() and (rows == [0, 1, 2]).all()
    assert np.allclose(bary.sum(axis=1), 1.0)
    with pytest.raises(IndexRangeError, match="uv_triangles"):
        _core.texel_raster(uv, np.array([[0, 1, 3]], np.uint32), 8, 8)
    with pytest.raises(NonFiniteError, match="uv"):
        _core.texel_raster(np.array([[0, 0], [1, np.nan], [0, 1]], np.float32), tri, 8, 8)
    with pytest.raises(InputError, match="size"):
        _core.texel_raster(uv, tri, 0, 8)
    with pytest.raises(FacersError, match="size"):
        _core.texel_raster(uv, tri, 1 << 20, 8)
    with pytest.raises(InputError, match="uv"):
        _core.texel_raster(np.zeros((3, 3), np.float32), tri, 8, 8)


def test_padding_is_the_labelled_distance_transform() -> None:
    atlas = atlas_for(load_generic())
    raster = texel_raster(atlas, texture_size(atlas, 80.0))
    values = np.random.default_rng(1).random((len(raster.flat), 3)).astype(np.float32)
    want = pad_islands(raster.image(values), raster.covered)
    assert np.array_equal(raster.padded(values), want)


def test_blurred_samples_are_the_whole_images_blur() -> None:
    """Blurring only the sampled box gives the samples of the whole image's blur, bit for
    bit, also for points at and beyond the image's borders."""
    rng = np.random.default_rng(3)
    image = rng.integers(0, 256, size=(301, 257, 3)).astype(np.uint8)
    for sigma in (1.5, 2.3):
        whole = cv2.GaussianBlur(image.astype(np.float32), (0, 0), sigma)
        clusters = [
            rng.normal(loc=(120, 140), scale=15, size=(200, 2)),
            rng.uniform(-20, 5, size=(50, 2)),  # a corner, partly outside
            rng.uniform((240, 280), (270, 320), size=(50, 2)),  # beyond the far corner
            np.array([[0.0, 0.0], [256.0, 300.0], [3.5, 299.9]]),
        ]
        for pts in clusters:
            got = _blurred_samples(image, pts, sigma)
            assert np.array_equal(got, _sample(whole, pts))
    assert _blurred_samples(image, np.zeros((0, 2)), 1.5).shape == (0, 3)
