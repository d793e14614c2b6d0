"""Contact sheets for ``eval_novel_view.py``: tiles of photo, render and overlay, put in grids.

Every tile is a square RGB uint8 image of ``size`` pixels. In the overlays the render's outline
is magenta and the photo's green; the short yellow ticks at the left edge mark the face's rows
(the render's eye and chin rows), the ones the outline and the NCC are measured on.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np
from facers.evaluate import ViewComparison, draw_outline
from numpy.typing import NDArray

Image = NDArray[np.uint8]

RENDER_OUTLINE = (255, 0, 255)  # magenta
PHOTO_OUTLINE = (0, 230, 0)  # green
ROWS_TICK = (255, 230, 0)  # yellow
PAPER = (250, 250, 250)
INK = (20, 20, 20)


def _crop(image: Image, r0: int, c0: int, side: int, fill: tuple[int, int, int]) -> Image:
    """The square ``image[r0 : r0 + side, c0 : c0 + side]``, padded with ``fill`` outside."""
    out = np.empty((side, side, 3), np.uint8)
    out[:] = fill
    h, w = image.shape[:2]
    rs, cs = max(r0, 0), max(c0, 0)
    re, ce = min(r0 + side, h), min(c0 + side, w)
    if rs < re and cs < ce:
        out[rs - r0 : re - r0, cs - c0 : ce - c0] = image[rs:re, cs:ce]
    return out


def _fit(tile: Image, size: int) -> Image:
    return np.asarray(cv2.resize(tile, (size, size), interpolation=cv2.INTER_AREA), np.uint8)


def view_tiles(photo: Image, cmp: ViewComparison, size: int) -> list[Image]:
    """Photo (with the render's outline), render (with the photo's outline) and overlay (half
    and half, both outlines), cropped alike: a square of at least 1.6 head heights holding
    both silhouettes from the higher top down to a third of a head below the chin."""
    hh = cmp.head_height
    chin = cmp.rows["chin"]
    r0 = min(round(chin - 1.25 * hh), cmp.rows["top"] - round(0.05 * hh))
    side = max(8, round(1.6 * hh), chin + round(0.35 * hh) - r0)
    both = (cmp.render_mask | cmp.photo_mask)[max(0, r0) : max(1, chin + 1)]
    cols = np.flatnonzero(both.any(axis=0))
    centre = (cols[0] + cols[-1]) / 2 if len(cols) else photo.shape[1] / 2
    c0 = round(centre - side / 2)
    thick = max(1, round(hh / 220))
    m = cmp.render_mask
    blend = photo.copy()
    blend[m] = ((photo[m].astype(np.uint16) + cmp.image[m]) // 2).astype(np.uint8)
    tiles = [
        draw_outline(photo, m, RENDER_OUTLINE, thick),
        draw_outline(cmp.image, cmp.photo_mask, PHOTO_OUTLINE, thick),
        draw_outline(
            draw_outline(blend, cmp.photo_mask, PHOTO_OUTLINE, thick), m, RENDER_OUTLINE, thick
        ),
    ]
    out = []
    for t in tiles:
        t = t.copy()
        for r in (cmp.rows["eye"], chin):
            if 0 <= r < t.shape[0]:
                c = max(0, c0)
                t[max(0, r - thick) : r + thick + 1, c : c + max(6, side // 14)] = ROWS_TICK
        out.append(_fit(_crop(t, r0, c0, side, PAPER), size))
    return out


def to_height(tile: Image, size: int) -> Image:
    """``tile`` scaled to ``size`` pixels high (its aspect kept)."""
    if tile.shape[0] == size:
        return tile
    w = max(1, round(tile.shape[1] * size / tile.shape[0]))
    return np.asarray(cv2.resize(tile, (w, size), interpolation=cv2.INTER_AREA), np.uint8)


def render_tile(image: Image, mask: NDArray[np.bool_], size: int) -> Image:
    """A render without ground truth, cropped square around what it shows."""
    rr, cc = np.nonzero(mask)
    if not len(rr):
        return failure_tile("empty render", size)
    side = round(1.08 * max(rr.max() - rr.min(), cc.max() - cc.min()) + 1)
    r0 = round((rr.min() + rr.max()) / 2 - side / 2)
    c0 = round((cc.min() + cc.max()) / 2 - side / 2)
    return _fit(_crop(image, r0, c0, side, tuple(int(x) for x in image[0, 0])), size)


def failure_tile(text: str, size: int, width: int = 1) -> Image:
    """A tile ``width`` tiles wide saying ``text`` (a failed fit or view), wrapped."""
    tile = np.full((size, size * width, 3), (70, 20, 20), np.uint8)
    scale = max(0.3, size / 400)
    line_h = round(24 * scale)
    chars = max(10, int(size * width / (11 * scale)))
    for i, line in enumerate(textwrap.wrap(text, chars)[: max(1, size // line_h - 1)]):
        cv2.putText(tile, line, (6, (i + 1) * line_h), cv2.FONT_HERSHEY_SIMPLEX, 0.5 * scale,
                    (255, 220, 220), 1, cv2.LINE_AA)  # fmt: skip
    return tile


def labelled(row: Sequence[Image], text: str, band: int) -> Image:
    """Tiles side by side under a band of ``band`` pixels holding ``text``."""
    body = np.hstack(list(row))
    head = np.full((band, body.shape[1], 3), PAPER, np.uint8)
    cv2.putText(head, text, (4, band - max(3, band // 4)), cv2.FONT_HERSHEY_SIMPLEX,
                band / 30, INK, 1, cv2.LINE_AA)  # fmt: skip
    return np.vstack([head, body])


def stack(rows: Sequence[Image], columns: int = 1, gap: int = 4) -> Image:
    """Images (equal widths) in ``columns`` columns, top to bottom then left to right."""
    if not rows:
        return np.full((16, 16, 3), PAPER, np.uint8)
    per = -(-len(rows) // columns)
    cols = []
    width = max(r.shape[1] for r in rows)
    for k in range(columns):
        part = list(rows[k * per : (k + 1) * per])
        padded = []
        for r in part:
            if r.shape[1] < width:
                r = np.hstack([r, np.full((r.shape[0], width - r.shape[1], 3), PAPER, np.uint8)])
            padded.append(r)
            padded.append(np.full((gap, width, 3), PAPER, np.uint8))
        if padded:
            cols.append(np.vstack(padded))
    height = max(c.shape[0] for c in cols)
    cols = [np.vstack([c, np.full((height - c.shape[0], width, 3), PAPER, np.uint8)]) for c in cols]
    spacer = np.full((height, gap * 3, 3), PAPER, np.uint8)
    out = [cols[0]]
    for c in cols[1:]:
        out += [spacer, c]
    return np.hstack(out)


def write_png(path: Path, image: Image) -> None:
    """Write an RGB image as PNG (creating the folder)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(path), cv2.cvtColor(image, cv2.COLOR_RGB2BGR)):
        raise OSError(f"could not write {path}")
