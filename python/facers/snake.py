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
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import cv2
import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from ._validate import as_finite, as_float_array, as_image, shape_str
from .errors import DTypeError, InputError, ShapeError

__all__ = ["ForceField", "SnakeFit", "fit_snake", "snake_matrix"]

Ends = Literal["fixed", "free"]

# Default margin (pixels) added around a snake's bounding box when the force field is built for
# it from an image: beyond it, points are pulled towards the edges found inside the region.
DEFAULT_MARGIN = 32.0

# The weakest gradient (grey levels per pixel, after smoothing) that can be an edge, whatever the
# relative thresholds: rounding noise of a blank image is not a contour.
MIN_GRADIENT = 0.5


# ---------------------------------------------------------------------------------------------
# External force.


class ForceField:
    """An external force on a pixel grid covering a region of interest of an image.

    Build one with :meth:`from_image`, :meth:`around`, :meth:`from_edges` or :meth:`given`
    (the constructor itself takes the internal representation).

    Attributes
    ----------
    origin : (int, int)
        The image pixel ``(col, row)`` of the region's first pixel.
    shape : (int, int)
        The region's ``(h, w)`` in pixels.
    kind : str
        ``"distance"`` (from :meth:`from_image` / :meth:`from_edges`) or ``"given"``.
    edge_points : (m, 2) float64
        The edge points a distance force pulls towards, image coordinates (empty if given).
    edge_normals : (m, 2) float64 or None
        Their unit normals (across the edge) for :meth:`from_image` and real-valued maps in
        :meth:`from_edges`; None for bool edge maps and given fields.

    A distance force is not stored per pixel: the region keeps, per pixel, the label of its
    nearest edge pixel (the distance transform's output), and :meth:`sample` evaluates the
    force at the four pixels around each point from that edge point, so building the field
    costs no per-pixel float work. :attr:`field` computes the dense force when wanted.

    Points outside the region are first clamped onto it; a distance force then still points at
    the nearest edge point found inside the region (the force is extended by the clamping
    offset), a given force is taken from the clamped point.
    """

    __slots__ = ("_field", "_labels", "_table", "edge_normals", "edge_points", "kind", "origin")

    def __init__(
        self,
        origin: tuple[int, int],
        kind: Literal["distance", "given"],
        *,
        field: NDArray[np.float32] | None = None,
        labels: NDArray[np.int32] | None = None,
        table: NDArray[np.float64] | None = None,
        edge_points: NDArray[np.float64] | None = None,
        edge_normals: NDArray[np.float64] | None = None,
    ) -> None:
        if (field is None) == (labels is None or table is None):
            raise InputError("ForceField: give either field, or labels and table")
        self.origin = origin
        self.kind = kind
        self._field = field
        self._labels = labels
        self._table = table
        self.edge_points = np.zeros((0, 2)) if edge_points is None else edge_points
        self.edge_normals = edge_normals

    @property
    def shape(self) -> tuple[int, int]:
        grid = self._field if self._field is not None else self._labels
        if grid is None:  # pragma: no cover - excluded by the constructor
            raise InputError("ForceField: no grid")
        return int(grid.shape[0]), int(grid.shape[1])

    @property
    def field(self) -> NDArray[np.float32]:
        """(h, w, 2) float32: the force ``(col, row)`` at the region's pixel centres, pixels."""
        if self._field is not None:
            return self._field
        h, w = self.shape
        rows, cols = np.mgrid[0:h, 0:w]
        pix = np.stack([cols.ravel(), rows.ravel()], 1)
        return self._at_pixels(pix).reshape(h, w, 2).astype(np.float32)

    def _at_pixels(self, pix: NDArray[np.intp]) -> NDArray[np.float64]:
        """The distance force at integer region pixels (k, 2) ``(col, row)``."""
        if self._labels is None or self._table is None:  # pragma: no cover - see __init__
            raise InputError("ForceField: not a distance force")
        entry = self._table[self._labels[pix[:, 1], pix[:, 0]]]
        d = entry[:, :2] - pix
        if self.edge_normals is None:
            return d
        n = entry[:, 2:]
        out: NDArray[np.float64] = (d[:, :1] * n[:, :1] + d[:, 1:] * n[:, 1:]) * n
        return out

    @staticmethod
    def given(field: ArrayLike, origin: Sequence[int] = (0, 0)) -> ForceField:
        """Wrap a force you computed yourself: ``field`` (h, w, 2), ``(col, row)`` components in
        pixels at the pixel centres, ``field[0, 0]`` at image pixel ``origin``."""
        arr = as_float_array(field, "field", ("H", "W", 2), np.float32)
        return ForceField(_as_origin(origin), "given", field=arr)

    @staticmethod
    def from_image(
        image: ArrayLike,
        *,
        sigma: float = 2.0,
        low: float = 0.1,
        high: float = 0.2,
        roi: Sequence[int] | None = None,
    ) -> ForceField:
        """Distance force towards the edges of a photo.

        Parameters
        ----------
        image : (H, W) or (H, W, C) uint8
            Grayscale, RGB or RGBA (alpha ignored).
        sigma : float
            Gaussian smoothing (pixels) before the gradient; larger ignores finer texture.
        low, high : float
            Hysteresis thresholds on the gradient magnitude, as fractions of its maximum in the
            region: edge pixels are ridge pixels above ``low`` connected to one above ``high``.
            Gradients under ``MIN_GRADIENT`` (0.5 grey levels per pixel) are never edges.
        roi : (col0, row0, col1, row1), optional
            Work only on columns ``col0 <= c < col1`` and rows ``row0 <= r < row1`` (clipped to
            the image); the default is the whole image.

        Raises
        ------
        InputError
            No edge in the region, thresholds outside ``0 < low <= high <= 1``, an empty region.
        """
        img = as_image(image, "image")
        s = _positive(sigma, "sigma")
        lo, hi = _thresholds(low, high)
        c0, r0, c1, r1 = _as_roi(roi, img.shape[1], img.shape[0])
        crop = img[r0:r1, c0:c1]
        if crop.shape[2] <= 2:  # gray, or gray + alpha
            gray = np.asarray(crop[:, :, 0], np.float32)
        else:  # RGB(A): luma
            luma = cv2.cvtColor(np.ascontiguousarray(crop[:, :, :3]), cv2.COLOR_RGB2GRAY)
            gray = np.asarray(luma, np.float32)
        smooth = cv2.GaussianBlur(gray, (0, 0), s, borderType=cv2.BORDER_REPLICATE)
        # Sobel / 8: the derivative in grey levels per pixel.
        gx = np.asarray(cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3, scale=0.125), np.float32)
        gy = np.asarray(cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3, scale=0.125), np.float32)
        pts, normals = _edge_points(gx, gy, lo, hi)
        if pts.shape[0] == 0:
            raise InputError(
                f"image: no edges in the region {(c0, r0, c1, r1)} (sigma={s}, low={lo}, "
                f"high={hi}); lower the thresholds or widen the region"
            )
        return _distance_field(pts, normals, (c1 - c0, r1 - r0), (c0, r0))

    @staticmethod
    def around(
        image: ArrayLike,
        points: ArrayLike,
        *,
        margin: float = DEFAULT_MARGIN,
        sigma: float = 2.0,
        low: float = 0.1,
        high: float = 0.2,
        name: str = "points",
    ) -> ForceField:
        """:meth:`from_image` on the bounding box of ``points`` (n, 2) ``(col, row)`` grown by
        ``margin`` pixels (the most a line should travel), clipped to the image. This is what
        :func:`fit_snake` builds from a photo; use it to set the edge parameters, or to share
        one field between lines (pass all their points)."""
        img = as_image(image, "image")
        pts = as_float_array(points, name, ("N", 2), np.float64)
        pad = _nonnegative(margin, "margin")
        h, w = img.shape[:2]
        lo = np.maximum(np.floor(pts.min(0) - pad), 0).astype(int)
        hi = np.minimum(np.ceil(pts.max(0) + pad) + 1, [w, h]).astype(int)
        if np.any(hi - lo < 3):
            raise InputError(
                f"{name}: the line (columns {pts[:, 0].min():.1f}..{pts[:, 0].max():.1f}, rows "
                f"{pts[:, 1].min():.1f}..{pts[:, 1].max():.1f}) lies outside the {w} x {h} image"
            )
        roi = (int(lo[0]), int(lo[1]), int(hi[0]), int(hi[1]))
        return ForceField.from_image(img, sigma=sigma, low=low, high=high, roi=roi)

    @staticmethod
    def from_edges(
        edges: ArrayLike, *, threshold: float = 0.5, roi: Sequence[int] | None = None
    ) -> ForceField:
        """Distance force towards a given edge map.

        Parameters
        ----------
        edges : (H, W) bool or real
            A bool map marks edge pixels; the edge points sit at their centres and the force is
            the vector to the nearest one. A real map is an edge *strength* (high on the
            contour: a gradient magnitude, a boundary probability); its edge points are the
            pixels on a ridge of the map (a maximum across the ridge, Steger's detector: the
            Hessian's most negative direction) at least ``threshold × max`` strong, refined to
            the ridge's sub-pixel centre, and the force is taken across the ridge as for
            :meth:`from_image`. For a silhouette, pass the foreground mask as a uint8 image to
            :meth:`from_image` instead: its edges come out sub-pixel.
        threshold : float
            For a real map, the fraction of its maximum (in the region) a ridge must reach.
        roi : (col0, row0, col1, row1), optional
            As in :meth:`from_image`.

        Raises
        ------
        InputError
            No edge in the region, NaN or infinity in the map, an empty region.
        """
        arr = np.asarray(edges)
        if arr.dtype.kind not in "biuf":
            raise DTypeError(f"edges: expected a bool or real array, got dtype {arr.dtype}")
        if arr.ndim != 2:
            raise ShapeError(f"edges: expected shape (H, W), got {shape_str(arr.shape)}")
        if arr.size == 0:
            raise InputError(f"edges: map is empty ({arr.shape[0]} x {arr.shape[1]} pixels)")
        frac = _positive(threshold, "threshold")
        c0, r0, c1, r1 = _as_roi(roi, arr.shape[1], arr.shape[0])
        crop = arr[r0:r1, c0:c1].astype(np.float64)
        if not np.isfinite(crop).all():
            raise InputError("edges: map holds NaN or infinity")
        normals: NDArray[np.float64] | None = None
        if arr.dtype == np.bool_:
            rows, cols = np.nonzero(crop)
            pts = np.stack([cols, rows], 1).astype(np.float64)
        else:
            pts, normals = _ridge_points(crop, frac)
        if pts.shape[0] == 0:
            raise InputError(f"edges: no edge pixels in the region {(c0, r0, c1, r1)}")
        return _distance_field(pts, normals, (c1 - c0, r1 - r0), (c0, r0))

    def sample(self, points: NDArray[np.float64]) -> NDArray[np.float64]:
        """Bilinear samples of the force at ``points`` (n, 2) ``(col, row)``; returns (n, 2)."""
        h, w = self.shape
        local = points - np.asarray(self.origin, np.float64)
        q = np.empty_like(local)
        np.clip(local[:, 0], 0.0, w - 1.0, out=q[:, 0])
        np.clip(local[:, 1], 0.0, h - 1.0, out=q[:, 1])
        i0 = np.minimum(q.astype(np.intp), [max(w - 2, 0), max(h - 2, 0)])
        t = q - i0
        i1 = np.minimum(i0 + 1, [w - 1, h - 1])
        tc, tr = t[:, :1], t[:, 1:]
        f00: NDArray[Any]
        if self._field is not None:
            f = self._field
            f00, f10 = f[i0[:, 1], i0[:, 0]], f[i0[:, 1], i1[:, 0]]
            f01, f11 = f[i1[:, 1], i0[:, 0]], f[i1[:, 1], i1[:, 0]]
        else:
            n = points.shape[0]
            corners = np.concatenate(
                [i0, np.stack([i1[:, 0], i0[:, 1]], 1), np.stack([i0[:, 0], i1[:, 1]], 1), i1]
            )
            fc = self._at_pixels(corners)
            f00, f10, f01, f11 = fc[:n], fc[n : 2 * n], fc[2 * n : 3 * n], fc[3 * n :]
        top = f00 * (1.0 - tc) + f10 * tc
        bot = f01 * (1.0 - tc) + f11 * tc
        out: NDArray[np.float64] = np.asarray(top * (1.0 - tr) + bot * tr, np.float64)
        if self.kind == "distance":
            out += q - local  # the nearest edge point seen from outside the region
        return out


