"""The texture mosaic of a customized face (SPEC §2, steps 1–4).

Layout
------
The mosaic has the normalized front photo's height ``H`` and rows: mosaic row ``r`` shows the
model height ``y = (rows["front"] − r) / s`` in every strip (the side photos are shifted
vertically by their own row offsets, :class:`facers.projection.Projection`). Its columns are::

    [ right strip (w2) | front crop f1 .. f2 (w1) | left strip (w3) ]

``f1``/``f2`` are the front photo's columns of the fitted mesh's eye corners
``eye_outer_R``/``eye_outer_L`` (rounded), ``w1 = f2 − f1``. The front crop is the front photo
unchanged (a column gather, no resampling). The strip widths are the widest row's depth span at
the photos' scale (about one texel per photo pixel there).

Side warps (§2.1)
-----------------
Each side strip is its side photo warped horizontally, **row by row**: strip column ↔ strip
parameter ``t`` (0 at the outer edge, 1 at the join) ↔ depth ``z`` ↔ side-photo column
(``cr + s·z`` right, ``cl − s·z`` left). Four **control columns** per row, from the fitted mesh:

* ``t = 0``: the **back-of-head boundary** ``z_b(r)``, the mesh's smallest depth on the row (the
  back silhouette in the side photo);
* the **ear's back and front edges** (the ear feature line's smallest and largest depth on the
  row); they land on fixed strip columns (their median fractions over the ear's rows), so the
  ear's edges become straight mosaic columns — the "deformation feature lines" mapped onto
  lines. Beyond the ear's rows these two controls sit on their own columns (the map is linear
  there), reached smoothly over :data:`SMOOTH_ROWS` rows;
* ``t = 1``: the **eye-corner vertical** as that side photo sees it: the depth ``z_c(r)`` of the
  front-facing skin on the plane ``x = x_eye``, the 3D curve the front photo sees as the vertical
  through the eye corner. It lands on the join, so a vertex on it gets the same mosaic column
  from both views.

**Join correction.** Where the fit report has the photos' eye-corner keypoints (front and
side), the side photo is sampled ``delta`` deeper than the mesh at the join: the depth the
side keypoint shows minus the mesh's depth under the front keypoint (:func:`_join_delta`),
fading linearly to 0 at the ear's front edge, so the ear and the back of the head keep their
registration. Without it, a mesh whose eye region sits in front of the person's shows the side
photo's eye just outside the join: a second eye at the temple (FRLL 037: delta −0.10, 41 px).
The uv keep the mesh's depths; the side renders then overlay their photos a little less
exactly near the join (FRLL median side-view PSNR −0.7 to −1 dB, synthetic unchanged).
**Per-row registration** (:func:`_join_profile`) then refines that correction row by row from
the temples to the chin: the depth at which the side photo shows the colour the front photo
shows at the join (a Viterbi path with a prior towards the keypoints' correction). Where the
fitted cheeks lie in front of the person's, the side strip otherwise showed the lips' and
chin's profile next to the join, a "second profile" on the far cheek in three-quarter views
(FRLL 025), and under a fringe the background (pale wedges at FRLL 005's temples).

Between the controls the map t → depth fraction ``(z − z_b)/(z_c − z_b)`` is a **monotone
cubic** (PCHIP) — the smooth variant §2.1 allows instead of piecewise-linear pieces, which
``warp="linear"`` gives (:data:`SIDE_WARPS`; synthetic seeds 3, 5, 7 at 512², worst view
within 0.05 dB of the cubic's; the cubic has no kinks at the ear's edges); beyond
[0, 1] it continues linearly, so each warped image holds sensible content past its join, which
the spline needs. The curves are filled across rows the mesh misses and box-smoothed over
:data:`SMOOTH_ROWS` rows. The warp runs through the Rust piecewise-affine kernel
(:func:`facers.warp_piecewise_affine`) on a grid: nodes every :data:`GRID_ROWS` rows, at
:data:`T_SAMPLES` values of ``t`` inside the strip and every :data:`GRID_COLS` columns outside.

Joins (§2.3)
------------
The three full-width images are joined by :func:`facers.blend.blend_mosaic`; its weights are the
strips with each join ramped linearly over :data:`JOIN_RAMP` of the height, and its levels keep
its reach (≈ ``3 · 2^levels`` px) within the narrowest strip, so the front crop keeps the front
photo's low frequencies. ``Mosaic.plain`` is the hard join (Fig. 4a), the seam reference of
:func:`seam_ratios`. The mosaic's two ends meet at the back of the head (x = 0); there each
strip's outer :data:`BACK_FADE` mixes in the other side photo sampled at the same depths, half
and half at the edge (:func:`_fade_back_seam`), so the back of the head shows no seam (a
feature only one photo has, a mole on the neck, then shows faintly on both sides).

Texture coordinates (eq. 4)
---------------------------
A vertex between the eye corners' x that faces the front camera (its unit normal's z above
:data:`FRONT_MIN_NZ`: not the crown, which the front photo sees edge-on) or, below the brows,
lies in front of the eye-corner curve (under the nose, under the chin: a side strip would clamp
it to its join column, a streak) takes its front-photo column shifted into the front crop —
unless the front photo shows the background there (the fitted mesh wider than the person: the
jaw's underside, the neck; a colour test against each row's border colour, :data:`BG_DISTANCE`);
any other takes the side photo of its half (``x < 0``: ``right``) **through the same warp**: its
depth fraction at its row, inverted through that row's cubic (a table of :data:`T_SAMPLES`
values), clamped to [0, 1] (a vertex behind the back-of-head boundary lands on the strip's outer
edge). The row is the vertex's mosaic row, clamped to the image. Coordinates are normalized to
[0, 1], origin top-left, v down (pixel centres: ``u = (col + 0.5) / W``).

The two ends of the mosaic meet at the back of the head (x = 0, z < 0): a triangle straddling it
would span the whole mosaic. :func:`apply_texture` therefore sets ``face.uv`` to (3N + 1, 2):
the per-vertex uv (rows 0 … N−1) followed by every vertex's uv forced into the right and the
left strip (and the mouth patch's row, below), and ``face.uv_triangles`` (T, 3) indexes it per
corner; a triangle whose corners span more than :data:`MAX_UV_SPAN` of the mosaic's width (it
straddles the back-of-head seam, or the crown where the two strips meet above the front crop)
uses the copies of its centroid's side.

**Inside the mouth** no photo sees the surface (the front photo shows the lips in front of it):
vertices in the front crop, strictly between the mouth corners' x (a margin beyond them painted
the skin folding in at the corners dark, visible from three-quarter views) near the lips and
hidden from the front camera (a z-buffer test, :data:`HIDDEN_TOL`) are inside; triangles with
all corners inside take one extra uv row (``face.uv[3N]``) at a :data:`MOUTH_PATCH`-pixel block
painted below the mesh's lowest row (texels no vertex uses) in the lips' median colour times
:data:`MOUTH_SHADE`, so an open jaw shows a dark mouth, not stretched lips. (On FRLL 001 the
fitted mouth is wider than the person's: thin dark lines then show at the mouth corners even
with the jaw closed.)

``facers.render``, the OBJ writer (``vt`` table, ``f v/vt/vn``) and the .glb writer (vertices
split at the seam) all use the per-corner table.

Measured (``benches/bench_texture.py``; 2 shared cores)
-------------------------------------------------------
* **Time**: the whole stage (:func:`apply_texture`) on FRLL faces at 1350²: median 0.36–0.54 s
  over the four subjects in three runs (0.31–0.56 s, the machine's speed varying; ~60 ms of it
  the light estimate and the choice, ~35 ms the join registration); target < 1 s. The two
  full-width side warps (Rust) take about 25 ms each, the spline 90 ms.
* **Seams** (:func:`seam_ratios`, rows head top to chin, against the photos' own hard join —
  Fig. 4a — also for a de-lit mosaic): synthetic seeds 3, 5, 7 at 512², with and without
  per-view exposure, 0.12–0.22; FRLL 0.12–0.25; target ≤ 1/3. (Against the de-lit photos' hard
  join, ``shading["seam_ratio_vs_delit_plain"]``, up to 0.57: de-lighting already removes most
  of the step, and what the blend leaves, 5–7 grey levels, is 6–12 % below the baked mosaic's.)
* **Faithfulness** (:func:`faithfulness`: renders through each photo's camera with
  :func:`photo_light`, PSNR in the face region: chin to above the brows, in front of the ears):
  synthetic seeds 3, 5, 7 at 512², de-lit, worst view 31.1–33.1 dB (median 32.8; 28.3–31.2
  before the fit's smoothing and eye-corner changes of 2026-12-17); baked 20.2–25.8 (seed 3
  worst).
  With the *ground-truth* mesh and cameras the de-lit mosaic gives 32.8–36.4 dB (baked 20.3–28.2):
  the rest is the fit's. FRLL (baked, inside the fitted silhouette): medians front 18.6, left
  21.5, right 20.1 dB (18.8 / 21.1 / 19.7 before those changes; 21.2 and 20.3 with the
  strips' outer edge at the mesh's back boundary, which reproduced the photos' background
  where the fitted head reaches behind the person's, and showed it as a pale stripe down the
  back of the head: :func:`_back_inset`). There the
  fitted mesh is the limit: it is wider than the person in the front photo (its eye corners
  project 20–40 px outside the photo's, its ears and jaw lie outside the face outline, where
  the front render shows the side photos or the background). The per-row join registration
  took the synthetic median worst view from 29.2 to 29.7 dB and FRLL's silhouette medians
  from 18.6 / 21.2 / 20.3 to 18.8 / 21.2 / 20.3 (front / left / right, before the back inset)
  — and the second profile and the temple wedges out of the FRLL renders, which is what it
  is for.

Tried and dropped
-----------------
* Joining at the photos' own eye-corner keypoints (front and side) instead of the mesh's: the
  front crop narrows and the side strips then show the side photo's eye next to the front
  photo's (worse to look at on FRLL, front PSNR −1 dB).
* The join correction over the whole strip (not faded towards the ear): side views' PSNR down
  by up to 3 dB on FRLL.
* Moving the vertices the side photo cannot see behind the ear (z-buffer test) to the column
  just behind the ear's back edge: the ear's back then shows horizontal streaks (one colour per
  row), worse than the copy of the ear's front it shows otherwise.
* Clamping the strips to the person's silhouette in the side photos (a background test): it
  rarely clamps, slows the stage (full-image colour-distance passes) and lowered the side views'
  PSNR on FRLL by 1–1.5 dB.

Not done: vertices the chosen side photo does not see because something else is in front
(behind the ears) take whatever that photo shows there (the ear) rather than an inpainted
colour; the ears seen from the front are streaked (their rims are edge-on to the side
cameras); de-lighting assumes one white directional light plus ambient and no shadows (no
per-channel exposure: the blend hides those).
"""

