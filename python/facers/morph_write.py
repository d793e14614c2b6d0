"""Writing a morph sequence (:func:`write_morph`): a video or PNG frames, atomically.

Re-exported by :mod:`facers.morph`."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from ._io import atomic_outputs, output_path, stale_frames
from ._validate import as_finite
from .errors import FacersIOError, InputError
from .face import Face

__all__ = ["FOLDER_PATTERN", "VIDEO_SUFFIXES", "write_morph"]

#: Video containers :func:`write_morph` writes (by suffix).
VIDEO_SUFFIXES = (".mp4", ".avi")
#: The frame names in a PNG folder.
FOLDER_PATTERN = "frame_%04d.png"


def _png_pattern(name: str) -> bool:
    """Whether ``name`` holds exactly one printf frame-number placeholder (``%d``, ``%04d``)."""
    try:
        return (name % 0) != (name % 1)
    except (TypeError, ValueError):
        return False


def _morph_target(path: str | os.PathLike[str]) -> tuple[str, Path, str]:
    """(mode, target, pattern): ``("video", file, "")`` or ``("png", folder, pattern)``."""
    text = os.fspath(path)
    p = Path(text)
    suffix = p.suffix.lower()
    if suffix in VIDEO_SUFFIXES:
        return "video", output_path(p), ""
    if suffix == ".png":
        if not _png_pattern(p.name):
            raise FacersIOError(
                f"path: a PNG frame pattern needs a frame-number placeholder such as "
                f"morph_%03d.png, got {p.name!r}"
            )
        folder = p.parent if str(p.parent) else Path(".")
        if not folder.is_dir():
            raise FacersIOError(f"path: cannot write {p}: folder {folder} does not exist")
        return "png", folder, p.name
    if p.is_dir() or text.endswith(("/", os.sep)) or not suffix:
        if p.exists() and not p.is_dir():
            raise FacersIOError(f"path: {p} exists and is not a folder")
        parent = p.parent if str(p.parent) else Path(".")
        if not parent.is_dir():
            raise FacersIOError(f"path: cannot create {p}: folder {parent} does not exist")
        return "png", p, FOLDER_PATTERN
    raise FacersIOError(
        f"path: unknown output {p.name!r}: use .mp4 or .avi (video), a folder, or a PNG "
        "pattern such as frames/morph_%03d.png"
    )


def _write_pngs(
    frames: Iterator[NDArray[np.uint8]], folder: Path, pattern: str, total: int,
    progress: Callable[[int, int | None], None] | None,
) -> Path:  # fmt: skip
    """Encode the frames as one output set (:func:`facers._io.atomic_outputs`): a new folder is
    written under a temporary name and renamed into place; in an existing folder the frames
    replace those of the same names, and frames an older, longer sequence left beyond them are
    removed."""
    import cv2

    if folder.is_dir():
        names = [folder / (pattern % i) for i in range(total)]
        outputs = atomic_outputs(*names, remove=stale_frames(folder, pattern, total))
    else:
        outputs = atomic_outputs(folder, folder=True)
    try:
        with outputs as paths:
            if len(paths) == 1 and not folder.is_dir():
                paths[0].mkdir()
                paths = [paths[0] / (pattern % i) for i in range(total)]
            count = 0
            for i, frame in enumerate(frames):
                ok, data = cv2.imencode(".png", cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
                if not ok:
                    raise FacersIOError(f"path: cannot PNG-encode frame {i}")
                paths[i].write_bytes(data.tobytes())
                count += 1
                if progress is not None:
                    progress(i + 1, total)
            if count != total:
                raise FacersIOError(f"path: {count} frames rendered, {total} expected")
    except FacersIOError as exc:
        if str(exc).startswith("path:"):
            raise
        raise FacersIOError(f"path: cannot write the frames into {folder}: {exc}") from exc
    except OSError as exc:
        raise FacersIOError(f"path: cannot write the frames into {folder}: {exc}") from exc
    return folder


def write_morph(
    face_a: Face,
    face_b: Face,
    path: str | os.PathLike[str],
    *,
    frames: int = 60,
    view: str = "front",
    size: int = 512,
    preset: str | None = None,
    intensity: float = 1.0,
    fps: float = 30.0,
    progress: Callable[[int, int | None], None] | None = None,
    method: str = "direct",
) -> Path:
    """Render the morph from ``face_a`` to ``face_b`` (:func:`morph_sequence`, kind
    ``"image"``) and write it, atomically: nothing appears at ``path`` unless every frame was
    written.

    Parameters
    ----------
    face_a, face_b : facers.Face
    path : str or path
        ``.mp4`` (OpenCV ``mp4v``) or ``.avi`` (``MJPG``): a video, written to a temporary file
        beside it and renamed. A folder (existing, ending in ``/`` or without a suffix): PNG
        frames ``frame_0000.png`` … in it. A ``.png`` pattern with a frame-number placeholder
        (``frames/morph_%03d.png``): PNG frames named by it in its (existing) folder. PNG
        frames are encoded into a temporary folder and moved in at the end; frames already
        there with other names are left alone.
    frames : int
        At least 2.
    view, size, preset, intensity
        As :func:`morph_sequence`.
    fps : float
        Video frame rate (> 0; checked for PNG output too).
    progress : callable(i, total), optional
        Called after each frame is written.
    method : {"direct", "texture"}
        Evaluate eq. 9 at the render's samples (default), or render the eq. 9 intermediate
        texture (:func:`morph_sequence`).

    Returns
    -------
    Path
        The video file, or the folder holding the PNG frames.

    Raises
    ------
    InputError
        Bad arguments (:func:`morph_sequence`), before any file is touched.
    FacersIOError
        An unknown output type, a missing folder, a write that failed.
    """
    from .morph import _as_frames, morph_sequence  # morph re-exports this module's names

    mode, target, pattern = _morph_target(path)
    rate = as_finite(fps, "fps")
    if rate <= 0:
        raise InputError(f"fps: must be > 0, got {rate}")
    n = _as_frames(frames)
    seq = morph_sequence(
        face_a, face_b, n, kind="image", view=view, size=size, preset=preset,
        intensity=intensity, method=method,
    )  # fmt: skip
    if mode == "video":
        from .playback import write_video

        return write_video(target, seq, fps=rate, total=n, progress=progress)
    return _write_pngs(seq, target, pattern, n, progress)
