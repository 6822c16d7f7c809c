"""Controller synthesis: A + BN Hurwitz (SPEC §3 convention), LMI decay and conic region."""
from __future__ import annotations

import numpy as np
import pytest

from workbench.synthesis import SynthesisError
from workbench.synthesis.controller import (check_controller, design_controller, lmi_controller, lqr_controller,
                                            place_controller)

from .conftest import arm_matrices, two_mass


def test_place_reproduces_thesis_sign_convention():
    # SPEC §7.3: poles −2.519 ± 1.911i on the Table 4.1 arm give N = [−0.26, −0.06]
    A, B, _, _ = arm_matrices(0.026, 0.071)
    d = place_controller(A, B, [-2.519 + 1.911j, -2.519 - 1.911j])
    assert d.N == pytest.approx(np.array([[-0.26, -0.06]]), abs=5e-3)
    assert np.all(np.linalg.eigvals(A + B @ d.N).real < 0)


def test_place_repeated_pole_single_input():
    A, B, _, _ = arm_matrices()
    d = place_controller(A, B, [-5.0, -5.0])
    assert np.sort(np.linalg.eigvals(A + B @ d.N).real) == pytest.approx([-5, -5], abs=1e-4)


def test_lqr_is_stabilising():
    A, B, _ = two_mass()
    d = lqr_controller(A, B)
    assert d.method == "lqr" and np.all(np.linalg.eigvals(A + B @ d.N).real < 0)


def test_lmi_decay_and_damping():
    A, B, _ = two_mass()
    d = lmi_controller(A, B, decay=3.0, min_damping=0.5)
    ev = np.linalg.eigvals(A + B @ d.N)
    assert np.max(ev.real) <= -3.0 * (1 - 1e-6)
    assert np.min(-ev.real / np.abs(ev)) >= 0.5 - 1e-6
    assert d.decay_rate >= 3.0 * (1 - 1e-6)


def test_lmi_gain_bound_infeasible_is_refused():
    A, B, _, _ = arm_matrices()
    with pytest.raises(SynthesisError) as ei:
        lmi_controller(A, B, decay=50.0, N_bound=1e-6)
    assert ei.value.kind == "infeasible"


def test_check_controller_rejects_unstable_gain():
    A, B, _, _ = arm_matrices()
    with pytest.raises(SynthesisError) as ei:
        check_controller(A, B, [[8.0, 0.9]])  # positive n1: not Hurwitz (SPEC §4: needs n1 < 0)
    assert ei.value.check.name == "controller_hurwitz"
    ok = check_controller(A, B, [[-8.0, -0.9]])  # the thesis's nominal N
    assert ok.passed and ok.decay_rate > 0


def test_design_controller_dispatch():
    A, B, _, _ = arm_matrices()
    assert design_controller(A, B, "place", poles=[-3, -4]).method == "place"
    assert design_controller(A, B, np.array([[-8.0, -0.9]])).method == "given"
    with pytest.raises(SynthesisError):
        design_controller(A, B, "pid")
