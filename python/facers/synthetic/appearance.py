"""A synthetic subject's appearance: skin, hair, brow, iris and lip colours, hairline,
brow thickness, the per-view gains and the texture's noise seed, drawn per seed."""

from __future__ import annotations

from typing import Any

import numpy as np

from .studio import GAIN_RANGE, PHOTO_VIEWS

#: Skin tones from light to dark (sRGB), interpolated per seed.
_SKIN_TONES = np.array(
    [[246, 222, 204], [238, 200, 172], [224, 178, 142], [200, 150, 110], [170, 118, 82],
     [130, 88, 60], [92, 60, 42]], dtype=np.float64,
)  # fmt: skip
_HAIR = np.array(
    [[28, 22, 20], [52, 36, 28], [88, 60, 40], [140, 100, 62], [196, 160, 110], [150, 146, 140]],
    dtype=np.float64,
)
_IRIS = np.array(
    [[74, 46, 28], [110, 74, 40], [120, 110, 60], [70, 110, 150], [90, 120, 90], [110, 118, 128]],
    dtype=np.float64,
)


def _sample_appearance(seed: int) -> dict[str, Any]:
    rng = np.random.default_rng([seed, 1])
    t = rng.uniform(0.0, len(_SKIN_TONES) - 1.0)
    i = min(int(t), len(_SKIN_TONES) - 2)
    skin = _SKIN_TONES[i] + (t - i) * (_SKIN_TONES[i + 1] - _SKIN_TONES[i])
    skin = skin * rng.uniform(0.97, 1.03, 3)  # a little hue variation
    # dark skin mostly with dark hair and eyes
    dark = t / (len(_SKIN_TONES) - 1)
    hair_p = [0.55, 0.4, 0, 0, 0, 0.05] if dark > 0.5 else [0.2, 0.3, 0.2, 0.1, 0.12, 0.08]
    hair_k = int(rng.choice(len(_HAIR), p=hair_p))
    iris_k = int(rng.integers(0, 2)) if dark > 0.5 else int(rng.integers(0, len(_IRIS)))
    hair = _HAIR[hair_k] * rng.uniform(0.9, 1.1)
    brow = np.minimum(hair, _HAIR[hair_k] * 0.8 + 10.0)
    lip = skin * np.array([0.86, 0.6, 0.62]) + np.array([18.0, 0.0, 4.0])
    gains = rng.uniform(0.92, 1.08, (3, 1)) * rng.uniform(0.975, 1.025, (3, 3))
    gains = np.clip(gains, *GAIN_RANGE)
    return {
        "skin_rgb": tuple(float(c) for c in np.clip(skin, 0, 255)),
        "hair_rgb": tuple(float(c) for c in np.clip(hair, 0, 255)),
        "brow_rgb": tuple(float(c) for c in np.clip(brow, 0, 255)),
        "iris_rgb": tuple(float(c) for c in _IRIS[iris_k] * rng.uniform(0.9, 1.1)),
        "lip_rgb": tuple(float(c) for c in np.clip(lip, 0, 255)),
        "hairline": float(rng.uniform(0.74, 0.84)),
        "brow_thickness": float(rng.uniform(0.03, 0.045)),
        "gains": {v: tuple(float(g) for g in gains[k]) for k, v in enumerate(PHOTO_VIEWS)},
        "noise_seed": int(rng.integers(0, 2**31)),
    }
