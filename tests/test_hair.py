"""The hair layer (:mod:`facers.fit.hair`): offsets from the silhouettes, where it grows, the
``.face`` member (version 6), the option, a face with hair posing and morphing."""

from __future__ import annotations

import functools
import io
import json
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
import pytest
from face_mutations import file_members as _members
from face_mutations import npy as _npy
from face_mutations import plain_projection, same_face, small_face, write_members
from facers import FacersIOError
from facers.face import Face
from facers.fit import hair as H
from facers.fit.options import FitOptions
from facers.projection import PHOTO_VIEWS, Projection

SIZE = 320


@functools.cache
def _scene(
    size: int = SIZE, centre_row: float = 190.0
) -> tuple[facers.Head, Projection, dict[str, Any]]:
    """The generic head, orthographic ``size``² cameras (120 px per model unit, the origin at
    ``(size / 2, centre_row)``) and its own silhouettes."""
    head = facers.load_generic()
    proj = plain_projection(120.0, size / 2, centre_row)
    own = {
        v: H._skull_mask(head.vertices.astype(np.float64), head.triangles, proj, v, (size, size))
        for v in PHOTO_VIEWS
    }
    return head, proj, own


def _grown(mask: Any, px: int) -> Any:
    k = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * px + 1, 2 * px + 1))
    return cv2.dilate(mask.astype(np.uint8), k).astype(bool)


def test_the_skull_own_silhouettes_give_no_hair(monkeypatch: pytest.MonkeyPatch) -> None:
    head, proj, own = _scene()
    monkeypatch.setattr(H, "TRIM_MAX", 0.0)  # the generic's diagonals: test_the_skull_is_trimmed…
    haired = H.grow_hair(head.vertices, head, proj, own)
    assert np.abs(haired.displacement).max() == 0.0
    assert np.array_equal(haired.vertices, head.vertices)
    w = H.scalp_weights(head)
    t = H.hair_offsets(head.vertices, head.triangles, w, proj, own, max_offset=0.5)
    assert t.max() == 0.0


def test_a_silhouette_grown_by_a_band_grows_hair_of_that_thickness_on_the_scalp() -> None:
    head, proj, own = _scene()
    px = 12  # 0.1 model units
    grown = {v: _grown(m, px) for v, m in own.items()}
    haired = H.grow_hair(head.vertices, head, proj, grown, max_fraction=0.3)
    off = np.linalg.norm(haired.displacement, axis=1)
    lm = head.landmarks
    # the crown and the back of the head: about the band (the march's half-pixel steps)
    for name in ("head_top", "back_of_head"):
        assert 0.7 * px / proj.scale < off[lm[name]] < 1.3 * px / proj.scale, name
    # outward along the skull's normal
    top = lm["head_top"]
    assert haired.displacement[top, 1] > 0.9 * off[top]
    # the face, the ears and the neck stay where they are
    names = ("nose_tip", "chin", "subnasale", "eye_inner_L", "eye_outer_R", "mouth_corner_L",
             "brow_inner_R", "ear_top_L", "ear_bottom_R")  # fmt: skip
    face = [lm[k] for k in names]
    assert off[face].max() == 0.0
    for line in ("ear_L", "ear_R", "neck", "eye_L", "mouth", "nose_wing", "brow_L"):
        assert off[np.asarray(head.feature_lines[line])].max() == 0.0, line
    assert haired.figures["moved"] > 1000
    assert 0 < haired.figures["mean_pct"] < 30 * 0.3 * 100


def test_a_bump_of_the_silhouette_grows_hair_into_it_only() -> None:
    head, proj, own = _scene()
    bumped = {v: m.copy() for v, m in own.items()}
    top = proj.normalized("front", head.vertices[[head.landmarks["head_top"]]])[0]
    for v in PHOTO_VIEWS:  # a bun: a disc on the crown in every view
        col = int(proj.normalized(v, head.vertices[[head.landmarks["head_top"]]])[0, 0])
        cv2.circle(bumped[v].view(np.uint8), (col, int(top[1]) - 10), 18, 1, -1)
    haired = H.grow_hair(head.vertices, head, proj, bumped)
    off = np.linalg.norm(haired.displacement, axis=1)
    assert off[head.landmarks["head_top"]] > 10 / proj.scale
    assert off[head.landmarks["back_of_head"]] < 2 / proj.scale
    assert off.max() <= 0.3 * (head.vertices[:, 1].max() - head.vertices[:, 1].min())


