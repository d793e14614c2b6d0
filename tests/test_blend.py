"""The Burt–Adelson multiresolution spline (facers.blend)."""

from __future__ import annotations

from typing import Any

import cv2
import facers
import numpy as np
import pytest
from facers.blend import (
    blend_mosaic,
    default_levels,
    max_levels,
    multiband_blend,
    to_uint8,
)
from numpy.typing import NDArray


def reference_spline(
    a: NDArray[Any], b: NDArray[Any], mask: NDArray[Any], levels: int
) -> NDArray[np.float64]:
    """Textbook form in float64: LS_l = G_l·LA_l + (1 − G_l)·LB_l per level, then collapse."""
    h, w = mask.shape
    sizes = [(w, h)]
    for _ in range(levels):
        sizes.append(((sizes[-1][0] + 1) // 2, (sizes[-1][1] + 1) // 2))

    def laplacian(img: NDArray[Any]) -> list[NDArray[np.float64]]:
        out, cur = [], img.astype(np.float64)
        for lv in range(levels):
            down = cv2.pyrDown(cur, dstsize=sizes[lv + 1])
            out.append(cur - cv2.pyrUp(down, dstsize=sizes[lv]))
            cur = down
        return [*out, cur]

    la, lb = laplacian(a), laplacian(b)
    g = mask.astype(np.float64)
    ls = []
    for lv in range(levels + 1):
        gg = g if la[lv].ndim == 2 else g[:, :, None]
        ls.append(gg * la[lv] + (1.0 - gg) * lb[lv])
        if lv < levels:
            g = cv2.pyrDown(g, dstsize=sizes[lv + 1])
    r = ls[levels]
    for lv in range(levels - 1, -1, -1):
        r = ls[lv] + cv2.pyrUp(r, dstsize=sizes[lv])
    return np.asarray(r).reshape(a.shape)


def texture(h: int, w: int, seed: int = 0, c: int = 3) -> NDArray[np.uint8]:
    rng = np.random.default_rng(seed)
    base = cv2.resize(rng.random((max(h // 8, 2), max(w // 8, 2), c)), (w, h))
    img = 30 + 150 * base.reshape(h, w, c) + 60 * rng.random((h, w, c))
    return np.clip(img, 0, 255).astype(np.uint8)


def step_mask(h: int, w: int, x: int) -> NDArray[np.float32]:
    m = np.zeros((h, w), np.float32)
    m[:, :x] = 1.0
    return m


# ---------------------------------------------------------------------------------------------
# Exactness.


@pytest.mark.parametrize("shape", [(64, 64, 3), (37, 53, 3), (50, 31, 1), (20, 33, 4)])
def test_same_image_returns_it(shape: tuple[int, int, int]) -> None:
    img = texture(*shape[:2], c=shape[2])
    mask = np.random.default_rng(1).random(shape[:2])
    out = multiband_blend(img, img, mask)
    assert out.dtype == np.float32 and out.shape == shape
    np.testing.assert_allclose(out, img, atol=1e-5 * 255)


def test_same_float_image_to_1e5() -> None:
    img = np.random.default_rng(2).random((45, 67, 3))
    out = multiband_blend(img, img, step_mask(45, 67, 20))
    assert np.abs(out - img).max() <= 1e-5


@pytest.mark.parametrize("shape", [(64, 96), (37, 53), (1, 40), (40, 1), (1, 1)])
def test_mask_all_ones_and_zeros(shape: tuple[int, int]) -> None:
    a, b = texture(*shape, seed=3), texture(*shape, seed=4)
    ones, zeros = np.ones(shape, bool), np.zeros(shape, bool)
    np.testing.assert_allclose(multiband_blend(a, b, ones), a, atol=1e-4)
    np.testing.assert_allclose(multiband_blend(a, b, zeros), b, atol=1e-4)


@pytest.mark.parametrize(
    ("shape", "levels"), [((37, 53), None), ((64, 64), 3), ((1, 61), None), ((9, 200), 4)]
)
def test_matches_float64_reference(shape: tuple[int, int], levels: int | None) -> None:
    """The difference-pyramid shortcut is the textbook spline, to float32 rounding."""
    a, b = texture(*shape, seed=5), texture(*shape, seed=6)
    mask = np.random.default_rng(7).random(shape)
    n = default_levels(*shape) if levels is None else levels
    out = multiband_blend(a, b, mask, levels=levels)
    np.testing.assert_allclose(out, reference_spline(a, b, mask, n), atol=5e-4)


def test_levels_defaults() -> None:
    assert default_levels(1024, 1024) == 7
    assert default_levels(37, 53) == 2
    assert default_levels(15, 15) == 0
    assert default_levels(1, 64) == 3  # thin images are halved along their long side
    assert max_levels(1, 1) == 0 and max_levels(37, 53) == 6
    a, b = texture(37, 53, 1), texture(37, 53, 2)
    m = step_mask(37, 53, 20)
    np.testing.assert_allclose(
        multiband_blend(a, b, m, levels=0), m[:, :, None] * a + (1 - m[:, :, None]) * b, atol=1e-4
    )
    multiband_blend(a, b, m, levels=6)


def test_uint8_output() -> None:
    a, b = texture(40, 40, 1), texture(40, 40, 2)
    m = step_mask(40, 40, 20)
    f = multiband_blend(a, b, m)
    u = multiband_blend(a, b, m, out_dtype=np.uint8)
    assert u.dtype == np.uint8
    np.testing.assert_array_equal(u, to_uint8(f))
    inside = (f >= 0) & (f <= 255)
    assert np.abs(u.astype(np.float32) - f)[inside].max() <= 0.5 + 1e-4


# ---------------------------------------------------------------------------------------------
# Mosaic of N images.


def strip_masks(h: int, w: int, cuts: tuple[int, int]) -> list[NDArray[np.float32]]:
    masks = [np.zeros((h, w), np.float32) for _ in range(3)]
    masks[0][:, : cuts[0]] = 1
    masks[1][:, cuts[0] : cuts[1]] = 1
    masks[2][:, cuts[1] :] = 1
    return masks


def test_mosaic_partition_of_unity_matches_reference() -> None:
    h, w = 61, 150
    imgs = [texture(h, w, seed=s) for s in (10, 11, 12)]
    masks = strip_masks(h, w, (50, 100))
    out = blend_mosaic(imgs, masks)
    n = default_levels(h, w)
    # Textbook form for N images: collapse(Σ_i G(M_i)·L(I_i)); from two-image references by
    # linearity: Σ_i ref(I_i, 0, M_i).
    zero = np.zeros_like(imgs[0])
    ref = sum(reference_spline(im, zero, m, n) for im, m in zip(imgs, masks, strict=True))
    np.testing.assert_allclose(out, ref, atol=5e-4)


def test_mosaic_same_image_and_single_strip() -> None:
    img = texture(40, 90, seed=3)
    masks = strip_masks(40, 90, (30, 60))
    np.testing.assert_allclose(blend_mosaic([img, img, img], masks), img, atol=1e-4)
    one = [np.zeros((40, 90)), np.ones((40, 90)), np.zeros((40, 90))]
    others = [texture(40, 90, seed=s) for s in (1, 2, 4)]
    np.testing.assert_allclose(blend_mosaic(others, one), others[1], atol=1e-4)
    np.testing.assert_array_equal(blend_mosaic([img], [np.ones((40, 90))]), img)


def test_mosaic_two_images_equals_multiband_blend() -> None:
    a, b = texture(33, 47, 1), texture(33, 47, 2)
    m = np.random.default_rng(0).random((33, 47)).astype(np.float32)
    np.testing.assert_allclose(
        blend_mosaic([a, b], [m, 1 - m]), multiband_blend(a, b, m), atol=1e-4
    )


# ---------------------------------------------------------------------------------------------
# Seams (issue 5: the jump across a join is at most a third of the plain join's; away from the
# join the result equals the inputs within rounding).


def jump(img: NDArray[Any], x: int, band: int = 3) -> float:
    """Mean colour jump across the join at column x: mean of the band right of it minus the band
    left of it, as a colour-vector norm."""
    f = np.asarray(img, np.float64)
    left = f[:, x - band : x].mean(axis=(0, 1))
    right = f[:, x : x + band].mean(axis=(0, 1))
    return float(np.linalg.norm(right - left))


def reach(levels: int) -> int:
    """Pixels either side of a hard join the spline can touch: each of the (pyrDown, pyrUp) pairs
    of level l spreads 2 coarse pixels = 2^(l+1) fine pixels each way, plus the collapse."""
    return 2 * sum(2 ** (lv + 1) for lv in range(levels)) + 2 ** (levels + 1)


def test_seam_flat_images() -> None:
    h, w, x = 64, 256, 128
    a = np.full((h, w, 3), (200, 170, 150), np.uint8)
    b = np.full((h, w, 3), (120, 100, 90), np.uint8)
    m = step_mask(h, w, x)
    n = 4
    hard = m[:, :, None] * a + (1 - m[:, :, None]) * b
    out = multiband_blend(a, b, m, levels=n)
    assert jump(out, x) <= jump(hard, x) / 3
    r = reach(n)
    assert x - r > 0 and x + r < w
    np.testing.assert_allclose(out[:, : x - r], a[:, : x - r], atol=1e-3)
    np.testing.assert_allclose(out[:, x + r :], b[:, x + r :], atol=1e-3)
    # Monotone transition between the two levels: no ringing on a step.
    row = out[h // 2, :, 0]
    assert np.all(np.diff(row) <= 1e-3) and row.min() >= 120 - 1e-3 and row.max() <= 200 + 1e-3


def test_seam_textured_exposure_change() -> None:
    """A textured image cut in two, the right half under-exposed, and re-joined."""
    h, w, x = 96, 300, 150
    img = texture(h, w, seed=8).astype(np.float32)
    dark = img * 0.7
    m = step_mask(h, w, x)
    n = default_levels(h, w)
    hard = m[:, :, None] * img + (1 - m[:, :, None]) * dark
    out = multiband_blend(img, dark, m, levels=n)
    # The jump of the hard join minus the texture's own jump at that column (measured on the
    # unchanged image) is the exposure step; the spline must remove two thirds of it.
    own = jump(img, x)
    assert jump(out, x) <= own + (jump(hard, x) - own) / 3
    r = min(reach(n), x - 1)
    np.testing.assert_allclose(out[:, : x - r], img[:, : x - r], atol=1e-3)
    np.testing.assert_allclose(out[:, x + r :], dark[:, x + r :], atol=1e-3)
    # Detail is kept: the high-pass of the result near the join is the high-pass of the source.
    hp = np.asarray(out - cv2.GaussianBlur(out, (0, 0), 1.0))
    hp_a = img - cv2.GaussianBlur(img, (0, 0), 1.0)
    hp_b = dark - cv2.GaussianBlur(dark, (0, 0), 1.0)
    assert np.std(hp[:, x - 8 : x - 2]) > 0.6 * np.std(hp_a[:, x - 8 : x - 2])
    assert np.std(hp[:, x + 2 : x + 8]) > 0.6 * np.std(hp_b[:, x + 2 : x + 8])


def test_mosaic_seams_three_strips() -> None:
    h, w = 80, 360
    base = texture(h, w, seed=9).astype(np.float32)
    imgs = [base * 0.8, base, np.clip(base * 1.25, 0, 255)]
    cuts = (120, 240)
    masks = strip_masks(h, w, cuts)
    hard = sum(m[:, :, None] * im for m, im in zip(masks, imgs, strict=True))
    out = blend_mosaic(imgs, masks)
    for x in cuts:
        own = jump(base, x)
        assert jump(out, x) <= own + (jump(hard, x) - own) / 3


# ---------------------------------------------------------------------------------------------
# Bad input.


def test_bad_input() -> None:
    a, b = texture(20, 30, 1), texture(20, 30, 2)
    m = step_mask(20, 30, 10)
    with pytest.raises(facers.errors.ShapeError, match=r"image_b: .*20 x 30"):
        multiband_blend(a, b[:, :29], m)
    with pytest.raises(facers.errors.ShapeError, match="image_b: expected 3 channels"):
        multiband_blend(a, b[:, :, :1], m)
    with pytest.raises(facers.errors.ShapeError, match="mask: expected shape"):
        multiband_blend(a, b, m[:19])
    bad = m.copy()
    bad[3, 4] = np.nan
    with pytest.raises(facers.errors.NonFiniteError, match="mask"):
        multiband_blend(a, b, bad)
    bad[3, 4] = 1.5
    with pytest.raises(facers.errors.InputError, match=r"mask: .*\[0, 1\].*\(3, 4\)"):
        multiband_blend(a, b, bad)
    bad[3, 4] = -0.1
    with pytest.raises(facers.errors.InputError, match="mask"):
        multiband_blend(a, b, bad)
    nan_img = a.astype(np.float32)
    nan_img[0, 0, 0] = np.inf
    with pytest.raises(facers.errors.NonFiniteError, match="image_a"):
        multiband_blend(nan_img, b, m)
    with pytest.raises(facers.errors.DTypeError, match="image_a"):
        multiband_blend(a.astype(complex), b, m)
    with pytest.raises(facers.errors.InputError, match="image_a: image is empty"):
        multiband_blend(np.zeros((0, 5, 3)), np.zeros((0, 5, 3)), np.zeros((0, 5)))
    with pytest.raises(facers.errors.ShapeError, match="image_a"):
        multiband_blend(np.zeros(5), np.zeros(5), np.zeros(5))
    with pytest.raises(facers.errors.InputError, match="levels: must lie in"):
        multiband_blend(a, b, m, levels=99)
    with pytest.raises(facers.errors.InputError, match="levels"):
        multiband_blend(a, b, m, levels=-1)
    with pytest.raises(facers.errors.InputError, match="levels"):
        multiband_blend(a, b, m, levels=True)  # type: ignore[arg-type]
    with pytest.raises(facers.errors.DTypeError, match="out_dtype"):
        multiband_blend(a, b, m, out_dtype=np.int16)


def test_bad_mosaic_input() -> None:
    imgs = [texture(20, 30, s) for s in (1, 2, 3)]
    masks = strip_masks(20, 30, (10, 20))
    with pytest.raises(facers.errors.InputError, match="images: expected at least one"):
        blend_mosaic([], [])
    with pytest.raises(facers.errors.ShapeError, match="masks: expected 3 masks"):
        blend_mosaic(imgs, masks[:2])
    with pytest.raises(facers.errors.ShapeError, match=r"images\[2\]"):
        blend_mosaic([*imgs[:2], imgs[2][:, :, :2]], masks)
    with pytest.raises(facers.errors.InputError, match=r"masks: must sum to 1.*\(0, 0\)"):
        blend_mosaic(imgs, [masks[0] * 0.5, masks[1], masks[2]])
    nan = masks[1].copy()
    nan[5, 5] = np.nan
    with pytest.raises(facers.errors.NonFiniteError, match=r"masks\[1\]"):
        blend_mosaic(imgs, [masks[0], nan, masks[2]])


def test_not_exported() -> None:
    assert not hasattr(facers, "multiband_blend")


def test_mixed_dtypes_and_many_channels() -> None:
    """uint8 and float inputs mix (the same 0..255 scale); channel counts beyond 4 work."""
    a, b = texture(30, 41, 1, c=5), texture(30, 41, 2, c=5)
    m = np.random.default_rng(3).random((30, 41))
    ref = reference_spline(a, b, m, default_levels(30, 41))
    for x, y in ((a, b.astype(np.float32)), (a.astype(np.float64), b), (a.astype(np.int32), b)):
        np.testing.assert_allclose(multiband_blend(x, y, m), ref, atol=5e-4)
    np.testing.assert_allclose(multiband_blend(a, b, m[:, :, None]), ref, atol=5e-4)
