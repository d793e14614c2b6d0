"""Where the ±45° appearance NCC is lost (issue 19): the metric of
``benches/eval_novel_view.py`` (:func:`facers.evaluate.evaluate_three_quarter`, unchanged),
split by the fitted surface's regions with :func:`facers.evaluate.appearance_ncc_regions`.

Per subject of FOLDER (frll50's layout) with a cached untextured fit in ``--fits`` (the
``eval_novel_view.py --fits`` folder), the fit is textured (:func:`facers.texture.apply_texture`,
``--texture-option``), both three-quarter views are evaluated as the evaluation does, and the
aligned render is drawn once more, unlit, with each vertex's region as its colour
(:func:`regions`), so that every pixel of the NCC knows the surface region it shows:

* ``face``: the face region the lights are fitted on (:func:`facers.texture.delight.face_vertices`);
* ``side``: the rest of the skin in front of the ears' plane, from the chin up;
* ``ear``, ``eyeball``: the other mesh components, by the nearer of their landmarks;
* ``forehead``: skin in front of the ears' plane above the brows;
* ``back``: behind the ears' plane, above the ears' bottoms (the back of the head's hair);
* ``nape``: behind the ears' plane, below the ears' bottoms (the nape, its hair layer);
* ``neck``: in front of the ears' plane, below the chin.

Per region and over all the views, and over the ten worst: the share of the NCC's pixels, the
region's own NCC, what the NCC gains without it, what it gains with the region's render matched
to the photo (an upper bound of fixing that region alone), and the render's mean grey level
less the photo's. ``--out FILE`` keeps every view's split as JSON.

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/ncc_regions.py ../shared/faces/frll50 --fits /tmp/s10/fits
    ... --subjects 096,082 --texture-option sheen=True --out /tmp/regions.json
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import facers
import numpy as np
from facers.evaluate import (
    THREE_QUARTER_VIEWS,
    appearance_ncc_regions,
    evaluate_three_quarter,
    photo_scale,
    render_novel,
)
from facers.fit.mesh import ears_depth
from facers.fit.mesh import skin as skin_vertices
from facers.fit.photos import load_photo
from facers.texture import apply_texture
from facers.texture.compose import layout
from facers.texture.delight import face_vertices
from numpy.typing import NDArray

NAMES = ("face", "side", "ear", "forehead", "back", "nape", "neck", "eyeball")
#: Grey levels per region in the label texture (and its offset): far apart, so that the
#: bilinear texture sampling blends only at the regions' borders.
STEP, OFFSET = 30.0, 15.0
FIGURES = ("share", "local", "without", "matched", "difference")


def regions(face: facers.Face) -> NDArray[np.int64]:
    """(N,) each vertex's region, an index into :data:`NAMES` (module docstring)."""
    v = np.asarray(face.skull, np.float64)
    lm = face.landmarks
    skin = skin_vertices(face)
    ear_z = ears_depth(v, lm)
    chin = v[lm["chin"], 1]
    brow = max(v[lm["brow_inner_L"], 1], v[lm["brow_inner_R"], 1]) + 0.1
    ear_bottom = np.mean([v[lm[k], 1] for k in ("ear_bottom_L", "ear_bottom_R")])

    def nearest(names: tuple[str, ...]) -> NDArray[np.float64]:
        pts = v[[lm[k] for k in names]]
        out: NDArray[np.float64] = np.linalg.norm(v[:, None] - pts[None], axis=2).min(axis=1)
        return out

    to_ear = nearest(("ear_top_L", "ear_top_R", "ear_bottom_L", "ear_bottom_R"))
    to_eye = nearest(("eye_outer_L", "eye_outer_R", "eye_inner_L", "eye_inner_R"))
    out = np.full(len(v), NAMES.index("side"), np.int64)
    out[~skin] = np.where(to_ear[~skin] < to_eye[~skin], NAMES.index("ear"), NAMES.index("eyeball"))
    front, behind = skin & (v[:, 2] >= ear_z), skin & (v[:, 2] < ear_z)
    out[front & (v[:, 1] > brow)] = NAMES.index("forehead")
    out[behind & (v[:, 1] >= ear_bottom)] = NAMES.index("back")
    out[behind & (v[:, 1] < ear_bottom)] = NAMES.index("nape")
    out[front & (v[:, 1] < chin)] = NAMES.index("neck")
    out[face_vertices(face)] = NAMES.index("face")
    return out


