"""batch: the jobs file's checks (line numbers); a small real batch on the local Dask cluster
(the default) and on a cluster of the test's own (a ``dask scheduler`` and two ``dask worker``
processes on 127.0.0.1) with the same outputs; a worker killed mid-job; a job that keeps
killing its workers; a worker that cannot see the output folder; resuming."""

from __future__ import annotations

import importlib.util
import json
import os
import re
import shutil
import signal
import subprocess
import time
from pathlib import Path
from typing import Any

import cv2
import facers
import pytest
from batch_support import (
    Cluster,
    all_files,
    batch_command,
    dask_cluster,
    fit_job,
    job_digests,
    manifest_agrees,
    people_jobs,
    read_manifest,
    read_report,
    subprocess_env,
    temp_files,
    video_frames,
    write_jobs,
    write_subjects,
)
from facers.batch import MANIFEST_NAME, REPORT_NAME, JobLineError, parse_jobs, run_batch
from facers.cli import main
from facers.errors import FacersIOError, InputError
from facers.fit.constraints import SNAKE_LINES
from facers.fit.files import fit_outputs

_write_jobs = write_jobs
_fit = fit_job


def test_parse_reports_every_bad_line_with_its_number(tmp_path: Path) -> None:
    jobs_file = _write_jobs(
        tmp_path / "jobs.jsonl",
        [
            "# a comment, then a blank line",
            "",
            _fit("alice", "a"),  # 3
            {"kind": "render", "face": "alice.face", "size": 64},  # 4
            "{not json",  # 5
            "[1, 2]",  # 6
            {"kind": "fitt"},  # 7
            {"id": "x"},  # 8
            {"kind": "fit", "front": "f.png", "left": "l.png"},  # 9
            {**_fit("carol", "c"), "snake": False},  # 10
            {"kind": "render", "face": "alice.face", "size": "big"},  # 11
            {"kind": "render", "face": "alice.face", "size": True},  # 12
            {"kind": "render", "face": "alice.face", "view": "side"},  # 13
            {"kind": "render", "face": "alice.face", "preset": "grumpy"},  # 14
            {"kind": "render", "face": "alice.png"},  # 15
            _fit("alice", "b"),  # 16
            {"kind": "render", "face": "alice.face", "output": "alice.front.png"},  # 17
            {"kind": "render", "face": "alice.face", "output": "../escape.png"},  # 18
            {"id": "bad/id", "kind": "render", "face": "alice.face"},  # 19
            {"kind": "fit", "front": 3, "left": "l.png", "right": "r.png"},  # 20
            {"kind": "render", "face": "/abs/bob.face", "jaw": 5, "output": "sub/b.jpg"},  # 21
            {"kind": "morph", "a": "alice.face", "b": "/abs/bob.face", "frames": 1},  # 22
            {"kind": "morph", "a": "alice.face", "b": "bob.face", "output": "ab.gif"},  # 23
            {"kind": "morph", "a": "alice.face", "b": "bob.face", "fps": 0},  # 24
            {"kind": "morph", "a": "alice.face", "b": "b.face", "output": "frames"},  # 25
            _fit("dan", "d", keypoints={"front": {"nose_tip": [1, 2]}}, sigma=0.5),  # 26
            _fit("eve", "e", keypoints=7),  # 27
            _fit("fay", "f", smoothing=-1),  # 28
            _fit("gus", "g", smoothing=0),  # 29
        ],
    )
    jobs, errors = parse_jobs(jobs_file)
    assert [j.line for j in jobs] == [3, 4, 21, 25, 26, 29]
    expected = {
        5: "not valid JSON",
        6: "expected a JSON object, got an array",
        7: "unknown kind 'fitt'",
        8: "no 'kind'",
        9: "missing field 'right'",
        10: "unknown field 'snake'",
        11: "field 'size': expected an integer, got a string 'big'",
        12: "field 'size': expected an integer, got a boolean",
        13: "field 'view': expected one of front",
        14: "field 'preset': expected one of happy",
        15: "field 'face': expected a .face path",
        16: "id 'alice' is already used on line 3",
        17: "writes alice.front.png, as job 'alice' on line 3 does",
        18: "inside the output folder",
        19: "field 'id'",
        20: "field 'front': expected a non-empty string, got an integer 3",
        22: "field 'frames': expected an integer >= 2, got 1",
        23: "field 'output': expected a .mp4 or .avi video, or a folder name",
        24: "field 'fps': expected a number > 0, got 0",
        27: "field 'keypoints': expected a JSON file's path, an object or null, got an integer",
        28: "field 'smoothing': expected a number >= 0 (one λ for every source)",
    }
    assert [e.line for e in errors] == list(expected)
    for err in errors:
        assert isinstance(err, JobLineError) and isinstance(err, facers.FacersError)
        assert str(err).startswith(f"jobs.jsonl:{err.line}: ")
        assert expected[err.line] in err.reason, (err.line, err.reason)

    fit, render, other, morph, inline, exact = jobs
    assert fit.id == "alice" and fit.fields["sigma"] is None
    assert fit.fields["snake_lines"] == list(SNAKE_LINES)
    assert fit.fields["smoothing"] is None and exact.fields["smoothing"] == 0.0
    assert fit.inputs["front"] == tmp_path.resolve() / "a_front.png"  # beside the jobs file
    assert "keypoints" not in fit.inputs and fit.output == Path("alice.face")
    # The default id comes from the line number; the .face input is alice's output.
    assert render.id == "render-4" and render.output == Path("render-4.png")
    assert render.depends == {"face": "alice"} and render.inputs["face"] == Path("alice.face")
    assert render.fields["view"] == "front" and render.fields["intensity"] == 1.0
    assert other.depends == {} and other.inputs["face"] == Path("/abs/bob.face")
    assert other.fields["jaw"] == 5.0 and other.output == Path("sub/b.jpg")
    assert morph.id == "morph-25" and morph.depends == {"a": "alice"}
    assert morph.inputs["b"] == tmp_path.resolve() / "b.face" and morph.fields["frames"] == 60
    # Inline keypoints are a field, not an input file.
    assert inline.fields["keypoints"] == {"front": {"nose_tip": [1, 2]}}
    assert "keypoints" not in inline.inputs and inline.fields["sigma"] == 0.5


