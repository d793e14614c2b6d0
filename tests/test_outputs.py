"""Output sets (:func:`facers._io.atomic_outputs`, issue 23): a failed or killed write leaves
the old set or the new one, never a mix, and the next write removes what a killed one left.

The kill test here is exhaustive where ``test_kill_fit.py`` samples: a forked writer is killed
(``os._exit``, no clean-up runs) at its k-th rename, for every k, and while it writes.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

import facers
import numpy as np
import pytest
from facers import _io
from facers._io import atomic_outputs, leftovers, recover_outputs
from facers.export import export_mesh

NAMES = ("set.face", "set.front.png", "set.report.json", "frames")


def _write_set(folder: Path, text: str, *, with_extra: bool) -> None:
    """A set of ``folder``: three files and a sub-folder, each holding ``text``; ``with_extra``:
    also ``set.texture.png`` (which a set without it removes)."""
    targets = [folder / n for n in NAMES] + ([folder / "set.texture.png"] if with_extra else [])
    gone = [] if with_extra else [folder / "set.texture.png"]
    gone = [p for p in gone if p.exists()]
    with atomic_outputs(*targets, remove=gone) as paths:
        for p in paths:
            if p.name == "frames":
                p.mkdir()
                (p / "0.png").write_text(text)
            else:
                p.write_text(text)


def _state(folder: Path) -> dict[str, str]:
    out = {}
    for name in (*NAMES, "set.texture.png"):
        p = folder / name
        if p.is_dir():
            out[name] = (p / "0.png").read_text()
        elif p.exists():
            out[name] = p.read_text()
    return out


def _killed(fn: Callable[[], None], at_rename: int) -> None:
    """Run ``fn`` in a forked child that dies (``os._exit``, no clean-up) at its
    ``at_rename``-th :func:`os.replace` (0: inside the block, before any)."""
    pid = os.fork()
    if pid == 0:  # the child
        try:
            real = os.replace
            count = [0]

            def replace(src: object, dst: object) -> None:
                count[0] += 1
                if count[0] == at_rename:
                    os._exit(9)
                real(src, dst)  # type: ignore[arg-type]

            _io.os.replace = replace  # type: ignore[assignment]
            fn()
        finally:
            os._exit(0)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status)


def _renames(tmp_path: Path) -> int:
    """How many renames a whole write of the set makes."""
    folder = tmp_path / "count"
    folder.mkdir()
    _write_set(folder, "old", with_extra=True)
    count = [0]
    real = os.replace

    def replace(src: object, dst: object) -> None:
        count[0] += 1
        real(src, dst)  # type: ignore[arg-type]

    _io.os.replace = replace  # type: ignore[assignment]
    try:
        _write_set(folder, "new", with_extra=False)
    finally:
        _io.os.replace = real
    return count[0]


def test_a_set_killed_at_every_rename_is_old_or_new_and_the_next_write_cleans_up(
    tmp_path: Path,
) -> None:
    total = _renames(tmp_path)
    assert total >= 5  # the commit and one per member
    old = {**dict.fromkeys(NAMES, "old"), "set.texture.png": "old"}
    new = dict.fromkeys(NAMES, "new")
    for k in range(total + 1):
        folder = tmp_path / f"k{k}"
        folder.mkdir()
        _write_set(folder, "old", with_extra=True)
        _killed(lambda f=folder: _write_set(f, "new", with_extra=False), k)
        raw = _state(folder)
        # As the folder lies: the anchor (first target) is always there and installed last
        # (the other members may be part-way: a listing during the install sees that).
        assert raw["set.face"] in ("old", "new"), (k, raw)
        if raw["set.face"] == "new":
            assert raw == new, (k, raw)
        # As facers' readers see it (a recovery first): the whole old or the whole new set.
        recover_outputs(folder / "set.face")
        assert _state(folder) in (old, new), (k, _state(folder))
        assert leftovers(folder) == [] or k <= 1, (k, leftovers(folder))  # staging of a dead writer
        # The next write removes the dead writer's staging and leaves the new set alone.
        _write_set(folder, "third", with_extra=True)
        assert leftovers(folder) == []
        assert _state(folder) == {**dict.fromkeys(NAMES, "third"), "set.texture.png": "third"}


def test_a_single_file_killed_before_its_rename_leaves_a_temp_the_next_write_removes(
    tmp_path: Path,
) -> None:
    target = tmp_path / "x.json"
    _io.write_json(target, {"v": 1})

    def write() -> None:
        with atomic_outputs(target) as (tmp,):
            tmp.write_text("partial")
            os._exit(9)

    _killed(write, 0)
    assert len(leftovers(tmp_path)) == 1
    assert target.read_text() == '{\n  "v": 1\n}\n'
    _io.write_json(target, {"v": 2})
    assert leftovers(tmp_path) == []


def test_a_failing_block_changes_nothing(tmp_path: Path) -> None:
    _write_set(tmp_path, "old", with_extra=True)
    before = _state(tmp_path)
    with pytest.raises(RuntimeError), atomic_outputs(*(tmp_path / n for n in NAMES)) as paths:
        paths[0].write_text("new")
        raise RuntimeError("the fit failed")
    assert _state(tmp_path) == before
    assert leftovers(tmp_path) == []


def test_a_member_not_written_or_in_the_way_is_refused_before_the_commit(tmp_path: Path) -> None:
    with pytest.raises(facers.FacersIOError, match=r"b\.txt not written"):
        with atomic_outputs(tmp_path / "a.txt", tmp_path / "b.txt") as (a, _b):
            a.write_text("a")
    (tmp_path / "b.txt").mkdir()
    with pytest.raises(facers.FacersIOError, match=r"b\.txt: cannot be written: a folder"):
        with atomic_outputs(tmp_path / "a.txt", tmp_path / "b.txt") as (a, b):
            a.write_text("a")
            b.write_text("b")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["b.txt"]


def test_a_live_writers_temporaries_are_left_alone(tmp_path: Path) -> None:
    live = tmp_path / f".x.face.{os.getppid()}-abc.tmp.face"  # our parent is running
    live.write_text("another writer's")
    _io.write_json(tmp_path / "x.face", {})
    assert live.exists()


def test_export_obj_whose_png_cannot_be_written_leaves_nothing(tmp_path: Path) -> None:
    head = facers.load_generic()
    uv = np.zeros((head.n_vertices, 2), np.float32)
    tex = np.zeros((8, 8, 3), np.uint8)
    (tmp_path / "x.png").mkdir()  # in the way
    with pytest.raises(facers.FacersIOError, match=r"x\.png: cannot be written"):
        export_mesh(tmp_path / "x.obj", head.vertices, head.triangles, uv=uv, texture=tex)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["x.png"]
