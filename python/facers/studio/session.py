"""The studio's document: the faces it holds, the files it serves, the checks on what comes in.

Nothing here imports NiceGUI: the panels (one module each) and the app sit on top.

- :class:`Files` — every file the page may fetch (a face's ``.glb``, a photo, a download) is
  registered under a random token and served as ``/studio/files/<token>/<name>``. A request
  names a token, never a path, so no URL reaches a file outside the session's folder.
- :class:`Entry` — one face of the library with what editing it needs: the photos its
  keypoints refer to, the map from the face's photo pixels to those photos, the user's
  keypoints and their undo/redo history, and its :class:`facers.studio._fit.Fitter` (the
  :class:`facers.Fit` of those photos, made on the first edit).
- :class:`Session` — the library, the current face, the session folder and the fits:
  :meth:`Session.refit` re-fits an entry after an edit, the mesh first, then its texture; one
  fit runs at a time (:attr:`Session.fit_lock`); an edit made while an earlier one is fitted
  supersedes it (the earlier fit stops before its texture).
- ``read_*_upload`` — uploads are size-limited and go through the same loaders as every other
  input (:func:`facers.load`, :func:`facers.fit.photos.load_photo`,
  :func:`facers.fit.keypoints.load_keypoints`); what they raise is a :class:`facers.FacersError`
  whose message names the uploaded file, never a temporary path.
"""

from __future__ import annotations

import json
import math
import re
import secrets
import shutil
import tempfile
import threading
from collections import OrderedDict
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FacersError, FacersIOError, InputError
from ..head import Head
from ._fit import (
    VIEWS,
    Face,
    Fitter,
    Similarity,
    keypoints_of,
    load,
    load_keypoints,
    load_photo,
)

__all__ = [
    "LIMITS",
    "Entry",
    "Files",
    "Session",
    "UploadError",
    "read_face_upload",
    "read_keypoints_upload",
    "read_photo_upload",
]

#: Upload size limits in bytes, by kind. A .face holds three photos and a texture as PNG
#: (10–15 MB at 1350²); photos of a studio camera are a few MB.
LIMITS: Mapping[str, int] = {
    "face": 128 * 2**20,
    "photo": 48 * 2**20,
    "keypoints": 2**20,
}

#: The largest photo side the studio accepts (pixels); larger photos make a fit take minutes.
MAX_PHOTO_SIDE = 8192

_SAFE = re.compile(r"[^A-Za-z0-9._-]+")


class UploadError(InputError):
    """An upload is too large, of the wrong kind, or not what its loader accepts."""


def safe_name(name: str, default: str = "file") -> str:
    """``name`` reduced to letters, digits, ``.``, ``_`` and ``-`` (no folders, no dot files)."""
    base = _SAFE.sub("_", Path(str(name)).name).strip("._") or default
    return base[:96]


# --------------------------------------------------------------------------------------------
# Files


@dataclass(frozen=True)
class _Served:
    path: Path
    name: str
    media_type: str | None
    download: bool


class Files:
    """The files of one session, each under a random token (module docstring).

    Parameters
    ----------
    root : Path
        The session folder; every registered file must lie inside it.
    """

    PREFIX = "/studio/files"

    def __init__(self, root: Path) -> None:
        self.root = Path(root).resolve()
        self._served: dict[str, _Served] = {}
        self._lock = threading.Lock()
        self._count = 0

    def path(self, name: str) -> Path:
        """A fresh path in the session folder for a file called ``name`` (made safe)."""
        with self._lock:
            self._count += 1
            n = self._count
        return self.root / f"{n:05d}-{safe_name(name)}"

    def add(
        self,
        path: Path,
        name: str | None = None,
        *,
        media_type: str | None = None,
        download: bool = False,
    ) -> str:
        """Serve ``path`` (inside the session folder) as ``name``; returns its URL."""
        p = Path(path).resolve()
        if not p.is_relative_to(self.root) or not p.is_file():
            raise FacersIOError(f"path: {path} is not a file of this session")
        shown = safe_name(name or p.name)
        token = secrets.token_urlsafe(12)
        with self._lock:
            self._served[token] = _Served(p, shown, media_type, download)
        return f"{self.PREFIX}/{token}/{shown}"

    def write(
        self, data: bytes, name: str, *, media_type: str | None = None, download: bool = False
    ) -> str:
        """Write ``data`` to a new session file and serve it; returns its URL."""
        p = self.path(name)
        p.write_bytes(data)
        return self.add(p, name, media_type=media_type, download=download)

    def lookup(self, token: str, name: str) -> _Served | None:
        """The file served as ``/studio/files/<token>/<name>``, or None."""
        with self._lock:
            served = self._served.get(token)
        if served is None or served.name != name or not served.path.is_file():
            return None
        return served


