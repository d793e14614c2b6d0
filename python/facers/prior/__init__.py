"""A statistical shape prior for the customization (issue 18): ICT Face Model Light's identity
modes on the generic head, and their MAP fit to the fit's constraints.

>>> from facers.prior import ShapePrior
>>> prior = ShapePrior.load()                       # the packaged basis: K modes on N vertices
>>> person = prior.shape(w)                          # generic + Σ wᵢ·Bᵢ, w ~ N(0, 1)
>>> with_mean = ShapePrior.load(mean="ict")          # mode 0: ICT's mean person − generic
>>> fit = prior.fit(head, constraints, reference=v1)  # pose, eq. 1's scales and w, MAP

The basis derives from the ICT Face Model Light (ICT-FaceKit, Copyright (c) 2020 USC Institute
for Creative Technologies, MIT License; ``facers/data/ICT-FaceKit-LICENSE.txt``). ``python -m
facers.prior build`` regenerates it from the source data (:mod:`facers.prior.build`).
"""

from __future__ import annotations

from .model import HUBER, ITERATIONS, NOISE_PX, PriorFit, ShapePrior

__all__ = ["HUBER", "ITERATIONS", "NOISE_PX", "PriorFit", "ShapePrior"]
