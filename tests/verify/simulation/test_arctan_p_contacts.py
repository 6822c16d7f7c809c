"""The arctan law [2.11] for p friction contacts (the unit encoding's ``METHOD_ARCTAN``).

References are independent of the p-contact code: the one-contact arctan method of
``workbench.verify.simulation.simulator`` (the same smooth ODE: the plant friction
g(v)·(2/π)·arctan(εv), the compensation's discontinuous law) for a p = 1 loop run through the
unit encoding and for a decoupled pair of loops run as one p = 2 loop.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import simulate_multi, stack_loops
from workbench.verify.simulation.simulator import simulate

# Two integrations of the same smooth ODE with rtol = 1e-11 on different step sequences agree
# to ~1e-11 relative; the arctan law is stiff near v = 0 (slope ε·g), so 1e-8 relative to the
# state's size leaves three orders for the accumulated step differences.
RTOL = 1e-11
EPS = 1e3


def _resolved(name):
    r = get_scenario(name).resolve()
    return closed_loop(r), initial_state(r)


def _close(a, b, scale):
    return float(np.max(np.abs(np.asarray(a) - np.asarray(b)))) <= 1e-8 * scale


@pytest.mark.parametrize("name", ["thesis-4.4-rotating-arm", "thesis-3.2-flexible-servo"])
def test_one_contact_through_the_units_is_the_one_contact_arctan_method(name):
    loop, z0 = _resolved(name)
    ref = simulate(loop, z0, 5.0, method="arctan", eps=EPS, rtol=RTOL)
    got = simulate_multi(ClosedLoop.from_closed_loop(loop), z0, 5.0, method="arctan", eps=EPS, rtol=RTOL)
    assert ref.completed and got.completed
    assert got.events == [] and got.regularisation["eps"] == EPS
    scale = float(np.max(np.abs(ref.z)))
    assert _close(got.final_state, ref.final_state, scale)
    # along the run too: the states at the reference's stored times
    for t in np.linspace(0.5, 5.0, 10):
        assert _close(got.at(t), ref.at(t), scale)


def test_a_decoupled_pair_is_two_one_contact_arctan_runs():
    arm, za = _resolved("thesis-4.4-rotating-arm")
    servo, zs = _resolved("thesis-3.2-flexible-servo")
    T = 4.0
    refs = [simulate(arm, za, T, method="arctan", eps=EPS, rtol=RTOL),
            simulate(servo, zs, T, method="arctan", eps=EPS, rtol=RTOL)]
    pair = stack_loops(ClosedLoop.from_closed_loop(arm), ClosedLoop.from_closed_loop(servo))
    got = simulate(pair, np.concatenate([za, zs]), T, method="arctan", eps=EPS, rtol=RTOL)
    assert got.completed and got.method == "arctan"
    for ref, sl in zip(refs, (slice(0, arm.nz), slice(arm.nz, None))):
        assert _close(got.final_state[sl], ref.final_state, float(np.max(np.abs(ref.z))))


def test_the_stage_runs_arctan_and_refuses_a_bad_eps():
    loop, z0 = _resolved("two-contact-stage-scenario")
    tr = simulate(loop, z0, 1.0, method="arctan", eps=EPS)
    assert tr.completed and tr.stats["contacts"] == 2
    assert "arctan" in tr.regularisation["name"]
    with pytest.raises(ValueError, match="eps must be positive"):
        simulate(loop, z0, 1.0, method="arctan", eps=0.0)
