"""Wall time of ``facers.batch.run_batch`` against a plain loop over the same jobs.

Synthetic subjects are written as PNG photos (``--size``, default 512) with their true
keypoints; the jobs file fits each (``--people``, default 6), renders each fitted face and morphs
consecutive pairs (``--frames`` frames at 256²). The peer is the same work done by a loop in
this process (``run_fit``, ``render``, ``write_morph``; the Rust kernels use every core), timed
after one untimed fit so that it does not pay the one-off loading the workers pay. Then the
batch runs with 1 and with ``--workers`` (default: one per core) worker processes, each into a
fresh folder (``--force`` semantics), start-up and imports of the workers included.

Run: ``python benches/bench_batch.py [--people 6] [--size 512] [--frames 30]``.

Measured 2026-12-17 on this 2-core machine while other sessions were compiling and testing
(load average ≈ 5, so the figures are noisy), ``--people 8 --size 1024 --frames 60`` (23 jobs):
loop 13.3–15.1 s; batch with 1 worker × 2 threads 19.6–24.6 s, with 2 workers × 1 thread
17.0–19.9 s (0.8× the loop); a rerun that skips all 23 jobs 0.02 s. Per worker the fixed cost is
≈ 1.3 s of imports and ≈ 0.6 s loading the generic head (the first fit of a worker takes 2.2 s,
the others 0.6–0.8 s); the Rust kernels already use both cores inside one job, so on two cores
processes did not beat the loop here. The batch's gains are resumability, isolation of failures
and bad lines, and (not measured here) machines with more cores.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import cv2
import facers
from _harness import report
from facers._io import write_image
from facers.batch import run_batch
from facers.fit.files import run_fit
from facers.fit.truth import subject_keypoints
from facers.morph import write_morph


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--people", type=int, default=6)
    ap.add_argument("--size", type=int, default=512)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--workers", type=int, default=None)
    args = ap.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        lines = []
        for i in range(args.people):
            subject = facers.synthetic_subject(100 + i, size=args.size)
            for view in ("front", "left", "right"):
                bgr = cv2.cvtColor(subject.photo(view), cv2.COLOR_RGB2BGR)
                cv2.imwrite(str(root / f"p{i}_{view}.png"), bgr)
            (root / f"p{i}_kp.json").write_text(json.dumps(subject_keypoints(subject)))
            lines.append({
                "id": f"p{i}", "kind": "fit", "front": f"p{i}_front.png",
                "left": f"p{i}_left.png", "right": f"p{i}_right.png", "keypoints": f"p{i}_kp.json",
            })  # fmt: skip
        for i in range(args.people):
            lines.append({"id": f"r{i}", "kind": "render", "face": f"p{i}.face", "size": 512,
                          "preset": "happy"})  # fmt: skip
        for i in range(args.people - 1):
            lines.append({"id": f"m{i}", "kind": "morph", "a": f"p{i}.face",
                          "b": f"p{i + 1}.face", "frames": args.frames, "size": 256})  # fmt: skip
        jobs = root / "jobs.jsonl"
        jobs.write_text("".join(json.dumps(x) + "\n" for x in lines))
        n_jobs = len(lines)

        loop_dir = root / "loop"
        loop_dir.mkdir()
        run_fit(root / "p0_front.png", root / "p0_left.png", root / "p0_right.png",
                loop_dir / "warm.face", keypoints=root / "p0_kp.json")  # fmt: skip
        t0 = time.perf_counter()
        for i in range(args.people):
            run_fit(
                root / f"p{i}_front.png", root / f"p{i}_left.png", root / f"p{i}_right.png",
                loop_dir / f"p{i}.face", keypoints=root / f"p{i}_kp.json",
            )  # fmt: skip
        faces = [facers.load(loop_dir / f"p{i}.face") for i in range(args.people)]
        for i, face in enumerate(faces):
            image = facers.render(face.pose("happy"), face.triangles, size=512)
            write_image(loop_dir / f"r{i}.png", image)
        for i in range(args.people - 1):
            write_morph(faces[i], faces[i + 1], loop_dir / f"m{i}.mp4", frames=args.frames,
                        size=256)  # fmt: skip
        loop_s = time.perf_counter() - t0
        print(f"{n_jobs} jobs ({args.people} fits at {args.size}², {args.people} renders, "
              f"{args.people - 1} morphs of {args.frames} frames)")  # fmt: skip
        print(f"loop in this process: {loop_s:.2f} s")

        for workers in (1, args.workers):
            out = root / f"out{workers}"
            rep = run_batch(jobs, out, workers=workers)
            assert rep.ok, [r.error for r in rep.failed]
            print(f"batch, {rep.workers} workers x {rep.threads_per_worker} threads: "
                  f"{rep.wall_seconds:.2f} s ({n_jobs / rep.wall_seconds:.2f} jobs/s)")  # fmt: skip
            if workers == args.workers:
                report("batch vs loop", rep.wall_seconds, "loop", loop_s)
        t0 = time.perf_counter()
        rep = run_batch(jobs, out, workers=args.workers)
        print(f"rerun (all skipped): {time.perf_counter() - t0:.3f} s, {len(rep.skipped)} skipped")


if __name__ == "__main__":
    main()
