"""The Photos panel: the three photos with the fit drawn over them, draggable keypoints,
undo/redo, the keypoints JSON, the residuals, and opening faces and photos.

A dropped keypoint becomes a user keypoint (in the shown photo's pixels) and the face is fitted
again: phase 1 re-runs the whole :func:`facers.customize` with the user's keypoints and the
texture (:meth:`facers.studio.session.Session.refit`, in a thread); the 3D view then loads the
new face, keeping its camera and pose. Undo and redo step through the user's keypoints (each
state's fit is kept, so they need no fit). The keypoints JSON is the ``facers fit --keypoints``
format in the original photos' pixels.
"""

from __future__ import annotations

import asyncio
import json
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from nicegui import background_tasks, events, ui
from numpy.typing import NDArray

from ..errors import FacersError
from . import overlay
from ._fit import VIEWS
from .session import LIMITS, Entry, read_face_upload, read_keypoints_upload, read_photo_upload
from .state import PageState

__all__ = ["LAYERS", "PhotoCanvas", "PhotosPanel"]

#: The drawn layers: key → (legend, colour), as photos.js draws them.
LAYERS: dict[str, tuple[str, str]] = {
    "lines": ("fitted feature lines", "#00dc00"),
    "landmarks": ("fitted landmarks", "#ff3030"),
    "keypoints": ("keypoints (drag to correct)", "#00e6ff"),
    "doubtful": ("keypoints from proportions or rejected", "#ff00ff"),
    "user": ("your keypoints", "#ffffff"),
    "outline": ("fitted mesh outline", "#ffd400"),
    "silhouette": ("photo silhouette", "#3fa9ff"),
}

_TITLES = {"front": "front", "left": "left profile", "right": "right profile"}


class PhotoCanvas(ui.element, component="photos.js"):
    """One photo with the fit over it (``photos.js``); emits ``moved`` for a dropped keypoint."""

    def __init__(self, view: str, on_moved: Callable[[events.GenericEventArguments], Any]) -> None:
        super().__init__()
        self._props.update(
            view=view,
            title=_TITLES[view],
            src="",
            width=1,
            height=1,
            shapes={},
            editable=False,
            layers={k: True for k in ("lines", "landmarks", "keypoints", "outline", "silhouette")},
        )
        self.on("moved", on_moved)

    def show(self, src: str, size: tuple[int, int], shapes: dict[str, Any], editable: bool) -> None:
        """A photo (URL, (height, width)) and its shapes (:func:`facers.studio.overlay.shapes`)."""
        self._props.update(src=src, height=size[0], width=size[1], shapes=shapes, editable=editable)
        self.update()

    def layers(self, layers: dict[str, bool]) -> None:
        """Which layers are drawn."""
        self._props["layers"] = dict(layers)
        self.update()


