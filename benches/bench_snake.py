"""Snakes: facers against ``skimage.segmentation.active_contour`` on the same contour.

A 512 × 512 uint8 image of an ellipse (semi-axes 150 and 100 px, grey 60 / 190, blurred with
σ = 3 px, Gaussian noise σ = 4 grey levels); closed snakes of 100, 200 and 400 points start on an
ellipse 8 px outside (and 8 px inside) the true one. Both sides are timed from the uint8 image
to the fitted points:

- facers: ``fit_snake(image, init, closed=True)`` with its defaults (the force field is built
  inside, on the snake's bounding box grown by 32 px);
- scikit-image: ``active_contour(gaussian(image, 3), init)`` with its defaults
  (``alpha=0.01, beta=0.1, gamma=0.01``, ``w_edge=1``; the pre-smoothing of its documentation
  example is timed with it), which gave skimage its best fit of the settings tried (its
  documentation's ``beta=10, gamma=0.001`` stops 0.4–97 px off here).

Fit quality is the mean distance (pixels) from the fitted points to the true ellipse. The target
(issue 4): an equal or better fit at ≥ 20× skimage's speed.

Run: ``python benches/bench_snake.py``.
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np
from _harness import median_seconds, report
from facers.snake import ForceField, fit_snake
from numpy.typing import NDArray
from scipy.spatial import cKDTree
from skimage.filters import gaussian
from skimage.segmentation import active_contour

SIZE = 512
CX, CY, A, B = 256.0, 256.0, 150.0, 100.0


def fixture() -> NDArray[np.uint8]:
    rows, cols = np.mgrid[0:SIZE, 0:SIZE]
    inside = ((cols - CX) / A) ** 2 + ((rows - CY) / B) ** 2 <= 1.0
    img = np.where(inside, 190.0, 60.0).astype(np.float32)
    img = np.asarray(cv2.GaussianBlur(img, (0, 0), 3.0), np.float32)
    img += np.random.default_rng(0).normal(0.0, 4.0, img.shape).astype(np.float32)
    out: NDArray[np.uint8] = np.clip(img, 0, 255).round().astype(np.uint8)
    return out


def ellipse(a: float, b: float, n: int) -> NDArray[np.float64]:
    t = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    return np.stack([CX + a * np.cos(t), CY + b * np.sin(t)], 1)


def main() -> None:
    img = fixture()
    truth = cKDTree(ellipse(A, B, 20000))

    def error(points: NDArray[Any]) -> float:
        return float(truth.query(points)[0].mean())

    def peer(init: NDArray[np.float64]) -> NDArray[np.float64]:
        rc = active_contour(gaussian(img, 3), init[:, ::-1])  # skimage works in (row, col)
        out: NDArray[np.float64] = np.asarray(rc)[:, ::-1]
        return out

    ratios = []
    for offset in (8.0, -8.0):
        for n in (100, 200, 400):
            init = ellipse(A + offset, B + offset, n)
            fit = fit_snake(img, init, closed=True)
            theirs = peer(init)
            t_ours = median_seconds(lambda init=init: fit_snake(img, init, closed=True))
            t_peer = median_seconds(lambda init=init: peer(init), repeat=5, warmup=1)
            case = f"ellipse {n} pts, start {offset:+.0f} px"
            ratios.append(report(case, t_ours, "skimage", t_peer, target=">= 20x"))
            print(
                f"    mean distance to the true ellipse: facers {error(fit.points):.3f} px "
                f"({fit.iterations} steps, converged {fit.converged}) | skimage "
                f"{error(theirs):.3f} px | start {error(init):.2f} px",
                flush=True,
            )
    # Where the time goes: the force field (on the snake's region) and the fit alone.
    init = ellipse(A + 8.0, B + 8.0, 400)
    roi = (62, 112, 451, 401)
    force = ForceField.from_image(img, roi=roi)
    t_force = median_seconds(lambda: ForceField.from_image(img, roi=roi))
    t_fit = median_seconds(lambda: fit_snake(force, init, closed=True))
    print(
        f"split (400 pts): force field {t_force * 1e3:.2f} ms on {force.shape[1]} x "
        f"{force.shape[0]} px, fit {t_fit * 1e3:.2f} ms",
        flush=True,
    )
    print(f"smallest speed-up: {min(ratios):.1f}x", flush=True)


if __name__ == "__main__":
    main()
