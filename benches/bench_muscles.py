"""Benchmark: 18 muscles on a dense 100k-vertex face-like mesh, facers against numpy.

Cases (each on the same data in the same run):

- the direct path, ``facers.muscle_displace``, against a vectorized numpy implementation of the
  same rule that gathers the in-zone vertices of each muscle (target ≥ 30×);
- the playback path, ``MusclePlayer.frame(c, out=buf)``, in frames per second (target ≥ 2000
  frames/s) and against numpy's dense morph-target sum ``V0 + tensordot(c, B)``;
- ``facers.jaw_rotate`` against numpy.

Run: ``python benches/bench_muscles.py [--rule simpleface] [--midline 0.06] [--n 100000]``
(``--rule simpleface --midline 0.06`` is what a head's rig runs).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

sys.path.insert(0, str(Path(__file__).resolve().parent))
import facers
from _harness import median_seconds, report
from facers import tables


def face_mesh(n: int) -> NDArray[np.float32]:
    """About ``n`` vertices on a face-like ellipsoid patch whose front passes near Table 1's
    points (z ≈ 0.6 at the mouth corners and brows), in the paper's frame."""
    n_lat = round(math.sqrt(n / 1.6))
    n_lon = round(n / n_lat)
    phi, lam = np.meshgrid(
        np.linspace(-1.2, 1.3, n_lat), np.linspace(-1.8, 1.8, n_lon), indexing="ij"
    )
    x = 0.6 * np.cos(phi) * np.sin(lam)
    y = 0.05 + 0.8 * np.sin(phi)
    z = 0.68 * np.cos(phi) * np.cos(lam)
    return np.stack([x, y, z], axis=-1).reshape(-1, 3).astype(np.float32)


def numpy_displace(
    v0: NDArray[np.float32],
    muscles: list[facers.Muscle],
    contractions: NDArray[np.float64],
    rule: str,
    midline: float = 0.0,
) -> NDArray[np.float32]:
    """The same rule in vectorized numpy: one wide pass per muscle for the distance test, then
    the in-zone vertices gathered and computed in float64; with ``midline`` δ > 0 each muscle
    weighted by its half's smoothstep (sides by name, as facers)."""
    out = v0.astype(np.float64)
    for m, c in zip(muscles, contractions, strict=True):
        if c == 0.0:
            continue
        side = 1.0 if m.name.endswith("_L") else -1.0
        bone = np.asarray(m.bone, dtype=np.float32)
        d = v0 - bone
        d2 = np.einsum("ij,ij->i", d, d)
        idx = np.flatnonzero((d2 <= m.rf * m.rf) & (d2 > 0))
        dd = d[idx].astype(np.float64)
        dist = np.sqrt(d2[idx].astype(np.float64))
        axis = np.subtract(m.skin, m.bone)
        axis /= np.linalg.norm(axis)
        cos_mu = np.clip(dd @ axis / dist, -1.0, 1.0)
        omega = math.radians(m.zone_deg)
        keep = cos_mu >= math.cos(omega)
        idx, dd, dist, cos_mu = idx[keep], dd[keep], dist[keep], cos_mu[keep]
        outer = np.cos((dist - m.rs) / (m.rf - m.rs) * (np.pi / 2))
        if rule == "paper":
            a = np.cos(np.arccos(cos_mu) / omega * (np.pi / 2))
            r = np.where(dist < m.rs, np.cos((1 - dist / m.rs) * (np.pi / 2)), outer)
            s = -m.k * c * a * r / dist
        else:
            r = np.where(dist < m.rs, 1.0, outer)
            s = (c / 0.02) * (1 - cos_mu / math.cos(omega)) * r
        if midline > 0:
            q = np.clip((side * v0[idx, 0].astype(np.float64) + midline) / (2 * midline), 0, 1)
            s = s * q * q * (3 - 2 * q)
        out[idx] += dd * s[:, None]
    return out.astype(np.float32)


def numpy_jaw(
    v: NDArray[np.float32], w: NDArray[np.float32], pivot: tuple[float, float, float], angle: float
) -> NDArray[np.float32]:
    theta = np.radians(angle) * w
    cos, sin = np.cos(theta), np.sin(theta)
    y, z = v[:, 1] - pivot[1], v[:, 2] - pivot[2]
    out = v.copy()
    out[:, 1] = pivot[1] + y * cos - z * sin
    out[:, 2] = pivot[2] + y * sin + z * cos
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100_000, help="vertices (default 100000)")
    parser.add_argument("--rule", choices=("paper", "simpleface"), default="paper")
    parser.add_argument(
        "--midline", type=float, default=0.0,
        help="the midline split δ (default 0; a head's rig uses facers.muscles.RIG_MIDLINE)",
    )  # fmt: skip
    args = parser.parse_args()
    split = {"rule": args.rule, "midline": args.midline}

    v0 = face_mesh(args.n)
    muscles = facers.paper_muscles()
    # All nine Table 2 columns active on both sides (the sum of the six presets): the densest
    # realistic frame, so nothing is skipped for free.
    c = np.repeat(np.sum([tables.TABLE2[p] for p in tables.PRESET_NAMES], axis=0), 2)
    print(
        f"mesh: {len(v0)} vertices, {len(muscles)} muscles, rule {args.rule!r}, "
        f"midline {args.midline}"
    )

    ours = facers.muscle_displace(v0, muscles, c, **split)
    theirs = numpy_displace(v0, muscles, c, args.rule, args.midline)
    err = float(np.abs(ours - theirs).max())
    print(f"max |facers - numpy| = {err:.2e}")
    t_f = median_seconds(lambda: facers.muscle_displace(v0, muscles, c, **split), repeat=101)
    t_n = median_seconds(lambda: numpy_displace(v0, muscles, c, args.rule, args.midline), repeat=7)
    report("direct frame, 18 muscles", t_f, "numpy (gather)", t_n, "≥ 30x")

    t_build = median_seconds(lambda: facers.MusclePlayer(v0, muscles, **split), repeat=5, warmup=1)
    player = facers.MusclePlayer(v0, muscles, **split)
    per_vertex = player.nnz / len(v0)
    print(f"player: build {t_build * 1e3:.1f} ms, nnz {player.nnz} ({per_vertex:.2f}/vertex)")
    buf = np.empty_like(v0)
    t_p = median_seconds(lambda: player.frame(c, out=buf), repeat=200, warmup=20)
    fields = np.stack([player.unit_field(i) for i in range(player.n_muscles)])
    t_dense = median_seconds(
        lambda: v0 + np.tensordot(c.astype(np.float32), fields, axes=1), repeat=7
    )
    report("playback frame (out=)", t_p, "numpy dense morph sum", t_dense, "≥ 2000 frames/s")
    print(f"playback: {1 / t_p:.0f} frames/s")
    happy = np.repeat(np.array(tables.TABLE2["happy"]), 2)
    t_h = median_seconds(lambda: player.frame(happy, out=buf), repeat=200, warmup=20)
    print(f"playback, 'happy' (8 of 18 muscles active): {1 / t_h:.0f} frames/s")

    w = np.clip((-0.1 - v0[:, 1]) / 0.25, 0, 1).astype(np.float32)
    pivot = (0.0, -0.05, 0.1)
    t_jf = median_seconds(lambda: facers.jaw_rotate(v0, w, pivot, 12.0), repeat=50)
    t_jn = median_seconds(lambda: numpy_jaw(v0, w, pivot, 12.0), repeat=15)
    report("jaw_rotate", t_jf, "numpy", t_jn)


if __name__ == "__main__":
    main()
