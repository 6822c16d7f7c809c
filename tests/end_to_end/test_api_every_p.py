"""The Python API for every number of contacts, on the two-contact stage (S5, p = 2):
``workbench.closed_loop`` gives its ``ClosedLoop`` with p = 2, ``workbench.simulate`` and
``workbench.verify.simulate`` run it through the p-contact kernel (the same numbers as
``simulate_multi``, which it calls), ``as_flow`` / ``search_cycles`` take the loop itself and
``find_cycles`` the scenario. sweep, tune, the horizon extension and LuGre on the stage:
test_commands_every_p.py."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.errors import InputError

import workbench as wb
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import MultiLoopFlow, simulate_multi

STAGE = "two-contact-stage-scenario"


@pytest.fixture(scope="module")
def stage():
    res = wb.get_scenario(STAGE).resolve()
    return res, wb.closed_loop(res)


def test_closed_loop_of_a_two_contact_scenario(stage):
    res, loop = stage
    assert isinstance(loop, ClosedLoop) and loop.p == 2 == res.plant.contacts
    from workbench.verify.simulation import assemble, assemble_multi
    from workbench.verify.simulation.assemble import scenario_loop

    # one home for the assembly of every p: assemble_multi is a name for assemble's p-contact part
    assert all(getattr(assemble_multi, n) is getattr(assemble, n) for n in assemble_multi.__all__)
    ref = scenario_loop(res)
    assert np.array_equal(loop.A, ref.A) and np.array_equal(loop.B, ref.B) and np.array_equal(loop.C, ref.C)


def test_simulate_dispatches_to_the_p_contact_kernel(stage):
    res, loop = stage
    z0 = wb.initial_state(res)
    tr = wb.simulate(loop, z0, 2.0)
    ref = simulate_multi(loop, z0, 2.0)
    # the same kernel with the same arguments: bit-identical
    assert np.array_equal(tr.final_state, ref.final_state) and np.array_equal(tr.t, ref.t)
    assert tr.stats["contacts"] == 2 and str(tr.status) == "completed"
    sw = wb.simulate(loop, z0, 0.5, method="switch", eta=1e-5)
    assert sw.method == "switch"
    at = wb.simulate(loop, z0, 0.5, method="arctan", eps=1e3)   # the arctan law per contact
    assert at.method == "arctan" and at.stats["contacts"] == 2
    with pytest.raises(ValueError, match="method must be one of"):
        wb.simulate(loop, z0, 0.5, method="karnopp")
    with pytest.raises(InputError, match="expected a ClosedLoop"):
        wb.simulate(object(), z0, 0.5)


def test_search_takes_the_p_contact_loop_itself(stage):
    from workbench.verify.orbits.search import search_cycles
    from workbench.verify.orbits.shooting import as_flow

    res, loop = stage
    assert isinstance(as_flow(loop), MultiLoopFlow)
    z0 = wb.initial_state(res)
    half = np.maximum(np.abs(z0), 1e-3)
    found = search_cycles(loop, (-half, half), n_initial=2, horizon=3.0, equilibria=None, perturbation=None)
    assert found.outcomes["rest"] == 2 + found.extra_initial and not found.cycles


def test_find_cycles_of_the_stage():
    out = wb.find_cycles(STAGE, quick=True, n_search=2)
    assert out["contacts"] == 2 and out["n_cycles"] == 0 and out["scenario"] == STAGE
    assert out["outcomes"]["undecided"] == 0


@pytest.mark.slow
def test_bifurcate_continues_the_overcompensated_stage_cycle_that_orbits_finds():
    """comp_scale = 1.3: the stick-slip cycle of tests/verify/simulation/test_multi.py (e). The diagram is
    seeded by a search at 1.3 (n_seeds = 1 in [1.2, 1.4]) and continued through the p-contact
    flow; its point at 1.3 is the cycle ``find_cycles`` refines there: both are shooting
    solutions converged to 1e-8, so the periods agree to 1e-6 relative."""
    orbit = wb.find_cycles(STAGE, {"comp_scale": 1.3}, quick=True)
    assert orbit["n_cycles"] >= 1
    T = orbit["cycles"][0]["period"]
    d = wb.bifurcate(STAGE, "comp_scale", 1.2, 1.4, quick=True, n_seeds=1)
    pts = [pt for b in d.to_dict()["branches"] for pt in b["points"] if abs(pt["param"] - 1.3) < 1e-12]
    assert pts and any(abs(pt["period"] - T) <= 1e-6 * T for pt in pts), (T, [pt["period"] for pt in pts])
    assert any("2 friction contacts" in n for n in d.notes)