# --------------------------------------------------------------------------------------------
# Faces and their editing state

_IDENTITY = Similarity(1.0, 0.0, 0.0, 0.0)

#: User keypoints: view -> name -> [col, row] in the shown photos' pixels.
UserPoints = dict[str, dict[str, list[float]]]


def _map(sim: Similarity, points: Any) -> NDArray[np.float64]:
    return sim.apply(np.asarray(points, np.float64).reshape(-1, 2))


@dataclass
class Entry:
    """A face of the library and its editing state.

    Attributes
    ----------
    name : str
        Shown in the page (unique in the session).
    face : Head
        A fitted :class:`facers.Face`, or the generic head (nothing to edit).
    photos : dict of view -> (H, W, 3) uint8, or None
        The photos the studio shows and re-fits: the originals when the studio fitted them, a
        loaded ``.face``'s normalized photos otherwise (its originals are not in the file).
    display : dict of view -> Similarity
        ``face.project`` (the face's original photo pixels) → :attr:`photos` pixels.
    original : dict of view -> Similarity
        :attr:`photos` pixels → the first fit's original photo pixels, for the keypoints JSON:
        a saved JSON works with ``facers fit --keypoints`` on the original photos.
    user : dict of view -> dict of name -> [col, row]
        The user's keypoints in :attr:`photos` pixels, as last asked for (:meth:`edit`); at
        first those the face was fitted with (a loaded face's ``"user"`` keypoints).
    history, future : list of such dicts
        Undo and redo stacks of :attr:`user`.
    version : int
        Grows whenever :attr:`face` changes (the .glb URL carries it).
    fitter : Fitter or None
        The Fit of :attr:`photos` (made on the first edit).
    edits : int
        Counts the edits asked for; a fit of an older one is superseded.
    """

    name: str
    face: Head
    photos: dict[str, NDArray[np.uint8]] | None = None
    display: dict[str, Similarity] = field(default_factory=dict)
    original: dict[str, Similarity] = field(default_factory=dict)
    user: UserPoints = field(default_factory=dict)
    history: list[UserPoints] = field(default_factory=list)
    future: list[UserPoints] = field(default_factory=list)
    version: int = 0
    fitter: Fitter | None = None
    edits: int = 0
    fits: OrderedDict[str, tuple[Face, dict[str, Similarity]]] = field(default_factory=OrderedDict)
    initial: tuple[Head, dict[str, Similarity]] = field(init=False)
    initial_user: UserPoints = field(init=False)

    def __post_init__(self) -> None:
        # The face as it came is kept apart, with the user keypoints it was fitted with:
        # undoing every edit shows it again, not a re-fit of the shown photos.
        self.initial = (self.face, dict(self.display))
        self.user = clean_points(
            {
                view: {n: k["point"] for n, k in points.items() if k["source"] == "user"}
                for view, points in self.keypoints().items()
            }
        )
        self.initial_user = json.loads(json.dumps(self.user))

    @classmethod
    def from_face(cls, name: str, face: Head) -> Entry:
        """A loaded face: its normalized photos are the ones shown and re-fitted (a Fit of
        them, :func:`facers.fit.fit_of_face`, is made on the first edit)."""
        if not isinstance(face, Face):
            return cls(name, face)
        transforms = dict(face.projection.transforms)
        return cls(
            name,
            face,
            photos=dict(face.photos),
            display={v: transforms[v] for v in VIEWS},
            original={v: transforms[v].inverse() for v in VIEWS},
            fitter=Fitter.of_face(face),
        )

    @classmethod
    def from_photos(
        cls, name: str, face: Face, photos: Mapping[str, NDArray[np.uint8]], fitter: Fitter
    ) -> Entry:
        """A face the studio fitted to ``photos`` (the originals) with ``fitter``."""
        ident = {v: _IDENTITY for v in VIEWS}
        return cls(
            name, face, photos=dict(photos), display=dict(ident), original=dict(ident),
            fitter=fitter,
        )  # fmt: skip

    @property
    def editable(self) -> bool:
        """Whether the entry has photos and keypoints to edit."""
        return isinstance(self.face, Face) and self.photos is not None and self.fitter is not None

    def to_display(self, view: str, points: Any) -> NDArray[np.float64]:
        """Face photo pixels (``face.project``) → shown photo pixels, (n, 2)."""
        return _map(self.display.get(view, _IDENTITY), points)

    def keypoints(self) -> dict[str, dict[str, dict[str, Any]]]:
        """Every keypoint of the shown fit in shown-photo pixels: view → name →
        ``{"point": [col, row], "source": ..., "rejected": bool}``, from the face's report
        (:func:`facers.fit.report.keypoints_of`; the user's points are the fit's ``"user"``
        ones)."""
        return shown_keypoints(self.face, self.display)

    def keypoints_json(self) -> dict[str, dict[str, list[float]]]:
        """All keypoints in the original photos' pixels: the ``--keypoints`` format, to a
        millionth of a pixel.

        (Not to a hundredth: the fit is a chain of discrete choices, and keypoints moved by
        ±0.005 px tipped enough of them on the studio test's face to move vertices by up to
        0.029 model units in three of six random roundings, so a saved file did not give back
        the fit it was saved from; :mod:`facers.fit.deformation`, "The profiles matched
        again".)"""
        out: dict[str, dict[str, list[float]]] = {}
        for view, points in self.keypoints().items():
            names = list(points)
            pts = _map(self.original.get(view, _IDENTITY), [points[n]["point"] for n in names])
            out[view] = {
                n: [round(float(c), 6), round(float(r), 6)]
                for n, (c, r) in zip(names, pts, strict=True)
            }
        return out

    def user_from_json(self, data: Mapping[str, Mapping[str, Any]]) -> UserPoints:
        """Keypoints in original photo pixels (a loaded JSON) → shown-photo pixels."""
        out: UserPoints = {}
        for view, points in data.items():
            names = list(points)
            back = self.original.get(view, _IDENTITY).inverse()
            pts = _map(back, [points[n] for n in names])
            out[view] = {n: [float(c), float(r)] for n, (c, r) in zip(names, pts, strict=True)}
        return out

    def edit(self, user: Mapping[str, Mapping[str, Any]], history: list[UserPoints],
             future: list[UserPoints]) -> int:  # fmt: skip
        """Ask for the user's keypoints ``user`` with these undo and redo stacks (on the
        event loop, before the fit); returns the edit's number for :meth:`Session.refit`."""
        self.user = clean_points(user)
        self.history, self.future = history, future
        self.edits += 1
        return self.edits


