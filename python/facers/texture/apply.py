"""The texture stage: :func:`apply_texture` gives a fitted face its texture and texture
coordinates, by the fixed atlas (``method="atlas"``, the default: :mod:`.compose`) or the
paper's eye-corner mosaic (``method="mosaic"``: :mod:`.mosaic`)."""

from __future__ import annotations

import functools
import time
from concurrent.futures import Future, ThreadPoolExecutor
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import InputError
from ..face import Face
from .compose import PhotoSource, compose
from .delight import delit_photo, shading_plan
from .measure import atlas_seam_ratios
from .mosaic_warps import SIDE_WARPS
from .views import VIEWS

__all__ = ["METHODS", "apply_texture"]

#: The texture methods: ``"atlas"`` (each texel from the photo that sees it best, in a layout
#: fixed for the topology) and ``"mosaic"`` (the paper's eye-corner mosaic, SPEC §2).
METHODS = ("atlas", "mosaic")


def _photo(face: Face, planned: Future[Any], view: str) -> NDArray[np.uint8]:
    """The photo ``view`` to texture from: de-lit by the plan ``planned`` will hold
    (:func:`facers.texture.delight.shading_plan`), or as it is."""
    plan = planned.result()[0]
    if plan is None:
        return face.photos[view]
    lights, reference = plan
    return delit_photo(face, lights, reference, view)


def apply_texture(
    face: Face,
    *,
    method: str = "atlas",
    delight: bool | None = None,
    warp: str = "cubic",
    sheen: bool = True,
) -> Face:
    """Give ``face`` its ``texture``, ``uv`` and per-corner ``uv_triangles`` and return it;
    ``facers.render(face)`` then draws it textured and ``face.export`` writes the texture.

    Parameters
    ----------
    face : Face
        A fitted face with its normalized photos.
    method : {"atlas", "mosaic"}
        ``"atlas"`` (default): the layout of the face's topology (:mod:`facers.texture.atlas`:
        the same for every face fitted on the generic head), each texel from the photo that
        sees it best, the joins where the photos agree, blended by the Burt–Adelson spline on
        the surface, what no photo sees filled (:mod:`facers.texture.compose`). ``"mosaic"``:
        the paper's eye-corner mosaic (:func:`facers.texture.mosaic.apply_mosaic`).
    delight : bool, optional
        Texture from de-lit photos: ``True`` always (when the lights can be estimated),
        ``False`` never, ``None`` (default) when that makes the photos agree better
        (:func:`facers.texture.delight.shading_plan`).
    warp : {"cubic", "linear"}
        The mosaic's side warps (``method="mosaic"`` only).
    sheen : bool, default True
        De-light with a sheen in the photos' light as well (a highlight that moves with the
        camera, :func:`facers.texture.delight.estimate_lights`): the texture is made with it
        divided out and :func:`facers.texture.photo_light` puts it back for any camera. On
        FRLL-50 it lifts the three-quarter views' NCC 0.600 → 0.608, dark skin's most (096
        0.16 / 0.30 → 0.43 / 0.42), and lowers the left / right profiles' PSNR by 0.09 / 0.05 dB
        on average; it costs about 0.02 s of CPU. ``False``: the light is ambient plus diffuse only.

    Also sets ``face.report["texture"]``: the ``method``, the texture's ``width`` and
    ``height``, the ``seam_ratio`` per join (:func:`facers.texture.measure.atlas_seam_ratios`
    for the atlas, :func:`facers.texture.mosaic.seam_ratios` for the mosaic), the ``shading``
    and the stage's ``seconds``.

    Raises
    ------
    InputError
        An unknown method or warp; for the mosaic, photos of different sizes or eye corners
        outside a photo.
    """
    if method not in METHODS:
        raise InputError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if warp not in SIDE_WARPS:
        raise InputError(f"warp: expected one of {', '.join(SIDE_WARPS)}, got {warp!r}")
    if method == "mosaic":
        from .mosaic import apply_mosaic

        apply_mosaic(face, delight=delight, warp=warp, sheen=sheen)
        face.report["texture"]["method"] = "mosaic"
        return face
    t0 = time.perf_counter()
    # the shading plan (the photos' lights) in a thread of its own, beside the photos'
    # silhouettes and the layout (which need no light); each de-lit photo is then made in
    # its photo's thread of compose, beside the views' sampling
    with ThreadPoolExecutor(max_workers=1) as pool:
        planned = pool.submit(shading_plan, face, delight, sheen=bool(sheen))
        photos: dict[str, PhotoSource] = {
            view: functools.partial(_photo, face, planned, view) for view in VIEWS
        }
        done = compose(face, photos)
        _, shading, _ = planned.result()
    face.texture = done.image
    face.uv = done.atlas.uv.copy()
    face.uv_triangles = done.atlas.uv_triangles.copy()
    seams = atlas_seam_ratios(face, done)
    h, w = done.image.shape[:2]
    face.report["texture"] = {
        "method": "atlas",
        "width": int(w),
        "height": int(h),
        "islands": done.atlas.islands,
        "seam_ratio": {k: round(v, 4) for k, v in seams.items()},
        "shading": shading,
        "steps_seconds": done.seconds,
        "seconds": round(time.perf_counter() - t0, 4),
    }
    return face
