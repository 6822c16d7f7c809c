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
import operator
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.verify.simulation.aot import kernels as _kernels

_K = _kernels()   # the compiled module of the kernels when built and fresh, else numba's JIT (aot.kernels)
EVENT_NAMES = _K.EVENT_NAMES

__all__ = ["Event", "EventLog", "Trajectory", "EVENT_KINDS", "SimStatus", "EventKind", "Mode", "check_horizon"]


def check_horizon(t0: Any, t_end: Any) -> tuple[float, float]:
    """The start and end time of a simulation as floats, both finite with ``t_end >= t0``.

    Raises :class:`~workbench.errors.InputError` (a ``ValueError``) naming the field otherwise:
    an infinite horizon would run until some other limit stops it, with no answer.

    Examples
    --------
    >>> check_horizon(0, 10)
    (0.0, 10.0)
    >>> check_horizon(0.0, float("inf"))
    Traceback (most recent call last):
    ...
    workbench.errors.InputError: t_end: expected a finite horizon [s], got inf
    """
    from workbench.errors import InputError

    try:
        t0, t_end = float(t0), float(t_end)
    except (TypeError, ValueError):
        raise InputError(f"t_end: expected numbers for t0 and t_end, got {t0!r}, {t_end!r}") from None
    if not np.isfinite(t0):
        raise InputError(f"t0: expected a finite start time [s], got {t0!r}")
    if not np.isfinite(t_end):
        raise InputError(f"t_end: expected a finite horizon [s], got {t_end!r}")
    if not t_end >= t0:
        raise InputError(f"t_end ({t_end}) must be ≥ t0 ({t0})")
    return t0, t_end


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


class EventLog(Sequence[Event]):
    """The events of one simulation as arrays, read as a sequence of :class:`Event`.

    The compiled simulator records the events into arrays (one row per event); a stick–slip
    run has thousands of them (the default design's search: ~3 700 per 10 s run), and building
    one Python object per event cost more than the integration itself.  The arrays are kept and
    an :class:`Event` is built only when one is read (indexing, iteration); counting and
    selecting by kind work on the arrays.  Read-only; equal to a list of the same events
    (``log == []`` for a run without events).

    Parameters
    ----------
    t : ndarray, shape (n,)
        Event times [s].
    kind_code : ndarray of int, shape (n,)
        Kernel ``EV_*`` codes (the order of :class:`EventKind`).
    z : ndarray, shape (n, nz)
        States at the events.
    from_mode, to_mode : ndarray of int, shape (n,)
        Mode codes before and after.
    """

    __slots__ = ("t", "kind_code", "z", "from_mode", "to_mode")

    def __init__(self, t: np.ndarray, kind_code: np.ndarray, z: np.ndarray, from_mode: np.ndarray,
                 to_mode: np.ndarray) -> None:
        arrays = (np.asarray(t, dtype=float).reshape(-1), np.asarray(kind_code, dtype=np.int64).reshape(-1),
                  np.asarray(z, dtype=float), np.asarray(from_mode, dtype=np.int64).reshape(-1),
                  np.asarray(to_mode, dtype=np.int64).reshape(-1))
        n = arrays[0].shape[0]
        if any(a.shape[0] != n for a in arrays) or arrays[2].ndim != 2:
            raise ValueError("EventLog: t, kind_code, z (2-d), from_mode and to_mode need one row per event")
        for name, a in zip(self.__slots__, arrays):
            a.setflags(write=False)
            object.__setattr__(self, name, a)

    def __setattr__(self, name: str, value: Any) -> None:
        raise AttributeError("EventLog is read-only")

    def __reduce__(self) -> tuple[Any, tuple[Any, ...]]:
        return (EventLog, (self.t, self.kind_code, self.z, self.from_mode, self.to_mode))

    def __len__(self) -> int:
        return int(self.t.shape[0])

    def _event(self, i: int) -> Event:
        return Event(float(self.t[i]), _EVENT_KIND_BY_CODE[int(self.kind_code[i])], self.z[i].copy(),
                     int(self.from_mode[i]), int(self.to_mode[i]))

    def __getitem__(self, i: Any) -> Any:
        if isinstance(i, slice):
            return [self._event(j) for j in range(*i.indices(len(self)))]
        j = operator.index(i)
        n = len(self)
        if j < 0:
            j += n
        if not 0 <= j < n:
            raise IndexError(f"event index {i} out of range for {n} events")
        return self._event(j)

    def __iter__(self) -> Iterator[Event]:
        kinds = _EVENT_KIND_BY_CODE
        for t, k, z, a, b in zip(self.t.tolist(), self.kind_code.tolist(), self.z,
                                 self.from_mode.tolist(), self.to_mode.tolist()):
            yield Event(t, kinds[k], z.copy(), a, b)

    def __eq__(self, other: object) -> bool:
        if isinstance(other, EventLog):
            return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in self.__slots__)
        if isinstance(other, Sequence) and not isinstance(other, (str, bytes)):
            if len(other) != len(self):
                return False
            return all(_same_event(a, b) for a, b in zip(self, other))
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"EventLog({len(self)} events: {', '.join(f'{k}={v}' for k, v in self.counts().items() if v)})"

    def counts(self) -> dict[str, int]:
        """Number of events of every kind (all kinds, zeros included)."""
        n = np.bincount(self.kind_code, minlength=len(EVENT_NAMES))
        return {k: int(n[i]) for i, k in enumerate(EVENT_NAMES)}

    def mask(self, *kinds: str) -> np.ndarray:
        """Boolean row mask of the events of the given kinds (all events if none given)."""
        if not kinds:
            return np.ones(len(self), dtype=bool)
        codes = [i for i, k in enumerate(EVENT_NAMES) if k in kinds]
        return np.isin(self.kind_code, codes)

    def kinds(self) -> tuple[str, ...]:
        """The kind of every event, as plain strings (the event signature of a run)."""
        return tuple(EVENT_NAMES[k] for k in self.kind_code.tolist())


