"""texture, the atlas's joins between the front photo and a profile (issue 19): a profile whose
features disagree with the front photo's gives them nothing (no second lip or lid line from
45°), and the blend's widest bands do not stop at the guards that keep a profile's features
off the middle of the face (no hard edge on the cheek beside the nose)."""

from __future__ import annotations

import cv2
import facers
import numpy as np
import pytest
from facers.face import Face
from facers.fit import customize
from facers.fit.truth import subject_keypoints
from facers.texture import blend as blend_module
from facers.texture import selection as selection_module
from facers.texture.blend import WIDE_STEPS, band_weight_levels
from facers.texture.compose import _topology, compose
from facers.texture.delight import face_vertices
from facers.texture.selection import CONSISTENT, INCONSISTENT, consistency

SIZE = 512


@pytest.fixture(scope="module")
def face() -> Face:
    sub = facers.synthetic_subject(3, size=SIZE)
    return customize(
        sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
    )


def test_consistency_fades_the_more_oblique_photo_where_they_disagree() -> None:
    """Where the right profile's band-pass colours differ from the front's by far more than
    they usually do, the photo seeing the surface more obliquely gets factor 0 and the other
    1; where both see it alike, each half; where they agree, both 1 (the left profile,
    agreeing everywhere, keeps 1)."""
    rng = np.random.default_rng(0)
    n = 400
    features = rng.normal(0.0, 2.0, (3, n, 3))
    features[1] = features[0] + rng.normal(0.0, 1.0, (n, 3))
    features[2] = features[0] + rng.normal(0.0, 1.0, (n, 3))
    ghost = np.arange(n) < 30
    features[2, ghost] += 60.0  # a dark line in the right profile the front does not show
    allowed = np.ones((3, n))
    allowed[1, :30] = 0.0  # the left profile does not see the right cheek
    cos = np.full((3, n), 0.6)
    cos[2, :10] = 0.3  # the profile oblique: it gives way
    cos[0, 10:20] = 0.3  # the front oblique: the front gives way
    out = consistency(allowed, features, np.ones((3, 3)), cos)
    assert np.all(out[2, :10] == 0.0) and np.all(out[0, :10] == 1.0)
    assert np.all(out[0, 10:20] == 0.0) and np.all(out[2, 10:20] == 1.0)
    np.testing.assert_allclose(out[:, 20:30][[0, 2]], 0.5)
    assert np.median(out[2, ~ghost]) == 1.0 and np.mean(out[2, ~ghost]) > 0.95
    assert np.mean(out[1]) > 0.95
    # the disagreement's scale is the subject's own: ten times larger differences everywhere
    # give the same factors
    np.testing.assert_allclose(consistency(allowed, 10 * features, np.ones((3, 3)), cos), out)
    # where the front photo may not texture, nothing changes
    allowed[0, :30] = 0.0
    assert np.all(consistency(allowed, features, np.ones((3, 3)), cos)[2, :30] == 1.0)
    assert CONSISTENT < INCONSISTENT


def _ghost_contrast(face: Face, painted: dict[str, np.ndarray], patch: np.ndarray) -> float:
    """How much darker the texture is at the ``patch`` vertices (bool (N,)) made from the
    ``painted`` photos than from the face's own: the mean over the patch's texels of the
    grey level lost."""
    plain, ghost = compose(face), compose(face, painted)
    atlas = plain.atlas
    rows = np.flatnonzero(patch[atlas.vertex])
    h, w = plain.image.shape[:2]
    xy = np.asarray(atlas.uv[rows], np.float64) * [w, h] - 0.5
    c = np.clip(np.round(xy[:, 0]).astype(int), 0, w - 1)
    r = np.clip(np.round(xy[:, 1]).astype(int), 0, h - 1)
    grey = [img[r, c].astype(np.float64).mean(axis=1) for img in (plain.image, ghost.image)]
    return float(np.mean(grey[0] - grey[1]))


