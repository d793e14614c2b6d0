"""The table machinery of the bad-input suites (``tests/test_bad_input*.py``, issue 23).

A :class:`Case` is one bad input: a call that must raise a :class:`facers.FacersError` subclass
whose message starts with the argument (or file) it blames, and that leaves nothing in its
output folder. Tables are lists of cases, built by the generators below from a function that
makes the call with one argument replaced::

    def warp(**over):
        kw = dict(image=IMG, src_points=PTS, dst_points=PTS)
        kw.update(over)
        return facers.warp_piecewise_affine(**kw)

    CASES = [*float_array_cases("warp", "src_points", lambda v: warp(src_points=v), ("P", 2))]

(or ``warp = with_defaults(facers.warp_piecewise_affine, image=IMG, ...)``) and run by one
parametrized test per suite file with :func:`check`. A suite for the CLI, the
fit or the ``.face`` loader adds its own file and table; a case's ``call`` receives a fresh
folder (``workdir``) for its inputs and outputs: anything it leaves in ``workdir / "out"`` fails
the case (a failed command leaves no partial output).
"""

from __future__ import annotations

import re
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from facers import errors

__all__ = [
    "HUGE_ROWS",
    "Case",
    "Named",
    "check",
    "float_array_cases",
    "image_cases",
    "index_array_cases",
    "number_cases",
    "one",
    "with_defaults",
]

#: Rows of a zero-cost broadcast view whose C-contiguous copy no machine can allocate (24 TB of
#: float64 at 3 columns): the conversion must fail at once with a SizeError naming the argument.
HUGE_ROWS = 10**12


@dataclass(frozen=True)
class Case:
    """One bad input.

    Attributes
    ----------
    id : str
        ``"<api>-<argument>-<what is wrong>"``, the pytest id.
    call : callable
        ``call(workdir)`` makes the call (``workdir`` is an empty folder of the test's own).
    error : type
        The exception class expected: a :class:`facers.FacersError` subclass.
    arg : str
        What the message must start with: the argument's name (``"vertices"``), or the file.
    match : str
        A regular expression the rest of the message must match (``re.search``), or ``""``.
    """

    id: str
    call: Callable[[Path], object]
    error: type[errors.FacersError]
    arg: str
    match: str = ""


def check(case: Case, workdir: Path) -> None:
    """Runs ``case``: asserts the exception class (and that it is a FacersError, so that neither
    a bare numpy, OpenCV or Python error nor a Rust panic passes), that the message names the
    argument first, and that ``workdir / "out"`` holds nothing afterwards."""
    assert issubclass(case.error, errors.FacersError), case.error
    try:
        case.call(workdir)
    except errors.FacersError as exc:
        assert isinstance(exc, case.error), f"{type(exc).__name__}: {exc}"
        message = str(exc)
        assert message.startswith(f"{case.arg}:") or message.startswith(f"{case.arg} "), message
        assert not isinstance(exc, errors.InternalError), message
        if case.match:
            assert re.search(case.match, message), f"{case.match!r} not in {message!r}"
    except BaseException as exc:  # a bare error, or a Rust panic (pyo3's PanicException)
        raise AssertionError(f"{case.id}: not a FacersError: {type(exc).__name__}: {exc}") from exc
    else:
        raise AssertionError(f"{case.id}: no error raised")
    out = workdir / "out"
    left = sorted(p.name for p in out.iterdir()) if out.exists() else []
    assert left == [], f"{case.id}: left {left} in the output folder"


def with_defaults(fn: Callable[..., object], **defaults: Any) -> Callable[..., Any]:
    """``fn`` called with ``defaults`` (good arguments), any of which a case overrides:
    ``warp = with_defaults(facers.warp_piecewise_affine, image=IMG, ...)``, then
    ``warp(out_size=(0, 5))``."""

    def call(**over: Any) -> Any:
        return fn(**{**defaults, **over})

    return call


def _case(
    api: str, arg: str, what: str, call: Callable[[], object], error: Any, match: str = ""
) -> Case:
    return Case(f"{api}-{arg}-{what}", lambda _: call(), error, arg, match)


def _without(cases: list[Case], api: str, arg: str, skip: Iterable[str]) -> list[Case]:
    """``cases`` but those whose last id part is in ``skip`` (a value the API accepts, such as
    ``None`` for an optional argument)."""
    dropped = {f"{api}-{arg}-{what}" for what in skip}
    return [c for c in cases if c.id not in dropped]


