"""Stage 1 of the fit: the photos (SPEC §1.1's input), loaded, checked and segmented.

A photo enters the fit here and stays the same object for as long as it is unchanged:

1. :func:`load_photo` reads a path or takes an array and returns an ``(H, W, 3)`` uint8 RGB
   image as a viewer shows it (EXIF orientation applied; grayscale replicated, RGBA composited
   over a plain grey, 16-bit scaled down).
2. :class:`Photo` wraps it read-only with a content digest; what is derived from the pixels
   alone (the foreground mask, the silhouette, grey levels, CIELAB, the detectors' face boxes)
   is computed once per content and cached (:meth:`Photo.derived`), so a re-fit after a
   dragged keypoint does not segment or detect again.
3. :func:`segment_foreground` separates the subject from a plain background: the background
   colour is a smooth (cubic) surface that :func:`judge_backdrop` fits by least trimmed squares
   to the part of the image border that is backdrop, so vignetting and gradients in studio
   backdrops are tolerated and hair, shoulders or clothing touching the border are left out;
   pixels far from it are foreground; a morphological opening and closing, hole filling and the
   largest connected component give the silhouette. A border that is not mostly one smooth
   colour is refused (:class:`NoFaceError`).
4. :func:`refine_mask` makes that mask exact to a pixel along its outline (the silhouette the
   fit's outline is matched to, :attr:`Photo.silhouette`).

:func:`load_photos` is the stage: three photos in, :class:`Photos` out.
"""

from __future__ import annotations

import hashlib
import os
from collections import OrderedDict
from collections.abc import Callable, Hashable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import cv2
import numpy as np
from numpy.typing import NDArray

from .._memo import Memo
from .._validate import as_image, size_error
from ..errors import FacersIOError, InputError
from ..projection import PHOTO_VIEWS, check_view

__all__ = [
    "BACKDROP_CUT",
    "BACKDROP_MIN_CUT",
    "BACKDROP_TRIM",
    "MAX_BACKGROUND_NOISE",
    "MAX_PIXELS",
    "MAX_SIDE",
    "MIN_PLAIN_BORDER",
    "MIN_SIDE",
    "Backdrop",
    "ImageTooSmallError",
    "NoFaceError",
    "Photo",
    "Photos",
    "UnreadableImageError",
    "clear_cache",
    "fill_holes",
    "fill_triangles",
    "judge_backdrop",
    "load_photo",
    "load_photos",
    "refine_mask",
    "segment_foreground",
    "silhouette_top",
]

T = TypeVar("T")

#: The smallest accepted photo side in pixels: below it the eyes are a few pixels wide and the
#: cascades and the corner refinement cannot work.
MIN_SIDE = 200

#: The largest accepted photo, in pixels: 2^26 (8192 x 8192, 67 megapixels; a 61-megapixel
#: camera's 9504 x 6336 passes). The fit keeps the photos' resolution: three 8000 x 8000
#: photos took 4 minutes and 8.3 GB of memory on a 2-core machine (2026-12-23, ``facers fit``
#: on FRLL 005 scaled up), against 2-3 s at 1350 x 1350. A file's size is read from its header
#: before it is decoded, so a larger image (or a small file claiming huge dimensions, a
#: decompression bomb) is refused before any memory is spent on it.
MAX_PIXELS = 2**26

#: The largest accepted photo side in pixels (OpenCV's decoders accept at most 2^20).
MAX_SIDE = 32768


#: Smallest fraction of the image border that must fit one smooth background colour (the
#: subject and clothing may cover the rest): 66-93 % does on the 200 frll50 photos (front,
#: profiles, three-quarter views), where hair, shoulders and a white T-shirt touch the border.
MIN_PLAIN_BORDER = 0.4

#: Largest robust spread (grey levels) of the backdrop's border colour around the fitted surface:
#: 0.5-1.5 on the 200 frll50 photos (a fit to the whole border, bent by a white T-shirt, made it
#: up to 12); ±34 for a border of random colours.
MAX_BACKGROUND_NOISE = 15.0


class UnreadableImageError(FacersIOError):
    """A photo file is missing, unreadable or not an image."""


class ImageTooSmallError(InputError):
    """A photo is smaller than :data:`MIN_SIDE` pixels on a side."""


class NoFaceError(InputError):
    """No head or face was found in a photo (blank image, no face, unplain background)."""


