"""The preview renderer: a mesh (or a Head/Face) to an RGB image, seen from a named view.

Conventions (SPEC §0). The model frame has +y up, +z out of the face and +x the subject's left.
Views name the subject's own sides, as the photos do:

==========================  ============================  ===================================
view                        camera                        in the image
==========================  ============================  ===================================
``"front"``                 on +z, looking along −z        subject's left (+x) on the right
``"left"``                  on +x, looking along −x        the left cheek; nose points left
``"right"``                 on −x, looking along +x        the right cheek; nose points right
``"three_quarter"``         40° from front towards +x      between front and left
``"three_quarter_right"``   40° from front towards −x      between front and right
``"back"``                  on −z, looking along +z        back of the head; +x on the left
``"top"``                   on +y, looking down            +x on the right, nose down
==========================  ============================  ===================================

A :class:`Camera` holds a world→camera rotation ``R`` and translation ``t`` (``q = R·p + t``;
the camera frame is OpenCV's: x right, y down, z forward, so ``q.z`` is the depth) and a
projection to pixels whose centres sit at integer (col, row) coordinates:

- orthographic: ``(col, row) = (f·q.x + cx, f·q.y + cy)``;
- perspective: ``(col, row) = (f·q.x / q.z + cx, f·q.y / q.z + cy)``; triangles crossing the
  near plane ``q.z = near`` are clipped against it, parts behind it are not drawn.

:meth:`Camera.project` applies exactly these formulas, the renderer (Rust, ``rust/src/render.rs``)
too, so a vertex lands where ``project`` says (to float32 rounding). Build one camera with
:meth:`Camera.for_view` and pass it as ``camera=`` to render several meshes (animation frames)
identically.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import (
    MAX_OUTPUT_SIDE,
    allocating,
    as_finite,
    as_float_array,
    as_image,
    as_indices,
    as_positive,
    as_unit_interval,
    check_output_size,
)
from .errors import InputError, ShapeError

__all__ = [
    "MAX_SHININESS",
    "NECK_FADE",
    "UNLIT",
    "VIEWS",
    "Camera",
    "Light",
    "depth_map",
    "neck_fade",
    "render",
    "render_arguments",
    "view_rotation",
]

Projection = Literal["orthographic", "perspective"]

#: The named views and the azimuth of their camera (degrees from +z towards +x), or ``None``.
_VIEW_AZIMUTH: dict[str, float | None] = {
    "front": 0.0,
    "left": 90.0,
    "right": -90.0,
    "three_quarter": 40.0,
    "three_quarter_right": -40.0,
    "back": 180.0,
    "top": None,
}

#: The names :func:`render` and :meth:`Camera.for_view` accept.
VIEWS: tuple[str, ...] = tuple(_VIEW_AZIMUTH)

_DEFAULT_SIZE = 512
#: Largest :attr:`Light.shininess` (a highlight narrower than a degree).
MAX_SHININESS = 4096
#: Largest image side :func:`render` makes, in pixels (16384; larger sizes raise
#: :class:`~facers.SizeError`): the image and its depth map take 7 bytes a pixel, 1.75 GiB at
#: 16384².
MAX_SIDE: int = MAX_OUTPUT_SIDE
#: The fraction of the chin-to-cut height, from a head's neck cut up, over which
#: :func:`neck_fade` fades the neck into the background.
NECK_FADE = 0.5


def view_rotation(view: str) -> NDArray[np.float64]:
    """The world→camera rotation ``R`` (3, 3) float64 of a named view (rows: the camera's x, y
    and z axes in model coordinates). Raises :class:`~facers.InputError` listing the views."""
    if not isinstance(view, str) or view not in _VIEW_AZIMUTH:
        raise InputError(f"view: unknown view {view!r}; expected one of {', '.join(VIEWS)}")
    azimuth = _VIEW_AZIMUTH[view]
    if azimuth is None:  # top: looking down -y, image down = +z (the face towards the bottom)
        return np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])
    a = math.radians(azimuth)
    c, s = math.cos(a), math.sin(a)
    # Camera at (sin a, 0, cos a)·distance looking at the origin, image up = model +y.
    rot = np.array([[c, 0.0, -s], [0.0, -1.0, 0.0], [-s, 0.0, -c]])
    rot[np.abs(rot) < 1e-15] = 0.0  # exact zeros for the axis-aligned views
    return rot


def _as_size(size: Any) -> tuple[int, int]:
    """``size`` as (height, width): an int for a square image or a (height, width) pair."""
    try:
        if isinstance(size, (int, np.integer)):
            h = w = int(size)
        else:
            h, w = (int(s) for s in size)
    except (TypeError, ValueError):
        raise InputError(f"size: expected an int or (height, width), got {size!r}") from None
    if not (0 < h and 0 < w):
        raise InputError(f"size: each side must be 1..{MAX_SIDE} pixels, got {h} x {w}")
    # The image (3 bytes a pixel) and the depth map (4), as the core words it.
    check_output_size("size", "a render", w, h, 7)
    return h, w


def _as_projection(projection: Any) -> Projection:
    if projection == "orthographic":
        return "orthographic"
    if projection == "perspective":
        return "perspective"
    raise InputError(f"projection: expected 'orthographic' or 'perspective', got {projection!r}")


def _readonly(a: NDArray[np.float64]) -> NDArray[np.float64]:
    a = np.array(a, dtype=np.float64)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Camera:
    """A camera: world→camera rigid transform and projection to a ``width × height`` image.

    Parameters
    ----------
    rotation : (3, 3) float64
        World→camera rotation ``R`` (a proper rotation; rows are the camera axes x right,
        y down, z forward, in model coordinates).
    translation : (3,) float64
        World→camera translation ``t``: ``q = R·p + t``.
    focal : float
        Pixels per model unit (orthographic) or focal length in pixels (perspective).
    principal : (2,) float64
        Pixel (col, row) of the optical axis; pixel centres are at integers.
    width, height : int
        Image size in pixels.
    projection : "orthographic" or "perspective"
    near : float
        Perspective only: depth of the near clipping plane (> 0).
    """

    rotation: NDArray[np.float64]
    translation: NDArray[np.float64]
    focal: float
    principal: NDArray[np.float64]
    width: int
    height: int
    projection: Projection = "orthographic"
    near: float = field(default=1e-3)

    def __post_init__(self) -> None:
        rot = _readonly(as_float_array(self.rotation, "rotation", (3, 3), np.float64))
        if not np.allclose(rot @ rot.T, np.eye(3), atol=1e-6) or np.linalg.det(rot) < 0:
            raise InputError("rotation: expected a proper rotation matrix (R·Rᵀ = I, det R = 1)")
        object.__setattr__(self, "rotation", rot)
        tr = as_float_array(self.translation, "translation", (3,), np.float64)
        object.__setattr__(self, "translation", _readonly(tr))
        pp = as_float_array(self.principal, "principal", (2,), np.float64)
        object.__setattr__(self, "principal", _readonly(pp))
        height, width = _as_size((self.height, self.width))
        object.__setattr__(self, "width", width)
        object.__setattr__(self, "height", height)
        object.__setattr__(self, "projection", _as_projection(self.projection))
        object.__setattr__(self, "focal", as_positive(self.focal, "focal"))
        object.__setattr__(self, "near", as_positive(self.near, "near"))

    @property
    def size(self) -> tuple[int, int]:
        """``(height, width)``, the shape of the rendered image's first two axes."""
        return self.height, self.width

    @classmethod
    def for_view(
        cls,
        view: str,
        vertices: Any,
        *,
        size: int | tuple[int, int] = _DEFAULT_SIZE,
        projection: Projection = "orthographic",
        margin: float = 0.05,
        fov_deg: float = 30.0,
    ) -> Camera:
        """A camera for a named view that frames ``vertices`` (n, 3).

        The mesh's projected bounding box is centred in the image and scaled (the same scale in
        both axes) to leave ``margin`` (a fraction of the image side) on each side of its longer
        fit. ``perspective`` puts the camera at the distance where the mesh's bounding sphere
        spans about ``fov_deg`` degrees, then fits the projected box the same way; the near plane
        sits at 1 % of that distance. An orthographic camera stands a bounding-box diagonal in
        front of the mesh (depths are positive).
        """
        rot = view_rotation(view)
        h, w = _as_size(size)
        proj = _as_projection(projection)
        pts = as_float_array(vertices, "vertices", ("N", 3), np.float64)
        margin = as_finite(margin, "margin")
        if not 0.0 <= margin < 0.5:
            raise InputError(f"margin: must lie in [0, 0.5), got {margin}")
        fov_deg = as_finite(fov_deg, "fov_deg")
        if not 0.0 < fov_deg < 180.0:
            raise InputError(f"fov_deg: must lie in (0, 180), got {fov_deg}")
        q = pts @ rot.T
        lo, hi = q.min(axis=0), q.max(axis=0)
        centre = (lo + hi) / 2
        diag = float(np.linalg.norm(hi - lo)) or 1.0
        near = 1e-3
        if proj == "orthographic":
            t = np.array([-centre[0], -centre[1], diag - lo[2]])
            xy = q[:, :2] + t[:2]
        else:
            radius = diag / 2
            distance = radius / math.sin(math.radians(fov_deg) / 2)
            t = np.array([-centre[0], -centre[1], distance - centre[2]])
            qc = q + t
            xy = qc[:, :2] / qc[:, 2:3]
            near = 0.01 * distance
        xy_lo, xy_hi = xy.min(axis=0), xy.max(axis=0)
        extent = np.maximum(xy_hi - xy_lo, 1e-12 * max(diag, 1e-12))
        focal = (1.0 - 2.0 * margin) * min(w / extent[0], h / extent[1])
        mid = (xy_lo + xy_hi) / 2
        principal = np.array([(w - 1) / 2, (h - 1) / 2]) - focal * mid
        return cls(rot, t, focal, principal, w, h, proj, near)

    def to_camera(self, points: Any) -> NDArray[np.float64]:
        """Camera-frame coordinates ``R·p + t`` (n, 3) float64 of model points (n, 3)."""
        pts = as_float_array(points, "points", ("N", 3), np.float64, allow_empty=True)
        out: NDArray[np.float64] = pts @ self.rotation.T + self.translation
        return out

    @overload
    def project(
        self, points: Any, *, return_depth: Literal[False] = ...
    ) -> NDArray[np.float64]: ...
    @overload
    def project(
        self, points: Any, *, return_depth: Literal[True]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...

    def project(
        self, points: Any, *, return_depth: bool = False
    ) -> NDArray[np.float64] | tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Pixel coordinates (n, 2) float64 as (col, row) of model points (n, 3), where the
        renderer draws them; with ``return_depth`` also their camera-frame depth (n,) (the value
        of the depth map there, if visible). Perspective: points at depth ≤ 0 give inf/NaN."""
        q = self.to_camera(points)
        if self.projection == "orthographic":
            xy = q[:, :2] * self.focal + self.principal
        else:
            with np.errstate(divide="ignore", invalid="ignore"):
                xy = q[:, :2] / q[:, 2:3] * self.focal + self.principal
        return (xy, q[:, 2].copy()) if return_depth else xy

    def __repr__(self) -> str:
        return (
            f"Camera({self.projection}, {self.height}x{self.width}, focal={self.focal:.4g}, "
            f"rotation={self.rotation.round(4).tolist()}, translation="
            f"{self.translation.round(4).tolist()}, principal={self.principal.round(3).tolist()})"
        )


@dataclass(frozen=True)
class Light:
    """Ambient + one directional light, ``shade = ambient + diffuse·max(0, n·l)``, and an
    optional white highlight: a pixel of colour ``c`` shows
    ``c·shade + 255·specular·max(0, n·h)^shininess`` (Blinn–Phong), ``h`` the unit half
    vector between ``l`` and the direction towards the viewer (the camera's axis: a distant
    viewer, for both projections).

    Parameters
    ----------
    direction : (3,) float
        Direction *towards* the light. In the camera frame (x right, y down, z forward: the
        default comes from the upper left, in front) when ``space="camera"``, so every view is
        lit alike; in the model frame when ``space="model"``.
    ambient, diffuse : float
        Weights of the ambient and Lambert terms. ``Light(ambient=1, diffuse=0)`` renders
        colours unshaded (the texture as is): :meth:`Light.unlit`.
    space : "camera" or "model"
    specular : float, default 0
        Weight of the highlight (≥ 0; 1 adds up to 255 grey levels; 0: none). A surface's
        sheen towards a light beside the camera: :func:`facers.texture.photo_light` fits it
        to the photos.
    shininess : int, default 16
        Exponent of the highlight, 1..:data:`MAX_SHININESS` (larger: a smaller spot).
    tinted : bool, default False
        The highlight takes the surface's colour, as part of the shading:
        ``c·(shade + specular·max(0, n·h)^shininess)`` (a sheen fitted over a de-lit texture,
        which keeps dark hair and eyes dark; a metal's highlight).
    """

    direction: tuple[float, float, float] = (-0.4, -0.5, -1.0)
    ambient: float = 0.3
    diffuse: float = 0.75
    space: Literal["camera", "model"] = "camera"
    specular: float = 0.0
    shininess: int = 16
    tinted: bool = False

    def __post_init__(self) -> None:
        d = as_float_array(self.direction, "direction", (3,), np.float64)
        object.__setattr__(self, "direction", (float(d[0]), float(d[1]), float(d[2])))
        object.__setattr__(self, "ambient", as_finite(self.ambient, "ambient"))
        object.__setattr__(self, "diffuse", as_finite(self.diffuse, "diffuse"))
        if self.space not in ("camera", "model"):
            raise InputError(f"space: expected 'camera' or 'model', got {self.space!r}")
        spec = as_finite(self.specular, "specular")
        if spec < 0:
            raise InputError(f"specular: must be ≥ 0, got {spec}")
        object.__setattr__(self, "specular", spec)
        k = self.shininess
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
            raise InputError(f"shininess: expected an integer, got {k!r}")
        if not 1 <= k <= MAX_SHININESS:
            raise InputError(f"shininess: must lie in 1..{MAX_SHININESS}, got {k}")
        object.__setattr__(self, "shininess", int(k))
        if not isinstance(self.tinted, (bool, np.bool_)):
            raise InputError(f"tinted: expected a bool, got {self.tinted!r}")
        object.__setattr__(self, "tinted", bool(self.tinted))

    @classmethod
    def unlit(cls) -> Light:
        """No shading: every pixel shows the texture (or the base colour) as is."""
        return cls(ambient=1.0, diffuse=0.0)

    def camera_direction(self, camera: Camera) -> tuple[float, float, float]:
        """The direction towards the light in ``camera``'s frame."""
        d = np.array(self.direction, np.float64)
        if self.space == "model":
            d = camera.rotation @ d
        return float(d[0]), float(d[1]), float(d[2])


#: :meth:`Light.unlit`, as a constant.
UNLIT = Light.unlit()


def _texture_coords(
    uv: Any, uv_triangles: Any, suffix: str, n_vertices: int, n_triangles: int
) -> tuple[NDArray[Any], NDArray[np.uint32] | None]:
    """Checked ``uv{suffix}`` (M, 2) and, when given, ``uv_triangles{suffix}`` (T, 3) indices
    into it; without them ``uv`` must hold one coordinate per vertex."""
    uvs = as_float_array(uv, f"uv{suffix}", ("M", 2), core_checks=True)
    if uv_triangles is None:
        if len(uvs) != n_vertices:
            raise ShapeError(
                f"uv{suffix}: expected one coordinate per vertex, shape ({n_vertices}, 2), got "
                f"({len(uvs)}, 2) (or pass uv_triangles{suffix})"
            )
        return uvs, None
    ut = as_indices(
        uv_triangles, f"uv_triangles{suffix}", (n_triangles, 3), len(uvs),
        what="texture coordinates", core_checks=True,
    )  # fmt: skip
    return uvs, ut


def _as_color(value: Any, name: str) -> tuple[int, int, int]:
    arr = np.asarray(value)
    if arr.ndim == 0:
        arr = np.repeat(arr, 3)
    if arr.shape != (3,) or arr.dtype.kind not in "biuf":
        raise InputError(f"{name}: expected an RGB triple of 0..255, got {value!r}")
    if not (np.isfinite(arr).all() and (arr >= 0).all() and (arr <= 255).all()):
        raise InputError(f"{name}: each channel must lie in 0..255, got {value!r}")
    r, g, b = (round(float(c)) for c in arr)
    return r, g, b


def _unpack_mesh(mesh: Any, triangles: Any, extras: dict[str, Any]) -> tuple[Any, Any]:
    """(vertices, triangles), taking ``.vertices``/``.triangles`` (and ``.texture``, ``.uv``,
    ``.uv_triangles``, ``.normals`` where not given) from a Head/Face-like object."""
    if triangles is not None:
        return mesh, triangles
    if hasattr(mesh, "vertices") and hasattr(mesh, "triangles"):
        for name in extras:
            value = getattr(mesh, name, None)
            if extras[name] is None and value is not None and not callable(value):
                extras[name] = value
        return mesh.vertices, mesh.triangles
    raise InputError(
        "triangles: required unless the first argument is a mesh with .vertices and .triangles"
    )


@overload
def render(
    mesh: Any,
    triangles: Any = ...,
    *,
    size: int | tuple[int, int] | None = ...,
    view: str = ...,
    texture: Any = ...,
    uv: Any = ...,
    uv_triangles: Any = ...,
    normals: Any = ...,
    camera: Camera | None = ...,
    projection: Projection = ...,
    margin: float = ...,
    background: Any = ...,
    color: Any = ...,
    light: Light | None = ...,
    cull_backfaces: bool = ...,
    texture_b: Any = ...,
    uv_b: Any = ...,
    uv_triangles_b: Any = ...,
    t: float = ...,
    fade: tuple[float, float] | bool | None = ...,
    return_depth: Literal[False] = ...,
) -> NDArray[np.uint8]: ...
@overload
def render(
    mesh: Any,
    triangles: Any = ...,
    *,
    size: int | tuple[int, int] | None = ...,
    view: str = ...,
    texture: Any = ...,
    uv: Any = ...,
    uv_triangles: Any = ...,
    normals: Any = ...,
    camera: Camera | None = ...,
    projection: Projection = ...,
    margin: float = ...,
    background: Any = ...,
    color: Any = ...,
    light: Light | None = ...,
    cull_backfaces: bool = ...,
    texture_b: Any = ...,
    uv_b: Any = ...,
    uv_triangles_b: Any = ...,
    t: float = ...,
    fade: tuple[float, float] | bool | None = ...,
    return_depth: Literal[True],
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]: ...


def render(
    mesh: Any,
    triangles: Any = None,
    *,
    size: int | tuple[int, int] | None = None,
    view: str = "front",
    texture: Any = None,
    uv: Any = None,
    uv_triangles: Any = None,
    normals: Any = None,
    camera: Camera | None = None,
    projection: Projection = "orthographic",
    margin: float = 0.05,
    background: Any = (24, 24, 28),
    color: Any = (200, 200, 200),
    light: Light | None = None,
    cull_backfaces: bool = False,
    texture_b: Any = None,
    uv_b: Any = None,
    uv_triangles_b: Any = None,
    t: float = 0.0,
    fade: tuple[float, float] | bool | None = None,
    return_depth: bool = False,
) -> NDArray[np.uint8] | tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Render a triangle mesh to an RGB image with a z-buffer, ambient + Lambert light (and an
    optional highlight, :class:`Light`).

    Parameters
    ----------
    mesh : (N, 3) float array, or an object with ``.vertices`` and ``.triangles``
        The vertices (model frame, SPEC §0), or a Head/Face: then its ``.texture``, ``.uv``,
        ``.uv_triangles`` and ``.normals`` are used where present and not given here.
    triangles : (T, 3) int array
        Corner indices into the vertices. Lighting is two-sided (open meshes are fine); the
        winding only decides which side the normals belong to (counter-clockwise seen from
        outside, right-hand rule).
    size : int or (height, width), default 512
        Image size, at most :data:`MAX_SIDE` (16384) pixels a side; ignored when ``camera`` is
        given (the camera has its size).
    view : str, default "front"
        One of :data:`VIEWS` (sides are the subject's own: ``"left"`` shows the left cheek, the
        nose pointing to the image's left, as the ``left`` photo does). Ignored with ``camera``.
    texture : (H, W, C) uint8, optional
        C = 1 or 2 (grey) or 3 or 4 (RGB; alpha is ignored), at most 2^24 pixels a side (any
        size memory allows below that). Needs ``uv``.
    uv : (N, 2) or (M, 2) float, optional
        Texture coordinates in [0, 1], origin at the texture's top-left, v down (glTF); per
        vertex, or a table indexed by ``uv_triangles``. Interpolated perspective-correctly and
        sampled bilinearly (clamped at the border).
    uv_triangles : (T, 3) int, optional
        Per-corner indices into ``uv`` (for texture seams); default: ``triangles``.
    normals : (N, 3) float, optional
        Per-vertex normals; default: area-weighted averages of the face normals.
    camera : Camera, optional
        Use this camera instead of framing the mesh for ``view``; pass the same camera for every
        frame of an animation so that nothing jitters.
    projection : "orthographic" or "perspective", default "orthographic"
        For the automatic camera (see :meth:`Camera.for_view`).
    margin : float, default 0.05
        For the automatic camera: fraction of the image left free on each side.
    background, color : RGB triples of 0..255
        Colour of empty pixels, and of the surface without a texture.
    light : Light, optional
        Default ``Light()``: ambient 0.3, diffuse 0.75, from the viewer's upper left.
        ``facers.Light.unlit()`` draws colours unshaded (e.g. to compare with photos).
    cull_backfaces : bool, default False
        Skip triangles seen from behind (clockwise on screen). For a closed mesh wound
        counter-clockwise (seen from outside) the image is the same and rendering about twice as
        fast; an open mesh (a head without a neck cap) then shows holes where its inside shows.
    texture_b : (H_b, W_b, C) uint8, optional
        A second texture, blended with ``texture`` before shading: per pixel both texture
        coordinates are interpolated with the same (perspective-correct) weights, both textures
        sampled bilinearly, and the colour is ``(1 − t)·texture + t·texture_b``, rounded once
        after shading. With the mesh and uv of a morph at ``t`` this is eq. 9 evaluated at the
        render's samples (:func:`facers.morph_sequence`, ``method="direct"``). Needs
        ``texture`` and ``uv_b``, and the same channel count as ``texture`` (sizes may differ).
    uv_b : (N, 2) or (M_b, 2) float, optional
        Texture coordinates of ``texture_b``, as ``uv``.
    uv_triangles_b : (T, 3) int, optional
        Per-corner indices into ``uv_b``; default: ``triangles``.
    t : float, default 0
        The weight of ``texture_b``, in [0, 1] (ignored without it).
    fade : (top, bottom), bool or None
        Model-frame heights ``top > bottom``: the surface fades into ``background`` from
        ``y = top`` (opaque) down to ``y = bottom`` (gone), along a smoothstep, so that a head
        ends without a visible cut (from slightly below, a neck's cap would show as a disc).
        Default (None): for a Head/Face given as ``mesh``, its :func:`neck_fade`; otherwise
        none. ``True``: ``mesh``'s :func:`neck_fade` (it must be a head); ``False``: none.
        The depth map (``return_depth``) keeps the faded surface.
    return_depth : bool, default False
        Also return the (H, W) float32 camera-frame depth, ``inf`` where no surface is seen.

    Returns
    -------
    image : (H, W, 3) uint8
    depth : (H, W) float32, only with ``return_depth=True``

    Raises
    ------
    SizeError
        ``size`` beyond :data:`MAX_SIDE` a side (refused before allocating: the image and its
        depth map take 7 bytes a pixel), or a buffer that cannot be allocated (out of memory);
        the message names the argument and the bytes.
    InputError
        Besides bad arguments (named): ``vertices`` whose camera-frame coordinates overflow
        float32, and, with the automatic camera only, a mesh of which no triangle keeps an area
        at the framing (all degenerate, or one vertex so far from the rest that they shrink
        below the rasterizer's 1/256 pixel): the image would be the background alone. Through
        a given ``camera`` a blank image is returned (the mesh may simply be out of view).

    Vertices may lie anywhere in front of the camera: a triangle reaching far outside the image
    (beyond the rasterizer's fixed-point range, about a million pixels) is clipped to that range
    and drawn where it crosses the image, not dropped. The GIL is released while rendering;
    calls from several threads run in parallel.
    """
    extras: dict[str, Any] = {
        "texture": texture,
        "uv": uv,
        "uv_triangles": uv_triangles,
        "normals": normals,
    }
    fading = _fade_heights(mesh, triangles, fade)
    vertices, triangles = _unpack_mesh(mesh, triangles, extras)
    # The core checks finiteness and index ranges again (same errors): not scanned twice.
    v = as_float_array(vertices, "vertices", ("N", 3), core_checks=True)
    tris = as_indices(triangles, "triangles", ("T", 3), len(v), core_checks=True)
    n = (
        None
        if extras["normals"] is None
        else as_float_array(extras["normals"], "normals", (len(v), 3), core_checks=True)
    )
    first = _first_texture(extras["texture"], extras["uv"], extras["uv_triangles"], v, tris)
    second = _second_texture(first[0], texture_b, uv_b, uv_triangles_b, t, v, tris)
    automatic = camera is None
    camera = _checked_camera(camera, view, v, size, projection, margin)
    light = Light() if light is None else light
    if not isinstance(light, Light):
        raise InputError(f"light: expected a facers.Light, got {type(light).__name__}")
    bg = _as_color(background, "background")
    base = _as_color(color, "color")
    image, depth, drawable = _draw(
        v, tris, n, first, camera, light, bg, base, bool(cull_backfaces), second
    )
    if automatic and drawable == 0:
        raise _nothing_to_draw(v, view)
    if fading is not None:
        _fade_into(image, depth, camera, v, fading, bg)
    return (image, depth) if return_depth else image


def depth_map(mesh: Any, triangles: Any = None, *, camera: Camera) -> NDArray[np.float32]:
    """The depth map :func:`render` returns with ``return_depth=True`` through ``camera``, bit
    for bit, without rendering the image: ``(H, W)`` float32 camera-frame depth of the nearest
    surface, ``inf`` where none is seen. What a visibility test needs (is a point behind the
    surface the camera sees?), in about two thirds of a render's time
    (``benches/bench_texture_kernels.py``).

    ``mesh``, ``triangles``: as :func:`render` (a Head/Face, or vertices and triangles; the fade
    of the neck does not change the depth). Raises what :func:`render` raises for them and for
    ``camera``."""
    vertices, triangles = _unpack_mesh(mesh, triangles, {})
    v = as_float_array(vertices, "vertices", ("N", 3), core_checks=True)
    tris = as_indices(triangles, "triangles", ("T", 3), len(v), core_checks=True)
    if not isinstance(camera, Camera):
        raise InputError(f"camera: expected a facers.Camera, got {type(camera).__name__}")
    depth: NDArray[np.float32] = _core.render_depth(
        v,
        tris,
        *_camera_args(camera),
    )
    return depth


def neck_fade(head: Any, fraction: float = NECK_FADE) -> tuple[float, float]:
    """The heights ``(top, bottom)`` of :func:`render`'s ``fade`` that hide ``head``'s neck
    cut: from ``fraction`` (default :data:`NECK_FADE`) of the chin-to-cut height above the cut
    (the head's lowest vertex) down to the cut. ``head``: a Head or Face (``.vertices`` and
    ``.landmarks`` naming ``"chin"``)."""
    chin_id = _chin(head)
    if not hasattr(head, "vertices") or chin_id is None:
        raise InputError("head: expected a Head or Face (.vertices, .landmarks with 'chin')")
    frac = as_finite(fraction, "fraction")
    if not 0.0 < frac <= 1.0:
        raise InputError(f"fraction: must lie in (0, 1], got {fraction}")
    v = np.asarray(head.vertices, np.float64)
    bottom = float(v[:, 1].min())
    chin = float(v[chin_id, 1])
    if not chin > bottom:
        raise InputError("head: its chin is not above its lowest vertex (no neck to fade)")
    return bottom + frac * (chin - bottom), bottom


def render_arguments(head: Any) -> dict[str, Any]:
    """The keyword arguments of :func:`render` that draw ``head`` (a Head or Face) as
    ``render(head)`` does, for rendering its posed vertices (``head.pose(...)``): the texture,
    ``uv`` and ``uv_triangles`` if it has a texture, and the ``fade`` of its neck
    (:func:`neck_fade`) if its landmarks name the chin.

    ``render(face.pose("happy"), face.triangles, **render_arguments(face))`` draws the face
    smiling as ``render(face)`` draws it neutral.
    """
    out: dict[str, Any] = {}
    if getattr(head, "texture", None) is not None and getattr(head, "uv", None) is not None:
        out.update(texture=head.texture, uv=head.uv, uv_triangles=head.uv_triangles)
    if _chin(head) is not None:
        out["fade"] = neck_fade(head)
    return out


def _chin(head: Any) -> int | None:
    """The chin's vertex of a Head/Face-like object (``.landmarks``), or None."""
    lm = getattr(head, "landmarks", None)
    chin = lm.get("chin") if isinstance(lm, Mapping) else None
    return None if chin is None else int(chin)


def _fade_heights(mesh: Any, triangles: Any, fade: Any) -> tuple[float, float] | None:
    """:func:`render`'s ``fade`` checked: (top, bottom) or None."""
    if fade is None:
        is_head = triangles is None and _chin(mesh) is not None
        return neck_fade(mesh) if is_head else None
    if fade is False:
        return None
    if fade is True:
        return neck_fade(mesh)
    arr = np.asarray(fade, dtype=object)
    if arr.shape != (2,):
        raise InputError(f"fade: expected (top, bottom) heights, a bool or None, got {fade!r}")
    top, bottom = as_finite(arr[0], "fade"), as_finite(arr[1], "fade")
    if not top > bottom:
        raise InputError(f"fade: top must lie above bottom, got {fade!r}")
    return top, bottom


def _fade_into(
    image: NDArray[np.uint8], depth: NDArray[np.float32], camera: Camera,
    v: NDArray[np.float32], fade: tuple[float, float], bg: tuple[int, int, int],
) -> None:  # fmt: skip
    """:func:`render`'s fade, in place: each seen pixel's model height from its depth (the
    camera's projection inverted), blended into ``bg`` below ``fade``'s top; only within the
    image box of the vertices below it."""
    top, bottom = fade
    low = v[v[:, 1] < top].astype(np.float64)
    if not len(low):
        return
    xy = camera.project(low)
    if not np.isfinite(xy).all():  # perspective: a vertex behind the camera
        c0, r0, c1, r1 = 0, 0, camera.width, camera.height
    else:
        c0, r0 = np.maximum(np.floor(xy.min(axis=0)).astype(int) - 1, 0)
        c1 = min(int(np.ceil(xy[:, 0].max())) + 2, camera.width)
        r1 = min(int(np.ceil(xy[:, 1].max())) + 2, camera.height)
    if c0 >= c1 or r0 >= r1:
        return
    z = depth[r0:r1, c0:c1].astype(np.float64)
    seen = np.isfinite(z)
    if not seen.any():
        return
    rot, f = camera.rotation, camera.focal
    # p = Rᵀ(q − t): the model height from the camera-frame point q of each pixel
    a = rot[0, 1] * (np.arange(c0, c1) - camera.principal[0]) / f
    b = rot[1, 1] * (np.arange(r0, r1) - camera.principal[1]) / f
    zs = np.where(seen, z, 0.0)
    if camera.projection == "orthographic":
        y = a[None, :] + b[:, None] + rot[2, 1] * zs
    else:
        y = (a[None, :] + b[:, None] + rot[2, 1]) * zs
    y -= float(rot[:, 1] @ camera.translation)
    s = np.clip((y - bottom) / (top - bottom), 0.0, 1.0)
    alpha = s * s * (3.0 - 2.0 * s)
    blend = seen & (alpha < 1.0)
    if not blend.any():
        return
    box = image[r0:r1, c0:c1]
    w = alpha[blend][:, None]
    mixed = w * box[blend] + (1.0 - w) * np.asarray(bg, np.float64)
    box[blend] = np.clip(np.round(mixed), 0, 255).astype(np.uint8)


#: A checked texture: (image, uv table, per-corner indices or None); all None without one.
_Texture = tuple[NDArray[np.uint8] | None, NDArray[Any] | None, NDArray[np.uint32] | None]


def _first_texture(
    texture: Any, uv: Any, uv_triangles: Any, v: NDArray[Any], tris: NDArray[Any]
) -> _Texture:
    """:func:`render`'s ``texture``, ``uv`` and ``uv_triangles``, checked (all or none)."""
    if texture is None and uv is None and uv_triangles is None:
        return None, None, None
    if texture is None:
        raise InputError("texture: uv was given without a texture")
    if uv is None:
        raise InputError("uv: a texture needs texture coordinates")
    tex = as_image(texture, "texture")
    uvs, ut = _texture_coords(uv, uv_triangles, "", len(v), len(tris))
    return tex, uvs, ut


def _second_texture(
    tex: NDArray[np.uint8] | None,
    texture_b: Any,
    uv_b: Any,
    uv_triangles_b: Any,
    t: float,
    v: NDArray[Any],
    tris: NDArray[Any],
) -> tuple[_Texture, float]:
    """:func:`render`'s ``texture_b``, ``uv_b``, ``uv_triangles_b`` checked against the first
    texture ``tex``, and the weight ``t`` (0 without a second texture)."""
    if texture_b is None and uv_b is None and uv_triangles_b is None:
        return (None, None, None), 0.0
    if tex is None:
        raise InputError("texture_b: a second texture needs a first one (texture)")
    if texture_b is None:
        raise InputError("texture_b: uv_b was given without texture_b")
    if uv_b is None:
        raise InputError("uv_b: texture_b needs texture coordinates")
    tex_b = as_image(texture_b, "texture_b")
    if tex_b.shape[2] != tex.shape[2]:
        raise ShapeError(f"texture_b: has {tex_b.shape[2]} channels but texture has {tex.shape[2]}")
    uvs_b, ut_b = _texture_coords(uv_b, uv_triangles_b, "_b", len(v), len(tris))
    return (tex_b, uvs_b, ut_b), as_unit_interval(t, "t")


def _checked_camera(
    camera: Any,
    view: str,
    v: NDArray[np.float32],
    size: int | tuple[int, int] | None,
    projection: Projection,
    margin: float,
) -> Camera:
    """``camera`` checked against ``size``, or the automatic camera framing ``v`` for ``view``."""
    if camera is None:
        with allocating("vertices", "the automatic camera's framing"):
            return Camera.for_view(
                view,
                v,
                size=_DEFAULT_SIZE if size is None else size,
                projection=projection,
                margin=margin,
            )
    if not isinstance(camera, Camera):
        raise InputError(f"camera: expected a facers.Camera, got {type(camera).__name__}")
    if size is not None and _as_size(size) != camera.size:
        raise InputError(
            f"size: {size!r} disagrees with the camera's (height, width) {camera.size}"
        )
    return camera


_Triple = tuple[float, float, float]
_CameraArgs = tuple[
    tuple[_Triple, _Triple, _Triple], _Triple, float, tuple[float, float], int, int, bool, float
]


def _camera_args(camera: Camera) -> _CameraArgs:
    """``camera`` as the core's render functions take it: rotation rows, translation, focal,
    principal point, width, height, perspective, near."""
    rot = camera.rotation
    return (
        (
            (float(rot[0, 0]), float(rot[0, 1]), float(rot[0, 2])),
            (float(rot[1, 0]), float(rot[1, 1]), float(rot[1, 2])),
            (float(rot[2, 0]), float(rot[2, 1]), float(rot[2, 2])),
        ),
        (float(camera.translation[0]), float(camera.translation[1]), float(camera.translation[2])),
        camera.focal,
        (float(camera.principal[0]), float(camera.principal[1])),
        camera.width,
        camera.height,
        camera.projection == "perspective",
        camera.near,
    )


def _draw(
    v: NDArray[np.float32],
    tris: NDArray[Any],
    n: NDArray[np.float32] | None,
    first: _Texture,
    camera: Camera,
    light: Light,
    bg: tuple[int, int, int],
    base: tuple[int, int, int],
    cull_backfaces: bool,
    second: tuple[_Texture, float],
) -> tuple[NDArray[np.uint8], NDArray[np.float32], int]:
    """The core's z-buffered render of checked inputs: (image, depth, triangles drawable)."""
    tex, uvs, ut = first
    (tex_b, uvs_b, ut_b), weight = second
    image, depth, drawable = _core.render_mesh(
        v,
        tris,
        n,
        tex,
        uvs,
        ut,
        *_camera_args(camera),
        light.camera_direction(camera),
        float(light.ambient),
        float(light.diffuse),
        bg,
        base,
        cull_backfaces,
        tex_b,
        uvs_b,
        ut_b,
        weight,
        float(light.specular),
        light.shininess,
        light.tinted,
    )
    return image, depth, drawable


def _nothing_to_draw(vertices: NDArray[np.float32], view: str) -> InputError:
    """The error of a render through the automatic camera in which no triangle keeps an area
    on the rasterizer's 1/256-pixel grid: the image would be the background only."""
    with allocating("vertices", "the check of an empty render"):
        pts = vertices.astype(np.float64)
        centre = np.median(pts, axis=0)
        dist = np.linalg.norm(pts - centre, axis=1)
    far = int(np.argmax(dist))
    typical = float(np.median(dist))
    why = (
        f"; vertex {far} at {tuple(float(c) for c in vertices[far])} lies "
        f"{float(dist[far]):.3g} model units from the mesh's median point, where most vertices "
        f"are within {typical:.3g}: the framing that includes it shrinks the rest below a pixel"
        if dist[far] > 1e3 * max(typical, 1e-30)
        else " (the mesh is flat, or all its vertices coincide, seen this way)"
    )
    return InputError(
        f"vertices: nothing to draw: framed by the automatic camera for view {view!r}, no "
        f"triangle has an area on the rasterizer's grid of 1/{2**_core.SUBPIXEL_BITS} pixel{why}"
    )
