"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

from typing import final

import numpy as np
from numpy.typing import NDArray

__version__: str
SUBPIXEL_BITS: int
#: Largest side of an image a kernel makes (render, warp output, morphed texture).
MAX_OUTPUT_SIDE: int
#: Largest side of an image a kernel reads.
MAX_INPUT_SIDE: int

# --- preview renderer (rust/src/py/render.rs; wrapper in facers.render) ------------------------

RENDER_MAX_SIDE: int

def render_mesh(
    vertices: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    normals: NDArray[np.float32] | None,
    texture: NDArray[np.uint8] | None,
    uv: NDArray[np.float32] | None,
    uv_triangles: NDArray[np.uint32] | None,
    rotation: tuple[
        tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]
    ],
    translation: tuple[float, float, float],
    focal: float,
    principal: tuple[float, float],
    width: int,
    height: int,
    perspective: bool,
    near: float,
    light_direction: tuple[float, float, float],
    ambient: float,
    diffuse: float,
    background: tuple[int, int, int],
    base_color: tuple[int, int, int],
    cull_backfaces: bool,
    texture_b: NDArray[np.uint8] | None = None,
    uv_b: NDArray[np.float32] | None = None,
    uv_triangles_b: NDArray[np.uint32] | None = None,
    t: float = 0.0,
    specular: float = 0.0,
    shininess: int = 1,
    tinted: bool = False,
) -> tuple[NDArray[np.uint8], NDArray[np.float32], int]:
    """Z-buffered render: vertices (N, 3) float32, triangles (T, 3) uint32, normals (N, 3) or
    None, texture (H, W, C) uint8 with uv (M, 2) float32 (per vertex, or indexed by
    uv_triangles (T, 3) uint32), camera q = R p + t with orthographic or perspective projection
    (focal and principal in pixels), light direction in the camera frame; cull_backfaces skips
    triangles turning clockwise on screen; texture_b with uv_b (and uv_triangles_b) blends a second
    texture (same channel count) as (1 - t)·texture + t·texture_b before shading; specular > 0
    adds 255·specular·max(0, n·h)^shininess to each channel (h between the light and -z), or
    with tinted multiplies the colour by shade + specular·max(0, n·h)^shininess.
    Returns the (height, width, 3) uint8 image, the (height, width) float32 depth (inf where
    empty) and the number of triangles with an area on screen (0: nothing could be drawn). Sides
    at most MAX_OUTPUT_SIDE (else SizeError); vertices far outside the image are clipped, not
    dropped."""

def render_depth(
    vertices: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    rotation: tuple[
        tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]
    ],
    translation: tuple[float, float, float],
    focal: float,
    principal: tuple[float, float],
    width: int,
    height: int,
    perspective: bool,
    near: float,
) -> NDArray[np.float32]:
    """The (height, width) float32 depth map of render_mesh through the same camera (inf where
    empty; nothing culled), bit for bit, without the image or the shading. The same errors."""

# --- muscles (rust/src/py/muscle.rs; wrappers in facers.muscles) -------------------------------

MUSCLE_FIELDS: int

def muscle_displace(
    vertices: NDArray[np.float32],
    muscles: NDArray[np.float64],
    contractions: NDArray[np.float64],
    rule: str,
    midline: float = 0.0,
    sides: NDArray[np.float64] | None = None,
) -> NDArray[np.float32]:
    """Direct path: vertices (N, 3) float32, muscles (M, 10) float64 rows of skin, bone, rs, rf,
    zone_deg, k; contractions (M,) float64; rule "paper" or "simpleface"; midline δ ≥ 0 (muscles
    hand over to their mirror across |x| < δ; 0: not split); sides (M,) of -1, 0, 1 (None: the
    sign of each muscle's ends' mean x). Returns (N, 3)."""

def jaw_rotate(
    vertices: NDArray[np.float32],
    weights: NDArray[np.float32],
    pivot: tuple[float, float, float],
    angle_deg: float,
) -> NDArray[np.float32]:
    """Eq. 8: vertices (N, 3) float32, weights (N,) float32 in [0, 1]. Returns (N, 3)."""

@final
class MusclePlayer:
    """Precomputed unit-contraction fields; frames are sparse sums. Immutable, thread-safe."""

    def __new__(
        cls,
        vertices: NDArray[np.float32],
        muscles: NDArray[np.float64],
        rule: str,
        midline: float = 0.0,
        sides: NDArray[np.float64] | None = None,
    ) -> MusclePlayer: ...
    def frame(self, contractions: NDArray[np.float64]) -> NDArray[np.float32]:
        """A new (N, 3) float32 frame."""
    def frame_into(self, contractions: NDArray[np.float64], out: NDArray[np.float32]) -> None:
        """Writes the frame into out, a writeable C-contiguous (N, 3) float32 array."""
    def unit_field(self, index: int) -> NDArray[np.float32]:
        """The dense (N, 3) displacement of muscle index at contraction 1."""
    def muscle_nnz(self, index: int) -> int:
        """Number of vertices muscle index moves."""
    def base(self) -> NDArray[np.float32]:
        """The neutral vertices (N, 3) float32, a copy."""
    @property
    def n_vertices(self) -> int: ...
    @property
    def n_muscles(self) -> int: ...
    @property
    def nnz(self) -> int: ...

