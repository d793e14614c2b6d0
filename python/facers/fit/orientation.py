"""Stage 2a of the fit: what each photo shows, checked against the view it is given as.

Before any keypoint is looked for, each photo is examined (:func:`examine_photo`): a front when
OpenCV's frontal-face cascade finds a face with an eye in each half, else a profile, facing the
way its skin says (:func:`facers.fit.side_keypoints.profile_facing`: the face's edge of a
profile is skin, the back of the head hair; the silhouette's shape decides where it is
unambiguous). The user's keypoints say it instead where they can (a front's four eye corners, a
profile's nose tip and back of head). :func:`orient` is the stage: the three photos' typed
:class:`Orientation` (what each shows; ``swapped``, ``mirrored``, ``misplaced``, ``ok``) and,
when it is not ok, an :class:`OrientationError` that says what each wrong photo was seen to show
and names ``fix_orientation=True`` / ``--fix-orientation`` (``facers fit`` exits with status
2); with that option, each photo is used for the view it shows instead (a second profile facing
the same way is mirrored; the user's points move with their photo) and the fit warns
(:class:`facers.fit.keypoints.OrientationWarning`). One front and two profiles are needed: two
fronts are refused either way.

Measured on frll50 (``benches/eval_orientation.py``, all 50, 2026-12-23): the photos in order
accepted without a rearrangement 50/50; left and right swapped, a profile given as the front,
the front given as the right profile, one profile given twice and all three rotated refused
50/50 each, the message naming the option; the swapped, exchanged and rotated orders
rearranged to the photos in order by ``fix_orientation`` 50/50. (Before, the orientation was
read from the detected nose tip and back of head after detection: 6 of the 50 correct pairs
were read as swapped or mirrored: 003, 009, 013, 016, 026, 104.)
"""

from __future__ import annotations

from collections.abc import Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from types import MappingProxyType
from typing import Any

import numpy as np

from ..errors import InputError
from ..projection import PHOTO_VIEWS, SIDE_VIEWS
from .front_keypoints import _find_eyes
from .keypoints import Point
from .photos import NoFaceError, Photo, PhotoInput, Photos, as_photo, load_photos
from .side_keypoints import ProfileFacing, photo_facing

__all__ = [
    "Orientation",
    "OrientationError",
    "Oriented",
    "PhotoView",
    "check_orientation",
    "deciding_points",
    "examine_photo",
    "orient",
]

EYE_NAMES = ("right_eye_outer", "right_eye_inner", "left_eye_inner", "left_eye_outer")


class OrientationError(InputError):
    """The photos do not show what their names say: left and right swapped, a side photo
    mirrored, a profile given as the front or a front as a profile.

    Attributes
    ----------
    orientation : Orientation
        What each photo was seen to show (:func:`orient`).
    """

    def __init__(self, message: str, orientation: Orientation) -> None:
        super().__init__(message)
        self.orientation = orientation


@dataclass(frozen=True)
class PhotoView:
    """What one photo shows (:func:`examine_photo`).

    Attributes
    ----------
    kind : {"front", "profile"}
        A frontal face, or a profile.
    facing : ProfileFacing or None
        For a profile, which way its nose points and why (None for a front).
    frontal_face : bool
        Whether OpenCV's frontal-face cascade found a face with an eye in each half (what makes
        a photo a front).
    source : {"detected", "user"}
        ``"user"`` when the user's keypoints said it (a front's eye corners; a profile's nose tip
        and back of head).
    """

    kind: str
    facing: ProfileFacing | None
    frontal_face: bool
    source: str = "detected"

    @property
    def nose(self) -> str | None:
        """The image side a profile's nose points to (None for a front)."""
        return self.facing.nose if self.facing is not None else None

    def describe(self) -> str:
        """What was seen, as a phrase."""
        if self.kind == "front":
            why = "the keypoints given" if self.source == "user" else "a face with both eyes found"
            return f"a frontal face ({why})"
        assert self.facing is not None
        if self.source == "user":
            return (
                f"a profile, the nose pointing to the image's {self.facing.nose} (keypoints given)"
            )
        return f"a profile: {self.facing.describe()}"

    def to_json(self) -> dict[str, Any]:
        """A JSON-serializable summary (the fit report's ``"orientation"``)."""
        out: dict[str, Any] = {"kind": self.kind, "source": self.source}
        if self.facing is not None:
            out.update(nose=self.facing.nose, by=self.facing.by, skin=list(self.facing.skin))
            if self.facing.grain is not None:
                out["grain"] = list(self.facing.grain)
        return out


