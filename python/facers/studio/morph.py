"""The Morph panel: two faces of the library and t, driven in the browser.

Showing a pair loads one ``.glb`` (:func:`facers.studio.assets.pair_spec`); the t slider then
sends only t: the page sets the shape target, blends the two faces' muscle targets and mixes the
two textures in the shader (eq. 9 at each pixel). The expression sliders keep applying. Exports
of a shown morph are :func:`facers.morph` at t.
"""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

from nicegui import events, ui

from ..errors import FacersError
from ._fit import Face
from .session import LIMITS, Entry, read_face_upload
from .state import PageState
from .view import Slider

__all__ = ["MorphPanel"]


class MorphPanel:
    """Pick A and B, show the pair, drag t."""

    def __init__(self, state: PageState) -> None:
        self.state = state
        with ui.row().classes("items-end q-gutter-sm"):
            self.a = (
                ui.select([], label="Face A (t = 0)")
                .props("dense outlined data-role=face-a")
                .style("width: 12rem")
            )
            self.b = (
                ui.select([], label="Face B (t = 1)")
                .props("dense outlined data-role=face-b")
                .style("width: 12rem")
            )
            ui.button("Show morph", icon="compare_arrows", on_click=self.show).props(
                "no-caps data-action=show-morph"
            )
            ui.button("One face", on_click=self.single).props("no-caps flat data-action=one-face")
        ui.label("t").classes("text-subtitle2 q-mt-md")
        self.t = (
            Slider(min=0.0, max=1.0, step=0.01, value=0.0, on_change=self.t_changed)
            .props("label data-role=morph-t")
            .classes("full-width")
        )
        self.t.disable()
        ui.upload(
            label="Add a face (.face)",
            auto_upload=True,
            max_file_size=LIMITS["face"],
            on_upload=self.add_face,
            on_rejected=lambda: state.message(
                f"That file was refused: the studio takes .face files of at most "
                f"{LIMITS['face'] / 2**20:.0f} MB here.",
                "negative",
            ),
        ).props('accept=".face" flat bordered data-upload=morph-face').classes(
            "facers-upload q-mt-md"
        )
        ui.label(
            "Shape and rig are interpolated vertex by vertex (§4), the texture by eq. 9: at each "
            "pixel (1 − t)·A + t·B, each face's texture at its own coordinates. The expression "
            "sliders apply to the morph."
        ).classes("text-caption text-grey-7 q-mt-sm")
        self.note = ui.label().classes("text-caption")
        state.on_loaded(self.refresh)

    def options(self) -> list[str]:
        """The library's fitted faces (the generic head cannot morph)."""
        return [n for n, e in self.state.session.entries.items() if isinstance(e.face, Face)]

    def refresh(self) -> None:
        """Offer the library's faces; preselect two."""
        names = self.options()
        self.a.set_options(names)
        self.b.set_options(names)
        if self.a.value not in names:
            self.a.set_value(names[0] if names else None)
        if self.b.value not in names:
            others = [n for n in names if n != self.a.value]
            self.b.set_value(others[0] if others else (names[0] if names else None))
        self.t.set_enabled(self.state.pair is not None)

    async def show(self) -> None:
        """Load the pair into the view."""
        if not self.a.value or not self.b.value:
            self.state.message("Pick two faces (add one with the upload below).", "warning")
            return
        try:
            await self.state.show_pair(str(self.a.value), str(self.b.value))
        except FacersError as exc:
            self.state.message(f"Cannot morph these faces: {exc}", "negative")
            return
        self.note.set_text(f"showing {self.a.value} → {self.b.value}")
        self.t.enable()

    async def single(self) -> None:
        """Back to the current face alone."""
        await self.state.show_entry(keep_camera=True)
        self.note.set_text("")

    def t_changed(self, e: events.ValueChangeEventArguments[Any]) -> None:
        """The t slider moved."""
        if self.state.pair is not None and e.value is not None:
            self.state.set_t(float(e.value))

    async def add_face(self, e: events.UploadEventArguments) -> None:
        """Add an uploaded .face to the library (not made current)."""
        s = self.state
        try:
            data = await e.file.read()
            face = await asyncio.to_thread(read_face_upload, data, e.file.name, s.session.root)
        except FacersError as exc:
            s.message(str(exc), "negative")
            return
        entry = s.session.add(
            Entry.from_face(Path(e.file.name).stem or "face", face), current=False
        )
        s.message(f"Added {entry.name} to the faces", "positive")
        self.refresh()
