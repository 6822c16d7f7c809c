"""Keep the notebooks' gain sets under test.

The gain sets in ``notebooks/gainsets/`` are written by the design notebooks. Each is verified
twice: with the pytest helper :func:`workbench.testing.assert_verified` / ``verify_gainset`` (full
search) and with ``workbench verify SCENARIO --gains FILE --json`` in a subprocess (the
``workbench`` next to ``sys.executable``, quick search). The expected verdicts are the thesis's
where our computation agrees with it, and otherwise what the notebooks found (see the notes).

Structures S1 and S6 have no N/L/k matrices, so their gain sets carry their gains in
``params["gains"]`` and the design point in ``params["design"]``; ``test_cli_verify`` passes the
design parameters as ``--param`` for them, and ``test_cli_reads_design_parameters_of_fixed_gain_sets``
checks that ``workbench verify --gains`` reads both from the file.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from workbench.synthesis.gainset import GainSet
from workbench.testing import assert_verified, verify_gainset

ROOT = pathlib.Path(__file__).resolve().parents[2]
GAINSETS = ROOT / "notebooks" / "gainsets"
WORKBENCH = pathlib.Path(sys.executable).with_name("workbench")

# file, scenario, expected verdict, note
CASES = [
    ("3.2-flexible-servo.json", "thesis-3.2-flexible-servo", "pass",
     "Kc below the fold of the cycle branches (thesis §3.2 design range)"),
    ("3.3-furuta.json", "thesis-3.3-furuta", "fail",
     "ω = 6: limit cycling (thesis §3.3)"),
    ("4.4-rotating-arm-set1.json", "thesis-4.4-rotating-arm", "fail",
     "first pole set: limit cycling (thesis §4.4)"),
    ("4.4-rotating-arm-set4.json", "thesis-4.4-rotating-arm", "fail",
     "−10±4i / −12±4i: the thesis reports no limit cycling, but the search finds a small stable cycle "
     "(T ≈ 0.61 s, max|x1| ≈ 0.030 rad) coexisting with the attracting rest set"),
    ("4.5-bifurcation.json", "thesis-4.5-rotating-arm", "pass", "r beyond the last fold (thesis §4.5)"),
    ("5.5-reduced-order.json", "thesis-5.5-reduced-order", "pass", "L = Lc + 10 % [5.18]"),
    ("6.5-design.json", "thesis-6.5-rotating-arm", "pass", "LMI synthesis, certificate re-checked"),
    ("6.5-nominal.json", "thesis-6.5-rotating-arm", "pass", "nominal design of Table 6.2"),
    ("7.5-inexact-undercompensated.json", "thesis-7.5-inexact", "pass",
     "α = 0.8: attracting equilibrium set (thesis §7.5)"),
    ("7.5-inexact-overcompensated-underdamped.json", "thesis-7.5-inexact", "fail",
     "α = 1.2, Kd = 0.2: stable closed orbit around the set (thesis §7.5)"),
    ("7.5-inexact-overcompensated-overdamped.json", "thesis-7.5-inexact", "pass",
     "α = 1.2, Kd = 0.8: trajectories end at the extremal equilibria, inside the bound"),
]
IDS = [c[0].removesuffix(".json") for c in CASES]
NO_MATRICES = {"S1", "S6"}     # structures whose gains are not N/L/k


def _load(fname: str) -> tuple[pathlib.Path, GainSet, dict[str, float]]:
    path = GAINSETS / fname
    if not path.is_file():
        pytest.fail(f"{path} missing: run the notebook that writes it (notebooks/README.md)")
    gs = GainSet.load(path)
    return path, gs, {k: float(v) for k, v in gs.params.get("design", {}).items()}


def _cli(args: list[str]) -> subprocess.CompletedProcess:
    assert WORKBENCH.exists(), f"no workbench executable next to {sys.executable}"
    env = dict(os.environ, WORKBENCH_QUICK="1", MPLBACKEND="Agg")
    return subprocess.run([str(WORKBENCH), *args], capture_output=True, text=True, env=env, timeout=600)


@pytest.mark.parametrize("fname,scenario,expected,note", CASES, ids=IDS)
def test_gain_set_matches_its_scenario(fname: str, scenario: str, expected: str, note: str) -> None:
    path, gs, design = _load(fname)
    assert gs.params["scenario"] == scenario
    assert gs.params["verdict_in_notebook"] == expected, f"the notebook found {gs.params['verdict_in_notebook']} ({note})"
    if gs.structure not in NO_MATRICES:
        assert gs.N is not None or gs.L is not None


@pytest.mark.slow
@pytest.mark.parametrize("fname,scenario,expected,note", CASES, ids=IDS)
def test_library_verification(fname: str, scenario: str, expected: str, note: str) -> None:
    path, gs, design = _load(fname)
    if expected == "pass":
        report = assert_verified(scenario, path, params=design, quick=False)
        assert report.steady_state_error_bound is not None
    else:
        report = verify_gainset(scenario, path, params=design, quick=False)
        assert report.verdict == "fail", note
        assert any("limit cycle" in r or "oscillating" in r for r in report.reasons), report.reasons


@pytest.mark.slow
@pytest.mark.parametrize("fname,scenario,expected,note", CASES, ids=IDS)
def test_cli_verify(fname: str, scenario: str, expected: str, note: str) -> None:
    path, gs, design = _load(fname)
    args = ["verify", scenario, "--json"]
    if gs.structure not in NO_MATRICES:
        args += ["--gains", str(path)]
    for k, v in design.items():
        args += ["--param", f"{k}={v!r}"]
    proc = _cli(args)
    assert proc.returncode in (0, 1), proc.stderr
    report = json.loads(proc.stdout)
    assert report["schema"] == "workbench.report/1"
    assert report["verdict"] == expected, f"{note}: {report['reasons']}"
    assert proc.returncode == (0 if expected == "pass" else 1)
    for key in ("N", "L", "k"):              # the file's matrices are what was verified
        M = getattr(gs, key)
        if M is not None and key in report["gains"] and gs.structure not in NO_MATRICES:
            assert np.ravel(report["gains"][key]) == pytest.approx(M.ravel(), rel=1e-12)


def test_cli_reads_design_parameters_of_fixed_gain_sets() -> None:
    # Gain sets of structures without N/L/k matrices (S6 here) carry their gains in
    # params["gains"] and the design point in params["design"]; `verify --gains` uses both.
    path, gs, design = _load("7.5-inexact-undercompensated.json")
    proc = _cli(["verify", "thesis-7.5-inexact", "--gains", str(path), "--json"])
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["params"] == pytest.approx(design)
