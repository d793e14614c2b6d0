"""Seeded mutations of a ``.face`` file, for the fuzz test of :func:`facers.load`
(``tests/test_bad_input_load.py``) and its long run (``benches/fuzz_load.py``), issue 23.

:func:`small_face` builds a small textured face without a fit (the generic head, 200² photos, a
64² texture) and :func:`mutate` returns one corrupted copy of a file's bytes and the kind of
corruption. The kinds:

- **raw** edits of the bytes as they are (flipped bits, random bytes, a truncation, bytes
  inserted, a zip header's field): the zip's CRCs or structure catch most;
- **member** edits of one member's ``.npy`` bytes, re-zipped with valid CRCs (random bytes
  in its data or header, a changed shape or dtype in its header, a truncation, the member
  dropped, doubled or renamed, a JSON member's document edited): the file's digest must catch
  those the structure checks do not;
- **redigested** edits that also rewrite the digest to match (what an editing tool that knows
  the format would write), of a kind that makes the file invalid (a NaN or huge vertex, an
  index out of range, a jaw weight or uv outside [0, 1], a header claiming other sizes, a rig
  naming a vertex that does not exist): the value checks must catch every one.

The contract: :func:`facers.load` of a mutated file raises :class:`facers.FacersIOError` or
returns a face equal to the original (:func:`same_face`); a ``redigested`` file always raises.
"""

from __future__ import annotations

import hashlib
import io
import json
import random
import re
import warnings
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import facers
import numpy as np
from facers.face import Face
from facers.projection import PHOTO_VIEWS, Projection, Similarity

__all__ = ["KINDS", "mutate", "same_face", "small_face"]

KINDS = ("raw", "member", "redigested")


def plain_projection(scale: float, col: float, row: float) -> Projection:
    """Orthographic cameras of ``scale`` pixels per model unit, the model origin at pixel
    (``col``, ``row``) in every view, no further transform: a test's known projection."""
    ident = Similarity(1.0, 0.0, 0.0, 0.0)
    return Projection(
        scale=scale,
        cols={v: col for v in PHOTO_VIEWS},
        rows={v: row for v in PHOTO_VIEWS},
        transforms={v: ident for v in PHOTO_VIEWS},
    )


def small_face() -> Face:
    """A textured face built without a fit: the generic head, 200 x 200 photos (a gradient and
    noise, so the PNGs are not trivial), a 64 x 64 texture with per-vertex uv."""
    head = facers.load_generic()
    rng = np.random.default_rng(7)
    photos = {v: rng.integers(0, 256, (200, 200, 3), dtype=np.uint8) for v in PHOTO_VIEWS}
    projection = plain_projection(80.0, 100.0, 100.0)
    # prior weights with 6 decimals, as a version-4 file's report keeps them: older versions
    # (weights in the report only) load the same face
    weights = np.round(np.random.default_rng(8).normal(size=100), 6)
    report = {"notes": ["a fuzz fixture"], "sigma": 0.08,
              "prior": {"model": "ict", "weights": weights.tolist()}}  # fmt: skip
    face = Face(head, photos, projection, report, prior_weights=weights)
    v = head.vertices
    lo, hi = v.min(axis=0), v.max(axis=0)
    face.uv = np.ascontiguousarray(((v[:, :2] - lo[:2]) / (hi[:2] - lo[:2])).astype(np.float32))
    face.uv_triangles = np.asarray(head.triangles, np.int64)
    face.texture = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    return face


def same_face(a: Face, b: Face) -> bool:
    """Whether two faces hold the same data (every array, the rig, projection and report)."""
    arrays = ("vertices", "triangles", "texture", "uv", "uv_triangles", "prior_weights")
    for name in arrays:
        x, y = getattr(a, name), getattr(b, name)
        if (x is None) != (y is None) or (x is not None and not np.array_equal(x, y)):
            return False
    if not np.array_equal(a.jaw.weights, b.jaw.weights):
        return False
    if any(not np.array_equal(a.photos[v], b.photos[v]) for v in PHOTO_VIEWS):
        return False
    if a.projection != b.projection or a.report != b.report:
        return False
    if a.landmarks.keys() != b.landmarks.keys() or a.feature_lines.keys() != b.feature_lines.keys():
        return False
    if any(not np.array_equal(a.landmarks[k], b.landmarks[k]) for k in a.landmarks):
        return False
    if any(not np.array_equal(a.feature_lines[k], b.feature_lines[k]) for k in a.feature_lines):
        return False
    return (
        repr(a.muscle_specs) == repr(b.muscle_specs)
        and a.feature_line_closed == b.feature_line_closed
    )


