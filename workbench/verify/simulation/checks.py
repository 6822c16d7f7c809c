"""Cheap verdicts on simulated trajectories: convergence to rest and sustained oscillation.

* :func:`converged_to_rest` — is the final state stationary, inside the equilibrium set, and is
  the final position error within the set's bound (SPEC §5 "Equilibrium sets", [3.5], [4.12],
  [5.17], [7.12])?
* :func:`detect_oscillation` — a recurrence (Poincaré-section) detector: repeated crossings of a
  section (default: the contact velocity v = 0, crossed in one direction) in the last part of
  the horizon with a non-decaying amplitude flag sustained oscillation. It is the cheap first
  pass before the shooting method of SPEC §5 ([2.14]–[2.22]).

Both accept anything with ``.t`` (shape (n,)) and ``.z`` (shape (n, nz), or (nz, n)), e.g. the
``Trajectory`` of :mod:`workbench.verify.simulation.simulator`; ``.final_state`` is used when present.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

__all__ = ["RestCheck", "OscillationResult", "trajectory_arrays", "converged_to_rest",
           "detect_oscillation"]


def trajectory_arrays(traj: Any) -> tuple[np.ndarray, np.ndarray]:
    """Return ``(t, z)`` with t shape (n,) and z shape (n, nz) from a trajectory-like object.

    ``z`` given as (nz, n) is transposed; a 1-D ``z`` becomes (n, 1).
    """
    t = np.asarray(traj.t, dtype=float).reshape(-1)
    z = np.asarray(traj.z, dtype=float)
    if z.ndim == 1:
        z = z.reshape(-1, 1)
    if z.shape[0] != len(t) and z.shape[1] == len(t):
        z = z.T
    if z.shape[0] != len(t):
        raise ValueError(f"trajectory z of shape {z.shape} does not match t of length {len(t)}")
    return t, z


def _window_mask(t: np.ndarray, tail: float) -> np.ndarray:
    t0, t1 = t[0], t[-1]
    start = t1 - tail * (t1 - t0)
    m = t >= start
    if m.sum() < 2:
        m = np.zeros(len(t), bool)
        m[-2:] = True
    return m


# --------------------------------------------------------------------------------------------
# Convergence to rest
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class RestCheck:
    """Result of :func:`converged_to_rest`.

    Attributes
    ----------
    converged : bool
        ``at_rest and in_set and within_bound``.
    at_rest : bool
        Final state stationary over the final window (and |v| ≤ rest_tol if a velocity row
        is known).
    in_set : bool
        Distance of the final state to the equilibrium set ≤ tol.
    within_bound : bool
        |final position error| ≤ bound + tol.
    final_state : numpy.ndarray
    position_error : float
        Final controlled position minus set-point [rad or m].
    bound : float
        Steady-state error bound of the set [rad or m] (nan without a set).
    distance_to_set : float
        Euclidean distance of the final state to the set (state units; nan without a set).
    stationarity : float
        max ‖z(t) − z_final‖∞ over the final window (state units).
    contact_velocity : float or None
        v = c·z_final [rad/s] if a velocity row is known.
    window : tuple of float
        (t_start, t_end) of the final window [s].
    tol, rest_tol : float
        Tolerances used.
    status : str
        The trajectory's ``status`` if it has one.
    """

    converged: bool
    at_rest: bool
    in_set: bool
    within_bound: bool
    final_state: np.ndarray
    position_error: float
    bound: float
    distance_to_set: float
    stationarity: float
    contact_velocity: float | None
    window: tuple[float, float]
    tol: float
    rest_tol: float
    status: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "converged": self.converged, "at_rest": self.at_rest, "in_set": self.in_set,
            "within_bound": self.within_bound, "final_state": self.final_state.tolist(),
            "position_error": self.position_error, "bound": self.bound,
            "distance_to_set": self.distance_to_set, "stationarity": self.stationarity,
            "contact_velocity": self.contact_velocity, "window": list(self.window),
            "tol": self.tol, "rest_tol": self.rest_tol, "status": self.status,
        }


def converged_to_rest(traj: Any, eq_set: Any | None = None, tol: float = 1e-6, *,
                      rest_tol: float | None = None, window: float = 0.05,
                      velocity_row: Sequence[float] | None = None,
                      position_index: int | None = None,
                      setpoint: float | None = None) -> RestCheck:
    """Check that a trajectory ended at rest inside its equilibrium set.

    Parameters
    ----------
    traj : trajectory-like
        Has ``t`` and ``z`` (and optionally ``final_state``, ``status``).
    eq_set : EquilibriumSet, optional
        The loop's set (``distance``, ``bound``, ``position_index``, ``setpoint``,
        ``velocity_row``); without it only the rest test is made.
    tol : float
        Distance-to-set and bound tolerance (state units, rad).
    rest_tol : float, optional
        Stationarity tolerance (default ``tol``).
    window : float
        Fraction of the horizon at the end over which stationarity is checked.
    velocity_row : sequence of float, optional
        Row c with v = c·z (default ``eq_set.velocity_row``).
    position_index : int, optional
        Controlled position (default ``eq_set.position_index`` or 0).
    setpoint : float, optional
        Default ``eq_set.setpoint`` or 0.

    Returns
    -------
    RestCheck
    """
    t, z = trajectory_arrays(traj)
    fs = getattr(traj, "final_state", None)
    final = np.asarray(fs, dtype=float).reshape(-1) if fs is not None else z[-1].copy()
    rtol = tol if rest_tol is None else rest_tol
    m = _window_mask(t, window)
    stationarity = float(np.max(np.abs(z[m] - final[None, :]))) if m.any() else 0.0
    row = velocity_row
    if row is None and eq_set is not None:
        row = getattr(eq_set, "velocity_row", None)
    v = None if row is None else float(np.asarray(row, float).reshape(-1) @ final)
    at_rest = stationarity <= rtol and (v is None or abs(v) <= rtol)
    pos = position_index if position_index is not None else int(getattr(eq_set, "position_index", 0))
    sp = setpoint if setpoint is not None else float(getattr(eq_set, "setpoint", 0.0) or 0.0)
    err = float(final[pos] - sp)
    if eq_set is not None:
        dist = float(eq_set.distance(final))
        bound = float(eq_set.bound)
        in_set = dist <= tol
        within = abs(err) <= bound + tol
    else:
        dist, bound, in_set, within = math.nan, math.nan, True, True
    return RestCheck(
        converged=bool(at_rest and in_set and within), at_rest=bool(at_rest), in_set=bool(in_set),
        within_bound=bool(within), final_state=final, position_error=err, bound=bound,
        distance_to_set=dist, stationarity=stationarity, contact_velocity=v,
        window=(float(t[m][0]), float(t[-1])), tol=tol, rest_tol=rtol,
        status=str(getattr(traj, "status", "")),
    )


# --------------------------------------------------------------------------------------------
# Sustained oscillation: Poincaré-section recurrence
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class OscillationResult:
    """Result of :func:`detect_oscillation`.

    Attributes
    ----------
    oscillating : bool
        Sustained oscillation in the analysed window.
    period : float
        Median time between successive section crossings in the window [s] (nan if < 2).
    amplitude : float
        Half peak-to-peak of the section signal over the last full cycle (signal units).
    position_amplitude : float
        Half peak-to-peak of the controlled position over the last cycle (nan if not asked).
    n_crossings : int
        Crossings of the section (in ``direction``) inside the window.
    crossing_times : tuple of float
        Their times [s] (linear interpolation; leaving a v = 0 stretch counts at its end).
    cycle_amplitudes : tuple of float
        Amplitude of each full cycle between crossings.
    decay_ratio : float
        Last over first cycle amplitude in the window (1: sustained, < 1: decaying).
    period_spread : float
        (max − min)/median of the cycle periods (0 for a strictly periodic signal).
    recurrence : float
        ‖z(t_k+1) − z(t_k)‖ at the last two section crossings relative to the window's state
        range (≈ 0 for a periodic orbit: the Poincaré map has a fixed point).
    periodic : bool
        ``oscillating and recurrence ≤ recurrence_tol``.
    time_since_last_crossing : float
        t_end − last crossing [s].
    window : tuple of float
        (t_start, t_end) analysed [s].
    section : dict
        What was looked at: signal definition, level, direction, thresholds.
    reason : str
        Why the verdict was reached.
    """

    oscillating: bool
    period: float
    amplitude: float
    position_amplitude: float
    n_crossings: int
    crossing_times: tuple[float, ...]
    cycle_amplitudes: tuple[float, ...]
    decay_ratio: float
    period_spread: float
    recurrence: float
    periodic: bool
    time_since_last_crossing: float
    window: tuple[float, float]
    section: dict = field(default_factory=dict)
    reason: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary."""
        return {
            "oscillating": self.oscillating, "period": self.period, "amplitude": self.amplitude,
            "position_amplitude": self.position_amplitude, "n_crossings": self.n_crossings,
            "crossing_times": list(self.crossing_times),
            "cycle_amplitudes": list(self.cycle_amplitudes), "decay_ratio": self.decay_ratio,
            "period_spread": self.period_spread, "recurrence": self.recurrence,
            "periodic": self.periodic, "time_since_last_crossing": self.time_since_last_crossing,
            "window": list(self.window), "section": dict(self.section), "reason": self.reason,
        }


