"""De-lighting (beyond the paper), and the photos' cameras and lights.

Shading (beyond the paper)
--------------------------
A photo shows albedo times shading, and the shading depends on where the light is. When the
light stays with the person (or is soft and even), every photo shades a surface point alike
and the mosaic of the photos as they are ("baked") is consistent. When a key light moves with
the camera (a flash on the camera; the synthetic subjects' studio light,
:data:`facers.synthetic.STUDIO_LIGHT`), each photo shades the face its own way and no single
baked texture matches all three: rendered from the front, the cheeks (textured from a side
photo, which lights them head-on) are too bright; from the side, the nose and chin (from the
front photo) are too dark.

So :func:`apply_texture` can **de-light**. :func:`estimate_lights` fits **one light in the
camera frame for the three photos** (a person photographed turning in front of one studio
camera and its lights, as FRLL's are: the backdrop is the same in every photo, and each photo
lights the part of the face that faces its camera), each photo with its own exposure gain:
the light's direction and shape from the front photo, ``grey ≈ ambient + c·n`` by least
squares at the face region's vertices it sees (their camera-frame normals; an albedo constant
over the face), each profile's gain from the vertices both it and the front see (the albedo
cancels), as a :class:`PhotoLight` per photo. :func:`shading_image` renders a light's shading
over the fitted mesh through the photo's camera (extended smoothly beyond the mesh);
:func:`delit_photos` divides it out and multiplies a reference shading in (the front light's
median over the face), clamped to :data:`SHADING_RANGE`; the texture is then built from
those. It is then close to an albedo times one ambient light: ``facers.render`` lights it with
its own light without shading it twice, and :func:`photo_light` gives the light under which
it looks as in a given photo (stored in ``face.report["texture"]["shading"]["lights"]``, so it
survives ``save``/``load``); a view no photo shows (a three-quarter view, with the studio's
camera turned) is lit as the nearer profile is.

By default (``delight=None``) it de-lights when that makes the photos agree:
:func:`shading_errors` compares, at the face region's vertices two photos see, the colour in
one photo with the colour in the photo that textures it, as is and with the two lights'
shading exchanged (medians), and de-lighting must cut that error by :data:`DELIGHT_GAIN`.

Measured (2026-12-24, 12 FRLL-50 subjects, the worst 3/4-view NCC and the profiles' worst
PSNR de-lit): each photo fitted its own light until then, and a profile, which sees its cheek
almost head-on, could not tell ambient from diffuse (003: its light from behind the head, the
front of the face relit through its camera 47 grey levels too bright): de-lit that way the
3/4-view NCC rose 0.29 → 0.39 and the left camera's PSNR fell 1.1 dB. With one light, NCC
0.45 and PSNR through every camera at least the baked texture's (with the profiles'
selection preference, :data:`facers.texture.selection.PREFERENCE`). On all 50
(``benches/eval_novel_view.py``, 2026-12-24): NCC at ±45° 0.465 → 0.585 (median 0.49 →
0.61; worst 096 0.16, 082 0.18: dark skin, whose sheen at the camera a Lambert light does
not hold), PSNR front / left / right 19.26 / 22.49 / 21.96 → 21.31 / 22.56 / 23.18 dB. A
render lit this way shows the fitted mesh's own relief: where the fitted lips are wider
than the person's, a second lip line on the far cheek from below (067 R, 068 R). The
error the choice compares falls by 17–43 % de-lit on FRLL-50 (chosen), 81–90 % on
synthetic subjects at 512², and rises by 61–316 % where the synthetic light is fixed to
the person (kept baked).

Sheen (``apply_texture(sheen=True)``, the default). Dark skin shows a sheen towards the camera
that ambient plus Lambert cannot hold: in the photos, and in the three-quarter photos, the skin
facing the camera is brighter than the diffuse light says (FRLL 096, 082: +20–30 grey levels
where the fitted normal meets the half vector, against a render that stays flat or darkens
there, since each photo's sheen is baked where that photo's camera faced the skin and the band
between is left without). With ``sheen`` the light gets a Blinn–Phong lobe,
``specular · max(0, n·h)^shininess`` in the shading (:class:`PhotoLight`,
``facers.Light(tinted=True)``), fitted in the three photos at once on what the diffuse light
leaves (:func:`_fit_highlight`), then the diffuse light again with it taken out; the photos are
de-lit with it and :func:`photo_light` puts it back where any camera faces the skin. On
synthetic subjects with a sheen it is found (seed 3: 26.5–27.8 grey levels for 30.6, the
exponent exact) and lifts the ±45° NCC 0.94 / 0.92 → 0.97 / 0.96. On all 50 of FRLL-50
(2026-12-24, ``benches/eval_novel_view.py --texture-option sheen=True`` over the fits of the
04:25 run): NCC 0.585 → 0.594 (median 0.608; 096 0.16 / 0.16 → 0.39 / 0.30, 021 0.30 → 0.46, 40
views better, 11 worse, 020 R 0.38 → 0.19 where the alignment moves), but PSNR front / left /
right 21.31 / 22.56 / 23.18 → 21.29 / 22.48 / 23.14 dB: the cross-view colour error
(:func:`shading_errors`) rises with the sheen on most subjects (the photos agree less with one
lobe than the three-quarter photos suggest; 082 fits none), hence it was off by default then.

Measured again on main 67a9b74's fits (2026-12-24 evening, ``benches/eval_novel_view.py
../shared/faces/frll50 --fits /tmp/s10/fits --jobs 1 --check-eyes --texture-option
sheen=True``): NCC 0.595 → 0.603 (median 0.610 → 0.614; 096 0.17 / 0.29 → 0.42 / 0.41, 021
0.34 / 0.37 → 0.45 / 0.42, 070 +0.03, 025 +0.02 / +0.02; 8 views better by more than 0.02, 1
worse, 020 L −0.03; 18 subjects fit no sheen and are unchanged), IoU unchanged (0.903), PSNR
front / left / right 23.08 / 22.77 / 23.45 → 23.08 / 22.68 / 23.40 dB. Without the second
diffuse fit (the sheen fitted on what the plain light leaves, the light kept) NCC 0.603 (median
0.615) and 23.11 / 22.69 / 23.41 dB. The profiles' PSNR is lost on the front photo's middle
of the face seen from the side (096, 025: the nose's side, textured from the front photo,
which sees it at a grazing angle, and lit by the profile's lobe, which faces it): a Blinn–Phong
lobe about the light's half vector holds the sheen the three-quarter photos show, not the one
the profiles show on the front photo's region (the split of the NCC by region,
``benches/ncc_regions.py``: the face region holds 71 % of the NCC's pixels and most of its loss).

On by default since 2026-12-24 21:45 (over the fits of main 4875fb2, ``benches/eval_novel_view.py
../shared/faces/frll50 --fits /tmp/s11/fits --jobs 1 --check-eyes --texture-option
sheen=True``): NCC 0.600 → 0.608 (median 0.622 → 0.622; 096 0.16 / 0.30 → 0.43 / 0.42, 021
0.39 / 0.38 → 0.47 / 0.43, 070 L +0.04, 126 L +0.03, 037 R +0.03; 8 views better by more than
0.02, 1 worse, 020 L 0.54 → 0.52: a brighter band on the jaw than the photo shows; 47
unchanged), IoU unchanged (0.907), PSNR front / left / right 23.04 / 22.80 / 23.48 → 23.04 /
22.71 / 23.43 dB (left: 096 −0.62, 070 −0.57, 025 −0.38, as above). Without the second diffuse
fit: NCC 0.608 (median 0.628), 23.06 / 22.72 / 23.43 dB, but synthetic seed 3's exponent 32
for 16. The sheen's CPU in the shading plan and the de-lit photos (median of 6 subjects,
``time.process_time``): +0.139 s before, when each highlight fit computed the lobe at every
vertex of the three views for every exponent, took its trim by a sort and its sums by BLAS dot
products (which woke OpenBLAS's threads: 10–50 ms a fit on a loaded machine), +0.023 s now
(+0.004 s of it the highlight fits).
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from dataclasses import dataclass
from typing import Any

import cv2
import numpy as np
from numpy.typing import NDArray

from .. import _core
from .._memo import Memo
from .._validate import as_float_array, as_image
from ..errors import InputError
from ..export import vertex_normals
from ..face import Face
from ..fit.mesh import component
from ..fit.mesh import skin as _skin
from ..render import Camera, Light, depth_map, render
from .fill import diffuse, fill_from_valid

__all__ = [
    "DELIGHT_GAIN",
    "PhotoLight",
    "apply_gain",
    "delit_photo",
    "delit_photos",
    "estimate_lights",
    "face_vertices",
    "photo_camera",
    "photo_light",
    "shading_choice",
    "shading_errors",
    "shading_image",
    "shading_plan",
]

#: Depth (model units) behind the nearest surface at which a vertex counts as hidden (the light
#: estimate's and the mosaic's test).
HIDDEN_TOL = 0.03

#: Face-region vertices facing a photo's camera (their unit normal's component towards it above
#: this) and hidden by no other part give that photo's light estimate.
LIGHT_MIN_FACING = 0.2
#: The light fit is refitted this many times on the :data:`LIGHT_KEEP` fraction of vertices
#: it fits best (brows, lips, eyes and stray hair have other albedos). Synthetic seeds 3, 5, 7
#: at 512², worst view de-lit: 25.6–28.3 dB with one plain fit, 28.6–31.0 with these; keeping
#: half: 28.3–30.8.
LIGHT_TRIM_ROUNDS = 2
LIGHT_KEEP = 0.75
#: Fewest such vertices for an estimate; with fewer the texture keeps the photos' shading.
LIGHT_MIN_VERTICES = 50
#: The highlight's exponents tried (:func:`estimate_lights`): the one whose fit leaves the
#: smallest trimmed residual over the three photos wins.
HIGHLIGHT_EXPONENTS = (8, 16, 32)
#: ``delight=None`` de-lights when that cuts the colour error between views
#: (:func:`shading_errors`) by at least this fraction: FRLL-50 17–43 % (26 subjects measured),
#: synthetic subjects at 512² with the studio's light 81–90 %, with a light fixed to the
#: person −61 to −316 %. Below ~400² the vertices' colours are too coarse to tell.
DELIGHT_GAIN = 0.1
#: Gaussian blur of the shading images, in image heights (0: none). The renders that reproduce
#: the photos shade per pixel without blur, so any blur shows as error: synthetic seed 3,
#: worst view 25.2 dB with 0.01, 25.7 without.
SHADING_BLUR = 0.0
#: The shading images are clamped to this range of the reference shading (where the fitted
#: normals are wrong, in the eye sockets or at the silhouette, a small shading would inflate
#: the photo).
SHADING_RANGE = (0.6, 1.6)
#: In a profile's shading image the ears are shaded as one flat surface facing the camera (unit
#: normal (0, 0, −1) in its frame: the ear's plane lies along the side of the head, and the
#: profile sees it head-on and lit), not by the fitted ear's normals: the ear's relief is the
#: generic ear's, not registered to the person's, and its rim and folds, at grazing angles to
#: the camera, divided the photo by the ambient light alone (the person's lit ear, or the hair
#: and skin beside it, up to twice as bright as de-lit); its outer face, turned forward, kept
#: too much of the profile's light. Rendered at ±45° the ears were 13 grey levels brighter
#: than the photos (``benches/ncc_regions.py``; FRLL-50 on the fits of main 8c624a8), −0.1
#: shaded flat; ±45° NCC 0.608 → 0.616 (median 0.622 → 0.627; 32 views better by more than
#: 0.01, 3 worse, 037 R −0.045), PSNR unchanged (23.04 / 22.71 / 23.43 dB). On a
#: synthetic subject, whose ear is the generic ear and its relief true, it costs: seed 3 with a
#: sheen, ±45° NCC 0.967 / 0.960 → 0.956 / 0.920.
EAR_FLAT = True
#: The shading images are rendered at this fraction of the photos' size and resized (they are
#: smooth: the mesh's interpolated normals; 16 times fewer pixels to render and fill).
SHADING_SCALE = 0.25
#: The shading images take, where the fitted surface folds and the photo does not show the
#: fold's shading (:func:`shading_normals`), the normals of the surface around instead of its
#: own: the mean normal over this many steps of a diffusion on the mesh (about 3 rings). A
#: fold's faces turn away from the light that the person's skin there faces, and dividing
#: the photo by their shading brightened it by up to 1 / :data:`SHADING_RANGE`'s 0.6: bright
#: patches at the mouth corners and under the nose (FRLL 014), shown wherever another light or
#: camera meets the fold.
FOLD_STEPS = 8
#: A vertex the light shades darker than the mean normal around it by the first of these
#: (a fraction) starts to count as folded, in full from the second.
FOLD_DARKER = (0.05, 0.15)
#: The photo's grey is compared at this blur (a fraction of its height: about 3 px at 1350²).
FOLD_PHOTO_SIGMA = 0.002


@dataclass(frozen=True)
class PhotoLight:
    """A photo's light as estimated from the fitted face: at a surface point with unit normal
    ``n`` (the photo's camera frame, :func:`photo_camera`) the photo shows
    ``albedo · (ambient + diffuse · max(0, n·direction))``, in grey levels for an albedo of 1.

    Attributes
    ----------
    direction : (3,) tuple of float
        Towards the light, unit, in the photo's camera frame (x right, y down, z forward).
    ambient, diffuse : float
        Grey levels.
    specular : float
        The sheen, grey levels for an albedo of 1 where the normal is the half vector ``h``
        between the light and the camera: the shading is
        ``ambient + diffuse · max(0, n·l) + specular · max(0, n·h)^shininess`` (a tinted
        highlight, as :class:`facers.Light` renders it with ``tinted=True``).
    shininess : int
    """

    direction: tuple[float, float, float]
    ambient: float
    diffuse: float
    specular: float = 0.0
    shininess: int = HIGHLIGHT_EXPONENTS[0]

    def shade(self, normals: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """The shading (grey levels for an albedo of 1) at camera-frame unit normals (n, 3),
        the sheen included."""
        cos = np.asarray(normals, np.float64) @ np.asarray(self.direction, np.float64)
        out: NDArray[np.float64] = self.ambient + self.diffuse * np.maximum(cos, 0.0)
        return out + self.highlight(normals)

    def lobe(self, normals: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """``max(0, n·h)^shininess`` at camera-frame unit normals (n, 3)."""
        h = np.asarray(self.direction, np.float64) - np.array([0.0, 0.0, 1.0])
        h /= max(float(np.linalg.norm(h)), 1e-12)
        out: NDArray[np.float64] = np.maximum(np.asarray(normals, np.float64) @ h, 0.0)
        return out**self.shininess

    def highlight(self, normals: NDArray[np.floating[Any]]) -> NDArray[np.float64]:
        """The sheen's part of :meth:`shade` at camera-frame unit normals (n, 3)."""
        if self.specular == 0:
            return np.zeros(len(normals))
        out: NDArray[np.float64] = self.specular * self.lobe(normals)
        return out


def _vertex_colours(face: Face, view: str) -> NDArray[np.float64]:
    """(N, 3) the photo ``view``'s colour at each vertex's projection (nearest pixel; blurring
    the photo first, by 0.5–1 % of its height, made the light fits worse)."""
    cam = photo_camera(face, view)
    photo = face.photos[view]
    xy = cam.project(face.vertices)
    c = np.clip(np.round(xy[:, 0]), 0, photo.shape[1] - 1).astype(np.int64)
    r = np.clip(np.round(xy[:, 1]), 0, photo.shape[0] - 1).astype(np.int64)
    out: NDArray[np.float64] = photo[r, c].astype(np.float64)
    return out


@dataclass
class _Views:
    """Per-vertex data of the three photos that the light estimate and :func:`shading_errors`
    share: model-frame normals, and per view the camera-frame normals, which vertices the
    photo sees (facing it by :data:`LIGHT_MIN_FACING` and not hidden, :func:`_hidden_from`)
    and their colours there (:func:`_vertex_colours`)."""

    normals: NDArray[np.float32]
    n_cam: dict[str, NDArray[np.float64]]
    hidden: dict[str, NDArray[np.bool_]]
    seen: dict[str, NDArray[np.bool_]]
    colours: dict[str, NDArray[np.float64]]

    @classmethod
    def of(cls, face: Face) -> _Views:
        normals = mesh_normals(face)
        views = ("front", "left", "right")
        n_cam = {v: normals @ photo_camera(face, v).rotation.T for v in views}
        hidden = {v: hidden_from_photo(face, v, normals) for v in views}
        seen = {v: (n_cam[v][:, 2] < -LIGHT_MIN_FACING) & ~hidden[v] for v in views}
        colours = {v: _vertex_colours(face, v) for v in views}
        return cls(normals, n_cam, hidden, seen, colours)


def estimate_lights(
    face: Face, views: _Views | None = None, *, sheen: bool = False
) -> dict[str, PhotoLight] | None:
    """Each photo's light (:class:`PhotoLight`): **one light in the camera frame, shared by the
    three photos**, each with its own exposure gain (module docstring), or None when a photo
    sees fewer than :data:`LIGHT_MIN_VERTICES` of the face region's vertices.

    The light's direction and shape (ambient against diffuse) come from the front photo, whose
    face region spans the normals widely: a least-squares fit of its grey levels at the face
    region's vertices it sees against their camera-frame normals (an albedo constant over the
    face), trimmed (:data:`LIGHT_TRIM_ROUNDS`, :data:`LIGHT_KEEP`: brows, lips and eyes drop
    out). A profile sees its cheek almost head-on, where ambient and diffuse cannot be told
    apart: fitted on its own, its light came out pointing from behind the head (FRLL 003:
    a left light from +0.14 behind, and the front of the face relit from that camera 47 grey
    levels too bright). Each profile's gain is the median, over the vertices both it and the
    front photo see, of the ratio of their colours with the light's shading divided out in
    each (the albedo cancels).

    With ``sheen``, then the sheen (:attr:`PhotoLight.specular`, :func:`_fit_highlight`):
    what the diffuse light leaves at the vertices facing each camera, fitted in the three
    photos at once (one sheen, each photo's exposure); where one fits, the diffuse light and
    the gains are fitted again on the photos with it taken out, and the sheen once more (kept
    only if it still fits): fitted once, on what the plain light leaves, it found synthetic
    seed 3's sheen with exponent 32 for 16, the refit 16 (on FRLL-50 the NCC was the same
    either way). A sheen moves with the camera: a render at a view no photo shows puts it
    where that view's camera faces the skin."""
    data = _Views.of(face) if views is None else views
    sel = face_vertices(face)
    if any((sel & data.seen[v]).sum() < LIGHT_MIN_VERTICES for v in ("front", "left", "right")):
        return None
    grey = {v: data.colours[v].mean(axis=1) for v in ("front", "left", "right")}
    out = _diffuse_lights(data, sel, grey, None)
    if out is None or not sheen:
        return out
    specular, shininess = _fit_highlight(data, sel, grey, out)
    if specular > 0:  # the diffuse light again, on the photos with their sheen taken out
        lit = _diffuse_lights(data, sel, grey, (specular, shininess))
        again = (0.0, shininess) if lit is None else _fit_highlight(data, sel, grey, lit)
        if lit is not None and again[0] > 0:
            out, (specular, shininess) = lit, again
    return {
        v: dataclasses.replace(lt, specular=specular * lt.diffuse / out["front"].diffuse,
                               shininess=shininess)
        for v, lt in out.items()
    }  # fmt: skip


def _diffuse_lights(
    data: _Views,
    sel: NDArray[np.bool_],
    grey: dict[str, NDArray[np.float64]],
    sheen: tuple[float, int] | None,
) -> dict[str, PhotoLight] | None:
    """:func:`estimate_lights`' ambient and diffuse terms (no highlight), on the photos' grey
    levels ``grey`` with a highlight ``sheen`` = (front's specular, shininess) taken out."""
    ok = sel & data.seen["front"]
    hl = {v: np.zeros(len(g)) for v, g in grey.items()}
    if sheen is not None:
        probe = PhotoLight((0.0, 0.0, -1.0), 0.0, 0.0, sheen[0], sheen[1])
        hl = {v: probe.highlight(data.n_cam[v]) for v in grey}
    front_grey = grey["front"] - hl["front"]
    a = np.column_stack([np.ones(int(ok.sum())), data.n_cam["front"][ok]])
    keep = np.ones(len(a), bool)
    for _ in range(LIGHT_TRIM_ROUNDS + 1):
        coef = np.linalg.lstsq(a[keep], front_grey[ok][keep], rcond=None)[0]
        res = np.abs(a @ coef - front_grey[ok])
        keep = res <= np.quantile(res, LIGHT_KEEP)
    diffuse = float(np.linalg.norm(coef[1:]))
    if diffuse > 1e-9:
        d = coef[1:] / diffuse
        direction = (float(d[0]), float(d[1]), float(d[2]))
    else:
        direction = (0.0, 0.0, -1.0)
    front = PhotoLight(direction, float(coef[0]), diffuse)
    out = {"front": front}
    if sheen is not None:  # the lobe about this light's half vector
        probe = PhotoLight(direction, 0.0, 0.0, sheen[0], sheen[1])
        hl = {v: probe.highlight(data.n_cam[v]) for v in grey}
    # the front photo's colours with its shading (and sheen) divided out: an albedo (times its
    # exposure)
    albedo = grey["front"] / np.maximum(front.shade(data.n_cam["front"]) + hl["front"], 1e-6)
    for view in ("left", "right"):
        mine = sel & data.seen[view]
        own = grey[view] / np.maximum(front.shade(data.n_cam[view]) + hl[view], 1e-6)
        both = mine & data.seen["front"] & (albedo > 0.05)
        if both.sum() >= LIGHT_MIN_VERTICES:
            gain = float(np.median(own[both] / albedo[both]))
        else:  # too little overlap: the face region's median albedo in each
            gain = float(np.median(own[mine]) / max(float(np.median(albedo[ok])), 1e-6))
        if not (math.isfinite(gain) and gain > 0):
            return None
        out[view] = PhotoLight(direction, front.ambient * gain, front.diffuse * gain)
    return out


def _fit_highlight(
    data: _Views,
    sel: NDArray[np.bool_],
    grey: dict[str, NDArray[np.float64]],
    lights: dict[str, PhotoLight],
) -> tuple[float, int]:
    """The sheen that the diffuse ``lights`` leave in the three photos: at the face region's
    vertices each photo sees, its grey level minus its light's shading (an albedo constant over
    the face, as the light's fit assumes) against ``gain · max(0, n·h)^k``, by least squares
    trimmed as the light's fit (the lips, brows and eyes drop out), for each exponent of
    :data:`HIGHLIGHT_EXPONENTS`. Returns (the front photo's specular in grey levels, ≥ 0, and
    its exponent), the exponent leaving the smallest trimmed residual; (0, first exponent)
    when no positive sheen fits."""
    best = (math.inf, 0.0, HIGHLIGHT_EXPONENTS[0])
    rows = {v: sel & data.seen[v] for v in lights}
    normals = {v: data.n_cam[v][rows[v]] for v in lights}
    resid = np.concatenate([grey[v][rows[v]] - lights[v].shade(normals[v]) for v in lights])
    # max(0, n·h) once (the half vector is the front light's for every exponent), each row
    # scaled by its photo's exposure relative to the front's
    probe = PhotoLight(lights["front"].direction, 0.0, 0.0, 1.0, 1)
    cos = np.concatenate([probe.lobe(normals[v]) for v in lights])
    gain = np.concatenate([
        np.full(len(normals[v]), lights[v].diffuse / max(lights["front"].diffuse, 1e-12))
        for v in lights
    ])  # fmt: skip
    # the trim keeps the residuals up to their LIGHT_KEEP quantile (numpy's linear one: the
    # order statistic below its position, found by a partition instead of a sort)
    at = math.floor(LIGHT_KEEP * (len(resid) - 1))
    for k in HIGHLIGHT_EXPONENTS:
        x = gain * cos**k
        keep = np.ones(len(x), bool)
        spec = 0.0
        for _ in range(LIGHT_TRIM_ROUNDS + 1):
            # sums of products, not ``@``: BLAS's dot product of ~10⁴ values wakes its threads
            # and cost 10–50 ms of CPU per fit on a loaded machine
            xs = x[keep]
            xx = float(np.sum(xs * xs))
            spec = max(float(np.sum(xs * resid[keep])) / xx, 0.0) if xx > 1e-9 else 0.0
            res = np.abs(resid - spec * x)
            keep = res <= np.partition(res, at)[at]
        score = float(np.mean(res[keep] ** 2))
        if spec > 0 and score < best[0]:
            best = (score, spec, k)
    return best[1], best[2]


def _vertex_sources(face: Face) -> NDArray[np.str_]:
    """(N,) which photo textures each vertex, roughly as the mosaic does: between the eye
    corners' x the front photo, else the side photo of its half."""
    v = np.asarray(face.vertices, np.float64)
    x_r, x_l = (float(v[face.landmarks[k], 0]) for k in ("eye_outer_R", "eye_outer_L"))
    src = np.where(v[:, 0] < 0, "right", "left")
    out: NDArray[np.str_] = np.where((v[:, 0] >= x_r) & (v[:, 0] <= x_l), "front", src)
    return out


def shading_errors(
    face: Face, lights: dict[str, PhotoLight], views: _Views | None = None
) -> tuple[float, float]:
    """How well one texture reproduces the photos at the face region's vertices two of them
    see: the median absolute colour difference (grey levels, the mean of R, G, B) between a
    photo and the photo that textures the vertex (:func:`_vertex_sources`), as is
    (``baked``) and with the shading of the two photos' lights exchanged (``delit``).
    Returns ``(baked, delit)``; ``inf`` for both when no vertex is seen twice.

    A median, not a mean square: at a vertex whose fitted position is a little off, one
    photo shows the backdrop, the hair or the brow where the other shows skin, and on real
    photos those few squared differences decided the mean (FRLL 082: de-lit 13 % worse by
    the mean square, 28 % better by the median, and its PSNR through the front camera
    +2 dB de-lit)."""
    data = _Views.of(face) if views is None else views
    names = ("front", "left", "right")
    shade = {v: lights[v].shade(data.n_cam[v]) for v in names}
    src = _vertex_sources(face)
    region = face_vertices(face)
    baked: list[NDArray[np.float64]] = []
    delit: list[NDArray[np.float64]] = []
    for s in names:
        for view in names:
            if view == s:
                continue
            both = region & (src == s) & data.seen[s] & data.seen[view]
            if not both.any():
                continue
            ratio = (shade[view][both] / np.maximum(shade[s][both], 1e-6))[:, None]
            seen, source = data.colours[view][both], data.colours[s][both]
            baked.append(np.abs(seen - source).mean(axis=1))
            delit.append(np.abs(seen - source * ratio).mean(axis=1))
    if not baked:
        return math.inf, math.inf
    return float(np.median(np.concatenate(baked))), float(np.median(np.concatenate(delit)))


def shading_image(face: Face, view: str, light: PhotoLight) -> NDArray[np.float32]:
    """(H, W) the shading (grey levels) ``light`` gives each pixel of the photo ``view``: the
    fitted mesh rendered through the photo's camera at :data:`SHADING_SCALE` of its size,
    extended smoothly beyond the mesh (:func:`_fill_from_valid`), blurred by
    :data:`SHADING_BLUR` and resized to the photo's size (bilinear)."""
    cam = photo_camera(face, view)
    small = _small_camera(cam)
    # rendered as a grey of 128 with the light scaled to stay below white: 1/128 steps
    top = max(light.ambient + light.diffuse + light.specular, 1e-6) / 1.9
    img, depth = render(
        face.vertices, face.triangles, camera=small, color=(128, 128, 128),
        background=(0, 0, 0), normals=shading_normals(face, view, light),
        light=Light(direction=light.direction, ambient=light.ambient / top,
                    diffuse=light.diffuse / top, space="camera", specular=light.specular / top,
                    shininess=light.shininess, tinted=True),
        return_depth=True,
    )  # fmt: skip
    s: NDArray[np.float32] = img[:, :, 0].astype(np.float32) * np.float32(top / 128.0)
    if EAR_FLAT and view != "front":
        s[ear_pixels(face, small, depth)] = np.float32(light.shade(np.array([[0.0, 0.0, -1.0]]))[0])
    s = fill_from_valid(s, np.isfinite(depth))
    if SHADING_BLUR > 0:
        s = np.asarray(cv2.GaussianBlur(s, (0, 0), SHADING_BLUR * s.shape[0]), np.float32)
    out: NDArray[np.float32] = np.asarray(
        cv2.resize(s, (cam.width, cam.height), interpolation=cv2.INTER_LINEAR), np.float32
    )
    return out


def ear_pixels(face: Face, camera: Camera, depth: NDArray[np.floating[Any]]) -> NDArray[np.bool_]:
    """(H, W) the pixels of ``camera`` (``depth``: the whole mesh's depth map through it) where
    an ear's surface (the mesh components holding the ear feature lines) is the nearest."""
    ears = np.zeros(face.n_vertices, bool)
    for line in ("ear_L", "ear_R"):
        ids = face.feature_lines.get(line)
        if ids is not None and len(ids):
            ears |= component(face, int(np.asarray(ids)[0]))
    tri = np.asarray(face.triangles)
    tri = tri[ears[tri].all(axis=1)]
    if not len(tri):
        return np.zeros(depth.shape, bool)
    ear_depth = depth_map(face.vertices, tri, camera=camera)
    out: NDArray[np.bool_] = np.isfinite(ear_depth) & (ear_depth <= depth + HIDDEN_TOL)
    return out


def _small_camera(cam: Camera) -> Camera:
    """``cam`` at :data:`SHADING_SCALE` of its size (the shading images' render)."""
    k = SHADING_SCALE
    return Camera(
        rotation=cam.rotation, translation=cam.translation, focal=cam.focal * k,
        principal=(cam.principal + 0.5) * k - 0.5, width=max(1, round(cam.width * k)),
        height=max(1, round(cam.height * k)),
    )  # fmt: skip


def delit_photo(
    face: Face, lights: dict[str, PhotoLight], reference: float, view: str
) -> NDArray[np.uint8]:
    """The normalized photo ``view`` with its light's shading (sheen included) divided out and
    the ``reference`` shading multiplied in: what it would show under one ambient light of
    ``reference`` grey levels (the shading clamped to :data:`SHADING_RANGE` of it)."""
    lo, hi = SHADING_RANGE
    s = np.clip(shading_image(face, view, lights[view]), lo * reference, hi * reference)
    gain = np.float32(reference) / s
    return apply_gain(face.photos[view], gain)


def apply_gain(image: Any, gain: Any) -> NDArray[np.uint8]:
    """``image`` (H, W, C) uint8 with each pixel's channels multiplied by its ``gain`` (H, W),
    in float32, rounded to the nearest integer (ties to even) and saturated to 0..255: OpenCV's
    ``convertScaleAbs(multiply(float32(image), merge([gain] * C)))`` bit for bit, in one pass
    of the core (``facers._core.apply_gain``) without the float32 copies of the image and of the
    gain per channel (``benches/bench_texture_kernels.py``).

    Raises
    ------
    ShapeError
        ``gain`` is not one value per pixel of ``image``.
    NonFiniteError, InputError
        A gain that is not finite, or negative (named with its pixel).
    """
    img = as_image(image, "image")
    g = as_float_array(gain, "gain", img.shape[:2], core_checks=True)
    out: NDArray[np.uint8] = _core.apply_gain(img, g)
    return out


def delit_photos(
    face: Face, lights: dict[str, PhotoLight], reference: float
) -> dict[str, NDArray[np.uint8]]:
    """:func:`delit_photo` of the three photos (in threads)."""
    from concurrent.futures import ThreadPoolExecutor

    views = ("front", "left", "right")
    with ThreadPoolExecutor(max_workers=len(views)) as pool:
        done = list(pool.map(lambda v: delit_photo(face, lights, reference, v), views))
    return dict(zip(views, done, strict=True))


def photo_light(face: Face, view: str) -> Light:
    """The light that, rendered through the photo ``view``'s camera (:func:`photo_camera`),
    makes ``face``'s texture look as in that photo: the photo's estimated light when the
    texture is de-lit (``face.report["texture"]["shading"]["mode"] == "delit"``), else
    :meth:`facers.Light.unlit` (the texture keeps the photos' shading)."""
    if view not in _ROTATIONS:
        raise InputError(f"view: expected one of front, left, right, got {view!r}")
    info = face.report.get("texture", {}).get("shading", {})
    if info.get("mode") != "delit":
        return Light.unlit()
    lt = info["lights"][view]
    return Light(
        direction=tuple(lt["direction"]), ambient=lt["ambient"], diffuse=lt["diffuse"],
        space="camera", specular=lt.get("specular", 0.0),
        shininess=lt.get("shininess", HIGHLIGHT_EXPONENTS[0]), tinted=True,
    )  # fmt: skip


_ROTATIONS = {
    "front": np.diag([1.0, -1.0, -1.0]),
    "left": np.array([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]]),
    "right": np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]]),
}


