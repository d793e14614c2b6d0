"""Photos that are not FRLL's (issue 17, "real photos of anyone"): each subject fitted from
variants of its three photos, as a user's own photos differ from the studio's.

For every subject of FOLDER (default ``../shared/faces/frll50``; ``--subjects`` picks some) and
every variant (:data:`VARIANTS`; ``--variants`` picks some), the three photos are rewritten as
that variant into a temporary folder (files, so that loading is what is tested: JPEG, PNG, EXIF
orientation, alpha, bit depth) and fitted with :func:`facers.customize` (automatic keypoints,
no texture). Per variant: whether it fits (else the exception's class and message); the fitted
landmarks' error (eye corners, mouth corners, subnasale, chin, as in
``benches/eval_frll_fit.py``) against the original ``front.tem`` mapped through the variant's
geometric transform, in % of the inter-pupil distance; and the profile line's error (the same
measure as there) against the original profile photos' silhouettes mapped the same way, in % of
the head height. The ``original`` variant is the photos as they are: the reference. (The
variants that are JPEG files again are written at quality 95 but ``jpeg30``; re-encoding alone
moves a fit a little: compare ``png16``, the original's pixels losslessly.)

Variants (:data:`VARIANTS`): ``down640``/``down480`` (downscaled), ``up2700`` (upscaled),
``offcentre`` (45 % more backdrop on the left, 20 % on top: the head right of and below the
centre), ``cut15`` (15 % cut from the photo's left), ``border`` (50 % more backdrop left and
right, 40 % on top; the added backdrop is the edge's backdrop colour, smoothed, with noise),
``jpeg30`` (quality 30), ``grey3``/``grey1`` (3-channel grey JPEG, single-channel PNG),
``rgba``/``rgba_cut`` (PNG with an opaque alpha channel / a transparent backdrop), ``png16``
(16-bit PNG), ``exif6``/``exif8`` (pixels stored turned by 90° with an EXIF Orientation tag 6
/ 8, as phones write them; ``exif6png`` the same in a PNG), ``dark``/``bright`` (×0.6, ×1.5
clipped), ``blue``/``offwhite`` (the backdrop recoloured by the photo's silhouette),
``roll6`` (every photo rolled by 6° about its centre).

Run: ``PYTHONPATH=python python3 benches/eval_photo_variants.py [FOLDER] [--subjects 001,005]
[--variants down480,exif6]``. Exit status 1 when a variant fails to fit or a landmark error
exceeds twice the original's plus 2 % IOD.

Measured 2026-12-24 on eight FRLL-50 subjects (001, 005, 013, 021, 037, 045, 082, 096; the
default learned front detector, in-sample: the originals' landmarks are 0.83 % IOD, profile
1.51 %). Every variant but grey fits 8 of 8; before this bench's fixes PNGs with an EXIF
orientation fitted 0 of 8 (refused: "the front photo shows a profile"), grey photos 6 of 8
(013 refused as mirrored). Now (landmarks % IOD / profile % head, means over the fitted):
down640 0.94 / 1.46, down480 1.15 / 1.23, up2700 0.68 / 1.56, offcentre 1.18 / 1.92, cut15
0.78 / 1.61, border 0.83 / 2.16, jpeg30 0.84 / 1.93, grey3 7/8 0.66 / 1.35 (was 1.94),
grey1 7/8 0.59 / 1.55 (was 1.93), rgba and png16 as the original, rgba_cut 0.61 / 1.37,
exif6 0.79 / 1.58, exif8 0.64 / 1.59, exif6png 8/8 as the original, dark 0.92 / 1.70,
bright 0.78 / 1.57, blue 0.72 / 1.70, offwhite 0.86 / 1.54, roll6 1.61 / 2.00 (was 1.82 /
2.12). Left: 082 in grey is refused as swapped (its outline alone points both profiles the
wrong way); the profile eye corner of 096 (dark skin) in ``jpeg30`` and ``dark`` is found
84-109 px off (profile 4.0 and 3.9 %); 045's profile line in ``roll6`` 4.5 %.
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import facers
import numpy as np
from eval_frll_fit import profile_points
from eval_keypoints import PUPILS, TEM_INDEX, read_tem
from facers.fit import customize
from facers.fit.keypoints import FRONT_LANDMARKS
from facers.fit.photos import load_photo, refine_mask, segment_foreground
from facers.projection import SIDE_VIEWS
from numpy.typing import NDArray

FILES = {"front": "front.jpg", "left": "profile_left.jpg", "right": "profile_right.jpg"}

Image = NDArray[np.uint8]


@dataclass(frozen=True)
class Made:
    """A variant of one photo: the file written and the affine map (2 x 3) from the original
    photo's pixels to the pixels of the photo as a viewer shows the file, with its size."""

    path: Path
    matrix: NDArray[np.float64]
    size: tuple[int, int]  # (width, height)
    truth: Image  # the original photo under the variant's geometry alone


