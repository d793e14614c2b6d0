"""The profile line in the side views' silhouette matching (facers.fit.silhouettes): the
forehead kept where the head top is the proportions' (keep_rows, behind_forehead) and the
profile line matched row by row to the silhouette's edge (profile_rows)."""

from __future__ import annotations

import itertools
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from face_mutations import plain_projection
from facers.fit import customize
from facers.fit.keypoints import Keypoints
from facers.fit.photos import load_photo, segment_foreground
from facers.fit.silhouettes import (
    PROFILE_FOREHEAD_RATIO,
    behind_forehead,
    keep_rows,
    mask_normals,
    profile_rows,
    reread_rows,
    soft_profile_rows,
)
from facers.projection import Projection

L_Y = 600.0
EYE = (450.0, 400.0)  # a left profile's outer eye corner: the nose points to the image's left


def _side(head_top: str, view: str = "left") -> Keypoints:
    pts = {"head_top": (500.0, 100.0), "chin": (430.0, 700.0), "nose_tip": (350.0, 520.0),
           "back_of_head": (900.0, 300.0), "eye_corner": EYE}  # fmt: skip
    return Keypoints(view, pts, {"head_top": head_top, "chin": "silhouette"})


def _front(head_top: str) -> Keypoints:
    names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
    pts = {n: (400.0 + 60 * k, 400.0) for k, n in enumerate(names)}
    pts.update({"head_top": (500.0, 100.0), "chin": (500.0, 700.0)})
    return Keypoints("front", pts, {"head_top": head_top})


def test_the_forehead_stays_where_the_head_top_is_the_proportions() -> None:
    top, bottom = keep_rows(_side("anthropometric"), L_Y)
    assert abs(top - (EYE[1] - PROFILE_FOREHEAD_RATIO * L_Y)) < 1e-9
    assert bottom > 700.0
    # the front keeps the eye row, a silhouette's head top keeps everything
    assert keep_rows(_front("anthropometric"), L_Y)[0] == 400.0
    assert keep_rows(_side("silhouette"), L_Y)[0] == -np.inf
    # above the eye: in front of the eye corner is forehead, behind it cranium (hair)
    pts = np.array([[420.0, 350.0], [470.0, 350.0], [470.0, 450.0], [300.0, 390.0]])
    assert behind_forehead("left", pts, _side("anthropometric")).tolist() == [
        False, True, False, False,
    ]  # fmt: skip
    assert not behind_forehead("left", pts, _side("silhouette")).any()
    assert not behind_forehead("front", pts, _front("anthropometric")).any()


def _projection() -> Projection:
    return plain_projection(400.0, 500.0, 500.0)


def _line(proj: Projection, px: np.ndarray) -> tuple[Any, np.ndarray]:
    """A head whose profile line projects to ``px`` (n, 2) in the left view."""
    v = np.zeros((len(px), 3))
    v[:, 1] = (proj.rows["left"] - px[:, 1]) / proj.scale
    v[:, 2] = (proj.cols["left"] - px[:, 0]) / proj.scale
    head = SimpleNamespace(feature_lines={"side_contour": np.arange(len(px))})
    return head, v


def test_the_profile_line_goes_to_the_silhouettes_edge_on_its_rows() -> None:
    proj = _projection()
    mask = np.zeros((900, 1000), bool)
    mask[:, 380:] = True  # the face's edge at column 380 (between pixels 379 and 380)
    mask[560:, 380:400] = False  # from row 560 down the edge is at column 400
    mask[600:610, 330:] = True  # a ledge running across the rows (an underside): no match
    rows = np.arange(250.0, 760.0, 10.0)
    cols = np.full(len(rows), 420.0)  # 40 px behind the edge, running up and down
    cols[rows < 330] = 470.0  # behind the eye corner: not the face
    cols[(rows >= 450) & (rows < 480)] = 300.0  # 80 px in front of it: beyond the reach
    head, v = _line(proj, np.column_stack([cols, rows]))
    kp = _side("anthropometric")
    top = keep_rows(kp, L_Y)[0]
    ids, t = profile_rows("left", head, v, proj, mask, mask_normals(mask), kp, top, 60.0)
    got = dict(zip(ids.tolist(), proj.cols["left"] - proj.scale * t[:, 2], strict=True))
    assert np.isnan(t[:, :2]).all()
    r = {int(i): rows[i] for i in ids}
    assert min(r.values()) >= top and max(r.values()) <= 700.0  # the forehead to the chin
    assert not any(cols[i] != 420.0 for i in ids)  # neither behind the eye nor out of reach
    for i, c in got.items():
        if 600 <= rows[i] < 610 + 3:
            raise AssertionError(f"matched the ledge at row {rows[i]}")
        # the boundary on the vertex's row: 379.5, or 399.5 below row 560 (a few rows blurred)
        want = 379.5 if rows[i] < 560 else 399.5
        assert abs(c - want) < 1e-9, (rows[i], c)
    assert {int(rows[i]) for i in ids} >= {340, 400, 500, 550, 570, 650, 700}