#: :func:`mesh_normals` by the mesh's content: the shading plan's thread and the views'
#: sampling (:func:`facers.texture.views.view_samples`) both need them, once per texture.
_NORMALS = Memo(2)


def shading_normals(face: Face, view: str, light: PhotoLight) -> NDArray[np.float32] | None:
    """(N, 3) the normals :func:`shading_image` shades ``face``'s mesh with through the photo
    ``view``'s camera in its ``light``: the mesh's own (:func:`mesh_normals`), but turned
    towards the mean normal around (:data:`FOLD_STEPS` steps of a diffusion on the mesh) where
    that light shades the vertex darker than the surface around it by :data:`FOLD_DARKER` or
    more (a fold: a crease at a mouth corner, a nostril's rim folded under the nose) and the
    photo does not show it darker (its grey at the vertex over the mean grey around): in full
    where the photo is as bright there as around, not at all where it is as dark as the
    shading says (real relief, a shadow, or a darker albedo). None: the mesh's own
    everywhere (:data:`FOLD_STEPS` 0), as the renderer makes them."""
    if FOLD_STEPS <= 0:
        return None
    from .compose import _topology

    raw = np.asarray(mesh_normals(face), np.float64)
    step = _topology(np.asarray(face.triangles, np.int64), len(raw)).step
    mean = _MEAN_NORMALS.get(f"{_mesh_key(face)}:{FOLD_STEPS}", lambda: _mean_normals(raw, step))
    cam = photo_camera(face, view)
    rot = np.asarray(cam.rotation, np.float64)
    own = light.shade(raw @ rot.T)
    pred = own / np.maximum(light.shade(mean @ rot.T), 1e-6)
    lo, hi = FOLD_DARKER
    dark = np.clip((1.0 - pred - lo) / (hi - lo), 0.0, 1.0)
    if not dark.any():
        return None
    # what the photo shows: its grey at each vertex over the mean grey around it
    photo = np.asarray(face.photos[view])
    grey = cv2.cvtColor(np.ascontiguousarray(photo), cv2.COLOR_RGB2GRAY).astype(np.float32)
    grey = np.asarray(cv2.GaussianBlur(grey, (0, 0), FOLD_PHOTO_SIGMA * grey.shape[0]), np.float32)
    xy = cam.project(face.vertices).astype(np.float32).reshape(-1, 1, 2)
    at = cv2.remap(grey, xy[:, :, 0].copy(), xy[:, :, 1].copy(), cv2.INTER_LINEAR,
                   borderMode=cv2.BORDER_REPLICATE).reshape(-1).astype(np.float64)  # fmt: skip
    around = diffuse(at, step, FOLD_STEPS)
    obs = at / np.maximum(around, 1.0)
    shown = np.clip((obs - pred) / np.maximum(1.0 - pred, 1e-6), 0.0, 1.0)
    w = (dark * shown * (raw @ rot.T[:, 2] < 0))[:, None]
    if not w.any():
        return None
    out = raw * (1.0 - w) + mean * w
    out /= np.maximum(np.linalg.norm(out, axis=1, keepdims=True), 1e-12)
    folded: NDArray[np.float32] = out.astype(np.float32)
    return folded


