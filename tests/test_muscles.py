"""Muscles (SPEC §3, eqs. 5–7) and the jaw (eq. 8): parity with a numpy reference, the playback
path, properties, bad input and threads."""

from __future__ import annotations

import dataclasses
import math
from concurrent.futures import ThreadPoolExecutor

import facers
import numpy as np
import pytest
from facers import tables
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.typing import NDArray

RULES = ("paper", "simpleface")

# --- fixtures, generated in code ---------------------------------------------------------------


def face_mesh(n_lat: int = 60, n_lon: int = 90) -> NDArray[np.float32]:
    """A face-like ellipsoid patch in the paper's frame: its front passes near Table 1's points
    (z ≈ 0.6 at the mouth corners and brows)."""
    lat = np.linspace(-1.2, 1.3, n_lat)
    lon = np.linspace(-1.8, 1.8, n_lon)
    phi, lam = np.meshgrid(lat, lon, indexing="ij")
    x = 0.6 * np.cos(phi) * np.sin(lam)
    y = 0.05 + 0.8 * np.sin(phi)
    z = 0.68 * np.cos(phi) * np.cos(lam)
    return np.stack([x, y, z], axis=-1).reshape(-1, 3).astype(np.float32)


def mesh_size(v: NDArray[np.floating]) -> float:
    return float(np.linalg.norm(v.max(axis=0) - v.min(axis=0)))


def preset(name: str) -> NDArray[np.float64]:
    """Table 2's factors for both sides, in paper_muscles() order (R, L per row)."""
    return np.repeat(np.array(tables.TABLE2[name], dtype=np.float64), 2)


MESH = face_mesh()
MUSCLES = facers.paper_muscles()
TOL = 1e-6 * mesh_size(MESH)

# --- the readable numpy reference (SPEC §3) ----------------------------------------------------


def reference_displace(
    vertices: NDArray[np.floating],
    muscles: list[facers.Muscle],
    contractions: NDArray[np.float64],
    rule: str,
    midline: float = 0.0,
) -> NDArray[np.float64]:
    """Each muscle acts on the neutral mesh; the displacements add up. With ``midline`` δ > 0 a
    muscle off the midline is weighted by a smoothstep from 0 at x = −s·δ to 1 at s·δ."""
    v0 = vertices.astype(np.float64)
    out = v0.copy()
    for m, c in zip(muscles, contractions, strict=True):
        side = np.sign(m.skin[0] + m.bone[0])
        if midline > 0 and side != 0:
            q = np.clip((side * v0[:, 0] + midline) / (2 * midline), 0.0, 1.0)
            weight = q * q * (3 - 2 * q)
        else:
            weight = np.ones(len(v0))
        bone = np.array(m.bone)
        axis = np.array(m.skin) - bone
        d = v0 - bone
        dist = np.linalg.norm(d, axis=1)
        safe = np.where(dist > 0, dist, 1.0)
        cos_mu = np.clip(d @ axis / (safe * np.linalg.norm(axis)), -1.0, 1.0)
        mu = np.arccos(cos_mu)
        omega = math.radians(m.zone_deg)
        affected = (dist > 0) & (mu <= omega) & (dist <= m.rf)
        outer = np.cos((dist - m.rs) / (m.rf - m.rs) * np.pi / 2)
        if rule == "paper":
            a = np.cos(mu / omega * np.pi / 2)  # eq. 6
            r = np.where(dist < m.rs, np.cos((1 - dist / m.rs) * np.pi / 2), outer)  # eq. 7
            step = (-d / safe[:, None]) * (m.k * a * r * c)[:, None]  # eq. 5: towards B
        else:
            v = c / 0.02
            r = np.where(dist < m.rs, 1.0, outer)
            step = d * (v * (1 - cos_mu / math.cos(omega)) * r)[:, None]
        out += np.where(affected[:, None], step * weight[:, None], 0.0)
    return out


def reference_jaw(
    vertices: NDArray[np.floating],
    weights: NDArray[np.floating],
    pivot: tuple[float, ...],
    angle: float,
) -> NDArray[np.float64]:
    v = vertices.astype(np.float64)
    theta = np.radians(angle) * weights.astype(np.float64)
    y, z = v[:, 1] - pivot[1], v[:, 2] - pivot[2]
    out = v.copy()
    out[:, 1] = pivot[1] + y * np.cos(theta) - z * np.sin(theta)  # eq. 8
    out[:, 2] = pivot[2] + y * np.sin(theta) + z * np.cos(theta)
    return out


