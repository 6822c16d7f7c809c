"""Zeno and chattering (``workbench.verify.simulation.simulator`` docstring).

Hand-built ``ClosedLoop``s (ż = A z − b F(c z) + d s F̂(g z), docs/ARCHITECTURE.md) that provoke
event accumulation. Every simulation must stop in bounded wall time (``max_wall_s`` plus a hard
``time_limit`` around the call) with a clear status: completed (the accumulation resolved into
stick or into sliding on w = 0), or ``zeno`` / ``max_events`` / ``wall_time``.

Friction rows are ``kernel_params`` (KIND, FC, FS, VS, DELTA, FV): Coulomb ``[0, Fc, Fc, 1, 1, 0]``.
"""
from __future__ import annotations

import math

import numpy as np
import pytest

from workbench.models.scenario import get_scenario
from workbench.verify.simulation.assemble import closed_loop, initial_state
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.simulator import simulate

from .conftest import time_limit

STATUSES = {"completed", "zeno", "max_events", "wall_time"}
HARD_S = 30.0   # per simulation; every run below takes < 2 s


def coulomb(Fc: float) -> np.ndarray:
    return np.array([[0.0, Fc, Fc, 1.0, 1.0, 0.0]] * 2)


def twisting(a: float = 2.0, Fc: float = 1.0) -> ClosedLoop:
    """v̇ = −Fc·sign(v) − a·sign(x), a > Fc: the 'twisting' relay. The compensation channel
    (d = b, g = [1, 0], s = −1, Coulomb law a) supplies −a·sign(x); g·d = 0."""
    return ClosedLoop(A=[[0, 1], [0, 0]], b=[0, 1], c=[0, 1], friction=coulomb(Fc), d=[0, 1], g=[1, 0],
                      h=[0, 0], compensation=coulomb(a), comp_scale=-1.0)


def twisting_times(x0: float, a: float, Fc: float) -> tuple[float, float]:
    """First arrival at x = 0 and the finite accumulation time T* of the twisting relay from
    (x0 > 0, v = 0), derived by hand: the approach phase has |v̇| = a − Fc, so t1 = √(2x0/(a−Fc))
    with speed V0 = (a − Fc)·t1; each overshoot decelerates at a + Fc and returns at a − Fc, so
    the crossing speeds shrink by q = √((a − Fc)/(a + Fc)) and the half-cycle takes
    V(1/(a+Fc) + q/(a−Fc)); T* = t1 + V0/(1 − q)·(1/(a+Fc) + q/(a−Fc))."""
    t1 = math.sqrt(2 * x0 / (a - Fc))
    V0 = (a - Fc) * t1
    q = math.sqrt((a - Fc) / (a + Fc))
    return t1, t1 + V0 / (1 - q) * (1 / (a + Fc) + q / (a - Fc))


def run(loop, z0, t_end, **kw):
    kw.setdefault("max_wall_s", 10.0)
    with time_limit(HARD_S, "simulate"):
        tr = simulate(loop, z0, t_end, **kw)
    assert tr.status in STATUSES, tr.status
    assert tr.wall_time_s < kw["max_wall_s"] + 5.0
    assert len(tr.events) <= kw.get("max_events", 100_000) + 2  # + the guard's own record
    return tr


@pytest.mark.parametrize("a, Fc, x0", [(2.0, 1.0, 1.0), (3.0, 1.0, 0.5), (1.0, 0.5, 2.0)])
def test_twisting_relay_terminates_with_a_clear_status(a, Fc, x0):
    # infinitely many switches before T*: the run must stop in bounded time; up to T* the
    # simulator follows the analytic solution (first crossing to 1e-9 s: event location is on
    # the dense output at rtol 1e-10), and the state is at the origin by the end
    t1, T = twisting_times(x0, a, Fc)
    tr = run(twisting(a, Fc), [x0, 0.0], 10.0, max_events=20_000)
    first = tr.events_of("comp_crossing")[0]
    assert first.t == pytest.approx(t1, abs=1e-9)
    assert tr.stats["t_reached"] >= T * (1 - 1e-6) or tr.status == "completed"
    assert np.max(np.abs(tr.final_state)) < 1e-6


@pytest.mark.xfail(strict=True, reason="verify/simulation/_kernels.py Zeno guard: ZENO_RING = 64 events within the default "
                                        "window 1e-9·t_end never fires for the twisting relay — after the "
                                        "accumulation time T* it chatters at |x| ≈ 1e-15 (the guard offset vtol) "
                                        "with ~1e-7 s between events, so the run burns the whole event budget "
                                        "(100000 events, status max_events) instead of reporting or resolving Zeno")
