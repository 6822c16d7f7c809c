"""What the commands beyond the one-contact ``simulate`` import once the simulator's kernels are
compiled ahead of time: the p-contact simulate and verify, the sampled-data and the LuGre
methods import neither numba nor llvmlite, and compile no kernel, in a fresh process with an
empty numba cache (the first run after an install); a warm p-contact ``simulate --json`` also
stays clear of the heavy libraries, as the one-contact one does (``tests/cli/test_startup_imports.py``).

A plain-NumPy helper that the engines call from a kernel module (``_units.pack`` did) or a
kernel that the build does not export (the LuGre route's ``branch_g`` was one) runs on the JIT
module, which imports numba: these tests fail then. Like ``test_aot_coverage.py``, they need the
built module (``conftest.py``: skipped in the quick tier when it is not built).
"""
from __future__ import annotations

import json

import pytest

from tests.cli.test_startup_imports import HEAVY
from tests.verify.simulation.conftest import COMPILING, fresh_command, imported_modules

STAGE = "two-contact-stage-scenario"
#: the numba packages (llvmlite is numba's code generator)
NUMBA = ("numba", "llvmlite")


def _numba_free(proc, engine: str) -> list[str]:
    """The top-level packages of a finished ``-X importtime`` run, after checking that it ran
    the engine module ``engine`` (so the check saw the command's own imports), compiled no kernel
    and imported no numba."""
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    assert COMPILING not in proc.stderr, proc.stderr[-2000:]
    imported = imported_modules(proc)
    assert engine in imported, f"{engine} was not imported: the command did not run what it tests"
    top = sorted({m.split(".")[0] for m in imported})
    assert [m for m in top if m in NUMBA] == [], [m for m in imported if m.split(".")[0] in NUMBA][:5]
    return top


def test_a_warm_p_contact_simulate_json_imports_no_numba_and_none_of_the_heavy_libraries(built, tmp_path):
    """``simulate two-contact-stage-scenario --json`` twice in fresh processes (the second with
    the workbench cache warm): no numba, and, warm, none of the libraries of
    ``tests/cli/test_startup_imports.HEAVY`` nor scipy (numba's JIT would import scipy)."""
    _, env = built
    args = ["simulate", STAGE, "--json"]
    first = fresh_command(args, env, tmp_path, ("-X", "importtime"))
    _numba_free(first, "workbench.verify.simulation.multi")
    proc = fresh_command(args, env, tmp_path, ("-X", "importtime"))
    top = _numba_free(proc, "workbench.verify.simulation.multi")
    assert json.loads(proc.stdout)["status"] == "completed"
    assert [m for m in HEAVY + ("scipy",) if m in top] == []


@pytest.mark.parametrize("args, engine", [
    (["verify", STAGE, "--json"], "workbench.verify.simulation.multi"),
    (["simulate", "thesis-6.5-rotating-arm", "--method", "sampled", "--json"],
     "workbench.verify.simulation.sampled"),
    # the p-contact runs (the sampled loop: its unit encoding on the compiled module) over a short
    # horizon: a run compiles and imports, if anything, in its first steps
    (["simulate", STAGE, "--method", "sampled", "--t-end", "0.2", "--json"], "workbench.verify.simulation.sampled"),
    (["simulate", "thesis-6.5-rotating-arm", "--method", "lugre", "--json"], "workbench.verify.simulation.lugre"),
    (["simulate", STAGE, "--method", "lugre", "--t-end", "1", "--json"], "workbench.verify.simulation.lugre"),
], ids=["p-contact-verify", "sampled", "p-contact-sampled", "lugre", "p-contact-lugre"])
def test_the_command_imports_no_numba_and_compiles_nothing(built, tmp_path, args, engine):
    """In a fresh process with an empty numba cache: the command runs its engine on the compiled
    module, compiles no kernel and imports no numba. (These routes resolve the scenario again,
    so they import sympy and, for the stage, python-control; only numba is checked here.)"""
    _, env = built
    _numba_free(fresh_command(args, env, tmp_path, ("-X", "importtime")), engine)
