"""The packaged shape prior's file: ``facers/data/ict_prior.npz`` (written by
:mod:`facers.prior.build`, read by :meth:`facers.prior.ShapePrior.load`).

Format
------
An ``np.savez_compressed`` archive, read with ``allow_pickle=False``. The identity modes are kept
at ICT's own vertices (compact: 11 248 of them against the head's 26 331) with the sparse map
that takes them onto the head's; :func:`decode` rebuilds the basis in model units, as an
(N, 3, K) array (the layout the fit reads: a vertex's modes side by side).

``header``           uint8, the UTF-8 bytes of a JSON object: ``"format": "facers-shape-prior"``,
                     ``"version": 2``, ``"n_vertices"`` (the head's N), ``"triangles_digest"``
                     and ``"vertices_digest"`` (:func:`head_digests` of the head it was made for),
                     ``"n_modes"`` K, ``"encoding"`` (``"int8"`` or ``"float16"``),
                     ``"parts"`` (names), ``"blocks"`` (name and mode of each), ``"attribution"``,
                     ``"source"``, ``"similarity"``, ``"registration"``
                     (the residuals, model units) and ``"transfer"`` (counts)
``modes``            (V, 3, K) int8 or float16: mode k at the V ICT vertices the map uses, in
                     model units (ICT's offsets scaled and rotated into the model frame) divided
                     by ``mode_scale[k]``
``mode_scale``       (K,) float32
``rows_indptr``      (N + 1,) int32, ``rows_indices`` (nnz,) uint16 (< V), ``rows_weights``
                     (nnz,) float32: the skin's CSR map, offsets = rows @ modes
``block<i>_targets`` (n,) int32, ``block<i>_sources`` (m,) int32 head vertices, and
``block<i>_matrix``  (n, m) float16: then, block by block, ``offsets[targets] += matrix @
                     offsets[sources]`` (``"mode": "add"`` in the header's ``"blocks"``: the
                     harmonic extension where ICT does not reach) or ``=`` (``"set"``: the
                     eyeballs follow their lid margins, the neck's cap its rim)
``part<i>_vertices`` (n,) int32 head vertices of part i (an ear)
``part<i>_ict``      (m,) uint16 the ICT vertices it follows
``part<i>_operator`` (4, m) float32: the part's offsets are ``[x, y, z, 1] @ (operator @ modes)``
                     at each of its vertices (an affine map)
``fade``             (N,) float32: finally, each vertex's offsets are multiplied by its fade
                     (1 but towards the neck's cut)
``mean_mode``        (V, 3) float16 (version 2): ICT's own mean person minus the generic head
                     (the registered ICT → ICT's neutral, model units) at the same V vertices,
                     moved onto the head by the same map as the modes: the *mean mode*
                     (:meth:`facers.prior.ShapePrior.load`'s ``mean="ict"``). float16 rounds
                     it by at most 6e-5 model units (0.003 % of the head height)

History: version 1 had no ``mean_mode``; it is still read (then without the mean mode).

The licence of the source data (MIT) is ``facers/data/ICT-FaceKit-LICENSE.txt``; it goes with
this file wherever it goes.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy import sparse

from ..errors import FacersIOError

__all__ = [
    "ASSET_FILE",
    "ASSET_FORMAT",
    "ASSET_VERSION",
    "ASSET_VERSIONS_READ",
    "ATTRIBUTION",
    "LICENSE_FILE",
    "decode",
    "head_digests",
    "read",
    "write",
]

ASSET_FORMAT = "facers-shape-prior"
ASSET_VERSION = 2
#: The versions :func:`read` accepts (version 1: no mean mode).
ASSET_VERSIONS_READ = (1, 2)
ASSET_FILE = "ict_prior.npz"
LICENSE_FILE = "ICT-FaceKit-LICENSE.txt"
ATTRIBUTION = (
    "ICT Face Model Light, ICT-FaceKit, Copyright (c) 2020 USC Institute for Creative "
    "Technologies, MIT License. R. Li, K. Bladin, Y. Zhao, C. Chinara, O. Ingraham, P. Xiang, "
    "X. Ren, P. Prasad, B. Kishore, J. Xing, H. Li, Learning Formation of Physically-Based Face "
    "Attributes, CVPR 2020."
)
SOURCE = {
    "repository": "https://github.com/ICT-VGL/ICT-FaceKit",
    "commit": "da5f95a607f5e6b37755b38d3385d7f2853732e5",
    "files": "FaceXModel/generic_neutral_mesh.obj, identity000.obj ... identity099.obj",
}


def head_digests(vertices: NDArray[Any], triangles: NDArray[Any]) -> tuple[str, str]:
    """(triangles digest, vertices digest): BLAKE2b of the int64 triangles and of the float32
    vertices, hex. The prior fits a head with the same triangles; the vertices' digest says
    which generic head it was made on."""
    t = np.ascontiguousarray(triangles, np.int64)
    v = np.ascontiguousarray(vertices, np.float32)
    return (hashlib.blake2b(t.tobytes(), digest_size=16).hexdigest(),
            hashlib.blake2b(v.tobytes(), digest_size=16).hexdigest())  # fmt: skip


def encode_modes(modes: NDArray[Any], encoding: str) -> tuple[NDArray[Any], NDArray[np.float32]]:
    """(V, 3, K) model-unit modes → (stored array, per-mode scale (K,)). ``"int8"``: each mode
    divided by its largest |offset| / 127 and rounded; ``"float16"``: scale 1, rounded to
    float16; ``"float32"``: unchanged (for measuring what the others cost)."""
    m = np.asarray(modes, np.float64)
    if encoding == "int8":
        scale = np.abs(m).reshape(-1, m.shape[-1]).max(axis=0) / 127.0
        scale = np.where(scale > 0, scale, 1.0).astype(np.float32)
        q = np.round(m / scale.astype(np.float64))
        return q.astype(np.int8), scale
    if encoding in ("float16", "float32"):
        return m.astype(encoding), np.ones(m.shape[-1], np.float32)
    raise ValueError(f"encoding: expected 'int8', 'float16' or 'float32', got {encoding!r}")


def write(path: Path, header: Mapping[str, Any], arrays: Mapping[str, NDArray[Any]]) -> None:
    """Write the archive (``header`` as JSON bytes, then ``arrays``) to ``path``."""
    members = {"header": np.frombuffer(json.dumps(dict(header)).encode("utf-8"), np.uint8)}
    members.update(arrays)
    with open(path, "wb") as fh:  # a file object: numpy does not append ".npz"
        np.savez_compressed(fh, allow_pickle=False, **members)


def read(path: str | Path) -> tuple[dict[str, Any], dict[str, NDArray[Any]]]:
    """Read and check an asset file: its header and members.

    Raises
    ------
    FacersIOError
        Missing, unreadable or truncated file, another format or version, a missing member, a
        member of the wrong dtype or shape, an index out of range or a non-finite value (the
        message names the file).
    """
    p = Path(path)
    try:
        with open(p, "rb") as fh, np.load(fh, allow_pickle=False) as z:
            members = {k: z[k] for k in z.files}
    except FileNotFoundError:
        raise FacersIOError(f"{p}: no such file (the shape prior's basis)") from None
    except Exception as exc:  # zip, zlib, numpy format errors: all mean a damaged file
        raise FacersIOError(f"{p}: not a readable shape-prior file ({type(exc).__name__}: "
                            f"{exc})") from None  # fmt: skip
    try:
        header = _check(members)
    except FacersIOError as exc:
        raise FacersIOError(f"{p}: {exc}") from None
    return header, members


def _member(members: Mapping[str, NDArray[Any]], name: str, dtypes: tuple[str, ...],
            shape: tuple[int | None, ...]) -> NDArray[Any]:  # fmt: skip
    if name not in members:
        raise FacersIOError(f"missing member {name!r}")
    a = members[name]
    if a.dtype.name not in dtypes:
        raise FacersIOError(f"member {name!r}: expected dtype {' or '.join(dtypes)}, got {a.dtype}")
    fits = a.ndim == len(shape) and all(
        w is None or w == g for w, g in zip(shape, a.shape, strict=True)
    )
    if not fits:
        want = tuple("?" if w is None else w for w in shape)
        raise FacersIOError(f"member {name!r}: expected shape {want}, got {a.shape}")
    return a


def _check(members: Mapping[str, NDArray[Any]]) -> dict[str, Any]:
    raw = _member(members, "header", ("uint8",), (None,))
    try:
        header = json.loads(raw.tobytes().decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise FacersIOError(f"header is not JSON ({exc})") from None
    if not isinstance(header, dict) or header.get("format") != ASSET_FORMAT:
        got = header.get("format") if isinstance(header, dict) else None
        raise FacersIOError(f"not a {ASSET_FORMAT!r} file (format {got!r})")
    if header.get("version") not in ASSET_VERSIONS_READ:
        reads = ", ".join(map(str, ASSET_VERSIONS_READ))
        raise FacersIOError(f"unsupported {ASSET_FORMAT} version {header.get('version')!r} "
                            f"(this facers reads {reads})")  # fmt: skip
    try:
        n = int(header["n_vertices"])
        k = int(header["n_modes"])
        part_names = [str(s) for s in header["parts"]]
        block_modes = [str(b["mode"]) for b in header["blocks"]]
    except (KeyError, TypeError, ValueError) as exc:
        raise FacersIOError(f"header: missing or malformed field ({exc})") from None
    modes = _member(members, "modes", ("int8", "float16", "float32"), (None, 3, k))
    nv = modes.shape[0]
    scale = _member(members, "mode_scale", ("float32",), (k,))
    indptr = _member(members, "rows_indptr", ("int32",), (n + 1,))
    nnz = int(indptr[-1]) if len(indptr) else 0
    indices = _member(members, "rows_indices", ("uint16", "int32"), (nnz,))
    weights = _member(members, "rows_weights", ("float32",), (nnz,))
    fade = _member(members, "fade", ("float32",), (n,))
    if indptr[0] != 0 or (np.diff(indptr) < 0).any():
        raise FacersIOError("rows_indptr is not a CSR index pointer")
    if nnz and int(indices.max()) >= nv:
        raise FacersIOError(f"rows_indices refers past the {nv} stored ICT vertices")
    floats = [("modes", modes), ("mode_scale", scale), ("rows_weights", weights), ("fade", fade)]
    if header["version"] >= 2:
        floats.append(("mean_mode", _member(members, "mean_mode", ("float16", "float32"),
                                            (nv, 3))))  # fmt: skip
    for i, mode in enumerate(block_modes):
        if mode not in ("add", "set"):
            raise FacersIOError(f"header: block {i} has mode {mode!r} (expected 'add' or 'set')")
        tg = _member(members, f"block{i}_targets", ("int32",), (None,))
        sc = _member(members, f"block{i}_sources", ("int32",), (None,))
        mat = _member(members, f"block{i}_matrix", ("float32", "float16"), (len(tg), len(sc)))
        for name, ids in ((f"block{i}_targets", tg), (f"block{i}_sources", sc)):
            if len(ids) and (ids.min() < 0 or ids.max() >= n):
                raise FacersIOError(f"{name} refers past the head's {n} vertices")
        floats.append((f"block{i}_matrix", mat))
    for i in range(len(part_names)):
        ids = _member(members, f"part{i}_vertices", ("int32",), (None,))
        ict = _member(members, f"part{i}_ict", ("uint16", "int32"), (None,))
        op = _member(members, f"part{i}_operator", ("float32",), (4, len(ict)))
        if len(ids) and (ids.min() < 0 or ids.max() >= n):
            raise FacersIOError(f"part{i}_vertices refers past the head's {n} vertices")
        if len(ict) and int(ict.max()) >= nv:
            raise FacersIOError(f"part{i}_ict refers past the {nv} stored ICT vertices")
        floats.append((f"part{i}_operator", op))
    for name, a in floats:
        if a.dtype.kind == "f" and not np.isfinite(a).all():
            raise FacersIOError(f"member {name!r} holds non-finite values")
    return header


def has_mean_mode(header: Mapping[str, Any]) -> bool:
    """Whether a checked archive (:func:`read`) holds the mean mode (version 2 on)."""
    return int(header["version"]) >= 2


def decode(header: Mapping[str, Any], members: Mapping[str, NDArray[Any]],
           vertices: NDArray[Any], n_modes: int | None = None,
           mean_mode: bool = False) -> NDArray[np.float32]:  # fmt: skip
    """The (N, 3, K) float32 basis in model units from a checked archive (:func:`read`), for a
    head with ``vertices`` (N, 3) (the parts' affine maps act on them); the first ``n_modes``
    modes only when given. ``mean_mode``: the mean mode first, then those (K + 1 modes; a
    version-1 file has none: :class:`FacersIOError`)."""
    k = int(header["n_modes"]) if n_modes is None else int(n_modes)
    n = int(header["n_vertices"])
    modes = members["modes"][:, :, :k].astype(np.float32) * members["mode_scale"][:k]
    if mean_mode:
        if not has_mean_mode(header) or "mean_mode" not in members:
            raise FacersIOError(
                f"a version-{header['version']} file has no mean mode (version 2 on); load it "
                "with mean='generic'"
            )
        mean = members["mean_mode"].astype(np.float32)[:, :, None]
        modes = np.concatenate([mean, modes], axis=2)
    rows = sparse.csr_matrix(
        (members["rows_weights"], members["rows_indices"].astype(np.int32),
         members["rows_indptr"]), shape=(n, modes.shape[0]),
    )  # fmt: skip
    blocks = [
        (str(b["mode"]), members[f"block{i}_targets"].astype(np.int64),
         members[f"block{i}_sources"].astype(np.int64),
         members[f"block{i}_matrix"].astype(np.float32))
        for i, b in enumerate(header["blocks"])
    ]  # fmt: skip
    parts = [
        (members[f"part{i}_vertices"].astype(np.int64), members[f"part{i}_ict"].astype(np.int64),
         members[f"part{i}_operator"].astype(np.float32))
        for i in range(len(header["parts"]))
    ]  # fmt: skip
    return apply_map(rows, blocks, parts, members["fade"], modes, np.asarray(vertices, np.float32))


def apply_map(
    rows: sparse.csr_matrix,
    blocks: list[tuple[str, NDArray[np.int64], NDArray[np.int64], NDArray[Any]]],
    parts: list[tuple[NDArray[np.int64], NDArray[np.int64], NDArray[Any]]],
    fade: NDArray[Any],
    modes: NDArray[Any],
    vertices: NDArray[Any],
) -> NDArray[np.float32]:
    """(N, 3, K) float32 offsets on the head's vertices, for ``modes`` (V, 3, K) at ICT's:
    ``rows @ modes``; then each block in order (``"add"``: ``out[targets] += matrix @
    out[sources]``, ``"set"``: ``=``); then each part's affine map of its ICT vertices'
    offsets on its own vertices (``[x, y, z, 1] @ (operator @ modes[ict])``); finally each
    vertex's offsets times its ``fade``."""
    nv, _, k = modes.shape
    flat = np.ascontiguousarray(modes, np.float32).reshape(nv, 3 * k)
    out = np.asarray(rows.astype(np.float32) @ flat, np.float32)
    for mode, targets, sources, mat in blocks:
        value = mat.astype(np.float32) @ out[sources]
        if mode == "add":
            out[targets] += value
        else:
            out[targets] = value
    for ids, ict_ids, op in parts:
        local = np.hstack([vertices[ids], np.ones((len(ids), 1))]).astype(np.float32)
        out[ids] = local @ (op.astype(np.float32) @ flat[ict_ids])
    out *= np.asarray(fade, np.float32)[:, None]
    return out.reshape(len(out), 3, k)
