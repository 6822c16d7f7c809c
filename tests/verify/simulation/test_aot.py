"""The simulator's kernels compiled ahead of time (``verify.simulation.aot``): the same
trajectories as the JIT kernels, bit for bit, and never a stale module.

The bit-identity tests need the built module: ``make install`` builds it (``aot_build``); in the
full tier (``--all``) a missing module is built here, into a temporary folder (a few minutes).
"""
from __future__ import annotations

import importlib
import importlib.machinery
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from workbench.verify.simulation import aot

#: the checkout whose workbench this process imports (put on the subprocesses' PYTHONPATH)
ROOT = pathlib.Path(aot.__file__).resolve().parents[3]
SUFFIX = importlib.machinery.EXTENSION_SUFFIXES[0]


def _fresh_process(code: str, env: dict[str, str]) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                          env=os.environ | {"PYTHONPATH": str(ROOT)} | env)


@pytest.fixture(scope="module")
def compiled(built):
    """The AOTKernels of the built module (tests/verify/simulation/conftest.py)."""
    return built[0]


def _jit():
    return aot.jit_kernels()


def _assert_same(a, b) -> None:
    """Bit-identical trajectories: the same points, states, modes, events and final state
    (np.array_equal: exact equality, no tolerance; the two run the same compiled code of the
    same source with the same (numpy) error model)."""
    assert a.status == b.status
    for name in ("t", "z", "modes", "final_state"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y), name
    assert np.array_equal(a.zdot, b.zdot)
    assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
    if a.monodromy is None:
        assert b.monodromy is None
    else:
        assert np.array_equal(a.monodromy, b.monodromy)


@pytest.mark.parametrize("scenario", ["thesis-7.5-inexact", "thesis-6.5-rotating-arm", "thesis-4.4-rotating-arm"])
def test_compiled_and_jit_trajectories_are_bit_identical(compiled, scenario):
    """A built-in scenario simulated over its horizon on the compiled module and on the JIT
    kernels gives the same trajectory to the last bit; so does a flow with the sensitivity
    matrix (the monodromy matrix the shooting uses)."""
    from workbench.pipeline import simulate_setup
    from workbench.verify.simulation.simulator import flow, simulate

    setup = simulate_setup(scenario)
    runs = {}
    compiled.fallbacks.clear()
    for label, kern in (("aot", compiled), ("jit", _jit())):
        with aot.use(kern):
            traj = simulate(setup.loop, setup.z0, setup.t_end)
            _, _, fl = flow(setup.loop, setup.z0, min(setup.t_end, 2.0), sensitivity=True)
            forces = setup.loop.forces_along(traj.z, traj.modes)
        runs[label] = (traj, fl, forces)
    assert compiled.fallbacks == {}, "calls of the compiled run went to the JIT kernels"
    assert len(runs["aot"][0].events) > 0, "the scenario's run has no event: a weak comparison"
    _assert_same(runs["aot"][0], runs["jit"][0])
    _assert_same(runs["aot"][1], runs["jit"][1])
    for x, y in zip(runs["aot"][2], runs["jit"][2]):
        assert np.array_equal(x, y)


def test_the_compiled_kernels_are_those_the_engines_call(compiled):
    """Every kernel the engine modules call is exported with at least one signature, and a call
    with argument types that were not exported runs on the JIT (same result)."""
    from workbench.verify.simulation.aot_build import engine_calls

    exported = {n for n in engine_calls() if callable(compiled.__dict__.get(n))}
    assert {"run_chunk", "initial_modes_p", "pack"} <= exported
    P = np.ascontiguousarray(np.zeros((2, 6)))
    P[0, 1] = P[1, 1] = 0.3          # column FC of a Coulomb law, both directions
    P.setflags(write=False)          # as the friction rows of a (frozen) ClosedLoop
    a = compiled.branch_g0(P, 0)
    assert compiled.fallbacks.get("branch_g0", 0) == 0
    b = compiled.branch_g0(np.asfortranarray(P), np.int32(0))   # not an exported signature
    assert compiled.fallbacks.get("branch_g0", 0) == 1
    assert a == b == _jit().branch_g0(P, 0)


