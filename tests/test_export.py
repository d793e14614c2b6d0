"""OBJ and glTF export: files reload with the same mesh, morph targets, presets and jaw skin, and
a failed write leaves nothing behind."""

from __future__ import annotations

import os
from pathlib import Path

import facers
import numpy as np
import pygltflib
import pytest
import trimesh
from facers.export import GlbRig, export_mesh, vertex_normals


def octahedron() -> tuple[np.ndarray, np.ndarray]:
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], np.float32)
    t = np.array(
        [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    )
    return v, t


def accessor_array(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    blob = gltf.binary_blob()
    dtype = {pygltflib.FLOAT: np.float32, pygltflib.UNSIGNED_INT: np.uint32,
             pygltflib.UNSIGNED_BYTE: np.uint8}[acc.componentType]  # fmt: skip
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT4": 16}[acc.type]
    start = view.byteOffset + (acc.byteOffset or 0)
    data = np.frombuffer(blob, dtype, acc.count * width, start)
    return data.reshape(acc.count, width)


def test_vertex_normals_point_outwards() -> None:
    v, t = octahedron()
    n = vertex_normals(v, t)
    np.testing.assert_allclose(n, v, atol=1e-6)


def test_obj_round_trip_with_texture(tmp_path: Path) -> None:
    v, t = octahedron()
    uv = (v[:, :2] + 1) / 2
    tex = np.zeros((8, 8, 3), np.uint8)
    tex[:, :, 0] = 200
    path = export_mesh(tmp_path / "m.obj", v, t, uv=uv, texture=tex)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.mtl", "m.obj", "m.png"]
    mesh = trimesh.load(path, process=False)
    np.testing.assert_allclose(mesh.vertices, v, atol=1e-6)
    np.testing.assert_array_equal(mesh.faces, t)
    # OBJ puts the texture origin bottom-left; facers (like glTF) top-left.
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith("vt ")]
    first = np.array(lines[0].split()[1:], float)
    np.testing.assert_allclose(first, [uv[0, 0], 1 - uv[0, 1]], atol=1e-6)


def seamed_octahedron() -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The octahedron unwrapped by azimuth, with a seam along the x < 0 meridian: the two
    triangles on its y > 0 side use a per-corner copy of vertex 1 at u = 1 instead of 0."""
    v, t = octahedron()
    az = np.arctan2(v[:, 1], v[:, 0])  # 0 at +x, ±π at −x
    uv = np.stack([(az + np.pi) / (2 * np.pi), (1 - v[:, 2]) / 2], axis=1)
    uv[1, 0] = 0.0  # vertex 1 (−x): u = 0 for triangles below the x axis
    table = np.concatenate([uv, [[1.0, uv[1, 1]]]])  # row 6: vertex 1 at u = 1
    upper = (v[t, 1].mean(axis=1) > 0)[:, None]
    uv_t = np.where(upper & (t == 1), 6, t)
    return v, t, table.astype(np.float32), uv_t


def test_per_corner_uv_obj_and_glb(tmp_path: Path) -> None:
    v, t, table, uv_t = seamed_octahedron()
    tex = np.full((8, 8, 3), 90, np.uint8)
    rig = GlbRig(targets={"up": np.tile([0.0, 0.1, 0.0], (6, 1))}, jaw_pivot=[0, 0, 0],
                 jaw_weights=np.linspace(0, 1, 6))  # fmt: skip
    obj = export_mesh(tmp_path / "s.obj", v, t, uv=table, uv_triangles=uv_t, texture=tex)
    text = obj.read_text().splitlines()
    assert sum(ln.startswith("vt ") for ln in text) == len(table)
    assert sum(ln.startswith("v ") for ln in text) == len(v)
    faces = [ln.split()[1:] for ln in text if ln.startswith("f ")]
    assert len(faces) == len(t)
    got_v = np.array([[int(c.split("/")[0]) - 1 for c in f] for f in faces])
    got_vt = np.array([[int(c.split("/")[1]) - 1 for c in f] for f in faces])
    np.testing.assert_array_equal(got_v, t)
    np.testing.assert_array_equal(got_vt, uv_t)

    gltf = pygltflib.GLTF2.load(str(export_mesh(
        tmp_path / "s.glb", v, t, uv=table, uv_triangles=uv_t, texture=tex, rig=rig
    )))  # fmt: skip
    prim = gltf.meshes[0].primitives[0]
    pos = accessor_array(gltf, prim.attributes.POSITION)
    uv = accessor_array(gltf, prim.attributes.TEXCOORD_0)
    idx = accessor_array(gltf, prim.indices).reshape(-1, 3)
    assert len(pos) == len(v) + 1  # vertex 1 is split in two
    # every corner keeps its position and its own uv row
    np.testing.assert_allclose(pos[idx], v[t], atol=1e-6)
    np.testing.assert_allclose(uv[idx], table[uv_t], atol=1e-6)
    # without the copy a triangle at the seam would span u = 0 … 0.75; with it a quarter turn,
    # or half at the poles (u = 0.5 there)
    span = uv[idx, 0].max(axis=1) - uv[idx, 0].min(axis=1)
    assert span.max() <= 0.5 + 1e-6
    # the copies carry the vertex's morph deltas and skin weights
    delta = accessor_array(gltf, prim.targets[0]["POSITION"])
    np.testing.assert_allclose(delta, np.tile([0.0, 0.1, 0.0], (len(pos), 1)), atol=1e-6)
    weights = accessor_array(gltf, prim.attributes.WEIGHTS_0)
    copies = np.flatnonzero(np.all(np.abs(pos - v[1]) < 1e-6, axis=1))
    assert len(copies) == 2
    np.testing.assert_allclose(weights[copies, 1], np.linspace(0, 1, 6)[1], atol=1e-6)


def test_glb_carries_targets_presets_and_jaw(tmp_path: Path) -> None:
    v, t = octahedron()
    rng = np.random.default_rng(0)
    targets = {"a": rng.normal(size=(6, 3)) * 0.1, "b": rng.normal(size=(6, 3)) * 0.1}
    weights = np.array([0, 0.25, 0.5, 1, 1, 0])
    rig = GlbRig(
        targets=targets,
        presets={"p": ([0.5, 2.0], 10.0)},
        jaw_pivot=[0.0, 0.2, -0.1],
        jaw_weights=weights,
        extras={"note": "test"},
    )
    path = export_mesh(tmp_path / "m.glb", v, t, rig=rig)
    gltf = pygltflib.GLTF2.load(str(path))
    prim = gltf.meshes[0].primitives[0]
    assert gltf.meshes[0].extras["targetNames"] == ["a", "b"]
    pos = accessor_array(gltf, prim.attributes.POSITION)
    np.testing.assert_allclose(pos, v)
    # Evaluating the morph targets at the preset's weights reproduces the displacement.
    deltas = [accessor_array(gltf, tg["POSITION"]) for tg in prim.targets]
    posed = pos + 0.5 * deltas[0] + 2.0 * deltas[1]
    np.testing.assert_allclose(posed, v + 0.5 * targets["a"] + 2.0 * targets["b"], atol=1e-6)
    # Two-joint skin: head weight 1 - w, jaw weight w.
    skin_w = accessor_array(gltf, prim.attributes.WEIGHTS_0)
    np.testing.assert_allclose(skin_w[:, 1], weights, atol=1e-7)
    np.testing.assert_allclose(skin_w.sum(axis=1), 1.0, atol=1e-7)
    jaw = gltf.nodes[gltf.skins[0].joints[1]]
    np.testing.assert_allclose(jaw.translation, [0.0, 0.2, -0.1], atol=1e-7)
    assert [a.name for a in gltf.animations] == ["p"]
    assert gltf.extras["facers"]["presets"]["p"]["jaw_deg"] == 10.0
    assert gltf.extras["facers"]["note"] == "test"
    assert len(trimesh.load(path).geometry) == 1


def test_bad_paths_and_formats_leave_nothing(tmp_path: Path) -> None:
    v, t = octahedron()
    with pytest.raises(facers.FacersIOError, match="unknown mesh format"):
        export_mesh(tmp_path / "m.stl", v, t)
    with pytest.raises(facers.FacersIOError, match="does not exist"):
        export_mesh(tmp_path / "missing" / "m.obj", v, t)
    with pytest.raises(facers.InputError, match="needs per-vertex uv"):
        export_mesh(tmp_path / "m.obj", v, t, texture=np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(facers.ShapeError, match="weights"):
        export_mesh(
            tmp_path / "m.glb", v, t, rig=GlbRig(targets={"a": v}, presets={"p": ([1, 2], 0)})
        )
    assert os.listdir(tmp_path) == []


def test_directory_as_output_is_reported(tmp_path: Path) -> None:
    v, t = octahedron()
    (tmp_path / "m.obj").mkdir()
    with pytest.raises(facers.FacersIOError, match="is a directory"):
        export_mesh(tmp_path / "m.obj", v, t)


def test_outputs_get_the_usual_permissions(tmp_path: Path) -> None:
    v, t = octahedron()
    path = export_mesh(tmp_path / "m.obj", v, t)
    mask = os.umask(0)
    os.umask(mask)
    assert path.stat().st_mode & 0o777 == 0o666 & ~mask
