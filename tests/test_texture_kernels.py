"""The texture stage's per-pixel kernels: the renderer's depth map alone
(:func:`facers.render.depth_map`) and a per-pixel gain (:func:`facers.texture.delight.apply_gain`),
each equal, bit for bit, to what it replaces; bad input a FacersError naming the argument."""

from __future__ import annotations

import cv2
import facers
import numpy as np
import pytest
from facers.errors import FacersError, InputError, NonFiniteError, ShapeError
from facers.render import Camera, depth_map
from facers.texture.delight import apply_gain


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
