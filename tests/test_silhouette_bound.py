"""The silhouettes hold the skull (facers.fit.silhouettes): a rim vertex outside a photo's
silhouette is matched from farther away than one inside it, also on the parts of the outline
left out as hair (outside_rows), and once more after the shape prior (outside_view); the
evaluation's alignment-free diagnostic (facers.evaluate.best_shift_iou)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from face_mutations import plain_projection
from facers.evaluate import best_shift_iou, silhouette_iou
from facers.fit.hair import _skull_mask
from facers.fit.keypoints import Keypoints
from facers.fit.photos import refine_mask, segment_foreground
from facers.fit.silhouettes import (
    Outline,
    face_side,
    mask_normals,
    outside_rows,
    silhouette_rows,
)
from facers.projection import Projection

CENTRE = (500.0, 450.0)  # (col, row) of the photo's round silhouette
RADIUS = 200.0


def _disk(shape: tuple[int, int] = (900, 1000)) -> np.ndarray:
    rr, cc = np.mgrid[: shape[0], : shape[1]]
    return np.asarray(np.hypot(cc - CENTRE[0], rr - CENTRE[1]) <= RADIUS)


def _outline(proj: Projection, radii: list[float]) -> tuple[Outline, np.ndarray]:
    """A front outline of vertices at the left, right, top and bottom of circles of ``radii``
    about the disk's centre, with their outward normals; and the vertices (model units)."""
    px, normals = [], []
    for r in radii:
        for nx, ny in ((1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)):
            px.append((CENTRE[0] + r * nx, CENTRE[1] + r * ny))
            normals.append((nx, ny))
    p = np.array(px)
    n = np.array(normals)
    v = np.zeros((len(p), 3))
    v[:, 0] = (p[:, 0] - proj.cols["front"]) / proj.scale
    v[:, 1] = (proj.rows["front"] - p[:, 1]) / proj.scale
    ids = np.arange(len(p))
    outline = Outline(p, np.round(p[:, 1]).astype(np.int64), np.round(p[:, 0]).astype(np.int64),
                      ids, n[:, 0], n[:, 1], np.ones(len(p)), ids.copy())  # fmt: skip
    return outline, v


def _matched_px(
    proj: Projection, ids: np.ndarray, t: np.ndarray, p: np.ndarray
) -> dict[int, float]:
    """How far from the disk's centre each matched vertex's target lies, pixels."""
    out = {}
    for i, row in zip(ids.tolist(), t, strict=True):
        c = p[i, 0] if np.isnan(row[0]) else proj.cols["front"] + proj.scale * row[0]
        r = p[i, 1] if np.isnan(row[1]) else proj.rows["front"] - proj.scale * row[1]
        out[i] = float(np.hypot(c - CENTRE[0], r - CENTRE[1]))
    return out


def test_a_rim_outside_the_silhouette_is_matched_from_farther_than_one_inside() -> None:
    proj = plain_projection(400.0, 500.0, 500.0)
    mask = _disk()
    outline, v = _outline(proj, [RADIUS + 30.0, RADIUS - 30.0, RADIUS + 5.0])
    common = ("front", None, v, proj, mask, 10.0, (-np.inf, np.inf), 1.0)
    ids, t, tried = silhouette_rows(*common, normals=mask_normals(mask), outline=outline)
    assert tried == 12
    # with one reach (10 px) only the ring 5 px outside finds the edge
    assert sorted(ids.tolist()) == [8, 9, 10, 11]
    ids, t, _ = silhouette_rows(*common, normals=mask_normals(mask), outline=outline,
                                outside_limit=50.0)  # fmt: skip
    # 30 px outside is within the outside reach; 30 px inside stays beyond the inside one
    assert sorted(ids.tolist()) == [0, 1, 2, 3, 8, 9, 10, 11]
    for i, d in _matched_px(proj, ids, t, outline.p).items():
        assert abs(d - RADIUS) < 1.0, (i, d)  # on the silhouette's edge
    # each target observes the coordinate across the outline only
    assert np.isnan(t[np.isin(ids, [0, 1, 8, 9]), 1]).all()
    assert np.isnan(t[np.isin(ids, [2, 3, 10, 11]), 0]).all()


