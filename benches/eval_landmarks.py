"""The learned landmark detector (``facers.landmarks``) by cross-validation over people.

Usage::

    PYTHONPATH=python python3 benches/eval_landmarks.py [FOLDER] [--folds K] [--models DIR]
        [--overlays DIR] [--shipped]

FOLDER (default ``../shared/faces/frll50``) holds one sub-folder per person with ``front.jpg`` and
``front.tem`` (FRL template). The people are split into K folds (person i in fold i mod K, in
sorted order); for each fold a model is trained on the other folds' people only and measured
on the fold's: no error below comes from a person the measuring model was trained on. Beside
it, on the same photos, facers' heuristic front keypoints
(``facers.fit.keypoints.detect_keypoints``).

Errors are distances to the hand-placed points over the inter-pupil distance (template points 0
and 1), per person the mean over the eight points of the issue (eye corners, mouth corners,
subnasale = template point 55, chin = 129); printed per person, then the mean, median and worst
five, per point, and the mean over all of the detector's points by contour. The cheeks (the
face's edge at the row between nose and mouth) are compared, for both detectors, with the
template's outline at the same row.

Reference only (not installed, cannot ship; ``../shared/notes/landmark-peers.md``, the same
photos and measure): dlib's 68-point predictor 2.89 % (upsample 0) / 2.70 % (upsample 1),
MediaPipe Face Mesh 2.39 % (refined) / 2.88 %.

``--models DIR`` keeps each fold's model there (``fold<i>of<K>.npz``) and reuses it when its
training people and options match (``benches/eval_landmarks_fit.py`` uses the same files);
``--shipped`` also measures the shipped model on all people, which it was trained on (a check,
not an accuracy figure); ``--overlays DIR`` draws the detected (green: learned, blue:
heuristic) and hand-placed (red) points of the worst people.
"""

from __future__ import annotations

import argparse
import sys
import time
import warnings
from pathlib import Path

import cv2
import numpy as np
from facers import FacersError
from facers.fit.keypoints import detect_keypoints
from facers.landmarks import (
    CONTOURS,
    POINTS,
    LandmarkDetector,
    LandmarkModelError,
    TrainOptions,
    load_frl_folder,
    outline_column,
    read_tem,
    train,
)
from facers.landmarks_fit import FIT_POINTS
from numpy.typing import NDArray
from scipy.stats import spearmanr

#: The points the fit takes from the model (and the issue measures).
KEY = FIT_POINTS
PUPILS = (0, 1)
REFERENCE = "dlib 68-point 2.89 % / 2.70 % (upsample 0 / 1), MediaPipe Face Mesh 2.39 % (refined)"
DEFAULT_FOLDER = Path(__file__).resolve().parents[2] / "shared/faces/frll50"


def folds(n: int, k: int) -> list[list[int]]:
    """Person i (in sorted order) is in fold i mod k."""
    return [list(range(f, n, k)) for f in range(k)]


def fold_models(
    names: list[str],
    images: list[NDArray[np.uint8]],
    points: list[NDArray[np.float64]],
    k: int,
    cache: Path | None,
    options: TrainOptions | None = None,
) -> list[LandmarkDetector]:
    """One model per fold, trained on the other folds' people (read from ``cache`` when a file
    there was trained on exactly those people with the same options)."""
    return [fold_model(names, images, points, k, f, cache, options) for f in range(k)]


def fold_model(
    names: list[str],
    images: list[NDArray[np.uint8]],
    points: list[NDArray[np.float64]],
    k: int,
    fold: int,
    cache: Path | None,
    options: TrainOptions | None = None,
) -> LandmarkDetector:
    """The model of fold ``fold`` (of ``k``): trained on the other folds' people, or read from
    ``cache`` (``fold<i>of<K>.npz``) when a file there was trained on exactly those people with
    the same options (and written there when trained)."""
    opt = options or TrainOptions()
    test = folds(len(names), k)[fold]
    train_ids = [i for i in range(len(names)) if i not in test]
    subjects = [names[i] for i in train_ids]
    path = cache / f"fold{fold}of{k}.npz" if cache else None
    if path is not None and path.is_file():
        try:
            det = LandmarkDetector.load(path)
        except LandmarkModelError:
            det = None
        if det is not None and det.meta.get("subjects") == subjects:
            if det.meta.get("train", {}).get("options") == train_options_json(opt):
                return det
    t0 = time.perf_counter()
    det = train(
        [images[i] for i in train_ids],
        [points[i] for i in train_ids],
        opt,
        meta={"subjects": subjects, "fold": fold, "folds": k},
    )
    print(
        f"fold {fold + 1}/{k}: trained on {len(subjects)} people in "
        f"{time.perf_counter() - t0:.0f} s",
        file=sys.stderr,
        flush=True,
    )
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        det.save(path)
    return det


