"""The shape prior (issue 18): the packaged basis, people drawn from it, its MAP fit, its file."""

from __future__ import annotations

import json
import math
import zipfile
from pathlib import Path
from typing import Any

import facers
import numpy as np
import pytest
from facers.deform import Constraints
from facers.head import parse_rig
from facers.prior import PriorFit, ShapePrior
from facers.prior import asset as asset_mod
from facers.prior import build as build_mod
from facers.prior import register as register_mod
from numpy.typing import NDArray

F = NDArray[np.float64]
#: The source beside this checkout (not the package's DEFAULT_SOURCE: CI tests an installed
#: copy, whose folder is not the repository's).
SOURCE = Path(__file__).resolve().parents[2] / "shared" / "priors" / "ict-face-model-light"
SHARED = SOURCE / build_mod.ICT_FILE
needs_shared = pytest.mark.skipif(not SHARED.is_file(), reason="the ICT source data is absent")
PACKAGED = Path(asset_mod.__file__).resolve().parents[1] / "data" / asset_mod.ASSET_FILE
#: A mode's mirror image is a combination of the 100 modes to within this fraction.
MIRROR_RESIDUAL = 0.3


@pytest.fixture(scope="module")
def prior() -> ShapePrior:
    return ShapePrior.load()


@pytest.fixture(scope="module")
def ict_prior() -> ShapePrior:
    """The prior with the mean mode first (the fit's default, ``prior_mean="ict"``)."""
    return ShapePrior.load(mean="ict")


@pytest.fixture(scope="module")
def head() -> facers.Head:
    return facers.load_generic()


def _normals(v: F, t: NDArray[np.int64]) -> F:
    return np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # type: ignore[no-any-return]


def _people(prior: ShapePrior) -> list[tuple[str, NDArray[np.float64]]]:
    """Ten people drawn from the prior (clipped to ±3) and single modes at ±3."""
    rng = np.random.default_rng(7)
    out = [(f"draw {i}", np.clip(rng.standard_normal(prior.n_modes), -3, 3)) for i in range(10)]
    for k in (0, 1, 2, 5, 9, 20, 50, 99):
        for a in (-3.0, 3.0):
            w = np.zeros(prior.n_modes)
            w[k] = a
            out.append((f"mode {k} at {a:+.0f}", w))
    return out


# --- the packaged basis ---------------------------------------------------------------------


def test_packaged_prior_is_compact_and_attributed(prior: ShapePrior, head: facers.Head) -> None:
    assert PACKAGED.stat().st_size < 4_000_000
    assert prior.n_modes == 100 and prior.n_vertices == head.n_vertices
    assert prior.basis.shape == (100, head.n_vertices, 3) and prior.basis.dtype == np.float32
    assert np.isfinite(prior.modes).all() and not prior.modes.flags.writeable
    assert "ICT" in prior.attribution and "MIT" in prior.attribution
    text = prior.license_text()
    assert "MIT License" in text and "USC Institute for Creative Technologies" in text
    assert ShapePrior.load() is prior  # read once per process
    # mode 0 is about one standard deviation of head size: a few per cent of the head height
    size = float(np.sqrt((prior.basis[0] ** 2).sum(1).mean()))
    assert 0.01 < size < 0.1


def test_the_mean_mode_is_ict_mean_person_minus_the_generic_head(
    prior: ShapePrior, ict_prior: ShapePrior, head: facers.Head
) -> None:
    """``mean="ict"``: mode 0 is the mean mode, then ICT's modes as ``mean="generic"`` has
    them; the mean mode is mirror-symmetric and about 3.5 % of the head height (RMS)."""
    from scipy.spatial import cKDTree

    assert ict_prior.mean_mode and not prior.mean_mode
    assert ict_prior.n_modes == prior.n_modes + 1
    assert ShapePrior.load(mean="ict") is ict_prior  # read once per process, per mean
    np.testing.assert_allclose(ict_prior.modes[:, :, 1:], prior.modes, atol=1e-7)
    v = head.vertices.astype(np.float64)
    height = float(np.ptp(v[:, 1]))
    m0 = ict_prior.basis[0].astype(np.float64)
    rms = float(np.sqrt((m0**2).sum(1).mean()))
    assert 0.02 < rms / height < 0.06, rms / height
    mirror = cKDTree(v).query(v * [-1.0, 1.0, 1.0])[1]
    asym = m0[mirror] * [-1.0, 1.0, 1.0] - m0
    assert float(np.sqrt((asym**2).sum(1).mean())) < 0.01 * rms
    # ICT's modes do not hold it: their best combination leaves a quarter of it, with
    # weights far beyond their N(0, 1) (measured: 25 %, weights up to 15)
    all_modes = prior.basis.astype(np.float64).reshape(prior.n_modes, -1).T
    coef = np.linalg.lstsq(all_modes, m0.reshape(-1), rcond=None)[0]
    assert np.linalg.norm(m0.reshape(-1) - all_modes @ coef) > 0.15 * np.linalg.norm(m0)
    assert np.abs(coef).max() > 6
    with pytest.raises(facers.InputError, match="mean"):
        ShapePrior.load(mean="ict-ish")


