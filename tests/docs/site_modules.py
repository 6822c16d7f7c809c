"""The documentation site's scripts (docs/site/*.py are not a package) loaded for the tests."""
from __future__ import annotations

import importlib.util
import pathlib
from types import ModuleType

ROOT = pathlib.Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "site"


def load(name: str) -> ModuleType:
    """``docs/site/<name>.py`` as a module (a fresh one per call)."""
    spec = importlib.util.spec_from_file_location(f"_workbench_site_{name}", SITE / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module
