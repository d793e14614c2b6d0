"""The Photos panel: the three photos with the fit drawn over them, draggable keypoints,
undo/redo, the keypoints JSON, the residuals beside the photos, and opening faces and photos.

A dropped keypoint becomes a user keypoint (in the shown photo's pixels) and the face's
:class:`facers.Fit` re-runs from the stages that keypoint affects (:meth:`facers.studio.session
.Session.refit`, in a thread): the re-fitted mesh is shown first (its vertices sent to the view,
which keeps the texture it has), then the textured face, keeping the camera and the pose. An
edit made while another is fitted supersedes it. Undo and redo step through the user's
keypoints (each state's fit is kept, so they need no fit). The keypoints JSON is the
``facers fit --keypoints`` format in the original photos' pixels. The residuals
(:func:`facers.fit.residuals`) are listed worst first.
"""

from __future__ import annotations

import asyncio
import json
import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from nicegui import background_tasks, events, ui
from numpy.typing import NDArray

from ..errors import FacersError
from . import overlay
from ._fit import VIEWS, Face
from .assets import positions_file
from .session import (
    LIMITS,
    Entry,
    UserPoints,
    read_face_upload,
    read_keypoints_upload,
    read_photo_upload,
    shown_keypoints,
)
from .state import PageState

__all__ = ["LAYERS", "PhotoCanvas", "PhotosPanel"]

log = logging.getLogger("facers.studio")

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


