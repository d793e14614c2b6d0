"""``python -m facers.landmarks train FOLDER -o MODEL``."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence

from .._io import output_path
from ..errors import FacersIOError, InputError
from .options import TrainOptions
from .training import (
    load_frl_folder,
    train,
)

# --------------------------------------------------------------------------------------------
# Command line


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m facers.landmarks train FOLDER -o MODEL``: train on every subject of FOLDER."""
    ap = argparse.ArgumentParser(
        prog="python -m facers.landmarks",
        description="Train facers' front-face landmark detector on FRL-template photos.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser(
        "train",
        help="train on every sub-folder holding front.jpg and front.tem",
        description=(
            "Train on every sub-folder of FOLDER holding front.jpg and front.tem (the FRL "
            "template, as the Face Research Lab London Set's). The shipped model is "
            "regenerated with: python -m facers.landmarks train ../shared/faces/frll50 "
            "-o python/facers/data/frl_landmarks.npz"
        ),
    )
    t.add_argument("folder")
    t.add_argument("-o", "--output", required=True, help="the model file to write (.npz)")
    default = TrainOptions()
    t.add_argument(
        "--starts",
        type=int,
        default=default.starts,
        help=f"perturbed starts per photo (default {default.starts})",
    )
    t.add_argument(
        "--stages",
        type=int,
        default=len(default.stages),
        help=f"use the first N of the {len(default.stages)} stages (default all; fewer is "
        "faster and coarser, for trials)",
    )
    args = ap.parse_args(argv)
    if not 1 <= args.stages <= len(default.stages):
        ap.error(f"--stages: expected 1 to {len(default.stages)}, got {args.stages}")
    try:
        opt = TrainOptions(starts=args.starts, stages=default.stages[: args.stages])
    except InputError as exc:
        ap.error(str(exc))
    try:
        out = output_path(args.output, "--output")
        subjects, images, points = load_frl_folder(args.folder)
    except FacersIOError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    meta = {
        "data": "Face Research Lab London Set, Lisa DeBruine and Benedict Jones, CC BY 4.0 "
        "(https://doi.org/10.6084/m9.figshare.5047666.v5)",
        "subjects": subjects,
    }
    det = train(images, points, opt, meta=meta, progress=True)
    det.save(out)
    print(
        f"trained on {len(subjects)} photos in {time.perf_counter() - t0:.0f} s; wrote {out} "
        f"({out.stat().st_size / 1e6:.2f} MB)"
    )
    return 0
