"""Variational interpolation of displacements (paper §1.3, eq. 3).

The interpolant is

    f(p) = Σ_i c_i exp(−‖p − p_i‖ / σ) + [x, y, z, 1] · A

with ``n`` centres ``p_i``, coefficients ``c`` of shape ``(n, k)`` and an affine block ``A`` of
shape ``(4, k)`` whose rows multiply ``[x, y, z, 1]`` (the paper's ``M p + t``: ``A[:3] = Mᵀ``,
``A[3] = t``). :func:`rbf_fit` solves for ``c`` and ``A`` from constraints ``f(p_i) = u_i`` and
the side conditions ``Σ c_i = 0``, ``Σ c_i p_iᵀ = 0``; :func:`rbf_eval` (and :class:`RBF`)
evaluate it in the Rust core. Everything is float64: the systems can be ill-conditioned.

**The solver.** The (n+4)-square system ``[[Φ, P], [Pᵀ, 0]] [c; a] = [u; 0]`` is a symmetric
saddle-point system. It is solved by the null-space method: with an economic QR factorization
``P = Q₁ R`` and ``Π = I − Q₁Q₁ᵀ`` the projector onto ``null(Pᵀ)``, ``c`` is the solution in
``range(Π)`` (so ``Pᵀ c = 0``, the side conditions) of ``Π Φ c = Π u``. ``exp(−r/σ)`` is strictly
positive definite in 3D (the Matérn ν = ½ kernel), so ``Π Φ Π`` is positive definite on
``range(Π)``; adding ``α Q₁Q₁ᵀ`` (α the mean eigenvalue of ``Π Φ Π`` there) makes the n × n
matrix ``B = Π Φ Π + α Q₁Q₁ᵀ`` symmetric positive definite with the same conditioning, and
``B c = Π u`` is solved by LAPACK ``gesv`` (see the note in :func:`rbf_fit` on why not
Cholesky). Then ``R a = Q₁ᵀ (u − Φ c)``.

Why not a plain LU or LDLᵀ of the whole system: for σ large against the centres' spread Φ
approaches the all-ones matrix and the full system becomes ill-conditioned, while Π removes
exactly that constant part, so ``B`` keeps the conditioning of the information that is left;
and the side conditions hold to rounding by construction (``c`` is projected once more at the
end). Where the fit would be numerically meaningless (σ enormous against the centres' extent,
see ``MAX_SIGMA_RATIO``) it is refused with a clear error instead of returning noise. Forming
``B`` costs only products with the n × 4 matrix ``Q₁`` (an explicit n × (n−4) null-space basis
would cost two n³ products). ``P`` is built from centred, scaled
coordinates so that ``R`` is well-conditioned whatever the units and position of the head; ``A``
is mapped back to the caller's coordinates afterwards.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from . import _core
from ._validate import allocating, as_float_array, as_positive, as_real_array, shape_str
from .errors import InputError, ShapeError

__all__ = ["RBF", "pairwise_distances", "rbf_eval", "rbf_fit", "smoothing_diagonal"]

#: Centres closer than this fraction of their bounding-box diagonal count as duplicates.
DUPLICATE_TOL = 1e-9
#: σ larger than this many times the centres' extent is rejected: exp(−r/σ) ≈ 1 − r/σ then
#: keeps fewer than ~9 of float64's digits of r/σ, which is all the fit has to go on (measured:
#: the constraints are reproduced to ~1e-9 at this ratio, ~1e-3 at 1e12).
MAX_SIGMA_RATIO = 1e6
#: Centres whose smallest principal extent is below this fraction of the largest count as
#: coplanar (or collinear): the affine part would be undetermined.
COPLANAR_TOL = 1e-9


def _as_values(value: Any, name: str, n: int) -> NDArray[np.float64]:
    """Coerce coefficients or values: ``(n,)`` or ``(n, k)`` float64."""
    arr = as_real_array(value, name)
    if arr.ndim not in (1, 2):
        want = f"({n},) or ({n}, k)"
        raise ShapeError(f"{name}: expected shape {want}, got {shape_str(arr.shape)}")
    return as_float_array(arr, name, (n,) if arr.ndim == 1 else (n, "k"), np.float64)


def pairwise_distances(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """The (m, m) Euclidean distances between the rows of ``p`` (m, 3), bit for bit
    ``np.sqrt(((p[:, None] - p[None]) ** 2).sum(-1))``: the squared differences summed
    component by component in the same order, in place, without the (m, m, 3) intermediate
    and numpy's reduction over its short last axis (3 times faster)."""
    d = p[:, None, 0] - p[None, :, 0]
    out = d * d
    for k in range(1, p.shape[1]):
        np.subtract(p[:, None, k], p[None, :, k], out=d)
        d *= d
        out += d
    return np.sqrt(out, out=out)


