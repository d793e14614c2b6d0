"""The texture of a fitted face (SPEC §2, and beyond it).

:func:`apply_texture` is the stage. The default method builds the texture in a layout fixed
for the head's topology, each texel from the photo that sees it best (:mod:`.compose`, which
lists its steps' modules: :mod:`.atlas`, :mod:`.raster`, :mod:`.views`, :mod:`.skin`,
:mod:`.selection`, :mod:`.blend`, :mod:`.fill`); ``method="mosaic"`` builds the paper's
eye-corner mosaic (:mod:`.mosaic`). :mod:`.delight` divides the photos' light out when their
shading disagrees and gives each photo's camera and light; :mod:`.measure` says how faithful
a texture is.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names
from .apply import METHODS, apply_texture
from .atlas import Atlas, atlas_for, make_atlas
from .delight import (
    PhotoLight,
    delit_photos,
    estimate_lights,
    photo_camera,
    photo_light,
    shading_errors,
    shading_image,
)
from .measure import atlas_seam_floor, atlas_seam_ratios, faithfulness

if TYPE_CHECKING:
    from .mosaic import (
        JOIN_RAMP,
        MAX_UV_SPAN,
        SIDE_WARPS,
        Mosaic,
        apply_mosaic,
        build_mosaic,
        face_rows,
        pchip,
        seam_ratios,
        texture_face,
    )

# the paper's mosaic on first use (the default atlas path does not import it)
__getattr__, __dir__ = lazy_names(__name__, dict.fromkeys(
    ("JOIN_RAMP", "MAX_UV_SPAN", "SIDE_WARPS", "Mosaic", "apply_mosaic", "build_mosaic",
     "face_rows", "pchip", "seam_ratios", "texture_face"), "mosaic"))  # fmt: skip

__all__ = [
    "JOIN_RAMP",
    "MAX_UV_SPAN",
    "METHODS",
    "SIDE_WARPS",
    "Atlas",
    "Mosaic",
    "PhotoLight",
    "apply_mosaic",
    "apply_texture",
    "atlas_for",
    "atlas_seam_floor",
    "atlas_seam_ratios",
    "build_mosaic",
    "delit_photos",
    "estimate_lights",
    "face_rows",
    "faithfulness",
    "make_atlas",
    "pchip",
    "photo_camera",
    "photo_light",
    "seam_ratios",
    "shading_errors",
    "shading_image",
    "texture_face",
]
