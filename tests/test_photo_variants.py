"""Photos as users take them (issue 17, "real photos of anyone"): EXIF orientation, bit depth,
alpha, greyscale, size, crop, exposure, backdrop colour, roll. Each case is made on the fly from
a fixture photo of ../shared/faces/frll (skipped when absent) or drawn here;
``benches/eval_photo_variants.py`` runs every variant on FRLL-50 subjects."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from facers.fit.photos import load_photo
from PIL import Image, ImageOps

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"
frll = pytest.mark.skipif(not FRLL.is_dir(), reason=f"{FRLL} not present")


def _pattern() -> np.ndarray:
    """A 240 x 320 RGB image no turn or mirror leaves unchanged."""
    rng = np.random.default_rng(7)
    img = rng.integers(0, 256, (30, 40, 3), dtype=np.uint8)
    return np.asarray(np.kron(img, np.ones((8, 8, 1), np.uint8)), np.uint8)


@pytest.mark.parametrize("fmt", ["png", "webp", "jpg", "tiff"])
@pytest.mark.parametrize("orientation", range(1, 9))
def test_exif_orientation_is_applied_in_every_format(
    fmt: str, orientation: int, tmp_path: Path
) -> None:
    """A photo stored turned or mirrored with an EXIF Orientation tag loads as a viewer shows
    it (as Pillow's ``exif_transpose``), in PNG and WebP too, whose orientation OpenCV's
    decoder ignores when it keeps alpha and bit depth."""
    path = tmp_path / f"p.{fmt}"
    im = Image.fromarray(_pattern())
    exif = im.getexif()
    exif[0x0112] = orientation
    im.save(path, exif=exif, **({"lossless": True} if fmt == "webp" else {"quality": 95}))
    with Image.open(path) as stored:
        shown = np.asarray(ImageOps.exif_transpose(stored).convert("RGB"))
    got = load_photo(path, "front")
    assert got.shape == shown.shape
    assert np.abs(got.astype(int) - shown.astype(int)).mean() < 3.0


def test_a_16_bit_array_is_scaled_like_a_16_bit_file(tmp_path: Path) -> None:
    import cv2

    img = np.random.default_rng(1).integers(0, 65536, (210, 220, 3)).astype(np.uint16)
    path = tmp_path / "p16.png"
    cv2.imwrite(str(path), img[:, :, ::-1])
    from_file = load_photo(path)
    from_array = load_photo(img)
    assert from_array.dtype == np.uint8 and np.array_equal(from_file, from_array)
    assert np.array_equal(load_photo(np.full((210, 220), 65535, np.uint16)), 255 + 0 * from_file)
