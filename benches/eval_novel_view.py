"""Novel views (issues 17 and 19): the fitted, textured head at ±45° against the studio's own
three-quarter photos, which the fit never sees.

For every sub-folder of FOLDER holding ``front.jpg``, ``profile_left.jpg``,
``profile_right.jpg``, ``three_quarter_left.jpg`` and ``three_quarter_right.jpg`` (the layout of
``../shared/faces/frll50``), the face is fitted from the front and the two profiles only
(:func:`facers.customize`) and textured (:func:`facers.texture.apply_texture`, unless the fit
already is); then, per three-quarter view, :func:`facers.evaluate.evaluate_three_quarter`
renders it through the profiles' camera turned by ±45°, places it on the photo by a translation
(near where the profile photo shows the head, the shift whose features — the face and the eyes —
correlate best with the photo's less a penalty for a face-side outline far from the photo's:
:func:`facers.evaluate.place`; never by the figures below) and measures (definitions in
:mod:`facers.evaluate`):

* ``IoU``: the silhouettes' intersection over union on the head's rows (top to chin);
* ``outline``: the far-side outline (the side the nose points to), eye to chin, the mean
  horizontal distance in % of the head height (``signed``: + the render reaches beyond);
* ``NCC``: the appearance, grey levels inside both silhouettes, eye to chin;
* ``losses``: where the IoU is lost (:func:`facers.evaluate.silhouette_losses`: above the
  crown / crown to brows / brows to chin, × towards the nose / the ear / behind it, × the
  render's pixels outside the photo's silhouette or the photo's outside the render; the
  summary's ``IoU lost`` averages them);

and, per subject, the photos' own PSNR through the three input cameras
(:func:`facers.texture.faithfulness`: front / left / right, dB). The summary gives means,
medians and the worst five of each figure; a fit or a view that fails is reported with its
message and counted, never dropped silently (the means are over what was measured).

Targets measured with it: issue 17 mean IoU ≥ 0.90 and outline ≤ 3 %; issue 18 ≥ 0.93 and
≤ 2 %; issue 19 mean NCC ≥ 0.6, PSNR no worse than before.

Measured figures, with their dates and commands, are in ``docs/measurements.md``: on
2026-12-23 (``... eval_novel_view.py ../shared/faces/frll50 --out DIR --fits DIR2``, that day's
``main``, 50 of 50 fitted) IoU 0.808 (median 0.821), far-side outline 3.4 % (median 2.9 %),
NCC 0.352, PSNR front / left / right 20.1 / 22.2 / 21.7 dB. A metrics-only run over cached fits
takes about 7 minutes on the 2-core machine, a run with the fits about 12.

Run (from the repository, on the in-place build)::

    PYTHONPATH=python python3 benches/eval_novel_view.py ../shared/faces/frll50 --out /tmp/novel
    ... --subjects 001,005 --fits /tmp/novel-fits      # fit once, measure again from the cache
    ... --option prior=ict --option silhouette_passes=2    # customize() options
    ... --texture-option delight=False               # apply_texture() options

``--out DIR`` writes ``DIR/novel_view.json`` (every figure, the summary, the settings) and the
contact sheets: ``DIR/sheets/<subject>.png`` (per view: photo with the render's outline in
magenta | render with the photo's outline in green | both overlaid | the render from 20° below
| from the front, or from the front and below), ``DIR/all.png`` (all subjects, small),
``DIR/worst_outline.png`` and ``DIR/worst_ncc.png`` (the ten worst views). ``--fits DIR`` keeps
each fit as ``DIR/<subject>.face`` with the options it was made with and reuses it when they
match. ``--jobs N`` fits N subjects at once in spawn-started processes (default 1: each fit
already uses every core). ``--check-eyes`` judges each view's placement by the photo's own eyes
(OpenCV's Haar eye cascade, ``benches/_eye_check.py``): the distance from the aligned render's
eyes to the nearest detected eye, in % of the head height, and the views where no eye was found
near the render's. ``--check-stability`` places each view again with the render made 0.5 %
smaller and larger and turned 1° less and more (:data:`STABILITY_PERTURBATIONS`) and reports
how far the render's eyes move on the photo (``placement_jump``, head heights) and the views
where they move more than :data:`STABILITY_JUMP` (a placement that jumps between two places
that score alike; about 5 minutes more). Every view also reports its ``placement_margin``
(:attr:`facers.evaluate.Placement.margin`); the summary lists the five smallest.
"""

