"""RBF interpolant (eq. 3): facers against scipy and a numpy reference, 300 centres × 100k points.

Run as ``python benches/bench_rbf.py`` (installed) or
``PYTHONPATH=python python benches/bench_rbf.py`` (the in-place build of ``make dev``).
Prints one line per case: facers' median time, the peer's on the same data in the same run, and
the ratio. Target (issue 2): evaluation ≥ 20× faster than ``scipy.interpolate.RBFInterpolator``.

``RBFInterpolator`` has no ``exp(−r/σ)`` kernel. The closest is ``"gaussian"``,
``exp(−(εr)²)``: like eq. 3's kernel an exponential of the distance, positive definite, with one
exponential per centre–point pair; it is run with ε = 1/σ and ``degree=1`` (the affine part of
eq. 3). The exact kernel is also timed as a plain numpy/scipy reference (cdist + exp + matmul).
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Callable

import numpy as np
from scipy.interpolate import RBFInterpolator
from scipy.spatial.distance import cdist

sys.path.insert(0, os.path.dirname(__file__))
import facers
from _harness import median_seconds, report
from facers import _core

N_CENTERS, N_POINTS, K, SIGMA = 300, 100_000, 3, 0.25


def head_like(rng: np.random.Generator, n: int) -> np.ndarray:
    """Points on and near an ellipsoid about the size of the paper's face (≈1 unit wide)."""
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    return d * [0.5, 0.75, 0.6] * rng.uniform(0.9, 1.05, (n, 1))


def main() -> None:
    rng = np.random.default_rng(0)
    centers = head_like(rng, N_CENTERS)
    values = 0.05 * rng.normal(size=(N_CENTERS, K))  # displacements, eq. 2
    points = head_like(rng, N_POINTS)  # mesh vertices
    fit = facers.rbf_fit(centers, values, SIGMA)

    print(
        f"RBF eq. 3: {N_CENTERS} centres x {N_POINTS} points, k = {K}, sigma = {SIGMA}; "
        f"facers kernel: {_core.rbf_simd()}, {os.cpu_count()} CPUs (shared: timings pessimistic)"
    )
    print(
        "scipy peer: RBFInterpolator(kernel='gaussian', epsilon=1/sigma, degree=1), the closest "
        "of its kernels (it has no exp(-r/sigma)); it evaluates a different function",
        flush=True,
    )

    def numpy_eval() -> np.ndarray:
        return (
            np.exp(-cdist(points, centers) / SIGMA) @ fit.coeffs
            + points @ fit.affine[:3]
            + fit.affine[3]
        )

    got, want = fit(points), numpy_eval()
    print(f"parity facers vs numpy reference: max |diff| / max |f| = "
          f"{np.abs(got - want).max() / np.abs(want).max():.2e}")  # fmt: skip

    interp = RBFInterpolator(centers, values, kernel="gaussian", epsilon=1 / SIGMA, degree=1)
    t_facers = median_seconds(lambda: fit(points), repeat=21)
    t_scipy = median_seconds(lambda: interp(points), repeat=5, warmup=1)
    report("eval", t_facers, "scipy RBFInterpolator (gaussian)", t_scipy, "≥ 20x")
    t_numpy = median_seconds(numpy_eval, repeat=5, warmup=1)
    report("eval", t_facers, "numpy cdist+exp+matmul (same kernel)", t_numpy)

    def scipy_fit() -> object:
        return RBFInterpolator(centers, values, kernel="gaussian", epsilon=1 / SIGMA, degree=1)

    t_fit = median_seconds(lambda: facers.rbf_fit(centers, values, SIGMA), repeat=21)
    t_scipy_fit = median_seconds(scipy_fit, repeat=21)
    report("fit", t_fit, "scipy RBFInterpolator (gaussian) fit", t_scipy_fit)
    # On a busy CPU the fits' medians are dominated by OpenBLAS waking its threads (its
    # factorizations are threaded even at n = 300); the best run shows the arithmetic.
    best = min(_timed(lambda: facers.rbf_fit(centers, values, SIGMA)) for _ in range(21))
    best_scipy = min(_timed(scipy_fit) for _ in range(21))
    report("fit, best of 21", best, "scipy RBFInterpolator (gaussian) fit", best_scipy)


def _timed(fn: Callable[[], object]) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


if __name__ == "__main__":
    main()
