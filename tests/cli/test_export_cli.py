"""``workbench export``: the C99 module of a design at a rate (workbench.firmware).

The generated code is compiled with the flags the firmware must pass (-std=c99 -Wall -Wextra
-Werror); the numbers it computes are checked against the Python loop in
tests/end_to_end/test_firmware_export.py."""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

from workbench.firmware import find_compiler

BIN = pathlib.Path(sys.executable).with_name("workbench")
ENV = {**os.environ, "WORKBENCH_QUICK": "1"}


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=300, env=ENV)


@pytest.mark.parametrize("single", [False, True])
def test_export_writes_a_module_that_compiles_with_warnings_as_errors(tmp_path, single):
    out = tmp_path / "fw"
    proc = run("export", "thesis-6.5-rotating-arm", "--rate", "5000", "--encoder-step", "3.835e-5",
               "--delay-samples", "1", "--saturation", "2.5", "--dac-step", "1e-3", "-o", str(out), "--json",
               *(["--float"] if single else []))
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["precision"] == ("float" if single else "double")
    assert sorted(p.name for p in out.iterdir()) == ["README.md", "wb_comp.c", "wb_comp.h"]
    header = (out / "wb_comp.h").read_text()
    assert "typedef " + ("float" if single else "double") + " wb_comp_real;" in header
    assert "#define WB_COMP_DELAY 1" in header
    assert "malloc" not in (out / "wb_comp.c").read_text()
    cc = find_compiler()
    if cc is None:
        pytest.skip("no C compiler (cc/gcc/clang) on PATH")
    res = subprocess.run([cc, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c",
                          str(out / "wb_comp.c"), "-o", str(tmp_path / "wb_comp.o")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


@pytest.mark.parametrize("args,field", [
    (["--rate", "0"], "rate"), (["--rate", "5000", "--discretization", "rk4"], "discretization"),
    (["--rate", "5000", "--saturation", "-1"], "saturation"), (["--rate", "5000", "--prefix", "9x"], "prefix"),
    (["--rate", "5000", "--encoder-step", "-1e-5"], "encoder_step"),
])
def test_bad_export_options_exit_2_and_write_nothing(tmp_path, args, field):
    out = tmp_path / "fw"
    proc = run("export", "thesis-6.5-rotating-arm", *args, "-o", str(out))
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.startswith("error: ") and field in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
