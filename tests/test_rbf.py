"""The RBF interpolant of eq. 3: evaluation parity with numpy, the fit's properties, bad input,
and concurrent use."""

from __future__ import annotations

import dataclasses
import threading
from concurrent.futures import ThreadPoolExecutor
from typing import Any

import facers
import numpy as np
import pytest
from facers import _core
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

SIMD = ["avx512", "avx2-fma", "portable"]


def reference_eval(
    points: NDArray[np.float64],
    centers: NDArray[np.float64],
    coeffs: NDArray[np.float64],
    affine: NDArray[np.float64],
    sigma: float,
) -> NDArray[np.float64]:
    """Eq. 3 as written: f(p) = Σ_i c_i exp(−‖p − p_i‖/σ) + [x, y, z, 1]·A."""
    r = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=-1)  # (N, n)
    homogeneous = np.hstack([points, np.ones((len(points), 1))])  # (N, 4)
    return np.exp(-r / sigma) @ coeffs + homogeneous @ affine


def term_scale(
    points: NDArray[np.float64],
    centers: NDArray[np.float64],
    coeffs: NDArray[np.float64],
    affine: NDArray[np.float64],
    sigma: float,
) -> NDArray[np.float64]:
    """Σ of the magnitudes of the terms of eq. 3 per output: what "relative" is relative to,
    since the sum itself can cancel to ~0."""
    r = np.linalg.norm(points[:, None, :] - centers[None, :, :], axis=-1)
    homogeneous = np.abs(np.hstack([points, np.ones((len(points), 1))]))
    return np.exp(-r / sigma) @ np.abs(coeffs) + homogeneous @ np.abs(affine)


def random_problem(
    seed: int, n_points: int, n: int, k: int, spread: float = 1.0
) -> tuple[NDArray[np.float64], ...]:
    rng = np.random.default_rng(seed)
    points = rng.uniform(-spread, spread, (n_points, 3))
    centers = rng.uniform(-spread, spread, (n, 3))
    coeffs = rng.normal(size=(n, k))
    affine = rng.normal(size=(4, k))
    return points, centers, coeffs, affine


def available(simd: str) -> bool:
    try:
        _core.rbf_eval(
            np.zeros((1, 3)), np.zeros((1, 3)), np.ones((1, 1)), np.zeros((4, 1)), 1.0, simd
        )
    except facers.InputError:
        return False
    return True


# --- evaluation parity --------------------------------------------------------------------------


@pytest.mark.parametrize("simd", SIMD)
@pytest.mark.parametrize(
    ("n_points", "n", "k", "sigma"),
    [(1, 1, 1, 1.0), (7, 5, 2, 0.3), (8, 16, 3, 0.5), (1001, 60, 3, 0.2), (33, 9, 4, 2.0),
     (50, 12, 7, 0.7), (200, 30, 3, 1e-3), (200, 30, 3, 1e3)],
)  # fmt: skip
def test_every_kernel_matches_the_numpy_reference(
    simd: str, n_points: int, n: int, k: int, sigma: float
) -> None:
    if not available(simd):
        pytest.skip(f"this CPU has no {simd}")
    points, centers, coeffs, affine = random_problem(n_points + n + k, n_points, n, k)
    got = _core.rbf_eval(points, centers, coeffs, affine, sigma, simd)
    want = reference_eval(points, centers, coeffs, affine, sigma)
    assert got.shape == (n_points, k) and got.dtype == np.float64
    assert np.all(np.abs(got - want) <= 1e-9 * term_scale(points, centers, coeffs, affine, sigma))


def test_public_eval_matches_reference_far_from_the_origin() -> None:
    # Head-sized data offset from the origin, and points far beyond the kernel's reach.
    points, centers, coeffs, affine = random_problem(3, 500, 40, 3)
    points = points * 5 + [10.0, -3.0, 2.0]
    centers = centers * 0.5 + [10.0, -3.0, 2.0]
    got = facers.rbf_eval(points, centers, coeffs, affine, 0.1)
    want = reference_eval(points, centers, coeffs, affine, 0.1)
    assert np.all(np.abs(got - want) <= 1e-9 * term_scale(points, centers, coeffs, affine, 0.1))


