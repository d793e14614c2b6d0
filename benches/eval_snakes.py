"""The paper's snakes (§1.3.1) on real faces: each feature line's snake on its own, and chosen
combinations, against the fit without snakes, on FRLL-50's people (issue 17, item 6).

For every sub-folder of FOLDER (default ``../shared/faces/frll50``) holding the three inputs,
``front.tem`` and the two three-quarter photos, the fit runs with automatic keypoints (the
default detector) once per configuration — a :class:`facers.fit.Fit` re-run from its
constraints stage, so detection, normalization, pose and alignment are shared — and each fitted
face is measured:

* ``landmarks``: the fitted eye corners, mouth corners, subnasale and chin projected into the
  front photo against ``front.tem``, mean % of the inter-pupil distance
  (``benches/eval_frll_fit.py``); also per group (``eyes``: the four eye corners, ``mouth``,
  ``nose``, ``chin``);
* ``profile``: the profile line against each side photo's silhouette, brows to chin, mean % of
  the head height over both profiles (row-wise, ``eval_frll_fit.profile_error``), and
  ``nearest`` (to the nearest outline point);
* ``iou`` and ``outline``: the novel views (:func:`facers.evaluate.evaluate_view` at ±45°
  against the three-quarter photos, means of both views): the fit is textured once per subject
  (the configuration without snakes) and every configuration's mesh is rendered with that
  texture (the texture coordinates are per vertex, so it follows the mesh; the feature
  alignment needs a texture), which measures the geometry without texturing every fit.

With ``--models DIR`` the front keypoints are cross-validated: person i (sorted) is detected
by the fold model of ``benches/eval_landmarks.py`` trained without them (``DIR/fold<f>of<K>.npz``,
trained and kept there when missing); the shipped model was trained on every person of
FRLL-50, so without it the landmark figure is in-sample (the keypoints, which pin the
landmarks at λ 0.03, are near the hand-placed points and a snake can only move them away).

A configuration is ``NAME=LINE+LINE`` (``none=`` for no snakes); the default set is each
front contour and the profile on its own. ``--out FILE`` keeps every subject's figures as
JSON lines and skips subjects and configurations already there (``--summary`` prints the table
from it without fitting). The table gives the means over every subject, over the odd and even
positions in sorted order (choose on one half, confirm on the other) and the worst five per
figure; a failed fit is counted and named.

Measured 2026-12-23 (the commands below; ``facers.fit.constraints.SNAKE_LINES`` has every
figure): each line alone on the odd positions chose the eyes (lids 2.61 → 1.92 % IOD on 12
people, nothing worse), the other lines each made a figure worse (the mouth and the nose wings
the lips, the profile the profile line and the IoU); over all 50, none → eyes: lids 2.86 →
2.13 % IOD (44 of 50 better; odd half 23 of 25, even half 21 of 25), landmarks 2.35 → 2.31,
lips 2.93 → 2.86, profile 1.82 → 1.81 %, IoU 0.778 → 0.778, outline 5.21 → 5.14 % at the
fixed registration; re-aligned, 0.778 → 0.774 and 5.21 → 5.41 %, all of it one view whose
alignment flipped (067 right: registered 73 px lower with a mesh whose figures at the fixed
registration are the same or better). Worst five (eyes): landmarks 099 4.3, 092 3.6, 005 3.6,
003 3.6, 017 3.4 % IOD; profile 096 3.0, 044 2.7, 069 2.6, 061 2.6, 092 2.5 %; IoU 021 0.38,
013 0.45, 096 0.48, 087 0.59, 104 0.59; outline (re-aligned) 021 68, 096 26, 067 15, 045 7.6,
082 6.5 % (021 right: the evaluation's alignment puts the render beside the head, whose
photo silhouette runs into a white T-shirt; the same with and without snakes). A subject
took about 25 s of CPU for two configurations (busy machine, rough).

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/eval_snakes.py ../shared/faces/frll50 --out /tmp/snakes.jsonl
    ... --half odd --models /tmp/folds        # each line alone, cross-validated keypoints
    ... --config none= --config eyes=eye_L+eye_R --config eyes@eq1=eye_L+eye_R
    ... --summary --out /tmp/snakes.jsonl
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
import warnings
from pathlib import Path
from typing import Any

import facers
import numpy as np
from eval_frll_fit import fold_detectors, profile_error
from eval_keypoints import PUPILS, TEM_INDEX, read_tem
from facers.evaluate import THREE_QUARTER_VIEWS, THREE_QUARTER_YAW, evaluate_view, photo_scale
from facers.evaluate.metrics import far_side_outline, silhouette_iou
from facers.fit import Fit
from facers.fit.keypoints import FRONT_LANDMARKS
from facers.fit.photos import load_photo
from facers.render import render
from facers.texture import apply_texture, photo_light

EYES = ("eye_inner_L", "eye_outer_L", "eye_inner_R", "eye_outer_R")
INPUTS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")
NEEDED = (*INPUTS, "front.tem", *(f"{v}.jpg" for v in THREE_QUARTER_VIEWS))

#: Each line where it is a contour (issue 17, item 6), on its own.
DEFAULT_CONFIGS = {
    "none": (),
    "eyes": ("eye_L", "eye_R"),
    "mouth": ("mouth",),
    "nose_wing": ("nose_wing",),
    "brows": ("brow_L", "brow_R"),
    "profile": ("side_contour",),
}

#: Configurations whose name ends in this run with ``snake_anchors=False`` (the snakes start at
#: eq. 1's projection, as before the anchors).
UNANCHORED = "@eq1"

#: Landmark groups of the ``landmarks`` figure.
GROUPS = {
    "eyes": ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer"),
    "mouth": ("right_mouth", "left_mouth"),
    "nose": ("nose_tip",),
    "chin": ("chin",),
}

#: The template's points on each line's contour (FRL's 189-point ``front.tem``): the eyes' lid
#: margins corner to corner, the lips' outer outline.
CONTOURS = {
    "eye_R": (18, 19, 20, 21, 22, 30, 29, 28),
    "eye_L": (23, 24, 25, 26, 27, 33, 32, 31),
    "mouth": (87, 88, 89, 90, 91, 92, 93, 108, 107, 106, 105, 104),
}

#: The figures of the table: key → (heading, scale, larger is better).
FIGURES = {
    "landmarks": ("lm %IOD", 100.0, False),
    "eyes": ("eyes", 100.0, False),
    "mouth": ("mouth", 100.0, False),
    "nose": ("nose", 100.0, False),
    "c_eyes": ("c_eyes", 100.0, False),
    "c_mouth": ("c_mouth", 100.0, False),
    "profile": ("prof %hh", 100.0, False),
    "nearest": ("nearest", 100.0, False),
    "iou": ("IoU", 1.0, True),
    "outline": ("outl %hh", 100.0, False),
    "iou_fixed": ("IoU fix", 1.0, True),
    "outline_fixed": ("outl fix", 100.0, False),
}


def contour_error(face: facers.Face, line: str, tem: np.ndarray) -> float:
    """Mean distance (pixels) from the template's points on ``line``'s contour
    (:data:`CONTOURS`) to the fitted line projected into the front photo (a closed polyline)."""
    pts = face.project("front", np.asarray(face.vertices, np.float64)[face.feature_lines[line]])
    a, b = pts, np.roll(pts, -1, axis=0)
    ab = b - a
    q = tem[list(CONTOURS[line])]
    t = np.einsum("qsk,sk->qs", q[:, None] - a[None], ab) / np.maximum((ab**2).sum(1), 1e-12)
    near = a[None] + np.clip(t, 0, 1)[..., None] * ab[None]
    return float(np.linalg.norm(q[:, None] - near, axis=2).min(axis=1).mean())


def fixed_view(face: facers.Face, photo_mask: np.ndarray, camera: Any, side: int) -> tuple[
        float, float]:  # fmt: skip
    """IoU and far-side outline of ``face`` rendered through ``camera`` (the configuration
    without snakes' aligned camera): the geometry's change at the same registration."""
    v = np.asarray(face.vertices, np.float64)
    _, depth = render(face, camera=camera, return_depth=True)
    mask = np.isfinite(depth)
    lm = face.landmarks
    eye = float(np.mean(camera.project(v[[lm[k] for k in EYES]])[:, 1]))
    top, chin = camera.project(v[[lm["head_top"], lm["chin"]]])[:, 1]
    iou = silhouette_iou(mask, photo_mask, (0, chin))
    dist, _ = far_side_outline(mask, photo_mask, (eye, chin), side)
    return iou, dist / (chin - top)


def measure(
    face: facers.Face, folder: Path, textured: facers.Face, cameras: dict[str, Any]
) -> dict[str, float]:
    """The figures of one fitted face (module docstring); ``textured`` lends its texture,
    ``cameras`` (view → camera, filled when empty) fix the registration of ``*_fixed``."""
    tem = read_tem(folder / "front.tem")
    iod = float(np.linalg.norm(tem[PUPILS[0]] - tem[PUPILS[1]]))
    names = list(TEM_INDEX)
    v = np.asarray(face.vertices, np.float64)
    got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in names]])
    err = dict(zip(names, np.linalg.norm(got - tem[[TEM_INDEX[n] for n in names]], axis=1) / iod,
                   strict=True))  # fmt: skip
    out: dict[str, float] = {"landmarks": float(np.mean(list(err.values())))}
    for group, members in GROUPS.items():
        out[group] = float(np.mean([err[m] for m in members]))
    for key, lines in (("c_eyes", ("eye_L", "eye_R")), ("c_mouth", ("mouth",))):
        out[key] = float(np.mean([contour_error(face, line, tem) for line in lines])) / iod
    sides = [(view, load_photo(folder / f"profile_{view}.jpg", view)) for view in ("left", "right")]
    out["profile"] = float(np.nanmean([profile_error(face, vw, ph) for vw, ph in sides]))
    out["nearest"] = float(np.nanmean([profile_error(face, vw, ph, True) for vw, ph in sides]))
    face.texture, face.uv, face.uv_triangles = textured.texture, textured.uv, textured.uv_triangles
    scale = photo_scale(face)
    got: dict[str, list[float]] = {"iou": [], "outline": [], "iou_fixed": [], "outline_fixed": []}
    for view, (sign, side) in THREE_QUARTER_VIEWS.items():
        photo = load_photo(folder / f"{view}.jpg", view)
        cmp = evaluate_view(
            face, photo, sign * THREE_QUARTER_YAW, scale=scale, light=photo_light(face, side)
        )
        got["iou"].append(cmp.iou)
        got["outline"].append(cmp.outline)
        cameras.setdefault(view, cmp.camera)
        iou, outline = fixed_view(face, cmp.photo_mask, cameras[view], -1 if sign > 0 else 1)
        got["iou_fixed"].append(iou)
        got["outline_fixed"].append(outline)
    out.update({k: float(np.mean(v)) for k, v in got.items()})
    return out


def evaluate_subject(
    folder: Path, configs: dict[str, tuple[str, ...]], done: set[str], detector: Any = None
) -> list[dict[str, Any]]:
    """One subject's figures per configuration not in ``done`` (a failure is a row too)."""
    rows: list[dict[str, Any]] = []
    chosen = {} if detector is None else {"detector": detector}
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            fit = Fit(*(folder / f for f in INPUTS), texture=False, snake_lines=(), **chosen)
            base = fit.run()
        textured = apply_texture(base)
    except facers.FacersError as exc:
        return [{"subject": folder.name, "config": c, "error": f"{type(exc).__name__}: {exc}"}
                for c in configs if c not in done]  # fmt: skip
    said = [str(w.message) for w in caught]
    cameras: dict[str, Any] = {}  # the registration of the fit without snakes
    try:
        plain = measure(textured, folder, textured, cameras)
    except facers.FacersError as exc:
        return [{"subject": folder.name, "config": c, "error": f"{type(exc).__name__}: {exc}"}
                for c in configs if c not in done]  # fmt: skip
    for name, lines in configs.items():
        if name in done:
            continue
        row: dict[str, Any] = {"subject": folder.name, "config": name, "lines": list(lines)}
        try:
            t0 = time.process_time()
            fit.set_options(snake_lines=lines, snake_anchors=not name.endswith(UNANCHORED))
            face = fit.run()
            row["cpu_s"] = round(time.process_time() - t0, 2)
            snakes = face.report.get("lines", {})
            row["snakes"] = snakes if isinstance(snakes, dict) else {}
            # without snakes the fit is the one measured for the registration
            row.update(plain if not lines else measure(face, folder, textured, cameras))
        except facers.FacersError as exc:
            row["error"] = f"{type(exc).__name__}: {exc}"
        row["warnings"] = said
        rows.append(row)
    return rows


def _mean(values: list[float]) -> float:
    good = [v for v in values if math.isfinite(v)]
    return float(np.mean(good)) if good else math.nan


def summary(
    rows: list[dict[str, Any]], configs: list[str], order: list[str], worst: int = 5
) -> str:
    """The table (module docstring) of ``rows``, configurations in ``configs``' order; the
    halves are the odd and even positions in ``order`` (every subject of the folder)."""
    subjects = sorted({r["subject"] for r in rows})
    odd = set(order[0::2]) & set(subjects)  # positions 1, 3, 5, ... counting from 1
    by = {(r["subject"], r["config"]): r for r in rows}
    out = []
    head = f"{'config':<22}{'n':>4}{'fail':>5}  " + "  ".join(f"{h:>9}" for h, _, _ in
                                                             FIGURES.values())  # fmt: skip
    for label, subset in (("all", set(subjects)), ("odd", odd), ("even", set(subjects) - odd)):
        out.append(f"-- {label} ({len(subset)} subjects)")
        out.append(head)
        for c in configs:
            got = [by[(s, c)] for s in sorted(subset) if (s, c) in by]
            good = [r for r in got if "error" not in r]
            cells = []
            for key, (_, scale, _) in FIGURES.items():
                cells.append(f"{scale * _mean([r[key] for r in good]):9.3f}")
            out.append(f"{c:<22}{len(good):>4}{len(got) - len(good):>5}  " + "  ".join(cells))
    if "none" in configs:
        out.append("-- against none, per subject: median difference (better / worse subjects)")
        out.append(f"{'config':<22}{'n':>4}  " + "  ".join(f"{h:>13}" for h, _, _ in
                                                     FIGURES.values()))  # fmt: skip
        for label, subset in (("all", set(subjects)), ("odd", odd),
                              ("even", set(subjects) - odd)):  # fmt: skip
            for c in configs:
                if c == "none":
                    continue
                pairs = [(by[(s, c)], by[(s, "none")]) for s in sorted(subset)
                         if (s, c) in by and (s, "none") in by and "error" not in by[(s, c)]
                         and "error" not in by[(s, "none")]]  # fmt: skip
                cells = []
                for key, (_, scale, larger) in FIGURES.items():
                    d = np.array([a[key] - b[key] for a, b in pairs], np.float64)
                    d = d[np.isfinite(d)]
                    if len(d) == 0:
                        cells.append(f"{'n/a':>13}")
                        continue
                    better = int((d > 0).sum() if larger else (d < 0).sum())
                    worse = int((d < 0).sum() if larger else (d > 0).sum())
                    cells.append(f"{scale * float(np.median(d)):+7.3f} {better:>2}/{worse:<2}")
                out.append(f"{label + ' ' + c:<22}{len(pairs):>4}  " + "  ".join(cells))
    out.append(f"-- worst {worst} per figure (all subjects)")
    for c in configs:
        good = [by[(s, c)] for s in subjects if (s, c) in by and "error" not in by[(s, c)]]
        for key in ("landmarks", "profile", "iou", "outline"):
            _, scale, larger = FIGURES[key]
            ranked = sorted(good, key=lambda r: r[key], reverse=not larger)[:worst]
            text = ", ".join(f"{r['subject']} {scale * r[key]:.2f}" for r in ranked)
            out.append(f"{c:<22}{key:<10} {text}")
        failed = [s for s in subjects if (s, c) in by and "error" in by[(s, c)]]
        if failed:
            out.append(f"{c:<22}failed     {', '.join(failed)}")
    return "\n".join(out)


def _config(text: str) -> tuple[str, tuple[str, ...]]:
    if "=" not in text:
        raise SystemExit(f"--config: expected NAME=LINE+LINE, got {text!r}")
    name, lines = text.split("=", 1)
    return name.strip(), tuple(x for x in lines.split("+") if x)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "folder", nargs="?",
        default=str(Path(__file__).resolve().parents[2] / "shared/faces/frll50"),
    )  # fmt: skip
    ap.add_argument("--subjects", help="comma-separated folder names (default: all)")
    ap.add_argument(
        "--config", action="append", default=[], metavar="NAME=LINES",
        help="a configuration, e.g. eyes=eye_L+eye_R or none= (default: each line alone)",
    )  # fmt: skip
    ap.add_argument("--out", help="JSON lines file of every figure (resumed when it exists)")
    ap.add_argument("--summary", action="store_true", help="only print the table of --out")
    ap.add_argument("--half", choices=("odd", "even"), help="only the odd or even positions")
    ap.add_argument("--models", help="cross-validated front keypoints: fold models kept here")
    ap.add_argument("--folds", type=int, default=5, help="folds of --models (default 5)")
    args = ap.parse_args()
    configs = dict(_config(c) for c in args.config) if args.config else dict(DEFAULT_CONFIGS)
    out = Path(args.out) if args.out else None
    rows: list[dict[str, Any]] = []
    if out is not None and out.is_file():
        rows = [json.loads(line) for line in out.read_text().splitlines() if line.strip()]
    root = Path(args.folder)
    every = sorted(p for p in root.iterdir() if all((p / f).is_file() for f in NEEDED))
    order = [p.name for p in every]
    if not args.summary:
        subjects = every
        if args.subjects:
            wanted = set(args.subjects.split(","))
            subjects = [p for p in subjects if p.name in wanted]
        if args.half:
            subjects = [p for p in subjects if order.index(p.name) % 2 == (args.half == "even")]
        if not subjects:
            print(f"no subjects with {', '.join(NEEDED)} under {root}", file=sys.stderr)
            return 2
        detectors = fold_detectors(root, args.models, args.folds) if args.models else {}
        for folder in subjects:
            done = {r["config"] for r in rows if r["subject"] == folder.name}
            if set(configs) <= done:
                continue
            new = evaluate_subject(folder, configs, done, detectors.get(folder.name))
            for r in new:
                figs = " ".join(f"{k} {r[k]:.4f}" for k in FIGURES if k in r)
                print(f"{r['subject']} {r['config']:<14} {r.get('error', figs)}", flush=True)
            rows.extend(new)
            if out is not None and new:
                with out.open("a") as fh:
                    fh.writelines(json.dumps(r) + "\n" for r in new)
    seen = sorted({r["config"] for r in rows})
    names = list(configs) if args.config or not args.summary else seen
    print(summary([r for r in rows if r["config"] in names], names, order))
    return 0


if __name__ == "__main__":
    sys.exit(main())