from __future__ import annotations

import argparse
import ast
import datetime
import json
import math
import multiprocessing
import os
import statistics
import sys
import time
import traceback
import warnings
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import facers
import numpy as np
from facers.evaluate import (
    RIVAL_DISTANCE,
    THREE_QUARTER_VIEWS,
    THREE_QUARTER_YAW,
    evaluate_three_quarter,
    evaluate_view,
    photo_scale,
    render_novel,
)
from facers.fit.photos import load_photo
from facers.texture import faithfulness, photo_light

sys.path.insert(0, str(Path(__file__).resolve().parent))
import _novel_view_sheets as sheets
from _eye_check import EYE_SEARCH, eye_placement

INPUTS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")
TRUTHS = tuple(f"{v}.jpg" for v in THREE_QUARTER_VIEWS)
SHORT = {"three_quarter_left": "L", "three_quarter_right": "R"}
#: Pitch of the "from slightly below" renders, degrees.
BELOW = -20.0
TILE = 256
SMALL = 84
#: The figures the summary ranks: name → (JSON key, True when larger is better, scale, unit).
METRICS = {
    "IoU": ("iou", True, 1.0, ""),
    "IoU from crown": ("iou_from_crown", True, 1.0, ""),
    "IoU at the best shift": ("iou_best", True, 1.0, ""),
    "outline": ("outline", False, 100.0, " %"),
    "NCC": ("ncc", True, 1.0, ""),
}
PSNR_VIEWS = ("front", "left", "right")
#: ``--check-stability``: the render's perturbations, (scale factor, yaw change in degrees), and
#: the movement of its eyes on the photo (head heights) above which a view's placement jumped.
#: A real change of 0.5 % or 1° moves the eyes by well under 1 % of the head height.
STABILITY_PERTURBATIONS = ((0.995, 0.0), (1.005, 0.0), (1.0, -1.0), (1.0, 1.0))
STABILITY_JUMP = 0.02
_EYE_CORNERS = ("eye_outer_L", "eye_inner_L", "eye_outer_R", "eye_inner_R")
#: The alignment check (``--check-alignment``) counts a profile only where the fit reproduces
#: it (its faithfulness there at least this, dB): elsewhere the fit's own placement is no answer.
ALIGNMENT_CHECK_PSNR = 15.0


@dataclass
class Settings:
    """What every worker needs (picklable)."""

    yaw: float
    check_alignment: bool
    check_eyes: bool
    check_stability: bool
    fit_options: dict[str, Any]
    texture_options: dict[str, Any]
    fits: str | None
    features: bool
    placement: bool
    tiles: bool


@dataclass
class Result:
    """One subject's figures (and its tiles, when sheets are drawn)."""

    subject: str
    error: str | None = None
    fit_seconds: float | None = None
    cached: bool = False
    psnr: dict[str, float] = field(default_factory=dict)
    alignment: dict[str, float] = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    views: dict[str, dict[str, Any]] = field(default_factory=dict)
    tiles: dict[str, list[np.ndarray]] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out: dict[str, Any] = {"subject": self.subject}
        if self.error is not None:
            out["error"] = self.error
        out.update(
            fit_seconds=self.fit_seconds, cached_fit=self.cached, fit_warnings=self.warnings,
            psnr_db={k: round(v, 3) for k, v in self.psnr.items()}, views=self.views,
        )  # fmt: skip
        if self.alignment:
            out["profile_alignment_error"] = {k: round(v, 5) for k, v in self.alignment.items()}
        return out


def _literal(text: str) -> Any:
    """A Python literal, or the text itself (``prior=ict`` as well as ``prior='ict'``)."""
    try:
        return ast.literal_eval(text)
    except (ValueError, SyntaxError):
        return text


def _options(pairs: list[str], flag: str) -> dict[str, Any]:
    out = {}
    for p in pairs:
        if "=" not in p:
            raise SystemExit(f"{flag}: expected NAME=VALUE, got {p!r}")
        k, v = p.split("=", 1)
        out[k.strip()] = _literal(v.strip())
    return out


