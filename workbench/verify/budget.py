"""One wall-time budget for a whole run: every simulation, search and continuation
started inside :func:`wall_time_budget` stops when it is used up and reports ``wall_time``.

The budget is a deadline on ``time.perf_counter`` held in a ``contextvars.ContextVar``
(the standard-library mechanism for per-run settings such as ``decimal`` contexts), so it
needs no argument threaded through every layer and is private to a thread or task. Without an
enclosing :func:`wall_time_budget` there is no deadline (:func:`remaining` is ``inf``) and every
function keeps its own ``max_wall_s``.

The compiled simulator cannot read a clock, so :func:`workbench.verify.simulation.simulator.simulate`
bounds the steps of each compiled chunk by the measured cost of a step and the time left
(:func:`chunk_steps`): a chunk never runs much past the deadline, and the check costs one
clock read per chunk.

Hand-written: a deadline context is a few lines; no library offers one for plain functions.
"""
from __future__ import annotations

import contextlib
import contextvars
import math
import time
from collections.abc import Iterator

__all__ = ["wall_time_budget", "remaining", "expired", "budget_s", "elapsed", "chunk_steps", "used_up", "used_up_before"]

#: share of a budget given to the interruptible work (simulations, searches, continuations);
#: the rest is for what follows it (analysing the trajectories, the report, the files)
WORK_FRACTION = 0.9

_DEADLINE: contextvars.ContextVar[tuple[float, float, float] | None] = contextvars.ContextVar("workbench_deadline",
                                                                                      default=None)


@contextlib.contextmanager
def wall_time_budget(seconds: float | None) -> Iterator[None]:
    """Run the block within ``seconds`` of wall time (``None``: no budget): simulations,
    searches and continuations stop at ``WORK_FRACTION`` of it, leaving the rest for the
    analysis and the report. A nested budget cannot extend an enclosing one."""
    if seconds is None:
        yield
        return
    seconds = float(seconds)
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"wall-time budget: expected a finite number of seconds > 0, got {seconds!r}")
    now = time.perf_counter()
    outer = _DEADLINE.get()
    work = WORK_FRACTION * seconds
    deadline = now + work if outer is None else min(outer[0], now + work)
    token = _DEADLINE.set((deadline, seconds, now) if outer is None else (deadline, outer[1], outer[2]))
    try:
        yield
    finally:
        _DEADLINE.reset(token)


def remaining() -> float:
    """Seconds left in the current budget (``inf`` without one, never negative)."""
    d = _DEADLINE.get()
    return math.inf if d is None else max(0.0, d[0] - time.perf_counter())


def expired() -> bool:
    """Whether the current budget is used up."""
    return remaining() <= 0.0


def budget_s() -> float | None:
    """The budget of the outermost :func:`wall_time_budget` in seconds (``None`` without one)."""
    d = _DEADLINE.get()
    return None if d is None else d[1]


def elapsed() -> float | None:
    """Seconds since the outermost :func:`wall_time_budget` started (``None`` without one)."""
    d = _DEADLINE.get()
    return None if d is None else time.perf_counter() - d[2]


def chunk_steps(left_s: float, seconds_per_step: float, cap: int, floor: int = 256) -> int:
    """Steps of the next compiled chunk: at most ``cap``, and about half of what fits in the time
    left at the measured cost per step (at least ``floor``, so the overhead of resuming stays
    negligible)."""
    if not math.isfinite(left_s) or seconds_per_step <= 0.0 or not math.isfinite(seconds_per_step):
        return cap
    return int(max(floor, min(cap, 0.5 * left_s / seconds_per_step)))


def used_up() -> str:
    """The start of every "cut by the budget" reason: ``"wall_time: the run's budget (B s) used up "``
    (the caller adds where: "before the searches at ...").

    Examples
    --------
    >>> with wall_time_budget(2.0):
    ...     used_up() + "before the search"
    "wall_time: the run's budget (2 s) used up before the search"
    """
    b = budget_s()
    return f"wall_time: the run's budget ({b:g} s) used up " if b is not None else "wall_time: the time limit used up "


def used_up_before(what: str, name: str, values: list[float]) -> str:
    """The reason of work the budget left undone at parameter values: ``used_up() + "before
    WHAT at NAME = v1, v2, ..."``."""
    return used_up() + f"before {what} at {name} = {', '.join(f'{float(q):.6g}' for q in values)}"
