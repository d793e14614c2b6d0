"""Mesh export: Wavefront OBJ (+ MTL and PNG) and glTF 2.0 binary (.glb).

The .glb carries the expression rig so that any glTF viewer plays facers' expressions: one morph
target per muscle (exact, since muscles add up on the neutral mesh), the presets as animations
(and in ``extras``), and the jaw as a joint with skin weights.

Texture coordinates follow glTF (origin top-left, v down); OBJ's ``vt`` is written as
``(u, 1 − v)`` because OBJ puts the origin bottom-left.

Per-corner texture coordinates (a texture seam, e.g. where the mosaic's two ends meet at the back
of the head, :mod:`facers.texture`): ``uv`` is then a table (M, 2) and ``uv_triangles`` (T, 3)
indexes it per corner. The OBJ writes the whole table as ``vt`` and ``f v/vt/vn`` per corner;
glTF has one attribute set per vertex, so the .glb **splits** every vertex whose corners use
different uv rows: one glTF vertex per distinct (vertex, uv row) pair, each copy with the
vertex's position, normal, morph-target deltas and skin weights (the copies move together).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ._io import atomic_outputs, output_path
from ._validate import as_float_array, as_image, as_indices
from .errors import FacersIOError, InputError, ShapeError
from .expressions import DEFAULT_RULE, GAIN, PRESETS, contraction_vector

if TYPE_CHECKING:  # imported where a .glb is written: pygltflib costs 0.12 s to import
    import pygltflib

__all__ = ["GlbRig", "export_mesh", "head_rig", "split_seams", "vertex_normals"]

#: The colour of untextured exports (a neutral skin tone, linear RGBA).
SKIN_RGBA = (0.80, 0.62, 0.52, 1.0)


def vertex_normals(vertices: Any, triangles: Any) -> NDArray[np.float32]:
    """Area-weighted unit vertex normals.

    Parameters
    ----------
    vertices : (N, 3) float
    triangles : (T, 3) int
        Counter-clockwise seen from outside.

    Returns
    -------
    (N, 3) float32
        Unit normals; vertices used by no triangle get (0, 0, 1).
    """
    v = as_float_array(vertices, "vertices", ("N", 3), np.float64)
    t = as_indices(triangles, "triangles", ("T", 3), len(v)).astype(np.intp)
    face = np.cross(v[t[:, 1]] - v[t[:, 0]], v[t[:, 2]] - v[t[:, 0]])  # length = 2 · area
    # per component, one bincount over the three corners (np.add.at is ~10x slower)
    corners = t.T.ravel()
    n = np.stack(
        [np.bincount(corners, np.tile(face[:, c], 3), minlength=len(v)) for c in range(3)],
        axis=1,
    )
    length = np.linalg.norm(n, axis=1, keepdims=True)
    n = np.where(length > 0, n / np.where(length > 0, length, 1.0), [0.0, 0.0, 1.0])
    return n.astype(np.float32)


@dataclass(frozen=True)
class GlbRig:
    """What a .glb carries besides the mesh.

    Attributes
    ----------
    targets : mapping of name → (N, 3) float
        Morph-target displacements (glTF weight 1 adds the whole displacement).
    presets : mapping of preset name → (weights per target, jaw angle in degrees)
        Written as one two-key animation each (neutral at t = 0, the preset at t = 1 s) and in
        ``extras``.
    jaw_pivot : (3,) float or None
        The jaw joint's position; with ``jaw_weights`` makes a two-joint skin (head, jaw).
    jaw_weights : (N,) float in [0, 1] or None
        Skin weight of the jaw joint per vertex (the head joint gets 1 − w). glTF blends the
        two joint transforms linearly, so a half-weighted vertex follows the chord of the arc
        that ``facers.jaw_rotate`` (which scales the angle) moves it along: identical at weights
        0 and 1, within a few thousandths of a unit between for jaw angles under 20°.
    extras : mapping
        Written into the asset's ``extras.facers``.
    weights : sequence of float, optional
        The mesh's default morph weights (the pose a viewer shows before any animation).
    jaw_deg : float
        The jaw joint's default opening in degrees.
    """

    targets: Mapping[str, Any] = field(default_factory=dict)
    presets: Mapping[str, tuple[Sequence[float], float]] = field(default_factory=dict)
    jaw_pivot: Any = None
    jaw_weights: Any = None
    extras: Mapping[str, Any] = field(default_factory=dict)
    weights: Sequence[float] | None = None
    jaw_deg: float = 0.0


def head_rig(
    head: Any,
    rule: str = DEFAULT_RULE,
    *,
    contractions: Any = None,
    jaw_deg: float = 0.0,
) -> GlbRig:
    """The .glb rig of a :class:`facers.Head`: one morph target per muscle, Table 2's presets
    as animations, the jaw as a skinned joint.

    Morph target m is muscle m's displacement at the largest contraction any preset gives it
    (so preset weights lie in [0, 1]); because muscles add up on the neutral mesh, weights
    ``c_m / scale_m`` reproduce ``head.pose(contractions=c)`` exactly (jaw closed). The scales
    are stored in ``extras.facers.target_contraction``.

    Parameters
    ----------
    head : Head
    rule : {"simpleface", "paper"}
    contractions : (M,) float, optional
        Default pose, in Table 2's units (see :func:`facers.expressions.contraction_vector`).
    jaw_deg : float
        Default jaw opening.
    """
    if rule not in GAIN:
        raise InputError(f"rule: unknown rule {rule!r}; valid: {', '.join(GAIN)}")
    names = list(head.muscle_names)
    table = np.array([contraction_vector(names, p)[0] for p in PRESETS])  # (presets, M)
    scales = table.max(axis=0)
    scales[scales <= 0] = 0.02  # a muscle no preset uses: weight 1 = contraction 0.02
    fields = head.player(rule).unit_fields()  # (M, N, 3), contraction 1
    targets = {n: fields[i] * (GAIN[rule] * scales[i]) for i, n in enumerate(names)}
    presets = {p: ((table[i] / scales).tolist(), PRESETS[p].jaw_deg) for i, p in enumerate(PRESETS)}
    weights = None if contractions is None else (np.asarray(contractions) / scales).tolist()
    return GlbRig(
        targets=targets,
        presets=presets,
        jaw_pivot=head.jaw.pivot,
        jaw_weights=head.jaw.weights,
        extras={
            "rule": rule,
            "gain": GAIN[rule],
            "muscles": names,
            "target_contraction": scales.tolist(),
        },
        weights=weights,
        jaw_deg=float(jaw_deg),
    )


def export_mesh(
    path: str | os.PathLike[str],
    vertices: Any,
    triangles: Any,
    *,
    normals: Any = None,
    uv: Any = None,
    texture: Any = None,
    uv_triangles: Any = None,
    rig: GlbRig | None = None,
    name: str = "facers_head",
) -> Path:
    """Write a mesh to ``path`` in the format its suffix names (``.obj`` or ``.glb``).

    Parameters
    ----------
    path : str or PathLike
        ``.obj`` (writes ``.mtl`` and ``.png`` beside it when ``texture`` is given) or ``.glb``.
    vertices : (N, 3) float
    triangles : (T, 3) int
    normals : (N, 3) float, optional
        Defaults to :func:`vertex_normals`.
    uv : (N, 2) or (M, 2) float in [0, 1], optional
        Texture coordinates, origin top-left, v down: per vertex, or (with ``uv_triangles``)
        a table indexed per corner.
    texture : (H, W, 3) uint8, optional
        RGB texture image; needs ``uv``.
    uv_triangles : (T, 3) int, optional
        Per-corner indices into ``uv`` (module docstring); default: ``triangles``.
    rig : GlbRig, optional
        Morph targets, presets and jaw (``.glb`` only).
    name : str
        Mesh and material name.

    Returns
    -------
    Path
        The written file. Nothing is left behind if writing fails.
    """
    target = output_path(path)
    suffix = target.suffix.lower()
    v = as_float_array(vertices, "vertices", ("N", 3))
    t = as_indices(triangles, "triangles", ("T", 3), len(v))
    n = vertex_normals(v, t) if normals is None else as_float_array(normals, "normals", (len(v), 3))
    uv_t: NDArray[np.uint32] | None = None
    if uv_triangles is not None:
        if uv is None:
            raise InputError("uv_triangles: per-corner indices need a uv table")
        table = as_float_array(uv, "uv", ("M", 2))
        uv_t = as_indices(uv_triangles, "uv_triangles", (len(t), 3), len(table), what="uv rows")
        uv_arr: NDArray[np.float32] | None = table
    else:
        uv_arr = None if uv is None else as_float_array(uv, "uv", (len(v), 2))
    tex = None if texture is None else as_image(texture, "texture", channels=(3,))
    if tex is not None and uv_arr is None:
        raise InputError("texture: a texture needs per-vertex uv coordinates")
    if suffix == ".obj":
        if rig is not None and (rig.targets or rig.presets):
            raise InputError("rig: morph targets and presets need a .glb path, not .obj")
        _write_obj(target, v, t, n, uv_arr, tex, name, uv_t)
    elif suffix == ".glb":
        vertex_of, n_rig = None, len(v)
        if uv_t is not None and uv_arr is not None:
            vertex_of, uv_of, t = split_seams(t, uv_t)
            v, n, uv_arr = v[vertex_of], n[vertex_of], uv_arr[uv_of]
        _write_glb(target, v, t, n, uv_arr, tex, rig or GlbRig(), name, vertex_of, n_rig)
    else:
        raise FacersIOError(f"path: unknown mesh format {suffix!r} in {target} (use .obj or .glb)")
    return target


def split_seams(
    triangles: Any, uv_triangles: Any
) -> tuple[NDArray[np.int64], NDArray[np.int64], NDArray[np.uint32]]:
    """One vertex per distinct (vertex, uv row) pair of the corners (module docstring).

    Parameters
    ----------
    triangles, uv_triangles : (T, 3) int
        Position and uv indices per corner.

    Returns
    -------
    vertex_of : (K,) int64
        The original vertex of each new vertex (every original vertex used by a triangle
        appears; vertices no triangle uses are dropped).
    uv_of : (K,) int64
        The uv row of each new vertex.
    triangles : (T, 3) uint32
        The triangles over the new vertices.
    """
    t = np.asarray(triangles, np.int64).reshape(-1)
    u = np.asarray(uv_triangles, np.int64).reshape(-1)
    if t.shape != u.shape:
        raise ShapeError(f"uv_triangles: expected the shape of triangles {t.shape}, got {u.shape}")
    # One int64 key per (vertex, uv row) pair (indices are checked non-negative by the callers),
    # ordered as the pairs are lexicographically:
    # np.unique of 1-D keys is ~50 times faster than of rows (axis=0 sorts a void view).
    m = int(u.max()) + 1 if len(u) else 1
    unique, inverse = np.unique(t * m + u, return_inverse=True)
    new_t = inverse.reshape(-1, 3).astype(np.uint32)
    return unique // m, unique % m, new_t


def _write_obj(
    target: Path,
    v: NDArray[np.float32],
    t: NDArray[np.uint32],
    n: NDArray[np.float32],
    uv: NDArray[np.float32] | None,
    tex: NDArray[np.uint8] | None,
    name: str,
    uv_t: NDArray[np.uint32] | None = None,
) -> None:
    lines = [f"# facers export: {len(v)} vertices, {len(t)} triangles"]
    extra: list[Path] = []
    if tex is not None:
        extra = [target.with_suffix(".mtl"), target.with_suffix(".png")]
        lines.append(f"mtllib {extra[0].name}")
    lines.append(f"o {name}")
    body = [
        "\n".join(f"v {x:.6f} {y:.6f} {z:.6f}" for x, y, z in v),
        "\n".join(f"vn {x:.6f} {y:.6f} {z:.6f}" for x, y, z in n),
    ]
    f1 = t.astype(np.int64) + 1  # OBJ indices start at 1
    if uv is not None:
        body.append("\n".join(f"vt {a:.6f} {1.0 - b:.6f}" for a, b in uv))
        if tex is not None:
            body.append(f"usemtl {name}")
        ft = f1 if uv_t is None else uv_t.astype(np.int64) + 1
        body.append(
            "\n".join(
                f"f {a}/{ta}/{a} {b}/{tb}/{b} {c}/{tc}/{c}"
                for (a, b, c), (ta, tb, tc) in zip(f1.tolist(), ft.tolist(), strict=True)
            )
        )
    else:
        body.append("\n".join(f"f {a}//{a} {b}//{b} {c}//{c}" for a, b, c in f1))
    text = "\n".join(lines + body) + "\n"
    with atomic_outputs(target, *extra) as temps:
        temps[0].write_text(text)
        if tex is not None:
            mtl = ["newmtl " + name, "Ka 1 1 1", "Kd 1 1 1", "Ks 0 0 0", "d 1", "illum 1"]
            temps[1].write_text("\n".join([*mtl, f"map_Kd {extra[1].name}"]) + "\n")
            if not cv2.imwrite(str(temps[2]), cv2.cvtColor(tex, cv2.COLOR_RGB2BGR)):
                raise FacersIOError(f"path: cannot write the texture {extra[1]}")


class _Blob:
    """Accumulates the binary chunk of a .glb and its buffer views and accessors."""

    def __init__(self, gltf: pygltflib.GLTF2) -> None:
        self.gltf = gltf
        self.data = bytearray()

    def view(self, payload: bytes, target: int | None = None) -> int:
        import pygltflib

        while len(self.data) % 4:
            self.data.append(0)
        self.gltf.bufferViews.append(
            pygltflib.BufferView(
                buffer=0, byteOffset=len(self.data), byteLength=len(payload), target=target
            )
        )
        self.data.extend(payload)
        return len(self.gltf.bufferViews) - 1

    def accessor(
        self, array: NDArray[Any], kind: str, *, target: int | None = None, bounds: bool = False
    ) -> int:
        import pygltflib

        components = {
            np.dtype(np.float32): pygltflib.FLOAT,
            np.dtype(np.uint32): pygltflib.UNSIGNED_INT,
            np.dtype(np.uint8): pygltflib.UNSIGNED_BYTE,
        }
        arr = np.ascontiguousarray(array)
        view = self.view(arr.tobytes(), target)
        flat = arr.reshape(len(arr), -1)
        self.gltf.accessors.append(
            pygltflib.Accessor(
                bufferView=view,
                componentType=components[arr.dtype],
                count=len(arr),
                type=kind,
                min=flat.min(axis=0).tolist() if bounds else None,
                max=flat.max(axis=0).tolist() if bounds else None,
            )
        )
        return len(self.gltf.accessors) - 1


def _write_glb(
    target: Path,
    v: NDArray[np.float32],
    t: NDArray[np.uint32],
    n: NDArray[np.float32],
    uv: NDArray[np.float32] | None,
    tex: NDArray[np.uint8] | None,
    rig: GlbRig,
    name: str,
    vertex_of: NDArray[np.int64] | None = None,
    n_rig: int | None = None,
) -> None:
    """Write the .glb; with ``vertex_of`` the mesh was split at uv seams (:func:`split_seams`)
    and the rig's per-vertex arrays (``n_rig`` rows, the original vertices) are gathered
    through it.

    The buffer's layout follows the order of the steps: vertex attributes and morph targets,
    indices, the texture, the jaw's inverse bind matrices, the presets' keyframes."""
    import pygltflib

    gltf = pygltflib.GLTF2(asset=pygltflib.Asset(generator="facers", version="2.0"))
    blob = _Blob(gltf)
    gather = _Gather(len(v), vertex_of, n_rig)
    attrs, morphs = _attributes(blob, v, n, uv, rig, gather)
    indices = blob.accessor(t.reshape(-1), pygltflib.SCALAR, target=pygltflib.ELEMENT_ARRAY_BUFFER)
    gltf.materials.append(_material(blob, tex, name))
    primitive = pygltflib.Primitive(attributes=attrs, indices=indices, material=0, targets=morphs)
    gltf.meshes.append(_mesh(primitive, rig, name))
    gltf.nodes.append(pygltflib.Node(name=name, mesh=0))
    gltf.scenes.append(pygltflib.Scene(nodes=[0]))
    gltf.scene = 0
    jaw_node = _jaw_skin(blob, rig) if _skinned(rig) else None
    for preset, (preset_weights, jaw_deg) in rig.presets.items():
        _preset_animation(blob, preset, preset_weights, jaw_deg, len(rig.targets), jaw_node)
    gltf.extras = {
        "facers": {
            **rig.extras,
            "presets": {k: {"weights": list(map(float, w)), "jaw_deg": float(j)}
                        for k, (w, j) in rig.presets.items()},
        }
    }  # fmt: skip
    gltf.buffers.append(pygltflib.Buffer(byteLength=len(blob.data)))
    gltf.set_binary_blob(bytes(blob.data))
    with atomic_outputs(target) as temps:
        gltf.save_binary(str(temps[0]))


@dataclass(frozen=True)
class _Gather:
    """The rig's per-vertex arrays checked and, for a mesh split at uv seams, gathered onto its
    ``n`` vertices through ``vertex_of`` (from ``n_rig`` rows)."""

    n: int
    vertex_of: NDArray[np.int64] | None
    n_rig: int | None

    def __call__(self, a: Any, what: str, shape: tuple[int, ...]) -> NDArray[np.float32]:
        if self.vertex_of is None or self.n_rig is None:
            return as_float_array(a, what, shape)
        arr: NDArray[np.float32] = as_float_array(a, what, (self.n_rig, *shape[1:]))
        return arr[self.vertex_of]


def _skinned(rig: GlbRig) -> bool:
    return rig.jaw_pivot is not None and rig.jaw_weights is not None


def _attributes(
    blob: _Blob,
    v: NDArray[np.float32],
    n: NDArray[np.float32],
    uv: NDArray[np.float32] | None,
    rig: GlbRig,
    gather: _Gather,
) -> tuple[pygltflib.Attributes, list[pygltflib.Attributes]]:
    """The primitive's vertex attributes (position, normal, uv, the jaw's joints and weights)
    and one morph target per ``rig.targets`` entry."""
    import pygltflib

    attrs = pygltflib.Attributes(
        POSITION=blob.accessor(v, pygltflib.VEC3, target=pygltflib.ARRAY_BUFFER, bounds=True),
        NORMAL=blob.accessor(n, pygltflib.VEC3, target=pygltflib.ARRAY_BUFFER),
    )
    if uv is not None:
        attrs.TEXCOORD_0 = blob.accessor(uv, pygltflib.VEC2, target=pygltflib.ARRAY_BUFFER)
    morphs = []
    for key in rig.targets:
        d = gather(rig.targets[key], f"rig.targets[{key!r}]", (len(v), 3))
        morphs.append(pygltflib.Attributes(POSITION=blob.accessor(d, pygltflib.VEC3, bounds=True)))
    if _skinned(rig):
        w = gather(rig.jaw_weights, "rig.jaw_weights", (len(v),))
        if w.min() < 0 or w.max() > 1:
            raise InputError("rig.jaw_weights: weights must lie in [0, 1]")
        joints = np.zeros((len(v), 4), np.uint8)
        joints[:, 1] = 1
        weights = np.zeros((len(v), 4), np.float32)
        weights[:, 0] = 1.0 - w
        weights[:, 1] = w
        attrs.JOINTS_0 = blob.accessor(joints, pygltflib.VEC4, target=pygltflib.ARRAY_BUFFER)
        attrs.WEIGHTS_0 = blob.accessor(weights, pygltflib.VEC4, target=pygltflib.ARRAY_BUFFER)
    return attrs, morphs


def _material(blob: _Blob, tex: NDArray[np.uint8] | None, name: str) -> pygltflib.Material:
    """The one material: the texture as an embedded PNG, or the skin colour without one."""
    import pygltflib

    gltf = blob.gltf
    material = pygltflib.Material(name=name, doubleSided=False)
    pbr = pygltflib.PbrMetallicRoughness(metallicFactor=0.0, roughnessFactor=0.8)
    if tex is not None:
        ok, png = cv2.imencode(".png", cv2.cvtColor(tex, cv2.COLOR_RGB2BGR))
        if not ok:
            raise FacersIOError("texture: PNG encoding failed")
        gltf.images.append(
            pygltflib.Image(bufferView=blob.view(png.tobytes()), mimeType="image/png")
        )
        gltf.samplers.append(
            pygltflib.Sampler(magFilter=pygltflib.LINEAR, minFilter=pygltflib.LINEAR)
        )
        gltf.textures.append(pygltflib.Texture(sampler=0, source=0))
        pbr.baseColorTexture = pygltflib.TextureInfo(index=0)
    else:
        pbr.baseColorFactor = list(SKIN_RGBA)
    material.pbrMetallicRoughness = pbr
    return material


def _mesh(primitive: pygltflib.Primitive, rig: GlbRig, name: str) -> pygltflib.Mesh:
    """The mesh with its default morph weights and the targets' names."""
    import pygltflib

    target_names = list(rig.targets)
    mesh = pygltflib.Mesh(name=name, primitives=[primitive])
    if target_names:
        if rig.weights is None:
            mesh.weights = [0.0] * len(target_names)
        else:
            if len(rig.weights) != len(target_names):
                raise ShapeError(
                    f"rig.weights: expected {len(target_names)} weights, got {len(rig.weights)}"
                )
            mesh.weights = [float(w) for w in rig.weights]
        mesh.extras = {"targetNames": target_names}
    return mesh


