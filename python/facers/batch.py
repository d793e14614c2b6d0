"""Many fit, morph and render jobs at once, as Dask tasks, on this machine or a cluster
(``facers batch``).

:func:`run_batch` reads a jobs file, checks every line, skips the jobs an earlier run finished,
runs the others as tasks of a Dask cluster (`dask.distributed
<https://distributed.dask.org>`_) — a morph or render that reads a fit's face is a task that
depends on the fit's — and writes a report. What runs in a worker is in
:mod:`facers.batch_worker`.

Jobs file
---------
`JSON Lines <https://jsonlines.org>`_, one job per line: :mod:`facers.jobs` has the format,
the checks and the fields of each kind (``facers batch --help`` lists them).

Where the jobs run
------------------
By default on a local cluster started for the batch and closed after it (Dask's
``LocalCluster``, its scheduler in this process, listening on 127.0.0.1): ``workers`` worker
processes (default one per core, at most one per job to run), each running one job at a time
(one Dask thread) with ``cores // workers`` Rust (rayon), OpenCV and BLAS threads (at least 1),
so that the workers together use the cores once. The workers are started by Dask's nanny with
the ``spawn`` method, set explicitly (forking a process whose rayon pool runs can deadlock,
STYLE.md habit 10), with ``RAYON_NUM_THREADS``, ``OMP_NUM_THREADS``, ``OPENBLAS_NUM_THREADS``
and ``MKL_NUM_THREADS`` in their environment from their first instruction (Dask's
``distributed.nanny.pre-spawn-environ``: OpenBLAS reads its variable when numpy loads); a
worker plugin (:class:`facers.batch_worker.WorkerSetup`) then sets OpenCV's count and the
loaded BLAS pools' (threadpoolctl) before the first job. Dask sets the spawn environment in
this process too; it is restored when the cluster closes.

With ``scheduler="tcp://HOST:8786"`` (``--scheduler``, or Dask's ``DASK_SCHEDULER_ADDRESS``)
the jobs run on an existing cluster's workers (``docs/scaling.md`` says how to start one); each
worker gets its ``RAYON_NUM_THREADS`` if it was started with one, else its machine's cores
divided by the workers on that machine.

Files: every path must name the same file here and on every worker (a shared filesystem,
mounted at the same path): the jobs read their inputs and write their outputs there, and only
a job's fields and a small outcome travel through Dask. Before any job runs, every worker
writes and removes a file in the output folder and reports its facers version: a worker that
cannot write there, or runs another facers, stops the batch with an error naming it.

Faults
------
A worker that dies while it runs a job (killed, or out of memory: the nanny restarts it) has
its job run again on a live worker; a job that was running on more than the scheduler's
``distributed.scheduler.allowed-failures`` workers that died (Dask's default 3; for the local
cluster set it with ``DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES``) is reported failed
("KilledWorker") and the others go on. Every output is written atomically (temporary file,
then rename, :mod:`facers._io`), so a job killed mid-write leaves no partial file; its
temporary files are removed by the next write of the same output (and, for jobs a rerun skips,
by the rerun).

If this process is killed (even SIGKILL), the local cluster's workers exit with it: Dask's
nanny gives each worker process a pipe from its parent and the worker exits when the pipe
closes; Python's resource tracker exits when no process is left holding it
(``tests/test_batch_kill.py`` measures it). A remote cluster's workers only lose their client:
the scheduler releases the batch's tasks (a job already running still finishes, unrecorded).

Resuming
--------
When a job succeeds, ``<outdir>/batch-manifest.json`` records its signature: the facers
version, its kind and fields, and the size and modification time of each input file, as the
worker saw them just before it ran. On a later run a job is skipped when its signature is
unchanged and its outputs exist; changing a field or an input (including re-fitting a face that
a render reads) runs it again. ``force=True`` (``--force``) runs everything. The jobs about
to run lose their records before any starts; the manifest is rewritten (atomically) at most
once a second while jobs finish, and at the end: a job finished but not yet recorded when the
batch is killed runs again next time, and the manifest never records a job whose outputs a
later run of it replaced. One batch at a time per output folder.

Report
------
``<outdir>/batch-report.json`` (written atomically at the end, also returned as
:class:`BatchReport`): ``"format": "facers-batch-report"``, ``"version": 1``, the jobs file,
output folder, scheduler (``"local"`` or its address), dashboard link (or null), workers,
threads per worker, wall time, the counts (done, skipped, failed, bad lines), per job its id,
line, kind, status (``"done"``, ``"skipped"`` or ``"failed"``), outputs (relative to the output
folder), seconds, CPU seconds, error, its worker's address, thread setting and peak memory
while it ran the job (``worker_rss_mb``, Linux), and the bad lines with their messages.

Ctrl-C stops the batch: no further job starts, the running ones finish and are recorded (the
local workers ignore SIGINT; this process waits for them), and a rerun resumes.
"""

