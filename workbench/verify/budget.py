"""One wall-time budget for a whole run: every simulation, search and continuation
started inside :func:`wall_time_budget` stops when it is used up and reports ``wall_time``.

The budget is the run's deadline (:mod:`workbench.deadline`, the one home of the deadline that
the synthesis's time limit reads too), set at ``WORK_FRACTION`` of the budget; without an
enclosing :func:`wall_time_budget` there is no deadline (:func:`remaining` is ``inf``) and every
function keeps its own ``max_wall_s``.

The compiled simulator cannot read a clock, so :func:`workbench.verify.simulation.simulator.simulate`
bounds the steps of each compiled chunk by the measured cost of a step and the time left
(:func:`chunk_steps`): a chunk never runs much past the deadline, and the check costs one
clock read per chunk.

The budget counts what cannot be interrupted as well: the command line starts its budget when
the process started (:func:`process_started`), so the imports and the loading or compiling of
the simulator are inside it, and the uninterruptible phases end with :func:`check_phase`, which
stops the run with :class:`workbench.errors.BudgetExhausted` (naming the phase) when nothing is
left for the work that follows.
"""
from __future__ import annotations

import contextlib
import math
import os
import sys
import time
from collections.abc import Iterator

from workbench import deadline as _deadline

__all__ = ["wall_time_budget", "process_started", "check_phase", "info", "remaining", "expired", "budget_s", "elapsed", "chunk_steps", "used_up", "used_up_before"]

#: share of a budget given to the interruptible work (simulations, searches, continuations);
#: the rest is for what follows it (analysing the trajectories, the report, the files)
WORK_FRACTION = 0.9


@contextlib.contextmanager
def wall_time_budget(seconds: float | None, *, started: float | None = None) -> Iterator[None]:
    """Run the block within ``seconds`` of wall time (``None``: no budget): simulations,
    searches and continuations stop at ``WORK_FRACTION`` of it, leaving the rest for the
    analysis and the report. A nested budget cannot extend an enclosing one. ``started``: the
    ``time.perf_counter()`` reading the budget counts from (default: now; the command line
    passes :func:`process_started`)."""
    if seconds is None:
        yield
        return
    seconds = float(seconds)
    if not (seconds > 0 and math.isfinite(seconds)):
        raise ValueError(f"wall-time budget: expected a finite number of seconds > 0, got {seconds!r}")
    with _deadline.until(seconds, started=started, share=WORK_FRACTION, budget=True):
        yield


def remaining() -> float:
    """Seconds left in the current budget (``inf`` without one, never negative)."""
    return _deadline.time_left()


def expired() -> bool:
    """Whether the current budget is used up."""
    return _deadline.expired()


def budget_s() -> float | None:
    """The budget of the outermost :func:`wall_time_budget` in seconds (``None`` without one)."""
    d = _deadline.current()
    return None if d is None else d.budget_s


def elapsed() -> float | None:
    """Seconds since the outermost :func:`wall_time_budget` started (``None`` without one)."""
    d = _deadline.current()
    return None if d is None or d.budget_s is None else time.perf_counter() - d.started


def process_started() -> float:
    """The ``time.perf_counter()`` reading at which this process started (the interpreter's
    start-up and imports included), read from Linux's ``/proc/self/stat`` (start time in clock
    ticks since boot) and ``/proc/uptime``; now where they are missing.

    Examples
    --------
    >>> 0.0 <= time.perf_counter() - process_started() < 86400.0
    True
    """
    now = time.perf_counter()
    try:
        with open("/proc/self/stat", encoding="ascii") as fh:
            ticks = int(fh.read().rsplit(")", 1)[1].split()[19])   # field 22, after "pid (comm)"
        with open("/proc/uptime", encoding="ascii") as fh:
            uptime = float(fh.read().split()[0])
        age = uptime - ticks / os.sysconf("SC_CLK_TCK")
    except (OSError, ValueError, IndexError, AttributeError):
        return now
    return now - age if 0.0 <= age < 86400.0 else now


def info() -> dict[str, float | str] | None:
    """The budget as the JSON outputs report it: ``{budget_s, elapsed_s, start_up_s, status}``
    (seconds; ``start_up_s`` is the part of ``elapsed_s`` before the budgeted block started: the
    process's start, imports, loading or compiling the simulator; ``status`` ``wall_time`` when
    the budget is used up, else ``ok``), ``None`` without a budget."""
    d = _deadline.current()
    if d is None or d.budget_s is None:
        return None
    return {"budget_s": d.budget_s, "elapsed_s": round(elapsed() or 0.0, 3), "start_up_s": round(d.start_up_s, 3),
            "status": "wall_time" if expired() else "ok"}


def _compile_seconds() -> float:
    """Seconds this process spent compiling the simulator's kernels (0 before the simulator's
    kernels were imported)."""
    kernels = sys.modules.get("workbench.verify.simulation._kernels")
    return float(getattr(kernels, "compile_seconds", lambda: 0.0)())


def check_phase(phase: str, before: str, *, cut: bool = False) -> None:
    """End an uninterruptible ``phase`` (``"start-up"``, ``"synthesis"``): when the budget left
    nothing for what comes next (``before``, e.g. ``"the verification"``), raise
    :class:`workbench.errors.BudgetExhausted` naming the phase, the seconds used and the seconds
    spent compiling the simulator; otherwise do nothing (also without a budget). ``cut``: the
    phase was stopped at the budget's deadline (the synthesis's solves at their time limit):
    raise whatever the clock says.

    Examples
    --------
    >>> check_phase("start-up", "the synthesis")          # no budget: nothing to check
    """
    if budget_s() is None or not (cut or expired()):
        return
    from workbench.errors import BudgetExhausted

    compiled = _compile_seconds()
    detail = f", {compiled:.1f} s of it compiling the simulator (once, cached for later runs)" if compiled >= 0.05 else ""
    raise BudgetExhausted(used_up() + f"by the {phase} after {elapsed():.2f} s{detail}, before {before}: "
                          f"nothing was {'verified' if 'verif' in before else 'done'}",
                          phase=phase, wall_time=info())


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
