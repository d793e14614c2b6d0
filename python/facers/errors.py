"""The exceptions of facers: every error facers raises on purpose is a :class:`FacersError`.

The Rust core maps its errors onto these classes (``rust/src/py/errors.rs``), so a caller catches
the same types whichever layer found the problem. Messages name the argument and what was wrong.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "DTypeError",
    "FacersError",
    "FacersIOError",
    "IndexRangeError",
    "InputError",
    "InternalError",
    "NonFiniteError",
    "RigError",
    "ShapeError",
    "SizeError",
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


class SizeError(InputError, MemoryError):
    """An argument asks for more memory than facers allows or the machine can give: an output
    beyond a documented limit (e.g. ``render(size=20000)``, more than
    :data:`facers.render.MAX_SIDE` pixels a side), refused before anything is allocated, or an
    allocation that failed (out of memory, or the process's ``ulimit -v``).

    The message names the argument, what was to be allocated and its bytes and elements, e.g.
    ``out_size: the warped image of 40000 x 40000 pixels would need 6400000000 bytes (6.0 GiB, ...):
    more than the limit of 16384 pixels a side``. Also available as attributes:

    Attributes
    ----------
    argument : str or None
        The argument whose size asked for it.
    elements : int or None
        How many values (pixels' bytes, vertices' coordinates) were asked for.
    nbytes : int or None
        How many bytes that is.

    It is an :class:`InputError` (a ``ValueError``: the cause is an argument's size) and a
    ``MemoryError`` (code that handles memory exhaustion catches refused and failed requests
    alike). The process is unharmed: nothing was allocated, or what was is freed.
    """

    def __init__(
        self,
        message: str,
        *,
        argument: str | None = None,
        elements: int | None = None,
        nbytes: int | None = None,
    ) -> None:
        super().__init__(message)
        self.argument = argument
        self.elements = elements
        self.nbytes = nbytes

    def __reduce__(self) -> tuple[Any, ...]:
        # Keep the attributes through pickling (errors cross process boundaries in batches).
        return (_size_error, (str(self), self.argument, self.elements, self.nbytes))


def _size_error(
    message: str, argument: str | None, elements: int | None, nbytes: int | None
) -> SizeError:
    return SizeError(message, argument=argument, elements=elements, nbytes=nbytes)


class InternalError(FacersError, RuntimeError):
    """A bug in facers: a Rust kernel panicked. The bindings catch the panic so that it comes
    back as this exception (not a ``BaseException`` that escapes ``except Exception``, and never
    an abort); please report it with the message, which names the kernel."""


class FacersIOError(FacersError, OSError):
    """A file cannot be read or written, or its contents are not what facers expects."""


class RigError(InputError):
    """A head's rig (feature lines, landmarks, muscles, jaw) is malformed or does not fit
    its mesh."""
