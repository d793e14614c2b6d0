"""The photos' light (facers.texture.delight): one studio light in the camera frame shared by
the three photos, each photo's exposure, the automatic choice, and what de-lighting buys at the
three-quarter views no photo shows."""

from __future__ import annotations

import dataclasses
import math

import cv2
import facers
import facers.evaluate as ev
import numpy as np
import pytest
from facers.face import Face
from facers.fit import customize
from facers.fit.truth import subject_keypoints
from facers.render import depth_map
from facers.synthetic import STUDIO_LIGHT
from facers.texture import apply_texture, estimate_lights, faithfulness, shading_errors
from facers.texture import delight as dl

SIZE = 512


@pytest.fixture(scope="module")
def subject() -> facers.SyntheticSubject:
    return facers.synthetic_subject(3, size=SIZE)


@pytest.fixture(scope="module")
def fitted(subject: facers.SyntheticSubject) -> Face:
    s = subject
    return customize(s.front, s.left, s.right, keypoints=subject_keypoints(s), texture=False)


def _copy(face: Face) -> Face:
    return Face(face, face.photos, face.projection, dict(face.report),
                prior_weights=face.prior_weights, hair=face.hair)  # fmt: skip


def test_one_light_for_the_three_photos(subject: facers.SyntheticSubject, fitted: Face) -> None:
    """The synthetic studio's light moves with its camera (as a person turning in front of one
    camera and its lights): the three photos get one direction, the light's shape (ambient
    against diffuse) from the front photo, and each profile its exposure. Measured on seed 3
    at 512²: the direction within 0.7° of STUDIO_LIGHT's, ambient / diffuse 1.27 (true
    1.23), the profiles' gains 1.047 and 1.017 against the front (true 1.036 and 1.024)."""
    lights = estimate_lights(fitted)
    assert lights is not None
    assert lights["left"].direction == lights["front"].direction == lights["right"].direction
    true = np.asarray(STUDIO_LIGHT.direction, np.float64)
    true /= np.linalg.norm(true)
    angle = math.degrees(math.acos(float(np.clip(np.dot(lights["front"].direction, true), -1, 1))))
    assert angle < 3.0
    shape = lights["front"].ambient / lights["front"].diffuse
    assert shape == pytest.approx(STUDIO_LIGHT.ambient / STUDIO_LIGHT.diffuse, rel=0.1)
    gains = {v: float(np.mean(subject.appearance["gains"][v])) for v in ("front", "left", "right")}
    for view in ("left", "right"):
        got = lights[view].diffuse / lights["front"].diffuse
        assert got == pytest.approx(gains[view] / gains["front"], abs=0.03)
        # one light: the same shape in every photo
        assert lights[view].ambient / lights[view].diffuse == pytest.approx(shape)


def test_too_few_vertices_seen_gives_no_light(fitted: Face) -> None:
    """A photo that sees fewer than LIGHT_MIN_VERTICES of the face region gives no estimate
    (the texture then keeps the photos' shading)."""
    views = dl._Views.of(fitted)
    for view in ("front", "left"):
        seen = dict(views.seen)
        seen[view] = np.zeros_like(seen[view])
        assert estimate_lights(fitted, dataclasses.replace(views, seen=seen)) is None


def test_choice_is_not_decided_by_a_few_misregistered_vertices(fitted: Face) -> None:
    """shading_errors are medians: a twentieth of the vertices showing the backdrop in one
    photo (a fitted point a little off the person's outline) leaves the choice as it was."""
    views = dl._Views.of(fitted)
    lights = estimate_lights(fitted, views)
    assert lights is not None
    baked, delit = shading_errors(fitted, lights, views)
    assert delit < 0.5 * baked
    rng = np.random.default_rng(0)
    colours = dict(views.colours)
    off = rng.random(fitted.n_vertices) < 0.05
    colours["left"] = colours["left"].copy()
    colours["left"][off] = 230.0
    b2, d2 = shading_errors(fitted, lights, dataclasses.replace(views, colours=colours))
    assert d2 < (1.0 - dl.DELIGHT_GAIN) * b2
    assert b2 == pytest.approx(baked, rel=0.25) and d2 == pytest.approx(delit, rel=0.25)


def test_delit_atlas_holds_at_the_three_quarter_views(
    subject: facers.SyntheticSubject, fitted: Face
) -> None:
    """What the light buys where no photo looks: at ±45° (the subject's own three-quarter
    photos, ev.synthetic_photo) the baked atlas shows each part of the face as lit head-on by
    the photo it came from; de-lit (chosen automatically) and rendered with the profile's
    light, it agrees with the photo. Measured on seed 3 at 512²: NCC 0.31 / 0.61 baked,
    0.97 / 0.95 de-lit. Every input camera still reproduces its photo at 25 dB."""
    ncc = {}
    for option in (False, None):
        face = apply_texture(_copy(fitted), delight=option)
        ncc[option] = [
            ev.evaluate_three_quarter(face, ev.synthetic_photo(subject, 45.0 * sign), view).ncc
            for view, (sign, _) in ev.THREE_QUARTER_VIEWS.items()
        ]
        if option is None:
            assert face.report["texture"]["shading"]["mode"] == "delit"
            assert min(faithfulness(face).values()) >= 25.0
    print(f"NCC at ±45°: baked {ncc[False]}, de-lit {ncc[None]}")
    assert min(ncc[None]) >= 0.9
    assert min(b - a for a, b in zip(ncc[False], ncc[None], strict=True)) >= 0.2


