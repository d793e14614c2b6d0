"""The generator of facers' generic head: a neutral adult human head in the paper's frame (SPEC §0).

``python -m facers.headgen`` rewrites the packaged asset (``facers/data/generic_head.obj`` and
``generic_head.rig.json``); ``tests/test_head.py`` checks that the asset is what this module makes,
so everything here is deterministic (no randomness, fixed iteration counts).

How the head is built
---------------------
1. **Skin.** A signed-distance function composed of anatomical parts (cranium, forehead, glabella,
   eye sockets and lids, nose bridge, tip, alae and nostril pits, cheekbones, cheeks, lips, chin,
   jaw, neck), all symmetric in x. The skin is a grid with the topology of a sphere: each grid
   vertex is the outermost zero of the SDF along one ray. Rows near the top are rays from a centre
   inside the skull; lower rows slide their origin down the neck axis and turn horizontal, so the
   last row is the neck's clean cut at ``NECK_CUT_Y``, closed by a flat cap. Columns are denser at
   the face than at the back of the head, rows denser between the brows and the chin.
2. **Mouth.** One grid row runs along the lip line (stomion). Its vertices between the mouth
   corners are split into an upper-lip and a lower-lip copy, so the lips are separate, and the
   slit's loop is extruded into a closed pocket behind the lips (the mouth cavity). The jaw can
   open without tearing anything.
3. **Eyes.** The lids are a shell slightly outside the eyeball, cut away inside an almond-shaped
   opening where the socket is recessed behind the eyeball; the eyeballs (spheres with a corneal
   bulge) are separate components, so the eye shows through the opening. As on people the
   opening's midline lies below the pupil (:data:`FISSURE_DROP`): the upper lid covers the top of
   the iris; the midline bends down to corners below the pupil's row, the inner one lower
   (:data:`CORNER_DROP`, FRLL's proportions).
4. **Ears.** One ear is an SDF (rounded plate, helix rim, scapha, concha, lobule) meshed with
   marching cubes, placed against the head at the subject's right and mirrored to the left.
5. **Smoothing and fit to Table 1.** A few Taubin passes round off the steps where neighbouring
   rays land on different parts (lid margins, alar creases). Then a Gaussian radial-basis
   correction moves the skin so that each of Table 1's 36 muscle ends lies on it: the vertex
   nearest an end moves onto it (ends that share a vertex move it to their mean); widths grow
   from 0.06 at the mouth to 0.13 on the forehead. Ends come in mirror pairs and every vertex is
   finally averaged with its mirror image, so the head is symmetric to float precision.
6. **Rig.** Feature lines are shortest paths on the mesh through anatomical waypoints, so their
   consecutive vertices share mesh edges (the profile steps once from the upper to the lower
   lip, 0.004 apart); a line on one side is the mirror image of the other (the triangulation is
   mirror-symmetric). Landmarks are picked from the grid and from those lines; each muscle end
   is attached to its nearest skin vertex. Jaw weights solve a Laplace equation on the skin and
   mouth pocket (1 on the front of the chin, the middle of the lower lip and the lower pocket;
   0 on the lip-line row and everything above it, behind z = −0.06 and below y = −0.78), are
   relaxed by a few smoothing passes (pinned patches would fold their neighbours when the jaw
   turns) and lifted so that values ≥ 0.9 become 1. Rotating the jaw by 10° flips no triangle;
   from about 13° the lower lip's edge near the corners starts to fold.

Measured on the result (tests/test_head.py checks these): 26 331 vertices, 52 666 triangles in 5
closed, consistently wound components (skin with its mouth pocket, two eyeballs, two ears).
Proportions follow published anthropometry (Farkas, *Anthropometry of the Head and Face*): brow
y ≈ 0.41, subnasale −0.04, menton −0.52 (middle : lower third = 0.93), head top 1.11 (vertex to
menton 1.63 face-widths); eye opening 0.224 from corner to corner against an inter-eye gap of
0.216 (between the corner landmarks, on the lid margin a grid step outside the opening: 0.206
and 0.248); mouth width 0.405 against an inter-pupil distance of 0.455; ears from y = 0.41
down to −0.065; nose tip 0.22 in front of the subnasale. The forehead is as flat and far forward
as Table 1 puts it (z ≈ 0.68 up to y = 0.75), which gives the head a high, upright forehead.

Modules
-------
:mod:`~facers.headgen.anatomy` (the signed-distance functions and the anatomical constants),
:mod:`~facers.headgen.mesh` (steps 1–5), :mod:`~facers.headgen.rig` (step 6),
:mod:`~facers.headgen.assembly` (:func:`generate` and the packaged asset).
"""

from .anatomy import (
    ALMOND_HALF_WIDTH,
    CORNER_DROP,
    CRANIUM_Z,
    EAR_FLARE,
    EAR_ROOT,
    EAR_TILT_DEG,
    EYE_CENTRE,
    EYE_RADIUS,
    FISSURE_DROP,
    FOREHEAD_C,
    FOREHEAD_POWER,
    FOREHEAD_R,
    JAW_PIVOT,
    LID_RADII,
    MOUTH_HALF_WIDTH,
    MOUTH_Y,
    NECK_CUT_Y,
    ear_sdf,
    skin_sdf,
)
from .assembly import GeneratedHead, generate, main, rig_document, write_asset
from .mesh import N_COLS, N_ROWS_HEAD, N_ROWS_NECK, SKIN_SMOOTHING, SkinGrid
from .rig import FEATURE_LINES, JAW_CORE, JAW_LIFT, JAW_RELAX, feature_lines, landmarks

__all__ = [
    "ALMOND_HALF_WIDTH",
    "CORNER_DROP",
    "CRANIUM_Z",
    "EAR_FLARE",
    "EAR_ROOT",
    "EAR_TILT_DEG",
    "EYE_CENTRE",
    "EYE_RADIUS",
    "FEATURE_LINES",
    "FISSURE_DROP",
    "FOREHEAD_C",
    "FOREHEAD_POWER",
    "FOREHEAD_R",
    "JAW_CORE",
    "JAW_LIFT",
    "JAW_PIVOT",
    "JAW_RELAX",
    "LID_RADII",
    "MOUTH_HALF_WIDTH",
    "MOUTH_Y",
    "NECK_CUT_Y",
    "N_COLS",
    "N_ROWS_HEAD",
    "N_ROWS_NECK",
    "SKIN_SMOOTHING",
    "GeneratedHead",
    "SkinGrid",
    "ear_sdf",
    "feature_lines",
    "generate",
    "landmarks",
    "main",
    "rig_document",
    "skin_sdf",
    "write_asset",
]
