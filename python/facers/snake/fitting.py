"""Fitting a snake: the semi-implicit steps of :mod:`facers.snake`'s docstring from a start
line to the edges of a photo (:func:`fit_snake`, :class:`SnakeFit`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_float_array
from ..errors import InputError
from ._checks import _as_ends, _count, _nonnegative, _positive
from .force import ForceField
from .system import _System

Ends = Literal["fixed", "free"]


@dataclass(frozen=True)
class SnakeFit:
    """The result of :func:`fit_snake`.

    Attributes
    ----------
    points : (n, 2) float64
        The fitted polyline ``(col, row)``, pixels.
    iterations : int
        Semi-implicit steps taken.
    converged : bool
        Whether the last step moved no point by more than ``tol`` across the line.
    max_move : float
        The largest displacement across the line in the last step, pixels.
    residual : float
        Mean distance (pixels) from the fitted points to the nearest edge, measured across it
        (the force's magnitude), for a distance force; NaN for a given force.
    """

    points: NDArray[np.float64]
    iterations: int
    converged: bool
    max_move: float
    residual: float


def fit_snake(
    image_or_force: ArrayLike | ForceField,
    init: ArrayLike,
    *,
    closed: bool,
    ends: Ends | tuple[Ends, Ends] = "fixed",
    alpha: float = 0.05,
    beta: float = 0.5,
    gamma: float = 2.0,
    kappa: float = 1.0,
    iterations: int = 200,
    tol: float = 0.01,
    resample_every: int = 0,
) -> SnakeFit:
    """Fit an active contour (SPEC §1.5) from ``init`` to the edges of an image.

    Parameters
    ----------
    image_or_force : (H, W) or (H, W, C) uint8, or ForceField
        A photo (its force field is built by :meth:`ForceField.around` with the defaults: edges
        of the photo smoothed by σ = 2 px, on the snake's bounding box grown by 32 pixels), or
        a prepared :class:`ForceField`.
    init : (n, 2) float
        The starting polyline ``(col, row)``, pixels; n ≥ 3. Converted to float64. For a
        closed line do not repeat the first point at the end: the line closes itself.
    closed : bool
        A closed line (the last point joins the first) or an open one.
    ends : "fixed" | "free" | (start, end)
        For open lines: fixed end points stay where ``init`` puts them; free ones move with the
        external force under natural boundary conditions. A pair sets the two ends separately.
        Ignored for closed lines. Under tension (α > 0) a free end also slides slowly along
        the contour towards the line's middle, as a string with a loose end does; the fit
        stops when the line stops moving *across* itself (see ``tol``), which bounds the slide
        to about a pixel from the defaults. Use α = 0 to avoid it.
    alpha : float, default 0.05
        Tension (≥ 0): weight of the squared distance between neighbouring points. Pulls a
        closed line inwards by about ``α (2π/n)² r / κ`` pixels on a circle of radius r.
    beta : float, default 0.5
        Rigidity (≥ 0): weight of the squared second difference. The defaults damp wiggles of
        a few points' wavelength and let the line follow bends of ≳ 20 points.
    gamma : float, default 2.0
        Viscosity (> 0), the inverse step size: a free point moves ``κ/γ`` of its distance to
        the edge per step. Keep ``κ/γ < 2`` (the external force is explicit).
    kappa : float, default 1.0
        Weight (≥ 0) of the external force (the force field, pixels, times κ).
    iterations : int, default 200
        The most steps to take.
    tol : float, default 0.01
        Convergence: stop once no point moves more than ``tol`` pixels across the line (along
        the polyline's normal) in a step; motion along the line only re-spaces the points.
    resample_every : int, default 0
        Redistribute the points evenly along the line (by arc length, ends kept) every this
        many steps; 0 never. Off by default: the external force acts across the line only, so
        evenly spaced points stay about evenly spaced, and resampling slides points along the
        line, which breaks their link to the mesh vertices they came from (eq. 2 reads every
        motion as a displacement). Use it for long fits or lines started far off.

    Returns
    -------
    SnakeFit
        The fitted points and the convergence information.

    Raises
    ------
    ShapeError, NonFiniteError, DTypeError, InputError
        ``init`` not (n, 2), fewer than 3 points, NaN/inf, a bad image, negative or non-finite
        weights, ``gamma <= 0``, unknown ``ends``, ``iterations < 1``.
    """
    x = as_float_array(init, "init", ("N", 2), np.float64)
    n = x.shape[0]
    if not isinstance(closed, (bool, np.bool_)):
        raise InputError(f"closed: expected True or False, got {closed!r}")
    if n < 3:
        what = "closed" if closed else "open"
        raise InputError(f"init: a {what} snake needs at least 3 points, got {n}")
    fixed = (False, False) if closed else _as_ends(ends)
    a = _nonnegative(alpha, "alpha")
    b = _nonnegative(beta, "beta")
    g = _positive(gamma, "gamma")
    k = _nonnegative(kappa, "kappa")
    tolerance = _positive(tol, "tol")
    steps = _count(iterations, "iterations", minimum=1)
    every = _count(resample_every, "resample_every", minimum=0)

    if isinstance(image_or_force, ForceField):
        force = image_or_force
    else:
        force = ForceField.around(image_or_force, x, name="init")

    system = _System(n, a, b, g, bool(closed), fixed)
    converged = False
    move = float("inf")
    done = 0
    for done in range(1, steps + 1):
        rhs = g * x + k * force.sample(x)
        x_new = system.solve(rhs, x)
        move = _normal_move(x, x_new, bool(closed))
        x = x_new
        if move <= tolerance:
            converged = True
            break
        if every and done % every == 0:
            x = _resample(x, bool(closed))
    if force.kind == "distance":
        residual = float(np.mean(np.hypot(*force.sample(x).T)))
    else:
        residual = float("nan")
    return SnakeFit(x, done, converged, move, residual)


def _normal_move(x: NDArray[np.float64], x_new: NDArray[np.float64], closed: bool) -> float:
    """The largest displacement of a point across the line (along its normal). Motion along
    the line only re-spaces the points (and a free end under tension keeps sliding slowly, see
    :func:`fit_snake`), so it does not count against convergence."""
    if closed:
        tangent = np.roll(x, -1, axis=0) - np.roll(x, 1, axis=0)
    else:
        tangent = np.gradient(x, axis=0)
    length = np.hypot(tangent[:, 0], tangent[:, 1])
    d = x_new - x
    cross = np.abs(d[:, 0] * tangent[:, 1] - d[:, 1] * tangent[:, 0])
    # Coincident neighbours leave no normal: count the whole displacement there.
    across = np.where(length > 1e-12, cross / np.maximum(length, 1e-12), np.hypot(*d.T))
    return float(across.max())


def _resample(x: NDArray[np.float64], closed: bool) -> NDArray[np.float64]:
    """The same number of points evenly spaced by arc length along the polyline (for an open
    line the end points stay; for a closed one point 0 stays)."""
    n = x.shape[0]
    path = np.vstack([x, x[:1]]) if closed else x
    seg = np.hypot(*np.diff(path, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0.0:
        return x
    targets = np.linspace(0.0, s[-1], n + 1 if closed else n)
    if closed:
        targets = targets[:-1]
    out = np.empty_like(x)
    out[:, 0] = np.interp(targets, s, path[:, 0])
    out[:, 1] = np.interp(targets, s, path[:, 1])
    if not closed:
        out[-1] = x[-1]
    return out
