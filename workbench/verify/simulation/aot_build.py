"""Build the compiled (ahead-of-time) module of the simulator's kernels, once per install.

``python -m workbench.verify.simulation.aot_build`` (run by ``make install`` and ``make demo``)
writes the module that :func:`workbench.verify.simulation.aot.kernels` loads:

1. it runs the warm-up workload (:func:`warm_up_workload`: short runs of the one-contact
   simulator with and without the sensitivity matrix, the calls of ``ClosedLoop`` the simulate
   path makes, a short run of the two-contact stage, a few samples of the compiled sampled-data
   driver for one and for p contacts, a short LuGre run of one contact and of the stage) on the JIT kernels of every group
   (:data:`workbench.verify.simulation.aot.GROUPS`) through a :class:`Recorder`, which notes the
   argument types of every call from Python;
2. it reads which kernels the engines call (every ``K.<name>(...)``, ``KM.<name>(...)``,
   ``SK.<name>(...)`` in the modules of :func:`workbench.verify.simulation.aot.engine_modules`,
   found in their source) and exports each signature the warm-up called it with: nothing is
   written by hand, so a kernel whose arguments change is exported with its new arguments at the
   next build;
3. it compiles them with ``numba.pycc`` into one module ``wbk_<digest>_<first symbol>`` (in a
   process of its own; should that fail, one module per export, two processes at a time), in
   :func:`workbench.verify.simulation.aot.build_dir`: each export is a forwarder to the JIT
   dispatcher, so pycc links the machine code the JIT compiled for the warm-up (numba's cache
   keeps its bitcode) instead of compiling the kernel again; then it writes the manifest of the
   exports and of the kernel modules' constants (atomically, last) and removes the modules built
   from older sources there.

Examples
--------
>>> from workbench.verify.simulation.aot_build import build   # doctest: +SKIP
>>> build()                                                  # doctest: +SKIP
PosixPath('.../workbench/verify/simulation/__pycache__/aot/wbk_0fb60eabeaf5d86f3700.json')
"""
from __future__ import annotations

import ast
import importlib
import importlib.machinery
import json
import os
import pathlib
import shutil
import sys
import tempfile
import time
from types import ModuleType
from typing import Any

import numpy as np

from workbench.verify.simulation import aot

__all__ = ["warm_up_workload", "engine_calls", "Recorder", "exports", "constants", "build", "main"]


def _say(text: str) -> None:
    sys.stderr.write(f"{text}\n")
    sys.stderr.flush()


#: the built-in scenarios of the warm-up's p-contact and sampled-data runs
WARM_UP_STAGE = "two-contact-stage-scenario"
WARM_UP_SAMPLED = ("thesis-6.5-rotating-arm", 5000.0)
#: the horizon [s] of the warm-up's LuGre runs (of the sampled-data scenario and the stage)
WARM_UP_LUGRE_S = 0.01


