"""Sampled-data simulation with p friction contacts.

References are independent of the p-contact sampled code path: the one-contact sampled runs
(``workbench.verify.simulation.sampled`` on the 1-contact kernel, itself checked against the
continuous loop in test_sampled.py) for the decoupled pair and the zero-friction embedding, and
the exact continuous p-contact run (``simulate_multi``, tests (a)–(c) of test_multi.py) as the
sample period shrinks.
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.models.friction import law_from_spec
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import initial_state
from workbench.verify.simulation.assemble_multi import scenario_loop
from workbench.verify.simulation.multi import ContactEvent, simulate_multi
from workbench.verify.simulation.sampled import sampled_system, simulate_sampled, stack_sampled

STAGE = "two-contact-stage-scenario"
# Both runs integrate the same ODE between the same sample instants with rtol = 1e-11 on
# different step sequences (two kernels, or one step size for the stacked state): they agree to
# ~1e-11 relative; 1e-9 (the tolerance for test (a)) leaves two orders for the events.
TOL = 1e-9
RTOL = 1e-11
EXACT = dict(quantisation=0.0, velocity_outputs="exact", rtol=RTOL)


def _resolved(name):
    r = get_scenario(name).resolve()
    return r, initial_state(r)


def _plant_events(tr, contact=None):
    return [(e.t, e.kind) for e in tr.events if str(e.kind) != "comp_crossing"
            and (contact is None or e.contact == contact)]


def test_decoupled_pair_reproduces_two_one_contact_sampled_runs():
    # the Table 6.1 arm (S5: observer, SPR compensation) and the flexible servo (S1, stick-slip)
    # sampled together at 2 kHz as one p = 2 system with two held inputs
    ra, za = _resolved("thesis-6.5-rotating-arm")
    rb, zb = _resolved("thesis-3.2-flexible-servo")
    T, fs = 3.0, 2000.0
    refs = [simulate_sampled(r, z, T, sample_rate=fs, **EXACT) for r, z in ((ra, za), (rb, zb))]
    a, b = sampled_system(ra), sampled_system(rb)
    pair = stack_sampled(a, b)
    assert pair.p == 2 and pair.form.r == 2
    na, nb = a.n, b.n
    z0 = np.r_[za[:na], zb[:nb], za[na:], zb[nb:]]      # layout [x_a, x_b, obs_a, obs_b]
    got = simulate_sampled(pair, z0, T, sample_rate=fs, **EXACT)
    assert got.completed and got.stats["samples"] == refs[0].stats["samples"]
    assert all(isinstance(e, ContactEvent) for e in got.events)
    fin = got.final_state
    parts = (np.r_[fin[:na], fin[na + nb:na + nb + len(za) - na]], np.r_[fin[na:na + nb]])
    for i, (ref, mine) in enumerate(zip(refs, parts)):
        assert ref.completed
        ev = _plant_events(got, i)
        assert [k for _, k in ev] == [k for _, k in _plant_events(ref)], f"contact {i}"
        np.testing.assert_allclose([t for t, _ in ev], [t for t, _ in _plant_events(ref)], atol=TOL)
        np.testing.assert_allclose(mine, ref.final_state, atol=TOL)
    assert len(_plant_events(got, 1)) >= 4       # the servo's stick-slip is in the test
    # the held inputs are the two 1-contact input sequences
    np.testing.assert_allclose(got.stats["u"][:, 0], refs[0].stats["u"], atol=TOL)
    np.testing.assert_allclose(got.stats["u"][:, 1], refs[1].stats["u"], atol=TOL)
    # per-contact compensation crossings of the arm's input equal the 1-contact ones
    cc = [e.t for e in got.events if str(e.kind) == "comp_crossing"]
    assert cc == [e.t for e in refs[0].events if str(e.kind) == "comp_crossing"]


def test_one_contact_embedded_with_a_frictionless_second_contact_changes_nothing():
    # the Table 4.1 arm (S3) as a p = 2 plant whose second contact, on the same body, has no
    # friction (its compensation then vanishes too): the lab set-up (5 kHz, encoder quantised)
    r, z0 = _resolved("thesis-4.4-rotating-arm")
    num = r.plant
    free = law_from_spec("coulomb", Fc=0.0)
    num2 = replace(num, Bf=np.hstack([num.B, num.B]), Ef=np.vstack([num.E, num.E]),
                   frictions=(num.friction, free))
    r2 = replace(r, plant=num2, compensations=(r.compensation, free))
    assert r2.plant.contacts == 2
    T = 5.0
    ref = simulate_sampled(r, z0, T, quantisation=0.0, rtol=RTOL)
    got = simulate_sampled(r2, z0, T, quantisation=0.0, rtol=RTOL)
    assert ref.completed and got.completed
    assert [k for _, k in _plant_events(got)] == [k for _, k in _plant_events(ref)]
    assert {e.contact for e in got.events} == {0}
    np.testing.assert_allclose([t for t, _ in _plant_events(got)],
                               [t for t, _ in _plant_events(ref)], atol=TOL)
    np.testing.assert_allclose(got.final_state, ref.final_state, atol=TOL)
    np.testing.assert_allclose(got.stats["u"], ref.stats["u"], atol=TOL)
    # contact 1's digits of the p-contact mode code are the 1-contact code (10·fm + cm)
    assert got.final_mode % 100 == ref.final_mode


def test_two_contact_stage_sampled_converges_to_the_exact_run():
    # T → 0 (no quantisation, exact velocity samples): the ZOH loop tends to the continuous
    # exact p-contact loop.  Measured (1.5 s, both carriages' positions on a 1 ms grid): max
    # |Δp| = 2.3e-3, 3.6e-4, 9.8e-5 m at 1, 4 and 16 kHz: first order in T (÷4 per ×4 of the rate
    # on average; the velocities converge too but wobble by ~2× with the sample phase of the
    # velocity reversals); asserted: a fall by more than 2.5× per step and 16 kHz within 2e-4 m
    r, z0 = _resolved(STAGE)
    loop = scenario_loop(r)
    T = 1.5
    ex = simulate_multi(loop, z0, T)
    assert ex.completed and {e.contact for e in ex.events if str(e.kind) != "comp_crossing"} == {0, 1}
    grid = np.linspace(0.0, T, 1501)
    errs = []
    for fs in (1000.0, 4000.0, 16000.0):
        tr = simulate_sampled(r, z0, T, sample_rate=fs, quantisation=0.0, velocity_outputs="exact")
        assert tr.completed and tr.stats["contacts"] == 2
        errs.append(float(np.max(np.abs(tr.at(grid)[:, :2] - ex.at(grid)[:, :2]))))
    assert errs[0] / errs[1] > 2.5 and errs[1] / errs[2] > 2.5, errs
    assert errs[2] < 2e-4, errs


def test_two_contact_stage_lab_setting_reports_its_set_up():
    # the lab set-up (5 kHz, quantised positions, velocity from differences) on the stage: the
    # report names the quantised outputs and the p contacts
    r, z0 = _resolved(STAGE)
    tr = simulate_sampled(r, z0, 0.5)
    assert tr.completed and tr.method == "sampled"
    assert "2 contacts" in tr.regularisation["friction"]
    assert tr.regularisation["quantised_outputs"] == list(r.plant.output_names)
    assert tr.z.shape[1] == scenario_loop(r).nz
    # at the origin both carriages stick with zero force, the observer agrees and every
    # compensation value is clip(0) = 0: the sampled loop rests, and every sample but the first
    # and the last is skipped (exact: the state is kept, not integrated)
    rest = simulate_sampled(r, np.zeros(8), 0.05, quantisation=0.0, velocity_outputs="exact")
    assert rest.completed and rest.events == []
    assert np.all(rest.z == 0.0)
    assert rest.stats["samples_at_rest_skipped"] == rest.stats["samples"] - 2


def test_p_contact_sampled_refuses_the_one_contact_reference_engine():
    r, z0 = _resolved(STAGE)
    with pytest.raises(ValueError, match="^engine:"):
        simulate_sampled(r, z0, 0.01, engine="simulate")
