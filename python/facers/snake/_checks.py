"""The snakes' argument checks (named errors for every bad weight, count, region or end)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .._validate import as_finite
from ..errors import InputError


def _positive(value: Any, name: str) -> float:
    x = as_finite(value, name)
    if not x > 0.0:
        raise InputError(f"{name}: must be a finite number > 0, got {x}")
    return x


def _nonnegative(value: Any, name: str) -> float:
    x = as_finite(value, name)
    if not x >= 0.0:
        raise InputError(f"{name}: must be a finite number >= 0, got {x}")
    return x


def _count(value: Any, name: str, *, minimum: int) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"{name}: expected an integer, got {value!r}")
    if value < minimum:
        raise InputError(f"{name}: must be at least {minimum}, got {value}")
    return int(value)


def _as_ends(ends: Any) -> tuple[bool, bool]:
    """(start fixed, end fixed) from "fixed", "free" or a pair of them."""
    pair = (ends, ends) if isinstance(ends, str) else ends
    try:
        start, end = pair
    except (TypeError, ValueError):
        raise InputError(
            f"ends: expected 'fixed', 'free' or a pair of them, got {ends!r}"
        ) from None
    out = []
    for e in (start, end):
        if e not in ("fixed", "free"):
            raise InputError(f"ends: expected 'fixed', 'free' or a pair of them, got {ends!r}")
        out.append(e == "fixed")
    return out[0], out[1]


def _thresholds(low: Any, high: Any) -> tuple[float, float]:
    lo = _positive(low, "low")
    hi = _positive(high, "high")
    if not lo <= hi <= 1.0:
        raise InputError(f"low, high: need 0 < low <= high <= 1, got low={lo}, high={hi}")
    return lo, hi


def _as_origin(origin: Any) -> tuple[int, int]:
    try:
        col, row = (int(v) for v in origin)
    except (TypeError, ValueError):
        raise InputError(f"origin: expected (col, row) integers, got {origin!r}") from None
    return col, row


def _as_roi(roi: Any, width: int, height: int) -> tuple[int, int, int, int]:
    """Clip ``(col0, row0, col1, row1)`` to the image; at least 3 × 3 pixels must remain."""
    if roi is None:
        c0, r0, c1, r1 = 0, 0, width, height
    else:
        try:
            c0, r0, c1, r1 = (int(v) for v in roi)
        except (TypeError, ValueError):
            raise InputError(f"roi: expected (col0, row0, col1, row1), got {roi!r}") from None
        c0, c1 = max(c0, 0), min(c1, width)
        r0, r1 = max(r0, 0), min(r1, height)
    if c1 - c0 < 3 or r1 - r0 < 3:
        raise InputError(
            f"roi: the region {(c0, r0, c1, r1)} of the {width} x {height} image is smaller "
            "than 3 x 3 pixels"
        )
    return c0, r0, c1, r1