@needs_shared
def test_the_mean_mode_takes_the_landmarks_to_ict_mean_person(
    ict_prior: ShapePrior, head: facers.Head
) -> None:
    """The generic head plus the mean mode is ICT's neutral (its mean person) moved into the
    model frame by the build's similarity, where the transfer takes ICT's own offsets: the
    chin, nose tip and subnasale lie 0.046–0.067 from ICT's (the similarity's residual) and
    within 0.008 with it. The eye and mouth corners and the brows lie where the transfer
    extends its neighbours' offsets (ICT's openings, the forehead): they move only part of the
    way (15 landmarks: 0.057 → 0.036 mean, measured)."""
    ict = build_mod.load_ict(SOURCE)
    sim = ict_prior.info["similarity"]
    s, rot = float(sim["scale_per_cm"]), np.asarray(sim["rotation"])
    trans = np.asarray(sim["translation"])
    ict_ids = ict.landmarks68[list(build_mod.LANDMARK_PAIRS)]
    theirs = s * ict.neutral[ict_ids].astype(np.float64) @ rot.T + trans
    names = list(build_mod.LANDMARK_PAIRS.values())
    ours = np.array([head.landmarks[n] for n in names])
    v = head.vertices.astype(np.float64)
    w = np.zeros(ict_prior.n_modes)
    w[0] = 1.0
    person = ict_prior.shape(w).astype(np.float64)
    before = np.linalg.norm(v[ours] - theirs, axis=1)
    after = np.linalg.norm(person[ours] - theirs, axis=1)
    mid = [names.index(n) for n in ("chin", "nose_tip", "subnasale")]
    assert before[mid].min() > 0.04 and after[mid].max() < 0.01, (before[mid], after[mid])
    assert after.mean() < 0.75 * before.mean(), (before.mean(), after.mean())


def test_shape_is_mean_plus_weighted_modes(prior: ShapePrior, head: facers.Head) -> None:
    assert np.array_equal(prior.shape(np.zeros(3)), head.vertices)
    w = np.array([0.5, -1.0, 2.0])
    expect = head.vertices + np.tensordot(w, prior.basis[:3].astype(np.float64), axes=1)
    np.testing.assert_allclose(prior.shape(w), expect, atol=1e-5)
    with pytest.raises(facers.ShapeError, match="weights"):
        prior.shape(np.zeros(101))
    with pytest.raises(facers.NonFiniteError, match="weights"):
        prior.shape([np.nan])


@pytest.mark.parametrize("index", range(26))
def test_people_keep_the_topology_and_rig_valid(
    prior: ShapePrior, head: facers.Head, index: int
) -> None:
    name, w = _people(prior)[index]
    _check_person(head, prior.shape(w).astype(np.float64), name)


#: The mean mode's weights the basis keeps valid (no triangle turned over, the rig's checks),
#: measured 2026-12-25: alone from −0.75 to 0.9, with five people of :func:`_people` (ICT's
#: modes at up to ±3) from −0.25 to 0.5 (at 0.75 one of them turns 2 triangles over, at −0.75
#: 2–10); the fits on FRLL-50 choose 0.36–1.17 (median 0.64; three above 0.9). Beyond, it
#: is not (below).
MEAN_MODE_ALONE = (-0.75, -0.25, 0.5, 0.9)
MEAN_MODE_WITH_PEOPLE = (-0.25, 0.25, 0.5)


def _mean_people(prior: ShapePrior) -> list[tuple[str, NDArray[np.float64]]]:
    """The mean mode at :data:`MEAN_MODE_ALONE` alone and at :data:`MEAN_MODE_WITH_PEOPLE`
    with five of :func:`_people`'s draws."""
    out = []
    for w0 in MEAN_MODE_ALONE:
        w = np.zeros(prior.n_modes)
        w[0] = w0
        out.append((f"mean mode at {w0:+.2f}", w))
    for w0 in MEAN_MODE_WITH_PEOPLE:
        for name, draw in _people(prior)[:5]:
            w = np.concatenate([[w0], draw[:-1]])
            out.append((f"mean mode at {w0:+.2f}, {name}", w))
    return out


@pytest.mark.parametrize("index", range(len(MEAN_MODE_ALONE) + 5 * len(MEAN_MODE_WITH_PEOPLE)))
def test_the_mean_mode_keeps_the_topology_and_rig_valid(
    ict_prior: ShapePrior, head: facers.Head, index: int
) -> None:
    name, w = _mean_people(ict_prior)[index]
    _check_person(head, ict_prior.shape(w).astype(np.float64), name)


@pytest.mark.xfail(strict=True, reason="known: the mean mode at ±3 turns triangles over")
@pytest.mark.parametrize("w0", [-3.0, 3.0])
def test_the_mean_mode_at_three_sigma(ict_prior: ShapePrior, head: facers.Head, w0: float) -> None:
    """Measured 2026-12-25: at −3 the chin, the ears' lobes and the upper lip turn 686
    triangles over (at −1 eight by the brows), at +3 the ears 6 916 (their affine map of ICT's
    ear, from +2 on; at +1.25 four by the subnasale): the mean mode is ICT's mean person, not
    a population's spread. Strict: it fails the day it holds, to move it into the test above."""
    w = np.zeros(ict_prior.n_modes)
    w[0] = w0
    _check_person(head, ict_prior.shape(w).astype(np.float64), f"mean mode at {w0:+.0f}")


