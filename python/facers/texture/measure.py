"""How faithful a texture is: renders through the photos' own cameras against the photos."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..face import Face
from ..fit.mesh import skin
from ..render import Light, render
from .delight import photo_camera, photo_light

__all__ = [
    "JOINS",
    "PSNR_REGION_DEPTH",
    "SEAM_SIGMA",
    "SEAM_STEP",
    "JoinSides",
    "atlas_seam_floor",
    "atlas_seam_ratios",
    "faithfulness",
    "join_sides",
    "psnr_region",
]


#: The face region's back (:func:`psnr_region`): this many outer-eye-corner distances behind
#: the outer eye corners, where the ears' fronts were on FRLL-50's fits (median 0.76, half
#: of them within 0.65–0.83).
PSNR_REGION_DEPTH = 0.76


def psnr_region(face: Face) -> NDArray[np.bool_]:
    """(N,) the vertices :func:`faithfulness` measures (``region="face"``): skin from the chin
    to a little above the brows, in front of :data:`PSNR_REGION_DEPTH` outer-eye-corner
    distances behind the eye corners. Its back was the ears' front
    (:func:`facers.texture.delight.face_vertices`), so an ear registered farther back made
    the region larger (more of the cheek at a grazing angle) and its PSNR lower: FRLL 067's
    front 30.9 dB, ears 0.17 of the head height too far forward, fell to 20.6 dB with them
    in place; now the region follows the eyes only."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    eyes = v[[lm["eye_outer_L"], lm["eye_outer_R"]]]
    z0 = float(eyes[:, 2].min()) - PSNR_REGION_DEPTH * abs(float(eyes[0, 0] - eyes[1, 0]))
    y0 = v[lm["chin"], 1]
    y1 = max(v[lm["brow_inner_L"], 1], v[lm["brow_inner_R"], 1]) + 0.1
    out: NDArray[np.bool_] = skin(face) & (v[:, 1] >= y0) & (v[:, 1] <= y1) & (v[:, 2] > z0)
    return out


def faithfulness(
    face: Face, region: str = "face", erode: int = 3, images: dict[str, Any] | None = None
) -> dict[str, float]:
    """PSNR (dB) of the textured ``face`` rendered through each photo's camera with that
    photo's light (:func:`photo_light`: unlit unless the texture is de-lit) against that
    normalized photo.

    Parameters
    ----------
    face : Face
        Textured (:func:`apply_texture`).
    region : {"face", "silhouette"}
        ``"face"``: the pixels of the face region (:func:`psnr_region`: chin to above the
        brows, in front of the cheeks' back); ``"silhouette"``: every pixel the fitted mesh
        covers. Either eroded by ``erode`` pixels (the silhouette's own error is the fit's,
        not the texture's).
    images : dict, optional
        Filled with each view's render (for looking at).

    Returns
    -------
    dict view -> float
        For ``front``, ``left``, ``right``.
    """
    if face.texture is None:
        raise InputError("face: not textured (call facers.texture.apply_texture first)")
    if region not in ("face", "silhouette"):
        raise InputError(f"region: expected 'face' or 'silhouette', got {region!r}")
    out = {}
    kernel = np.ones((2 * erode + 1, 2 * erode + 1), np.uint8)
    sel_v = psnr_region(face) if region == "face" else None
    for view in ("front", "left", "right"):
        cam = photo_camera(face, view)
        img, depth = render(
            face, camera=cam, light=photo_light(face, view), cull_backfaces=True,
            fade=False, return_depth=True,
        )  # fmt: skip
        inside = np.isfinite(depth)
        if sel_v is not None:
            tex = np.array([[[0, 0, 0], [255, 255, 255]]], np.uint8)
            uv = np.where(sel_v[:, None], [0.75, 0.5], [0.25, 0.5]).astype(np.float32)
            mask_img = render(
                face.vertices, face.triangles, camera=cam, texture=tex, uv=uv,
                light=Light.unlit(), cull_backfaces=True,
            )  # fmt: skip
            inside &= mask_img[:, :, 0] > 127
        inside = cv2.erode(inside.astype(np.uint8), kernel).astype(bool)
        if not inside.any():
            raise InputError(f"face: the {view} render covers no pixel of the region")
        d = img[inside].astype(np.float64) - face.photos[view][inside].astype(np.float64)
        out[view] = float(10.0 * np.log10(255.0**2 / max(float(np.mean(d * d)), 1e-12)))
        if images is not None:
            images[view] = img
    return out


#: The Gaussian (photo pixels) that both sides of :func:`atlas_seam_ratios` are low-passed by
#: (the texture by as many texels): the mean colour either side of a join, as the mosaic's
#: measure takes the means of 3-column bands.
SEAM_SIGMA = 1.5
#: How far either side of a join :func:`atlas_seam_ratios` compares the colours (photo pixels).
SEAM_STEP = 1.5
#: The joins :func:`atlas_seam_ratios` measures, by the photos on either side.
JOINS = {"front|left": (0, 1), "front|right": (0, 2), "left|right": (1, 2)}


