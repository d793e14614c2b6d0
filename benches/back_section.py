"""The back of the head's cross-section at ±45°, in the photos and in the fits (issue 18; the
rounded hull of :mod:`facers.fit.hair`).

For every fitted subject (``--fits DIR`` of ``benches/eval_novel_view.py``, its
``novel_view.json`` for the placements) and each three-quarter view, at model heights from the
head top down to three quarters of the head height, on the side that view shows behind the
ears' plane:

* ``a``: the front silhouette's extent from the midline on that side (input photo);
* ``b``: the profile silhouette's extent from the ears' plane towards the back (input photo);
* ``h``: the three-quarter silhouette's extent from the projected centre (midline, ears'
  plane) towards the back: the photo's at the evaluation's placement (``eval``) and at its best
  translation (``best``), the render's and the skull's (no hair) through the same camera;
* ``k = h / sqrt((a² + b²) / 2)``: 1 for the ellipse through ``a`` and ``b``, √2·2^(−1/p) for
  the superellipse of exponent ``p`` when ``a = b``, √2 for the box the three silhouettes carve.

The photos' three-quarter silhouettes are ground truth only: nothing here feeds a fit. Prints
the median ``k`` per band of rows and the superellipse exponent whose ``k`` matches the
photos' (each row with its own ``a`` and ``b``) at the median.

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/back_section.py ../shared/faces/frll50 \\
        --fits /tmp/fits --novel /tmp/nv/novel_view.json
"""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import facers
import numpy as np
from facers.evaluate import THREE_QUARTER_VIEWS, photo_scale, photo_silhouette, render_novel
from facers.fit.mesh import ears_depth
from facers.fit.photos import load_photo
from facers.render import Light, render
from facers.texture.delight import photo_camera

#: Model heights sampled, fractions of the head height below the head top.
FRACTIONS = np.linspace(0.02, 0.75, 38)
#: The bands of rows summarized (fractions of the head height below the head top).
BANDS = ((0.0, 0.15), (0.15, 0.3), (0.3, 0.45), (0.45, 0.6), (0.6, 0.76))
#: The rows the exponent is matched on.
MATCH = (0.05, 0.6)


def _extent(mask: np.ndarray, row: float, col: float, sign: int) -> float:
    r = round(row)
    if not 0 <= r < mask.shape[0]:
        return math.nan
    line = np.flatnonzero(mask[r])
    if not len(line):
        return math.nan
    return float(((line.max() if sign > 0 else line.min()) - col) * sign)


def _mask(mesh: Any, camera: Any) -> np.ndarray:
    _, depth = render(mesh, camera=camera, light=Light.unlit(), return_depth=True)
    return np.isfinite(depth)


def measure(
    folder: Path, fits: Path, novel: dict[str, Any], only: set[str] | None = None
) -> dict[str, Any]:
    """Per view ``"<subject> L|R"``: per kind (``render``, ``skull``, ``photo_eval``,
    ``photo_best``) the lists ``a``, ``b``, ``h`` (model units) at :data:`FRACTIONS`."""
    out: dict[str, Any] = {}
    for subject in novel["subjects"]:
        name = subject["subject"]
        path = fits / f"{name}.face"
        if (only and name not in only) or not path.is_file():
            continue
        face = facers.load(path)
        sk = np.asarray(face.skull, np.float64)
        lm = face.landmarks
        skull = SimpleNamespace(vertices=sk, triangles=face.triangles, landmarks=lm)
        x0, z0 = float(sk[lm["nose_tip"], 0]), ears_depth(sk, lm)
        top, chin = sk[lm["head_top"], 1], sk[lm["chin"], 1]
        ys = top - FRACTIONS * (top - chin)
        pts = np.stack([np.full_like(ys, x0), ys, np.full_like(ys, z0)], axis=1)
        inputs: dict[tuple[str, str], tuple[np.ndarray, Any]] = {}
        for view in ("front", "left", "right"):
            cam = photo_camera(face, view)
            inputs["render", view] = (_mask(face, cam), cam)
            inputs["skull", view] = (_mask(skull, cam), cam)
            inputs["photo", view] = (photo_silhouette(face.photos[view]), cam)
        scale = photo_scale(face)
        for view, (sign, side) in THREE_QUARTER_VIEWS.items():
            placed = subject["views"].get(view, {})
            if "shift" not in placed:
                continue
            nr = render_novel(face, sign * 45.0, 0.0, scale=scale)
            truth = photo_silhouette(load_photo(folder / name / f"{view}.jpg", view))
            c45 = nr.camera.project(pts)
            back = -nr.nose_side
            (dx, dy), (bx, by) = placed["shift"], placed.get("best_shift", (0, 0))
            quarter = {
                "render": (nr.mask, 0, 0),
                "skull": (_mask(skull, nr.camera), 0, 0),
                "photo_eval": (truth, dx, dy),
                "photo_best": (truth, dx + bx, dy + by),
            }
            # the subject's left (yaw +45) is the front photo's image right
            front_sign = 1 if sign > 0 else -1
            rec: dict[str, Any] = {}
            for kind, (m45, ox, oy) in quarter.items():
                src = kind.split("_")[0]
                fm, fc = inputs[src, "front"]
                pm, pc = inputs[src, side]
                cf, cp = fc.project(pts), pc.project(pts)
                nose = pc.project(sk[[lm["nose_tip"]]])[0, 0]
                back_p = -1 if nose > cp[0, 0] else 1
                s_in = face.projection.scale
                a = [_extent(fm, r, c, front_sign) / s_in for c, r in cf]
                b = [_extent(pm, r, c, back_p) / s_in for c, r in cp]
                h = [_extent(m45, r + oy, c + ox, back) / scale for c, r in c45]
                rec[kind] = {"a": a, "b": b, "h": h}
            out[f"{name} {'L' if sign > 0 else 'R'}"] = rec
        print(name, flush=True)
    return out


