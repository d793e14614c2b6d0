"""The generic head: a triangle mesh with its rig (feature lines, landmarks, muscles, jaw).

facers ships one (:func:`load_generic`, made by :mod:`facers.headgen`); users can bring their
own as a Wavefront OBJ plus a JSON rig file (:func:`load_head`).

Rig file format (JSON, ``"format": "facers-rig"``, ``"version": 1``)::

    {
      "format": "facers-rig", "version": 1,
      "vertex_count": 26331,                      # must match the OBJ
      "feature_lines": {                          # the 11 lines of SPEC §1.2, all required
        "eye_L": {"vertices": [i0, i1, ...],      # ordered vertex indices (0-based)
                  "views": ["front"],             # where the line is a contour: front, side
                  "closed": true},                # the last vertex joins the first
        ...
      },
      "landmarks": {"nose_tip": 1234, ...},       # every name in LANDMARK_NAMES, 0-based
      "muscles": [                                # the 18 muscles (Table 1, both sides)
        {"name": "Zygomatic_Major_L", "skin": [x, y, z], "bone": [x, y, z],
         "rs": 0.0098, "rf": 0.4738, "zone_deg": 45, "k": 0.02,
         "skin_vertex": 123, "bone_vertex": 456}, # the vertices each end is attached to
        ...
      ],
      "jaw": {"pivot": [x, y, z],                 # a point on the jaw's hinge axis (along x)
              "weights": [w0, w1, ...]}           # one per vertex, in [0, 1]
    }

Other top-level keys (e.g. ``"generator"``) are ignored. A feature line is *connected* when each
pair of consecutive vertices shares a mesh edge or lies within 1 % of the head's height of each
other (the two lips of a closed mouth are separate vertices a hair apart; a silhouette may step
from one to the other).

Coordinates are the paper's frame (SPEC §0): +y up, +z out of the face, +x the subject's left;
``_L`` names the subject's left side (+x), ``_R`` the right (−x).
"""

from __future__ import annotations

import json
import math
import os
import re
import threading
from collections.abc import Mapping
from functools import lru_cache
from importlib import resources
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ._validate import as_float_array, frozen
from .errors import FacersIOError, InputError, RigError
from .expressions import DEFAULT_RULE, GAIN, contraction_vector
from .muscles import RIG_MIDLINE, Muscle, MusclePlayer, jaw_rotate
from .tables import muscle_rows

__all__ = [
    "FEATURE_LINE_NAMES",
    "LANDMARK_NAMES",
    "RIG_FORMAT",
    "RIG_VERSION",
    "Head",
    "Jaw",
    "MuscleSpec",
    "load_generic",
    "load_head",
    "read_obj",
    "rig_document",
]

RIG_FORMAT = "facers-rig"
RIG_VERSION = 1

#: The 11 feature lines of SPEC §1.2.
FEATURE_LINE_NAMES: tuple[str, ...] = (
    "nose_wing",
    "mouth",
    "neck",
    "side_contour",
    "front_contour",
    "eye_L",
    "eye_R",
    "brow_L",
    "brow_R",
    "ear_L",
    "ear_R",
)

#: Landmarks every head must name (subject's own sides, ``_L`` at +x).
LANDMARK_NAMES: tuple[str, ...] = (
    "head_top",
    "chin",
    "nose_tip",
    "subnasale",
    "back_of_head",
    "eye_inner_L",
    "eye_inner_R",
    "eye_outer_L",
    "eye_outer_R",
    "mouth_corner_L",
    "mouth_corner_R",
    "upper_lip_mid",
    "lower_lip_mid",
    "brow_inner_L",
    "brow_inner_R",
    "brow_outer_L",
    "brow_outer_R",
    "ear_top_L",
    "ear_top_R",
    "ear_bottom_L",
    "ear_bottom_R",
)

_VIEWS = ("front", "side")
#: Consecutive feature-line vertices not sharing an edge may be this close (× head height).
LINE_GAP = 0.01

_DATA = "data"
GENERIC_OBJ = "generic_head.obj"
GENERIC_RIG = "generic_head.rig.json"


class MuscleSpec(NamedTuple):
    """One linear muscle (SPEC §3): Table 1's numbers and the vertices its ends attach to."""

    name: str
    skin: tuple[float, float, float]
    bone: tuple[float, float, float]
    rs: float
    rf: float
    zone_deg: float
    k: float
    skin_vertex: int
    bone_vertex: int