def warm_up_workload() -> None:
    """Run the engines once on the JIT kernels so that each dispatcher holds the argument types
    of a real run:

    - one contact: a run of the warm-up loop without and with the sensitivity matrix
      (:func:`~workbench.verify.simulation.simulator.warm_up`,
      :func:`~workbench.verify.simulation.simulator.flow`) and the ``ClosedLoop`` evaluations
      (forces, field, Jacobian, mode, also on the read-only states of a trajectory) that the
      verdicts call, and the rest test that the equilibrium sets call;
    - p contacts: a short run of the two-contact stage (``WARM_UP_STAGE``) without and with
      the sensitivity matrix (the event loop's p-contact specialisation, the unit modes), and its
      field and unit forces (the verdicts' and plots' calls);
    - sampled data: a few samples of ``WARM_UP_SAMPLED`` and of ``WARM_UP_STAGE`` on the compiled
      sampled-data driver (its one-contact and its p-contact specialisation);
    - the LuGre plant: 0.01 s (``WARM_UP_LUGRE_S``) of the LuGre simulation of the scenarios of
      ``WARM_UP_SAMPLED`` (one contact, with compensation) and ``WARM_UP_STAGE`` (p contacts),
      whose right-hand side calls the friction branches ``branch_g`` from Python.
    """
    from workbench.models.friction import law_from_spec
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation import lugre, multi, sampled, simulator
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.loop import ClosedLoop

    traj = simulator.warm_up()
    law = law_from_spec("coulomb", Fc=0.1).kernel_params()
    loop = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, -1.0]]), b=np.array([0.0, 1.0]),
                      c=np.array([0.0, 1.0]), friction=law, state_names=("x", "v"))
    z = np.array([1.0, 0.0])
    simulator.flow(loop, z, 1e-3, sensitivity=True)
    loop.friction_force(np.array([-1.0, 0.0, 1.0]))
    loop.equivalent_force(z)
    loop.initial_mode(z)
    loop.forces(z)
    loop.forces_along(np.array([z, z]), [0, 0])
    loop.forces_along(traj.z, traj.modes)          # the rows of a trajectory's read-only states
    loop.vector_field(z)
    loop.jacobian(z)
    # the rest test of the equilibrium sets (verify.equilibria.sets, a layer above: its call,
    # the margins of a grid of forces against the rest interval)
    simulator.K.rest_margins(np.linspace(-1.0, 1.0, 5), -0.1, 0.1)

    res = get_scenario(WARM_UP_STAGE).resolve()
    stage = closed_loop(res)
    z0 = initial_state(res, 0)
    multi.simulate_multi(stage, z0, 1e-3)
    multi.flow_multi(stage, z0, 1e-3, sensitivity=True)
    stage.vector_field(z0)                         # the p-contact field and unit values (verdicts, plots)
    stage.forces(z0)

    name, rate = WARM_UP_SAMPLED
    for name in (name, WARM_UP_STAGE):            # the compiled driver for one and for p contacts
        res = get_scenario(name).resolve()
        sampled.simulate_sampled(res, initial_state(res, 0), 5.0 / rate, sample_rate=rate)

    # the LuGre plant: its friction branches, called from Python on the curves and on the
    # (read-only) compensation rows of the loop, one contact and p contacts
    for name in (WARM_UP_SAMPLED[0], WARM_UP_STAGE):
        res = get_scenario(name).resolve()
        lugre.simulate_lugre(res, initial_state(res, 0), WARM_UP_LUGRE_S)


def engine_calls(group: str = "kernels") -> list[str]:
    """The kernel names of ``group`` (:data:`~workbench.verify.simulation.aot.GROUPS`) that the
    engine modules (:func:`~workbench.verify.simulation.aot.engine_modules`) call as
    ``<alias>.<name>(...)`` (``K.``/``_K.`` for ``kernels``, ``KM.`` for ``units``, ``SK.`` for
    ``sampled``), read from their source."""
    aliases = aot.ALIASES[group]
    names: set[str] = set()
    for mod in aot.engine_modules():
        spec = importlib.util.find_spec(mod)
        if spec is None or spec.origin is None:
            continue
        tree = ast.parse(pathlib.Path(spec.origin).read_text())
        for node in ast.walk(tree):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
                    and isinstance(node.func.value, ast.Name) and node.func.value.id in aliases):
                names.add(node.func.attr)
    return sorted(names)


def _type_key(t: Any) -> Any:
    """The manifest's form of a numba argument type (the form :func:`aot.arg_key` gives a value)."""
    from numba.core import types

    if isinstance(t, types.Array):
        return [str(t.dtype), int(t.ndim), str(t.layout), not t.mutable]
    if isinstance(t, (types.NoneType, types.Omitted)) or t == types.none:
        return "none"
    if isinstance(t, types.Boolean):
        return "bool"
    return str(t)


