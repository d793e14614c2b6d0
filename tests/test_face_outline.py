"""The face's outline in the front silhouette matching (facers.fit.silhouettes.
face_outline_rows) and its way through the keypoints (facers.fit.keypoints.Keypoints.outline)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from face_mutations import plain_projection
from facers.fit.keypoints import Keypoints
from facers.fit.silhouettes import (
    FACE_OUTLINE_SPAN,
    FACE_OUTLINE_TOLERANCE,
    Outline,
    face_outline_rows,
)
from facers.projection import Projection

L_Y = 600.0


def _projection() -> Projection:
    return plain_projection(400.0, 500.0, 500.0)


def _face() -> dict[str, tuple[tuple[float, float], ...]]:
    """Both sides' outlines: the span's stretch at columns 300 (right side, image left) and 700
    (left side), rows 600 to 700; the rest of the points elsewhere."""
    a, b = FACE_OUTLINE_SPAN
    rows = np.linspace(300.0, 800.0, 9)
    rows[a], rows[b] = 600.0, 700.0
    right = [(280.0 + 5 * k, r) for k, r in enumerate(rows)]
    left = [(720.0 - 5 * k, r) for k, r in enumerate(rows)]
    for k in (a, b):
        right[k], left[k] = (300.0, rows[k]), (700.0, rows[k])
    return {"right": tuple(right), "left": tuple(left)}


def _outline(cols: list[float], rows: list[float]) -> Outline:
    """Rim vertices 0… at (cols, rows), normals pointing away from column 500."""
    p = np.column_stack([cols, rows]).astype(np.float64)
    nx = np.sign(p[:, 0] - 500.0)
    n = len(p)
    return Outline(
        p, np.round(p[:, 1]).astype(np.int64), np.round(p[:, 0]).astype(np.int64),
        np.arange(n), nx, np.zeros(n), np.abs(nx), np.arange(n),
    )  # fmt: skip


def test_hair_beside_the_jaw_gives_way_to_the_face_outline() -> None:
    proj = _projection()
    # rim vertices on both sides of the jaw (in the span) and one above it (an ear's row)
    outline = _outline([260.0, 740.0, 700.0, 250.0], [650.0, 650.0, 680.0, 450.0])
    # the silhouette put vertex 0 on hair 40 px beyond the outline, vertex 2 on the face's edge
    # (within the tolerance), vertex 3 (above the span) on hair; vertex 1 found no row
    ids = np.array([0, 2, 3], np.int64)
    px = np.array([[260.0, 650.0], [700.0 + 0.5 * FACE_OUTLINE_TOLERANCE * L_Y, 680.0],
                   [250.0, 450.0]])  # fmt: skip
    t = np.full((3, 3), np.nan)
    t[:, 0] = (px[:, 0] - proj.cols["front"]) / proj.scale
    got_ids, got = face_outline_rows(ids, t, outline, _face(), proj, L_Y)
    cols = dict(zip(got_ids.tolist(), proj.cols["front"] + proj.scale * got[:, 0], strict=True))
    assert sorted(cols) == [0, 1, 2, 3]
    assert abs(cols[0] - 300.0) < 1e-9  # hair: the outline's column
    assert abs(cols[1] - 700.0) < 1e-9  # no row: the outline's
    assert cols[2] == px[1, 0]  # the face's own edge: kept
    assert cols[3] == 250.0  # outside the span: as the silhouette put it
    assert np.isnan(got[:, 1]).all() and np.isnan(got[:, 2]).all()


def test_without_an_outline_the_rows_stay() -> None:
    outline = _outline([260.0], [650.0])
    ids = np.array([0], np.int64)
    t = np.array([[-0.6, np.nan, np.nan]])
    for face in ({}, {"right": _face()["right"]}):
        got_ids, got = face_outline_rows(ids, t, outline, face, _projection(), L_Y)
        assert got_ids.tolist() == [0] and np.array_equal(got, t, equal_nan=True)


def test_keypoints_keep_their_outline_in_the_token() -> None:
    face = _face()
    a = Keypoints("front", {"chin": (500.0, 800.0)}, outline=face)
    b = Keypoints("front", {"chin": (500.0, 800.0)})
    assert a.outline["left"] == face["left"] and dict(b.outline) == {}
    assert a.token != b.token


FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"


@pytest.mark.skipif(not (FRLL / "005").is_dir(), reason=f"{FRLL} not present")
def test_the_learned_front_keeps_its_silhouette_top_and_outline() -> None:
    """The learned detector's front keypoints carry the silhouette's top (the normalization
    scales the profiles by it) and the face's outline, also with a user's point given."""
    from facers.fit.keypoints import detect_view
    from facers.fit.photos import Photo, load_photo
    from facers.landmarks_fit import LearnedDetector

    photo = Photo.of(load_photo(FRLL / "005" / "front.jpg", "front"))
    det = LearnedDetector()
    for user in ({}, {"chin": (660.0, 980.0)}):
        kp = detect_view(det, photo, "front", user)
        assert kp.silhouette_top is not None
        assert set(kp.outline) == {"right", "left"}
        right, left = (np.array(kp.outline[s]) for s in ("right", "left"))
        assert right[:, 0].mean() < kp["nose_tip"][0] < left[:, 0].mean()
