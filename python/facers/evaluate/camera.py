"""The novel view's camera and render (:mod:`facers.evaluate`'s docstring, "Camera"): a camera
orbiting the head (:func:`orbit_rotation`, :func:`orbit_camera`) at a photo's scale
(:func:`photo_scale`), and a Face or Head rendered through it (:func:`render_novel`)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._validate import as_finite, as_positive
from ..errors import InputError, ShapeError
from ..render import Camera, Light, render
from .metrics import BoolImage

#: The three-quarter photos' yaw, degrees (FRLL: "about 45°").
THREE_QUARTER_YAW = 45.0

#: A three-quarter view's name → (the sign of its yaw, the profile photo that shares its
#: camera). ``three_quarter_left``: between the front and the subject's left (+x), the nose
#: pointing to the image's left, as in the ``left`` profile.
THREE_QUARTER_VIEWS: Mapping[str, tuple[int, str]] = {
    "three_quarter_left": (1, "left"),
    "three_quarter_right": (-1, "right"),
}

#: Free pixels around the mesh in :func:`render_novel`'s image.
_MARGIN_PX = 4

#: The render's background (dark: no photo's backdrop looks like it).
_BACKGROUND = (24, 24, 28)

_EYES = ("eye_inner_L", "eye_outer_L", "eye_inner_R", "eye_outer_R")
_BROWS = ("brow_inner_L", "brow_outer_L", "brow_inner_R", "brow_outer_R")


def orbit_rotation(yaw: float, pitch: float = 0.0) -> NDArray[np.float64]:
    """The world→camera rotation (3, 3) float64 of a camera orbiting the head.

    Parameters
    ----------
    yaw : float
        Degrees about +y from the front (+z) towards +x, the subject's left: 0 is the front
        view, 90 the ``left`` profile (nose to the image's left), −45 between the front and
        the right profile.
    pitch : float, default 0
        The camera's elevation in degrees: positive above the head looking down, negative
        below it looking up (−20: "from slightly below"). Within (−90, 90).

    Rows are the camera's x (right), y (down) and z (forward) axes in model coordinates
    (OpenCV's camera frame, as :class:`facers.Camera`); at pitch 0 image up is model +y and the
    rotation equals :func:`facers.render.view_rotation` of the named views.
    """
    a = math.radians(as_finite(yaw, "yaw"))
    p = math.radians(as_finite(pitch, "pitch"))
    if not abs(p) < math.pi / 2:
        raise InputError(f"pitch: must lie in (-90, 90) degrees, got {pitch}")
    position = np.array([math.sin(a) * math.cos(p), math.sin(p), math.cos(a) * math.cos(p)])
    forward = -position
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    rot = np.stack([right, down, forward])
    rot[np.abs(rot) < 1e-15] = 0.0
    return rot


def orbit_camera(
    vertices: Any, yaw: float, pitch: float = 0.0, *, scale: float, margin: int = _MARGIN_PX
) -> Camera:
    """An orthographic :func:`orbit_rotation` camera at ``scale`` pixels per model unit whose
    image just holds ``vertices`` (n, 3), with ``margin`` free pixels around their projection.

    Moving its principal point by whole pixels moves the render by whole pixels, so a render
    through it can be shifted onto a photo exactly (:class:`ViewComparison`'s ``camera``).
    """
    v = np.asarray(vertices, np.float64)
    if v.ndim != 2 or v.shape[1] != 3 or len(v) == 0:
        raise ShapeError(f"vertices: expected shape (N, 3), got {v.shape}")
    f = as_positive(scale, "scale")
    rot = orbit_rotation(yaw, pitch)
    q = v @ rot.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    width, height = (math.ceil(float(e)) + 2 * margin + 1 for e in (hi[:2] - lo[:2]) * f)
    principal = margin - f * lo[:2]
    translation = np.array([0.0, 0.0, 1.0 - lo[2]])  # every depth ≥ 1
    return Camera(rot, translation, f, principal, width, height, "orthographic")


def photo_scale(face: Any, views: tuple[str, ...] = ("left", "right")) -> float:
    """Pixels per model unit of a fitted face in its **original** photos ``views``, averaged.

    A :class:`facers.Face`'s normalized photos share ``face.projection.scale``; each original
    photo was scaled by ``face.projection.transforms[view].scale`` into them. The default, the
    two profiles' mean, is the scale of three-quarter photos taken with the profiles' camera at
    their distance; the mean, because normalization measures each profile on its own (on FRLL
    the two differ by up to a few per cent).
    """
    proj = getattr(face, "projection", None)
    if proj is None or not hasattr(proj, "transforms"):
        raise InputError("face: expected a fitted facers.Face (with .projection)")
    if not views:
        raise InputError("views: expected at least one view")
    try:
        scales = [proj.scale / proj.transforms[v].scale for v in views]
    except KeyError as exc:
        raise InputError(f"views: the face has no photo {exc.args[0]!r}") from None
    return float(np.mean(scales))


# --------------------------------------------------------------------------------------------
# Rendering


@dataclass(frozen=True, eq=False)
class NovelRender:
    """A mesh rendered by :func:`render_novel`.

    Attributes
    ----------
    image : (h, w, 3) uint8
        The render (a dark background where ``mask`` is False).
    mask : (h, w) bool
        The pixels the surface covers.
    camera : Camera
        The camera that drew it (:func:`orbit_camera`).
    rows : dict str → float
        Image rows of ``head_top``, ``brow`` (the mean of the four brow landmarks), ``eye`` (of
        the four eye corners) and ``chin``.
    nose_side : int
        −1 when the nose points to the image's left (yaw > 0), +1 to its right.
    """

    image: NDArray[np.uint8]
    mask: BoolImage
    camera: Camera
    rows: Mapping[str, float]
    nose_side: int

    @property
    def head_height(self) -> float:
        """Pixels from the ``head_top`` row to the ``chin`` row."""
        return self.rows["chin"] - self.rows["head_top"]


def _landmark_ids(mesh: Any) -> dict[str, int]:
    lm = getattr(mesh, "landmarks", None)
    need = ("head_top", "chin", *_EYES, *_BROWS)
    if not isinstance(lm, Mapping) or any(k not in lm for k in need):
        raise InputError(
            "mesh: expected a head with landmarks (a facers.Face or Head) naming " + ", ".join(need)
        )
    return {k: int(lm[k]) for k in need}


def render_novel(
    mesh: Any, yaw: float, pitch: float = 0.0, *, scale: float, light: Light | None = None
) -> NovelRender:
    """Render ``mesh`` — a Face or Head: ``.vertices``, ``.triangles``, ``.landmarks`` and, if
    textured, ``.texture``, ``.uv``, ``.uv_triangles`` — through :func:`orbit_camera`.

    ``light`` defaults to :meth:`facers.Light.unlit` (the texture as it is). Both sides of every
    triangle are drawn, so the silhouette has no holes where an open mesh (the neck's cut)
    shows its inside. The landmark rows (:attr:`NovelRender.rows`) are the skull's
    (``mesh.skull`` where it has one, :attr:`facers.Face.skull`): a hair layer raises the head's
    top, not its ``head_top`` row, so the head height the figures divide by stays the skull's.
    """
    ids = _landmark_ids(mesh)
    v = np.asarray(mesh.vertices, np.float64)
    yaw_f = as_finite(yaw, "yaw")
    cam = orbit_camera(v, yaw_f, pitch, scale=scale)
    img, depth = render(
        mesh, camera=cam, light=Light.unlit() if light is None else light,
        background=_BACKGROUND, return_depth=True,
    )  # fmt: skip
    # the rows from the skull (a Face's hair layer raises its head top, not the head's height)
    skull = np.asarray(getattr(mesh, "skull", v), np.float64)
    px = cam.project(skull[list(ids.values())])
    row = dict(zip(ids, px[:, 1], strict=True))
    rows = {
        "head_top": float(row["head_top"]),
        "brow": float(np.mean([row[k] for k in _BROWS])),
        "eye": float(np.mean([row[k] for k in _EYES])),
        "chin": float(row["chin"]),
    }
    side = -1 if math.sin(math.radians(yaw_f)) > 0 else 1
    return NovelRender(img, np.isfinite(depth), cam, rows, side)
