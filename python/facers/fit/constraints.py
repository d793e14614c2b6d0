"""Stage 6 of the fit: constraints — where the photos put vertices of the aligned head (eq. 2).

Every measurement becomes rows of a :class:`ConstraintSet`: a vertex id, its **target** per
component in model units (NaN where the view does not observe it: the front photo sees x and y,
a profile z and y; SPEC §1.6), the row's noise λ (eq. 3's smoothing) and its source. The
deformation (:mod:`facers.fit.deformation`) turns targets into displacements from the mesh it
deforms (eq. 2) and interpolates them (eq. 3). The sources made here:

- **keypoints** (``landmarks``): each keypoint constrains its landmark (:data:`facers.fit.
  keypoints.FRONT_LANDMARKS`; a profile's eye corner gives its outer eye corner's depth and
  height): by default the user's and the detected ones, except those farther than the keypoint
  bound from their aligned landmark (a detection gone astray) or derived from facial
  proportions. λ: ``user_keypoints`` for the user's, ``learned_keypoints`` for a learned
  detector's (source ``"learned"``, :class:`facers.landmarks.LearnedDetector`), ``keypoints``
  for the others.
- **ears** (``ears``, :mod:`facers.ears`): no silhouette shows where an ear sits along the
  head, and on real faces the generic ear lands 7–22 % of the head height in front of the
  person's after eq. 1. In each profile photo the aligned mesh is rendered around the ear and
  registered to the photo (rotation, scale and shift, by normalized cross-correlation of
  orientation fields, searched far behind the face and little ahead: :func:`ear_reach`, and
  turned far forward and little back: :func:`ear_angles`); every
  :data:`EAR_LINE_STEP`-th vertex of that side's ear line is constrained in y and z to where
  the match puts it. A weak match (hair over the ear) is skipped. Measured at 1024², 20
  synthetic subjects, true keypoints: the fit's vertex error went from 0.72 to 0.43 of
  eq. 1's alone (the ears were half of what was left).
- **mouth corners** (``mouth_corners``, on by default; each profile photo textures its side
  of the mouth either way, :func:`facers.texture.views.mouth_sides`): no keypoint
  fixes the mouth corners' depth, and after eq. 1 the generic head's flat mouth puts them
  only 0.01-0.11 (nose tip to chin) behind
  the lips, where the profile photos show them 0.21-0.44 behind: each profile photo's own lip
  line then lands on the fitted cheek beside the front photo's mouth (a second lip line at
  ±45°). In each profile the corner of the side it shows is found at the end of the line
  between the lips (:func:`facers.fit.side_keypoints.mouth_corner`) and constrains that
  corner's depth (z only: its height is the front photo's keypoint's), and the mouth line's on
  that side from the lips' front back to it along a parabola, with :data:`MOUTH_CORNER_NOISE`
  times the keypoints' λ. Where the
  profile shows no such line (too faint, dark skin or a beard; a synthetic head's flat mouth,
  whose shading only fades back from the lips) there is no row: the depth stays eq. 1's, and
  no line of the photo's is there to land on the cheek either.
- **snakes** (``snake_lines``; by default the eyes, :data:`SNAKE_LINES` says why):
  :func:`facers.snake.fit_snake` on the chosen feature lines in the views where each is a
  contour: lines seen from the front in the front photo; side lines in the side photo that sees
  them (``ear_L`` and the x ≥ 0 part of the neck in ``left``, ``ear_R`` and x < 0 in
  ``right``); the profile line (x ≈ 0) in **both** side photos (two measurements of one
  silhouette), on its face part only (in front of :data:`PROFILE_FROM`). A front line's snake
  starts where the keypoints put it (``snake_anchors``, :data:`SNAKE_ANCHORS`: the line's
  projection moved by the similarity that takes its anchors' landmarks to their keypoints);
  a closed line with two anchors on it (an eye, the mouth) is fitted as the two open arcs
  between them with their ends fixed, and the anchors' own vertices take no snake row (their
  keypoints locate them). A fitted point that moved more than ``max_move`` (default
  :data:`MAX_MOVE_RATIO` × the head height) is rejected as a jump to another contour. With
  ``across_only`` each kept point constrains only the component across the line.
- **silhouettes** are matched against the deforming mesh, pass by pass, in the deformation
  stage (:mod:`facers.fit.silhouettes`).

:func:`constrain` is the stage. A statistical shape prior fits between it and eq. 3: it takes
the :class:`ConstraintSet` (every source, typed) and gives the mesh eq. 3 then deforms.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..deform import Constraints
from ..ears import EAR_MIN_SCORE, EarMatch, register_ear
from ..errors import InputError
from ..head import Head
from ..projection import PHOTO_VIEWS, SIDE_VIEWS, Projection
from ..snake import Ends, ForceField, fit_snake
from .align import Aligned, keypoint_limit
from .keypoints import ONLY_COL, ONLY_ROW, landmark_table
from .mesh import component
from .normalize import Normalized
from .side_keypoints import MouthCorner, face_outline, mouth_corner

if TYPE_CHECKING:
    from .options import ConstraintOptions

__all__ = [
    "EAR_LINE_STEP",
    "EAR_TURN_BACK",
    "EAR_TURN_FORWARD",
    "EAR_TURN_STEP",
    "MAX_MOVE_RATIO",
    "MOUTH_CORNER_NOISE",
    "MOUTH_MIDLINE",
    "SIDE_MOUTH_CORNER",
    "SMOOTHING",
    "SNAKE_ANCHORS",
    "SNAKE_LINES",
    "SOURCES",
    "Constrained",
    "ConstraintSet",
    "EarResult",
    "SnakeResult",
    "constrain",
    "targets",
]

#: The sources of constraints, the keys of ``smoothing`` (λ per source).
SOURCES = ("user_keypoints", "learned_keypoints", "keypoints", "silhouettes", "ears", "snakes")


#: A snake point moving more than this fraction of the head height (pixels) is rejected.
MAX_MOVE_RATIO = 0.04


#: Margin (fraction of head height, pixels) of a snake's force field around its start: the
#: farthest an edge may be found.
FORCE_MARGIN_RATIO = 0.04


#: Ear registration (step 5c, :mod:`facers.ears`): the shifts searched, as fractions of the head
#: height (pixels): behind the face, in front of it, and up or down. The person's ear lies
#: behind eq. 1's generic one (FRLL-50: up to 0.22 of the head height behind, 013 L, 020, 021
#: L); a symmetric search of ±0.2 missed those and, in front, locked onto the cheek, the temple
#: or the hairline on one profile in six (score up to 0.33: 016 R, 018, 019 R, 067 R, 092, 101,
#: all 0.17–0.22 ahead), pulling the ear and the cheek around it forwards.
EAR_REACH_BEHIND = 0.3
EAR_REACH_AHEAD = 0.04
EAR_REACH_VERTICAL = 0.15


def ear_reach(view: str, head_height: float) -> tuple[float, float, float, float]:
    """The box of shifts (dx_min, dx_max, dy_min, dy_max), pixels, in which ``view``'s ear is
    searched (:data:`EAR_REACH_BEHIND`, :data:`EAR_REACH_AHEAD`, :data:`EAR_REACH_VERTICAL`):
    behind the face is +x in the left profile (the nose points to the image's left), −x in
    the right."""
    behind, ahead = EAR_REACH_BEHIND * head_height, EAR_REACH_AHEAD * head_height
    up = EAR_REACH_VERTICAL * head_height
    if view == "left":
        return (-ahead, behind, -up, up)
    return (-behind, ahead, -up, up)


#: The ear's rotations searched (degrees in the photo's plane, :func:`ear_angles`): up to this
#: far forward (the lobe towards the face) ... (0: none, the default for now: see below)
EAR_TURN_FORWARD = 0.0
#: ... and this far back, in steps of :data:`EAR_TURN_STEP`. The generic ear leans back more
#: than people's: on the FRLL-50 profiles (its registration with rotations of ±20° on the
#: fitted faces of main, each side's best) the person's ear was turned forward by a mean 12°
#: (left 13.6°, right 11.2°), its lobe 4.7 % of the head height ahead of the fitted one
#: (median) and its top 2.7 % behind; overlays of 12 subjects showed the same on every one
#: whose ear was registered (001, 005, 013, 020, 021, 045, 068, 101, 115, 126), a symmetric
#: search picked a backward turn on a few where the helix alone matched (005 R, 126 R).
#: Turned 25° forward and 5° back (all 50, 2026-12-24, `benches/eval_novel_view.py`,
#: `benches/eval_frll_fit.py --models`): 94 of the 100 ears registered (79 upright; 082's,
#: 096's, 101 L's found), a mean turn of 17° forward (34 at the 25° limit); 3/4-view NCC
#: 0.603 → 0.621, IoU 0.888 → 0.888, outline 2.6 → 2.9 % (the evaluation's feature placement
#: moved on 61 views), PSNR 22.79 / 22.98 / 23.53 → 22.79 / 23.03 / 23.53 dB, landmarks
#: 2.39 → 2.40 %, but the profile line 1.34 → 1.38 % (eq. 3 carries the turned ear's
#: displacement into the face). Off by default until that is understood.
EAR_TURN_BACK = 0.0
EAR_TURN_STEP = 5.0


def ear_angles(
    view: str, forward: float | None = None, back: float | None = None
) -> tuple[float, ...]:
    """The rotations (degrees, :func:`facers.ears.search_ear`'s ``angles``) searched for
    ``view``'s ear, up to ``forward`` and ``back`` degrees (default :data:`EAR_TURN_FORWARD`,
    :data:`EAR_TURN_BACK`) in steps of :data:`EAR_TURN_STEP`: forward is a clockwise turn on
    the screen in the left profile (the nose at the image's left), anticlockwise in the
    right."""
    fwd = EAR_TURN_FORWARD if forward is None else float(forward)
    bwd = EAR_TURN_BACK if back is None else float(back)
    n_fwd = round(fwd / EAR_TURN_STEP)
    n_back = round(bwd / EAR_TURN_STEP)
    turns = tuple(EAR_TURN_STEP * k for k in range(-n_back, n_fwd + 1))
    return turns if view == "left" else tuple(0.0 - t for t in turns)


#: Gaussian σ of the ear's orientation fields, fraction of the head height (3.5 px at 1024²).
EAR_BLUR_RATIO = 0.004


#: Every this-many-th vertex of an ear line takes the ear's registration as its constraint.
EAR_LINE_STEP = 3


#: The feature lines fitted by snakes by default (the ``snake_lines`` option, which names any of
#: the head's feature lines): the eyes. Measured on FRLL-50 (``benches/eval_snakes.py``,
#: automatic keypoints from the learned front detector, cross-validated: each person's from the
#: fold model trained without them), each line alone against none, chosen on the 25 people at
#: odd positions and confirmed on the 25 at even ones; figures: the lids' template points to
#: the fitted eye lines (``c_eyes``) and the outer lip points to the mouth line (``c_mouth``),
#: % of the inter-pupil distance; the landmarks of ``eval_frll_fit.py``; the profile line, % of
#: the head height; the novel views' IoU and far-side outline at ±45° (the registration of the
#: fit without snakes). Measured 2026-12-23.
#:
#: - The eyes (``eye_L``, ``eye_R``), over all 50, none → eyes: lids 2.86 → 2.13 % IOD (better
#:   for 44 of 50; the odd half 3.00 → 2.14, 23 of 25; the even half 2.73 → 2.13, 21 of 25);
#:   landmarks 2.35 → 2.31 % IOD (eye corners 2.36 → 2.27), lips 2.93 → 2.86, profile 1.82 →
#:   1.81 % of the head height, novel views IoU 0.778 → 0.778 and outline 5.21 → 5.14 %. Started
#:   at eq. 1's projection instead (``snake_anchors=False``, the code before) they were worse
#:   than none (12 odd subjects: landmarks 2.26 → 3.46, eye corners 2.40 → 4.78, lids 2.61 →
#:   3.02): the generic's eye opening is a few pixels off and taller than most people's, and
#:   the snake settled on the iris or a lid crease, dragging the corners.
#: - The mouth: lips 2.62 → 3.20 % IOD (worse for 9 of 12; pinned at the corners, 11 subjects,
#:   2.54 → 3.10), although the profile line improves (1.76 → 1.68 %): the mouth line's
#:   projection is a staircase (its vertices zig-zag between the lip's rows) that a smooth
#:   snake cannot follow: its targets pull the steps towards the middle (on 005 the fitted
#:   upper lip came out lower than without). Off.
#: - The nose wings: lips 2.62 → 3.87 % (worse for 11 of 12), the rest unchanged. Off.
#: - The brows: every figure within ±0.1 (lids 2.61 → 2.53; the template has no brow contour to
#:   measure them by); not worth their time. Off.
#: - The profile (``side_contour``, both sides): profile line 1.76 → 1.84 %, IoU 0.780 → 0.764;
#:   on its face part only (as it runs now, 5 subjects) 1.59 → 1.79 %: the snake settles on
#:   the edge of the smoothed photo, the silhouette constraints (:mod:`.silhouettes`) on the
#:   exact mask of the same outline. Off.
#:
#: The earlier measurements (synthetic subjects 0–4, 1024², vertex RMS error relative to eq. 1
#: alone, with the silhouettes): true keypoints 0.798 without snakes, 0.812 with the profile
#: snake; automatic keypoints 0.825 and 0.848; the front contour 0.92, the neck 0.93, the ears
#: 0.815 (0.815 without): the ears' snakes find the helix and the concha alike, the neck line
#: runs across the front of the neck, where neither photo shows a contour.
SNAKE_LINES: tuple[str, ...] = ("eye_L", "eye_R")


#: The profile line's snake runs on its part in front of this landmark (the face, forehead to
#: chin): behind it the profile photo's outline is the hair's as often as the skull's (a bun,
#: a ponytail), and the snake settles on the hair's inner edges.
PROFILE_FROM = "eye_outer_L"


#: The landmarks whose keypoints place a front line's snake before it runs (``snake_anchors``,
#: :func:`_anchored`): eq. 1 leaves the eyes and mouth a few pixels off, and a snake started
#: there settles on whichever edge is nearest (the iris, a lid crease, the lip's inner line).
SNAKE_ANCHORS: Mapping[str, tuple[str, ...]] = MappingProxyType({
    "eye_L": ("eye_inner_L", "eye_outer_L"), "eye_R": ("eye_inner_R", "eye_outer_R"),
    "brow_L": ("eye_inner_L", "eye_outer_L"), "brow_R": ("eye_inner_R", "eye_outer_R"),
    "mouth": ("mouth_corner_L", "mouth_corner_R"), "nose_wing": ("subnasale",),
})  # fmt: skip


#: λ of eq. 3's smoothing per constraint source (the ``smoothing`` option; see
#: :mod:`facers.fit.deformation` for the measurements behind them). ``learned_keypoints``: the
#: learned front detector's points, which are about as close to the hand-placed ones as a
#: user's (``benches/eval_landmarks_fit.py``, cross-validated over FRLL-50's people: the fitted
#: landmarks' error at λ 1, 0.3, 0.1, 0.03 and 0 was 5.2, 3.5, 3.0, 2.9 and 2.8 % of the
#: inter-pupil distance on the 41 people that fitted; on the staged fit, fold 0's ten people:
#: 2.29 % at 0.03, 2.49 % at 0.1).
SMOOTHING: Mapping[str, float] = MappingProxyType(
    {"user_keypoints": 0.1, "learned_keypoints": 0.03, "keypoints": 1.0, "silhouettes": 1.0,
     "ears": 1.0, "snakes": 1.0}
)  # fmt: skip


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
            # the face's profile only: behind the eyes the silhouette is hair as often as skull
            front = ids[v[ids, 2] >= v[head.landmarks[PROFILE_FROM], 2]]
            jobs.append((name, "left", front))
            jobs.append((name, "right", front))
        elif name.endswith("_L"):
            jobs.append((name, "left", ids))
        elif name.endswith("_R"):
            jobs.append((name, "right", ids))
        else:
            for view, part in (("left", x >= 0), ("right", x < 0)):
                if part.sum() >= 3:
                    jobs.append((name, view, ids[part]))
    return jobs


def _snake_line(
    photo: NDArray[np.uint8], init: NDArray[np.float64], closed: bool, margin: float,
    pins: NDArray[np.int64] | None = None,
) -> tuple[NDArray[np.float64], float, bool, int]:  # fmt: skip
    """The snake of one line from ``init`` (n, 2): fitted points, residual, converged,
    iterations. A closed line with two or more ``pins`` (indices into ``init``) is fitted as
    the open arcs between them, their ends fixed: a closed snake under tension rounds the
    sharp corners of an eye or a mouth off, pulling the points near them inwards."""
    if closed and pins is not None and len(pins) >= 2:
        cuts = np.sort(np.unique(pins))
        full = init.copy()
        residuals, sizes, converged, iters = [], [], True, 0
        n = len(init)
        for a, b in zip(cuts, np.roll(cuts, -1), strict=True):
            arc = np.arange(a, b + 1 if b > a else b + n + 1) % n
            pts, res, conv, it = _snake_run(photo, init[arc], False, margin, "fixed")
            full[arc[1:-1]] = pts[1:-1]
            if math.isfinite(res):
                residuals.append(res)
                sizes.append(len(arc))
            converged, iters = converged and conv, max(iters, it)
        residual = float(np.average(residuals, weights=sizes)) if residuals else float("nan")
        return full, residual, converged, iters
    return _snake_run(photo, init, closed, margin, "free")


def _snake_run(
    photo: NDArray[np.uint8], init: NDArray[np.float64], closed: bool, margin: float,
    ends: Ends,
) -> tuple[NDArray[np.float64], float, bool, int]:  # fmt: skip
    # Consecutive duplicate projections (vertices one behind the other) carry no shape: the
    # snake works on the distinct points and the duplicates take their fitted position.
    keep = np.ones(len(init), bool)
    keep[1:] = np.any(np.abs(np.diff(init, axis=0)) > 1e-6, axis=1)
    if ends == "fixed":
        keep[-1] = True  # the fixed end stays, even on a duplicate
    pts = init[keep]
    if len(pts) < 3:
        return init.copy(), float("nan"), False, 0
    force = ForceField.around(photo, pts, margin=margin)
    fit = fit_snake(force, pts, closed=closed, ends=ends)
    full = np.empty_like(init)
    full[keep] = fit.points
    idx = np.maximum.accumulate(np.where(keep, np.arange(len(init)), 0))
    full = full[idx]
    return full, fit.residual, fit.converged, fit.iterations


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


# --------------------------------------------------------------------------------------------
# The constraints' type


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a = np.ascontiguousarray(a)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class ConstraintSet:
    """Rows of constraints on mesh vertices, the currency between the fit's stages.

    Attributes
    ----------
    ids : (n,) int64
        Vertex ids (a vertex may appear several times: eq. 3 averages its rows).
    targets : (n, 3) float64
        Where each row puts its vertex, per component, in model units (the aligned head's
        frame, :class:`facers.projection.Projection`); NaN where the row does not observe the
        component.
    noise : (n,) float64
        Each row's λ ≥ 0: its measurement noise in units of eq. 3's kernel variance
        (:func:`facers.rbf_fit`'s smoothing).
    source : (n,) str
        Each row's source (:data:`SOURCES`).
    view : (n,) str
        The photo that measured it (``front``, ``left``, ``right``).

    All arrays are read-only.
    """

    ids: NDArray[np.int64]
    targets: NDArray[np.float64]
    noise: NDArray[np.float64]
    source: NDArray[np.str_]
    view: NDArray[np.str_]

    def __post_init__(self) -> None:
        n = len(self.ids)
        shapes = (self.targets.shape, self.noise.shape, self.source.shape, self.view.shape)
        if np.asarray(self.ids).ndim != 1 or shapes != ((n, 3), (n,), (n,), (n,)):
            raise InputError(f"ConstraintSet: inconsistent shapes: ids ({n},), others {shapes}")
        object.__setattr__(self, "ids", _readonly(np.asarray(self.ids, np.int64)))
        object.__setattr__(self, "targets", _readonly(np.asarray(self.targets, np.float64)))
        object.__setattr__(self, "noise", _readonly(np.asarray(self.noise, np.float64)))
        object.__setattr__(self, "source", _readonly(np.asarray(self.source, np.str_)))
        object.__setattr__(self, "view", _readonly(np.asarray(self.view, np.str_)))

    @classmethod
    def rows(
        cls, ids: NDArray[np.int64], targets: NDArray[np.float64], noise: float, source: str,
        view: str,
    ) -> ConstraintSet:  # fmt: skip
        """Rows of one source and view, all with the same λ."""
        n = len(ids)
        return cls(ids, targets.reshape(n, 3), np.full(n, noise), np.full(n, source),
                   np.full(n, view))  # fmt: skip

    @classmethod
    def empty(cls) -> ConstraintSet:
        return cls(np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros(0), np.zeros(0, np.str_),
                   np.zeros(0, np.str_))  # fmt: skip

    @classmethod
    def concat(cls, parts: list[ConstraintSet]) -> ConstraintSet:
        """The rows of ``parts``, in order."""
        if not parts:
            return cls.empty()
        return cls(
            np.concatenate([p.ids for p in parts]).astype(np.int64),
            np.concatenate([p.targets for p in parts]),
            np.concatenate([p.noise for p in parts]),
            np.concatenate([p.source for p in parts]),
            np.concatenate([p.view for p in parts]),
        )

    def __len__(self) -> int:
        return len(self.ids)

    def __add__(self, other: ConstraintSet) -> ConstraintSet:
        return ConstraintSet.concat([self, other])

    def select(self, rows: NDArray[np.bool_]) -> ConstraintSet:
        """The rows where ``rows`` is True."""
        return ConstraintSet(self.ids[rows], self.targets[rows], self.noise[rows],
                             self.source[rows], self.view[rows])  # fmt: skip

    def of(self, source: str) -> ConstraintSet:
        """The rows of one source."""
        return self.select(self.source == source)

    def counts(self) -> dict[str, int]:
        """Rows per source."""
        names, n = np.unique(self.source, return_counts=True)
        return {str(k): int(c) for k, c in zip(names, n, strict=True)}

    def displacements(self, base: NDArray[np.float64]) -> Constraints:
        """Eq. 2 against the mesh ``base`` (N, 3): ``targets − base[ids]`` (NaN stays NaN), with
        each row's λ, as :func:`facers.deform.deform` takes them."""
        return Constraints(self.ids, self.targets - base[self.ids], self.noise)


def targets(view: str, fitted: NDArray[np.float64], proj: Projection) -> NDArray[np.float64]:
    """Eq. 2's measurement for one view: (n, 3) model coordinates of the pixels ``fitted``
    (n, 2) in the normalized photo of ``view``, NaN for the component the view does not see."""
    s = proj.scale
    c0, r0 = proj.cols[view], proj.rows[view]
    t = np.full((len(fitted), 3), np.nan)
    t[:, 1] = (r0 - fitted[:, 1]) / s
    if view == "front":
        t[:, 0] = (fitted[:, 0] - c0) / s
    elif view == "left":
        t[:, 2] = (c0 - fitted[:, 0]) / s
    else:
        t[:, 2] = (fitted[:, 0] - c0) / s
    return t


# --------------------------------------------------------------------------------------------
# The stage


@dataclass(frozen=True)
class EarResult:
    """One profile's ear registration: the match (None when it failed) and why it is not used
    (None when it is)."""

    match: EarMatch | None
    skipped: str | None

    def to_json(self) -> dict[str, Any]:
        out = {**(self.match.to_json() if self.match else {"used": False})}
        if self.skipped:
            out["skipped"] = self.skipped
        return out


@dataclass(frozen=True)
class SnakeResult:
    """One feature line's snake in one view (``error`` set when no snake could run)."""

    residual_px: float | None = None
    converged: bool = False
    iterations: int = 0
    points: int = 0
    rejected: int = 0
    mean_move_px: float = 0.0
    error: str | None = None

    def to_json(self) -> dict[str, Any]:
        if self.error is not None:
            return {"error": self.error}
        return {
            "residual_px": self.residual_px, "converged": self.converged,
            "iterations": self.iterations, "points": self.points, "rejected": self.rejected,
            "mean_move_px": self.mean_move_px,
        }  # fmt: skip


@dataclass(frozen=True)
class Constrained:
    """Stage 6's result.

    Attributes
    ----------
    aligned : Aligned
        The head the constraints were measured against.
    constraints : ConstraintSet
        The keypoint, snake and ear rows (silhouettes follow in the deformation stage).
    keypoints_used, keypoints_rejected : tuple of str
        ``"view:name"`` of the keypoints that constrain their landmark, and of those too far
        from it.
    ears : mapping of view -> EarResult
    snakes : mapping of line -> (mapping of view -> SnakeResult)
    smoothing : mapping of source -> float
        λ per source (``smoothing``), the silhouettes' included.
    mouth_corners : mapping of view -> MouthCorner
        Each profile's mouth corner (``mouth_corners``; a view without one is absent).
    """

    aligned: Aligned
    constraints: ConstraintSet
    keypoints_used: tuple[str, ...]
    keypoints_rejected: tuple[str, ...]
    ears: Mapping[str, EarResult]
    snakes: Mapping[str, Mapping[str, SnakeResult]]
    smoothing: Mapping[str, float] = field(default_factory=dict)
    mouth_corners: Mapping[str, MouthCorner] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "ears", MappingProxyType(dict(self.ears)))
        object.__setattr__(self, "mouth_corners", MappingProxyType(dict(self.mouth_corners)))
        snakes = {k: MappingProxyType(dict(v)) for k, v in self.snakes.items()}
        object.__setattr__(self, "snakes", MappingProxyType(snakes))
        object.__setattr__(self, "smoothing", MappingProxyType(dict(self.smoothing)))


def constrain(aligned: Aligned, options: ConstraintOptions) -> Constrained:
    """Stage 6 (module docstring): snake, keypoint and ear rows against eq. 1's aligned mesh."""
    norm, base, v1, proj = aligned.normalized, aligned.head, aligned.vertices, aligned.projection
    lam = options.lambdas()
    chosen = tuple(options.snake_lines)
    unknown = sorted(set(chosen) - set(base.feature_lines))
    if unknown:
        raise InputError(
            f"snake_lines: unknown feature line(s) {', '.join(unknown)}; the head has "
            f"{', '.join(sorted(base.feature_lines))}"
        )
    # the two ears in threads (rendering and matching release the GIL) while the snakes run
    with ThreadPoolExecutor(max_workers=2) as pool:
        pending = [
            pool.submit(_ear_rows, view, base, v1, proj, norm)
            for view in (SIDE_VIEWS if options.ears else ())
        ]  # fmt: skip
        parts: list[ConstraintSet] = []
        used: tuple[str, ...] = ()
        rejected: tuple[str, ...] = ()
        kp_rows = ConstraintSet.empty()
        if options.landmarks:
            kp_rows, used, rejected = _keypoint_rows(
                base, norm, v1, proj, keypoint_limit(norm, options.max_move), lam,
                options.landmarks == "user",
            )  # fmt: skip
        snakes: dict[str, dict[str, SnakeResult]] = {}
        if chosen:
            limit = (MAX_MOVE_RATIO * norm.l_y) if options.max_move is None else options.max_move
            margin = max(FORCE_MARGIN_RATIO * norm.l_y, 4.0)
            for name, view, ids in _line_jobs(base, v1):
                if name not in chosen:
                    continue
                rows, snake = _snake_rows(name, view, ids, aligned, margin, limit, options, kp_rows)
                snakes.setdefault(name, {})[view] = snake
                if rows is not None:
                    ids_, t = rows
                    parts.append(ConstraintSet.rows(ids_, t, lam["snakes"], "snakes", view))
        parts.append(kp_rows)
        corners: dict[str, MouthCorner] = {}
        if options.mouth_corners:
            for view in SIDE_VIEWS:
                rows, corner = _mouth_corner_rows(view, base, v1, proj, norm, kp_rows)
                if corner is not None:
                    corners[view] = corner
                if len(rows[0]):
                    noise = MOUTH_CORNER_NOISE * lam["keypoints"]
                    parts.append(ConstraintSet.rows(*rows, noise, "keypoints", view))
        found = [job.result() for job in pending]
    ears: dict[str, EarResult] = {}
    for view, (eid, et, ear) in zip(SIDE_VIEWS, found, strict=False):
        parts.append(ConstraintSet.rows(eid, et, lam["ears"], "ears", view))
        ears[view] = ear
    return Constrained(
        aligned, ConstraintSet.concat(parts), used, rejected, ears, snakes, lam, corners
    )


def _anchored(
    name: str, view: str, init: NDArray[np.float64], ids: NDArray[np.int64],
    aligned: Aligned, keypoints: ConstraintSet,
) -> tuple[NDArray[np.float64], NDArray[np.bool_]]:  # fmt: skip
    """The snake's start moved to the keypoints (:data:`SNAKE_ANCHORS`: the similarity that
    takes two anchors' aligned projections to their keypoints, or the shift for one) and the
    line's points that the keypoints constrain (a keypoint locates its landmark along the line
    as well as across it, a snake only across: those points take no snake row)."""
    base, v1, proj = aligned.head, aligned.vertices, aligned.projection
    owned = np.zeros(len(ids), bool)
    src, dst = [], []
    for lm in SNAKE_ANCHORS.get(name, ()) if view == "front" else ():
        i = base.landmarks[lm]
        rows = np.flatnonzero((keypoints.ids == i) & (keypoints.view == view))
        if len(rows) == 0 or not np.all(np.isfinite(keypoints.targets[rows[0], :2])):
            continue
        t = keypoints.targets[rows[0]]
        src.append(proj.normalized(view, v1[i])[0])
        dst.append((proj.cols[view] + proj.scale * t[0], proj.rows[view] - proj.scale * t[1]))
        owned |= ids == i
    if not src:
        return init, owned
    a, b = np.array(src), np.array(dst, np.float64)
    za = complex(*(a[-1] - a[0]))
    if len(a) == 1 or abs(za) < 1e-6:
        return init + (b.mean(axis=0) - a.mean(axis=0)), owned
    k = complex(*(b[-1] - b[0])) / za
    z = ((init[:, 0] - a[0, 0]) + 1j * (init[:, 1] - a[0, 1])) * k
    return np.stack([z.real + b[0, 0], z.imag + b[0, 1]], axis=1), owned


def _snake_rows(
    name: str, view: str, ids: NDArray[np.int64], aligned: Aligned, margin: float,
    limit: float, options: ConstraintOptions, keypoints: ConstraintSet,
) -> tuple[tuple[NDArray[np.int64], NDArray[np.float64]] | None, SnakeResult]:  # fmt: skip
    """One line's snake in one view: its kept rows (ids, targets) and what it did."""
    base, v1, proj = aligned.head, aligned.vertices, aligned.projection
    start = proj.normalized(view, v1[ids])
    init, owned = (start, np.zeros(len(ids), bool))
    if options.snake_anchors:
        init, owned = _anchored(name, view, start, ids, aligned, keypoints)
    closed = base.feature_line_closed[name] and len(ids) == len(base.feature_lines[name])
    try:
        pts, residual, converged, iters = _snake_line(
            aligned.normalized.photos[view].image, init, closed, margin, np.flatnonzero(owned)
        )
    except InputError as exc:  # no edges near the line: leave it to the interpolant
        return None, SnakeResult(error=str(exc))
    move = np.hypot(*(pts - init).T)
    ok = (move <= limit) & ~owned
    t = targets(view, pts[ok], proj)
    if options.across_only:
        t = _across(t, init[ok], closed, view)
    result = SnakeResult(
        residual if math.isfinite(residual) else None, converged, iters, len(ids),
        int((~ok).sum()), float(move.mean()),
    )  # fmt: skip
    return (ids[ok], t), result


def _keypoint_rows(
    head: Head,
    norm: Normalized,
    v: NDArray[np.float64],
    proj: Projection,
    limit: float,
    lam: Mapping[str, float],
    user_only: bool,
) -> tuple[ConstraintSet, tuple[str, ...], tuple[str, ...]]:
    """Eq. 2 at the landmarks from the keypoints; a keypoint farther than ``limit`` pixels from
    its aligned landmark is rejected (a detection that went astray would drag the face).
    Returns the rows and the keypoints used and rejected."""
    rejected: list[str] = []
    sources: list[str] = []
    ids: list[int] = []
    vals: list[NDArray[np.float64]] = []
    used: list[str] = []
    views: list[str] = []
    for view in PHOTO_VIEWS:
        kp = norm.normalized_keypoints[view]
        for k, lm in landmark_table(view).items():
            if k not in kp.points or kp.from_proportions(k):
                continue
            if user_only and kp.source.get(k) != "user":
                continue
            i = head.landmarks[lm]
            t = targets(view, np.array([kp[k]]), proj)
            if k in ONLY_ROW:
                t[0, [0, 2]] = np.nan
            if k in ONLY_COL:
                t[0, 1] = np.nan
            if np.nanmax(np.abs(t[0] - v[i])) * proj.scale > limit:
                rejected.append(f"{view}:{k}")
                continue
            ids.append(i)
            vals.append(t[0])
            sources.append(kp.source.get(k, "detected"))
            used.append(f"{view}:{k}")
            views.append(view)
    kinds = np.array(
        [{"user": "user_keypoints", "learned": "learned_keypoints"}.get(s, "keypoints")
         for s in sources], np.str_,
    ).reshape(-1)  # fmt: skip
    rows = ConstraintSet(
        np.array(ids, np.int64), np.array(vals).reshape(-1, 3),
        np.array([lam[k] for k in kinds], np.float64).reshape(-1), kinds, np.array(views, np.str_),
    )  # fmt: skip
    return rows, tuple(used), tuple(rejected)


#: The mouth corners' rows' λ, a fraction of the keypoints' (``smoothing``). Measured with the
#: corner's row alone (before the mouth line's): at the keypoints' own λ the corner went about
#: two thirds of the way back to where the profile shows it (FRLL 001: 0.17 and 0.25 of nose
#: tip to chin behind the lips, for 0.28 and 0.39; at a tenth of it within 0.02); on eleven
#: FRLL-50 subjects (the ten worst at ±45° and 003), 3/4-view NCC and PSNR front / left /
#: right, against none: 1 gave 0.389 → 0.411 and +0.52 / +0.13 / +0.29 dB; 0.3 0.411 and
#: +0.40 / −0.26 / +0.03; 0.1 0.422 and +0.56 / −0.12 / −0.04. With the profiles texturing
#: their side of the mouth and on by default (only corners with a lip line's evidence), all 50
#: (2026-12-24, ``benches/eval_novel_view.py``), against none (0.603, 22.79 / 22.98 / 23.53
#: dB): 1 gave NCC 0.612 and PSNR 23.04 / 22.76 / 23.40 dB (the profiles' loss lies on the
#: mouth, which now faces their cameras: where the front photo textures it, its lips sit at the
#: front's height, on 011 some 30 px above the profile photo's), 3 gave 0.608 and 23.00 / 22.89
#: / 23.52 dB, with no second lip line at ±45° on 001 and 003 either way.
MOUTH_CORNER_NOISE = 3.0
#: The mouth line's vertices within this fraction of the corner's distance from the midline
#: are its midline (:func:`_mouth_corner_rows`).
MOUTH_MIDLINE = 0.05
#: The mouth corner each profile shows (the subject's own side).
SIDE_MOUTH_CORNER = MappingProxyType({"left": "mouth_corner_L", "right": "mouth_corner_R"})


def _mouth_corner_rows(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, norm: Normalized,
    keypoints: ConstraintSet,
) -> tuple[tuple[NDArray[np.int64], NDArray[np.float64]], MouthCorner | None]:  # fmt: skip
    """The rows placing the depth of the mouth corner ``view`` shows
    (:data:`SIDE_MOUTH_CORNER`) where :func:`facers.fit.side_keypoints.mouth_corner` finds
    it in that profile, looked for at the height the front photo's keypoint gives it (eq. 1's
    where there is none), and of the mouth line's vertices on that side: from the lips' front
    (the profile's outline on the midline vertices' rows, what the silhouettes match them to)
    back to the corner along a parabola across the mouth (the dental arch). With the corner's
    row alone its pull (eq. 3's kernel spans the mouth) dragged the lips and the upper lip
    behind the photo's: the profile line 1.24 → 1.35 % of the head height on 14 FRLL-50
    subjects, the profiles' PSNR −0.6 / −0.4 dB on 15. z only. No rows where the corner is not
    found (the profile shows no lip line with evidence: the depth stays eq. 1's; the corner is
    returned, ``found`` False); None where the profile has no nose tip and chin found in it
    (one from facial proportions gives no unit for the search: synthetic seed 15's right
    profile, automatic keypoints, took the alar crease for the lip line; none of FRLL-50's 100
    profiles) or shows no face outline there."""
    i = head.landmarks[SIDE_MOUTH_CORNER[view]]
    empty = (np.zeros(0, np.int64), np.zeros((0, 3)))
    kp = norm.normalized_keypoints[view]
    if any(k not in kp.points or kp.from_proportions(k) for k in ("nose_tip", "chin")):
        return empty, None  # the search's lengths are nose tip to chin: none the photo shows
    y = v[i, 1]
    front = np.flatnonzero((keypoints.ids == i) & (keypoints.view == "front"))
    if len(front) and np.isfinite(keypoints.targets[front[0], 1]):
        y = keypoints.targets[front[0], 1]
    row = proj.rows[view] - proj.scale * y
    photo = norm.photos[view]
    corner = mouth_corner(photo, view, row, kp["chin"][1] - kp["nose_tip"][1])
    if corner is None or not corner.found:
        return empty, corner  # no line with evidence: the depth stays eq. 1's
    # the mouth line on this side, from the midline (at the profile's outline on its rows)
    # back to the corner along a parabola across the mouth (the dental arch)
    line = np.asarray(head.feature_lines["mouth"], np.int64)
    side = 1.0 if view == "left" else -1.0  # the subject's left is +x
    xc = side * v[i, 0]
    own = line[(side * v[line, 0] >= -MOUTH_MIDLINE * xc) & (side * v[line, 0] < xc)]
    mid = own[np.abs(v[own, 0]) <= MOUTH_MIDLINE * xc]
    cols = face_outline(photo.mask, view, proj.normalized(view, v[mid])[:, 1])
    if xc <= 0 or not np.isfinite(cols).any():
        t = targets(view, np.array([corner.point]), proj)
        t[:, 1] = np.nan
        return (np.array([i], np.int64), t), corner
    lips = targets(view, np.array([[c, 0.0] for c in cols[np.isfinite(cols)]]), proj)[:, 2]
    back = targets(view, np.array([corner.point]), proj)[0, 2]
    lip_z = float(lips.max())
    frac = np.clip(side * v[own, 0] / xc, 0.0, 1.0)
    z = lip_z - (lip_z - back) * frac**2
    ids = np.concatenate([[i], own]).astype(np.int64)
    t = np.full((len(ids), 3), np.nan)
    t[:, 2] = np.concatenate([[back], z])
    return (ids, t), corner


def _ear_rows(
    view: str, head: Head, v: NDArray[np.float64], proj: Projection, norm: Normalized
) -> tuple[NDArray[np.int64], NDArray[np.float64], EarResult]:
    """The ear rows of one side view: register the ear that view sees (:mod:`facers.ears`) and
    turn the match into targets (y and z: where the match puts them) for every
    :data:`EAR_LINE_STEP`-th vertex of its ear line; x stays free (scaling it about the ear's
    root by the match's scale measured 0.449 → 0.440 of eq. 1's error with true keypoints on
    subjects 0–11, but 0.775 → 0.813 with automatic ones on 0–7)."""
    line = head.feature_lines["ear_L" if view == "left" else "ear_R"]
    ear = np.flatnonzero(component(head, int(line[0])))
    pts = proj.normalized(view, v)
    depth = (-1.0 if view == "left" else 1.0) * proj.scale * v[:, 0]
    empty = (np.zeros(0, np.int64), np.zeros((0, 3)))
    try:
        match = register_ear(
            norm.photos[view].image, pts, depth, head.triangles, ear, ear_reach(view, norm.l_y),
            angles=ear_angles(view), blur=max(1.0, EAR_BLUR_RATIO * norm.l_y),
        )  # fmt: skip
    except InputError as exc:
        return *empty, EarResult(None, str(exc))
    if not match.usable:
        return *empty, EarResult(match, f"correlation {match.score:.2f} below {EAR_MIN_SCORE}")
    ids = line[::EAR_LINE_STEP].astype(np.int64)
    return ids, targets(view, match.apply(pts[ids]), proj), EarResult(match, None)
