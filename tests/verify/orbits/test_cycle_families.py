"""Cycles of a closed loop that sticks on a sliding surface throughout, and families of cycles.

The two-contact stage (S5, p = 2) at comp_scale 1.03, k = 200 N/m: carriage 1 slips periodically
(period ≈ 1.321 s, v₁ crossing 0 twice, compensation 1 crossing twice) while carriage 2 stays
stuck and compensation 2 stays held on w₂ = 0 for the whole period.  Two facts make it special:

* every state of the orbit is *on* two sliding surfaces (v₂ = 0 and w₂ = 0), so no arrival event
  in the period carries their saltation matrix: the monodromy from such a start must include the
  projection onto them (the simulator starts Φ at ``multi.held_projection``).  The reference
  here is independent of it: central finite differences of the exact flow map (``fd_monodromy``);
* a translation of the positions (p₁, p₂, p̂₁, p̂₂) along one direction keeps carriage 2 stuck and
  changes no velocity: the cycles form a one-parameter family (one multiplier 1 besides the
  trivial one), and the search meets several members of it.  They are one family of cycles,
  reported once, and it attracts.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

import workbench.pipeline as P
from workbench.models.scenario import get_scenario
from workbench.verify.orbits.shooting import (ClosedLoopFlow, ODEFlow, fd_monodromy, floquet, point_to_polyline_distance,
                                              same_orbit, shoot)
from workbench.verify.orbits.search import search_cycles
from workbench.verify.simulation.multi import MultiLoopFlow, simulate_multi
from workbench.verify.simulation.simulator import simulate

STAGE = "two-contact-stage-scenario"
CYCLING = {"comp_scale": 1.03}


@pytest.fixture(scope="module")
def stage():
    """The stage's loop, its flow as the pipeline searches it, and the search of ``workbench
    orbits`` in quick mode (8 box starts, the scenario's two starts)."""
    an = P.analyse_loop(STAGE, CYCLING)
    flow = MultiLoopFlow(an.loop, rtol=P.SIM_RTOL, atol=P.SIM_ATOL)
    res = P.search_for(an, n_initial=8, seed=0, max_wall_s=P.SEARCH_WALL_S)
    return an.loop, flow, res


def test_stage_search_reports_one_cycle_per_family(stage):
    loop, flow, res = stage
    assert not res.incomplete
    assert len(res.cycles) == 1, [(c.period, c.point.tolist()) for c in res.cycles]
    c = res.cycles[0]
    # the search met more than one member (the starts end at different stuck positions of
    # carriage 2): they were recognised as one family, not dropped
    assert res.outcomes["duplicate"] >= 1 and sum(res.hits) >= 2
    assert c.period == pytest.approx(1.321033, rel=1e-5)
    assert not c.isolated and len(c.family_indices) == 1
    # not symmetric: φ_{T/2}(x) ≠ −x (p₂ is the same stuck value all along, not −p₂); a state that
    # stays at 0 (v₂) must not make the test's tolerance infinite
    assert not c.symmetric
    # carriage 2 stuck and compensation 2 held on w₂ = 0 throughout
    assert c.max_abs[3] == 0.0 and c.event_counts.get("slip_to_stick", 0) == 0
    # the family direction is a translation of the positions: no velocity, no estimated velocity
    # and no w changes along it (relative to the direction's size; rounding of the period
    # averages it is computed from)
    d = c.family_directions[:, 0]
    size = float(np.max(np.abs(d)))
    assert np.max(np.abs(loop.C @ d)) < 1e-6 * size
    assert np.max(np.abs(loop.G @ d)) < 1e-6 * size * float(np.max(np.abs(loop.G)))
    # a member further along the family is a cycle of the same period, not on this orbit's
    # curve, and the one rule of "the same cycle" says it is in the same family
    shifted = shoot(flow, c.point + 0.2 * d / size * c.max_abs[1], c.period)
    scale = np.maximum(np.maximum(c.max_abs, shifted.max_abs), 1e-12)
    assert point_to_polyline_distance(shifted.point, c.samples, scale=scale) > 1e-2
    assert shifted.period == pytest.approx(c.period, rel=1e-8)
    assert same_orbit(c, shifted) and same_orbit(shifted, c)


def test_stage_monodromy_matches_finite_differences_and_the_flag(stage):
    loop, flow, res = stage
    c = res.cycles[0]
    x, T = c.point, c.period
    _, Phi, _ = flow(x, T, True)
    # independent reference: central differences of the exact flow map (2n simulations over one
    # period, relative step 1e-6); its own error is ≈ rtol/h + h·|φ''| ≈ 1e-4 of |Φ| here (the
    # largest entries are ≈ 20), so 2e-3·max|Φ_fd| separates it from the missing projection,
    # which changes entries by more than 100·max|Φ_fd|
    Pfd = fd_monodromy(flow, x, T, rel_h=1e-6)
    assert np.max(np.abs(Phi - Pfd)) < 2e-3 * np.max(np.abs(Pfd))
    w, ti, _ = floquet(Phi, flow.vector_field(x))
    wf = np.sort(np.abs(np.linalg.eigvals(Pfd)))[::-1]
    wa = np.sort(np.abs(w))[::-1]
    # two multipliers at 1 (the trivial one and the family's), one ≈ 6.65e-5, the rest ≈ 0
    # (the stuck contact and the held input project two directions out; the others decay at
    # the observer's rates): finite differences resolve 1 to ≈ 5e-5 and the small ones to 1e-6
    assert abs(w[ti] - 1.0) < 1e-6
    assert wa[:2] == pytest.approx([1.0, 1.0], abs=1e-3) and wf[:2] == pytest.approx([1.0, 1.0], abs=1e-3)
    assert wa[2] == pytest.approx(wf[2], rel=1e-2) and wa[2] < 1e-3
    assert np.all(wa[3:] < 1e-6) and np.all(wf[3:] < 1e-6)
    # the flag: an attracting family, each member stable (not asymptotically: along the family)
    assert c.stable and c.spectral_radius == pytest.approx(wa[2], rel=1e-6)
    assert sorted(np.abs(c.multipliers[[c.trivial_index, *c.family_indices]])) == pytest.approx([1.0, 1.0], abs=1e-6)


def test_stage_nearby_starts_return_to_the_cycle(stage):
    """The exact simulation, without any monodromy: starts near the cycle (carriage 1 and the
    observer perturbed, carriage 2 left where it sticks) end on the same orbit."""
    loop, flow, res = stage
    c = res.cycles[0]
    rng = np.random.default_rng(3)
    scale = np.maximum(c.max_abs, 1e-12)
    for _ in range(3):
        dz = rng.uniform(-1, 1, c.n) * 0.05 * scale
        dz[[1, 3]] = 0.0
        tr = simulate_multi(loop, c.point + dz, 10 * c.period, rtol=P.SIM_RTOL, atol=P.SIM_ATOL)
        # after ten periods the transverse part has decayed by 6.65e-5 per period
        d = point_to_polyline_distance(tr.final_state, c.samples, scale=scale)
        assert d < 1e-4, d


def _one_contact_stick_start():
    sc = get_scenario("thesis-6.5-rotating-arm")
    loop = P.scenario_closed_loop(sc.resolve({}))
    c, b = np.asarray(loop.c), np.asarray(loop.b)
    z = np.zeros(loop.nz)
    z[0] = 1e-4                      # a small position offset: at rest, inside the stick interval
    return loop, z - b * (c @ z) / (c @ b)


def test_one_contact_stick_start_monodromy_matches_finite_differences():
    loop, z = _one_contact_stick_start()
    flow = ClosedLoopFlow(loop)
    tr = flow.trajectory(z, 0.02)
    assert tr.modes[0] // 10 == 0                    # the start sticks
    _, Phi, _ = flow(z, 0.02, True)
    Pfd = fd_monodromy(flow, z, 0.02, rel_h=1e-6)
    # same reference and error budget as above; without the projection the velocity column
    # differs by 1 (|Φ_fd| ≈ 2)
    assert np.max(np.abs(Phi - Pfd)) < 2e-3 * np.max(np.abs(Pfd))


@pytest.mark.parametrize("case", ["one contact", "two contacts"])
def test_simulator_monodromy_from_a_held_start(case, stage):
    if case == "one contact":
        loop, z = _one_contact_stick_start()
        T = 0.02
        mono = simulate(loop, z, T, sensitivity=True).monodromy
        ref = fd_monodromy(ClosedLoopFlow(loop), z, T, rel_h=1e-6)
    else:
        loop, flow, res = stage
        z, T = res.cycles[0].point, 0.05          # before the first event of the period
        mono = simulate_multi(loop, z, T, sensitivity=True, rtol=P.SIM_RTOL, atol=P.SIM_ATOL).monodromy
        ref = fd_monodromy(flow, z, T, rel_h=1e-6)
    assert np.max(np.abs(mono - ref)) < 2e-3 * np.max(np.abs(ref))


# ---------------------------------------------------------------------------------------------
# distinct cycles stay distinct
# ---------------------------------------------------------------------------------------------

def test_isolated_cycles_of_equal_period_are_not_merged():
    """Two isolated cycles with the same period that are translates of each other (two
    uncoupled Hopf oscillators' product is not it; here: a Hopf cycle and its copy shifted by
    (3, 0) in a field that is the Hopf field around either centre) stay two: a translate is the
    same cycle only along a verified family direction."""
    def f(z):
        c = 0.0 if z[0] < 1.5 else 3.0                # two basins split at x = 1.5
        x, y = z[0] - c, z[1]
        r2 = x * x + y * y
        return np.array([0.3 * x - 2.0 * y - x * r2, 2.0 * x + 0.3 * y - y * r2])
    fl = ODEFlow(f, 2, rtol=1e-11, atol=1e-12)
    a = shoot(fl, [0.55, 0.0], math.pi)
    b = shoot(fl, [3.55, 0.0], math.pi)
    assert a.period == pytest.approx(b.period, rel=1e-9)
    assert a.isolated and b.isolated and a.stable and b.stable
    assert not same_orbit(a, b) and not same_orbit(b, a)


def test_one_contact_search_keeps_two_different_cycles():
    """thesis-4.5 (S3, one contact) has a mirror pair of asymmetric stick-slip cycles (period
    ≈ 1.404 s, one stick phase each): two cycles of equal period that are no translates of each
    other along a family (both are isolated), so the search reports both."""
    an = P.analyse_loop("thesis-4.5-rotating-arm", {})
    res = P.search_for(an, n_initial=2, seed=0, max_wall_s=P.SEARCH_WALL_S)
    assert len(res.cycles) == 2, [(c.period, c.point.tolist()) for c in res.cycles]
    a, b = res.cycles
    assert a.period == pytest.approx(b.period, rel=1e-9) and a.period == pytest.approx(1.404, rel=1e-3)
    assert a.isolated and b.isolated and a.stable and b.stable
    assert not a.symmetric and a.stick_phases == 1
    assert not same_orbit(a, b) and not same_orbit(b, a)
    assert same_orbit(a.mirror(), b)


@pytest.mark.parametrize("comp_scale", [1.1, 1.2])
def test_stage_one_family_along_the_cycling_range(comp_scale):
    """Further into the cycling range the starts from outside the family end on its end member
    (carriage 2 slips by ≈ 2e-7 m/s once a period where its equivalent force touches the stick
    bound) and, at 1.2, the period starts with compensation 2 on w₂ = 0 to round-off (held
    there from t = 0, the mode an arrival holds it in: test_start_classification): still one
    family, stable, and the orbit's identity Φ·f(x) = f(φ_T(x)) holds (it fails, ≈ 1, when f(x)
    is taken with compensation 2 free)."""
    an = P.analyse_loop(STAGE, {"comp_scale": comp_scale})
    res = P.search_for(an, n_initial=8, seed=0, max_wall_s=P.SEARCH_WALL_S)
    assert not res.incomplete
    assert len(res.cycles) == 1, [(c.period, c.max_abs.tolist()) for c in res.cycles]
    c = res.cycles[0]
    assert not c.isolated and c.stable and c.spectral_radius < 1e-3
    assert c.identity_error < 1e-6 and c.trivial_error < 1e-6
    assert sum(res.hits) == res.outcomes["new_cycle"] + res.outcomes["duplicate"]
