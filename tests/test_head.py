"""The generic head: mesh properties, rig, anthropometry, the asset = the generator, loading."""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path
from typing import Any

import facers
import numpy as np
import pytest
from facers import head as head_mod
from facers import headgen
from facers.tables import REVERSED, TABLE1, muscle_rows
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

F = NDArray[np.float64]

SPEC_VIEWS = {
    "nose_wing": ("front",),
    "mouth": ("front",),
    "neck": ("front", "side"),
    "side_contour": ("side",),
    "front_contour": ("front",),
    "eye_L": ("front",),
    "eye_R": ("front",),
    "brow_L": ("front",),
    "brow_R": ("front",),
    "ear_L": ("side",),
    "ear_R": ("side",),
}


@pytest.fixture(scope="module")
def head() -> facers.Head:
    return facers.load_generic()


def _v(head: facers.Head) -> F:
    return head.vertices.astype(np.float64)


def _components(head: facers.Head) -> NDArray[np.int64]:
    t = head.triangles
    n = head.n_vertices
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    return label  # type: ignore[no-any-return]


def _height(head: facers.Head) -> float:
    return float(np.ptp(head.vertices[:, 1]))


def _point_triangle_distance(p: F, tri: F) -> F:
    """Distance from each point p (3,) to each triangle in tri (T, 3, 3) (Ericson's method)."""
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(1), (ac * ap).sum(1)
    bp = p - b
    d3, d4 = (ab * bp).sum(1), (ac * bp).sum(1)
    cp = p - c
    d5, d6 = (ab * cp).sum(1), (ac * cp).sum(1)
    va = d3 * d6 - d5 * d4
    vb = d5 * d2 - d1 * d6
    vc = d1 * d4 - d3 * d2
    denom = va + vb + vc
    with np.errstate(divide="ignore", invalid="ignore"):
        v = vb / denom
        w = vc / denom
        q = a + ab * v[:, None] + ac * w[:, None]  # interior
        # edges and vertices
        t_ab = np.clip(d1 / (d1 - d3), 0, 1)
        t_ac = np.clip(d2 / (d2 - d6), 0, 1)
        t_bc = np.clip((d4 - d3) / ((d4 - d3) + (d5 - d6)), 0, 1)
    cand = [q, a + ab * t_ab[:, None], a + ac * t_ac[:, None], b + (c - b) * t_bc[:, None]]
    inside = (va >= 0) & (vb >= 0) & (vc >= 0) & (denom > 0)
    dist = np.stack([np.linalg.norm(x - p, axis=1) for x in cand[1:]], 1).min(1)
    dist = np.where(inside, np.linalg.norm(cand[0] - p, axis=1), dist)
    return np.nan_to_num(dist, nan=np.inf)  # type: ignore[no-any-return]


def _surface_distance(head: facers.Head, points: F) -> F:
    v = _v(head)
    tri = v[head.triangles]
    tree = cKDTree(tri.mean(1))
    out = []
    for p in points:
        _, near = tree.query(p, k=min(200, len(tri)))
        out.append(_point_triangle_distance(p, tri[near]).min())
    return np.array(out)


# --- mesh -----------------------------------------------------------------------------------


def test_mesh_size_and_dtypes(head: facers.Head) -> None:
    assert 5000 <= head.n_vertices <= 30000
    assert head.vertices.dtype == np.float32 and head.vertices.shape[1] == 3
    assert head.triangles.dtype == np.int64 and head.triangles.shape[1] == 3
    assert head.triangles.min() >= 0 and head.triangles.max() < head.n_vertices
    assert np.isfinite(head.vertices).all()
    assert set(np.unique(head.triangles)) == set(range(head.n_vertices))  # no stray vertices


def test_no_degenerate_triangles(head: facers.Head) -> None:
    v = _v(head)
    t = head.triangles
    assert (t[:, 0] != t[:, 1]).all() and (t[:, 1] != t[:, 2]).all() and (t[:, 0] != t[:, 2]).all()
    area = 0.5 * np.linalg.norm(np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]]), axis=1)
    assert area.min() > 1e-8 * _height(head) ** 2


