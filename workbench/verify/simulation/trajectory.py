"""Simulation results: :class:`Trajectory` and :class:`Event` (frozen value types).

Times ``t`` are non-decreasing; at every event the state is stored twice at the same time,
before (old mode, old vector field) and after the transition (new mode).  ``at(t)`` evaluates a
piecewise cubic Hermite interpolant on the stored points and derivatives (exact at the stored
points; between accepted steps its error is far below plotting accuracy, for highest accuracy
integrate to the time you need with ``simulate``/``flow``).  At an event time it returns the
state after the event.
"""
from __future__ import annotations

import enum
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.verify.simulation import _kernels as _K
from workbench.verify.simulation._kernels import EVENT_NAMES

__all__ = ["Event", "Trajectory", "EVENT_KINDS", "SimStatus", "EventKind", "Mode"]


class SimStatus(enum.StrEnum):
    """How a simulation ended: the one enumeration of run status (values are the JSON strings of
    docs/cli.md; a ``StrEnum`` compares equal to its string). Codes are the kernel's ``ST_*``."""

    RUNNING = "running"
    COMPLETED = "completed"
    MAX_EVENTS = "max_events"
    WALL_TIME = "wall_time"
    ZENO = "zeno"
    STEP_SIZE_UNDERFLOW = "step_size_underflow"
    NONFINITE = "nonfinite"

    @classmethod
    def from_code(cls, code: int) -> "SimStatus":
        """The status of a kernel ``ST_*`` code."""
        return cls(_K.STATUS_NAMES[int(code)])

    @classmethod
    def parse(cls, value: Any) -> "SimStatus":
        """A status from a ``SimStatus``, its string or a kernel code; ``ValueError`` otherwise."""
        if isinstance(value, cls):
            return value
        if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
            return cls.from_code(int(value))
        return cls(str(value))

    @property
    def completed(self) -> bool:
        """The run reached its end time."""
        return self is SimStatus.COMPLETED


class EventKind(enum.StrEnum):
    """Kinds of mode transitions (the kernel's ``EV_*`` codes, in that order)."""

    SLIP_TO_STICK = "slip_to_stick"
    STICK_TO_SLIP = "stick_to_slip"
    CROSSING = "crossing"
    COMP_CROSSING = "comp_crossing"
    REPULSIVE = "repulsive"
    ZENO = "zeno"
    COMP_SLIDE = "comp_slide"
    COMP_RELEASE = "comp_release"

    @classmethod
    def from_code(cls, code: int) -> "EventKind":
        """The kind of a kernel ``EV_*`` code (a tuple lookup: called once per event)."""
        return _EVENT_KIND_BY_CODE[int(code)]


class Mode(int):
    """A simulator mode code ``10·friction + compensation`` (kernel ``STICK``/``SLIP_POS``/... and
    ``COMP_*`` constants), as an ``int`` with its two parts named."""

    __slots__ = ()

    @property
    def friction(self) -> int:
        """Friction mode: 0 stick, 1 slip v > 0, 2 slip v < 0, 3 rest at a repulsive set."""
        return int(self) // 10

    @property
    def compensation(self) -> int:
        """Compensation mode: 0 none, 1 w > 0, 2 w < 0, 3 sliding on w = 0."""
        return int(self) % 10

    @property
    def sticking(self) -> bool:
        """Contact at rest (stick or at the ends of a repulsive rest set)."""
        return self.friction in (_K.STICK, _K.REST_REPULSIVE)


_EVENT_KIND_BY_CODE = tuple(EventKind)
assert tuple(k.value for k in EventKind) == tuple(EVENT_NAMES)
assert tuple(s.value for s in SimStatus) == tuple(_K.STATUS_NAMES)

EVENT_KINDS = EVENT_NAMES


@dataclass(frozen=True)
class Event:
    """One mode transition: time, kind (see ``EVENT_KINDS``), state at the event (after the
    projection onto the switching surface) and the mode codes before and after."""

    t: float
    kind: EventKind
    z: np.ndarray
    from_mode: int
    to_mode: int

    def to_dict(self) -> dict[str, Any]:
        return {"t": float(self.t), "kind": str(self.kind), "z": [float(x) for x in self.z],
                "from_mode": int(self.from_mode), "to_mode": int(self.to_mode)}


