"""The regularised laws exist once, in the simulator: the switch model [2.13],
[4.3] (with κ = 0 the Karnopp band rule) and the arctan law [2.11], evaluated by the compiled
``_kernels.reg_forces`` that ``simulate(method="switch" | "arctan")`` integrates.

The loop is a unit mass on a unit spring, z = (x, v): ż = (v, −x − F), so c·A z = −x and the
force the friction must supply to keep v̇ = 0 is F_eq = −x (set the state to pick F_eq).
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models import friction as fr
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.loop import ClosedLoop

EPS = np.finfo(float).eps
# SPEC §6, Table 5.1 (asymmetric, δ = 1); rest interval [−0.5123, 0.5735]
T51 = fr.asymmetric(fr.ExponentialStribeck(Fc=0.3990, Fs=0.5735, vs=0.0688, delta=1.0),
                    fr.ExponentialStribeck(Fc=0.3887, Fs=0.5123, vs=0.0817, delta=1.0))
# SPEC §6, Table 6.1 with the branch viscous terms inside the law
T61 = fr.asymmetric(fr.ExponentialStribeck(Fc=0.39, Fs=0.57, vs=0.07, delta=1.0, Fv=0.082),
                    fr.ExponentialStribeck(Fc=0.38, Fs=0.51, vs=0.08, delta=1.0, Fv=0.079))


def _loop(law, damping=0.0):
    A = np.array([[0.0, 1.0], [-1.0, -damping]])
    return ClosedLoop(A, np.array([0.0, 1.0]), np.array([0.0, 1.0]), law.kernel_params())


def _force(P, x, v):
    F, _, fm, _ = K.reg_forces(np.array([x, v]), P)
    return F, fm


def test_switch_model_band_rule():
    loop = _loop(T51)
    eta = 1e-5  # the thesis's η (SPEC §1)
    P = loop.packed(method=K.METHOD_SWITCH, eta=eta, kappa=0.0)  # κ = 0: the Karnopp band rule
    # outside the band: the law's force, whatever F_eq (same formula: rounding only)
    for v in (-0.5, -2e-5, 2e-5, 0.3):
        for x in (-10.0, 0.0, 10.0):
            F, fm = _force(P, x, v)
            assert F == pytest.approx(float(T51.force(v)), rel=1e-14)
            assert fm == (K.SLIP_POS if v > 0 else K.SLIP_NEG)
    # inside: stuck → F = F_eq; F_eq beyond the rest interval → the bound it violates
    assert _force(P, -0.2, 1e-6) == (pytest.approx(0.2, abs=1e-15), K.STICK)
    assert _force(P, -0.9, -1e-6) == (0.5735, K.SLIP_POS)
    assert _force(P, 0.9, 0.0) == (-0.5123, K.SLIP_NEG)
    assert _force(P, 0.5, eta)[0] == pytest.approx(-0.5, abs=1e-15)   # |v| ≤ η is inside


def test_switch_model_stuck_phase_decays_velocity():
    """[4.4]–[4.5]: stuck inside the band, c·ż = −κ·v with κ the loop's own damping."""
    loop = _loop(T51, damping=0.071)
    assert loop.default_kappa() == pytest.approx(0.071, rel=1e-15)
    P = loop.packed(method=K.METHOD_SWITCH, eta=1e-5)
    for v in (-8e-6, 3e-6):
        z = np.array([-0.1, v])
        F, fm = _force(P, *z)
        vdot = float(loop.c @ (loop.A @ z - loop.b * F))
        assert fm == K.STICK and vdot == pytest.approx(-0.071 * v, rel=1e-9, abs=1e-18)


@pytest.mark.parametrize("eps", [1e2, 1e4, 1e6])
def test_arctan_law_converges_away_from_zero(eps):
    # [2.11]: |F_ε(v) − F(v)| = |F(v)|·(1 − (2/π)arctan(ε|v|)) ≤ |F(v)|·2/(π ε |v|) (since
    # π/2 − arctan(x) ≤ 1/x). The difference is computed by cancellation, so its rounding
    # error is a few ulp of |F|: slack 8·eps·|F|.
    P = _loop(T61).packed(method=K.METHOD_ARCTAN, eps=eps)
    v = np.concatenate([np.geomspace(1e-2, 5, 50), -np.geomspace(1e-2, 5, 50)])
    F = np.array([_force(P, 0.3, float(x))[0] for x in v])
    law = T61.force(v)
    assert np.all(np.abs(F - law) <= np.abs(law) * 2 / (np.pi * eps * np.abs(v)) + 8 * EPS * np.abs(law))
    assert _force(P, 0.3, 0.0)[0] == 0.0  # continuous through 0, whatever F_eq


def test_simulator_reports_the_regularisation():
    from workbench.verify.simulation.simulator import simulate

    loop = _loop(T61, damping=0.5)
    for method, key, value in (("switch", "eta", 1e-4), ("arctan", "eps", 1e3)):
        tr = simulate(loop, [1.0, 0.0], 2.0, method=method, **{key: value})
        assert tr.method == method and tr.regularisation[key] == value
        assert "numerical device" in tr.regularisation["note"]
    with pytest.raises(ValueError):
        simulate(loop, [1.0, 0.0], 1.0, method="switch", eta=0.0)
