"""What the three input photos support of the silhouette at ±45° (issue 18: the hair behind the
ear and the neck), against what the fit renders there.

For every fitted subject (``--fits DIR`` of ``benches/eval_novel_view.py``, its
``novel_view.json`` for the placements) and each three-quarter view, the **visual hull** of the
three input silhouettes (the fit's cameras are orthographic and axis-aligned: at each model
height its slice is the front silhouette's columns × the profiles' depths, both profiles'
intersected) is drawn through the evaluation's camera at the evaluation's placement, and the
IoU lost (:func:`facers.evaluate.silhouette_losses`' regions: rows crown / top / face ×
columns front / ear / back × whose pixels) is split:

* ``photo``: the three-quarter photo's silhouette beyond the render, ``in`` the visual hull (a
  shape consistent with the inputs could cover it) or ``out`` of it (no silhouette-consistent
  shape could: the subject moved, the segmentation, the placement);
* ``render``: the render beyond the photo, ``in`` the hull or ``out`` of it (out: the fitted
  skull or hair beyond what the inputs allow);
* ``inputs`` (:func:`input_coverage`): in the input profile of the view's side, the photo's
  silhouette behind the ears' plane that the fitted head leaves uncovered (``miss``) and the
  head beyond it (``over``): whether the fit uses the profile's silhouette there fully.

The visual hull is a superset of any head consistent with the three silhouettes, so ``photo in``
is the most a change of the fit's shape could gain; it is not the shape to build (its box-like
diagonals lie beyond every head). Ground truth only: nothing here feeds a fit.

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/hair_regions.py ../shared/faces/frll50 \\
        --fits /tmp/final/fits --novel /tmp/final/nv/novel_view.json --subjects 014,135 \\
        --images /tmp/hr
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from facers.evaluate import (
    LOSS_COLUMNS,
    LOSS_ROWS,
    THREE_QUARTER_VIEWS,
    photo_scale,
    photo_silhouette,
    render_novel,
)
from facers.evaluate.align import _place
from facers.evaluate.camera import Camera
from facers.evaluate.view import _shown_ear
from facers.fit.photos import load_photo


def _runs(line: np.ndarray) -> list[tuple[int, int]]:
    """The foreground runs (first, last) of a 1-D bool array."""
    d = np.diff(np.concatenate([[0], line.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1, strict=True))


def visual_hull_mask(face: Any, camera: Any, shape: tuple[int, int]) -> np.ndarray:
    """The visual hull of ``face``'s three input silhouettes drawn through ``camera``
    (orthographic, no pitch) into an image of ``shape``."""
    proj = face.projection
    sil = {v: photo_silhouette(face.photos[v]) for v in ("front", "left", "right")}
    s = proj.scale
    o = camera.project(np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0],
                                 [0.0, 0.0, 1.0]]))  # fmt: skip
    c0, gx, gz = o[0, 0], o[1, 0] - o[0, 0], o[3, 0] - o[0, 0]
    r0, gy = o[0, 1], o[2, 1] - o[0, 1]
    out = np.zeros(shape, bool)
    h = sil["front"].shape[0]
    for row in range(shape[0]):
        y = (row - r0) / gy
        rf = round(proj.rows["front"] - s * y)
        rl = round(proj.rows["left"] - s * y)
        rr = round(proj.rows["right"] - s * y)
        if not (0 <= rf < h and 0 <= rl < h and 0 <= rr < h):
            continue
        xs = [((a - proj.cols["front"]) / s, (b + 1 - proj.cols["front"]) / s)
              for a, b in _runs(sil["front"][rf])]  # fmt: skip
        # left: col = cols - s z; right: col = cols + s z
        zgrid = np.arange(-2.0, 2.0, 0.5 / s)
        cl = np.rint(proj.cols["left"] - s * zgrid).astype(int)
        cr = np.rint(proj.cols["right"] + s * zgrid).astype(int)
        w = sil["left"].shape[1]
        okl = (cl >= 0) & (cl < w)
        okr = (cr >= 0) & (cr < sil["right"].shape[1])
        zin = np.zeros(len(zgrid), bool)
        zin[okl & okr] = sil["left"][rl, cl[okl & okr]] & sil["right"][rr, cr[okl & okr]]
        zs = [(zgrid[a], zgrid[b] + 0.5 / s) for a, b in _runs(zin)]
        for xa, xb in xs:
            for za, zb in zs:
                ends = [c0 + gx * x + gz * z for x in (xa, xb) for z in (za, zb)]
                lo, hi = max(int(np.floor(min(ends))), 0), min(int(np.ceil(max(ends))), shape[1])
                out[row, lo:hi] = True
    return out


def input_coverage(face: Any, view: str) -> dict[str, float]:
    """In the input profile ``view``: of the photo's silhouette behind the ears' plane on the
    rows from the head top to the brows (``top``) and from the brows to the chin (``face``),
    the fraction the fitted head does not cover (``miss``), and the head's pixels there outside
    the silhouette (``over``, the same denominator). Inputs only: a head that uses the
    profile's silhouette fully has ``miss`` near 0."""
    from facers.fit.hair import _skull_mask
    from facers.fit.mesh import ears_depth

    proj = face.projection
    sil = photo_silhouette(face.photos[view])
    h, w = sil.shape
    mesh = _skull_mask(np.asarray(face.vertices, np.float64), face.triangles, proj, view, (h, w))
    sk, lm = np.asarray(face.skull, np.float64), face.landmarks
    ear = proj.normalized(view, np.array([[0.0, 0.0, ears_depth(sk, lm)]]))[0, 0]
    nose = proj.normalized(view, sk[[lm["nose_tip"]]])[0, 0]
    row = {k: proj.normalized(view, sk[[lm[k]]])[0, 1] for k in ("head_top", "chin")}
    row["brow"] = float(np.mean([proj.normalized(view, sk[[lm[k]]])[0, 1]
                                 for k in ("brow_outer_L", "brow_outer_R")]))  # fmt: skip
    cols = np.arange(w)
    back = (cols - ear) * np.sign(ear - nose) > 0
    out = {}
    for band, (r0, r1) in {"top": ("head_top", "brow"), "face": ("brow", "chin")}.items():
        reg = np.zeros((h, w), bool)
        reg[round(row[r0]) : round(row[r1])] = True
        reg &= back[None, :]
        n = max(int(np.count_nonzero(sil & reg)), 1)
        out[f"{band}/miss"] = np.count_nonzero(sil & ~mesh & reg) / n
        out[f"{band}/over"] = np.count_nonzero(mesh & ~sil & reg) / n
    return out


