"""The end-to-end demo (``facers demo``): the whole method on embedded data, in under a minute.

Two synthetic people (:func:`facers.synthetic_subject`, seeds 1 and 2) are photographed from
the front and both sides; each is then treated as a user would treat real photos:

1. the photos are written as PNGs;
2. :func:`facers.customize` fits the generic head to them with automatic keypoints, exactly
   as ``facers fit`` does on photos (no ground truth is used), and builds the texture mosaic;
   the fit report's keypoints and alignment are in each ``.face`` file;
3. the face is saved (``.face``), posed in the six presets of Table 2 (a textured contact
   sheet: neutral and the presets, front and three-quarter views) and exported (OBJ with its
   MTL and texture PNG, and a ``.glb`` with the muscle morph targets and preset animations);

and finally the two faces are morphed into each other (§4, eq. 9) as a video
(:func:`facers.morph.write_morph`).

Output layout (``outdir`` is created if missing; files in it are overwritten)::

    outdir/subject1/photo_front.png  photo_left.png  photo_right.png
    outdir/subject1/subject1.face
    outdir/subject1/contact_sheet.png
    outdir/subject1/head.obj  head.mtl  head.png (the texture)  head.glb
    outdir/subject2/...
    outdir/morph.mp4

Every file is written atomically (a temporary file renamed into place).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from ._io import write_image
from .errors import FacersIOError, InputError
from .face import Face
from .fit import customize
from .morph import write_morph
from .playback import contact_sheet
from .synthetic import synthetic_subject

__all__ = ["DEMO_SEEDS", "run_demo"]

#: The synthetic subjects of the demo.
DEMO_SEEDS: tuple[int, int] = (1, 2)


def _as_int(value: object, name: str, low: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        raise InputError(f"{name}: expected an integer ≥ {low}, got {value!r}")
    return value


def run_demo(
    outdir: str | os.PathLike[str] = "facers-demo",
    *,
    size: int = 512,
    frames: int = 60,
    sheet_size: int = 256,
    video_size: int = 512,
    view: str = "three_quarter",
    fps: float = 30.0,
    log: Callable[[str], None] | None = print,
    progress: Callable[[int, int | None], None] | None = None,
) -> dict[str, Path]:
    """Run the demo (module docstring) and return every file it wrote.

    Parameters
    ----------
    outdir : path, default ``"facers-demo"``
        Created if missing (its parent must exist).
    size : int, default 512
        Side of the synthetic photos in pixels (≥ 200; 512 keeps the demo well under a minute
        on two cores).
    frames : int, default 60
        Frames of the morph video (≥ 2).
    sheet_size : int, default 256
        Side of each contact-sheet tile.
    video_size : int, default 512
        Side of the morph video.
    view : str, default "three_quarter"
        The morph video's view (:data:`facers.VIEWS`).
    fps : float, default 30
        The morph video's frame rate.
    log : callable(str), optional
        Receives one line per step (default ``print``; None is silent).
    progress : callable(i, total), optional
        Called after each morph frame (the CLI's progress bar).

    Returns
    -------
    dict of str → Path
        Keys ``"subject1.photo_front"`` … ``"subject1.face"``, ``"subject1.sheet"``,
        ``"subject1.obj"``, ``"subject1.mtl"``, ``"subject1.texture"``, ``"subject1.glb"``, the
        same for ``subject2``, and ``"morph"``.

    Raises
    ------
    InputError
        A bad size or frame count.
    FacersIOError
        ``outdir`` cannot be created or written.
    """
    say = log if log is not None else (lambda _line: None)
    size = _as_int(size, "size", 200)
    frames = _as_int(frames, "frames", 2)
    out = Path(outdir)
    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise FacersIOError(f"outdir: cannot create {out}: {exc}") from None
    t_start = time.perf_counter()
    files: dict[str, Path] = {}
    faces: list[Face] = []
    for seed in DEMO_SEEDS:
        name = f"subject{seed}"
        folder = out / name
        try:
            folder.mkdir(exist_ok=True)
        except OSError as exc:
            raise FacersIOError(f"outdir: cannot create {folder}: {exc}") from None
        t0 = time.perf_counter()
        subject = synthetic_subject(seed, size=size)
        for view_name in ("front", "left", "right"):
            path = folder / f"photo_{view_name}.png"
            files[f"{name}.photo_{view_name}"] = write_image(path, subject.photo(view_name))
        t1 = time.perf_counter()
        face = customize(subject.front, subject.left, subject.right)  # textured
        t2 = time.perf_counter()
        files[f"{name}.face"] = face.save(folder / f"{name}.face")
        sheet = contact_sheet(face, size=sheet_size)
        files[f"{name}.sheet"] = write_image(folder / "contact_sheet.png", sheet)
        obj = face.export(folder / "head.obj")
        files[f"{name}.obj"] = obj
        files[f"{name}.mtl"] = obj.with_suffix(".mtl")
        files[f"{name}.texture"] = obj.with_suffix(".png")
        files[f"{name}.glb"] = face.export(folder / "head.glb")
        t3 = time.perf_counter()
        assert face.texture is not None
        say(
            f"{name}: photos {size}² ({t1 - t0:.1f} s), fitted and textured "
            f"({t2 - t1:.1f} s; texture {face.texture.shape[1]} x {face.texture.shape[0]}), "
            f"saved, posed, exported ({t3 - t2:.1f} s)"
        )
        faces.append(face)
    t0 = time.perf_counter()
    files["morph"] = write_morph(
        faces[0], faces[1], out / "morph.mp4", frames=frames, view=view, size=video_size,
        fps=fps, progress=progress,
    )  # fmt: skip
    dt = time.perf_counter() - t0
    say(f"morph: {frames} frames at {video_size}² ({dt:.1f} s, {frames / dt:.0f} frames/s)")
    say(f"wrote {len(files)} files under {out}/ in {time.perf_counter() - t_start:.1f} s:")
    width = max(len(k) for k in files)
    for key, path in files.items():
        say(f"  {key:<{width}}  {path}")
    return files