def train_options_json(opt: TrainOptions) -> dict[str, object]:
    """The options as a model's meta stores them."""
    from facers.landmarks import _options_json

    return _options_json(opt)


def iod_of(tem: NDArray[np.float64]) -> float:
    return float(np.linalg.norm(tem[PUPILS[0]] - tem[PUPILS[1]]))


def cheek_errors(
    found: dict[str, tuple[float, float]], tem: NDArray[np.float64]
) -> tuple[float, float]:
    """|column − the template outline's column at the found cheek's row| over the IOD."""
    iod = iod_of(tem)
    out = []
    for side in ("right", "left"):
        col, row = found[f"{side}_cheek"]
        true = outline_column({n: tuple(tem[POINTS[n]]) for n in POINTS}, side, row)
        out.append(abs(col - true) / iod if true is not None else float("nan"))
    return out[0], out[1]


def draw(
    image: NDArray[np.uint8],
    learned: dict[str, tuple[float, float]],
    heuristic: dict[str, tuple[float, float]] | None,
    tem: NDArray[np.float64],
) -> NDArray[np.uint8]:
    """BGR overlay: hand-placed (red), learned (green, with contour lines), heuristic (blue)."""
    out = np.ascontiguousarray(image[:, :, ::-1])
    r = max(2, image.shape[1] // 400)
    for n in POINTS:
        c, row = tem[POINTS[n]]
        cv2.circle(out, (round(c), round(row)), r + 1, (0, 0, 255), -1)
    for names in CONTOURS.values():
        line = np.array([learned[n] for n in names], np.float64)
        cv2.polylines(out, [np.round(line).astype(np.int32)], False, (0, 200, 0), 1)
        for c, row in line:
            cv2.drawMarker(out, (round(c), round(row)), (0, 255, 0), cv2.MARKER_CROSS, 4 * r, 1)
    for side in ("right_cheek", "left_cheek"):
        if side in learned:
            c, row = learned[side]
            cv2.drawMarker(out, (round(c), round(row)), (0, 255, 0), cv2.MARKER_DIAMOND, 5 * r, 2)
    if heuristic:
        for c, row in heuristic.values():
            cv2.drawMarker(
                out, (round(c), round(row)), (255, 0, 0), cv2.MARKER_TILTED_CROSS, 5 * r, 2
            )
    return out


def summary(label: str, per_person: dict[str, float]) -> str:
    v = np.array(list(per_person.values()))
    worst = sorted(per_person, key=lambda s: -per_person[s])[:5]
    return (
        f"{label}: mean {100 * v.mean():.2f} %, median {100 * np.median(v):.2f} %, max "
        f"{100 * v.max():.2f} %, over {len(v)} people; worst five "
        + ", ".join(f"{s} {100 * per_person[s]:.1f}" for s in worst)
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", nargs="?", default=str(DEFAULT_FOLDER))
    ap.add_argument("--folds", type=int, default=5, help="cross-validation folds (default 5)")
    ap.add_argument("--models", help="keep and reuse the fold models in this folder")
    ap.add_argument("--overlays", help="draw the worst people's points into this folder")
    ap.add_argument(
        "--shipped", action="store_true", help="also the shipped model (trained on all)"
    )
    args = ap.parse_args()
    names, images, points = load_frl_folder(args.folder)
    tems = [read_tem(Path(args.folder) / s / "front.tem") for s in names]
    k = min(args.folds, len(names))
    models = fold_models(names, images, points, k, Path(args.models) if args.models else None)
    fold_of = {i: f for f, test in enumerate(folds(len(names), k)) for i in test}

    learned: dict[str, dict[str, tuple[float, float]]] = {}
    heur: dict[str, dict[str, tuple[float, float]] | None] = {}
    spread: dict[str, NDArray[np.float64]] = {}
    times = []
    key_rows = [list(POINTS).index(n) for n in KEY]
    for i, s in enumerate(names):
        t0 = time.perf_counter()
        learned[s] = models[fold_of[i]].detect(images[i])
        times.append(time.perf_counter() - t0)
        spread[s] = models[fold_of[i]].detect_spread(images[i])[1][key_rows] / iod_of(tems[i])
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                heur[s] = detect_keypoints(images[i], "front").points
        except FacersError as exc:
            print(f"{s}: heuristic detection failed: {exc}", file=sys.stderr)
            heur[s] = None

    print("person  " + " ".join(f"{n[:11]:>11}" for n in KEY) + "  learned  heuristic")
    err_l: dict[str, NDArray[np.float64]] = {}
    err_h: dict[str, NDArray[np.float64]] = {}
    for i, s in enumerate(names):
        tem = tems[i]
        iod = iod_of(tem)
        err_l[s] = np.array([np.hypot(*(np.subtract(learned[s][n], tem[POINTS[n]]))) for n in KEY])
        err_l[s] /= iod
        h = heur[s]
        if h is not None:
            err_h[s] = np.array([np.hypot(*(np.subtract(h[n], tem[POINTS[n]]))) for n in KEY])
            err_h[s] /= iod
        print(
            f"{s:>6}  "
            + " ".join(f"{100 * e:10.1f}%" for e in err_l[s])
            + f"  {100 * err_l[s].mean():6.2f}"
            + (f"  {100 * err_h[s].mean():9.2f}" if s in err_h else "     failed")
        )
    print()
    print(summary("learned (cross-validated)", {s: float(e.mean()) for s, e in err_l.items()}))
    print(summary("heuristic                ", {s: float(e.mean()) for s, e in err_h.items()}))
    print(f"reference (not shippable): {REFERENCE}")
    both = [s for s in names if s in err_h]
    if len(both) < len(names):
        print(
            "learned on the people the heuristic detected: "
            f"{100 * np.mean([err_l[s].mean() for s in both]):.2f} %"
        )
    print("\nper point (mean % IOD)        learned  heuristic")
    for j, n in enumerate(KEY):
        print(
            f"  {n:<26} {100 * np.mean([err_l[s][j] for s in names]):7.2f}"
            f"  {100 * np.mean([err_h[s][j] for s in both]):9.2f}"
        )
    ch_l = [cheek_errors(learned[s], tems[i]) for i, s in enumerate(names)]
    ch_h = [cheek_errors(h, tems[i]) for i, s in enumerate(names) if (h := heur[s]) is not None]
    print(f"  {'cheeks (vs outline)':<26} {100 * np.mean(ch_l):7.2f}  {100 * np.mean(ch_h):9.2f}")
    print("\nall points by contour (mean % IOD, learned)")
    for c, cnames in CONTOURS.items():
        e = [
            np.hypot(*(np.subtract(learned[s][n], tems[i][POINTS[n]]))) / iod_of(tems[i])
            for i, s in enumerate(names)
            for n in cnames
        ]
        print(f"  {c:<26} {100 * np.mean(e):7.2f}")
    # detect_spread as an uncertainty: Spearman's rank correlation with the error
    sp = np.array([spread[s] for s in names])
    er = np.array([err_l[s] for s in names])
    per_person = spearmanr(sp.mean(1), er.mean(1))[0]
    per_point = [spearmanr(sp[:, j], er[:, j])[0] for j in range(len(KEY))]
    print(
        f"\nspread over 5 starts (detect_spread) against the error, Spearman: per person "
        f"{per_person:.2f}, per point across people "
        + ", ".join(f"{n} {r:.2f}" for n, r in zip(KEY, per_point, strict=True))
    )
    print(f"\ndetection time: median {1000 * np.median(times):.0f} ms per photo (rough)")

    if args.overlays:
        out = Path(args.overlays)
        out.mkdir(parents=True, exist_ok=True)
        worst = sorted(names, key=lambda s: -err_l[s].mean())[:5]
        for s in worst:
            i = names.index(s)
            cv2.imwrite(
                str(out / f"{s}_landmarks.png"), draw(images[i], learned[s], heur[s], tems[i])
            )
        print(f"overlays of {', '.join(worst)} in {out}")
    if args.shipped:
        det = LandmarkDetector.load()
        e = [
            float(np.mean([np.hypot(*(np.subtract(p[n], tems[i][POINTS[n]]))) for n in KEY]))
            / iod_of(tems[i])
            for i, p in enumerate(det.detect(im) for im in images)
        ]
        print(
            f"shipped model on its own training people (not a measure of accuracy): "
            f"{100 * np.mean(e):.2f} %"
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
