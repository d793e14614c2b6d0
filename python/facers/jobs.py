"""The jobs file of ``facers batch``: its format, the check of every line, the jobs it holds
and the files each writes (:func:`parse_jobs`). :mod:`facers.batch` runs them.

Jobs file
---------
`JSON Lines <https://jsonlines.org>`_: one JSON object per line. Blank lines and lines whose
first non-blank character is ``#`` are ignored. Every object has a ``kind`` and optionally an
``id``; the other fields depend on the kind (type, default; *required* if no default)::

    fit     front, left, right  path, required      the three photos (SPEC §0)
            keypoints           path, object, null  keypoints JSON (as ``facers fit``)
            output              path, "<id>.face"   a ``.face``; beside it, like ``facers fit``,
                                                    <stem>.front.png, .left.png, .right.png,
                                                    <stem>.report.json and (texture)
                                                    <stem>.texture.png
            every fit option    as ``facers fit``   generated from :class:`facers.FitOptions`
                                                    (:mod:`facers.fit.options`): ``sigma``,
                                                    ``smoothing`` (a number, or an object of
                                                    λ per source), ``snake_lines`` (a list),
                                                    ``warp``, ``delight`` (true, false, null),
                                                    ``landmarks`` (true, "user", false) …;
                                                    ``facers batch --help`` lists them all
    morph   a, b                path, required      two ``.face`` files of one topology
            frames              int ≥ 2, 60         t = i / (frames − 1), both ends included
            view                str, "front"        one of :data:`facers.VIEWS`
            size                int, 512            frame side in pixels
            preset              str, null           a Table 2 preset both faces wear
            intensity           number, 1.0         scales the preset
            fps                 number > 0, 30      video frame rate
            output              path, "<id>.mp4"    ``.mp4``/``.avi``, or a folder name without
                                                    a suffix for PNG frames (frame_0000.png …);
                                                    written by :func:`facers.morph.write_morph`
    render  face                path, required      a ``.face`` file
            preset              str, null           a Table 2 preset (happy, angry, ...)
            intensity           number, 1.0         scales muscles and jaw
            jaw                 number, null        jaw opening in degrees
            view                str, "front"        one of :data:`facers.VIEWS`
            size                int, 512            image side in pixels
            output              path, "<id>.png"    ``.png`` or ``.jpg``

For example::

    # two people, a morph between them, a render of one
    {"id": "alice", "kind": "fit", "front": "a_f.png", "left": "a_l.png", "right": "a_r.png"}
    {"id": "bob", "kind": "fit", "front": "b_f.png", "left": "b_l.png", "right": "b_r.png"}
    {"id": "ab", "kind": "morph", "a": "alice.face", "b": "bob.face", "frames": 60}
    {"kind": "render", "face": "alice.face", "preset": "happy", "view": "three_quarter"}

Rules:

- ``id``: letters, digits, ``.``, ``_`` and ``-``, not starting with ``.``; default
  ``<kind>-<line number>`` (the render above is ``render-5``); unique in the file.
- Input paths are absolute or relative to the jobs file's folder, except that a relative
  ``.face`` input (``a``, ``b``, ``face``) equal to another job's ``output`` names that job's
  output in the output folder: the job then runs after that one, and fails without running if
  that one failed. (Only fit jobs write ``.face`` files and they read none, so there are no
  cycles.)
- ``output`` is relative to the output folder (sub-folders are made) and must stay inside it;
  no two jobs may write the same file, and a job that would write over an input file (a photo
  beside the jobs file when the output folder is that folder) fails instead.
- Unknown fields are errors (a misspelt optional field would otherwise be silently ignored).

Every line is checked before anything runs. A bad line (not JSON, not an object, unknown kind,
missing or unknown field, wrong type or value, duplicate id or output) is reported with its line
number (:class:`JobLineError`) and the other lines still run.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import FacersIOError, InputError

__all__ = ["KINDS", "Job", "JobLineError", "job_outputs", "parse_jobs", "schema_lines"]


class JobLineError(InputError):
    """A line of a jobs file that cannot be run; the message starts with ``FILE:LINE:``.

    Attributes
    ----------
    path : Path
        The jobs file.
    line : int
        The 1-based line number.
    reason : str
        What is wrong, without the location.
    """

    def __init__(self, path: Path, line: int, reason: str) -> None:
        super().__init__(f"{path.name}:{line}: {reason}")
        self.path = path
        self.line = line
        self.reason = reason


# --------------------------------------------------------------------------------------------
# The schema: per kind, field -> (check, default). A check takes the value and returns it
# normalized or raises _Bad with what is wrong.


class _Bad(Exception):
    pass


_REQUIRED = object()
_ID = re.compile(r"[A-Za-z0-9_\-][A-Za-z0-9_.\-]*\Z")
_Check = Callable[[Any], Any]


def _type_name(value: Any) -> str:
    return {
        bool: "a boolean",
        int: "an integer",
        float: "a number",
        str: "a string",
        list: "an array",
        dict: "an object",
        type(None): "null",
    }.get(type(value), type(value).__name__)


def _string(value: Any) -> str:
    if not isinstance(value, str) or not value:
        raise _Bad(f"expected a non-empty string, got {_type_name(value)} {value!r}")
    return value


def _path(*suffixes: str) -> _Check:
    def check(value: Any) -> str:
        s = _string(value)
        if suffixes and Path(s).suffix.lower() not in suffixes:
            raise _Bad(f"expected a {' or '.join(suffixes)} path, got {s!r}")
        return s

    return check


def _number(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise _Bad(f"expected a finite number, got {_type_name(value)} {value!r}")
    return float(value)


def _positive(value: Any) -> float:
    x = _number(value)
    if x <= 0:
        raise _Bad(f"expected a number > 0, got {value!r}")
    return x


def _integer(low: int, high: int | None = None) -> _Check:
    def check(value: Any) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise _Bad(f"expected an integer, got {_type_name(value)} {value!r}")
        if value < low or (high is not None and value > high):
            top = "" if high is None else f" and <= {high}"
            raise _Bad(f"expected an integer >= {low}{top}, got {value}")
        return value

    return check


def _choice(options: Iterable[str]) -> _Check:
    allowed = tuple(options)

    def check(value: Any) -> str:
        if value not in allowed:
            raise _Bad(f"expected one of {', '.join(allowed)}, got {value!r}")
        return str(value)

    return check


def _nullable(check: _Check) -> _Check:
    def nullable(value: Any) -> Any:
        return None if value is None else check(value)

    return nullable


def _keypoints(value: Any) -> Any:
    if value is None or isinstance(value, dict) or (isinstance(value, str) and value):
        return value
    raise _Bad(f"expected a JSON file's path, an object or null, got {_type_name(value)} {value!r}")


def _morph_output(value: Any) -> str:
    s = _string(value)
    if Path(s).suffix.lower() not in (".mp4", ".avi", ""):
        raise _Bad(f"expected a .mp4 or .avi video, or a folder name without a suffix, got {s!r}")
    return s


def _fit_option(name: str) -> _Check:
    """The check of one fit option (:func:`facers.fit.options.json_value`)."""
    from .fit.options import json_value

    def check(value: Any) -> Any:
        try:
            json_value(name, value)
        except InputError as exc:
            reason = str(exc).removeprefix(f"{name}: ")
            raise _Bad(reason) from None
        return value  # the JSON value, as given: the manifest compares jobs by their fields

    return check


def _fit_schema() -> dict[str, tuple[_Check, Any]]:
    """A fit job's fields: the photos, keypoints and output, and every option ``facers fit``
    takes, generated from :class:`facers.FitOptions`."""
    from .fit.options import json_defaults

    fields: dict[str, tuple[_Check, Any]] = {
        "front": (_string, _REQUIRED),
        "left": (_string, _REQUIRED),
        "right": (_string, _REQUIRED),
        "keypoints": (_keypoints, None),
    }
    for name, default in json_defaults().items():
        fields[name] = (_fit_option(name), default)
    fields["output"] = (_path(".face"), "{id}.face")
    return fields


def schema_lines() -> list[str]:
    """The jobs' fields as text (``facers batch --help``): kind, field, type and default."""
    from .fit.options import describe

    lines = [
        "  fit     front*, left*, right* (photo paths), keypoints (path or object, null),",
        '          output ("<id>.face"; the overlays, <stem>.report.json and <stem>.texture.png',
        "          beside it, as facers fit writes), and the options of facers fit:",
    ]
    lines += [f"            {name} ({kind})" for name, kind, _ in describe()]
    lines += [
        '  morph   a*, b* (.face paths), frames (60), view ("front"), size (512), preset (null),',
        '          intensity (1), fps (30), output ("<id>.mp4"; .mp4, .avi or a folder for PNG',
        "          frames)",
        "  render  face* (.face path), preset (null), intensity (1), jaw (degrees, null),",
        '          view ("front"), size (512), output ("<id>.png"; .png or .jpg)',
        '  every   kind*, id ("<kind>-<line>"; letters, digits, . _ -)',
    ]
    return lines


