"""The texture stage of ``facers fit`` on every subject of a folder, each in a new process.

Per subject a new process fits the mesh (``Fit(...).result("face")``: the texture's layout,
raster and silhouettes are prepared in the background meanwhile, as in ``facers fit``), then
times the texture stage (``fit.result("texture")``): its wall seconds (the fit report's
``timings_s["texture"]``), the process's CPU seconds over it (every thread) and its steps'
wall seconds (``steps_seconds``). Then the median, the maximum and how many are under 1 s (the
target of issues 17/19 at 1350²). With ``--baseline PATH`` (another checkout with its extension
built in place) each subject is also run by that checkout, back to back in alternating order,
and the medians of the per-subject ratios baseline / this checkout are printed (on a shared
machine, read the CPU seconds and these paired ratios: the wall times follow the load).

Measured 2026-12-24 23:30-23:52 on all 50 of FRLL-50 (this script's method, as
``/tmp`` scripts of the session), branch texfast (the band masks' diffusion, the values at the
texels, the detail band and the texture image by Rust kernels; the seam figure's photo side
beside the blend) paired with the unchanged trunk, at load average 12-13 on the 2 cores (every
wall time 1.5-2x the CPU time, so the CPU and the ratios are the figures): CPU median 0.920 s
(max 1.408 s) against 0.832 s (max 1.212 s), per-subject ratio 1.11x; wall median 1.537 s
(max 3.431 s, 7 of 50 under 1 s) against 1.297 s (max 2.858 s, 10 under 1 s), per-subject
ratio 1.14x; steps (wall medians) blend 0.233 -> 0.209 s, texels 0.127 -> 0.074 s, the rest
within the load's noise. The textures and reports are the same bit for bit
(``bench_fit_process.py --check``, one OpenCV thread).

Run: ``python3 benches/bench_texture_stage.py [FOLDER] [--subjects 011,064] [--baseline
../main]``
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
from pathlib import Path
from typing import Any

HERE = Path(__file__).resolve().parents[1]
FRLL50 = HERE.parent / "shared" / "faces" / "frll50"

#: One subject in a new process: the mesh fit, then the texture stage timed.
_STAGE = """
import json, sys, time
from facers.fit import Fit
d = sys.argv[1]
fit = Fit(d + "/front.jpg", d + "/profile_left.jpg", d + "/profile_right.jpg")
fit.result("face")
c0 = time.process_time()
tex = fit.result("texture")
print(json.dumps({"wall": fit.timings["texture"], "cpu": time.process_time() - c0,
                  "steps": tex.report.get("steps_seconds", {})}))
"""


def run_once(checkout: Path, subject: Path) -> dict[str, Any]:
    """The texture stage of ``subject`` fitted by ``checkout`` in a new process."""
    env = {**os.environ, "PYTHONPATH": str(checkout / "python")}
    got = subprocess.run([sys.executable, "-c", _STAGE, str(subject)], env=env, cwd=checkout,
                         check=True, capture_output=True, text=True)  # fmt: skip
    out: dict[str, Any] = json.loads(got.stdout.strip().splitlines()[-1])
    return out


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", nargs="?", type=Path, default=FRLL50)
    parser.add_argument("--subjects", help="comma-separated ids (default: every subject)")
    parser.add_argument("--baseline", type=Path, help="another checkout to run paired")
    args = parser.parse_args()
    if not args.folder.is_dir():
        print(f"{args.folder} not found", file=sys.stderr)
        return 2
    found = sorted(p.name for p in args.folder.iterdir() if (p / "front.jpg").is_file())
    ids = args.subjects.split(",") if args.subjects else found
    checkouts = {"facers": HERE}
    if args.baseline is not None:
        checkouts["baseline"] = args.baseline.resolve()
    rows: dict[str, list[dict[str, Any]]] = {k: [] for k in checkouts}
    for i, sid in enumerate(ids):
        order = list(checkouts.items())
        if i % 2:
            order.reverse()
        for name, path in order:
            res = run_once(path, args.folder / sid)
            rows[name].append(res)
            steps = " ".join(f"{k} {v:.3f}" for k, v in res["steps"].items())
            print(f"{sid} {name:8s} wall {res['wall']:.3f} s, CPU {res['cpu']:.3f} s; {steps}",
                  flush=True)  # fmt: skip
    for name, res in rows.items():
        walls = [r["wall"] for r in res]
        cpus = [r["cpu"] for r in res]
        print(f"{name}: wall median {statistics.median(walls):.3f} s, max {max(walls):.3f} s, "
              f"{sum(w < 1.0 for w in walls)}/{len(walls)} under 1 s; CPU median "
              f"{statistics.median(cpus):.3f} s, max {max(cpus):.3f} s")  # fmt: skip
    if "baseline" in rows:
        for key in ("wall", "cpu"):
            ratio = statistics.median(
                b[key] / f[key] for b, f in zip(rows["baseline"], rows["facers"], strict=True)
            )
            print(f"median per-subject ratio baseline / facers, {key}: {ratio:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
