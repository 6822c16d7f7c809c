"""A verdict horizon that follows the loop's convergence rate (beyond the thesis).

A certified design may converge slowly: the two-mass drive's observer cannot decay faster than
its fixed antiresonance zeros allow (:func:`workbench.synthesis.kyp.decay_bound`), so a trajectory
that will reach rest is still moving at the scenario's ``t_end``. Judging it "not at rest" there
would report a converging loop as failing. :func:`extend_until_rest` re-simulates such a
trajectory over a longer horizon — first the time the loop's decay rate needs to bring the
remaining motion below the rest tolerance, then doubling — up to ``cap_factor`` × ``t_end``
(the limit-cycle search's cap, :data:`HORIZON_CAP_FACTOR`, shared with the limit-cycle search), and
says which horizon it needed. It never extends a trajectory that stopped early, that keeps
oscillating, or that is already stationary (a loop stalled with a steady-state error fails at
``t_end`` as before, and keeps failing).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

__all__ = ["HorizonExtension", "extend_until_rest", "HORIZON_CAP_FACTOR"]

#: the longest horizon a trajectory is followed to, as a multiple of the scenario's ``t_end``: the
#: verdict's extension here and the limit-cycle search's adaptive horizon
#: (:mod:`workbench.verify.orbits.search`) share it
HORIZON_CAP_FACTOR = 8.0


@dataclass(frozen=True)
class HorizonExtension:
    """Outcome of :func:`extend_until_rest`.

    Attributes
    ----------
    trajectory : Any
        The trajectory judged last (the original one when nothing was extended).
    judged : Any
        What ``judge`` returned for it.
    horizon : float
        Its horizon [s].
    initial_horizon, cap : float
        The scenario's horizon and the cap [s].
    horizons_tried : tuple of float
        Every longer horizon simulated [s], in order.
    extended : bool
        Whether a longer horizon was simulated.
    """

    trajectory: Any
    judged: Any
    horizon: float
    initial_horizon: float
    cap: float
    horizons_tried: tuple[float, ...] = ()

    @property
    def extended(self) -> bool:
        return bool(self.horizons_tried)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: ``from_s``, ``to_s``, ``cap_s``, ``tried_s``, ``rule``."""
        return {"from_s": float(self.initial_horizon), "to_s": float(self.horizon), "cap_s": float(self.cap),
                "tried_s": [float(h) for h in self.horizons_tried],
                "rule": "a completed, non-oscillating trajectory still moving at t_end is re-simulated over "
                        "t_end + ln(motion/tol)/rate (rate: the loop's slowest linear decay), then doubling, "
                        f"up to {self.cap / self.initial_horizon:g} × t_end"}


def extend_until_rest(simulate: Callable[[float], Any], judge: Callable[[Any], tuple[bool, bool, Any]],
                      first: Any, horizon: float, *, rate: float | None = None, motion: float | None = None,
                      tol: float = 1e-6, cap_factor: float | None = None) -> HorizonExtension:
    """Re-simulate a still-converging trajectory over a longer horizon until it is judged at rest.

    Parameters
    ----------
    simulate : callable
        ``simulate(T)`` → the trajectory from the same initial state over horizon T [s].
    judge : callable
        ``judge(traj)`` → ``(passed, still_moving, verdict)``: ``still_moving`` is true only for a
        completed, non-oscillating trajectory that is not yet stationary (the one case a longer
        horizon can decide).
    first : Any
        The trajectory over ``horizon``.
    horizon : float
        The scenario's horizon t_end [s].
    rate : float, optional
        The loop's convergence rate [1/s] (e.g. its slowest linear decay); sets the first longer
        horizon ``t_end + ln(motion/tol)/rate`` (at least 2 t_end). Without it: 2 t_end.
    motion : float, optional
        Size of the remaining motion at t_end (state units; e.g. the stationarity of the rest check).
    tol : float
        The rest tolerance (state units).
    cap_factor : float, optional
        The longest horizon, × t_end (default: the limit-cycle search's
        :data:`HORIZON_CAP_FACTOR`).

    Returns
    -------
    HorizonExtension

    Examples
    --------
    >>> import math
    >>> sim = lambda T: T                               # a "trajectory" that is its own horizon
    >>> judge = lambda T: (math.exp(-0.5 * T) < 1e-6, math.exp(-0.5 * T) >= 1e-6, None)
    >>> ext = extend_until_rest(sim, judge, 10.0, 10.0, rate=0.5, motion=math.exp(-5.0))
    >>> ext.extended, round(ext.horizon, 2), ext.horizon <= 80.0
    (True, 31.16, True)
    """
    if cap_factor is None:
        cap_factor = HORIZON_CAP_FACTOR
    T0 = float(horizon)
    cap = float(cap_factor) * T0
    passed, moving, verdict = judge(first)
    if passed or not moving:
        return HorizonExtension(first, verdict, T0, T0, cap)
    if rate is not None and rate > 0 and motion is not None and motion > tol:
        T = T0 + 1.2 * math.log(motion / tol) / float(rate)
        T = max(T, 2.0 * T0)
    else:
        T = 2.0 * T0
    T = min(T, cap)
    tried: list[float] = []
    traj = first
    while True:
        traj = simulate(T)
        tried.append(T)
        passed, moving, verdict = judge(traj)
        if passed or not moving or T >= cap * (1 - 1e-12):
            return HorizonExtension(traj, verdict, T, T0, cap, tuple(tried))
        T = min(2.0 * T, cap)
