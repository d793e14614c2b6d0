"""From feature-point displacements to a deformed mesh (paper §1.2–§1.3: eqs. 1 and 3).

The customization fits feature lines in the photos and turns each fitted point into a
displacement of its vertex (eq. 2). A point constrains only the components its views observe
(SPEC §1.6: the front photo sees x and y, a profile sees z and y), so the interpolant is fitted
**per component**, each with its own set of centres: one exponential RBF plus affine function
(eq. 3) for u_x, one for u_y, one for u_z, evaluated on every vertex by the Rust kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.linalg import cho_factor, cho_solve

from ._validate import as_float_array, as_indices, as_positive
from .errors import InputError, ShapeError
from .rbf import pairwise_distances, rbf_eval, rbf_fit, smoothing_diagonal

__all__ = ["DEFAULT_SIGMA_RATIO", "Constraints", "default_sigma", "deform", "global_transform"]

#: σ of eq. 3 as a fraction of the mesh's height (top to bottom of its bounding box, neck
#: included). exp(−r/σ) decays by e over σ: a fraction of the head's size lets a fitted nose move
#: the nose and its surroundings without dragging the whole face (the affine part carries the
#: global change). Measured on synthetic subjects 0–4 with their true feature-line displacements
#: as constraints (per component, SPEC §1.6): the vertex RMS error after eq. 3 is 24.8 %, 22.1 %,
#: 22.9 %, 23.5 % and 23.9 % of eq. 1's alone for ratios 0.05, 0.1, 0.2, 0.3 and 0.5.
DEFAULT_SIGMA_RATIO = 0.1


def global_transform(
    vertices: Any, source_size: Any, target_size: Any, origin: Any = None
) -> NDArray[np.float32]:
    """Eq. 1: ``V'_i = (V_i − O_i)·l_i / L_i`` for i = x, y, z.

    Parameters
    ----------
    vertices : (N, 3) float
    source_size : (3,) float
        The generic mesh's measures (L_x, L_y, L_z), e.g. cheek width, head height, depth.
    target_size : (3,) float
        The person's measures (l_x, l_y, l_z) in the same sense and units.
    origin : (3,) float, optional
        O; defaults to the centre of the vertices' bounding box.

    Returns
    -------
    (N, 3) float32
    """
    v = as_float_array(vertices, "vertices", ("N", 3), np.float64)
    big_l = as_float_array(source_size, "source_size", (3,), np.float64)
    small_l = as_float_array(target_size, "target_size", (3,), np.float64)
    if (big_l <= 0).any() or (small_l <= 0).any():
        raise InputError("source_size and target_size: every measure must be > 0")
    if origin is None:
        o = (v.min(0) + v.max(0)) / 2
    else:
        o = as_float_array(origin, "origin", (3,), np.float64)
    out: NDArray[np.float32] = ((v - o) * (small_l / big_l)).astype(np.float32)
    return out


def default_sigma(vertices: Any) -> float:
    """σ of eq. 3 for a mesh: :data:`DEFAULT_SIGMA_RATIO` × its height."""
    v = as_float_array(vertices, "vertices", ("N", 3), np.float64)
    return DEFAULT_SIGMA_RATIO * float(np.ptp(v[:, 1]) or 1.0)


@dataclass(frozen=True)
class Constraints:
    """Displacements of some vertices, component by component.

    Attributes
    ----------
    indices : (n,) int
        Vertex ids (a vertex may appear several times; its values are averaged).
    values : (n, 3) float64
        Displacements u (eq. 2); NaN where the component is not observed.
    noise : (n,) float64, optional
        Each constraint's smoothing λ ≥ 0 (its measurement-noise variance in units of the
        kernel's, :func:`facers.rbf_fit`); ``None`` gives every constraint :func:`deform`'s
        ``smoothing``.
    """

    indices: NDArray[np.int64]
    values: NDArray[np.float64]
    noise: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        idx = np.asarray(self.indices)
        val = np.asarray(self.values, dtype=np.float64)
        if idx.ndim != 1 or val.shape != (len(idx), 3):
            raise ShapeError(
                f"constraints: expected indices (n,) and values (n, 3), got {idx.shape} and "
                f"{val.shape}"
            )
        if np.isinf(val).any():
            raise InputError("constraints: values must be finite or NaN (unobserved)")
        if self.noise is not None:
            smoothing_diagonal(self.noise, len(idx), "constraints.noise")

    @property
    def observed(self) -> NDArray[np.bool_]:
        """(n, 3) bool: which components each constraint observes."""
        return ~np.isnan(np.asarray(self.values))


def _merge(
    keys: NDArray[Any], val: NDArray[np.float64], lam: NDArray[np.float64]
) -> tuple[Any, Any, Any, Any]:
    """Average the values of repeated keys; their λ is the mean's (the mean λ over the count).
    Returns the unique keys, the index of each one's first row, and the (m,) values and λ."""
    uniq, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    counts = np.bincount(inverse, minlength=len(uniq)).astype(np.float64)
    sums = np.bincount(inverse, weights=val, minlength=len(uniq))
    lams = np.bincount(inverse, weights=lam, minlength=len(uniq))
    return uniq, first, sums / counts, lams / counts**2


