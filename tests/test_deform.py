"""Eq. 1 and the per-component eq. 3 deformation."""

from __future__ import annotations

import facers
import numpy as np
import pytest
from facers.deform import Constraints, default_sigma, deform, global_transform


def cloud(n: int = 400, seed: int = 0) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-1, 1, (n, 3))


def test_global_transform_is_eq_1() -> None:
    v = cloud()
    out = global_transform(v, (2.0, 1.0, 4.0), (1.0, 1.0, 2.0), origin=(0, 0, 0))
    np.testing.assert_allclose(out, v * [0.5, 1.0, 0.5], atol=1e-6)
    centred = global_transform(v + 5, (1, 1, 1), (1, 1, 1))
    np.testing.assert_allclose(centred.min(0) + centred.max(0), 0, atol=1e-5)
    with pytest.raises(facers.InputError, match="> 0"):
        global_transform(v, (1, 0, 1), (1, 1, 1))


def test_constraints_are_reproduced_component_by_component() -> None:
    v = cloud()
    idx = np.arange(0, 400, 7)
    u = np.full((len(idx), 3), np.nan)
    u[:, 0] = np.sin(v[idx, 1])  # x observed everywhere
    u[::2, 2] = 0.1 * v[idx[::2], 0]  # z observed on half the points
    out = deform(v, Constraints(idx, u))
    d = out - v
    np.testing.assert_allclose(d[idx, 0], u[:, 0], atol=1e-5)
    np.testing.assert_allclose(d[idx[::2], 2], u[::2, 2], atol=1e-5)
    np.testing.assert_allclose(d[:, 1], 0, atol=1e-6)  # y: no constraints, no motion


def test_affine_displacements_move_everything_affinely() -> None:
    v = cloud()
    idx = np.arange(0, 400, 5)
    m = np.array([[0.1, 0.0, 0.02], [0.0, -0.05, 0.0], [0.03, 0.0, 0.1]])
    u = v[idx] @ m.T + [0.2, -0.1, 0.05]
    out = deform(v, Constraints(idx, u), sigma=0.5)
    np.testing.assert_allclose(out - v, v @ m.T + [0.2, -0.1, 0.05], atol=1e-5)


@pytest.mark.parametrize("affine", ["none", "least_squares"])
def test_kernel_only_modes_interpolate(affine: str) -> None:
    v = cloud()
    idx = np.arange(0, 400, 7)
    u = np.full((len(idx), 3), np.nan)
    u[:, 0] = np.sin(v[idx, 1])
    u[:3, 2] = 0.05  # three centres: too few for eq. 3's exact affine part, fine without it
    d = deform(v, Constraints(idx, u), affine=affine) - v
    np.testing.assert_allclose(d[idx, 0], u[:, 0], atol=1e-5)
    np.testing.assert_allclose(d[idx[:3], 2], 0.05, atol=1e-5)
    np.testing.assert_allclose(d[:, 1], 0, atol=1e-6)


def test_without_affine_part_the_displacement_fades_away() -> None:
    v = cloud()
    near = np.flatnonzero(np.linalg.norm(v, axis=1) < 0.5)[:20]
    u = np.zeros((len(near), 3))
    u[:, 0] = 0.1
    far = np.linalg.norm(v, axis=1) > 1.5
    d = deform(v, Constraints(near, u), sigma=0.1, affine="none") - v
    np.testing.assert_allclose(d[near, 0], 0.1, atol=1e-5)
    assert np.abs(d[far, 0]).max() < 1e-3
    with pytest.raises(facers.InputError, match="affine"):
        deform(v, Constraints(near, u), affine="linear")


def test_repeated_vertices_are_averaged() -> None:
    v = cloud(50)
    idx = np.r_[np.arange(10), [3]]
    u = np.zeros((11, 3))
    u[3, 0], u[10, 0] = 0.1, 0.3
    d = deform(v, Constraints(idx, u)) - v
    assert d[3, 0] == pytest.approx(0.2, abs=1e-5)


