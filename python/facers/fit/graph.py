"""The fit as a graph of stages: :class:`Fit` keeps every stage's result, keyed by what it was
computed from, and re-runs only what an edit invalidates (after Dask's task graph).

Each stage is a pure function of typed results (:data:`STAGES`, in order)::

    photos ─► orientation ─► detect (per view) ─► keypoints ─► normalize ─► pose ─► align
           ─► constraints ─► deformation ─► hair ─► face ─► texture ─► result

A stage's **key** is its name with the keys of its inputs and the options it reads (the photos
by their content digest, the user's keypoints of the views it uses, the head and the detector
by identity). :meth:`Fit.run` walks the stages in order and recomputes a stage only when its
key differs from the one its cached result was computed with; so after
:meth:`Fit.set_keypoint` on the front photo, the profiles' detections are reused, and what is
derived from the pixels alone (segmentation, face boxes, the normalized front photo's
silhouette) comes from the photos' content cache (:meth:`facers.fit.photos.Photo.derived`).
A re-run gives exactly what a fresh fit with the same inputs gives.

Independent work runs in threads (OpenCV, numpy and the Rust kernels release the GIL): the
three views' detections, on the photos as passed, run while the orientation stage examines
them (kept when it finds each photo the view it is given as, the usual case; dropped when it
rearranges or refuses them), the examinations and the silhouette passes per view, and the
normalized photos' silhouettes from the pose stage on.

A new stage (a statistical shape prior between ``constraints`` and ``deformation``, say) is a
name in :data:`STAGES`, a key in :meth:`Fit._keys` made of its inputs' keys and the options it
reads, and a branch of :meth:`Fit._run_stage` calling its pure function (the deformation takes
the prior's mesh as ``base``).
"""

from __future__ import annotations

import contextlib
import math
import os
import threading
import time
import warnings
from collections.abc import Iterator, Mapping
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from ..errors import InputError
from ..face import Face
from ..head import Head, load_generic
from ..projection import PHOTO_VIEWS, check_view
from .align import Aligned, align
from .constraints import Constrained, constrain
from .deformation import Deformed, deform_mesh
from .hair import Haired, grow_hair
from .keypoints import (
    Detected,
    KeypointsError,
    OrientationWarning,
    Point,
    detect_view,
    find_keypoints,
    load_keypoints,
    point_names,
)
from .normalize import normalize
from .options import FitOptions
from .orientation import Oriented, deciding_points, orient
from .photos import Photo, PhotoInput, Photos, load_photos
from .pose import pose
from .report import fit_report
from .texture import Textured, prepare_texture, texture_face

__all__ = ["STAGES", "Fit", "customize"]

#: The stages of a fit, in order (:meth:`Fit.result` takes these names).
STAGES = (
    "photos", "orientation", "detect_front", "detect_left", "detect_right", "keypoints",
    "normalize", "pose", "align", "constraints", "deformation", "hair", "face", "texture",
    "result",
)  # fmt: skip


class _Same:
    """A key part compared by identity (a head, a detector): equal only to itself."""

    __slots__ = ("obj",)

    def __init__(self, obj: Any) -> None:
        self.obj = obj

    def __eq__(self, other: object) -> bool:
        return isinstance(other, _Same) and other.obj is self.obj

    def __hash__(self) -> int:
        return id(self.obj)


def _check_head(head: Any) -> Head:
    if head is None:
        return load_generic()
    if not isinstance(head, Head):
        raise InputError(
            f"head: expected a facers.Head (facers.load_generic() or facers.load_head), got "
            f"{type(head).__name__} {head!r:.60}"
        )
    return head


def _check_point(view: str, name: str, point: Any) -> Point:
    if name not in point_names(view):
        raise KeypointsError(
            f"keypoints: {view}: unknown keypoint {name!r}; expected one of "
            f"{', '.join(point_names(view))}"
        )
    try:
        col, row = float(point[0]), float(point[1])
        ok = len(point) == 2 and math.isfinite(col) and math.isfinite(row)
    except (TypeError, ValueError, IndexError):
        ok = False
    if not ok:
        raise KeypointsError(
            f"keypoints: {view}: {name}: expected [col, row], two finite numbers, got {point!r}"
        )
    return col, row


