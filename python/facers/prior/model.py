"""The statistical shape prior on the generic head: ``generic + Σ wᵢ·Bᵢ``, wᵢ ~ N(0, 1), and its
MAP fit to the customization's constraints (issue 18).

The basis ``B`` (K, N, 3) is ICT Face Model Light's identity modes moved onto the generic head's
vertices (:mod:`facers.prior.build`); mode i is one standard deviation of ICT's PCA mode i, so
the weights are ICT's own identity coefficients and a person drawn with w ~ N(0, I) is as
plausible on facers' mesh as on ICT's.

The mean mode (:meth:`ShapePrior.load`'s ``mean="ict"``, the fit's default ``prior_mean``).
ICT's PCA is about its own neutral, ICT's mean person, and the basis's mean is the generic
head, which differs from it most where no photo sees a head (3.5 % of the head height RMS,
8.5 % at most; the forehead's sides lie further in and back on ICT's mean, its chin fuller).
With ``mean="ict"`` mode 0 is that difference ("ICT's mean person minus the generic head",
moved onto the head by the modes' own map), N(0, 1) like the rest, so that w₀ = 1 is ICT's
mean person and the rows choose w₀ as they choose every weight (0.36–1.17 on FRLL-50, median
0.64). The basis alone stays valid (no triangle turned over) for w₀ in −0.75 … 0.9, not at
±3 (``tests/test_prior.py``); the fitted skulls of FRLL-50 turn 120 triangles over in 21
heads (at most 28) against 264 in 14 (at most 82) without it.

The MAP fit (:meth:`ShapePrior.fit`)
------------------------------------
Eq. 1 maps the (possibly pitched) generic head ``h`` to ``h₁ = o + diag(k₀)(h − o)``, and the
customization measures displacements ``u`` of some vertices' components from ``h₁``
(:class:`facers.deform.Constraints`; NaN where unobserved): targets ``y = h₁[i] + u``. The fit
explains them by a person of the prior, scaled and posed::

    f(θ)ᵢ = o + t + R · diag(k) · (hᵢ − o + Σₘ wₘ·Q·Bₘ,ᵢ)

with ``Q`` the rotation that takes the generic head onto ``h`` (its pitch; the offsets turn with
it). Unknowns θ: the translation t (3), a rotation R (3 angles), eq. 1's per-axis scales k (3)
and the weights w (K). The MAP estimate minimizes::

    rᵀ Σ⁻¹ r + |w|² + |log(k/k₀)|²/σ_k² + |angles|²/σ_R² + |t − t₀|²/σ_t²,   r = f(θ) − y

— the prior's N(0, 1) on the weights, and Gaussian priors on the pose and scales about eq. 1's:
its measures come from keypoints a few pixels off on extents of several hundred
(:data:`SCALE_SIGMA` 2 %), its pose from the profiles' keypoints (:data:`ROTATION_SIGMA` 1°),
its place from the alignment's (§1.3.2; :data:`TRANSLATION_SIGMA` 0.01, 4–5 px at 1024²).
Looser ones let the face's rows tilt or stretch the whole head, unobserved cranium and all
(synthetic subjects: the top and back of the head moved by 0.02). The model is linear in w and
t and mildly nonlinear in R and k: :data:`ITERATIONS` Gauss–Newton steps, each a (K + 9)-square
solve with Σ⁻¹ (factored once per round).

Noise model. The rows' residuals are what the prior cannot represent plus what the rows
measure wrongly, and both are spatially correlated (a silhouette's rows along a bend share its
error; a face differs from the prior's people in regions, not vertex by vertex). ``Σ`` is
eq. 3's own model of them (:func:`facers.rbf_fit`: the kernel's variance plus each constraint's
λ), one block per component (eq. 3 fits the components apart)::

    Σ_c = noise² · (exp(−|pᵢ − pⱼ| / σ) + diag(max(λᵢ, λ_min))) + model_noise² · I

with σ eq. 3's kernel width and ``noise`` a λ = 1 row's standard deviation in model units (the
customization passes :data:`NOISE_PX` pixels over its pixels per unit). So a cluster of a
hundred silhouette rows weighs about as a few measurements of that stretch of outline, not as a
hundred independent ones, and what the prior leaves is what eq. 3 interpolates next, under the
same model: their sum is the posterior mean of "prior person + eq. 3's Gaussian process".
``correlated=False`` keeps only the diagonal. Rows farther than :data:`HUBER` marginal standard
deviations from the fit are down-weighted as Huber's loss would (their variance grows by the
factor |r|/(HUBER·σ), re-evaluated each step): a keypoint detected astray counts as a far-off
observation, not as truth.

How many modes (``select_modes=True``, the customization's choice)
-------------------------------------------------------------------
A head the prior's people do not resemble is still fitted by them: a hundred modes can follow
the rows a fit observes, and then carry their learned correlations into what no row observes
(the top of the forehead, the crown, the back of the head, the neck), where such a head is not
like them. So the fit first asks the rows which model they support: eq. 1's head as it is
(nothing fitted), or the prior's first K modes with the pose and scales, K in
:data:`MODE_COUNTS` or all. Each is a linear-Gaussian model at the start (w = 0, eq. 1's pose;
the Jacobian J there, C the unknowns' prior variances), under which the rows' residuals ``r``
are ``N(0, J·C·Jᵀ + Σ)``; the one of the highest marginal likelihood (the evidence: the fit of
the rows against the Occam factor ``|J·C·Jᵀ + Σ|``) is fitted (:attr:`PriorFit.modes`; 0:
none, the head stays eq. 1's). Measured 2026-12-24: all 50 FRLL-50 subjects choose every mode
(001 by 507 nats over none, 021 by 1200; the fits are as before); 17 of 20 synthetic subjects
(:func:`facers.synthetic_subject`, the generic head with local bumps, not drawn from the
prior) choose none with their true keypoints, most of them with detected ones
(``benches/bench_customize.py``).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field, replace
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import as_float_array, as_indices
from ..deform import Constraints, default_sigma
from ..errors import FacersIOError, InputError, ShapeError
from ..head import Head, load_generic
from ..rbf import pairwise_distances
from . import asset as asset_mod

__all__ = [
    "HUBER",
    "ITERATIONS",
    "MODE_COUNTS",
    "NOISE_PX",
    "PriorFit",
    "ShapePrior",
]

#: A λ = 1 row's standard deviation in pixels of the normalized photos (a detected keypoint, a
#: silhouette match, an ear): the kernel's amplitude in :func:`ShapePrior.fit`'s noise model.
#: Measured against the truth on synthetic subjects 0–9 at 1024² (automatic keypoints): the
#: rows are 2–3 px RMS off for silhouettes (biased outwards by up to 3 px over the crown, where
#: the rim slides), 4–8 px for detected keypoints, 1–6 px for the ears; and the prior's
#: people leave about 1.5 px of a synthetic subject unexplained. The fit's error varied within
#: ±1 % of eq. 1's over 4.5–9 px (benches/bench_prior.py).
NOISE_PX = 6.0

#: The smallest λ a row's variance is taken from (user keypoints at λ = 0.1 are about 3× more
#: precise than detected ones; λ = 0, eq. 3's exact interpolation, is not noise-free).
LAMBDA_MIN = 0.05

#: Huber's loss switches from quadratic to linear at this many standard deviations.
HUBER = 2.5

#: Gauss–Newton steps at most, per round (a least-squares round, then one with Huber's weights).
ITERATIONS = 6

#: The steps stop when no unknown moves by more than this (weights in standard deviations,
#: the rest in model units and radians).
STEP_TOL = 1e-4

#: Prior standard deviations of the pose and scales about eq. 1's (module docstring):
#: log-scale, rotation (radians), translation (model units).
SCALE_SIGMA = 0.02
ROTATION_SIGMA = math.radians(1.0)
TRANSLATION_SIGMA = 0.01

#: The nested models :meth:`ShapePrior.fit` chooses from with ``select_modes=True``: the first
#: this many modes (with the pose and scales), besides every mode and none at all (eq. 1's head
#: as it is: no mode, pose or scale fitted). Module docstring, "How many modes".
MODE_COUNTS = (5, 10, 20, 40)


@dataclass(frozen=True)
class PriorFit:
    """The MAP fit of the prior to a set of constraints (:meth:`ShapePrior.fit`).

    Attributes
    ----------
    vertices : (N, 3) float32
        The fitted head ``f(θ)`` (module docstring).
    weights : (K,) float64
        The identity weights w (ICT's coefficients; N(0, 1) a priori).
    scales : (3,) float64
        Eq. 1's per-axis factors k, about ``origin``, relative to the head passed in.
    rotation : (3, 3) float64
        R, applied after the scales about ``origin + translation``.
    translation : (3,) float64
    origin : (3,) float64
        o, eq. 1's origin.
    rows : int
        Observed components used.
    residual_rms : float
        RMS of the rows' residuals (model units) at the solution.
    outliers : int
        Rows Huber's loss down-weighted (beyond :data:`HUBER` σ).
    iterations : int
    modes : int
        The modes fitted (``select_modes``: the model the rows chose; 0: none, ``vertices``
        are eq. 1's head as it was passed in).
    mean_mode : bool
        Whether ``weights[0]`` is the mean mode's (:attr:`ShapePrior.mean_mode`; 1: ICT's mean
        person), the rest ICT's coefficients.
    """

    vertices: NDArray[np.float32]
    weights: NDArray[np.float64]
    scales: NDArray[np.float64]
    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    origin: NDArray[np.float64]
    rows: int
    residual_rms: float
    outliers: int
    iterations: int
    modes: int = -1
    mean_mode: bool = False

    def __post_init__(self) -> None:
        if self.modes < 0:
            object.__setattr__(self, "modes", len(self.weights))

    def to_json(self) -> dict[str, Any]:
        """A JSON-serializable summary (weights, scales, pose, residuals)."""
        return {
            "weights": [round(float(w), 6) for w in self.weights],
            "scales": [float(s) for s in self.scales],
            "rotation": [[float(x) for x in r] for r in self.rotation],
            "translation": [float(x) for x in self.translation],
            "rows": self.rows, "residual_rms": self.residual_rms, "outliers": self.outliers,
            "iterations": self.iterations, "modes": self.modes,
            "mean": "ict" if self.mean_mode else "generic",
        }  # fmt: skip


def _skew(g: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, 3, 3) cross-product matrices [g]× of (n, 3) vectors."""
    z = np.zeros(len(g))
    return np.stack(
        [np.stack([z, -g[:, 2], g[:, 1]], -1), np.stack([g[:, 2], z, -g[:, 0]], -1),
         np.stack([-g[:, 1], g[:, 0], z], -1)], axis=1,
    )  # fmt: skip


def _rotvec_to_matrix(r: NDArray[np.float64]) -> NDArray[np.float64]:
    """Rodrigues' formula: the rotation by |r| radians about r."""
    angle = float(np.linalg.norm(r))
    if angle < 1e-12:
        return np.eye(3)
    k = r / angle
    kx = _skew(k[None])[0]
    out: NDArray[np.float64] = np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx
    return out


def _matrix_to_rotvec(m: NDArray[np.float64]) -> NDArray[np.float64]:
    angle = math.acos(max(-1.0, min(1.0, (float(np.trace(m)) - 1) / 2)))
    if angle < 1e-12:
        return np.zeros(3)
    axis = np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])
    return axis / (2 * math.sin(angle)) * angle  # type: ignore[no-any-return]


