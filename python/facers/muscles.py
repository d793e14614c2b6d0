"""Muscle-driven expressions (paper §3): Waters linear muscles and the jaw.

A muscle pulls the skin in a cone whose apex is its bone end ``B`` (Table 1's V2) and whose axis
points to its skin end ``S`` (V1). Muscles act on the *neutral* mesh and their displacements add
up, so each muscle is exactly linear in its contraction::

    V = V0 + Σ_m c_m · B_m(V0)

where ``B_m`` is muscle m's displacement field at contraction 1. :func:`muscle_displace` computes
this directly; :class:`MusclePlayer` precomputes every ``B_m`` once (sparse) and then produces a
frame as a sparse sum, for real-time playback and as morph targets for export. The jaw
(:func:`jaw_rotate`, eq. 8) is applied after the muscles.

Two rules give ``B_m`` (``rule=``):

``"paper"`` (eqs. 5–7 as SPEC §3 reads them)
    P moves towards B, along (B − P)/D, by the length K·A·R·c with A = cos(μ/Ω·π/2) and
    R = cos((1 − D/Rs)·π/2) for D < Rs, cos((D − Rs)/(Rf − Rs)·π/2) for Rs ≤ D ≤ Rf.
    No gain is applied here; the head's ``pose()`` scales contractions by one documented gain.
``"simpleface"`` (Keith Waters' SimpleFace, which Table 2 was made for)
    P += (P − B)·v·(1 − cos μ / cos Ω)·R′ with v = c / 0.02 and R′ = 1 for D < Rs,
    cos((D − Rs)/(Rf − Rs)·π/2) for Rs ≤ D ≤ Rf. K is not used.

D = ‖P − B‖, μ the angle between S − B and P − B, Ω the zone angle; a vertex is affected only if
μ ≤ Ω and D ≤ Rf. Vertices are float32 (computed in float64 inside, rounded once).

**Midline** (``midline=δ``, the rig's default :data:`RIG_MIDLINE`). A muscle's zone can reach
across the face's midline x = 0 into its mirror's: a vertex there is then pulled by both, and
their pulls add up to more than either (Table 2's sad Frontalis_Inner and the angry and disgust
Lateral_Corigator folded the skin between the brows over itself: 18, 32 and 102 triangles of the
generic head turned over). With δ > 0 a muscle of side s = ±1 acts on its own half, handing
over to its mirror across |x| < δ with the weight w = q²(3 − 2q), q = clamp((s·x + δ)/(2δ), 0,
1): a mirrored pair's weights sum to 1, so at the midline the pair moves skin as far as one
muscle. A muscle's side is its name's (``_L``: +1, ``_R``: −1), else the sign of its two ends'
mean x (0: on the midline, not split), unless ``sides=`` gives it: by name, because on a fitted
face Lateral_Corigator's ends (x = 0 and ±0.0024 on the generic head) can both land on one side
of x = 0. It multiplies ``B_m``, so muscles stay linear. δ = 0 (the functions' default) is the
rule as above.

Table 1's numbers are used as printed; :mod:`facers.tables` records the decisions on which end
is which, muscle 2's K (0.002) and muscle 8's direction. Zone angles are limited to
(0°, 90°) (:data:`MAX_ZONE_DEG`).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from . import _core
from ._validate import allocating, as_finite, as_float_array
from .errors import DTypeError, InputError, ShapeError
from .tables import MuscleRow, muscle_rows

__all__ = [
    "MAX_ZONE_DEG",
    "RIG_MIDLINE",
    "RULES",
    "Muscle",
    "MusclePlayer",
    "jaw_rotate",
    "muscle_displace",
    "paper_muscles",
]

#: The rules accepted by ``rule=``.
RULES: tuple[str, ...] = ("paper", "simpleface")

#: Zone angles must lie in (0, MAX_ZONE_DEG) degrees: SimpleFace's factor divides by cos Ω, which
#: vanishes at 90°, and a zone wider than a half-space has no anatomical reading. Table 1's widest
#: zone is 65°.
MAX_ZONE_DEG: float = 90.0

#: The midline hand-over δ a head's rig uses (:meth:`facers.Head.pose`, its player and exports),
#: in model units (the generic head is 2.09 tall: δ is 2.9 % of that). Measured, turned-over
#: triangles of the six presets: none for each δ tried from 0.02 to 0.1 (0.02, 0.03, 0.045,
#: 0.06, 0.08, 0.1) on the generic head and the demo's first subject (0.01 left 2 in disgust on
#: the subject), none for 0.03, 0.06 and 0.1 on the four FRLL fits; without the split (δ = 0)
#: 32, 18 and 102 in angry, sad and disgust on the generic head, 28–37, 10–19 and 93–111 on the
#: FRLL fits. Of those, 0.06: the ridge a pair leaves between the brows in sad is softer than
#: at 0.03 and the brows move as at 0.03 (surprise's inner brows rise 0.049 either way; 0.047
#: at 0.1).
RIG_MIDLINE: float = 0.06


def _point(value: Any, name: str) -> tuple[float, float, float]:
    try:
        x, y, z = (float(c) for c in value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected 3 numbers (x, y, z), got {value!r}") from None
    if not all(math.isfinite(c) for c in (x, y, z)):
        raise InputError(f"{name}: every coordinate must be finite, got {(x, y, z)}")
    return (x, y, z)


@dataclass(frozen=True)
class Muscle:
    """A linear muscle in the model frame (SPEC §0: +y up, +z out of the face).

    Parameters
    ----------
    name : str
        E.g. ``"Zygomatic_Major_L"`` (sides are the subject's own). The suffix ``_L`` or ``_R``
        is the muscle's side for the midline split (``midline=``).
    skin : (3,) float
        Skin insertion S (Table 1's V1).
    bone : (3,) float
        Bone attachment B (Table 1's V2): the apex of the zone, the point skin is pulled towards.
    rs, rf : float
        Radial fall-off start and end, ``0 < rs < rf``.
    zone_deg : float
        Zone half-angle Ω in degrees, ``0 < zone_deg < 90`` (see :data:`MAX_ZONE_DEG`).
    k : float
        Spring constant K of eq. 5 (finite; the paper rule only).

    Raises
    ------
    InputError
        If a parameter is out of its domain; the message names it.
    """

    name: str
    skin: tuple[float, float, float]
    bone: tuple[float, float, float]
    rs: float
    rf: float
    zone_deg: float
    k: float

    def __post_init__(self) -> None:
        # Coerce once here, so a Muscle always holds plain finite floats.
        set_ = object.__setattr__
        set_(self, "name", str(self.name))
        set_(self, "skin", _point(self.skin, "skin"))
        set_(self, "bone", _point(self.bone, "bone"))
        for field in ("rs", "rf", "zone_deg", "k"):
            set_(self, field, as_finite(getattr(self, field), field))
        if not self.rs > 0.0:
            raise InputError(f"rs: must be > 0, got {self.rs}")
        if not self.rf > self.rs:
            raise InputError(f"rf: must be > rs, got rf = {self.rf} and rs = {self.rs}")
        if not 0.0 < self.zone_deg < MAX_ZONE_DEG:
            raise InputError(f"zone_deg: must lie in (0, {MAX_ZONE_DEG}), got {self.zone_deg}")
        if self.skin == self.bone:
            raise InputError(f"skin: coincides with bone {self.bone}; a muscle needs a direction")

    @classmethod
    def from_row(cls, row: MuscleRow) -> Muscle:
        """The muscle of one :class:`facers.tables.MuscleRow` (Table 1's layout)."""
        return cls(row.name, row.skin, row.bone, row.rs, row.rf, row.zone_deg, row.k)

    def as_array(self) -> NDArray[np.float64]:
        """``(10,)`` float64: skin, bone, rs, rf, zone_deg, k (the layout of ``facers._core``)."""
        return np.array([*self.skin, *self.bone, self.rs, self.rf, self.zone_deg, self.k])


def paper_muscles() -> list[Muscle]:
    """The paper's 18 muscles: Table 1's nine, each as the subject's right muscle (``_R``, as
    printed, at negative x) followed by its mirror x → −x (``_L``); see :mod:`facers.tables`."""
    return [Muscle.from_row(row) for row in muscle_rows()]


def _muscle_table(muscles: Any) -> tuple[NDArray[np.float64], tuple[str, ...]]:
    if isinstance(muscles, (Muscle, MuscleRow, str)) or not isinstance(muscles, Iterable):
        raise InputError(
            f"muscles: expected a sequence of facers.Muscle, got {type(muscles).__name__}"
        )
    items: list[Muscle] = []
    for i, m in enumerate(list(muscles)):
        if isinstance(m, MuscleRow):
            m = Muscle.from_row(m)
        if not isinstance(m, Muscle):
            raise InputError(f"muscles: item {i} is a {type(m).__name__}, not a facers.Muscle")
        items.append(m)
    rows = [(*m.skin, *m.bone, m.rs, m.rf, m.zone_deg, m.k) for m in items]
    table = np.array(rows, dtype=np.float64).reshape(len(items), 10)
    return table, tuple(m.name for m in items)


def _rule(rule: Any) -> str:
    if rule not in RULES:
        raise InputError(f"rule: unknown rule {rule!r}; expected one of {', '.join(RULES)}")
    return str(rule)


def _contractions(value: Any, n_muscles: int) -> NDArray[np.float64]:
    c = as_float_array(value, "contractions", ("M",), np.float64, allow_empty=True)
    if c.shape[0] != n_muscles:
        raise ShapeError(
            f"contractions: expected shape ({n_muscles},) (one per muscle), got ({c.shape[0]},)"
        )
    return c


def _vertices(value: Any, *, finite: bool = True) -> NDArray[np.float32]:
    return as_float_array(value, "vertices", ("N", 3), np.float32, finite=finite)


def _midline(value: Any) -> float:
    d = as_finite(value, "midline")
    if d < 0.0:
        raise InputError(f"midline: must be ≥ 0 (0: muscles are not split), got {d}")
    return d


def _sides(value: Any, table: NDArray[np.float64], names: tuple[str, ...]) -> NDArray[np.float64]:
    """(M,) float64 of −1, 0, 1: given, else by name (``_L`` +1, ``_R`` −1), else by the sign
    of the muscle's ends' mean x."""
    if value is not None:
        out = as_float_array(value, "sides", (len(names),), np.float64)
        if not np.isin(out, (-1.0, 0.0, 1.0)).all():
            raise InputError(f"sides: every side must be -1, 0 or 1, got {out.tolist()}")
        return out
    by_geometry = np.sign(table[:, 0] + table[:, 3])
    by_name = [1.0 if n.endswith("_L") else -1.0 if n.endswith("_R") else None for n in names]
    return np.array([g if s is None else s for s, g in zip(by_name, by_geometry, strict=True)])


def muscle_displace(
    vertices: Any,
    muscles: Sequence[Muscle],
    contractions: Any,
    *,
    rule: str = "paper",
    midline: float = 0.0,
    sides: Any = None,
) -> NDArray[np.float32]:
    """Displace the neutral mesh by the muscles' contractions (direct path).

    Parameters
    ----------
    vertices : (N, 3) float32
        The neutral mesh (other real dtypes are converted; any layout).
    muscles : sequence of Muscle
        M muscles (``facers.tables.MuscleRow`` items are accepted too).
    contractions : (M,) float
        One finite contraction per muscle; 0 leaves a muscle out.
    rule : {"paper", "simpleface"}
        See :mod:`facers.muscles`.
    midline : float, default 0
        δ ≥ 0, model units: muscles off the midline hand over to their mirror across |x| < δ
        (see :mod:`facers.muscles`); 0 does not split them.
    sides : (M,) of −1, 0, 1, optional
        Each muscle's side for ``midline`` (+1 acts on x > 0); default: by name (``_L`` +1,
        ``_R`` −1), else the sign of the muscle's ends' mean x.

    Returns
    -------
    (N, 3) float32
        ``V0 + Σ c_m·B_m(V0)``; a new array.

    Raises
    ------
    SizeError
        The result (12·N bytes) or a conversion cannot be allocated; names ``vertices``.
    InputError, ShapeError, DTypeError, NonFiniteError
        Bad arguments, named in the message.
    """
    rule = _rule(rule)
    delta = _midline(midline)
    # The core checks the vertices are finite in one vectorized pass, with the same message
    # (``vertices: element i is not finite (nan)``), so that pass is not made twice here.
    v = _vertices(vertices, finite=False)
    table, names = _muscle_table(muscles)
    c = _contractions(contractions, table.shape[0])
    return _core.muscle_displace(v, table, c, rule, delta, _sides(sides, table, names))


class MusclePlayer:
    """Real-time playback: each muscle's unit-contraction field is precomputed once (sparse), and
    a frame is ``V0 + Σ c_m·B_m``, equal to :func:`muscle_displace` up to float32 rounding.

    Parameters
    ----------
    vertices : (N, 3) float32
        The neutral mesh.
    muscles : sequence of Muscle
        M muscles.
    rule : {"paper", "simpleface"}
        See :mod:`facers.muscles`.
    midline : float, default 0
        δ ≥ 0, as :func:`muscle_displace`'s.
    sides : (M,) of −1, 0, 1, optional
        As :func:`muscle_displace`'s.

    Notes
    -----
    A player is immutable; :meth:`frame` may be called from several threads at once (the GIL is
    released), each with its own ``out`` buffer. It stores 14 bytes per (vertex, muscle) pair a
    muscle moves, besides the neutral mesh; when that cannot be allocated the constructor
    raises :class:`~facers.SizeError`, as :meth:`frame` does for a new frame (pass ``out=``).
    """

    def __init__(
        self,
        vertices: Any,
        muscles: Sequence[Muscle],
        *,
        rule: str = "paper",
        midline: float = 0.0,
        sides: Any = None,
    ) -> None:
        self._rule = _rule(rule)
        self._midline = _midline(midline)
        v = _vertices(vertices)
        table, names = _muscle_table(muscles)
        self._names = names
        side = _sides(sides, table, names)
        self._core = _core.MusclePlayer(v, table, self._rule, self._midline, side)

    @property
    def rule(self) -> str:
        """The rule the fields were computed with."""
        return self._rule

    @property
    def midline(self) -> float:
        """The midline hand-over δ the fields were computed with."""
        return self._midline

    @property
    def muscle_names(self) -> tuple[str, ...]:
        """The muscles' names, in the order of ``contractions``."""
        return self._names

    @property
    def n_vertices(self) -> int:
        """N, the number of vertices."""
        return int(self._core.n_vertices)

    @property
    def n_muscles(self) -> int:
        """M, the number of muscles."""
        return int(self._core.n_muscles)

    @property
    def nnz(self) -> int:
        """The number of stored (vertex, muscle) displacements."""
        return int(self._core.nnz)

    @property
    def neutral(self) -> NDArray[np.float32]:
        """``(N, 3)`` float32: the neutral vertices V0 (a copy)."""
        return self._core.base()

    def muscle_nnz(self, index: int) -> int:
        """The number of vertices muscle ``index`` moves."""
        return int(self._core.muscle_nnz(self._index(index)))

    def _index(self, index: Any) -> int:
        if isinstance(index, bool) or not isinstance(index, (int, np.integer)):
            raise InputError(f"index: expected an int, got {type(index).__name__}")
        i = int(index)
        if not -self.n_muscles <= i < self.n_muscles:
            raise InputError(f"index: {i} is out of range for {self.n_muscles} muscles")
        return i % self.n_muscles

    def unit_field(self, index: int) -> NDArray[np.float32]:
        """``(N, 3)`` float32: the dense displacement of muscle ``index`` at contraction 1
        (a morph target; zero outside the muscle's zone). Negative indices count from the end."""
        return self._core.unit_field(self._index(index))

    def unit_fields(self) -> NDArray[np.float32]:
        """``(M, N, 3)`` float32: every muscle's :meth:`unit_field`, in :attr:`muscle_names`
        order (glTF morph targets)."""
        with allocating("muscles", "the unit fields"):
            fields = np.zeros((self.n_muscles, self.n_vertices, 3), dtype=np.float32)
        for i in range(self.n_muscles):
            fields[i] = self._core.unit_field(i)
        return fields

    def frame(
        self, contractions: Any, *, out: NDArray[np.float32] | None = None
    ) -> NDArray[np.float32]:
        """The mesh at the given contractions.

        Parameters
        ----------
        contractions : (M,) float
            One finite contraction per muscle, in :attr:`muscle_names` order.
        out : (N, 3) float32, optional
            A writeable C-contiguous buffer to fill instead of allocating (real-time playback).

        Returns
        -------
        (N, 3) float32
            ``out`` if given, else a new array.
        """
        c = _contractions(contractions, self.n_muscles)
        if out is None:
            return self._core.frame(c)
        if not isinstance(out, np.ndarray):
            raise InputError(f"out: expected a numpy array, got {type(out).__name__}")
        if out.dtype != np.float32:
            raise DTypeError(f"out: expected dtype float32, got {out.dtype}")
        if out.shape != (self.n_vertices, 3):
            raise ShapeError(
                f"out: expected shape ({self.n_vertices}, 3), got "
                f"({', '.join(str(s) for s in out.shape)})"
            )
        if not out.flags.c_contiguous:
            raise InputError("out: must be C-contiguous")
        if not out.flags.writeable:
            raise InputError("out: is read-only")
        self._core.frame_into(c, out)
        return out

    def __repr__(self) -> str:
        return (
            f"MusclePlayer(n_vertices={self.n_vertices}, n_muscles={self.n_muscles}, "
            f"nnz={self.nnz}, rule={self._rule!r})"
        )


def jaw_rotate(vertices: Any, weights: Any, pivot: Any, angle_deg: float) -> NDArray[np.float32]:
    """Rotate the jaw region (eq. 8), after the muscles.

    Each vertex turns by ``weights[v] · angle_deg`` about the axis parallel to x through
    ``pivot``. With (y, z) relative to the pivot, y' = y cos θ − z sin θ, z' = y sin θ + z cos θ;
    x is unchanged. A positive angle opens the mouth: a point in front of the pivot moves down.

    Parameters
    ----------
    vertices : (N, 3) float32
    weights : (N,) float32
        Per-vertex weights in [0, 1]; smooth weights keep the cheeks from tearing. Weight-0
        vertices are returned bit for bit.
    pivot : (3,) float
        A point on the axis (only y and z matter).
    angle_deg : float
        The jaw angle in degrees.

    Returns
    -------
    (N, 3) float32

    Raises
    ------
    SizeError
        The result (12·N bytes) cannot be allocated; names ``vertices``.
    InputError, ShapeError, NonFiniteError
        Bad arguments (weights outside [0, 1], a non-finite pivot or angle), named.
    """
    # The finiteness and range ([0, 1]) checks are the core's, in the same words (as in
    # muscle_displace); they are one vectorized pass there.
    v = _vertices(vertices, finite=False)
    w = as_float_array(weights, "weights", (v.shape[0],), np.float32, finite=False)
    p = _point(pivot, "pivot")
    angle = as_finite(angle_deg, "angle_deg")
    return _core.jaw_rotate(v, w, p, angle)
