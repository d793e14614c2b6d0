"""Seam figures of every join on cached fits: per subject the report's ``seam_ratio``
(:func:`facers.texture.atlas_seam_ratios`), the no-jump floor
(:func:`facers.texture.atlas_seam_floor`), the labels' counts and the texture stage's CPU
seconds (``time.process_time``, every thread, one process: the first subject pays its cold
caches); then the joins' mean, maximum and count above the issue's third, per kind of join.

Run: ``PYTHONPATH=python python3 benches/bench_seams.py FITS_DIR OUT.json [001,011]`` (FITS_DIR
holds ``<subject>.face`` fits, e.g. ``benches/eval_novel_view.py --fits``' cache).
"""

from __future__ import annotations

import json
import statistics
import sys
import time
from pathlib import Path
from typing import Any

import facers
import facers.texture.apply as apply_module
from facers.texture.measure import atlas_seam_floor


def main() -> int:
    fits, out = Path(sys.argv[1]), Path(sys.argv[2])
    given = sys.argv[3] if len(sys.argv) > 3 else ""
    subjects = given.split(",") if given else sorted(p.stem for p in fits.glob("*.face"))
    made: dict[str, Any] = {}
    compose = apply_module.compose

    def keep(*args: Any, **kwargs: Any) -> Any:
        made["composed"] = compose(*args, **kwargs)
        return made["composed"]

    apply_module.compose = keep  # type: ignore[assignment]
    rows: dict[str, Any] = {}
    for sid in subjects:
        face = facers.load(fits / f"{sid}.face")
        c0 = time.process_time()
        apply_module.apply_texture(face)
        cpu = time.process_time() - c0
        floor = atlas_seam_floor(face, made["composed"])
        label = made["composed"].label
        rows[sid] = {
            "seam": face.report["texture"]["seam_ratio"],
            "floor": {k: round(v, 4) for k, v in floor.items()},
            "cpu": round(cpu, 3),
            "labels": [int((label == k).sum()) for k in (-1, 0, 1, 2)],
        }
        print(sid, rows[sid], flush=True)
    out.write_text(json.dumps(rows, indent=1))
    joins = [(s, k, v) for s, r in rows.items() for k, v in r["seam"].items()]
    if joins:
        vals = [v for _, _, v in joins]
        print(f"joins {len(vals)}: mean {statistics.mean(vals):.4f}, max {max(vals):.4f}, "
              f"above 1/3 {sum(v > 1 / 3 for v in vals)}")  # fmt: skip
        for name in ("front|left", "front|right", "left|right"):
            x = [v for _, k, v in joins if k == name]
            if x:
                print(f"  {name}: {len(x)}, mean {statistics.mean(x):.4f}, max {max(x):.4f}")
    cpu = [r["cpu"] for r in rows.values()]
    print(f"texture CPU median {statistics.median(cpu):.3f} s, max {max(cpu):.3f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