from __future__ import annotations

import bisect
import contextlib
import json
import logging
import os
import time
import uuid
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from ._io import remove_stale_temps, write_json
from .errors import FacersError, FacersIOError, InputError
from .jobs import _FACE_INPUTS, KINDS, Job, JobLineError, job_outputs, parse_jobs

if TYPE_CHECKING:
    from distributed import Client, Future

    from .batch_worker import Outcome, Task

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
#: Seconds between two writes of the manifest while jobs finish.
MANIFEST_INTERVAL = 1.0
#: Seconds to wait for a scheduler given by address to answer, and for its first worker.
CONNECT_TIMEOUT = 10.0

Status = Literal["done", "skipped", "failed"]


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
    cpu_seconds : float
        Its worker process's CPU time during it (all the worker's threads): what it needs of
        an idle core (of ``worker_threads`` cores), whatever the machine's load.
    error : str or None
        Why it failed.
    worker_threads : int or None
        Rust (rayon), OpenCV and BLAS threads of the worker that ran it (None: not run).
    worker : str or None
        The address of the worker that ran it (the last one, if a worker died under it).
    worker_rss_mb : float or None
        That worker process's peak resident memory after the job, in MiB (Linux): the most
        the jobs it ran so far needed at once.
    """

    id: str
    kind: str
    line: int
    status: Status
    outputs: list[str]
    seconds: float = 0.0
    cpu_seconds: float = 0.0
    error: str | None = None
    worker_threads: int | None = None
    worker: str | None = None
    worker_rss_mb: float | None = None


@dataclass(frozen=True)
class BatchReport:
    """The outcome of :func:`run_batch` (also written as ``batch-report.json``).

    Attributes
    ----------
    jobs_file, outdir : Path
    workers : int
        The workers the jobs ran on: the local cluster's processes (``workers``, default one
        per core, at most the number of jobs to run), or the remote cluster's workers when the
        batch started; 0 when no job needed running (then no cluster was started or reached).
    threads_per_worker : int
        Rust (rayon), OpenCV and BLAS threads per worker (the fewest, on a remote cluster).
    wall_seconds : float
    results : list of JobResult
        One per valid job, in file order.
    bad_lines : list of JobLineError
    scheduler : str
        ``"local"`` or the remote scheduler's address.
    dashboard : str or None
        The Dask dashboard's address, when there was one (it needs ``bokeh``).
    """

    jobs_file: Path
    outdir: Path
    workers: int
    threads_per_worker: int
    wall_seconds: float
    results: list[JobResult]
    bad_lines: list[JobLineError]
    scheduler: str = "local"
    dashboard: str | None = None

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
            "scheduler": self.scheduler,
            "dashboard": self.dashboard,
            "workers": self.workers,
            "threads_per_worker": self.threads_per_worker,
            "wall_seconds": round(self.wall_seconds, 3),
            "counts": {
                "done": len(self.done),
                "skipped": len(self.skipped),
                "failed": len(self.failed),
                "bad_lines": len(self.bad_lines),
            },
            "jobs": [
                {
                    **asdict(r),
                    "seconds": round(r.seconds, 3),
                    "cpu_seconds": round(r.cpu_seconds, 3),
                }
                for r in self.results
            ],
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


def _cores() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def _remove_stale_temps(targets: list[Path]) -> None:
    """Remove the temporary files that killed writes of ``targets`` left (a rerun skips
    those jobs, so no write of theirs would): one listing per folder, and
    :func:`facers._io.remove_stale_temps` only for the targets with a hidden file beside them
    whose name starts as their temporary files' do (``.<name>.``)."""
    by_folder: dict[Path, list[Path]] = {}
    for target in targets:
        by_folder.setdefault(target.parent, []).append(target)
    for folder, group in by_folder.items():
        try:
            hidden = sorted(n for n in os.listdir(folder) if n.startswith("."))
        except OSError:
            continue
        for target in group:
            prefix = f".{target.name}."
            i = bisect.bisect_left(hidden, prefix)
            if i < len(hidden) and hidden[i].startswith(prefix):
                remove_stale_temps(target)