from __future__ import annotations

import time

import numpy as np
from numpy.typing import NDArray

from ..blend import blend_mosaic, default_levels
from ..errors import InputError
from ..export import vertex_normals
from ..face import Face
from .delight import hidden_from_photo, shading_choice
from .mosaic_warps import (
    _SIDES,
    FRONT_MIN_NZ,
    JOIN_RAMP,
    MAX_UV_SPAN,
    MIN_SPAN,
    MOUTH_PATCH,
    MOUTH_SHADE,
    SEAM_BAND,
    SIDE_WARPS,
    T_SAMPLES,
    Mosaic,
    _back_curve,
    _back_inset,
    _controls,
    _eye_curve,
    _fade_back_seam,
    _fraction_at,
    _front_edges,
    _join_delta,
    _join_profile,
    _on_background,
    _rows_of,
    _t_of_fraction,
    _warp_side,
    pchip,
)

__all__ = [
    "JOIN_RAMP",
    "MAX_UV_SPAN",
    "SIDE_WARPS",
    "Mosaic",
    "apply_mosaic",
    "build_mosaic",
    "face_rows",
    "pchip",
    "seam_ratios",
    "texture_face",
]


def build_mosaic(
    face: Face, *, blend: bool = True, photos: dict[str, NDArray[np.uint8]] | None = None,
    warp: str = "cubic",
) -> Mosaic:  # fmt: skip
    """The mosaic of ``face`` (module docstring), blended and plain.

    Parameters
    ----------
    face : Face
    blend : bool, default True
        Also blend the joins (else ``image`` is the plain mosaic).
    photos : dict of view -> (H, W, 3) uint8, optional
        The images to sample instead of ``face.photos`` (same sizes): the de-lit photos
        (:func:`delit_photos`). The geometry always comes from ``face``.
    warp : {"cubic", "linear"}
        The side warps' map between the control columns (:data:`SIDE_WARPS`).

    Raises
    ------
    InputError
        The normalized photos differ in size, an eye corner (or the eye-corner curve as a side
        photo sees it) falls outside its photo, or the strips would be empty.
    """
    if warp not in SIDE_WARPS:
        raise InputError(f"warp: expected one of {', '.join(SIDE_WARPS)}, got {warp!r}")
    sizes = {view: face.photos[view].shape for view in ("front", "left", "right")}
    if len({sz[:2] for sz in sizes.values()}) != 1:
        got = ", ".join(f"{k} {sz[1]} x {sz[0]}" for k, sz in sizes.items())
        raise InputError(f"face.photos: the normalized photos must have one size, got {got}")
    src = face.photos if photos is None else photos
    front = src["front"]
    height, width = front.shape[:2]
    p = face.projection
    s = p.scale
    m = Mosaic()
    m.warp = warp
    v = np.asarray(face.vertices, np.float64)
    for side, name, _ in _SIDES:
        m.x_eye[side] = float(v[face.landmarks[name], 0])
    c_r = p.cols["front"] + s * m.x_eye["right"]
    c_l = p.cols["front"] + s * m.x_eye["left"]
    for name, c in (("eye_outer_R", c_r), ("eye_outer_L", c_l)):
        if not 0 <= c <= width - 1:
            raise InputError(
                f"face: the eye corner {name} projects to column {c:.1f}, outside the front "
                f"photo (0 … {width - 1})"
            )
    m.f1, m.f2 = round(c_r), round(c_l)
    m.w1 = m.f2 - m.f1
    if m.w1 < 2:
        raise InputError(f"face: the eye corners are {m.w1} px apart in the front photo")
    zb = _back_curve(face, height)
    eye_row = round(float(_rows_of(face, v[face.landmarks["eye_outer_R"]][None, 1])[0]))
    eye_row = min(max(eye_row, 0), height - 1)
    edges = _front_edges(face)
    for side, name, ear in _SIDES:
        m.zc[side] = _eye_curve(face, m.x_eye[side], height, edges)
        # near the top of the head the two curves come close (or cross, after filling): keep
        # the strip at least MIN_SPAN deep there
        m.zb[side] = np.minimum(zb, m.zc[side] - MIN_SPAN)
        # the eye-corner curve must be inside the side photo at the face's rows
        z = m.zc[side][eye_row]
        c = p.cols[side] + s * z if side == "right" else p.cols[side] - s * z
        side_w = face.photos[side].shape[1]
        if not 0 <= c <= side_w - 1:
            raise InputError(
                f"face: the eye corner projects to column {c:.1f}, outside the {side} photo "
                f"(0 … {side_w - 1})"
            )
        m.knots[side], m.fractions[side] = _controls(face, ear, m.zc[side], m.zb[side])
        m.delta[side] = _join_profile(face, m, side, _join_delta(face, m, side, name, edges), src)
        m.back_inset[side] = _back_inset(face, m, side)
        m.table[side] = _fraction_at(m, side, np.linspace(0.0, 1.0, T_SAMPLES))
    # strip widths: the widest row's depth span at the photos' scale (about one texel per
    # photo pixel there)
    m.w2 = max(2, round(s * float(np.max(m.zc["right"] - m.zb["right"]))))
    m.w3 = max(2, round(s * float(np.max(m.zc["left"] - m.zb["left"]))))
    total = m.w2 + m.w1 + m.w3
    images: dict[str, NDArray[np.uint8]] = {}
    # the front crop is the photo itself; beyond it the edge columns repeat
    src_cols = np.clip(np.arange(total) - m.w2 + m.f1, 0, width - 1)
    images["front"] = np.ascontiguousarray(front[:, src_cols])
    for side in ("right", "left"):
        images[side] = _warp_side(face, m, side, total, photos=photos)
    _fade_back_seam(face, m, images, photos)
    strip = np.zeros(total, np.int64)
    strip[m.w2 : m.w2 + m.w1] = 1
    strip[m.w2 + m.w1 :] = 2
    m.images = [images["right"], images["front"], images["left"]]
    m.masks = [np.broadcast_to(strip[None, :] == k, (height, total)) for k in range(3)]
    # the spline reaches about 3 · 2^levels px from a join: keep that within the narrowest
    # strip, so the front crop keeps the front photo's low frequencies (measured on synthetic
    # seed 5 at 512²: worst view 24.5 dB with OpenCV-style default levels, 25.7 with these)
    narrowest = min(m.w1, m.w2, m.w3)
    m.levels = int(
        np.clip(np.floor(np.log2(max(narrowest, 6) / 3.0)), 1, default_levels(height, total))
    )
    # the spline's weights: the strips with each join ramped linearly over JOIN_RAMP of the
    # height (the finest band would otherwise switch within one pixel)
    ramp = max(1.0, JOIN_RAMP * height)
    mid = np.arange(total) + 0.5
    a = np.clip((mid - m.w2) / ramp + 0.5, 0.0, 1.0)  # 0: right image, 1: front
    b = np.clip((mid - (m.w2 + m.w1)) / ramp + 0.5, 0.0, 1.0)  # 1: left image
    m.weights = [
        np.broadcast_to(w[None, :].astype(np.float32), (height, total)) for w in (1 - a, a - b, b)
    ]
    plain = images["front"].copy()
    plain[:, : m.w2] = images["right"][:, : m.w2]
    plain[:, m.w2 + m.w1 :] = images["left"][:, m.w2 + m.w1 :]
    m.plain = plain
    if blend:
        m.image = np.asarray(
            blend_mosaic(m.images, m.weights, levels=m.levels, out_dtype=np.uint8), np.uint8
        )
    else:
        m.image = m.plain
    return m


