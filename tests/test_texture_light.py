"""The photos' light (facers.texture.delight): one studio light in the camera frame shared by
the three photos, each photo's exposure, the automatic choice, and what de-lighting buys at the
three-quarter views no photo shows."""

from __future__ import annotations

import dataclasses
import math

import facers
import facers.evaluate as ev
import numpy as np
import pytest
from facers.face import Face
from facers.fit import customize
from facers.fit.truth import subject_keypoints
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
