"""Multiresolution spline (facers.blend) against OpenCV's ``cv2.detail.MultiBandBlender``.

A 1024² RGB blend of two textured images with a vertical seam. OpenCV wants int16 images and a
uint8 mask, so its input conversion is timed separately. Both results are compared with a float64
reference of the same spline (two Laplacian pyramids, a Gaussian pyramid of the mask, per-level
blend, collapse) built from ``cv2.pyrDown``/``pyrUp`` on float64 arrays.

Run: ``PYTHONPATH=python python3 benches/bench_blend.py``
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from _harness import median_seconds, report
from facers.blend import default_levels, multiband_blend
from numpy.typing import NDArray

SIZE = 1024


def reference_spline(
    a: NDArray[Any], b: NDArray[Any], mask: NDArray[Any], levels: int
) -> NDArray[np.float64]:
    """Textbook Burt–Adelson in float64: LS_l = G_l·LA_l + (1 − G_l)·LB_l, then collapse."""
    h, w = mask.shape
    sizes = [(w, h)]
    for _ in range(levels):
        sizes.append(((sizes[-1][0] + 1) // 2, (sizes[-1][1] + 1) // 2))

    def laplacian(img: NDArray[np.float64]) -> list[NDArray[np.float64]]:
        out, cur = [], img
        for lv in range(levels):
            down = cv2.pyrDown(cur, dstsize=sizes[lv + 1])
            out.append(cur - cv2.pyrUp(down, dstsize=sizes[lv]))
            cur = down
        return [*out, cur]

    la = laplacian(a.astype(np.float64))
    lb = laplacian(b.astype(np.float64))
    g = mask.astype(np.float64)
    ls = []
    for lv in range(levels + 1):
        ls.append(g[:, :, None] * la[lv] + (1.0 - g[:, :, None]) * lb[lv])
        if lv < levels:
            g = cv2.pyrDown(g, dstsize=sizes[lv + 1])
    r = ls[levels]
    for lv in range(levels - 1, -1, -1):
        r = ls[lv] + cv2.pyrUp(r, dstsize=sizes[lv])
    return np.asarray(r)


def textured(rng: np.random.Generator, gain: float) -> NDArray[np.uint8]:
    """Smooth random texture plus fine noise, scaled by an exposure gain."""
    base = cv2.resize(rng.random((32, 32, 3)), (SIZE, SIZE), interpolation=cv2.INTER_CUBIC)
    img = 40 + 150 * base + 25 * rng.random((SIZE, SIZE, 3))
    return np.clip(img * gain, 0, 255).astype(np.uint8)


def case(a: NDArray[np.uint8], b: NDArray[np.uint8], levels: int) -> None:
    """Time and compare both blenders with ``levels`` halvings (OpenCV ``num_bands=levels``)."""
    mask = np.zeros((SIZE, SIZE), np.float32)
    mask[:, : SIZE // 2] = 1.0
    mask_a = (mask * 255).astype(np.uint8)
    mask_b = 255 - mask_a

    def convert() -> tuple[NDArray[np.int16], NDArray[np.int16]]:
        return a.astype(np.int16), b.astype(np.int16)

    a16, b16 = convert()

    def opencv() -> NDArray[Any]:
        blender = cv2.detail.MultiBandBlender(try_gpu=0, num_bands=levels)
        blender.prepare((0, 0, SIZE, SIZE))
        blender.feed(a16, mask_a, (0, 0))
        blender.feed(b16, mask_b, (0, 0))
        out, _ = blender.blend(None, None)
        return np.asarray(out)

    def ours() -> NDArray[np.float32]:
        return multiband_blend(a, b, mask, levels=levels)

    t_ours = median_seconds(ours)
    t_cv = median_seconds(opencv)
    t_conv = median_seconds(convert)
    print(f"-- {SIZE}x{SIZE} RGB, vertical seam, {levels} levels (OpenCV num_bands={levels})")
    print(f"OpenCV int16 input conversion: {t_conv * 1e3:.3f} ms")
    report("multiband_blend (uint8 in, float32 out)", t_ours, "MultiBandBlender", t_cv)
    report(
        "multiband_blend vs MultiBandBlender + conversion",
        t_ours,
        "MultiBandBlender+int16",
        t_cv + t_conv,
        target=">= 1x",
    )
    ref = reference_spline(a, b, mask, levels)
    for name, res in (("facers float32", ours()), ("OpenCV int16", opencv())):
        diff = np.abs(np.asarray(res, np.float64) - ref)
        print(f"{name} vs float64 reference: max {diff.max():.3g}, mean {diff.mean():.3g} grey")
        # Beyond the spline's reach (~3·2^levels px; the left eighth) it must return image_a.
        far = np.abs(np.asarray(res, np.float64)[:, : SIZE // 8] - a[:, : SIZE // 8])
        print(f"{name} vs image_a far from the seam: max {far.max():.3g}, mean {far.mean():.3g}")


def main() -> None:
    rng = np.random.default_rng(1983)
    a = textured(rng, 1.0)
    b = textured(rng, 0.75)
    case(a, b, default_levels(SIZE, SIZE))
    case(a, b, 5)  # OpenCV's default num_bands


if __name__ == "__main__":
    main()