class Jaw(NamedTuple):
    """The jaw (eq. 8): rotation about the x-parallel axis through ``pivot`` (3,) float64,
    applied to each vertex in proportion to ``weights`` (N,) float32 in [0, 1]."""

    pivot: NDArray[np.float64]
    weights: NDArray[np.float32]


class Head:
    """A rigged head mesh: the generic head, or (later) a customized face with the same rig.

    Attributes
    ----------
    vertices : (N, 3) float32
        Neutral positions in the paper's frame (read-only).
    triangles : (T, 3) int64
        Vertex indices, counter-clockwise seen from outside (read-only).
    feature_lines : dict[str, (n,) int64]
        The 11 feature lines of SPEC §1.2, ordered vertex indices.
    feature_line_views : dict[str, tuple[str, ...]]
        The views (``"front"``, ``"side"``) in which each line is a contour (SPEC §1.6).
    feature_line_closed : dict[str, bool]
        Whether the line's last vertex joins its first.
    landmarks : dict[str, int]
        Named vertex indices (:data:`LANDMARK_NAMES`).
    muscles : list[facers.Muscle]
        The 18 muscles (Table 1 and its mirror), at their current positions.
    muscle_specs : list[MuscleSpec]
        The same muscles with the vertices their ends are attached to (the rig file's form).
    jaw : Jaw
        Pivot and per-vertex weights (eq. 8).

    Examples
    --------
    >>> import facers
    >>> head = facers.load_generic()
    >>> smile = head.pose("happy")            # (N, 3) float32
    >>> image = facers.render(smile, head.triangles, view="three_quarter")
    """

    def __init__(
        self,
        vertices: NDArray[np.float32],
        triangles: NDArray[np.int64],
        feature_lines: dict[str, NDArray[np.int64]],
        feature_line_views: dict[str, tuple[str, ...]],
        feature_line_closed: dict[str, bool],
        landmarks: dict[str, int],
        muscles: list[MuscleSpec],
        jaw: Jaw,
    ) -> None:
        self.vertices = _frozen(np.asarray(vertices, np.float32))
        self.triangles = _frozen(np.asarray(triangles, np.int64))
        self.feature_lines = {k: _frozen(np.asarray(v, np.int64)) for k, v in feature_lines.items()}
        self.feature_line_views = dict(feature_line_views)
        self.feature_line_closed = dict(feature_line_closed)
        self.landmarks = dict(landmarks)
        self.muscle_specs = list(muscles)
        self.muscles = [
            Muscle(m.name, m.skin, m.bone, m.rs, m.rf, m.zone_deg, m.k) for m in self.muscle_specs
        ]
        self.jaw = Jaw(
            pivot=_frozen(np.asarray(jaw.pivot, np.float64)),
            weights=_frozen(np.asarray(jaw.weights, np.float32)),
        )
        self._players: dict[str, MusclePlayer] = {}
        self._lock = threading.Lock()
        # A texture (issue 5) and its coordinates: uv[:N] per vertex, more rows for per-corner
        # copies indexed by uv_triangles (T, 3). None until a texture is applied.
        self.texture: NDArray[np.uint8] | None = None
        self.uv: NDArray[np.float32] | None = None
        self.uv_triangles: NDArray[np.int64] | None = None

    @property
    def muscle_rows(self) -> list[MuscleSpec]:
        """The muscles with their attachment vertices (alias of :attr:`muscle_specs`)."""
        return self.muscle_specs

    @property
    def muscle_names(self) -> list[str]:
        """The muscles' names, in rig order."""
        return [m.name for m in self.muscles]

    @property
    def n_vertices(self) -> int:
        """Number of vertices N."""
        return int(self.vertices.shape[0])

    def landmark(self, name: str) -> NDArray[np.float32]:
        """Position (3,) of a named landmark."""
        if name not in self.landmarks:
            raise RigError(f"unknown landmark {name!r}; known: {', '.join(sorted(self.landmarks))}")
        return self.vertices[self.landmarks[name]]  # type: ignore[no-any-return]

    def with_vertices(self, vertices: Any) -> Head:
        """The same rig on new vertex positions (same topology).

        Feature lines, landmarks and jaw weights are per-vertex and carry over; each muscle end
        keeps its offset from the vertex it is attached to, so the muscles follow the mesh.
        """
        new = as_float_array(vertices, "vertices", (self.n_vertices, 3))
        old = self.vertices.astype(np.float64)
        specs = []
        for m in self.muscle_specs:
            skin = new[m.skin_vertex] + (np.asarray(m.skin) - old[m.skin_vertex])
            bone = new[m.bone_vertex] + (np.asarray(m.bone) - old[m.bone_vertex])
            specs.append(
                m._replace(skin=tuple(map(float, skin)), bone=tuple(map(float, bone)))  # type: ignore[arg-type]
            )
        pivot_vertex = int(np.argmin(np.linalg.norm(old - self.jaw.pivot, axis=1)))
        pivot = new[pivot_vertex] + (self.jaw.pivot - old[pivot_vertex])
        return Head(
            new,
            self.triangles,
            self.feature_lines,
            self.feature_line_views,
            self.feature_line_closed,
            self.landmarks,
            specs,
            Jaw(pivot=pivot, weights=self.jaw.weights),
        )

    def player(self, rule: str = DEFAULT_RULE) -> MusclePlayer:
        """The muscles' precomputed unit displacement fields for ``rule`` (built once), split at
        the midline (:data:`facers.muscles.RIG_MIDLINE`)."""
        with self._lock:
            if rule not in self._players:
                self._players[rule] = MusclePlayer(
                    self.vertices, self.muscles, rule=rule, midline=RIG_MIDLINE
                )
            return self._players[rule]

    def pose(
        self,
        preset: str | None = None,
        *,
        contractions: Mapping[str, float] | None = None,
        intensity: float = 1.0,
        jaw_deg: float | None = None,
        rule: str = DEFAULT_RULE,
        out: NDArray[np.float32] | None = None,
    ) -> NDArray[np.float32]:
        """Posed vertices: muscles on the neutral mesh, then the jaw (eqs. 5–8).

        Parameters
        ----------
        preset : str, optional
            A key of :data:`facers.PRESETS` (Table 2).
        contractions : mapping of str → float, optional
            Added to the preset: a Table 1 name (``"Zygomatic_Major"``) sets both sides, a
            sided name (``"Zygomatic_Major_L"``) one side. Values are Table 2's units.
        intensity : float
            Scales muscles and jaw together; 0 is neutral, 1 the preset as tabled.
        jaw_deg : float, optional
            Jaw opening in degrees (positive opens); defaults to the preset's.
        rule : {"simpleface", "paper"}
            The muscle rule (see :mod:`facers.muscles` and :data:`facers.expressions.GAIN`).
        out : (N, 3) float32, optional
            Buffer for the result (for playback without allocation).

        Returns
        -------
        (N, 3) float32
        """
        c, jaw = contraction_vector(
            self.muscle_names, preset, contractions, intensity=intensity, jaw_deg=jaw_deg
        )
        if rule not in GAIN:
            raise InputError(f"rule: unknown rule {rule!r}; valid: {', '.join(GAIN)}")
        posed = self.player(rule).frame(c * GAIN[rule], out=out)
        if jaw:
            posed = jaw_rotate(posed, self.jaw.weights, self.jaw.pivot, jaw)
            if out is not None:
                out[...] = posed
                return out
        return posed

    def export(
        self,
        path: str | os.PathLike[str],
        *,
        preset: str | None = None,
        contractions: Mapping[str, float] | None = None,
        intensity: float = 1.0,
        jaw_deg: float | None = None,
        rule: str = DEFAULT_RULE,
    ) -> Path:
        """Write the head to ``path`` (``.obj`` or ``.glb``, by suffix).

        ``.glb`` carries the neutral mesh, one morph target per muscle, the six presets as
        animations and the jaw as a skinned joint (:func:`facers.export.head_rig`); a pose given
        here is written as the mesh's default morph weights. ``.obj`` writes the posed mesh.
        A textured head writes its texture too (``.obj``: MTL + PNG beside it; ``.glb``:
        embedded) with its uv table and per-corner ``uv_triangles`` (the .glb splits the
        vertices at the texture seam, :mod:`facers.export`).
        """
        from .export import export_mesh, head_rig  # here: a fit never exports

        target = Path(path)
        textured = self.texture is not None and self.uv is not None
        uv = self.uv if textured else None
        uv_t = self.uv_triangles if textured else None
        if uv is not None and uv_t is None:
            uv = uv[: self.n_vertices]
        texture = self.texture if textured else None
        if target.suffix.lower() == ".glb":
            c, jaw = contraction_vector(
                self.muscle_names, preset, contractions, intensity=intensity, jaw_deg=jaw_deg
            )
            rig = head_rig(self, rule, contractions=c, jaw_deg=jaw)
            return export_mesh(
                target, self.vertices, self.triangles, uv=uv, texture=texture,
                uv_triangles=uv_t, rig=rig,
            )  # fmt: skip
        posed = self.pose(
            preset, contractions=contractions, intensity=intensity, jaw_deg=jaw_deg, rule=rule
        )
        return export_mesh(target, posed, self.triangles, uv=uv, texture=texture, uv_triangles=uv_t)

    def __repr__(self) -> str:
        return (
            f"Head({self.n_vertices} vertices, {len(self.triangles)} triangles, "
            f"{len(self.feature_lines)} feature lines, {len(self.muscles)} muscles)"
        )


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    """An immutable copy (``_validate.frozen``: it can never be made writeable again): a Head's
    arrays are shared (the generic head is cached), and the renderer checks such triangles once
    per array rather than once per frame."""
    return frozen(a)


