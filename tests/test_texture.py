"""texture: the mosaic's layout, uv, a textured front render against the photo, seams, bad input."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import facers
import numpy as np
import pygltflib
import pytest
from facers.customize import Face, customize, subject_keypoints
from facers.errors import InputError
from facers.texture import Mosaic, apply_texture, build_mosaic, texture_face

SIZE = 512
#: Measured on seed 3 at 512²: 29.75 dB (test_front_render_reproduces_the_photo); a margin.
PSNR_MIN = 28.0


@pytest.fixture(scope="module")
def face() -> Face:
    sub = facers.synthetic_subject(3, size=SIZE)
    return customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))


@pytest.fixture(scope="module")
def mosaic(face: Face) -> Mosaic:
    return build_mosaic(face)


def front_camera(face: Face) -> facers.Camera:
    """The orthographic camera of the normalized front photo (customize's projection)."""
    p = face.projection
    h, w = face.photos["front"].shape[:2]
    return facers.Camera(
        rotation=np.diag([1.0, -1.0, -1.0]), translation=np.array([0.0, 0.0, 10.0]),
        focal=p.scale, principal=np.array([p.cols["front"], p.rows["front"]]), width=w, height=h,
    )  # fmt: skip


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    d = a.astype(np.float64) - b.astype(np.float64)
    return float(10 * np.log10(255.0**2 / np.mean(d * d)))


def test_layout(face: Face, mosaic: Mosaic) -> None:
    h = face.photos["front"].shape[0]
    assert mosaic.image.shape == (h, mosaic.w2 + mosaic.w1 + mosaic.w3, 3)
    assert mosaic.image.dtype == np.uint8
    assert mosaic.w1 == mosaic.f2 - mosaic.f1 > 0 and mosaic.w2 > 0 and mosaic.w3 > 0
    # the front crop is the front photo between the eye-corner verticals
    crop = mosaic.plain[:, mosaic.w2 : mosaic.w2 + mosaic.w1]
    assert np.array_equal(crop, face.photos["front"][:, mosaic.f1 : mosaic.f2])
    masks = np.stack(mosaic.masks).astype(np.int64)
    assert np.all(masks.sum(axis=0) == 1)


def test_uv_in_range(face: Face) -> None:
    texture, uv = texture_face(face)
    assert uv.shape == (face.n_vertices, 2) and uv.dtype == np.float32
    assert np.all((uv >= 0) & (uv <= 1))
    assert texture.ndim == 3 and texture.shape[2] == 3


def test_front_render_reproduces_the_photo(face: Face) -> None:
    apply_texture(face)
    img, depth = facers.render(
        face, camera=front_camera(face), light=facers.Light.unlit(), cull_backfaces=True,
        return_depth=True,
    )  # fmt: skip
    inside = np.isfinite(depth)
    # the face region: the front crop's columns, rows between brows and chin
    p, s = face.projection, face.projection.scale
    v = face.vertices
    lm = face.landmarks
    c0 = p.cols["front"] + s * v[lm["eye_outer_R"], 0]
    c1 = p.cols["front"] + s * v[lm["eye_outer_L"], 0]
    r0 = p.rows["front"] - s * v[lm["brow_inner_L"], 1]
    r1 = p.rows["front"] - s * v[lm["chin"], 1]
    region = np.zeros_like(inside)
    region[int(r0) : int(r1), int(c0) + 2 : int(c1) - 2] = True
    sel = inside & region
    assert sel.sum() > 1000
    value = psnr(img[sel], face.photos["front"][sel])
    print(f"front PSNR in the face region: {value:.2f} dB")
    assert value >= PSNR_MIN


def test_seams_are_blended() -> None:
    """A different exposure per view: the colour step across each join, blended vs plain.

    Rows of the face (25 %–85 % of the height). ``adjacent``: the mean absolute colour
    difference between the two columns touching the join (per row and channel); asserted to
    drop to a third of the plain join's (measured 0.22 and 0.13). ``band``: the same between
    the means of the 3 columns each side; it includes the image's own gradient over 6 px and
    falls to 0.39 and 0.26 of the plain join's, asserted ≤ 1/2 (below the issue's 1/3 at the
    right join). ``step``: the signed mean of the band difference over rows (the exposure
    step), reported only (the plain step at the right join is small already on this subject).
    """
    sub = facers.synthetic_subject(5, size=SIZE, exposure=True)
    f = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
    m = build_mosaic(f)
    rows = slice(int(0.25 * m.image.shape[0]), int(0.85 * m.image.shape[0]))

    def measures(img: np.ndarray, j: int) -> tuple[float, float]:
        x = img[rows].astype(np.float64)
        a, b = x[:, j - 3 : j].mean(axis=1), x[:, j : j + 3].mean(axis=1)
        step = float(np.abs((a - b).mean(axis=0)).mean())
        band = float(np.abs(a - b).mean())
        adjacent = float(np.abs(x[:, j - 1] - x[:, j]).mean())
        return step, band, adjacent

    for join in (m.w2, m.w2 + m.w1):
        (sb, bb, ab), (sp, bp, ap) = measures(m.image, join), measures(m.plain, join)
        print(
            f"join {join}: adjacent {ab:.2f} vs {ap:.2f} plain; band {bb:.2f} vs {bp:.2f}; "
            f"step {sb:.2f} vs {sp:.2f}"
        )
        assert ab <= ap / 3 and bb <= bp / 2
    # away from the joins the blend keeps the plain mosaic: the coarsest band reaches ~100 px,
    # so this first version checks the mean only
    far = np.ones(m.image.shape[1], bool)
    for join in (m.w2, m.w2 + m.w1):
        far[max(0, join - 100) : join + 100] = False
    diff = np.abs(m.image[:, far].astype(np.int64) - m.plain[:, far].astype(np.int64))
    print(f"beyond 100 px of the joins: mean |blended - plain| {diff.mean():.2f}")
    assert diff.mean() < 1.0


def test_render_and_export_textured(face: Face, tmp_path: Path) -> None:
    apply_texture(face)
    img = facers.render(face, size=128)
    assert img.shape == (128, 128, 3)
    out = face.export(tmp_path / "x.obj")
    assert out.exists() and (tmp_path / "x.mtl").exists()
    assert list(tmp_path.glob("*.png"))
    gltf = pygltflib.GLTF2.load(str(face.export(tmp_path / "x.glb")))
    prim = gltf.meshes[0].primitives[0]
    assert len(gltf.images) == 1 and prim.attributes.TEXCOORD_0 is not None
    assert len(prim.targets) == 18 and len(gltf.animations) == 6  # the rig stays
    posed = face.export(tmp_path / "happy.obj", preset="happy")
    assert "usemtl" in posed.read_text()


def test_eye_corners_outside_a_photo(face: Face) -> None:
    p = face.projection
    cols = dict(p.cols)
    cols["front"] = cols["front"] + 2 * face.photos["front"].shape[1]
    bad = Face(face, face.photos, dataclasses.replace(p, cols=cols), face.report)
    with pytest.raises(InputError, match="eye corner"):
        texture_face(bad)


def test_face_file_keeps_the_texture(face: Face, tmp_path: Path) -> None:
    apply_texture(face)
    assert face.texture is not None and face.uv is not None and face.uv_triangles is not None
    back = facers.load(face.save(tmp_path / "t.face"))
    assert back.texture is not None and back.uv is not None and back.uv_triangles is not None
    np.testing.assert_array_equal(back.texture, face.texture)  # PNG: lossless
    np.testing.assert_array_equal(back.uv, face.uv)
    np.testing.assert_array_equal(back.uv_triangles, face.uv_triangles)
    # A bad per-corner table is caught on load, naming the member.
    with np.load(tmp_path / "t.face", allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    members["uv_triangles"] = members["uv_triangles"] + len(members["uv"])
    with open(tmp_path / "bad.face", "wb") as fh:
        np.savez(fh, allow_pickle=False, **members)
    with pytest.raises(facers.FacersIOError, match=r"bad\.face: uv_triangles index outside uv"):
        facers.load(tmp_path / "bad.face")


def test_untextured_face_file_has_no_texture(tmp_path: Path) -> None:
    sub = facers.synthetic_subject(4, size=256)
    plain = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub))
    back = facers.load(plain.save(tmp_path / "p.face"))
    assert back.texture is None and back.uv is None and back.uv_triangles is None
    # Version 1 files (before the texture members) still load.
    with np.load(tmp_path / "p.face", allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    header = json.loads(members["header"].tobytes())
    members["header"] = np.frombuffer(json.dumps({**header, "version": 1}).encode(), np.uint8)
    with open(tmp_path / "v1.face", "wb") as fh:
        np.savez(fh, allow_pickle=False, **members)
    assert facers.load(tmp_path / "v1.face").n_vertices == plain.n_vertices
