"""What a Dask worker runs for ``facers batch``: one job (:func:`run_job`), the worker's set-up
(:class:`WorkerSetup`: thread counts, Ctrl-C) and the start-up check of the output folder
(:func:`probe`). :mod:`facers.batch` submits them; this module is imported in the workers.

Nothing here reads from or writes to the client's process: a job gets its fields and absolute
paths, reads its inputs and writes its outputs on the shared filesystem (atomically,
:mod:`facers._io`), and returns a small :class:`Outcome`.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import threading
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from distributed import get_worker
from distributed.diagnostics.plugin import WorkerPlugin

from .errors import FacersError, InputError

__all__ = ["Outcome", "Task", "WorkerSetup", "probe", "run_job", "signature"]

#: Thread-count variables set in a worker: rayon's (read when its global pool is built, at the
#: first kernel call) and OpenMP's, OpenBLAS's and MKL's (read when numpy loads).
THREAD_VARS = ("RAYON_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")

#: The thread count this worker process was set to by :class:`WorkerSetup` (None before).
_threads: int | None = None


@dataclass(frozen=True)
class Task:
    """One job as a worker runs it: its fields and absolute paths.

    Attributes
    ----------
    kind : str
        ``"fit"``, ``"morph"`` or ``"render"``.
    fields : dict
        The job's fields as checked by :func:`facers.jobs.parse_jobs` (JSON values).
    inputs : dict of str -> str
        Input field -> absolute path.
    output : str
        The main output's absolute path.
    hints : dict of str -> str
        Input field -> what to add to a "no such file" message.
    """

    kind: str
    fields: dict[str, Any]
    inputs: dict[str, str]
    output: str
    hints: dict[str, str] = field(default_factory=dict)


@dataclass(frozen=True)
class Outcome:
    """What a worker reports for one job.

    Attributes
    ----------
    error : str or None
        Why the job failed (None: it succeeded, or it was not run, see ``blocked_by``).
    seconds : float
        Its run time in the worker.
    cpu_seconds : float
        The worker process's CPU time during the job (all its threads): about the job's run
        time on as many idle cores as the worker has threads, whatever the machine's load.
    signature : dict or None
        The job's signature (:func:`signature`) taken just before it ran; the manifest's entry.
    blocked_by : str or None
        The id of a job it depends on that failed: then it was not run.
    worker : str or None
        The worker's address.
    threads : int or None
        The worker's thread setting (rayon, OpenCV, BLAS).
    rss_mb : float or None
        The worker process's peak resident memory while it ran the job, in MiB (Linux): the
        memory a worker needs for this job, its imports and loaded generic head included.
    """

    error: str | None
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    signature: dict[str, Any] | None = None
    blocked_by: str | None = None
    worker: str | None = None
    threads: int | None = None
    rss_mb: float | None = None


def signature(task: Task) -> dict[str, Any]:
    """What a finished job is recorded with: the facers version, its kind and fields, and the
    path, size and modification time of each input. Raises InputError naming a missing input."""
    from . import __version__

    inputs: dict[str, list[Any]] = {}
    for name, path in task.inputs.items():
        try:
            st = os.stat(path)
        except FileNotFoundError:
            raise InputError(f"{name}: {path}: no such file{task.hints.get(name, '')}") from None
        except OSError as exc:
            raise InputError(f"{name}: cannot read {path} ({exc})") from None
        inputs[name] = [path, st.st_size, st.st_mtime_ns]
    sig = {"facers": __version__, "kind": task.kind, "fields": task.fields, "inputs": inputs}
    # Compare as stored: through JSON (tuples become lists, and so on).
    return json.loads(json.dumps(sig))  # type: ignore[no-any-return]


def _execute(task: Task) -> None:
    f, inputs = task.fields, task.inputs
    if task.kind == "fit":
        from .fit.files import run_fit
        from .fit.options import json_defaults, json_value

        keypoints = inputs.get("keypoints", f["keypoints"])
        options = {name: json_value(name, f[name]) for name in json_defaults()}
        run_fit(
            inputs["front"], inputs["left"], inputs["right"], task.output, keypoints=keypoints,
            **options,
        )  # fmt: skip
    elif task.kind == "render":
        from ._io import write_image
        from .facefile import load
        from .render import render, render_arguments

        face = load(inputs["face"])
        posed = face.pose(f["preset"], intensity=f["intensity"], jaw_deg=f["jaw"])
        image = render(
            posed, face.triangles, view=f["view"], size=f["size"], **render_arguments(face)
        )
        write_image(task.output, image, "output")
    elif task.kind == "morph":
        from .facefile import load
        from .morph import write_morph

        write_morph(
            load(inputs["a"]), load(inputs["b"]), task.output, frames=f["frames"],
            view=f["view"], size=f["size"], preset=f["preset"], intensity=f["intensity"],
            fps=f["fps"],
        )  # fmt: skip
    else:  # parse_jobs only lets facers.jobs.KINDS through
        raise InputError(f"kind: unknown job kind {task.kind!r}")


def _status_kib(field: str) -> float | None:
    """A ``VmRSS``/``VmHWM`` line of ``/proc/self/status`` in KiB (None off Linux)."""
    try:
        with open("/proc/self/status", encoding="ascii") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return float(line.split()[1])
    except (OSError, ValueError, IndexError):
        pass
    return None


def _reset_peak_rss() -> None:
    """Reset this process's peak resident memory (``VmHWM``) to its current one, so that the
    peak read after a job is that job's (Linux >= 4.0; elsewhere the peak since start)."""
    with contextlib.suppress(OSError):
        with open("/proc/self/clear_refs", "w", encoding="ascii") as fh:
            fh.write("5")


