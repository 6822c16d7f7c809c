"""objective="min-noise": the smallest certified mean-square bound from sampled measurement
noise to the error of the compensation's velocity argument, ŵ − w (kyp.py, SPEC §4, §6).

Table 6.1 arm (SPEC §6), sample time 2e-4 s (the rig's 5 kHz). The bound J ≥ |k|² + h‖G_sp‖₂²,
G_sp(s) = (E − kC)(sI − A + LC)⁻¹L, comes from an H2 LMI solved with the KYP LMI (common P); it
is re-checked by the Lyapunov equation and a frequency sweep (certificate.noise_rms), and here
once more by scipy.signal alone.

A closed-form floor (SPEC §4): a certificate with decay ε (Q ⪰ 2εP, BᵀP = H) is a KYP
certificate of M + εI, i.e. T(s − ε) is SPR, and the exact SPR set of T(s − ε) ([6.32] shifted,
derived by sympy below) contains k > ε − (λ + Fv)/J = ε + 95.75. So every design with decay ε has
k > ε + 95.75 and J > (ε + 95.75)², and the LMI minimising k at fixed decay reaches that floor
(tested below against the closed form). The direct term k·n therefore dominates J on this
plant: no design at the same decay can lower RMS(ŵ − w) by more than the observer's share
h‖G_sp‖₂² (about 1 % of J here) — a proven bound, not a shortfall of the optimiser.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
import scipy.signal as ss

from workbench.models.library import get_plant
from workbench.synthesis import synthesize
from workbench.synthesis.certificate import noise_rms
from workbench.synthesis.kyp import synthesize_observer

ARM = get_plant("rotating-arm-6.1")
NUM = ARM.numeric()
LAM = NUM.friction.sector_bound()
KMIN = -(LAM + ARM.params["Fv"]) / ARM.params["J"]     # 95.75 1/s, SPEC §4
H = 2e-4


def _J_scipy(L, k) -> float:
    # independent of workbench: impulse response of G_sp by scipy.signal, ∫|g(t)|² dt (Parseval)
    sysn = ss.StateSpace(NUM.A - L @ NUM.C, L, NUM.E - k @ NUM.C, np.zeros((1, 1)))
    t = np.linspace(0.0, 2.0, 400_001)
    _, g = ss.impulse(sysn, T=t)
    return float(k.ravel()[0] ** 2 + H * np.trapezoid(np.ravel(g) ** 2, t))


@pytest.mark.parametrize("decay", [6.0, 20.0])
def test_min_noise_is_certified_and_its_bound_holds(decay):
    d = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, objective="min-noise", decay=decay,
                            sample_time=H, n_freq=800)
    assert d.certificate.passed and d.decay_rate >= decay
    b = d.bounds
    J = _J_scipy(d.L, d.k)
    # the bound holds; the workbench's Lyapunov value agrees with scipy's impulse integral to
    # 1e-4 (the integral's step 5e-6 s against decays ≥ 6 1/s: error ≪ 1e-4 relative)
    assert J <= b["noise_J"] * (1 + 1e-6)
    assert b["noise_J_check"] == pytest.approx(J, rel=1e-4)
    # the closed-form floor, and the design sits within 1 % of it in the dominating term
    assert float(d.k[0, 0]) > decay + KMIN
    assert float(d.k[0, 0]) < 1.01 * (d.decay_rate + KMIN)
    json.dumps(d.to_dict(), allow_nan=False)


@pytest.mark.parametrize("decay", [6.0, 20.0])
def test_min_noise_is_no_noisier_than_min_gain_at_the_same_decay(decay):
    # measured by the same Lyapunov formula at h = 2e-4 s: 10459 vs 10469 (decay 6), 13554 vs
    # 13589 (decay 20): min-noise lowers the observer's share; 1e-3 slack for the solver
    n = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, objective="min-noise", decay=decay,
                            sample_time=H, n_freq=800)
    g = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, objective="min-gain", decay=decay, n_freq=800)
    Jn = noise_rms(NUM.A, NUM.C, NUM.E, n.L, n.k, H)["J"]
    Jg = noise_rms(NUM.A, NUM.C, NUM.E, g.L, g.k, H)["J"]
    assert Jn <= Jg * (1 + 1e-3)
    assert math.sqrt(Jn) > decay + KMIN and math.sqrt(Jg) > decay + KMIN


def test_min_noise_through_the_plant_layer():
    gs = synthesize(ARM, objective="min-noise", decay=6.0, n_freq=800)
    b = gs.params["bounds"]
    assert gs.certificate["passed"] and b["noise_J_check"] <= b["noise_J"] * (1 + 1e-6)


def test_decay_noise_front_is_monotone_and_names_unreachable_decays():
    # a larger decay constrains the same LMI more, so the smallest bound J cannot decrease
    # (1e-6 slack: solver accuracy); on the two-mass drive decays at or beyond the fixed-mode
    # bound c_s/(2J_l) = 0.833 1/s are listed as refused with the reason (tests/synthesis/test_reach.py)
    from workbench.synthesis.kyp import decay_noise_front

    pts, bad = decay_noise_front(NUM.A, NUM.B, NUM.C, NUM.E, LAM, [2.0, 6.0, 20.0, 60.0], sample_time=H)
    assert not bad and [p.decay_requested for p in pts] == [2.0, 6.0, 20.0, 60.0]
    J = [p.noise_J for p in pts]
    assert all(b >= a * (1 - 1e-6) for a, b in zip(J, J[1:]))
    assert all(p.decay_rate >= p.decay_requested for p in pts)
    tm = get_plant("two-mass-drive").numeric()
    pts2, bad2 = decay_noise_front(tm.A, tm.B, tm.C, tm.E, tm.friction.sector_bound(), [0.3, 0.9])
    assert [p.decay_requested for p in pts2] == [0.3]
    assert bad2[0]["decay"] == 0.9 and bad2[0]["kind"] == "input" and "out of reach" in bad2[0]["reason"]


def test_k_floor_is_the_exact_spr_set_of_the_shifted_transfer_function():
    # symbolic (sympy, rules.py's SPR conditions, no LMI): T(s − ε) from [6.32]; its exact SPR set
    # bounds k below by ε − (λ + Fv)/J, the floor every design at decay ε must clear
    import sympy as sp
    from workbench.synthesis.rules import (_arm_matrices, arm_symbols, observer_transfer, solve_condition,
                                           spr_conditions)

    S = arm_symbols()
    J, Fv, lam, k, l1, l2, s = (S[x] for x in ("J", "Fv", "lam", "k", "l1", "l2", "s"))
    eps = sp.Symbol("epsilon", positive=True)
    num, den = observer_transfer(*_arm_matrices(S), sp.Matrix([[l1], [l2]]), k, lam, s)
    spr = spr_conditions(sp.expand(num.subs(s, s - eps)), sp.expand(den.subs(s, s - eps)), s, (l2, l1, k))
    solved = {str(r.lhs): r for r in (solve_condition(e, (l2, l1, k)) for e in spr.conditions)}
    assert isinstance(solved["k"], sp.StrictGreaterThan)
    assert sp.simplify(solved["k"].rhs - (eps - (lam + Fv) / J)) == 0
    assert sp.simplify(solved["l1"].rhs - (eps + k)) == 0      # the zero of T(s − ε) stays stable
    # at ε = 0 this is SPEC §4's exact set (k > −(λ + Fv)/J = 95.75 for Table 6.1)
    kb = float(solved["k"].rhs.subs({eps: 0, J: ARM.params["J"], Fv: ARM.params["Fv"], lam: LAM}))
    assert kb == pytest.approx(KMIN, rel=1e-12) and KMIN == pytest.approx(95.75, abs=5e-3)


@pytest.mark.parametrize("decay", [2.0, 6.0, 20.0, 60.0])
def test_lmi_minimising_k_at_fixed_decay_reaches_the_closed_form_floor(decay):
    # the workbench's KYP LMI (kyp.py's min-k problem, the one max-decay starts from) at a fixed
    # decay: its smallest k is the closed form ε + 95.75 — the LMI neither certifies below the
    # floor nor is it conservative above it. Tolerance 1e-6 relative: Clarabel's tolerance 1e-8
    # and the margin P_s ⪰ 1e-7·(‖E_s‖/‖B_s‖)·I move k by ~1e-8 relative (≤ 8e-8 seen)
    from workbench.synthesis import kyp

    d = kyp._prepare(NUM.A, NUM.B, NUM.C, NUM.E, LAM)
    run = kyp._Runner(d, kyp._prepare_vertices(d, None), "CLARABEL")
    sol = run.solve(decay, objective="min-k", strict=True)
    assert sol is not None
    k = float(sol.K[0, 0])
    rate = run.lyapunov_rate(sol)          # the decay the solution actually has
    assert rate == pytest.approx(decay, rel=1e-6)
    assert k == pytest.approx(decay + KMIN, rel=1e-6)
    assert k >= (rate + KMIN) * (1 - 1e-6)


def test_k_floor_leaves_min_noise_at_most_one_percent_below_min_gain_on_the_65_arm():
    # the §6.5 arm (scenario thesis-6.5-rotating-arm, its main job's default decay ≈ 6 1/s, 5 kHz):
    # J ≥ k² > (ε + 95.75)² for every design at decay ε, so the RMS of ŵ − w of *any* design is at
    # least (ε + 95.75)/√J_min-gain = 0.994 of the min-gain design's (J by the Lyapunov equation
    # and, independently, by scipy's impulse response): a 30 % lower RMS is impossible there
    from workbench.models.scenario import get_scenario
    from workbench.pipeline import default_decay

    sc = get_scenario("thesis-6.5-rotating-arm")
    p = sc.resolve().plant
    assert np.allclose(p.A, NUM.A) and np.allclose(p.B, NUM.B) and np.allclose(p.C, NUM.C)
    decay = default_decay(sc)
    g = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, objective="min-gain", decay=decay, n_freq=800)
    n = synthesize_observer(NUM.A, NUM.B, NUM.C, NUM.E, LAM, objective="min-noise", decay=decay,
                            sample_time=H, n_freq=800)
    Jg, Jn = _J_scipy(g.L, g.k), _J_scipy(n.L, n.k)
    assert Jg == pytest.approx(noise_rms(NUM.A, NUM.C, NUM.E, g.L, g.k, H)["J"], rel=1e-4)
    floor = (decay + KMIN) / math.sqrt(Jg)          # the best RMS ratio any design can reach
    assert floor > 0.99
    assert math.sqrt(Jn / Jg) >= floor * (1 - 1e-6)  # min-noise sits between the floor and min-gain
    assert math.sqrt(Jn / Jg) <= 1 + 1e-3