# --------------------------------------------------------------------------------------------
# The cluster


def _thread_environment(threads: int) -> dict[str, str]:
    from .batch_worker import THREAD_VARS

    return {k: str(threads) for k in THREAD_VARS}


@contextlib.contextmanager
def _restored_environment() -> Iterator[None]:
    """Put ``os.environ`` back as it was (Dask's nanny sets its spawn variables here)."""
    saved = dict(os.environ)
    try:
        yield
    finally:
        for k in set(os.environ) - set(saved):
            del os.environ[k]
        for k, v in saved.items():
            if os.environ.get(k) != v:
                os.environ[k] = v


@dataclass
class _Cluster:
    client: Client
    scheduler: str
    workers: int
    threads: int
    dashboard: str | None


def _dashboard(client: Client) -> str | None:
    """The dashboard's address, if the scheduler serves one. Dask's scheduler always serves
    HTTP (health, metrics), the dashboard's pages only where bokeh is installed (elsewhere a
    page that asks for it): ask it."""
    import urllib.error
    import urllib.request

    try:
        link = client.dashboard_link
    except Exception:  # no HTTP service at all: Dask's lookup fails in several ways
        return None
    if not link:
        return None
    try:
        with urllib.request.urlopen(str(link), timeout=2.0) as answer:
            page = answer.read(4096) if answer.status == 200 else b""
    except (OSError, urllib.error.URLError, ValueError):  # unreachable
        return None
    # Without bokeh the scheduler answers the dashboard's address with a page saying so.
    return str(link) if page and b"for the dashboard" not in page else None


@contextlib.contextmanager
def _local_cluster(workers: int, threads: int) -> Iterator[_Cluster]:
    import dask
    from distributed import Client, LocalCluster

    spawn_env = {
        **dask.config.get("distributed.nanny.pre-spawn-environ", {}),
        **_thread_environment(threads),
    }
    settings = {
        # Forking after rayon started can deadlock (STYLE.md habit 10): spawn, whatever the
        # user's Dask configuration says.
        "distributed.worker.multiprocessing-method": "spawn",
        "distributed.nanny.pre-spawn-environ": spawn_env,
        # One job per worker at a time, none queued on a worker: a worker that dies takes
        # (and counts a failure against) only the job it was running.
        "distributed.scheduler.worker-saturation": 1.0,
    }
    with _restored_environment(), dask.config.set(settings):
        cluster = LocalCluster(
            # The scheduler's HTTP server starts even without a dashboard; on a free port, so
            # that batches (and other Dask users) on one machine do not collide on 8787.
            n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
            dashboard_address="127.0.0.1:0",
            silence_logs=logging.ERROR, env=_thread_environment(threads),
        )  # fmt: skip
        try:
            client = Client(cluster, set_as_default=False)
            try:
                yield _Cluster(client, "local", workers, threads, _dashboard(client))
            finally:
                client.close()
        finally:
            cluster.close()


@contextlib.contextmanager
def _remote_cluster(address: str) -> Iterator[_Cluster]:
    from distributed import Client

    name = "scheduler (--scheduler)"
    try:
        client = Client(address, timeout=CONNECT_TIMEOUT, set_as_default=False)
    except (OSError, TimeoutError, ValueError, TypeError) as exc:
        raise InputError(f"{name}: cannot connect to {address!r} ({exc})") from None
    try:
        try:
            client.wait_for_workers(1, timeout=CONNECT_TIMEOUT)
        except TimeoutError:
            raise InputError(
                f"{name}: no worker joined {address} within {CONNECT_TIMEOUT:g} s"
            ) from None
        workers = client.scheduler_info(n_workers=-1)["workers"]
        yield _Cluster(client, address, len(workers), 0, _dashboard(client))
    finally:
        client.close()


def _per_host(client: Client) -> dict[str, int]:
    counts: dict[str, int] = {}
    for addr in client.scheduler_info(n_workers=-1)["workers"]:
        host = str(addr).rpartition("://")[2].rpartition(":")[0]
        counts[host] = counts.get(host, 0) + 1
    return counts


