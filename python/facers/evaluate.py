"""Novel-view evaluation: how a fitted head looks from a view no photo shows.

A fit sees the front and the two profiles; its head is seen most from in between. Studio sets
such as FRLL also have photos at about ±45° (``three_quarter_left``, ``three_quarter_right``),
taken with the profiles' camera at the profiles' distance. They are ground truth, never input:
this module renders the fitted, textured head as that camera would have seen it and compares.

Definitions
-----------
**Camera** (:func:`orbit_camera`). Orthographic (the studio's long lens is close to it), turned
by ``yaw`` degrees about the model's +y axis from the front towards +x, the subject's left
(``+45`` looks between the front and the left profile, the nose pointing to the image's left,
as ``three_quarter_left.jpg`` does), raised by ``pitch`` degrees (negative: from below), image
up = model +y at pitch 0 (:func:`orbit_rotation`; at yaw 90 it is the ``left`` view of
:func:`facers.render.view_rotation`). Its scale is the photo's pixels per model unit: for a
three-quarter photo the profiles' (same camera, same distance; :func:`photo_scale`). The fitted
face keeps the pose it was fitted in (pitched to the profiles', :func:`facers.customize`), so
the comparison adds no pitch. Nothing of the camera comes from the ground-truth photo.

**Alignment**: a translation by whole pixels, in two stages, nothing else fitted (the scale, yaw
and pitch stay as above, so a head of the wrong size or depth shows in every figure):

1. *Silhouette* (:func:`outline_candidates`): the render's face-side outline — the outline
   pixels, from the brows to a tenth of the head height below the chin, whose outward normal
   points to the side the nose points to (forehead, nose, lips, chin, the jaw's underside) —
   moved to where it lies closest to the photo's outline by an oriented, truncated chamfer
   distance, over every shift; the best :data:`OUTLINE_CANDIDATES` places at least
   :data:`CANDIDATE_SEPARATION` head heights apart are kept (those within
   :data:`CANDIDATE_COST` of the best). Only the face side: hair makes the photo's silhouette
   larger than a head that follows the skull, so every shift that hides the render inside the
   hair has the same IoU (its best shift put FRLL 001's face on her bun), and the whole
   outline's chamfer matches the crown to the hair's edge (on the profiles of FRLL 005, 022
   and 025, 8–46 % of the head height from where the fit itself puts the head; the face side
   within 2.2 %).
2. *Features* (:func:`refine_by_features`): within :data:`FEATURE_RADIUS` of the head height
   around each candidate, the shift at which the render's face (brows to chin) best
   correlates with the photo's after a band-pass (:func:`bandpass`: eyes, brows, nostrils,
   lips; not the light's gradients); the best correlation decides. The silhouette alone
   slides along a smooth outline and leaves the eyes apart, or matches a badly fitted face
   side to the neck; the window keeps the features from locking onto another part of the
   photo (found up to 22 % of the head height away without it, on FRLL 005).
   ``features=False`` skips the stage (the silhouette's best).

Tried on each FRLL face against its own profile photos, where the fit's own placement is the
answer (``benches/eval_novel_view.py --check-alignment``): see that script for the figures.

**Rows.** The head's rows run from the top of the image (in effect the higher of the two
silhouettes' tops, hair included) down to the *render's* chin (its ``chin`` landmark's row,
moved with it): without landmarks the photo's chin is unknown, and below it the photo shows the
neck and clothing, the render a cut neck. The face's rows run from the render's eye row (the
mean row of its four eye corners) to its chin. The head height that scales the outline is the
render's ``head_top`` to ``chin`` rows, as ``benches/eval_frll_fit.py`` scales the profile line.

**Metrics** (:class:`ViewComparison`); the photo's silhouette from
:func:`facers.fit.photos.segment_foreground`, refined to the pixel as the fit refines it
(:func:`photo_silhouette`), the render's from its depth map:

* ``iou`` (:func:`silhouette_iou`): |render ∩ photo| / |render ∪ photo| on the head's rows;
  ``iou_from_crown`` the same from the render's crown (its ``head_top`` row) down, which leaves
  out hair piled above the skull (a bun) but not hair beside or behind it.
* ``outline`` (:func:`far_side_outline`): on each of the face's rows, the outermost foreground
  column of each silhouette on the side the nose points to (the far cheek, the nose, the lips,
  the chin: the edge that depth errors move), their mean absolute difference over the rows
  where both have one, as a fraction of the head height (× 100 for %). ``outline_signed``:
  the mean signed difference (positive: the render reaches beyond the photo, towards the nose).
* ``ncc`` (:func:`appearance_ncc`): the zero-mean normalized cross-correlation of the grey
  levels (ITU-R 601 luma, not band-passed) of render and photo over the pixels inside both
  silhouettes, eroded by ``erode`` pixels (the outline's error is the silhouette's, not the
  texture's), on the face's rows. The render is lit by ``light``; for a :class:`facers.Face`,
  by :func:`facers.texture.photo_light` of the profile that shares the camera (unlit for a
  texture that keeps the photos' shading).

:func:`evaluate_three_quarter` puts these together for a textured :class:`facers.Face` and a
three-quarter photo; :func:`evaluate_view` for any mesh with landmarks (a ground-truth head, a
variant's fit) at any yaw, pitch and scale. ``benches/eval_novel_view.py`` runs it over a folder
of subjects and draws contact sheets (:func:`draw_outline`).

Example
-------
>>> import facers                                                      # doctest: +SKIP
>>> from facers.evaluate import evaluate_three_quarter                 # doctest: +SKIP
>>> face = facers.load("person.face")                                  # doctest: +SKIP
>>> photo = "frll50/005/three_quarter_left.jpg"                        # doctest: +SKIP
>>> cmp = evaluate_three_quarter(face, photo, "three_quarter_left")    # doctest: +SKIP
>>> round(cmp.iou, 3), round(100 * cmp.outline, 1), round(cmp.ncc, 3)  # doctest: +SKIP
(0.793, 0.9, 0.344)
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import minimum_filter

from ._validate import as_finite, as_image, as_positive
from .errors import InputError, ShapeError
from .fit.photos import load_photo, refine_mask, segment_foreground
from .render import Camera, Light, render

__all__ = [
    "CANDIDATE_COST",
    "CANDIDATE_SEPARATION",
    "CHAMFER_TRUNCATION",
    "FEATURE_RADIUS",
    "NCC_ERODE",
    "OUTLINE_CANDIDATES",
    "SILHOUETTE_OPENING",
    "THREE_QUARTER_VIEWS",
    "THREE_QUARTER_YAW",
    "NovelRender",
    "ViewComparison",
    "align_outline",
    "appearance_ncc",
    "bandpass",
    "draw_outline",
    "evaluate_three_quarter",
    "evaluate_view",
    "far_side_outline",
    "grey",
    "mask_outline",
    "orbit_camera",
    "orbit_rotation",
    "outline_candidates",
    "outline_columns",
    "photo_scale",
    "photo_silhouette",
    "refine_by_features",
    "render_novel",
    "silhouette_iou",
    "synthetic_photo",
]

#: The three-quarter photos' yaw, degrees (FRLL: "about 45°").
THREE_QUARTER_YAW = 45.0

#: A three-quarter view's name → (the sign of its yaw, the profile photo that shares its
#: camera). ``three_quarter_left``: between the front and the subject's left (+x), the nose
#: pointing to the image's left, as in the ``left`` profile.
THREE_QUARTER_VIEWS: Mapping[str, tuple[int, str]] = {
    "three_quarter_left": (1, "left"),
    "three_quarter_right": (-1, "right"),
}

#: Pixels the common silhouette is eroded by for the appearance NCC (as
#: :func:`facers.texture.faithfulness` erodes its region).
NCC_ERODE = 3

#: The silhouette stage's truncation of outline distances (:func:`align_outline`), a fraction
#: of the head height.
CHAMFER_TRUNCATION = 0.05

#: The silhouette stage's candidates the feature stage chooses among: how many, how far apart
#: at least (a fraction of the head height), and how much worse than the best their outline
#: distance may be (a fraction of the truncation). Measured: the best outline put FRLL 105's
#: and 045's right views on the neck or above the head, 0.04 worse the head's place (where the
#: features correlate 0.22 and 0.15 against 0.07 and 0.10); a synthetic fit seen at the wrong
#: yaw sign had a candidate 0.29 worse whose features happened to correlate best.
OUTLINE_CANDIDATES = 3
CANDIDATE_SEPARATION = 0.2
CANDIDATE_COST = 0.2

#: How far the feature stage may move the render from the silhouette stage's shift
#: (:func:`refine_by_features`), a fraction of the head height.
FEATURE_RADIUS = 0.1

#: The band-pass of the feature stage (:func:`bandpass`): Gaussian σ of its fine and its coarse
#: scale, fractions of the head height (about 2 and 13 pixels on FRLL's 650-pixel heads).
BANDPASS_SIGMAS = (0.003, 0.02)

#: The radius of the disk that opens :func:`photo_silhouette`'s mask, a fraction of the
#: image's longer side (3 pixels at 1350²): wider than a hair strand, far narrower than an ear.
SILHOUETTE_OPENING = 0.0025

#: Free pixels around the mesh in :func:`render_novel`'s image.
_MARGIN_PX = 4

#: The render's background (dark: no photo's backdrop looks like it).
_BACKGROUND = (24, 24, 28)

#: Outline directions (bins of the outward normal's angle) the silhouette stage tells apart;
#: a photo outline pixel serves render pixels :data:`_BIN_REACH` bins either side of its own
#: (normals within ±67.5°); the coarse search's grid step in pixels.
_BINS = 8
_BIN_REACH = 1
_COARSE = 2

_EYES = ("eye_inner_L", "eye_outer_L", "eye_inner_R", "eye_outer_R")
_BROWS = ("brow_inner_L", "brow_outer_L", "brow_inner_R", "brow_outer_R")

BoolImage = NDArray[np.bool_]


# --------------------------------------------------------------------------------------------
# Camera


def orbit_rotation(yaw: float, pitch: float = 0.0) -> NDArray[np.float64]:
    """The world→camera rotation (3, 3) float64 of a camera orbiting the head.

    Parameters
    ----------
    yaw : float
        Degrees about +y from the front (+z) towards +x, the subject's left: 0 is the front
        view, 90 the ``left`` profile (nose to the image's left), −45 between the front and
        the right profile.
    pitch : float, default 0
        The camera's elevation in degrees: positive above the head looking down, negative
        below it looking up (−20: "from slightly below"). Within (−90, 90).

    Rows are the camera's x (right), y (down) and z (forward) axes in model coordinates
    (OpenCV's camera frame, as :class:`facers.Camera`); at pitch 0 image up is model +y and the
    rotation equals :func:`facers.render.view_rotation` of the named views.
    """
    a = math.radians(as_finite(yaw, "yaw"))
    p = math.radians(as_finite(pitch, "pitch"))
    if not abs(p) < math.pi / 2:
        raise InputError(f"pitch: must lie in (-90, 90) degrees, got {pitch}")
    position = np.array([math.sin(a) * math.cos(p), math.sin(p), math.cos(a) * math.cos(p)])
    forward = -position
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rot = np.stack([right, down, forward])
    rot[np.abs(rot) < 1e-15] = 0.0
    return rot


def orbit_camera(
    vertices: Any, yaw: float, pitch: float = 0.0, *, scale: float, margin: int = _MARGIN_PX
) -> Camera:
    """An orthographic :func:`orbit_rotation` camera at ``scale`` pixels per model unit whose
    image just holds ``vertices`` (n, 3), with ``margin`` free pixels around their projection.

    Moving its principal point by whole pixels moves the render by whole pixels, so a render
    through it can be shifted onto a photo exactly (:class:`ViewComparison`'s ``camera``).
    """
    v = np.asarray(vertices, np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ShapeError(f"vertices: expected shape (N, 3), got {v.shape}")
    f = as_positive(scale, "scale")
    rot = orbit_rotation(yaw, pitch)
    q = v @ rot.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    width, height = (math.ceil(float(e)) + 2 * margin + 1 for e in (hi[:2] - lo[:2]) * f)
    principal = margin - f * lo[:2]
    translation = np.array([0.0, 0.0, 1.0 - lo[2]])  # every depth ≥ 1
    return Camera(rot, translation, f, principal, width, height, "orthographic")


def photo_scale(face: Any, views: tuple[str, ...] = ("left", "right")) -> float:
    """Pixels per model unit of a fitted face in its **original** photos ``views``, averaged.

    A :class:`facers.Face`'s normalized photos share ``face.projection.scale``; each original
    photo was scaled by ``face.projection.transforms[view].scale`` into them. The default, the
    two profiles' mean, is the scale of three-quarter photos taken with the profiles' camera at
    their distance; the mean, because normalization measures each profile on its own (on FRLL
    the two differ by up to a few per cent).
    """
    proj = getattr(face, "projection", None)
    if proj is None or not hasattr(proj, "transforms"):
        raise InputError("face: expected a fitted facers.Face (with .projection)")
    if not views:
        raise InputError("views: expected at least one view")
    try:
        scales = [proj.scale / proj.transforms[v].scale for v in views]
    except KeyError as exc:
        raise InputError(f"views: the face has no photo {exc.args[0]!r}") from None
    return float(np.mean(scales))


# --------------------------------------------------------------------------------------------
# Rendering


@dataclass(frozen=True, eq=False)
class NovelRender:
    """A mesh rendered by :func:`render_novel`.

    Attributes
    ----------
    image : (h, w, 3) uint8
        The render (a dark background where ``mask`` is False).
    mask : (h, w) bool
        The pixels the surface covers.
    camera : Camera
        The camera that drew it (:func:`orbit_camera`).
    rows : dict str → float
        Image rows of ``head_top``, ``brow`` (the mean of the four brow landmarks), ``eye`` (of
        the four eye corners) and ``chin``.
    nose_side : int
        −1 when the nose points to the image's left (yaw > 0), +1 to its right.
    """

    image: NDArray[np.uint8]
    mask: BoolImage
    camera: Camera
    rows: Mapping[str, float]
    nose_side: int

    @property
    def head_height(self) -> float:
        """Pixels from the ``head_top`` row to the ``chin`` row."""
        return self.rows["chin"] - self.rows["head_top"]


def _landmark_ids(mesh: Any) -> dict[str, int]:
    lm = getattr(mesh, "landmarks", None)
    need = ("head_top", "chin", *_EYES, *_BROWS)
    if not isinstance(lm, Mapping) or any(k not in lm for k in need):
        raise InputError(
            "mesh: expected a head with landmarks (a facers.Face or Head) naming " + ", ".join(need)
        )
    return {k: int(lm[k]) for k in need}


def render_novel(
    mesh: Any, yaw: float, pitch: float = 0.0, *, scale: float, light: Light | None = None
) -> NovelRender:
    """Render ``mesh`` — a Face or Head: ``.vertices``, ``.triangles``, ``.landmarks`` and, if
    textured, ``.texture``, ``.uv``, ``.uv_triangles`` — through :func:`orbit_camera`.

    ``light`` defaults to :meth:`facers.Light.unlit` (the texture as it is). Both sides of every
    triangle are drawn, so the silhouette has no holes where an open mesh (the neck's cut)
    shows its inside.
    """
    ids = _landmark_ids(mesh)
    v = np.asarray(mesh.vertices, np.float64)
    yaw_f = as_finite(yaw, "yaw")
    cam = orbit_camera(v, yaw_f, pitch, scale=scale)
    img, depth = render(
        mesh, camera=cam, light=Light.unlit() if light is None else light,
        background=_BACKGROUND, return_depth=True,
    )  # fmt: skip
    px = cam.project(v[list(ids.values())])
    row = dict(zip(ids, px[:, 1], strict=True))
    rows = {
        "head_top": float(row["head_top"]),
        "brow": float(np.mean([row[k] for k in _BROWS])),
        "eye": float(np.mean([row[k] for k in _EYES])),
        "chin": float(row["chin"]),
    }
    side = -1 if math.sin(math.radians(yaw_f)) > 0 else 1
    return NovelRender(img, np.isfinite(depth), cam, rows, side)


# --------------------------------------------------------------------------------------------
# Metrics on masks and images


def _mask(value: Any, name: str) -> BoolImage:
    arr = np.asarray(value)
    if arr.ndim != 2 or arr.size == 0:
        raise ShapeError(f"{name}: expected a non-empty (H, W) mask, got shape {arr.shape}")
    if arr.dtype != np.bool_:
        if arr.dtype.kind not in "biu":
            raise InputError(f"{name}: expected a boolean mask, got dtype {arr.dtype}")
        arr = arr != 0
    return arr


def _pair(a: Any, b: Any, names: tuple[str, str]) -> tuple[BoolImage, BoolImage]:
    ma, mb = _mask(a, names[0]), _mask(b, names[1])
    if ma.shape != mb.shape:
        raise ShapeError(f"{names[1]}: shape {mb.shape} differs from {names[0]}'s {ma.shape}")
    return ma, mb


def _row_range(rows: tuple[float, float], height: int) -> tuple[int, int]:
    """Image rows ``(first, last)`` (inclusive, rounded) as a clipped half-open range."""
    try:
        r0, r1 = (float(r) for r in rows)
    except (TypeError, ValueError):
        raise InputError(f"rows: expected (first, last), got {rows!r}") from None
    if not (math.isfinite(r0) and math.isfinite(r1)) or r1 < r0:
        raise InputError(f"rows: expected finite rows with first ≤ last, got {rows!r}")
    return min(max(round(r0), 0), height), min(max(round(r1) + 1, 0), height)


def _side(side: Any) -> int:
    if side not in (-1, 1) or isinstance(side, bool):
        raise InputError(f"side: expected -1 (image left) or +1 (image right), got {side!r}")
    return int(side)


def silhouette_iou(render_mask: Any, photo_mask: Any, rows: tuple[float, float]) -> float:
    """|A ∩ B| / |A ∪ B| of two (H, W) masks on the image rows ``rows = (first, last)``
    (inclusive, rounded). 0 when both are empty there."""
    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    lo, hi = _row_range(rows, a.shape[0])
    a, b = a[lo:hi], b[lo:hi]
    union = int(np.count_nonzero(a | b))
    return int(np.count_nonzero(a & b)) / union if union else 0.0


def outline_columns(mask: Any, rows: tuple[float, float], side: int) -> NDArray[np.float64]:
    """Per row of ``rows = (first, last)`` (inclusive): the outermost foreground column of
    ``mask`` towards ``side`` (−1: the leftmost, +1: the rightmost); NaN on empty rows."""
    m = _mask(mask, "mask")
    s = _side(side)
    lo, hi = _row_range(rows, m.shape[0])
    band = m[lo:hi]
    if s < 0:
        col = np.argmax(band, axis=1).astype(np.float64)
    else:
        col = (band.shape[1] - 1 - np.argmax(band[:, ::-1], axis=1)).astype(np.float64)
    col[~band.any(axis=1)] = np.nan
    out: NDArray[np.float64] = col
    return out


def far_side_outline(
    render_mask: Any, photo_mask: Any, rows: tuple[float, float], side: int
) -> tuple[float, float]:
    """The two silhouettes' edges towards ``side`` (the nose's: −1 image left) compared row by
    row over ``rows``: (mean |render − photo|, mean signed difference) in pixels over the rows
    where both masks have foreground; (nan, nan) where there are none.

    A positive signed value means the render reaches beyond the photo, towards ``side``."""
    a, b = _pair(render_mask, photo_mask, ("render_mask", "photo_mask"))
    s = _side(side)
    ca, cb = outline_columns(a, rows, s), outline_columns(b, rows, s)
    ok = np.isfinite(ca) & np.isfinite(cb)
    if not ok.any():
        return math.nan, math.nan
    d = (ca[ok] - cb[ok]) * s
    return float(np.mean(np.abs(d))), float(np.mean(d))


def grey(image: Any) -> NDArray[np.float64]:
    """(H, W) float64 luma (ITU-R 601: 0.299 R + 0.587 G + 0.114 B) of an (H, W, 3) uint8
    image; a one-channel image as it is."""
    img = as_image(image, "image", channels=(1, 3))
    if img.shape[2] == 1:
        return img[:, :, 0].astype(np.float64)
    return np.asarray(img.astype(np.float64) @ np.array([0.299, 0.587, 0.114]), np.float64)


def _erode(mask: BoolImage, pixels: int) -> BoolImage:
    if pixels <= 0:
        return mask
    k = np.ones((2 * pixels + 1, 2 * pixels + 1), np.uint8)
    out: BoolImage = cv2.erode(mask.astype(np.uint8), k, borderValue=0).astype(bool)
    return out


def appearance_ncc(
    render_image: Any,
    photo_image: Any,
    inside: Any,
    rows: tuple[float, float],
    *,
    erode: int = NCC_ERODE,
) -> float:
    """Zero-mean normalized cross-correlation of the two images' grey levels (:func:`grey`)
    over the pixels of ``inside`` (H, W), eroded by ``erode`` pixels, on ``rows``
    (inclusive). In [−1, 1]: 1 for grey levels related by a positive gain and an offset; NaN
    when fewer than 2 pixels remain or one image is flat there."""
    a = as_image(render_image, "render_image", channels=(1, 3))
    b = as_image(photo_image, "photo_image", channels=(1, 3))
    if a.shape[:2] != b.shape[:2]:
        raise ShapeError(f"photo_image: shape {b.shape} differs from render_image's {a.shape}")
    m = _mask(inside, "inside")
    if m.shape != a.shape[:2]:
        raise ShapeError(f"inside: shape {m.shape} differs from the images' {a.shape[:2]}")
    if isinstance(erode, bool) or not isinstance(erode, (int, np.integer)) or erode < 0:
        raise InputError(f"erode: expected an integer ≥ 0, got {erode!r}")
    lo, hi = _row_range(rows, a.shape[0])
    # erode the band (with a margin: as the whole mask's erosion there)
    e = int(erode)
    ma = max(lo - e, 0)
    m = _erode(m[ma : hi + e], e)[lo - ma : lo - ma + (hi - lo)]
    if np.count_nonzero(m) < 2:
        return math.nan
    x, y = grey(a[lo:hi][m][:, None]).ravel(), grey(b[lo:hi][m][:, None]).ravel()
    x = x - x.mean()
    y = y - y.mean()
    den = math.sqrt(float(np.dot(x, x)) * float(np.dot(y, y)))
    return float(np.dot(x, y)) / den if den > 0 else math.nan


def bandpass(
    image: Any,
    head_height: float,
    *,
    mask: Any = None,
    sigmas: tuple[float, float] = BANDPASS_SIGMAS,
) -> NDArray[np.float32]:
    """(H, W) float32 band-pass of an image's grey levels: the difference of two Gaussian
    blurs, σ = ``sigmas`` × ``head_height`` pixels. With ``mask``, both blurs are normalized
    convolutions over the mask's pixels (the background outside it plays no part)."""
    g = grey(image).astype(np.float32)
    h = as_positive(head_height, "head_height")
    fine, coarse = (max(0.5, s * h) for s in sigmas)
    if mask is None:
        return np.asarray(
            cv2.GaussianBlur(g, (0, 0), fine) - cv2.GaussianBlur(g, (0, 0), coarse), np.float32
        )
    m = _mask(mask, "mask").astype(np.float32)
    if m.shape != g.shape:
        raise ShapeError(f"mask: shape {m.shape} differs from the image's {g.shape}")
    gm = g * m

    def blur(s: float) -> NDArray[np.float32]:
        num = cv2.GaussianBlur(gm, (0, 0), s)
        den = cv2.GaussianBlur(m, (0, 0), s)
        return np.asarray(num / np.maximum(den, 1e-3), np.float32)

    return np.asarray((blur(fine) - blur(coarse)) * m, np.float32)


# --------------------------------------------------------------------------------------------
# Alignment


def mask_outline(mask: Any, *, image_border: bool = False) -> BoolImage:
    """The boundary pixels of ``mask`` (H, W): foreground pixels with a background
    4-neighbour. Pixels on the image's border count only with ``image_border`` (a photo's
    silhouette leaves the image at the shoulders: that is no outline)."""
    m = _mask(mask, "mask").astype(np.uint8)
    k = np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)
    inner = cv2.erode(m, k, borderValue=0 if image_border else 1)
    out: BoolImage = (m > 0) & (inner == 0)
    return out


def _outline_bins(mask: BoolImage, edges: BoolImage) -> NDArray[np.int64]:
    """The direction bin (0 … 7: the outward normal's angle in steps of 45°, 0 = image right,
    2 = image down) of every pixel of ``edges`` (−1 elsewhere), from the smoothed mask."""
    m = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    gx = cv2.Sobel(m, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(m, cv2.CV_32F, 0, 1, ksize=3)
    angle = np.arctan2(-gy, -gx)  # outward: down the mask's gradient
    bins = np.round(angle / (2 * np.pi / _BINS)).astype(np.int64) % _BINS
    out = np.full(mask.shape, -1, np.int64)
    out[edges] = bins[edges]
    return out


def _photo_edges(photo_mask: BoolImage) -> list[BoolImage]:
    """Per direction bin: the photo's outline pixels whose direction lies within
    :data:`_BIN_REACH` bins of it (those a render outline pixel of that bin may match)."""
    edges = mask_outline(photo_mask)
    bins = _outline_bins(photo_mask, edges)
    return [
        np.isin(bins, [(b + k) % _BINS for k in range(-_BIN_REACH, _BIN_REACH + 1)])
        for b in range(_BINS)
    ]


def _distances(edges: BoolImage, tau: float, step: int = 1) -> NDArray[np.float32]:
    """Distance (pixels, truncated at ``tau``) to the nearest pixel of ``edges``; with
    ``step`` > 1 on a grid of that step (an edge anywhere in a cell marks the cell), in full
    pixels, within a cell's size of the exact distance."""
    if step > 1:
        h, w = (edges.shape[0] // step) * step, (edges.shape[1] // step) * step
        cells = np.zeros((h // step, w // step), bool)
        for i in range(step):
            for j in range(step):
                cells |= edges[i:h:step, j:w:step]
        edges = cells
    if not edges.any():
        return np.full(edges.shape, np.float32(tau))
    d = cv2.distanceTransform((~edges).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_5)
    out: NDArray[np.float32] = np.minimum(np.asarray(d, np.float32) * step, np.float32(tau))
    return out


def outline_candidates(
    render_mask: Any,
    photo_mask: Any,
    rows: tuple[float, float],
    *,
    truncation: float,
    side: int | None = None,
    count: int = 1,
    separation: float = 0.0,
) -> list[tuple[tuple[int, int], float]]:
    """The silhouette stage of the alignment: the ``count`` best integer shifts ``(dx, dy)``
    — each the best within ``separation`` pixels of itself — that put ``render_mask`` (h, w;
    its pixel (0, 0) at the photo's (dx, dy)) where its outline lies closest to
    ``photo_mask``'s (H, W), with that closeness in pixels, best first.

    An oriented, truncated chamfer distance: each of the render's outline pixels on its rows
    ``rows = (first, last)`` — with ``side``, only those whose outward normal points that way
    (x component ≥ 0.3 towards it) — at its distance to the nearest photo outline pixel that
    faces the same way (outward normals within ±67.5°: a face's profile never matches the
    hair's back edge, which curves alike but faces the other way), truncated at
    ``truncation`` pixels, averaged. Every shift at which the two overlap is tried on a
    2-pixel grid (distances from a 2-pixel grid, one correlation per direction, by DFT:
    :func:`cv2.matchTemplate`), then every shift within 4 pixels of each candidate exactly.
    """
    a = _mask(render_mask, "render_mask")
    b = _mask(photo_mask, "photo_mask")
    tau = as_positive(truncation, "truncation")
    if isinstance(count, bool) or not isinstance(count, (int, np.integer)) or count < 1:
        raise InputError(f"count: expected an integer ≥ 1, got {count!r}")
    lo, hi = _row_range(rows, a.shape[0])
    edges = mask_outline(a, image_border=True)
    edges[:lo] = False
    edges[hi:] = False
    bins = _outline_bins(a, edges)
    if side is not None:
        s = _side(side)
        edges &= np.cos(bins * (2 * np.pi / _BINS)) * s >= 0.3
    if not edges.any() or not b.any():
        raise InputError("render_mask, photo_mask: no outline to align on those rows")
    photo_edges = _photo_edges(b)
    rr, cc = np.nonzero(edges)
    eb = bins[rr, cc]
    used = [int(bi) for bi in np.unique(eb)]
    top, left = int(rr.min()), int(cc.min())
    k = _COARSE
    th = (int(rr.max()) - top) // k + 1
    tw = (int(cc.max()) - left) // k + 1
    total: NDArray[np.float32] | None = None
    for bi in used:
        sel = eb == bi
        tpl = np.zeros((th, tw), np.float32)
        np.add.at(tpl, ((rr[sel] - top) // k, (cc[sel] - left) // k), 1.0)
        coarse = _distances(photo_edges[bi], tau, k)
        padded = np.full((coarse.shape[0] + 2 * th, coarse.shape[1] + 2 * tw), np.float32(tau))
        padded[th : th + coarse.shape[0], tw : tw + coarse.shape[1]] = coarse
        part = np.asarray(cv2.matchTemplate(padded, tpl, cv2.TM_CCORR), np.float32)
        total = part if total is None else np.asarray(total + part, np.float32)
    assert total is not None  # edges is not empty
    # placement (i, j): the template's (0, 0) on the coarse photo pixel (j - tw, i - th);
    # candidates: the lowest costs that are the lowest within the separation around them
    size = max(1, 2 * round(float(separation) / (2 * k)) + 1)
    lowest = minimum_filter(total, size=size, mode="nearest")
    ii, jj = np.nonzero(total <= lowest)
    order = np.argsort(total[ii, jj], kind="stable")[:count]
    out = [
        _exact_shift(rr, cc, eb, used, photo_edges, tau,
                     (int(jj[o]) - tw) * k - left, (int(ii[o]) - th) * k - top)
        for o in order
    ]  # fmt: skip
    return sorted(out, key=lambda t: t[1])


def _exact_shift(
    rr: NDArray[np.intp], cc: NDArray[np.intp], eb: NDArray[np.int64], used: list[int],
    photo_edges: list[BoolImage], tau: float, dx0: int, dy0: int,
) -> tuple[tuple[int, int], float]:  # fmt: skip
    """The best shift within 4 pixels of (dx0, dy0), by full-resolution distances in the part
    of the photo those shifts reach (with every edge pixel within ``tau`` of it)."""
    reach = 2 * _COARSE
    h, w = photo_edges[0].shape
    pad = reach + math.ceil(tau) + 1
    y0, y1 = max(0, int(rr.min()) + dy0 - pad), min(h, int(rr.max()) + dy0 + pad + 1)
    x0, x1 = max(0, int(cc.min()) + dx0 - pad), min(w, int(cc.max()) + dx0 + pad + 1)
    if y0 >= y1 or x0 >= x1:  # the placement lies outside the photo: nothing near it
        return (dx0, dy0), tau
    near = {bi: _distances(photo_edges[bi][y0:y1, x0:x1], tau) for bi in used}
    best = (math.inf, dx0, dy0)
    for dy in range(dy0 - reach, dy0 + reach + 1):
        for dx in range(dx0 - reach, dx0 + reach + 1):
            r, c = rr + dy - y0, cc + dx - x0
            inside = (r >= 0) & (r < y1 - y0) & (c >= 0) & (c < x1 - x0)
            vals = np.full(len(rr), tau)
            for bi in used:
                sel = inside & (eb == bi)
                vals[sel] = near[bi][r[sel], c[sel]]
            val = float(vals.mean())
            if val < best[0]:
                best = (val, dx, dy)
    return (best[1], best[2]), best[0]


def align_outline(
    render_mask: Any,
    photo_mask: Any,
    rows: tuple[float, float],
    *,
    truncation: float,
    side: int | None = None,
) -> tuple[tuple[int, int], float]:
    """The best shift of :func:`outline_candidates` and its closeness in pixels."""
    return outline_candidates(render_mask, photo_mask, rows, truncation=truncation, side=side)[0]


def refine_by_features(
    render_image: Any,
    region: Any,
    photo: Any,
    start: tuple[int, int],
    radius: int,
    head_height: float,
) -> tuple[tuple[int, int], float]:
    """The feature stage of the alignment: the shift within ``radius`` pixels (each way) of
    ``start`` at which the render's band-passed grey levels (:func:`bandpass`) inside
    ``region`` (h, w) correlate best with the photo's, and that correlation (zero-mean,
    normalized over ``region``; :func:`cv2.matchTemplate`'s ``TM_CCOEFF_NORMED``). ``start``
    itself where nothing can be compared (a region outside the photo, or flat)."""
    reg = _mask(region, "region")
    img = as_image(render_image, "render_image", channels=(3,))
    ph = as_image(photo, "photo", channels=(3,))
    if reg.shape != img.shape[:2]:
        raise ShapeError(f"region: shape {reg.shape} differs from render_image's")
    if not reg.any():
        return (int(start[0]), int(start[1])), math.nan
    rr, cc = np.nonzero(reg)
    r0, r1, c0, c1 = int(rr.min()), int(rr.max()) + 1, int(cc.min()), int(cc.max()) + 1
    tpl = bandpass(img, head_height, mask=reg)[r0:r1, c0:c1]
    tmask = reg[r0:r1, c0:c1].astype(np.float32)
    rad = max(0, int(radius))
    # the photo's window: every placement of the template's top-left within the radius
    x0, y0 = int(start[0]) + c0 - rad, int(start[1]) + r0 - rad
    th, tw = tpl.shape
    win = np.zeros((th + 2 * rad, tw + 2 * rad), np.float32)
    h, w = ph.shape[:2]
    ys, xs = max(y0, 0), max(x0, 0)
    ye, xe = min(y0 + win.shape[0], h), min(x0 + win.shape[1], w)
    if ys >= ye or xs >= xe:
        return (int(start[0]), int(start[1])), math.nan
    # band-passed where it is needed (with room for the blurs: as the whole photo's there)
    m = math.ceil(4 * BANDPASS_SIGMAS[1] * as_positive(head_height, "head_height"))
    ya, xa = max(ys - m, 0), max(xs - m, 0)
    bp = bandpass(ph[ya : min(ye + m, h), xa : min(xe + m, w)], head_height)
    win[ys - y0 : ye - y0, xs - x0 : xe - x0] = bp[ys - ya : ye - ya, xs - xa : xe - xa]
    score = cv2.matchTemplate(win, tpl, cv2.TM_CCOEFF_NORMED, mask=tmask)
    score[~np.isfinite(score)] = -np.inf
    if not np.isfinite(score).any():
        return (int(start[0]), int(start[1])), math.nan
    i, j = np.unravel_index(int(np.argmax(score)), score.shape)
    return (int(start[0]) + int(j) - rad, int(start[1]) + int(i) - rad), float(score[i, j])


def _place(src: NDArray[Any], shape: tuple[int, ...], dx: int, dy: int, fill: Any) -> Any:
    """``src`` pasted with its (0, 0) at (dx, dy) into a new array of ``shape`` (clipped)."""
    out = np.empty(shape, src.dtype)
    out[...] = fill
    h, w = shape[:2]
    r0, r1 = max(dy, 0), min(dy + src.shape[0], h)
    c0, c1 = max(dx, 0), min(dx + src.shape[1], w)
    if r0 < r1 and c0 < c1:
        out[r0:r1, c0:c1] = src[r0 - dy : r1 - dy, c0 - dx : c1 - dx]
    return out


# --------------------------------------------------------------------------------------------
# One view


@dataclass(frozen=True, eq=False)
class ViewComparison:
    """A render compared with a photo of its view (module docstring: the definitions).

    Attributes
    ----------
    iou : float
        Silhouette IoU on the head's rows.
    iou_from_crown : float
        The same on the rows from the render's ``head_top`` (the fitted crown) to its chin: hair
        above the crown (a bun) plays no part.
    outline : float
        Mean far-side outline distance on the face's rows, a fraction of ``head_height``.
    outline_signed : float
        Its signed mean (positive: the render reaches beyond the photo, towards the nose).
    ncc : float
        Appearance NCC inside both silhouettes on the face's rows.
    shift : (int, int)
        The alignment's (dx, dy): where the render's image (:func:`render_novel`) has its
        pixel (0, 0) on the photo.
    outline_shift : (int, int)
        The silhouette stage's shift (equal to ``shift`` without the feature stage).
    feature_score : float
        The feature stage's correlation at ``shift`` (NaN without it).
    rows : dict str → int
        Photo rows: ``top`` (the higher silhouette's top), ``eye``, ``chin``.
    head_height : float
        Pixels from the render's ``head_top`` to its ``chin`` landmark.
    image : (H, W, 3) uint8
        The render moved onto the photo's frame (the photo's size).
    render_mask, photo_mask : (H, W) bool
        The silhouettes in the photo's frame.
    camera : Camera
        The render's camera moved by ``shift``, in the photo's frame and size: it draws
        ``image`` again (to float rounding); use it to render more of the head as the photo
        shows it.
    """

    iou: float
    iou_from_crown: float
    outline: float
    outline_signed: float
    ncc: float
    shift: tuple[int, int]
    outline_shift: tuple[int, int]
    feature_score: float
    rows: Mapping[str, int]
    head_height: float
    image: NDArray[np.uint8]
    render_mask: BoolImage
    photo_mask: BoolImage
    camera: Camera

    @property
    def feature_offset(self) -> float:
        """How far the feature stage moved the render, a fraction of the head height: large
        where the features sit elsewhere than the silhouette puts them."""
        d = np.subtract(self.shift, self.outline_shift)
        return float(np.hypot(d[0], d[1])) / self.head_height

    def to_json(self) -> dict[str, Any]:
        """The figures (no arrays), JSON-serializable; NaN becomes None."""

        def num(x: float) -> float | None:
            return round(x, 6) if math.isfinite(x) else None

        return {
            "iou": num(self.iou),
            "iou_from_crown": num(self.iou_from_crown),
            "outline": num(self.outline),
            "outline_signed": num(self.outline_signed),
            "ncc": num(self.ncc),
            "shift": list(self.shift),
            "outline_shift": list(self.outline_shift),
            "feature_score": num(self.feature_score),
            "feature_offset": num(self.feature_offset),
            "rows": dict(self.rows),
            "head_height_px": round(self.head_height, 2),
        }


def photo_silhouette(photo: Any) -> BoolImage:
    """A photo's silhouette (H, W) bool on its plain backdrop, as the evaluation compares it.

    :func:`facers.fit.photos.segment_foreground`, whose mask is a few pixels too wide (it works
    at a reduced scale and smooths), is made exact to a pixel along its outline by the fit's
    own refinement (each edge pixel to the nearer of the local subject and backdrop colours),
    then opened by a disk of :data:`SILHOUETTE_OPENING` of the image's side and reduced to its
    largest part: the refinement brings back single hair strands, whose edges (every way at
    once) would pull the outline alignment into the hair. Measured on a synthetic subject's
    three-quarter views against its own ground truth: IoU 0.977 with the plain mask, 0.999
    with this one.
    """
    img = _load_photo(photo)
    m = np.asarray(refine_mask(img, segment_foreground(img)), np.uint8)
    r = max(1, round(SILHOUETTE_OPENING * max(m.shape)))
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
    m = np.asarray(cv2.morphologyEx(m, cv2.MORPH_OPEN, disk), np.uint8)
    n, lab, stats, _ = cv2.connectedComponentsWithStats(m, connectivity=4)
    if n <= 1:
        return np.zeros(m.shape, bool)
    big = 1 + int(np.argmax(stats[1:, cv2.CC_STAT_AREA]))
    out: BoolImage = lab == big
    return out


def _load_photo(photo: Any) -> NDArray[np.uint8]:
    if isinstance(photo, (str, os.PathLike)):
        return load_photo(photo)
    return as_image(photo, "photo", channels=(3,))


def evaluate_view(
    mesh: Any,
    photo: Any,
    yaw: float,
    *,
    scale: float,
    pitch: float = 0.0,
    photo_mask: Any = None,
    light: Light | None = None,
    features: bool = True,
    erode: int = NCC_ERODE,
) -> ViewComparison:
    """Render ``mesh`` at ``yaw``, ``pitch`` and ``scale`` (:func:`render_novel`), align it to
    ``photo`` by a translation (:func:`align_outline`, then :func:`refine_by_features`) and
    measure it (module docstring).

    Parameters
    ----------
    mesh : Face or Head
        With ``.landmarks`` (``head_top``, ``chin``, the eye corners, the brows) and, for a
        meaningful NCC, a texture.
    photo : path or (H, W, 3) uint8
        The photo of that view (original pixels).
    yaw, pitch : float
        Degrees (:func:`orbit_rotation`); ``yaw`` must not be 0 or 180 (the far side is the
        one the nose points to).
    scale : float
        The photo's pixels per model unit (:func:`photo_scale`).
    photo_mask : (H, W) bool, optional
        The photo's silhouette; default :func:`photo_silhouette`.
    light : Light, optional
        The render's light (default unlit).
    features : bool, default True
        Refine the silhouette's shift by the features (:func:`refine_by_features`).
    erode : int
        Erosion of the common silhouette for the NCC, pixels.

    Raises
    ------
    InputError
        A yaw with no far side, a mesh without the landmarks, a photo with no silhouette
        (:class:`facers.fit.photos.NoFaceError`).
    """
    img = _load_photo(photo)
    if abs(math.sin(math.radians(as_finite(yaw, "yaw")))) < 1e-9:
        raise InputError(f"yaw: {yaw} has no far side (the nose points at the camera or away)")
    if photo_mask is None:
        pm = photo_silhouette(img)
    else:
        pm = _mask(photo_mask, "photo_mask")
        if pm.shape != img.shape[:2]:
            raise ShapeError(f"photo_mask: shape {pm.shape} differs from the photo's")
    nr = render_novel(mesh, yaw, pitch, scale=scale, light=light)
    hh = nr.head_height
    if not hh > 0:
        raise InputError("mesh: its chin is not below its head top in this view")
    rows = nr.rows
    # the silhouette's best few, each refined by the features; the features choose among them
    # (a fitted face side far from the person's can match the neck's outline best: FRLL 069
    # and 105, right views)
    cands = outline_candidates(
        nr.mask, pm, (rows["brow"], rows["chin"] + 0.1 * hh),
        truncation=CHAMFER_TRUNCATION * hh, side=nr.nose_side,
        count=OUTLINE_CANDIDATES if features else 1, separation=CANDIDATE_SEPARATION * hh,
    )  # fmt: skip
    start, shift, best = cands[0][0], cands[0][0], -math.inf
    if features:
        region = nr.mask.copy()
        lo, hi = _row_range((rows["brow"] - 0.05 * hh, rows["chin"]), region.shape[0])
        region[:lo] = False
        region[hi:] = False
        region = _erode(region, max(1, round(0.01 * hh)))
        worst = cands[0][1] + CANDIDATE_COST * CHAMFER_TRUNCATION * hh
        for cand, cost in cands:
            if cost > worst:
                continue
            got, sc = refine_by_features(
                nr.image, region, img, cand, round(FEATURE_RADIUS * hh), hh
            )
            if math.isfinite(sc) and sc > best:
                start, shift, best = cand, got, sc
    score = best if math.isfinite(best) else math.nan
    dx, dy = shift
    shape = img.shape[:2]
    rm = _place(nr.mask, shape, dx, dy, False)
    image = _place(nr.image, (*shape, 3), dx, dy, np.array(_BACKGROUND, np.uint8))
    chin, eye = rows["chin"] + dy, rows["eye"] + dy
    union_rows = np.nonzero((rm | pm).any(axis=1))[0]
    top = int(union_rows[0]) if len(union_rows) else 0
    iou = silhouette_iou(rm, pm, (0, chin))
    iou_crown = silhouette_iou(rm, pm, (rows["head_top"] + dy, chin))
    dist, signed = far_side_outline(rm, pm, (eye, chin), nr.nose_side)
    ncc = appearance_ncc(image, img, rm & pm, (eye, chin), erode=erode)
    cam = nr.camera
    moved = Camera(
        cam.rotation, cam.translation, cam.focal, cam.principal + np.array([dx, dy]),
        shape[1], shape[0], cam.projection,
    )  # fmt: skip
    return ViewComparison(
        iou=iou, iou_from_crown=iou_crown, outline=dist / hh, outline_signed=signed / hh,
        ncc=ncc, shift=(dx, dy), outline_shift=start, feature_score=score,
        rows={"top": top, "eye": round(eye), "chin": round(chin)}, head_height=float(hh),
        image=image, render_mask=rm, photo_mask=pm, camera=moved,
    )  # fmt: skip


def evaluate_three_quarter(
    face: Any,
    photo: Any,
    view: str,
    *,
    yaw: float = THREE_QUARTER_YAW,
    photo_mask: Any = None,
    features: bool = True,
    erode: int = NCC_ERODE,
) -> ViewComparison:
    """:func:`evaluate_view` for a fitted, textured :class:`facers.Face` and its
    three-quarter photo ``view`` (a key of :data:`THREE_QUARTER_VIEWS`): the yaw's sign from
    the view (``yaw`` gives its size, degrees), the profiles' scale (:func:`photo_scale`),
    the light of the profile on that side (:func:`facers.texture.photo_light`)."""
    if view not in THREE_QUARTER_VIEWS:
        raise InputError(f"view: expected one of {', '.join(THREE_QUARTER_VIEWS)}, got {view!r}")
    if getattr(face, "texture", None) is None:
        raise InputError("face: not textured (facers.texture.apply_texture gives it a texture)")
    from .texture import photo_light

    sign, side = THREE_QUARTER_VIEWS[view]
    return evaluate_view(
        face, photo, sign * abs(as_finite(yaw, "yaw")), scale=photo_scale(face),
        photo_mask=photo_mask, light=photo_light(face, side), features=features, erode=erode,
    )  # fmt: skip


def synthetic_photo(
    subject: Any, yaw: float, *, offset: tuple[float, float] = (0.0, 0.0)
) -> NDArray[np.uint8]:
    """A synthetic subject's photo from ``yaw`` degrees (:func:`orbit_rotation`'s sense: +45 is
    ``three_quarter_left``), taken as a studio takes its three-quarter photos: the head turned
    by −``yaw`` about +y in front of the front camera, at the profiles' scale, with the
    photos' light and backdrop, the head's box centred in the photo and moved by ``offset``
    pixels (col, row). Ground truth for :func:`evaluate_view` on
    :func:`facers.synthetic_subject`: made without this module's cameras, so that it checks
    their signs (a turn of the head by −yaw and a camera orbiting by +yaw see the same)."""
    from .render import view_rotation
    from .synthetic import BACKGROUND, STUDIO_LIGHT

    a = math.radians(-as_finite(yaw, "yaw"))
    turn = np.array([[math.cos(a), 0, math.sin(a)], [0, 1, 0], [-math.sin(a), 0, math.cos(a)]])
    v = np.asarray(subject.mesh, np.float64) @ turn.T
    rot = view_rotation("front")
    q = v @ rot.T
    centre = (q.min(axis=0) + q.max(axis=0)) / 2
    h, w = subject.front.shape[:2]
    ox, oy = (as_finite(o, "offset") for o in offset)
    cam = Camera(
        rot, np.array([-centre[0], -centre[1], 1.0 - (q[:, 2] - centre[2]).min()]),
        subject.cameras["left"].focal, np.array([(w - 1) / 2 + ox, (h - 1) / 2 + oy]), w, h,
    )  # fmt: skip
    img: NDArray[np.uint8] = render(
        v.astype(np.float32), subject.triangles, camera=cam, texture=subject.texture,
        uv=subject.uv, uv_triangles=subject.uv_triangles, light=STUDIO_LIGHT,
        background=BACKGROUND, cull_backfaces=True,
    )  # fmt: skip
    return img


# --------------------------------------------------------------------------------------------
# Drawing


def draw_outline(
    image: Any, mask: Any, color: tuple[int, int, int], thickness: int = 2
) -> NDArray[np.uint8]:
    """A copy of ``image`` (H, W, 3) uint8 with the boundary of ``mask`` (H, W) drawn in
    ``color`` (RGB), ``thickness`` pixels wide, just inside the mask's edge."""
    img: NDArray[np.uint8] = as_image(image, "image", channels=(3,)).copy()
    m = _mask(mask, "mask")
    if m.shape != img.shape[:2]:
        raise ShapeError(f"mask: shape {m.shape} differs from the image's {img.shape[:2]}")
    img[m & ~_erode(m, max(1, int(thickness)))] = color
    return img
