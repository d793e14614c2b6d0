"""The preview renderer: parity with a brute-force numpy z-buffer, depth, views, the camera,
textures, watertightness, bad input and threads."""

from __future__ import annotations

import math
import threading
from typing import Any

import facers
import numpy as np
import pytest
from facers.render import NECK_FADE, UNLIT, view_rotation
from numpy.typing import NDArray

F = NDArray[np.float64]


# --- meshes, generated in code ------------------------------------------------------------------


def uv_sphere(n_lat: int = 16, n_lon: int = 32, radius: float = 1.0) -> tuple[F, Any, F]:
    """A UV sphere with a seam (duplicated column at u = 1): vertices (N, 3), triangles (T, 3)
    counter-clockwise seen from outside, per-vertex uv (N, 2) with v = 0 at the north pole."""
    theta = np.linspace(0.0, np.pi, n_lat + 1)  # from +y down
    phi = np.linspace(0.0, 2 * np.pi, n_lon + 1)
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    v = np.stack([np.sin(th) * np.sin(ph), np.cos(th), np.sin(th) * np.cos(ph)], -1) * radius
    uv = np.stack([ph / (2 * np.pi), th / np.pi], -1)
    idx = np.arange((n_lat + 1) * (n_lon + 1)).reshape(n_lat + 1, n_lon + 1)
    a, b = idx[:-1, :-1], idx[:-1, 1:]
    c, d = idx[1:, :-1], idx[1:, 1:]
    # Rows touching a pole keep only the triangle that is not degenerate there.
    tris = np.concatenate([np.stack([a, c, d], -1)[:-1], np.stack([a, d, b], -1)[1:]])
    return v.reshape(-1, 3), tris.reshape(-1, 3), uv.reshape(-1, 2)


def icosphere(subdivisions: int = 2) -> tuple[F, Any]:
    """A closed (watertight, no duplicated vertices) unit icosphere."""
    p = (1 + 5**0.5) / 2
    verts = [
        (-1, p, 0), (1, p, 0), (-1, -p, 0), (1, -p, 0), (0, -1, p), (0, 1, p),
        (0, -1, -p), (0, 1, -p), (p, 0, -1), (p, 0, 1), (-p, 0, -1), (-p, 0, 1),
    ]  # fmt: skip
    faces = [
        (0, 11, 5), (0, 5, 1), (0, 1, 7), (0, 7, 10), (0, 10, 11), (1, 5, 9), (5, 11, 4),
        (11, 10, 2), (10, 7, 6), (7, 1, 8), (3, 9, 4), (3, 4, 2), (3, 2, 6), (3, 6, 8),
        (3, 8, 9), (4, 9, 5), (2, 4, 11), (6, 2, 10), (8, 6, 7), (9, 8, 1),
    ]  # fmt: skip
    v = [np.array(x, float) / np.linalg.norm(x) for x in verts]
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(i: int, j: int, cache: dict[tuple[int, int], int] = cache) -> int:
            key = (min(i, j), max(i, j))
            if key not in cache:
                m = v[i] + v[j]
                v.append(m / np.linalg.norm(m))
                cache[key] = len(v) - 1
            return cache[key]

        new = []
        for a, b, c in faces:
            ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
            new += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
        faces = new
    return np.array(v), np.array(faces)


def torus(
    n_major: int = 48, n_minor: int = 24, major: float = 1.0, minor: float = 0.4
) -> tuple[F, Any, F]:
    """A torus around the y axis with a seamed uv grid (u around the ring, v around the tube)."""
    s = np.linspace(0, 2 * np.pi, n_major + 1)
    r = np.linspace(0, 2 * np.pi, n_minor + 1)
    ss, rr = np.meshgrid(s, r, indexing="ij")
    ring = major + minor * np.cos(rr)
    v = np.stack([ring * np.sin(ss), minor * np.sin(rr), ring * np.cos(ss)], -1)
    uv = np.stack([ss / (2 * np.pi), rr / (2 * np.pi)], -1)
    idx = np.arange((n_major + 1) * (n_minor + 1)).reshape(n_major + 1, n_minor + 1)
    a, b = idx[:-1, :-1], idx[:-1, 1:]
    c, d = idx[1:, :-1], idx[1:, 1:]
    tris = np.concatenate([np.stack([a, c, d], -1), np.stack([a, d, b], -1)])
    return v.reshape(-1, 3), tris.reshape(-1, 3), uv.reshape(-1, 2)


def head_like(subdivisions: int = 3, *, ear: bool = True) -> tuple[F, Any]:
    """An ellipsoidal 'head' with a nose bump towards +z and an ear-like bump at +x only."""
    v, t = icosphere(subdivisions)
    v = v * np.array([0.8, 1.0, 0.9])
    nose = np.exp(-((v[:, 0] ** 2 + (v[:, 1] + 0.1) ** 2) / 0.02)) * (v[:, 2] > 0)
    ear = np.exp(-((v[:, 1] ** 2 + v[:, 2] ** 2) / 0.03)) * (v[:, 0] > 0) * ear
    v = v + np.outer(nose, [0, 0, 0.45]) + np.outer(ear, [0.3, 0, 0])
    return v, t


