"""The texture in the fixed atlas: each texel from the photo that sees it best.

:func:`compose` follows these steps, one module each:

1. :mod:`.atlas`, :mod:`.raster` — the layout of the face's topology (the same for every face
   fitted on the generic head) at the density of the photos, and its texels as mesh points;
2. :mod:`.views` — per vertex and photo: seen (z-buffer), at what angle, inside the person's
   silhouette in that photo; ears never from the front photo;
3. :mod:`.skin` — on the neck, photos that show clothing there give nothing (the skin above
   continues below); on the hair layer's nape, photos that show the neck's skin there give
   nothing (the hair continues from the hair: the fill's graph is cut between the hair layer
   and the rest); inside the mouth a dark colour;
4. :mod:`.selection` — where the front photo's features and a profile's disagree, the photo
   seeing the surface more obliquely gives way (a per-vertex consistency test); per vertex
   the photo that textures it, the joins by a seam search;
5. :mod:`.blend` — the Burt–Adelson spline on the surface: detail per texel, the coarse bands
   per vertex, each band's photo masks blurred on the mesh to its reach (the widest bands
   gated by where a photo sees the person, not by a profile's feature guards);
6. :mod:`.fill` — what no photo sees well (under the chin, behind the ears, the crown, the
   neck's cap) continued smoothly from its surroundings (a screened Poisson problem on the
   mesh), and the texels between islands from the nearest island texel.

Speed (the stage of a 1350² fit): the layout ships with the package, the texel raster is one
Rust kernel, and what depends on the topology, the texture size or a photo's pixels alone is
cached (a re-texture after an edit of the keypoints finds the photos' silhouettes and bands)
and, in a fit, made before the stage: :func:`prepare` (the layout, the raster and its gutters,
the mesh graph, the photos' silhouettes) runs in a background thread from the alignment on,
beside the deformation, and the stage finds it made or waits for it (the caches are single
flight: nothing is made twice). The three photos run in threads from the start (their
silhouettes, when not made yet, beside the layout and, in
:func:`facers.texture.apply_texture`, the light estimate; each de-lit photo and its bands
beside the views' sampling), and the detail band, the topology and the gutters' padding on a
second core beside the steps that hold the GIL, with what the report's seam figure needs of
the photos (:func:`facers.texture.measure.join_sides`). The per-pixel and per-vertex loops
that numpy and scipy ran in several passes are Rust kernels giving the same bits: the band
masks' diffusion (:func:`facers.texture.fill.diffuse`), the values at the texels
(:meth:`facers.texture.raster.TexelRaster.interpolate`), the detail band
(:func:`facers.texture.blend.photo_bands`) and the texture image with its gutters
(``_finish``). On all 50 FRLL-50 fits (2026-12-24 23:30-23:52, each in a new process, paired
with the trunk before them, load average 12-13 on 2 cores; ``benches/bench_texture_stage.py``)
the stage's CPU went from a median 0.920 s (max 1.408 s) to 0.832 s (max 1.212 s), per subject
1.11x less, the texture bit for bit the same. The report's ``steps_seconds`` are wall times of
the steps as they run.
"""

from __future__ import annotations

import hashlib
import weakref
from collections.abc import Callable, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray
from scipy.sparse import csr_matrix

from .. import _core
from .._memo import Memo
from ..face import Face
from ..warp import warp_piecewise_affine
from .atlas import DENSITY, Atlas, atlas_for, texture_size
from .blend import PhotoBands, band_weight_levels, photo_bands
from .fill import screened_fill, smoother, vertex_graph, within_parts
from .measure import join_sides
from .raster import TexelRaster, texel_raster
from .selection import NONE, consistency, exposure_gains, select_views
from .skin import clothing, hair_layer, mouth_inside, nape_skin
from .views import VIEWS, ViewSamples, photo_silhouettes, view_samples

if TYPE_CHECKING:
    from ..fit.photos import Photo

__all__ = [
    "FILL_SMOOTHNESS",
    "TEXELS_PER_PIXEL",
    "Composed",
    "PhotoSource",
    "compose",
    "layout",
    "prepare",
]

