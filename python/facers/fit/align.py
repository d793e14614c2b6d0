"""Stage 5 of the fit: eq. 1 and the global alignment (§1.3.2).

1. **Generic measures** (:func:`generic_measures`): L_x, the generic head's cheek width
   measured as the normalization measures l_x (at the row of the cheek keypoints, the skin
   only: ears and eyeballs excluded, the front half of the head); L_y head top to chin; L_z nose
   tip to back of head along z.
2. **Eq. 1** (:func:`facers.deform.global_transform`). The pixel measures become model units
   with ``s = l_y / L_y`` pixels per unit, so y keeps its scale and the head keeps the paper's
   units; the bounding-box centre O stays where it is.
3. **Projection and global alignment** (:class:`facers.projection.Projection`). Orthographic,
   one scale ``s`` for all views (the photos are normalized to one head height). The
   translations (c0, cl, cr and the rows r0) — the paper's (d1, d), (d2, d), (d3, d) — *are*
   the global alignment: a least-squares fit of the projected generic landmarks to the
   normalized keypoints (a translation has a closed-form fit: the mean residual), over the
   keypoints within the keypoint bound of the median (a detection gone astray must not drag
   the head). A side photo's row offset r0 is the front's plus the mean row difference of the
   points both photos show (head top, chin, that side's outer eye corner;
   :func:`_shared_row_shift`), so that y agrees between the views whatever the person's nose;
   its own fit where they share none.

:func:`align` is the stage.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from ..deform import global_transform
from ..errors import InputError
from ..head import Head
from ..projection import PHOTO_VIEWS, SIDE_VIEWS, Projection
from .keypoints import ONLY_COL, ONLY_ROW, Keypoints, landmark_table
from .mesh import skin
from .normalize import Normalized
from .pose import Posed

__all__ = ["KEYPOINT_MOVE_RATIO", "Aligned", "align", "generic_measures"]


#: A detected keypoint farther than this fraction of the head height (pixels) from its aligned
#: landmark is rejected as a detection gone astray (also the inlier bound of the alignment).
#: 0.04 rejected the FRLL subjects' correct outer eye and mouth corners, which lie up to 0.1
#: from the generic's: landmarks 7.9 % IOD off against 4.7 % with 0.1.
KEYPOINT_MOVE_RATIO = 0.1


def generic_measures(head: Head, cheek_fraction: float) -> tuple[float, float, float]:
    """(L_x, L_y, L_z) of a head, measured as the normalization (:mod:`facers.fit.normalize`)
    measures the person's l_x, l_y, l_z.

    Parameters
    ----------
    head : Head
    cheek_fraction : float
        The cheek keypoints' row as a fraction of the way from head top (0) to chin (1).
    """
    v = head.vertices.astype(np.float64)
    top, chin = v[head.landmarks["head_top"]], v[head.landmarks["chin"]]
    nose, back = v[head.landmarks["nose_tip"]], v[head.landmarks["back_of_head"]]
    big_ly = float(top[1] - chin[1])
    big_lz = float(nose[2] - back[2])
    y_row = float(top[1] - cheek_fraction * big_ly)
    band = 0.01 * big_ly
    on_skin = skin(head)
    front_half = v[:, 2] > 0.5 * (nose[2] + back[2])
    sel = on_skin & front_half & (np.abs(v[:, 1] - y_row) < band)
    if sel.sum() < 2:
        raise InputError(f"head: no skin vertices at the cheek row y = {y_row:.3f}")
    big_lx = float(v[sel, 0].max() - v[sel, 0].min())
    return big_lx, big_ly, big_lz


def _pairs(view: str, kp: Keypoints) -> list[tuple[str, str]]:
    return [(k, lm) for k, lm in landmark_table(view).items() if k in kp.points]


def _robust_offset(values: list[float], limit: float) -> tuple[float, int]:
    """Least-squares translation (the mean) over the inliers within ``limit`` of the median:
    a keypoint the detector misplaced (an eye corner found in the ear) must not drag the whole
    head. Returns the offset and the number of outliers."""
    a = np.asarray(values, np.float64)
    med = float(np.median(a))
    inl = np.abs(a - med) <= limit
    if not inl.any():  # no two keypoints agree: the median is the best guess
        return med, len(a)
    return float(a[inl].mean()), int((~inl).sum())


def _shared_row_shift(norm: Normalized, view: str) -> float | None:
    """Row of a side photo minus the front's for the points both photos show (head top, chin,
    that side's outer eye corner; not one bounded by proportions), or None without any.

    A side photo's y must agree with the front's: the side keypoints' own landmarks include
    the nose tip, whose height is the person's (a longer nose is lower), so fitting the side's
    row offset to them moves every side constraint by a share of the nose's difference from
    the generic one (3.5 px at 1024² on synthetic subject 4). Rows of the same points are the
    same height in both photos, whatever the face."""
    front, side = norm.normalized_keypoints["front"], norm.normalized_keypoints[view]
    eye = "left_eye_outer" if view == "left" else "right_eye_outer"
    pairs = [("head_top", "head_top"), ("chin", "chin"), (eye, "eye_corner")]
    diffs = [
        side[b][1] - front[a][1]
        for a, b in pairs
        if a in front.points
        and b in side.points
        and "anthropometric" not in (front.source.get(a), side.source.get(b))
        and "estimated" not in (front.source.get(a), side.source.get(b))
    ]
    return float(np.mean(diffs)) if diffs else None


def _offsets(
    v: NDArray[np.float64], head: Head, norm: Normalized, s: float, limit: float
) -> tuple[Projection, dict[str, float]]:
    """Global alignment (§1.3.2): the translations that best fit the projected landmarks to the
    normalized keypoints, in the least-squares sense (the mean residual of each offset, over the
    keypoints within ``limit`` pixels of the median one).

    Each view gets its own row offset (the paper shares d between views): the normalization
    levels the front's mean eye-corner row with the side's outer corner, a few pixels apart
    on a real face, and a shared d would put that difference into every side constraint."""
    cols: dict[str, float] = {}
    rows: dict[str, float] = {}
    sign = {"front": 1.0, "left": -1.0, "right": 1.0}
    axis = {"front": 0, "left": 2, "right": 2}
    for view in PHOTO_VIEWS:
        kp = norm.normalized_keypoints[view]
        r: list[float] = []
        c: list[float] = []
        for k, lm in _pairs(view, kp):
            p = v[head.landmarks[lm]]
            col, row = kp[k]
            if k not in ONLY_COL:
                r.append(row + s * p[1])
            if k not in ONLY_ROW:
                c.append(col - sign[view] * s * p[axis[view]])
        if not r or not c:
            raise InputError(f"{view}: no keypoints to align the head with")
        rows[view], _ = _robust_offset(r, limit)
        cols[view], _ = _robust_offset(c, limit)
    for view in SIDE_VIEWS:
        shift = _shared_row_shift(norm, view)
        if shift is not None:
            rows[view] = rows["front"] + shift
    proj = Projection(scale=s, cols=cols, rows=rows, transforms=dict(norm.transforms))
    rms: dict[str, float] = {}
    for view in PHOTO_VIEWS:
        kp = norm.normalized_keypoints[view]
        pairs = [(k, lm) for k, lm in _pairs(view, kp) if k not in ONLY_ROW | ONLY_COL]
        pred = proj.normalized(view, v[[head.landmarks[lm] for _, lm in pairs]])
        got = kp.array(tuple(k for k, _ in pairs))
        rms[view] = float(np.sqrt(np.mean(np.sum((pred - got) ** 2, 1))))
    return proj, rms


@dataclass(frozen=True)
class Aligned:
    """Stage 5's result: the generic head scaled by eq. 1 and aligned with the photos.

    Attributes
    ----------
    posed : Posed
        What it was made from (its ``normalized`` photos and pitched ``head``).
    cheek_fraction : float
        The cheek keypoints' row between head top (0) and chin (1) in the front photo.
    generic : (float, float, float)
        The generic head's (L_x, L_y, L_z) (:func:`generic_measures`).
    person : (float, float, float)
        The person's (l_x, l_y, l_z) in model units (the pixels over ``projection.scale``).
    vertices : (N, 3) float64
        Eq. 1's mesh (read-only).
    projection : Projection
        The global alignment.
    rms : mapping of view -> float
        The aligned landmarks' RMS distance from their keypoints (normalized pixels).
    """

    posed: Posed
    cheek_fraction: float
    generic: tuple[float, float, float]
    person: tuple[float, float, float]
    vertices: NDArray[np.float64]
    projection: Projection
    rms: Mapping[str, float]

    def __post_init__(self) -> None:
        self.vertices.setflags(write=False)
        object.__setattr__(self, "rms", MappingProxyType(dict(self.rms)))

    @property
    def normalized(self) -> Normalized:
        """The normalized photos and keypoints the head was aligned with."""
        return self.posed.normalized

    @property
    def head(self) -> Head:
        """The (pitched) generic head."""
        return self.posed.head


def keypoint_limit(normalized: Normalized, max_move: float | None) -> float:
    """The keypoint bound in normalized pixels: ``max_move``, or :data:`KEYPOINT_MOVE_RATIO` ×
    the head height."""
    return (KEYPOINT_MOVE_RATIO * normalized.l_y) if max_move is None else float(max_move)


def align(posed: Posed, max_move: float | None) -> Aligned:
    """Stage 5 (module docstring); ``max_move`` bounds the keypoints the alignment fits
    (:func:`keypoint_limit`)."""
    norm, base = posed.normalized, posed.head
    nf = norm.normalized_keypoints["front"]
    top_r, chin_r = nf["head_top"][1], nf["chin"][1]
    cheek_r = 0.5 * (nf["left_cheek"][1] + nf["right_cheek"][1])
    frac = (cheek_r - top_r) / max(chin_r - top_r, 1e-9)
    big = generic_measures(base, frac)
    s = norm.l_y / big[1]
    small = (norm.l_x / s, norm.l_y / s, norm.l_z / s)
    v0 = base.vertices.astype(np.float64)
    centre = 0.5 * (v0.min(0) + v0.max(0))
    v1 = centre + global_transform(v0, big, small, origin=centre).astype(np.float64)  # eq. 1
    proj, rms = _offsets(v1, base, norm, s, keypoint_limit(norm, max_move))
    return Aligned(posed, float(frac), big, small, v1, proj, rms)
