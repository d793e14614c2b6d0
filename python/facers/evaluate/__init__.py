"""Novel-view evaluation: how a fitted head looks from a view no photo shows.

A fit sees the front and the two profiles; its head is seen most from in between. Studio sets
such as FRLL also have photos at about ±45° (``three_quarter_left``, ``three_quarter_right``),
taken with the profiles' camera at the profiles' distance. They are ground truth, never input:
this module renders the fitted, textured head as that camera would have seen it and compares.

Definitions
-----------
**Camera** (:func:`orbit_camera`). Orthographic (the studio's long lens is close to it), turned
by ``yaw`` degrees about the model's +y axis from the front towards +x, the subject's left
(``+45`` looks between the front and the left profile, the nose pointing to the image's left,
as ``three_quarter_left.jpg`` does), raised by ``pitch`` degrees (negative: from below), image
up = model +y at pitch 0 (:func:`orbit_rotation`; at yaw 90 it is the ``left`` view of
:func:`facers.render.view_rotation`). Its scale is the photo's pixels per model unit: for a
three-quarter photo the profiles' (same camera, same distance; :func:`photo_scale`). The fitted
face keeps the pose it was fitted in (pitched to the profiles', :func:`facers.customize`), so
the comparison adds no pitch. Nothing of the camera comes from the ground-truth photo.

**Alignment** (the *placement*, :func:`place`): a translation by whole pixels, nothing else
fitted (the scale, yaw and pitch stay as above, so a head of the wrong size or depth shows in
every figure), decided by one score over a window of shifts and never by the figures below:

* *Features* (:func:`feature_scores`): how well the render's face (brows to chin) and, on their
  own, its eyes (within :data:`EYE_PATCH` of the head height of each eye's centre) correlate
  with the photo's after a band-pass (:func:`bandpass`: eyes, brows, nostrils, lips; not the
  light's gradients), the mean of the two correlations. The face alone let a fitted mouth and
  jaw that protrude more than the person's, and the shading, move renders 7–9 % of the head
  height off the photo's eyes; the eyes alone took brows for eyes (:data:`EYE_PATCH`).
* *Outline* (:func:`outline_costs`): the render's face-side outline — the outline pixels, from
  the brows to a tenth of the head height below the chin, whose outward normal points to the
  side the nose points to (forehead, nose, lips, chin, the jaw's underside) — against the
  photo's outline by an oriented, truncated chamfer distance (:data:`CHAMFER_TRUNCATION`).
  Only the face side: hair makes the photo's silhouette larger than a head that follows the
  skull, so every shift that hides the render inside the hair has the same IoU (its best shift
  put FRLL 001's face on her bun), and the whole outline's chamfer matches the crown to the
  hair's edge.
* The score: the features' correlation − :data:`PLACEMENT_OUTLINE_WEIGHT` × the chamfer
  distance as a fraction of its truncation; its best shift is the placement, and its lead over
  the best shift :data:`RIVAL_DISTANCE` head heights away the ``placement_margin`` (small: two
  places score alike). The features alone find a brighter match on a cheek or in the hair
  where the fitted face differs from the person's; the outline alone slides along a smooth
  outline and leaves the eyes apart, or matches a badly fitted face side to the neck. Until
  2026-12-25 the two were stages (the outline's best three places, the one whose neighbourhood
  the face correlated best, then the face and the eyes within :data:`FEATURE_RADIUS` of it): a
  small change of the render could swap the candidates and move the placement by a tenth of
  the head height (FRLL 126 L, 068 R), and where the silhouette's best place was wrong (003 L:
  0.16 head heights too high) the features could not leave it. The outline term makes the
  far-side outline figure lower than a placement by the features alone would (both measure the
  face side's edge): on FRLL-50, 1.87 % at the chosen weight, 2.9 % with the features alone,
  1.3 % at weight 1 (``docs/measurements.md``); the weight was chosen by the eyes (a synthetic
  head's true ones and FRLL's detected ones), the largest that leaves a render at the wrong yaw
  placed by its features rather than pulled onto the photo's outline.
  ``features=False`` places by the outline alone (:func:`outline_candidates`' best).

For a fitted face's three-quarter photo (:func:`evaluate_three_quarter`) the window is the
shifts that put the fitted head's box centre within :data:`PLACEMENT_WINDOW` of where the
profile photo of the same camera shows it: the studio's three-quarter photos share the
profiles' camera height and distance, and elsewhere a face side can match a shoulder's outline
best (FRLL 021's right view, 0.75 head heights below the head). Without a window
(:func:`evaluate_view` without ``anchor``) it is the shifts within :data:`FEATURE_RADIUS` of
the outline's best :data:`OUTLINE_CANDIDATES` places (:func:`outline_candidates`: at least
:data:`CANDIDATE_SEPARATION` head heights apart, within :data:`CANDIDATE_COST` of the best).

Tried on each FRLL face against its own profile photos, where the fit's own placement is the
answer (``benches/eval_novel_view.py --check-alignment``): see that script for the figures.

**Rows.** The head's rows run from the top of the image (in effect the higher of the two
silhouettes' tops, hair included) down to the *render's* chin (its ``chin`` landmark's row,
moved with it): without landmarks the photo's chin is unknown, and below it the photo shows the
neck and clothing, the render a cut neck. The face's rows run from the render's eye row (the
mean row of its four eye corners) to its chin. The head height that scales the outline is the
render's ``head_top`` to ``chin`` rows, as ``benches/eval_frll_fit.py`` scales the profile line.

**Metrics** (:class:`ViewComparison`); the photo's silhouette from
:func:`facers.fit.photos.segment_foreground`, refined to the pixel as the fit refines it
(:func:`photo_silhouette`), the render's from its depth map:

* ``iou`` (:func:`silhouette_iou`): |render ∩ photo| / |render ∪ photo| on the head's rows;
  ``iou_from_crown`` the same from the render's crown (its ``head_top`` row) down, which leaves
  out hair piled above the skull (a bun) but not hair beside or behind it. ``losses``
  (:func:`silhouette_losses`, a diagnostic that changes no figure): where ``iou`` is lost, per
  band of rows (above the crown, crown to brows, brows to chin) and of columns (towards the
  nose beyond the ear the view shows, the ear's, behind it), the render outside the photo's
  silhouette and the photo's outside the render, fractions of the union. ``iou_best``
  (:func:`best_shift_iou`, a diagnostic too): the ``iou`` at the best translation within
  :data:`BEST_SHIFT_WINDOW` head heights of the placement, which tells a shape's error from
  the alignment's (FRLL-50 045 L, 2026-12-24: 0.777 placed, 0.942 at a translation 0.09
  head heights away; that photo is turned nearer 35° than 45°: rendered at 35° it is placed
  at 0.928).
* ``outline`` (:func:`far_side_outline`): on each of the face's rows, the outermost foreground
  column of each silhouette on the side the nose points to (the far cheek, the nose, the lips,
  the chin: the edge that depth errors move), their mean absolute difference over the rows
  where both have one, as a fraction of the head height (× 100 for %). ``outline_signed``:
  the mean signed difference (positive: the render reaches beyond the photo, towards the nose).
* ``ncc`` (:func:`appearance_ncc`): the zero-mean normalized cross-correlation of the grey
  levels (ITU-R 601 luma, not band-passed) of render and photo over the pixels inside both
  silhouettes, eroded by ``erode`` pixels (the outline's error is the silhouette's, not the
  texture's), on the face's rows. The render is lit by ``light``; for a :class:`facers.Face`,
  by :func:`facers.texture.photo_light` of the profile that shares the camera (unlit for a
  texture that keeps the photos' shading).

:func:`evaluate_three_quarter` puts these together for a textured :class:`facers.Face` and a
three-quarter photo; :func:`evaluate_view` for any mesh with landmarks (a ground-truth head, a
variant's fit) at any yaw, pitch and scale. ``benches/eval_novel_view.py`` runs it over a folder
of subjects and draws contact sheets (:func:`draw_outline`).

Example
-------
>>> import facers                                                      # doctest: +SKIP
>>> from facers.evaluate import evaluate_three_quarter                 # doctest: +SKIP
>>> face = facers.load("person.face")                                  # doctest: +SKIP
>>> photo = "frll50/005/three_quarter_left.jpg"                        # doctest: +SKIP
>>> cmp = evaluate_three_quarter(face, photo, "three_quarter_left")    # doctest: +SKIP
>>> round(cmp.iou, 3), round(100 * cmp.outline, 1), round(cmp.ncc, 3)  # doctest: +SKIP
(0.793, 0.9, 0.344)

Modules
-------
:mod:`~facers.evaluate.camera` (the orbiting camera, the render), :mod:`~facers.evaluate.metrics`
(IoU, outline, NCC, band-pass), :mod:`~facers.evaluate.align` (the placement and its scores),
:mod:`~facers.evaluate.view` (one view compared, :class:`ViewComparison`).
"""

