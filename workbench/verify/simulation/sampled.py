"""Sampled-data simulation: discrete controller/observer, ZOH input, encoder quantisation, exact
friction (beyond the thesis; SPEC §6 laboratory set-up, issue 3 "Sampled-data mode").

The laboratory rotating arm is controlled by a computer: the encoder (resolution 3.835e−5 rad)
is read at 5 kHz, the controller/observer is evaluated once per sample and the torque command
is held by the PWM inverter until the next sample.  This module simulates exactly that:

* **plant**: continuous, ẋ = A x − B F(E x) + B u [6.9], with the *exact* set-valued friction
  (event-driven Filippov simulation of :mod:`workbench.verify.simulation.simulator`; no regularisation).
  Between samples the held input is a constant state, z_p = [x, u] with u̇ = 0
  (:func:`plant_loop`), so the existing engine integrates stick/slip with its events;
* **measurement** at t_k = k·T: position-type outputs are quantised, y_q = q·⌊y/q + ½⌋ (a
  mid-tread encoder; ``quantisation=0`` disables it).  An output row that is the time
  derivative of another output row (c_i = c_j·A, e.g. the link velocity of the flexible servo
  §3.2 [3.1]) is *not* read from a sensor: with ``velocity_outputs="difference"`` (default) it
  is the backward difference (y_q,j[k] − y_q,j[k−1])/T of the quantised position (an
  encoder-only rig), with ``"exact"`` the unquantised sampled value (a tachometer).  At k = 0
  (no previous sample) the difference is replaced by the exact initial velocity (the rig starts
  from a known state);
* **controller/observer** of the scenario's structure, the equations of
  :mod:`workbench.verify.simulation.assemble` in discrete time (below), evaluated at t_k;
* **hold**: the command is applied from t_{k+d} (``delay_samples = d``; zero before the first
  command arrives) and held (zero-order hold) until the next sample.

Discrete controller (one generic form for S1–S6, built by :func:`controller_form`): controller
state ξ, processed measurement ỹ,

    w_k  = g_ξ·ξ_k + g_y·ỹ_k                     velocity at which F̂ is evaluated
    F̂_k  = F̂(w_k) for w_k ≠ 0,  clip(h_ξ·ξ_k + h_y·ỹ_k, [−F̂s⁻, F̂s⁺]) at w_k = 0
    u_k  = N_ξ·ξ_k + N_y·ỹ_k + s·F̂_k
    ξ_{k+1} = Φ ξ_k + Γ_u·(u_applied,k − s·F̂_k) + Γ_y·ỹ_k

The observers of S2, S3, S5 are copies of the plant, x̂' = A x̂ − B s F̂ + B u + L(y − C x̂)
([3.10], [4.8], [6.10]); with u = N x̂ + s F̂ this is (A + BN − LC) x̂ + L y exactly as in
assemble.py (the compensation cancels in the observer).  In discrete time the linear part
F_o = A − LC is discretised with the plant model input u_applied − s·F̂_k and the sample y_k
held over the sample (``observer="zoh"``: exact, Φ = e^{F_o T} and Γ from one
:func:`scipy.linalg.expm` of the augmented matrix; ``"tustin"``: bilinear,
Φ = (I − F_o T/2)⁻¹(I + F_o T/2), Γ = (I − F_o T/2)⁻¹ T G with the input held; ``"euler"``:
forward Euler Φ = I + F_o T, Γ = T G).  Per structure (SPEC §3):

| id | ξ | ỹ | u_k | w_k (F̂ at w = 0) |
|---|---|---|---|---|
| S1 | — | y (velocity rows: difference) | Ky ỹ [3.3] | — |
| S2 | x̂ | y | N x̂ [3.11] | — |
| S3 | x̂ | y | N x̂ + s F̂ [4.7] | E x̂ (0) |
| S4 | ζ = q̂̇ − L q [5.8] | q | −n1 q − n2 q̂̇ + r F̂ [5.4] | q̂̇ = ζ + L q (0) |
| S5 | x̂ | y | N x̂ + s F̂ [6.10] | E x̂ + k(y − C x̂) (N x̂, [6.11]) |
| S6 | — | [q, q̇_meas] | −Kp q − Kd q̇_meas + α F̂ [7.4] | q̇_meas (−Kp q, SPEC §3) |

S4's observer [5.7] in the implementable form [5.8]: ζ' = −(Fv_obs/J + L)(ζ + L q) + u_c/J with
u_c = u_applied − r F̂_k.  S6's compensation is evaluated at the *measured* velocity q̇_meas,
the backward difference of the quantised position (``velocity_outputs="exact"``: the true
sampled velocity); at q̇_meas = 0 it takes min(|Kp q|, F̂s)·sign(−Kp q), the second argument of
F̂(ẋ, −Kp x) in SPEC §3 (the continuous merged loop [7.9] needs no such value).  Caveat:
while the arm sticks the measured velocity is exactly 0, so the sampled S6 loop rests wherever
|(1 + α)·Kp·q| ≤ Fs — a wider set than the convexified SE of [7.12]; e.g. thesis-7.5-inexact
with α = 1.2, Kp = 1, Kd = 0.2 (oscillating in the continuous model) comes to rest at
q ≈ −0.10 rad (exact velocity) or −0.076 rad (difference of the quantised position).  In continuous
time (T → 0, no quantisation, exact velocities) the form reduces to the closed loop of
assemble.py; :func:`continuous_equivalent` builds that limit and the tests compare it with
:func:`workbench.verify.simulation.assemble.closed_loop` for every structure.

The returned :class:`~workbench.verify.simulation.trajectory.Trajectory` has the closed-loop layout of
assemble.py (plant states, then observer states: x̂, or q̂̇ for S4).  The observer columns are
piecewise constant — the estimate computed at t_k is shown on [t_k, t_{k+1}) — and every sample
instant is stored twice (before and after the update), like an event.  Mode codes are
10·fm + cm with the plant's friction mode fm and cm the sign class of the held w_k (1 > 0, 2 < 0,
3 = 0; 0 without compensation and for S6).  Events: the plant's friction events (exact times
inside the samples) and one ``comp_crossing`` at every sample where w_k changes sign.

Performance (measured on the 2-core development machine): between samples the compiled kernel
:func:`workbench.verify.simulation._kernels.run_chunk_p` is resumed directly with preallocated buffers (the
call :func:`~workbench.verify.simulation.simulator.simulate` makes: ≈ 6 µs per sample instead of ≈ 150 µs
for a full ``simulate`` call) and the controller update is one stacked matrix product, ≈ 20 µs
per sample in all, so 10 s of the arm at 5 kHz (50 000 samples) take ≈ 1–2 s.  A sample over
which the stuck plant provably rests (F_eq strictly inside the stick interval, projected field
zero) is not integrated at all — exact, not an approximation.  ``engine="simulate"`` calls the
public ``simulate`` per sample instead (the reference the fast path is tested against);
``engine="auto"`` (default) falls back to it if the kernel's calling convention ever differs
from the one used here.

Quantisation makes the loop extremely sensitive: the quantiser is discontinuous, so round-off
at the 1e−12 level (a different kernel version, another step-size history) can flip a reading
and send the loop along another path.  Statements about quantised runs are therefore about
bounds and typical attractors, not exact trajectories.
"""
from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.linalg