# --- the Muscle type ---------------------------------------------------------------------------


def test_paper_muscles_are_table_1_and_its_mirror() -> None:
    assert len(MUSCLES) == 18
    for row, m in zip(tables.muscle_rows(), MUSCLES, strict=True):
        assert m == facers.Muscle.from_row(row)
        assert m.name == row.name
    right, left = MUSCLES[0], MUSCLES[1]
    assert right.name == "Zygomatic_Major_R" and right.skin[0] < 0
    assert left.name == "Zygomatic_Major_L" and left.skin == (-right.skin[0], *right.skin[1:])


def test_muscle_is_frozen_and_coerces() -> None:
    m = facers.Muscle("m", np.array([0, 0, 1]), [0, 1, 0], 1, 2, 45, 0)
    assert m.skin == (0.0, 0.0, 1.0) and isinstance(m.skin[0], float)
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.rs = 3.0  # type: ignore[misc]


@pytest.mark.parametrize(
    ("change", "arg"),
    [
        ({"rs": 0.0}, "rs"),
        ({"rs": -1.0}, "rs"),
        ({"rf": 0.005}, "rf"),
        ({"zone_deg": 0.0}, "zone_deg"),
        ({"zone_deg": 90.0}, "zone_deg"),
        ({"zone_deg": float("nan")}, "zone_deg"),
        ({"k": float("inf")}, "k"),
        ({"skin": (-0.4125, 0.1491, 0.5301)}, "skin"),
        ({"bone": (0.0, float("nan"), 0.0)}, "bone"),
        ({"skin": (1.0, 2.0)}, "skin"),
        ({"rs": "wide"}, "rs"),
    ],
)
def test_bad_muscle_parameters(change: dict[str, object], arg: str) -> None:
    fields = dataclasses.asdict(MUSCLES[0]) | change
    with pytest.raises(facers.InputError, match=rf"^{arg}:"):
        facers.Muscle(**fields)  # type: ignore[arg-type]


# --- parity with the reference -----------------------------------------------------------------


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("name", tables.PRESET_NAMES)
def test_presets_match_the_reference(rule: str, name: str) -> None:
    c = preset(name)
    got = facers.muscle_displace(MESH, MUSCLES, c, rule=rule)
    assert got.dtype == np.float32 and got.shape == MESH.shape
    want = reference_displace(MESH, MUSCLES, c, rule)
    np.testing.assert_allclose(got, want, rtol=0, atol=TOL)
    assert not np.array_equal(got, MESH), "the preset should move something"


@pytest.mark.parametrize("rule", RULES)
@pytest.mark.parametrize("name", ["sad", "disgust"])
def test_split_at_the_midline_matches_the_reference(rule: str, name: str) -> None:
    c = preset(name)
    got = facers.muscle_displace(MESH, MUSCLES, c, rule=rule, midline=0.03)
    np.testing.assert_allclose(got, reference_displace(MESH, MUSCLES, c, rule, 0.03), atol=TOL)
    player = facers.MusclePlayer(MESH, MUSCLES, rule=rule, midline=0.03)
    assert player.midline == 0.03
    np.testing.assert_allclose(player.frame(c), got, rtol=0, atol=TOL)
    plain = facers.muscle_displace(MESH, MUSCLES, c, rule=rule)
    far = np.abs(MESH[:, 0]) > 0.2  # beyond every zone's reach across the midline
    np.testing.assert_array_equal(got[far], plain[far])
    assert not np.allclose(got, plain), "the midline should change something"


