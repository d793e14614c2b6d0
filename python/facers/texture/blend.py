"""The Burt–Adelson multiresolution spline (SPEC §2.3) on the surface: each photo's frequency
bands blended with its label mask blurred to the band's scale, then summed.

A photo's image splits into bands (:func:`photo_bands`): a **detail** band, the photo less
its Gaussian blur at :data:`DETAIL_SIGMA` of its height (eyelashes, pores, hair strands:
sampled at every texel), and **coarse** bands, differences of further Gaussian blurs each
twice as wide (:data:`COARSE_BANDS` levels of the photo's Gaussian pyramid), and their
low-pass rest (sampled at the mesh's vertices:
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

from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from .. import _core
from .fill import diffuse, fill_image
from .selection import NONE

__all__ = [
    "BAND_STEPS",
    "COARSE_BANDS",
    "DETAIL_SIGMA",
    "WIDE_STEPS",
    "PhotoBands",
    "band_weight_levels",
    "band_weights",
    "detail_level",
    "photo_bands",
    "sample",
    "without_background",
]

#: The detail band's scale, a fraction of the photo's height (≈ 9 px at 1350², about the
#: mesh's edges there: the coarse bands, sampled at the vertices, are smooth across a triangle
#: and what varies faster is in the detail band; at 0.003 the frequencies between 4 px and
#: the vertex spacing were lost: 3/4-view NCC 0.254 against 0.240 on 3 FRLL subjects). The
#: bands are levels of the photo's Gaussian pyramid: the detail band is the photo less its
#: level ``L`` expanded back (level l blurs by about 0.58 · 2^l px), with ``L`` the level whose
#: blur is nearest this.
DETAIL_SIGMA = 0.007
#: How many coarse bands (differences of consecutive pyramid levels from ``L`` on), the last
#: level being the low-pass rest.
COARSE_BANDS = 3
#: Diffusion steps of the label masks per band: detail, then each coarse band and the rest
#: (about ring radius² per band: the reach doubles from band to band).
BAND_STEPS = (1, 4, 16, 64, 160)
#: The bands of at least this many diffusion steps (the widest three: the exposure, the light
#: and the coarsest shapes, 18 px and more at 1350²) are gated by where a photo sees the
#: person, not by the guards that keep a profile's features off the face
#: (:func:`band_weight_levels`). 16 rather than 64 (the widest two): on all 50 FRLL-50 fits
#: (main fa0f00c's, re-textured, ``benches/eval_novel_view.py ... --check-eyes``, 2026-12-25)
#: NCC at ±45° 0.6754 -> 0.6760 (median 0.6837 -> 0.6842; every view within ±0.006), PSNR
#: front / left / right 23.952 / 23.211 / 23.771 -> 23.979 / 23.223 / 23.784 dB (42 / 43 / 46
#: of the 50 subjects up, none down by more than 0.02 dB).
WIDE_STEPS = 16


@dataclass(frozen=True, eq=False)
class PhotoBands:
    """A photo split into bands (module docstring).

    Attributes
    ----------
    detail : (H, W, 3) uint8
        The detail band plus 128, clipped to [0, 255] (a warp samples uint8 images).
    levels : list of (h, w, 3) float32
        The Gaussian pyramid's levels ``L`` … ``L + COARSE_BANDS`` (each half the last).
    first : int
        ``L``: the pyramid level of ``levels[0]``.
    """

    detail: NDArray[np.uint8]
    levels: list[NDArray[np.float32]]
    first: int

    def at(self, pixels: NDArray[np.float64]) -> NDArray[np.float64]:
        """(levels, n, 3): every level sampled at the photo pixels (n, 2) (col, row)."""
        return np.stack([
            sample(img, pixels / 2.0 ** (self.first + k)) for k, img in enumerate(self.levels)
        ])  # fmt: skip


def detail_level(height: int) -> int:
    """The pyramid level of the detail band for photos ``height`` pixels high."""
    sigma = DETAIL_SIGMA * height
    return int(np.clip(round(np.log2(max(sigma, 0.58) / 0.58)), 1, 6))


def photo_bands(photo: NDArray[np.uint8], person: NDArray[np.bool_] | None = None) -> PhotoBands:
    """The bands of ``photo`` (module docstring). ``person``: (H, W) the person's silhouette in
    it; the background is then replaced by a smooth extension of the person's colours
    (:func:`without_background`) first, so that no band mixes the backdrop into the hair, the
    crown or the ears near the outline."""
    first = detail_level(photo.shape[0])
    photo_f = photo.astype(np.float32) if person is None else without_background(photo, person)
    cur: NDArray[Any] = photo_f
    sizes = [(cur.shape[1], cur.shape[0])]
    levels: list[NDArray[np.float32]] = []
    for lv in range(1, first + COARSE_BANDS + 1):
        w, h = sizes[-1]
        cur = cv2.pyrDown(cur, dstsize=((w + 1) // 2, (h + 1) // 2))
        sizes.append((cur.shape[1], cur.shape[0]))
        if lv >= first:
            levels.append(np.asarray(cur, np.float32))
    up: NDArray[Any] = levels[0]
    for lv in range(first - 1, -1, -1):
        up = cv2.pyrUp(up, dstsize=sizes[lv])
    # clip(round(photo_f - up + 128), 0, 255) as uint8, the same float32 operations in one
    # Rust pass (numpy made five over the photo)
    h, w = photo_f.shape[:2]
    detail = _core.detail_band(
        np.ascontiguousarray(photo_f, np.float32).reshape(h, w, -1),
        np.ascontiguousarray(up, np.float32).reshape(h, w, -1),
    ).reshape(photo_f.shape)
    return PhotoBands(detail, levels, first)


#: :func:`without_background` extends the person's colours at this fraction of the photo's size.
_FILL_SCALE = 0.125


def without_background(photo: NDArray[np.uint8], person: NDArray[np.bool_]) -> NDArray[np.float32]:
    """(H, W, 3) float32 ``photo`` with the pixels outside ``person`` replaced by a smooth
    extension of the pixels inside (push–pull, :func:`facers.texture.fill.fill_image`, at
    :data:`_FILL_SCALE` of the size: the extension is smooth anyway)."""
    img = photo.astype(np.float32)
    if person.all() or not person.any():
        return img
    h, w = person.shape
    small = (max(1, round(w * _FILL_SCALE)), max(1, round(h * _FILL_SCALE)))
    m8 = person.astype(np.uint8)
    sm = cv2.resize(m8.astype(np.float32), small, interpolation=cv2.INTER_AREA)
    masked = cv2.bitwise_and(photo, photo, mask=m8)
    si = cv2.resize(masked, small, interpolation=cv2.INTER_AREA).astype(np.float32)
    mean = (si / np.maximum(sm, 1e-6)[:, :, None]).astype(np.float32)
    filled = fill_image(mean, sm > 0.5)
    up = cv2.resize(filled, (w, h), interpolation=cv2.INTER_LINEAR)
    # np.copyto(where=) at a fifth of the time
    out = cv2.copyTo(up, (~person).view(np.uint8), img)
    return np.asarray(out, np.float32)


def sample(image: NDArray[np.float32], pixels: NDArray[np.float64]) -> NDArray[np.float64]:
    """(n, C) bilinear samples of ``image`` (H, W, C) at ``pixels`` (n, 2) (col, row), clamped
    to the border."""
    xy = np.asarray(pixels, np.float32).reshape(-1, 1, 2)
    out = cv2.remap(image, xy[:, :, 0].copy(), xy[:, :, 1].copy(), cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
    return np.asarray(out, np.float64).reshape(len(xy), -1)


def band_weights(
    label: NDArray[np.int64], allowed: NDArray[np.float64], step: csr_matrix,
    wide: NDArray[np.float64] | None = None,
) -> list[NDArray[np.float64]]:  # fmt: skip
    """Per band (:data:`BAND_STEPS`), the (3, N) weights of the photos: each photo's label mask
    diffused over the mesh that far, times where the photo may texture (``allowed``, (3, N),
    0 where it may not; for the widest bands ``wide``: :func:`band_weight_levels`),
    normalized over the photos (all 0 where none may)."""
    return list(band_weight_levels(label, allowed, step, wide))


def band_weight_levels(
    label: NDArray[np.int64], allowed: NDArray[np.float64], step: csr_matrix,
    wide: NDArray[np.float64] | None = None,
) -> Iterator[NDArray[np.float64]]:  # fmt: skip
    """:func:`band_weights` one band at a time (the detail band's first).

    ``wide`` (3, N): where each photo may give the widest bands (those of
    :data:`WIDE_STEPS` steps or more: the light and the exposure, no feature), default
    ``allowed``. A profile may give no detail and no feature band in the middle of the face,
    next to its profile line or around its ear (:mod:`.views`: its features would land
    there as a second nose, lip or ear), but its diffused mask stopping there in every band
    at once made a hard edge across the blend: FRLL 087 R, a vertical edge on the cheek
    beside the nose, where the profile's widest bands met the middle of the face at half
    weight. Gated by where the photo sees the person instead, the widest bands fade as their
    masks diffuse. On 8 FRLL-50 subjects (087, 096, 061, 005, 017, 044, 003, 021), the
    blended colour's jump across the guards' edges over the jump across the edges a ring
    away: 1.23 on main; with the consistency test (:func:`.selection.consistency`, whose
    faded weights are guards too) 1.31 gated by the guards, 1.23 with ``wide`` from 64
    steps, 1.13 from 16 (:data:`WIDE_STEPS` since 2026-12-25). The seam ratios on all 50
    were unchanged by ``wide`` (front|left 0.188 -> 0.186, front|right 0.189 -> 0.186,
    left|right 0.468 -> 0.467; on main fa0f00c's fits one subject has a left|right join of
    10 edges or more, 016, 0.084)."""
    views = allowed.shape[0]
    masks = np.stack([(label == k).astype(np.float64) for k in range(views)], axis=1)
    masks[label == NONE] = 0.0
    narrow = allowed > 0
    broad = narrow if wide is None else wide > 0
    done = 0
    cur = masks
    for steps in BAND_STEPS:
        cur = diffuse(cur, step, steps - done)
        done = steps
        w = cur.T * (broad if steps >= WIDE_STEPS else narrow)
        total = w.sum(axis=0)
        yield np.where(total > 1e-9, w / np.maximum(total, 1e-12), 0.0)