class Fit:
    """A fit of the generic head to three photos, stage by stage, that re-runs only what an
    edit changes (module docstring).

    Parameters
    ----------
    front, left, right : path, (H, W, 3) uint8 array or facers.fit.photos.Photo
        The front photo and the profiles of the subject's left (nose pointing to the image's
        left) and right side (SPEC §0). Read (and checked) here.
    keypoints : JSON path or dict, optional
        User keypoints overriding the automatic ones (format in :mod:`facers.fit.keypoints`).
    head : Head, optional
        The generic head to customize (default :func:`facers.load_generic`).
    options : FitOptions, optional
        Every option (default: the defaults); ``**flat`` changes single options by name
        (:mod:`facers.fit.options`: ``sigma=0.08``, ``texture=False`` …).

    Examples
    --------
    >>> fit = facers.Fit("f.jpg", "l.jpg", "r.jpg")             # doctest: +SKIP
    >>> face = fit.face                                          # the whole fit, ~3 s
    >>> fit.set_keypoint("front", "chin", (652.0, 970.0))        # a corrected chin
    >>> face = fit.run()                                         # re-runs from the keypoints
    >>> fit.result("keypoints").keypoints["front"]["chin"]       # each stage's typed result
    (652.0, 970.0)

    Notes
    -----
    A Fit may be used from several threads (its methods hold a lock) and kept for as long as
    a process lives (a studio). The Faces it returns are shared with its cache: copy one
    before changing it in place.
    """

    def __init__(
        self,
        front: PhotoInput,
        left: PhotoInput,
        right: PhotoInput,
        *,
        keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
        head: Head | None = None,
        options: FitOptions | None = None,
        **flat: Any,
    ) -> None:
        self._lock = threading.RLock()
        self._options = FitOptions.of(options, **flat)
        self._head = _check_head(head)
        user = load_keypoints(keypoints)
        self._user: dict[str, dict[str, Point]] = {
            v: {k: _check_point(v, k, p) for k, p in user.get(v, {}).items()} for v in PHOTO_VIEWS
        }
        t0 = time.perf_counter()
        self._photos = load_photos(front, left, right)
        self._memo: dict[str, tuple[Any, Any]] = {}
        self._timings: dict[str, float] = {"photos": time.perf_counter() - t0}
        self._photos_seconds = self._timings["photos"]

    # ----------------------------------------------------------------------------------------
    # Inputs

    @property
    def photos(self) -> Photos:
        """The photos as given (stage 1's result)."""
        return self._photos

    @property
    def head(self) -> Head:
        """The generic head being customized."""
        return self._head

    @property
    def options(self) -> FitOptions:
        """The current options."""
        return self._options

    @property
    def keypoints(self) -> dict[str, dict[str, Point]]:
        """The user's keypoints (original photo pixels, as passed), by view (a copy)."""
        with self._lock:
            return {v: dict(p) for v, p in self._user.items()}

    def set_keypoint(self, view: str, name: str, point: tuple[float, float] | None) -> None:
        """Give (or, with None, take back) the user's keypoint ``name`` of ``view`` at
        ``(col, row)`` in the photo's pixels; the next :meth:`run` re-runs from that view's
        detection on. (Checked against the photo then: a point outside it raises there.)"""
        check_view(view)
        with self._lock:
            points = dict(self._user[view])
            if point is None:
                points.pop(name, None)
                if name not in point_names(view):
                    _check_point(view, name, (0.0, 0.0))
            else:
                points[name] = _check_point(view, name, point)
            self._user = {**self._user, view: points}

    def set_keypoints(self, keypoints: str | os.PathLike[str] | Mapping[str, Any] | None) -> None:
        """Replace all the user's keypoints (a JSON path or dict as ``keypoints`` of the
        constructor; None: none)."""
        user = load_keypoints(keypoints)
        checked = {
            v: {k: _check_point(v, k, p) for k, p in user.get(v, {}).items()} for v in PHOTO_VIEWS
        }
        with self._lock:
            self._user = checked

    def set_options(self, options: FitOptions | None = None, **flat: Any) -> None:
        """Replace the options (``options``, default the current ones) and change single ones
        by name (``fit.set_options(sigma=0.08)``)."""
        with self._lock:
            self._options = FitOptions.of(options if options is not None else self._options,
                                          **flat)  # fmt: skip

    # ----------------------------------------------------------------------------------------
    # Results

    def run(self) -> Face:
        """Run the stages whose inputs changed; return the fitted face (textured unless the
        ``texture`` option is False). The same Face object while nothing changes."""
        return self.result("result")  # type: ignore[no-any-return]

    @property
    def face(self) -> Face:
        """:meth:`run`."""
        return self.run()

    @property
    def timings(self) -> dict[str, float]:
        """Seconds each stage took when it last ran (a stage reused from the cache does not
        count again). Stages run at once overlap: the views' detections run while the
        orientation stage runs (:meth:`result`), and the deformation's silhouettes are computed
        from the pose stage on, so the figures do not add up to the fit's time."""
        with self._lock:
            return dict(self._timings)

    def stale(self) -> list[str]:
        """The stages the next :meth:`run` would compute (without running any)."""
        with self._lock:
            keys = self._keys()
            return [s for s in STAGES[1:] if self._memo.get(s, (None,))[0] != keys[s]]

    def result(self, stage: str) -> Any:
        """The typed result of ``stage`` (:data:`STAGES`), running what it needs:
        ``"photos"`` :class:`Photos`, ``"orientation"``
        :class:`facers.fit.orientation.Oriented`, ``"detect_front"`` … :class:`Keypoints`,
        ``"keypoints"``
        :class:`Detected`, ``"normalize"`` :class:`Normalized`, ``"pose"`` :class:`Posed`,
        ``"align"`` :class:`Aligned`, ``"constraints"`` :class:`Constrained`,
        ``"deformation"`` :class:`Deformed`, ``"face"`` the untextured Face, ``"texture"``
        :class:`Textured` (None without a texture), ``"result"`` the Face."""
        if stage not in STAGES:
            raise InputError(f"stage: expected one of {', '.join(STAGES)}, got {stage!r}")
        if stage == "photos":
            return self._photos
        with self._lock, _one_blas_thread():
            keys = self._keys()
            wanted = STAGES[1 : STAGES.index(stage) + 1]
            if "orientation" in wanted and self._stale("orientation", keys["orientation"]):
                # the photos each view's detection runs on come from it: the keys after it
                self._orient(keys, [s for s in wanted if s.startswith("detect_")])
                keys = self._keys()
            detect = [s for s in wanted if s.startswith("detect_") and self._stale(s, keys[s])]
            if len(detect) > 1:  # the views' detections are independent: in threads
                with ThreadPoolExecutor(max_workers=len(detect)) as pool:
                    list(pool.map(lambda s: self._compute(s, keys[s]), detect))
            for name in wanted:
                self._compute(name, keys[name])
            return self._memo[stage][1]

    # ----------------------------------------------------------------------------------------
    # The graph

    def _keys(self) -> dict[str, Any]:
        o, photos, user = self._options, self._photos, self._user
        detector = _Same(o.keypoints.detector)

        def points(view: str) -> tuple[tuple[str, Point], ...]:
            return tuple(sorted(user[view].items()))

        k: dict[str, Any] = {}
        # only the user's points that say which view a photo shows: a dragged chin re-runs no
        # examination
        deciding = tuple(deciding_points(v, user[v]) for v in PHOTO_VIEWS)
        k["orientation"] = ("orientation", photos.token, deciding, o.keypoints.fix_orientation)
        # each view's detection runs on the photo the orientation stage gave it (as passed
        # unless it rearranged them), with that photo's user points
        memo = self._memo.get("orientation")
        oriented: Oriented | None = memo[1] if memo and memo[0] == k["orientation"] else None
        for v in PHOTO_VIEWS:
            if oriented is None:
                k[f"detect_{v}"] = ("detect", v, photos[v].digest, points(v), detector)
                continue
            used = tuple(sorted(oriented.points(user)[v].items()))
            k[f"detect_{v}"] = ("detect", v, oriented.photos[v].digest, used, detector)
        k["keypoints"] = (
            "keypoints", k["orientation"], tuple(k[f"detect_{v}"] for v in PHOTO_VIEWS),
            tuple(points(v) for v in PHOTO_VIEWS), o.keypoints,
        )  # fmt: skip
        k["normalize"] = ("normalize", k["keypoints"], o.normalize)
        k["pose"] = ("pose", k["normalize"], _Same(self._head), o.pose)
        k["align"] = ("align", k["pose"], o.constraints.max_move)
        k["constraints"] = ("constraints", k["align"], o.constraints)
        k["deformation"] = ("deformation", k["constraints"], o.constraints, o.deformation)
        k["hair"] = ("hair", k["deformation"], o.hair)
        k["face"] = ("face", k["hair"])
        k["texture"] = ("texture", k["face"], o.texture)
        k["result"] = ("result", k["texture"])
        return k

    def _get(self, stage: str) -> Any:
        return self._memo[stage][1]

    def _stale(self, stage: str, key: Any) -> bool:
        cached = self._memo.get(stage)
        return cached is None or cached[0] != key

    def _compute(self, stage: str, key: Any) -> None:
        if not self._stale(stage, key):
            return
        t0 = time.perf_counter()
        value = self._run_stage(stage)
        self._timings[stage] = time.perf_counter() - t0
        self._memo[stage] = (key, value)
        if stage == "pose" and self._options.constraints.silhouettes:
            _prefetch_silhouettes(value.normalized.photos)
        if stage == "align":
            # the texture's layout, raster and the photos' silhouettes while the deformation
            # runs (queued behind the silhouettes above, which the deformation needs first)
            prepare_texture(value, self._options.texture, _PREFETCH)

    def _orient(self, keys: dict[str, Any], detect: list[str]) -> None:
        """The orientation stage and, at the same time in threads, the ``detect`` stages that
        are stale on the photos as passed: what they compute when the orientation finds every
        photo the view it is given as (the usual case; their keys are then the same). When
        the orientation rearranges the photos or refuses them, those detections are dropped
        (a detector's error among them too: only the orientation's counts)."""
        todo = [s for s in detect if self._stale(s, keys[s])]
        if not todo:
            self._compute("orientation", keys["orientation"])
            return

        def guess(stage: str) -> tuple[Any, float] | None:
            t0 = time.perf_counter()
            view = stage.removeprefix("detect_")
            try:
                kp = detect_view(self._options.keypoints.detector, self._photos[view], view,
                                 self._user[view])  # fmt: skip
            except Exception:  # the orientation stage's error counts; else it is raised again
                return None
            return kp, time.perf_counter() - t0

        pool = ThreadPoolExecutor(max_workers=len(todo))
        try:
            guesses = {s: pool.submit(guess, s) for s in todo}
            self._compute("orientation", keys["orientation"])
            oriented: Oriented = self._get("orientation")
            if oriented.orientation.fixed:
                return
            for s, future in guesses.items():
                got = future.result()
                if got is not None:
                    self._memo[s] = (keys[s], got[0])
                    self._timings[s] = got[1]
        finally:
            pool.shutdown(wait=False, cancel_futures=True)

    def _run_stage(self, stage: str) -> Any:
        o = self._options
        if stage == "orientation":
            oriented = orient(self._photos, self._user, o.keypoints.fix_orientation)
            message = oriented.orientation.message()
            if message is not None:
                _warn("; ".join((message, *oriented.notes)), OrientationWarning)
            return oriented
        if stage.startswith("detect_"):
            view = stage.removeprefix("detect_")
            oriented = self._get("orientation")
            points = oriented.points(self._user)[view]
            return detect_view(o.keypoints.detector, oriented.photos[view], view, points)
        if stage == "keypoints":
            detected = {v: self._get(f"detect_{v}") for v in PHOTO_VIEWS}
            oriented = self._get("orientation")
            user = oriented.points(self._user)
            return find_keypoints(oriented.photos, user, o.keypoints, detected, oriented)
        if stage == "normalize":
            return normalize(self._get("keypoints"), o.normalize)
        if stage == "pose":
            return pose(self._get("normalize"), self._head, o.pose)
        if stage == "align":
            return align(self._get("pose"), o.constraints.max_move)
        if stage == "constraints":
            return constrain(self._get("align"), o.constraints)
        if stage == "deformation":
            return deform_mesh(self._get("constraints"), o.constraints, o.deformation)
        if stage == "hair":
            deformed: Deformed = self._get("deformation")
            aligned: Aligned = self._get("align")
            photos = aligned.normalized.photos
            silhouettes = {v: photos[v].silhouette for v in PHOTO_VIEWS}
            return grow_hair(deformed.vertices, aligned.head, aligned.projection, silhouettes,
                             o.hair.hair, o.hair.hair_max)  # fmt: skip
        if stage == "face":
            return self._assemble()
        if stage == "texture":
            return texture_face(self._get("face"), o.texture)
        # "result": the face with its texture (a new Face: the untextured one stays cached)
        face: Face = self._get("face")
        textured: Textured | None = self._get("texture")
        if textured is None:
            return face
        out = Face(face, face.photos, face.projection, face.report,
                   prior_weights=face.prior_weights, hair=face.hair)  # fmt: skip
        out.report["timings_s"] = {**face.report["timings_s"],
                                   "texture": round(self._timings["texture"], 4)}  # fmt: skip
        return textured.apply(out)

    def _assemble(self) -> Face:
        detected: Detected = self._get("keypoints")
        constrained: Constrained = self._get("constraints")
        deformed: Deformed = self._get("deformation")
        haired: Haired = self._get("hair")
        aligned: Aligned = constrained.aligned
        timings = {"photos": self._photos_seconds}
        timings.update({s: self._timings.get(s, 0.0) for s in STAGES[1 : STAGES.index("face")]})
        report = fit_report(detected, constrained, deformed, timings)
        report["hair"] = dict(haired.figures)
        fitted = aligned.head.with_vertices(haired.vertices)
        weights = None if deformed.prior is None else deformed.prior.weights
        photos = aligned.normalized.photos.images()
        hair = haired.displacement if haired.mode != "none" else None
        return Face(fitted, photos, aligned.projection, report, prior_weights=weights,
                    hair=hair)  # fmt: skip


