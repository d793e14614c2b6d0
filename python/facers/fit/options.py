"""The fit's options, declared once: one small frozen dataclass per stage, grouped in
:class:`FitOptions`.

Every option is a field with its default and an :class:`Spec` (what it means, its type and
range), after scikit-learn's declared parameters. Everything else is generated from these
declarations: the checks (a bad value is an :class:`facers.InputError` naming the option, at
construction), the keywords :func:`facers.customize` and :class:`facers.Fit` take (each
option's own name, e.g. ``customize(..., sigma=0.08)``), the flags of ``facers fit``
(:func:`cli_arguments`) and the fields of a ``facers batch`` fit job (:func:`json_value`).

============  ======================  ==========================================================
stage         options                 what they change
============  ======================  ==========================================================
keypoints     ``fix_orientation``,    use each photo as the view it shows (else refused); the
              ``detector``            keypoint detector (learned, heuristic; API: any object)
normalize     ``head_height``         the normalized head height in pixels
pose          ``pose``                pitch the generic head to the profiles' pose
constraints   ``landmarks``,          which keypoints constrain their landmarks; one bound for
              ``max_move``,           alignment, keypoints, snakes and silhouettes; the lines
              ``snake_lines``,        fitted by snakes, whether they constrain across the
              ``across_only``,        line only and start at the keypoints; ear registration;
              ``snake_anchors``,      silhouette matching and its passes; eq. 3's λ per source
              ``ears``,
              ``silhouettes``,
              ``silhouette_passes``,
              ``smoothing``
deformation   ``sigma``, ``affine``,  eq. 3's kernel width and affine part; the shape prior
              ``prior``,              and its mean (ICT's mean person as a mode, or the
              ``prior_mean``          generic head's modes alone)
hair          ``hair``, ``hair_max``  the hair layer over the skull (:mod:`facers.fit.hair`)
                                      and its bound
texture       ``texture``,            the texture (SPEC §2): whether to build it, how (the
              ``method``,             atlas or the paper's mosaic), de-lighting (and a sheen),
              ``delight``, ``sheen``, the mosaic's side-photo row warps
              ``warp``
============  ======================  ==========================================================
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from ..errors import InputError
from ..head import FEATURE_LINE_NAMES
from ..landmarks_fit import LearnedDetector
from .constraints import SMOOTHING, SNAKE_LINES
from .hair import HAIR_MODES
from .heuristic import HeuristicDetector
from .keypoints import KeypointDetector

__all__ = [
    "ConstraintOptions",
    "DeformOptions",
    "FitOptions",
    "HairOptions",
    "KeypointOptions",
    "NormalizeOptions",
    "PoseOptions",
    "Spec",
    "TextureOptions",
    "cli_arguments",
    "json_value",
    "option_names",
]


@dataclass(frozen=True)
class Spec:
    """The declaration of one option besides its default.

    Attributes
    ----------
    help : str
        What it does (one line; the CLI's help and the batch schema show it).
    kind : str
        ``"bool"``, ``"int"``, ``"float"``, ``"choice"``, ``"names"`` (a tuple of strings),
        ``"smoothing"`` (a number or a mapping of numbers) or ``"object"`` (API only).
    low, high : float, optional
        Inclusive bounds of an int or float (``low_open``: ``low`` excluded).
    nullable : bool
        None is allowed (a default computed from the photos).
    choices : tuple
        The values of a ``"choice"``.
    words : mapping of str -> value, optional
        The CLI's words for a choice's values (``--delight auto|on|off``).
    flag : str, optional
        The CLI flag, if not ``--name`` (``--no-name`` for options on by default).
    metavar : str, optional
    cli : bool
        Whether ``facers fit`` and ``facers batch`` take it.
    off : str, optional
        The help of the ``--no-name`` flag of an option on by default.
    """

    help: str
    kind: str
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    nullable: bool = False
    choices: tuple[Any, ...] = ()
    words: Mapping[str, Any] | None = None
    flag: str | None = None
    metavar: str | None = None
    cli: bool = True
    off: str | None = None

    def check(self, name: str, value: Any) -> Any:
        """``value`` checked and normalized (tuples for names, floats for numbers); an
        :class:`facers.InputError` naming ``name`` otherwise."""
        if value is None and self.nullable:
            return None
        kind = self.kind
        if kind == "bool":
            if not isinstance(value, bool):
                raise InputError(f"{name}: expected True or False, got {value!r}")
            return value
        if kind in ("int", "float"):
            return self._number(name, value)
        if kind == "choice":
            if not any(value is c or (type(value) is type(c) and value == c) for c in self.choices):
                raise InputError(
                    f"{name}: expected one of {', '.join(map(repr, self.choices))}, got {value!r}"
                )
            return value
        if kind == "names":
            if isinstance(value, str) or not all(isinstance(v, str) and v for v in value):
                raise InputError(f"{name}: expected a sequence of names, got {value!r}")
            return tuple(value)
        if kind == "smoothing":
            return _check_smoothing(value)
        return value

    def _number(self, name: str, value: Any) -> float | int:
        integer = self.kind == "int"
        what = "an integer" if integer else "a finite number"
        if integer:
            ok = isinstance(value, int) and not isinstance(value, bool)
        else:
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            ok = ok and math.isfinite(value)
        bounds = []
        if self.low is not None:
            bounds.append(f"{'>' if self.low_open else '>='} {self.low:g}")
        if self.high is not None:
            bounds.append(f"<= {self.high:g}")
        if ok and self.low is not None:
            ok = value > self.low if self.low_open else value >= self.low
        if ok and self.high is not None:
            ok = value <= self.high
        if not ok:
            also = " or None" if self.nullable else ""
            raise InputError(f"{name}: expected {what} {' and '.join(bounds)}{also}, got {value!r}")
        return int(value) if integer else float(value)


def option(default: Any, help: str, kind: str, **spec: Any) -> Any:
    """A dataclass field: an option with its default and :class:`Spec`."""
    return field(default=default, metadata={"spec": Spec(help, kind, **spec)})


def _check_smoothing(value: Any) -> float | Mapping[str, float]:
    """A number for every source, or a mapping overriding some of :data:`SMOOTHING`."""
    if isinstance(value, Mapping):
        unknown = sorted(set(value) - set(SMOOTHING))
        if unknown:
            raise InputError(
                f"smoothing: unknown source(s) {', '.join(unknown)}; expected some of "
                f"{', '.join(SMOOTHING)}"
            )
        checked = {k: _lambda(k, v) for k, v in {**SMOOTHING, **value}.items()}
        return MappingProxyType({k: checked[k] for k in value})
    try:
        ok = not isinstance(value, bool) and math.isfinite(float(value)) and float(value) >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(
            "smoothing: expected a number >= 0 (one λ for every source) or a mapping of λ per "
            f"source, got {value!r}"
        )
    return float(value)


def _lambda(name: str, value: Any) -> float:
    try:
        ok = not isinstance(value, bool) and math.isfinite(float(value)) and float(value) >= 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"smoothing: {name} must be a number >= 0, got {value!r}")
    return float(value)


class _Options:
    """What every stage's options share: the checks at construction, :meth:`replace`."""

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):  # type: ignore[arg-type]
            spec: Spec = f.metadata["spec"]
            object.__setattr__(self, f.name, spec.check(f.name, getattr(self, f.name)))
        self._check()

    def _check(self) -> None:
        """Checks across fields (none by default)."""

    def replace(self, **changes: Any) -> Any:
        """A copy with some options changed (checked)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


#: The image-processing detector (``--detector heuristic``; stateless: one object serves every
#: fit).
HEURISTIC_DETECTOR = HeuristicDetector()

#: The learned front detector (``--detector learned``; its model is read on first use, then
#: shared).
LEARNED_DETECTOR = LearnedDetector()

#: The default keypoint detector: the learned front view (the fitted landmarks of FRLL-50's
#: people 2.47 % of the inter-pupil distance off against 6.25 % with the heuristic front view,
#: cross-validated, ``benches/eval_landmarks_fit.py``), the heuristic profiles.
DEFAULT_DETECTOR = LEARNED_DETECTOR


@dataclass(frozen=True)
class KeypointOptions(_Options):
    """Options of the keypoint stage (:mod:`facers.fit.keypoints`)."""

    fix_orientation: bool = option(
        False, "use each photo as the view it shows when they are not what their names say "
        "(left and right swapped, a side mirrored, a profile as the front; else refused)", "bool",
    )  # fmt: skip
    detector: KeypointDetector = option(  # noqa: RUF009 (a stateless default, shared)
        DEFAULT_DETECTOR, "the keypoint detector: learned (the shipped landmark model for the "
        "front photo, facers.landmarks; image processing for the profiles) or heuristic (image "
        "processing for all three); in the API any object with detect(photo, view, user) "
        "(facers.fit.keypoints.KeypointDetector) or its word", "object",
        words=MappingProxyType({"learned": LEARNED_DETECTOR, "heuristic": HEURISTIC_DETECTOR}),
    )  # fmt: skip

    def _check(self) -> None:
        if isinstance(self.detector, str):  # the CLI's words work in the API too
            words = {"learned": LEARNED_DETECTOR, "heuristic": HEURISTIC_DETECTOR}
            if self.detector not in words:
                raise InputError(
                    f"detector: expected 'learned', 'heuristic' or a detector object, got "
                    f"{self.detector!r}"
                )
            object.__setattr__(self, "detector", words[self.detector])
        if not callable(getattr(self.detector, "detect", None)):
            raise InputError(
                "detector: expected an object with a detect(photo, view, user) method "
                f"(facers.fit.keypoints.KeypointDetector), got {type(self.detector).__name__}"
            )


@dataclass(frozen=True)
class NormalizeOptions(_Options):
    """Options of the normalization (:mod:`facers.fit.normalize`)."""

    head_height: float | None = option(
        None, "the normalized head height (top to chin) in pixels (default: the front "
        "photo's, which is then used as it is)", "float", low=16.0, high=16384.0,
        nullable=True, metavar="PX",
    )  # fmt: skip


@dataclass(frozen=True)
class PoseOptions(_Options):
    """Options of the pose stage (:mod:`facers.fit.pose`)."""

    pose: bool = option(
        True, "pitch the generic head to the profiles' pose (and turn profiles pitched "
        "differently to their mean) before fitting", "bool",
        off="keep the generic head's pose (no pitch to the profiles' pose)",
    )  # fmt: skip


@dataclass(frozen=True)
class ConstraintOptions(_Options):
    """Options of the constraints (:mod:`facers.fit.constraints`, :mod:`facers.fit.
    silhouettes`)."""

    landmarks: bool | str = option(
        True, "which keypoints constrain their landmarks: all of them (detected ones too far "
        "from their aligned landmark or from proportions left out), only the user's, or none",
        "choice", choices=(True, "user", False), words={"all": True, "user": "user",
        "none": False},
    )  # fmt: skip
    max_move: float | None = option(
        None, "one bound in normalized pixels for the alignment's keypoints, keypoint "
        "constraints, snake points and silhouette matches (default 0.1, 0.1, 0.04 and 0.04 of "
        "the head height)", "float", low=0.0, low_open=True, nullable=True, metavar="PX",
    )  # fmt: skip
    snake_lines: tuple[str, ...] = option(
        SNAKE_LINES, "feature lines fitted with snakes (SPEC §1.3.1), comma-separated, "
        "'none' for none; the default is the lines that measured better than none on FRLL-50 "
        "(facers.fit.constraints.SNAKE_LINES; e.g. eye_L,eye_R,side_contour)", "names",
        nullable=True, metavar="NAMES",
    )  # fmt: skip
    across_only: bool = option(
        True, "a snake point constrains only the component across its line", "bool",
        off="a snake point constrains both components its view sees",
    )  # fmt: skip
    snake_anchors: bool = option(
        True, "start a front line's snake where the keypoints put the line (eye, mouth "
        "corners, subnasale), not at eq. 1's projection; those points take the keypoints' rows",
        "bool", off="start the snakes at eq. 1's projection of their lines",
    )  # fmt: skip
    ears: bool = option(
        True, "register the ears in the profile photos (else they keep eq. 1's place)", "bool",
        off="do not register the ears in the profile photos (they keep eq. 1's place)",
    )  # fmt: skip
    mouth_corners: bool = option(
        True, "place the mouth corners' depth where each profile photo shows the end of the "
        "line between the lips (eq. 1's mouth is flat: each profile's lip line lands on the "
        "cheek at ±45°, a second lip line); a profile without a lip line darker than the skin "
        "above and below it keeps eq. 1's depth (facers.fit.side_keypoints.mouth_corner)",
        "bool", off="keep the mouth corners' depth from eq. 1 (flat: a second lip line on the "
        "cheek at ±45°)",
    )  # fmt: skip
    silhouettes: bool = option(
        True, "constrain the mesh's outline in each view by the photo's silhouette", "bool",
        off="do not constrain the fit by the photos' silhouettes",
    )  # fmt: skip
    silhouette_passes: int = option(
        1, "match the outline at least this many times, each against the previous pass's "
        "fit (more for a sparse profile)", "int", low=1, high=10, metavar="N",
    )  # fmt: skip
    smoothing: float | Mapping[str, float] | None = option(
        None, "eq. 3's smoothing λ ≥ 0 for every constraint (0: exact interpolation, as the "
        "paper), or per source (API and batch: user_keypoints, keypoints, silhouettes, ears, "
        "snakes); default 1 for measurements, 0.1 for the user's keypoints", "smoothing",
        nullable=True, metavar="LAMBDA",
    )  # fmt: skip

    def _check(self) -> None:
        if self.snake_lines is None:
            object.__setattr__(self, "snake_lines", SNAKE_LINES)
        unknown = sorted(set(self.snake_lines) - set(FEATURE_LINE_NAMES))
        if unknown:
            raise InputError(
                f"snake_lines: unknown feature line(s) {', '.join(unknown)}; the head has "
                f"{', '.join(sorted(FEATURE_LINE_NAMES))}"
            )

    def lambdas(self) -> dict[str, float]:
        """λ per constraint source (:data:`facers.fit.constraints.SOURCES`)."""
        if self.smoothing is None:
            return dict(SMOOTHING)
        if isinstance(self.smoothing, Mapping):
            return {k: float(v) for k, v in {**SMOOTHING, **self.smoothing}.items()}
        return dict.fromkeys(SMOOTHING, float(self.smoothing))


@dataclass(frozen=True)
class DeformOptions(_Options):
    """Options of eq. 3 (:mod:`facers.fit.deformation`)."""

    sigma: float | None = option(
        None, "σ of eq. 3 in model units (default 0.1 × the head's height)", "float", low=0.0,
        low_open=True, nullable=True,
    )  # fmt: skip
    affine: str = option(
        "none", "eq. 3's affine part: none (the kernel sum alone), least_squares, or exact (as "
        "the paper)", "choice", choices=("none", "least_squares", "exact"),
    )  # fmt: skip
    prior: str = option(
        "ict", "the statistical shape prior fitted to the constraints before eq. 3 "
        "(facers.prior): ict (ICT Face Model Light's identity modes) or none (eq. 3 on eq. 1's "
        "mesh, as the paper)", "choice", choices=("ict", "none"),
    )  # fmt: skip
    prior_mean: str = option(
        "ict", "the shape prior's mean (prior=ict): ict (ICT's mean person as one more mode, "
        "N(0, 1) like the others; measured better on FRLL-50 at +-45 deg, docs/measurements.md) "
        "or generic (ICT's modes about the generic head alone)", "choice",
        choices=("ict", "generic"),
    )  # fmt: skip


@dataclass(frozen=True)
class HairOptions(_Options):
    """Options of the hair layer (:mod:`facers.fit.hair`)."""

    hair: str = option(
        "hull", "the hair layer over the fitted skull: hull (the hair's volume from the "
        "photos' silhouettes, facers.fit.hair) or none (the skull as fitted)", "choice",
        choices=HAIR_MODES,
    )  # fmt: skip
    hair_max: float = option(
        1.0, "the largest hair thickness, a fraction of the skull's head height (head top to "
        "chin)",
        "float", low=0.0, high=1.0, metavar="FRACTION",
    )  # fmt: skip


@dataclass(frozen=True)
class TextureOptions(_Options):
    """Options of the texture stage (:mod:`facers.fit.texture`)."""

    texture: bool = option(
        True, "build the texture (SPEC §2)", "bool",
        off="skip the texture (SPEC §2; default: build it, NAME.texture.png)",
    )  # fmt: skip
    method: str = option(
        "atlas", "how the texture is made: each texel from the photo that sees it best, in a "
        "layout fixed for the head (atlas), or the paper's eye-corner mosaic (mosaic)",
        "choice", choices=("atlas", "mosaic"), flag="--texture-method",
    )  # fmt: skip
    delight: bool | None = option(
        None, "divide each photo's estimated light out of the texture: when the photos' "
        "shading disagrees (auto, default), always (on) or never (off)", "choice",
        choices=(None, True, False), nullable=True,
        words={"auto": None, "on": True, "off": False},
    )  # fmt: skip
    sheen: bool = option(
        True, "fit a sheen (a highlight that moves with the camera) in the photos' light, "
        "take it out of the de-lit texture and put it back in photo_light's renders (on "
        "FRLL-50 the 3/4 views' NCC 0.600 -> 0.608, dark skin's most, and the profiles' PSNR "
        "0.09 / 0.05 dB lower)", "bool",
        off="no sheen: the photos' light is ambient plus diffuse only",
    )  # fmt: skip
    warp: str = option(
        "cubic", "the mosaic's side-photo row warps between their control columns: a "
        "monotone cubic or the paper's piecewise-linear stretch (SPEC §2.1)", "choice",
        choices=("cubic", "linear"), flag="--side-warp",
    )  # fmt: skip


#: The stages' option groups, in the fit's order: FitOptions field → class.
GROUPS: Mapping[str, Any] = MappingProxyType({
    "keypoints": KeypointOptions, "normalize": NormalizeOptions, "pose": PoseOptions,
    "constraints": ConstraintOptions, "deformation": DeformOptions, "hair": HairOptions,
    "texture": TextureOptions,
})  # fmt: skip


@dataclass(frozen=True)
class FitOptions:
    """Every option of a fit, by stage. Build one from flat option names with :meth:`of`
    (``FitOptions.of(sigma=0.08, texture=False)``), or from the groups."""

    keypoints: KeypointOptions = field(default_factory=KeypointOptions)
    normalize: NormalizeOptions = field(default_factory=NormalizeOptions)
    pose: PoseOptions = field(default_factory=PoseOptions)
    constraints: ConstraintOptions = field(default_factory=ConstraintOptions)
    deformation: DeformOptions = field(default_factory=DeformOptions)
    hair: HairOptions = field(default_factory=HairOptions)
    texture: TextureOptions = field(default_factory=TextureOptions)

    def __post_init__(self) -> None:
        for group, cls in GROUPS.items():
            if not isinstance(getattr(self, group), cls):
                raise InputError(
                    f"options.{group}: expected a {cls.__name__}, got "
                    f"{type(getattr(self, group)).__name__}"
                )

    @classmethod
    def of(cls, options: FitOptions | None = None, /, **flat: Any) -> FitOptions:
        """``options`` (default: the defaults) with the options named in ``flat`` changed."""
        base = cls() if options is None else options
        if not isinstance(base, FitOptions):
            raise InputError(f"options: expected a FitOptions, got {type(base).__name__}")
        return base.replace(**flat)

    def replace(self, **flat: Any) -> FitOptions:
        """A copy with the options named in ``flat`` (their own names, :func:`option_names`)
        changed."""
        where = _groups_by_option()
        unknown = sorted(set(flat) - set(where))
        if unknown:
            raise InputError(
                f"unknown fit option(s) {', '.join(unknown)}; the options are {', '.join(where)}"
            )
        changes: dict[str, dict[str, Any]] = {}
        for name, value in flat.items():
            changes.setdefault(where[name], {})[name] = value
        groups = {g: getattr(self, g).replace(**c) for g, c in changes.items()}
        return dataclasses.replace(self, **groups)

    def items(self) -> Iterator[tuple[str, str, Any]]:
        """(group, option, value) of every option, in the fit's order."""
        for group in GROUPS:
            opts = getattr(self, group)
            for f in dataclasses.fields(opts):
                yield group, f.name, getattr(opts, f.name)

    def to_json(self) -> dict[str, Any]:
        """The options the CLI and batch take, by name (JSON values; the detector by name)."""
        out: dict[str, Any] = {}
        for _, name, value in self.items():
            if isinstance(value, Mapping):
                value = dict(value)
            elif isinstance(value, tuple):
                value = list(value)
            elif name == "detector":
                spec = _spec_of(name)
                value = _word(value, spec) or type(value).__name__
            out[name] = value
        return out