def _check_person(head: facers.Head, v: F, name: str) -> None:
    """No triangle turned over, the rig valid, landmarks in order, lips closed, eyeballs
    moved as wholes by their lid margins, and the muscles and jaw still pose."""
    v0 = head.vertices.astype(np.float64)
    t = head.triangles
    # no triangle turns over
    cos = (_normals(v, t) * _normals(v0, t)).sum(1)
    assert (cos > 0).all(), f"{name}: {(cos <= 0).sum()} triangles turned over"
    # the rig file's checks pass on the new vertices (feature lines still connected)
    rig = json.loads((PACKAGED.parent / "generic_head.rig.json").read_text("utf-8"))
    parse_rig(rig, v.astype(np.float32), t, source=name)
    person = head.with_vertices(v)  # the rig on the person: muscle ends and jaw follow
    lm = {k: v[i] for k, i in person.landmarks.items()}
    # landmarks where they belong: sides, order, extremes
    assert lm["eye_outer_L"][0] > lm["eye_inner_L"][0] > 0 > lm["eye_inner_R"][0]
    assert lm["eye_inner_R"][0] > lm["eye_outer_R"][0]
    assert lm["mouth_corner_L"][0] > 0 > lm["mouth_corner_R"][0]
    assert lm["head_top"][1] > lm["brow_inner_L"][1] > lm["eye_inner_L"][1] > lm["nose_tip"][1]
    assert lm["nose_tip"][1] > lm["mouth_corner_L"][1] > lm["chin"][1]
    assert lm["nose_tip"][2] > lm["subnasale"][2] > lm["back_of_head"][2]
    # the lips stay closed (their two copies keep their gap) and the eyeballs stay spheres
    gap0 = v0[head.landmarks["upper_lip_mid"], 1] - v0[head.landmarks["lower_lip_mid"], 1]
    gap = lm["upper_lip_mid"][1] - lm["lower_lip_mid"][1]
    assert abs(gap - gap0) < 1e-4
    parts = register_mod.head_parts(head)
    for side in "LR":
        ball = parts.eyeballs[side]
        offset = v[ball] - v0[ball]
        assert np.ptp(offset, axis=0).max() < 1e-5  # a translation
        # ... by its lid margin's mean offset
        line = head.feature_lines[f"eye_{side}"]
        np.testing.assert_allclose(offset[0], (v[line] - v0[line]).mean(0), atol=1e-5)
    # it still poses: muscles (Table 2) and the jaw turn nothing over that they did not before
    for preset in ("happy", "surprise"):
        before = (_normals(head.pose(preset).astype(np.float64), t) * _normals(v0, t)).sum(1)
        after = (_normals(person.pose(preset).astype(np.float64), t) * _normals(v, t)).sum(1)
        assert (after <= 0).sum() <= (before <= 0).sum(), f"{name}, {preset}"


def test_the_transfer_is_mirror_symmetric(prior: ShapePrior, head: facers.Head) -> None:
    """The map from ICT to the head is mirror-symmetric, and ICT's population nearly so: the
    mirror image of a mode (its offsets at each vertex's mirror vertex, x negated) is, up to a
    small residual, a combination of the modes."""
    from scipy.spatial import cKDTree

    v = head.vertices.astype(np.float64)
    mirror = cKDTree(v).query(v * [-1.0, 1.0, 1.0])[1]
    flip = np.array([-1.0, 1.0, 1.0])
    all_modes = prior.basis.astype(np.float64).reshape(prior.n_modes, -1).T  # (3N, K)
    mirrored = (prior.basis[:20, mirror].astype(np.float64) * flip).reshape(20, -1).T
    coef = np.linalg.lstsq(all_modes, mirrored, rcond=None)[0]
    residual = np.linalg.norm(mirrored - all_modes @ coef, axis=0)
    assert (residual < MIRROR_RESIDUAL * np.linalg.norm(mirrored, axis=0)).all()


