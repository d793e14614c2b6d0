"""Customize the generic head to a person from three photos (SPEC §1, steps 1–8).

The pipeline, as data flowing through the stages (each a module of its own):

1. :func:`facers.normalize.normalize` — keypoints (automatic, or the user's), normalized photos
   of one size, the person's measures l_x, l_y, l_z in normalized pixels (§1.1).
1b. **Pose** (``pose``, :func:`_side_pitch`): people hold their heads pitched differently from
   the generic head — 4–14° on the FRLL profiles (the rotation that takes the generic's nose
   tip, chin and outer eye corner onto the photo's, the same in both profiles). The mean of the
   two profiles' pitch, when at least :data:`PITCH_MIN_DEG`, rotates the generic head (rig and
   all, :func:`_pitched`) before everything below, so the fitted face keeps the photos' pose
   and ``render(face, view=...)`` still shows what each camera saw. Measured on FRLL: the
   profile line's error 3.7 → 2.8 % of the head height. Profiles pitched differently from each
   other (by :data:`PROFILE_LEVEL_MIN_DEG` or more) are first turned in their planes to the mean
   pitch (:func:`_level_profiles`; the photo's transform then has an angle).
2. Generic measures (:func:`generic_measures`): L_x, the generic head's cheek width measured as
   :mod:`facers.normalize` measures l_x (at the row of the cheek keypoints, the skin only: ears and
   eyeballs excluded, the front half of the head); L_y head top to chin; L_z nose tip to back of
   head along z.
3. Eq. 1 (:func:`facers.deform.global_transform`). The pixel measures become model units with
   ``s = l_y / L_y`` pixels per unit, so y keeps its scale and the head keeps the paper's units;
   the bounding-box centre O stays where it is.
4. Projection and **global alignment (§1.3.2)** (:class:`Projection`). Orthographic, one scale
   ``s`` for all views (the photos are normalized to one head height)::

       front:  col = c0 + s·x,   row = r0_front − s·y
       left:   col = cl − s·z,   row = r0_left  − s·y    (camera at +x, nose to the image's left)
       right:  col = cr + s·z,   row = r0_right − s·y    (camera at −x, nose to the image's right)

   The translations (c0, cl, cr and the rows r0) — the paper's (d1, d), (d2, d), (d3, d) — *are*
   the global alignment: a least-squares fit of the projected generic landmarks to the
   normalized keypoints (a translation has a closed-form fit: the mean residual). A side
   photo's row offset r0 is the front's plus the mean row difference of the points both photos
   show (head top, chin, that side's outer eye corner; :func:`_shared_row_shift`), so that y
   agrees between the views whatever the person's nose; its own fit where they share none.
5. Snakes (:func:`facers.snake.fit_snake`) on the feature lines of ``snake_lines`` (default
   :data:`SNAKE_LINES`: none, chosen by measurement, see there) in the views where
   each is a contour, started at the line's projection: lines seen from the front in the front
   photo; side lines in the side photo that sees them (``ear_L`` and the x ≥ 0 part of the
   neck in ``left``, ``ear_R`` and x < 0 in ``right``); the profile line (x ≈ 0) in **both**
   side photos, its z and y averaged (two measurements of one silhouette). A fitted point that
   moved more than ``max_move`` (default 4 % of the head height in pixels) is rejected as a
   jump to another contour; its vertex then gets no constraint from that view. Each kept point
   constrains only the component across the line (``across_only``).
5b. **Silhouettes** (``silhouettes``, :func:`_silhouette_rows`): the plain background makes
   each photo's foreground mask exact (:func:`_refined_mask`: 0.7 px mean error at 512²), and
   the outline of the projected mesh is a contour of the head in every view — the front's
   cheeks, jaw, ears and crown, the sides' profile, crown, back of the head and neck. Each rim
   vertex of the mesh's outline (one per :data:`SILHOUETTE_CELL_RATIO` × head height) is
   matched to the mask's boundary along its row (giving x in the front photo, z in a side one)
   where the outline runs up and down, along its column (giving y) where it runs across, never
   at corners or where the photo's outline runs another way there; matches farther than
   ``max_move`` and the mesh's open edges (the neck cut) do not count. Parts of the silhouette
   that are not head are left out (:func:`_silhouette_constraints`): the neck more than
   :data:`NECK_RATIO` head heights below the chin (clothing), the cranium where the view's head
   top was bounded by proportions (hair), the back of the head where its depth was. This
   replaces the profile snake: it measures the same contour against the exact mask, not the
   image's edges (measured below).
5c. **Ears** (``ears``, :mod:`facers.ears`): no silhouette shows where an ear sits along the
   head, and on real faces the generic ear lands 7–15 % of the head height in front of the
   person's after eq. 1. In each profile photo the aligned mesh is rendered around the ear and
   registered to the photo (scale and shift, by normalized cross-correlation of orientation
   fields); every :data:`EAR_LINE_STEP`-th vertex of that side's ear line is constrained in y
   and z to where the match puts it. A weak match (hair over the ear) is skipped and reported
   (``report["ears"]``). Measured at 1024², 20 synthetic subjects, true keypoints: the fit's
   vertex error went from 0.72 to 0.43 of eq. 1's alone (the ears were half of what was left).
6. Eq. 2 with the per-component rule of SPEC §1.6: the front photo gives u_x and u_y, a side
   photo u_z and u_y; u_y is averaged where both see a vertex; an unobserved component stays
   unconstrained (NaN in :class:`facers.deform.Constraints`). The keypoints also constrain
   their landmarks the same way (:func:`landmark_table`; ``landmarks``: by default the user's
   and the detected ones; a profile's eye corner gives its outer eye corner's depth and
   height), except those farther than ``max_move`` from their aligned landmark (a detection
   gone astray) or derived from facial proportions (``report["keypoints_rejected"]``).
7. Eq. 3 (:func:`facers.deform.deform`): one exponential-RBF interpolant per component,
   σ = :data:`facers.deform.DEFAULT_SIGMA_RATIO` × the head's height unless given.
   **Decision (``smoothing``): the interpolant follows the constraints in the mean, not through
   each one.** Every measured displacement carries error (a silhouette pixel, a detected
   corner, an ear match: 0.003 model units RMS at the constraints on synthetic subjects even
   with true keypoints), and exact interpolation turns the differences between neighbouring
   constraints into bumps. So
   Φ gets a diagonal λ per source (:data:`SMOOTHING`; Gaussian-process regression with the
   exponential kernel and measurement noise λ): 1 for detected keypoints, silhouettes, ears and
   snakes, 0.1 for the user's keypoints (which are then followed within a pixel or two).
   Measured against exact interpolation (λ = 0): 20 synthetic subjects at 1024², 0.435 →
   0.403 of eq. 1's error with true keypoints, 0.611 → 0.579 automatic (0.82 → 0.79 % of the
   head height); FRLL landmarks 4.7 → 4.5 % of the IOD, profile line 1.71 → 1.74 % of the head
   height. Larger σ (0.15–0.2) helped the synthetic subjects further (0.39 / 0.51 on subjects
   0–9) but not the real faces (landmarks 4.8–5.3 %, profile 1.9–2.2 %): their shapes have more
   detail than the synthetic identities' smooth bumps, so σ stays 0.1. A single λ for every
   source measured within ±0.01 of these for λ = 0.3–3; the user's keypoints at λ = 1 (as
   detected ones) cost 0.02 with true keypoints, detected ones at 0.1 cost 0.015. **Decision
   (``affine``, default ``"none"``): without eq. 3's affine part.** The displacements left
   after eq. 1 are local (a nose, a chin, the ears), and the constraints cluster on the
   contours: with the paper's exact affine part (``"exact"``) their differences are extrapolated
   linearly over the whole head (the true landmark displacements alone give 1.05 × eq. 1's
   error on subject 0; the measured ones 2.2 ×), while the kernel sum alone fades to zero a few
   σ away from them. Measured at 1024² with true keypoints on subjects 0–4 (with
   ``SILHOUETTE_COS`` 0.9): 0.80 of eq. 1's error without the affine part, 0.87 with a
   least-squares affine part (0.77 with it for z alone, 1.01 for y alone), ~1.0 with the exact
   one (see :data:`SNAKE_LINES` and ``benches/bench_customize.py`` for the full figures).
8. The result is a :class:`Face`: the generic rig on the new vertices (feature lines, landmarks,
   muscle ends and jaw move with the mesh), the normalized photos, the projections and a fit
   report. :meth:`Face.save` / :func:`load` keep it in one file (format below).

File format (``.face``)
-----------------------
An uncompressed-member NumPy ``.npz`` archive (a zip), written with ``allow_pickle=False`` and
read the same way (no pickle anywhere). Members:

``header``            uint8, the UTF-8 bytes of a JSON object: ``"format": "facers-face"``,
                      ``"version": 2``, ``"rig"`` (feature lines, their views and closure,
                      landmarks, muscles as in the rig JSON of :mod:`facers.head`, jaw pivot),
                      ``"projection"`` (scale; cols and rows per view; ``"transforms"``
                      per view, original → normalized: scale, tx, ty) and ``"report"``
``vertices``          (N, 3) float32
``triangles``         (T, 3) int64
``jaw_weights``       (N,) float32
``photo_front`` …     uint8, PNG-encoded normalized photos (``photo_left``, ``photo_right``)
``texture``           uint8, the PNG-encoded texture mosaic (only for a textured face)
``uv``                (M, 2) float32 texture coordinates, M ≥ N (with ``texture``)
``uv_triangles``      (T, 3) int64 per-corner indices into ``uv`` (with ``texture``)

Version 2 added the three texture members; version 3 the photo transforms' ``angle`` (a
profile turned to the profiles' mean pitch). Versions 1 and 2 (no texture, no angle) are still
read.
:func:`load` checks the format name, the version, every member's presence, dtype and shape, and
raises :class:`facers.FacersIOError` naming the file otherwise.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import os
import time
from collections.abc import Mapping
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .deform import Constraints, default_sigma, deform, global_transform
from .ears import EAR_MIN_SCORE, EarMatch, register_ear
from .errors import InputError
from .face import Face
from .facefile import FACE_FORMAT, load
from .head import Head, Jaw, load_generic
from .normalize import (
    VIEWS,
    Keypoints,
    Normalized,
    fill_holes,
    normalize,
    segment_foreground,
)
from .overlay import overlay
from .projection import Projection, Similarity
from .snake import ForceField, fit_snake

__all__ = [
    "FACE_FORMAT",
    "KEYPOINT_MOVE_RATIO",
    "MAX_MOVE_RATIO",
    "PITCH_MIN_DEG",
    "SMOOTHING",
    "SNAKE_LINES",
    "Face",
    "Projection",
    "customize",
    "generic_measures",
    "landmark_table",
    "load",
    "overlay",
    "subject_keypoints",
    "subject_truth",
]


#: A snake point moving more than this fraction of the head height (pixels) is rejected.
MAX_MOVE_RATIO = 0.04

#: A detected keypoint farther than this fraction of the head height (pixels) from its aligned
#: landmark is rejected as a detection gone astray (also the inlier bound of the alignment).
#: 0.04 rejected the FRLL subjects' correct outer eye and mouth corners, which lie up to 0.1
#: from the generic's: landmarks 7.9 % IOD off against 4.7 % with 0.1.
KEYPOINT_MOVE_RATIO = 0.1

#: The farthest a silhouette match may be from the mesh's outline (fraction of the head
#: height). 0.1 measured better on FRLL (profile 2.15 % against 2.9 %) but worse on synthetic
#: subjects (0.49 of eq. 1's error against 0.42: matches on neighbouring bends).
SILHOUETTE_REACH_RATIO = 0.04

#: A profile view where fewer than this fraction of the rim vertices tried find a match is
#: sparse (the generic outline far from the photo's: 0.13–0.37 on the FRLL profiles, 0.66–0.74
#: on synthetic subjects): it is matched with :data:`SILHOUETTE_WIDE_REACH_RATIO` and
#: :data:`SILHOUETTE_RELAXED`, and again from each pass's fit, up to
#: :data:`SILHOUETTE_MAX_PASSES`.
SILHOUETTE_SPARSE = 0.5
SILHOUETTE_MAX_PASSES = 3

#: A sparse profile view is matched with this reach instead (fraction of the head height)...
SILHOUETTE_WIDE_REACH_RATIO = 0.1

#: ... and this (dominance, cosine) instead of :data:`SILHOUETTE_DOMINANCE`, :data:`SILHOUETTE_COS`.
SILHOUETTE_RELAXED = (1.0, 0.9)

#: Margin (fraction of head height, pixels) of a snake's force field around its start: the
#: farthest an edge may be found.
FORCE_MARGIN_RATIO = 0.04

#: Silhouette constraints stop this many head heights (pixels) below the chin: further down a
#: real photo shows clothing.
NECK_RATIO = 0.2

#: One silhouette constraint per cell of this size (fraction of the head height, pixels).
SILHOUETTE_CELL_RATIO = 0.012

#: A silhouette point is matched along its row (column) only where the outline's normal is this
#: many times more horizontal (vertical) than vertical (horizontal)...
SILHOUETTE_DOMINANCE = 1.5

#: ... and where the photo's outline there has a normal within acos(this) (14°) of the mesh's.
#: Measured (vertex error / eq. 1's, 1024², true keypoints, subjects 0–4 and 5–9; automatic
#: keypoints, subjects 0–5): 0.97: 0.764, 0.718; 0.802. 0.9: 0.786, 0.763; 0.830. 0.7: 0.899 on
#: 0–4. A looser test lets a row match a neighbouring bend of the outline (the jaw's corner for
#: the neck). Dominance 2.5 with it: 0.759, 0.723; 0.811; 1.0 alone 0.802 on 0–4. One match
#: per cell: 0.006 × head height 0.897, 0.02 × 0.808 (0.786 at 0.012) on 0–4.
SILHOUETTE_COS = 0.97

#: Ear registration (step 5c, :mod:`facers.ears`): the farthest shift searched, as a fraction of
#: the head height (pixels); FRLL's ears are up to 0.16 behind the generic one after eq. 1.
EAR_REACH_RATIO = 0.2

#: Gaussian σ of the ear's orientation fields, fraction of the head height (3.5 px at 1024²).
EAR_BLUR_RATIO = 0.004

#: Every this-many-th vertex of an ear line takes the ear's registration as its constraint.
EAR_LINE_STEP = 3

#: The profile photos' pitch against the generic head's pose (:func:`_side_pitch`, the mean of
#: the two views) is applied when it is at least this many degrees: below it is within what
#: the faces' shapes alone give. On the synthetic subjects, whose pose is the generic's, that is
#: up to 2.2° with true keypoints and 3.7° with detected ones (subject 12: a long chin, and a
#: detected chin and eye corner a few pixels off); the FRLL profiles measure 4.4–12.6°.
PITCH_MIN_DEG = 4.0

#: When the two profiles' pitches differ by at least this many degrees, each profile photo is
#: turned in its plane, about its eye corner, to their mean (:func:`_level_profiles`): one head
#: pitch cannot match both, and the two halves of the face would follow photos that disagree
#: (a kink down the chin's midline). The three-point estimate differs by up to 0.8° between
#: the synthetic subjects' profiles, which share one pose; the FRLL profiles are 1.3–3.7° apart.
#: Turning them took the FRLL profile line from 1.82 to 1.71 % of the head height; 025's pair,
#: 1.3° apart, fitted worse turned (2.8 → 3.5 % on its right profile) and stays below the bound.
PROFILE_LEVEL_MIN_DEG = 1.5

#: The feature lines fitted by snakes by default (pass ``snake_lines`` to :func:`customize` for
#: others): none. With the silhouette constraints and the kernel-only eq. 3 (defaults), at 1024²
#: on subjects 0–4 (vertex RMS error relative to eq. 1 alone): with true keypoints 0.798
#: without snakes, 0.812 with the profile snake; automatic keypoints 0.825 and 0.848; on
#: subjects 0–2 with true keypoints adding the front contour 0.92, the eyes and brows 0.91,
#: mouth and nose wings 0.85, the neck 0.93, the ears 0.815 (0.815 without). The profile snake
#: measured the same contour as the side silhouettes, on the image's edges instead of the exact
#: mask. Earlier, without silhouettes and with eq. 3's exact affine part, on subjects 0–2 at 512²
#: with their true keypoints (vertex RMS
#: error against the truth relative to eq. 1 alone, keypoint constraints on, ``across_only``):
#: the profile alone 0.94; with the front contour 1.06; adding mouth and nose wings 1.09, eyes
#: and brows 1.09; the profile and both ears 1.12; all ten lines 1.23 (1.43 without
#: ``across_only``). The front lines' snakes settle on painted edges 2–5 px from the lines (a
#: brow's two sides, the lid's lash line) where eq. 1 already puts them within 1–2 px; the ears'
#: snakes find the helix and the concha alike and bend the cranium; the neck line runs across
#: the front of the neck, where neither photo shows a contour. Better external forces per line
#: (a dark-ridge force for brows, the silhouette mask for contours) are the way to add them.
SNAKE_LINES: tuple[str, ...] = ()

#: λ of eq. 3's smoothing per constraint source (``smoothing``; module docstring, step 7).
SMOOTHING: Mapping[str, float] = MappingProxyType(
    {"user_keypoints": 0.1, "keypoints": 1.0, "silhouettes": 1.0, "ears": 1.0, "snakes": 1.0}
)

# Keypoint name (normalize) → landmark name (head), per view kind. The front ``nose_tip`` keypoint
# is the bottom of the nose at the nostrils (FRL's convention): the subnasale.
FRONT_LANDMARKS = {
    "head_top": "head_top",
    "chin": "chin",
    "right_eye_outer": "eye_outer_R",
    "right_eye_inner": "eye_inner_R",
    "left_eye_inner": "eye_inner_L",
    "left_eye_outer": "eye_outer_L",
    "right_mouth": "mouth_corner_R",
    "left_mouth": "mouth_corner_L",
    "nose_tip": "subnasale",
}
SIDE_LANDMARKS = {
    "head_top": "head_top",
    "chin": "chin",
    "nose_tip": "nose_tip",
    "back_of_head": "back_of_head",
}
# A profile's ``eye_corner`` is the outer corner of the eye it shows: the subject's own side.
SIDE_EYE = {"left": "eye_outer_L", "right": "eye_outer_R"}
# Components of a keypoint that locate its landmark: the skull top and back of the head are the
# silhouette's extreme row / column only (their other coordinate slides along a flat contour).
ONLY_ROW = {"head_top"}
ONLY_COL = {"back_of_head"}


# --------------------------------------------------------------------------------------------
# Measures and projection


def _smoothing(smoothing: float | Mapping[str, float] | None) -> dict[str, float]:
    """λ per constraint source from ``customize``'s ``smoothing`` (see there)."""
    if smoothing is None:
        return dict(SMOOTHING)
    if isinstance(smoothing, Mapping):
        unknown = sorted(set(smoothing) - set(SMOOTHING))
        if unknown:
            raise InputError(
                f"smoothing: unknown source(s) {', '.join(unknown)}; expected some of "
                f"{', '.join(SMOOTHING)}"
            )
        out = {**SMOOTHING, **smoothing}
    else:
        out = dict.fromkeys(SMOOTHING, smoothing)
    for name, value in out.items():
        try:
            ok = math.isfinite(float(value)) and float(value) >= 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"smoothing: {name} must be a number >= 0, got {value!r}")
    return {k: float(v) for k, v in out.items()}


