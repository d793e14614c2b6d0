"""Bad inputs to the fit, the rig loader and the command line (issue 23): each a
:class:`facers.FacersError` subclass (on the command line: exit status 2 and one line naming
the flag or file, no traceback) and no output left.

- **fit options**: every numeric option of :mod:`facers.fit.options` (generated from its
  declarations: NaN, ±inf, out of range, a string, a list), the head, the keypoints;
- **photos**: a 20000² photo (array and file), a decompression bomb (a PNG claiming
  100000², a real deflate bomb), files that are no images, too small, missing, folders;
- **rigs**: ``feature_lines`` as a list, bad landmark indices, a rig that is no JSON;
- **the CLI**: ``facers fit`` with NaN and out-of-range flags and bad photos, ``express
  --fps nan``, ``demo --size 20000``, ``morph`` and ``export`` of a corrupted face, outputs
  in the way. Each leaves nothing in the output folder.

The tables use the machinery of ``bad_input.py``; the kernels' tables are in
``test_bad_input.py``, the ``.face`` loader's in ``test_bad_input_load.py``.
"""

from __future__ import annotations

import contextlib
import functools
import io
import json
import struct
import zlib
from pathlib import Path
from typing import Any

import cv2
import facers
import facers.playback
import numpy as np
import pytest
from bad_input import Case, check, number_cases, one
from facers import errors
from facers.cli import main
from facers.fit.options import _specs
from facers.head import rig_document, write_obj
from subject_files import write_photos


@functools.cache
def _photos() -> tuple[np.ndarray[Any, Any], ...]:
    s = facers.synthetic_subject(1, size=256)
    return tuple(s.photo(v) for v in ("front", "left", "right"))


def _fit(**over: Any) -> object:
    f, left, r = _photos()
    kw: dict[str, Any] = {"front": f, "left": left, "right": r}
    kw.update(over)
    return facers.Fit(kw.pop("front"), kw.pop("left"), kw.pop("right"), **kw)


# --- the fit's options, from their declarations ---------------------------------------------


def _option_cases() -> list[Case]:
    out: list[Case] = []
    for name, _default, spec in _specs():
        if spec.kind not in ("float", "int", "smoothing"):
            continue
        bad: list[Any] = []
        if spec.low is not None:
            bad.append(spec.low - 1)
            if spec.low_open:
                bad.append(spec.low)
        if spec.high is not None:
            bad.append(spec.high * 2 + 1)
        if spec.kind == "int":
            bad += [1.5, True, "two"]
        common = number_cases("Fit", name, lambda v, n=name: _fit(**{n: v}), bad)
        # None is each nullable option's "computed from the photos".
        out += [c for c in common if not (spec.nullable and c.id.endswith("-None"))]
    return out


def _choice_cases() -> list[Case]:
    out = []
    for name, _default, spec in _specs():
        if spec.kind in ("choice", "bool"):
            for v in ("sometimes", 2, [True]):
                out.append(
                    one("Fit", name, repr(v), lambda n=name, x=v: _fit(**{n: x}), errors.InputError)
                )
    return out


FIT_CASES = [
    *_option_cases(),
    *_choice_cases(),
    one("Fit", "head", "'generic'", lambda: _fit(head="generic"), errors.InputError, "Head"),
    one("Fit", "head", "42", lambda: _fit(head=42), errors.InputError),
    one(
        "Fit",
        "unknown fit option(s)",
        "max_moves",
        lambda: _fit(max_moves=1.0),
        errors.InputError,
        "max_moves",
    ),
    one(
        "customize",
        "max_move",
        "nan",
        lambda: facers.customize(*_photos(), max_move=float("nan")),
        errors.InputError,
        "finite",
    ),
    one(
        "customize",
        "max_move",
        "-1",
        lambda: facers.customize(*_photos(), max_move=-1),
        errors.InputError,
        "> 0",
    ),
    one(
        "customize",
        "silhouette_passes",
        "'two'",
        lambda: facers.customize(*_photos(), silhouette_passes="two"),
        errors.InputError,
        "integer",
    ),
    one("Fit", "keypoints", "a number", lambda: _fit(keypoints=3), errors.InputError),
    one(
        "Fit", "keypoints", "not a file", lambda: _fit(keypoints="nope.json"), errors.FacersIOError
    ),
    one(
        "Fit",
        "keypoints",
        "nan point",
        lambda: _fit(keypoints={"front": {"nose_tip": [float("nan"), 3]}}),
        errors.InputError,
    ),
]


