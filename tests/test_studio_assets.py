"""The studio without a browser: what the 3D view loads, the session's files and uploads, the
command line's checks (the page itself: tests/test_studio.py)."""

from __future__ import annotations

import json
import socket
from pathlib import Path
from typing import Any

import facers
import numpy as np
import pytest

pytest.importorskip("nicegui")

from facers.export import head_rig, split_seams
from facers.studio import assets, session
from facers.studio.app import main

FACE_SIZE = 256


@pytest.fixture(scope="module")
def faces() -> tuple[facers.Face, facers.Face]:
    from facers.fit.truth import subject_keypoints

    out = []
    for seed in (1, 2):
        sub = facers.synthetic_subject(seed, size=FACE_SIZE)
        out.append(
            facers.customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
        )
    return out[0], out[1]


@pytest.fixture()
def files(tmp_path: Path) -> session.Files:
    return session.Files(tmp_path)


def _glb(files: session.Files, url: str) -> Any:
    import pygltflib

    token, name = url.split("?")[0].split("/")[-2:]
    served = files.lookup(token, name)
    assert served is not None
    return pygltflib.GLTF2().load(str(served.path))


def _accessor(gltf: Any, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    blob = gltf.binary_blob()
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc.type]
    dtype = {5126: np.float32, 5125: np.uint32, 5121: np.uint8}[acc.componentType]
    data = np.frombuffer(blob, dtype, acc.count * width, view.byteOffset + (acc.byteOffset or 0))
    return data.reshape(acc.count, width)


def test_face_spec_weights_reproduce_pose(
    faces: tuple[facers.Face, facers.Face], files: Any
) -> None:
    face = faces[0]
    spec = assets.face_spec(face, files, "a", version=3)
    assert spec["url"].endswith("?v=3") and spec["pair"] is None
    assert spec["muscles"] == face.muscle_names and len(spec["scales"]) == 18
    gltf = _glb(files, spec["url"])
    prim = gltf.meshes[0].primitives[0]
    names = gltf.meshes[0].extras["targetNames"]
    assert names == face.muscle_names
    vertex_of = assets.glb_vertex_of(face)
    assert vertex_of is not None
    base = _accessor(gltf, prim.attributes.POSITION)
    np.testing.assert_allclose(base, face.vertices[vertex_of], atol=1e-6)
    # The page's weights c / scale reproduce Head.pose(contractions=c) (jaw closed).
    c = {"Zygomatic_Major_L": 0.03, "Frontalis_Inner_R": 0.01, "Labi_Nasi_L": 0.02}
    weights = {m: c.get(m, 0.0) / s for m, s in zip(spec["muscles"], spec["scales"], strict=True)}
    posed = base.astype(np.float64).copy()
    for name, target in zip(names, prim.targets, strict=True):
        posed += weights[name] * _accessor(gltf, target["POSITION"])
    np.testing.assert_allclose(posed, face.pose(contractions=c)[vertex_of], atol=2e-5)
    # Feature lines name .glb vertices that are copies of the line's vertices.
    for line, entry in spec["lines"].items():
        ids = np.asarray(entry["ids"])
        assert len(ids) == len(face.feature_lines[line])
        np.testing.assert_array_equal(vertex_of[ids], face.feature_lines[line])


def test_pair_spec_is_both_faces_at_the_ends(
    faces: tuple[facers.Face, facers.Face], files: Any
) -> None:
    a, b = faces
    spec = assets.pair_spec(a, b, files, "ab")
    pair = spec["pair"]
    gltf = _glb(files, spec["url"])
    prim = gltf.meshes[0].primitives[0]
    names = gltf.meshes[0].extras["targetNames"]
    targets = {
        n: _accessor(gltf, t["POSITION"]).astype(np.float64)
        for n, t in zip(names, prim.targets, strict=True)
    }
    base = _accessor(gltf, prim.attributes.POSITION).astype(np.float64)
    shared = facers.morph(a, b, 0.0).uv_triangles
    vertex_of, uv_of, _ = split_seams(a.triangles, shared)
    # The glb's vertex order is split_seams' (the page pairs uv_b with it by position).
    np.testing.assert_allclose(_accessor(gltf, prim.attributes.TEXCOORD_0), a.uv[uv_of], atol=1e-7)
    token, name = pair["uv"].split("/")[-2:]
    served = files.lookup(token, name)
    assert served is not None
    uv_b = np.fromfile(served.path, np.float32).reshape(-1, 2)
    np.testing.assert_array_equal(uv_b, b.uv[uv_of])

    c = dict(
        zip(
            a.muscle_names,
            np.asarray(head_rig(a).presets["happy"][0]) * spec["scales"],
            strict=True,
        )
    )

    def page(t: float) -> np.ndarray:  # what view.js computes (jaw closed)
        v = base + t * targets[assets.SHAPE_TARGET]
        for m, s in zip(spec["muscles"], spec["scales"], strict=True):
            w = c[m] / s
            v = v + w * ((1 - t) * targets[m] + t * targets[m + assets.SUFFIX_B])
        return v

    np.testing.assert_allclose(page(0.0), a.pose(contractions=c)[vertex_of], atol=2e-5)
    np.testing.assert_allclose(page(1.0), b.pose(contractions=c)[vertex_of], atol=2e-5)
    # Between, the blended muscle fields stay within a small fraction of the head's height
    # of facers.morph's pose on the interpolated rig.
    height = float(np.ptp(a.vertices[:, 1]))
    mid = facers.morph(a, b, 0.5).pose(contractions=c)[vertex_of]
    err = np.linalg.norm(page(0.5) - mid, axis=1).max()
    assert err < 0.005 * height, err


