"""Bad inputs to the kernel-level API (issue 23): each case must raise a ``facers.FacersError``
subclass naming the argument, never a bare numpy/OpenCV/Python error, a Rust panic or an abort.

The tables are built with the generators of ``bad_input.py`` (read its docstring to add a
table); one parametrized test runs them all. Suites for the fit, the CLI and ``facers.load``
belong in their own ``test_bad_input_*.py`` files with the same machinery.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import facers
import numpy as np
import pytest
from bad_input import (
    Case,
    Named,
    check,
    float_array_cases,
    image_cases,
    index_array_cases,
    number_cases,
    one,
    with_defaults,
)
from facers import _core
from facers.blend import blend_mosaic, multiband_blend
from facers.errors import (
    DTypeError,
    IndexRangeError,
    InputError,
    NonFiniteError,
    ShapeError,
    SizeError,
)
from facers.render import view_rotation

# --- fixtures (small, built once) -----------------------------------------------------------

#: A cube: 8 vertices, 12 triangles, per-vertex texture coordinates and a texture.
V = np.array([[x, y, z] for x in (-1.0, 1.0) for y in (-1.0, 1.0) for z in (-1.0, 1.0)], np.float32)
T = np.array(
    [
        [0, 1, 3],
        [0, 3, 2],
        [4, 6, 7],
        [4, 7, 5],
        [0, 4, 5],
        [0, 5, 1],
        [2, 3, 7],
        [2, 7, 6],
        [0, 2, 6],
        [0, 6, 4],
        [1, 5, 7],
        [1, 7, 3],
    ],
    np.int64,
)
UV = (V[:, :2] + 1.0) / 2.0
TEX = (np.arange(8 * 8 * 3) % 251).astype(np.uint8).reshape(8, 8, 3)
MUSCLES = facers.paper_muscles()
C18 = np.full(18, 0.01)
# Warp: four corners of an 8 x 8 image and two triangles.
IMG = TEX
PTS = np.array([[-0.5, -0.5], [7.5, -0.5], [7.5, 7.5], [-0.5, 7.5]])
WT = np.array([[0, 1, 2], [0, 2, 3]])
# RBF: five centres off any plane, 3 components.
CENTERS = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
COEFFS = np.zeros((5, 3))
AFFINE = np.zeros((4, 3))


# Each API with good arguments; a case overrides one: ``warp(out_size=(0, 5))``.
render = with_defaults(facers.render, mesh=V, triangles=T, size=16)
textured = with_defaults(render, texture=TEX, uv=UV)
blended = with_defaults(textured, texture_b=TEX, uv_b=UV, t=0.5)
camera = with_defaults(
    facers.Camera,
    rotation=np.eye(3), translation=(0, 0, 5), focal=10.0, principal=(8, 8), width=16, height=16,
)  # fmt: skip
rbf_eval = with_defaults(
    facers.rbf_eval, points=CENTERS, centers=CENTERS, coeffs=COEFFS, affine=AFFINE, sigma=1.0
)
rbf_fit = with_defaults(facers.rbf_fit, centers=CENTERS, values=COEFFS, sigma=1.0)
displace = with_defaults(facers.muscle_displace, vertices=V, muscles=MUSCLES, contractions=C18)
player = with_defaults(facers.MusclePlayer, vertices=V, muscles=MUSCLES)
PLAYER = player()
muscle = with_defaults(
    facers.Muscle, name="m", skin=(0, 0, 1), bone=(0, 0, 0), rs=0.5, rf=1.0, zone_deg=30.0, k=0.5
)
jaw = with_defaults(
    facers.jaw_rotate, vertices=V, weights=np.full(8, 0.5, np.float32), pivot=(0, 0, 0),
    angle_deg=10.0,
)  # fmt: skip
warp = with_defaults(
    facers.warp_piecewise_affine, image=IMG, src_points=PTS, dst_points=PTS, triangles=WT
)
triangulate = with_defaults(facers.triangulate, points=PTS, constraints=[[0, 2]])
morph = with_defaults(
    facers.morph_texture, tex_a=TEX, uv_a=UV, tex_b=TEX, uv_b=UV, triangles=T, t=0.5
)
blend = with_defaults(multiband_blend, image_a=TEX, image_b=TEX, mask=np.ones((8, 8)))
mosaic = with_defaults(blend_mosaic, images=[TEX, TEX], masks=[np.ones((8, 8)), np.zeros((8, 8))])


def _far_vertex(value: float) -> np.ndarray:
    v = V.copy()
    v[3] = (value, 0.0, 0.0)
    return v


def _overflowing() -> np.ndarray:
    # Rotated 40° about y, this vertex's camera-frame x is 0.77·3e38 + 0.64·3e38 > float32's max.
    v = V.copy()
    v[3] = (3e38, 0.0, -3e38)
    return v


def _core_warp(width: int, height: int) -> object:
    """The Rust core's warp, reached directly (its own checks)."""
    p = PTS.astype(np.float32)
    return _core.warp_piecewise_affine(IMG, p, p, WT.astype(np.uint32), width, height, [0, 0, 0])


