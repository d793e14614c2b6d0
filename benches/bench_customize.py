"""Accuracy and speed of :func:`facers.customize` on synthetic subjects (issue 4's targets).

For each seed a synthetic subject is rendered at ``--size`` (default 1024²) and fitted twice:
with the automatic keypoints, and with its true keypoints given as user keypoints
(:func:`facers.fit.truth.subject_keypoints`: what a user correcting every keypoint would give),
which separates the fit from the keypoint detection. Per mode it prints

- the RMS vertex error of the fit and of eq. 1 alone (:data:`EQ1_ONLY`: the generic head scaled
  and aligned, nothing interpolated, no snakes, no prior), against the subject's true vertices
  read back through the fit's own projections (:func:`facers.fit.truth.subject_truth`; the fit
  keeps the generic head's units), their ratio (target ≤ 30 %) and the fit's error as % of
  the head height (target ≤ 0.3 %); with the prior also the prior's head alone (its MAP fit,
  before eq. 3) and how many subjects' rows chose none of its modes
  (:mod:`facers.prior.model`, "How many modes");
- both errors by region of the head (:func:`regions`: face, cheeks, sides, back, crown, neck,
  and the inner parts: eyes, teeth, the mouth's inside), each region's squared error as a
  share of eq. 1's mean squared error (they add up to (fit/eq. 1)²);
- the mean distance of the fitted feature lines to their true projections (pixels of the original
  photos; each line in the views where it is a contour: front lines in the front photo, side
  lines in the side photos, x ≥ 0 vertices in ``left`` and x < 0 in ``right``; target ≤ 2 px).

Finally the wall time of the whole ``facers fit`` process (``python -m facers fit`` on PNG
files, automatic keypoints; subprocess start and imports included) on the first seed.

Run: ``python benches/bench_customize.py [--seeds 20] [--size 1024] [--prior ict|none]
[--detector learned|heuristic] [--oracle]`` (``--prior``: the shape prior, :mod:`facers.prior`;
``--detector``: the automatic fits' keypoint detector; ``--oracle``: true keypoints
only, the fit next to eq. 3 fed the true displacements at the same constrained vertices and
components, from the ``--prior``'s head).

Measured 2026-12-24 03:30 (20 seeds at 1024², loaded machine: times rough), fit/eq. 1 with
automatic | true keypoints; the prior's rows choosing its modes (``select_modes``) against
fitting all 100 (before):

=====================  ==============================  ==============================
``--prior``            ``--detector learned`` (default)  ``--detector heuristic``
=====================  ==============================  ==============================
``ict`` (default)      78.7 % | 44.5 % (86.8 | 55.2)     57.8 % | 44.5 % (64.4 | 55.2)
``none`` (the paper)   77.6 % | 43.6 %                   56.5 % | 43.6 %
=====================  ==============================  ==============================

With true keypoints the rows chose no mode on 17 of the 20 (their fits are the paper's); by
region, the fit's squared error as a share of eq. 1's (``ict``, true keypoints): face 3.4,
cheeks 4.5, sides 2.3, back 2.6, crown 2.6, neck 3.4, inner 1.7 (eq. 1: 9.3, 14.6, 10.7, 3.0,
7.2, 5.6, 49.6); before, with every mode, the crown's share was 8.4 and the sides' and back's
3.9 each (8 subjects). What is left with true keypoints is what no view observes (eq. 3 fed the
true displacement at every constrained vertex reached 34 % on 2026-12-23) and the rows' own
error. Automatically the learned front detector costs most: trained on real photos (FRLL-50,
where it is 2.3 % of the inter-pupil distance against the heuristic's 6.3 %), on a synthetic
render it stays near its mean face (5 subjects: mouth corners 22–28 px low, chin and cheeks 19
px low, eye corners 5–14 px high; the heuristic detector's front points are 3–10 px off), and
the face and neck carry 18.7 and 18.0 of the squared error's 62 % of eq. 1's (78.7 %²;
heuristic: 5.9 and 6.7 of 33 %).

2026-12-24 17:35, the same defaults: automatic 78.6 % (1.01 % of the head height, lines
5.52 px), true keypoints 44.4 % (0.34 %, 2.18 px). From 08:18 (the backdrop's chroma clipped
to :data:`facers.fit.side_keypoints.NEUTRAL_CHROMA_MAX`) until the profile's skin reference
became the face's own skin (:data:`facers.fit.side_keypoints.SKIN_ROWS`) seed 15's right profile
had lost its chin (781, 600 px for 729, 767; seed 15 487.7 %, the 20's 100.1 %, 1.31 %). The
learned front detector's bias on these renders, by stage (20 subjects, mean signed row error
in px, + low): its start (the mean face in OpenCV's face box) has the mouth corners at +0.7,
the chin +5, the subnasale −21 and the eye corners −15; the cascade's first stage takes them
to +27, +39, +16 and −7 … −18, the last to +17 … +22, +15, +12 and −5 … −14. Its spread over
five starts is 1.2–2.2 % of the inter-pupil distance (as on photos: it is sure of it); the
render at 1350², with noise (σ 6) or with a 5 px dark parting line painted between the lips
moves those by under 5 px. Which view's keypoints cost what (the true keypoints of some views
given, the others detected; :func:`evaluate`): true front, detected profiles 54.7 % (0.41 %,
2.65 px); detected front, true profiles 77.3 % (0.99 %, 5.33 px): the front detector is
nearly all of the gap between the automatic and the true-keypoint figures.

Earlier, 2026-12-23 (before the eye snakes; with the prior: automatic 56.9 %, 0.53 % of the head
height, lines 3.24 px; true keypoints 48.1 %, 0.37 %, 2.21 px; seed by seed the prior better on
8 of the 20 and worse on 12).

Measured without the prior, 2026-12-23 before the eye snakes and the learned detector (20 seeds,
1024²; the whole ``facers fit`` process took 2.2 s):

=================  =========  ==================  ==============================  ===========
keypoints          fit/eq.1   % of head height    lines px (eq. 1 alone)          customize
=================  =========  ==================  ==============================  ===========
automatic          53.7 %     0.51 %              2.90 (6.42)                     0.6 s
true               39.5 %     0.30 %              1.83 (5.35)                     0.5 s
=================  =========  ==================  ==============================  ===========

The ratio compares the fit with eq. 1 *on the same keypoints*, so a better keypoint can raise it:
it improves eq. 1 as well. Read it together with the absolute error. History, automatic /
true keypoints:

- 93.5 % / 97 % before the silhouette constraints; 81 % / 72 % before the ears; the ear
  registration took the true-keypoint figure from 72 % to 43 % (0.57 → 0.33 %, 3.1 → 1.8 px).
- 81.3 % (1.21 %, 6.18 px) → 61.1 % (0.82 %, 4.60 px) automatic: the generic head's eyes took
  a person's proportions and the synthetic sockets were painted (front eye corners from 28 and
  13 px off to 7–10 px), a front head top bounded as hair comes from agreeing profiles (seed 3:
  98.9 → 89.0 %), pale subjects' outer eye corners from a second colour threshold (seed 8: 96.4
  → 75.0 %), a profile eye corner found on the brow where the profiles disagree is looked for
  again (seed 11: 108 → 63 %).
- Eq. 3 with smoothing (λ per source, :data:`facers.fit.constraints.SMOOTHING`): 61.1 → 57.9 %
  (0.82 → 0.79 %, 4.60 → 4.35 px) automatic, 43.5 → 40.3 % (0.33 → 0.31 %) true. With the true
  displacement at every constrained vertex (an oracle for the measurements, interpolated
  exactly; ``--oracle``) it would be 35.3 % over the 20 subjects with true keypoints (the fit:
  40.3 %): what is left is what no constraint reaches.
- The profile eye corner at the end of the eye's white, not the iris's edge (18 px in front of
  it on every subject), and the eye chosen as the dark feature the white follows (seed 12's
  brow): 0.79 → 0.73 % of the head height, 4.35 → 3.99 px (ratio 57.9 → 60.9 %: eq. 1 gained
  more, 9.15 → 7.55 px). With the correct eye corners seed 12 measured a pitch of 3.7°, over
  the 3° then needed to pitch the head, though its pose is upright; the threshold went to 4°
  (FRLL measures 4.4–12.6°): 60.9 → 59.3 %, 0.66 %, 3.57 px.
- The generic head's eye corners where people's are (``facers.headgen.CORNER_DROP``: 0.035 and
  0.06 inter-pupil distances below the pupil, as FRLL's hand-placed ones; they were 0 and 0.045
  below): the detected front corners' row bias went from 4 to 1 px, 59.3 → 54.4 %, 0.66 →
  0.56 %, 3.57 → 3.25 px (FRLL landmarks 4.6 → 4.4 % of the IOD).
- A subject's left cheek in shadow (the light falls off where it turns away) is still cheek
  (:func:`facers.fit.front_keypoints._shaded_skin`; the skin's colour had ended it 20–24 px
  inside the silhouette on seeds 1, 6, 12, 14 and 19): their fits 10–15 % closer to the
  truth, eq. 1's 15–39 %; over the 20, 0.56 → 0.55 % and 3.25 → 3.19 px, the ratio 54.4 → 56.3 %.
- The profile eye's white taken whole (its connected pixels behind the dark feature; the walk
  along a row band lost it where its back edge runs down to a low tip): side eye corners within
  3 px on 18 of the 20 subjects (4–6 px on 0 and 4; 3–13 px before). The lower corners then
  put subjects 3 and 17's tall skulls (1.10–1.11 eye-to-chin distances above the outer corner)
  beyond the front's skull bound, so the profile got its own (``SKULL_TOP_RATIO_SIDE`` 1.135:
  synthetic 0.96–1.11, FRLL's hair 1.16–1.90): 0.55 → 0.51 %, 3.19 → 2.92 px, 56.3 → 54.2 %.
- The profile's eye corner constrains its landmark (the outer eye corner's depth and height;
  it only aligned the profile before): 54.2 → 53.7 % (0.51 %, 2.92 → 2.90 px) automatic,
  40.3 → 39.5 % (0.31 → 0.30 %) true; the oracle (``--oracle``) 35.3 → 34.4 %.
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from facers.face import Face
from facers.fit import Fit, customize
from facers.fit.mesh import skin
from facers.fit.truth import subject_keypoints, subject_truth
from numpy.typing import NDArray

#: The head's regions the error is broken down into, in the order printed.
REGIONS = ("face", "cheeks", "sides", "back", "crown", "neck", "inner")


def rms(a: Any, b: Any) -> float:
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def line_distance(face: Face, sub: facers.SyntheticSubject) -> float:
    """Mean pixel distance of the fitted lines' vertices to their true projections."""
    errs: list[NDArray[np.float64]] = []
    v = face.vertices
    for name, ids in face.feature_lines.items():
        views = face.feature_line_views[name]
        parts: list[tuple[str, NDArray[np.int64]]] = []
        if "front" in views:
            parts.append(("front", ids))
        if "side" in views:
            parts.append(("left", ids[v[ids, 0] >= -1e-3]))
            parts.append(("right", ids[v[ids, 0] <= 1e-3]))
        for view, sel in parts:
            if len(sel):
                d = face.project(view, v[sel]) - sub.project(view, sub.mesh[sel])
                errs.append(np.hypot(d[:, 0], d[:, 1]))
    return float(np.concatenate(errs).mean())