def _section_signal(traj: Any, z: np.ndarray, section: Any) -> tuple[np.ndarray, str]:
    if section is None:
        loop = getattr(traj, "loop", None)
        c = getattr(loop, "c", None) if loop is not None else None
        if c is not None:
            section = np.asarray(c, float)
        else:
            section = 1 if z.shape[1] > 1 else 0
    if isinstance(section, (int, np.integer)):
        return z[:, int(section)], f"z[{int(section)}]"
    row = np.asarray(section, dtype=float).reshape(-1)
    if row.shape[0] != z.shape[1]:
        raise ValueError(f"section row has length {row.shape[0]}, state has {z.shape[1]}")
    return z @ row, f"c·z with c = {row.tolist()}"


def _crossings(t: np.ndarray, s: np.ndarray, level: float, direction: int,
               band: float) -> tuple[np.ndarray, np.ndarray]:
    """Crossings of s = level in ``direction`` (+1 upward) with a Schmitt-trigger band.

    A crossing needs the signal to go from beyond −band to beyond +band (relative to ``level``,
    times ``direction``); samples inside the band — an exact stick stretch, or the rounding
    noise of the before/after pair stored at an event — do not count. Its time is the last
    sign change of the raw signal between the two band exits (linear interpolation; when the
    signal sits exactly at the level, the time it leaves it).

    Returns crossing times and, for each, the index of the first sample beyond +band.
    """
    x = direction * (s - level)
    sg = np.where(np.abs(x) <= band, 0, np.sign(x)).astype(int)
    nzi = np.nonzero(sg)[0]
    times, idx = [], []
    for j, k in zip(nzi[:-1], nzi[1:]):
        if sg[j] == -1 and sg[k] == 1:
            seg = x[j:k + 1]
            # last i in [j, k) with x[i] <= 0 < x[i+1]
            cand = np.nonzero((seg[:-1] <= 0.0) & (seg[1:] > 0.0))[0]
            i = j + int(cand[-1])
            xa, xb = x[i], x[i + 1]
            tc = t[i] + (t[i + 1] - t[i]) * (0.0 - xa) / (xb - xa) if xb != xa else t[i]
            times.append(tc)
            idx.append(k)
    return np.array(times), np.array(idx, dtype=int)