# --- photos ---------------------------------------------------------------------------------


def _png_claiming(width: int, height: int) -> bytes:
    """A small valid PNG whose header claims ``width`` x ``height`` (a decompression bomb's
    header: the decoder would allocate the claimed size)."""
    _ok, data = cv2.imencode(".png", np.zeros((300, 300, 3), np.uint8))
    b = bytearray(data.tobytes())
    b[16:24] = struct.pack(">II", width, height)
    b[29:33] = struct.pack(">I", zlib.crc32(bytes(b[12:29])))
    return bytes(b)


@functools.cache
def _deflate_bomb() -> bytes:
    """A real PNG of 20000 x 20000 grey zeros: 0.4 MB on disk, 400 MB decoded."""
    _ok, data = cv2.imencode(
        ".png", np.zeros((20000, 20000), np.uint8), [cv2.IMWRITE_PNG_COMPRESSION, 9]
    )
    return data.tobytes()


def _photo_file(content: bytes | None, name: str = "front.png") -> Any:
    def call(workdir: Path) -> object:
        p = workdir / name
        if content is None:
            p.mkdir()
        else:
            p.write_bytes(content)
        _, left, right = _photos()
        return facers.Fit(p, left, right)

    return call


def _photo_case(what: str, call: Any, error: type[errors.FacersError], match: str = "") -> Case:
    return Case(f"Fit-front-{what}", call, error, "front", match)


def _tiny_png() -> bytes:
    return cv2.imencode(".png", np.zeros((50, 50, 3), np.uint8))[1].tobytes()


PHOTO_CASES = [
    one(
        "Fit",
        "front",
        "20000² array",
        lambda: _fit(front=np.broadcast_to(np.uint8(0), (20000, 20000, 3))),
        errors.SizeError,
        "limit",
    ),
    one(
        "Fit",
        "front",
        "100000 x 10 array",
        lambda: _fit(front=np.broadcast_to(np.uint8(0), (10, 100000, 3))),
        errors.SizeError,
    ),
    one(
        "Fit",
        "front",
        "float array",
        lambda: _fit(front=np.zeros((256, 256, 3))),
        errors.DTypeError,
    ),
    one(
        "Fit",
        "front",
        "5 channels",
        lambda: _fit(front=np.zeros((256, 256, 5), np.uint8)),
        errors.ShapeError,
    ),
    one(
        "Fit",
        "front",
        "50² array",
        lambda: _fit(front=np.zeros((50, 50, 3), np.uint8)),
        errors.InputError,
        "at least",
    ),
    _photo_case(
        "PNG claiming 100000²",
        _photo_file(_png_claiming(100000, 100000)),
        errors.SizeError,
        "limit",
    ),
    _photo_case(
        "PNG claiming 20000²", _photo_file(_png_claiming(20000, 20000)), errors.SizeError, "limit"
    ),
    _photo_case(
        "PNG claiming 40000 x 300", _photo_file(_png_claiming(40000, 300)), errors.SizeError
    ),
    _photo_case("deflate bomb", _photo_file(_deflate_bomb()), errors.SizeError, "limit"),
    _photo_case("not an image", _photo_file(b"hello, world"), errors.FacersIOError),
    _photo_case("empty file", _photo_file(b""), errors.FacersIOError),
    _photo_case("truncated PNG", _photo_file(_tiny_png()[:40]), errors.FacersIOError),
    _photo_case("50² PNG", _photo_file(_tiny_png()), errors.InputError, "at least"),
    _photo_case("a folder", _photo_file(None), errors.FacersIOError),
    Case(
        "Fit-front-missing",
        lambda w: facers.Fit(w / "nope.png", *_photos()[1:]),
        errors.FacersIOError,
        "front",
    ),
]


