"""Snakes (SPEC §1.5): the banded and cyclic solves against a dense reference, convergence onto
synthetic contours, end conditions, the zero-force behaviour the theory predicts, bad input."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
import pytest
from facers import snake
from facers.errors import DTypeError, FacersError, InputError, NonFiniteError, ShapeError
from numpy.typing import NDArray

SIZE = 256


# ---------------------------------------------------------------------------------------------
# Fixtures, generated in code.


def blurred(mask: NDArray[np.bool_], seed: int = 0) -> NDArray[np.uint8]:
    """A two-tone image of ``mask`` (grey 60 / 190), blurred (σ = 2 px) with a little noise."""
    img = np.where(mask, 190.0, 60.0).astype(np.float32)
    img = np.asarray(cv2.GaussianBlur(img, (0, 0), 2.0), np.float32)
    img += np.random.default_rng(seed).normal(0.0, 3.0, img.shape).astype(np.float32)
    out: NDArray[np.uint8] = np.clip(img, 0, 255).round().astype(np.uint8)
    return out


def ellipse_image(cx: float, cy: float, a: float, b: float) -> NDArray[np.uint8]:
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    return blurred(((cols - cx) / a) ** 2 + ((rows - cy) / b) ** 2 <= 1.0)


def ellipse(cx: float, cy: float, a: float, b: float, n: int) -> NDArray[np.float64]:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([cx + a * np.cos(t), cy + b * np.sin(t)], 1)


def distance_to(curve: NDArray[np.float64], points: NDArray[np.float64]) -> NDArray[np.float64]:
    """Distance from each point to a densely sampled curve (m, 2)."""
    d = np.linalg.norm(points[:, None, :] - curve[None, :, :], axis=-1)
    out: NDArray[np.float64] = d.min(axis=1)
    return out


def wave(cols: NDArray[Any]) -> NDArray[np.float64]:
    """The open test contour: row = 128 + 12 sin(2π col / 120)."""
    out: NDArray[np.float64] = 128.0 + 12.0 * np.sin(2.0 * np.pi * np.asarray(cols) / 120.0)
    return out


def wave_image() -> NDArray[np.uint8]:
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    return blurred(rows >= wave(cols))


def dense_matrix(n: int, alpha: float, beta: float, closed: bool) -> NDArray[np.float64]:
    """A = α D1ᵀD1 + β D2ᵀD2 from the difference operators (wrapped for a closed line)."""
    rows1 = n if closed else n - 1
    rows2 = n if closed else n - 2
    d1 = np.zeros((rows1, n))
    for i in range(rows1):
        d1[i, i] -= 1.0
        d1[i, (i + 1) % n] += 1.0
    d2 = np.zeros((rows2, n))
    for i in range(rows2):
        for k, c in enumerate((1.0, -2.0, 1.0)):
            d2[i, (i + k) % n] += c
    out: NDArray[np.float64] = alpha * d1.T @ d1 + beta * d2.T @ d2
    return out


def uniform_force(vector: tuple[float, float]) -> snake.ForceField:
    field = np.empty((SIZE, SIZE, 2), np.float32)
    field[:, :] = vector
    return snake.ForceField.given(field)


# ---------------------------------------------------------------------------------------------
# The linear systems.


def test_interior_rows_are_the_pentadiagonal_stencil() -> None:
    alpha, beta = 0.3, 1.7
    a = dense_matrix(12, alpha, beta, closed=False)
    assert np.allclose(
        a[5, 3:8], [beta, -alpha - 4 * beta, 2 * alpha + 6 * beta, -alpha - 4 * beta, beta]
    )
    d0, d1, d2 = snake.snake_matrix(12, alpha, beta, closed=False)
    assert np.allclose(np.diag(a), d0)
    assert np.allclose(np.diag(a, 1), d1[:-1])
    assert np.allclose(np.diag(a, 2), d2[:-2])


LINES = [(True, "free")] + [
    (False, ends) for ends in ("free", "fixed", ("fixed", "free"), ("free", "fixed"))
]


@pytest.mark.parametrize(("closed", "ends"), LINES)
@pytest.mark.parametrize("n", [3, 4, 5, 7, 8, 9, 40, 333])
def test_one_step_equals_a_dense_solve(closed: bool, n: int, ends: Any) -> None:
    """Closed lines of n < 8 use a dense inverse, longer ones Woodbury on the banded part."""
    alpha, beta, gamma, kappa = 0.7, 2.5, 0.9, 1.3
    rng = np.random.default_rng(n)
    x0 = rng.uniform(20.0, 230.0, (n, 2))
    f = (1.5, -0.75)
    fit = snake.fit_snake(
        uniform_force(f), x0, closed=closed, ends=ends, alpha=alpha, beta=beta, gamma=gamma,
        kappa=kappa, iterations=1, resample_every=0,
    )  # fmt: skip
    m = dense_matrix(n, alpha, beta, closed) + gamma * np.eye(n)
    rhs = gamma * x0 + kappa * np.asarray(f)
    pair = (ends, ends) if isinstance(ends, str) else ends
    fixed = [] if closed else [i for i, e in zip((0, n - 1), pair, strict=True) if e == "fixed"]
    for i in fixed:  # a fixed point: the identity row, it keeps its place
        m[i] = 0.0
        m[i, i] = 1.0
        rhs[i] = x0[i]
    expect = np.linalg.solve(m, rhs)
    assert np.allclose(fit.points, expect, rtol=0, atol=1e-9)
    for i in fixed:
        assert np.array_equal(fit.points[i], x0[i])


# ---------------------------------------------------------------------------------------------
# Convergence onto synthetic contours.


@pytest.mark.parametrize("offset", [8.0, -6.0])
def test_closed_snake_converges_onto_a_circle(offset: float) -> None:
    img = ellipse_image(128.0, 128.0, 60.0, 60.0)
    init = ellipse(128.0, 128.0, 60.0 + offset, 60.0 + offset, 120)
    fit = snake.fit_snake(img, init, closed=True)
    err = np.abs(np.linalg.norm(fit.points - 128.0, axis=1) - 60.0)
    assert fit.converged and fit.iterations < 60
    assert err.mean() < 0.3 and err.max() < 1.0
    assert fit.residual < 0.3


@pytest.mark.parametrize("offset", [10.0, -7.0])
def test_closed_snake_converges_onto_an_ellipse(offset: float) -> None:
    img = ellipse_image(120.0, 130.0, 90.0, 50.0)
    init = ellipse(124.0, 127.0, 90.0 + offset, 50.0 + offset, 150)  # also a little off-centre
    fit = snake.fit_snake(img, init, closed=True, resample_every=10)
    err = distance_to(ellipse(120.0, 130.0, 90.0, 50.0, 4000), fit.points)
    assert fit.converged
    assert err.mean() < 0.3 and err.max() < 1.0
    # Resampling keeps the points evenly spaced along the line.
    seg = np.linalg.norm(np.diff(np.vstack([fit.points, fit.points[:1]]), axis=0), axis=1)
    assert seg.max() < 1.3 * seg.min()


def test_open_snake_with_free_ends_converges_onto_a_curve() -> None:
    cols = np.linspace(30.0, 220.0, 80)
    init = np.stack([cols, wave(cols) - 8.0], 1)
    fit = snake.fit_snake(wave_image(), init, closed=False, ends="free")
    cc = np.linspace(0.0, SIZE - 1.0, 5000)
    err = distance_to(np.stack([cc, wave(cc)], 1), fit.points)
    assert fit.converged
    assert err.mean() < 0.3 and err.max() < 1.0
    # Free ends moved onto the curve, about 8 px.
    assert np.linalg.norm(fit.points[0] - init[0]) > 6.0
    assert np.linalg.norm(fit.points[-1] - init[-1]) > 6.0


def test_fixed_ends_stay_fixed() -> None:
    cols = np.linspace(30.0, 220.0, 80)
    init = np.stack([cols, wave(cols) + 7.0], 1)
    init[[0, -1], 1] = wave(init[[0, -1], 0])  # the ends start on the curve
    for ends in ("fixed", ("fixed", "free"), ("free", "fixed")):
        fit = snake.fit_snake(wave_image(), init, closed=False, ends=ends)
        pair = (ends, ends) if isinstance(ends, str) else ends
        for i, e in zip((0, -1), pair, strict=True):
            moved = np.linalg.norm(fit.points[i] - init[i])
            assert (moved == 0.0) if e == "fixed" else (moved > 0.0)
        cc = np.linspace(0.0, SIZE - 1.0, 5000)
        err = distance_to(np.stack([cc, wave(cc)], 1), fit.points)
        assert err.mean() < 0.5


def test_rgb_and_gray_images_give_the_same_fit() -> None:
    gray = ellipse_image(128.0, 128.0, 70.0, 45.0)
    rgb = np.repeat(gray[:, :, None], 3, axis=2)
    init = ellipse(128.0, 128.0, 77.0, 52.0, 90)
    a = snake.fit_snake(gray, init, closed=True)
    b = snake.fit_snake(rgb, init, closed=True)
    assert np.allclose(a.points, b.points, atol=1e-6)


def test_force_from_an_edge_map() -> None:
    edges = np.zeros((SIZE, SIZE), bool)
    edges[100, 40:200] = True
    cols = np.linspace(60.0, 180.0, 30)
    init = np.stack([cols, np.full(30, 112.0)], 1)
    force = snake.ForceField.from_edges(edges)
    assert force.kind == "distance" and force.edge_points.shape == (160, 2)
    fit = snake.fit_snake(force, init, closed=False, ends="free")
    assert np.allclose(fit.points[:, 1], 100.0, atol=0.05)
    assert fit.residual < 0.05


def test_force_from_a_strength_map_is_sub_pixel() -> None:
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    r = np.hypot(cols - 128.4, rows - 127.7)
    ridge = np.exp(-((r - 50.0) ** 2) / (2.0 * 1.5**2))  # a boundary probability, say
    force = snake.ForceField.from_edges(ridge, threshold=0.3)
    assert force.edge_normals is not None
    radial = np.abs(np.linalg.norm(force.edge_points - [128.4, 127.7], axis=1) - 50.0)
    assert force.edge_points.shape[0] > 250 and radial.mean() < 0.05
    fit = snake.fit_snake(force, ellipse(128.4, 127.7, 58.0, 58.0, 100), closed=True)
    err = np.abs(np.linalg.norm(fit.points - [128.4, 127.7], axis=1) - 50.0)
    assert fit.converged and err.mean() < 0.1


def test_a_field_around_the_line() -> None:
    img = ellipse_image(128.0, 128.0, 60.0, 40.0)
    init = ellipse(128.0, 128.0, 68.0, 48.0, 80)
    force = snake.ForceField.around(img, init, margin=10.0, sigma=1.5)
    assert force.origin == (50, 70) and force.shape == (117, 157)
    a = snake.fit_snake(force, init, closed=True)
    b = snake.fit_snake(img, init, closed=True)
    err = distance_to(ellipse(128.0, 128.0, 60.0, 40.0, 4000), a.points)
    assert err.mean() < 0.3
    assert np.abs(a.points - b.points).max() < 0.2  # σ 1.5 vs 2 px: the same edge
    with pytest.raises(InputError, match="margin"):
        snake.ForceField.around(img, init, margin=-1.0)


def test_points_outside_the_region_are_pulled_in() -> None:
    img = ellipse_image(128.0, 128.0, 40.0, 40.0)
    force = snake.ForceField.from_image(img, roi=(78, 78, 178, 178))
    assert force.shape == (100, 100) and force.origin == (78, 78)
    f = force.sample(np.array([[20.0, 128.0], [128.0, 240.0]]))
    assert f[0, 0] > 60.0 and abs(f[0, 1]) < 1.0  # towards the circle's left side
    assert f[1, 1] < -60.0 and abs(f[1, 0]) < 1.0


def test_sampling_is_bilinear_and_matches_the_dense_field() -> None:
    rows, cols = np.mgrid[0:40, 0:50]
    linear = np.stack([0.5 * cols - 0.25 * rows, 0.1 * cols + 2.0], 2)
    force = snake.ForceField.given(linear, origin=(10, 20))
    pts = np.array([[10.0, 20.0], [33.3, 41.7], [59.0, 59.0], [47.25, 22.5]])
    local = pts - [10.0, 20.0]
    expect = np.stack([0.5 * local[:, 0] - 0.25 * local[:, 1], 0.1 * local[:, 0] + 2.0], 1)
    assert np.allclose(force.sample(pts), expect, atol=1e-5)
    img = ellipse_image(128.0, 128.0, 40.0, 30.0)
    dist = snake.ForceField.from_image(img, roi=(60, 70, 200, 190))
    dense = dist.field
    assert dense.shape == (120, 140, 2) and dist.shape == (120, 140)
    r, c = np.mgrid[0:120:7, 0:140:9]
    at = np.stack([c.ravel() + 60.0, r.ravel() + 70.0], 1)
    assert np.allclose(dist.sample(at), dense[r.ravel(), c.ravel()], atol=1e-4)
    # Across the edge: the force at a pixel is its offset to the nearest edge's tangent line.
    assert dist.edge_normals is not None
    assert np.allclose(np.linalg.norm(dist.edge_normals, axis=1), 1.0)


def test_edge_points_are_sub_pixel() -> None:
    img = ellipse_image(128.3, 127.6, 50.0, 50.0)
    pts = snake.ForceField.from_image(img).edge_points
    r = np.linalg.norm(pts - [128.3, 127.6], axis=1)
    assert pts.shape[0] > 250
    assert np.abs(r - 50.0).mean() < 0.2


# ---------------------------------------------------------------------------------------------
# Zero external force: what the internal energy alone does.


def zero_force() -> snake.ForceField:
    return uniform_force((0.0, 0.0))


def test_zero_force_keeps_a_straight_line_with_fixed_ends() -> None:
    init = np.stack([np.linspace(20.0, 200.0, 25), np.linspace(50.0, 90.0, 25)], 1)
    fit = snake.fit_snake(zero_force(), init, closed=False, ends="fixed", alpha=1.0, beta=1.0)
    assert np.allclose(fit.points, init, atol=1e-9)
    assert fit.converged and fit.iterations == 1


def test_zero_force_keeps_a_line_with_free_ends_straight_and_shrinks_it() -> None:
    init = np.stack([np.linspace(20.0, 200.0, 25), np.linspace(50.0, 90.0, 25)], 1)
    fit = snake.fit_snake(
        zero_force(), init, closed=False, ends="free", alpha=0.5, iterations=50, tol=1e-12
    )
    d = fit.points - init[0]
    direction = (init[-1] - init[0]) / np.linalg.norm(init[-1] - init[0])
    off_line = np.abs(d[:, 0] * direction[1] - d[:, 1] * direction[0])
    assert off_line.max() < 1e-9
    length = np.linalg.norm(fit.points[-1] - fit.points[0])
    assert length < np.linalg.norm(init[-1] - init[0]) - 1.0
    assert np.allclose(fit.points.mean(0), init.mean(0))  # tension has no net force


@pytest.mark.parametrize("resample_every", [0, 3])
def test_zero_force_shrinks_a_circle_as_predicted(resample_every: int) -> None:
    n, r0, steps = 40, 50.0, 30
    alpha, beta, gamma = 0.8, 0.4, 2.0
    init = ellipse(128.0, 128.0, r0, r0, n)
    fit = snake.fit_snake(
        zero_force(), init, closed=True, alpha=alpha, beta=beta, gamma=gamma,
        iterations=steps, tol=1e-12, resample_every=resample_every,
    )  # fmt: skip
    # The circle is the Fourier mode k = 1 of the cyclic matrix: each step scales it by
    # γ / (γ + λ1), λ1 = α (2 − 2 cos θ) + β (2 − 2 cos θ)², θ = 2π / n.
    s = 2.0 - 2.0 * np.cos(2.0 * np.pi / n)
    expect = r0 * (gamma / (gamma + alpha * s + beta * s * s)) ** steps
    radii = np.linalg.norm(fit.points - 128.0, axis=1)
    assert fit.iterations == steps and not fit.converged and np.isnan(fit.residual)
    assert np.allclose(radii, expect, rtol=1e-9)
    assert expect < 0.9 * r0


# ---------------------------------------------------------------------------------------------
# Bad input.


LINE = np.stack([np.linspace(20.0, 200.0, 10), np.full(10, 60.0)], 1)


@pytest.mark.parametrize(
    ("kwargs", "error", "words"),
    [
        ({"init": LINE[:, :1]}, ShapeError, "init: expected shape (N, 2)"),
        ({"init": LINE[None]}, ShapeError, "init"),
        ({"init": LINE[:2]}, InputError, "at least 3 points"),
        ({"init": LINE[:2], "closed": True}, InputError, "closed snake needs at least 3"),
        ({"init": np.where(LINE == 60.0, np.nan, LINE)}, NonFiniteError, "init"),
        ({"init": LINE.astype(complex)}, DTypeError, "init"),
        ({"closed": "yes"}, InputError, "closed"),
        ({"alpha": -1.0}, InputError, "alpha"),
        ({"beta": float("nan")}, InputError, "beta"),
        ({"gamma": 0.0}, InputError, "gamma"),
        ({"kappa": float("inf")}, InputError, "kappa"),
        ({"tol": 0.0}, InputError, "tol"),
        ({"iterations": 0}, InputError, "iterations"),
        ({"iterations": 2.5}, InputError, "iterations"),
        ({"resample_every": -1}, InputError, "resample_every"),
        ({"ends": "loose"}, InputError, "ends"),
        ({"ends": ("fixed",)}, InputError, "ends"),
        ({"image": np.zeros((SIZE, SIZE), np.float64)}, DTypeError, "image"),
        ({"image": np.zeros((SIZE, SIZE, 5), np.uint8)}, ShapeError, "image"),
        ({"image": np.full((SIZE, SIZE), 90, np.uint8)}, InputError, "no edges"),
        ({"init": LINE + 1000.0}, InputError, "lies outside the 256 x 256 image"),
        ({"image": np.zeros((2, 2), np.uint8), "init": LINE / 100.0}, InputError, "outside"),
    ],
)
def test_bad_input_raises_facers_errors(
    kwargs: dict[str, Any], error: type[FacersError], words: str
) -> None:
    args: dict[str, Any] = {"image": wave_image(), "init": LINE, "closed": False}
    args.update(kwargs)
    image = args.pop("image")
    init = args.pop("init")
    with pytest.raises(error, match=None) as info:
        snake.fit_snake(image, init, **args)
    assert words in str(info.value)
    assert isinstance(info.value, FacersError)


@pytest.mark.parametrize(
    ("call", "error", "words"),
    [
        (lambda: snake.ForceField.from_image(wave_image(), sigma=0.0), InputError, "sigma"),
        (lambda: snake.ForceField.from_image(wave_image(), low=0.5, high=0.2), InputError, "low"),
        (lambda: snake.ForceField.from_image(wave_image(), roi=(0, 0, 2, 90)), InputError, "roi"),
        (lambda: snake.ForceField.from_image(wave_image(), roi="all"), InputError, "roi"),
        (lambda: snake.ForceField.from_edges(np.zeros((9, 9))), InputError, "no edge pixels"),
        (lambda: snake.ForceField.from_edges(np.zeros((9, 9, 2))), ShapeError, "edges"),
        (lambda: snake.ForceField.from_edges(np.zeros((0, 9))), InputError, "edges"),
        (lambda: snake.ForceField.given(np.zeros((9, 9, 3))), ShapeError, "field"),
        (lambda: snake.ForceField.given(np.zeros((9, 9, 2)), origin=(1,)), InputError, "origin"),
        (lambda: snake.ForceField((0, 0), "given"), InputError, "either field"),
    ],
)
def test_bad_force_field_input(call: Any, error: type[FacersError], words: str) -> None:
    with pytest.raises(error) as info:
        call()
    assert words in str(info.value)
