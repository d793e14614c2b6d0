"""Bad ``.face`` files (issue 23): :func:`facers.load` trusts nothing in a file.

Two suites:

- **cases** (the table machinery of ``bad_input.py``): each corruption the issue lists and the
  like (a member claiming (10¹⁰, 3), a broken magic or header, NaN vertices, infinite jaw
  weights, landmark and muscle indices of 10⁹, content edited with valid CRCs, files that are
  not ``.face`` files at all), each a :class:`facers.FacersIOError` whose message starts with
  the file and names the member;
- **fuzz**: 2 000 seeded mutations (``face_mutations.py``: raw bytes, members re-zipped with
  valid CRCs, invalid edits with a matching digest): every load raises ``FacersIOError``
  naming the file, or returns a face equal to the original. ``benches/fuzz_load.py`` runs
  10 000 and more.
"""

from __future__ import annotations

import functools
import io
import json
import random
import tempfile
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import Any

import facers
import numpy as np
import pytest
from bad_input import Case, check
from face_mutations import file_members as _members
from face_mutations import mutate, same_face, small_face
from face_mutations import npy as _npy
from face_mutations import write_members as _write
from facers import FacersIOError
from facers.face import Face

FUZZ_SEEDS = range(8)
FUZZ_PER_SEED = 250  # 8 x 250 = 2 000 mutations


@functools.cache
def _good() -> tuple[Face, bytes]:
    """The small face and its saved bytes (built once)."""
    face = small_face()
    with tempfile.TemporaryDirectory() as tmp:
        path = face.save(Path(tmp) / "good.face")
        return face, path.read_bytes()


@pytest.fixture(scope="module")
def face() -> Face:
    return _good()[0]


@pytest.fixture(scope="module")
def saved() -> bytes:
    return _good()[1]


# --- the archive, edited ----------------------------------------------------------------------


def _array(payload: bytes) -> Any:
    return np.lib.format.read_array(io.BytesIO(payload), allow_pickle=False)


def _edit(
    name: str, fn: Callable[[Any], Any], *, redigest: bool = True
) -> Callable[[bytes, Path], Path]:
    """A corruption: member ``name``'s array through ``fn`` (which returns the new array or
    edits in place and returns None)."""

    def make(data: bytes, path: Path) -> Path:
        members = _members(data)
        arr = _array(members[name]).copy()
        out = fn(arr)
        members[name] = _npy(arr if out is None else out)
        return _write(path, members, redigest=redigest)

    return make


def _edit_header(fn: Callable[[dict[str, Any]], None]) -> Callable[[bytes, Path], Path]:
    def make(data: bytes, path: Path) -> Path:
        members = _members(data)
        doc = json.loads(_array(members["header"]).tobytes())
        fn(doc)
        members["header"] = _npy(np.frombuffer(json.dumps(doc).encode(), np.uint8))
        return _write(path, members, redigest=True)

    return make


def _raw_npy(name: str, header: bytes, body: bytes = b"") -> Callable[[bytes, Path], Path]:
    """Member ``name`` replaced by a hand-made ``.npy``: ``header`` (the dict's text), ``body``."""

    def make(data: bytes, path: Path) -> Path:
        members = _members(data)
        pad = header + b" " * ((-(10 + len(header) + 1)) % 64) + b"\n"
        members[name] = b"\x93NUMPY\x01\x00" + len(pad).to_bytes(2, "little") + pad + body
        return _write(path, members, redigest=True)

    return make


def _bytes(fn: Callable[[bytes], bytes]) -> Callable[[bytes, Path], Path]:
    def make(data: bytes, path: Path) -> Path:
        path.write_bytes(fn(data))
        return path

    return make


def _set_at(value: Any, index: int = 7) -> Callable[[Any], None]:
    def fn(a: Any) -> None:
        a.flat[index] = value

    return fn


def _landmark(value: Any) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        doc["rig"]["landmarks"][sorted(doc["rig"]["landmarks"])[0]] = value

    return fn