def test_a_muscles_side_is_its_names() -> None:
    """On a fitted face both ends of Lateral_Corigator_L can land at x < 0: its name still puts
    it on the left, so the pair does not pile onto one half."""
    head = facers.load_generic()
    v = head.vertices
    right, left = (m for m in head.muscles if m.name.startswith("Lateral_Corigator"))
    shift = lambda p: (p[0] - 0.004, p[1], p[2])  # noqa: E731
    left = dataclasses.replace(left, skin=shift(left.skin), bone=shift(left.bone))
    assert left.name == "Lateral_Corigator_L" and left.skin[0] + left.bone[0] < 0
    pair, c = [right, left], np.array([1.0, 1.0])
    by_name = facers.muscle_displace(v, pair, c, rule="simpleface", midline=0.03)
    given = facers.muscle_displace(v, pair, c, rule="simpleface", midline=0.03, sides=[-1, 1])
    np.testing.assert_array_equal(by_name, given)
    one_side = facers.muscle_displace(v, pair, c, rule="simpleface", midline=0.03, sides=[-1, -1])
    moved = np.abs(by_name - v).max(axis=1) > 1e-6
    assert (v[moved, 0] > 0.03).any() and (v[moved, 0] < -0.03).any()  # both halves
    piled = np.abs(one_side - v).max(axis=1) > 1e-6
    assert not (v[piled, 0] > 0.03).any()  # what the geometry alone would have done
    player = facers.MusclePlayer(v, pair, rule="simpleface", midline=0.03)
    np.testing.assert_allclose(player.frame(c), by_name, rtol=0, atol=1e-6)


def _turned_over(head: facers.Head, v: NDArray[np.floating]) -> int:
    t = head.triangles

    def normals(p: NDArray[np.float64]) -> NDArray[np.float64]:
        return np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])

    before = normals(head.vertices.astype(np.float64))
    return int(((normals(np.asarray(v, np.float64)) * before).sum(1) < 0).sum())


@pytest.mark.parametrize("name", tables.PRESET_NAMES)
def test_the_rigs_presets_turn_no_triangle_over(name: str) -> None:
    """Split at the midline (the rig's default), no preset folds the skin over itself; without
    it sad, angry and disgust did between the brows."""
    head = facers.load_generic()
    assert _turned_over(head, head.pose(name)) == 0
    if name in ("sad", "angry", "disgust"):
        gain = facers.expressions.GAIN[facers.expressions.DEFAULT_RULE]
        c, _ = facers.expressions.contraction_vector(head.muscle_names, name, None)
        plain = facers.muscle_displace(
            head.vertices, head.muscles, c * gain, rule=facers.expressions.DEFAULT_RULE
        )
        assert _turned_over(head, plain) > 10


@pytest.mark.parametrize("rule", RULES)
def test_random_contractions_match_the_reference(rule: str) -> None:
    c = np.random.default_rng(7).uniform(-0.05, 0.05, len(MUSCLES))
    got = facers.muscle_displace(MESH, MUSCLES, c, rule=rule)
    np.testing.assert_allclose(got, reference_displace(MESH, MUSCLES, c, rule), rtol=0, atol=TOL)


# --- properties --------------------------------------------------------------------------------


@pytest.mark.parametrize("rule", RULES)
def test_zero_contraction_is_the_identity(rule: str) -> None:
    zero = np.zeros(len(MUSCLES))
    np.testing.assert_array_equal(facers.muscle_displace(MESH, MUSCLES, zero, rule=rule), MESH)
    np.testing.assert_array_equal(facers.MusclePlayer(MESH, MUSCLES, rule=rule).frame(zero), MESH)


@pytest.mark.parametrize("rule", RULES)
def test_each_muscle_is_linear_and_they_add_up(rule: str) -> None:
    c = preset("fear")
    one = facers.muscle_displace(MESH, MUSCLES, c, rule=rule).astype(np.float64) - MESH
    two = facers.muscle_displace(MESH, MUSCLES, 2 * c, rule=rule).astype(np.float64) - MESH
    np.testing.assert_allclose(two, 2 * one, rtol=0, atol=2 * TOL)
    singles = np.zeros_like(one)
    for i in range(len(MUSCLES)):
        ci = np.zeros_like(c)
        ci[i] = c[i]
        singles += facers.muscle_displace(MESH, MUSCLES, ci, rule=rule).astype(np.float64) - MESH
    np.testing.assert_allclose(singles, one, rtol=0, atol=len(MUSCLES) * TOL)


@pytest.mark.parametrize("rule", RULES)
def test_vertices_outside_the_zone_do_not_move(rule: str) -> None:
    m = MUSCLES[0]
    got = facers.muscle_displace(MESH, [m], [0.05], rule=rule)
    bone, axis = np.array(m.bone), np.array(m.skin) - np.array(m.bone)
    d = MESH.astype(np.float64) - bone
    dist = np.linalg.norm(d, axis=1)
    cos_mu = d @ axis / (np.where(dist > 0, dist, 1) * np.linalg.norm(axis))
    outside = (dist > m.rf) | (cos_mu < math.cos(math.radians(m.zone_deg)))
    np.testing.assert_array_equal(got[outside], MESH[outside])
    assert (~outside).sum() > 20


