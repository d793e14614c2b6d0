"""``benches/outline_rows.py``: the three-quarter views' nose-side outline and IoU lost, band by
band of rows (issue 18's diagnosis of the forehead and the lower face)."""

from __future__ import annotations

import itertools
import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benches"))
from outline_rows import BANDS, band_losses, band_rows, by_row, signed_outline

#: A head's rows (image rows, as the evaluation places them) and its height in pixels.
ROWS = {"head_top": 40.0, "brow": 120.0, "eye": 140.0, "chin": 300.0}
HEIGHT = 260.0


def _masks(shift: int, lo: int, hi: int) -> tuple[np.ndarray, np.ndarray]:
    """A photo's silhouette (columns 100-199 on rows 20-320) and a render that is the same but
    reaches ``shift`` columns further towards the nose (image left) on rows ``lo``-``hi``."""
    photo = np.zeros((340, 300), bool)
    photo[20:321, 100:200] = True
    render = photo.copy()
    render[lo : hi + 1, 100 - shift : 100] = True
    return render, photo


def test_the_bands_cover_the_head_top_to_bottom() -> None:
    bands = band_rows(ROWS)
    assert tuple(bands) == BANDS
    edges = [bands[b] for b in BANDS]
    for (_, end), (start, _) in itertools.pairwise(edges):
        assert end == pytest.approx(start)
    assert bands["q4"][1] == ROWS["chin"]
    assert bands["top2"] == (80.0, 120.0)


def test_a_render_beyond_the_photo_on_the_forehead_rows_shows_there_only() -> None:
    # 13 columns too far towards the nose (side -1: image left) from the crown to mid-forehead
    render, photo = _masks(13, 40, 79)
    got = signed_outline(render, photo, ROWS, -1, HEIGHT)
    assert got["top1"] == pytest.approx(100 * 13 / HEIGHT)
    for b in ("crown", "top2", "b2e", "q1", "q2", "q3", "q4"):
        assert got[b] == pytest.approx(0.0)
    # seen from the other side the same render is not beyond the photo anywhere
    assert all(
        v == pytest.approx(0.0) for v in signed_outline(render, photo, ROWS, 1, HEIGHT).values()
    )
    # the photo beyond the render (the render inset) has the opposite sign
    inset = signed_outline(photo, render, ROWS, -1, HEIGHT)
    assert inset["top1"] == pytest.approx(-100 * 13 / HEIGHT)


def test_the_bands_losses_are_the_union_fractions_in_front_of_the_ear() -> None:
    render, photo = _masks(10, 260, 299)  # the chin quarter 10 columns too far out
    union = np.count_nonzero((render | photo)[:301])
    got = band_losses(render, photo, ROWS, ear=(150.0, 20.0), side=-1)
    assert got["q4"] == pytest.approx((10 * 40 / union, 0.0))
    assert all(got[b] == (0.0, 0.0) for b in BANDS if b != "q4")
    # with the ear column beyond those pixels they are not in front of it
    behind = band_losses(render, photo, ROWS, ear=(50.0, 60.0), side=-1)
    assert behind["q4"] == (0.0, 0.0)
    rows = by_row(render, photo, ROWS, -1, HEIGHT)
    u = np.arange(-1.0, 1.0, 0.05)
    at = int(np.argmin(np.abs(u - 0.8)))
    assert rows[at] == pytest.approx(100 * 10 / HEIGHT)
    assert rows[int(np.argmin(np.abs(u - 0.3)))] == pytest.approx(0.0)
