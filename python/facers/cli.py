"""The ``facers`` command line: small functions over the public API, one per subcommand."""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from . import __version__
from .errors import FacersError, InputError

if TYPE_CHECKING:
    from .customize import Face

EPILOG = """examples:
  facers demo -o facers-demo
  facers morph a.face b.face --frames 60 -o morph.mp4
  facers express --preset happy --view front -o happy.png
  facers express --contact-sheet -o sheet.png
  facers express --animate -o expressions.mp4
  facers export --preset surprise -o surprise.glb
  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face
  facers batch jobs.jsonl -o outdir --jobs 2
"""


def _names(value: str | None) -> list[str] | None:
    """A comma-separated option as a list of names (None when not given)."""
    if value is None:
        return None
    return [n.strip() for n in value.split(",") if n.strip()]


def _load_head(args: argparse.Namespace) -> Any:
    from .head import load_generic, load_head

    if (args.head is None) != (args.rig is None):
        raise InputError("--head and --rig: give both (an OBJ and its JSON rig) or neither")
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
        "--intensity", type=float, default=1.0, help="scales muscles and jaw (default 1)"
    )
    p.add_argument("--jaw", type=float, default=None, metavar="DEG", help="jaw opening in degrees")
    p.add_argument("--rule", choices=list(GAIN), default=DEFAULT_RULE, help="muscle rule")
    p.add_argument("--head", type=Path, help="a generic head OBJ of your own (with --rig)")
    p.add_argument("--rig", type=Path, help="the JSON rig of --head")


def cmd_express(args: argparse.Namespace) -> int:
    """Render expressions of the head: one image, a contact sheet, or an animated tour."""
    from ._io import write_image
    from .playback import contact_sheet, preset_tour, write_video
    from .render import render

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
        image = render(posed, head.triangles, view=args.view, size=args.size)
    write_image(out, image, "--output")
    print(f"wrote {out} ({image.shape[1]} x {image.shape[0]})")
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    """Export the head as OBJ (posed) or glTF binary (morph targets, presets, jaw)."""
    head = _load_head(args)
    path = head.export(
        args.output, preset=args.preset, contractions=_contractions(args.set) or None,
        intensity=args.intensity, jaw_deg=args.jaw, rule=args.rule,
    )  # fmt: skip
    print(f"wrote {path}")
    return 0


def fit_outputs(output: str | Path, texture: bool = True) -> dict[str, Path]:
    """The files ``facers fit -o person.face`` writes: the face, one overlay per photo
    (``person.front.png`` ...), ``person.report.json`` and (``texture``) the texture mosaic
    ``person.texture.png``."""
    face = Path(output)
    stem = face.with_suffix("") if face.suffix else face
    out = {"face": face}
    for view in ("front", "left", "right"):
        out[view] = stem.with_name(f"{stem.name}.{view}.png")
    out["report"] = stem.with_name(f"{stem.name}.report.json")
    if texture:
        out["texture"] = stem.with_name(f"{stem.name}.texture.png")
    return out