def _scalp_band(head: facers.Head, lo: float, hi: float, rows: float) -> Any:
    """Scalp vertices at lateral offsets (|x − nose|, fractions of the half width ear to ear)
    in [lo, hi], behind the ears, within ``rows`` model units of the back of the head's
    height."""
    v, lm = head.vertices, head.landmarks
    half = abs(v[lm["ear_top_L"], 0] - v[lm["ear_top_R"], 0]) / 2
    rel = np.abs(v[:, 0] - v[lm["nose_tip"], 0]) / half
    back = v[:, 2] < v[lm["ear_top_L"], 2] - 0.2 * half
    mid = np.abs(v[:, 1] - v[lm["back_of_head"], 1]) < rows
    return np.flatnonzero((rel >= lo) & (rel <= hi) & back & mid & (H.scalp_weights(head) > 0.9))


def test_a_ponytail_stays_on_the_back_of_the_head_middle() -> None:
    """A mass only the profiles show (nothing beside the head in the front photo) grows on the
    midline, not round the back of the head: at ±45° it must not come out as a rounded mass."""
    head, proj, own = _scene()
    lm = head.landmarks
    tail = {v: m.copy() for v, m in own.items()}
    back = proj.normalized("left", head.vertices[[lm["back_of_head"]]])[0]
    px = 50  # 0.42 model units, about a third of the head height
    for v in ("left", "right"):
        b = proj.normalized(v, head.vertices[[lm["back_of_head"]]])[0]
        sign = 1 if b[0] > proj.normalized(v, head.vertices[[lm["nose_tip"]]])[0, 0] else -1
        c0, c1 = sorted((int(b[0]), int(b[0]) + sign * px))
        tail[v][int(back[1]) - 25 : int(back[1]) + 25, c0 : c1 + 1] = True
    haired = H.grow_hair(head.vertices, head, proj, tail)
    off = np.linalg.norm(haired.displacement, axis=1)
    assert off[lm["back_of_head"]] > 0.5 * px / proj.scale
    band = 15 / proj.scale
    middle, sides = (_scalp_band(head, lo, hi, band) for lo, hi in ((0, 0.1), (0.6, 0.9)))
    assert len(middle) and len(sides)
    # without the rule (no midline) the sides take a share of the profiles' mass
    height = float(head.vertices[lm["head_top"], 1] - head.vertices[lm["chin"], 1])
    w = H.scalp_weights(head)
    t = w * H.hair_offsets(head.vertices, head.triangles, w, proj, tail,
                           max_offset=0.5 * height, chin=int(lm["chin"]))  # fmt: skip
    assert np.median(t[sides]) > 0.1 * np.median(t[middle])
    # with it the middle keeps its mass and the sides keep about PROTRUSION_KEEP of the excess
    assert np.median(off[middle]) > 0.9 * np.median(t[middle])
    assert np.median(off[sides]) < 0.75 * np.median(t[sides])
    assert np.median(off[sides]) < 0.5 * np.median(off[middle])


def _squared(head: facers.Head, amount: float) -> Any:
    """The generic head with its horizontal cross-sections pushed out on the diagonals (radius
    × 1 + ``amount`` sin² 2φ about the midline and the ears' plane): squarer than the ellipse
    through their extents."""
    v = head.vertices.astype(np.float64).copy()
    lm = head.landmarks
    x0, z0 = float(v[lm["nose_tip"], 0]), H.ears_depth(v, lm)
    phi = np.arctan2(v[:, 0] - x0, v[:, 2] - z0)
    f = 1.0 + amount * np.sin(2.0 * phi) ** 2
    v[:, 0] = x0 + (v[:, 0] - x0) * f
    v[:, 2] = z0 + (v[:, 2] - z0) * f
    return v, phi