@dataclass(frozen=True)
class Named:
    """A bad value with the label its case's id shows (for values whose repr is long)."""

    label: str
    value: Any


def _shape(rows: int, shape: tuple[int | str, ...]) -> tuple[int, ...]:
    """A concrete shape for ``shape`` (letters become ``rows``)."""
    return tuple(rows if isinstance(d, str) else d for d in shape)


def _wrong_shapes(shape: tuple[int | str, ...]) -> Iterator[tuple[str, tuple[int, ...]]]:
    """Shapes that contradict ``shape``: another number of dimensions, another fixed extent."""
    good = _shape(4, shape)
    yield "one more axis", (*good, 2)
    if len(good) > 1:
        yield "one axis less", good[:-1]
    else:
        yield "a scalar", ()
    for i, d in enumerate(shape):
        if not isinstance(d, str):
            wrong = list(good)
            wrong[i] = d + 1
            yield f"axis {i} of {d + 1}", tuple(wrong)


def float_array_cases(
    api: str,
    arg: str,
    call: Callable[[Any], object],
    shape: tuple[int | str, ...],
    *,
    rows: int = 4,
    empty: bool = True,
    huge: bool = True,
    skip: Iterable[str] = (),
) -> list[Case]:
    """The bad values of a float array argument of ``shape`` (ints fixed, letters free):
    non-numeric dtypes, unreadable objects, wrong shapes, an empty array, NaN and ±inf, and a
    broadcast view too large to copy. ``call(value)`` passes ``value`` as ``arg``. ``rows`` is a
    good length for the free axes (for arguments tied to another's length); ``empty=False``
    where an empty array is allowed; ``huge=False`` where the argument is never copied whole;
    ``skip`` drops cases by their last id part (a shape the API reads another way)."""
    good = np.ones(_shape(rows, shape))
    out = [
        _case(api, arg, "complex", lambda: call(good.astype(complex)), errors.DTypeError),
        _case(api, arg, "strings", lambda: call(good.astype(str)), errors.DTypeError),
        _case(api, arg, "None", lambda: call(None), errors.DTypeError),
        _case(api, arg, "dict", lambda: call({"a": 1}), errors.DTypeError),
        _case(api, arg, "ragged", lambda: call([[1.0, 2.0], [3.0]]), errors.InputError),
    ]
    for what, wrong in _wrong_shapes(shape):
        out.append(_case(api, arg, what, lambda w=wrong: call(np.ones(w)), errors.ShapeError))
    if empty and any(isinstance(d, str) for d in shape):
        zero = _shape(0, shape)
        out.append(_case(api, arg, "empty", lambda: call(np.ones(zero)), errors.InputError))
    for name, value in (("nan", np.nan), ("inf", np.inf), ("-inf", -np.inf)):
        bad = good.copy()
        bad.flat[min(5, bad.size - 1)] = value
        out.append(_case(api, arg, name, lambda b=bad: call(b), errors.NonFiniteError, "finite"))
    if huge and any(isinstance(d, str) for d in shape):
        view = np.broadcast_to(0.0, _shape(HUGE_ROWS, shape))
        out.append(_case(api, arg, "huge", lambda: call(view), errors.SizeError, "out of memory"))
    return _without(out, api, arg, skip)


