"""The generic head's mesh: the skin grid cast onto :func:`~facers.headgen.anatomy.skin_sdf`,
the lip slit and mouth pocket, the eyeballs, the marched ears, the smoothing and the fit to
Table 1's muscle ends (steps 1–5 of :mod:`facers.headgen`'s docstring).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .anatomy import (
    EYE_RADIUS,
    MOUTH_HALF_WIDTH,
    MOUTH_Y,
    NECK_CUT_Y,
    F,
    Idx,
    ear_sdf,
    skin_sdf,
)

# --- the skin grid --------------------------------------------------------------------------

#: Ray centre for the upper rows (inside the skull) and the neck axis for the lower rows.
_CENTRE = np.array([0.0, 0.22, 0.0])
_NECK_AXIS_Z = -0.12
#: Grid size: columns (even, so that column j and its mirror nu - j both exist), rows.
N_COLS = 144
N_ROWS_HEAD = 118
N_ROWS_NECK = 16


def _sdf_chunked(p: F, chunk: int = 65536) -> F:
    return np.concatenate([skin_sdf(p[i : i + chunk]) for i in range(0, len(p), chunk)])


def _last_inside(origins: F, dirs: F, r_max: float, steps: int = 90) -> F:
    """Distance along each ray to the outermost zero of :func:`skin_sdf` (bisection refined)."""
    r = np.linspace(0.0, r_max, steps)
    pts = origins[:, None, :] + r[None, :, None] * dirs[:, None, :]
    inside = _sdf_chunked(pts.reshape(-1, 3)).reshape(len(origins), steps) < 0.0
    last = steps - 1 - np.argmax(inside[:, ::-1], axis=1)
    lo = r[last]
    hi = r[np.minimum(last + 1, steps - 1)]
    for _ in range(26):
        mid = 0.5 * (lo + hi)
        ins = _sdf_chunked(origins + mid[:, None] * dirs) < 0.0
        lo = np.where(ins, mid, lo)
        hi = np.where(ins, hi, mid)
    return 0.5 * (lo + hi)  # type: ignore[no-any-return]


def _azimuths() -> F:
    """Column azimuths u (0 = facing +z, +π/2 = +x), denser at the face: u = πt − β sin πt."""
    t = -1.0 + 2.0 * np.arange(N_COLS) / N_COLS
    u = np.pi * t - 0.55 * np.sin(np.pi * t)
    return u


def _row_fractions() -> F:
    """Polar fractions of the head rows in (0, 1], denser over the face (fraction 0.33..1)."""
    f = np.linspace(0.0, 1.0, 2001)
    density = 1.0 + 1.6 / (1.0 + np.exp(-(f - 0.36) / 0.03))
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(f))])
    cum /= cum[-1]
    return np.interp(np.arange(1, N_ROWS_HEAD + 1) / N_ROWS_HEAD, cum, f)


def _polar_max(u: F) -> F:
    """The last head row's polar angle per column: far under the chin at the front, less at
    the back, where the neck starts higher."""
    return np.radians(118.0 + 47.0 * 0.5 * (1.0 + np.cos(u)))


def _head_dirs(frac: F, u: F) -> F:
    theta = frac[:, None] * _polar_max(u)[None, :]
    return np.stack([np.sin(theta) * np.sin(u), np.cos(theta), np.sin(theta) * np.cos(u)], axis=-1)


def _mouth_fraction(u0: float = 0.0) -> float:
    """The polar fraction whose ray at the front column hits the lip line y = MOUTH_Y."""
    lo, hi = 0.7, 0.95
    for _ in range(40):
        mid = 0.5 * (lo + hi)
        d = _head_dirs(np.array([mid]), np.array([u0]))[0]
        r = _last_inside(_CENTRE[None, :], d, 1.3)
        y = _CENTRE[1] + r[0] * d[0, 1]
        lo, hi = (mid, hi) if y > MOUTH_Y else (lo, mid)
    return 0.5 * (lo + hi)


class SkinGrid:
    """The skin as a (rows, cols) grid of points, plus its top pole and the neck cap centre."""

    def __init__(self) -> None:
        u = _azimuths()
        frac = _row_fractions()
        fm = _mouth_fraction()
        self.mouth_row = int(np.argmin(np.abs(frac - fm)))
        frac[self.mouth_row] = fm
        dirs = _head_dirs(frac, u)  # (R, C, 3)
        rows, cols = dirs.shape[:2]
        origins = np.broadcast_to(_CENTRE, (rows * cols, 3))
        r = _last_inside(origins, dirs.reshape(-1, 3), 1.35)
        head = _CENTRE + r[:, None] * dirs.reshape(-1, 3)
        head = head.reshape(rows, cols, 3)
        # neck rows: horizontal rays from the neck axis, from just below the last head row
        top = head[-1, :, 1] - 0.035
        s = (np.arange(1, N_ROWS_NECK + 1) / N_ROWS_NECK) ** 1.15
        ys = top[None, :] + (NECK_CUT_Y - top[None, :]) * s[:, None]  # (N, C)
        ndirs = np.stack([np.sin(u), np.zeros_like(u), np.cos(u)], axis=-1)
        nd = np.broadcast_to(ndirs, (N_ROWS_NECK, cols, 3)).reshape(-1, 3)
        no = np.stack([np.zeros(ys.size), ys.ravel(), np.full(ys.size, _NECK_AXIS_Z)], axis=-1)
        rn = _last_inside(no, nd, 0.9)
        neck = (no + rn[:, None] * nd).reshape(N_ROWS_NECK, cols, 3)
        self.points: F = np.concatenate([head, neck], axis=0)
        top_r = _last_inside(_CENTRE[None, :], np.array([[0.0, 1.0, 0.0]]), 1.35)[0]
        self.pole: F = _CENTRE + np.array([0.0, top_r, 0.0])
        self.cap: F = np.array([0.0, NECK_CUT_Y, float(self.points[-1, :, 2].mean())])
        self.u = u
        self.cols = cols
        self.rows = self.points.shape[0]


# --- mesh assembly ----------------------------------------------------------------------------


class _Builder:
    """Vertices, triangles and the mirror map (vertex i ↔ mirror[i] under x → −x)."""

    def __init__(self) -> None:
        self.verts: list[F] = []
        self.tris: list[Idx] = []
        self.mirror: list[Idx] = []
        self.n = 0

    def add_verts(self, v: F) -> Idx:
        ids = np.arange(self.n, self.n + len(v))
        self.verts.append(np.asarray(v, dtype=np.float64).reshape(-1, 3))
        self.n += len(v)
        return ids

    def add_tris(self, t: Any) -> None:
        self.tris.append(np.asarray(t, dtype=np.int64).reshape(-1, 3))

    def arrays(self) -> tuple[F, Idx]:
        return np.concatenate(self.verts), np.concatenate(self.tris)


def _tube(b: _Builder, loop_a: Idx, loop_b: Idx) -> None:
    """Quads between two closed loops of equal length (same ordering)."""
    a1, b1 = np.roll(loop_a, -1), np.roll(loop_b, -1)
    b.add_tris(np.stack([loop_a, a1, b1], axis=1))
    b.add_tris(np.stack([loop_a, b1, loop_b], axis=1))


def _build_skin(b: _Builder, g: SkinGrid) -> dict[str, Any]:
    """Skin grid with the lip slit and the mouth pocket; returns the index bookkeeping."""
    rows, cols = g.rows, g.cols
    pole = int(b.add_verts(g.pole[None])[0])
    grid = b.add_verts(g.points.reshape(-1, 3)).reshape(rows, cols)
    m = g.mouth_row
    front = cols // 2  # u = 0
    j = np.arange(cols)
    j1 = (j + 1) % cols
    xm = g.points[m, :, 0]
    # the slit: columns between the mouth corners (the corner columns are those nearest ±x_c)
    half = int(np.argmin(np.abs(xm[front : front + cols // 4] - MOUTH_HALF_WIDTH)))
    corner_r, corner_l = front - half, front + half  # subject's right (−x) and left (+x)
    inner = np.arange(corner_r + 1, corner_l)
    x_in = g.points[m, inner, 0]
    gap = 0.0018 * np.sqrt(np.clip(1.0 - (x_in / MOUTH_HALF_WIDTH) ** 2, 0.0, 1.0))
    lower_pts = g.points[m, inner].copy()
    lower_pts[:, 1] -= gap
    b.verts[-1].reshape(rows, cols, 3)[m, inner, 1] += gap
    lower = b.add_verts(lower_pts)
    below = grid.copy()  # row m as seen from the row below it
    below[m, inner] = lower
    # head grid quads, outward winding (u grows towards +x, rows grow downwards)
    b.add_tris(np.stack([np.full(cols, pole), grid[0, j], grid[0, j1]], axis=1))
    # quad diagonals mirror too (so x → −x maps the mesh onto itself, feature lines included)
    a_side = j >= front
    for i in range(rows - 1):
        top = below[i] if i == m else grid[i]
        bot = grid[i + 1]
        ja, jb = j[a_side], j[~a_side]
        ja1, jb1 = j1[a_side], j1[~a_side]
        b.add_tris(np.stack([top[ja], bot[ja], top[ja1]], axis=1))
        b.add_tris(np.stack([top[ja1], bot[ja], bot[ja1]], axis=1))
        b.add_tris(np.stack([top[jb], bot[jb], bot[jb1]], axis=1))
        b.add_tris(np.stack([top[jb], bot[jb1], top[jb1]], axis=1))
    cap = int(b.add_verts(g.cap[None])[0])
    b.add_tris(np.stack([np.full(cols, cap), grid[-1, j1], grid[-1, j]], axis=1))
    # the mouth pocket: rings behind the slit, zipped shut at the back
    pts = np.concatenate(b.verts)
    corners = np.array([grid[m, corner_r], grid[m, corner_l]])
    upper_chain = np.concatenate([[corners[0]], grid[m, inner], [corners[1]]])
    lower_chain = np.concatenate([[corners[0]], lower, [corners[1]]])
    loop = np.concatenate([upper_chain, lower_chain[-2:0:-1]])
    base = pts[loop]
    side = np.concatenate([np.ones(len(upper_chain)), -np.ones(len(lower_chain) - 2)])
    prof = np.sqrt(np.clip(1.0 - (base[:, 0] / MOUTH_HALF_WIDTH) ** 2, 0.0, 1.0))
    first_pocket_tri = sum(len(x) for x in b.tris)
    rings = [loop]
    for depth, height, shrink in ((0.012, 0.006, 0.97), (0.04, 0.03, 0.9), (0.08, 0.045, 0.8),
                                  (0.12, 0.04, 0.68), (0.15, 0.016, 0.55)):  # fmt: skip
        ring = base.copy()
        ring[:, 0] *= shrink
        ring[:, 1] = MOUTH_Y + side * height * prof**0.8
        ring[:, 2] -= depth
        ids = b.add_verts(ring)
        _tube(b, rings[-1], ids)
        rings.append(ids)
    first_zip_tri = sum(len(x) for x in b.tris)
    last = rings[-1]
    n_up = len(upper_chain)
    up = last[:n_up]
    lo = np.concatenate([[last[0]], last[n_up:][::-1], [last[n_up - 1]]])
    b.add_tris([[up[0], lo[1], up[1]]])
    for k in range(1, n_up - 2):
        b.add_tris([[up[k], lo[k], lo[k + 1]], [up[k], lo[k + 1], up[k + 1]]])
    b.add_tris([[up[n_up - 2], lo[n_up - 2], up[n_up - 1]]])
    # the pocket faces the cavity (away from the head's solid): flip the tube built above
    tris = np.concatenate(b.tris)
    tris[first_pocket_tri:first_zip_tri] = tris[first_pocket_tri:first_zip_tri, ::-1]
    b.tris = [tris]
    pocket = np.concatenate(rings[1:])
    # mirror map of the skin: column j ↔ cols − j; slit and pocket by their x order
    mir = np.zeros(b.n, dtype=np.int64)
    jj = (cols - np.arange(cols)) % cols
    mir[grid] = grid[:, jj]
    mir[pole], mir[cap] = pole, cap
    mir[lower] = lower[::-1]
    for r in rings[1:]:
        mir[r[:n_up]] = r[:n_up][::-1]
        mir[r[n_up:]] = r[n_up:][::-1]
    b.mirror.append(mir)
    return {
        "pole": pole, "cap": cap, "grid": grid, "lower": lower, "inner": inner,
        "corners": corners, "upper_chain": upper_chain, "lower_chain": lower_chain,
        "pocket": pocket, "n_skin_all": b.n, "mouth_row": m, "front": front,
        "pocket_upper": np.concatenate([r[:n_up] for r in rings[2:4]]),
        "pocket_lower": np.concatenate([r[n_up:] for r in rings[2:4]]),
    }  # fmt: skip


def _eyeball(centre: F, n_lat: int = 14, n_lon: int = 24) -> tuple[F, Idx]:
    """A UV sphere looking along +z with a corneal bulge; poles on the gaze axis."""
    alpha = np.linspace(0.0, np.pi, n_lat + 1)[1:-1]
    phi = 2.0 * np.pi * np.arange(n_lon) / n_lon
    a, p = np.meshgrid(alpha, phi, indexing="ij")
    bulge = 0.011 * np.clip((np.cos(a) - np.cos(0.6)) / (1.0 - np.cos(0.6)), 0.0, 1.0) ** 0.6
    r = EYE_RADIUS + bulge
    pts = np.stack([r * np.sin(a) * np.cos(p), r * np.sin(a) * np.sin(p), r * np.cos(a)], -1)
    v = np.concatenate([[[0.0, 0.0, EYE_RADIUS + 0.011]], pts.reshape(-1, 3),
                        [[0.0, 0.0, -EYE_RADIUS]]]) + centre  # fmt: skip
    g = 1 + np.arange((n_lat - 1) * n_lon).reshape(n_lat - 1, n_lon)
    j = np.arange(n_lon)
    j1 = (j + 1) % n_lon
    tris = [np.stack([np.zeros(n_lon, np.int64), g[0, j], g[0, j1]], 1)]
    for i in range(n_lat - 2):
        tris += [np.stack([g[i, j], g[i + 1, j], g[i, j1]], 1),
                 np.stack([g[i, j1], g[i + 1, j], g[i + 1, j1]], 1)]  # fmt: skip
    tris.append(np.stack([np.full(n_lon, len(v) - 1), g[-1, j1], g[-1, j]], 1))
    return v, np.concatenate(tris)


def _ear_mesh(h: float = 0.012) -> tuple[F, Idx]:
    """Marching cubes of :func:`ear_sdf` on a grid around the right ear, lightly smoothed."""
    from skimage.measure import marching_cubes

    lo = np.array([-0.68, -0.14, -0.22]) + 0.37 * h
    hi = np.array([-0.40, 0.44, 0.18])
    n = np.ceil((hi - lo) / h).astype(int) + 1
    axes = [lo[k] + h * np.arange(n[k]) for k in range(3)]
    pts = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    vol = ear_sdf(pts.reshape(-1, 3)).reshape(pts.shape[:3])
    verts, faces, _, _ = marching_cubes(vol, level=0.0, spacing=(h, h, h), method="lewiner")  # type: ignore[no-untyped-call]
    v = verts.astype(np.float64) + lo
    f = faces.astype(np.int64)
    # Taubin smoothing (λ|μ): evens out marching-cubes slivers without shrinking the ear
    from scipy.sparse import coo_matrix, diags

    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(len(v), len(v))).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    avg = diags(1.0 / np.asarray(adj.sum(axis=1)).ravel()) @ adj
    for _ in range(6):
        v = v + 0.5 * (avg @ v - v)
        v = v - 0.53 * (avg @ v - v)
    return v, f


def _orient_components(v: F, t: Idx) -> Idx:
    """Flip any connected component whose signed volume is negative (so all face outwards)."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components

    n = len(v)
    e = np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n))
    _, label = connected_components(adj, directed=False)
    tl = label[t[:, 0]]
    p = v[t]
    vol6 = np.einsum("ij,ij->i", p[:, 0], np.cross(p[:, 1], p[:, 2]))
    sums = np.bincount(tl, weights=vol6)
    t = t.copy()
    flip = sums[tl] < 0.0
    t[flip] = t[flip][:, ::-1]
    return t