def examine_photo(photo: PhotoInput) -> PhotoView:
    """What a photo shows: a frontal face, or a profile facing left or right (cached with the
    photo).

    A photo is a front when OpenCV's frontal-face cascade finds a face with an eye in each
    half (all 50 fronts of frll50, none of its 100 profiles: the cascade does find a "face" in
    10 profiles, never with two eyes); otherwise it is a profile, and
    :func:`facers.fit.side_keypoints.profile_facing` says which way it faces.

    Raises
    ------
    NoFaceError
        A profile without a silhouette (see :func:`facers.fit.photos.segment_foreground`).
    """
    p = as_photo(photo)
    face, boxes, _ = p.derived("front_eyes", lambda _: _find_eyes(p))
    if face is not None and all(b is not None for b in boxes):
        return PhotoView("front", None, True)
    return PhotoView("profile", photo_facing(p), face is not None)


def deciding_points(role: str, user: Mapping[str, Point]) -> tuple[tuple[str, Point], ...]:
    """The user's points for ``role``'s photo that say which view it shows (what
    :func:`orient` reads of them): a front's four eye corners, a profile's nose tip and back of
    head, when all are given; else none."""
    names = EYE_NAMES if role == "front" else ("nose_tip", "back_of_head")
    if not all(n in user for n in names):
        return ()
    return tuple((n, user[n]) for n in names)


def _user_view(user: Mapping[str, Point], role: str) -> PhotoView | None:
    """What the user's keypoints for ``role``'s photo say it shows, if they say: a front's eye
    corners, a profile's nose tip and back of head (checked already)."""
    if role == "front" and all(n in user for n in EYE_NAMES):
        return PhotoView("front", None, False, "user")
    if role != "front" and "nose_tip" in user and "back_of_head" in user:
        side = "left" if user["nose_tip"][0] < user["back_of_head"][0] else "right"
        return PhotoView(
            "profile", ProfileFacing(side, (0.0, 0.0), (0.0, 0.0), "user"), False, "user"
        )
    return None


@dataclass(frozen=True)
class Orientation:
    """What the three photos show against the views they were given as
    (:func:`check_orientation`).

    Attributes
    ----------
    seen : dict of str to PhotoView
        Per argument (``"front"``, ``"left"``, ``"right"``): what its photo shows.
    assignment : mapping of str to (str, bool), or None
        For each view, the argument whose photo shows it and whether that photo must be
        mirrored: what ``fix_orientation=True`` uses (the identity when :attr:`ok`). None when
        no assignment exists (not one front and two profiles).
    fixed : bool
        The fit used the photos rearranged by :attr:`assignment` (``fix_orientation``).
    """

    seen: Mapping[str, PhotoView]
    assignment: Mapping[str, tuple[str, bool]] | None
    fixed: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "seen", MappingProxyType(dict(self.seen)))
        if self.assignment is not None:
            object.__setattr__(self, "assignment", MappingProxyType(dict(self.assignment)))

    @property
    def misplaced(self) -> tuple[str, ...]:
        """The arguments whose photo is not the kind of view their name says: a profile given
        as the front, a front given as a side."""
        return tuple(
            v for v in PHOTO_VIEWS if self.seen[v].kind != ("front" if v == "front" else "profile")
        )

    @property
    def swapped(self) -> bool:
        """Left and right photos show each other's side (both profiles, each facing the other's
        way)."""
        sides = [self.seen[v] for v in SIDE_VIEWS]
        return all(p.kind == "profile" for p in sides) and [p.nose for p in sides] == [
            "right",
            "left",
        ]

    @property
    def mirrored(self) -> tuple[str, ...]:
        """The side arguments holding a profile that faces the wrong way, where the two do not
        simply swap (both profiles facing the same way: one is mirrored or the same side twice)."""
        if self.swapped:
            return ()
        return tuple(
            v for v in SIDE_VIEWS if self.seen[v].kind == "profile" and self.seen[v].nose != v
        )

    @property
    def ok(self) -> bool:
        """Every photo shows the view its name says."""
        return not (self.misplaced or self.swapped or self.mirrored)

    def describe(self) -> str:
        """What is wrong and what was seen (empty when :attr:`ok`)."""
        if self.ok:
            return ""
        want = {
            "front": "a frontal face",
            "left": "the subject's left cheek, the nose pointing to the image's left",
            "right": "the subject's right cheek, the nose pointing to the image's right",
        }
        if self.misplaced:
            return "; ".join(
                f"the {v} photo shows {self.seen[v].describe()}, not "
                + ("a frontal face" if v == "front" else "a profile")
                for v in self.misplaced
            )
        if self.swapped:
            return (
                f"left and right photos look swapped: the left photo shows "
                f"{self.seen['left'].describe()}, the right photo "
                f"{self.seen['right'].describe()}; the left photo must show {want['left']}"
            )
        return "; ".join(
            f"the {v} photo looks mirrored: it shows {self.seen[v].describe()}; it must show "
            f"{want[v]}"
            for v in self.mirrored
        )

    def fix(self) -> str:
        """What ``fix_orientation=True`` does, as a phrase (empty when :attr:`ok`)."""
        if self.ok or self.assignment is None:
            return ""
        parts = []
        for view, (arg, flip) in self.assignment.items():
            if arg != view or flip:
                parts.append(f"the {arg} photo{' mirrored' if flip else ''} as the {view} view")
        return "using " + ", ".join(parts)

    def message(self) -> str | None:
        """What the fit did about a wrong orientation (``fix_orientation``), one sentence; None
        when the photos were used as given."""
        if not self.fixed:
            return None
        return f"{self.describe()}; fixed ({self.fix()})"

    def to_json(self) -> dict[str, Any]:
        """A JSON-serializable record (the fit report's ``"orientation"``)."""
        return {
            "fixed": self.fixed,
            "seen": {v: p.to_json() for v, p in self.seen.items()},
            "assignment": None
            if self.assignment is None
            else {v: {"photo": a, "mirrored": f} for v, (a, f) in self.assignment.items()},
            "swapped": self.swapped,
            "mirrored": list(self.mirrored),
            "misplaced": list(self.misplaced),
        }


