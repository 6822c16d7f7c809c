"""objective="min-noise": the smallest certified mean-square bound from sampled measurement
noise to the error of the compensation's velocity argument, ŵ − w (kyp.py, SPEC §4, §6).

Table 6.1 arm (SPEC §6), sample time 2e-4 s (the rig's 5 kHz). The bound J ≥ |k|² + h‖G_sp‖₂²,
G_sp(s) = (E − kC)(sI − A + LC)⁻¹L, comes from an H2 LMI solved with the KYP LMI (common P); it
is re-checked by the Lyapunov equation and a frequency sweep (certificate.noise_rms), and here
once more by scipy.signal alone.

A closed-form floor (SPEC §4): with Y free the certified decay obeys ε < k − (|λ| − Fv)/J, so
every design with decay ε has k > ε + 95.75 and J > (ε + 95.75)² — the direct term k·n
dominates J on this plant, and no design at the same decay can lower RMS(ŵ − w) by more than
the observer's share h‖G_sp‖₂² (a few per cent of J here).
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