#: A photo to texture from: the image, or a callable that makes it (a de-lit photo).
PhotoSource = NDArray[np.uint8] | Callable[[], NDArray[np.uint8]]

#: Texels per photo pixel (at the photos' scale, along the surface): the photos' detail at
#: 0.75 of their resolution, about 2 million texels for 1350² FRLL photos.
TEXELS_PER_PIXEL = 0.75
#: A vertex is textured with full confidence where a photo's weight reaches this; below, the
#: filled colour (:func:`facers.texture.fill.screened_fill`) mixes in.
FULL_CONFIDENCE = 0.3
#: The fill's smoothness (:func:`facers.texture.fill.screened_fill`): small, so the vertices
#: photos see keep their colours.
FILL_SMOOTHNESS = 0.05
#: The inside of the mouth as a fraction of the lips' colour.
MOUTH_SHADE = 0.35
#: Within this many rings of a join the spline cannot blend (:func:`_bare_join_confidence`)
#: the fill's confidence falls to 0 at the join.
BARE_JOIN_RINGS = 4


@dataclass(eq=False)
class Composed:
    """A composed texture and what it was made of (for measuring and looking at).

    Attributes
    ----------
    image : (H, W, 3) uint8
    atlas : Atlas
    raster : TexelRaster
    samples : ViewSamples
    label : (N,) int64
        The photo (index into :data:`facers.texture.views.VIEWS`) texturing each vertex, or
        :data:`facers.texture.selection.NONE`.
    allowed : (3, N) float64
        What each photo may give each vertex (after the skin test).
    vertex_colour : (N, 3) float64
        The coarse bands' blended colour, filled.
    confidence : (N,) float64
    photos : list of 3 (H, W, 3) uint8
        The photos textured from (the seam measure's plain join samples them, low-passed by
        :data:`facers.texture.measure.SEAM_SIGMA`).
    texels_per_pixel : float
        The texture's density against the photos'.
    seconds : dict
        Each step's time.
    seam_sides : Future, optional
        :func:`facers.texture.measure.join_sides` of this texture, made beside the stage's last
        steps (what the seam figure needs besides the texture itself).
    """

    image: NDArray[np.uint8]
    atlas: Atlas
    raster: TexelRaster
    samples: ViewSamples
    label: NDArray[np.int64]
    allowed: NDArray[np.float64]
    vertex_colour: NDArray[np.float64]
    confidence: NDArray[np.float64]
    photos: list[NDArray[np.uint8]] = field(default_factory=list)
    texels_per_pixel: float = 1.0
    seconds: dict[str, float] = field(default_factory=dict)
    seam_sides: Future[Any] | None = None


@dataclass(frozen=True, eq=False)
class _Topology:
    """What the steps need of the mesh's triangles alone (cached per topology)."""

    edges: NDArray[np.int64]
    adjacency: csr_matrix
    step: csr_matrix


_TOPOLOGY = Memo(4)


def _topology(triangles: NDArray[np.int64], n: int) -> _Topology:
    key = hashlib.blake2b(np.ascontiguousarray(triangles).data, digest_size=16).digest()
    key += n.to_bytes(8, "little")
    return _TOPOLOGY.get(key, lambda: _make_topology(triangles, n))


def _make_topology(triangles: NDArray[np.int64], n: int) -> _Topology:
    adjacency = vertex_graph(triangles, n)
    # each edge once, (i < j) in lexicographic order: the upper triangle of the adjacency
    # (its rows' columns are sorted), without sorting the triangles' edges again
    a = adjacency if adjacency.has_sorted_indices else adjacency.sorted_indices()
    rows = np.repeat(np.arange(n, dtype=np.int64), np.diff(a.indptr))
    cols = a.indices.astype(np.int64)
    upper = cols > rows
    edges = np.stack([rows[upper], cols[upper]], axis=1)
    return _Topology(edges, adjacency, smoother(adjacency))


def layout(mesh: Any, scale: float) -> tuple[Atlas, tuple[int, int], TexelRaster]:
    """The atlas of ``mesh``'s topology (a Face, a Head), the texture's (width, height) for
    photos of ``scale`` pixels per model unit (:data:`TEXELS_PER_PIXEL`) and its texel raster
    (all cached)."""
    atlas = atlas_for(mesh)
    size = texture_size(atlas, _quantized(scale * TEXELS_PER_PIXEL))
    return atlas, size, texel_raster(atlas, size)