def test_edges_manifold_and_consistently_wound(head: facers.Head) -> None:
    t = head.triangles
    directed = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    _, counts = np.unique(np.sort(directed, axis=1), axis=0, return_counts=True)
    assert counts.max() <= 2
    # every component is closed: each edge shared by exactly two triangles
    assert counts.min() == 2
    # consistent winding: no directed edge appears twice (neighbours traverse it oppositely)
    _, dcounts = np.unique(directed, axis=0, return_counts=True)
    assert dcounts.max() == 1


def test_components_face_outwards(head: facers.Head) -> None:
    """Skin (with its mouth pocket), two eyeballs, two ears; each with positive volume."""
    label = _components(head)
    assert label.max() + 1 == 5
    v = _v(head)
    t = head.triangles
    p = v[t]
    vol = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2])) / 6.0
    per = np.bincount(label[t[:, 0]], weights=vol)
    assert (per > 0).all()
    skin = label[head.landmarks["nose_tip"]]
    assert per[skin] == per.max() and per[skin] > 0.5  # the head's solid, ~1 unit³
    # outward normals where we know which way is out
    n = np.cross(p[:, 1] - p[:, 0], p[:, 2] - p[:, 0])
    for name, axis in (("nose_tip", 2), ("head_top", 1), ("back_of_head", 2)):
        i = head.landmarks[name]
        around = np.flatnonzero((t == i).any(axis=1))
        s = n[around].sum(0)
        sign = -1.0 if name == "back_of_head" else 1.0
        assert sign * s[axis] > 0.5 * np.linalg.norm(s), name


def test_symmetric_about_the_midplane(head: facers.Head) -> None:
    v = _v(head)
    d, _ = cKDTree(v).query(v * [-1.0, 1.0, 1.0])
    assert d.max() <= 1e-4 * _height(head)


# --- rig ------------------------------------------------------------------------------------


def test_feature_lines(head: facers.Head) -> None:
    assert set(head.feature_lines) == set(SPEC_VIEWS)
    for name, line in head.feature_lines.items():
        assert head.feature_line_views[name] == SPEC_VIEWS[name], name
        assert len(line) >= 8, name
        assert head.feature_line_closed[name] == (
            name in {"mouth", "eye_L", "eye_R", "ear_L", "ear_R"}
        )
    # left and right lines are mirror images, on their own sides
    v = _v(head)
    for base in ("eye", "brow", "ear"):
        left, right = v[head.feature_lines[f"{base}_L"]], v[head.feature_lines[f"{base}_R"]]
        assert (left[:, 0] > 0).all() and (right[:, 0] < 0).all()
        np.testing.assert_allclose(left * [-1, 1, 1], right, atol=1e-5)
    # the profile runs along the midline, the frontal silhouette around the widest points
    assert np.abs(v[head.feature_lines["side_contour"], 0]).max() < 1e-6
    fc = v[head.feature_lines["front_contour"]]
    assert np.isclose(np.abs(fc[:, 0]).max(), np.abs(v[:, 0][_components(head) == 0]).max())


def test_feature_lines_connected(head: facers.Head) -> None:
    v = head.vertices
    n = head.n_vertices
    edges = head_mod._edge_set(head.triangles, n)
    for name, line in head.feature_lines.items():
        # raises RigError if not connected
        head_mod._check_connected(name, line, head.feature_line_closed[name], v, edges,
                                  head_mod.LINE_GAP * _height(head))  # fmt: skip
        a = np.concatenate([line, line[:1]]) if head.feature_line_closed[name] else line
        shared = [min(i, j) * n + max(i, j) in edges for i, j in itertools.pairwise(a)]
        # all but the step between the lips share mesh edges
        assert sum(not s for s in shared) <= (1 if name == "side_contour" else 0), name


