"""Lazy public names for package ``__init__`` modules (PEP 562 module ``__getattr__``).

Hand-written (no library code). A package lists ``name → submodule``; the submodule is imported
on first access of the name, so ``import workbench`` and the CLI's start-up do not pay for
cvxpy, sympy, numba, dask or matplotlib.
"""
from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any


def lazy_exports(package: str, names: Mapping[str, str],
                 namespace: dict[str, Any]) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` exporting ``names`` (name → module path,
    relative to ``package`` when it starts with a dot). Each value is cached in ``namespace``."""

    def __getattr__(name: str) -> Any:
        mod = names.get(name)
        if mod is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(mod, package), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(names))

    return __getattr__, __dir__