# --- rigs -----------------------------------------------------------------------------------


def _rig_case(what: str, edit: Any, match: str = "") -> Case:
    def call(workdir: Path) -> object:
        head = facers.load_generic()
        doc = rig_document(head)
        edit(doc)
        rig = workdir / "rig.json"
        rig.write_text(doc if isinstance(doc, str) else json.dumps(doc))
        obj = workdir / "head.obj"
        write_obj(obj, head.vertices, head.triangles)
        return facers.load_head(obj, rig)

    return Case(f"load_head-rig-{what}", call, errors.RigError, "", match)


def _lines_as_list(doc: dict[str, Any]) -> None:
    doc["feature_lines"] = list(doc["feature_lines"].values())


def _first_landmark(value: Any) -> Any:
    def edit(doc: dict[str, Any]) -> None:
        doc["landmarks"][sorted(doc["landmarks"])[0]] = value

    return edit


RIG_CASES = [
    _rig_case("feature_lines a list", _lines_as_list, "feature_lines: expected an object"),
    _rig_case("landmark 1e9", _first_landmark(10**9), "out of range"),
    _rig_case("landmark -1", _first_landmark(-1), ""),
    _rig_case("landmark nan", _first_landmark(float("nan")), ""),
    _rig_case("no muscles", lambda d: d.pop("muscles"), "muscles"),
    _rig_case("jaw weights short", lambda d: d["jaw"].update(weights=[0.0]), "jaw"),
    _rig_case("vertex_count wrong", lambda d: d.update(vertex_count=3), "vertex_count"),
]


def _run_rig(case: Case, workdir: Path) -> None:
    """A rig case: the message starts with the rig file's path."""
    check(Case(case.id, case.call, case.error, str(workdir / "rig.json"), case.match), workdir)


# --- playback (express --animate's API) -------------------------------------------------------


def _tour(**over: Any) -> object:
    return facers.playback.preset_tour(facers.load_generic(), size=32, **over)


def _video(fps: Any) -> Any:
    def call(workdir: Path) -> object:
        (workdir / "out").mkdir()
        frames = iter([np.zeros((32, 32, 3), np.uint8)] * 3)
        return facers.playback.write_video(workdir / "out" / "x.mp4", frames, fps=fps)

    return call


PLAYBACK_CASES = [
    *number_cases("preset_tour", "fps", lambda v: _tour(fps=v), [0, -30]),
    *number_cases(
        "preset_tour", "seconds_per_preset", lambda v: _tour(seconds_per_preset=v), [0, 1e9]
    ),
    *(
        Case(f"write_video-fps-{v!r}", _video(v), errors.InputError, "fps")
        for v in (float("nan"), 0, -1.0, "x")
    ),
]

CASES = [*FIT_CASES, *PHOTO_CASES, *PLAYBACK_CASES]


def test_the_issue_lists_are_covered() -> None:
    ids = {c.id for c in CASES + RIG_CASES}
    for needed in (
        "customize-max_move-nan", "customize-max_move--1", "Fit-head-'generic'",
        "customize-silhouette_passes-'two'", "Fit-front-20000² array", "Fit-front-deflate bomb",
        "Fit-front-PNG claiming 100000²", "load_head-rig-feature_lines a list",
    ):  # fmt: skip
        assert needed in ids, needed
    assert len(CASES) + len(RIG_CASES) + len(CLI_CASES) >= 120


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_fit_input_raises_a_facers_error_naming_it(case: Case, tmp_path: Path) -> None:
    check(case, tmp_path)


