"""What the compiled (ahead-of-time) kernels cover beyond the one-contact simulate path: every
kernel the engines call from Python, the p-contact event loop and unit encoding, the sampled-data
driver, the LuGre plant's friction branches, the kernels the equilibrium sets and the hybrid
boundary-value problem call; the same results as the JIT kernels, bit for bit, and no kernel
compiled by the main job once the module is built (the other commands:
``test_aot_startup_imports.py``).

Like ``test_aot.py``: the tests that need the built module skip in the quick tier when it is
not built (``make install`` builds it), and build it into a temporary folder in the full tier.
"""
from __future__ import annotations

import pathlib

import numpy as np
import pytest

from tests.verify.simulation.conftest import COMPILING, fresh_command, imported_modules
from workbench.verify.simulation import aot


def _same(a, b) -> None:
    """Bit-identical trajectories (np.array_equal: no tolerance; the compiled module links the
    machine code of the very kernels the JIT compiled, with the same numpy error model)."""
    assert a.status == b.status
    for name in ("t", "z", "modes", "final_state", "zdot"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and np.array_equal(x, y), name
    assert [(e.t, e.kind) for e in a.events] == [(e.t, e.kind) for e in b.events]
    if a.monodromy is None:
        assert b.monodromy is None
    else:
        assert np.array_equal(a.monodromy, b.monodromy)


def _both(compiled, run):
    """``run()`` on the compiled kernels (asserting that no call went to the JIT) and on the JIT."""
    compiled.fallbacks.clear()
    with aot.use(compiled):
        a = run()
    assert compiled.fallbacks == {}, f"calls of the compiled run went to the JIT kernels: {compiled.fallbacks}"
    with aot.use(aot.jit_kernels()):
        b = run()
    return a, b


def test_every_kernel_group_source_is_in_the_digest():
    """The freshness rule covers every module whose kernels the build exports: a change of any
    of them changes the digest, so the module's name."""
    import importlib

    sources = {p.resolve() for p in aot._sources()}
    for group, modules in aot.GROUPS.items():
        for name in modules:
            path = pathlib.Path(importlib.util.find_spec(name).origin).resolve()
            assert path in sources, f"{name} (group {group}) is not in the digest"


def test_every_kernel_the_engines_call_is_exported(built):
    """Every ``K.<name>(...)``, ``KM.<name>(...)`` and ``SK.<name>(...)`` call of the engine
    modules (read from their source, ``aot_build.engine_calls``) has a compiled signature in the
    built module: a kernel the build's warm-up never calls would run on the JIT, so the command
    using it would import numba and compile it on its first run (the LuGre plant's ``branch_g``
    was one)."""
    from workbench.verify.simulation.aot_build import engine_calls

    compiled, _ = built
    for group in aot.GROUPS:
        calls = engine_calls(group)
        kernels = compiled.group(group)
        missing = [n for n in calls if not callable(kernels.__dict__.get(n))]
        assert calls and missing == [], f"group {group}: {missing} not exported"
    assert "branch_g" in engine_calls("kernels")      # the LuGre route is among the engines read


def test_every_name_the_engines_take_from_the_kernels_is_in_the_compiled_module(built):
    """Every ``<alias>.<name>`` the engine modules read from a kernel namespace (calls,
    constants, references; ``aot.ALIASES``) is in the built module's namespace of that group: a
    name that is not (a plain Python helper of a kernel module, as ``_units.pack`` was, or a
    kernel passed without a call) would be taken from the JIT module, importing numba."""
    import ast
    import importlib.util

    compiled, _ = built
    by_alias = {alias: group for group, aliases in aot.ALIASES.items() for alias in aliases}
    own = {"group", "fallbacks", "compile_seconds", "group_name", "digest"}   # AOTKernels' own
    missing, seen = [], 0
    for mod in aot.engine_modules():
        tree = ast.parse(pathlib.Path(importlib.util.find_spec(mod).origin).read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                    and node.value.id in by_alias and node.attr not in own):
                seen += 1
                if node.attr not in compiled.group(by_alias[node.value.id]).__dict__:
                    missing.append(f"{mod}:{node.lineno} {node.value.id}.{node.attr}")
    assert seen > 100, seen          # the engines were read (they use hundreds of such names)
    assert missing == []


def test_lugre_runs_are_bit_identical(built):
    """The LuGre plant (its right-hand side calls the friction branches ``branch_g`` from Python
    on the curves and on the read-only compensation rows) for one contact with compensation
    (the 6.5 arm) and for the two-contact stage: the same trajectory on the compiled module as on
    the JIT, with no call falling back to the JIT."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.lugre import simulate_lugre

    compiled, _ = built
    for name in ("thesis-6.5-rotating-arm", "two-contact-stage-scenario"):
        res = get_scenario(name).resolve()
        z0 = initial_state(res, 0)
        a, b = _both(compiled, lambda: simulate_lugre(res, z0, 0.2))
        assert len(a.t) > 20, name
        assert a.status == b.status
        for field in ("t", "z"):
            assert np.array_equal(getattr(a, field), getattr(b, field)), (name, field)
        assert np.array_equal(a.stats["bristle"], b.stats["bristle"]), name


def test_p_contact_runs_are_bit_identical(built):
    """The two-contact stage simulated over 0.5 s without and with the sensitivity matrix (the
    event loop's p-contact specialisation, the unit modes and codes): the same trajectory on
    the compiled module as on the JIT, with no call falling back to the JIT."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.multi import flow_multi, simulate_multi

    compiled, _ = built
    res = get_scenario("two-contact-stage-scenario").resolve()
    loop, z0 = closed_loop(res), initial_state(res, 0)
    a, b = _both(compiled, lambda: (simulate_multi(loop, z0, 0.5), flow_multi(loop, z0, 0.2, sensitivity=True)[2]))
    assert len(a[0].events) > 0, "the run has no event: a weak comparison"
    _same(a[0], b[0])
    _same(a[1], b[1])


def test_sampled_driver_runs_are_bit_identical(built):
    """Samples of the 6.5 loop at 5 kHz on the compiled sampled-data driver: the same trajectory
    on the compiled module as on the JIT."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import initial_state
    from workbench.verify.simulation.sampled import simulate_sampled

    compiled, _ = built
    res = get_scenario("thesis-6.5-rotating-arm").resolve()
    z0 = initial_state(res, 0)
    a, b = _both(compiled, lambda: simulate_sampled(res, z0, 0.2, sample_rate=5000.0))
    assert len(a.t) > 100
    _same(a, b)


def test_equilibrium_rest_test_and_hybrid_bvp_field_are_bit_identical(built):
    """The rest test of the equilibrium sets (``rest_margins``) on a grid of forces, and the
    RK4 of the hybrid boundary-value problem (``field``) on the 4.4 loop: the same numbers."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.equilibria import sets
    from workbench.verify.orbits import hybrid_bvp
    from workbench.verify.simulation.assemble import closed_loop, initial_state

    compiled, _ = built
    res = get_scenario("thesis-4.4-rotating-arm").resolve()
    loop, z0 = closed_loop(res), initial_state(res, 0)
    P = loop.packed()
    G = lambda u: 0.3 * np.sin(3.0 * np.asarray(u, dtype=float))   # noqa: E731 - crosses the band
    a, b = _both(compiled, lambda: (sets._inclusion_intervals(G, -0.1, 0.1, 2.0, 64),
                                    hybrid_bvp._rk4_end(P, z0, 10, 0.05, 40)))
    assert a[0] == b[0] and len(a[0][0]) > 0
    assert np.array_equal(a[1], b[1])


def test_the_main_job_compiles_no_kernel(built, tmp_path):
    """``workbench synthesize-and-verify`` (what ``make demo`` runs) in a fresh process with the
    built module and an empty numba cache: no kernel is compiled (the compile notice never
    appears) and numba is not even imported (``python -X importtime``)."""
    _, env = built
    proc = fresh_command(["synthesize-and-verify", "-o", str(tmp_path / "demo")], env, tmp_path, ("-X", "importtime"))
    assert proc.returncode in (0, 1), proc.stderr[-2000:]
    assert COMPILING not in proc.stderr, proc.stderr[-2000:]
    imported = imported_modules(proc)
    assert "workbench.verify.simulation.simulator" in imported
    assert not [m for m in imported if m.split(".")[0] in ("numba", "llvmlite")]
