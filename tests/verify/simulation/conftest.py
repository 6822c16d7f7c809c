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