from workbench.models.scenario import ResolvedScenario
from workbench.models.structures import get_structure

from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.assemble import state_names as _state_names
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory

__all__ = ["simulate_sampled", "plant_loop", "controller_form", "discretise", "ControllerForm",
           "DiscreteController", "continuous_equivalent", "OBSERVER_METHODS", "ENCODER_RESOLUTION",
           "LAB_SAMPLE_RATE"]

ENCODER_RESOLUTION = 3.835e-5
"""Encoder resolution of the laboratory arm [rad] (SPEC §6)."""
LAB_SAMPLE_RATE = 5000.0
"""Control sample rate of the laboratory set-up [Hz] (SPEC §6)."""
OBSERVER_METHODS = ("zoh", "tustin", "euler")


# =============================================================================================
# the plant with a held input
# =============================================================================================
def plant_loop(plant: Any) -> ClosedLoop:
    """The plant alone with the held input as a constant state, z_p = [x, u], u̇ = 0.

    ż_p = [[A, B], [0, 0]] z_p − [B; 0]·F([E, 0]·z_p): between two samples this is the plant
    [6.9] under a zero-order-hold input, a :class:`ClosedLoop` without compensation that the
    exact Filippov engine integrates with its stick/slip events.

    Parameters
    ----------
    plant
        A :class:`~workbench.models.plant.NumericPlant` (A (n, n), B (n, 1), E (1, n), friction).
    """
    A = np.asarray(plant.A, dtype=float)
    B = np.asarray(plant.B, dtype=float).reshape(-1)
    E = np.asarray(plant.E, dtype=float).reshape(-1)
    n = A.shape[0]
    Aa = np.zeros((n + 1, n + 1))
    Aa[:n, :n] = A
    Aa[:n, n] = B
    names = tuple(getattr(plant, "state_names", ()) or ()) or tuple(f"x{i + 1}" for i in range(n))
    if len(names) != n:
        names = tuple(f"x{i + 1}" for i in range(n))
    return ClosedLoop(A=Aa, b=np.r_[B, 0.0], c=np.r_[E, 0.0],
                      friction=plant.friction.kernel_params(), state_names=names + ("u (held)",))