@needs_shared
def test_sides_and_handedness_match_ict(prior: ShapePrior, head: facers.Head) -> None:
    """An asymmetric mode moves the same side on both meshes (SPEC §0: _L at +x on both)."""
    ict = build_mod.load_ict(SOURCE)
    sim = prior.info["similarity"]
    s, rot = float(sim["scale_per_cm"]), np.asarray(sim["rotation"])
    names = list(build_mod.LANDMARK_PAIRS.values())
    ict_ids = ict.landmarks68[list(build_mod.LANDMARK_PAIRS)]
    ours = prior.basis[:, [head.landmarks[n] for n in names]].astype(np.float64)
    theirs = s * np.einsum("kld,ed->kle", ict.identity[:, ict_ids], rot)
    cos = (
        (ours * theirs).sum((1, 2))
        / np.linalg.norm(ours, axis=(1, 2))
        / np.linalg.norm(theirs, axis=(1, 2))
    )
    assert np.median(cos) > 0.85 and cos[:20].min() > 0.8
    flip = np.array([-1.0, 1.0, 1.0])
    pairs = [(names.index(n), names.index(n[:-1] + "R")) for n in names if n.endswith("_L")]

    def antisymmetric(d: F) -> F:
        return np.stack([d[:, i] - d[:, j] * flip for i, j in pairs], axis=1)

    a_ours, a_theirs = antisymmetric(ours), antisymmetric(theirs)
    size = np.linalg.norm(a_theirs, axis=(1, 2))
    for k in np.argsort(-size)[:6]:  # the most asymmetric modes (9, 20, 45, ...)
        c = (a_ours[k] * a_theirs[k]).sum() / size[k] / np.linalg.norm(a_ours[k])
        assert c > 0.8, f"mode {k}: its asymmetry is mirrored ({c:.2f})"


@needs_shared
@pytest.mark.slow
def test_asset_equals_generator() -> None:
    built = build_mod.build(SOURCE)
    header, members = asset_mod.read(PACKAGED)
    for key in ("format", "version", "n_vertices", "n_modes", "encoding", "parts", "blocks",
                "triangles_digest", "vertices_digest", "attribution"):  # fmt: skip
        assert built.header[key] == header[key], key
    assert set(built.arrays) == set(members) - {"header"}
    for name, a in built.arrays.items():
        b = members[name]
        assert a.dtype == b.dtype and a.shape == b.shape, name
        if a.dtype.kind in "iu" and name != "modes":
            np.testing.assert_array_equal(a, b, err_msg=name)
    # the int8 modes may round the other way where a value sits on a half step
    assert np.abs(built.arrays["modes"].astype(int) - members["modes"].astype(int)).max() <= 1
    mean_step = float(np.abs(members["mean_mode"].astype(np.float64)).max()) * 2.0**-10
    np.testing.assert_allclose(built.arrays["mean_mode"].astype(np.float64),
                               members["mean_mode"].astype(np.float64), atol=mean_step)  # fmt: skip
    head = facers.load_generic()
    ours = asset_mod.decode(header, members, head.vertices)
    theirs = asset_mod.decode(built.header, built.arrays, head.vertices)
    step = float(members["mode_scale"].max())
    np.testing.assert_allclose(theirs, ours, atol=2 * step)


# --- the MAP fit ----------------------------------------------------------------------------


def _pitched(head: facers.Head, degrees: float) -> facers.Head:
    t = math.radians(degrees)
    rot = np.array([[1, 0, 0], [0, math.cos(t), -math.sin(t)], [0, math.sin(t), math.cos(t)]])
    v = head.vertices.astype(np.float64)
    c = 0.5 * (v.min(0) + v.max(0))
    return head.with_vertices((v - c) @ rot.T + c)


def _scene(
    prior: ShapePrior, head: facers.Head, rng: np.random.Generator, noise: float, n: int = 1500,
    w0: float | None = None,
) -> tuple[dict[str, Any], Constraints, F, F]:  # fmt: skip
    """A known person, posed and scaled, seen through constraints relative to eq. 1's mesh
    (``w0``: the mean mode's weight, mode 0 of a ``mean="ict"`` prior)."""
    v = head.vertices.astype(np.float64)
    o = 0.5 * (v.min(0) + v.max(0))
    w = np.zeros(prior.n_modes)
    w[:30] = rng.standard_normal(30)
    if w0 is not None:
        assert prior.mean_mode
        w[0] = w0
    scales = np.array([1.04, 1.0, 0.97])
    t = math.radians(0.8)
    rot = np.array([[math.cos(t), 0, math.sin(t)], [0, 1, 0], [-math.sin(t), 0, math.cos(t)]])
    shift = np.array([0.01, -0.015, 0.008])
    q = build_mod.similarity(prior.mean.astype(np.float64), v)[1]
    offsets = prior.offsets(w).astype(np.float64) @ q.T
    truth = o + shift + ((v - o + offsets) * scales) @ rot.T
    v1 = o + (v - o) * np.array([1.02, 1.0, 0.99])  # eq. 1's measures, a little off
    ids = rng.choice(len(v), n, replace=False)
    u = truth[ids] - v1[ids] + rng.normal(scale=noise, size=(n, 3))
    u[rng.random((n, 3)) < 0.5] = np.nan  # each view sees two components
    return ({"weights": w, "scales": scales, "rotation": rot, "translation": shift},
            Constraints(ids, u, np.ones(n)), v1, truth)  # fmt: skip


