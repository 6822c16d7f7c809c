"""A time limit for the synthesis (the LMI/KYP programs of S5 and the work around them).

Inside :func:`solver_time_limit` every solve of the synthesis passes the seconds left to the solver (Clarabel's ``time_limit``,
SCS's ``time_limit_secs``, through cvxpy's solver options) and ends with :func:`after_solve`,
which raises :class:`workbench.errors.SolverTimeLimit` when the solver stopped at the limit or the
time is up. The work between the solves that grows with the problem (the plant builds and
checks at the 2^q vertices of a robust box) calls :func:`check_time` at every step, so that it
stops at the limit too. Without a deadline nothing changes: no option is passed and the results
are those of an unlimited solve.

The limit is the run's deadline (:mod:`workbench.deadline`), the one the wall-time budget of
:mod:`workbench.verify.budget` sets as well, marked as binding the synthesis: the main job
(:func:`workbench.pipeline.synthesize_and_verify`) runs its synthesis inside
``solver_time_limit(remaining budget)``, while the certificate checks of a verification under a
budget alone run to their end. The synthesis does not import the verification layer; both use
the deadline of the layer below.
"""
from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator
from typing import Any

from workbench import deadline as _deadline
from workbench.errors import SolverTimeLimit

__all__ = ["solver_time_limit", "solver_options", "after_solve", "time_left", "check_time"]

#: seconds below which a solve is not started (the solver could not finish any program)
_MIN_SOLVE_S = 1e-3


@contextlib.contextmanager
def solver_time_limit(seconds: float | None) -> Iterator[None]:
    """Run the block's solves within ``seconds`` of wall time from now (``None`` or ``inf``: no
    limit). A nested limit cannot extend an enclosing one.

    Examples
    --------
    >>> with solver_time_limit(30.0):
    ...     0.0 < time_left() <= 30.0
    True
    >>> time_left()
    inf
    """
    if seconds is None or not math.isfinite(float(seconds)):
        yield
        return
    with _deadline.until(max(0.0, float(seconds)), synthesis=True):
        yield


def _limit() -> _deadline.Deadline | None:
    """The deadline in force when it binds the synthesis, else ``None``."""
    d = _deadline.current()
    return d if d is not None and d.synthesis else None


def time_left() -> float:
    """Seconds left for the solves (``inf`` without a limit, never negative)."""
    return _deadline.time_left() if _limit() is not None else math.inf


def solver_options(solver: Any) -> dict[str, float]:
    """The cvxpy solver options that bound the next solve by the time left: ``{"time_limit": s}``
    for Clarabel, ``{"time_limit_secs": s}`` for SCS, ``{}`` without a limit. Raises
    :class:`SolverTimeLimit` when no time is left to start a solve.

    Examples
    --------
    >>> solver_options("CLARABEL")
    {}
    """
    left = time_left()
    if not math.isfinite(left):
        return {}
    if left < _MIN_SOLVE_S:
        raise SolverTimeLimit("the synthesis's time limit was used up before its next LMI solve")
    return {"time_limit_secs": left} if str(solver).upper() == "SCS" else {"time_limit": left}


def after_solve(status: str | None) -> None:
    """End a solve: raise :class:`SolverTimeLimit` when a limit is set and the solver stopped at
    it (cvxpy status ``user_limit``) or the time is up (the outcome of a cut solve is no answer:
    neither feasible nor infeasible). Without a limit: nothing.

    Examples
    --------
    >>> after_solve("optimal")
    """
    if _limit() is None:
        return
    if str(status) == "user_limit" or time_left() <= 0.0:
        raise SolverTimeLimit(f"the synthesis's time limit was used up during an LMI solve (solver status "
                              f"{status})")


def check_time(doing: str, done: int | None = None, of: int | None = None) -> None:
    """Between two steps of the synthesis that are not solves (a vertex's plant build or check):
    raise :class:`SolverTimeLimit` when a limit is set and used up (``doing``: what was under way,
    ``done`` of ``of`` steps finished, for the message). Without a limit: nothing (one
    context-variable read).

    Examples
    --------
    >>> check_time("building the robust box's vertices", 3, 8)
    >>> with solver_time_limit(0.0):
    ...     check_time("building the robust box's vertices", 3, 8)
    Traceback (most recent call last):
    ...
    workbench.errors.SolverTimeLimit: the synthesis's time limit was used up while building the robust box's vertices (3 of 8 done)
    """
    if _limit() is not None and _deadline.expired():
        count = f" ({done} of {of} done)" if done is not None and of is not None else ""
        raise SolverTimeLimit(f"the synthesis's time limit was used up while {doing}{count}")
