"""Writing files safely: a failed command leaves no partial output.

Every writer in facers goes through :func:`atomic_outputs`: it hands out temporary paths beside
the targets and renames them into place only when the whole write succeeded. A temporary
file's name carries its writer's process id (``.person.face.<pid>-<random>.tmp.face``): one
left behind by a process that was killed is removed by the next write of the same target.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from .errors import FacersIOError

__all__ = ["atomic_outputs", "output_path", "remove_stale_temps", "write_image", "write_json"]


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


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process, or not allowed to ask: assume it runs
        return True
    return True


def remove_stale_temps(target: Path) -> None:
    """Remove the temporary files of ``target`` (:func:`atomic_outputs`) whose writer is no
    longer running (a killed write); those of running writers are left alone."""
    prefix = f".{target.name}."
    suffix = f".tmp{target.suffix}"
    try:
        names = [n for n in os.listdir(target.parent or ".") if n.startswith(prefix)]
    except OSError:
        return
    for name in names:
        pid, dash, _ = name[len(prefix) :].partition("-")
        if name.endswith(suffix) and dash and pid.isdigit() and not _alive(int(pid)):
            with contextlib.suppress(OSError):
                (target.parent / name).unlink()


@contextlib.contextmanager
def atomic_outputs(*targets: Path) -> Iterator[list[Path]]:
    """Yield one temporary path per target (same folder, same suffix); rename them all onto the
    targets if the block succeeds, delete them if it raises. Stale temporary files of the
    targets (their writer killed) are removed first."""
    temps: list[Path] = []
    try:
        for target in targets:
            remove_stale_temps(target)
            fd, name = tempfile.mkstemp(
                prefix=f".{target.name}.{os.getpid()}-",
                suffix=f".tmp{target.suffix}",
                dir=target.parent,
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


def write_json(path: str | os.PathLike[str], obj: Any, name: str = "path") -> Path:
    """Write ``obj`` as indented JSON (UTF-8, a final newline), atomically."""
    import json

    target = Path(path)
    with atomic_outputs(target) as (tmp,):
        tmp.write_text(json.dumps(obj, indent=2) + "\n", encoding="utf-8")
    return target