#: Taubin smoothing passes over the skin (they round off the steps where neighbouring rays
#: land on different parts: the lid margins, the alar creases).
SKIN_SMOOTHING = 8


def _other_diagonals(info: dict[str, Any]) -> Idx:
    """Every skin-grid quad's diagonal that its two triangles do not use (the lip slit's row
    excepted). With them the smoothing stencil is the same at every grid vertex: the quads'
    diagonals mirror at x = 0, so on the midline both diagonal neighbours of a vertex lie in
    the row above, and a plain umbrella average would pull the midline up into a ridge."""
    grid = info["grid"]
    rows, cols = grid.shape
    j = np.arange(cols)
    j1 = (j + 1) % cols
    keep = np.arange(rows - 1) != info["mouth_row"]
    top, bot = grid[:-1][keep], grid[1:][keep]
    pairs = [np.stack([top[:, j].ravel(), bot[:, j1].ravel()], axis=1),
             np.stack([top[:, j1].ravel(), bot[:, j].ravel()], axis=1)]  # fmt: skip
    out: Idx = np.concatenate(pairs)
    return out


def _smooth_skin(v: F, t: Idx, skin: Idx, info: dict[str, Any]) -> F:
    """Taubin (λ|μ) smoothing of the skin surface; the lip line and the neck cut stay put."""
    from scipy.sparse import coo_matrix, diags

    n = len(v)
    ts = t[np.isin(t, skin).all(axis=1)]
    e = np.concatenate([ts[:, [0, 1]], ts[:, [1, 2]], ts[:, [2, 0]], _other_diagonals(info)])
    adj = coo_matrix((np.ones(len(e)), (e[:, 0], e[:, 1])), shape=(n, n)).tocsr()
    adj = ((adj + adj.T) > 0).astype(np.float64)
    deg = np.asarray(adj.sum(axis=1)).ravel()
    avg = diags(1.0 / np.maximum(deg, 1.0)) @ adj
    move = np.zeros(n, bool)
    move[skin] = True
    grid = info["grid"]
    move[grid[info["mouth_row"]]] = False
    move[info["lower"]] = False
    move[grid[-1]] = False
    move[info["cap"]] = False
    move[info["pole"]] = False
    m = move[:, None]
    for _ in range(SKIN_SMOOTHING):
        v = np.where(m, v + 0.5 * (avg @ v - v), v)
        v = np.where(m, v - 0.53 * (avg @ v - v), v)
    return v