def prepare(mesh: Any, scale: float, photos: Mapping[str, Photo]) -> None:
    """Make, and cache, what :func:`compose` will need of a face that is not fitted yet: what
    depends on its topology (``mesh``: the head being fitted), its photos' ``scale`` (pixels
    per model unit) and its normalized ``photos`` (by view) alone: the layout and its texel
    raster (:func:`layout`), the person's silhouettes in the photos
    (:func:`facers.texture.views.photo_silhouettes`), the mesh graph and the gutters'
    padding. The fit runs it in a background thread from its alignment on
    (:func:`facers.fit.texture.prepare_texture`); :func:`compose` then finds them cached, or
    waits for the thread making them (nothing is made twice; an error here is raised again
    where :func:`compose` makes the value itself)."""
    for photo in photos.values():
        _KNOWN[id(photo.image)] = photo
    _, _, raster = layout(mesh, scale)
    photo_silhouettes(None, photos)
    _topology(np.asarray(mesh.triangles, np.int64), len(mesh.vertices))
    raster.padding  # noqa: B018


def _detail_terms(
    weight: NDArray[np.float32], atlas: Atlas, raster: TexelRaster, bands: PhotoBands,
    pixels: NDArray[np.float64],
) -> tuple[NDArray[np.intp], NDArray[np.float32]] | None:  # fmt: skip
    """The photo's detail band times ``weight`` (K,) at the covered texels where the weight is
    not 0: (those texels, their (n, 3) terms), or None. A piecewise-affine warp of the band
    from the photo into the atlas (exact for an orthographic camera), of those texels'
    triangles only."""
    on = np.flatnonzero(weight > 1e-3)
    if not len(on):
        return None
    used = np.zeros(len(atlas.uv_triangles), bool)
    used[raster.triangle[on]] = True
    tris = np.flatnonzero(used)  # np.unique's, without the sort
    w, h = raster.size
    src = pixels[atlas.vertex]
    dst = np.asarray(atlas.uv, np.float64) * [w, h] - 0.5
    warped = warp_piecewise_affine(
        bands.detail, src, dst, atlas.uv_triangles[tris], (w, h), fill=128
    ).reshape(-1, 3)
    # np.take, not warped[...]: the same rows, about three times faster (rows of 3 bytes)
    d = np.take(warped, np.take(raster.flat, on), axis=0).astype(np.float32) - 128.0
    return on, weight[on, None] * d


def _details(
    weights: NDArray[np.float64], atlas: Atlas, raster: TexelRaster, bands: list[PhotoBands],
    samples: ViewSamples,
) -> list[tuple[NDArray[np.intp], NDArray[np.float32]] | None]:  # fmt: skip
    """Per photo, :func:`_detail_terms` with the photos' detail weights per vertex (3, N)."""
    texel = raster.interpolate(weights.T[atlas.vertex])
    return [
        _detail_terms(np.ascontiguousarray(texel[:, k]), atlas, raster, bands[k], samples.pixels[k])
        for k in range(len(VIEWS))
    ]


