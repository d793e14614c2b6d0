"""The ``facers`` command line: small functions over the public API, one per subcommand.

The top of the import graph: it imports the library, the library never imports it. The flags
of ``facers fit`` are generated from the fit's options (:func:`facers.fit.options.
cli_arguments`), as the fields of a batch fit job are (:mod:`facers.batch`).
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import threading
import time
import warnings
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NoReturn

from . import __version__
from .errors import FacersError, InputError

EPILOG = """examples:
  facers demo -o facers-demo
  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face
  facers express person.face --preset happy --view three_quarter -o happy.png
  facers export person.face --preset surprise -o surprise.glb
  facers morph a.face b.face --frames 60 -o morph.mp4
  facers express --contact-sheet -o sheet.png          # the generic head
  facers express --animate -o expressions.mp4
  facers batch jobs.jsonl -o outdir --jobs 2
  facers studio person.face
"""

#: The keypoints JSON, as ``facers fit --help`` shows it (the README has the same, and
#: ``examples/keypoints.json`` is one such file).
KEYPOINTS_HELP = """keypoints JSON (--keypoints): points that replace the automatic ones, in the
original photos' pixels [col, row] (col from the left, row from the top); any subset
of views and names (examples/keypoints.json in the repository, for FRLL subject 005):
  {
    "front": {"head_top": [690, 232], "chin": [652, 966]},
    "left": {"head_top": [700, 276], "back_of_head": [1030, 545]},
    "right": {}
  }
  front: head_top, chin, right_eye_outer, right_eye_inner, left_eye_inner,
         left_eye_outer, right_cheek, left_cheek, right_mouth, left_mouth, nose_tip
         (nose_tip: the bottom of the nose at the nostrils; sides are the subject's own:
         left_* appear on the image's right)
  left, right: head_top, chin, nose_tip, back_of_head, eye_corner (the outer corner)
The points the fit took from facial proportions are magenta in the overlays: those are
the ones to check. A corrected point moves the points derived from it too.
"""


def _finite(text: str) -> float:
    """An argparse type: a finite number (NaN and infinities refused at the flag, so that no
    command computes with them; ranges are checked by the API the command calls)."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if value != value or value in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def _load_head(args: argparse.Namespace) -> Any:
    """The head to pose: the fitted face given (a .face file), a head of one's own (--head and
    --rig), or the generic head."""
    from .facefile import load
    from .head import load_generic, load_head

    if (args.head is None) != (args.rig is None):
        raise InputError("--head and --rig: give both (an OBJ and its JSON rig) or neither")
    if args.face is not None:
        if args.head is not None:
            raise InputError("FACE and --head: give a fitted face or a head of your own, not both")
        return load(args.face)
    return load_generic() if args.head is None else load_head(args.head, args.rig)


def _contractions(items: Sequence[str]) -> dict[str, float]:
    out: dict[str, float] = {}
    for item in items:
        name, sep, value = item.partition("=")
        try:
            if not sep:
                raise ValueError
            out[name.strip()] = float(value)
        except ValueError:
            raise InputError(f"--set: expected NAME=VALUE, got {item!r}") from None
    return out


def _progress(label: str, unit: str = "frame") -> Any:
    """A progress callback printing to stderr (tqdm when it is installed)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return lambda i, total: None
    bar: dict[str, Any] = {}

    def update(i: int, total: int | None) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=total, desc=label, unit=unit, leave=False)
        bar["bar"].update(1)
        if total is not None and i >= total:
            bar["bar"].close()

    return update


def _add_pose_options(p: argparse.ArgumentParser) -> None:
    from .expressions import DEFAULT_RULE, GAIN, PRESETS

    p.add_argument(
        "face", nargs="?", type=Path, metavar="FACE",
        help="a fitted face (.face, from facers fit); default the generic head",
    )  # fmt: skip
    p.add_argument("--preset", choices=list(PRESETS), help="a Table 2 expression preset")
    p.add_argument(
        "--set",
        metavar="NAME=VALUE",
        action="append",
        default=[],
        help="a muscle contraction in Table 2's units, added to the preset "
        "(Zygomatic_Major=0.02 for both sides, Zygomatic_Major_L=0.02 for one); repeatable",
    )
    p.add_argument(
        "--intensity", type=_finite, default=1.0, help="scales muscles and jaw (default 1)"
    )
    p.add_argument(
        "--jaw", type=_finite, default=None, metavar="DEG", help="jaw opening in degrees"
    )
    p.add_argument("--rule", choices=list(GAIN), default=DEFAULT_RULE, help="muscle rule")
    p.add_argument("--head", type=Path, help="a generic head OBJ of your own (with --rig)")
    p.add_argument("--rig", type=Path, help="the JSON rig of --head")


def cmd_express(args: argparse.Namespace) -> int:
    """Render expressions of a face or the generic head: one image, a contact sheet, or an
    animated tour."""
    from ._io import write_image
    from .playback import contact_sheet, preset_tour, write_video
    from .render import render, render_arguments

    head = _load_head(args)
    out = Path(args.output)
    t0 = time.perf_counter()
    if args.animate:
        presets = [args.preset] if args.preset else None
        frames_per = max(2, round(args.seconds * args.fps))
        kwargs: dict[str, Any] = {"presets": presets} if presets else {}
        frames = preset_tour(
            head, seconds_per_preset=args.seconds, fps=args.fps, view=args.view,
            size=args.size, rule=args.rule, **kwargs,
        )  # fmt: skip
        total = frames_per * (len(presets) if presets else 6)
        write_video(out, frames, fps=args.fps, total=total, progress=_progress("rendering"))
        dt = time.perf_counter() - t0
        print(
            f"wrote {out}: {total} frames at {args.fps:g} fps ({total / dt:.0f} frames/s rendered)"
        )
        return 0
    if args.contact_sheet:
        image = contact_sheet(head, size=args.size if args.size != 512 else 320, rule=args.rule)
    else:
        posed = head.pose(
            args.preset, contractions=_contractions(args.set) or None,
            intensity=args.intensity, jaw_deg=args.jaw, rule=args.rule,
        )  # fmt: skip
        image = render(
            posed, head.triangles, view=args.view, size=args.size, **render_arguments(head)
        )
    write_image(out, image, "--output")
    print(f"wrote {out} ({image.shape[1]} x {image.shape[0]})")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export a face or the generic head as OBJ (posed) or glTF binary (morph targets,
    presets, jaw; a fitted face with its texture)."""
    head = _load_head(args)
    path = head.export(
        args.output, preset=args.preset, contractions=_contractions(args.set) or None,
        intensity=args.intensity, jaw_deg=args.jaw, rule=args.rule,
    )  # fmt: skip
    print(f"wrote {path}")
    return 0


class _ReadAhead:
    """``facers fit``'s photos read, and examined as the orientation stage examines them (face
    cascades, segmentation: cached with the photos' content), in a thread started before the
    parser and the fit import the rest of the package (about a second of importing on one
    core, while OpenCV's work runs on the other). With the default (learned) detector and no
    user keypoints, the landmark model's points in the front photo (what the front detection
    spends most of its time on, cached with the photo's content and the model) are found in a
    second thread once the front is examined, while the profiles are. Whatever fails here is
    left for the fit to find and report."""

    def __init__(self, paths: dict[str, str], landmarks: bool = False) -> None:
        # What the thread runs is imported before it runs it (never an import in two threads
        # at once): the reading first, the examination while the photos are read.
        import PIL.Image

        from .fit.photos import Photo, as_photo

        PIL.Image.preinit()
        self.paths = paths
        self.landmarks = landmarks
        self.photos: dict[str, Photo] | None = None
        self._read = threading.Event()
        ready = threading.Event()
        examine: list[Any] = []

        def run() -> None:
            try:
                try:
                    photos = {v: as_photo(p, v) for v, p in paths.items()}
                    self.photos = photos
                finally:
                    self._read.set()
                ready.wait()
                for view, photo in photos.items():
                    seen = examine[0](photo)
                    if view == "front" and len(examine) > 1 and seen.kind == "front":
                        threading.Thread(target=examine[1], args=(photo,), daemon=True,
                                         name="facers-landmarks").start()  # fmt: skip
            except Exception:  # the fit finds it again and reports it
                return

        threading.Thread(target=run, name="facers-read-ahead").start()
        try:
            from .fit.orientation import examine_photo

            examine.append(examine_photo)
            if landmarks:
                from .landmarks.detector import LandmarkDetector  # noqa: F401  (the model's)
                from .landmarks_fit import LearnedDetector

                examine.append(LearnedDetector().preload)
        finally:
            ready.set()

    @classmethod
    def start(cls, argv: Sequence[str]) -> _ReadAhead | None:
        """Start on ``facers fit``'s arguments (None when they name no three photos)."""
        pre = argparse.ArgumentParser(add_help=False, exit_on_error=False)
        for name in ("front", "left", "right", "keypoints", "detector"):
            pre.add_argument(f"--{name}")
        try:
            known, _ = pre.parse_known_args(list(argv))
        except (argparse.ArgumentError, SystemExit):
            return None
        paths = {v: getattr(known, v) for v in ("front", "left", "right")}
        if not all(isinstance(p, str) for p in paths.values()):
            return None
        # the learned model's points are the fit's unless the user's keypoints replace them
        landmarks = known.keypoints is None and known.detector in (None, "learned")
        return cls(paths, landmarks)

    def photos_of(self, front: Path, left: Path, right: Path) -> Any:
        """The photos read (a :class:`facers.fit.photos.Photos`) if they are these paths' and
        were read; else None."""
        from .fit.photos import Photos

        self._read.wait()
        given = {"front": front, "left": left, "right": right}
        if self.photos is None or any(Path(self.paths[v]) != given[v] for v in given):
            return None
        return Photos(**self.photos)


_READ_AHEAD: list[_ReadAhead] = []


def _import_ahead(flat: dict[str, Any]) -> None:
    """Import what the fit imports when it gets there (the learned landmarks, the texture)
    while the read-ahead thread still examines the photos, rather than between stages."""
    from .fit.options import FitOptions
    from .landmarks_fit import LearnedDetector

    try:
        opts = FitOptions.of(**flat)
    except FacersError:
        return  # the fit says what is wrong
    if isinstance(opts.keypoints.detector, LearnedDetector):
        importlib.import_module("facers.landmarks.detector")
    if opts.texture.texture:
        importlib.import_module("facers.texture")


def cmd_fit(args: argparse.Namespace) -> int:
    """Customize the generic head to three photos; write the face, overlays, report and
    texture mosaic."""
    from .fit.files import run_fit
    from .fit.options import cli_arguments

    flat = {}
    for arg in cli_arguments():
        value = arg.value(getattr(args, arg.name))
        if value is not None:
            flat[arg.name] = value
    read = None
    if _READ_AHEAD:
        _import_ahead(flat)
        read = _READ_AHEAD.pop().photos_of(args.front, args.left, args.right)
    t0 = time.perf_counter()
    face, targets = run_fit(
        args.front, args.left, args.right, args.output, keypoints=args.keypoints, read=read,
        **flat,
    )  # fmt: skip
    dt = time.perf_counter() - t0
    report = face.report
    print(f"wrote {targets['face']} ({face.n_vertices} vertices) in {dt:.2f} s")
    sil = report.get("silhouette_constraints", {})
    if sil:
        print("  silhouette constraints: " + ", ".join(f"{v} {n}" for v, n in sil.items()))
    for view, ear in report.get("ears", {}).items():
        if ear.get("used"):
            dx, dy = ear["shift_px"]
            print(
                f"  {view} ear: moved ({dx:+.1f}, {dy:+.1f}) px, scaled {ear['scale']:.2f} "
                f"(correlation {ear['score']:.2f})"
            )
        else:
            print(f"  {view} ear: not registered ({ear.get('skipped', 'no match')})")
    res = [
        r["residual_px"]
        for per_view in report["lines"].values()
        for r in per_view.values()
        if r.get("residual_px") is not None
    ]
    if res:
        print(f"  snake residual (mean over {len(res)} lines): {sum(res) / len(res):.2f} px")
    rms = ", ".join(f"{v} {e:.1f} px" for v, e in report["alignment_rms_px"].items())
    print(f"  keypoint alignment RMS: {rms}")
    estimated = [p for view, per in report["keypoints"].items() for k, e in per.items()
                 if e["source"] in ("anthropometric", "estimated")
                 for p in [f"{view} {k}"]]  # fmt: skip
    if estimated:
        print(f"  from facial proportions (hair over the skull): {', '.join(estimated)} "
              "(magenta in the overlays; correct with --keypoints)")  # fmt: skip
    hair = report.get("hair")
    if hair and hair.get("mode") != "none":
        print(f"  hair layer: {hair['moved']} scalp vertices raised, mean {hair['mean_pct']:.1f} %"
              f" of the head height (largest {hair['max_pct']:.1f} %)")  # fmt: skip
    if "texture" in report:
        tr = report["texture"]
        seams = ", ".join(f"{k} {v:.2f}" for k, v in tr["seam_ratio"].items())
        shading = tr.get("shading", {}).get("mode", "baked")
        how = "de-lit" if shading == "delit" else "the photos' shading"
        print(
            f"  texture: {targets['texture']} ({tr['width']} x {tr['height']}, {how}) in "
            f"{tr['seconds']:.2f} s; seam ratio (blended / plain) {seams}"
        )
    print(f"  overlays: {', '.join(str(targets[v]) for v in ('front', 'left', 'right'))}")
    print(f"  report: {targets['report']}")
    return 0


def cmd_morph(args: argparse.Namespace) -> int:
    """Render the 3D morph between two faces (§4) as a video or PNG frames."""
    from .facefile import load
    from .morph import write_morph

    t0 = time.perf_counter()
    face_a = load(args.face_a)
    face_b = load(args.face_b)
    path = write_morph(
        face_a, face_b, args.output, frames=args.frames, view=args.view, size=args.size,
        preset=args.preset, intensity=args.intensity, fps=args.fps,
        progress=_progress("morphing"), method=args.method,
    )  # fmt: skip
    dt = time.perf_counter() - t0
    print(
        f"wrote {path if path.suffix else args.output}: {args.frames} frames, {args.view} view, "
        f"{args.size} x {args.size} "
        f"in {dt:.2f} s"
    )
    if face_a.texture is None:
        print("  note: the faces have no texture (shape-only morph, rendered untextured)")
    return 0


def cmd_demo(args: argparse.Namespace) -> int:
    """Run the end-to-end demo on two synthetic subjects."""
    from .demo import run_demo

    run_demo(args.output, size=args.size, frames=args.frames, progress=_progress("morphing"))
    return 0


def cmd_batch(args: argparse.Namespace) -> int:
    """Run a jobs file on a Dask cluster; print a summary; non-zero if a job failed or a line
    was bad."""
    from .batch import MANIFEST_NAME, REPORT_NAME, run_batch

    try:
        report = run_batch(
            args.jobs_file, args.output, workers=args.jobs, scheduler=args.scheduler,
            force=args.force, progress=_progress("jobs", unit="job"),
            notify=lambda message: print(f"facers: {message}", file=sys.stderr),
        )  # fmt: skip
    except KeyboardInterrupt:
        print(
            f"\nfacers: batch interrupted; the finished jobs are recorded in "
            f"{args.output / MANIFEST_NAME}: run the same command again to resume",
            file=sys.stderr,
        )
        return 130
    for err in report.bad_lines:
        print(f"facers: bad line: {err}", file=sys.stderr)
    for r in report.failed:
        print(f"facers: job {r.id!r} (line {r.line}) failed: {r.error}", file=sys.stderr)
    where = "" if report.scheduler == "local" else f" on {report.scheduler}"
    print(
        f"batch: {len(report.done)} done, {len(report.skipped)} skipped, "
        f"{len(report.failed)} failed, {len(report.bad_lines)} bad lines in "
        f"{report.wall_seconds:.1f} s ({report.workers} workers x "
        f"{report.threads_per_worker} threads{where})"
    )
    print(f"  report: {report.outdir / REPORT_NAME}")
    return 0 if report.ok else 1


def _batch_epilog() -> str:
    """``facers batch --help``'s fields, from the jobs' schema (:mod:`facers.batch`)."""
    from .jobs import schema_lines

    return (
        "jobs (fields: type, default; * required):\n"
        + "\n".join(schema_lines())
        + """
input paths are relative to the jobs file's folder, except a .face input equal to another
job's output, which is that output (in OUTDIR); outputs are relative to OUTDIR.

where the jobs run: by default on a local Dask cluster of --jobs worker processes (one job at
a time each, cores/N Rust, OpenCV and BLAS threads), started for the batch and closed after
it. With --scheduler (or DASK_SCHEDULER_ADDRESS) on a running Dask cluster's workers: then
the jobs file, its inputs and OUTDIR must be on a filesystem every worker sees at the same
path (every worker writes a test file into OUTDIR before any job runs). A job whose worker
dies (killed, out of memory) runs again on another; one that kills its workers repeatedly
(Dask's distributed.scheduler.allowed-failures, 3) is reported failed.

example jobs.jsonl:
  {"id": "alice", "kind": "fit", "front": "a_f.png", "left": "a_l.png", "right": "a_r.png"}
  {"id": "bob", "kind": "fit", "front": "b_f.png", "left": "b_l.png", "right": "b_r.png"}
  {"id": "ab", "kind": "morph", "a": "alice.face", "b": "bob.face", "frames": 60}
  {"kind": "render", "face": "alice.face", "preset": "happy", "view": "three_quarter"}

examples:
  facers batch jobs.jsonl -o out
  facers batch jobs.jsonl -o out --jobs 1 --force
  facers batch jobs.jsonl -o /shared/out --scheduler tcp://10.0.0.5:8786"""
    )


def _add_express(sub: Any) -> None:
    """``facers express``: render expressions."""
    from .render import VIEWS

    p = sub.add_parser(
        "express",
        help="render expressions (image, contact sheet, video)",
        description="Pose a fitted face (FACE, a .face file; textured if it has a texture) or "
        "the generic head with muscles and jaw and render it. Default: one image of the pose; "
        "--contact-sheet: neutral and the six presets from the front and three-quarter; "
        "--animate: a smooth tour through the presets, as video.",
        epilog="examples:\n  facers express person.face --preset happy -o happy.png\n"
        "  facers express --preset happy --view front -o happy.png\n"
        "  facers express --set Zygomatic_Major_L=0.03 -o wink.png\n"
        "  facers express --contact-sheet -o sheet.png\n"
        "  facers express --animate --fps 30 -o tour.mp4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_pose_options(p)
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--contact-sheet", action="store_true", help="neutral + six presets, 2 views")
    mode.add_argument("--animate", action="store_true", help="a video tour through the presets")
    p.add_argument("--view", choices=list(VIEWS), default="front", help="camera (default front)")
    p.add_argument("--size", type=int, default=512, help="image side in pixels (default 512)")
    p.add_argument("--fps", type=_finite, default=30.0, help="video frame rate (default 30)")
    p.add_argument("--seconds", type=_finite, default=1.5, help="video seconds per preset")
    p.add_argument("-o", "--output", required=True, help=".png/.jpg, or .mp4/.avi with --animate")
    p.set_defaults(handler=cmd_express)


def _add_export(sub: Any) -> None:
    """``facers export``: export a face or the head."""
    p = sub.add_parser(
        "export",
        help="write the head as .obj or .glb",
        description="Write a fitted face (FACE, a .face file) or the generic head: .glb carries "
        "18 muscle morph targets, the six presets as animations and the jaw as a skinned joint "
        "(a pose given here becomes the default weights); .obj writes the posed mesh with "
        "normals (a textured face: with its MTL and texture PNG beside it).",
        epilog="examples:\n  facers export person.face -o person.glb\n"
        "  facers export -o head.glb\n"
        "  facers export --preset happy -o happy.obj",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_pose_options(p)
    p.add_argument("-o", "--output", required=True, help="output .obj or .glb")
    p.set_defaults(handler=cmd_export)


def _add_fit(sub: Any) -> None:
    """``facers fit``: fit the head to three photos."""
    p = sub.add_parser(
        "fit",
        help="customize the head to three photos (front, left, right profile)",
        description="Fit the generic head to a person (SPEC §1): normalize the photos and find "
        "the keypoints, scale (eq. 1), align, match the mesh's outline to each photo's "
        "silhouette, fit the eyes' lines with snakes (--snake-lines), deform (eq. 3). Writes the "
        "face file and, beside it, overlays of the fit on each photo (NAME.front.png, "
        "NAME.left.png, NAME.right.png), NAME.report.json and the texture "
        "NAME.texture.png (SPEC §2; the face file carries it too).",
        epilog="examples:\n  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face\n"
        "  facers fit --front f.jpg --left l.jpg --right r.jpg --keypoints kp.json -o p.face\n"
        "  facers fit --front f.jpg --left l.jpg --right r.jpg --snake-lines none "
        "-o p.face   # no snakes\n\n" + KEYPOINTS_HELP,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--front", required=True, type=Path, help="the front photo")
    p.add_argument(
        "--left", required=True, type=Path,
        help="the subject's left profile (nose pointing to the image's left)",
    )  # fmt: skip
    p.add_argument(
        "--right", required=True, type=Path,
        help="the subject's right profile (nose pointing to the image's right)",
    )  # fmt: skip
    p.add_argument(
        "--keypoints", type=Path, metavar="JSON",
        help="keypoints replacing the detected ones (format below; the overlays show which "
        "to check)",
    )  # fmt: skip
    from .fit.options import cli_arguments

    for arg in cli_arguments():
        p.add_argument(arg.flag, dest=arg.name, **arg.kwargs)
    p.add_argument("-o", "--output", required=True, help="the output .face file")
    p.set_defaults(handler=cmd_fit)


def _add_morph(sub: Any) -> None:
    """``facers morph``: morph two faces."""
    from .expressions import PRESETS
    from .render import VIEWS

    p = sub.add_parser(
        "morph",
        help="render the 3D morph between two faces (video or PNG frames)",
        description="Morph face A into face B (SPEC §4): shape, rig and texture (eq. 9) "
        "interpolate from t = 0 to 1 over --frames frames, rendered with one fixed camera. "
        "-o takes a .mp4/.avi video, a folder (frame_0000.png ...) or a PNG pattern with a "
        "frame number (frames/m_%03d.png). Nothing is left behind if it fails.",
        epilog="examples:\n  facers morph a.face b.face --frames 60 -o morph.mp4\n"
        "  facers morph a.face b.face --view three_quarter --preset happy -o morph.mp4\n"
        "  facers morph a.face b.face --frames 30 --size 256 -o frames/\n"
        "  facers morph a.face b.face --method texture -o morph.mp4",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("face_a", type=Path, help="the face at t = 0 (a .face file)")
    p.add_argument("face_b", type=Path, help="the face at t = 1 (same generic head)")
    p.add_argument("--frames", type=int, default=60, help="number of frames, ≥ 2 (default 60)")
    p.add_argument("--view", choices=list(VIEWS), default="front", help="camera (default front)")
    p.add_argument("--size", type=int, default=512, help="frame side in pixels (default 512)")
    p.add_argument("--preset", choices=list(PRESETS), help="hold a Table 2 expression throughout")
    p.add_argument("--intensity", type=_finite, default=1.0, help="scales the preset (default 1)")
    p.add_argument("--fps", type=_finite, default=30.0, help="video frame rate (default 30)")
    p.add_argument(
        "--method", choices=["texture", "direct"], default="direct",
        help="direct (default): eq. 9 at the render's samples, one render blending both "
        "textures (faster, no artefacts where the uv mesh folds); texture: render the eq. 9 "
        "intermediate texture",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help=".mp4/.avi, a folder/, or a .png pattern")
    p.set_defaults(handler=cmd_morph)


def _add_demo(sub: Any) -> None:
    """``facers demo``: the demo."""
    p = sub.add_parser(
        "demo",
        help="the whole method on two synthetic people, in under a minute",
        description="Generate two synthetic subjects, write their photos, fit the head to "
        "them, texture, save, pose in the six presets (contact sheets), export (OBJ + MTL + "
        "PNG, .glb) and morph one into the other (morph.mp4). Prints every file written.",
        epilog="examples:\n  facers demo\n  facers demo -o /tmp/demo --size 384 --frames 30",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("-o", "--output", default="facers-demo", help="folder (default facers-demo)")
    p.add_argument("--size", type=int, default=512, help="photo side in pixels (default 512)")
    p.add_argument("--frames", type=int, default=60, help="morph video frames (default 60)")
    p.set_defaults(handler=cmd_demo)


def _add_batch(sub: Any) -> None:
    """``facers batch``: run a jobs file."""
    p = sub.add_parser(
        "batch",
        help="run many fit/morph/render jobs from a JSON Lines file, on a Dask cluster",
        description="Run the jobs of JOBS_FILE (one JSON object per line; blank lines and "
        "# comments are ignored) as Dask tasks, on a local cluster of worker processes or "
        "on a running one (--scheduler), writing into OUTDIR. Every line is checked first; "
        "a bad line is reported with its number and the rest run. Jobs whose .face input is "
        "another job's output run after it. Finished jobs are skipped on a rerun "
        "(OUTDIR/batch-manifest.json) unless --force; a failed job is reported and the others "
        "go on. Writes OUTDIR/batch-report.json. Exit status 1 if a job failed or a line was "
        "bad.",
        epilog=_batch_epilog(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("jobs_file", type=Path, help="the jobs file (.jsonl)")
    p.add_argument(
        "-o", "--output", required=True, type=Path, metavar="OUTDIR", help="the output folder"
    )
    p.add_argument(
        "-j", "--jobs", type=int, default=None, metavar="N",
        help="worker processes of the local cluster (default: one per core); each gets "
        "cores/N Rust threads",
    )  # fmt: skip
    p.add_argument(
        "--scheduler", default=None, metavar="ADDRESS",
        help="a running Dask scheduler, e.g. tcp://10.0.0.5:8786 (default: "
        "DASK_SCHEDULER_ADDRESS, else a local cluster); paths must be shared with its workers",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="re-run jobs finished by an earlier run")
    p.set_defaults(handler=cmd_batch)


def _add_studio(sub: Any) -> None:
    # Listed here for --help; main() hands `facers studio ...` to facers.studio.main whole.
    sub.add_parser(
        "studio", add_help=False,
        help="the editor in a browser: fit, correct, animate, morph, export (facers studio -h)",
    )  # fmt: skip


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``facers``."""
    parser = argparse.ArgumentParser(
        prog="facers",
        description="Three photos of a person to a textured, animatable 3D head "
        "(Mei Li 2002). Fit a face to photos, pose it, render it, export it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"facers {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    adders = (_add_express, _add_export, _add_fit, _add_morph, _add_demo, _add_batch, _add_studio)
    for add in adders:
        add(sub)
    return parser


@contextmanager
def _plain_warnings() -> Iterator[None]:
    """Warnings printed as one line each (``facers: warning: ...``), not as Python's
    ``file:line: Category: message`` with the source line."""
    saved = warnings.showwarning

    def show(message: Warning | str, *args: Any, **kwargs: Any) -> None:
        print(f"facers: warning: {message}", file=sys.stderr)

    warnings.showwarning = show
    try:
        yield
    finally:
        warnings.showwarning = saved


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    args_list = list(sys.argv[1:] if argv is None else argv)
    if args_list[:1] == ["studio"]:
        from .studio import main as studio

        return studio(args_list[1:])
    if args_list[:1] == ["fit"]:
        ahead = _ReadAhead.start(args_list[1:])
        if ahead is not None:
            _READ_AHEAD[:] = [ahead]
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        with _plain_warnings():
            return int(handler(args) or 0)
    except FacersError as exc:
        print(f"facers: error: {exc}", file=sys.stderr)
        return 2


#: glibc's ``mallopt`` parameters (``<malloc.h>``) that :func:`_keep_freed_memory` sets.
_M_TRIM_THRESHOLD, _M_TOP_PAD, _M_MMAP_MAX, _M_ARENA_MAX = -1, -2, -4, -8


def _keep_freed_memory() -> bool:
    """Make the C allocator keep the memory a ``facers fit`` process frees, for the process's
    next arrays, instead of giving it back to the kernel (glibc only; elsewhere nothing).

    By default glibc serves every block above its mmap threshold (128 KB, growing with what is
    freed up to 32 MB) by a fresh ``mmap`` and unmaps it when it is freed: each of a fit's many
    short-lived photo-sized arrays (a 1350² RGB float32 is 22 MB) then costs its pages' faults
    and the kernel's zeroing of them again; on this VM (Firecracker with free page reporting)
    a page given back goes back to the host, and faulting it in again costs more still (perf:
    11.6 % of a fit's samples in the kernel's zeroing of fresh huge pages). Here: no ``mmap``
    (every block from a heap, grown by 64 MB at a time), the heaps never trimmed, and as many
    arenas as cores instead of up to 8 a core, so that what one thread frees serves the
    others (with one arena the threads of the photos' examination and detections, which run
    at once, waited for each other: those stages took 0.2-0.3 s longer on 16 subjects, paired;
    with two on this 2-core VM, 8 subjects paired, as long as with the default's 16; against
    ``main`` still 0.1-0.2 s longer, 16 subjects, while the later stages gain more).

    The fit computes the same (only where its arrays live changes; ``benches/
    bench_fit_process.py --check`` with one OpenCV thread against ``main``: identical on the
    16 subjects over 5 s at 21:50 with one arena, on 001, 020, 033, 036, 064, 103 with two).
    Measured 2026-12-24 23:27-23:45 with one arena (``python3 benches/bench_fit_process.py
    ../shared/faces/frll50 -n 50 --baseline /work/main``, load average 12-15, so only the CPU
    and the pairing say anything): median CPU 4.75 s against 5.34 s (1.12x; 0.64 s less per
    subject, less in 41 of 50), the deformation stage 0.33 s shorter; on 033 (three paired
    runs) system CPU 1.41 -> 0.75 s (page faults 142,000 -> 81,000), user CPU unchanged; on
    064, 069, 103 peak RSS 0.89-0.93 -> 0.70-0.74 GB. With two arenas (23:54, the 16 subjects,
    load average 5-12): median CPU 5.55 -> 4.97 s (system 1.13 -> 0.85 s), wall 7.24 ->
    6.62 s (less in 14 of 16), the deformation 0.32 s shorter. Set for ``facers fit`` only, a short
    process (:func:`run`), before any thread starts (glibc fixes its arenas' limit at the
    first thread's allocation). Returns whether the allocator took the settings."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes

    try:
        mallopt = ctypes.CDLL(None).mallopt
    except (OSError, AttributeError):  # not glibc (musl has no mallopt)
        return False
    mallopt.argtypes, mallopt.restype = (ctypes.c_int, ctypes.c_int), ctypes.c_int
    arenas = max(2, os.cpu_count() or 1)
    settings = ((_M_ARENA_MAX, arenas), (_M_MMAP_MAX, 0), (_M_TRIM_THRESHOLD, 2**31 - 1),
                (_M_TOP_PAD, 64 << 20))  # fmt: skip
    return all([mallopt(param, value) == 1 for param, value in settings])


def run() -> NoReturn:
    """The process's entry (``python -m facers``, the ``facers`` script): :func:`main`, then
    exit. After ``facers fit`` the process ends at once, without the interpreter's teardown:
    its files are written and closed by then, and tearing down what a fit leaves (some 60,000
    objects, the extension modules, the idle prefetch threads to join) cost 0.2-0.3 s of CPU,
    3-4 % of the command. Every other command exits as usual (the studio's and the batch's
    cleanup runs at exit). A ``facers fit`` process keeps the memory it frees
    (:func:`_keep_freed_memory`)."""
    argv = sys.argv[1:]
    if argv[:1] == ["fit"]:
        _keep_freed_memory()
    code = main()
    if argv[:1] == ["fit"]:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    raise SystemExit(code)


if __name__ == "__main__":
    run()
