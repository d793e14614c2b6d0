"""Real photos (issues 4 and 17): the fitted face's landmarks and profile line against the
photos, per subject, with the worst subjects listed.

For every sub-folder of FOLDER (default ``../shared/faces/frll50``, 50 people; the four of
``../shared/faces/frll`` are a subset) holding ``front.jpg``, ``profile_left.jpg``,
``profile_right.jpg`` and ``front.tem`` (FRL template, see ``benches/eval_keypoints.py`` for the
indices), :func:`facers.customize` runs with automatic keypoints; the fitted face's eye corners,
mouth corners, subnasale ("nose_tip" of the template) and chin are projected into the front
photo and compared with the template points, in pixels and in % of the inter-ocular (pupil)
distance. The profile line (``side_contour``) projected into each side photo is compared with
the photo's silhouette from the forehead to the chin: the mean horizontal distance to the
silhouette's face-side edge on the line's rows, in % of the head height. The summary gives the
means, medians and the worst five of each figure and the subjects over issue 17's bounds.
Issue 17's thresholds: landmarks ≤ 4 % IOD (mean) and none above 8 %, profile ≤ 1.5 % of the
head height (mean) and no profile above 3 %. Exit status 1 when a threshold is missed or a fit
fails.

The default front detector (:class:`facers.landmarks.LearnedDetector`) was trained on every
person of FRLL-50: its landmark figure there is in-sample. ``--models DIR`` detects each person
with the fold model of ``benches/eval_landmarks.py`` trained without them (cross-validated,
``DIR/fold<f>of<K>.npz``, trained and kept there when missing): the figure for people it has not
seen.

Run: ``PYTHONPATH=python python3 benches/eval_frll_fit.py [FOLDER] [--option NAME=VALUE]
[--models DIR] [--subjects 001,005]`` (``--faces DIR``: measure the faces ``DIR/<subject>.face``
instead of fitting again, e.g. the fits ``benches/eval_novel_view.py --fits DIR`` cached; their
options are theirs, not ``--option``'s; a subject without one is reported as skipped).

Measured 2026-12-24 on all 50 of FRLL-50 with the day's defaults (eye snakes, shape prior,
learned front keypoints cross-validated: ``--models``): 50 of 50 fit; landmarks a mean 2.40 %
IOD (median 2.24; worst 099 4.4, 005 3.8, 003 3.5, 092 3.4, 126 3.4; none above 8 %); profile
line **1.30 %** of the head height (median 1.24; to the nearest outline point 0.91 %; worst
profile 061 2.7, 021 2.5, 096 2.4, 045 2.2, 066 2.0; none above 3 %): issue 17's bounds met.
Before the profile's forehead and profile line were matched (:mod:`facers.fit.silhouettes`,
"The profile line"), the same day: landmarks 2.40 % (median 2.18), profile 1.95 % (median
1.85; nine profiles above 3 %, worst 092 3.8, 061 3.4, 069 3.4, 045 3.4, 115 3.3); by stretch
(mean signed, % of the head height; + in front of the photo's) forehead −2.45 → −0.88, nose
−0.81 → −0.66, under the nose −5.29 → −3.30, lips −2.59 → −1.68, chin −0.57 → −0.67. (The
day before: profile 1.81 % before the front's skull top was made to reach the profiles, 1.94 %
after.) The summary's "by stretch" line gives each stretch's share of the mean and its mean
signed distance (:func:`profile_points`).

Measured on the four FRLL subjects before the learned detector, the prior and issue 17's
normalization (both issue 4 thresholds met): landmarks 4.4 % IOD (worst the mouth
corners and chin of 037, 9–17 %), profile 1.75 % of the head height (025's right profile worst,
2.7 %; 1.78 % before the profile's eye corner constrained its landmark, 1.71 % with eq. 3's
exact interpolation and the profile eye corner at the iris's edge, 1.96 % before the generic
head's eye opening was lowered below the pupil, 1.82 % before profiles pitched differently
were turned to their mean); to the nearest point of the
silhouette's outline 1.35 % (the row-wise measure counts the profile's run under the nose,
30–55 px behind the nose tip's edge on those rows). What did it,
from 10.9 % and 3.31 %: the head pitched to the profiles' pose (4–14° here), the ears
registered, the detected keypoints constraining their landmarks (with a 0.1 head-height bound:
the outer eye and mouth corners lie up to that far from the generic's) and the profiles whose
outline matched poorly (13–37 % of the rim vertices tried) matched again with a wider reach and
a looser normal test.
"""