def test_landmarks(head: facers.Head) -> None:
    assert set(head.landmarks) == set(head_mod.LANDMARK_NAMES)
    lm = {k: head.landmark(k).astype(np.float64) for k in head.landmarks}
    for k, p in lm.items():
        if k.endswith("_L"):
            assert p[0] > 0.05, k
            np.testing.assert_allclose(lm[k[:-1] + "R"], p * [-1, 1, 1], atol=1e-5)
    np.testing.assert_allclose(lm["mouth_corner_L"], (0.20, -0.18, 0.60), atol=0.03)
    for side in "LR":
        assert 0.35 <= lm[f"brow_inner_{side}"][1] <= 0.47
        assert 0.35 <= lm[f"brow_outer_{side}"][1] <= 0.47
    # lips: upper above lower, a hair apart; the jaw opens them
    assert 0 < lm["upper_lip_mid"][1] - lm["lower_lip_mid"][1] < 0.01
    assert lm["nose_tip"][2] == pytest.approx(_v(head)[:, 2].max(), abs=1e-3)
    assert lm["head_top"][1] == pytest.approx(_v(head)[:, 1].max(), abs=1e-3)
    assert lm["back_of_head"][2] == pytest.approx(_v(head)[:, 2].min(), abs=0.02)


def test_proportions(head: facers.Head) -> None:
    """Published anthropometry (Farkas): facial thirds, eye fissure ≈ intercanthal width, mouth
    ≈ interpupillary width, ears between brow and nose base, a realistic nose projection."""
    lm = {k: head.landmark(k).astype(np.float64) for k in head.landmarks}
    brow_y = (lm["brow_inner_L"][1] + lm["brow_outer_L"][1]) / 2
    middle = brow_y - lm["subnasale"][1]
    lower = lm["subnasale"][1] - lm["chin"][1]
    assert 0.85 <= middle / lower <= 1.18
    eye_w = lm["eye_outer_L"][0] - lm["eye_inner_L"][0]
    gap = lm["eye_inner_L"][0] - lm["eye_inner_R"][0]
    assert 0.8 <= eye_w / gap <= 1.25
    pupils = (lm["eye_outer_L"][0] + lm["eye_inner_L"][0]) / 2 * 2
    mouth = lm["mouth_corner_L"][0] - lm["mouth_corner_R"][0]
    assert 0.8 <= mouth / pupils <= 1.1
    assert lm["ear_top_L"][1] <= brow_y + 0.03
    assert lm["ear_bottom_L"][1] >= lm["subnasale"][1] - 0.05
    assert 0.12 <= lm["nose_tip"][2] - lm["subnasale"][2] <= 0.25
    width = np.ptp(head.vertices[:, 0])
    assert 1.0 <= width <= 1.3  # face ~1 unit, the ears stick out a little
    assert 1.4 <= lm["head_top"][1] - lm["chin"][1] <= 1.75  # vertex–menton ≈ 1.6 face widths


def test_muscles_are_table1_verbatim(head: facers.Head) -> None:
    rows = muscle_rows()
    assert len(head.muscles) == 18
    assert [m.name for m in head.muscles] == [r.name for r in rows]
    for m, r in zip(head.muscles, rows, strict=True):
        assert (m.skin, m.bone, m.rs, m.rf, m.zone_deg, m.k) == (
            r.skin,
            r.bone,
            r.rs,
            r.rf,
            r.zone_deg,
            r.k,
        )
    # the _R muscles are the table as printed (negative x), muscle 8 read reversed (tables.py)
    for m, r in zip([m for m in head.muscles if m.name.endswith("_R")], TABLE1, strict=True):
        ends = (r.bone, r.skin) if r.name in REVERSED else (r.skin, r.bone)
        assert (m.skin, m.bone) == ends


def test_muscle_ends_on_the_skin(head: facers.Head) -> None:
    ends = np.array([p for m in head.muscles for p in (m.skin, m.bone)], dtype=np.float64)
    assert _surface_distance(head, ends).max() <= 0.02
    v = _v(head)
    for m in head.muscle_specs:
        assert np.linalg.norm(v[m.skin_vertex] - m.skin) <= 0.02, m.name
        assert np.linalg.norm(v[m.bone_vertex] - m.bone) <= 0.02, m.name


