"""Many fit, morph and render jobs at once, in parallel on this machine (``facers batch``).

:func:`run_batch` reads a jobs file, checks every line, runs the valid jobs in worker processes
(dependencies first), skips jobs finished by an earlier run, and writes a report.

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

Processes and threads
---------------------
The jobs run in ``workers`` processes (default: one per core) started with the ``spawn`` method:
forking a process whose Rust (rayon) thread pool is running can deadlock (STYLE.md, habit 10),
and the caller's pool may well be running. Each worker gets ``cores // workers`` threads (at
least 1) so that the workers do not oversubscribe the cores: it is started with
``RAYON_NUM_THREADS``, ``OMP_NUM_THREADS`` and ``OPENBLAS_NUM_THREADS`` set to that number
(OpenBLAS reads its variable when numpy loads, before any facers code runs in the worker), and
its initializer sets ``RAYON_NUM_THREADS`` again (rayon reads it when it builds its global pool,
at the worker's first kernel call; importing facers does not build it) and OpenCV's thread
count. The report records each worker's thread count: with 2 workers on 2 cores a worker has 2
threads, its main thread and one rayon thread (tests/test_batch.py checks it).

Resuming
--------
All outputs are written atomically (temporary file, then rename), so a job that failed or was
interrupted leaves nothing half-written. When a job succeeds, ``<outdir>/batch-manifest.json``
records its signature: the facers version, its kind and fields, and the size and modification
time of each input file. On a later run a job is skipped when its signature is unchanged and
its outputs exist; changing a field or an input (including re-fitting a face that a render
reads) runs it again. ``force=True`` (``--force``) runs everything. One batch at a time per
output folder.

Report
------
``<outdir>/batch-report.json`` (written atomically at the end, also returned as
:class:`BatchReport`): ``"format": "facers-batch-report"``, ``"version": 1``, the jobs file,
output folder, workers, threads per worker, wall time, the counts (done, skipped, failed, bad
lines), per job its id, line, kind, status (``"done"``, ``"skipped"`` or ``"failed"``), outputs
(relative to the output folder), seconds, error and its worker's thread count after it
(``worker_threads``, Linux), and the bad lines with their messages.

Ctrl-C stops the batch: no further job starts, the running ones finish and are recorded (the
workers ignore SIGINT; the parent waits for them), and a rerun resumes.
"""

from __future__ import annotations

import contextlib
import json
import math
import multiprocessing
import os
import re
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

from ._io import write_json
from .errors import FacersError, FacersIOError, InputError

__all__ = [
    "KINDS",
    "BatchReport",
    "Job",
    "JobLineError",
    "JobResult",
    "job_outputs",
    "parse_jobs",
    "run_batch",
]

REPORT_NAME = "batch-report.json"
MANIFEST_NAME = "batch-manifest.json"
REPORT_FORMAT = "facers-batch-report"
_MANIFEST_FORMAT = "facers-batch-manifest"

Status = Literal["done", "skipped", "failed"]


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


# --------------------------------------------------------------------------------------------
# Running one job (in a worker process)


@dataclass(frozen=True)
class _Task:
    kind: str
    fields: dict[str, Any]
    inputs: dict[str, str]
    output: str


@dataclass(frozen=True)
class _Outcome:
    error: str | None
    seconds: float
    threads: int | None


#: Thread-count variables a worker inherits: rayon's, and OpenMP's and OpenBLAS's (read when numpy
#: loads, before the worker's initializer runs, so only the environment can set them).
_THREAD_VARS = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS")


@contextlib.contextmanager
def _child_environment(threads: int) -> Iterator[None]:
    """Set the thread-count variables (and ignore SIGINT) while worker processes are started,
    then restore them.

    ``ProcessPoolExecutor.submit`` starts spawn workers synchronously, so wrapping each submit
    gives every worker these variables from its first line of Python on. Other threads of the
    caller reading the environment meanwhile would see them too, and a Ctrl-C meanwhile is
    lost (a window of one fork and exec).
    """
    saved = {k: os.environ.get(k) for k in _THREAD_VARS}
    os.environ.update({k: str(threads) for k in _THREAD_VARS})
    # An ignored SIGINT survives exec and Python keeps it ignored, so a worker ignores Ctrl-C
    # from its first instruction, imports included (the parent handles it, see run_batch).
    # Only the main thread may change a handler; elsewhere the initializer does it, later.
    main = threading.current_thread() is threading.main_thread()
    handler = signal.signal(signal.SIGINT, signal.SIG_IGN) if main else None
    try:
        yield
    finally:
        if handler is not None:
            signal.signal(signal.SIGINT, handler)
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


