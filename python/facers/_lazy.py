"""A package's public names imported on first use (a module ``__getattr__``, PEP 562).

``__getattr__, __dir__ = lazy_names(__name__, {"Fit": "graph", ...})`` in a package's
``__init__``: naming ``package.Fit`` imports ``package.graph`` then and keeps its ``Fit``; a
submodule not imported yet is imported when named (``facers.fit.photos`` after ``import
facers``). The names are imported for type checkers under ``if TYPE_CHECKING:``.
"""

from __future__ import annotations

import importlib
import sys
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_names"]


def lazy_names(
    package: str, names: Mapping[str, str]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """The ``__getattr__`` and ``__dir__`` of ``package`` whose public ``names`` (name ->
    submodule) are imported on first use."""

    def __getattr__(name: str) -> Any:
        module = names.get(name)
        if module is None:
            if not name.startswith("__"):
                try:
                    return importlib.import_module(f".{name}", package)
                except ModuleNotFoundError as exc:
                    if exc.name != f"{package}.{name}":
                        raise
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f".{module}", package), name)
        vars(sys.modules[package])[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(names))

    return __getattr__, __dir__
