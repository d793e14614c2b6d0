"""texture, the paper's eye-corner mosaic (``method="mosaic"``): its layout, uv, a textured front
render against the photo, seams, bad input; the face file, the CLI. (The default atlas method:
``test_texture_atlas.py``.)"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import cv2
import facers
import numpy as np
import pygltflib
import pytest
from facers.cli import main
from facers.errors import InputError
from facers.face import Face
from facers.fit import customize
from facers.fit.files import fit_outputs
from facers.fit.truth import subject_keypoints
from facers.texture import (
    JOIN_RAMP,
    MAX_UV_SPAN,
    Mosaic,
    build_mosaic,
    face_rows,
    faithfulness,
    photo_camera,
    photo_light,
    seam_ratios,
    texture_face,
)  # fmt: skip
from facers.texture import mosaic as texture
from subject_files import write_photos

SIZE = 512


def apply_texture(face: Face, **options: object) -> Face:
    """The mosaic method of :func:`facers.texture.apply_texture` (what these tests check)."""
    return facers.texture.apply_texture(face, method="mosaic", **options)  # type: ignore[arg-type]


#: Measured on seed 3 at 512²: 30.9 dB (test_front_render_reproduces_the_photo); a margin.
PSNR_MIN = 29.5


@pytest.fixture(scope="module")
def face() -> Face:
    sub = facers.synthetic_subject(3, size=SIZE)
    return customize(
        sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
    )


@pytest.fixture(scope="module")
def mosaic(face: Face) -> Mosaic:
    return build_mosaic(face)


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


def test_back_of_head_seam_is_faded(face: Face, mosaic: Mosaic) -> None:
    """The mosaic's two ends meet at the back of the head: both ends mix the two side photos
    half and half at the same depths, so they show the same colours. (Columns 1 and −1 have
    nearly the same strip parameter t = 1/w; column 0 is t = 0, the back silhouette itself.)"""
    assert abs(mosaic.w2 - mosaic.w3) <= 2  # the fitted head is nearly symmetric here
    rows = face_rows(face, mosaic.image.shape[0])
    ends = mosaic.plain[rows][:, [1, -1]].astype(np.float64)
    jump = float(np.abs(ends[:, 0] - ends[:, 1]).mean())
    print(f"back-of-head seam: mean |first - last column| {jump:.2f}")
    assert jump < 2.0  # 11.1 without the fade


def test_inside_of_the_mouth_is_dark(face: Face) -> None:
    """No photo sees inside the mouth: those triangles take one dark patch (painted below the
    mesh's rows), so an open jaw shows a dark mouth rather than stretched lips."""
    apply_texture(face)
    assert face.uv is not None and face.uv_triangles is not None and face.texture is not None
    n = face.n_vertices
    assert len(face.uv) == 3 * n + 1
    to_patch = (face.uv_triangles == 3 * n).all(axis=1)
    assert to_patch.sum() > 20
    lm = face.landmarks
    mouth_y = face.vertices[[lm["upper_lip_mid"], lm["lower_lip_mid"]], 1].mean()
    assert np.all(np.abs(face.vertices[face.triangles[to_patch], 1] - mouth_y) < 0.1)
    h, w = face.texture.shape[:2]
    col, row = face.uv[3 * n] * [w, h] - 0.5
    patch = face.texture[int(row), int(col)].astype(np.float64)
    assert patch.mean() < 0.6 * face.photos["front"].mean()
    assert row > face.uv[:n, 1].max() * h  # below every vertex's row


def test_uv_in_range(face: Face) -> None:
    texture, uv = texture_face(face)
    assert uv.shape == (face.n_vertices, 2) and uv.dtype == np.float32
    assert np.all((uv >= 0) & (uv <= 1))
    assert texture.ndim == 3 and texture.shape[2] == 3


def test_front_render_reproduces_the_photo(face: Face) -> None:
    """Rendered through the front photo's camera with its light (the texture is de-lit: the
    synthetic key light moves with the camera), the face region reproduces the photo."""
    apply_texture(face)
    assert face.report["texture"]["shading"]["mode"] == "delit"
    img, depth = facers.render(
        face, camera=photo_camera(face, "front"), light=photo_light(face, "front"),
        cull_backfaces=True, return_depth=True,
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

    :func:`seam_ratios` (the band measure: means of 3 columns each side, rows head top to
    chin) is at most a third of the plain join's at both joins (measured 0.27 and 0.22 on seed
    5 at 512²); so is the step between the two columns touching the join. Away from the
    joins the blended mosaic is the plain one.
    """
    sub = facers.synthetic_subject(5, size=SIZE, exposure=True)
    f = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False)
    apply_texture(f, delight=False)
    assert f.report["texture"]["shading"]["mode"] == "baked"
    m = build_mosaic(f)
    ratios = f.report["texture"]["seam_ratio"]
    print(f"seam ratios (blended / plain): {ratios}")
    again = seam_ratios(m, face_rows(f, m.image.shape[0]))
    assert ratios == {k: round(v, 4) for k, v in again.items()}
    assert max(ratios.values()) <= 1 / 3
    rows = slice(int(0.25 * m.image.shape[0]), int(0.85 * m.image.shape[0]))
    for join in (m.w2, m.w2 + m.w1):
        steps = [
            float(np.abs(img[rows, join - 1].astype(np.float64) - img[rows, join]).mean())
            for img in (m.image, m.plain)
        ]
        assert steps[0] <= steps[1] / 3
    # beyond the spline's reach (3 · 2^levels px from a join, plus the weights' ramp) the blended
    # mosaic is the plain one exactly: the blend adds only weighted differences of the images
    reach = 3 * 2**m.levels + int(np.ceil(JOIN_RAMP * m.image.shape[0]))
    far = np.ones(m.image.shape[1], bool)
    for join in (m.w2, m.w2 + m.w1):
        far[max(0, join - reach) : join + reach] = False
    assert far.sum() > 100
    np.testing.assert_array_equal(m.image[:, far], m.plain[:, far])


def test_delit_mosaic_reproduces_every_view() -> None:
    """The synthetic key light moves with the camera, so each photo shades the face its own
    way and no single baked texture matches all three (the true mesh and cameras give
    21–22 dB on seed 3). De-lit (chosen automatically) and rendered with each photo's
    estimated light, every view reproduces its photo at the issue's 25 dB (measured 29.6–33.3
    dB on seed 3 with exposure), and the seams stay within a third of the photos' hard join."""
    sub = facers.synthetic_subject(3, size=SIZE, exposure=True)
    f = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False)
    baked = faithfulness(apply_texture(f, delight=False))
    apply_texture(f)
    shading = f.report["texture"]["shading"]
    assert shading["mode"] == "delit"
    assert shading["vertex_error"]["delit"] < 0.5 * shading["vertex_error"]["baked"]
    delit = faithfulness(f)
    print(f"baked {baked}\ndelit {delit}")
    assert min(delit.values()) >= 25.0
    assert min(delit.values()) > min(baked.values()) + 2.0
    assert max(f.report["texture"]["seam_ratio"].values()) <= 1 / 3
    light = photo_light(f, "left")
    assert light.space == "camera" and light.diffuse > 0 and light.ambient > 0


