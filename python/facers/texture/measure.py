"""How faithful a texture is: renders through the photos' own cameras against the photos."""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from ..errors import InputError
from ..face import Face
from ..render import Light, render
from .delight import face_vertices, photo_camera, photo_light

__all__ = ["JOINS", "atlas_seam_ratios", "faithfulness"]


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
        ``"face"``: the pixels of the face region (chin to above the brows, in front of the
        ears); ``"silhouette"``: every pixel the fitted mesh covers. Either eroded by
        ``erode`` pixels (the silhouette's own error is the fit's, not the texture's).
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
    sel_v = face_vertices(face) if region == "face" else None
    for view in ("front", "left", "right"):
        cam = photo_camera(face, view)
        img, depth = render(
            face, camera=cam, light=photo_light(face, view), cull_backfaces=True,
            return_depth=True,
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


#: The joins :func:`atlas_seam_ratios` measures, by the photos on either side.
JOINS = {"front|left": (0, 1), "front|right": (0, 2), "left|right": (1, 2)}


def atlas_seam_ratios(face: Face, composed: Any) -> dict[str, float]:
    """The seam figure at each join of an atlas texture (as :func:`facers.texture.seam_ratios`
    for the mosaic): over the mesh edges whose two vertices the seam search gave to different
    photos (a join), the mean absolute colour difference between the two vertices in the
    blended texture over that in the plain one (each vertex wholly from its own photo, Fig.
    4a). 0: no jump left; 1: the plain join's. Joins with fewer than 10 edges are left out.

    ``composed``: the :class:`facers.texture.compose.Composed` the texture was made from
    (with its ``plain`` reference)."""
    if composed.plain is None:
        raise InputError("composed: made without its plain reference (compose(plain=True))")
    t = np.asarray(face.triangles, np.int64)
    e = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1),
                  axis=0)  # fmt: skip
    label = composed.label
    atlas = composed.atlas
    own = np.full(face.n_vertices, -1)
    own[atlas.vertex[::-1]] = np.arange(len(atlas.vertex))[::-1]  # each vertex's first row
    h, w = composed.image.shape[:2]
    px = np.asarray(atlas.uv, np.float64)[own] * [w, h] - 0.5
    out = {}
    for name, (a, b) in JOINS.items():
        sel = ((label[e[:, 0]] == a) & (label[e[:, 1]] == b)) | (
            (label[e[:, 0]] == b) & (label[e[:, 1]] == a)
        )
        if sel.sum() < 10:
            continue
        jumps = []
        for img in (composed.image, composed.plain):
            c = _sample(img, px)
            jumps.append(float(np.abs(c[e[sel, 0]] - c[e[sel, 1]]).mean()))
        out[name] = jumps[0] / max(jumps[1], 1e-9)
    return out


def _sample(image: Any, px: Any) -> Any:
    xy = np.asarray(px, np.float32).reshape(-1, 1, 2)
    got = cv2.remap(image.astype(np.float32), xy[:, :, 0].copy(), xy[:, :, 1].copy(),
                    cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return np.asarray(got, np.float64).reshape(len(xy), -1)
