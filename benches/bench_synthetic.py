"""Synthetic subjects: the time to make one at 1024² (identity, atlas, three photos).

No peer: nothing else makes these subjects, so this bench prints medians (whole call and its
stages) against the budget the test suite used to assert, 2.5 s a subject. The stages: the
deformation (:func:`facers.synthetic.deform`), the painted atlas
(:mod:`facers.synthetic.paint`) and the three renders. The head and the atlas layout are
loaded once per process, outside the timing (a warm-up call). Run:
``python benches/bench_synthetic.py [--size 1024] [--repeat 7]``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parent))
import facers
from _harness import median_seconds
from facers.synthetic.appearance import _sample_appearance
from facers.synthetic.atlas import _layout
from facers.synthetic.identity import _sample_params, deform
from facers.synthetic.paint import _paint_texture
from facers.synthetic.studio import BACKGROUND, STUDIO_LIGHT, _cameras

BUDGET_S = 2.5
SEED = 11


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--size", type=int, default=1024, help="photo side in pixels (1024)")
    ap.add_argument("--repeat", type=int, default=7, help="timed runs per figure (7)")
    args = ap.parse_args()
    facers.synthetic_subject(0, size=args.size)  # warm: loads the head, lays out the atlas
    whole = median_seconds(
        lambda: facers.synthetic_subject(SEED, size=args.size), repeat=args.repeat, warmup=1
    )
    generic = facers.load_generic()
    layout = _layout()
    identity = _sample_params(SEED)
    appearance = _sample_appearance(SEED)
    mesh = deform(generic.vertices, identity)
    texture = _paint_texture(appearance)
    cams = _cameras(mesh, args.size)
    mesh32 = mesh.astype("float32")

    def photos() -> None:
        for cam in cams.values():
            facers.render(
                mesh32, generic.triangles, camera=cam, texture=texture, uv=layout.uv,
                uv_triangles=layout.uv_triangles, light=STUDIO_LIGHT, background=BACKGROUND,
                cull_backfaces=True,
            )  # fmt: skip

    stages = {
        "deform": lambda: deform(generic.vertices, identity),
        "paint the atlas": lambda: _paint_texture(appearance),
        "three renders": photos,
    }
    verdict = "within" if whole <= BUDGET_S else "OVER"
    print(
        f"synthetic_subject({SEED}, size={args.size}): median {whole:.3f} s over {args.repeat} "
        f"runs ({verdict} the {BUDGET_S} s budget)",
        flush=True,
    )
    for name, fn in stages.items():
        print(f"  {name}: median {median_seconds(fn, repeat=args.repeat, warmup=1):.3f} s")


if __name__ == "__main__":
    main()
