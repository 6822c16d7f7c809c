"""A steady-state error requirement (--max-error, the scenario's max_error) joins the verdict:
"pass" then also says the error is small enough."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys

import pytest

from workbench.errors import ScenarioError
from workbench.models.scenario import load_scenario, parse_scenario

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(sys.executable).with_name("workbench")
S6 = ROOT / "examples" / "s6-undercompensated.toml"


@pytest.fixture(scope="module")
def s6_report():
    from workbench.pipeline import run_verification

    return run_verification(load_scenario(S6))


def test_requirement_turns_the_bound_into_part_of_the_verdict(s6_report) -> None:
    from workbench.pipeline import error_requirement

    sc = load_scenario(S6)
    res = sc.resolve()
    lo, hi = res.plant.friction.describe()["rest_interval"]
    alpha, Kp = res.design["alpha"], res.design["Kp"]
    closed_form = (1 - alpha) * max(abs(lo), abs(hi)) / Kp       # half-width [7.12]
    bound = s6_report.steady_state_error_bound
    assert s6_report.verdict == "pass"
    assert bound == pytest.approx(closed_form, rel=1e-9)        # both are the same closed form
    loose = error_requirement(s6_report, 1.01 * bound)
    assert loose.verdict == "pass" and loose.checks["max_error"]["passed"]
    tight = error_requirement(s6_report, 0.99 * bound)
    assert tight.verdict == "fail" and not tight.checks["max_error"]["passed"]
    assert any("exceeds max_error" in r and f"{bound:.4g}" in r for r in tight.reasons)
    with pytest.raises(ScenarioError, match="max_error"):
        error_requirement(s6_report, -1.0)


def test_scenario_field_is_parsed_and_checked() -> None:
    import tomllib

    data = tomllib.loads(S6.read_text())
    assert parse_scenario(data | {"max_error": 0.05}).max_error == 0.05
    with pytest.raises(ScenarioError, match="max_error"):
        parse_scenario(data | {"max_error": 0})
    with pytest.raises(ScenarioError, match="max_error"):
        parse_scenario(data | {"max_error": "small"})


def test_cli_refuses_a_bad_max_error() -> None:
    p = subprocess.run([str(BIN), "verify", str(S6), "--max-error", "-1"], capture_output=True, text=True,
                       env=os.environ | {"MPLBACKEND": "Agg"})
    assert p.returncode == 2 and p.stderr.startswith("error: --max-error"), p.stderr
