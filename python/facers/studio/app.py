"""The studio app: the command line, the page that wires the panels, the file route, the server.

``python -m facers.studio [FACE.face ...] [--front F --left L --right R] [--port 8080]
[--host 127.0.0.1] [--open]`` (also ``facers studio``). The page is a 3D view beside five
panels (:mod:`facers.studio.photos`, ``head``, ``expressions``, ``morph``, ``export``); they
share one :class:`facers.studio.state.PageState`. The server is NiceGUI's (FastAPI, uvicorn):
every script, style and font it serves is its own, so the page needs nothing beyond loopback.
"""

from __future__ import annotations

import argparse
import asyncio
import ipaddress
import socket
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Literal

from ..errors import FacersError, InputError

__all__ = ["build_parser", "main"]


#: The 3D view's canvas (CSS pixels; one device pixel each).
VIEW_SIZE = (560, 560)

EPILOG = """examples:
  facers studio person.face                       # edit, animate and export a fitted face
  facers studio alice.face bob.face               # two faces: morph between them
  facers studio --front f.jpg --left l.jpg --right r.jpg   # fit three photos first
  facers studio person.face --port 8090 --open    # another port; open a browser tab

The studio listens on 127.0.0.1 (this machine only) unless --host says otherwise. Stop it with
Ctrl+C."""


