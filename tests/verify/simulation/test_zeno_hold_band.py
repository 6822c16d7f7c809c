"""The Zeno resolution holds a value exactly when its exit guards let it stay held.

An accumulation of events of one unit (stick-slip at v = 0, or a compensation chattering on
w = 0) is resolved by holding the unit on its surface (``_kernels.zeno_hold``,
``_units.zeno_hold_p``).  The hold is decided by the one hold rule ``_kernels.may_hold`` with the
band tolR of the exit guards (``_kernels.hold_margins``): a stick-slip accumulation becomes a
stick only where the force lies in the friction cone to what the integration resolves in it.  A
wider Zeno band (the 1e−6·|bound| this replaces, ~10⁴·tolR here) held values in (hi + tolR,
hi + 1e−6·|hi|], which the exit guard releases at the very state they were held at.

Both encodings, the contact (v = 0) and a compensation whose value enters ẇ (g·d ≠ 0): at the
surface with the equivalent value swept across the upper bound, from −2·tolR to 1e−6·|hi| past
it, the resolution holds iff every exit guard of the held modes is ≤ 0 at the resolved state,
and it holds the values within tolR (so the rule is not vacuous: some states are held, some not,
some of those not held lie inside the old band).
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models import Coulomb, CoulombStatic
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _units as KU
from workbench.verify.simulation.loop import ClosedLoop

RTOL, ATOL, Z_SCALE = 1e-10, 1e-12, 0.25


def _loop() -> ClosedLoop:
    """ẍ = −2x − 0.1ẋ − F + F̂(w), F ∈ Coulomb + static (Fc = 0.3, Fs = 0.5); ẇ = ẋ − w − F̂(w)
    (g·d = −1: F̂ holds w = 0 by its own value, F̂_eq = ẋ − w), F̂ ∈ Coulomb(0.3), s = 1.  At
    ẋ = 0 with w held (F̂_eq = 0) the contact's equivalent force is F_eq = −2x."""
    return ClosedLoop(A=np.array([[0.0, 1.0, 0.0], [-2.0, -0.1, 0.0], [0.0, 1.0, -1.0]]),
                      b=[0.0, 1.0, 0.0], c=[0.0, 1.0, 0.0],
                      friction=CoulombStatic(0.3, 0.5).kernel_params(),
                      d=[0.0, 1.0, -1.0], g=[0.0, 0.0, 1.0], h=[0.0, 0.0, 0.0],
                      compensation=Coulomb(0.3).kernel_params(), comp_scale=1.0)


def _offsets(tol: float, hi: float) -> list[float]:
    """Values past the bound hi: odd multiples of tolR/4 in (−2·tolR, 2·tolR) (none on the
    boundary itself, where round-off would decide), then out to just inside the old Zeno band
    1e−6·|hi|; the first six (δ/tolR = −1.75 … 0.75) lie within tolR of hi."""
    return [j * tol / 4 for j in range(-7, 8, 2)] + [10 * tol, 1e-8 * hi, 1e-7 * hi, 0.9e-6 * hi]


def _start(surface: str, delta: float) -> np.ndarray:
    """A state just off the surface (the accumulation's last event leaves it within vtol), whose
    held value on the surface is hi + delta."""
    if surface == "contact":            # v = −1e−16 (arriving from slip⁻), F_eq = −2x = 0.5 + δ
        return np.array([-(0.5 + delta) / 2.0, -1e-16, 0.0])
    return np.array([0.1, 0.3 + delta, 1e-16])   # w = 1e−16, F̂_eq = ẋ − w ≈ 0.3 + δ


@pytest.mark.parametrize("surface", ["contact", "compensation"])
def test_scalar_zeno_hold_is_the_exit_guards_rule(surface):
    loop = _loop()
    P = loop.packed(rtol=RTOL, atol=ATOL, z_scale=Z_SCALE)
    sc = P[-1]
    tol = float(sc[K.SC_TOLR] if surface == "contact" else sc[K.SC_TOLRH])
    hi = 0.5 if surface == "contact" else 0.3
    held = []
    for delta in _offsets(tol, hi):
        y = _start(surface, delta)
        if surface == "contact":
            gid, fm, cm = K.G_V, K.SLIP_NEG, K.COMP_ZERO
        else:
            gid, fm, cm = K.G_W, K.SLIP_POS, K.COMP_POS
        ok, fm1, cm1 = K.zeno_hold(gid, y, fm, cm, P)
        g = np.empty(K.NG)
        hold_fm = K.STICK if surface == "contact" else fm
        hold_cm = cm if surface == "contact" else K.COMP_ZERO
        K.guards(y, hold_fm, hold_cm, P, g)
        assert bool(ok) == bool(np.max(g) <= 0.0), (delta, g)
        if ok:
            assert (int(fm1), int(cm1)) == (hold_fm, hold_cm)
        held.append(bool(ok))
    # held exactly the values within tolR of the bound (the first six offsets)
    assert held == [True] * 6 + [False] * (len(held) - 6), held