def _frame_out(value: Any) -> object:
    return PLAYER.frame(C18, out=value)


# --- the tables -------------------------------------------------------------------------------

RENDER: list[Case] = [
    *float_array_cases("render", "vertices", lambda v: render(mesh=v), ("N", 3), rows=8),
    # None is each optional argument's default: not a bad value.
    *index_array_cases("render", "triangles", lambda t: render(triangles=t), T, 8, skip=["None"]),
    *float_array_cases("render", "normals", lambda n: render(normals=n), (8, 3), skip=["None"]),
    *image_cases("render", "texture", lambda x: textured(texture=x), skip=["None"]),
    *float_array_cases("render", "uv", lambda u: textured(uv=u), ("M", 2), rows=8, skip=["None"]),
    *index_array_cases(
        "render",
        "uv_triangles",
        lambda t: textured(uv_triangles=t),
        T,
        8,
        fixed_rows=True,
        skip=["None"],
    ),
    *image_cases("render", "texture_b", lambda x: blended(texture_b=x), skip=["None"]),
    *float_array_cases(
        "render", "uv_b", lambda u: blended(uv_b=u), ("M", 2), rows=8, skip=["None"]
    ),
    *index_array_cases(
        "render",
        "uv_triangles_b",
        lambda t: blended(uv_triangles_b=t),
        T,
        8,
        fixed_rows=True,
        skip=["None"],
    ),
    *number_cases("render", "t", lambda t: blended(t=t), [-0.1, 1.5, True]),
    *number_cases(
        "render",
        "size",
        lambda s: render(size=s),
        [0, -3, (16,), (16, 0), "big", 1.5],
        common=False,
    ),
    *number_cases(
        "render",
        "size",
        lambda s: render(size=s),
        [16385, (16, 20000), 10**30],
        error=SizeError,
        common=False,
    ),
    *number_cases("render", "view", lambda x: render(view=x), ["side", 3, None, ""], common=False),
    *number_cases(
        "render", "projection", lambda x: render(projection=x), ["fisheye", None], common=False
    ),
    *number_cases("render", "margin", lambda x: render(margin=x), [-0.1, 0.5]),
    *number_cases(
        "render",
        "background",
        lambda x: render(background=x),
        [(256, 0, 0), (-1, 0, 0), "red", (1, 2), float("nan"), None, (1, 2, 3, 4)],
        common=False,
    ),
    *number_cases(
        "render", "color", lambda x: render(color=x), [(0, 0, 300), "grey", ()], common=False
    ),
    *number_cases("render", "light", lambda x: render(light=x), ["bright", 3], common=False),
    *number_cases("render", "camera", lambda x: render(camera=x), ["front", 3], common=False),
    one("render", "texture", "uv without texture", lambda: render(uv=UV), InputError),
    one("render", "uv", "texture without uv", lambda: render(texture=TEX), InputError),
    one(
        "render",
        "uv",
        "per vertex, wrong count",
        lambda: textured(uv=UV[:5]),
        ShapeError,
        "one coordinate per vertex",
    ),
    one(
        "render", "texture_b", "without texture", lambda: render(texture_b=TEX, uv_b=UV), InputError
    ),
    one("render", "uv_b", "texture_b without uv_b", lambda: textured(texture_b=TEX), InputError),
    one(
        "render",
        "texture_b",
        "other channels",
        lambda: blended(texture_b=TEX[:, :, :1]),
        ShapeError,
        "channels",
    ),
    one("render", "triangles", "no mesh", lambda: facers.render(V), InputError),
    one("render", "triangles", "an object", lambda: facers.render(object()), InputError),
    one(
        "render",
        "size",
        "disagrees with the camera",
        lambda: render(camera=camera(), size=32),
        InputError,
        "disagrees",
    ),
    # Issue 23: one vertex at 1e30 rendered a blank image without a word.
    one(
        "render",
        "vertices",
        "one at 1e30",
        lambda: render(mesh=_far_vertex(1e30)),
        InputError,
        "nothing to draw.*vertex 3",
    ),
    one(
        "render",
        "vertices",
        "all coincide",
        lambda: render(mesh=np.zeros((8, 3))),
        InputError,
        "nothing to draw",
    ),
    one(
        "render",
        "vertices",
        "camera frame overflows float32",
        lambda: render(
            mesh=_overflowing(), size=None, camera=facers.Camera.for_view("three_quarter", V)
        ),
        InputError,
        "vertex 3 .* beyond float32's range",
    ),
    one(
        "render",
        "ambient",
        "a string",
        lambda: render(light=facers.Light(ambient="x")),
        InputError,
    ),
    one(
        "render",
        "diffuse",
        "nan",
        lambda: render(light=facers.Light(diffuse=float("nan"))),
        InputError,
    ),
    one(
        "render",
        "direction",
        "two numbers",
        lambda: render(light=facers.Light(direction=(1.0, 2.0))),
        ShapeError,  # type: ignore[arg-type]
    ),
    one(
        "render",
        "space",
        "world",
        lambda: render(light=facers.Light(space="world")),  # type: ignore[arg-type]
        InputError,
    ),
]