def load_photo(
    photo: str | os.PathLike[str] | NDArray[Any], name: str = "photo"
) -> NDArray[np.uint8]:
    """Read a photo as an ``(H, W, 3)`` uint8 RGB, C-contiguous image.

    Parameters
    ----------
    photo : path or array
        A file OpenCV can decode (JPEG, PNG, TIFF, WebP, ...; 8 or 16 bits) or an array
        ``(H, W)``, ``(H, W, 1)``, ``(H, W, 3)`` (RGB) or ``(H, W, 4)`` (RGBA) of uint8 or
        uint16.
    name : str
        What to call the photo in error messages (e.g. ``"front"``).

    A file's EXIF orientation is applied (a phone's photo stored sideways comes out as a viewer
    shows it). Grayscale is replicated to three channels; an alpha channel is composited over a
    plain light grey (a transparent background becomes a plain one); 16-bit levels are scaled to
    8 bits.

    Raises
    ------
    UnreadableImageError
        The file is missing, a folder, unreadable or not an image.
    ImageTooSmallError
        A side is shorter than :data:`MIN_SIDE` pixels.
    SizeError
        More than :data:`MAX_PIXELS` pixels or :data:`MAX_SIDE` a side; a file's size is read
        from its header, before it is decoded.
    """
    if isinstance(photo, (str, os.PathLike)):
        path = Path(photo)
        if not path.exists():
            raise UnreadableImageError(f"{name}: {path}: no such file")
        if path.is_dir():
            raise UnreadableImageError(f"{name}: {path}: is a directory, expected an image file")
        try:
            data = np.fromfile(path, dtype=np.uint8)
        except OSError as exc:
            raise UnreadableImageError(f"{name}: {path}: cannot be read ({exc})") from None
        header = _header(data)
        _check_pixels(header.size, f"{name} ({path})")
        # JPEGs (no alpha) are decoded so that OpenCV applies their EXIF orientation, as a
        # photo viewer shows them; other formats unchanged, to keep an alpha channel and the
        # bit depth (and the orientation of PNG and WebP applied here, which OpenCV ignores)
        jpeg = data.size > 2 and data[0] == 0xFF and data[1] == 0xD8
        flags = cv2.IMREAD_ANYCOLOR | cv2.IMREAD_ANYDEPTH if jpeg else cv2.IMREAD_UNCHANGED
        try:
            arr = cv2.imdecode(data, flags) if data.size else None
        except cv2.error as exc:
            # OpenCV's own limits (2^30 pixels, 2^20 a side) in a format whose header Pillow
            # does not read; or a decoder's failure on a damaged file.
            if "CV_IO_MAX_IMAGE" in str(exc):
                raise size_error(
                    name, f"decoding {path}", MAX_PIXELS, MAX_PIXELS * 3,
                    f"the image is larger than OpenCV's limit (and than facers' limit of "
                    f"{MAX_PIXELS} pixels)",
                ) from None  # fmt: skip
            arr = None
        if arr is None:
            raise UnreadableImageError(
                f"{name}: {path}: not an image OpenCV can decode (JPEG, PNG, TIFF, BMP, ...)"
            )
        if not jpeg and header.format in _ORIENT_YOURSELF:
            arr = _oriented(arr, header.orientation)
        if arr.dtype != np.uint8 and arr.dtype != np.uint16:
            raise UnreadableImageError(
                f"{name}: {path}: unsupported pixel type {arr.dtype} (facers reads 8- and "
                "16-bit images)"
            )
        # OpenCV's channels are BGR(A); its conversion, not a reversed view: copying a view
        # with a negative stride took 20 ms a 1350² photo, cvtColor well under 1
        if arr.ndim == 3 and arr.shape[2] == 3:
            arr = cv2.cvtColor(arr, cv2.COLOR_BGR2RGB)
        elif arr.ndim == 3 and arr.shape[2] == 4:
            arr = cv2.cvtColor(arr, cv2.COLOR_BGRA2RGBA)
        label = f"{name} ({path})"
    else:
        arr = photo
        label = name
    if isinstance(arr, np.ndarray) and arr.dtype == np.uint16:
        arr = _to_8bit(arr)
    img = as_image(arr, label)
    h, w, c = img.shape
    _check_pixels((w, h), label)
    if min(h, w) < MIN_SIDE:
        raise ImageTooSmallError(
            f"{label}: image is {w} x {h} pixels; facers needs at least {MIN_SIDE} pixels on "
            "each side (the eyes must be several pixels wide)"
        )
    if c == 1:
        img = np.repeat(img, 3, axis=2)
    elif c == 2:  # grey + alpha
        img = _composite(np.repeat(img[:, :, :1], 3, axis=2), img[:, :, 1])
    elif c == 4:
        img = _composite(img[:, :, :3], img[:, :, 3])
    return np.asarray(np.ascontiguousarray(img), dtype=np.uint8)


@dataclass(frozen=True)
class _Header:
    """What an image file's header says, read by Pillow without decoding the pixels."""

    size: tuple[int, int] | None  # (width, height); (pixels, 1) when only the count is known
    format: str | None = None  # Pillow's name: "JPEG", "PNG", "WEBP", "TIFF", ...
    orientation: int = 1  # the EXIF Orientation tag (1-8; 1 = stored as shown)


def _header(data: NDArray[np.uint8]) -> _Header:
    """Size, format and EXIF orientation from an image file's header, read without decoding
    it (Pillow reads the header of JPEG, PNG, TIFF, WebP, BMP, GIF, PNM, ...); no size if
    Pillow does not know the format (OpenCV's decoder then has its own limit, and the decoded
    size is checked)."""
    import io
    import re
    import warnings

    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data.tobytes()), formats=None) as im:
                width, height = im.size
                try:
                    orientation = int(im.getexif().get(0x0112, 1))
                except Exception:  # a damaged EXIF block: shown as stored
                    orientation = 1
                return _Header((int(width), int(height)), im.format, orientation)
    except Image.DecompressionBombError as exc:  # beyond Pillow's own limit (2 x 89 M pixels)
        claimed = re.search(r"\((\d+) pixels\)", str(exc))
        n = int(claimed.group(1)) if claimed else 2 * (Image.MAX_IMAGE_PIXELS or MAX_PIXELS)
        return _Header((n, 1))
    except Exception:  # an unknown or damaged header: left to OpenCV's decoder
        return _Header(None)


#: Formats whose EXIF orientation OpenCV's decoder ignores when it keeps an alpha channel and
#: the bit depth (``IMREAD_UNCHANGED``): :func:`load_photo` applies it itself. (It applies it
#: to JPEG, decoded without ``IMREAD_UNCHANGED``, and to TIFF.)
_ORIENT_YOURSELF = frozenset({"PNG", "WEBP"})


def _oriented(arr: NDArray[Any], orientation: int) -> NDArray[Any]:
    """Stored pixels (H, W[, C]) turned as the EXIF Orientation tag says they are shown: 2
    mirrored, 3 turned 180°, 4 flipped, 5 transposed, 6 turned 90° clockwise, 7 transversed,
    8 turned 90° anticlockwise (1, or a value out of range: as stored)."""
    if orientation == 2:
        return arr[:, ::-1]
    if orientation == 3:
        return arr[::-1, ::-1]
    if orientation == 4:
        return arr[::-1]
    if orientation == 5:
        return np.asarray(arr.swapaxes(0, 1))
    if orientation == 6:
        return np.rot90(arr, -1)
    if orientation == 7:
        return np.asarray(arr.swapaxes(0, 1)[::-1, ::-1])
    if orientation == 8:
        return np.rot90(arr, 1)
    return arr