def test_zygomatic_lifts_the_mouth_corner_up_and_outwards() -> None:
    right = MUSCLES[0]
    corner = np.array([right.skin], dtype=np.float32)
    for rule in RULES:
        moved = facers.muscle_displace(corner, [right], [0.022], rule=rule)[0] - corner[0]
        assert moved[1] > 0 and moved[0] < 0  # up, and out towards the subject's right (−x)


@pytest.mark.parametrize("rule", RULES)
def test_paper_rule_moves_towards_the_bone(rule: str) -> None:
    for m in MUSCLES[:4]:
        got = facers.muscle_displace(MESH, [m], [0.03], rule=rule).astype(np.float64)
        before = np.linalg.norm(MESH - np.array(m.bone), axis=1)
        after = np.linalg.norm(got - np.array(m.bone), axis=1)
        assert (after <= before + 1e-7).all()
        assert (after < before - 1e-9).any()


# --- the playback path -------------------------------------------------------------------------


@pytest.mark.parametrize("rule", RULES)
def test_playback_equals_the_direct_path(rule: str) -> None:
    player = facers.MusclePlayer(MESH, MUSCLES, rule=rule)
    assert player.n_vertices == len(MESH) and player.n_muscles == 18
    assert player.muscle_names == tuple(m.name for m in MUSCLES)
    assert player.rule == rule
    assert player.nnz == sum(player.muscle_nnz(i) for i in range(18)) > 0
    rng = np.random.default_rng(1)
    out = np.empty_like(MESH)
    for c in [*(preset(n) for n in tables.PRESET_NAMES), rng.uniform(-0.05, 0.05, 18)]:
        direct = facers.muscle_displace(MESH, MUSCLES, c, rule=rule)
        np.testing.assert_allclose(player.frame(c), direct, rtol=0, atol=TOL)
        assert player.frame(c, out=out) is out
        np.testing.assert_allclose(out, direct, rtol=0, atol=TOL)


@pytest.mark.parametrize("rule", RULES)
def test_unit_fields_are_the_morph_targets(rule: str) -> None:
    player = facers.MusclePlayer(MESH, MUSCLES, rule=rule)
    c = preset("happy")
    fields = np.stack([player.unit_field(i) for i in range(18)]).astype(np.float64)
    assert fields.shape == (18, *MESH.shape) and fields.dtype == np.float64
    np.testing.assert_allclose(
        MESH + np.tensordot(c, fields, axes=1), player.frame(c), rtol=0, atol=TOL
    )
    for i in range(18):
        assert np.count_nonzero(np.any(fields[i] != 0, axis=1)) <= player.muscle_nnz(i)
    np.testing.assert_array_equal(player.unit_field(-1), player.unit_field(17))
    np.testing.assert_array_equal(player.unit_fields(), fields.astype(np.float32))
    np.testing.assert_array_equal(player.neutral, MESH)


# --- the jaw -----------------------------------------------------------------------------------

PIVOT = (0.0, -0.05, 0.1)


def jaw_weights(v: NDArray[np.float32]) -> NDArray[np.float32]:
    """Smooth weights: 1 below the mouth, 0 above the nose, a smoothstep in between."""
    t = np.clip((-0.1 - v[:, 1]) / 0.25, 0.0, 1.0)
    return (t * t * (3 - 2 * t)).astype(np.float32)


def test_jaw_matches_eq_8() -> None:
    w = jaw_weights(MESH)
    got = facers.jaw_rotate(MESH, w, PIVOT, 12.0)
    np.testing.assert_allclose(got, reference_jaw(MESH, w, PIVOT, 12.0), rtol=0, atol=TOL)
    np.testing.assert_array_equal(got[:, 0], MESH[:, 0])


def test_jaw_identity_and_fixed_vertices() -> None:
    w = jaw_weights(MESH)
    np.testing.assert_array_equal(facers.jaw_rotate(MESH, w, PIVOT, 0.0), MESH)
    got = facers.jaw_rotate(MESH, w, PIVOT, 20.0)
    np.testing.assert_array_equal(got[w == 0], MESH[w == 0])
    assert (w == 0).sum() > 0 and (w == 1).sum() > 0


