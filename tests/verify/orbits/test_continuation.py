"""Pseudo-arclength continuation, bifurcation detection/location, branch switching, diagrams
and automatic tuning, against closed forms."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from workbench.verify.orbits.bifurcation import BifurcationDiagram
from workbench.verify.orbits.continuation import (ContinuationSettings, bifurcation_diagram, continue_orbit,
                                           tune)
from workbench.verify.orbits.shooting import ODEFlow, shoot
from workbench.verify.orbits.search import search_cycles

from .test_orbits import OM, pitchfork_3d, relay, relay_truth, subcritical_hopf

LOC_TOL = 1e-6   # stated location tolerance (parameter units) for the closed-form checks


def _r2(mu, sign):
    return (1 + sign * math.sqrt(1 + 4 * mu)) / 2


@pytest.fixture(scope="module")
def subcritical_diagram():
    mu0 = 0.5
    orb = shoot(subcritical_hopf(mu0), [math.sqrt(_r2(mu0, 1)) * 1.01, 0.0], 1.0)
    return bifurcation_diagram(subcritical_hopf, (-0.5, 0.5), param_name="mu", starts=[(mu0, orb)],
                               quiet=True)


def test_fold_of_cycles_located_in_closed_form(subcritical_diagram):
    d = subcritical_diagram
    folds = d.of_type("fold")
    assert len(folds) == 1
    f = folds[0]
    assert abs(f.param - (-0.25)) < LOC_TOL
    assert f.period == pytest.approx(1.0, rel=1e-8)
    assert math.hypot(*f.point) == pytest.approx(math.sqrt(0.5), abs=1e-3)
    assert f.details["stable_before_after"] == [True, False]
    # no spurious detections
    assert {b.type for b in d.bifurcations} == {"fold"}


def test_branch_points_match_closed_form(subcritical_diagram):
    br = subcritical_diagram.branches[0]
    assert br.kind == "symmetric"
    for p in br.points:
        r = math.hypot(*p.point)
        # which of the two cycles: stable = outer
        sign = 1 if p.stable else -1
        if abs(p.param + 0.25) > 1e-3:
            assert r ** 2 == pytest.approx(_r2(p.param, sign), abs=1e-6)
            lam = p.param + 3 * r ** 2 - 5 * r ** 4             # radial Floquet exponent, T = 1
            nontriv = np.delete(p.multipliers, np.argmin(np.abs(p.multipliers - 1)))
            assert abs(nontriv[0] - math.exp(lam)) < 1e-6
        assert p.trivial_error < 1e-6
        assert p.period == pytest.approx(1.0, rel=1e-8)


def test_branch_stops_where_the_cycle_collapses_onto_the_equilibrium(subcritical_diagram):
    br = subcritical_diagram.branches[0]
    assert br.stop_reasons["forward"].startswith("parameter bound")
    why = br.stop_reasons["backward"]
    assert "shrinks onto an equilibrium" in why
    lo, hi = br.param_span
    assert lo == pytest.approx(-0.25, abs=LOC_TOL)        # the located fold is a branch point
    assert hi == pytest.approx(0.5)
    # the unstable branch ends near the Hopf point μ = 0
    assert abs(br.points[0].param) < 0.02 and br.points[0].amplitude < 0.15


def test_symmetry_breaking_and_branch_switching_onto_mirror_pair():
    nu0 = -0.5
    orb = shoot(pitchfork_3d(nu0), [1.02, 0.0, 0.0], 1.0)
    d = bifurcation_diagram(pitchfork_3d, (-0.5, 0.8), param_name="nu", starts=[(nu0, orb)], quiet=True)
    sbs = d.of_type("symmetry_breaking")
    assert len(sbs) == 1 and abs(sbs[0].param) < LOC_TOL
    assert len(sbs[0].switched_to) == 2
    assert {b.type for b in d.bifurcations} == {"symmetry_breaking"}
    sym = d.branch(0)
    assert sym.kind == "symmetric"
    assert all(p.stable == (p.param < 0) for p in sym.points if abs(p.param) > 1e-6)
    a, m = (d.branch(i) for i in sbs[0].switched_to)
    assert a.kind == m.kind == "asymmetric" and m.mirror_of == a.id
    assert a.stop_reasons["forward"].startswith("parameter bound")
    assert a.param_span[1] == pytest.approx(0.8)
    assert a.points[0].symmetric and a.points[0].param == pytest.approx(sbs[0].param)   # starts at the SB point
    for p in a.points[1:]:
        w = p.max_state[2]
        assert w == pytest.approx(math.sqrt(p.param), abs=1e-6)
        assert math.hypot(p.point[0], p.point[1]) == pytest.approx(math.sqrt(1 - p.param), abs=1e-6)
        assert p.stable and not p.symmetric
        nt = np.sort(np.abs(np.delete(p.multipliers, np.argmin(np.abs(p.multipliers - 1)))))
        assert nt == pytest.approx(np.sort([math.exp(-2 * (1 - p.param)), math.exp(-2 * p.param)]), abs=1e-5)
    for pa, pm in zip(a.points, m.points):
        assert pm.param == pa.param and np.allclose(pm.max_state, -pa.min_state)


def _ns_family(nu, Om=2 * np.pi * 0.3):
    def f(z):
        x, y, u, w = z
        g = 1 - x * x - y * y
        q = u * u + w * w
        return np.array([x * g - OM * y, y * g + OM * x, nu * u - Om * w - q * u, Om * u + nu * w - q * w])
    return ODEFlow(f, 4, odd=True, rtol=1e-10, atol=1e-12, n_samples=80)


def _pd_family(nu):
    """The normal direction (a, b) turns by half a revolution per period with growth ν along it:
    multipliers 1, e^{-2}, −e^{ν}, −e^{−1}; period doubling at ν = 0. Not odd."""
    def f(z):
        x, y, a, b = z
        r = math.hypot(x, y)
        g = 1 - r * r
        c, s = x / r, y / r
        M = 0.5 * (nu - 1) * np.eye(2) + 0.5 * (nu + 1) * np.array([[c, s], [s, -c]]) \
            + 0.5 * OM * np.array([[0, -1], [1, 0]])
        ab = M @ np.array([a, b])
        return np.array([x * g - OM * y, y * g + OM * x, ab[0], ab[1]])
    return ODEFlow(f, 4, odd=False, rtol=1e-10, atol=1e-12, n_samples=80)


def test_neimark_sacker_detected_and_located():
    orb = shoot(_ns_family(-0.3), [1.0, 0.0, 0.0, 0.0], 1.0)
    d = bifurcation_diagram(_ns_family, (-0.3, 0.3), param_name="nu", starts=[(-0.3, orb)], quiet=True)
    assert [b.type for b in d.bifurcations] == ["neimark_sacker"]
    ns = d.bifurcations[0]
    assert abs(ns.param) < LOC_TOL
    assert abs(abs(ns.details["angle"]) - 2 * np.pi * 0.3) < 1e-4   # e^{±iΩT}


def test_period_doubling_detected_and_located():
    orb = shoot(_pd_family(-0.3), [1.0, 0.0, 0.0, 0.0], 1.0)
    s = ContinuationSettings(h_max=0.15)
    br, bifs, _ = continue_orbit(_pd_family, orb, -0.3, (-0.3, 0.3), param_name="nu", settings=s)
    assert [b.type for b in bifs] == ["period_doubling"]
    assert abs(bifs[0].param) < LOC_TOL
    assert min(abs(bifs[0].multipliers + 1)) < 1e-6


def test_relay_family_continuation_against_closed_form():
    """Nonsmooth (saltation) continuation in the damping c of the relay oscillator."""
    c0 = 0.2
    X, T, _ = relay_truth(0.3, c0)
    orb = shoot(relay(0.3, c0), [X, 0.0], T)
    br, bifs, _ = continue_orbit(lambda c: relay(0.3, c, rtol=1e-10), orb, c0, (0.1, 0.6), param_name="c",
                                 settings=ContinuationSettings(h_max=0.2))
    assert bifs == []
    assert br.param_span == pytest.approx((0.1, 0.6))
    for p in br.points:
        Xc, Tc, mc = relay_truth(0.3, p.param)
        assert p.period == pytest.approx(Tc, rel=1e-7)
        assert p.max_abs[0] == pytest.approx(Xc, rel=1e-3)
        nt = np.delete(p.multipliers, np.argmin(np.abs(p.multipliers - 1)))
        assert abs(nt[0] - mc) < 1e-6


def test_diagram_json_roundtrip_and_plot(subcritical_diagram, tmp_path):
    d = subcritical_diagram
    out = tmp_path / "d.json"
    text = d.to_json(out)
    data = json.loads(text)
    assert data["param_name"] == "mu"
    b0 = data["branches"][0]
    for key in ("param", "period", "amplitude", "max_abs", "floquet", "stable", "stick_phases", "symmetric"):
        assert key in b0["points"][0]
    assert data["bifurcations"][0]["type"] == "fold" and data["bifurcations"][0]["branch"] == 0
    back = BifurcationDiagram.from_json(out)
    assert len(back.branches[0].points) == len(d.branches[0].points)
    assert back.bifurcations[0].param == d.bifurcations[0].param
    png = tmp_path / "d.png"
    fig = d.plot(png)
    assert png.stat().st_size > 5000
    ax = fig.axes[0]
    styles = {ln.get_linestyle() for ln in ax.lines}
    assert "-" in styles and "--" in styles


def test_tuning_proposes_cycle_free_value_beyond_the_fold(subcritical_diagram):
    d = subcritical_diagram
    # linear stability of the origin: μ < 0; bound decreasing towards the fold (e.g. Fc/Kc-like)
    res = tune(d, linear_range=(-0.5, 0.0), bound_fn=lambda mu: -mu, margin=0.05,
               verify=lambda mu: search_cycles(subcritical_hopf(mu, rtol=1e-9), ([-1.2, -1.2], [1.2, 1.2]),
                                               n_initial=4, horizon=20.0))
    assert res.no_cycle_intervals[0][0] == pytest.approx(-0.5)
    assert res.no_cycle_intervals[0][1] == pytest.approx(-0.25, abs=LOC_TOL)
    assert res.last_fold == pytest.approx(-0.25, abs=LOC_TOL)
    assert res.proposed == pytest.approx(-0.25 - 0.05, abs=1e-5)   # margin 5 % of the range width
    assert res.bound_at_proposed == pytest.approx(0.30, abs=1e-5)
    assert res.verified["n_cycles"] == 0
    json.dumps(res.to_dict())


def test_parametric_flow_polynomial_interpolation_of_loops():
    from dataclasses import dataclass

    from workbench.verify.orbits.continuation import ParametricFlow

    @dataclass(frozen=True)
    class FakeLoop:
        A: np.ndarray
        b: np.ndarray
        c: np.ndarray
        friction: np.ndarray
        comp_scale: float = 0.0

    calls = []

    def poly(p):
        calls.append(p)
        return FakeLoop(np.array([[0, 1], [-p * p, 0.5 - p]]), np.array([0, 1.0]), np.array([0, 1.0]),
                        np.ones((2, 6)), 1.0 + 0 * p)

    fam = ParametricFlow(poly)
    fam.set_range(2.5, 19)
    fam.loop(5.0)
    assert fam.poly_info["degree"] == 2
    n0 = len(calls)
    L = fam.loop(7.3)
    assert len(calls) == n0                                   # no factory call any more
    assert np.allclose(L.A, [[0, 1], [-7.3 ** 2, 0.5 - 7.3]], rtol=1e-12, atol=1e-12)

    def not_poly(p):
        return FakeLoop(np.array([[0, 1], [-math.exp(p), 0.0]]), np.array([0, 1.0]), np.array([0, 1.0]),
                        np.ones((2, 6)))
    fam2 = ParametricFlow(not_poly)
    fam2.set_range(0.0, 3.0)
    fam2.loop(1.0)
    assert fam2.poly_info["degree"] is None
    assert fam2.loop(2.0).A[1, 0] == pytest.approx(-math.exp(2.0), rel=1e-15)


def test_s6_cycle_branch_ends_before_the_underdamping_boundary():
    """thesis-7.5 (α = 1.2, Kp = 1): continuing the closed orbit in Kd. Its period grows without
    bound near Kd ≈ 0.2444 (the orbit runs into the extremal equilibria ±(α − 1)Fs/Kp); the
    underdamping boundary (Kd + Fv)² = 4KpJ is Kd = 0.2515. Between the two no cycle exists."""
    from workbench.verify.orbits.shooting import ClosedLoopFlow

    from .test_orbits import FV, J_ARM, _s6_loop

    res = search_cycles(ClosedLoopFlow(_s6_loop(1.2, 1.0, 0.2)), ([-1.0, -3.0], [1.0, 3.0]), n_initial=4,
                        horizon=40.0)
    orb = res.cycles[0]
    br, bifs, _ = continue_orbit(lambda kd: _s6_loop(1.2, 1.0, kd), orb, 0.2, (0.1, 0.5), param_name="Kd",
                                 directions=(1,))
    why = br.stop_reasons["forward"]
    assert "period grows without bound" in why
    kd_end = br.param_span[1]
    assert 0.240 < kd_end < 0.2445
    assert kd_end < 2 * math.sqrt(J_ARM) - FV                     # before the underdamping boundary
    assert all(p.stable for p in br.points)
    assert br.points[-1].amplitude == pytest.approx(0.2 * 0.5005, rel=2e-3)  # ≈ (α − 1)Fs/Kp
    res2 = search_cycles(ClosedLoopFlow(_s6_loop(1.2, 1.0, 0.248)), ([-1.0, -3.0], [1.0, 3.0]), n_initial=4,
                         horizon=40.0)
    assert res2.cycles == []


def test_thesis_45_symmetric_branch_fold_and_symmetry_breaking():
    """thesis-4.5-rotating-arm: the symmetric cycle continued from r = 8 in both directions
    (regression values, with the fold checked against natural-parameter shooting)."""
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import loop_factory
    from workbench.verify.orbits.shooting import ClosedLoopFlow

    fac = loop_factory(get_scenario("thesis-4.5-rotating-arm"), "r")
    res = search_cycles(ClosedLoopFlow(fac(8.0)), ([-0.5, -2, -0.5, -2], [0.5, 2, 0.5, 2]), n_initial=4,
                        horizon=40.0)
    orb = [c for c in res.cycles if c.symmetric][0]
    assert orb.stick_phases == 0 and orb.stable
    br, bifs, _ = continue_orbit(fac, orb, 8.0, (2.5, 19.0), param_name="r",
                                 settings=ContinuationSettings(switch_branches=False))
    kinds = {b.type: [x.param for x in bifs if x.type == b.type] for b in bifs}
    assert len(kinds["fold"]) == 1 and 17.70 < kinds["fold"][0] < 17.76
    fold = [b for b in bifs if b.type == "fold"][0]
    assert np.max(np.abs(np.delete(fold.multipliers, np.argmin(np.abs(fold.multipliers - 1))))) > 0.9
    sb = sorted(kinds["symmetry_breaking"])
    assert len(sb) == 2 and abs(sb[0] - 3.8495) < 1e-3 and abs(sb[1] - 5.5225) < 1e-3
    assert "discontinuous" in kinds                      # stick phases appear / disappear on the branch
    # natural-parameter shooting from the fold orbit: a cycle just below the fold, none above
    near = shoot(ClosedLoopFlow(fac(fold.param - 0.01)), fold.point, fold.period)
    assert near.spectral_radius == pytest.approx(1.0, abs=0.6)
    from workbench.verify.orbits.shooting import ShootingError
    with pytest.raises(ShootingError):
        shoot(ClosedLoopFlow(fac(fold.param + 0.02)), fold.point, fold.period, max_iter=15)