def _component(head: Head, vertex: int) -> NDArray[np.bool_]:
    """Vertices of the mesh component (connected by triangles) holding ``vertex``."""
    n = head.n_vertices
    t = head.triangles
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0]])
    graph = coo_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    _, labels = connected_components(graph, directed=False)
    out: NDArray[np.bool_] = labels == labels[vertex]
    return out


def _skin(head: Head) -> NDArray[np.bool_]:
    """Vertices of the mesh component holding the nose tip (the skin; not ears, eyeballs)."""
    return _component(head, int(head.landmarks["nose_tip"]))


def _ear_constraints(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, norm: Normalized
) -> tuple[NDArray[np.int64], NDArray[np.float64], EarMatch | None, str | None]:
    """Step 5c for one side view: register the ear that view sees (:mod:`facers.ears`) and
    turn the match into eq. 2 rows (y and z: where the match puts them) for every
    :data:`EAR_LINE_STEP`-th vertex of its ear line; x stays free (scaling it about the ear's
    root by the match's scale measured 0.449 → 0.440 of eq. 1's error with true keypoints on
    subjects 0–11, but 0.775 → 0.813 with automatic ones on 0–7). Returns (ids, displacements,
    the match or None, why it is not used or None)."""
    line = head.feature_lines["ear_L" if view == "left" else "ear_R"]
    ear = np.flatnonzero(_component(head, int(line[0])))
    pts = proj.normalized(view, v)
    depth = (-1.0 if view == "left" else 1.0) * proj.scale * v[:, 0]
    empty = (np.zeros(0, np.int64), np.zeros((0, 3)))
    try:
        match = register_ear(
            norm.photos[view], pts, depth, head.triangles, ear, EAR_REACH_RATIO * norm.l_y,
            blur=max(1.0, EAR_BLUR_RATIO * norm.l_y),
        )  # fmt: skip
    except InputError as exc:
        return *empty, None, str(exc)
    if not match.usable:
        return *empty, match, f"correlation {match.score:.2f} below {EAR_MIN_SCORE}"
    ids = line[::EAR_LINE_STEP].astype(np.int64)
    i, u = _constraint_rows(view, ids, match.apply(pts[ids]), v, proj)
    return i, u, match, None


