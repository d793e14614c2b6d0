"""The novel-view metrics' geometry checked on synthetic subjects, whose truth is known.

Per seed, the subject's three-quarter photos are made as a studio makes them
(:func:`facers.evaluate.synthetic_photo`: the head turned in front of the front camera, at the
profiles' scale; not through the evaluation's cameras), then measured
(:func:`facers.evaluate.evaluate_view`; IoU, far-side outline in % of the head height, NCC):

* ``truth``: the ground-truth mesh and texture through the evaluation's camera — must give
  IoU 1, outline 0, NCC 1 (to the photo's sub-pixel offset and the silhouette's pixel);
* ``wrong sign``: the truth at the other three-quarter view's yaw, ``yaw 30``: at 30° for
  45° — both must be clearly worse;
* ``fit``: the face fitted from the front and profile photos only (automatic keypoints),
  textured, measured as ``benches/eval_novel_view.py`` measures FRLL
  (:func:`facers.evaluate.evaluate_three_quarter`), and the same at the wrong sign.

With ``--write DIR`` each subject's five photos are also written as JPEG files in the layout of
``../shared/faces/frll50`` (``DIR/synth<seed>/front.jpg`` …) for ``eval_novel_view.py DIR``.

Run: ``PYTHONPATH=python python3 benches/check_novel_view_synthetic.py [--seeds 0-4]
[--size 1024] [--write DIR]``.
"""

from __future__ import annotations

import argparse
import sys
import types
from pathlib import Path

import cv2
import facers
import numpy as np
from facers.evaluate import (
    THREE_QUARTER_VIEWS,
    evaluate_three_quarter,
    evaluate_view,
    photo_scale,
    synthetic_photo,
)
from facers.synthetic import STUDIO_LIGHT
from facers.texture import photo_light

CASES = ("truth", "wrong sign", "yaw 30", "fit", "fit, wrong sign")


def _seeds(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split(","):
        lo, _, hi = part.partition("-")
        out += list(range(int(lo), int(hi or lo) + 1))
    return out


def _write(folder: Path, photos: dict[str, np.ndarray]) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    for name, img in photos.items():
        cv2.imwrite(str(folder / f"{name}.jpg"), cv2.cvtColor(img, cv2.COLOR_RGB2BGR),
                    [cv2.IMWRITE_JPEG_QUALITY, 95])  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 1,3,7 (default 0-4)")
    ap.add_argument("--size", type=int, default=1024, help="photo side, pixels (default 1024)")
    ap.add_argument("--write", help="also write the photos in frll50's layout under this folder")
    args = ap.parse_args()
    print(f"{'seed':>4} {'view':>5} " + " ".join(f"{c:>24}" for c in CASES))
    print(" " * 11 + " ".join(f"{'IoU  outline  NCC':>24}" for _ in CASES))
    sums: dict[str, list[np.ndarray]] = {c: [] for c in CASES}
    for seed in _seeds(args.seeds):
        sub = facers.synthetic_subject(seed, size=args.size)
        truth = types.SimpleNamespace(
            vertices=sub.mesh, triangles=sub.triangles, landmarks=sub.head.landmarks,
            texture=sub.texture, uv=sub.uv, uv_triangles=sub.uv_triangles,
        )  # fmt: skip
        photos = {
            view: synthetic_photo(sub, 45.0 * s) for view, (s, _) in THREE_QUARTER_VIEWS.items()
        }
        if args.write:
            _write(Path(args.write) / f"synth{seed:03d}", {
                "front": sub.front, "profile_left": sub.left, "profile_right": sub.right, **photos,
            })  # fmt: skip
        face = facers.customize(sub.front, sub.left, sub.right)  # textured
        f = sub.cameras["left"].focal
        for view, (sign, side) in THREE_QUARTER_VIEWS.items():
            ph = photos[view]
            got = {
                "truth": evaluate_view(truth, ph, 45 * sign, scale=f, light=STUDIO_LIGHT),
                "wrong sign": evaluate_view(truth, ph, -45 * sign, scale=f, light=STUDIO_LIGHT),
                "yaw 30": evaluate_view(truth, ph, 30 * sign, scale=f, light=STUDIO_LIGHT),
                "fit": evaluate_three_quarter(face, ph, view),
                "fit, wrong sign": evaluate_view(
                    face, ph, -45 * sign, scale=photo_scale(face), light=photo_light(face, side)
                ),
            }
            row = []
            for case, cmp in got.items():
                vals = np.array([cmp.iou, 100 * cmp.outline, cmp.ncc])
                sums[case].append(vals)
                row.append(f"{vals[0]:8.3f} {vals[1]:6.2f}% {vals[2]:6.3f}")
            print(
                f"{seed:>4} {view.rsplit('_', 1)[-1]:>5} " + " ".join(f"{r:>24}" for r in row),
                flush=True,
            )
    means = {c: np.mean(v, axis=0) for c, v in sums.items()}
    print(" mean       " + " ".join(
        f"{m[0]:8.3f} {m[1]:6.2f}% {m[2]:6.3f}".rjust(24) for m in means.values()
    ))  # fmt: skip
    t, w, y = means["truth"], means["wrong sign"], means["yaw 30"]
    ok = t[0] > 0.99 and t[1] < 0.3 and t[2] > 0.95
    ok &= bool((w[0] < t[0] - 0.1) and (y[0] < t[0] - 0.1) and (w[1] > t[1] + 1))
    print("geometry check:", "passed" if ok else "FAILED")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
