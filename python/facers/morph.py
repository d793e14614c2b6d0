"""3D morphs between two customized faces (paper §4): shape, rig and texture (eq. 9).

Both faces share the generic mesh's topology, so a morph interpolates vertex by vertex:
``V(t) = (1 − t)·V_A + t·V_B``. The rig moves with the mesh: muscle ends, the jaw pivot and
the jaw weights are interpolated the same way (every muscle end is its vertex plus an offset,
so interpolating the ends keeps them attached), and the feature lines and landmarks are the
same vertex indices in both faces. The texture morph (:func:`morph_texture`, eq. 9 in Rust)
does the same for texture coordinates and pixels.

Texture coordinates are ``(u, v) ∈ [0, 1]²`` with the origin at the image's top-left and v
growing downwards (as glTF); ``(u, v)`` is pixel ``(u·W − ½, v·H − ½)`` (u = 0 is the image's
left edge, not the centre of its first column).

Three entry points build on the kernel:

- :func:`morph` — one intermediate :class:`facers.Face` (posable, savable, exportable);
- :func:`morph_sequence` — frames from A to B, lazily: textures, meshes, rendered images or
  Faces. The image path is the fast one: per frame one vertex lerp and one render blending
  both textures at the render's samples (or, ``method="texture"``, one texture morph and one
  render), with one fixed camera for the whole sequence;
- :func:`write_morph` — a rendered sequence as a video or PNG frames, atomically (the
  ``facers morph`` command and ``facers batch`` call it; in :mod:`facers.morph_write`,
  re-exported here).

**The faces' texture layouts, paired per corner.** Eq. 9 pairs triangles: triangle k of A's uv
mesh with triangle k of B's, corner by corner. A textured face has ``uv`` (M, 2) and
``uv_triangles`` (T, 3) indexing it per corner (:mod:`facers.texture`: the per-vertex uv, then
every vertex's uv forced into the right strip, then into the left strip, and a row for the
inside of the mouth when the fit painted one; the few triangles that straddle the
back-of-head seam use the strip copies). Which triangles straddle can differ between two
faces, so a morph uses one table for both: a triangle takes strip copies if it does in either
face (face A's copies where both faces use copies and they differ), so that no triangle
crosses the whole mosaic between t = 0 and 1. Near the seam the two strips show the same back
of the head, so taking copies where one face did not changes little; the end points are exact
whatever the table (at t = 0 every covered pixel samples A at itself). Two fits' tables need
not even have the same rows (a fit without a mouth patch has one fewer; an older file may
have per-vertex uv only): then the morph's table has one row per distinct (row of A, row of
B) pair the corners use, with the strip copies shared in the same way where both tables have
them.

``facers.morph`` is the function :func:`morph`; this module's other functions are
``facers.morph_sequence`` and ``facers.write_morph``, or ``from facers.morph import ...``.

Measured (``benches/bench_sequence.py``: two fitted synthetic faces, 52 666 triangles, 1024²
textures, 512² renders, 60 frames; the 2-core machine shared with other jobs):
``morph_sequence(kind="image")`` (``method="direct"``, one two-texture render a frame)
108–139 frames/s at a load average of 0.5–1.8 (target 50), 280–430× the same sequence with
OpenCV per-triangle textures (0.29–0.33 frames/s); ``method="texture"`` 33–36 frames/s; video
encoding alone 840–850 frames/s (2026-12-18, after the renderer's AVX2 passes; before them,
58 frames/s at load 1.5–1.9 and 39–40 at 3–3.6, ``"texture"`` 24 and 15–18). An earlier build
gave, at load 1.8, 24 frames/s for ``"texture"`` and 43 for ``"direct"`` as two renders
blended; at load 3.6–4.4, 12 and 19. The single-pass render then cost
~20 ms of one core against ~2 × 15 ms for two renders. The eq. 9 kernel alone spends ~37 ms of
one core per 1024² texture on this mesh (previously ~47 ms: outside-chart texels now go through
the span kernels by runs instead of pixel by pixel; on two lightly loaded cores both builds
take ~34 ms) against ~6 ms for the same pixels in two large triangles: the face's uv triangles
are small (408 000 row spans of 2.5 pixels on average) and per-span overhead dominates; a
scalar path for short spans and f64 row-setup divisions were tried and measured slower on this
CPU.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import _core
from ._validate import (
    allocating,
    as_finite,
    as_float_array,
    as_image,
    as_indices,
    as_unit_interval,
    check_output_size,
    shape_str,
)
from .errors import InputError, ShapeError
from .expressions import DEFAULT_RULE, PRESETS
from .face import Face
from .head import Head, Jaw, MuscleSpec
from .morph_write import FOLDER_PATTERN as FOLDER_PATTERN
from .morph_write import VIDEO_SUFFIXES as VIDEO_SUFFIXES
from .morph_write import _morph_target as _morph_target
from .morph_write import _png_pattern as _png_pattern
from .morph_write import _write_pngs as _write_pngs
from .morph_write import write_morph
from .render import Camera, Light, neck_fade, render

__all__ = ["MORPH_KINDS", "morph", "morph_sequence", "morph_texture", "write_morph"]

#: What :func:`morph_sequence` yields, by ``kind``.
MORPH_KINDS: tuple[str, ...] = ("image", "texture", "mesh", "face")


def _as_uv(value: ArrayLike, name: str) -> NDArray[np.float32]:
    uv = as_float_array(value, name, ("V", 2))
    with allocating(name, "the range check"):
        bad = np.flatnonzero((uv < 0.0) | (uv > 1.0))
    if bad.size:
        raise InputError(
            f"{name}: texture coordinates must lie in [0, 1]; element {int(bad[0])} is "
            f"{uv.flat[bad[0]]}"
        )
    return uv


@overload
def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: Literal[False] = ...,
) -> NDArray[np.uint8]: ...


@overload
def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: Literal[True],
) -> tuple[NDArray[np.uint8], NDArray[np.bool_]]: ...


def morph_texture(
    tex_a: ArrayLike,
    uv_a: ArrayLike,
    tex_b: ArrayLike,
    uv_b: ArrayLike,
    triangles: ArrayLike,
    t: float,
    *,
    return_mask: bool = False,
) -> NDArray[np.uint8] | tuple[NDArray[np.uint8], NDArray[np.bool_]]:
    """The intermediate texture of a morph from face A to face B at ``t`` (eq. 9).

    The output has the linearly interpolated size ``round((1 - t)·size_A + t·size_B)`` (halves
    away from zero) and texture coordinates ``uv(t) = (1 - t)·uv_a + t·uv_b``. Each output pixel
    whose centre lies in a triangle of the ``uv(t)`` mesh, with barycentric weights
    ``(u, v, w)`` there, is
    ``(1 - t)·C_A(u·P1A + v·P2A + w·P3A) + t·C_B(u·P1B + v·P2B + w·P3B)``, sampling both
    textures bilinearly (clamped to the border) and rounding to nearest. Pixels on an edge shared
    by two triangles are written exactly once; where triangles of ``uv(t)`` overlap (a folded
    mesh), the later one wins.

    **Pixels covered by no triangle** (outside the uv charts) cross-dissolve the two textures at
    the same normalized position: pixel centre ``(u, v)`` of the output is sampled in both
    textures and blended with the same weights. So ``t = 0`` and ``t = 1`` reproduce ``tex_a``
    and ``tex_b`` everywhere (exactly, up to float rounding of the barycentric mapping).

    Parameters
    ----------
    tex_a : (H_a, W_a, C) or (H_a, W_a) uint8
        Texture of face A (C = 1..4), at most 2^24 pixels a side.
    uv_a : (V, 2) float
        Texture coordinates of A's vertices in [0, 1] (float32 inside).
    tex_b : (H_b, W_b, C) or (H_b, W_b) uint8
        Texture of face B, with the same number of channels.
    uv_b : (V, 2) float
        Texture coordinates of B's vertices in [0, 1].
    triangles : (T, 3) int
        The shared triangles (vertex indices).
    t : float
        Morph parameter in [0, 1].
    return_mask : bool, default False
        Also return the (H, W) bool mask of pixels covered by a triangle.

    Returns
    -------
    texture : (H, W, C) uint8, or (H, W) if both textures were 2D
        At most 16384 pixels a side (:data:`facers.warp.MAX_SIDE`): textures whose
        interpolated size is larger raise :class:`~facers.SizeError` naming the larger one.
    mask : (H, W) bool
        Only if ``return_mask``.

    Raises
    ------
    SizeError
        The output beyond the limit above, or out of memory (the message names the argument
        and the bytes).
    InputError, ShapeError, DTypeError, NonFiniteError, IndexRangeError
        Bad textures, texture coordinates (outside [0, 1]), triangles or ``t``.
    """
    was_2d = np.ndim(tex_a) == 2 and np.ndim(tex_b) == 2
    a = as_image(tex_a, "tex_a")
    b = as_image(tex_b, "tex_b")
    if a.shape[2] != b.shape[2]:
        raise ShapeError(f"tex_b: has {b.shape[2]} channels but tex_a has {a.shape[2]}")
    ua = _as_uv(uv_a, "uv_a")
    ub = _as_uv(uv_b, "uv_b")
    if ua.shape != ub.shape:
        raise ShapeError(
            f"uv_b: expected shape {shape_str(ua.shape)} (like uv_a), got {shape_str(ub.shape)}"
        )
    tris = as_indices(triangles, "triangles", ("T", 3), ua.shape[0])
    tt = as_unit_interval(t, "t")
    larger = "tex_a" if max(a.shape[:2]) >= max(b.shape[:2]) else "tex_b"
    size = [morph_size(a.shape[k], b.shape[k], tt) for k in (1, 0)]
    check_output_size(larger, "the morphed texture", size[0], size[1], a.shape[2] + 1)
    out, mask = _core.morph_texture(a, ua, b, ub, tris, tt, return_mask)
    if was_2d:
        out = out[:, :, 0]
    if return_mask:
        assert mask is not None
        return out, mask
    return out


def morph_size(a: int, b: int, t: float) -> int:
    """The morphed texture's side between sides ``a`` and ``b`` at ``t``: ``round((1 − t)·a +
    t·b)``, halves away from zero, at least 1 (``morph_size`` in rust/src/morph.rs; ``t`` as the
    core's float32)."""
    tt = float(np.float32(t))
    return max(1, math.floor((1.0 - tt) * a + tt * b + 0.5))


# --------------------------------------------------------------------------------------------
# Morphing two faces


def _lerp(a: NDArray[np.float32], b: NDArray[np.float32], t: float) -> NDArray[np.float32]:
    """``(1 − t)·a + t·b`` in float32, the kernel's arithmetic (``lerp2`` in rust/src/morph.rs),
    so a morph's uv table is the one its texture was rastered with."""
    tt = np.float32(t)
    out: NDArray[np.float32] = (np.float32(1.0) - tt) * a + tt * b
    return out


def _lerp3(p: tuple[float, ...], q: tuple[float, ...], t: float) -> tuple[float, float, float]:
    x, y, z = ((1.0 - t) * float(a) + t * float(b) for a, b in zip(p, q, strict=True))
    return (x, y, z)


def _as_face(value: Any, name: str) -> Face:
    if not isinstance(value, Face):
        raise InputError(
            f"{name}: expected a facers.Face (from facers.customize or facers.load), got "
            f"{type(value).__name__}"
        )
    return value


def _as_frames(value: Any) -> int:
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f"frames: expected an integer ≥ 2, got {value!r}")
    if value < 2:
        raise InputError(f"frames: need at least 2 frames (t = 0 and t = 1), got {int(value)}")
    return int(value)