def test_camera_spec_round_trip(faces: tuple[facers.Face, facers.Face]) -> None:
    for projection in ("orthographic", "perspective"):
        cam, target = assets.view_camera(faces[0], "three_quarter", (300, 400), projection)
        back = assets.camera_from_spec(assets.camera_spec(cam, target))
        pts = faces[0].vertices[::500]
        np.testing.assert_allclose(back.project(pts), cam.project(pts), atol=1e-9)
        assert back.size == (300, 400)
    with pytest.raises(facers.InputError, match="camera"):
        assets.camera_from_spec({"rotation": 1})


def test_files_serve_tokens_never_paths(tmp_path: Path) -> None:
    files = session.Files(tmp_path / "s")
    (tmp_path / "s").mkdir()
    url = files.write(b"hello", "../../etc/passwd", download=True)
    token, name = url.split("/")[-2:]
    assert name == "passwd" and "/" not in name
    served = files.lookup(token, name)
    assert served is not None and served.path.read_bytes() == b"hello"
    assert served.path.parent == (tmp_path / "s").resolve()
    assert files.lookup(token, "other") is None
    assert files.lookup("nope", name) is None
    outside = tmp_path / "outside.txt"
    outside.write_text("x")
    with pytest.raises(facers.FacersIOError, match="not a file of this session"):
        files.add(outside)
    assert session.safe_name("..") == "file" and session.safe_name("a b/c.d") == "c.d"


def test_uploads_are_checked(faces: tuple[facers.Face, facers.Face], tmp_path: Path) -> None:
    with pytest.raises(facers.FacersIOError, match=r"^bad\.face: not a facers face file") as err:
        session.read_face_upload(b"not a face", "bad.face", tmp_path)
    assert str(tmp_path) not in str(err.value)
    with pytest.raises(session.UploadError, match="empty"):
        session.read_face_upload(b"", "x.face", tmp_path)
    big = b"0" * (session.LIMITS["keypoints"] + 1)
    entry = session.Entry.from_face("a", faces[0])
    with pytest.raises(session.UploadError, match="at most 1 MB"):
        session.read_keypoints_upload(big, "k.json", entry)
    with pytest.raises(facers.FacersError, match=r"photo\.png"):
        session.read_photo_upload(b"\x89PNG garbage", "photo.png", "front", tmp_path)
    with pytest.raises(session.UploadError, match="not valid JSON"):
        session.read_keypoints_upload(b"{", "k.json", entry)
    with pytest.raises(facers.InputError, match="unknown keypoint"):
        session.read_keypoints_upload(b'{"front": {"nose": [1, 2]}}', "k.json", entry)
    with pytest.raises(session.UploadError, match="outside the front photo"):
        session.read_keypoints_upload(b'{"front": {"chin": [1e6, 2]}}', "k.json", entry)
    # A saved keypoints JSON reads back to the points shown.
    data = json.dumps(entry.keypoints_json()).encode()
    user = session.read_keypoints_upload(data, "k.json", entry)
    shown = entry.keypoints()
    for view, points in user.items():
        for name, point in points.items():
            np.testing.assert_allclose(point, shown[view][name]["point"], atol=0.02)
    assert list(tmp_path.iterdir()) == []  # no scratch files left