# --- the archive ---------------------------------------------------------------------------


_CACHE: dict[bytes, dict[str, bytes]] = {}


def _members(data: bytes) -> dict[str, bytes]:
    """The members of the (unmutated) file ``data``: name -> bytes (a fresh dict, cached)."""
    key = hashlib.sha256(data).digest()
    if key not in _CACHE:
        with zipfile.ZipFile(io.BytesIO(data)) as z:
            _CACHE[key] = {i.filename: z.read(i) for i in z.infolist()}
    return dict(_CACHE[key])


def _zip(members: list[tuple[str, bytes]]) -> bytes:
    buf = io.BytesIO()
    with warnings.catch_warnings(), zipfile.ZipFile(buf, "w", zipfile.ZIP_STORED) as z:
        warnings.simplefilter("ignore", UserWarning)  # a doubled member's "Duplicate name"
        for name, payload in members:
            z.writestr(zipfile.ZipInfo(name, date_time=(1980, 1, 1, 0, 0, 0)), payload)
    return buf.getvalue()


def _npy(array: np.ndarray[Any, Any]) -> bytes:
    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.ascontiguousarray(array), allow_pickle=False)
    return buf.getvalue()


def file_members(data: bytes) -> dict[str, bytes]:
    """The members of a ``.face`` file's bytes ``data``: name (without ``.npy``) -> bytes."""
    with zipfile.ZipFile(io.BytesIO(data)) as z:
        return {i.filename[:-4]: z.read(i) for i in z.infolist()}


def npy(array: Any) -> bytes:
    """``array`` as a ``.npy`` member's bytes."""
    return _npy(np.asarray(array))


def write_members(path: Path, members: dict[str, bytes], *, redigest: bool = False) -> Path:
    """A ``.face`` file at ``path`` holding ``members`` (valid CRCs); ``redigest``: its digest
    member rewritten to match the others."""
    if redigest and "digest" in members:
        sums = {n: hashlib.sha256(p).hexdigest() for n, p in members.items() if n != "digest"}
        doc = json.dumps({"algorithm": "sha256", "members": sums}).encode()
        members = {**members, "digest": npy(np.frombuffer(doc, np.uint8))}
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED) as z:
        for name, payload in members.items():
            z.writestr(f"{name}.npy", payload)
    return path


def _array(payload: bytes) -> np.ndarray[Any, Any]:
    return np.lib.format.read_array(io.BytesIO(payload), allow_pickle=False)


def _json(payload: bytes) -> Any:
    return json.loads(_array(payload).tobytes().decode("utf-8"))


def _json_npy(obj: Any) -> bytes:
    return _npy(np.frombuffer(json.dumps(obj).encode("utf-8"), np.uint8))


def _redigest(members: dict[str, bytes]) -> dict[str, bytes]:
    digests = {
        n[:-4]: hashlib.sha256(p).hexdigest() for n, p in members.items() if n != "digest.npy"
    }
    return {**members, "digest.npy": _json_npy({"algorithm": "sha256", "members": digests})}


def _npy_header_end(payload: bytes) -> int:
    major = payload[6]
    size = (
        int.from_bytes(payload[8:10], "little")
        if major == 1
        else int.from_bytes(payload[8:12], "little")
    )
    return (10 if major == 1 else 12) + size


# --- raw edits --------------------------------------------------------------------------------


