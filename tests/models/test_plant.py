"""Reference plants of SPEC §6: symbolic matrices, numeric values, Routh–Hurwitz, Furuta derivation."""
from __future__ import annotations

import numpy as np
import pytest
import sympy as sp

from workbench.models.library import flexible_servo, furuta, get_plant, plant_names, rotating_arm, two_mass_drive
from workbench.models.plant import PlantError


def test_every_library_plant_is_controllable_and_observable() -> None:
    for name in plant_names():
        num = get_plant(name).numeric()
        assert num.is_controllable(), name
        # The non-collocated two-mass drive is still observable from the load position;
        # its obstacle is structural (SPEC §4), not observability.
        assert num.is_observable(), name


def test_rotating_arm_table_6_1_matrices() -> None:
    # SPEC §6: A = [[0, 1], [0, -Fv/J]] with Fv = Fv⁻ = 0.079, J = 0.026; B = [0, 1/J]ᵀ.
    num = rotating_arm("6.1").numeric()
    np.testing.assert_allclose(num.A, [[0, 1], [0, -0.079 / 0.026]], rtol=1e-14)
    np.testing.assert_allclose(num.B, [[0], [1 / 0.026]], rtol=1e-14)
    np.testing.assert_array_equal(num.C, [[1, 0]])
    np.testing.assert_array_equal(num.E, [[0, 1]])
    # The + branch carries the viscous difference Fv⁺ − Fv⁻ = 0.003 (SPEC §6) so that the plant's
    # viscous friction for v > 0 is 0.082 in total: check the total slope far from zero.
    v = 10.0
    total = num.A[1, 1] * v * -0.026 + num.friction.force(v)
    assert total == pytest.approx(0.082 * v + 0.39, rel=1e-9)  # Stribeck part ≈ Fc at v ≫ vs


def test_overrides_and_validation() -> None:
    arm = rotating_arm("4.1")
    assert arm.numeric(J=0.05).A[1, 1] == pytest.approx(-0.071 / 0.05)
    with pytest.raises(PlantError, match="J"):
        arm.numeric(J=0.0)
    with pytest.raises(PlantError, match="unknown parameter"):
        arm.numeric(mass=1.0)
    with pytest.raises(PlantError, match="non-finite"):
        arm.numeric(Fv=float("nan"))


def _hurwitz_upper_bound_Kc(td: float) -> float:
    """Largest Kc keeping the servo PD loop Hurwitz, from the symbolic characteristic polynomial."""
    plant = flexible_servo()
    Kc = sp.Symbol("Kc", positive=True)
    subs = {sp.Symbol(k, real=True): sp.Rational(str(v)) for k, v in plant.params.items()}
    A = plant.A.subs(subs)
    B = plant.B.subs(subs)
    K = sp.Matrix([[Kc, 0, Kc * sp.Rational(str(td)), 0]])
    s = sp.Symbol("s")
    poly = sp.Poly((s * sp.eye(4) - (A - B * K)).det(), s)
    a4, a3, a2, a1, a0 = poly.all_coeffs()
    # Hurwitz determinants of a quartic: all a_i > 0, Δ2 = a3 a2 − a4 a1 > 0, Δ3 = a1 Δ2 − a3² a0 > 0.
    delta3 = sp.expand(a1 * (a3 * a2 - a4 * a1) - a3**2 * a0)
    roots = [complex(r) for r in sp.Poly(delta3, Kc).nroots()]
    positive = sorted(r.real for r in roots if abs(r.imag) < 1e-12 and r.real > 0)
    return positive[0]


def test_flexible_servo_routh_hurwitz_range() -> None:
    # SPEC §6 / [3.6]: linearly stable for 0 < Kc < 5.37e−4 with td = 0.03 s (erratum: not 0.3).
    # The thesis prints three significant figures, hence the 0.1 % tolerance.
    assert _hurwitz_upper_bound_Kc(0.03) == pytest.approx(5.37e-4, rel=1e-3)
    # SPEC §6 erratum: with td = 0.3 the range is 0 < Kc < 2.52e−4 (three figures again).
    assert _hurwitz_upper_bound_Kc(0.3) == pytest.approx(2.52e-4, rel=2e-3)


def test_flexible_servo_eigenvalues_agree_with_routh_bound() -> None:
    # Independent numeric check of the symbolic bound: eigenvalues just inside / outside.
    num = flexible_servo().numeric()
    bound = _hurwitz_upper_bound_Kc(0.03)
    for Kc, stable in ((0.99 * bound, True), (1.01 * bound, False)):
        K = np.array([[Kc, 0, Kc * 0.03, 0]])
        assert (np.linalg.eigvals(num.A - num.B @ K).real.max() < 0) == stable


def test_furuta_lagrangian_matches_print_except_the_viscous_coupling() -> None:
    # SPEC §6: the derived A equals the printed A except the (4,2) entry +D·m1·l1·L0/D0,
    # which the arm's viscous torque produces through the same port as u; B is identical.
    printed, derived = furuta(printed=True), furuta(printed=False)
    I0, L0, J1, m1, l1, D = sp.symbols("I0 L0 J1 m1 l1 D", real=True)
    D0 = I0 * (J1 + m1 * l1**2) + J1 * m1 * L0**2
    diff = sp.simplify(derived.A - printed.A)
    expected = sp.zeros(4, 4)
    expected[3, 1] = D * m1 * l1 * L0 / D0
    assert sp.simplify(diff - expected) == sp.zeros(4, 4)
    assert sp.simplify(derived.B - printed.B) == sp.zeros(4, 1)
    # Numerically the entry is D m1 l1 L0 / D0 at Table 3.2 values.
    a42 = derived.numeric().A[3, 1]
    p = printed.params
    D0v = p["I0"] * (p["J1"] + p["m1"] * p["l1"] ** 2) + p["J1"] * p["m1"] * p["L0"] ** 2
    assert a42 == pytest.approx(p["D"] * p["m1"] * p["l1"] * p["L0"] / D0v, rel=1e-12)
    assert printed.numeric().A[3, 1] == 0.0


def test_two_mass_drive_load_measurement_is_non_collocated() -> None:
    # SPEC §4: with only the load position measured, C B = 0 and C A B = 0.
    num = two_mass_drive("load").numeric()
    assert (num.C @ num.B).item() == 0.0
    assert (num.C @ num.A @ num.B).item() == 0.0
    motor = two_mass_drive("motor").numeric()
    assert (motor.C @ motor.A @ motor.B).item() > 0.0


def test_two_contact_stage_has_two_laws() -> None:
    num = get_plant("two-contact-stage").numeric()
    assert num.contacts == 2 and len(num.frictions) == 2
    assert num.Bf.shape == (4, 2) and num.Ef.shape == (2, 4)
