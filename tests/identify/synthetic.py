"""Synthetic records from the workbench's exact simulator: the rigid axis with a static friction
law in the cascade loop (workbench.identify.loop), encoder quantisation and an AR(1) force
disturbance, tracking the identification reference of workbench.identify.experiment."""
from __future__ import annotations

import numpy as np

from workbench.identify import Record
from workbench.identify.experiment import experiment_reference
from workbench.identify.loop import CascadeLoop, run_loop

#: the axis (m, kg, N): J, Fv and the friction law's levels; offset opposes the input
TRUE = {"J": 2.0, "Fv": 5.0, "Fc": 3.0, "Fs": 4.5, "vs": 0.01, "delta": 2.0, "offset": -0.5}
FS = 1000.0
#: loop: stiffness kv*kp = J*(2 pi 10 Hz)^2, damping kv = 2*0.7*(2 pi 10)*J (above the Stribeck slope)
LOOP = CascadeLoop(kp=45.0, kv=176.0, delay=1)
SPEEDS = (0.003, 0.006, 0.012, 0.025, 0.05, 0.1)


def reference(segment_s: float = 0.3, dwell_s: float = 0.05):
    return experiment_reference(SPEEDS, segment_s=segment_s, dwell_s=dwell_s, accel=2.0, sample_rate=FS)


def disturbance(n: int, rng: np.random.Generator, std: float = 0.3, tau_samples: float = 20.0) -> np.ndarray:
    rho = np.exp(-1.0 / tau_samples)
    w = rng.standard_normal(n) * std * np.sqrt(1 - rho ** 2)
    d = np.empty(n)
    d[0] = rng.standard_normal() * std
    for k in range(1, n):
        d[k] = rho * d[k - 1] + w[k]
    return d


def record(law, seed: int, *, quantisation: float = 1e-7, ref=None) -> Record:
    """One closed-loop record; the force column is the command acting around t_k (the mean of
    the held values on both sides of the sample instant, what a force sensor sampled at t_k
    reads)."""
    rng = np.random.default_rng(seed)
    ref = reference() if ref is None else ref
    d = disturbance(ref.t.size, rng)
    run = run_loop(TRUE["J"], TRUE["Fv"], law, TRUE["offset"], LOOP, ref.position, FS,
                   quantisation=quantisation, disturbance=d)
    u = run.u.copy()
    u[1:] = 0.5 * (run.u[1:] + run.u[:-1])
    return Record(t=run.t, position=run.y[:, 0], force=u, reference=ref.position[: run.t.size],
                  source=f"synthetic seed {seed}")