# --- OBJ ------------------------------------------------------------------------------------


def read_obj(path: str | Path) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """Read the vertices (N, 3) float32 and triangles (T, 3) int64 of a Wavefront OBJ.

    ``v`` and ``f`` records are read (``f`` corners may be ``i``, ``i/t``, ``i//n``, ``i/t/n``,
    negative indices count from the end; polygons are fanned into triangles); everything else
    (``vn``, ``vt``, groups, materials) is ignored.
    """
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FacersIOError(f"{p}: cannot read OBJ file ({exc})") from None
    fast = _read_simple_obj(text)
    return fast if fast is not None else _read_any_obj(text, p)


def _read_any_obj(text: str, p: Path) -> tuple[NDArray[np.float32], NDArray[np.int64]]:
    """:func:`read_obj`'s general reader, record by record."""
    verts: list[list[float]] = []
    tris: list[tuple[int, int, int]] = []
    for lineno, line in enumerate(text.splitlines(), start=1):
        parts = line.split()
        if not parts:
            continue
        tag = parts[0]
        if tag == "v":
            try:
                verts.append([float(x) for x in parts[1:4]])
            except ValueError:
                raise FacersIOError(f"{p}:{lineno}: bad vertex record {line!r}") from None
            if len(verts[-1]) != 3:
                raise FacersIOError(f"{p}:{lineno}: a vertex needs 3 coordinates: {line!r}")
        elif tag == "f":
            try:
                idx = [int(c.split("/")[0]) for c in parts[1:]]
            except ValueError:
                raise FacersIOError(f"{p}:{lineno}: bad face record {line!r}") from None
            if len(idx) < 3:
                raise FacersIOError(f"{p}:{lineno}: a face needs at least 3 corners: {line!r}")
            n = len(verts)
            idx = [i - 1 if i > 0 else n + i for i in idx]
            if any(i < 0 or i >= n for i in idx):
                raise FacersIOError(
                    f"{p}:{lineno}: face index out of range (1..{n} or negative): {line!r}"
                )
            tris.extend((idx[0], idx[k], idx[k + 1]) for k in range(1, len(idx) - 1))
    if not verts:
        raise FacersIOError(f"{p}: no vertices ('v' records) found")
    if not tris:
        raise FacersIOError(f"{p}: no faces ('f' records) found")
    v = np.asarray(verts, dtype=np.float32)
    if not np.isfinite(v).all():
        raise FacersIOError(f"{p}: vertex coordinates must be finite")
    return v, np.asarray(tris, dtype=np.int64)