CAMERA: list[Case] = [
    *float_array_cases("Camera", "rotation", lambda r: camera(rotation=r), (3, 3)),
    *float_array_cases("Camera", "translation", lambda t: camera(translation=t), (3,)),
    *float_array_cases("Camera", "principal", lambda p: camera(principal=p), (2,)),
    one(
        "Camera", "rotation", "not orthogonal", lambda: camera(rotation=np.ones((3, 3))), InputError
    ),
    one("Camera", "rotation", "a reflection", lambda: camera(rotation=-np.eye(3)), InputError),
    *number_cases("Camera", "focal", lambda f: camera(focal=f), [0, -1.0]),
    *number_cases("Camera", "near", lambda n: camera(near=n), [0, -1.0]),
    *number_cases("Camera", "size", lambda w: camera(width=w), [0, -1, "wide", None], common=False),
    *number_cases(
        "Camera",
        "size",
        lambda h: camera(height=h),
        [16385, 10**12],
        error=SizeError,
        common=False,
    ),
    *number_cases(
        "Camera", "projection", lambda p: camera(projection=p), ["fisheye", None], common=False
    ),
    *float_array_cases(
        "Camera.for_view", "vertices", lambda v: facers.Camera.for_view("front", v), ("N", 3)
    ),
    *number_cases(
        "Camera.for_view",
        "fov_deg",
        lambda f: facers.Camera.for_view("front", V, projection="perspective", fov_deg=f),
        [0, 180, -5],
    ),
    *number_cases(
        "Camera.for_view",
        "view",
        lambda x: facers.Camera.for_view(x, V),
        ["up", None],
        common=False,
    ),
    *float_array_cases(
        "Camera.project", "points", lambda p: camera().project(p), ("N", 3), empty=False
    ),
]

