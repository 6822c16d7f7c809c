"""The p-contact closed loops and their exact Filippov simulator (issue 15, tests (a)–(c)).

References are independent of the p-contact kernel: the 1-contact simulator
(``workbench.verify.simulate``, itself checked against nosnoc) for (a) and (b), and the switch
model of the same loop for (c), whose error must shrink with the band η [2.13].
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.linalg import block_diag

from workbench.models.library import get_plant
from workbench.models.scenario import get_scenario
from workbench.verify.assemble import closed_loop, initial_state
from workbench.verify.assemble_multi import multi_closed_loop
from workbench.verify.multi import MultiClosedLoop, simulate_multi
from workbench.verify.simulate import simulate

# Two solutions of the same ODE integrated with rtol = 1e-11 on different step sequences agree
# to ~1e-11 relative; 1e-9 (the tolerance) leaves two orders for the event location.
TOL = 1e-9
RTOL = 1e-11


def _resolved(name):
    r = get_scenario(name).resolve()
    return r, closed_loop(r), initial_state(r)


def _stack(a: MultiClosedLoop, b: MultiClosedLoop) -> MultiClosedLoop:
    """Two decoupled loops as one p = 2 loop (block-diagonal; a compensation input of zeros where
    a loop has none)."""
    na, nb = a.nz, b.nz

    def comp(x):
        if x.q:
            return x.D, x.G, x.H, x.compensations
        return (np.zeros((x.nz, 1)), np.zeros((1, x.nz)), np.zeros((1, x.nz)), np.zeros((1, 2, 6)))

    Da, Ga, Ha, La = comp(a)
    Db, Gb, Hb, Lb = comp(b)
    s = a.comp_scale or b.comp_scale
    assert a.comp_scale in (0.0, s) and b.comp_scale in (0.0, s)
    return MultiClosedLoop(
        A=block_diag(a.A, b.A), B=block_diag(a.B, b.B), C=block_diag(a.C, b.C),
        frictions=np.concatenate([a.frictions, b.frictions]), D=block_diag(Da, Db),
        G=block_diag(Ga, Gb), H=block_diag(Ha, Hb), compensations=np.concatenate([La, Lb]),
        comp_scale=s, state_names=a.state_names + b.state_names)


def _events(traj, contact=None):
    return [(e.t, e.kind) for e in traj.events if contact is None or e.contact == contact]


def test_p1_loop_reproduces_the_one_contact_simulator():
    # the p-contact kernel on a p = 1 loop is the 1-contact simulator (S3 arm, Table 4.1)
    _, loop, z0 = _resolved("thesis-4.4-rotating-arm")
    ref = simulate(loop, z0, 10.0, rtol=RTOL)
    got = simulate_multi(MultiClosedLoop.from_closed_loop(loop), z0, 10.0, rtol=RTOL)
    assert got.completed and [k for _, k in _events(got)] == [e.kind for e in ref.events]
    np.testing.assert_allclose(got.event_times(), ref.event_times(), atol=TOL)
    np.testing.assert_allclose(got.final_state, ref.final_state, atol=TOL)
    assert list(got.modes[-1:]) == list(ref.modes[-1:])


def test_a_decoupled_pair_reproduces_two_one_contact_runs():
    # (a) a rotating arm (S3, compensation, sticking and crossings) and a flexible servo (S1,
    # stick-slip) as one p = 2 loop
    _, arm, za = _resolved("thesis-4.4-rotating-arm")
    _, servo, zs = _resolved("thesis-3.2-flexible-servo")
    T = 8.0
    refs = [simulate(arm, za, T, rtol=RTOL), simulate(servo, zs, T, rtol=RTOL)]
    pair = _stack(MultiClosedLoop.from_closed_loop(arm), MultiClosedLoop.from_closed_loop(servo))
    assert pair.p == 2
    got = simulate_multi(pair, np.concatenate([za, zs]), T, rtol=RTOL)
    assert got.completed
    for i, (ref, sl) in enumerate(zip(refs, (slice(0, arm.nz), slice(arm.nz, None)))):
        mine = _events(got, i)
        assert [k for _, k in mine] == [e.kind for e in ref.events], f"contact {i}"
        assert len(mine) >= 5
        np.testing.assert_allclose([t for t, _ in mine], ref.event_times(), atol=TOL)
        np.testing.assert_allclose(got.final_state[sl], ref.final_state, atol=TOL)
    # the second loop sticks at the end: its contact mode in the combined code is stick (0)
    assert (got.final_mode // 100) % 100 // 10 == refs[1].final_mode // 10


def test_b_second_contact_without_friction_changes_nothing():
    # (b) the Table 4.1 arm (S3) as a p = 2 plant: the second contact (on the same body) has
    # no friction; its compensation input therefore vanishes too
    r, loop, z0 = _resolved("thesis-4.4-rotating-arm")
    num = r.plant
    zero = type(num.friction)  # noqa: F841 (documentation: any law with zero forces)
    from workbench.models.friction import law_from_spec
    free = law_from_spec("coulomb", Fc=0.0)
    num2 = replace(num, Bf=np.hstack([num.B, num.B]), Ef=np.vstack([num.E, num.E]),
                   frictions=(num.friction, free))
    comp = r.compensation.kernel_params()
    loop2 = multi_closed_loop(num2, "S3", r.gains, scale=r.gains["scale"],
                              compensations=[comp, free.kernel_params()])
    assert loop2.p == 2
    ref = simulate(loop, z0, 10.0, rtol=RTOL)
    got = simulate_multi(loop2, z0, 10.0, rtol=RTOL)
    assert [k for _, k in _events(got)] == [e.kind for e in ref.events]
    assert {e.contact for e in got.events} == {0}
    np.testing.assert_allclose(got.event_times(), ref.event_times(), atol=TOL)
    np.testing.assert_allclose(got.final_state, ref.final_state, atol=TOL)


@pytest.mark.parametrize("name", ["thesis-3.2-flexible-servo", "thesis-3.3-furuta",
                                  "thesis-4.4-rotating-arm", "thesis-6.5-rotating-arm"])
def test_p1_assembly_matches_the_symbolic_closed_loop(name):
    r, loop, _ = _resolved(name)
    m = multi_closed_loop(r.plant, r.structure, r.gains, scale=r.gains.get("scale", 1.0),
                          compensations=[r.compensation.kernel_params()])
    ref = MultiClosedLoop.from_closed_loop(loop)
    for key in ("A", "B", "C", "D", "G", "H"):
        np.testing.assert_allclose(getattr(m, key), getattr(ref, key), atol=1e-12, err_msg=key)


def _stage_loop():
    num = get_plant("two-contact-stage").numeric()
    # proportional position feedback on carriage 1 (S1): the spring couples the two contacts
    return multi_closed_loop(num, "S1", {"Ky": [[-60.0, 0.0]]})


def test_c_coupled_stage_exact_agrees_with_switch_model_as_eta_shrinks():
    # (c) the exact run against the switch model [2.13] at η = 1e-3, 1e-4, 1e-5: the distance
    # on a time grid must fall with η (first order: by ~10× per decade) and be small at the end
    loop = _stage_loop()
    z0 = [0.05, -0.02, 0.0, 0.0]
    T = 3.0
    ex = simulate_multi(loop, z0, T)
    assert ex.completed
    kinds = ex.event_counts()
    assert kinds["slip_to_stick"] >= 2 and {e.contact for e in ex.events} == {0, 1}
    # both carriages at rest at the end, held together by the joint stick solve
    assert ex.final_mode == 0 and np.all(ex.final_state[2:] == 0.0)
    grid = np.linspace(0.0, T, 301)
    errs = []
    for eta in (1e-3, 1e-4, 1e-5):
        sw = simulate_multi(loop, z0, T, method="switch", eta=eta)
        assert sw.completed and "switch" in sw.regularisation["name"]
        errs.append(float(np.max(np.abs(sw.at(grid) - ex.at(grid)))))
    assert errs[0] > errs[1] > errs[2]
    assert errs[1] / errs[2] > 5.0 and errs[0] / errs[1] > 5.0  # ~first order in η
    assert errs[2] < 1e-4


def test_stage_sticking_forces_solved_together():
    # at rest with the spring stretched both contacts stick with forces that balance the spring
    # and the feedback (F = Fex per contact, [3.2] generalised): checked against a direct solve
    loop = _stage_loop()
    num = get_plant("two-contact-stage").numeric()
    # spring force on carriage 2: k·0.003 = 0.6 N < Fs2 = 0.7 N; on carriage 1: 0.78 N < Fs1
    z = np.array([0.003, 0.0, 0.0, 0.0])
    modes = loop.initial_modes(z)
    assert list(modes) == [0, 0]
    F = loop.forces(z)
    # v̇ = 0 for both: Ef (A z − Bf F) = 0
    expect = np.linalg.solve(num.Ef @ num.Bf, num.Ef @ loop.A @ z)
    np.testing.assert_allclose(F, expect, rtol=1e-12)
    np.testing.assert_allclose(loop.vector_field(z), 0.0, atol=1e-12)


def test_stage_one_contact_breaks_loose_the_other_sticks():
    # k·0.004 = 0.8 N > Fs2 = 0.7 N: carriage 2 slips forwards, carriage 1 (0.8 + 60·0.004 =
    # 1.04 N < Fs1 = 1.5 N plus the Stribeck limit pulling back) stays: the enumeration's answer
    loop = _stage_loop()
    z = np.array([0.004, 0.0, 0.0, 0.0])
    assert list(loop.initial_modes(z)) == [0, 1]
    f = loop.vector_field(z)
    assert f[2] == pytest.approx(0.0, abs=1e-12) and f[3] > 0.0
