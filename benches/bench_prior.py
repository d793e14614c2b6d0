"""The shape prior (issue 18): its MAP fit's speed against SciPy, and what its settings and its
compact storage cost in fit accuracy on synthetic subjects.

Speed: :meth:`facers.prior.ShapePrior.fit` against :func:`scipy.optimize.least_squares` (TRF,
analytic Jacobian not given: 2-point differences) on the same problem — a known person of the
prior, scaled and posed, seen by ``--rows`` noisy component rows (customize's count), the same
objective (independent rows, no Huber, the same priors). Both solutions are compared.

Accuracy (``--seeds N``, default 10): for each synthetic subject at 1024² the customization runs
once (automatic keypoints); the rows it hands to the prior are recorded, then re-fitted with
each variant, eq. 3 interpolating what the prior leaves, and the vertex RMS error printed as a
fraction of eq. 1's (as ``benches/bench_customize.py``): the prior's noise (``NOISE_PX``), the
number of modes, independent rows, no prior at all, and the same rows with their true values
(what perfect measurements would give). ``--encodings`` also rebuilds the basis from the ICT
source (``../shared``; about 90 s) stored as float32 and float16 as well as the packaged int8.

Run: ``PYTHONPATH=python python3 benches/bench_prior.py [--seeds 10] [--encodings]``.

Measured (2026-12-23, 10 seeds, a busy shared 2-core machine, so times are rough): fit of 900
rows 0.1–0.3 s against least_squares' 5–9 s (same solution to 1e-4); accuracy, fit / eq. 1:
no prior 51.7 %, NOISE_PX 4.5 / 6 / 9: 49.9 / 49.8 / 50.3 %, 50 modes 49.6 %, independent rows
50.9 %; perfect measurements at the same rows 32.7 % (eq. 3 alone on them 42.8 % on seeds 0–5).
"""

from __future__ import annotations

import argparse
import importlib
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import facers
import numpy as np
from facers.deform import Constraints, deform
from facers.fit import customize
from facers.fit.truth import subject_truth
from facers.prior import NOISE_PX, ShapePrior
from numpy.typing import NDArray
from scipy.optimize import least_squares

F = NDArray[np.float64]


def rms(a: Any, b: Any) -> float:
    d = np.asarray(a, np.float64) - np.asarray(b, np.float64)
    return float(np.sqrt(np.mean(np.sum(d * d, axis=1))))


