"""Which photo textures each part of the face: per vertex a label (front, left, right, or none),
with the joins between labels placed where the neighbouring photos agree.

Each photo's weight at a vertex (:class:`facers.texture.views.ViewSamples`: visible, facing the
camera, inside the person's silhouette) says which photos *may* texture it. Where two may, the
join between them is a **seam search** (:func:`select_views`): a binary graph cut per pair of
neighbouring photos (front | left, front | right, left | right) over the vertices both may
texture, minimizing

    Σ_i D(label_i) + Σ_edges [label_i ≠ label_j] · (SEAM_BASE + SEAM_COLOUR · disagreement_ij)

where ``D`` prefers the photo that faces the surface more squarely (:data:`SEAM_ANGLE` per unit
of weight difference, the front photo's weight counting more: :data:`PREFERENCE`) and
``disagreement`` is how differently the two photos colour the edge's
vertices (mean absolute difference of their low-passed colours, each photo's overall exposure
matched first, in grey levels / 10). The cut runs where both photos show the same skin: not
across a feature that the fitted geometry places differently in the two (a second nose on the
cheek, a doubled jaw line). The max-flow is scipy's (:func:`scipy.sparse.csgraph.maximum_flow`,
integer capacities).

Before the search, :func:`consistency` lowers the weights where the front photo's features
and a profile's disagree at a vertex (band-pass colours far apart: a lip line, a lid, a
nostril that the fitted depth puts in different places in the two): the photo seeing the
surface more obliquely there gives way, in the label and in the blend's detail and feature
bands, so a feature is not shown twice. The seam cost above only keeps a join off such a
feature; a feature on either side of it, one from each photo, stayed.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import maximum_flow

from .views import VIEWS, ViewSamples

__all__ = [
    "CONSISTENT",
    "INCONSISTENT",
    "NONE",
    "OBLIQUE_SPAN",
    "PREFERENCE",
    "SEAM_ANGLE",
    "SEAM_BASE",
    "SEAM_COLOUR",
    "consistency",
    "exposure_gains",
    "select_views",
]

#: The label of a vertex no photo textures (filled from its surroundings).
NONE = -1
#: Weight below which a photo does not compete for a vertex.
MIN_WEIGHT = 0.05
#: The seam search's costs: per unit of weight difference against the better-facing photo, ...
SEAM_ANGLE = 4.0
#: ... per cut edge, and per cut edge and 10 grey levels of disagreement between the photos.
SEAM_BASE = 0.2
SEAM_COLOUR = 1.0
#: Each photo's weight is multiplied by this before the photos compete (the data term and the
#: first labels). With the photos' light divided out (:mod:`.delight`), a profile textures
#: a surface as well as the front photo where it faces it as squarely, and better beyond:
#: the front photo sees the cheek at a grazing angle and relit through a profile's camera it
#: is what the shading model extrapolates worst. The middle of the face stays the front's
#: (:func:`facers.texture.views.front_core`), and a profile gives nothing next to its
#: profile line (:func:`facers.texture.views.profile_weight`). Measured on 12 FRLL-50
#: subjects (the worst 3/4-view NCC and the profiles' worst PSNR de-lit: 082, 021, 096,
#: 068, 044, 061, 063, 003, 033, 001, 101, 069), de-lit, NCC at ±45° and PSNR front / left /
#: right: profiles at 0.8 (the baked texture's choice, where the front photo was the one to
#: trust) 0.463, 21.98 / 21.32 / 22.29 dB; 0.9: 0.459, 21.50 / 21.42 / 22.68; 1.0: 0.460,
#: 21.23 / 21.68 / 22.88; 1.15: 0.453, 21.04 / 21.82 / 22.99 (baked, 0.8: 0.292, 19.47 /
#: 21.66 / 22.20): each camera's PSNR at least the baked texture's.
PREFERENCE = (1.0, 1.15, 1.15)
#: A photo's weight fades from full at this many times the median disagreement between a
#: profile's features and the front photo's (:func:`consistency`) ... Measured on 12 FRLL-50
#: subjects (096, 005, 087, 017, 044, 061, 082, 027, 003, 021, 068, 101; with the widest
#: bands of :data:`facers.texture.blend.WIDE_STEPS`), 3/4-view NCC and PSNR front / left /
#: right against main (0.4809, 24.48 / 22.30 / 23.45 dB): the front photo always winning,
#: 1.0 / 2.0: 0.4915, 27.76 / 20.51 / 21.65 dB; 1.5 / 3.0: 0.4872, 26.51 / 21.17 / 22.20;
#: 2.0 / 4.0: 0.4802, 25.67 / 21.66 / 22.63 (a profile's cheek given to the front photo
#: loses up to 4.7 dB through that profile's camera); the more oblique photo giving way,
#: 1.5 / 3.0: 0.4816, 24.57 / 22.39 / 23.46 dB. All 50 (``benches/eval_novel_view.py``,
#: main's fits, 2026-12-25): NCC 0.6113 -> 0.6113, median 0.6196 -> 0.6213 (at main's
#: placement of each view, the texture alone: 0.6113 -> 0.6133, median 0.6214; 34 views up,
#: 12 down, at most by 0.007; the evaluation placed 029 R 150 px higher than main did, its
#: NCC 0.515 -> 0.301), PSNR 23.11 / 22.76 / 23.46 -> 23.21 / 22.83 / 23.50 dB.
CONSISTENT = 1.5
#: ... to none at this many.
INCONSISTENT = 3.0
#: Where two photos disagree the one seeing the surface more obliquely gives way, in full
#: where its cosine to the surface is this much below the other's over 2 (half each where
#: they are equal).
OBLIQUE_SPAN = 0.2
#: Capacities are these costs times this, rounded (maximum_flow takes integers).
_SCALE = 1000.0


def _mincut(
    cost0: NDArray[np.float64], cost1: NDArray[np.float64], edges: NDArray[np.int64],
    weights: NDArray[np.float64],
) -> NDArray[np.bool_]:  # fmt: skip
    """Binary labels (True = 1) minimizing Σ cost_label + Σ_cut-edges weights, by s-t min cut:
    source side = label 0."""
    n = len(cost0)
    s, t = n, n + 1
    # t-links: source → i with capacity cost1 (cut when i takes label 1), i → sink cost0
    rows = np.concatenate([np.full(n, s), np.arange(n), edges[:, 0], edges[:, 1]])
    cols = np.concatenate([np.arange(n), np.full(n, t), edges[:, 1], edges[:, 0]])
    cap = np.concatenate([cost1, cost0, weights, weights])
    cap = np.maximum(np.round(cap * _SCALE), 0).astype(np.int32)
    graph = coo_matrix((cap, (rows, cols)), shape=(n + 2, n + 2)).tocsr()
    graph.sum_duplicates()
    flow = maximum_flow(graph, s, t, method="dinic")
    residual = graph - flow.flow
    # the source side: vertices reachable from s in the residual graph
    residual.data[residual.data < 0] = 0
    residual.eliminate_zeros()
    seen = np.zeros(n + 2, bool)
    seen[s] = True
    frontier = np.array([s])
    indptr, indices = residual.indptr, residual.indices
    while len(frontier):
        nxt = np.concatenate([indices[indptr[f] : indptr[f + 1]] for f in frontier])
        nxt = np.unique(nxt[~seen[nxt]])
        seen[nxt] = True
        frontier = nxt
    out: NDArray[np.bool_] = ~seen[:n]
    return out


def exposure_gains(w: NDArray[np.float64], colours: NDArray[np.float64]) -> NDArray[np.float64]:
    """(3, 3) per photo, the gain per channel taking its colours (``colours`` (3, N, 3)) to the
    front photo's, from the vertices both see well (weights ``w`` (3, N) above 0.3; 1 where
    fewer than 20 do)."""
    gain = np.ones((3, 3))
    for k in (1, 2):
        both = (w[0] > 0.3) & (w[k] > 0.3)
        if both.sum() > 20:
            gain[k] = np.median(colours[0, both], axis=0) / np.maximum(
                np.median(colours[k, both], axis=0), 1.0
            )
    return gain


def consistency(
    allowed: NDArray[np.float64], features: NDArray[np.float64], gains: NDArray[np.float64],
    cos: NDArray[np.float64],
) -> NDArray[np.float64]:  # fmt: skip
    """(3, N) factors in [0, 1] for the photos' weights where the front photo's features and a
    profile's disagree at a vertex both may texture (a per-vertex consistency test): the photo
    that sees the surface more obliquely there gives way.

    ``features`` (3, N, 3): each photo's band-pass colour at each vertex (the scales of lips,
    lids and nostrils: :func:`facers.texture.compose.compose` takes the first blur less the
    third), ``gains`` (3, 3) their exposure (:func:`exposure_gains`), ``cos`` (3, N) the
    cosines between the surface and each photo's camera. The disagreement is the mean
    absolute difference of the gain-matched band-pass colours, in units of its own median
    over the vertices both photos may texture (each subject and profile its own scale: skin
    texture, noise, the light's residue); the factor falls from 1 at :data:`CONSISTENT` of
    it to 0 at :data:`INCONSISTENT`, for the photo whose camera faces the surface less
    squarely (:data:`OBLIQUE_SPAN`: both, in part, where they face it alike). A fitted
    depth a little wrong moves a feature along the surface by the error times the tangent of
    the angle to the camera: the more oblique photo puts it farther from where it lies, and
    where the two disagree a feature lands twice (a second lip line or lid from 45°). The
    front photo takes the lowest factor over the profiles."""
    out = np.ones_like(allowed)
    matched = features * gains[:, None, :]
    for k in range(1, allowed.shape[0]):
        both = (allowed[0] > 0) & (allowed[k] > 0)
        if both.sum() < 20:
            continue
        diff = np.abs(matched[0] - matched[k]).mean(axis=1)
        scale = max(float(np.median(diff[both])), 1e-6)
        x = np.clip((diff / scale - CONSISTENT) / (INCONSISTENT - CONSISTENT), 0.0, 1.0)
        x[~both] = 0.0
        # how much more obliquely the profile sees the surface than the front photo, 0..1
        oblique = np.clip(0.5 + (cos[0] - cos[k]) / OBLIQUE_SPAN, 0.0, 1.0)
        out[k] = 1.0 - x * oblique
        out[0] = np.minimum(out[0], 1.0 - x * (1.0 - oblique))
    return out


def select_views(
    vs: ViewSamples, colours: NDArray[np.float64], edges: NDArray[np.int64]
) -> NDArray[np.int64]:
    """(N,) the photo index (into :data:`VIEWS`) that textures each vertex, or :data:`NONE`.

    Parameters
    ----------
    vs : ViewSamples
    colours : (3, N, 3) float
        Each photo's low-passed colour at each vertex.
    edges : (E, 2) int
        The mesh's vertex edges (each once).
    """
    w = vs.weight
    score = w * np.array(PREFERENCE, np.float64)[:, None]
    label = np.where(w.max(axis=0) >= MIN_WEIGHT, np.argmax(score, axis=0), NONE)
    # exposure: each photo's colours scaled to the front's where both see the skin well
    gain = exposure_gains(w, colours)
    matched = colours * gain[:, None, :]
    for a, b in ((0, 1), (0, 2), (1, 2)):
        cand = (w[a] >= MIN_WEIGHT) & (w[b] >= MIN_WEIGHT) & np.isin(label, (a, b))
        if cand.sum() < 3:
            continue
        idx = np.flatnonzero(cand)
        local = np.full(len(label), -1)
        local[idx] = np.arange(len(idx))
        e = edges[cand[edges[:, 0]] & cand[edges[:, 1]]]
        le = local[e]
        diff = np.abs(matched[a] - matched[b]).mean(axis=1)  # (N,)
        ew = SEAM_BASE + SEAM_COLOUR * 0.5 * (diff[e[:, 0]] + diff[e[:, 1]]) / 10.0
        d = score[a, idx] - score[b, idx]
        cost_a = SEAM_ANGLE * np.maximum(-d, 0.0)  # label a where b faces more squarely
        cost_b = SEAM_ANGLE * np.maximum(d, 0.0)
        # vertices at the candidates' border keep their label: a large cost for the other
        border = np.zeros(len(idx), bool)
        outer = cand[edges[:, 0]] ^ cand[edges[:, 1]]
        for col in (0, 1):
            v = edges[outer, col]
            border[local[v[cand[v]]]] = True
        big = 1e3
        cost_a[border & (label[idx] == b)] = big
        cost_b[border & (label[idx] == a)] = big
        take_b = _mincut(cost_a, cost_b, le, ew)
        label[idx] = np.where(take_b, b, a)
    return label


def label_names(label: NDArray[np.int64]) -> NDArray[np.str_]:
    """The labels as view names ("" for :data:`NONE`)."""
    names = np.array([*VIEWS, ""])
    out: NDArray[np.str_] = names[np.where(label < 0, len(VIEWS), label)]
    return out
