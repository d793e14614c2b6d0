"""A fit written to files: what ``facers fit`` and a ``facers batch`` fit job write.

``person.face`` (the face, :mod:`facers.facefile`) and beside it the fit drawn on each photo
(``person.front.png``, ``person.left.png``, ``person.right.png``: :mod:`facers.overlay`), the
report ``person.report.json`` and (textured) the texture mosaic ``person.texture.png``. They
are one output set (:func:`facers._io.atomic_outputs`): written into a hidden folder beside
them, then renamed into place with the ``.face`` file last, so a failed or killed fit leaves
the old set (or none) and a new ``.face`` file means a whole new set; an older fit's texture is
removed when the new fit has none.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import threading
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from .._io import atomic_outputs, output_path
from ..face import Face
from ..facefile import png_many, write_face
from ..overlay import overlay
from ..projection import PHOTO_VIEWS
from .graph import Fit, _one_blas_thread
from .options import FitOptions
from .photos import PhotoInput, Photos

__all__ = ["fit_outputs", "run_fit", "write_fit"]

#: How much lower (``nice``) the thread that encodes the output files runs than the fit's.
BACKGROUND_NICE = 10


def fit_outputs(output: str | os.PathLike[str], texture: bool = True) -> dict[str, Path]:
    """The files ``facers fit -o person.face`` writes, by key: ``"face"``, ``"front"``,
    ``"left"``, ``"right"`` (the overlays), ``"report"`` and (``texture``) ``"texture"``."""
    face = Path(output)
    stem = face.with_suffix("") if face.suffix else face
    out = {"face": face}
    for view in PHOTO_VIEWS:
        out[view] = stem.with_name(f"{stem.name}.{view}.png")
    out["report"] = stem.with_name(f"{stem.name}.report.json")
    if texture:
        out["texture"] = stem.with_name(f"{stem.name}.texture.png")
    return out


def run_fit(
    front: PhotoInput,
    left: PhotoInput,
    right: PhotoInput,
    output: str | os.PathLike[str],
    *,
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    options: FitOptions | None = None,
    read: Photos | None = None,
    **flat: Any,
) -> tuple[Face, dict[str, Path]]:
    """Fit the generic head to three photos (:class:`facers.Fit`, the same arguments) and write
    the face, the overlays, the report and the texture (:func:`fit_outputs` of ``output``, the
    ``.face`` path), all or nothing. Returns the face and the paths written. ``read``: the
    photos already read from the paths ``front``, ``left``, ``right`` (:func:`facers.fit.
    photos.load_photos` of them; the command line reads them while it imports the fit)."""
    opts = FitOptions.of(options, **flat)
    targets = fit_outputs(Path(output), texture=opts.texture.texture)
    for key, path in targets.items():
        output_path(path, "--output" if key == "face" else f"--output ({key})")
    given = (front, left, right) if read is None else (read.front, read.left, read.right)
    fit = Fit(*given, keypoints=keypoints, options=opts)
    inputs = {v: str(p) for v, p in (("front", front), ("left", left), ("right", right))
              if isinstance(p, (str, os.PathLike))}  # fmt: skip
    return write_fit(fit, targets, inputs), targets


def _background() -> None:
    """Lower the calling thread's priority by :data:`BACKGROUND_NICE` (Linux: ``nice`` is per
    thread, and the threads it starts inherit it; it runs after the stages have started
    OpenCV's, BLAS's and rayon's worker threads, which keep the fit's priority); elsewhere
    nothing."""
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError):
            me = threading.get_native_id()
            nice = os.getpriority(os.PRIO_PROCESS, me)
            os.setpriority(os.PRIO_PROCESS, me, min(19, nice + BACKGROUND_NICE))


def write_fit(
    fit: Fit, targets: Mapping[str, Path], inputs: Mapping[str, str] | None = None
) -> Face:
    """Run ``fit`` and write its files to ``targets`` (:func:`fit_outputs`' keys); ``inputs``
    (the photos' paths) go into the report. Returns the face."""
    # The normalized photos (the .face's) are final from the pose stage on: a thread
    # PNG-encodes them while the constraints and the deformation run; while the texture is
    # built, it draws the overlays (the fitted mesh is the textured face's) and encodes them.
    # OpenCV releases the GIL, so they overlap on two cores.
    # (BLAS on one thread throughout, as in each of the fit's calls: none between them; the
    # thread at a lower priority: its work is needed only once the texture is done, so it
    # takes what the stages leave of the cores rather than a share of theirs)
    with _one_blas_thread(), ThreadPoolExecutor(max_workers=1, initializer=_background) as pool:
        normalized = fit.result("pose").normalized.photos.images()
        early = pool.submit(png_many, {f"photo_{v}": normalized[v] for v in PHOTO_VIEWS})
        untextured = fit.result("face")
        photos = fit.result("keypoints").photos  # as the fit used them (mirrored or swapped)
        # (the face's photos are those arrays: none is encoded again)
        late = {f"photo_{v}": untextured.photos[v] for v in PHOTO_VIEWS
                if untextured.photos[v] is not normalized[v]}  # fmt: skip
        pngs = pool.submit(
            lambda: png_many(
                late | {v: overlay(untextured, v, photos[v].image) for v in PHOTO_VIEWS}
            )
        )
        face = fit.run()
        encoded = {**early.result(), **pngs.result()}
    report = {"inputs": dict(inputs or {}), **face.report}
    keys = list(targets)
    # The members an older set of the same name may have and this one lacks (its texture).
    older = fit_outputs(targets["face"], texture=True)
    stale = [p for k, p in older.items() if k not in targets and p.exists()]
    with atomic_outputs(*targets.values(), remove=stale) as temps:
        tmp = dict(zip(keys, temps, strict=True))
        if face.texture is not None:
            encoded.update(png_many({"texture": face.texture}))
        write_face(face, tmp["face"], encoded)
        for view in PHOTO_VIEWS:
            tmp[view].write_bytes(encoded[view].tobytes())
        if face.texture is not None and "texture" in tmp:
            tmp["texture"].write_bytes(encoded["texture"].tobytes())
        tmp["report"].write_text(json.dumps(report, indent=2) + "\n", encoding="utf-8")
    return face