from .align import (
    CANDIDATE_COST,
    CANDIDATE_SEPARATION,
    CHAMFER_TRUNCATION,
    EYE_PATCH,
    FEATURE_RADIUS,
    OUTLINE_CANDIDATES,
    PLACEMENT_OUTLINE_WEIGHT,
    PLACEMENT_WINDOW,
    RIVAL_DISTANCE,
    Placement,
    align_outline,
    feature_scores,
    mask_outline,
    outline_candidates,
    outline_costs,
    place,
    refine_by_features,
)
from .camera import (
    THREE_QUARTER_VIEWS,
    THREE_QUARTER_YAW,
    NovelRender,
    orbit_camera,
    orbit_rotation,
    photo_scale,
    render_novel,
)
from .metrics import (
    BANDPASS_SIGMAS as BANDPASS_SIGMAS,
)
from .metrics import (
    BEST_SHIFT_WINDOW,
    NCC_ERODE,
    appearance_ncc,
    appearance_ncc_regions,
    bandpass,
    best_shift_iou,
    far_side_outline,
    grey,
    outline_columns,
    silhouette_iou,
    silhouette_losses,
)
from .metrics import LOSS_COLUMNS as LOSS_COLUMNS
from .metrics import LOSS_ROWS as LOSS_ROWS
from .metrics import BoolImage as BoolImage
from .view import (
    SILHOUETTE_OPENING,
    ViewComparison,
    draw_outline,
    evaluate_three_quarter,
    evaluate_view,
    photo_silhouette,
    synthetic_photo,
)

