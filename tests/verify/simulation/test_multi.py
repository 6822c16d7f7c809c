"""The p-contact closed loops and their exact Filippov simulator.

References are independent of the p-contact kernel: the 1-contact simulator
(``workbench.verify.simulation.simulator``, itself checked against nosnoc) for (a) and (b), and the switch
model of the same loop for (c), whose error must shrink with the band η [2.13].
"""
from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from workbench.models.library import get_plant
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.assemble_multi import multi_closed_loop, scenario_loop
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import simulate_multi, stack_loops
from workbench.verify.simulation.simulator import simulate

# Two solutions of the same ODE integrated with rtol = 1e-11 on different step sequences agree
# to ~1e-11 relative; 1e-9 (the tolerance) leaves two orders for the event location.
TOL = 1e-9
RTOL = 1e-11


def _resolved(name):
    r = get_scenario(name).resolve()
    return r, closed_loop(r), initial_state(r)


def _events(traj, contact=None):
    return [(e.t, e.kind) for e in traj.events if contact is None or e.contact == contact]


def test_p1_loop_reproduces_the_one_contact_simulator():
    # the p-contact kernel on a p = 1 loop is the 1-contact simulator (S3 arm, Table 4.1)
    _, loop, z0 = _resolved("thesis-4.4-rotating-arm")
    ref = simulate(loop, z0, 10.0, rtol=RTOL)
    got = simulate_multi(ClosedLoop.from_closed_loop(loop), z0, 10.0, rtol=RTOL)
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
    pair = stack_loops(ClosedLoop.from_closed_loop(arm), ClosedLoop.from_closed_loop(servo))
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
    ref = ClosedLoop.from_closed_loop(loop)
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


def test_d_equilibrium_box_of_a_decoupled_pair_is_the_two_closed_forms():
    # (d) flexible servo (S1, [3.5]: |x1| ≤ Fc/Kc) and Furuta pendulum (S2, [3.10]–[3.13]) as one
    # p = 2 loop: the LP box of the two controlled positions equals the 1-contact closed forms
    from workbench.verify.equilibria.sets import flexible_servo_set, observer_feedback_set
    from workbench.verify.equilibria.multi import multi_equilibria

    rs, servo, _ = _resolved("thesis-3.2-flexible-servo")
    rf, furuta, _ = _resolved("thesis-3.3-furuta")
    ref_s = flexible_servo_set(rs.design["Kc"], rs.plant.friction.rest_interval()).bound
    pf = rf.plant
    ref_f = observer_feedback_set(pf.A, pf.B, pf.C, rf.gains["N"], rf.gains["K"],
                                  pf.friction.rest_interval(), E=pf.E).bound
    pair = stack_loops(ClosedLoop.from_closed_loop(servo),
                       ClosedLoop.from_closed_loop(furuta))
    rows = np.zeros((2, pair.nz))
    rows[0, 0] = 1.0               # servo link position
    rows[1, servo.nz] = 1.0        # Furuta arm angle
    box = multi_equilibria(pair, rows)
    assert box.exact and box.patterns_feasible == 1
    # LP optimum vs closed form: HiGHS's primal feasibility tolerance (1e-7 relative) bounds
    # the difference
    np.testing.assert_allclose(box.intervals[0], [-ref_s, ref_s], rtol=1e-7)
    np.testing.assert_allclose(box.intervals[1], [-ref_f, ref_f], rtol=1e-7)
    assert box.bound == pytest.approx(max(ref_s, ref_f), rel=1e-7)


def test_equilibrium_box_of_the_coupled_stage_is_the_force_polytope():
    # S1 on the stage: at rest the spring is relaxed only if the contacts allow it; the box of
    # p1 follows from F1 + F2 = −Ky·p1 (sum of the two carriages' balances): |p1| ≤ (Fs1+Fs2)/60
    from workbench.verify.equilibria.multi import multi_equilibria

    loop = _stage_loop()
    rows = np.eye(4)[:2]
    box = multi_equilibria(loop, rows)
    num = get_plant("two-contact-stage").numeric()
    fs1, fs2 = num.params["Fs1"], num.params["Fs2"]
    np.testing.assert_allclose(box.intervals[0], [-(fs1 + fs2) / 60.0, (fs1 + fs2) / 60.0],
                               rtol=1e-7)
    # p2 − p1 = F2/k at rest: |p2| ≤ |p1| + Fs2/k, attained with both forces at their bounds
    k = num.params["k"]
    np.testing.assert_allclose(box.intervals[1, 1], (fs1 + fs2) / 60.0 + fs2 / k, rtol=1e-7)