def _regions(rows: dict[str, float], ear: tuple[float, float], side: int,
             shape: tuple[int, int]) -> dict[str, np.ndarray]:  # fmt: skip
    r_idx = np.arange(shape[0])[:, None]
    rel = (np.arange(shape[1])[None, :] - ear[0]) * side
    below = r_idx <= rows["chin"]
    bands = {"crown": r_idx < rows["head_top"],
             "top": (r_idx >= rows["head_top"]) & (r_idx < rows["brow"]),
             "face": r_idx >= rows["brow"]}  # fmt: skip
    cols = {"front": rel > ear[1], "ear": np.abs(rel) <= ear[1], "back": rel < -ear[1]}
    return {f"{r}/{c}": bands[r] & cols[c] & below for r in LOSS_ROWS for c in LOSS_COLUMNS}


def measure(folder: Path, fits: Path, novel: dict[str, Any], only: set[str] | None,
            images: Path | None) -> dict[str, Any]:  # fmt: skip
    """Per view ``"<subject> L|R"``: the IoU, and per region the four fractions of the union
    (``photo_in``, ``photo_out``, ``render_in``, ``render_out``)."""
    out: dict[str, Any] = {}
    for subject in novel["subjects"]:
        name = subject["subject"]
        path = fits / f"{name}.face"
        if (only and name not in only) or not path.is_file():
            continue
        face = facers.load(path)
        scale = photo_scale(face)
        for view, (sign, _side) in THREE_QUARTER_VIEWS.items():
            placed = subject["views"].get(view, {})
            if "shift" not in placed:
                continue
            dx, dy = placed["shift"]
            nr = render_novel(face, sign * 45.0, 0.0, scale=scale)
            img = load_photo(folder / name / f"{view}.jpg", view)
            pm = photo_silhouette(img)
            shape = pm.shape
            rm = _place(nr.mask, shape, dx, dy, False)
            cam = nr.camera
            moved = Camera(cam.rotation, cam.translation, cam.focal,
                           cam.principal + np.array([dx, dy]), shape[1], shape[0],
                           cam.projection)  # fmt: skip
            vh = visual_hull_mask(face, moved, shape)
            ear = _shown_ear(face, moved)
            rows = {k: nr.rows[k] + dy for k in ("head_top", "brow", "chin")}
            lo, hi = 0, round(rows["chin"]) + 1
            union = int(np.count_nonzero((rm | pm)[lo:hi]))
            iou = int(np.count_nonzero((rm & pm)[lo:hi])) / union
            rec: dict[str, Any] = {"iou": iou, "iou_json": placed.get("iou")}
            assert ear is not None
            for key, reg in _regions(rows, ear, nr.nose_side, shape).items():
                rec[key] = {
                    "photo_in": np.count_nonzero(pm & ~rm & vh & reg) / union,
                    "photo_out": np.count_nonzero(pm & ~rm & ~vh & reg) / union,
                    "render_in": np.count_nonzero(rm & ~pm & vh & reg) / union,
                    "render_out": np.count_nonzero(rm & ~pm & ~vh & reg) / union,
                }
            # the visual hull's own IoU with the photo
            vu = int(np.count_nonzero((vh | pm)[lo:hi]))
            rec["iou_hull"] = int(np.count_nonzero((vh & pm)[lo:hi])) / max(vu, 1)
            key = f"{name} {'L' if sign > 0 else 'R'}"
            rec["inputs"] = input_coverage(face, _side)
            out[key] = rec
            if images is not None:
                images.mkdir(parents=True, exist_ok=True)
                pic = (0.5 * img).astype(np.uint8)
                pic[pm & ~rm & vh] = (255, 0, 255)  # photo beyond render, hull allows: magenta
                pic[pm & ~rm & ~vh] = (255, 0, 0)  # photo beyond render and hull: red
                pic[rm & ~pm & vh] = (0, 255, 255)  # render beyond photo within hull: cyan
                pic[rm & ~pm & ~vh] = (255, 255, 0)  # render beyond photo and hull: yellow
                edge = vh & ~cv2.erode(vh.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
                pic[edge] = (0, 255, 0)
                pic[int(rows["chin"]), :] = (255, 255, 255)
                pic[int(rows["brow"]), :] = (200, 200, 200)
                for c in (ear[0] - ear[1], ear[0] + ear[1]):
                    pic[:, int(c)] = (128, 128, 255)
                cv2.imwrite(str(images / f"{name}_{key[-1]}.png"), pic[:, :, ::-1])
        print(name, flush=True)
    return out


def summarize(views: dict[str, Any]) -> None:
    n = len(views)
    print(f"{n} views; IoU {np.mean([v['iou'] for v in views.values()]):.4f} "
          f"(json {np.mean([v['iou_json'] for v in views.values()]):.4f}); visual hull's IoU "
          f"{np.mean([v['iou_hull'] for v in views.values()]):.4f}")  # fmt: skip
    heads = ("region", "photo_in", "photo_out", "render_in", "render_out")
    print(f"{heads[0]:14s} " + " ".join(f"{h:>10s}" for h in heads[1:]))
    for r in LOSS_ROWS:
        for c in LOSS_COLUMNS:
            k = f"{r}/{c}"
            m = [np.mean([v[k][x] for v in views.values()]) for x in
                 ("photo_in", "photo_out", "render_in", "render_out")]  # fmt: skip
            print(f"{k:14s} " + " ".join(f"{x:10.4f}" for x in m))
    cov = [v["inputs"] for v in views.values() if "inputs" in v]
    if cov:
        print("input profiles, behind the ears' plane (fractions of the photo's silhouette there):")
        for k in cov[0]:
            print(f"  {k:12s} {np.mean([c[k] for c in cov]):.4f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--fits", type=Path, required=True)
    ap.add_argument("--novel", type=Path, required=True, help="the fits' novel_view.json")
    ap.add_argument("--subjects", help="comma-separated subjects (default: all)")
    ap.add_argument("--images", type=Path, help="write a picture of the regions per view")
    ap.add_argument("--out", type=Path, help="write the measures as JSON")
    args = ap.parse_args()
    only = set(args.subjects.split(",")) if args.subjects else None
    views = measure(args.folder, args.fits, json.loads(args.novel.read_text()), only, args.images)
    if args.out:
        args.out.write_text(json.dumps(views))
    summarize(views)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