def _groups_by_option() -> dict[str, str]:
    return {f.name: g for g, cls in GROUPS.items() for f in dataclasses.fields(cls)}


def option_names(cli_only: bool = False) -> tuple[str, ...]:
    """Every option's name (``cli_only``: those ``facers fit`` and batch take), in order."""
    return tuple(name for name, _, spec in _specs() if spec.cli or not cli_only)


def _specs() -> Iterator[tuple[str, Any, Spec]]:
    for cls in GROUPS.values():
        for f in dataclasses.fields(cls):
            yield f.name, f.default, f.metadata["spec"]


def _spec_of(name: str) -> Spec:
    return next(spec for n, _, spec in _specs() if n == name)


# --------------------------------------------------------------------------------------------
# What the CLI and the batch schema are generated from


@dataclass(frozen=True)
class CliArgument:
    """One flag of ``facers fit``: ``parser.add_argument(flag, **kwargs)``; ``value`` turns
    the parsed string (or bool) into the option's value (None: not given)."""

    name: str
    flag: str
    kwargs: Mapping[str, Any]
    value: Callable[[Any], Any]


def _default_text(default: Any, spec: Spec) -> str:
    if spec.words:
        word = next((w for w, v in spec.words.items() if v is default), None)
        return f" (default {word})" if word is not None else ""
    if default is None or spec.kind == "bool":
        return ""
    if isinstance(default, tuple):
        return f" (default {','.join(default) or 'none'})"
    return f" (default {default})"


