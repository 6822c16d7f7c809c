"""Observer LMI synthesis and certificates against independent truths (SPEC §4, §6)."""
from __future__ import annotations

import json

import numpy as np
import pytest

from workbench.synthesis import SynthesisError
from workbench.synthesis.kyp import (DEFAULT_K_BOUND_FACTOR, certify_observer, structural_checks,
                                     synthesize_observer)

from .conftest import (FV61, J61, LAM61, LAM_MINUS, LAM_PLUS, arm_matrices, independent_kyp, independent_spr,
                       two_contact, two_mass)


def test_reference_lambda_and_closed_form_bound():
    # SPEC §6: λ⁺ keeps the viscous difference, λ = min(λ⁺, λ⁻); Table 6.2: k > 95.75
    assert LAM_PLUS == pytest.approx(-2.5684, abs=1e-4)
    assert LAM_MINUS == pytest.approx(-1.625)
    assert -(LAM61 + FV61) / J61 == pytest.approx(95.75, abs=5e-3)


def test_thesis_nominal_design_certifies(arm):
    A, B, C, E = arm
    cert = certify_observer(A, B, C, E, LAM61, [[100.0], [80.0]], 98.0)
    assert cert.passed
    assert 0 < cert.beta <= cert.eps_P
    assert 0 < cert.decay_rate < 2.0  # zero of T at s = k − l1 = −2 bounds the rate
    # independent: SPR by polynomials, P and Q positive definite
    hur, re, hf, hb = independent_spr(A, B, C, E, LAM61, np.array([[100.0], [80.0]]), 98.0)
    assert hur and re > 0 and hf > 0 and hb > 0
    lp, lq, res = independent_kyp(cert.P, A, B, C, E, LAM61, np.array([[100.0], [80.0]]), np.array([[98.0]]))
    assert lp > 0 and lq > 0 and res < 1e-9 * np.linalg.norm(cert.P)


def test_erratum_design_is_rejected(arm):
    # k = 120, l1 = 100, l2 = 80 meets the thesis's rule but not l1 > k: Re T(0) < 0
    A, B, C, E = arm
    with pytest.raises(SynthesisError) as ei:
        certify_observer(A, B, C, E, LAM61, [[100.0], [80.0]], 120.0)
    err = ei.value
    assert err.kind == "certificate" and err.check.name == "spr_frequency"
    assert err.check.margin < 0 and "spr_frequency" in str(err) and "\n" not in str(err)
    l1, k, l2 = 100.0, 120.0, 80.0
    d0 = J61 * l2 + l1 * (LAM61 + FV61) - LAM61 * k
    assert (l1 - k) / d0 < 0  # Re T(0) of [6.32]
    hur, re, _, _ = independent_spr(A, B, C, E, LAM61, np.array([[l1], [l2]]), k)
    assert re < 0


def _closed_form_ok(k, l1, l2, lam=LAM61, Fv=FV61, J=J61):
    return k > -(lam + Fv) / J and l1 > k and l2 > (k * lam - l1 * (lam + Fv)) / J


@pytest.mark.parametrize("objective", ["feasible", "max-decay", "min-gain"])
def test_lmi_solution_meets_closed_form_and_independent_check(arm, objective):
    A, B, C, E = arm
    d = synthesize_observer(A, B, C, E, LAM61, objective=objective)
    k, (l1, l2) = float(d.k[0, 0]), d.L[:, 0]
    assert _closed_form_ok(k, l1, l2)
    assert k > 95.75
    hur, re, hf, hb = independent_spr(A, B, C, E, LAM61, d.L, d.k)
    assert hur and re > 0 and hf > 0
    lp, lq, res = independent_kyp(d.P, A, B, C, E, LAM61, d.L, d.k)
    assert lp > 0 and lq > 0 and res <= 1e-9 * np.linalg.norm(d.P) * np.linalg.norm(B)
    cs = d.certificate
    assert cs.passed and {c.name for c in cs.checks} >= {
        "M_hurwitz", "HB_positive", "spr_high_frequency", "spr_frequency", "MB_controllable",
        "HM_observable", "P_posdef", "Q_posdef", "kyp_residual", "decay"}
    # the certified decay really is a Lyapunov rate of V = eᵀPe: Q − 2εP ⪰ 0
    Q = cs.Q
    assert np.linalg.eigvalsh(Q - 2 * d.decay_rate * d.P)[0] > -1e-9 * np.linalg.norm(Q)
    assert cs.alpha == pytest.approx(np.sqrt(np.linalg.eigvalsh(d.P)[-1] / np.linalg.eigvalsh(d.P)[0]))
    json.dumps(d.to_dict(), allow_nan=False)


