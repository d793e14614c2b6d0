"""Writing files safely: a failed command leaves no partial output.

Every writer in facers goes through :func:`atomic_outputs`: it hands out temporary paths beside
the targets and renames them into place only when the whole write succeeded.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .errors import FacersIOError

__all__ = ["atomic_outputs", "output_path", "write_image"]


def output_path(path: str | os.PathLike[str], name: str = "path") -> Path:
    """Check that ``path`` can be written: its folder exists and it is not a folder itself."""
    p = Path(path)
    if p.is_dir():
        raise FacersIOError(f"{name}: {p} is a directory, expected a file path")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise FacersIOError(f"{name}: cannot write {p}: folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise FacersIOError(f"{name}: cannot write {p}: folder {parent} is not writable")
    return p


def _read_umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


# Read once at import: os.umask can only be read by setting it, which is not thread-safe.
_UMASK = _read_umask()


@contextlib.contextmanager
def atomic_outputs(*targets: Path) -> Iterator[list[Path]]:
    """Yield one temporary path per target (same folder, same suffix); rename them all onto the
    targets if the block succeeds, delete them if it raises."""
    temps: list[Path] = []
    try:
        for target in targets:
            fd, name = tempfile.mkstemp(
                prefix=f".{target.name}.", suffix=f".tmp{target.suffix}", dir=target.parent
            )
            os.close(fd)
            # mkstemp makes the file 0600; give it the permissions a plain open() would.
            os.chmod(name, 0o666 & ~_UMASK)
            temps.append(Path(name))
        yield temps
        for tmp, target in zip(temps, targets, strict=True):
            os.replace(tmp, target)
    except FacersIOError:
        raise
    except OSError as exc:
        raise FacersIOError(f"cannot write {', '.join(map(str, targets))}: {exc}") from exc
    finally:
        for tmp in temps:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def write_image(path: str | os.PathLike[str], image: Any, name: str = "path") -> Path:
    """Write an RGB uint8 image as PNG or JPEG (by suffix), atomically."""
    import cv2
    import numpy as np

    target = output_path(path, name)
    ext = target.suffix.lower()
    if ext not in (".png", ".jpg", ".jpeg"):
        raise FacersIOError(f"{name}: unknown image format {ext!r} in {target} (use .png or .jpg)")
    arr = np.ascontiguousarray(image)
    bgr = cv2.cvtColor(arr, cv2.COLOR_RGB2BGR) if arr.ndim == 3 and arr.shape[2] == 3 else arr
    ok, data = cv2.imencode(ext, bgr)
    if not ok:
        raise FacersIOError(f"{name}: cannot encode {target}")
    with atomic_outputs(target) as (tmp,):
        tmp.write_bytes(data.tobytes())
    return target