def _side_pitch(head: Head, norm: Normalized, view: str) -> float | None:
    """The head's pitch in one profile photo against the generic head's pose, degrees: the
    rotation about the x axis (positive turns the nose down) that best takes the generic's nose
    tip, chin and outer eye corner onto the photo's (2-D Procrustes in the photo's plane), or
    None without those three keypoints (or with one from proportions)."""
    kp = norm.normalized_keypoints[view]
    names = {"nose_tip": "nose_tip", "chin": "chin", "eye_corner": f"eye_outer_{view[0].upper()}"}
    if any(
        k not in kp.points or kp.source.get(k) in ("anthropometric", "estimated") for k in names
    ):
        return None
    photo = np.array([kp[k] for k in names], np.float64)
    model = head.vertices[[head.landmarks[lm] for lm in names.values()]].astype(np.float64)
    # The model's (y, z) as the view's image axes: left (col, row) ∝ (−z, −y), right (z, −y).
    flat = np.stack([(-1.0 if view == "left" else 1.0) * model[:, 2], -model[:, 1]], axis=1)
    a, b = photo - photo.mean(0), flat - flat.mean(0)
    phi = math.degrees(math.atan2(float(np.sum(b[:, 0] * a[:, 1] - b[:, 1] * a[:, 0])),
                                  float(np.sum(a * b))))  # fmt: skip
    # An image rotation by phi is a pitch of −phi in the left photo and +phi in the right one.
    return -phi if view == "left" else phi


def _level_profiles(head: Head, norm: Normalized) -> tuple[Normalized, dict[str, float]]:
    """``norm`` with each profile photo turned in its plane about its outer eye corner so that
    both have the mean of their pitches (:func:`_side_pitch`), when those differ by at least
    :data:`PROFILE_LEVEL_MIN_DEG`; and the angles turned (``cv2`` convention, degrees)."""
    pitch = {v: _side_pitch(head, norm, v) for v in VIEWS[1:]}
    p_left, p_right = pitch["left"], pitch["right"]
    if p_left is None or p_right is None or abs(p_left - p_right) < PROFILE_LEVEL_MIN_DEG:
        return norm, {}
    mean = 0.5 * (p_left + p_right)
    # An image rotation by +a (counter-clockwise on the screen) raises the left photo's pitch by
    # a and lowers the right one's by a (see _side_pitch).
    angles = {"left": mean - p_left, "right": p_right - mean}
    photos, transforms = dict(norm.photos), dict(norm.transforms)
    nkps = dict(norm.normalized_keypoints)
    for view, angle in angles.items():
        kp = nkps[view]
        cx, cy = kp["eye_corner"]
        turn = Similarity(1.0, 0.0, 0.0, angle)
        tx, ty = np.array([cx, cy]) - turn.apply([[cx, cy]])[0]
        turn = Similarity(1.0, float(tx), float(ty), angle)
        h, w = photos[view].shape[:2]
        photos[view] = np.ascontiguousarray(
            cv2.warpAffine(
                photos[view], turn.matrix, (w, h), flags=cv2.INTER_CUBIC,
                borderMode=cv2.BORDER_REPLICATE,
            )
        )  # fmt: skip
        transforms[view] = transforms[view].then(turn)
        moved = turn.apply(kp.array())
        nkps[view] = Keypoints(
            view, {k: (float(q[0]), float(q[1])) for k, q in zip(kp.points, moved, strict=True)},
            dict(kp.source),
        )  # fmt: skip
    l_z_views = {v: abs(nkps[v]["nose_tip"][0] - nkps[v]["back_of_head"][0]) for v in VIEWS[1:]}
    levelled = dataclasses.replace(
        norm, photos=photos, transforms=transforms, normalized_keypoints=nkps,
        l_z=float(np.mean(list(l_z_views.values()))), l_z_views=l_z_views,
    )  # fmt: skip
    return levelled, angles


def _pitched(head: Head, degrees: float) -> Head:
    """The head rotated about the x axis through its bounding-box centre (positive: the nose
    turns down), rig and all."""
    t = math.radians(degrees)
    c, s_ = math.cos(t), math.sin(t)
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s_], [0.0, s_, c]])
    v = head.vertices.astype(np.float64)
    centre = 0.5 * (v.min(0) + v.max(0))

    def turn(p: Any) -> NDArray[np.float64]:
        out: NDArray[np.float64] = (np.asarray(p, np.float64) - centre) @ rot.T + centre
        return out

    specs = [
        m._replace(skin=tuple(map(float, turn(m.skin))), bone=tuple(map(float, turn(m.bone))))  # type: ignore[arg-type]
        for m in head.muscle_specs
    ]
    return Head(
        turn(v).astype(np.float32), head.triangles, head.feature_lines, head.feature_line_views,
        head.feature_line_closed, head.landmarks, specs,
        Jaw(pivot=turn(head.jaw.pivot), weights=head.jaw.weights),
    )  # fmt: skip


