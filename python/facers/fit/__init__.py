"""The fit: three photos to a customized head (SPEC §1), as a pipeline of explicit stages.

Each stage is a module and a pure function from the previous stage's typed, frozen result to
its own (ARCHITECTURE.md follows one photo through them)::

    photos       load_photos      → Photos       the photos, read, checked, segmented (cached)
    orientation  orient           → Oriented     what each photo shows against its view:
                                                 refused (OrientationError) or rearranged
    keypoints    find_keypoints   → Detected     keypoints per view (a pluggable detector),
                                                 reconciled, the profiles' tops as the front's
    normalize    normalize        → Normalized   §1.1: one head height, one eye row
    pose         pose             → Posed        the head pitched to the profiles' pose
    align        align            → Aligned      eq. 1 and the global alignment (§1.3.2)
    constraints  constrain        → Constrained  keypoint, ear and snake rows (ConstraintSet)
    deformation  deform_mesh      → Deformed     eq. 2–3, with silhouettes matched pass by pass
    texture      texture_face     → Textured     the texture mosaic (SPEC §2)

:func:`customize` runs them all; :class:`Fit` keeps each stage's result and, after an edit (a
keypoint, an option), re-runs only what the edit invalidates; :func:`fit_of_face` makes one of a
fitted (loaded) face's own photos, and :func:`residuals` measures a fitted face against its
photos, line by line. :class:`FitOptions` holds every
option, one frozen dataclass per stage (:mod:`facers.fit.options`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names

if TYPE_CHECKING:
    from .constraints import ConstraintSet
    from .graph import STAGES, Fit, customize
    from .heuristic import HeuristicDetector
    from .keypoints import KeypointDetector, Keypoints, OrientationWarning
    from .options import (
        ConstraintOptions,
        DeformOptions,
        FitOptions,
        KeypointOptions,
        NormalizeOptions,
        PoseOptions,
        TextureOptions,
    )
    from .orientation import Orientation, OrientationError, PhotoView, examine_photo
    from .photos import Photo, Photos
    from .recorded import RecordedDetector, fit_of_face
    from .report import Residual, residuals

#: Each public name's module, imported on first use (as :mod:`facers`' names).
_LAZY: dict[str, str] = {
    "ConstraintSet": "constraints",
    **dict.fromkeys(("STAGES", "Fit", "customize"), "graph"),
    "HeuristicDetector": "heuristic",
    **dict.fromkeys(("KeypointDetector", "Keypoints", "OrientationWarning"), "keypoints"),
    **dict.fromkeys(
        (
            "ConstraintOptions",
            "DeformOptions",
            "FitOptions",
            "KeypointOptions",
            "NormalizeOptions",
            "PoseOptions",
            "TextureOptions",
        ),
        "options",
    ),
    **dict.fromkeys(
        ("Orientation", "OrientationError", "PhotoView", "examine_photo"), "orientation"
    ),
    **dict.fromkeys(("Photo", "Photos"), "photos"),
    **dict.fromkeys(("RecordedDetector", "fit_of_face"), "recorded"),
    **dict.fromkeys(("Residual", "residuals"), "report"),
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY)


__all__ = [
    "STAGES",
    "ConstraintOptions",
    "ConstraintSet",
    "DeformOptions",
    "Fit",
    "FitOptions",
    "HeuristicDetector",
    "KeypointDetector",
    "KeypointOptions",
    "Keypoints",
    "NormalizeOptions",
    "Orientation",
    "OrientationError",
    "OrientationWarning",
    "Photo",
    "PhotoView",
    "Photos",
    "PoseOptions",
    "RecordedDetector",
    "Residual",
    "TextureOptions",
    "customize",
    "examine_photo",
    "fit_of_face",
    "residuals",
]