def _median(x: np.ndarray) -> float:
    """``np.median`` of a finite 1-D array, the same number: the middle of the sorted values, or
    the mean of the two middle ones (without the import of ``numpy.ma`` that ``np.median``
    makes for its NaN check).

    Examples
    --------
    >>> _median(np.array([3.0, 1.0, 2.0, 10.0]))
    2.5
    """
    s = np.sort(np.asarray(x, dtype=float))
    k = s.size // 2
    return float(s[k]) if s.size % 2 else float((s[k - 1] + s[k]) / 2.0)


def detect_oscillation(traj: Any, *, section: int | Sequence[float] | None = None,
                       level: float = 0.0, direction: int = +1, tail: float = 0.5,
                       min_crossings: int = 4, amp_tol: float = 1e-6, decay_tol: float = 0.05,
                       zero_tol: float | None = None, band_rel: float = 1e-3,
                       recent_factor: float = 1.5,
                       recurrence_tol: float = 1e-2,
                       position_index: int | None = None) -> OscillationResult:
    """Flag sustained oscillation by repeated one-directional crossings of a Poincaré section.

    The section is ``signal = level`` with ``signal`` the contact velocity by default
    (``traj.loop.c`` if the trajectory carries its loop, else ``z[:, 1]``). In the last
    ``tail`` fraction of the horizon the crossings in ``direction`` are located (linear
    interpolation; leaving a stretch spent exactly at the level — a stick phase — counts as one
    crossing). The trajectory is flagged as oscillating when all of

    * at least ``min_crossings`` crossings (``min_crossings − 1`` full cycles),
    * last-cycle amplitude (half peak-to-peak of the signal) ≥ ``amp_tol``,
    * decay ratio (last / first cycle amplitude) ≥ 1 − ``decay_tol``,
    * the last crossing is recent: t_end − t_last ≤ ``recent_factor``·period

    hold. A decaying transient fails the third test, a trajectory that stalls at rest fails the
    last (or the first). Periodicity is judged separately from the Poincaré return of the full
    state (``recurrence``).

    Parameters
    ----------
    traj : trajectory-like
        Has ``t`` [s] and ``z``.
    section : int or sequence of float, optional
        State index or row c of the section signal.
    level : float
        Section level (signal units; 0 for v = 0).
    direction : {+1, −1}
        Crossing direction counted.
    tail : float
        Fraction of the horizon analysed (the end).
    min_crossings : int
        Minimum number of crossings.
    amp_tol : float
        Minimum amplitude (signal units, e.g. rad/s).
    decay_tol : float
        Allowed relative amplitude decay over the window.
    zero_tol : float, optional
        Half-width of the Schmitt-trigger band around the level (signal units): a crossing
        must leave the band on both sides, so exact stick stretches (signal ≡ level) and
        rounding noise at stored events (v = ±1e-15 before/after a crossing) are not counted.
        Default ``band_rel`` × max |signal − level| over the last quarter of the window.
    band_rel : float
        Relative band used when ``zero_tol`` is None.
    recent_factor : float
        See above.
    recurrence_tol : float
        Threshold of ``recurrence`` for ``periodic``.
    position_index : int, optional
        Also report the amplitude of this state component.

    Returns
    -------
    OscillationResult
    """
    if direction not in (1, -1):
        raise ValueError("direction must be +1 or -1")
    t, z = trajectory_arrays(traj)
    sig, desc = _section_signal(traj, z, section)
    m = _window_mask(t, tail)
    tw, sw, zw = t[m], sig[m], z[m]
    info = {"signal": desc, "level": level, "direction": direction, "tail": tail,
            "min_crossings": min_crossings, "amp_tol": amp_tol, "decay_tol": decay_tol,
            "band_rel": band_rel, "recent_factor": recent_factor, "n_samples": int(m.sum())}
    win = (float(tw[0]), float(tw[-1]))
    if zero_tol is None:
        last = tw >= tw[-1] - 0.25 * (tw[-1] - tw[0])
        zero_tol = band_rel * float(np.max(np.abs(sw[last] - level))) if last.any() else 0.0
    info["zero_tol"] = zero_tol
    times, idx = _crossings(tw, sw, level, direction, zero_tol)
    nan = math.nan
    n = len(times)
    if n < 2:
        return OscillationResult(
            oscillating=False, period=nan, amplitude=float(np.ptp(sw) / 2) if len(sw) else nan,
            position_amplitude=nan, n_crossings=n, crossing_times=tuple(times.tolist()),
            cycle_amplitudes=(), decay_ratio=nan, period_spread=nan, recurrence=nan,
            periodic=False, time_since_last_crossing=(win[1] - times[-1]) if n else nan,
            window=win, section=info, reason=f"{n} section crossing(s) in the window")
    periods = np.diff(times)
    amps, pamps = [], []
    for a, b in zip(idx[:-1], idx[1:]):
        seg = sw[a - 1:b + 1] if a > 0 else sw[a:b + 1]
        amps.append(float(np.ptp(seg) / 2))
        if position_index is not None:
            pamps.append(float(np.ptp(zw[max(a - 1, 0):b + 1, position_index]) / 2))
    period = _median(periods)
    spread = float((periods.max() - periods.min()) / period) if period > 0 else nan
    decay = amps[-1] / amps[0] if amps[0] > 0 else nan
    since = float(win[1] - times[-1])
    # Poincaré return of the full state (linear interpolation at the crossings)
    zc = np.array([np.array([np.interp(tc, tw, zw[:, j]) for j in range(zw.shape[1])])
                   for tc in times[-2:]])
    rng = float(np.max(np.ptp(zw, axis=0))) or 1.0
    recurrence = float(np.linalg.norm(zc[1] - zc[0]) / rng)
    reasons = []
    if n < min_crossings:
        reasons.append(f"only {n} < {min_crossings} crossings")
    if amps[-1] < amp_tol:
        reasons.append(f"amplitude {amps[-1]:.3g} < amp_tol {amp_tol:g}")
    if not (decay >= 1.0 - decay_tol):
        reasons.append(f"amplitude decays (ratio {decay:.3g} < {1 - decay_tol:g})")
    if since > recent_factor * max(period, periods[-1]):
        reasons.append(f"no crossing for the last {since:.3g} s (> {recent_factor}·period): "
                       "motion stopped")
    osc = not reasons
    reason = ("sustained: %d crossings, period %.6g s, amplitude %.3g, decay ratio %.4g"
              % (n, period, amps[-1], decay)) if osc else "; ".join(reasons)
    return OscillationResult(
        oscillating=osc, period=period, amplitude=amps[-1],
        position_amplitude=pamps[-1] if pamps else nan, n_crossings=n,
        crossing_times=tuple(float(x) for x in times), cycle_amplitudes=tuple(amps),
        decay_ratio=float(decay), period_spread=spread, recurrence=recurrence,
        periodic=bool(osc and recurrence <= recurrence_tol), time_since_last_crossing=since,
        window=win, section=info, reason=reason)
