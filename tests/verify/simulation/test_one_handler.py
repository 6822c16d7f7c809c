"""One set of Filippov transition rules for every number of contacts.

A 1-contact loop runs through the event loop in two encodings: the scalar fast path
(``simulate``: ``_kernels.handle_event``) and the unit encoding (``simulate_multi`` of the same
loop as p = 1 unit(s): ``_units.handle``).  Both decide every hold by ``_kernels.may_hold`` and
every exit by the same margins ``_kernels.hold_margins`` (the band tolR of what the integration
resolves in the held value), and every rest on w = 0 by ``_kernels.rests_on_surface``, with the
tolerances of ``loop._hold_tolerances`` / ``loop._surface_band``.  These tests fail when the two
rule sets drift apart: same modes and same events to a tight tolerance on stick-slip scenarios
and at the stick threshold itself.

The runs use loose integration tolerances (rtol = 1e−6, atol = 1e−8) on purpose: the band tolR
= ‖c·A‖₁/(c·b)·(atol + rtol·|z0|∞) is then wide (~1e−7 N and more), so a band used by one
encoding and not by the other on a stick exit (an equivalent force of ~0.5 N changing at O(1)
N/s) would move that event by ~1e−7 s, two orders of magnitude above the tolerance of the
comparison below.
"""
from __future__ import annotations

import numpy as np
import pytest

from workbench.models import CoulombStatic
from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import simulate_multi
from workbench.verify.simulation.simulator import simulate

RTOL, ATOL = 1e-6, 1e-8
# Event times of the two encodings: the fields are the same arithmetic up to the order of a few
# sums (round-off ~1e−16 relative), so the step sequences agree and the located event times differ
# by the root finder's bracket (8.9e−16·t) plus that round-off; 1e−9 s
# leaves a wide margin over that while being ~100 below the shift a drifted band would cause.
T_TOL = 1e-9
# Final states after the same event sequence, same reasoning (states of order 1–10).
Z_TOL = 1e-7


def _transitions(traj, unit: bool) -> list[tuple[float, str, int]]:
    """(t, kind, mode after) of every mode change.  The scalar path also records a touch of a
    repulsive set (kind ``repulsive``, mode unchanged), which the unit encoding does not record
    since nothing changes; those are left out."""
    return [(float(e.t), str(e.kind), int(e.to_mode)) for e in traj.events
            if str(e.kind) != "repulsive"]


def _compare(loop: ClosedLoop, z0, t_end: float) -> int:
    one = simulate(loop, z0, t_end, rtol=RTOL, atol=ATOL)
    uni = simulate_multi(ClosedLoop.from_closed_loop(loop), z0, t_end, rtol=RTOL, atol=ATOL)
    assert str(one.status) == str(uni.status)
    a, b = _transitions(one, False), _transitions(uni, True)
    assert [(k, m) for _, k, m in a] == [(k, m) for _, k, m in b], (
        f"event sequences differ: first mismatch at "
        f"{next((i for i, (x, y) in enumerate(zip(a, b)) if x[1:] != y[1:]), min(len(a), len(b)))}")
    if a:
        dt = np.max(np.abs(np.array([t for t, _, _ in a]) - np.array([t for t, _, _ in b])))
        assert dt <= T_TOL, f"event times differ by {dt:.3g} s"
    assert np.max(np.abs(one.final_state - uni.final_state)) <= Z_TOL
    return len(a)


# stick-slip scenarios: S1 (stick phases, no compensation), S3 (a compensation held on w = 0 by
# the rest rule, g·d = 0), S4 (a compensation whose value enters ẇ, g·d ≠ 0), S5 (the design case)
@pytest.mark.parametrize("name, t_end", [("thesis-3.2-flexible-servo", 60.0),
                                         ("thesis-4.4-rotating-arm", 30.0),
                                         ("thesis-5.5-reduced-order", 10.0),
                                         ("thesis-6.5-rotating-arm", 10.0)])
def test_scalar_path_and_unit_encoding_agree_on_scenarios(name: str, t_end: float) -> None:
    r = get_scenario(name).resolve({})
    n = _compare(closed_loop(r), initial_state(r, 0), t_end)
    assert n > 0   # the comparison saw events (a test of two empty logs would prove nothing)


def _mass_spring(k: float = 2.0, c: float = 0.1) -> ClosedLoop:
    """ẍ = −k x − c ẋ − F, F ∈ Coulomb + static (Fc = 0.3, Fs = 0.5): at rest at x the friction
    must hold F_eq = −k x; the stick threshold is |k x| = Fs."""
    law = CoulombStatic(0.3, 0.5).kernel_params()
    return ClosedLoop(A=np.array([[0.0, 1.0], [-k, -c]]), b=[0.0, 1.0], c=[0.0, 1.0], friction=law)