def regions(head: facers.Head) -> NDArray[np.str_]:
    """Each vertex's region of the head (:data:`REGIONS`), by its place on the generic head
    (model frame, SPEC §0; the head spans y −0.98 … 1.11, z −0.76 … 0.81): ``neck`` below
    y = −0.55, ``crown`` above y = 0.6, else ``face`` in front (z > 0.25, |x| < 0.3), ``cheeks``
    beside it (z > 0), ``back`` (z < −0.35) and ``sides`` (the ears' band) behind; ``inner``
    is every vertex off the skin (eyes, teeth, the mouth's inside), whatever its place."""
    x, y, z = np.asarray(facers.load_generic().vertices, np.float64).T
    out = np.full(len(x), "sides", dtype="<U6")
    out[z < -0.35] = "back"
    out[z > 0.0] = "cheeks"
    out[(z > 0.25) & (np.abs(x) < 0.3)] = "face"
    out[y > 0.6] = "crown"
    out[y < -0.55] = "neck"
    out[~skin(head)] = "inner"
    return out


def region_shares(
    v: Any, truth: NDArray[np.float64], labels: NDArray[np.str_], e_eq1: float
) -> dict[str, float]:
    """Each region's part of the squared vertex error, as a fraction of eq. 1's mean squared
    error (so they sum to (fit/eq. 1)²)."""
    d2 = np.sum((np.asarray(v, np.float64) - truth) ** 2, axis=1)
    return {r: float(d2[labels == r].sum() / len(d2) / e_eq1**2) for r in REGIONS}