@dataclass(frozen=True, eq=False)
class Trajectory:
    t: np.ndarray                 # (K,)
    z: np.ndarray                 # (K, nz)
    modes: np.ndarray             # (K,) int mode codes (10*friction mode + comp mode)
    events: list[Event]
    final_state: np.ndarray       # (nz,)
    final_mode: int
    status: SimStatus             # completed | max_events | wall_time | zeno | step_size_underflow | nonfinite
    method: str                   # exact | switch | arctan
    regularisation: dict[str, Any]
    monodromy: np.ndarray | None  # Φ(t_end) (nz, nz) with sensitivity=True
    wall_time_s: float
    zdot: np.ndarray = field(repr=False, default=None)   # (K, nz) vector field at the points
    stats: dict[str, Any] = field(default_factory=dict)
    dense: Any = field(repr=False, default=None)          # optional t ↦ z(t) of a reference flow

    @property
    def t_final(self) -> float:
        return float(self.t[-1])

    @property
    def completed(self) -> bool:
        return self.status == SimStatus.COMPLETED

    def event_counts(self) -> dict[str, int]:
        """Number of events of every kind (all kinds listed, zeros included)."""
        out = {k: 0 for k in EVENT_KINDS}
        for e in self.events:
            out[e.kind] = out.get(e.kind, 0) + 1
        return out

    def events_of(self, *kinds: str) -> list[Event]:
        return [e for e in self.events if e.kind in kinds]

    def event_times(self, *kinds: str) -> np.ndarray:
        return np.array([e.t for e in self.events if not kinds or e.kind in kinds])

    def at(self, t) -> np.ndarray:
        """State at time(s) t (cubic Hermite on the stored points); shape (nz,) or (len(t), nz)."""
        tq = np.asarray(t, dtype=float)
        scalar = tq.ndim == 0
        tq = np.atleast_1d(tq)
        if self.dense is not None:       # a reference flow's own dense output (scipy solve_ivp)
            vals = np.array([np.asarray(self.dense(float(x)), dtype=float) for x in tq])
            return vals[0] if scalar else vals
        T, Z = self.t, self.z
        if np.any(tq < T[0] - 1e-12 * max(1.0, abs(T[0]))) or np.any(
                tq > T[-1] + 1e-12 * max(1.0, abs(T[-1]))):
            raise ValueError(f"time outside the trajectory [{T[0]}, {T[-1]}]")
        K = len(T)
        idx = np.clip(np.searchsorted(T, tq, side="right") - 1, 0, K - 1)
        Fd = self.zdot if self.zdot is not None else np.gradient(Z, T, axis=0)
        j = np.minimum(idx + 1, K - 1)
        h = T[j] - T[idx]
        seg = (j > idx) & (h > 0)
        hs = np.where(seg, h, 1.0)
        s = np.where(seg, (tq - T[idx]) / hs, 0.0)[:, None]
        hh = hs[:, None]
        out = ((1 + 2 * s) * (1 - s) ** 2 * Z[idx] + s * (1 - s) ** 2 * hh * Fd[idx]
               + s * s * (3 - 2 * s) * Z[j] + s * s * (s - 1) * hh * Fd[j])
        out[~seg] = Z[idx[~seg]]
        return out[0] if scalar else out

    def mode_at(self, t: float) -> Mode:
        i = int(np.searchsorted(self.t, t, side="right") - 1)
        return Mode(int(self.modes[max(0, min(i, len(self.modes) - 1))]))

    def summary(self) -> dict[str, Any]:
        return {
            "status": str(self.status), "method": self.method,
            "t_final": self.t_final,
            "final_state": [float(x) for x in self.final_state],
            "final_mode": int(self.final_mode),
            "events": self.event_counts(),
            "regularisation": self.regularisation,
            "wall_time_s": self.wall_time_s,
            "n_points": int(len(self.t)),
            **({"stats": self.stats} if self.stats else {}),
        }