def run_fit(
    front: str | os.PathLike[str],
    left: str | os.PathLike[str],
    right: str | os.PathLike[str],
    output: str | os.PathLike[str],
    *,
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    fix_orientation: bool = False,
    snake_lines: Sequence[str] | None = None,
    silhouettes: bool = True,
    ears: bool = True,
    sigma: float | None = None,
    smoothing: float | None = None,
    texture: bool = True,
    delight: bool | None = None,
    warp: str = "cubic",
) -> tuple[Face, dict[str, Path]]:
    """What ``facers fit`` does, as a function: customize the generic head to three photos and
    write the face, the overlays, the report and (``texture``) the texture mosaic
    (:func:`fit_outputs`), all or nothing.

    The arguments are those of :func:`facers.customize.customize`; ``output`` is the ``.face``
    path; ``texture=False`` skips the mosaic (SPEC §2); ``delight`` and ``warp`` are
    :func:`facers.texture.apply_texture`'s (None: when it makes the photos agree; the side
    warps' "cubic" or "linear" map). Returns the
    face and the written paths (keys of :func:`fit_outputs`).
    """
    import json
    from concurrent.futures import ThreadPoolExecutor

    from ._io import atomic_outputs, output_path
    from .customize import customize
    from .facefile import png_many as _png_many
    from .facefile import write_face as _write_face
    from .overlay import overlay
    from .normalize import load_photo
    from .texture import apply_texture

    targets = fit_outputs(Path(output), texture=texture)
    for key, path in targets.items():
        output_path(path, "--output" if key == "face" else f"--output ({key})")
    photos = {
        "front": load_photo(front, "front"),
        "left": load_photo(left, "left"),
        "right": load_photo(right, "right"),
    }
    face = customize(
        photos["front"], photos["left"], photos["right"], keypoints=keypoints,
        fix_orientation=fix_orientation, sigma=sigma, smoothing=smoothing,
        silhouettes=silhouettes, ears=ears,
        snake_lines=None if snake_lines is None else tuple(snake_lines),
    )  # fmt: skip
    if fix_orientation and any("swapped" in n for n in face.report["normalization"]):
        photos["left"], photos["right"] = photos["right"], photos["left"]
    for view in ("left", "right"):
        if fix_orientation and any(
            n.startswith(f"{view} photo looks mirrored") for n in face.report["normalization"]
        ):
            photos[view] = photos[view][:, ::-1]
    # The normalized photos' PNGs (for the .face) are encoded in a thread while the texture is
    # built: OpenCV releases the GIL, so the two overlap on two cores.
    with ThreadPoolExecutor(max_workers=1) as pool:
        photo_pngs = pool.submit(
            _png_many, {f"photo_{v}": face.photos[v] for v in ("front", "left", "right")}
        )
        if texture:
            apply_texture(face, delight=delight, warp=warp)  # sets face.report["texture"]
        encoded = photo_pngs.result()
    inputs = {"front": str(front), "left": str(left), "right": str(right)}
    report = {"inputs": inputs, **face.report}
    keys = list(targets)
    with atomic_outputs(*targets.values()) as temps:
        tmp = dict(zip(keys, temps, strict=True))
        # The rest at once (OpenCV encodes in parallel threads).
        overlays = {view: overlay(face, view, photos[view]) for view in ("front", "left", "right")}
        rest: dict[str, Any] = dict(overlays)
        if face.texture is not None:
            rest["texture"] = face.texture
        encoded.update(_png_many(rest))
        _write_face(face, tmp["face"], encoded)
        for view in ("front", "left", "right"):
            tmp[view].write_bytes(encoded[view].tobytes())
        if face.texture is not None and "texture" in tmp:
            tmp["texture"].write_bytes(encoded["texture"].tobytes())
        tmp["report"].write_text(json.dumps(report, indent=2), encoding="utf-8")
    return face, targets