def speed(prior: ShapePrior, n_rows: int, repeats: int = 3) -> None:
    head = facers.load_generic()
    v = head.vertices.astype(np.float64)
    o = 0.5 * (v.min(0) + v.max(0))
    rng = np.random.default_rng(0)
    w = rng.standard_normal(prior.n_modes)
    truth = o + (v - o + prior.offsets(w)) * [1.03, 1.0, 0.98] + [0.01, -0.01, 0.005]
    ids = rng.choice(len(v), n_rows // 2, replace=False)
    u = truth[ids] - v[ids] + rng.normal(scale=0.003, size=(len(ids), 3))
    u[rng.random(u.shape) < 0.5] = np.nan
    cons = Constraints(ids, u, np.ones(len(ids)))
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fit = prior.fit(head, cons, noise=0.003, correlated=False, robust=False)
        times.append(time.perf_counter() - t0)
    model = importlib.import_module("facers.prior.model")
    rv, rc = np.nonzero(~np.isnan(u))
    target = v[ids[rv], rc] + u[rv, rc]
    basis = prior.modes[ids].astype(np.float64)  # (n, 3, K)

    def residuals(x: F) -> F:
        t, ang, logk, ww = x[:3], x[3:6], x[6:9], x[9:]
        rot = model._rotvec_to_matrix(ang)
        p = (v[ids] - o + basis @ ww) * np.exp(logk)
        f = o + t + p @ rot.T
        return np.concatenate([
            (f[rv, rc] - target) / 0.003, t / model.TRANSLATION_SIGMA,
            ang / model.ROTATION_SIGMA, logk / model.SCALE_SIGMA, ww,
        ])  # fmt: skip

    t0 = time.perf_counter()
    sol = least_squares(residuals, np.zeros(9 + prior.n_modes), method="trf")
    t_scipy = time.perf_counter() - t0
    t_ours = float(np.median(times))
    print(f"MAP fit, {len(target)} rows, {prior.n_modes} modes: facers {1e3 * t_ours:.0f} ms, "
          f"scipy least_squares {1e3 * t_scipy:.0f} ms ({t_scipy / t_ours:.0f}x); weights "
          f"differ by {np.abs(sol.x[9:] - fit.weights).max():.1e}")  # fmt: skip
    t0 = time.perf_counter()
    ShapePrior.load(prior.source)
    print(f"ShapePrior.load (decode the packaged basis): {1e3 * (time.perf_counter() - t0):.0f} ms")


def record(seed: int) -> dict[str, Any]:
    """Customize a synthetic subject and keep the rows it gives the prior."""
    sub = facers.synthetic_subject(seed, size=1024)
    photos = (sub.front, sub.left, sub.right)
    kept: list[dict[str, Any]] = []
    original = ShapePrior.fit

    def spy(self: ShapePrior, head: Any, constraints: Constraints, **kw: Any) -> Any:
        kept.append({"head": head, "constraints": constraints, **kw})
        return original(self, head, constraints, **kw)

    ShapePrior.fit = spy  # type: ignore[method-assign]
    try:
        face = customize(*photos, prior="ict", texture=False)
    finally:
        ShapePrior.fit = original  # type: ignore[method-assign]
    eq1 = customize(*photos, landmarks=False, silhouettes=False, ears=False, texture=False)
    return {**kept[-1], "truth": subject_truth(face, sub),
            "eq1": rms(eq1.vertices, subject_truth(eq1, sub))}  # fmt: skip


def refit(prior: ShapePrior | None, rec: dict[str, Any], oracle: bool = False, **kw: Any) -> float:
    """Fit / eq. 1 for one variant on recorded rows."""
    cons: Constraints = rec["constraints"]
    ref, sigma = rec["reference"], rec["sigma"]
    u = np.asarray(cons.values, np.float64)
    ids = np.asarray(cons.indices)
    if oracle:
        u = np.where(np.isnan(u), np.nan, rec["truth"][ids] - ref[ids])
    start = ref
    if prior is not None:
        opts = {"reference": ref, "origin": rec["origin"], "noise": rec["noise"], "sigma": sigma}
        fit = prior.fit(rec["head"], Constraints(ids, u, cons.noise), **{**opts, **kw})
        start = fit.vertices.astype(np.float64)
        u = u + (ref[ids] - start[ids])
    out = deform(start, Constraints(ids, u, cons.noise), sigma=sigma, affine="none")
    return rms(out, rec["truth"]) / float(rec["eq1"])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--rows", type=int, default=900)
    parser.add_argument("--encodings", action="store_true",
                        help="also float32 and float16 bases rebuilt from ../shared")  # fmt: skip
    args = parser.parse_args()
    prior = ShapePrior.load()
    speed(prior, args.rows)
    if args.seeds <= 0:
        return
    variants: dict[str, tuple[ShapePrior | None, bool, dict[str, Any]]] = {
        "no prior (eq. 3 alone)": (None, False, {}),
        f"prior, NOISE_PX {NOISE_PX:g} (customize's)": (prior, False, {}),
        "prior, 50 modes": (prior, False, {"n_modes": 50}),
        "prior, 20 modes": (prior, False, {"n_modes": 20}),
        "prior, independent rows": (prior, False, {"correlated": False}),
        "true values at the same rows, no prior": (None, True, {}),
        "true values at the same rows, prior": (prior, True, {}),
    }
    for px in (3.0, 4.5, 9.0):
        variants[f"prior, NOISE_PX {px:g}"] = (prior, False, {"noise_px": px})
    if args.encodings:
        from facers.prior import build

        with tempfile.TemporaryDirectory() as tmp:
            for enc in ("float32", "float16"):
                path = build.write_asset(build.build(encoding=enc), Path(tmp) / f"{enc}.npz")
                variants[f"prior stored as {enc}"] = (ShapePrior.load(path), False, {})
    results: dict[str, list[float]] = {k: [] for k in variants}
    for seed in range(args.seeds):
        rec = record(seed)
        line = []
        for name, (pr, oracle, kw) in variants.items():
            kw = dict(kw)
            if "noise_px" in kw:
                kw["noise"] = rec["noise"] * kw.pop("noise_px") / NOISE_PX
            results[name].append(refit(pr, rec, oracle, **kw))
            line.append(f"{100 * results[name][-1]:.1f}")
        print(f"seed {seed:2d}: " + " ".join(line), flush=True)
    print(f"\n{args.seeds} seeds at 1024², automatic keypoints, fit / eq. 1 (mean, worst):")
    for name, r in results.items():
        print(f"  {name:42s} {100 * np.mean(r):5.1f} %  {100 * max(r):5.1f} %")


if __name__ == "__main__":
    sys.exit(main())