def test_light_fixed_to_the_person_keeps_the_photos_shading() -> None:
    """Lit by a light fixed in the model frame, the photos agree: the automatic choice keeps
    them as they are, and the photos' light is then 'unlit' (the texture holds the shading)."""
    light = facers.Light(direction=(-0.35, 0.45, 1.0), ambient=0.58, diffuse=0.47, space="model")
    sub = facers.synthetic_subject(5, size=SIZE, light=light)
    f = customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False)
    apply_texture(f)
    assert f.report["texture"]["shading"]["mode"] == "baked"
    assert photo_light(f, "front") == facers.Light.unlit()
    assert min(faithfulness(f).values()) >= 25.0
    with pytest.raises(facers.FacersError, match="view"):
        photo_light(f, "top")


def test_faithful_from_three_views() -> None:
    """Rendering the textured fit through each photo's camera reproduces the photo in the face
    region (seed 5 at 256²; measured front 27.9, left 25.7, right 25.5 dB; the issue's target
    is 25). With the ground-truth mesh and cameras the figures are about the same (benches/
    bench_texture.py): what is left is the photos' view-dependent shading, which one texture
    cannot hold for three views."""
    sub = facers.synthetic_subject(5, size=256, exposure=False)
    f = apply_texture(
        customize(sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False)
    )
    got = faithfulness(f)
    print(f"PSNR in the face region: {got}")
    assert set(got) == {"front", "left", "right"}
    assert min(got.values()) >= 25.0
    sil = faithfulness(f, "silhouette")
    assert min(sil.values()) >= 25.0
    with pytest.raises(InputError, match="region"):
        faithfulness(f, "everything")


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
    with pytest.raises(facers.FacersIOError, match=r"bad\.face: member 'uv_triangles': "):
        facers.load(tmp_path / "bad.face")