def test_positive_angle_opens_the_mouth() -> None:
    chin = np.array([[0.0, PIVOT[1], PIVOT[2] + 0.5]], dtype=np.float32)
    got = facers.jaw_rotate(chin, [1.0], PIVOT, 10.0)
    assert got[0, 1] < chin[0, 1]


@settings(max_examples=60, deadline=None)
@given(
    angle=st.floats(-90, 90),
    weights=st.lists(st.floats(0, 1, width=32), min_size=1, max_size=30),
    seed=st.integers(0, 2**32 - 1),
)
def test_jaw_preserves_distance_to_the_axis(angle: float, weights: list[float], seed: int) -> None:
    w = np.array(weights, dtype=np.float32)
    v = np.random.default_rng(seed).uniform(-1, 1, (len(w), 3)).astype(np.float32)
    got = facers.jaw_rotate(v, w, PIVOT, angle).astype(np.float64)
    r0 = np.hypot(v[:, 1] - PIVOT[1], v[:, 2] - PIVOT[2])
    r1 = np.hypot(got[:, 1] - PIVOT[1], got[:, 2] - PIVOT[2])
    np.testing.assert_allclose(r1, r0, rtol=0, atol=1e-6)
    np.testing.assert_allclose(got, reference_jaw(v, w, PIVOT, angle), rtol=0, atol=1e-6)


# --- hypothesis: random muscles and contractions -----------------------------------------------

coords = st.floats(-1, 1, allow_nan=False, width=32)


@st.composite
def muscles(draw: st.DrawFn) -> facers.Muscle:
    skin = tuple(draw(coords) for _ in range(3))
    bone = tuple(draw(coords) for _ in range(3))
    if np.linalg.norm(np.subtract(skin, bone)) < 1e-3:
        bone = (bone[0] + 0.5, bone[1], bone[2])
    rs = draw(st.floats(0.001, 0.5))
    rf = rs + draw(st.floats(0.01, 1.0))
    zone = draw(st.floats(1.0, 89.0))
    k = draw(st.floats(-0.1, 0.1))
    return facers.Muscle("m", skin, bone, rs, rf, zone, k)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(
    ms=st.lists(muscles(), min_size=1, max_size=4),
    seed=st.integers(0, 2**32 - 1),
    rule=st.sampled_from(RULES),
)
def test_random_muscles_match_the_reference_and_playback(
    ms: list[facers.Muscle], seed: int, rule: str
) -> None:
    rng = np.random.default_rng(seed)
    v = rng.uniform(-1.2, 1.2, (400, 3)).astype(np.float32)
    c = rng.uniform(-0.05, 0.05, len(ms))
    got = facers.muscle_displace(v, ms, c, rule=rule)
    tol = 1e-6 * mesh_size(v)
    np.testing.assert_allclose(got, reference_displace(v, ms, c, rule), rtol=0, atol=tol)
    np.testing.assert_allclose(facers.MusclePlayer(v, ms, rule=rule).frame(c), got, atol=tol)
    twice = facers.muscle_displace(v, ms, 2 * c, rule=rule).astype(np.float64) - v
    np.testing.assert_allclose(twice, 2 * (got.astype(np.float64) - v), rtol=0, atol=2 * tol)
    zero = facers.muscle_displace(v, ms, np.zeros(len(ms)), rule=rule)
    np.testing.assert_array_equal(zero, v)


# --- inputs in any layout ----------------------------------------------------------------------


def test_non_contiguous_read_only_and_other_dtype_inputs_work() -> None:
    c = preset("surprise")
    want = facers.muscle_displace(MESH, MUSCLES, c)
    wide = np.zeros((len(MESH), 6), dtype=np.float32)
    wide[:, ::2] = MESH
    strided = wide[:, ::2]
    assert not strided.flags.c_contiguous
    frozen = MESH.copy()
    frozen.flags.writeable = False
    c_frozen = np.repeat(c, 2)[::2]
    c_frozen.flags.writeable = False
    for v in (strided, frozen, np.asfortranarray(MESH), MESH.astype(np.float64)):
        np.testing.assert_array_equal(facers.muscle_displace(v, MUSCLES, c_frozen), want)
        np.testing.assert_allclose(facers.MusclePlayer(v, MUSCLES).frame(c_frozen), want, atol=TOL)
    w = jaw_weights(MESH)
    w_strided = np.repeat(w, 2)[::2]
    np.testing.assert_array_equal(
        facers.jaw_rotate(strided, w_strided, PIVOT, 9.0), facers.jaw_rotate(MESH, w, PIVOT, 9.0)
    )
    np.testing.assert_array_equal(
        facers.muscle_displace(MESH.tolist(), tuple(tables.muscle_rows()), c.tolist()), want
    )


