"""The mode a start takes is the mode an arrival would hold it in, for every unit type and both
encodings, so no event happens at t = 0.

A start on a sliding surface (a stuck contact, v = c·z = 0; a compensation input held on
w = g·z = 0) is, in practice, on it to round-off only: the shooting's points and every state
the simulator projects onto a held surface have |r·z| ~ 1e−18, not 0.  The free guards fire
only past the guard offset vtol (``loop._surface_offset``, ≥ 1e−15), so such a start is on the
surface as far as the event loop can tell, and the arrival rule decides its mode: held when the
value may be held (``_kernels.may_hold``, the band tolR of the exit guards, the same arithmetic
as an arrival), else free towards the violated bound.  A classification by the sign of r·z (or
by the exact inequality F ≤ Fs) leaves such a start free and the event loop holds it after a
step of ~1e−15 s (a ``slip_to_stick`` or ``comp_slide`` at t ≈ 0), or leaves free a start the
arrival rule would hold.

Every case runs a 1-contact loop through both encodings (the scalar path ``simulate`` and the
unit encoding ``simulate_multi`` of its p-contact form) and the two-contact stage through the unit
encoding, and checks the initial mode code and that the first 1 µs has no event: the designed
starts are O(0.1) away from every surface they are not on (rates O(1) per second), so no event of
the motion lies within 1 µs, and any event there is a mode change of the start itself.
"""
from __future__ import annotations

import numpy as np
import pytest

import workbench.pipeline as P
from workbench.models import Coulomb, CoulombStatic
from workbench.models.scenario import get_scenario
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.multi import held_projection, simulate_multi, unit_modes
from workbench.verify.simulation.simulator import simulate

RTOL, ATOL = 1e-10, 1e-12     # the simulators' defaults (the bands below are computed with them)
T_START = 1e-6                # the window in which no event may happen (module docstring)
ROUND_OFF = 1e-17             # |r·z| of a start on a surface to round-off (below vtol = 1e-15)
STICK, SLIP_POS, SLIP_NEG = 0, 1, 2          # contact modes (1-contact codes)
C_POS, C_NEG, C_HELD = 1, 2, 3               # compensation modes in a code (3: held on w = 0)


def _loop(comp_enters_wdot: bool) -> ClosedLoop:
    """ẍ = −2x − 0.1ẋ − F + s·F̂(w), F ∈ Coulomb + static (Fc = 0.3, Fs = 0.5), and an
    estimated velocity w with ẇ = ẋ − w − s·F̂(w) (``comp_enters_wdot``: g·d = −1, the
    compensation holds w = 0 by its own value, a FIL unit; F̂_eq = ẋ − w) or ẇ = ẋ − w (g·d = 0,
    a CLIP unit held at clip(h·z) = 0 when the state rests on w = 0).  F̂ ∈ Coulomb(0.3), s = 1.
    With w held, F̂ = F̂_eq and the contact's equivalent force is F_eq = −2x + F̂ (at ẋ = 0)."""
    d = [0.0, 1.0, -1.0] if comp_enters_wdot else [0.0, 1.0, 0.0]
    return ClosedLoop(A=np.array([[0.0, 1.0, 0.0], [-2.0, -0.1, 0.0], [0.0, 1.0, -1.0]]),
                      b=[0.0, 1.0, 0.0], c=[0.0, 1.0, 0.0],
                      friction=CoulombStatic(0.3, 0.5).kernel_params(),
                      d=d, g=[0.0, 0.0, 1.0], h=[0.0, 0.0, 0.0],
                      compensation=Coulomb(0.3).kernel_params(), comp_scale=1.0)


def _bands(loop: ClosedLoop, z) -> tuple[float, float]:
    """(tolR of the stick interval, tolR of the compensation's hull) the simulator uses for z."""
    sc = loop.kernel_data(rtol=RTOL, atol=ATOL, z_scale=float(np.max(np.abs(z))))[4]
    return float(sc[K.SC_TOLR]), float(sc[K.SC_TOLRH])