def build_parser() -> argparse.ArgumentParser:
    """The studio's argument parser (``facers studio`` uses the same)."""
    p = argparse.ArgumentParser(
        prog="facers studio",
        description="The editorial system in a browser: fit a face to photos and correct its "
        "keypoints, pose it with the 18 muscles and the jaw, play Table 2's presets, morph "
        "between two faces, and download .glb, .obj or .face files.",
        epilog=EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("faces", nargs="*", type=Path, metavar="FACE", help="fitted .face files")
    p.add_argument("--front", type=Path, help="a front photo to fit (with --left and --right)")
    p.add_argument("--left", type=Path, help="the subject's left profile")
    p.add_argument("--right", type=Path, help="the subject's right profile")
    p.add_argument("--port", type=int, default=8080, help="port to listen on (default 8080)")
    p.add_argument(
        "--host",
        default="127.0.0.1",
        help="address to listen on (default 127.0.0.1, this machine only; 0.0.0.0 opens the "
        "studio to the network)",
    )
    p.add_argument("--open", action="store_true", help="open the studio in a browser tab")
    return p


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _check_port(host: str, port: int) -> None:
    if not 0 < port < 65536:
        raise InputError(f"--port: expected 1..65535, got {port}")
    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as s:
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            s.bind((host, port))
        except OSError as exc:
            raise InputError(
                f"--host/--port: cannot listen on {host}:{port} ({exc.strerror})"
            ) from None


def _session(args: argparse.Namespace) -> Any:
    """The session of the command line's faces and photos (fitted before the server starts)."""
    from ..head import load_generic
    from ._fit import load, load_photo
    from .session import Entry, Session

    photos = [args.front, args.left, args.right]
    if any(p is not None for p in photos) and not all(p is not None for p in photos):
        raise InputError("--front, --left, --right: give all three photos or none")
    faces = [(path.stem, load(path)) for path in args.faces]  # fail before serving anything
    loaded = None
    if all(p is not None for p in photos):
        loaded = {
            v: load_photo(p, v) for v, p in zip(("front", "left", "right"), photos, strict=True)
        }
    session = Session()
    for name, face in faces:
        session.add(Entry.from_face(name, face), current=False)
    if loaded is not None:
        print(f"facers studio: fitting {args.front.name}, {args.left.name}, {args.right.name} …")
        entry = session.fit_new(args.front.stem, loaded)
        session.current = entry.name
    if not session.entries:
        session.add(Entry.from_face("generic head", load_generic()))
    elif loaded is None:
        session.current = next(iter(session.entries))
    return session


class _UploadLimit:
    """Refuses upload requests larger than ``limit`` bytes before they are read (the page's
    own check refuses them first; this one holds for any client)."""

    def __init__(self, app: Any, limit: int) -> None:
        self.app = app
        self.limit = limit

    async def __call__(self, scope: Any, receive: Any, send: Any) -> None:
        if (
            scope["type"] == "http"
            and scope.get("method") == "POST"
            and "/upload/" in scope["path"]
        ):
            length = dict(scope.get("headers") or []).get(b"content-length")
            if length is None or not length.isdigit() or int(length) > self.limit:
                await send(
                    {
                        "type": "http.response.start",
                        "status": 413,
                        "headers": [(b"content-type", b"text/plain")],
                    }
                )
                await send({"type": "http.response.body", "body": b"upload too large"})
                return
        await self.app(scope, receive, send)


def _build(session: Any) -> Any:
    """Register the file route and the middleware; return the page function."""
    from fastapi import HTTPException
    from fastapi.responses import FileResponse
    from nicegui import app, ui

    from .export import ExportPanel
    from .expressions import ExpressionsPanel
    from .head import HeadPanel
    from .morph import MorphPanel
    from .photos import PhotosPanel
    from .session import LIMITS
    from .state import PageState
    from .view import FaceView

    @app.get("/studio/files/{token}/{name}", include_in_schema=False)
    def _file(token: str, name: str) -> FileResponse:
        served = session.files.lookup(token, name)
        if served is None:
            raise HTTPException(status_code=404, detail="no such file in this session")
        return FileResponse(
            served.path,
            media_type=served.media_type,
            filename=served.name if served.download else None,
            content_disposition_type="attachment" if served.download else "inline",
            headers={"Cache-Control": "private, max-age=3600"},
        )

    app.add_middleware(_UploadLimit, limit=max(LIMITS.values()) + 2**20)
    app.on_shutdown(session.close)

    async def page() -> None:
        ui.page_title("facers studio")
        ui.add_css(
            ".facers-message{min-height:1.5em} body{background:#f5f5f7}"
            " .q-tab-panel{padding:8px 12px}"
            " .facers-upload{width:12rem} .facers-upload .q-uploader__list{display:none}"
            " .facers-upload .q-uploader__subtitle{display:none}"
        )
        with (
            ui.row()
            .classes("full-width items-center q-px-md q-py-sm")
            .style("background:#1d1d22;color:#eee")
        ):
            ui.label("facers studio").classes("text-h6")
            ui.label("A Practical Editorial System — Mei Li 2002").classes("text-caption")
            message = ui.label().classes("facers-message q-ml-lg").props("data-role=message")
        with ui.row().classes("full-width no-wrap items-start q-pa-sm q-gutter-md"):
            with ui.column().classes("items-center"):
                view = FaceView("head", *VIEW_SIZE)
            state = PageState(session, view)

            def show_message(text: str, kind: str) -> None:
                if not text:  # clear the last message
                    message.set_text("")
                    return
                colour = {"negative": "#ff8a80", "warning": "#ffd180", "positive": "#b9f6ca"}
                message.set_text(text)
                message.style(f"color:{colour.get(kind, '#eee')}")
                kinds: dict[str, Literal["negative", "warning", "positive", "info"]] = {
                    "negative": "negative",
                    "warning": "warning",
                    "positive": "positive",
                }
                ui.notify(text, type=kinds.get(kind, "info"), position="top")

            state.set_messenger(show_message)
            with ui.column().classes("col").style("min-width:0"):
                with ui.tabs().props("dense no-caps align=left") as tabs:
                    names = ("Photos", "Head", "Expressions", "Morph", "Export")
                    tab = {n: ui.tab(n).props(f"data-tab={n.lower()}") for n in names}
                with ui.tab_panels(tabs, value=tab["Head"]).classes("full-width"):
                    with ui.tab_panel(tab["Photos"]):
                        PhotosPanel(state)
                    with ui.tab_panel(tab["Head"]):
                        HeadPanel(state)
                    with ui.tab_panel(tab["Expressions"]):
                        ExpressionsPanel(state)
                    with ui.tab_panel(tab["Morph"]):
                        morph = MorphPanel(state)
                    with ui.tab_panel(tab["Export"]):
                        ExportPanel(state)
        # Another page may add faces to the session: offer them for the morph here too. (The
        # session calls back from fitting threads; the page is updated on the event loop.)
        loop = asyncio.get_running_loop()

        def library_changed(name: str) -> None:
            loop.call_soon_threadsafe(morph.refresh)

        session.on_change(library_changed)
        ui.context.client.on_delete(lambda: session.remove_listener(library_changed))
        await ui.context.client.connected()
        try:
            await state.show_entry()
        except FacersError as exc:
            state.message(str(exc), "negative")
        ui.run_javascript("document.body.dataset.studioReady = '1'")

    return page


def main(argv: Sequence[str] | None = None) -> int:
    """Run the studio until interrupted; returns the exit status."""
    args = build_parser().parse_args(argv)
    try:
        _check_port(args.host, args.port)
        session = _session(args)
    except FacersError as exc:
        print(f"facers studio: error: {exc}", file=sys.stderr)
        return 2
    from nicegui import ui

    page = _build(session)
    shown = f"[{args.host}]" if ":" in args.host else args.host
    url = f"http://{shown}:{args.port}/"
    if not _is_loopback(args.host):
        print(
            f"facers studio: listening on {args.host}: the studio is reachable from other "
            "machines on the network, with no password (use --host 127.0.0.1 to keep it local)",
            file=sys.stderr,
        )
        url = f"http://127.0.0.1:{args.port}/" if args.host in ("0.0.0.0", "::") else url
    print(f"facers studio: {url} (Ctrl+C to stop)", flush=True)
    from starlette.middleware.gzip import DEFAULT_EXCLUDED_CONTENT_TYPES, GZipMiddleware

    from .assets import OCTETS

    def gzip(asgi: Any) -> GZipMiddleware:
        # NiceGUI's scripts and styles are worth compressing; the session's meshes, images and
        # videos are binary (and on loopback): compressing a 1350² face's 8 MB .glb at level 9
        # costs the server a second.
        binary = ("model/gltf-binary", "image/png", "image/jpeg", "video/mp4")
        return GZipMiddleware(
            asgi, exclude_content_types=(*DEFAULT_EXCLUDED_CONTENT_TYPES, *binary, OCTETS)
        )

    try:
        ui.run(
            page,
            host=args.host,
            port=args.port,
            title="facers studio",
            reload=False,
            show=bool(args.open),
            show_welcome_message=False,
            binding_refresh_interval=None,
            tailwind=False,
            uvicorn_logging_level="warning",
            favicon="🙂",
            gzip_middleware_factory=gzip,
            # a busy machine may take seconds to connect a page's socket: wait for it
            reconnect_timeout=20.0,
        )
    except KeyboardInterrupt:  # Ctrl+C: the server has shut down
        pass
    print("facers studio: stopped", flush=True)
    return 0