RBF: list[Case] = [
    *float_array_cases("rbf_eval", "points", lambda p: rbf_eval(points=p), ("N", 3)),
    *float_array_cases("rbf_eval", "centers", lambda c: rbf_eval(centers=c), ("n", 3), rows=5),
    *float_array_cases(
        "rbf_eval",
        "coeffs",
        lambda w: rbf_eval(coeffs=w),
        (5, "k"),
        rows=3,
        skip=["one axis less"],  # 1-D coefficients are allowed: the affine block is then wrong
    ),
    *float_array_cases("rbf_eval", "affine", lambda a: rbf_eval(affine=a), (4, 3)),
    one(
        "rbf_eval",
        "affine",
        "2-D for 1-D coeffs",
        lambda: rbf_eval(coeffs=np.zeros(5)),
        ShapeError,
        "1-D like coeffs",
    ),
    *number_cases("rbf_eval", "sigma", lambda s: rbf_eval(sigma=s), [0, -1.0, True]),
    one(
        "rbf_eval",
        "sigma",
        "too small for the coordinates",
        lambda: rbf_eval(sigma=1e-320),
        InputError,
        "overflows",
    ),
    one(
        "rbf_eval",
        "points",
        "an (N, k) result of 800 GB",
        lambda: rbf_eval(
            points=np.zeros((10**5, 3)), coeffs=np.zeros((5, 10**6)), affine=np.zeros((4, 10**6))
        ),
        SizeError,
        r"\(100000, 1000000\) float64 values would need 800000000000 bytes",
    ),
    *float_array_cases("rbf_fit", "centers", lambda c: rbf_fit(centers=c), ("n", 3), rows=5),
    *float_array_cases(
        "rbf_fit", "values", lambda u: rbf_fit(values=u), (5, "k"), rows=3, skip=["one axis less"]
    ),
    *number_cases("rbf_fit", "sigma", lambda s: rbf_fit(sigma=s), [0, -2.0]),
    one("rbf_fit", "sigma", "huge against the extent", lambda: rbf_fit(sigma=1e9), InputError),
    *number_cases(
        "rbf_fit",
        "smoothing",
        lambda x: rbf_fit(smoothing=x),
        [-1.0, float("nan"), "one", np.ones(4), -np.ones(5)],
        common=False,
    ),
    one(
        "rbf_fit",
        "centers",
        "only three",
        lambda: rbf_fit(centers=CENTERS[:3], values=COEFFS[:3]),
        InputError,
    ),
    one(
        "rbf_fit",
        "centers",
        "duplicates",
        lambda: rbf_fit(centers=np.vstack([CENTERS[:4], CENTERS[:1]])),
        InputError,
        "coincide",
    ),
    one(
        "rbf_fit",
        "centers",
        "coplanar",
        lambda: rbf_fit(centers=[[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0], [2, 3, 0]]),
        InputError,
        "coplanar",
    ),
    one(
        "rbf_fit",
        "centers",
        "an n x n system of 320 GB",
        lambda: rbf_fit(
            centers=np.random.default_rng(0).normal(size=(200_000, 3)), values=np.zeros(200_000)
        ),
        SizeError,
        "interpolation system",
    ),
    *float_array_cases(
        "RBF", "points", lambda p: facers.RBF(CENTERS, COEFFS, AFFINE, 1.0)(p), ("N", 3)
    ),
    *number_cases("RBF", "sigma", lambda s: facers.RBF(CENTERS, COEFFS, AFFINE, s), [0, -1.0]),
]