def test_e_floquet_trivial_multiplier_on_a_two_contact_stick_slip_cycle():
    # (e) the stage's S5 design overcompensated (comp_scale = 1.3) limit-cycles with stick phases
    # on both guides; shooting through MultiLoopFlow uses the saltation monodromy of every
    # switching surface. An autonomous cycle has the multiplier 1 (SPEC §5); 1e-8 is the issue's
    # tolerance (the residual of the converged orbit is ~1e-15, the identity Φf(x) = f(φ(x))
    # holds to ~1e-12).
    from workbench.verify.simulation.assemble_multi import scenario_loop
    from workbench.verify.simulation.multi import MultiLoopFlow
    from workbench.verify.orbits.shooting import fd_monodromy, shoot

    r = get_scenario("two-contact-stage-scenario").resolve({"comp_scale": 1.3})
    loop = scenario_loop(r)
    tr = simulate_multi(loop, initial_state(r, 0), 30.0)
    flow = MultiLoopFlow(loop, rtol=1e-12, atol=1e-13)
    orb = shoot(flow, tr.final_state, 2.48, tol=1e-11, monodromy="analytic")
    assert orb.monodromy_method == "analytic" and orb.stable
    assert orb.period == pytest.approx(2.4776, abs=1e-3)
    assert orb.event_counts["slip_to_stick"] >= 2 and orb.stick_phases >= 2
    assert abs(orb.multipliers[orb.trivial_index] - 1.0) < 1e-8
    # the saltation monodromy against central differences of the flow (an independent route;
    # 1e-5: the difference step's error on the non-trivial multiplier)
    others = np.delete(orb.multipliers, orb.trivial_index)
    fd = np.linalg.eigvals(fd_monodromy(flow, orb.point, orb.period))
    assert np.max(np.abs(others)) == pytest.approx(np.sort(np.abs(fd))[-2], abs=1e-5)


def test_zeno_guard_per_contact_on_two_twisting_relays():
    # two decoupled twisting relays (tests/reliability/test_zeno.py: v̇ = −Fc·sign(v) − a·sign(x),
    # finite accumulation time T* derived by hand there) as one p = 2 loop, x0 = 1 and 0.5
    # (T* ∝ √x0). Both follow the analytic solution (first crossings to 1e-9 s); each contact's
    # own guard fires at its own T* (within 1e-3 s, the window argument of
    # test_zeno_guard_fires_near_the_accumulation_time) and resolves the accumulation: the
    # compensation input rests on w = x = 0 (|x| ≤ atol, value clip(h·z) = 0), then the contact
    # sticks — the Filippov solution after T* is the origin, where both relays end
    from tests.reliability.test_zeno import twisting, twisting_times

    relay = ClosedLoop.from_closed_loop(twisting())
    pair = stack_loops(relay, relay)
    (t1a, Ta), (t1b, Tb) = twisting_times(1.0, 2.0, 1.0), twisting_times(0.5, 2.0, 1.0)
    tr = simulate_multi(pair, [1.0, 0.0, 0.5, 0.0], 10.0, zeno_window=1e-5, max_wall_s=20.0)
    assert tr.completed and tr.stats["zeno_resolutions"] >= 2
    for j, t1, T in ((0, t1a, Ta), (1, t1b, Tb)):
        first = next(e for e in tr.events if e.contact == j and e.kind == "comp_crossing")
        assert first.t == pytest.approx(t1, abs=1e-9)
        zeno = [e.t for e in tr.events if e.contact == j and e.kind == "zeno"]
        assert zeno and zeno[0] == pytest.approx(T, abs=1e-3)
    assert np.max(np.abs(tr.final_state)) < 1e-6 and len(tr.events) < 1000


def test_compensation_input_rests_on_its_surface_when_the_stage_rests():
    # the certified stage (S5) at rest: carriage 1's compensation input (g·d = 0: its value does
    # not enter ẇ) sees w₁ = g₁·z decay below what the integration resolves (|w₁| ≲ 1e-12 after
    # ≈ 6 s); the kernel holds it at clip(h·z) [6.11] instead of crossing on integration noise
    # every few ms (it made ~30 comp_crossing events/s from 6 s on before the rest rule)
    from workbench.verify.simulation.multi import unit_modes

    r = get_scenario("two-contact-stage-scenario").resolve()
    loop = scenario_loop(r)
    tr = simulate_multi(loop, initial_state(r), 20.0)
    assert tr.completed
    late = [e for e in tr.events if e.t > 7.0]
    assert late == []                                   # nothing happens at rest
    assert sum(1 for e in tr.events if str(e.kind) == "comp_crossing") < 20
    modes = unit_modes(tr.final_mode, loop)
    assert list(modes) == [0, 0, 0, 0]                  # both contacts stuck, both inputs held
    assert abs(float(loop.G[0] @ tr.final_state)) < 1e-9
    np.testing.assert_allclose(loop.vector_field(tr.final_state, modes), 0.0, atol=1e-9)