def test_the_hair_stays_within_the_rounded_hull(monkeypatch: pytest.MonkeyPatch) -> None:
    """A skull squarer than its silhouettes' ellipse under an even band of hair: the views'
    mean carries the band onto the diagonals, where the outline at ±45° then lies beyond any
    rounded head (the box the three silhouettes carve allows it); the rounded hull keeps the
    diagonals' hair in, and leaves the rims each photo sees as they were."""
    head, proj, _ = _scene()
    skull, phi = _squared(head, 0.15)
    px = 10
    grown = {
        v: _grown(H._skull_mask(skull, head.triangles, proj, v, (SIZE, SIZE)), px)
        for v in PHOTO_VIEWS
    }
    w = H.scalp_weights(head)
    lm = head.landmarks
    y = skull[:, 1]
    rows = np.abs(y - skull[lm["back_of_head"], 1]) < 0.15
    behind = np.cos(phi) < 0
    diagonal = np.flatnonzero(rows & behind & (np.abs(np.abs(np.sin(phi)) - 0.71) < 0.08)
                              & (w > 0.9))  # fmt: skip
    rim = np.flatnonzero(rows & behind & (np.abs(np.sin(phi)) < 0.1) & (w > 0.9))
    assert len(diagonal) > 20 and len(rim) > 5
    monkeypatch.setattr(H, "ROUND_HULL_EXPONENT", None)
    box = np.linalg.norm(H.grow_hair(skull, head, proj, grown).displacement, axis=1)
    monkeypatch.setattr(H, "ROUND_HULL_EXPONENT", 2.0)
    round_ = np.linalg.norm(H.grow_hair(skull, head, proj, grown).displacement, axis=1)
    band = px / proj.scale
    assert np.median(box[diagonal]) > 0.5 * band
    assert np.median(round_[diagonal]) < 0.4 * np.median(box[diagonal])
    # (the rims keep most of theirs: 12 smoothing steps average them with the diagonals)
    assert np.median(round_[rim]) > 0.8 * np.median(box[rim]) > 0.5 * band
    # the default superellipse (1.7, the photos' sections at ±45°) keeps less on the diagonals
    # than the ellipse, and the rims as much
    monkeypatch.setattr(H, "ROUND_HULL_EXPONENT", 1.7)
    rounder = np.linalg.norm(H.grow_hair(skull, head, proj, grown).displacement, axis=1)
    assert np.median(rounder[diagonal]) < 0.8 * np.median(round_[diagonal])
    assert np.median(rounder[rim]) > 0.9 * np.median(round_[rim])