def _slanted_mask() -> np.ndarray:
    """A left profile's face edge running down and back: column 380 + 0.3 · (row − 250)."""
    mask = np.zeros((900, 1000), bool)
    for r in range(900):
        mask[r, int(np.ceil(380.0 + 0.3 * (r - 250))) :] = True
    return mask


def test_the_soft_profile_rows_are_continuous_in_the_mesh() -> None:
    """The rematch's profile line rows (soft_profile_rows): a line moved by 0.01 px moves its
    targets and weights by about as much, where profile_rows' pixel rows jump a pixel; a vertex
    at a test's threshold (the rows kept) weighs a half, and fades out beyond it."""
    proj = _projection()
    mask = _slanted_mask()
    normals = mask_normals(mask)
    kp = _side("anthropometric")
    top = keep_rows(kp, L_Y)[0]
    rows = np.arange(top - 20.0, 700.0, 7.3)
    cols = 380.0 + 0.3 * (rows - 250) + 20.0  # 20 px behind the edge, along it
    steps = []
    hard = []
    for k in range(0, 120):
        shift = np.array([0.0, 0.01 * k])
        head, v = _line(proj, np.column_stack([cols, rows]) + shift)
        ids, t, w = soft_profile_rows("left", head, v, proj, mask, normals, kp, top, 60.0, 7.2)
        hid, ht = profile_rows("left", head, v, proj, mask, normals, kp, top, 60.0)
        steps.append((ids, t[:, 2], w))
        hard.append((hid, ht[:, 2]))
        assert np.isnan(t[:, :2]).all() and ((w > 0) & (w <= 1)).all()
    for (i0, z0, w0), (i1, z1, w1) in itertools.pairwise(steps):
        common, a, b = np.intersect1d(i0, i1, return_indices=True)
        assert len(common) >= len(i0) - 1
        # 0.01 px down the edge: at most 0.01 px of target (between two pixel rows whose edges
        # are a pixel apart; model units times the scale: pixels)
        assert np.abs(z0[a] - z1[b]).max() * proj.scale < 0.0101
        assert np.abs(w0[a] - w1[b]).max() < 0.01
    z_hard = [dict(zip(i.tolist(), z.tolist(), strict=True)) for i, z in hard]
    jumps = max(abs(z_hard[k][i] - z_hard[k + 1][i]) * proj.scale for k in range(len(hard) - 1)
                for i in z_hard[k] if i in z_hard[k + 1])  # fmt: skip
    assert jumps > 0.9  # (the hard rows: a pixel row's edge, a pixel further on the next)
    # the vertex nearest the rows kept: about a half; above them by more than half the ramp: out
    head, v = _line(proj, np.column_stack([cols, rows]))
    ids, _, w = soft_profile_rows("left", head, v, proj, mask, normals, kp, top, 60.0, 7.2)
    weight = dict(zip(ids.tolist(), w.tolist(), strict=True))
    assert all(rows[i] >= top - 3.6 for i in ids)
    near = int(np.argmin(np.abs(rows - top)))
    assert abs(weight[near] - (0.5 + (rows[near] - top) / 7.2)) < 0.05


def test_rows_read_again_on_the_vertex_row_now() -> None:
    """reread_rows: a row-matched target (z) read again at the vertex's row after the mesh moved
    down 10.25 px, on the edge tracked from the old target, between the two pixel rows."""
    proj = _projection()
    mask = _slanted_mask()
    _, v = _line(proj, np.array([[420.0, 400.0], [420.0, 500.0]]))
    old = np.full((2, 3), np.nan)
    old[:, 2] = (proj.cols["left"] - np.array([425.0, 455.0]) + 0.5) / proj.scale
    moved = v.copy()
    moved[:, 1] -= 10.25 / proj.scale
    t = reread_rows("left", moved, proj, mask, mask_normals(mask), np.arange(2), old, 30.0)
    col = proj.cols["left"] - proj.scale * t[:, 2]
    # the mask's edge on pixel row r is at ceil(380 + 0.3 (r - 250)) - 0.5
    edge = [np.ceil(380.0 + 0.3 * (r - 250)) - 0.5 for r in (410, 411, 510, 511)]
    assert abs(col[0] - (0.75 * edge[0] + 0.25 * edge[1])) < 1e-6
    assert abs(col[1] - (0.75 * edge[2] + 0.25 * edge[3])) < 1e-6
    assert np.isnan(t[:, :2]).all()


