"""The package imports, exposes its version and a single error hierarchy."""

import facers
from facers import errors


def test_version_comes_from_the_rust_core() -> None:
    assert facers.__version__ == facers._core.__version__
    assert facers.__version__.count(".") == 2


def test_every_error_is_a_facers_error() -> None:
    for name in errors.__all__:
        cls = getattr(errors, name)
        assert issubclass(cls, facers.FacersError)
    assert issubclass(facers.InputError, ValueError)
    assert issubclass(facers.FacersIOError, OSError)
    assert issubclass(facers.IndexRangeError, IndexError)


def test_public_api_is_importable() -> None:
    for name in facers.__all__:
        assert getattr(facers, name) is not None, name
    assert list(facers.PRESETS) == ["happy", "angry", "surprise", "sad", "fear", "disgust"]
