"""Issue 17 (item 3): is each photo read as the view it shows, and is a wrong order refused?

For every sub-folder of FOLDER (laid out like ``../shared/faces/frll50``: ``front.jpg``,
``profile_left.jpg``, ``profile_right.jpg``), the fit's orientation stage
(:func:`facers.fit.orientation.orient`) is run on the photos in order and in five wrong orders:
left and right swapped, a profile given as the front (front and left exchanged), the front
given as the right profile, one profile given twice (the right photo is the left one), and
all three rotated. In order they must be accepted without a rearrangement; every wrong order
must be refused with an :class:`~facers.fit.orientation.OrientationError` that names
``--fix-orientation``; with ``fix_orientation=True`` the swapped, exchanged and rotated orders
must come back to the photos in order. One line per subject (``ok`` or what went wrong, with
what each photo was seen to show), then the counts. Exit status 1 when any check fails.

Run: ``PYTHONPATH=python python3 benches/eval_orientation.py [FOLDER] [--jobs N]``.
"""

from __future__ import annotations

import argparse
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

from facers.fit.orientation import OrientationError, Oriented, orient
from facers.fit.photos import Photo, Photos, load_photo
from facers.projection import PHOTO_VIEWS

PHOTOS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")

#: The wrong orders (indices into ``PHOTOS`` for front, left, right) and whether
#: ``fix_orientation`` must restore the photos in order (a profile given twice cannot be).
WRONG = {
    "swapped": ((0, 2, 1), True),
    "profile as front": ((1, 0, 2), True),
    "front as right": ((0, 1, 0), False),
    "profile twice": ((0, 1, 1), False),
    "rotated": ((2, 0, 1), True),
}


def check_subject(folder: Path) -> tuple[str, dict[str, bool], str]:
    """(subject, check -> passed, what went wrong or "")."""
    photos = [Photo.of(load_photo(folder / p)) for p in PHOTOS]
    ok: dict[str, bool] = {}
    problems: list[str] = []

    def run(order: tuple[int, int, int], fix: bool) -> Oriented:
        given = Photos(**{v: photos[i] for v, i in zip(PHOTO_VIEWS, order, strict=True)})
        return orient(given, {}, fix)

    oriented = run((0, 1, 2), False)
    ok["in order"] = True
    seen = "; ".join(f"{v}: {p.describe()}" for v, p in oriented.orientation.seen.items())
    for name, (order, restorable) in WRONG.items():
        try:
            run(order, False)
            ok[name] = False
            problems.append(f"{name} accepted")
        except OrientationError as exc:
            ok[name] = "--fix-orientation" in str(exc)
            if not ok[name]:
                problems.append(f"{name}: the message names no option")
        if restorable:
            try:
                fixed = run(order, True)
                same = all(
                    fixed.photos[v].digest == photos[i].digest
                    for v, i in zip(PHOTO_VIEWS, (0, 1, 2), strict=True)
                )
            except OrientationError as exc:
                same = False
                problems.append(f"{name} not fixed: {exc}")
            ok[f"{name} fixed"] = same
            if not same:
                problems.append(f"{name} fixed wrongly")
    return folder.name, ok, ("; ".join(problems) + f" [{seen}]") if problems else ""


def _safe(folder: Path) -> tuple[str, dict[str, bool], str]:
    try:
        return check_subject(folder)
    except Exception as exc:
        return folder.name, {"in order": False}, f"in order refused: {exc}"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    default = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll50"
    ap.add_argument("folder", nargs="?", type=Path, default=default)
    ap.add_argument("--jobs", type=int, default=1, help="subjects checked at once")
    args = ap.parse_args()
    folders = sorted(d for d in args.folder.iterdir() if (d / PHOTOS[2]).is_file())
    if not folders:
        print(f"no subjects in {args.folder}", file=sys.stderr)
        return 1
    with ProcessPoolExecutor(max_workers=args.jobs) as pool:
        results = list(pool.map(_safe, folders))
    totals: dict[str, list[int]] = {}
    for name, ok, problem in results:
        print(f"{name}  {'ok' if not problem else problem}")
        for check, passed in ok.items():
            totals.setdefault(check, [0, 0])
            totals[check][0] += passed
            totals[check][1] += 1
    n = len(results)
    print(" ".join(f"{check}: {p}/{n}" for check, (p, _) in totals.items()))
    return 0 if all(not p for _, _, p in results) and all(t[1] == n for t in totals.values()) else 1


if __name__ == "__main__":
    sys.exit(main())
