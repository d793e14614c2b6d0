"""Geometry and features: similarities, the image pyramid, SIFT-like descriptors and
photometric changes."""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.typing import NDArray

from .options import Stage

# --------------------------------------------------------------------------------------------
# Geometry


def _similarity(src: NDArray[np.float64], dst: NDArray[np.float64]) -> NDArray[np.float64]:
    """The 2 × 3 similarity (rotation, uniform scale, shift) taking ``src`` closest to ``dst``
    in the least-squares sense (points (n, 2))."""
    ms, md = src.mean(0), dst.mean(0)
    s, d = src - ms, dst - md
    den = float((s**2).sum())
    a = float((s * d).sum()) / den
    b = float((s[:, 0] * d[:, 1] - s[:, 1] * d[:, 0]).sum()) / den
    r = np.array([[a, -b], [b, a]])
    return np.hstack([r, (md - r @ ms)[:, None]])


def _apply(m: NDArray[np.float64], pts: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(pts @ m[:, :2].T + m[:, 2], np.float64)


def _invert(m: NDArray[np.float64]) -> NDArray[np.float64]:
    r = np.linalg.inv(m[:, :2])
    return np.hstack([r, (-r @ m[:, 2])[:, None]])


class _Pyramid:
    """A photo's grey levels at halving resolutions (Gaussian-filtered), so that a warp to a
    coarse canonical frame samples a level that is already low-passed."""

    def __init__(self, gray: NDArray[np.float32]) -> None:
        self.levels = [gray]
        while min(self.levels[-1].shape) > 64:
            self.levels.append(np.asarray(cv2.pyrDown(self.levels[-1]), np.float32))

    def warp(self, to_canon: NDArray[np.float64], size: tuple[int, int]) -> NDArray[np.float32]:
        """The canonical frame (``size`` = (width, height)) through ``to_canon`` (photo pixels →
        frame pixels), sampled from the finest level no more than twice as fine as the frame."""
        scale = math.sqrt(abs(float(np.linalg.det(to_canon[:, :2]))))
        level = 0
        while level + 1 < len(self.levels) and scale * 2.0 ** (level + 1) <= 1.0:
            level += 1
        # pixel (i, j) of level L is at (2^L i + (2^L - 1)/2, ...) of level 0 (pyrDown centres)
        f = 2.0**level
        up = np.array([[f, 0.0, (f - 1) / 2], [0.0, f, (f - 1) / 2]])
        m = to_canon @ np.vstack([up, [0.0, 0.0, 1.0]])
        return np.asarray(
            cv2.warpAffine(
                self.levels[level], m, size, flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE
            ),
            np.float32,
        )


# --------------------------------------------------------------------------------------------
# Features

_BINS = 8  # signed gradient orientations, 45° each
_CLIP = 0.2  # SIFT's clip of a normalized descriptor's entries


def _orientation_channels(img: NDArray[np.float32], cell_px: float) -> NDArray[np.float32]:
    """(H, W, 8) gradient magnitude per orientation bin (linear between the two nearest bins),
    each pooled by a Gaussian of half a cell."""
    g = cv2.GaussianBlur(img, (0, 0), 0.6)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    mag, ang = cv2.cartToPolar(gx, gy)  # angle in [0, 2π)
    ang *= np.float32(_BINS / (2 * np.pi))
    lo = ang.astype(np.int32)  # floor: ang >= 0
    frac = ang - lo
    h, w = img.shape
    idx = (np.arange(h * w, dtype=np.int32) * _BINS).reshape(h, w)
    ch = np.zeros(h * w * _BINS, np.float32)
    hi = lo + 1
    hi[hi == _BINS] = 0
    lo[lo == _BINS] = 0  # an angle rounded up to 2π
    ch[idx + lo] = mag - mag * frac  # each pixel's two bins: no index repeats
    ch[idx + hi] += mag * frac
    ch = ch.reshape(h, w, _BINS)
    out = cv2.GaussianBlur(ch, (0, 0), max(0.5, 0.5 * cell_px))
    return np.asarray(out, np.float32).reshape(h, w, _BINS)


def _grid_offsets(cell_px: float, grid: int) -> NDArray[np.float64]:
    c = (np.arange(grid) - (grid - 1) / 2) * cell_px
    gx, gy = np.meshgrid(c, c)
    return np.stack([gx.ravel(), gy.ravel()], axis=1)


def _descriptors(
    ch: NDArray[np.float32], pts: NDArray[np.float64], cell_px: float, grid: int
) -> NDArray[np.float32]:
    """The (n · grid² · 8,) descriptor of ``pts`` (frame pixels): the channels sampled
    (bilinearly) at a grid × grid square of cell centres round each point, normalized per
    point as SIFT's."""
    h, w, _ = ch.shape
    at = (pts[:, None, :] + _grid_offsets(cell_px, grid)[None]).reshape(-1, 2)
    x = np.clip(at[:, 0], 0, w - 1.001)
    y = np.clip(at[:, 1], 0, h - 1.001)
    x0, y0 = np.floor(x).astype(np.int64), np.floor(y).astype(np.int64)
    fx, fy = (x - x0)[:, None], (y - y0)[:, None]
    v = (
        ch[y0, x0] * (1 - fx) * (1 - fy)
        + ch[y0, x0 + 1] * fx * (1 - fy)
        + ch[y0 + 1, x0] * (1 - fx) * fy
        + ch[y0 + 1, x0 + 1] * fx * fy
    ).reshape(len(pts), -1)
    v /= np.linalg.norm(v, axis=1, keepdims=True) + 1e-6
    np.minimum(v, _CLIP, out=v)
    v /= np.linalg.norm(v, axis=1, keepdims=True) + 1e-6
    return np.asarray(v, np.float32).ravel()


@dataclass(frozen=True)
class _Photometric:
    """A change of a training photo's grey levels (gamma, gain, offset in [0, 1] units), blur
    (σ in inter-pupil distances, as a lower-resolution photo) and noise (grey levels), applied
    to each stage's canonical frame: the same change at every stage, without a changed copy of
    the photo per start (2560 starts of 1350² photos would need 25 GB)."""

    gamma: float
    gain: float
    bias: float
    blur: float
    noise: float
    seed: int

    @classmethod
    def draw(cls, rng: np.random.Generator) -> _Photometric:
        return cls(
            gamma=float(np.exp(rng.normal(0, 0.25))),
            gain=float(np.exp(rng.normal(0, 0.2))),
            bias=float(rng.normal(0, 0.05)),
            blur=float(rng.uniform(0.002, 0.012)) if rng.random() < 0.5 else 0.0,
            noise=2.0 if rng.random() < 0.3 else 0.0,
            seed=int(rng.integers(2**31)),
        )

    def apply(self, img: NDArray[np.float32], resolution: float) -> NDArray[np.float32]:
        g = np.clip(img * np.float32(1 / 255.0), 0, 1) ** np.float32(self.gamma)
        out = np.asarray((g * self.gain + self.bias) * 255.0, np.float32)
        if self.blur * resolution > 0.3:
            out = np.asarray(cv2.GaussianBlur(out, (0, 0), self.blur * resolution), np.float32)
        if self.noise:
            noise = np.random.default_rng(self.seed).normal(0, self.noise, out.shape)
            out = out + noise.astype(np.float32)
        return out


def _features(
    pyr: _Pyramid,
    shape: NDArray[np.float64],
    mean: NDArray[np.float64],
    stage: Stage,
    photometric: _Photometric | None = None,
) -> tuple[NDArray[np.float32], NDArray[np.float64]]:
    """A stage's features of ``shape`` (photo pixels) and the similarity from the photo to mean
    units that normalizes it. The canonical frame is the shape's bounding box in mean units
    (pupils 1 apart, eyes level) with room for the descriptors' cells, at the stage's
    resolution."""
    to_mean = _similarity(shape, mean)
    at = _apply(to_mean, shape)
    r = stage.resolution
    margin = (stage.grid / 2 + 1) * stage.cell
    lo = at.min(0) - margin
    size = np.ceil((at.max(0) + margin - lo) * r).astype(int)
    to_frame = np.array([[r, 0.0, -lo[0] * r], [0.0, r, -lo[1] * r]]) @ np.vstack(
        [to_mean, [0.0, 0.0, 1.0]]
    )
    img = pyr.warp(to_frame, (int(size[0]), int(size[1])))
    if photometric is not None:
        img = photometric.apply(img, r)
    cell_px = stage.cell * r
    ch = _orientation_channels(img, cell_px)
    return _descriptors(ch, _apply(to_frame, shape), cell_px, stage.grid), to_mean