def rbf_eval(
    points: Any, centers: Any, coeffs: Any, affine: Any, sigma: float
) -> NDArray[np.float64]:
    """Evaluate the interpolant of eq. 3 at ``points`` (in the Rust core, with the GIL released).

    Parameters
    ----------
    points : (N, 3) float64
        Where to evaluate. Any real dtype, layout or read-only array is converted.
    centers : (n, 3) float64
        The centres ``p_i``.
    coeffs : (n, k) or (n,) float64
        The RBF coefficients ``c_i``, one column per value component.
    affine : (4, k) or (4,) float64
        The affine block; its rows multiply ``[x, y, z, 1]``. 1-D exactly when ``coeffs`` is.
    sigma : float
        The kernel width σ > 0 of ``exp(−r/σ)``.

    Returns
    -------
    (N, k) float64, or (N,) when ``coeffs`` and ``affine`` are 1-D.

    Raises
    ------
    DTypeError, ShapeError, NonFiniteError, InputError
        For non-numeric, mis-shaped, NaN/inf or empty arrays and σ ≤ 0; the message names the
        argument.
    SizeError
        The (N, k) result (8·N·k bytes) or a conversion cannot be allocated: the message names
        ``points`` (or the argument converted) and the bytes.
    """
    s = as_positive(sigma, "sigma")
    c = as_float_array(centers, "centers", ("n", 3), np.float64)
    w = _as_values(coeffs, "coeffs", c.shape[0])
    affine = as_real_array(affine, "affine")
    if affine.ndim != w.ndim:
        want = "(4,)" if w.ndim == 1 else f"(4, {w.shape[1]})"
        why = "1-D like coeffs" if w.ndim == 1 else "2-D like coeffs"
        raise ShapeError(f"affine: expected shape {want} ({why}), got {shape_str(affine.shape)}")
    a = as_float_array(affine, "affine", (4,) if w.ndim == 1 else (4, w.shape[1]), np.float64)
    # The core checks the points are finite (same error): not scanned twice.
    p = as_float_array(points, "points", ("N", 3), np.float64, core_checks=True)
    if w.ndim == 1:
        return _core.rbf_eval(p, c, w[:, None], a[:, None], s)[:, 0]
    return _core.rbf_eval(p, c, w, a, s)


@dataclass(frozen=True, eq=False)
class RBF:
    """A fitted interpolant of eq. 3; call it on points to evaluate (see :func:`rbf_eval`).

    The arrays are read-only float64 copies. ``coeffs`` and ``affine`` are 2-D, ``(n, k)`` and
    ``(4, k)``, or 1-D, ``(n,)`` and ``(4,)``, when the interpolant was fitted to 1-D values.

    Attributes
    ----------
    centers : (n, 3) float64
    coeffs : (n, k) or (n,) float64
    affine : (4, k) or (4,) float64
        Rows multiply ``[x, y, z, 1]``.
    sigma : float
    """

    centers: NDArray[np.float64]
    coeffs: NDArray[np.float64]
    affine: NDArray[np.float64]
    sigma: float

    def __post_init__(self) -> None:
        centers = as_float_array(self.centers, "centers", ("n", 3), np.float64)
        coeffs = _as_values(self.coeffs, "coeffs", centers.shape[0])
        k = () if coeffs.ndim == 1 else (coeffs.shape[1],)
        affine = as_float_array(self.affine, "affine", (4, *k), np.float64)
        for name, arr in (("centers", centers), ("coeffs", coeffs), ("affine", affine)):
            arr = arr.copy()
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, "sigma", as_positive(self.sigma, "sigma"))

    @property
    def k(self) -> int:
        """Number of value components (1 for 1-D values)."""
        return 1 if self.coeffs.ndim == 1 else int(self.coeffs.shape[1])

    def __call__(self, points: Any) -> NDArray[np.float64]:
        """Evaluate at ``(N, 3)`` points: ``(N, k)`` float64, or ``(N,)`` for 1-D values."""
        return rbf_eval(points, self.centers, self.coeffs, self.affine, self.sigma)

    def __repr__(self) -> str:
        n = self.centers.shape[0]
        return f"RBF(n={n}, k={self.k}, sigma={self.sigma!r})"


