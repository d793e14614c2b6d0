"""A fitted face: the generic head's rig on a person's mesh, with the photos it was fitted to.

:class:`Face` is what :func:`facers.customize` (and :class:`facers.Fit`) return and what
:func:`facers.load` reads (:mod:`facers.facefile` holds the ``.face`` format): a
:class:`facers.Head` (mesh, feature lines, landmarks, muscles, jaw), so it poses, renders and
exports like the generic head, plus the normalized photos, the projections into them
(:class:`facers.projection.Projection`), the fit report and, once textured, the texture mosaic.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InputError
from .head import Head
from .projection import PHOTO_VIEWS, Projection, check_view

__all__ = ["Face"]


class Face(Head):
    """A customized head: the generic rig on the person's mesh, with the photos and projections.

    Attributes (besides :class:`facers.Head`'s)
    -------------------------------------------
    photos : dict of view -> (H, W, 3) uint8
        The normalized photos (all the same size).
    projection : Projection
        Model → pixels, per view (:meth:`project`).
    report : dict
        The fit report (:mod:`facers.fit.report`): the keypoints and their sources, the
        orientation, pitch and alignment, the constraints per source and view (silhouettes,
        ears, snakes), eq. 3's parameters, the notes for the user, the measures, each stage's
        seconds and the texture's figures. JSON-serializable.
    texture : (H, W, 3) uint8 or None
        The texture mosaic (:func:`facers.customize` builds it unless ``texture=False``; kept
        in the ``.face`` file).
    uv : (M, 2) float32 or None
        Texture coordinates in [0, 1] (origin top-left, v down); ``uv[:N]`` per vertex, the rest
        per-corner copies for the back-of-head seam (:mod:`facers.texture`).
    uv_triangles : (T, 3) int64 or None
        Per-corner indices into ``uv``.
    prior_weights : (K,) float64 or None
        The shape prior's identity weights the fit found (:mod:`facers.prior`; ICT's
        coefficients, N(0, 1) a priori; the model is named in ``report["prior"]["model"]``;
        with ``report["prior"]["mean"] == "ict"``, the default, the first is the mean mode's),
        or None for a face fitted without a prior (``prior="none"``), a morph, or a face
        fitted before facers had one. Kept in the ``.face`` file (member ``prior_weights``,
        version 5; read from the report of version-4 files).
    hair : (N, 3) float32 or None
        The hair layer's displacement per vertex (:mod:`facers.fit.hair`): ``vertices`` are
        the fitted skull plus it (:attr:`skull`); None for a face fitted with ``hair="none"``
        or before facers had the layer, and for a morph. Kept in the ``.face`` file (member
        ``hair``, version 6).
    """

    def __init__(
        self, head: Head, photos: Mapping[str, NDArray[np.uint8]], projection: Projection,
        report: Mapping[str, Any], *, prior_weights: Any = None, hair: Any = None,
    ) -> None:  # fmt: skip
        super().__init__(
            head.vertices, head.triangles, head.feature_lines, head.feature_line_views,
            head.feature_line_closed, head.landmarks, head.muscle_specs, head.jaw,
        )  # fmt: skip
        self.photos = {k: np.ascontiguousarray(photos[k], dtype=np.uint8) for k in PHOTO_VIEWS}
        self.projection = projection
        self.report = dict(report)
        self.prior_weights: NDArray[np.float64] | None = (
            None if prior_weights is None else np.array(prior_weights, np.float64).reshape(-1)
        )
        self.hair: NDArray[np.float32] | None = None
        if hair is not None:
            disp = np.array(hair, np.float32)
            if disp.shape != (self.n_vertices, 3) or not np.isfinite(disp).all():
                raise InputError(
                    f"hair: expected ({self.n_vertices}, 3) finite displacements, got shape "
                    f"{disp.shape}"
                )
            self.hair = disp

    @property
    def skull(self) -> NDArray[np.float32]:
        """The fitted skull (N, 3) float32: :attr:`vertices` without the hair layer."""
        if self.hair is None:
            return self.vertices
        return np.asarray(self.vertices - self.hair, np.float32)

    def project(self, view: str, points: Any = None) -> NDArray[np.float64]:
        """Pixels (n, 2) float64 (col, row) in the **original** photo passed as ``view`` of
        model points (n, 3); default: every vertex."""
        check_view(view)
        return self.projection.project(view, self.vertices if points is None else points)

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the face to one self-contained ``.face`` file (:mod:`facers.facefile`),
        atomically; returns the path."""
        from .facefile import save

        return save(self, path)

    def __repr__(self) -> str:
        return (
            f"Face({self.n_vertices} vertices, {len(self.triangles)} triangles, photos "
            f"{self.photos['front'].shape[1]} x {self.photos['front'].shape[0]})"
        )
