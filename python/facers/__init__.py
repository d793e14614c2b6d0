"""facers: three photos of a person to a textured, animatable 3D head.

The pipeline (see ARCHITECTURE.md) follows Mei Li (2002), "A Practical Editorial System for Facial
Customization and Expression Animation"; the heavy kernels run in Rust (``facers._core``).
"""

from __future__ import annotations

from . import _core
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
from .expressions import PRESETS, Preset
from .face import Face
from .facefile import load
from .fit import Fit, FitOptions, customize
from .head import Head, load_generic, load_head
from .morph import morph, morph_sequence, morph_texture, write_morph
from .muscles import Muscle, MusclePlayer, jaw_rotate, muscle_displace, paper_muscles
from .rbf import RBF, rbf_eval, rbf_fit
from .render import VIEWS, Camera, Light, render
from .synthetic import SyntheticSubject, synthetic_subject
from .warp import triangulate, warp_piecewise_affine

__version__: str = _core.__version__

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
    "paper_muscles",
    "rbf_eval",
    "rbf_fit",
    "render",
    "synthetic_subject",
    "triangulate",
    "warp_piecewise_affine",
    "write_morph",
]