def _corners(face: Face, name: str, triangles: NDArray[np.int64], rows: int) -> NDArray[np.int64]:
    """A face's per-corner uv indices (its ``uv_triangles``, or the triangles for per-vertex
    uv), checked against its uv table of ``rows`` rows."""
    if face.uv_triangles is None:
        if rows != len(face.vertices):
            raise ShapeError(
                f"{name}.uv: has {rows} rows but no uv_triangles; per-vertex uv needs "
                f"{len(face.vertices)}"
            )
        return triangles
    idx = as_indices(
        face.uv_triangles, f"{name}.uv_triangles", (len(triangles), 3), rows,
        what="texture coordinates",
    )  # fmt: skip
    return idx.astype(np.int64)


def _paired_corners(
    triangles: NDArray[np.int64], ca: NDArray[np.int64], cb: NDArray[np.int64], rows_a: int,
    rows_b: int, n: int,
) -> tuple[NDArray[np.int64], NDArray[np.int64]]:  # fmt: skip
    """The uv rows each face's triangle corners use in the morph (module docstring): their own,
    except that where both tables have facers' layout (the per-vertex rows and both strips'
    copies, 3N rows or more) a triangle that takes strip copies in one face takes them in both
    (A's where both do and they differ), when the other table has that row."""
    if min(rows_a, rows_b) < 3 * n:
        return ca, cb
    a_copies = (ca != triangles).any(axis=1, keepdims=True)
    shared = np.where(a_copies, ca, cb)
    usable = (shared < min(rows_a, rows_b)).all(axis=1, keepdims=True)
    return np.where(usable, shared, ca), np.where(usable, shared, cb)