def atlas_seam_ratios(face: Face, composed: Any) -> dict[str, float]:
    """The seam figure at each join of an atlas texture (as :func:`facers.texture.seam_ratios`
    for the mosaic): across every mesh edge whose two vertices the seam search gave to
    different photos (a join), the mean absolute colour difference between the points
    :data:`SEAM_STEP` photo pixels either side of the edge's midpoint, in the blended texture
    over that in the plain join (each side wholly from its own photo: Fig. 4a). Both are
    low-passed by :data:`SEAM_SIGMA` (the means either side of a join). 0: no jump left; 1:
    the plain join's. Joins of fewer than 10 edges are left out.

    ``composed``: the :class:`facers.texture.compose.Composed` the texture was made from."""
    out = {}
    for name, s in _join_samples(face, composed).items():
        blended = float(np.abs(s.texture[0] - s.texture[1]).mean())
        out[name] = blended / max(s.plain_jump, 1e-9)
    return out


def atlas_seam_floor(face: Face, composed: Any) -> dict[str, float]:
    """What :func:`atlas_seam_ratios` gives a join that adds no jump of its own: per join, the
    mean of the two photos' own jumps between the same points (each photo alone on both
    sides, where nothing switches) over the plain join's jump. The ratio's denominator is the
    plain join's jump, which is mostly the skin's own variation between the two sample points
    when the photos agree, and no blend takes that variation out of the numerator: a blended
    ratio at or under this floor has added no jump to what the photos themselves show there
    (synthetic subjects, whose de-lit photos agree closely, score about 0.45–0.6 here)."""
    out = {}
    for name, s in _join_samples(face, composed, own=True).items():
        own = float(np.mean([np.abs(x[0] - x[1]).mean() for x in s.own]))
        out[name] = own / max(s.plain_jump, 1e-9)
    return out


@dataclass(frozen=True)
class _JoinSamples:
    """Low-passed colours either side of one join: ``texture`` (the blended texture), ``own``
    (each of the join's two photos, at both sides' points), ``plain_jump`` (the plain join's
    mean jump: each side from its own photo)."""

    texture: tuple[NDArray[np.float64], NDArray[np.float64]]
    own: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]
    plain_jump: float


@dataclass(frozen=True)
class JoinSides:
    """What :func:`atlas_seam_ratios` needs of one join besides the texture: the texture
    positions (col, row) of the points either side (``q``), the low-passed photos there
    (``own``, only if asked) and the plain join's mean jump."""

    q: tuple[NDArray[np.float64], NDArray[np.float64]]
    own: tuple[tuple[NDArray[np.float64], NDArray[np.float64]], ...]
    plain_jump: float


def join_sides(
    face: Face, label: NDArray[np.int64], atlas: Any, pixels: NDArray[np.float64],
    photos: list[NDArray[np.uint8]], size: tuple[int, int], own: bool = False,
) -> dict[str, JoinSides]:  # fmt: skip
    """Per join (:data:`JOINS`), its :class:`JoinSides`: all :func:`atlas_seam_ratios`
    computes before it looks at the texture, from ``face``'s triangles, the photo texturing
    each vertex ``label`` (N,), the ``atlas``, the vertices' photo ``pixels`` (3, N, 2), the
    ``photos`` textured from and the texture's ``size`` (width, height) alone. So the texture
    stage makes it beside its last steps (:func:`facers.texture.compose.compose`); the
    ratios are the same."""
    t = np.asarray(face.triangles, np.int64)
    w, h = size
    uv_px = np.asarray(atlas.uv, np.float64) * [w, h] - 0.5
    out = {}
    for name, (a, b) in JOINS.items():
        sides: list[list[Any]] = [[], []]  # per side: (triangle, corner i, corner j, t)
        for c in range(3):
            i, j = t[:, c], t[:, (c + 1) % 3]
            sel = ((label[i] == a) & (label[j] == b)) | ((label[i] == b) & (label[j] == a))
            if not sel.any():
                continue
            tri = np.flatnonzero(sel)
            ii, jj = i[sel], j[sel]
            # orient every edge from photo a's vertex to photo b's
            flip = label[ii] == b
            ii, jj = np.where(flip, jj, ii), np.where(flip, ii, jj)
            ci = np.where(flip, (c + 1) % 3, c)
            cj = np.where(flip, c, (c + 1) % 3)
            length = np.linalg.norm(pixels[a, jj] - pixels[a, ii], axis=1)
            d = np.clip(SEAM_STEP / np.maximum(length, 1e-6), 0.0, 0.5)
            for k, frac in enumerate((0.5 - d, 0.5 + d)):
                sides[k].append((tri, ii, jj, ci, cj, frac))
        if not sides[0] or sum(len(x[0]) for x in sides[0]) < 10:
            continue
        qs: list[NDArray[np.float64]] = []
        in_photo: dict[int, list[NDArray[np.float64]]] = {a: [], b: []}
        for k in (0, 1):
            tri, ii, jj, ci, cj, frac = (np.concatenate(x) for x in zip(*sides[k], strict=True))
            f = frac[:, None]
            ruv = atlas.uv_triangles[tri]
            at = np.arange(len(tri))
            qs.append((1 - f) * uv_px[ruv[at, ci]] + f * uv_px[ruv[at, cj]])
            for view in (a, b) if own else ((a, b)[k],):
                p = (1 - f) * pixels[view, ii] + f * pixels[view, jj]
                in_photo[view].append(_blurred_samples(photos[view], p, SEAM_SIGMA))
        # the plain join: side 0 from photo a, side 1 from photo b (its last samples, whether
        # or not b was also sampled on side 0)
        plain = float(np.abs(in_photo[a][0] - in_photo[b][-1]).mean())
        out[name] = JoinSides(
            q=(qs[0], qs[1]),
            own=tuple((x[0], x[1]) for x in in_photo.values()) if own else (),
            plain_jump=plain,
        )
    return out