def test_twisting_accumulation_is_detected_with_default_settings():
    _, T = twisting_times(1.0, 2.0, 1.0)
    tr = run(twisting(), [1.0, 0.0], 10.0)
    status, n_events = tr.status, len(tr.events)  # (plain values: a failing assert must not repr tr)
    assert status in ("zeno", "completed") and n_events < 10_000, (status, n_events)
    if status == "completed":
        assert tr.final_mode // 10 == 0  # resolved into stick at the origin


def test_zeno_guard_fires_near_the_accumulation_time():
    # With a window that fits the accumulation (64 events of a unit within 1e-5 s) the guard
    # reports it at T* = 4.4614 s (analytic, above): within 1e-3 s, since the last 64 half-cycles
    # before the guard fires take < 1e-5 s each and the geometric tail after them is shorter
    # still.  One ring per unit (the contact's v = 0 and the compensation's x = 0 alternate):
    # each accumulates and is resolved once, the compensation held on x = 0 and the contact
    # stuck, so the run ends at rest at the origin, where the relay's solution is after T*.
    _, T = twisting_times(1.0, 2.0, 1.0)
    tr = run(twisting(), [1.0, 0.0], 10.0, zeno_window=1e-5)
    assert tr.status == "completed"
    zeno = tr.events_of("zeno")
    assert 1 <= len(zeno) <= 2 and all(e.t == pytest.approx(T, abs=1e-3) for e in zeno)
    assert len(tr.events) < 1000
    assert tr.final_mode // 10 == 0 and np.max(np.abs(tr.final_state)) < 1e-9


def test_sliding_on_w_zero_is_resolved():
    # ẋ = v − a·sign(x) (compensation through d = [1, 0] at w = x, g·d = 1 ≠ 0), v̇ = −x − 0.1v − F:
    # on x = 0 the one-sided fields ẋ± = v ∓ a point into the surface while |v| < a — Filippov
    # sliding; the simulator must enter it (comp_slide) instead of chattering, and come to rest
    loop = ClosedLoop(A=[[0, 1], [-1, -0.1]], b=[0, 1], c=[0, 1], friction=coulomb(0.1), d=[1, 0], g=[1, 0],
                      h=[0, 0], compensation=coulomb(1.0), comp_scale=-1.0)
    for z0 in ([1.0, 0.0], [0.3, -1.0], [-2.0, 0.5]):
        tr = run(loop, z0, 20.0)
        assert tr.status == "completed"
        counts = tr.event_counts()
        assert counts["comp_slide"] >= 1 and counts["comp_crossing"] <= 10
        assert tr.final_mode // 10 == 0 and np.max(np.abs(tr.final_state)) < 1e-9


@pytest.mark.parametrize("a", [1e-3, 1e-9, 1e-14])
def test_relay_with_tiny_hysteresis_free_switching(a):
    # the same loop with a tiny relay: no chattering (a handful of crossings) and rest
    loop = ClosedLoop(A=[[0, 1], [-1, -0.1]], b=[0, 1], c=[0, 1], friction=coulomb(0.1), d=[1, 0], g=[1, 0],
                      h=[0, 0], compensation=coulomb(a), comp_scale=-1.0)
    tr = run(loop, [1.0, 0.0], 20.0)
    assert tr.status == "completed" and len(tr.events) < 50
    assert tr.final_mode // 10 == 0


@pytest.mark.parametrize("alpha", [1.0, 1.0 - 1e-12, 1.0 + 1e-12, 2.0])
def test_s6_perfect_and_over_compensation_terminate(alpha):
    # S6 at α = 1 leaves no net friction (a degenerate rest set of width 0, [7.12]); α just above
    # 1 makes the rest set repulsive. Both are event-heavy corner cases of the Filippov rules.
    sc = get_scenario("thesis-7.5-inexact")
    r = sc.resolve({"alpha": alpha})
    tr = run(closed_loop(r), initial_state(r), sc.t_end)
    assert tr.status == "completed"


def test_event_budget_guard():
    # thesis-4.4 limit-cycles (SPEC §7.3): an endless stream of events; max_events stops it
    r = get_scenario("thesis-4.4-rotating-arm").resolve()
    tr = run(closed_loop(r), initial_state(r), 1e4, max_events=50)
    assert tr.status == "max_events" and 50 <= len(tr.events) <= 52
    assert tr.t_final < 1e4


def test_wall_time_guard():
    # the same cycle over 1e5 s (a few million steps) with a 0.2 s budget: stops with wall_time
    # after at most one more chunk of 20000 steps (simulate._CHUNK_STEPS, ~0.1 s here), and the
    # trajectory record ends at the state reached
    r = get_scenario("thesis-4.4-rotating-arm").resolve()
    tr = run(closed_loop(r), initial_state(r), 1e5, max_wall_s=0.2, max_events=10 ** 9)
    assert tr.status == "wall_time"
    assert tr.wall_time_s < 3.0
    assert tr.t[-1] == tr.stats["t_reached"] < 1e5
    assert np.array_equal(tr.z[-1], tr.final_state)