def _schema() -> dict[str, dict[str, tuple[_Check, Any]]]:
    from .expressions import PRESETS
    from .render import MAX_SIDE, VIEWS

    size = _integer(16, MAX_SIDE)
    face = _path(".face")
    return {
        "fit": _fit_schema(),
        "morph": {
            "a": (face, _REQUIRED),
            "b": (face, _REQUIRED),
            "frames": (_integer(2), 60),
            "view": (_choice(VIEWS), "front"),
            "size": (size, 512),
            "preset": (_nullable(_choice(PRESETS)), None),
            "intensity": (_number, 1.0),
            "fps": (_positive, 30.0),
            "output": (_morph_output, "{id}.mp4"),
        },
        "render": {
            "face": (face, _REQUIRED),
            "preset": (_nullable(_choice(PRESETS)), None),
            "intensity": (_number, 1.0),
            "jaw": (_nullable(_number), None),
            "view": (_choice(VIEWS), "front"),
            "size": (size, 512),
            "output": (_path(".png", ".jpg", ".jpeg"), "{id}.png"),
        },
    }


#: The job kinds and, per kind, the fields that are input files.
_INPUTS: dict[str, tuple[str, ...]] = {
    "fit": ("front", "left", "right", "keypoints"),
    "morph": ("a", "b"),
    "render": ("face",),
}
#: The input fields that may name another job's output.
_FACE_INPUTS = frozenset({"a", "b", "face"})
#: The job kinds a jobs file may use.
KINDS: tuple[str, ...] = tuple(_INPUTS)


