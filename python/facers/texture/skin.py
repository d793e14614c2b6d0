"""Skin is not clothing, and the inside of the mouth is dark.

**The neck.** The photos show the person's clothes below the neck (the FRLL studio's white
T-shirts); the fitted neck reaches further down than the skin does. Below the chin, a photo
gives no colour where it shows something bright that is not skin (:func:`skin_allowed`): a
pixel whose chroma (Cr, Cb of YCrCb) lies more than :data:`CLOTHING_CHROMA` robust deviations
from the face's skin in that photo and whose luma is at least :data:`CLOTHING_LUMA` of the
skin's (dark non-skin is hair or shadow and stays), or whose luma lies more than
:data:`CLOTHING_BRIGHT` robust deviations above the skin's, whatever its chroma. Those
vertices are then filled from the skin above them
(:func:`facers.texture.fill.screened_fill`): the neck continues as skin.

**The mouth.** No photo sees inside the mouth (the front photo shows the lips in front of it):
skin vertices between the mouth corners, near the lips and hidden from the front camera
(:func:`mouth_inside`) take a dark colour, so an open jaw shows a dark mouth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..face import Face
from ..fit.mesh import skin as skin_vertices
from .delight import face_vertices
from .views import ViewSamples

__all__ = [
    "CLOTHING_BRIGHT",
    "CLOTHING_CHROMA",
    "CLOTHING_LUMA",
    "clothing",
    "mouth_inside",
    "skin_allowed",
]

#: Robust deviations (MAD × 1.4826) of the face's skin chroma beyond which a pixel is not skin.
CLOTHING_CHROMA = 4.0
#: ... and its luma at least this fraction of the skin's median for it to be clothing.
CLOTHING_LUMA = 0.8
#: A pixel this many robust deviations of luma brighter than the face's skin is clothing
#: whatever its chroma: at the collar the photos' low-pass mixes the white shirt into the
#: neck's skin, and the mixture keeps the skin's tint (FRLL 044's front: luma 155 against
#: the skin's 99 ± 24, chroma 1.5 deviations from it; 096: 89 against 50 ± 15): the neck
#: took the shirt's white. Below the chin the skin is in shadow, darker than the face.
CLOTHING_BRIGHT = 2.0
#: How far behind the mouth corners the mouth's inside reaches (model units).
MOUTH_DEPTH = 0.25
#: The rule applies below the chin landmark, less this (model units).
CHIN_MARGIN = 0.02


def _ycrcb(rgb: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, 3) Y, Cr, Cb (ITU-R 601, as OpenCV) of RGB colours (n, 3) in 0..255."""
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    y = 0.299 * r + 0.587 * g + 0.114 * b
    return np.stack([y, (r - y) * 0.713 + 128.0, (b - y) * 0.564 + 128.0], axis=1)


def clothing(
    face: Face, vs: ViewSamples, colours: NDArray[np.float64]
) -> NDArray[np.bool_]:  # fmt: skip
    """(3, N) where each photo shows clothing at a vertex below the chin (module docstring).
    ``colours``: (3, N, 3) each photo's (low-passed) colour at each vertex."""
    v = np.asarray(face.vertices, np.float64)
    below = v[:, 1] < v[face.landmarks["chin"], 1] - CHIN_MARGIN
    region = face_vertices(face)
    out = np.zeros((3, face.n_vertices), bool)
    for k in range(3):
        ref = region & (vs.weight[k] > 0.5)
        if ref.sum() < 30 or not below.any():
            continue
        ycc = _ycrcb(colours[k])
        skin = ycc[ref]
        med = np.median(skin, axis=0)
        mad = 1.4826 * np.median(np.abs(skin - med), axis=0) + 1.0
        z = np.hypot((ycc[:, 1] - med[1]) / mad[1], (ycc[:, 2] - med[2]) / mad[2])
        tinted = (z > CLOTHING_CHROMA) & (ycc[:, 0] >= CLOTHING_LUMA * med[0])
        out[k] = below & (tinted | (ycc[:, 0] > med[0] + CLOTHING_BRIGHT * mad[0]))
    return out


def skin_allowed(
    face: Face, vs: ViewSamples, colours: NDArray[np.float64]
) -> NDArray[np.float64]:  # fmt: skip
    """(3, N) ``vs.weight`` with the photos that show clothing at a vertex (:func:`clothing`)
    giving it nothing."""
    out = np.array(vs.weight, np.float64)
    out[clothing(face, vs, colours)] = 0.0
    return out


def mouth_inside(face: Face, vs: ViewSamples) -> NDArray[np.bool_]:
    """(N,) skin vertices inside the mouth: between the mouth corners, within 0.06 model units
    above the upper and below the lower lip, at most :data:`MOUTH_DEPTH` behind the mouth
    corners (not the back of the head), hidden from the front camera."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    x0, x1 = v[lm["mouth_corner_R"], 0], v[lm["mouth_corner_L"], 0]
    y0, y1 = v[lm["lower_lip_mid"], 1] - 0.06, v[lm["upper_lip_mid"], 1] + 0.06
    z0 = min(v[lm["mouth_corner_R"], 2], v[lm["mouth_corner_L"], 2]) - MOUTH_DEPTH
    box = (v[:, 0] > x0) & (v[:, 0] < x1) & (v[:, 1] > y0) & (v[:, 1] < y1) & (v[:, 2] > z0)
    out: NDArray[np.bool_] = box & vs.hidden[0] & skin_vertices(face)
    return out
