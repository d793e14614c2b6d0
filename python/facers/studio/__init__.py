"""facers studio: the editorial system in a browser (Mei Li 2002's title).

``facers studio person.face`` (or ``python -m facers.studio``) serves a page on 127.0.0.1 with
a 3D view of the face and five panels:

- **Photos** (:mod:`.photos`): the three photos with the fit drawn over them; drag a keypoint
  and the face's :class:`facers.Fit` re-runs from the stage it affects (mesh first, then the
  texture); undo/redo; the keypoints JSON; the residuals, worst first.
- **Head** (:mod:`.head`): facers' named views, orthographic or perspective, wireframe and
  feature lines.
- **Expressions** (:mod:`.expressions`): 18 muscle sliders and the jaw, Table 2's presets eased
  in, a recording through :func:`facers.render`.
- **Morph** (:mod:`.morph`): two faces and t, shape and texture (eq. 9) in the browser.
- **Export** (:mod:`.export`): ``.glb``, ``.obj`` (+ MTL + PNG), ``.face`` of what is shown.

The studio sits on the API (``load``, ``Fit``, ``fit_of_face``, ``residuals``, ``pose``,
``morph``, ``export``, ``render``; :mod:`._fit` is where it takes the fit's): :mod:`.session`
holds the faces and the files, :mod:`.assets` makes what the view loads, :mod:`.state` is one
page's state, :mod:`.view` the 3D view (three.js from NiceGUI's bundle), :mod:`.app` the command
line and the page. NiceGUI is imported only here, never by
``import facers``.
"""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["main"]


def main(argv: Sequence[str] | None = None) -> int:
    """Run the studio (``facers studio --help``); returns the exit status."""
    try:
        from .app import main as run
    except ImportError as exc:  # nicegui is the studio's own dependency
        import sys

        print(
            f"facers studio: error: the studio needs NiceGUI ({exc}); install it with "
            "pip install 'facers[studio]' or pip install 'nicegui>=4.2,<5'",
            file=sys.stderr,
        )
        return 2
    return run(argv)