def test_map_fit_recovers_known_weights_scales_and_pose(
    prior: ShapePrior, head: facers.Head
) -> None:
    pitched = _pitched(head, 8.0)
    known, cons, v1, truth = _scene(prior, pitched, np.random.default_rng(3), noise=0.002)
    fit = prior.fit(pitched, cons, reference=v1, noise=0.002, correlated=False)
    assert isinstance(fit, PriorFit) and fit.rows == int(np.isfinite(cons.values).sum())
    np.testing.assert_allclose(fit.weights[:10], known["weights"][:10], atol=0.15)
    assert np.abs(fit.weights[30:]).max() < 0.5  # absent modes stay near the prior's 0
    np.testing.assert_allclose(fit.scales, known["scales"], atol=0.004)
    np.testing.assert_allclose(fit.rotation, known["rotation"], atol=0.003)
    err = np.sqrt(((fit.vertices - truth) ** 2).sum(1).mean())
    start = np.sqrt(((v1 - truth) ** 2).sum(1).mean())
    assert err < 0.003 < 0.1 * start
    assert fit.residual_rms < 0.003
    json.dumps(fit.to_json())


@pytest.mark.parametrize("w0", [0.6, -1.2, 2.0])
def test_map_fit_recovers_the_mean_mode_weight(
    ict_prior: ShapePrior, head: facers.Head, w0: float
) -> None:
    """A person ``generic + w₀·mean mode + Σ wᵢ·Bᵢ``, posed and scaled, seen through noisy
    rows: the fit (as the customization runs it, ``select_modes``) recovers w₀ and the first
    modes; without the mean mode (``mean="generic"``) the same rows are fitted worse."""
    pitched = _pitched(head, 8.0)
    known, cons, v1, truth = _scene(ict_prior, pitched, np.random.default_rng(11), noise=0.002,
                                    w0=w0)  # fmt: skip
    fit = ict_prior.fit(pitched, cons, reference=v1, noise=0.002, select_modes=True)
    assert fit.mean_mode and fit.to_json()["mean"] == "ict"
    assert fit.modes >= 30  # the person's modes (the first 30)
    assert abs(fit.weights[0] - w0) < 0.05, fit.weights[0]
    np.testing.assert_allclose(fit.weights[1:8], known["weights"][1:8], atol=0.3)
    err = float(np.sqrt(((fit.vertices - truth) ** 2).sum(1).mean()))
    generic = ShapePrior.load().fit(pitched, cons, reference=v1, noise=0.002, select_modes=True)
    assert not generic.mean_mode and generic.to_json()["mean"] == "generic"
    err_generic = float(np.sqrt(((generic.vertices - truth) ** 2).sum(1).mean()))
    assert err < 0.004 and err < 0.5 * err_generic, (err, err_generic)


def test_the_rows_choose_the_modes(prior: ShapePrior, head: facers.Head) -> None:
    """``select_modes``: a person of the prior seen through the rows is fitted with its modes;
    a head the prior's people do not explain (the generic head with a smooth local bump, as
    the synthetic subjects are) keeps eq. 1's head, nothing fitted."""
    rng = np.random.default_rng(7)
    known, cons, v1, _ = _scene(prior, head, rng, noise=0.002)
    fit = prior.fit(head, cons, reference=v1, noise=0.002, select_modes=True)
    assert fit.modes >= 30 and fit.to_json()["modes"] == fit.modes
    np.testing.assert_allclose(fit.weights[:10], known["weights"][:10], atol=0.3)
    v = head.vertices.astype(np.float64)
    bump = np.exp(-(((v - v[head.landmarks["nose_tip"]]) / 0.15) ** 2).sum(1))[:, None]
    other = v1 + 0.03 * bump * np.array([0.0, -0.5, 1.0])  # a longer, more prominent nose
    ids = np.asarray(cons.indices)
    u = np.where(np.isnan(np.asarray(cons.values)), np.nan,
                 other[ids] - v1[ids] + rng.normal(scale=0.002, size=(len(ids), 3)))  # fmt: skip
    kept = prior.fit(head, Constraints(ids, u, cons.noise), reference=v1, noise=0.002,
                     select_modes=True)  # fmt: skip
    assert kept.modes == 0 and kept.iterations == 0 and not kept.weights.any()
    np.testing.assert_array_equal(kept.vertices, v1.astype(np.float32))
    assert prior.fit(head, cons, reference=v1, noise=0.002).modes == prior.n_modes


def test_map_fit_is_robust_to_outliers(prior: ShapePrior, head: facers.Head) -> None:
    rng = np.random.default_rng(5)
    _, cons, v1, truth = _scene(prior, head, rng, noise=0.002)
    u = np.array(cons.values)
    bad = rng.random(len(u)) < 0.05
    u[bad] += rng.choice([-1.0, 1.0], size=(bad.sum(), 3)) * 0.08  # 5 % of rows far off
    fit = prior.fit(head, Constraints(cons.indices, u, cons.noise), reference=v1, noise=0.002,
                    correlated=False)  # fmt: skip
    plain = prior.fit(head, Constraints(cons.indices, u, cons.noise), reference=v1,
                      noise=0.002, correlated=False, robust=False)  # fmt: skip

    def err(f: PriorFit) -> float:
        return float(np.sqrt(((f.vertices - truth) ** 2).sum(1).mean()))

    assert err(fit) < 0.5 * err(plain) and err(fit) < 0.006
    assert fit.outliers >= 0.8 * np.isfinite(u[bad]).sum()


