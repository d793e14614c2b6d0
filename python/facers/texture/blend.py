"""The Burt–Adelson multiresolution spline (SPEC §2.3) on the surface: each photo's frequency
bands blended with its label mask blurred to the band's scale, then summed.

A photo's image splits into bands (:func:`photo_bands`): a **detail** band, the photo less
its Gaussian blur at :data:`DETAIL_SIGMA` of its height (eyelashes, pores, hair strands:
sampled at every texel), and **coarse** bands, differences of further Gaussian blurs each
twice as wide (:data:`BAND_SIGMAS`), and their low-pass rest (sampled at the mesh's vertices:
they vary slowly across a triangle). Each photo's label mask (:mod:`.selection`) is blurred on
the mesh as far as its band reaches (:func:`band_weights`: a heat diffusion over the vertex
graph, :data:`BAND_STEPS` steps per band), limited to where the photo may texture the surface,
and normalized over the photos; then, as in Burt and Adelson's ``LS_l = Σ G_l(M_v) · L_l(I_v)``,

    colour = Σ_v W_v,0 · detail_v + Σ_l Σ_v W_v,l · band_v,l

so fine detail switches between photos over a triangle or two and the low frequencies (the
exposure, the light) over a wide blend: no seam, no ghost. Blurring on the mesh rather than in
the texture makes the blend blind to the atlas: islands that touch on the face but not in the
texture get the same colours on both sides of their border.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from .fill import diffuse
from .selection import NONE

__all__ = [
    "BAND_SIGMAS",
    "BAND_STEPS",
    "DETAIL_SIGMA",
    "PhotoBands",
    "band_weights",
    "photo_bands",
    "sample",
]

#: The detail band's Gaussian, a fraction of the photo's height (≈ 4 px at 1350²: the mesh's
#: edges are about twice that there, so the coarse bands are smooth across a triangle).
DETAIL_SIGMA = 0.003
#: The coarse bands' Gaussians, fractions of the photo's height (each twice the last); the
#: last blur is the low-pass rest.
BAND_SIGMAS = (0.006, 0.012, 0.024)
#: Diffusion steps of the label masks per band: detail, then each coarse band and the rest
#: (about ring radius² per band: the reach doubles from band to band).
BAND_STEPS = (1, 4, 16, 64, 160)


@dataclass(frozen=True, eq=False)
class PhotoBands:
    """A photo split into bands (module docstring).

    Attributes
    ----------
    detail : (H, W, 3) uint8
        The detail band plus 128, clipped to [0, 255] (a warp samples uint8 images).
    blurs : list of (H, W, 3) float32
        The photo blurred at :data:`DETAIL_SIGMA`, then at each of :data:`BAND_SIGMAS`.
    """

    detail: NDArray[np.uint8]
    blurs: list[NDArray[np.float32]]


def photo_bands(photo: NDArray[np.uint8]) -> PhotoBands:
    """The bands of ``photo`` (module docstring)."""
    h = photo.shape[0]
    f = photo.astype(np.float32)
    blurs = []
    prev = f
    done = 0.0
    for s in (DETAIL_SIGMA, *BAND_SIGMAS):
        sigma = s * h
        # blur the previous level by what is missing: Gaussians add in quadrature
        step = float(np.sqrt(max(sigma**2 - done**2, 0.25)))
        prev = cv2.GaussianBlur(prev, (0, 0), step)
        blurs.append(prev)
        done = sigma
    detail = np.clip(np.round(f - blurs[0] + 128.0), 0, 255).astype(np.uint8)
    return PhotoBands(detail, blurs)


def sample(image: NDArray[np.float32], pixels: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, C) bilinear samples of ``image`` (H, W, C) at ``pixels`` (n, 2) (col, row), clamped
    to the border."""
    xy = np.asarray(pixels, np.float32).reshape(-1, 1, 2)
    out = cv2.remap(image, xy[:, :, 0].copy(), xy[:, :, 1].copy(), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return np.asarray(out, np.float64).reshape(len(xy), -1)


def band_weights(
    label: NDArray[np.int64], allowed: NDArray[np.float64], step: csr_matrix
) -> list[NDArray[np.float64]]:
    """Per band (:data:`BAND_STEPS`), the (3, N) weights of the photos: each photo's label mask
    diffused over the mesh that far, times where the photo may texture (``allowed``, (3, N),
    0 where it may not), normalized over the photos (all 0 where none may)."""
    views = allowed.shape[0]
    masks = np.stack([(label == k).astype(np.float64) for k in range(views)], axis=1)
    masks[label == NONE] = 0.0
    out = []
    done = 0
    cur = masks
    for steps in BAND_STEPS:
        cur = diffuse(cur, step, steps - done)
        done = steps
        w = cur.T * (allowed > 0)
        total = w.sum(axis=0)
        out.append(np.where(total > 1e-9, w / np.maximum(total, 1e-12), 0.0))
    return out