def generic_measures(head: Head, cheek_fraction: float) -> tuple[float, float, float]:
    """(L_x, L_y, L_z) of a head, measured as :func:`facers.normalize.normalize` measures the
    person's l_x, l_y, l_z.

    Parameters
    ----------
    head : Head
    cheek_fraction : float
        The cheek keypoints' row as a fraction of the way from head top (0) to chin (1).
    """
    v = head.vertices.astype(np.float64)
    top, chin = v[head.landmarks["head_top"]], v[head.landmarks["chin"]]
    nose, back = v[head.landmarks["nose_tip"]], v[head.landmarks["back_of_head"]]
    big_ly = float(top[1] - chin[1])
    big_lz = float(nose[2] - back[2])
    y_row = float(top[1] - cheek_fraction * big_ly)
    band = 0.01 * big_ly
    skin = _skin(head)
    front_half = v[:, 2] > 0.5 * (nose[2] + back[2])
    sel = skin & front_half & (np.abs(v[:, 1] - y_row) < band)
    if sel.sum() < 2:
        raise InputError(f"head: no skin vertices at the cheek row y = {y_row:.3f}")
    big_lx = float(v[sel, 0].max() - v[sel, 0].min())
    return big_lx, big_ly, big_lz




def landmark_table(view: str) -> dict[str, str]:
    """Keypoint name → the generic head's landmark it locates, in ``view``."""
    if view == "front":
        return dict(FRONT_LANDMARKS)
    return {**SIDE_LANDMARKS, "eye_corner": SIDE_EYE[view]}


def _pairs(view: str, kp: Keypoints) -> list[tuple[str, str]]:
    return [(k, lm) for k, lm in landmark_table(view).items() if k in kp.points]


def _robust_offset(values: list[float], limit: float) -> tuple[float, int]:
    """Least-squares translation (the mean) over the inliers within ``limit`` of the median:
    a keypoint the detector misplaced (an eye corner found in the ear) must not drag the whole
    head. Returns the offset and the number of outliers."""
    a = np.asarray(values, np.float64)
    med = float(np.median(a))
    inl = np.abs(a - med) <= limit
    if not inl.any():  # no two keypoints agree: the median is the best guess
        return med, len(a)
    return float(a[inl].mean()), int((~inl).sum())


def _shared_row_shift(norm: Normalized, view: str) -> float | None:
    """Row of a side photo minus the front's for the points both photos show (head top, chin,
    that side's outer eye corner; not one bounded by proportions), or None without any.

    A side photo's y must agree with the front's: the side keypoints' own landmarks include
    the nose tip, whose height is the person's (a longer nose is lower), so fitting the side's
    row offset to them moves every side constraint by a share of the nose's difference from
    the generic one (3.5 px at 1024² on synthetic subject 4). Rows of the same points are the
    same height in both photos, whatever the face."""
    front, side = norm.normalized_keypoints["front"], norm.normalized_keypoints[view]
    eye = "left_eye_outer" if view == "left" else "right_eye_outer"
    pairs = [("head_top", "head_top"), ("chin", "chin"), (eye, "eye_corner")]
    diffs = [
        side[b][1] - front[a][1]
        for a, b in pairs
        if a in front.points
        and b in side.points
        and "anthropometric" not in (front.source.get(a), side.source.get(b))
        and "estimated" not in (front.source.get(a), side.source.get(b))
    ]
    return float(np.mean(diffs)) if diffs else None


def _align(
    v: NDArray[np.float64], head: Head, norm: Normalized, s: float, limit: float
) -> tuple[Projection, dict[str, float]]:
    """Global alignment (§1.3.2): the translations that best fit the projected landmarks to the
    normalized keypoints, in the least-squares sense (the mean residual of each offset, over the
    keypoints within ``limit`` pixels of the median one).

    Each view gets its own row offset (the paper shares d between views): the normalization
    levels the front's mean eye-corner row with the side's outer corner, a few pixels apart
    on a real face, and a shared d would put that difference into every side constraint."""
    cols: dict[str, float] = {}
    rows: dict[str, float] = {}
    sign = {"front": 1.0, "left": -1.0, "right": 1.0}
    axis = {"front": 0, "left": 2, "right": 2}
    for view in VIEWS:
        kp = norm.normalized_keypoints[view]
        r: list[float] = []
        c: list[float] = []
        for k, lm in _pairs(view, kp):
            p = v[head.landmarks[lm]]
            col, row = kp[k]
            if k not in ONLY_COL:
                r.append(row + s * p[1])
            if k not in ONLY_ROW:
                c.append(col - sign[view] * s * p[axis[view]])
        if not r or not c:
            raise InputError(f"{view}: no keypoints to align the head with")
        rows[view], _ = _robust_offset(r, limit)
        cols[view], _ = _robust_offset(c, limit)
    for view in VIEWS[1:]:
        shift = _shared_row_shift(norm, view)
        if shift is not None:
            rows[view] = rows["front"] + shift
    proj = Projection(scale=s, cols=cols, rows=rows, transforms=dict(norm.transforms))
    rms: dict[str, float] = {}
    for view in VIEWS:
        kp = norm.normalized_keypoints[view]
        pairs = [(k, lm) for k, lm in _pairs(view, kp) if k not in ONLY_ROW | ONLY_COL]
        pred = proj.normalized(view, v[[head.landmarks[lm] for _, lm in pairs]])
        got = kp.array(tuple(k for k, _ in pairs))
        rms[view] = float(np.sqrt(np.mean(np.sum((pred - got) ** 2, 1))))
    return proj, rms


# --------------------------------------------------------------------------------------------
# Snakes and eq. 2


def _line_jobs(head: Head, v: NDArray[np.float64]) -> list[tuple[str, str, NDArray[np.int64]]]:
    """(line, view, vertex ids) for every snake to run (module docstring, step 5)."""
    jobs: list[tuple[str, str, NDArray[np.int64]]] = []
    for name, ids in head.feature_lines.items():
        views = head.feature_line_views[name]
        if "front" in views:
            jobs.append((name, "front", ids))
        if "side" not in views:
            continue
        x = v[ids, 0]
        if name == "side_contour":
            jobs.append((name, "left", ids))
            jobs.append((name, "right", ids))
        elif name.endswith("_L"):
            jobs.append((name, "left", ids))
        elif name.endswith("_R"):
            jobs.append((name, "right", ids))
        else:
            for view, part in (("left", x >= 0), ("right", x < 0)):
                if part.sum() >= 3:
                    jobs.append((name, view, ids[part]))
    return jobs


def _runs(mask: NDArray[np.bool_]) -> list[tuple[int, int]]:
    """Maximal runs [a, b) of True in a 1-D mask."""
    out = []
    start = None
    for i, m in enumerate(mask):
        if m and start is None:
            start = i
        elif not m and start is not None:
            out.append((start, i))
            start = None
    if start is not None:
        out.append((start, len(mask)))
    return out


def _snake_line(
    photo: NDArray[np.uint8], init: NDArray[np.float64], closed: bool, margin: float
) -> tuple[NDArray[np.float64], float, bool, int]:
    # Consecutive duplicate projections (vertices one behind the other) carry no shape: the
    # snake works on the distinct points and the duplicates take their fitted position.
    keep = np.ones(len(init), bool)
    keep[1:] = np.any(np.abs(np.diff(init, axis=0)) > 1e-6, axis=1)
    pts = init[keep]
    if len(pts) < 3:
        return init.copy(), float("nan"), False, 0
    force = ForceField.around(photo, pts, margin=margin)
    fit = fit_snake(force, pts, closed=closed, ends="free")
    full = np.empty_like(init)
    full[keep] = fit.points
    idx = np.maximum.accumulate(np.where(keep, np.arange(len(init)), 0))
    full = full[idx]
    return full, fit.residual, fit.converged, fit.iterations


def _constraint_rows(
    view: str,
    ids: NDArray[np.int64],
    fitted: NDArray[np.float64],
    v: NDArray[np.float64],
    proj: Projection,
) -> tuple[NDArray[np.int64], NDArray[np.float64]]:
    """Eq. 2 for one view: (ids, (n, 3) displacements, NaN for what the view does not see)."""
    s = proj.scale
    c0, r0 = proj.cols[view], proj.rows[view]
    u = np.full((len(ids), 3), np.nan)
    u[:, 1] = (r0 - fitted[:, 1]) / s - v[ids, 1]
    if view == "front":
        u[:, 0] = (fitted[:, 0] - c0) / s - v[ids, 0]
    elif view == "left":
        u[:, 2] = (c0 - fitted[:, 0]) / s - v[ids, 2]
    else:
        u[:, 2] = (fitted[:, 0] - c0) / s - v[ids, 2]
    return ids, u