# =============================================================================================
# the controller in the generic form
# =============================================================================================
@dataclass(frozen=True)
class ControllerForm:
    """A structure's controller/observer in continuous time, in the generic form of the module
    docstring (before discretisation).

    Attributes
    ----------
    structure
        The structure id (``workbench.models.structures.STRUCTURES``).
    Cm
        (m_ext, n) measured channels ỹ = Cm x (the plant outputs C, plus E for S6).
    deriv_of
        (m_ext,) int: −1 for a position-type channel (quantised), j ≥ 0 for a channel that is
        the time derivative of channel j (backward difference or exact, ``velocity_outputs``).
    Fo, Gu, Gy
        ξ' = Fo ξ + Gu·(u − s F̂) + Gy ỹ; shapes (nξ, nξ), (nξ,), (nξ, m_ext).
    Nxi, Ny
        Linear control u_lin = Nxi·ξ + Ny·ỹ.
    s
        Compensation scale (0: none).
    gw, gy, hw, hy
        w = gw·ξ + gy·ỹ; F̂(0) = clip(hw·ξ + hy·ỹ).
    Dxi, Dy
        Observer columns of the closed-loop state: z_obs = Dxi ξ + Dy ỹ.
    """

    structure: str
    Cm: np.ndarray
    deriv_of: np.ndarray
    Fo: np.ndarray
    Gu: np.ndarray
    Gy: np.ndarray
    Nxi: np.ndarray
    Ny: np.ndarray
    s: float
    gw: np.ndarray
    gy: np.ndarray
    hw: np.ndarray
    hy: np.ndarray
    Dxi: np.ndarray
    Dy: np.ndarray
    channel_names: tuple[str, ...]

    @property
    def nxi(self) -> int:
        return self.Fo.shape[0]

    @property
    def m_ext(self) -> int:
        return self.Cm.shape[0]

    def xi0(self, z_obs0: np.ndarray, y0: np.ndarray) -> np.ndarray:
        """Controller state ξ(0) that displays the observer initial state ``z_obs0`` given the
        first processed measurement ``y0``: ξ0 = Dxi⁻¹(z_obs0 − Dy y0)."""
        if self.nxi == 0:
            return np.zeros(0)
        return np.linalg.solve(self.Dxi, np.asarray(z_obs0, dtype=float) - self.Dy @ y0)


def _derivative_channels(C: np.ndarray, A: np.ndarray) -> np.ndarray:
    """deriv_of[i] = j when output row i is the time derivative of output row j (c_i = c_j A)."""
    m = C.shape[0]
    out = -np.ones(m, dtype=np.int64)
    for i in range(m):
        for j in range(m):
            if i == j:
                continue
            cj = C[j] @ A
            scale = max(np.max(np.abs(C[i])), np.max(np.abs(cj)), 1e-300)
            if np.max(np.abs(C[i] - cj)) <= 1e-12 * scale and np.any(C[i] != 0):
                out[i] = j
                break
    for i in range(m):
        if out[i] >= 0 and out[out[i]] >= 0:
            out[i] = -1   # derivative of a derivative: treat as a measured (quantised) signal
    return out


def controller_form(resolved: ResolvedScenario) -> ControllerForm:
    """The scenario's controller/observer in the generic form (module docstring table).

    Parameters
    ----------
    resolved
        A resolved scenario (its structure's :meth:`~workbench.models.structures.Structure.controller`
        fills the form).
    """
    P = resolved.plant
    A, B, C, E = (np.asarray(M, dtype=float) for M in (P.A, P.B, P.C, P.E))
    m = C.shape[0]
    st = resolved.structure
    out_names = tuple(getattr(P, "output_names", ()) or ()) or tuple(f"y{i + 1}" for i in range(m))
    deriv = _derivative_channels(C, A)
    Cm = C.copy()
    kw, extra = get_structure(st).controller(A, B, C, E, resolved.gains)
    if extra is not None:   # an extra measured channel (S6: the velocity, derivative of y1)
        name, row = extra
        Cm = np.vstack([C, np.asarray(row, dtype=float).reshape(1, -1)])
        deriv = np.r_[deriv, 0].astype(np.int64)
        out_names = out_names + (name,)
    return ControllerForm(structure=st, Cm=Cm, deriv_of=np.asarray(deriv, dtype=np.int64),
                          channel_names=out_names, **kw)


def continuous_equivalent(form: ControllerForm, plant: Any) -> dict[str, np.ndarray]:
    """The continuous-time closed loop (T → 0, exact measurements) of a controller form, in the
    layout of assemble.py: ``A``, ``b``, ``c``, ``d``, ``g``, ``h`` of ż = A z − b F(c z) + d s F̂(g z)
    (SPEC §3).  Used to check that the discrete controller implements the same equations."""
    A, B, C, E = (np.asarray(M, dtype=float) for M in (plant.A, plant.B, plant.C, plant.E))
    n = A.shape[0]
    B1 = B.reshape(-1)
    Cm = form.Cm
    nxi = form.nxi
    # in ξ coordinates: x' = A x + B(Nξ ξ + Ny Cm x + sF̂ − F); ξ' = Fo ξ + Gu(Nξ ξ + Ny Cm x) + Gy Cm x
    top = np.hstack([A + np.outer(B1, form.Ny @ Cm), np.outer(B1, form.Nxi)])
    bot = np.hstack([np.outer(form.Gu, form.Ny @ Cm) + form.Gy @ Cm,
                     form.Fo + np.outer(form.Gu, form.Nxi)]) if nxi else np.zeros((0, n))
    Axi = np.vstack([top, bot])
    b_xi = np.r_[B1, np.zeros(nxi)]
    g_xi = np.r_[form.gy @ Cm, form.gw]
    h_xi = np.r_[form.hy @ Cm, form.hw]
    # change of coordinates z = T ξ-state: z_obs = Dξ ξ + Dy Cm x
    Tm = np.eye(n + nxi)
    if nxi:
        Tm[n:, :n] = form.Dy @ Cm
        Tm[n:, n:] = form.Dxi
    Ti = np.linalg.inv(Tm)
    Acl = Tm @ Axi @ Ti
    b = Tm @ b_xi
    c = np.r_[E.reshape(-1), np.zeros(nxi)]
    d = b.copy() if get_structure(form.structure).compensated else np.zeros_like(b)
    return {"A": Acl, "b": b, "c": c, "d": d, "g": g_xi @ Ti, "h": h_xi @ Ti}


