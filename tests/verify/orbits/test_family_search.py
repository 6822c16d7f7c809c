"""The limit-cycle search and families of cycles: a start whose motion ends on another member of a
family already found is a hit of that family before any shooting.

Two flows:

* a Hopf oscillator with a third state that does not move (ż₃ = 0): the circle r² = 0.3 at every
  z₃, a family of translates along e₃ (closed form: r² = μ = 0.3, period 2π/ω = π);
* the same with the radius depending on z₃ (r² = 0.3 + z₃): a curved family, whose members are
  not translates of each other (each is shot and listed);
* the two-contact stage (S5, p = 2) at comp_scale 1.03, k = 200 N/m, whose cycles (carriage 2
  stuck all period, at any position of a range) form a one-parameter family of translates of the
  positions.

The shootings of a search are its ``refined`` plus ``shooting_failed`` outcomes.
"""
from __future__ import annotations

import numpy as np
import pytest

import workbench.pipeline as P
from workbench.verify.orbits.search import search_cycles
from workbench.verify.orbits.shooting import ODEFlow, family_directions, floquet, monodromy, on_family, shoot


def _hopf(curved: bool):
    def f(z):
        r2 = z[0] ** 2 + z[1] ** 2
        mu = 0.3 + (z[2] if curved else 0.0)
        return np.array([mu * z[0] - 2 * z[1] - z[0] * r2, 2 * z[0] + mu * z[1] - z[1] * r2, 0.0])
    return ODEFlow(f, 3)


def _shootings(res) -> int:
    return int(res.outcomes["refined"]) + int(res.outcomes["shooting_failed"])


def _search(flow, z3s):
    starts = [[0.5, 0.0, z3] for z3 in z3s]
    return search_cycles(flow, ([-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]), n_initial=0, horizon=30.0,
                         extra_initial=starts, equilibria=None, perturbation=None)


def test_on_family_accepts_a_translate_and_refuses_another_circle():
    orb = shoot(_hopf(False), [0.55, 0.0, 0.2], np.pi)
    assert not orb.isolated
    th = np.linspace(0.0, 2 * np.pi, 150, endpoint=False)
    r = np.sqrt(0.3)                    # the closed-form radius of every member
    member = np.column_stack([r * np.cos(th), r * np.sin(th), np.full(th.size, -0.4)])
    assert on_family(orb, member[7], member)
    # 2 % larger: 20 times the rule's distance tol·√3 = 1.7e-3 (relative to the radius)
    assert not on_family(orb, 1.02 * member[7], 1.02 * member)
    # an isolated orbit has no translates (the planar oscillator: no third state)
    iso = shoot(ODEFlow(lambda z: np.array([0.3 * z[0] - 2 * z[1] - z[0] * (z @ z),
                                            2 * z[0] + 0.3 * z[1] - z[1] * (z @ z)]), 2), [0.55, 0.0], np.pi)
    assert iso.isolated and not on_family(iso, member[7, :2], member[:, :2])


def test_search_shoots_one_member_of_a_family_of_translates():
    res = _search(_hopf(False), (0.1, 0.3, 0.5, -0.2, 0.0))
    assert res.outcomes["recurrent"] == 5
    assert len(res.cycles) == 1 and not res.cycles[0].isolated
    assert res.cycles[0].period == pytest.approx(np.pi, rel=1e-6)   # shooting tolerance 1e-8
    # every start reached the family: one shot it, four were recognised before shooting
    assert _shootings(res) == 1
    assert res.hits == [5] and res.outcomes["duplicate"] == 4


def test_search_still_shoots_members_of_a_curved_family():
    """Members of another radius are not translates: the test before shooting refuses them, the
    shooting refines each (r² = 0.4 and 0.6: different cycles, both listed)."""
    res = _search(_hopf(True), (0.1, 0.3))
    assert _shootings(res) == 2
    assert len(res.cycles) == 2
    radii = sorted(float(np.max(np.abs(c.samples[:, 0]))) for c in res.cycles)
    assert radii == pytest.approx([np.sqrt(0.4), np.sqrt(0.6)], rel=1e-4)   # sampled maximum of the circle


@pytest.fixture(scope="module")
def stage():
    """The stage's loop and the search of ``workbench orbits`` in quick mode (8 box starts and the
    scenario's two starts) at comp_scale 1.03."""
    an = P.analyse_loop("two-contact-stage-scenario", {"comp_scale": 1.03})
    return an, P.search_for(an, n_initial=8, seed=0, max_wall_s=P.SEARCH_WALL_S)


def test_stage_search_shoots_a_family_once(stage):
    """Every start ends on the family (its members at different stuck positions of carriage 2);
    the search shoots at most two of them (a start that ends near the family's end, where
    carriage 2 still slips a little each period, is not yet a translate and is shot) and reports
    the one family."""
    _, res = stage
    assert not res.incomplete
    assert len(res.cycles) == 1 and not res.cycles[0].isolated and res.cycles[0].stable
    n_rec = res.outcomes["recurrent"]
    assert n_rec >= 5
    assert _shootings(res) <= 2, res.outcomes
    # what every start reached is still said: each recurrent start is the new cycle or a duplicate
    assert res.outcomes["new_cycle"] + res.outcomes["duplicate"] == n_rec
    assert sum(res.hits) == n_rec