def test_rest_exactly_at_the_threshold_holds_in_both() -> None:
    # F_eq = −k·x = 0.5 = Fs exactly (x = −0.25 and k = 2 are exact binary numbers): lo ≤ F ≤ hi
    # holds [2.5], so both encodings stay stuck for the whole run with no event.
    loop = _mass_spring()
    for z0 in ([-0.25, 0.0], [0.25, 0.0]):
        one = simulate(loop, z0, 5.0, rtol=RTOL, atol=ATOL)
        uni = simulate_multi(ClosedLoop.from_closed_loop(loop), z0, 5.0, rtol=RTOL, atol=ATOL)
        assert len(one.events) == 0 and len(uni.events) == 0
        assert np.array_equal(one.final_state, np.asarray(z0)) and np.array_equal(uni.final_state,
                                                                                 np.asarray(z0))


def test_just_past_the_threshold_slips_in_both() -> None:
    # F_eq = Fs + 2.5e−5 N: outside the rest set by far more than the hold rule's band (tolR =
    # ‖c·A‖₁/(c·b)·(atol + rtol·|z0|∞) = 2.1·(1e−8 + 1e−6·0.25) ≈ 5.5e−7 N), so both encodings
    # slip at t = 0 and then follow the same stick-slip sequence.
    loop = _mass_spring()
    tol_f = 1e-4 * 0.5
    x0 = -(0.5 + 0.5 * tol_f) / 2.0
    n = _compare(loop, [x0, 0.0], 20.0)
    assert n >= 1
    one = simulate(loop, [x0, 0.0], 20.0, rtol=RTOL, atol=ATOL)
    assert one.final_state[0] != x0   # it moved


def test_stick_slip_with_arrivals_near_the_threshold_agree() -> None:
    # a decaying stick-slip oscillation: every arrival at v = 0 is decided by the hold rule, the
    # last one rests with |k x| below Fs; the two encodings agree on every event
    n = _compare(_mass_spring(k=2.0, c=0.05), [3.0, 0.0], 40.0)
    assert n >= 4



def _events(nz: int):
    return (np.empty(8), np.empty(8, dtype=np.int64), np.empty((8, nz)), np.empty(8, dtype=np.int64),
            np.empty(8, dtype=np.int64))


@pytest.mark.parametrize("encoding", ["scalar", "units"])
def test_hold_on_arrival_and_exit_guard_are_one_test(encoding: str) -> None:
    # At v = 0 with F_eq = −k·x swept across Fs in steps of tolR/4 (tolR from its definition,
    # loop._hold_tolerances / _value_resolution): the handler's decision on arrival from slip⁻
    # (held or not) must be exactly "the exit guards of the held mode are ≤ 0" at that state.
    # A band on arrival that the exit guard does not have (the rule this replaces) holds the
    # states in (Fs, Fs + band] and releases them at the same point.
    from workbench.verify.simulation import _kernels as K
    from workbench.verify.simulation import _units as KU
    from workbench.verify.simulation.loop import _hold_tolerances, _value_resolution

    loop = _mass_spring()
    z_scale = 0.25
    tol_r = _hold_tolerances(-0.5, 0.5, RTOL,
                             _value_resolution([-2.0, -0.1], 1.0, ATOL, RTOL, z_scale))[0]
    assert tol_r > 1e-7                         # the integration's resolution, not round-off
    uloop = ClosedLoop.from_closed_loop(loop)
    P = loop.packed(rtol=RTOL, atol=ATOL, z_scale=z_scale) if encoding == "scalar" else \
        uloop.packed_multi(rtol=RTOL, atol=ATOL, z_scale=z_scale)
    held_seen = released_seen = 0
    for j in range(-8, 9):
        z = np.array([-(0.5 + 0.25 * j * tol_r) / 2.0, 0.0])
        g = np.empty(K.NG if encoding == "scalar" else 2 * uloop.p)
        if encoding == "scalar":
            fm, _, _ = K.handle_event(K.G_V, 0.0, z.copy(), K.SLIP_NEG, K.COMP_NONE, None, P,
                                      *_events(2), 0)
            held = fm == K.STICK
            K.guards(z, K.STICK, K.COMP_NONE, P, g)
            inside = g[K.G_FHI] <= 0.0 and g[K.G_FLO] <= 0.0
        else:
            modes = np.array([KU.NEG], dtype=np.int64)
            W = np.zeros((1 + 4, 2))
            KU.handle_p(0, 0.0, z.copy(), modes, None, P, *_events(2), np.empty(8, dtype=np.int64),
                        0, W)
            held = modes[0] == KU.HELD
            KU.guards_p(z, np.array([KU.HELD], dtype=np.int64), P, g, W, np.empty(1, dtype=np.int64))
            inside = g[0] <= 0.0 and g[1] <= 0.0
        assert held == inside, (j, held, inside)
        held_seen += held
        released_seen += not held
    assert held_seen and released_seen          # the sweep crossed the boundary of the rule