def _assign(seen: Mapping[str, PhotoView]) -> dict[str, tuple[str, bool]] | None:
    """Which photo shows which view (and whether mirrored): the one front is the front; of the
    two profiles, the one facing left is the left view, the other the right; if both face the
    same way, the one given as that side keeps it (else the first given) and the other is
    mirrored. None unless there is one front and two profiles."""
    fronts = [v for v in PHOTO_VIEWS if seen[v].kind == "front"]
    profiles = [v for v in PHOTO_VIEWS if seen[v].kind == "profile"]
    if len(fronts) != 1 or len(profiles) != 2:
        return None
    out = {"front": (fronts[0], False)}
    a, b = profiles
    side = str(seen[a].nose)
    if seen[b].nose != side:
        out[side], out[str(seen[b].nose)] = (a, False), (b, False)
        return out
    kept = b if b == side else a
    out[side] = (kept, False)
    out["right" if side == "left" else "left"] = (b if kept == a else a, True)
    return out


@dataclass(frozen=True)
class Oriented:
    """Stage 2a's result.

    Attributes
    ----------
    orientation : Orientation
    photos : Photos
        Each view's photo as the fit uses it: as passed, or rearranged (and mirrored) by the
        orientation's assignment (``fix_orientation``).
    notes : tuple of str
        What was done beyond the orientation's message (keypoints left out).
    """

    orientation: Orientation
    photos: Photos
    notes: tuple[str, ...] = ()

    def points(self, user: Mapping[str, Mapping[str, Point]]) -> dict[str, dict[str, Point]]:
        """The user's points (by the argument they were given for) as points of each view's
        photo as used: moved, and mirrored, with their photo; points given for a front used as
        a profile, or the reverse, are left out (they name another view's points)."""
        assignment = self.orientation.assignment if self.orientation.fixed else None
        if assignment is None:
            return {v: dict(user.get(v) or {}) for v in PHOTO_VIEWS}
        out: dict[str, dict[str, Point]] = {}
        for view, (arg, flip) in assignment.items():
            pts = dict(user.get(arg) or {})
            if (arg == "front") != (view == "front"):
                pts = {}
            elif flip:
                w = self.photos[view].shape[1]
                pts = {k: (w - 1 - float(p[0]), float(p[1])) for k, p in pts.items()}
            out[view] = pts
        return out


