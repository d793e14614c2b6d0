"""Small readable references and fixtures shared by the raster-kernel tests (morph, warp)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray


def bilinear(img: NDArray[Any], x: float, y: float) -> NDArray[np.float64]:
    """Bilinear sample at pixel coordinates (x, y), pixel centres at integers, border clamped."""
    h, w = img.shape[:2]
    x = min(max(x, 0.0), w - 1.0)
    y = min(max(y, 0.0), h - 1.0)
    x0, y0 = int(np.floor(x)), int(np.floor(y))
    x1, y1 = min(x0 + 1, w - 1), min(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    f = img.astype(np.float64)
    return (
        (1 - fx) * (1 - fy) * f[y0, x0]
        + fx * (1 - fy) * f[y0, x1]
        + (1 - fx) * fy * f[y1, x0]
        + fx * fy * f[y1, x1]
    )


def barycentric(p: NDArray[Any], tri: NDArray[Any]) -> NDArray[np.float64]:
    a, b, c = tri.astype(np.float64)
    m = np.array([[b[0] - a[0], c[0] - a[0]], [b[1] - a[1], c[1] - a[1]]])
    v, w = np.linalg.solve(m, np.asarray(p, np.float64) - a)
    return np.array([1 - v - w, v, w])


def grid_triangles(n: int) -> NDArray[np.int64]:
    tris = []
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            b, c = a + 1, a + n + 1
            if (i + j) % 2:
                tris += [[a, b, c + 1], [a, c + 1, c]]
            else:
                tris += [[a, b, c], [b, c + 1, c]]
    return np.array(tris)


def texture(h: int, w: int, c: int, seed: int) -> NDArray[np.uint8]:
    """A smooth texture with some detail, so bilinear errors are visible."""
    y, x = np.mgrid[0:h, 0:w]
    chans = [
        127 + 120 * np.sin(0.37 * x * (k + 1) + 0.23 * y + seed) * np.cos(0.11 * y * (k + 2))
        for k in range(c)
    ]
    return np.clip(np.stack(chans, axis=2), 0, 255).astype(np.uint8)
