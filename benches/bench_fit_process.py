"""The whole ``facers fit`` process, cold: what a user waits for from the command to the files.

Each run is a fresh ``python3 -m facers fit --front … --left … --right … -o …`` subprocess (the
imports, the photos, every stage, the texture and the output files), on subjects of a folder
laid out like ``../shared/faces/frll50`` (``<id>/front.jpg``, ``profile_left.jpg``,
``profile_right.jpg``). Per subject it prints the wall and CPU seconds of the process (CPU: user
+ system of the child, all threads; the system part, mostly page faults, beside it) and the
stage timings of the fit's report (``timings_s``); then the medians and the maximum. The
target (issues 17/18) is under 5 s wall for every subject at 1350².

With ``--baseline PATH`` (a checkout of another revision, e.g. a git worktree of ``main``, with
its extension built in place) every subject is also fitted by that checkout in the same run,
the two runs of a subject back to back (in alternating order), and the ratio baseline / this
checkout is printed; ``--check`` then also compares the two fits' outputs (the ``.face`` file's
members and the texture and overlay PNGs, decoded): equal, or the largest difference.

On a shared machine the wall times depend on the other processes: read the CPU seconds and the
per-stage seconds beside them, and the medians.

A fit is not bit-for-bit reproducible from run to run on its own: OpenCV's ``warpAffine``
(its IPP path) gives results that depend on how OpenCV splits the image between its threads,
and that depends on whether another of the fit's threads is using OpenCV's thread pool at that
moment (the learned landmarks' frames: e.g. subject 064's front keypoints come out in one of
two ways, 1e-7 px apart, and its texture then differs by one grey level here and there). For
``--check``, run both checkouts with one OpenCV thread (``OPENCV_FOR_THREADS_NUM=1 python3
benches/bench_fit_process.py … --baseline … --check``): then the outputs are reproducible, and
equal when the two revisions compute the same (the timings of such a run are not the fit's).

Measured 2026-12-23 on the 8 default subjects against the session's starting ``main``, paired,
at load average 12-16 on the 2 cores (so rough: every wall time there is about 2.5x the CPU
time): outputs identical for all 8; median CPU 7.59 s against 7.90 s, median wall 19.1 s
against 19.7 s. On a loaded machine the threads gain nothing (the cores are taken); re-measure
the wall times on a quiet one. Again 2026-12-24 (the generic head read by blocks, no
scipy.spatial/ndimage before the examination, the landmarks read ahead, the photos' PNGs from
the pose stage on) on 018, 032, 063, 064, 001, 013, 067, 104 against that day's ``main``, at
load average 20-29 (every wall time 3-4x the CPU time, so only the CPU and the stages say
anything): median CPU 6.20 s against 6.55 s; the orientation and detection stages 0.5-1.6 s
shorter, the constraints 0.3-0.5 s longer (the photos' PNGs beside them). Again 2026-12-24
21:00 (branch fastfit: no scipy.ndimage, no interpreter teardown after the fit, exact faster
equivalents of the hair march, the backdrop's row norms, eq. 3's kernel matrix, the photos' BGR
to RGB and digests) on all 50 of FRLL-50 against 67a9b74, at load average 12-13 (every wall
time about twice the CPU time): outputs identical for all 50 (vertices, texture, report); median
CPU 6.12 s against 6.79 s (median per subject 0.67 s less, 1.11x), median wall 11.4 s against
12.7 s. Again 2026-12-24 21:33 (branch fastfit2: the outlines' and skull masks' triangles by
``fit.photos.fill_triangles``) on 001, 013, 067, 104, 005 against 02cec24 with ``--check`` and
one OpenCV thread, load average 7-9: outputs identical for all 5; the whole process's CPU too
noisy at that load to show the change (1.03x and 1.13x in two runs); in process, the 16
rasters of a fit took 0.26-0.34 s of thread CPU against 0.37-0.42 s by ``cv2.fillPoly`` (about
0.1 s, 1.5 % of the fit). The cascades already ran once per photo (six runs a fit: the front's
face and eyes, each profile's two face cascades), shared by ``Photo.derived``. Again 2026-12-24
23:27 (branch fitfast: a ``facers fit`` process keeps the memory it frees,
``facers.cli._keep_freed_memory``) on all 50 against ``main`` (47270fb), at load average
12-15 (wall times about 1.6x the CPU time): median CPU 4.75 s against 5.34 s (1.12x; 0.64 s
less per subject, less in 41 of 50; on the 16 subjects over 5 s at 21:50, 4.88 s against
5.30 s), median wall 7.85 s against 8.80 s, the deformation stage 0.33 s shorter; outputs
identical (``--check``, one OpenCV thread) on those 16. The system CPU (the column beside the
CPU) is what fell: most of it is page faults, on this VM the host's as well as the guest's.
With two arenas instead of one (23:54, the same 16 against ``main``, load average 5-12):
median CPU 4.97 s against 5.55 s (0.64 s less per subject, less in 13 of 16; system 0.85 s
against 1.13 s), median wall 6.62 s against 7.24 s (less in 14 of 16); the orientation and
detection stages 0.1-0.2 s longer per subject, the deformation 0.32 s shorter; outputs
identical on 001, 020, 033, 036, 064, 103.

Run: ``python3 benches/bench_fit_process.py [FOLDER] [--subjects 001,013] [-n 8] [--repeat 1]
[--baseline ../main] [--check]``
"""