def test_map_fit_correlated_rows_weigh_as_one(prior: ShapePrior, head: facers.Head) -> None:
    """With residuals correlated as eq. 3's kernel, a dense cluster of rows weighs about as
    one measurement: the fit follows it less than when every row counts on its own."""
    v = head.vertices.astype(np.float64)
    chin = v[head.landmarks["chin"]]
    near = np.flatnonzero(np.linalg.norm(v - chin, axis=1) < 0.05)
    anchors = np.flatnonzero(np.abs(v[:, 1] - 0.6) < 0.004)  # a ring round the forehead
    ids = np.concatenate([near, anchors])
    u = np.zeros((len(ids), 3))
    u[: len(near)] = np.nan
    u[: len(near), 2] = 0.02  # the chin 0.02 forward, seen many times; the forehead stays
    cons = Constraints(ids, u, np.ones(len(ids)))
    moved = {}
    for correlated in (False, True):
        fit = prior.fit(head, cons, noise=0.03, correlated=correlated, rotate=False)
        moved[correlated] = float((fit.vertices[near, 2] - v[near, 2]).mean())
    assert 0.0 < moved[True] < 0.7 * moved[False]


def test_map_fit_without_constraints_is_eq1(prior: ShapePrior, head: facers.Head) -> None:
    v = head.vertices.astype(np.float64)
    v1 = 0.5 * (v.min(0) + v.max(0)) + (v - 0.5 * (v.min(0) + v.max(0))) * [1.05, 1.0, 0.95]
    fit = prior.fit(head, Constraints(np.zeros(0, np.int64), np.zeros((0, 3))), reference=v1)
    np.testing.assert_allclose(fit.vertices, v1, atol=1e-5)
    assert fit.rows == 0 and not fit.weights.any()


def test_map_fit_bad_input(prior: ShapePrior, head: facers.Head) -> None:
    cons = Constraints(np.array([0, 1]), np.zeros((2, 3)))
    with pytest.raises(facers.IndexRangeError, match=r"constraints\.indices"):
        prior.fit(head, Constraints(np.array([head.n_vertices]), np.zeros((1, 3))))
    with pytest.raises(facers.InputError, match="noise"):
        prior.fit(head, cons, noise=0.0)
    with pytest.raises(facers.InputError, match="sigma"):
        prior.fit(head, cons, sigma=-1.0)
    with pytest.raises(facers.InputError, match="n_modes"):
        prior.fit(head, cons, n_modes=101)
    with pytest.raises(facers.ShapeError, match="reference"):
        prior.fit(head, cons, reference=np.zeros((5, 3)))
    with pytest.raises(facers.ShapeError, match="head"):
        prior.fit(np.zeros((5, 3)), cons)


# --- bad basis files ------------------------------------------------------------------------


def _rewrite(tmp: Path, change: Any) -> Path:
    """A copy of the packaged file with ``change(header, members)`` applied."""
    header, members = asset_mod.read(PACKAGED)
    members = {k: np.array(v) for k, v in members.items() if k != "header"}
    change(header, members)
    out = tmp / "prior.npz"
    asset_mod.write(out, header, members)
    return out


def _set(key: str, value: Any) -> Any:
    def change(header: dict[str, Any], members: dict[str, Any]) -> None:
        header[key] = value

    return change


def _member(name: str, value: Any) -> Any:
    def change(header: dict[str, Any], members: dict[str, Any]) -> None:
        if value is None:
            del members[name]
        else:
            members[name] = value(members[name])

    return change