# --- texture morph (eq. 9), piecewise-affine warp, triangulation, an atlas's texels
# (rust/src/py/raster.rs) ---

def morph_texture(
    tex_a: NDArray[np.uint8],
    uv_a: NDArray[np.float32],
    tex_b: NDArray[np.uint8],
    uv_b: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    t: float,
    with_mask: bool = False,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_] | None]:
    """Eq. 9: textures (H, W, C) uint8 with uv (V, 2) float32 in [0, 1], triangles (T, 3)
    uint32, t in [0, 1]. Returns the texture of the interpolated size (at most MAX_OUTPUT_SIDE a
    side, else SizeError naming the larger texture) and, if with_mask, its coverage mask."""

def warp_piecewise_affine(
    image: NDArray[np.uint8],
    src_points: NDArray[np.float32],
    dst_points: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    width: int,
    height: int,
    fill: list[int],
    with_mask: bool = False,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_] | None]:
    """Piecewise-affine warp of image (H, W, C) uint8: src_points, dst_points (P, 2) float32
    pixels, triangles (T, 3) uint32, a width x height output (each at most MAX_OUTPUT_SIDE, else
    SizeError naming out_size), fill C bytes. Returns the image and, if with_mask, its mask."""

def triangulate(points: NDArray[np.float64], constraints: NDArray[np.uint32]) -> NDArray[np.int32]:
    """Constrained Delaunay: points (P, 2) float64, constraints (E, 2) uint32; (T, 3) int32."""

def texel_raster(
    uv: NDArray[np.float32], uv_triangles: NDArray[np.uint32], width: int, height: int
) -> tuple[NDArray[np.int64], NDArray[np.int32], NDArray[np.int32], NDArray[np.float32]]:
    """The texels of an atlas, uv (M, 2) float32, uv_triangles (T, 3) uint32 rows of uv, in a
    width x height texture (each 1..MAX_OUTPUT_SIDE): the covered texels' flat indices (K,)
    int64 (ascending), their uv triangles (K,) int32, its rows (K, 3) int32 and the texel
    centres' barycentric weights (K, 3) float32 (the renderer's coverage)."""

def interpolate_texels(
    values: NDArray[np.float32], rows: NDArray[np.int32], bary: NDArray[np.float32]
) -> NDArray[np.float32]:
    """Per-row values (M, C) float32 of a uv table interpolated at texels whose triangles' rows
    are rows (K, 3) int32 (each below M) with weights bary (K, 3) float32: (K, C) float32,
    v[r0]*b0 + v[r1]*b1 + v[r2]*b2 summed left to right in float32."""

def diffuse(
    indptr: NDArray[np.int32],
    indices: NDArray[np.int32],
    data: NDArray[np.float64],
    values: NDArray[np.float64],
    iterations: int,
) -> NDArray[np.float64]:
    """values (n, C) float64 after iterations products with the (n, n) CSR matrix (indptr
    (n + 1,) int32, indices (nnz,) int32, data (nnz,) float64): bit for bit scipy's
    step @ col repeated per column."""

def detail_band(image: NDArray[np.float32], blur: NDArray[np.float32]) -> NDArray[np.uint8]:
    """The detail band of image (H, W, C) float32 less its low-pass blur (same shape):
    round(image - blur + 128) (float32, half to even) saturated, (H, W, C) uint8."""

def texel_image(
    values: NDArray[np.float32], padding: NDArray[np.int64], height: int, width: int
) -> NDArray[np.uint8]:
    """The texture image (height, width, C) uint8 of per-texel values (K, C) float32: pixel i
    is texel padding[i] (padding (height * width,) int64, each below K) rounded half to even
    and saturated."""

def apply_gain(image: NDArray[np.uint8], gain: NDArray[np.float32]) -> NDArray[np.uint8]:
    """image (H, W, C) uint8 times gain (H, W) float32 (finite, >= 0; else NonFiniteError or
    InputError) per pixel, in float32, rounded half to even and saturated: (H, W, C) uint8, as
    OpenCV's convertScaleAbs(multiply(float32(image), merge([gain] * C)))."""

def encode_png(image: NDArray[np.uint8]) -> NDArray[np.uint8]:
    """The PNG file of image (H, W, C) uint8, C = 1-4 (grey, grey + alpha, RGB, RGBA): adaptive
    row filters, fdeflate's fast DEFLATE; (n,) uint8 bytes."""

# --- RBF interpolant (eq. 3; rust/src/py/rbf.rs) ---

def rbf_eval(
    points: NDArray[np.float64],
    centers: NDArray[np.float64],
    coeffs: NDArray[np.float64],
    affine: NDArray[np.float64],
    sigma: float,
    simd: str | None = None,
) -> NDArray[np.float64]:
    """Eq. 3 at (N, 3) points for (n, 3) centres, (n, k) coefficients and a (4, k) affine block
    (rows multiply [x, y, z, 1]), all C-contiguous float64; returns (N, k) float64. ``simd``
    forces "avx512", "avx2-fma" or "portable" (default: the best this CPU has)."""

def rbf_simd() -> str:
    """The instruction set ``rbf_eval`` uses by default on this CPU."""