def test_a_sheen_is_fitted_and_moves_with_the_camera(
    subject: facers.SyntheticSubject, fitted: Face, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A studio light with a highlight (Blinn–Phong, facers.Light's specular): the photos'
    light fit finds it (the same sheen, each photo's exposure), the texture is built with it
    taken out and photo_light puts it back, so a render at ±45° shows it where that camera
    faces the skin, not where the input cameras did. Measured on seed 3 at 512² (a sheen of
    30.6 grey levels, shininess 16): 26.5–27.8 grey levels and shininess 16 fitted; NCC at
    ±45° 0.967 / 0.959, 0.938 / 0.917 with the sheen left in the texture; the same subject
    without a sheen gets 1.2–1.5 grey levels (the texture's default, sheen on), none with
    sheen=False."""
    plain = estimate_lights(fitted, sheen=True)
    assert plain is not None and max(lt.specular for lt in plain.values()) < 4.0
    assert all(lt.specular == 0 for lt in estimate_lights(fitted).values())  # type: ignore[union-attr]
    # the texture's default fits one: none to speak of on the plain subject, none when off
    planned = dl.shading_plan(fitted, None, sheen=True)[0]
    assert planned is not None
    for option, most in ((None, 4.0), (False, 0.0)):
        kw = {} if option is None else {"sheen": option}
        textured = apply_texture(_copy(fitted), **kw)  # type: ignore[arg-type]
        info = textured.report["texture"]["shading"]
        # the report's light is relative to the reference shading: back to grey levels
        spec = max(lt["specular"] for lt in info["lights"].values()) * planned[1]
        print(f"sheen={option}: the plain subject's sheen {spec:.2f} grey levels")
        assert spec <= most
    light = dataclasses.replace(STUDIO_LIGHT, specular=0.12, shininess=16)
    shiny = facers.synthetic_subject(3, size=SIZE, light=light)
    face = customize(shiny.front, shiny.left, shiny.right, keypoints=subject_keypoints(shiny),
                     texture=False)  # fmt: skip
    lights = estimate_lights(face, sheen=True)
    assert lights is not None
    gains = {v: float(np.mean(shiny.appearance["gains"][v])) for v in ("front", "left", "right")}
    print(
        "fitted sheen",
        {v: round(lt.specular, 1) for v, lt in lights.items()},
        "for",
        {v: round(255 * 0.12 * g, 1) for v, g in gains.items()},
    )
    for view, lt in lights.items():
        assert lt.shininess == 16
        assert lt.specular == pytest.approx(255 * 0.12 * gains[view], rel=0.25)
    # the three-quarter truth under the same light (ev.synthetic_photo lights as the studio)
    monkeypatch.setattr(facers.synthetic, "STUDIO_LIGHT", light)
    # the synthetic subject's ear is the generic ear, its relief true: shaded flat (EAR_FLAT,
    # right for photographed ears) the ears cost it 0.011 / 0.040 of NCC here, the sheen's
    # gain the same
    monkeypatch.setattr(dl, "EAR_FLAT", False)
    truths = {view: ev.synthetic_photo(shiny, 45.0 * sign)
              for view, (sign, _) in ev.THREE_QUARTER_VIEWS.items()}  # fmt: skip
    ncc = {}
    for sheen in (True, False):
        if not sheen:  # the same light without its sheen: the texture keeps it where it was
            monkeypatch.setattr(dl, "_fit_highlight", lambda *_: (0.0, 8))
        textured = apply_texture(_copy(face))  # the sheen is on by default
        assert textured.report["texture"]["shading"]["mode"] == "delit"
        ncc[sheen] = [ev.evaluate_three_quarter(textured, truths[v], v).ncc for v in truths]
        if sheen:
            lt = dl.photo_light(textured, "left")
            assert lt.specular > 0 and lt.shininess == 16
            assert min(faithfulness(textured).values()) >= 30.0
    print(f"NCC at ±45°: with the sheen {ncc[True]}, without {ncc[False]}")
    assert min(ncc[True]) >= 0.95
    assert min(a - b for a, b in zip(ncc[True], ncc[False], strict=True)) >= 0.015


def test_profile_shading_is_flat_over_the_ears(
    fitted: Face, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A profile's shading image shades the ear it sees as one flat surface facing the camera
    (EAR_FLAT): the generic ear's relief is not the person's, and de-lit by its rim's grazing
    normals the ear came out up to twice as bright. The front photo's image is unchanged."""
    light = dl.PhotoLight(direction=(0.0, -0.3, -0.954), ambient=0.6, diffuse=0.7)
    flat = float(light.shade(np.array([[0.0, 0.0, -1.0]]))[0])
    small = dl._small_camera(dl.photo_camera(fitted, "left"))
    depth = depth_map(fitted.vertices, fitted.triangles, camera=small)
    ear = dl.ear_pixels(fitted, small, depth)
    assert ear.sum() > 20
    # the ear's pixels at the full size, away from its outline (the resize blends there)
    cam = dl.photo_camera(fitted, "left")
    inner = cv2.erode(ear.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0
    big = cv2.resize(
        inner.astype(np.uint8), (cam.width, cam.height), interpolation=cv2.INTER_NEAREST
    )
    big = cv2.erode(big, np.ones((9, 9), np.uint8)) > 0
    assert big.sum() > 100
    got = dl.shading_image(fitted, "left", light)
    assert np.abs(got[big] - flat).max() < 0.01
    front = dl.shading_image(fitted, "front", light)
    monkeypatch.setattr(dl, "EAR_FLAT", False)
    relief = dl.shading_image(fitted, "left", light)
    assert float(np.std(relief[big])) > 0.05
    assert np.array_equal(dl.shading_image(fitted, "front", light), front)
    # elsewhere on the mesh the profile's shading is the mesh's (beyond it, the smooth
    # extension reaches the ear's values)
    away = (np.isfinite(depth) & ~ear).astype(np.uint8)
    away = cv2.erode(away, np.ones((5, 5), np.uint8))
    away = cv2.resize(away, (cam.width, cam.height), interpolation=cv2.INTER_NEAREST) > 0
    assert away.sum() > 1000
    assert np.abs(got[away] - relief[away]).max() < 1e-4


def _pitted(face: Face, radius: float = 0.03, depth: float = 0.06) -> tuple[Face, np.ndarray]:
    """``face`` with a pit pressed into the cheek (the vertices within ``radius`` of a point
    below the left eye moved ``depth`` back): a fold whose walls turn away from the camera
    and the light, as a crease of a fit does; and the pit's vertices."""
    v = np.asarray(face.vertices, np.float64).copy()
    lm = face.landmarks
    x, y = 0.6 * v[lm["eye_outer_L"], 0], v[lm["subnasale"], 1]
    pit = (v[:, 2] > 0.3) & (np.hypot(v[:, 0] - x, v[:, 1] - y) < radius)
    v[pit, 2] -= depth
    out = _copy(face)
    out.vertices = v.astype(np.asarray(face.vertices).dtype)
    return out, pit


def test_a_fold_is_de_lit_as_the_surface_around_it(
    fitted: Face, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Where the fitted surface folds and the photo does not show the fold's shading (a pit
    pressed into the fit, not into the person), the shading image takes the normals of the
    surface around it (FOLD_STEPS, FOLD_DARKER): the pit's darkest shading lies within 10 %
    of the ring's around it, so the de-lit photo is not brightened there (FRLL 014's bright
    patches at the mouth corners and under the nose). With the mesh's own normals the pit's
    walls shade up to a third darker than the ring (the test can fail). Where the photo shows
    the relief (the synthetic head's own), fewer than 5 % of the normals turn by 2° or more."""
    face, pit = _pitted(fitted)
    assert pit.sum() >= 10
    lights = estimate_lights(fitted)
    assert lights is not None
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    d = np.hypot(v[:, 0] - 0.6 * v[lm["eye_outer_L"], 0], v[:, 1] - v[lm["subnasale"], 1])
    ring = (v[:, 2] > 0.3) & (d > 0.05) & (d < 0.08)
    cam = dl.photo_camera(face, "front")

    def darkest_over_ring() -> float:
        s = dl.shading_image(face, "front", lights["front"])
        at = [s[np.round(p[:, 1]).astype(int), np.round(p[:, 0]).astype(int)]
              for p in (cam.project(v[pit]), cam.project(v[ring]))]  # fmt: skip
        return float(np.median(at[1]) / np.percentile(at[0], 10))

    got = darkest_over_ring()
    assert got < 1.1
    # where the photo shows the shading the mesh gives (the unfolded fit of a synthetic head,
    # whose relief is the photos'), the mesh keeps its own normals nearly everywhere
    for view in ("front", "left"):
        n = dl.shading_normals(fitted, view, lights[view])
        raw = dl.mesh_normals(fitted)
        if n is not None:
            turned = (n * raw).sum(axis=1) < np.cos(np.radians(2.0))
            assert turned.mean() < 0.05, view
    monkeypatch.setattr(dl, "FOLD_STEPS", 0)
    assert dl.shading_normals(face, "front", lights["front"]) is None
    assert darkest_over_ring() > 1.2