#: :func:`shading_normals`' mean normals around each vertex, the same for every view.
_MEAN_NORMALS = Memo(2)


def _mean_normals(raw: NDArray[np.float64], step: Any) -> NDArray[np.float64]:
    """The unit mean of ``raw`` normals over :data:`FOLD_STEPS` steps of the diffusion
    ``step`` (read-only: the array is shared)."""
    mean = diffuse(raw, step, FOLD_STEPS)
    mean /= np.maximum(np.linalg.norm(mean, axis=1, keepdims=True), 1e-12)
    mean.setflags(write=False)
    return mean


def _mesh_key(face: Face) -> str:
    """A digest of ``face``'s vertices (as float64) and triangles: the caches' key."""
    v = np.ascontiguousarray(face.vertices, np.float64)
    t = np.ascontiguousarray(face.triangles)
    h = hashlib.sha256(v.data)
    h.update(repr((v.shape, t.shape, t.dtype.str)).encode())
    h.update(t.data)
    return h.hexdigest()


def mesh_normals(face: Face) -> NDArray[np.float32]:
    """:func:`facers.export.vertex_normals` of ``face``'s mesh, cached by the vertices' and
    triangles' content (read-only: the array is shared)."""

    def make() -> NDArray[np.float32]:
        v = np.ascontiguousarray(face.vertices, np.float64)  # as vertex_normals takes them
        out = vertex_normals(v, np.ascontiguousarray(face.triangles))
        out.setflags(write=False)
        return out

    return _NORMALS.get(_mesh_key(face), make)


