"""The exceptions of facers: every error facers raises on purpose is a :class:`FacersError`.

The Rust core maps its errors onto these classes (``rust/src/py/errors.rs``), so a caller catches
the same types whichever layer found the problem. Messages name the argument and what was wrong.
"""

from __future__ import annotations

__all__ = [
    "DTypeError",
    "FacersError",
    "FacersIOError",
    "IndexRangeError",
    "InputError",
    "NonFiniteError",
    "RigError",
    "ShapeError",
]


class FacersError(Exception):
    """Base class of all facers errors."""


class InputError(FacersError, ValueError):
    """An argument has a value facers cannot work with (σ ≤ 0, t outside [0, 1], an empty array)."""


class ShapeError(InputError):
    """An array has the wrong shape."""


class DTypeError(InputError, TypeError):
    """An array has a dtype that cannot be converted safely (complex, object, float triangles)."""


class NonFiniteError(InputError):
    """A float array holds NaN or infinity."""


class IndexRangeError(InputError, IndexError):
    """An index (a triangle corner, a vertex id) is out of range."""


class FacersIOError(FacersError, OSError):
    """A file cannot be read or written, or its contents are not what facers expects."""


class RigError(InputError):
    """A head's rig (feature lines, landmarks, muscles, jaw) is malformed or does not fit
    its mesh."""