def test_max_decay_beats_feasible_and_reports_default_bound(arm):
    A, B, C, E = arm
    f = synthesize_observer(A, B, C, E, LAM61, objective="feasible")
    m = synthesize_observer(A, B, C, E, LAM61, objective="max-decay")
    assert m.decay_rate > 2 * f.decay_rate
    b = m.bounds
    assert b["k_bound_source"].startswith("default") and "k_bound" in b["active"]
    kmin = -(LAM61 + FV61) / J61
    assert b["k_bound"] == pytest.approx(DEFAULT_K_BOUND_FACTOR * kmin, rel=1e-2)
    # SPEC §4: with Y free the rate is below k − (|λ| − Fv)/J, so ≤ k_bound − 95.75
    assert m.decay_rate < b["k_bound"] - kmin
    assert m.decay_rate > 0.95 * (b["k_bound"] - kmin)


def test_max_decay_with_user_k_bound(arm):
    A, B, C, E = arm
    m = synthesize_observer(A, B, C, E, LAM61, objective="max-decay", k_bound=100.0)
    assert m.bounds["k_bound_source"] == "user" and m.bounds["active"] == ["k_bound"]
    assert 3.0 < m.decay_rate < 100.0 - 95.75 + 1e-6


def test_requested_decay_is_certified(arm):
    A, B, C, E = arm
    d = synthesize_observer(A, B, C, E, LAM61, decay=1.5)
    assert d.decay_rate >= 1.5
    with pytest.raises(SynthesisError) as ei:  # |k| ≤ 100 caps the rate below 4.25
        synthesize_observer(A, B, C, E, LAM61, decay=10.0, k_bound=100.0)
    assert ei.value.kind == "infeasible" and "infeasible" in str(ei.value)


def test_min_gain_is_near_the_closed_form_boundary(arm):
    A, B, C, E = arm
    d = synthesize_observer(A, B, C, E, LAM61, objective="min-gain")
    assert d.k[0, 0] < 95.75 * 1.02
    assert d.L[0, 0] < 1.05 * d.k[0, 0]
    assert d.bounds["L_norm"] == pytest.approx(np.linalg.norm(d.L, 2))


def test_cache_reuses_compiled_structure(arm):
    A, B, C, E = arm
    synthesize_observer(A, B, C, E, LAM61)
    d = synthesize_observer(1.1 * A, B, C, E, LAM61 * 0.9)
    assert d.timings["new_structures"] == 0


def test_lambda_nonnegative_drops_term(arm):
    A, B, C, E = arm
    d = synthesize_observer(A, B, C, E, 0.5)
    assert d.lam_design[0] == 0.0 and d.certificate.passed and d.notes


# ----------------------------------------------------------------------------- refusals
def test_no_finite_sector_bound_refused(arm):
    A, B, C, E = arm
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B, C, E, float("-inf"))
    assert ei.value.kind == "structural" and "sector" in str(ei.value)


