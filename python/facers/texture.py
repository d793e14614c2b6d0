"""The texture mosaic of a customized face (SPEC §2, steps 1–4): a first version.

Layout
------
The mosaic has the normalized front photo's height ``H`` and rows: mosaic row ``r`` shows the
model height ``y = (rows["front"] − r) / s`` in every strip (the side photos are shifted
vertically by their own row offsets, :class:`facers.customize.Projection`). Its columns are::

    [ right strip (w2) | front crop f1 .. f2 (w1) | left strip (w3) ]

``f1``/``f2`` are the front photo's columns of the eye corners ``eye_outer_R``/``eye_outer_L``
(rounded), ``w1 = f2 − f1``. The front crop is the front photo unchanged.

Side warps (§2.1)
-----------------
Each side strip is its side photo warped horizontally, **row by row**, by a piecewise-linear map
with two control columns per row (one piece; a first version):

* the **eye-corner vertical** as that side photo sees it: the depth ``z_c(r)`` of the face's
  front surface on the plane ``x = x_eye`` (the eye corner's x) at that row, i.e. the 3D curve
  that the front photo sees as the vertical through the eye corner. It lands on the join with
  the front crop, so a vertex on that curve gets the same mosaic column from both views;
* the **back-of-head boundary**: the smallest depth ``z_b(r)`` of the mesh at that row (the
  back silhouette in the side photo). It lands on the mosaic's outer edge.

Both curves come from the fitted mesh (edge–plane intersections and per-row minima), are filled
across rows the mesh does not reach (nearest value) and smoothed over a few rows. The map is
extended linearly beyond the strip so each warped image holds sensible content past its join,
which the multiresolution spline needs (:func:`facers.blend.blend_mosaic`).

Joins (§2.3)
------------
The three full-width images are joined by :func:`facers.blend.blend_mosaic` with the strips as
hard masks (a partition of unity); the spline alone feathers them.

Texture coordinates (eq. 4)
---------------------------
A vertex with ``x`` between the eye corners' and facing the front camera (its normal's z > 0)
takes its front-photo column shifted into the front crop; any other takes the side photo of its
half (``x < 0``: ``right``) through the same warp: ``t = (z − z_b) / (z_c − z_b)`` clamped to
[0, 1], so vertices beyond the back-of-head boundary (the back of the head, behind the ears)
are **clamped to the strip's outer edge** and those in front of the eye-corner curve to the
join, rather than sampling outside the strip. The row is the vertex's mosaic row, clamped to
the image. Coordinates are normalized to [0, 1], origin top-left, v down (pixel centres:
``u = (col + 0.5) / W``).

``uv`` is per vertex. The two ends of the mosaic meet at the back of the head (x = 0, z < 0):
a triangle straddling it would span the whole mosaic. :func:`apply_texture` therefore also
sets ``face.uv`` to (3N, 2): the per-vertex uv (rows 0 … N−1) followed by every vertex's uv
forced into the right and the left strip, and ``face.uv_triangles`` (T, 3) indexes it per
corner; straddling triangles use the copies of the side of their centroid. ``facers.render``
uses them; the exports take per-vertex uv only (the OBJ/glb writers have no per-corner uv
yet), so those few back-of-head triangles show a streak in exported files.

Measured (first version)
------------------------
Synthetic subject 3 at 512²: rendering the textured fit through the front photo's own
orthographic camera, unlit, gives 29.8 dB PSNR against the normalized front photo between the
eye corners (brows to chin). FRLL 001 (1350²): 15.7 dB inside the whole fitted silhouette —
the front crop matches, but outside the eye corners the side strips show the side photo's
brow and eye at the temples and the ears are streaked: there the fitted depth and the side
photos disagree, which the two-control-column warp cannot absorb. The texture stage takes
≈ 0.7 s at 1350².

Not yet: a higher-order (spline) warp, more control columns (ear, profile), the Rust kernels
for the remap, ``facers fit`` writing the mosaic.
"""

from __future__ import annotations

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import minimum_filter1d

from facers.blend import blend_mosaic
from facers.customize import Face, _skin
from facers.errors import InputError

__all__ = ["Mosaic", "apply_texture", "build_mosaic", "texture_face"]