def deform(
    vertices: Any,
    constraints: Constraints,
    *,
    sigma: float | None = None,
    affine: str = "exact",
    smoothing: float = 0.0,
) -> Any:
    """Move every vertex by the interpolated displacement: ``V ← V + f(V)`` (eq. 3).

    Each component of ``f`` is its own interpolant, fitted to the constraints that observe
    that component (at least 4 non-coplanar vertices; any number without the affine part); a
    component nobody observes stays 0.

    Parameters
    ----------
    vertices : (N, 3) float
    constraints : Constraints
    sigma : float, optional
        Kernel width of exp(−r/σ) in model units; :func:`default_sigma` when omitted.
    affine : {"exact", "least_squares", "none"}, default "exact"
        How eq. 3's affine part M p + t is found. ``"exact"``: as the paper, solved with the
        kernel part under the side conditions Σ c_i = 0, Σ c_i p_iᵀ = 0 (needs 4 non-coplanar
        centres); with constraints clustered on a few contours it extrapolates their
        differences linearly over the whole head. ``"least_squares"``: the affine part first,
        the least-squares fit to all of the component's constraints (when they span 3-D; else
        none), then the kernel sum alone interpolates what it leaves. ``"none"``: the kernel sum
        alone, Φ c = u, so the displacement fades to 0 a few σ away from the constraints.
        exp(−r/σ) is positive definite, so Φ c = u is solvable for any distinct centres.
    smoothing : float, default 0
        λ ≥ 0 of the constraints that carry no ``noise`` of their own: (Φ + Λ) c = u, so the
        interpolant follows noisy constraints in the mean instead of through each one
        (:func:`facers.rbf_fit`); 0 interpolates exactly, as eq. 3.

    Returns
    -------
    (N, 3) float32
    """
    v = as_float_array(vertices, "vertices", ("N", 3), np.float64)
    s = default_sigma(v) if sigma is None else as_positive(sigma, "sigma")
    if affine not in ("exact", "least_squares", "none"):
        raise InputError(f"affine: expected 'exact', 'least_squares' or 'none', got {affine!r}")
    idx = as_indices(constraints.indices, "constraints.indices", ("n",), len(v)).astype(np.int64)
    values = np.asarray(constraints.values, dtype=np.float64)
    if constraints.noise is None:
        noise = smoothing_diagonal(smoothing, len(idx))
    else:
        noise = smoothing_diagonal(constraints.noise, len(idx), "constraints.noise")
    out = v.copy()
    for k in range(3):
        rows = ~np.isnan(values[:, k])
        if not rows.any():
            continue
        ids, _, u, lam = _merge(idx[rows], values[rows, k], noise[rows])
        if affine == "exact":
            fit = rbf_fit(v[ids], u, s, smoothing=lam)
            out[:, k] += rbf_eval(v, fit.centers, fit.coeffs, fit.affine, s)
        else:
            lin = np.zeros(4)
            basis = np.hstack([v[ids], np.ones((len(ids), 1))])
            if affine == "least_squares" and np.linalg.matrix_rank(basis, tol=1e-6) == 4:
                lin = np.linalg.lstsq(basis, u, rcond=None)[0]
                u = u - basis @ lin
                out[:, k] += np.hstack([v, np.ones((len(v), 1))]) @ lin
            # Distinct vertices at one position (a seam) are one centre: average their values.
            _, first, u, lam = _merge(np.round(v[ids] / (1e-9 + 1e-6 * s), 0), u, lam)
            c = v[ids[first]]
            gram = pairwise_distances(c)  # exp(−r/σ) in place: the same values, no copies
            np.negative(gram, out=gram)
            gram /= s
            np.exp(gram, out=gram)
            gram[np.diag_indices(len(c))] += lam
            coeffs = cho_solve(cho_factor(gram), u)
            out[:, k] += rbf_eval(v, c, coeffs, np.zeros(4), s)
    return out.astype(np.float32)