@dataclass(frozen=True)
class DiscreteController:
    """A :class:`ControllerForm` discretised at sample time ``T`` [s] (``Phi``, ``Gamma_u``,
    ``Gamma_y``: ξ_{k+1} = Φ ξ_k + Γ_u v_k + Γ_y ỹ_k)."""

    form: ControllerForm
    T: float
    method: str
    Phi: np.ndarray
    Gamma_u: np.ndarray
    Gamma_y: np.ndarray


def discretise(form: ControllerForm, T: float, method: str = "zoh") -> DiscreteController:
    """Discretise the controller state equation ξ' = Fo ξ + [Gu Gy]·[v; ỹ] with held inputs.

    ``"zoh"``: exact, one expm of [[Fo, G], [0, 0]]·T; ``"tustin"``: bilinear state transition
    with the held input, Γ = (I − Fo T/2)⁻¹ T G; ``"euler"``: forward Euler.
    """
    if method not in OBSERVER_METHODS:
        raise ValueError(f"observer: expected one of {', '.join(OBSERVER_METHODS)}, got {method!r}")
    nxi = form.nxi
    G = np.hstack([form.Gu.reshape(nxi, 1), form.Gy]) if nxi else np.zeros((0, 1 + form.m_ext))
    if nxi == 0:
        Phi, Gam = np.zeros((0, 0)), G
    elif method == "zoh":
        M = np.zeros((nxi + G.shape[1], nxi + G.shape[1]))
        M[:nxi, :nxi] = form.Fo
        M[:nxi, nxi:] = G
        eM = scipy.linalg.expm(M * T)
        Phi, Gam = eM[:nxi, :nxi], eM[:nxi, nxi:]
    elif method == "tustin":
        I = np.eye(nxi)
        W = np.linalg.inv(I - 0.5 * T * form.Fo)
        Phi, Gam = W @ (I + 0.5 * T * form.Fo), T * (W @ G)
    else:
        Phi, Gam = np.eye(nxi) + T * form.Fo, T * G
    return DiscreteController(form=form, T=float(T), method=method, Phi=Phi,
                              Gamma_u=np.ascontiguousarray(Gam[:, 0]),
                              Gamma_y=np.ascontiguousarray(Gam[:, 1:]))


# =============================================================================================
# plant engines (between two samples)
# =============================================================================================
def _kernel_args(loop: ClosedLoop, rtol: float, atol: float, z_scale: float) -> tuple:
    """The leading argument of the kernel calls, exactly as simulate() builds it: ``(P,)``, the
    packed array (packed once here, so the compiled loop is the one simulate() uses — no second
    compilation of an unpacking entry point)."""
    return (loop.packed(method=K.METHOD_EXACT, rtol=rtol, atol=atol, z_scale=z_scale),)


class _KernelEngine:
    """Resumes the compiled kernel K.run_chunk_p between samples (the call simulate() makes, with
    preallocated buffers)."""

    name = "kernel"
    _CAP = 96

    def __init__(self, loop: ClosedLoop, y0: np.ndarray, t0: float, rtol: float, atol: float,
                 max_events: int, zeno_dt: float, hmax: float) -> None:
        self.nz = nz = loop.nz
        self.args = _kernel_args(loop, rtol, atol, float(np.max(np.abs(y0))))
        self.rtol, self.atol = float(rtol), float(atol)
        self.y = np.array(y0, dtype=float)
        self.st = np.array([float(t0), 0.0, -np.inf])
        self.ist = np.zeros(K.NIST, dtype=np.int64)
        fm, cm = K.initial_modes_p(self.y, *self.args)[:2]
        self.ist[K.I_FM], self.ist[K.I_CM] = int(fm), int(cm)
        self.ring = np.zeros(K.ZENO_RING)
        self.max_events, self.zeno_dt, self.hmax = int(max_events), float(zeno_dt), float(hmax)
        c, ce = self._CAP, 32
        self.T_out = np.empty(c)
        self.Z_out = np.empty((c, nz))
        self.F_out = np.empty((c, nz))
        self.M_out = np.empty(c, dtype=np.int64)
        self.E_t = np.empty(ce)
        self.E_kind = np.empty(ce, dtype=np.int64)
        self.E_z = np.empty((ce, nz))
        self.E_from = np.empty(ce, dtype=np.int64)
        self.E_to = np.empty(ce, dtype=np.int64)

    @property
    def fm(self) -> int:
        return int(self.ist[K.I_FM])

    @property
    def t(self) -> float:
        return float(self.st[0])

    def set_input(self, u: float) -> None:
        self.y[self.nz - 1] = u

    def skip_to(self, t1: float) -> None:
        """The plant rests (checked by the caller): only time advances."""
        self.st[0] = t1

    def advance(self, t1: float):
        """Integrate to t1; returns (status, [(T, Z, F, M)], [(t, kind, z, from, to)])."""
        self.ist[K.I_STARTED] = 0          # store the segment start (after the input update)
        if self.st[1] < 1e-6 * (t1 - self.st[0]):
            # a step that just reached the previous sample instant can leave a tiny carried
            # step size; 0 makes the kernel re-estimate it (initial_step)
            self.st[1] = 0.0
        pts, evs = [], []
        while True:
            status, n_p, n_e = K.run_chunk_p(
                *self.args, self.y, self.st, self.ist, self.ring,
                t1, self.rtol, self.atol, None, 1 << 40, 20_000, self.max_events,
                self.zeno_dt, self.hmax, self.T_out, self.Z_out, self.F_out, self.M_out,
                self.E_t, self.E_kind, self.E_z, self.E_from, self.E_to)
            pts.append((self.T_out[:n_p].copy(), self.Z_out[:n_p].copy(),
                        self.F_out[:n_p].copy(), self.M_out[:n_p].copy()))
            for i in range(n_e):
                evs.append((float(self.E_t[i]), int(self.E_kind[i]), self.E_z[i].copy(),
                            int(self.E_from[i]), int(self.E_to[i])))
            if status != K.ST_CONTINUE:
                return int(status), pts, evs