def _across(
    u: NDArray[np.float64], init: NDArray[np.float64], closed: bool, view: str
) -> NDArray[np.float64]:
    """Keep, per point, only the image component closest to the line's normal: a contour
    locates a point across itself, not along (the snake's points slide along it under
    tension), so the along-line component is not an observation (SPEC §1.6's rule, per point)."""
    if closed:
        tangent = np.roll(init, -1, axis=0) - np.roll(init, 1, axis=0)
    else:
        tangent = np.gradient(init, axis=0) if len(init) > 1 else np.ones_like(init)
    horizontal_normal = np.abs(tangent[:, 1]) >= np.abs(tangent[:, 0])
    u = u.copy()
    col_axis = 0 if view == "front" else 2
    u[~horizontal_normal, col_axis] = np.nan  # the normal is vertical: only y is seen
    u[horizontal_normal, 1] = np.nan  # the normal is horizontal: only x (front) or z (side)
    return u


def _split_planar(
    v: NDArray[np.float64], ids: NDArray[np.int64], u: NDArray[np.float64]
) -> tuple[NDArray[np.float64], dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]]]:
    """Take out of ``u`` each component whose constrained vertices lie in one plane (e.g. only
    the profile at x = 0 observes z): :func:`facers.deform.deform` needs 4 non-coplanar centres
    for eq. 3's affine part. Returns the rest and, per such component, the unique vertex ids and
    their averaged values (for :func:`_planar_component`); fewer than 3 vertices, or collinear
    ones, are dropped (the component stays as eq. 1 left it)."""
    u = u.copy()
    planar: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
    for k in range(3):
        rows = ~np.isnan(u[:, k])
        uniq, inverse = np.unique(ids[rows], return_inverse=True)
        pts = np.hstack([v[uniq], np.ones((len(uniq), 1))])
        if len(uniq) >= 4 and np.linalg.matrix_rank(pts, tol=1e-6) == 4:
            continue
        if len(uniq) >= 3 and np.linalg.matrix_rank(pts, tol=1e-6) == 3:
            sums = np.zeros(len(uniq))
            counts = np.zeros(len(uniq))
            np.add.at(sums, inverse, u[rows, k])
            np.add.at(counts, inverse, 1.0)
            planar[k] = (uniq.astype(np.int64), sums / counts)
        u[:, k] = np.nan
    return u, planar


def _planar_component(
    v: NDArray[np.float64], ids: NDArray[np.int64], values: NDArray[np.float64], sigma: float
) -> NDArray[np.float64]:
    """Eq. 3 for centres in one plane: the same kernel, the affine part restricted to the
    plane's two directions (its slope across the plane is not observed, so it is 0), the side
    conditions Σ c_i = 0, Σ c_i q_i = 0 with q_i the in-plane coordinates. Returns the
    interpolated values at every vertex (N,)."""
    from scipy.spatial.distance import cdist

    from .rbf import rbf_eval

    c = v[ids]
    mean = c.mean(axis=0)
    _, _, vt = np.linalg.svd(c - mean, full_matrices=False)
    basis = vt[:2]
    q = np.hstack([(c - mean) @ basis.T, np.ones((len(c), 1))])
    n = len(c)
    a = np.zeros((n + 3, n + 3))
    a[:n, :n] = np.exp(-cdist(c, c) / sigma)
    a[:n, n:] = q
    a[n:, :n] = q.T
    rhs = np.concatenate([values, np.zeros(3)])
    sol = np.linalg.solve(a, rhs)
    coeffs, (g0, g1, g2) = sol[:n], sol[n:]
    slope = g0 * basis[0] + g1 * basis[1]
    affine = np.concatenate([slope, [g2 - float(slope @ mean)]])
    out: NDArray[np.float64] = np.asarray(rbf_eval(v, c, coeffs, affine, sigma), np.float64)
    return out


def _open_boundary(head: Head) -> NDArray[np.bool_]:
    """Vertices on an edge with a single triangle (the neck cut, an eye socket's rim); the
    last few results are kept, by the triangles' digest (a fit asks once per view and pass)."""
    t = np.ascontiguousarray(head.triangles, dtype=np.int64)
    key = (hashlib.blake2b(t.data, digest_size=16).digest(), head.n_vertices)
    if key not in _OPEN_BOUNDARY:
        if len(_OPEN_BOUNDARY) >= 4:
            _OPEN_BOUNDARY.pop(next(iter(_OPEN_BOUNDARY)))
        out = _open_boundary_of(t, head.n_vertices)
        out.setflags(write=False)
        _OPEN_BOUNDARY[key] = out
    return _OPEN_BOUNDARY[key]


_OPEN_BOUNDARY: dict[tuple[bytes, int], NDArray[np.bool_]] = {}


def _open_boundary_of(t: NDArray[np.int64], n: int) -> NDArray[np.bool_]:
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    uniq, counts = np.unique(e[:, 0] * n + e[:, 1], return_counts=True)
    single = uniq[counts == 1]
    out = np.zeros(n, bool)
    out[single // n] = True
    out[single % n] = True
    return out


def _mask_crossing(line: NDArray[np.bool_], start: float, outward: int, reach: int) -> float:
    """Along a row or column of a mask, the boundary nearest ``start``: walking towards
    ``outward`` (±1) from inside, or against it from outside, the first change of state, at
    the pixel edge between the two; NaN if none within ``reach`` pixels."""
    n = len(line)
    i = round(start)
    if not 0 <= i < n:
        return float("nan")
    inside = bool(line[i])
    step = outward if inside else -outward
    for d in range(1, reach + 1):
        j = i + step * d
        if not 0 <= j < n:
            return float("nan")
        if bool(line[j]) != inside:
            return float(j - 0.5 * step)
    return float("nan")


def _silhouette_rows(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    mask: NDArray[np.bool_],
    limit: float,
    keep_rows: tuple[float, float],
    cell: float,
    dominance: float = SILHOUETTE_DOMINANCE,
    min_cos: float = SILHOUETTE_COS,
    normals: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], int]:
    """Eq. 2 at the mesh's occluding contour in one view, against the photo's silhouette
    (``normals``: :func:`_mask_normals` of ``mask``, computed when not given).

    The mesh's projection (the half a side photo sees, x ≥ 0 in ``left``, x ≤ 0 in ``right``)
    is filled; its outline's vertices (rim vertices, one per ``cell`` pixels of outline) are
    matched to the photo's foreground mask **across** the outline only: where the outline's
    normal is more horizontal than vertical, the mask's boundary along the vertex's row gives
    the column (x in the front photo, z in a side one); otherwise along its column, the row
    (y). Only rim vertices with a row in ``keep_rows`` (normalized pixels; the neck below the
    chin ends in clothing on real photos) and a match within ``limit`` pixels count; the mesh's
    open edges (the neck cut) do not. Returns (ids, (n, 3) displacements, NaN where unseen, and
    the number of rim vertices tried)."""
    p = proj.normalized(view, v)
    h, w = mask.shape
    sel = np.ones(len(v), bool)
    if view == "left":
        sel = v[:, 0] >= -1e-6
    elif view == "right":
        sel = v[:, 0] <= 1e-6
    tri = head.triangles[sel[head.triangles].all(axis=1)]
    # The triangles facing the camera cover the projection once but for folds (ears, nostrils);
    # fillPoly's even-odd rule cuts holes where they overlap, and hole filling closes them.
    # (fillPoly, not the Rust rasterizer: it also sets the pixels its edges cross, so the
    # slivers at a profile's outline, seen edge-on, keep the outline where the vertices are;
    # pixel centres alone moved it inwards and cost seed 4's fit 40 % more error.)
    normal = np.cross(v[tri[:, 1]] - v[tri[:, 0]], v[tri[:, 2]] - v[tri[:, 0]])
    towards = {"front": (0.0, 0.0, 1.0), "left": (1.0, 0.0, 0.0), "right": (-1.0, 0.0, 0.0)}
    facing = normal @ np.array(towards[view]) > 0
    # The mesh's outline is rasterized in its bounding box (plus the blur's reach) only.
    lo = np.floor(p[sel].min(0)).astype(np.int64) - 8
    hi = np.ceil(p[sel].max(0)).astype(np.int64) + 9
    x0, y0 = int(max(lo[0], 0)), int(max(lo[1], 0))
    x1, y1 = int(min(max(hi[0], x0 + 1), w)), int(min(max(hi[1], y0 + 1), h))
    shift = 2
    poly = np.round((p[tri[facing]] - [x0, y0]) * (1 << shift)).astype(np.int32)
    mesh = np.zeros((y1 - y0, x1 - x0), np.uint8)
    cv2.fillPoly(mesh, list(poly), 1, lineType=cv2.LINE_8, shift=shift)
    mesh = fill_holes(mesh)
    soft = cv2.GaussianBlur(mesh.astype(np.float32), (0, 0), 2.0)
    gx = cv2.Sobel(soft, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(soft, cv2.CV_32F, 0, 1, ksize=3)
    rim = mesh - cv2.erode(mesh, np.ones((3, 3), np.uint8))
    edge: NDArray[np.bool_] = cv2.dilate(rim, np.ones((3, 3), np.uint8)) > 0
    cols = np.clip(np.round(p[:, 0]).astype(np.int64), 0, w - 1)
    rows = np.clip(np.round(p[:, 1]).astype(np.int64), 0, h - 1)
    inside = (cols >= x0) & (cols < x1) & (rows >= y0) & (rows < y1)
    lc, lr = np.clip(cols - x0, 0, x1 - x0 - 1), np.clip(rows - y0, 0, y1 - y0 - 1)
    cand = sel & inside & ~_open_boundary(head) & edge[lr, lc]
    cand &= (p[:, 1] >= keep_rows[0]) & (p[:, 1] <= keep_rows[1])
    ids = np.flatnonzero(cand)
    if len(ids) == 0:
        return np.zeros(0, np.int64), np.zeros((0, 3)), 0
    # One vertex per cell of outline: the one farthest out along the outline's normal.
    nx, ny = -gx[lr[ids], lc[ids]], -gy[lr[ids], lc[ids]]
    norm = np.hypot(nx, ny)
    ok = norm > 1e-6
    ids, nx, ny, norm = ids[ok], nx[ok], ny[ok], norm[ok]
    out_dist = (p[ids, 0] * nx + p[ids, 1] * ny) / norm
    key = np.floor(p[ids, 0] / cell).astype(np.int64) * 1_000_003 + np.floor(
        p[ids, 1] / cell
    ).astype(np.int64)
    order = np.lexsort((-out_dist, key))
    first = np.ones(len(order), bool)
    first[1:] = key[order][1:] != key[order][:-1]
    pick = order[first]
    hx, hy = _mask_normals(mask) if normals is None else normals
    reach = max(1, math.ceil(limit))
    out_ids: list[int] = []
    fitted: list[tuple[float, float]] = []
    across_col: list[bool] = []
    for j in pick:
        i = int(ids[j])
        c, r = float(p[i, 0]), float(p[i, 1])
        n_mesh = np.array([nx[j], ny[j]]) / norm[j]
        if abs(n_mesh[0]) >= dominance * abs(n_mesh[1]):
            hit = _mask_crossing(mask[int(rows[i])], c, 1 if nx[j] > 0 else -1, reach)
            at = (hit, r)
        elif abs(n_mesh[1]) > dominance * abs(n_mesh[0]):
            hit = _mask_crossing(mask[:, int(cols[i])], r, 1 if ny[j] > 0 else -1, reach)
            at = (c, hit)
        else:  # a corner of the outline: no direction to match along
            continue
        if not math.isfinite(hit):
            continue
        # The photo's outline must run like the mesh's there (not a neighbouring bend of it).
        ci = min(max(round(at[0]), 0), w - 1)
        ri = min(max(round(at[1]), 0), h - 1)
        n_img = np.array([hx[ri, ci], hy[ri, ci]], np.float64)
        if float(n_img @ n_mesh) < min_cos * float(np.hypot(*n_img)):
            continue
        out_ids.append(i)
        fitted.append(at)
        across_col.append(at[1] == r)
    if not out_ids:
        return np.zeros(0, np.int64), np.zeros((0, 3)), len(pick)
    oid = np.array(out_ids, np.int64)
    _, u = _constraint_rows(view, oid, np.array(fitted), v, proj)
    col_axis = 0 if view == "front" else 2
    a = np.array(across_col)
    u[a, 1] = np.nan
    u[~a, col_axis] = np.nan
    return oid, u, len(pick)


def _mask_normals(mask: NDArray[np.bool_]) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
    """The outward normal field (unnormalized) of a silhouette mask: minus the gradient of the
    mask blurred by 2 px."""
    img = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), 2.0)
    hx = np.asarray(-cv2.Sobel(img, cv2.CV_32F, 1, 0, ksize=3), np.float32)
    hy = np.asarray(-cv2.Sobel(img, cv2.CV_32F, 0, 1, ksize=3), np.float32)
    return hx, hy


