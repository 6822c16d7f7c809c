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


@pytest.mark.parametrize("direct", [True, False])
def test_a_relaxed_solution_outside_the_cone_falls_back_to_the_full_problem(monkeypatch, direct):
    A, B, C, E, lam = _chain(16)
    calls = []
    orig, orig_direct = kyp._Runner._solve, kyp._Runner._solve_direct

    def spy(self, eps, *, p_cone=True, **kw):
        calls.append(p_cone)
        sol, Pmin = orig(self, eps, p_cone=p_cone, **kw)
        # pretend the relaxed P_s misses P_s ⪰ P_min by far: the full problem must be solved
        return sol, (Pmin if p_cone else Pmin + 1e6 * np.eye(len(Pmin)))

    def spy_direct(self, eps, *a):
        calls.append("direct")
        sol, Pmin = orig_direct(self, eps, *a)
        return sol, Pmin + 1e6 * np.eye(len(Pmin))

    monkeypatch.setattr(kyp._Runner, "_solve", spy)
    monkeypatch.setattr(kyp._Runner, "_solve_direct", spy_direct)
    monkeypatch.setattr(kyp, "DIRECT_FEASIBLE_LMI", direct)
    clear_cache()
    d = synthesize_observer(A, B, C, E, lam)
    assert calls[:2] == (["direct", True] if direct else [False, True])
    _check(d, A, B, C, E, lam)


def _relaxed_both_ways(A, B, C, E, lam, vertices=None):
    d = kyp._prepare(A, B, C, E, lam)
    run = kyp._Runner(d, kyp._prepare_vertices(d, vertices), "CLARABEL")
    eps = kyp.DECAY_MARGIN_REL * kyp._omega_ref(d)
    s_direct, _ = run._solve_direct(eps)
    s_cvxpy, _ = run._solve(eps, p_cone=False)
    return s_direct, s_cvxpy


@pytest.mark.parametrize("case", ["nominal", "robust", "lambda>=0", "two outputs"])
def test_directly_assembled_lmi_is_cvxpys_problem(case):
    # the LMI assembled for Clarabel (kyp._DirectFeasibleLMI) and cvxpy's canonicalisation of
    # the same _ObserverLMI are one conic problem: Clarabel (same settings, chordal decomposition
    # off) walks the same central path, so the solutions agree to rounding — 1e-8 relative, the
    # solver's tolerance (≤ 1e-10 seen); a wrong sign, transpose or √2 would change them at O(1)
    A, B, C, E, lam = _chain(16)
    vertices = None
    if case == "robust":       # an uncertain friction-input gain: B × 1.2 at a second vertex
        vertices = [(A, 1.2 * B, 1.5 * lam)]
    elif case == "lambda>=0":  # designed for λ = 0: no Schur row in the LMI
        lam = 0.2
    elif case == "two outputs":  # the driven position and the last mass's position measured
        C = np.vstack([C, np.eye(16)[7]])
    s_direct, s_cvxpy = _relaxed_both_ways(A, B, C, E, lam, vertices)
    assert s_direct is not None and s_cvxpy is not None
    for a, b in ((s_direct.Ps, s_cvxpy.Ps), (s_direct.Ys, s_cvxpy.Ys), (s_direct.K, s_cvxpy.K)):
        assert np.linalg.norm(a - b) <= 1e-8 * np.linalg.norm(b)


def test_directly_assembled_design_is_the_cvxpy_design(monkeypatch):
    # the whole design at n = 16 (pre-checks, relaxed LMI, certificate) with and without the
    # direct assembly: the same gains to the solver's tolerance (1e-8 relative)
    A, B, C, E, lam = _chain(16)
    designs = []
    for direct in (True, False):
        monkeypatch.setattr(kyp, "DIRECT_FEASIBLE_LMI", direct)
        clear_cache()
        designs.append(synthesize_observer(A, B, C, E, lam))
    (a, b) = designs
    assert np.linalg.norm(a.L - b.L) <= 1e-8 * np.linalg.norm(b.L)
    assert np.linalg.norm(a.k - b.k) <= 1e-8 * np.linalg.norm(b.k)
    _check(a, A, B, C, E, lam)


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


@pytest.mark.parametrize("direct", [True, False])
def test_an_infeasible_large_plant_is_reported_infeasible_either_way(monkeypatch, direct):
    # the chain measured at its far mass (non-collocated; pre-checks skipped so the LMI decides):
    # the directly assembled LMI reports Clarabel's infeasibility as cvxpy's route does
    A, B, C, E, lam = _chain(16)
    monkeypatch.setattr(kyp, "DIRECT_FEASIBLE_LMI", direct)
    clear_cache()
    with pytest.raises(kyp.SynthesisError) as exc:
        synthesize_observer(A, B, np.eye(16)[[7]], E, lam, precheck=False)
    assert exc.value.kind == "infeasible" and "solver status 'infeasible'" in str(exc.value)
