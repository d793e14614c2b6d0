"""Expressions: Table 2's presets, contraction mappings, and posing a rigged mesh.

A pose is ``V0 + Σ_m gain·c_m·B_m`` (muscles act on the neutral mesh and add up, SPEC §3),
followed by the jaw rotation (eq. 8). ``B_m`` is muscle m's unit-contraction displacement field,
precomputed once per mesh by :class:`facers.MusclePlayer`, so a frame costs one sparse pass.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np
from numpy.typing import NDArray

from ._validate import as_finite
from .errors import InputError
from .tables import MUSCLE_NAMES, TABLE2

__all__ = [
    "DEFAULT_RULE",
    "GAIN",
    "PRESETS",
    "Preset",
    "contraction_vector",
]

#: The muscle rule poses use unless told otherwise. Table 2 was made for SimpleFace's rule
#: (SPEC §3: its factors are 0.02 × SimpleFace's expression values), and with it the six presets
#: read as Fig. 11 describes. Under the paper's rule as SPEC reads it (a displacement of length
#: K·A·R·c), K multiplies each factor, which makes Frontalis_Inner (K = 0.08) four times stronger
#: than Zygomatic_Major (K = 0.02): no single gain then gives both a visible smile and a sane
#: frown, so the paper's rule is offered but is not the default.
DEFAULT_RULE = "simpleface"

#: The single gain per rule that turns Table 2's factors into a pose: contractions are multiplied
#: by it before the kernel. SimpleFace's rule scales by v = c / 0.02 itself, so its gain is 1;
#: the paper's rule gets 40, which matches the strongest preset's largest displacement under
#: both rules (about 0.1 to 0.2 units, 6–12 % of the head height).
GAIN: Mapping[str, float] = MappingProxyType({"simpleface": 1.0, "paper": 40.0})


@dataclass(frozen=True)
class Preset:
    """One expression preset.

    Attributes
    ----------
    name : str
        ``happy``, ``angry``, ``surprise``, ``sad``, ``fear`` or ``disgust``.
    contractions : mapping of Table 1 muscle name → contraction factor
        Table 2's row, applied to both sides alike.
    jaw_deg : float
        Jaw opening in degrees (eq. 8): Fig. 11 shows surprise and fear with an open mouth,
        which Table 2 (muscles only) cannot express.
    description : str
        What the preset looks like (SPEC §3).
    """

    name: str
    contractions: Mapping[str, float]
    jaw_deg: float = 0.0
    description: str = field(default="", compare=False)


_LOOKS = {
    "happy": ("lifts the mouth corners up and outwards", 0.0),
    "angry": ("tightens and lowers the brows, tightens the lips", 0.0),
    "surprise": ("raises the whole brows and opens the jaw", 10.0),
    "sad": ("raises the inner brows and lowers the mouth corners", 0.0),
    "fear": ("raises the brows and opens the mouth a little", 5.0),
    "disgust": ("raises the upper lip", 0.0),
}

#: Table 2's six presets by name (read-only).
PRESETS: Mapping[str, Preset] = MappingProxyType(
    {
        name: Preset(
            name=name,
            contractions=MappingProxyType(dict(zip(MUSCLE_NAMES, row, strict=True))),
            jaw_deg=_LOOKS[name][1],
            description=_LOOKS[name][0],
        )
        for name, row in TABLE2.items()
    }
)


def contraction_vector(
    muscle_names: Sequence[str],
    preset: str | None = None,
    contractions: Mapping[str, float] | None = None,
    intensity: float = 1.0,
    jaw_deg: float | None = None,
) -> tuple[NDArray[np.float64], float]:
    """Per-muscle contraction factors and the jaw angle for a pose.

    Parameters
    ----------
    muscle_names : sequence of str
        The rig's muscles, e.g. ``Zygomatic_Major_L``.
    preset : str, optional
        A key of :data:`PRESETS`.
    contractions : mapping of str → float, optional
        Added to the preset: a Table 1 name (``Zygomatic_Major``) sets both sides, a sided
        name (``Zygomatic_Major_L``) one side.
    intensity : float
        Scales the muscles and the jaw together (0 is neutral).
    jaw_deg : float, optional
        Overrides the preset's jaw angle (before ``intensity``).

    Returns
    -------
    contractions : (M,) float64
    jaw_deg : float
    """
    out = np.zeros(len(muscle_names))
    index = {name: i for i, name in enumerate(muscle_names)}
    jaw = 0.0
    if preset is not None:
        if preset not in PRESETS:
            raise InputError(f"preset: unknown preset {preset!r}; valid: {', '.join(PRESETS)}")
        _apply(out, index, PRESETS[preset].contractions, "preset")
        jaw = PRESETS[preset].jaw_deg
    if contractions is not None:
        _apply(out, index, contractions, "contractions")
    if jaw_deg is not None:
        jaw = as_finite(jaw_deg, "jaw_deg")
    scale = as_finite(intensity, "intensity")
    return out * scale, jaw * scale


def _apply(
    out: NDArray[np.float64], index: Mapping[str, int], values: Mapping[str, float], arg: str
) -> None:
    if not isinstance(values, Mapping):
        raise InputError(f"{arg}: expected a mapping of muscle names to contractions")
    for name, value in values.items():
        c = as_finite(value, f"{arg}[{name!r}]")
        targets = [index[name]] if name in index else [
            i for suffix in ("_L", "_R") if (i := index.get(f"{name}{suffix}")) is not None
        ]  # fmt: skip
        if not targets:
            valid = sorted({n.rsplit("_", 1)[0] for n in index} | set(index))
            raise InputError(f"{arg}: unknown muscle {name!r}; valid names: {', '.join(valid)}")
        out[targets] += c
