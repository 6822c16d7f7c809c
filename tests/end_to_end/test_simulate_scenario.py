"""The library behind ``workbench simulate``: :func:`workbench.pipeline.simulate_scenario`
gives the CLI's JSON (``SimulationResult.to_dict``) and takes initial states as numbers or text."""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from workbench.errors import InputError
from workbench.pipeline import SimulationResult, simulate_scenario


def _timeless(d: dict) -> dict:
    return {k: v for k, v in d.items() if k not in ("wall_time_s", "wall_time")}


def test_the_cli_json_is_the_library_result() -> None:
    r = simulate_scenario("thesis-7.5-inexact", t_end=1.0)
    assert isinstance(r, SimulationResult) and r.trajectory.completed
    env = os.environ | {"WORKBENCH_QUICK": "1"}
    proc = subprocess.run([sys.executable, "-m", "workbench.cli", "simulate", "thesis-7.5-inexact", "--t-end", "1",
                           "--json"], capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr
    # the same code path and tolerances in both processes: equal doubles, so equality is exact
    assert _timeless(json.loads(proc.stdout)) == _timeless(json.loads(json.dumps(r.to_dict())))


def test_initial_state_as_numbers_or_text() -> None:
    a = simulate_scenario("thesis-6.5-rotating-arm", t_end=0.5, x0=[0.3, 0.0])
    b = simulate_scenario("thesis-6.5-rotating-arm", t_end=0.5, x0="0.3,0")
    np.testing.assert_array_equal(a.trajectory.final_state, b.trajectory.final_state)
    assert a.z0[0] == 0.3
    with pytest.raises(InputError, match="--x0: expected 2 finite"):
        simulate_scenario("thesis-6.5-rotating-arm", t_end=0.5, x0=[1.0, 2.0, 3.0])
    with pytest.raises(InputError, match="--method"):
        simulate_scenario("thesis-6.5-rotating-arm", method="euler")