def _read_simple_obj(text: str) -> tuple[NDArray[np.float32], NDArray[np.int64]] | None:
    """The OBJ's vertices and triangles parsed by numpy, for the simple files facers writes
    (``v x y z`` and ``f a b c`` records with positive indices, comments, blank lines): 10×
    faster than the general reader, which takes over (with its precise error messages) for
    anything else. Files laid out as facers writes them (comment lines, then every ``v``
    record, then every ``f`` record) are parsed as two blocks of numbers
    (:func:`_read_obj_blocks`), 3× faster again."""
    blocks = _read_obj_blocks(text)
    if blocks is not None:
        return blocks
    lines = text.splitlines()
    v_rows = [ln[2:] for ln in lines if ln.startswith("v ")]
    f_rows = [ln[2:] for ln in lines if ln.startswith("f ")]
    other = (ln.strip() for ln in lines if not ln.startswith(("v ", "f ")))
    if any(ln and not ln.startswith("#") for ln in other):
        return None
    if not v_rows or not f_rows or any("/" in r for r in f_rows):
        return None
    try:
        v = np.array(" ".join(v_rows).split(), dtype=np.float64)
        f = np.array(" ".join(f_rows).split(), dtype=np.int64)
    except ValueError:
        return None
    return _simple_arrays(v, f, len(v_rows), len(f_rows))