def _affine(image: Image, m: NDArray[np.float64], size: tuple[int, int]) -> Image:
    scale = float(np.sqrt(abs(np.linalg.det(m[:, :2]))))
    flags = cv2.INTER_AREA if scale < 1 else cv2.INTER_LINEAR
    out = cv2.warpAffine(image, m, size, flags=flags, borderMode=cv2.BORDER_REPLICATE)
    return np.asarray(out, np.uint8)


def _write_rgb(path: Path, rgb: Image, *params: int) -> None:
    if not cv2.imwrite(str(path), np.ascontiguousarray(rgb[:, :, ::-1]), list(params)):
        raise OSError(f"cannot write {path}")


def _scale(factor: float) -> Callable[[Image], tuple[NDArray[np.float64], tuple[int, int]]]:
    def geom(img: Image) -> tuple[NDArray[np.float64], tuple[int, int]]:
        h, w = img.shape[:2]
        size = (round(w * factor), round(h * factor))
        m = np.array([[size[0] / w, 0, 0], [0, size[1] / h, 0]], np.float64)
        return m, size

    return geom


def _padded(img: Image, left: float, top: float, right: float) -> Image:
    """``img`` with more backdrop on the left, top and right (fractions of its width / height):
    its edge rows and columns with the subject replaced by the edge's backdrop colour (the
    median of its backdrop pixels), blurred along the edge, replicated outwards, with noise."""
    h, w = img.shape[:2]
    mask = segment_foreground(img)
    clean = img.copy()
    for sl in (
        (slice(0, 1), slice(None)),
        (slice(None), slice(0, 1)),
        (slice(None), slice(-1, None)),
    ):
        edge = clean[sl].reshape(-1, 3).astype(np.float32)
        fg = mask[sl].reshape(-1)
        if (~fg).any():
            edge[fg] = np.median(edge[~fg], axis=0)
        edge = cv2.GaussianBlur(edge[:, None, :], (1, 0), 25)[:, 0, :] if len(edge) > 1 else edge
        clean[sl] = edge.reshape(clean[sl].shape).round().astype(np.uint8)
    pl, pt, pr = round(left * w), round(top * h), round(right * w)
    out = cv2.copyMakeBorder(clean, pt, 0, pl, pr, cv2.BORDER_REPLICATE)
    noise = np.random.default_rng(0).normal(0, 1.2, out.shape)
    out = np.clip(out + noise, 0, 255).round().astype(np.uint8)
    out[pt:, pl : pl + w] = img
    return out


def _pad_geom(
    left: float, top: float, right: float
) -> Callable[[Image], tuple[NDArray[np.float64], tuple[int, int]]]:
    def geom(img: Image) -> tuple[NDArray[np.float64], tuple[int, int]]:
        h, w = img.shape[:2]
        pl, pt, pr = round(left * w), round(top * h), round(right * w)
        return np.array([[1, 0, pl], [0, 1, pt]], np.float64), (w + pl + pr, h + pt)

    geom.pad = (left, top, right)  # type: ignore[attr-defined]
    return geom


def _cut15(img: Image) -> tuple[NDArray[np.float64], tuple[int, int]]:
    h, w = img.shape[:2]
    cut = round(0.15 * w)
    return np.array([[1, 0, -cut], [0, 1, 0]], np.float64), (w - cut, h)


def _roll(deg: float) -> Callable[[Image], tuple[NDArray[np.float64], tuple[int, int]]]:
    def geom(img: Image) -> tuple[NDArray[np.float64], tuple[int, int]]:
        h, w = img.shape[:2]
        return cv2.getRotationMatrix2D((w / 2, h / 2), deg, 1.0).astype(np.float64), (w, h)

    return geom


def _identity(img: Image) -> tuple[NDArray[np.float64], tuple[int, int]]:
    return np.array([[1, 0, 0], [0, 1, 0]], np.float64), (img.shape[1], img.shape[0])


def _recolour(img: Image, colour: tuple[float, float, float]) -> Image:
    """The backdrop (outside the refined silhouette, feathered over 2 px) recoloured to
    ``colour``, its shading kept: each pixel scaled by its grey level over the backdrop's
    median."""
    sil = refine_mask(img, segment_foreground(img)).astype(np.float32)
    alpha = cv2.GaussianBlur(sil, (0, 0), 1.0)[:, :, None]
    grey = img.astype(np.float32).mean(axis=2, keepdims=True)
    ref = float(np.median(grey[sil < 0.5]))
    back = np.clip(grey / ref * np.array(colour, np.float32), 0, 255)
    out = alpha * img.astype(np.float32) + (1 - alpha) * back
    return np.asarray(out.round(), np.uint8)