def _edge_points(
    gx: NDArray[np.float32], gy: NDArray[np.float32], low: float, high: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sub-pixel edge points and their unit normals (region coordinates): ridge pixels of |∇I|
    across the edge, refined by a parabola through the magnitude at p − n, p, p + n (n the unit
    gradient), kept by hysteresis. One point per edge pixel."""
    mag = np.hypot(gx, gy)
    top = float(mag.max())
    if top < MIN_GRADIENT:
        return np.zeros((0, 2)), np.zeros((0, 2))
    h, w = mag.shape
    cand = mag >= max(low * top, MIN_GRADIENT)
    cand[0, :] = cand[-1, :] = cand[:, 0] = cand[:, -1] = False  # no neighbour across
    rows, cols = np.nonzero(cand)
    m0 = mag[rows, cols].astype(np.float64)
    nx = gx[rows, cols] / m0
    ny = gy[rows, cols] / m0
    m_plus = _bilinear(mag, cols + nx, rows + ny)
    m_minus = _bilinear(mag, cols - nx, rows - ny)
    # A ridge across the edge; strict on one side so a two-pixel plateau yields one pixel.
    ridge = (m0 >= m_plus) & (m0 > m_minus)
    rows, cols, nx, ny = rows[ridge], cols[ridge], nx[ridge], ny[ridge]
    m0, m_plus, m_minus = m0[ridge], m_plus[ridge], m_minus[ridge]
    curv = m_minus - 2.0 * m0 + m_plus
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.where(curv < 0.0, 0.5 * (m_minus - m_plus) / curv, 0.0)
    t = np.clip(t, -0.5, 0.5)
    # Hysteresis: keep 8-connected chains of ridge pixels that reach the high threshold.
    mask = np.zeros((h, w), np.uint8)
    mask[rows, cols] = 1
    _, labels = cv2.connectedComponents(mask, connectivity=8)
    lab = labels[rows, cols]
    strong = np.unique(lab[m0 >= high * top])
    keep = np.isin(lab, strong)
    t, nx, ny = t[keep], nx[keep], ny[keep]
    pos = np.stack([cols[keep] + t * nx, rows[keep] + t * ny], 1)
    return pos, np.stack([nx, ny], 1)


def _ridge_points(
    strength: NDArray[np.float64], frac: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Sub-pixel ridge points of a strength map and their unit normals (Steger 1998): at each
    pixel the eigenvector n of the Hessian's eigenvalue of largest magnitude, which must be
    negative, is the direction across the ridge; the second-order Taylor model along n peaks at
    t = −(∇S·n) / (nᵀHn), kept if it falls inside the pixel."""
    top = float(strength.max())
    if top <= 0.0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    cand = strength >= frac * top
    cand[0, :] = cand[-1, :] = cand[:, 0] = cand[:, -1] = False
    r, c = np.nonzero(cand)
    s = strength
    s0 = s[r, c]
    gx = 0.5 * (s[r, c + 1] - s[r, c - 1])
    gy = 0.5 * (s[r + 1, c] - s[r - 1, c])
    hxx = s[r, c + 1] - 2.0 * s0 + s[r, c - 1]
    hyy = s[r + 1, c] - 2.0 * s0 + s[r - 1, c]
    hxy = 0.25 * (s[r + 1, c + 1] - s[r + 1, c - 1] - s[r - 1, c + 1] + s[r - 1, c - 1])
    # The eigenvalue of largest magnitude must be negative: across a ridge the map curves down
    # most strongly (the weaker, along-ridge curvature of a curved ridge is not a ridge).
    mean, root = 0.5 * (hxx + hyy), np.sqrt(0.25 * (hxx - hyy) ** 2 + hxy**2)
    lam = np.where(mean <= 0.0, mean - root, mean + root)
    # Eigenvector of λ: (hxy, λ − hxx) or (λ − hyy, hxy), whichever is better conditioned.
    v1 = np.stack([hxy, lam - hxx], 1)
    v2 = np.stack([lam - hyy, hxy], 1)
    v = np.where((np.abs(lam - hxx) > np.abs(lam - hyy))[:, None], v1, v2)
    norm = np.hypot(v[:, 0], v[:, 1])
    ok = (lam < 0.0) & (norm > 0.0)
    n = v[ok] / norm[ok, None]
    t = -(gx[ok] * n[:, 0] + gy[ok] * n[:, 1]) / lam[ok]
    inside = (np.abs(t * n[:, 0]) <= 0.5) & (np.abs(t * n[:, 1]) <= 0.5)
    n, t = n[inside], t[inside]
    pts = np.stack([c[ok][inside] + t * n[:, 0], r[ok][inside] + t * n[:, 1]], 1)
    return pts.astype(np.float64), n


def _bilinear(img: NDArray[np.float32], x: NDArray[Any], y: NDArray[Any]) -> NDArray[np.float64]:
    """Bilinear samples of ``img`` at in-range points (x, y) (callers keep them inside)."""
    h, w = img.shape
    x = np.clip(x, 0.0, w - 1.0)
    y = np.clip(y, 0.0, h - 1.0)
    c = np.minimum(x.astype(np.intp), w - 2)
    r = np.minimum(y.astype(np.intp), h - 2)
    tx, ty = x - c, y - r
    top = img[r, c] * (1.0 - tx) + img[r, c + 1] * tx
    bot = img[r + 1, c] * (1.0 - tx) + img[r + 1, c + 1] * tx
    out: NDArray[np.float64] = top * (1.0 - ty) + bot * ty
    return out


def _distance_field(
    pts: NDArray[np.float64],
    normals: NDArray[np.float64] | None,
    size: tuple[int, int],
    origin: tuple[int, int],
) -> ForceField:
    """The pull of each pixel of a ``size = (w, h)`` region towards its nearest edge point.

    The nearest edge *pixel* comes from OpenCV's distance transform with pixel labels (5 × 5
    mask). With normals, the force is the vector to the edge's tangent line at that pixel's
    sub-pixel edge point, ``((e − p)·n) n``: it has no component along the edge, so points on
    the edge do not snap to the discrete edge points (which would fight the tension and make
    the line jitter). Without normals (a given edge map) it is the vector ``e − p``.
    """
    w, h = size
    pix = np.clip(np.rint(pts).astype(np.intp), 0, [w - 1, h - 1])
    # One edge point per pixel: where two round to the same pixel keep the last.
    flat = pix[:, 1] * w + pix[:, 0]
    _, last = np.unique(flat[::-1], return_index=True)
    keep = len(flat) - 1 - last
    pts, pix = pts[keep], pix[keep]
    normals = None if normals is None else normals[keep]
    seeds = np.ones((h, w), np.uint8)
    seeds[pix[:, 1], pix[:, 0]] = 0
    _, labels = cv2.distanceTransformWithLabels(
        seeds, cv2.DIST_L2, 5, labelType=cv2.DIST_LABEL_PIXEL
    )
    labels_i32: NDArray[np.int32] = np.asarray(labels, np.int32)
    table = np.zeros((int(labels_i32.max()) + 1, 4))
    slot = labels_i32[pix[:, 1], pix[:, 0]]
    table[slot, :2] = pts
    if normals is not None:
        table[slot, 2:] = normals
    off = np.asarray(origin, np.float64)
    return ForceField(
        origin,
        "distance",
        labels=labels_i32,
        table=table,
        edge_points=pts + off,
        edge_normals=normals,
    )


# ---------------------------------------------------------------------------------------------
# Internal energy and its systems.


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


# ---------------------------------------------------------------------------------------------
# Fitting.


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


# ---------------------------------------------------------------------------------------------
# Argument checks.


def _positive(value: Any, name: str) -> float:
    x = as_finite(value, name)
    if not x > 0.0:
        raise InputError(f"{name}: must be a finite number > 0, got {x}")
    return x


def _nonnegative(value: Any, name: str) -> float:
    x = as_finite(value, name)
    if not x >= 0.0:
        raise InputError(f"{name}: must be a finite number >= 0, got {x}")
    return x


def _count(value: Any, name: str, *, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"{name}: must be at least {minimum}, got {value}")
    return int(value)


def _as_ends(ends: Any) -> tuple[bool, bool]:
    """(start fixed, end fixed) from "fixed", "free" or a pair of them."""
    pair = (ends, ends) if isinstance(ends, str) else ends
    try:
        start, end = pair
    except (TypeError, ValueError):
        raise InputError(
            f"ends: expected 'fixed', 'free' or a pair of them, got {ends!r}"
        ) from None
    out = []
    for e in (start, end):
        if e not in ("fixed", "free"):
            raise InputError(f"ends: expected 'fixed', 'free' or a pair of them, got {ends!r}")
        out.append(e == "fixed")
    return out[0], out[1]


def _thresholds(low: Any, high: Any) -> tuple[float, float]:
    lo = _positive(low, "low")
    hi = _positive(high, "high")
    if not lo <= hi <= 1.0:
        raise InputError(f"low, high: need 0 < low <= high <= 1, got low={lo}, high={hi}")
    return lo, hi


def _as_origin(origin: Any) -> tuple[int, int]:
    try:
        col, row = (int(v) for v in origin)
    except (TypeError, ValueError):
        raise InputError(f"origin: expected (col, row) integers, got {origin!r}") from None
    return col, row


def _as_roi(roi: Any, width: int, height: int) -> tuple[int, int, int, int]:
    """Clip ``(col0, row0, col1, row1)`` to the image; at least 3 × 3 pixels must remain."""
    if roi is None:
        c0, r0, c1, r1 = 0, 0, width, height
    else:
        try:
            c0, r0, c1, r1 = (int(v) for v in roi)
        except (TypeError, ValueError):
            raise InputError(f"roi: expected (col0, row0, col1, row1), got {roi!r}") from None
        c0, c1 = max(c0, 0), min(c1, width)
        r0, r1 = max(r0, 0), min(r1, height)
    if c1 - c0 < 3 or r1 - r0 < 3:
        raise InputError(
            f"roi: the region {(c0, r0, c1, r1)} of the {width} x {height} image is smaller "
            "than 3 x 3 pixels"
        )
    return c0, r0, c1, r1
