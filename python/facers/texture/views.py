"""What each photo sees of a fitted face: per vertex, whether the photo's camera sees it, at
what angle, and how far inside the person's silhouette in that photo it lands.

A photo may texture a surface point only where (:func:`view_samples`):

* **it sees it** — the point is not hidden by another part of the mesh (a z-buffer through the
  photo's camera, :data:`HIDDEN_TOL`);
* **it faces it** — the cosine between the surface normal and the direction to the camera is
  at least :data:`MIN_COS` (a grazing view smears one photo pixel over many texels); the weight
  grows with the cosine (:func:`angle_weight`);
* **the photo shows the person there** — the point projects inside the person's silhouette in
  that photo, by :data:`SILHOUETTE_MARGIN` (the photo's own outline, not the fitted mesh's). A
  fitted surface that lies outside the person as the photo shows them (a cheek fitted in front
  of the person's, a head wider than the person's) would otherwise take the background, or the
  profile's nose and lips seen edge-on — the "second profile" on the far cheek. Near the
  outline the weight fades (:data:`SILHOUETTE_FADE`);
* **a profile is not next to its profile line** — a profile photo gives nothing within
  :data:`PROFILE_MARGIN` of the person's outline on the face's side, fading in over
  :data:`PROFILE_FADE` (:func:`profile_weight`): its nose, lips and chin lie there, and a
  cheek or jaw fitted a little too wide or too deep lands on them (FRLL 067 R, 101, 025 L:
  a second nose and mouth on the cheek); the front photo textures what lies there.

* **a profile is not next to the ear it shows** — a profile photo gives the skin nothing within
  :data:`EAR_MARGIN` of the fitted ear's outline through its camera, fading in over
  :data:`EAR_FADE` (:func:`ear_ring_weight`): the person's ear there is larger than the fitted
  one or a little elsewhere, and the skin would take its lobe or concha, seen from 45° a flat
  second ear beside the fitted one.

* **a profile's eye lands on the fitted eye** — near the eye it shows, a profile photo is
  sampled shifted (:func:`eye_shift`) so the eye's opening lands on the fitted eyeball, where
  the front photo's eye lies, and not on the lower lid beside it: a second eye at 45°.

Ears take no texture from the front photo (they are edge-on to it: thin streaked slabs); the
middle of the face none from the profiles (:func:`front_core`), the mouth's sides none from
the profile of the other side (:func:`mouth_sides`).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..face import Face
from ..fit.mesh import component
from ..render import Camera, depth_map
from .delight import face_vertices, mesh_normals, photo_camera

if TYPE_CHECKING:
    from ..fit.photos import Photo

__all__ = [
    "BACKDROP_CHROMA",
    "BACKDROP_DISTANCE",
    "EAR_FADE",
    "EAR_MARGIN",
    "EYE_ABOVE",
    "EYE_AHEAD",
    "EYE_FADE",
    "EYE_KEYPOINT_NEAR",
    "EYE_MAX_SHIFT",
    "EYE_REACH",
    "HIDDEN_TOL",
    "MIN_COS",
    "MOUTH_MIDDLE",
    "PROFILE_FADE",
    "PROFILE_MARGIN",
    "RIM_FADE",
    "RIM_MARGIN",
    "SILHOUETTE_FADE",
    "SILHOUETTE_MARGIN",
    "VIEWS",
    "ViewSamples",
    "angle_weight",
    "ear_ring_weight",
    "eye_shift",
    "front_core",
    "mouth_sides",
    "normalized_keypoint",
    "person_distance",
    "person_mask",
    "photo_silhouettes",
    "view_samples",
]

#: The three photos, in the order of every per-view array here.
VIEWS = ("front", "left", "right")
#: Depth (model units) behind the nearest surface at which a vertex counts as hidden.
HIDDEN_TOL = 0.02
#: The smallest cosine between a surface normal and the direction to a photo's camera at which
#: that photo textures the surface.
MIN_COS = 0.12
#: The cosine above which the angle weight is 1 (:func:`angle_weight`).
FULL_COS = 0.75
#: A vertex must project this far inside the person's silhouette in a photo (a fraction of the
#: photo's height) for the photo to texture it, ...
SILHOUETTE_MARGIN = 0.003
#: ... with the weight growing to 1 over this much further in.
SILHOUETTE_FADE = 0.012
#: The colours a photo gives outside the face region within :data:`RIM_MARGIN` plus this (a
#: fraction of the photo's height) of the person's outline in it are held by the fill only in
#: part, from none to full over this (:attr:`ViewSamples.rim`): the outline's
#: pixels are lighter than the surface within, hair's most (strands over the backdrop, their
#: sheen at a grazing angle), and the coarse bands, blurred over 20–40 px at 1350², carry that
#: rim some 40 px in. Held in full, the profiles' rim at the back of the head was filled
#: across the strip that neither profile sees as a light band down the back (FRLL 014, 011:
#: grey levels about 50 against the hair's 25 beside it).
RIM_FADE = 0.03
#: ... and none within this of the outline.
RIM_MARGIN = 0.015
#: A profile photo textures nothing within this (a fraction of the photo's height) of the
#: person's outline on the face's side (the profile line: forehead, nose, lips, chin), ...
PROFILE_MARGIN = 0.01
#: ... with the weight growing to 1 over this much further in. The profile's nose, lips and
#: chin lie there; a fitted cheek or jaw a little too wide or too deep lands on them in that
#: photo and takes them as a second nose and mouth on the cheek. The front photo textures
#: what lies there (the middle of the face, the front of the chin). Measured on 10 FRLL-50
#: subjects (013, 067, 101, 025, 021, 096, 082, 001, 044, 105; their ears registered): the
#: doubled features of 067 R, 101 and 025 L came mostly from ears registered ahead of the
#: face, which pulled the cheek forward (:func:`facers.fit.constraints.ear_reach`); with
#: those in place, 0.02 / 0.03 gave 3/4-view NCC 0.248 against 0.247 without the fade, at
#: −0.1 dB through each profile's camera (the profile's own features near its outline then
#: come from the front photo); 0.01 / 0.02 costs 0.02 dB and keeps the guard.
PROFILE_FADE = 0.02
#: The middle of the mouth that only the front photo textures, a fraction of half the mouth's
#: width (:func:`mouth_sides`); a profile sees it edge-on beside its profile line
#: (:func:`profile_weight` gives nothing there already). Measured on 10 FRLL-50 subjects
#: (001, 003, 005, 021, 044, 061, 068, 070, 082, 096) with the mouth corners' depth from the
#: profiles: with the mouth's sides the front photo's alone, PSNR front / left / right
#: 25.31 / 21.86 / 23.09 dB; with the sides the profiles' too, 0.5: 24.91 / 22.59 / 23.84
#: dB, 0: 24.93 / 22.54 / 23.87 dB (3/4-view NCC within 0.002); the profiles' weight there
#: scaled by 0.7 or 0.4, or the sides ending 0.05 below the lower lip, kept 0.24-0.34 dB of
#: the front's and lost 0.27-0.50 dB of each profile's. All 50 (2026-12-24,
#: `benches/eval_novel_view.py`): NCC 0.614, PSNR 23.07 / 22.78 / 23.41 dB, against 0.616,
#: 23.37 / 22.03 / 22.70 with the mouth's sides the front's alone and 0.603, 22.92 / 22.66 /
#: 23.22 with eq. 1's flat mouth.
MOUTH_MIDDLE = 0.5
#: A profile photo textures no skin within this (a fraction of the photo's height) of the
#: fitted ear's outline in that photo (:func:`ear_ring_weight`), ...
EAR_MARGIN = 0.015
#: ... with the weight growing to 1 over this much further out. The person's ear in the photo
#: is larger than the fitted one and lies a little elsewhere (the generic ear's shape is not
#: the person's; a registration is a similarity), so the skin around the fitted ear takes the
#: photo's lobe, concha or helix: seen from 45°, where the ear stands off the head, a flat
#: second ear beside the fitted one (FRLL 005 L, 068 R). The skin there is filled from
#: around it (:mod:`.fill`) instead.
EAR_FADE = 0.01
#: A profile photo is sampled shifted near the eye it shows (:func:`eye_shift`): in full within
#: this (a multiple of the eye's width, corner to corner) of the middle of the eyeball's part
#: that the photo's camera sees, ...
EYE_REACH = 0.5
#: ... fading to none over this much further (the same unit), ...
EYE_FADE = 0.5
#: ... the heights above that middle and the depths in front of it counting this many times
#: more (the shift takes the eye's opening up from the lower lid and the outer corner; the brow
#: above and the cornea's front need none). Measured on 8 FRLL-50 subjects (003, 001, 010,
#: 033, 005, 021, 007, 009; the row then onto the keypoint's), 3/4-view NCC and PSNR front /
#: left / right against no shift (0.557, 23.39 / 22.08 / 23.10 dB): reach 0.35, fade 0.4,
#: round (4 subjects): +0.003, +0.04 / −0.07 / −0.11 dB, a second eye left on most; 0.5 / 0.6,
#: round: +0.001, +0.15 / −0.23 / −0.30; 0.5 / 0.5, 2.5 above and ahead: +0.001, +0.11 /
#: −0.11 / −0.15; the row onto the corner's (as now): +0.004, +0.09 / −0.09 / −0.14 dB,
#: without the keypoint's column +0.000, +0.09 / −0.06 / −0.08. No second eye left on 003 R,
#: 001 R, 010 L, 033 L, 021 L, a faint one at 007's lower lid. All 50 (2026-12-24,
#: ``benches/eval_novel_view.py``): NCC 0.5997 (0.5952 without), PSNR 23.08 / 22.77 / 23.46 dB
#: (23.01 / 22.87 / 23.57), eye placement 2.33 % (2.50 %). The profiles' PSNR falls because
#: the shifted lids no longer show, through the profile's own camera, the eye where that
#: photo shows it: the two photos disagree on where the eye lies on the fitted lids, and a
#: texture there can agree with one of them. On synthetic heads (``benches/bench_texture.py``:
#: photos rendered from the generic's own lids, which the premise does not fit) the front's
#: PSNR falls by 0.0–0.4 dB (seeds 5, 7), the profiles' within ±0.05.
EYE_ABOVE = 2.5
#: (The same for the depths in front of the middle.)
EYE_AHEAD = 2.5
#: The largest shift (model units); a larger one (an eye fitted far off) gives none.
EYE_MAX_SHIFT = 0.07
#: The profile's eye-corner keypoint gives the shift's column when it lies within this (model
#: units) of the fitted outer corner through that camera (FRLL-50: within 5–15 px of it at
#: 1350², but on the brow of 017 and the cheek of 026, 26 and 40 px away).
EYE_KEYPOINT_NEAR = 0.05


@dataclass(frozen=True, eq=False)
class ViewSamples:
    """Per-vertex facts of the three photos (:data:`VIEWS` order on axis 0).

    Attributes
    ----------
    normals : (N, 3) float32
        Model-frame unit vertex normals.
    cos : (3, N) float64
        Cosine between each normal and the direction to each photo's camera.
    hidden : (3, N) bool
        Hidden from that camera by another part of the mesh.
    inside : (3, N) float64
        0 outside the person's silhouette in that photo (or within the margin), rising to 1
        inside it (:data:`SILHOUETTE_MARGIN`, :data:`SILHOUETTE_FADE`); 1 where the photo's
        silhouette is unknown; in a profile times :func:`profile_weight` and
        :func:`ear_ring_weight`.
    pixels : (3, N, 2) float64
        Each vertex's (col, row) in each normalized photo.
    weight : (3, N) float64
        What each photo may give each vertex: angle weight × visible × inside, 0 for the ears
        in the front photo, for the profiles in the middle of the face (:func:`front_core`)
        and for a profile on the other side's mouth (:func:`mouth_sides`).
    wide : (3, N) float64, optional
        Where each photo may give the blend's widest bands (its light and exposure, no
        feature: :data:`facers.texture.blend.WIDE_STEPS`): angle weight × visible × inside
        the person's silhouette, without the guards that keep a profile's features off the
        face (the middle of the face, the mouth's sides, the profile line, the ear's ring);
        0 for the ears in the front photo. None: ``weight``.
    rim : (3, N) float64, optional
        How far inside the person's silhouette in each photo each vertex lands, 0 at the
        outline rising to 1 at :data:`RIM_FADE` of the photo's height (1 where the photo's
        silhouette is unknown): the fill's confidence in the colour a photo gives there
        (:func:`facers.texture.compose.compose`); 1 in the face region
        (:func:`facers.texture.delight.face_vertices`). None: 1 everywhere.
    """

    normals: NDArray[np.float32]
    cos: NDArray[np.float64]
    hidden: NDArray[np.bool_]
    inside: NDArray[np.float64]
    pixels: NDArray[np.float64]
    weight: NDArray[np.float64]
    wide: NDArray[np.float64] | None = None
    rim: NDArray[np.float64] | None = None


def angle_weight(cos: NDArray[np.float64]) -> NDArray[np.float64]:
    """0 below :data:`MIN_COS`, 1 above :data:`FULL_COS`, smooth (a smoothstep) between."""
    x = np.clip((cos - MIN_COS) / (FULL_COS - MIN_COS), 0.0, 1.0)
    out: NDArray[np.float64] = x * x * (3.0 - 2.0 * x)
    return out


def hidden_from(
    face: Face, camera: Camera, tol: float = HIDDEN_TOL, normals: Any = None
) -> NDArray[np.bool_]:
    """(N,) whether each vertex is hidden from ``camera`` by another part of the mesh: its depth
    is ``tol`` behind the surface the camera sees at its pixel (a z-buffer at the camera's
    size, read bilinearly between the nearest finite depths). A vertex on a steep slope (the
    sides of the nose, seen from the front) is not hidden: its own triangles are the surface
    there. ``normals``: unused (the z-buffer does not depend on them; it is the renderer's
    depth map alone, :func:`facers.render.depth_map`)."""
    depth = depth_map(face.vertices, face.triangles, camera=camera)
    xy, d = camera.project(face.vertices, return_depth=True)
    h, w = depth.shape
    c0 = np.clip(np.floor(xy[:, 0]), 0, w - 2).astype(np.int64)
    r0 = np.clip(np.floor(xy[:, 1]), 0, h - 2).astype(np.int64)
    # the farthest of the four pixels around the vertex (a vertex on the outline sees the
    # background in some: infinite, ignored)
    quad = np.stack([depth[r0, c0], depth[r0, c0 + 1], depth[r0 + 1, c0], depth[r0 + 1, c0 + 1]])
    quad = np.where(np.isfinite(quad), quad, -np.inf)
    surface = quad.max(axis=0)
    out: NDArray[np.bool_] = np.isfinite(surface) & (d > surface + tol)
    return out


def photo_silhouettes(
    face: Face | None, photos: Mapping[str, Photo] | None = None
) -> dict[str, NDArray[np.float32] | None]:
    """Per photo, the distance (pixels) of each pixel inside the person's silhouette to its
    outline (0 outside), or None where the photo cannot be segmented
    (:func:`facers.fit.photos.segment_foreground`). The backdrop seen between hair strands
    and a backdrop-coloured shirt are not the person (:func:`person_mask`). Cached by the
    photos' content (:meth:`facers.fit.photos.Photo.derived`; the segmentation is the photo's
    :attr:`~facers.fit.photos.Photo.mask`, which the fit's silhouette stage made already): a
    re-texture after an edit finds them. ``photos``: :class:`~facers.fit.photos.Photo` of
    some of ``face``'s photos, by view (the views given; default all three of ``face``, made
    here; with ``photos`` given, ``face`` may be None)."""
    from ..fit.photos import Photo

    if photos is None:
        if face is None:
            raise InputError("photo_silhouettes: expected a face or its photos, got neither")
        photos = {v: Photo.of(face.photos[v]) for v in VIEWS}
    views = photos
    return {view: _distance(p) for view, p in views.items()}


_DISTANCE = "texture.person_distance"


def _distance(photo: Photo) -> NDArray[np.float32] | None:
    """:func:`person_distance` of ``photo``, from its cached mask, cached."""
    from ..fit.photos import NoFaceError

    def make(image: NDArray[np.uint8]) -> NDArray[np.float32] | None:
        try:
            mask = photo.mask
        except NoFaceError:
            return None
        return _person_distance(image, mask)

    return photo.derived(_DISTANCE, make)


def person_distance(photo: NDArray[np.uint8]) -> NDArray[np.float32] | None:
    """:func:`photo_silhouettes` of one photo."""
    from ..fit.photos import NoFaceError, segment_foreground

    try:
        mask = segment_foreground(photo)
    except NoFaceError:
        return None
    return _person_distance(photo, mask)


def _person_distance(photo: NDArray[np.uint8], mask: NDArray[np.bool_]) -> NDArray[np.float32]:
    person = person_mask(photo, mask)
    return np.asarray(cv2.distanceTransform(person.astype(np.uint8), cv2.DIST_L2, 3), np.float32)


#: A pixel of the foreground whose colour lies within this (each of R, G, B, 0..255) of the
#: backdrop's, ...
BACKDROP_DISTANCE = 20
#: ... and whose chroma (R − G and B − G) lies within this of the backdrop's, is the backdrop
#: seen through the hair, or clothing of its colour: not the person. Pale skin in the light is
#: as bright as a light grey backdrop, but redder (FRLL 013: skin (223, 202, 194) against a
#: backdrop of (207, 211, 211), R − G 21 against −4): by brightness alone a tenth of her
#: profile, the cheek in front of the ear and the ear's lobe, was dropped, and the ear was
#: filled pale.
BACKDROP_CHROMA = 10


def person_mask(photo: NDArray[np.uint8], foreground: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """``foreground`` without the pixels coloured like the backdrop (its median colour,
    :data:`BACKDROP_DISTANCE`, :data:`BACKDROP_CHROMA`), opened by a 3 × 3 square (no
    speckle)."""
    if foreground.all() or not (~foreground).any():
        return foreground
    step = max(1, int(np.sqrt(foreground.size / 40000)))
    sample = photo[::step, ::step][~foreground[::step, ::step]]
    if not len(sample):
        return foreground
    backdrop = np.median(sample, axis=0)
    lo = np.clip(backdrop - BACKDROP_DISTANCE, 0, 255).astype(np.uint8)
    hi = np.clip(backdrop + BACKDROP_DISTANCE, 0, 255).astype(np.uint8)
    near = cv2.inRange(np.ascontiguousarray(photo), lo, hi)
    fg8 = foreground.astype(np.uint8)
    # the chroma test at the foreground's backdrop-bright pixels only (a few per cent of it)
    flat = cv2.bitwise_and(near, near, mask=fg8).reshape(-1)
    idx = np.flatnonzero(flat)
    px = np.asarray(photo, np.int16).reshape(-1, 3)[idx] if len(idx) else np.zeros((0, 3), np.int16)
    tone = np.round(backdrop - backdrop[1]).astype(np.int16)
    redder = np.abs(px[:, 0] - px[:, 1] - tone[0]) > BACKDROP_CHROMA
    bluer = np.abs(px[:, 2] - px[:, 1] - tone[2]) > BACKDROP_CHROMA
    flat[idx[redder | bluer]] = 0
    keep = cv2.bitwise_and(fg8, cv2.bitwise_not(flat.reshape(near.shape)) // 255)
    out: NDArray[np.bool_] = cv2.morphologyEx(keep, cv2.MORPH_OPEN, np.ones((3, 3), np.uint8)) > 0
    return out


def _ears(face: Face) -> NDArray[np.bool_]:
    """(N,) the ears' vertices (the mesh components holding the ear feature lines)."""
    out = np.zeros(face.n_vertices, bool)
    for line in ("ear_L", "ear_R"):
        ids = face.feature_lines.get(line)
        if ids is not None and len(ids):
            out |= component(face, int(np.asarray(ids)[0]))
    return out