def _flag_value(when_given: bool) -> Callable[[Any], Any]:
    def value(given: Any) -> Any:
        return when_given if given else None

    return value


def _word_value(words: Mapping[str, Any]) -> Callable[[Any], Any]:
    def value(word: Any) -> Any:
        return None if word is None else words[word]

    return value


def _names_value(text: Any) -> Any:
    if text is None:
        return None
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    return () if names == ("none",) else names


def cli_arguments() -> list[CliArgument]:
    """The ``facers fit`` flags of every option the CLI takes, generated from the specs."""
    out: list[CliArgument] = []
    for name, default, spec in _specs():
        if not spec.cli:
            continue
        dashed = name.replace("_", "-")
        help_text = spec.help + _default_text(default, spec)
        if spec.kind == "bool":
            flag = spec.flag or (f"--no-{dashed}" if default else f"--{dashed}")
            shown = (spec.off or f"not: {spec.help}") if default else help_text
            kwargs: dict[str, Any] = {"action": "store_true", "help": shown}
            out.append(CliArgument(name, flag, kwargs, _flag_value(not default)))
            continue
        flag = spec.flag or f"--{dashed}"
        kwargs = {"default": None, "help": help_text}
        if spec.metavar:
            kwargs["metavar"] = spec.metavar
        if spec.kind == "choice" or spec.words:
            words = spec.words or {str(c): c for c in spec.choices}
            kwargs["choices"] = list(words)
            out.append(CliArgument(name, flag, kwargs, _word_value(words)))
        elif spec.kind == "names":
            kwargs.setdefault("metavar", "NAMES")
            out.append(CliArgument(name, flag, kwargs, _names_value))
        elif spec.kind == "int":
            kwargs["type"] = int
            out.append(CliArgument(name, flag, kwargs, lambda v: v))
        else:  # float, smoothing (a number on the command line)
            kwargs["type"] = float
            out.append(CliArgument(name, flag, kwargs, lambda v: v))
    return out