def compose(
    face: Face, photos: Mapping[str, PhotoSource] | None = None, *, clock: Any = None
) -> Composed:  # fmt: skip
    """The atlas texture of ``face`` (module docstring) from ``photos`` (default
    ``face.photos``; de-lit ones have the same geometry), by view: an image, or a callable
    making it (called in the photo's thread, beside the steps that need only the photos'
    silhouettes: :func:`facers.texture.delight.delit_photo`). ``clock``: a callable returning
    seconds, for the steps' times (default :func:`time.perf_counter`)."""
    import time

    now = time.perf_counter if clock is None else clock
    seconds: dict[str, float] = {}
    t0 = now()

    def lap(name: str) -> None:
        nonlocal t0
        t = now()
        seconds[name] = round(t - t0, 4)
        t0 = t

    src = face.photos if photos is None else photos
    n = face.n_vertices
    # per photo, in threads (OpenCV, numpy and the renderer release the GIL), from the start:
    # the person's silhouette, then the photo's bands (of the de-lit photo, made there too)
    # while the layout is made and the views are sampled; on a second core, beside the steps
    # that hold the GIL: what depends on the topology or the texture size alone (cached: a
    # new process's first texture only), and the detail band
    with (
        ThreadPoolExecutor(max_workers=len(VIEWS)) as photo_pool,
        ThreadPoolExecutor(max_workers=2) as pool,
    ):
        silhouettes, pending = _per_photo(face, src, photo_pool)
        topology = pool.submit(_topology, np.asarray(face.triangles, np.int64), n)
        atlas, size, raster = layout(face, face.projection.scale)
        padding = pool.submit(lambda: raster.padding)
        lap("atlas")
        sil = {v: f.result()[1] for v, f in silhouettes.items()}
        lap("photos")
        vs = view_samples(face, sil)
        lap("views")
        done = [p.result() for p in pending]
        bands = [b for b, _ in done]
        used = {v: img for v, (_, img) in zip(VIEWS, done, strict=True)}
        lap("photo_bands")
        # per photo and vertex: the blurs (detail σ first), for the coarse bands and the
        # selection
        blurs = np.stack([bands[k].at(vs.pixels[k]) for k in range(len(VIEWS))])  # (3, L, N, 3)
        lap("bands")
        dressed = clothing(face, vs, blurs[:, 0])
        allowed = np.array(vs.weight, np.float64)
        # where a photo may give the blend's widest bands (:data:`.blend.WIDE_STEPS`)
        wide = np.array(vs.weight if vs.wide is None else vs.wide, np.float64)
        inside = mouth_inside(face, vs)
        for a in (allowed, wide):
            a[dressed] = 0.0
            a[:, inside] = 0.0
        # the hair layer's nape: a profile showing the neck's skin there sees through hair that
        # is not there (the layer's sides), so gives nothing (:func:`.skin.nape_skin`)
        hair = hair_layer(face)
        if hair is not None:
            nape = nape_skin(face, vs, blurs[:, 0], hair)
            allowed[nape] = 0.0
            wide[nape] = 0.0
        # where the front photo's features and a profile's disagree, the photo seeing the
        # surface more obliquely gives them nothing (:func:`.selection.consistency`)
        gains = exposure_gains(allowed, blurs[:, 1])
        allowed *= consistency(allowed, blurs[:, 0] - blurs[:, 2], gains, vs.cos)
        topo = topology.result()
        picked = ViewSamples(
            vs.normals, vs.cos, vs.hidden, vs.inside, vs.pixels, allowed, wide, vs.rim
        )
        label = select_views(picked, blurs[:, 1], topo.edges)
        # what the report's seam figure needs of the photos (:func:`.measure.join_sides`),
        # beside the blend and the fill
        ref = [used[v] for v in VIEWS]
        sides = pool.submit(join_sides, face, label, atlas, vs.pixels, ref, size)
        lap("selection")
        # the detail band wherever a photo sees the vertex; the fill (below) held, squared, by
        # a vertex a photo sees only at a grazing angle or at the person's outline but little
        seen = np.clip(allowed.max(axis=0) / FULL_CONFIDENCE, 0.0, 1.0)
        seen[label == NONE] = 0.0
        levels_of = band_weight_levels(label, allowed, topo.step, wide)
        weights = [next(levels_of)]
        # the detail band (its masks diffused least) beside the coarse bands and the fill (the
        # warps and scipy's sparse products release the GIL)
        details = pool.submit(_details, weights[0] * seen, atlas, raster, bands, vs)
        weights += list(levels_of)
        coarse, confidence = _coarse(face, blurs, weights, label, seen, vs, inside)
        # a join the spline cannot blend (neither photo may texture the other's side) is
        # bridged by the fill
        confidence *= _bare_join_confidence(label, allowed, wide, topo.edges, topo.adjacency)
        lap("blend")
        # the hair continues from the hair (the back of the head's), not from the neck's skin
        graph = topo.adjacency if hair is None else within_parts(topo.adjacency, hair)
        colour = screened_fill(graph, coarse, confidence, FILL_SMOOTHNESS)
        lap("fill")
        image = raster.interpolate(colour[atlas.vertex])
        for term in details.result():
            if term is not None:
                # image[on] += terms, by np.take (faster than the fancy index's gather)
                on, terms = term
                got = np.take(image, on, axis=0)
                got += terms
                image[on] = got
        lap("texels")
        padding.result()
        out = _finish(raster, image)
        lap("gutters")
    ratio = size[0] / (atlas.width * face.projection.scale / DENSITY)
    return Composed(out, atlas, raster, vs, label, allowed, colour, confidence, ref, ratio, seconds,
                    sides)  # fmt: skip


