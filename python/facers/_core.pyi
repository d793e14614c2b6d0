"""Type stubs of ``facers._core``, the Rust extension. Use the wrappers in ``facers``: they coerce
and validate inputs; these functions expect exactly the dtypes and shapes stated."""

from typing import final

import numpy as np
from numpy.typing import NDArray

__version__: str
SUBPIXEL_BITS: int

# --- muscles (rust/src/py/muscle.rs; wrappers in facers.muscles) -------------------------------

MUSCLE_FIELDS: int

def muscle_displace(
    vertices: NDArray[np.float32],
    muscles: NDArray[np.float64],
    contractions: NDArray[np.float64],
    rule: str,
) -> NDArray[np.float32]:
    """Direct path: vertices (N, 3) float32, muscles (M, 10) float64 rows of skin, bone, rs, rf,
    zone_deg, k; contractions (M,) float64; rule "paper" or "simpleface". Returns (N, 3)."""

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
        cls, vertices: NDArray[np.float32], muscles: NDArray[np.float64], rule: str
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