def test_untextured_face_file_has_no_texture(tmp_path: Path) -> None:
    sub = facers.synthetic_subject(4, size=256)
    plain = customize(
        sub.front, sub.left, sub.right, keypoints=subject_keypoints(sub), texture=False
    )
    back = facers.load(plain.save(tmp_path / "p.face"))
    assert back.texture is None and back.uv is None and back.uv_triangles is None
    # Version 1 files (before the texture members) still load.
    with np.load(tmp_path / "p.face", allow_pickle=False) as z:
        members = {k: z[k] for k in z.files}
    header = json.loads(members["header"].tobytes())
    members["header"] = np.frombuffer(json.dumps({**header, "version": 1}).encode(), np.uint8)
    del members["digest"]  # version 4 on: a digest and 32-bit triangles
    members.pop("prior_weights", None)  # version 5 on
    members.pop("hair", None)  # version 6 on
    members["triangles"] = members["triangles"].astype(np.int64)
    with open(tmp_path / "v1.face", "wb") as fh:
        np.savez(fh, allow_pickle=False, **members)
    assert facers.load(tmp_path / "v1.face").n_vertices == plain.n_vertices


def test_photos_of_different_sizes(face: Face) -> None:
    photos = dict(face.photos)
    photos["left"] = photos["left"][:-8]
    bad = Face(face, photos, face.projection, face.report)
    with pytest.raises(InputError, match=r"one size.*left 512 x 504"):
        build_mosaic(bad)


def test_export_textured_counts_and_no_streak(face: Face, tmp_path: Path) -> None:
    """OBJ: the whole uv table as vt, per-corner f v/vt/vn; glb: vertices split where corners
    use different uv rows. No triangle spans half the mosaic (the back-of-head seam)."""
    apply_texture(face)
    assert face.uv is not None and face.uv_triangles is not None
    text = face.export(tmp_path / "t.obj").read_text().splitlines()
    assert sum(ln.startswith("vt ") for ln in text) == len(face.uv)
    assert sum(ln.startswith("v ") for ln in text) == face.n_vertices
    faces = [ln.split()[1:] for ln in text if ln.startswith("f ")]
    vt = np.array([[int(c.split("/")[1]) - 1 for c in f] for f in faces])
    np.testing.assert_array_equal(vt, face.uv_triangles)
    u = face.uv[vt, 0]
    span = u.max(axis=1) - u.min(axis=1)
    assert span.max() < 0.5
    # beyond the neck's cut (its cap: long triangles) hardly any triangle spans more than
    # MAX_UV_SPAN of the mosaic (measured 28 of 52 666, at the ears' roots; 148 when the
    # crown squeezed the strips)
    above_cut = face.vertices[face.triangles, 1].min(axis=1) > face.vertices[:, 1].min() + 0.1
    assert np.sum(above_cut & (span > MAX_UV_SPAN)) <= 0.001 * len(span)
    gltf = pygltflib.GLTF2.load(str(face.export(tmp_path / "t.glb")))
    prim = gltf.meshes[0].primitives[0]
    used = np.unique(np.stack([face.triangles.ravel(), face.uv_triangles.ravel()], 1), axis=0)
    assert gltf.accessors[prim.attributes.POSITION].count == len(used)
    assert gltf.accessors[prim.attributes.TEXCOORD_0].count == len(used)
    assert all(gltf.accessors[t["POSITION"]].count == len(used) for t in prim.targets)


