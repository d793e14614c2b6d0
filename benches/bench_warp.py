"""Piecewise-affine warp: facers against scikit-image and the per-triangle OpenCV warp.

A 512 × 512 RGB image, 80 landmarks plus the 4 corners moved by a few pixels (a typical face
warp), triangulated by Delaunay:

- scikit-image: ``PiecewiseAffineTransform.from_estimate`` + ``warp(order=1)`` (the estimate is
  timed too: facers needs no estimate);
- OpenCV per triangle: boundingRect, getAffineTransform, warpAffine, fillConvexPoly mask, paste.

Also times ``facers.triangulate`` against ``scipy.spatial.Delaunay`` on 10 000 points.

Run: ``python benches/bench_warp.py``.
"""

from __future__ import annotations

from typing import Any

import cv2
import facers
import numpy as np
from _harness import median_seconds, report
from numpy.typing import NDArray
from scipy.spatial import Delaunay
from skimage.transform import PiecewiseAffineTransform, warp

SIZE = 512


def fixture() -> tuple[NDArray[np.uint8], NDArray[Any], NDArray[Any], NDArray[Any]]:
    rng = np.random.default_rng(0)
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    img = np.stack([x % 256, y % 256, (x * y) % 256], 2).astype(np.uint8)
    corners = np.array([[0, 0], [SIZE - 1, 0], [SIZE - 1, SIZE - 1], [0, SIZE - 1]], float)
    src = np.vstack([rng.uniform(20, SIZE - 20, (80, 2)), corners])
    dst = src + np.vstack([rng.normal(0, 4, (80, 2)), np.zeros((4, 2))])
    tris = facers.triangulate(dst)
    return img, src, dst, tris


def skimage_warp(img: NDArray[np.uint8], src: Any, dst: Any) -> NDArray[Any]:
    tform = PiecewiseAffineTransform.from_estimate(dst, src)
    return warp(img, tform, order=1, preserve_range=True)


def opencv_per_triangle(img: NDArray[np.uint8], src: Any, dst: Any, tris: Any) -> NDArray[np.uint8]:
    h, w = img.shape[:2]
    out = np.zeros_like(img)
    for tri in tris:
        d = dst[tri].astype(np.float32)
        s = src[tri].astype(np.float32)
        x, y, rw, rh = cv2.boundingRect(d)
        x0, y0, x1, y1 = max(x, 0), max(y, 0), min(x + rw, w), min(y + rh, h)
        sx, sy, sw, sh = cv2.boundingRect(s)
        sx0, sy0 = max(sx, 0), max(sy, 0)
        crop = img[sy0 : min(sy + sh, h), sx0 : min(sx + sw, w)]
        local = (d - [x0, y0]).astype(np.float32)
        m = cv2.getAffineTransform((s - [sx0, sy0]).astype(np.float32), local)
        patch = cv2.warpAffine(
            crop, m, (x1 - x0, y1 - y0), None, cv2.INTER_LINEAR, cv2.BORDER_REFLECT_101
        )
        mask = np.zeros((y1 - y0, x1 - x0), np.uint8)
        cv2.fillConvexPoly(mask, np.round(local).astype(np.int32), 1)
        region = out[y0:y1, x0:x1]
        region[mask > 0] = patch[mask > 0]
    return out


def main() -> None:
    img, src, dst, tris = fixture()
    ours = facers.warp_piecewise_affine(img, src, dst, tris)
    ref = skimage_warp(img, src, dst)
    inner = np.abs(ours.astype(float) - ref)[8:-8, 8:-8]
    print(f"  vs skimage: max |diff| inside {inner.max():.2f} (hull-boundary pixels excluded)")
    f = median_seconds(lambda: facers.warp_piecewise_affine(img, src, dst, tris), repeat=30)
    sk = median_seconds(lambda: skimage_warp(img, src, dst), repeat=3, warmup=1)
    report("warp 512² RGB, 84 points", f, "skimage PiecewiseAffine+warp", sk)
    cv = median_seconds(lambda: opencv_per_triangle(img, src, dst, tris), repeat=10)
    report("warp 512² RGB, 84 points", f, "cv2 per-triangle warpAffine", cv)

    pts = np.random.default_rng(1).uniform(0, 1000, (10_000, 2))
    ft = median_seconds(lambda: facers.triangulate(pts), repeat=10)
    sp = median_seconds(lambda: Delaunay(pts), repeat=10)
    report("triangulate 10k points", ft, "scipy.spatial.Delaunay", sp)


if __name__ == "__main__":
    main()
