"""A synthetic subject: its identity and appearance drawn from the seed, the generic head
deformed and painted, photographed from the front and both sides (:func:`synthetic_subject`)."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..head import Head, Jaw, load_generic
from ..render import Camera, Light, render
from .appearance import _sample_appearance
from .atlas import _layout
from .identity import _check_params, _sample_params, deform
from .paint import _paint_texture
from .studio import BACKGROUND, PHOTO_VIEWS, STUDIO_LIGHT, _cameras


@dataclass(frozen=True, eq=False)
class SyntheticSubject:
    """A synthetic person: three photos and the ground truth that made them.

    Attributes
    ----------
    seed : int
    front, left, right : (size, size, 3) uint8
        Orthographic photos on a plain background (SPEC §0: ``left`` is taken from +x, the
        nose pointing to the image's left; ``right`` from −x).
    mesh : (N, 3) float32
        Ground-truth vertices, the generic head's topology (:attr:`triangles`).
    triangles : (T, 3) int64
    cameras : mapping view → :class:`facers.Camera`
        The cameras that rendered each photo: ``cameras["left"].project(mesh)`` gives the
        pixels (col, row) where the vertices appear in ``left``.
    texture : (1280, 2048, 3) uint8
        The painted atlas (module docstring).
    uv : (M, 2) float32
        Texture coordinates (v down, as :func:`facers.render` takes them); ``uv[i]`` for
        ``i < N`` belongs to vertex ``i``, the rest are the seam's per-corner copies.
    uv_triangles : (T, 3) int64
        Per-corner indices into ``uv``.
    params : mapping str → float
        The identity (:data:`PARAM_RANGES`).
    appearance : mapping
        Skin, hair, brow, iris and lip colours (RGB 0..255), hairline height and the per-view
        gains (``appearance["gains"][view]``, per channel).
    head : :class:`facers.Head`
        The ground truth as a rigged head: ``mesh`` with the generic head's feature lines and
        landmarks; muscle ends and the jaw pivot moved by the same deformation.
    """

    seed: int
    front: NDArray[np.uint8]
    left: NDArray[np.uint8]
    right: NDArray[np.uint8]
    mesh: NDArray[np.float32]
    triangles: NDArray[np.int64]
    cameras: Mapping[str, Camera]
    texture: NDArray[np.uint8]
    uv: NDArray[np.float32]
    uv_triangles: NDArray[np.int64]
    params: Mapping[str, float]
    appearance: Mapping[str, Any]
    head: Head

    @property
    def vertices(self) -> NDArray[np.float32]:
        """Alias of :attr:`mesh` (so a subject can be passed to :func:`facers.render`)."""
        return self.mesh

    def photo(self, view: str) -> NDArray[np.uint8]:
        """The photo of ``view`` (one of :data:`PHOTO_VIEWS`)."""
        if view not in PHOTO_VIEWS:
            raise InputError(f"view: expected one of {', '.join(PHOTO_VIEWS)}, got {view!r}")
        img: NDArray[np.uint8] = getattr(self, view)
        return img

    def project(self, view: str, points: Any | None = None) -> NDArray[np.float64]:
        """Pixel coordinates (n, 2) float64 (col, row) in the photo of ``view`` of model
        points (n, 3); default: every ground-truth vertex."""
        if view not in PHOTO_VIEWS:
            raise InputError(f"view: expected one of {', '.join(PHOTO_VIEWS)}, got {view!r}")
        return self.cameras[view].project(self.mesh if points is None else points)

    def landmark_pixels(self, view: str) -> dict[str, tuple[float, float]]:
        """Each landmark's ground-truth pixel (col, row) in the photo of ``view``."""
        names = list(self.head.landmarks)
        xy = self.project(view, self.mesh[[self.head.landmarks[k] for k in names]])
        return {k: (float(c), float(r)) for k, (c, r) in zip(names, xy, strict=True)}


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


def synthetic_subject(
    seed: int,
    *,
    size: int = 1024,
    params: Mapping[str, float] | None = None,
    exposure: bool = True,
    background: tuple[int, int, int] = BACKGROUND,
    light: Light = STUDIO_LIGHT,
) -> SyntheticSubject:
    """A synthetic person photographed from the front and both sides (module docstring).

    Parameters
    ----------
    seed : int
        Chooses the identity and appearance; the same seed gives identical output.
    size : int, default 1024
        Side of the square photos, in pixels (16 … the renderer's maximum).
    params : mapping, optional
        Override some identity parameters (names and ranges in :data:`PARAM_RANGES`); the others
        keep their seeded values. ``params=NEUTRAL`` gives the generic head's shape.
    exposure : bool, default True
        Give each view its own exposure and white balance (gains 0.9 … 1.1 per channel);
        ``False`` renders all three alike.
    background : RGB, default a light neutral grey
    light : facers.Light, default :data:`STUDIO_LIGHT`

    Returns
    -------
    SyntheticSubject

    Raises
    ------
    InputError
        A non-integer seed, a size out of range, an unknown parameter or one outside its range.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed: expected a non-negative integer, got {seed!r}")
    seed = int(seed)
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or not 16 <= size:
        raise InputError(f"size: expected an integer ≥ 16, got {size!r}")
    size = int(size)
    identity = {**_sample_params(seed), **_check_params(params)}
    appearance = _sample_appearance(seed)
    generic = load_generic()
    layout = _layout()
    mesh64 = deform(generic.vertices, identity)
    mesh = np.ascontiguousarray(mesh64, dtype=np.float32)
    texture = _paint_texture(appearance)
    cameras = _cameras(mesh64, size)
    photos = {}
    for view in PHOTO_VIEWS:
        img = render(mesh, generic.triangles, camera=cameras[view], texture=texture,
                     uv=layout.uv, uv_triangles=layout.uv_triangles, light=light,
                     background=background, cull_backfaces=True)  # fmt: skip
        if exposure:
            gain = np.asarray(appearance["gains"][view], dtype=np.float32)
            img = np.clip(img * gain + 0.5, 0, 255).astype(np.uint8)
        photos[view] = _readonly(np.ascontiguousarray(img))
    moved = deform(
        np.array([[*m.skin, *m.bone] for m in generic.muscle_specs]).reshape(-1, 3), identity
    ).reshape(-1, 2, 3)
    muscles = [
        m._replace(
            skin=(float(s[0]), float(s[1]), float(s[2])),
            bone=(float(b[0]), float(b[1]), float(b[2])),
        )
        for m, (s, b) in zip(generic.muscle_specs, moved, strict=True)
    ]
    head = Head(
        vertices=_readonly(mesh),
        triangles=generic.triangles,
        feature_lines=dict(generic.feature_lines),
        feature_line_views=dict(generic.feature_line_views),
        feature_line_closed=dict(generic.feature_line_closed),
        landmarks=dict(generic.landmarks),
        muscles=muscles,
        jaw=Jaw(pivot=deform(generic.jaw.pivot[None], identity)[0], weights=generic.jaw.weights),
    )
    appearance_ro = dict(appearance)
    appearance_ro["gains"] = MappingProxyType(appearance["gains"])
    return SyntheticSubject(
        seed=seed,
        front=photos["front"],
        left=photos["left"],
        right=photos["right"],
        mesh=mesh,
        triangles=generic.triangles,
        cameras=MappingProxyType(cameras),
        texture=_readonly(texture),
        uv=layout.uv,
        uv_triangles=layout.uv_triangles,
        params=MappingProxyType(identity),
        appearance=MappingProxyType(appearance_ro),
        head=head,
    )
