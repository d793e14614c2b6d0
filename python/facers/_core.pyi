"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

import numpy as np
from numpy.typing import NDArray

__version__: str
SUBPIXEL_BITS: int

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
) -> tuple[NDArray[np.uint8], NDArray[np.float32]]:
    """Z-buffered render: vertices (N, 3) float32, triangles (T, 3) uint32, normals (N, 3) or
    None, texture (H, W, C) uint8 with uv (M, 2) float32 (per vertex, or indexed by
    uv_triangles (T, 3) uint32), camera q = R p + t with orthographic or perspective projection
    (focal and principal in pixels), light direction in the camera frame; cull_backfaces skips
    triangles turning clockwise on screen. Returns the
    (height, width, 3) uint8 image and (height, width) float32 depth (inf where empty)."""