def _uv_pixels(
    face: Face, m: Mosaic, force: str | None = None, normals: NDArray[np.float32] | None = None
) -> NDArray[np.float64]:
    """(N, 2) mosaic pixel (col, row) of every vertex; ``force`` = "right"/"left" puts every
    vertex in that strip. ``normals``: the model-frame vertex normals, if already known."""
    v = np.asarray(face.vertices, np.float64)
    p = face.projection
    height = m.image.shape[0]
    rows = np.clip(_rows_of(face, v[:, 1]), 0, height - 1)
    ri = np.round(rows).astype(np.int64)
    out = np.empty((len(v), 2))
    out[:, 1] = rows
    side_r = v[:, 0] < 0 if force is None else np.full(len(v), force == "right")
    col = np.empty(len(v))
    in_front = np.zeros(len(v), bool)
    for side, sel in (("right", side_r), ("left", ~side_r)):
        zc, zb = m.zc[side][ri[sel]], m.zb[side][ri[sel]]
        frac = (v[sel, 2] - zb) / (zc - zb)
        t = _t_of_fraction(m, side, ri[sel], frac)  # eq. 4 carried through the side warp
        col[sel] = t * m.w2 if side == "right" else m.w2 + m.w1 + (1.0 - t) * m.w3
        in_front[sel] = frac > 1.0
    if force is None:
        between = (v[:, 0] >= m.x_eye["right"]) & (v[:, 0] <= m.x_eye["left"])
        # between the eye corners the front photo serves every vertex facing it and every
        # vertex in front of the eye-corner curve (under the nose and chin): a side strip
        # would clamp those to its join column, a streak
        if normals is None:
            normals = vertex_normals(face.vertices, face.triangles)
        n_z = normals[:, 2]
        below_brows = v[:, 1] < max(
            v[face.landmarks[k], 1] for k in ("brow_inner_L", "brow_inner_R")
        )
        # the crown is seen edge-on by the front camera: there the side photos serve (the
        # front photo would streak its top rows, background included, over the head)
        front = between & ((n_z > FRONT_MIN_NZ) | (in_front & below_brows))
        photo_col = p.cols["front"] + p.scale * v[:, 0]
        # where the fitted mesh is wider than the person (the jaw's underside, the neck), the
        # front photo shows the background: those take their side photo instead
        front &= ~_on_background(face, "front", np.stack([photo_col, rows], axis=1))
        fcol = photo_col - m.f1 + m.w2
        col = np.where(front, fcol, col)
    out[:, 0] = np.clip(col, 0, m.image.shape[1] - 1)
    return out