class _Pair:
    """Two faces checked for morphing, with the arrays every frame needs, coerced once.

    Attributes
    ----------
    triangles : (T, 3) uint32
    va, vb : (N, 3) float32
    textured : bool
    ta, tb : (H, W, C) uint8 (textured only)
    ua, ub : (M, 2) float32
    uv_triangles : (T, 3) int64
        The shared per-corner table (module docstring); ``corners`` is the same as uint32.
    """

    def __init__(self, face_a: Any, face_b: Any) -> None:
        a = _as_face(face_a, "face_a")
        b = _as_face(face_b, "face_b")
        if a.n_vertices != b.n_vertices:
            raise InputError(
                f"face_b: the faces have different topology: face_a has {a.n_vertices} "
                f"vertices, face_b has {b.n_vertices}"
            )
        if a.triangles.shape != b.triangles.shape:
            raise InputError(
                f"face_b: the faces have different topology: face_a has {len(a.triangles)} "
                f"triangles, face_b has {len(b.triangles)}"
            )
        differ = np.flatnonzero((a.triangles != b.triangles).any(axis=1))
        if differ.size:
            k = int(differ[0])
            raise InputError(
                f"face_b: the faces have different topology: {differ.size} triangles differ "
                f"(first: triangle {k} is {a.triangles[k].tolist()} in face_a, "
                f"{b.triangles[k].tolist()} in face_b)"
            )
        if a.muscle_names != b.muscle_names:
            raise InputError(
                "face_b: the faces have different rigs: their muscles differ "
                f"({len(a.muscle_names)} and {len(b.muscle_names)} muscles)"
            )
        self.a, self.b = a, b
        self.fades = (neck_fade(a), neck_fade(b))  # every Head names its chin
        tris64 = np.asarray(a.triangles, np.int64)
        self.triangles = np.ascontiguousarray(tris64, dtype=np.uint32)
        self.va = np.ascontiguousarray(a.vertices, np.float32)
        self.vb = np.ascontiguousarray(b.vertices, np.float32)
        has = [f.texture is not None and f.uv is not None for f in (a, b)]
        if has[0] != has[1]:
            which, other = ("face_a", "face_b") if not has[0] else ("face_b", "face_a")
            raise InputError(
                f"{which}: has no texture but {other} has one; texture both "
                "(facers.texture.apply_texture) or neither (a shape-only morph)"
            )
        self.textured = has[0]
        if not self.textured:
            return
        assert a.texture is not None and b.texture is not None
        assert a.uv is not None and b.uv is not None
        self.ta = as_image(a.texture, "face_a.texture")
        self.tb = as_image(b.texture, "face_b.texture")
        if self.ta.shape[2] != self.tb.shape[2]:
            raise ShapeError(
                f"face_b.texture: has {self.tb.shape[2]} channels but face_a.texture has "
                f"{self.ta.shape[2]}"
            )
        ua = _as_uv(a.uv, "face_a.uv")
        ub = _as_uv(b.uv, "face_b.uv")
        ca = _corners(a, "face_a", tris64, len(ua))
        cb = _corners(b, "face_b", tris64, len(ub))
        if ua.shape == ub.shape:
            # One layout (the same rows mean the same in both tables): one shared per-corner
            # table, A's strip copies where A uses copies, else B's (module docstring).
            a_copies = (ca != tris64).any(axis=1, keepdims=True)
            shared = np.where(a_copies, ca, cb)
            self.ua, self.ub = ua, ub
        else:
            # Layouts that differ: eq. 9 pairs triangles, so a table of the distinct (row of A,
            # row of B) pairs that their corners use serves both faces.
            pa, pb = _paired_corners(tris64, ca, cb, len(ua), len(ub), a.n_vertices)
            pairs, inverse = np.unique(
                np.stack([pa.reshape(-1), pb.reshape(-1)], axis=1), axis=0, return_inverse=True
            )
            self.ua = np.ascontiguousarray(ua[pairs[:, 0]])
            self.ub = np.ascontiguousarray(ub[pairs[:, 1]])
            shared = inverse.reshape(tris64.shape).astype(np.int64)
        shared.flags.writeable = False
        self.uv_triangles = shared
        self.corners = np.ascontiguousarray(shared, dtype=np.uint32)

    def texture(self, t: float) -> NDArray[np.uint8]:
        """The intermediate texture at ``t`` (eq. 9)."""
        out, _ = _core.morph_texture(self.ta, self.ua, self.tb, self.ub, self.corners, t, False)
        return out

    def uv(self, t: float) -> NDArray[np.float32]:
        """The intermediate texture coordinates (M, 2) float32 at ``t``, those of
        :meth:`texture` (clipped to [0, 1] against the last float rounding)."""
        return np.clip(_lerp(self.ua, self.ub, t), 0.0, 1.0)

    def posed(
        self, preset: str | None, intensity: float, rule: str
    ) -> tuple[NDArray[np.float32], NDArray[np.float32]]:
        """Both faces in the pose (neutral without a preset)."""
        if preset is None:
            return self.va, self.vb
        if preset not in PRESETS:
            raise InputError(f"preset: unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
        k = as_finite(intensity, "intensity")
        return (
            self.a.pose(preset, intensity=k, rule=rule),
            self.b.pose(preset, intensity=k, rule=rule),
        )

    def face(self, t: float) -> Face:
        """The intermediate Face at ``t`` (:func:`morph`)."""
        a, b = self.a, self.b
        specs: list[MuscleSpec] = [
            ma._replace(
                skin=_lerp3(ma.skin, mb.skin, t),
                bone=_lerp3(ma.bone, mb.bone, t),
                rs=(1.0 - t) * ma.rs + t * mb.rs,
                rf=(1.0 - t) * ma.rf + t * mb.rf,
                zone_deg=(1.0 - t) * ma.zone_deg + t * mb.zone_deg,
                k=(1.0 - t) * ma.k + t * mb.k,
            )
            for ma, mb in zip(a.muscle_specs, b.muscle_specs, strict=True)
        ]
        wa = np.asarray(a.jaw.weights, np.float32)
        wb = np.asarray(b.jaw.weights, np.float32)
        jaw = Jaw(
            pivot=(1.0 - t) * np.asarray(a.jaw.pivot, np.float64)
            + t * np.asarray(b.jaw.pivot, np.float64),
            weights=np.clip(_lerp(wa, wb, t), 0.0, 1.0),
        )
        head = Head(
            _lerp(self.va, self.vb, t), a.triangles, a.feature_lines, a.feature_line_views,
            a.feature_line_closed, a.landmarks, specs, jaw,
        )  # fmt: skip
        near, name = (a, "face_a") if t <= 0.5 else (b, "face_b")
        report = {"morph": {"t": t, "photos_from": name}}
        photos = {k: np.array(v, copy=True) for k, v in near.photos.items()}
        out = Face(head, photos, near.projection, report)
        if self.textured:
            out.texture = self.texture(t)
            out.uv = self.uv(t)
            out.uv_triangles = np.array(self.uv_triangles, copy=True)
        return out


def morph(face_a: Face, face_b: Face, t: float) -> Face:
    """The face between ``face_a`` (t = 0) and ``face_b`` (t = 1), paper §4.

    Shape: ``V(t) = (1 − t)·V_A + t·V_B``. The rig interpolates with the mesh: muscle ends
    (and Table 1's numbers, equal in faces made from one generic head), the jaw pivot and the
    jaw weights; feature lines and landmarks are shared. So the morph can be posed:
    ``facers.morph(a, b, 0.5).pose("happy")``.

    Texture (both faces textured): the intermediate texture by eq. 9 (:func:`morph_texture`)
    at the interpolated size ``round((1 − t)·H_A + t·H_B)`` × ``round((1 − t)·W_A + t·W_B)``,
    ``uv = (1 − t)·uv_A + t·uv_B`` and the shared per-corner table (module docstring). Faces
    without a texture morph the shape only (``texture``, ``uv``, ``uv_triangles`` stay None);
    one textured face and one without is an error.

    Photos and projection are the nearer face's (``face_a``'s for t ≤ ½): the photos cannot be
    blended meaningfully (each face's photos are normalized to its own head), and they keep
    :meth:`facers.Face.save` and :meth:`facers.Face.project` working; ``report`` is
    ``{"morph": {"t": t, "photos_from": "face_a" | "face_b"}}``.

    Parameters
    ----------
    face_a, face_b : facers.Face
        Two faces of the same topology (same vertex count and identical triangles, as every
        face customized from one generic head).
    t : float
        In [0, 1].

    Returns
    -------
    facers.Face

    Raises
    ------
    InputError
        ``t`` outside [0, 1] or not finite; faces of different topology or rigs; one face
        textured and the other not; texture layouts that differ.

    Examples
    --------
    >>> half = facers.morph(a, b, 0.5)             # doctest: +SKIP
    >>> image = facers.render(half.pose("happy"), half.triangles, texture=half.texture,
    ...                       uv=half.uv, uv_triangles=half.uv_triangles)  # doctest: +SKIP
    """
    tt = as_unit_interval(t, "t")
    return _Pair(face_a, face_b).face(tt)


@overload
def morph_sequence(
    face_a: Face, face_b: Face, frames: int, *, kind: Literal["image", "texture"] = ...,
    view: str = ..., size: int | tuple[int, int] = ..., preset: str | None = ...,
    intensity: float = ..., rule: str = ..., camera: Camera | None = ...,
    light: Light | None = ..., background: Any = ..., prefetch: bool = ...,
    method: str = ...,
) -> Iterator[NDArray[np.uint8]]: ...  # fmt: skip
@overload
def morph_sequence(
    face_a: Face, face_b: Face, frames: int, *, kind: Literal["mesh"],
    view: str = ..., size: int | tuple[int, int] = ..., preset: str | None = ...,
    intensity: float = ..., rule: str = ..., camera: Camera | None = ...,
    light: Light | None = ..., background: Any = ..., prefetch: bool = ...,
    method: str = ...,
) -> Iterator[NDArray[np.float32]]: ...  # fmt: skip
@overload
def morph_sequence(
    face_a: Face, face_b: Face, frames: int, *, kind: Literal["face"],
    view: str = ..., size: int | tuple[int, int] = ..., preset: str | None = ...,
    intensity: float = ..., rule: str = ..., camera: Camera | None = ...,
    light: Light | None = ..., background: Any = ..., prefetch: bool = ...,
    method: str = ...,
) -> Iterator[Face]: ...  # fmt: skip


def morph_sequence(
    face_a: Face,
    face_b: Face,
    frames: int,
    *,
    kind: str = "image",
    view: str = "front",
    size: int | tuple[int, int] = 512,
    preset: str | None = None,
    intensity: float = 1.0,
    rule: str = DEFAULT_RULE,
    camera: Camera | None = None,
    light: Light | None = None,
    background: Any = (24, 24, 28),
    prefetch: bool = True,
    method: str = "direct",
) -> Iterator[Any]:
    """Frames of the morph from ``face_a`` to ``face_b``, lazily: frame i is at
    ``t = i / (frames − 1)``.

    The arguments are checked when this is called (not at the first frame). Per frame the
    image path runs one vertex lerp and one render, with one camera for the whole sequence
    (framed on both faces, neutral and posed), so the video does not jitter.

    **Two ways to an image** (``method``). ``"direct"`` (the default) evaluates eq. 9 at the
    render's own sample points: the mesh at t is rendered once with both textures
    (:func:`facers.render`'s ``texture_b``): each screen pixel interpolates A's and B's uv
    with the same (perspective-correct) barycentric weights, so it samples
    ``C_A(u·P1A + v·P2A + w·P3A)`` and ``C_B(u·P1B + …)`` bilinearly and blends them with
    weights 1 − t and t before shading: eq. 9 at that point, without the intermediate
    texture's pixel grid (one bilinear resampling fewer). It equals rendering A and B
    separately and blending the images to within one level of rounding (shading is linear in
    the colour). ``"texture"`` renders the true intermediate texture of eq. 9, as
    :func:`morph` makes it (one texture morph, eq. 9 in Rust, and one render per frame; with
    ``prefetch`` the next frame's texture is morphed in a worker thread while this frame
    renders, both kernels releasing the GIL). The two differ by that resampling (a mean of
    ~0.4 levels) and where the intermediate uv mesh folds over itself: the texture keeps one
    triangle's colours there, "direct" each triangle's own. "direct" costs no texture morph,
    so it is several times faster at 1024² textures and 512² renders
    (``benches/bench_sequence.py``; figures in the module docstring).

    **Posing.** With a ``preset``, both faces are posed once (their muscle players, eqs. 5–8)
    and each frame is the lerp of the two posed meshes. That is exactly posing the morph with
    the lerp of the two faces' muscle displacement fields and the lerped jaw pivot (a frame is
    linear in the neutral mesh and the fields, and the jaw turns every vertex by the same
    weight in both faces); it differs from ``morph(a, b, t).pose(preset)``, whose fields are
    recomputed on the intermediate mesh, by a small fraction of the displacement
    (tests/test_morph.py measures it).

    Parameters
    ----------
    face_a, face_b : facers.Face
        Same topology (see :func:`morph`).
    frames : int
        At least 2 (t = 0 and t = 1 included).
    kind : {"image", "texture", "mesh", "face"}
        What to yield: rendered RGB images (H, W, 3) uint8; intermediate textures (H_t, W_t, C)
        uint8 (needs textured faces); posed vertices (N, 3) float32; or intermediate
        :class:`facers.Face` objects (neutral: pose them yourself; ``preset`` is refused).
    view : str
        A named view (:data:`facers.VIEWS`); ignored with ``camera``.
    size : int or (height, width)
        Image size; ignored with ``camera``.
    preset : str, optional
        A Table 2 preset (:data:`facers.PRESETS`) held through the sequence.
    intensity : float
        Scales the preset.
    rule : str
        The muscle rule (:data:`facers.expressions.GAIN`).
    camera : facers.Camera, optional
        A camera of your own instead of the framing above.
    light : facers.Light, optional
        Default ``facers.Light()``.
    background : RGB
        Colour of empty pixels.
    prefetch : bool
        Image kind, ``"texture"`` method: morph the next texture in a worker thread.
    method : {"direct", "texture"}
        Image kind: evaluate eq. 9 at the render's samples (default), or render the eq. 9
        intermediate texture (above).

    Yields
    ------
    (H, W, 3) uint8, (H_t, W_t, C) uint8, (N, 3) float32 or facers.Face, by ``kind``.

    Raises
    ------
    InputError
        ``frames`` < 2 or not an integer, an unknown ``kind``/``view``/``preset``, and
        everything :func:`morph` refuses.
    """
    n = _as_frames(frames)
    if kind not in MORPH_KINDS:
        raise InputError(f"kind: expected one of {', '.join(MORPH_KINDS)}, got {kind!r}")
    pair = _Pair(face_a, face_b)
    ts = [i / (n - 1) for i in range(n)]
    if kind == "face":
        if preset is not None:
            raise InputError("preset: kind 'face' yields neutral faces; pose them with .pose")
        return (pair.face(t) for t in ts)
    if kind == "texture":
        if not pair.textured:
            raise InputError("kind: 'texture' needs textured faces; face_a has no texture")
        return (pair.texture(t) for t in ts)
    pa, pb = pair.posed(preset, intensity, rule)
    if kind == "mesh":
        return (_lerp(pa, pb, t) for t in ts)
    if camera is None:
        both = np.concatenate([pair.va, pair.vb, pa, pb])
        camera = Camera.for_view(view, both, size=size, margin=0.05)
    elif not isinstance(camera, Camera):
        raise InputError(f"camera: expected a facers.Camera, got {type(camera).__name__}")
    lit = Light() if light is None else light
    if not isinstance(lit, Light):
        raise InputError(f"light: expected a facers.Light, got {type(lit).__name__}")
    if method not in ("texture", "direct"):
        raise InputError(f"method: expected 'texture' or 'direct', got {method!r}")
    if method == "direct" and pair.textured:
        return _direct_images(pair, pa, pb, ts, camera, lit, background)
    return _images(pair, pa, pb, ts, camera, lit, background, prefetch)


def _fade(pair: _Pair, t: float) -> tuple[float, float]:
    """The neck's fade (:func:`facers.render.neck_fade`) of the morph at ``t``: both faces'
    heights interpolated."""
    (ta, ba), (tb, bb) = pair.fades
    return (1.0 - t) * ta + t * tb, (1.0 - t) * ba + t * bb


def _direct_images(
    pair: _Pair, pa: NDArray[np.float32], pb: NDArray[np.float32], ts: list[float],
    camera: Camera, light: Light, background: Any,
) -> Iterator[NDArray[np.uint8]]:  # fmt: skip
    """The ``"direct"`` image frames: eq. 9 at the render's samples, one two-texture render
    per frame (both uv tables interpolated per pixel, both textures sampled and blended)."""
    for t in ts:
        yield render(
            _lerp(pa, pb, t), pair.triangles, texture=pair.ta, uv=pair.ua,
            uv_triangles=pair.corners, texture_b=pair.tb, uv_b=pair.ub,
            uv_triangles_b=pair.corners, t=t, camera=camera, light=light, background=background,
            fade=_fade(pair, t),
        )  # fmt: skip


def _images(
    pair: _Pair, pa: NDArray[np.float32], pb: NDArray[np.float32], ts: list[float],
    camera: Camera, light: Light, background: Any, prefetch: bool,
) -> Iterator[NDArray[np.uint8]]:  # fmt: skip
    """The image frames of :func:`morph_sequence` (a generator: nothing runs until asked)."""
    if not pair.textured:
        for t in ts:
            yield render(_lerp(pa, pb, t), pair.triangles, camera=camera, light=light,
                         background=background, fade=_fade(pair, t))  # fmt: skip
        return
    pool = (
        ThreadPoolExecutor(max_workers=1, thread_name_prefix="facers-morph") if prefetch else None
    )
    try:
        pending: Future[NDArray[np.uint8]] | None = None
        for i, t in enumerate(ts):
            if pending is not None:
                texture = pending.result()
            else:
                texture = pair.texture(t)
            if pool is not None and i + 1 < len(ts):
                pending = pool.submit(pair.texture, ts[i + 1])
            yield render(
                _lerp(pa, pb, t), pair.triangles, texture=texture, uv=pair.uv(t),
                uv_triangles=pair.corners, camera=camera, light=light, background=background,
                fade=_fade(pair, t),
            )  # fmt: skip
    finally:
        if pool is not None:
            pool.shutdown(wait=True, cancel_futures=True)
