"""Preview renderer: a 50k-triangle bumpy sphere at 512 × 512 (target ≤ 10 ms a frame).

Peers on the same mesh and camera, in the same run:

- OpenCV painter's algorithm: triangles sorted back to front by mean depth, each filled with
  ``cv2.fillConvexPoly`` in its flat Lambert shade (no z-buffer, no interpolation: less work than
  facers does, and wrong where triangles interpenetrate);
- a vectorized numpy z-buffer: every (triangle, pixel-centre) pair of the triangles' bounding
  boxes, edge functions, the nearest per pixel by a sort, flat Lambert.

Run: ``python benches/bench_render.py``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import median_seconds, report

SIZE = 512


def bumpy_sphere(n_lat: int = 125, n_lon: int = 200) -> tuple[NDArray[Any], NDArray[Any], Any]:
    """A UV sphere with bumps: (N, 3) vertices, (T, 3) triangles (≈ 50k), (N, 2) uv."""
    theta = np.linspace(0.0, np.pi, n_lat + 1)
    phi = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    r = 1 + 0.06 * np.sin(9 * th) * np.sin(12 * ph)
    v = np.stack([np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)], -1) * r[..., None]
    uv = np.stack([ph / (2 * np.pi), th / np.pi], -1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b = idx[:-1, :-1], idx[:-1, 1:]
    c, d = idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, c, d], -1)[:-1], np.stack([a, d, b], -1)[1:]])
    return (
        v.reshape(-1, 3).astype(np.float32),
        tris.reshape(-1, 3).astype(np.uint32),
        uv.reshape(-1, 2).astype(np.float32),
    )


def flat_shades(v: NDArray[Any], t: NDArray[Any], cam: facers.Camera) -> NDArray[Any]:
    """Per-triangle two-sided Lambert shade of a grey (200) surface, as uint8."""
    q = cam.to_camera(v)
    a, b, c = q[t[:, 0]], q[t[:, 1]], q[t[:, 2]]
    n = np.cross(b - a, c - a)
    n /= np.maximum(np.linalg.norm(n, axis=1, keepdims=True), 1e-12)
    n[n[:, 2] > 0] *= -1  # face the camera
    light = np.array(facers.Light().camera_direction(cam))
    light /= np.linalg.norm(light)
    shade = 0.3 + 0.75 * np.maximum(n @ light, 0.0)
    out: NDArray[Any] = np.clip(200 * shade + 0.5, 0, 255).astype(np.uint8)
    return out


def painter_opencv(v: NDArray[Any], t: NDArray[Any], cam: facers.Camera) -> NDArray[np.uint8]:
    xy, z = cam.project(v, return_depth=True)
    shades = flat_shades(v, t, cam)
    order = np.argsort(-z[t].mean(1))  # far to near
    pts = np.round(xy * 16).astype(np.int32)  # 4 fractional bits
    img = np.full((cam.height, cam.width, 3), 24, np.uint8)
    tri_pts = pts[t]
    for i in order:
        s = int(shades[i])
        cv2.fillConvexPoly(img, tri_pts[i], (s, s, s), lineType=cv2.LINE_8, shift=4)
    return img


def zbuffer_numpy(v: NDArray[Any], t: NDArray[Any], cam: facers.Camera) -> NDArray[np.uint8]:
    xy, z = cam.project(v, return_depth=True)
    shades = flat_shades(v, t, cam)
    h, w = cam.height, cam.width
    p = xy[t]  # (T, 3, 2)
    lo = np.clip(np.ceil(p.min(1)), 0, [w - 1, h - 1]).astype(np.int64)
    hi = np.clip(np.floor(p.max(1)), 0, [w - 1, h - 1]).astype(np.int64)
    nx = np.maximum(hi[:, 0] - lo[:, 0] + 1, 0)
    ny = np.maximum(hi[:, 1] - lo[:, 1] + 1, 0)
    count = nx * ny
    tri = np.repeat(np.arange(len(t)), count)
    k = np.arange(count.sum()) - np.repeat(np.cumsum(count) - count, count)
    px = lo[tri, 0] + k % nx[tri]
    py = lo[tri, 1] + k // nx[tri]
    a, b, c = p[tri, 0], p[tri, 1], p[tri, 2]
    area = (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])
    w0 = (c[:, 0] - b[:, 0]) * (py - b[:, 1]) - (c[:, 1] - b[:, 1]) * (px - b[:, 0])
    w1 = (a[:, 0] - c[:, 0]) * (py - c[:, 1]) - (a[:, 1] - c[:, 1]) * (px - c[:, 0])
    with np.errstate(divide="ignore", invalid="ignore"):
        w0, w1 = w0 / area, w1 / area
    w2 = 1 - w0 - w1
    inside = (w0 >= 0) & (w1 >= 0) & (w2 >= 0) & (area != 0)
    zt = z[t][tri]
    depth = w0 * zt[:, 0] + w1 * zt[:, 1] + w2 * zt[:, 2]
    pix = (py * w + px)[inside]
    depth, tri = depth[inside], tri[inside]
    order = np.lexsort((depth, pix))
    pix, tri = pix[order], tri[order]
    first = np.ones(len(pix), bool)
    first[1:] = pix[1:] != pix[:-1]
    img = np.full((h * w, 3), 24, np.uint8)
    img[pix[first]] = shades[tri[first], None]
    return img.reshape(h, w, 3)


def main() -> None:
    v, t, uv = bumpy_sphere()
    tex = np.zeros((512, 512, 3), np.uint8)
    tex[(np.indices((512, 512)).sum(0) // 32) % 2 == 0] = (220, 60, 60)
    print(f"mesh: {len(v)} vertices, {len(t)} triangles; image {SIZE} x {SIZE}")
    cam = facers.Camera.for_view("three_quarter", v, size=SIZE)
    cam_p = facers.Camera.for_view("three_quarter", v, size=SIZE, projection="perspective")

    ours = median_seconds(lambda: facers.render(v, t, camera=cam), repeat=30)
    peer = median_seconds(lambda: painter_opencv(v, t, cam), repeat=5, warmup=1)
    report("render 50k tris 512^2 (ortho, grey)", ours, "OpenCV painter", peer, "<= 10 ms")
    peer_np = median_seconds(lambda: zbuffer_numpy(v, t, cam), repeat=5, warmup=1)
    report("render 50k tris 512^2 (ortho, grey)", ours, "numpy z-buffer", peer_np, "<= 10 ms")
    textured = median_seconds(
        lambda: facers.render(v, t, camera=cam_p, texture=tex, uv=uv), repeat=30
    )
    report("render 50k tris 512^2 (persp, textured)", textured, "OpenCV painter", peer, "<= 10 ms")
    culled = median_seconds(lambda: facers.render(v, t, camera=cam, cull_backfaces=True), repeat=30)
    report(
        "render 50k tris 512^2 (ortho, grey, culled)", culled, "OpenCV painter", peer, "<= 10 ms"
    )
    # The same work with the mesh's arrays already in the core's dtypes and a fixed camera:
    # what an animation loop pays per frame.
    print(f"facers frames/s (ortho, grey): {1 / ours:.0f}; (persp, textured): {1 / textured:.0f}")


if __name__ == "__main__":
    main()