def _coarse(
    face: Face, blurs: NDArray[np.float64], weights: list[NDArray[np.float64]],
    label: NDArray[np.int64], seen: NDArray[np.float64], vs: ViewSamples,
    inside: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:  # fmt: skip
    """The coarse bands' blend per vertex (N, 3) (the mouth's inside a shade of the lips) and
    the fill's confidence in it (N,)."""
    coarse = np.zeros((face.n_vertices, 3))
    levels = blurs.shape[1]
    for lv in range(levels):
        band = blurs[:, lv] - blurs[:, lv + 1] if lv + 1 < levels else blurs[:, lv]
        coarse += np.einsum("kn,knc->nc", weights[lv + 1], band)
    confidence = seen**2
    # ... and one near the person's outline in the photo texturing it (hair strands over the
    # backdrop: greyish; the rim of lighter hair the coarse bands carry inwards) hardly
    at = (np.clip(label, 0, None), np.arange(len(label)))
    own = vs.inside[at] if vs.rim is None else np.minimum(vs.inside[at], vs.rim[at])
    confidence *= own**2
    confidence[label == NONE] = 0.0
    if inside.any():
        lips = (label == 0) & _near_lips(face)
        shade = np.median(blurs[0, 1][lips], axis=0) if lips.any() else np.full(3, 60.0)
        coarse[inside] = MOUTH_SHADE * shade
        confidence[inside] = 1.0
    return coarse, confidence


def _bare_join_confidence(
    label: NDArray[np.int64], allowed: NDArray[np.float64], wide: NDArray[np.float64],
    edges: NDArray[np.int64], adjacency: csr_matrix,
) -> NDArray[np.float64]:  # fmt: skip
    """(N,) factors in [0, 1] for the fill's confidence near the bare joins: the mesh edges
    between vertices textured by different photos where neither photo may give the other's
    vertex anything, neither a band of its own (``allowed`` (3, N) 0 there) nor the widest
    bands (``wide`` 0), so no band of the spline can mix them and the join is a plain one.
    0 at such a join's vertices, ``(ring / BARE_JOIN_RINGS)²`` up to :data:`BARE_JOIN_RINGS`
    rings away, 1 beyond: the fill (:func:`.fill.screened_fill`) continues the colours from
    either side across it, as it does across what no photo sees. At the back of the head the
    profiles meet at a join like this where the fitted head has a ridge along its middle
    (each profile sees its own side only): FRLL 011's left|right join on fits of 2026-12-25
    02:07 (``/tmp/backhead/fits``) showed the two profiles' hair 10-15 grey levels apart, its
    seam ratio 0.59 against the no-jump floor's 0.45 (0.25 bridged)."""
    a, b = label[edges[:, 0]], label[edges[:, 1]]
    join = (a != b) & (a >= 0) & (b >= 0)
    i, j = edges[join, 0], edges[join, 1]
    gives = (allowed > 0) | (wide > 0)
    bare = ~gives[b[join], i] & ~gives[a[join], j]
    out = np.ones(len(label))
    if BARE_JOIN_RINGS <= 0 or not bare.any():
        return out
    near = np.zeros(len(label), bool)
    near[i[bare]] = True
    near[j[bare]] = True
    out[near] = 0.0
    for ring in range(1, BARE_JOIN_RINGS):
        grown = (adjacency @ near.astype(np.float64)) > 0
        new = grown & ~near
        out[new] = (ring / BARE_JOIN_RINGS) ** 2
        near |= grown
    return out


def _per_photo(
    face: Face, photos: Mapping[str, PhotoSource], pool: ThreadPoolExecutor
) -> tuple[dict[str, Future[tuple[Photo, Any]]], list[Future[tuple[PhotoBands, Any]]]]:
    """Per view, the pending :class:`~facers.fit.photos.Photo` of ``face``'s photo and the
    person's silhouette in it (:func:`photo_silhouettes`), and the pending
    :func:`facers.texture.blend.photo_bands` of ``photos``' (maybe de-lit, maybe made in the
    task) with that silhouette, each with the image it was made from; in ``pool``'s threads,
    both cached by the photos' contents (:meth:`facers.fit.photos.Photo.derived`: a
    re-texture after an edit finds them) but for the bands of a photo made in the task (a
    de-lit one: it depends on the fitted mesh, so an edit changes it; hashing its pixels to
    look for it would cost more than the cache saves)."""
    from ..fit.photos import Photo
    from . import blend

    def distance(view: str) -> tuple[Photo, NDArray[np.float32] | None]:
        original = _photo_of(face.photos[view])
        return original, photo_silhouettes(face, {view: original})[view]

    distances = {v: pool.submit(distance, v) for v in VIEWS}

    def bands(view: str) -> tuple[PhotoBands, Any]:
        given = photos[view]
        image = given() if callable(given) else given
        original, dist = distances[view].result()
        person = None if dist is None else np.asarray(dist > 0, bool)
        if callable(given) and image is not face.photos[view]:
            return photo_bands(image, person), image
        photo = original if image is face.photos[view] else Photo.of(image)

        def make(img: NDArray[np.uint8]) -> tuple[Any, ...]:
            b = photo_bands(img, person)
            return (b.detail, list(b.levels), b.first)

        key = f"texture.bands.{blend.DETAIL_SIGMA}.{blend.COARSE_BANDS}.{original.digest}"
        detail, levels, first = photo.derived(key, make)
        return PhotoBands(detail, levels, first), image

    return distances, [pool.submit(bands, v) for v in VIEWS]


#: The fit's normalized photos, by their image's id (:func:`prepare` puts them here): the
#: texture stage finds a face's :class:`~facers.fit.photos.Photo` (its content digest, the key
#: of what is cached of it) without copying and hashing its pixels again.
_KNOWN: weakref.WeakValueDictionary[int, Photo] = weakref.WeakValueDictionary()


def _photo_of(image: NDArray[np.uint8]) -> Photo:
    """The :class:`~facers.fit.photos.Photo` of ``image``: the one :func:`prepare` was given
    whose pixels are this very (read-only) array, or one made here."""
    from ..fit.photos import Photo

    known = _KNOWN.get(id(image))
    if known is not None and known.image is image:
        return known
    return Photo.of(image)


def _quantized(density: float) -> float:
    """``density`` rounded to 1/32 of an octave: faces of photos of about one size share the
    texture size, and so the cached texel raster."""
    return float(2.0 ** (round(32.0 * np.log2(max(density, 1e-6))) / 32.0))


def _finish(raster: TexelRaster, texel: NDArray[np.float32]) -> NDArray[np.uint8]:
    """The texture image: the covered texels, the gutters between islands filled from them
    (:meth:`facers.texture.raster.TexelRaster.padded`; rounded first: the same image, half
    the work; with gutters, ``facers._core.texel_image`` does both in one pass)."""
    pad = raster.padding
    if pad is not None:
        # the rounding and the gutters in one Rust pass: the same bytes
        w, h = raster.size
        values = np.ascontiguousarray(texel, np.float32)
        out: NDArray[np.uint8] = _core.texel_image(values, pad, h, w)
        return out
    colour: NDArray[np.uint8] = np.clip(np.round(texel), 0, 255).astype(np.uint8)
    return np.ascontiguousarray(raster.padded(colour))


def _near_lips(face: Face) -> NDArray[np.bool_]:
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    mid = 0.5 * (v[lm["lower_lip_mid"], 1] + v[lm["upper_lip_mid"], 1])
    x0, x1 = v[lm["mouth_corner_R"], 0], v[lm["mouth_corner_L"], 0]
    out: NDArray[np.bool_] = (np.abs(v[:, 1] - mid) < 0.04) & (v[:, 0] > x0) & (v[:, 0] < x1)
    return out