#: Threads that compute what a later stage will ask a photo's content cache for.
_PREFETCH = ThreadPoolExecutor(max_workers=len(PHOTO_VIEWS), thread_name_prefix="facers-prefetch")


def _prefetch_silhouettes(photos: Photos) -> None:
    """Start the normalized photos' silhouettes (:attr:`facers.fit.photos.Photo.silhouette`,
    what the deformation stage matches the outline to) while the stages before it run: the
    deformation then finds them cached, or waits for them. An error is left for the
    deformation stage to raise (it computes the silhouette again)."""

    def silhouette(photo: Photo) -> None:
        with contextlib.suppress(Exception):
            photo.silhouette  # noqa: B018

    for view in PHOTO_VIEWS:
        _PREFETCH.submit(silhouette, photos[view])


_BLAS: list[Any] = []


@contextmanager
def _one_blas_thread() -> Iterator[None]:
    """BLAS and LAPACK on one thread while a fit runs. The fit's systems are small (a few
    hundred unknowns: eq. 3's Cholesky factorizations, the background fits' least squares),
    where OpenBLAS's threads gain nothing and, on a busy machine, wait for each other: a
    200 × 200 Cholesky took 336 ms with two threads on this shared 2-core machine under load,
    0.2 ms with one (the results are the same, bit for bit). Sets the process's BLAS thread
    count for the duration (threadpoolctl)."""
    if not _BLAS:
        from threadpoolctl import ThreadpoolController

        _BLAS.append(ThreadpoolController())
    with _BLAS[0].limit(limits=1, user_api="blas"):
        yield


