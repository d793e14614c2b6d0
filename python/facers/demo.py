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

Output layout::

    outdir/subject1/photo_front.png  photo_left.png  photo_right.png
    outdir/subject1/subject1.face
    outdir/subject1/contact_sheet.png
    outdir/subject1/head.obj  head.mtl  head.png (the texture)  head.glb
    outdir/subject2/...
    outdir/morph.mp4

The tree is one output set (:func:`facers._io.atomic_outputs`): it is written under a hidden
temporary name and appears only when the demo has finished. A new ``outdir`` appears by one
rename; in an existing one, ``subject1/``, ``subject2/`` and ``morph.mp4`` replace the older
demo's (``morph.mp4`` last) and anything else in it is left alone. A demo that fails or is
killed leaves nothing (or the older demo).
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from pathlib import Path

from ._io import atomic_outputs, write_image
from ._validate import as_positive
from .errors import FacersIOError, InputError
from .face import Face
from .fit import customize
from .fit.photos import MAX_PIXELS, MIN_SIDE
from .morph import write_morph
from .playback import contact_sheet
from .render import MAX_SIDE, VIEWS
from .synthetic import synthetic_subject

__all__ = ["DEMO_SEEDS", "run_demo"]

#: The synthetic subjects of the demo.
DEMO_SEEDS: tuple[int, int] = (1, 2)


#: The largest ``size``: the fit's largest photo (:data:`facers.fit.photos.MAX_PIXELS`).
MAX_SIZE = int(MAX_PIXELS**0.5)


def _as_int(value: object, name: str, low: int, high: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < low:
        limit = f" and ≤ {high}" if high is not None else ""
        raise InputError(f"{name}: expected an integer ≥ {low}{limit}, got {value!r}")
    if high is not None and value > high:
        raise InputError(f"{name}: expected an integer ≥ {low} and ≤ {high}, got {value!r}")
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
        Side of the synthetic photos in pixels, 200 to 8192 (:data:`MAX_SIZE`: the fit's
        largest photo); 512 keeps the demo well under a minute on two cores.
    frames : int, default 60
        Frames of the morph video (≥ 2).
    sheet_size : int, default 256
        Side of each contact-sheet tile (the sheet is 7 x 2 tiles, at most 16384 pixels wide).
    video_size : int, default 512
        Side of the morph video (at most 16384).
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
        A bad size, frame count, view or frame rate (before anything is written).
    FacersIOError
        ``outdir`` cannot be created or written.
    """
    size = _as_int(size, "size", MIN_SIDE, MAX_SIZE)
    frames = _as_int(frames, "frames", 2)
    _as_int(sheet_size, "sheet_size", 16, MAX_SIDE // 7)
    _as_int(video_size, "video_size", 16, MAX_SIDE)
    as_positive(fps, "fps")
    if view not in VIEWS:
        raise InputError(f"view: expected one of {', '.join(VIEWS)}, got {view!r}")
    out = Path(outdir)
    if out.exists() and not out.is_dir():
        raise FacersIOError(f"outdir: {out} exists and is not a folder")
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise FacersIOError(f"outdir: cannot create {out}: folder {parent} does not exist")
    if out.is_dir():
        names = ["morph.mp4", *(f"subject{seed}" for seed in DEMO_SEEDS)]
        outputs = atomic_outputs(*(out / n for n in names))
    else:
        outputs = atomic_outputs(out, folder=True)
    t_start = time.perf_counter()
    with outputs as staged:
        root = staged[0] if len(staged) == 1 else staged[0].parent
        if len(staged) == 1:
            root.mkdir()
        files = _run(root, size, frames, sheet_size, video_size, view, fps, log, progress)
    files = {k: out / p.relative_to(root) for k, p in files.items()}
    say = log if log is not None else (lambda _line: None)
    say(f"wrote {len(files)} files under {out}/ in {time.perf_counter() - t_start:.1f} s:")
    width = max(len(k) for k in files)
    for key, path in files.items():
        say(f"  {key:<{width}}  {path}")
    return files


def _run(
    out: Path, size: int, frames: int, sheet_size: int, video_size: int, view: str,
    fps: float, log: Callable[[str], None] | None,
    progress: Callable[[int, int | None], None] | None,
) -> dict[str, Path]:  # fmt: skip
    """The demo written into ``out`` (the output set's staging folder): its files by key."""
    say = log if log is not None else (lambda _line: None)
    files: dict[str, Path] = {}
    faces: list[Face] = []
    for seed in DEMO_SEEDS:
        name = f"subject{seed}"
        folder = out / name
        folder.mkdir()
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
    return files