class PhotosPanel:
    """The photos, the keypoints and the fit (module docstring)."""

    def __init__(self, state: PageState) -> None:
        self.state = state
        self.pending: dict[str, NDArray[np.uint8]] = {}
        self._photo_urls: dict[int, tuple[Any, str]] = {}
        with ui.row().classes("items-center q-gutter-xs q-mt-sm"):
            self.undo_button = ui.button("Undo", icon="undo", on_click=self.undo).props(
                "dense no-caps flat data-action=undo"
            )
            self.redo_button = ui.button("Redo", icon="redo", on_click=self.redo).props(
                "dense no-caps flat data-action=redo"
            )
            ui.button("Save keypoints", icon="download", on_click=self.save_keypoints).props(
                "dense no-caps flat data-action=save-keypoints"
            )
            ui.upload(
                label="Load keypoints JSON",
                auto_upload=True,
                max_file_size=LIMITS["keypoints"],
                on_upload=self.load_keypoints,
                on_rejected=lambda: self.too_large("keypoints"),
            ).props('accept=".json" flat dense bordered data-upload=keypoints').classes(
                "facers-upload"
            )
            self.busy = ui.spinner(size="md")
            self.busy.set_visibility(False)
            self.status = ui.label().classes("text-caption").props("data-role=fit-status")
        with ui.row().classes("items-center q-gutter-sm"):
            self.switches: dict[str, ui.checkbox] = {}
            for key in ("lines", "landmarks", "keypoints", "outline", "silhouette"):
                self.switches[key] = ui.checkbox(
                    LAYERS[key][0], value=True, on_change=self.layers
                ).props("dense")
        with ui.row().classes("full-width no-wrap q-gutter-sm"):
            self.canvases = {view: PhotoCanvas(view, self.moved).classes("col") for view in VIEWS}
        with ui.row().classes("items-center q-gutter-md"):
            for _key, (text, colour) in LAYERS.items():
                with ui.row().classes("items-center q-gutter-xs"):
                    ui.element("span").style(
                        f"display:inline-block;width:16px;height:6px;background:{colour};"
                        "outline:1px solid #555"
                    )
                    ui.label(text).classes("text-caption")
        self.empty = ui.label(
            "No photos: open a .face file, or upload three photos and fit them."
        ).classes("text-body2 text-grey-7")
        ui.label("Residuals, worst first (shown photo pixels)").classes("text-subtitle2 q-mt-sm")
        self.table = (
            ui.table(
                columns=[
                    {"name": "name", "label": "what", "field": "name", "align": "left"},
                    {"name": "what", "label": "kind", "field": "what", "align": "left"},
                    {"name": "view", "label": "view", "field": "view", "align": "left"},
                    {"name": "px", "label": "px", "field": "px", "align": "right"},
                ],
                rows=[],
                row_key="key",
                pagination=8,
            )
            .props("dense flat data-role=residuals")
            .classes("full-width")
        )
        self.opener = ui.expansion("Open a face or fit three photos", icon="folder_open")
        self.opener.classes("full-width q-mt-sm").props("dense data-role=open")
        with self.opener, ui.row().classes("items-start q-gutter-md"):
            with ui.column().classes("q-gutter-xs"):
                ui.label("Open a face").classes("text-subtitle2")
                ui.upload(
                    label=".face file",
                    auto_upload=True,
                    max_file_size=LIMITS["face"],
                    on_upload=self.open_face,
                    on_rejected=lambda: self.too_large("face"),
                ).props('accept=".face" flat bordered data-upload=face').classes("facers-upload")
            with ui.column().classes("q-gutter-xs"):
                ui.label("Fit three photos").classes("text-subtitle2")
                with ui.row().classes("q-gutter-xs"):
                    for view in VIEWS:
                        ui.upload(
                            label=view,
                            auto_upload=True,
                            max_file_size=LIMITS["photo"],
                            on_upload=lambda e, v=view: self.photo(v, e),
                            on_rejected=lambda: self.too_large("photo"),
                        ).props(f'accept="image/*" flat bordered data-upload={view}').classes(
                            "facers-upload"
                        )
                self.fit_button = ui.button("Fit", icon="face", on_click=self.fit_new).props(
                    "no-caps data-action=fit"
                )
                self.fit_button.disable()
        # drawn in the background: the 3D view does not wait for the photos' overlays
        state.on_loaded(lambda: background_tasks.create(self.refresh(), name="photos"))

    # --- showing ------------------------------------------------------------------------
    def _photo_url(self, photo: NDArray[np.uint8], view: str) -> str:
        hit = self._photo_urls.get(id(photo))
        if hit is not None and hit[0] is photo:
            return hit[1]
        ok, data = cv2.imencode(
            ".jpg", cv2.cvtColor(photo, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 90]
        )
        if not ok:
            raise FacersError(f"{view}: cannot encode the photo")
        url = self.state.session.files.write(data.tobytes(), f"{view}.jpg", media_type="image/jpeg")
        self._photo_urls[id(photo)] = (photo, url)
        return url

    async def refresh(self) -> None:
        """Draw the current entry's photos, fit and residuals."""
        s = self.state
        if s.pair is not None:
            return
        entry = s.entry
        editable = entry.editable and entry.photos is not None
        self.empty.set_visibility(not editable)
        if not editable:
            self.opener.open()
        for canvas in self.canvases.values():
            canvas.set_visibility(editable)
        self.undo_button.set_enabled(bool(entry.history))
        self.redo_button.set_enabled(bool(entry.future))
        if not editable or entry.photos is None:
            self.table.rows = []
            self.table.update()
            return
        drawn = await asyncio.to_thread(lambda: {v: overlay.shapes(entry, v) for v in VIEWS})
        rows = await asyncio.to_thread(
            overlay.residuals, entry, {v: d.get("outline", []) for v, d in drawn.items()}
        )
        for view in VIEWS:
            photo = entry.photos[view]
            self.canvases[view].show(
                self._photo_url(photo, view), photo.shape[:2], drawn[view], True
            )
        self.table.rows = [
            {**r, "key": f"{r['what']}:{r['view']}:{r['name']}", "px": f"{r['px']:.1f}"}
            for r in rows
        ]
        self.table.update()

    def layers(self) -> None:
        """The layer switches changed."""
        shown = {k: bool(c.value) for k, c in self.switches.items()}
        for canvas in self.canvases.values():
            canvas.layers(shown)

    # --- editing ------------------------------------------------------------------------
    async def moved(self, e: events.GenericEventArguments) -> None:
        """A keypoint was dropped: it becomes a user keypoint and the face is fitted again."""
        args = e.args if isinstance(e.args, dict) else {}
        view, name = str(args.get("view")), str(args.get("name"))
        try:
            col, row = float(args["col"]), float(args["row"])
        except (KeyError, TypeError, ValueError):
            return
        entry = self.state.entry
        if view not in VIEWS or not entry.editable:
            return
        user = json.loads(json.dumps(entry.user))
        user.setdefault(view, {})[name] = [col, row]
        await self.refit(entry, user, f"{view} {name} moved", [*entry.history, entry.user], [])

    async def refit(
        self,
        entry: Entry,
        user: dict[str, Any],
        what: str,
        history: list[dict[str, Any]],
        future: list[dict[str, Any]],
    ) -> None:
        """Fit the entry with ``user`` keypoints and show the result; on success the undo and
        redo stacks become ``history`` and ``future``."""
        self.busy.set_visibility(True)
        self.status.set_text(f"{what}: fitting…")
        try:
            await asyncio.to_thread(self.state.session.refit, entry, user)
        except FacersError as exc:
            self.status.set_text("")
            self.state.message(f"The fit failed: {exc}", "negative")
            await self.refresh()  # the dragged point goes back
            return
        finally:
            self.busy.set_visibility(False)
        entry.history, entry.future = history, future
        self.status.set_text(f"{what}: fitted (version {entry.version})")
        if self.state.pair is None and self.state.entry is entry:
            await self.state.show_entry(keep_camera=True)

    async def undo(self) -> None:
        """Back to the keypoints before the last edit."""
        entry = self.state.entry
        if entry.history:
            await self.refit(
                entry, entry.history[-1], "undo", entry.history[:-1], [*entry.future, entry.user]
            )

    async def redo(self) -> None:
        """Forward to the keypoints of the last undone edit."""
        entry = self.state.entry
        if entry.future:
            await self.refit(
                entry, entry.future[-1], "redo", [*entry.history, entry.user], entry.future[:-1]
            )

    def save_keypoints(self) -> None:
        """Download every keypoint of the fit (``facers fit --keypoints`` format)."""
        entry = self.state.entry
        if not entry.editable:
            self.state.message("This face has no keypoints (the generic head).", "warning")
            return
        name = f"{entry.name}.keypoints.json"
        data = json.dumps(entry.keypoints_json(), indent=2).encode("utf-8")
        url = self.state.session.files.write(
            data, name, media_type="application/json", download=True
        )
        ui.download(url, Path(url).name)

    async def load_keypoints(self, e: events.UploadEventArguments) -> None:
        """Fit with keypoints from an uploaded JSON."""
        entry = self.state.entry
        try:
            user = read_keypoints_upload(await e.file.read(), e.file.name, entry)
        except FacersError as exc:
            self.state.message(str(exc), "negative")
            return
        await self.refit(
            entry, user, f"keypoints from {e.file.name}", [*entry.history, entry.user], []
        )

    # --- new faces ----------------------------------------------------------------------
    def too_large(self, kind: str) -> None:
        """Quasar refused a file before sending it (too large, or not of the accepted type)."""
        limit = LIMITS[kind] / 2**20
        what = {"face": ".face files", "photo": "images", "keypoints": ".json files"}[kind]
        self.state.message(
            f"That file was refused: the studio takes {what} of at most {limit:.0f} MB here.",
            "negative",
        )

    async def open_face(self, e: events.UploadEventArguments) -> None:
        """An uploaded .face becomes the current face."""
        s = self.state
        try:
            data = await e.file.read()
            face = await asyncio.to_thread(read_face_upload, data, e.file.name, s.session.root)
        except FacersError as exc:
            s.message(str(exc), "negative")
            return
        entry = s.session.add(Entry.from_face(Path(e.file.name).stem or "face", face))
        s.message(f"Opened {entry.name}", "positive")
        await s.show_entry(entry.name)

    async def photo(self, view: str, e: events.UploadEventArguments) -> None:
        """One of the three photos arrived."""
        try:
            data = await e.file.read()
            self.pending[view] = await asyncio.to_thread(
                read_photo_upload, data, e.file.name, view, self.state.session.root
            )
        except FacersError as exc:
            self.pending.pop(view, None)
            self.state.message(str(exc), "negative")
        self.fit_button.set_enabled(all(v in self.pending for v in VIEWS))

    async def fit_new(self) -> None:
        """Fit the three uploaded photos: a new face."""
        if not all(v in self.pending for v in VIEWS):
            return
        s = self.state
        photos, self.pending = dict(self.pending), {}
        self.fit_button.disable()
        self.busy.set_visibility(True)
        self.status.set_text("fitting the photos…")
        try:
            entry = await asyncio.to_thread(s.session.fit_new, "photos", photos)
        except FacersError as exc:
            s.message(f"The fit failed: {exc}", "negative")
            self.status.set_text("")
            return
        finally:
            self.busy.set_visibility(False)
        self.status.set_text(f"fitted {entry.name}")
        await s.show_entry(entry.name)
