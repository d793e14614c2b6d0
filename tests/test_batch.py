"""batch: the jobs file's checks (line numbers), a small real batch in spawn workers, resuming."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import cv2
import facers
import pytest
from facers.batch import (
    MANIFEST_NAME,
    REPORT_NAME,
    JobLineError,
    parse_jobs,
    run_batch,
)
from facers.cli import main
from facers.errors import FacersIOError, InputError
from facers.fit.files import fit_outputs
from facers.fit.truth import subject_keypoints

SIZE = 224  # the smallest photo side facers accepts is 200


def _write_jobs(path: Path, lines: list[Any]) -> Path:
    path.write_text(
        "\n".join(x if isinstance(x, str) else json.dumps(x) for x in lines) + "\n",
        encoding="utf-8",
    )
    return path


def _fit(job_id: str, prefix: str, **extra: Any) -> dict[str, Any]:
    return {
        "id": job_id, "kind": "fit", "front": f"{prefix}_front.png",
        "left": f"{prefix}_left.png", "right": f"{prefix}_right.png", **extra,
    }  # fmt: skip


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
    assert fit.id == "alice" and fit.fields["snake_lines"] == [] and fit.fields["sigma"] is None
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


def _video_frames(path: Path) -> list[Any]:
    video = cv2.VideoCapture(str(path))
    try:
        frames = []
        while (frame := video.read())[0]:
            frames.append(frame[1])
    finally:
        video.release()
    return frames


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
    folder = tmp_path_factory.mktemp("batch_inputs")
    for seed, prefix in ((1, "a"), (2, "b")):
        subject = facers.synthetic_subject(seed, size=SIZE)
        for view in ("front", "left", "right"):
            bgr = cv2.cvtColor(subject.photo(view), cv2.COLOR_RGB2BGR)
            cv2.imwrite(str(folder / f"{prefix}_{view}.png"), bgr)
        (folder / f"{prefix}_kp.json").write_text(json.dumps(subject_keypoints(subject)))
    return folder


@pytest.fixture(scope="module")
def batch(inputs: Path) -> tuple[Path, Path, dict[str, Any]]:
    """One real run: two fits, a render of one, a morph between them, a fit of a missing photo,
    a render of that fit's face, and a bad line; two workers. Returns the jobs file, outdir and
    report."""
    jobs_file = _write_jobs(
        inputs / "jobs.jsonl",
        [
            _fit("alice", "a", keypoints="a_kp.json"),
            _fit("bob", "b", keypoints="b_kp.json", output="people/bob.face"),
            {
                "id": "smile",
                "kind": "render",
                "face": "alice.face",
                "preset": "happy",
                "view": "three_quarter",
                "size": 96,
            },
            {
                "id": "ab",
                "kind": "morph",
                "a": "alice.face",
                "b": "people/bob.face",
                "frames": 3,
                "size": 64,
            },
            _fit("ghost", "a", front="missing.png"),
            {"id": "boo", "kind": "render", "face": "ghost.face", "size": 64},
            '{"kind": "render", "face": }',
        ],
    )
    outdir = inputs / "out"
    assert main(["batch", str(jobs_file), "-o", str(outdir), "--jobs", "2"]) == 1
    report = json.loads((outdir / REPORT_NAME).read_text())
    return jobs_file, outdir, report


def test_batch_outputs_are_valid(batch: tuple[Path, Path, dict[str, Any]]) -> None:
    _, outdir, report = batch
    assert report["format"] == "facers-batch-report" and report["workers"] == 2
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
    frames = _video_frames(outdir / "ab.mp4")
    assert len(frames) == 3 and frames[0].shape == (64, 64, 3)
    assert abs(frames[0].astype(float) - frames[2].astype(float)).mean() > 1.0  # alice ≠ bob
    assert report["bad_lines"] == [
        {"line": 7, "message": "not valid JSON (Expecting value at column 28)"}
    ]
    # Each worker got cores // 2 Rust threads; with one, a worker is its main thread + one.
    if report["threads_per_worker"] == 1:
        threads = {j["worker_threads"] for j in report["jobs"] if j["status"] == "done"}
        assert threads <= {2, None}


def test_failed_jobs_are_reported_and_leave_nothing(
    batch: tuple[Path, Path, dict[str, Any]],
) -> None:
    _, outdir, report = batch
    jobs = {j["id"]: j for j in report["jobs"]}
    assert jobs["ghost"]["line"] == 5 and "missing.png: no such file" in jobs["ghost"]["error"]
    assert "job 'ghost' (line 5), whose output it reads, failed" in jobs["boo"]["error"]
    written = {str(p.relative_to(outdir)) for p in outdir.rglob("*") if p.is_file()}
    assert written == {
        *(str(p.relative_to(outdir)) for p in fit_outputs(outdir / "alice.face").values()),
        *(str(p.relative_to(outdir)) for p in fit_outputs(outdir / "people/bob.face").values()),
        "smile.png",
        "ab.mp4",
        REPORT_NAME,
        MANIFEST_NAME,
    }  # fmt: skip  (no ghost.*, boo.png or temporary files)


def test_rerun_skips_finished_jobs(batch: tuple[Path, Path, dict[str, Any]]) -> None:
    jobs_file, outdir, _ = batch
    before = {p: p.stat().st_mtime_ns for p in outdir.rglob("*.face")}
    seen: list[tuple[int, int | None]] = []
    report = run_batch(jobs_file, outdir, workers=2, progress=lambda i, n: seen.append((i, n)))
    assert [r.id for r in report.skipped] == ["alice", "bob", "smile", "ab"]
    assert [r.id for r in report.failed] == ["ghost", "boo"] and not report.ok
    assert report.workers == 0  # nothing to run: no process started
    assert seen == [(i, 6) for i in range(1, 7)]
    assert before == {p: p.stat().st_mtime_ns for p in outdir.rglob("*.face")}


def test_cli_summary(
    batch: tuple[Path, Path, dict[str, Any]], capsys: pytest.CaptureFixture[str]
) -> None:
    jobs_file, outdir, _ = batch
    assert main(["batch", str(jobs_file), "-o", str(outdir)]) == 1  # all skipped or failing
    captured = capsys.readouterr()
    assert "batch: 0 done, 4 skipped, 2 failed, 1 bad lines" in captured.out
    assert str(outdir / REPORT_NAME) in captured.out
    assert "bad line: jobs.jsonl:7: not valid JSON" in captured.err
    assert "job 'ghost' (line 5) failed: front:" in captured.err
    assert "job 'boo' (line 6) failed: not run" in captured.err


def test_changed_jobs_run_again(batch: tuple[Path, Path, dict[str, Any]]) -> None:
    jobs_file, outdir, _ = batch
    lines = jobs_file.read_text().splitlines()
    lines[3] = json.dumps({**json.loads(lines[3]), "frames": 2})  # the morph: a field changed
    changed = jobs_file.with_name("changed.jsonl")
    changed.write_text("\n".join(lines[:4]) + "\n")
    (outdir / "alice.front.png").unlink()  # alice: an output is missing
    report = run_batch(changed, outdir, workers=1)
    # alice runs again, so the render reading alice.face does too; bob is as recorded.
    assert report.ok and report.workers == 1
    assert [r.id for r in report.done] == ["alice", "smile", "ab"]
    assert [r.id for r in report.skipped] == ["bob"]
    assert (outdir / "alice.front.png").is_file()
    assert len(_video_frames(outdir / "ab.mp4")) == 2
    assert not any(name.startswith(".") for name in os.listdir(outdir))  # no temporary files
