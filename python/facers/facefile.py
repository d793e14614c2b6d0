"""The ``.face`` file: one self-contained file per fitted face (:meth:`facers.Face.save`,
:func:`load`).

Format
------
An uncompressed-member NumPy ``.npz`` archive (a zip), written with ``allow_pickle=False`` and
read the same way (no pickle anywhere). Members:

``header``            uint8, the UTF-8 bytes of a JSON object: ``"format": "facers-face"``,
                      ``"version": 3``, ``"rig"`` (feature lines, their views and closure,
                      landmarks, muscles as in the rig JSON of :mod:`facers.head`, jaw pivot),
                      ``"projection"`` (scale; cols and rows per view; ``"transforms"``
                      per view, original → normalized: scale, tx, ty, angle) and ``"report"``
``vertices``          (N, 3) float32
``triangles``         (T, 3) int64
``jaw_weights``       (N,) float32
``photo_front`` …     uint8, PNG-encoded normalized photos (``photo_left``, ``photo_right``)
``texture``           uint8, the PNG-encoded texture mosaic (only for a textured face)
``uv``                (M, 2) float32 texture coordinates, M ≥ N (with ``texture``)
``uv_triangles``      (T, 3) int64 per-corner indices into ``uv`` (with ``texture``)

Version 2 added the three texture members; version 3 the photo transforms' ``angle`` (a
profile turned to the profiles' mean pitch). Versions 1 and 2 (no texture, no angle) are still
read. :func:`load` checks the format name, the version, every member's presence, dtype and
shape, and raises :class:`facers.FacersIOError` naming the file otherwise.
"""

from __future__ import annotations

import json
import os
import zipfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ._io import atomic_outputs, output_path
from .errors import FacersIOError, InputError
from .face import Face
from .head import Head, Jaw, MuscleSpec, rig_document
from .projection import PHOTO_VIEWS, Projection

__all__ = ["FACE_FORMAT", "FACE_VERSION", "FACE_VERSIONS_READ", "load", "png_many", "save"]

FACE_FORMAT = "facers-face"
FACE_VERSION = 3
#: The versions :func:`load` reads.
FACE_VERSIONS_READ = (1, 2, 3)


def save(face: Face, path: str | os.PathLike[str]) -> Path:
    """Write ``face`` to ``path`` (format in the module docstring), atomically; returns the
    path (:meth:`facers.Face.save`)."""
    target = output_path(path)
    with atomic_outputs(target) as (tmp,):
        write_face(face, tmp)
    return target


#: zlib level of the PNGs facers fit writes (photos and texture in the .face, overlays): 1 is
#: 25 % faster than OpenCV's default 3 at 1350² for 7 % larger files.
PNG_LEVEL = 1


def _png(
    image: NDArray[np.uint8], what: str = "a photo", level: int = PNG_LEVEL
) -> NDArray[np.uint8]:
    """An RGB image as PNG bytes (zlib ``level``)."""
    bgr = cv2.cvtColor(image, cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".png", bgr, [cv2.IMWRITE_PNG_COMPRESSION, level])
    if not ok:
        raise FacersIOError(f"cannot PNG-encode {what}")
    return np.asarray(data, np.uint8).reshape(-1)


