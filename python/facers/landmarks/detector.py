"""The detector: the stages' regressors, :class:`LandmarkDetector` (load, save, detect) and
what is read off its points (:func:`cheeks`, :func:`outline_column`)."""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import astuple, dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .._io import atomic_outputs, output_path
from ..errors import FacersIOError, InputError
from ..fit.front_keypoints import _detect_face
from ..fit.photos import NoFaceError, _gray, load_photo
from ..landmarks_fit import DEFAULT_MODEL
from .features import (
    _BINS,
    _apply,
    _features,
    _invert,
    _Pyramid,
    _similarity,
)
from .options import Stage
from .template import (
    _PUPILS,
    CONTOURS,
    MODEL_FORMAT,
    MODEL_VERSION,
    POINTS,
    ROLL_RESTART_DEG,
    ROLL_TRIES,
)


class LandmarkModelError(FacersIOError):
    """A landmark model file is missing, unreadable, or not a valid facers landmark model."""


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
        return self._detect_found(gray, _detect_face(gray))

    def _detect_found(
        self, gray: NDArray[np.float32], found: Sequence[float] | None
    ) -> NDArray[np.float64]:
        """:meth:`detect_array` of the grey levels ``gray`` (:func:`facers.fit.photos._gray`)
        whose face cascade box :func:`facers.fit.front_keypoints._detect_face` is ``found``
        (None: none found; the photo turned is tried)."""
        start = self.start(found) if found is not None else self._find_start(gray)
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
        """The start shape where the face cascade finds no face in ``gray`` (it misses faces
        rolled by 20° or more): in the largest box it finds in the photo turned by each of
        :data:`ROLL_TRIES` (a false face in a wrong turn is smaller), turned back."""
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
        return self._named(self.detect_array(image, face_box))

    def _named(self, pts: NDArray[np.float64]) -> dict[str, tuple[float, float]]:
        """:meth:`detect`'s dict of :meth:`detect_array`'s points."""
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
