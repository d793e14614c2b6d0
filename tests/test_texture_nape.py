"""The hair layer's nape in the texture (:mod:`facers.texture.skin`, "The nape"): a profile
that shows the neck's skin behind a nape the hair layer raised gives it nothing, and what no
photo gives the hair is filled from the hair, not from the skin beside it."""

from __future__ import annotations

import facers
import numpy as np
from face_mutations import plain_projection
from facers.face import Face
from facers.fit.hair import scalp_weights
from facers.texture import skin as S
from facers.texture.delight import face_vertices
from facers.texture.fill import screened_fill, vertex_graph, within_parts
from facers.texture.views import ViewSamples

SKIN = np.array([200.0, 160.0, 140.0])
HAIR = np.array([40.0, 30.0, 25.0])


def _haired_face(thickness: float = 0.05) -> Face:
    """The generic head as a Face with a hair layer ``thickness`` model units thick on its
    scalp (nape included), outward from the head's centroid."""
    head = facers.load_generic()
    photos = {v: np.zeros((64, 64, 3), np.uint8) for v in ("front", "left", "right")}
    v = np.asarray(head.vertices, np.float64)
    out = v - v.mean(axis=0)
    out /= np.linalg.norm(out, axis=1, keepdims=True)
    disp = (thickness * scalp_weights(head).astype(np.float64))[:, None] * out
    return Face(head, photos, plain_projection(30.0, 32.0, 32.0), {}, hair=disp)


def _nape(face: Face, hair: np.ndarray) -> np.ndarray:
    v = np.asarray(face.skull, np.float64)
    lm = face.landmarks
    ears = ("ear_top_L", "ear_top_R", "ear_bottom_L", "ear_bottom_R")
    ear_z = np.mean([v[lm[k], 2] for k in ears])
    ear_bottom = np.mean([v[lm[k], 1] for k in ears[2:]])
    out: np.ndarray = hair & (v[:, 1] < ear_bottom) & (v[:, 2] < ear_z)
    return out


def _samples(n: int) -> ViewSamples:
    z = np.zeros((3, n))
    return ViewSamples(np.zeros((n, 3), np.float32), z, z.astype(bool), z + 1, np.zeros((3, n, 2)),
                       z + 1.0)  # fmt: skip


def test_a_profile_showing_skin_on_the_nape_gives_it_nothing() -> None:
    face = _haired_face()
    hair = S.hair_layer(face)
    assert hair is not None
    nape = _nape(face, hair)
    assert nape.sum() > 20
    n = face.n_vertices
    colours = np.empty((3, n, 3))
    colours[:] = HAIR  # the scalp and the back of the head: hair
    colours[:, face_vertices(face)] = SKIN
    # half the nape (its left half) shows the neck's skin, the other half hair hanging down
    v = np.asarray(face.skull, np.float64)
    bare = nape & (v[:, 0] > 0)
    assert 10 < bare.sum() < nape.sum() - 10
    colours[:, bare] = 0.8 * SKIN + 0.2 * HAIR
    out = S.nape_skin(face, _samples(n), colours, hair)
    assert out.shape == (3, n)
    for k in range(3):
        np.testing.assert_array_equal(out[k], bare)
    # without the layer the test has nothing to judge
    assert S.hair_layer(Face(facers.load_generic(), face.photos, face.projection, {})) is None


def test_the_hair_is_filled_from_the_hair() -> None:
    face = _haired_face()
    hair = S.hair_layer(face)
    assert hair is not None
    nape = _nape(face, hair)
    adjacency = vertex_graph(np.asarray(face.triangles, np.int64), face.n_vertices)
    values = np.where(hair[:, None], HAIR, SKIN)
    confidence = np.where(nape, 0.0, 1.0)  # no photo sees the nape's hair
    plain = screened_fill(adjacency, values, confidence, 0.05)
    split = screened_fill(within_parts(adjacency, hair), values, confidence, 0.05)
    dist = np.linalg.norm(split[nape] - HAIR, axis=1)
    assert dist.max() < 1.0
    # the whole mesh's graph mixes the neck's skin into the nape's hair
    assert np.linalg.norm(plain[nape] - HAIR, axis=1).max() > 10.0
    # and the skin keeps the skin: no edge joins the parts
    kept = within_parts(adjacency, hair).tocoo()
    assert (hair[kept.row] == hair[kept.col]).all()
