"""The fitted face's landmarks with the learned front detector, cross-validated over people.

Usage::

    PYTHONPATH=python:benches python3 benches/eval_landmarks_fit.py [FOLDER] [--folds K]
        [--models DIR] [--option NAME=VALUE] [--detector learned|heuristic|oracle|shipped]
        [--only 001,005] [--fold F]

As ``benches/eval_frll_fit.py`` (the same measure: the fitted face's eye corners, mouth corners,
subnasale and chin projected into the front photo against ``front.tem``, in % of the inter-pupil
distance; the profile line in % of the head height), but each person is fitted with
``facers.fit.customize(..., detector=LearnedDetector(model))`` where ``model`` is the fold model
of ``benches/eval_landmarks.py`` that was trained without that person (person i, in sorted
order, is in fold i mod K). ``--detector heuristic`` fits with the heuristic keypoints (the
default detector: the baseline), ``--detector oracle`` with the hand-placed points themselves as
the learned points (what the fit makes of perfect front keypoints: the fit's own limit) and
``--detector shipped`` with the shipped model (trained on every person of FRLL-50: not an
accuracy figure on those people). People whose fit fails are listed and left out of the means.

Measured on 2026-12-23 (5 folds; ``--fold 0`` … ``--fold 4`` run separately, the rows pooled),
on the 41 of FRLL-50's people that the fit accepts today (019, 021, 036, 064, 067, 082, 087, 101
and 135 are refused by the normalization or the side keypoints with either detector): fitted
landmarks a mean **2.47 %** of the inter-pupil distance (median 2.25 %, worst 099 4.9, 003 3.8,
092 3.7, 005 3.6, 026 3.5; none above 8 %), against 6.25 % with the heuristic keypoints on the
same people (``benches/eval_frll_fit.py``; worst 070 12.5, 103 12.3, 096 11.0, 105 10.5, 092
9.7; eight above 8 %). Per point, learned / heuristic: outer eye corners 3.1 / 7.7 (right), 3.2
/ 8.0 (left), inner 2.1 / 3.7, 1.8 / 4.3, mouth corners 2.1 / 6.5, 2.3 / 6.8, subnasale 1.3 /
5.6, chin 3.9 / 7.4 (the worst: 099's and 003's chins, 15 and 13 %, where the detector puts the
menton high on a low-contrast jaw). The profile line is unchanged (median 1.89 against 1.82 %
of the head height; the means, 13 %, are those of the profiles the fit gets wrong either way).
On fold 0: ``smoothing["learned_keypoints"]`` 0.03 gave 2.29 %, 0.1 2.49 %; ``--cheeks`` 2.28 %
(not worth taking the face's width from the predicted outline).
"""

from __future__ import annotations

import argparse
import ast
import sys
import warnings
from collections.abc import Mapping
from pathlib import Path

import facers
import numpy as np
from eval_frll_fit import profile_error
from eval_landmarks import DEFAULT_FOLDER, KEY, fold_model, folds, iod_of, summary
from facers.fit import customize
from facers.fit.keypoints import FRONT_LANDMARKS, Point
from facers.fit.photos import Photo, load_photo
from facers.landmarks import POINTS, LandmarkDetector, LearnedDetector, load_frl_folder, read_tem
from facers.projection import PHOTO_VIEWS as VIEWS
from numpy.typing import NDArray

SIDE_FILES = ("profile_left.jpg", "profile_right.jpg")