def _join_samples(face: Face, composed: Any, own: bool = False) -> dict[str, _JoinSamples]:
    """Per join, the samples of :class:`_JoinSamples` (``own`` only if asked: the plain
    join needs each photo on its own side alone). The :func:`join_sides` the texture stage
    made beside its last steps (``composed.seam_sides``), else made here."""
    h, w = composed.image.shape[:2]
    made = getattr(composed, "seam_sides", None)
    if own or made is None:
        sides = join_sides(face, composed.label, composed.atlas, composed.samples.pixels,
                           composed.photos, (w, h), own)  # fmt: skip
    else:
        sides = made.result() if hasattr(made, "result") else made
    if not sides:
        return {}
    # the texture blurred once, whole: every join's two sides sample most of it (a crop per
    # side blurred it four times over); the same values as :func:`_blurred_samples`' crops
    blurred = _blurred(composed.image, SEAM_SIGMA * composed.texels_per_pixel)
    out = {}
    for name, s in sides.items():
        texture = (_sample(blurred, s.q[0]), _sample(blurred, s.q[1]))
        out[name] = _JoinSamples(texture=texture, own=s.own, plain_jump=s.plain_jump)
    return out


#: :func:`_blurred_samples`' boxes start at a multiple of this many columns.
_LANE_ALIGN = 64


def _blurred_samples(image: NDArray[np.uint8], px: Any, sigma: float) -> NDArray[np.float64]:
    """(n, C) bilinear samples (clamped to the border) at ``px`` (n, 2) (col, row) of ``image``
    (H, W, C) as float32 blurred by a Gaussian of ``sigma`` pixels: the blur of just the
    points' bounding box and the kernel's reach around it (the blur of a pixel depends on its
    neighbours within the kernel only, so these are the whole image's blur's values)."""
    xy = np.asarray(px, np.float32).reshape(-1, 2)
    h, w = image.shape[:2]
    if not len(xy):
        return np.zeros((0, image.shape[2] if image.ndim == 3 else 1))
    # OpenCV's kernel for float images reaches 4 sigma (rounded up), the bilinear taps 1 more;
    # the box of the points clamped to the image (where the samples clamp). Its filters run
    # along the rows in vector lanes and finish a row's last columns one by one, which may
    # round differently: so the box starts at a multiple of _LANE_ALIGN columns (the lanes
    # fall where they fall in the whole image) and ends at the image's last column or
    # _LANE_ALIGN columns beyond what is sampled (its own last columns are not sampled).
    reach = int(np.ceil(4.0 * sigma)) + 3
    inside = np.clip(np.nan_to_num(xy), [0, 0], [w - 1, h - 1])
    lo = np.floor(inside.min(axis=0)).astype(np.int64) - reach
    hi = np.ceil(inside.max(axis=0)).astype(np.int64) + reach + 1
    c0, r0 = max(0, int(lo[0])) // _LANE_ALIGN * _LANE_ALIGN, max(0, int(lo[1]))
    c1, r1 = int(hi[0]) + _LANE_ALIGN, min(h, int(hi[1]))
    c1 = w if c1 + _LANE_ALIGN >= w else c1
    crop = np.ascontiguousarray(image[r0:r1, c0:c1], np.float32)
    blurred = cv2.GaussianBlur(crop, (0, 0), sigma)
    # the crop's offset subtracted in float32: exact, so the samples' weights are the same
    local = xy - np.array([c0, r0], np.float32)
    out: NDArray[np.float64] = _sample(blurred, local)
    return out


def _blurred(image: NDArray[np.uint8], sigma: float) -> NDArray[np.float32]:
    """``image`` as float32 blurred by a Gaussian of ``sigma`` pixels, whole (what
    :func:`_blurred_samples` samples)."""
    return np.asarray(cv2.GaussianBlur(np.asarray(image, np.float32), (0, 0), sigma), np.float32)


def _sample(image: Any, px: Any) -> Any:
    xy = np.asarray(px, np.float32).reshape(-1, 1, 2)
    got = cv2.remap(np.asarray(image, np.float32), xy[:, :, 0].copy(), xy[:, :, 1].copy(),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return np.asarray(got, np.float64).reshape(len(xy), -1)
