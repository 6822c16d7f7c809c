"""LuGre verification plant (workbench.verify.simulation.lugre; SPEC §1 "beyond the thesis").

References: the exact static-law Filippov simulation (workbench.verify.simulation.simulator) for the
stiff-bristle limit, and the closed-form presliding response of LuGre for a body pushed below
the breakaway force.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.models.friction import CoulombStatic, LuGre, branch_force
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.lugre import law_from_kernel, lugre_model, simulate_lugre
from workbench.verify.simulation.sampled import plant_loop
from workbench.verify.simulation.simulator import simulate

ARM = "thesis-6.5-rotating-arm"
FS_P, FS_N = 0.57, 0.51          # Table 6.1 breakaway torques [N·m]




def test_model_uses_the_plant_stribeck_curve(arm):
    r, _ = arm
    loop = closed_loop(r)
    curve = law_from_kernel(loop.friction)
    assert np.array_equal(curve.kernel_params(), r.plant.friction.kernel_params())
    m = lugre_model(loop, r.plant.friction)
    assert isinstance(m, LuGre)
    assert m.sigma0 == pytest.approx(1e4 * FS_P)                          # default 1e4·Fs
    assert m.sigma1 == pytest.approx(2 * math.sqrt(m.sigma0 * 0.026))      # critical damping
    assert m.sigma2 == 0.0
    P = loop.friction
    for v in (1e-4, 0.01, 0.07, 0.5, 3.0):
        assert m.g(v) == pytest.approx(branch_force(P[0], v), rel=1e-14)
        assert m.g(-v) == pytest.approx(branch_force(P[1], v), rel=1e-14)


def test_bad_arguments(arm):
    r, z0 = arm
    for kw, name in (({"sigma0": 0.0}, "sigma0"), ({"sigma0": -1.0}, "sigma0"),
                     ({"sigma1": -1.0}, "sigma1"), ({"sigma2": -0.1}, "sigma2"),
                     ({"method": "RK45"}, "method"),
                     ({"curve": CoulombStatic(Fc=0.4, Fs=0.5)}, "curve")):
        with pytest.raises(ValueError) as exc:
            simulate_lugre(r, z0, 0.01, **kw)
        assert str(exc.value).startswith(name + ":") and "\n" not in str(exc.value)


@pytest.mark.parametrize("u", [0.1 * FS_P, -0.1 * FS_N])
def test_pushed_body_creeps_only_by_the_presliding_displacement(arm, u):
    """Plant alone, step torque |u| = 0.1·Fs (well below breakaway), bristles relaxed at t = 0.

    Closed form: for monotone presliding with v ≪ vs, dζ/dx = 1 − σ0ζ/Fs, so the body stops when
    σ0ζ = u after x = −(Fs/σ0)·ln(1 − |u|/Fs) = 1.0536·u/σ0 (≈ u/σ0, the presliding
    displacement).  Asserted: that value to 1 % (the only deviation is the small dynamic
    overshoot of a critically damped presliding oscillation), ζ = u/σ0, the body at rest, no
    further creep between 1 s and 2 s, and x ∝ 1/σ0 (×10 in σ0 → ÷10 in x, to 1 %).
    (Near breakaway a *step* makes LuGre slip below Fs — u = 0.56 < Fs⁺ = 0.57 does — which is
    why the test stays at 0.1·Fs.)"""
    r, _ = arm
    pl = plant_loop(r.plant)
    fs = FS_P if u > 0 else FS_N
    xs = []
    for s0 in (1e4 * FS_P, 1e5 * FS_P):
        tr = simulate_lugre(pl, [0.0, 0.0, u], 2.0, sigma0=s0, curve=r.plant.friction)
        assert tr.completed and tr.method == "lugre"
        x = tr.final_state[0]
        pred = -(fs / s0) * math.log(1 - abs(u) / fs) * math.copysign(1.0, u)
        assert x == pytest.approx(pred, rel=1e-2)
        assert tr.stats["bristle_final"] == pytest.approx(u / s0, rel=1e-6)
        assert abs(tr.final_state[1]) < 1e-9
        assert abs(x - tr.at(1.0)[0]) <= 1e-4 * abs(u) / s0
        xs.append(x * s0)
    assert xs[1] == pytest.approx(xs[0], rel=1e-2)


def test_stiff_bristles_approach_the_exact_static_law(arm, arm_exact):
    """thesis-6.5-rotating-arm, nominal gains, σ0 = 1e4, 1e5, 1e6 × Fs⁺ (σ1 critically damped).

    Against LuGre the design made for the static law does not converge to the set-point: it
    hunts in a slow cycle (period ≈ 1.6 s) whose size is set by the presliding compliance —
    an unmodelled-dynamics effect the verification plant exists to reveal.  Measured: approach
    phase max_[0,1 s] |Δx| = 4.6e-3, 1.4e-3, 4.4e-4 rad (∝ σ0^(−1/2)); hunting amplitude
    max_[5,10 s] |x| = 3.1e-3, 1.5e-3, 8.2e-4 rad (≈ σ0^(−0.3)); the static loop is at 1e-13.
    Asserted: both decrease with every decade of σ0 (by ≥ 2.5× and ≥ 1.5×), and with the
    stiffest bristles the approach agrees to 1e-3 rad and the final position differs from the
    static one by ≤ 1.2e-3 rad (< 0.1 % of the 1.57-rad move; 1.5× the measured amplitude).
    """
    r, z0 = arm
    tt = np.linspace(0.0, 10.0, 4001)
    xs = arm_exact.at(tt)[:, 0]
    early, late = tt <= 1.0, tt >= 5.0
    d1, amp = [], []
    for s0 in (1e4 * FS_P, 1e5 * FS_P, 1e6 * FS_P):
        tr = simulate_lugre(r, z0, 10.0, sigma0=s0)
        assert tr.completed
        assert tr.regularisation["sigma0"] == s0
        xl = tr.at(tt)[:, 0]
        d1.append(float(np.max(np.abs(xl[early] - xs[early]))))
        amp.append(float(np.max(np.abs(xl[late]))))
        final_diff = abs(tr.final_state[0] - arm_exact.final_state[0])
    assert d1[1] < d1[0] / 2.5 and d1[2] < d1[1] / 2.5
    assert amp[1] < amp[0] / 1.5 and amp[2] < amp[1] / 1.5
    assert d1[2] <= 1e-3
    assert final_diff <= 1.2e-3
    assert abs(arm_exact.final_state[0]) < 1e-6


def test_stiff_solvers_agree(arm):
    """LSODA and Radau on the default LuGre loop (10 s): same final state to 1e-6 (the
    integration error is far below the effects above)."""
    r, z0 = arm
    a = simulate_lugre(r, z0, 10.0, method="LSODA")
    b = simulate_lugre(r, z0, 10.0, method="Radau")
    assert np.allclose(a.final_state, b.final_state, rtol=0, atol=1e-6)
    assert len(a.events) == len(b.events)
    assert a.z.shape[1] == 4 and len(a.stats["bristle"]) == len(a.t)
    assert "not a regularisation" in a.regularisation["name"]