def _same_event(a: Any, b: Any) -> bool:
    return (isinstance(b, Event) and a.t == b.t and a.kind == b.kind and a.from_mode == b.from_mode
            and a.to_mode == b.to_mode and np.array_equal(a.z, b.z))


#: bytes per number in a trajectory CSV (an upper bound of "%.12g," with sign and exponent)
_CSV_BYTES_PER_NUMBER = 20


@dataclass(frozen=True, eq=False)
class Trajectory:
    t: np.ndarray                 # (K,)
    z: np.ndarray                 # (K, nz)
    modes: np.ndarray             # (K,) int mode codes (10*friction mode + comp mode)
    events: Sequence[Event]      # an EventLog from the simulator, a list elsewhere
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

    def check_output_size(self, path: Any) -> None:
        """Refuse (:class:`~workbench.errors.InputError`) a trajectory file ``path`` (.csv or
        .npz) whose estimated size is above :data:`workbench.io.MAX_OUTPUT_BYTES`, before
        anything is written.

        Examples
        --------
        >>> import numpy as np
        >>> tr = Trajectory(np.zeros(3), np.zeros((3, 2)), np.zeros(3, int), [], np.zeros(2), 0,
        ...                 SimStatus.COMPLETED, "exact", {}, None, 0.0)
        >>> tr.check_output_size("t.csv")   # three rows: far below the limit
        """
        from workbench.errors import InputError
        from workbench.io import MAX_OUTPUT_BYTES

        n_rows, n_cols = len(self.t), 2 + self.z.shape[1]
        est = n_rows * n_cols * (_CSV_BYTES_PER_NUMBER if str(path).lower().endswith(".csv") else 8)
        if est > MAX_OUTPUT_BYTES:
            raise InputError(f"-o {path}: the trajectory has {n_rows} points (~{est / 2**20:.0f} MB), above the "
                             f"output-size limit of {MAX_OUTPUT_BYTES // 2**20} MB; use a shorter --t-end")

    def save(self, path: Any, state_names: Sequence[str], *, note: str | None = None) -> None:
        """Write the trajectory to ``path``: ``.npz`` (arrays ``t`` [s], ``z``, ``modes`` and
        ``state_names``), or CSV otherwise (a header ``t,<state names>,mode`` and one row per
        stored point, 12 significant digits, streamed). ``path`` is written directly: to replace
        a file atomically, call it from an :class:`~workbench.io.OutputSet` (as the CLI does).
        ``note`` (one line, e.g. ``"incomplete: ..."`` for a run cut short): the ``.npz`` gets it
        as the string array ``note``, the CSV as a first line ``# <note>`` (skipped as a comment
        by ``numpy.loadtxt``, ``pandas.read_csv(comment="#")``); without it the file is as above.

        Examples
        --------
        >>> import numpy as np, tempfile, os
        >>> tr = Trajectory(np.array([0.0, 1.0]), np.zeros((2, 2)), np.zeros(2, int), [], np.zeros(2), 0,
        ...                 SimStatus.COMPLETED, "exact", {}, None, 0.0)
        >>> path = os.path.join(tempfile.mkdtemp(), "t.csv")
        >>> tr.save(path, ("x", "v"))
        >>> open(path).readline()
        't,x,v,mode\\n'
        """
        note = None if note is None else " ".join(str(note).split())
        if str(path).lower().endswith(".npz"):
            extra = {} if note is None else {"note": np.array(note)}
            with open(path, "wb") as fh:
                np.savez(fh, t=self.t, z=self.z, modes=self.modes, state_names=np.array(list(state_names)), **extra)
            return
        with open(path, "w", encoding="utf-8") as fh:  # streamed: no copy of the whole text in memory
            if note is not None:
                fh.write(f"# {note}\n")
            fh.write("t," + ",".join(str(n).replace(",", ";") for n in state_names) + ",mode\n")
            for t, z, m in zip(self.t, self.z, self.modes):
                fh.write(f"{t:.12g}," + ",".join(f"{x:.12g}" for x in z) + f",{int(m)}\n")

    @property
    def completed(self) -> bool:
        return self.status == SimStatus.COMPLETED

    def event_counts(self) -> dict[str, int]:
        """Number of events of every kind (all kinds listed, zeros included)."""
        if isinstance(self.events, EventLog):
            return self.events.counts()
        out = {k: 0 for k in EVENT_KINDS}
        for e in self.events:
            out[e.kind] = out.get(e.kind, 0) + 1
        return out

    def events_of(self, *kinds: str) -> list[Event]:
        """The events of the given kinds, in time order."""
        if isinstance(self.events, EventLog):
            return [self.events[int(i)] for i in np.flatnonzero(self.events.mask(*kinds))]
        return [e for e in self.events if e.kind in kinds]

    def event_times(self, *kinds: str) -> np.ndarray:
        """Times of the events of the given kinds (all events if none given) [s]."""
        if isinstance(self.events, EventLog):
            return self.events.t[self.events.mask(*kinds)].copy()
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