@pytest.mark.parametrize("case", RIG_CASES, ids=[c.id for c in RIG_CASES])
def test_bad_rig_raises_a_rig_error_naming_the_file(case: Case, tmp_path: Path) -> None:
    _run_rig(case, tmp_path)


# --- the command line -----------------------------------------------------------------------


@functools.cache
def _good_face_bytes() -> bytes:
    import tempfile

    from face_mutations import small_face

    with tempfile.TemporaryDirectory() as tmp:
        return small_face().save(Path(tmp) / "a.face").read_bytes()


@functools.cache
def _photo_bytes() -> dict[str, bytes]:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        paths = write_photos(facers.synthetic_subject(1, size=256), Path(tmp))
        return {view: p.read_bytes() for view, p in paths.items()}


def _cli_inputs(workdir: Path) -> dict[str, Path]:
    """Good photos and a good face in ``workdir / "in"``; ``workdir / "out"`` empty."""
    src = workdir / "in"
    src.mkdir(exist_ok=True)
    (workdir / "out").mkdir(exist_ok=True)
    photos = {}
    for view, data in _photo_bytes().items():
        photos[view] = src / f"{view}.png"
        photos[view].write_bytes(data)
    face = src / "a.face"
    face.write_bytes(_good_face_bytes())
    bad = src / "bad.face"
    bad.write_bytes(_good_face_bytes()[:50_000])
    bomb = src / "bomb.png"
    bomb.write_bytes(_png_claiming(100000, 100000))
    return {**photos, "face": face, "bad": bad, "bomb": bomb}


def _fit_argv(p: dict[str, Path], out: Path, *extra: str, front: str = "") -> list[str]:
    return [
        "fit", "--front", front or str(p["front"]), "--left", str(p["left"]),
        "--right", str(p["right"]), "-o", str(out / "x.face"), *extra,
    ]  # fmt: skip