def _to_8bit(arr: NDArray[Any]) -> NDArray[np.uint8]:
    """A 16-bit image's levels scaled to 8 bits (65535 -> 255)."""
    return np.asarray((arr.astype(np.float32) / 257.0).round(), np.uint8)


def _check_pixels(size: tuple[int, int] | None, label: str) -> None:
    """A :class:`facers.SizeError` for a photo of more than :data:`MAX_PIXELS` pixels or
    :data:`MAX_SIDE` a side (``size`` is (width, height); (pixels, 1) when only the count is
    known)."""
    if size is None:
        return
    w, h = size
    if w * h > MAX_PIXELS or max(w, h) > MAX_SIDE:
        what = f"a photo of {w} x {h} pixels" if h > 1 else f"a photo of {w} pixels"
        raise size_error(
            label, what, w * h, 3 * w * h,
            f"more than the limit of {MAX_PIXELS} pixels (8192 x 8192) or {MAX_SIDE} a side",
        )  # fmt: skip


def _composite(rgb: NDArray[np.uint8], alpha: NDArray[np.uint8]) -> NDArray[np.uint8]:
    if alpha.min() == 255:
        return np.ascontiguousarray(rgb)
    a = alpha.astype(np.float32)[:, :, None] / 255.0
    out = rgb.astype(np.float32) * a + 205.0 * (1.0 - a)
    return np.asarray(out.round(), dtype=np.uint8)


def work_scale(shape: tuple[int, ...], target: int = 600) -> float:
    return min(1.0, target / max(shape[0], shape[1]))


def fill_holes(mask: NDArray[Any]) -> NDArray[np.uint8]:
    """A 0/1 mask with its holes filled: every pixel the background cannot reach from the
    border (a flood fill; as ``scipy.ndimage.binary_fill_holes``, several times faster)."""
    h, w = mask.shape
    pad = np.zeros((h + 2, w + 2), np.uint8)
    pad[1:-1, 1:-1] = np.asarray(mask) > 0
    cv2.floodFill(pad, np.zeros((h + 4, w + 4), np.uint8), (0, 0), 2)
    return np.asarray(pad[1:-1, 1:-1] != 2, np.uint8)


def fill_triangles(
    shape: tuple[int, int], fixed: NDArray[np.int32], ids: NDArray[Any], shift: int
) -> NDArray[np.uint8]:
    """``cv2.fillPoly`` of the triangles ``fixed`` (N, 3, 2) int32 (coordinates with ``shift``
    fractional bits) into a zero (H, W) uint8 image of ``shape``, 8-connected, value 1 — the
    same pixels for a third less work. ``ids`` (N, 3) are the triangles' vertex indices: an
    edge two triangles share in opposite directions is two identical edges to ``fillPoly``
    (its lines are drawn as before), whose two equal crossings of a row sit side by side in
    its even-odd fill: between two spans, which then join over the same pixels (a span ends
    at the floor of its right crossing, the next begins at the ceiling), so the fill is drawn
    from the edges left after those pairs cancel — a mesh's outline, a few thousand edges of
    some 65,000, chained into closed walks. (One case is left: a pair outside the spans,
    where a fold covers the edge's both sides an even number of times, crossing a row exactly
    on a pixel's centre: ``fillPoly`` sets that one pixel as a span of its own. The tests'
    folded meshes and every raster of 50 FRLL-50 fits found none.) Every edge's line is drawn as
    ``fillPoly`` draws it: rounded end points, the same direction.

    Parameters
    ----------
    shape : (H, W)
    fixed : (N, 3, 2) int32
        Vertex coordinates times ``2**shift``, rounded.
    ids : (N, 3) int
        Vertex indices of the triangles (equal indices have equal ``fixed`` coordinates).
    shift : int
        Fractional bits of ``fixed`` (at least 1).

    Returns
    -------
    (H, W) uint8
        1 on the triangles, 0 elsewhere.
    """
    img = np.zeros(shape, np.uint8)
    if len(fixed) == 0:
        return img
    # an (N, 3, 2) array is N polylines to OpenCV (its stubs ask for a sequence)
    ends = (fixed + (1 << (shift - 1))) >> shift
    cv2.polylines(img, ends, True, 1, lineType=cv2.LINE_8)  # type: ignore[call-overload]
    t = np.asarray(ids, np.int64)
    a, b = t.ravel(), t[:, [1, 2, 0]].ravel()  # edge k of triangle i: vertex k to vertex k+1
    n = int(t.max()) + 1
    und = np.minimum(a, b) * n + np.maximum(a, b)
    order = np.argsort(und, kind="stable")
    key = und[order]
    starts = np.flatnonzero(np.r_[True, key[1:] != key[:-1]])
    # Per vertex pair, the edges one way less those the other way: what is left of the pair.
    net = np.add.reduceat(np.where(a < b, 1, -1)[order], starts)
    lo, hi, left = key[starts] // n, key[starts] % n, np.abs(net)
    src = np.repeat(np.where(net > 0, lo, hi), left)
    dst = np.repeat(np.where(net > 0, hi, lo), left)
    if len(src) == 0:
        return img
    # Every vertex has as many edges left in as out: the k-th edge into a vertex is followed
    # by the k-th edge out of it, which splits the edges into closed walks.
    after = np.empty(len(src), np.int64)
    after[np.argsort(dst, kind="stable")] = np.argsort(src, kind="stable")
    coords = np.zeros((n, 2), np.int32)
    coords[t.ravel()] = fixed.reshape(-1, 2)
    seen = [False] * len(src)
    walks = []
    nxt = after.tolist()
    for s in range(len(src)):
        if seen[s]:
            continue
        walk = []
        e = s
        while not seen[e]:
            seen[e] = True
            walk.append(e)
            e = nxt[e]
        walks.append(coords[src[walk]])
    cv2.fillPoly(img, walks, 1, lineType=cv2.LINE_8, shift=shift)
    return img


