"""The one closed-loop type for p ≥ 1 contacts (docs/ARCHITECTURE.md, the field table of
``ClosedLoop``): the 1-contact spelling is the p = q = 1 case of the general one, the 1-contact
views exist for p = 1 only, the kernel encoders are chosen by p, and the numeric general form of a
structure (``Structure.numeric_loop``) is the loop the symbolic 1-contact assembly gives."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import workbench as wb
from workbench.models import Coulomb
from workbench.models.structures import get_structure
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _units as KM
from workbench.verify.simulation.loop import ClosedLoop

A2 = np.array([[0.0, 1.0], [-1.0, -0.5]])
LAW = Coulomb(0.5).kernel_params()


def test_the_two_spellings_of_one_contact_are_one_loop():
    kw = ClosedLoop(A=A2, b=[0.0, 1.0], c=[0.0, 1.0], friction=LAW)
    pos = ClosedLoop(A2, np.array([0.0, 1.0]), np.array([0.0, 1.0]), LAW)
    gen = ClosedLoop(A=A2, B=kw.B, C=kw.C, frictions=kw.frictions, D=kw.D, G=kw.G, H=kw.H,
                     compensations=kw.compensations)
    assert kw == pos == gen and hash(kw) == hash(pos) == hash(gen)
    assert (kw.p, kw.q, kw.B.shape, kw.C.shape, kw.frictions.shape) == (1, 1, (2, 1), (1, 2), (1, 2, 6))
    assert kw.b.tolist() == [0.0, 1.0] and kw.d.tolist() == [0.0, 0.0] and np.array_equal(kw.friction, LAW)
    assert kw.b.flags.c_contiguous and not kw.b.flags.writeable
    # dataclasses.replace goes through the general spelling and keeps the loop
    assert dataclasses.replace(kw, comp_scale=0.0) == kw
    assert dataclasses.replace(kw, comp_scale=0.0) != dataclasses.replace(kw, position_index=1)
    with pytest.raises(TypeError, match="give B or b, not both"):
        ClosedLoop(A=A2, B=kw.B, b=kw.b, C=kw.C, frictions=kw.frictions)


def test_one_contact_views_exist_for_one_contact_only():
    res = wb.get_scenario("two-contact-stage-scenario").resolve()
    loop = wb.closed_loop(res)
    assert isinstance(loop, ClosedLoop) and (loop.p, loop.q) == (2, 2)
    for name in ("b", "c", "friction", "d", "g", "h", "compensation"):
        assert not hasattr(loop, name)
    with pytest.raises(AttributeError, match="p = 2 contacts"):
        loop.b
    with pytest.raises(ValueError, match="merged .S6. needs one contact"):
        dataclasses.replace(loop, merged=True)


def test_kernel_encoders_are_chosen_by_the_number_of_contacts():
    one = wb.closed_loop(wb.get_scenario("thesis-6.5-rotating-arm").resolve())
    two = wb.closed_loop(wb.get_scenario("two-contact-stage-scenario").resolve())
    # 1 contact: the 1-contact tables (A, V, fr, cp, sc); p contacts: the unit tables of 9 arrays
    assert len(one.kernel_data()) == 5 and one.kernel_data()[1].shape == (K.NV, one.nz)
    assert len(two.kernel_data()) == 9 and np.array_equal(two.packed(), two.packed_multi())
    # a not merged 1-contact loop also has its p-contact encoding: one contact and one comp unit
    UP = one.kernel_data_multi()[7]
    assert UP.shape == (2, KM.NUP) and UP[0, KM.UP_TYPE] == KM.FIL
    merged = wb.closed_loop(wb.get_scenario("thesis-7.5-inexact").resolve())   # S6
    assert merged.merged and len(merged.kernel_data()) == 5
    with pytest.raises(ValueError, match="merged loops .S6. have no p-contact form"):
        merged.kernel_data_multi()


def test_from_closed_loop_drops_an_inactive_compensation_row():
    plain = ClosedLoop(A=A2, b=[0.0, 1.0], c=[0.0, 1.0], friction=LAW)
    assert ClosedLoop.from_closed_loop(plain).q == 0      # d = 0: no compensation unit
    arm = wb.closed_loop(wb.get_scenario("thesis-6.5-rotating-arm").resolve())
    assert arm.has_compensation and ClosedLoop.from_closed_loop(arm) == arm


def test_numeric_general_form_is_the_symbolic_one_contact_loop():
    """S5 on the Table 6.1 arm: the closed loop assembled from the structure's symbolic form
    (lambdified) and the structure's numeric general form (``Structure.numeric_loop``, which
    ``lti.closed_loop_ss`` uses) are the same matrices up to rounding (relative 1e-12: sums of
    a few products of entries ≤ 1e4 in another order)."""
    res = wb.get_scenario("thesis-6.5-rotating-arm").resolve()
    loop = wb.closed_loop(res)
    num = res.plant
    gains = {key: np.asarray(res.gains[key], dtype=float) for key in ("N", "L", "k")}
    M = get_structure("S5").numeric_loop(num.A, num.B, num.C, num.B, num.E, gains)
    scale = max(1.0, float(np.max(np.abs(loop.A))))
    for got, want in ((M.A, loop.A), (M.B, loop.B), (M.C, loop.C), (M.D, loop.D), (M.G, loop.G),
                      (M.H, loop.H)):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * scale)
