"""A re-fit after one dragged keypoint (:class:`facers.Fit`) against a whole fit from the photos.

FRLL subject 005 at 1350² (``../shared/faces/frll``). The whole fit is what a tool without the
stage cache does after every edit: ``facers.Fit(photos, keypoints=...).run()``. The re-fit is
a finished :class:`facers.Fit` after ``fit.set_keypoint(view, name, (col, row))``: it re-runs
what that keypoint invalidates (that view's detection, without its cascades and segmentation,
then normalization onwards). Each case is timed with the mesh only (``texture=False``: what a
studio shows while the keypoint is dragged) and with the texture. Every re-fit is checked to
give the very face a whole fit with that keypoint given gives (vertices and texture equal).

Wall times are medians; the process's CPU time (all threads) is printed beside them, since on a
shared machine the wall time depends on the other processes.

Run: ``PYTHONPATH=python python3 benches/bench_refit.py [--repeat N] [--subject 005]``
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
from _harness import report
from facers.fit import Fit
from facers.fit.photos import clear_cache

FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"

#: (view, keypoint, the two offsets it is dragged between, pixels)
DRAGS = (
    ("front", "chin", ((0.0, 5.0), (0.0, -3.0))),
    ("left", "nose_tip", ((-4.0, 2.0), (3.0, -1.0))),
    ("front", "left_mouth", ((3.0, 0.0), (-2.0, 1.0))),
)


def timed(fn: Callable[[], Any], repeat: int) -> tuple[float, float]:
    """(median wall seconds, median CPU seconds of the process) of ``fn()``."""
    walls, cpus = [], []
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=5, help="runs per case (default 5)")
    parser.add_argument("--subject", default="005", help="FRLL subject (default 005)")
    args = parser.parse_args()
    d = FRLL / args.subject
    if not d.is_dir():
        print(f"{d} not found", file=sys.stderr)
        return 1
    photos = [d / n for n in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    ok = True
    for texture in (False, True):
        what = "textured" if texture else "mesh"
        fit = Fit(*photos, texture=texture)
        fit.run()
        detected = fit.result("keypoints").keypoints
        for view, name, offsets in DRAGS:
            col, row = detected[view][name]
            moves = [(col + dx, row + dy) for dx, dy in offsets]
            state = {"i": 0}

            def refit(fit: Fit = fit, moves: list[Any] = moves, state: Any = state,
                      view: str = view, name: str = name) -> Any:  # fmt: skip
                state["i"] += 1  # between two positions: every run has something to re-run
                fit.set_keypoint(view, name, moves[state["i"] % 2])
                return fit.run()

            def fresh(view: str = view, name: str = name, moves: list[Any] = moves,
                      texture: bool = texture) -> Any:  # fmt: skip
                clear_cache()  # a whole fit from the photos, as a new process would run it
                user = {view: {name: list(moves[0])}}
                return Fit(*photos, keypoints=user, texture=texture).run()

            refit()  # warm: the cache holds the other views and the pixels' analyses
            wall_r, cpu_r = timed(refit, args.repeat)
            wall_f, cpu_f = timed(fresh, max(2, args.repeat // 2))
            report(f"re-fit after moving {view} {name} ({what}, 1350²)", wall_r, "whole fit",
                   wall_f, "re-fit <= 1 s" if not texture else "")  # fmt: skip
            print(f"    CPU seconds (all threads): re-fit {cpu_r:.3f}, whole fit {cpu_f:.3f}")
            fit.set_keypoint(view, name, moves[0])
            a, b = fit.run(), fresh()
            same = np.array_equal(a.vertices, b.vertices) and (
                not texture or np.array_equal(a.texture, b.texture)
            )
            print(f"    same face as a whole fit with the keypoint given: {same}")
            ok &= same
            fit.set_keypoint(view, name, None)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