#: Border samples the backdrop's surface is fitted to by least trimmed squares: the best-fitting
#: fraction, :data:`MIN_PLAIN_BORDER` (what a plain backdrop must cover of the border anyway).
BACKDROP_TRIM = MIN_PLAIN_BORDER

#: A border sample is backdrop when its colour lies within this many robust spreads of the fitted
#: surface (at least :data:`BACKDROP_MIN_CUT` grey levels).
BACKDROP_CUT = 3.0
BACKDROP_MIN_CUT = 4.0


@dataclass(frozen=True)
class Backdrop:
    """The backdrop judged from a photo's border (:func:`judge_backdrop`).

    Attributes
    ----------
    coefficients : (10, 3) float64
        The backdrop's colour per channel as a cubic surface in (u, v) = (col / W − ½,
        row / H − ½): the coefficients of 1, u, v, u², u·v, v², u³, u²·v, u·v², v³.
    noise : float
        Robust spread (grey levels) of the backdrop's border samples about the surface.
    plain_fraction : float
        Fraction of the border that is backdrop (within :data:`BACKDROP_CUT` spreads of it).
    """

    coefficients: NDArray[np.float64]
    noise: float
    plain_fraction: float

    @property
    def plain(self) -> bool:
        """Whether this is a plain backdrop facers can segment against: at least
        :data:`MIN_PLAIN_BORDER` of the border fits the surface, within
        :data:`MAX_BACKGROUND_NOISE` grey levels."""
        return self.plain_fraction >= MIN_PLAIN_BORDER and self.noise <= MAX_BACKGROUND_NOISE

    def describe(self) -> str:
        """What was measured, as a phrase for a message (what fails first, if anything)."""
        if self.noise > MAX_BACKGROUND_NOISE:
            return (
                f"its colour varies by ±{self.noise:.0f} grey levels about the smooth surface "
                f"that fits it best (at most ±{MAX_BACKGROUND_NOISE:g})"
            )
        return (
            f"{100 * self.plain_fraction:.0f} % of the border fits one smooth colour (at least "
            f"{100 * MIN_PLAIN_BORDER:.0f} % needed), within ±{self.noise:.1f} grey levels"
        )

    def surface(self, height: int, width: int) -> NDArray[np.float32]:
        """The fitted colour at every pixel of a ``height`` x ``width`` image: (H, W, 3) float32."""
        # separably: the cubic is V (H, 4) C (4, 4) U (4, W) per channel, with V and U the
        # powers 0-3 of v and u (ten times faster than summing the ten (H, W) terms)
        u = np.arange(width) / width - 0.5
        v = np.arange(height) / height - 0.5
        upow = np.stack([u**0, u, u * u, u**3])  # (4, W)
        vpow = np.stack([v**0, v, v * v, v**3], axis=1)  # (H, 4)
        out = np.empty((height, width, 3), np.float32)
        for ch in range(3):
            grid = np.zeros((4, 4))  # grid[j, i]: the coefficient of u^i v^j
            for (i, j), c in zip(_SURFACE_POWERS, self.coefficients[:, ch], strict=True):
                grid[j, i] = c
            # einsum, not @: BLAS's threads made this product 20 times slower on a busy machine
            out[:, :, ch] = np.einsum("hi,iw->hw", np.einsum("hj,ji->hi", vpow, grid), upow)
        return out


#: The powers (of u, of v) of :func:`_surface_terms`, in order.
_SURFACE_POWERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2), (3, 0), (2, 1), (1, 2), (0, 3))


def _surface_terms(u: NDArray[Any], v: NDArray[Any]) -> list[NDArray[Any]]:
    """The backdrop surface's monomials of (u, v), in :attr:`Backdrop.coefficients`' order
    (broadcast against each other)."""
    one = np.ones(np.broadcast_shapes(u.shape, v.shape), u.dtype)
    return [one, u + 0 * v, v + 0 * u, u * u + 0 * v, u * v, v * v + 0 * u,
            u**3 + 0 * v, u * u * v, u * v * v, v**3 + 0 * u]  # fmt: skip


