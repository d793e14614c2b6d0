"""Real photos (issue 4): the fitted face's landmarks against hand-placed ones, per subject.

For every sub-folder of FOLDER (default ``../shared/faces/frll``) holding ``front.jpg``,
``profile_left.jpg``, ``profile_right.jpg`` and ``front.tem`` (FRL template, see
``benches/eval_keypoints.py`` for the indices), :func:`facers.customize` runs with automatic
keypoints; the fitted face's eye corners, mouth corners, subnasale ("nose_tip" of the template)
and chin are projected into the front photo and compared with the template points, in pixels
and in % of the inter-ocular (pupil) distance. The profile line (``side_contour``) projected into
each side photo is compared with the photo's silhouette from the forehead to the chin: the mean
horizontal distance to the silhouette's face-side edge on the line's rows, in % of the head
height. Issue 4's thresholds: landmarks ≤ 5 % IOD (mean), profile ≤ 2 % of the head height.
Exit status 1 when a threshold is missed or a fit fails.

Run: ``PYTHONPATH=python python3 benches/eval_frll_fit.py [FOLDER] [--option NAME=VALUE]``
(``--faces DIR``: measure the faces ``DIR/<subject>.face`` instead of fitting again, e.g. the
fits ``benches/eval_novel_view.py --fits DIR`` cached; their options are theirs, not
``--option``'s; a subject without one is reported as skipped).

Measured on the four FRLL subjects (both thresholds met): landmarks 4.4 % IOD (worst the mouth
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

import cv2
import facers
import numpy as np
from eval_keypoints import PUPILS, TEM_INDEX, read_tem
from facers.fit import customize
from facers.fit.keypoints import FRONT_LANDMARKS
from facers.fit.photos import load_photo, segment_foreground
from facers.projection import PHOTO_VIEWS as VIEWS

LANDMARK_LIMIT = 0.05  # of the IOD
PROFILE_LIMIT = 0.02  # of the head height


def profile_error(face: facers.Face, view: str, photo: np.ndarray, nearest: bool = False) -> float:
    """Mean |column of the projected profile − silhouette's face-side edge| over the profile's
    rows from the brows to the chin, over the head height (top to chin, original pixels).

    With ``nearest``, the distance of each profile point to the nearest point of the
    silhouette's outline instead (curve to curve): the row-wise distance is large where the
    profile runs nearly along a row, under the nose (columella to subnasale) and under the
    chin, where the silhouette's edge on that row is the nose tip's or the chin's. The
    threshold applies to the row-wise measure."""
    mask = segment_foreground(photo)
    if nearest:
        m8 = mask.astype(np.uint8)
        outline = m8 - cv2.erode(m8, np.ones((3, 3), np.uint8))
        to_outline = cv2.distanceTransform(1 - outline, cv2.DIST_L2, 5)
    v = face.vertices.astype(np.float64)
    ids = face.feature_lines["side_contour"]
    lm = face.landmarks
    pts = face.project(view, v[ids])
    top_r = face.project(view, v[[lm["head_top"]]])[0, 1]
    chin_r = face.project(view, v[[lm["chin"]]])[0, 1]
    nose_c = face.project(view, v[[lm["nose_tip"]]])[0, 0]
    back_c = face.project(view, v[[lm["back_of_head"]]])[0, 0]
    brow_r = top_r + 0.35 * (chin_r - top_r)
    face_side = -1 if nose_c < back_c else 1  # the nose's direction along columns
    errs = []
    for c, r in pts:
        if not brow_r <= r <= chin_r:
            continue
        if abs(c - nose_c) > abs(c - back_c):  # the back half of the profile line
            continue
        ri = min(max(round(r), 0), mask.shape[0] - 1)
        if nearest:
            errs.append(float(to_outline[ri, min(max(round(c), 0), mask.shape[1] - 1)]))
            continue
        cols = np.flatnonzero(mask[ri])
        if len(cols) == 0:
            continue
        edge = cols.min() if face_side < 0 else cols.max()
        errs.append(abs(c - edge))
    return float(np.mean(errs)) / max(chin_r - top_r, 1.0) if errs else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "folder", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared/faces/frll")
    )
    ap.add_argument(
        "--option", action="append", default=[], metavar="NAME=VALUE",
        help="a customize() option, e.g. silhouettes=False (a Python literal)",
    )  # fmt: skip
    ap.add_argument(
        "--faces", metavar="DIR",
        help="measure DIR/<subject>.face instead of fitting again (skip subjects without one)",
    )  # fmt: skip
    args = ap.parse_args()
    options = {k: ast.literal_eval(v) for k, v in (o.split("=", 1) for o in args.option)}
    root = Path(args.folder)
    files = ("front.jpg", "profile_left.jpg", "profile_right.jpg", "front.tem")
    subjects = sorted(p for p in root.iterdir() if all((p / f).is_file() for f in files))
    if not subjects:
        print(f"no subjects with {', '.join(files)} under {root}", file=sys.stderr)
        return 2
    names = list(TEM_INDEX)
    print("subject " + " ".join(f"{n[:11]:>11}" for n in names) + "  mean %IOD  mean px"
          "  profile L/R %head  (nearest)")  # fmt: skip
    ok = True
    lm_means: list[float] = []
    prof_means: list[float] = []
    near_means: list[float] = []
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
                face = customize(*photos, **{"texture": False, **options})
        except facers.FacersError as exc:
            print(f"{subj.name:>7} FAILED: {exc}")
            ok = False
            continue
        v = face.vertices.astype(np.float64)
        got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in names]])
        px = np.linalg.norm(got - tem[[TEM_INDEX[n] for n in names]], axis=1)
        pairs = zip(VIEWS[1:], photos[1:], strict=True)
        sides = [(view, load_photo(path, view)) for view, path in pairs]
        prof = [profile_error(face, view, photo) for view, photo in sides]
        near = [profile_error(face, view, photo, nearest=True) for view, photo in sides]
        lm_means.append(float(px.mean()) / iod)
        prof_means.append(float(np.nanmean(prof)))
        near_means.append(float(np.nanmean(near)))
        print(
            f"{subj.name:>7} " + " ".join(f"{100 * e / iod:10.1f}%" for e in px)
            + f"  {100 * px.mean() / iod:8.1f}  {px.mean():7.1f}"
            + f"  {100 * prof[0]:5.2f} {100 * prof[1]:5.2f}"
            + f"  ({100 * near[0]:.2f} {100 * near[1]:.2f})"
        )  # fmt: skip
    if lm_means:
        lm, pr = float(np.mean(lm_means)), float(np.mean(prof_means))
        print(
            f"mean: landmarks {100 * lm:.1f} % IOD (limit {100 * LANDMARK_LIMIT:.0f} %), profile "
            f"{100 * pr:.2f} % of head height (limit {100 * PROFILE_LIMIT:.0f} %; to the nearest "
            f"outline point {100 * float(np.mean(near_means)):.2f} %)"
        )
        ok = ok and lm <= LANDMARK_LIMIT and pr <= PROFILE_LIMIT
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