def test_a_profile_feature_the_front_does_not_show_leaves_no_ghost(
    face: Face, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A dark spot painted into the right profile on the cheek where it sees the surface more
    obliquely than the front photo, which shows plain skin there (what a profile's lip or lid
    line is where the fitted surface and the profile disagree): with the consistency test it
    leaves less than a third of the contrast it leaves without it (the test can fail)."""
    composed = compose(face)
    allowed, cos = composed.allowed, composed.samples.cos
    both = (allowed[0] > 0.3) & (allowed[2] > 0.3) & face_vertices(face)
    # textured by the profile, which sees it more obliquely (both photos face it squarely
    # enough for full weight; the profiles are preferred, :data:`.selection.PREFERENCE`)
    both &= (cos[2] < cos[0]) & (composed.label == 2)
    print("candidates", int(both.sum()))
    assert both.sum() > 30
    v = np.asarray(face.vertices, np.float64)
    centre = v[both][np.argmin(np.linalg.norm(v[both] - v[both].mean(axis=0), axis=1))]
    patch = both & (np.linalg.norm(v - centre, axis=1) < 0.05)
    assert patch.sum() >= 5
    right = np.array(face.photos["right"], copy=True)
    for x, y in composed.samples.pixels[2][patch]:
        cv2.circle(right, (round(x), round(y)), 4, (20, 20, 20), -1)
    painted = {"front": face.photos["front"], "left": face.photos["left"], "right": right}
    with_test = _ghost_contrast(face, painted, patch)
    monkeypatch.setattr(selection_module, "CONSISTENT", 1e6)
    monkeypatch.setattr(selection_module, "INCONSISTENT", 2e6)
    without = _ghost_contrast(face, painted, patch)
    print(f"ghost contrast: with the test {with_test:.1f}, without {without:.1f} grey levels")
    assert without > 20.0
    assert with_test < without / 3


def test_the_wide_bands_do_not_stop_at_a_profile_guard(face: Face) -> None:
    """Across the edges where only the right profile's guards end (the middle of the face, its
    profile line, its ear's ring: it sees the person on both sides), its weight in the widest
    band changes by little (a diffused mask's step: 95th percentile at most 0.1); gated by
    the guards themselves (``wide`` not given, as before), it jumps (the test can fail)."""
    composed = compose(face)
    topo = _topology(np.asarray(face.triangles, np.int64), face.n_vertices)
    assert composed.samples.wide is not None
    wide = composed.samples.wide > 0
    e = topo.edges
    guard = composed.allowed[2] > 0
    cut = (guard[e[:, 0]] != guard[e[:, 1]]) & wide[2, e[:, 0]] & wide[2, e[:, 1]]
    for k in (0, 1):  # the other photos' gates the same on both sides
        cut &= (wide[k, e[:, 0]] == wide[k, e[:, 1]]) & (
            (composed.allowed[k, e[:, 0]] > 0) == (composed.allowed[k, e[:, 1]] > 0)
        )
    assert cut.sum() > 10

    def jump(levels: list[np.ndarray]) -> float:
        w = levels[-1][2]
        return float(np.percentile(np.abs(w[e[cut, 0]] - w[e[cut, 1]]), 95))

    label, allowed = composed.label, composed.allowed
    smooth = jump(list(band_weight_levels(label, allowed, topo.step, composed.samples.wide)))
    hard = jump(list(band_weight_levels(label, allowed, topo.step)))
    print(f"widest band's jump at the guards ({cut.sum()} edges): {smooth:.3f} (wide), "
          f"{hard:.3f} (guards)")  # fmt: skip
    assert smooth <= 0.1 < hard
    assert blend_module.BAND_STEPS[-1] >= WIDE_STEPS


def _strip(n: int = 12) -> tuple[np.ndarray, np.ndarray]:
    """A strip of 2 × ``n`` vertices (two rows, columns 0..n-1) in triangles: its edges (each
    once) and the vertex adjacency."""
    from facers.texture.fill import vertex_graph

    tris = []
    for c in range(n - 1):
        a, b, d, e = c, c + 1, n + c, n + c + 1
        tris += [(a, b, d), (b, e, d)]
    t = np.array(tris, np.int64)
    topo = _topology(t, 2 * n)
    assert topo.adjacency.shape == vertex_graph(t, 2 * n).shape
    return topo.edges, topo.adjacency


def test_a_join_no_band_can_blend_is_bridged_by_the_fill() -> None:
    """Where neither photo may give the other's side anything (no band of the spline can mix
    them: a bare join, as where the profiles meet on a ridge at the back of the head), the
    fill's confidence is 0 at the join and grows back over BARE_JOIN_RINGS rings; where the
    photos overlap it is left alone."""
    from facers.texture.compose import BARE_JOIN_RINGS, _bare_join_confidence

    n = 12
    edges, adjacency = _strip(n)
    col = np.concatenate([np.arange(n), np.arange(n)])
    label = np.where(col < n // 2, 1, 2).astype(np.int64)
    allowed = np.zeros((3, 2 * n))
    allowed[1, label == 1] = 1.0
    allowed[2, label == 2] = 1.0
    got = _bare_join_confidence(label, allowed, allowed.copy(), edges, adjacency)
    ring = np.where(col < n // 2, n // 2 - 1 - col, col - n // 2)
    want = np.where(ring < BARE_JOIN_RINGS, (ring / BARE_JOIN_RINGS) ** 2, 1.0)
    np.testing.assert_allclose(got, want)
    # the right photo may texture the left side's last columns as well: the spline blends
    overlap = allowed.copy()
    overlap[2, (col >= n // 2 - 2) & (col < n // 2)] = 0.5
    assert np.all(_bare_join_confidence(label, overlap, allowed, edges, adjacency) == 1.0)
    # ... or only give its widest bands there: they blend the exposure, still no bare join
    assert np.all(_bare_join_confidence(label, allowed, overlap, edges, adjacency) == 1.0)


def test_a_bare_join_with_a_jump_is_hidden(face: Face, monkeypatch: pytest.MonkeyPatch) -> None:
    """The front|left join made bare (each photo may give the other's side nothing, in no
    band) and the left profile 15 % brighter after de-lighting: the fill bridging the join
    keeps its seam ratio within the issue's third; a plain fill (BARE_JOIN_RINGS 0) does not
    (the test can fail). Measured 2026-12-25 on seed 3 at 512²: 0.19 against 0.35."""
    import dataclasses

    from facers.texture import compose as compose_module
    from facers.texture.delight import apply_gain, shading_choice
    from facers.texture.measure import atlas_seam_ratios

    photos, _, _ = shading_choice(face, None, sheen=True)
    assert photos is not None
    photos = dict(photos)
    photos["left"] = apply_gain(photos["left"], np.full(photos["left"].shape[:2], 1.15, np.float32))
    first = compose(face, photos).label.copy()
    sample = compose_module.view_samples

    def bare(f: Face, silhouettes: dict | None = None) -> object:
        vs = sample(f, silhouettes)
        weight, wide = vs.weight.copy(), vs.wide.copy()
        for k, other in ((0, 1), (1, 0)):
            weight[k, first == other] = 0.0
            wide[k, first == other] = 0.0
        return dataclasses.replace(vs, weight=weight, wide=wide)

    monkeypatch.setattr(compose_module, "view_samples", bare)
    bridged = atlas_seam_ratios(face, compose(face, photos))["front|left"]
    monkeypatch.setattr(compose_module, "BARE_JOIN_RINGS", 0)
    plain = atlas_seam_ratios(face, compose(face, photos))["front|left"]
    print(f"bare front|left join: bridged {bridged:.3f}, plain fill {plain:.3f}")
    assert bridged <= 1 / 3 < plain
