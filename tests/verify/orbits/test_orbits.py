"""Shooting, monodromy matrices, Floquet multipliers and the limit-cycle search, against
independent truths (closed forms), and on the Filippov simulator's nonsmooth closed loops."""
from __future__ import annotations

import json
import math

import numpy as np
import pytest

from workbench.verify.orbits.shooting import (FlowError, ODEFlow, PeriodicOrbit, ShootingError, SwitchedODEFlow,
                                     fd_monodromy, floquet, same_orbit, shoot)
from workbench.verify.orbits.search import detect_recurrence, initial_states, search_cycles

OM = 2 * np.pi


# ---------------------------------------------------------------------------------------------
# test systems with closed-form periodic orbits
# ---------------------------------------------------------------------------------------------

def hopf(mu: float, om: float = 2.0, *, rtol: float = 1e-11) -> ODEFlow:
    """Supercritical Hopf normal form ż = (μ + iω)z − |z|²z: cycle r = √μ, T = 2π/ω,
    multipliers 1 and exp(−2μT) = exp(−4πμ/ω)."""
    def f(z):
        x, y = z
        r2 = x * x + y * y
        return np.array([mu * x - om * y - x * r2, om * x + mu * y - y * r2])

    def J(z):
        x, y = z
        r2 = x * x + y * y
        return np.array([[mu - r2 - 2 * x * x, -om - 2 * x * y], [om - 2 * x * y, mu - r2 - 2 * y * y]])
    return ODEFlow(f, 2, jac=J, odd=True, rtol=rtol, atol=1e-13)


def subcritical_hopf(mu: float, om: float = OM, *, rtol: float = 1e-10, n_samples: int = 200) -> ODEFlow:
    """ṙ = μr + r³ − r⁵, θ̇ = ω: cycles r² = (1 ± √(1 + 4μ))/2, fold at μ = −1/4."""
    def f(z):
        x, y = z
        r2 = x * x + y * y
        g = mu + r2 - r2 * r2
        return np.array([x * g - om * y, y * g + om * x])

    def J(z):
        x, y = z
        r2 = x * x + y * y
        g = mu + r2 - r2 * r2
        dg = 2 - 4 * r2
        return np.array([[g + x * dg * x, -om + x * dg * y], [om + y * dg * x, g + y * dg * y]])
    return ODEFlow(f, 2, jac=J, odd=True, rtol=rtol, atol=1e-12, n_samples=n_samples)


def pitchfork_3d(nu: float, *, rtol: float = 1e-10) -> ODEFlow:
    """ż = (1 − r² − w²)z + iωz, ẇ = w(ν − w²): symmetric cycle w = 0 (r = 1) for all ν,
    symmetry breaking at ν = 0, asymmetric mirror pair w = ±√ν with r² = 1 − ν."""
    def f(z):
        x, y, w = z
        g = 1.0 - x * x - y * y - w * w
        return np.array([x * g - OM * y, y * g + OM * x, w * (nu - w * w)])

    def J(z):
        x, y, w = z
        g = 1.0 - x * x - y * y - w * w
        return np.array([[g - 2 * x * x, -OM - 2 * x * y, -2 * x * w],
                         [OM - 2 * x * y, g - 2 * y * y, -2 * y * w],
                         [0.0, 0.0, nu - 3 * w * w]])
    return ODEFlow(f, 3, jac=J, odd=True, rtol=rtol, atol=1e-12, n_samples=150)


def relay(a: float = 0.3, c: float = 0.2, *, rtol: float = 1e-11) -> SwitchedODEFlow:
    """ẍ + cẋ + x = a·sign(ẋ) (a pumping 'negative Coulomb' force, linear damping): a symmetric
    cycle with two transversal crossings of ẋ = 0. With ζ = c/2, ω_d = √(1 − ζ²),
    q = exp(−ζπ/ω_d): X = a(1 + q)/(1 − q), T = 2π/ω_d, nontrivial multiplier q² (the saltation
    matrices contribute ((X + a)/(X − a))² = q⁻² to det Φ)."""
    A = np.array([[0.0, 1.0], [-1.0, -c]])
    return SwitchedODEFlow(lambda z: A @ z + np.array([0.0, a]), lambda z: A @ z - np.array([0.0, a]),
                           lambda z: z[1], 2, grad_h=lambda z: np.array([0.0, 1.0]),
                           jac_plus=lambda z: A, jac_minus=lambda z: A, odd=True, rtol=rtol, atol=1e-13)