def region_image(
    face: facers.Face, label: NDArray[np.int64], yaw: float, shift: tuple[int, int],
    shape: tuple[int, int],
) -> NDArray[np.int64]:  # fmt: skip
    """(H, W) the region each pixel of the evaluation's aligned render shows (−1: none): the
    face drawn unlit at ``yaw`` with a texture holding each vertex's region, moved by
    ``shift`` (the alignment's) into a photo of ``shape``."""
    atlas, _, raster = layout(face, face.projection.scale)
    grey = OFFSET + STEP * label.astype(np.float32)
    tex = raster.interpolate(np.repeat(grey[:, None], 3, axis=1)[atlas.vertex])
    labelled = copy.copy(face)
    labelled.texture = np.ascontiguousarray(
        raster.padded(np.clip(np.round(tex), 0, 255).astype(np.uint8))
    )
    nr = render_novel(labelled, yaw, 0.0, scale=photo_scale(face))
    got = np.clip(np.round((nr.image[:, :, 0] - OFFSET) / STEP), 0, len(NAMES) - 1)
    got = np.where(nr.mask, got, -1).astype(np.int64)
    out = np.full(shape, -1, np.int64)
    dx, dy = shift
    h, w = shape
    r0, r1 = max(dy, 0), min(dy + got.shape[0], h)
    c0, c1 = max(dx, 0), min(dx + got.shape[1], w)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = got[r0 - dy : r1 - dy, c0 - dx : c1 - dx]
    return out


def split_subject(folder: Path, fits: Path, options: dict[str, Any]) -> dict[str, Any]:
    """Both views' NCC and its split by region (names of :data:`NAMES`)."""
    face = apply_texture(facers.load(fits / f"{folder.name}.face"), **options)
    label = regions(face)
    out = {}
    for view, (sign, _) in THREE_QUARTER_VIEWS.items():
        photo = load_photo(folder / f"{view}.jpg", view)
        cmp = evaluate_three_quarter(face, photo, view)
        img = np.asarray(getattr(photo, "image", photo))
        where = region_image(face, label, sign * 45.0, cmp.shift, img.shape[:2])
        split = appearance_ncc_regions(
            cmp.image, img, cmp.render_mask & cmp.photo_mask,
            (cmp.rows["eye"], cmp.rows["chin"]), where,
        )  # fmt: skip
        out[view] = {"ncc": cmp.ncc, "regions": {NAMES[k]: v for k, v in split.items()}}
    return out


def table(views: list[dict[str, Any]], title: str) -> None:
    """The regions' figures averaged over ``views`` (a share over all of them)."""
    print(f"\n{title} ({len(views)} views, NCC mean {np.mean([v['ncc'] for v in views]):.3f})")
    print(f"{'region':>9} {'share':>6} {'local':>6} {'without':>8} {'matched':>8} {'diff':>6}")
    for name in NAMES:
        got = [v["regions"][name] for v in views if name in v["regions"]]
        if not got:
            continue
        share = sum(g["share"] for g in got) / len(views)

        def mean(key: str, got: list[dict[str, float]] = got) -> float:
            xs = [g[key] for g in got if math.isfinite(g[key])]
            return float(np.mean(xs)) if xs else math.nan

        print(f"{name:>9} {share:6.3f} {mean('local'):6.3f} {mean('without'):+8.3f} "
              f"{mean('matched'):+8.3f} {mean('difference'):+6.1f}")  # fmt: skip


def main() -> int:
    ap = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    ap.add_argument("folder")
    ap.add_argument("--fits", required=True, help="eval_novel_view.py's --fits folder")
    ap.add_argument("--subjects", help="comma-separated (default: every cached fit)")
    ap.add_argument("--texture-option", action="append", default=[], metavar="NAME=VALUE")
    ap.add_argument("--out", help="JSON file for every view's split")
    args = ap.parse_args()
    root, fits = Path(args.folder), Path(args.fits)
    names = (
        [s.strip() for s in args.subjects.split(",") if s.strip()] if args.subjects
        else sorted(p.stem for p in fits.glob("*.face"))
    )  # fmt: skip
    options = {}
    for pair in args.texture_option:
        k, _, v = pair.partition("=")
        try:
            options[k.strip()] = ast.literal_eval(v.strip())
        except (ValueError, SyntaxError):
            options[k.strip()] = v.strip()
    if not names:
        print(f"no cached fits in {fits}", file=sys.stderr)
        return 2
    results: dict[str, Any] = {}
    t0 = time.perf_counter()
    for name in names:
        results[name] = split_subject(root / name, fits, options)
        nccs = " ".join(f"{v['ncc']:.3f}" for v in results[name].values())
        print(f"{name}: NCC L/R {nccs}", flush=True)
    side = {"three_quarter_left": "L", "three_quarter_right": "R"}
    views = [(f"{s} {side[k]}", v) for s, r in results.items() for k, v in r.items()]
    views = [(n, v) for n, v in views if math.isfinite(v["ncc"])]
    table([v for _, v in views], "all views")
    worst = sorted(views, key=lambda nv: nv[1]["ncc"])[:10]
    table([v for _, v in worst], "the ten worst: " + ", ".join(n for n, _ in worst))
    print(f"({time.perf_counter() - t0:.0f} s)")
    if args.out:
        Path(args.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