def _cases():
    """(name, loop, start, expected code 10·fm + cm); starts at the stick bound are placed by
    the band tolR at a z_scale of 0.25 (the band changes by ~1e−10 relative with the start's
    own size, far inside the margins 0.5·tolR and 4·tolR used)."""
    fil, clip = _loop(True), _loop(False)
    tolr, tolrh = _bands(fil, [0.25, 0.0, 0.0])
    tolr_c, _ = _bands(clip, [0.25, 0.0, 0.0])
    return [
        # a stuck contact (F_eq = −0.2 inside ±0.5) with v on v = 0 to round-off; w = 0 held
        # (F̂_eq = v − w ≈ 0 inside ±0.3)
        ("stuck, v to round-off", fil, [0.1, ROUND_OFF, 0.0], 10 * STICK + C_HELD),
        ("stuck, v = −round-off", fil, [0.1, -ROUND_OFF, 0.0], 10 * STICK + C_HELD),
        # F_eq = −2x = Fs + tolR/2: an arrival holds it (may_hold), so must the start
        ("stuck at Fs within tolR", fil, [-(0.5 + 0.5 * tolr) / 2.0, 0.0, 0.0],
         10 * STICK + C_HELD),
        # F_eq = Fs + 4·tolR and 0.8 > Fs: outside the band, the contact slips towards +
        ("not stuck: F beyond the band", fil, [-(0.5 + 4.0 * tolr) / 2.0, 0.0, 0.0],
         10 * SLIP_POS + C_HELD),
        ("not stuck: F = 0.8", fil, [-0.4, 0.0, 0.0], 10 * SLIP_POS + C_HELD),
        # the compensation held on w = 0 (F̂_eq = v = 0.2 inside ±0.3), w on it to round-off
        ("comp held, w to round-off", fil, [0.1, 0.2, ROUND_OFF], 10 * SLIP_POS + C_HELD),
        ("comp held, w = −round-off", fil, [0.1, 0.2, -ROUND_OFF], 10 * SLIP_POS + C_HELD),
        # F̂_eq = 0.3 + tolR/2: held (x = 0.1: v̇ < 0, the held value moves inwards); 0.3 +
        # 4·tolR and 0.5: beyond the hull, w leaves to + (x = −0.5: v̇ > 0, the excess grows)
        ("comp held at its bound within tolR", fil, [0.1, 0.3 + 0.5 * tolrh, 0.0],
         10 * SLIP_POS + C_HELD),
        ("comp not held: beyond the band", fil, [-0.5, 0.3 + 4.0 * tolrh, 0.0],
         10 * SLIP_POS + C_POS),
        ("comp not held: F̂_eq = 0.5", fil, [-0.5, 0.5, 0.0], 10 * SLIP_POS + C_POS),
        # g·d = 0: at rest on w = 0 (ẇ = −w ≈ 1e−17, far below wtol·‖A‖∞): held at clip(h·z);
        # with ẇ = v = 0.2 it is not at rest and leaves to +
        ("CLIP at rest on w", clip, [0.1, 0.0, ROUND_OFF], 10 * STICK + C_HELD),
        ("CLIP not at rest", clip, [0.1, 0.2, 0.0], 10 * SLIP_POS + C_POS),
        ("CLIP stuck at Fs within tolR", clip, [-(0.5 + 0.5 * tolr_c) / 2.0, 0.0, 0.0],
         10 * STICK + C_HELD),
    ]


CASES = _cases()


@pytest.mark.parametrize("name, loop, z0, code", CASES, ids=[c[0] for c in CASES])
@pytest.mark.parametrize("encoding", ["scalar", "units"])
def test_one_contact_start_takes_the_arrival_mode(encoding, name, loop, z0, code):
    z0 = np.array(z0)
    if encoding == "scalar":
        tr = simulate(loop, z0, T_START, rtol=RTOL, atol=ATOL)
    else:
        tr = simulate_multi(ClosedLoop.from_closed_loop(loop), z0, T_START, rtol=RTOL, atol=ATOL)
    assert int(tr.modes[0]) == code
    assert [(e.t, str(e.kind)) for e in tr.events] == []
    assert int(tr.final_mode) == code


