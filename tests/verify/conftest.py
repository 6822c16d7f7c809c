"""Shared fixtures: the Table 6.1 design loop (thesis-6.5) and its exact 10 s simulation."""
from __future__ import annotations

import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.simulator import simulate

ARM = "thesis-6.5-rotating-arm"


@pytest.fixture(scope="module")
def arm():
    r = get_scenario(ARM).resolve()
    return r, initial_state(r)


@pytest.fixture(scope="module")
def arm_exact(arm):
    r, z0 = arm
    return simulate(closed_loop(r), z0, 10.0)