def _prepare_workers(cluster: _Cluster, out: Path, local: bool) -> None:
    """Set the workers up (:class:`facers.batch_worker.WorkerSetup`) and check, from each,
    that the output folder is writable and that it runs this facers."""
    from . import __version__
    from .batch_worker import WorkerSetup, probe

    client = cluster.client
    plugin = WorkerSetup(cluster.threads if local else None, _per_host(client), local)
    client.register_plugin(plugin, name=plugin.name)
    answers = client.run(probe, str(out))
    name = "scheduler (--scheduler)"
    for addr, answer in sorted(answers.items()):
        where = f"worker {addr} (host {answer['host']})"
        if answer["version"] != __version__:
            raise InputError(
                f"{name}: {where} runs facers {answer['version']}, this process "
                f"{__version__}: install the same facers on every worker"
            )
        if answer["error"] is not None:
            raise FacersIOError(
                f"outdir: {out} is not writable from {where}: {answer['error']} (every worker "
                "must see the output folder at the same path: a shared filesystem)"
            )
    threads = [a["threads"] for a in answers.values() if a["threads"]]
    if not local and threads:
        cluster.threads = min(threads)
    cluster.workers = len(answers)


# --------------------------------------------------------------------------------------------
# The batch


def run_batch(
    jobs_path: str | os.PathLike[str],
    outdir: str | os.PathLike[str],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    force: bool = False,
    progress: Callable[[int, int | None], None] | None = None,
    notify: Callable[[str], None] | None = None,
) -> BatchReport:
    """Run the jobs of a jobs file as Dask tasks; write their outputs and a report to
    ``outdir`` (module docstring).

    Parameters
    ----------
    jobs_path : path
        The jobs file (module docstring for its format).
    outdir : path
        The output folder; made if missing. With a remote cluster, it and every input must be
        on a filesystem every worker sees at the same path.
    workers : int, optional
        Worker processes of the local cluster; default one per core. Never more than there
        are jobs to run. Not with ``scheduler``.
    scheduler : str, optional
        A running Dask scheduler's address (``"tcp://host:8786"``); default Dask's
        ``scheduler-address`` setting (``DASK_SCHEDULER_ADDRESS``), else a local cluster.
    force : bool
        Run every job, even those finished by an earlier run.
    progress : callable, optional
        ``progress(i, total)`` after each job is resolved (done, skipped or failed).
    notify : callable, optional
        ``notify(message)`` with a line about the cluster once it is up (its workers and,
        when there is one, its dashboard's address).

    Returns
    -------
    BatchReport
        Also written to ``outdir/batch-report.json``. Bad lines and failed jobs are in it;
        they are not raised.

    Raises
    ------
    FacersIOError
        The jobs file cannot be read, or the output folder cannot be made or written (here or
        from a worker).
    InputError
        ``workers`` < 1, or with ``scheduler``; the scheduler cannot be reached, has no
        worker, or a worker runs another facers version.

    Notes
    -----
    The local cluster's ``spawn`` workers import the caller's main module: in a script, call
    this under ``if __name__ == "__main__":``.

    On Ctrl-C (``KeyboardInterrupt``, re-raised) no further job starts; the running ones
    finish and are recorded in the manifest, so a rerun resumes; no report is written.
    """
    t0 = time.perf_counter()
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InputError(f"workers (--jobs): expected an integer >= 1, got {workers!r}")
    if scheduler is None:
        import dask

        scheduler = dask.config.get("scheduler-address", None) or None
    if scheduler is not None and workers is not None:
        raise InputError(
            f"workers (--jobs): only for the local cluster; the jobs run on the workers of "
            f"{scheduler} (from --scheduler or DASK_SCHEDULER_ADDRESS)"
        )
    jobs_file = Path(jobs_path)
    jobs, bad_lines = parse_jobs(jobs_file)
    out = Path(outdir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FacersIOError(f"outdir: cannot make {out} ({exc})") from None
    out = out.resolve()
    if not os.access(out, os.W_OK):
        raise FacersIOError(f"outdir: {out} is not writable")
    manifest = {} if force else _read_manifest(out / MANIFEST_NAME)
    batch = _Batch(jobs, out, manifest, progress)
    batch.prepare()
    cluster: _Cluster | None = None
    if batch.to_run:
        n_workers = max(1, min(workers or _cores(), len(batch.to_run)))
        threads = max(1, _cores() // n_workers)
        connect = (
            _local_cluster(n_workers, threads) if scheduler is None else _remote_cluster(scheduler)
        )
        with connect as cluster:
            _prepare_workers(cluster, out, local=scheduler is None)
            if notify is not None:
                where = "local cluster" if scheduler is None else f"cluster {scheduler}"
                dash = (
                    f"; dashboard {cluster.dashboard}"
                    if cluster.dashboard
                    else "; no dashboard (the scheduler needs bokeh: facers[dashboard])"
                )
                notify(f"{where}: {cluster.workers} workers x {cluster.threads} threads{dash}")
            batch.run(cluster.client)
    batch.write_manifest()
    report = BatchReport(
        jobs_file=jobs_file.resolve(),
        outdir=out,
        workers=cluster.workers if cluster else 0,
        threads_per_worker=cluster.threads if cluster else 0,
        wall_seconds=time.perf_counter() - t0,
        results=[batch.results[job.id] for job in jobs],
        bad_lines=bad_lines,
        scheduler="local" if scheduler is None else scheduler,
        dashboard=cluster.dashboard if cluster else None,
    )
    write_json(out / REPORT_NAME, report.to_json())
    return report


class _Batch:
    """The state of one :func:`run_batch`: the jobs by id, their results, the manifest, and
    the tasks to run."""

    def __init__(
        self, jobs: list[Job], out: Path, manifest: dict[str, Any],
        progress: Callable[[int, int | None], None] | None,
    ) -> None:  # fmt: skip
        self.jobs, self.out, self.manifest, self.progress = jobs, out, manifest, progress
        self.by_id = {job.id: job for job in jobs}
        self.results: dict[str, JobResult] = {}
        self.tasks: dict[str, Task] = {}
        self.to_run: list[Job] = []
        self.futures: dict[str, Future[Any]] = {}
        self._written = time.monotonic()
        self._dirty = False
        # The input files that are not job outputs (photos, keypoints, given faces): no job
        # may write over one (with the output folder the jobs file's folder, a fit's overlays
        # could).
        self.sources = {
            p.resolve(): job.id
            for job in jobs
            for k, p in job.inputs.items()
            if k not in job.depends
        }

    # ---- results and the manifest

    def write_manifest(self) -> None:
        write_json(self.out / MANIFEST_NAME, {"format": _MANIFEST_FORMAT, "jobs": self.manifest})
        self._written, self._dirty = time.monotonic(), False

    def _result(self, job: Job, status: Status, **kw: Any) -> JobResult:
        outputs = [str(p) for p in job_outputs(job)]
        return JobResult(job.id, job.kind, job.line, status, outputs, **kw)

    def resolve(self, job: Job, result: JobResult, signature: dict[str, Any] | None = None) -> None:
        """Record a result (and, done, its signature in the manifest)."""
        self.results[job.id] = result
        if self.progress is not None:
            self.progress(len(self.results), len(self.jobs))
        if result.status == "done" and signature is not None:
            self.manifest[job.id] = signature
            self._dirty = True
        elif result.status == "failed" and self.manifest.pop(job.id, None) is not None:
            self._dirty = True
        if self._dirty and time.monotonic() - self._written >= MANIFEST_INTERVAL:
            self.write_manifest()

    def _not_run(self, job: Job, dep: str) -> JobResult:
        other = self.by_id[dep]
        error = f"not run: job {dep!r} (line {other.line}), whose output it reads, failed"
        return self._result(job, "failed", error=error)

    # ---- before the cluster: checks, skips

    def _task(self, job: Job) -> Task:
        from .batch_worker import Task

        out = self.out
        hints = {
            name: f" (and no job in the jobs file writes {job.fields[name]})"
            for name in job.inputs
            if name in _FACE_INPUTS and name not in job.depends
            and not Path(str(job.fields[name])).is_absolute()
        }  # fmt: skip
        return Task(
            job.kind, job.fields,
            {k: str(out / p if k in job.depends else p) for k, p in job.inputs.items()},
            str(out / job.output), hints,
        )  # fmt: skip

    def prepare(self) -> None:
        """Resolve every job that needs no worker (failed checks, skipped, or depending on a
        job that failed a check) and list the others (:attr:`to_run`), each after the jobs it
        reads. Only fit jobs write faces and they read none, so a job's dependencies are all
        fits: the fits first, then the rest, each in file order, is an order that works."""
        from .batch_worker import signature

        out = self.out
        skipped: list[Path] = []
        for job in sorted(self.jobs, key=lambda j: (bool(j.depends), j.line)):
            deps = sorted(set(job.depends.values()))
            failed = [d for d in deps if self.results.get(d) and self.results[d].status == "failed"]
            if failed:
                self.resolve(job, self._not_run(job, failed[0]))
                continue
            task = self._task(job)
            try:
                for rel in job_outputs(job):
                    if (out / rel).resolve() in self.sources:
                        raise InputError(
                            f"output: {out / rel} is an input of job "
                            f"{self.sources[(out / rel).resolve()]!r}; it would be overwritten"
                        )
                (out / job.output).parent.mkdir(parents=True, exist_ok=True)
                # The inputs are all there now unless a job that runs writes one.
                sig = signature(task) if all(d in self.results for d in deps) else None
            except (FacersError, OSError) as exc:
                self.resolve(job, self._result(job, "failed", error=str(exc)))
                continue
            targets = [out / p for p in job_outputs(job)]
            if (
                sig is not None
                and self.manifest.get(job.id) == sig
                and all(p.exists() for p in targets)
            ):
                skipped += targets
                self.resolve(job, self._result(job, "skipped"))
                continue
            self.tasks[job.id] = task
            self.to_run.append(job)
        _remove_stale_temps(skipped)
        # A job about to run loses its record, on disk before any job starts: a batch killed
        # after the job rewrote its outputs, before it was recorded again, must not leave the
        # record of other fields beside the new outputs (a rerun of those would skip it).
        dropped = [job.id for job in self.to_run if self.manifest.pop(job.id, None) is not None]
        if dropped:
            self.write_manifest()

    # ---- on the cluster

    def run(self, client: Client) -> None:
        """Submit every job to run as a task (its dependencies' tasks as its arguments) and
        record each as it finishes."""
        from distributed import as_completed

        from .batch_worker import run_job

        token = uuid.uuid4().hex[:8]  # a batch's keys are its own on a shared scheduler
        futures: dict[str, Future[Any]] = {}
        for job in self.to_run:
            after = {d: futures[d] for d in sorted(set(job.depends.values())) if d in futures}
            futures[job.id] = client.submit(
                run_job, self.tasks[job.id], after, key=(f"facers-{job.kind}-{token}", job.id),
                pure=False,
            )  # fmt: skip
        self.futures = futures
        by_key = {fut.key: job_id for job_id, fut in futures.items()}
        pending = dict(futures)
        try:
            for fut in as_completed(list(futures.values()), loop=client.loop):
                self._collect(by_key[fut.key], fut)
                pending.pop(by_key[fut.key], None)
        except KeyboardInterrupt:
            self._interrupted(client, pending, by_key)
            raise

    def _collect(self, job_id: str, fut: Future[Any]) -> None:
        job = self.by_id[job_id]
        if fut.status == "finished":
            outcome: Outcome = fut.result()
            if outcome.blocked_by is not None:
                self.resolve(job, self._not_run(job, outcome.blocked_by))
                return
            status: Status = "failed" if outcome.error else "done"
            self.resolve(job, self._result(
                job, status, seconds=outcome.seconds, cpu_seconds=outcome.cpu_seconds,
                error=outcome.error,
                worker_threads=outcome.threads, worker=outcome.worker,
                worker_rss_mb=None if outcome.rss_mb is None else round(outcome.rss_mb, 1),
            ), outcome.signature)  # fmt: skip
            return
        if fut.status == "cancelled":
            error = "cancelled: the scheduler lost this job (closed or restarted?)"
            self.resolve(job, self._result(job, "failed", error=error))
            return
        deps = sorted(set(job.depends.values()))
        erred = [d for d in deps if d in self.futures and self.futures[d].status == "error"]
        if erred:
            # Dask fails the dependents of a task that failed (its workers died) with it.
            self.resolve(job, self._not_run(job, erred[0]))
            return
        exc = fut.exception()
        if type(exc).__name__ == "KilledWorker":
            error = (
                f"its worker died each time it ran it ({getattr(exc, 'allowed_failures', 0) + 1} "
                "workers: killed, or out of memory?)"
            )
        else:
            error = f"worker error: {type(exc).__name__}: {exc}"
        self.resolve(job, self._result(job, "failed", error=error))

    def _interrupted(
        self, client: Client, pending: dict[str, Future[Any]], by_key: dict[Any, str]
    ) -> None:
        """Ctrl-C: drop the jobs not started, let those running finish and record them, so
        that a rerun resumes after them (a second Ctrl-C stops the waiting; the running jobs
        still finish, unrecorded)."""
        from distributed import as_completed

        try:
            running = {
                tuple(k) if isinstance(k, list) else k
                for keys in client.processing().values()
                for k in keys
            }
        except Exception:  # the cluster is going away: nothing more to record
            running = set()
        waiting = [f for f in pending.values() if f.key in running]
        client.cancel([f for f in pending.values() if f.key not in running])
        try:
            for fut in as_completed(waiting, loop=client.loop):
                self._collect(by_key[fut.key], fut)
        finally:
            self.write_manifest()
