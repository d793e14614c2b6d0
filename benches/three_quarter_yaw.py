"""How far from 45° the studio's three-quarter photos are (issue 17's novel views), measured
without the fitted head's shape: why ``benches/eval_novel_view.py`` keeps a fixed yaw.

Per subject and three-quarter photo, the yaw from the two pupils' separation: at a turn by θ
about the vertical the pupils (about level and at one depth) lie ``IOD · cos θ`` apart in an
orthographic view. ``IOD`` comes from the front photo's pupils
(:func:`facers.fit.front_keypoints` finds them) over its pixels per model unit, the three-quarter
photo's scale is the profiles' (:func:`facers.evaluate.photo_scale`: same camera, same
distance). The three-quarter pupils are searched where the fitted face, placed at 45° by the
evaluation's own alignment, shows its eyes: the near one within a quarter IOD, the far one on the
nose's side of it at 20–70° worth of separation, each the darkest iris-sized spot darker than
the skin to its left, right and below (no preference for the window's centre, which would pull
every estimate towards 45°). ``--sweep`` also renders each view at 30 … 54° and gives the yaw of
the best silhouette IoU (a diagnostic that a head's shape errors move too: never the measure).

Run: ``PYTHONPATH=python python3 benches/three_quarter_yaw.py ../shared/faces/frll50 --fits DIR
[--subjects 001,045] [--sweep]`` with the untextured fits ``eval_novel_view.py --fits DIR`` keeps.

Measured 2026-12-24 (08:12–08:49, loaded machine) with the untextured fits of main da5e3bf
(``--fits /tmp/s3/fits --crops …``): over all 100 three-quarter photos of FRLL-50 a mean of
45.2° (median 44.7°, standard deviation 8.5°, 24–70°). On the crops 17 are visibly wrong (the
far pupil in a lash line or on the nose, both marks on one eye: 039, 082, 096 R, 099, 135 L,
061, dark or hooded eyes mostly); the 83 others give a mean of 43.2° (median 44.0°, standard
deviation 5.3°, 25–54°, 10th–90th percentile 38–49°): lowest 020 R 25°, 045 L 26°, 020 L 29°,
018 L 32°, 003 L 33°; highest 104 R 54°, 067 L 52°. With ``--sweep`` on 15 subjects (30 views)
the IoU-best yaw averaged 42.8° and correlates with the pupils' at r = 0.35 only (020: pupils
25–29°, silhouettes best at 42°; 045 L: 26° and 33°); the IoU there is 0.906 against 0.876 at
45°. So the photos are at 45° on average, to within a degree or two, and a fixed 45° is an
unbiased camera; single photos lie some 5° either side, but neither estimate is sure enough
per photo to serve as its camera.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from facers.evaluate import evaluate_three_quarter, photo_scale
from facers.fit.front_keypoints import _find_eyes
from facers.fit.photos import Photo, load_photo
from facers.texture import apply_texture

SWEEP = (30, 33, 36, 39, 42, 45, 48, 51, 54)


def iris(
    gray: np.ndarray, box: tuple[float, float, float, float], radius: float
) -> tuple[float, float]:
    """The darkest spot of about ``radius`` in ``box`` (x0, x1, y0, y1) darker than the
    grey levels 1.8 radii to its left, right and below."""
    h, w = gray.shape
    x0, x1, y0, y1 = (round(v) for v in box)
    k = max(1, round(1.8 * radius))
    a0, a1 = max(0, x0 - k), min(w, x1 + k)
    b0, b1 = max(0, y0), min(h, y1 + k)
    roi = cv2.GaussianBlur(gray[b0:b1, a0:a1], (0, 0), 0.5 * radius)
    side = np.full_like(roi, np.inf)
    side[:, k:-k] = np.minimum(roi[:, : -2 * k], roi[:, 2 * k :])
    below = np.full_like(roi, np.inf)
    below[:-k] = roi[k:]
    d = roi - np.minimum(side, below)
    keep = np.zeros_like(d, bool)
    keep[max(0, y0 - b0) : max(0, y1 - b0), max(0, x0 - a0) : max(0, x1 - a0)] = True
    d[~keep] = np.inf
    i, j = np.unravel_index(int(np.argmin(d)), d.shape)
    return float(a0 + j), float(b0 + i)


def pupil_yaw(face: facers.Face, photo: np.ndarray, view: str, front: np.ndarray) -> dict[str, Any]:
    """The yaw (degrees) a three-quarter photo's pupils give, and the pupils themselves."""
    fp = _find_eyes(Photo.of(front))[2]
    if len(fp) != 2:
        return {"yaw": math.nan}
    iod = math.dist(fp[0], fp[1]) / photo_scale(face, ("front",)) * photo_scale(face)
    c = evaluate_three_quarter(face, photo, "three_quarter_" + view)
    v, lm = np.asarray(face.vertices), face.landmarks
    eyes = {s: c.camera.project(((v[lm["eye_inner_" + s]] + v[lm["eye_outer_" + s]]) / 2)[None])[0]
            for s in "LR"}  # fmt: skip
    nose = c.camera.project(v[lm["nose_tip"]][None])[0][0]
    near = max("LR", key=lambda s: abs(eyes[s][0] - nose))
    far = "R" if near == "L" else "L"
    gray = cv2.cvtColor(photo, cv2.COLOR_RGB2GRAY).astype(np.float32)
    r = 0.09 * iod
    nx, ny = eyes[near]
    a = iris(gray, (nx - 0.25 * iod, nx + 0.25 * iod, ny - 0.15 * iod, ny + 0.15 * iod), r)
    toward = math.copysign(1.0, eyes[far][0] - eyes[near][0])
    ends = sorted(a[0] + toward * iod * math.cos(math.radians(t)) for t in (70, 20))
    b = iris(gray, (ends[0], ends[1], a[1] - 0.12 * iod, a[1] + 0.12 * iod), 0.8 * r)
    sep = math.dist(a, b)
    return {"yaw": math.degrees(math.acos(min(1.0, sep / iod))), "iou45": c.iou,
            "near": a, "far": b, "iod_px": iod}  # fmt: skip


