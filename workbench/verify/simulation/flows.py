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

__all__ = ["FlowSystem", "LoopFlow"]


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


class LoopFlow(FlowSystem):
    """What the flows of the closed loops share (``ClosedLoopFlow`` of one contact in
    :mod:`workbench.verify.orbits.shooting`, ``MultiLoopFlow`` of p contacts in
    :mod:`workbench.verify.simulation.multi`): the flow map through the loop's exact simulator
    with the saltation monodromy, its event counts and the long trajectories of the search.
    The monodromy of a start held on sliding surfaces (a stuck contact, a sliding compensation
    input) carries the projection onto them: the simulators start Φ at it
    (:func:`workbench.verify.simulation.multi.held_projection`, for every p).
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
        """ż at z in the mode the flow's simulator starts z in (the start rule of the exact
        method with the run's tolerances: rtol, atol and z_scale = max|z|; a start on a sliding
        surface is held there when its value may be) — the field the flow map's derivative sees
        along the orbit (the phase condition of the shooting, the trivial multiplier's
        eigenvector Φ·f = f).  A regularised method: the loop's field in the mode at z."""
        z = np.asarray(z, dtype=float)
        if self.method != "exact":
            return np.asarray(self.loop.vector_field(z), dtype=float)
        tol = {"rtol": self.rtol, "atol": self.atol, "z_scale": float(np.max(np.abs(z)))}
        mode = self.loop.initial_modes(z, **tol) if self.loop.p > 1 else self.loop.initial_mode(z, **tol)
        return np.asarray(self.loop.vector_field(z, mode), dtype=float)

    # -- flow -------------------------------------------------------------------------------
    def _sim_kwargs(self):
        kw: dict[str, Any] = {"rtol": self.rtol, "atol": self.atol}
        if self.max_events is not None:
            kw["max_events"] = self.max_events
        if self.max_wall_s is not None:
            kw["max_wall_s"] = self.max_wall_s
        return kw

    def _run(self, z0, t_end, **kw):  # pragma: no cover - abstract
        """The simulator call (what a loop type provides)."""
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