def _working_image(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    """The photo at :func:`_work_scale`, blurred by 1.5 px, float32: what segmentation sees."""
    h, w = image.shape[:2]
    s = work_scale(image.shape)
    small = cv2.resize(
        image, (max(1, round(w * s)), max(1, round(h * s))), interpolation=cv2.INTER_AREA
    )
    return np.asarray(cv2.GaussianBlur(small.astype(np.float32), (0, 0), 1.5), np.float32)


def _border_samples(
    shape: tuple[int, int], *, bottom: bool = True
) -> tuple[NDArray[np.intp], NDArray[np.intp], NDArray[np.float64], list[NDArray[np.bool_]]]:
    """Rows, columns and surface basis (:func:`_surface_terms`) of a few thousand samples of a
    strip along the border (2 % of the longer side; without the bottom edge between the side
    strips unless ``bottom``), and which of them lie on the top, left and right edges."""
    sh, sw = shape
    b = max(3, round(0.02 * max(sh, sw)))
    border = np.zeros((sh, sw), bool)
    border[:b] = True
    if bottom:
        border[-b:] = True
    border[:, :b] = border[:, -b:] = True
    rr, cc = np.nonzero(border)
    step = max(1, len(rr) // 3000)  # a few thousand samples fit ten coefficients well
    rr, cc = rr[::step], cc[::step]
    basis = np.stack(_surface_terms(cc / sw - 0.5, rr / sh - 0.5), axis=1)
    edges = [rr < b, cc < b, cc >= sw - b]
    return rr, cc, basis, edges


def row_norm(x: NDArray[Any]) -> NDArray[Any]:
    """``np.linalg.norm(x, axis=-1)`` of an array of 2- or 3-vectors, bit for bit (the squares
    summed left to right, as numpy's reduction sums so few, in ``x``'s dtype), 6 times
    faster: numpy's reduction over a short last axis costs more than the arithmetic."""
    sq = x * x
    total = sq[..., 0] + sq[..., 1]
    for i in range(2, x.shape[-1]):
        total = total + sq[..., i]
    out: NDArray[Any] = np.sqrt(total)
    return out


def _lstsq(basis: NDArray[np.float64], samples: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least squares by the normal equations: the basis is ten bounded monomials, well
    conditioned in float64, and LAPACK's SVD solver took 40 ms a call on a busy machine."""
    return np.asarray(np.linalg.solve(basis.T @ basis, basis.T @ samples), np.float64)


def _residuals(
    basis: NDArray[np.float64], samples: NDArray[np.float64], coef: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Each sample's distance (grey levels) from the surface ``coef``."""
    return np.asarray(row_norm(samples - basis @ coef), np.float64)


def _judge_backdrop(f: NDArray[np.float32], *, bottom: bool = True) -> Backdrop:
    """:func:`judge_backdrop` on the working image ``f`` (:func:`_working_image`); without the
    bottom edge's samples unless ``bottom``."""
    rr, cc, basis, (top, left, right) = _border_samples(f.shape[:2], bottom=bottom)
    samples = f[rr, cc].astype(np.float64)
    n = len(rr)
    h = max(basis.shape[1] + 2, int(BACKDROP_TRIM * n))
    # Least trimmed squares (concentration steps from several starts): a fit to all samples is
    # pulled by clothing and hair touching the border (a white T-shirt over the bottom edge
    # bent the old fit to a spread of ±12 where the backdrop's is ±1-3); each start is a fit to
    # one part of the border, and the best-fitting samples are refitted until they stay.
    best: tuple[float, NDArray[np.float64]] | None = None
    for start in (top, left, right, top | left, top | right, left | right, np.ones(n, bool)):
        if start.sum() < 2 * basis.shape[1]:
            continue
        coef = _lstsq(basis[start], samples[start])
        keep = np.zeros(0, np.intp)
        for _ in range(10):
            res = _residuals(basis, samples, coef)
            new = np.sort(np.argpartition(res, h - 1)[:h])
            if np.array_equal(new, keep):
                break
            keep = new
            coef = _lstsq(basis[keep], samples[keep])
        score = float(np.partition(_residuals(basis, samples, coef), h - 1)[h - 1])
        if best is None or score < best[0]:
            best = (score, coef)
    assert best is not None  # the whole border is always a start
    # The backdrop: the samples within BACKDROP_CUT robust spreads of the best trimmed fit
    # (the spread from the trimmed half, as if its median were the whole backdrop's), refitted.
    coef = best[1]
    res = _residuals(basis, samples, coef)
    cut = BACKDROP_CUT * 1.4826 * float(np.median(np.partition(res, h - 1)[:h]))
    inliers = res < max(cut, BACKDROP_MIN_CUT)
    coef = _lstsq(basis[inliers], samples[inliers])
    res = _residuals(basis, samples, coef)
    noise = 1.4826 * float(np.median(res[inliers]))
    inliers = res < max(BACKDROP_CUT * noise, BACKDROP_MIN_CUT)
    return Backdrop(coef, noise, float(inliers.mean()))


def judge_backdrop(image: NDArray[np.uint8]) -> Backdrop:
    """Judge the backdrop of a photo from what of its border is backdrop.

    The backdrop's colour is a smooth (cubic, per channel) surface, so vignetting and
    gradients are tolerated; it is fitted by least trimmed squares to a strip along the border,
    so the subject's hair, shoulders and clothing touching the border (a ponytail, a white
    T-shirt) are left out however much of it they cover, up to half. What remains within
    :data:`BACKDROP_CUT` robust spreads of the surface is backdrop.

    Parameters
    ----------
    image : (H, W, 3) uint8 RGB

    Returns
    -------
    Backdrop
        The surface, the spread and the plain fraction; :attr:`Backdrop.plain` says whether
        facers can segment against it.
    """
    img = as_image(image, "image", channels=(3,))
    return _judge_backdrop(_working_image(img))


#: Segmentation's backdrop, refined (:func:`segment_foreground`): the local estimate is the mean
#: residual of the backdrop's pixels within a Gaussian of this fraction of the image's longer
#: side, falling back to one of :data:`BACKDROP_WIDE` where the backdrop is far (beneath the
#: shoulders); :data:`BACKDROP_PASSES` passes let it follow a halo of light on the backdrop
#: around the subject (8-25 grey levels above the border's surface beside the necks of FRLL-50
#: 021 and 022, which the old threshold took for subject).
BACKDROP_LOCAL = 0.03
BACKDROP_WIDE = 0.15
BACKDROP_PASSES = 3

#: Grey levels per working-image pixel (600 px side, 1.5 px blur): a first-pass foreground pixel
#: whose gradient is steeper stays foreground whatever the local backdrop says. A halo rises by
#: well under one level a pixel; the subject's outline (a white T-shirt against the grey
#: backdrop, 30-40 levels over 2-3 pixels) by ten or more.
STEEP_EDGE = 2.0


def _reachable_backdrop(fg: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The pixels not in ``fg`` that connect (4-connected) to the top, left or right edge: the
    backdrop around the subject, not the backdrop-coloured folds of a T-shirt reaching only the
    bottom edge."""
    sh, sw = fg.shape
    pad = np.zeros((sh + 1, sw + 2), np.uint8)
    pad[1:, 1:-1] = ~fg
    pad[0, :] = 1
    pad[:, 0] = pad[:, -1] = 1
    _, lab = cv2.connectedComponents(pad, connectivity=4)
    return np.asarray(lab[1:, 1:-1] == lab[0, 0])


def _refit_surface(
    f: NDArray[np.float32], backdrop: NDArray[np.bool_], coef: NDArray[np.float64]
) -> NDArray[np.float64]:
    """The backdrop's surface refitted to a grid of samples (about 150 a side) of every pixel
    ``backdrop`` calls backdrop (eroded by a few pixels), not only the border's: beside the neck
    and shoulders, where a fit to the border is an extrapolation. A few steps of trimming at 3
    robust spreads from ``coef``."""
    sh, sw = backdrop.shape
    st = max(1, round(max(sh, sw) / 150))
    k = max(3, round(0.008 * max(sh, sw))) | 1
    disk = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    sure = cv2.erode(backdrop.astype(np.uint8), disk)
    rr, cc = np.nonzero(sure[::st, ::st])
    if len(rr) < 100:
        return coef
    rr, cc = rr * st, cc * st
    basis = np.stack(_surface_terms(cc / sw - 0.5, rr / sh - 0.5), axis=1)
    samples = f[rr, cc].astype(np.float64)
    for _ in range(3):
        res = _residuals(basis, samples, coef)
        keep = res < max(BACKDROP_CUT * 1.4826 * float(np.median(res)), BACKDROP_MIN_CUT)
        if keep.sum() < 2 * basis.shape[1]:
            break
        coef = _lstsq(basis[keep], samples[keep])
    return coef


def _local_residual(r: NDArray[np.float32], backdrop: NDArray[np.bool_]) -> NDArray[np.float32]:
    """The backdrop's residual ``r`` (colour − surface) near every pixel: the mean over the
    ``backdrop`` pixels within :data:`BACKDROP_LOCAL` (a normalized Gaussian blur at a quarter
    of the size), blended towards the mean within :data:`BACKDROP_WIDE` where few are near."""
    red = 4
    sh, sw = backdrop.shape
    small = (max(1, sw // red), max(1, sh // red))
    w = np.asarray(
        cv2.resize(backdrop.astype(np.float32), small, interpolation=cv2.INTER_AREA), np.float32
    )
    rw = np.asarray(
        cv2.resize(r * backdrop[..., None], small, interpolation=cv2.INTER_AREA), np.float32
    )

    def blur(a: NDArray[np.float32], frac: float) -> NDArray[np.float32]:
        return np.asarray(cv2.GaussianBlur(a, (0, 0), frac * max(sh, sw) / red), np.float32)

    eps = np.float32(0.05)  # a weight: where fewer of the pixels near are backdrop, the wider mean
    far = blur(rw, BACKDROP_WIDE) / (blur(w, BACKDROP_WIDE) + eps)[..., None]
    est = (blur(rw, BACKDROP_LOCAL) + eps * far) / (blur(w, BACKDROP_LOCAL) + eps)[..., None]
    return np.asarray(cv2.resize(est, (sw, sh), interpolation=cv2.INTER_LINEAR), np.float32)


def _sq(r: NDArray[np.float32]) -> NDArray[np.float32]:
    """The squared length of each pixel's colour vector (H, W, 3) -> (H, W): the squares
    summed left to right, bit for bit ``np.einsum("ijk,ijk->ij", r, r)``, 4 times faster."""
    sq = r * r
    return np.asarray(sq[..., 0] + sq[..., 1] + sq[..., 2], np.float32)


def _steep(f: NDArray[np.float32]) -> NDArray[np.bool_]:
    """Where the working image's grey level changes by more than :data:`STEEP_EDGE` a pixel."""
    g = f.mean(axis=2)
    gx = cv2.Sobel(g, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(g, cv2.CV_32F, 0, 1, ksize=3)
    return np.asarray(gx * gx + gy * gy > (8.0 * STEEP_EDGE) ** 2)


def segment_foreground(
    image: NDArray[np.uint8], *, threshold: float | None = None
) -> NDArray[np.bool_]:
    """The subject's silhouette on a plain background: ``(H, W)`` bool, True = foreground.

    The background is first the smooth surface :func:`judge_backdrop` fits to the backdrop's
    part of the border (here without the bottom edge, which a T-shirt covers: a cubic bent to
    it took the T-shirt for backdrop), then that surface refitted to every pixel it calls
    backdrop, then a local estimate of the backdrop around each pixel (:func:`_local_residual`,
    :data:`BACKDROP_PASSES` passes): a studio backdrop is lighter near the subject than at the
    border. Only backdrop that reaches the top, left or right edge counts. A pixel is foreground
    when its colour differs from the background by more than ``threshold`` (default: 6 robust
    standard deviations of the backdrop's border residual, at least 18 grey levels), or when it
    was in the first pass and lies on a steep edge (:data:`STEEP_EDGE`: the subject's outline,
    not a halo's soft one). An opening removes stray hair strands and noise, a closing and hole
    filling (holes may reach the bottom edge: folds of a white T-shirt) make the head solid,
    and the largest component is kept.

    Raises
    ------
    NoFaceError
        Nothing stands out from the background, or the background is not plain
        (:attr:`Backdrop.plain`: too little of the border fits one smooth colour, or it varies
        by more than :data:`MAX_BACKGROUND_NOISE` about it).
    """
    img = as_image(image, "image", channels=(3,))
    h, w = img.shape[:2]
    f = _working_image(img)
    sh, sw = f.shape[:2]
    backdrop = _judge_backdrop(f)
    if not backdrop.plain:
        raise NoFaceError(
            f"image: the background does not look plain: {backdrop.describe()}; facers needs "
            "photos against a plain backdrop"
        )
    thr = threshold if threshold is not None else max(6.0 * backdrop.noise, 18.0)
    surface = Backdrop(_judge_backdrop(f, bottom=False).coefficients, backdrop.noise, 1.0)
    r = f - surface.surface(sh, sw)
    fg = _sq(r) > thr * thr
    coef = _refit_surface(f, _reachable_backdrop(fg), surface.coefficients)
    r = f - Backdrop(coef, backdrop.noise, 1.0).surface(sh, sw)
    first = _sq(r) > thr * thr
    edge = first & _steep(f)
    fg = first
    for _ in range(BACKDROP_PASSES):
        d = r - _local_residual(r, _reachable_backdrop(fg))
        fg = (_sq(d) > thr * thr) | edge
    k = max(3, round(0.008 * max(sh, sw))) | 1
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    fgm = cv2.morphologyEx(fg.astype(np.uint8), cv2.MORPH_OPEN, kernel)
    fgm = cv2.morphologyEx(
        fgm, cv2.MORPH_CLOSE, cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (3 * k, 3 * k))
    )
    solid = fill_holes(np.pad(fgm, ((0, 1), (0, 0)), constant_values=1))[:-1]
    n, lab, stats, _ = cv2.connectedComponentsWithStats(solid, connectivity=4)
    if n <= 1:
        raise NoFaceError("image: no foreground found: the image looks blank (a plain background)")
    sizes = stats[1:, cv2.CC_STAT_AREA]
    big = int(np.argmax(sizes)) + 1
    if sizes[big - 1] < 0.02 * sh * sw:
        raise NoFaceError("image: no subject found: nothing large stands out from the background")
    mask = cv2.resize((lab == big).astype(np.float32), (w, h), interpolation=cv2.INTER_LINEAR)
    return np.asarray(mask > 0.5)


def silhouette_top(mask: NDArray[np.bool_]) -> tuple[float, float]:
    """The silhouette's highest point (col, row): the middle of the first row that holds at
    least 2 % of its widest row's pixels (not a stray strand). The same point of the head from
    any side: the fit compares the views' heights by it."""
    counts = mask.sum(axis=1)
    row = int(np.argmax(counts >= max(1.0, 0.02 * float(counts.max()))))
    return float(np.flatnonzero(mask[row]).mean()), float(row)


def refine_mask(photo: NDArray[np.uint8], mask: NDArray[np.bool_]) -> NDArray[np.bool_]:
    """The foreground mask made exact to a pixel along its outline: :func:`segment_foreground`
    works at a reduced scale and smooths its mask (3–4 px too wide at 1024², thin tips cut).
    Within a few pixels of the outline a pixel is foreground when its colour is nearer the
    subject's there (the local mean colour just inside) than the background's (just outside):
    an anti-aliased edge pixel half covered is where the outline is."""
    k = max(3, round(0.006 * max(mask.shape)))
    m8 = mask.astype(np.uint8)
    d_in = cv2.distanceTransform(m8, cv2.DIST_L2, 3)
    d_out = cv2.distanceTransform(1 - m8, cv2.DIST_L2, 3)
    band = (d_in <= 2 * k) & (d_out <= 2 * k)
    ring_in = (d_in > 2 * k) & (d_in <= 3 * k)
    ring_out = (d_out > 2 * k) & (d_out <= 3 * k)
    if not ring_out.any() or not ring_in.any():
        return mask
    rr, cc = np.nonzero(band)
    red = 4  # the local means vary over 6k pixels: computed at a quarter of the size
    h, w = mask.shape
    small = (max(1, w // red), max(1, h // red))
    ri = np.minimum(rr // red, small[1] - 1)
    ci = np.minimum(cc // red, small[0] - 1)

    def local_mean(ring: NDArray[np.bool_]) -> NDArray[np.float32]:
        size = (max(1, 6 * k // red) | 1,) * 2  # a box filter: O(1) a pixel
        wgt = cv2.blur(
            cv2.resize(ring.astype(np.float32), small, interpolation=cv2.INTER_AREA), size
        )
        masked = cv2.bitwise_and(photo, photo, mask=ring.astype(np.uint8)).astype(np.float32)
        col = cv2.blur(cv2.resize(masked, small, interpolation=cv2.INTER_AREA), size)
        out = col[ri, ci] / np.maximum(wgt[ri, ci], 1e-6)[:, None]
        return np.asarray(out, np.float32)

    fg, bg = local_mean(ring_in), local_mean(ring_out)
    px = photo[rr, cc].astype(np.float32)
    out: NDArray[np.bool_] = np.array(mask, dtype=bool)
    out[rr, cc] = row_norm(px - bg) > row_norm(px - fg)
    return out


# --------------------------------------------------------------------------------------------
# Photos with their derived data


#: The bytes of derived data (masks, colour conversions, detections) kept for recently seen
#: photo contents: a few fits' worth at 1350² (CIELAB of one such photo is 22 MB).
CACHE_BYTES = 256 * 2**20


class _ContentCache(Memo):
    """Values derived from a photo's pixels, keyed by (content digest, what): least recently
    used first out, bounded by :data:`CACHE_BYTES`. Thread-safe; a value is computed outside
    the lock, once: a thread asking for a value another thread is computing waits for it (the
    fit's stages and views run in threads and ask for the same masks and face boxes). A
    computation that raises is not cached (the next caller computes again and gets the
    error itself): :class:`facers._memo.Memo`, kept by bytes."""

    def __init__(self, max_bytes: int) -> None:
        super().__init__()
        self.max_bytes = max_bytes
        self._lru: OrderedDict[Hashable, tuple[Any, int]] = OrderedDict()
        self._bytes = 0

    def _lookup(self, key: Hashable) -> tuple[bool, Any]:
        hit = self._lru.get(key)
        if hit is None:
            return False, None
        self._lru.move_to_end(key)
        return True, hit[0]

    def _prepare(self, value: Any) -> None:
        _freeze(value)

    def _store(self, key: Hashable, value: Any) -> None:
        size = _nbytes(value)
        if key not in self._lru and size <= self.max_bytes:
            self._lru[key] = (value, size)
            self._bytes += size
            while self._bytes > self.max_bytes:
                _, (_, dropped) = self._lru.popitem(last=False)
                self._bytes -= dropped

    def clear(self) -> None:
        with self._lock:
            self._lru.clear()
            self._bytes = 0


def _freeze(value: Any) -> None:
    """Make cached arrays read-only: they are shared by every caller."""
    if isinstance(value, np.ndarray):
        value.setflags(write=False)
    elif isinstance(value, (tuple, list)):
        for v in value:
            _freeze(v)


def _nbytes(value: Any) -> int:
    if isinstance(value, Photo):
        return int(value.image.nbytes)
    if isinstance(value, np.ndarray):
        return int(value.nbytes)
    if isinstance(value, (tuple, list)):
        return 64 + sum(_nbytes(v) for v in value)
    return 256


_CACHE = _ContentCache(CACHE_BYTES)


def clear_cache() -> None:
    """Forget every photo's derived data (the next fit of the same photos computes it again)."""
    _CACHE.clear()


def _owned(image: NDArray[Any]) -> bool:
    return (
        isinstance(image, np.ndarray) and image.dtype == np.uint8 and image.flags.c_contiguous
        and image.base is None and image.flags.writeable
    )  # fmt: skip


def _frozen_copy(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    out = np.array(image, dtype=np.uint8, order="C", copy=True)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, eq=False)
class Photo:
    """One photo of the fit: ``image`` (H, W, 3) uint8 RGB, read-only, and its content
    ``digest``. Make one with :meth:`of` (which copies the pixels), not directly.

    Derived data (:attr:`mask`, :attr:`silhouette`, :attr:`gray`, :attr:`lab`, whatever a
    detector asks :meth:`derived` for) are computed from the pixels once and cached by the
    digest: an equal photo made again finds them.
    """

    image: NDArray[np.uint8]
    digest: str

    @classmethod
    def of(cls, image: NDArray[np.uint8], *, copy: bool = True) -> Photo:
        """A :class:`Photo` of ``image`` ((H, W, 3) uint8 RGB; see :func:`load_photo`): of a
        copy, or (``copy=False``, for an array nobody else holds) of the array itself, made
        read-only."""
        img = _frozen_copy(image) if copy or not _owned(image) else image
        img.setflags(write=False)
        if img.ndim != 3 or img.shape[2] != 3:
            raise InputError(f"photo: expected an (H, W, 3) uint8 image, got shape {img.shape}")
        # SHA-256 (a key of the in-process caches only): the CPU's SHA instructions hash a
        # 1350² photo 3 times faster than BLAKE2b, and a fit hashes five or more
        h = hashlib.sha256(img.data)
        h.update(repr(img.shape).encode())
        return cls(img, h.hexdigest()[:32])

    @property
    def shape(self) -> tuple[int, int]:
        """(H, W)."""
        return (int(self.image.shape[0]), int(self.image.shape[1]))

    def derived(self, what: str, compute: Callable[[NDArray[np.uint8]], T]) -> T:
        """``compute(image)``, cached under ``what`` for this content (``compute`` must be a
        pure function of the pixels; returned arrays are shared: do not modify them)."""
        return _CACHE.get((self.digest, what), lambda: compute(self.image))

    @property
    def mask(self) -> NDArray[np.bool_]:
        """:func:`segment_foreground` of the photo (H, W) bool (cached)."""
        return self.derived("mask", segment_foreground)

    @property
    def silhouette(self) -> NDArray[np.bool_]:
        """:func:`refine_mask` of :attr:`mask`: the subject's outline exact to a pixel (cached)."""
        return self.derived("silhouette", lambda img: refine_mask(img, self.mask))

    @property
    def gray(self) -> NDArray[np.float32]:
        """Grey levels (H, W) float32 (cached)."""
        return self.derived("gray", _gray)

    @property
    def lab(self) -> NDArray[np.float32]:
        """CIELAB (H, W, 3) float32 of the image in [0, 1] (cached)."""
        return self.derived("lab", _lab)

    def __repr__(self) -> str:
        return f"Photo({self.shape[1]} x {self.shape[0]}, {self.digest[:8]})"


def _gray(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    return np.asarray(cv2.cvtColor(image, cv2.COLOR_RGB2GRAY), dtype=np.float32)


def _lab(image: NDArray[np.uint8]) -> NDArray[np.float32]:
    f = image.astype(np.float32)
    f /= 255.0  # in place: the same quotients as ``/ 255.0``, one 22 MB array fewer at 1350²
    return np.asarray(cv2.cvtColor(f, cv2.COLOR_RGB2Lab, dst=f), np.float32)


@dataclass(frozen=True, eq=False)
class Photos:
    """The three photos of a fit (stage 1's result; also the normalized ones, stage 3's):
    ``photos["front"]`` … (:data:`facers.projection.PHOTO_VIEWS`)."""

    front: Photo
    left: Photo
    right: Photo

    def __getitem__(self, view: str) -> Photo:
        return getattr(self, check_view(view))  # type: ignore[no-any-return]

    def __iter__(self) -> Iterator[str]:
        return iter(PHOTO_VIEWS)

    def items(self) -> list[tuple[str, Photo]]:
        return [(v, self[v]) for v in PHOTO_VIEWS]

    def images(self) -> dict[str, NDArray[np.uint8]]:
        """The images by view (read-only arrays)."""
        return {v: self[v].image for v in PHOTO_VIEWS}

    def replace(self, **views: Photo) -> Photos:
        """These photos with some views replaced."""
        return Photos(**{**{v: self[v] for v in PHOTO_VIEWS}, **views})

    @property
    def token(self) -> tuple[str, str, str]:
        """The three digests: what the photos are, for the fit's cache keys."""
        return (self.front.digest, self.left.digest, self.right.digest)


PhotoInput = str | os.PathLike[str] | NDArray[Any] | Photo


def load_photos(front: PhotoInput, left: PhotoInput, right: PhotoInput) -> Photos:
    """Stage 1: the three photos (paths, arrays or :class:`Photo`\\ s), loaded and checked
    (:func:`load_photo`)."""
    given = {"front": front, "left": left, "right": right}
    return Photos(**{v: as_photo(p, v) for v, p in given.items()})


def as_photo(photo: PhotoInput, name: str = "photo") -> Photo:
    """A :class:`Photo` from a path, an array (:func:`load_photo`) or a :class:`Photo`."""
    if isinstance(photo, Photo):
        return photo
    # a file's pixels are decoded here and held by no one else: not copied again
    fresh = isinstance(photo, (str, os.PathLike))
    return Photo.of(load_photo(photo, name), copy=not fresh)
