"""The kernel encoding exists twice on purpose, and only twice: the NumPy reference
next to the laws (``workbench.models.friction.branch_force`` / ``branch_slope`` /
``kernel_force`` / ``kernel_rest_interval``) and its compiled twin in the simulator
(``workbench.verify.simulation._kernels``). They must agree on every kind, both branches, both sides of
the Stribeck knee.

Tolerances: both evaluate the same formula in double precision; the twin special-cases u**1
and u**2 and writes the slope as δ·u^δ/s instead of δ·u^(δ−1)/vs, so results differ by a few
ulp of the terms: rtol 1e-13 on g, and on dg/ds an absolute 1e-12 of the slope scale
|FS − FC|/VS + |FV| (the two terms of the slope can cancel).
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models import friction as fr
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.loop import ClosedLoop

ROWS = [
    [0, 0.0, 0.0, 1.0, 1.0, 0.08],          # viscous
    [0, 0.4, 0.4, 1.0, 1.0, 0.0],           # Coulomb
    [0, 0.4, 0.6, 1.0, 1.0, 0.02],          # Coulomb + static (rest set uses FS)
    [1, 0.4195, 0.5005, 0.15, 2.0, 0.071],  # Table 4.1, exponential δ = 2
    [1, 0.39, 0.57, 0.07, 1.0, 0.082],      # Table 6.1 +, δ = 1
    [1, 0.38, 0.51, 0.08, 1.5, -0.003],     # general δ, negative FV (difference to A)
    [1, 0.4, 0.5, 0.1, 0.5, 0.0],           # δ < 1 (no finite sector bound)
    [2, 0.4, 0.6, 0.1, 1.0, 0.01],          # rational δ = 1
    [2, 0.3, 0.55, 0.05, 2.0, 0.0],         # rational δ = 2
    [2, 0.3, 0.55, 0.05, 3.0, 0.02],        # rational δ = 3
    [3, 0.2, 0.5, 1.0, 1.0, 0.05],          # square root (FC holds Fd)
]
S = np.concatenate([[0.0], np.geomspace(1e-8, 10.0, 301)])


def _pair(row_p, row_n):
    return np.ascontiguousarray([row_p, row_n], dtype=np.float64)


@pytest.mark.parametrize("row", ROWS, ids=[f"kind{r[0]}-delta{r[4]}" for r in ROWS])
def test_branch_force_and_slope_agree(row):
    L = _pair(row, ROWS[4])
    ref_g = fr.branch_force(L[0], S)
    twin_g = np.array([K.branch_g(L, 0, float(s)) for s in S])
    np.testing.assert_allclose(twin_g, ref_g, rtol=1e-13, atol=0)
    pos = S[1:]
    ref_d = fr.branch_slope(L[0], pos)
    twin_d = np.array([K.branch_slope(L, 0, float(s)) for s in pos])
    scale = abs(row[2] - row[1]) / row[3] + abs(row[5])
    np.testing.assert_allclose(twin_d, ref_d, rtol=1e-12, atol=1e-12 * scale)


@pytest.mark.parametrize("law", [
    fr.ExponentialStribeck(Fc=0.4195, Fs=0.5005, vs=0.15, delta=2.0, Fv=0.071),
    fr.asymmetric(fr.ExponentialStribeck(Fc=0.3990, Fs=0.5735, vs=0.0688, delta=1.0),
                  fr.ExponentialStribeck(Fc=0.3887, Fs=0.5123, vs=0.0817, delta=1.0)),
    fr.CoulombStatic(Fc=0.3, Fs=0.45, Fv=0.01),
    fr.SqrtStribeck(Fs=0.5, Fd=0.1, Fv=0.02),
], ids=["T41", "T51", "coulomb-static", "sqrt"])
def test_signed_force_and_rest_interval_agree(law):
    L = np.ascontiguousarray(law.kernel_params())
    v = np.concatenate([-S[::-1], S[1:]])
    np.testing.assert_allclose([K.law_force(L, float(x)) for x in v], fr.kernel_force(L, v),
                               rtol=1e-13, atol=0)
    assert K.law_force(L, 0.0) == 0.0 == fr.kernel_force(L, 0.0)
    # the law itself is a third, independent evaluation (its own force method)
    np.testing.assert_allclose(fr.kernel_force(L, v), law.force(v), rtol=1e-13, atol=1e-15)
    # the simulator's rest interval (ClosedLoop → kernel table) is the reference's
    loop = ClosedLoop(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([0.0, 1.0]), np.array([0.0, 1.0]), L)
    assert loop.rest_interval() == pytest.approx(fr.kernel_rest_interval(L), abs=0)
    assert fr.kernel_rest_interval(L) == pytest.approx(law.rest_interval(), abs=1e-15)


def test_column_constants_are_defined_once():
    """The twin reads the reference's column numbers (no second table to drift)."""
    assert (K.KIND, K.FC, K.FS, K.VS, K.DELTA, K.FV) == (fr.COL_KIND, fr.COL_FC, fr.COL_FS,
                                                         fr.COL_VS, fr.COL_DELTA, fr.COL_FV)
    assert fr.KERNEL_COLUMNS == ("KIND", "FC", "FS", "VS", "DELTA", "FV")


@pytest.mark.parametrize("row", ROWS, ids=[f"kind{r[0]}-delta{r[4]}" for r in ROWS])
def test_casadi_twin_agrees_with_the_reference(row):
    """The CasADi twin of the BVPs (``hybrid_bvp._branch_expr``) on the same rows, s > 0 (its
    s ≤ 0 continuation is for round-off at segment ends only). Same formula in double
    precision through CasADi's SX evaluation: rtol 1e-13 as for the compiled twin."""
    import casadi as ca
    from workbench.verify.orbits.hybrid_bvp import _branch_expr

    s = ca.SX.sym("s")
    g = ca.Function("g", [s], [_branch_expr(ca, float(row[0]), float(row[4]), row[1], row[2], row[3],
                                            row[5], s)])
    pos = S[1:]
    twin = np.array([float(g(x)) for x in pos])
    np.testing.assert_allclose(twin, fr.branch_force(row, pos), rtol=1e-13, atol=0)
