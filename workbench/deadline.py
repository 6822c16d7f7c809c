"""The run's deadline: one wall-clock time by which the work of a block must stop.

Both limits of the package are this one deadline: the wall-time budget of a command
(:func:`workbench.verify.budget.wall_time_budget`: simulations, searches and continuations stop
at a share of it) and the time limit of a synthesis
(:func:`workbench.synthesis.time_limit.solver_time_limit`: the LMI solves get the seconds left,
the vertex loops of a robust design look at the clock; the main job runs its synthesis inside a
time limit of the budget's time left). The synthesis and the verification sit side by side and
never import each other; both set and read the deadline here.

The deadline is a reading of ``time.perf_counter`` held in a ``contextvars.ContextVar`` (the
standard-library mechanism for per-run settings such as ``decimal`` contexts): it needs no
argument threaded through every layer and is private to a thread or task. Without an enclosing
:func:`until` there is none (:func:`time_left` is ``inf``).

Hand-written: a deadline context is a few lines; no library offers one for plain functions.
"""
from __future__ import annotations

import contextlib
import contextvars
import dataclasses
import math
import time
from collections.abc import Iterator

__all__ = ["Deadline", "until", "current", "time_left", "expired"]


@dataclasses.dataclass(frozen=True)
class Deadline:
    """The deadline in force.

    Attributes
    ----------
    at : float
        ``time.perf_counter()`` reading at which the work must stop [s].
    budget_s : float or None
        The whole wall-time budget of the outermost budget [s] (``None``: a bare time limit, no
        budget).
    started : float
        ``time.perf_counter()`` reading from which the budget counts [s] (for a command line:
        the process's start).
    start_up_s : float
        Seconds between ``started`` and the entry of the outermost block (the start-up).
    synthesis : bool
        Whether the synthesis stops at it too (set by the synthesis's time limit; a budget alone
        bounds the verification's work, in which a certificate's LMI is a check that runs to its
        end).
    """

    at: float
    budget_s: float | None
    started: float
    start_up_s: float
    synthesis: bool = False


_CURRENT: contextvars.ContextVar[Deadline | None] = contextvars.ContextVar("workbench_deadline", default=None)


@contextlib.contextmanager
def until(seconds: float, *, started: float | None = None, share: float = 1.0,
          budget: bool = False, synthesis: bool = False) -> Iterator[Deadline]:
    """Run the block with a deadline ``share·seconds`` after ``started`` (a
    ``time.perf_counter()`` reading, default now). A nested deadline never extends an enclosing
    one: the earlier of the two holds. ``budget``: the block is a wall-time budget of
    ``seconds`` (its figures are those :class:`Deadline` keeps; an enclosing budget's figures
    stay in force). ``synthesis``: the synthesis stops at this deadline too (inherited by the
    blocks inside).

    Examples
    --------
    >>> with until(30.0) as d:
    ...     0.0 < time_left() <= 30.0 and d.budget_s is None
    True
    >>> with until(30.0, budget=True, share=0.5), until(100.0):
    ...     time_left() <= 15.0 and current().budget_s == 30.0
    True
    >>> time_left()
    inf
    """
    now = time.perf_counter()
    start = now if started is None else min(float(started), now)
    at = start + share * max(0.0, float(seconds))
    outer = _CURRENT.get()
    if outer is not None and (outer.budget_s is not None or not budget):
        new = dataclasses.replace(outer, at=min(outer.at, at), synthesis=outer.synthesis or synthesis)
    else:
        new = Deadline(at if outer is None else min(outer.at, at), float(seconds) if budget else None, start,
                       now - start, synthesis or (outer is not None and outer.synthesis))
    token = _CURRENT.set(new)
    try:
        yield new
    finally:
        _CURRENT.reset(token)


def current() -> Deadline | None:
    """The deadline in force (``None`` without one)."""
    return _CURRENT.get()


def time_left() -> float:
    """Seconds left until the deadline (``inf`` without one, never negative)."""
    d = _CURRENT.get()
    return math.inf if d is None else max(0.0, d.at - time.perf_counter())


def expired() -> bool:
    """Whether a deadline is in force and has passed (one context-variable read and one clock
    read: cheap enough for every step of a loop)."""
    d = _CURRENT.get()
    return d is not None and time.perf_counter() >= d.at