def relay_truth(a: float = 0.3, c: float = 0.2):
    z = c / 2
    wd = math.sqrt(1 - z * z)
    q = math.exp(-z * math.pi / wd)
    return a * (1 + q) / (1 - q), 2 * math.pi / wd, q * q


# ---------------------------------------------------------------------------------------------
# smooth: Hopf normal form
# ---------------------------------------------------------------------------------------------

@pytest.mark.parametrize("mu,om", [(0.3, 2.0), (0.05, 5.0)])
def test_hopf_cycle_closed_form(mu, om):
    fl = hopf(mu, om)
    orb = shoot(fl, [1.3 * math.sqrt(mu), 0.2 * math.sqrt(mu)], 1.1 * 2 * math.pi / om)
    assert orb.period == pytest.approx(2 * math.pi / om, rel=1e-9)
    assert np.hypot(*orb.point) == pytest.approx(math.sqrt(mu), rel=1e-8)
    assert orb.amplitude == pytest.approx(math.sqrt(mu), rel=1e-4)        # max |x| from samples
    assert orb.trivial_error < 1e-6
    nontriv = orb.nontrivial
    assert nontriv.size == 1
    assert abs(nontriv[0] - math.exp(-4 * math.pi * mu / om)) < 1e-7
    assert orb.stable and orb.symmetric
    assert orb.identity_error < 1e-6                                       # Φ f(x) = f(φ_T x)
    # half-period map M = −Φ_{T/2}: eigenvalues 1 and exp(−2πμ/ω)
    hw = np.sort(np.abs(orb.half_multipliers))
    assert hw[0] == pytest.approx(math.exp(-2 * math.pi * mu / om), rel=1e-6)
    assert hw[1] == pytest.approx(1.0, abs=1e-6)
    assert orb.residual < 1e-8


def test_analytic_and_fd_monodromy_agree_smooth():
    fl = hopf(0.3, 2.0)
    orb = shoot(fl, [0.6, 0.0], 3.0)
    _, Phi, _ = fl(orb.point, orb.period, True)
    Pfd = fd_monodromy(fl, orb.point, orb.period)
    assert np.max(np.abs(Phi - Pfd)) < 1e-6
    orb_fd = shoot(fl, [0.6, 0.0], 3.0, monodromy="fd", symmetric=False)
    assert orb_fd.monodromy_method == "fd"
    assert np.allclose(np.sort(orb_fd.multipliers.real), np.sort(orb.multipliers.real), atol=1e-6)


def test_full_and_half_period_shooting_agree():
    fl = hopf(0.3, 2.0)
    a = shoot(fl, [0.6, 0.1], 3.0, symmetric=True)
    b = shoot(fl, [0.6, 0.1], 3.0, symmetric=False)
    assert a.period == pytest.approx(b.period, rel=1e-9)
    assert same_orbit(a, b)
    assert np.allclose(np.sort(np.abs(a.multipliers)), np.sort(np.abs(b.multipliers)), atol=1e-7)


def test_shooting_fails_cleanly_without_a_cycle():
    fl = hopf(-0.5, 2.0)       # stable focus, no cycle
    with pytest.raises(ShootingError):
        shoot(fl, [0.5, 0.0], 3.0, max_iter=15)


def test_periodic_orbit_to_dict_is_json():
    orb = shoot(hopf(0.3, 2.0), [0.6, 0.0], 3.0)
    d = orb.to_dict()
    json.dumps(d)
    for key in ("period", "amplitude", "max_abs", "floquet", "stable", "stick_phases", "symmetric",
                "trivial_error"):
        assert key in d
    assert d["floquet"][0] == [pytest.approx(1.0, abs=1e-6), pytest.approx(0.0, abs=1e-9)]


# ---------------------------------------------------------------------------------------------
# nonsmooth reference: relay oscillator, saltation matrices
# ---------------------------------------------------------------------------------------------

