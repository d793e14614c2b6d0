"""Learned front-face landmarks: a cascaded shape regression shipped inside the package.

The detector finds 90 points of the FRL template (Psychomorph/WebMorph, the template of the Face
Research Lab London Set's hand-placed ``.tem`` files) on a frontal photo: the pupils, the eyes'
corners and lids, the brows, the nose's wings and subnasale, the lips' outer and inner lines and
the face's outline from the temples round the chin (:data:`CONTOURS`; :data:`POINTS` gives each
name's template index). Among them are :data:`facers.fit.keypoints.FRONT_POINTS`' eye corners,
mouth corners, ``nose_tip`` (the subnasale) and ``chin`` (the menton); the skull top is not in
the template (its top is the hair's), and the cheeks, the face's edge at the row between nose and
mouth, are read off the predicted outline (:func:`cheeks`).

Method: the Supervised Descent Method (Xiong & De la Torre 2013). From a start shape placed in
OpenCV's Haar face box, each of :data:`STAGES` stages maps SIFT-like descriptors at the current
points to a shape update: the photo is warped into a canonical frame by the similarity that
takes the current shape onto the mean shape (inter-pupil distance 1, eyes level), gradient
orientations (8 signed bins) are pooled into a 3 × 3 grid of cells round every point, and a ridge
regression on them predicts the step, restricted to the principal directions of the training
steps. Trained on FRLL's 50 people, mirrored, with 32 perturbed starts and photometric changes
per photo (1–2 CPU-minutes; 2.3 MB of int8 weights). Its error by cross-validation, on
people it was not trained on, is measured in ``benches/eval_landmarks.py`` (the points alone:
the eight points of issue 17 a mean 2.26 % of the inter-pupil distance over FRLL-50's 50 people,
worst 099 4.1, 092 3.8, 005 3.8; the chin 3.6, the outline 6.8, the brows 4.3–4.8; the heuristic
detector 4.77 %) and ``benches/eval_landmarks_fit.py`` (the fitted face's landmarks with
:class:`LearnedDetector`, figures in its docstring). A
regression cascade has no confidence of its own; :meth:`LandmarkDetector.detect_spread` runs it
from several starts and gives each point's spread, which ranks people by their error (Spearman
ρ 0.55 between a person's spread and error over the eight points, 5-fold cross-validation) but
single points barely (ρ −0.03–0.46 per point, the mouth corners' and the chin's the highest);
the median of the starts was no more accurate than the first start. A face the
cascade misses (rolled by 20° or more) is looked for in the photo turned by :data:`ROLL_TRIES`,
and a face found rolled is detected again from a start turned like it.

In the fit: :class:`LearnedDetector` (:mod:`facers.landmarks_fit`; ``detector=LearnedDetector()``
or ``facers fit --detector learned``) takes the front photo's eye corners, mouth corners,
subnasale and chin from the model, with their own smoothing λ (``learned_keypoints``).

The shipped model (``data/frl_landmarks.npz``) is regenerated from the FRLL photos with::

    python -m facers.landmarks train ../shared/faces/frll50 -o python/facers/data/frl_landmarks.npz

It is derived from the Face Research Lab London Set (Lisa DeBruine and Benedict Jones,
https://doi.org/10.6084/m9.figshare.5047666.v5), licensed CC BY 4.0, which allows any use,
commercial too, with this attribution (also in the model's ``meta["data"]``).

Conventions: points are ``(col, row)`` in the photo's pixels (the centre of pixel (i, j) at
(i, j), as OpenCV); ``right_*`` and ``left_*`` are the subject's own sides (the subject's right
eye is on the image's left).
"""

from __future__ import annotations

import argparse
import hashlib
import itertools
import json
import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict, astuple, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ._io import atomic_outputs, output_path
from .errors import FacersIOError, InputError, ShapeError
from .fit.front_keypoints import _detect_face
from .fit.photos import NoFaceError, _gray, load_photo
from .landmarks_fit import DEFAULT_MODEL, FIT_POINTS, LearnedDetector

__all__ = [
    "CONTOURS",
    "DEFAULT_MODEL",
    "FIT_POINTS",
    "MODEL_FORMAT",
    "POINTS",
    "ROLL_RESTART_DEG",
    "ROLL_TRIES",
    "STAGES",
    "LandmarkDetector",
    "LandmarkModelError",
    "LearnedDetector",
    "Stage",
    "TrainOptions",
    "cheeks",
    "load_frl_folder",
    "main",
    "outline_column",
    "read_tem",
    "train",
]

MODEL_FORMAT = "facers-landmarks"
MODEL_VERSION = 1


