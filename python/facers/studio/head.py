"""The Head panel: named views (facers' cameras), projection, wireframe and feature lines."""

from __future__ import annotations

from nicegui import ui

from ..render import VIEWS
from ._fit import Face
from .state import PageState

__all__ = ["HeadPanel"]

_LABELS = {
    "front": "Front",
    "left": "Left",
    "right": "Right",
    "three_quarter": "¾ left",
    "three_quarter_right": "¾ right",
    "back": "Back",
    "top": "Top",
}


class HeadPanel:
    """Buttons for :data:`facers.VIEWS`, orthographic or perspective, overlays, and what the
    shown head is."""

    def __init__(self, state: PageState) -> None:
        self.state = state
        ui.label("Views").classes("text-subtitle2")
        with ui.row().classes("q-gutter-xs"):
            for view in VIEWS:
                ui.button(_LABELS.get(view, view), on_click=lambda v=view: self.show(v)).props(
                    f"dense no-caps outline data-view={view}"
                )
        self.projection = ui.toggle(
            {"orthographic": "Orthographic", "perspective": "Perspective"},
            value=state.projection,
            on_change=lambda e: self.set_projection(str(e.value)),
        ).props("dense no-caps")
        ui.label("Overlays").classes("text-subtitle2 q-mt-md")
        self.wireframe = ui.checkbox("Wireframe", on_change=self.overlays)
        self.lines = ui.checkbox("Feature lines", on_change=self.overlays)
        ui.label(
            "Drag to orbit, scroll to zoom, right-drag to pan. The cameras are facers.render's: "
            "the front view here is the image facers.render(face, view='front') makes."
        ).classes("text-caption text-grey-7 q-mt-md")
        self.info = ui.label().classes("text-caption q-mt-sm")
        state.on_loaded(self.refresh)

    def show(self, view: str) -> None:
        """Put the camera on a named view."""
        self.state.view_name = view
        self.state.view.set_camera(self.state.camera(view))

    def set_projection(self, projection: str) -> None:
        """Switch between orthographic and perspective (keeps the named view)."""
        self.state.projection = projection
        self.show(self.state.view_name)

    def overlays(self) -> None:
        """Send the overlay switches to the view."""
        self.state.view.set_overlays(wireframe=self.wireframe.value, lines=self.lines.value)

    def refresh(self) -> None:
        """Describe the shown head."""
        s = self.state
        if s.pair is not None:
            self.info.set_text(f"Morph of {s.pair[0]} and {s.pair[1]} (Morph panel)")
            return
        head = s.entry.face
        what = "fitted face" if isinstance(head, Face) else "generic head"
        tex = (
            f", texture {head.texture.shape[1]} × {head.texture.shape[0]}"
            if head.texture is not None
            else ", untextured"
        )
        self.info.set_text(
            f"{s.entry.name}: {what}, {head.n_vertices} vertices, {len(head.triangles)} "
            f"triangles{tex}"
        )
