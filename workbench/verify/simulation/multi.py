"""Closed loops with p frictional contacts and their exact Filippov simulation (SPEC §2, beyond
the thesis: ``ẋ = A x − B_f F(E_f x) + B u`` with one friction law per contact).

Every structure that makes sense for p contacts reduces to

    ż = A z − Σᵢ bᵢ·Fᵢ(cᵢ·z) + s·Σⱼ dⱼ·F̂ⱼ(gⱼ·z),      F̂ⱼ(0) = clip(hⱼ·z)  [6.11],

with the columns ``B`` (nz×p) and rows ``C`` (p×nz) of the contacts and the columns ``D``
(nz×q), rows ``G``, ``H`` (q×nz) of the compensation inputs (q = p or 0).  The one
:class:`~workbench.verify.simulation.loop.ClosedLoop` holds it (``MultiClosedLoop`` is a name for
it); :func:`simulate_multi` integrates it event-driven with a mode per contact and per
compensation input (``workbench.verify.simulation._units``, run by the one event loop ``_event_loop.run_chunk``: the choice of the joint stick solve is
explained there).  The result is the ordinary :class:`~workbench.verify.simulation.trajectory.Trajectory`;
its mode codes are Σᵢ (10·fmᵢ + cmᵢ)·100ⁱ (for p = 1 the 1-contact code 10·fm + cm), its events
are :class:`ContactEvent` (the 1-contact kinds plus the contact index).

:func:`simulate_multi` runs any not merged loop, a 1-contact one too (its p-contact form is
:meth:`ClosedLoop.from_closed_loop`); ``workbench.simulate`` keeps the 1-contact simulator as the
fast path for p = 1.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.verify.simulation._unit_pack import pack as _pack_units
from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.flows import LoopFlow, _fd_jacobian
from workbench.verify.simulation.loop import ClosedLoop, _initial_modes
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory, check_horizon

K = _kernels()          # the one event loop run_chunk, compiled ahead of time when built (aot.kernels)
KM = _kernels("units")  # the p-contact unit encoding (_units), the same way

__all__ = ["MultiClosedLoop", "ContactEvent", "MultiRun", "simulate_multi", "flow_multi", "mode_names", "held_projection",
           "stack_loops", "MultiLoopFlow", "unit_modes"]

_CHUNK_STEPS = 20_000
_CHUNK_EVENTS = 2_048
METHODS = {"exact": KM.METHOD_EXACT, "switch": KM.METHOD_SWITCH, "arctan": KM.METHOD_ARCTAN}


@dataclass(frozen=True)
class ContactEvent(Event):
    """An :class:`Event` of a p-contact run: ``contact`` is the contact the unit belongs to,
    ``compensation`` whether the unit is that contact's compensation input."""

    contact: int = 0
    compensation: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "contact": int(self.contact),
                "compensation": bool(self.compensation)}


#: The closed loop of p contacts is the one :class:`~workbench.verify.simulation.loop.ClosedLoop`
#: (this name is kept for the general case).
MultiClosedLoop = ClosedLoop


def stack_loops(a: ClosedLoop, b: ClosedLoop) -> ClosedLoop:
    """Two decoupled (not merged) loops as one loop with p_a + p_b contacts (block-diagonal, each
    in its p-contact form :meth:`ClosedLoop.from_closed_loop`; a loop without compensation gets
    inputs of zeros).  Both must use the same compensation scale or none."""
    from scipy.linalg import block_diag

    a, b = ClosedLoop.from_closed_loop(a), ClosedLoop.from_closed_loop(b)

    def comp(x: ClosedLoop):
        if x.q:
            return x.D, x.G, x.H, x.compensations
        return (np.zeros((x.nz, x.p)), np.zeros((x.p, x.nz)), np.zeros((x.p, x.nz)),
                np.zeros((x.p, 2, 6)))

    s = a.comp_scale if a.q else b.comp_scale
    if a.q and b.q and a.comp_scale != b.comp_scale:
        raise ValueError("stack_loops: the two loops have different compensation scales")
    (Da, Ga, Ha, La), (Db, Gb, Hb, Lb) = comp(a), comp(b)
    q = a.q or b.q
    return ClosedLoop(
        A=block_diag(a.A, b.A), B=block_diag(a.B, b.B), C=block_diag(a.C, b.C),
        frictions=np.concatenate([a.frictions, b.frictions]),
        D=block_diag(Da, Db) if q else None, G=block_diag(Ga, Gb) if q else None,
        H=block_diag(Ha, Hb) if q else None,
        compensations=np.concatenate([La, Lb]) if q else None, comp_scale=s if q else 0.0,
        position_index=a.position_index, state_names=a.state_names + b.state_names)