@pytest.fixture(scope="module")
def small_inputs(tmp_path_factory: pytest.TempPathFactory) -> tuple[list[str], Path]:
    sub = facers.synthetic_subject(5, size=224)
    folder = tmp_path_factory.mktemp("inputs")
    photos = write_photos(sub, folder)
    kp = folder / "kp.json"
    kp.write_text(json.dumps(subject_keypoints(sub)))
    argv = ["fit", "--front", str(photos["front"]), "--left", str(photos["left"]),
            "--right", str(photos["right"]), "--keypoints", str(kp)]  # fmt: skip
    return argv, folder


def test_cli_fit_writes_the_texture(
    small_inputs: tuple[list[str], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, _ = small_inputs
    out = tmp_path / "p.face"
    assert main([*argv, "-o", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "texture:" in printed and "seam ratio" in printed
    targets = fit_outputs(out)
    assert targets["texture"] == tmp_path / "p.texture.png"
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(p.name for p in targets.values())
    face = facers.load(out)
    assert face.texture is not None and face.uv_triangles is not None
    png = cv2.cvtColor(cv2.imread(str(targets["texture"])), cv2.COLOR_BGR2RGB)
    np.testing.assert_array_equal(png, face.texture)
    report = json.loads(targets["report"].read_text())
    # the default method is the atlas: its joins are named by the photos either side
    assert report["texture"]["method"] == "atlas"
    assert set(report["texture"]["seam_ratio"]) <= {"front|left", "front|right", "left|right"}
    assert report["texture"]["seconds"] > 0

    # at 224² the vertices' colours are too coarse to tell that de-lighting helps (it does):
    # --delight on forces it, and the loaded face relights as its photos; off keeps the
    # photos' shading
    assert report["texture"]["shading"]["mode"] in ("delit", "baked")
    for flag, mode, said in (("on", "delit", "de-lit"), ("off", "baked", "the photos' shading")):
        other = tmp_path / flag / "b.face"
        other.parent.mkdir()
        assert main([*argv, "--delight", flag, "-o", str(other)]) == 0
        assert said in capsys.readouterr().out
        loaded = facers.load(other)
        assert loaded.report["texture"]["shading"]["mode"] == mode
        assert (photo_light(loaded, "left") == facers.Light.unlit()) == (mode == "baked")

    plain = tmp_path / "plain" / "q.face"
    plain.parent.mkdir()
    assert main([*argv, "--no-texture", "-o", str(plain)]) == 0
    assert "texture" not in fit_outputs(plain, texture=False)
    assert not (plain.parent / "q.texture.png").exists()
    assert facers.load(plain).texture is None


def test_cli_fit_unwritable_texture_writes_nothing(
    small_inputs: tuple[list[str], Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, _ = small_inputs
    (tmp_path / "p.texture.png").mkdir()  # a folder where the mosaic should go
    assert main([*argv, "-o", str(tmp_path / "p.face")]) == 2
    err = capsys.readouterr().err
    assert "p.texture.png" in err and "directory" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p.texture.png"]


def test_pchip_equals_scipys() -> None:
    """The mosaic's monotone cubic is scipy's PchipInterpolator (slopes and end conditions),
    on rows of random and of monotone data, with 2 to 6 uneven knots."""
    from facers.texture.mosaic import pchip
    from scipy.interpolate import PchipInterpolator

    rng = np.random.default_rng(0)
    q = np.linspace(0.0, 1.0, 57)
    for trial in range(200):
        k = int(rng.integers(2, 7))
        x = np.concatenate([[0.0], np.sort(rng.uniform(0.05, 0.95, k - 2)), [1.0]])
        if np.min(np.diff(x)) < 1e-3:
            continue
        y = rng.normal(size=(5, k))
        if trial % 2:
            y = np.cumsum(np.abs(y), axis=1)  # monotone rows stay monotone
            assert (np.diff(pchip(x, y, q), axis=1) >= -1e-12).all()
        np.testing.assert_allclose(
            pchip(x, y, q), PchipInterpolator(x, y, axis=1)(q), rtol=0, atol=1e-12
        )


FRLL = Path(__file__).resolve().parents[2] / "shared" / "faces" / "frll"


@pytest.mark.skipif(not (FRLL / "005").is_dir(), reason=f"{FRLL / '005'} not present")
def test_join_is_registered_row_by_row() -> None:
    """FRLL 005: the fitted join depth lies in front of the person's cheek at the mouth rows
    and in front of the forehead under the fringe, where the side photo shows the lips'
    profile and the background (pale wedges at the temples). Registered row by row, the side
    strip's colour next to the join agrees with the front crop's (measured 168 → 74 grey
    levels summed over both joins and both bands; with the keypoints' correction alone; 135 → 89
    since the profile line is matched on its rows, 2026-12-24, which leaves less to register;
    135 → 94 (0.696) on main fa0f00c, 137 → 96 (0.702) with the hair layer on the forehead
    under the fringe (:data:`facers.fit.hair.FOREHEAD_HAIR`), 2026-12-25: bound 0.71).
    On eq. 1's flat mouth (``mouth_corners=False``), the geometry the paper's mosaic was
    measured on: with the mouth corners' depth from the profiles, which puts the join's depth at
    the mouth rows nearer the cheek's, 146 → 103 (0.71)."""
    from facers.fit.photos import load_photo

    d = FRLL / "005"
    f = customize(
        load_photo(d / "front.jpg", "front"), load_photo(d / "profile_left.jpg", "left"),
        load_photo(d / "profile_right.jpg", "right"), texture=False, mouth_corners=False,
    )  # fmt: skip
    m = build_mosaic(f)
    flat = build_mosaic(f)
    names = {"right": "eye_outer_R", "left": "eye_outer_L"}
    flat.delta = {s: np.full(len(m.zc[s]), texture._join_delta(f, m, s, names[s])) for s in names}
    v = np.asarray(f.vertices, np.float64)
    lm = f.landmarks
    brow = v[lm["brow_inner_L"], 1]
    bands = ((v[lm["nose_tip"], 1], v[lm["chin"], 1]), (brow + 0.3, brow))
    total = m.w2 + m.w1 + m.w3
    registered = unregistered = 0.0
    for y0, y1 in bands:
        rows = np.arange(*(int(r) for r in texture._rows_of(f, np.array([y0, y1]))))
        for side, j in (("right", m.w2), ("left", m.w2 + m.w1)):
            js, jf = (j - 2, j + 1) if side == "right" else (j + 1, j - 2)
            front = m.images[1][rows, jf].astype(np.float64)
            registered += np.abs(m.images[0 if side == "right" else 2][rows, js] - front).mean()
            before = texture._warp_side(f, flat, side, total)
            unregistered += np.abs(before[rows, js] - front).mean()
    print(f"join colour difference: {unregistered:.0f} -> {registered:.0f}")
    assert registered <= 0.71 * unregistered


def test_piecewise_linear_side_warp(face: Face) -> None:
    """``warp="linear"`` is the paper's piecewise-linear stretch: through the control columns'
    depth fractions, straight between them; the default cubic passes through the same."""
    for warp in ("linear", "cubic"):
        m = build_mosaic(face, warp=warp, blend=False)
        for side in ("right", "left"):
            k, fr = m.knots[side], m.fractions[side]
            np.testing.assert_allclose(texture._fraction_at(m, side, k), fr, atol=1e-12)
            if warp == "linear":
                mid = 0.5 * (k[1:] + k[:-1])
                want = 0.5 * (fr[:, 1:] + fr[:, :-1])
                np.testing.assert_allclose(texture._fraction_at(m, side, mid), want, atol=1e-12)
    apply_texture(face, warp="linear")
    assert face.report["texture"]["warp"] == "linear"
    assert min(faithfulness(face).values()) >= 25.0
    with pytest.raises(facers.FacersError, match="warp"):
        apply_texture(face, warp="spline")
    apply_texture(face)


def test_back_of_head_edge_shows_the_hair(face: Face) -> None:
    """The strips' outer edges, where the mosaic's two ends meet at the back of the head,
    sample the side photos inside the person's back silhouette: on the hair's rows they are as
    dark as the hair next to them (sampled at the mesh's back boundary they showed the pale
    background: 150 against 30 grey levels on seed 5)."""
    m = build_mosaic(face)
    h = m.image.shape[0]
    rows = slice(int(0.25 * h), int(0.5 * h))
    img = m.image.astype(np.float64)
    for edge, inner in ((img[rows, :3], img[rows, 10:20]), (img[rows, -3:], img[rows, -20:-10])):
        print(f"edge {edge.mean():.1f}, next to it {inner.mean():.1f}")
        assert abs(edge.mean() - inner.mean()) < 10.0