class _SimulateEngine:
    """Reference engine: the public simulate() per sample (≈ 25× slower)."""

    name = "simulate"

    def __init__(self, loop: ClosedLoop, y0: np.ndarray, t0: float, rtol: float, atol: float,
                 max_events: int, zeno_dt: float, hmax: float) -> None:
        from workbench.verify.simulation.simulator import simulate
        self._simulate = simulate
        self.loop = loop
        self.nz = loop.nz
        self.y = np.array(y0, dtype=float)
        self.t = float(t0)
        self.rtol, self.atol = rtol, atol
        self.max_events, self.zeno_dt = max_events, zeno_dt
        self._fm = int(loop.initial_mode(self.y) // 10)

    @property
    def fm(self) -> int:
        return self._fm

    def set_input(self, u: float) -> None:
        self.y[self.nz - 1] = u

    def skip_to(self, t1: float) -> None:
        self.t = float(t1)

    def advance(self, t1: float):
        tr = self._simulate(self.loop, self.y, t1, t0=self.t, rtol=self.rtol, atol=self.atol,
                            store_every=1 << 40, max_events=self.max_events,
                            zeno_window=self.zeno_dt)
        self.y = np.array(tr.final_state, dtype=float)
        self.t = float(tr.stats.get("t_reached", t1))
        self._fm = int(tr.final_mode // 10)
        status = K.STATUS_NAMES.index(tr.status)
        evs = [(e.t, K.EVENT_NAMES.index(e.kind), np.array(e.z), e.from_mode, e.to_mode)
               for e in tr.events]
        return status, [(np.array(tr.t), np.array(tr.z), np.array(tr.zdot), np.array(tr.modes))], evs


# =============================================================================================
# the simulation
# =============================================================================================
def _check_args(sample_rate: Any, quantisation: Any, delay_samples: Any, observer: Any,
                velocity_outputs: Any, rtol: Any, atol: Any, max_wall_s: Any) -> None:
    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, float)) \
            or not math.isfinite(float(sample_rate)) or not float(sample_rate) > 0:
        raise ValueError(f"sample_rate: must be a finite number > 0 [Hz], got {sample_rate!r}")
    q = np.asarray(quantisation, dtype=float) if not isinstance(quantisation, str) else None
    if q is None or q.ndim > 1 or not np.all(np.isfinite(q)):
        raise ValueError(f"quantisation: must be a finite number ≥ 0 (or one per output), "
                         f"got {quantisation!r}")
    if np.any(q < 0):
        raise ValueError(f"quantisation: must be ≥ 0, got {quantisation!r}")
    if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)) \
            or delay_samples < 0:
        raise ValueError(f"delay_samples: must be an integer ≥ 0, got {delay_samples!r}")
    if observer not in OBSERVER_METHODS:
        raise ValueError(f"observer: expected one of {', '.join(OBSERVER_METHODS)}, got {observer!r}")
    if velocity_outputs not in ("difference", "exact"):
        raise ValueError(f"velocity_outputs: expected 'difference' or 'exact', got {velocity_outputs!r}")
    if not (isinstance(rtol, (int, float)) and rtol > 0):
        raise ValueError(f"rtol: must be > 0, got {rtol!r}")
    if not (isinstance(atol, (int, float)) and atol > 0):
        raise ValueError(f"atol: must be > 0, got {atol!r}")
    if not (isinstance(max_wall_s, (int, float)) and max_wall_s > 0):
        raise ValueError(f"max_wall_s: must be > 0, got {max_wall_s!r}")


