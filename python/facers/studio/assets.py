"""What the 3D view loads: a face's ``.glb`` and its spec, a pair for the morph, cameras.

A single face is ``head.export(path.glb)`` (:meth:`facers.Head.export`): the neutral mesh, one
morph target per muscle (weight 1 = the largest contraction a Table 2 preset gives it, so a
contraction c is the weight ``c / scale``; :func:`facers.export.head_rig`) and the jaw as a
skinned joint. The page sets weights; the mesh never travels again until the face changes.

A pair (A, B) for the morph panel is one ``.glb`` on A's mesh (:func:`pair_spec`): A's muscle
targets, B's muscle targets (suffix ``@b``) and the shape target ``shape_b`` = B − A, with A's
texture, plus B's texture and texture coordinates by URL. The page shows, at t and
contractions c (weights w = c / scale):

    V = V_A + t·(V_B − V_A) + Σ_m w_m·((1 − t)·D^A_m + t·D^B_m),   then the jaw about the lerped
                                                                    pivot,
    colour = (1 − t)·texture_A(uv_A) + t·texture_B(uv_B)           (eq. 9 at each pixel).

At t = 0 and 1 this is :meth:`facers.Face.pose` of A and B exactly. Between, the muscles'
fields are blended rather than recomputed on the lerped rig as :func:`facers.morph` does: the
difference is measured in ``tests/test_studio_assets.py`` (well under a pixel at 560²). Both
faces use the pair's shared per-corner uv table (:func:`facers.morph`'s), so one vertex split
(:func:`facers.export.split_seams`) serves both texture layouts.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from ..errors import FacersIOError, InputError
from ..export import GlbRig, export_mesh, head_rig, split_seams, vertex_normals
from ..head import Head
from ..morph import morph
from ..render import Camera, neck_fade
from .session import Files

__all__ = [
    "SHAPE_TARGET",
    "SUFFIX_B",
    "camera_from_spec",
    "camera_spec",
    "face_spec",
    "glb_vertex_of",
    "muscle_scales",
    "pair_spec",
    "positions_file",
    "view_camera",
]

#: The pair .glb's names: B's muscle targets end in SUFFIX_B, B − A is SHAPE_TARGET.
SUFFIX_B = "@b"
SHAPE_TARGET = "shape_b"

#: The media type of the raw arrays the view fetches.
OCTETS = "application/octet-stream"

#: The jaw angle the default cameras leave room for (degrees), as facers' contact sheets do.
FRAME_JAW_DEG = 12.0


def muscle_scales(head: Head) -> list[float]:
    """The contraction of each muscle at morph-target weight 1 (``head.muscle_names`` order)."""
    return [float(s) for s in head_rig(head).extras["target_contraction"]]


def _textured(head: Head) -> bool:
    return head.texture is not None and head.uv is not None


def glb_vertex_of(head: Head, uv_triangles: Any = None) -> NDArray[np.int64] | None:
    """For each vertex of the head's .glb, the head's vertex (None: the same vertices).

    A textured head's .glb splits vertices at the texture seam (:func:`facers.export
    .split_seams`); ``uv_triangles`` overrides the head's per-corner table (a pair's)."""
    corners = head.uv_triangles if uv_triangles is None else uv_triangles
    if not _textured(head) or corners is None:
        return None
    vertex_of, _, _ = split_seams(head.triangles, corners)
    return vertex_of


def _line_ids(head: Head, vertex_of: NDArray[np.int64] | None) -> dict[str, dict[str, Any]]:
    """Each feature line as .glb vertex indices (one copy of a split vertex)."""
    out: dict[str, dict[str, Any]] = {}
    for name, ids in head.feature_lines.items():
        ids = np.asarray(ids, np.int64)
        if vertex_of is not None:
            j = np.searchsorted(vertex_of, ids)  # vertex_of is sorted (np.unique of pairs)
            j = np.clip(j, 0, len(vertex_of) - 1)
            ids = j[vertex_of[j] == ids]
        out[name] = {"ids": ids.tolist(), "closed": bool(head.feature_line_closed[name])}
    return out


def view_camera(
    head: Head,
    view: str,
    size: tuple[int, int],
    projection: str = "orthographic",
) -> tuple[Camera, NDArray[np.float64]]:
    """The studio's camera for a named view: :meth:`facers.Camera.for_view` framing the
    neutral head with the jaw open (room for every preset), and the orbit target (the frame's
    centre). ``size`` is (height, width)."""
    opened = head.pose(jaw_deg=FRAME_JAW_DEG)
    both = np.concatenate([np.asarray(head.vertices, np.float64), opened.astype(np.float64)])
    camera = Camera.for_view(view, both, size=size, projection=projection, margin=0.04)  # type: ignore[arg-type]
    target = 0.5 * (both.min(axis=0) + both.max(axis=0))
    return camera, target


def camera_spec(camera: Camera, target: Any = None) -> dict[str, Any]:
    """A :class:`facers.Camera` as the JSON the view takes (and :func:`camera_from_spec`
    reads back)."""
    out: dict[str, Any] = {
        "rotation": np.asarray(camera.rotation).tolist(),
        "translation": np.asarray(camera.translation).tolist(),
        "focal": float(camera.focal),
        "principal": np.asarray(camera.principal).tolist(),
        "width": int(camera.width),
        "height": int(camera.height),
        "projection": camera.projection,
        "near": float(camera.near),
    }
    if target is not None:
        out["target"] = [float(x) for x in np.asarray(target).reshape(3)]
    return out


def camera_from_spec(spec: Mapping[str, Any]) -> Camera:
    """The :class:`facers.Camera` of a view's camera spec (e.g. the page's current camera)."""
    try:
        rotation = np.asarray(spec["rotation"], np.float64)
        # the page computes the rotation in float32-ish JavaScript: re-orthonormalize
        u, _, vt = np.linalg.svd(rotation)
        rotation = u @ vt
        return Camera(
            rotation=rotation,
            translation=np.asarray(spec["translation"], np.float64),
            focal=float(spec["focal"]),
            principal=np.asarray(spec["principal"], np.float64),
            width=int(spec["width"]),
            height=int(spec["height"]),
            projection=spec.get("projection", "orthographic"),
            near=float(spec.get("near", 1e-3)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"camera: not a camera spec ({exc})") from None


def face_spec(head: Head, files: Files, stem: str, version: int = 0) -> dict[str, Any]:
    """Write ``head``'s .glb into the session and describe it for the view.

    Returns
    -------
    dict
        ``url`` (with ``?v=version``), ``muscles`` (target names, the weights' order),
        ``scales`` (contraction at weight 1), ``lines`` (feature lines as .glb vertices),
        ``pair`` (None), ``fade`` (the neck's fade heights, :func:`facers.neck_fade`, twice:
        the view fades the neck into its background as :func:`facers.render` does).
    """
    path = files.path(f"{stem}.glb")
    head.export(path)
    url = files.add(path, f"{stem}.glb", media_type="model/gltf-binary")
    return {
        "url": f"{url}?v={version}",
        "muscles": list(head.muscle_names),
        "scales": muscle_scales(head),
        "lines": _line_ids(head, glb_vertex_of(head)),
        "pair": None,
        "fade": [*neck_fade(head), *neck_fade(head)],
    }


def positions_file(shown: Head, vertices: Any, files: Files, stem: str) -> str:
    """New vertex positions for the .glb of ``shown`` (the face the view shows): a re-fitted
    mesh shown before its texture is made. Writes float32 positions then normals, both
    (K, 3) in the .glb's vertex order (:func:`glb_vertex_of`), and returns the file's URL
    (:meth:`facers.studio.view.FaceView.set_positions`)."""
    v = np.asarray(vertices, np.float32)
    if v.shape != (shown.n_vertices, 3):
        raise InputError(f"vertices: expected ({shown.n_vertices}, 3), got {v.shape}")
    normals = vertex_normals(v, shown.triangles)
    vertex_of = glb_vertex_of(shown)
    if vertex_of is not None:
        v, normals = v[vertex_of], normals[vertex_of]
    data = np.concatenate([v.reshape(-1), np.asarray(normals, np.float32).reshape(-1)])
    return files.write(data.tobytes(), f"{stem}.positions.bin", media_type=OCTETS)


def _png(image: NDArray[np.uint8]) -> bytes:
    ok, data = cv2.imencode(".png", cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2BGR))
    if not ok:
        raise FacersIOError("texture: PNG encoding failed")
    return bytes(data.tobytes())


def pair_spec(a: Head, b: Head, files: Files, stem: str, version: int = 0) -> dict[str, Any]:
    """Write the pair's .glb (module docstring), B's texture and uv, and describe them.

    Raises
    ------
    InputError
        Faces of different topology or rigs, one textured and one not (as :func:`facers.morph`).
    """
    from ._fit import Face

    if not isinstance(a, Face) or not isinstance(b, Face):
        raise InputError("morph: pick two fitted faces (the generic head has no photos or texture)")
    shared = morph(a, b, 0.0)  # checks the pair; its uv_triangles are the shared table
    rig_a, rig_b = head_rig(a), head_rig(b)
    targets: dict[str, Any] = dict(rig_a.targets)
    targets.update({f"{n}{SUFFIX_B}": d for n, d in rig_b.targets.items()})
    targets[SHAPE_TARGET] = np.asarray(b.vertices, np.float32) - np.asarray(a.vertices, np.float32)
    rig = GlbRig(
        targets=targets,
        jaw_pivot=a.jaw.pivot,
        jaw_weights=a.jaw.weights,
        extras={**rig_a.extras, "pair": {"suffix": SUFFIX_B, "shape_target": SHAPE_TARGET}},
    )
    path = files.path(f"{stem}.glb")
    textured = _textured(a)
    export_mesh(
        path,
        a.vertices,
        a.triangles,
        uv=a.uv if textured else None,
        texture=a.texture if textured else None,
        uv_triangles=shared.uv_triangles if textured else None,
        rig=rig,
        name="facers_pair",
    )
    url = files.add(path, f"{stem}.glb", media_type="model/gltf-binary")
    pair: dict[str, Any] = {
        "suffix": SUFFIX_B,
        "shape_target": SHAPE_TARGET,
        "jaw_pivot_a": [float(x) for x in a.jaw.pivot],
        "jaw_pivot_b": [float(x) for x in b.jaw.pivot],
        "texture": None,
        "uv": None,
    }
    vertex_of = None
    if textured and b.texture is not None and b.uv is not None:
        vertex_of, uv_of, _ = split_seams(a.triangles, shared.uv_triangles)
        uv_b = np.ascontiguousarray(np.asarray(b.uv, np.float32)[uv_of])
        pair["uv"] = files.write(uv_b.tobytes(), f"{stem}.uv_b.bin", media_type=OCTETS)
        pair["texture"] = files.write(
            _png(b.texture), f"{stem}.texture_b.png", media_type="image/png"
        )
    return {
        "url": f"{url}?v={version}",
        "muscles": list(a.muscle_names),
        "scales": muscle_scales(a),
        "lines": _line_ids(a, vertex_of),
        "pair": pair,
        "fade": [*neck_fade(a), *neck_fade(b)],  # A's and B's, mixed by the morph's t
    }
