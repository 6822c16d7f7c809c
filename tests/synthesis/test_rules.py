"""Closed-form rules (sympy): SPEC §4 exact SPR set for the arm, §6 Routh–Hurwitz range."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from workbench.synthesis.rules import (arm_controller_conditions, arm_spr_conditions, closed_loop_polynomial,
                                       hurwitz_interval, routh_hurwitz)

from .conftest import FV61, J61, LAM61, arm_matrices, independent_spr


@pytest.fixture(scope="module")
def arm_rules():
    return arm_spr_conditions()


def test_arm_transfer_function_matches_6_32(arm_rules):
    S = arm_rules["symbols"]
    J, Fv, lam, k, l1, l2, s = (S[x] for x in ("J", "Fv", "lam", "k", "l1", "l2", "s"))
    T = arm_rules["num"] / arm_rules["den"]
    T632 = (s + l1 - k) / (J * s ** 2 + (J * l1 + lam + Fv) * s + J * l2 + l1 * (lam + Fv) - lam * k)
    assert sp.simplify(T - T632) == 0


def test_arm_exact_spr_set_including_erratum(arm_rules):
    S = arm_rules["symbols"]
    J, Fv, lam, k, l1, l2 = (S[x] for x in ("J", "Fv", "lam", "k", "l1", "l2"))
    solved = arm_rules["solved"]
    assert set(solved) == {"k", "l1", "l2"}
    spec = {"k": sp.StrictGreaterThan(k, -(lam + Fv) / J),
            "l1": sp.StrictGreaterThan(l1, k),  # the erratum: the thesis prints l1 > 95.75
            "l2": sp.StrictGreaterThan(l2, (k * lam - l1 * (lam + Fv)) / J)}
    for name, rel in spec.items():
        got = solved[name]
        assert type(got) is type(rel)
        assert sp.simplify(got.lhs - rel.lhs) == 0 and sp.simplify(got.rhs - rel.rhs) == 0
    # numeric Table 6.1 value of the k bound
    kb = float(solved["k"].rhs.subs({J: J61, Fv: FV61, lam: LAM61}))
    assert kb == pytest.approx(95.75, abs=5e-3)


def test_arm_rules_decide_like_the_frequency_test(arm_rules):
    S = arm_rules["symbols"]
    spr = arm_rules["spr"]
    vals = {S["J"]: J61, S["Fv"]: FV61, S["lam"]: LAM61}
    A, B, C, E = arm_matrices()
    rng = np.random.default_rng(1)
    agree = 0
    for _ in range(60):
        k = rng.uniform(90, 130)
        l1 = rng.uniform(90, 130)
        l2 = rng.uniform(-400, 400)
        sym = spr.holds({**vals, S["k"]: k, S["l1"]: l1, S["l2"]: l2})
        hur, re, hf, hb = independent_spr(A, B, C, E, LAM61, np.array([[l1], [l2]]), k, n=1500)
        num = hur and re > 0 and hf > 0
        agree += sym == num
    assert agree == 60
    # the erratum point meets the thesis's (incomplete) rule but not the exact set
    assert not spr.holds({**vals, S["k"]: 120.0, S["l1"]: 100.0, S["l2"]: 80.0})
    assert spr.holds({**vals, S["k"]: 98.0, S["l1"]: 100.0, S["l2"]: 80.0})


def test_arm_controller_conditions():
    c = arm_controller_conditions()
    S = c["symbols"]
    assert set(c["solved"]) == {"n1", "n2"}
    assert c["solved"]["n1"] == sp.StrictLessThan(S["n1"], 0)
    assert c["solved"]["n2"] == sp.StrictLessThan(S["n2"], S["Fv"])


def test_routh_generic_cubic():
    a0, a1, a2, s = sp.symbols("a0 a1 a2 s", positive=True)
    first = routh_hurwitz(s ** 3 + a2 * s ** 2 + a1 * s + a0, s)
    assert sp.simplify(first[2] - (a2 * a1 - a0) / a2) == 0


def test_flexible_servo_pd_range():
    # SPEC §6: Table 3.1, PD u = −Kc x1 − Kc td x3 with td = 0.03 → 0 < Kc < 5.37e−4 [3.6]
    Jl, Jm, K, Dl, Dm = (sp.nsimplify(x, rational=True) for x in (6.0e-5, 2.2e-5, 4.0e-4, 3.0e-5, 3.0e-5))
    A = sp.Matrix([[0, 0, 1, 0], [0, 0, 0, 1], [-K / Jl, K / Jl, -Dl / Jl, 0], [K / Jm, -K / Jm, 0, -Dm / Jm]])
    B = sp.Matrix([0, 0, 0, 1 / Jm])
    Kc, s = sp.symbols("Kc s")
    for td, hi in ((sp.Rational(3, 100), 5.37e-4), (sp.Rational(3, 10), 2.52e-4)):
        poly = closed_loop_polynomial(A, B, -Kc * sp.Matrix([[1, 0, td, 0]]), s)
        I = hurwitz_interval(poly, s, Kc)
        assert isinstance(I, sp.Interval)
        assert float(I.inf) == pytest.approx(0.0, abs=1e-12)
        assert float(I.sup) == pytest.approx(hi, rel=2e-3)
    # cross-check numerically at td = 0.03: Kc = 5e−4 stable, 5.5e−4 unstable
    An = np.array(A.evalf(), dtype=float)
    Bn = np.array(B.evalf(), dtype=float).reshape(4, 1)
    for kc, stable in ((5e-4, True), (5.5e-4, False)):
        ev = np.linalg.eigvals(An - Bn * kc @ np.array([[1, 0, 0.03, 0]]))
        assert bool(np.all(ev.real < 0)) is stable
