"""Showing expressions: contact sheets and real-time preset tours rendered to video.

Both render every frame with one fixed camera per view (framed on the neutral head with room
for the open jaw), so nothing jitters between frames.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ._io import atomic_outputs, output_path
from ._validate import as_positive
from .errors import FacersIOError, InputError
from .expressions import DEFAULT_RULE, PRESETS
from .render import Camera, render, render_arguments

__all__ = ["contact_sheet", "preset_tour", "write_video"]

_LABEL_COLOR = (235, 235, 235)


def _label(image: NDArray[np.uint8], text: str) -> NDArray[np.uint8]:
    out = np.ascontiguousarray(image)
    scale = out.shape[0] / 512
    cv2.putText(
        out, text, (int(12 * scale), int(34 * scale)), cv2.FONT_HERSHEY_SIMPLEX, 0.9 * scale,
        _LABEL_COLOR, max(1, round(2 * scale)), cv2.LINE_AA,
    )  # fmt: skip
    return out


def _cameras(head: Any, views: Sequence[str], size: int) -> list[Camera]:
    # Frame on the neutral head with the jaw open, so no preset leaves the picture.
    opened = head.pose(jaw_deg=12.0)
    both = np.concatenate([head.vertices, opened])
    return [Camera.for_view(v, both, size=size, margin=0.04) for v in views]


def contact_sheet(
    head: Any,
    *,
    presets: Sequence[str | None] = (None, *PRESETS),
    views: Sequence[str] = ("front", "three_quarter"),
    size: int = 320,
    rule: str = DEFAULT_RULE,
    intensity: float = 1.0,
) -> NDArray[np.uint8]:
    """A grid of renders: one column per preset (``None`` is neutral), one row per view.

    Parameters
    ----------
    head : Head
        Anything with ``pose``, ``vertices`` and ``triangles``; a textured head (``texture``,
        ``uv``, ``uv_triangles``) is drawn textured.
    presets : sequence of str or None
    views : sequence of str
        Named views (:data:`facers.VIEWS`).
    size : int
        Side of each square tile in pixels.

    Returns
    -------
    (len(views)·size, len(presets)·size, 3) uint8
    """
    cams = _cameras(head, views, size)
    tex = render_arguments(head)
    rows = []
    for cam in cams:
        tiles = []
        for preset in presets:
            posed = head.pose(preset, rule=rule, intensity=intensity)
            image = render(posed, head.triangles, camera=cam, **tex)
            tiles.append(_label(image, preset or "neutral"))
        rows.append(np.hstack(tiles))
    return np.vstack(rows)


def _smooth(x: float) -> float:
    return x * x * (3.0 - 2.0 * x)


def preset_tour(
    head: Any,
    *,
    presets: Sequence[str] = tuple(PRESETS),
    seconds_per_preset: float = 1.5,
    fps: float = 30.0,
    view: str = "three_quarter",
    size: int = 512,
    rule: str = DEFAULT_RULE,
) -> Iterator[NDArray[np.uint8]]:
    """Rendered frames of a smooth tour: neutral → each preset → neutral, eased (smoothstep).

    Yields (size, size, 3) uint8 frames lazily; posing uses the precomputed playback path.
    Its arguments are checked when it is called (an :class:`facers.InputError` naming the
    argument), before a frame is rendered.
    """
    fps = as_positive(fps, "fps")
    seconds_per_preset = as_positive(seconds_per_preset, "seconds_per_preset")
    if seconds_per_preset * fps > MAX_TOUR_FRAMES:
        raise InputError(
            f"seconds_per_preset: {seconds_per_preset:g} s at {fps:g} fps would be more than "
            f"{MAX_TOUR_FRAMES} frames per preset"
        )
    for p in presets:
        if p not in PRESETS:
            raise InputError(f"presets: unknown preset {p!r}; valid: {', '.join(PRESETS)}")
    (cam,) = _cameras(head, [view], size)
    n = max(2, round(seconds_per_preset * fps))
    return _tour(head, presets, n, cam, rule)


#: The most frames :func:`preset_tour` renders per preset (an hour at 30 fps).
MAX_TOUR_FRAMES = 108_000


def _tour(
    head: Any, presets: Sequence[str], n: int, cam: Camera, rule: str
) -> Iterator[NDArray[np.uint8]]:
    buf = np.empty_like(head.vertices)
    tex = render_arguments(head)
    for p in presets:
        for i in range(n):
            # Up and back down within each preset's slot: 0 → 1 → 0.
            w = _smooth(1.0 - abs(2.0 * i / (n - 1) - 1.0))
            posed = head.pose(p, intensity=w, rule=rule, out=buf)
            yield _label(render(posed, head.triangles, camera=cam, **tex), p)


def write_video(
    path: str | os.PathLike[str],
    frames: Iterator[NDArray[np.uint8]],
    *,
    fps: float = 30.0,
    total: int | None = None,
    progress: Callable[[int, int | None], None] | None = None,
) -> Path:
    """Encode RGB frames to an MP4 (OpenCV's ``mp4v``) or AVI (``MJPG``) by suffix.

    The file appears only once every frame is written. ``progress(i, total)`` is called after
    each frame.
    """
    target = output_path(path)
    fps = as_positive(fps, "fps")
    codecs = {".mp4": "mp4v", ".avi": "MJPG"}
    fourcc = codecs.get(target.suffix.lower())
    if fourcc is None:
        raise FacersIOError(f"path: unknown video format {target.suffix!r} (use .mp4 or .avi)")
    with atomic_outputs(target) as (tmp,):
        writer: Any = None
        count = 0
        try:
            for frame in frames:
                if writer is None:
                    h, w = frame.shape[:2]
                    writer = cv2.VideoWriter(str(tmp), cv2.VideoWriter.fourcc(*fourcc), fps, (w, h))
                    if not writer.isOpened():
                        raise FacersIOError(
                            f"path: OpenCV cannot open a {fourcc} writer for {target}"
                        )
                writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
                count += 1
                if progress is not None:
                    progress(count, total)
        finally:
            if writer is not None:
                writer.release()
        if count == 0:
            raise InputError("frames: no frames to write")
    return target
