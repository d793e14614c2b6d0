"""Training: reading FRL templates and folders, and :func:`train`."""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FacersIOError, InputError, ShapeError
from ..fit.front_keypoints import _detect_face
from ..fit.photos import _gray, load_photo
from .detector import (
    LandmarkDetector,
    _check_box,
    _Regressor,
)
from .features import (
    _apply,
    _features,
    _invert,
    _Photometric,
    _Pyramid,
    _similarity,
)
from .options import TrainOptions
from .template import (
    _MIRROR,
    _NAMES,
    _PUPILS,
    _TEM,
)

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


def _samples(
    grays: Sequence[NDArray[np.float32]],
    boxes: Sequence[tuple[float, float, float, float] | None],
    shapes: Sequence[NDArray[np.float64]],
    *,
    mirror: bool,
) -> list[tuple[NDArray[np.float32], tuple[float, float, float, float], NDArray[np.float64]]]:
    """Each photo cut to its box and shape (:func:`_cropped`), followed (``mirror``) by its
    mirror image."""
    samples = []
    for gray, box, shape in zip(grays, boxes, shapes, strict=True):
        assert box is not None
        samples.append(_cropped(gray, box, shape))
        if mirror:
            w = gray.shape[1]
            m = shape[_MIRROR].copy()
            m[:, 0] = w - 1 - m[:, 0]
            bx, by, bw, bh = box
            flipped = np.ascontiguousarray(gray[:, ::-1])
            samples.append(_cropped(flipped, (w - bx - bw, by, bw, bh), m))
    return samples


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
    samples = _samples(
        [grays[i] for i in keep],
        [found[i] for i in keep],
        [shapes[i] for i in keep],
        mirror=opt.mirror,
    )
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