def photo_camera(face: Face, view: str) -> Camera:
    """The orthographic camera of ``face``'s normalized photo ``view`` (its projection,
    :class:`facers.projection.Projection`): rendering through it overlays the photo."""
    if view not in _ROTATIONS:
        raise InputError(f"view: expected one of front, left, right, got {view!r}")
    p = face.projection
    h, w = face.photos[view].shape[:2]
    return Camera(
        rotation=_ROTATIONS[view], translation=np.array([0.0, 0.0, 10.0]), focal=p.scale,
        principal=np.array([p.cols[view], p.rows[view]]), width=w, height=h,
    )  # fmt: skip


def face_vertices(face: Face) -> NDArray[np.bool_]:
    """The face region: skin vertices from the chin up to a little above the brows, in front
    of the ears (the ear lines' largest z)."""
    v = np.asarray(face.vertices, np.float64)
    lm = face.landmarks
    y0 = v[lm["chin"], 1]
    y1 = max(v[lm["brow_inner_L"], 1], v[lm["brow_inner_R"], 1]) + 0.1
    z0 = max(float(v[np.asarray(face.feature_lines[e]), 2].max()) for e in ("ear_L", "ear_R"))
    out: NDArray[np.bool_] = _skin(face) & (v[:, 1] >= y0) & (v[:, 1] <= y1) & (v[:, 2] > z0)
    return out