def shown_keypoints(face: Head, display: Mapping[str, Similarity]) -> dict[str, Any]:
    """A fitted face's keypoints (:meth:`Entry.keypoints`) mapped by ``display``."""
    out: dict[str, dict[str, dict[str, Any]]] = {}
    if not isinstance(face, Face):
        return out
    rejected = set(face.report.get("keypoints_rejected", []))
    for view, kp in keypoints_of(face).items():
        names = list(kp.points)
        pts = _map(display.get(view, _IDENTITY), kp.array(tuple(names)))
        out[view] = {
            n: {
                "point": [float(c), float(r)],
                "source": kp.source.get(n, "detected"),
                "rejected": f"{view}:{n}" in rejected,
            }
            for n, (c, r) in zip(names, pts, strict=True)
        }
    return out


def clean_points(user: Mapping[str, Mapping[str, Any]]) -> UserPoints:
    """User keypoints as plain floats, views without points left out."""
    out = {v: {n: [float(p[0]), float(p[1])] for n, p in pts.items()} for v, pts in user.items()}
    return {v: pts for v, pts in out.items() if pts}


def _key(user: Mapping[str, Mapping[str, Any]]) -> str:
    return json.dumps(user, sort_keys=True)


class Session:
    """The studio's document (module docstring).

    Parameters
    ----------
    root : Path, optional
        The session folder (default: a new temporary folder, removed by :meth:`close`).
    """

    #: Re-fits kept per face (undo and redo then need no fit).
    KEEP_FITS = 8

    def __init__(self, root: Path | None = None) -> None:
        self._own_root = root is None
        self.root = Path(tempfile.mkdtemp(prefix="facers-studio-")) if root is None else root
        self.files = Files(self.root)
        self.entries: dict[str, Entry] = {}
        self.current: str | None = None
        #: One fit at a time (the machine's cores are the fit's; a page stays responsive).
        self.fit_lock = threading.Lock()
        # An entry's kept fits, and the check that an edit is still the newest with the
        # publishing of its face, from the fitting threads (an edit served from the kept fits
        # runs beside an older one being fitted)
        self._publish_lock = threading.Lock()
        self._listeners: list[Callable[[str], None]] = []
        self._specs: dict[tuple[str, int], dict[str, Any]] = {}
        self._spec_lock = threading.Lock()

    # --- the library --------------------------------------------------------------------
    def unique_name(self, name: str) -> str:
        """``name``, or ``name (2)``, ``name (3)``, ... if it is taken."""
        base = name or "face"
        out, k = base, 2
        while out in self.entries:
            out, k = f"{base} ({k})", k + 1
        return out

    def add(self, entry: Entry, *, current: bool = True) -> Entry:
        """Put a face into the library (renamed if its name is taken)."""
        entry.name = self.unique_name(entry.name)
        self.entries[entry.name] = entry
        if current or self.current is None:
            self.current = entry.name
        self._changed(entry.name)
        return entry

    def entry(self, name: str | None = None) -> Entry:
        """An entry by name (default: the current one)."""
        key = self.current if name is None else name
        if key is None or key not in self.entries:
            raise InputError(f"face: no face named {key!r} in this session")
        return self.entries[key]

    def on_change(self, callback: Callable[[str], None]) -> None:
        """Call ``callback(name)`` whenever an entry's face changes (every open page)."""
        self._listeners.append(callback)

    def remove_listener(self, callback: Callable[[str], None]) -> None:
        """Stop calling ``callback``."""
        if callback in self._listeners:
            self._listeners.remove(callback)

    def _changed(self, name: str) -> None:
        for callback in list(self._listeners):
            callback(name)

    # --- fitting ------------------------------------------------------------------------
    def fit_new(self, name: str, photos: Mapping[str, NDArray[np.uint8]]) -> Entry:
        """Fit three photos (front, left, right) and add the face (blocking: run in a thread)."""
        fitter = Fitter.of_photos(photos)
        with self.fit_lock:
            face = fitter.face({})
        return self.add(Entry.from_photos(name, face, photos, fitter))

    def refit(
        self,
        entry: Entry,
        edit: int,
        on_mesh: Callable[[Face], None] | None = None,
    ) -> Face | None:
        """Fit ``entry`` with its user keypoints of edit number ``edit`` (:meth:`Entry.edit`)
        and make the result the entry's face; blocking, run in a thread.

        The Fit re-runs the stages downstream of the keypoints that changed: the mesh first
        (``on_mesh(face)`` gets it, untextured, from this thread), then, unless a newer edit
        was asked for meanwhile, the texture. A state kept from before (undo, redo) or the
        state the face came in (its own user keypoints) needs no fit. Returns the new face, or
        None when a newer edit superseded this one.
        """
        if not entry.editable or entry.fitter is None:
            raise InputError(f"face {entry.name!r}: has no photos to fit")
        kps = clean_points(entry.user)
        key = _key(kps)
        initial, shown = entry.initial
        kept: tuple[Face, dict[str, Similarity]] | None = None
        if key == _key(entry.initial_user) and isinstance(initial, Face):
            kept = (initial, shown)
        else:
            with self._publish_lock:
                kept = entry.fits.get(key)
        if kept is None:
            with self.fit_lock:
                if edit != entry.edits:
                    return None
                mesh = entry.fitter.mesh(kps)
            if on_mesh is not None:
                on_mesh(mesh)
            with self.fit_lock:
                if edit != entry.edits:
                    return None
                # a re-fit's "original photos" are the shown ones
                kept = (entry.fitter.face(kps), {v: _IDENTITY for v in VIEWS})
        face, display = kept
        with self._publish_lock:
            if kept[0] is not initial:
                entry.fits[key] = (face, display)
                entry.fits.move_to_end(key)
                while len(entry.fits) > self.KEEP_FITS:
                    entry.fits.popitem(last=False)
            # (checked and published at once: a newer edit published meanwhile stays shown)
            if edit != entry.edits:
                return None
            entry.face = face
            entry.display = dict(display)
            entry.version += 1
        self._changed(entry.name)
        return face

    def spec(self, entry: Entry) -> dict[str, Any]:
        """The view's spec of an entry's face (its .glb written once per version; every page
        loads the same file)."""
        from .assets import face_spec

        with self._spec_lock:
            key = (entry.name, entry.version)
            spec = self._specs.get(key)
            if spec is None:
                spec = face_spec(
                    entry.face, self.files, f"{entry.name}-v{entry.version}", entry.version
                )
                self._specs[key] = spec
            return dict(spec)

    def set_face(self, entry: Entry, face: Head) -> None:
        """Replace an entry's face (e.g. a morph made current)."""
        entry.face = face
        entry.version += 1
        self._changed(entry.name)

    def close(self) -> None:
        """Remove the session folder if the session made it."""
        if self._own_root:
            shutil.rmtree(self.root, ignore_errors=True)


