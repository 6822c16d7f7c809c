"""A plant driven by an external sampled controller: exact Filippov friction between samples.

:func:`workbench.verify.simulation.sampled.simulate_sampled` runs the controllers of the
structures S1–S6 (SPEC §3) in discrete time. A recorded experiment has a loop of its own: a
cascade position/velocity controller tracking a reference, a saturation, a delay, an offset
force and disturbances. :func:`simulate_driven` runs *any* such loop, given as a Python
function ``u_k = controller(k, y_k)`` of the sample index and the quantised measurement, on
the same plant engine: between two samples the plant [6.9] with the held input
(``sampled.plant_loop``: z_p = [x, u], u̇ = 0) is integrated by the compiled event-driven kernel
with the exact set-valued friction (stick, slip, events; no regularisation), resumed from sample
to sample with preallocated buffers (``sampled._KernelEngine``).

An additive force ``force[k]`` (an offset, a disturbance) enters through the input port and is
held with the command over the sample: the plant sees u_k + force[k] on [t_k, t_{k+1}). A
disturbance that varies inside a sample is thus represented by its sample-and-hold version (the
same hold as the command; stated in the returned ``setup``).

Examples
--------
A unit mass with Coulomb friction 0.1 N under a held 0.5 N push for 1 s moves with
a = (0.5 − 0.1)/1 = 0.4 m/s², so x(1) = 0.2 m (closed form):

>>> import numpy as np
>>> from workbench.models.friction import Coulomb
>>> from workbench.verify.simulation.driven import one_dof_plant, simulate_driven
>>> run = simulate_driven(one_dof_plant(1.0, 0.0, Coulomb(Fc=0.1)), lambda k, y: 0.5, 100, 100.0)
>>> round(float(run.x[-1, 0]), 9), round(float(run.x[-1, 1]), 9)
(0.2, 0.4)
"""
from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.models.plant import NumericPlant
from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.sampled import _KernelEngine, plant_loop

K = _kernels()   # the kernels' constants, from the compiled module when built (aot.kernels)

__all__ = ["DrivenRun", "simulate_driven", "one_dof_plant"]


def one_dof_plant(J: float, Fv: float, law: Any, name: str = "1-dof") -> NumericPlant:
    """The rigid 1-DOF axis J·q̈ = u − Fv·q̇ − F(q̇) as a :class:`NumericPlant` [6.9].

    x = [q, q̇], A = [[0, 1], [0, −Fv/J]], B = [0, 1/J]ᵀ, C = [1, 0], E = [0, 1] (SPEC §6,
    rotating arm; a prismatic axis in m, kg, N).

    Parameters
    ----------
    J
        Mass or inertia [kg or kg·m²], > 0.
    Fv
        Viscous coefficient kept in the linear part [N·s/m].
    law
        Static friction law of :mod:`workbench.models.friction` (without the viscous term).
    """
    if not (math.isfinite(J) and J > 0):
        raise ValueError(f"J: expected a finite mass > 0, got {J!r}")
    A = np.array([[0.0, 1.0], [0.0, -float(Fv) / J]])
    B = np.array([[0.0], [1.0 / J]])
    C = np.array([[1.0, 0.0]])
    E = np.array([[0.0, 1.0]])
    return NumericPlant(name=name, A=A, B=B, C=C, E=E, friction=law, params={"J": float(J), "Fv": float(Fv)},
                        Bf=B, Ef=E, frictions=(law,), state_names=("position", "velocity"),
                        output_names=("position",))


@dataclass(frozen=True)
class DrivenRun:
    """Samples of a driven run.

    Attributes
    ----------
    t : (N + 1,) ndarray
        Sample instants t_k = k/f_s [s].
    x : (N + 1, n) ndarray
        Plant state at t_k (before the update at t_k).
    y : (N + 1, m) ndarray
        Measurement passed to the controller (quantised position outputs).
    u : (N + 1,) ndarray
        Command returned by the controller at t_k (held on [t_k, t_{k+1})) [N].
    status : str
        ``completed`` or the kernel's stop reason (``max_events``, ``zeno``, ...).
    events : int
        Friction events (stick/slip transitions, crossings) of the plant.
    setup : dict
        What was simulated: sample rate, quantisation, hold, and that the friction is exact.
    """

    t: np.ndarray
    x: np.ndarray
    y: np.ndarray
    u: np.ndarray
    status: str
    events: int
    setup: dict


