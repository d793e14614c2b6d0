"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

import numpy as np
from numpy.typing import NDArray

__version__: str
SUBPIXEL_BITS: int

# wt/raster: texture morph (eq. 9), piecewise-affine warp, triangulation (rust/src/py/raster.rs).
def morph_texture(
    tex_a: NDArray[np.uint8],
    uv_a: NDArray[np.float32],
    tex_b: NDArray[np.uint8],
    uv_b: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    t: float,
    with_mask: bool = False,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_] | None]: ...
def warp_piecewise_affine(
    image: NDArray[np.uint8],
    src_points: NDArray[np.float32],
    dst_points: NDArray[np.float32],
    triangles: NDArray[np.uint32],
    width: int,
    height: int,
    fill: list[int],
    with_mask: bool = False,
) -> tuple[NDArray[np.uint8], NDArray[np.bool_] | None]: ...
def triangulate(
    points: NDArray[np.float64], constraints: NDArray[np.uint32]
) -> NDArray[np.int32]: ...
