"""The photos' cameras, written once: the three photo views, pixel transforms and the orthographic
projections of the model into the photos (SPEC §0; §1.3.2's global alignment fills them in).

- :data:`PHOTO_VIEWS` — ``front``, ``left``, ``right``: the subject's own sides (the ``left``
  photo shows the subject's left cheek, nose pointing to the image's left).
- :class:`Similarity` — a scale, rotation and shift of pixel coordinates: what the normalization
  (§1.1) does to each photo (original → normalized pixels).
- :class:`Projection` — model units → pixels of each photo: one scale ``s`` for all views and a
  column and row offset per view::

      front:  col = c0 + s·x,   row = r0_front − s·y
      left:   col = cl − s·z,   row = r0_left  − s·y    (camera at +x, nose to the image's left)
      right:  col = cr + s·z,   row = r0_right − s·y    (camera at −x, nose to the image's right)

  in the normalized photos; :meth:`Projection.project` maps on to the original photos through
  the views' :class:`Similarity`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .errors import InputError

__all__ = ["PHOTO_VIEWS", "SIDE_VIEWS", "Projection", "Similarity", "check_view"]

#: The photos of a fit, in this order everywhere.
PHOTO_VIEWS: tuple[str, str, str] = ("front", "left", "right")
#: The two profiles.
SIDE_VIEWS: tuple[str, str] = ("left", "right")


def check_view(view: Any, name: str = "view") -> str:
    """``view`` if it is one of :data:`PHOTO_VIEWS`, else an :class:`InputError` naming ``name``."""
    if view not in PHOTO_VIEWS:
        raise InputError(f"{name}: expected one of {', '.join(PHOTO_VIEWS)}, got {view!r}")
    return str(view)


@dataclass(frozen=True)
class Similarity:
    """A similarity transform of pixel coordinates: ``(col, row) -> s · R(angle) · (col, row) +
    (tx, ty)``.

    The normalization makes no rotation (the photos are taken upright); the fit's pose stage
    may turn a profile photo a few degrees in its plane to the two profiles' mean pitch.
    ``angle`` is in degrees, counter-clockwise on the screen (rows grow downwards), as
    ``cv2.getRotationMatrix2D``'s; ``matrix`` is the 2 x 3 affine form that ``cv2.warpAffine``
    takes.
    """

    scale: float
    tx: float
    ty: float
    angle: float = 0.0

    @property
    def matrix(self) -> NDArray[np.float64]:
        """The ``(2, 3)`` float64 affine matrix."""
        a = math.radians(self.angle)
        c, s = self.scale * math.cos(a), self.scale * math.sin(a)
        return np.array([[c, s, self.tx], [-s, c, self.ty]])

    def apply(self, points: Any) -> NDArray[np.float64]:
        """Map ``(n, 2)`` (col, row) points from original to normalized pixels."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        m = self.matrix
        return np.asarray(p @ m[:, :2].T + m[:, 2], dtype=np.float64)

    def inverse(self) -> Similarity:
        """The transform from normalized back to original pixels."""
        back = Similarity(1.0 / self.scale, 0.0, 0.0, -self.angle)
        tx, ty = -back.apply([[self.tx, self.ty]])[0]
        return Similarity(1.0 / self.scale, float(tx), float(ty), -self.angle)

    def then(self, other: Similarity) -> Similarity:
        """This transform followed by ``other``."""
        tx, ty = other.apply([[self.tx, self.ty]])[0]
        return Similarity(self.scale * other.scale, float(tx), float(ty), self.angle + other.angle)


@dataclass(frozen=True)
class Projection:
    """The orthographic projections of the three views, model units → pixels.

    ``scale`` is pixels per model unit; ``cols[view]`` the column of x = 0 (front) or z = 0
    (left, right) and ``rows[view]`` the row of y = 0 in the normalized photos: the global
    alignment of §1.3.2. ``transforms`` maps original to normalized pixels,
    per view.
    """

    scale: float
    cols: Mapping[str, float]
    rows: Mapping[str, float]
    transforms: Mapping[str, Similarity]

    def normalized(self, view: str, points: Any) -> NDArray[np.float64]:
        """(n, 2) float64 (col, row) in the normalized photo of ``view`` of (n, 3) points."""
        check_view(view)
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        s = self.scale
        row = self.rows[view] - s * p[:, 1]
        if view == "front":
            col = self.cols[view] + s * p[:, 0]
        elif view == "left":
            col = self.cols[view] - s * p[:, 2]
        else:
            col = self.cols[view] + s * p[:, 2]
        return np.stack([col, row], axis=1)

    def project(self, view: str, points: Any) -> NDArray[np.float64]:
        """(n, 2) float64 (col, row) in the **original** photo of ``view``."""
        return self.transforms[view].inverse().apply(self.normalized(view, points))

    def to_json(self) -> dict[str, Any]:
        """The JSON form stored in a ``.face`` file."""
        return {
            "scale": self.scale, "cols": dict(self.cols), "rows": dict(self.rows),
            "transforms": {
                v: {"scale": t.scale, "tx": t.tx, "ty": t.ty, "angle": t.angle}
                for v, t in self.transforms.items()
            },
        }  # fmt: skip

    @classmethod
    def from_json(cls, obj: Mapping[str, Any]) -> Projection:
        """The inverse of :meth:`to_json` (an ``angle`` missing from older files is 0)."""
        return cls(
            scale=float(obj["scale"]),
            cols={k: float(obj["cols"][k]) for k in PHOTO_VIEWS},
            rows={k: float(obj["rows"][k]) for k in PHOTO_VIEWS},
            transforms={
                k: Similarity(
                    float(d["scale"]), float(d["tx"]), float(d["ty"]), float(d.get("angle", 0.0))
                )
                for k, d in obj["transforms"].items()
            },
        )
