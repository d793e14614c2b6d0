"""Synthetic subjects: the generic head reshaped into a random identity, painted and photographed.

:func:`synthetic_subject` gives three orthographic "studio photos" (``front``, ``left``, ``right``;
SPEC §0: the ``left`` photo's camera stands at +x and the nose points to the image's left) of a
head whose ground truth is known exactly: the mesh (the generic head's topology, deformed), the
cameras that took the photos, the texture and texture coordinates that painted it. Tests and the
accuracy benchmark fit :func:`facers.customize` to the photos and compare with ``.mesh``.

Identity (``params``)
---------------------
Every parameter is drawn uniformly from :data:`PARAM_RANGES` (the generic head is ``0`` for the
displacements and ``1`` for the factors; units are the model's, the face is about 1 wide and the
head 2.09 tall from the neck cut to the crown, so 0.03 ≈ 5 mm on a real head). The ranges keep the
face within ordinary adult proportions (roughly ±1.5 standard deviations of Farkas' head and face
measurements for the factors):

========================  ==================  =================================================
name                      range               what it does
========================  ==================  =================================================
``face_width``            0.92 … 1.08         x scale of the whole head
``face_height``           −0.07 … 0.07        relative vertical stretch of the face between
                                              the brows and the chin (full over y = −0.5 …
                                              0.3, fading out by 0.5 and −0.7); neck follows
``nose_length``           −0.035 … 0.035      tip and columella down (+) / up, a little forward
``nose_width``            −0.12 … 0.18        relative widening of the nose and alae
``nose_projection``       −0.04 … 0.04        nose forward (+) / back
``brow_ridge``            −0.015 … 0.03       supraorbital ridges forward (+) / back
``cheekbones``            −0.015 … 0.03       zygomatic prominences outward and forward
``jaw_width``             −0.04 … 0.04        jaw angles (gonion) outward (+) / inward, per side
``chin_projection``       −0.035 … 0.035      chin forward (+) / back
``chin_height``           −0.03 … 0.03        chin down (+) / up
``lip_fullness``          −0.2 … 0.3          relative vertical thickening and protrusion of
                                              the lips (about the lip line)
``ear_size``              0.9 … 1.1           scale of each ear about its root
``ear_height``            −0.035 … 0.035      ears up (+) / down
``ear_depth``             −0.025 … 0.025      ears back (+) / forward
========================  ==================  =================================================

How the mesh is deformed. Each local parameter moves its region by ``amount · w(p)`` with
``w`` a Wendland C² bump (``(1 − r)⁴ (4r + 1)``, ``r`` an ellipsoidal distance from the region's
centre, zero beyond ``r = 1``), placed from the generic head's anatomy and mirrored for paired
regions, so the head stays exactly symmetric and every displacement is C² and local. All local
displacements are evaluated on the generic positions and summed; then the face-height stretch
(a smooth monotone map of y) and the width scale follow. For the ranges above the displacement
field's Jacobian has a spectral norm below 0.55 (measured at the corners of the parameter box;
``tests/test_synthetic.py`` checks < 0.75), so
``p ↦ p + d(p)`` is injective on all of space: no triangle flips, and separate parts (eyeballs,
ears, lips a hair apart) cannot come to intersect.

Appearance (``appearance``)
---------------------------
A procedural texture atlas (1280 × 2048 RGB): rows 0–1023 are a cylindrical projection of the
skin around the y axis (column ∝ azimuth atan2(x, z) over −π − δ … π + δ, row ∝ y from the crown
to the neck cut), so per-corner coordinates can unwrap the seam at the back of the head and the
poles; the band below holds islands for the two eyeballs (sclera, iris, pupil; orthographic
projection along +z about the eye centre), the ears (projection along x) and the eye sockets
(the skin inside the lid opening, which shows in its corners beyond the eyeball: painted as the
eye's white with a pink caruncle inwards, so the visible fissure runs from corner to corner).
Brows, lips, lash lines, cheeks and the hairline are painted from the generic head's feature
lines and landmarks projected into the atlas, so they sit on the right geometry, and move with
it. Per seed: skin tone (light to dark), hair, brow, iris and lip colours, hairline height,
low-frequency blotches and fine noise. Each view gets its own exposure (0.92 … 1.08) and white
balance (0.975 … 1.025 per channel), the product clipped to per-channel gains in 0.9 … 1.1 and
applied to the whole photo (background included), to exercise seam blending. Lighting is a
studio set-up (mostly ambient, a soft key light from the camera's upper left).

Notes for fitting. Hair is only painted on the scalp (a short cut), never modelled: silhouettes
are the skull's. The rig's feature lines are shortest paths on the mesh grid and zigzag by about
a grid step (≈ 0.01); the painted brows, lips and lash lines follow smooth least-squares fits of
them (brows centred on the brow line, lips filling the mouth contour, lash lines on the edge of
the lid opening), so image contours lie within about a grid step of the lines' projections.
The three cameras share one scale (pixels per model unit), chosen so the largest of the three
projected extents fills the photo less a 6 % margin; each view is centred on its own box, so
the head spans the same rows in every photo.

Everything depends only on ``seed`` (NumPy's PCG64 streams), so the same seed gives the same
subject, bit for bit.

Modules
-------
:mod:`~facers.synthetic.identity` (the shape parameters and :func:`deform`),
:mod:`~facers.synthetic.appearance` (colours and gains), :mod:`~facers.synthetic.atlas` (the
texture atlas's layout), :mod:`~facers.synthetic.paint` (painting it),
:mod:`~facers.synthetic.studio` (views, backdrop, light, cameras),
:mod:`~facers.synthetic.subject` (:class:`SyntheticSubject`, :func:`synthetic_subject`).
"""

from .appearance import _sample_appearance as _sample_appearance
from .atlas import CYL_H as CYL_H
from .atlas import CYL_Y_BOTTOM as CYL_Y_BOTTOM
from .atlas import CYL_Y_TOP as CYL_Y_TOP
from .atlas import EAR_ISLAND as EAR_ISLAND
from .atlas import EYE_ISLANDS as EYE_ISLANDS
from .atlas import IRIS_R as IRIS_R
from .atlas import PUPIL_R as PUPIL_R
from .atlas import SEAM_PAD as SEAM_PAD
from .atlas import SOCKET_ISLAND as SOCKET_ISLAND
from .atlas import SOCKET_SPAN as SOCKET_SPAN
from .atlas import SOCKET_X as SOCKET_X
from .atlas import SOCKET_Y as SOCKET_Y
from .atlas import TEX_H as TEX_H
from .atlas import TEX_W as TEX_W
from .identity import NEUTRAL as NEUTRAL
from .identity import PARAM_RANGES, deform
from .identity import _sample_params as _sample_params
from .studio import BACKGROUND as BACKGROUND
from .studio import GAIN_RANGE as GAIN_RANGE
from .studio import MARGIN as MARGIN
from .studio import PHOTO_VIEWS
from .studio import STUDIO_LIGHT as STUDIO_LIGHT
from .subject import SyntheticSubject, synthetic_subject

__all__ = ["PARAM_RANGES", "PHOTO_VIEWS", "SyntheticSubject", "deform", "synthetic_subject"]
