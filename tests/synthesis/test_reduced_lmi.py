"""From kyp.REDUCED_P_MIN_N states on the KYP LMI is solved first without its separate cone
P_s ⪰ P_min; the solution is kept only when it satisfies that cone, else the full problem is
solved. Either way the design must pass the independent KYP check (conftest.independent_kyp)."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.synthesis import kyp
from workbench.synthesis.kyp import clear_cache, synthesize_observer

from benchmarks.bench_synthesis import _chain   # n/2 masses, input, friction and position on mass 0

from .conftest import independent_kyp


def _check(d, A, B, C, E, lam):
    assert d.certificate.passed
    pmin, qmin, res = independent_kyp(d.P, A, B, C, E, lam, d.L, d.k)
    # P ≻ 0 and Q ≻ 0 to the scale of P; BᵀP = H to rounding of ‖P‖ (the polished P)
    scale = float(np.linalg.norm(d.P, 2))
    assert pmin > 1e-9 * scale and qmin > 0 and res < 1e-8 * scale


def test_reduced_form_at_n16_is_independently_certified():
    assert kyp.REDUCED_P_MIN_N <= 16
    A, B, C, E, lam = _chain(16)
    clear_cache()
    _check(synthesize_observer(A, B, C, E, lam), A, B, C, E, lam)


def test_a_relaxed_solution_outside_the_cone_falls_back_to_the_full_problem(monkeypatch):
    A, B, C, E, lam = _chain(16)
    calls = []
    orig = kyp._Runner._solve

    def spy(self, eps, *, p_cone=True, **kw):
        calls.append(p_cone)
        sol, Pmin = orig(self, eps, p_cone=p_cone, **kw)
        # pretend the relaxed P_s misses P_s ⪰ P_min by far: the full problem must be solved
        return sol, (Pmin if p_cone else Pmin + 1e6 * np.eye(len(Pmin)))

    monkeypatch.setattr(kyp._Runner, "_solve", spy)
    clear_cache()
    d = synthesize_observer(A, B, C, E, lam)
    assert calls[:2] == [False, True]
    _check(d, A, B, C, E, lam)


@pytest.mark.parametrize("threshold", [2, 10 ** 9])
def test_both_forms_certify_the_arm(monkeypatch, threshold):
    A = np.array([[0.0, 1.0], [0.0, -3.04]])
    B, C, E = np.array([[0.0], [38.46]]), np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])
    monkeypatch.setattr(kyp, "REDUCED_P_MIN_N", threshold)
    clear_cache()
    for obj in ("feasible", "min-gain", "min-noise"):
        d = synthesize_observer(A, B, C, E, -1.3, objective=obj, decay=6.0 if obj != "feasible" else None)
        _check(d, A, B, C, E, -1.3)
    clear_cache()
