"""Morph sequences (§4): frames per second of a rendered 60-frame morph between two faces.

Two real textured faces: synthetic subjects 1 and 2 photographed at 1024², fitted
(:func:`facers.customize`, their keypoints given) and textured
(:func:`facers.texture.apply_texture`), their mosaics resized to 1024 × 1024 (uv is normalized,
so it still fits). The generic head's topology: 26 331 vertices, 52 666 triangles.

- facers: ``morph_sequence(a, b, 60, kind="image", size=512)`` — per frame the vertex lerp and
  one 512² render blending both textures at its samples (eq. 9 there, the default
  ``method="direct"``), one fixed camera; and ``method="texture"``: per frame the Rust texture
  morph (eq. 9, the true intermediate texture) and a 512² textured render;
- peer: the same sequence with each frame's texture made by the common OpenCV per-triangle
  warp (``getAffineTransform`` + ``warpAffine`` of each triangle's bounding box with a mask,
  ``bench_morph.opencv_per_triangle``), then the same render. It takes seconds per frame on
  this mesh, so its frames/s is measured on a few frames of the sequence (t = 0, ½, 1).

Video encoding (OpenCV ``mp4v``) is measured separately on the rendered frames.

Run: ``python benches/bench_sequence.py``.
"""

from __future__ import annotations

import os
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from _harness import median_seconds, report
from bench_morph import opencv_per_triangle
from facers.fit import customize
from facers.fit.truth import subject_keypoints
from facers.playback import write_video

FRAMES = 60
TEXTURE = 1024
RENDER = 512


def textured_face(seed: int) -> facers.Face:
    sub = facers.synthetic_subject(seed, size=TEXTURE)
    face = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
    assert face.texture is not None
    face.texture = cv2.resize(face.texture, (TEXTURE, TEXTURE), interpolation=cv2.INTER_AREA)
    return face


def facers_sequence(a: facers.Face, b: facers.Face, **kw: Any) -> list[Any]:
    return list(facers.morph_sequence(a, b, FRAMES, kind="image", size=RENDER, **kw))


def opencv_frame(a: facers.Face, b: facers.Face, t: float, cam: facers.Camera) -> Any:
    """One frame of the peer sequence: OpenCV per-triangle texture, then facers' render."""
    half = facers.morph(a, b, 0.0)  # for the shared per-corner table
    corners = np.asarray(half.uv_triangles)
    assert a.texture is not None and b.texture is not None and a.uv is not None
    assert b.uv is not None
    tex = opencv_per_triangle(a.texture, a.uv, b.texture, b.uv, corners, t)
    uv = (1 - t) * a.uv + t * b.uv
    verts = (1 - t) * a.vertices + t * b.vertices
    return facers.render(verts, a.triangles, texture=tex, uv=uv, uv_triangles=corners, camera=cam)


def main() -> None:
    # The machine may be shared: the load average says how much of it these figures had.
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    t0 = time.perf_counter()
    a, b = textured_face(1), textured_face(2)
    dt = time.perf_counter() - t0
    print(f"fixture: two textured faces, textures {TEXTURE}², built in {dt:.1f} s")
    print(f"  {a.n_vertices} vertices, {len(a.triangles)} triangles")

    runs = 5

    # CPU time does not depend on what else the machine runs: its frames/s on two idle cores
    # would be at most 2 / (CPU seconds per frame), if the kernels kept both cores busy.
    def cpu_per_frame(**kw: Any) -> float:
        cpu = []
        for _ in range(3):
            c0 = time.process_time()
            facers_sequence(a, b, **kw)
            cpu.append((time.process_time() - c0) / FRAMES)
        return statistics.median(cpu)

    seq_s = median_seconds(lambda: facers_sequence(a, b), repeat=runs, warmup=1)
    fps = FRAMES / seq_s
    print(f"facers morph_sequence {FRAMES} frames, {TEXTURE}² textures, {RENDER}² renders "
          f"(method='direct', the default: one two-texture render a frame): {fps:.1f} frames/s "
          f"(median of {runs} runs) [target ≥ 50]")  # fmt: skip
    cpu_frame = cpu_per_frame()
    print(f"  CPU time: {cpu_frame * 1e3:.1f} ms per frame (both threads), so at most "
          f"{2 / cpu_frame:.0f} frames/s on 2 idle cores")  # fmt: skip
    tex_seq = median_seconds(lambda: facers_sequence(a, b, method="texture"), repeat=3, warmup=0)
    print(f"  method='texture' (render the eq. 9 intermediate texture): "
          f"{FRAMES / tex_seq:.1f} frames/s")  # fmt: skip
    cpu_tex = cpu_per_frame(method="texture")
    print(f"    CPU time: {cpu_tex * 1e3:.1f} ms per frame")
    no_pf = median_seconds(
        lambda: facers_sequence(a, b, method="texture", prefetch=False), repeat=3, warmup=0
    )
    print(f"    without the prefetch thread: {FRAMES / no_pf:.1f} frames/s")

    # Where the time goes: the texture morph and the render alone.
    tex_s = median_seconds(
        lambda: list(facers.morph_sequence(a, b, FRAMES, kind="texture")), repeat=3, warmup=0
    )
    print(f"  texture morph alone: {FRAMES / tex_s:.1f} frames/s ({tex_s / FRAMES * 1e3:.1f} ms)")
    m = facers.morph(a, b, 0.5)
    both = np.concatenate([a.vertices, b.vertices])
    cam = facers.Camera.for_view("front", both, size=RENDER, margin=0.05)
    r_s = median_seconds(lambda: facers.render(m, camera=cam), repeat=15, warmup=2)
    print(f"  render alone: {1 / r_s:.1f} frames/s ({r_s * 1e3:.1f} ms)")
    assert a.texture is not None and b.texture is not None
    ut = m.uv_triangles
    two = {"texture": a.texture, "uv": a.uv, "uv_triangles": ut,
           "texture_b": b.texture, "uv_b": b.uv, "uv_triangles_b": ut, "t": 0.5}  # fmt: skip
    r2_s = median_seconds(
        lambda: facers.render(m.vertices, m.triangles, camera=cam, **two), repeat=15, warmup=2
    )
    print(f"  two-texture render alone: {1 / r2_s:.1f} frames/s ({r2_s * 1e3:.1f} ms)")

    # The peer, on three frames of the same sequence.
    times = []
    for t in (0.0, 0.5, 1.0):
        s = time.perf_counter()
        opencv_frame(a, b, t, cam)
        times.append(time.perf_counter() - s)
    peer_frame = statistics.median(times)
    print(f"OpenCV per-triangle textures + same render: {1 / peer_frame:.2f} frames/s "
          f"(median of 3 frames)")  # fmt: skip
    report(f"{FRAMES}-frame morph sequence, per frame", seq_s / FRAMES,
           "cv2 per-triangle warpAffine", peer_frame, "≥ 10x")  # fmt: skip

    frames = facers_sequence(a, b)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "m.mp4"
        enc = median_seconds(lambda: write_video(path, iter(frames), fps=30), repeat=3, warmup=1)
    print(f"video encoding alone (mp4v, {RENDER}²): {FRAMES / enc:.1f} frames/s")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")


if __name__ == "__main__":
    main()