# --------------------------------------------------------------------------------------------
# Uploads


def _check_size(data: bytes, kind: str, filename: str) -> None:
    limit = LIMITS[kind]
    if len(data) > limit:
        raise UploadError(
            f"{filename}: the file is {len(data) / 2**20:.1f} MB; the studio takes {kind} files "
            f"of at most {limit / 2**20:.0f} MB"
        )
    if not data:
        raise UploadError(f"{filename}: the file is empty")


def _scratch(session_root: Path, data: bytes, suffix: str) -> Path:
    fd, name = tempfile.mkstemp(prefix=".upload-", suffix=suffix, dir=session_root)
    with open(fd, "wb") as fh:
        fh.write(data)
    return Path(name)


def _rename(exc: FacersError, scratch: Path, filename: str) -> FacersError:
    """The same error with the uploaded file's name where the message had the scratch path."""
    text = str(exc).replace(str(scratch), filename)
    out = type(exc)(text)
    return out


def read_face_upload(data: bytes, filename: str, session_root: Path) -> Face:
    """An uploaded ``.face`` file, read by :func:`facers.load`."""
    shown = safe_name(filename, "upload.face")
    _check_size(data, "face", shown)
    scratch = _scratch(session_root, data, ".face")
    try:
        return load(scratch)
    except FacersError as exc:
        raise _rename(exc, scratch, shown) from None
    finally:
        scratch.unlink(missing_ok=True)


