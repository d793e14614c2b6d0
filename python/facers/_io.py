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

from .errors import FacersIOError

__all__ = ["atomic_outputs", "output_path"]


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
