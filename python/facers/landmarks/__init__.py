"""Learned front-face landmarks: a cascaded shape regression shipped inside the package.

Modules: ``template`` (the FRL points), ``options`` (stages, :class:`TrainOptions`), ``features``
(geometry, descriptors), ``detector`` (:class:`LandmarkDetector`), ``training`` (:func:`train`,
the FRL readers), ``cli`` (``python -m facers.landmarks``).

The detector finds 90 points of the FRL template (Psychomorph/WebMorph, the template of the Face
Research Lab London Set's hand-placed ``.tem`` files) on a frontal photo: the pupils, the eyes'
corners and lids, the brows, the nose's wings and subnasale, the lips' outer and inner lines and
the face's outline from the temples round the chin (:data:`CONTOURS`; :data:`POINTS` gives each
name's template index). Among them are :data:`facers.fit.keypoints.FRONT_POINTS`' eye corners,
mouth corners, ``nose_tip`` (the subnasale) and ``chin`` (the menton); the skull top is not in
the template (its top is the hair's), and the cheeks, the face's edge at the row between nose and
mouth, are read off the predicted outline (:func:`cheeks`).

Method: the Supervised Descent Method (Xiong & De la Torre 2013). From a start shape placed in
OpenCV's Haar face box, each of :data:`STAGES` stages maps SIFT-like descriptors at the current
points to a shape update: the photo is warped into a canonical frame by the similarity that
takes the current shape onto the mean shape (inter-pupil distance 1, eyes level), gradient
orientations (8 signed bins) are pooled into a 3 × 3 grid of cells round every point, and a ridge
regression on them predicts the step, restricted to the principal directions of the training
steps. Trained on FRLL's 50 people, mirrored, with 32 perturbed starts and photometric changes
per photo (1–2 CPU-minutes; 2.3 MB of int8 weights). Its error by cross-validation, on
people it was not trained on, is measured in ``benches/eval_landmarks.py`` (the points alone:
the eight points of issue 17 a mean 2.26 % of the inter-pupil distance over FRLL-50's 50 people,
worst 099 4.1, 092 3.8, 005 3.8; the chin 3.6, the outline 6.8, the brows 4.3–4.8; the heuristic
detector 4.77 %) and ``benches/eval_landmarks_fit.py`` (the fitted face's landmarks with
:class:`LearnedDetector`, figures in its docstring). A
regression cascade has no confidence of its own; :meth:`LandmarkDetector.detect_spread` runs it
from several starts and gives each point's spread, which ranks people by their error (Spearman
ρ 0.55 between a person's spread and error over the eight points, 5-fold cross-validation) but
single points barely (ρ −0.03–0.46 per point, the mouth corners' and the chin's the highest);
the median of the starts was no more accurate than the first start. A face the
cascade misses (rolled by 20° or more) is looked for in the photo turned by :data:`ROLL_TRIES`,
and a face found rolled is detected again from a start turned like it.

In the fit: :class:`LearnedDetector` (:mod:`facers.landmarks_fit`; ``detector=LearnedDetector()``
or ``facers fit --detector learned``) takes the front photo's eye corners, mouth corners,
subnasale and chin from the model, with their own smoothing λ (``learned_keypoints``).

The shipped model (``data/frl_landmarks.npz``) is regenerated from the FRLL photos with::

    python -m facers.landmarks train ../shared/faces/frll50 -o python/facers/data/frl_landmarks.npz

It is derived from the Face Research Lab London Set (Lisa DeBruine and Benedict Jones,
https://doi.org/10.6084/m9.figshare.5047666.v5), licensed CC BY 4.0, which allows any use,
commercial too, with this attribution (also in the model's ``meta["data"]``).

Conventions: points are ``(col, row)`` in the photo's pixels (the centre of pixel (i, j) at
(i, j), as OpenCV); ``right_*`` and ``left_*`` are the subject's own sides (the subject's right
eye is on the image's left).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from .._lazy import lazy_names
from ..landmarks_fit import DEFAULT_MODEL, FIT_POINTS, LearnedDetector
from .detector import (
    LandmarkDetector,
    LandmarkModelError,
    cheeks,
    outline_column,
)
from .detector import _check_box as _check_box
from .detector import _Regressor as _Regressor
from .features import _BINS as _BINS
from .features import _CLIP as _CLIP
from .features import _apply as _apply
from .features import _descriptors as _descriptors
from .features import _features as _features
from .features import _grid_offsets as _grid_offsets
from .features import _invert as _invert
from .features import _orientation_channels as _orientation_channels
from .features import _Photometric as _Photometric
from .features import _Pyramid as _Pyramid
from .features import _similarity as _similarity
from .options import (
    STAGES,
    Stage,
    TrainOptions,
)
from .template import _CONTOUR_INDICES as _CONTOUR_INDICES
from .template import _INDEX as _INDEX
from .template import _KEYPOINT_NAMES as _KEYPOINT_NAMES
from .template import _MIRROR as _MIRROR
from .template import _NAMES as _NAMES
from .template import _PUPILS as _PUPILS
from .template import _TEM as _TEM
from .template import (
    CONTOURS,
    MODEL_FORMAT,
    POINTS,
    ROLL_RESTART_DEG,
    ROLL_TRIES,
)
from .template import MODEL_VERSION as MODEL_VERSION
from .template import _mirror_name as _mirror_name
from .template import _point_names as _point_names

if TYPE_CHECKING:
    from .cli import main
    from .training import _box_offsets as _box_offsets
    from .training import _canonical as _canonical
    from .training import _cropped as _cropped
    from .training import _iod_error as _iod_error
    from .training import _mean_shape as _mean_shape
    from .training import _options_json as _options_json
    from .training import _ridge as _ridge
    from .training import load_frl_folder, read_tem, train

#: Names of the training and the command line, imported on first use (a fit needs neither).
_TRAINING = (
    "_box_offsets", "_canonical", "_cropped", "_iod_error", "_mean_shape", "_options_json",
    "_ridge", "load_frl_folder", "read_tem", "train",
)  # fmt: skip
_LAZY = {"main": "cli", **dict.fromkeys(_TRAINING, "training")}


__getattr__, __dir__ = lazy_names(__name__, _LAZY)


__all__ = [
    "CONTOURS",
    "DEFAULT_MODEL",
    "FIT_POINTS",
    "MODEL_FORMAT",
    "POINTS",
    "ROLL_RESTART_DEG",
    "ROLL_TRIES",
    "STAGES",
    "LandmarkDetector",
    "LandmarkModelError",
    "LearnedDetector",
    "Stage",
    "TrainOptions",
    "cheeks",
    "load_frl_folder",
    "main",
    "outline_column",
    "read_tem",
    "train",
]
