"""What one browser page shows: a face or a pair, a pose, a camera; shared by its panels.

The session (:class:`facers.studio.session.Session`) is the document every page edits; a
:class:`PageState` is one page's view of it. Panels change the state through its methods and
listen for :meth:`PageState.on_loaded` (the shown face changed) and :meth:`PageState.on_pose`
(the pose changed); the 3D view is told the small things (weights, t) directly.
"""

from __future__ import annotations

import asyncio
import logging
from collections.abc import Awaitable, Callable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..errors import FacersError
from ..expressions import contraction_vector
from ..head import Head
from ..morph import morph
from ._fit import Face
from .assets import camera_spec, pair_spec, view_camera
from .session import Entry, Session
from .view import FaceView

__all__ = ["PageState"]

log = logging.getLogger("facers.studio")


class PageState:
    """One page's state (module docstring).

    Attributes
    ----------
    contractions : (M,) float64
        The pose in Table 2's units, in the rig's muscle order (:attr:`muscles`).
    jaw_deg : float
    t : float
        The morph's t when a pair is shown.
    pair : (str, str) or None
        The shown pair's entry names, or None when one face is shown.
    view_name : str
        The named view the camera was last set to.
    """

    def __init__(self, session: Session, view: FaceView) -> None:
        self.session = session
        self.view = view
        self.muscles: list[str] = []
        self.scales: NDArray[np.float64] = np.zeros(0)
        self.contractions: NDArray[np.float64] = np.zeros(0)
        self.jaw_deg = 0.0
        self.t = 0.0
        self.pair: tuple[str, str] | None = None
        self.view_name = "front"
        self.projection = "orthographic"
        self.seq = 0
        self.spec: dict[str, Any] | None = None
        self.shown: tuple[str, int] | None = None  # (entry, version) of a single face
        self._loaded: list[Callable[[], Any]] = []
        self._pose: list[Callable[[], Any]] = []
        self._message: Callable[[str, str], None] = lambda text, kind: None

    # --- listeners ----------------------------------------------------------------------
    def on_loaded(self, callback: Callable[[], Any]) -> None:
        """Call ``callback()`` after a face or pair was loaded into the view."""
        self._loaded.append(callback)

    def on_pose(self, callback: Callable[[], Any]) -> None:
        """Call ``callback()`` after the pose changed from outside the caller (a preset)."""
        self._pose.append(callback)

    def set_messenger(self, messenger: Callable[[str, str], None]) -> None:
        """Where messages for the user go: ``messenger(text, kind)`` (kind: info, positive,
        negative, warning)."""
        self._message = messenger

    def message(self, text: str, kind: str = "info") -> None:
        """Show ``text`` in the page (an empty text clears the last message)."""
        self._message(text, kind)

    async def _notify(self, callbacks: list[Callable[[], Any]]) -> None:
        for callback in callbacks:
            result = callback()
            if isinstance(result, Awaitable):
                await result

    # --- what is shown ------------------------------------------------------------------
    @property
    def entry(self) -> Entry:
        """The current entry of the session (the photos panel edits it)."""
        return self.session.entry()

    def head(self) -> Head:
        """The face on screen, neutral: the current entry's, or the pair's morph at t."""
        if self.pair is not None:
            a, b = (self.session.entry(n).face for n in self.pair)
            if isinstance(a, Face) and isinstance(b, Face):
                return morph(a, b, self.t)
        return self.entry.face

    def camera(self, view: str | None = None) -> dict[str, Any]:
        """The spec of the camera for a named view (default: the last one) at the view's size."""
        name = self.view_name if view is None else view
        head = self.session.entry(self.pair[0]).face if self.pair else self.entry.face
        cam, target = view_camera(head, name, (self.view.height, self.view.width), self.projection)
        return camera_spec(cam, target)

    def _adopt(self, spec: dict[str, Any]) -> None:
        muscles = list(spec["muscles"])
        if muscles != self.muscles:
            self.muscles = muscles
            self.contractions = np.zeros(len(muscles))
        self.scales = np.asarray(spec["scales"], np.float64)
        self.spec = spec

    async def show_entry(self, name: str | None = None, *, keep_camera: bool = False) -> None:
        """Load the session's entry ``name`` (default: the current one) into the view."""
        entry = self.session.entry(name)
        if name is not None:
            self.session.current = entry.name
        spec = await asyncio.to_thread(self.session.spec, entry)
        self.pair = None
        self.shown = (entry.name, entry.version)
        self._adopt(spec)
        if not keep_camera:
            spec = {**spec, "camera": self.camera()}
        await self.view.load(spec)
        self.push_pose()
        await self._notify(self._loaded)

    async def show_pair(self, a: str, b: str) -> None:
        """Load the pair (A, B) for the morph (:func:`facers.studio.assets.pair_spec`)."""
        ea, eb = self.session.entry(a), self.session.entry(b)
        stem = f"pair-{ea.name}-v{ea.version}-{eb.name}-v{eb.version}"
        spec = await asyncio.to_thread(
            pair_spec, ea.face, eb.face, self.session.files, stem, ea.version
        )
        self.pair = (ea.name, eb.name)
        self.shown = None
        self._adopt(spec)
        spec = {**spec, "camera": self.camera()}
        await self.view.load(spec)
        self.view.set_t(self.t)
        self.push_pose()
        await self._notify(self._loaded)

    # --- the pose -----------------------------------------------------------------------
    def weights(self, contractions: Any = None) -> list[float]:
        """Morph-target weights of a pose (default: the page's): ``c / scale``."""
        c = self.contractions if contractions is None else np.asarray(contractions, np.float64)
        if len(self.scales) != len(c):
            return []
        return (c / self.scales).tolist()  # type: ignore[no-any-return]

    def contraction_map(self) -> dict[str, float]:
        """The pose as ``{muscle: contraction}`` (nonzero ones), for :meth:`facers.Head.pose`."""
        return {m: float(c) for m, c in zip(self.muscles, self.contractions, strict=True) if c}

    def set_contraction(self, muscle: str, value: float) -> None:
        """One muscle's contraction (Table 2 units); the view follows."""
        self.contractions[self.muscles.index(muscle)] = float(value)
        self.push_pose()

    def set_jaw(self, degrees: float) -> None:
        """The jaw angle; the view follows."""
        self.jaw_deg = float(degrees)
        self.push_pose()

    def push_pose(self) -> None:
        """Send the pose to the view (one small message)."""
        self.seq += 1
        self.view.set_pose(self.weights(), self.jaw_deg, self.seq)

    async def play_preset(self, preset: str | None, seconds: float = 0.6) -> None:
        """Ease the view from the shown pose to ``preset`` (None: neutral), then adopt it."""
        try:
            c, jaw = contraction_vector(self.muscles, preset)
        except FacersError as exc:
            self.message(str(exc), "negative")
            return
        self.contractions = np.asarray(c, np.float64)
        self.jaw_deg = float(jaw)
        self.seq += 1
        await self._notify(self._pose)
        await self.view.animate_to(self.weights(), self.jaw_deg, seconds, self.seq)

    def set_t(self, t: float) -> None:
        """The morph's t; the view follows (shape, muscles and texture in the browser)."""
        self.t = float(min(1.0, max(0.0, t)))
        self.seq += 1
        self.view.set_t(self.t, self.seq)

    def posed(self) -> tuple[Head, dict[str, float], float]:
        """What is on screen, for exports and recordings: the neutral face (a morph at t for a
        pair), the contractions and the jaw angle."""
        return self.head(), self.contraction_map(), self.jaw_deg