def test_relay_cycle_closed_form_and_saltation():
    X, T, mult = relay_truth()
    fl = relay()
    orb = shoot(fl, [1.2 * X, 0.3], 1.1 * T)
    assert orb.period == pytest.approx(T, rel=1e-9)
    assert orb.max_abs[0] == pytest.approx(X, rel=1e-4)
    assert orb.trivial_error < 1e-6
    assert abs(orb.nontrivial[0] - mult) < 1e-7
    assert orb.event_counts == {"crossing": 2}
    assert orb.symmetric and orb.stable
    # saltation-based monodromy against central finite differences of the flow
    _, Phi, _ = fl(orb.point, orb.period, True)
    Pfd = fd_monodromy(fl, orb.point, orb.period)
    assert np.max(np.abs(Phi - Pfd)) < 1e-5
    # without the saltation matrices the multipliers would be wrong: det Φ = q² ≠ exp(−cT)
    assert abs(np.linalg.det(Phi) - mult) < 1e-7
    assert abs(np.linalg.det(Phi) - math.exp(-0.2 * T)) > 0.1


def test_relay_cycle_fd_shooting():
    X, T, mult = relay_truth(0.5, 0.4)
    orb = shoot(relay(0.5, 0.4), [X, 0.0], T, monodromy="fd", symmetric=False)
    assert orb.period == pytest.approx(T, rel=1e-8)
    assert abs(orb.nontrivial[0] - mult) < 1e-5


def test_switched_flow_refuses_sliding():
    with pytest.raises(FlowError):
        relay()(np.array([0.1, 0.0]), 5.0)        # |x| < a at v = 0: repulsive, not a crossing
    with pytest.raises(FlowError):
        relay(a=-0.3)(np.array([2.0, 0.5]), 50.0)  # ordinary Coulomb friction: ends sticking


# ---------------------------------------------------------------------------------------------
# symmetric systems: mirror pairs
# ---------------------------------------------------------------------------------------------

def test_mirror_pair_of_asymmetric_cycles():
    nu = 0.36
    fl = pitchfork_3d(nu)
    up = shoot(fl, [0.8, 0.0, 0.5], 1.0)
    down = shoot(fl, [0.8, 0.0, -0.5], 1.0)
    assert not up.symmetric and not down.symmetric
    assert up.max_state[2] == pytest.approx(math.sqrt(nu), rel=1e-6)
    assert down.min_state[2] == pytest.approx(-math.sqrt(nu), rel=1e-6)
    assert np.hypot(up.point[0], up.point[1]) == pytest.approx(math.sqrt(1 - nu), rel=1e-7)
    assert not same_orbit(up, down)
    assert same_orbit(up.mirror(), down) and same_orbit(down.mirror(), up)
    # multipliers exp(−2(1 − ν)T), exp(−2νT), T = 1
    nt = np.sort(np.abs(up.nontrivial))
    assert nt == pytest.approx(np.sort([math.exp(-2 * (1 - nu)), math.exp(-2 * nu)]), rel=1e-6)
    # the symmetric cycle w = 0 is unstable for ν > 0 (multiplier e^{νT})
    sym = shoot(fl, [1.0, 0.0, 0.0], 1.0)
    assert sym.symmetric and not sym.stable
    assert sym.spectral_radius == pytest.approx(math.exp(nu), rel=1e-6)
    # half-map eigenvalue −e^{ν T/2}: the symmetry-breaking direction
    assert np.min(np.abs(sym.half_multipliers + math.exp(nu / 2))) < 1e-6


def test_floquet_trivial_by_alignment():
    Phi = np.array([[1.0, 0.2], [0.0, 0.999]])   # two multipliers near 1
    w, ti, _ = floquet(Phi, np.array([1.0, 0.0]))
    assert w[ti] == pytest.approx(1.0)


# ---------------------------------------------------------------------------------------------
# search
# ---------------------------------------------------------------------------------------------

def test_initial_states_seeded_and_in_box():
    a = initial_states(([-1, 0], [1, 2]), 20, seed=3)
    b = initial_states(([-1, 0], [1, 2]), 20, seed=3)
    assert a.shape == (20, 2) and np.array_equal(a, b)
    assert np.all(a[:, 0] >= -1) and np.all(a[:, 0] <= 1) and np.all(a[:, 1] >= 0) and np.all(a[:, 1] <= 2)
    h = initial_states(([-1, 0], [1, 2]), 7, method="halton", seed=1)
    assert h.shape == (7, 2)