def test_one_dimensional_coefficients_give_one_dimensional_values() -> None:
    points, centers, coeffs, affine = random_problem(4, 20, 6, 1)
    got = facers.rbf_eval(points, centers, coeffs[:, 0], affine[:, 0], 0.4)
    assert got.shape == (20,)
    np.testing.assert_allclose(
        got, reference_eval(points, centers, coeffs, affine, 0.4)[:, 0], rtol=1e-9, atol=1e-12
    )


def test_any_layout_and_lossless_dtype_is_accepted() -> None:
    points, centers, coeffs, affine = random_problem(5, 64, 10, 3)
    want = facers.rbf_eval(points, centers, coeffs, affine, 0.5)
    big = np.zeros((64, 6))
    big[:, ::2] = points
    strided = big[:, ::2]  # non-contiguous view
    fortran = np.asfortranarray(coeffs)
    frozen = centers.copy()
    frozen.setflags(write=False)
    got = facers.rbf_eval(strided, frozen, fortran, affine.T.copy().T, 0.5)
    np.testing.assert_array_equal(got, want)
    ints = np.arange(30).reshape(10, 3)
    points32 = points.astype(np.float32)
    got = facers.rbf_eval(points32, ints, coeffs, affine, 2)
    want = reference_eval(points32.astype(np.float64), ints.astype(np.float64), coeffs, affine, 2.0)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-9)


def test_concurrent_calls_from_threads_are_correct() -> None:
    problems = [random_problem(seed, 3000, 50, 3) for seed in range(8)]
    want = [reference_eval(*prob, 0.3) for prob in problems]
    barrier = threading.Barrier(8)

    def run(i: int) -> NDArray[np.float64]:
        barrier.wait()
        out = problems[i][0]
        for _ in range(5):
            out = facers.rbf_eval(*problems[i], 0.3)
        return out

    with ThreadPoolExecutor(max_workers=8) as pool:
        got = list(pool.map(run, range(8)))
    for g, w, prob in zip(got, want, problems, strict=True):
        assert np.all(np.abs(g - w) <= 1e-9 * term_scale(*prob, 0.3))


# --- the fit ------------------------------------------------------------------------------------


def reference_fit(
    centers: NDArray[np.float64], values: NDArray[np.float64], sigma: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """The (n+4)-square system of eq. 3 solved directly: [[Φ, P], [Pᵀ, 0]] [c; a] = [u; 0]."""
    n = len(centers)
    phi = np.exp(-np.linalg.norm(centers[:, None] - centers[None], axis=-1) / sigma)
    p = np.hstack([centers, np.ones((n, 1))])
    system = np.block([[phi, p], [p.T, np.zeros((4, 4))]])
    rhs = np.vstack([values, np.zeros((4, values.shape[1]))])
    solution = np.linalg.solve(system, rhs)
    return solution[:n], solution[n:]


def test_fit_matches_the_direct_solve_of_the_system() -> None:
    rng = np.random.default_rng(11)
    centers = rng.uniform(-0.5, 0.5, (40, 3))
    values = rng.normal(size=(40, 3))
    fit = facers.rbf_fit(centers, values, 0.3)
    coeffs, affine = reference_fit(centers, values, 0.3)
    np.testing.assert_allclose(fit.coeffs, coeffs, rtol=1e-8, atol=1e-10 * np.abs(coeffs).max())
    np.testing.assert_allclose(fit.affine, affine, rtol=1e-8, atol=1e-10 * np.abs(affine).max())
    assert fit.sigma == 0.3
    np.testing.assert_array_equal(fit.centers, centers)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(4, 60),
    k=st.integers(1, 4),
    sigma=st.floats(0.02, 3.0),
    offset=st.floats(-100.0, 100.0),
    size=st.floats(0.01, 100.0),
)
def test_fit_reproduces_its_constraints_and_side_conditions(
    seed: int, n: int, k: int, sigma: float, offset: float, size: float
) -> None:
    rng = np.random.default_rng(seed)
    centers = offset + size * rng.uniform(-1, 1, (n, 3))
    values = rng.normal(size=(n, k))
    fit = facers.rbf_fit(centers, values, sigma * size)  # σ relative to the centres' spread
    assert fit.coeffs.shape == (n, k) and fit.affine.shape == (4, k)
    # The constraints u_i = f(p_i), through the Rust kernel.
    assert np.abs(fit(centers) - values).max() <= 1e-7 * np.abs(values).max()
    # Σ c_i = 0 and Σ c_i p_iᵀ = 0, relative to the size of the terms (and of the values, for
    # coefficients that are themselves rounding noise).
    floor = 1e-14 * np.abs(values).max()
    c_scale = np.abs(fit.coeffs).sum(axis=0)
    assert np.all(np.abs(fit.coeffs.sum(axis=0)) <= 1e-10 * c_scale + floor)
    moments = centers.T @ fit.coeffs
    m_scale = np.abs(centers).T @ np.abs(fit.coeffs)
    assert np.all(np.abs(moments) <= 1e-10 * m_scale + floor * np.abs(centers).max())


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(4, 50), sigma=st.floats(0.05, 5.0))
def test_an_affine_field_is_reproduced_exactly(seed: int, n: int, sigma: float) -> None:
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1, 1, (n, 3))
    linear, shift = rng.normal(size=(3, 3)), rng.normal(size=3)
    fit = facers.rbf_fit(centers, centers @ linear + shift, sigma)
    assert np.abs(fit.coeffs).max() <= 1e-9 * (np.abs(linear).max() + np.abs(shift).max())
    np.testing.assert_allclose(fit.affine[:3], linear, atol=1e-9)
    np.testing.assert_allclose(fit.affine[3], shift, atol=1e-9)
    elsewhere = rng.uniform(-3, 3, (100, 3))
    np.testing.assert_allclose(fit(elsewhere), elsewhere @ linear + shift, atol=1e-8)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(5, 50), sigma=st.floats(0.05, 3.0))
