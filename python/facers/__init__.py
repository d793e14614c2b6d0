"""facers: three photos of a person to a textured, animatable 3D head.

The pipeline (see ARCHITECTURE.md) follows Mei Li (2002), "A Practical Editorial System for Facial
Customization and Expression Animation"; the heavy kernels run in Rust (``facers._core``).

The public names below are imported on first use (``facers.Fit`` imports the fit, and what it
needs, when it is first named), so ``import facers`` and a command that needs only part of the
package (``facers fit``) do not import all of it.
"""

from __future__ import annotations

import sys
import types
from typing import TYPE_CHECKING, Any

from . import _core
from ._lazy import lazy_names
from .errors import (
    DTypeError,
    FacersError,
    FacersIOError,
    IndexRangeError,
    InputError,
    InternalError,
    NonFiniteError,
    RigError,
    ShapeError,
    SizeError,
)

if TYPE_CHECKING:
    from .expressions import PRESETS, Preset
    from .face import Face
    from .facefile import load
    from .fit import Fit, FitOptions, customize
    from .head import Head, load_generic, load_head
    from .morph import morph, morph_sequence, morph_texture, write_morph
    from .muscles import Muscle, MusclePlayer, jaw_rotate, muscle_displace, paper_muscles
    from .rbf import RBF, rbf_eval, rbf_fit
    from .render import VIEWS, Camera, Light, neck_fade, render, render_arguments
    from .synthetic import SyntheticSubject, synthetic_subject
    from .warp import triangulate, warp_piecewise_affine

__version__: str = _core.__version__

#: Each public name's module (imported on first use of the name).
_LAZY: dict[str, str] = {
    **dict.fromkeys(("PRESETS", "Preset"), "expressions"),
    "Face": "face",
    "load": "facefile",
    **dict.fromkeys(("Fit", "FitOptions", "customize"), "fit"),
    **dict.fromkeys(("Head", "load_generic", "load_head"), "head"),
    **dict.fromkeys(("morph", "morph_sequence", "morph_texture", "write_morph"), "morph"),
    **dict.fromkeys(
        ("Muscle", "MusclePlayer", "jaw_rotate", "muscle_displace", "paper_muscles"), "muscles"
    ),
    **dict.fromkeys(("RBF", "rbf_eval", "rbf_fit"), "rbf"),
    **dict.fromkeys(
        ("VIEWS", "Camera", "Light", "neck_fade", "render", "render_arguments"), "render"
    ),
    **dict.fromkeys(("SyntheticSubject", "synthetic_subject"), "synthetic"),
    **dict.fromkeys(("triangulate", "warp_piecewise_affine"), "warp"),
}


__getattr__, __dir__ = lazy_names(__name__, _LAZY)


#: Submodules behind the public function of the same name (``facers.render`` is the function).
_SHADOWED = frozenset(("morph", "render"))


class _Package(types.ModuleType):
    """The package's module: the import system sets a submodule as an attribute of its package
    when it first imports it; :data:`_SHADOWED` ones are not set (the function is found)."""

    def __setattr__(self, name: str, value: Any) -> None:
        if name in _SHADOWED and isinstance(value, types.ModuleType):
            return
        super().__setattr__(name, value)


sys.modules[__name__].__class__ = _Package

__all__ = [
    "PRESETS",
    "RBF",
    "VIEWS",
    "Camera",
    "DTypeError",
    "Face",
    "FacersError",
    "FacersIOError",
    "Fit",
    "FitOptions",
    "Head",
    "IndexRangeError",
    "InputError",
    "InternalError",
    "Light",
    "Muscle",
    "MusclePlayer",
    "NonFiniteError",
    "Preset",
    "RigError",
    "ShapeError",
    "SizeError",
    "SyntheticSubject",
    "__version__",
    "customize",
    "jaw_rotate",
    "load",
    "load_generic",
    "load_head",
    "morph",
    "morph_sequence",
    "morph_texture",
    "muscle_displace",
    "neck_fade",
    "paper_muscles",
    "rbf_eval",
    "rbf_fit",
    "render",
    "render_arguments",
    "synthetic_subject",
    "triangulate",
    "warp_piecewise_affine",
    "write_morph",
]
