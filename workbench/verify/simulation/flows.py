"""The flow interface's base classes for the simulated closed loops (below the orbits layer:
``workbench.verify.orbits`` builds shooting, search and continuation on them; the p-contact
``MultiLoopFlow`` of :mod:`workbench.verify.simulation.multi` derives from :class:`LoopFlow`
here without importing the orbits layer).

:class:`FlowSystem` is the base of every concrete flow (``flow(z0, T, sensitivity) -> (zT, Phi,
info)``, the protocol ``workbench.verify.orbits.shooting.Flow``); :class:`LoopFlow` is what the
flows of a 1-contact and a p-contact ``ClosedLoop`` share.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from workbench.errors import FlowError
from workbench.verify.simulation.trajectory import EventKind, EventLog, SimStatus, Trajectory

__all__ = ["FlowSystem", "LoopFlow", "held_projection"]


def _event_kind(e: Any) -> str:
    if isinstance(e, tuple):
        return str(e[1])
    return str(getattr(e, "kind", e))


def _event_time(e: Any) -> float:
    if isinstance(e, tuple):
        return float(e[0])
    return float(getattr(e, "t"))


def _event_state(e: Any) -> np.ndarray:
    if isinstance(e, tuple):
        return np.asarray(e[2], dtype=float)
    return np.asarray(getattr(e, "z"), dtype=float)


class FlowSystem:
    """Base class of the concrete flows: subclasses implement ``_integrate``."""

    n: int = 0
    odd: bool = False
    section_index: int = 1
    state_names: tuple[str, ...] = ()

    def __call__(self, z0, T, sensitivity: bool = False):
        return self._integrate(np.asarray(z0, dtype=float), float(T), bool(sensitivity))

    def vector_field(self, z):  # pragma: no cover - abstract
        raise NotImplementedError

    def trajectory(self, z0, t_end: float, **kw) -> Trajectory:
        _, _, info = self._integrate(np.asarray(z0, dtype=float), float(t_end), False)
        return info["trajectory"]

    def _integrate(self, z0, T, sensitivity):  # pragma: no cover - abstract
        raise NotImplementedError


def _fd_jacobian(f: Callable[[np.ndarray], np.ndarray], x: np.ndarray, h: float = 1e-7) -> np.ndarray:
    n = x.size
    J = np.empty((n, n))
    for j in range(n):
        hj = h * max(1.0, abs(x[j]))
        e = np.zeros(n)
        e[j] = hj
        J[:, j] = (np.asarray(f(x + e)) - np.asarray(f(x - e))) / (2 * hj)
    return J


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
    from workbench.verify.simulation.loop import KM, ClosedLoop

    nz = int(np.asarray(loop.A).shape[0])
    pairs = [(int(code) // 100 ** i) % 100 for i in range(int(getattr(loop, "p", 1)))]
    if all(pr // 10 != 0 and pr % 10 != 3 for pr in pairs):
        return None                                  # nothing stuck, no input held
    if getattr(loop, "merged", False):
        if (int(code) % 100) // 10 != 0:
            return None
        dirs, rows = np.asarray(loop.B, float)[:, :1], np.asarray(loop.C, float)[:1]
    else:
        from workbench.verify.simulation.multi import unit_modes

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


class LoopFlow(FlowSystem):
    """What the flows of the closed loops share (``ClosedLoopFlow`` of one contact in
    :mod:`workbench.verify.orbits.shooting`, ``MultiLoopFlow`` of p contacts in
    :mod:`workbench.verify.simulation.multi`): the flow map through the loop's exact simulator
    with the saltation monodromy, its event counts and the long trajectories of the search.
    The monodromy of a start held on sliding surfaces (a stuck contact, a sliding compensation
    input) carries the projection onto them (:func:`held_projection`).
    A subclass sets ``loop``, ``method``, ``rtol``, ``atol``, ``max_events``, ``max_wall_s``,
    ``n``, ``section_index``, ``state_names``, ``odd`` and implements :meth:`_run` (the
    simulator call)."""

    loop: Any = None
    method: str = "exact"
    rtol: float = 1e-10
    atol: float = 1e-12
    max_events: int | None = None
    max_wall_s: float | None = 20.0

    # -- vector field (for the phase condition) ------------------------------------------
    def vector_field(self, z):
        """The Filippov vector field of the loop in the mode at z (the loop's ``vector_field``)."""
        return np.asarray(self.loop.vector_field(np.asarray(z, dtype=float)), dtype=float)

    # -- flow -------------------------------------------------------------------------------
    def _sim_kwargs(self):
        kw: dict[str, Any] = {"rtol": self.rtol, "atol": self.atol}
        if self.max_events is not None:
            kw["max_events"] = self.max_events
        if self.max_wall_s is not None:
            kw["max_wall_s"] = self.max_wall_s
        return kw

    def _run(self, z0, t_end, **kw):  # pragma: no cover - abstract
        """The simulator call (the one thing a loop type provides)."""
        raise NotImplementedError

    def _integrate(self, z0, T, sensitivity):
        kw = self._sim_kwargs()
        traj = self._run(z0, T, sensitivity=bool(sensitivity), **kw)
        status = SimStatus.parse(traj.status)
        if not status.completed:
            raise FlowError(f"simulation status {status.value!r}")
        zT = np.asarray(getattr(traj, "final_state", None) if getattr(traj, "final_state", None) is not None
                        else np.asarray(traj.z)[-1], dtype=float)
        Phi = None
        if sensitivity:
            Phi = getattr(traj, "monodromy", None)
            if Phi is None:
                raise FlowError("simulator returned no monodromy")
            Phi = np.asarray(Phi, dtype=float)
            modes = getattr(traj, "modes", None)
            if modes is not None and len(modes):
                Pi = held_projection(self.loop, int(modes[0]))
                if Pi is not None:
                    Phi = Phi @ Pi
        counts = dict(traj.event_counts()) if hasattr(traj, "event_counts") else {}
        events = getattr(traj, "events", None)
        kinds = events.kinds() if isinstance(events, EventLog) else tuple(_event_kind(e) for e in events or ())
        info = {"stick_phases": int(counts.get("slip_to_stick", 0)), "event_counts": counts,
                "signature": kinds, "trajectory": traj, "status": status}
        for bad in (EventKind.ZENO, EventKind.REPULSIVE):
            if counts.get(bad, 0):
                info["warning"] = f"{bad} event(s) in the flow"
        return zT, Phi, info

    def trajectory(self, z0, t_end, **kw):
        skw = self._sim_kwargs()
        skw.update(kw)
        return self._run(np.asarray(z0, float), float(t_end), **skw)