def test_smoothing_solves_the_regularized_system(seed: int, n: int, sigma: float) -> None:
    """(Φ + Λ) c + P a = u with the side conditions: each value is missed by exactly λ_i c_i."""
    rng = np.random.default_rng(seed)
    centers = rng.uniform(-1, 1, (n, 3))
    values = rng.normal(size=(n, 2))
    lam = rng.uniform(0.0, 2.0, n)
    fit = facers.rbf_fit(centers, values, sigma, smoothing=lam)
    np.testing.assert_allclose(
        fit(centers) + lam[:, None] * fit.coeffs, values, atol=1e-8 * np.abs(values).max()
    )
    assert np.abs(fit.coeffs.sum(axis=0)).max() <= 1e-9 * np.abs(fit.coeffs).sum()
    exact = facers.rbf_fit(centers, values, sigma, smoothing=0.0)
    np.testing.assert_array_equal(exact.coeffs, facers.rbf_fit(centers, values, sigma).coeffs)


def test_more_smoothing_follows_noisy_values_less_closely() -> None:
    rng = np.random.default_rng(4)
    centers = rng.uniform(-1, 1, (60, 3))
    values = np.sin(2 * centers[:, 0]) + 0.1 * rng.normal(size=60)
    misses = [
        np.abs(facers.rbf_fit(centers, values, 0.4, smoothing=lam)(centers) - values).mean()
        for lam in (0.0, 0.1, 1.0, 10.0)
    ]
    assert misses[0] < 1e-9 and np.all(np.diff(misses) > 0)


def test_one_dimensional_values_fit_one_dimensional_coefficients() -> None:
    rng = np.random.default_rng(2)
    centers = rng.uniform(-1, 1, (12, 3))
    values = rng.normal(size=12)
    fit = facers.rbf_fit(centers, values, 0.5)
    assert fit.coeffs.shape == (12,) and fit.affine.shape == (4,) and fit.k == 1
    out = fit(centers)
    assert out.shape == (12,)
    np.testing.assert_allclose(out, values, atol=1e-10)
    two_d = facers.rbf_fit(centers, values[:, None], 0.5)
    np.testing.assert_allclose(two_d.coeffs[:, 0], fit.coeffs, rtol=1e-12, atol=1e-14)


def test_rbf_is_frozen_and_read_only() -> None:
    rng = np.random.default_rng(3)
    fit = facers.rbf_fit(rng.uniform(-1, 1, (8, 3)), rng.normal(size=(8, 2)), 0.5)
    with pytest.raises(dataclasses.FrozenInstanceError):
        fit.sigma = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        fit.coeffs[0, 0] = 1.0
    rebuilt = facers.RBF(fit.centers.tolist(), fit.coeffs, fit.affine, 0.5)
    np.testing.assert_array_equal(rebuilt(fit.centers), fit(fit.centers))
    assert "n=8" in repr(fit) and "k=2" in repr(fit)