def test_no_muscles_is_the_identity() -> None:
    np.testing.assert_array_equal(facers.muscle_displace(MESH, [], []), MESH)
    assert facers.MusclePlayer(MESH, []).frame([]).shape == MESH.shape


# --- bad input ---------------------------------------------------------------------------------

C18 = np.zeros(18)
N = len(MESH)
disp, jaw, Err = facers.muscle_displace, facers.jaw_rotate, facers
PLAYER = facers.MusclePlayer(MESH, MUSCLES)


@pytest.mark.parametrize(
    ("call", "error", "arg"),
    [
        (lambda: disp(MESH.astype(complex), MUSCLES, C18), Err.DTypeError, "vertices"),
        (lambda: disp(MESH[:, :2], MUSCLES, C18), Err.ShapeError, "vertices"),
        (lambda: disp(MESH[0], MUSCLES, C18), Err.ShapeError, "vertices"),
        (lambda: disp(np.full((3, 3), np.nan), MUSCLES, C18), Err.NonFiniteError, "vertices"),
        (lambda: disp(np.full((3, 3), np.inf), MUSCLES, C18), Err.NonFiniteError, "vertices"),
        (lambda: disp(np.zeros((0, 3)), MUSCLES, C18), Err.InputError, "vertices"),
        (lambda: disp(MESH, MUSCLES, np.zeros(17)), Err.ShapeError, "contractions"),
        (lambda: disp(MESH, MUSCLES, np.zeros((18, 1))), Err.ShapeError, "contractions"),
        (lambda: disp(MESH, MUSCLES, [np.nan] * 18), Err.NonFiniteError, "contractions"),
        (lambda: disp(MESH, MUSCLES, ["a"] * 18), Err.DTypeError, "contractions"),
        (lambda: disp(MESH, MUSCLES, C18, rule="waters"), Err.InputError, "rule"),
        (lambda: disp(MESH, MUSCLES, C18, midline=-0.1), Err.InputError, "midline"),
        (lambda: disp(MESH, MUSCLES, C18, midline=np.nan), Err.InputError, "midline"),
        (lambda: facers.MusclePlayer(MESH, MUSCLES, midline="x"), Err.InputError, "midline"),
        (lambda: disp(MESH, MUSCLES, C18, midline=0.1, sides=[0.5] * 18), Err.InputError, "sides"),
        (lambda: disp(MESH, MUSCLES, C18, midline=0.1, sides=[1] * 17), Err.ShapeError, "sides"),
        (lambda: disp(MESH, MUSCLES[0], C18[:1]), Err.InputError, "muscles"),
        (lambda: disp(MESH, [1, 2], C18[:2]), Err.InputError, "muscles"),
        (lambda: facers.MusclePlayer(MESH, MUSCLES, rule="Paper"), Err.InputError, "rule"),
        (lambda: facers.MusclePlayer(np.zeros((0, 3)), MUSCLES), Err.InputError, "vertices"),
        (lambda: PLAYER.frame(C18[:3]), Err.ShapeError, "contractions"),
        (lambda: PLAYER.frame([np.inf] * 18), Err.NonFiniteError, "contractions"),
        (lambda: PLAYER.unit_field(18), Err.InputError, "index"),
        (lambda: PLAYER.unit_field(1.0), Err.InputError, "index"),  # type: ignore[arg-type]
        (lambda: jaw(MESH, np.ones(3), PIVOT, 5), Err.ShapeError, "weights"),
        (lambda: jaw(MESH, np.full(N, 1.5), PIVOT, 5), Err.InputError, "weights"),
        (lambda: jaw(MESH, np.full(N, np.nan), PIVOT, 5), Err.NonFiniteError, "weights"),
        (lambda: jaw(MESH, np.ones(N), (0, 1), 5), Err.InputError, "pivot"),
        (lambda: jaw(MESH, np.ones(N), (0, np.nan, 1), 5), Err.InputError, "pivot"),
        (lambda: jaw(MESH, np.ones(N), PIVOT, np.inf), Err.InputError, "angle_deg"),
        (lambda: jaw(MESH, np.ones(N), PIVOT, "x"), Err.InputError, "angle_deg"),
        (lambda: jaw(np.zeros((0, 3)), np.zeros(0), PIVOT, 5), Err.InputError, "vertices"),
    ],
)
def test_bad_input_names_the_argument(call: object, error: type[Exception], arg: str) -> None:
    with pytest.raises(error, match=rf"^{arg}:"):
        call()  # type: ignore[operator]