def test_the_parts_left_out_as_hair_count_only_outside_the_silhouette() -> None:
    proj = plain_projection(400.0, 500.0, 500.0)
    mask = _disk()
    outline, v = _outline(proj, [RADIUS + 30.0, RADIUS - 30.0, RADIUS - 3.0])
    # every vertex is a part left out (hair as often as skull): only those outside count,
    # however near the inside ones are to the edge
    left_out = replace(outline, pick=np.zeros(0, np.int64), bound=outline.ids.copy())
    normals = mask_normals(mask)
    ids, t = outside_rows("front", None, v, proj, mask, normals, left_out, 10.0, 400.0)  # type: ignore[arg-type]
    assert sorted(ids.tolist()) == [0, 1, 2, 3]
    for i, d in _matched_px(proj, ids, t, outline.p).items():
        assert abs(d - RADIUS) < 1.0, (i, d)
    # nothing left out: no rows
    ids, t = outside_rows("front", None, v, proj, mask, normals, outline, 10.0, 400.0)  # type: ignore[arg-type]
    assert len(ids) == 0 and t.shape == (0, 3)


def test_the_outside_rule_leaves_the_face_profile_and_the_neck_alone() -> None:
    side = Keypoints("left", {"eye_corner": (450.0, 400.0), "nose_tip": (350.0, 520.0),
                              "chin": (430.0, 700.0), "head_top": (500.0, 100.0)})  # fmt: skip
    pts = np.array([[300.0, 520.0], [449.0, 300.0], [460.0, 300.0], [800.0, 500.0],
                    [600.0, 720.0]])  # fmt: skip
    # in front of the eye corner (the nose's side, image left here) and below the chin
    assert face_side("left", pts, side).tolist() == [True, True, False, False, True]
    front = Keypoints("front", {"chin": (500.0, 700.0)})
    assert face_side("front", pts, front).tolist() == [False, False, False, False, True]
    assert face_side("front", np.zeros((0, 2)), front).shape == (0,)


FRLL50_021 = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll50" / "021"


@pytest.mark.skipif(not (FRLL50_021 / "front.jpg").is_file(), reason="FRLL-50 not present")
def test_a_bald_head_fitted_too_wide_is_held_inside_its_silhouettes() -> None:
    """FRLL-50 021 (bald): eq. 1 made the head a quarter too wide (the cheeks' row is the ear
    lobes'), and the silhouette's reach missed the cranium's sides; the shape prior widened
    the back of the head beyond the profiles. Fitted, the head lies inside every photo's
    silhouette but for its outline's pixels (14 % of the front projection outside before)."""
    import facers

    photos = ("front.jpg", "profile_left.jpg", "profile_right.jpg")
    face = facers.customize(*(FRLL50_021 / f for f in photos), texture=False)
    v = np.asarray(face.vertices, np.float64)
    for view in ("front", "left", "right"):
        photo = face.photos[view]
        pm = refine_mask(photo, segment_foreground(photo))
        m = _skull_mask(v, face.triangles, face.projection, view, pm.shape)
        chin = int(face.projection.normalized(view, v[face.landmarks["chin"]])[0, 1])
        a, b = m[:chin], pm[:chin]
        outside = float((a & ~b).sum() / a.sum())
        assert outside < 0.04, (view, outside)
        assert (a & b).sum() / (a | b).sum() > 0.9, view


def test_best_shift_iou_finds_the_translation_the_placement_missed() -> None:
    shape = (600, 700)
    photo = np.zeros(shape, bool)
    photo[100:400, 200:420] = True  # the head ...
    photo[400:600, 260:360] = True  # ... and the neck below the chin (row 400)
    render = np.zeros(shape, bool)
    render[130:431, 237:457] = True  # the same head 30 rows lower, 37 columns to the right
    chin = 430.0
    placed = silhouette_iou(render, photo, (0, chin))
    best, shift = best_shift_iou(render, photo, chin, head_height=300.0)
    assert placed < 0.8
    assert shift == (-37, -30)
    assert best > 0.99
    # never below the placed IoU, and nothing to find for an empty render
    assert best >= placed
    assert best_shift_iou(np.zeros(shape, bool), photo, chin, 300.0) == (0.0, (0, 0))