from __future__ import annotations

import argparse
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]
FRLL50 = HERE.parent / "shared" / "faces" / "frll50"
#: The default subjects: the first four are named by issues 17/18 (hair, ears, a levelled
#: front); the rest spread over the folder.
DEFAULT_SUBJECTS = ("001", "013", "067", "104", "005", "026", "092", "126")
#: Stages shown per subject (the report's ``timings_s`` keys), in this order.
SHOWN = ("photos", "orientation", "detect_front", "detect_left", "detect_right", "pose",
         "constraints", "deformation", "texture")  # fmt: skip


def run_once(checkout: Path, subject: Path, out: Path) -> dict[str, Any]:
    """One cold ``facers fit`` of ``subject`` by ``checkout``: wall and CPU seconds, the
    report's stage timings, the output folder."""
    import json
    import time

    out.mkdir(parents=True, exist_ok=True)
    face = out / "fit.face"
    cmd = [
        sys.executable, "-m", "facers", "fit",
        "--front", str(subject / "front.jpg"),
        "--left", str(subject / "profile_left.jpg"),
        "--right", str(subject / "profile_right.jpg"),
        "-o", str(face),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(checkout / "python")}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, cwd=checkout, stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE)  # fmt: skip
    assert proc.stderr is not None
    err = proc.stderr.read()
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - t0
    proc.returncode = os.waitstatus_to_exitcode(status)
    if proc.returncode != 0:
        raise SystemExit(f"{checkout}: fit of {subject.name} failed ({proc.returncode}):\n"
                         f"{err.decode(errors='replace')[-2000:]}")  # fmt: skip
    report = json.loads(face.with_suffix(".report.json").read_text())
    return {"wall": wall, "cpu": usage.ru_utime + usage.ru_stime, "sys": usage.ru_stime,
            "stages": report.get("timings_s", {}), "out": out}  # fmt: skip


#: Report keys that hold timings (left out of ``--check``'s comparison).
_TIMINGS = ("timings_s", "inputs", "seconds", "cpu_seconds", "steps_seconds")


