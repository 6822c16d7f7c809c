"""The recorded closed loop of a positioning axis, on the workbench's exact simulator.

Closed-loop data is the normal case. :class:`CascadeLoop` is the usual industrial loop (the EMPS
benchmark's, data README): a proportional position loop and a proportional velocity loop,
u_k = gain·sat(kv·(kp·(r_k − y_k) − v̂_k)), with v̂_k the backward difference of the quantised
position, the command applied ``delay`` samples later and held (zero-order hold). An optional
velocity feed-forward ``kff·ṙ_k`` adds to the velocity set-point.

:func:`run_loop` simulates the rigid axis J·q̈ = u − Fv·q̇ − F(q̇) − offset + d(t) in that loop
on :func:`workbench.verify.simulation.driven.simulate_driven` (exact Filippov friction between
samples, encoder quantisation, offset and disturbance held with the command): the replay of an
identified model and the generator of synthetic records. The replay is a *simulation error*
test: the model runs free in the loop, driven by the recorded reference only.

Examples
--------
>>> import numpy as np
>>> from workbench.identify.loop import CascadeLoop, run_loop
>>> from workbench.models.friction import Coulomb
>>> loop = CascadeLoop(kp=40.0, kv=200.0)
>>> r = np.full(2001, 0.01)
>>> run = run_loop(2.0, 5.0, Coulomb(Fc=1.0), 0.0, loop, r, 1000.0)
>>> bool(abs(run.x[-1, 0] - 0.01) < 1.0 / (200.0 * 40.0))   # rests inside the band Fc/(kv kp)
True
"""
from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.errors import DataError

__all__ = ["CascadeLoop", "run_loop", "parse_loop"]


@dataclass(frozen=True)
class CascadeLoop:
    """Cascade P position / P velocity loop (module docstring).

    Attributes
    ----------
    kp : float
        Position gain [1/s] (velocity set-point per position error).
    kv : float
        Velocity gain [input units per m/s].
    gain : float
        Force per input unit [N/V] (the record's input gain).
    delay : int
        Samples between computing and applying a command.
    umax : float or None
        Saturation of the command [input units].
    kff : float
        Velocity feed-forward of the reference (0: none).
    """

    kp: float
    kv: float
    gain: float = 1.0
    delay: int = 1
    umax: float | None = None
    kff: float = 0.0

    def __post_init__(self) -> None:
        for k in ("kp", "kv", "gain", "kff"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and math.isfinite(v)):
                raise DataError(f"--loop {k}: expected a finite number, got {v!r}")
        if not (isinstance(self.delay, int) and 0 <= self.delay <= 100):
            raise DataError(f"--loop delay: expected an integer 0..100 samples, got {self.delay!r}")
        if self.umax is not None and not (math.isfinite(self.umax) and self.umax > 0):
            raise DataError(f"--loop umax: expected a number > 0, got {self.umax!r}")

    def controller(self, reference: np.ndarray, sample_rate: float) -> Any:
        """The controller function ``u_k = f(k, y_k)`` [N] tracking ``reference`` (stateful)."""
        r = np.asarray(reference, dtype=float)
        T = 1.0 / sample_rate
        rdot = np.gradient(r, T) if self.kff else np.zeros_like(r)
        state = {"y_prev": None, "queue": [0.0] * self.delay}

        def ctl(k: int, y: np.ndarray) -> float:
            q = float(y[0])
            yp = state["y_prev"]
            vhat = 0.0 if yp is None else (q - yp) / T
            state["y_prev"] = q
            kk = min(k, r.size - 1)
            c = self.kv * (self.kp * (r[kk] - q) + self.kff * rdot[kk] - vhat)
            if self.umax is not None:
                c = min(max(c, -self.umax), self.umax)
            state["queue"].append(self.gain * c)
            return float(state["queue"].pop(0))

        return ctl

    def describe(self) -> dict[str, Any]:
        return {"structure": "u = gain*sat(kv*(kp*(r - y) + kff*dr/dt - dy/dt)), dy/dt backward difference",
                "kp": self.kp, "kv": self.kv, "gain": self.gain, "delay_samples": self.delay, "umax": self.umax,
                "kff": self.kff}


def parse_loop(text: str | Mapping[str, Any] | None, gain: float = 1.0) -> CascadeLoop | None:
    """A :class:`CascadeLoop` from ``"kp=160.18,kv=243.45,delay=1,umax=10[,kff=0]"`` (the
    record's input gain unless ``gain=`` is given)."""
    if text is None:
        return None
    from workbench.identify.data import parse_pairs

    items: dict[str, Any] = dict(text) if isinstance(text, Mapping) else {}
    if not isinstance(text, Mapping):
        for k, v in parse_pairs(text, "--loop", "names: kp, kv, delay, umax, kff, gain").items():
            try:
                items[k] = float(v)
            except ValueError:
                raise DataError(f"--loop {k}: {v!r} is not a number") from None
    unknown = sorted(set(items) - {"kp", "kv", "delay", "umax", "kff", "gain"})
    if unknown:
        raise DataError(f"--loop: unknown name {unknown[0]!r} (names: kp, kv, delay, umax, kff, gain)")
    for k in ("kp", "kv"):
        if k not in items:
            raise DataError(f"--loop: missing {k} (e.g. kp=160.18,kv=243.45,delay=1,umax=10)")
    delay = items.get("delay", 1)
    if float(delay) != int(delay):
        raise DataError(f"--loop delay: expected an integer number of samples, got {delay!r}")
    return CascadeLoop(kp=float(items["kp"]), kv=float(items["kv"]), gain=float(items.get("gain", gain)),
                       delay=int(delay), umax=None if items.get("umax") is None else float(items["umax"]),
                       kff=float(items.get("kff", 0.0)))


def run_loop(J: float, Fv: float, law: Any, offset: float, loop: CascadeLoop, reference: np.ndarray,
             sample_rate: float, *, quantisation: float = 0.0, disturbance: np.ndarray | None = None,
             x0: Any = None) -> Any:
    """Simulate the axis in ``loop`` tracking ``reference`` (module docstring).

    Parameters
    ----------
    J, Fv, law, offset
        Mass [kg], viscous coefficient [N·s/m], static friction law (without the viscous term),
        constant force opposing the input [N] (u = J·a + Fv·v + F(v) + offset).
    loop
        The controller.
    reference
        Reference position per sample [m] (its length sets the duration).
    sample_rate
        [Hz].
    quantisation
        Encoder step [m] (0: none).
    disturbance
        Additive force on the axis per sample [N] (held).
    x0
        Initial [position, velocity] (default [reference[0], 0]).

    Returns
    -------
    workbench.verify.simulation.driven.DrivenRun
        ``u`` is the force the controller commanded (what a record's input times its gain is).
    """
    from workbench.verify.simulation.driven import one_dof_plant, simulate_driven

    r = np.asarray(reference, dtype=float)
    n = r.size - 1
    force = np.full(n + 1, -float(offset))
    if disturbance is not None:
        d = np.asarray(disturbance, dtype=float).reshape(-1)
        if d.size < n + 1:
            raise DataError(f"disturbance: {d.size} samples for a reference of {n + 1}")
        force = force + d[: n + 1]
    plant = one_dof_plant(float(J), float(Fv), law)
    x0 = [float(r[0]), 0.0] if x0 is None else x0
    return simulate_driven(plant, loop.controller(r, sample_rate), n, sample_rate, x0=x0, force=force,
                           quantisation=quantisation)