def _normalize(px: NDArray[np.float64], m: Mosaic) -> NDArray[np.float32]:
    h, w = m.image.shape[:2]
    return np.stack([(px[:, 0] + 0.5) / w, (px[:, 1] + 0.5) / h], axis=1).astype(np.float32)


def seam_ratios(
    m: Mosaic, rows: slice | None = None, plain: NDArray[np.uint8] | None = None
) -> dict[str, float]:
    """The seam figure at each join (issue 5, Fig. 4a): the mean absolute colour difference
    between the means of the :data:`SEAM_BAND` columns either side of the join, in the blended
    mosaic over the plain one (0: no jump left; 1: the plain join's).

    Parameters
    ----------
    m : Mosaic
    rows : slice, optional
        Rows to measure (default: all).
    plain : (H, W, 3) uint8, optional
        The plain join to compare with instead of ``m.plain`` (at least around the joins): for
        a de-lit mosaic, the photos' own plain join (:func:`_photos_plain_join`).
    """
    sel = slice(None) if rows is None else rows
    out = {}
    for side, j in (("right", m.w2), ("left", m.w2 + m.w1)):
        jumps = []
        for img in (m.image, m.plain if plain is None else plain):
            x = img[sel, j - SEAM_BAND : j + SEAM_BAND].astype(np.float64)
            a, b = x[:, :SEAM_BAND].mean(axis=1), x[:, SEAM_BAND:].mean(axis=1)
            jumps.append(float(np.abs(a - b).mean()))
        out[side] = jumps[0] / max(jumps[1], 1e-9)
    return out