BAD = {
    "format": (_set("format", "something-else"), "not a 'facers-shape-prior' file"),
    "version": (_set("version", 99), "unsupported facers-shape-prior version 99"),
    "no modes": (_member("modes", None), "missing member 'modes'"),
    "modes dtype": (_member("modes", lambda a: a.astype(np.int16)), "member 'modes'"),
    "modes shape": (_member("modes", lambda a: a[:, :, :50]), "member 'modes'"),
    "index range": (_member("rows_indices", lambda a: a + 20000), "rows_indices"),
    "nan": (_member("mode_scale", lambda a: a * np.nan), "non-finite"),
    "block": (_member("block0_sources", lambda a: a[:-1]), "block0_matrix"),
    "other head": (_set("n_vertices", 1000), "member 'rows_indptr'"),
    "other triangles": (_set("triangles_digest", "0" * 32), "other triangles"),
    "no mean mode": (_member("mean_mode", None), "missing member 'mean_mode'"),
    "mean mode shape": (_member("mean_mode", lambda a: a[:-1]), "member 'mean_mode'"),
    "mean mode dtype": (_member("mean_mode", lambda a: a.astype(np.int8)), "member 'mean_mode'"),
    "mean mode nan": (_member("mean_mode", lambda a: a * np.float16(np.nan)), "non-finite"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_basis_files_raise(tmp_path: Path, case: str) -> None:
    change, message = BAD[case]
    path = _rewrite(tmp_path, change)
    with pytest.raises(facers.FacersIOError, match=message) as info:
        ShapePrior.load(path)
    assert str(path) in str(info.value)


def _version_1(header: dict[str, Any], members: dict[str, Any]) -> None:
    """The packaged file as version 1 wrote it (main 0dc7448's): no mean mode."""
    header["version"] = 1
    del members["mean_mode"]


def test_a_version_1_file_loads_without_the_mean_mode(tmp_path: Path, prior: ShapePrior) -> None:
    """A version-1 file (no mean mode) still loads with ``mean="generic"``, the very basis
    (the fit with ``prior_mean="generic"`` is main's); ``mean="ict"`` from it is refused with
    a FacersIOError naming the file, not fitted without the mean mode silently."""
    path = _rewrite(tmp_path, _version_1)
    old = ShapePrior.load(path)
    assert not old.mean_mode and old.n_modes == prior.n_modes
    np.testing.assert_array_equal(old.modes, prior.modes)
    with pytest.raises(facers.FacersIOError, match="no mean mode") as info:
        ShapePrior.load(path, mean="ict")
    assert str(path) in str(info.value)


def test_corrupt_truncated_and_missing_files_raise(tmp_path: Path) -> None:
    garbage = tmp_path / "garbage.npz"
    garbage.write_bytes(b"not a zip at all" * 100)
    truncated = tmp_path / "truncated.npz"
    truncated.write_bytes(PACKAGED.read_bytes()[: PACKAGED.stat().st_size // 2])
    flipped = tmp_path / "flipped.npz"
    data = bytearray(PACKAGED.read_bytes())
    with zipfile.ZipFile(PACKAGED) as z:
        info = z.getinfo("modes.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    for i in range(start + 100, start + 200):  # inside the deflated modes
        data[i] ^= 0xFF
    flipped.write_bytes(bytes(data))
    for path in (garbage, truncated, flipped, tmp_path / "missing.npz"):
        with pytest.raises(facers.FacersIOError) as exc:
            ShapePrior.load(path)
        assert str(path) in str(exc.value)


def test_mismatched_head_raises(tmp_path: Path, head: facers.Head) -> None:
    small = facers.Head(
        head.vertices[:100], np.array([[0, 1, 2]]), {}, {}, {}, {}, [],
        facers.head.Jaw(pivot=head.jaw.pivot, weights=head.jaw.weights[:100]),
    )  # fmt: skip
    with pytest.raises(facers.FacersIOError, match="100"):
        ShapePrior.load(PACKAGED, head=small)


# --- in the customization -------------------------------------------------------------------


@pytest.mark.slow
def test_customize_with_the_prior(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    sub = facers.synthetic_subject(2, size=512)
    chosen = facers.customize(sub.front, sub.left, sub.right, prior="ict", texture=False)
    # a synthetic subject is not one of the prior's people: its rows choose eq. 1's head (the
    # paper's fit, weights 0; tests/test_customize.py has the error)
    assert chosen.report["prior"]["modes"] == 0 and not chosen.prior_weights.any()
    # every mode fitted, as on real photos (the rows there choose them all)
    from facers.prior import model as prior_model

    monkeypatch.setattr(prior_model, "_select_modes", lambda rows, *_: rows.bq.shape[2])
    face = facers.customize(sub.front, sub.left, sub.right, prior="ict", texture=False)
    report = face.report["prior"]
    # the mean mode's weight first (prior_mean="ict", the default), then ICT's 100
    assert report["model"] == "ict" and report["mean"] == "ict" and len(report["weights"]) == 101
    assert report["modes"] == 101
    assert report["rows"] > 100 and report["residual_rms"] < 0.02
    # the weights go into the .face file: a typed member at full precision (version 5), the
    # report keeps them rounded for people
    assert face.prior_weights is not None and face.prior_weights.dtype == np.float64
    assert np.allclose(face.prior_weights, report["weights"], atol=1e-6)
    assert not np.array_equal(face.prior_weights, np.round(face.prior_weights, 6))
    path = face.save(tmp_path / "p.face")
    with np.load(path, allow_pickle=False) as z:
        assert np.array_equal(z["prior_weights"], face.prior_weights)
    loaded = facers.load(path)
    assert loaded.report["prior"]["weights"] == report["weights"]
    assert loaded.prior_weights is not None
    assert np.array_equal(loaded.prior_weights, face.prior_weights)
    t = face.triangles
    v = face.vertices.astype(np.float64)
    assert ((_normals(v, t) * _normals(facers.load_generic().vertices.astype(np.float64), t))
            .sum(1) <= 0).sum() == 0  # fmt: skip
    assert np.isfinite(face.pose("happy")).all()
    # without the mean mode: ICT's 100 weights, as every file before it had (they load and
    # pose the same way: the .face file's K is free, the report names the mean)
    generic = facers.customize(sub.front, sub.left, sub.right, prior_mean="generic",
                               texture=False)  # fmt: skip
    assert generic.report["prior"]["mean"] == "generic"
    assert generic.prior_weights is not None and len(generic.prior_weights) == 100
    old = facers.load(generic.save(tmp_path / "generic.face"))
    assert old.prior_weights is not None and len(old.prior_weights) == 100
    assert np.isfinite(old.pose("happy")).all()
    with pytest.raises(facers.InputError, match="prior_mean"):
        facers.customize(sub.front, sub.left, sub.right, prior_mean="mean", texture=False)
    none = facers.customize(sub.front, sub.left, sub.right, prior="none", texture=False)
    assert none.report["prior"] == {"model": "none"} and none.prior_weights is None
    # it morphs with a face fitted without the prior, and exports rigged
    half = facers.morph(loaded, none, 0.5)
    assert np.isfinite(half.pose("surprise")).all()
    from facers.cli import main

    assert main(["export", str(path), "--preset", "happy", "-o", str(tmp_path / "p.glb")]) == 0
    assert (tmp_path / "p.glb").stat().st_size > 100_000
    with pytest.raises(facers.InputError, match="prior"):
        facers.customize(sub.front, sub.left, sub.right, prior="pca", texture=False)


FRLL50_021 = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll50" / "021"


def _diagonal_excess(v: NDArray[Any], lm: dict[str, int]) -> float:
    """How far the back of the head's 45° diagonals reach beyond the ellipse through its width
    and depth (about the ears' plane), on the slice midway between the eyes and the head top:
    the ratio of the support at ±135° to the ellipse's, minus 1."""
    v = np.asarray(v, np.float64)
    top = v[lm["head_top"], 1]
    eye = np.mean([v[lm[k], 1] for k in ("eye_outer_L", "eye_outer_R")])
    ear_z = np.mean([v[lm[k], 2] for k in ("ear_top_L", "ear_top_R", "ear_bottom_L",
                                           "ear_bottom_R")])  # fmt: skip
    height = top - v[lm["chin"], 1]
    s = v[np.abs(v[:, 1] - (eye + top) / 2) < 0.01 * height]
    b = s[s[:, 2] < ear_z] - np.array([v[lm["nose_tip"], 0], 0.0, ear_z])
    a, d = np.abs(b[:, 0]).max(), -b[:, 2].min()
    diag = max((b[:, 0] * sx - b[:, 2]).max() for sx in (1.0, -1.0)) / math.sqrt(2.0)
    return float(diag / math.sqrt((a * a + d * d) / 2.0) - 1.0)


@pytest.mark.skipif(not (FRLL50_021 / "front.jpg").is_file(), reason="FRLL-50 not present")
def test_the_prior_is_fitted_again_with_the_rows_that_hold_the_cranium_in(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """FRLL-50 021 (bald): the prior's cranium came out beyond the profiles' silhouettes, the
    rows that hold it in pulled its back and sides in, and eq. 3 (local, σ 0.1 of the head
    height) left the diagonals between them where they were: the back of the head 6 % beyond
    the ellipse through its width and depth at ±45°. Fitted again with those rows the prior
    reshapes the whole cranium (2 %). Measured without the mean mode (``prior_mean="generic"``):
    with it, the default, the prior's cranium is ICT's mean person's and stays in (0.9 %
    without the refit, 1.5 % with it, 2026-12-25)."""
    import facers.fit.deformation as deformation

    photos = [FRLL50_021 / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    excess = {}
    for refit in (False, True):
        monkeypatch.setattr(deformation, "PRIOR_REFIT", refit)
        face = facers.customize(*photos, prior_mean="generic", texture=False)
        assert face.prior_weights is not None
        excess[refit] = _diagonal_excess(face.skull, face.landmarks)
    assert excess[False] > 0.045, excess
    assert excess[True] < 0.035, excess
    face = facers.customize(*photos, texture=False)  # the mean mode, refit on
    assert face.report["prior"]["mean"] == "ict"
    assert _diagonal_excess(face.skull, face.landmarks) < 0.035


@pytest.mark.skipif(not (FRLL50_021 / "front.jpg").is_file(), reason="FRLL-50 not present")
def test_without_the_mean_mode_the_fit_is_the_version_1_prior_s(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """``prior_mean="generic"`` fits FRLL-50 021 as with a version-1 file (main 0dc7448's
    ``ict_prior.npz``, no mean mode; against that commit's own fit of 021 bit for bit,
    2026-12-25): the same basis, read into another array, moves float32's last bits (1e-7);
    the default (the mean mode) fits another head, with 101 weights."""
    import facers.prior.model as model

    photos = [FRLL50_021 / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    generic = facers.customize(*photos, prior_mean="generic", texture=False)
    old = ShapePrior.load(_rewrite(tmp_path, _version_1))
    with monkeypatch.context() as m:
        m.setattr(model.ShapePrior, "load", classmethod(lambda cls, *a, **k: old))
        v1_fit = facers.customize(*photos, prior_mean="generic", texture=False)
    np.testing.assert_allclose(generic.vertices, v1_fit.vertices, rtol=0, atol=1e-5)
    assert generic.prior_weights is not None and v1_fit.prior_weights is not None
    np.testing.assert_allclose(generic.prior_weights, v1_fit.prior_weights, rtol=0, atol=1e-4)
    mean = facers.customize(*photos, texture=False)
    assert mean.prior_weights is not None and len(mean.prior_weights) == 101
    assert 0.2 < mean.prior_weights[0] < 1.0  # measured 0.70
    assert np.abs(mean.vertices - generic.vertices).max() > 0.01