MUSCLES_TABLE: list[Case] = [
    *float_array_cases("muscle_displace", "vertices", lambda v: displace(vertices=v), ("N", 3)),
    *float_array_cases(
        "muscle_displace", "contractions", lambda c: displace(contractions=c), (18,)
    ),
    *float_array_cases(
        "muscle_displace",
        "sides",
        lambda s: displace(midline=0.06, sides=s),
        (18,),
        skip=["None"],
    ),
    one(
        "muscle_displace",
        "sides",
        "not a side",
        lambda: displace(midline=0.06, sides=np.full(18, 2.0)),
        InputError,
        "-1, 0 or 1",
    ),
    *number_cases(
        "muscle_displace",
        "muscles",
        lambda m: displace(muscles=m, contractions=[0.0]),
        [MUSCLES[0], "Zygomatic", 3, [1, 2], [MUSCLES[0], "x"]],
        common=False,
    ),
    *number_cases(
        "muscle_displace", "rule", lambda r: displace(rule=r), ["waters", None, 1], common=False
    ),
    *number_cases("muscle_displace", "midline", lambda d: displace(midline=d), [-0.1]),
    *float_array_cases("MusclePlayer", "vertices", lambda v: player(vertices=v), ("N", 3)),
    *number_cases("MusclePlayer", "rule", lambda r: player(rule=r), ["paper2"], common=False),
    *number_cases("MusclePlayer", "midline", lambda d: player(midline=d), [-1.0]),
    *float_array_cases("MusclePlayer.frame", "contractions", lambda c: PLAYER.frame(c), (18,)),
    *number_cases(
        "MusclePlayer.frame",
        "out",
        _frame_out,
        [
            Named("a list", [[0.0] * 3] * 8),
            Named("float64", np.zeros((8, 3))),
            Named("9 rows", np.zeros((9, 3), np.float32)),
            Named("Fortran order", np.zeros((3, 8), np.float32).T),
            Named("read-only", np.broadcast_to(np.float32(0), (8, 3))),
        ],
        common=False,
    ),
    *number_cases(
        "MusclePlayer.unit_field",
        "index",
        PLAYER.unit_field,
        [18, -19, 1.5, "a", True, None],
        common=False,
    ),
    *number_cases(
        "MusclePlayer.muscle_nnz", "index", PLAYER.muscle_nnz, [99, -99, 2.0], common=False
    ),
    *number_cases("Muscle", "rs", lambda x: muscle(rs=x), [0, -0.5]),
    *number_cases("Muscle", "rf", lambda x: muscle(rf=x), [0.5, 0.1]),
    *number_cases("Muscle", "zone_deg", lambda x: muscle(zone_deg=x), [0, 90, 120, -10]),
    *number_cases("Muscle", "k", lambda x: muscle(k=x), []),
    *number_cases(
        "Muscle",
        "skin",
        lambda x: muscle(skin=x),
        [(0, 1), "abc", None, (0, float("nan"), 1), (0, 0, 0)],
        common=False,
    ),
    *number_cases(
        "Muscle",
        "bone",
        lambda x: muscle(bone=x),
        [(1, 2, 3, 4), (float("inf"), 0, 0)],
        common=False,
    ),
    *float_array_cases("jaw_rotate", "vertices", lambda v: jaw(vertices=v), ("N", 3), rows=8),
    *float_array_cases("jaw_rotate", "weights", lambda w: jaw(weights=w), (8,)),
    one(
        "jaw_rotate",
        "weights",
        "above 1",
        lambda: jaw(weights=np.full(8, 1.5)),
        InputError,
        "outside",
    ),
    one("jaw_rotate", "weights", "negative", lambda: jaw(weights=np.full(8, -0.1)), InputError),
    *number_cases(
        "jaw_rotate",
        "pivot",
        lambda p: jaw(pivot=p),
        [(0, 0), "xyz", None, (0, float("nan"), 0)],
        common=False,
    ),
    *number_cases("jaw_rotate", "angle_deg", lambda a: jaw(angle_deg=a), [True]),
]

WARP: list[Case] = [
    *image_cases("warp_piecewise_affine", "image", lambda x: warp(image=x)),
    *float_array_cases(
        "warp_piecewise_affine", "src_points", lambda p: warp(src_points=p), ("P", 2)
    ),
    *float_array_cases(
        "warp_piecewise_affine",
        "dst_points",
        lambda p: warp(dst_points=p),
        ("P", 2),
        skip=["empty", "huge"],  # checked against src_points' shape first
    ),
    one(
        "warp_piecewise_affine",
        "dst_points",
        "fewer than src_points",
        lambda: warp(dst_points=PTS[:3]),
        ShapeError,
        "like src_points",
    ),
    *index_array_cases(
        "warp_piecewise_affine", "triangles", lambda t: warp(triangles=t), WT, 4, skip=["None"]
    ),
    *number_cases(
        "warp_piecewise_affine",
        "out_size",
        lambda s: warp(out_size=s),
        [(0, 5), (-1, 5), (5,), "big", 5, (1.5, 2), (float("nan"), 5), (5, None), (5, 5, 5)],
        common=False,
    ),
    *number_cases(
        "warp_piecewise_affine",
        "out_size",
        lambda s: warp(out_size=s),
        [(40000, 40000), (16385, 1), (1, 10**30)],
        error=SizeError,
        common=False,
    ),
    *number_cases(
        "warp_piecewise_affine",
        "fill",
        lambda f: warp(fill=f),
        [256, -1, float("nan"), (1, 2), (0, 0, 0, 0)],
        common=False,
    ),
    one("warp_piecewise_affine", "fill", "a string", lambda: warp(fill="x"), DTypeError),
    *float_array_cases(
        "triangulate", "points", lambda p: triangulate(points=p, constraints=None), ("P", 2)
    ),
    *index_array_cases(
        "triangulate",
        "constraints",
        lambda c: triangulate(constraints=c),
        [[0, 2]],
        4,
        empty=False,
        skip=["None"],
    ),
    one(
        "triangulate",
        "points",
        "two",
        lambda: triangulate(points=PTS[:2], constraints=None),
        InputError,
    ),
    one(
        "triangulate",
        "points",
        "duplicates",
        lambda: triangulate(points=np.vstack([PTS, PTS[:1]])),
        InputError,
        "points 0 and 4",
    ),
    one(
        "triangulate",
        "points",
        "collinear",
        lambda: triangulate(points=[[0, 0], [1, 1], [2, 2]], constraints=None),
        InputError,
        "one line",
    ),
    one(
        "triangulate",
        "points",
        "too large",
        lambda: triangulate(points=[[0, 0], [1e300, 0], [0, 1]], constraints=None),
        InputError,
        "too large",
    ),
    one(
        "triangulate",
        "constraints",
        "a loop",
        lambda: triangulate(constraints=[[1, 1]]),
        InputError,
        "itself",
    ),
    one(
        "triangulate",
        "constraints",
        "crossing",
        lambda: triangulate(constraints=[[0, 2], [1, 3]]),
        InputError,
        "crosses",
    ),
]