def _photos_plain_join(face: Face, m: Mosaic) -> NDArray[np.uint8]:
    """``m.plain`` with the :data:`SEAM_BAND` columns each side of both joins taken from the
    photos as given (the front photo, the side photos warped): the hard join of Fig. 4a that
    :func:`seam_ratios` compares a de-lit mosaic with."""
    out: NDArray[np.uint8] = np.array(m.plain, dtype=np.uint8)
    total = m.w2 + m.w1 + m.w3
    front = face.photos["front"]
    for side, j in (("right", m.w2), ("left", m.w2 + m.w1)):
        cols = np.arange(j - SEAM_BAND, j + SEAM_BAND)
        in_crop = (cols >= m.w2) & (cols < m.w2 + m.w1)
        fc = cols[in_crop]
        out[:, fc] = front[:, np.clip(fc - m.w2 + m.f1, 0, front.shape[1] - 1)]
        sc = cols[~in_crop]
        span = (float(sc.min()) - 0.5, float(sc.max()) + 0.5)
        warped = _warp_side(face, m, side, total, span=span)
        first = max(0, int(np.floor(span[0] + 0.5)))
        out[:, sc] = warped[:, sc - first]
    return out


def face_rows(face: Face, height: int) -> slice:
    """The mosaic rows from the head-top landmark to the chin (where seams are measured)."""
    v = np.asarray(face.vertices, np.float64)
    r = _rows_of(face, v[[face.landmarks["head_top"], face.landmarks["chin"]], 1])
    r0, r1 = (int(np.clip(round(float(x)), 0, height)) for x in r)
    return slice(r0, max(r1, r0 + 1))


