"""The public face: curated, lazy ``__all__`` of the top level and of each package,
every public name documented, and the entry points' Examples run as doctests here (in CI)."""
from __future__ import annotations

import doctest
import importlib
import inspect
import subprocess
import sys

import pytest

PACKAGES = ["workbench", "workbench.models", "workbench.verify", "workbench.synthesis"]
#: Modules whose docstring Examples are run (kept fast: together a few seconds warm).
DOCTESTED = ["workbench", "workbench.models", "workbench.verify", "workbench.errors",
             "workbench.models.friction", "workbench.models.structures"]
HEAVY = ("numpy", "sympy", "numba", "cvxpy", "dask", "distributed", "matplotlib", "scipy", "pyarrow")


@pytest.mark.parametrize("package", PACKAGES)
def test_every_public_name_resolves_and_is_documented(package):
    pkg = importlib.import_module(package)
    assert pkg.__doc__ and pkg.__all__
    undocumented = []
    for name in pkg.__all__:
        if name == "__version__":
            continue
        obj = getattr(pkg, name)  # resolves the lazy export
        if inspect.isclass(obj) or inspect.isfunction(obj) or inspect.isbuiltin(obj):
            own = obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__
            if not (own and own.strip()):
                undocumented.append(name)
        else:  # a constant: documented by a ``#:`` comment in its home module, or by name in
            # the package's or the home module's docstring
            table = getattr(pkg, "_EXPORTS", None) or getattr(pkg, "_LAZY", {})
            mod = table[name]
            home = importlib.import_module(mod if mod.startswith("workbench") else f".{mod}", package)
            src = inspect.getsource(home)
            if not (name in (pkg.__doc__ or "") or name in (home.__doc__ or "")
                    or any(line.startswith("#:") and f"{name}" in nxt
                           for line, nxt in zip(src.splitlines(), src.splitlines()[1:]))):
                undocumented.append(name)
    assert not undocumented, undocumented


@pytest.mark.parametrize("module", DOCTESTED)
def test_examples_run(module):
    mod = importlib.import_module(module)
    result = doctest.testmod(mod, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE,
                             verbose=False, report=True)
    assert result.attempted > 0, f"{module} has no Examples"
    assert result.failed == 0, f"{result.failed} of {result.attempted} examples failed in {module}"


def test_importing_the_packages_loads_nothing_heavy():
    """The CLI's start-up budget: the public faces are lazy."""
    code = ("import sys, workbench, workbench.models, workbench.verify, workbench.synthesis; "
            f"print(sorted(m for m in {HEAVY!r} if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout
