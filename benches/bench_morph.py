"""Texture morph (eq. 9): facers against two OpenCV implementations of the same morph.

Two 1024 × 1024 RGB textures over a 32 × 32 jittered uv grid (2048 triangles), t = 0.5:

- the common per-triangle OpenCV approach (boundingRect, getAffineTransform, warpAffine of each
  texture's bounding box, fillConvexPoly mask, blend, paste);
- an OpenCV approach that builds per-pixel maps (a triangle-id image drawn with
  fillConvexPoly, per-triangle affine maps gathered with numpy) and calls cv2.remap twice.

Run: ``python benches/bench_morph.py``.
"""

from __future__ import annotations

from typing import Any

import cv2
import facers
import numpy as np
from _harness import median_seconds, report
from numpy.typing import NDArray

SIZE = 1024
N = 32


def fixture() -> tuple[Any, ...]:
    rng = np.random.default_rng(0)
    g = np.linspace(0.0, 1.0, N + 1)
    u, v = np.meshgrid(g, g)
    uv = np.stack([u.ravel(), v.ravel()], axis=1)
    inner = (uv > 0) & (uv < 1)
    uv_a = uv + np.where(inner, rng.uniform(-0.2, 0.2, uv.shape) / N, 0.0)
    uv_b = uv + np.where(inner, rng.uniform(-0.2, 0.2, uv.shape) / N, 0.0)
    tris = []
    for j in range(N):
        for i in range(N):
            a = j * (N + 1) + i
            tris += [[a, a + 1, a + N + 2], [a, a + N + 2, a + N + 1]]
    y, x = np.mgrid[0:SIZE, 0:SIZE]
    tex_a = np.stack([(x * 255 // SIZE), (y * 255 // SIZE), ((x + y) % 256)], 2).astype(np.uint8)
    tex_b = rng.integers(0, 256, (SIZE, SIZE, 3), dtype=np.uint8)
    return tex_a, uv_a.astype(np.float32), tex_b, uv_b.astype(np.float32), np.array(tris), 0.5


def opencv_per_triangle(
    ta: NDArray[np.uint8], uva: Any, tb: NDArray[np.uint8], uvb: Any, tris: Any, t: float
) -> NDArray[np.uint8]:
    """The common approach (as in many face-morph tutorials), one triangle at a time."""
    h, w = ta.shape[:2]  # equal sizes here
    pa = uva * [w, h] - 0.5
    pb = uvb * [w, h] - 0.5
    pm = (1 - t) * pa + t * pb
    out = np.zeros((h, w, 3), np.float32)
    for tri in tris:
        dst = pm[tri].astype(np.float32)
        x, y, rw, rh = cv2.boundingRect(dst)
        x0, y0 = max(x, 0), max(y, 0)
        x1, y1 = min(x + rw, w), min(y + rh, h)
        if x1 <= x0 or y1 <= y0:
            continue
        local = dst - [x0, y0]
        mask = np.zeros((y1 - y0, x1 - x0, 3), np.float32)
        cv2.fillConvexPoly(mask, np.round(local).astype(np.int32), (1.0, 1.0, 1.0), 16, 0)
        warped = []
        for tex, p in ((ta, pa), (tb, pb)):
            src = p[tri].astype(np.float32)
            sx, sy, sw, sh = cv2.boundingRect(src)
            sx0, sy0 = max(sx, 0), max(sy, 0)
            crop = tex[sy0 : min(sy + sh, h), sx0 : min(sx + sw, w)]
            m = cv2.getAffineTransform(
                (src - [sx0, sy0]).astype(np.float32), local.astype(np.float32)
            )
            warped.append(
                cv2.warpAffine(
                    crop, m, (x1 - x0, y1 - y0), None, cv2.INTER_LINEAR, cv2.BORDER_REFLECT_101
                )
            )
        blend = (1 - t) * warped[0].astype(np.float32) + t * warped[1].astype(np.float32)
        region = out[y0:y1, x0:x1]
        out[y0:y1, x0:x1] = region * (1 - mask) + blend * mask
    return np.clip(out + 0.5, 0, 255).astype(np.uint8)


def opencv_remap(
    ta: NDArray[np.uint8], uva: Any, tb: NDArray[np.uint8], uvb: Any, tris: Any, t: float
) -> NDArray[np.uint8]:
    """Per-pixel maps (triangle-id raster + per-triangle affine maps), then two cv2.remap."""
    h, w = ta.shape[:2]
    pa = uva * [w, h] - 0.5
    pb = uvb * [w, h] - 0.5
    pm = (1 - t) * pa + t * pb
    ids = np.full((h, w), -1, np.int32)
    for k, tri in enumerate(tris):
        cv2.fillConvexPoly(ids, np.round(pm[tri] * 16).astype(np.int32), int(k), cv2.LINE_8, 4)
    # Affine maps dst pixel -> source pixel for every triangle, both textures: (T, 2, 3).
    dst = np.concatenate([pm[tris], np.ones((len(tris), 3, 1))], axis=2)  # (T, 3, 3)
    inv = np.linalg.inv(dst)
    maps = [np.einsum("tij,tjk->tki", inv, p[tris]) for p in (pa, pb)]  # (T, 2, 3)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32)
    idc = np.maximum(ids, 0)
    out = []
    for tex, m in zip((ta, tb), maps, strict=True):
        mm = m.astype(np.float32)[idc]  # (h, w, 2, 3)
        mx = mm[..., 0, 0] * x + mm[..., 0, 1] * y + mm[..., 0, 2]
        my = mm[..., 1, 0] * x + mm[..., 1, 1] * y + mm[..., 1, 2]
        out.append(cv2.remap(tex, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE))
    return cv2.addWeighted(out[0], 1 - t, out[1], t, 0.0)


def main() -> None:
    args = fixture()
    ours = facers.morph_texture(*args)
    # Sanity: the peers compute the same morph (they differ on edge pixels and rounding).
    for peer in (opencv_remap, opencv_per_triangle):
        diff = np.abs(peer(*args).astype(int) - ours)
        inner = diff[4:-4, 4:-4]
        med, p99 = np.median(inner), np.percentile(inner, 99)
        print(f"  {peer.__name__}: median |diff| {med:.1f}, 99th pct {p99:.1f}")
    f = median_seconds(lambda: facers.morph_texture(*args), repeat=30, warmup=3)
    best = min(
        median_seconds(lambda: facers.morph_texture(*args), repeat=1, warmup=0) for _ in range(30)
    )
    print(f"facers best of 30: {best * 1e3:.2f} ms (the CPU is shared; the median is pessimistic)")
    n_tris = len(args[4])
    print(f"facers morph_texture 1024² RGB, {n_tris} triangles: {f * 1e3:.2f} ms/frame [≤ 10 ms]")
    remap = median_seconds(lambda: opencv_remap(*args), repeat=7, warmup=1)
    report("morph 1024² RGB x2048 tris", f, "cv2 per-pixel maps + remap", remap, "≥ 7x")
    per_tri = median_seconds(lambda: opencv_per_triangle(*args), repeat=5, warmup=1)
    report("morph 1024² RGB x2048 tris", f, "cv2 per-triangle warpAffine", per_tri, "≥ 25x")


if __name__ == "__main__":
    main()