#: (id, argv builder(inputs, out) -> argv, what stderr must name)
CLI_CASES: list[tuple[str, Any, str]] = [
    ("fit --max-move nan", lambda p, o: _fit_argv(p, o, "--max-move", "nan"), "max_move"),
    ("fit --max-move -1", lambda p, o: _fit_argv(p, o, "--max-move", "-1"), "max_move"),
    ("fit --sigma inf", lambda p, o: _fit_argv(p, o, "--sigma", "inf"), "sigma"),
    ("fit --sigma 0", lambda p, o: _fit_argv(p, o, "--sigma", "0"), "sigma"),
    ("fit --head-height 1", lambda p, o: _fit_argv(p, o, "--head-height", "1"), "head_height"),
    (
        "fit --silhouette-passes two",
        lambda p, o: _fit_argv(p, o, "--silhouette-passes", "two"),
        "--silhouette-passes",
    ),
    (
        "fit --silhouette-passes 0",
        lambda p, o: _fit_argv(p, o, "--silhouette-passes", "0"),
        "silhouette_passes",
    ),
    ("fit --smoothing nan", lambda p, o: _fit_argv(p, o, "--smoothing", "nan"), "smoothing"),
    ("fit a missing photo", lambda p, o: _fit_argv(p, o, front=str(p["front"]) + ".nope"), "front"),
    ("fit a bomb photo", lambda p, o: _fit_argv(p, o, front=str(p["bomb"])), "front"),
    ("fit a face as photo", lambda p, o: _fit_argv(p, o, front=str(p["face"])), "front"),
    (
        "fit keypoints not a file",
        lambda p, o: _fit_argv(p, o, "--keypoints", str(o / "k.json")),
        "keypoints",
    ),
    (
        "fit into a missing folder",
        lambda p, o: [*_fit_argv(p, o)[:-2], "-o", str(o / "no" / "x.face")],
        "--output",
    ),
    (
        "express --fps nan",
        lambda p, o: ["express", "--animate", "--fps", "nan", "-o", str(o / "x.mp4")],
        "--fps",
    ),
    (
        "express --fps 0",
        lambda p, o: ["express", "--animate", "--fps", "0", "-o", str(o / "x.mp4")],
        "fps",
    ),
    (
        "express --seconds inf",
        lambda p, o: ["express", "--animate", "--seconds", "inf", "-o", str(o / "x.mp4")],
        "--seconds",
    ),
    (
        "express --intensity nan",
        lambda p, o: ["express", "--intensity", "nan", "-o", str(o / "x.png")],
        "--intensity",
    ),
    (
        "express --jaw inf",
        lambda p, o: ["express", "--jaw", "inf", "-o", str(o / "x.png")],
        "--jaw",
    ),
    ("express --size 0", lambda p, o: ["express", "--size", "0", "-o", str(o / "x.png")], "size"),
    (
        "express --size 100000",
        lambda p, o: ["express", "--size", "100000", "-o", str(o / "x.png")],
        "size",
    ),
    (
        "express a corrupted face",
        lambda p, o: ["express", str(p["bad"]), "-o", str(o / "x.png")],
        "bad.face",
    ),
    (
        "express a photo as face",
        lambda p, o: ["express", str(p["front"]), "-o", str(o / "x.png")],
        "front.png",
    ),
    ("express an unknown suffix", lambda p, o: ["express", "-o", str(o / "x.xyz")], "--output"),
    ("demo --size 20000", lambda p, o: ["demo", "-o", str(o / "demo"), "--size", "20000"], "size"),
    ("demo --size 10", lambda p, o: ["demo", "-o", str(o / "demo"), "--size", "10"], "size"),
    ("demo --frames 1", lambda p, o: ["demo", "-o", str(o / "demo"), "--frames", "1"], "frames"),
    ("demo into a missing folder", lambda p, o: ["demo", "-o", str(o / "no" / "demo")], "outdir"),
    (
        "morph a corrupted face",
        lambda p, o: ["morph", str(p["bad"]), str(p["face"]), "-o", str(o / "m.mp4")],
        "bad.face",
    ),
    (
        "morph --frames 1",
        lambda p, o: [
            "morph",
            str(p["face"]),
            str(p["face"]),
            "--frames",
            "1",
            "-o",
            str(o / "m.mp4"),
        ],
        "frames",
    ),
    (
        "morph --fps nan",
        lambda p, o: [
            "morph",
            str(p["face"]),
            str(p["face"]),
            "--fps",
            "nan",
            "-o",
            str(o / "m.mp4"),
        ],
        "--fps",
    ),
    (
        "export a corrupted face",
        lambda p, o: ["export", str(p["bad"]), "-o", str(o / "x.obj")],
        "bad.face",
    ),
    (
        "export --intensity nan",
        lambda p, o: ["export", "--intensity", "nan", "-o", str(o / "x.obj")],
        "--intensity",
    ),
    ("export an unknown suffix", lambda p, o: ["export", "-o", str(o / "x.stl")], "path"),
]


@pytest.mark.parametrize("argv, names", [c[1:] for c in CLI_CASES], ids=[c[0] for c in CLI_CASES])
def test_bad_cli_input_exits_2_naming_it_and_writes_nothing(
    argv: Any, names: str, tmp_path: Path
) -> None:
    inputs = _cli_inputs(tmp_path)
    out = tmp_path / "out"
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        try:
            status = main(argv(inputs, out))
        except SystemExit as exc:  # argparse's errors
            status = int(exc.code or 0)
    message = err.getvalue()
    assert status == 2, message
    assert "Traceback" not in message, message
    assert message.startswith(("facers: error: ", "usage: ")), message
    assert names in message, message
    assert sorted(p.name for p in out.iterdir()) == [], message
