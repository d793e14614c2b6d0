"""Shared timing for the benchmarks: medians over repeated runs, facers against its peer.

Run a benchmark as a script (``python benches/bench_x.py``); each prints one line per case:
the median time of facers, of the peer on the same data in the same run, and their ratio.
"""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from typing import Any


def median_seconds(fn: Callable[[], Any], *, repeat: int = 15, warmup: int = 2) -> float:
    """Median wall time of ``fn()`` over ``repeat`` runs after ``warmup`` untimed runs."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def median_cpu_seconds(fn: Callable[[], Any], *, repeat: int = 15, warmup: int = 1) -> float:
    """Median process CPU time (every thread's) of ``fn()`` over ``repeat`` runs after ``warmup``
    untimed runs: on a busy machine a steadier figure than the wall time for kernels that run on
    every core."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(repeat):
        c0 = time.process_time()
        fn()
        times.append(time.process_time() - c0)
    return statistics.median(times)


def report(case: str, facers_s: float, peer: str, peer_s: float, target: str = "") -> float:
    """Print one comparison line and return the speed-up (peer time / facers time)."""
    ratio = peer_s / facers_s
    extra = f"  [target: {target}]" if target else ""
    verdict = f"{ratio:.1f}x faster" if ratio >= 1 else f"{1 / ratio:.1f}x slower"
    print(
        f"{case}: facers {facers_s * 1e3:.3f} ms | {peer} {peer_s * 1e3:.3f} ms | "
        f"facers is {verdict}{extra}",
        flush=True,
    )
    return ratio