__all__ = [
    "BEST_SHIFT_WINDOW",
    "CANDIDATE_COST",
    "CANDIDATE_SEPARATION",
    "CHAMFER_TRUNCATION",
    "EYE_PATCH",
    "FEATURE_RADIUS",
    "NCC_ERODE",
    "OUTLINE_CANDIDATES",
    "PLACEMENT_OUTLINE_WEIGHT",
    "PLACEMENT_WINDOW",
    "RIVAL_DISTANCE",
    "SILHOUETTE_OPENING",
    "THREE_QUARTER_VIEWS",
    "THREE_QUARTER_YAW",
    "NovelRender",
    "Placement",
    "ViewComparison",
    "align_outline",
    "appearance_ncc",
    "appearance_ncc_regions",
    "bandpass",
    "best_shift_iou",
    "draw_outline",
    "evaluate_three_quarter",
    "evaluate_view",
    "far_side_outline",
    "feature_scores",
    "grey",
    "mask_outline",
    "orbit_camera",
    "orbit_rotation",
    "outline_candidates",
    "outline_columns",
    "outline_costs",
    "photo_scale",
    "photo_silhouette",
    "place",
    "refine_by_features",
    "render_novel",
    "silhouette_iou",
    "silhouette_losses",
    "synthetic_photo",
]
