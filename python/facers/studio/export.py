"""The Export panel: what is on screen as ``.glb``, ``.obj`` (+ MTL + PNG, zipped) or ``.face``.

Every file is written by the API (:meth:`facers.Head.export`, :meth:`facers.Face.save`; a shown
morph is :func:`facers.morph` at t) into the session folder and offered by token
(:class:`facers.studio.session.Files`). The ``.glb`` carries the shown pose as its default
morph weights and jaw, and all 18 targets and six presets besides; the ``.obj`` is the posed
mesh; a ``.face`` is the neutral face (a face file holds no pose).
"""

from __future__ import annotations

import asyncio
import zipfile
from pathlib import Path

from nicegui import ui

from ..errors import FacersError, InputError
from ._fit import Face
from .session import safe_name
from .state import PageState

__all__ = ["ExportPanel", "write_export"]

FORMATS = ("glb", "obj", "face")


def write_export(state: PageState, kind: str) -> tuple[Path, str]:
    """Write what ``state`` shows as ``kind`` (glb, obj, face) into the session folder.

    Returns the file and the name to download it as.
    """
    head, contractions, jaw = state.posed()
    files = state.session.files
    stem = safe_name(
        f"morph-{state.pair[0]}-{state.pair[1]}-t{state.t:.2f}" if state.pair else state.entry.name,
        "face",
    )
    if kind == "glb":
        path = files.path(f"{stem}.glb")
        head.export(path, contractions=contractions or None, jaw_deg=jaw)
        return path, f"{stem}.glb"
    if kind == "obj":
        folder = files.path(f"{stem}-obj")
        folder.mkdir()
        obj = head.export(folder / f"{stem}.obj", contractions=contractions or None, jaw_deg=jaw)
        path = files.path(f"{stem}.obj.zip")
        with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
            for part in sorted(folder.iterdir()):
                z.write(part, part.name)
        obj.unlink(missing_ok=True)
        return path, f"{stem}.obj.zip"
    if kind == "face":
        if not isinstance(head, Face):
            raise InputError("face: the generic head is not a fitted face; export .glb or .obj")
        path = files.path(f"{stem}.face")
        head.save(path)
        return path, f"{stem}.face"
    raise InputError(f"kind: expected one of {', '.join(FORMATS)}, got {kind!r}")


class ExportPanel:
    """Download buttons (module docstring)."""

    def __init__(self, state: PageState) -> None:
        self.state = state
        ui.label("Download what is on screen").classes("text-subtitle2")
        with ui.column().classes("q-gutter-sm"):
            ui.button(
                ".glb — 18 muscle targets, presets, jaw; the shown pose as default",
                icon="view_in_ar",
                on_click=lambda: self.download("glb"),
            ).props("no-caps align=left data-export=glb")
            ui.button(
                ".obj + .mtl + .png (zip) — the posed mesh, textured",
                icon="category",
                on_click=lambda: self.download("obj"),
            ).props("no-caps align=left data-export=obj")
            self.face_button = ui.button(
                ".face — the fitted face (neutral), for facers.load",
                icon="face",
                on_click=lambda: self.download("face"),
            ).props("no-caps align=left data-export=face")
        self.status = ui.label().classes("text-caption q-mt-sm").props("data-role=export-status")
        state.on_loaded(self.refresh)

    def refresh(self) -> None:
        """A .face needs a fitted face."""
        self.face_button.set_enabled(
            isinstance(self.state.entry.face, Face) or self.state.pair is not None
        )

    async def download(self, kind: str) -> None:
        """Write and offer one file."""
        try:
            path, name = await asyncio.to_thread(write_export, self.state, kind)
        except FacersError as exc:
            self.state.message(f"Export failed: {exc}", "negative")
            return
        url = self.state.session.files.add(path, name, download=True)
        ui.download(url, name)
        self.status.set_text(f"{name} ({path.stat().st_size / 1e6:.1f} MB)")