def test_initial_states_are_scipy_qmc_points_also_from_the_cache(tmp_path, monkeypatch):
    """The cached unit points are SciPy's own (reference: qmc.Sobol / qmc.Halton scaled by
    qmc.scale, bit for bit), on the miss that fills the cache and on the hit that reads it."""
    from scipy.stats import qmc

    import workbench.verify.orbits.search as search

    monkeypatch.setenv("WORKBENCH_CACHE_DIR", str(tmp_path))
    lo, hi = np.array([-1.5, -12.0, -1.8, 0.0]), np.array([1.5, 12.0, 1.8, 1e-3])
    refs = {"sobol": qmc.scale(qmc.Sobol(4, scramble=True, seed=5).random_base2(5)[:23], lo, hi),
            "halton": qmc.scale(qmc.Halton(4, scramble=True, seed=5).random(23), lo, hi)}
    for method, ref in refs.items():
        assert np.array_equal(initial_states((lo, hi), 23, seed=5, method=method), ref)
    assert len(list(tmp_path.glob("qmc-points-*.pkl"))) == 2
    monkeypatch.setattr(search, "_unit_qmc", lambda *a: pytest.fail("cache miss on the second call"))
    for method, ref in refs.items():
        assert np.array_equal(initial_states((lo, hi), 23, seed=5, method=method), ref)
    # a box that is flat in one state (hi = lo there) keeps that state fixed
    flat = initial_states(([-1.0, 2.0], [1.0, 2.0]), 4, seed=0, method="random")
    assert np.all(flat[:, 1] == 2.0) and np.ptp(flat[:, 0]) > 0


def test_search_relay_finds_the_one_cycle_and_records_what_was_searched():
    X, T, mult = relay_truth()
    res = search_cycles(relay(rtol=1e-10), ([-4.0, -4.0], [4.0, 4.0]), n_initial=8, horizon=80.0, seed=1)
    assert len(res.cycles) == 1
    c = res.cycles[0]
    assert c.period == pytest.approx(T, rel=1e-8) and c.max_abs[0] == pytest.approx(X, rel=1e-4)
    d = res.to_dict()
    json.dumps(d)
    s = d["searched"]
    assert s["n_initial"] == 8 and s["horizon"] == 80.0 and s["seed"] == 1 and s["box"]["lo"] == [-4.0, -4.0]
    assert d["outcomes"]["recurrent"] + d["outcomes"]["flow_failed"] + d["outcomes"]["rest"] \
        + d["outcomes"]["no_recurrence"] == 8
    assert d["cycles"][0]["hits"] >= 1


def test_search_cycle_coexisting_with_attracting_equilibrium():
    mu = -0.1   # stable origin, unstable cycle r² ≈ 0.113, stable cycle r² ≈ 0.887
    fl = subcritical_hopf(mu, rtol=1e-9)
    res = search_cycles(fl, ([-1.2, -1.2], [1.2, 1.2]), n_initial=8, horizon=30.0,
                        extra_initial=[[0.05, 0.0]])          # starts inside the unstable cycle
    r_out = math.sqrt((1 + math.sqrt(1 + 4 * mu)) / 2)
    assert len(res.cycles) == 1
    assert np.hypot(*res.cycles[0].point) == pytest.approx(r_out, rel=1e-7)
    assert res.cycles[0].stable
    assert res.outcomes["no_recurrence"] + res.outcomes["rest"] >= 1   # the extra state decays


def test_search_adds_mirror_images():
    res = search_cycles(pitchfork_3d(0.36), ([-1, -1, 0.2], [1, 1, 0.8]), n_initial=4, horizon=20.0)
    assert len(res.cycles) == 2
    a, b = res.cycles
    assert not a.symmetric and same_orbit(a.mirror(), b)
    assert res.mirror_added == [False, True]


def test_detect_recurrence_on_samples():
    fl = hopf(0.3, 2.0)
    tr = fl.trajectory(np.array([0.55, 0.0]), 20.0)
    rec = detect_recurrence(tr, t_from=10.0, vi=1, rec_tol=1e-3)
    assert rec.found and rec.period == pytest.approx(math.pi, rel=1e-3)


# ---------------------------------------------------------------------------------------------
# the Filippov simulator's closed loops (thesis-7.5, S6)
# ---------------------------------------------------------------------------------------------

J_ARM, FV, FC, FS, VS = 0.0260, 0.0710, 0.4195, 0.5005, 0.15