@dataclass(frozen=True)
class Job:
    """One valid line of a jobs file.

    Attributes
    ----------
    id, kind : str
        The job's id (given or ``<kind>-<line>``) and kind (:data:`KINDS`).
    line : int
        Its line in the jobs file.
    fields : dict
        Every field of the kind (defaults filled in), as given: paths unresolved.
    inputs : dict of str -> Path
        The input files by field: absolute, or relative to the output folder when the field
        names another job's output (see ``depends``).
    output : Path
        The main output, relative to the output folder (:func:`job_outputs` lists them all).
    depends : dict of str -> str
        Input field -> the id of the job whose output it is.
    """

    id: str
    kind: str
    line: int
    fields: dict[str, Any]
    inputs: dict[str, Path]
    output: Path
    depends: dict[str, str] = field(default_factory=dict)


def job_outputs(job: Job) -> list[Path]:
    """Every file ``job`` writes, relative to the output folder (a fit writes five)."""
    if job.kind == "fit":
        from .fit.files import fit_outputs

        return list(fit_outputs(job.output, texture=bool(job.fields["texture"])).values())
    return [job.output]


def _inside(path: str) -> Path:
    p = Path(os.path.normpath(path))
    if p.is_absolute() or p.parts[:1] == ("..",) or str(p) == ".":
        raise _Bad(f"expected a path inside the output folder, got {path!r}")
    return p


