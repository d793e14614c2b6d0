"""texture, the default atlas method: the fixed layout per topology, the per-vertex views (the
z-buffer, the ears, the middle of the face), the seams at every join (and that a plain join
fails their test), skin not clothing on the neck, the fill, morphs between textured faces, bad
input. (The paper's eye-corner mosaic: ``test_texture.py``.)"""

from __future__ import annotations

import facers
import numpy as np
import pytest
from facers.errors import InputError
from facers.face import Face
from facers.fit import customize
from facers.fit.mesh import component
from facers.fit.truth import subject_keypoints
from facers.texture import apply_texture, atlas_for, atlas_seam_ratios, faithfulness
from facers.texture import blend as blend_module
from facers.texture.compose import compose
from facers.texture.delight import photo_camera
from facers.texture.selection import NONE
from facers.texture.views import VIEWS, front_core, person_mask, view_samples

SIZE = 512
#: The issue's bound on every join's seam ratio (blended jump over the plain join's).
SEAM_MAX = 1 / 3


def _fit(seed: int, exposure: bool = False) -> Face:
    sub = facers.synthetic_subject(seed, size=SIZE, exposure=exposure)
    return customize(
        sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
    )


@pytest.fixture(scope="module")
def face() -> Face:
    """A synthetic subject whose photos differ in exposure (so every join has a jump to hide)."""
    return _fit(3, exposure=True)


@pytest.fixture(scope="module")
def other() -> Face:
    return _fit(5)


def test_layout_is_fixed_per_topology(face: Face, other: Face) -> None:
    """Two faces fitted on the generic head share one layout (made from the generic head):
    eq. 9 pairs their texels trivially. The uv lie in [0, 1] and no triangle is flipped."""
    a, b = atlas_for(face), atlas_for(other)
    assert a is b
    assert a.uv_triangles.shape == face.triangles.shape
    assert np.all((a.uv >= 0) & (a.uv <= 1))
    # every corner row maps back to its mesh vertex
    assert np.array_equal(a.vertex[a.uv_triangles], np.asarray(face.triangles))
    p = a.uv[a.uv_triangles].astype(np.float64)
    area = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 2, 0] - p[:, 0, 0]) * (
        p[:, 1, 1] - p[:, 0, 1]
    )
    big = np.abs(area) > 1e-9
    # one orientation for every island (uv v grows downwards: the sign is the same everywhere)
    assert (np.sign(area[big]) == np.sign(np.median(area[big]))).all()


def test_apply_texture_defaults_to_the_atlas(face: Face) -> None:
    apply_texture(face)
    r = face.report["texture"]
    assert r["method"] == "atlas" and r["islands"] == atlas_for(face).islands
    assert face.texture is not None and face.texture.dtype == np.uint8
    assert (face.texture.shape[1], face.texture.shape[0]) == (r["width"], r["height"])
    assert face.uv is not None and face.uv_triangles is not None
    assert np.array_equal(face.uv, atlas_for(face).uv)
    assert r["seconds"] > 0
    with pytest.raises(InputError, match="method"):
        apply_texture(face, method="collage")


def test_front_render_reproduces_the_photos(face: Face) -> None:
    """Rendered through each photo's camera, the face region reproduces that photo (synthetic
    subject: the fit is nearly exact; measured 2026-12-23 at 512²: about 29–31 dB)."""
    apply_texture(face)
    got = faithfulness(face)
    print("atlas PSNR", {k: round(v, 1) for k, v in got.items()})
    assert min(got.values()) > 25.0


def test_views_z_buffer_ears_and_middle(face: Face) -> None:
    vs = view_samples(face)
    # the back of the head is hidden from the front camera, the face is not
    v = np.asarray(face.vertices)
    back = v[:, 2] < np.percentile(v[:, 2], 5)
    assert vs.weight[0, back].max() == 0.0
    assert vs.hidden[0, face.landmarks["nose_tip"]] == np.False_
    # the ears take nothing from the front photo, the middle of the face nothing from a profile
    ears = np.zeros(face.n_vertices, bool)
    for line in ("ear_L", "ear_R"):
        ears |= component(face, int(np.asarray(face.feature_lines[line])[0]))
    assert ears.any() and vs.weight[0, ears].max() == 0.0
    core = front_core(face)
    assert core[face.landmarks["nose_tip"]] and core[face.landmarks["upper_lip_mid"]]
    assert vs.weight[1:, core & (vs.weight[0] > 0)].max() == 0.0


