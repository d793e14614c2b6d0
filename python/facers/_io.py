"""Writing files safely: a failed or killed command leaves the old output or the new one, never a
mix, and never a partial file.

Every writer in facers goes through :func:`atomic_outputs`, which writes an *output set* (one
file, or several files and folders side by side in one folder) as a unit:

- **One file** is written to a temporary file beside it and renamed onto it: a reader sees the
  old file or the new one.
- **A set** (``facers fit``'s face, overlays, report and texture; an OBJ with its MTL and PNG;
  the demo's folders; a morph's PNG frames) is written into a hidden staging folder beside the
  targets (``.person.face.<pid>-<random>.set``). Nothing the user sees changes until every
  member is written. Then a small manifest is added and the staging folder is renamed to
  ``….commit``: that one rename is the **commit point**. The members are then renamed into
  place (the first target last: for ``facers fit`` the ``.face`` file, so a new ``.face`` means
  a whole new set), members of the old set that the new one lacks are removed, and the folder is
  deleted. Installing takes one rename per member (well under a millisecond each).

A set of files in a user's folder cannot be swapped by one rename, so a program that lists the
folder during those few renames may see some new members beside old ones; facers' own readers
never do: a process killed after the commit point leaves its ``….commit`` folder, and the next
write of that set, or :func:`facers.load` of a file of it, first completes the install (as a
database replays its journal). A process killed before the commit point leaves the old set
untouched, and its staging folder is removed by the next write. Temporary names carry the
writer's process id, so only those of processes no longer running are touched; installs in one
folder take a lock on it (where the system has ``flock``), so two writers of the same set
never interleave. Guarded: errors and killed processes; not guarded: a power cut (nothing is
``fsync``-ed).
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

from .errors import FacersIOError

__all__ = [
    "atomic_outputs",
    "leftovers",
    "output_path",
    "recover_outputs",
    "remove_stale_temps",
    "stale_frames",
    "write_image",
    "write_json",
]

#: The staging folder's suffix (being written) and the committed one's (being installed).
STAGING, COMMITTED = ".set", ".commit"
#: The committed folder's manifest: what to install (in order) and what to remove.
MANIFEST = ".manifest.json"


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
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # another user's process, or not allowed to ask: assume it runs
        return True
    return True


def _parent(target: Path) -> Path:
    return target.parent if str(target.parent) else Path(".")


#: A temporary name: ``.<target>.<pid>-<random>`` then ``.set``, ``.commit`` or
#: ``.tmp<target's suffix>`` (tempfile's random part has no dots).
_TEMP_NAME = re.compile(
    r"^\.(?P<target>.+)\.(?P<pid>\d+)-[A-Za-z0-9_]+(?P<kind>\.set|\.commit|\.tmp(\.[^.]*)?)$"
)


def _temporaries(folder: Path) -> Iterator[tuple[Path, str, str, int]]:
    """The temporary entries of :func:`atomic_outputs` in ``folder``: (path, target name, kind
    ``".set"``, ``".commit"`` or ``".tmp…"``, writer's pid)."""
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        m = _TEMP_NAME.match(name)
        if m is not None:
            yield folder / name, m["target"], m["kind"], int(m["pid"])


@contextlib.contextmanager
def _folder_lock(folder: Path) -> Iterator[None]:
    """An exclusive ``flock`` on ``folder``, so that installs and recoveries in it do not
    interleave; nothing where the system or file system has none."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover - Windows
        yield
        return
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        yield
        return
    try:
        with contextlib.suppress(OSError):
            fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # releases the lock


def _remove(path: Path) -> None:
    """Delete a file or a folder tree; nothing if it is not there."""
    if path.is_dir() and not path.is_symlink():
        shutil.rmtree(path, ignore_errors=True)
    else:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()


def _install(commit: Path) -> None:
    """Move a committed set's members into place (in its manifest's order, the anchor last),
    remove what the old set had and the new one lacks (just before the anchor), delete the
    committed folder. Idempotent: a recovery after a
    kill part-way picks up where the install stopped."""
    parent = commit.parent
    try:
        manifest = json.loads((commit / MANIFEST).read_text(encoding="utf-8"))
        install = [str(n) for n in manifest["install"]]
        remove = [str(n) for n in manifest["remove"]]
    except (OSError, ValueError, KeyError, TypeError):
        # No manifest: the install had finished and was deleting the folder.
        shutil.rmtree(commit, ignore_errors=True)
        return
    for k, name in enumerate(install):
        if k == len(install) - 1:
            # Before the anchor: so that a new anchor means a whole new set, the old set's
            # members that the new one lacks are gone.
            for gone in remove:
                _remove(parent / gone)
        new = commit / name
        if not os.path.lexists(new):
            continue  # installed before a kill
        old = parent / name
        if old.is_dir() and not old.is_symlink():
            # A folder cannot be renamed onto a non-empty one: the old one moves aside first.
            os.replace(old, commit / f".old-{k}")
        os.replace(new, old)
    for entry in commit.iterdir():
        if entry.name.startswith(".old-"):
            _remove(entry)
    (commit / MANIFEST).unlink()
    shutil.rmtree(commit, ignore_errors=True)


def _clean(path: Path, kind: str) -> None:
    """Undo (staging, temporary file) or finish (committed set) a dead writer's entry."""
    with contextlib.suppress(OSError):
        if kind == COMMITTED:
            with _folder_lock(path.parent):
                if path.is_dir():
                    _install(path)
        elif path.is_dir():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink()