def _jaw_skin(blob: _Blob, rig: GlbRig) -> int:
    """The jaw as a skinned joint: nodes ``head`` (1) and ``jaw`` (2) at the pivot, opened by
    ``rig.jaw_deg``, and the skin of node 0; returns the jaw's node."""
    import pygltflib

    gltf = blob.gltf
    pivot = as_float_array(rig.jaw_pivot, "rig.jaw_pivot", (3,))
    gltf.nodes.append(pygltflib.Node(name="head", children=[2]))
    half = np.radians(rig.jaw_deg) / 2.0
    gltf.nodes.append(
        pygltflib.Node(
            name="jaw",
            translation=pivot.tolist(),
            rotation=[float(np.sin(half)), 0.0, 0.0, float(np.cos(half))],
        )
    )
    ibm = np.stack([np.eye(4, dtype=np.float32)] * 2)
    ibm[1, :3, 3] = -pivot  # inverse bind matrix of the jaw: translate by −pivot
    ibm_t = np.ascontiguousarray(ibm.transpose(0, 2, 1))  # glTF matrices are column-major
    gltf.skins.append(
        pygltflib.Skin(
            name="jaw", joints=[1, 2], skeleton=1,
            inverseBindMatrices=blob.accessor(ibm_t.reshape(2, 16), pygltflib.MAT4),
        )
    )  # fmt: skip
    gltf.nodes[0].skin = 0
    gltf.scenes[0].nodes.append(1)
    return 2


