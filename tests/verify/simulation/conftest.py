"""The compiled kernel module for the tests that compare it with the JIT (test_aot*.py)."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

from workbench.verify.simulation import aot

#: the checkout whose workbench this process imports (put on the subprocesses' PYTHONPATH)
ROOT = pathlib.Path(aot.__file__).resolve().parents[3]
#: the notice the kernels print on stderr whenever numba compiles one of them (_kernels._CompileNotice)
COMPILING = "compiling the simulator, once:"


@pytest.fixture(scope="session")
def aot_env(tmp_path_factory) -> dict[str, str]:
    """The environment that finds the built module: ``{}`` when the install's module loads, else
    (full tier only) a module built once per session into a temporary folder; the quick tier
    skips without a built module."""
    found, why = aot.load_compiled()
    if found is not None:
        return {aot.ENV_DIR: os.environ[aot.ENV_DIR]} if os.environ.get(aot.ENV_DIR) else {}
    if os.environ.get("WORKBENCH_QUICK", "1") != "0":
        pytest.skip(f"{why}: make install builds it (the full tier, --all, builds it here)")
    folder = tmp_path_factory.mktemp("aot")
    proc = subprocess.run([sys.executable, "-m", "workbench.verify.simulation.aot_build", "--dir", str(folder)],
                          capture_output=True, text=True, timeout=3600, env=os.environ | {"PYTHONPATH": str(ROOT)})
    assert proc.returncode == 0, proc.stderr[-2000:]
    return {aot.ENV_DIR: str(folder)}


@pytest.fixture(scope="module")
def built(aot_env, request):
    """(the AOTKernels of the built module, the environment that finds it), the environment set
    for the module's tests."""
    mp = pytest.MonkeyPatch()
    for key, value in aot_env.items():
        mp.setenv(key, value)
    request.addfinalizer(mp.undo)
    found, why = aot.load_compiled()
    assert found is not None, why
    return found, aot_env


def fresh_command(args: list[str], env: dict[str, str], tmp: pathlib.Path,
                  flags: tuple[str, ...] = ()) -> subprocess.CompletedProcess:
    """``workbench ARGS`` in a fresh process with an empty numba cache (the first run after an
    install that compiled no JIT kernel), the workbench cache of ``tmp`` (empty at the first call,
    warm at the next) and the compiled module of ``env``; ``flags`` go to the interpreter (e.g.
    ``("-X", "importtime")``)."""
    cache = tmp / "numba-cache"
    cache.mkdir(exist_ok=True)
    return subprocess.run([sys.executable, *flags, "-m", "workbench.cli", *args], capture_output=True, text=True,
                          timeout=900, cwd=tmp,
                          env=os.environ | {"PYTHONPATH": str(ROOT), "NUMBA_CACHE_DIR": str(cache),
                                            "WORKBENCH_CACHE_DIR": str(tmp / "wb-cache"), aot.ENV_SWITCH: "1",
                                            "MPLBACKEND": "Agg"} | env)


def imported_modules(proc: subprocess.CompletedProcess) -> list[str]:
    """The modules a process run with ``-X importtime`` imported, in the order they finished."""
    return [ln.rsplit("|", 1)[-1].strip() for ln in proc.stderr.splitlines() if ln.startswith("import time:")]