def _silhouette_mask(norm: Normalized, view: str) -> NDArray[np.bool_]:
    """The refined foreground mask of a normalized photo (:func:`_refined_mask`)."""
    photo = norm.photos[view]
    return _refined_mask(photo, segment_foreground(photo))


def _silhouette_constraints(
    view: str,
    head: Head,
    v: NDArray[np.float64],
    proj: Projection,
    norm: Normalized,
    limit: float,
    mask: NDArray[np.bool_] | None = None,
    relaxed: bool = False,
    normals: tuple[NDArray[np.float32], NDArray[np.float32]] | None = None,
) -> tuple[NDArray[np.int64], NDArray[np.float64], float]:
    """:func:`_silhouette_rows` for one view (with :data:`SILHOUETTE_RELAXED`'s dominance and
    normal test when ``relaxed``), with the parts of the photo's silhouette that are
    not head left out: below the chin by more than :data:`NECK_RATIO` head heights (clothing);
    above the eyes where the view's head top was bounded by proportions (hair hides the skull:
    ``"anthropometric"`` source), and behind the ear above the chin where the back of the head
    was. The third value is the fraction of the rim vertices tried that matched."""
    kp = norm.normalized_keypoints[view]
    if mask is None:
        mask = _silhouette_mask(norm, view)
    chin = kp["chin"][1]
    eye = _eye_row_of(kp)
    top = -math.inf
    if kp.source.get("head_top") == "anthropometric":
        top = eye
    ids, u, tried = _silhouette_rows(
        view, head, v, proj, mask, limit, (top, chin + NECK_RATIO * norm.l_y),
        SILHOUETTE_CELL_RATIO * norm.l_y,
        *(SILHOUETTE_RELAXED if relaxed else (SILHOUETTE_DOMINANCE, SILHOUETTE_COS)),
        normals=normals,
    )  # fmt: skip
    if view != "front" and kp.source.get("back_of_head") == "anthropometric" and len(ids):
        pts = proj.normalized(view, v[ids])
        nose_c = kp["nose_tip"][0]
        behind = np.abs(pts[:, 0] - nose_c) > 0.5 * norm.l_z
        keep = ~(behind & (pts[:, 1] < chin))
        ids, u = ids[keep], u[keep]
    return ids, u, len(ids) / max(tried, 1)