MORPH: list[Case] = [
    *image_cases("morph_texture", "tex_a", lambda x: morph(tex_a=x)),
    *image_cases("morph_texture", "tex_b", lambda x: morph(tex_b=x)),
    one(
        "morph_texture",
        "tex_b",
        "other channels",
        lambda: morph(tex_b=TEX[:, :, 0]),
        ShapeError,
        "channels",
    ),
    *float_array_cases("morph_texture", "uv_a", lambda u: morph(uv_a=u), ("V", 2), rows=8),
    *float_array_cases(
        "morph_texture",
        "uv_b",
        lambda u: morph(uv_b=u),
        ("V", 2),
        rows=8,
        skip=["empty", "huge"],  # checked against uv_a's shape
    ),
    one(
        "morph_texture", "uv_a", "outside [0, 1]", lambda: morph(uv_a=UV * 2), InputError, "[0, 1]"
    ),
    one("morph_texture", "uv_b", "negative", lambda: morph(uv_b=UV - 0.5), InputError),
    one("morph_texture", "uv_b", "fewer rows", lambda: morph(uv_b=UV[:5]), ShapeError),
    *index_array_cases("morph_texture", "triangles", lambda t: morph(triangles=t), T, 8),
    *number_cases("morph_texture", "t", lambda t: morph(t=t), [-0.5, 2]),
    one(
        "morph_texture",
        "tex_a",
        "wider than the output limit",
        lambda: morph(tex_a=np.zeros((1, 16385, 3), np.uint8), t=0.0),
        SizeError,
        "more than the limit of 16384 pixels a side",
    ),
    one(
        "morph_texture",
        "tex_b",
        "taller than the output limit",
        lambda: morph(tex_b=np.zeros((40000, 2, 3), np.uint8), t=1.0),
        SizeError,
    ),
    # Float and other integer images blend too (in their own value scale).
    *image_cases("multiband_blend", "image_b", lambda x: blend(image_b=x), skip=["float", "int16"]),
    one("multiband_blend", "image_a", "complex", lambda: blend(image_a=TEX + 0j), DTypeError),
    one(
        "multiband_blend",
        "image_a",
        "nan",
        lambda: blend(image_a=np.full((8, 8, 3), np.nan)),
        NonFiniteError,
    ),
    one("multiband_blend", "image_a", "4-D", lambda: blend(image_a=TEX[None]), ShapeError),
    one("multiband_blend", "image_a", "empty", lambda: blend(image_a=TEX[:0]), InputError),
    one("multiband_blend", "image_b", "other size", lambda: blend(image_b=TEX[:4]), ShapeError),
    one("multiband_blend", "mask", "other size", lambda: blend(mask=np.ones((4, 8))), ShapeError),
    one("multiband_blend", "mask", "above 1", lambda: blend(mask=np.full((8, 8), 2.0)), InputError),
    one(
        "multiband_blend",
        "mask",
        "nan",
        lambda: blend(mask=np.full((8, 8), np.nan)),
        NonFiniteError,
    ),
    one("multiband_blend", "mask", "strings", lambda: blend(mask=np.full((8, 8), "a")), DTypeError),
    *number_cases(
        "multiband_blend",
        "levels",
        lambda n: blend(levels=n),
        [-1, 100, 1.5, True, "3"],
        common=False,
    ),
    *number_cases(
        "multiband_blend",
        "out_dtype",
        lambda d: blend(out_dtype=d),
        [np.float64, np.int32, "bogus", complex],
        error=DTypeError,
        common=False,
    ),
    one("blend_mosaic", "images", "none", lambda: mosaic(images=[], masks=[]), InputError),
    one(
        "blend_mosaic", "masks", "one too few", lambda: mosaic(masks=[np.ones((8, 8))]), ShapeError
    ),
    one(
        "blend_mosaic",
        "masks",
        "not a partition of unity",
        lambda: mosaic(masks=[np.ones((8, 8)), np.ones((8, 8))]),
        InputError,
        "sum to 1",
    ),
    one(
        "blend_mosaic",
        "images[1]",
        "other size",
        lambda: mosaic(images=[TEX, TEX[:4]]),
        ShapeError,
    ),
]