def test_parse_missing_jobs_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(FacersIOError, match="no such file"):
        parse_jobs(tmp_path / "nope.jsonl")
    assert main(["batch", str(tmp_path / "nope.jsonl"), "-o", str(tmp_path / "out")]) == 2
    assert not (tmp_path / "out").exists() and "nope.jsonl: no such file" in capsys.readouterr().err
    with pytest.raises(InputError, match="workers"):
        run_batch(_write_jobs(tmp_path / "j.jsonl", []), tmp_path / "out", workers=0)


def test_scheduler_arguments(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--jobs is for the local cluster only; an address where no scheduler answers is an
    InputError naming --scheduler, within the connect timeout, before any output."""
    write_subjects(tmp_path, {"a": 1})
    jobs_file = _write_jobs(tmp_path / "jobs.jsonl", [_fit("alice", "a", keypoints="a_kp.json")])
    with pytest.raises(InputError, match=r"workers \(--jobs\): only for the local cluster"):
        run_batch(jobs_file, tmp_path / "out", workers=2, scheduler="tcp://127.0.0.1:1")
    monkeypatch.setattr(facers.batch, "CONNECT_TIMEOUT", 2.0)
    t0 = time.monotonic()
    with pytest.raises(InputError, match=r"scheduler \(--scheduler\): cannot connect to"):
        run_batch(jobs_file, tmp_path / "out", scheduler="tcp://127.0.0.1:1")
    assert time.monotonic() - t0 < 30
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", "tcp://127.0.0.1:1")  # Dask's own variable
    import dask

    dask.config.refresh()
    try:
        with pytest.raises(InputError, match=r"cannot connect to 'tcp://127\.0\.0\.1:1'"):
            run_batch(jobs_file, tmp_path / "out")
    finally:
        monkeypatch.delenv("DASK_SCHEDULER_ADDRESS")
        dask.config.refresh()
    assert all_files(tmp_path / "out") == set()


def test_outputs_never_overwrite_inputs(tmp_path: Path) -> None:
    # The output folder is the jobs file's: bob's overlay would be carol's front photo.
    (tmp_path / "bob.front.png").write_bytes(b"a photo")
    jobs_file = _write_jobs(
        tmp_path / "jobs.jsonl",
        [_fit("bob", "b"), _fit("carol", "c", front="bob.front.png")],
    )
    report = run_batch(jobs_file, tmp_path)
    bob = report.failed[0]
    assert bob.id == "bob" and "bob.front.png is an input of job 'carol'" in str(bob.error)
    assert (tmp_path / "bob.front.png").read_bytes() == b"a photo"
    assert report.workers == 0  # both failed before anything started (carol: no left photo)


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_subjects(tmp_path_factory.mktemp("batch_inputs"), {"a": 1, "b": 2})


#: What the local batch and the cluster batches run: fits, a render and a morph reading the
#: fits' faces (dependencies), a fit of a missing photo, a render of that fit's face, a bad line.
_JOBS = [
    *people_jobs(),
    _fit("ghost", "a", front="missing.png"),
    {"id": "boo", "kind": "render", "face": "ghost.face", "size": 64},
    '{"kind": "render", "face": }',
]
_DONE = {"alice", "bob", "smile", "ab"}


@pytest.fixture(scope="module")
def batch(inputs: Path) -> tuple[Path, Path, dict[str, Any], dict[str, Any]]:
    """One real run on the default local cluster, two workers. Returns the jobs file, outdir,
    report and the outputs' digests just after the run."""
    jobs_file = _write_jobs(inputs / "jobs.jsonl", _JOBS)
    outdir = inputs / "out"
    assert main(["batch", str(jobs_file), "-o", str(outdir), "--jobs", "2"]) == 1
    report = read_report(outdir)
    return jobs_file, outdir, report, job_digests(outdir, report)


def test_batch_outputs_are_valid(batch: tuple[Path, Path, dict[str, Any], Any]) -> None:
    _, outdir, report, _ = batch
    assert report["format"] == "facers-batch-report" and report["workers"] == 2
    assert report["scheduler"] == "local"
    assert report["counts"] == {"done": 4, "skipped": 0, "failed": 2, "bad_lines": 1}
    status = {j["id"]: j["status"] for j in report["jobs"]}
    assert status == {
        "alice": "done", "bob": "done", "smile": "done", "ab": "done", "ghost": "failed",
        "boo": "failed",
    }  # fmt: skip
    generic = facers.load_generic()
    for face in ("alice.face", "people/bob.face"):
        for path in fit_outputs(outdir / face).values():
            assert path.is_file(), path
        assert facers.load(outdir / face).n_vertices == generic.n_vertices
    image = cv2.imread(str(outdir / "smile.png"))
    assert image is not None and image.shape == (96, 96, 3) and image.std() > 5
    frames = video_frames(outdir / "ab.mp4")
    assert len(frames) == 3 and frames[0].shape == (64, 64, 3)
    assert abs(frames[0].astype(float) - frames[2].astype(float)).mean() > 1.0  # alice ≠ bob
    assert report["bad_lines"] == [
        {"line": 7, "message": "not valid JSON (Expecting value at column 28)"}
    ]
    # Two worker processes, each with cores // 2 Rust, OpenCV and BLAS threads.
    cores = len(os.sched_getaffinity(0))
    assert report["threads_per_worker"] == max(1, cores // 2)
    ran = [j for j in report["jobs"] if j["status"] == "done"]
    assert {j["worker_threads"] for j in ran} == {report["threads_per_worker"]}
    assert {j["worker"].rpartition(":")[0] for j in ran} == {"tcp://127.0.0.1"}
    assert all(j["worker_rss_mb"] > 50 for j in ran)  # a worker with facers loaded
    assert all(0 < j["cpu_seconds"] for j in ran)
    manifest_agrees(outdir, _DONE)


def test_failed_jobs_are_reported_and_leave_nothing(
    batch: tuple[Path, Path, dict[str, Any], Any],
) -> None:
    _, outdir, report, _ = batch
    jobs = {j["id"]: j for j in report["jobs"]}
    assert jobs["ghost"]["line"] == 5 and "missing.png: no such file" in jobs["ghost"]["error"]
    assert "job 'ghost' (line 5), whose output it reads, failed" in jobs["boo"]["error"]
    assert jobs["ghost"]["worker"] is None  # failed its check: never sent to a worker
    written = all_files(outdir)
    assert written == {
        *(str(p.relative_to(outdir)) for p in fit_outputs(outdir / "alice.face").values()),
        *(str(p.relative_to(outdir)) for p in fit_outputs(outdir / "people/bob.face").values()),
        "smile.png",
        "ab.mp4",
        REPORT_NAME,
        MANIFEST_NAME,
    }  # fmt: skip  (no ghost.*, boo.png or temporary files)


def test_rerun_skips_finished_jobs(batch: tuple[Path, Path, dict[str, Any], Any]) -> None:
    jobs_file, outdir, _, _ = batch
    before = {p: p.stat().st_mtime_ns for p in outdir.rglob("*.face")}
    # A temporary file a killed write left behind (its writer's pid is not running) goes, even
    # though its job is skipped; a live writer's stays.
    stale = outdir / f".alice.face.{_dead_pid()}-x.tmp.face"
    live = outdir / f".smile.png.{os.getpid()}-x.tmp.png"
    stale.write_bytes(b"half a face")
    live.write_bytes(b"being written")
    seen: list[tuple[int, int | None]] = []
    report = run_batch(jobs_file, outdir, workers=2, progress=lambda i, n: seen.append((i, n)))
    assert [r.id for r in report.skipped] == ["alice", "bob", "smile", "ab"]
    assert [r.id for r in report.failed] == ["ghost", "boo"] and not report.ok
    assert report.workers == 0  # nothing to run: no cluster started
    assert seen == [(i, 6) for i in range(1, 7)]
    assert before == {p: p.stat().st_mtime_ns for p in outdir.rglob("*.face")}
    assert not stale.exists() and live.exists()
    live.unlink()


def _dead_pid() -> int:
    proc = subprocess.Popen(["true"])
    proc.wait()
    return proc.pid


def test_cli_summary(
    batch: tuple[Path, Path, dict[str, Any], Any], capsys: pytest.CaptureFixture[str]
) -> None:
    jobs_file, outdir, _, _ = batch
    assert main(["batch", str(jobs_file), "-o", str(outdir)]) == 1  # all skipped or failing
    captured = capsys.readouterr()
    assert "batch: 0 done, 4 skipped, 2 failed, 1 bad lines" in captured.out
    assert str(outdir / REPORT_NAME) in captured.out
    assert "bad line: jobs.jsonl:7: not valid JSON" in captured.err
    assert "job 'ghost' (line 5) failed: front:" in captured.err
    assert "job 'boo' (line 6) failed: not run" in captured.err


def test_batch_help_says_paths_are_shared(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit):
        main(["batch", "--help"])
    shown = " ".join(capsys.readouterr().out.split())
    assert "--scheduler ADDRESS" in shown and "DASK_SCHEDULER_ADDRESS" in shown
    assert "on a filesystem every worker sees at the same path" in shown
    readme = " ".join((Path(__file__).resolve().parents[1] / "README.md").read_text().split())
    assert "on a filesystem every worker sees at the same path" in readme
    assert "docs/scaling.md" in readme


def test_changed_jobs_run_again(batch: tuple[Path, Path, dict[str, Any], Any]) -> None:
    jobs_file, outdir, _, _ = batch
    lines = jobs_file.read_text().splitlines()
    lines[3] = json.dumps({**json.loads(lines[3]), "frames": 2})  # the morph: a field changed
    changed = jobs_file.with_name("changed.jsonl")
    changed.write_text("\n".join(lines[:4]) + "\n")
    (outdir / "alice.front.png").unlink()  # alice: an output is missing
    recorded: list[set[str]] = []
    report = run_batch(
        changed, outdir, workers=1, notify=lambda _: recorded.append(set(read_manifest(outdir)))
    )
    # The jobs to run lost their records before any ran (the cluster up, no job started).
    assert recorded == [{"bob"}]
    # alice runs again, so the render reading alice.face does too; bob is as recorded.
    assert report.ok and report.workers == 1
    assert [r.id for r in report.done] == ["alice", "smile", "ab"]
    assert [r.id for r in report.skipped] == ["bob"]
    assert (outdir / "alice.front.png").is_file()
    assert len(video_frames(outdir / "ab.mp4")) == 2
    assert not temp_files(outdir)


# --------------------------------------------------------------------------------------------
# On a cluster of the test's own


@pytest.fixture(scope="module")
def cluster(tmp_path_factory: pytest.TempPathFactory) -> Any:
    with dask_cluster(tmp_path_factory.mktemp("dask"), n_workers=2) as c:
        yield c


def _run_cli(*args: str | Path, timeout: float = 240.0) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        batch_command(*args), env=subprocess_env(), capture_output=True, text=True,
        timeout=timeout, stdin=subprocess.DEVNULL,
    )  # fmt: skip


def _runs(cluster: Cluster, name: str) -> tuple[int, int]:
    """How often a job writing ``name`` started and ended on the cluster."""
    lines = cluster.log_lines()
    return (
        sum(1 for e, n, _ in lines if e == "start" and n == name),
        sum(1 for e, n, _ in lines if e == "end" and n == name),
    )


def test_cluster_runs_the_jobs_as_the_local_cluster_does(
    batch: tuple[Path, Path, dict[str, Any], dict[str, Any]], cluster: Cluster
) -> None:
    """The same jobs file on two `dask worker` processes: the same outcome, the same outputs
    (byte for byte, less a fit's timings), each job run once, the workers' threads as set."""
    jobs_file, _, local_report, local_digests = batch
    outdir = jobs_file.parent / "out-cluster"
    done = _run_cli(jobs_file, "-o", outdir, "--scheduler", cluster.address)
    assert done.returncode == 1, done.stderr  # ghost, boo and the bad line, as locally
    report = read_report(outdir)
    assert report["scheduler"] == cluster.address and report["workers"] == 2
    assert report["counts"] == local_report["counts"]
    assert [(j["id"], j["status"], j["error"]) for j in report["jobs"]] == [
        (j["id"], j["status"], j["error"]) for j in local_report["jobs"]
    ]
    assert job_digests(outdir, report) == local_digests
    assert {j["worker_threads"] for j in report["jobs"] if j["worker"]} == {1}  # RAYON_NUM_THREADS
    workers = {j["worker"] for j in report["jobs"] if j["worker"]}
    assert len(workers) == 2  # both workers had work (two fits at once)
    for name in ("alice.face", "bob.face", "smile.png", "ab.mp4"):
        assert _runs(cluster, name) == (1, 1), name
    manifest_agrees(outdir, _DONE)
    assert not temp_files(outdir)
    assert "cluster " + cluster.address in done.stderr  # the cluster line, before the bar
    assert re.search(r"jobs: +\d+%.*\| [0-6]/6 ", done.stderr)  # the bar over the jobs
    # The dashboard's address where the scheduler serves one (with bokeh), else a hint.
    if importlib.util.find_spec("bokeh") is None:
        assert report["dashboard"] is None and "no dashboard" in done.stderr
    else:
        assert report["dashboard"].startswith("http://127.0.0.1:")
        assert "dashboard " + report["dashboard"] in done.stderr


def test_worker_killed_mid_job(inputs: Path, cluster: Cluster) -> None:
    """SIGKILL the worker running a fit: the fit runs again on a live worker, every job ends
    once with valid outputs, no partial or duplicate file, the manifest as the outputs; a
    rerun skips everything."""
    folder = inputs / "fault"
    folder.mkdir()
    for p in inputs.glob("[ab]_*"):
        shutil.copy(p, folder / p.name)
    jobs_file = _write_jobs(folder / "jobs.jsonl", people_jobs())
    outdir = folder / "out"
    cluster.job_log.unlink(missing_ok=True)
    proc = subprocess.Popen(
        batch_command(jobs_file, "-o", outdir, "--scheduler", cluster.address),
        env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        stdin=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        victim = None
        deadline = time.monotonic() + 120
        while victim is None and time.monotonic() < deadline and proc.poll() is None:
            started = [(n, int(pid)) for e, n, pid in cluster.log_lines() if e == "start"]
            if any(n == "alice.face" for n, _ in started):
                victim = next(pid for n, pid in started if n == "alice.face")
            time.sleep(0.02)
        assert victim is not None, "alice's fit never started"
        time.sleep(0.3)  # well inside the fit (about a second at this size)
        assert _runs(cluster, "alice.face") == (1, 0), "the fit ended before the kill"
        os.kill(victim, signal.SIGKILL)
        _, err = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 0, err
    report = read_report(outdir)
    assert report["counts"] == {"done": 4, "skipped": 0, "failed": 0, "bad_lines": 0}
    # alice started twice (the killed worker's run, then another's) and ended once, elsewhere.
    assert _runs(cluster, "alice.face") == (2, 1)
    ends = {n: int(pid) for e, n, pid in cluster.log_lines() if e == "end"}
    assert ends["alice.face"] != victim
    for name in ("bob.face", "smile.png", "ab.mp4"):
        assert _runs(cluster, name) == (1, 1), name
    # Valid outputs, the same as a run without the kill, each once, nothing partial.
    for face in ("alice.face", "people/bob.face"):
        assert facers.load(outdir / face).n_vertices == facers.load_generic().n_vertices
    assert len(video_frames(outdir / "ab.mp4")) == 3
    assert cv2.imread(str(outdir / "smile.png")) is not None
    expected = {rel for j in report["jobs"] for rel in j["outputs"]} | {REPORT_NAME, MANIFEST_NAME}
    assert all_files(outdir) == expected  # no temporary file, no second copy
    manifest_agrees(outdir, _DONE)
    again = _run_cli(jobs_file, "-o", outdir, "--scheduler", cluster.address)
    assert again.returncode == 0, again.stderr
    assert read_report(outdir)["counts"]["skipped"] == 4
    assert _runs(cluster, "alice.face") == (2, 1)  # nothing ran again


def test_a_job_that_keeps_killing_workers_fails(inputs: Path, cluster: Cluster) -> None:
    """A job whose every run kills its worker (the test preload's 'poison') is reported failed
    after the scheduler's allowed failures (1 here: two deaths); the others are done."""
    face = inputs / "out" / "people" / "bob.face"  # from the local batch
    assert face.is_file()
    folder = inputs / "poison"
    folder.mkdir()
    jobs_file = _write_jobs(folder / "jobs.jsonl", [
        {"id": "poison", "kind": "render", "face": str(face), "size": 32},
        *({"id": f"r{i}", "kind": "render", "face": str(face), "size": 32} for i in range(3)),
    ])  # fmt: skip
    cluster.job_log.unlink(missing_ok=True)
    done = _run_cli(jobs_file, "-o", folder / "out", "--scheduler", cluster.address)
    assert done.returncode == 1, done.stderr
    report = read_report(folder / "out")
    status = {j["id"]: (j["status"], j["error"]) for j in report["jobs"]}
    assert status["poison"][0] == "failed"
    assert "its worker died each time it ran it (2 workers" in status["poison"][1]
    assert {status[f"r{i}"] for i in range(3)} == {("done", None)}
    assert _runs(cluster, "poison.png") == (2, 0)
    assert not (folder / "out" / "poison.png").exists() and not temp_files(folder / "out")
    assert "job 'poison' (line 1) failed: its worker died" in done.stderr
    # The nannies restarted the killed workers: the cluster is whole again.
    from distributed import Client

    with Client(cluster.address, timeout=30, set_as_default=False) as client:
        client.wait_for_workers(2, timeout=60)


def test_output_folder_a_worker_cannot_see(inputs: Path, tmp_path: Path) -> None:
    """A worker whose filesystem is not this one (here: its own mount namespace, with an empty
    tmpfs over the test's folder) stops the batch before any job runs, naming the worker."""
    if (
        shutil.which("unshare") is None
        or subprocess.run(["unshare", "-m", "true"], capture_output=True).returncode
    ):
        pytest.skip("needs unshare -m (mount namespaces)")
    shutil.copytree(
        inputs, tmp_path / "in", ignore=shutil.ignore_patterns("out*", "fault", "poison")
    )
    jobs_file = _write_jobs(tmp_path / "in" / "jobs.jsonl", people_jobs()[:1])
    blind = ["unshare", "-m", "--propagation", "private", "sh", "-c",
             f'mount -t tmpfs none "{tmp_path}" && exec "$0" "$@"']  # fmt: skip
    with dask_cluster(tmp_path.parent / f"{tmp_path.name}-dask", 1, worker_prefix=blind) as c:
        done = _run_cli(jobs_file, "-o", tmp_path / "out", "--scheduler", c.address)
    assert done.returncode == 2, done.stderr
    assert f"outdir: {tmp_path / 'out'} is not writable from worker tcp://127.0.0.1:" in done.stderr
    assert "a shared filesystem" in done.stderr
    assert all_files(tmp_path / "out") == set()  # no report, no manifest: nothing ran
