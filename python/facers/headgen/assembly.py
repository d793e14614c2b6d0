"""The generic head put together: skin, eyeballs and ears in one mesh, smoothed, fitted to
Table 1, made exactly symmetric and rigged (:func:`generate`); and the packaged asset that
``python -m facers.headgen`` writes (:func:`write_asset`).
"""

from __future__ import annotations

from typing import Any, NamedTuple

import numpy as np

from .anatomy import EYE_CENTRE, JAW_PIVOT, F, Idx
from .mesh import (
    SkinGrid,
    _build_skin,
    _Builder,
    _ear_mesh,
    _eyeball,
    _fit_to_table,
    _orient_components,
    _smooth_skin,
)
from .rig import FEATURE_LINES, _jaw_weights, _nearest, feature_lines, landmarks


class GeneratedHead:
    """Everything :func:`generate` makes: the mesh (float64 here; the asset stores float32) and
    its rig, in the shapes of :class:`facers.Head`."""

    def __init__(self) -> None:
        self.vertices: F = np.zeros((0, 3))
        self.triangles: Idx = np.zeros((0, 3), np.int64)
        self.feature_lines: dict[str, list[int]] = {}
        self.landmarks: dict[str, int] = {}
        self.muscles: list[dict[str, Any]] = []
        self.jaw_pivot: F = np.asarray(JAW_PIVOT, dtype=np.float64)
        self.jaw_weights: F = np.zeros(0)


class _Assembled(NamedTuple):
    """The mesh before its rig."""

    v: F  #: vertices (n, 3), float32 values in float64
    t: Idx  #: triangles (m, 3)
    mirror: Idx  #: vertex i ↔ mirror[i] under x → −x
    info: dict[str, Any]  #: the skin's bookkeeping (:func:`~facers.headgen.mesh._build_skin`)
    skin: Idx  #: the outer skin's vertices (the mouth pocket left out)
    ear_r: Idx  #: the right ear's vertices


def _assemble(ends: F) -> _Assembled:
    """Skin, eyeballs and ears in one mesh, smoothed, moved so the skin passes through
    ``ends`` (Table 1's muscle ends, in mirror pairs), symmetric to float precision."""
    grid = SkinGrid()
    b = _Builder()
    info = _build_skin(b, grid)
    n_skin_all = int(info["n_skin_all"])
    skin_surface = np.setdiff1d(np.arange(n_skin_all), info["pocket"])
    # eyeballs: the left one (+x) built, the right one its mirror
    ev, et = _eyeball(np.asarray(EYE_CENTRE))
    eye_l = b.add_verts(ev)
    b.add_tris(et + eye_l[0])
    eye_r = b.add_verts(ev * [-1.0, 1.0, 1.0])
    b.add_tris(et[:, ::-1] + eye_r[0])
    # ears: the right one (−x) built, the left one its mirror
    av, at = _ear_mesh()
    ear_r = b.add_verts(av)
    b.add_tris(at + ear_r[0])
    ear_l = b.add_verts(av * [-1.0, 1.0, 1.0])
    b.add_tris(at[:, ::-1] + ear_l[0])
    mirror = np.concatenate([b.mirror[0], eye_r, eye_l, ear_l, ear_r])
    v, t = b.arrays()
    t = _orient_components(v, t)
    v = _smooth_skin(v, t, skin_surface, info)
    v, _ = _fit_to_table(v, skin_surface, ends)
    # exact symmetry: average each vertex with its mirror image
    v = 0.5 * (v + v[mirror] * [-1.0, 1.0, 1.0])
    v = v.astype(np.float32).astype(np.float64)  # what the asset stores
    return _Assembled(v, t, mirror, info, skin_surface, ear_r)


def generate() -> GeneratedHead:
    """Build the generic head and its rig (deterministic; takes a few seconds)."""
    from ..tables import muscle_rows

    rows = muscle_rows()
    ends = np.array([[r.skin, r.bone] for r in rows], dtype=np.float64).reshape(-1, 3)
    mesh = _assemble(ends)
    v = mesh.v
    head = GeneratedHead()
    head.vertices, head.triangles = v, mesh.t
    head.feature_lines = feature_lines(v, mesh.t, mesh.info, mesh.mirror, mesh.skin, mesh.ear_r)
    head.landmarks = landmarks(v, head.feature_lines, mesh.info)
    # muscles: Table 1's numbers verbatim, each end attached to its nearest skin vertex
    for r in rows:
        head.muscles.append(
            {
                "name": r.name, "skin": list(r.skin), "bone": list(r.bone),
                "rs": r.rs, "rf": r.rf, "zone_deg": r.zone_deg, "k": r.k,
                "skin_vertex": _nearest(v, mesh.skin, r.skin),
                "bone_vertex": _nearest(v, mesh.skin, r.bone),
            }
        )  # fmt: skip
    head.jaw_weights = _jaw_weights(v, mesh.t, mesh.info, len(v))
    return head


# --- the packaged asset ---------------------------------------------------------------------


def rig_document(head: GeneratedHead) -> dict[str, Any]:
    """The rig as the JSON document :func:`facers.head.load_head` reads (format version 1),
    written by :func:`facers.head.rig_document` (the jaw weights as generated, float64)."""
    from ..head import Head, Jaw, MuscleSpec
    from ..head import rig_document as document

    rigged = Head(
        head.vertices.astype(np.float32), head.triangles,
        {name: np.asarray(line, np.int64) for name, line in head.feature_lines.items()},
        {name: FEATURE_LINES[name][0] for name in head.feature_lines},
        {name: FEATURE_LINES[name][1] for name in head.feature_lines},
        head.landmarks, [MuscleSpec(**m) for m in head.muscles],
        Jaw(pivot=head.jaw_pivot, weights=head.jaw_weights.astype(np.float32)),
    )  # fmt: skip
    return document(rigged, weights=head.jaw_weights, generator="facers.headgen")


def write_asset(head: GeneratedHead, directory: Any) -> None:
    """Write ``generic_head.obj`` and ``generic_head.rig.json`` into ``directory``."""
    import json
    from pathlib import Path

    from ..head import GENERIC_OBJ, GENERIC_RIG, write_obj

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    write_obj(d / GENERIC_OBJ, head.vertices, head.triangles)
    text = json.dumps(rig_document(head), separators=(",", ":"))
    (d / GENERIC_RIG).write_text(text + "\n", encoding="utf-8")


def main() -> None:
    """Regenerate the packaged asset in ``facers/data`` (``python -m facers.headgen``)."""
    from pathlib import Path

    head = generate()
    out = Path(__file__).resolve().parents[1] / "data"
    write_asset(head, out)
    print(f"wrote {out}: {len(head.vertices)} vertices, {len(head.triangles)} triangles")
