"""``facers batch`` SIGKILLed (issue 23): its local Dask cluster does not outlive it, and
whatever the moment, every job's outputs are the old ones, the new ones or absent; a rerun
completes and leaves no temporary file.

The batches run as ``python -m facers batch`` in a session of their own, so that every process
they start (the resource tracker, the workers) can be found after the parent died. The workers
load the tests' preload (``batch_preload.py``, through Dask's ``DASK_DISTRIBUTED__WORKER__PRELOAD``)
which logs each job's start and end.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import facers
import pytest
from batch_support import (
    PRELOAD,
    all_files,
    batch_command,
    job_digests,
    manifest_agrees,
    people_jobs,
    read_manifest,
    read_report,
    session_processes,
    subprocess_env,
    wait_gone,
    write_jobs,
    write_subjects,
)
from facers.batch import parse_jobs, run_batch

#: Seconds a killed batch's processes have to be gone.
GONE_WITHIN = 30.0


def _start(jobs_file: Path, outdir: Path, log: Path) -> subprocess.Popen[bytes]:
    env = subprocess_env(
        DASK_DISTRIBUTED__WORKER__PRELOAD=json.dumps([str(PRELOAD)]),
        FACERS_TEST_JOB_LOG=str(log),
    )
    with open(outdir.parent / f"{outdir.name}.stderr", "ab") as err:
        return subprocess.Popen(
            batch_command(jobs_file, "-o", outdir, "--jobs", "2"), env=env,
            stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=err,
            start_new_session=True,
        )  # fmt: skip


def _hidden(outdir: Path) -> list[str]:
    """Every hidden entry under ``outdir`` (facers' temporary files and folders start with a
    dot; a batch's own files do not)."""
    return sorted(str(p.relative_to(outdir)) for p in outdir.rglob(".*"))


def _kill(proc: subprocess.Popen[bytes], whole_session: bool) -> list[str]:
    """SIGKILL the batch (only its parent process, or its whole session at once) and return
    the processes still alive :data:`GONE_WITHIN` s later (killed then)."""
    if whole_session:
        os.killpg(proc.pid, signal.SIGKILL)
    else:
        os.kill(proc.pid, signal.SIGKILL)
    proc.wait(10)
    return [" ".join(p.cmdline()[:6]) for p in wait_gone(proc.pid, GONE_WITHIN)]


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_subjects(tmp_path_factory.mktemp("kill_inputs"), {"a": 1, "b": 2})


def _log_lines(log: Path) -> list[list[str]]:
    return [ln.split() for ln in log.read_text().splitlines()] if log.exists() else []


def test_parent_killed_mid_job_leaves_no_process(inputs: Path, tmp_path: Path) -> None:
    """SIGKILL only the batch's process while its workers run jobs: the workers and the
    resource tracker exit by themselves, no job starts after, and a rerun completes."""
    jobs_file = write_jobs(inputs / "jobs.jsonl", people_jobs())
    outdir, log = tmp_path / "out", tmp_path / "jobs.log"
    proc = _start(jobs_file, outdir, log)
    try:
        deadline = time.monotonic() + 240
        # Both fits running, one per worker (the render and the morph wait for them).
        while sum(e == "start" for e, *_ in _log_lines(log)) < 2:
            assert proc.poll() is None, (tmp_path / "out.stderr").read_text()
            assert time.monotonic() < deadline, "the fits did not start within 240 s"
            time.sleep(0.02)
        workers = {int(pid) for _, _, pid in _log_lines(log)}
        names = [" ".join(p.cmdline()) for p in session_processes(proc.pid)]
        assert len(names) >= 3, names  # the batch, its resource tracker, >= 1 worker
        assert any("resource_tracker" in n for n in names), names
    except BaseException:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    n_lines = len(_log_lines(log))
    assert _kill(proc, whole_session=False) == []
    # No job started once the batch was gone (its workers went with it; the render and the
    # morph could only start once this process had seen a fit end).
    assert not [ln for ln in _log_lines(log)[n_lines:] if ln[0] == "start"]
    assert workers and not any(p in workers for p in (q.pid for q in session_processes(proc.pid)))

    report = run_batch(jobs_file, outdir, workers=2)
    assert report.ok and len(report.done) + len(report.skipped) == 4
    assert not _hidden(outdir)
    manifest_agrees(outdir, {"alice", "bob", "smile", "ab"})
    assert facers.load(outdir / "alice.face").n_vertices == facers.load_generic().n_vertices


#: The two versions of the jobs file the killed batches alternate between: every job's outputs
#: differ between them (a fit's smoothing, a render's expression, a morph's frame count), the
#: file names do not.
_OLD = people_jobs()
_NEW = [
    {**_OLD[0], "smoothing": 2.0},
    {**_OLD[1], "smoothing": 2.0},
    {**_OLD[2], "preset": "surprise"},
    {**_OLD[3], "frames": 4},
]
_KILLS = 20


def test_killed_at_random_moments(inputs: Path, tmp_path: Path) -> None:
    """20 batches, alternately of the old and the new jobs file, each SIGKILLed at a random
    moment of its run (even ones: only the parent, odd ones: the whole session). After each,
    no process is left and every job's outputs are exactly those of a whole run of one version
    or absent, and the manifest records only jobs whose outputs are those of the version it
    records. Then a rerun completes: the new outputs, no temporary file, the manifest as the
    outputs."""
    versions: dict[str, Path] = {
        "old": write_jobs(tmp_path / "old.jsonl", _OLD),
        "new": write_jobs(tmp_path / "new.jsonl", _NEW),
    }
    for p in inputs.glob("[ab]_*"):
        (tmp_path / p.name).symlink_to(p)
    # The outputs of a whole run of each version, and how long one takes.
    expected: dict[str, dict[str, Any]] = {}
    fields: dict[str, dict[str, Any]] = {}
    longest = 0.0
    for name, jobs_file in versions.items():
        out = tmp_path / f"whole-{name}"
        t0 = time.monotonic()
        rep = run_batch(jobs_file, out, workers=2)
        longest = max(longest, time.monotonic() - t0)
        assert rep.ok, [r.error for r in rep.failed]
        expected[name] = job_digests(out, read_report(out))
        jobs, _ = parse_jobs(jobs_file)
        fields[name] = {j.id: json.loads(json.dumps(j.fields)) for j in jobs}
    for job_id in expected["old"]:
        for rel, d in expected["old"][job_id].items():
            assert d != expected["new"][job_id][rel], (job_id, rel)  # the versions differ
    absent = {job_id: dict.fromkeys(d) for job_id, d in expected["old"].items()}

    outdir, log = tmp_path / "out", tmp_path / "jobs.log"
    rng = random.Random(23)
    span = longest + 4.0  # and the interpreter's start-up and imports
    ended_early = 0
    for k in range(_KILLS):
        name = ("old", "new")[k % 2]
        proc = _start(versions[name], outdir, log)
        moment = rng.uniform(0.0, span)
        try:
            proc.wait(moment)
            ended_early += 1
        except subprocess.TimeoutExpired:
            pass
        left = _kill(proc, whole_session=k % 2 == 1) if proc.poll() is None else []
        assert left == [], (k, moment, left)
        for face in (p for p in outdir.rglob("*.face") if not p.name.startswith(".")):
            facers.load(face)  # valid; and a reader finishes any install a kill interrupted
        state = job_digests(outdir, {"jobs": [{"id": i, "outputs": list(d)} for i, d in
                                              absent.items()]})  # fmt: skip
        for job_id, now in state.items():
            assert now in (expected["old"][job_id], expected["new"][job_id], absent[job_id]), (
                f"kill {k} at {moment:.2f} s: job {job_id}'s outputs are a mix: {now}"
            )
        if (outdir / "batch-manifest.json").exists():
            for job_id, sig in read_manifest(outdir).items():
                recorded = next(v for v in fields if fields[v][job_id] == sig["fields"])
                assert state[job_id] == expected[recorded][job_id], (k, moment, job_id)
    assert ended_early < _KILLS // 2, "most batches ended before their kill: not a kill test"

    done = subprocess.run(
        batch_command(versions["new"], "-o", outdir), env=subprocess_env(),
        capture_output=True, text=True, timeout=300, stdin=subprocess.DEVNULL,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    report = read_report(outdir)
    assert report["counts"]["failed"] == 0
    assert job_digests(outdir, report) == expected["new"]
    assert not _hidden(outdir)
    manifest_agrees(outdir, set(absent))
    assert all_files(outdir) == {rel for d in expected["new"].values() for rel in d} | {
        "batch-report.json",
        "batch-manifest.json",
    }