def _refined_mask(photo: NDArray[np.uint8], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The foreground mask made exact to a pixel along its outline: :func:`segment_foreground`
    works at a reduced scale and smooths its mask (3–4 px too wide at 1024², thin tips cut).
    Within a few pixels of the outline a pixel is foreground when its colour is nearer the
    subject's there (the local mean colour just inside) than the background's (just outside):
    an anti-aliased edge pixel half covered is where the outline is."""
    k = max(3, round(0.006 * max(mask.shape)))
    m8 = mask.astype(np.uint8)
    d_in = cv2.distanceTransform(m8, cv2.DIST_L2, 3)
    d_out = cv2.distanceTransform(1 - m8, cv2.DIST_L2, 3)
    band = (d_in <= 2 * k) & (d_out <= 2 * k)
    ring_in = (d_in > 2 * k) & (d_in <= 3 * k)
    ring_out = (d_out > 2 * k) & (d_out <= 3 * k)
    if not ring_out.any() or not ring_in.any():
        return mask
    rr, cc = np.nonzero(band)
    red = 4  # the local means vary over 6k pixels: computed at a quarter of the size
    h, w = mask.shape
    small = (max(1, w // red), max(1, h // red))
    ri = np.minimum(rr // red, small[1] - 1)
    ci = np.minimum(cc // red, small[0] - 1)

    def local_mean(ring: NDArray[np.bool_]) -> NDArray[np.float32]:
        size = (max(1, 6 * k // red) | 1,) * 2  # a box filter: O(1) a pixel
        wgt = cv2.blur(
            cv2.resize(ring.astype(np.float32), small, interpolation=cv2.INTER_AREA), size
        )
        masked = cv2.bitwise_and(photo, photo, mask=ring.astype(np.uint8)).astype(np.float32)
        col = cv2.blur(cv2.resize(masked, small, interpolation=cv2.INTER_AREA), size)
        out = col[ri, ci] / np.maximum(wgt[ri, ci], 1e-6)[:, None]
        return np.asarray(out, np.float32)

    fg, bg = local_mean(ring_in), local_mean(ring_out)
    px = photo[rr, cc].astype(np.float32)
    out: NDArray[np.bool_] = np.array(mask, dtype=bool)
    out[rr, cc] = np.linalg.norm(px - bg, axis=1) > np.linalg.norm(px - fg, axis=1)
    return out


def _eye_row_of(kp: Keypoints) -> float:
    if kp.view == "front":
        names = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")
        return float(np.mean([kp[n][1] for n in names]))
    return float(kp["eye_corner"][1])


def _keypoint_rows(
    head: Head,
    norm: Normalized,
    v: NDArray[np.float64],
    proj: Projection,
    limit: float,
    user_only: bool,
) -> tuple[NDArray[np.int64], NDArray[np.float64], NDArray[np.bool_], list[str], list[str]]:
    """Eq. 2 at the landmarks from the keypoints; a keypoint farther than ``limit`` pixels from
    its aligned landmark is rejected (a detection that went astray would drag the face).
    Returns the vertex ids, displacements, which rows the user gave, and the keypoints used
    and rejected."""
    rejected: list[str] = []
    user: list[bool] = []
    ids: list[int] = []
    vals: list[NDArray[np.float64]] = []
    used: list[str] = []
    for view in VIEWS:
        kp = norm.normalized_keypoints[view]
        for k, lm in landmark_table(view).items():
            if k not in kp.points or kp.source.get(k) in ("anthropometric", "estimated"):
                continue
            if user_only and kp.source.get(k) != "user":
                continue
            i = head.landmarks[lm]
            _, u = _constraint_rows(view, np.array([i]), np.array([kp[k]]), v, proj)
            if k in ONLY_ROW:
                u[0, [0, 2]] = np.nan
            if k in ONLY_COL:
                u[0, 1] = np.nan
            if np.nanmax(np.abs(u[0])) * proj.scale > limit:
                rejected.append(f"{view}:{k}")
                continue
            ids.append(i)
            vals.append(u[0])
            user.append(kp.source.get(k) == "user")
            used.append(f"{view}:{k}")
    vals_arr = np.array(vals).reshape(-1, 3)
    return np.array(ids, np.int64), vals_arr, np.array(user, bool), used, rejected


# --------------------------------------------------------------------------------------------
# Face






















# --------------------------------------------------------------------------------------------
# customize


def customize(
    front: Any,
    left: Any,
    right: Any,
    *,
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    head: Head | None = None,
    sigma: float | None = None,
    snakes: bool = True,
    landmarks: bool | str = True,
    fix_orientation: bool = False,
    max_move: float | None = None,
    snake_lines: tuple[str, ...] | None = None,
    across_only: bool = True,
    silhouettes: bool = True,
    silhouette_passes: int = 1,
    ears: bool = True,
    pose: bool = True,
    affine: str = "none",
    smoothing: float | Mapping[str, float] | None = None,
) -> Face:
    """Customize a generic head to the person in three photos (SPEC §1; module docstring).

    Parameters
    ----------
    front, left, right : path or (H, W, 3) uint8 array
        The front photo and the profiles of the subject's left (nose pointing to the image's
        left) and right side (SPEC §0). Grayscale and RGBA are accepted (see
        :func:`facers.normalize.load_photo`).
    keypoints : JSON path or dict, optional
        User keypoints overriding the automatic ones (format in :mod:`facers.normalize`).
    head : Head, optional
        The generic head to customize (default :func:`facers.load_generic`).
    sigma : float, optional
        σ of eq. 3 in model units (default :func:`facers.deform.default_sigma` of eq. 1's
        mesh: 0.1 × its height).
    smoothing : float or mapping, optional
        λ of the smoothing interpolant (:func:`facers.deform.deform`): how much each source of
        constraints is taken as noisy, in units of the kernel's variance. A number for every
        source (0: eq. 3's exact interpolation, as the paper), or a mapping overriding some of
        :data:`SMOOTHING` (the default): ``"user_keypoints"``, ``"keypoints"`` (detected),
        ``"silhouettes"``, ``"ears"``, ``"snakes"``. Module docstring, step 7.
    snakes : bool, default True
        Fit the feature lines of ``snake_lines`` with snakes (none by default).
    snake_lines : tuple of str, optional
        Which feature lines to fit (default :data:`SNAKE_LINES`, chosen by measurement).
    across_only : bool, default True
        From each snake point keep only the component across the line (x or z where the line
        runs up and down in the photo, y where it runs across): a contour does not locate a
        point along itself.
    landmarks : {True, "user", False}, default True
        Let the keypoints constrain their landmarks (eq. 2, per component) too: every one
        (default; detected ones farther than :data:`KEYPOINT_MOVE_RATIO` × the head height from
        their aligned landmark, or from proportions, are left out), only those the user gave
        (``"user"``), or none. On the FRLL photos (``benches/eval_frll_fit.py``) the fitted
        landmarks are then 4.4 % IOD from the hand-placed ones, against 11.2 % with
        ``"user"``; on the 20 synthetic subjects of ``benches/bench_customize.py`` (1024²,
        automatic keypoints) 0.537 of eq. 1's error against 0.550.
    silhouettes : bool, default True
        Constrain the mesh's outline in each view by the photo's silhouette (module docstring,
        step 5b).
    silhouette_passes : int, default 1
        Match the outline at least this many times (more for a sparse profile view,
        :data:`SILHOUETTE_SPARSE`), each against the previous pass's fit (the rim
        slides along the head as it changes); 2 and 3 passes measured 0.48 and 0.51 of eq. 1's
        error against 0.42 for 1 (subjects 0–4, 1024², true keypoints), 3 passes 2.3 % of the
        head height on the FRLL profiles against 2.9 % for 1.
    ears : bool, default True
        Register each ear in the profile photo that sees it (module docstring, step 5c) and
        constrain the ear line's y and z by the match.
    pose : bool, default True
        Pitch the generic head to the person's pose in the profile photos first (module
        docstring, step 1b) when that is at least :data:`PITCH_MIN_DEG`.
    affine : {"none", "least_squares", "exact"}, default "none"
        Eq. 3's affine part (:func:`facers.deform.deform`; module docstring, step 7).
    fix_orientation : bool, default False
        Mirror or swap side photos whose nose points the wrong way (else only warn).
    max_move : float, optional
        One bound for all three (normalized pixels): snake points that moved farther are
        rejected (default :data:`MAX_MOVE_RATIO` × the head height), keypoints this far from
        their aligned landmark too (also the alignment's inlier bound; default
        :data:`KEYPOINT_MOVE_RATIO` × the head height), and silhouette matches farther away
        (default :data:`SILHOUETTE_REACH_RATIO` × the head height).

    Returns
    -------
    Face
        With ``fix_orientation=True`` a mirrored or swapped side photo is corrected first;
        :meth:`Face.project` then maps to the corrected photo (as named in the report).

    Raises
    ------
    FacersError
        Unreadable or unusable photos, bad keypoints (see :func:`facers.normalize.normalize`).
    """
    if landmarks not in (True, False, "user"):
        raise InputError(f"landmarks: expected 'user', True or False, got {landmarks!r}")
    t_start = time.perf_counter()
    base = load_generic() if head is None else head
    norm = normalize(front, left, right, keypoints=keypoints, fix_orientation=fix_orientation)
    levelled: dict[str, float] = {}
    if pose:
        norm, levelled = _level_profiles(base, norm)
    t_norm = time.perf_counter()
    pitches = [p for p in (_side_pitch(base, norm, view) for view in VIEWS[1:]) if p is not None]
    pitch = float(np.mean(pitches)) if pitches else 0.0
    pitch_used = pose and abs(pitch) >= PITCH_MIN_DEG
    if pitch_used:
        base = _pitched(base, pitch)
    nf = norm.normalized_keypoints["front"]
    top_r, chin_r = nf["head_top"][1], nf["chin"][1]
    cheek_r = 0.5 * (nf["left_cheek"][1] + nf["right_cheek"][1])
    frac = (cheek_r - top_r) / max(chin_r - top_r, 1e-9)
    big = generic_measures(base, frac)
    s = norm.l_y / big[1]
    small = (norm.l_x / s, norm.l_y / s, norm.l_z / s)
    v0 = base.vertices.astype(np.float64)
    centre = 0.5 * (v0.min(0) + v0.max(0))
    v1 = centre + global_transform(v0, big, small, origin=centre).astype(np.float64)  # eq. 1
    limit = (MAX_MOVE_RATIO * norm.l_y) if max_move is None else float(max_move)
    kp_limit = (KEYPOINT_MOVE_RATIO * norm.l_y) if max_move is None else float(max_move)
    sil_limit = (SILHOUETTE_REACH_RATIO * norm.l_y) if max_move is None else float(max_move)
    proj, align_rms = _align(v1, base, norm, s, kp_limit)
    margin = max(FORCE_MARGIN_RATIO * norm.l_y, 4.0)
    lam = _smoothing(smoothing)
    id_parts: list[NDArray[np.int64]] = []
    u_parts: list[NDArray[np.float64]] = []
    n_parts: list[NDArray[np.float64]] = []
    lines_report: dict[str, dict[str, Any]] = {}
    fitted_px: dict[str, dict[str, list[list[float]]]] = {}
    chosen = SNAKE_LINES if snake_lines is None else tuple(snake_lines)
    unknown = sorted(set(chosen) - set(base.feature_lines))
    if unknown:
        raise InputError(
            f"snake_lines: unknown feature line(s) {', '.join(unknown)}; the head has "
            f"{', '.join(sorted(base.feature_lines))}"
        )
    if snakes:
        for name, view, ids in _line_jobs(base, v1):
            if name not in chosen:
                continue
            init = proj.normalized(view, v1[ids])
            closed = base.feature_line_closed[name] and len(ids) == len(base.feature_lines[name])
            try:
                pts, residual, converged, iters = _snake_line(
                    norm.photos[view], init, closed, margin
                )
            except InputError as exc:  # no edges near the line: leave it to the interpolant
                lines_report.setdefault(name, {})[view] = {"error": str(exc)}
                continue
            move = np.hypot(*(pts - init).T)
            ok = move <= limit
            i_ok, u = _constraint_rows(view, ids[ok], pts[ok], v1, proj)
            if across_only:
                u = _across(u, init[ok], closed, view)
            id_parts.append(i_ok)
            u_parts.append(u)
            n_parts.append(np.full(len(i_ok), lam["snakes"]))
            lines_report.setdefault(name, {})[view] = {
                "residual_px": residual if math.isfinite(residual) else None,
                "converged": converged,
                "iterations": iters,
                "points": len(ids),
                "rejected": int((~ok).sum()),
                "mean_move_px": float(move.mean()),
            }
            fitted_px.setdefault(name, {})[view] = pts.tolist()
    used: list[str] = []
    rejected: list[str] = []
    if landmarks:
        user_only = landmarks == "user"
        kid, ku, by_user, used, rejected = _keypoint_rows(base, norm, v1, proj, kp_limit, user_only)
        id_parts.append(kid)
        u_parts.append(ku)
        n_parts.append(np.where(by_user, lam["user_keypoints"], lam["keypoints"]))
    ears_report: dict[str, dict[str, Any]] = {}
    if ears:
        for view in VIEWS[1:]:
            eid, eu, match, why = _ear_constraints(view, base, v1, proj, norm)
            id_parts.append(eid)
            u_parts.append(eu)
            n_parts.append(np.full(len(eid), lam["ears"]))
            ears_report[view] = {**(match.to_json() if match else {"used": False})}
            if why:
                ears_report[view]["skipped"] = why
    t_snake = time.perf_counter()

    sig = default_sigma(v1) if sigma is None else float(sigma)

    def interpolate(
        ids_all: NDArray[np.int64], u_all: NDArray[np.float64], n_all: NDArray[np.float64]
    ) -> NDArray[np.float32]:
        planar: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        if affine == "exact":
            u_all, planar = _split_planar(v1, ids_all, u_all)
        if np.isfinite(u_all).any():  # eq. 3, per component
            out = deform(v1, Constraints(ids_all, u_all, n_all), sigma=sig, affine=affine)
        else:
            out = v1.astype(np.float32)
        if planar:
            out = out.astype(np.float64)
            for k, (pid, pu) in planar.items():
                out[:, k] += _planar_component(v1, pid, pu, sig)
            out = out.astype(np.float32)
        return np.asarray(out, np.float32)

    def stack(parts: list[NDArray[Any]], empty: tuple[int, ...]) -> NDArray[Any]:
        return np.concatenate(parts) if parts else np.zeros(empty)

    sil_report: dict[str, int] = {}
    passes = 0
    v2 = interpolate(
        stack(id_parts, (0,)).astype(np.int64), stack(u_parts, (0, 3)), stack(n_parts, (0,))
    )
    if silhouettes:
        masks = {view: _silhouette_mask(norm, view) for view in VIEWS}
        normals = {view: _mask_normals(masks[view]) for view in VIEWS}
        wide_views: set[str] = set()
        kept: dict[str, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
        while True:
            # Each pass matches the outline of the current fit (the rim vertices slide along
            # the head as it changes), as displacements from eq. 1's mesh.
            cur = v2.astype(np.float64)
            sil_ids: list[NDArray[np.int64]] = []
            sil_u: list[NDArray[np.float64]] = []
            sil_n: list[NDArray[np.float64]] = []
            for view in VIEWS:
                if passes >= max(1, int(silhouette_passes)) and view not in wide_views:
                    # an extra pass (for a sparse profile): the other views keep their matches
                    sil_ids.append(kept[view][0])
                    sil_u.append(kept[view][1])
                    sil_n.append(np.full(len(kept[view][0]), lam["silhouettes"]))
                    continue
                if view not in wide_views:
                    sid, su, matched = _silhouette_constraints(
                        view, base, cur, proj, norm, sil_limit, masks[view], normals=normals[view]
                    )
                    if view != "front" and matched < SILHOUETTE_SPARSE and max_move is None:
                        wide_views.add(view)  # far from the photo's outline: look farther
                if view in wide_views:
                    sid, su, _ = _silhouette_constraints(
                        view, base, cur, proj, norm, SILHOUETTE_WIDE_REACH_RATIO * norm.l_y,
                        masks[view], relaxed=True, normals=normals[view],
                    )  # fmt: skip
                sil_ids.append(sid)
                sil_u.append(su + (cur[sid] - v1[sid]))
                sil_n.append(np.full(len(sid), lam["silhouettes"]))
                kept[view] = (sil_ids[-1], sil_u[-1])
                sil_report[view] = len(sid)
            v2 = interpolate(
                stack(id_parts + sil_ids, (0,)).astype(np.int64),
                stack(u_parts + sil_u, (0, 3)),
                stack(n_parts + sil_n, (0,)),
            )
            passes += 1
            if passes >= max(1, int(silhouette_passes)) and not (
                wide_views and passes < SILHOUETTE_MAX_PASSES
            ):
                break
    t_sil = time.perf_counter()
    report = {
        "lines": lines_report,
        "keypoints": _keypoint_report(norm.keypoints),
        "keypoint_constraints": used,
        "keypoints_rejected": rejected,
        "silhouette_constraints": sil_report,
        "silhouette_passes": passes,
        "ears": ears_report,
        "pitch_deg": {
            "measured": pitch, "applied": pitch if pitch_used else 0.0,
            "profiles_turned": {v: round(a, 3) for v, a in levelled.items()},
        },
        "alignment_rms_px": align_rms,
        "interpolation": {"sigma": sig, "smoothing": lam, "affine": affine},
        "normalization": list(norm.report),
        "measures": {
            "l_px": [norm.l_x, norm.l_y, norm.l_z], "L_generic": list(big),
            "px_per_unit": s, "cheek_row_fraction": frac,
        },
        "timings_s": {
            "normalize": t_norm - t_start, "snakes": t_snake - t_norm,
            "silhouettes_and_deform": t_sil - t_snake, "total": t_sil - t_start,
        },
    }  # fmt: skip
    fitted_head = base.with_vertices(v2)
    return Face(fitted_head, norm.photos, proj, report)


def _keypoint_report(kps: Mapping[str, Keypoints]) -> dict[str, dict[str, Any]]:
    return {
        view: {
            k: {"point": [float(p[0]), float(p[1])], "source": kp.source.get(k, "detected")}
            for k, p in kp.points.items()
        }
        for view, kp in kps.items()
    }


# --------------------------------------------------------------------------------------------
# Overlays




def subject_keypoints(subject: Any) -> dict[str, dict[str, list[float]]]:
    """The true keypoints of a :class:`facers.SyntheticSubject`, in the user-keypoints format
    (:mod:`facers.normalize`): what a user who corrected every keypoint would give. For tests
    and benchmarks that separate the fit from the keypoint detection."""
    head = subject.head
    out: dict[str, dict[str, list[float]]] = {}
    lp = {view: subject.landmark_pixels(view) for view in VIEWS}
    front = {k: list(lp["front"][lm]) for k, lm in FRONT_LANDMARKS.items()}
    # Cheeks: the extreme columns of the skin's projection at the row between nose and mouth.
    row = 0.5 * (lp["front"]["subnasale"][1] + lp["front"]["mouth_corner_L"][1])
    v = np.asarray(subject.mesh, np.float64)
    skin = _skin(head)
    px = subject.project("front", v)
    nose, back = v[head.landmarks["nose_tip"]], v[head.landmarks["back_of_head"]]
    sel = skin & (np.abs(px[:, 1] - row) < 1.5) & (v[:, 2] > 0.5 * (nose[2] + back[2]))
    front["right_cheek"] = [float(px[sel, 0].min()), row]
    front["left_cheek"] = [float(px[sel, 0].max()), row]
    out["front"] = front
    for view in ("left", "right"):
        out[view] = {k: list(lp[view][lm]) for k, lm in landmark_table(view).items()}
    return {view: {k: [float(p[0]), float(p[1])] for k, p in d.items()} for view, d in out.items()}


def subject_truth(face: Face, subject: Any) -> NDArray[np.float64]:
    """A synthetic subject's true vertices (N, 3) float64 in ``face``'s model frame: seen through
    the photos (its cameras) and read back through ``face``'s projections (x, y from the front
    photo, z from the ``left`` one). The fit is in the generic head's units (s = l_y / L_y px
    per unit), so this, not ``subject.mesh``, is what the fitted vertices should equal."""
    p = face.projection
    front = p.transforms["front"].apply(subject.project("front"))
    side = p.transforms["left"].apply(subject.project("left"))
    x = (front[:, 0] - p.cols["front"]) / p.scale
    y = (p.rows["front"] - front[:, 1]) / p.scale
    z = (p.cols["left"] - side[:, 0]) / p.scale
    return np.stack([x, y, z], axis=1)