@pytest.mark.parametrize("surface", ["contact", "compensation"])
def test_unit_zeno_hold_is_the_exit_guards_rule(surface):
    loop = ClosedLoop.from_closed_loop(_loop())
    P = loop.packed_multi(rtol=RTOL, atol=ATOL, z_scale=Z_SCALE)
    U = KU.n_units(P)
    UP = KU.unpack(P)[7]
    u = 0 if surface == "contact" else 1
    tol = float(UP[u, KU.UP_TOLR])
    hi = 0.5 if surface == "contact" else 0.3
    held = []
    for delta in _offsets(tol, hi):
        y = _start(surface, delta)
        # the accumulating unit free on the side it arrives from, the other held (as at the
        # scalar test: the compensation held on w = 0 while the contact sticks, the contact
        # slipping + while the compensation chatters)
        modes = np.array([KU.NEG, KU.HELD] if surface == "contact" else [KU.POS, KU.POS],
                         dtype=np.int64)
        W = np.zeros((U + 4, max(U, loop.nz, 1)))
        ok = KU.zeno_hold_p(u, y, modes, P, W, np.empty(U, dtype=np.int64))
        trial = modes.copy()
        trial[u] = KU.HELD
        g = np.empty(2 * U)
        KU.guards_p(y, trial, P, g, W, np.empty(U, dtype=np.int64))
        assert bool(ok) == bool(np.max(g) <= 0.0), (delta, g)
        if ok:
            assert list(modes) == list(trial)
        held.append(bool(ok))
    assert held == [True] * 6 + [False] * (len(held) - 6), held


def _coupled() -> ClosedLoop:
    """The loop of :func:`_loop` with the friction entering ẇ too (b = (0, 1, 1), g·b = 1):
    ẋ = v, v̇ = −2x − 0.1v − F + F̂, ẇ = v − w − F − F̂.  At v = w = 0 with both held the
    constraints v̇ = ẇ = 0 give F = −x and F̂ = x (by hand): the compensation's held value moves
    with the contact's mode."""
    return ClosedLoop(A=np.array([[0.0, 1.0, 0.0], [-2.0, -0.1, 0.0], [0.0, 1.0, -1.0]]),
                      b=[0.0, 1.0, 1.0], c=[0.0, 1.0, 0.0],
                      friction=CoulombStatic(0.3, 0.5).kernel_params(),
                      d=[0.0, 1.0, -1.0], g=[0.0, 0.0, 1.0], h=[0.0, 0.0, 0.0],
                      compensation=Coulomb(0.3).kernel_params(), comp_scale=1.0)


# x = 0.2: F = −0.2 inside ±0.5 and F̂ = 0.2 inside ±0.3, both may be held; x = 0.4: F = −0.4
# may be held but F̂ = 0.4 may not (0.1 past its bound, far beyond tolR ~ 1e−10)
@pytest.mark.parametrize("x, resolved", [(0.2, True), (0.4, False)])
@pytest.mark.parametrize("encoding", ["scalar", "units"])
def test_zeno_hold_keeps_the_values_held_with_it_inside_their_bands(encoding, x, resolved):
    """The contact accumulating at v = 0 (arriving from slip⁺) while the compensation slides on
    w = 0: the hold is taken only when the compensation's value, which the stick changes, may
    stay held too; else its exit guard would release it at the resolved state."""
    lp = _coupled()
    y = np.array([x, 1e-16, 0.0])
    if encoding == "scalar":
        P = lp.packed(rtol=RTOL, atol=ATOL, z_scale=Z_SCALE)
        F, Fh = K.forces(y, K.STICK, K.COMP_ZERO, P)
        ok, fm, cm = K.zeno_hold(K.G_V, y, K.SLIP_POS, K.COMP_ZERO, P)
        g = np.empty(K.NG)
        K.guards(y, K.STICK, K.COMP_ZERO, P, g)
    else:
        form = ClosedLoop.from_closed_loop(lp)
        P = form.packed_multi(rtol=RTOL, atol=ATOL, z_scale=Z_SCALE)
        U = KU.n_units(P)
        F, Fh = form.unit_forces(y, np.array([0, 0]))
        W = np.zeros((U + 4, max(U, form.nz, 1)))
        modes = np.array([KU.POS, KU.HELD], dtype=np.int64)
        ok = KU.zeno_hold_p(0, y, modes, P, W, np.empty(U, dtype=np.int64))
        g = np.empty(2 * U)
        KU.guards_p(y, np.array([KU.HELD, KU.HELD], dtype=np.int64), P, g, W,
                    np.empty(U, dtype=np.int64))
    assert F == pytest.approx(-x, abs=1e-12) and Fh == pytest.approx(x, abs=1e-12)   # by hand
    assert bool(ok) is resolved
    assert bool(np.max(g) <= 0.0) is resolved
