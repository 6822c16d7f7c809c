"""A change of units changes nothing but the units of the design (SPEC §4; kyp.UnitScaling).

The same physical plant — a carriage of mass m on a guide with Stribeck friction, position
measured — is written in four unit systems: (m, s), (mm, ms), (µm, s) and (encoder counts of
1 µm, s). With length factor ℓ (new units per metre), output factor ℓ_y (output units per
metre) and time factor τ (new time units per second), x′ = D x with D = diag(ℓ, ℓ/τ):

    A′ = D A D⁻¹/τ,  B′ = D B/τ,  C′ = ℓ_y C D⁻¹,  E′ = (ℓ/τ) E D⁻¹,  λ′ = λ τ/ℓ,

and a design (L′, k′) in the new units is the physical design
``L = τ ℓ_y D⁻¹ L′``, ``k = τ ℓ_y k′/ℓ`` (force in N throughout: a force unit leaves L, k
unchanged, tests/reliability/test_numerical_synthesis.py). Every objective must give the same
physical gains to 1e-6 relative and the same verdict.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import sympy as sp

from workbench.models.library import get_plant
from workbench.synthesis import synthesize
from workbench.synthesis.kyp import UnitScaling, synthesize_observer

# carriage: m = 2.6 kg, c = 7.9 N·s/m, Table 6.1-like Stribeck branch scaled to a linear guide
MASS, VISC = 2.6, 7.9
LAM = -160.0  # N·s/m, a Stribeck drop of (Fs − Fc)/vs = 18 N / 0.11 m/s (δ = 1)
A0 = np.array([[0.0, 1.0], [0.0, -VISC / MASS]])
B0 = np.array([[0.0], [1.0 / MASS]])
C0 = np.array([[1.0, 0.0]])
E0 = np.array([[0.0, 1.0]])

#: (ℓ, ℓ_y, τ): (m, s), (mm, ms), (µm, s), (position in m, output in counts of 1 µm, s)
UNITS = {"m,s": (1.0, 1.0, 1.0), "mm,ms": (1e3, 1e3, 1e3), "um,s": (1e6, 1e6, 1.0),
         "counts,s": (1.0, 1e6, 1.0)}
#: 1e-6 relative: the scaled LMI is the same to rounding (its data agree to ~1e-15 relative),
#: so the interior-point answers agree far better than the solver tolerance 1e-8
RTOL = 1e-6


def in_units(l: float, ly: float, tau: float):
    D = np.diag([l, l / tau])
    Di = np.linalg.inv(D)
    return (D @ A0 @ Di / tau, D @ B0 / tau, ly * C0 @ Di, (l / tau) * E0 @ Di, LAM * tau / l)


def physical(L, k, l, ly, tau):
    Di = np.diag([1.0 / l, tau / l])
    return tau * ly * Di @ L, tau * ly * np.asarray(k) / l


@pytest.mark.parametrize("objective,decay", [("feasible", None), ("feasible", 20.0), ("min-gain", None),
                                             ("min-gain", 20.0), ("max-decay", None), ("min-noise", 20.0)])
def test_same_physical_gains_in_every_unit_system(objective, decay):
    ref = None
    for name, (l, ly, tau) in UNITS.items():
        A, B, C, E, lam = in_units(l, ly, tau)
        d = synthesize_observer(A, B, C, E, lam, objective=objective,
                                decay=None if decay is None else decay / tau, n_freq=600)
        assert d.certificate.passed, name
        L, k = physical(d.L, d.k, l, ly, tau)
        rate = d.decay_rate * tau  # 1/s
        if ref is None:
            ref = (L, k, rate)
            continue
        np.testing.assert_allclose(L, ref[0], rtol=RTOL, err_msg=name)
        np.testing.assert_allclose(k, ref[1], rtol=RTOL, err_msg=name)
        assert rate == pytest.approx(ref[2], rel=RTOL), name


def test_unit_scaling_gives_the_same_scaled_problem():
    # the least-squares scaling absorbs every unit change exactly: the scaled data agree to
    # rounding (1e-12 relative leaves room for the lstsq solve, ~1e-15 seen)
    ref = None
    for l, ly, tau in UNITS.values():
        A, B, C, E, lam = in_units(l, ly, tau)
        sc = UnitScaling.of(A, B, C, E, [lam])
        data = sc.scale(A, B, C, E, [lam])
        if ref is None:
            ref = data
            continue
        for X, R in zip(data, ref):
            np.testing.assert_allclose(X, R, rtol=1e-12, atol=1e-12 * np.max(np.abs(R)))


def test_two_mass_drive_in_mrad_gets_the_rad_design():
    # the motor-encoder two-mass drive (library "two-mass-drive") with its output written in
    # mrad (C × 1000) must give the same physical L, k (L_mrad·1000, k_mrad·1000) from the
    # synthesize call of `workbench synthesize --decay 0.3`
    plant = get_plant("two-mass-drive")
    mrad = dataclasses.replace(plant, C=plant.C * sp.Integer(1000), name="two-mass-drive-mrad")
    g_rad = synthesize(plant, decay=0.3, n_freq=600)
    g_mrad = synthesize(mrad, decay=0.3, n_freq=600)
    assert g_rad.certificate["passed"] and g_mrad.certificate["passed"]
    np.testing.assert_allclose(np.asarray(g_mrad.L) * 1000.0, g_rad.L, rtol=RTOL)
    np.testing.assert_allclose(np.asarray(g_mrad.k) * 1000.0, g_rad.k, rtol=RTOL)
    assert g_mrad.decay_rate == pytest.approx(g_rad.decay_rate, rel=RTOL)


def test_default_max_decay_bounds_of_a_two_contact_plant_certify():
    # the default k bound is set in the unit-free coordinates (2 × min ‖K_s‖); for p = 2 contacts
    # the bounded quantity is the sufficient ‖diag(ν) G_s S⁻¹‖ ≤ kmax·q, q ≤ d_i (kyp._ObserverLMI):
    # the default must leave that feasible and certify
    gs = synthesize(get_plant("two-contact-stage"), objective="max-decay", n_freq=600)
    assert gs.certificate["passed"] and gs.decay_rate > 1.0
    assert gs.params["bounds"]["k_bound_source"].startswith("default")
