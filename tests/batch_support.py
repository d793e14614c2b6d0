"""What the batch tests share: input photos and jobs files, outputs compared by content, a Dask
cluster of the test's own on 127.0.0.1 (always stopped), and the processes a run leaves."""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import facers
import psutil
from facers.batch import MANIFEST_NAME, REPORT_NAME
from facers.fit.truth import subject_keypoints

SIZE = 224  # the smallest photo side facers accepts is 200
TESTS = Path(__file__).resolve().parent
#: The worker preload of the test clusters (``batch_preload.py``): a start/end log per job,
#: and a job whose output is named ``poison*`` kills its worker.
PRELOAD = TESTS / "batch_preload.py"


def write_subjects(folder: Path, subjects: dict[str, int]) -> Path:
    """Photos ``<prefix>_<view>.png`` and true keypoints ``<prefix>_kp.json`` per prefix."""
    folder.mkdir(parents=True, exist_ok=True)
    for prefix, seed in subjects.items():
        subject = facers.synthetic_subject(seed, size=SIZE)
        for view in ("front", "left", "right"):
            bgr = cv2.cvtColor(subject.photo(view), cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(folder / f"{prefix}_{view}.png"), bgr)
        (folder / f"{prefix}_kp.json").write_text(json.dumps(subject_keypoints(subject)))
    return folder


def write_jobs(path: Path, lines: Sequence[Any]) -> Path:
    path.write_text(
        "\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n",
        encoding="utf-8",
    )
    return path


def fit_job(job_id: str, prefix: str, **extra: Any) -> dict[str, Any]:
    return {
        "id": job_id, "kind": "fit", "front": f"{prefix}_front.png",
        "left": f"{prefix}_left.png", "right": f"{prefix}_right.png", **extra,
    }  # fmt: skip


def people_jobs(alice: str = "a", bob: str = "b") -> list[dict[str, Any]]:
    """Two fits, a render of one and a morph reading both (dependencies between them)."""
    return [
        fit_job("alice", alice, keypoints=f"{alice}_kp.json"),
        fit_job("bob", bob, keypoints=f"{bob}_kp.json", output="people/bob.face"),
        {"id": "smile", "kind": "render", "face": "alice.face", "preset": "happy",
         "view": "three_quarter", "size": 96},
        {"id": "ab", "kind": "morph", "a": "alice.face", "b": "people/bob.face", "frames": 3,
         "size": 64},
    ]  # fmt: skip


def video_frames(path: Path) -> list[Any]:
    """The frames of a video, read with OpenCV (as facers writes them)."""
    video = cv2.VideoCapture(str(path))
    try:
        frames = []
        while (frame := video.read())[0]:
            frames.append(frame[1])
    finally:
        video.release()
    return frames


#: The keys of a fit's report that hold run times (the texture's steps too).
_TIMINGS = frozenset({"timings_s", "seconds", "cpu_seconds", "steps_seconds"})