def _peak_rss_mb() -> float | None:
    # Not getrusage's ru_maxrss: a spawned worker inherits its parent's peak through fork,
    # exec keeps it, so a worker started by a big process would report that process's size.
    kib = _status_kib("VmHWM")
    return None if kib is None else kib / 1024.0


def _address() -> str | None:
    try:
        return str(get_worker().address)
    except ValueError:  # not in a worker (called directly)
        return None


def run_job(task: Task, after: Mapping[str, Outcome]) -> Outcome:
    """The Dask task of one job: run it unless a job it depends on failed (``after``: the
    outcomes of the jobs whose outputs it reads, by id), catching its error (the batch goes
    on). Never raises for the job's own failure: an exception here means the worker broke."""
    t0, c0 = time.perf_counter(), time.process_time()
    blocked = next((job_id for job_id, o in after.items() if o.error or o.blocked_by), None)
    sig: dict[str, Any] | None = None
    error: str | None = None
    if blocked is None:
        _reset_peak_rss()
        try:
            sig = signature(task)
            _execute(task)
        except FacersError as exc:
            error = str(exc)
        except Exception as exc:  # a bug, but one job's bug must not stop the others
            error = f"internal error: {type(exc).__name__}: {exc}"
    return Outcome(
        error=error, seconds=time.perf_counter() - t0, cpu_seconds=time.process_time() - c0,
        signature=sig, blocked_by=blocked,
        worker=_address(), threads=_threads, rss_mb=_peak_rss_mb(),
    )  # fmt: skip


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


class WorkerSetup(WorkerPlugin):
    """Set a worker's thread counts before its first job, and (local cluster) leave Ctrl-C
    to the batch's process.

    Parameters
    ----------
    threads : int or None
        Rayon, OpenCV and BLAS threads. None (a cluster's own workers): the worker's
        ``RAYON_NUM_THREADS`` if it was started with one, else its machine's cores divided
        by the number of workers on that machine (``per_host``, counted when the batch
        started; 1 for a machine that joined later).
    per_host : dict of str -> int
        Workers per host name or address.
    ignore_sigint : bool
        Ignore SIGINT in the worker (the local cluster's workers share the terminal with the
        batch, which handles Ctrl-C by letting the running jobs finish).
    """

    name = "facers-batch"

    def __init__(
        self, threads: int | None, per_host: Mapping[str, int], ignore_sigint: bool
    ) -> None:
        self.threads = threads
        self.per_host = dict(per_host)
        self.ignore_sigint = ignore_sigint

    def setup(self, worker: Any) -> None:
        global _threads
        if self.ignore_sigint and threading.current_thread() is threading.main_thread():
            signal.signal(signal.SIGINT, signal.SIG_IGN)
        threads = self.threads
        if threads is None:
            given = os.environ.get("RAYON_NUM_THREADS", "")
            if given.isdigit() and int(given) > 0:
                threads = int(given)
            else:
                host = str(worker.address).rpartition("://")[2].rpartition(":")[0]
                threads = max(1, _cores() // max(1, self.per_host.get(host, 1)))
        # Rayon builds its pool at the first kernel call, from the environment; a worker that
        # already ran facers kernels keeps the pool it has.
        os.environ["RAYON_NUM_THREADS"] = str(threads)
        import cv2
        from threadpoolctl import threadpool_limits

        cv2.setNumThreads(threads)
        threadpool_limits(threads)  # BLAS and OpenMP pools already loaded (numpy's OpenBLAS)
        _threads = threads


#: The start-up check's file in the output folder: ``.facers-batch-probe.<host>.<pid>.tmp``.
PROBE_PREFIX = ".facers-batch-probe."


def probe(outdir: str) -> dict[str, Any]:
    """Run in each worker at start: create, write and remove a file in ``outdir`` (and remove
    those that workers of this host killed mid-check left), and say which facers this worker
    runs. Returns ``{"error": str or None, "version", "host", "threads"}``."""
    from . import __version__
    from ._io import _alive

    host = socket.gethostname()
    error = None
    try:
        mine = f"{PROBE_PREFIX}{host}."
        for name in os.listdir(outdir):
            pid = name[len(mine) :].removesuffix(".tmp")
            if name.startswith(mine) and pid.isdigit() and not _alive(int(pid)):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(os.path.join(outdir, name))
        path = os.path.join(outdir, f"{mine}{os.getpid()}.tmp")
        fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        try:
            os.write(fd, b"facers batch: can this worker write here?\n")
        finally:
            os.close(fd)
            with contextlib.suppress(FileNotFoundError):
                os.unlink(path)
    except OSError as exc:
        error = str(exc)
    return {"error": error, "version": __version__, "host": host, "threads": _threads}
