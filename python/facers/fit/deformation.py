"""Stage 7 of the fit: the deformation — eq. 2 and eq. 3, with the silhouettes matched pass by
pass.

Eq. 2 turns every constraint's target into a displacement from the mesh being deformed (eq. 1's
aligned mesh; :meth:`facers.fit.constraints.ConstraintSet.displacements`), per component
(SPEC §1.6: the front photo gives u_x and u_y, a side photo u_z and u_y; u_y is averaged where
both see a vertex; an unobserved component stays unconstrained). Eq. 3
(:func:`facers.deform.deform`) interpolates them: one exponential-RBF interpolant per
component, σ = :data:`facers.deform.DEFAULT_SIGMA_RATIO` × the head's height unless given.

The silhouettes (:mod:`facers.fit.silhouettes`) are matched against the current fit: first the
keypoint, ear and snake constraints are interpolated, then each pass matches the mesh's
outline in every view (the rim vertices slide along the head as it changes) and interpolates
everything again, ``silhouette_passes`` times (default 1); a profile view where fewer than
:data:`facers.fit.silhouettes.SILHOUETTE_SPARSE` of the rim vertices match is matched again
with a wider reach and a looser normal test, and again from each pass's fit, up to
:data:`facers.fit.silhouettes.SILHOUETTE_MAX_PASSES` passes (the other views keep their
matches).

**Decision (``smoothing``): the interpolant follows the constraints in the mean, not through
each one.** Every measured displacement carries error (a silhouette pixel, a detected corner,
an ear match: 0.003 model units RMS at the constraints on synthetic subjects even with true
keypoints), and exact interpolation turns the differences between neighbouring constraints
into bumps. So Φ gets a diagonal λ per source (:data:`facers.fit.constraints.SMOOTHING`;
Gaussian-process regression with the exponential kernel and measurement noise λ): 1 for
detected keypoints, silhouettes, ears and snakes, 0.1 for the user's keypoints (which are then
followed within a pixel or two). Measured against exact interpolation (λ = 0): 20 synthetic
subjects at 1024², 0.435 → 0.403 of eq. 1's error with true keypoints, 0.611 → 0.579
automatic (0.82 → 0.79 % of the head height); FRLL landmarks 4.7 → 4.5 % of the IOD, profile
line 1.71 → 1.74 % of the head height. Larger σ (0.15–0.2) helped the synthetic subjects
further (0.39 / 0.51 on subjects 0–9) but not the real faces (landmarks 4.8–5.3 %, profile
1.9–2.2 %): their shapes have more detail than the synthetic identities' smooth bumps, so σ
stays 0.1. A single λ for every source measured within ±0.01 of these for λ = 0.3–3; the
user's keypoints at λ = 1 (as detected ones) cost 0.02 with true keypoints, detected ones at
0.1 cost 0.015.

**Decision (``affine``, default ``"none"``): without eq. 3's affine part.** The displacements
left after eq. 1 are local (a nose, a chin, the ears), and the constraints cluster on the
contours: with the paper's exact affine part (``"exact"``) their differences are extrapolated
linearly over the whole head (the true landmark displacements alone give 1.05 × eq. 1's error
on subject 0; the measured ones 2.2 ×), while the kernel sum alone fades to zero a few σ away
from them. Measured at 1024² with true keypoints on subjects 0–4 (with ``SILHOUETTE_COS``
0.9): 0.80 of eq. 1's error without the affine part, 0.87 with a least-squares affine part
(0.77 with it for z alone, 1.01 for y alone), ~1.0 with the exact one (see
:data:`facers.fit.constraints.SNAKE_LINES` and ``benches/bench_customize.py`` for the full
figures).

**Shape prior** (``prior="ict"``; :mod:`facers.prior`): once the silhouette passes are done
(they match the outline of eq. 3's fits, as without the prior), the MAP fit of ICT Face Model
Light's identity modes on the generic head, with pose and eq. 1's scales, to every row
(:meth:`facers.prior.ShapePrior.fit`: a λ = 1 row's standard deviation
:data:`facers.prior.NOISE_PX` pixels, the residuals correlated as eq. 3's kernel, as many modes
as the rows support); eq. 3 then
interpolates what the prior leaves, from the prior's head instead of eq. 1's. Matched on a
prior's fit of the keypoints and ears alone, the silhouettes' rim slid over a reshaped cranium
and their rows were biased (synthetic seeds 0–5 at 1024²: 59.6 → 50.3 % of eq. 1's error).

Measured on 2026-12-23 with and without it (``prior="none"`` is the paper's path, unchanged):

- FRLL, three-quarter views (``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1
  --option prior=ict``, then ``prior=none``; 41 of 50 fit, nine refused by normalization either
  way): silhouette IoU 0.758 → 0.769 (median 0.789 → 0.806; higher in 56 of the 82 views),
  far-side outline 4.6 → 4.5 % of the head height (median 3.9 → 3.6 %), NCC 0.203 → 0.251. On
  the 35 fitted without an orientation warning IoU 0.782 → 0.802, outline 4.1 → 3.8 %; on the
  six with swapped or mirrored profiles (broken fits either way) IoU 0.621 → 0.572.
- FRLL landmarks (``benches/eval_frll_fit.py --faces``, on those fits): the four of
  ``../shared/faces/frll`` 4.4 → 5.0 % of the IOD (001, 025, 037 worse, 005 better), the
  profile line 1.75 → 1.54 % of the head height; the 41 of frll50 6.2 → 6.1 % IOD (better on
  22), profile median 1.90 → 1.81 %.
- Synthetic (``benches/bench_customize.py``): automatic keypoints 53.7 → 56.9 % of eq. 1's
  error, true keypoints 39.5 → 48.1 %: those identities are deformations of the generic head,
  whose shape is their truth wherever no row reaches, and the prior's person is not.

**Only where the rows support it** (2026-12-24): the prior is fitted with ``select_modes``
(:mod:`facers.prior.model`, "How many modes"): the rows choose, by the marginal likelihood,
between eq. 1's head as it is and the prior's first K modes (K = 5, 10, 20, 40 or all); where
they choose none, the fit is the paper's (eq. 3 from eq. 1's mesh, bit for bit). Without it the
prior fitted every head with all its modes, and on the synthetic subjects (the generic head with
local bumps, which no row distinguishes from the prior's mean where no view observes the head)
those modes carried the face's rows into the top of the forehead, the crown, the back and the
neck, where a profile's rows give height, not depth (the midline from 0.6 to 0.95 of the
head's height a median 0.26 units from the nearest depth row): subject 3 with true keypoints,
the forehead's top 0.013 too far forward from the prior, 0.022 after eq. 3; the crown's share
of eq. 1's squared error 24 % against 4 % without the prior. Fitting fewer modes, trusting
the rows less (:data:`facers.prior.NOISE_PX` 3 → 12 px: 68 → 49 % of eq. 1's error), tighter
or looser pose and scale priors, or eq. 1's scales projected out of the basis each moved the
error towards the paper's path's or away from it, never past it. The rows of all 50 FRLL-50
subjects choose every mode (001 by 507 nats, 021 by 1200: their fits are unchanged); 17 of
the 20 synthetic subjects with true keypoints choose none (by 6–17 nats), 3 some. 20
synthetic subjects at 1024² (``benches/bench_customize.py``), fit/eq. 1 with true keypoints
55.2 → 44.5 % (the paper's path 43.6 %), automatic 86.8 → 78.7 % (learned front detector) and
64.4 → 57.8 % (heuristic; the paper's path 77.6 % and 56.5 %).

**The profiles matched again on the prior's fit** (:data:`PRIOR_REMATCH_VIEWS`,
:data:`PRIOR_REMATCH`). The silhouette rows are matched on eq. 3's fit from eq. 1's head; the
profile line's rows (:func:`facers.fit.silhouettes.profile_rows`) give each midline vertex the
silhouette's edge on the row where that vertex then sat (depth only). The prior moves the
midline's vertices up and down the profile (its nose, lips and chin are another person's), so
those depths landed on other rows: with the prior the profile line lay 1.34 % of the head
height from the photo's against 1.26 % without (FRLL-50, ``benches/eval_frll_fit.py
--models``), the nose's stretch 0.66 % behind it against 0.39 %. So the profiles' rows are
matched once more on the prior's fit and eq. 3 runs again from the prior's head (the front's
rows stay: its outline is the cheeks' and the crown's, which the prior moves along the rows
they measure), continuously in the fit (``"soft"``, :func:`_rematch_soft`): each rim row
matched along a row keeps its vertex and reads the silhouette's edge again on the row the
vertex now sits on (:func:`facers.fit.silhouettes.reread_rows`: the edge tracked from the old
target, between the two pixel rows around the vertex's), and the profile line's rows are
matched again with every test soft (:func:`facers.fit.silhouettes.soft_profile_rows`: a row's
λ is λ over the product of its tests' ramps, so a row fades in and out instead of appearing),
in place of the rim's rows of the line there (which fade out as they fade in).

Why not simply match again (``"match"``: :func:`facers.fit.silhouettes.match_view` from
scratch, every rim cell, test and row chosen anew)? It measured about as well (all 50: 1.29 %)
but failed the studio's re-fit test (``tests/test_studio.py``: a fit from the same keypoints
rounded to 0.01 px within 0.005 units at the 99th percentile): 0.0062, max 0.011. The fit is a
chain of discrete choices (one rim vertex per cell, the reach, dominance and normal tests, the
mask's pixel rows, inside or outside the silhouette at a pixel's centre), and at the test's
256² photos one pixel is 0.008 model units. Traced on the test's face (synthetic seed 1, the
studio's dragged chin; 2026-12-24): 0.005 px of keypoints tip 16 of the first pass's ~1100
rows (three targets by a pixel), which leaves the fits up to 0.006 apart; a second full match
on meshes that far apart tips ~50 more (rim cells' picks swapping neighbouring vertices), the
rows that hold the prior's cranium inside the silhouettes (:func:`_outside_rows`) ~80 more, and
0.006 becomes 0.011-0.018. Without the rematch the chain is one link shorter, and the test's
own rounding passes (0.0030 / 0.0055) — but seven further random roundings of the same
keypoints by ±0.005 px gave 0.0027-0.0090 at the 99th percentile (5 of 7 above 0.005) with
main's fit (``PRIOR_REMATCH_VIEWS = ()``), 5 of 7 with the full match: the sensitivity is
the whole fit's (chiefly the rim cells' picks in the outside rows), not the rematch's. The
soft rematch adds no choice: the test's rounding 0.0032 / 0.0066, and the seven others the same
as without it (0.0027-0.0090). Since then the studio saves keypoints to a millionth of a pixel
(:meth:`facers.studio.session.Entry.keypoints_json`), and the test asks the saved file's fit to
be the dragged one within 1e-4 units.

Measured 2026-12-24, loaded machine (load 12-25 on 2 cores). All 50 (``benches/
eval_frll_fit.py ../shared/faces/frll50 --models …``): profile line 1.34 → **1.27 %** of the
head height (median 1.27 → 1.20 %; 1.26 % without the prior, 1.29 % with ``"match"``), the
nose's stretch 0.66 → 0.31 % behind the photo's (0.39 % without the prior), forehead
−0.84 → −0.81, under the nose −3.63 → −3.56, lips −1.75 → −1.74, chin −0.59 → −0.72 % signed;
landmarks 2.39 % IOD as before; 070 R 1.48 → 0.93 %, 103 L 1.33 → 0.84 %, 101 R 2.02 → 1.56 %.
What is left against the paper's path is one profile: 096 R 2.53 % (2.70 % before, 0.86 %
without the prior), where the prior's head folds the throat's midline up behind the chin
(the line's vertices under the chin lie on rows above the chin's, 14-21 % of the head height
behind the photo's edge; no silhouette row reaches them, the rim there is the chin's); without
it the mean would be 1.25 %. On ten subjects (061 096 021 005 070 020 007 101 103 045, chosen
for the full match's largest changes): 1.66 % without a rematch, 1.65 % with ``"match"``, 1.60 %
reading the rim's rows again alone, 1.56 % with the soft profile line's rows too (1.57 % reading
the column-matched rows again as well: :data:`facers.fit.silhouettes.REREAD_COLUMNS`). The
three-quarter views of all 50 (``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1``,
the evaluation's placement before it placed by the face and the eyes together):
IoU 0.888 as before (at the best shift 0.916 / 0.916), far-side outline 2.6 → 2.4 %, PSNR
through the input cameras 22.79 / 22.98 / 23.53 → 22.79 / 23.06 / 23.73 dB, NCC 0.603 → 0.599:
the loss is
the four views the full match lost too, which the evaluation's feature stage places 20-65 px
elsewhere on weak correlations (feature scores 0.09-0.19) while their shape is the same (IoU at
the best shift within 0.001): 061 L 0.355 → 0.202, 066 R 0.729 → 0.592, 099 R 0.497 → 0.405
(placed IoU 0.815 → 0.911), 115 R 0.596 → 0.514; the median view's NCC rose 0.0005.
Synthetic subjects (``benches/bench_customize.py``, 20 seeds at 1024², against
``PRIOR_REMATCH_VIEWS = ()`` in the same code): fit/eq. 1 with true keypoints 44.3 → 44.4 %
(seed 9 34.8 → 35.8 %, the others within 0.3), automatic 100.1 → 100.1 % (seed 15's automatic
fit, 488 % either way, is a keypoint failure: its feature lines 20 px off).
The prior trusting the profile line's rows more did not help (their λ 0.3 in its fit alone:
1.58 % on 18 subjects against 1.53 %; :data:`facers.prior.NOISE_PX` 3: 1.65 %, 12 with the
profiles matched again: 1.54 %).

**The prior fitted again with the rows that hold its cranium in** (:data:`PRIOR_REFIT`). Where
the prior's head comes out beyond a silhouette (:func:`_outside_rows`: mostly the back and
sides of the cranium, which the passes leave out as hair), those rows pulled eq. 3's fit back
in, but only near each rim: eq. 3's kernel (σ 0.1 of the head height) fades out between the
back and the side, so the diagonals stayed where the prior put them. FRLL-50 021 (bald): the
back of the head 6.6 % beyond the ellipse through its width and depth at ±45°, 2.1 % when the
prior is fitted once more with those rows and eq. 3 interpolates from that fit
(``tests/test_prior.py``). About 0.17 CPU seconds more where there are such rows.

**The mouth's rows local** (:data:`LOCAL_MOUTH`, :func:`_interpolate_local`; 2026-12-25). After
the prior, the mouth's keypoint rows (the front's mouth corners in x, each profile's corner and
mouth line in z, :func:`facers.fit.constraints._mouth_corner_rows`) are the mouth's own shape,
but eq. 3's kernel (σ 0.1 of the head's height, about half the mouth's width) carried them over
the cheeks: on six FRLL-50 subjects the profiles' corners sat 4-5 % of the head height behind
the prior's and the front's 2.5 % nearer the midline, and eq. 3 from the prior's head moved the
lips quarter's 45° extent 0.9 % inwards while its front rim stayed and its midline came 2.4 %
forward (x alone −0.93, z alone −0.23). So eq. 3 first interpolates every row but those
components, then, from that fit, the mouth's rows with half the kernel, every other row within
:data:`LOCAL_REACH` of its σ held where the first fit put it: the corners go where they went
(the lips quarter's 45° extent −0.37 % from eq. 3, the rim and midline as before). All 50,
three-quarter views (``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1
--check-eyes``, fresh fits, against 47270fb's fits, 2026-12-25 00:45): IoU 0.9076 → 0.9079
(0.9290 → 0.9285 at the best shift), far-side outline 2.004 → 1.958 % (median 1.62 → 1.72 %: the
views whose far cheek was already outside go further out, 041 L 2.8 → 3.4 %; the worst ones come
in, 045 L 7.8 → 7.3 %), NCC 0.6163 → 0.6113, PSNR 23.04 / 22.71 / 23.43 → 23.11 / 22.76 / 23.46
dB. Measured first on a branch whose front chin was the chin's lowest point (not on main): the
outline's signed error by quarter eye to chin +0.04 / +0.08 / −0.77 / −1.08 → +0.14 / +0.48 /
−0.22 / −0.83 %. Landmarks, cross-validated (``benches/eval_frll_fit.py ../shared/faces/frll50
--models DIR``): 2.41 % of the IOD either way, profile line 1.30 → 1.29 %. Synthetic
(``benches/bench_customize.py --seeds 20 --size 1024``): automatic 78.8 → 78.6 % of eq. 1's
error, true keypoints 44.3 % either way. Post-prior eq. 3 CPU 0.041 → 0.055 s median per fit
(four subjects, paired in one process). The chin quarter's inset is mostly the prior's: its pose
and scales take the chin rows' 45° extent 2.8 % in from eq. 1's mesh, x 2.0 % and z 2.6 % (the
modes give z back, 2.1 %, not the 45°). Tried and left out: each height band's width and depth
as extra modes of the prior (they let the prior follow the rims with scales that carry to the
45° cheeks): the lips quarter's 45° extent moved 0.5 % further in on four subjects.

**ICT's mean person as one more mode** (``prior_mean="ict"``, the default; 2026-12-25): the
prior's modes are ICT's about the generic head, while ICT's PCA is about its own mean person,
which differs from the generic head most where no photo sees a head (the forehead's sides, the
chin at ±45°). The mean mode (:mod:`facers.prior.model`) is that difference, N(0, 1) like the
rest, first among the modes (so in every count :data:`facers.prior.model.MODE_COUNTS` chooses
from); the rows choose w₀ 0.36–1.17 (median 0.64). All 50 FRLL-50 at ±45°, fresh fits against
main 0dc7448's (``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1 --check-eyes``):
NCC 0.611 → 0.666, far-side outline 1.958 → 1.919 % (median 1.72 → 1.48 %), IoU median 0.9175 →
0.9210 (0.9327 → 0.9385 at the best shift), mean 0.9079 → 0.9055 (two views the evaluation's
feature stage placed 74 and 101 px off: 003 R 0.897 → 0.653, 068 R 0.911 → 0.741), PSNR front /
left / right 23.11 / 22.76 / 23.46 → 23.82 / 23.12 / 23.74 dB (the in-process experiment that
preceded the packaged mode, removed since, agreed within 0.0016 IoU and 0.006 NCC per view;
``--option prior_mean=generic`` measures the fit without it). Re-placed by
:func:`facers.evaluate.place`: IoU 0.9126, outline 1.55 %, NCC 0.672.
Synthetic (``benches/bench_customize.py --seeds 20 --size 1024``): automatic 78.6 → 79.7 % of
eq. 1's error (their truth is the generic head with bumps, not ICT's mean person), true
keypoints 44.3 % either way. ``prior_mean="generic"`` is the fit without it, bit for bit
(FRLL-50 021).

:func:`deform_mesh` is the stage. It deforms ``base`` (default: eq. 1's aligned mesh).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, TypeVar

import numpy as np
from numpy.typing import NDArray

from ..deform import default_sigma, deform
from ..errors import InputError
from ..head import Head
from ..projection import PHOTO_VIEWS
from .constraints import Constrained, ConstraintSet
from .silhouettes import (
    PROFILE_LINE_REACH_RATIO,
    SILHOUETTE_CELL_RATIO,
    SILHOUETTE_MAX_PASSES,
    SILHOUETTE_REACH_RATIO,
    SILHOUETTE_SPARSE,
    SILHOUETTE_WIDE_REACH_RATIO,
    keep_rows,
    mask_normals,
    match_view,
    outside_view,
    ramp,
    reread_rows,
    soft_profile_rows,
    view_outline,
)

if TYPE_CHECKING:
    from ..prior import PriorFit
    from .options import ConstraintOptions, DeformOptions

__all__ = ["Deformed", "deform_mesh", "interpolate"]

T = TypeVar("T")


@dataclass(frozen=True)
class Deformed:
    """Stage 7's result.

    Attributes
    ----------
    vertices : (N, 3) float32
        The fitted mesh (read-only).
    silhouettes : ConstraintSet
        The silhouette rows of the last pass of each view.
    silhouette_counts : mapping of view -> int
        Their number per view (empty without silhouettes).
    passes : int
        Silhouette passes run.
    sigma : float
        Eq. 3's σ (model units).
    affine : str
        Eq. 3's affine part.
    prior : facers.prior.PriorFit or None
        The shape prior's fit (weights, scales, pose), None without it.
    """

    vertices: NDArray[np.float32]
    silhouettes: ConstraintSet
    silhouette_counts: Mapping[str, int]
    passes: int
    sigma: float
    affine: str
    prior: PriorFit | None = None

    def __post_init__(self) -> None:
        self.vertices.setflags(write=False)
        counts = MappingProxyType(dict(self.silhouette_counts))
        object.__setattr__(self, "silhouette_counts", counts)


def _parallel(
    fn: Callable[[str, NDArray[np.float64]], T], views: list[str], cur: NDArray[np.float64]
) -> list[T]:
    """``[fn(view, cur) for view in views]``, the views in threads."""
    if len(views) < 2:
        return [fn(v, cur) for v in views]
    with ThreadPoolExecutor(max_workers=len(views)) as pool:
        return list(pool.map(fn, views, [cur] * len(views)))


def interpolate(
    base: NDArray[np.float64], constraints: ConstraintSet, sigma: float, affine: str
) -> NDArray[np.float32]:
    """Eq. 2 and eq. 3: ``base`` (N, 3) moved by the interpolated displacements of
    ``constraints`` (each row with its λ); (N, 3) float32. With ``affine="exact"`` a component
    whose constrained vertices lie in one plane gets the plane's eq. 3
    (:func:`_planar_component`)."""
    cons = constraints.displacements(base)
    ids_all, u_all, n_all = cons.indices, np.asarray(cons.values), cons.noise
    planar: dict[int, tuple[NDArray[np.int64], NDArray[np.float64]]] = {}
    if affine == "exact":
        u_all, planar = _split_planar(base, ids_all, u_all)
    if np.isfinite(u_all).any():  # eq. 3, per component
        out = deform(base, type(cons)(ids_all, u_all, n_all), sigma=sigma, affine=affine)
    else:
        out = base.astype(np.float32)
    if planar:
        out = out.astype(np.float64)
        for k, (pid, pu) in planar.items():
            out[:, k] += _planar_component(base, pid, pu, sigma)
        out = out.astype(np.float32)
    return np.asarray(out, np.float32)


def deform_mesh(
    constrained: Constrained,
    options: ConstraintOptions,
    deformation: DeformOptions,
    base: NDArray[np.float64] | None = None,
) -> Deformed:
    """Stage 7 (module docstring): ``base`` (default eq. 1's aligned mesh) deformed to the
    constraints and, with ``options.silhouettes``, to the silhouettes."""
    if deformation.prior == "ict":
        _READ_PRIOR.submit(_read_prior, deformation.prior_mean)  # read while the passes run
    aligned = constrained.aligned
    norm, head, proj = aligned.normalized, aligned.head, aligned.projection
    v1 = aligned.vertices if base is None else np.asarray(base, np.float64)
    sig = default_sigma(v1) if deformation.sigma is None else float(deformation.sigma)
    affine = deformation.affine
    fixed = constrained.constraints
    lam = constrained.smoothing["silhouettes"]
    v2 = interpolate(v1, fixed, sig, affine)
    counts: dict[str, int] = {}
    passes = 0
    kept: dict[str, ConstraintSet] = {}
    if options.silhouettes:
        max_move = options.max_move
        reach = SILHOUETTE_REACH_RATIO * norm.l_y if max_move is None else float(max_move)
        wide_views: set[str] = set()
        want = max(1, options.silhouette_passes)
        wide_reach = SILHOUETTE_WIDE_REACH_RATIO * norm.l_y

        def match(view: str, cur: NDArray[np.float64]) -> tuple[Any, Any, bool]:
            """One view's silhouette rows and whether the view is (now) matched wide."""
            outline = view_outline(view, head, cur, proj, norm)
            if view not in wide_views:
                sid, st, matched = match_view(view, head, cur, proj, norm, reach, outline=outline)
                if not (view != "front" and matched < SILHOUETTE_SPARSE and max_move is None):
                    return sid, st, False
            # far from the photo's outline: look farther
            sid, st, _ = match_view(
                view, head, cur, proj, norm, wide_reach, relaxed=True, outline=outline
            )
            return sid, st, True

        # The photos' silhouettes first, in the views' order (a photo that cannot be segmented
        # is the error to report), in threads.
        _parallel(lambda view, _: norm.photos[view].silhouette, list(PHOTO_VIEWS), v1)
        while True:
            # Each pass matches the outline of the current fit (the rim vertices slide along
            # the head as it changes); the views are independent and run in threads (OpenCV's
            # rasterizing releases the GIL). An extra pass (for a sparse profile) matches only
            # the views matched wide; the others keep their matches.
            cur = v2.astype(np.float64)
            views = [v for v in PHOTO_VIEWS if passes < want or v in wide_views]
            for view, (sid, st, wide) in zip(views, _parallel(match, views, cur), strict=True):
                if wide:
                    wide_views.add(view)
                kept[view] = ConstraintSet.rows(sid, st, lam, "silhouettes", view)
                counts[view] = len(sid)
            v2 = interpolate(v1, fixed + ConstraintSet.concat([kept[v] for v in PHOTO_VIEWS]),
                             sig, affine)  # fmt: skip
            passes += 1
            if passes >= want and not (wide_views and passes < SILHOUETTE_MAX_PASSES):
                break
    silhouettes = ConstraintSet.concat([kept[v] for v in PHOTO_VIEWS if v in kept])
    fit = None
    if deformation.prior == "ict":
        rows = fixed + silhouettes
        cons = rows.displacements(v1)
        if np.isfinite(np.asarray(cons.values)).any():
            fit = _prior_fit(head, cons, v1, proj.scale, sig, deformation.prior_mean)
            if fit.modes:  # (none: the rows chose eq. 1's head, v2 is the paper's fit)
                base2 = fit.vertices.astype(np.float64)
                v2 = _interpolate_local(base2, rows, sig, affine, head)
                if options.silhouettes and PRIOR_REMATCH_VIEWS:  # matched again on the prior's
                    cur = v2.astype(np.float64)
                    views = list(PRIOR_REMATCH_VIEWS)
                    if PRIOR_REMATCH == "match":  # every choice made again (not continuous)
                        matched = _parallel(match, views, cur)
                        for view, (sid, st, _) in zip(views, matched, strict=True):
                            kept[view] = ConstraintSet.rows(sid, st, lam, "silhouettes", view)
                            counts[view] = len(sid)
                    else:
                        for view in views:
                            kept[view] = _rematch_soft(view, kept[view], head, cur, proj, norm, lam)
                            counts[view] = len(kept[view].ids)
                    silhouettes = ConstraintSet.concat([kept[v] for v in PHOTO_VIEWS if v in kept])
                    rows = fixed + silhouettes
                    v2 = _interpolate_local(base2, rows, sig, affine, head)
                if options.silhouettes:  # the prior's cranium beyond a silhouette: held in
                    extra = _outside_rows(head, v2, proj, norm, silhouettes, lam)
                    if len(extra):
                        silhouettes = silhouettes + extra
                        if PRIOR_REFIT:
                            cons = (rows + extra).displacements(v1)
                            refit = _prior_fit(head, cons, v1, proj.scale, sig,
                                               deformation.prior_mean)  # fmt: skip
                            if refit.modes:
                                fit, base2 = refit, refit.vertices.astype(np.float64)
                        v2 = _interpolate_local(base2, rows + extra, sig, affine, head)
    return Deformed(v2, silhouettes, counts, passes, sig, affine, fit)


def _interpolate_local(
    base: NDArray[np.float64], rows: ConstraintSet, sigma: float, affine: str, head: Head
) -> NDArray[np.float32]:
    """Eq. 3 from the shape prior's head ``base`` with the mouth's rows local (module
    docstring, "The mouth's rows local"): :func:`interpolate` of every row but the mouth's
    local components (:func:`_local_rows`), then, from that fit, the mouth's rows again with
    the kernel :data:`LOCAL_SIGMA_RATIO` × ``sigma``, every other row within reach held where
    the first fit put it. With :data:`LOCAL_MOUTH` off, :func:`interpolate` alone."""
    local = _local_rows(rows, head) if LOCAL_MOUTH else None
    if local is None or not local.any():
        return interpolate(base, rows, sigma, affine)
    t = np.array(rows.targets)
    keep = t.copy()
    keep[local] = np.nan
    first = interpolate(base, ConstraintSet(rows.ids, keep, rows.noise, rows.source, rows.view),
                        sigma, affine).astype(np.float64)  # fmt: skip
    small = LOCAL_SIGMA_RATIO * sigma
    mine = local.any(axis=1)
    centres = first[rows.ids[mine]]
    from scipy.spatial import cKDTree

    near = cKDTree(centres).query(first[rows.ids], distance_upper_bound=LOCAL_REACH * small)[0]
    held = np.isfinite(near)[:, None] & np.isfinite(t) & ~local
    t2 = np.where(held, first[rows.ids], np.where(local, t, np.nan))
    use = np.isfinite(t2).any(axis=1)
    second = ConstraintSet(rows.ids[use], t2[use], rows.noise[use], rows.source[use],
                           rows.view[use])  # fmt: skip
    return interpolate(first, second, small, affine)


def _local_rows(rows: ConstraintSet, head: Head) -> NDArray[np.bool_]:
    """(n, 3) bool: the components of ``rows`` that are the mouth's local shape: a keypoint
    row (any keypoint source) on the mouth line or a mouth corner, its x in the front view,
    its z in a profile (the mouth corners' depth:
    :func:`facers.fit.constraints._mouth_corner_rows`)."""
    mouth = np.zeros(head.n_vertices, bool)
    mouth[np.asarray(head.feature_lines["mouth"], np.int64)] = True
    for name in ("mouth_corner_L", "mouth_corner_R"):
        mouth[head.landmarks[name]] = True
    on = mouth[rows.ids] & np.isin(rows.source, ("keypoints", "learned_keypoints",
                                                 "user_keypoints"))  # fmt: skip
    out = np.zeros((len(rows.ids), 3), bool)
    out[:, 0] = on & (rows.view == "front")
    out[:, 2] = on & (rows.view != "front")
    out &= np.isfinite(np.asarray(rows.targets))
    return out


#: Whether the mouth's rows are local after the shape prior (:func:`_interpolate_local`).
LOCAL_MOUTH = True
#: Their kernel, a fraction of eq. 3's σ.
LOCAL_SIGMA_RATIO = 0.5
#: The other rows held in the second fit: those within this many of its σ of a mouth row.
LOCAL_REACH = 3.0


def _rematch_soft(
    view: str, cs: ConstraintSet, head: Head, cur: NDArray[np.float64], proj: Any, norm: Any,
    lam: float,
) -> ConstraintSet:  # fmt: skip
    """A profile's silhouette rows ``cs`` (matched on eq. 3's fit) matched again on the shape
    prior's fit ``cur`` without a discrete choice (module docstring, "The profiles matched
    again"): the rim's row-matched targets read again on each vertex's row now
    (:func:`facers.fit.silhouettes.reread_rows`), and the profile line's rows
    (:func:`facers.fit.silhouettes.soft_profile_rows`, each row's λ ``lam`` over its weight)
    in place of the rim's rows of the line in front of the eye corner from the rows kept to the
    chin, which fade out (λ over one minus the region's weight) as the line's rows fade in."""
    if view == "front" or not len(cs.ids):
        return cs
    photo = norm.photos[view]
    mask = photo.silhouette
    normals = photo.derived("silhouette_normals", lambda _: mask_normals(mask))
    kp = norm.normalized_keypoints[view]
    top = keep_rows(kp, norm.l_y)[0]
    width = SILHOUETTE_CELL_RATIO * norm.l_y
    limit = (0.1 if PROFILE_LINE_REACH_RATIO is None else PROFILE_LINE_REACH_RATIO) * norm.l_y
    line = np.asarray(head.feature_lines["side_contour"], np.int64)
    t = reread_rows(view, cur, proj, mask, normals, cs.ids, np.array(cs.targets), limit)
    noise = np.array(cs.noise)
    on_line = np.isfinite(t[:, 2]) & np.isnan(t[:, 1]) & np.isin(cs.ids, line)
    ec = kp["eye_corner"][0]
    sign = 1 if kp["nose_tip"][0] > ec else -1
    chin = kp["chin"][1]
    keep = np.ones(len(cs.ids), bool)
    at = proj.normalized(view, cur[cs.ids])
    for k in np.flatnonzero(on_line):
        c, r = float(at[k, 0]), float(at[k, 1])
        region = ramp((c - ec) * sign, width) * ramp(chin - r, width)
        if np.isfinite(top):
            region *= ramp(r - top, width)
        if 1.0 - region < _MIN_WEIGHT:
            keep[k] = False
        else:
            noise[k] = noise[k] / (1.0 - region)
    pid, pt, pw = soft_profile_rows(view, head, cur, proj, mask, normals, kp, top, limit, width)
    ok = pw >= _MIN_WEIGHT
    n = int(ok.sum())
    old = type(cs)(cs.ids[keep], t[keep], noise[keep], cs.source[keep], cs.view[keep])
    new = type(cs)(pid[ok], pt[ok], lam / pw[ok], np.full(n, "silhouettes"), np.full(n, view))
    return ConstraintSet.concat([old, new])


#: A faded row (:func:`_rematch_soft`) weighing less than this is left out.
_MIN_WEIGHT = 0.02


def _outside_rows(
    head: Any, v: NDArray[np.float32], proj: Any, norm: Any, have: ConstraintSet, lam: float
) -> ConstraintSet:
    """The silhouette rows (:func:`facers.fit.silhouettes.outside_view`) of the rim of ``v``
    outside each photo's silhouette, but for the vertices ``have`` constrains in that view."""
    cur = np.asarray(v, np.float64)

    def one(view: str, _: Any) -> ConstraintSet:
        skip = have.ids[have.view == view]
        sid, st = outside_view(view, head, cur, proj, norm, skip)
        return ConstraintSet.rows(sid, st, lam, "silhouettes", view)

    return ConstraintSet.concat(_parallel(one, list(PHOTO_VIEWS), cur))


#: The views whose silhouette rows are matched once more on the shape prior's fit
#: (:func:`deform_mesh`; module docstring, "The profiles matched again"): the profiles
#: (``()``: none, the rows matched on eq. 3's fit stay).
PRIOR_REMATCH_VIEWS: tuple[str, ...] = ("left", "right")

#: How they are matched again: ``"soft"`` (:func:`_rematch_soft`, continuous in the fit) or
#: ``"match"`` (:func:`facers.fit.silhouettes.match_view` from scratch, every rim cell, test and
#: row chosen again: a re-fit from keypoints rounded to 0.01 px differed by up to 0.011 units).
PRIOR_REMATCH = "soft"

#: Whether the shape prior is fitted once more with the rows that hold its cranium inside the
#: silhouettes (:func:`_outside_rows`), eq. 3 then interpolating from that fit.
PRIOR_REFIT = True

#: A thread that reads the packaged shape prior (once per process) while the deformation's
#: silhouette passes run; :func:`_prior_fit` then finds it read, or waits for it.
_READ_PRIOR = ThreadPoolExecutor(max_workers=1, thread_name_prefix="facers-prior")


def _read_prior(mean: str) -> None:
    """:meth:`facers.prior.ShapePrior.load` of the packaged prior (``mean``: ``prior_mean``);
    an error is left for :func:`_prior_fit` to raise (it reads the file again)."""
    from ..prior import ShapePrior

    with contextlib.suppress(Exception):
        ShapePrior.load(mean=mean)


def _prior_fit(
    head: Head, cons: Any, v1: NDArray[np.float64], px_per_unit: float, sigma: float,
    mean: str = "ict",
) -> PriorFit:  # fmt: skip
    """The shape prior's MAP fit (module docstring) of the rows ``cons`` (displacements from
    eq. 1's mesh ``v1``) for the (pitched) generic ``head``; ``mean`` the ``prior_mean``
    option (:meth:`facers.prior.ShapePrior.load`'s ``mean``)."""
    from ..head import load_generic
    from ..prior import NOISE_PX, ShapePrior

    generic = load_generic()
    if head.n_vertices != generic.n_vertices or not np.array_equal(
        head.triangles, generic.triangles
    ):
        raise InputError("prior: 'ict' needs a head with the generic head's triangles (the "
                         "basis is on its vertices); pass prior='none'")  # fmt: skip
    prior = ShapePrior.load(mean=mean)
    return prior.fit(head, cons, reference=v1, noise=NOISE_PX / px_per_unit, sigma=sigma,
                     select_modes=True)  # fmt: skip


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

    from ..rbf import rbf_eval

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
