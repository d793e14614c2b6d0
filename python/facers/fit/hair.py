"""Stage 8 of the fit: the hair layer — the hair's volume over the fitted skull, from what the
three photos' silhouettes show.

The fit leaves hair out of the skull on purpose (issue 17, item 2: the skull's top and back come
from the face and what the silhouettes show of the skull, never from the hair's outline), so a
fitted head is skull-sized under curls, buns and voluminous hair, and seen from a view between
the photos its outline misses the hair the photo shows. This stage keeps the skull as it is
fitted and adds the hair on top of it: every scalp vertex moves outward along the skull's normal
by the hair's thickness there (:func:`grow_hair`).

**Where.** :func:`scalp_weights`: a smooth weight per vertex of the (generic) head, 1 on the
scalp and falling to 0 at the hairline: above the forehead, down to the temples at the sides,
to the nape at the back (behind the ears, down to the chin's height), 0 on the face, the ears
(and around them) and the neck's front and bottom. It is a function of the head's landmarks
(brows, ears, head top), so it is the same on every fit of the generic head.

**How much.** Per view (front and both profiles, orthographic through the fit's cameras), a
scalp vertex's projection is marched outward along the projected normal until it leaves the
photo's silhouette (foreground mask, hair included: ``D_photo`` pixels) and until it leaves
the skull's own silhouette in that view (``D_skull``). ``D_photo − D_skull`` (≥ 0) is the hair
beyond the skull's outline in that direction, the hair's thickness where that view sees the
head's rim; the vertex's thickness is the mean of the three views' weighted by how much of the
normal lies in each view's image plane (a normal towards the camera is not seen on a rim).
Three silhouettes alone carve a box-like visual hull that reaches far beyond the hair on the
diagonals no view sees in its plane (a round head under uniform hair: hull √2 (R + h) − R
at 45° against h); the views' weighted mean measures the rim's hair and carries it round, and
the visual hull along the normal (the largest offset at which the vertex still projects inside
all three silhouettes, ``D_photo / speed`` per view) bounds it. The thicknesses are then
smoothed over the mesh (:data:`SMOOTHING_STEPS` Laplacian steps on the scalp), bounded by
``hair_max`` × the head height and multiplied by the scalp weight. A silhouette equal to the
skull's own projection gives zero everywhere (D_photo = D_skull); bald or short hair gives
(near) zero.

**Ponytails and buns** (:func:`hair_offsets`' ``midline``). A ponytail or a bun shows in both
profiles as hair far behind the skull and not at all in the front photo (it hides behind the
head); the views' weighted mean carried half of it round to the diagonals, and at ±45° every
tied-back head came out as a rounded mass beside the neck (FRLL 007, 010, 099, 135). The
profiles' thickness beyond the front's at the same vertex by more than
:data:`PROTRUSION_SLACK` of the head height (hair round the head is about as thick in every
view) now counts fully on the midline and only :data:`PROTRUSION_KEEP` of it from
:data:`PROTRUSION_HALF_WIDTH` of the half width off it. Three silhouettes cannot tell a narrow
mass from a wide one: curls tied back into a wide mass (013), a ponytail over one shoulder
(014 L) or lifted off the head (087) lose what the round mass happened to cover, so half of
the excess stays (keeping none gained more on the ponytails and lost more on those: on the
same skulls, 88 views, IoU +0.001 with 16 views worse by more than 0.005, against +0.002 with 9).
All 50, fitted again (``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1``,
2026-12-24): IoU 0.882 → 0.884 (median 0.889 both; 26 views better by more than 0.005, 9
worse: 013, 014 L, 087), the IoU lost to the render behind the ear on the face's rows 0.014 →
0.007 of the union, to the photo's hair there 0.007 → 0.010; from the crown 0.889 → 0.891;
far-side outline 3.00 → 3.01 %; landmarks and profile line unchanged (the layer is zero on the
face); 007 L 0.815 → 0.874, 032 R 0.863 → 0.900, 013 R 0.888 → 0.828.

**Hair down the nape** (:data:`NAPE_HAIR`). Long hair, curls and ponytails hang behind the
neck down to the chin and beyond; the scalp's hairline at the back lay midway between the ears'
bottoms and the chin, so the fitted head had no hair there and, seen from ±45°, the photo's
hair behind the neck lay outside the render on the face's rows. Diagnosed on the 15 worst
three-quarter views of main (2026-12-24; the silhouettes' outermost columns row by row, at the
best translation): the photo's back outline lay a median 7-16 % of the head height behind the
render's on the rows just above the chin (013, 025, 039, 001, 014, 099: 25-48 %), the short-
haired heads' within 3 %. Behind the ears' plane the weight is now also 1 from the chin's height
up (:func:`scalp_weights`, rising over :data:`HAIRLINE_RAMP` both ways): the thickness there is
measured as everywhere (the photos' silhouettes beyond the skull's, above the chin's row), so a
short-haired nape gets (next to) none. All 50 fitted again (``benches/eval_novel_view.py
../shared/faces/frll50 --jobs 1 --check-eyes``): IoU 0.895 → 0.900 (median 0.903 → 0.907; 46
views better by more than 0.005, 14 worse), at the best translation 0.918 → 0.925 (left views
0.915 → 0.922, right 0.921 → 0.929), from the crown 0.902 → 0.908; far-side outline 2.2 % both
(median 1.7 → 1.8 %); PSNR through the input cameras 23.01 / 22.87 / 23.57 → 23.02 / 22.87 /
23.57 dB; landmarks and profile line bit for bit (``benches/eval_frll_fit.py --faces``: the
layer is zero in front of the ears' plane). Gains: 127 R 0.888 → 0.932, 019 R 0.868 → 0.911,
127 L 0.881 → 0.921, 001 L 0.872 → 0.901, 007 R 0.888 → 0.917, 013 L 0.860 → 0.883. Losses,
mostly the evaluation's placement (the feature stage correlates the rows down to the chin, the
nape's texture among them): 029 R 0.946 → 0.896 (at the best translation 0.947 → 0.943), 029 L
0.935 → 0.914, 021 L 0.869 → 0.852, 103 L 0.913 → 0.897. **The cost is the appearance**: NCC
0.595 → 0.578 (17 views down by more than 0.05: 010 L 0.63 → 0.48, 001 L 0.50 → 0.37, 013 L
0.90 → 0.80, 007 R 0.79 → 0.69): the new surface behind the neck faces away from every camera
(the profiles see it edge on, at the silhouette's edge), so its texture is a blend of the
outline's pixels and the fill, and the NCC's rows (eye to chin) now include it. The nape with
the profiles' excess kept only on the midline (a narrow mass: 0 instead of
:data:`PROTRUSION_KEEP`) measured the same on eight subjects (029 021 070 103 013 001 039 007:
IoU 0.8876 → 0.8883, the short-haired better, the long-haired worse). Nor did telling a thick
neck from hair by colour (a profile's band beyond the skull taken as skin, and grown no hair,
where its chroma is the cheek's and it is not dark; all 50 fitted again: IoU 0.8997 → 0.8998,
021 L +0.008, 070 R +0.005, 029 R −0.005, NCC 0.578 → 0.579).

**Rounded hull** (:func:`_round_hull`, :data:`ROUND_HULL_EXPONENT`). The three silhouettes
bound the hair by a box per horizontal slice, which on the diagonals reaches far beyond any
head, and the views' weighted mean carries the rims' hair onto a skull whose diagonals can be
squarer than a head's (eq. 3 pulls a rim in locally and leaves the diagonals between two rims
where they were). Measured on main's fits (2026-12-24, all 100 three-quarter views, widths of
the two silhouettes row by row, which the evaluation's placement does not change): the render
was wider than the photo by a median 2.9 % of the head height from the head top to the brows
and 2.2 % from the brows to the nose, and of the IoU lost, the render's pixels outside the
photo's were half the skull's, half the hair's (0.028 and 0.028 of the union), most of them
behind the ear. Behind the ears' plane the generic head's slices between the eyes and the
head top lie within the ellipse through their width and depth (about the midline and that
plane; u² + v² below, the largest 1.001–1.011), so there the hair's outer surface is now held
within that ellipse for each slice of the photos' silhouettes: a point at image column ``c`` of
the front photo and ``c'`` of the profile on its side lies inside where ``u² + v² ≤ 1``, ``u`` =
(c − the midline's column) / (the silhouette's extent from the midline on that side, on the
point's row), ``v`` likewise from the ears' plane towards the back in the profile. In front of
the plane the forehead is squarer than that ellipse (the generic's slices up to 1.13–1.19, half
their points beyond it: the fringe and the hairline would lose their hair), and the box stays.
The rims each photo sees keep their hair (there ``u`` or ``v`` is 0); the diagonals keep what
fits in the ellipse (since 2026-12-25 a superellipse of exponent 1.7, and the skull too:
below). About 0.04 CPU seconds (the march, 2 working pixels a step, only as far as
each vertex's thickness). All 50, fitted again with it and the shape prior's refit
(:data:`facers.fit.deformation.PRIOR_REFIT`; ``benches/eval_novel_view.py
../shared/faces/frll50 --jobs 1 --check-eyes``, 2026-12-24): IoU 0.903 → 0.907 (median
0.912 → 0.918; 44 views better by more than 0.005, 8 worse), at the best translation
0.925 → 0.929; of the IoU lost, the render beyond the photo on the face's rows at the ear
0.0141 → 0.0123 and behind it 0.0086 → 0.0065, on the top's rows at the ear 0.0105 → 0.0091;
the photo's hair beyond the render behind the ear 0.0095 → 0.0105; far-side outline
1.98 → 2.01 % (061 R 2.3 → 5.3 %: the evaluation's feature stage placed it 37 px and 76 px
elsewhere on a weak correlation, 0.13; at the best translation 0.950 → 0.943); NCC
0.595 → 0.600; PSNR through the input cameras 23.08 / 22.77 / 23.45 → 23.04 / 22.80 /
23.48 dB. Gains 092 L 0.921 → 0.943, 070 R 0.906 → 0.925, 126 L 0.914 → 0.933, 025 R
0.916 → 0.934; losses 087 R 0.891 → 0.872 and L 0.893 → 0.880 (a ponytail lifted off the head:
its mass beside the midline is cut with the diagonals), 001 L 0.898 → 0.887. On 20 of them
(001 003 007 010 013 017 021 025 026 033 039 044 045 061 063 068 070 096 103 135) the refit
alone gave 0.8870 → 0.8884, both 0.8907.

**The back's section at ±45°** (:data:`ROUND_HULL_EXPONENT` 1.7; :func:`skull_trim`, off). At
±45° the back outline is where the section is extreme along the diagonal, which no input photo
sees. Measured on main's fits (0dc7448, 2026-12-25, all 100 three-quarter views;
``benches/back_section.py``): the render's back outline lay beyond the photo's by a median 1.6 %
of the head height from the head top to the brows, 2.2 % from the brows to the ears' tops and
1.8 % over the ears (at the evaluation's placement; the silhouettes' widths row by row, which no
placement changes, 2.3 % and 2.6 % wider), while in the input views the same heads lay inside
the photos' silhouettes (the front's side by 0.4–0.6 %, the profiles' back by 1.6–2.7 %): the
width and the depth were not too large, the section between them was too square. Per model
height behind the ears' plane, with ``a`` the front's extent from the midline, ``b`` the
profile's from the ears' plane and ``h`` the three-quarter view's extent along the diagonal, ``k
= h / sqrt((a² + b²) / 2)`` (1: the ellipse through ``a`` and ``b``) was a median 1.00 for the
render (the ellipse of the hull above binding the hair), 0.98 for the skull alone, and **0.943**
for the photos (0.962 at the best translation). The photos' ``k`` is no property of a subject
that the inputs show: its left and right views correlate at r = 0.03 (0.13 at the placement),
and it correlates with ``a/b`` or the hair's thickness at the rims at |r| ≤ 0.35; so one
exponent for everyone, the superellipse whose ``k`` (each row with its own ``a`` and ``b``)
matches the photos' at the median: p = 1.66 at the evaluation's placement, 1.76 at the best
translation; :data:`ROUND_HULL_EXPONENT` is 1.7. (The three-quarter photos are ground truth
here, used for that one population constant, as they were for the others; no fit sees them. Each
half of the subjects alone gives the same constant: the 25 odd-numbered in folder order p = 1.64
/ 1.76, the 25 others 1.67 / 1.75; the IoU figures below are on the same 50, so in-sample for
this one constant.) All 50, fitted again (``benches/eval_novel_view.py ../shared/faces/frll50
--jobs 1 --check-eyes``, 2026-12-25, against main 0dc7448's fits): IoU 0.9079 → 0.9096 (median
0.9175 → 0.9216; 31 views better by more than 0.005, 12 worse), at the best translation 0.9285 →
0.9301, from the crown 0.9159 → 0.9177; of the IoU lost, the render beyond the photo on the
face's rows at the ear 0.0123 → 0.0107 and behind it 0.0064 → 0.0048, on the top's rows at the
ear 0.0090 → 0.0080; the photo's beyond the render behind the ear 0.0105 → 0.0115 and at it
0.0036 → 0.0045; far-side outline 1.958 → 1.955 %; NCC 0.611 → 0.614; PSNR through the input
cameras unchanged (23.11 / 22.76 / 23.46 dB). Gains 009 L +0.016, 092 R +0.015, 066 R +0.014;
losses 001 L −0.020 (loose curls round a bun: the photo's hair beyond the render already), 104 R
−0.013, 069 L −0.011 (curls down the nape).

The hull bounds the hair only; the skull's own diagonals (from the generic and the prior: its
``k`` 0.98) stand out of it. :func:`skull_trim` moves the skull's scalp behind the ears' plane
and above the chin in to the hull too, and is **off** (:data:`TRIM_MAX` 0): along its normal,
by the distance the march finds (steps of :data:`TRIM_STEP_PX`), times the normal's horizontal
share (the hull is a stack of slices; without it the apex's vanishing slices pulled
``head_top`` down by up to 1 % of the head height), at most :data:`TRIM_MAX` of the head height,
smoothed outwards over :data:`TRIM_SMOOTHING_STEPS` steps and times the scalp weight; the hair is
then measured on the trimmed skull, which is the Face's :attr:`~facers.Face.skull`. With
``TRIM_MAX = 0.04``, all 50 fitted again: IoU 0.9098 (median 0.9213; 41 views better than
main's by more than 0.005, **26 worse**), at the best translation 0.9309, outline 1.921 %, NCC
0.6145, the render's pixels beyond the photo's at the ear on the face's rows 0.0092, the
photo's there 0.0057 (the render's ``k`` 1.00 → 0.96): the same mean as the hair's hull alone
with twice the views worse; and the synthetic subjects (heads of the generic's family, whose
backs are the generic's) moved off their truth: ``tests/test_customize.py::
test_silhouettes_help``'s vertex error 0.0050 → 0.0073 (it then fails). Kept to the cranium
(the exponent back to 2 and no trim below the ears' bottoms, where the diagonal excess was 0):
IoU 0.9095. The three silhouettes cannot tell a square head from a round one; what is left of
the section is the prior's and the generic's to carry.

**Ponytails behind the neck** (``hair_max`` 1.0, :data:`MASK_BELOW_CHIN`, :data:`FRONT_NECK_ONLY`;
2026-12-25). At ±45° the largest loss of IoU was the photo's hair behind the ear on the face's rows
(0.0128 of the union, all 100 views of main fa0f00c): the ponytails of 014, 087, 064, 013's curls.
``benches/hair_regions.py`` draws the visual hull of the three input silhouettes through the
evaluation's camera: all of that hair lies inside it (the inputs show it), and in the input profiles
themselves the fitted head left 11.3 % of the silhouette behind the ears' plane on the face's rows
uncovered (16 subjects; 6.8 % now). Two bounds cut it, neither from a photo: (1) the thickness bound
``hair_max``, half the head height, which the profiles' ponytails exceed (014: 0.6-0.7 of the head
height behind the nape; the march stopped at 0.50); it is now the head height (the option's largest
value): the silhouettes, the visual hull along the normal and the rounded hull bound the hair; (2)
the silhouettes cut at the chin's row: the nape's normals point down and back, and their rays left
the profile's silhouette at that row while the ponytail hung on below it. The rows now count down to
:data:`~facers.fit.silhouettes.NECK_RATIO` below the chin (where the silhouette constraints stop:
further down a photo shows clothing), and there the front silhouette only within the fitted neck's:
the shoulders beside the neck grew flaps of hair on its sides, textured with the shirt (025 R, NCC
0.57 → 0.39), and the front never shows hair behind the neck. Measured (the hair stage alone on the
same skulls, at the placements of main's evaluation; all 50): the bound alone IoU 0.9138 → 0.9160
(no view worse by more than 0.005; each half of the subjects, odd/even in folder order, +0.0019 /
+0.0026), with the rows below the chin (the front's too) 0.9194 (+0.0047 / +0.0066; one view worse).
Tried and left: the Laplacian smoothing only raising the thickness (its ridges are the ponytails;
+0.0006 more, 10 views worse: buns widened on the diagonals, 016 R), and no midline rule
(``PROTRUSION_KEEP`` 1; +0.0003 more, 17 views worse). All 50 fitted again
(``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1 --check-eyes``, against fa0f00c's
fits): IoU 0.9138 → 0.9192 (median 0.9279 → 0.9311; odd / even halves +0.0046 / +0.0062; 30 views
better by more than 0.005, 1 worse: 135 L −0.005), at the best translation 0.9330 → 0.9387, from the
crown 0.9216 → 0.9273; of the IoU lost, the photo's hair behind the ear on the face's rows 0.0128 →
0.0081 and at the ear 0.0054 → 0.0040, the render's behind the ear 0.0044 → 0.0049; far-side outline
1.55 → 1.56 %; NCC 0.675 → 0.673 (the new surface behind the neck faces away from every camera: 013
L 0.84 → 0.76; with the front's shoulders counted 0.670, 025 R 0.39); PSNR through the input cameras
unchanged (23.95 / 23.21 / 23.77 dB); the stage about 0.08 CPU seconds more (a loaded machine).
Gains 013 L +0.055, 013 R +0.055, 087 R +0.051, 087 L +0.045, 064 L +0.042, 014 L +0.024. What is
left of the photo's hair behind the ear is a ponytail off the midline (014 L: over the left
shoulder, at ±45° far behind the render's) and curls (013 R). The IoU lost to the render beyond the
photo at the ear column (0.009) is no hair: it correlates with the translation that would place the
render better (r = 0.70 with its component towards the nose; 69 % of it in the 28 views whose best
shift moves the render 1 % of the head height or more that way): the back of the head beyond the
photo's where the face lies behind it.
**The forehead's hair** (:data:`FOREHEAD_HAIR`; ``scalp_weights(head, "forehead")``). Hair
swept forward over the forehead (a quiff, a side-swept fringe, curls above the brows) shows in
both profiles in front of the forehead; the scalp's hairline (half way from the brows to the
head top, weight 1 a further :data:`HAIRLINE_RAMP` up) left the upper forehead without it, and
where a profile's head top was bounded by proportions the silhouettes match its outline as the
skull only up to :data:`facers.fit.silhouettes.PROFILE_FOREHEAD_RATIO` of the head height above
the eye corner: between the two neither followed the photo. At ±45° (main fa0f00c, all 100
views) the photo's hair lay beyond the render above the forehead (IoU lost ``top/front/photo``
0.0096 of the union; nose-side outline crown to brows −0.7 and −1.1 % of the head height; FRLL
101, 104, 092, 067 at 0.03-0.05). The hairline above the forehead is now the brows' top (the
highest vertex of their feature lines): no hair on the brows, and the weight passes ½ about
where the profiles' forehead match ends (the generic: 0.16 against 0.15 head heights above the
eye corner). Below the scalp's hairline the front photo's share of the views' mean is that
weight (``front_share``, 0 there): its rim on those rows is the temples' (hair beside them, or a
skull not matched above the eyes), no measure of hair in front of the forehead, and with it the
far forehead of bare-browed heads bulged at ±45° (001 R, 036 R: a third to a quarter of the
temples' hair carried onto the forehead's corners). The profiles' measure is the hair in front
of the forehead's midline, which three silhouettes cannot place left or right: a fringe swept
to one side comes out on both (026, 104 L). Where the profiles' outline is the skull's the
thickness is zero as before. All 50, the hair grown again on main's skulls (the stage's inputs
unchanged; ``benches/eval_novel_view.py ../shared/faces/frll50 --jobs 1 --check-eyes``,
2026-12-25): IoU 0.9138 → 0.9149 (12 views better by more than 0.005, 2 worse; odd-numbered
subjects in folder order 0.9093 → 0.9108, the others 0.9182 → 0.9190), at the best translation
0.9330 → 0.9336, from the crown 0.9216 → 0.9229; of the IoU lost, ``top/front/photo`` 0.0096 →
0.0076 and ``top/front/render`` 0.0057 → 0.0066; nose-side outline (``benches/outline_rows.py``)
crown to brows −0.73 / −1.07 → −0.16 / −0.47 %; far-side outline 1.55 % and NCC 0.675 both;
gains 092 L +0.017, 104 R +0.015, 045 L +0.014, 101 R +0.013, 101 L +0.012; losses 026 R
−0.008, 104 L −0.007. Without ``front_share`` (16 subjects): IoU 0.9029 against 0.9033. Nor
did the front photo's colour help: no forehead hair where it shows the cheeks' skin at the
vertex (the front keypoints' skin rule), on the same 16 subjects IoU 0.9033 → 0.9030 (the
render beyond the photo 0.0052 → 0.0045, the photo beyond the render 0.0123 → 0.0132: 026 R
+0.005, 104 L +0.004, but 101 R −0.006, 092 L −0.006, whose hair stands off above a forehead
the front photo shows bare).

**Kept apart.** The displacement per vertex is the Face's ``hair`` ((N, 3) float32, a
``.face`` member since version 6): ``face.vertices`` hold skull + hair, so rendering,
exporting, morphing, the studio and the texture (which projects the photos onto the hair
surface) see the hair without a change, and ``face.skull`` (= vertices − hair) is the fitted
skull.

**Decisions, measured** (three-quarter views of FRLL-50, ``benches/eval_novel_view.py``; a
first sweep on 11 subjects, the hairiest and a few short-haired): the views' thicknesses
averaged (a harmonic mean, which favours the thinnest view on the diagonals, lost 0.05–0.16 of
IoU on 014, 020, 025, 087 and 064 and gained 0.02 on 105); scaling the diagonals' thickness down
(by up to 0.8) lost up to 0.1 on the voluminous heads (013, 020) for what it gained on short
hair; the bound 0.5 of the head height rather than 0.4 (013: 0.666/0.652 → 0.774/0.705, the
rest unchanged); the profiles' silhouettes only above the chin's row (below, the neck and
shoulders). The skull's silhouette must be drawn triangle set by triangle set: drawn in one
even-odd fill, the cancelled overlaps gave 8 % of the head height of "hair" to a short-haired
subject's back of the head (017).

All 50 (``... eval_novel_view.py ../shared/faces/frll50 --jobs 1``, ``hair="hull"`` against
the same day's fits without the layer, both measured with the evaluation's placement window):
IoU mean 0.808 → 0.872 (median 0.821 → 0.887; 36 of 100 views at 0.90 or more, from 18), IoU
from the crown 0.838 → 0.878, NCC 0.352 → 0.470, PSNR through the input cameras unchanged
(front / left / right 20.05 / 22.16 / 21.72 → 20.06 / 22.14 / 21.72 dB); the far-side outline
3.43 → 3.57 % of the skull's head height (3.39 % of the head height with the hair, which the
evaluation divides by): the translation that aligns the render with the photo follows the
hair's outline too, and a ponytail the layer widens pulls it (087 L 1.1 → 7.8 %).
Short hair stays as it was within ±0.02 (017, 018); the largest losses are 063 L 0.929 → 0.887,
027 L 0.878 → 0.842. The landmarks do not move (the layer is zero on the face); the profile
line's rows from the brows to the chin neither. The stage takes about 0.26 CPU seconds at
1350² (a busy shared machine: rough), most of it drawing the skull's three silhouettes.
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import cv2
import numpy as np
import scipy.sparse as sp
from numpy.typing import NDArray

from ..errors import InputError
from ..export import vertex_normals
from ..head import Head
from ..projection import PHOTO_VIEWS, Projection
from .mesh import ears_depth
from .photos import fill_holes, fill_triangles
from .silhouettes import NECK_RATIO

__all__ = [
    "HAIR_MODES",
    "SMOOTHING_STEPS",
    "Haired",
    "grow_hair",
    "hair_offsets",
    "scalp_weights",
    "skull_trim",
]

#: The hair layer's modes: ``"hull"`` (this module) or ``"none"`` (the skull as fitted).
HAIR_MODES = ("hull", "none")
#: Laplacian smoothing steps of the thickness over the mesh (each: a vertex moves half way to
#: its neighbours' mean).
SMOOTHING_STEPS = 12
#: Around each ear the weight is 0 within this fraction of the head height of its feature
#: line's box, rising to 1 over :data:`EAR_RAMP` further.
EAR_GAP = 0.06
EAR_RAMP = 0.12
#: The weight's rise above the hairline, a fraction of the head height (:func:`scalp_weights`).
HAIRLINE_RAMP = 0.12
#: Whether hair may grow down the nape (:func:`scalp_weights`; the module docstring, "Hair
#: down the nape").
NAPE_HAIR = True
#: The silhouettes' rows count down to this fraction of the head height below the chin's
#: (:data:`facers.fit.silhouettes.NECK_RATIO`, where the silhouette constraints stop: further
#: down a photo shows clothing; module docstring, "Ponytails behind the neck").
MASK_BELOW_CHIN = NECK_RATIO
#: Below the chin the front silhouette counts only within the fitted neck's (the shoulders
#: beside the neck are no hair; module docstring, "Ponytails behind the neck").
FRONT_NECK_ONLY = True
#: Whether hair may grow in front of the forehead from the brows' top up, measured by the
#: profiles alone below the scalp's hairline (:func:`scalp_weights`' ``hairline``; the module
#: docstring, "The forehead's hair").
FOREHEAD_HAIR = True
#: :func:`scalp_weights`' hairlines above the forehead: ``"scalp"`` half way from the brows to
#: the head top, ``"forehead"`` the brows' top.
HAIRLINES = ("scalp", "forehead")
#: The working height of the silhouettes (:func:`work_factor`), pixels.
WORK_SIDE = 700
#: The image step of the march along a projected normal, in normalized pixels.
STEP_PX = 1.0
#: A profile's hair beyond what the front shows at the sides of the same vertex by more than
#: this fraction of the head height is a mass on the back's middle (a ponytail, a bun), not
#: hair round the head (:func:`hair_offsets`).
PROTRUSION_SLACK = 0.05
#: The fraction of that excess kept off the midline.
PROTRUSION_KEEP = 0.5
#: The half width of that mass, a fraction of the skull's half width (ear to ear): the profile's
#: excess counts fully on the midline and not at all from this far off it.
PROTRUSION_HALF_WIDTH = 0.5
#: The exponent of the rounded hull (:func:`_round_hull`): the hair's outer surface lies within
#: the superellipse ``|u|^p + |v|^p ≤ 1`` through each slice's silhouette extents (2: an ellipse;
#: ``None``: the box the three silhouettes carve, unbounded on the diagonals, and no skull trim).
#: 1.7: the photos' sections at ±45° (module docstring, "The back's section at ±45°").
ROUND_HULL_EXPONENT: float | None = 1.7
#: The step of :func:`_round_hull`'s march along the normals, in working pixels.
ROUND_HULL_STEP_PX = 2.0
#: The skull's scalp behind the ears' plane is moved in to the rounded hull by at most this
#: fraction of the head height (:func:`skull_trim`; 0, the default: the skull as fitted; 0.04
#: measured, module docstring, "The back's section at ±45°").
TRIM_MAX = 0.0
#: The step of :func:`skull_trim`'s march inwards, in working pixels.
TRIM_STEP_PX = 1.0
#: Laplacian steps smoothing that move over the scalp (:func:`skull_trim`).
TRIM_SMOOTHING_STEPS = 4


@dataclass(frozen=True)
class Haired:
    """The hair stage's result.

    Attributes
    ----------
    vertices : (N, 3) float32
        The skull with the hair on it (read-only): the Face's vertices.
    displacement : (N, 3) float32
        The hair per vertex (vertices − skull; zeros off the scalp and for ``hair="none"``).
    mode : str
        The mode that made it (:data:`HAIR_MODES`).
    figures : mapping
        The fit report's ``"hair"`` entry: ``mode``, ``max_fraction`` (the bound), ``moved``
        (vertices raised by more than 0.1 % of the head height), ``mean_pct`` (their mean
        offset) and ``max_pct`` (the largest), in % of the skull's head height, ``seconds``
        and ``cpu_seconds`` (the process's CPU time while the stage ran).
    """

    vertices: NDArray[np.float32]
    displacement: NDArray[np.float32]
    mode: str
    figures: Mapping[str, Any]

    def __post_init__(self) -> None:
        self.vertices.setflags(write=False)
        self.displacement.setflags(write=False)
        object.__setattr__(self, "figures", MappingProxyType(dict(self.figures)))


def _smoothstep(x: NDArray[np.float64]) -> NDArray[np.float64]:
    t = np.clip(x, 0.0, 1.0)
    return t * t * (3.0 - 2.0 * t)


def scalp_weights(head: Head, hairline: str = "scalp") -> NDArray[np.float32]:
    """The scalp's weight per vertex of ``head`` (generic topology, y up, z towards the nose):
    1 where hair grows, 0 on the face, the ears and the neck, smooth in between.

    The hairline's height is a function of the azimuth round the head (0 in front): from
    ``brows + 0.5 × (head top − brows)`` above the forehead (``hairline="scalp"``; with
    ``"forehead"`` from the brows' top, the highest vertex of the brows' feature lines: module
    docstring, "The forehead's hair") down to the ears' tops at the sides
    and to midway between the ears' bottoms and the chin at the back, as ``a + b cos φ +
    c cos 2φ`` through those three; the weight rises over :data:`HAIRLINE_RAMP` of the head
    height above it. With :data:`NAPE_HAIR` (module docstring, "Hair down the nape") the nape
    too: behind the ears' plane (the mean depth of their tops and bottoms) the weight is also 1
    from the chin's height up, each rising over :data:`HAIRLINE_RAMP` (the larger of the two
    weights counts; a second azimuth line that low would change steeply near the neck's axis).
    Around each ear (its feature line's box, grown by 0.06 of the head height) the weight is 0,
    rising to 1 0.12 further away.
    """
    v = head.vertices.astype(np.float64)
    lm = head.landmarks
    y = v[:, 1]
    top = float(v[lm["head_top"], 1])
    chin = float(v[lm["chin"], 1])
    height = top - chin
    brow = float(np.mean([v[lm[k], 1] for k in ("brow_inner_L", "brow_inner_R",
                                                 "brow_outer_L", "brow_outer_R")]))  # fmt: skip
    ear_top = float(np.mean([v[lm[k], 1] for k in ("ear_top_L", "ear_top_R")]))
    ear_bottom = float(np.mean([v[lm[k], 1] for k in ("ear_bottom_L", "ear_bottom_R")]))
    if hairline not in HAIRLINES:
        raise InputError(f"hairline: expected one of {', '.join(HAIRLINES)}, got {hairline!r}")
    front = brow + 0.5 * (top - brow)
    if hairline == "forehead":
        brows = np.concatenate([np.asarray(head.feature_lines[k]) for k in ("brow_L", "brow_R")])
        front = float(v[brows, 1].max())
    side = ear_top
    back = 0.5 * (ear_bottom + chin)
    b = (front - back) / 2.0
    a = ((front + back) / 2.0 + side) / 2.0
    c = (front + back) / 2.0 - a
    centre = v[[lm["ear_top_L"], lm["ear_top_R"], lm["back_of_head"]]].mean(axis=0)
    phi = np.arctan2(v[:, 0] - centre[0], v[:, 2] - centre[2])
    line = a + b * np.cos(phi) + c * np.cos(2.0 * phi)
    w = _smoothstep((y - line) / (HAIRLINE_RAMP * height))
    if NAPE_HAIR:
        ear_z = ears_depth(v, lm)
        ramp = HAIRLINE_RAMP * height
        nape = _smoothstep((y - chin + ramp) / ramp)
        nape *= _smoothstep((ear_z - v[:, 2]) / ramp)
        w = np.maximum(w, nape)
    for name in ("ear_L", "ear_R"):
        ids = np.asarray(head.feature_lines[name])
        lo, hi = v[ids].min(axis=0), v[ids].max(axis=0)
        gap = np.linalg.norm(np.maximum(np.maximum(lo - v, v - hi), 0.0), axis=1)
        w *= _smoothstep((gap - EAR_GAP * height) / (EAR_RAMP * height))
    return w.astype(np.float32)


def _adjacency(triangles: NDArray[Any], n: int) -> sp.csr_matrix:
    t = np.asarray(triangles, np.int64)
    rows = np.concatenate([t[:, 0], t[:, 1], t[:, 2], t[:, 1], t[:, 2], t[:, 0]])
    cols = np.concatenate([t[:, 1], t[:, 2], t[:, 0], t[:, 0], t[:, 1], t[:, 2]])
    a = sp.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    a.data[:] = 1.0
    return a


def _skull_mask(
    vertices: NDArray[np.float64], triangles: NDArray[Any], projection: Projection, view: str,
    shape: tuple[int, int], factor: int = 1,
) -> NDArray[np.bool_]:  # fmt: skip
    """The skull's silhouette in the normalized photo of ``view`` (pixels divided by
    ``factor``, an image of ``shape``): the union of its projected triangles, holes (the eyes'
    and mouth's openings) filled. (One ``cv2.fillPoly`` call (:func:`fill_triangles`, the same
    pixels) fills by the even-odd rule, so
    overlapping triangles cancel: the triangles facing the camera and those facing away are
    drawn apart, each set then closed over the pixels of shared edges.)"""
    px = projection.normalized(view, vertices) / factor
    tri = px[np.asarray(triangles, np.int64)]
    e1, e2 = tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    facing = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0] > 0
    fixed = np.round(tri * 4.0).astype(np.int32)  # 2 bits of sub-pixel precision
    ids = np.asarray(triangles, np.int64)
    mask = np.zeros(shape, np.uint8)
    kernel = np.ones((3, 3), np.uint8)
    for side in (facing, ~facing):
        part = fill_triangles(shape, fixed[side], ids[side], 2)
        mask |= np.asarray(cv2.morphologyEx(part, cv2.MORPH_CLOSE, kernel), np.uint8)
    return fill_holes(mask).astype(bool)


def work_factor(shape: tuple[int, ...]) -> int:
    """The silhouettes are sampled every this many pixels (rows and columns): about
    :data:`WORK_SIDE` pixels high."""
    return max(1, round(shape[0] / WORK_SIDE))


def _clearance(
    mask: NDArray[np.bool_], start: NDArray[np.float64], direction: NDArray[np.float64],
    steps: int,
) -> NDArray[np.float64]:  # fmt: skip
    """Pixels from each ``start`` along its unit ``direction`` to the first sample outside
    ``mask`` (0 when the start is outside; ``steps × STEP_PX`` when it never leaves).

    The samples are taken in blocks of steps, growing, and a ray that has left is not sampled
    further: most leave within a few steps of the skull's outline, and sampling every ray all
    the way (the march's bound is half the head height) took 4 times as long. Each sample is
    the same as marching every ray to its end (the same products and sums per element)."""
    h, w = mask.shape
    n = len(start)
    first = np.full(n, steps + 1, np.int64)
    todo = np.arange(n)
    k0, block = 0, 8
    while len(todo) and k0 <= steps:
        k = np.arange(k0, min(k0 + block, steps + 1), dtype=np.float64) * STEP_PX
        s, d = start[todo], direction[todo]
        cols = np.rint(s[:, None, 0] + d[:, None, 0] * k).astype(np.int64)
        rows = np.rint(s[:, None, 1] + d[:, None, 1] * k).astype(np.int64)
        inside = (cols >= 0) & (cols < w) & (rows >= 0) & (rows < h)
        # outside the image is outside the mask: clipped indices, their samples masked out
        hit = mask[np.clip(rows, 0, h - 1), np.clip(cols, 0, w - 1)] & inside
        out = ~hit
        left = out.any(axis=1)
        first[todo[left]] = k0 + out[left].argmax(axis=1)
        todo = todo[~left]
        k0 += len(k)
        block *= 2
    d = np.where(first > steps, steps * STEP_PX, (first - 0.5) * STEP_PX)
    return np.where(first == 0, 0.0, d)


def hair_offsets(
    skull: NDArray[Any], triangles: NDArray[Any], weights: NDArray[Any],
    projection: Projection, silhouettes: Mapping[str, NDArray[np.bool_]], *,
    max_offset: float, normals: NDArray[Any] | None = None,
    smoothing_steps: int = SMOOTHING_STEPS, chin: int | None = None,
    midline: tuple[float, float, float] | None = None,
    centre: tuple[float, float] | None = None, below: float = 0.0,
    front_share: NDArray[Any] | None = None,
) -> NDArray[np.float64]:  # fmt: skip
    """The hair's thickness (N,) in model units along the skull's ``normals`` (default its
    vertex normals) at every vertex with a scalp weight > 0 (module docstring), before the
    weight is applied, bounded by ``max_offset``; 0 elsewhere.

    ``silhouettes[view]`` is the photo's foreground mask in the normalized photo of ``view``
    (what ``projection.normalized`` maps to); with ``chin`` (a vertex), only its rows above
    that vertex's row and ``below`` model units under it count (further down a profile's
    silhouette holds the shoulders and clothing, which a ray from the nape would reach).

    With ``midline = (x, half_width, height)`` (model units: the head's middle column, the
    skull's half width and its head height), a profile's thickness beyond the front's at the
    same vertex by more than :data:`PROTRUSION_SLACK` × ``height`` is taken as a mass on the
    back's middle: it counts fully on the midline, fading to nothing
    :data:`PROTRUSION_HALF_WIDTH` × ``half_width`` off it (a ponytail or a bun is narrow; three
    silhouettes cannot tell it from hair round the head, and carried round it came out as a
    rounded mass at ±45°).

    With ``centre = (x, z)`` (model units: the head's midline and the ears' plane) and
    :data:`ROUND_HULL_EXPONENT`, the thickness is also bounded by the rounded hull
    (:func:`_round_hull`).

    ``below`` (model units): the silhouettes' rows count down to that far below ``chin``'s
    (:func:`_work_masks`); below the chin the front counts only the fitted neck's pixels.

    ``front_share`` (N,) in [0, 1] scales the front view's share of each vertex's mean (None:
    1 everywhere): :func:`grow_hair` gives it the scalp's weight, so that below the scalp's
    hairline only the profiles measure the hair in front of the forehead.
    """
    v = np.asarray(skull, np.float64)
    n_all = vertex_normals(v, triangles) if normals is None else np.asarray(normals, np.float64)
    n_all = np.asarray(n_all, np.float64)
    w = np.asarray(weights, np.float64)
    ids = np.flatnonzero(w > 0)
    out = np.zeros(len(v), np.float64)
    if not len(ids) or max_offset <= 0:
        return out
    s = projection.scale
    factor = work_factor(silhouettes["front"].shape)
    steps = max(1, int(np.ceil(max_offset * s / factor / STEP_PX)))
    p, nrm = v[ids], n_all[ids]
    num = np.zeros(len(ids))
    den = np.zeros(len(ids))
    per_view: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}

    hull = np.full(len(ids), np.inf)
    masks = _work_masks(silhouettes, projection, v, chin, factor, below)
    for view in PHOTO_VIEWS:
        mask = masks[view]
        start = projection.normalized(view, p) / factor
        # the projected normal's image direction, pixels per model unit of offset
        if view == "front":
            d = np.stack([nrm[:, 0], -nrm[:, 1]], axis=1) * s
        elif view == "left":
            d = np.stack([-nrm[:, 2], -nrm[:, 1]], axis=1) * s
        else:
            d = np.stack([nrm[:, 2], -nrm[:, 1]], axis=1) * s
        speed = np.linalg.norm(d, axis=1)
        seen = speed > 0.05 * s
        unit = d / np.where(seen, speed, 1.0)[:, None]
        skull_mask = _skull_mask(v, triangles, projection, view, mask.shape, factor)
        if view == "front" and chin is not None and below > 0 and FRONT_NECK_ONLY:
            # below the chin the front shows the neck and the shoulders beside it (the hair
            # hanging behind the neck hides behind it): there only the fitted neck's pixels
            # count, so the front neither grows nor bounds hair (module docstring, "Ponytails
            # behind the neck")
            row = int(np.ceil(projection.normalized(view, v[chin])[0, 1] / factor))
            mask = mask.copy()
            mask[max(row, 0) :] &= skull_mask[max(row, 0) :]
        d_photo = _clearance(mask, start, unit, steps) * factor
        d_skull = _clearance(skull_mask, start, unit, steps) * factor
        thick = np.maximum(d_photo - d_skull, 0.0) / s
        share = (speed / s) ** 2 * seen
        if view == "front" and front_share is not None:
            share = share * np.asarray(front_share, np.float64)[ids]
        per_view[view] = (thick, share)
        num += share * thick
        den += share
        hull = np.where(seen, np.minimum(hull, d_photo / np.where(seen, speed, 1.0)), hull)
    if midline is not None:
        num, den = _trim_protrusion(per_view, p[:, 0], midline)
    t = np.where(den > 0, num / np.where(den > 0, den, 1.0), 0.0)
    t = np.minimum(t, np.minimum(hull, max_offset))
    if centre is not None and ROUND_HULL_EXPONENT is not None:
        grown = np.flatnonzero(t > 0)
        if len(grown):
            reach = int(np.ceil(t[grown].max() * s / factor / ROUND_HULL_STEP_PX))
            bound = _round_hull(p[grown], nrm[grown], projection, masks, factor, centre, reach)
            hull[grown] = np.minimum(hull[grown], bound)
            t[grown] = np.minimum(t[grown], bound)
    out[ids] = t
    if smoothing_steps > 0:
        out = _smoothed(out, triangles, ids, smoothing_steps)
        out[ids] = np.minimum(out[ids], hull)
    return np.clip(out, 0.0, max_offset)


def _work_masks(
    silhouettes: Mapping[str, NDArray[np.bool_]], projection: Projection,
    v: NDArray[np.float64], chin: int | None, factor: int, below: float = 0.0,
) -> dict[str, NDArray[np.bool_]]:  # fmt: skip
    """The silhouettes sampled every ``factor`` pixels, without the rows more than ``below``
    (model units) below ``chin``'s."""
    masks: dict[str, NDArray[np.bool_]] = {}
    for view in PHOTO_VIEWS:
        mask = np.array(np.asarray(silhouettes[view], bool)[::factor, ::factor])
        if chin is not None:
            cut = v[chin] - np.array([0.0, below, 0.0])
            last = int(np.ceil(projection.normalized(view, cut)[0, 1] / factor))
            mask[max(last, 0) :] = False
        masks[view] = mask
    return masks


def _smoothed(
    values: NDArray[np.float64], triangles: NDArray[Any], ids: NDArray[np.int64], steps: int
) -> NDArray[np.float64]:
    """``values`` (N,) after ``steps`` Laplacian steps on the vertices ``ids`` (each moves half
    way to the mean of its neighbours among them); the others as they are."""
    n = len(values)
    adj = _adjacency(triangles, n)
    on = np.zeros(n)
    on[ids] = 1.0
    adj = adj.multiply(on[None, :]).tocsr()  # average over the set's neighbours only
    deg = np.asarray(adj.sum(axis=1)).ravel()
    out = np.asarray(values, np.float64)
    for _ in range(steps):
        mean = adj @ out / np.where(deg > 0, deg, 1.0)
        out = np.where((on > 0) & (deg > 0), 0.5 * out + 0.5 * mean, out)
    return out


def skull_trim(
    skull: NDArray[Any], triangles: NDArray[Any], weights: NDArray[Any],
    projection: Projection, silhouettes: Mapping[str, NDArray[np.bool_]], *,
    normals: NDArray[Any], centre: tuple[float, float], chin: int, max_trim: float,
    smoothing_steps: int = TRIM_SMOOTHING_STEPS,
) -> NDArray[np.float64]:  # fmt: skip
    """How far (N,) model units each scalp vertex behind the ears' plane and above the chin
    moves in along ``normals`` to lie in the rounded hull (:func:`_round_hull`: ``centre`` =
    (the midline's x, the ears' plane's z)), bounded by ``max_trim``, times the horizontal
    share of the normal (``1 − n_y²``), smoothed over those vertices and multiplied by the
    scalp ``weights``; 0 elsewhere and without
    :data:`ROUND_HULL_EXPONENT` (module docstring, "The back's section at ±45°")."""
    v = np.asarray(skull, np.float64)
    w = np.asarray(weights, np.float64)
    out = np.zeros(len(v))
    if ROUND_HULL_EXPONENT is None or max_trim <= 0:
        return out
    ids = np.flatnonzero((w > 0) & (v[:, 2] < centre[1]) & (v[:, 1] > v[chin, 1]))
    if not len(ids):
        return out
    factor = work_factor(silhouettes["front"].shape)
    masks = _work_masks(silhouettes, projection, v, chin, factor)
    steps = max(1, int(np.ceil(max_trim * projection.scale / factor / TRIM_STEP_PX)))
    nrm = np.asarray(normals, np.float64)[ids]
    inset = _hull_inset(v[ids], nrm, projection, masks, factor, centre, steps)
    # the hull is a stack of horizontal slices: a normal towards the head top or the neck leaves
    # its slice, whose test then says little (the apex's slices shrink to nothing)
    out[ids] = np.minimum(inset, max_trim) * (1.0 - nrm[:, 1] ** 2)
    if smoothing_steps > 0:  # smoothed outwards: every vertex still moves in to the hull
        out = np.maximum(out, _smoothed(out, triangles, ids, smoothing_steps))
    return np.clip(out * w, 0.0, max_trim)


def _extents(mask: NDArray[np.bool_]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Per row of ``mask``: its first and last foreground column (NaN on empty rows)."""
    on = mask.any(axis=1)
    first = np.argmax(mask, axis=1).astype(np.float64)
    last = (mask.shape[1] - 1 - np.argmax(mask[:, ::-1], axis=1)).astype(np.float64)
    first[~on] = np.nan
    last[~on] = np.nan
    return first, last


def _hull_within(
    flat: NDArray[np.float64], projection: Projection, masks: Mapping[str, NDArray[np.bool_]],
    factor: int, centre: tuple[float, float],
) -> NDArray[np.bool_]:  # fmt: skip
    """Whether each point of ``flat`` (n, 3) lies in the rounded hull (:func:`_round_hull`)."""
    x0, z0 = centre
    expo = 2.0 if ROUND_HULL_EXPONENT is None else float(ROUND_HULL_EXPONENT)
    ref = np.array([[x0, 0.0, z0]])
    ratio_sum = np.zeros(len(flat))
    for view in PHOTO_VIEWS:
        mask = masks[view]
        first, last = _extents(mask)
        px = projection.normalized(view, flat) / factor
        c0 = projection.normalized(view, ref)[0, 0] / factor
        rows = np.rint(px[:, 1]).astype(np.int64)
        ok = (rows >= 0) & (rows < mask.shape[0])
        r = np.clip(rows, 0, mask.shape[0] - 1)
        col = px[:, 0]
        edge = np.where(col >= c0, last[r], first[r])
        reach = np.abs(edge - c0)
        rel = np.where(ok & (reach > 0), np.abs(col - c0) / np.where(reach > 0, reach, 1.0), np.nan)
        term = np.where(np.isfinite(rel), rel, np.inf) ** expo
        if view != "front":  # the profile of the point's side (left: +x), behind the ears
            mine = ((flat[:, 0] >= x0) == (view == "left")) & (flat[:, 2] < z0)
            term = np.where(mine, term, 0.0)
        ratio_sum += term
    out: NDArray[np.bool_] = ratio_sum <= 1.0
    return out


def _round_hull(
    p: NDArray[np.float64], nrm: NDArray[np.float64], projection: Projection,
    masks: Mapping[str, NDArray[np.bool_]], factor: int, centre: tuple[float, float],
    steps: int,
) -> NDArray[np.float64]:  # fmt: skip
    """The largest offset (model units) along each normal ``nrm`` from ``p`` (n, 3) at which the
    point still lies in the rounded hull: in its slice (its row in each view), with ``u`` its
    column in the front photo from the head's midline over the silhouette's extent on that side
    of it, and ``v`` (behind the ears' plane; 0 in front of it) its column in the profile of
    its side from that plane over the silhouette's extent towards the back, ``|u|^p + |v|^p ≤ 1``
    for :data:`ROUND_HULL_EXPONENT` p (module docstring, "Rounded hull"). Rows where a view has
    no foreground lie outside."""
    s = projection.scale
    k = np.arange(steps + 1, dtype=np.float64) * ROUND_HULL_STEP_PX * factor / s  # model units
    q = p[:, None, :] + nrm[:, None, :] * k[None, :, None]  # (n, steps + 1, 3)
    within = _hull_within(q.reshape(-1, 3), projection, masks, factor, centre)
    within = within.reshape(len(p), steps + 1)
    first_out = np.where(within.all(axis=1), steps + 1, np.argmin(within, axis=1))
    d = np.where(first_out > steps, k[-1], (first_out - 0.5) * k[1])
    return np.where(first_out == 0, 0.0, d)


def _hull_inset(
    p: NDArray[np.float64], nrm: NDArray[np.float64], projection: Projection,
    masks: Mapping[str, NDArray[np.bool_]], factor: int, centre: tuple[float, float],
    steps: int,
) -> NDArray[np.float64]:  # fmt: skip
    """How far (model units) each point ``p`` (n, 3) lies outside the rounded hull along its
    normal ``nrm``: the inward offset at which it comes within (:func:`_round_hull`'s test,
    midway between the last sample of the march outside and the first within; steps of
    :data:`TRIM_STEP_PX` working pixels), 0 for a point within, ``steps`` steps for one never
    within that far."""
    s = projection.scale
    k = np.arange(steps + 1, dtype=np.float64) * TRIM_STEP_PX * factor / s  # model units
    q = p[:, None, :] - nrm[:, None, :] * k[None, :, None]
    within = _hull_within(q.reshape(-1, 3), projection, masks, factor, centre)
    within = within.reshape(len(p), steps + 1)
    first_in = np.where(within.any(axis=1), np.argmax(within, axis=1), steps + 1)
    d = np.where(first_in > steps, k[-1], (first_in - 0.5) * k[1])
    return np.where(first_in == 0, 0.0, d)


def _trim_protrusion(
    per_view: Mapping[str, tuple[NDArray[np.float64], NDArray[np.float64]]],
    x: NDArray[np.float64], midline: tuple[float, float, float],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """The views' weighted sums (numerator, denominator) of :func:`hair_offsets` with the
    profiles' excess over the front's thickness (beyond the slack) kept near the midline only
    (:func:`hair_offsets`' ``midline``)."""
    x0, half, height = midline
    front, f_share = per_view["front"]
    front = np.where(f_share > 0, front, 0.0)  # a normal the front sees end on: no width seen
    side_num = sum(per_view[v][0] * per_view[v][1] for v in ("left", "right"))
    side_den = sum(per_view[v][1] for v in ("left", "right"))
    side = np.where(side_den > 0, side_num / np.where(side_den > 0, side_den, 1.0), 0.0)
    excess = np.maximum(side - front - PROTRUSION_SLACK * height, 0.0)
    near = _smoothstep(1.0 - np.abs(x - x0) / max(PROTRUSION_HALF_WIDTH * half, 1e-9))
    side = side - (1.0 - PROTRUSION_KEEP) * excess * (1.0 - near)
    return f_share * front + side_den * side, f_share + side_den


def _midline(
    v: NDArray[np.float64], lm: Mapping[str, int], height: float
) -> tuple[float, float, float]:
    """(the head's middle column, the skull's half width ear to ear, its head height)."""
    left, right = v[lm["ear_top_L"], 0], v[lm["ear_top_R"], 0]
    return float(v[lm["nose_tip"], 0]), float(abs(left - right) / 2), height


def grow_hair(
    skull: NDArray[Any], head: Head, projection: Projection,
    silhouettes: Mapping[str, NDArray[np.bool_]], mode: str = "hull", max_fraction: float = 1.0,
) -> Haired:  # fmt: skip
    """The hair layer over ``skull`` (the fitted mesh, ``head``'s topology and landmarks) from
    the photos' ``silhouettes`` through ``projection`` (module docstring); ``mode="none"``:
    no hair (zero displacement). ``max_fraction`` bounds the offset, a fraction of the skull's
    head height (head top to chin)."""
    t0, c0 = time.perf_counter(), time.process_time()
    v = np.asarray(skull, np.float64)
    lm = head.landmarks
    height = float(v[lm["head_top"], 1] - v[lm["chin"], 1])
    zero = np.zeros((len(v), 3), np.float32)
    figures: dict[str, Any] = {"mode": mode, "max_fraction": max_fraction}
    if mode == "none":
        figures.update(moved=0, mean_pct=0.0, max_pct=0.0, trimmed=0, trim_max_pct=0.0,
                       seconds=0.0, cpu_seconds=0.0)  # fmt: skip
        return Haired(v.astype(np.float32), zero, mode, figures)
    weights = scalp_weights(head, "forehead" if FOREHEAD_HAIR else "scalp")
    # below the scalp's hairline the front photo's rim (the temples') is no measure of the hair
    # in front of the forehead: the profiles' alone count there
    front_share = scalp_weights(head, "scalp") if FOREHEAD_HAIR else None
    normals = np.asarray(vertex_normals(v, head.triangles), np.float64)
    centre = (float(v[lm["nose_tip"], 0]), ears_depth(v, lm))
    trim = skull_trim(v, head.triangles, weights, projection, silhouettes, normals=normals,
                      centre=centre, chin=int(lm["chin"]), max_trim=TRIM_MAX * height)  # fmt: skip
    v = v - normals * trim[:, None]
    t = hair_offsets(v, head.triangles, weights, projection, silhouettes,
                     max_offset=max_fraction * height, normals=normals,
                     chin=int(lm["chin"]), midline=_midline(v, lm, height),
                     centre=centre, below=MASK_BELOW_CHIN * height,
                     front_share=front_share)  # fmt: skip
    t *= weights
    disp = (normals * t[:, None]).astype(np.float32)
    moved = t > 1e-3 * height
    trimmed = trim > 1e-3 * height
    figures.update(
        moved=int(moved.sum()),
        mean_pct=round(float(100 * t[moved].mean() / height) if moved.any() else 0.0, 3),
        max_pct=round(float(100 * t.max() / height), 3),
        trimmed=int(trimmed.sum()),
        trim_max_pct=round(float(100 * trim.max() / height), 3),
        seconds=round(time.perf_counter() - t0, 4),
        cpu_seconds=round(time.process_time() - c0, 4),
    )
    return Haired((v + disp).astype(np.float32), disp, mode, figures)
