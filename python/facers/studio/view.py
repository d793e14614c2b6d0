"""The studio's 3D view: a NiceGUI element around ``view.js`` (three.js, NiceGUI's bundle).

The face travels as a ``.glb`` by URL (:mod:`facers.studio.assets`); per change only small state
crosses the socket: the muscle weights and the jaw angle (:meth:`FaceView.set_pose`), the morph's
t (:meth:`FaceView.set_t`), a camera (:meth:`FaceView.set_camera`); a re-fitted mesh's vertices
come by URL too (:meth:`FaceView.set_positions`). The view draws on demand,
never on a timer. The sliders that drive it are :class:`Slider`: each moves at once in the
browser, so key presses and drags faster than the server's answer are not lost.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from nicegui import ui
from nicegui.awaitable_response import AwaitableResponse

__all__ = ["FaceView", "Slider"]


class FaceView(ui.element, component="view.js"):
    """A textured, posable head in the page.

    Parameters
    ----------
    name : str
        The view's key in the page's ``window.facersStudio.views`` (tests and benchmarks read
        its ``state()`` there).
    width, height : int
        Canvas size in CSS pixels (drawn at one device pixel per CSS pixel, so the canvas is
        the image a :class:`facers.Camera` of this size renders).
    background : (3,) int
        Clear colour, RGB 0..255 (facers.render's default).
    """

    def __init__(
        self, name: str, width: int, height: int, background: Sequence[int] = (24, 24, 28)
    ) -> None:
        super().__init__()
        self._props["name"] = name
        self._props["width"] = int(width)
        self._props["height"] = int(height)
        self._props["background"] = [int(c) for c in background]
        self.width = int(width)
        self.height = int(height)

    def load(self, spec: Mapping[str, Any]) -> AwaitableResponse:
        """Load a face or a pair (a spec from :mod:`facers.studio.assets`); awaitable."""
        return self.run_method("load", dict(spec), timeout=60)

    def set_pose(self, weights: Sequence[float], jaw_deg: float, seq: int | None = None) -> None:
        """Morph-target weights (one per muscle, the spec's order) and the jaw angle."""
        self.run_method("set_pose", [float(w) for w in weights], float(jaw_deg), seq)

    def animate_to(
        self, weights: Sequence[float], jaw_deg: float, seconds: float, seq: int | None = None
    ) -> AwaitableResponse:
        """Ease (smoothstep) from the shown pose to this one over ``seconds``; awaitable."""
        return self.run_method(
            "animate_to",
            [float(w) for w in weights],
            float(jaw_deg),
            float(seconds),
            seq,
            timeout=seconds + 10,
        )

    def set_t(self, t: float, seq: int | None = None) -> None:
        """The morph's t in [0, 1] (a pair only): shape target, muscle blend, texture blend."""
        self.run_method("set_t", float(t), seq)

    def set_positions(self, url: str) -> AwaitableResponse:
        """Move the shown mesh's vertices to the positions and normals in the file at ``url``
        (:func:`facers.studio.assets.positions_file`); texture, targets and pose stay.
        Awaitable."""
        return self.run_method("set_positions", url, timeout=60)

    def set_camera(self, camera: Mapping[str, Any]) -> None:
        """A camera spec (:func:`facers.studio.assets.camera_spec`)."""
        self.run_method("set_camera", dict(camera))

    def get_camera(self) -> AwaitableResponse:
        """The view's current camera as a spec (after orbiting); awaitable."""
        return self.run_method("get_camera")

    def set_overlays(self, **overlays: bool) -> None:
        """``wireframe=`` and ``lines=`` (the feature lines)."""
        self.run_method("set_overlays", {k: bool(v) for k, v in overlays.items()})


class Slider(ui.slider):
    """A slider whose value is set in the browser, not after the server's echo.

    NiceGUI's slider takes its value from the server's echo of each change (``LOOPBACK``): on
    a busy machine the echo of an earlier key press can arrive after a later press and move
    the slider back, so five presses of PageUp could leave t at 0.3. Here the browser keeps
    its own value and the server follows (throttled, the last value always sent).
    """

    LOOPBACK = False