def _muscle(value: Any) -> Callable[[dict[str, Any]], None]:
    def fn(doc: dict[str, Any]) -> None:
        muscles = doc["rig"]["muscles"]
        first = muscles[0] if isinstance(muscles, list) else muscles[sorted(muscles)[0]]
        key = next(k for k in first if "vert" in k or "index" in k)
        first[key] = value if not isinstance(first[key], list) else [value] * len(first[key])

    return fn


def _pop(key: str) -> Callable[[dict[str, Any]], None]:
    return lambda doc: doc.pop(key)


# (id, corruption, member the message names, pattern the message matches)
CORRUPTIONS: list[tuple[str, Callable[[bytes, Path], Path], str, str]] = [
    ("not there", lambda data, p: p, "", "no such file"),
    ("a folder", lambda data, p: (p.mkdir(), p)[1], "", "directory"),
    ("empty", _bytes(lambda d: b""), "", "empty"),
    ("a PNG", _bytes(lambda d: b"\x89PNG\r\n\x1a\n" + d[:100]), "", "PNG"),
    ("a pickle", _bytes(lambda d: b"\x80\x04\x95" + d[:100]), "", "pickle"),
    ("truncated to half", _bytes(lambda d: d[: len(d) // 2]), "", ""),
    ("truncated to 100 bytes", _bytes(lambda d: d[:100]), "", ""),
    ("the central directory cut", _bytes(lambda d: d[:-30]), "", ""),
    ("a zip of something else", lambda data, p: _write(p, {"x": _npy(np.zeros(3))}), "", "header"),
    (
        "vertices claim 1e10 rows",
        _raw_npy(
            "vertices", b"{'descr': '<f4', 'fortran_order': False, 'shape': (10000000000, 3), }"
        ),
        "vertices",
        "limit",
    ),
    (
        "vertices claim 2^62 rows",
        _raw_npy(
            "vertices",
            b"{'descr': '<f4', 'fortran_order': False, 'shape': (4611686018427387904, 3), }",
        ),
        "vertices",
        "limit",
    ),
    (
        "triangles claim more than held",
        _raw_npy(
            "triangles",
            b"{'descr': '<i4', 'fortran_order': False, 'shape': (100, 3), }",
            b"\0" * 12,
        ),
        "triangles",
        "bytes",
    ),
    (
        "vertices bad magic",
        lambda d, p: _write(
            p,
            {**_members(d), "vertices": b"\x93NUMPX" + _members(d)["vertices"][6:]},
            redigest=True,
        ),
        "vertices",
        "magic",
    ),
    (
        "vertices broken header",
        _raw_npy("vertices", b"{'descr': '<f4', 'fortran_order': False, 'shape': (3,"),
        "vertices",
        "malformed",
    ),
    (
        "vertices header code",
        _raw_npy("vertices", b"__import__('os').system('true')"),
        "vertices",
        "malformed",
    ),
    ("vertices header deep", _raw_npy("vertices", b"[" * 5000), "vertices", "malformed"),
    (
        "vertices object dtype",
        _raw_npy("vertices", b"{'descr': '|O', 'fortran_order': False, 'shape': (3,), }"),
        "vertices",
        "Python objects",
    ),
    ("vertices float64", _edit("vertices", lambda a: a.astype(np.float64)), "vertices", "float32"),
    (
        "vertices 4 columns",
        _edit("vertices", lambda a: np.zeros((len(a), 4), np.float32)),
        "vertices",
        "shape",
    ),
    ("vertices one fewer", _edit("vertices", lambda a: a[:-1]), "", "vertices"),
    ("vertices NaN", _edit("vertices", _set_at(np.nan)), "vertices", "finite"),
    ("vertices inf", _edit("vertices", _set_at(np.inf)), "vertices", "finite"),
    ("vertices 1e30", _edit("vertices", _set_at(1e30)), "vertices", "finite"),
    (
        "vertices edited, digest kept",
        _edit("vertices", _set_at(0.25), redigest=False),
        "vertices",
        "digest",
    ),
    ("triangles index 1e9", _edit("triangles", _set_at(10**9)), "triangles", "index"),
    ("triangles index -1", _edit("triangles", _set_at(-1)), "triangles", "index"),
    ("triangles float", _edit("triangles", lambda a: a.astype(np.float32)), "triangles", "int32"),
    (
        "triangles edited, digest kept",
        _edit("triangles", lambda a: a[::-1].copy(), redigest=False),
        "triangles",
        "digest",
    ),
    ("jaw weights inf", _edit("jaw_weights", _set_at(np.inf)), "jaw_weights", r"\[0, 1\]"),
    ("jaw weights NaN", _edit("jaw_weights", _set_at(np.nan)), "jaw_weights", r"\[0, 1\]"),
    ("jaw weights 2", _edit("jaw_weights", _set_at(2.0)), "jaw_weights", r"\[0, 1\]"),
    (
        "jaw weights edited, digest kept",
        _edit("jaw_weights", _set_at(0.5), redigest=False),
        "jaw_weights",
        "digest",
    ),
    ("uv 1.5", _edit("uv", _set_at(1.5)), "uv", r"\[0, 1\]"),
    ("uv edited, digest kept", _edit("uv", _set_at(0.5), redigest=False), "uv", "digest"),
    ("uv fewer rows than vertices", _edit("uv", lambda a: a[:10]), "uv", "fewer"),
    (
        "uv triangles index beyond uv",
        _edit("uv_triangles", _set_at(10**9)),
        "uv_triangles",
        "index",
    ),
    (
        "photo edited, digest kept",
        _edit("photo_front", lambda a: np.concatenate([a[:-1], [a[-1] ^ 1]]), redigest=False),
        "photo_front",
        "digest",
    ),
    ("photo not a PNG", _edit("photo_left", lambda a: a[::-1].copy()), "photo_left", "PNG"),
    (
        "texture without uv",
        lambda d, p: _write(p, {k: v for k, v in _members(d).items() if k != "uv"}, redigest=True),
        "",
        "uv",
    ),
    ("landmark 1e9", _edit_header(_landmark(10**9)), "header", "landmarks"),
    ("landmark -1", _edit_header(_landmark(-1)), "header", "landmarks"),
    ("landmark a string", _edit_header(_landmark("nose")), "header", "landmarks"),
    ("muscle vertex 1e9", _edit_header(_muscle(10**9)), "header", "muscle .* out of range"),
    ("no rig", _edit_header(_pop("rig")), "header", "rig"),
    ("no projection", _edit_header(_pop("projection")), "header", "projection"),
    (
        "projection scale 0",
        _edit_header(lambda d: d["projection"].update(scale=0)),
        "header",
        "scale",
    ),
    ("version 99", _edit_header(lambda d: d.update(version=99)), "header", "version 99"),
    ("version a string", _edit_header(lambda d: d.update(version="4")), "header", "version"),
    ("another format", _edit_header(lambda d: d.update(format="facers-rig")), "header", "format"),
    ("report a list", _edit_header(lambda d: d.update(report=[1])), "header", "report"),
    (
        "header not JSON",
        lambda d, p: _write(
            p, {**_members(d), "header": _npy(np.frombuffer(b"{nope", np.uint8))}, redigest=True
        ),
        "header",
        "JSON",
    ),
    (
        "an unknown member",
        lambda d, p: _write(p, {**_members(d), "extra": _npy(np.zeros(3))}, redigest=True),
        "extra",
        "unknown",
    ),
    (
        "vertices missing",
        lambda d, p: _write(
            p, {k: v for k, v in _members(d).items() if k != "vertices"}, redigest=True
        ),
        "vertices",
        "missing",
    ),
    (
        "digest not JSON",
        lambda d, p: _write(p, {**_members(d), "digest": _npy(np.frombuffer(b"[", np.uint8))}),
        "digest",
        "JSON",
    ),
    (
        "digest of another algorithm",
        lambda d, p: _write(
            p,
            {
                **_members(d),
                "digest": _npy(np.frombuffer(b'{"algorithm": "md5", "members": {}}', np.uint8)),
            },
        ),
        "digest",
        "sha256",
    ),
]


def _load_case(what: str, make: Callable[[bytes, Path], Path], member: str, match: str) -> Case:
    def call(workdir: Path) -> object:
        path = make(_good()[1], workdir / "bad.face")
        try:
            return facers.load(path)
        except FacersIOError as exc:
            # The message starts with the file (Case.arg below is checked by `check`) and
            # names the member.
            if member:
                assert f"member {member!r}" in str(exc), str(exc)
            raise

    return Case(f"load-{what}", call, FacersIOError, "", match)


CASES = [_load_case(*c) for c in CORRUPTIONS]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_bad_face_file_is_refused_naming_file_and_member(case: Case, tmp_path: Path) -> None:
    # The message must start with the file's path.
    check(Case(case.id, case.call, case.error, str(tmp_path / "bad.face"), case.match), tmp_path)


def test_a_huge_member_is_refused_before_it_is_allocated(saved: bytes, tmp_path: Path) -> None:
    make = _raw_npy(
        "vertices", b"{'descr': '<f4', 'fortran_order': False, 'shape': (10000000000, 3), }"
    )
    path = make(saved, tmp_path / "huge.face")
    tracemalloc.start()
    with pytest.raises(FacersIOError, match="member 'vertices': claims 10000000000 vertices"):
        facers.load(path)
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    assert peak < 64 * 2**20, peak  # the file's own members at most, never 112 GiB


def test_a_good_file_loads_equal_and_older_versions_still_load(
    face: Face, saved: bytes, tmp_path: Path
) -> None:
    path = tmp_path / "good.face"
    path.write_bytes(saved)
    assert same_face(facers.load(path), face)
    # Version 4: the prior's weights in the report only.
    members = _members(saved)
    assert "prior_weights" in members
    del members["prior_weights"]
    doc = json.loads(_array(members["header"]).tobytes())
    v4 = {**members, "header": _npy(np.frombuffer(json.dumps({**doc, "version": 4}).encode(),
                                                  np.uint8))}  # fmt: skip
    with pytest.raises(FacersIOError, match="does not match the file's digest"):
        facers.load(_write(tmp_path / "v4-edited.face", v4))
    old4 = facers.load(_write(tmp_path / "v4.face", v4, redigest=True))
    assert same_face(old4, face) and old4.prior_weights is not None
    # A version-4 file with a prior_weights member is refused: version 5 added it.
    v4["prior_weights"] = _members(saved)["prior_weights"]
    with pytest.raises(FacersIOError, match="member 'prior_weights': a version-4 face file"):
        facers.load(_write(tmp_path / "v4-extra.face", v4, redigest=True))
    # Version 3: no digest, 64-bit triangle indices.
    del members["digest"]
    doc = json.loads(_array(members["header"]).tobytes())
    members["header"] = _npy(np.frombuffer(json.dumps({**doc, "version": 3}).encode(), np.uint8))
    for name in ("triangles", "uv_triangles"):
        members[name] = _npy(_array(members[name]).astype(np.int64))
    old = facers.load(_write(tmp_path / "v3.face", members))
    assert same_face(old, face)
    # Without its digest a version-4 file is refused: the digest is what makes edits visible.
    del members["header"]
    members["header"] = _npy(np.frombuffer(json.dumps(doc).encode(), np.uint8))
    with pytest.raises(FacersIOError, match="member 'digest': missing"):
        facers.load(_write(tmp_path / "v4-no-digest.face", members))


@pytest.mark.parametrize("seed", FUZZ_SEEDS)
def test_fuzz_load_refuses_or_loads_the_original(
    seed: int, face: Face, saved: bytes, tmp_path: Path
) -> None:
    rng = random.Random(seed)
    path = tmp_path / "fuzzed.face"
    loaded = 0
    for i in range(FUZZ_PER_SEED):
        data, kind, what = mutate(saved, rng)
        path.write_bytes(data)
        try:
            got = facers.load(path)
        except FacersIOError as exc:
            assert str(exc).startswith(str(path)), f"{i} {what}: {exc}"
            continue
        except Exception as exc:
            raise AssertionError(f"mutation {i} ({what}): {type(exc).__name__}: {exc}") from exc
        assert kind != "redigested", f"mutation {i} ({what}) loaded"
        assert same_face(got, face), f"mutation {i} ({what}) loaded other data"
        loaded += 1
    assert loaded < FUZZ_PER_SEED // 2  # most mutations must be refused (the fuzzer works)