def transform(
    geom: Callable[[Image], tuple[NDArray[np.float64], tuple[int, int]]], img: Image
) -> tuple[Image, NDArray[np.float64], tuple[int, int]]:
    """``img`` mapped by a variant's geometry: the image, its affine map and size."""
    m, size = geom(img)
    pad = getattr(geom, "pad", None)
    if pad is not None:
        return _padded(img, *pad), m, size
    return _affine(img, m, size), m, size


def make_variant(variant: str, src: Path, view: str, out: Path) -> Made:
    """Write ``src`` (a view's photo) as ``variant`` under ``out``."""
    img = load_photo(src, view)
    geom = {
        "down640": _scale(640 / img.shape[1]),
        "down480": _scale(480 / img.shape[1]),
        "up2700": _scale(2700 / img.shape[1]),
        "offcentre": _pad_geom(0.45, 0.2, 0.0),
        "cut15": _cut15,
        "border": _pad_geom(0.5, 0.4, 0.5),
        "roll6": _roll(6.0),
    }.get(variant, _identity)
    if geom is _identity:
        m, size = geom(img)
    else:
        img, m, size = transform(geom, img)
    truth = img
    path = out / f"{view}.jpg"
    if variant == "original":  # the file itself
        path = out / src.name
        shutil.copyfile(src, path)
    elif variant == "jpeg30":
        _write_rgb(path, img, cv2.IMWRITE_JPEG_QUALITY, 30)
    elif variant == "grey3":
        grey = cv2.cvtColor(img, cv2.COLOR_RGB2GRAY)
        _write_rgb(path, np.repeat(grey[:, :, None], 3, axis=2), cv2.IMWRITE_JPEG_QUALITY, 95)
    elif variant == "grey1":
        path = out / f"{view}.png"
        cv2.imwrite(str(path), cv2.cvtColor(img, cv2.COLOR_RGB2GRAY))
    elif variant in ("rgba", "rgba_cut"):
        path = out / f"{view}.png"
        if variant == "rgba":
            alpha = np.full(img.shape[:2], 255, np.uint8)
            rgb = img
        else:  # a cut-out: transparent (and black, as editors store it) outside the subject
            sil = refine_mask(img, segment_foreground(img))
            alpha = np.where(sil, 255, 0).astype(np.uint8)
            rgb = np.where(sil[:, :, None], img, 0).astype(np.uint8)
        bgra = np.dstack([rgb[:, :, ::-1], alpha])
        cv2.imwrite(str(path), np.ascontiguousarray(bgra))
    elif variant == "png16":
        path = out / f"{view}.png"
        cv2.imwrite(str(path), np.ascontiguousarray(img[:, :, ::-1]).astype(np.uint16) * 257)
    elif variant in ("exif6", "exif8", "exif6png"):
        from PIL import Image as PILImage

        # Orientation 6: the stored pixels must turn 90° clockwise to display; 8: anticlockwise
        stored = np.rot90(img, -1 if variant == "exif8" else 1)
        pil = PILImage.fromarray(np.ascontiguousarray(stored))
        exif = pil.getexif()
        exif[0x0112] = 8 if variant == "exif8" else 6
        if variant == "exif6png":
            path = out / f"{view}.png"
        pil.save(path, quality=95, exif=exif)
    elif variant in ("dark", "bright"):
        f = 0.6 if variant == "dark" else 1.5
        _write_rgb(path, np.clip(img.astype(np.float32) * f, 0, 255).round().astype(np.uint8))
    elif variant in ("blue", "offwhite"):
        colour = (170.0, 200.0, 235.0) if variant == "blue" else (240.0, 236.0, 226.0)
        _write_rgb(path, _recolour(img, colour), cv2.IMWRITE_JPEG_QUALITY, 95)
    else:
        _write_rgb(path, img, cv2.IMWRITE_JPEG_QUALITY, 95)
    return Made(path, m, size, truth)


VARIANTS = (
    "original", "down640", "down480", "up2700", "offcentre", "cut15", "border", "jpeg30",
    "grey3", "grey1", "rgba", "rgba_cut", "png16", "exif6", "exif8", "exif6png", "dark",
    "bright", "blue", "offwhite", "roll6",
)  # fmt: skip