def _seen(photos: Photos, user: Mapping[str, Mapping[str, Point]]) -> dict[str, PhotoView]:
    """What each photo shows: the user's points' say, else :func:`examine_photo`; the photos
    examined in threads (OpenCV's cascades and segmentation release the GIL). The first
    photo in the views' order that cannot be examined is the error raised."""
    given = {v: _user_view(user.get(v) or {}, v) for v in PHOTO_VIEWS}
    todo = [v for v in PHOTO_VIEWS if given[v] is None]

    def examine(v: str) -> PhotoView | Exception:
        try:
            return examine_photo(photos[v])
        except Exception as exc:  # raised below, in the views' order
            return exc

    if len(todo) > 1:
        with ThreadPoolExecutor(max_workers=len(todo)) as pool:
            found = dict(zip(todo, pool.map(examine, todo), strict=True))
    else:
        found = {v: examine(v) for v in todo}
    seen: dict[str, PhotoView] = {}
    for v in PHOTO_VIEWS:
        got = given[v] or found[v]
        if isinstance(got, NoFaceError):
            raise NoFaceError(f"{v}: {got}") from None
        if isinstance(got, Exception):
            raise got
        seen[v] = got
    return _as_named(seen, photos)


def _as_named(seen: dict[str, PhotoView], photos: Photos) -> dict[str, PhotoView]:
    """``seen`` with a lone profile that faces against its name on evidence that is not
    decisive (:attr:`ProfileFacing.decisive`: a grey photo of curls or a bun) taken to face
    as named, when the other profile faces as its name says: a mirrored photo is rare, and the
    silhouette's shape alone is no evidence (it points the wrong way for 17 of frll50's 100
    profiles, at protrusion ratios up to 3.9). Two profiles that both face against their names
    are still swapped, and the same photo given as both profiles is still one mirrored."""
    if photos.left.digest == photos.right.digest:
        return seen
    against = [v for v in SIDE_VIEWS if seen[v].kind == "profile" and seen[v].nose not in (None, v)]
    if len(against) != 1:
        return seen
    v = against[0]
    other = seen["right" if v == "left" else "left"]
    facing = seen[v].facing
    if facing is None or facing.decisive or other.kind != "profile":
        return seen
    named = ProfileFacing(v, facing.skin, facing.protrusion, facing.by, False, facing.grain)
    return {**seen, v: PhotoView("profile", named, seen[v].frontal_face, seen[v].source)}


def orient(photos: Photos, user: Mapping[str, Mapping[str, Point]], fix: bool) -> Oriented:
    """Stage 2a (module docstring): each photo examined, the three checked against their views;
    refused with :class:`OrientationError` when they are not what their names say, unless
    ``fix`` (then rearranged).

    Raises
    ------
    OrientationError
        The photos do not show the views they are given as (and ``fix`` is false, or they
        cannot be rearranged: not one front and two profiles).
    NoFaceError
        A profile without a silhouette.
    """
    seen = _seen(photos, user)
    orientation = Orientation(seen, _assign(seen))
    if orientation.ok:
        return Oriented(orientation, photos)
    what = orientation.describe()
    if orientation.assignment is None:
        raise OrientationError(
            f"{what}; fix_orientation=True (--fix-orientation) cannot rearrange these: facers "
            "needs one frontal photo and two profiles",
            orientation,
        )
    if not fix:
        if orientation.misplaced:
            todo = "use each photo as the view it shows"
        elif orientation.swapped:
            todo = "swap them"
        else:
            todo = "mirror " + ("it" if len(orientation.mirrored) == 1 else "them")
        raise OrientationError(
            f"{what}. Give each photo as the view it shows, or pass fix_orientation=True "
            f"(--fix-orientation on the command line) to {todo}",
            orientation,
        )
    used: dict[str, Photo] = {}
    dropped = []
    for view, (arg, flip) in orientation.assignment.items():
        photo = photos[arg]
        if flip:
            photo = Photo.of(np.ascontiguousarray(photo.image[:, ::-1]))
        if user.get(arg) and (arg == "front") != (view == "front"):
            dropped.append(arg)
        used[view] = photo
    notes: tuple[str, ...] = ()
    if dropped:
        notes = (f"the keypoints given for the {' and '.join(dropped)} photo were left out "
                 "(they name another view's points)",)  # fmt: skip
    fixed = Orientation(seen, orientation.assignment, fixed=True)
    return Oriented(fixed, Photos(**used), notes)


def check_orientation(
    front: PhotoInput,
    left: PhotoInput,
    right: PhotoInput,
    *,
    user: Mapping[str, Mapping[str, Point]] | None = None,
) -> Orientation:
    """What the three photos (paths, arrays or :class:`Photo`\\ s) show against the views they
    are given as (:func:`examine_photo`; ``user``: checked user points by view, which decide a
    view where they can). Refuses nothing: :func:`orient` does."""
    photos = load_photos(front, left, right)
    seen = _seen(photos, user or {})
    return Orientation(seen, _assign(seen))
