"""Posing the generic head: the presets move the named vertices the way SPEC §3 and Fig. 11 say,
the jaw opens cleanly, and the .glb plays the same expressions."""

from __future__ import annotations

from pathlib import Path

import facers
import numpy as np
import pygltflib
import pytest
from facers.expressions import DEFAULT_RULE, GAIN, PRESETS
from facers.muscles import RIG_MIDLINE


@pytest.fixture(scope="module")
def head() -> facers.Head:
    return facers.load_generic()


def height(head: facers.Head) -> float:
    """Top of head to chin: the unit the magnitudes below are stated in (stricter than the
    hairline-to-chin face height)."""
    v = head.vertices
    return float(v[head.landmarks["head_top"], 1] - v[head.landmarks["chin"], 1])


def face_height(head: facers.Head) -> float:
    """Brows to chin (about nasion–menton, the anthropometric face height)."""
    v, lm = head.vertices, head.landmarks
    brows = (v[lm["brow_inner_L"], 1] + v[lm["brow_inner_R"], 1]) / 2
    return float(brows - v[lm["chin"], 1])


def moved(head: facers.Head, posed: np.ndarray, name: str) -> np.ndarray:
    i = head.landmarks[name]
    return (posed[i] - head.vertices[i]).astype(np.float64)


def test_neutral_pose_is_the_mesh(head: facers.Head) -> None:
    np.testing.assert_array_equal(head.pose(), head.vertices)
    np.testing.assert_array_equal(head.pose("happy", intensity=0.0), head.vertices)


def test_happy_lifts_the_mouth_corners_up_and_out(head: facers.Head) -> None:
    posed = head.pose("happy")
    for side, out in (("L", 1.0), ("R", -1.0)):
        d = moved(head, posed, f"mouth_corner_{side}")
        assert d[1] >= 0.02 * face_height(head), d
        assert d[0] * out >= 0.02 * face_height(head), d
        assert d[1] >= 0.02 * height(head), d  # also against the whole head's height


def test_surprise_raises_the_brows_and_opens_the_mouth(head: facers.Head) -> None:
    posed = head.pose("surprise")
    rises = [moved(head, posed, f"brow_{end}_{s}")[1] for end in ("inner", "outer") for s in "LR"]
    assert min(rises) > 0
    # 1.9 % (2.2 % before the muscles were split at the midline: the right Frontalis_Inner no
    # longer lifts the left brow across it, and the other way round)
    assert np.mean(rises) >= 0.018 * height(head)
    v = head.vertices
    gap0 = v[head.landmarks["upper_lip_mid"], 1] - v[head.landmarks["lower_lip_mid"], 1]
    gap = posed[head.landmarks["upper_lip_mid"], 1] - posed[head.landmarks["lower_lip_mid"], 1]
    assert gap - gap0 >= 0.03 * height(head)


def test_sad_raises_the_inner_brows_and_lowers_the_mouth_corners(head: facers.Head) -> None:
    posed = head.pose("sad")
    for s in "LR":
        assert moved(head, posed, f"brow_inner_{s}")[1] > 0.01 * height(head)
        assert moved(head, posed, f"mouth_corner_{s}")[1] < 0


def test_fear_raises_the_brows_and_opens_the_mouth_a_little(head: facers.Head) -> None:
    posed = head.pose("fear")
    for s in "LR":
        assert moved(head, posed, f"brow_inner_{s}")[1] > 0
    lower = moved(head, posed, "lower_lip_mid")[1]
    assert -0.06 * height(head) < lower < -0.005 * height(head)


def test_disgust_raises_the_upper_lip(head: facers.Head) -> None:
    assert moved(head, head.pose("disgust"), "upper_lip_mid")[1] > 0.005 * height(head)


def test_angry_frowns(head: facers.Head) -> None:
    """Lateral_Corigator pulls the forehead's midline down towards the brows (measured 2.8 % of
    the head height at y = 0.5). Table 2's angry has no muscle that pulls the inner brows
    together: they moved 0.0006 towards each other only while the right muscles acted on the
    left brow across the midline; split there, they move 0.0027 apart."""
    posed = head.pose("angry")
    v = head.vertices
    midline = np.flatnonzero((np.abs(v[:, 0]) < 1e-6) & (v[:, 2] > 0.5))
    i = midline[np.argmin(np.abs(v[midline, 1] - 0.5))]
    assert posed[i, 1] - v[i, 1] < -0.02 * height(head)
    left, right = moved(head, posed, "brow_inner_L"), moved(head, posed, "brow_inner_R")
    assert abs(left[0]) < 0.003 * height(head) and left[0] == pytest.approx(-right[0], abs=1e-6)


def test_poses_are_symmetric(head: facers.Head) -> None:
    for preset in PRESETS:
        posed = head.pose(preset).astype(np.float64)
        d_l = moved(head, posed, "mouth_corner_L")
        d_r = moved(head, posed, "mouth_corner_R")
        np.testing.assert_allclose(d_l * [-1, 1, 1], d_r, atol=1e-5)


def test_one_sided_contraction_moves_one_side(head: facers.Head) -> None:
    posed = head.pose(contractions={"Zygomatic_Major_L": 0.022})
    assert moved(head, posed, "mouth_corner_L")[1] > 0
    np.testing.assert_array_equal(moved(head, posed, "mouth_corner_R"), 0)


def face_normals(v: np.ndarray, t: np.ndarray) -> np.ndarray:
    v = v.astype(np.float64)
    return np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])