def _apply(m: NDArray[np.float64], pts: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.asarray(pts @ m[:, :2].T + m[:, 2], np.float64)


def measure(subject: Path, variant: str, work: Path) -> dict[str, object]:
    """Fit ``subject`` from ``variant`` of its photos: status, landmark and profile errors."""
    made = {v: make_variant(variant, subject / f, v, work) for v, f in FILES.items()}
    t0 = time.perf_counter()
    try:
        face = customize(*(made[v].path for v in FILES), texture=False)
    except facers.FacersError as exc:
        return {"status": f"{type(exc).__name__}: {exc}", "time": time.perf_counter() - t0}
    except Exception as exc:  # not a FacersError: a bug either way
        return {"status": f"BUG {type(exc).__name__}: {exc}", "time": time.perf_counter() - t0}
    took = time.perf_counter() - t0
    tem = _apply(made["front"].matrix, read_tem(subject / "front.tem"))
    iod = float(np.linalg.norm(tem[PUPILS[0]] - tem[PUPILS[1]]))
    names = list(TEM_INDEX)
    v = face.vertices.astype(np.float64)
    got = face.project("front", v[[face.landmarks[FRONT_LANDMARKS[n]] for n in names]])
    lm = float(np.linalg.norm(got - tem[[TEM_INDEX[n] for n in names]], axis=1).mean()) / iod
    prof = []
    for view in SIDE_VIEWS:
        pts = profile_points(face, view, made[view].truth)
        prof.append(float(np.mean([abs(e) for _, e in pts])) if pts else float("nan"))
    return {"status": "ok", "landmarks": lm, "profile": float(np.mean(prof)), "time": took}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument(
        "folder", nargs="?",
        default=str(Path(__file__).resolve().parents[2] / "shared/faces/frll50"),
    )  # fmt: skip
    ap.add_argument("--subjects", help="comma-separated folder names (default: all)")
    ap.add_argument("--variants", help=f"comma-separated, of {', '.join(VARIANTS)} (default all)")
    args = ap.parse_args()
    root = Path(args.folder)
    need = [*FILES.values(), "front.tem"]
    subjects = sorted(p for p in root.iterdir() if all((p / f).is_file() for f in need))
    if args.subjects:
        wanted = set(args.subjects.split(","))
        subjects = [p for p in subjects if p.name in wanted]
    variants = args.variants.split(",") if args.variants else list(VARIANTS)
    unknown = sorted(set(variants) - set(VARIANTS))
    if unknown or not subjects:
        print(f"unknown variants {unknown}" if unknown else f"no subjects under {root}")
        return 2
    if "original" not in variants:
        variants.insert(0, "original")
    rows: dict[str, dict[str, dict[str, object]]] = {}
    print(f"{'subject':>7} {'variant':>9} {'lm %IOD':>8} {'prof %':>7} {'s':>5}  status")
    for subj in subjects:
        rows[subj.name] = {}
        for variant in variants:
            with tempfile.TemporaryDirectory() as tmp:
                r = measure(subj, variant, Path(tmp))
            rows[subj.name][variant] = r
            lm = f"{100 * float(r['landmarks']):8.2f}" if "landmarks" in r else f"{'-':>8}"  # type: ignore[arg-type]
            pr = f"{100 * float(r['profile']):7.2f}" if "profile" in r else f"{'-':>7}"  # type: ignore[arg-type]
            print(f"{subj.name:>7} {variant:>9} {lm} {pr} {float(r['time']):5.1f}  "  # type: ignore[arg-type]
                  f"{str(r['status'])[:160]}", flush=True)  # fmt: skip
    ok = True
    print("\nper variant over the subjects: fitted, mean landmarks % IOD (original's), mean "
          "profile % head, worst landmark subject")  # fmt: skip
    for variant in variants:
        got = {s: r[variant] for s, r in rows.items()}
        fitted = {s: r for s, r in got.items() if r["status"] == "ok"}
        base = [float(rows[s]["original"]["landmarks"]) for s in fitted  # type: ignore[arg-type]
                if "landmarks" in rows[s]["original"]]  # fmt: skip
        lms = [float(r["landmarks"]) for r in fitted.values()]  # type: ignore[arg-type]
        prs = [float(r["profile"]) for r in fitted.values()]  # type: ignore[arg-type]
        worst = max(fitted.items(), key=lambda kv: float(kv[1]["landmarks"]), default=None)  # type: ignore[arg-type]
        for s, r in fitted.items():
            ref = rows[s]["original"].get("landmarks")
            if ref is not None and float(r["landmarks"]) > 2 * float(ref) + 0.02:  # type: ignore[arg-type]
                ok = False
        ok = ok and len(fitted) == len(got)
        print(f"{variant:>9}: {len(fitted)}/{len(got)}"
              + (f"  {100 * np.mean(lms):5.2f} ({100 * np.mean(base):5.2f})"
                 f"  {100 * np.nanmean(prs):5.2f}" if lms else "")
              + (f"  worst {worst[0]} {100 * float(worst[1]['landmarks']):.2f}"  # type: ignore[arg-type]
                 if worst else ""))  # fmt: skip
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