# Each contour's FRL template indices, in order. Paired contours run the same way on both
# sides (from the midline outwards, or top to bottom), so that a name's mirror image is the
# same name with ``right`` and ``left`` exchanged.
_CONTOUR_INDICES: dict[str, tuple[int, ...]] = {
    "right_pupil": (0,),
    "left_pupil": (1,),
    # eye corners (inner, outer) with the lids between them, from the inner corner outwards
    "right_eye_upper": (22, 21, 20, 19, 18),
    "right_eye_lower": (30, 29, 28),
    "left_eye_upper": (23, 24, 25, 26, 27),
    "left_eye_lower": (31, 32, 33),
    # brows, upper edge and lower edge, from the inner end outwards
    "right_brow_upper": (76, 75, 74, 73, 72, 71),
    "right_brow_lower": (84, 83),
    "left_brow_upper": (77, 78, 79, 80, 81, 82),
    "left_brow_lower": (85, 86),
    # nose: each wing from the side of the nose down round the nostril to the columella
    "right_nose_wing": (61, 62, 63, 64, 65, 179, 180),
    "left_nose_wing": (66, 67, 68, 69, 70, 182, 181),
    "subnasale": (55,),
    # lips, each line from the corner in to the midline (the corners are the upper line's)
    "right_lip_upper_outer": (87, 88, 89),
    "left_lip_upper_outer": (93, 92, 91),
    "lip_upper_outer_mid": (90,),
    "right_lip_upper_inner": (94, 95),
    "left_lip_upper_inner": (98, 97),
    "lip_upper_inner_mid": (96,),
    "right_lip_lower_inner": (99, 100),
    "left_lip_lower_inner": (103, 102),
    "lip_lower_inner_mid": (101,),
    "right_lip_lower_outer": (104, 105),
    "left_lip_lower_outer": (108, 107),
    "lip_lower_outer_mid": (106,),
    # the face's outline from the temple (beside the eye) down to the chin
    "right_outline": (109, 185, 110, 186, 111, 125, 126, 127, 128),
    "left_outline": (112, 187, 113, 188, 114, 133, 132, 131, 130),
    "chin": (129,),
}

# facers.fit.keypoints' names for the template points it uses (FRONT_POINTS).
_KEYPOINT_NAMES = {
    22: "right_eye_inner",
    18: "right_eye_outer",
    23: "left_eye_inner",
    27: "left_eye_outer",
    87: "right_mouth",
    93: "left_mouth",
    55: "nose_tip",
    129: "chin",
}


def _point_names() -> dict[str, int]:
    out: dict[str, int] = {}
    for contour, ids in _CONTOUR_INDICES.items():
        for k, i in enumerate(ids):
            name = _KEYPOINT_NAMES.get(i, contour if len(ids) == 1 else f"{contour}_{k}")
            out[name] = i
    return out


#: Point name → FRL template index, in the detector's order.
POINTS: Mapping[str, int] = _point_names()
_NAMES = tuple(POINTS)
_INDEX = {n: k for k, n in enumerate(_NAMES)}
_TEM = np.array([POINTS[n] for n in _NAMES], np.int64)

#: Contour name → its point names in order (see :data:`POINTS`).
CONTOURS: Mapping[str, tuple[str, ...]] = {
    c: tuple(n for n in _NAMES if POINTS[n] in ids) for c, ids in _CONTOUR_INDICES.items()
}


def _mirror_name(name: str) -> str:
    if name.startswith("right_"):
        return "left_" + name[len("right_") :]
    if name.startswith("left_"):
        return "right_" + name[len("left_") :]
    return name


# Index permutation of a horizontally mirrored shape.
_MIRROR = np.array([_INDEX[_mirror_name(n)] for n in _NAMES], np.int64)
_PUPILS = (_INDEX["right_pupil"], _INDEX["left_pupil"])


#: Turns of the photo (degrees, counter-clockwise as OpenCV's) tried when the face cascade
#: finds no face in it: it finds few faces rolled by 20° or more (13 of 25 FRLL photos at 20°,
#: none at 30°), and the stages follow a start within about 10° of the face's roll.
ROLL_TRIES = (20.0, -20.0, 40.0, -40.0)

#: A face found rolled by more than this (degrees) is detected again from a start turned as
#: the first result (FRLL's rolls lie within ±4.5°).
ROLL_RESTART_DEG = 6.0


class LandmarkModelError(FacersIOError):
    """A landmark model file is missing, unreadable, or not a valid facers landmark model."""


# --------------------------------------------------------------------------------------------
# Options


@dataclass(frozen=True)
class Stage:
    """One regression stage: the canonical frame's resolution and the descriptor's cells.

    Attributes
    ----------
    resolution : float
        Pixels per inter-pupil distance of the canonical frame the features are computed in.
    cell : float
        Side of a descriptor cell, in inter-pupil distances.
    grid : int
        Cells per side of a point's descriptor (``grid`` × ``grid`` cells of 8 orientations).
    """

    resolution: float
    cell: float
    grid: int = 3


#: Coarse to fine: the first stage's descriptor spans 0.45 inter-pupil distances round each
#: point (the start's error is up to ~0.15), the last one's 0.15 at 2.5 times the resolution.
STAGES: tuple[Stage, ...] = (
    Stage(40.0, 0.15, 3),
    Stage(50.0, 0.11, 3),
    Stage(64.0, 0.08, 3),
    Stage(80.0, 0.065, 3),
    Stage(100.0, 0.05, 3),
)