def evaluate(
    sub: facers.SyntheticSubject, keypoints: Any, prior: str = "ict", detector: str = "learned"
) -> dict[str, Any]:
    """One subject's fit against eq. 1 on the same keypoints (module docstring); with the
    prior also the prior's head alone (its MAP fit, before eq. 3 interpolates what it leaves)."""
    photos = (sub.front, sub.left, sub.right)
    t0 = time.perf_counter()
    staged = Fit(*photos, keypoints=keypoints, texture=False, prior=prior, detector=detector)
    fit = staged.run()
    dt = time.perf_counter() - t0
    eq1 = customize(*photos, keypoints=keypoints, detector=detector, **EQ1_ONLY)
    truth = subject_truth(fit, sub)
    e_fit = rms(fit.vertices, truth)
    e_eq1 = rms(eq1.vertices, subject_truth(eq1, sub))
    labels = regions(staged.head)
    prior_fit = staged.result("deformation").prior
    return {
        "fit": e_fit,
        "eq1": e_eq1,
        "ratio": e_fit / e_eq1,
        "prior_ratio": (np.nan if prior_fit is None else rms(prior_fit.vertices, truth) / e_eq1),
        "prior_modes": np.nan if prior_fit is None else float(prior_fit.modes),
        "height_pct": 100 * e_fit / float(np.ptp(truth[:, 1])),
        "lines_px": line_distance(fit, sub),
        "lines_eq1_px": line_distance(eq1, sub),
        "seconds": dt,
        "regions": region_shares(fit.vertices, truth, labels, e_eq1),
        "regions_eq1": region_shares(eq1.vertices, subject_truth(eq1, sub), labels, e_eq1),
    }