def _kabsch(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """The rotation R that best takes the points a onto b (both (n, 3), about their means)."""
    u, _, vt = np.linalg.svd((b - b.mean(0)).T @ (a - a.mean(0)))
    d = np.sign(np.linalg.det(u @ vt))
    out: NDArray[np.float64] = u @ np.diag([1.0, 1.0, d]) @ vt
    return out


_DEFAULT: dict[tuple[int | None, str], ShapePrior] = {}
_LOCK = threading.Lock()


@dataclass(frozen=True, eq=False)
class ShapePrior:
    """A linear shape model on the generic head: ``mean + Σ wᵢ·basis[i]`` with wᵢ ~ N(0, 1).

    Use :meth:`load` for the packaged ICT prior.

    Attributes
    ----------
    mean : (N, 3) float32
        The head the basis is defined on (the generic head's vertices).
    triangles : (T, 3) int64
        Its triangles (a head the prior fits has the same).
    modes : (N, 3, K) float32
        The modes in model units, a vertex's side by side (read-only; :attr:`basis` is the
        same array as (K, N, 3)).
    attribution : str
        Whose data the basis derives from, and its licence.
    source : str
        The file it was read from.
    info : dict
        The file's header.
    mean_mode : bool
        Whether mode 0 is the mean mode (ICT's mean person minus the generic head;
        :meth:`load`'s ``mean="ict"``), the rest ICT's modes.

    Examples
    --------
    >>> from facers.prior import ShapePrior
    >>> prior = ShapePrior.load()
    >>> person = prior.shape(np.random.default_rng(0).standard_normal(prior.n_modes))
    """

    mean: NDArray[np.float32]
    triangles: NDArray[np.int64]
    modes: NDArray[np.float32]
    attribution: str = ""
    source: str = ""
    info: dict[str, Any] = field(default_factory=dict)
    mean_mode: bool = False

    def __post_init__(self) -> None:
        for name, dtype in (("mean", np.float32), ("triangles", np.int64),
                            ("modes", np.float32)):  # fmt: skip
            a = np.array(getattr(self, name), dtype=dtype, copy=True)
            a.flags.writeable = False
            object.__setattr__(self, name, a)
        if self.modes.ndim != 3 or self.modes.shape[:2] != self.mean.shape:
            raise ShapeError(
                f"modes: expected shape ({len(self.mean)}, 3, K), got {self.modes.shape}"
            )

    @property
    def basis(self) -> NDArray[np.float32]:
        """(K, N, 3) float32: mode i is ``basis[i]`` (a read-only view of :attr:`modes`)."""
        out: NDArray[np.float32] = self.modes.transpose(2, 0, 1)
        return out

    @property
    def n_modes(self) -> int:
        """K, the number of modes."""
        return int(self.modes.shape[2])

    @property
    def n_vertices(self) -> int:
        """N, the number of vertices."""
        return int(self.modes.shape[0])

    @classmethod
    def load(
        cls, path: str | Path | None = None, *, head: Head | None = None,
        n_modes: int | None = None, mean: str = "generic",
    ) -> ShapePrior:  # fmt: skip
        """Read a prior file (default: the packaged ICT prior, read once per process).

        Parameters
        ----------
        path : path, optional
            A file written by ``python -m facers.prior build`` (default
            ``facers/data/ict_prior.npz``).
        head : Head, optional
            The head the file was made for (default :func:`facers.load_generic`): its vertex
            count and triangles must be the file's.
        n_modes : int, optional
            Keep the first this many of ICT's modes (1 … the file's).
        mean : {"generic", "ict"}, default "generic"
            ``"generic"``: the modes about the generic head (ICT's 100, :attr:`mean_mode`
            False). ``"ict"``: the *mean mode* first, ICT's mean person minus the generic head
            (moved onto it as the modes are), then ICT's modes: K + 1 modes, all N(0, 1), so
            that ``w₀ = 1`` is ICT's mean person and ``weights[1:]`` are ICT's coefficients
            (the fit's default, :class:`facers.fit.options.DeformOptions`' ``prior_mean``).

        Raises
        ------
        FacersIOError
            A missing, truncated or corrupt file, another format or version, a member of the
            wrong shape or dtype, a file made for another head, or ``mean="ict"`` from a
            version-1 file (it has no mean mode; the message names the file).
        """
        if mean not in ("generic", "ict"):
            raise InputError(f"mean: expected 'generic' or 'ict', got {mean!r}")
        if path is None and head is None:
            with _LOCK:
                key = (n_modes, mean)
                if key not in _DEFAULT:
                    ref = resources.files("facers") / "data" / asset_mod.ASSET_FILE
                    with resources.as_file(ref) as p:
                        _DEFAULT[key] = cls._read(Path(p), load_generic(), n_modes, mean)
                return _DEFAULT[key]
        if path is None:
            ref = resources.files("facers") / "data" / asset_mod.ASSET_FILE
            with resources.as_file(ref) as p:
                return cls._read(Path(p), head or load_generic(), n_modes, mean)
        return cls._read(Path(path), head or load_generic(), n_modes, mean)

    @classmethod
    def _read(cls, path: Path, head: Head, n_modes: int | None, mean: str) -> ShapePrior:
        header, members = asset_mod.read(path)
        if int(header["n_vertices"]) != head.n_vertices:
            raise FacersIOError(
                f"{path}: made for a head of {header['n_vertices']} vertices, this one has "
                f"{head.n_vertices}"
            )
        tri_digest, _ = asset_mod.head_digests(head.vertices, head.triangles)
        if header.get("triangles_digest") != tri_digest:
            raise FacersIOError(f"{path}: made for a head with other triangles than this one's")
        k = int(header["n_modes"])
        if n_modes is not None and not (isinstance(n_modes, int) and 1 <= n_modes <= k):
            raise InputError(f"n_modes: expected an int in 1 … {k}, got {n_modes!r}")
        try:
            basis = asset_mod.decode(header, members, head.vertices, n_modes, mean == "ict")
        except FacersIOError as exc:
            raise FacersIOError(f"{path}: {exc}") from None
        if not np.isfinite(basis).all():
            raise FacersIOError(f"{path}: the decoded basis holds non-finite values")
        return cls(head.vertices, head.triangles, basis, str(header.get("attribution", "")),
                   str(path), header, mean_mode=mean == "ict")  # fmt: skip

    def license_text(self) -> str:
        """The licence of the data the packaged basis derives from (ICT-FaceKit's MIT text)."""
        ref = resources.files("facers") / "data" / asset_mod.LICENSE_FILE
        return ref.read_text(encoding="utf-8")

    def _weights(self, weights: Any) -> NDArray[np.float64]:
        w = as_float_array(weights, "weights", ("K",), np.float64)
        if len(w) > self.n_modes:
            raise ShapeError(f"weights: expected at most {self.n_modes} values, got {len(w)}")
        return w

    def offsets(self, weights: Any) -> NDArray[np.float32]:
        """``Σ wᵢ·basis[i]`` (N, 3) float32 for weights (k,) float, k ≤ K (the first k modes)."""
        w = self._weights(weights)
        out: NDArray[np.float32] = self.modes[:, :, : len(w)] @ w.astype(np.float32)
        return out

    def shape(self, weights: Any, base: Any = None) -> NDArray[np.float32]:
        """The person ``base + Σ wᵢ·basis[i]`` (N, 3) float32; ``base`` (N, 3) defaults to
        :attr:`mean` (the generic head)."""
        b = self.mean if base is None else as_float_array(base, "base", (self.n_vertices, 3))
        return np.asarray(b.astype(np.float64) + self.offsets(weights), np.float32)

    def fit(
        self,
        head: Head | Any,
        constraints: Constraints,
        *,
        reference: Any = None,
        origin: Any = None,
        noise: float = 0.01,
        sigma: float | None = None,
        correlated: bool = True,
        model_noise: float = 0.0,
        n_modes: int | None = None,
        iterations: int = ITERATIONS,
        robust: bool = True,
        rotate: bool = True,
        select_modes: bool = False,
    ) -> PriorFit:
        """The MAP estimate of pose, eq. 1's scales and the identity weights (module docstring).

        Parameters
        ----------
        head : Head or (N, 3) float
            The head before eq. 1: the generic head, possibly pitched (rig and all).
        constraints : facers.deform.Constraints
            Displacements from ``reference`` of some vertices' components (NaN: unobserved),
            each row with its λ (``noise``; None: λ = 1).
        reference : (N, 3) float, optional
            The vertices the displacements are measured from: eq. 1's mesh (default: the head's
            own vertices). Its per-axis scales about ``origin`` relative to ``head`` (and any
            shift) start the fit and centre the scales' and translation's priors.
        origin : (3,) float, optional
            Eq. 1's origin O (default: the centre of the head's bounding box, as
            :func:`facers.customize`'s eq. 1 uses).
        noise : float, default 0.01
            The standard deviation (model units) of what a λ = 1 row measures beyond the prior:
            the kernel's amplitude (> 0).
        sigma : float, optional
            The kernel width of eq. 3 (model units; default
            :func:`facers.deform.default_sigma` of ``reference``).
        correlated : bool, default True
            Residuals correlated as eq. 3's kernel (module docstring); else independent rows
            of variance ``noise²·λ``.
        model_noise : float, default 0
            An extra independent standard deviation per row (model units, ≥ 0).
        n_modes : int, optional
            Fit the first this many modes (default all).
        iterations : int, default :data:`ITERATIONS`
            Gauss–Newton steps.
        robust : bool, default True
            Huber's loss (:data:`HUBER`) instead of least squares: rows farther than
            ``HUBER`` standard deviations count less (their variance is inflated).
        rotate : bool, default True
            Fit the rotation (else R = I).
        select_modes : bool, default False
            Fit the model the rows support best (module docstring, "How many modes"): none,
            or the first K modes, K in :data:`MODE_COUNTS` (below ``n_modes``) or ``n_modes``.

        Returns
        -------
        PriorFit

        Raises
        ------
        InputError
            Constraints outside the head, a head of another size, bad noise values.
        """
        h = _vertices_of(head, self.n_vertices, "head")
        ref = h if reference is None else as_float_array(
            reference, "reference", (self.n_vertices, 3), np.float64)  # fmt: skip
        o = (0.5 * (h.min(0) + h.max(0)) if origin is None
             else as_float_array(origin, "origin", (3,), np.float64))  # fmt: skip
        noise_f = _positive(noise, "noise")
        model_f = _positive(model_noise, "model_noise", zero=True)
        kern = default_sigma(ref) if sigma is None else _positive(sigma, "sigma")
        k = self.n_modes if n_modes is None else n_modes
        if not (isinstance(k, (int, np.integer)) and 0 <= k <= self.n_modes):
            raise InputError(f"n_modes: expected an int in 0 … {self.n_modes}, got {n_modes!r}")
        k = int(k)
        idx = as_indices(constraints.indices, "constraints.indices", ("n",), self.n_vertices,
                         allow_empty=True).astype(np.int64)  # fmt: skip
        values = np.asarray(constraints.values, np.float64)
        lam = (np.ones(len(idx)) if constraints.noise is None
               else np.asarray(constraints.noise, np.float64))  # fmt: skip
        # Start: eq. 1's scales and shift, read off the reference.
        a = h - o
        k0 = ((ref - o) * a).sum(axis=0) / np.maximum((a * a).sum(axis=0), 1e-18)
        k0 = np.where(k0 > 1e-9, k0, 1.0)
        t0 = (ref - (o + a * k0)).mean(axis=0)
        q = _kabsch(self.mean.astype(np.float64), h)
        rows_v, rows_c = np.nonzero(~np.isnan(values))
        m = len(rows_v)
        vid = idx[rows_v]
        target = ref[vid, rows_c] + values[rows_v, rows_c]
        lam_r = np.maximum(lam[rows_v], LAMBDA_MIN)
        blocks, base_cov, marginal = _row_covariances(
            ref[vid], rows_c, noise_f**2 * lam_r + model_f**2, noise_f**2 if correlated else 0.0,
            kern,
        )  # fmt: skip
        # The basis at the constrained vertices, turned into the head's frame: (m_v, 3, K).
        uniq, inv = np.unique(vid, return_inverse=True)
        bq = np.einsum("de,nek->ndk", q, self.modes[uniq, :, :k].astype(np.float64))
        prior_prec = np.concatenate([
            np.full(3, 1.0 / TRANSLATION_SIGMA**2),
            np.full(3, 1.0 / ROTATION_SIGMA**2),
            np.full(3, 1.0 / SCALE_SIGMA**2), np.ones(k),
        ])  # fmt: skip
        free = np.ones(9 + k, bool)
        free[3:6] = rotate
        rows = _Rows(a[uniq], bq, o, inv, rows_c, target, blocks, base_cov, marginal)
        used = k
        if select_modes and m:
            used = _select_modes(rows, t0, k0, prior_prec, free)
            if used == 0:  # the rows chose eq. 1's head as it is
                resid0 = ref[vid, rows_c] - target
                return PriorFit(
                    vertices=ref.astype(np.float32), weights=np.zeros(k), scales=k0,
                    rotation=np.eye(3), translation=t0, origin=o, rows=m,
                    residual_rms=float(np.sqrt(np.mean(resid0**2))),
                    outliers=int((np.abs(resid0) > HUBER * marginal).sum()), iterations=0,
                    modes=0, mean_mode=self.mean_mode,
                )  # fmt: skip
            rows = replace(rows, bq=bq[:, :, :used])
            prior_prec, free = prior_prec[: 9 + used], free[: 9 + used]
        t, rot, log_k, w_used, done = _map_solve(
            rows, t0, np.log(k0), prior_prec, free, iterations, robust)  # fmt: skip
        w = np.zeros(k)
        w[:used] = w_used
        kk = np.exp(log_k)
        full = a + (self.modes[:, :, :k] @ w.astype(np.float32)).astype(np.float64) @ q.T
        verts = o + t + (full * kk) @ rot.T
        resid = verts[vid, rows_c] - target
        rms = float(np.sqrt(np.mean(resid**2))) if m else 0.0
        return PriorFit(
            vertices=verts.astype(np.float32), weights=w, scales=kk, rotation=rot,
            translation=t, origin=o, rows=m, residual_rms=rms,
            outliers=int((np.abs(resid) > HUBER * marginal).sum()) if m else 0,
            iterations=done, modes=used, mean_mode=self.mean_mode,
        )  # fmt: skip


@dataclass(frozen=True)
class _Rows:
    """The rows :func:`_map_solve` fits: the constrained vertices' h − o ``a`` (m_v, 3) and
    turned modes ``bq`` (m_v, 3, K), eq. 1's origin, each row's vertex (into ``a``) and
    component, the targets, and the covariance blocks of :func:`_row_covariances`."""

    a: NDArray[np.float64]
    bq: NDArray[np.float64]
    origin: NDArray[np.float64]
    inv: NDArray[np.int64]
    comps: NDArray[np.int64]
    target: NDArray[np.float64]
    blocks: list[NDArray[np.int64]]
    covs: list[NDArray[np.float64]]
    marginal: NDArray[np.float64]


def _map_solve(
    rows: _Rows, t0: NDArray[np.float64], log_k0: NDArray[np.float64],
    prior_prec: NDArray[np.float64], free: NDArray[np.bool_], iterations: int, robust: bool,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64], NDArray[np.float64],
           int]:  # fmt: skip
    """Gauss–Newton on the MAP objective (module docstring) from eq. 1's pose and scales and
    w = 0, a least-squares round then (``robust``) one with Huber's weights; the priors'
    precisions ``prior_prec`` (9 + K,), ``free`` the unknowns that move. Returns t, R,
    log k, w and the steps taken."""
    from scipy.linalg import cho_factor, cho_solve

    k = rows.bq.shape[2]
    m = len(rows.comps)
    w = np.zeros(k)
    log_k = log_k0.copy()
    rot = np.eye(3)
    t = t0.copy()
    res = np.zeros(m)
    inflate = np.zeros(m)
    done = 0
    for robust_round in range(2 if robust else 1):
        if robust_round:
            # Huber by re-weighting, once the least-squares fit has converged: a row r
            # standard deviations off weighs HUBER/r, i.e. its variance grows by r/HUBER.
            z = np.abs(res) / rows.marginal
            inflate = np.where(z > HUBER, rows.marginal**2 * (z / HUBER - 1.0), 0.0)
            if not inflate.any():
                break
        # Σ⁻¹ once per round (the rows' covariance does not depend on θ): each step is then
        # two matrix products per component.
        precs = [
            cho_solve(cho_factor(cov + np.diag(inflate[sel])), np.eye(len(sel)))
            if len(sel) else cov
            for sel, cov in zip(rows.blocks, rows.covs, strict=True)
        ]  # fmt: skip
        for _ in range(iterations if m else 0):
            done += 1
            res, jac = _residuals_and_jacobian(
                rows.a, rows.bq, w, np.exp(log_k), rot, rows.origin + t, rows.inv, rows.comps,
                rows.target,
            )  # fmt: skip
            lhs = np.diag(prior_prec)
            rhs = -prior_prec * np.concatenate([t - t0, _matrix_to_rotvec(rot), log_k - log_k0, w])
            for sel, prec in zip(rows.blocks, precs, strict=True):
                if not len(sel):
                    continue
                pj = prec @ jac[sel]
                lhs += jac[sel].T @ pj
                rhs -= pj.T @ res[sel]
            step = np.zeros(9 + k)
            sub = np.ix_(free, free)
            step[free] = cho_solve(cho_factor(lhs[sub]), rhs[free])
            t = t + step[:3]
            rot = _rotvec_to_matrix(step[3:6]) @ rot
            log_k = log_k + step[6:9]
            w = w + step[9:]
            if np.abs(step).max() < STEP_TOL:
                break
        kk = np.exp(log_k)
        g = ((rows.a + rows.bq @ w) * kk) @ rot.T
        res = (rows.origin + t + g)[rows.inv, rows.comps] - rows.target
    return t, rot, log_k, w, done