def test_bad_out_buffers() -> None:
    player = facers.MusclePlayer(MESH, MUSCLES)
    read_only = np.empty_like(MESH)
    read_only.flags.writeable = False
    cases: list[tuple[object, type[Exception]]] = [
        (read_only, facers.InputError),
        (np.empty((len(MESH), 6), np.float32)[:, ::2], facers.InputError),
        (np.empty_like(MESH, dtype=np.float64), facers.DTypeError),
        (np.empty((len(MESH) - 1, 3), np.float32), facers.ShapeError),
        (MESH.tolist(), facers.InputError),
    ]
    for out, error in cases:
        with pytest.raises(error, match=r"^out:"):
            player.frame(C18, out=out)  # type: ignore[arg-type]


def test_core_rechecks_its_inputs() -> None:
    """The Rust layer rejects what the wrappers would, with the same error types."""
    core = facers._core
    table = np.array([m.as_array() for m in MUSCLES])
    with pytest.raises(facers.ShapeError, match=r"^muscles:"):
        core.muscle_displace(MESH, table[:, :9].copy(), C18, "paper")
    bad = table.copy()
    bad[3, 8] = 120.0
    with pytest.raises(facers.InputError, match=r"^muscles: muscle 3: zone_deg"):
        core.muscle_displace(MESH, bad, C18, "paper")
    with pytest.raises(facers.InputError, match=r"^rule:"):
        core.MusclePlayer(MESH, table, "nope")
    with pytest.raises(facers.InputError, match=r"^midline:"):
        core.MusclePlayer(MESH, table, "paper", -1.0)
    with pytest.raises(facers.InputError, match=r"^midline:"):
        core.muscle_displace(MESH, table, C18, "paper", math.inf)
    with pytest.raises(facers.InputError, match=r"^sides:"):
        core.muscle_displace(MESH, table, C18, "paper", 0.1, np.full(18, 2.0))
    with pytest.raises(facers.InputError, match=r"^sides:"):
        core.MusclePlayer(MESH, table, "paper", 0.1, np.ones(3))
    with pytest.raises(facers.ShapeError, match=r"^contractions:"):
        core.muscle_displace(MESH, table, C18[:2].copy(), "paper")
    read_only = np.empty_like(MESH)
    read_only.flags.writeable = False
    with pytest.raises(facers.InputError, match=r"^out:"):
        core.MusclePlayer(MESH, table, "paper").frame_into(C18, read_only)
    with pytest.raises(facers.InputError, match=r"^weights:"):
        core.jaw_rotate(MESH, np.full(len(MESH), -0.5, np.float32), PIVOT, 3.0)


# --- threads -----------------------------------------------------------------------------------


def test_concurrent_calls_from_threads() -> None:
    player = facers.MusclePlayer(MESH, MUSCLES, rule="simpleface")
    w = jaw_weights(MESH)
    jobs = [(name, rule) for name in tables.PRESET_NAMES for rule in RULES] * 3
    expected = {
        (name, rule): facers.muscle_displace(MESH, MUSCLES, preset(name), rule=rule)
        for name, rule in set(jobs)
    }

    def work(job: tuple[str, str]) -> bool:
        name, rule = job
        direct = facers.muscle_displace(MESH, MUSCLES, preset(name), rule=rule)
        out = np.empty_like(MESH)
        played = player.frame(preset(name), out=out)
        jaw = facers.jaw_rotate(direct, w, PIVOT, 7.0)
        return (
            np.array_equal(direct, expected[name, rule])
            and np.allclose(played, expected[name, "simpleface"], rtol=0, atol=TOL)
            and np.array_equal(jaw, facers.jaw_rotate(expected[name, rule], w, PIVOT, 7.0))
        )

    with ThreadPoolExecutor(max_workers=8) as pool:
        assert all(pool.map(work, jobs))
