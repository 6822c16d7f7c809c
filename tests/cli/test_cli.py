"""End-to-end CLI tests via subprocess: exit codes, JSON schema, files written."""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import pytest

BIN = pathlib.Path(sys.executable).with_name("workbench")
ENV = os.environ | {"WORKBENCH_QUICK": "1", "MPLBACKEND": "Agg"}


def run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=timeout, env=ENV)


def test_main_job_default_scenario_passes_and_writes_files(tmp_path: pathlib.Path) -> None:
    out = tmp_path / "out"
    proc = run("synthesize-and-verify", "-o", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    for key in ("verdict", "reasons", "gains", "certificate", "cycles", "steady_state_error_bound",
                "trajectories", "search", "timings"):
        assert key in report
    assert report["scenario"] == "thesis-6.5-rotating-arm"
    assert report["verdict"] == "pass" and report["reasons"] == []
    assert report["certificate"]["passed"] is True
    # SPEC §7.6: zero steady-state error — the design converges to the set-point (1e−6 rad).
    assert abs(report["trajectories"][0]["final_error"]) < 1e-6
    for name in ("gains.json", "report.json", "time_response.png", "phase_portrait.png"):
        assert (out / name).stat().st_size > 0
    gains = json.loads((out / "gains.json").read_text())
    assert gains["structure"] == "S5" and len(gains["L"]) == 2
    # the stored gain set verifies through `workbench verify` with the same verdict
    proc = run("verify", "thesis-6.5-rotating-arm", "--gains", str(out / "gains.json"), "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["verdict"] == "pass"


def test_limit_cycling_scenario_fails_with_the_cycle() -> None:
    # SPEC §7.3: the first pole set of §4.4 limit-cycles (thesis Fig. 4.x); the verdict must be
    # `fail` and name the cycle it found.
    proc = run("synthesize-and-verify", "thesis-4.4-rotating-arm", "--json")
    assert proc.returncode == 1, proc.stderr
    report = json.loads(proc.stdout)
    assert report["verdict"] == "fail"
    assert report["cycles"], report["reasons"]
    assert any("limit cycle" in r for r in report["reasons"])
    c = report["cycles"][0]
    assert c["period"] > 0 and c["amplitude"] > 0


def test_undercompensated_verdict_names_the_bound() -> None:
    # SPEC §7.7: alpha = 0.8, Kp = Kd = 0.1 → attracting set of half-width (1 − α)Fs/Kp = 1.001 rad.
    proc = run("synthesize-and-verify", "thesis-7.5-inexact", "--param", "alpha=0.8", "--param", "Kp=0.1",
               "--param", "Kd=0.1", "--json")
    report = json.loads(proc.stdout)
    assert report["steady_state_error_bound"] == pytest.approx(0.2 * 0.5005 / 0.1, rel=1e-9)
    assert proc.returncode == (0 if report["verdict"] == "pass" else 1)
    assert report["verdict"] == "pass", report["reasons"]


@pytest.mark.parametrize("args, needle", [
    (("describe", "no-such-scenario"), "neither a built-in"),
    (("synthesize-and-verify", "thesis-6.5-rotating-arm", "--param", "J=-1"), "J: must be > 0"),
    (("synthesize-and-verify", "thesis-6.5-rotating-arm", "--param", "bogus=1"), "unknown name 'bogus'"),
    (("synthesize", "thesis-4.4-rotating-arm"), "S5"),
    (("simulate", "thesis-6.5-rotating-arm", "--x0", "1,2,3"), "--x0"),
    (("simulate", "thesis-6.5-rotating-arm", "-o", "out.txt"), "expected a name ending"),
    (("verify", "thesis-6.5-rotating-arm", "--gains", "/nonexistent/gains.json"), "gains.json"),
])
def test_bad_input_is_one_line_exit_2(args, needle, tmp_path) -> None:
    proc = subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=300, env=ENV, cwd=tmp_path)
    assert proc.returncode == 2, (proc.stdout, proc.stderr)
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
    assert needle in lines[0]
    assert "Traceback" not in proc.stderr
    assert list(tmp_path.iterdir()) == []  # nothing written half-way


def test_gainset_for_another_structure_is_refused(tmp_path: pathlib.Path) -> None:
    gains = tmp_path / "g.json"
    proc = run("synthesize", "thesis-6.5-rotating-arm", "-o", str(gains), "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    assert data["status"] == "certified"
    for key in ("N", "L", "k", "lambda", "decay_rate", "certificate", "solver", "solve_time_s"):
        assert key in data
    proc = run("verify", "thesis-4.4-rotating-arm", "--gains", str(gains))
    assert proc.returncode == 2 and "S5" in proc.stderr


def test_simulate_json_and_outputs(tmp_path: pathlib.Path) -> None:
    csv, png = tmp_path / "t.csv", tmp_path / "t.png"
    proc = run("simulate", "thesis-7.5-inexact", "--param", "Kd=0.8", "-o", str(csv), "--plot", str(png), "--json")
    assert proc.returncode == 0, proc.stderr
    data = json.loads(proc.stdout)
    for key in ("final_state", "steady_state_error", "equilibrium_bound", "events", "oscillating", "method",
                "wall_time_s"):
        assert key in data
    # SPEC §7.7 overdamped over-compensation: rests at an extremal equilibrium ±(α − 1)Fs/Kp.
    assert abs(abs(data["steady_state_error"]) - 0.2 * 0.5005) < 1e-6
    assert csv.read_text().startswith("t,") and png.stat().st_size > 0
