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
    NonFiniteError,
    RigError,
    ShapeError,
)
from .head import Head, load_generic, load_head

__version__: str = _core.__version__

__all__ = [
    "DTypeError",
    "FacersError",
    "FacersIOError",
    "Head",
    "IndexRangeError",
    "InputError",
    "NonFiniteError",
    "RigError",
    "ShapeError",
    "__version__",
    "load_generic",
    "load_head",
]