def checker(size: int = 64, squares: int = 8) -> NDArray[np.uint8]:
    """An RGB checkerboard: red/blue squares on alternate cells, white on the others."""
    cell = size // squares
    yy, xx = np.mgrid[0:size, 0:size] // cell
    img = np.full((size, size, 3), 255, np.uint8)
    dark = (yy + xx) % 2 == 1
    img[dark & (xx < squares // 2)] = (200, 30, 30)
    img[dark & (xx >= squares // 2)] = (30, 30, 200)
    return img


def test_generated_meshes_are_wound_outwards() -> None:
    for v, t in [uv_sphere()[:2], icosphere(1), torus()[:2]]:
        a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        fn = np.cross(b - a, c - a)
        centre = (a + b + c) / 3
        if len(v) == len(torus()[0]):  # outwards from the tube's core circle
            ring = centre * np.array([1, 0, 1])
            ring = ring / np.linalg.norm(ring, axis=1, keepdims=True)
            centre = centre - ring
        assert (np.einsum("ij,ij->i", fn, centre) >= -1e-12).all()


# --- a small, readable numpy reference ---------------------------------------------------------


def bilinear(tex: NDArray[np.uint8], x: float, y: float) -> NDArray[np.float64]:
    """Bilinear sample at pixel coordinates (centres at integers), clamped at the border."""
    h, w = tex.shape[:2]
    x = min(max(x, 0.0), w - 1.0)
    y = min(max(y, 0.0), h - 1.0)
    x0, y0 = math.floor(x), math.floor(y)
    x1, y1 = min(x0 + 1, w - 1), min(y0 + 1, h - 1)
    fx, fy = x - x0, y - y0
    t = tex.astype(np.float64)
    top = (1 - fx) * t[y0, x0] + fx * t[y0, x1]
    bottom = (1 - fx) * t[y1, x0] + fx * t[y1, x1]
    out: NDArray[np.float64] = (1 - fy) * top + fy * bottom
    return out


def reference_render(
    v: F,
    t: Any,
    camera: facers.Camera,
    *,
    texture: NDArray[np.uint8] | None = None,
    uv: F | None = None,
    light: facers.Light | None = None,
    background: tuple[int, int, int] = (24, 24, 28),
    color: tuple[int, int, int] = (200, 200, 200),
) -> tuple[NDArray[np.uint8], NDArray[np.float64], NDArray[np.float64]]:
    """Brute force: for every triangle and every pixel centre, screen-space barycentrics;
    perspective-correct depth and attributes; the nearest wins. Returns the image, the depth and
    an 'edge margin' per pixel (the winner's smallest barycentric weight, for masking edges)."""
    light = light or facers.Light()
    h, w = camera.height, camera.width
    xy, z = camera.project(v, return_depth=True)
    q_normals = np.zeros_like(v)
    a, b, c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
    fn = np.cross(b - a, c - a)
    for k in range(3):
        np.add.at(q_normals, t[:, k], fn)
    q_normals /= np.maximum(np.linalg.norm(q_normals, axis=1, keepdims=True), 1e-300)
    q_normals = q_normals @ camera.rotation.T
    ldir = np.array(light.camera_direction(camera))
    ldir /= np.linalg.norm(ldir)
    perspective = camera.projection == "perspective"

    depth = np.full((h, w), np.inf)
    margin = np.full((h, w), -1.0)
    image = np.tile(np.array(background, np.uint8), (h, w, 1))
    py, px = np.mgrid[0:h, 0:w].astype(np.float64)
    for tri in t:
        p = xy[tri]
        area = (p[1, 0] - p[0, 0]) * (p[2, 1] - p[0, 1]) - (p[1, 1] - p[0, 1]) * (p[2, 0] - p[0, 0])
        if abs(area) < 1e-12:
            continue
        bary = []
        for k in range(3):
            q1, q2 = p[(k + 1) % 3], p[(k + 2) % 3]
            e = (q2[0] - q1[0]) * (py - q1[1]) - (q2[1] - q1[1]) * (px - q1[0])
            bary.append(e / area)
        bw = np.stack(bary, -1)
        inside = (bw >= 0).all(-1)
        zk = z[tri]
        if perspective:
            pz = 1.0 / (bw @ (1.0 / zk))
            weights = bw / zk / (bw / zk).sum(-1, keepdims=True)
        else:
            pz = bw @ zk
            weights = bw
        win = inside & (pz < depth)
        for yy, xx in zip(*np.nonzero(win), strict=True):
            wk = weights[yy, xx]
            depth[yy, xx] = pz[yy, xx]
            margin[yy, xx] = bw[yy, xx].min()
            n = wk @ q_normals[tri]
            n /= np.linalg.norm(n)
            if area > 0:  # clockwise on screen (y down): seen from the back
                n = -n
            shade = light.ambient + light.diffuse * max(0.0, float(n @ ldir))
            if texture is None or uv is None:
                rgb = np.array(color, np.float64)
            else:
                u, vv = wk @ uv[tri]
                th, tw = texture.shape[:2]
                rgb = bilinear(texture, u * tw - 0.5, vv * th - 0.5)
            image[yy, xx] = np.clip(np.floor(rgb * shade + 0.5), 0, 255).astype(np.uint8)
    return image, depth, margin


def _parity(got: NDArray[np.uint8], depth: NDArray[np.float32], want: Any, *, tol: int) -> None:
    ref_img, ref_depth, margin = want
    interior = margin > 0.02
    coverage_differs = np.isfinite(depth) != np.isfinite(ref_depth)
    # Coverage may differ only at pixel centres within rounding of an edge (vertex snapping).
    assert not (coverage_differs & interior).any()
    assert coverage_differs.mean() < 0.01
    # Vertices snap to 1/256 px: on steep (grazing) triangles that moves the depth a little.
    np.testing.assert_allclose(depth[interior], ref_depth[interior], rtol=1e-4, atol=3e-3)
    diff = np.abs(got.astype(int) - ref_img.astype(int)).max(-1)
    assert diff[interior].max() <= tol, diff[interior].max()


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("view", ["front", "three_quarter", "left"])
def test_shaded_render_matches_the_reference(projection: str, view: str) -> None:
    v, t = head_like(2)
    cam = facers.Camera.for_view(view, v, size=48, projection=projection)  # type: ignore[arg-type]
    img, depth = facers.render(v, t, camera=cam, return_depth=True)
    _parity(img, depth, reference_render(v, t, cam), tol=2)


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_textured_render_matches_the_reference(projection: str) -> None:
    v, t, uv = uv_sphere(10, 20)
    tex = checker(32, 4)
    cam = facers.Camera.for_view("three_quarter", v, size=56, projection=projection)  # type: ignore[arg-type]
    img, depth = facers.render(v, t, camera=cam, texture=tex, uv=uv, return_depth=True)
    want = reference_render(v, t, cam, texture=tex, uv=uv)
    # Bilinear sampling of a sharp checkerboard: float32 vs float64 uv can move a sample a
    # little across a square's edge, so allow a few levels.
    _parity(img, depth, want, tol=6)


@pytest.mark.parametrize("near", [1e-3, 3.5])
def test_perspective_uv_is_perspective_correct(near: float) -> None:
    # A long floor quad receding from the camera (depth 2 to 10): affine (screen-linear) uv
    # would put the middle of the texture at the middle of the screen; perspective-correct uv
    # puts it nearer the far edge. With near = 3.5 the quad is clipped, and the texture must
    # stay where it was.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, -1, -8], [-1, -1, -8]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float)
    tex = np.zeros((64, 1, 3), np.uint8)
    tex[:32] = 255  # the far half (v < 0.5) white
    cam = facers.Camera(
        np.diag([1.0, -1.0, -1.0]), (0, 0, 2), 60.0, (31.5, 31.5), 64, 64, "perspective", near
    )
    img = facers.render(v, t, texture=tex, uv=uv, camera=cam, light=UNLIT)
    col = img[:, 32, 0].astype(float)
    rows = np.flatnonzero((img[:, 32] != (24, 24, 28)).any(-1))  # covered rows
    col = col[rows]
    k = np.flatnonzero((col[:-1] >= 127.5) & (col[1:] < 127.5))[0]  # white (far) to black
    boundary = rows[k] + (col[k] - 127.5) / (col[k] - col[k + 1])
    xy = cam.project(np.array([[0, -1, -4.0]]))  # the point with v = 0.5
    assert abs(boundary - xy[0, 1]) <= 1.0
    near_row, far_row = cam.project(v[[0, 3]])[:, 1]
    assert abs(boundary - (near_row + far_row) / 2) > 5  # far from the affine answer
    if near > 1:  # the lowest drawn row is where the floor crosses the near plane
        cut = cam.project(np.array([[0, -1, 2 - near]]))[0, 1]
        assert abs(rows.max() - cut) <= 1.0


# --- depth and the camera --------------------------------------------------------------------


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_plane_at_known_depth(projection: str) -> None:
    # A plane z = 0.25 (model), facing the front camera; the camera stands at z = 3.
    v = np.array([[-5, -5, 0.25], [5, -5, 0.25], [5, 5, 0.25], [-5, 5, 0.25]])
    t = np.array([[0, 1, 2], [0, 2, 3]])
    cam = facers.Camera(view_rotation("front"), (0, 0, 3), 20.0, (15.5, 15.5), 32, 32, projection)  # type: ignore[arg-type]
    img, depth = facers.render(v, t, camera=cam, return_depth=True)
    np.testing.assert_allclose(depth, 2.75, rtol=1e-6)
    assert (img != 24).any(-1).all()


def test_depth_is_inf_where_empty_and_matches_a_sphere() -> None:
    v, t = icosphere(4)
    cam = facers.Camera(view_rotation("front"), (0, 0, 5), 40.0, (31.5, 31.5), 64, 64)
    _, depth = facers.render(v, t, camera=cam, return_depth=True)
    yy, xx = np.mgrid[0:64, 0:64]
    r2 = ((xx - 31.5) ** 2 + (yy - 31.5) ** 2) / 40.0**2
    assert np.isinf(depth[r2 > 1.01]).all()
    inner = r2 < 0.8
    # The polyhedron lies inside the sphere: depth ≥ the sphere's, and close to it.
    sphere = 5 - np.sqrt(1 - r2[inner])
    assert (depth[inner] >= sphere - 1e-4).all()
    assert (depth[inner] - sphere).max() < 0.02


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
@pytest.mark.parametrize("view", facers.VIEWS)
def test_camera_project_agrees_with_the_renderer(projection: str, view: str) -> None:
    # Tiny triangles around chosen points: the renderer must draw each at the pixel
    # Camera.project names, at the depth it names.
    v, _ = head_like(2)
    cam = facers.Camera.for_view(view, v, size=(60, 80), projection=projection)  # type: ignore[arg-type]
    rng = np.random.default_rng(1)
    for p in v[rng.choice(len(v), 8, replace=False)]:
        xy, z = cam.project(p[None], return_depth=True)
        centre = np.round(xy[0])  # the nearest pixel centre; build a triangle around it
        # Back-project a small screen triangle around that pixel centre to model space.
        offsets = np.array([[-0.4, -0.4], [0.45, -0.3], [0.0, 0.45]])
        pix = centre + offsets
        if projection == "orthographic":
            q = np.c_[(pix - cam.principal) / cam.focal, np.full(3, z[0])]
        else:
            q = np.c_[(pix - cam.principal) / cam.focal * z[0], np.full(3, z[0])]
        model = (q - cam.translation) @ cam.rotation
        _, depth = facers.render(model, [[0, 1, 2]], camera=cam, return_depth=True)
        covered = np.argwhere(np.isfinite(depth))
        assert covered.tolist() == [[int(centre[1]), int(centre[0])]]
        np.testing.assert_allclose(depth[int(centre[1]), int(centre[0])], z[0], rtol=1e-5)
        np.testing.assert_allclose(cam.project(model), pix, atol=1e-6)


def test_camera_for_view_frames_the_mesh() -> None:
    v, _ = head_like(2)
    for projection in ("orthographic", "perspective"):
        cam = facers.Camera.for_view("front", v, size=(100, 200), projection=projection)  # type: ignore[arg-type]
        xy = cam.project(v)
        # Same scale in both axes; the longer fit touches the margin (5 %); centred.
        assert xy[:, 1].min() == pytest.approx(5, abs=0.6) or xy[:, 0].min() == pytest.approx(10)
        assert xy[:, 1].max() <= 94.5 + 1e-6 and xy[:, 0].max() <= 189.5 + 1e-6
        mid = (xy.min(0) + xy.max(0)) / 2
        np.testing.assert_allclose(mid, [99.5, 49.5], atol=1e-6)
        assert (cam.project(v, return_depth=True)[1] > 0).all()


def test_one_camera_renders_several_meshes_identically() -> None:
    v, t = head_like(2)
    cam = facers.Camera.for_view("three_quarter", v, size=64)
    moved = v.copy()
    moved[:, 1] += 0.5 * (v[:, 1] > 0.5)  # a 'frame' that stretches the top
    a = facers.render(v, t, camera=cam)
    b = facers.render(moved, t, camera=cam)
    c = facers.render(v, t, camera=cam)
    assert (a == c).all()
    assert not (a == b).all()
    # Below the stretched region, the two frames agree exactly.
    assert (a[40:] == b[40:]).all()


def test_camera_is_frozen_and_validated() -> None:
    cam = facers.Camera.for_view("front", icosphere(0)[0], size=16)
    with pytest.raises(AttributeError):
        cam.focal = 2.0  # type: ignore[misc]
    with pytest.raises(ValueError):
        cam.rotation[0, 0] = 2.0
    with pytest.raises(facers.InputError, match="rotation"):
        facers.Camera(np.diag([1.0, 1.0, -1.0]), (0, 0, 1), 1.0, (0, 0), 8, 8)
    with pytest.raises(facers.InputError, match="focal"):
        facers.Camera(np.eye(3), (0, 0, 1), 0.0, (0, 0), 8, 8)
    with pytest.raises(facers.InputError, match="projection"):
        facers.Camera(np.eye(3), (0, 0, 1), 1.0, (0, 0), 8, 8, "fisheye")  # type: ignore[arg-type]
    assert "orthographic" in repr(cam)


# --- views -------------------------------------------------------------------------------------


def _silhouette_cols(img: NDArray[np.uint8], background: int = 24) -> tuple[NDArray[Any], Any]:
    covered = (img.astype(int) != background).any(-1)
    return covered, np.flatnonzero(covered.any(0))


def _extents(v: F, t: Any, view: str) -> tuple[float, float]:
    """How far the silhouette reaches left and right of the head's centre (in pixels), where the
    head's centre is the projection of the model origin."""
    cam = facers.Camera.for_view(view, v, size=128)
    img = facers.render(v, t, camera=cam)
    _, cols = _silhouette_cols(img)
    ox = cam.project(np.zeros((1, 3)))[0, 0]
    return ox - cols.min(), cols.max() - ox


def test_front_view_puts_the_subjects_left_on_the_image_right() -> None:
    v, t = head_like()
    left, right = _extents(v, t, "front")
    assert right > left + 10  # the +x 'ear' is on the image's right
    # And a vertex at +x projects right of the centre.
    cam = facers.Camera.for_view("front", v, size=128)
    assert cam.project(np.array([[0.5, 0, 0]]))[0, 0] > cam.project(np.zeros((1, 3)))[0, 0]


def test_left_view_shows_the_nose_pointing_left_and_right_view_right() -> None:
    v, t = head_like()
    left, right = _extents(v, t, "left")
    assert left > right + 10
    left, right = _extents(v, t, "right")
    assert right > left + 10
    # The left view sees the +x ear nearest: depth there is smaller than at the centre.
    cam = facers.Camera.for_view("left", v, size=128)
    _, depth = facers.render(v, t, camera=cam, return_depth=True)
    ear = cam.project(np.array([[1.1, 0.0, 0.0]]), return_depth=True)
    col, row = np.round(ear[0][0]).astype(int)
    assert depth[row, col] == pytest.approx(ear[1][0], abs=0.05)


def test_other_views() -> None:
    v, t = head_like()
    # Three-quarter: the nose points left like the left view, but less far.
    tip = v[np.argmax(v[:, 2])][None]
    offsets = {}
    for view in ("front", "three_quarter", "left", "three_quarter_right", "right"):
        cam = facers.Camera.for_view(view, v, size=128)
        _, depth = facers.render(v, t, camera=cam, return_depth=True)
        (col, row), z = (a[0] for a in cam.project(tip, return_depth=True))
        if view == "front":  # the tip is seen (from the sides it is on the outline)
            assert depth[round(row), round(col)] == pytest.approx(z, abs=0.02)
        offsets[view] = (col - cam.project(np.zeros((1, 3)))[0, 0]) / cam.focal
    assert offsets["front"] == pytest.approx(0.0, abs=1e-9)
    assert offsets["left"] < offsets["three_quarter"] < -0.5  # sin 40° of the tip's z
    assert offsets["right"] > offsets["three_quarter_right"] > 0.5
    # Back: the +x ear is on the image's left.
    left, right = _extents(v, t, "back")
    assert left > right + 10
    # Top: +x on the right, the nose (+z) towards the bottom of the image.
    cam = facers.Camera.for_view("top", v, size=128)
    o = cam.project(np.zeros((1, 3)))[0]
    assert cam.project(np.array([[0.0, 0.0, 1.0]]))[0, 1] > o[1]
    assert cam.project(np.array([[1.0, 0.0, 0.0]]))[0, 0] > o[0]
    for view in facers.VIEWS:
        r = view_rotation(view)
        np.testing.assert_allclose(r @ r.T, np.eye(3), atol=1e-12)
        assert np.linalg.det(r) == pytest.approx(1.0)


def test_left_view_matches_the_side_photo_projection() -> None:
    # SPEC §0: the camera of the left photo maps (x, y, z) to (w − z + d, y + d): column falls
    # as z grows, row falls as y grows; depth grows as x falls.
    cam = facers.Camera.for_view("left", icosphere(1)[0], size=64)
    (c0, r0), (c1, r1) = cam.project(np.array([[0.0, 0.0, 0.0], [0.0, 0.2, 0.3]]))
    assert c1 - c0 == pytest.approx(-0.3 * cam.focal)
    assert r1 - r0 == pytest.approx(-0.2 * cam.focal)


# --- textures, holes, light --------------------------------------------------------------------


def test_checkerboard_texture_lands_where_uv_says() -> None:
    # A front-facing quad with uv spanning the texture, unlit: the image is the texture resampled.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float)  # v down: model top = texture top
    tex = checker(64, 8)
    cam = facers.Camera(view_rotation("front"), (0, 0, 2), 32.0, (31.5, 31.5), 64, 64)
    img = facers.render(v, t, texture=tex, uv=uv, camera=cam, light=UNLIT)
    # Pixel centres coincide with texel centres: exact copy.
    assert (img == tex).all()
    # Grey textures are replicated, alpha is ignored.
    grey = tex[:, :, :1]
    assert (facers.render(v, t, texture=grey, uv=uv, camera=cam, light=UNLIT) == grey).all()
    rgba = np.concatenate([tex, np.zeros_like(grey)], -1)
    assert (facers.render(v, t, texture=rgba, uv=uv, camera=cam, light=UNLIT) == tex).all()


def test_per_corner_uv_for_seams() -> None:
    # The same quad with a per-corner uv table: the second triangle samples a different region.
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0], [-1, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    uv_table = np.array([[0, 1], [1, 1], [1, 0], [0, 0], [15.5 / 64, 15.5 / 64]], float)
    ut = np.array([[0, 1, 2], [4, 4, 4]])  # second triangle: one texel everywhere
    tex = checker(64, 8)
    cam = facers.Camera(view_rotation("front"), (0, 0, 2), 32.0, (31.5, 31.5), 64, 64)
    img = facers.render(v, t, texture=tex, uv=uv_table, uv_triangles=ut, camera=cam, light=UNLIT)
    diagonal = np.add.outer(np.arange(64), np.arange(64))  # row + col; the seam is at 63
    lower_right = diagonal > 63  # the first triangle (image y down)
    assert (img[lower_right] == tex[lower_right]).all()
    upper_left = diagonal < 63
    assert (img[upper_left] == tex[15, 15]).all()


def _two_texture_scene() -> dict[str, Any]:
    v = np.array([[-1, -1, 0], [1, -1, 0], [1, 1, 0.3], [-1, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 2, 3]])
    rng = np.random.default_rng(3)
    return {
        "vertices": v,
        "triangles": t,
        "texture": rng.integers(0, 256, (40, 48, 3), dtype=np.uint8),
        "uv": np.array([[0, 1], [1, 1], [1, 0], [0, 0]], float),
        "texture_b": rng.integers(0, 256, (64, 32, 3), dtype=np.uint8),
        "uv_b": np.array([[0.1, 0.9], [0.8, 1.0], [1.0, 0.2], [0.05, 0.1]], float),
    }


@pytest.mark.parametrize("projection", ["orthographic", "perspective"])
def test_two_texture_render_is_the_blend_of_the_two_renders(projection: str) -> None:
    s = _two_texture_scene()
    v, t = s.pop("vertices"), s.pop("triangles")
    cam = facers.Camera.for_view("three_quarter", v, size=48, projection=projection)
    ra = facers.render(v, t, texture=s["texture"], uv=s["uv"], camera=cam)
    rb = facers.render(v, t, texture=s["texture_b"], uv=s["uv_b"], camera=cam)
    # The end points are exactly the single renders.
    np.testing.assert_array_equal(facers.render(v, t, camera=cam, t=0.0, **s), ra)
    np.testing.assert_array_equal(facers.render(v, t, camera=cam, t=1.0, **s), rb)
    for w in (0.3, 0.5, 0.9):
        img, depth = facers.render(v, t, camera=cam, t=w, return_depth=True, **s)
        mix = (1 - w) * ra.astype(float) + w * rb.astype(float)
        # Blended before shading and rounded once: within a level of the blended renders.
        assert np.abs(img - mix).max() <= 1.0
        _, da = facers.render(v, t, camera=cam, return_depth=True)
        np.testing.assert_array_equal(depth, da)
    # Per-corner tables work for the second texture too.
    ut = np.array([[0, 1, 2], [0, 2, 3]])
    same = facers.render(v, t, camera=cam, t=0.5, uv_triangles_b=ut, **s)
    np.testing.assert_array_equal(same, facers.render(v, t, camera=cam, t=0.5, **s))


@pytest.mark.parametrize(
    ("change", "exc", "name"),
    [
        ({"texture": None, "uv": None}, facers.InputError, "texture_b"),
        ({"texture_b": None}, facers.InputError, "texture_b"),
        ({"uv_b": None}, facers.InputError, "uv_b"),
        ({"t": 1.5}, facers.InputError, "t"),
        ({"t": float("nan")}, facers.InputError, "t"),
        ({"texture_b": np.zeros((8, 8, 1), np.uint8)}, facers.ShapeError, "texture_b"),
        ({"texture_b": np.zeros((8, 8, 3), np.float32)}, facers.FacersError, "texture_b"),
        ({"uv_b": np.zeros((3, 2))}, facers.ShapeError, "uv_b"),
        ({"uv_b": np.full((4, 2), np.nan)}, facers.NonFiniteError, "uv_b"),
        ({"uv_triangles_b": [[0, 1, 9], [0, 2, 3]]}, facers.IndexRangeError, "uv_triangles_b"),
    ],
)
def test_two_texture_render_checks_its_arguments(
    change: dict[str, Any], exc: type[Exception], name: str
) -> None:
    s = _two_texture_scene()
    v, t = s.pop("vertices"), s.pop("triangles")
    args: dict[str, Any] = {"t": 0.5, **s, **change}
    with pytest.raises(exc, match=name):
        facers.render(v, t, size=16, **args)


def test_the_core_rechecks_the_second_texture() -> None:
    s = _two_texture_scene()
    v = s["vertices"].astype(np.float32)
    cam = facers.Camera.for_view("front", v, size=8)
    args: list[Any] = [
        v, s["triangles"].astype(np.uint32), None, s["texture"], s["uv"].astype(np.float32),
        None, cam.rotation.tolist(), tuple(cam.translation), cam.focal, tuple(cam.principal),
        8, 8, False, 0.1, (0.0, 0.0, -1.0), 0.3, 0.7, (0, 0, 0), (200, 200, 200), False,
    ]  # fmt: skip
    uv_b = s["uv_b"].astype(np.float32)
    facers._core.render_mesh(*args, s["texture_b"], uv_b, None, 0.5)
    with pytest.raises(facers.InputError, match="t"):
        facers._core.render_mesh(*args, s["texture_b"], uv_b, None, -0.1)
    with pytest.raises(facers.InputError, match="texture_b"):
        facers._core.render_mesh(*args, s["texture_b"][:, :, :1].copy(), uv_b, None, 0.5)
    with pytest.raises(facers.InputError, match="uv_b"):
        facers._core.render_mesh(*args, s["texture_b"], None, None, 0.5)
    with pytest.raises(facers.InputError, match="uv_b"):
        facers._core.render_mesh(*args, s["texture_b"], uv_b[:3].copy(), None, 0.5)
    with pytest.raises(facers.InputError, match="texture_b: texture coordinates were given"):
        facers._core.render_mesh(*args, None, uv_b, None, 0.5)
    corners = s["triangles"].astype(np.uint32)
    with pytest.raises(facers.InputError, match="texture_b: texture coordinates were given"):
        facers._core.render_mesh(*args, None, None, corners, 0.5)
    args[5] = corners  # uv_triangles without a texture (texture and uv dropped below)
    with pytest.raises(facers.InputError, match="texture: texture coordinates were given"):
        facers._core.render_mesh(*args[:3], None, None, *args[5:])


def test_closed_mesh_renders_without_holes() -> None:
    v, t = icosphere(4)
    for view in facers.VIEWS:
        for projection in ("orthographic", "perspective"):
            cam = facers.Camera.for_view(view, v, size=200, projection=projection)  # type: ignore[arg-type]
            _, depth = facers.render(v, t, camera=cam, return_depth=True)
            covered = np.isfinite(depth)
            # Every row's covered pixels form one run (convex silhouette), and no covered
            # column range has a gap.
            for mask in (covered, covered.T):
                for line in mask:
                    idx = np.flatnonzero(line)
                    if idx.size:
                        assert idx[-1] - idx[0] + 1 == idx.size


def test_uv_sphere_and_torus_without_holes() -> None:
    import scipy.ndimage as ndi

    for name, (v, t) in (("sphere", uv_sphere(40, 80)[:2]), ("torus", torus(80, 40)[:2])):
        for view in ("front", "three_quarter", "top", "left"):
            _, depth = facers.render(v, t, size=160, view=view, return_depth=True)
            covered = np.isfinite(depth)
            if name == "torus" and view == "top":
                # Seen from above the torus has a real hole: fill the disc of the ring instead.
                cam = facers.Camera.for_view(view, v, size=160)
                yy, xx = np.mgrid[0:160, 0:160]
                ox, oy = cam.project(np.zeros((1, 3)))[0]
                r = np.hypot(xx - ox, yy - oy) / cam.focal
                covered = covered | (r < 0.6)
            filled = ndi.binary_fill_holes(covered)
            assert (filled == covered).all(), (name, view)


def test_two_sided_light_and_default_shading_read_as_3d() -> None:
    # An open hemisphere (z ≥ 0 half of a sphere) seen from behind shows its inside lit,
    # not black; the default light brightens the upper left of a sphere.
    v, t, _ = uv_sphere(32, 64)
    keep = (v[t][:, :, 2] >= -1e-9).all(1)
    img = facers.render(v, t[keep], size=64, view="back", background=0)
    inside = img[20:44, 20:44].astype(int).mean()
    assert inside > 60
    img = facers.render(v, t, size=64, view="front").astype(int).sum(-1)
    assert img[16, 20] > img[48, 44] + 50


def test_options_background_color_and_unlit() -> None:
    v, t = icosphere(2)
    img = facers.render(
        v, t, size=32, background=(1, 2, 3), color=(10, 200, 30), light=facers.Light.unlit()
    )
    assert (img[0, 0] == (1, 2, 3)).all()
    assert (img[16, 16] == (10, 200, 30)).all()
    # Normals given: pointing all one way, the whole sphere is one shade.
    normals = np.tile([0.0, 0.0, 1.0], (len(v), 1))
    img = facers.render(v, t, size=32, normals=normals, light=facers.Light(ambient=0, diffuse=1))
    inner = img[8:24, 8:24].reshape(-1, 3)
    assert (inner == inner[0]).all()
    lit_model = facers.Light(direction=(0, 0, 1), ambient=0.0, diffuse=1.0, space="model")
    img = facers.render(v, t, size=32, view="back", light=lit_model)
    assert img[16, 16].max() <= 1  # light from +z, the back view sees the unlit side


def test_highlight_is_white_where_the_normal_meets_the_half_vector() -> None:
    """Light(specular=, shininess=) adds 255·specular·max(0, n·h)^shininess to each channel
    (Blinn–Phong; h between the light and the camera's axis): the brightest pixel moves to
    where the sphere's normal is h, the colour there gains the same in R, G and B, far from
    it nothing changes, and specular=0 is the light without a highlight, bit for bit."""
    v, t = icosphere(4)
    dull = facers.Light(direction=(-0.5, -0.5, -1.0), ambient=0.2, diffuse=0.5)
    shiny = facers.Light(direction=(-0.5, -0.5, -1.0), ambient=0.2, diffuse=0.5,
                         specular=0.3, shininess=32)  # fmt: skip
    base = (120, 60, 30)
    cam = facers.Camera.for_view("front", v, size=97)
    a = facers.render(v, t, camera=cam, color=base, light=dull).astype(int)
    b = facers.render(v, t, camera=cam, color=base, light=shiny).astype(int)
    d = b - a
    assert (d >= 0).all()
    # the largest gain sits where n = h: h = normalize(l + (0, 0, -1)) in the camera frame
    h = np.array([-0.5, -0.5, -1.0]) / np.linalg.norm([-0.5, -0.5, -1.0]) + [0, 0, -1]
    h /= np.linalg.norm(h)
    # a unit-sphere point with camera-frame normal h: the model point (h_x, -h_y, -h_z)
    col, row = cam.project(np.array([[h[0], -h[1], -h[2]]]))[0]
    peak = np.unravel_index(np.argmax(d.sum(-1)), d.shape[:2])
    assert abs(peak[0] - row) <= 2 and abs(peak[1] - col) <= 2
    # white: every channel gains alike (up to rounding), about 255 · 0.3 at the peak
    assert np.ptp(d[peak]) <= 1 and 70 <= d[peak].mean() <= 77
    assert np.abs(d[80:, 60:]).max() <= 1  # the lower right faces away from h
    zero = facers.Light(direction=(-0.5, -0.5, -1.0), ambient=0.2, diffuse=0.5, specular=0.0,
                        shininess=32)  # fmt: skip
    np.testing.assert_array_equal(facers.render(v, t, camera=cam, color=base, light=zero), a)
    for bad in ({"specular": -0.1}, {"specular": float("nan")}, {"shininess": 0},
                {"shininess": 2.5}, {"shininess": True}, {"shininess": 10**6}):  # fmt: skip
        with pytest.raises(facers.InputError, match=next(iter(bad))):
            facers.Light(**bad)  # type: ignore[arg-type]


def test_mesh_objects_are_duck_typed() -> None:
    class Head:
        def __init__(self) -> None:
            v, t, uv = uv_sphere(10, 20)
            self.vertices, self.triangles, self.uv = v, t, uv
            self.texture = checker(32, 4)

        def normals(self) -> None:  # a method of that name is not mistaken for the array
            raise AssertionError

    head = Head()
    a = facers.render(head, size=40)
    b = facers.render(head.vertices, head.triangles, size=40, texture=head.texture, uv=head.uv)
    assert (a == b).all()


def test_near_plane_clipping_when_the_camera_is_inside() -> None:
    # A camera at the centre of a big sphere sees its inside everywhere, at depth ≈ the radius.
    v, t = icosphere(3)
    v = v * 10
    cam = facers.Camera(
        view_rotation("front"), (0, 0, 0), 20.0, (15.5, 15.5), 32, 32, "perspective", 0.5
    )
    _, depth = facers.render(v, t, camera=cam, return_depth=True)
    assert np.isfinite(depth).all()
    yy, xx = np.mgrid[0:32, 0:32]
    distance = depth * np.sqrt(1 + ((xx - 15.5) ** 2 + (yy - 15.5) ** 2) / 20.0**2)
    assert (distance > 9.8).all() and (distance <= 10.0 + 1e-3).all()
    # A wide-angle camera 0.3 from the wall, looking away from it, near plane at 3: the inside
    # of the sphere is cut away exactly where it is nearer than 3 (triangles crossing the plane
    # are clipped, not dropped).
    cam = facers.Camera(
        view_rotation("front"), (0, 0, 9.7), 5.0, (15.5, 15.5), 32, 32, "perspective", 3.0
    )
    _, depth = facers.render(v, t, camera=cam, return_depth=True)
    centre = -cam.rotation.T @ cam.translation
    ray = np.stack([(xx - 15.5) / 5.0, (yy - 15.5) / 5.0, np.ones((32, 32))], -1) @ cam.rotation
    a = (ray**2).sum(-1)
    b = 2 * ray @ centre
    c = centre @ centre - 100
    wall = (-b + np.sqrt(b * b - 4 * a * c)) / (2 * a)  # depth where each pixel's ray meets it
    assert (wall < 2.9).any() and (wall > 3.1).any()
    assert np.isinf(depth[wall < 2.9]).all()
    assert np.isfinite(depth[wall > 3.1]).all()
    seen = np.isfinite(depth)
    assert (depth[seen] >= 3.0 - 1e-4).all()


# --- bad input, odd input, threads ------------------------------------------------------------


def _mesh() -> tuple[F, Any]:
    return icosphere(1)


@pytest.mark.parametrize(
    ("kwargs", "exc", "name"),
    [
        ({"vertices": np.zeros((4, 2))}, facers.ShapeError, "vertices"),
        ({"vertices": np.zeros((0, 3))}, facers.InputError, "vertices"),
        ({"vertices": np.full((42, 3), np.nan)}, facers.NonFiniteError, "vertices"),
        ({"vertices": np.zeros((42, 3), complex)}, facers.DTypeError, "vertices"),
        ({"triangles": np.array([[0, 1, 99]])}, facers.IndexRangeError, "triangles"),
        ({"triangles": np.array([[0, 1, -1]])}, facers.IndexRangeError, "triangles"),
        ({"triangles": np.zeros((0, 3), int)}, facers.InputError, "triangles"),
        ({"triangles": np.zeros((3, 3), float)}, facers.DTypeError, "triangles"),
        ({"triangles": np.zeros((3, 4), int)}, facers.ShapeError, "triangles"),
        ({"view": "side"}, facers.InputError, "three_quarter"),
        ({"size": 0}, facers.InputError, "size"),
        ({"size": (10, -1)}, facers.InputError, "size"),
        ({"size": "big"}, facers.InputError, "size"),
        ({"texture": np.zeros((8, 8, 3), np.uint8)}, facers.InputError, "uv"),
        ({"uv": np.zeros((42, 2))}, facers.InputError, "texture"),
        (
            {"texture": np.zeros((8, 8, 3), np.uint8), "uv": np.zeros((5, 2))},
            facers.ShapeError,
            "uv",
        ),
        ({"texture": np.zeros((8, 8, 3)), "uv": np.zeros((42, 2))}, facers.DTypeError, "texture"),
        (
            {"texture": np.zeros((0, 8, 3), np.uint8), "uv": np.zeros((42, 2))},
            facers.InputError,
            "texture",
        ),
        (
            {"texture": np.zeros((8, 8, 5), np.uint8), "uv": np.zeros((42, 2))},
            facers.ShapeError,
            "texture",
        ),
        (
            {"texture": np.zeros((8, 8, 3), np.uint8), "uv": np.full((42, 2), np.inf)},
            facers.NonFiniteError,
            "uv",
        ),
        (
            {
                "texture": np.zeros((8, 8, 3), np.uint8),
                "uv": np.zeros((5, 2)),
                "uv_triangles": [[0, 1, 7]],
            },
            facers.ShapeError,
            "uv_triangles",
        ),
        ({"normals": np.zeros((3, 3))}, facers.ShapeError, "normals"),
        ({"normals": np.full((42, 3), np.nan)}, facers.NonFiniteError, "normals"),
        ({"projection": "fisheye"}, facers.InputError, "projection"),
        ({"background": (0, 0, 300)}, facers.InputError, "background"),
        ({"color": "grey"}, facers.InputError, "color"),
        ({"camera": "front"}, facers.InputError, "camera"),
        ({"light": 0.5}, facers.InputError, "light"),
        ({"margin": 0.6}, facers.InputError, "margin"),
    ],
)
def test_bad_input_raises_facers_errors_naming_the_argument(
    kwargs: dict[str, Any], exc: type[Exception], name: str
) -> None:
    v, t = _mesh()
    args: dict[str, Any] = {"vertices": v, "triangles": t, "size": 16, **kwargs}
    vertices, triangles = args.pop("vertices"), args.pop("triangles")
    with pytest.raises(exc, match=name) as info:
        facers.render(vertices, triangles, **args)
    assert isinstance(info.value, facers.FacersError)


def test_bad_mesh_objects_and_uv_triangle_ranges() -> None:
    with pytest.raises(facers.InputError, match="triangles"):
        facers.render(np.zeros((3, 3)))
    v, t = _mesh()
    ut = np.zeros_like(t)
    ut[0, 0] = 9
    with pytest.raises(facers.IndexRangeError, match="uv_triangles"):
        facers.render(v, t, size=8, texture=checker(8, 2), uv=np.zeros((5, 2)), uv_triangles=ut)
    cam = facers.Camera.for_view("front", v, size=16)
    with pytest.raises(facers.InputError, match="size"):
        facers.render(v, t, camera=cam, size=32)
    with pytest.raises(facers.InputError, match="view"):
        facers.Camera.for_view("profile", v)


def test_the_core_rechecks_its_inputs() -> None:
    v, t = _mesh()
    cam = facers.Camera.for_view("front", v, size=8)
    args: list[Any] = [
        v.astype(np.float32), t.astype(np.uint32), None, None, None, None,
        cam.rotation.tolist(), tuple(cam.translation), cam.focal, tuple(cam.principal),
        8, 8, False, 0.1, (0.0, 0.0, -1.0), 0.3, 0.7, (0, 0, 0), (200, 200, 200), False,
    ]  # fmt: skip
    facers._core.render_mesh(*args)
    bad = list(args)
    bad[1] = np.array([[0, 1, 500]], np.uint32)
    with pytest.raises(facers.IndexRangeError, match="triangles"):
        facers._core.render_mesh(*bad)
    bad = list(args)
    bad[10] = 0
    with pytest.raises(facers.InputError, match="size"):
        facers._core.render_mesh(*bad)
    bad = list(args)
    bad[0] = np.zeros((4, 2), np.float32)
    with pytest.raises(facers.ShapeError, match="vertices"):
        facers._core.render_mesh(*bad)
    bad = list(args)
    bad[3] = np.zeros((2, 2, 3), np.uint8)
    with pytest.raises(facers.InputError, match="uv"):
        facers._core.render_mesh(*bad)
    bad = list(args)
    bad[12], bad[13] = True, -1.0
    with pytest.raises(facers.InputError, match="near"):
        facers._core.render_mesh(*bad)


def test_indices_checked_once_still_fail_clearly() -> None:
    # uint32 triangles' range is left to the core; a frozen (immutable, `_validate.frozen`)
    # index array's checked copy is kept: both must still reject bad indices with the usual
    # message.
    from facers import _validate

    v, t = _mesh()
    want = facers.render(v, t, size=16)
    bad = t.astype(np.uint32)
    bad[2, 1] = 42
    with pytest.raises(facers.IndexRangeError, match=r"triangles: index 42 at position 7 .* 42"):
        facers.render(v, bad, size=16)
    frozen = _validate.frozen(np.array(t, np.int64))
    for _ in range(2):
        assert (facers.render(v, frozen, size=16) == want).all()
    assert id(frozen) in _validate._FROZEN_INDICES
    with pytest.raises(facers.IndexRangeError, match="triangles"):
        facers.render(v[: int(t.max())], frozen, size=16)  # fewer vertices than it indexes
    frozen_bad = _validate.frozen(np.array(bad, np.int64))
    for _ in range(2):
        with pytest.raises(facers.IndexRangeError, match="index 42 at position 7"):
            facers.render(v, frozen_bad, size=16)
    head = facers.load_generic()
    assert (facers.render(head, size=32) == facers.render(head, size=32)).all()
    # A frozen uint32 array is its own checked copy, and is not kept alive by the cache.
    frozen32 = _validate.frozen(np.array(t, np.uint32))
    for _ in range(2):
        assert (facers.render(v, frozen32, size=16) == want).all()
    key = id(frozen32)
    assert key in _validate._FROZEN_INDICES
    del frozen32
    assert key not in _validate._FROZEN_INDICES


@pytest.mark.parametrize("dtype", [np.int64, np.int32, np.uint32])
def test_a_read_only_array_made_writeable_and_changed_is_not_stale(dtype: type) -> None:
    # Issue 23: a read-only triangle array made writeable, changed and frozen again rendered
    # the stale checked copy kept for it. Only arrays that can never be writeable are trusted.
    v, t = _mesh()
    tris = np.array(t, dtype)
    tris.flags.writeable = False
    first = facers.render(v, tris, size=16, background=0)
    tris.flags.writeable = True
    tris[:] = tris[::-1, ::-1]  # other triangles, other corners: another image
    tris[0] = tris[1]
    tris.flags.writeable = False
    want = facers.render(v, np.array(tris), size=16, background=0)
    assert not (want == first).all()
    assert (facers.render(v, tris, size=16, background=0) == want).all()
    # Out-of-range indices written in are found, whatever was checked before.
    tris.flags.writeable = True
    tris[1, 2] = 99
    tris.flags.writeable = False
    with pytest.raises(facers.IndexRangeError, match="triangles: index 99"):
        facers.render(v, tris, size=16)


def test_frozen_arrays_cannot_become_writeable() -> None:
    from facers import _validate

    head = facers.load_generic()
    for arr in (head.triangles, _validate.frozen(np.arange(6).reshape(2, 3)), head.vertices):
        with pytest.raises(ValueError, match="WRITEABLE"):
            arr.flags.writeable = True
        with pytest.raises(ValueError, match="WRITEABLE"):
            arr[:1].flags.writeable = True
    # A Head's triangles are checked once: their kept copy is what renders.
    facers.render(head, size=8)
    assert id(head.triangles) in _validate._FROZEN_INDICES


def test_non_contiguous_read_only_and_other_dtypes_work() -> None:
    v, t, uv = uv_sphere(10, 20)
    tex = checker(32, 4)
    want = facers.render(v, t, size=40, texture=tex, uv=uv)
    vv = np.asfortranarray(v)
    vv.setflags(write=False)
    tt = np.ascontiguousarray(np.c_[t, t][:, ::2]).astype(np.int64)[:, [0, 1, 2]]
    tt = np.repeat(tt, 2, axis=0)[::2]
    tex2 = np.zeros((32, 64, 3), np.uint8)
    tex2[:, ::2] = tex
    tex2v = tex2[:, ::2]
    tex2v.setflags(write=False)
    uv2 = np.asfortranarray(uv.astype(np.float32))
    got = facers.render(vv, tt, size=40, texture=tex2v, uv=uv2)
    assert (got == want).all()
    assert (facers.render(v.tolist(), t.tolist(), size=40, texture=tex, uv=uv) == want).all()


def test_degenerate_triangles_and_offscreen_meshes_are_harmless() -> None:
    v = np.array([[0, 0, 0], [1, 1, 1], [2, 2, 2], [0, 1, 0]], float)
    t = np.array([[0, 1, 2], [0, 0, 0]])
    # Framed by the automatic camera, nothing has an area: said, not a blank image.
    with pytest.raises(facers.InputError, match=r"vertices: nothing to draw.*flat"):
        facers.render(v, t, size=16, background=0)
    # Through a given camera a blank image is an answer (the mesh may be elsewhere).
    cam = facers.Camera.for_view("front", v, size=16)
    assert (facers.render(v, t, camera=cam, background=0) == 0).all()
    cam = facers.Camera(view_rotation("front"), (1e9, 0, 5), 10.0, (8, 8), 16, 16)
    v, t = _mesh()
    assert (facers.render(v, t, camera=cam, background=0) == 0).all()


def test_concurrent_calls_from_threads_are_correct() -> None:
    v, t, uv = uv_sphere(40, 80)
    tex = checker(64, 8)
    views = list(facers.VIEWS)
    want = {view: facers.render(v, t, size=96, view=view, texture=tex, uv=uv) for view in views}
    errors: list[str] = []

    # Half the threads pass frozen triangles, whose checked copy is kept and shared.
    from facers import _validate

    frozen = _validate.frozen(np.array(t, np.int64))

    def work(k: int) -> None:
        for i in range(6):
            view = views[(k + i) % len(views)]
            tris = frozen if k % 2 else t
            got = facers.render(v, tris, size=96, view=view, texture=tex, uv=uv)
            if not (got == want[view]).all():
                errors.append(view)

    threads = [threading.Thread(target=work, args=(k,)) for k in range(6)]
    for th in threads:
        th.start()
    for th in threads:
        th.join()
    assert errors == []


def test_backface_culling_is_exact_on_closed_meshes_and_opens_open_ones() -> None:
    v, t = head_like()
    for view in facers.VIEWS:
        for projection in ("orthographic", "perspective"):
            cam = facers.Camera.for_view(view, v, size=96, projection=projection)  # type: ignore[arg-type]
            a = facers.render(v, t, camera=cam)
            b = facers.render(v, t, camera=cam, cull_backfaces=True)
            assert (a == b).all()
    sv, st, _ = uv_sphere(32, 64)
    keep = (sv[st][:, :, 2] >= -1e-9).all(1)
    inside = facers.render(sv, st[keep], size=64, view="back", cull_backfaces=True, background=0)
    assert (inside[20:44, 20:44] == 0).all()


def _from_below(head: Any, size: int = 160) -> facers.Camera:
    """An orthographic camera 25° below the head's front, looking up at it, framing it."""
    a = math.radians(25.0)
    # rows: the camera's x, y (down), z (forward) axes in model coordinates
    rot = np.array(
        [[1.0, 0.0, 0.0], [0.0, -math.cos(a), -math.sin(a)], [0.0, math.sin(a), -math.cos(a)]]
    )
    return _rotated(rot, head, size)


def _rotated(rot: Any, head: Any, size: int) -> facers.Camera:
    q = np.asarray(head.vertices, np.float64) @ rot.T
    lo, hi = q.min(axis=0), q.max(axis=0)
    f = 0.9 * size / float((hi - lo)[:2].max())
    centre = (lo + hi) / 2
    t = np.array([-centre[0], -centre[1], 1.0 - lo[2]])
    return facers.Camera(rot, t, f, np.array([(size - 1) / 2, (size - 1) / 2]), size, size)


def test_head_fades_into_the_background_below_its_neck() -> None:
    # Seen from below, a head's neck cut (a flat cap) would show as a disc: render(head) fades
    # the neck into the background over neck_fade's heights, and leaves the rest as it was.
    head = facers.load_generic()
    cam = _from_below(head)
    bg = (24, 24, 28)
    faded, depth = facers.render(head, camera=cam, return_depth=True)
    plain = facers.render(head, camera=cam, fade=False)
    top, bottom = facers.neck_fade(head)
    v = np.asarray(head.vertices)
    chin = v[head.landmarks["chin"], 1]
    assert bottom == pytest.approx(v[:, 1].min())
    assert top == pytest.approx(bottom + NECK_FADE * (chin - bottom))
    # each seen pixel's model height, from its depth (orthographic: p = Rᵀ(q − t))
    rows, cols = np.nonzero(np.isfinite(depth))
    q = np.stack([(cols - cam.principal[0]) / cam.focal, (rows - cam.principal[1]) / cam.focal,
                  depth[rows, cols]], axis=1)  # fmt: skip
    y = ((q - cam.translation) @ cam.rotation)[:, 1]
    cap = y < bottom + 0.02 * (top - bottom)
    above = y > top + 0.01
    assert cap.sum() > 50  # the cap is in view from below ...
    assert np.abs(faded[rows[cap], cols[cap]].astype(int) - bg).max() <= 2  # ... and hidden
    assert (np.abs(plain[rows[cap], cols[cap]].astype(int) - bg).max(axis=1) > 20).mean() > 0.9
    np.testing.assert_array_equal(faded[rows[above], cols[above]], plain[rows[above], cols[above]])
    # between, a smooth blend: darker towards the cut on average
    mid = (y > bottom + 0.3 * (top - bottom)) & (y < bottom + 0.7 * (top - bottom))
    lum = lambda im: im[rows[mid], cols[mid]].astype(float).mean()  # noqa: E731
    assert float(np.mean(bg)) < lum(faded) < lum(plain)
    # a posed head's vertices with render_arguments draw as render(head) does
    again = facers.render(head.vertices, head.triangles, camera=cam,
                          **facers.render_arguments(head))  # fmt: skip
    np.testing.assert_array_equal(again, faded)
    # a plain mesh does not fade unless asked
    same = facers.render(head.vertices, head.triangles, camera=cam)
    np.testing.assert_array_equal(same, plain)


@pytest.mark.parametrize(
    ("fade", "match"),
    [((0.0, 1.0), "top must lie above"), ((1.0,), r"\(top, bottom\)"), ("neck", r"\(top, bottom\)"),
     ((float("nan"), 0.0), "fade")],
)  # fmt: skip
def test_fade_is_checked(fade: Any, match: str) -> None:
    head = facers.load_generic()
    with pytest.raises(facers.InputError, match=match):
        facers.render(head, size=32, fade=fade)


def test_neck_fade_needs_a_head() -> None:
    v, t = np.zeros((3, 3)), np.array([[0, 1, 2]])
    with pytest.raises(facers.InputError, match="head: expected a Head or Face"):
        facers.neck_fade(v)
    with pytest.raises(facers.InputError, match="head: expected a Head or Face"):
        facers.render(v, t, size=8, fade=True)
    with pytest.raises(facers.InputError, match="fraction"):
        facers.neck_fade(facers.load_generic(), fraction=0.0)
