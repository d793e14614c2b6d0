"""``facers fit`` SIGKILLed at 20 random moments (issue 23): its output set (the ``.face``, the
three overlays, the report, the texture) is afterwards entirely old or entirely new, never a
mix; and after a rerun no temporary file remains and every output is valid.

The runs alternate between two subjects, A and B, writing the same ``person.face``; each member
of the set is told apart by its content (the overlays and texture byte for byte, the face by its
vertices, the report by the photos it names). Two checks after each kill:

- as the folder lies (what any program listing it sees): the ``.face`` is installed last, so a
  new ``.face`` means every member is new;
- as facers reads it (:func:`facers.load` first completes an install a kill interrupted): every
  member is of one subject, the one before the kill or the killed run's.

The moments are drawn (seeded) over the span of a whole run, measured first, with more of them
late in the run, where the files are written.
"""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import facers
import numpy as np
from facers._io import leftovers
from facers.fit.files import fit_outputs
from subject_files import write_photos

KILLS = 20


def _env() -> dict[str, str]:
    """This environment, with the facers the tests import first on the path (the in-place
    build, or the installed package of a fresh clone's ``pip install .``)."""
    package = str(Path(facers.__file__).resolve().parents[1])
    return {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([package, os.environ.get("PYTHONPATH", "")]),
    }


def _command(photos: dict[str, Path], out: Path) -> list[str]:
    args = [f"--{v}={photos[v]}" for v in ("front", "left", "right")]
    return [sys.executable, "-m", "facers", "fit", *args, "-o", str(out)]


def _run(photos: dict[str, Path], out: Path) -> float:
    t0 = time.perf_counter()
    subprocess.run(_command(photos, out), env=_env(), check=True, capture_output=True)
    return time.perf_counter() - t0


class Reference:
    """A complete set of one subject, to tell each member's origin by its content."""

    def __init__(self, name: str, outputs: dict[str, Path]) -> None:
        self.name = name
        self.bytes = {k: p.read_bytes() for k, p in outputs.items() if k not in ("face", "report")}
        self.vertices = facers.load(outputs["face"]).vertices.copy()
        self.inputs = json.loads(outputs["report"].read_text())["inputs"]

    def owns(self, key: str, path: Path) -> bool:
        if key == "face":
            try:
                return np.array_equal(facers.load(path).vertices, self.vertices)
            except facers.FacersIOError:
                return False
        if key == "report":
            try:
                return bool(json.loads(path.read_text())["inputs"] == self.inputs)
            except (ValueError, KeyError):
                return False
        return path.read_bytes() == self.bytes[key]


def _origin(outputs: dict[str, Path], refs: list[Reference]) -> dict[str, str]:
    """Each present member's subject ("A", "B") or "?" (neither: a partial file)."""
    out = {}
    for key, path in outputs.items():
        if path.exists():
            out[key] = next((r.name for r in refs if r.owns(key, path)), "?")
    return out


def test_fit_killed_at_random_moments_leaves_old_or_new(tmp_path: Path) -> None:
    subjects = {}
    for name, seed in (("A", 1), ("B", 2)):
        folder = tmp_path / f"photos{name}"
        folder.mkdir()
        subjects[name] = write_photos(facers.synthetic_subject(seed, size=256), folder)
    refs = []
    spans = []
    for name in ("A", "B"):
        ref_out = tmp_path / f"ref{name}" / "person.face"
        ref_out.parent.mkdir()
        spans.append(_run(subjects[name], ref_out))
        refs.append(Reference(name, fit_outputs(ref_out)))
    span = max(spans)

    work = tmp_path / "work"
    work.mkdir()
    target = work / "person.face"
    outputs = fit_outputs(target)
    _run(subjects["A"], target)
    state = "A"
    rng = random.Random(23)
    seen = {"old": 0, "new": 0}
    for k in range(KILLS):
        name = "B" if state == "A" else "A"
        # Half the moments anywhere in a run, half in its last third (where it writes) or
        # just after it (a run on a loaded machine takes longer than the measured one).
        low, high = (0.05, 1.0) if k % 2 == 0 else (0.66, 1.1)
        delay = span * rng.uniform(low, high)
        proc = subprocess.Popen(
            _command(subjects[name], target),
            env=_env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
        )
        time.sleep(delay)
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        # As the folder lies: a new .face file means a whole new set.
        raw = _origin(outputs, refs)
        assert "?" not in raw.values(), f"kill {k} at {delay:.2f} s: a partial member: {raw}"
        if raw.get("face") == name:
            assert set(raw.values()) == {name}, f"kill {k}: a new .face beside old members: {raw}"
        # As facers reads it: one subject throughout, the old one or the new one.
        facers.load(target)
        after = _origin(outputs, refs)
        assert set(after) == set(outputs), f"kill {k}: members missing: {after}"
        assert len(set(after.values())) == 1, f"kill {k} at {delay:.2f} s: a mixed set: {after}"
        new_state = after["face"]
        assert new_state in (state, name)
        seen["new" if new_state == name else "old"] += 1
        state = new_state

    # The rerun: every temporary entry of the killed runs removed, every output valid.
    _run(subjects["A"], target)
    assert leftovers(work) == []
    assert sorted(p.name for p in work.iterdir()) == sorted(p.name for p in outputs.values())
    assert set(_origin(outputs, refs).values()) == {"A"}
    assert facers.load(target).n_vertices == len(refs[0].vertices)
    print(f"kills: {seen['old']} left the old set, {seen['new']} the new one")