def _middle(face: Face) -> NDArray[np.bool_]:
    """(N,) between the inner eye corners and the mouth corners (a tenth wider), from the chin
    to a little above the brows, in front of the eyes' depth."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    xs = [v[lm[k], 0] for k in ("eye_inner_R", "eye_inner_L", "mouth_corner_R", "mouth_corner_L")]
    pad = 0.1 * (max(xs) - min(xs))
    x0, x1 = min(xs) - pad, max(xs) + pad
    y0 = v[lm["chin"], 1]
    y1 = max(v[lm["brow_inner_L"], 1], v[lm["brow_inner_R"], 1]) + 0.1
    z0 = min(v[lm["eye_outer_R"], 2], v[lm["eye_outer_L"], 2])
    out: NDArray[np.bool_] = (
        (v[:, 0] > x0) & (v[:, 0] < x1) & (v[:, 1] > y0) & (v[:, 1] < y1) & (v[:, 2] > z0)
    )
    return out


def front_core(face: Face) -> NDArray[np.bool_]:
    """(N,) the middle of the face, which only the front photo textures: between the inner eye
    corners and the mouth corners (a tenth wider), from the chin to a little above the brows,
    in front of the eyes' depth, but not the mouth's sides (:func:`mouth_sides`). There the
    front photo sees every point (the sides of the nose steeply) and registers it by the
    keypoints; a profile, seen through a depth a little wrong, puts its nostril or lip there
    as a dark smear."""
    out: NDArray[np.bool_] = _middle(face) & (mouth_sides(face) == 0)
    return out


def mouth_sides(face: Face) -> NDArray[np.int8]:
    """(N,) the mouth's sides: +1 on the face's left (x beyond the mouth's middle: the ``left``
    photo's side), −1 on its right, 0 elsewhere. They are the part of :func:`front_core`'s box
    below the subnasale farther from the mouth's middle than :data:`MOUTH_MIDDLE` of half the
    mouth's width. The profile of the same side may texture them, the other profile not
    (:func:`view_samples`): the mouth corners lie deep behind the lips
    (:class:`facers.fit.options.ConstraintOptions`' ``mouth_corners``), and a profile photo
    faces the lip line's end there, where the front photo sees it steeply."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    right, left = v[lm["mouth_corner_R"], 0], v[lm["mouth_corner_L"], 0]
    mid, half = 0.5 * (left + right), 0.5 * abs(left - right)
    off = v[:, 0] - mid
    side = _middle(face) & (v[:, 1] < v[lm["subnasale"], 1]) & (np.abs(off) > MOUTH_MIDDLE * half)
    out: NDArray[np.int8] = np.where(side, np.sign(off), 0).astype(np.int8)
    return out


def profile_weight(
    distance: NDArray[np.float32], view: str, pixels: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N,) a profile photo's weight at ``pixels`` (N, 2): 0 within :data:`PROFILE_MARGIN` of
    the person's outline on the face's side of each row (the first person pixel from the
    left in the left profile, where the nose points; from the right in the right), rising to
    1 over :data:`PROFILE_FADE`; 1 on rows without the person. ``distance``: the photo's
    :func:`photo_silhouettes` (positive inside the person)."""
    h, w = distance.shape
    person = distance > 0
    any_row: NDArray[np.bool_] = np.asarray(person.any(axis=1), bool)
    if view == "left":
        edge = np.where(any_row, np.argmax(person, axis=1), w).astype(np.float64)
    else:
        edge = np.where(any_row, w - 1 - np.argmax(person[:, ::-1], axis=1), -1).astype(np.float64)
    r = np.clip(np.round(pixels[:, 1]), 0, h - 1).astype(np.int64)
    depth = pixels[:, 0] - edge[r] if view == "left" else edge[r] - pixels[:, 0]
    out: NDArray[np.float64] = np.clip((depth - PROFILE_MARGIN * h) / (PROFILE_FADE * h), 0.0, 1.0)
    out[~any_row[r]] = 1.0
    return out


def ear_ring_weight(
    face: Face, view: str, camera: Camera, pixels: NDArray[np.float64]
) -> NDArray[np.float64]:
    """(N,) a profile photo's weight for the skin around the ear it shows (:data:`EAR_MARGIN`,
    :data:`EAR_FADE`): 0 within the margin of the fitted ear's outline through the photo's
    ``camera`` (``ear_L`` in the left profile, ``ear_R`` in the right), rising to 1 beyond the
    fade; 1 for the ears' own vertices and for a face without the ear lines. ``pixels``: every
    vertex's (col, row) through ``camera``."""
    out = np.ones(face.n_vertices)
    ids = face.feature_lines.get("ear_L" if view == "left" else "ear_R")
    if ids is None or not len(ids):
        return out
    ear = component(face, int(np.asarray(ids)[0]))
    tris = face.triangles[ear[face.triangles].all(axis=1)]
    if not len(tris):
        return out
    shown = np.isfinite(depth_map(face.vertices, tris, camera=camera))
    h, w = shown.shape
    dist = cv2.distanceTransform((~shown).astype(np.uint8), cv2.DIST_L2, 3)
    c = np.clip(np.round(pixels[:, 0]), 0, w - 1).astype(np.int64)
    r = np.clip(np.round(pixels[:, 1]), 0, h - 1).astype(np.int64)
    ring = np.clip((dist[r, c] - EAR_MARGIN * h) / (EAR_FADE * h), 0.0, 1.0)
    out[~ear] = ring[~ear]
    return out


def _eyeball(
    face: Face, side: str, ears: NDArray[np.bool_] | None = None
) -> NDArray[np.bool_] | None:
    """(N,) the eyeball of the eye on ``side`` ("L", "R"): the mesh component, neither skin nor
    ear, nearest the middle of that eye's corners; None for a mesh without one near.
    ``ears``: :func:`_ears` of ``face``, if made already."""
    from ..fit.mesh import skin

    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    outer, inner = v[lm[f"eye_outer_{side}"]], v[lm[f"eye_inner_{side}"]]
    other = ~skin(face) & ~(_ears(face) if ears is None else ears)
    if not other.any():
        return None
    idx = np.flatnonzero(other)
    d = np.linalg.norm(v[idx] - 0.5 * (outer + inner), axis=1)
    if d.min() > np.linalg.norm(outer - inner):
        return None
    out: NDArray[np.bool_] = component(face, int(idx[np.argmin(d)]))
    return out


def normalized_keypoint(face: Face, view: str, name: str) -> NDArray[np.float64] | None:
    """One keypoint of the fit report (``face.report["keypoints"]``), ``name`` of ``view``, in
    the face's own (normalized) photo's pixels (col, row); None where the report lacks it or
    it is not finite."""
    try:
        point = face.report["keypoints"][view][name]["point"]
        xy = np.asarray(point, np.float64).reshape(1, 2)
    except (KeyError, TypeError, ValueError):
        return None
    if not np.isfinite(xy).all():
        return None
    out: NDArray[np.float64] = face.projection.transforms[view].apply(xy)[0]
    return out


def eye_shift(
    face: Face, view: str, camera: Camera, pixels: NDArray[np.float64],
    hidden: NDArray[np.bool_] | None = None, ears: NDArray[np.bool_] | None = None,
) -> NDArray[np.float64]:  # fmt: skip
    """(N, 2) how far (pixels) from ``pixels`` (every vertex's (col, row) through the profile
    ``view``'s ``camera``) the profile photo is sampled, so the eye it shows lands on the
    fitted eye.

    From the side the fitted eyeball shows between its lids higher than the person's eye
    opening (FRLL-50: the generic lids cover less of the eyeball's top seen edge-on), so the
    profile's white and iris land on the fitted lower lid and, seen from 45°, beside the
    front photo's eye on the eyeball: a second eye. The shift takes the part of the eyeball
    the camera sees onto the person's eye opening: the middle row of that part onto the
    fitted outer corner's row (the fit puts the corner where the front and the profile show
    it, and the opening seen edge-on lies about level with it; the profile's eye-corner
    keypoint itself lies on the lashes, the lower lid or, mis-detected, the brow), the column
    by the keypoint's offset from the fitted corner (:data:`EYE_KEYPOINT_NEAR`; 0 without
    it). Full within :data:`EYE_REACH` eye widths of the seen part's middle, fading over
    :data:`EYE_FADE` (:data:`EYE_ABOVE`, :data:`EYE_AHEAD`); none when that middle lies
    below the corner or the shift exceeds :data:`EYE_MAX_SHIFT`. ``hidden``:
    :func:`hidden_from` ``camera`` and ``ears``: the ears' vertices, if made already."""
    out = np.zeros_like(pixels)
    tag = "L" if view == "left" else "R"
    ball = _eyeball(face, tag, ears)
    if ball is None:
        return out
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    outer, inner = v[lm[f"eye_outer_{tag}"]], v[lm[f"eye_inner_{tag}"]]
    if hidden is None:
        hidden = hidden_from(face, camera)
    seen = np.flatnonzero(ball & ~hidden)
    if not len(seen):
        return out
    corner = camera.project(outer[None])[0]
    scale = face.projection.scale
    # the row: the seen part's middle onto the outer corner's (the fit placed the corner where
    # both photos show it, and the person's opening seen edge-on lies about level with it);
    # the column: the keypoint's offset from the fitted corner, unless the keypoint is far
    # from it (the brow, the cheek: a bad detection)
    kp = normalized_keypoint(face, view, "eye_corner")
    near = kp is not None and np.hypot(*(kp - corner)) <= EYE_KEYPOINT_NEAR * scale
    dc = float(kp[0] - corner[0]) if kp is not None and near else 0.0
    shift = np.array([dc, corner[1] - float(np.median(pixels[seen, 1]))])
    if shift[1] < 0.0:
        return out
    if np.hypot(*shift) > EYE_MAX_SHIFT * scale:
        return out
    width = float(np.linalg.norm(outer - inner))
    rel = v - v[seen].mean(axis=0)
    rel[:, 1] *= np.where(rel[:, 1] > 0, EYE_ABOVE, 1.0)
    rel[:, 2] *= np.where(rel[:, 2] > 0, EYE_AHEAD, 1.0)
    dist = np.linalg.norm(rel, axis=1) / width
    fall = np.clip(1.0 - (dist - EYE_REACH) / EYE_FADE, 0.0, 1.0)
    fall = fall * fall * (3.0 - 2.0 * fall)
    out[:] = fall[:, None] * shift[None, :]
    return out


def view_samples(face: Face, silhouettes: dict[str, Any] | None = None) -> ViewSamples:
    """The per-vertex facts of ``face``'s three photos (module docstring). ``silhouettes``:
    :func:`photo_silhouettes` of ``face``, if already computed."""
    normals = mesh_normals(face)
    sil = photo_silhouettes(face) if silhouettes is None else silhouettes
    ears = _ears(face)
    n = face.n_vertices
    cos = np.empty((3, n))
    hidden = np.empty((3, n), bool)
    inside = np.ones((3, n))
    person = np.ones((3, n))
    rim = np.ones((3, n))
    pixels = np.empty((3, n, 2))
    for k, view in enumerate(VIEWS):
        cam = photo_camera(face, view)
        # the camera looks along its +z: a normal facing it has a negative camera-frame z
        cos[k] = -(normals @ cam.rotation.T)[:, 2]
        # an ear is a thin two-sided sheet: either side of it faces the camera
        cos[k, ears] = np.abs(cos[k, ears])
        hidden[k] = hidden_from(face, cam, normals=normals)
        pixels[k] = cam.project(face.vertices)
        if view != "front":
            # the profile's eye onto the fitted one (before the silhouette tests: they look
            # where the photo is sampled)
            pixels[k] += eye_shift(face, view, cam, pixels[k], hidden[k], ears)
        dist = sil.get(view)
        if dist is not None:
            h, w = dist.shape
            c = np.clip(np.round(pixels[k, :, 0]), 0, w - 1).astype(np.int64)
            r = np.clip(np.round(pixels[k, :, 1]), 0, h - 1).astype(np.int64)
            margin, fade = SILHOUETTE_MARGIN * h, SILHOUETTE_FADE * h
            inside[k] = np.clip((dist[r, c] - margin) / fade, 0.0, 1.0)
            person[k] = inside[k]
            rim[k] = np.clip((dist[r, c] - RIM_MARGIN * h) / (RIM_FADE * h), 0.0, 1.0)
            if view != "front":
                inside[k] *= profile_weight(dist, view, pixels[k])
        if view != "front":
            inside[k] *= ear_ring_weight(face, view, cam, pixels[k])
    # the face region's outline in a profile is its profile line, guarded already
    # (:data:`PROFILE_MARGIN`); the rim is the hair's and the back's
    rim[:, face_vertices(face)] = 1.0
    seen = angle_weight(cos) * ~hidden
    weight = seen * inside
    wide = seen * person
    weight[0, ears] = 0.0
    wide[0, ears] = 0.0
    front = weight[0] > 0
    weight[1:, front_core(face) & front] = 0.0
    sides = mouth_sides(face)
    weight[1, front & (sides < 0)] = 0.0  # the left profile not on the mouth's right side
    weight[2, front & (sides > 0)] = 0.0
    return ViewSamples(normals, cos, hidden, inside, pixels, weight, wide, rim)
