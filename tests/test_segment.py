"""The photos' segmentation (issue 17, items 1-2): what is backdrop stays backdrop (a halo of
light on the backdrop around the subject), what is subject stays subject (a bald head's bright
crown, a white T-shirt's folds)."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from facers.fit.photos import NoFaceError, judge_backdrop, segment_foreground
from numpy.typing import NDArray

SIZE = 600
SKIN = (175, 135, 115)
SHIRT = (242, 242, 244)


def subject_shape() -> NDArray[np.uint8]:
    """A head, neck and shoulders (a white T-shirt over the bottom edge), 0/1."""
    m = np.zeros((SIZE, SIZE), np.uint8)
    cv2.ellipse(m, (300, 230), (105, 135), 0, 0, 360, 1, -1)  # head
    cv2.rectangle(m, (245, 300), (355, 470), 1, -1)  # neck
    cv2.ellipse(m, (300, 600), (290, 150), 0, 180, 360, 1, -1)  # shoulders
    return m


def studio_photo(
    *, halo: float = 24.0, crown: bool = False, fold: bool = False
) -> NDArray[np.uint8]:
    """A light grey backdrop falling off towards the corners and lit ``halo`` grey levels more
    near the subject (a soft glow fading over ~50 px, as beside the necks of FRLL-50 021 and
    022); the subject: skin, and a white T-shirt over the bottom edge; a bald crown's highlight
    nearly the backdrop's colour; a grey fold of the T-shirt reaching the bottom edge."""
    m = subject_shape()
    yy, xx = np.mgrid[0:SIZE, 0:SIZE]
    r2 = ((xx - 300) / SIZE) ** 2 + ((yy - 250) / SIZE) ** 2
    bg = 205.0 * (1.0 - 0.3 * r2)
    dist = cv2.distanceTransform(1 - m, cv2.DIST_L2, 5)
    bg = bg + halo * np.exp(-((dist / 45.0) ** 2))
    img = np.repeat(bg[..., None], 3, axis=2)
    head = m.astype(bool) & (yy < 470)
    img[head] = SKIN
    img[m.astype(bool) & (yy >= 470)] = SHIRT
    if crown:  # a specular highlight on the crown, touching the outline
        hl = (((xx - 300) / 60.0) ** 2 + ((yy - 100) / 30.0) ** 2) < 1
        img[hl & head] = (236, 234, 232)
    if fold:  # a shaded fold of the T-shirt, backdrop grey, from the bottom edge up
        f = (np.abs(xx - 150 - 0.3 * (600 - yy)) < 12) & (yy > 520)
        img[f] = (200, 200, 200)
    rng = np.random.default_rng(1)
    img = img + rng.normal(0.0, 1.5, img.shape)
    return np.asarray(np.clip(img, 0, 255).round(), np.uint8)


def test_halo_on_the_backdrop_stays_backdrop() -> None:
    """The backdrop is up to 24 grey levels lighter beside the subject than the border's surface
    predicts: the mask is the subject's, not the glow's (the old segmentation took the glow
    beside the neck for subject, and FRLL-50 021's head came out 1.27x too wide)."""
    photo = studio_photo()
    backdrop = judge_backdrop(photo)
    assert backdrop.plain, backdrop.describe()
    mask = segment_foreground(photo)
    true = subject_shape().astype(bool)
    # beside the neck, 10-60 px out: backdrop
    assert not mask[380, 185:235].any() and not mask[380, 365:415].any()
    extra = mask & ~cv2.dilate(true.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    missing = true & ~mask
    assert extra.sum() < 0.005 * true.sum(), extra.sum()
    assert missing.sum() < 0.01 * true.sum(), missing.sum()


def test_bright_crown_and_shirt_fold_stay_subject() -> None:
    """A bald head's highlight touching the outline at the top, on a backdrop lit beside the
    head, stays in; a backdrop-grey fold of the T-shirt reaching the bottom edge is filled."""
    photo = studio_photo(halo=12.0, crown=True, fold=True)
    mask = segment_foreground(photo)
    assert mask[100, 270:330].all()  # the highlight
    assert mask[98:104, 300].all()
    top = int(np.flatnonzero(mask[:, 300])[0])
    assert abs(top - 95) <= 3, top  # the crown's outline (row 95)
    assert mask[560:, 140:220].all()  # the fold, and the T-shirt around it
    assert not mask[200, 150:190].any()  # the backdrop beside the head


def test_plain_backdrop_still_judged_on_the_border() -> None:
    """The halo is not a reason to refuse; a busy backdrop still is (the clear NoFaceError)."""
    assert judge_backdrop(studio_photo(halo=24.0)).plain
    rng = np.random.default_rng(0)
    busy = studio_photo()
    noise = rng.integers(0, 256, busy.shape, dtype=np.uint8)
    ring = np.ones((SIZE, SIZE), bool)
    ring[40:-40, 40:-40] = False
    busy[ring] = noise[ring]
    with pytest.raises(NoFaceError, match="background does not look plain"):
        segment_foreground(busy)
