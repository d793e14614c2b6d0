"""Where on the nose's side the three-quarter views' silhouettes disagree, row band by row band,
and how much of it the hair layer makes (issue 18: the IoU lost to the forehead and the lower
face at ±45°).

Per three-quarter view, at the placement ``benches/eval_novel_view.py`` found (its
``novel_view.json``: the render is not placed again, so the figures are that evaluation's
views), the outermost column towards the nose of the photo's silhouette, of the render and of
the render of the skull alone (:attr:`facers.Face.skull`, the hair layer left out), row by row:
their signed difference (positive: the render beyond the photo, towards the nose) as a
percentage of the head height, averaged over bands of rows — above the render's crown
(``crown``), the crown to the brows in two halves (``top1``, ``top2``), the brows to the eyes
(``b2e``) and the eyes to the chin in quarters (``q1`` … ``q4``) — and the IoU lost in each
band on the nose's side of the ear the view shows (:func:`facers.evaluate.silhouette_losses`'
``front`` columns, split finer), the render's pixels outside the photo's and the photo's
outside the render's, fractions of the union. ``--by-row`` also prints the signed difference
in bins of a twentieth of the eye-to-chin rows (0 at the eyes, 1 at the chin).

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/outline_rows.py ../shared/faces/frll50 \\
        --nv /tmp/lf2/nv/novel_view.json --fits /tmp/lf2/fits [--subjects 001,005] [--by-row]

Measured 2026-12-25 on main 0dc7448's fits (all 100 views; mean, % of the head height; IoU
lost ×1000): render top1 +1.09 (skull −3.09, hair +4.18), top2 +0.60 (no hair), b2e −3.73,
q1 +0.22, q2 +0.72, q3 −0.08, q4 −0.81; IoU lost to the render beyond the photo top1 6.8,
top2 3.6 (together ``top/front/render``, 0.0104), to the photo beyond the render b2e 3.6, q1 1.5,
q2 0.9, q3 1.4, q4 1.8 (with q1–q4 ``face/front/photo``, 0.0091). By row: the forehead from
0.85 to 0.3 eye-to-chin heights above the eyes +1 to +2 % (the skull's, not the hair's), a
notch at the far eye (−4.3 % just above the eye row: the far lateral orbit seen at 45°, where
the photo shows the far eye and its brow), the cheekbone +1.5 %, the lower lip and chin
(0.65–0.85) −0.8 to −1.4 %.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import facers
import numpy as np
from facers.evaluate import (
    THREE_QUARTER_VIEWS,
    outline_columns,
    photo_scale,
    photo_silhouette,
    render_novel,
)
from facers.evaluate.align import _place
from facers.evaluate.camera import Camera
from facers.evaluate.view import _shown_ear
from facers.fit.photos import load_photo
from facers.render import render

#: The bands' names, top to bottom (module docstring).
BANDS = ("crown", "top1", "top2", "b2e", "q1", "q2", "q3", "q4")
#: ``--by-row``'s bins: fractions of the eye-to-chin rows, from the eyes (0) to the chin (1).
ROW_BIN = 0.05
ROW_FROM = -1.0


def band_rows(rows: dict[str, float]) -> dict[str, tuple[float, float]]:
    """Each band's image rows ``[first, last)`` from the render's ``head_top``, ``brow``,
    ``eye`` and ``chin`` rows (placed)."""
    t, b, e, c = (rows[k] for k in ("head_top", "brow", "eye", "chin"))
    out = {"crown": (-np.inf, t), "top1": (t, (t + b) / 2), "top2": ((t + b) / 2, b), "b2e": (b, e)}
    for q in range(4):
        out[f"q{q + 1}"] = (e + q * (c - e) / 4, e + (q + 1) * (c - e) / 4)
    return out


def signed_outline(
    mask: np.ndarray, photo: np.ndarray, rows: dict[str, float], side: int, height: float
) -> dict[str, float]:
    """Per band (:func:`band_rows`): the mean over its rows where both silhouettes have a pixel
    of (``mask``'s outermost column towards ``side`` − ``photo``'s) × ``side``, a percentage of
    ``height`` (positive: ``mask`` beyond ``photo`` towards the nose); NaN on a band without
    such rows."""
    hi = round(rows["chin"])
    rr = np.arange(0, hi + 1)
    diff = (outline_columns(mask, (0, hi), side) - outline_columns(photo, (0, hi), side)) * side
    out = {}
    for name, (a0, a1) in band_rows(rows).items():
        sel = (rr >= a0) & (rr < a1) & np.isfinite(diff)
        out[name] = float(diff[sel].mean()) / height * 100 if sel.any() else float("nan")
    return out


def band_losses(
    mask: np.ndarray, photo: np.ndarray, rows: dict[str, float], ear: tuple[float, float],
    side: int,
) -> dict[str, tuple[float, float]]:  # fmt: skip
    """Per band: the IoU lost on the nose's side of the ear column ``ear = (column, half
    width)`` (rows to the chin), as (the render outside the photo, the photo outside the
    render), fractions of the union (as :func:`facers.evaluate.silhouette_losses`)."""
    h, w = mask.shape
    hi = min(h, round(rows["chin"]) + 1)
    a, b = mask.copy(), photo.copy()
    a[hi:] = False
    b[hi:] = False
    union = max(1, int(np.count_nonzero(a | b)))
    r_idx = np.arange(h)[:, None]
    front = (np.arange(w)[None, :] - ear[0]) * side > ear[1]
    out = {}
    for name, (a0, a1) in band_rows(rows).items():
        sel = (r_idx >= a0) & (r_idx < a1) & front
        out[name] = (np.count_nonzero(a & ~b & sel) / union, np.count_nonzero(b & ~a & sel) / union)
    return out


def by_row(
    mask: np.ndarray, photo: np.ndarray, rows: dict[str, float], side: int, height: float
) -> list[float]:
    """The signed difference of :func:`signed_outline` in bins of :data:`ROW_BIN` of the
    eye-to-chin rows from :data:`ROW_FROM` to the chin."""
    e, c = rows["eye"], rows["chin"]
    hi = round(c)
    rr = np.arange(0, hi + 1)
    u = (rr - e) / (c - e)
    diff = (outline_columns(mask, (0, hi), side) - outline_columns(photo, (0, hi), side)) * side
    out = []
    for b0 in np.arange(ROW_FROM, 1.0, ROW_BIN):
        sel = (u >= b0) & (u < b0 + ROW_BIN) & np.isfinite(diff)
        out.append(float(diff[sel].mean()) / height * 100 if sel.any() else float("nan"))
    return out


def view_figures(face: Any, folder: Path, view: str, shift: tuple[int, int]) -> dict[str, Any]:
    """One view's figures at the evaluation's placement ``shift``."""
    sign, _ = THREE_QUARTER_VIEWS[view]
    img = load_photo(folder / f"{view}.jpg", view)
    pm = photo_silhouette(img)
    nr = render_novel(face, sign * 45.0, 0.0, scale=photo_scale(face))
    dx, dy = shift
    shape = img.shape[:2]
    full = _place(nr.mask, shape, dx, dy, False)
    _, depth = render(np.asarray(face.skull, np.float64), np.asarray(face.triangles),
                      camera=nr.camera, return_depth=True)  # fmt: skip
    skull = _place(np.isfinite(depth), shape, dx, dy, False)
    rows = {k: v + dy for k, v in nr.rows.items()}
    cam = nr.camera
    moved = Camera(cam.rotation, cam.translation, cam.focal, cam.principal + np.array([dx, dy]),
                   shape[1], shape[0], cam.projection)  # fmt: skip
    ear = _shown_ear(face, moved)
    side, hh = nr.nose_side, nr.head_height
    render_s = signed_outline(full, pm, rows, side, hh)
    skull_s = signed_outline(skull, pm, rows, side, hh)
    out: dict[str, Any] = {
        "render": render_s,
        "skull": skull_s,
        "hair": {k: render_s[k] - skull_s[k] for k in BANDS},
        "by_row": by_row(full, pm, rows, side, hh),
    }
    if ear is not None:
        out["losses"] = band_losses(full, pm, rows, ear, side)
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--nv", type=Path, required=True, help="eval_novel_view.py's novel_view.json")
    ap.add_argument("--fits", type=Path, required=True, help="the fits it measured (.face)")
    ap.add_argument("--subjects", help="comma-separated (default: all in the json)")
    ap.add_argument("--by-row", action="store_true", help="also the signed difference by row")
    ap.add_argument("--out", type=Path, help="write the per-view figures as JSON")
    args = ap.parse_args()
    nv = json.loads(args.nv.read_text())
    want = set(args.subjects.split(",")) if args.subjects else None
    res: dict[str, Any] = {}
    for s in nv["subjects"]:
        sid = s["subject"]
        if (want and sid not in want) or "views" not in s:
            continue
        face = facers.load(args.fits / f"{sid}.face")
        for view, r in s["views"].items():
            if view in THREE_QUARTER_VIEWS and "shift" in r:
                key = f"{sid}:{'L' if view.endswith('left') else 'R'}"
                res[key] = view_figures(face, args.folder / sid, view, tuple(r["shift"]))
        print(sid, end=" ", flush=True, file=sys.stderr)
    print(file=sys.stderr)
    if not res:
        print("no views")
        return 1
    print(f"{len(res)} views; signed nose-side outline, % of the head height (mean / median)")
    for kind in ("render", "skull", "hair"):
        cells = []
        for b in BANDS:
            x = np.array([v[kind][b] for v in res.values()], np.float64)
            cells.append(f"{b} {np.nanmean(x):+.2f}/{np.nanmedian(x):+.2f}")
        print(f"  {kind:6s} " + "  ".join(cells))
    with_losses = [v for v in res.values() if "losses" in v]
    for i, who in enumerate(("render beyond the photo", "photo beyond the render")):
        cells = [
            f"{b} {1000 * np.mean([v['losses'][b][i] for v in with_losses]):.2f}" for b in BANDS
        ]
        print(f"  IoU lost ×1000, {who}: " + "  ".join(cells))
    if args.by_row:
        rows = np.array([v["by_row"] for v in res.values()], np.float64)
        for i, b0 in enumerate(np.arange(ROW_FROM, 1.0, ROW_BIN)):
            col = rows[:, i]
            if np.isfinite(col).any():
                print(f"  {b0:+.2f} {np.nanmean(col):+6.2f} (median {np.nanmedian(col):+6.2f})")
    if args.out:
        args.out.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