def _fit(folder: Path, s: Settings) -> tuple[facers.Face, float, bool, list[str]]:
    """The subject's textured face, the seconds the fit took (0 from the cache), whether it
    came from the cache, and the warnings the fit gave (kept with the cached fit).

    The fit is cached **untextured** (keyed by the fit options and facers' version) and the
    texture is built on it every run (:func:`facers.texture.apply_texture` with the texture
    options; ``face.report["texture"]["seconds"]`` is its time): a change to the texture stage
    is measured on the same geometry without fitting again."""
    key = json.loads(json.dumps(
        {"fit": s.fit_options, "facers": facers.__version__, "cache": "untextured"},
        default=repr,
    ))  # fmt: skip
    cache = Path(s.fits) / f"{folder.name}.face" if s.fits else None
    from facers.texture import apply_texture

    if cache is not None and cache.is_file():
        try:
            meta = json.loads(cache.with_suffix(".json").read_text())
        except (OSError, ValueError):
            meta = {}
        if meta.get("options") == key:
            face = apply_texture(facers.load(cache), **s.texture_options)
            return face, 0.0, True, list(meta.get("warnings", []))
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        options = {**s.fit_options, "texture": False}
        face = facers.customize(*(folder / f for f in INPUTS), **options)
    seconds = time.perf_counter() - t0
    said = [f"{w.category.__name__}: {w.message}" for w in caught]
    if cache is not None:
        face.save(cache)
        meta = {"options": key, "warnings": said}
        cache.with_suffix(".json").write_text(json.dumps(meta, indent=1))
    return apply_texture(face, **s.texture_options), seconds, False, said