def _crop(photo: np.ndarray, got: dict[str, Any], label: str) -> np.ndarray:
    """The eyes' part of ``photo`` with the near (green) and far (red) pupils marked."""
    t = photo.copy()
    r = round(0.09 * got["iod_px"])
    for p, colour in ((got["near"], (0, 200, 0)), (got["far"], (230, 0, 0))):
        cv2.circle(t, (round(p[0]), round(p[1])), r, colour, 3)
    cx, cy = round((got["near"][0] + got["far"][0]) / 2), round(got["near"][1])
    h = round(1.2 * got["iod_px"])
    t = t[max(0, cy - h // 2) : cy + h // 2, max(0, cx - h) : cx + h]
    t = np.asarray(cv2.resize(t, (480, 240), interpolation=cv2.INTER_AREA))
    cv2.putText(t, label, (6, 24), cv2.FONT_HERSHEY_SIMPLEX, 0.7, (0, 0, 230), 2)
    return t


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--fits", type=Path, required=True, help="untextured fits DIR/<subject>.face")
    ap.add_argument("--subjects", help="comma-separated folder names (default: all with a fit)")
    ap.add_argument("--sweep", action="store_true", help="also the IoU-best yaw of 30 … 54°")
    ap.add_argument("--out", type=Path, help="write the figures as JSON here")
    ap.add_argument("--crops", type=Path, help="write the eyes' crops, pupils marked, as a PNG")
    args = ap.parse_args()
    names = args.subjects.split(",") if args.subjects else sorted(
        p.stem for p in args.fits.glob("*.face") if (args.folder / p.stem).is_dir()
    )  # fmt: skip
    rows: list[dict[str, Any]] = []
    crops: list[np.ndarray] = []
    for name in names:
        face = apply_texture(facers.load(args.fits / f"{name}.face"))
        front = load_photo(args.folder / name / "front.jpg")
        for view in ("left", "right"):
            photo = load_photo(args.folder / name / f"three_quarter_{view}.jpg")
            got = pupil_yaw(face, photo, view, front)
            row = {"subject": name, "view": view, **got}
            iou45 = got.get("iou45", math.nan)
            line = f"{name} {view:5s} pupils {got['yaw']:5.1f}°  IoU at 45° {iou45:.3f}"
            if args.sweep:
                ious = [evaluate_three_quarter(face, photo, "three_quarter_" + view, yaw=y).iou
                        for y in SWEEP]  # fmt: skip
                row["iou_best_yaw"] = SWEEP[int(np.argmax(ious))]
                row["iou_best"] = max(ious)
                line += f"  IoU-best yaw {row['iou_best_yaw']}° ({row['iou_best']:.3f})"
            print(line, flush=True)
            rows.append(row)
            if args.crops and "near" in got:
                crops.append(_crop(photo, got, f"{name} {view[0].upper()} {got['yaw']:.0f}"))
    y = np.array([r["yaw"] for r in rows], float)
    y = y[np.isfinite(y)]
    if len(y):
        print(f"{len(y)} photos: mean {y.mean():.1f}°, median {np.median(y):.1f}°, "
              f"sd {y.std():.1f}°, range {y.min():.0f}–{y.max():.0f}°")  # fmt: skip
    if args.sweep and len(rows) > 2:
        p = np.array([r["yaw"] for r in rows])
        q = np.array([r["iou_best_yaw"] for r in rows], float)
        ok = np.isfinite(p)
        print(f"IoU-best yaw: mean {q.mean():.1f}°; correlation with the pupils' "
              f"r = {np.corrcoef(p[ok], q[ok])[0, 1]:.2f}; IoU at it "
              f"{np.mean([r['iou_best'] for r in rows]):.3f}, at 45° "
              f"{np.mean([r['iou45'] for r in rows]):.3f}")  # fmt: skip
    if args.crops and crops:
        crops += [np.zeros_like(crops[0])] * (-len(crops) % 5)
        sheet = np.vstack([np.hstack(crops[i : i + 5]) for i in range(0, len(crops), 5)])
        cv2.imwrite(str(args.crops), cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if args.out:
        args.out.write_text(json.dumps(rows, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