def _preset_animation(
    blob: _Blob,
    preset: str,
    preset_weights: Any,
    jaw_deg: float,
    n_targets: int,
    jaw_node: int | None,
) -> None:
    """One preset as an animation from neutral to its morph weights (and jaw opening)."""
    import pygltflib

    wts = np.asarray(preset_weights, np.float32)
    if wts.shape != (n_targets,):
        raise ShapeError(f"rig.presets[{preset!r}]: expected {n_targets} weights, got {wts.shape}")
    times = blob.accessor(np.array([0.0, 1.0], np.float32), pygltflib.SCALAR, bounds=True)
    keyed = np.concatenate([np.zeros_like(wts), wts]).astype(np.float32)
    samplers = [pygltflib.AnimationSampler(input=times, output=blob.accessor(keyed, "SCALAR"))]
    channels = [
        pygltflib.AnimationChannel(
            sampler=0, target=pygltflib.AnimationChannelTarget(node=0, path="weights")
        )
    ]
    if jaw_node is not None and jaw_deg:
        half = np.radians(jaw_deg) / 2.0
        quats = np.array([[0, 0, 0, 1], [np.sin(half), 0, 0, np.cos(half)]], np.float32)
        samplers.append(
            pygltflib.AnimationSampler(input=times, output=blob.accessor(quats, pygltflib.VEC4))
        )
        channels.append(
            pygltflib.AnimationChannel(
                sampler=1,
                target=pygltflib.AnimationChannelTarget(node=jaw_node, path="rotation"),
            )
        )
    blob.gltf.animations.append(
        pygltflib.Animation(name=preset, samplers=samplers, channels=channels)
    )
