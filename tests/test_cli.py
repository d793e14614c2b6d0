"""The command line: each subcommand writes what it says, and fails cleanly."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pygltflib
import pytest
from facers.cli import main


def test_help_and_version(capsys: pytest.CaptureFixture[str]) -> None:
    assert main([]) == 0
    assert "express" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        main(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.startswith("facers ")


def test_python_dash_m_runs() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "facers", "express", "--help"],
        capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert "--contact-sheet" in out.stdout


def test_express_png_and_sheet(tmp_path: Path) -> None:
    assert main(["express", "--preset", "happy", "--view", "front", "--size", "128",
                 "-o", str(tmp_path / "h.png")]) == 0  # fmt: skip
    img = cv2.imread(str(tmp_path / "h.png"))
    assert img.shape == (128, 128, 3) and img.std() > 10
    assert main(["express", "--set", "Zygomatic_Major_L=0.03", "--size", "64",
                 "-o", str(tmp_path / "w.png")]) == 0  # fmt: skip
    assert main(["express", "--contact-sheet", "--size", "96", "-o", str(tmp_path / "s.png")]) == 0
    sheet = cv2.imread(str(tmp_path / "s.png"))
    assert sheet.shape == (2 * 96, 7 * 96, 3)


def test_express_animate(tmp_path: Path) -> None:
    out = tmp_path / "tour.mp4"
    args = ["express", "--animate", "--size", "64", "--fps", "10", "--seconds", "0.2", "-o"]
    assert main([*args, str(out)]) == 0
    cap = cv2.VideoCapture(str(out))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 6 * 2
    ok, frame = cap.read()
    assert ok and frame.shape == (64, 64, 3)


def test_export(tmp_path: Path) -> None:
    assert main(["export", "--preset", "sad", "-o", str(tmp_path / "sad.glb")]) == 0
    gltf = pygltflib.GLTF2.load(str(tmp_path / "sad.glb"))
    assert len(gltf.meshes[0].primitives[0].targets) == 18
    assert np.count_nonzero(gltf.meshes[0].weights) > 0
    assert main(["export", "-o", str(tmp_path / "n.obj")]) == 0
    assert (tmp_path / "n.obj").read_text().count("\nf ") > 50000


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["express", "-o", "{tmp}/missing/x.png"], "does not exist"),
        (["express", "--set", "Labi_Nasi", "-o", "{tmp}/x.png"], "expected NAME=VALUE"),
        (["express", "--set", "Nope=0.1", "-o", "{tmp}/x.png"], "unknown muscle 'Nope'"),
        (["express", "-o", "{tmp}/x.gif"], "unknown image format"),
        (["express", "--animate", "-o", "{tmp}/x.png"], "unknown video format"),
        (["export", "-o", "{tmp}/x.stl"], "unknown mesh format"),
        (["export", "--head", "{tmp}/h.obj", "-o", "{tmp}/x.glb"], "give both"),
    ],
)
def test_errors_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    assert main([a.format(tmp=tmp_path) for a in argv]) == 2
    assert message in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_unknown_preset_is_an_argparse_error(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as exc:
        main(["express", "--preset", "joy", "-o", "x.png"])
    assert exc.value.code == 2
    assert "invalid choice: 'joy'" in capsys.readouterr().err