def json_value(name: str, value: Any) -> Any:
    """A JSON value of option ``name`` (a batch job's field) as the option takes it, checked:
    lists become tuples; a ``"choice"`` with CLI words also takes its words. Raises
    :class:`facers.InputError` (whose message names the option) when it is wrong."""
    specs = {n: s for n, _, s in _specs() if s.cli}
    if name not in specs:
        raise InputError(f"unknown fit option {name!r}")
    spec = specs[name]
    if spec.kind == "names" and isinstance(value, list):
        value = tuple(value)
    if spec.words and isinstance(value, str) and value in spec.words:
        value = spec.words[value]
    if spec.kind == "float" and isinstance(value, int) and not isinstance(value, bool):
        value = float(value)
    return spec.check(name, value)


def json_defaults() -> dict[str, Any]:
    """Every CLI option's default as a JSON value (a batch fit job's defaults)."""
    out: dict[str, Any] = {}
    for name, default, spec in _specs():
        if spec.cli:
            out[name] = _word(default, spec) or (list(default) if isinstance(default, tuple)
                                                 else default)  # fmt: skip
    return out


def _word(value: Any, spec: Spec) -> str | None:
    """The CLI word of an object option's value (None: not one of its words)."""
    if spec.kind != "object" or not spec.words:
        return None
    return next((w for w, v in spec.words.items() if v is value), None)


def describe() -> list[tuple[str, str, str]]:
    """(name, JSON type and default, help) of every option the CLI and batch take."""
    types = {"bool": "bool", "int": "int", "float": "number", "names": "list of str",
             "smoothing": "number or object"}  # fmt: skip
    rows = []
    for name, default, spec in _specs():
        if not spec.cli:
            continue
        if spec.kind == "object" and spec.words:
            words = " | ".join(f'"{w}"' for w in spec.words)
            rows.append((name, f'{words}, "{_word(default, spec)}"', spec.help))
            continue
        if spec.kind == "choice":
            kind = " | ".join(
                "null" if c is None else str(c).lower() if isinstance(c, bool) else f'"{c}"'
                for c in spec.choices
            )
        else:
            kind = types[spec.kind] + (" | null" if spec.nullable else "")
        shown = "null" if default is None else str(default).lower() if isinstance(
            default, bool) else f'"{default}"' if isinstance(default, str) else (
            list(default) if isinstance(default, tuple) else default)  # fmt: skip
        rows.append((name, f"{kind}, {shown}", spec.help))
    return rows