def _error(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {exc}"


#: The profile's eye corner (the one its camera sees).
_SIDE_EYE = {"left": "eye_outer_L", "right": "eye_outer_R"}


def profile_alignment(face: facers.Face, folder: Path, features: bool) -> dict[str, float]:
    """The alignment tried where its answer is known: the face rendered as each profile's
    camera sees it (yaw ±90°, that profile's scale) and aligned to that profile photo as a
    three-quarter view is; the error is the distance (a fraction of the head height) between
    where the aligned render puts the head top, chin, nose tip, subnasale and eye corner and
    where the fit's own projection into that photo puts them (for a profile the fit turned to
    its mean pitch, up to that turn of 1–2°)."""
    out = {}
    for view, yaw in (("left", 90.0), ("right", -90.0)):
        photo = load_photo(folder / f"profile_{view}.jpg", view)
        cmp = evaluate_view(
            face, photo, yaw, scale=photo_scale(face, (view,)), light=photo_light(face, view),
            features=features,
        )  # fmt: skip
        names = ("head_top", "chin", "nose_tip", "subnasale", _SIDE_EYE[view])
        pts = np.asarray(face.vertices, np.float64)[[face.landmarks[k] for k in names]]
        err = (face.project(view, pts) - cmp.camera.project(pts)).mean(axis=0)
        out[view] = float(np.hypot(err[0], err[1])) / cmp.head_height
    return out


def placement_jump(face: facers.Face, cmp: Any, photo: np.ndarray, view: str, s: Settings) -> float:
    """How far (head heights) the placement moves the render's eyes (the mean of the four eye
    corners) on the photo when the render is slightly other (:data:`STABILITY_PERTURBATIONS`):
    the largest of the perturbations' distances from ``cmp``'s."""
    v = np.asarray(face.vertices, np.float64)[[face.landmarks[k] for k in _EYE_CORNERS]]
    base = cmp.camera.project(v).mean(axis=0)
    scale = photo_scale(face)
    out = 0.0
    for factor, turn in STABILITY_PERTURBATIONS:
        other = evaluate_three_quarter(
            face, photo, view, yaw=s.yaw + turn, scale=scale * factor, photo_mask=cmp.photo_mask,
            features=s.features, placement=s.placement,
        )  # fmt: skip
        d = other.camera.project(v).mean(axis=0) - base
        out = max(out, float(np.hypot(d[0], d[1])) / cmp.head_height)
    return out


def evaluate_subject(folder: Path, s: Settings) -> Result:
    """Fit one subject and measure both three-quarter views (errors are caught and kept)."""
    res = Result(folder.name)
    try:
        face, res.fit_seconds, res.cached, res.warnings = _fit(folder, s)
    except Exception as exc:  # a failed fit is a figure: reported, never dropped
        res.error = _error(exc)
        if not isinstance(exc, facers.FacersError):
            res.error += " | " + traceback.format_exc(limit=-2).strip().replace("\n", " | ")
        return res
    try:
        res.psnr = faithfulness(face)
    except Exception as exc:
        res.views["psnr_error"] = {"error": _error(exc)}
    if s.check_alignment:
        try:
            res.alignment = profile_alignment(face, folder, s.features)
        except Exception as exc:
            res.views["alignment_error"] = {"error": _error(exc)}
    scale = photo_scale(face)
    for view, (sign, side) in THREE_QUARTER_VIEWS.items():
        try:
            photo = load_photo(folder / f"{view}.jpg", view)
            cmp = evaluate_three_quarter(
                face, photo, view, yaw=s.yaw, features=s.features, placement=s.placement
            )
        except Exception as exc:
            res.views[view] = {"error": _error(exc)}
            if s.tiles:
                res.tiles[view] = [sheets.failure_tile(f"{view}: {_error(exc)}", TILE, 3)]
            continue
        res.views[view] = cmp.to_json()
        if s.check_eyes:
            res.views[view]["eye_placement"] = eye_placement(face, cmp, photo)
        if s.check_stability:
            try:
                res.views[view]["placement_jump"] = placement_jump(face, cmp, photo, view, s)
            except Exception as exc:
                res.views[view]["placement_jump_error"] = _error(exc)
        if not s.tiles:
            continue
        light = photo_light(face, side)
        below = render_novel(face, sign * s.yaw, BELOW, scale=scale, light=light)
        front_pitch = 0.0 if sign > 0 else BELOW
        front = render_novel(face, 0.0, front_pitch, scale=scale, light=light)
        res.tiles[view] = [
            *sheets.view_tiles(photo, cmp, TILE),
            sheets.render_tile(below.image, below.mask, TILE),
            sheets.render_tile(front.image, front.mask, TILE),
        ]
    return res


def _init_worker(threads: int) -> None:
    os.environ["RAYON_NUM_THREADS"] = str(threads)


def run(subjects: list[Path], s: Settings, jobs: int) -> Iterator[Result]:
    """Each subject's result, as they finish (in order with one job)."""
    if jobs <= 1:
        for folder in subjects:
            yield evaluate_subject(folder, s)
        return
    threads = max(1, (os.cpu_count() or 1) // jobs)
    saved = {k: os.environ.get(k) for k in ("RAYON_NUM_THREADS", "OMP_NUM_THREADS")}
    # spawn, never fork: the parent's Rust thread pool may be running (ARCHITECTURE.md)
    os.environ.update(RAYON_NUM_THREADS=str(threads), OMP_NUM_THREADS=str(threads))
    try:
        with ProcessPoolExecutor(
            jobs, mp_context=multiprocessing.get_context("spawn"), initializer=_init_worker,
            initargs=(threads,),
        ) as pool:  # fmt: skip
            futures = [pool.submit(evaluate_subject, f, s) for f in subjects]
            for fut in as_completed(futures):
                yield fut.result()
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _fmt(metric: str, value: float | None) -> str:
    if value is None or not math.isfinite(value):
        return "   n/a"
    metric = "IoU" if metric.startswith("IoU") else metric
    _, _, scale, unit = METRICS[metric]
    return f"{scale * value:6.1f}{unit.strip()}" if unit else f"{value:6.3f}"


def _line(res: Result) -> str:
    if res.error is not None:
        return f"{res.subject:>8}  FIT FAILED: {res.error}"
    parts = []
    for view in THREE_QUARTER_VIEWS:
        v = res.views.get(view, {})
        if "error" in v:
            parts.append(f"{SHORT[view]}: FAILED ({v['error']})")
            continue
        parts.append(
            f"{SHORT[view]}: IoU {_fmt('IoU', v['iou'])} outline {_fmt('outline', v['outline'])}"
            f" ({100 * (v['outline_signed'] or math.nan):+5.1f}) NCC {_fmt('NCC', v['ncc'])}"
        )
    psnr = "/".join(f"{res.psnr[k]:.1f}" for k in PSNR_VIEWS) if res.psnr else "n/a"
    parts.append(f"PSNR f/l/r {psnr} dB")
    if res.alignment:
        err = "/".join(f"{100 * res.alignment[k]:.1f}" for k in ("left", "right"))
        parts.append(f"profile alignment error l/r {err} %")
    fit = "cached" if res.cached else f"fit {res.fit_seconds:.1f} s"
    warned = "".join(f"\n{'':>10}warning: {w}" for w in res.warnings)
    return f"{res.subject:>8}  " + "  |  ".join(parts) + f"  ({fit}){warned}"


def summarize(results: list[Result]) -> dict[str, Any]:
    """Means, medians and the worst five of every figure, and the failures."""
    out: dict[str, Any] = {
        "subjects": len(results),
        "fit_failures": {r.subject: r.error for r in results if r.error is not None},
        "view_failures": {
            f"{r.subject}:{SHORT.get(k, k)}": v["error"]
            for r in results for k, v in r.views.items() if "error" in v
        },
    }  # fmt: skip
    for name, (key, larger_better, _, _) in METRICS.items():
        vals = [
            (f"{r.subject}:{SHORT[k]}", float(v[key]))
            for r in results for k, v in r.views.items()
            if k in SHORT and v.get(key) is not None
        ]  # fmt: skip
        vals = [(n, x) for n, x in vals if math.isfinite(x)]
        entry: dict[str, Any] = {"views": len(vals)}
        if vals:
            xs = [x for _, x in vals]
            worst = sorted(vals, key=lambda t: t[1], reverse=not larger_better)[:5]
            entry.update(
                mean=statistics.fmean(xs), median=statistics.median(xs),
                worst=[{"view": n, "value": x} for n, x in worst],
            )  # fmt: skip
            if key == "outline":
                entry["above_10_percent"] = sum(x > 0.10 for x in xs)
        out[name] = entry

    # where the IoU is lost (facers.evaluate.silhouette_losses), mean over the views
    losses = [v["losses"] for r in results for k, v in r.views.items()
              if k in SHORT and v.get("losses")]  # fmt: skip
    if losses:
        means = {k: statistics.fmean(x[k] for x in losses) for k in losses[0]}
        ranked = dict(sorted(means.items(), key=lambda kv: -kv[1]))
        out["IoU lost"] = {"views": len(losses), "mean": ranked}

    # where the fit does not reproduce its own profile (a broken fit) there is no answer to
    # check the alignment against: those profiles are listed, not averaged
    errs = [
        (f"{r.subject}:{k}", x, r.psnr.get(k, math.nan))
        for r in results for k, x in r.alignment.items()
    ]  # fmt: skip
    if errs:
        xs = [x for _, x, p in errs if p >= ALIGNMENT_CHECK_PSNR]
        entry: dict[str, Any] = {
            "profiles": len(xs),
            "left_out": {n: {"error": x, "psnr_db": p} for n, x, p in errs
                         if not p >= ALIGNMENT_CHECK_PSNR},
        }  # fmt: skip
        if xs:
            kept = [(n, x) for n, x, p in errs if p >= ALIGNMENT_CHECK_PSNR]
            entry.update(
                mean=statistics.fmean(xs), median=statistics.median(xs),
                above_3_percent=sum(x > 0.03 for x in xs),
                worst=[{"view": n, "value": x} for n, x in sorted(kept, key=lambda t: -t[1])[:5]],
            )  # fmt: skip
        out["profile alignment error"] = entry

    # the placement judged by the photo's eyes (--check-eyes): the mean over the eyes found
    eyes = [
        (f"{r.subject}:{SHORT[k]}",
         statistics.fmean(e for e in v["eye_placement"] if e is not None))
        for r in results for k, v in r.views.items()
        if k in SHORT and any(e is not None for e in v.get("eye_placement") or ())
    ]  # fmt: skip
    none = [
        f"{r.subject}:{SHORT[k]}"
        for r in results
        for k, v in r.views.items()
        if k in SHORT and v.get("eye_placement") and all(e is None for e in v["eye_placement"])
    ]
    if eyes or none:
        xs = [x for _, x in eyes] or [math.nan]
        out["eye placement error"] = {
            "views": len(eyes), "no_eye_near": none,
            "mean": statistics.fmean(xs), "median": statistics.median(xs),
            "above_5_percent": sum(x > 0.05 for x in xs),
            "worst": [{"view": n, "value": x} for n, x in sorted(eyes, key=lambda t: -t[1])[:5]],
        }  # fmt: skip

    # the placement's lead over its best rival (small: two places score alike), and how far it
    # moves with a slightly other render (--check-stability)
    views = [(f"{r.subject}:{SHORT[k]}", v) for r in results for k, v in r.views.items()
             if k in SHORT and "error" not in v]  # fmt: skip
    margins = [(n, v["placement_margin"]) for n, v in views
               if v.get("placement_margin") is not None]  # fmt: skip
    if margins:
        xs = [x for _, x in margins]
        smallest = sorted(margins, key=lambda t: t[1])[:5]
        out["placement margin"] = {
            "views": len(xs), "median": statistics.median(xs),
            "smallest": [{"view": n, "value": x} for n, x in smallest],
        }  # fmt: skip
    jumps = [(n, v["placement_jump"]) for n, v in views if v.get("placement_jump") is not None]
    if jumps:
        xs = [x for _, x in jumps]
        out["placement jump"] = {
            "views": len(xs), "median": statistics.median(xs), "threshold": STABILITY_JUMP,
            "jumped": [{"view": n, "value": x} for n, x in sorted(jumps, key=lambda t: -t[1])
                       if x > STABILITY_JUMP],
        }  # fmt: skip

    def key(t: tuple[str, float]) -> float:
        return t[1]

    for view in PSNR_VIEWS:
        vals = [(r.subject, r.psnr[view]) for r in results if view in r.psnr]
        if vals:
            xs = [x for _, x in vals]
            out[f"PSNR {view}"] = {
                "subjects": len(xs), "mean": statistics.fmean(xs),
                "median": statistics.median(xs),
                "worst": [{"subject": n, "value": x} for n, x in sorted(vals, key=key)[:5]],
            }  # fmt: skip
    return out


def _print_summary(summary: dict[str, Any]) -> None:
    fitted = summary["subjects"] - len(summary["fit_failures"])
    print(f"\n{fitted} of {summary['subjects']} subjects fitted", end="")
    nviews = len(summary["view_failures"])
    print(f"; {nviews} view(s) failed" if nviews else "")
    for name in METRICS:
        e = summary.get(name, {})
        if not e.get("views"):
            print(f"{name:>8}: no view measured")
            continue
        worst = ", ".join(f"{w['view']} {_fmt(name, w['value']).strip()}" for w in e["worst"])
        extra = (
            f"; above 10 %: {e['above_10_percent']} of {e['views']}" if name == "outline" else ""
        )
        print(
            f"{name:>8}: mean {_fmt(name, e['mean']).strip()}  median "
            f"{_fmt(name, e['median']).strip()}  over {e['views']} views{extra}; worst: {worst}"
        )
    e = summary.get("IoU lost")
    if e:
        parts = [f"{k} {v:.3f}" for k, v in list(e["mean"].items())[:8]]
        print(f"IoU lost (mean over {e['views']} views, of 1 − IoU; region/column/whose "
              f"pixels): " + ", ".join(parts))  # fmt: skip
    for view in PSNR_VIEWS:
        e = summary.get(f"PSNR {view}")
        if e:
            worst = ", ".join(f"{w['subject']} {w['value']:.1f}" for w in e["worst"])
            print(
                f"PSNR {view:>5}: mean {e['mean']:.2f} dB  median {e['median']:.2f} dB over "
                f"{e['subjects']} subjects; worst: {worst}"
            )
    e = summary.get("profile alignment error")
    if e and e.get("profiles"):
        worst = ", ".join(f"{w['view']} {100 * w['value']:.1f} %" for w in e["worst"])
        print(
            f"profile alignment error: mean {100 * e['mean']:.2f} %  median "
            f"{100 * e['median']:.2f} % of the head height over {e['profiles']} profiles; above "
            f"3 %: {e['above_3_percent']}; worst: {worst}; left out ({len(e['left_out'])}, the "
            f"fit's own PSNR there below {ALIGNMENT_CHECK_PSNR:g} dB): " + ", ".join(e["left_out"])
        )
    e = summary.get("eye placement error")
    if e:
        worst = ", ".join(f"{w['view']} {100 * w['value']:.1f} %" for w in e["worst"])
        print(
            f"eye placement error: mean {100 * e['mean']:.2f} %  median {100 * e['median']:.2f} %"
            f" of the head height over {e['views']} views with an eye found; above 5 %: "
            f"{e['above_5_percent']}; worst: {worst}; no eye found near the render's "
            f"({len(e['no_eye_near'])}: misplaced by more than {100 * EYE_SEARCH:g} %, or not "
            f"detected): " + ", ".join(e["no_eye_near"])
        )
    e = summary.get("placement margin")
    if e:
        small = ", ".join(f"{w['view']} {w['value']:.3f}" for w in e["smallest"])
        print(f"placement margin (the score's lead over the best shift at least "
              f"{RIVAL_DISTANCE:g} head heights away): median {e['median']:.3f} over {e['views']} "
              f"views; smallest: {small}")  # fmt: skip
    e = summary.get("placement jump")
    if e:
        jumped = ", ".join(f"{w['view']} {100 * w['value']:.1f} %" for w in e["jumped"])
        print(f"placement jump (the eyes' movement on the photo, render 0.5 % smaller/larger, "
              f"1° less/more): median {100 * e['median']:.2f} % of the head height over "
              f"{e['views']} views; above {100 * e['threshold']:g} %: {len(e['jumped'])}"
              + (f" ({jumped})" if jumped else ""))  # fmt: skip
    for subject, err in summary["fit_failures"].items():
        print(f"  fit failed {subject}: {err}")
    for view, err in summary["view_failures"].items():
        print(f"  view failed {view}: {err}")


def _label(res: Result, view: str) -> str:
    v = res.views.get(view, {})
    if "error" in v or res.error:
        return f"{res.subject} {SHORT[view]}: failed"
    return (
        f"{res.subject} {SHORT[view]}  IoU {v['iou']:.3f}  outline {100 * v['outline']:.1f}%"
        f"  NCC {(v['ncc'] if v['ncc'] is not None else math.nan):.2f}"
    )


def _rows(
    res: Result, size: int, views: tuple[str, ...] = tuple(THREE_QUARTER_VIEWS)
) -> list[np.ndarray]:
    """One labelled row of tiles per view, ``size`` pixels high."""
    band = max(14, size // 12)
    out = []
    for view in views:
        if res.error is not None:
            tiles = [sheets.failure_tile(f"{res.subject}: fit failed: {res.error}", size, 5)]
        else:
            tiles = [sheets.to_height(t, size) for t in res.tiles.get(view, [])]
        out.append(sheets.labelled(tiles, _label(res, view), band))
    return out


def write_sheets(results: list[Result], out: Path) -> list[Path]:
    """Every subject's sheet, the sheet of all, and the ten worst views by outline and NCC."""
    written = []
    for res in results:
        path = out / "sheets" / f"{res.subject}.png"
        sheets.write_png(path, sheets.stack(_rows(res, TILE)))
        written.append(path)
    small = []
    for res in results:
        cells = []
        for view in THREE_QUARTER_VIEWS:
            tiles = res.tiles.get(view, [])[:3]
            if res.error is not None or len(tiles) < 3:
                cells.append(sheets.failure_tile(f"{res.subject} {SHORT[view]} failed", SMALL, 3))
            else:
                cells.append(np.hstack([sheets.to_height(t, SMALL) for t in tiles]))
        label = f"{res.subject}  " + "   ".join(
            _label(res, v).split("  ", 1)[-1] for v in THREE_QUARTER_VIEWS
        )
        small.append(
            sheets.labelled(
                [np.hstack(cells)], label if res.error is None else f"{res.subject} failed", 13
            )
        )
    sheets.write_png(out / "all.png", sheets.stack(small, columns=3))
    written.append(out / "all.png")
    ok = [(r, v) for r in results if r.error is None for v in THREE_QUARTER_VIEWS
          if "error" not in r.views.get(v, {"error": ""})]  # fmt: skip
    for name, key, reverse in (("outline", "outline", True), ("ncc", "ncc", False)):
        ranked = sorted(
            (rv for rv in ok if rv[0].views[rv[1]].get(key) is not None),
            key=lambda rv: rv[0].views[rv[1]][key], reverse=reverse,
        )[:10]  # fmt: skip
        rows = [_rows(r, 200, (v,))[0] for r, v in ranked]
        sheets.write_png(out / f"worst_{name}.png", sheets.stack(rows))
        written.append(out / f"worst_{name}.png")
    return written


def main() -> int:
    doc = __doc__ or ""
    run_at = doc.find("Run (from the repository")
    ap = argparse.ArgumentParser(
        description=doc.split("\n\n")[0].replace("\n", " "),
        epilog=doc[run_at : doc.find("``--out DIR``", run_at)].strip() if run_at >= 0 else None,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("folder", help="subjects' folders, each with the five photos (frll50's layout)")
    ap.add_argument("--subjects", help="comma-separated folder names (default: all)")
    ap.add_argument(
        "--jobs", type=int, default=1, help="fits at once, in spawn workers (default 1)"
    )
    ap.add_argument("--out", help="folder for novel_view.json and the contact sheets")
    ap.add_argument("--fits", help="folder caching the fits (.face), reused when options match")
    ap.add_argument(
        "--option", action="append", default=[], metavar="NAME=VALUE",
        help="a customize() option (a Python literal, or text), repeatable",
    )  # fmt: skip
    ap.add_argument(
        "--texture-option", action="append", default=[], metavar="NAME=VALUE",
        help="an apply_texture() option, repeatable",
    )  # fmt: skip
    ap.add_argument("--yaw", type=float, default=THREE_QUARTER_YAW, help="degrees (default 45)")
    ap.add_argument(
        "--no-features", action="store_true",
        help="place by the face-side outline only (no features)",
    )  # fmt: skip
    ap.add_argument(
        "--no-placement", action="store_true",
        help="search every shift (default: the head near where the profile photo shows it, "
        "facers.evaluate.PLACEMENT_WINDOW)",
    )  # fmt: skip
    ap.add_argument(
        "--check-alignment", action="store_true",
        help="also align each face to its own profile photos, where the answer is known",
    )  # fmt: skip
    ap.add_argument(
        "--check-eyes", action="store_true",
        help="also measure each aligned view's eyes against the photo's (OpenCV's Haar eye "
        "cascade; benches/_eye_check.py)",
    )  # fmt: skip
    ap.add_argument(
        "--check-stability", action="store_true",
        help="also place each view again with the render 0.5 %% smaller/larger and turned 1° "
        "less/more, and report how far its eyes move on the photo",
    )  # fmt: skip
    args = ap.parse_args()
    root = Path(args.folder)
    if not root.is_dir():
        print(f"{root}: not a folder", file=sys.stderr)
        return 2
    need = INPUTS + TRUTHS
    subjects = sorted(p for p in root.iterdir() if all((p / f).is_file() for f in need))
    if args.subjects:
        wanted = [s.strip() for s in args.subjects.split(",") if s.strip()]
        missing = [w for w in wanted if w not in {p.name for p in subjects}]
        if missing:
            print(f"--subjects: no complete subject folder {', '.join(missing)} in {root}",
                  file=sys.stderr)  # fmt: skip
            return 2
        subjects = [p for p in subjects if p.name in wanted]
    if not subjects:
        print(f"no subject folders with {', '.join(need)} under {root}", file=sys.stderr)
        return 2
    if args.jobs < 1:
        print("--jobs: must be at least 1", file=sys.stderr)
        return 2
    out = Path(args.out) if args.out else None
    if args.fits:
        Path(args.fits).mkdir(parents=True, exist_ok=True)
    s = Settings(
        yaw=abs(args.yaw), check_alignment=args.check_alignment, check_eyes=args.check_eyes,
        check_stability=args.check_stability,
        fit_options=_options(args.option, "--option"),
        texture_options=_options(args.texture_option, "--texture-option"), fits=args.fits,
        features=not args.no_features, placement=not args.no_placement, tiles=out is not None,
    )  # fmt: skip
    fit_opts = s.fit_options or "default"
    tex_opts = s.texture_options or "default"
    print(f"{len(subjects)} subjects from {root}; yaw ±{s.yaw:g}°; fit options {fit_opts}; "
          f"texture options {tex_opts}")  # fmt: skip
    t0 = time.perf_counter()
    results = []
    for res in run(subjects, s, args.jobs):
        print(_line(res), flush=True)
        results.append(res)
    results.sort(key=lambda r: r.subject)
    summary = summarize(results)
    _print_summary(summary)
    print(f"({time.perf_counter() - t0:.0f} s)")
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        report = {
            "date": datetime.date.today().isoformat(),
            "command": " ".join(sys.argv),
            "facers": facers.__version__,
            "settings": {
                "yaw": s.yaw, "fit_options": s.fit_options, "texture_options": s.texture_options,
                "features": s.features, "placement": s.placement,
            },
            "summary": summary,
            "subjects": [r.to_json() for r in results],
        }  # fmt: skip
        (out / "novel_view.json").write_text(json.dumps(report, indent=1, default=repr))
        for path in [out / "novel_view.json", *write_sheets(results, out)]:
            print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