def _raw(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    b = bytearray(data)
    what = rng.choice(("flip", "bytes", "truncate", "insert", "zip header", "tail"))
    if what == "flip":
        for _ in range(rng.randint(1, 4)):
            i = rng.randrange(len(b))
            b[i] ^= 1 << rng.randrange(8)
    elif what == "bytes":
        i = rng.randrange(len(b))
        for k in range(rng.randint(1, 16)):
            if i + k < len(b):
                b[i + k] = rng.randrange(256)
    elif what == "truncate":
        del b[rng.randrange(len(b)) :]
    elif what == "insert":
        i = rng.randrange(len(b))
        b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
    elif what == "zip header":
        # A field of a local or central header (sizes, offsets, name lengths, flags).
        sig = rng.choice((b"PK\x03\x04", b"PK\x01\x02", b"PK\x05\x06"))
        spots = [m.start() for m in re.finditer(re.escape(sig), data)]
        if spots:
            i = rng.choice(spots) + rng.randrange(4, 30)
            if i + 4 <= len(b):
                b[i : i + 4] = rng.randrange(2**32).to_bytes(4, "little")
    else:  # the end of the file (the central directory)
        i = len(b) - rng.randint(1, min(200, len(b)))
        b[i] = rng.randrange(256)
    return bytes(b), f"raw {what}"


# --- member edits -----------------------------------------------------------------------------


def _edit_header_dict(payload: bytes, rng: random.Random) -> bytes:
    """A member's ``.npy`` header dict rewritten: another shape, dtype or order."""
    end = _npy_header_end(payload)
    arr_shape = _array(payload).shape
    choice = rng.choice(("shape", "huge", "dtype", "fortran", "garbage", "object"))
    if choice == "shape":
        shape = tuple(max(0, d + rng.choice((-1, 1))) for d in arr_shape) or (1,)
        text = f"{{'descr': '<f4', 'fortran_order': False, 'shape': {shape}, }}"
    elif choice == "huge":
        rows = 10 ** rng.randint(9, 19)
        text = f"{{'descr': '<f4', 'fortran_order': False, 'shape': ({rows}, 3), }}"
    elif choice == "dtype":
        descr = rng.choice(
            ("<f8", "<i8", "|u1", "<c8", "|b1", "<U4", "|V8", "O", "<m8", "[('a', '<f4')]")
        )
        text = f"{{'descr': {descr!r}, 'fortran_order': False, 'shape': {arr_shape}, }}"
    elif choice == "fortran":
        text = f"{{'descr': '<f4', 'fortran_order': True, 'shape': {arr_shape}, }}"
    elif choice == "object":
        text = f"{{'descr': '|O', 'fortran_order': False, 'shape': {arr_shape}, }}"
    else:
        text = rng.choice(
            ("{", "[1, 2]", "{'descr': 1}", "__import__('os')", "{'a': " * 50, "\x00\xff")
        )
    body = text.encode("latin1")
    body += b" " * ((-(10 + len(body) + 1)) % 64) + b"\n"
    return b"\x93NUMPY\x01\x00" + len(body).to_bytes(2, "little") + body + payload[end:]


def _edit_json(doc: Any, rng: random.Random) -> Any:
    """A JSON member's document with one key removed, replaced or added somewhere inside."""
    paths: list[tuple[Any, Any]] = []

    def walk(node: Any) -> None:
        if isinstance(node, dict):
            for k, v in node.items():
                paths.append((node, k))
                walk(v)
        elif isinstance(node, list):
            for i, v in enumerate(node[:8]):
                paths.append((node, i))
                walk(v)

    walk(doc)
    if not paths:
        return rng.choice((None, 1, "x", []))
    node, key = rng.choice(paths)
    action = rng.choice(("delete", "replace", "replace", "type"))
    if action == "delete" and isinstance(node, dict):
        del node[key]
    elif action == "type":
        node[key] = rng.choice((None, "x", [], {}, True))
    else:
        node[key] = rng.choice((-1, 0, 10**9, -(10**18), 1e308, 0.5, float("nan"), "a", [0, 1]))
    return doc


def _member(data: bytes, rng: random.Random, redigest: bool) -> tuple[bytes, str]:
    members = _members(data)
    names = [n for n in members if not (redigest and n == "digest.npy")]
    name = rng.choice(names)
    payload = members[name]
    end = _npy_header_end(payload)
    what = rng.choice(("data bytes", "header dict", "truncate", "drop", "double", "rename", "json"))
    if what == "json" and name not in ("header.npy", "digest.npy"):
        what = "data bytes"
    if what == "data bytes" and len(payload) > end:
        b = bytearray(payload)
        for _ in range(rng.randint(1, 8)):
            b[rng.randrange(end, len(b))] = rng.randrange(256)
        members[name] = bytes(b)
    elif what == "header dict":
        members[name] = _edit_header_dict(payload, rng)
    elif what == "truncate":
        members[name] = payload[: rng.randrange(len(payload))]
    elif what == "json":
        members[name] = _json_npy(_edit_json(_json(payload), rng))
    out = list(members.items())
    if what == "drop":
        out = [(n, p) for n, p in out if n != name]
    elif what == "double":
        out.append((name, payload))
    elif what == "rename":
        new = rng.choice(("vertex.npy", "x", name[:-4], "../evil.npy", name.upper()))
        out = [(new if n == name else n, p) for n, p in out]
    if redigest:
        out = list(_redigest(dict(out)).items())
    return _zip(out), f"member {name} {what}"


# --- re-digested invalid edits ----------------------------------------------------------------


def _set(members: dict[str, bytes], name: str, fn: Callable[[np.ndarray[Any, Any]], Any]) -> None:
    arr = _array(members[name]).copy()
    out = fn(arr)
    members[name] = _npy(arr if out is None else out)


def _invalid(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    members = _members(data)
    n = len(_array(members["vertices.npy"]))
    m = len(_array(members["uv.npy"]))

    def at(arr: np.ndarray[Any, Any], value: Any) -> None:
        arr.flat[rng.randrange(arr.size)] = value

    def header(fn: Callable[[dict[str, Any]], None]) -> None:
        doc = _json(members["header.npy"])
        fn(doc)
        members["header.npy"] = _json_npy(doc)

    def landmark(doc: dict[str, Any]) -> None:
        name = rng.choice(sorted(doc["rig"]["landmarks"]))
        doc["rig"]["landmarks"][name] = rng.choice((n, -1, 10**9, 2**63, 1.5, "x"))

    def line(doc: dict[str, Any]) -> None:
        entry = doc["rig"]["feature_lines"][rng.choice(sorted(doc["rig"]["feature_lines"]))]
        entry["vertices"][0] = rng.choice((n, -1, 10**9))

    def scale(doc: dict[str, Any]) -> None:
        doc["projection"]["scale"] = rng.choice((0, -1.0, "1"))

    edits: dict[str, Callable[[], None]] = {
        "vertex nan": lambda: _set(members, "vertices.npy", lambda a: at(a, np.nan)),
        "vertex inf": lambda: _set(members, "vertices.npy", lambda a: at(a, -np.inf)),
        "vertex 1e30": lambda: _set(members, "vertices.npy", lambda a: at(a, 1e30)),
        "triangle index": lambda: _set(
            members, "triangles.npy", lambda a: at(a, rng.choice((n, -1, 2**31 - 1)))
        ),
        "uv triangle index": lambda: _set(
            members, "uv_triangles.npy", lambda a: at(a, rng.choice((m, -5)))
        ),
        "jaw weight": lambda: _set(
            members, "jaw_weights.npy", lambda a: at(a, rng.choice((np.inf, -0.5, 2.0, np.nan)))
        ),
        "uv": lambda: _set(members, "uv.npy", lambda a: at(a, rng.choice((1.5, -0.1, np.nan)))),
        "prior weight": lambda: _set(
            members, "prior_weights.npy", lambda a: at(a, rng.choice((np.nan, np.inf, 1e9)))
        ),
        "prior weights 2-d": lambda: _set(members, "prior_weights.npy", lambda a: a[:, None]),
        "prior weights empty": lambda: _set(members, "prior_weights.npy", lambda a: a[:0]),
        "vertices fewer": lambda: _set(members, "vertices.npy", lambda a: a[:-1]),
        "uv fewer": lambda: _set(members, "uv.npy", lambda a: a[: n - 1]),
        "triangles 2 columns": lambda: _set(members, "triangles.npy", lambda a: a[:, :2]),
        "landmark": lambda: header(landmark),
        "feature line": lambda: header(line),
        "projection scale": lambda: header(scale),
        "version": lambda: header(lambda d: d.update(version=rng.choice((0, 7, 99, "6", None)))),
        "format": lambda: header(lambda d: d.update(format="facers-rig")),
        "photo not png": lambda: _set(members, "photo_left.npy", lambda a: a[::-1].copy()),
        "photo size": lambda: _set(
            members,
            "photo_right.npy",
            lambda a: cv2.imencode(".png", np.zeros((50, 60, 3), np.uint8))[1].reshape(-1),
        ),
    }
    what = rng.choice(sorted(edits))
    edits[what]()
    return _zip(list(_redigest(members).items())), f"redigested {what}"


def mutate(data: bytes, rng: random.Random) -> tuple[bytes, str, str]:
    """One corrupted copy of ``data`` (a ``.face`` file's bytes): (bytes, kind, description)."""
    kind = rng.choice(KINDS)
    if kind == "raw":
        out, what = _raw(data, rng)
    elif kind == "member":
        out, what = _member(data, rng, redigest=False)
    else:
        out, what = _invalid(data, rng)
    return out, kind, what