def _symbol(group: str, name: str, i: int) -> str:
    return f"{name}__{i}" if group == "kernels" else f"{group}_{name}__{i}"


class Recorder(ModuleType):
    """The JIT kernels of one group, recording the argument types of every call from Python:
    what the build's warm-up runs on (through :func:`aot.use`), so that the exports are the
    signatures of the engines' own calls, typed as the dispatcher types them
    (``dispatcher.typeof_pyval``), in the order of their first call; signatures the JIT compiled
    only for calls between compiled functions are not exported (they depend on which kernels
    came from numba's cache)."""

    def __init__(self, group: str = "kernels", calls: dict | None = None) -> None:
        super().__init__(f"recorder of {group}")
        self.group_name = group
        #: {(group, kernel name): [numba argument types, ...]}
        self.calls: dict[tuple[str, str], list[tuple]] = {} if calls is None else calls
        self._groups = {group: self}

    def group(self, name: str) -> "Recorder":
        if name not in self._groups:
            other = Recorder(name, self.calls)
            other._groups = self._groups
            self._groups[name] = other
        return self._groups[name]

    def __getattr__(self, name: str) -> Any:
        if name.startswith("__"):
            raise AttributeError(name)
        from numba.core.registry import CPUDispatcher

        value = getattr(aot.jit_kernels(self.group_name), name)
        if isinstance(value, CPUDispatcher):
            seen = self.calls.setdefault((self.group_name, name), [])
            disp = value

            def value(*args):
                sig = tuple(disp.typeof_pyval(a) for a in args)
                if sig not in seen:
                    seen.append(sig)
                return disp(*args)

        setattr(self, name, value)
        return value


def exports(recorder: Recorder, group: str = "kernels") -> dict[str, list[tuple[str, tuple, list]]]:
    """{kernel name: [(symbol, numba argument types, manifest key), ...]} for every engine call
    of ``group`` that the warm-up made on ``recorder``."""
    out: dict[str, list] = {}
    for name in engine_calls(group):
        sigs = recorder.calls.get((group, name))
        if sigs:
            out[name] = [(_symbol(group, name, i), sig, [_type_key(t) for t in sig]) for i, sig in enumerate(sigs)]
    return out


def constants(kernels: Any) -> dict[str, str]:
    """The module-level constants of a kernel module (ints, floats, strings, bools and tuples
    of them) as ``repr`` text."""
    ok = (int, float, str, bool)
    out = {}
    for name, value in vars(kernels).items():
        if name.startswith("__"):
            continue
        if isinstance(value, ok) or (isinstance(value, tuple) and all(isinstance(v, ok) for v in value)):
            out[name] = repr(value)
    return out


def _group_constants(group: str) -> dict[str, str]:
    """The constants of every module of ``group``, the first module's winning a shared name."""
    out: dict[str, str] = {}
    for modname in reversed(aot.GROUPS[group]):
        out.update(constants(importlib.import_module(modname)))
    return out


def _all_exports() -> dict[str, dict[str, list]]:
    """{group: exports(...)} after the warm-up (run here on the JIT kernels, recorded)."""
    recorder = Recorder()
    with aot.use(recorder):
        warm_up_workload()
    return {g: exports(recorder, g) for g in aot.GROUPS}


def _numpy_error_model_flags() -> None:
    """Compile pycc's exports with the numpy error model, like the JIT kernels (``_JIT`` of
    ``_kernels``): a division by zero gives inf/NaN, not an exception, in both."""
    import numba.pycc.compiler as pycc_compiler
    from numba.core.compiler import Flags

    if getattr(pycc_compiler.Flags, "_workbench_numpy", False):
        return

    class NumpyErrorFlags(Flags):
        _workbench_numpy = True

        def __init__(self, *args):
            super().__init__(*args)
            if not args:
                self.error_model = "numpy"

    pycc_compiler.Flags = NumpyErrorFlags