@dataclass(frozen=True)
class TrainOptions:
    """How :func:`train` builds a model (``starts``, ``components``, ``ridge`` and the stages'
    ``grid`` chosen by 5-fold cross-validation over FRLL's 50 people; figures in the report of
    the commit that set them).

    Attributes
    ----------
    stages : tuple of Stage
        The cascade (:data:`STAGES`).
    starts : int
        Perturbed start shapes per training photo (and per mirrored copy).
    mirror : bool
        Also train on every photo mirrored (left and right points exchanged).
    ridge : float
        The ridge penalty, relative to the mean squared norm of a sample's features.
    components : int
        Principal directions of the training steps each stage predicts (at most).
    start_spread : float
        The start perturbations' spread relative to the face box's measured error.
    seed : int
        Seed of the perturbations (training is deterministic).
    """

    stages: tuple[Stage, ...] = STAGES
    starts: int = 32
    mirror: bool = True
    ridge: float = 0.05
    components: int = 80
    start_spread: float = 1.5
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.stages:
            raise InputError("stages: expected at least one Stage")
        for s in self.stages:
            if not (s.resolution > 0 and s.cell > 0 and s.grid >= 1):
                raise InputError(f"stages: resolution, cell and grid must be > 0, got {s}")
        if self.starts < 1:
            raise InputError(f"starts: expected >= 1, got {self.starts}")
        if not self.ridge > 0:
            raise InputError(f"ridge: expected > 0, got {self.ridge}")
        if self.components < 1:
            raise InputError(f"components: expected >= 1, got {self.components}")
        if not self.start_spread >= 0:
            raise InputError(f"start_spread: expected >= 0, got {self.start_spread}")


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


# --------------------------------------------------------------------------------------------
# The detector


@dataclass
class _Regressor:
    """One stage's learned map: step (mean units, (2n,)) = basis @ (weights @ features) + offset,
    with weights = quantized · scale (per row: int8 costs nothing measured against float32 —
    the same 2.64 % IOD by 5-fold cross-validation — at a quarter of the size)."""

    quantized: NDArray[np.int8]  # (k, D)
    scale: NDArray[np.float32]  # (k,)
    basis: NDArray[np.float32]  # (2n, k)
    offset: NDArray[np.float32]  # (2n,)
    weights: NDArray[np.float32] = field(init=False, repr=False)  # (k, D)

    def __post_init__(self) -> None:
        self.weights = np.ascontiguousarray(self.quantized * self.scale[:, None], np.float32)

    @classmethod
    def quantize(
        cls, weights: NDArray[Any], basis: NDArray[Any], offset: NDArray[Any]
    ) -> _Regressor:
        w = np.asarray(weights, np.float64)
        scale = np.abs(w).max(axis=1) / 127.0
        scale[scale == 0] = 1.0
        q = np.round(w / scale[:, None]).astype(np.int8)
        return cls(q, scale.astype(np.float32), np.asarray(basis, np.float32),
                   np.asarray(offset, np.float32))  # fmt: skip

    def step(self, feats: NDArray[np.float32]) -> NDArray[np.float64]:
        # einsum's own loop, not BLAS: OpenBLAS's threaded matrix-vector product took 12-28 ms
        # (against 0.1 ms) on a busy 2-core machine, and its sums' order varies with threads.
        c = np.einsum("kd,d->k", self.weights, feats)
        return np.asarray(np.einsum("ik,k->i", self.basis, c) + self.offset, np.float64).reshape(
            -1, 2
        )