def test_seams_are_hidden_and_a_plain_join_fails(
    face: Face, monkeypatch: pytest.MonkeyPatch
) -> None:
    """At every join the blended jump is at most a third of the plain join's. The same measure
    on a texture whose photo masks are not blurred (every band switches photos at the join)
    fails the bound: the test can fail."""
    composed = compose(face)
    ratios = atlas_seam_ratios(face, composed)
    print("seam ratios", {k: round(v, 3) for k, v in ratios.items()})
    assert {"front|left", "front|right"} <= set(ratios)
    assert max(ratios.values()) <= SEAM_MAX
    monkeypatch.setattr(blend_module, "BAND_STEPS", (0,) * len(blend_module.BAND_STEPS))
    plain = compose(face)
    assert np.array_equal(plain.label, composed.label)  # the same joins
    hard = atlas_seam_ratios(face, plain)
    print("plain join ratios", {k: round(v, 3) for k, v in hard.items()})
    # measured 2026-12-23: blended 0.05 / 0.16, unblurred 0.39 / 0.41 (not 1: the coarse bands
    # are per vertex, so even unblurred masks ramp across the triangles a join runs through)
    assert min(hard[k] for k in ratios) > SEAM_MAX


def test_neck_is_skin_not_clothing() -> None:
    """Below the chin the photos show a white shirt: the neck there takes no colour from it
    and continues the skin above (rendered through the front camera, the shirt rows of the
    neck keep the skin's colour, not the shirt's)."""
    sub = facers.synthetic_subject(7, size=SIZE)
    fit = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False)
    v = np.asarray(fit.vertices)
    chin = v[fit.landmarks["chin"], 1]
    neck = (v[:, 1] < chin - 0.25) & (v[:, 1] > v[:, 1].min() + 0.05)
    photos = {}
    for view in VIEWS:
        img = np.array(fit.photos[view])
        rows = photo_camera(fit, view).project(v[neck])[:, 1]
        top = int(rows.min())
        mask = np.zeros(img.shape[:2], bool)
        mask[top:] = True
        backdrop = img[2, 2].astype(np.float64)
        person = np.linalg.norm(img - backdrop, axis=2) > 30.0
        img[mask & person] = (245, 245, 242)
        photos[view] = img
    shirt = Face(fit, photos, fit.projection, fit.report)
    composed = compose(shirt)
    skin_colour = composed.vertex_colour[fit.landmarks["chin"]]
    got = composed.vertex_colour[neck]
    print("skin", skin_colour.round(), "neck median", np.median(got, axis=0).round())
    # every photo showing the shirt gives the neck nothing, and the fill is skin, not white
    assert composed.allowed[:, neck].max(axis=0).mean() < 0.1
    white = np.array([245.0, 245.0, 242.0])
    med = np.median(got, axis=0)
    assert np.linalg.norm(med - skin_colour) < np.linalg.norm(med - white)


def test_person_mask_drops_the_backdrop() -> None:
    """Backdrop pixels inside the foreground (between hair strands) are not the person."""
    img = np.full((60, 60, 3), 200, np.uint8)
    img[10:50, 10:50] = (90, 60, 50)  # hair
    img[20:24, 20:40] = (201, 199, 200)  # the backdrop seen through it
    fg = np.zeros((60, 60), bool)
    fg[10:50, 10:50] = True
    got = person_mask(img, fg)
    assert not got[20:24, 20:40].any()
    assert got[30:45, 15:45].all() and not got[:10].any()


def test_every_vertex_is_coloured(face: Face) -> None:
    """What no photo sees (label NONE: the back of the head, under the chin) is filled from
    its surroundings: finite colours within the photos' range, none black."""
    composed = compose(face)
    assert (composed.label == NONE).any()
    col = composed.vertex_colour
    assert np.isfinite(col).all()
    unseen = col[composed.label == NONE]
    assert unseen.min() >= -1.0 and unseen.max() <= 256.0
    assert unseen.mean() > 20.0


def test_morphs_between_textured_faces(face: Face, other: Face) -> None:
    """eq. 9 between two atlas faces, and between an atlas face and a mosaic face (different
    per-corner layouts), gives a textured face that renders."""
    a = apply_texture(Face(face, face.photos, face.projection, dict(face.report)))
    b = apply_texture(Face(other, other.photos, other.projection, dict(other.report)))
    c = apply_texture(
        Face(other, other.photos, other.projection, dict(other.report)), method="mosaic"
    )
    for x, y in ((a, b), (a, c), (c, a)):
        half = facers.morph(x, y, 0.5)
        assert half.texture is not None and half.uv is not None
        img = facers.render(half, size=128)
        assert img.shape == (128, 128, 3) and img.std() > 5
