"""The texture stage (SPEC §2): its time at 1350², seams and faithfulness.

* **Time**: :func:`facers.texture.apply_texture` on a fitted FRLL face (photos 1350 × 1350),
  the default atlas method (each texel from the photo that sees it best) against the paper's
  eye-corner mosaic (``method="mosaic"``: two side warps through the Rust kernel, the front
  crop, the multiresolution spline) on the same face in the same run, and their ratio.
  Median of several runs; target under 1 s. (The spline alone against OpenCV's
  ``MultiBandBlender``: ``benches/bench_blend.py``.)
* **Seams**: the report's ``seam_ratio`` at every join (blended / plain); target ≤ 1/3.
* **Faithfulness**: :func:`facers.texture.faithfulness`, PSNR of renders through each photo's
  camera with its light (:func:`facers.texture.photo_light`; unlit for a baked texture) against
  the photo: synthetic subjects (512², with and without per-view exposure) in the face region,
  with the automatic shading choice (de-lit), the baked mosaic, and the automatic choice with
  the ground-truth mesh and cameras (the "oracle": what is left there is not the fit's); FRLL
  subjects inside the fitted silhouette (and the face region). Target ≥ 25 dB per view for
  synthetic subjects.

Run: ``PYTHONPATH=python python3 benches/bench_texture.py [FRLL_FOLDER]`` (default
``../shared/faces/frll``).
"""

from __future__ import annotations

import statistics
import sys
from pathlib import Path

import facers
import numpy as np
from _harness import median_seconds
from facers.face import Face
from facers.fit import customize
from facers.fit.photos import load_photo
from facers.fit.truth import subject_keypoints
from facers.projection import Projection, Similarity
from facers.texture import apply_texture, faithfulness

SEEDS = (3, 5, 7)
SYNTH_SIZE = 512
VIEWS = ("front", "left", "right")


def _fmt(d: dict[str, float]) -> str:
    return " ".join(f"{k} {v:5.2f}" for k, v in d.items())


def oracle_face(sub: facers.SyntheticSubject) -> Face:
    """The subject's true mesh and rig with its true cameras as the projection."""
    cols, rows = {}, {}
    for view in VIEWS:
        cols[view], rows[view] = sub.cameras[view].project(np.zeros((1, 3)))[0]
    ident = Similarity(1.0, 0.0, 0.0)
    proj = Projection(
        scale=sub.cameras["front"].focal, cols=cols, rows=rows,
        transforms=dict.fromkeys(VIEWS, ident),
    )  # fmt: skip
    return Face(sub.head, {v: sub.photo(v) for v in VIEWS}, proj, {})


def synthetic() -> None:
    print(f"synthetic subjects at {SYNTH_SIZE}² — PSNR (dB) in the face region; seam ratios")
    mins: list[float] = []
    for exposure in (False, True):
        for seed in SEEDS:
            sub = facers.synthetic_subject(seed, size=SYNTH_SIZE, exposure=exposure)
            face = apply_texture(
                customize(
                    sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
                )
            )
            fit = faithfulness(face)
            baked = faithfulness(apply_texture(face, delight=False))
            apply_texture(face)
            oracle = faithfulness(apply_texture(oracle_face(sub)))
            seams = _fmt(face.report["texture"]["seam_ratio"])
            mode = face.report["texture"]["shading"]["mode"]
            mins.append(min(fit.values()))
            print(
                f"  seed {seed} exposure {'on ' if exposure else 'off'}: fit ({mode}) {_fmt(fit)} "
                f"| baked {_fmt(baked)} | oracle {_fmt(oracle)} | seams {seams}",
                flush=True,
            )
    print(f"  median over subjects of the worst view: {statistics.median(mins):.1f} dB")


def frll(folder: Path) -> None:
    subjects = sorted(p for p in folder.iterdir() if (p / "front.jpg").exists())
    print(f"FRLL ({len(subjects)} subjects, {folder}) — PSNR (dB); seam ratios; stage time")
    times: list[float] = []
    ratios: list[float] = []
    rows: dict[str, list[float]] = {v: [] for v in VIEWS}
    for d in subjects:
        photos = {
            "front": load_photo(d / "front.jpg", "front"),
            "left": load_photo(d / "profile_left.jpg", "left"),
            "right": load_photo(d / "profile_right.jpg", "right"),
        }
        face = customize(photos["front"], photos["left"], photos["right"], texture=False)
        sec = {}
        for method in ("mosaic", "atlas"):

            def stage(face: Face = face, method: str = method) -> None:
                apply_texture(face, method=method)

            sec[method] = median_seconds(stage, repeat=5, warmup=1)
        times.append(sec["atlas"])
        ratios.append(sec["atlas"] / sec["mosaic"])
        sil = faithfulness(face, "silhouette")
        reg = faithfulness(face, "face")
        for v in VIEWS:
            rows[v].append(sil[v])
        seams = _fmt(face.report["texture"]["seam_ratio"])
        mode = face.report["texture"]["shading"]["mode"]
        h, w = face.photos["front"].shape[:2]
        print(
            f"  {d.name} ({w}x{h}, {mode}): silhouette {_fmt(sil)} | face region {_fmt(reg)} | "
            f"seams {seams} | atlas {sec['atlas'] * 1e3:.0f} ms, mosaic "
            f"{sec['mosaic'] * 1e3:.0f} ms",
            flush=True,
        )
    med = {v: statistics.median(x) for v, x in rows.items()}
    print(f"  medians: silhouette {_fmt(med)}")
    print(
        f"texture stage (apply_texture, atlas) at 1350²: median "
        f"{statistics.median(times) * 1e3:.0f} ms [target: < 1000 ms]; atlas / mosaic time: "
        f"{statistics.median(ratios):.2f}"
    )


def main() -> None:
    default = Path(__file__).resolve().parents[2] / "shared/faces/frll"
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    synthetic()
    if folder.is_dir():
        frll(folder)
    else:
        print(f"no FRLL folder at {folder}: skipped")


if __name__ == "__main__":
    main()
