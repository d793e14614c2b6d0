"""Many fit, morph and render jobs at once, in parallel on this machine (``facers batch``).

:func:`run_batch` reads a jobs file, checks every line, runs the valid jobs in worker processes
(dependencies first), skips jobs finished by an earlier run, and writes a report.

Jobs file
---------
`JSON Lines <https://jsonlines.org>`_, one job per line: :mod:`facers.jobs` has the format,
the checks and the fields of each kind (``facers batch --help`` lists them).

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
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

from ._io import write_json
from .errors import FacersError, FacersIOError, InputError
from .jobs import _FACE_INPUTS, KINDS, Job, JobLineError, job_outputs, parse_jobs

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
    manifest = {} if force else _read_manifest(out / MANIFEST_NAME)
    cores = _cores()
    n_workers = max(1, min(workers or cores, len(jobs)))
    run = _Scheduler(jobs, out, manifest, n_workers, max(1, cores // n_workers), progress)
    try:
        run.loop()
    except KeyboardInterrupt:
        run.interrupted()
        raise
    finally:
        run.close()
    report = BatchReport(
        jobs_file=jobs_file.resolve(),
        outdir=out,
        workers=run.started,
        threads_per_worker=run.threads,
        wall_seconds=time.perf_counter() - t0,
        results=[run.results[job.id] for job in jobs],
        bad_lines=bad_lines,
    )
    write_json(out / REPORT_NAME, report.to_json())
    return report


class _Scheduler:
    """The state of one :func:`run_batch`: the jobs by id, what each waits for, the results,
    the manifest and the worker pool (started when a job first needs running)."""

    def __init__(
        self, jobs: list[Job], out: Path, manifest: dict[str, Any], workers: int, threads: int,
        progress: Callable[[int, int | None], None] | None,
    ) -> None:  # fmt: skip
        self.jobs, self.out, self.manifest = jobs, out, manifest
        self.workers, self.threads, self.progress = workers, threads, progress
        self.by_id = {job.id: job for job in jobs}
        self.results: dict[str, JobResult] = {}
        self.dependents: dict[str, list[str]] = {job.id: [] for job in jobs}
        self.waiting: dict[str, set[str]] = {}
        for job in jobs:
            self.waiting[job.id] = set(job.depends.values())
            for dep in self.waiting[job.id]:
                self.dependents[dep].append(job.id)
        self.ready = deque(job.id for job in jobs if not self.waiting[job.id])
        # The input files that are not job outputs (photos, keypoints, given faces): no job
        # may write over one (with the output folder the jobs file's folder, a fit's overlays
        # could).
        self.sources = {
            p.resolve(): job.id
            for job in jobs
            for k, p in job.inputs.items()
            if k not in job.depends
        }
        self.signatures: dict[str, dict[str, Any]] = {}
        self.running: dict[Future[_Outcome], str] = {}
        self.pool: ProcessPoolExecutor | None = None
        self.started = 0

    def _write_manifest(self) -> None:
        write_json(self.out / MANIFEST_NAME, {"format": _MANIFEST_FORMAT, "jobs": self.manifest})

    def _result(self, job: Job, status: Status, **kw: Any) -> JobResult:
        outputs = [str(p) for p in job_outputs(job)]
        return JobResult(job.id, job.kind, job.line, status, outputs, **kw)

    def resolve(self, job_id: str, result: JobResult) -> None:
        """Record a result; release (or fail) the jobs waiting on it."""
        self.results[job_id] = result
        if self.progress is not None:
            self.progress(len(self.results), len(self.jobs))
        if result.status != "skipped":
            if result.status == "done":
                self.manifest[job_id] = self.signatures[job_id]
            else:
                self.manifest.pop(job_id, None)
            self._write_manifest()
        for child_id in self.dependents[job_id]:
            if result.status == "failed":
                if child_id not in self.results:
                    error = (
                        f"not run: job {job_id!r} (line {result.line}), whose output it "
                        "reads, failed"
                    )
                    self.resolve(child_id, self._result(self.by_id[child_id], "failed",
                                                        error=error))  # fmt: skip
                continue
            self.waiting[child_id].discard(job_id)
            if not self.waiting[child_id]:
                self.ready.append(child_id)

    def _task(self, job: Job) -> _Task | None:
        """The task to run for ``job``, or None when it failed its checks or is skipped (then
        resolved here)."""
        out = self.out
        task = _Task(
            job.kind, job.fields,
            {k: str(out / p if k in job.depends else p) for k, p in job.inputs.items()},
            str(out / job.output),
        )  # fmt: skip
        try:
            for rel in job_outputs(job):
                if (out / rel).resolve() in self.sources:
                    raise InputError(
                        f"output: {out / rel} is an input of job "
                        f"{self.sources[(out / rel).resolve()]!r}; it would be overwritten"
                    )
            self.signatures[job.id] = _signature(job, task)
            (out / job.output).parent.mkdir(parents=True, exist_ok=True)
        except (FacersError, OSError) as exc:
            self.resolve(job.id, self._result(job, "failed", error=str(exc)))
            return None
        if self.manifest.get(job.id) == self.signatures[job.id] and all(
            (out / p).exists() for p in job_outputs(job)
        ):
            self.resolve(job.id, self._result(job, "skipped"))
            return None
        return task

    def _submit(self, job: Job, task: _Task) -> None:
        if self.pool is None:
            # Started only when a job needs running: a rerun that skips all is instant.
            self.pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker, initargs=(self.threads,),
            )  # fmt: skip
            self.started = self.workers
        with _child_environment(self.threads):
            self.running[self.pool.submit(_run_task, task)] = job.id

    def loop(self) -> None:
        """Run every job: submit the ready ones, collect the finished ones, until none is
        left."""
        while self.ready or self.running:
            while self.ready:
                job = self.by_id[self.ready.popleft()]
                if job.id in self.results:
                    continue
                task = self._task(job)
                if task is not None:
                    self._submit(job, task)
            if not self.running:
                break
            finished, _ = wait(self.running, return_when=FIRST_COMPLETED)
            self._collect(finished)

    def _collect(self, finished: set[Future[_Outcome]]) -> None:
        broken = False
        for fut in finished:
            job = self.by_id[self.running.pop(fut)]
            try:
                outcome = fut.result()
            except BrokenProcessPool as exc:
                broken = True
                outcome = _Outcome(f"a worker process died while this job ran ({exc})", 0.0, None)
            status: Status = "failed" if outcome.error else "done"
            self.resolve(job.id, self._result(
                job, status, seconds=outcome.seconds, error=outcome.error,
                worker_threads=outcome.threads,
            ))  # fmt: skip
        if broken and self.pool is not None:
            # Every job in flight fails with the pool; the rest go to a fresh one.
            for fut in list(self.running):
                job = self.by_id[self.running.pop(fut)]
                self.resolve(job.id, self._result(
                    job, "failed", error="a worker process died while this job ran"
                ))  # fmt: skip
            self.pool.shutdown(wait=False, cancel_futures=True)
            self.pool = None

    def interrupted(self) -> None:
        """Ctrl-C: the workers ignore SIGINT, so the jobs not started are dropped and those
        running finish and are recorded, so that a rerun resumes after them. (A second Ctrl-C
        stops the waiting here; the running jobs still finish, unrecorded.)"""
        for fut in self.running:
            fut.cancel()
        for fut, job_id in self.running.items():
            try:
                if fut.result().error is None:
                    self.manifest[job_id] = self.signatures[job_id]
            except Exception:  # cancelled, or its worker died: not finished
                continue
        self._write_manifest()

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)