def _translated_hopf(section_index: int = 2):
    """A Hopf oscillator in (x, y) and a position p with ṗ = x: p = p_c + y/2 on the circle
    r² = 0.3, a family of translates along e_p that moves the first state (closed form: the
    oscillation of p about its centre has amplitude r/2 = √0.3/2 for every p_c).  Section y: the
    phase point is where ṗ = x = 0; section x: where |ṗ| is largest."""
    def f(z):
        r2 = z[1] ** 2 + z[2] ** 2
        return np.array([z[1], 0.3 * z[1] - 2 * z[2] - z[1] * r2, 2 * z[1] + 0.3 * z[2] - z[2] * r2])
    return ODEFlow(f, 3, section_index=section_index)


def test_family_confirmed_where_the_flow_moves_along_it():
    """At the phase point of the x section the vector field has a component along the family
    direction e_p; the candidate direction, with f's part removed, then moves the shifted start
    along the curved orbit's tangent, off the neighbouring member by O(shift²).  That error decays
    with the transverse multiplier (0.15 per period): the family is confirmed, and the orbit is
    stable (its multipliers are 1, 1, 0.15)."""
    orb = shoot(_translated_hopf(section_index=1), [0.2, 0.55, 0.0], np.pi)
    assert not orb.isolated and orb.stable
    d = orb.family_directions[:, 0]
    # the confirmed direction is the translation e_p (the time averages' rounding: 1e-5)
    assert np.max(np.abs(d[1:])) < 1e-5 * abs(d[0])


def test_a_fold_of_cycles_is_not_a_family():
    """ż = (−1 + 2r² − r⁴)·z + 2·Jz: the circle r = 1 is a semi-stable cycle (a fold: ṙ = −r(r² − 1)²)
    whose second multiplier is 1 without a family; a start shifted off it keeps drifting by
    O(shift²) every period, so no direction is confirmed."""
    def f(z):
        r2 = z @ z
        g = -1.0 + 2 * r2 - r2 ** 2
        return np.array([g * z[0] - 2 * z[1], 2 * z[0] + g * z[1]])
    flow = ODEFlow(f, 2)
    x, T = np.array([1.0, 0.0]), np.pi                     # the exact cycle: r = 1, period 2π/2
    _, Phi, _, _ = monodromy(flow, x, T)
    w, ti, V = floquet(Phi, flow.vector_field(x))
    assert np.all(np.abs(w - 1.0) < 1e-6)                    # both multipliers at 1 (closed form)
    assert family_directions(flow, x, T, w, V, ti, -np.ones(2), np.ones(2)) == ((), None)


def test_amplitude_of_a_family_does_not_depend_on_the_member():
    flow = _translated_hopf()
    a = shoot(flow, [0.2, 0.55, 0.0], np.pi)
    b = shoot(flow, [-0.5, 0.55, 0.0], np.pi)
    assert not a.isolated and not b.isolated
    # the members' own sizes differ (|p_c| + r/2) ...
    assert abs(a.max_abs[0] - b.max_abs[0]) > 0.5
    # ... their amplitude is r/2 (closed form; the samples' maximum of a sine over ≥ 400 points
    # per period is within (2π/400)²/8 ≈ 3e-5 relative of it)
    r = np.sqrt(0.3)
    assert a.amplitude == pytest.approx(r / 2, rel=1e-4)
    assert b.amplitude == pytest.approx(r / 2, rel=1e-4)
    assert a.to_dict()["amplitude"] == a.amplitude and a.to_dict()["max_abs"][0] == a.max_abs[0]
    # an isolated orbit keeps max |z₀|; a family that does not move z₀ (the Hopf oscillator with
    # a still third state, translates along e₃) too
    still = shoot(_hopf(False), [0.55, 0.0, 0.2], np.pi)
    assert not still.isolated and still.amplitude == still.max_abs[0]
    assert still.amplitude == pytest.approx(r, rel=1e-4)


def test_stage_amplitude_and_extent_of_the_family(stage):
    """Another member of the stage's family (shot from a start shifted along the family) has
    other max |p₁| but the same amplitude; the search reports the part of the family it reached
    (the positions at which carriage 2 was found stuck)."""
    from workbench.verify.simulation.multi import MultiLoopFlow

    an, res = stage
    c = res.cycles[0]
    d = c.family_directions[:, 0]
    flow = MultiLoopFlow(an.loop, rtol=P.SIM_RTOL, atol=P.SIM_ATOL)
    other = shoot(flow, c.point + 0.2 * d / float(np.max(np.abs(d))) * c.max_abs[1], c.period)
    assert abs(other.max_abs[0] - c.max_abs[0]) > 0.1 * c.max_abs[0]
    # the amplitude is half the peak-to-peak of p₁, which a translate keeps; both are shot to
    # 1e-8 m (the shooting tolerance) on an orbit of size ≈ 1e-3 m
    assert other.amplitude == pytest.approx(c.amplitude, rel=1e-4)
    assert c.amplitude == pytest.approx(0.5 * (c.max_state[0] - c.min_state[0]), rel=1e-12)
    out = res.to_dict()["cycles"][0]
    assert out["amplitude"] == pytest.approx(c.amplitude) and out["max_abs"][0] == pytest.approx(c.max_abs[0])
    ext = out["family_extent"]
    lo, hi = np.array(ext["min_state"]), np.array(ext["max_state"])
    # the reported member lies inside the part of the family reached, and the search's starts
    # reached members at stuck positions of carriage 2 (p₂, index 1) more than 1 mm apart
    assert np.all(lo <= c.min_state + 1e-15) and np.all(hi >= c.max_state - 1e-15)
    assert hi[1] - lo[1] > 1e-3
    # carriage 2 (v₂, index 3) stays stuck on every member reached
    assert lo[3] == 0.0 and hi[3] == 0.0