def _parse_line(
    path: Path, lineno: int, text: str, schema: Mapping[str, Mapping[str, tuple[_Check, Any]]]
) -> tuple[str, str, dict[str, Any]]:
    try:
        obj = json.loads(text)
    except json.JSONDecodeError as exc:
        reason = f"not valid JSON ({exc.msg} at column {exc.colno})"
        raise JobLineError(path, lineno, reason) from None
    if not isinstance(obj, dict):
        raise JobLineError(path, lineno, f"expected a JSON object, got {_type_name(obj)}")
    kind = obj.get("kind")
    if not isinstance(kind, str) or kind not in schema:
        got = "no 'kind'" if "kind" not in obj else f"unknown kind {kind!r}"
        raise JobLineError(path, lineno, f"{got}; expected one of {', '.join(schema)}")
    job_id = obj.get("id", f"{kind}-{lineno}")
    if not isinstance(job_id, str) or not _ID.match(job_id):
        raise JobLineError(
            path, lineno, f"field 'id': expected letters, digits, '.', '_' or '-' (not "
            f"starting with '.'), got {job_id!r}",
        )  # fmt: skip
    spec = schema[kind]
    unknown = sorted(set(obj) - set(spec) - {"kind", "id"})
    if unknown:
        raise JobLineError(
            path, lineno, f"{kind} job {job_id!r}: unknown field {unknown[0]!r}; "
            f"{kind} jobs take {', '.join(spec)}",
        )  # fmt: skip
    fields: dict[str, Any] = {}
    for name, (check, default) in spec.items():
        if name not in obj:
            if default is _REQUIRED:
                raise JobLineError(path, lineno, f"{kind} job {job_id!r}: missing field {name!r}")
            fields[name] = default.format(id=job_id) if isinstance(default, str) else default
            continue
        try:
            fields[name] = check(obj[name])
        except _Bad as exc:
            reason = f"{kind} job {job_id!r}: field {name!r}: {exc}"
            raise JobLineError(path, lineno, reason) from None
    try:
        _inside(fields["output"])
    except _Bad as exc:
        reason = f"{kind} job {job_id!r}: field 'output': {exc}"
        raise JobLineError(path, lineno, reason) from None
    return job_id, kind, fields


def parse_jobs(path: str | os.PathLike[str]) -> tuple[list[Job], list[JobLineError]]:
    """Read and check a jobs file (module docstring); never raises for a bad line.

    Returns
    -------
    jobs : list of Job
        The valid lines, in file order, with their dependencies resolved.
    errors : list of JobLineError
        One per bad line, in file order.

    Raises
    ------
    FacersIOError
        The jobs file cannot be read (missing, a folder, not UTF-8).
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FacersIOError(f"jobs: {p}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise FacersIOError(f"jobs: cannot read {p} ({exc})") from None
    schema = _schema()
    base = p.resolve().parent
    parsed: list[tuple[int, str, str, dict[str, Any]]] = []
    errors: list[JobLineError] = []
    ids: dict[str, int] = {}
    written: dict[Path, tuple[int, str]] = {}
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        try:
            job_id, kind, fields = _parse_line(p, lineno, line, schema)
            if job_id in ids:
                reason = f"id {job_id!r} is already used on line {ids[job_id]}"
                raise JobLineError(p, lineno, reason)
            probe = Job(job_id, kind, lineno, fields, {}, _inside(fields["output"]))
            outs = job_outputs(probe)
            for out in outs:
                if out in written:
                    other_line, other_id = written[out]
                    raise JobLineError(
                        p, lineno, f"{kind} job {job_id!r}: writes {out}, as job {other_id!r} "
                        f"on line {other_line} does",
                    )  # fmt: skip
        except JobLineError as exc:
            errors.append(exc)
            continue
        ids[job_id] = lineno
        for out in outs:
            written[out] = (lineno, job_id)
        parsed.append((lineno, job_id, kind, fields))
    producers = {out: job_id for out, (_, job_id) in written.items()}
    jobs: list[Job] = []
    for lineno, job_id, kind, fields in parsed:
        inputs: dict[str, Path] = {}
        depends: dict[str, str] = {}
        for name in _INPUTS[kind]:
            value = fields[name]
            if not isinstance(value, str):
                continue  # an inline keypoints object, or no keypoints
            given = Path(value)
            if name in _FACE_INPUTS and not given.is_absolute():
                rel = Path(os.path.normpath(value))
                if rel in producers:
                    inputs[name], depends[name] = rel, producers[rel]
                    continue
            inputs[name] = given if given.is_absolute() else base / given
        jobs.append(Job(job_id, kind, lineno, fields, inputs, _inside(fields["output"]), depends))
    return jobs, errors
