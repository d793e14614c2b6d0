"""The external force of a snake (:mod:`facers.snake`'s docstring, "External force"):
:class:`ForceField`, sub-pixel edge and ridge points, and the distance transform that pulls
every pixel of a region towards its nearest edge point."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, Literal

import cv2
import numpy as np
from numpy.typing import ArrayLike, NDArray

from .._validate import as_float_array, as_image, shape_str
from ..errors import DTypeError, InputError, ShapeError
from ._checks import _as_origin, _as_roi, _nonnegative, _positive, _thresholds

# Default margin (pixels) added around a snake's bounding box when the force field is built for
# it from an image: beyond it, points are pulled towards the edges found inside the region.
DEFAULT_MARGIN = 32.0

# The weakest gradient (grey levels per pixel, after smoothing) that can be an edge, whatever the
# relative thresholds: rounding noise of a blank image is not a contour.
MIN_GRADIENT = 0.5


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
