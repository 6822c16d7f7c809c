"""One home per friction kind: ``workbench.models.friction.KERNEL_KINDS``.

Everything that reads a kernel row asks that table (the law classes, the NumPy reference, the
equilibrium sets and boxes, the LuGre curve) or is one of the twins beside it (the compiled
kernel, the CasADi BVP). A kind outside the table is refused everywhere with a clear error; a
dummy kind added to the table is used by everything that reads the table, and refused by the
twins that do not evaluate it (ClosedLoop names the missing compiled twin), never evaluated as
one of the existing kinds.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.models import friction as fr
from workbench.models.scenario import _FRICTION_KINDS
from workbench.verify.equilibria import multi as eqm
from workbench.verify.equilibria import sets as eqs
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.loop import ClosedLoop

UNKNOWN = 7.0
ROW = [UNKNOWN, 0.4, 0.6, 0.1, 1.0, 0.0]
A2 = np.array([[0.0, 1.0], [-1.0, -0.1]])
B2 = np.array([0.0, 1.0])


def test_the_scenario_kinds_are_the_law_kinds():
    assert _FRICTION_KINDS == set(fr.LAW_KINDS) | {"asymmetric"}
    assert fr.KIND_NAMES == {k: v.name for k, v in fr.KERNEL_KINDS.items()}


def test_the_compiled_twin_evaluates_exactly_the_table_kinds():
    assert set(K.TWIN_KINDS) == set(fr.KERNEL_KINDS)


def test_every_law_class_row_has_a_kind_in_the_table():
    laws = [fr.Viscous(Fv=0.1), fr.Coulomb(Fc=0.3), fr.CoulombStatic(Fc=0.3, Fs=0.5),
            fr.ExponentialStribeck(Fc=0.3, Fs=0.5, vs=0.1, delta=2.0),
            fr.RationalStribeck(Fc=0.3, Fs=0.5, vs=0.1, delta=1.0), fr.SqrtStribeck(Fs=0.5, Fd=0.1)]
    s = np.geomspace(1e-6, 10.0, 50)
    for law in laws:
        row = law.kernel_params()[0]
        kind = fr.kernel_kind(row[fr.COL_KIND])
        # the table's law of the row is the law itself (LuGre's inverse map)
        assert kind.law(row) == law
        # the law's force is the table's g (one formula)
        np.testing.assert_array_equal(law.force(s), kind.g(row, s))
        assert kind.rest_bound(row) == law.rest_interval()[1]


@pytest.mark.parametrize("call", [
    lambda: fr.kernel_kind(UNKNOWN),
    lambda: fr.branch_force(ROW, 0.1),
    lambda: fr.branch_slope(ROW, 0.1),
    lambda: eqs.rest_interval_from_kernel(np.array([ROW, ROW])),
    lambda: eqs.min_branch_slope(ROW),
    lambda: eqs._radius(1.0, -1.0, np.array(ROW), 0.0),
    lambda: eqm.branch_range(np.array([ROW, ROW]), 0),
    lambda: ClosedLoop(A2, B2, B2, np.array([ROW, ROW])),
], ids=["kernel_kind", "branch_force", "branch_slope", "rest_interval", "min_slope", "radius",
        "branch_range", "ClosedLoop"])
def test_an_unknown_kind_is_refused_everywhere(call):
    with pytest.raises(ValueError, match=r"KIND 7 is unknown"):
        call()


def test_lugre_refuses_an_unknown_kind():
    from workbench.verify.simulation.lugre import law_from_kernel

    with pytest.raises(ValueError, match=r"KIND 7 is unknown"):
        law_from_kernel(np.array([ROW, ROW]))


def test_the_compiled_twin_gives_nan_for_an_unknown_kind_not_another_kind():
    # (ClosedLoop never hands it one; NaN would stop a run as "nonfinite")
    L = np.ascontiguousarray([ROW, ROW])
    assert math.isnan(K.branch_g(L, 0, 0.05)) and math.isnan(K.branch_slope(L, 0, 0.05))
    assert math.isnan(K.branch_g0(L, 0))


def test_the_casadi_twin_refuses_an_unknown_kind():
    import casadi as ca
    from workbench.errors import HybridBVPError
    from workbench.verify.orbits.hybrid_bvp import _branch_expr

    with pytest.raises(HybridBVPError, match="kind 7.0"):
        _branch_expr(ca, UNKNOWN, 1.0, 0.4, 0.6, 0.1, 0.0, ca.SX.sym("s"))


def test_a_dummy_kind_in_the_table_is_used_by_its_readers_and_refused_by_the_twins(monkeypatch):
    # g(s) = FC + FV·s with the rest bound FS and range [FC, FC]: a Coulomb twin under code 9
    dummy = fr.KernelKind(
        9, "dummy", g=lambda r, a: r[fr.COL_FC] + r[fr.COL_FV] * a, slope=lambda r, a: np.full_like(a, r[fr.COL_FV]),
        rest_bound=lambda r: float(r[fr.COL_FS]), g_range=lambda r: (float(r[fr.COL_FC]),) * 2,
        remainder=lambda r: (float(r[fr.COL_FS]), 0.0), min_slope=lambda r: float(r[fr.COL_FV]),
        law=lambda r: fr.Coulomb(Fc=r[fr.COL_FC], Fv=r[fr.COL_FV]))
    monkeypatch.setitem(fr.KERNEL_KINDS, 9, dummy)
    row = np.array([9.0, 0.3, 0.5, 1.0, 1.0, 0.02])
    rows = np.array([row, row])
    # the readers of the table use its entries
    assert fr.branch_force(row, 2.0) == pytest.approx(0.3 + 0.02 * 2.0, rel=1e-15)
    assert fr.branch_slope(row, 2.0) == 0.02
    assert eqs.rest_interval_from_kernel(rows) == (-0.5, 0.5)
    assert eqs.min_branch_slope(row) == 0.02
    assert eqm.branch_range(rows, 0) == (0.3, math.inf)      # FV > 0: unbounded above
    # the twins that do not evaluate it refuse it
    with pytest.raises(ValueError, match=r"KIND 9 \(dummy\) has no compiled twin"):
        ClosedLoop(A2, B2, B2, rows)
    import casadi as ca
    from workbench.errors import HybridBVPError
    from workbench.verify.orbits.hybrid_bvp import _branch_expr

    with pytest.raises(HybridBVPError):
        _branch_expr(ca, 9.0, 1.0, 0.3, 0.5, 1.0, 0.02, ca.SX.sym("s"))