def _select_modes(
    rows: _Rows, t0: NDArray[np.float64], k0: NDArray[np.float64],
    prior_prec: NDArray[np.float64], free: NDArray[np.bool_],
) -> int:  # fmt: skip
    """The number of modes whose model gives the rows the highest marginal likelihood (module
    docstring, "How many modes"): 0 (eq. 1's head, nothing fitted), :data:`MODE_COUNTS` below
    the modes at hand, or all of them. Linearized at the start (w = 0, eq. 1's pose)."""
    from scipy.linalg import cho_factor, cho_solve

    k = rows.bq.shape[2]
    res0, jac0 = _residuals_and_jacobian(
        rows.a, rows.bq, np.zeros(k), k0, np.eye(3), rows.origin + t0, rows.inv, rows.comps,
        rows.target,
    )  # fmt: skip
    # Σ is block-diagonal (one block per component): Σ⁻¹·J and Σ⁻¹·r per block, then each
    # model's evidence through the matrix determinant lemma and Woodbury's identity, with
    # P = C⁻¹ (the unknowns' prior precisions):
    #   |Σ + J·C·Jᵀ| = |Σ|·|M|/|P|,   rᵀ(Σ + J·C·Jᵀ)⁻¹r = rᵀΣ⁻¹r − bᵀM⁻¹b,
    #   M = P + JᵀΣ⁻¹J,   b = JᵀΣ⁻¹r   (|Σ| is the same for every model).
    jac0 = jac0[:, : len(free)]
    gram = np.zeros((jac0.shape[1], jac0.shape[1]))
    b = np.zeros(jac0.shape[1])
    fit0 = 0.0
    for sel, cov in zip(rows.blocks, rows.covs, strict=True):
        if not len(sel):
            continue
        chol = cho_factor(cov)
        sj = cho_solve(chol, np.column_stack([jac0[sel], res0[sel]]))
        gram += jac0[sel].T @ sj[:, :-1]
        b += jac0[sel].T @ sj[:, -1]
        fit0 += float(res0[sel] @ sj[:, -1])
    best, best_ll = 0, -0.5 * fit0  # count 0: nothing fitted, the covariance is Σ
    for count in (*(c for c in MODE_COUNTS if c < k), k):
        use = free.copy()
        use[9 + count :] = False
        prec = prior_prec[use]
        mm = gram[np.ix_(use, use)] + np.diag(prec)
        chol = cho_factor(mm)
        bu = b[use]
        ll = -0.5 * (fit0 - float(bu @ cho_solve(chol, bu)))
        ll -= float(np.log(np.diag(chol[0])).sum()) - 0.5 * float(np.log(prec).sum())
        if ll > best_ll:
            best, best_ll = count, ll
    return int(best)