@pytest.mark.parametrize("jaw_deg", [PRESETS["fear"].jaw_deg, PRESETS["surprise"].jaw_deg])
def test_jaw_opens_without_flips_or_moving_the_upper_face(
    head: facers.Head, jaw_deg: float
) -> None:
    posed = head.pose(jaw_deg=jaw_deg)
    n0 = face_normals(head.vertices, head.triangles)
    n1 = face_normals(posed, head.triangles)
    assert (np.einsum("ij,ij->i", n0, n1) > 0).all()
    upper = head.vertices[:, 1] >= head.vertices[head.landmarks["subnasale"], 1]
    np.testing.assert_array_equal(posed[upper], head.vertices[upper])
    assert moved(head, posed, "chin")[1] < -0.003 * jaw_deg * height(head)


def accessor(gltf: pygltflib.GLTF2, index: int) -> np.ndarray:
    acc = gltf.accessors[index]
    view = gltf.bufferViews[acc.bufferView]
    width = {"SCALAR": 1, "VEC3": 3, "VEC4": 4}[acc.type]
    start = view.byteOffset + (acc.byteOffset or 0)
    data = np.frombuffer(gltf.binary_blob(), np.float32, acc.count * width, start)
    return data.reshape(acc.count, width)


def test_glb_morph_targets_replay_the_presets(head: facers.Head, tmp_path: Path) -> None:
    path = head.export(tmp_path / "head.glb")
    gltf = pygltflib.GLTF2.load(str(path))
    prim = gltf.meshes[0].primitives[0]
    base = accessor(gltf, prim.attributes.POSITION).astype(np.float64)
    assert base.shape == (head.n_vertices, 3)
    assert len(prim.targets) == 18
    assert gltf.meshes[0].extras["targetNames"] == head.muscle_names
    assert prim.attributes.JOINTS_0 is not None and prim.attributes.WEIGHTS_0 is not None
    assert [gltf.nodes[j].name for j in gltf.skins[0].joints] == ["head", "jaw"]
    deltas = np.stack([accessor(gltf, t["POSITION"]) for t in prim.targets]).astype(np.float64)
    assert [a.name for a in gltf.animations] == list(PRESETS)
    presets = gltf.extras["facers"]["presets"]
    for name in PRESETS:
        weights = np.asarray(presets[name]["weights"])
        assert weights.min() >= 0 and weights.max() <= 1 + 1e-12
        replay = base + np.einsum("m,mnk->nk", weights, deltas)
        np.testing.assert_allclose(replay, head.pose(name, jaw_deg=0.0), atol=1e-5)
        assert presets[name]["jaw_deg"] == PRESETS[name].jaw_deg


def test_glb_default_pose_and_obj_export(head: facers.Head, tmp_path: Path) -> None:
    path = head.export(tmp_path / "happy.glb", preset="happy")
    gltf = pygltflib.GLTF2.load(str(path))
    weights = gltf.meshes[0].weights
    assert max(weights) == pytest.approx(1.0)  # Zygomatic_Major: happy is its strongest preset
    obj = head.export(tmp_path / "happy.obj", preset="happy")
    text = obj.read_text().splitlines()
    first = np.array([float(x) for x in next(ln for ln in text if ln.startswith("v ")).split()[1:]])
    np.testing.assert_allclose(first, head.pose("happy")[0], atol=1e-5)


def test_paper_rule_is_available_with_its_gain(head: facers.Head) -> None:
    assert DEFAULT_RULE == "simpleface"
    posed = head.pose("sad", rule="paper")
    assert moved(head, posed, "brow_inner_L")[1] > 0
    names = head.muscle_names
    c = np.array([PRESETS["sad"].contractions[n.rsplit("_", 1)[0]] for n in names])
    muscles = head.muscles
    direct = facers.muscle_displace(
        head.vertices, muscles, c * GAIN["paper"], rule="paper", midline=RIG_MIDLINE
    )
    np.testing.assert_allclose(posed, direct, atol=1e-6)


def test_pose_bad_input(head: facers.Head, tmp_path: Path) -> None:
    with pytest.raises(
        facers.InputError, match="valid: happy, angry, surprise, sad, fear, disgust"
    ):
        head.pose("joy")
    with pytest.raises(facers.InputError, match="unknown muscle 'Orbicularis'"):
        head.pose(contractions={"Orbicularis": 0.1})
    with pytest.raises(facers.InputError, match="must be finite"):
        head.pose(contractions={"Labi_Nasi": float("nan")})
    with pytest.raises(facers.InputError, match="rule"):
        head.pose("happy", rule="fancy")
    with pytest.raises(facers.FacersIOError):
        head.export(tmp_path / "nowhere" / "head.glb")
    with pytest.raises(facers.FacersIOError, match="unknown mesh format"):
        head.export(tmp_path / "head.fbx")
    assert list(tmp_path.iterdir()) == []


def test_head_arrays_are_read_only(head: facers.Head) -> None:
    with pytest.raises(ValueError, match="read-only"):
        head.vertices[0, 0] = 1.0
    shifted = head.with_vertices(head.vertices + np.float32(0.1))
    np.testing.assert_allclose(
        np.subtract(shifted.muscles[0].skin, head.muscles[0].skin), 0.1, atol=1e-6
    )
    np.testing.assert_allclose(shifted.jaw.pivot - head.jaw.pivot, 0.1, atol=1e-6)