def cmd_fit(args: argparse.Namespace) -> int:
    """Customize the generic head to three photos; write the face, overlays, report and
    texture mosaic."""
    t0 = time.perf_counter()
    face, targets = run_fit(
        args.front, args.left, args.right, args.output, keypoints=args.keypoints,
        fix_orientation=args.fix_orientation, sigma=args.sigma, smoothing=args.smoothing,
        snake_lines=_names(args.snake_lines), silhouettes=not args.no_silhouettes,
        ears=not args.no_ears, texture=not args.no_texture,
        delight={"auto": None, "on": True, "off": False}[args.delight], warp=args.side_warp,
    )  # fmt: skip
    dt = time.perf_counter() - t0
    res = [
        r["residual_px"]
        for per_view in face.report["lines"].values()
        for r in per_view.values()
        if r.get("residual_px") is not None
    ]
    print(f"wrote {targets['face']} ({face.n_vertices} vertices) in {dt:.2f} s")
    sil = face.report.get("silhouette_constraints", {})
    if sil:
        print("  silhouette constraints: " + ", ".join(f"{v} {n}" for v, n in sil.items()))
    for view, ear in face.report.get("ears", {}).items():
        if ear.get("used"):
            dx, dy = ear["shift_px"]
            print(
                f"  {view} ear: moved ({dx:+.1f}, {dy:+.1f}) px, scaled {ear['scale']:.2f} "
                f"(correlation {ear['score']:.2f})"
            )
        else:
            print(f"  {view} ear: not registered ({ear.get('skipped', 'no match')})")
    if res:
        print(f"  snake residual (mean over {len(res)} lines): {sum(res) / len(res):.2f} px")
    rms = ", ".join(f"{v} {e:.1f} px" for v, e in face.report["alignment_rms_px"].items())
    print(f"  keypoint alignment RMS: {rms}")
    for note in face.report["normalization"]:
        print(f"  note: {note}")
    if "texture" in face.report:
        tr = face.report["texture"]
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
    from .customize import load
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
    """Run a jobs file in parallel; print a summary; non-zero if a job failed or a line was bad."""
    from .batch import MANIFEST_NAME, REPORT_NAME, run_batch

    try:
        report = run_batch(
            args.jobs_file, args.output, workers=args.jobs, force=args.force,
            progress=_progress("jobs", unit="job"),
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
    print(
        f"batch: {len(report.done)} done, {len(report.skipped)} skipped, "
        f"{len(report.failed)} failed, {len(report.bad_lines)} bad lines in "
        f"{report.wall_seconds:.1f} s ({report.workers} workers x "
        f"{report.threads_per_worker} threads)"
    )
    print(f"  report: {report.outdir / REPORT_NAME}")
    return 0 if report.ok else 1


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``facers``."""
    from .render import VIEWS

    parser = argparse.ArgumentParser(
        prog="facers",
        description="Three photos of a person to a textured, animatable 3D head "
        "(Mei Li 2002). Fit a face to photos, pose it, render it, export it.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--version", action="version", version=f"facers {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser(
        "express",
        help="render expressions (image, contact sheet, video)",
        description="Pose the head with muscles and jaw and render it. Default: one image of "
        "the pose; --contact-sheet: neutral and the six presets from the front and "
        "three-quarter; --animate: a smooth tour through the presets, as video.",
        epilog="examples:\n  facers express --preset happy --view front -o happy.png\n"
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
    p.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    p.add_argument("--seconds", type=float, default=1.5, help="video seconds per preset")
    p.add_argument("-o", "--output", required=True, help=".png/.jpg, or .mp4/.avi with --animate")
    p.set_defaults(handler=cmd_express)

    p = sub.add_parser(
        "export",
        help="write the head as .obj or .glb",
        description="Write the head: .glb carries 18 muscle morph targets, the six presets as "
        "animations and the jaw as a skinned joint (a pose given here becomes the default "
        "weights); .obj writes the posed mesh with normals.",
        epilog="examples:\n  facers export -o head.glb\n"
        "  facers export --preset happy -o happy.obj",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _add_pose_options(p)
    p.add_argument("-o", "--output", required=True, help="output .obj or .glb")
    p.set_defaults(handler=cmd_export)

    p = sub.add_parser(
        "fit",
        help="customize the head to three photos (front, left, right profile)",
        description="Fit the generic head to a person (SPEC §1): normalize the photos and find "
        "the keypoints, scale (eq. 1), align, match the mesh's outline to each photo's "
        "silhouette (and fit chosen feature lines with snakes), deform (eq. 3). Writes the "
        "face file and, beside it, overlays of the fit on each photo (NAME.front.png, "
        "NAME.left.png, NAME.right.png), NAME.report.json and the texture mosaic "
        "NAME.texture.png (SPEC §2; the face file carries it too).",
        epilog="examples:\n  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face\n"
        "  facers fit --front f.jpg --left l.jpg --right r.jpg --keypoints kp.json -o p.face\n"
        "  facers fit --front f.jpg --left l.jpg --right r.jpg --snake-lines side_contour "
        "-o p.face",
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
    p.add_argument("--keypoints", type=Path, help="a JSON of keypoints overriding detection")
    p.add_argument(
        "--fix-orientation", action="store_true",
        help="mirror or swap side photos whose nose points the wrong way",
    )  # fmt: skip
    p.add_argument(
        "--snake-lines", metavar="NAMES",
        help="comma-separated feature lines to fit with snakes (default none: the silhouettes "
        "and keypoints constrain the fit; e.g. side_contour,front_contour)",
    )  # fmt: skip
    p.add_argument(
        "--no-silhouettes", action="store_true",
        help="do not constrain the fit by the photos' silhouettes",
    )  # fmt: skip
    p.add_argument(
        "--no-ears", action="store_true",
        help="do not register the ears in the profile photos (they keep eq. 1's place)",
    )  # fmt: skip
    p.add_argument("--sigma", type=float, default=None, help="σ of eq. 3 (model units)")
    p.add_argument(
        "--smoothing", type=float, default=None, metavar="LAMBDA",
        help="eq. 3's smoothing λ for every constraint (0: exact interpolation, as the paper; "
        "default: facers.customize.SMOOTHING, 1 for detected measurements, 0.1 for --keypoints)",
    )  # fmt: skip
    p.add_argument(
        "--no-texture", action="store_true",
        help="skip the texture mosaic (SPEC §2; default: texture the face, NAME.texture.png)",
    )  # fmt: skip
    p.add_argument(
        "--delight", choices=("auto", "on", "off"), default="auto",
        help="divide each photo's estimated light out of the texture (render with "
        "facers.texture.photo_light to see a photo's lighting again): auto (default) when the "
        "photos' shading disagrees, as with a key light that moves with the camera",
    )  # fmt: skip
    p.add_argument(
        "--side-warp", choices=("cubic", "linear"), default="cubic",
        help="the side photos' row warps between their control columns: a monotone cubic "
        "(default) or the paper's piecewise-linear stretch (SPEC §2.1)",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help="the output .face file")
    p.set_defaults(handler=cmd_fit)

    from .expressions import PRESETS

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
    p.add_argument("--intensity", type=float, default=1.0, help="scales the preset (default 1)")
    p.add_argument("--fps", type=float, default=30.0, help="video frame rate (default 30)")
    p.add_argument(
        "--method", choices=["texture", "direct"], default="direct",
        help="direct (default): eq. 9 at the render's samples, one render blending both "
        "textures (faster, no artefacts where the uv mesh folds); texture: render the eq. 9 "
        "intermediate texture",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help=".mp4/.avi, a folder/, or a .png pattern")
    p.set_defaults(handler=cmd_morph)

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

    p = sub.add_parser(
        "batch",
        help="run many fit/morph/render jobs from a JSON Lines file, in parallel",
        description="Run the jobs of JOBS_FILE (one JSON object per line; blank lines and "
        "# comments are ignored) in parallel worker processes, writing into OUTDIR. Every "
        "line is checked first; a bad line is reported with its number and the rest run. "
        "Jobs whose .face input is another job's output run after it. Finished jobs are "
        "skipped on a rerun (OUTDIR/batch-manifest.json) unless --force; a failed job is "
        "reported and the others go on. Writes OUTDIR/batch-report.json. Exit status 1 if "
        "a job failed or a line was bad.",
        epilog="""jobs (fields: type, default; * required):
  fit     front*, left*, right* (photo paths), keypoints (path or object), fix_orientation
          (false), snake_lines (list, null), silhouettes (true), ears (true), sigma (null),
          smoothing (null), texture (true),
          output ("<id>.face"; the overlays, <stem>.report.json and <stem>.texture.png
          beside it, as facers fit writes)
  morph   a*, b* (.face paths), frames (60), view ("front"), size (512), preset (null),
          intensity (1), fps (30), output ("<id>.mp4"; .mp4, .avi or a folder for PNG frames)
  render  face* (.face path), preset (null), intensity (1), jaw (degrees, null),
          view ("front"), size (512), output ("<id>.png"; .png or .jpg)
  every   kind*, id ("<kind>-<line>"; letters, digits, . _ -)
input paths are relative to the jobs file's folder, except a .face input equal to another
job's output, which is that output (in OUTDIR); outputs are relative to OUTDIR.

example jobs.jsonl:
  {"id": "alice", "kind": "fit", "front": "a_f.png", "left": "a_l.png", "right": "a_r.png"}
  {"id": "bob", "kind": "fit", "front": "b_f.png", "left": "b_l.png", "right": "b_r.png"}
  {"id": "ab", "kind": "morph", "a": "alice.face", "b": "bob.face", "frames": 60}
  {"kind": "render", "face": "alice.face", "preset": "happy", "view": "three_quarter"}

examples:
  facers batch jobs.jsonl -o out
  facers batch jobs.jsonl -o out --jobs 1 --force""",
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("jobs_file", type=Path, help="the jobs file (.jsonl)")
    p.add_argument(
        "-o", "--output", required=True, type=Path, metavar="OUTDIR", help="the output folder"
    )
    p.add_argument(
        "-j", "--jobs", type=int, default=None, metavar="N",
        help="worker processes (default: one per core); each gets cores/N Rust threads",
    )  # fmt: skip
    p.add_argument("--force", action="store_true", help="re-run jobs finished by an earlier run")
    p.set_defaults(handler=cmd_batch)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return 0
    try:
        return int(handler(args) or 0)
    except FacersError as exc:
        print(f"facers: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