def remove_stale_temps(target: Path) -> None:
    """Clean up after killed writers of ``target`` (:func:`atomic_outputs`): their temporary
    files and staging folders are removed, their committed sets installed. Those of running
    writers are left alone."""
    for path, name, kind, pid in _temporaries(_parent(target)):
        if name == target.name and not _alive(pid):
            _clean(path, kind)


def recover_outputs(path: str | os.PathLike[str]) -> None:
    """What a reader of a file does first (:func:`facers.load` does): if a killed writer left a
    committed output set in the file's folder (a ``….commit`` folder), finish installing it, so
    that the reader sees the whole new set. Never raises: a folder that cannot be listed or
    changed is left as it is."""
    for entry, _, kind, pid in _temporaries(_parent(Path(path))):
        if kind == COMMITTED and not _alive(pid):
            _clean(entry, kind)


def leftovers(folder: str | os.PathLike[str]) -> list[str]:
    """The names of unfinished writes' entries in ``folder`` (temporary files, staging and
    committed folders), of any writer: a folder of whole outputs has none."""
    return sorted(p.name for p, *_ in _temporaries(Path(folder)))


@contextlib.contextmanager
def atomic_outputs(
    *targets: Path, remove: Iterable[Path] = (), folder: bool = False
) -> Iterator[list[Path]]:
    """Write ``targets`` as one output set (module docstring): yield one path to write per
    target; when the block succeeds, the old set is replaced by the new one; when it raises,
    nothing changed.

    Parameters
    ----------
    *targets : Path
        The set's members, files or folders (a folder member is created by the block at the
        path it is given). Several targets must share one folder; the first is installed last
        (the set's anchor: if it is new, so is every other member).
    remove : iterable of Path
        Members of an older set that the new one lacks (in the same folder), removed as the
        new set is installed: e.g. the texture of an older textured fit.
    folder : bool
        The one target is a folder (the block creates it).

    Yields
    ------
    list of Path
        Where to write each target: a temporary file beside it (one file), or the target's
        name inside the staging folder (a set, or a folder).
    """
    if not targets:
        raise ValueError("atomic_outputs: no targets")
    parent = _parent(targets[0])
    gone = [Path(p) for p in remove]
    if any(_parent(t).resolve() != parent.resolve() for t in (*targets, *gone)):
        raise ValueError("atomic_outputs: the members of an output set share one folder")
    for target in targets:
        remove_stale_temps(target)
    if len(targets) == 1 and not gone and not folder:
        with _temp_file(targets[0]) as tmp:
            yield [tmp]
        return
    anchor = targets[0]
    try:
        staging = Path(
            tempfile.mkdtemp(prefix=f".{anchor.name}.{os.getpid()}-", suffix=STAGING, dir=parent)
        )
    except OSError as exc:
        raise FacersIOError(f"{anchor}: cannot be written ({exc})") from exc
    try:
        yield [staging / t.name for t in targets]
        order = [t.name for t in reversed(targets)]  # the anchor last
        missing = [n for n in order if not os.path.lexists(staging / n)]
        if missing:
            raise FacersIOError(f"{anchor}: cannot be written ({', '.join(missing)} not written)")
        for t in targets:
            # A file member never replaces a folder (nor a folder member a file): refused
            # before the commit, so nothing changes.
            if os.path.lexists(t) and t.is_dir() != (staging / t.name).is_dir():
                kind = "a folder" if t.is_dir() else "a file"
                raise FacersIOError(f"{t}: cannot be written: {kind} of that name is in the way")
        manifest = {"install": order, "remove": [p.name for p in gone]}
        (staging / MANIFEST).write_text(json.dumps(manifest), encoding="utf-8")
        commit = staging.with_name(staging.name[: -len(STAGING)] + COMMITTED)
        with _folder_lock(parent):
            os.replace(staging, commit)  # the commit point
            staging = commit
            _install(commit)
    except FacersIOError:
        raise
    except OSError as exc:
        raise FacersIOError(f"{anchor}: cannot be written ({exc})") from exc
    finally:
        if staging.name.endswith(STAGING):
            shutil.rmtree(staging, ignore_errors=True)


@contextlib.contextmanager
def _temp_file(target: Path) -> Iterator[Path]:
    """A temporary file beside ``target``, renamed onto it if the block succeeds."""
    tmp: Path | None = None
    try:
        fd, name = tempfile.mkstemp(
            prefix=f".{target.name}.{os.getpid()}-", suffix=f".tmp{target.suffix}",
            dir=_parent(target),
        )  # fmt: skip
        os.close(fd)
        tmp = Path(name)
        # mkstemp makes the file 0600; give it the permissions a plain open() would.
        os.chmod(tmp, 0o666 & ~_UMASK)
        yield tmp
        os.replace(tmp, target)
    except FacersIOError:
        raise
    except OSError as exc:
        raise FacersIOError(f"{target}: cannot be written ({exc})") from exc
    finally:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                tmp.unlink()


def stale_frames(folder: Path, pattern: str, start: int) -> list[Path]:
    """The frames ``pattern % i`` (i = ``start``, ``start`` + 1, … while they exist) in
    ``folder``: what an older, longer sequence left there, for :func:`atomic_outputs`'
    ``remove``."""
    out = []
    i = start
    while (folder / (pattern % i)).exists():
        out.append(folder / (pattern % i))
        i += 1
    return out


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
    target = output_path(path, name)
    text = json.dumps(obj, indent=2) + "\n"
    with atomic_outputs(target) as (tmp,):
        tmp.write_text(text, encoding="utf-8")
    return target
