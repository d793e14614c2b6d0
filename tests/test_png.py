"""The PNG encoder of what a fit writes (``facers.facefile._png``, the core's ``encode_png``):
its files decode to the same pixels, and bad images are a FacersError naming them."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from facers.errors import InputError
from facers.facefile import _png, png_many


@pytest.mark.parametrize(
    "shape", [(1, 1, 3), (31, 47, 3), (20, 9), (20, 9, 1), (12, 13, 2), (8, 5, 4)]
)
def test_png_decodes_to_the_same_pixels(shape: tuple[int, ...]) -> None:
    rng = np.random.default_rng(sum(shape))
    img = rng.integers(0, 256, shape, dtype=np.uint8)
    img[: shape[0] // 2] //= 7  # some runs for the compressor
    data = _png(img)
    assert data.dtype == np.uint8 and data.ndim == 1
    assert bytes(data[:8]) == b"\x89PNG\r\n\x1a\n"
    back = cv2.imdecode(data, cv2.IMREAD_UNCHANGED)
    channels = 1 if len(shape) == 2 else shape[2]
    if channels == 3:
        back = cv2.cvtColor(back, cv2.COLOR_BGR2RGB)
    elif channels == 4:
        back = cv2.cvtColor(back, cv2.COLOR_BGRA2RGBA)
    elif channels == 2:  # OpenCV reads grey + alpha as BGRA
        back = back[:, :, [0, 3]]
    np.testing.assert_array_equal(back.reshape(img.shape), img)


def test_png_many_is_png_of_each() -> None:
    rng = np.random.default_rng(1)
    images = {k: rng.integers(0, 256, (16, 24, 3), dtype=np.uint8) for k in "abc"}
    out = png_many(images)
    assert list(out) == list(images)
    for k, img in images.items():
        np.testing.assert_array_equal(out[k], _png(img))


@pytest.mark.parametrize(
    "bad",
    [np.zeros((4, 4, 3), np.float32), np.zeros((4, 4, 5), np.uint8), np.zeros((0, 4, 3), np.uint8),
     np.zeros(7, np.uint8)],
)  # fmt: skip
def test_png_bad_images(bad: np.ndarray) -> None:
    with pytest.raises(InputError, match="texture"):
        _png(bad, "texture")