def _init_worker(threads: int) -> None:
    """Set the worker's thread counts before any kernel runs (module docstring), and leave
    Ctrl-C to the parent, which lets the running jobs finish (see :func:`run_batch`)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    os.environ["RAYON_NUM_THREADS"] = str(threads)
    import cv2

    cv2.setNumThreads(threads)


def _thread_count() -> int | None:
    """Threads of this process: the fewest of a few samples 5 ms apart, because a thread pool
    joined just before (the PNG writers of ``Face.save``, a morph's prefetch) may still be
    leaving the process when its ``join`` returns."""
    counts: list[int] = []
    for i in range(5):
        if i:
            time.sleep(0.005)
        try:
            counts.append(len(os.listdir("/proc/self/task")))
        except OSError:  # not Linux
            return None
    return min(counts)


def _execute(task: _Task) -> None:
    f, inputs = task.fields, task.inputs
    if task.kind == "fit":
        from .fit.files import run_fit
        from .fit.options import json_defaults, json_value

        keypoints = inputs.get("keypoints", f["keypoints"])
        options = {name: json_value(name, f[name]) for name in json_defaults()}
        run_fit(
            inputs["front"],
            inputs["left"],
            inputs["right"],
            task.output,
            keypoints=keypoints,
            **options,
        )
    elif task.kind == "render":
        from ._io import write_image
        from .facefile import load
        from .render import render

        face = load(inputs["face"])
        posed = face.pose(f["preset"], intensity=f["intensity"], jaw_deg=f["jaw"])
        image = render(
            posed, face.triangles, view=f["view"], size=f["size"], texture=face.texture,
            uv=face.uv, uv_triangles=face.uv_triangles,
        )  # fmt: skip
        write_image(task.output, image, "output")
    elif task.kind == "morph":
        from .facefile import load
        from .morph import write_morph

        write_morph(
            load(inputs["a"]), load(inputs["b"]), task.output, frames=f["frames"],
            view=f["view"], size=f["size"], preset=f["preset"], intensity=f["intensity"],
            fps=f["fps"],
        )  # fmt: skip
    else:  # parse_jobs only lets KINDS through
        raise InputError(f"kind: unknown job kind {task.kind!r}")


def _run_task(task: _Task) -> _Outcome:
    """The worker's entry point: run one job, catching its error (the batch goes on)."""
    t0 = time.perf_counter()
    try:
        _execute(task)
        error = None
    except FacersError as exc:
        error = str(exc)
    except Exception as exc:  # a bug, but one job's bug must not stop the others
        error = f"internal error: {type(exc).__name__}: {exc}"
    return _Outcome(error, time.perf_counter() - t0, _thread_count())


# --------------------------------------------------------------------------------------------
# The batch


@dataclass(frozen=True)
class JobResult:
    """What became of one job.

    Attributes
    ----------
    id, kind : str
    line : int
        Its line in the jobs file.
    status : {"done", "skipped", "failed"}
        ``"skipped"``: finished by an earlier run, unchanged since.
    outputs : list of str
        The files it writes, relative to the output folder.
    seconds : float
        Run time in its worker (0 when skipped or not run).
    error : str or None
        Why it failed.
    worker_threads : int or None
        Threads of its worker process after the job (Linux; None elsewhere or not run), the
        fewest of a few samples 5 ms apart.
    """

    id: str
    kind: str
    line: int
    status: Status
    outputs: list[str]
    seconds: float = 0.0
    error: str | None = None
    worker_threads: int | None = None


@dataclass(frozen=True)
class BatchReport:
    """The outcome of :func:`run_batch` (also written as ``batch-report.json``).

    Attributes
    ----------
    jobs_file, outdir : Path
    workers : int
        The worker pool's size: ``workers`` (default one per core), at most the number of
        jobs; 0 when no job needed running (then no process was started). The pool starts
        its processes as jobs are submitted, up to this many.
    threads_per_worker : int
        Rust (rayon) and OpenCV threads per worker.
    wall_seconds : float
    results : list of JobResult
        One per valid job, in file order.
    bad_lines : list of JobLineError
    """

    jobs_file: Path
    outdir: Path
    workers: int
    threads_per_worker: int
    wall_seconds: float
    results: list[JobResult]
    bad_lines: list[JobLineError]

    def _with(self, status: Status) -> list[JobResult]:
        return [r for r in self.results if r.status == status]

    @property
    def done(self) -> list[JobResult]:
        """The jobs run successfully this time."""
        return self._with("done")

    @property
    def skipped(self) -> list[JobResult]:
        """The jobs finished by an earlier run."""
        return self._with("skipped")

    @property
    def failed(self) -> list[JobResult]:
        """The jobs that failed (or did not run because a job they depend on failed)."""
        return self._with("failed")

    @property
    def ok(self) -> bool:
        """No job failed and no line was bad."""
        return not self.failed and not self.bad_lines

    def to_json(self) -> dict[str, Any]:
        """The report as a JSON-serializable dict (module docstring)."""
        return {
            "format": REPORT_FORMAT,
            "version": 1,
            "jobs_file": str(self.jobs_file),
            "outdir": str(self.outdir),
            "workers": self.workers,
            "threads_per_worker": self.threads_per_worker,
            "wall_seconds": round(self.wall_seconds, 3),
            "counts": {
                "done": len(self.done),
                "skipped": len(self.skipped),
                "failed": len(self.failed),
                "bad_lines": len(self.bad_lines),
            },
            "jobs": [{**asdict(r), "seconds": round(r.seconds, 3)} for r in self.results],
            "bad_lines": [{"line": e.line, "message": e.reason} for e in self.bad_lines],
        }


def _read_manifest(path: Path) -> dict[str, Any]:
    # A missing or unreadable manifest only means nothing is known to be finished.
    try:
        obj = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        return {}
    if not isinstance(obj, dict) or obj.get("format") != _MANIFEST_FORMAT:
        return {}
    jobs = obj.get("jobs")
    return dict(jobs) if isinstance(jobs, dict) else {}


def _signature(job: Job, task: _Task) -> dict[str, Any]:
    """What a finished job is recorded with; raises InputError naming a missing input."""
    from . import __version__

    identity: dict[str, list[int]] = {}
    for name, path in task.inputs.items():
        try:
            st = os.stat(path)
        except FileNotFoundError:
            hint = ""
            if name in _FACE_INPUTS and not Path(str(job.fields[name])).is_absolute():
                hint = f" (and no job in the jobs file writes {job.fields[name]})"
            raise InputError(f"{name}: {path}: no such file{hint}") from None
        except OSError as exc:
            raise InputError(f"{name}: cannot read {path} ({exc})") from None
        identity[name] = [st.st_size, st.st_mtime_ns]
    sig = {
        "facers": __version__,
        "kind": job.kind,
        "fields": job.fields,
        "inputs": {k: [task.inputs[k], *v] for k, v in identity.items()},
    }
    # Compare as stored: through JSON (tuples become lists, and so on).
    return json.loads(json.dumps(sig))  # type: ignore[no-any-return]


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def run_batch(
    jobs_path: str | os.PathLike[str],
    outdir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    force: bool = False,
    progress: Callable[[int, int | None], None] | None = None,
) -> BatchReport:
    """Run the jobs of a jobs file in parallel; write their outputs and a report to ``outdir``.

    Parameters
    ----------
    jobs_path : path
        The jobs file (module docstring for its format).
    outdir : path
        The output folder; made if missing.
    workers : int, optional
        Worker processes; default one per core. Never more than there are jobs to run.
    force : bool
        Run every job, even those finished by an earlier run.
    progress : callable, optional
        ``progress(i, total)`` after each job is resolved (done, skipped or failed).

    Returns
    -------
    BatchReport
        Also written to ``outdir/batch-report.json``. Bad lines and failed jobs are in it;
        they are not raised.

    Raises
    ------
    FacersIOError
        The jobs file cannot be read, or the output folder cannot be made or written.
    InputError
        ``workers`` < 1.

    Notes
    -----
    The ``spawn`` workers import the caller's main module: in a script, call this under
    ``if __name__ == "__main__":`` (otherwise every job fails with "a worker process died").

    On Ctrl-C (``KeyboardInterrupt``, re-raised) no further job starts; the running ones
    finish and are recorded in the manifest, so a rerun resumes; no report is written.
    """
    t0 = time.perf_counter()
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InputError(f"workers (--jobs): expected an integer >= 1, got {workers!r}")
    jobs_file = Path(jobs_path)
    jobs, bad_lines = parse_jobs(jobs_file)
    out = Path(outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FacersIOError(f"outdir: cannot make {out} ({exc})") from None
    out = out.resolve()
    manifest_path = out / MANIFEST_NAME
    manifest = {} if force else _read_manifest(manifest_path)
    cores = _cores()
    n_workers = max(1, min(workers or cores, len(jobs)))
    threads = max(1, cores // n_workers)

    by_id = {job.id: job for job in jobs}
    results: dict[str, JobResult] = {}
    dependents: dict[str, list[str]] = {job.id: [] for job in jobs}
    waiting: dict[str, set[str]] = {}
    for job in jobs:
        waiting[job.id] = set(job.depends.values())
        for dep in waiting[job.id]:
            dependents[dep].append(job.id)
    ready = deque(job.id for job in jobs if not waiting[job.id])
    # The input files that are not job outputs (photos, keypoints, given faces): no job may
    # write over one (with the output folder the jobs file's folder, a fit's overlays could).
    sources = {
        p.resolve(): job.id for job in jobs for k, p in job.inputs.items() if k not in job.depends
    }
    signatures: dict[str, dict[str, Any]] = {}
    running: dict[Future[_Outcome], str] = {}
    pool: ProcessPoolExecutor | None = None
    started = 0

    def rel_outputs(job: Job) -> list[str]:
        return [str(p) for p in job_outputs(job)]

    def resolve(job_id: str, result: JobResult) -> None:
        # Record a result; release (or fail) the jobs waiting on it.
        results[job_id] = result
        if progress is not None:
            progress(len(results), len(jobs))
        if result.status != "skipped":
            if result.status == "done":
                manifest[job_id] = signatures[job_id]
            else:
                manifest.pop(job_id, None)
            write_json(manifest_path, {"format": _MANIFEST_FORMAT, "jobs": manifest})
        for child_id in dependents[job_id]:
            child = by_id[child_id]
            if result.status == "failed":
                if child_id not in results:
                    resolve(
                        child_id,
                        JobResult(
                            child_id, child.kind, child.line, "failed", rel_outputs(child),
                            error=f"not run: job {job_id!r} (line {result.line}), whose "
                            "output it reads, failed",
                        ),
                    )  # fmt: skip
                continue
            waiting[child_id].discard(job_id)
            if not waiting[child_id]:
                ready.append(child_id)

    try:
        while ready or running:
            while ready:
                job = by_id[ready.popleft()]
                if job.id in results:
                    continue
                task = _Task(
                    job.kind, job.fields,
                    {k: str(out / p if k in job.depends else p) for k, p in job.inputs.items()},
                    str(out / job.output),
                )  # fmt: skip
                try:
                    for rel in job_outputs(job):
                        if (out / rel).resolve() in sources:
                            raise InputError(
                                f"output: {out / rel} is an input of job "
                                f"{sources[(out / rel).resolve()]!r}; it would be overwritten"
                            )
                    signatures[job.id] = _signature(job, task)
                    (out / job.output).parent.mkdir(parents=True, exist_ok=True)
                except (FacersError, OSError) as exc:
                    resolve(
                        job.id,
                        JobResult(
                            job.id, job.kind, job.line, "failed", rel_outputs(job),
                            error=str(exc),
                        ),
                    )  # fmt: skip
                    continue
                if (
                    manifest.get(job.id) == signatures[job.id]
                    and all((out / p).exists() for p in job_outputs(job))
                ):  # fmt: skip
                    resolve(
                        job.id, JobResult(job.id, job.kind, job.line, "skipped", rel_outputs(job))
                    )
                    continue
                if pool is None:
                    # Started only when a job needs running: a rerun that skips all is instant.
                    pool = ProcessPoolExecutor(
                        max_workers=n_workers, mp_context=multiprocessing.get_context("spawn"),
                        initializer=_init_worker, initargs=(threads,),
                    )  # fmt: skip
                    started = n_workers
                with _child_environment(threads):
                    running[pool.submit(_run_task, task)] = job.id
            if not running:
                break
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            broken = False
            for fut in finished:
                job = by_id[running.pop(fut)]
                try:
                    outcome = fut.result()
                except BrokenProcessPool as exc:
                    broken = True
                    outcome = _Outcome(
                        f"a worker process died while this job ran ({exc})", 0.0, None
                    )
                status: Status = "failed" if outcome.error else "done"
                resolve(
                    job.id,
                    JobResult(
                        job.id, job.kind, job.line, status, rel_outputs(job), outcome.seconds,
                        outcome.error, outcome.threads,
                    ),
                )  # fmt: skip
            if broken and pool is not None:
                # Every job in flight fails with the pool; the rest go to a fresh one.
                for fut in list(running):
                    job = by_id[running.pop(fut)]
                    resolve(
                        job.id,
                        JobResult(
                            job.id, job.kind, job.line, "failed", rel_outputs(job),
                            error="a worker process died while this job ran",
                        ),
                    )  # fmt: skip
                pool.shutdown(wait=False, cancel_futures=True)
                pool = None
    except KeyboardInterrupt:
        # The workers ignore SIGINT: the jobs not started are dropped, those running finish
        # and are recorded, so that a rerun resumes after them. (A second Ctrl-C stops the
        # waiting here; the running jobs still finish, unrecorded.)
        for fut in running:
            fut.cancel()
        for fut, job_id in running.items():
            try:
                if fut.result().error is None:
                    manifest[job_id] = signatures[job_id]
            except Exception:  # cancelled, or its worker died: not finished
                continue
        write_json(manifest_path, {"format": _MANIFEST_FORMAT, "jobs": manifest})
        raise
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)

    report = BatchReport(
        jobs_file=jobs_file.resolve(),
        outdir=out,
        workers=started,
        threads_per_worker=threads,
        wall_seconds=time.perf_counter() - t0,
        results=[results[job.id] for job in jobs],
        bad_lines=bad_lines,
    )
    write_json(out / REPORT_NAME, report.to_json())
    return report
