"""Automatic front keypoints against hand-placed landmarks (FRLL ``front.tem``).

Usage::

    PYTHONPATH=python python3 benches/eval_keypoints.py [FOLDER] [--overlays OUT_DIR]

FOLDER (default ``../shared/faces/frll``) holds one sub-folder per subject with ``front.jpg`` and
``front.tem`` (Psychomorph/WebMorph FRL template: first line = point count, then ``x<TAB>y`` per
point) and optionally ``profile_left.jpg`` / ``profile_right.jpg``. Errors are reported as a
fraction of the inter-ocular (pupil-to-pupil, template points 0 and 1) distance; the script exits
with status 1 if the mean error of the eye corners exceeds 5 % or of all points 10 %.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import cv2
import numpy as np
from facers.fit import Fit
from facers.fit.keypoints import Keypoints, detect_keypoints
from facers.fit.photos import load_photo
from numpy.typing import NDArray

# FRL template indices, found by drawing the 189 points with their numbers on the photos.
# Sides are the subject's own: the subject's right eye is on the image's left.
TEM_INDEX = {
    "right_eye_outer": 18,
    "right_eye_inner": 22,
    "left_eye_inner": 23,
    "left_eye_outer": 27,
    "right_mouth": 87,
    "left_mouth": 93,
    "nose_tip": 55,  # bottom of the nose on the midline, between the nostrils
    "chin": 129,  # menton, lowest point of the chin
}
PUPILS = (0, 1)
EYE_CORNERS = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
EYE_LIMIT = 0.05
ALL_LIMIT = 0.10


def read_tem(path: Path) -> NDArray[np.float64]:
    """The (n, 2) points (col, row) of a Psychomorph .tem file."""
    lines = path.read_text().split("\n")
    n = int(lines[0])
    return np.array([[float(v) for v in lines[1 + i].split()[:2]] for i in range(n)])


def errors(kp: Keypoints, tem: NDArray[np.float64]) -> dict[str, float]:
    """Per keypoint, the distance to the template point over the inter-ocular distance."""
    iod = float(np.linalg.norm(tem[PUPILS[0]] - tem[PUPILS[1]]))
    return {k: float(np.linalg.norm(np.array(kp[k]) - tem[i])) / iod for k, i in TEM_INDEX.items()}


def draw(
    image: NDArray[np.uint8], kp: Keypoints, tem: NDArray[np.float64] | None
) -> NDArray[np.uint8]:
    """The photo (BGR for cv2.imwrite) with keypoints (green) and template points (red)."""
    out = np.ascontiguousarray(image[:, :, ::-1])
    r = max(2, image.shape[1] // 300)
    if tem is not None:
        for i in TEM_INDEX.values():
            cv2.circle(out, (round(tem[i, 0]), round(tem[i, 1])), r + 1, (0, 0, 255), -1)
    for name, (c, row) in kp.points.items():
        cv2.drawMarker(
            out, (round(c), round(row)), (0, 255, 0), cv2.MARKER_CROSS, 6 * r, max(1, r // 2)
        )
        cv2.putText(
            out,
            name,
            (round(c) + 2 * r, round(row) - r),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.25 * r,
            (0, 255, 0),
            1,
        )
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "folder", nargs="?", default=str(Path(__file__).resolve().parents[2] / "shared/faces/frll")
    )
    ap.add_argument("--overlays", help="write <subject>_<view>.png overlays here")
    args = ap.parse_args()
    root = Path(args.folder)
    subjects = sorted(
        p for p in root.iterdir() if (p / "front.jpg").is_file() and (p / "front.tem").is_file()
    )
    if not subjects:
        print(f"no subjects with front.jpg and front.tem under {root}", file=sys.stderr)
        return 2
    out_dir = Path(args.overlays) if args.overlays else None
    if out_dir:
        out_dir.mkdir(parents=True, exist_ok=True)
    names = list(TEM_INDEX)
    print("subject " + " ".join(f"{n[:13]:>13}" for n in names) + "   eyes    all")
    eye_means, all_means = [], []
    for subj in subjects:
        img = load_photo(subj / "front.jpg", "front")
        tem = read_tem(subj / "front.tem")
        kp = detect_keypoints(img, "front")
        err = errors(kp, tem)
        eye_means.append(np.mean([err[k] for k in EYE_CORNERS]))
        all_means.append(np.mean(list(err.values())))
        print(
            f"{subj.name:>7} "
            + " ".join(f"{err[n]:13.3f}" for n in names)
            + f" {eye_means[-1]:6.3f} {all_means[-1]:6.3f}"
        )
        if out_dir:
            cv2.imwrite(str(out_dir / f"{subj.name}_front.png"), draw(img, kp, tem))
            for view, fname in (("left", "profile_left.jpg"), ("right", "profile_right.jpg")):
                if (subj / fname).is_file():
                    side = load_photo(subj / fname, view)
                    cv2.imwrite(
                        str(out_dir / f"{subj.name}_{view}.png"),
                        draw(side, detect_keypoints(side, view), None),
                    )
    e, a = float(np.mean(eye_means)), float(np.mean(all_means))
    print(
        f"mean error / IOD: eye corners {e:.3f} (limit {EYE_LIMIT}), "
        f"all points {a:.3f} (limit {ALL_LIMIT})"
    )
    # Side views have no hand-placed points; as a consistency check, normalize each subject and
    # report how far each profile's chin and nose tip rows land from the front's, in % of the
    # head height (the eye rows agree by construction; the front nose point is the nose's bottom,
    # the profile's the pronasale, so a few % are anatomy). Also the keypoints' sources.
    print("\nsubject  chin L/R (% head)  nose L/R (% head)  l_x/l_y  l_z/l_y  hair-bounded points")
    for subj in subjects:
        views = [subj / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
        if not all(v.is_file() for v in views):
            continue
        res = Fit(*views).result("normalize")
        nk = res.normalized_keypoints
        height = res.l_y
        chin = [
            100 * (nk[v]["chin"][1] - nk["front"]["chin"][1]) / height for v in ("left", "right")
        ]
        nose = [
            100 * (nk[v]["nose_tip"][1] - nk["front"]["nose_tip"][1]) / height
            for v in ("left", "right")
        ]
        bounded = [
            f"{v}:{n}" for v in nk for n, src in nk[v].source.items() if src == "anthropometric"
        ]
        print(
            f"{subj.name:>7}  {chin[0]:+6.1f} {chin[1]:+6.1f}       {nose[0]:+6.1f} {nose[1]:+6.1f}"
            f"       {res.l_x / height:5.2f}    {res.l_z / height:5.2f}  {' '.join(bounded)}"
        )
    return 0 if e <= EYE_LIMIT and a <= ALL_LIMIT else 1


if __name__ == "__main__":
    sys.exit(main())