@dataclass
class LandmarkDetector:
    """A trained front-face landmark detector (module docstring).

    Attributes
    ----------
    names : tuple of str
        The point names, in the order of :meth:`detect_array`'s rows (:data:`POINTS`).
    mean : (n, 2) float64
        The mean shape in canonical units: pupils at (∓0.5, 0), eyes level.
    box_prior : (3,) float64
        Where the start shape sits in OpenCV's Haar face box (x, y, w, h): the pupils' midpoint
        at (x + w·(½ + box_prior[0]), y + w·box_prior[1]), ``box_prior[2]·w`` pixels apart.
    stages : tuple of Stage
    regressors : list
        One learned map per stage.
    meta : dict
        What it was trained on and how (JSON-serializable).
    """

    names: tuple[str, ...]
    mean: NDArray[np.float64]
    box_prior: NDArray[np.float64]
    stages: tuple[Stage, ...]
    regressors: list[_Regressor]
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def digest(self) -> str:
        """A SHA-256 of the model's arrays, points and stages (not its ``meta``): what a cache
        of detections, or a fit's report, can name the model by."""
        h = hashlib.sha256(json.dumps([self.names, [astuple(s) for s in self.stages]]).encode())
        arrays: list[NDArray[Any]] = [self.mean, self.box_prior]
        for r in self.regressors:
            arrays += [r.quantized, r.scale, r.basis, r.offset]
        for a in arrays:
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    # ---- files ------------------------------------------------------------------------------

    @classmethod
    def load(cls, path: str | os.PathLike[str] | None = None) -> LandmarkDetector:
        """Read a model file (default: the shipped model, :data:`DEFAULT_MODEL`).

        Raises
        ------
        LandmarkModelError
            The file is missing, unreadable, or not a valid model (the message names it).
        """
        p = DEFAULT_MODEL if path is None else Path(path)
        label = f"landmark model {p}"
        if not p.is_file():
            raise LandmarkModelError(f"{label}: no such file")
        try:
            with open(p, "rb") as f, np.load(f, allow_pickle=False) as z:
                arrays = {k: np.asarray(z[k]) for k in z.files}
        except (OSError, ValueError, EOFError, KeyError) as exc:
            raise LandmarkModelError(f"{label}: not a readable .npz archive ({exc})") from None
        except Exception as exc:  # zipfile.BadZipFile and friends
            raise LandmarkModelError(f"{label}: not a readable .npz archive ({exc})") from None
        return cls._from_arrays(arrays, label)

    @classmethod
    def _from_arrays(cls, z: Mapping[str, NDArray[Any]], label: str) -> LandmarkDetector:
        def need(key: str) -> NDArray[Any]:
            if key not in z:
                raise LandmarkModelError(f"{label}: member {key!r} is missing")
            return z[key]

        try:
            header = json.loads(bytes(need("header").astype(np.uint8)).decode("utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError, TypeError, ValueError) as exc:
            raise LandmarkModelError(f"{label}: its header is not JSON ({exc})") from None
        if not isinstance(header, dict) or header.get("format") != MODEL_FORMAT:
            raise LandmarkModelError(f"{label}: not a {MODEL_FORMAT} file")
        if header.get("version") != MODEL_VERSION:
            raise LandmarkModelError(
                f"{label}: format version {header.get('version')!r}, this facers reads "
                f"{MODEL_VERSION}"
            )
        try:
            names = tuple(str(n) for n in header["names"])
            stages = tuple(Stage(float(s[0]), float(s[1]), int(s[2])) for s in header["stages"])
            meta = dict(header.get("meta", {}))
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise LandmarkModelError(f"{label}: malformed header ({exc})") from None
        unknown = sorted(set(names) - set(POINTS))
        if unknown or len(set(names)) != len(names) or not names:
            raise LandmarkModelError(f"{label}: unknown or repeated point names {unknown}")
        n = len(names)
        mean = np.asarray(need("mean"), np.float64)
        prior = np.asarray(need("box_prior"), np.float64)
        if mean.shape != (n, 2) or prior.shape != (3,):
            raise LandmarkModelError(
                f"{label}: mean has shape {mean.shape} (expected ({n}, 2)), box_prior "
                f"{prior.shape} (expected (3,))"
            )
        regs = []
        for i, stage in enumerate(stages):
            d = n * stage.grid * stage.grid * _BINS
            q, sc, b, o = (
                np.asarray(need(f"stage{i}_{k}")) for k in ("weights", "scale", "basis", "offset")
            )
            k = q.shape[0] if q.ndim == 2 else -1
            shapes = (q.shape, sc.shape, b.shape, o.shape)
            if shapes != ((k, d), (k,), (2 * n, k), (2 * n,)) or q.dtype != np.int8:
                raise LandmarkModelError(
                    f"{label}: stage {i}'s arrays have shapes {shapes} (weights {q.dtype}); "
                    f"expected (k, {d}) int8, (k,), ({2 * n}, k), ({2 * n},)"
                )
            arrays: list[NDArray[Any]] = [sc, b, o]
            if not all(np.isfinite(a).all() for a in arrays):
                raise LandmarkModelError(f"{label}: stage {i} holds NaN or infinite values")
            regs.append(_Regressor(q, sc.astype(np.float32), b.astype(np.float32),
                                   o.astype(np.float32)))  # fmt: skip
        if not (np.isfinite(mean).all() and np.isfinite(prior).all()):
            raise LandmarkModelError(f"{label}: mean or box_prior holds NaN or infinite values")
        if not prior[2] > 0:
            raise LandmarkModelError(f"{label}: box_prior's scale must be > 0, got {prior[2]}")
        return cls(names, mean, prior, stages, regs, meta)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the model (a compressed ``.npz`` archive, no pickle; weights as int8 with a
        float32 scale per row). Atomic."""
        p = output_path(path, "path")
        header = {
            "format": MODEL_FORMAT,
            "version": MODEL_VERSION,
            "names": list(self.names),
            "stages": [[s.resolution, s.cell, s.grid] for s in self.stages],
            "meta": self.meta,
        }
        arrays: dict[str, NDArray[Any]] = {
            "header": np.frombuffer(json.dumps(header).encode("utf-8"), np.uint8),
            "mean": self.mean.astype(np.float64),
            "box_prior": self.box_prior.astype(np.float64),
        }
        for i, r in enumerate(self.regressors):
            arrays[f"stage{i}_weights"] = r.quantized
            arrays[f"stage{i}_scale"] = r.scale
            arrays[f"stage{i}_basis"] = r.basis
            arrays[f"stage{i}_offset"] = r.offset
        with atomic_outputs(p) as (tmp,), open(tmp, "wb") as f:
            np.savez_compressed(f, allow_pickle=False, **arrays)
        return p

    # ---- detection --------------------------------------------------------------------------

    def start(self, box: Sequence[float]) -> NDArray[np.float64]:
        """The start shape (n, 2), photo pixels, for a face box (x, y, w, h)."""
        x, y, w, _ = (float(v) for v in box)
        c = np.array([x + w * (0.5 + self.box_prior[0]), y + w * self.box_prior[1]])
        return np.asarray(c + self.mean * (w * self.box_prior[2]), np.float64)

    def refine(
        self, pyr: _Pyramid, shape: NDArray[np.float64], stages: int | None = None
    ) -> NDArray[np.float64]:
        """Run the cascade (or its first ``stages``) from ``shape`` (photo pixels)."""
        s = np.array(shape, np.float64)
        for stage, reg in list(zip(self.stages, self.regressors, strict=True))[:stages]:
            feats, to_mean = _features(pyr, s, self.mean, stage)
            s = _apply(_invert(to_mean), _apply(to_mean, s) + reg.step(feats))
        return s

    def detect_array(
        self, image: NDArray[Any] | str | os.PathLike[str], face_box: Sequence[float] | None = None
    ) -> NDArray[np.float64]:
        """The points as an (n, 2) float64 array of (col, row), in :attr:`names` order.

        Raises
        ------
        NoFaceError
            OpenCV's frontal-face cascade found no face (and ``face_box`` was not given).
        """
        img = load_photo(image, "image")
        gray = _gray(img)
        if face_box is not None:
            return self.refine(_Pyramid(gray), self.start(_check_box(face_box, img.shape[:2])))
        start = self._find_start(gray)
        if start is None:
            raise NoFaceError(
                "image: no face found (OpenCV's frontal-face cascade, also with the photo turned "
                f"by {', '.join(f'{a:+g}' for a in ROLL_TRIES)}°): is this a frontal "
                "photo of a face?"
            )
        pyr = _Pyramid(gray)
        pts = self.refine(pyr, start)
        r, left = pts[_PUPILS[0]], pts[_PUPILS[1]]
        if abs(math.degrees(math.atan2(left[1] - r[1], left[0] - r[0]))) > ROLL_RESTART_DEG:
            # the start was upright and the face is not: start again from the mean shape as
            # the first run placed it (FRLL's photos turned by 20°: median 3.3 → 2.5 % IOD)
            pts = self.refine(pyr, _apply(_similarity(self.mean, pts), self.mean))
        return pts

    def _find_start(self, gray: NDArray[np.float32]) -> NDArray[np.float64] | None:
        """The start shape in the face cascade's box; if it finds no face (it misses faces
        rolled by 20° or more), in the largest box it finds in the photo turned by each of
        :data:`ROLL_TRIES` (a false face in a wrong turn is smaller), turned back."""
        box = _detect_face(gray)
        if box is not None:
            return self.start(box)
        h, w = gray.shape
        best: tuple[float, NDArray[np.float64]] | None = None
        for angle in ROLL_TRIES:
            fwd = np.asarray(cv2.getRotationMatrix2D((w / 2, h / 2), angle, 1.0), np.float64)
            turned = cv2.warpAffine(gray, fwd, (w, h), flags=cv2.INTER_LINEAR,
                                    borderMode=cv2.BORDER_REPLICATE)  # fmt: skip
            box = _detect_face(np.asarray(turned, np.float32))
            if box is not None and (best is None or box[2] > best[0]):
                best = (box[2], _apply(_invert(fwd), self.start(box)))
        return None if best is None else best[1]

    def detect_spread(
        self,
        image: NDArray[Any] | str | os.PathLike[str],
        face_box: Sequence[float] | None = None,
        starts: int = 5,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`detect_array`'s points and each point's spread (pixels): the mean distance of
        the results from ``starts`` starts (the first one, then starts moved and scaled by a few
        percent of the face box, a fixed sequence) from their mean. A rough uncertainty: see the
        module docstring for what it predicts.

        Raises
        ------
        InputError
            ``starts`` < 2 (and as :meth:`detect_array`).
        """
        if isinstance(starts, bool) or not isinstance(starts, int) or starts < 2:
            raise InputError(f"starts: expected an integer >= 2, got {starts!r}")
        img = load_photo(image, "image")
        gray = _gray(img)
        first = self.detect_array(img, face_box)
        # the other starts: the mean shape placed by the first result, moved and scaled
        place = _similarity(self.mean, first)
        rng = np.random.default_rng(0)
        pyr = _Pyramid(gray)
        runs = [first]
        for _ in range(starts - 1):
            dx, dy, ds = rng.normal(0, 1, 3) * (0.05, 0.05, 0.05)
            jitter = np.array([[1 + ds, 0.0, dx], [0.0, 1 + ds, dy]])
            start = _apply(place, _apply(jitter, self.mean))
            runs.append(self.refine(pyr, start))
        stack = np.array(runs)
        spread = np.linalg.norm(stack - stack.mean(0), axis=2).mean(0)
        return first, np.asarray(spread, np.float64)

    def detect(
        self, image: NDArray[Any] | str | os.PathLike[str], face_box: Sequence[float] | None = None
    ) -> dict[str, tuple[float, float]]:
        """``name -> (col, row)`` in the photo's pixels: every point of :attr:`names`, and the
        cheeks (``right_cheek``, ``left_cheek``: :func:`cheeks`) when the outline is predicted.

        Parameters
        ----------
        image : (H, W, 3) uint8 RGB array or path
            A frontal photo (grey and RGBA are accepted, as :func:`facers.fit.photos.load_photo`).
        face_box : (x, y, w, h), optional
            The face's box as OpenCV's Haar cascade gives it; by default it is detected.

        Raises
        ------
        NoFaceError
            No face was found.
        UnreadableImageError, ImageTooSmallError, InputError
            ``image`` is not a usable photo; ``face_box`` is malformed.
        """
        pts = self.detect_array(image, face_box)
        out = {n: (float(c), float(r)) for n, (c, r) in zip(self.names, pts, strict=True)}
        out.update(cheeks(out))
        return out


def _check_box(box: Sequence[float], shape: tuple[int, int]) -> tuple[float, float, float, float]:
    try:
        x, y, w, h = (float(v) for v in box)
    except (TypeError, ValueError) as exc:
        raise InputError(f"face_box: expected (x, y, w, h), four numbers ({exc})") from None
    if not all(math.isfinite(v) for v in (x, y, w, h)) or w <= 0 or h <= 0:
        raise InputError(f"face_box: expected finite numbers with w, h > 0, got {tuple(box)}")
    return x, y, w, h


def cheeks(points: Mapping[str, tuple[float, float]]) -> dict[str, tuple[float, float]]:
    """The cheeks as the heuristic front detector (:mod:`facers.fit.front_keypoints`) defines
    them: where each side of the face's outline crosses the row midway between the subnasale
    (``nose_tip``) and the mouth corners. Empty if the points lack the outline or those
    points."""
    need = ("nose_tip", "right_mouth", "left_mouth")
    if not all(n in points for n in need):
        return {}
    row = 0.5 * (points["nose_tip"][1] + 0.5 * (points["right_mouth"][1] + points["left_mouth"][1]))
    out: dict[str, tuple[float, float]] = {}
    for side in ("right", "left"):
        col = outline_column(points, side, row)
        if col is None:
            return {}
        out[f"{side}_cheek"] = (col, float(row))
    return out


def outline_column(
    points: Mapping[str, tuple[float, float]], side: str, row: float
) -> float | None:
    """The column where the ``side`` (``"right"`` or ``"left"``) outline of ``points`` first
    crosses ``row`` (linear between its points), or None."""
    names = CONTOURS[f"{side}_outline"]
    if not all(n in points for n in names):
        return None
    line = np.array([points[n] for n in names], np.float64)
    for (c0, r0), (c1, r1) in itertools.pairwise(line):
        if min(r0, r1) <= row <= max(r0, r1) and r1 != r0:
            return float(c0 + (row - r0) / (r1 - r0) * (c1 - c0))
    return None


# --------------------------------------------------------------------------------------------
# Training


def read_tem(path: str | os.PathLike[str]) -> NDArray[np.float64]:
    """The (n, 2) points (col, row) of a Psychomorph/WebMorph ``.tem`` file (first line: the
    point count; then one ``x y`` line per point; line definitions follow and are ignored).

    Raises
    ------
    FacersIOError
        The file is missing, unreadable or malformed.
    """
    p = Path(path)
    try:
        lines = p.read_text(encoding="utf-8").split("\n")
        n = int(lines[0])
        pts = np.array([[float(v) for v in lines[1 + i].split()[:2]] for i in range(n)])
    except (OSError, UnicodeDecodeError) as exc:
        raise FacersIOError(f"{p}: cannot be read ({exc})") from None
    except (ValueError, IndexError) as exc:
        raise FacersIOError(f"{p}: not a .tem file (point count, then x y lines): {exc}") from None
    if pts.shape != (n, 2) or not np.isfinite(pts).all():
        raise FacersIOError(f"{p}: expected {n} finite (x, y) points")
    return pts


def load_frl_folder(
    folder: str | os.PathLike[str],
) -> tuple[list[str], list[NDArray[np.uint8]], list[NDArray[np.float64]]]:
    """Every sub-folder of ``folder`` holding ``front.jpg`` and ``front.tem`` (FRLL's layout):
    the subject names, photos and the detector's points (n, 2) from the template.

    Raises
    ------
    FacersIOError
        ``folder`` is not a folder, holds no such subjects, or a template has too few points.
    """
    root = Path(folder)
    if not root.is_dir():
        raise FacersIOError(f"folder: {root} is not a folder")
    subjects = sorted(
        p for p in root.iterdir() if (p / "front.jpg").is_file() and (p / "front.tem").is_file()
    )
    if not subjects:
        raise FacersIOError(f"folder: no sub-folders with front.jpg and front.tem under {root}")
    names, images, points = [], [], []
    for s in subjects:
        tem = read_tem(s / "front.tem")
        if len(tem) <= int(_TEM.max()):
            raise FacersIOError(
                f"{s / 'front.tem'}: {len(tem)} points, the FRL template has 189 (at least "
                f"{int(_TEM.max()) + 1} needed)"
            )
        names.append(s.name)
        images.append(load_photo(s / "front.jpg", str(s / "front.jpg")))
        points.append(tem[_TEM])
    return names, images, points


def _canonical(points: NDArray[np.float64]) -> NDArray[np.float64]:
    """``points`` moved, turned and scaled so that the pupils lie at (∓0.5, 0)."""
    r, left = points[_PUPILS[0]], points[_PUPILS[1]]
    m = _similarity(np.array([r, left]), np.array([[-0.5, 0.0], [0.5, 0.0]]))
    return _apply(m, points)


def _mean_shape(shapes: list[NDArray[np.float64]]) -> NDArray[np.float64]:
    """Generalized Procrustes mean, in the pupils' frame (:func:`_canonical`)."""
    mean = np.asarray(np.mean([_canonical(s) for s in shapes], axis=0), np.float64)
    for _ in range(5):
        aligned = [_apply(_similarity(s, mean), s) for s in shapes]
        mean = _canonical(np.mean(aligned, axis=0))
    return mean


def _box_offsets(
    shapes: list[NDArray[np.float64]], boxes: list[tuple[float, float, float, float]]
) -> NDArray[np.float64]:
    """Per photo, where the pupils sit in its face box: (cx offset, cy, IOD) in box widths."""
    out = []
    for s, (x, y, w, _) in zip(shapes, boxes, strict=True):
        c = 0.5 * (s[_PUPILS[0]] + s[_PUPILS[1]])
        iod = float(np.linalg.norm(s[_PUPILS[1]] - s[_PUPILS[0]]))
        out.append([(c[0] - x) / w - 0.5, (c[1] - y) / w, iod / w])
    return np.array(out)


def _cropped(
    gray: NDArray[np.float32], box: tuple[float, float, float, float], shape: NDArray[np.float64]
) -> tuple[NDArray[np.float32], tuple[float, float, float, float], NDArray[np.float64]]:
    """The photo cut to its points' bounding box and one inter-pupil distance round it (beyond
    any start's patches), with the box and points moved to match."""
    h, w = gray.shape
    iod = float(np.linalg.norm(shape[_PUPILS[1]] - shape[_PUPILS[0]]))
    x0, y0 = (int(max(0, np.floor(v - iod))) for v in shape.min(0))
    x1, y1 = (
        int(min(w, np.ceil(shape[:, 0].max() + iod) + 1)),
        int(min(h, np.ceil(shape[:, 1].max() + iod) + 1)),
    )
    bx, by, bw, bh = box
    return (
        np.ascontiguousarray(gray[y0:y1, x0:x1]),
        (bx - x0, by - y0, bw, bh),
        shape - [x0, y0],
    )


def _ridge(
    x: NDArray[np.float32], y: NDArray[np.float64], ridge: float, components: int
) -> _Regressor:
    """Ridge regression of the steps ``y`` (m, 2n) on the features ``x`` (m, D), in the dual
    (m ≪ D), onto the steps' ``components`` principal directions."""
    xm = x.mean(0)
    ym = y.mean(0)
    xc = (x - xm).astype(np.float64)
    yc = y - ym
    # principal directions of the steps
    _, sv, vt = np.linalg.svd(yc, full_matrices=False)
    k = int(min(components, int((sv > 1e-9 * sv[0]).sum())))
    basis = vt[:k]
    coef = yc @ basis.T  # (m, k)
    gram = xc @ xc.T
    lam = ridge * float(np.trace(gram)) / len(gram)
    a = np.linalg.solve(gram + lam * np.eye(len(gram)), coef)
    w = xc.T @ a  # (D, k)
    offset = ym - (xm.astype(np.float64) @ w) @ basis
    return _Regressor.quantize(w.T, basis.T, offset)


def train(
    images: Sequence[NDArray[Any]],
    points: Sequence[NDArray[Any]],
    options: TrainOptions | None = None,
    *,
    boxes: Sequence[Sequence[float] | None] | None = None,
    meta: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> LandmarkDetector:
    """Train a detector on photos and their hand-placed points.

    Parameters
    ----------
    images : sequence of (H, W, 3) uint8 RGB arrays
        Frontal photos.
    points : sequence of (n, 2) arrays
        Each photo's points (col, row), in :data:`POINTS` order (``load_frl_folder`` reads
        them from FRL templates).
    options : TrainOptions, optional
    boxes : sequence of (x, y, w, h) or None, optional
        Each photo's face box (default: OpenCV's Haar cascade, as :meth:`LandmarkDetector.detect`
        uses); a photo whose face is not found is left out.
    meta : mapping, optional
        Stored in the model (what it was trained on).
    progress : bool
        Print each stage's training error to stderr.

    Raises
    ------
    InputError, ShapeError
        Mismatched or malformed inputs, or fewer than two usable photos.
    """
    opt = options or TrainOptions()
    if len(images) != len(points):
        raise InputError(f"images, points: {len(images)} photos but {len(points)} point sets")
    n = len(_NAMES)
    shapes = []
    for i, p in enumerate(points):
        a = np.asarray(p, np.float64)
        if a.shape != (n, 2) or not np.isfinite(a).all():
            raise ShapeError(f"points[{i}]: expected ({n}, 2) finite values, got {a.shape}")
        shapes.append(a)
    imgs = [load_photo(im, f"images[{i}]") for i, im in enumerate(images)]
    grays = [_gray(im) for im in imgs]
    found: list[tuple[float, float, float, float] | None] = []
    for i, g in enumerate(grays):
        b = boxes[i] if boxes is not None else None
        found.append(_check_box(b, g.shape) if b is not None else _detect_face(g))
    keep = [i for i, b in enumerate(found) if b is not None]
    if len(keep) < 2:
        raise InputError(f"images: a face was found in {len(keep)} photos; at least 2 needed")
    rng = np.random.default_rng(opt.seed)
    # The training photos: each with its box and shape, and (mirror) its mirror image.
    samples: list[tuple[NDArray[np.float32], tuple[float, float, float, float], Any]] = []
    for i in keep:
        box = found[i]
        assert box is not None
        samples.append(_cropped(grays[i], box, shapes[i]))
        if opt.mirror:
            w = grays[i].shape[1]
            m = shapes[i][_MIRROR].copy()
            m[:, 0] = w - 1 - m[:, 0]
            bx, by, bw, bh = box
            flipped = np.ascontiguousarray(grays[i][:, ::-1])
            samples.append(_cropped(flipped, (w - bx - bw, by, bw, bh), m))
    mean = _mean_shape([s for _, _, s in samples])
    offs = _box_offsets([s for _, _, s in samples], [b for _, b, _ in samples])
    prior = offs.mean(0)
    spread = offs.std(0) * opt.start_spread
    detector = LandmarkDetector(_NAMES, mean, prior, tuple(opt.stages), [], dict(meta or {}))
    # Starts: the mean shape in the box, moved, scaled and turned at random by the box's
    # measured error (times start_spread), each with a photometric change of its photo.
    pyrs = [_Pyramid(gray) for gray, _, _ in samples]
    which: list[int] = []
    looks: list[_Photometric] = []
    truth: list[NDArray[np.float64]] = []
    current: list[NDArray[np.float64]] = []
    for k, (_, box, shape) in enumerate(samples):
        bx, by, bw, _ = box
        for _ in range(opt.starts):
            d = rng.normal(0, 1, 3) * spread
            ang = float(rng.normal(0, math.radians(4.0)) * opt.start_spread)
            scale = bw * (prior[2] + d[2])
            c = np.array([bx + bw * (0.5 + prior[0] + d[0]), by + bw * (prior[1] + d[1])])
            rot = np.array([[math.cos(ang), -math.sin(ang)], [math.sin(ang), math.cos(ang)]])
            current.append(c + (mean @ rot.T) * scale)
            which.append(k)
            looks.append(_Photometric.draw(rng))
            truth.append(shape)
    t0 = time.perf_counter()
    for si, stage in enumerate(opt.stages):
        feats = []
        steps = []
        norms = []
        for k, look, cur, tru in zip(which, looks, current, truth, strict=True):
            f, to_mean = _features(pyrs[k], cur, mean, stage, look)
            feats.append(f)
            steps.append((_apply(to_mean, tru) - _apply(to_mean, cur)).ravel())
            norms.append(to_mean)
        x = np.asarray(np.stack(feats), np.float32)
        y = np.stack(steps)
        reg = _ridge(x, y, opt.ridge, opt.components)
        detector.regressors.append(reg)
        err_before = float(np.mean(np.linalg.norm(y.reshape(len(y), -1, 2), axis=2)))
        moved = (x @ reg.weights.T) @ reg.basis.T + reg.offset  # every sample's step at once
        for j, (cur, to_mean) in enumerate(zip(current, norms, strict=True)):
            step = moved[j].astype(np.float64).reshape(-1, 2)
            current[j] = _apply(_invert(to_mean), _apply(to_mean, cur) + step)
        if progress:
            after = float(
                np.mean([_iod_error(c, t).mean() for c, t in zip(current, truth, strict=True)])
            )
            print(
                f"stage {si}: training error {err_before:.4f} -> {after:.4f} IOD "
                f"({time.perf_counter() - t0:.0f} s)",
                file=sys.stderr,
            )
    detector.meta.setdefault("train", {})
    detector.meta["train"].update(
        {"photos": len(keep), "options": _options_json(opt), "samples": len(current)}
    )
    return detector


def _iod_error(pred: NDArray[np.float64], true: NDArray[np.float64]) -> NDArray[np.float64]:
    """Per point, the distance over the true inter-pupil distance."""
    iod = float(np.linalg.norm(true[_PUPILS[1]] - true[_PUPILS[0]]))
    return np.asarray(np.linalg.norm(pred - true, axis=1) / iod, np.float64)


def _options_json(opt: TrainOptions) -> dict[str, Any]:
    d = asdict(opt)
    d["stages"] = [[s.resolution, s.cell, s.grid] for s in opt.stages]
    return d


# --------------------------------------------------------------------------------------------
# Command line


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m facers.landmarks train FOLDER -o MODEL``: train on every subject of FOLDER."""
    ap = argparse.ArgumentParser(
        prog="python -m facers.landmarks",
        description="Train facers' front-face landmark detector on FRL-template photos.",
    )
    sub = ap.add_subparsers(dest="command", required=True)
    t = sub.add_parser(
        "train",
        help="train on every sub-folder holding front.jpg and front.tem",
        description=(
            "Train on every sub-folder of FOLDER holding front.jpg and front.tem (the FRL "
            "template, as the Face Research Lab London Set's). The shipped model is "
            "regenerated with: python -m facers.landmarks train ../shared/faces/frll50 "
            "-o python/facers/data/frl_landmarks.npz"
        ),
    )
    t.add_argument("folder")
    t.add_argument("-o", "--output", required=True, help="the model file to write (.npz)")
    default = TrainOptions()
    t.add_argument(
        "--starts",
        type=int,
        default=default.starts,
        help=f"perturbed starts per photo (default {default.starts})",
    )
    t.add_argument(
        "--stages",
        type=int,
        default=len(default.stages),
        help=f"use the first N of the {len(default.stages)} stages (default all; fewer is "
        "faster and coarser, for trials)",
    )
    args = ap.parse_args(argv)
    if not 1 <= args.stages <= len(default.stages):
        ap.error(f"--stages: expected 1 to {len(default.stages)}, got {args.stages}")
    try:
        opt = TrainOptions(starts=args.starts, stages=default.stages[: args.stages])
    except InputError as exc:
        ap.error(str(exc))
    try:
        out = output_path(args.output, "--output")
        subjects, images, points = load_frl_folder(args.folder)
    except FacersIOError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    meta = {
        "data": "Face Research Lab London Set, Lisa DeBruine and Benedict Jones, CC BY 4.0 "
        "(https://doi.org/10.6084/m9.figshare.5047666.v5)",
        "subjects": subjects,
    }
    det = train(images, points, opt, meta=meta, progress=True)
    det.save(out)
    print(
        f"trained on {len(subjects)} photos in {time.perf_counter() - t0:.0f} s; wrote {out} "
        f"({out.stat().st_size / 1e6:.2f} MB)"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