def _warn(message: str, category: type[Warning]) -> None:
    """Warn at the first caller outside facers (the user's line, not a stage's)."""
    import sys

    package = str(Path(__file__).resolve().parents[1])
    level, frame = 2, sys._getframe(1)
    while frame is not None and str(Path(frame.f_code.co_filename).resolve()).startswith(package):
        level += 1
        frame = frame.f_back  # type: ignore[assignment]
    warnings.warn(message, category, stacklevel=level)


def customize(
    front: PhotoInput,
    left: PhotoInput,
    right: PhotoInput,
    *,
    keypoints: str | os.PathLike[str] | Mapping[str, Any] | None = None,
    head: Head | None = None,
    options: FitOptions | None = None,
    **flat: Any,
) -> Face:
    """Customize the generic head to the person in three photos (SPEC §1): every stage of the
    fit (:class:`Fit`; ARCHITECTURE.md follows them), texture included.

    Parameters
    ----------
    front, left, right : path or (H, W, 3) uint8 array
        The front photo and the profiles of the subject's left (nose pointing to the image's
        left) and right side (SPEC §0). Grayscale and RGBA are accepted
        (:func:`facers.fit.photos.load_photo`).
    keypoints : JSON path or dict, optional
        User keypoints overriding the automatic ones (format in :mod:`facers.fit.keypoints`,
        an example in the README).
    head : Head, optional
        The generic head to customize (default :func:`facers.load_generic`).
    options : FitOptions, optional
        All options at once (:mod:`facers.fit.options`).
    **flat
        Single options by name, e.g. ``texture=False`` (no texture mosaic), ``sigma=0.08``,
        ``fix_orientation=True``, ``snake_lines=("side_contour",)``, ``detector=...``; the
        table in :mod:`facers.fit.options` lists them all.

    Returns
    -------
    Face
        Textured (``face.texture``, ``face.uv``, ``face.uv_triangles``) unless
        ``texture=False``. With ``fix_orientation=True`` photos that are not the views they
        are given as are rearranged first; :meth:`Face.project` then maps to each view's photo
        as used (``face.report["orientation"]``).

    Raises
    ------
    OrientationError
        The photos are not the views they are given as (left and right swapped, a side
        mirrored, a profile as the front or the reverse) and ``fix_orientation`` is false; the
        message says what each wrong photo shows (:mod:`facers.fit.orientation`).
    FacersError
        Unreadable or unusable photos, bad keypoints, a bad option (an InputError naming it).

    Warns
    -----
    OrientationWarning
        ``fix_orientation`` rearranged the photos.
    """
    return Fit(front, left, right, keypoints=keypoints, head=head, options=options,
               **flat).run()  # fmt: skip