def build(out_dir: str | os.PathLike[str] | None = None, *, verbose: bool = True) -> pathlib.Path:
    """Compile the engines' kernels into the modules ``wbk_<digest>_<symbol>`` in ``out_dir``
    (default :func:`aot.build_dir`) and return the path of their
    manifest ``wbk_<digest>.json`` (written last: a build cut short leaves nothing loadable)."""
    t0 = time.perf_counter()
    digest = aot.source_digest()
    name = aot.module_name(digest)
    out = pathlib.Path(out_dir) if out_dir is not None else aot.build_dir()
    out.mkdir(parents=True, exist_ok=True)
    say = _say if verbose else (lambda text: None)
    say(f"== compiling the simulator's kernels ahead of time into {out}/{name} "
        f"(once per install: a few minutes)")
    tables = _all_exports()
    if not tables["kernels"]:
        raise RuntimeError("no kernel of the engines was called by the warm-up: nothing to export")
    n_sig = sum(len(v) for t in tables.values() for v in t.values())
    n_fun = sum(len(t) for t in tables.values())
    say(f"   exporting {n_sig} signatures of {n_fun} kernels: "
        f"{', '.join(sorted(n if g == 'kernels' else f'{g}.{n}' for g, t in tables.items() for n in t))}")

    with tempfile.TemporaryDirectory(prefix="wbk-build-", dir=out) as tmp:
        units = _units_of(tables)
        say(f"   generating and compiling the machine code (numba.pycc, then gcc): {len(units)} module(s) ...")
        where = _compile_units(units, name, tmp, say)
        if aot.source_digest() != digest:
            raise RuntimeError("the kernel sources changed during the build: run it again")
        suffix = importlib.machinery.EXTENSION_SUFFIXES[0]

        def section(group: str) -> dict:
            return {"exports": {k: [[s, key, where[s]] for s, _, key in v] for k, v in tables[group].items()},
                    "constants": _group_constants(group)}

        manifest = {"digest": digest, "module": name, "built_s": round(time.perf_counter() - t0, 1),
                    **section("kernels"),
                    "groups": {g: section(g) for g in aot.GROUPS if g != "kernels"}}
        for module in sorted(set(where.values())):                 # the modules first,
            os.replace(pathlib.Path(tmp) / f"{module}{suffix}", out / f"{module}{suffix}")
        (pathlib.Path(tmp) / "manifest.json").write_text(json.dumps(manifest, indent=1))
        os.replace(pathlib.Path(tmp) / "manifest.json", out / f"{name}.json")   # then what finds them
    for old in out.glob("wbk_*"):
        if not old.name.startswith((name + ".", name + "_")) and old.is_file():
            try:
                old.unlink()
            except OSError:
                pass
    say(f"   done in {time.perf_counter() - t0:.0f} s: {out / name}.json")
    return out / f"{name}.json"


def _units_of(tables: dict[str, dict[str, list]]) -> list[list[str]]:
    """The modules to build, as lists of export symbols: one module of every export. Each
    export is a forwarder of its own (:func:`_forwarder`), so a kernel exported with several
    signatures is several functions to pycc, and the kernels' shared code (the event loop's
    helpers) is linked into the module once; a module that does not compile is built again one
    symbol per module (:func:`_compile_units`)."""
    return [[sym for t in tables.values() for v in t.values() for sym, _, _ in v]]


