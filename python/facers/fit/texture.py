"""Stage 8 of the fit: the texture (SPEC §2), built by :func:`facers.texture.apply_texture` on
the fitted face: by default in the layout fixed for the head's topology, each texel from the
photo that sees it best (``TextureOptions.method="atlas"``), or the paper's eye-corner mosaic
(``"mosaic"``: side warps, joins, uv of eq. 4); both hidden by the Burt–Adelson spline, both
de-lit when the photos' shading disagrees.

:func:`texture_face` is the stage; ``TextureOptions.texture=False`` skips it. What it needs of
the head's topology, the alignment's scale and the normalized photos alone (the layout and its
texel raster, the person's silhouettes, the mesh graph) :func:`prepare_texture` starts making
in a background thread as soon as the alignment is known (:class:`facers.fit.Fit` calls it),
while the deformation runs; the stage then finds it made.
"""

from __future__ import annotations

import contextlib
from collections.abc import Mapping
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from types import MappingProxyType
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..face import Face
from ..projection import PHOTO_VIEWS

if TYPE_CHECKING:
    from .align import Aligned
    from .options import TextureOptions

__all__ = ["Textured", "prepare_texture", "texture_face"]


@dataclass(frozen=True)
class Textured:
    """Stage 8's result: ``texture`` (H, W, 3) uint8, ``uv`` (M, 2) float32, ``uv_triangles``
    (T, 3) int64 per-corner indices into ``uv`` (all read-only), and the stage's ``report``
    (:func:`facers.texture.apply_texture`'s ``face.report["texture"]``)."""

    texture: NDArray[np.uint8]
    uv: NDArray[np.float32]
    uv_triangles: NDArray[np.int64]
    report: Mapping[str, Any]

    def __post_init__(self) -> None:
        for a in (self.texture, self.uv, self.uv_triangles):
            a.setflags(write=False)
        object.__setattr__(self, "report", MappingProxyType(dict(self.report)))

    def apply(self, face: Face) -> Face:
        """``face`` with this texture (in place; returns it)."""
        face.texture, face.uv, face.uv_triangles = self.texture, self.uv, self.uv_triangles
        face.report["texture"] = dict(self.report)
        return face


def texture_face(face: Face, options: TextureOptions) -> Textured | None:
    """Stage 8: the texture of ``face`` (not modified), or None when ``options.texture`` is
    False."""
    if not options.texture:
        return None
    from ..texture import apply_texture

    work = Face(face, face.photos, face.projection, face.report, prior_weights=face.prior_weights)
    apply_texture(
        work, method=options.method, delight=options.delight, warp=options.warp,
        sheen=options.sheen,
    )  # fmt: skip
    assert work.texture is not None and work.uv is not None and work.uv_triangles is not None
    return Textured(work.texture, work.uv, work.uv_triangles, work.report["texture"])


def prepare_texture(
    aligned: Aligned, options: TextureOptions, executor: Executor
) -> Future[None] | None:
    """Start making, in ``executor``, what the texture stage will need of a face fitted from
    ``aligned``: what depends on the head's topology, the alignment's scale and the normalized
    photos alone (:func:`facers.texture.compose.prepare`: the layout, its texel raster and
    gutters, the mesh graph, the person's silhouettes in the photos). The stage then finds
    them cached, or waits for them (nothing is made twice; the texture is the same, bit for
    bit). None when ``options`` make no atlas texture.

    The task never raises: an error there (bad input, no memory) is left for the stage, which
    makes the value again and raises it itself, as it would without the task."""
    if not options.texture or options.method != "atlas":
        return None
    from ..texture.compose import prepare

    head, scale, photos = aligned.head, aligned.projection.scale, aligned.normalized.photos
    views = {v: photos[v] for v in PHOTO_VIEWS}

    def task() -> None:
        with contextlib.suppress(Exception):
            prepare(head, scale, views)

    return executor.submit(task)