def _without_timings(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {k: _without_timings(v) for k, v in obj.items() if k not in _TIMINGS}
    if isinstance(obj, list):
        return [_without_timings(v) for v in obj]
    return obj


def digest(path: Path) -> str:
    """A file's content, less what differs between two runs of the same job: a fit's run
    times (in its report and in the face's header, hence its digest member) and the zip
    members' dates of a .face."""
    h = hashlib.sha256()
    if path.suffix == ".face":
        with zipfile.ZipFile(path) as z:
            for name in sorted(z.namelist()):
                if name == "digest.npy":  # the other members' SHA-256: timings included
                    continue
                data = z.read(name)
                if name == "header.npy":
                    _, _, body = data.partition(b"\n")  # npy header line, then JSON bytes
                    data = json.dumps(_without_timings(json.loads(body)), sort_keys=True).encode()
                h.update(name.encode() + b"\0" + data + b"\0")
    elif path.name.endswith(".report.json"):
        h.update(
            json.dumps(_without_timings(json.loads(path.read_text())), sort_keys=True).encode()
        )
    else:
        h.update(path.read_bytes())
    return h.hexdigest()


def job_digests(outdir: Path, report: dict[str, Any]) -> dict[str, dict[str, str | None]]:
    """Per job of a report, per output file: its digest, or None if it is missing."""
    out: dict[str, dict[str, str | None]] = {}
    for job in report["jobs"]:
        out[job["id"]] = {
            rel: digest(outdir / rel) if (outdir / rel).is_file() else None
            for rel in job["outputs"]
        }
    return out


def temp_files(outdir: Path) -> list[Path]:
    """Hidden files under ``outdir`` (facers._io's temporary files start with a dot)."""
    return sorted(p for p in outdir.rglob(".*") if p.is_file())


def all_files(outdir: Path) -> set[str]:
    return {str(p.relative_to(outdir)) for p in outdir.rglob("*") if p.is_file()}


def read_report(outdir: Path) -> dict[str, Any]:
    return json.loads((outdir / REPORT_NAME).read_text())  # type: ignore[no-any-return]


def read_manifest(outdir: Path) -> dict[str, Any]:
    return json.loads((outdir / MANIFEST_NAME).read_text())["jobs"]  # type: ignore[no-any-return]


def manifest_agrees(outdir: Path, done: set[str]) -> None:
    """The manifest records exactly ``done``, each with its inputs as they are now."""
    jobs = read_manifest(outdir)
    assert set(jobs) == done, (sorted(jobs), sorted(done))
    for job_id, sig in jobs.items():
        for name, (path, size, mtime) in sig["inputs"].items():
            st = os.stat(path)
            assert [st.st_size, st.st_mtime_ns] == [size, mtime], (job_id, name)


def subprocess_env(**extra: str) -> dict[str, str]:
    """This process's environment, with the facers the tests import first on the path."""
    package = str(Path(facers.__file__).resolve().parents[1])
    path = os.pathsep.join(p for p in (package, os.environ.get("PYTHONPATH", "")) if p)
    env = {**os.environ, "PYTHONPATH": path, **extra}
    env.pop("DASK_SCHEDULER_ADDRESS", None)
    return env


def batch_command(*args: str | Path) -> list[str]:
    return [sys.executable, "-m", "facers", "batch", *map(str, args)]


# --------------------------------------------------------------------------------------------
# Processes


def session_processes(sid: int) -> list[psutil.Process]:
    """The live (not zombie) processes of session ``sid``: a process started with
    ``start_new_session=True`` and everything it started, even after it died (its children
    are re-parented, but keep its session)."""
    found = []
    for proc in psutil.process_iter(["pid"]):
        try:
            if os.getsid(proc.pid) == sid and proc.status() != psutil.STATUS_ZOMBIE:
                found.append(proc)
        except (psutil.Error, ProcessLookupError, PermissionError):
            continue
    return found


def wait_gone(sid: int, timeout: float) -> list[psutil.Process]:
    """Wait up to ``timeout`` s for session ``sid`` to have no live process; returns those
    still alive (then kills them, so that a failing test leaves nothing behind)."""
    deadline = time.monotonic() + timeout
    while True:
        left = session_processes(sid)
        if not left or time.monotonic() > deadline:
            break
        time.sleep(0.05)
    for proc in left:
        with contextlib.suppress(psutil.Error):
            proc.kill()
    return left


def stop_session(proc: subprocess.Popen[Any], timeout: float = 10.0) -> None:
    """SIGTERM ``proc``'s session, then SIGKILL what is left after ``timeout`` s."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGTERM)
    try:
        proc.wait(timeout)
    except subprocess.TimeoutExpired:
        pass
    with contextlib.suppress(ProcessLookupError):
        os.killpg(proc.pid, signal.SIGKILL)
    with contextlib.suppress(subprocess.TimeoutExpired):
        proc.wait(5)
    wait_gone(proc.pid, 5.0)


# --------------------------------------------------------------------------------------------
# A Dask cluster of the test's own


@dataclass
class Cluster:
    address: str
    folder: Path
    scheduler: subprocess.Popen[bytes]
    workers: list[subprocess.Popen[bytes]]

    @property
    def job_log(self) -> Path:
        """Lines ``start|end <job output> <worker pid>``, written by the workers' preload."""
        return self.folder / "jobs.log"

    def log_lines(self) -> list[list[str]]:
        if not self.job_log.exists():
            return []
        return [line.split() for line in self.job_log.read_text().splitlines() if line.strip()]


@contextlib.contextmanager
def dask_cluster(
    folder: Path, n_workers: int = 2, *, allowed_failures: int = 1,
    worker_prefix: Sequence[str] = (), timeout: float = 90.0,
) -> Iterator[Cluster]:  # fmt: skip
    """A ``dask scheduler`` and ``n_workers`` ``dask worker`` processes (each with a nanny, one
    thread, ``RAYON_NUM_THREADS=1``, :data:`PRELOAD`) on 127.0.0.1, free ports; up within
    ``timeout`` s, and stopped (their whole sessions) on exit, also on failure. The scheduler
    also stops itself after 10 idle minutes and the workers 60 s after losing it."""
    from distributed import Client

    folder.mkdir(parents=True, exist_ok=True)
    scheduler_file = folder / "scheduler.json"
    env = subprocess_env(
        DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES=str(allowed_failures),
        # One task per worker at a time: a worker that dies takes only the job it ran.
        DASK_DISTRIBUTED__SCHEDULER__WORKER_SATURATION="1.0",
        FACERS_TEST_JOB_LOG=str(folder / "jobs.log"),
        RAYON_NUM_THREADS="1",
    )
    procs: list[subprocess.Popen[bytes]] = []

    def start(cmd: list[str], log: str) -> subprocess.Popen[bytes]:
        with open(folder / log, "wb") as fh:
            proc = subprocess.Popen(
                cmd, env=env, stdout=fh, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                start_new_session=True,
            )  # fmt: skip
        procs.append(proc)
        return proc

    try:
        scheduler = start(
            [sys.executable, "-m", "dask", "scheduler", "--host", "127.0.0.1", "--port", "0",
             "--dashboard-address", "127.0.0.1:0", "--scheduler-file", str(scheduler_file),
             "--idle-timeout", "600"],
            "scheduler.log",
        )  # fmt: skip
        deadline = time.monotonic() + timeout
        while not scheduler_file.exists():
            assert scheduler.poll() is None, (folder / "scheduler.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start in time"
            time.sleep(0.1)
        time.sleep(0.1)  # the file is written in one go, but not atomically
        address = json.loads(scheduler_file.read_text())["address"]
        workers = [
            start(
                [
                    *worker_prefix,
                    sys.executable,
                    "-m",
                    "dask",
                    "worker",
                    address,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                    "--death-timeout",
                    "60",
                    "--memory-limit",
                    "4GiB",
                    "--name",
                    f"w{i}",
                    "--preload",
                    str(PRELOAD),
                ],
                f"worker{i}.log",
            )
            for i in range(n_workers)
        ]
        left = max(1.0, deadline - time.monotonic())
        with Client(address, timeout=left, set_as_default=False) as client:
            client.wait_for_workers(n_workers, timeout=left)
        yield Cluster(address, folder, scheduler, workers)
    finally:
        for proc in reversed(procs):
            stop_session(proc)