def _s6_loop(alpha: float, Kp: float, Kd: float):
    from workbench.verify.simulation import loop as cl
    A = np.array([[0.0, 1.0], [-Kp / J_ARM, -(Kd + FV) / J_ARM]])
    b = np.array([0.0, 1.0 / J_ARM])
    c = np.array([0.0, 1.0])
    row = [1.0, FC, FS, VS, 2.0, 0.0]          # exponential Stribeck, δ = 2 (Table 4.1)
    fr = np.array([row, row])
    return cl.ClosedLoop(A=A, b=b, c=c, friction=fr, d=b.copy(), g=c.copy(), h=np.zeros(2),
                         compensation=fr.copy(), comp_scale=alpha, merged=True, position_index=0,
                         state_names=("x", "xdot"))


def _s6_reference_flow(alpha: float, Kp: float, Kd: float) -> SwitchedODEFlow:
    """The same loop away from v = 0 sliding (crossings only): J v̇ = −Kp x − (Kd+Fv)v − (1−α)F(v)."""
    def g(v):
        return FC + (FS - FC) * np.exp(-(abs(v) / VS) ** 2)

    def fp(z):
        return np.array([z[1], (-Kp * z[0] - (Kd + FV) * z[1] - (1 - alpha) * g(z[1])) / J_ARM])

    def fm(z):
        return np.array([z[1], (-Kp * z[0] - (Kd + FV) * z[1] + (1 - alpha) * g(z[1])) / J_ARM])
    return SwitchedODEFlow(fp, fm, lambda z: z[1], 2, grad_h=lambda z: np.array([0.0, 1.0]), odd=True,
                           rtol=1e-11, atol=1e-13)


def test_s6_reference_flow_has_stable_cycle_underdamped():
    """Independent of the simulator: the underdamped overcompensated loop has a stable symmetric
    cycle crossing v = 0 outside the repelling part of the equilibrium set."""
    alpha, Kp, Kd = 1.2, 1.0, 0.2
    assert (Kd + FV) ** 2 < 4 * Kp * J_ARM
    fl = _s6_reference_flow(alpha, Kp, Kd)
    res = search_cycles(fl, ([-1.0, -3.0], [1.0, 3.0]), n_initial=4, horizon=30.0,
                        extra_initial=[[0.5, 0.0]])
    assert len(res.cycles) == 1
    orb = res.cycles[0]
    assert orb.stable and orb.symmetric and orb.trivial_error < 1e-6
    assert orb.max_abs[0] > (alpha - 1) * FS / Kp      # around the equilibrium set
    _, Phi, _ = fl(orb.point, orb.period, True)
    assert np.max(np.abs(Phi - fd_monodromy(fl, orb.point, orb.period))) < 1e-4


@pytest.mark.parametrize("Kd,expect_cycle", [(0.2, True), (0.8, False)])
def test_s6_overcompensated_cycle_iff_underdamped(Kd, expect_cycle):
    """thesis-7.5: a stable closed orbit exists iff (Kd + Fv)² < 4 Kp J (α = 1.2, Kp = 1)."""
    alpha, Kp = 1.2, 1.0
    from workbench.verify.orbits.shooting import ClosedLoopFlow

    loop = _s6_loop(alpha, Kp, Kd)
    fl = ClosedLoopFlow(loop)
    res = search_cycles(fl, ([-1.0, -3.0], [1.0, 3.0]), n_initial=8, horizon=40.0, seed=0)
    stable = [c for c in res.cycles if c.stable]
    if expect_cycle:
        assert len(stable) == 1, res.to_dict()
        orb = stable[0]
        assert orb.trivial_error < 1e-6
        assert orb.symmetric
        # saltation monodromy agrees with the independent reference flow
        ref = shoot(_s6_reference_flow(alpha, Kp, Kd), orb.point, orb.period)
        assert orb.period == pytest.approx(ref.period, rel=1e-6)
        assert abs(orb.nontrivial[0] - ref.nontrivial[0]) < 1e-5
        # Φ f(x) = f(φ_T(x)) per orbit
        assert orb.identity_error < 1e-5
        _, Phi, _ = fl(orb.point, orb.period, True)
        assert np.max(np.abs(Phi - fd_monodromy(fl, orb.point, orb.period))) < 1e-3
    else:
        assert stable == [], res.to_dict()