def test_refit_runs_the_staged_fit_from_the_moved_keypoint(
    faces: tuple[facers.Face, facers.Face], tmp_path: Path
) -> None:
    loaded = facers.load(faces[0].save(tmp_path / "a.face"))
    s = session.Session()
    try:
        entry = s.add(session.Entry.from_face("a", loaded))
        assert entry.fitter is not None and not entry.fitter.made  # made on the first edit
        # the face was fitted with every keypoint given: those are the user's to start with
        assert entry.user["front"]["chin"] == entry.keypoints()["front"]["chin"]["point"]
        seen: list[str] = []
        s.on_change(seen.append)
        chin = entry.keypoints()["front"]["chin"]["point"]
        user = json.loads(json.dumps(entry.user))
        user["front"]["chin"] = [chin[0], chin[1] + 5.0]
        edit = entry.edit(user, [entry.user], [])
        meshes: list[facers.Face] = []
        face = s.refit(entry, edit, meshes.append)
        assert face is not None and entry.face is face and entry.version == 1 and seen == ["a"]
        # The mesh came first, untextured; then the textured face, on the same mesh.
        assert len(meshes) == 1 and meshes[0].texture is None and face.texture is not None
        np.testing.assert_array_equal(meshes[0].vertices, face.vertices)
        assert not np.array_equal(face.vertices, loaded.vertices)
        # Only what the chin affects ran again: the profiles' detections were kept.
        fit = entry.fitter.fit
        assert "detect_left" not in fit.timings or fit.stale() == []
        # The same face as a fresh fit of those photos with those keypoints.
        p = loaded.photos
        fresh = facers.customize(
            p["front"], p["left"], p["right"], keypoints=fit.keypoints,
            detector=fit.options.keypoints.detector,
        )  # fmt: skip
        np.testing.assert_array_equal(face.vertices, fresh.vertices)
        np.testing.assert_array_equal(face.texture, fresh.texture)
        assert entry.keypoints()["front"]["chin"] == {
            "point": [chin[0], chin[1] + 5.0],
            "source": "user",
            "rejected": False,
        }
        # The same keypoints again: kept, not fitted again.
        again = s.refit(entry, entry.edit(user, [], []), meshes.append)
        assert again is face and len(meshes) == 1
        # Every edit undone: the face as loaded, not a re-fit.
        back = s.refit(entry, entry.edit(entry.initial_user, [], [user]))
        assert back is loaded and entry.display == entry.initial[1]
        # An edit asked for while another was being fitted supersedes it.
        user["front"]["chin"] = [chin[0], chin[1] + 9.0]
        old = entry.edit(user, [], [])
        user["front"]["chin"] = [chin[0], chin[1] + 8.0]
        new = entry.edit(user, [], [])
        assert s.refit(entry, old, meshes.append) is None and len(meshes) == 1
        assert s.refit(entry, new) is not None
    finally:
        s.close()
    assert not s.root.exists()


def test_an_edit_kept_beside_an_older_fit_stays_shown(
    faces: tuple[facers.Face, facers.Face], tmp_path: Path
) -> None:
    """An undo served from the kept fits (no fit) while an older edit is being textured: the
    older fit, once done, is kept for later but not shown, and no listener hears of it."""
    import threading

    loaded = facers.load(faces[0].save(tmp_path / "a.face"))
    s = session.Session()
    try:
        entry = s.add(session.Entry.from_face("a", loaded))
        assert entry.fitter is not None
        textured, go = threading.Event(), threading.Event()
        fitter_face = entry.fitter.face

        def slow_face(user: Any) -> facers.Face:
            out = fitter_face(user)
            textured.set()
            assert go.wait(120)
            return out

        entry.fitter.face = slow_face  # type: ignore[method-assign]
        chin = entry.keypoints()["front"]["chin"]["point"]
        user = json.loads(json.dumps(entry.user))
        user["front"]["chin"] = [chin[0], chin[1] + 5.0]
        older = entry.edit(user, [entry.user], [])
        got: list[Any] = []
        worker = threading.Thread(target=lambda: got.append(s.refit(entry, older)))
        worker.start()
        assert textured.wait(300)
        seen: list[str] = []
        s.on_change(seen.append)
        undo = entry.edit(entry.initial_user, [], [user])
        assert s.refit(entry, undo) is loaded and entry.face is loaded and entry.version == 1
        go.set()
        worker.join(120)
        assert got == [None] and entry.face is loaded and entry.version == 1 and seen == ["a"]
        assert session._key(session.clean_points(user)) in entry.fits  # kept for a redo
    finally:
        s.close()


def test_generic_head_has_nothing_to_fit() -> None:
    s = session.Session()
    try:
        entry = s.add(session.Entry.from_face("generic", facers.load_generic()))
        assert not entry.editable and entry.keypoints() == {}
        with pytest.raises(facers.InputError, match="no photos to fit"):
            s.refit(entry, entry.edit({}, [], []))
    finally:
        s.close()


def _free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def test_command_line_checks(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "missing.face")]) == 2
    assert "missing.face: no such file" in capsys.readouterr().err
    assert main(["--front", "f.jpg", "--port", str(_free_port())]) == 2
    assert "give all three photos or none" in capsys.readouterr().err
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        assert main(["--port", str(port)]) == 2
    assert f"cannot listen on 127.0.0.1:{port}" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    assert "127.0.0.1" in capsys.readouterr().out