def _thin(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """``a @ b`` for products with a thin factor (4 or k columns), without BLAS: OpenBLAS threads
    them, which measured 10-100x slower than einsum's own loop on a busy CPU."""
    out: NDArray[np.float64] = np.einsum("ij,jk->ik", a, b)
    return out


def _check_centers(c: NDArray[np.float64], sigma: float) -> None:
    n = c.shape[0]
    if n < 4:
        raise InputError(
            f"centers: at least 4 centres are needed to determine the affine part, got {n}"
        )
    diameter = float(np.linalg.norm(np.ptp(c, axis=0)))
    from scipy.spatial import cKDTree  # here: scipy.spatial costs 0.2 s to import

    pairs = cKDTree(c).query_pairs(DUPLICATE_TOL * diameter, output_type="ndarray")
    if len(pairs):
        i, j = sorted(int(x) for x in pairs[0])
        raise InputError(
            f"centers: centres {i} and {j} coincide (closer than {DUPLICATE_TOL:g} of the centres' "
            f"extent): {c[i].tolist()} and {c[j].tolist()}; merge or drop duplicates"
        )
    extents = np.linalg.svd(c - c.mean(axis=0), compute_uv=False)
    if extents[2] <= COPLANAR_TOL * extents[0]:
        kind = "collinear" if extents[1] <= COPLANAR_TOL * extents[0] else "coplanar"
        raise InputError(
            f"centers: the {n} centres are {kind}, so the affine part [x, y, z, 1]·A is "
            "undetermined; add centres off that plane"
        )
    if sigma > MAX_SIGMA_RATIO * diameter:
        raise InputError(
            f"sigma: {sigma:g} is {sigma / diameter:.3g} times the centres' extent; beyond "
            f"{MAX_SIGMA_RATIO:g} the kernel is numerically constant over the centres and the "
            "system numerically singular; use a smaller sigma"
        )


def smoothing_diagonal(smoothing: Any, n: int, name: str = "smoothing") -> NDArray[np.float64]:
    """λ for each of ``n`` centres from a scalar or an (n,) array, checked finite and ≥ 0."""
    try:
        lam = np.asarray(smoothing, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number >= 0 or an array of them") from None
    if lam.ndim == 0:
        lam = np.full(n, float(lam))
    elif lam.shape != (n,):
        raise ShapeError(f"{name}: expected a number or shape ({n},), got {shape_str(lam.shape)}")
    if not np.isfinite(lam).all() or (lam < 0).any():
        raise InputError(f"{name}: every value must be finite and >= 0")
    return lam


def rbf_fit(centers: Any, values: Any, sigma: float, *, smoothing: Any = 0.0) -> RBF:
    """Fit the interpolant of eq. 3 to ``f(centers[i]) = values[i]`` with the side conditions.

    Solves ``[[Φ, P], [Pᵀ, 0]] [c; a] = [u; 0]`` with ``Φ_ij = exp(−‖p_i − p_j‖/σ)`` and
    ``P = [p, 1]``, i.e. ``Σ c_i = 0`` and ``Σ c_i p_iᵀ = 0``, in float64 by the null-space
    method (see the module docstring for why). One factorization serves all ``k`` columns.

    Parameters
    ----------
    centers : (n, 3) float64
        The constrained points ``p_i``, n ≥ 4, not coplanar, no two coinciding (within
        ``DUPLICATE_TOL`` of their bounding-box diagonal).
    values : (n, k) or (n,) float64
        The prescribed values ``u_i`` (e.g. displacements, eq. 2).
    sigma : float
        The kernel width σ > 0, in the units of ``centers``.
    smoothing : float or (n,) float, default 0
        λ ≥ 0 added to Φ's diagonal (one for all centres, or one per centre): the fit then
        trades passing through ``values`` for a smaller kernel part, as Gaussian-process
        regression with measurement-noise variance λ (in units of the kernel's, which is 1 at
        r = 0). 0 is eq. 3's exact interpolation.

    Returns
    -------
    RBF
        With ``coeffs`` (n, k) and ``affine`` (4, k), or 1-D when ``values`` is.

    Raises
    ------
    DTypeError, ShapeError, NonFiniteError, InputError
        Bad arrays or σ; fewer than 4, duplicate or coplanar centres; and a system that is
        numerically singular (σ more than ``MAX_SIGMA_RATIO`` times the centres' extent).
    SizeError
        The dense n × n matrices (8·n² bytes each, a few of them: 8 MB at n = 1000, 800 MB at
        n = 10⁴) cannot be allocated; the message names ``centers``.
    """
    s = as_positive(sigma, "sigma")
    c = as_float_array(centers, "centers", ("n", 3), np.float64)
    n = c.shape[0]
    with allocating("centers", f"the ({n + 4}, {n + 4}) float64 interpolation system"):
        return _fit(c, values, s, smoothing)


def _fit(c: NDArray[np.float64], values: Any, s: float, smoothing: Any) -> RBF:
    """:func:`rbf_fit` after its first checks (its n × n matrices are allocated here)."""
    _check_centers(c, s)
    u = _as_values(values, "values", c.shape[0])
    n = c.shape[0]
    u2 = u.reshape(n, -1)
    lam = smoothing_diagonal(smoothing, n)

    # P in centred, scaled coordinates q = (p − mean) / scale: R stays well-conditioned.
    mean = c.mean(axis=0)
    scale = float(np.sqrt(((c - mean) ** 2).sum(axis=1).mean()))
    p_mat = np.hstack([(c - mean) / scale, np.ones((n, 1))])
    from scipy.spatial.distance import cdist

    phi = np.exp(-cdist(c, c) / s)  # Φ_ij = exp(−‖p_i − p_j‖/σ), eq. 3
    phi[np.diag_indices(n)] += lam  # Φ + Λ (smoothing; Λ = 0 interpolates)

    q1, r = scipy.linalg.qr(p_mat, mode="economic")  # (n, 4), (4, 4)
    # B = Π Φ Π + α Q₁Q₁ᵀ = Φ − Q₁Vᵀ − VQ₁ᵀ with W = ΦQ₁, G = Q₁ᵀW, V = W − Q₁(G + αI)/2
    # (expand Π = I − Q₁Q₁ᵀ); trace(Π Φ Π) = trace(Φ) − trace(G) = n − trace(G).
    w = _thin(phi, q1)
    g = _thin(q1.T, w)
    alpha = (n - float(np.trace(g))) / (n - 4) if n > 4 else 1.0
    v = w - 0.5 * _thin(q1, g + alpha * np.eye(4))
    b = phi - np.einsum("ik,jk->ij", np.hstack([q1, v]), np.hstack([v, q1]))
    # B is symmetric positive definite, so Cholesky would be the natural factorization, but
    # OpenBLAS's threaded potrf measured 10-1000x slower than its getrf (~1 ms at n = 300) on
    # this project's busy 2-core machines. LU with partial pivoting is backward stable for SPD
    # matrices as well and costs twice the flops, so LAPACK gesv it is.
    rhs = u2 - _thin(q1, _thin(q1.T, u2))  # Π u
    _, _, coeffs, info = scipy.linalg.lapack.dgesv(b, rhs)
    if info != 0 or not np.isfinite(coeffs).all():
        raise InputError(
            f"sigma: the interpolation system is numerically singular for sigma={s}; "
            "use a smaller sigma"
        )
    coeffs -= _thin(q1, _thin(q1.T, coeffs))  # Pᵀ c = 0 to rounding
    if n == 4:
        coeffs[:] = 0.0  # null(Pᵀ) = {0}: the affine part alone interpolates 4 points
    residual = u2 - _thin(phi, coeffs)
    # np.linalg.solve on the 4 × 4 R: scipy's solve_triangular and LAPACK trtrs (which calls
    # threaded BLAS) measured 1-9 ms for it here, np.linalg.solve 0.1 ms.
    a_scaled = np.linalg.solve(r, _thin(q1.T, residual))

    # Back to the caller's coordinates: [q, 1]·Ã = [p, 1]·A with A[:3] = Ã[:3] / scale and
    # A[3] = Ã[3] − mean·A[:3].
    linear = a_scaled[:3] / scale
    affine = np.vstack([linear, a_scaled[3] - mean @ linear])
    if u.ndim == 1:
        return RBF(c, coeffs[:, 0], affine[:, 0], s)
    return RBF(c, coeffs, affine, s)