def test_the_skull_is_trimmed_into_the_rounded_hull_on_the_diagonals(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A skull squarer than its silhouettes' superellipse, seen with its own silhouettes (no
    hair): behind the ears' plane its diagonals move in to the rounded hull, by about what the
    squaring added there; the rims each photo sees and everything in front of the ears' plane
    stay; without the trim (``TRIM_MAX = 0``, the default) nothing moves."""
    head, proj, _ = _scene()
    monkeypatch.setattr(H, "TRIM_MAX", 0.04)  # (off by default: the synthetic heads' backs)
    skull, phi = _squared(head, 0.15)
    own = {v: H._skull_mask(skull, head.triangles, proj, v, (SIZE, SIZE)) for v in PHOTO_VIEWS}
    lm = head.landmarks
    height = float(skull[lm["head_top"], 1] - skull[lm["chin"], 1])
    x0, z0 = float(skull[lm["nose_tip"], 0]), H.ears_depth(skull, lm)
    w = H.scalp_weights(head)
    rows = np.abs(skull[:, 1] - skull[lm["back_of_head"], 1]) < 0.15
    behind = np.cos(phi) < 0
    diagonal = np.flatnonzero(rows & behind & (np.abs(np.abs(np.sin(phi)) - 0.71) < 0.08)
                              & (w > 0.9))  # fmt: skip
    rim = np.flatnonzero(rows & behind & (np.abs(np.sin(phi)) < 0.1) & (w > 0.9))
    front = np.flatnonzero(skull[:, 2] >= z0)
    assert len(diagonal) > 20 and len(rim) > 5
    haired = H.grow_hair(skull, head, proj, own)
    moved = np.linalg.norm(haired.vertices - skull, axis=1)
    trimmed = np.asarray(haired.vertices - haired.displacement, np.float64)  # the Face's skull
    cut = np.linalg.norm(trimmed - skull, axis=1)
    # what the squaring added on the diagonals (radius × 0.15), and the trim takes most of it
    added = 0.15 / 1.15 * np.hypot(skull[diagonal, 0] - x0, skull[diagonal, 2] - z0)
    assert np.median(cut[diagonal]) > 0.4 * np.median(added)
    assert cut.max() <= H.TRIM_MAX * height + 1e-6
    assert np.median(moved[diagonal]) > 3.0 * max(np.median(moved[rim]), 1e-4)
    assert np.median(moved[rim]) < 0.004 * height
    assert cut[front].max() < 1e-6  # (float32 rounding)
    assert moved[front].max() < 0.002 * height  # a little hair where the rims' trim shows
    # the outer surface lies in the rounded hull where it was cut (within a step of the march)
    factor = H.work_factor(own["front"].shape)
    masks = H._work_masks(own, proj, skull, int(lm["chin"]), factor)
    nrm = np.asarray(facers.export.vertex_normals(skull, head.triangles), np.float64)[diagonal]
    steps = 40
    before = H._hull_inset(skull[diagonal], nrm, proj, masks, factor, (x0, z0), steps)
    after = H._hull_inset(np.asarray(haired.vertices, np.float64)[diagonal], nrm, proj, masks,
                          factor, (x0, z0), steps)  # fmt: skip
    step = H.TRIM_STEP_PX * factor / proj.scale
    assert np.median(before) > 3 * step
    # in by what lay beyond, up to TRIM_MAX (a step's slack; the hair there grows back within)
    left = np.maximum(before - H.TRIM_MAX * height, 0.0)
    assert np.median(after) <= np.median(left) + 2 * step
    assert np.median(after) < 0.6 * np.median(before)
    monkeypatch.setattr(H, "TRIM_MAX", 0.0)
    none = H.grow_hair(skull, head, proj, own)
    assert np.abs(none.vertices - skull.astype(np.float32)).max() < 1e-5


def test_hair_is_bounded_and_none_gives_none() -> None:
    head, proj, own = _scene()
    everything = {v: np.ones_like(m) for v, m in own.items()}
    lm = head.landmarks
    height = float(head.vertices[lm["head_top"], 1] - head.vertices[lm["chin"], 1])
    haired = H.grow_hair(head.vertices, head, proj, everything, max_fraction=0.1)
    assert np.linalg.norm(haired.displacement, axis=1).max() <= 0.1 * height + 1e-6
    none = H.grow_hair(head.vertices, head, proj, everything, mode="none")
    assert not none.displacement.any() and none.figures["moved"] == 0


def test_scalp_weights_are_smooth_and_in_range() -> None:
    head = facers.load_generic()
    w = H.scalp_weights(head)
    assert w.shape == (head.n_vertices,) and w.min() >= 0.0 and w.max() <= 1.0
    assert w[head.landmarks["head_top"]] == 1.0 and w[head.landmarks["back_of_head"]] == 1.0
    # no step: along every edge the weight changes at most ~1.5 / its ramp (0.12 of the head
    # height) per model unit
    t, v = head.triangles, head.vertices
    for a, b in ((0, 1), (1, 2), (2, 0)):
        slope = np.abs(w[t[:, a]] - w[t[:, b]]) / np.linalg.norm(v[t[:, a]] - v[t[:, b]], axis=1)
        assert slope.max() < 15.0


def test_the_option_is_checked_and_reaches_the_cli() -> None:
    assert FitOptions.of(hair="none").hair.hair == "none"
    with pytest.raises(facers.InputError, match="hair"):
        FitOptions.of(hair="wig")
    with pytest.raises(facers.InputError, match="hair_max"):
        FitOptions.of(hair_max=2.0)
    from facers.fit.options import cli_arguments

    flags = {a.flag for a in cli_arguments()}
    assert {"--hair", "--hair-max"} <= flags


# --- the Face and its file --------------------------------------------------------------------


@functools.cache
def _hairy() -> Face:
    face = small_face()
    _, proj, own = _scene()
    grown = {v: _grown(m, 12) for v, m in own.items()}
    haired = H.grow_hair(face.vertices, face, proj, grown)
    out = Face(face.with_vertices(haired.vertices), face.photos, face.projection, face.report,
               prior_weights=face.prior_weights, hair=haired.displacement)  # fmt: skip
    out.texture, out.uv, out.uv_triangles = face.texture, face.uv, face.uv_triangles
    return out


def _header(members: dict[str, bytes], **changes: Any) -> bytes:
    doc = json.loads(np.lib.format.read_array(io.BytesIO(members["header"])).tobytes())
    return _npy(np.frombuffer(json.dumps({**doc, **changes}).encode(), np.uint8))


def test_the_face_keeps_the_skull_and_the_file_round_trips(tmp_path: Path) -> None:
    face = _hairy()
    assert face.hair is not None and np.abs(face.hair).max() > 0
    bald = small_face()
    assert np.allclose(face.skull, bald.vertices, atol=1e-6)
    assert np.array_equal(bald.skull, bald.vertices) and bald.hair is None
    path = face.save(tmp_path / "hairy.face")
    back = facers.load(path)
    assert same_face(back, face) and back.hair is not None
    assert np.array_equal(back.hair, face.hair)
    assert np.allclose(back.skull, bald.vertices, atol=1e-6)
    # a face without hair has no member
    assert "hair" not in _members(bald.save(tmp_path / "bald.face").read_bytes())
    with pytest.raises(facers.InputError, match="hair"):
        Face(bald, bald.photos, bald.projection, bald.report, hair=np.zeros((3, 3)))


def test_an_old_file_loads_without_hair_and_a_bad_member_is_refused(tmp_path: Path) -> None:
    face = _hairy()
    members = _members(face.save(tmp_path / "hairy.face").read_bytes())
    # version 5 (no hair member) loads, with no hair
    v5 = {k: p for k, p in members.items() if k != "hair"}
    v5["header"] = _header(members, version=5)
    old = facers.load(write_members(tmp_path / "v5.face", v5, redigest=True))
    assert old.hair is None and np.array_equal(old.vertices, face.vertices)
    # a version-5 file with a hair member is refused: version 6 added it
    v5["hair"] = members["hair"]
    with pytest.raises(FacersIOError, match="member 'hair'"):
        facers.load(write_members(tmp_path / "v5-hair.face", v5, redigest=True))
    bad = dict(members)
    hair = np.lib.format.read_array(io.BytesIO(members["hair"])).copy()
    hair[5, 1] = np.nan
    bad["hair"] = _npy(hair)
    with pytest.raises(FacersIOError, match=r"member 'hair'.*not finite"):
        facers.load(write_members(tmp_path / "nan.face", bad, redigest=True))
    hair[5, 1] = 50.0
    bad["hair"] = _npy(hair)
    with pytest.raises(FacersIOError, match=r"member 'hair'.*beyond"):
        facers.load(write_members(tmp_path / "far.face", bad, redigest=True))
    bad["hair"] = _npy(hair[:-1])
    with pytest.raises(FacersIOError, match="member 'hair'"):
        facers.load(write_members(tmp_path / "short.face", bad, redigest=True))
    bad["hair"] = _npy(hair.astype(np.float64))
    with pytest.raises(FacersIOError, match="member 'hair'"):
        facers.load(write_members(tmp_path / "f8.face", bad, redigest=True))


def test_a_face_with_hair_poses_and_morphs_with_one_without() -> None:
    face = _hairy()
    bald = small_face()
    lm = face.landmarks
    jaw = face.pose(jaw_deg=12.0)
    moved = np.linalg.norm(jaw - face.vertices, axis=1)
    assert moved[lm["chin"]] > 0.01 and moved[lm["head_top"]] == 0.0
    smile = face.pose("happy")
    assert np.isfinite(smile).all()
    # the muscles move the face as on the skull alone (the layer leaves the face alone)
    corner = lm["mouth_corner_L"]
    bald_smile = bald.pose("happy")
    assert np.allclose(smile[corner] - face.vertices[corner],
                       bald_smile[corner] - bald.vertices[corner], atol=1e-5)  # fmt: skip
    for a, b in ((face, bald), (bald, face)):
        mid = facers.morph(a, b, 0.5)
        v = np.asarray(mid.vertices)
        assert np.isfinite(v).all()
        top = lm["head_top"]
        assert bald.vertices[top, 1] < v[top, 1] < face.vertices[top, 1]
        assert np.isfinite(mid.pose("happy")).all()


def _nape(head: facers.Head) -> Any:
    """The back of the neck: vertices behind the ears' plane, within a tenth of the head height
    above the chin's height, near the midline."""
    v, lm = head.vertices, head.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    ear_z = np.mean([v[lm[k], 2] for k in ("ear_top_L", "ear_top_R")])
    chin = v[lm["chin"], 1]
    near = (v[:, 1] > chin + 0.02 * height) & (v[:, 1] < chin + 0.1 * height)
    return np.flatnonzero(near & (v[:, 2] < ear_z - 0.1 * height) & (np.abs(v[:, 0]) < 0.1))