def index_array_cases(
    api: str,
    arg: str,
    call: Callable[[Any], object],
    good: Any,
    bound: int,
    *,
    empty: bool = True,
    fixed_rows: bool = False,
    skip: Iterable[str] = (),
) -> list[Case]:
    """The bad values of an index array argument whose good value is ``good`` (indices below
    ``bound``): non-integer dtypes, wrong shapes, an empty array (unless ``empty=False``: it is
    allowed), negative indices, indices at and far beyond the bound (some of which wrap in
    uint32), and a broadcast view too large to copy. ``fixed_rows``: the argument must have as
    many rows as ``good`` (per-triangle corners), so an empty or huge one is a shape error."""
    good = np.asarray(good, np.int64)
    shape: tuple[int | str, ...] = (
        (len(good), *good.shape[1:]) if fixed_rows else ("T", *good.shape[1:])
    )

    def with_value(v: int) -> Any:
        bad = good.copy()
        bad.flat[-1] = v
        return bad

    out = [
        _case(api, arg, "float", lambda: call(good.astype(float)), errors.DTypeError),
        _case(api, arg, "complex", lambda: call(good.astype(complex)), errors.DTypeError),
        _case(api, arg, "strings", lambda: call(good.astype(str)), errors.DTypeError),
        _case(api, arg, "None", lambda: call(None), errors.DTypeError),
        _case(api, arg, "ragged", lambda: call([[0, 1, 2], [0]]), errors.InputError),
        _case(api, arg, "negative", lambda: call(with_value(-1)), errors.IndexRangeError, "-1"),
        _case(api, arg, "at the bound", lambda: call(with_value(bound)), errors.IndexRangeError),
        _case(api, arg, "2^32", lambda: call(with_value(2**32)), errors.IndexRangeError),
        _case(api, arg, "2^63-1", lambda: call(with_value(2**63 - 1)), errors.IndexRangeError),
        _case(
            api,
            arg,
            "uint32 at the bound",
            lambda: call(with_value(bound).astype(np.uint32)),
            errors.IndexRangeError,
        ),
        _case(
            api,
            arg,
            "uint64 2^63",
            lambda: call(good.astype(np.uint64) + np.uint64(2**63)),
            errors.IndexRangeError,
        ),
    ]
    for what, wrong in _wrong_shapes(shape):
        out.append(
            _case(api, arg, what, lambda w=wrong: call(np.zeros(w, np.int64)), errors.ShapeError)
        )
    zero = np.zeros((0, *good.shape[1:]), np.int64)
    if fixed_rows:
        out.append(_case(api, arg, "empty", lambda: call(zero), errors.ShapeError))
    elif empty:
        out.append(_case(api, arg, "empty", lambda: call(zero), errors.InputError))
    if not fixed_rows:
        view = np.broadcast_to(np.int64(0), (HUGE_ROWS, *good.shape[1:]))
        out.append(_case(api, arg, "huge", lambda: call(view), errors.SizeError, "out of memory"))
    return _without(out, api, arg, skip)


def image_cases(
    api: str,
    arg: str,
    call: Callable[[Any], object],
    *,
    channels: Iterable[int] = (1, 2, 3, 4),
    skip: Iterable[str] = (),
) -> list[Case]:
    """The bad values of a uint8 image argument: other dtypes, wrong dimensions or channel
    counts, and empty images."""
    allowed = set(channels)
    bad_channels = next(c for c in (5, 7, 2, 1) if c not in allowed)
    out = [
        _case(api, arg, "float", lambda: call(np.ones((8, 8, 3))), errors.DTypeError),
        _case(api, arg, "int16", lambda: call(np.ones((8, 8, 3), np.int16)), errors.DTypeError),
        _case(api, arg, "None", lambda: call(None), errors.DTypeError),
        _case(api, arg, "1-D", lambda: call(np.ones(8, np.uint8)), errors.ShapeError),
        _case(api, arg, "4-D", lambda: call(np.ones((2, 8, 8, 3), np.uint8)), errors.ShapeError),
        _case(
            api,
            arg,
            f"{bad_channels} channels",
            lambda: call(np.ones((8, 8, bad_channels), np.uint8)),
            errors.ShapeError,
        ),
        _case(api, arg, "no rows", lambda: call(np.ones((0, 8, 3), np.uint8)), errors.InputError),
        _case(api, arg, "no columns", lambda: call(np.ones((8, 0), np.uint8)), errors.InputError),
    ]
    return _without(out, api, arg, skip)


def number_cases(
    api: str,
    arg: str,
    call: Callable[[Any], object],
    bad: Iterable[Any],
    *,
    error: type[errors.FacersError] = errors.InputError,
    common: bool = True,
) -> list[Case]:
    """The bad values of a number (or other scalar-like) argument: ``bad`` (out of its domain;
    :class:`Named` items get their label as id) and, with ``common``, NaN, ±inf, a string, None
    and a list."""
    values = list(bad)
    if common:
        values += [float("nan"), float("inf"), float("-inf"), "one", None, [1.0, 2.0]]
    out = []
    for v in values:
        label, value = (v.label, v.value) if isinstance(v, Named) else (repr(v), v)
        out.append(_case(api, arg, label, lambda x=value: call(x), error))
    return out


def one(
    api: str,
    arg: str,
    what: str,
    call: Callable[[], object],
    error: type[errors.FacersError],
    match: str = "",
) -> Case:
    """A single case."""
    return _case(api, arg, what, call, error, match)
