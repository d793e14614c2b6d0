"""A synthetic subject's photos written as files, as a user's photos arrive (CLI tests)."""

from __future__ import annotations

from pathlib import Path

import cv2
import facers


def write_photos(subject: facers.SyntheticSubject, folder: Path) -> dict[str, Path]:
    """``folder/front.png``, ``left.png``, ``right.png``: view -> path."""
    out = {}
    for view in ("front", "left", "right"):
        out[view] = folder / f"{view}.png"
        cv2.imwrite(str(out[view]), cv2.cvtColor(subject.photo(view), cv2.COLOR_RGB2BGR))
    return out