def test_hair_hanging_behind_the_neck_grows_on_the_nape(monkeypatch: pytest.MonkeyPatch) -> None:
    """Long hair or a ponytail hanging behind the neck down to the chin's height (the
    profiles show it behind the nape, the front beside the neck): the nape takes it, the
    throat does not; without the nape's weight (the scalp's hairline alone) it did not."""
    head, proj, own = _scene()
    lm = head.landmarks
    v = head.vertices
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    hang = {k: m.copy() for k, m in own.items()}
    px = 24  # 0.2 model units behind the neck
    for view in ("left", "right"):
        ear_name = "ear_bottom_L" if view == "left" else "ear_bottom_R"
        ear = proj.normalized(view, v[[lm[ear_name]]])[0]
        chin = proj.normalized(view, v[[lm["chin"]]])[0]
        nose = proj.normalized(view, v[[lm["nose_tip"]]])[0]
        sign = -1 if nose[0] > ear[0] else 1  # towards the back of the head
        rows = slice(int(ear[1]), int(chin[1]) + 40)
        cols = np.flatnonzero(own[view][int(chin[1]) - 5])
        back = cols.min() if sign < 0 else cols.max()
        c0, c1 = sorted((int(back), int(back) + sign * px))
        hang[view][rows, c0 : c1 + 1] = True
    nape = _nape(head)
    assert len(nape) > 5
    off = np.linalg.norm(H.grow_hair(v, head, proj, hang).displacement, axis=1)
    assert np.median(off[nape]) > 0.5 * px / proj.scale  # (0.77 of the band measured)
    below = (v[:, 1] < v[lm["chin"], 1]) & (v[:, 1] > v[lm["chin"], 1] - 0.2)
    throat = np.flatnonzero((np.abs(v[:, 0]) < 0.1) & (v[:, 2] > v[lm["chin"], 2] - 0.3) & below)
    assert len(throat) and off[throat].max() == 0.0
    assert off.max() <= 0.5 * height
    monkeypatch.setattr(H, "NAPE_HAIR", False)
    before = np.linalg.norm(H.grow_hair(v, head, proj, hang).displacement, axis=1)
    assert np.median(before[nape]) < 0.1 * np.median(off[nape])


