"""The texture stage (SPEC §2): its time at 1350², seams and faithfulness.

* **Time**: :func:`facers.texture.apply_texture` on a fitted FRLL face (photos 1350 × 1350),
  the default atlas method (each texel from the photo that sees it best) against the paper's
  eye-corner mosaic (``method="mosaic"``: two side warps through the Rust kernel, the front
  crop, the multiresolution spline) on the same face in the same run, and their ratio.
  Median of several runs; target under 1 s. Also the atlas stage of a new process (nothing
  cached yet: the layout, the texel raster, the photos' silhouettes and bands), per step with
  CPU seconds beside the wall's (``steps_seconds``). (The spline alone against OpenCV's
  ``MultiBandBlender``: ``benches/bench_blend.py``.)
* **Texel raster**: the Rust kernel (``facers._core.texel_raster``: the renderer's coverage and
  the weights) against its numpy formulation (:func:`facers.texture.raster.reference_texel_raster`:
  a render's depth map, then numpy) on the generic head's layout at the size of a 1350² fit's
  texture, the same texels bit for bit (checked here).
* **Seams**: the report's ``seam_ratio`` at every join (blended / plain); target ≤ 1/3. On the
  synthetic subjects also the oracle's (the true mesh and cameras) and the no-jump floor
  (:func:`facers.texture.atlas_seam_floor`: the photos' own jumps between the same points over
  the plain join's): the ratio's denominator is the plain join's jump, which is mostly the
  skin's own variation between the two sample points when the de-lit photos agree, and no
  blend takes that variation out of the numerator (2026-12-24, seeds 3, 5, 7 with and without
  exposure: fitted 0.40–0.57, every join at or under its floor of 0.52–0.71; the oracle
  0.50–0.88).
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

import json
import statistics
import subprocess
import sys
from pathlib import Path

import facers
import numpy as np
from _harness import median_seconds, report
from facers.face import Face
from facers.fit import customize
from facers.fit.photos import load_photo
from facers.fit.truth import subject_keypoints
from facers.head import load_generic
from facers.projection import Projection, Similarity
from facers.texture import apply_texture, atlas_for, atlas_seam_floor, faithfulness
from facers.texture.atlas import texture_size
from facers.texture.compose import TEXELS_PER_PIXEL, _quantized, compose
from facers.texture.delight import shading_choice
from facers.texture.raster import reference_texel_raster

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


def _seam_floor(face: Face) -> dict[str, float]:
    """:func:`facers.texture.atlas_seam_floor` of ``face``'s texture as it was made (the
    automatic shading choice, composed again: the same texture bit for bit)."""
    photos, _, _ = shading_choice(face, None)
    return atlas_seam_floor(face, compose(face, photos))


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
            truth = apply_texture(oracle_face(sub))
            oracle = faithfulness(truth)
            seams = _fmt(face.report["texture"]["seam_ratio"])
            oracle_seams = _fmt(truth.report["texture"]["seam_ratio"])
            mode = face.report["texture"]["shading"]["mode"]
            mins.append(min(fit.values()))
            print(
                f"  seed {seed} exposure {'on ' if exposure else 'off'}: fit ({mode}) {_fmt(fit)} "
                f"| baked {_fmt(baked)} | oracle {_fmt(oracle)} | seams {seams} (oracle "
                f"{oracle_seams}; no-jump floor {_fmt(_seam_floor(face))})",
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


def raster_kernel(scale: float = 460.0) -> None:
    """The texel raster at the size of a face whose projection scale is ``scale`` (1350²
    FRLL fits: about 450-475 px per model unit)."""
    atlas = atlas_for(load_generic())
    w, h = texture_size(atlas, _quantized(scale * TEXELS_PER_PIXEL))
    uv = np.ascontiguousarray(atlas.uv, np.float32)
    uvt = atlas.uv_triangles.astype(np.uint32)
    got = facers._core.texel_raster(uv, uvt, w, h)
    want = reference_texel_raster(atlas, (w, h))
    same = all(
        np.array_equal(a, getattr(want, k))
        for a, k in zip(got, ("flat", "triangle", "rows", "bary"), strict=True)
    )
    rust = median_seconds(lambda: facers._core.texel_raster(uv, uvt, w, h), repeat=9)
    peer = median_seconds(lambda: reference_texel_raster(atlas, (w, h)), repeat=5, warmup=1)
    report(f"texel raster {w}x{h} ({len(want.flat)} texels, identical: {same})", rust,
           "numpy (render + weights)", peer)  # fmt: skip


#: A new process: fit (mesh only), then the atlas texture stage twice (new: nothing of the
#: texture cached; again: a re-texture of the same photos), wall seconds per step, CPU seconds
#: (all threads) of the whole.
_FRESH = """
import json, sys, time
from facers.face import Face
from facers.fit import Fit
from facers.texture.compose import compose
from facers.texture.delight import shading_choice
from facers.texture.measure import atlas_seam_ratios
d = sys.argv[1]
face = Fit(d + "/front.jpg", d + "/profile_left.jpg", d + "/profile_right.jpg",
           texture=False).run()
out = {}
for run in ("new", "again"):
    work = Face(face, face.photos, face.projection, face.report)
    c0, t0 = time.process_time(), time.perf_counter()
    photos, _, _ = shading_choice(work, None)
    t1 = time.perf_counter()
    done = compose(work, photos)
    t2 = time.perf_counter()
    atlas_seam_ratios(work, done)
    t3, c3 = time.perf_counter(), time.process_time()
    out[run] = {"shading": t1 - t0, **done.seconds, "seams": t3 - t2, "wall": t3 - t0,
                "cpu": c3 - c0}
print(json.dumps(out))
"""


def fresh_process(subject: Path, repeat: int = 3) -> None:
    """The texture stage as ``facers fit`` runs it: in a new process, after the mesh fit (its
    photo caches warm, the texture's not), and once more (a re-texture of the same photos).
    Medians of ``repeat`` processes."""
    runs = []
    for _ in range(repeat):
        got = subprocess.run([sys.executable, "-c", _FRESH, str(subject)], check=True,
                             capture_output=True, text=True)  # fmt: skip
        runs.append(json.loads(got.stdout.strip().splitlines()[-1]))
    for run in ("new", "again"):
        med = {k: statistics.median(r[run][k] for r in runs) for k in runs[0][run]}
        steps = " ".join(f"{k} {v:.3f}" for k, v in med.items() if k not in ("wall", "cpu"))
        print(
            f"texture stage, {subject.name}, {run} ({repeat} processes, medians): wall "
            f"{med['wall']:.3f} s, CPU {med['cpu']:.3f} s [target: wall < 1 s]; steps (wall "
            f"s): {steps}",
            flush=True,
        )


def main() -> None:
    default = Path(__file__).resolve().parents[2] / "shared/faces/frll"
    folder = Path(sys.argv[1]) if len(sys.argv) > 1 else default
    synthetic()
    raster_kernel()
    if folder.is_dir():
        subjects = sorted(p for p in folder.iterdir() if (p / "front.jpg").exists())
        if subjects:
            fresh_process(subjects[0])
        frll(folder)
    else:
        print(f"no FRLL folder at {folder}: skipped")


if __name__ == "__main__":
    main()
