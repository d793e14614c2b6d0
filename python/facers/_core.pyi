"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

import numpy as np
from numpy.typing import NDArray

__version__: str
SUBPIXEL_BITS: int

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