def _fit_to_table(v: F, skin: Idx, targets: F) -> tuple[F, Idx]:
    """Move the skin smoothly so every target lies on it (Gaussian RBF on the displacements).

    Each target claims its nearest skin vertex; targets that claim the same vertex move it to
    their mean. Each basis function's width grows with height (0.06 around the mouth and
    eyes, 0.13 on the forehead, where the table's points are far apart and a narrow bump would
    show). Returns the moved vertices and the claimed vertex of each target.
    """
    from scipy.spatial import cKDTree

    tree = cKDTree(v[skin])
    _, near = tree.query(targets)
    claimed = skin[near]
    uniq, inv = np.unique(claimed, return_inverse=True)
    goal = np.zeros((len(uniq), 3))
    np.add.at(goal, inv, targets)
    goal /= np.bincount(inv)[:, None]
    centres = v[uniq]
    delta = goal - centres
    sigma = 0.06 + 0.07 * np.clip((centres[:, 1] - 0.3) / 0.3, 0.0, 1.0)
    phi = np.exp(-(((centres[:, None] - centres[None]) ** 2).sum(-1)) / sigma[None] ** 2)
    coef = np.linalg.solve(phi, delta)
    out = v.copy()
    w = np.exp(-(((v[skin][:, None] - centres[None]) ** 2).sum(-1)) / sigma[None] ** 2)
    out[skin] += w @ coef
    out[uniq] = goal  # exact (the solve already is, up to rounding)
    return out, claimed
