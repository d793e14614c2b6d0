"""The end-to-end demo: every file it lists exists and holds what it says."""

from __future__ import annotations

import re
from pathlib import Path

import cv2
import facers
import pygltflib
import pytest
from facers.cli import main


@pytest.mark.slow
def test_demo_writes_every_file_it_lists(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo"
    # Small photos and few frames keep this a few seconds; the defaults are 512² and 60.
    assert main(["demo", "-o", str(out), "--size", "200", "--frames", "3"]) == 0
    text = capsys.readouterr().out
    listed = [Path(line.split()[-1]) for line in text.splitlines() if line.startswith("  ")]
    assert len(listed) == 19 and all(p.is_file() and p.stat().st_size > 0 for p in listed)
    assert "wrote 19 files" in text
    for name in ("subject1", "subject2"):
        folder = out / name
        photo = cv2.imread(str(folder / "photo_front.png"))
        assert photo.shape == (200, 200, 3)
        face = facers.load(folder / f"{name}.face")
        assert face.texture is not None  # the face file keeps the texture
        sheet = cv2.imread(str(folder / "contact_sheet.png"))
        assert sheet.shape == (2 * 256, 7 * 256, 3)
        assert "map_Kd head.png" in (folder / "head.mtl").read_text()
        gltf = pygltflib.GLTF2.load(str(folder / "head.glb"))
        assert len(gltf.animations) == 6
    cap = cv2.VideoCapture(str(out / "morph.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 3
    ok, frame = cap.read()
    assert ok and frame.shape == (512, 512, 3) and frame.std() > 10
    # No temporary files anywhere.
    assert not [p for p in out.rglob(".*")]


@pytest.mark.slow
def test_the_readme_examples_run(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The README's Python examples, as written, in order, beside the folder `facers demo`
    writes (its photos and faces)."""
    readme = Path(__file__).resolve().parents[1] / "README.md"
    examples = re.findall(r"```python\n(.*?)```", readme.read_text(encoding="utf-8"), re.S)
    assert len(examples) == 3 and "facers-demo/subject1/subject1.face" in examples[0]
    main(["demo", "-o", str(tmp_path / "facers-demo"), "--size", "200", "--frames", "2"])
    monkeypatch.chdir(tmp_path)
    namespace: dict[str, object] = {}
    for example in examples:
        exec(compile(example, str(readme), "exec"), namespace)
    assert (tmp_path / "head.glb").stat().st_size > 0
    assert namespace["frame"].shape == (facers.load_generic().n_vertices, 3)  # type: ignore[attr-defined]
    fit = namespace["fit"]
    assert isinstance(fit, facers.Fit) and fit.stale() == []
    assert namespace["as_in_photo"].shape == (200, 200, 3)  # type: ignore[attr-defined]


def test_demo_refuses_bad_arguments(tmp_path: Path) -> None:
    from facers.demo import run_demo

    with pytest.raises(facers.InputError, match="size"):
        run_demo(tmp_path / "d", size=64)
    with pytest.raises(facers.InputError, match="frames"):
        run_demo(tmp_path / "d", frames=1)
    with pytest.raises(facers.FacersIOError, match="outdir"):
        run_demo(tmp_path / "missing" / "d")
