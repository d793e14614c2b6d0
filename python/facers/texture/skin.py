"""Skin is not clothing, the hair layer's nape is hair, and the inside of the mouth is dark.

**The neck.** The photos show the person's clothes below the neck (the FRLL studio's white
T-shirts); the fitted neck reaches further down than the skin does. Below the chin, a photo
gives no colour where it shows something bright that is not skin (:func:`clothing`): a
pixel whose chroma (Cr, Cb of YCrCb) lies more than :data:`CLOTHING_CHROMA` robust deviations
from the face's skin in that photo and whose luma is at least :data:`CLOTHING_LUMA` of the
skin's (dark non-skin is hair or shadow and stays), or whose luma lies more than
:data:`CLOTHING_BRIGHT` robust deviations above the skin's, whatever its chroma. Those
vertices are then filled from the skin above them
(:func:`facers.texture.fill.screened_fill`): the neck continues as skin.

**The nape.** The hair layer (:mod:`facers.fit.hair`, "Hair down the nape") raises the back
of the neck where the profiles show hair hanging behind it; the raised surface's sides face
the profiles' cameras, which see through the (missing) hair there onto the neck's skin, and its
back faces no camera. Textured from those pixels and filled from the neck beside it, the nape
came out skin-coloured and streaky: at ±45° a swollen neck instead of hair (FRLL 010, 001,
007, 013). A photo now gives a vertex of the hair layer (raised by more than
:data:`HAIR_FILL_MIN` of the head height) below the ears' bottoms and behind their plane
nothing where its colour lies less than :data:`NAPE_HAIR_SHARE` of the way from the face's
skin colour in that photo to the hair's (the head above the ears' tops, behind their plane)
(:func:`nape_skin`), and the fill continues the hair layer from the hair layer only
(:func:`facers.texture.fill.within_parts`): the back of the head's hair, which the profiles
see, and the hair the profiles show behind the neck. Measured on all 50 FRLL-50 subjects,
re-textured on the same fits (``benches/eval_novel_view.py ../shared/faces/frll50 --fits ...
--jobs 1 --check-eyes``, 2026-12-24): NCC at ±45° 0.578 → 0.590 (median 0.587 → 0.606; main
without the nape's hair 0.595 / 0.614), 24 views better by more than 0.02, 3 worse (105 L
0.46 → 0.42, its placement moved; 099 L 0.37 → 0.34; 003 R 0.64 → 0.61, whose nape is now
hair-dark where the photo shows the neck between the strands); views more than 0.05 below main
17 → 8 (010 L 0.63 / 0.48 → 0.50, 001 L 0.50 / 0.37 → 0.38, 013 L 0.90 / 0.80 → 0.83, 007 R
0.79 / 0.69 → 0.80); IoU 0.8997 → 0.8999 (the placement; the geometry is the same), PSNR
through the three cameras 23.02 / 22.87 / 23.57 dB unchanged. The fill from the hair alone
(without the colour test) changed nothing (8 subjects: NCC 0.580 → 0.580): the nape's
vertices are textured, at full weight, by the profile seeing the neck's skin through them.
With :data:`NAPE_HAIR_SHARE` 0.75 all 50 gave NCC 0.590 (median 0.602) and IoU 0.898 (029 R's
placement lost: 0.896 → 0.721).

**The mouth.** No photo sees inside the mouth (the front photo shows the lips in front of it):
skin vertices between the mouth corners, near the lips and hidden from the front camera
(:func:`mouth_inside`) take a dark colour, so an open jaw shows a dark mouth.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from ..face import Face
from ..fit.mesh import ears_depth
from ..fit.mesh import skin as skin_vertices
from .delight import face_vertices
from .views import ViewSamples

__all__ = [
    "CLOTHING_BRIGHT",
    "CLOTHING_CHROMA",
    "CLOTHING_LUMA",
    "HAIR_FILL_MIN",
    "NAPE_HAIR_SHARE",
    "clothing",
    "hair_layer",
    "mouth_inside",
    "nape_skin",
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
#: A vertex the hair layer raised by more than this fraction of the head height is hair
#: (:func:`hair_layer`): the nape's test (:func:`nape_skin`) and the fill
#: (:func:`facers.texture.compose.compose`: the hair continues from the hair).
HAIR_FILL_MIN = 0.01
#: A photo textures the hair layer's nape where its colour lies at least this share of the
#: way from the face's skin colour to the hair's (:func:`nape_skin`).
NAPE_HAIR_SHARE = 0.5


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


def hair_layer(face: Face) -> NDArray[np.bool_] | None:
    """(N,) the vertices the hair layer raised by more than :data:`HAIR_FILL_MIN` of the head
    height (:attr:`facers.face.Face.hair`), or None for a face without the layer (or with none
    raised)."""
    if face.hair is None:
        return None
    v = np.asarray(face.skull, np.float64)
    lm = face.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    out: NDArray[np.bool_] = np.linalg.norm(face.hair, axis=1) > HAIR_FILL_MIN * height
    return out if out.any() else None


def nape_skin(
    face: Face, vs: ViewSamples, colours: NDArray[np.float64], hair: NDArray[np.bool_]
) -> NDArray[np.bool_]:  # fmt: skip
    """(3, N) where a photo shows skin at a vertex of the hair layer's nape (module
    docstring, "The nape"). ``colours``: (3, N, 3) each photo's (low-passed) colour at each
    vertex; ``hair``: (N,) :func:`hair_layer`."""
    v = np.asarray(face.skull, np.float64)
    lm = face.landmarks
    ear_z = ears_depth(v, lm)
    ear_bottom = float(np.mean([v[lm[k], 1] for k in ("ear_bottom_L", "ear_bottom_R")]))
    ear_top = float(np.mean([v[lm[k], 1] for k in ("ear_top_L", "ear_top_R")]))
    nape = hair & (v[:, 1] < ear_bottom) & (v[:, 2] < ear_z)
    region = face_vertices(face)
    # the hair's colour: the head above the ears' tops, behind their plane (the hair layer
    # itself may be thin there: sleek hair)
    crown = (v[:, 1] > ear_top) & (v[:, 2] < ear_z) & ~region
    out = np.zeros((3, face.n_vertices), bool)
    for k in range(3):
        skin_ref = region & (vs.weight[k] > 0.5)
        hair_ref = crown & (vs.weight[k] > 0.5)
        if skin_ref.sum() < 30 or hair_ref.sum() < 30 or not nape.any():
            continue
        skin = np.median(colours[k, skin_ref], axis=0)
        hair_colour = np.median(colours[k, hair_ref], axis=0)
        # how far each colour lies from the skin's towards the hair's (0 skin, 1 hair)
        axis = hair_colour - skin
        share = (colours[k, nape] - skin) @ axis / max(float(axis @ axis), 1.0)
        out[k, np.flatnonzero(nape)[share < NAPE_HAIR_SHARE]] = True
    return out