def _without_timings(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if k not in _TIMINGS}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def compare(a: Path, b: Path) -> str:
    """How two fits' output folders differ: ``"identical"`` (the faces' arrays, photos and
    texture, the reports without their timings, the overlay and texture PNGs decoded), or what
    differs and by how much."""
    import json

    import cv2
    import numpy as np

    sys.path.insert(0, str(HERE / "python"))
    import facers

    notes = []
    fa, fb = facers.load(a / "fit.face"), facers.load(b / "fit.face")
    arrays = {"vertices": (fa.vertices, fb.vertices), "triangles": (fa.triangles, fb.triangles),
              "texture": (fa.texture, fb.texture), "uv": (fa.uv, fb.uv),
              "uv_triangles": (fa.uv_triangles, fb.uv_triangles)}  # fmt: skip
    arrays.update({f"photo_{v}": (fa.photos[v], fb.photos[v]) for v in fa.photos})
    for name, (xa, xb) in arrays.items():
        if xa is None or xb is None:
            if (xa is None) != (xb is None):
                notes.append(f"{name}: only one has it")
            continue
        xa, xb = np.asarray(xa), np.asarray(xb)
        if xa.shape != xb.shape:
            notes.append(f"{name}: shapes {xa.shape} / {xb.shape}")
        elif not np.array_equal(xa, xb):
            d = float(np.abs(xa.astype(np.float64) - xb.astype(np.float64)).max())
            notes.append(f"{name}: up to {d:.3g} apart")
    if _without_timings(fa.report) != _without_timings(fb.report):
        notes.append("the .face reports differ")
    ra = json.loads((a / "fit.report.json").read_text())
    rb = json.loads((b / "fit.report.json").read_text())
    if _without_timings(ra) != _without_timings(rb):
        notes.append("report.json differs")
    for png in sorted(p.name for p in a.glob("*.png")):
        ia = cv2.imread(str(a / png), cv2.IMREAD_UNCHANGED)
        ib = cv2.imread(str(b / png), cv2.IMREAD_UNCHANGED)
        if ib is None or ia.shape != ib.shape or not np.array_equal(ia, ib):
            notes.append(f"{png} differs")
    return "identical" if not notes else "; ".join(notes)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=FRLL50,
                        help="a folder laid out like ../shared/faces/frll50")  # fmt: skip
    parser.add_argument("--subjects", help="comma-separated ids (default: -n of "
                        f"{','.join(DEFAULT_SUBJECTS)}, then the folder's others)")  # fmt: skip
    parser.add_argument("-n", type=int, default=8, help="subjects (default 8)")
    parser.add_argument("--repeat", type=int, default=1, help="runs per subject (default 1)")
    parser.add_argument("--baseline", type=Path, help="another checkout to run paired")
    parser.add_argument("--check", action="store_true",
                        help="compare the outputs with the baseline's")  # fmt: skip
    parser.add_argument("--keep", type=Path, help="keep the outputs under this folder")
    args = parser.parse_args()
    if not args.folder.is_dir():
        print(f"{args.folder} not found", file=sys.stderr)
        return 2
    if args.subjects:
        ids = args.subjects.split(",")
    else:
        others = sorted(p.name for p in args.folder.iterdir() if (p / "front.jpg").is_file())
        ids = [s for s in DEFAULT_SUBJECTS if s in others]
        ids += [s for s in others if s not in ids]
        ids = ids[: args.n]
    checkouts = {"facers": HERE}
    if args.baseline is not None:
        checkouts["baseline"] = args.baseline.resolve()
    work = Path(args.keep or tempfile.mkdtemp(prefix="bench_fit_process_"))
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in checkouts}
    stage_w = " ".join(f"{s[:11]:>11s}" for s in SHOWN)
    print(f"{'subject':8s} {'run':9s} {'wall s':>7s} {'cpu s':>7s} {'sys s':>6s}  {stage_w}",
          flush=True)  # fmt: skip
    try:
        for i, sid in enumerate(ids):
            for r in range(args.repeat):
                order = list(checkouts.items())
                if (i + r) % 2:
                    order.reverse()  # alternate who runs first (a warm disk cache, a lull)
                got = {}
                for name, path in order:
                    got[name] = run_once(path, args.folder / sid, work / name / sid / str(r))
                for name in checkouts:
                    res = got[name]
                    rows[name].append(res)
                    st = " ".join(f"{res['stages'].get(s, float('nan')):11.2f}" for s in SHOWN)
                    print(f"{sid:8s} {name:9s} {res['wall']:7.2f} {res['cpu']:7.2f} "
                          f"{res['sys']:6.2f}  {st}", flush=True)  # fmt: skip
                if "baseline" in got:
                    ratio = got["baseline"]["wall"] / got["facers"]["wall"]
                    line = f"{sid:8s} ratio     baseline / facers wall {ratio:.2f}x"
                    if args.check:
                        line += "; outputs: " + compare(got["facers"]["out"],
                                                        got["baseline"]["out"])  # fmt: skip
                    print(line, flush=True)
        print()
        for name, res in rows.items():
            walls = [r["wall"] for r in res]
            cpus = [r["cpu"] for r in res]
            worst = max(range(len(res)), key=lambda k: walls[k])
            stages = {s: statistics.median(r["stages"].get(s, 0.0) for r in res) for s in SHOWN}
            print(
                f"{name}: median wall {statistics.median(walls):.2f} s (max {walls[worst]:.2f}"
                f" s, {res[worst]['out'].parent.name}), median CPU "
                f"{statistics.median(cpus):.2f} s (system "
                f"{statistics.median(r['sys'] for r in res):.2f} s) [target: under 5 s wall for "
                "every subject]"
            )
            print("  median stages: " + ", ".join(f"{s} {v:.2f}" for s, v in stages.items()))
        if "baseline" in rows:
            wb = statistics.median(r["wall"] for r in rows["baseline"])
            wf = statistics.median(r["wall"] for r in rows["facers"])
            cb = statistics.median(r["cpu"] for r in rows["baseline"])
            cf = statistics.median(r["cpu"] for r in rows["facers"])
            print(f"median baseline / facers: wall {wb / wf:.2f}x, CPU {cb / cf:.2f}x")
    finally:
        if args.keep is None:
            shutil.rmtree(work, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