#: Rows over which the per-row control depths are smoothed (box filter).
SMOOTH_ROWS = 31
#: The smallest depth (model units) a side strip spans at any row.
MIN_SPAN = 0.1


class Mosaic:
    """A mosaic and how to map into it.

    Attributes
    ----------
    image : (H, W, 3) uint8
        The blended mosaic.
    plain : (H, W, 3) uint8
        The same strips joined without blending (the seam reference, Fig. 4a).
    images : list of 3 (H, W, 3) uint8
        The right, front and left images warped into the mosaic frame (full width).
    masks : list of 3 (H, W) bool
        The strips (a partition of unity).
    w2, w1, w3 : int
        Widths of the right strip, the front crop and the left strip.
    f1, f2 : int
        The front photo's columns of the eye-corner verticals.
    zc, zb : dict side -> (H,) float64
        Per mosaic row, the eye-corner-curve and back-of-head depths (model units).
    """

    def __init__(self) -> None:
        self.image: NDArray[np.uint8] = np.zeros((0, 0, 3), np.uint8)
        self.plain: NDArray[np.uint8] = np.zeros((0, 0, 3), np.uint8)
        self.images: list[NDArray[np.uint8]] = []
        self.masks: list[NDArray[np.bool_]] = []
        self.w2 = self.w1 = self.w3 = self.f1 = self.f2 = 0
        self.x_eye: dict[str, float] = {}
        self.zc: dict[str, NDArray[np.float64]] = {}
        self.zb: dict[str, NDArray[np.float64]] = {}


def _fill_smooth(values: NDArray[np.float64], what: str, lower: bool) -> NDArray[np.float64]:
    """Fill rows the mesh misses (nearest), for the back boundary (``lower``) take the running
    min over :data:`SMOOTH_ROWS` rows (a row holds few vertices), then box-smooth."""
    ok = np.isfinite(values)
    if not ok.any():
        raise InputError(f"face: no mesh rows for the {what}")
    idx = np.arange(len(values))
    filled = np.interp(idx, idx[ok], values[ok])
    if lower:
        filled = minimum_filter1d(filled, SMOOTH_ROWS, mode="nearest")
    k = np.ones(SMOOTH_ROWS) / SMOOTH_ROWS
    padded = np.pad(filled, SMOOTH_ROWS // 2, mode="edge")
    out: NDArray[np.float64] = np.convolve(padded, k, mode="valid")
    return out


def _rows_of(face: Face, y: NDArray[np.float64]) -> NDArray[np.float64]:
    p = face.projection
    out: NDArray[np.float64] = p.rows["front"] - p.scale * y
    return out


def _eye_curve(face: Face, x_eye: float, height: int) -> NDArray[np.float64]:
    """Per mosaic row, the largest z where the front-facing skin (the eyeballs excluded) crosses
    the plane x = x_eye. Front-facing only: a row may hold a crossing of the back of the head
    and none of the front (the mesh is coarser than the rows), which must not count."""
    v = np.asarray(face.vertices, np.float64)
    t = np.asarray(face.triangles, np.int64)
    t = t[_skin(face)[t].all(axis=1)]
    n_z = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])[:, 2]
    t = t[n_z > 0]
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    a, b = v[e[:, 0]], v[e[:, 1]]
    da, db = a[:, 0] - x_eye, b[:, 0] - x_eye
    cross = (da * db < 0) | (da == 0)
    a, b, da, db = a[cross], b[cross], da[cross], db[cross]
    lam = np.where(da == db, 0.0, da / np.where(da == db, 1.0, da - db))
    pts = a + lam[:, None] * (b - a)
    rows = np.round(_rows_of(face, pts[:, 1])).astype(np.int64)
    zc = np.full(height, -np.inf)
    keep = (rows >= 0) & (rows < height)
    np.maximum.at(zc, rows[keep], pts[keep, 2])
    zc[~np.isfinite(zc)] = np.nan
    return _fill_smooth(zc, "eye-corner vertical", lower=False)


def _back_curve(face: Face, height: int) -> NDArray[np.float64]:
    v = np.asarray(face.vertices, np.float64)
    rows = np.round(_rows_of(face, v[:, 1])).astype(np.int64)
    zb = np.full(height, np.inf)
    keep = (rows >= 0) & (rows < height)
    np.minimum.at(zb, rows[keep], v[keep, 2])
    zb[~np.isfinite(zb)] = np.nan
    return _fill_smooth(zb, "back-of-head boundary", lower=True)