def _fake_module(folder: pathlib.Path, digest: str, exports: dict | None = None) -> None:
    name = aot.module_name(digest)
    exports = {"pack": [["pack__0", [], f"{name}_pack__0"]]} if exports is None else exports
    (folder / f"{name}.json").write_text(json.dumps({"digest": digest, "exports": exports, "constants": {}}))
    (folder / f"{name}_pack__0{SUFFIX}").write_bytes(b"\x7fELF not really a module")


def test_a_stale_or_damaged_module_is_never_loaded(tmp_path, monkeypatch):
    """A module built from other kernel sources (another digest in its name), a manifest whose
    digest is not its name's, and a damaged extension file: none is loaded; each names why."""
    monkeypatch.setenv(aot.ENV_DIR, str(tmp_path))
    monkeypatch.delenv(aot.ENV_SWITCH, raising=False)
    _fake_module(tmp_path, "0" * 20)
    found, why = aot.load_compiled()
    assert found is None and "stale" in why
    digest = aot.source_digest()
    name = aot.module_name(digest)
    (tmp_path / f"{name}.json").write_text(json.dumps({"digest": "1" * 20, "exports": {}, "constants": {}}))
    found, why = aot.load_compiled()
    assert found is None and "stale" in why
    _fake_module(tmp_path, digest)
    found, why = aot.load_compiled()
    assert found is None and "failed to load" in why


def test_the_digest_follows_the_kernel_sources(tmp_path, monkeypatch):
    """A change of one byte of a kernel source changes the digest (so the module's name): a
    module built before the change is stale."""
    before = aot.source_digest()
    src = tmp_path / "_kernels.py"
    src.write_text(pathlib.Path(aot.__file__).with_name("_kernels.py").read_text() + "\n")
    real = aot._sources

    monkeypatch.setattr(aot, "_sources", lambda: [src if p.name == "_kernels.py" else p for p in real()])
    assert aot.source_digest() != before


def test_the_fallback_is_the_jit_with_one_notice_line(tmp_path):
    """In a fresh process with a stale module in the folder: the engines get the JIT module and
    stderr has exactly one warning line naming why; with WORKBENCH_AOT=0, or with a folder where
    nothing was built (and stderr not a terminal), no line at all."""
    _fake_module(tmp_path, "0" * 20)
    code = ("from workbench.verify.simulation import simulator, aot\n"
            "print(simulator.K.__name__, aot.status())\n")
    proc = _fresh_process(code, {aot.ENV_DIR: str(tmp_path), aot.ENV_SWITCH: "1"})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("workbench.verify.simulation._kernels ")
    warnings = [ln for ln in proc.stderr.splitlines() if ln.startswith("warning: ")]
    assert len(warnings) == 1 and "stale" in warnings[0] and "JIT" in warnings[0], proc.stderr
    proc = _fresh_process(code, {aot.ENV_DIR: str(tmp_path), aot.ENV_SWITCH: "0"})
    assert proc.returncode == 0 and "warning:" not in proc.stderr, proc.stderr
    empty = tmp_path / "empty"       # never built: as before any build (a line on a terminal only)
    empty.mkdir()
    proc = _fresh_process(code, {aot.ENV_DIR: str(empty), aot.ENV_SWITCH: "1"})
    assert proc.returncode == 0 and "not built" in proc.stdout and "warning:" not in proc.stderr, proc.stderr


def test_a_fresh_module_keeps_numba_out_of_the_simulate_path(compiled):
    """``workbench simulate --json`` of a built-in scenario in a fresh process with the built
    module: numba and llvmlite are never imported (``python -X importtime``)."""
    env = {aot.ENV_SWITCH: "1"}
    if os.environ.get(aot.ENV_DIR):
        env[aot.ENV_DIR] = os.environ[aot.ENV_DIR]
    proc = subprocess.run([sys.executable, "-X", "importtime", "-m", "workbench.cli", "simulate",
                           "thesis-7.5-inexact", "--json"], capture_output=True, text=True, timeout=300,
                          env=os.environ | {"PYTHONPATH": str(ROOT)} | env)
    assert proc.returncode == 0, proc.stderr[-2000:]
    imported = [ln.rsplit("|", 1)[-1].strip() for ln in proc.stderr.splitlines() if ln.startswith("import time:")]
    assert "workbench.verify.simulation.simulator" in imported
    assert not [m for m in imported if m.split(".")[0] in ("numba", "llvmlite")]
    assert json.loads(proc.stdout)
