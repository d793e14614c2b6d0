"""Faces fitted to real photos (FRLL), as a new user makes them: every two morph, the command
line poses and exports them, a fit prints no alarm, older face files still morph.

Six subjects: the four of ../shared/faces/frll and two of ../shared/faces/frll50 (skipped
when absent). FRLL 025's fit paints no mouth patch, so its texture table has one row fewer
than the others': the morph pairs the faces' corners, not their rows.
"""

from __future__ import annotations

import itertools
from pathlib import Path

import cv2
import facers
import numpy as np
import pygltflib
import pytest
from facers.cli import main
from facers.fit.files import fit_outputs
from facers.texture import apply_texture

SHARED = Path(__file__).resolve().parents[2] / "shared" / "faces"
SUBJECTS = [SHARED / "frll" / s for s in ("001", "005", "025", "037")]
SUBJECTS += [SHARED / "frll50" / s for s in ("099", "127")]
PHOTOS = ("front.jpg", "profile_left.jpg", "profile_right.jpg")

pytestmark = pytest.mark.skipif(
    not all((d / "front.jpg").is_file() for d in SUBJECTS), reason="FRLL photos not present"
)


@pytest.fixture(scope="module")
def fitted(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The six faces fitted and saved as facers fit writes them (005 by the command line)."""
    root = tmp_path_factory.mktemp("frll")
    out: dict[str, Path] = {}
    for d in SUBJECTS:
        path = root / f"{d.name}.face"
        if d.name == "005":
            argv = ["fit", "--front", str(d / PHOTOS[0]), "--left", str(d / PHOTOS[1]),
                    "--right", str(d / PHOTOS[2]), "-o", str(path)]  # fmt: skip
            assert main(argv) == 0
        else:
            facers.customize(*(d / p for p in PHOTOS)).save(path)
        out[d.name] = path
    return out


def test_every_two_fitted_faces_morph(fitted: dict[str, Path]) -> None:
    faces = {k: facers.load(p) for k, p in fitted.items()}
    rows = {k: len(f.uv) for k, f in faces.items() if f.uv is not None}
    # the default atlas: one layout for every face fitted on the generic head ...
    assert len(rows) == 6 and len(set(rows.values())) == 1
    # ... and the paper's mosaic another: morphs pair any two layouts
    apply_texture(faces["025"], method="mosaic")
    assert faces["025"].uv is not None and len(faces["025"].uv) != rows["025"]
    for a, b in itertools.combinations(sorted(faces), 2):
        half = facers.morph(faces[a], faces[b], 0.5)
        assert half.texture is not None and half.uv is not None, (a, b)
        assert np.isfinite(half.uv).all() and half.uv_triangles is not None
        image = facers.render(half.pose("happy"), half.triangles, texture=half.texture,
                              uv=half.uv, uv_triangles=half.uv_triangles, size=128)  # fmt: skip
        assert image.std() > 10, (a, b)
    # the ends of a sequence are the faces themselves
    a, b = faces["001"], faces["025"]
    first, last = facers.morph_sequence(a, b, 2, view="front", size=128)
    kw = {"view": "front", "size": 128}
    camera = facers.Camera.for_view("front", np.concatenate([a.vertices, b.vertices]), size=128)
    alone = facers.render(a, camera=camera)
    assert np.abs(first.astype(int) - alone.astype(int)).mean() < 1.0, kw
    assert last.shape == alone.shape


def test_an_older_face_file_with_per_vertex_uv_morphs(fitted: dict[str, Path]) -> None:
    """A face whose texture coordinates are one per vertex (no per-corner table, as before
    the seam copies) morphs with one of today's."""
    new = facers.load(fitted["037"])
    old = facers.load(fitted["001"])
    assert old.uv is not None
    old.uv = np.ascontiguousarray(old.uv[: old.n_vertices])
    old.uv_triangles = None
    half = facers.morph(old, new, 0.5)
    assert half.texture is not None and np.isfinite(half.uv).all()


def test_the_command_line_poses_and_exports_a_fitted_face(
    fitted: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    face = str(fitted["005"])
    png = tmp_path / "happy.png"
    assert main(["express", face, "--preset", "happy", "--view", "three_quarter",
                 "--size", "256", "-o", str(png)]) == 0  # fmt: skip
    image = cv2.cvtColor(cv2.imread(str(png)), cv2.COLOR_BGR2RGB)
    generic = tmp_path / "generic.png"
    assert main(["express", "--preset", "happy", "--view", "three_quarter", "--size", "256",
                 "-o", str(generic)]) == 0  # fmt: skip
    plain = cv2.cvtColor(cv2.imread(str(generic)), cv2.COLOR_BGR2RGB)
    # the face is textured (skin: red above blue) and is not the generic head
    head = image[64:192, 64:192].reshape(-1, 3).astype(int)
    skin = head[head.sum(1) > 150]
    assert len(skin) > 1000 and np.median(skin[:, 0] - skin[:, 2]) > 20
    assert np.abs(image.astype(int) - plain.astype(int)).mean() > 5
    assert main(["express", face, "--contact-sheet", "--size", "64",
                 "-o", str(tmp_path / "sheet.png")]) == 0  # fmt: skip
    glb = tmp_path / "face.glb"
    assert main(["export", face, "--preset", "surprise", "-o", str(glb)]) == 0
    gltf = pygltflib.GLTF2.load(str(glb))
    assert len(gltf.meshes[0].primitives[0].targets) == 18 and gltf.images
    obj = tmp_path / "face.obj"
    assert main(["export", face, "-o", str(obj)]) == 0
    assert obj.with_suffix(".mtl").is_file() and obj.with_suffix(".png").is_file()
    assert "\nvt " in obj.read_text()
    capsys.readouterr()
    assert main(["export", face, "--head", "h.obj", "--rig", "h.json", "-o", str(obj)]) == 2
    assert "not both" in capsys.readouterr().err


def test_a_fit_of_real_photos_prints_no_alarm(
    fitted: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    """FRLL 001 (a bun: its head tops come from proportions): no warning, no "note:", one
    line naming the points from proportions; the report and the overlays say the same."""
    d = SUBJECTS[0]
    out = tmp_path / "p.face"
    argv = ["fit", "--front", str(d / PHOTOS[0]), "--left", str(d / PHOTOS[1]),
            "--right", str(d / PHOTOS[2]), "--no-texture", "-o", str(out)]  # fmt: skip
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert captured.err == ""
    assert "note:" not in captured.out and "warning" not in captured.out.lower()
    lines = [line for line in captured.out.splitlines() if "proportions" in line]
    assert len(lines) == 1 and "head_top" in lines[0] and "--keypoints" in lines[0]
    report = facers.load(out).report
    orientation = report["orientation"]
    assert not orientation["fixed"] and not orientation["swapped"]
    assert orientation["mirrored"] == [] and orientation["misplaced"] == []
    assert {v: p["kind"] for v, p in orientation["seen"].items()} == {
        "front": "front", "left": "profile", "right": "profile"}  # fmt: skip
    assert orientation["seen"]["left"]["nose"] == "left"
    assert len(report["notes"]) == 1 and "head_top" in report["notes"][0]
    assert sorted(p.name for p in fit_outputs(out, texture=False).values()) == sorted(
        p.name for p in tmp_path.iterdir()
    )


@pytest.mark.parametrize(
    ("order", "message"),
    [
        ((0, 2, 1), "left and right photos look swapped"),
        ((1, 0, 2), "the front photo shows a profile"),
    ],
)
def test_photos_given_as_the_wrong_views_exit_2_and_write_nothing(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], order: tuple[int, int, int], message: str
) -> None:
    """FRLL50 104 (a ponytail behind the head, which the silhouette's shape reads as the face
    side): its profiles in order are accepted, swapped or with a profile as the front refused
    with exit status 2, the message naming the option; nothing written."""
    from facers.fit.orientation import check_orientation

    d = SHARED / "frll50" / "104"
    assert check_orientation(*(d / p for p in PHOTOS)).ok
    out = tmp_path / "p.face"
    front, left, right = (str(d / PHOTOS[i]) for i in order)
    argv = ["fit", "--front", front, "--left", left, "--right", right, "-o", str(out)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "--fix-orientation" in err
    assert list(tmp_path.iterdir()) == []