FRLL_025 = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll" / "025"


def _profile_error(face: Any, view: str, mask: np.ndarray) -> tuple[float, float]:
    """``benches/eval_frll_fit.py``'s profile measure: the projected profile line's mean
    distance to the silhouette's face-side edge on its rows (brows to chin, the line's front
    half), over the head height; and the same, signed, over the forehead (brows to eye)."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    eye_name = f"eye_outer_{view[0].upper()}"
    names = ("head_top", "chin", "nose_tip", "back_of_head", eye_name)
    at = {n: face.project(view, v[[lm[n]]])[0] for n in names}
    top, chin = at["head_top"][1], at["chin"][1]
    nose, back = at["nose_tip"][0], at["back_of_head"][0]
    eye = at[eye_name][1]
    side = -1 if nose < back else 1
    errs, forehead = [], []
    for c, r in face.project(view, v[face.feature_lines["side_contour"]]):
        if not top + 0.35 * (chin - top) <= r <= chin or abs(c - nose) > abs(c - back):
            continue
        cols = np.flatnonzero(mask[round(r)])
        e = (c - (cols.min() if side < 0 else cols.max())) * side / (chin - top)
        errs.append(abs(e))
        if r < eye:
            forehead.append(e)
    return float(np.mean(errs)), float(np.mean(forehead))


@pytest.mark.skipif(not (FRLL_025 / "front.jpg").is_file(), reason="FRLL photos not present")
def test_a_real_profile_line_follows_the_photo() -> None:
    """FRLL 025 (hair above the skull: the profiles' head tops are the proportions'): the
    fitted profile line lies within 1.7 % of the head height of each side photo's silhouette
    (2.37 % on the right before the forehead and the profile line's rows were matched), the
    forehead within 3.5 % (5.7 % behind it then)."""
    photos = [FRLL_025 / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    face = customize(*photos, texture=False)
    for view, path in zip(("left", "right"), photos[1:], strict=True):
        assert face.report["keypoints"][view]["head_top"]["source"] == "anthropometric"
        mask = segment_foreground(load_photo(path, view))
        mean, forehead = _profile_error(face, view, mask)
        assert mean < 0.017, (view, mean)
        assert forehead > -0.035, (view, forehead)


FRLL50_070 = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll50" / "070"


@pytest.mark.skipif(not (FRLL50_070 / "front.jpg").is_file(), reason="FRLL-50 not present")
def test_the_profiles_are_matched_again_on_the_shape_priors_fit(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """FRLL-50 070: the shape prior moves the midline's vertices along the profile, so the
    profile line's rows matched before it put their depths on other rows (1.16 / 1.17 % of the
    head height off the photos' profiles); matched again on the prior's fit by default
    (facers.fit.deformation.PRIOR_REMATCH "soft", continuous) the line lies within 1.1 %
    (1.06 / 1.06 %), matched from scratch ("match", every discrete choice made again) within
    1 % (0.85 / 0.84 %). With the prior's mean mode (``prior_mean="ict"``, the default since
    2026-12-25): 1.063 / 1.031 % and 1.007 / 0.984 %."""
    import facers.fit.deformation as deformation

    assert deformation.PRIOR_REMATCH_VIEWS == ("left", "right")
    assert deformation.PRIOR_REMATCH == "soft"
    photos = [FRLL50_070 / f for f in ("front.jpg", "profile_left.jpg", "profile_right.jpg")]
    views = ("left", "right")
    masks = [segment_foreground(load_photo(p, v)) for p, v in zip(photos[1:], views, strict=True)]
    for mode, bound in (("soft", 0.011), ("match", 0.0102)):
        monkeypatch.setattr(deformation, "PRIOR_REMATCH", mode)
        face = customize(*photos, texture=False)
        assert face.prior_weights is not None  # the prior's path
        for view, mask in zip(views, masks, strict=True):
            mean, _ = _profile_error(face, view, mask)
            assert mean < bound, (mode, view, mean)