def read_photo_upload(
    data: bytes, filename: str, view: str, session_root: Path
) -> NDArray[np.uint8]:
    """An uploaded photo, read by :func:`facers.fit.photos.load_photo`."""
    shown = safe_name(filename, f"{view}.jpg")
    _check_size(data, "photo", shown)
    scratch = _scratch(session_root, data, Path(shown).suffix or ".img")
    try:
        photo = load_photo(scratch, view)
    except FacersError as exc:
        raise _rename(exc, scratch, shown) from None
    finally:
        scratch.unlink(missing_ok=True)
    h, w = photo.shape[:2]
    if max(h, w) > MAX_PHOTO_SIDE:
        raise UploadError(
            f"{shown}: the photo is {w} x {h} pixels; the studio takes at most {MAX_PHOTO_SIDE} "
            "pixels a side (scale it down first)"
        )
    return photo


def read_keypoints_upload(
    data: bytes, filename: str, entry: Entry
) -> dict[str, dict[str, list[float]]]:
    """An uploaded keypoints JSON (the ``--keypoints`` format, original photo pixels), checked
    by :func:`facers.fit.keypoints.load_keypoints` and against the shown photos; returns the
    points in shown-photo pixels."""
    shown = safe_name(filename, "keypoints.json")
    _check_size(data, "keypoints", shown)
    if entry.photos is None:
        raise UploadError(f"{shown}: the face {entry.name!r} has no photos to put keypoints on")
    try:
        raw = json.loads(data.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise UploadError(f"{shown}: not valid JSON ({exc})") from None
    checked = load_keypoints(raw, shown)
    for view, points in checked.items():
        for name, value in points.items():
            ok = isinstance(value, (list, tuple)) and len(value) == 2
            if ok:
                try:
                    ok = all(math.isfinite(float(x)) for x in value)
                except (TypeError, ValueError):
                    ok = False
            if not ok:
                raise UploadError(
                    f"{shown}: {view}: {name}: expected [col, row], two finite numbers, got "
                    f"{value!r}"
                )
    user = entry.user_from_json(checked)
    for view, points in user.items():
        h, w = entry.photos[view].shape[:2]
        for name, (col, row) in points.items():
            if not (0 <= col <= w - 1 and 0 <= row <= h - 1):
                raise UploadError(
                    f"{shown}: {view}: {name}: the point lies outside the {view} photo"
                )
    return user