def hidden_from_photo(
    face: Face, view: str, normals: NDArray[np.floating[Any]] | None = None
) -> NDArray[np.bool_]:
    """(N,) whether each vertex is hidden in the photo ``view`` by another part of the mesh:
    its depth is :data:`HIDDEN_TOL` behind the nearest surface around its pixel (z-buffer at
    half the photo's size: the renderer's depth map alone, :func:`facers.render.depth_map`).
    ``normals``: unused (the z-buffer does not depend on them)."""
    cam = photo_camera(face, view)
    small = Camera(
        rotation=cam.rotation, translation=cam.translation, focal=cam.focal / 2,
        principal=(cam.principal + 0.5) / 2 - 0.5, width=max(1, cam.width // 2),
        height=max(1, cam.height // 2),
    )  # fmt: skip
    depth = depth_map(face.vertices, face.triangles, camera=small)
    nearest = cv2.erode(depth, np.ones((3, 3), np.uint8))  # min over each pixel's neighbours
    xy, d = small.project(face.vertices, return_depth=True)
    c = np.clip(np.round(xy[:, 0]), 0, small.width - 1).astype(np.int64)
    r = np.clip(np.round(xy[:, 1]), 0, small.height - 1).astype(np.int64)
    out: NDArray[np.bool_] = d > nearest[r, c] + HIDDEN_TOL
    return out


def shading_choice(
    face: Face, delight: bool | None, *, sheen: bool = False
) -> tuple[dict[str, NDArray[np.uint8]] | None, dict[str, Any], _Views | None]:
    """The photos to texture ``face`` from and the report's ``shading`` entry: de-lit photos
    (:func:`delit_photos`) when ``delight`` is True, or None (default) and de-lighting makes
    the photos agree (:data:`DELIGHT_GAIN`), else None (the photos as they are); also the
    per-vertex view data, when computed."""
    plan, shading, views = shading_plan(face, delight, sheen=sheen)
    photos = None if plan is None else delit_photos(face, *plan)
    return photos, shading, views


def shading_plan(
    face: Face, delight: bool | None, *, sheen: bool = False
) -> tuple[tuple[dict[str, PhotoLight], float] | None, dict[str, Any], _Views | None]:
    """:func:`shading_choice` without making the de-lit photos: ``(lights, reference)`` for
    :func:`delit_photo` when the texture is to be de-lit (else None), the report's
    ``shading`` entry and the per-vertex view data, when computed. ``sheen``: the lights
    get a sheen (:func:`estimate_lights`)."""
    shading: dict[str, Any] = {"mode": "baked"}
    plan = None
    views = _Views.of(face) if delight is not False else None
    lights = estimate_lights(face, views, sheen=sheen) if views is not None else None
    if views is not None and lights is not None:
        baked, delit = shading_errors(face, lights, views)
        if math.isfinite(baked) and math.isfinite(delit):
            shading["vertex_error"] = {"baked": round(baked, 2), "delit": round(delit, 2)}
        seen = face_vertices(face) & views.seen["front"]
        reference = float(np.median(lights["front"].shade(views.n_cam["front"][seen])))
        wanted = delight or (delight is None and delit < (1.0 - DELIGHT_GAIN) * baked)
        # a front light that leaves the face dark (a failed fit) gives no reference to relight
        if wanted and reference >= 1.0:
            plan = (lights, reference)
            shading["mode"] = "delit"
            shading["lights"] = {
                view: {
                    "direction": [round(c, 6) for c in lt.direction],
                    "ambient": round(lt.ambient / reference, 6),
                    "diffuse": round(lt.diffuse / reference, 6),
                    "specular": round(lt.specular / reference, 6),
                    "shininess": lt.shininess,
                }
                for view, lt in lights.items()
            }
    return plan, shading, views
