"""The shape prior with ICT's own mean person as one more mode (issue 18: the forehead and the
lower face at ±45°), for a bench run: the experiment that the package's ``prior_mean="ict"``
(the default since, :mod:`facers.prior.model`, the mean mode stored in ``ict_prior.npz``
version 2) made a feature; kept to reproduce its figures (it prepends its own offset to the
``mean="generic"`` basis; the packaged mode differs from it by 3.7e-5 model units at most).

The packaged prior is ``generic + Σ wᵢ·Bᵢ``: ICT's modes about the *generic head*, which the
registration (:mod:`facers.prior.build`) deformed ICT's neutral onto. ICT's PCA is about its own
neutral, ICT's mean person, whose shape differs from the generic head's where no photo sees a
head (by 4 % of the head height on average, 11 % at most): at the forehead's sides ICT's mean
lies 3.5–4.5 % inward and back, its chin 1 % fuller at ±45°. This script makes that difference
a mode, ``B₀ = registered ICT → ICT's neutral`` moved onto the generic head by the transfer's own
map (:meth:`facers.prior.build.TransferMap.apply` of ``aligned − vertices``), prepends it to the
packaged modes with the same N(0, 1) (w₀ = 1: ICT's mean person), and runs a bench script with
that prior in the same process: the rows choose w₀ as they choose every weight.

Run (from the repository, on the in-place build; ~60 s to register ICT first, cached in
``--cache``)::

    PYTHONPATH=python python3 benches/prior_mean_mode.py --cache /tmp/ict_mean.npy -- \\
        benches/eval_novel_view.py ../shared/faces/frll50 --fits /tmp/mean/fits \\
        --out /tmp/mean/nv --jobs 1 --check-eyes

Measured 2026-12-25 (loaded machine), all 50 of FRLL-50 against main 0dc7448's fits: the rows
choose w₀ 0.44–0.82 (twelve subjects); three-quarter views IoU mean 0.9079 → 0.9055, median
0.9175 → 0.9210, at the best shift 0.9285 → 0.9329; far-side outline 1.958 → 1.92 % (median
1.72 → 1.48 %); NCC 0.611 → 0.666; IoU lost to the render beyond the photo on the forehead's
rows (``top/front/render``) 0.0104 → 0.0074, to the photo beyond it there
(``top/front/photo``) 0.0056 → 0.0100, on the face's rows ``face/front/photo`` 0.0091 → 0.0101,
``face/front/render`` 0.0060 → 0.0043. The mean IoU's loss is two views the evaluation's feature
stage placed 74 and 101 px elsewhere (068 R 0.911 → 0.741, 003 R 0.897 → 0.653; at the best
shift 0.930 → 0.942 and 0.915 → 0.918); without them 0.9096. Same fits' keypoints
(``benches/eval_frll_fit.py --faces``, not cross-validated): profile line 1.34 → 1.27 % of the
head height (under the nose −3.93 → −3.44 %, lips −1.86 → −1.68 % signed), landmarks 0.73 →
0.75 % of the IOD. Synthetic (``benches/bench_customize.py --seeds 20 --size 1024``) worse:
automatic 78.6 → 79.7 % of eq. 1's error (3–8 points on the seeds that fit modes: their
truth is the generic head with bumps, not ICT's mean), true keypoints 44.3 % either way.
"""

from __future__ import annotations

import argparse
import runpy
import sys
from pathlib import Path

import numpy as np


def mean_offset() -> np.ndarray:
    """(N, 3) float32: ICT's mean person minus the generic head, on the generic head's vertices
    (module docstring)."""
    from facers.head import load_generic
    from facers.prior.build import DEFAULT_SOURCE, head_parts, load_ict, register, transfer

    ict = load_ict(DEFAULT_SOURCE)
    head = load_generic()
    parts = head_parts(head)
    reg = register(ict, head, parts)
    tmap = transfer(ict, reg, head, parts)
    off = np.asarray(tmap.apply((reg.aligned - reg.vertices)[:, :, None],
                                head.vertices.astype(np.float64)))  # fmt: skip
    return np.asarray(off.reshape(len(head.vertices), 3), np.float32)


def install(offset: np.ndarray) -> None:
    """Make :meth:`facers.prior.ShapePrior.load` return the packaged prior with ``offset``
    prepended as mode 0 (in this process)."""
    import facers.prior.model as model
    from facers.prior import ShapePrior

    base = ShapePrior.load()
    modes = np.concatenate([offset[:, :, None], np.asarray(base.modes)], axis=2)
    prior = ShapePrior(base.mean, base.triangles, modes, base.attribution, base.source)
    model.ShapePrior.load = classmethod(lambda cls, *a, **k: prior)  # type: ignore[method-assign]


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cache", type=Path, help="the mean offset's .npy (made if missing)")
    ap.add_argument("script", help="the bench script to run, then its arguments")
    ap.add_argument("args", nargs=argparse.REMAINDER)
    args = ap.parse_args()
    if args.cache is not None and args.cache.is_file():
        offset = np.load(args.cache).astype(np.float32)
    else:
        offset = mean_offset()
        if args.cache is not None:
            np.save(args.cache, offset)
    install(offset)
    sys.argv = [args.script, *args.args]
    runpy.run_path(args.script, run_name="__main__")
    return 0


if __name__ == "__main__":
    sys.exit(main())