def _compile_units(units: list[list[str]], name: str, tmp: str, say) -> dict[str, str]:
    """Compile each unit (a list of export symbols) into a module of its own, each in a process
    of its own, two at a time on a multi-core machine; a unit of several symbols that fails is
    compiled again one symbol per module. Returns {symbol: module name}."""
    import subprocess

    todo = [(f"{name}_{unit[0]}", unit) for unit in units]
    running: list[tuple[str, list[str], subprocess.Popen]] = []
    width = max(1, min(2, os.cpu_count() or 1))
    failed, where = [], {}
    while todo or running:
        while todo and len(running) < width:
            module, unit = todo.pop(0)
            cmd = [sys.executable, "-m", "workbench.verify.simulation.aot_build", "--one", ",".join(unit),
                   "--name", module, "--dir", tmp]
            running.append((module, unit, subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)))
        module, unit, proc = running.pop(0)
        _, err = proc.communicate()
        if proc.returncode == 0:
            where.update({sym: module for sym in unit})
            say(f"   compiled {', '.join(unit)}")
        elif len(unit) > 1:
            say(f"   {', '.join(unit)} do not compile together: one module each")
            todo.extend((f"{name}_{sym}", [sym]) for sym in unit)
        else:
            text = err.decode(errors="replace").strip().splitlines()
            failed.append(f"{unit[0]}: {text[-1] if text else proc.returncode}")
    if failed:
        raise RuntimeError("; ".join(failed))
    return where


def _forwarder(dispatcher: Any, nargs: int, name: str) -> Any:
    """A function of ``nargs`` arguments that calls ``dispatcher`` with them: what the module
    exports. numba.pycc compiles the forwarder and links the kernel the JIT compiled for the
    warm-up (loaded from numba's cache, with its bitcode), so the kernel's machine code is
    generated from the JIT's own compilation, flags and all, instead of being compiled again."""
    args = ", ".join(f"a{i}" for i in range(nargs))
    namespace = {"__name__": __name__, "_kernel": dispatcher}
    exec(compile(f"def {name}({args}):\n    return _kernel({args})\n", f"<export {name}>", "exec"), namespace)
    return namespace[name]


def _build_one(symbols: list[str], module: str, out_dir: str) -> None:
    """Compile the exports ``symbols`` into the module ``module`` in ``out_dir``."""
    from numba.pycc import CC

    tables = _all_exports()
    _numpy_error_model_flags()
    cc = CC(module, source_module=aot.jit_kernels().module())
    cc.output_dir = out_dir
    cc.verbose = False
    found = set()
    for group, table in tables.items():
        for kname, variants in table.items():
            for sym, argtypes, _ in variants:
                if sym in symbols:
                    cc.export(sym, argtypes)(_forwarder(getattr(aot.jit_kernels(group), kname), len(argtypes), sym))
                    found.add(sym)
    if found != set(symbols):
        raise RuntimeError(f"no export {sorted(set(symbols) - found)} after the warm-up")
    cc.compile()


def main(argv: list[str] | None = None) -> int:
    """``python -m workbench.verify.simulation.aot_build [--dir DIR] [--if-missing]``."""
    import argparse

    p = argparse.ArgumentParser(prog="python -m workbench.verify.simulation.aot_build",
                                description=__doc__.splitlines()[0])
    p.add_argument("--dir", default=None, help="output folder (default: the first writable search folder)")
    p.add_argument("--one", default=None, help=argparse.SUPPRESS)
    p.add_argument("--name", default=None, help=argparse.SUPPRESS)
    p.add_argument("--if-missing", action="store_true", help="do nothing when a fresh module is present")
    p.add_argument("--quiet", action="store_true", help="with --if-missing: say nothing when it is present")
    a = p.parse_args(argv)
    os.environ[aot.ENV_SWITCH] = "0"     # this process's engines run on the JIT kernels (the warm-up)
    if a.one:
        _build_one(a.one.split(","), a.name, a.dir)
        return 0
    if a.if_missing and a.dir is None:
        found, _ = aot.load_compiled()
        if found is not None:
            if not a.quiet:
                _say(f"== the simulator's kernels are compiled ahead of time already ({found.__file__})")
            return 0
    try:
        build(a.dir)
    except Exception as exc:  # noqa: BLE001 - the install goes on: the JIT kernels remain
        _say(f"warning: the ahead-of-time build of the simulator's kernels failed "
             f"({type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}); "
             f"the simulator uses numba's JIT kernels")
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