def simulate_sampled(resolved: ResolvedScenario, z0: Any, t_end: float, *,
                     sample_rate: float = LAB_SAMPLE_RATE,
                     quantisation: float | Sequence[float] = ENCODER_RESOLUTION,
                     delay_samples: int = 0, observer: str = "zoh",
                     velocity_outputs: str = "difference",
                     rtol: float = 1e-10, atol: float = 1e-12, max_wall_s: float = 120.0,
                     max_events: int = 10_000_000, engine: str = "auto") -> Trajectory:
    """Simulate the scenario as the laboratory runs it: sampled controller, ZOH, quantised encoder,
    continuous plant with exact Filippov friction (module docstring; SPEC §6).

    Parameters
    ----------
    resolved
        A resolved scenario (structure S1 … S6, gains evaluated).
    z0
        Closed-loop initial state in the layout of assemble.py ([x, x̂]; [q, q̇, q̂̇] for S4),
        e.g. :func:`workbench.verify.simulation.assemble.initial_state`.
    t_end
        End time [s] (≥ 0); the run starts at t = 0 with the first sample.
    sample_rate
        Controller sample rate f_s [Hz], > 0 (T = 1/f_s).
    quantisation
        Quantisation step of the position-type outputs [rad or m], ≥ 0 (0: none); one number for
        all of them or one per plant output (entries of derivative outputs are ignored).
    delay_samples
        Computation/transport delay d ≥ 0 in samples: u computed at t_k is applied at t_{k+d}.
    observer
        Discretisation of the observer's linear part: ``"zoh"`` (exact, default), ``"tustin"``
        or ``"euler"``.
    velocity_outputs
        Output rows that are derivatives of position outputs (and S6's measured velocity):
        ``"difference"`` (backward difference of the quantised position) or ``"exact"``.
    rtol, atol
        Tolerances of the plant integration (compiled DP45 of the exact engine).
    max_wall_s
        Wall-clock budget [s]; exceeded → status ``"wall_time"`` with the part simulated.
    max_events
        Stop with status ``"max_events"`` after this many plant friction events.
    engine
        ``"kernel"``: resume the compiled kernel directly (fast); ``"simulate"``: call the
        public simulate() per sample (the reference, ≈ 150 µs per sample); ``"auto"``
        (default): the kernel, falling back to simulate() if the kernel's calling convention
        is not the one this module knows (``stats["engine_note"]`` says so).  In every engine
        a sample over which the stuck plant provably rests (F_eq strictly inside the stick
        interval and a vanishing projected field) is not integrated: the state is kept, which
        is exact.

    Returns
    -------
    Trajectory
        ``method="sampled"``; ``regularisation`` states the sampled-data set-up (rate, ZOH,
        quantisation, observer discretisation) and that the friction itself is exact;
        ``stats`` holds the sample count, the input sequence ``u`` (per sample) and timings.
    """
    _check_args(sample_rate, quantisation, delay_samples, observer, velocity_outputs, rtol, atol,
                max_wall_s)
    if engine not in ("auto", "kernel", "simulate"):
        raise ValueError(f"engine: expected 'auto', 'kernel' or 'simulate', got {engine!r}")
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end: must be a finite number ≥ 0 [s], got {t_end!r}")
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget
    fs = float(sample_rate)
    T = 1.0 / fs
    P = resolved.plant
    n = np.asarray(P.A).shape[0]
    form = controller_form(resolved)
    dc = discretise(form, T, observer)
    nxi, m_ext = form.nxi, form.m_ext
    names = _state_names(resolved.scenario)
    n_obs = len(names) - n
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (n + n_obs,):
        raise ValueError(f"z0: expected {n + n_obs} entries (layout {list(names)}), got {z0.shape}")
    if not np.all(np.isfinite(z0)):
        raise ValueError("z0: non-finite entries")

    # quantisation per channel (position-type channels only)
    qarr = np.asarray(quantisation, dtype=float).reshape(-1)
    m_plant = np.asarray(P.C).shape[0]
    if qarr.size == 1:
        qch = np.full(m_ext, float(qarr[0]))
    elif qarr.size == m_plant:
        qch = np.r_[qarr, np.zeros(m_ext - m_plant)]
    else:
        raise ValueError(f"quantisation: expected one number or {m_plant} (one per output), "
                         f"got {qarr.size}")
    deriv = form.deriv_of
    qch = np.where(deriv < 0, qch, 0.0)
    pos_ch = [i for i in range(m_ext) if deriv[i] < 0]
    der_ch = [(i, int(deriv[i])) for i in range(m_ext) if deriv[i] >= 0]
    Cm = form.Cm
    use_diff = velocity_outputs == "difference"

    cp = np.ascontiguousarray(resolved.compensation.kernel_params(), dtype=float)
    cp_rows = np.ascontiguousarray(cp, dtype=np.float64)  # for the compiled K.law_force
    comp_lo, comp_hi = -float(cp[1, K.FS]), float(cp[0, K.FS])
    s = float(form.s)
    has_comp = s != 0.0 and (np.any(form.gw != 0) or np.any(form.gy != 0))
    label_comp = has_comp and not get_structure(form.structure).merged

    ploop = plant_loop(P)
    n_samples = int(math.ceil(t_end * fs - 1e-9)) if t_end > 0 else 0
    zeno_dt = 1e-9 * max(1.0, t_end)
    # exact rest test for skipping a sample (rests() below)
    Ap, bp, cpl = ploop.A, ploop.b, ploop.c
    cb = float(cpl @ bp)
    lo_st, hi_st = ploop.stick_interval()[:2]
    tol_st = (max(100.0 * rtol, 1e-12) + 1e-9) * max(abs(lo_st), abs(hi_st), 1e-300)

    def rests(y: np.ndarray) -> bool:
        """True when the stuck plant provably stays at rest over the whole sample: F_eq (the
        thesis's Fex, [3.2], [3.9]) is strictly inside the stick interval and the projected
        stick field (I − b c/(c b)) A y vanishes, so y is an equilibrium of the stick mode
        under the held input (1-DOF plants; never true while, e.g., the flexible servo's link
        still moves)."""
        Ay = Ap @ y
        Feq = float(cpl @ Ay) / cb
        if not (lo_st + tol_st < Feq < hi_st - tol_st):
            return False
        r = Ay - bp * Feq
        return float(np.max(np.abs(r))) <= 1e-12 * (float(np.max(np.abs(Ay))) + 1e-300)

    engine_note = ""

    # ---- the discrete controller as one stacked linear map of [ξ; ỹ] -----------------------
    # rows: w, h (F̂ at w = 0), u_lin, z_obs (n_obs rows), Φ ξ + Γ_y ỹ (nξ rows)
    nv = nxi + m_ext
    Mbig = np.zeros((3 + n_obs + nxi, nv))
    Mbig[0, :nxi], Mbig[0, nxi:] = form.gw, form.gy
    Mbig[1, :nxi], Mbig[1, nxi:] = form.hw, form.hy
    Mbig[2, :nxi], Mbig[2, nxi:] = form.Nxi, form.Ny
    if nxi:
        Mbig[3:3 + n_obs, :nxi], Mbig[3:3 + n_obs, nxi:] = form.Dxi, form.Dy
        Mbig[3 + n_obs:, :nxi], Mbig[3 + n_obs:, nxi:] = dc.Phi, dc.Gamma_y
    Gu = dc.Gamma_u
    r_obs, r_xi = slice(3, 3 + n_obs), slice(3 + n_obs, 3 + n_obs + nxi)
    x = z0[:n].copy()
    y_prev = np.zeros(m_ext)

    def measure(xk: np.ndarray, k: int) -> np.ndarray:
        yk = Cm @ xk
        for i in pos_ch:
            q = qch[i]
            if q > 0.0:
                yk[i] = q * math.floor(yk[i] / q + 0.5)
        if use_diff and k > 0:
            for i, j in der_ch:
                yk[i] = (yk[j] - y_prev[j]) / T
        return yk

    yk = measure(x, 0)
    xi = form.xi0(z0[n:], yk) if nxi else np.zeros(0)
    u_buf = [0.0] * delay_samples
    us = np.empty(n_samples + 1)
    obs_hist = np.empty((n_samples + 1, n_obs))
    cm_hist = np.zeros(n_samples + 1, dtype=np.int64)

    # ---- output buffers (plant part per segment; observer columns filled in at the end) ----
    nz_cl = n + n_obs
    Tl: list[np.ndarray] = []
    Zl: list[np.ndarray] = []
    Fl: list[np.ndarray] = []
    Ml: list[np.ndarray] = []
    Kl: list[np.ndarray] = []       # sample index of every stored point
    ev_raw: list[tuple] = []        # (t, kind, plant z, from, to, sample index)
    status = K.ST_COMPLETED
    eng = None
    prev_sign = 0
    z_obs = np.zeros(n_obs)
    cm = 0
    k_done = 0                      # controller updates performed
    n_skipped = 0                   # samples over which the plant provably rested
    final_sample = n_samples > 0 and abs(n_samples / fs - t_end) <= 1e-12 * max(1.0, t_end)
    rest_code = np.array([10 * K.STICK, 10 * K.STICK], dtype=np.int64)
    for k in range(n_samples + 1):
        t_k = k / fs
        if k == n_samples and not (final_sample or n_samples == 0):
            break                   # t_end is not a sample instant: the last input stays held
        if k > 0:
            yk = measure(x, k)
        out = Mbig @ np.concatenate((xi, yk))
        Fh = 0.0
        w = 0.0
        if has_comp:
            w = float(out[0])
            if w != 0.0:
                Fh = K.law_force(cp_rows, w)
            else:
                Fh = min(max(float(out[1]), comp_lo), comp_hi)
        u_cmd = float(out[2]) + s * Fh
        if delay_samples:
            u_buf.append(u_cmd)
            u_app = u_buf.pop(0)
        else:
            u_app = u_cmd
        us[k] = u_app
        k_done = k + 1
        z_obs = out[r_obs]
        obs_hist[k] = z_obs
        sign = (1 if w > 0 else (2 if w < 0 else 3)) if label_comp else 0
        cm_hist[k] = sign
        if eng is not None and sign != prev_sign and prev_sign + sign == 3:
            ev_raw.append((t_k, K.EV_COMP_CROSSING, np.r_[x, 0.0], 10 * eng.fm + prev_sign,
                           10 * eng.fm + sign, k, True))
        cm = prev_sign = sign
        if k == n_samples:
            break                   # final sample at t_end: estimate recorded, nothing to hold
        xi_next = out[r_xi] + Gu * (u_app - s * Fh) if nxi else xi
        y_prev = yk
        t_next = min((k + 1) / fs, t_end)
        if eng is None:
            y0p = np.r_[x, u_app]
            if engine in ("auto", "kernel"):
                try:
                    eng = _KernelEngine(ploop, y0p, 0.0, rtol, atol, max_events, zeno_dt, T)
                    st_k, pts, evs = eng.advance(t_next)
                except Exception as exc:   # kernel API not the one this module knows
                    if engine == "kernel":
                        raise
                    engine_note = (f"compiled kernel not usable ({type(exc).__name__}: "
                                   f"{str(exc).splitlines()[0] if str(exc) else ''}); "
                                   "fell back to simulate() per sample")
                    eng = None
            if eng is None:
                eng = _SimulateEngine(ploop, y0p, 0.0, rtol, atol, max_events, zeno_dt, T)
                st_k, pts, evs = eng.advance(t_next)
        else:
            eng.set_input(u_app)
            if eng.fm == K.STICK and rests(eng.y):
                eng.skip_to(t_next)
                n_skipped += 1
                st_k, evs = K.ST_COMPLETED, ()
                yy = np.vstack((eng.y, eng.y))
                pts = ((np.array((t_k, t_next)), yy, np.zeros_like(yy), rest_code),)
            else:
                st_k, pts, evs = eng.advance(t_next)
        for (Tt, Zz, Ff, Mm) in pts:
            if len(Tt):
                Tl.append(Tt)
                Zl.append(Zz)
                Fl.append(Ff)
                Ml.append(Mm)
                Kl.append(np.full(len(Tt), k))
        for ev in evs:
            ev_raw.append(ev + (k, False))
        x = eng.y[:n].copy()
        xi = xi_next
        if st_k != K.ST_COMPLETED:
            status = st_k
            break
        if (k & 255) == 255 and time.perf_counter() - wall0 > max_wall_s:
            status = K.ST_WALL_TIME
            break

    fm_last = eng.fm if eng is not None else int(ploop.initial_mode(np.r_[x, us[0]]) // 10)
    if Tl:
        t_arr = np.concatenate(Tl)
        kk = np.concatenate(Kl)
        z_arr = np.empty((len(t_arr), nz_cl))
        z_arr[:, :n] = np.concatenate(Zl)[:, :n]
        z_arr[:, n:] = obs_hist[kk]
        f_arr = np.zeros((len(t_arr), nz_cl))
        f_arr[:, :n] = np.concatenate(Fl)[:, :n]
        m_arr = (np.concatenate(Ml).astype(np.int64) // 10) * 10 + cm_hist[kk]
    else:   # t_end = 0: the initial state only
        t_arr = np.array([0.0])
        z_arr = np.r_[x, z_obs].reshape(1, -1)
        f_arr = np.zeros((1, nz_cl))
        m_arr = np.array([10 * fm_last + cm], dtype=np.int64)
    events: list[Event] = []
    for (te, ke, ze, f0, f1, ks, at_sample) in ev_raw:
        c_new = cm_hist[ks]
        c_old = c_new if not at_sample else int(f0 % 10)
        events.append(Event(float(te), EventKind.from_code(ke), np.r_[ze[:n], obs_hist[ks]],
                            (int(f0) // 10) * 10 + c_old, (int(f1) // 10) * 10 + c_new))
    t_reached = float(t_arr[-1])
    final = np.r_[z_arr[-1, :n], z_obs] if status == K.ST_COMPLETED else z_arr[-1].copy()
    if not np.array_equal(final, z_arr[-1]):
        # the update of the final sample at t_end (stored twice, like every sample instant)
        t_arr = np.append(t_arr, t_reached)
        z_arr = np.vstack([z_arr, final])
        f_arr = np.vstack([f_arr, f_arr[-1:]])
        m_arr = np.append(m_arr, 10 * fm_last + cm)
    for a in (t_arr, z_arr, f_arr, m_arr, final):
        a.setflags(write=False)
    q_report = [float(qch[i]) for i in pos_ch]
    reg = {
        "name": "sampled-data: discrete controller with zero-order hold; plant friction exact "
                "(Filippov events, no regularisation)",
        "friction": "exact (set-valued, event-driven Filippov; no regularisation)",
        "sample_rate_hz": fs, "sample_time_s": T, "hold": "zero-order",
        "quantisation": q_report,
        "quantised_outputs": [form.channel_names[i] for i in pos_ch],
        "quantiser": "mid-tread, y_q = q*floor(y/q + 1/2)",
        "velocity_outputs": ({form.channel_names[i]: (f"backward difference of quantised "
                                                       f"{form.channel_names[j]}" if use_diff
                                                       else "exact sample")
                              for i, j in der_ch}),
        "delay_samples": int(delay_samples),
        "observer_discretisation": {"zoh": "exact ZOH (scipy.linalg.expm), inputs held",
                                    "tustin": "bilinear (Tustin), inputs held",
                                    "euler": "forward Euler"}[observer] if nxi else "none",
        "rtol": rtol, "atol": atol,
    }
    stats = {"samples": k_done, "t_reached": t_reached,
             "engine": eng.name if eng is not None else "none", "engine_note": engine_note,
             "samples_at_rest_skipped": n_skipped,
             "u": us[:k_done].copy(), "sample_times": np.arange(k_done) / fs,
             "wall_per_sample_us": (time.perf_counter() - wall0) / max(1, k_done) * 1e6}
    final_mode = int(m_arr[-1])
    return Trajectory(t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
                      final_mode=final_mode, status=SimStatus.from_code(status), method="sampled",
                      regularisation=reg, monodromy=None,
                      wall_time_s=time.perf_counter() - wall0, zdot=f_arr, stats=stats)
