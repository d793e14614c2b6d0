"""What a new user reads and runs: the keypoints format where they look, the README's outputs
kept out of the repository, clear messages for a file that is not a face, the overlays'
legend."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from pathlib import Path

import facers
import numpy as np
import pytest
from facers.cli import KEYPOINTS_HELP, main
from facers.errors import FacersIOError
from facers.fit.keypoints import FRONT_POINTS, SIDE_POINTS, load_keypoints
from facers.overlay import LEGEND, overlay

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
EXAMPLE = ROOT / "examples" / "keypoints.json"
FRLL = ROOT.parent / "shared" / "faces" / "frll"


def _json_blocks(text: str) -> list[object]:
    """The README's JSON blocks that are one document (not JSON Lines)."""
    out = []
    for block in re.findall(r"```json\n(.*?)```", text, re.S):
        try:
            out.append(json.loads(block))
        except json.JSONDecodeError:
            continue
    return out


def test_the_keypoints_format_is_shown_where_users_look(capsys: pytest.CaptureFixture[str]) -> None:
    """`facers fit --help` and the README show the example file's JSON, every name, and the
    file is valid keypoints for the photos it was made for (FRLL 005, 1350²)."""
    example = json.loads(EXAMPLE.read_text(encoding="utf-8"))
    with pytest.raises(SystemExit):
        main(["fit", "--help"])
    shown = capsys.readouterr().out
    assert KEYPOINTS_HELP.splitlines()[0] in shown
    block = re.search(r"\n  \{\n.*?\n  \}\n", shown, re.S)
    assert block is not None and json.loads(block.group(0)) == example
    assert example in _json_blocks(README)
    for name in (*FRONT_POINTS, *SIDE_POINTS):
        assert name in shown and f"`{name}`" in README, name
    user = load_keypoints(EXAMPLE)
    for points in user.values():
        for col, row in points.values():
            assert 0 <= col < 1350 and 0 <= row < 1350


@pytest.mark.skipif(not (FRLL / "005").is_dir(), reason="FRLL photos not present")
def test_the_example_keypoints_correct_a_fit() -> None:
    d = FRLL / "005"
    fit = facers.Fit(d / "front.jpg", d / "profile_left.jpg", d / "profile_right.jpg",
                     keypoints=EXAMPLE, texture=False)  # fmt: skip
    kps = fit.result("keypoints").keypoints
    assert kps["front"]["chin"] == (652.0, 966.0) and kps["front"].source["chin"] == "user"
    assert kps["left"].source["back_of_head"] == "user"


def _readme_outputs() -> list[str]:
    """The files and folders the README's examples write, relative to where they run."""
    out: list[str] = []
    for block in re.findall(r"```(?:sh|python)\n(.*?)```", README, re.S):
        out += re.findall(r"(?:-o|--output) (\S+)", block)
        out += re.findall(r"\.export\(\"([^\"]+)\"\)", block)
        if "facers demo" in block and "facers demo -o" not in block:
            out.append("facers-demo")
    for face in [o for o in out if o.endswith(".face")]:  # facers fit writes beside it
        stem = face[: -len(".face")]
        out += [f"{stem}.{k}.png" for k in ("front", "left", "right", "texture")]
        out.append(f"{stem}.report.json")
    # a path without a suffix is a folder (demo, batch and PNG-frame outputs)
    return [o if Path(o).suffix or o.endswith("/") else f"{o}/" for o in out]


@pytest.mark.skipif(
    shutil.which("git") is None or not (ROOT / ".git").exists(), reason="not a git checkout"
)
def test_the_readme_outputs_are_ignored_by_git() -> None:
    outputs = _readme_outputs()
    assert {"facers-demo/", "head.glb", "person.face", "person.front.png", "out/"} <= set(outputs)
    for path in outputs:
        done = subprocess.run(["git", "check-ignore", "-q", path], cwd=ROOT, check=False)
        assert done.returncode == 0, f"{path}: not in .gitignore"


@pytest.mark.parametrize(
    ("content", "what"),
    [
        (b"hello, not a face", "not a zip archive"),
        (b"\x89PNG\r\n\x1a\n" + bytes(32), "a PNG image"),
        (b"\xff\xd8\xff\xe0" + bytes(32), "a JPEG image"),
        (b"\x93NUMPY\x01\x00" + bytes(32), "a NumPy .npy array"),
        (b"\x80\x04\x95" + bytes(32), "a Python pickle"),
        (b"", "empty"),
    ],
)
def test_load_says_what_a_file_is_instead_of_a_face(
    tmp_path: Path, content: bytes, what: str
) -> None:
    path = tmp_path / "x.face"
    path.write_bytes(content)
    with pytest.raises(FacersIOError) as err:
        facers.load(path)
    message = str(err.value)
    assert message.startswith(f"{path}: not a facers face file ({what})")
    assert "pickle=" not in message and "allow_pickle" not in message


def test_load_refuses_archives_that_are_not_faces(tmp_path: Path) -> None:
    np.savez(tmp_path / "plain.npz", x=np.zeros(3))
    with pytest.raises(FacersIOError, match="a zip archive without a face header"):
        facers.load(tmp_path / "plain.npz")
    np.savez(tmp_path / "objects.npz", x=np.array([{"a": 1}], dtype=object))
    with pytest.raises(FacersIOError) as err:
        facers.load(tmp_path / "objects.npz")
    assert "Python objects" in str(err.value) and "allow_pickle" not in str(err.value)
    with pytest.raises(FacersIOError, match="is a directory"):
        facers.load(tmp_path)


def test_the_overlays_have_a_legend() -> None:
    sub = facers.synthetic_subject(2, size=300)
    face = facers.customize(sub.front, sub.left, sub.right, texture=False)
    for view in ("front", "left"):
        img = overlay(face, view, sub.photo(view))
        corner = img[: img.shape[0] // 6, : img.shape[1] // 2].reshape(-1, 3)
        for _, bgr, _ in LEGEND:
            rgb = np.array(bgr[::-1])
            assert (np.abs(corner.astype(int) - rgb).max(axis=1) < 40).any(), (view, bgr)
        assert (corner.max(axis=1) > 240).sum() > 50  # the white text
