"""The ``facers`` command line: small functions over the public API, one per subcommand."""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from . import __version__
from .errors import FacersError, InputError

EPILOG = """examples:
  facers express --preset happy --view front -o happy.png
  facers express --contact-sheet -o sheet.png
  facers express --animate -o expressions.mp4
  facers export --preset surprise -o surprise.glb
  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face
"""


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


def _progress(label: str) -> Any:
    """A progress callback printing to stderr (tqdm when it is installed)."""
    try:
        from tqdm import tqdm
    except ImportError:  # pragma: no cover - tqdm is a dependency
        return lambda i, total: None
    bar: dict[str, Any] = {}

    def update(i: int, total: int | None) -> None:
        if "bar" not in bar:
            bar["bar"] = tqdm(total=total, desc=label, unit="frame", leave=False)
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


def cmd_fit(args: argparse.Namespace) -> int:
    """Customize the generic head to three photos; write the face, overlays, report and
    texture mosaic."""
    import json

    import cv2

    from ._io import atomic_outputs, output_path
    from .customize import _write_face, customize, overlay
    from .normalize import load_photo
    from .texture import apply_texture

    t0 = time.perf_counter()
    targets = fit_outputs(args.output, texture=not args.no_texture)
    for key, path in targets.items():
        output_path(path, "--output" if key == "face" else f"--output ({key})")
    photos = {
        "front": load_photo(args.front, "front"),
        "left": load_photo(args.left, "left"),
        "right": load_photo(args.right, "right"),
    }
    face = customize(
        photos["front"], photos["left"], photos["right"], keypoints=args.keypoints,
        fix_orientation=args.fix_orientation, snakes=not args.no_snakes, sigma=args.sigma,
    )  # fmt: skip
    if args.fix_orientation and any("swapped" in n for n in face.report["normalization"]):
        photos["left"], photos["right"] = photos["right"], photos["left"]
    for view in ("left", "right"):
        if args.fix_orientation and any(
            n.startswith(f"{view} photo looks mirrored") for n in face.report["normalization"]
        ):
            photos[view] = photos[view][:, ::-1]
    if not args.no_texture:
        apply_texture(face)  # sets face.report["texture"]
    inputs = {"front": str(args.front), "left": str(args.left), "right": str(args.right)}
    report = {"inputs": inputs, **face.report}
    keys = list(targets)
    with atomic_outputs(*targets.values()) as temps:
        tmp = dict(zip(keys, temps, strict=True))
        _write_face(face, tmp["face"])
        for view in ("front", "left", "right"):
            img = overlay(face, view, photos[view])
            ok, data = cv2.imencode(".png", cv2.cvtColor(img, cv2.COLOR_RGB2BGR))
            if not ok:
                raise InputError(f"cannot encode the {view} overlay")
            tmp[view].write_bytes(data.tobytes())
        if face.texture is not None and "texture" in tmp:
            ok, data = cv2.imencode(".png", cv2.cvtColor(face.texture, cv2.COLOR_RGB2BGR))
            if not ok:
                raise InputError("cannot encode the texture mosaic")
            tmp["texture"].write_bytes(data.tobytes())
        tmp["report"].write_text(json.dumps(report, indent=2), encoding="utf-8")
    dt = time.perf_counter() - t0
    res = [
        r["residual_px"]
        for per_view in face.report["lines"].values()
        for r in per_view.values()
        if r.get("residual_px") is not None
    ]
    mean_res = f"{sum(res) / len(res):.2f} px" if res else "n/a"
    print(f"wrote {targets['face']} ({face.n_vertices} vertices) in {dt:.2f} s")
    print(f"  snake residual (mean over {len(res)} lines): {mean_res}")
    rms = ", ".join(f"{v} {e:.1f} px" for v, e in face.report["alignment_rms_px"].items())
    print(f"  keypoint alignment RMS: {rms}")
    for note in face.report["normalization"]:
        print(f"  note: {note}")
    if "texture" in face.report:
        tr = face.report["texture"]
        seams = ", ".join(f"{k} {v:.2f}" for k, v in tr["seam_ratio"].items())
        print(
            f"  texture: {targets['texture']} ({tr['width']} x {tr['height']}) in "
            f"{tr['seconds']:.2f} s; seam ratio (blended / plain) {seams}"
        )
    print(f"  overlays: {', '.join(str(targets[v]) for v in ('front', 'left', 'right'))}")
    print(f"  report: {targets['report']}")
    return 0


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
        description="Fit the generic head to a person (SPEC §1): normalize the photos, "
        "align, fit the feature lines with snakes, deform. Writes the face file and, beside "
        "it, overlays of the fitted lines on each photo (NAME.front.png, NAME.left.png, "
        "NAME.right.png), NAME.report.json and the texture mosaic NAME.texture.png (SPEC §2; "
        "the face file carries it too).",
        epilog="examples:\n  facers fit --front f.jpg --left l.jpg --right r.jpg -o person.face\n"
        "  facers fit --front f.jpg --left l.jpg --right r.jpg --keypoints kp.json -o p.face",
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
    p.add_argument("--no-snakes", action="store_true", help="skip the snakes (eq. 1 + keypoints)")
    p.add_argument("--sigma", type=float, default=None, help="σ of eq. 3 (model units)")
    p.add_argument(
        "--no-texture", action="store_true",
        help="skip the texture mosaic (SPEC §2; default: texture the face, NAME.texture.png)",
    )  # fmt: skip
    p.add_argument("-o", "--output", required=True, help="the output .face file")
    p.set_defaults(handler=cmd_fit)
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
