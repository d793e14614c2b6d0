"""Real-time expression playback: pose + render of the generic head at 512 × 512
(target ≥ 60 frames/s on this 2-core machine).

Each frame moves smoothly between presets (muscles + jaw), poses the head through the playback
path (``Head.pose`` → ``MusclePlayer.frame`` + ``jaw_rotate``) and renders it with one fixed
camera. The peer does the same frames with numpy (a dense morph-target sum over the muscles'
unit fields, the jaw in numpy) and the OpenCV painter's-algorithm renderer of
``bench_render.py``. Run: ``python benches/bench_pose.py``.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import report
from bench_muscles import numpy_jaw
from bench_render import painter_opencv
from facers.expressions import DEFAULT_RULE, GAIN, PRESETS, contraction_vector

FRAMES = 120


def schedule(head: facers.Head) -> list[tuple[np.ndarray, float]]:
    """Per frame: contractions (M,) and jaw angle, easing through all presets."""
    names = head.muscle_names
    out = []
    for i in range(FRAMES):
        s = i / FRAMES * len(PRESETS)
        k, f = int(s), s - int(s)
        w = 1.0 - abs(2.0 * f - 1.0)
        c, jaw = contraction_vector(names, list(PRESETS)[k], intensity=w)
        out.append((c, jaw))
    return out


def main() -> None:
    head = facers.load_generic()
    cam = facers.Camera.for_view("three_quarter", head.pose(jaw_deg=12), size=512)
    frames = schedule(head)
    buf = np.empty_like(head.vertices)
    head.player()  # built once per face, outside the frame loop

    def facers_run() -> float:
        t0 = time.perf_counter()
        for c, jaw in frames:
            names = head.muscle_names
            posed = head.pose(contractions=dict(zip(names, c, strict=True)), jaw_deg=jaw, out=buf)
            facers.render(posed, head.triangles, camera=cam)
        return (time.perf_counter() - t0) / len(frames)

    fields = head.player().unit_fields().reshape(len(head.muscles), -1).astype(np.float64)
    v0 = head.vertices.astype(np.float64).reshape(-1)
    tris = np.asarray(head.triangles)

    def peer_run() -> float:
        t0 = time.perf_counter()
        for c, jaw in frames:
            posed = (v0 + (c * GAIN[DEFAULT_RULE]) @ fields).reshape(-1, 3).astype(np.float32)
            if jaw:
                posed = numpy_jaw(posed, head.jaw.weights, tuple(head.jaw.pivot), jaw)
            painter_opencv(posed, tris, cam)
        return (time.perf_counter() - t0) / len(frames)

    facers_run()  # warm-up
    ours = float(np.median([facers_run() for _ in range(5)]))
    peer = float(np.median([peer_run() for _ in range(2)]))
    print(f"head: {head.n_vertices} vertices, {len(head.triangles)} triangles, 512 x 512")
    report("pose + render a frame", ours, "numpy pose + OpenCV painter", peer, "≥ 60 frames/s")
    print(f"facers playback: {1.0 / ours:.0f} frames/s")


if __name__ == "__main__":
    main()