_RESIDUAL_COLUMNS: list[dict[str, Any]] = [
    {"name": "name", "label": "what", "field": "name", "align": "left"},
    {"name": "view", "label": "view", "field": "view", "align": "left"},
    {"name": "px", "label": "px", "field": "px", "align": "right", "sortable": True},
    {"name": "head", "label": "% head", "field": "head", "align": "right", "sortable": True},
    {"name": "kind", "label": "kind", "field": "kind", "align": "left"},
]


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
                label="Load keypoints",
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
        with ui.row().classes("full-width no-wrap items-start q-gutter-sm"):
            with ui.column().classes("col").style("min-width:0"):
                with ui.row().classes("full-width no-wrap q-gutter-xs"):
                    self.canvases = {
                        view: PhotoCanvas(view, self.moved).classes("col") for view in VIEWS
                    }
                with ui.row().classes("items-center q-gutter-sm"):
                    for _key, (text, colour) in LAYERS.items():
                        with ui.row().classes("items-center q-gutter-xs no-wrap"):
                            ui.element("span").style(
                                f"display:inline-block;width:14px;height:5px;"
                                f"background:{colour};outline:1px solid #555"
                            )
                            ui.label(text).classes("text-caption")
                ui.label(
                    "Drag a keypoint to correct it; scroll over a photo to zoom, double-click "
                    "to see all of it."
                ).classes("text-caption text-grey-7")
                self.user_label = (
                    ui.label().classes("text-caption").props("data-role=user-keypoints")
                )
                self.empty = ui.label(
                    "No photos: open a .face file, or upload three photos and fit them."
                ).classes("text-body2 text-grey-7")
            with ui.column().classes("q-gutter-xs").style("width:22rem;flex:none"):
                ui.label("Residuals, worst first").classes("text-subtitle2")
                self.table = (
                    ui.table(columns=_RESIDUAL_COLUMNS, rows=[], row_key="key", pagination=12)
                    .props("dense flat wrap-cells data-role=residuals")
                    .classes("full-width")
                )
                ui.label(
                    "px: in the shown photo; % head: of the head's height. Lines: to the "
                    "nearest edge of the photo; keypoints: to the fitted landmark (where the "
                    "keypoint came from); outline: the mesh's to the photo's silhouette (the "
                    "share of it near)."
                ).classes("text-caption text-grey-7")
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

    def _show_user(self, entry: Entry) -> None:
        """The keypoints moved here, listed (and every user keypoint, exactly, in
        ``data-points``)."""
        first = entry.initial_user
        moved = [
            f"{view} {name} ({p[0]:.0f}, {p[1]:.0f})"
            for view, points in entry.user.items()
            for name, p in points.items()
            if first.get(view, {}).get(name) != p
        ]
        back = [
            f"{view} {name}"
            for view, points in first.items()
            for name in points
            if name not in entry.user.get(view, {})
        ]
        text = ("Moved here: " + ", ".join(moved)) if moved else ""
        if back:
            text += ("; " if text else "") + "no longer given: " + ", ".join(back)
        self.user_label.set_text(text)
        self.user_label.props(f"data-points='{json.dumps(entry.user)}'")

    async def _draw(
        self,
        entry: Entry,
        face: Face,
        display: dict[str, Any],
        still: Callable[[], bool] = lambda: True,
    ) -> None:
        """Draw ``face`` (shown through ``display``) over the entry's photos, if ``still()``
        once the shapes are made."""
        photos = entry.photos
        if photos is None:
            return
        kps = shown_keypoints(face, display)
        drawn = await asyncio.to_thread(
            lambda: {v: overlay.shapes(face, kps, display, photos[v], v) for v in VIEWS}
        )
        if not still():
            return
        for view in VIEWS:
            photo = photos[view]
            self.canvases[view].show(
                self._photo_url(photo, view), photo.shape[:2], drawn[view], True
            )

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
        self._show_user(entry)
        face = entry.face
        if not editable or not isinstance(face, Face):
            self.table.rows = []
            self.table.update()
            return
        display = dict(entry.display)
        await self._draw(entry, face, display, lambda: entry.face is face and s.entry is entry)
        rows = await asyncio.to_thread(overlay.residual_rows, face, display)
        if entry.face is face:  # not re-fitted meanwhile
            self.table.rows = rows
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
        await self.refit(
            entry, user, f"{view} {name} moved", [*entry.history, entry.user], [], drop=True
        )

    async def refit(
        self,
        entry: Entry,
        user: UserPoints,
        what: str,
        history: list[UserPoints],
        future: list[UserPoints],
        *,
        drop: bool = False,
    ) -> None:
        """Fit the entry with ``user`` keypoints (undo and redo stacks ``history`` and
        ``future``) and show the mesh, then the textured face; a failed fit puts the
        keypoints back."""
        before = (entry.user, entry.history, entry.future)
        edit = entry.edit(user, history, future)
        self.undo_button.set_enabled(bool(entry.history))
        self.redo_button.set_enabled(bool(entry.future))
        self._show_user(entry)
        self.state.message("")  # an earlier message is about something else
        self.busy.set_visibility(True)
        self.status.set_text(f"{what}: fitting…")
        loop = asyncio.get_running_loop()
        t0 = time.perf_counter()
        mesh_s: list[float] = []
        previews: list[asyncio.Task[None]] = []

        def on_mesh(mesh: Face) -> None:  # from the fitting thread
            mesh_s.append(time.perf_counter() - t0)
            loop.call_soon_threadsafe(
                lambda: previews.append(
                    background_tasks.create(self.show_mesh(entry, edit, mesh, what))
                )
            )

        try:
            face = await asyncio.to_thread(self.state.session.refit, entry, edit, on_mesh)
        except Exception as exc:  # a FacersError says what is wrong; anything else is a bug
            if not isinstance(exc, FacersError):
                log.exception("the re-fit failed")
            if entry.edits == edit:
                entry.user, entry.history, entry.future = before
                self.busy.set_visibility(False)
                self.status.set_text("")
                self.state.message(f"The fit failed: {exc}", "negative")
                await self.refresh()  # the dragged point goes back
            return
        # (the preview was started before the fit returned: the view shows it first)
        for task in previews:
            try:
                await task
            except Exception:  # a preview that failed is replaced by the face next
                log.exception("the re-fitted mesh could not be shown")
        if face is None or entry.edits != edit:  # a newer edit is being fitted
            return
        self.busy.set_visibility(False)
        took = time.perf_counter() - t0
        mesh_part = f"mesh {mesh_s[0]:.1f} s, " if mesh_s else ""
        self.status.set_text(f"{what}: fitted ({mesh_part}textured {took:.1f} s)")
        if self.state.pair is None and self.state.entry is entry:
            try:
                await self.state.show_entry(keep_camera=True)
            except Exception as exc:  # (the browser did not answer: say so, not "fitted")
                log.exception("the re-fitted face could not be shown")
                self.status.set_text(f"{what}: fitted, not shown ({exc!r})")

    async def show_mesh(self, entry: Entry, edit: int, mesh: Face, what: str) -> None:
        """The re-fitted mesh, before its texture: its vertices into the 3D view (which keeps
        the shown face's texture), its lines and keypoints over the photos."""
        s = self.state
        if entry.edits != edit or s.pair is not None or s.entry is not entry:
            return
        self.status.set_text(f"{what}: mesh fitted, texturing…")
        if s.shown == (entry.name, entry.version):
            shown = entry.face
            url = await asyncio.to_thread(
                positions_file, shown, mesh.vertices, s.session.files, f"{entry.name}-e{edit}"
            )
            if entry.edits == edit and s.shown == (entry.name, entry.version):
                await s.view.set_positions(url)
        version = entry.version

        def still() -> bool:  # neither a newer edit nor the textured face yet
            return entry.edits == edit and entry.version == version and s.entry is entry

        if still():
            background_tasks.create(self._draw(entry, mesh, {}, still), name="photos-mesh")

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
        data = await e.file.read()
        e.sender.run_method("reset")  # (a button again, not the last file's progress)
        try:
            user = read_keypoints_upload(data, e.file.name, entry)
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
            e.sender.run_method("reset")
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