def _side_t(m: Mosaic, side: str, cols: NDArray[np.float64]) -> NDArray[np.float64]:
    """The strip parameter t (0 at the back-of-head edge, 1 at the join) of mosaic columns."""
    if side == "right":
        out: NDArray[np.float64] = cols / m.w2
    else:
        out = 1.0 - (cols - (m.w2 + m.w1)) / m.w3
    return out


def build_mosaic(face: Face) -> Mosaic:
    """The mosaic of ``face`` (module docstring), blended and plain.

    Raises
    ------
    InputError
        An eye corner (or the eye-corner curve as a side photo sees it) falls outside its photo,
        or the strips would be empty.
    """
    front = face.photos["front"]
    height, width = front.shape[:2]
    p = face.projection
    s = p.scale
    m = Mosaic()
    v = np.asarray(face.vertices, np.float64)
    for side, name in (("right", "eye_outer_R"), ("left", "eye_outer_L")):
        m.x_eye[side] = float(v[face.landmarks[name], 0])
    c_r = p.cols["front"] + s * m.x_eye["right"]
    c_l = p.cols["front"] + s * m.x_eye["left"]
    for name, c in (("eye_outer_R", c_r), ("eye_outer_L", c_l)):
        if not 0 <= c <= width - 1:
            raise InputError(
                f"face: the eye corner {name} projects to column {c:.1f}, outside the front "
                f"photo (0 … {width - 1})"
            )
    m.f1, m.f2 = round(c_r), round(c_l)
    m.w1 = m.f2 - m.f1
    if m.w1 < 2:
        raise InputError(f"face: the eye corners are {m.w1} px apart in the front photo")
    for side in ("right", "left"):
        m.zc[side] = _eye_curve(face, m.x_eye[side], height)
        m.zb[side] = _back_curve(face, height)
        # near the top of the head the two curves come close (or cross, after filling): keep
        # the strip at least MIN_SPAN deep there
        m.zb[side] = np.minimum(m.zb[side], m.zc[side] - MIN_SPAN)
        # the eye-corner curve must be inside the side photo at the face's rows
        eye_row = round(float(_rows_of(face, v[face.landmarks["eye_outer_R"]][None, 1])[0]))
        eye_row = min(max(eye_row, 0), height - 1)
        z = m.zc[side][eye_row]
        c = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
        side_w = face.photos[side].shape[1]
        if not 0 <= c <= side_w - 1:
            raise InputError(
                f"face: the eye corner projects to column {c:.1f}, outside the {side} photo "
                f"(0 … {side_w - 1})"
            )
    m.w2 = max(2, round(s * float(np.max(m.zc["right"] - m.zb["right"]))))
    m.w3 = max(2, round(s * float(np.max(m.zc["left"] - m.zb["left"]))))
    total = m.w2 + m.w1 + m.w3
    cols = np.arange(total, dtype=np.float64)
    rows = np.arange(height, dtype=np.float64)
    grid_c = np.broadcast_to(cols[None, :], (height, total))
    grid_r = np.broadcast_to(rows[:, None], (height, total))
    images: dict[str, NDArray[np.uint8]] = {}
    map_x = (grid_c - m.w2 + m.f1).astype(np.float32)
    images["front"] = np.asarray(
        cv2.remap(
            front, map_x, grid_r.astype(np.float32), cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        ),
        np.uint8,
    )  # fmt: skip
    for side in ("right", "left"):
        t = _side_t(m, side, grid_c)
        zc, zb = m.zc[side][:, None], m.zb[side][:, None]
        z = zb + t * (zc - zb)
        sx = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
        sy = grid_r + (p.rows[side] - p.rows["front"])
        warped = cv2.remap(
            face.photos[side], sx.astype(np.float32), sy.astype(np.float32), cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_REPLICATE,
        )  # fmt: skip
        images[side] = np.asarray(warped, np.uint8)
    strip = np.zeros(total, np.int64)
    strip[m.w2 : m.w2 + m.w1] = 1
    strip[m.w2 + m.w1 :] = 2
    m.images = [images["right"], images["front"], images["left"]]
    m.masks = [np.broadcast_to(strip[None, :] == k, (height, total)).copy() for k in range(3)]
    plain = np.zeros((height, total, 3), np.uint8)
    for img, mask in zip(m.images, m.masks, strict=True):
        plain[mask] = img[mask]
    m.plain = plain
    m.image = np.asarray(blend_mosaic(m.images, m.masks, out_dtype=np.uint8), np.uint8)
    return m


