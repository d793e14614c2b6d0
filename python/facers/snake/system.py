"""A snake's internal energy and its linear systems (:mod:`facers.snake`'s docstring, "Linear
systems"): the stiffness matrix :func:`snake_matrix` and ``(A + γI) x = b`` factored once per
fit, banded for open lines, banded plus a Woodbury correction for closed ones."""

from __future__ import annotations

import numpy as np
import scipy.linalg
from numpy.typing import NDArray

from ..errors import InputError


def snake_matrix(
    n: int, alpha: float, beta: float, *, closed: bool
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """The three diagonals ``(d0, d1, d2)`` of the symmetric stiffness matrix ``A`` (n × n).

    ``A = α D1ᵀD1 + β D2ᵀD2`` with D1, D2 the first and second difference operators of the
    polyline, so interior rows are ``[β, −α−4β, 2α+6β, −α−4β, β]`` (SPEC §1.5). For an open
    line the differences stop at the ends (free, natural boundary rows); for a closed line they
    wrap, and the corner entries ``A[0, n−1] = A[n−1, 0] = d1[n−1]``, ``A[0, n−2] = d2[n−2]``,
    ``A[1, n−1] = d2[n−1]`` are the wrapped elements of ``d1``/``d2`` (all diagonals have
    length n). For an open line ``d1[k]`` is ``A[k, k+1]`` and ``d2[k]`` is ``A[k, k+2]``
    (trailing entries zero).
    """
    d0 = np.zeros(n)
    d1 = np.zeros(n)
    d2 = np.zeros(n)
    if closed:
        d0[:] = 2.0 * alpha + 6.0 * beta
        d1[:] = -alpha - 4.0 * beta
        d2[:] = beta
        return d0, d1, d2
    # α D1ᵀD1: each difference row couples (k, k+1) with coefficients (−1, 1).
    d0[:-1] += alpha
    d0[1:] += alpha
    d1[:-1] -= alpha
    # β D2ᵀD2: each row couples (k, k+1, k+2) with (1, −2, 1).
    if n >= 3:
        for off, c in enumerate((1.0, -2.0, 1.0)):
            d0[off : n - 2 + off] += beta * c * c
        d1[: n - 2] += beta * -2.0
        d1[1 : n - 1] += beta * -2.0
        d2[: n - 2] += beta
    return d0, d1, d2


_pbtrs = scipy.linalg.get_lapack_funcs("pbtrs", dtype=np.float64)


class _System:
    """``(A + γI) x = b`` for one snake, factored once; :meth:`solve` is O(n) per call."""

    def __init__(
        self,
        n: int,
        alpha: float,
        beta: float,
        gamma: float,
        closed: bool,
        fixed: tuple[bool, bool],
    ) -> None:
        d0, d1, d2 = snake_matrix(n, alpha, beta, closed=closed)
        d0 = d0 + gamma
        self.n = n
        self.closed = closed
        self.dense_inv: NDArray[np.float64] | None = None
        if closed and n < 8:
            dense = np.diag(d0)
            for k in range(n):
                for off, d in ((1, d1), (2, d2)):
                    j = (k + off) % n
                    dense[k, j] += d[k]
                    dense[j, k] += d[k]
            self.dense_inv = np.asarray(np.linalg.inv(dense), np.float64)
            return
        self.lo = 1 if (not closed and fixed[0]) else 0
        self.hi = n - 1 if (not closed and fixed[1]) else n
        m = self.hi - self.lo
        ab = np.zeros((3, m))
        ab[2] = d0[self.lo : self.hi]
        ab[1, 1:] = d1[self.lo : self.hi - 1]
        ab[0, 2:] = d2[self.lo : self.hi - 2]
        self.chol = scipy.linalg.cholesky_banded(ab, lower=False, check_finite=False)
        # Couplings of the unknowns to fixed end points (moved to the right-hand side).
        self.couple: list[tuple[int, int, float]] = []
        if self.lo == 1:
            self.couple += [(1, 0, d1[0]), (2, 0, d2[0])]
        if self.hi == n - 1:
            self.couple += [(n - 2, n - 1, d1[n - 2]), (n - 3, n - 1, d2[n - 3])]
        if closed:
            # Woodbury: corners U C Uᵀ with U = [e0, e1, e_{n−2}, e_{n−1}].
            idx = np.array([0, 1, n - 2, n - 1])
            c = np.zeros((4, 4))
            c[0, 3] = c[3, 0] = d1[n - 1]
            c[0, 2] = c[2, 0] = d2[n - 2]
            c[1, 3] = c[3, 1] = d2[n - 1]
            u = np.zeros((n, 4))
            u[idx, np.arange(4)] = 1.0
            z = self._banded(u)
            self.idx = idx
            self.z = z
            self.cap = np.linalg.solve(np.eye(4) + c @ z[idx], c)  # (I + C UᵀZ)⁻¹ C

    def _banded(self, b: NDArray[np.float64]) -> NDArray[np.float64]:
        # LAPACK's banded Cholesky solve directly: cho_solve_banded's checks cost more than
        # the O(n) solve itself for a few hundred points.
        out, info = _pbtrs(self.chol, b)
        if info != 0:  # pragma: no cover - the factor came from cholesky_banded
            raise InputError(f"snake: banded solve failed (LAPACK info {info})")
        return np.asarray(out, np.float64)

    def solve(self, b: NDArray[np.float64], x_prev: NDArray[np.float64]) -> NDArray[np.float64]:
        """Solve for all n points; fixed end points keep their values from ``x_prev``."""
        if self.dense_inv is not None:
            out: NDArray[np.float64] = self.dense_inv @ b
            return out
        if self.closed:
            y = self._banded(b)
            corrected: NDArray[np.float64] = y - self.z @ (self.cap @ y[self.idx])
            return corrected
        rhs = b.copy()
        for row, col, a in self.couple:
            if self.lo <= row < self.hi:
                rhs[row] -= a * x_prev[col]
        x: NDArray[np.float64] = x_prev.copy()
        x[self.lo : self.hi] = self._banded(rhs[self.lo : self.hi])
        return x
