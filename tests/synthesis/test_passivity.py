"""workbench.synthesis.is_spr on python-control's own passivity cases.

The cases are those of python-control's ``control/tests/passivity_test.py`` (upstream, with the
ill-conditioned ``A·1e12`` edge case that the installed 0.10.2 suite no longer carries). SPR is
stronger than the passivity ``ispassive`` tests, so for every case: ``ispassive`` False ⇒
``is_spr`` False, and the SPR verdict is the closed form stated next to it. The passivity
indices are computed here independently of any LMI, by a dense frequency sweep (for a SISO
system the input-feedforward index is min_ω Re T(jω), the output-feedback index
min_ω Re 1/T(jω)).
"""
from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from workbench.synthesis import SynthesisError, is_spr

A = np.array([[0.0, 1.0], [-2.0, -2.0]])
B = np.array([[0.0], [1.0]])
C = np.array([[-1.0, 2.0]])
D = np.array([[1.5]])
A_d = np.array([[-2.0, 0.0], [0.0, 0.0]])
A3 = np.array([[-3.0, 0.0], [0.0, -2.0]])


def test_happy_path_and_its_negative():
    # ispassive: True, then False with D → −D. T = (2s − 1)/(s² + 2s + 2) + 1.5: A Hurwitz,
    # min Re T(jω) > 0 (sweep below) and T(∞) = 1.5 > 0, so SPR; with −D, T(∞) < 0: not PR
    num, den = np.poly1d([1.5, 5.0, 2.0]), np.poly1d([1.0, 2.0, 2.0])
    assert _min_over_omega(lambda w: (num(1j * w) / den(1j * w)).real) > 0
    r = is_spr(control.ss(A, B, C, D))
    assert r and r.margin > 0.1
    assert not is_spr(control.ss(A, B, C, -D))


@pytest.mark.parametrize("mats,passive,spr,margin", [
    # T = 2/(s + 2) (the −3 mode is uncontrollable): SPR, T(s − β) PR for β < 2
    ((A3, B, C, 0 * D), True, True, 2.0),
    # T = 2/s + 1.5: a pole on the jω axis, passive but not strictly
    ((A_d, B, C, D), True, False, 0.0),
    # the ill-conditioned one: T = 2/(s + 2e12), SPR with margin 2e12 1/s (same relative margin 2/3)
    ((A3 * 1e12, B, C, 0 * D), True, True, 2e12),
    # T = 1.5, A Hurwitz: SPR up to the slowest mode β < 2
    ((A3, 0 * B, 0 * C, D), True, True, 2.0),
    # A = 0: poles at 0, passive, never strictly
    ((0 * A3, B, C, D), True, False, 0.0),
    ((0 * A3, 0 * B, 0 * C, 0 * D), True, False, 0.0),
])
def test_edge_cases(mats, passive, spr, margin):
    r = is_spr(control.ss(*mats))
    assert bool(r) == spr and (passive or not spr)
    # margin to the bisection's relative accuracy plus the solver's (1e-8 relative, Clarabel):
    # 2e-7 relative seen, 1e-6 allowed
    assert r.margin == pytest.approx(margin, rel=1e-6, abs=1e-9)
    if spr:
        assert r.margin_rel == pytest.approx(2.0 / 3.0, rel=1e-6)   # the same for A and A·1e12


def test_transfer_functions():
    r = is_spr(control.tf([1], [1, 2]))
    assert r and r.margin == pytest.approx(2.0, rel=1e-6)
    assert not is_spr(control.tf([1], [1, -2]))


def _min_over_omega(f) -> float:
    w = np.logspace(-4, 4, 20001)
    v = f(w)
    i = int(np.argmin(v))
    res = minimize_scalar(lambda lw: float(f(np.array([10 ** lw]))[0]),
                          bounds=(np.log10(w[max(i - 1, 0)]), np.log10(w[min(i + 1, w.size - 1)])),
                          method="bounded", options={"xatol": 1e-12})
    return float(min(v[i], res.fun))


def test_passivity_indices_ctime():
    sys = control.tf([1, 1, 5, 0.1], [1, 2, 3, 4])
    num, den = np.poly1d([1, 1, 5, 0.1]), np.poly1d([1, 2, 3, 4])
    nu = _min_over_omega(lambda w: (num(1j * w) / den(1j * w)).real)      # IFP index
    rho = _min_over_omega(lambda w: (den(1j * w) / num(1j * w)).real)     # OFP index
    assert np.isfinite(nu) and np.isfinite(rho)
    # python-control's test: parallel(sys, −ν) and feedback(sys, ρ, sign=1) are passive, 1e-6
    # beyond they are not: beyond, not SPR either; 1e-3 inside, SPR (strictly inside the PR set)
    assert not is_spr(control.parallel(sys, -nu - 1e-6))
    assert not is_spr(control.feedback(sys, rho + 1e-6, sign=1))
    assert is_spr(control.parallel(sys, -nu + 1e-3))
    assert is_spr(control.feedback(sys, rho - 1e-3, sign=1))
    # on the boundary itself the margin is ~0 (PR, not strictly)
    assert is_spr(control.parallel(sys, -nu)).margin_rel < 1e-4


def test_bad_systems_are_refused_in_one_line():
    with pytest.raises(SynthesisError) as e:
        is_spr(control.ss(A, B, np.array([[-1.0, 2.0], [0.0, 1.0]]), np.array([[1.5], [1.0]])))
    assert e.value.kind == "input" and "square" in str(e.value)
    with pytest.raises(SynthesisError) as e:
        is_spr(control.sample_system(control.ss(A, B, C, D), 1, method="bilinear"))
    assert e.value.kind == "input" and "continuous" in str(e.value)