#: eq. 1 alone, the baseline of every ratio: the generic head scaled (eq. 1) and aligned, with
#: no constraint to interpolate (no landmarks, silhouettes, ears or snakes) and no shape prior.
EQ1_ONLY: dict[str, Any] = {
    "landmarks": False, "silhouettes": False, "ears": False, "snake_lines": (), "prior": "none",
    "texture": False,
}  # fmt: skip


def oracle_ratio(sub: facers.SyntheticSubject, prior: str = "none") -> tuple[float, float]:
    """(fit, oracle) / eq. 1 with true keypoints; the oracle swaps every measured displacement
    for the subject's true one (same vertices, same observed components) and interpolates them
    exactly: what eq. 3 could reach if every measurement were perfect (with ``prior="ict"``:
    from the prior's head, fitted to the measured rows)."""
    import importlib

    from facers.deform import Constraints

    module = importlib.import_module("facers.fit.deformation")
    photos = (sub.front, sub.left, sub.right)
    kp = subject_keypoints(sub)
    fit = customize(*photos, keypoints=kp, texture=False, prior=prior)
    eq1 = customize(*photos, keypoints=kp, **EQ1_ONLY)
    truth = subject_truth(fit, sub)
    measured = module.deform

    def perfect(v1: NDArray[np.float64], cons: Constraints, **kw: Any) -> Any:
        u = np.asarray(cons.values, np.float64)
        true_u = truth[cons.indices] - v1[cons.indices]
        kw.pop("smoothing", None)
        return measured(v1, Constraints(cons.indices, np.where(np.isnan(u), np.nan, true_u)), **kw)

    module.deform = perfect
    try:
        oracle = customize(*photos, keypoints=kp, texture=False, prior=prior)
    finally:
        module.deform = measured
    e_eq1 = rms(eq1.vertices, subject_truth(eq1, sub))
    return rms(fit.vertices, truth) / e_eq1, rms(oracle.vertices, truth) / e_eq1