# --- bad input ----------------------------------------------------------------------------------


def good_eval_args() -> dict[str, Any]:
    points, centers, coeffs, affine = random_problem(0, 10, 6, 3)
    return {"points": points, "centers": centers, "coeffs": coeffs, "affine": affine, "sigma": 0.5}


def with_nan(a: NDArray[np.float64], value: float = np.nan) -> NDArray[np.float64]:
    a = a.copy()
    a.flat[a.size // 2] = value
    return a


EVAL_BAD: list[tuple[str, Any, type[facers.FacersError]]] = [
    ("points", np.zeros((10, 3), dtype=complex), facers.DTypeError),
    ("points", np.array([["a", "b", "c"]]), facers.DTypeError),
    ("points", np.zeros((10, 2)), facers.ShapeError),
    ("points", np.zeros(30), facers.ShapeError),
    ("points", np.zeros((0, 3)), facers.InputError),
    ("points", "with_nan", facers.NonFiniteError),
    ("points", "with_inf", facers.NonFiniteError),
    ("centers", np.zeros((6, 4)), facers.ShapeError),
    ("centers", np.zeros((0, 3)), facers.InputError),
    ("centers", "with_inf", facers.NonFiniteError),
    ("coeffs", np.zeros((5, 3)), facers.ShapeError),
    ("coeffs", np.zeros((6, 3, 1)), facers.ShapeError),
    ("coeffs", np.zeros((6, 0)), facers.InputError),
    ("coeffs", "with_nan", facers.NonFiniteError),
    ("coeffs", np.zeros((6, 3), dtype=object), facers.DTypeError),
    ("affine", np.zeros((3, 3)), facers.ShapeError),
    ("affine", np.zeros((4, 2)), facers.ShapeError),
    ("affine", np.zeros(4), facers.ShapeError),
    ("affine", "with_nan", facers.NonFiniteError),
    ("sigma", 0.0, facers.InputError),
    ("sigma", -1.0, facers.InputError),
    ("sigma", float("nan"), facers.InputError),
    ("sigma", float("inf"), facers.InputError),
    ("sigma", "wide", facers.InputError),
]


@pytest.mark.parametrize(("arg", "bad", "error"), EVAL_BAD)
def test_bad_eval_input_names_the_argument(arg: str, bad: Any, error: type[Exception]) -> None:
    kwargs = good_eval_args()
    if isinstance(bad, str) and bad in ("with_nan", "with_inf"):
        bad = with_nan(kwargs[arg], np.nan if bad == "with_nan" else -np.inf)
    kwargs[arg] = bad
    with pytest.raises(error, match=rf"^{arg}: "):
        facers.rbf_eval(**kwargs)


def test_core_rechecks_shapes_and_layout() -> None:
    kwargs = good_eval_args()
    args = [kwargs[a] for a in ("points", "centers", "coeffs", "affine", "sigma")]
    with pytest.raises(facers.ShapeError, match=r"^coeffs: expected shape \(6, k\)"):
        _core.rbf_eval(args[0], args[1], args[2][:5], args[3], 0.5)
    with pytest.raises(facers.ShapeError, match=r"^affine: expected shape \(4, 3\)"):
        _core.rbf_eval(args[0], args[1], args[2], args[3][:, :2], 0.5)
    with pytest.raises(facers.InputError, match=r"^points: .*C-contiguous"):
        _core.rbf_eval(np.asfortranarray(args[0]), *args[1:4], 0.5)
    with pytest.raises(facers.InputError, match=r"^sigma: "):
        _core.rbf_eval(*args[:4], -0.5)
    with pytest.raises(facers.NonFiniteError, match=r"^centers: "):
        _core.rbf_eval(args[0], with_nan(args[1]), *args[2:4], 0.5)
    with pytest.raises(facers.InputError, match=r"^simd: "):
        _core.rbf_eval(*args, "sse9")
    assert _core.rbf_simd() in SIMD


@pytest.mark.parametrize("simd", SIMD)
def test_a_sigma_too_small_for_the_coordinates_is_refused(simd: str) -> None:
    # Scaled by 1/σ, coordinates of 1e9 overflow: the kernels would subtract infinities (NaN).
    points = np.array([[1e9, 0.0, 0.0], [0.1, 0.2, 0.3]])
    centers = np.array([[1e9, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 1.0, 1.0], [2.0, 0.0, 1.0]])
    coeffs, affine = np.ones((4, 1)), np.zeros((4, 1))
    if not available(simd):
        pytest.skip(f"this CPU has no {simd}")
    with pytest.raises(facers.InputError, match=r"^sigma: 1e-300 is too small"):
        _core.rbf_eval(points, centers, coeffs, affine, 1e-300, simd)
    with pytest.raises(facers.InputError, match=r"^sigma: "):
        facers.rbf_eval(points, centers, coeffs, affine, 1e-300)


def good_fit_args() -> dict[str, Any]:
    rng = np.random.default_rng(0)
    return {
        "centers": rng.uniform(-1, 1, (10, 3)),
        "values": rng.normal(size=(10, 3)),
        "sigma": 0.5,
    }


def duplicated() -> NDArray[np.float64]:
    centers = np.random.default_rng(0).uniform(-1, 1, (10, 3))
    centers[7] = centers[2] + 1e-12
    return centers


def coplanar() -> NDArray[np.float64]:
    rng = np.random.default_rng(0)
    centers = rng.uniform(-1, 1, (10, 3))
    centers[:, 2] = 0.3 * centers[:, 0] - 0.2 * centers[:, 1] + 0.1  # a tilted plane
    return centers


FIT_BAD: list[tuple[str, Any, type[facers.FacersError], str]] = [
    ("centers", np.zeros((10, 3), dtype=complex), facers.DTypeError, "dtype"),
    ("centers", np.zeros((10, 2)), facers.ShapeError, "shape"),
    ("centers", np.zeros((0, 3)), facers.InputError, "empty"),
    ("centers", np.eye(3), facers.InputError, "at least 4"),
    ("centers", duplicated(), facers.InputError, "centres 2 and 7 coincide"),
    ("centers", coplanar(), facers.InputError, "coplanar"),
    ("centers", np.outer(np.arange(10.0), [1.0, 2.0, 3.0]), facers.InputError, "collinear"),
    ("centers", "with_nan", facers.NonFiniteError, "not finite"),
    ("values", np.zeros((9, 3)), facers.ShapeError, r"expected shape \(10, k\)"),
    ("values", np.zeros((10, 3, 1)), facers.ShapeError, "shape"),
    ("values", np.zeros((10, 0)), facers.InputError, "empty"),
    ("values", "with_inf", facers.NonFiniteError, "not finite"),
    ("sigma", 0.0, facers.InputError, "> 0"),
    ("sigma", -2.0, facers.InputError, "> 0"),
    ("sigma", float("inf"), facers.InputError, "> 0"),
    ("sigma", 1e12, facers.InputError, "singular"),
    ("smoothing", -0.1, facers.InputError, ">= 0"),
    ("smoothing", float("nan"), facers.InputError, ">= 0"),
    ("smoothing", "much", facers.InputError, "a number"),
    ("smoothing", ["a"] * 10, facers.InputError, "a number"),
    ("smoothing", np.ones(9), facers.ShapeError, r"shape \(10,\)"),
]


@pytest.mark.parametrize(("arg", "bad", "error", "says"), FIT_BAD)
def test_bad_fit_input_names_the_argument(
    arg: str, bad: Any, error: type[Exception], says: str
) -> None:
    kwargs = good_fit_args()
    if isinstance(bad, str) and bad in ("with_nan", "with_inf"):
        bad = with_nan(kwargs[arg], np.nan if bad == "with_nan" else np.inf)
    kwargs[arg] = bad
    with pytest.raises(error, match=rf"^{arg}: .*{says}"):
        facers.rbf_fit(**kwargs)


def test_close_but_distinct_centres_are_accepted() -> None:
    centers = np.random.default_rng(0).uniform(-1, 1, (10, 3))
    centers[7] = centers[2] + 1e-6
    fit = facers.rbf_fit(centers, np.arange(10.0), 0.5)
    np.testing.assert_allclose(fit(centers), np.arange(10.0), atol=1e-6)
