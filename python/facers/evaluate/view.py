"""One view compared (:mod:`facers.evaluate`'s docstring): a render aligned onto a photo of
its view and measured (:func:`evaluate_view`, :func:`evaluate_three_quarter`,
:class:`ViewComparison`); the photo's silhouette as the evaluation takes it; a synthetic
subject's photo from any yaw (ground truth); outlines drawn for contact sheets."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .._validate import as_finite, as_image
from ..errors import InputError, ShapeError
from ..fit.photos import load_photo, refine_mask, segment_foreground
from ..render import Camera, Light, render
from .align import (
    CANDIDATE_COST,
    CANDIDATE_SEPARATION,
    CHAMFER_TRUNCATION,
    EYE_PATCH,
    FEATURE_RADIUS,
    OUTLINE_CANDIDATES,
    PLACEMENT_WINDOW,
    _place,
    outline_candidates,
    place,
)
from .camera import _BACKGROUND, THREE_QUARTER_VIEWS, THREE_QUARTER_YAW, photo_scale, render_novel
from .metrics import (
    NCC_ERODE,
    BoolImage,
    _erode,
    _mask,
    _row_range,
    appearance_ncc,
    best_shift_iou,
    far_side_outline,
    silhouette_iou,
    silhouette_losses,
)

#: The radius of the disk that opens :func:`photo_silhouette`'s mask, a fraction of the
#: image's longer side (3 pixels at 1350²): wider than a hair strand, far narrower than an ear.
SILHOUETTE_OPENING = 0.0025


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
        The silhouette's own best shift (:func:`facers.evaluate.outline_candidates` in the
        window): the placement without the features (``features=False``), a diagnostic.
    feature_score : float
        The features' correlation at ``shift``, the mean of the face's and the eyes' (NaN
        without the features, or where none could be compared).
    placement_margin : float
        The placement's score's lead over the best shift at least
        :data:`facers.evaluate.RIVAL_DISTANCE` head heights away
        (:attr:`facers.evaluate.Placement.margin`): small where two places score alike (NaN
        without the features).
    outline_cost : float
        The face-side outline's chamfer distance at ``shift``, a fraction of the head height
        (truncated at :data:`facers.evaluate.CHAMFER_TRUNCATION`).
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
    losses : dict str → float
        Where ``iou`` is lost (:func:`facers.evaluate.silhouette_losses`: per region of rows
        and columns, the render outside the photo and the photo outside the render, fractions
        of the union; they add up to 1 − ``iou``), the columns cut at the ear the view shows;
        empty for a mesh without the ears' landmarks.
    iou_best : float
        The IoU at the best translation near the placement (:func:`facers.evaluate.
        best_shift_iou`): what the silhouettes would agree to were the alignment perfect
        (a diagnostic; NaN where not computed).
    best_shift : (int, int)
        That translation relative to ``shift``, pixels.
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
    losses: Mapping[str, float] = field(default_factory=dict)
    iou_best: float = math.nan
    best_shift: tuple[int, int] = (0, 0)
    placement_margin: float = math.nan
    outline_cost: float = math.nan

    @property
    def feature_offset(self) -> float:
        """How far the placement lies from the silhouette's own best shift, a fraction of the
        head height: large where the features sit elsewhere than the silhouette puts them."""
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
            "placement_margin": num(self.placement_margin),
            "outline_cost": num(self.outline_cost),
            "rows": dict(self.rows),
            "head_height_px": round(self.head_height, 2),
            "losses": {k: round(v, 6) for k, v in self.losses.items()},
            "iou_best": num(self.iou_best),
            "best_shift": list(self.best_shift),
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
    anchor: tuple[Any, Any] | None = None,
    window: tuple[float, float] = PLACEMENT_WINDOW,
) -> ViewComparison:
    """Render ``mesh`` at ``yaw``, ``pitch`` and ``scale`` (:func:`render_novel`), place it on
    ``photo`` by a translation (:func:`facers.evaluate.place`: the features and the face-side
    outline in one score) and measure it (module docstring).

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
        Place by the features (the face from the brows to the chin and the eyes,
        :data:`EYE_PATCH`) and the outline together (:func:`facers.evaluate.place`); False:
        by the outline alone (:func:`outline_candidates`' best).
    erode : int
        Erosion of the common silhouette for the NCC, pixels.
    anchor : (point, pixel), optional
        Where the photo is expected to show a model point: ``point`` (3,) and its expected
        photo ``pixel`` (col, row). The placement then chooses among the shifts that put it
        within ``window`` (columns, rows; fractions of the head height) of that pixel.
        Default: the shifts within :data:`FEATURE_RADIUS` head heights of the outline's best
        few (:data:`OUTLINE_CANDIDATES`, at most :data:`CANDIDATE_COST` worse than its best).
    window : (float, float)
        See ``anchor`` (:data:`PLACEMENT_WINDOW`).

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
    bounds = None if anchor is None else _placement_bounds(nr.camera, anchor, window, hh)
    outline_rows = (rows["brow"], rows["chin"] + 0.1 * hh)
    tau = CHAMFER_TRUNCATION * hh
    # the silhouette's own best (the placement without the features); without a window its
    # best few, whose neighbourhoods the features may search (a fitted face side far from the
    # person's can match the neck's outline best: FRLL 069 and 105, right views)
    cands = outline_candidates(
        nr.mask, pm, outline_rows, truncation=tau, side=nr.nose_side,
        count=OUTLINE_CANDIDATES if features and bounds is None else 1,
        separation=CANDIDATE_SEPARATION * hh, bounds=bounds,
    )  # fmt: skip
    start = shift = cands[0][0]
    score, margin, cost = math.nan, math.nan, cands[0][1]
    if features:
        inside = _erode(nr.mask, max(1, round(0.01 * hh)))
        face_rows = inside.copy()
        lo, hi = _row_range((rows["brow"] - 0.05 * hh, rows["chin"]), face_rows.shape[0])
        face_rows[:lo] = False
        face_rows[hi:] = False
        eyes = _eye_region(mesh, nr.camera, inside, hh)
        shifts, allowed = _search_shifts(bounds, cands, tau, hh)
        p = place(
            nr.image, nr.mask, [face_rows, eyes], img, pm, outline_rows, shifts,
            head_height=hh, truncation=tau, side=nr.nose_side, allowed=allowed,
        )  # fmt: skip
        shift, score, margin, cost = p.shift, p.features, p.margin, p.outline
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
    losses = {}
    ear = _shown_ear(mesh, moved)
    if ear is not None:
        at = {k: rows[k] + dy for k in ("head_top", "brow", "chin")}
        losses = silhouette_losses(rm, pm, at, ear, nr.nose_side)
    iou_best, best_shift = best_shift_iou(rm, pm, chin, hh)
    return ViewComparison(
        iou=iou, iou_from_crown=iou_crown, outline=dist / hh, outline_signed=signed / hh,
        ncc=ncc, shift=(dx, dy), outline_shift=start, feature_score=score,
        placement_margin=margin, outline_cost=cost / hh,
        rows={"top": top, "eye": round(eye), "chin": round(chin)}, head_height=float(hh),
        image=image, render_mask=rm, photo_mask=pm, camera=moved, losses=losses,
        iou_best=iou_best, best_shift=best_shift,
    )  # fmt: skip


_EARS = {"L": ("ear_top_L", "ear_bottom_L"), "R": ("ear_top_R", "ear_bottom_R")}
_EYE_CORNERS = (("eye_outer_L", "eye_inner_L"), ("eye_outer_R", "eye_inner_R"))


def _eye_region(mesh: Any, camera: Camera, mask: BoolImage, head_height: float) -> BoolImage:
    """The pixels of ``mask`` within :data:`EYE_PATCH` head heights of either eye's centre
    (the mean of its corners) through ``camera``: the feature stage's second region
    (:func:`evaluate_view`)."""
    v = np.asarray(mesh.vertices, np.float64)
    lm = mesh.landmarks
    px = camera.project(v[[lm[k] for pair in _EYE_CORNERS for k in pair]])
    rows, cols = np.ogrid[: mask.shape[0], : mask.shape[1]]
    near = np.zeros(mask.shape, bool)
    for c, r in (px[0:2].mean(axis=0), px[2:4].mean(axis=0)):
        near |= (cols - c) ** 2 + (rows - r) ** 2 <= (EYE_PATCH * head_height) ** 2
    out: BoolImage = near & mask
    return out


def _shown_ear(mesh: Any, camera: Camera) -> tuple[float, float] | None:
    """The column of the ear a view shows (of the two, the one farther from the nose tip's
    column: the other is behind the face) and half its height, pixels; None for a mesh
    without the ears' and the nose tip's landmarks."""
    lm = getattr(mesh, "landmarks", {})
    names = ("nose_tip", *_EARS["L"], *_EARS["R"])
    if not all(k in lm for k in names):
        return None
    v = np.asarray(getattr(mesh, "skull", mesh.vertices), np.float64)
    px = dict(zip(names, camera.project(v[[lm[k] for k in names]]), strict=True))
    nose = px["nose_tip"][0]
    best = max(_EARS.values(), key=lambda e: abs((px[e[0]][0] + px[e[1]][0]) / 2 - nose))
    top, bottom = px[best[0]], px[best[1]]
    return float((top[0] + bottom[0]) / 2), float(abs(bottom[1] - top[1]) / 2)


def _search_shifts(
    bounds: tuple[tuple[float, float], tuple[float, float]] | None,
    cands: list[tuple[tuple[int, int], float]], tau: float, head_height: float,
) -> tuple[tuple[tuple[int, int], tuple[int, int]], NDArray[np.bool_] | None]:  # fmt: skip
    """The shifts :func:`facers.evaluate.place` chooses among (its ``shifts`` and ``allowed``):
    the window's whole-pixel shifts, or without one those within :data:`FEATURE_RADIUS` head
    heights of the silhouette's candidates no more than :data:`CANDIDATE_COST` of the
    truncation worse than its best."""
    if bounds is not None:
        out = []
        for a, b in bounds:
            lo, hi = math.ceil(a), math.floor(b)
            if lo > hi:  # a window narrower than a pixel
                lo = hi = round((a + b) / 2)
            out.append((lo, hi))
        return (out[0], out[1]), None
    rad = round(FEATURE_RADIUS * head_height)
    worst = cands[0][1] + CANDIDATE_COST * tau
    near = [c for c, cost in cands if cost <= worst]
    x0, x1 = min(c[0] for c in near) - rad, max(c[0] for c in near) + rad
    y0, y1 = min(c[1] for c in near) - rad, max(c[1] for c in near) + rad
    allowed = np.zeros((y1 - y0 + 1, x1 - x0 + 1), bool)
    for cx, cy in near:
        allowed[cy - rad - y0 : cy + rad - y0 + 1, cx - rad - x0 : cx + rad - x0 + 1] = True
    return ((x0, x1), (y0, y1)), allowed


def _placement_bounds(
    camera: Camera, anchor: tuple[Any, Any], window: tuple[float, float], head_height: float
) -> tuple[tuple[float, float], tuple[float, float]]:
    """The shifts (:func:`outline_candidates`' ``bounds``) that put ``anchor``'s point within
    ``window`` head heights of its expected pixel."""
    try:
        point = np.asarray(anchor[0], np.float64).reshape(3)
        pixel = np.asarray(anchor[1], np.float64).reshape(2)
        wx, wy = (float(w) for w in window)
    except (TypeError, ValueError, IndexError):
        raise InputError(
            f"anchor, window: expected ((x, y, z), (col, row)) and (columns, rows), got "
            f"{anchor!r}, {window!r}"
        ) from None
    if not (np.isfinite(point).all() and np.isfinite(pixel).all()):
        raise InputError(f"anchor: expected finite numbers, got {anchor!r}")
    if not (wx >= 0 and wy >= 0 and math.isfinite(wx) and math.isfinite(wy)):
        raise InputError(f"window: expected two finite fractions ≥ 0, got {window!r}")
    dx, dy = pixel - camera.project(point[None])[0]
    return (
        (dx - wx * head_height, dx + wx * head_height),
        (dy - wy * head_height, dy + wy * head_height),
    )


def evaluate_three_quarter(
    face: Any,
    photo: Any,
    view: str,
    *,
    yaw: float = THREE_QUARTER_YAW,
    photo_mask: Any = None,
    features: bool = True,
    erode: int = NCC_ERODE,
    placement: bool = True,
    scale: float | None = None,
) -> ViewComparison:
    """:func:`evaluate_view` for a fitted, textured :class:`facers.Face` and its
    three-quarter photo ``view`` (a key of :data:`THREE_QUARTER_VIEWS`): the yaw's sign from
    the view (``yaw`` gives its size, degrees), the profiles' scale (:func:`photo_scale`),
    the light of the profile on that side (:func:`facers.texture.photo_light`).

    With ``placement`` (the default) the alignment looks for the head near where the profile
    photo of the same camera shows it: the fitted skull's box centre within
    :data:`PLACEMENT_WINDOW` of its pixel in that profile (``anchor`` of :func:`evaluate_view`);
    ``placement=False`` searches every shift. ``scale`` replaces :func:`photo_scale`'s (to see
    how the placement moves with a slightly other render: ``benches/eval_novel_view.py
    --check-stability``)."""
    if view not in THREE_QUARTER_VIEWS:
        raise InputError(f"view: expected one of {', '.join(THREE_QUARTER_VIEWS)}, got {view!r}")
    if getattr(face, "texture", None) is None:
        raise InputError("face: not textured (facers.texture.apply_texture gives it a texture)")
    from ..texture import photo_light

    sign, side = THREE_QUARTER_VIEWS[view]
    anchor = None
    if placement:
        v = np.asarray(getattr(face, "skull", face.vertices), np.float64)
        centre = (v.min(axis=0) + v.max(axis=0)) / 2
        anchor = (centre, face.project(side, centre[None])[0])
    return evaluate_view(
        face, photo, sign * abs(as_finite(yaw, "yaw")),
        scale=photo_scale(face) if scale is None else scale,
        photo_mask=photo_mask, light=photo_light(face, side), features=features, erode=erode,
        anchor=anchor,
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
    from ..render import view_rotation
    from ..synthetic import BACKGROUND, STUDIO_LIGHT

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