def test_a_ponytail_hanging_far_behind_the_neck_is_grown_to_the_profiles_outline(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """A ponytail hanging from the back of the head to below the chin, three quarters of the
    head height behind it (FRLL 014, 087: the profiles show it 0.6-0.7 head heights behind the
    neck): the nape grows out to it. With the former bound (half the head height) it stopped
    short, and with the silhouettes cut at the chin's row (rather than
    :data:`facers.fit.hair.MASK_BELOW_CHIN` below it) the rays from the nape, which point down
    and back, left the silhouette at that row."""
    size, scale = 480, 120.0
    head, proj, own = _scene(size, 250.0)
    v = head.vertices.astype(np.float64)
    lm = head.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    tail = {k: m.copy() for k, m in own.items()}
    ear_z = float(np.mean([v[lm[k], 2] for k in ("ear_top_L", "ear_top_R")]))
    reach = 0.75 * height
    for view in ("left", "right"):
        back = proj.normalized(view, v[[lm["back_of_head"]]])[0]
        chin = proj.normalized(view, v[[lm["chin"]]])[0]
        ear = proj.normalized(view, np.array([[0.0, 0.0, ear_z]]))[0]
        sign = 1 if back[0] > ear[0] else -1
        c0, c1 = sorted((int(ear[0]), int(back[0] + sign * reach * scale)))
        assert 0 < c0 and c1 < size - 1
        tail[view][int(back[1]) : int(chin[1] + 0.3 * height * scale), c0 : c1 + 1] = True
    nape = _nape(head)
    assert len(nape) > 5
    off = np.linalg.norm(H.grow_hair(v, head, proj, tail).displacement, axis=1)
    assert np.median(off[nape]) > 0.6 * height  # (0.68 measured)
    assert off.max() <= reach + 0.05 * height
    below = (v[:, 1] < v[lm["chin"], 1]) & (v[:, 1] > v[lm["chin"], 1] - 0.2)
    throat = np.flatnonzero((np.abs(v[:, 0]) < 0.1) & (v[:, 2] > v[lm["chin"], 2] - 0.3) & below)
    assert len(throat) and off[throat].max() == 0.0
    capped = H.grow_hair(v, head, proj, tail, max_fraction=0.5).displacement
    capped = np.linalg.norm(capped, axis=1)
    assert np.median(capped[nape]) < 0.5 * height < np.median(off[nape])
    monkeypatch.setattr(H, "MASK_BELOW_CHIN", 0.0)
    cut = np.linalg.norm(H.grow_hair(v, head, proj, tail).displacement, axis=1)
    assert np.median(cut[nape]) < 0.9 * np.median(off[nape])  # (0.56 against 0.68)


def test_the_shoulders_beside_the_neck_in_the_front_photo_grow_no_hair(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Below the chin the front photo shows the shoulders beside the neck: with the
    silhouettes' rows down to :data:`facers.fit.hair.MASK_BELOW_CHIN` below the chin, the
    front counts there only within the fitted neck, so they grow no hair on the sides of the
    neck (FRLL 025: flaps beside the neck, textured with the shirt)."""
    size, scale = 480, 120.0
    head, proj, own = _scene(size, 250.0)
    v = head.vertices.astype(np.float64)
    lm = head.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    chin = proj.normalized("front", v[[lm["chin"]]])[0]
    own["front"][int(chin[1]) + 3 : int(chin[1] + 0.2 * height * scale), 20 : size - 20] = True
    off = np.linalg.norm(H.grow_hair(v, head, proj, own).displacement, axis=1)
    assert off.max() < 0.01 * height
    monkeypatch.setattr(H, "FRONT_NECK_ONLY", False)
    wings = np.linalg.norm(H.grow_hair(v, head, proj, own).displacement, axis=1)
    assert wings.max() > 0.1 * height  # (0.27 measured)


def _forehead(head: facers.Head, lo: float, hi: float, facing: float = 0.7) -> Any:
    """Forehead vertices in front of the ears' plane, facing forward (n_z > ``facing``) and
    at lateral offsets |x − nose| in [lo, hi] model units, where the scalp's weight is 0 and
    the forehead's 1 (above the brows' top by the hairline's ramp, below half way to the
    top)."""
    v, lm = head.vertices.astype(np.float64), head.landmarks
    n = facers.export.vertex_normals(v, head.triangles)
    scalp, fore = H.scalp_weights(head, "scalp"), H.scalp_weights(head, "forehead")
    rel = np.abs(v[:, 0] - v[lm["nose_tip"], 0])
    sel = (scalp == 0.0) & (fore == 1.0) & (n[:, 2] > facing) & (rel >= lo) & (rel <= hi)
    return np.flatnonzero(sel & (v[:, 2] > H.ears_depth(v, lm)))


def test_a_fringe_the_profiles_show_grows_in_front_of_the_forehead(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """Hair swept forward over the forehead (a quiff, a fringe standing off it): the profiles
    show it in front of the forehead from the brows' top up, the front photo shows nothing of
    it. The forehead below the scalp's hairline takes it; with the scalp's hairline alone (half
    way from the brows to the head top) it did not, and at ±45° the photo's hair lay beyond the
    render above the forehead (FRLL 101, 104)."""
    head, proj, own = _scene()
    lm = head.landmarks
    v = head.vertices
    brows = np.concatenate([np.asarray(head.feature_lines[k]) for k in ("brow_L", "brow_R")])
    px = 12  # 0.1 model units in front of the forehead
    quiff = {k: m.copy() for k, m in own.items()}
    for view in ("left", "right"):
        nose = proj.normalized(view, v[[lm["nose_tip"]]])[0, 0]
        eye = proj.normalized(view, v[[lm["eye_outer_L" if view == "left" else "eye_outer_R"]]])
        sign = -1 if nose < eye[0, 0] else 1  # towards the nose
        top = int(proj.normalized(view, v[brows])[:, 1].min())  # the brows' top row
        grown = _grown(own[view], px)
        cols = (np.arange(SIZE) - eye[0, 0]) * sign > 0
        quiff[view][:top, cols] |= grown[:top, cols]
    mid = _forehead(head, 0.0, 0.05)
    assert len(mid) > 3
    off = np.linalg.norm(H.grow_hair(v, head, proj, quiff).displacement, axis=1)
    assert np.median(off[mid]) > 0.6 * px / proj.scale  # (0.9 of the band measured)
    assert off[brows].max() == 0.0 and off[lm["nose_tip"]] == 0.0
    monkeypatch.setattr(H, "FOREHEAD_HAIR", False)
    before = np.linalg.norm(H.grow_hair(v, head, proj, quiff).displacement, axis=1)
    assert before[mid].max() == 0.0


def test_the_temples_hair_in_the_front_photo_leaves_the_forehead_bare() -> None:
    """Hair beside the temples (the front photo's silhouette beyond the skull on the forehead's
    rows) with a bare forehead (the profiles show the skull): the forehead's corners below the
    scalp's hairline take none of it. With the front photo's share (its rim is the temples',
    not the forehead's) they took a quarter of it, and at ±45° the far forehead bulged beyond the
    photo's (FRLL 001 R, 036 R)."""
    head, proj, own = _scene()
    v = head.vertices.astype(np.float64)
    lm = head.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    brows = np.concatenate([np.asarray(head.feature_lines[k]) for k in ("brow_L", "brow_R")])
    px = 12
    temples = {k: m.copy() for k, m in own.items()}
    top = int(proj.normalized("front", v[brows])[:, 1].min())
    temples["front"][:top] |= _grown(own["front"], px)[:top]
    half = abs(v[lm["ear_top_L"], 0] - v[lm["ear_top_R"], 0]) / 2
    corners = _forehead(head, 0.3 * half, half, facing=0.0)
    assert len(corners) > 3
    w = H.scalp_weights(head, "forehead")
    kw: dict[str, Any] = {"max_offset": 0.5 * height, "chin": int(lm["chin"])}
    mean_all = H.hair_offsets(v, head.triangles, w, proj, temples, **kw)
    assert np.median(mean_all[corners]) > 0.2 * px / proj.scale
    off = np.linalg.norm(H.grow_hair(v, head, proj, temples).displacement, axis=1)
    assert np.median(off[corners]) < 0.05 * px / proj.scale  # (0.27 and 0.014 measured)