def _normal_z(face: Face) -> NDArray[np.float64]:
    """(N,) z component of the area-weighted vertex normals (not normalized: only its sign is
    used)."""
    v = np.asarray(face.vertices, np.float64)
    t = np.asarray(face.triangles, np.int64)
    n_z = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])[:, 2]
    out = np.zeros(len(v))
    for k in range(3):
        np.add.at(out, t[:, k], n_z)
    return out


def _uv_pixels(face: Face, m: Mosaic, force: str | None = None) -> NDArray[np.float64]:
    """(N, 2) mosaic pixel (col, row) of every vertex; ``force`` = "right"/"left" puts every
    vertex in that strip."""
    v = np.asarray(face.vertices, np.float64)
    p = face.projection
    height = m.image.shape[0]
    rows = np.clip(_rows_of(face, v[:, 1]), 0, height - 1)
    ri = np.round(rows).astype(np.int64)
    out = np.empty((len(v), 2))
    out[:, 1] = rows
    side_r = v[:, 0] < 0 if force is None else np.full(len(v), force == "right")
    zc = np.where(side_r, m.zc["right"][ri], m.zc["left"][ri])
    zb = np.where(side_r, m.zb["right"][ri], m.zb["left"][ri])
    t = np.clip((v[:, 2] - zb) / (zc - zb), 0.0, 1.0)
    col = np.where(side_r, t * m.w2, m.w2 + m.w1 + (1.0 - t) * m.w3)
    if force is None:
        between = (v[:, 0] >= m.x_eye["right"]) & (v[:, 0] <= m.x_eye["left"])
        front = between & (_normal_z(face) > 0)
        fcol = p.cols["front"] + p.scale * v[:, 0] - m.f1 + m.w2
        col = np.where(front, fcol, col)
    out[:, 0] = np.clip(col, 0, m.image.shape[1] - 1)
    return out


def _normalize(px: NDArray[np.float64], m: Mosaic) -> NDArray[np.float32]:
    h, w = m.image.shape[:2]
    return np.stack([(px[:, 0] + 0.5) / w, (px[:, 1] + 0.5) / h], axis=1).astype(np.float32)


def texture_face(face: Face) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """The texture mosaic of ``face`` and its per-vertex texture coordinates.

    Returns
    -------
    texture : (H, W, 3) uint8
        [right strip | front crop | left strip], blended (module docstring).
    uv : (N, 2) float32
        Per vertex, in [0, 1], origin top-left, v down.

    Raises
    ------
    InputError
        The eye corners fall outside a photo (:func:`build_mosaic`).
    """
    m = build_mosaic(face)
    return m.image, _normalize(_uv_pixels(face, m), m)


def apply_texture(face: Face) -> Face:
    """Give ``face`` its ``texture``, ``uv`` (3N, 2) and per-corner ``uv_triangles`` (module
    docstring; ``face.uv[:N]`` is the per-vertex uv) and return it; ``facers.render(face)``
    then draws it textured and ``face.export`` writes the texture."""
    m = build_mosaic(face)
    n = face.n_vertices
    uv = _normalize(_uv_pixels(face, m), m)
    uv_r = _normalize(_uv_pixels(face, m, "right"), m)
    uv_l = _normalize(_uv_pixels(face, m, "left"), m)
    t = np.asarray(face.triangles, np.int64)
    u = uv[t, 0]
    straddle = (u.max(axis=1) - u.min(axis=1)) > 0.5
    cx = np.asarray(face.vertices, np.float64)[t, 0].mean(axis=1)
    corners = t.copy()
    corners[straddle & (cx < 0)] += n
    corners[straddle & (cx >= 0)] += 2 * n
    face.texture = m.image
    face.uv = np.concatenate([uv, uv_r, uv_l])
    face.uv_triangles = corners
    return face