def cli_seconds(sub: facers.SyntheticSubject) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        folder = Path(tmp)
        args = [sys.executable, "-m", "facers", "fit"]
        for view in ("front", "left", "right"):
            path = folder / f"{view}.png"
            cv2.imwrite(str(path), cv2.cvtColor(sub.photo(view), cv2.COLOR_RGB2BGR))
            args += [f"--{view}", str(path)]
        args += ["-o", str(folder / "p.face")]
        t0 = time.perf_counter()
        subprocess.run(args, check=True, capture_output=True)
        return time.perf_counter() - t0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument(
        "--prior", choices=("ict", "none"), default="ict",
        help="customize()'s shape prior (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--detector", choices=("learned", "heuristic"), default="learned",
        help="the keypoint detector of the automatic fits (default %(default)s)",
    )  # fmt: skip
    parser.add_argument(
        "--oracle", action="store_true",
        help="instead: true keypoints, the fit against eq. 3 on perfect measurements",
    )  # fmt: skip
    args = parser.parse_args()
    if args.oracle:
        pairs = []
        for seed in range(args.seeds):
            pairs.append(oracle_ratio(facers.synthetic_subject(seed, size=args.size), args.prior))
            print(f"seed {seed:2d}: fit/eq.1 {100 * pairs[-1][0]:5.1f} % | perfect "
                  f"measurements {100 * pairs[-1][1]:5.1f} %", flush=True)  # fmt: skip
        fit_m, oracle_m = np.mean(pairs, axis=0)
        print(f"\n{args.seeds} seeds at {args.size}², prior={args.prior!r}, true keypoints: "
              f"fit/eq.1 {100 * fit_m:.1f} %,"
              f" with perfect measurements {100 * oracle_m:.1f} % [target ≤ 30 %]")  # fmt: skip
        return
    rows: dict[str, list[dict[str, Any]]] = {"auto": [], "true keypoints": []}
    first = None
    for seed in range(args.seeds):
        sub = facers.synthetic_subject(seed, size=args.size)
        first = first or sub
        for mode in rows:
            try:
                kp = None if mode == "auto" else subject_keypoints(sub)
                r = evaluate(sub, kp, args.prior, args.detector)
            except facers.FacersError as exc:
                print(f"seed {seed} {mode}: FAILED {exc}", flush=True)
                continue
            rows[mode].append(r)
            print(
                f"seed {seed:2d} {mode:14s}: fit {r['fit']:.4f} eq.1 {r['eq1']:.4f} "
                f"ratio {100 * r['ratio']:5.1f} % | {r['height_pct']:.2f} % of height | "
                + ("" if np.isnan(r["prior_modes"]) else f"modes {r['prior_modes']:.0f} | ")
                + f"lines {r['lines_px']:.2f} px (eq.1 {r['lines_eq1_px']:.2f}) | "
                f"{r['seconds']:.2f} s",
                flush=True,
            )
    print(f"\n{args.seeds} seeds at {args.size}², prior={args.prior!r}, "
          f"detector={args.detector!r}:")  # fmt: skip
    for mode, rs in rows.items():
        if not rs:
            print(f"  {mode}: no successful fit")
            continue
        m = {k: float(np.mean([r[k] for r in rs])) for k in rs[0] if not k.startswith("regions")}
        none = sum(r["prior_modes"] == 0 for r in rs)
        prior_alone = "" if np.isnan(m["prior_ratio"]) else (
            f" (the prior's head alone {100 * m['prior_ratio']:.1f} %; {none} of {len(rs)} "
            f"chose no mode)")  # fmt: skip
        print(
            f"  {mode:14s} ({len(rs)} fits): fit/eq.1 {100 * m['ratio']:.1f} % [target ≤ 30 %]"
            f"{prior_alone} | {m['height_pct']:.2f} % of head height [≤ 0.3 %] | lines "
            f"{m['lines_px']:.2f} px [≤ 2 px] (eq.1 alone {m['lines_eq1_px']:.2f} px) | "
            f"customize {m['seconds']:.2f} s"
        )
        for key, label in (("regions", "fit"), ("regions_eq1", "eq.1")):
            shares = {g: 100 * float(np.mean([r[key][g] for r in rs])) for g in REGIONS}
            print(f"    {label:5s} squared error by region, % of eq. 1's: "
                  + ", ".join(f"{g} {v:.1f}" for g, v in shares.items()))  # fmt: skip
    if first is not None:
        print(f"  facers fit (whole process, {args.size}², automatic keypoints): "
              f"{cli_seconds(first):.2f} s")  # fmt: skip


if __name__ == "__main__":
    main()