def test_unobservable_refused():
    A = np.array([[0.0, 1.0, 0.0], [0.0, -3.0, 0.0], [0.0, 0.0, -1.0]])
    B = np.array([[0.0], [38.0], [1.0]])
    C = np.array([[1.0, 0.0, 0.0]])
    E = np.array([[0.0, 1.0, 0.0]])
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B, C, E, -2.5)
    e = ei.value
    assert e.kind == "structural" and e.check.name == "CA_observable" and "not observable" in str(e)
    assert e.to_dict()["status"] == "refused"


def test_two_mass_motor_position_certifies():
    A, B, E = two_mass()
    C = np.array([[1.0, 0.0, 0.0, 0.0]])
    for obj in ("feasible", "max-decay"):
        d = synthesize_observer(A, B, C, E, LAM61, objective=obj)
        hur, re, hf, _ = independent_spr(A, B, C, E, LAM61, d.L, d.k)
        assert hur and re > 0 and hf > 0
        if obj == "max-decay":
            # the property, not one machine's numbers: a certified design at
            # or below the bisection's supremum, with the back-off reported
            sup = d.bounds["decay_sup"]
            assert 0.0 < d.decay_rate <= sup * (1 + 1e-6)
            assert d.bounds["decay_backoff"] == pytest.approx(1 - d.decay_rate / sup, abs=1e-12)


def test_max_decay_backs_off_to_largest_certified_decay(arm, monkeypatch):
    """Where the independent check fails above some decay ε* (as it may by rounding near the
    supremum on some library versions), max-decay returns a certified design with decay in
    [ε*/(1 + CERTIFIED_RTOL)², ε*] instead of aborting: the certified-side bisection stops at
    relative width CERTIFIED_RTOL in the fraction, and the decay attained by a solution is at least
    the decay it was solved for."""
    from workbench.synthesis import kyp

    A, B, C, E = arm
    free = synthesize_observer(A, B, C, E, LAM61, objective="max-decay")
    sup = free.bounds["decay_sup"]
    eps_star = 0.6 * sup            # between the tried fractions 0.8 and 0.5: needs the bisection
    real_verify = kyp._verify

    def fussy(d, verts, sol, *args, **kw):
        if sol.eps > eps_star:
            raise SynthesisError("certificate check failed: simulated rounding failure", kind="certificate")
        return real_verify(d, verts, sol, *args, **kw)

    monkeypatch.setattr(kyp, "_verify", fussy)
    d = synthesize_observer(A, B, C, E, LAM61, objective="max-decay")
    assert d.bounds["decay_certified_fraction"] * sup <= eps_star
    assert d.bounds["decay_certified_fraction"] * sup >= eps_star / (1 + kyp.CERTIFIED_RTOL) ** 2
    # the decay a solution attains is at least the decay it was solved for (≤ ε* = 0.6 sup), and
    # the interior-point solution of the unit-free LMI attains up to ~0.70 sup here: a back-off
    # above 0.2 still shows the design left the failing region (no back-off would give ~0.01)
    assert d.bounds["decay_backoff"] > 0.2
    hur, re, hf, _ = independent_spr(A, B, C, E, LAM61, d.L, d.k)
    assert hur and re > 0 and hf > 0

    # nothing certifies: the certificate error comes out (a real failure is never hidden)
    monkeypatch.setattr(kyp, "_verify", lambda *a, **k: (_ for _ in ()).throw(
        SynthesisError("certificate check failed: never", kind="certificate")))
    with pytest.raises(SynthesisError, match="never"):
        synthesize_observer(A, B, C, E, LAM61, objective="max-decay")


def test_two_mass_load_position_refused_structurally():
    A, B, E = two_mass()
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B, C, E, LAM61)
    e = ei.value
    assert e.kind == "structural" and e.check.name == "relative_degree_0"
    assert "relative degree" in str(e) and "infeasible" not in str(e)
    # the derived necessary condition: −EAB + λ(EB)² = (Dm + Dc + λ)/Jm² < 0
    Jm, Dc, Dm = 0.026, 0.2, 0.079
    assert e.check.extra["limit"] == pytest.approx((Dm + Dc + LAM61) / Jm ** 2)
    # ... and it is really necessary: without the pre-check the LMI is infeasible
    with pytest.raises(SynthesisError) as ei2:
        synthesize_observer(A, B, C, E, LAM61, precheck=False)
    assert ei2.value.kind == "infeasible"


