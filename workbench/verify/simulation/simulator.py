"""Simulation of a :class:`~workbench.verify.simulation.loop.ClosedLoop`.

``method="exact"`` integrates the differential inclusion in the sense of Filippov (SPEC §2)
event-driven in modes (friction slip⁺ / slip⁻ / stick, compensation w > 0 / w < 0 / w ≡ 0) with a
compiled Dormand–Prince 5(4); switching times are roots of the switching functions on the
dense output (Illinois iteration on the interpolant, not step halving), and the Filippov rules
decide the next mode (see :func:`workbench.verify.simulation._kernels.handle_event`).  No regularisation is
involved, so the trajectory reports ``{"name": "none (exact Filippov events)", ...}``.

``method="switch"`` is the thesis's switch model [2.13], [4.3] (band |v| ≤ η; stuck when
F_eq ∈ rest interval, then F = F_eq + κ·v/(c·b) so that c·ż = −κ·v, κ = −c·A·b/(c·b) by default
= Fv/J for the arm [4.4]–[4.5]; otherwise F = the violated bound) and ``method="arctan"`` the
smooth law g(v)·(2/π)·arctan(εv) [2.11]; both are integrated as plain ODEs with the same
compiled DP45 and report themselves as regularisations.

What is hand-written and why: the event logic (mode classification at a surface from the
equivalent force / the one-sided derivatives, grazing, repulsive sliding, the rest at the ends of
a repulsive set, the Zeno guard) is a decision table that must be readable and auditable; the
saltation matrices S = I + (f⁺ − f⁻)∇φᵀ/(∇φᵀf⁻) (Leine et al. 1998, SPEC §5) follow from the
same table.  Both are in ``_kernels.py`` (the one-contact encoding) and run by the one event
loop of every p, ``_event_loop.run_chunk``, compiled with numba, so the whole integration loop
— steps, event detection, location and transitions — runs without Python in the loop; Python
only resumes the kernel in chunks to enforce the wall-clock budget.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify import budget as _budget
from workbench.models.validate import check_limits, check_type
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import EventLog, SimStatus, Trajectory, check_horizon

K = _kernels()   # the compiled module of the kernels when built and fresh, else numba's JIT (aot.kernels)

__all__ = ["simulate", "flow", "warm_up", "METHODS", "CostEstimate", "estimate_cost", "DP45_STABILITY"]

METHODS = {"exact": K.METHOD_EXACT, "switch": K.METHOD_SWITCH, "arctan": K.METHOD_ARCTAN}

_CHUNK_STEPS = 20_000
_CHUNK_EVENTS = 2_048
#: most points a trajectory keeps (README "Reliability"): beyond, every other stored point is
#: dropped and the storage interval doubled, so memory does not grow with the number of steps
#: (all events are kept; ``stats["store_every"]`` says what was stored)
MAX_POINTS = 500_000


#: the real stability interval of the explicit Dormand–Prince 5(4) pair: a step h stays stable on a
#: mode λ < 0 only while h·|λ| ≲ 3.3 (Hairer, Nørsett & Wanner, Solving ODEs I, §IV.2), whatever
#: the tolerances ask for
DP45_STABILITY = 3.3
#: below this many steps per run an estimate is not worth a calibration run (cheap for sure)
_CALIBRATE_ABOVE_STEPS = 1_000_000
#: steps of the calibration run that measures the cost of one step on the loop itself
_CALIBRATION_STEPS = 2_000


@dataclass(frozen=True)
class CostEstimate:
    """What one exact simulation of a loop over a horizon costs at least.

    The fastest mode of the slip dynamics (the eigenvalue of largest modulus of ``A``, rate
    ``rate`` [1/s]) bounds the explicit integrator's step by h ≤ :data:`DP45_STABILITY`/rate, so a
    run over ``horizon`` [s] needs at least ``steps`` steps; ``seconds`` is that times the cost
    of a step measured on this loop (``seconds_per_step``, 0 when not measured: the run is
    cheap). ``state`` names the state that dominates the mode's eigenvector.

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.models.friction import law_from_spec
    >>> loop = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, -1.0]]), b=np.array([0.0, 1.0]),
    ...                   c=np.array([0.0, 1.0]), friction=law_from_spec("coulomb", Fc=0.1).kernel_params(),
    ...                   state_names=("x", "v"))
    >>> est = estimate_cost(loop, 10.0, np.array([1.0, 0.0]))
    >>> est.steps, est.seconds
    (4, 0.0)
    """

    rate: float
    eigenvalue: complex
    state: str
    horizon: float
    steps: float
    seconds_per_step: float

    @property
    def seconds(self) -> float:
        """Wall time of one run at least [s]."""
        return float(self.steps * self.seconds_per_step)

    def describe(self) -> str:
        """One line: the mode, the step limit and the steps it forces."""
        lam = self.eigenvalue
        lam_text = f"{lam.real:.3g}" if abs(lam.imag) <= 1e-12 * abs(lam) else f"{lam.real:.3g}{lam.imag:+.3g}j"
        text = (f"fastest mode λ = {lam_text} 1/s (mostly state '{self.state}'): the explicit step limit "
                f"h·|λ| ≤ {DP45_STABILITY:g} needs ≥ {self.steps:.3g} steps over {self.horizon:g} s")
        if self.seconds_per_step > 0:
            text += f", ≈ {self.seconds:.3g} s at the measured {self.seconds_per_step * 1e6:.2g} µs per step"
        return text


def estimate_cost(loop: ClosedLoop, horizon: float, z0: Any) -> CostEstimate:
    """The least cost of one exact simulation of ``loop`` over ``horizon`` [s] from ``z0``, before
    integrating (see :class:`CostEstimate`): the spectral radius of ``A`` against the explicit
    step limit; when that forces more than a million steps, the cost of a step is measured by a
    short run of the loop itself (about two thousand steps)."""
    A = np.asarray(loop.A, dtype=float)
    try:
        w, V = np.linalg.eig(A) if np.all(np.isfinite(A)) else (np.full(1, np.nan), None)
    except np.linalg.LinAlgError:
        w, V = np.full(1, np.nan), None
    if not np.all(np.isfinite(w)):
        return CostEstimate(float("inf"), complex(float("nan")), "?", float(horizon), float("inf"), 0.0)
    k = int(np.argmax(np.abs(w)))
    rate = float(abs(w[k]))
    state = loop.state_names[int(np.argmax(np.abs(V[:, k])))] if loop.state_names else f"z{k + 1}"
    steps = math.ceil(float(horizon) * rate / DP45_STABILITY)
    per_step = 0.0
    if steps > _CALIBRATE_ABOVE_STEPS:
        probe = _CALIBRATION_STEPS * DP45_STABILITY / rate
        simulate(loop, z0, 0.01 * probe, max_wall_s=5.0)   # loads the compiled kernels, if not yet
        t0 = time.perf_counter()
        tr = simulate(loop, z0, probe, max_wall_s=5.0)
        wall = time.perf_counter() - t0
        per_step = wall / max(int(tr.stats.get("steps", 0)), 1)
    return CostEstimate(rate, complex(w[k]), str(state), float(horizon), float(steps), per_step)


def _regularisation(method: str, loop: ClosedLoop, sc: np.ndarray, rtol: float, atol: float,
                    eta: float, eps: float, kappa: float) -> dict[str, Any]:
    if method == "exact":
        return {"name": "none (exact Filippov events)", "rtol": rtol, "atol": atol,
                "stick_force_tolerance": float(sc[K.SC_TOLR]),
                "surface_offset": float(sc[K.SC_VTOL])}
    if method == "switch":
        return {"name": "switch model [2.13], [4.3] (Leine et al. 1998)", "eta": eta,
                "kappa": kappa, "rtol": rtol, "atol": atol,
                "note": "numerical device, not the model: band |v| <= eta; stuck when F_eq is in "
                        "the rest interval with c·dz/dt = -kappa·v"
                        + ("; repulsive rest set: linear interpolation in the band (no stuck "
                           "phase)" if sc[K.SC_REPULSIVE] else "")}
    return {"name": "arctan [2.11]", "eps": eps, "rtol": rtol, "atol": atol,
            "note": "numerical device, not the model: F = g(v)·(2/pi)·arctan(eps·v)"}


def simulate(loop: ClosedLoop, z0, t_end: float, *, method: str = "exact",
             rtol: float = 1e-10, atol: float = 1e-12, eta: float = 1e-5, eps: float = 1e4,
             max_events: int = 100_000, max_wall_s: float = 60.0, sensitivity: bool = False,
             t0: float = 0.0, store_every: int = 1, kappa: float | None = None,
             zeno_window: float | None = None, h_max: float | None = None) -> Trajectory:
    """Simulate ``loop`` from ``z0`` at ``t0`` to ``t_end``.

    A loop of p > 1 contacts is simulated by
    :func:`~workbench.verify.simulation.multi.simulate_multi` with the same arguments (every
    method, the regularisations per contact).

    Parameters
    ----------
    method
        "exact" (event-driven Filippov), "switch" (switch model, band ``eta``, stuck
        decay ``kappa``) or "arctan" (steepness ``eps``).
    rtol, atol
        DP45 tolerances (with ``sensitivity`` they also control Φ).
    max_events
        Stop with status "max_events" after this many recorded events.
    max_wall_s
        Stop with status "wall_time" after this much wall-clock time.
    sensitivity
        Integrate Φ' = Df·Φ with saltation matrices at every event (exact only);
        ``Trajectory.monodromy`` = Φ(t_end).
    store_every
        Store every n-th accepted step (events, the start and the end always).
    zeno_window
        Accumulation test: ZENO_RING (64) handled events within this time span are an
        accumulation (default 1e-9·max(1, t_end − t0)); it is resolved once by
        switching to stick (or sliding on w = 0) when the equivalent force allows it,
        otherwise the run stops with status "zeno".
    h_max
        Largest step (default t_end − t0).
    """
    check_type("loop", loop, ClosedLoop, "a ClosedLoop (workbench.closed_loop(resolved))")
    if loop.p > 1:   # p contacts: the unit encoding of the event loop (every method)
        from workbench.verify.simulation.multi import simulate_multi

        return simulate_multi(loop, z0, t_end, method=method, rtol=rtol, atol=atol, eta=eta,
                              max_events=max_events, max_wall_s=max_wall_s, sensitivity=sensitivity,
                              t0=t0, store_every=store_every, kappa=kappa, zeno_window=zeno_window,
                              h_max=h_max, eps=eps)
    check_limits(rtol=rtol, atol=atol)
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    if sensitivity and method != "exact":
        raise ValueError("sensitivity=True needs method='exact' (the regularised fields have "
                         "unresolved jumps, so their variational equation is not meaningful)")
    z0 = np.array(z0, dtype=float).reshape(-1)
    nz = loop.nz
    if z0.shape != (nz,):
        raise ValueError(f"z0 must have shape ({nz},), got {z0.shape}")
    if not np.all(np.isfinite(z0)):
        raise ValueError("z0 has non-finite entries")
    t0, t_end = check_horizon(t0, t_end)
    if not (rtol > 0 and atol > 0):
        raise ValueError("rtol and atol must be positive")
    if method == "switch" and not eta > 0:
        raise ValueError("eta must be positive")
    if method == "arctan" and not eps > 0:
        raise ValueError("eps must be positive")
    store_every = max(1, int(store_every))
    if kappa is None:
        kappa = loop.default_kappa()
    mcode = METHODS[method]
    P = loop.packed(method=mcode, rtol=rtol, atol=atol, eta=eta, eps=eps, kappa=kappa,
                    z_scale=float(np.max(np.abs(z0))))
    sc = P[-1]
    wall0 = time.perf_counter()
    # one budget for the run (workbench.verify.budget): this call's share is what is left of it
    max_wall_s = min(float(max_wall_s), _budget.remaining())
    steps_per_chunk = _CHUNK_STEPS if max_wall_s > 0.5 else 256

    # the events as arrays per chunk (an EventLog at the end: no Python object per event);
    # first the start on a repulsive set, if it is one
    Et, Ek, Ez, Ef, Eto = [], [], [], [], []
    if method == "exact":
        fm, cm, frep, crep = K.initial_modes_p(z0, P)
        fm, cm = int(fm), int(cm)
        if frep or crep:
            code = 10 * fm + cm
            Et.append(np.array([t0])); Ek.append(np.array([K.EV_REPULSIVE])); Ez.append(z0[None, :].copy())
            Ef.append(np.array([code])); Eto.append(np.array([code]))
    else:
        fm, cm = 0, 0
    ny = nz + nz * nz if sensitivity else nz
    y = np.zeros(ny)
    y[:nz] = z0
    if sensitivity:
        # Φ(t0): the projection onto the surfaces a held start is held on (multi.held_projection)
        from workbench.verify.simulation.multi import held_projection

        Pi = held_projection(loop, 10 * fm + cm) if method == "exact" else None
        y[nz:] = (np.eye(nz) if Pi is None else Pi).reshape(-1)
    st = np.array([t0, 0.0])
    modes = np.array([fm, cm], dtype=np.int64)
    ist = np.zeros(K.NIST, dtype=np.int64)
    ist[K.I_NEV] = len(Et)
    ring = np.zeros((K.ZENO_RINGS, K.ZENO_RING + 1))   # one Zeno ring per unit
    zt_last = np.full(K.ZENO_RINGS, -np.inf)
    zdt = float(zeno_window) if zeno_window is not None else 1e-9 * max(1.0, t_end - t0)
    hmax = float(h_max) if h_max is not None else max(t_end - t0, 1e-300)

    cap_p = _CHUNK_STEPS // store_every + 4 * _CHUNK_EVENTS + 16
    Ts, Zs, Fs, Ms = [], [], [], []
    n_stored = 0
    status = K.ST_CONTINUE
    # None: exact without sensitivity, whose compiled loop leaves out the variational and the
    # regularised code (see _kernels.rhs); a bool otherwise
    sens = True if sensitivity else (None if method == "exact" else False)
    while True:
        T_out = np.empty(cap_p)
        Z_out = np.empty((cap_p, nz))
        F_out = np.empty((cap_p, nz))
        M_out = np.empty(cap_p, dtype=np.int64)
        E_t = np.empty(_CHUNK_EVENTS)
        E_kind = np.empty(_CHUNK_EVENTS, dtype=np.int64)
        E_z = np.empty((_CHUNK_EVENTS, nz))
        E_from = np.empty(_CHUNK_EVENTS, dtype=np.int64)
        E_to = np.empty(_CHUNK_EVENTS, dtype=np.int64)
        chunk0, steps0 = time.perf_counter(), int(ist[K.I_NSTEP])
        status, n_p, n_e = K.run_chunk(P, y, modes, st, ist, ring, zt_last, t_end, rtol,
                                       atol, sens, store_every, steps_per_chunk,
                                       int(max_events), zdt, hmax, T_out, Z_out, F_out,
                                       M_out, E_t, E_kind, E_z, E_from, E_to, None)
        Ts.append(T_out[:n_p]); Zs.append(Z_out[:n_p]); Fs.append(F_out[:n_p])
        Ms.append(M_out[:n_p])
        Et.append(E_t[:n_e]); Ek.append(E_kind[:n_e]); Ez.append(E_z[:n_e])
        Ef.append(E_from[:n_e]); Eto.append(E_to[:n_e])
        n_stored += n_p
        if n_stored > MAX_POINTS:
            Ts, Zs, Fs, Ms, n_stored = _thin(Ts, Zs, Fs, Ms)
            store_every *= 2
        if status != K.ST_CONTINUE:
            break
        now = time.perf_counter()
        if now - wall0 > max_wall_s:
            status = K.ST_WALL_TIME
            break
        # the compiled loop cannot read a clock: bound the next chunk's steps by the measured
        # cost of a step and the time left, so that no chunk runs far past the deadline
        steps = int(ist[K.I_NSTEP]) - steps0
        steps_per_chunk = _budget.chunk_steps(max_wall_s - (now - wall0), (now - chunk0) / max(steps, 1),
                                              _CHUNK_STEPS)
    t_arr = np.concatenate(Ts)
    z_arr = np.concatenate(Zs)
    f_arr = np.concatenate(Fs)
    m_arr = np.concatenate(Ms)
    if status == K.ST_WALL_TIME and (len(t_arr) == 0 or t_arr[-1] != st[0]):
        # close the record at the state reached
        t_arr = np.append(t_arr, st[0])
        z_arr = np.vstack([z_arr, y[:nz]])
        f_arr = np.vstack([f_arr, f_arr[-1:] if len(f_arr) else np.zeros((1, nz))])
        m_arr = np.append(m_arr, 10 * int(modes[0]) + int(modes[1]))
    events = EventLog(np.concatenate(Et), np.concatenate(Ek), np.concatenate(Ez),
                      np.concatenate(Ef), np.concatenate(Eto))
    wall = time.perf_counter() - wall0
    final = y[:nz].copy()
    final_mode = int(m_arr[-1]) if len(m_arr) else 10 * fm + cm
    mono = y[nz:].reshape(nz, nz).copy() if sensitivity else None
    for a in (t_arr, z_arr, m_arr, f_arr, final):
        a.setflags(write=False)
    return Trajectory(
        t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
        final_mode=final_mode, status=SimStatus.from_code(status), method=method,
        regularisation=_regularisation(method, loop, sc, rtol, atol, eta, eps, kappa),
        monodromy=mono, wall_time_s=wall, zdot=f_arr,
        stats={"steps": int(ist[K.I_NSTEP]), "rejected": int(ist[K.I_NREJ]),
               "t_reached": float(st[0]), "store_every": int(store_every)})


def _thin(Ts: list, Zs: list, Fs: list, Ms: list) -> tuple[list, list, list, list, int]:
    """Every other stored point of each chunk (its first and last kept), copied so that the
    chunk buffers are freed; no concatenation of the whole record."""
    out: tuple[list, list, list, list] = ([], [], [], [])
    n = 0
    for chunk in zip(Ts, Zs, Fs, Ms):
        k = len(chunk[0])
        idx = np.unique(np.r_[np.arange(0, k, 2), k - 1]) if k else np.arange(0)
        for dst, a in zip(out, chunk):
            dst.append(a[idx].copy())
        n += len(idx)
    return out[0], out[1], out[2], out[3], n


def warm_up(loop: ClosedLoop | None = None, z0: Any = None, t_end: float = 1e-6) -> Trajectory:
    """Load the compiled simulator (and compile it on the first call after an install) by one
    short run, so that what is timed next measures work, not start-up.

    Without ``loop``: a run of ``t_end`` [s] of a fixed PD loop of a unit mass with Coulomb
    friction (``Fc = 0.1``), built from numbers (no scenario is parsed; the kernels and their
    argument types are those of every one-contact run). With ``loop`` and its closed-loop state
    ``z0``: a run of that loop (its own kernels, e.g. of a sweep's scenario).

    Examples
    --------
    >>> warm_up().completed
    True
    """
    if loop is None:
        from workbench.models.friction import law_from_spec

        law = law_from_spec("coulomb", Fc=0.1).kernel_params()
        loop = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, -1.0]]), b=np.array([0.0, 1.0]), c=np.array([0.0, 1.0]),
                          friction=law, state_names=("x", "v"))
        z0 = np.array([1.0, 0.0])
    return simulate(loop, z0, t_end)


def flow(loop: ClosedLoop, z0, T: float, *, sensitivity: bool = True, **kwargs):
    """The flow map φ_T(z0) of the exact Filippov loop: returns ``(zT, Phi, traj)`` with
    Phi = ∂φ_T/∂z0 (saltation matrices included; ``None`` when ``sensitivity=False``).
    Keyword arguments go to :func:`simulate` (``method`` must stay "exact" for Phi)."""
    kwargs.setdefault("t0", 0.0)
    t0 = kwargs.pop("t0")
    traj = simulate(loop, z0, t0 + T, sensitivity=sensitivity, t0=t0, **kwargs)
    return traj.final_state.copy(), (None if traj.monodromy is None else traj.monodromy.copy()), traj
