"""The ``.face`` file: one self-contained file per fitted face (:meth:`facers.Face.save`,
:func:`load`).

Format
------
A zip archive of NumPy ``.npy`` members (an ``.npz``: ``numpy.load(path, allow_pickle=False)``
reads it), uncompressed, never holding Python objects. Its members are declared in one table,
:data:`MEMBERS` (name, dtype, shape rule, checks, the versions that have it); version 6:

``header``            uint8, the UTF-8 bytes of a JSON object: ``"format": "facers-face"``,
                      ``"version": 6``, ``"rig"`` (feature lines, their views and closure,
                      landmarks, muscles as in the rig JSON of :mod:`facers.head`, jaw pivot),
                      ``"projection"`` (scale; cols and rows per view; ``"transforms"``
                      per view, original → normalized: scale, tx, ty, angle) and ``"report"``
``vertices``          (N, 3) float32, finite, within ±10⁶ model units
``triangles``         (T, 3) int32 indices into the vertices
``jaw_weights``       (N,) float32 in [0, 1]
``photo_front`` …     uint8, the normalized photos PNG-encoded (``photo_left``, ``photo_right``)
``texture``           uint8, the PNG-encoded texture mosaic (a textured face only; with the
                      next two)
``uv``                (M, 2) float32 in [0, 1], M ≥ N
``uv_triangles``      (T, 3) int32 per-corner indices into ``uv``
``prior_weights``     (K,) float64, finite, within ±1000: the shape prior's identity weights
                      (a face fitted with a prior only; the model's name is the report's
                      ``"prior"`` entry; K is free: with its ``"mean": "ict"`` the first weight
                      is the mean mode's, then ICT's 100, :mod:`facers.prior`; without
                      ``"mean"``, or ``"generic"``, ICT's 100 alone)
``hair``              (N, 3) float32, finite, within ±2 model units: the hair layer's
                      displacement per vertex (:mod:`facers.fit.hair`; ``vertices`` hold the
                      skull plus it; a face with a hair layer only)
``digest``            uint8, the UTF-8 bytes of a JSON object ``{"algorithm": "sha256",
                      "members": {name: hex digest}}``: the SHA-256 of every other member's
                      stored ``.npy`` bytes

History: version 2 added the three texture members; version 3 the photo transforms' ``angle``
(a profile turned to the profiles' mean pitch); version 4 the digest, and 32-bit triangle
indices (files 2.5 MB rather than 3.7 MB); version 5 the prior's weights as a typed member
(version 4 kept them, rounded to 6 digits, in the report only; they are read from there);
version 6 the hair layer's displacement (older files load with ``hair`` None).
Versions 1–3 are still read, with every check below but the digest.

Loading trusts nothing
----------------------
:func:`load` reads the archive's directory and each member's ``.npy`` header (magic, version,
header dict) first, and checks every member's presence, dtype and shape against the table, the
other members (one N, T and M for all) and the limits below **before it reads any data**, so a
member claiming (10¹⁰, 3) is refused without allocating it. Then it reads the data (the zip
CRCs are checked as it does), compares each member with the digest (a version-4 file edited
after it was written is refused, naming the member), and checks every value: finite vertices,
index ranges of the triangles, uv triangles, landmarks, feature lines and muscle vertices, jaw
weights and uv in [0, 1], the PNGs' dimensions before decoding them, the rig and projection as
:func:`facers.head.parse_rig` checks a rig. Every failure is a :class:`facers.FacersIOError`
naming the file and the member.

Adding a member is a line in :data:`MEMBERS` (with ``attr``, the :class:`~facers.Face`
attribute it is read into and written from; bump :data:`FACE_VERSION` if older readers must
refuse files that have it).
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import io
import json
import math
import os
import struct
import zipfile
import zlib
from collections.abc import Callable, Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from . import _core
from ._io import atomic_outputs, output_path, recover_outputs
from ._validate import MAX_OUTPUT_SIDE
from .errors import FacersError, FacersIOError, InputError, RigError
from .face import Face
from .head import RIG_FORMAT, RIG_VERSION, parse_rig, rig_document
from .projection import PHOTO_VIEWS, Projection, Similarity

__all__ = [
    "FACE_FORMAT",
    "FACE_VERSION",
    "FACE_VERSIONS_READ",
    "LIMITS",
    "MEMBERS",
    "Member",
    "load",
    "png_many",
    "save",
]

FACE_FORMAT = "facers-face"
FACE_VERSION = 6
#: The versions :func:`load` reads.
FACE_VERSIONS_READ = (1, 2, 3, 4, 5, 6)

#: The largest sizes :func:`load` accepts, checked from the headers before anything is read:
#: vertices (N), prior weights (K), triangles (T), uv rows (M), a PNG member's bytes and pixels
#: (a side at most :data:`facers.render.MAX_SIDE`, 16384), the JSON members' bytes, all members'
#: bytes together.
LIMITS: dict[str, int] = {
    "N": 2**24,
    "K": 4096,
    "T": 2**25,
    "M": 2**26,
    "png_bytes": 2**30,
    "png_pixels": 2**28,
    "json_bytes": 2**26,
    "total_bytes": 2**32,
}

#: Largest |coordinate| of a vertex, in model units (the generic head is about 2 tall).
MAX_COORDINATE = 1e6
#: Largest |prior weight| (the weights are N(0, 1) a priori: a fit stays within a few).
MAX_PRIOR_WEIGHT = 1e3
#: Largest |component| of a vertex's hair displacement, in model units (the layer is bounded by
#: a fraction of the head height, about 1.6).
MAX_HAIR = 2.0


# --- the members ------------------------------------------------------------------------------


def _finite(a: NDArray[Any], sizes: Mapping[str, int]) -> str | None:
    bad = ~(np.abs(a) <= MAX_COORDINATE)  # NaN compares false
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(-1))[0])
        value = a.reshape(-1)[i]
        return f"value {value} at flat index {i} is not finite or beyond ±{MAX_COORDINATE:g}"
    return None


def _prior(a: NDArray[Any], sizes: Mapping[str, int]) -> str | None:
    bad = ~(np.abs(a) <= MAX_PRIOR_WEIGHT)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        return f"weight {a[i]} at index {i} is not finite or beyond ±{MAX_PRIOR_WEIGHT:g}"
    return None


def _hair(a: NDArray[Any], sizes: Mapping[str, int]) -> str | None:
    bad = ~(np.abs(a) <= MAX_HAIR)
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(-1))[0])
        return (
            f"displacement {a.reshape(-1)[i]} at flat index {i} is not finite or beyond "
            f"±{MAX_HAIR:g} model units"
        )
    return None


def _unit(a: NDArray[Any], sizes: Mapping[str, int]) -> str | None:
    bad = ~((a >= 0.0) & (a <= 1.0))
    if bad.any():
        i = int(np.flatnonzero(bad.reshape(-1))[0])
        return f"value {a.reshape(-1)[i]} at flat index {i} is outside [0, 1]"
    return None


def _indices(bound: str) -> Callable[[NDArray[Any], Mapping[str, int]], str | None]:
    def check(a: NDArray[Any], sizes: Mapping[str, int]) -> str | None:
        n = sizes[bound]
        if a.size and (int(a.min()) < 0 or int(a.max()) >= n):
            bad = int(a.min()) if int(a.min()) < 0 else int(a.max())
            return f"index {bad} outside 0..{n - 1} (the {_SYMBOLS[bound]})"
        return None

    return check


_SYMBOLS = {"N": "vertices", "K": "prior weights", "T": "triangles", "M": "uv rows"}


@dataclass(frozen=True)
class Member:
    """One member of a ``.face`` file.

    Attributes
    ----------
    name : str
        The member's name (``name.npy`` in the zip).
    dtype : str
        The stored dtype (either byte order is read).
    shape : tuple of int or str
        Fixed extents (ints) and sizes shared across members (``"N"`` vertices, ``"T"``
        triangles, ``"M"`` uv rows, ``"K"`` prior weights); ``"*"`` a free length (the bytes
        of a PNG or JSON member).
    kind : {"array", "png", "json"}
        How the bytes are read: as they are, a PNG image, a UTF-8 JSON document.
    required : bool
        Whether every file of its versions has it (else it may be absent; members of a
        ``group`` are all present or all absent).
    versions : tuple of int
        The format versions that have it.
    check : callable or None
        ``check(array, sizes)`` → a problem (str) or None, on the data read.
    group : str
        Members that come together (``"texture"``: the texture with its uv).
    attr : str
        The :class:`~facers.Face` attribute it is read into and written from (members the
        head's constructor takes have none).
    """

    name: str
    dtype: str
    shape: tuple[int | str, ...]
    kind: str = "array"
    required: bool = True
    versions: tuple[int, ...] = FACE_VERSIONS_READ
    check: Callable[[NDArray[Any], Mapping[str, int]], str | None] | None = None
    group: str = ""
    attr: str = ""


_TEXTURED = (2, 3, 4, 5, 6)
#: The versions with the digest and 32-bit indices.
_DIGESTED = (4, 5, 6)

#: Every member of every version, in the order they are written (the digest last).
MEMBERS: tuple[Member, ...] = (
    Member("header", "u1", ("*",), kind="json"),
    Member("vertices", "<f4", ("N", 3), check=_finite),
    Member("triangles", "<i8", ("T", 3), versions=(1, 2, 3), check=_indices("N")),
    Member("triangles", "<i4", ("T", 3), versions=_DIGESTED, check=_indices("N")),
    Member("jaw_weights", "<f4", ("N",), check=_unit),
    Member("photo_front", "u1", ("*",), kind="png"),
    Member("photo_left", "u1", ("*",), kind="png"),
    Member("photo_right", "u1", ("*",), kind="png"),
    Member("texture", "u1", ("*",), kind="png", required=False, versions=_TEXTURED,
           group="texture", attr="texture"),
    Member("uv", "<f4", ("M", 2), required=False, versions=_TEXTURED, check=_unit,
           group="texture", attr="uv"),
    Member("uv_triangles", "<i8", ("T", 3), required=False, versions=(2, 3),
           check=_indices("M"), group="texture", attr="uv_triangles"),
    Member("uv_triangles", "<i4", ("T", 3), required=False, versions=_DIGESTED,
           check=_indices("M"), group="texture", attr="uv_triangles"),
    Member("prior_weights", "<f8", ("K",), required=False, versions=(5, 6), check=_prior,
           attr="prior_weights"),
    Member("hair", "<f4", ("N", 3), required=False, versions=(6,), check=_hair, attr="hair"),
    Member("digest", "u1", ("*",), kind="json", versions=_DIGESTED),
)  # fmt: skip


def members_of(version: int) -> dict[str, Member]:
    """The members of a format version, by name."""
    return {m.name: m for m in MEMBERS if version in m.versions}


# --- writing ----------------------------------------------------------------------------------


def save(face: Face, path: str | os.PathLike[str]) -> Path:
    """Write ``face`` to ``path`` (format in the module docstring), atomically; returns the
    path (:meth:`facers.Face.save`)."""
    target = output_path(path)
    with atomic_outputs(target) as (tmp,):
        write_face(face, tmp)
    return target


def _png(image: NDArray[np.uint8], what: str = "a photo") -> NDArray[np.uint8]:
    """An (H, W, 3) RGB image (or grey, grey + alpha, RGBA) as PNG bytes, by the core's encoder
    (``facers._core.encode_png``: adaptive row filters, fdeflate's fast DEFLATE made for PNG).
    Measured 2026-12-24 on a fit's 1350² photos and overlay and its 1291 × 1509 texture
    (``benches/bench_png.py``) against OpenCV's ``imencode`` at zlib level 1 with the "up"
    filter, what facers wrote before: 3.6-4.7x less CPU (10-16 ms an image against 41-61 ms),
    files 2 % smaller (the texture) to 21 % larger (a profile photo): FRLL-50 005's .face 7.7 ->
    8.4 MB, its five files 13.1 -> 14.9 MB; decoded, the same pixels."""
    img = np.asarray(image)
    if img.ndim == 2:
        img = img[:, :, None]
    if img.dtype != np.uint8 or img.ndim != 3 or not 1 <= img.shape[2] <= 4 or not img.size:
        raise InputError(
            f"{what}: expected an (H, W, C) uint8 image with 1-4 channels, got {img.dtype} "
            f"{img.shape}"
        )
    try:
        data: NDArray[np.uint8] = _core.encode_png(np.ascontiguousarray(img))
    except FacersError as exc:
        raise FacersIOError(f"cannot PNG-encode {what}: {exc}") from exc
    return data


def png_many(images: Mapping[str, NDArray[np.uint8]]) -> dict[str, NDArray[np.uint8]]:
    """:func:`_png` of several images at once: the encoder releases the GIL, so a thread per
    core encodes them in parallel (the face file's photos and texture, overlays)."""
    workers = max(1, min(len(images), os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {k: pool.submit(_png, img, k) for k, img in images.items()}
        return {k: f.result() for k, f in futures.items()}


def _npy(array: NDArray[Any]) -> bytes:
    """``array`` as the bytes of a ``.npy`` file."""
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(array), allow_pickle=False)
    return buf.getvalue()


def _json_bytes(obj: Any) -> NDArray[np.uint8]:
    return np.frombuffer(json.dumps(obj).encode("utf-8"), np.uint8)


def write_face(
    face: Face, path: Path, encoded: Mapping[str, NDArray[np.uint8]] | None = None
) -> None:
    """Write the ``.face`` file (format in the module docstring) to ``path`` as it is (not
    atomically: :func:`save` and the fit's output set call it on a temporary path). ``encoded``
    may hold members already PNG-encoded (``photo_<view>``, ``texture``), so they are not
    encoded twice."""
    header = {
        "format": FACE_FORMAT,
        "version": FACE_VERSION,
        "rig": rig_document(face, weights=False),
        "projection": face.projection.to_json(),
        "report": face.report,
    }
    table = members_of(FACE_VERSION)
    n = face.n_vertices
    arrays: dict[str, NDArray[Any]] = {
        "header": _json_bytes(header),
        "vertices": np.asarray(face.vertices, np.float32),
        "triangles": np.asarray(face.triangles, np.int32),
        "jaw_weights": np.asarray(face.jaw.weights, np.float32),
    }
    images = {f"photo_{view}": face.photos[view] for view in PHOTO_VIEWS}
    textured = face.texture is not None and face.uv is not None
    extras = {m.attr: m for m in table.values() if m.attr and (textured or m.group != "texture")}
    for attr, m in extras.items():
        value = getattr(face, attr, None)
        if attr == "uv_triangles" and value is None and textured:
            value = face.triangles  # per-vertex uv: the corners index the vertices
        if value is None:
            continue
        if m.kind == "png":
            images[m.name] = value
        else:
            arrays[m.name] = np.asarray(value, np.dtype(m.dtype))
    if textured and len(arrays["uv"]) < n:
        raise InputError(f"face.uv: expected at least {n} rows (one per vertex)")
    done = dict(encoded or {})
    arrays.update({k: done[k] for k in images if k in done})
    arrays.update(png_many({k: img for k, img in images.items() if k not in done}))
    digests: dict[str, str] = {}
    with open(path, "wb") as fh, zipfile.ZipFile(fh, "w", zipfile.ZIP_STORED) as z:
        for name in [m.name for m in table.values() if m.name in arrays]:
            data = _npy(arrays[name])
            digests[name] = hashlib.sha256(data).hexdigest()
            z.writestr(_zip_info(name), data)
        digest = _json_bytes({"algorithm": "sha256", "members": digests})
        z.writestr(_zip_info("digest"), _npy(digest))


def _zip_info(name: str) -> zipfile.ZipInfo:
    # A fixed timestamp: the same face gives the same bytes.
    info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
    info.compress_type = zipfile.ZIP_STORED
    info.external_attr = 0o644 << 16
    return info


# --- reading ----------------------------------------------------------------------------------


def load(path: str | os.PathLike[str]) -> Face:
    """Read a face written by :meth:`Face.save` (or ``facers fit``), trusting nothing in it
    (module docstring: every member's header is checked before its data is read, the data
    against the file's digest and every value against its range).

    If a writer of the file's output set was killed part-way through installing it, the
    install is completed first (:func:`facers._io.recover_outputs`).

    Raises
    ------
    FacersIOError
        The file is missing or unreadable, not a ``.face`` archive, of another format or
        version, truncated, edited after it was written, or a member is missing or malformed;
        the message names the file and the member.
    """
    p = Path(path)
    recover_outputs(p)
    _sniff(p)
    try:
        with open(p, "rb") as fh:
            return _Reader(p, fh).face()
    except FacersIOError:
        raise
    except OSError as exc:
        raise FacersIOError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    except (zipfile.BadZipFile, zipfile.LargeZipFile, EOFError, NotImplementedError) as exc:
        raise FacersIOError(f"{p}: not a readable facers face file ({exc})") from None


#: What a file that is not a .face file most likely is, by its first bytes.
_SIGNATURES = (
    (b"\x89PNG", "a PNG image"), (b"\xff\xd8", "a JPEG image"),
    (b"\x93NUMPY", "a NumPy .npy array"), (b"\x80", "a Python pickle"),
    (b"glTF", "a glTF binary (.glb)"), (b"{", "a JSON file"),
)  # fmt: skip


def _sniff(p: Path) -> None:
    """A :class:`FacersIOError` unless ``p`` is a readable file that starts as a zip archive,
    saying what it is instead."""
    try:
        with open(p, "rb") as fh:
            head = fh.read(8)
    except FileNotFoundError:
        raise FacersIOError(f"{p}: no such file") from None
    except IsADirectoryError:
        raise FacersIOError(f"{p}: is a directory, expected a .face file") from None
    except OSError as exc:
        raise FacersIOError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if not head.startswith((b"PK\x03\x04", b"PK\x05\x06")):
        what = next((kind for sig, kind in _SIGNATURES if head.startswith(sig)), None)
        what = what or ("empty" if not head else "not a zip archive")
        raise FacersIOError(
            f"{p}: not a facers face file ({what}); a .face file is the archive that "
            "facers fit and Face.save write"
        )


_NPY_MAGIC = b"\x93NUMPY"
_MAX_NPY_HEADER = 65536


@dataclass
class _Header:
    """A member's ``.npy`` header, read and checked before its data."""

    dtype: np.dtype[Any]
    shape: tuple[int, ...]
    fortran: bool
    offset: int  # bytes before the data
    nbytes: int


class _Reader:
    """One load: the archive's members checked in the order of the module docstring."""

    def __init__(self, path: Path, fh: Any) -> None:
        self.path = path
        self.zip = zipfile.ZipFile(fh)
        self.infos: dict[str, zipfile.ZipInfo] = {}

    def fail(self, member: str, problem: str) -> FacersIOError:
        where = f"member {member!r}: " if member else ""
        return FacersIOError(f"{self.path}: {where}{problem}")

    # -- the archive and the headers ---------------------------------------------------------

    def directory(self) -> None:
        """The archive's members: names, no duplicates, sizes within the limits."""
        known = {m.name for m in MEMBERS}
        infos = self.zip.infolist()
        names = [i.filename[:-4] if i.filename.endswith(".npy") else i.filename for i in infos]
        if "header" not in names:
            for info, name in zip(infos, names, strict=True):
                self.infos[name] = info
                try:
                    self.npy_header(name)
                except FacersIOError as exc:
                    if "Python objects" in str(exc):
                        raise FacersIOError(
                            f"{self.path}: not a facers face file: a member holds Python "
                            "objects, which a .face file never does (facers does not load them)"
                        ) from None
            raise FacersIOError(
                f"{self.path}: not a facers face file (a zip archive without a face header); "
                "a .face file is the archive that facers fit and Face.save write"
            )
        total = 0
        for info, name in zip(infos, names, strict=True):
            if name in self.infos:
                raise self.fail(name, "appears twice in the archive")
            if name not in known:
                raise self.fail(
                    name, f"unknown member (a .face file has {', '.join(sorted(known))})"
                )
            if info.flag_bits & 0x1:
                raise self.fail(name, "is encrypted")
            if info.compress_type not in (zipfile.ZIP_STORED, zipfile.ZIP_DEFLATED):
                raise self.fail(name, f"unsupported zip compression {info.compress_type}")
            total += info.file_size
            self.infos[name] = info
        if total > LIMITS["total_bytes"]:
            raise FacersIOError(
                f"{self.path}: its members hold {total} bytes, more than the limit of "
                f"{LIMITS['total_bytes']}"
            )

    @contextlib.contextmanager
    def reading(self, name: str) -> Iterator[None]:
        """Errors of the zip layer (a damaged local header, a bad CRC, broken deflate data)
        as a :class:`FacersIOError` naming the member."""
        try:
            yield
        except FacersIOError:
            raise
        except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError,
                NotImplementedError, RuntimeError) as exc:  # fmt: skip
            raise self.fail(name, f"damaged ({type(exc).__name__}: {exc})") from None

    def npy_header(self, name: str) -> _Header:
        """The ``.npy`` header of ``name`` (magic, version, dict), read without its data."""
        info = self.infos[name]
        with self.reading(name), self.zip.open(info) as fp:
            magic = fp.read(8)
            if len(magic) < 8 or not magic.startswith(_NPY_MAGIC):
                raise self.fail(name, "not a .npy array (bad magic)")
            major, minor = magic[6], magic[7]
            if (major, minor) not in ((1, 0), (2, 0), (3, 0)):
                raise self.fail(name, f"unknown .npy format version {major}.{minor}")
            size_bytes = fp.read(2 if major == 1 else 4)
            if len(size_bytes) < (2 if major == 1 else 4):
                raise self.fail(name, "truncated .npy header")
            (length,) = struct.unpack("<H" if major == 1 else "<I", size_bytes)
            if length > _MAX_NPY_HEADER:
                raise self.fail(name, f".npy header of {length} bytes (at most {_MAX_NPY_HEADER})")
            raw = fp.read(length)
        if len(raw) < length:
            raise self.fail(name, "truncated .npy header")
        offset = 8 + len(size_bytes) + length
        try:
            text = raw.decode("utf-8" if major == 3 else "latin1")
            meta = ast.literal_eval(text)
        except Exception as exc:  # literal_eval raises many types on malformed text
            raise self.fail(name, f"malformed .npy header ({type(exc).__name__})") from None
        if not isinstance(meta, dict) or set(meta) != {"descr", "fortran_order", "shape"}:
            raise self.fail(name, "malformed .npy header (expected descr, fortran_order, shape)")
        descr, fortran, shape = meta["descr"], meta["fortran_order"], meta["shape"]
        if not isinstance(descr, str) or not isinstance(fortran, bool):
            raise self.fail(name, "malformed .npy header (descr or fortran_order)")
        if not isinstance(shape, tuple) or not all(
            isinstance(d, int) and not isinstance(d, bool) and d >= 0 for d in shape
        ):
            raise self.fail(name, f"malformed .npy header (shape {shape!r})")
        try:
            dtype = np.dtype(descr)
        except (TypeError, ValueError, SyntaxError):
            raise self.fail(name, f"unknown dtype {descr!r}") from None
        if dtype.hasobject:
            raise self.fail(
                name,
                f"holds Python objects (dtype {descr!r}), which a .face file never does "
                "(facers does not load them)",
            )
        if dtype.fields is not None or dtype.subdtype is not None or dtype.kind not in "uif":
            raise self.fail(name, f"holds {descr!r} values, which a .face file never does")
        nbytes = math.prod(shape) * dtype.itemsize
        return _Header(dtype, tuple(shape), fortran, offset, nbytes)

    def headers(self, version: int) -> tuple[dict[str, _Header], dict[str, int]]:
        """Every member's header checked against the table of ``version`` and the limits;
        the sizes N, T, M they agree on."""
        table = members_of(version)
        for name in self.infos:
            if name not in table:
                raise self.fail(name, f"a version-{version} face file has no such member")
        for m in table.values():
            if m.required and m.name not in self.infos:
                raise self.fail(m.name, "missing")
        groups = {m.group for m in table.values() if m.group}
        for group in groups:
            members = [m.name for m in table.values() if m.group == group]
            have = [n for n in members if n in self.infos]
            if have and len(have) != len(members):
                lacking = ", ".join(n for n in members if n not in self.infos)
                raise self.fail(have[0], f"present without {lacking}")
        out: dict[str, _Header] = {}
        sizes: dict[str, int] = {}
        for m in table.values():
            if m.name not in self.infos:
                continue
            h = self.npy_header(m.name)
            if h.dtype.newbyteorder("<") != np.dtype(m.dtype).newbyteorder("<"):
                raise self.fail(m.name, f"expected {np.dtype(m.dtype)}, got {h.dtype}")
            if len(h.shape) != len(m.shape):
                raise self.fail(
                    m.name, f"expected {len(m.shape)} dimensions, got shape {shape_text(h.shape)}"
                )
            for want, got in zip(m.shape, h.shape, strict=True):
                if isinstance(want, int) and got != want:
                    raise self.fail(
                        m.name, f"expected shape {shape_text(m.shape)}, got {shape_text(h.shape)}"
                    )
                if isinstance(want, str) and want in _SYMBOLS:
                    if got > LIMITS[want]:
                        raise self.fail(
                            m.name,
                            f"claims {got} {_SYMBOLS[want]} (shape {shape_text(h.shape)}), more "
                            f"than the limit of {LIMITS[want]}",
                        )
                    if sizes.setdefault(want, got) != got:
                        raise self.fail(
                            m.name,
                            f"has {got} {_SYMBOLS[want]} where the other members have "
                            f"{sizes[want]} (shape {shape_text(h.shape)})",
                        )
            limit = LIMITS.get(f"{m.kind}_bytes")
            if limit is not None and h.nbytes > limit:
                raise self.fail(m.name, f"holds {h.nbytes} bytes, more than the limit of {limit}")
            stored = self.infos[m.name].file_size - h.offset
            if stored != h.nbytes:
                raise self.fail(
                    m.name,
                    f"its header claims {shape_text(h.shape)} {h.dtype} ({h.nbytes} bytes) but "
                    f"the member holds {stored} bytes of data",
                )
            out[m.name] = h
        if "N" in sizes and sizes["N"] == 0:
            raise self.fail("vertices", "no vertices")
        if "T" in sizes and sizes["T"] == 0:
            raise self.fail("triangles", "no triangles")
        if "K" in sizes and sizes["K"] == 0:
            raise self.fail("prior_weights", "no weights (a face without a prior has no member)")
        if "M" in sizes and sizes["M"] < sizes.get("N", 0):
            raise self.fail("uv", f"{sizes['M']} rows, fewer than the {sizes['N']} vertices")
        return out, sizes

    # -- the data ----------------------------------------------------------------------------

    def data(self, name: str, h: _Header) -> tuple[NDArray[Any], bytes]:
        """A member's data (its size was checked) and its whole ``.npy`` bytes."""
        with self.reading(name), self.zip.open(self.infos[name]) as fp:
            raw = fp.read(h.offset + h.nbytes)
            fp.read(1)  # at the end: the zip's CRC is checked
        if len(raw) != h.offset + h.nbytes:
            raise self.fail(name, "truncated")
        flat = np.frombuffer(raw, h.dtype, offset=h.offset)
        arr = flat.reshape(h.shape[::-1]).T if h.fortran else flat.reshape(h.shape)
        return np.ascontiguousarray(arr, h.dtype.newbyteorder("=")), raw

    def json_member(self, name: str) -> Any:
        h = self.npy_header(name)
        if h.dtype != np.uint8 or len(h.shape) != 1:
            raise self.fail(
                name, f"expected 1-d uint8 (JSON bytes), got {shape_text(h.shape)} {h.dtype}"
            )
        if h.nbytes > LIMITS["json_bytes"]:
            raise self.fail(
                name, f"holds {h.nbytes} bytes, more than the limit of {LIMITS['json_bytes']}"
            )
        if self.infos[name].file_size - h.offset != h.nbytes:
            raise self.fail(name, f"its header claims {h.nbytes} bytes, the member holds others")
        arr, _ = self.data(name, h)
        try:
            return json.loads(arr.tobytes().decode("utf-8"))
        except (UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise self.fail(name, f"not a JSON document ({type(exc).__name__}: {exc})") from None

    def face(self) -> Face:
        self.directory()
        header = self.json_member("header")
        if not isinstance(header, dict) or header.get("format") != FACE_FORMAT:
            got = header.get("format") if isinstance(header, dict) else None
            raise self.fail("header", f"not a {FACE_FORMAT!r} file (format {got!r})")
        version = header.get("version")
        if isinstance(version, bool) or version not in FACE_VERSIONS_READ:
            raise self.fail(
                "header",
                f"unsupported {FACE_FORMAT} version {version!r} (this facers reads "
                f"{', '.join(map(str, FACE_VERSIONS_READ))})",
            )
        headers, sizes = self.headers(int(version))
        digests = self.digests() if "digest" in headers else None
        table = members_of(int(version))
        values: dict[str, NDArray[Any]] = {}
        for name, h in headers.items():
            if name == "digest":
                continue
            arr, raw = self.data(name, h)
            if digests is not None:
                if name not in digests:
                    raise self.fail(name, "not in the file's digest: added after it was written")
                if hashlib.sha256(raw).hexdigest() != digests[name]:
                    raise self.fail(
                        name,
                        "does not match the file's digest: the file was changed after it was "
                        "written",
                    )
            check = table[name].check
            problem = check(arr, sizes) if check is not None else None
            if problem is not None:
                raise self.fail(name, problem)
            values[name] = arr
        if digests is not None:
            lost = sorted(set(digests) - set(headers))
            if lost:
                raise self.fail(lost[0], "missing (the file's digest lists it)")
        return self.build(int(version), header, values, table)

    def digests(self) -> dict[str, str]:
        doc = self.json_member("digest")
        members = doc.get("members") if isinstance(doc, dict) else None
        if (
            not isinstance(doc, dict)
            or doc.get("algorithm") != "sha256"
            or not isinstance(members, dict)
            or not all(isinstance(k, str) and isinstance(v, str) for k, v in members.items())
        ):
            raise self.fail("digest", 'expected {"algorithm": "sha256", "members": {name: hex}}')
        return members

    # -- the face ----------------------------------------------------------------------------

    def build(
        self, version: int, header: dict[str, Any], values: dict[str, NDArray[Any]],
        table: Mapping[str, Member],
    ) -> Face:  # fmt: skip
        vertices = values["vertices"]
        triangles = values["triangles"].astype(np.int64)
        rig = header.get("rig")
        if not isinstance(rig, dict):
            raise self.fail("header", "'rig' must be an object")
        if version <= 3:  # before the one rig writer: no format, version, vertex count
            defaults = {"format": RIG_FORMAT, "version": RIG_VERSION}
            rig = {**defaults, "vertex_count": len(vertices), **rig}
        try:
            head = parse_rig(
                rig, vertices, triangles, source=f"{self.path}: member 'header': rig",
                jaw_weights=values["jaw_weights"], check_lines=False,
            )  # fmt: skip
        except RigError as exc:
            raise FacersIOError(str(exc)) from None
        projection = self.projection(header.get("projection"))
        report = header.get("report", {})
        if not isinstance(report, dict):
            raise self.fail("header", "'report' must be an object")
        pngs = {m.name: values[m.name] for m in table.values()
                if m.kind == "png" and m.name in values}  # fmt: skip
        images = self.decode(pngs)
        photos = {view: images[f"photo_{view}"] for view in PHOTO_VIEWS}
        shapes = {img.shape for img in photos.values()}
        if len(shapes) != 1:
            raise self.fail("photo_left", f"the photos differ in size ({sorted(shapes)})")
        # version 5 keeps the weights in their member (read below); version 4 in the report
        weights = _reported_weights(report) if version <= 4 else None
        face = Face(head, photos, projection, report, prior_weights=weights)
        for m in table.values():
            value = images.get(m.name, values.get(m.name)) if m.attr else None
            if value is not None:
                if value.dtype == np.int32:  # indices are int64 in memory
                    value = value.astype(np.int64)
                setattr(face, m.attr, np.ascontiguousarray(value))
        return face

    def projection(self, obj: Any) -> Projection:
        where = "projection"

        def number(value: Any, what: str, positive: bool = False) -> float:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not ok or not math.isfinite(value) or (positive and value <= 0):
                kind = "a finite number > 0" if positive else "a finite number"
                raise self.fail("header", f"{where}.{what}: expected {kind}, got {value!r}")
            return float(value)

        if not isinstance(obj, dict):
            raise self.fail("header", f"{where}: expected an object, got {type(obj).__name__}")
        for key in ("cols", "rows", "transforms"):
            if not isinstance(obj.get(key), dict):
                raise self.fail("header", f"{where}.{key}: expected an object per view")
        transforms = {}
        for view in PHOTO_VIEWS:
            t = obj["transforms"].get(view)
            if not isinstance(t, dict):
                raise self.fail("header", f"{where}.transforms.{view}: missing")
            transforms[view] = Similarity(
                number(t.get("scale"), f"transforms.{view}.scale", positive=True),
                number(t.get("tx"), f"transforms.{view}.tx"),
                number(t.get("ty"), f"transforms.{view}.ty"),
                number(t.get("angle", 0.0), f"transforms.{view}.angle"),
            )
        return Projection(
            scale=number(obj.get("scale"), "scale", positive=True),
            cols={v: number(obj["cols"].get(v), f"cols.{v}") for v in PHOTO_VIEWS},
            rows={v: number(obj["rows"].get(v), f"rows.{v}") for v in PHOTO_VIEWS},
            transforms=transforms,
        )

    def decode(self, pngs: Mapping[str, NDArray[np.uint8]]) -> dict[str, NDArray[np.uint8]]:
        """The PNG members decoded (in threads: OpenCV releases the GIL), each checked from its
        header first: a PNG, RGB or grey, within :data:`LIMITS`."""
        for name, data in pngs.items():
            w, h = self.png_size(name, data)
            if w * h > LIMITS["png_pixels"] or max(w, h) > MAX_OUTPUT_SIDE:
                raise self.fail(
                    name,
                    f"a PNG of {w} x {h} pixels, more than the limit of {MAX_OUTPUT_SIDE} a "
                    f"side and {LIMITS['png_pixels']} pixels",
                )

        def one(item: tuple[str, NDArray[np.uint8]]) -> tuple[str, Any]:
            name, data = item
            try:
                img = cv2.imdecode(data, cv2.IMREAD_COLOR)
            except cv2.error:
                img = None
            if img is None:
                return name, None
            return name, np.ascontiguousarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB))

        workers = min(len(pngs), os.cpu_count() or 1)
        if workers > 1 and sum(d.size for d in pngs.values()) > 2**21:  # big photos: threads
            with ThreadPoolExecutor(max_workers=workers) as pool:
                out = dict(pool.map(one, pngs.items()))
        else:
            out = dict(map(one, pngs.items()))
        for name, img in out.items():
            if img is None:
                raise self.fail(name, "not a decodable PNG image")
        return out

    def png_size(self, name: str, data: NDArray[np.uint8]) -> tuple[int, int]:
        raw = data[:24].tobytes()
        if len(raw) < 24 or raw[:8] != b"\x89PNG\r\n\x1a\n" or raw[12:16] != b"IHDR":
            raise self.fail(name, "not a PNG image")
        w, h = struct.unpack(">II", raw[16:24])
        return int(w), int(h)


def _reported_weights(report: Mapping[str, Any]) -> NDArray[np.float64] | None:
    """The prior's weights as a version-4 file kept them, in the report (rounded), if they are
    a list of finite numbers; a version-5 file's typed member replaces them."""
    prior = report.get("prior")
    weights = prior.get("weights") if isinstance(prior, Mapping) else None
    if not isinstance(weights, list) or not 0 < len(weights) <= LIMITS["K"]:
        return None
    if not all(isinstance(w, (int, float)) and not isinstance(w, bool) for w in weights):
        return None
    out = np.asarray(weights, np.float64)
    return out if bool(np.all(np.abs(out) <= MAX_PRIOR_WEIGHT)) else None


def shape_text(shape: tuple[int | str, ...]) -> str:
    """``(10, 3)``, ``(N, 3)``, ``(5,)``."""
    inner = ", ".join(str(d) for d in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"