def _row_covariances(
    points: NDArray[np.float64], comps: NDArray[np.int64], variance: NDArray[np.float64],
    amplitude: float, width: float,
) -> tuple[list[NDArray[np.int64]], list[NDArray[np.float64]], NDArray[np.float64]]:  # fmt: skip
    """The rows' covariance (module docstring), one block per component (rows of different
    components are independent, as eq. 3 fits each component on its own): each block's row
    ids, its matrix ``diag(variance) + amplitude · exp(−|pᵢ − pⱼ| / width)`` and every row's
    marginal standard deviation. ``points`` (m, 3) are the rows' vertices, ``comps`` (m,)
    their components."""
    blocks = [np.flatnonzero(comps == c) for c in range(3)]
    covs = []
    marginal = np.empty(len(comps))
    for sel in blocks:
        cov = np.diag(variance[sel])
        if amplitude > 0 and len(sel):
            p = points[sel]
            dist = pairwise_distances(p)
            cov += amplitude * np.exp(-dist / width)
        covs.append(cov)
        marginal[sel] = np.sqrt(np.diag(cov))
    return blocks, covs, marginal


def _residuals_and_jacobian(
    a: NDArray[np.float64], bq: NDArray[np.float64], w: NDArray[np.float64],
    kk: NDArray[np.float64], rot: NDArray[np.float64], shift: NDArray[np.float64],
    inv: NDArray[np.int64], comps: NDArray[np.int64], target: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """The rows' residuals ``f(θ) − y`` (m,) and their Jacobian (m, 9 + K) in the order
    translation, rotation (left-multiplied, about ``shift`` = o + t), log-scales, weights; ``a``
    (m_v, 3) are the constrained vertices' h − o, ``bq`` (m_v, 3, K) their turned modes,
    ``inv`` and ``comps`` each row's vertex (into ``a``) and component."""
    m = len(comps)
    p = a + bq @ w  # (m_v, 3): h − o + Q·B·w
    g = (p * kk) @ rot.T  # R·D·p
    res = (shift + g)[inv, comps] - target
    jac = np.zeros((m, 9 + bq.shape[2]))
    jac[np.arange(m), comps] = 1.0
    jac[:, 3:6] = -_skew(g)[inv, comps]
    jac[:, 6:9] = (rot[None, :, :] * (p * kk)[:, None, :])[inv, comps]
    jac[:, 9:] = np.einsum("de,nek->ndk", rot * kk, bq)[inv, comps]
    return res, jac


def _positive(value: Any, name: str, zero: bool = False) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a number, got {value!r}") from None
    if not (math.isfinite(x) and (x >= 0 if zero else x > 0)):
        raise InputError(f"{name}: expected a finite number {'≥' if zero else '>'} 0, got {x}")
    return x


def _vertices_of(head: Any, n: int, name: str) -> NDArray[np.float64]:
    v = head.vertices if isinstance(head, Head) else head
    return as_float_array(v, name, (n, 3), np.float64)