def mode_names(code: int, p: int) -> list[str]:
    """Readable names of a p-contact mode code, one per contact (1-contact names)."""
    from workbench.verify.simulation.loop import mode_name
    return [mode_name((int(code) // 100 ** i) % 100) for i in range(p)]


def simulate_multi(loop: ClosedLoop, z0, t_end: float, *, method: str = "exact",
                   rtol: float = 1e-10, atol: float = 1e-12, eta: float = 1e-5,
                   max_events: int = 100_000, max_wall_s: float = 60.0,
                   sensitivity: bool = False, t0: float = 0.0, store_every: int = 1,
                   kappa: float | None = None, zeno_window: float | None = None,
                   h_max: float | None = None, eps: float = 1e4) -> Trajectory:
    """Simulate the p-contact ``loop`` from ``z0`` (arguments as
    :func:`workbench.verify.simulation.simulator.simulate`; ``method`` "exact", "switch" or
    "arctan": the arctan law [2.11] per contact, steepness ``eps``)."""
    if not isinstance(loop, ClosedLoop):
        raise TypeError("simulate_multi needs a ClosedLoop")
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    if sensitivity and method != "exact":
        raise ValueError("sensitivity=True needs method='exact'")
    nz = loop.nz
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (nz,) or not np.all(np.isfinite(z0)):
        raise ValueError(f"z0 must be finite with shape ({nz},), got {z0.shape}")
    t0, t_end = check_horizon(t0, t_end)
    for bad, message in ((not (rtol > 0 and atol > 0), "rtol and atol must be positive"),
                         (method == "switch" and not eta > 0, "eta must be positive"),
                         (method == "arctan" and not eps > 0, "eps must be positive")):
        if bad:
            raise ValueError(message)
    store_every = max(1, int(store_every))
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget
    run = MultiRun(loop, z0, t0=t0, method=method, rtol=rtol, atol=atol, eta=eta, eps=eps, kappa=kappa,
                   sensitivity=sensitivity, store_every=store_every, max_events=max_events,
                   zeno_dt=float(zeno_window) if zeno_window is not None
                   else 1e-9 * max(1.0, t_end - t0),
                   h_max=float(h_max) if h_max is not None else max(t_end - t0, 1e-300),
                   z_scale=float(np.max(np.abs(z0))))
    data, UP, y, modes, st, ist = run.data, run.data[7], run.y, run.modes, run.st, run.ist
    parts: list[tuple] = []
    while True:
        status, pts, evs = run.chunk(t_end)
        parts.append(pts + evs)
        if status != K.ST_CONTINUE:
            break
        if time.perf_counter() - wall0 > max_wall_s:
            status = K.ST_WALL_TIME
            break
    cols = list(zip(*parts))
    t_arr, z_arr, f_arr, m_arr = (np.concatenate(c) for c in cols[:4])
    code = run.code
    if status == K.ST_WALL_TIME and (len(t_arr) == 0 or t_arr[-1] != st[0]):
        t_arr = np.append(t_arr, st[0])
        z_arr = np.vstack([z_arr, y[:nz]])
        f_arr = np.vstack([f_arr, f_arr[-1:] if len(f_arr) else np.zeros((1, nz))])
        m_arr = np.append(m_arr, code)
    Et, Ek, Ez, Efr, Eto, Eu = (np.concatenate(c) for c in cols[4:])
    p = loop.p
    events: list[Event] = [
        ContactEvent(float(et), EventKind.from_code(ek), ez.copy(), int(ef), int(eto),
                     contact=int(eu) % p, compensation=bool(eu >= p))
        for et, ek, ez, ef, eto, eu in zip(Et, Ek, Ez, Efr, Eto, Eu)]
    final = y[:nz].copy()
    mono = y[nz:].reshape(nz, nz).copy() if sensitivity else None
    for a in (t_arr, z_arr, m_arr, f_arr, final):
        a.setflags(write=False)
    reg: dict[str, Any]
    if method == "exact":
        reg = {"name": "none (exact Filippov events, p contacts)", "rtol": rtol, "atol": atol,
               "stick_force_tolerance": [float(x) for x in UP[:, KM.UP_TOLR]],
               "surface_offset": float(data[8][KM.GS_VTOL]),
               "stick_solve": "enumeration of the mode combinations (held first)"}
    elif method == "arctan":
        reg = {"name": "arctan [2.11] per contact", "eps": eps, "rtol": rtol, "atol": atol,
               "note": "numerical device, not the model: F_i = g_i(v_i)·(2/pi)·arctan(eps·v_i)"}
    else:
        reg = {"name": "switch model [2.13], [4.3] per contact (Leine et al. 1998)", "eta": eta,
               "kappa": [float(x) for x in UP[:, KM.UP_KAPPA]], "rtol": rtol, "atol": atol,
               "note": "numerical device, not the model: bands |v_i| <= eta, stuck contacts "
                       "solved together with c_i·dz/dt = -kappa_i·v_i"}
    return Trajectory(
        t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
        final_mode=int(m_arr[-1]) if len(m_arr) else code, status=SimStatus.from_code(status),
        method=method, regularisation=reg, monodromy=mono,
        wall_time_s=time.perf_counter() - wall0, zdot=f_arr,
        stats={"steps": int(ist[2]), "rejected": int(ist[3]), "t_reached": float(st[0]),
               "contacts": p, "zeno_resolutions": int(ist[6])})


class MultiRun:
    """A resumable run of the p-contact kernel: the state the kernel carries between chunks
    (time, step size, unit modes, counters, Zeno rings) and preallocated output buffers.

    :func:`simulate_multi` runs one to the end; the sampled-data simulation
    (:mod:`workbench.verify.simulation.sampled`) resumes one between samples with a new held
    input (:meth:`set_state`).  Arguments as :func:`simulate_multi`; ``cap_points`` and
    ``cap_events`` size the buffers of one :meth:`chunk`.
    """

    def __init__(self, loop: ClosedLoop, z0: np.ndarray, *, t0: float = 0.0,
                 method: str = "exact", rtol: float = 1e-10, atol: float = 1e-12,
                 eta: float = 1e-5, kappa: float | None = None, sensitivity: bool = False,
                 eps: float = 1e4,
                 store_every: int = 1, max_events: int = 100_000, zeno_dt: float = 1e-9,
                 h_max: float = 1e300, z_scale: float = 1.0, max_steps: int = _CHUNK_STEPS,
                 cap_points: int | None = None, cap_events: int = _CHUNK_EVENTS) -> None:
        self.loop = loop
        nz = self.nz = loop.nz
        self.data = loop.kernel_data_multi(method=METHODS[method], rtol=rtol, atol=atol, eta=eta, eps=eps,
                                     z_scale=z_scale, kappa=kappa)
        self.P = _pack_units(*self.data)
        U = self.data[7].shape[0]
        z0 = np.asarray(z0, dtype=float).reshape(nz)
        self.modes = (_initial_modes(loop, z0, self.data) if method == "exact"
                      else np.ones(U, dtype=np.int64))
        self.sensitivity = bool(sensitivity)
        self.y = np.zeros(nz + nz * nz if sensitivity else nz)
        self.y[:nz] = z0
        self.st = np.array([float(t0), 0.0])
        if sensitivity:
            # Φ(t0): the projection onto the surfaces a held start is held on (held_projection)
            Pi = held_projection(loop, self.code) if method == "exact" else None
            self.y[nz:] = (np.eye(nz) if Pi is None else Pi).reshape(-1)
        self.ist = np.zeros(7, dtype=np.int64)
        self.ring = np.zeros((U, KM.ZENO_RING + 1))
        self.zt_last = np.full(U, -np.inf)
        self.rtol, self.atol = float(rtol), float(atol)
        self.store_every, self.max_steps = max(1, int(store_every)), int(max_steps)
        self.max_events, self.zeno_dt, self.h_max = int(max_events), float(zeno_dt), float(h_max)
        cap_p = (cap_points if cap_points is not None
                 else self.max_steps // self.store_every + 4 * cap_events + 16)
        cap_e = max(int(cap_events), 2 * U + 16)
        self._pts = (np.empty(cap_p), np.empty((cap_p, nz)), np.empty((cap_p, nz)),
                     np.empty(cap_p, dtype=np.int64))
        self._evs = (np.empty(cap_e), np.empty(cap_e, dtype=np.int64), np.empty((cap_e, nz)),
                     np.empty(cap_e, dtype=np.int64), np.empty(cap_e, dtype=np.int64),
                     np.empty(cap_e, dtype=np.int64))

    @property
    def t(self) -> float:
        """Time reached [s]."""
        return float(self.st[0])

    @property
    def code(self) -> int:
        """The mode code of the current unit modes (module docstring)."""
        return int(KM.code_p(self.modes, self.P, self.loop.p))

    def set_state(self, index: int, value: float) -> None:
        """Set state entry ``index`` (e.g. a held input) before the next :meth:`chunk`; the
        segment start is stored again and the modes are re-decided at the start of the chunk
        (a guard violated by the jump is a zero-length event)."""
        self.y[index] = float(value)
        self.ist[1] = 0

    def skip_to(self, t1: float) -> None:
        """Advance the time only (the caller proved that the state rests)."""
        self.st[0] = float(t1)

    def chunk(self, t_end: float) -> tuple[int, tuple, tuple]:
        """One call of the kernel towards ``t_end``: ``(status, (t, z, ż, modes), (t, kind, z,
        from, to, unit))`` with copies of the filled parts of the buffers."""
        status, n_p, n_e = K.run_chunk(
            self.P, self.y, self.modes, self.st, self.ist, self.ring, self.zt_last,
            float(t_end), self.rtol, self.atol, self.sensitivity, self.store_every,
            self.max_steps, self.max_events, self.zeno_dt, self.h_max, *self._pts, *self._evs)
        return (int(status), tuple(a[:n_p].copy() for a in self._pts),
                tuple(a[:n_e].copy() for a in self._evs))



def flow_multi(loop: ClosedLoop, z0, T: float, *, sensitivity: bool = True, **kwargs):
    """The flow map φ_T(z0): ``(zT, Phi, traj)`` (Phi with the saltation matrices of every
    switching surface of every contact); usable as a ``workbench.verify.orbits.shooting.CallableFlow``."""
    t0 = kwargs.pop("t0", 0.0)
    traj = simulate_multi(loop, z0, t0 + T, sensitivity=sensitivity, t0=t0, **kwargs)
    return (traj.final_state.copy(), None if traj.monodromy is None else traj.monodromy.copy(),
            traj)


def unit_modes(code: int, loop: ClosedLoop) -> np.ndarray:
    """The unit modes (contacts, then compensation inputs; 0 held, 1 +, 2 −) of a mode code."""
    p, q = loop.p, loop.q
    out = np.ones(p + q, dtype=np.int64)
    for i in range(p):
        pair = (int(code) // 100 ** i) % 100
        fm, cm = divmod(pair, 10)
        out[i] = fm if fm in (0, 1, 2) else 0
        if q:
            out[p + i] = 0 if cm == 3 else (cm if cm in (1, 2) else 1)
    return out


def held_projection(loop: Any, code: int) -> np.ndarray | None:
    """The projection onto the switching surfaces a state of mode ``code`` is held on, or None
    when it is held on none.

    A start z₀ on a sliding surface rᵤ·z = 0 (a stuck contact, v = c·z = 0; a compensation input
    held on w = g·z = 0 whose own value enters ẇ, g·d ≠ 0) is not a point of a smooth flow in
    every direction: a perturbation δ off the surfaces slips for a time O(‖δ‖) and arrives back
    on them, and the arrival's saltation matrix (SPEC §5, Leine et al. 1998) maps it onto them.
    For the held units S, with force directions B_S (the columns bᵢ, −s·dⱼ) and surface normals
    R_S (the rows cᵢ, gⱼ), that matrix is the projection along the forces

        Π = I − B_S (R_S B_S)⁻¹ R_S,

    the same for both sides of every surface (f⁺ − f_S and f⁻ − f_S both lie in the span of B_S),
    so ∂φ_T/∂z₀ = Φ_held·Π, where Φ_held is the transition matrix of the held field.  Π is
    idempotent, so a monodromy that already carries it is unchanged by another factor Π.

    ``code`` is the simulator's mode code (one contact: 10·fm + cm; p contacts: Σᵢ(10·fmᵢ + cmᵢ)·100ⁱ,
    ARCHITECTURE.md).  A compensation input held at clip(h·z) with g·d = 0 (its value does not
    enter ẇ: no sliding) and a rest in a repulsive set (fm = 3) add no surface.

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.verify.simulation.loop import ClosedLoop
    >>> from workbench.models.friction import Coulomb
    >>> lp = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, -0.1]]), b=[0.0, 1.0], c=[0.0, 1.0],
    ...                 friction=Coulomb(Fc=1.0).kernel_params())
    >>> held_projection(lp, 0)          # stuck: the velocity perturbation is projected out
    array([[1., 0.],
           [0., 0.]])
    >>> held_projection(lp, 10) is None     # slipping: held on nothing
    True
    """
    nz = int(np.asarray(loop.A).shape[0])
    pairs = [(int(code) // 100 ** i) % 100 for i in range(int(getattr(loop, "p", 1)))]
    if all(pr // 10 != 0 and pr % 10 != 3 for pr in pairs):
        return None                                  # nothing stuck, no input held
    if getattr(loop, "merged", False):
        if (int(code) % 100) // 10 != 0:
            return None
        dirs, rows = np.asarray(loop.B, float)[:, :1], np.asarray(loop.C, float)[:1]
    else:
        form = ClosedLoop.from_closed_loop(loop)
        _, R, Bc, *_rest, UP, _gs = form.kernel_data_multi()
        modes = unit_modes(int(code), form)
        held = [u for u in range(R.shape[0])
                if modes[u] == KM.HELD and UP[u, KM.UP_TYPE] == KM.FIL and (u >= form.p or pairs[u] // 10 == 0)]
        if not held:
            return None
        dirs, rows = Bc[held].T, R[held]
    M = rows @ dirs
    return np.eye(nz) - dirs @ np.linalg.solve(M, rows)


class MultiLoopFlow(LoopFlow):
    """A p-contact :class:`ClosedLoop` as a :class:`workbench.verify.orbits.shooting.Flow` (shooting, Floquet
    multipliers, the limit-cycle search work unchanged): the shared
    :class:`~workbench.verify.simulation.flows.LoopFlow` with :func:`simulate_multi` as the
    simulator; the Poincaré section is contact 1's velocity."""

    def __init__(self, loop: ClosedLoop, *, rtol: float = 1e-10, atol: float = 1e-12,
                 max_events: int | None = None, max_wall_s: float | None = 20.0,
                 odd: bool | None = None):
        self.loop = loop
        self.method = "exact"
        self.rtol, self.atol = rtol, atol
        self.max_events = max_events
        self.max_wall_s = max_wall_s
        self.n = loop.nz
        self.c = np.asarray(loop.C[0], dtype=float)
        nzc = np.flatnonzero(np.abs(self.c) > 0)
        self.section_index = int(nzc[0]) if nzc.size == 1 else int(np.argmax(np.abs(self.c)))
        self.state_names = loop.state_names
        if odd is None:
            laws = np.concatenate([loop.frictions, loop.compensations])
            odd = bool(np.allclose(laws[:, 0], laws[:, 1]))
        self.odd = bool(odd)

    def vector_field(self, z):
        """ż at z in the unit modes :func:`simulate_multi` starts z in (the flow's tolerances,
        z_scale = max|z|; a 1-contact loop too: this flow runs the unit encoding for every p)."""
        z = np.asarray(z, dtype=float)
        modes = self.loop.initial_modes(z, rtol=self.rtol, atol=self.atol,
                                        z_scale=float(np.max(np.abs(z))))
        return self.loop.vector_field_multi(z, modes)

    def vf_jacobian(self, z):
        return _fd_jacobian(self.vector_field, np.asarray(z, dtype=float), 1e-8)

    def _run(self, z0, t_end, **kw):
        return simulate_multi(self.loop, z0, t_end, **kw)
