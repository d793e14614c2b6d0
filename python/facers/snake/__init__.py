"""Snakes (active contours, SPEC §1.5 / paper §1.3.1): fit the projected feature lines to the
contours of a photo.

A snake is a polyline ``x`` of ``n`` points ``(col, row)`` in pixels (pixel centres at integers,
the convention of :mod:`facers.warp`). It minimizes

    E = Σ_i α |x_{i+1} − x_i|² / 2 + β |x_{i+1} − 2 x_i + x_{i−1}|² / 2 + κ d(x_i)² / 2

where ``d`` is the distance to the nearest image edge, by the semi-implicit step of Kass, Witkin &
Terzopoulos (SPEC §1.5)

    x_t = (A + γI)⁻¹ (γ x_{t−1} + F(x_{t−1})),   F = −∂E_ext/∂x = κ ((e − x)·n) n,

with ``A`` the pentadiagonal stiffness matrix, rows ``[β, −α−4β, 2α+6β, −α−4β, β]``, ``e`` the
nearest edge point and ``n`` the edge's unit normal there (SPEC writes ``−f_x`` for ``F``). The
internal forces are implicit (unconditionally stable); the external force is explicit, so γ
acts as an inverse step size: each step moves a point about the fraction ``κ/γ`` of its
distance to the edge (0.5 with the defaults, so a line 8 px off settles in ~11 steps).

External force: a distance-transform force
------------------------------------------
:class:`ForceField` pulls every pixel of a region of interest towards its nearest edge point.
It was chosen over gradient vector flow because

- its reach is unlimited (GVF's grows with the square root of its diffusion iterations) and it
  costs one edge detection and one distance transform, a few milliseconds for the region of a
  snake on a 512² image, where GVF needs hundreds of diffusion sweeps or a large sparse solve;
- its equilibrium is *on* the edge with sub-pixel accuracy: edge points are the ridge of the
  gradient magnitude refined by a parabola across the edge (like Canny's non-maximum
  suppression, with hysteresis), and the force is exactly linear inside each Voronoi cell of
  the edge points, so bilinear sampling reproduces it there;
- the force acts across the edge only (towards the edge's tangent line at the nearest edge
  point), so points do not snap to the discrete edge points along the line, which would fight
  the tension and keep the line jittering;
- its magnitude is a distance in pixels, which gives the fit a readable residual
  (:attr:`SnakeFit.residual`).

Like GVF it pulls a point towards the *nearest* edge: start the snake closer to the wanted contour
than to any other (the global alignment of §1.3.2 does that), and give the region of interest a
margin at least the expected distance.

Linear systems
--------------
``A + γI`` is symmetric positive definite (its eigenvalues are at least γ), so it is factored
once per fit and each step costs O(n):

- open lines: a banded Cholesky factorization (``scipy.linalg.cholesky_banded``) of the
  pentadiagonal matrix with free-end (natural) rows, or of its principal sub-matrix without the
  fixed end points, whose couplings to the fixed ends move to the right-hand side;
- closed lines: the cyclic matrix is the pentadiagonal Toeplitz part ``B`` (also positive
  definite, eigenvalues ≥ γ) plus a rank-4 corner correction ``U C Uᵀ``; Woodbury's identity
  solves it with one banded Cholesky solve and a 4 × 4 correction per step. This keeps steps
  O(n) in time and memory for any n, where a precomputed dense inverse is O(n²) per step (lines
  with fewer than 8 points use the dense inverse: their corners overlap the band).

Modules
-------
:mod:`~facers.snake.force` (:class:`ForceField`), :mod:`~facers.snake.system` (the stiffness
matrix and its factored systems), :mod:`~facers.snake.fitting` (:func:`fit_snake`).
"""

from .fitting import Ends as Ends
from .fitting import SnakeFit, fit_snake
from .force import DEFAULT_MARGIN as DEFAULT_MARGIN
from .force import MIN_GRADIENT as MIN_GRADIENT
from .force import ForceField
from .system import snake_matrix

__all__ = ["ForceField", "SnakeFit", "fit_snake", "snake_matrix"]