def test_jaw(head: facers.Head) -> None:
    w = head.jaw.weights.astype(np.float64)
    v = _v(head)
    assert w.shape == (head.n_vertices,) and w.min() >= 0.0 and w.max() <= 1.0
    assert (w[v[:, 1] > -0.10] == 0).all()  # nose, eyes and everything above: still
    lm = head.landmarks
    assert w[lm["upper_lip_mid"]] == 0.0
    assert w[lm["lower_lip_mid"]] == 1.0 and w[lm["chin"]] > 0.75
    assert w[lm["mouth_corner_L"]] < 0.5  # the opening tapers to the corners
    pivot = head.jaw.pivot
    assert -0.1 <= pivot[1] <= 0.2 and -0.1 <= pivot[2] <= 0.2 and pivot[0] == 0.0
    # smooth: over every edge of the skin the weight changes by a bounded step
    t = head.triangles
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    assert np.abs(w[e[:, 0]] - w[e[:, 1]]).max() < 0.4


def test_jaw_opens_without_flipping(head: facers.Head) -> None:
    """Rotating the jaw region by 10° (eq. 8, each vertex by w·θ about the pivot) opens the
    mouth and flips no triangle (the lower lip's edge near the corners folds from about 13°)."""
    v = _v(head)
    w = head.jaw.weights.astype(np.float64)
    theta = np.radians(10.0) * w  # opening: the chin swings down and back
    q = v - head.jaw.pivot
    out = v.copy()
    out[:, 1] = head.jaw.pivot[1] + q[:, 1] * np.cos(theta) - q[:, 2] * np.sin(theta)
    out[:, 2] = head.jaw.pivot[2] + q[:, 1] * np.sin(theta) + q[:, 2] * np.cos(theta)
    t = head.triangles
    n0 = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])
    n1 = np.cross(out[t[:, 1]] - out[t[:, 0]], out[t[:, 2]] - out[t[:, 0]])
    assert ((n0 * n1).sum(1) > 0).all()
    lm = head.landmarks
    gap = out[lm["upper_lip_mid"], 1] - out[lm["lower_lip_mid"], 1]
    assert gap > 0.03 * _height(head)
    np.testing.assert_allclose(out[w == 0], v[w == 0], atol=1e-9)  # the upper face stays


# --- the asset is what the generator makes -------------------------------------------------


@pytest.mark.slow
def test_asset_equals_generator(head: facers.Head) -> None:
    gen = headgen.generate()
    np.testing.assert_allclose(gen.vertices, head.vertices, atol=2e-6)
    np.testing.assert_array_equal(gen.triangles, head.triangles)
    doc = headgen.rig_document(gen)
    packaged = json.loads(
        (Path(head_mod.__file__).parent / "data" / head_mod.GENERIC_RIG).read_text("utf-8")
    )
    w = np.asarray(packaged["jaw"]["weights"])
    np.testing.assert_allclose(np.asarray(doc["jaw"]["weights"]), w, atol=1e-6)
    doc["jaw"]["weights"] = packaged["jaw"]["weights"] = None
    assert doc == packaged


def test_load_generic_is_cached(head: facers.Head) -> None:
    assert facers.load_generic() is head


# --- user heads and bad rigs ----------------------------------------------------------------


@pytest.fixture()
def files(tmp_path: Path) -> tuple[Path, Path, dict[str, Any]]:
    data = Path(head_mod.__file__).parent / "data"
    obj = tmp_path / "head.obj"
    obj.write_text((data / head_mod.GENERIC_OBJ).read_text("utf-8"), "utf-8")
    rig = json.loads((data / head_mod.GENERIC_RIG).read_text("utf-8"))
    return obj, tmp_path / "head.rig.json", rig


def _write(path: Path, rig: dict[str, Any]) -> Path:
    path.write_text(json.dumps(rig), "utf-8")
    return path


def test_load_head_round_trip(files: tuple[Path, Path, dict[str, Any]], head: facers.Head) -> None:
    obj, rig_path, rig = files
    user = facers.load_head(obj, _write(rig_path, rig))
    np.testing.assert_array_equal(user.vertices, head.vertices)
    assert user.landmarks == head.landmarks
    assert user.muscles == head.muscles