def _k(rec: dict[str, list[float]]) -> np.ndarray:
    a, b, h = (np.array(rec[x], np.float64) for x in "abh")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.asarray(h / np.sqrt((a**2 + b**2) / 2))


def superellipse_k(a: np.ndarray, b: np.ndarray, p: float) -> np.ndarray:
    """``k`` of the superellipse ``|x/a|^p + |z/b|^p ≤ 1``: its support along the diagonal
    over the ellipse's."""
    t = np.linspace(0.0, math.pi / 2, 721)
    x = a[:, None] * np.cos(t) ** (2 / p)
    z = b[:, None] * np.sin(t) ** (2 / p)
    return np.asarray(((x + z) / math.sqrt(2)).max(axis=1) / np.sqrt((a**2 + b**2) / 2))


def summarize(views: dict[str, Any]) -> None:
    kinds = ("render", "skull", "photo_eval", "photo_best")
    ks = {kind: np.array([_k(v[kind]) for v in views.values()]) for kind in kinds}
    print(f"{len(views)} views; median k per band (fractions of the head height below the top)")
    print("band       " + "".join(f"{k:>12s}" for k in kinds))
    for lo, hi in BANDS:
        sel = (FRACTIONS >= lo) & (FRACTIONS < hi)
        cells = "".join(f"{np.nanmedian(ks[k][:, sel]):12.3f}" for k in kinds)
        print(f"{lo:.2f}-{hi:.2f}  {cells}")
    sel = (FRACTIONS >= MATCH[0]) & (FRACTIONS < MATCH[1])
    for kind in ("photo_eval", "photo_best"):
        a = np.array([v[kind]["a"] for v in views.values()])[:, sel].ravel()
        b = np.array([v[kind]["b"] for v in views.values()])[:, sel].ravel()
        k = ks[kind][:, sel].ravel()
        ok = np.isfinite(a + b + k) & (a > 0) & (b > 0)
        ps = np.linspace(1.4, 2.4, 51)
        ratio = [float(np.median(k[ok] / superellipse_k(a[ok], b[ok], p))) for p in ps]
        best = float(np.interp(1.0, ratio[::-1], ps[::-1]))
        print(f"{kind}: the superellipse whose k matches the photos' at the median: p = {best:.2f}")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--fits", type=Path, required=True)
    ap.add_argument("--novel", type=Path, required=True, help="the fits' novel_view.json")
    ap.add_argument("--out", type=Path, help="write the measures as JSON")
    ap.add_argument("--subjects", help="comma-separated subjects (default: all)")
    args = ap.parse_args()
    only = set(args.subjects.split(",")) if args.subjects else None
    views = measure(args.folder, args.fits, json.loads(args.novel.read_text()), only)
    if args.out:
        args.out.write_text(json.dumps({"fractions": FRACTIONS.tolist(), "views": views}))
    summarize(views)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
