"""What a warm ``workbench simulate --json`` imports: the interpreter, NumPy, typer and the
simulate path of the workbench, nothing of the heavy libraries the other commands use. Warm: the
workbench's content-keyed cache (``workbench.cache``) holds the scenario's simulation set-up, as
after any first run; the cold first run parses the scenario with sympy.

Each library below costs a sizeable part of the start-up budget of ``simulate --json``
(``docs/ARCHITECTURE.md``, "Start-up"); an import that slips into the path (a module-level
``import scipy`` in a module the simulator imports, a typer release that validates its options
through pydantic) fails here, in a fresh process, instead of showing up only in ``make bench``.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]

#: never imported by a warm ``simulate --json`` of a one-contact built-in scenario: the symbolic
#: layer (sympy: the set-up comes from the cache, not from parsing the scenario), the LMI layer
#: (cvxpy, casadi, control), plots and tables (matplotlib, pandas, pyarrow, rich: ``--json``
#: renders no report), the sweep's scheduler (dask, distributed) and the option validation
#: of typer 0.29 (pydantic)
HEAVY = ("pydantic", "pydantic_core", "sympy", "cvxpy", "casadi", "control", "matplotlib", "pandas",
         "pyarrow", "rich", "dask", "distributed")


def _imported(*args: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    """(process, top-level packages it imported) of ``workbench ARGS`` in a fresh interpreter."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    env = os.environ | {"PYTHONPATH": path}
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "workbench.cli", *args],
                          capture_output=True, text=True, timeout=600, env=env)
    names = [ln.rsplit("|", 1)[-1].strip() for ln in proc.stderr.splitlines() if ln.startswith("import time:")]
    return proc, sorted({n.split(".")[0] for n in names})


def test_simulate_json_imports_none_of_the_heavy_libraries():
    args = ("simulate", "thesis-7.5-inexact", "--json")
    first, _ = _imported(*args)               # fills the cache (the test session's folder)
    assert first.returncode == 0, first.stderr[-2000:]
    proc, top = _imported(*args)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert json.loads(proc.stdout)["status"] == "completed"
    assert "numpy" in top and "workbench" in top      # the check saw the command's imports
    assert [m for m in HEAVY if m in top] == []
    if "numba" not in top:
        # scipy is imported by numba's JIT itself (no compiled kernel module built): only the
        # compiled path is free of it
        assert "scipy" not in top


def test_the_command_line_parser_imports_no_validation_layer():
    """Parsing the command line (``--help`` of a command builds every command's parameters)
    imports neither pydantic nor NumPy's heavier neighbours."""
    proc, top = _imported("simulate", "--help")
    assert proc.returncode == 0 and "--t-end" in proc.stdout, proc.stderr[-2000:]
    assert [m for m in HEAVY if m in top and m != "rich"] == []