def _break(rig: dict[str, Any], how: str) -> str:
    """Damage the rig one way; return a fragment the error message must contain."""
    if how == "missing_key":
        del rig["landmarks"]
        return "missing key 'landmarks'"
    if how == "missing_line":
        del rig["feature_lines"]["eye_L"]
        return "missing eye_L"
    if how == "missing_landmark":
        del rig["landmarks"]["chin"]
        return "missing chin"
    if how == "wrong_type":
        rig["feature_lines"]["mouth"]["closed"] = "yes"
        return "mouth.closed"
    if how == "bad_view":
        rig["feature_lines"]["mouth"]["views"] = ["top"]
        return "mouth.views"
    if how == "index_range":
        rig["landmarks"]["nose_tip"] = rig["vertex_count"] + 5
        return "out of range"
    if how == "line_index_range":
        rig["feature_lines"]["brow_L"]["vertices"][3] = -1
        return "out of range"
    if how == "not_connected":
        line = rig["feature_lines"]["brow_L"]["vertices"]
        del line[len(line) // 2 : len(line) // 2 + 4]
        return "not connected"
    if how == "weights_range":
        rig["jaw"]["weights"][7] = 1.5
        return "outside [0, 1]"
    if how == "weights_nan":
        rig["jaw"]["weights"][7] = float("nan")
        return "outside [0, 1]"
    if how == "weights_count":
        rig["jaw"]["weights"].pop()
        return "entries but the mesh has"
    if how == "vertex_count":
        rig["vertex_count"] += 1
        return "vertex_count"
    if how == "unknown_muscle":
        rig["muscles"][0]["name"] = "Buccinator_L"
        return "unknown muscle 'Buccinator_L'"
    if how == "missing_muscle":
        rig["muscles"].pop()
        return "missing Secondary_Frontalis_L"
    if how == "muscle_number":
        rig["muscles"][0]["rf"] = "far"
        return "rf"
    if how == "version":
        rig["version"] = 99
        return "unsupported rig version"
    raise AssertionError(how)


@pytest.mark.parametrize(
    "how",
    ["missing_key", "missing_line", "missing_landmark", "wrong_type", "bad_view", "index_range",
     "line_index_range", "not_connected", "weights_range", "weights_nan", "weights_count",
     "vertex_count", "unknown_muscle", "missing_muscle", "muscle_number", "version"],
)  # fmt: skip
def test_invalid_rig_rejected(files: tuple[Path, Path, dict[str, Any]], how: str) -> None:
    obj, rig_path, rig = files
    fragment = _break(rig, how)
    with pytest.raises(facers.RigError) as info:
        facers.load_head(obj, _write(rig_path, rig))
    assert fragment in str(info.value)
    assert isinstance(info.value, facers.FacersError) and isinstance(info.value, ValueError)


def test_unreadable_files(files: tuple[Path, Path, dict[str, Any]], tmp_path: Path) -> None:
    obj, rig_path, rig = files
    _write(rig_path, rig)
    with pytest.raises(facers.FacersIOError, match="cannot read OBJ"):
        facers.load_head(tmp_path / "nope.obj", rig_path)
    with pytest.raises(facers.FacersIOError, match="cannot read rig"):
        facers.load_head(obj, tmp_path / "nope.json")
    rig_path.write_text("{not json", "utf-8")
    with pytest.raises(facers.FacersIOError, match="not a JSON document"):
        facers.load_head(obj, rig_path)
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "utf-8")
    with pytest.raises(facers.FacersIOError, match="out of range"):
        facers.load_head(bad, rig_path)


def test_read_obj_forms(tmp_path: Path) -> None:
    p = tmp_path / "quad.obj"
    p.write_text(
        "# a quad\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nvn 0 0 1\nvt 0 0\n"
        "f 1/1/1 2/1/1 3/1/1 4/1/1\nf -4//1 -2//1 -1//1\n",
        "utf-8",
    )
    v, t = head_mod.read_obj(p)
    assert v.shape == (4, 3) and v.dtype == np.float32
    np.testing.assert_array_equal(t, [[0, 1, 2], [0, 2, 3], [0, 2, 3]])


def test_read_obj_fast_path_equals_the_general_reader(tmp_path: Path) -> None:
    """Simple files (as facers writes them) are parsed by numpy; the result is the record
    reader's, and anything else (slashes, negative indices, other records) goes to the latter."""
    obj = Path(head_mod.__file__).parent / "data" / head_mod.GENERIC_OBJ
    text = obj.read_text("utf-8")
    fast = head_mod._read_simple_obj(text)
    assert fast is not None
    slow = head_mod._read_any_obj(text, obj)
    np.testing.assert_array_equal(fast[0], slow[0])
    np.testing.assert_array_equal(fast[1], slow[1])
    assert head_mod._read_simple_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 -1\n") is None
    assert head_mod._read_simple_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1/1 2/2 3/3\n") is None
    assert head_mod._read_simple_obj("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nf 1 2 3\n") is None
    # out of range stays the general reader's error
    bad = tmp_path / "bad.obj"
    bad.write_text("v 0 0 0\nv 1 0 0\nf 1 2 3\n", "utf-8")
    with pytest.raises(facers.FacersIOError, match="out of range"):
        head_mod.read_obj(bad)


@pytest.mark.parametrize(
    "text",
    [
        "# c\n#d\nv 0 0 0\nv 1 -2.5e-3 0\nv 0 1 0\nf 1 2 3\n",  # facers' layout: the blocks
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3",  # no final newline
        "v 0 0 0\nv 1 0 0\n# mid\nv 0 1 0\nf 1 2 3\n",  # a comment between: line by line
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n\n",  # a blank line
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nv 0 0 1\nf 1 2 4\n",  # records interleaved
        "v 0 0 0\r\nv 1 0 0\r\nv 0 1 0\r\nf 1 2 3\r\n",  # CRLF
        "v 1..2 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",  # not a number: the general reader's error
        "v 1_0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        "v 0 0 0 v\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 4\n",  # out of range
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3 1\n",
        "v 0 0 inf\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    ],
)
def test_read_obj_blocks_as_the_record_reader(tmp_path: Path, text: str) -> None:
    """Every layout reads as the general record reader reads it (or fails as it does): the
    block reader takes facers' own layout, the line readers the rest."""
    p = tmp_path / "m.obj"
    p.write_bytes(text.encode())
    try:
        want = head_mod._read_any_obj(p.read_text("utf-8"), p)
    except facers.FacersIOError as exc:
        with pytest.raises(facers.FacersIOError, match=re.escape(str(exc))):
            head_mod.read_obj(p)
        return
    got = head_mod.read_obj(p)
    np.testing.assert_array_equal(got[0], want[0])
    np.testing.assert_array_equal(got[1], want[1])
    assert got[0].dtype == np.float32 and got[1].dtype == np.int64
    blocks = head_mod._read_obj_blocks(text)
    assert (blocks is not None) == (text.startswith("# c") or text.endswith("3"))


def test_generic_obj_read_by_blocks() -> None:
    obj = Path(head_mod.__file__).parent / "data" / head_mod.GENERIC_OBJ
    text = obj.read_text("utf-8")
    blocks = head_mod._read_obj_blocks(text)
    assert blocks is not None
    slow = head_mod._read_any_obj(text, obj)
    np.testing.assert_array_equal(blocks[0], slow[0])
    np.testing.assert_array_equal(blocks[1], slow[1])


def test_check_connected_reports_the_first_bad_step() -> None:
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [5, 5, 0]], np.float32)
    t = np.array([[0, 1, 2], [1, 1, 3]], np.int64)  # a degenerate triangle: an edge (1, 1)
    edges = head_mod._edge_set(t, 4)
    head_mod._check_connected("l", np.array([0, 1, 2]), True, v, edges, 0.5)
    with pytest.raises(facers.RigError, match="vertex 1 repeats at positions 1, 2"):
        head_mod._check_connected("l", np.array([0, 1, 1, 3]), False, v, edges, 0.5)
    with pytest.raises(facers.RigError, match=r"vertices 2 and 3 \(positions 2 and 3\)"):
        head_mod._check_connected("l", np.array([0, 1, 2, 3, 3]), False, v, edges, 0.5)
    head_mod._check_connected("l", np.array([0, 2, 3]), False, v, edges, 8.0)  # within the gap
