"""Every ``__all__`` in the package resolves: each module or package of ``workbench/`` that
declares one is imported, and every name it lists exists there (a lazy export is resolved, so
its target module is imported too), is a string and is listed once.

The modules are found from the source (a module-level ``__all__ = …`` assignment), so a new
module is checked without being added here.
"""
from __future__ import annotations

import ast
import importlib
import pathlib

import pytest

import workbench

ROOT = pathlib.Path(workbench.__file__).parent


def _module_name(path: pathlib.Path) -> str:
    parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _declares_all(path: pathlib.Path) -> bool:
    for node in ast.parse(path.read_text()).body:
        targets = node.targets if isinstance(node, ast.Assign) else [node.target] if isinstance(node, ast.AnnAssign) else []
        if any(isinstance(t, ast.Name) and t.id == "__all__" for t in targets):
            return True
    return False


MODULES = sorted(_module_name(p) for p in ROOT.rglob("*.py") if _declares_all(p))


def test_the_packages_and_their_subpackages_are_all_found():
    # the scan itself: the top level, every subpackage and a plain module are among them
    expected = {"workbench", "workbench.models", "workbench.models.library", "workbench.synthesis",
                "workbench.verify", "workbench.verify.simulation", "workbench.verify.equilibria",
                "workbench.verify.orbits", "workbench.identify", "workbench.errors"}
    assert expected <= set(MODULES), sorted(expected - set(MODULES))


@pytest.mark.parametrize("name", MODULES)
def test_every_name_in_all_resolves(name):
    mod = importlib.import_module(name)
    names = list(mod.__all__)
    assert all(isinstance(n, str) for n in names), f"{name}.__all__ holds a non-string"
    repeated = sorted({n for n in names if names.count(n) > 1})
    assert not repeated, f"{name}.__all__ lists {repeated} more than once"
    missing = []
    for n in names:
        try:
            getattr(mod, n)
        except (AttributeError, ImportError) as exc:
            missing.append(f"{n}: {exc}")
    assert not missing, f"{name}.__all__ names what it does not have: {missing}"