from __future__ import annotations

import argparse
import ast
import sys
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from eval_keypoints import PUPILS, TEM_INDEX, read_tem
from facers.fit import customize
from facers.fit.keypoints import FRONT_LANDMARKS
from facers.fit.photos import load_photo, segment_foreground
from facers.projection import PHOTO_VIEWS as VIEWS

LANDMARK_LIMIT = 0.04  # of the IOD, the mean
LANDMARK_MAX = 0.08  # of the IOD, every subject
PROFILE_LIMIT = 0.015  # of the head height, the mean
PROFILE_MAX = 0.03  # of the head height, every profile
WORST = 5


#: The profile line's stretches (:func:`profile_points`), by the fitted face's landmarks: from
#: the brows' row to the outer eye corner, to the nose tip, to the subnasale, to the lower lip,
#: to the chin.
REGIONS = ("forehead", "nose", "under the nose", "lips", "chin")


def profile_points(
    face: facers.Face, view: str, photo: np.ndarray, nearest: bool = False
) -> list[tuple[str, float]]:
    """Each measured point of the projected profile line (``side_contour``) on the rows from
    the brows to the chin, in the line's front half: its stretch (:data:`REGIONS`) and its
    distance to the silhouette's face-side edge on its row over the head height (top to chin,
    original pixels), signed: positive in front of the photo's profile, negative behind it.

    With ``nearest``, the distance of each profile point to the nearest point of the
    silhouette's outline instead (curve to curve; unsigned): the row-wise distance is large
    where the profile runs nearly along a row, under the nose (columella to subnasale) and
    under the chin, where the silhouette's edge on that row is the nose tip's or the chin's."""
    mask = segment_foreground(photo)
    if nearest:
        m8 = mask.astype(np.uint8)
        outline = m8 - cv2.erode(m8, np.ones((3, 3), np.uint8))
        to_outline = cv2.distanceTransform(1 - outline, cv2.DIST_L2, 5)
    # the skull's: a hair layer raises the head top, not the profile's height
    v = np.asarray(getattr(face, "skull", face.vertices), np.float64)
    ids = face.feature_lines["side_contour"]
    lm = face.landmarks
    pts = face.project(view, v[ids])

    def at(name: str) -> np.ndarray:
        return face.project(view, v[[lm[name]]])[0]

    top_r, chin_r = at("head_top")[1], at("chin")[1]
    nose_c, back_c = at("nose_tip")[0], at("back_of_head")[0]
    eye = "eye_outer_L" if view == "left" else "eye_outer_R"
    bounds = [at(n)[1] for n in (eye, "nose_tip", "subnasale", "lower_lip_mid")]
    brow_r = top_r + 0.35 * (chin_r - top_r)
    height = max(chin_r - top_r, 1.0)
    face_side = -1 if nose_c < back_c else 1  # the nose's direction along columns
    out: list[tuple[str, float]] = []
    for c, r in pts:
        if not brow_r <= r <= chin_r:
            continue
        if abs(c - nose_c) > abs(c - back_c):  # the back half of the profile line
            continue
        region = REGIONS[int(np.searchsorted(bounds, r))]
        ri = min(max(round(r), 0), mask.shape[0] - 1)
        if nearest:
            d = float(to_outline[ri, min(max(round(c), 0), mask.shape[1] - 1)])
            out.append((region, d / height))
            continue
        cols = np.flatnonzero(mask[ri])
        if len(cols) == 0:
            continue
        edge = cols.min() if face_side < 0 else cols.max()
        out.append((region, float(c - edge) * face_side / height))
    return out