_STATUS = {K.ST_COMPLETED: "completed", K.ST_MAX_EVENTS: "max_events", K.ST_WALL_TIME: "wall_time",
           K.ST_ZENO: "zeno", K.ST_STEP_UNDERFLOW: "step_size_underflow", K.ST_NONFINITE: "nonfinite"}


def simulate_driven(plant: NumericPlant, controller: Callable[[int, np.ndarray], float], n_samples: int,
                    sample_rate: float, *, x0: Any = None, force: Any = None, quantisation: float = 0.0,
                    rtol: float = 1e-9, atol: float = 1e-12, max_events: int = 10_000_000) -> DrivenRun:
    """Simulate ``plant`` under a sampled controller with a zero-order hold (module docstring).

    Parameters
    ----------
    plant
        One-contact :class:`NumericPlant` (e.g. :func:`one_dof_plant`).
    controller
        ``u_k = controller(k, y_k)``: the command [N] from the sample index and the measurement
        y_k = quantise(C x(t_k)); it may keep its own state (filters, delays) between calls.
    n_samples
        Number of sample intervals N ≥ 0 (the run ends at N/f_s).
    sample_rate
        f_s [Hz], > 0.
    x0
        Initial plant state (default zeros).
    force
        Additive input force per sample, shape (N,) or (N + 1,) [N], held like the command
        (an offset, a disturbance); default none.
    quantisation
        Step q of the position outputs, y = q·⌊Cx/q + ½⌋ [m]; 0: none.
    rtol, atol
        Tolerances of the plant integration (compiled DP45 with events).
    max_events
        Stop after this many friction events.

    Returns
    -------
    DrivenRun
    """
    n = plant.n
    N = int(n_samples)
    if N < 0:
        raise ValueError(f"n_samples: expected >= 0, got {n_samples!r}")
    fs = float(sample_rate)
    if not (math.isfinite(fs) and fs > 0):
        raise ValueError(f"sample_rate: expected a number > 0 [Hz], got {sample_rate!r}")
    q = float(quantisation)
    x = np.zeros(n) if x0 is None else np.array(x0, dtype=float).reshape(-1)
    f = np.zeros(N + 1) if force is None else np.asarray(force, dtype=float).reshape(-1)
    if f.size == N:
        f = np.r_[f, 0.0]
    if f.size != N + 1 or not np.all(np.isfinite(f)):
        raise ValueError(f"force: expected {N} or {N + 1} finite values, got {f.size}")
    loop = plant_loop(plant)
    C = np.asarray(plant.C, dtype=float)
    T = 1.0 / fs
    ts = np.arange(N + 1) / fs
    xs = np.empty((N + 1, n))
    ys = np.empty((N + 1, C.shape[0]))
    us = np.empty(N + 1)
    eng = None
    status = K.ST_COMPLETED
    events = 0
    last = N
    for k in range(N + 1):
        xs[k] = x
        yk = C @ x
        if q > 0:
            yk = q * np.floor(yk / q + 0.5)
        ys[k] = yk
        uk = float(controller(k, yk))
        if not math.isfinite(uk):
            raise ValueError(f"controller: non-finite command {uk!r} at sample {k}")
        us[k] = uk
        if k == N:
            break
        held = np.array([uk + f[k]])
        if eng is None:
            eng = _KernelEngine(loop, np.r_[x, held], 0.0, rtol, atol, max_events, 1e-9 * max(1.0, N * T), T)
        else:
            eng.set_input(held)
        if eng.rests():
            eng.skip_to((k + 1) * T)
            st = K.ST_COMPLETED
        else:
            st, _pts, evs = eng.advance((k + 1) * T)
            events += len(evs)
        x = eng.y[:n].copy()
        if st != K.ST_COMPLETED:
            status, last = st, k + 1
            xs[last] = x
            break
    sl = slice(0, last + 1)
    setup = {"sample_rate_hz": fs, "hold": "zero-order (command and force)", "quantisation": q,
             "friction": "exact (event-driven Filippov, no regularisation)", "rtol": rtol, "atol": atol}
    return DrivenRun(t=ts[sl], x=xs[sl], y=ys[sl], u=us[sl], status=_STATUS.get(status, str(status)),
                     events=events, setup=setup)