def texture_face(face: Face) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """The texture mosaic of ``face`` and its per-vertex texture coordinates.

    Returns
    -------
    texture : (H, W, 3) uint8
        [right strip | front crop | left strip], blended (module docstring).
    uv : (N, 2) float32
        Per vertex, in [0, 1], origin top-left, v down.

    Raises
    ------
    InputError
        Photos of different sizes, eye corners outside a photo (:func:`build_mosaic`).
    """
    m = build_mosaic(face)
    return m.image, _normalize(_uv_pixels(face, m), m)


def _mouth_inside(
    face: Face, uv_px: NDArray[np.float64], m: Mosaic, hidden: NDArray[np.bool_] | None = None
) -> NDArray[np.bool_]:
    """(N,) the vertices inside the mouth: in the front crop, behind the lips (hidden from the
    front camera: ``hidden``, :func:`_hidden_from`, if already known), within the mouth
    corners and a little above and below the lips."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    x0, x1 = v[lm["mouth_corner_R"], 0], v[lm["mouth_corner_L"], 0]
    y0, y1 = v[lm["lower_lip_mid"], 1] - 0.06, v[lm["upper_lip_mid"], 1] + 0.06
    in_crop = (uv_px[:, 0] >= m.w2) & (uv_px[:, 0] < m.w2 + m.w1)
    box = (v[:, 0] > x0) & (v[:, 0] < x1) & (v[:, 1] > y0) & (v[:, 1] < y1)
    cand: NDArray[np.bool_] = in_crop & box
    if not cand.any():
        return cand
    out: NDArray[np.bool_] = cand & (hidden_from_photo(face, "front") if hidden is None else hidden)
    return out


def _paint_mouth_patch(
    face: Face, m: Mosaic, uv_px: NDArray[np.float64], inside: NDArray[np.bool_]
) -> tuple[float, float] | None:
    """Paint the mouth's inside colour (the lips' median colour in the front photo times
    :data:`MOUTH_SHADE`) as a block into rows of the mosaic below the lowest vertex (which no
    vertex uses), in the front crop's middle; return its centre pixel, or None without room."""
    height = m.image.shape[0]
    lowest = int(np.ceil(uv_px[:, 1].max())) + 2
    rows = min(MOUTH_PATCH, height - lowest)
    if rows < 4 or not inside.any():
        return None
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    lips = ~inside & (
        np.abs(v[:, 1] - 0.5 * (v[lm["lower_lip_mid"], 1] + v[lm["upper_lip_mid"], 1])) < 0.04
    )
    lips &= (v[:, 0] > v[lm["mouth_corner_R"], 0]) & (v[:, 0] < v[lm["mouth_corner_L"], 0])
    lips &= (uv_px[:, 0] >= m.w2) & (uv_px[:, 0] < m.w2 + m.w1)
    if not lips.any():
        return None
    c = np.clip(np.round(uv_px[lips, 0]), 0, m.image.shape[1] - 1).astype(np.int64)
    r = np.clip(np.round(uv_px[lips, 1]), 0, height - 1).astype(np.int64)
    colour = np.median(m.image[r, c].astype(np.float64), axis=0) * MOUTH_SHADE
    c0 = m.w2 + m.w1 // 2 - MOUTH_PATCH // 2
    block = np.round(colour).astype(np.uint8)
    for img in (m.image, m.plain):
        img[lowest : lowest + rows, max(c0, 0) : c0 + MOUTH_PATCH] = block
    return float(c0 + MOUTH_PATCH // 2), float(lowest + rows // 2)


def apply_mosaic(
    face: Face, *, delight: bool | None = None, warp: str = "cubic", sheen: bool = True
) -> Face:
    """Give ``face`` its ``texture``, ``uv`` (3N + 1, 2; 3N without room for the mouth patch) and
    per-corner ``uv_triangles`` (module docstring; ``face.uv[:N]`` is the per-vertex uv) and
    return it; ``facers.render(face)``
    then draws it textured and ``face.export`` writes the texture.

    Parameters
    ----------
    face : Face
    delight : bool, optional
        Build the mosaic from de-lit photos (module docstring, "Shading"): ``True`` always (when
        the lights can be estimated), ``False`` never, ``None`` (default) when that makes the
        photos agree better (:func:`shading_errors`, :data:`DELIGHT_GAIN`).
    warp : {"cubic", "linear"}
        The side warps' map between their control columns: the monotone cubic (default) or
        the paper's piecewise-linear stretch (:data:`SIDE_WARPS`).
    sheen : bool, default True
        The photos' light with a sheen (:func:`facers.texture.apply_texture`).

    Also sets ``face.report["texture"]``: the mosaic's ``width`` and ``height``, the strip
    widths ``w2, w1, w3``, the :func:`seam_ratios` at both joins (rows head top to chin), the
    ``shading`` (``mode`` "delit" or "baked", the :func:`shading_errors`, and when de-lit each
    photo's light for :func:`photo_light`) and the stage's ``seconds``.

    Raises
    ------
    InputError
        Photos of different sizes, eye corners outside a photo (:func:`build_mosaic`).
    """
    t0 = time.perf_counter()
    if warp not in SIDE_WARPS:
        raise InputError(f"warp: expected one of {', '.join(SIDE_WARPS)}, got {warp!r}")
    photos, shading, views = shading_choice(face, delight, sheen=sheen)
    m = build_mosaic(face, photos=photos, warp=warp)
    n = face.n_vertices
    px = _uv_pixels(face, m, normals=None if views is None else views.normals)
    uv = _normalize(px, m)
    uv_r = _normalize(_uv_pixels(face, m, "right"), m)
    uv_l = _normalize(_uv_pixels(face, m, "left"), m)
    t = np.asarray(face.triangles, np.int64)
    u = uv[t, 0]
    # a triangle whose corners lie far apart in the mosaic crosses between regions that do not
    # meet there: the back of the head (the mosaic's two ends), the crown over the front crop;
    # its corners take the copies in the strip of its centroid's side
    straddle = (u.max(axis=1) - u.min(axis=1)) > MAX_UV_SPAN
    cx = np.asarray(face.vertices, np.float64)[t, 0].mean(axis=1)
    corners = t.copy()
    corners[straddle & (cx < 0)] += n
    corners[straddle & (cx >= 0)] += 2 * n
    table = [uv, uv_r, uv_l]
    # inside the mouth no photo sees the surface: a dark patch of the lips' colour, painted
    # where no vertex samples, serves every triangle touching it (one colour, no streak)
    inside = _mouth_inside(face, px, m, None if views is None else views.hidden["front"])
    patch = _paint_mouth_patch(face, m, px, inside)
    if patch is not None:
        table.append(_normalize(np.array([patch]), m))
        corners[inside[t].all(axis=1)] = 3 * n
    face.texture = m.image
    face.uv = np.concatenate(table)
    face.uv_triangles = corners
    rows = face_rows(face, m.image.shape[0])
    if photos is None:
        seams = seam_ratios(m, rows)
    else:
        # against the photos' own hard join (Fig. 4a); against the de-lit photos' hard join the
        # ratio is larger, as de-lighting already removed much of the step
        seams = seam_ratios(m, rows, _photos_plain_join(face, m))
        shading["seam_ratio_vs_delit_plain"] = {
            k: round(val, 4) for k, val in seam_ratios(m, rows).items()
        }
    face.report["texture"] = {
        "width": int(m.image.shape[1]),
        "height": int(m.image.shape[0]),
        "w2": m.w2, "w1": m.w1, "w3": m.w3,
        "seam_ratio": {k: round(val, 4) for k, val in seams.items()},
        "shading": shading,
        "warp": warp,
        "seconds": round(time.perf_counter() - t0, 4),
    }  # fmt: skip
    return face