def test_the_bound_cases_are_where_they_are_meant_to_be():
    """The premises of the cases at the bounds, from the loop's own held values (an
    independent evaluation: ClosedLoop.unit_forces in the held modes)."""
    fil = _loop(True)
    tolr, tolrh = _bands(fil, [0.25, 0.0, 0.0])
    form = ClosedLoop.from_closed_loop(fil)
    held = np.array([0, 0])
    for frac, inside in ((0.5, True), (4.0, False)):
        F = form.unit_forces([-(0.5 + frac * tolr) / 2.0, 0.0, 0.0], held)[0]
        assert bool(F - 0.5 <= tolr) is inside and F > 0.5
        Fh = form.unit_forces([-0.5, 0.3 + frac * tolrh, 0.0], np.array([1, 0]))[1]
        assert bool(Fh - 0.3 <= tolrh) is inside and Fh > 0.3


# ---------------------------------------------------------------------------------------------
# the two-contact stage (S5, p = 2): contact 2 stuck and compensation 2 held on w₂ = 0, as on the
# stage's cycles at comp_scale 1.03-1.2, whose points lie on both surfaces to round-off
# ---------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def stage():
    return P.scenario_closed_loop(get_scenario("two-contact-stage-scenario").resolve({}))


def _on_held_surfaces(loop: ClosedLoop, z, w2_offset: float) -> np.ndarray:
    """z projected onto v₂ = 0 and w₂ = 0 along the held forces (``held_projection`` of the mode
    code with contact 2 stuck and its input held: 11 + 100·3), then w₂ set to ``w2_offset``."""
    zs = held_projection(loop, 11 + 100 * (10 * STICK + C_HELD)) @ np.asarray(z, dtype=float)
    g2 = loop.G[1]
    return zs + (w2_offset - g2 @ zs) * g2 / (g2 @ g2)


# (start before the projection, units expected: contact 1, contact 2, input 1, input 2; held 0)
STAGE_CASES = [
    # contact 2's held force −0.2 inside ±0.7, input 2's held value −0.17 inside ±0.7: both held
    ("both held", [0.0, 0.001, 0.05, 0.0, 0.0, 0.001, 0.03, 0.0], [1, 0, 1, 0], (True, True)),
    # input 2's held value −8.6 below −0.7: not held, leaves towards − (the violated bound)
    ("input 2 outside", [0.0, 0.0, 0.05, 0.0, 0.0, 0.01, 0.03, 0.0], [1, 0, 1, 2], (True, False)),
    # contact 2's held force −2.0 below −0.7 (slips −), input 2's value 6.7 above 0.7 (leaves +)
    ("both outside", [0.0, 0.01, 0.05, 0.0, 0.0, 0.0, 0.03, 0.0], [1, 2, 2, 1], (False, False)),
]


@pytest.mark.parametrize("name, z, modes, inside", STAGE_CASES, ids=[c[0] for c in STAGE_CASES])
@pytest.mark.parametrize("w2_offset", [0.0, 1e-18, -1e-18])
def test_two_contact_stage_start_takes_the_arrival_mode(stage, name, z, modes, inside, w2_offset):
    z0 = _on_held_surfaces(stage, z, w2_offset)
    phi = stage.unit_forces(z0, [1, 0, 1, 0])
    up = stage.kernel_data_multi(rtol=RTOL, atol=ATOL)[7]
    assert [bool(-0.7 <= phi[u] <= 0.7) for u in (1, 3)] == list(inside)   # the premise
    assert list(stage.initial_modes(z0)) == modes
    tr = simulate_multi(stage, z0, T_START, rtol=RTOL, atol=ATOL)
    assert list(unit_modes(int(tr.modes[0]), stage)) == modes
    assert [(e.t, str(e.kind), e.contact, e.compensation) for e in tr.events] == []
    assert up[3, 0] == 0.0          # input 2 is a FIL unit (its value enters ẇ₂: g₂·d₂ ≠ 0)