def test_smoothing_per_constraint_and_for_the_rest() -> None:
    v = cloud()
    idx = np.arange(0, 400, 9)
    u = np.full((len(idx), 3), np.nan)
    u[:, 0] = 0.05 * np.sign(v[idx, 1])  # a step: no smooth field passes through it
    exact = deform(v, Constraints(idx, u), affine="none") - v
    smooth = deform(v, Constraints(idx, u), affine="none", smoothing=1.0) - v
    np.testing.assert_allclose(exact[idx, 0], u[:, 0], atol=1e-5)
    assert np.abs(smooth[idx, 0] - u[:, 0]).mean() > 0.1 * 0.05
    # Per-constraint λ: exact where λ = 0, whatever deform's own smoothing says.
    lam = np.where(np.arange(len(idx)) < 5, 0.0, 1.0)
    mixed = deform(v, Constraints(idx, u, noise=lam), affine="none", smoothing=5.0) - v
    np.testing.assert_allclose(mixed[idx[:5], 0], u[:5, 0], atol=1e-5)
    same = deform(v, Constraints(idx, u, noise=np.ones(len(idx))), affine="none") - v
    np.testing.assert_allclose(same, smooth, atol=1e-7)
    # Eq. 3's exact affine part takes the smoothing too.
    ex = deform(v, Constraints(idx, u), smoothing=1.0) - v
    assert np.abs(ex[idx, 0] - u[:, 0]).mean() > 0.1 * 0.05
    with pytest.raises(facers.InputError, match=r"^constraints.noise: .*>= 0"):
        Constraints(idx, u, noise=-lam)
    with pytest.raises(facers.ShapeError, match=r"^constraints.noise: "):
        Constraints(idx, u, noise=lam[:3])
    with pytest.raises(facers.InputError, match=r"^smoothing: "):
        deform(v, Constraints(idx, u), smoothing=-1.0)


def test_repeated_measurements_count_as_one_less_noisy_one() -> None:
    """Two equal measurements with λ weigh as one with λ/2 (the mean of independent errors)."""
    v = cloud(60)
    twice = Constraints(np.r_[np.arange(8), np.arange(8)], np.tile(v[:8] * 0.1, (2, 1)),
                        noise=np.full(16, 1.0))  # fmt: skip
    once = Constraints(np.arange(8), v[:8] * 0.1, noise=np.full(8, 0.5))
    np.testing.assert_allclose(deform(v, twice, affine="none"), deform(v, once, affine="none"),
                               atol=1e-7)  # fmt: skip


def test_sigma_default_and_bad_input() -> None:
    v = cloud()
    assert default_sigma(v) == pytest.approx(0.1 * np.ptp(v[:, 1]))
    with pytest.raises(facers.ShapeError):
        Constraints(np.arange(3), np.zeros((3, 2)))
    with pytest.raises(facers.InputError, match="finite or NaN"):
        Constraints(np.arange(3), np.full((3, 3), np.inf))
    with pytest.raises(facers.IndexRangeError):
        deform(v, Constraints(np.array([0, 1, 2, 400]), np.zeros((4, 3))))
    with pytest.raises(facers.InputError, match="sigma"):
        deform(v, Constraints(np.arange(4), np.zeros((4, 3))), sigma=0)


def test_true_feature_lines_recover_a_synthetic_subject() -> None:
    """With exact feature-line displacements (the best snakes could give), eq. 3 per component
    removes most of what eq. 1 leaves: the bound the customization works towards."""
    generic = facers.load_generic()
    sub = facers.synthetic_subject(3, size=128)
    g, t = generic.vertices.astype(np.float64), sub.mesh.astype(np.float64)
    start = global_transform(g, np.ptp(g, axis=0), np.ptp(t, axis=0)) + (t.min(0) + t.max(0)) / 2
    idx, vals = [], []
    for name, line in generic.feature_lines.items():
        u = np.full((len(line), 3), np.nan)
        d = t[line] - start[line]
        views = generic.feature_line_views[name]
        if "front" in views:
            u[:, :2] = d[:, :2]
        if "side" in views:
            u[:, 1:] = d[:, 1:]
        idx.append(line)
        vals.append(u)
    out = deform(start, Constraints(np.concatenate(idx), np.concatenate(vals)))
    rms = lambda v: float(np.sqrt(((v - t) ** 2).sum(1).mean()))  # noqa: E731
    assert rms(out) < 0.3 * rms(start)