#: The Rust core's own checks, reached directly (the wrappers check most of these first).
CORE: list[Case] = [
    one(
        "_core.warp_piecewise_affine",
        "out_size",
        "40000 x 40000",
        lambda: _core_warp(40000, 40000),
        SizeError,
        "6400000000 bytes",
    ),
    one(
        "_core.render_mesh",
        "size",
        "20000 a side",
        lambda: _core.render_mesh(
            V,
            T.astype(np.uint32),
            None,
            None,
            None,
            None,
            ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
            (0.0, 0.0, 5.0),
            10.0,
            (8.0, 8.0),
            20000,
            20000,
            False,
            0.1,
            (0.0, 0.0, -1.0),
            0.3,
            0.7,
            (0, 0, 0),
            (200, 200, 200),
            False,
        ),
        SizeError,
        "a render of 20000 x 20000 pixels",
    ),
    one(
        "_core.morph_texture",
        "tex_a",
        "an image too wide to sample",
        lambda: _core.morph_texture(
            np.zeros((1, 2**24 + 4, 1), np.uint8),
            UV.astype(np.float32),
            TEX[:, :, :1].copy(),
            UV.astype(np.float32),
            T.astype(np.uint32),
            0.0,
        ),
        InputError,
        "at most 16777216 pixels a side",
    ),
]

CASES = [*RENDER, *CAMERA, *RBF, *MUSCLES_TABLE, *WARP, *MORPH, *CORE]


def test_the_tables_are_well_formed() -> None:
    ids = [c.id for c in CASES]
    duplicates = sorted({i for i in ids if ids.count(i) > 1})
    assert duplicates == []
    assert len(CASES) >= 300


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_bad_input_raises_a_facers_error_naming_it(case: Case, tmp_path: Path) -> None:
    check(case, tmp_path)


def test_size_errors_carry_their_numbers_and_survive_pickling() -> None:
    import pickle

    with pytest.raises(SizeError) as info:
        warp(out_size=(40000, 40000))
    err = info.value
    assert (err.argument, err.elements, err.nbytes) == ("out_size", 6_400_000_000, 6_400_000_000)
    assert isinstance(err, MemoryError) and isinstance(err, ValueError)
    again = pickle.loads(pickle.dumps(err))
    assert (type(again), str(again), again.nbytes) == (SizeError, str(err), err.nbytes)
    with pytest.raises(SizeError) as info:
        _core_warp(40000, 40000)
    assert (info.value.argument, info.value.nbytes) == ("out_size", 6_400_000_000)


def test_errors_leave_the_kernels_working(tmp_path: Path) -> None:
    # After refused and failed requests, the same calls with good input give the usual result.
    want = render()
    for case in CASES:
        if case.error is SizeError:
            with pytest.raises(SizeError):
                case.call(tmp_path)
    assert (render() == want).all()
    assert view_rotation("front").shape == (3, 3)


def test_the_issue_reproducers_are_refused_or_clipped_without_a_memory_limit() -> None:
    # A far vertex through a given camera: drawn (clipped to the rasterizer's range), so the
    # image differs from the cube's where its triangles cross it; nothing is dropped silently.
    cam = facers.Camera.for_view("three_quarter", V, size=64)
    plain = facers.render(V, T, camera=cam)
    far = facers.render(_far_vertex(1e30), T, camera=cam)
    assert (far != plain).any(axis=2).sum() > 64
    with pytest.raises(IndexRangeError):
        render(triangles=T + 8)