def test_structural_condition_is_not_over_strict():
    # damping at the motor beats the friction slope: the load-only measurement passes the
    # pre-check, and a certificate exists (the condition is the right one, not CB=CAB=0 alone)
    A, B, E = two_mass(Dm=3.0)
    C = np.array([[0.0, 1.0, 0.0, 0.0]])
    assert all(c.passed for c in structural_checks(A, B, C, E, LAM61))
    d = synthesize_observer(A, B, C, E, LAM61)
    hur, re, hf, _ = independent_spr(A, B, C, E, LAM61, d.L, d.k)
    assert hur and re > 0 and hf > 0


def test_noncollocated_contact_refused():
    A, B, C, E = arm_matrices()
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B, C, -E, LAM61)
    assert ei.value.kind == "structural" and ei.value.check.name == "collocation_0"


def test_input_errors():
    A, B, C, E = arm_matrices()
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B[:1], C, E, LAM61)
    assert ei.value.kind == "input"
    with pytest.raises(SynthesisError):
        synthesize_observer(A, B, C, E, LAM61, objective="fastest")
    with pytest.raises(SynthesisError):
        synthesize_observer(A, B, C, E, LAM61, decay=-1.0)


# ----------------------------------------------------------------------------- p contacts, robust
def test_two_contact_plant_certifies():
    A, _, Bf, C, Ef, lam = two_contact()
    for obj in ("feasible", "max-decay"):
        d = synthesize_observer(A, Bf, C, Ef, lam, objective=obj)
        assert d.k.shape == (2, 2) and d.D.shape == (2,) and np.all(d.D > 0)
        hur, re, hf, hb = independent_spr(A, Bf, C, Ef, lam, d.L, d.k, d.D)
        assert hur and re > 0 and hf > 0 and hb > 0
        lp, lq, res = independent_kyp(d.P, A, Bf, C, Ef, lam, d.L, d.k, d.D)
        assert lp > 0 and lq > 0 and res < 1e-8 * np.linalg.norm(d.P)


def test_robust_vertices_common_gains():
    A, B, C, E = arm_matrices()
    verts = []
    for J in (0.9 * J61, 1.1 * J61):
        for Fv in (0.9 * FV61, 1.1 * FV61):
            Av, Bv, _, _ = arm_matrices(J, Fv)
            verts.append((Av, Bv, 1.1 * LAM61))
    d = synthesize_observer(A, B, C, E, LAM61, vertices=verts)
    assert len(d.vertex_certificates) == 4
    for (Av, Bv, lv) in verts:
        hur, re, hf, _ = independent_spr(Av, Bv, C, E, lv, d.L, d.k)
        assert hur and re > 0 and hf > 0
    # a vertex whose B is not a positive multiple of the nominal B is refused with the reason
    bad = [(A, np.array([[1.0], [1 / J61]]), LAM61)]
    with pytest.raises(SynthesisError) as ei:
        synthesize_observer(A, B, C, E, LAM61, vertices=bad)
    assert "positive multiple" in str(ei.value)


def test_scs_is_selectable_and_checked(arm):
    A, B, C, E = arm
    try:
        d = synthesize_observer(A, B, C, E, LAM61, solver="SCS")
    except SynthesisError as exc:  # SCS may return non-SPR gains: it must then be refused
        assert exc.kind in ("certificate", "infeasible", "solver")
    else:
        hur, re, hf, _ = independent_spr(A, B, C, E, LAM61, d.L, d.k)
        assert hur and re > 0 and hf > 0 and d.solver == "SCS"
