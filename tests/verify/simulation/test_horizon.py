"""The verdict horizon follows the loop's convergence (verify/simulation/horizon.py, pipeline hook)."""
from __future__ import annotations

import dataclasses
import math
import pathlib

import numpy as np
import pytest

from workbench.verify.simulation.horizon import extend_until_rest


def _judge_decay(rate, tol=1e-6, stall=None):
    # a "trajectory" is its horizon T; the motion left at T is exp(−rate·T) (or a stall level)
    def judge(T):
        left = math.exp(-rate * T)
        if stall is not None:
            return False, False, ("stalled", T)
        return left < tol, left >= tol, ("moving", T)
    return judge


def test_a_slow_converging_run_is_extended_until_rest_and_says_how_long():
    calls = []
    ext = extend_until_rest(lambda T: calls.append(T) or T, _judge_decay(0.5), 10.0, 10.0, rate=0.5,
                            motion=math.exp(-5.0))
    assert ext.extended and ext.judged[0] == "moving"
    assert math.exp(-0.5 * ext.horizon) < 1e-6 and ext.horizon <= ext.cap == 80.0
    assert ext.to_dict()["to_s"] == ext.horizon and calls == list(ext.horizons_tried)


def test_a_stalled_run_is_not_extended():
    ext = extend_until_rest(lambda T: pytest.fail("must not re-simulate"), _judge_decay(0.5, stall=True), 10.0, 10.0,
                            rate=0.5, motion=1.0)
    assert not ext.extended and ext.horizon == 10.0


def test_a_run_too_slow_for_the_cap_stops_at_the_cap():
    ext = extend_until_rest(lambda T: T, _judge_decay(1e-3), 10.0, 10.0, rate=1e-3, motion=1.0)
    assert ext.extended and ext.horizon == pytest.approx(80.0) and ext.judged[0] == "moving"


TWO_MASS = """
name = "two-mass-s5"
description = "two-mass drive, motor encoder, S5 (test)"
structure = "S5"
t_end = 10.0

[plant]
library = "two-mass-drive"

[design]
n1 = -1.0
n2 = 0.0
n3 = -0.1
n4 = 0.0
l1 = 100.0
l2 = 0.0
l3 = 1000.0
l4 = 0.0
k = 100.0
comp_scale = 1.0

[gains]
N = ["n1", "n2", "n3", "n4"]
L = ["l1", "l2", "l3", "l4"]
k = ["k"]
scale = "comp_scale"

[[initial]]
x0 = [-1.0, -1.0, 0.0, 0.0]
xhat0 = [-0.9, -0.9, 0.0, 0.0]
"""


@pytest.fixture(scope="module")
def two_mass(tmp_path_factory) -> pathlib.Path:
    p = tmp_path_factory.mktemp("twomass") / "two-mass.toml"
    p.write_text(TWO_MASS)
    return p


def test_certified_slow_two_mass_design_passes_with_the_horizon_it_needed(two_mass):
    # decay 0.3 1/s (the fixed antiresonance zeros allow < 0.833): the certified loop is still
    # moving at t_end = 10 s (position error ~5e-5 rad) and at rest by 20 s (~2e-9 rad)
    from workbench.pipeline import synthesize_and_verify

    r = synthesize_and_verify(str(two_mass), decay=0.3, objective="min-gain", controller="lqr", quick=True)
    assert r.synthesis["certificate"]["passed"]
    assert r.verdict == "pass", r.reasons
    tr = r.trajectories[0]
    ext = tr["horizon_extension"]
    assert ext["from_s"] == 10.0 and 10.0 < ext["to_s"] <= ext["cap_s"] == 80.0
    assert tr["t_end"] == pytest.approx(ext["to_s"]) and tr["converged"]


def test_a_stalled_loop_still_fails(two_mass):
    # the same loop's trajectory frozen with a position error of 0.1 rad (stationary, outside the
    # equilibrium set whose bound is 0 with full compensation): judged at t_end, never extended
    from workbench.pipeline import _verdict_at_rest_horizon, analyse_loop, trajectory_verdict

    an = analyse_loop(str(two_mass), horizon=1.0)
    tr = an.trajectories[0].trajectory
    z = np.tile(tr.z[-1], (len(tr.t), 1))
    z[:, an.loop.position_index] = 0.1
    z[:, 2:4] = 0.0          # motor and load at rest
    n = z.shape[1] // 2
    z[:, n + 2:n + 4] = 0.0
    stalled = dataclasses.replace(tr, z=z, final_state=z[-1].copy())
    v0 = trajectory_verdict(an.loop, stalled, an.equilibrium_set)
    assert v0.rest.at_rest and not v0.passed
    calls = []
    tv = _verdict_at_rest_horizon(lambda T: calls.append(T) or stalled,
                                  lambda t: trajectory_verdict(an.loop, t, an.equilibrium_set), an.loop, 1.0)
    assert not tv.passed and "horizon_extension" not in tv.entry
    assert calls == [1.0]   # only the first run over t_end
