"""Presets reproduce Table 2 and contraction mappings resolve names and sides."""

from __future__ import annotations

import facers
import numpy as np
import pytest
from facers.expressions import PRESETS, contraction_vector
from facers.tables import MUSCLE_NAMES, TABLE2, muscle_rows

NAMES = [row.name for row in muscle_rows()]


def test_presets_are_table_2_verbatim() -> None:
    assert list(PRESETS) == ["happy", "angry", "surprise", "sad", "fear", "disgust"]
    for name, row in TABLE2.items():
        assert tuple(PRESETS[name].contractions[m] for m in MUSCLE_NAMES) == row
    assert PRESETS["happy"].contractions["Zygomatic_Major"] == 0.022
    assert PRESETS["surprise"].jaw_deg > 0 and PRESETS["fear"].jaw_deg > 0
    assert PRESETS["happy"].jaw_deg == 0


def test_preset_applies_to_both_sides() -> None:
    c, jaw = contraction_vector(NAMES, "sad")
    assert jaw == 0
    for i, name in enumerate(NAMES):
        base = name.rsplit("_", 1)[0]
        assert c[i] == PRESETS["sad"].contractions[base]


def test_names_sides_and_intensity() -> None:
    c, _ = contraction_vector(NAMES, contractions={"Zygomatic_Major_L": 0.01, "Labi_Nasi": 0.02})
    assert c[NAMES.index("Zygomatic_Major_L")] == 0.01
    assert c[NAMES.index("Zygomatic_Major_R")] == 0
    assert c[NAMES.index("Labi_Nasi_L")] == c[NAMES.index("Labi_Nasi_R")] == 0.02
    half, jaw = contraction_vector(NAMES, "surprise", intensity=0.5)
    full, jaw_full = contraction_vector(NAMES, "surprise")
    np.testing.assert_allclose(half, full / 2)
    assert jaw == jaw_full / 2
    assert contraction_vector(NAMES, "happy", jaw_deg=7)[1] == 7


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"preset": "smug"}, "unknown preset 'smug'; valid: happy, angry"),
        (
            {"contractions": {"Risorius": 0.1}},
            "unknown muscle 'Risorius'; valid names: .*Zygomatic",
        ),
        ({"contractions": {"Labi_Nasi": float("nan")}}, "must be finite"),
        ({"contractions": [0.1]}, "expected a mapping"),
        ({"intensity": "lots"}, "intensity: expected a number"),
        ({"jaw_deg": float("inf")}, "jaw_deg: must be finite"),
    ],
)
def test_bad_names_and_values(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(facers.InputError, match=match):
        contraction_vector(NAMES, **kwargs)  # type: ignore[arg-type]