def _simple_arrays(
    v: NDArray[np.float64], f: NDArray[np.int64], n_v: int, n_f: int
) -> tuple[NDArray[np.float32], NDArray[np.int64]] | None:
    """:func:`_read_simple_obj`'s arrays from the numbers of its ``n_v`` vertex and ``n_f``
    face records (None unless each record had 3, finite, the faces' indices in range)."""
    if v.size != 3 * n_v or f.size != 3 * n_f:
        return None
    if not np.isfinite(v).all() or f.min() < 1 or f.max() > n_v:
        return None
    return v.reshape(-1, 3).astype(np.float32), (f.reshape(-1, 3) - 1).astype(np.int64)


#: What the numbers of a vertex block and a face block may be made of (with the records' tags).
_V_BLOCK = re.compile(r"[0-9.eE+\- \nv]*")
_F_BLOCK = re.compile(r"[0-9 \nf]*")


def _read_obj_blocks(text: str) -> tuple[NDArray[np.float32], NDArray[np.int64]] | None:
    """:func:`_read_simple_obj` of a file laid out as :func:`write_obj` writes it: comment
    lines, then only ``v x y z`` records, then only ``f a b c`` records, one per line; the
    numbers of each block are read in one pass (``numpy.fromstring``). None for any other
    layout (the line-by-line readers take it)."""
    start = 0
    while text.startswith("#", start):
        start = text.find("\n", start) + 1
        if start == 0:
            return None
    split = text.find("\nf ", start) + 1
    if split == 0 or not text.startswith("v ", start) or "\r" in text:
        return None
    vb, fb = text[start:split], text[split:]
    if not fb.endswith("\n"):
        fb += "\n"
    n_v, n_f = vb.count("\n"), fb.count("\n")
    # every line of each block is one record of its kind (a tag only at a line's start), and
    # its characters are those of numbers: numpy then reads every token (no partial reads)
    if vb.count("v") != n_v or vb.count("\nv ") != n_v - 1 or not _V_BLOCK.fullmatch(vb):
        return None
    if fb.count("f") != n_f or fb.count("\nf ") != n_f - 1 or not _F_BLOCK.fullmatch(fb):
        return None
    if "\n\n" in vb or "\n\n" in fb:
        return None
    try:  # a token that is not a number ends the reading early: too few numbers below
        v = np.fromstring(vb.replace("v", " "), dtype=np.float64, sep=" ")
        f = np.fromstring(fb.replace("f", " "), dtype=np.int64, sep=" ")
    except (ValueError, DeprecationWarning):  # (what numpy warns then, as an error)
        return None
    return _simple_arrays(v, f, n_v, n_f)


def write_obj(path: str | Path, vertices: NDArray[Any], triangles: NDArray[Any]) -> None:
    """Write vertices and triangles as a Wavefront OBJ (6 decimals, 1-based faces)."""
    lines = ["# facers generic head (generated by python -m facers.headgen)"]
    lines += [f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in np.asarray(vertices, dtype=np.float64)]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in np.asarray(triangles, dtype=np.int64)]
    Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")


# --- rig ------------------------------------------------------------------------------------


