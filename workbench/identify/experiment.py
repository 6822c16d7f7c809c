"""Experiment design: a reference that identifies the Stribeck curve.

A Stribeck curve is seen only where the axis slides steadily at low speed. The reference of
:func:`experiment_reference` is a sequence of constant-velocity segments at log-spaced speeds,
each run in both directions (+v then −v, back to the start position) with a dwell at rest
between them, joined by ramps of bounded acceleration (a trapezoidal velocity profile). In
closed loop every segment gives a plateau of the friction map F(v) at one speed, including the
low speeds that a point-to-point record (EMPS: ~2 % of the samples below 5 mm/s) lacks.

Examples
--------
>>> from workbench.identify.experiment import experiment_reference
>>> ref = experiment_reference([0.01, 0.1], segment_s=0.5, dwell_s=0.2, accel=1.0, sample_rate=1000.0)
>>> round(float(ref.position[-1]), 12), round(float(max(ref.velocity)), 12), ref.t.size > 2000
(0.0, 0.1, True)
"""
from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from workbench.errors import DataError

__all__ = ["Reference", "experiment_reference", "log_speeds", "interleave"]


@dataclass(frozen=True)
class Reference:
    """A reference trajectory: time [s], position [m], velocity [m/s], acceleration [m/s²]."""

    t: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    speeds: tuple[float, ...]

    def to_csv(self) -> str:
        """CSV text with the header ``t,reference,velocity,acceleration`` (17 significant digits)."""
        rows = ["t,reference,velocity,acceleration"]
        rows += [f"{a!r},{b!r},{c!r},{d!r}" for a, b, c, d in zip(self.t.tolist(), self.position.tolist(),
                                                              self.velocity.tolist(), self.acceleration.tolist())]
        return "\n".join(rows) + "\n"


def log_speeds(lo: float, hi: float, n: int) -> list[float]:
    """``n`` log-spaced speeds from ``lo`` to ``hi`` [m/s]."""
    if not (0 < lo <= hi and n >= 1):
        raise DataError(f"--speeds: expected 0 < LO <= HI and N >= 1, got {lo!r}, {hi!r}, {n!r}")
    return [float(x) for x in np.geomspace(lo, hi, n)]


def interleave(speeds: Sequence[float]) -> list[float]:
    """Speeds in the order lowest, highest, second lowest, second highest, ...: every part of
    the record sees slow and fast segments, so the contrast that separates Fc from Fv is not a
    trend over the record (a trend-like regressor makes the long-run variance hard to estimate
    from the residuals).

    Examples
    --------
    >>> interleave([1, 2, 3, 4, 5])
    [1, 5, 2, 4, 3]
    """
    sp = sorted(speeds)
    out = []
    while sp:
        out.append(sp.pop(0))
        if sp:
            out.append(sp.pop())
    return out


def experiment_reference(speeds: Sequence[float], *, segment_s: float = 1.0, dwell_s: float = 0.5,
                         accel: float | None = None, sample_rate: float = 1000.0, repeats: int = 1,
                         order: str = "interleaved") -> Reference:
    """Constant-velocity segments at ``speeds`` in both directions, with dwell (module docstring).

    Parameters
    ----------
    speeds
        Plateau speeds [m/s or rad/s], > 0 (sorted ascending).
    segment_s
        Duration of each constant-velocity plateau [s].
    dwell_s
        Rest between segments (and at the start and the end) [s].
    accel
        Ramp acceleration [m/s²]; default: the top speed reached in 0.1 s.
    sample_rate
        [Hz].
    repeats
        Number of passes through the speeds.
    order
        ``"interleaved"`` (:func:`interleave`, default) or ``"ascending"``.

    Returns
    -------
    Reference
    """
    sp = sorted(float(s) for s in speeds)
    if not sp or any(not (math.isfinite(s) and s > 0) for s in sp):
        raise DataError(f"--speeds: expected positive finite speeds, got {list(speeds)!r}")
    if order not in ("interleaved", "ascending"):
        raise DataError(f"--order: expected interleaved or ascending, got {order!r}")
    if not (isinstance(repeats, int) and 1 <= repeats <= 1000):
        raise DataError(f"--repeats: expected an integer 1..1000, got {repeats!r}")
    seq = (interleave(sp) if order == "interleaved" else sp) * repeats
    for name, val in (("--segment", segment_s), ("--dwell", dwell_s), ("--rate", sample_rate)):
        if not (math.isfinite(val) and val >= 0) or (name != "--dwell" and val <= 0):
            raise DataError(f"{name}: expected a positive number, got {val!r}")
    acc = float(accel) if accel is not None else max(sp) / 0.1
    if not (math.isfinite(acc) and acc > 0):
        raise DataError(f"--accel: expected a positive number, got {accel!r}")
    # piecewise-constant acceleration profile: (duration, acceleration)
    pieces: list[tuple[float, float]] = [(dwell_s, 0.0)]
    for s in seq:
        for sign in (1.0, -1.0):
            tr = s / acc
            pieces += [(tr, sign * acc), (segment_s, 0.0), (tr, -sign * acc), (dwell_s, 0.0)]
    total = sum(d for d, _ in pieces)
    n = int(math.floor(total * sample_rate + 1e-9)) + 1
    if n > 50_000_000:
        raise DataError(f"experiment: {n} samples; shorten --segment/--dwell or lower --rate")
    t = np.arange(n) / sample_rate
    edges = np.cumsum([0.0] + [d for d, _ in pieces])
    a_piece = np.array([a for _, a in pieces])
    # exact integration of the piecewise-constant acceleration at every sample
    v_edge = np.concatenate([[0.0], np.cumsum(a_piece * np.diff(edges))])
    x_edge = np.concatenate([[0.0], np.cumsum(v_edge[:-1] * np.diff(edges) + 0.5 * a_piece * np.diff(edges) ** 2)])
    idx = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, len(pieces) - 1)
    tau = t - edges[idx]
    acc_t = a_piece[idx]
    vel = v_edge[idx] + acc_t * tau
    pos = x_edge[idx] + v_edge[idx] * tau + 0.5 * acc_t * tau ** 2
    vel[np.abs(vel) < 1e-15] = 0.0
    pos[np.abs(pos) < 1e-15 * max(sp)] = 0.0
    return Reference(t=t, position=pos, velocity=vel, acceleration=acc_t, speeds=tuple(sp))