def png_many(
    images: Mapping[str, NDArray[np.uint8]], level: int = PNG_LEVEL
) -> dict[str, NDArray[np.uint8]]:
    """:func:`_png` of several images at once: OpenCV releases the GIL while it encodes, so a
    thread per core encodes them in parallel (the face file's photos and texture, overlays)."""
    from concurrent.futures import ThreadPoolExecutor

    workers = max(1, min(len(images), os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = {k: pool.submit(_png, img, k, level) for k, img in images.items()}
        return {k: f.result() for k, f in futures.items()}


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
    arrays: dict[str, NDArray[Any]] = {
        "header": np.frombuffer(json.dumps(header).encode("utf-8"), np.uint8),
        "vertices": np.asarray(face.vertices, np.float32),
        "triangles": np.asarray(face.triangles, np.int64),
        "jaw_weights": np.asarray(face.jaw.weights, np.float32),
    }
    images = {f"photo_{view}": face.photos[view] for view in PHOTO_VIEWS}
    textured = face.texture is not None and face.uv is not None
    if face.texture is not None and textured:
        images["texture"] = face.texture
    done = dict(encoded or {})
    arrays.update({k: done[k] for k in images if k in done})
    arrays.update(png_many({k: img for k, img in images.items() if k not in done}))
    if textured:
        n = face.n_vertices
        corners = face.uv_triangles if face.uv_triangles is not None else face.triangles
        arrays["uv"] = np.asarray(face.uv, np.float32)
        arrays["uv_triangles"] = np.asarray(corners, np.int64)
        if len(arrays["uv"]) < n:
            raise InputError(f"face.uv: expected at least {n} rows (one per vertex)")
    with open(path, "wb") as fh:  # a file object: numpy does not append ".npz"
        np.savez(fh, allow_pickle=False, **arrays)


def load(path: str | os.PathLike[str]) -> Face:
    """Read a face written by :meth:`Face.save`.

    Raises
    ------
    FacersIOError
        The file is missing or unreadable, not a ``.face`` archive, of another format or
        version, truncated, or a member is missing or malformed (the message names the file).
    """
    p = Path(path)
    members = _read_members(p)
    if "header" not in members:
        raise FacersIOError(
            f"{p}: not a facers face file (a zip archive without a face header); a .face file "
            "is the archive that facers fit and Face.save write"
        )
    try:
        return _parse_face(members)
    except FacersIOError as exc:
        raise FacersIOError(f"{p}: {exc}") from None
    except (KeyError, TypeError, ValueError, IndexError) as exc:
        raise FacersIOError(f"{p}: malformed face file ({type(exc).__name__}: {exc})") from None


#: What a file that is not a .face file most likely is, by its first bytes.
_SIGNATURES = (
    (b"\x89PNG", "a PNG image"), (b"\xff\xd8", "a JPEG image"),
    (b"\x93NUMPY", "a NumPy .npy array"), (b"\x80", "a Python pickle"),
    (b"glTF", "a glTF binary (.glb)"), (b"{", "a JSON file"),
)  # fmt: skip


def _read_members(p: Path) -> dict[str, NDArray[Any]]:
    """Every member of the archive ``p``, or a :class:`FacersIOError` saying what the file is
    instead (never numpy's advice to unpickle: a ``.face`` file holds no Python objects)."""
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
    try:
        with open(p, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except ValueError as exc:
        if "pickle" in str(exc) or "Object arrays" in str(exc):
            raise FacersIOError(
                f"{p}: not a facers face file: a member holds Python objects, which a .face "
                "file never does (facers does not load them)"
            ) from None
        raise FacersIOError(f"{p}: not a readable facers face file ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile, KeyError) as exc:
        raise FacersIOError(f"{p}: not a readable facers face file ({exc})") from None


def _member(members: Mapping[str, NDArray[Any]], name: str, dtype: Any, ndim: int) -> Any:
    if name not in members:
        raise FacersIOError(f"missing member {name!r}")
    a = members[name]
    if a.dtype != np.dtype(dtype) or a.ndim != ndim:
        raise FacersIOError(
            f"member {name!r}: expected {ndim}-d {np.dtype(dtype)}, got {a.ndim}-d {a.dtype}"
        )
    return a


def _parse_face(members: Mapping[str, NDArray[Any]]) -> Face:
    raw = _member(members, "header", np.uint8, 1)
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FacersIOError(f"header is not JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != FACE_FORMAT:
        got = header.get("format") if isinstance(header, dict) else None
        raise FacersIOError(f"not a {FACE_FORMAT!r} file (format {got!r})")
    if header.get("version") not in FACE_VERSIONS_READ:
        raise FacersIOError(
            f"unsupported {FACE_FORMAT} version {header.get('version')!r} (this facers reads "
            f"{', '.join(map(str, FACE_VERSIONS_READ))})"
        )
    v = _member(members, "vertices", np.float32, 2)
    t = _member(members, "triangles", np.int64, 2)
    w = _member(members, "jaw_weights", np.float32, 1)
    n = len(v)
    if v.shape[1] != 3 or t.shape[1] != 3 or len(w) != n:
        raise FacersIOError(f"inconsistent shapes: vertices {v.shape}, triangles {t.shape}")
    if t.size and (t.min() < 0 or t.max() >= n):
        raise FacersIOError("triangles index outside the vertices")
    rig = header["rig"]
    lines = {k: np.asarray(e["vertices"], np.int64) for k, e in rig["feature_lines"].items()}
    for k, ids in lines.items():
        if ids.size and (ids.min() < 0 or ids.max() >= n):
            raise FacersIOError(f"feature line {k!r} indexes outside the vertices")
    muscles = [
        MuscleSpec(**{**m, "skin": tuple(m["skin"]), "bone": tuple(m["bone"])})
        for m in rig["muscles"]
    ]
    head = Head(
        v, t, lines,
        {k: tuple(e["views"]) for k, e in rig["feature_lines"].items()},
        {k: bool(e["closed"]) for k, e in rig["feature_lines"].items()},
        {k: int(i) for k, i in rig["landmarks"].items()},
        muscles,
        Jaw(pivot=np.asarray(rig["jaw"]["pivot"], np.float64), weights=w),
    )  # fmt: skip
    proj = Projection.from_json(header["projection"])
    photos: dict[str, NDArray[np.uint8]] = {}
    for view in PHOTO_VIEWS:
        data = _member(members, f"photo_{view}", np.uint8, 1)
        img = cv2.imdecode(data, cv2.IMREAD_COLOR)
        if img is None:
            raise FacersIOError(f"photo_{view} is not a PNG image")
        photos[view] = np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), np.uint8)
    report = header.get("report", {})
    if not isinstance(report, dict):
        raise FacersIOError("header: 'report' must be an object")
    face = Face(head, photos, proj, report)
    if "texture" in members:
        _parse_texture(face, members)
    elif "uv" in members or "uv_triangles" in members:
        raise FacersIOError("uv without a texture")
    return face


def _parse_texture(face: Face, members: Mapping[str, NDArray[Any]]) -> None:
    data = _member(members, "texture", np.uint8, 1)
    img = cv2.imdecode(data, cv2.IMREAD_COLOR)
    if img is None:
        raise FacersIOError("texture is not a PNG image")
    uv = _member(members, "uv", np.float32, 2)
    corners = _member(members, "uv_triangles", np.int64, 2)
    if uv.shape[1] != 2 or len(uv) < face.n_vertices:
        raise FacersIOError(f"uv: expected (M >= {face.n_vertices}, 2), got {uv.shape}")
    if not np.isfinite(uv).all():
        raise FacersIOError("uv holds non-finite values")
    if corners.shape != face.triangles.shape:
        raise FacersIOError(
            f"uv_triangles: expected shape {face.triangles.shape}, got {corners.shape}"
        )
    if corners.size and (corners.min() < 0 or corners.max() >= len(uv)):
        raise FacersIOError("uv_triangles index outside uv")
    face.texture = np.asarray(cv2.cvtColor(img, cv2.COLOR_BGR2RGB), np.uint8)
    face.uv = np.ascontiguousarray(uv)
    face.uv_triangles = np.ascontiguousarray(corners)