def _get(obj: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in obj:
        raise RigError(f"{where}: missing key {key!r}")
    return obj[key]


def _as_mapping(value: Any, where: str) -> Mapping[str, Any]:
    if not isinstance(value, Mapping):
        raise RigError(f"{where}: expected an object, got {type(value).__name__}")
    return value


def _as_index(value: Any, where: str, n: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise RigError(f"{where}: expected a vertex index (integer), got {value!r}")
    if not 0 <= value < n:
        raise RigError(f"{where}: vertex index {value} is out of range for {n} vertices")
    return value


def _as_number(value: Any, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise RigError(f"{where}: expected a finite number, got {value!r}")
    return float(value)


def _as_point(value: Any, where: str) -> tuple[float, float, float]:
    if not isinstance(value, list) or len(value) != 3:
        raise RigError(f"{where}: expected a list of 3 numbers, got {value!r}")
    x, y, z = (_as_number(c, f"{where}[{k}]") for k, c in enumerate(value))
    return (x, y, z)


def _edge_set(triangles: NDArray[np.int64], n: int) -> NDArray[np.int64]:
    """The mesh's edges as sorted keys ``min(i, j) * n + max(i, j)`` (once per triangle side)."""
    a, b = triangles, np.roll(triangles, -1, axis=1)
    return np.sort((np.minimum(a, b) * n + np.maximum(a, b)).ravel())


def _check_connected(
    name: str, line: NDArray[np.int64], closed: bool, vertices: NDArray[np.float32],
    edges: NDArray[np.int64], gap: float,
) -> None:  # fmt: skip
    a = np.asarray(line if not closed else np.concatenate([line, line[:1]]), np.int64)
    n = len(vertices)
    first, second = a[:-1], a[1:]
    keys = np.minimum(first, second) * n + np.maximum(first, second)
    at = np.minimum(np.searchsorted(edges, keys), max(len(edges) - 1, 0))
    on_edge = edges[at] == keys if len(edges) else np.zeros(len(keys), bool)
    # the repeated vertices and the steps that share no mesh edge, in the line's order
    for k in np.flatnonzero(~on_edge | (first == second)).tolist():
        i, j = int(first[k]), int(second[k])
        if i == j:
            raise RigError(f"feature line {name!r}: vertex {i} repeats at positions {k}, {k + 1}")
        dist = float(np.linalg.norm(vertices[i] - vertices[j]))
        if dist > gap:
            raise RigError(
                f"feature line {name!r} is not connected: vertices {i} and {j} (positions {k} "
                f"and {k + 1}) share no mesh edge and are {dist:.4g} apart (allowed {gap:.4g})"
            )


def rig_document(
    head: Head, *, weights: bool | ArrayLike = True, generator: str | None = None
) -> dict[str, Any]:
    """The rig of ``head`` as the JSON document :func:`load_head` reads (:data:`RIG_FORMAT`,
    version :data:`RIG_VERSION`): the one rig writer (the packaged asset, ``.face`` headers).

    Parameters
    ----------
    head : Head
    weights : bool or (N,) array, default True
        The jaw weights to store: the head's (True), these (rounded to 6 digits either way), or
        none (False: the ``.face`` file keeps them as an array member).
    generator : str, optional
        Recorded as ``"generator"`` (the asset's is ``"facers.headgen"``).
    """
    doc: dict[str, Any] = {"format": RIG_FORMAT, "version": RIG_VERSION}
    if generator is not None:
        doc["generator"] = generator
    doc["vertex_count"] = head.n_vertices
    doc["feature_lines"] = {
        name: {
            "vertices": [int(i) for i in ids],
            "views": list(head.feature_line_views[name]),
            "closed": bool(head.feature_line_closed[name]),
        }
        for name, ids in head.feature_lines.items()
    }
    doc["landmarks"] = {k: int(i) for k, i in head.landmarks.items()}
    doc["muscles"] = [m._asdict() for m in head.muscle_specs]
    doc["jaw"] = {"pivot": [float(c) for c in head.jaw.pivot]}
    if weights is not False:
        w = head.jaw.weights if weights is True else np.asarray(weights, np.float64)
        doc["jaw"]["weights"] = [round(float(x), 6) for x in w]
    return doc


def _parse_feature_lines(
    top: Mapping[str, Any],
    vertices: NDArray[np.float32],
    triangles: NDArray[np.int64],
    source: str,
    check_lines: bool,
) -> tuple[dict[str, NDArray[np.int64]], dict[str, tuple[str, ...]], dict[str, bool]]:
    """A rig's ``feature_lines``: each line's vertices, views and closedness (:func:`parse_rig`)."""
    n = len(vertices)
    height = float(vertices[:, 1].max() - vertices[:, 1].min())
    edges = _edge_set(triangles, n) if check_lines else np.zeros(0, np.int64)
    fl = _as_mapping(_get(top, "feature_lines", source), f"{source}: feature_lines")
    missing = [k for k in FEATURE_LINE_NAMES if k not in fl]
    if missing:
        raise RigError(f"{source}: feature_lines: missing {', '.join(missing)}")
    unknown = [k for k in fl if k not in FEATURE_LINE_NAMES]
    if unknown:
        raise RigError(
            f"{source}: feature_lines: unknown {', '.join(unknown)} "
            f"(known: {', '.join(FEATURE_LINE_NAMES)})"
        )
    lines: dict[str, NDArray[np.int64]] = {}
    views: dict[str, tuple[str, ...]] = {}
    closed: dict[str, bool] = {}
    for name in FEATURE_LINE_NAMES:
        where = f"{source}: feature_lines.{name}"
        entry = _as_mapping(fl[name], where)
        idx = _get(entry, "vertices", where)
        if not isinstance(idx, list) or len(idx) < 2:
            raise RigError(f"{where}.vertices: expected a list of at least 2 vertex indices")
        arr = np.array([_as_index(i, f"{where}.vertices[{k}]", n) for k, i in enumerate(idx)])
        vw = _get(entry, "views", where)
        if not isinstance(vw, list) or not vw or any(v not in _VIEWS for v in vw):
            raise RigError(
                f"{where}.views: expected a non-empty list of 'front'/'side', got {vw!r}"
            )
        cl = _get(entry, "closed", where)
        if not isinstance(cl, bool):
            raise RigError(f"{where}.closed: expected true or false, got {cl!r}")
        if check_lines:
            _check_connected(name, arr, cl, vertices, edges, LINE_GAP * height)
        lines[name] = arr.astype(np.int64)
        views[name] = tuple(vw)
        closed[name] = cl
    return lines, views, closed


def _parse_muscles(top: Mapping[str, Any], source: str, n: int) -> list[MuscleSpec]:
    """A rig's ``muscles``: every known muscle once, each valid (:func:`parse_rig`)."""
    ms = _get(top, "muscles", source)
    if not isinstance(ms, list):
        raise RigError(f"{source}: muscles: expected a list")
    known = [r.name for r in muscle_rows()]
    muscles: list[MuscleSpec] = []
    for k, m in enumerate(ms):
        where = f"{source}: muscles[{k}]"
        mm = _as_mapping(m, where)
        name = _get(mm, "name", where)
        if name not in known:
            raise RigError(f"{where}: unknown muscle {name!r} (known: {', '.join(known)})")
        where = f"{source}: muscle {name}"
        muscles.append(
            MuscleSpec(
                name=name,
                skin=_as_point(_get(mm, "skin", where), f"{where}.skin"),
                bone=_as_point(_get(mm, "bone", where), f"{where}.bone"),
                rs=_as_number(_get(mm, "rs", where), f"{where}.rs"),
                rf=_as_number(_get(mm, "rf", where), f"{where}.rf"),
                zone_deg=_as_number(_get(mm, "zone_deg", where), f"{where}.zone_deg"),
                k=_as_number(_get(mm, "k", where), f"{where}.k"),
                skin_vertex=_as_index(_get(mm, "skin_vertex", where), f"{where}.skin_vertex", n),
                bone_vertex=_as_index(_get(mm, "bone_vertex", where), f"{where}.bone_vertex", n),
            )
        )
    names = [m.name for m in muscles]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise RigError(f"{source}: muscles: duplicated {', '.join(dup)}")
    missing = [x for x in known if x not in names]
    if missing:
        raise RigError(f"{source}: muscles: missing {', '.join(missing)}")
    for m in muscles:
        try:
            Muscle(m.name, m.skin, m.bone, m.rs, m.rf, m.zone_deg, m.k)
        except InputError as exc:
            raise RigError(f"{source}: muscle {m.name}: {exc}") from None
    return muscles


def _parse_jaw(
    top: Mapping[str, Any], source: str, n: int, jaw_weights: NDArray[np.float32] | None
) -> Jaw:
    """A rig's ``jaw``: its pivot and the (n,) weights in [0, 1], or ``jaw_weights`` in their
    place (:func:`parse_rig`)."""
    jaw_in = _as_mapping(_get(top, "jaw", source), f"{source}: jaw")
    pivot = np.asarray(_as_point(_get(jaw_in, "pivot", f"{source}: jaw"), f"{source}: jaw.pivot"))
    w = _get(jaw_in, "weights", f"{source}: jaw") if jaw_weights is None else jaw_weights
    if jaw_weights is not None:
        w = np.asarray(jaw_weights)
        if w.shape != (n,):
            raise RigError(f"{source}: jaw weights: expected shape ({n},), got {w.shape}")
    elif not isinstance(w, list):
        raise RigError(f"{source}: jaw.weights: expected a list of {n} numbers")
    if len(w) != n:
        raise RigError(f"{source}: jaw.weights: has {len(w)} entries but the mesh has {n} vertices")
    try:
        weights = np.asarray(w, dtype=np.float64)
    except (TypeError, ValueError):
        raise RigError(f"{source}: jaw.weights: entries must be numbers") from None
    if weights.ndim != 1:
        raise RigError(f"{source}: jaw.weights: entries must be numbers")
    bad = np.flatnonzero(~((weights >= 0.0) & (weights <= 1.0)))  # also catches NaN
    if bad.size:
        raise RigError(
            f"{source}: jaw.weights[{int(bad[0])}] = {weights[bad[0]]} is outside [0, 1] "
            f"({bad.size} such entries)"
        )
    return Jaw(pivot=pivot.astype(np.float64), weights=weights.astype(np.float32))


def parse_rig(
    rig: Any,
    vertices: NDArray[np.float32],
    triangles: NDArray[np.int64],
    source: str = "rig",
    *,
    jaw_weights: NDArray[np.float32] | None = None,
    check_lines: bool = True,
) -> Head:
    """Validate a rig (the parsed JSON) against its mesh and build the :class:`Head`.

    ``jaw_weights`` (N,) replaces the rig's ``jaw.weights`` (a ``.face`` file keeps them as an
    array); ``check_lines=False`` skips the check that consecutive feature-line vertices share
    an edge (a rig authoring check; a fitted face's lines are its generic head's)."""
    n = len(vertices)
    top = _as_mapping(rig, source)
    fmt = _get(top, "format", source)
    if fmt != RIG_FORMAT:
        raise RigError(f"{source}: 'format' must be {RIG_FORMAT!r}, got {fmt!r}")
    version = _get(top, "version", source)
    if version != RIG_VERSION:
        raise RigError(
            f"{source}: unsupported rig version {version!r} (this facers reads {RIG_VERSION})"
        )
    count = _get(top, "vertex_count", source)
    if count != n:
        raise RigError(f"{source}: 'vertex_count' is {count!r} but the mesh has {n} vertices")

    lines, views, closed = _parse_feature_lines(top, vertices, triangles, source, check_lines)

    lm_in = _as_mapping(_get(top, "landmarks", source), f"{source}: landmarks")
    missing = [k for k in LANDMARK_NAMES if k not in lm_in]
    if missing:
        raise RigError(f"{source}: landmarks: missing {', '.join(missing)}")
    landmarks = {k: _as_index(v, f"{source}: landmarks.{k}", n) for k, v in lm_in.items()}

    muscles = _parse_muscles(top, source, n)
    jaw = _parse_jaw(top, source, n, jaw_weights)
    return Head(
        vertices=vertices,
        triangles=triangles,
        feature_lines=lines,
        feature_line_views=views,
        feature_line_closed=closed,
        landmarks=landmarks,
        muscles=muscles,
        jaw=jaw,
    )


def load_head(obj_path: str | Path, rig_path: str | Path) -> Head:
    """Load a user-supplied generic head: an OBJ mesh and its JSON rig (format above).

    Raises
    ------
    FacersIOError
        A file cannot be read or is not a valid OBJ / JSON document.
    RigError
        The rig is malformed or does not fit the mesh (the message says what and where).
    """
    v, t = read_obj(obj_path)
    rp = Path(rig_path)
    try:
        rig = json.loads(rp.read_text(encoding="utf-8"))
    except OSError as exc:
        raise FacersIOError(f"{rp}: cannot read rig file ({exc})") from None
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise FacersIOError(f"{rp}: not a JSON document ({exc})") from None
    return parse_rig(rig, v, t, source=str(rp))


@lru_cache(maxsize=1)
def _generic() -> Head:
    base = resources.files("facers") / _DATA
    with resources.as_file(base / GENERIC_OBJ) as obj, resources.as_file(base / GENERIC_RIG) as rig:
        return load_head(obj, rig)


def load_generic() -> Head:
    """The packaged generic head (parsed once; treat the arrays as read-only)."""
    return _generic()