class Oracle(LearnedDetector):
    """The hand-placed points as the learned detector's (the fit's limit)."""

    def __init__(self, tem: NDArray[np.float64]) -> None:
        super().__init__()
        self.tem = tem

    def front_points(self, photo: Photo) -> Mapping[str, Point] | None:
        return {n: (float(self.tem[POINTS[n]][0]), float(self.tem[POINTS[n]][1])) for n in KEY}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", default=str(DEFAULT_FOLDER))
    ap.add_argument("--folds", type=int, default=5)
    ap.add_argument("--models", help="keep and reuse the fold models in this folder")
    ap.add_argument(
        "--detector", choices=("learned", "heuristic", "oracle", "shipped"), default="learned"
    )
    ap.add_argument(
        "--option", action="append", default=[], metavar="NAME=VALUE",
        help="a customize() option, e.g. smoothing={'learned_keypoints': 0.1} (a Python literal)",
    )  # fmt: skip
    ap.add_argument("--only", help="comma-separated people to fit (the folds stay the same)")
    ap.add_argument("--cheeks", action="store_true", help="the learned outline's cheeks too")
    ap.add_argument("--fold", type=int, help="fit only the people of this fold (0 to K - 1)")
    args = ap.parse_args()
    options = {k: ast.literal_eval(v) for k, v in (o.split("=", 1) for o in args.option)}
    root = Path(args.folder)
    names, images, points = load_frl_folder(root)
    k = min(args.folds, len(names))
    cache = Path(args.models) if args.models else None
    fold_of = {i: f for f, test in enumerate(folds(len(names), k)) for i in test}
    only = set(args.only.split(",")) if args.only else None
    if args.fold is not None:
        only = (only or set(names)) & {names[i] for i in folds(len(names), k)[args.fold]}
    models: dict[int, LandmarkDetector] = {}

    print("person  " + " ".join(f"{n[:11]:>11}" for n in KEY) + "  mean %IOD  profile L/R %head")
    fitted: dict[str, float] = {}
    per_point: list[NDArray[np.float64]] = []
    profiles: list[float] = []
    failed: list[str] = []
    shipped = LearnedDetector()
    for i, s in enumerate(names):
        if only is not None and s not in only:
            continue
        subj = root / s
        tem = read_tem(subj / "front.tem")
        iod = iod_of(tem)
        detector: object = None
        if args.detector == "learned":
            f = fold_of[i]
            if f not in models:
                models[f] = fold_model(names, images, points, k, f, cache)
            detector = LearnedDetector(models[f], cheeks=args.cheeks)
        elif args.detector == "oracle":
            detector = Oracle(tem)
        elif args.detector == "shipped":
            detector = shipped
        photos = [subj / "front.jpg", *(subj / f for f in SIDE_FILES)]
        chosen = {} if detector is None else {"detector": detector}
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                face = customize(*photos, **{"texture": False, **chosen, **options})
        except facers.FacersError as exc:
            print(f"{s:>6}  FAILED: {exc}", flush=True)
            failed.append(s)
            continue
        v = face.vertices.astype(np.float64)
        got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in KEY]])
        e = np.linalg.norm(got - tem[[POINTS[n] for n in KEY]], axis=1) / iod
        sides = [
            (view, load_photo(subj / f, view))
            for view, f in zip(VIEWS[1:], SIDE_FILES, strict=True)
        ]
        prof = [profile_error(face, view, photo) for view, photo in sides]
        fitted[s] = float(e.mean())
        per_point.append(e)
        profiles.append(float(np.nanmean(prof)))
        print(
            f"{s:>6}  " + " ".join(f"{100 * x:10.1f}%" for x in e)
            + f"  {100 * e.mean():9.2f}  {100 * prof[0]:5.2f} {100 * prof[1]:5.2f}",
            flush=True,
        )  # fmt: skip
    print()
    if fitted:
        print(summary(f"fitted landmarks ({args.detector} front keypoints)", fitted))
        over = [s for s, e in fitted.items() if e > 0.08]
        print(f"people above 8 %: {len(over)} ({', '.join(over) or 'none'})")
        print("per point: " + ", ".join(
            f"{n} {100 * float(np.mean([p[j] for p in per_point])):.1f}" for j, n in enumerate(KEY)
        ))  # fmt: skip
        print(f"profile line: mean {100 * np.mean(profiles):.2f} % of the head height")
    print(f"failed fits: {len(failed)} ({', '.join(failed) or 'none'})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
