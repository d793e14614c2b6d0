"""``facers batch`` on its local Dask cluster against a plain loop over the same jobs, and what
one job needs (time and memory in a worker): the figures of ``docs/scaling.md``.

The jobs: a fit of each of ``--fits`` people of ``--data`` (default ``../shared/faces/frll50``,
50 real people; their ``front.jpg``, ``profile_left.jpg`` and ``profile_right.jpg``, automatic
keypoints, textured), a render of each fitted face (``happy``, 512²) and a morph of each pair
of consecutive faces, ``--morphs`` of them (default ``fits // 2``; ``--frames`` frames at 256²,
an mp4). With fewer people in the folder than ``--fits``, they are fitted again in turn.

The peer is the same work done by a loop in this process (``run_fit``, ``render``,
``write_morph``; the Rust kernels use every core), timed after one untimed fit so that it does
not pay the one-off loading each worker pays; it runs after the batch. The batch
(:func:`facers.batch.run_batch`) runs the jobs file into a fresh folder on the default local
cluster (``--workers``, default one per core; start-up and imports of the workers included),
then once more to show what a rerun costs (the finished jobs skipped, the failed ones run
again). A fit the method refuses (some of frll50's people) is reported and its render and morph
are not run, in the batch as in the loop. Printed: both wall times and their ratio, the
cluster's start-up, per job kind the median and slowest run time and CPU time in a worker (the
CPU time barely depends on the machine's load: what the job needs of an idle core) and the
worker's peak resident memory during the job (``worker_rss_mb`` of ``batch-report.json``:
imports and the generic head included), and the throughput.

Run: ``nice -n 10 env PYTHONPATH=python python3 benches/bench_batch.py [--fits 50]
[--data FOLDER] [--workers N] [--frames 30] [--skip-loop]``.

Measured 2026-12-23 on this 2-core machine under heavy load from other work (load average
36–52; wall times rough, CPU times and memory reliable), ``--fits 50`` (125 jobs; 9 of the 50
people refused by the fit's photo checks, their 18 renders and morphs not run): batch on 2
workers × 1 thread 1677 s, cluster up after 55 s; loop 787 s (2.1× faster, at a calmer moment);
in a worker a fit took a median 55 s wall, 669 MiB peak (713 at most), a 512² render 4.2 s and
493 MiB, a 30-frame morph 19 s and 517 MiB. ``--fits 6 --skip-loop``: CPU per fit median 5.5 s
(7.3 at most), render 0.43 s, morph 1.64 s. ``docs/scaling.md`` turns these into what 10 000
fits need.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import facers
from _harness import report
from facers._io import write_image
from facers.batch import BatchReport, run_batch
from facers.fit.files import run_fit
from facers.morph import write_morph

DATA = Path(__file__).resolve().parents[1].parent / "shared" / "faces" / "frll50"
VIEWS = {"front": "front.jpg", "left": "profile_left.jpg", "right": "profile_right.jpg"}


def people(folder: Path) -> list[Path]:
    return sorted(p for p in folder.iterdir() if all((p / f).is_file() for f in VIEWS.values()))


def jobs_file(root: Path, subjects: list[Path], fits: int, morphs: int, frames: int) -> Path:
    lines: list[dict[str, Any]] = []
    for i in range(fits):
        s = subjects[i % len(subjects)]
        lines.append({"id": f"p{i:02d}", "kind": "fit",
                      **{v: str(s / f) for v, f in VIEWS.items()}})  # fmt: skip
    for i in range(fits):
        lines.append({"id": f"r{i:02d}", "kind": "render", "face": f"p{i:02d}.face",
                      "preset": "happy", "size": 512})  # fmt: skip
    for k in range(morphs):
        a, b = (2 * k) % fits, (2 * k + 1) % fits
        lines.append({"id": f"m{k:02d}", "kind": "morph", "a": f"p{a:02d}.face",
                      "b": f"p{b:02d}.face", "frames": frames, "size": 256})  # fmt: skip
    path = root / "jobs.jsonl"
    path.write_text("".join(json.dumps(x) + "\n" for x in lines), encoding="utf-8")
    return path


def loop(jobs: Path, out: Path) -> tuple[dict[str, list[float]], set[str]]:
    """The jobs of ``jobs`` one after the other in this process; seconds per kind, and the
    ids of the jobs that failed (a fit refused, or a face it would have written)."""
    out.mkdir()
    seconds: dict[str, list[float]] = {"fit": [], "render": [], "morph": []}
    faces: dict[str, facers.Face] = {}
    failed: set[str] = set()
    for line in jobs.read_text(encoding="utf-8").splitlines():
        job = json.loads(line)
        needs = [job[k] for k in ("face", "a", "b") if k in job]
        if any(not (out / f).is_file() for f in needs):
            failed.add(job["id"])
            continue
        t0 = time.perf_counter()
        if job["kind"] == "fit":
            target = out / f"{job['id']}.face"
            try:
                run_fit(job["front"], job["left"], job["right"], target)
            except facers.FacersError:
                failed.add(job["id"])
                continue
        elif job["kind"] == "render":
            face = faces.setdefault(job["face"], facers.load(out / job["face"]))
            image = facers.render(
                face.pose("happy"), face.triangles, size=job["size"], texture=face.texture,
                uv=face.uv, uv_triangles=face.uv_triangles,
            )  # fmt: skip
            write_image(out / f"{job['id']}.png", image)
        else:
            a = faces.setdefault(job["a"], facers.load(out / job["a"]))
            b = faces.setdefault(job["b"], facers.load(out / job["b"]))
            write_morph(a, b, out / f"{job['id']}.mp4", frames=job["frames"], size=job["size"])
        seconds[job["kind"]].append(time.perf_counter() - t0)
    return seconds, failed


def per_kind(rep: BatchReport) -> None:
    for kind in ("fit", "render", "morph"):
        ran = [r for r in rep.done if r.kind == kind]
        if not ran:
            continue
        secs = sorted(r.seconds for r in ran)
        cpu = sorted(r.cpu_seconds for r in ran)
        rss = [r.worker_rss_mb for r in ran if r.worker_rss_mb is not None]
        print(
            f"  {kind:6s} x{len(ran):3d}: median {statistics.median(secs):6.2f} s, slowest "
            f"{secs[-1]:6.2f} s in a worker; CPU median {statistics.median(cpu):6.2f} s, most "
            f"{cpu[-1]:6.2f} s; its worker's peak RSS during the job "
            f"median {statistics.median(rss):.0f}, most {max(rss):.0f} MiB"
        )


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.partition("\n\n")[0])
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--fits", type=int, default=50)
    ap.add_argument("--morphs", type=int, default=None)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--skip-loop", action="store_true", help="only the batch")
    args = ap.parse_args()
    subjects = people(args.data)
    if not subjects:
        ap.error(f"no subject folder with {', '.join(VIEWS.values())} in {args.data}")
    morphs = args.fits // 2 if args.morphs is None else args.morphs
    print(f"load average at start: {' '.join(f'{x:.1f}' for x in os.getloadavg())}, "
          f"{len(os.sched_getaffinity(0))} cores")  # fmt: skip

    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        jobs = jobs_file(root, subjects, args.fits, morphs, args.frames)
        n_jobs = 2 * args.fits + morphs
        print(f"{n_jobs} jobs: {args.fits} fits of {len(subjects)} people of {args.data.name} "
              f"(1350² photos), {args.fits} renders at 512², {morphs} morphs of {args.frames} "
              "frames at 256²", flush=True)  # fmt: skip
        up: list[float] = []
        t0 = time.perf_counter()
        rep = run_batch(jobs, root / "batch", workers=args.workers,
                        notify=lambda _: up.append(time.perf_counter() - t0))  # fmt: skip
        for r in rep.failed:
            print(f"  failed: {r.id}: {r.error}", flush=True)
        print(f"batch, {rep.workers} workers x {rep.threads_per_worker} threads: "
              f"{rep.wall_seconds:.1f} s ({60 * n_jobs / rep.wall_seconds:.1f} jobs/min, "
              f"{3600 * args.fits / rep.wall_seconds:.0f} fits/h with their renders and morphs); "
              f"cluster up after {up[0] if up else float('nan'):.1f} s", flush=True)  # fmt: skip
        per_kind(rep)
        t0 = time.perf_counter()
        again = run_batch(jobs, root / "batch", workers=args.workers)
        print(f"rerun: {time.perf_counter() - t0:.2f} s, {len(again.skipped)} of {n_jobs} "
              f"skipped, {len(again.failed)} failed again", flush=True)  # fmt: skip

        if not args.skip_loop:
            s = subjects[0]
            (root / "warm").mkdir()
            run_fit(*(s / f for f in VIEWS.values()), root / "warm" / "warm.face")
            t0 = time.perf_counter()
            seconds, failed = loop(jobs, root / "loop")
            loop_s = time.perf_counter() - t0
            rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
            print(f"loop in this process: {loop_s:.1f} s; peak RSS {rss:.0f} MiB", flush=True)
            if failed != {r.id for r in rep.failed}:
                print(f"  failed in the loop: {sorted(failed)}, in the batch: "
                      f"{sorted(r.id for r in rep.failed)}")  # fmt: skip
            for kind, secs in seconds.items():
                if secs:
                    print(f"  {kind:6s} x{len(secs):3d}: median {statistics.median(secs):6.2f} s, "
                          f"slowest {max(secs):6.2f} s")  # fmt: skip

            report("batch vs loop (whole run)", rep.wall_seconds, "loop", loop_s)


if __name__ == "__main__":
    main()
