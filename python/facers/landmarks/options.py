"""The regression's stages and :func:`train`'s options."""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import InputError

# --------------------------------------------------------------------------------------------
# Options


@dataclass(frozen=True)
class Stage:
    """One regression stage: the canonical frame's resolution and the descriptor's cells.

    Attributes
    ----------
    resolution : float
        Pixels per inter-pupil distance of the canonical frame the features are computed in.
    cell : float
        Side of a descriptor cell, in inter-pupil distances.
    grid : int
        Cells per side of a point's descriptor (``grid`` × ``grid`` cells of 8 orientations).
    """

    resolution: float
    cell: float
    grid: int = 3


#: Coarse to fine: the first stage's descriptor spans 0.45 inter-pupil distances round each
#: point (the start's error is up to ~0.15), the last one's 0.15 at 2.5 times the resolution.
STAGES: tuple[Stage, ...] = (
    Stage(40.0, 0.15, 3),
    Stage(50.0, 0.11, 3),
    Stage(64.0, 0.08, 3),
    Stage(80.0, 0.065, 3),
    Stage(100.0, 0.05, 3),
)


@dataclass(frozen=True)
class TrainOptions:
    """How :func:`train` builds a model (``starts``, ``components``, ``ridge`` and the stages'
    ``grid`` chosen by 5-fold cross-validation over FRLL's 50 people; figures in the report of
    the commit that set them).

    Attributes
    ----------
    stages : tuple of Stage
        The cascade (:data:`STAGES`).
    starts : int
        Perturbed start shapes per training photo (and per mirrored copy).
    mirror : bool
        Also train on every photo mirrored (left and right points exchanged).
    ridge : float
        The ridge penalty, relative to the mean squared norm of a sample's features.
    components : int
        Principal directions of the training steps each stage predicts (at most).
    start_spread : float
        The start perturbations' spread relative to the face box's measured error.
    seed : int
        Seed of the perturbations (training is deterministic).
    """

    stages: tuple[Stage, ...] = STAGES
    starts: int = 32
    mirror: bool = True
    ridge: float = 0.05
    components: int = 80
    start_spread: float = 1.5
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.stages:
            raise InputError("stages: expected at least one Stage")
        for s in self.stages:
            if not (s.resolution > 0 and s.cell > 0 and s.grid >= 1):
                raise InputError(f"stages: resolution, cell and grid must be > 0, got {s}")
        if self.starts < 1:
            raise InputError(f"starts: expected >= 1, got {self.starts}")
        if not self.ridge > 0:
            raise InputError(f"ridge: expected > 0, got {self.ridge}")
        if self.components < 1:
            raise InputError(f"components: expected >= 1, got {self.components}")
        if not self.start_spread >= 0:
            raise InputError(f"start_spread: expected >= 0, got {self.start_spread}")
