"""The paper's muscle table (Table 1) and expression presets (Table 2), verbatim.

Sides are the subject's own (SPEC §0): the subject faces +z, so +x is the subject's left. The
paper lists its nine "left face" muscles at negative x, naming sides as a viewer of the frontal
image sees them; in facers those nine are the subject's **right**-side muscles (suffix ``_R``),
and their mirrors (x → −x) the left ones (``_L``).

Decisions recorded here (SPEC §3):

- V1 (起点) is the skin insertion, V2 the bone attachment that skin is pulled towards.
- Muscle 8 (Lateral_Corigator) has both ends near the midline and may read either way (SPEC §3).
  facers reads it **reversed**: V2 (0, 0.587, 0.685), high on the forehead, is the skin end and V1
  (∓0.0024, 0.420, 0.640), at the glabella, the bone end — the corrugator pulls the brow region
  down and in, towards the glabella, as anatomy has it. Read as printed it would lift the inner
  brows (angry would raise them, against Fig. 11), and its two mirrored copies would share one
  bone end on the midline and, added up, pull the forehead through it. :data:`TABLE1` stays
  verbatim; :func:`muscle_rows` applies the decision (see :data:`REVERSED`).
- K of muscle 2 (Angular_Depressor, 0.002) breaks the K = 0.02 × SimpleFace-clamp pattern and
  may be a misprint; the table's number is kept.
- The sixth preset, 愤怒 in the paper, is SimpleFace's "Disgust"; facers calls it ``disgust``.
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = [
    "MUSCLE_NAMES",
    "PRESET_NAMES",
    "REVERSED",
    "TABLE1",
    "TABLE2",
    "MuscleRow",
    "muscle_rows",
]


class MuscleRow(NamedTuple):
    """One row of Table 1: skin end V1, bone end V2, fall-off radii, zone angle (degrees), K."""

    name: str
    skin: tuple[float, float, float]
    bone: tuple[float, float, float]
    rs: float
    rf: float
    zone_deg: float
    k: float


#: Table 1 as printed: the subject's right-side muscles (negative x).
TABLE1: tuple[MuscleRow, ...] = (
    MuscleRow("Zygomatic_Major", (-0.2027, -0.1772, 0.6053), (-0.4125, 0.1491, 0.5301), 0.0098, 0.4738, 45, 0.02),
    MuscleRow("Angular_Depressor", (-0.2027, -0.1772, 0.626), (-0.32012, -0.383, 0.3546), 0.03, 0.45, 65, 0.002),
    MuscleRow("Frontalis_Inner", (-0.0727, 0.38283, 0.60029), (-0.06316, 0.65168, 0.6783), 0.01, 0.36, 35, 0.08),
    MuscleRow("Frontalis_Major", (-0.26267, 0.44783, 0.6253), (-0.24057, 0.74847, 0.6758), 0.01, 0.37, 65, 0.01),
    MuscleRow("Frontalis_Outer", (-0.3489, 0.418436, 0.575), (-0.49015, 0.6434, 0.44489), 0.01, 0.35, 45, 0.05),
    MuscleRow("Labi_Nasi", (-0.15056, -0.13898, 0.629), (-0.220, 0.23428, 0.59299), 0.01, 0.52, 35, 0.06),
    MuscleRow("Inner_Labi_Nasi", (-0.127, 0.157966, 0.6260), (-0.08429, 0.3128, 0.58649), 0.01, 0.45, 35, 0.02),
    MuscleRow("Lateral_Corigator", (-0.00242, 0.4199, 0.63993), (0.000, 0.586746, 0.684778), 0.05, 0.3, 45, 0.06),
    MuscleRow("Secondary_Frontalis", (-0.0341, 0.3045, 0.612754), (-0.11525, 0.4917, 0.65552), 0.01, 0.48, 45, 0.02),
)  # fmt: skip

#: The nine muscle names of Table 1, in table order.
MUSCLE_NAMES: tuple[str, ...] = tuple(row.name for row in TABLE1)

#: Table 2: contraction factors of muscles 1–9 (both sides alike), in table order.
TABLE2: dict[str, tuple[float, ...]] = {
    "happy": (0.022, 0.0, 0.016, 0.004, 0.002, 0.0, 0.0, 0.0, 0.0),
    "angry": (0.0, 0.004, 0.004, 0.002, 0.04, 0.036, 0.024, 0.028, 0.004),
    "surprise": (0.006, 0.004, 0.028, 0.01, 0.004, 0.0, 0.0, 0.0, 0.01),
    "sad": (0.0, 0.006, 0.062, 0.0, 0.0, 0.004, 0.004, 0.0, 0.0),
    "fear": (0.012, 0.005, 0.004, 0.012, 0.004, 0.004, 0.002, 0.004, 0.008),
    "disgust": (0.016, 0.0, 0.004, 0.0, 0.008, 0.022, 0.014, 0.046, 0.0),
}

#: Table 1 muscles whose skin and bone ends facers swaps (see the module docstring).
REVERSED: frozenset[str] = frozenset({"Lateral_Corigator"})

#: The six preset names, in Table 2's order.
PRESET_NAMES: tuple[str, ...] = tuple(TABLE2)


def muscle_rows() -> list[MuscleRow]:
    """The 18 muscles: each Table 1 row as the subject's right muscle (``name_R``, as printed)
    followed by its mirror x → −x, the subject's left (``name_L``); the rows named in
    :data:`REVERSED` have their ends swapped."""
    rows: list[MuscleRow] = []
    for row in TABLE1:
        if row.name in REVERSED:
            row = row._replace(skin=row.bone, bone=row.skin)
        rows.append(row._replace(name=f"{row.name}_R"))
        sx, sy, sz = row.skin
        bx, by, bz = row.bone
        rows.append(row._replace(name=f"{row.name}_L", skin=(-sx, sy, sz), bone=(-bx, by, bz)))
    return rows