def profile_error(face: facers.Face, view: str, photo: np.ndarray, nearest: bool = False) -> float:
    """Mean |column of the projected profile − silhouette's face-side edge| over the profile's
    rows from the brows to the chin, over the head height (:func:`profile_points`; with
    ``nearest``, to the nearest point of the outline). The threshold applies to the row-wise
    measure."""
    pts = profile_points(face, view, photo, nearest)
    return float(np.mean([abs(e) for _, e in pts])) if pts else float("nan")


def fold_detectors(root: Path, models: str, k: int) -> dict[str, Any]:
    """Person → the learned detector of the fold model of ``benches/eval_landmarks.py``
    trained without them (read from, or trained and kept in, ``models``)."""
    from eval_landmarks import fold_model, folds
    from facers.landmarks import LearnedDetector, load_frl_folder

    names, images, points = load_frl_folder(root)
    out: dict[str, Any] = {}
    for f, test in enumerate(folds(len(names), k)):
        det = LearnedDetector(fold_model(names, images, points, k, f, Path(models)))
        out.update({names[i]: det for i in test})
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "folder", nargs="?",
        default=str(Path(__file__).resolve().parents[2] / "shared/faces/frll50"),
    )  # fmt: skip
    ap.add_argument(
        "--option", action="append", default=[], metavar="NAME=VALUE",
        help="a customize() option, e.g. silhouettes=False (a Python literal)",
    )  # fmt: skip
    ap.add_argument(
        "--faces", metavar="DIR",
        help="measure DIR/<subject>.face instead of fitting again (skip subjects without one)",
    )  # fmt: skip
    ap.add_argument("--models", help="cross-validated front keypoints: fold models kept here")
    ap.add_argument("--folds", type=int, default=5, help="folds of --models (default 5)")
    ap.add_argument("--subjects", help="comma-separated folder names (default: all)")
    args = ap.parse_args()
    options = {k: ast.literal_eval(v) for k, v in (o.split("=", 1) for o in args.option)}
    root = Path(args.folder)
    files = ("front.jpg", "profile_left.jpg", "profile_right.jpg", "front.tem")
    subjects = sorted(p for p in root.iterdir() if all((p / f).is_file() for f in files))
    if args.subjects:
        wanted = set(args.subjects.split(","))
        subjects = [p for p in subjects if p.name in wanted]
    if not subjects:
        print(f"no subjects with {', '.join(files)} under {root}", file=sys.stderr)
        return 2
    detectors = fold_detectors(root, args.models, args.folds) if args.models else {}
    names = list(TEM_INDEX)
    print("subject " + " ".join(f"{n[:11]:>11}" for n in names) + "  mean %IOD  mean px"
          "  profile L/R %head  (nearest)")  # fmt: skip
    ok = True
    lm_means: dict[str, float] = {}
    prof_means: dict[str, float] = {}
    prof_worst: dict[str, float] = {}
    near_means: list[float] = []
    failed: list[str] = []
    region_sum: dict[str, list[tuple[float, float]]] = {name: [] for name in REGIONS}
    for subj in subjects:
        photos = [subj / f for f in files[:3]]
        tem = read_tem(subj / "front.tem")
        iod = float(np.linalg.norm(tem[PUPILS[0]] - tem[PUPILS[1]]))
        cached = Path(args.faces) / f"{subj.name}.face" if args.faces else None
        if cached is not None and not cached.is_file():
            print(f"{subj.name:>7} skipped: no {cached}")
            continue
        try:
            if cached is not None:
                face = facers.load(cached)
            else:
                chosen = {"detector": detectors[subj.name]} if subj.name in detectors else {}
                face = customize(*photos, **{"texture": False, **chosen, **options})
        except facers.FacersError as exc:
            print(f"{subj.name:>7} FAILED: {exc}")
            failed.append(subj.name)
            ok = False
            continue
        v = face.vertices.astype(np.float64)
        got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in names]])
        px = np.linalg.norm(got - tem[[TEM_INDEX[n] for n in names]], axis=1)
        pairs = zip(VIEWS[1:], photos[1:], strict=True)
        sides = [(view, load_photo(path, view)) for view, path in pairs]
        points = [profile_points(face, view, photo) for view, photo in sides]
        prof = [float(np.mean([abs(e) for _, e in p])) if p else float("nan") for p in points]
        for p in points:
            for name in REGIONS:
                e = [x for g, x in p if g == name]
                region_sum[name].append((sum(abs(x) for x in e) / max(len(p), 1),
                                         float(np.mean(e)) if e else float("nan")))  # fmt: skip
        near = [profile_error(face, view, photo, nearest=True) for view, photo in sides]
        lm_means[subj.name] = float(px.mean()) / iod
        prof_means[subj.name] = float(np.nanmean(prof))
        prof_worst[subj.name] = float(np.nanmax(prof))
        near_means.append(float(np.nanmean(near)))
        print(
            f"{subj.name:>7} " + " ".join(f"{100 * e / iod:10.1f}%" for e in px)
            + f"  {100 * px.mean() / iod:8.1f}  {px.mean():7.1f}"
            + f"  {100 * prof[0]:5.2f} {100 * prof[1]:5.2f}"
            + f"  ({100 * near[0]:.2f} {100 * near[1]:.2f})",
            flush=True,
        )  # fmt: skip
    if lm_means:
        lm, pr = float(np.mean(list(lm_means.values()))), float(np.mean(list(prof_means.values())))
        print(
            f"mean: landmarks {100 * lm:.2f} % IOD (median "
            f"{100 * float(np.median(list(lm_means.values()))):.2f}; limit "
            f"{100 * LANDMARK_LIMIT:.0f} %), profile {100 * pr:.2f} % of head height (median "
            f"{100 * float(np.median(list(prof_means.values()))):.2f}; limit "
            f"{100 * PROFILE_LIMIT:.1f} %; to the nearest outline point "
            f"{100 * float(np.mean(near_means)):.2f} %)"
        )
        print("profile line by stretch (share of the mean; mean signed, + in front of the photo): "
              + "; ".join(f"{name} {100 * np.mean([a for a, _ in region_sum[name]]):.2f} "
                          f"({100 * np.nanmean([b for _, b in region_sum[name]]):+.2f})"
                          for name in REGIONS))  # fmt: skip
        for label, values in (("landmarks % IOD", lm_means), ("profile % head (worse side)",
                                                              prof_worst)):  # fmt: skip
            ranked = sorted(values.items(), key=lambda kv: -kv[1])[:WORST]
            print(f"worst {WORST} {label}: " + ", ".join(f"{s} {100 * e:.2f}" for s, e in ranked))
        over_lm = sorted(s for s, e in lm_means.items() if e > LANDMARK_MAX)
        over_pr = sorted(s for s, e in prof_worst.items() if e > PROFILE_MAX)
        print(f"landmarks above {100 * LANDMARK_MAX:.0f} %: {len(over_lm)} "
              f"({', '.join(over_lm) or 'none'}); a profile above {100 * PROFILE_MAX:.0f} %: "
              f"{len(over_pr)} ({', '.join(over_pr) or 'none'})")  # fmt: skip
        ok = ok and lm <= LANDMARK_LIMIT and pr <= PROFILE_LIMIT and not over_lm and not over_pr
    print(f"fitted {len(lm_means)} of {len(lm_means) + len(failed)}; failed: "
          f"{', '.join(failed) or 'none'}")  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
