"""The Expressions panel: 18 muscle sliders (Table 1, each side), the jaw, Table 2's presets,
and a recording through facers' own renderer.

Slider values are contractions in Table 2's units (:meth:`facers.Head.pose`); the view gets the
morph-target weights ``c / scale`` (:mod:`facers.studio.assets`). A preset eases the view to its
pose (smoothstep, 0.6 s, in the browser). "Record" renders the shown pose eased in and out
(neutral → pose → neutral, as ``facers express --animate`` eases a preset) with
:func:`facers.render` through the page's current camera and writes an ``.mp4`` with
:func:`facers.playback.write_video`.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterator, Mapping
from typing import Any

import numpy as np
from nicegui import ui
from numpy.typing import NDArray

from ..errors import FacersError
from ..expressions import PRESETS
from ..head import Head
from ..playback import write_video
from ..render import Camera, render, render_arguments
from ..tables import MUSCLE_NAMES
from .assets import camera_from_spec
from .state import PageState
from .view import Slider

__all__ = ["ExpressionsPanel", "record_frames"]

#: The jaw slider's range in degrees (Table 2's presets open it up to 10°).
JAW_MAX_DEG = 20.0


def _smooth(x: float) -> float:
    return x * x * (3.0 - 2.0 * x)


def record_frames(
    head: Head,
    contractions: Mapping[str, float],
    jaw_deg: float,
    camera: Camera,
    *,
    seconds: float = 1.5,
    fps: float = 30.0,
) -> Iterator[NDArray[np.uint8]]:
    """Frames of a pose eased in and out (neutral → pose → neutral, smoothstep), rendered by
    :func:`facers.render` with one camera; textured when the head is."""
    n = max(2, round(seconds * fps))
    tex = render_arguments(head)
    for i in range(n):
        w = _smooth(1.0 - abs(2.0 * i / (n - 1) - 1.0))
        posed = head.pose(contractions=dict(contractions) or None, jaw_deg=jaw_deg, intensity=w)
        yield render(posed, head.triangles, camera=camera, **tex)


class ExpressionsPanel:
    """Sliders, presets and recording (module docstring)."""

    def __init__(self, state: PageState) -> None:
        self.state = state
        self.sliders: dict[str, Slider] = {}
        self._quiet = False
        with ui.row().classes("items-center q-gutter-xs"):
            ui.label("Presets (Table 2)").classes("text-subtitle2")
            for preset in PRESETS:
                ui.button(preset, on_click=lambda p=preset: self.preset(p)).props(
                    f"dense no-caps color=primary data-preset={preset}"
                ).tooltip(PRESETS[preset].description)
            ui.button("neutral", on_click=lambda: self.preset(None)).props(
                "dense no-caps outline data-preset=neutral"
            )
        self.symmetric = ui.switch("Both sides together", value=False)
        with (
            ui.grid(columns="minmax(9em, auto) 1fr 1fr")
            .classes("full-width items-center")
            .style("column-gap: 1rem")
        ):
            ui.label("Muscle (Table 1)").classes("text-caption text-grey-7")
            ui.label("Right (the subject's)").classes("text-caption text-grey-7")
            ui.label("Left").classes("text-caption text-grey-7")
            for base in MUSCLE_NAMES:
                ui.label(base.replace("_", " ")).classes("text-body2")
                for side in ("_R", "_L"):
                    name = base + side
                    self.sliders[name] = (
                        Slider(
                            min=0.0,
                            max=0.05,
                            step=0.0005,
                            value=0.0,
                            on_change=lambda e, n=name: self.changed(n, e.value),
                        )
                        .props(f"label dense data-muscle={name}")
                        .classes("full-width")
                    )
            ui.label("Jaw (degrees, eq. 8)").classes("text-body2")
            self.jaw = (
                Slider(
                    min=0.0,
                    max=JAW_MAX_DEG,
                    step=0.5,
                    value=0.0,
                    on_change=lambda e: self.jaw_changed(e.value),
                )
                .props("label dense data-muscle=jaw")
                .classes("full-width")
            )
        with ui.row().classes("items-center q-gutter-sm q-mt-md"):
            self.seconds = (
                ui.number("seconds", value=1.5, min=0.2, max=10.0, step=0.1)
                .props("dense outlined")
                .style("width: 6rem")
            )
            self.record_button = ui.button("Record .mp4", icon="videocam", on_click=self.record)
            self.record_button.props("no-caps data-action=record")
            self.record_status = ui.label().classes("text-caption")
        ui.label(
            "Record renders the shown pose eased in and out with facers.render through the "
            "view's current camera (what you see, without the overlays)."
        ).classes("text-caption text-grey-7")
        state.on_loaded(self.sync)
        state.on_pose(self.sync)

    def sync(self) -> None:
        """Put the sliders at the state's pose (ranges from the shown face's scales)."""
        s = self.state
        self._quiet = True
        try:
            for i, muscle in enumerate(s.muscles):
                slider = self.sliders.get(muscle)
                if slider is None:
                    continue
                scale = float(s.scales[i])
                slider.max = 2.0 * scale  # weight 2: twice the strongest preset's contraction
                slider.props(f"step={scale / 50:.6g}")
                slider.set_value(float(s.contractions[i]))
            self.jaw.set_value(s.jaw_deg)
        finally:
            self._quiet = False

    def changed(self, muscle: str, value: Any) -> None:
        """A muscle slider moved."""
        if self._quiet or value is None or muscle not in self.state.muscles:
            return
        self.state.set_contraction(muscle, float(value))
        if self.symmetric.value:
            other = muscle[:-2] + ("_L" if muscle.endswith("_R") else "_R")
            if other in self.state.muscles:
                self.state.set_contraction(other, float(value))
                self._quiet = True
                try:
                    self.sliders[other].set_value(float(value))
                finally:
                    self._quiet = False

    def jaw_changed(self, value: Any) -> None:
        """The jaw slider moved."""
        if self._quiet or value is None:
            return
        self.state.set_jaw(float(value))

    async def preset(self, preset: str | None) -> None:
        """Play a preset (None: back to neutral)."""
        await self.state.play_preset(preset)

    async def record(self) -> None:
        """Render the shown pose eased in and out and offer the .mp4 for download."""
        s = self.state
        self.record_button.disable()
        self.record_status.set_text("rendering…")
        try:
            spec = await s.view.get_camera()
            camera = camera_from_spec(spec)
            head, contractions, jaw = await asyncio.to_thread(s.posed)
            seconds = float(self.seconds.value or 1.5)
            fps = 30.0
            total = max(2, round(seconds * fps))
            path = s.session.files.path("expression.mp4")
            await asyncio.to_thread(
                write_video,
                path,
                record_frames(head, contractions, jaw, camera, seconds=seconds, fps=fps),
                fps=fps,
                total=total,
            )
            url = s.session.files.add(path, "expression.mp4", media_type="video/mp4", download=True)
            ui.download(url, "expression.mp4")
            self.record_status.set_text(f"expression.mp4: {total} frames at {fps:g} fps")
        except FacersError as exc:
            self.record_status.set_text("")
            s.message(f"Recording failed: {exc}", "negative")
        finally:
            self.record_button.enable()
