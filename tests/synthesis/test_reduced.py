"""Reduced-order observer rule of S4 (SPEC §3, [5.11], [5.18])."""
from __future__ import annotations

import pytest

from workbench.synthesis import SynthesisError
from workbench.synthesis.reduced import critical_observer_gain, design_reduced_order, uniqueness_condition

J51, FV51 = 0.026, 0.0809
LP51 = -(0.5735 - 0.3990) / 0.0688
LM51 = -(0.5123 - 0.3887) / 0.0817


def test_table_5_1_critical_gains():
    assert LP51 == pytest.approx(-2.536, abs=1e-3) and LM51 == pytest.approx(-1.513, abs=1e-3)
    assert critical_observer_gain(J51, FV51, LP51) == pytest.approx(94.4, abs=0.05)
    assert critical_observer_gain(J51, FV51, LM51) == pytest.approx(55.07, abs=0.05)
    assert critical_observer_gain(J51, FV51, min(LP51, LM51)) == pytest.approx(94.4, abs=0.05)


def test_design_helper_margin_and_uniqueness():
    d = design_reduced_order(J51, FV51, min(LP51, LM51), margin=0.05, n1=0.4)
    assert d.L == pytest.approx(1.05 * d.Lc)
    assert d.margin_rel == pytest.approx(0.05) and all(c.passed for c in d.checks)


def test_uniqueness_5_11():
    lam = min(LP51, LM51)
    # L = 40 < Lc: [5.11] fails for n1 = 0.4 (SPEC §7.5)
    c = uniqueness_condition(40.0, 0.4, 1.0, J51, FV51, lam)
    assert not c.passed and c.margin < 0
    assert uniqueness_condition(95.0, 0.4, 1.0, J51, FV51, lam).passed
    assert not uniqueness_condition(95.0, 0.4, 1.02, J51, FV51, lam).passed
    with pytest.raises(SynthesisError):
        design_reduced_order(J51, FV51, lam, n1=0.4, r=1.05)
