"""Sampled-data simulation: discrete controller/observer, ZOH input, encoder quantisation, exact
friction (beyond the thesis; SPEC §6 laboratory set-up).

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

**p friction contacts** (SPEC §2 beyond the thesis; structures S1, S2, S3, S5): the
same form with q = p compensation rows, the equations of
:mod:`workbench.verify.simulation.assemble_multi` in discrete time.  w_k and F̂_k have one entry
per contact (F̂ⱼ(0) = clip(hⱼ·x̂), h = B_f⁺BN), u_k = N x̂_k + s·Γ·F̂_k with the allocation
Γ = B⁺B_f, and the observer x̂' = A x̂ + B u − s·B_f F̂ + L(y − C x̂) carries the part
Gc = BΓ − B_f of the compensation the actuator cannot apply (zero for one contact).  Between
samples the plant [x, u] is a p-contact :class:`~workbench.verify.simulation.loop.ClosedLoop`
resumed on its compiled kernel (:class:`~workbench.verify.simulation.multi.MultiRun`): exact
Filippov friction with a mode per contact, the joint stick solve, events and Zeno guards per
contact.  Events are :class:`~workbench.verify.simulation.multi.ContactEvent` (plant events of
a contact; ``comp_crossing`` of a contact's compensation input), mode codes
Σᵢ (10·fmᵢ + cmᵢ)·100ⁱ as for the continuous p-contact loop.  :func:`stack_sampled` samples two
decoupled systems together (several held inputs).  The sampled compensation cannot slide:
where the continuous loop holds ŵⱼ = 0 with Filippov's equivalent value of F̂ⱼ (a
``comp_slide`` event), the sampled one alternates between the branches from sample to sample
(one ``comp_crossing`` per sample) — what a sampled controller does; the plant still comes to
rest (test_sampled_multi.py).

The returned :class:`~workbench.verify.simulation.trajectory.Trajectory` has the closed-loop layout of
assemble.py (plant states, then observer states: x̂, or q̂̇ for S4).  The observer columns are
piecewise constant — the estimate computed at t_k is shown on [t_k, t_{k+1}) — and every sample
instant is stored twice (before and after the update), like an event.  Mode codes are
10·fm + cm with the plant's friction mode fm and cm the sign class of the held w_k (1 > 0, 2 < 0,
3 = 0; 0 without compensation and for S6).  Events: the plant's friction events (exact times
inside the samples) and one ``comp_crossing`` at every sample where w_k changes sign.

Performance: by default (``engine="auto"``) samples 1 … n run in one compiled loop, the
controller update and the plant's event loop between samples together, for one and for p
contacts (:mod:`workbench.verify.simulation._sampled_kernel`); ``engine="kernel"`` runs the
controller update in Python and resumes the compiled event loop with preallocated buffers
between samples (the call :func:`~workbench.verify.simulation.simulator.simulate` makes,
without its per-call set-up); ``benchmarks/bench_sampled.py`` measures the engines against each
other.  A sample over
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
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.linalg

from workbench.models.scenario import ResolvedScenario
from workbench.models.structures import get_structure

from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.assemble import state_names as _state_names
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory
from workbench.verify.simulation.simulator import MAX_POINTS

K = _kernels()            # the event loop and one-contact kernels, compiled ahead of time when built (aot.kernels)
KM = _kernels("units")    # the p-contact unit encoding, the same way
SK = _kernels("sampled")  # the compiled sampled-data driver, the same way

__all__ = ["simulate_sampled", "plant_loop", "controller_form", "discretise", "ControllerForm",
           "DiscreteCompensator", "CompensatorRun",
           "DiscreteController", "continuous_equivalent", "SampledSystem", "sampled_system",
           "stack_sampled", "OBSERVER_METHODS", "ENCODER_RESOLUTION", "LAB_SAMPLE_RATE"]

ENCODER_RESOLUTION = 3.835e-5
"""Encoder resolution of the laboratory arm [rad] (SPEC §6)."""
LAB_SAMPLE_RATE = 5000.0
#: the most samples one sampled-data run records: the input, observer state and mode of every
#: sample are kept (8·(r + n_obs + 1) bytes per sample); a longer run is refused up front, naming
#: ``t_end`` and the rate, instead of failing to allocate its record
MAX_SAMPLES = 20_000_000
"""Control sample rate of the laboratory set-up [Hz] (SPEC §6)."""
OBSERVER_METHODS = ("zoh", "tustin", "euler")


# =============================================================================================
# the plant with a held input
# =============================================================================================
def _held_input(A: np.ndarray, B: np.ndarray, Bf: np.ndarray,
                Ef: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """z_p = [x, u] with u̇ = 0: ([[A, B], [0, 0]], [B_f; 0], [E_f, 0]) for r held inputs."""
    A = np.asarray(A, dtype=float)
    n = A.shape[0]
    B = np.asarray(B, dtype=float).reshape(n, -1)
    Bf = np.asarray(Bf, dtype=float).reshape(n, -1)
    Ef = np.asarray(Ef, dtype=float).reshape(-1, n)
    r = B.shape[1]
    Aa = np.zeros((n + r, n + r))
    Aa[:n, :n] = A
    Aa[:n, n:] = B
    return Aa, np.vstack([Bf, np.zeros((r, Bf.shape[1]))]), np.hstack([Ef, np.zeros((Ef.shape[0], r))])


def _plant_names(plant: Any, n: int, r: int) -> tuple[str, ...]:
    names = tuple(getattr(plant, "state_names", ()) or ()) or tuple(f"x{i + 1}" for i in range(n))
    if len(names) != n:
        names = tuple(f"x{i + 1}" for i in range(n))
    return names + (("u (held)",) if r == 1 else tuple(f"u{j + 1} (held)" for j in range(r)))


def plant_loop(plant: Any) -> Any:
    """The plant alone with the held input as a constant state, z_p = [x, u], u̇ = 0.

    ż_p = [[A, B], [0, 0]] z_p − [B_f; 0]·F([E_f, 0]·z_p): between two samples this is the plant
    [6.9] under a zero-order-hold input, a loop without compensation that the exact Filippov
    engine integrates with its stick/slip events.

    Parameters
    ----------
    plant
        A :class:`~workbench.models.plant.NumericPlant` (A (n, n), B (n, 1), friction columns
        B_f (n, p), contact rows E_f (p, n), one friction law per contact).

    Returns
    -------
    ClosedLoop
        Of one contact (its 1-contact spelling) or of p > 1 contacts.
    """
    A = np.asarray(plant.A, dtype=float)
    n = A.shape[0]
    p = int(getattr(plant, "contacts", 1))
    Bf = plant.Bf if p > 1 else plant.B
    Ef = plant.Ef if p > 1 else plant.E
    Aa, Ba, Ea = _held_input(A, plant.B, Bf, Ef)
    names = _plant_names(plant, n, Aa.shape[0] - n)
    if p > 1:
        laws = np.array([law.kernel_params() for law in plant.frictions]).reshape(p, 2, 6)
        return _multi_plant_loop(Aa, Ba, Ea, laws, names)
    return ClosedLoop(A=Aa, b=Ba[:, 0], c=Ea[0], friction=plant.friction.kernel_params(),
                      state_names=names)


def _multi_plant_loop(Aa: np.ndarray, Ba: np.ndarray, Ea: np.ndarray, laws: np.ndarray,
                      names: tuple[str, ...]) -> Any:
    return ClosedLoop(A=Aa, B=Ba, C=Ea, frictions=laws, state_names=names)


# =============================================================================================
# the controller in the generic form
# =============================================================================================
@dataclass(frozen=True)
class ControllerForm:
    """A structure's controller/observer in continuous time, in the generic form of the module
    docstring (before discretisation), for r inputs and q compensation rows (q = p contacts, or
    one row for a structure without compensation).

    Attributes
    ----------
    structure
        The structure id (``workbench.models.structures.STRUCTURES``).
    Cm
        (m_ext, n) measured channels ỹ = Cm x (the plant outputs C, plus E for S6).
    deriv_of
        (m_ext,) int: −1 for a position-type channel (quantised), j ≥ 0 for a channel that is
        the time derivative of channel j (backward difference or exact, ``velocity_outputs``).
    Fo, Gu, Gy, Gc
        ξ' = Fo ξ + Gu·(u − s·Γ·F̂) + Gc·s·F̂ + Gy ỹ; shapes (nξ, nξ), (nξ, r), (nξ, m_ext),
        (nξ, q).  Gc = BΓ − B_f is the part of the compensation the actuator cannot apply
        (zero for one contact, where Γ = 1 and B_f = B; SPEC §2, p contacts).
    Nxi, Ny
        Linear control u_lin = Nxi·ξ + Ny·ỹ, shapes (r, nξ), (r, m_ext).
    alloc
        (r, q) Γ: u = u_lin + s·Γ·F̂ (the allocation B⁺B_f; [[1]] for one contact).
    s
        Compensation scale (0: none).
    gw, gy, hw, hy
        w = gw·ξ + gy·ỹ; F̂ⱼ(0) = clip(hwⱼ·ξ + hyⱼ·ỹ); shapes (q, nξ), (q, m_ext).
    Dxi, Dy
        Observer columns of the closed-loop state: z_obs = Dxi ξ + Dy ỹ.
    channel_names
        Names of the m_ext measured channels.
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
    alloc: np.ndarray = field(default_factory=lambda: np.ones((1, 1)))
    Gc: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        nxi = np.asarray(self.Fo).shape[0]
        m = np.asarray(self.Cm).shape[0]
        Nxi = np.asarray(self.Nxi, dtype=float).reshape(-1, nxi) if nxi else \
            np.zeros((max(1, np.asarray(self.Ny).size // max(m, 1)), 0))
        r = Nxi.shape[0]
        set_(self, "Nxi", Nxi)
        set_(self, "Ny", np.asarray(self.Ny, dtype=float).reshape(r, m))
        set_(self, "Gu", np.asarray(self.Gu, dtype=float).reshape(nxi, r))
        q = max(1, np.asarray(self.gy).size // max(m, 1))
        for key, width in (("gw", nxi), ("hw", nxi), ("gy", m), ("hy", m)):
            set_(self, key, np.asarray(getattr(self, key), dtype=float).reshape(q, width))
        set_(self, "alloc", np.asarray(self.alloc, dtype=float).reshape(r, q))
        set_(self, "Gc", np.zeros((nxi, q)) if self.Gc is None
             else np.asarray(self.Gc, dtype=float).reshape(nxi, q))

    @property
    def nxi(self) -> int:
        return self.Fo.shape[0]

    @property
    def m_ext(self) -> int:
        return self.Cm.shape[0]

    @property
    def r(self) -> int:
        """Number of inputs."""
        return self.Nxi.shape[0]

    @property
    def q(self) -> int:
        """Number of compensation rows."""
        return self.gw.shape[0]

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
        fills the form); for p > 1 contacts the compensation rows are those of
        :func:`workbench.verify.simulation.assemble_multi.multi_closed_loop`.
    """
    P = resolved.plant
    A, B, C, E = (np.asarray(M, dtype=float) for M in (P.A, P.B, P.C, P.E))
    m = C.shape[0]
    st = resolved.structure
    out_names = tuple(getattr(P, "output_names", ()) or ()) or tuple(f"y{i + 1}" for i in range(m))
    deriv = _derivative_channels(C, A)
    Cm = C.copy()
    p = int(getattr(P, "contacts", 1))
    extra_kw: dict[str, Any] = {}
    if p > 1:
        from workbench.verify.simulation.assemble_multi import compensation_columns

        Bf, Ef = np.asarray(P.Bf, dtype=float), np.asarray(P.Ef, dtype=float)
        kw, extra = get_structure(st).controller(A, B, C, Ef, resolved.gains, Bf=Bf)
        alloc, _, obs_cols = compensation_columns(B, Bf)
        extra_kw = {"alloc": alloc, "Gc": obs_cols if kw["Fo"].shape[0] else None}
    else:
        kw, extra = get_structure(st).controller(A, B, C, E, resolved.gains)
    if extra is not None:   # an extra measured channel (S6: the velocity, derivative of y1)
        name, row = extra
        Cm = np.vstack([C, np.asarray(row, dtype=float).reshape(1, -1)])
        deriv = np.r_[deriv, 0].astype(np.int64)
        out_names = out_names + (name,)
    return ControllerForm(structure=st, Cm=Cm, deriv_of=np.asarray(deriv, dtype=np.int64),
                          channel_names=out_names, **kw, **extra_kw)


def continuous_equivalent(form: ControllerForm, plant: Any) -> dict[str, np.ndarray]:
    """The continuous-time closed loop (T → 0, exact measurements) of a controller form.

    ż = A z − B·F(C z) + s·D·F̂(G z), F̂ⱼ(0) = clip(Hⱼ z): the layout of
    the :class:`~workbench.verify.simulation.loop.ClosedLoop` (``A``, ``B``, ``C``, ``D``,
    ``G``, ``H``), for one contact also ``b``, ``c``, ``d``, ``g``, ``h`` of assemble.py (SPEC §3).
    Used to check that the discrete controller implements the same equations.
    """
    A, B, C = (np.asarray(M, dtype=float) for M in (plant.A, plant.B, plant.C))
    n = A.shape[0]
    p = int(getattr(plant, "contacts", 1))
    Bf = np.asarray(plant.Bf if p > 1 else plant.B, dtype=float).reshape(n, -1)
    Ef = np.asarray(plant.Ef if p > 1 else plant.E, dtype=float).reshape(-1, n)
    B2 = B.reshape(n, -1)
    Cm = form.Cm
    nxi = form.nxi
    # in ξ coordinates: x' = A x − B_f F + B(Nξ ξ + Ny Cm x + sΓF̂);
    # ξ' = Fo ξ + Gu(Nξ ξ + Ny Cm x) + Gc sF̂ + Gy Cm x
    top = np.hstack([A + B2 @ form.Ny @ Cm, B2 @ form.Nxi])
    bot = np.hstack([form.Gu @ form.Ny @ Cm + form.Gy @ Cm,
                     form.Fo + form.Gu @ form.Nxi]) if nxi else np.zeros((0, n))
    Axi = np.vstack([top, bot])
    B_xi = np.vstack([Bf, np.zeros((nxi, Bf.shape[1]))])
    D_xi = np.vstack([B2 @ form.alloc, form.Gc])
    G_xi = np.hstack([form.gy @ Cm, form.gw])
    H_xi = np.hstack([form.hy @ Cm, form.hw])
    # change of coordinates z = T ξ-state: z_obs = Dξ ξ + Dy Cm x
    Tm = np.eye(n + nxi)
    if nxi:
        Tm[n:, :n] = form.Dy @ Cm
        Tm[n:, n:] = form.Dxi
    Ti = np.linalg.inv(Tm)
    out = {"A": Tm @ Axi @ Ti, "B": Tm @ B_xi, "C": np.hstack([Ef, np.zeros((Ef.shape[0], nxi))]),
           "D": Tm @ D_xi if get_structure(form.structure).compensated else np.zeros_like(D_xi),
           "G": G_xi @ Ti, "H": H_xi @ Ti}
    if out["B"].shape[1] == 1 and form.q == 1:
        out |= {k.lower(): out[k].reshape(-1) for k in ("B", "C", "D", "G", "H")}
    return out


@dataclass(frozen=True)
class DiscreteController:
    """A :class:`ControllerForm` discretised at sample time ``T`` [s] (``Phi``, ``Gamma_u``,
    ``Gamma_y``, ``Gamma_c``: ξ_{k+1} = Φ ξ_k + Γ_u v_k + Γ_y ỹ_k + Γ_c·s·F̂_k with the held
    v_k = u_k − s·Γ·F̂_k)."""

    form: ControllerForm
    T: float
    method: str
    Phi: np.ndarray
    Gamma_u: np.ndarray
    Gamma_y: np.ndarray
    Gamma_c: np.ndarray


def discretise(form: ControllerForm, T: float, method: str = "zoh") -> DiscreteController:
    """Discretise the controller state equation ξ' = Fo ξ + [Gu Gy Gc]·[v; ỹ; sF̂] with held
    inputs.

    ``"zoh"``: exact, one expm of [[Fo, G], [0, 0]]·T; ``"tustin"``: bilinear state transition
    with the held input, Γ = (I − Fo T/2)⁻¹ T G; ``"euler"``: forward Euler.
    """
    if method not in OBSERVER_METHODS:
        raise ValueError(f"observer: expected one of {', '.join(OBSERVER_METHODS)}, got {method!r}")
    nxi, r, m, q = form.nxi, form.r, form.m_ext, form.q
    with_c = bool(np.any(form.Gc != 0))   # zero for one contact: the form of the 1-contact loop
    G = np.hstack([form.Gu, form.Gy] + ([form.Gc] if with_c else []))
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
    c = np.ascontiguousarray
    return DiscreteController(form=form, T=float(T), method=method, Phi=Phi,
                              Gamma_u=c(Gam[:, :r]), Gamma_y=c(Gam[:, r:r + m]),
                              Gamma_c=c(Gam[:, r + m:]) if with_c else np.zeros((nxi, q)))


# =============================================================================================
# the sampled system: plant, controller form and compensation laws
# =============================================================================================
@dataclass(frozen=True)
class SampledSystem:
    """Everything :func:`simulate_sampled` needs: the plant ẋ = A x − B_f F(E_f x) + B u,
    y = C x, the controller form and the compensation laws.

    Attributes
    ----------
    A, B, C, Bf, Ef
        Plant matrices, shapes (n, n), (n, r), (m, n), (n, p), (p, n).
    frictions
        (p, 2, 6) kernel params of the contacts' laws.
    form
        The :class:`ControllerForm` (q = p compensation rows, or one without compensation).
    compensations
        (q, 2, 6) kernel params of the compensation laws F̂ⱼ.
    state_names
        Names of the closed-loop state [x, z_obs] (plant states, then the observer columns).
    merged
        S6: the compensation acts at the measured velocity (no separate compensation mode label).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    Bf: np.ndarray
    Ef: np.ndarray
    frictions: np.ndarray
    form: ControllerForm
    compensations: np.ndarray
    state_names: tuple[str, ...]
    merged: bool = False

    @property
    def n(self) -> int:
        """Number of plant states."""
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """Number of friction contacts."""
        return self.Bf.shape[1]

    def plant_loop(self) -> Any:
        """The plant with the held inputs (:func:`plant_loop`)."""
        Aa, Ba, Ea = _held_input(self.A, self.B, self.Bf, self.Ef)
        names = tuple(self.state_names[:self.n]) + _plant_names(None, 0, self.B.shape[1])
        if self.p == 1 and self.B.shape[1] == 1:
            return ClosedLoop(A=Aa, b=Ba[:, 0], c=Ea[0], friction=self.frictions[0], state_names=names)
        return _multi_plant_loop(Aa, Ba, Ea, self.frictions, names)


def sampled_system(resolved: ResolvedScenario) -> SampledSystem:
    """The :class:`SampledSystem` of a resolved scenario (any number of contacts; p > 1 for the
    structures with a p-contact form, ``assemble_multi.MULTI_STRUCTURES``)."""
    P = resolved.plant
    p = int(getattr(P, "contacts", 1))
    n = np.asarray(P.A).shape[0]
    laws = ([law.kernel_params() for law in P.frictions] if p > 1 else [P.friction.kernel_params()])
    comps = getattr(resolved, "compensations", ()) or (resolved.compensation,)
    form = controller_form(resolved)
    claws = np.array([c.kernel_params() for c in comps], dtype=float).reshape(-1, 2, 6)
    if claws.shape[0] != form.q:
        claws = np.repeat(claws[:1], form.q, axis=0)
    return SampledSystem(
        A=np.asarray(P.A, float), B=np.asarray(P.B, float).reshape(n, -1), C=np.asarray(P.C, float),
        Bf=np.asarray(P.Bf if p > 1 else P.B, float).reshape(n, -1),
        Ef=np.asarray(P.Ef if p > 1 else P.E, float).reshape(-1, n),
        frictions=np.array(laws, dtype=float).reshape(p, 2, 6), form=form, compensations=claws,
        state_names=tuple(_state_names(resolved.scenario)),
        merged=bool(get_structure(resolved.structure).merged))


def stack_sampled(a: SampledSystem, b: SampledSystem) -> SampledSystem:
    """Two decoupled sampled systems as one, sampled together (block-diagonal plants and
    controllers, the inputs of both held): e.g. a gantry whose two axes have their own
    controllers.  State layout [x_a, x_b, z_obs,a, z_obs,b].  Both must use the same
    compensation scale (or one of them none)."""
    from scipy.linalg import block_diag as bd

    fa, fb = a.form, b.form
    if fa.s and fb.s and fa.s != fb.s:
        raise ValueError("stack_sampled: the two systems have different compensation scales")
    if a.merged or b.merged:
        raise ValueError("stack_sampled: merged loops (S6) are not stacked")
    form = ControllerForm(
        structure=fa.structure, Cm=bd(fa.Cm, fb.Cm),
        deriv_of=np.r_[fa.deriv_of, np.where(fb.deriv_of >= 0, fb.deriv_of + fa.m_ext, -1)],
        Fo=bd(fa.Fo, fb.Fo), Gu=bd(fa.Gu, fb.Gu), Gy=bd(fa.Gy, fb.Gy), Nxi=bd(fa.Nxi, fb.Nxi),
        Ny=bd(fa.Ny, fb.Ny), s=fa.s or fb.s, gw=bd(fa.gw, fb.gw), gy=bd(fa.gy, fb.gy),
        hw=bd(fa.hw, fb.hw), hy=bd(fa.hy, fb.hy), Dxi=bd(fa.Dxi, fb.Dxi), Dy=bd(fa.Dy, fb.Dy),
        channel_names=fa.channel_names + fb.channel_names, alloc=bd(fa.alloc, fb.alloc),
        Gc=bd(fa.Gc, fb.Gc))
    na, nb = a.n, b.n
    names = (a.state_names[:na] + b.state_names[:nb] + a.state_names[na:] + b.state_names[nb:])
    return SampledSystem(A=bd(a.A, b.A), B=bd(a.B, b.B), C=bd(a.C, b.C), Bf=bd(a.Bf, b.Bf),
                         Ef=bd(a.Ef, b.Ef), frictions=np.concatenate([a.frictions, b.frictions]),
                         form=form, compensations=np.concatenate([a.compensations, b.compensations]),
                         state_names=names)


# =============================================================================================
# the discrete compensator: the one object the sampled loop runs and the exporter writes
# =============================================================================================
def _number(field_: str, value: Any, *, lo: float = 0.0, strict: bool = False,
            allow_inf: bool = False) -> float:
    """A real number ≥ lo (> lo with ``strict``), finite unless ``allow_inf``; else a one-line
    :class:`~workbench.errors.CompensatorError` naming the field."""
    from workbench.errors import CompensatorError

    ok = not isinstance(value, (bool, str)) and isinstance(value, (int, float, np.floating, np.integer))
    x = float(value) if ok else math.nan
    if not ok or math.isnan(x) or (math.isinf(x) and not allow_inf) or x < lo or (strict and x == lo):
        rel = ">" if strict else "≥"
        raise CompensatorError(f"{field_}: must be a {'' if allow_inf else 'finite '}number {rel} {lo:g}, "
                               f"got {value!r}")
    return x


@dataclass(frozen=True, eq=False)
class DiscreteCompensator:
    """The controller/observer and compensation of a design as it runs on the controller board:
    the generic form of the module docstring discretised at the sample period, with the
    encoder, the computation delay, the DAC and the saturation of the command.

    One object for three uses: :func:`simulate_sampled` runs it against the exact Filippov
    plant, :meth:`runner` gives its per-sample update in Python (the reference of the firmware
    step), and :mod:`workbench.firmware` writes it as a C99 module.  Build it with
    :meth:`from_design` (a scenario and its gains) or :meth:`from_system`.

    Per sample k (t_k = k·T), given the readings y_k of the m_ext measured channels:

    1. ỹ_k: position channels as read (the encoder gives q·⌊y/q + ½⌋), derivative channels the
       backward difference (ỹ_j,k − ỹ_j,k−1)/T (``velocity_outputs="difference"``; at k = 0
       the initial velocity given to :meth:`CompensatorRun.reset`) or as read (``"exact"``);
    2. w_k = g_ξ ξ_k + g_y ỹ_k; F̂_k = F̂(w_k), at w_k = 0 clip(h_ξ ξ_k + h_y ỹ_k, rest interval) [6.11];
    3. u_cmd = N_ξ ξ_k + N_y ỹ_k + s·Γ·F̂_k [6.10];
       DAC: u_q = δ·⌊u_cmd/δ + ½⌋ (δ = ``dac_step``, 0: none); saturation: clip(u_q, ±u_max);
    4. the command computed d = ``delay_samples`` samples earlier is applied (zero before the
       first one arrives) and held until t_{k+1};
    5. ξ_{k+1} = Φ ξ_k + Γ_u (u_applied − s·Γ·F̂_k) + Γ_y ỹ_k + Γ_c s F̂_k.

    Attributes
    ----------
    system
        The :class:`SampledSystem`: plant (for simulation), :class:`ControllerForm` and
        compensation laws F̂ⱼ ((q, 2, 6) kernel rows, ``workbench.models.friction``).
    T
        Sample period [s].
    discretization
        ``"zoh"`` (exact, inputs held), ``"tustin"`` or ``"euler"`` (:func:`discretise`).
    Phi, Gamma_u, Gamma_y, Gamma_c
        The discrete controller state equation (step 5).
    encoder_step
        (m_ext,) quantisation step of every measured channel [rad or m]; 0 for a channel that is
        not quantised (derivative channels always 0).
    dac_step
        Resolution of the command [N·m or N] (0: a continuous-valued command).
    saturation
        Largest magnitude of the command [N·m or N] (``inf``: none).
    delay_samples
        Computation/transport delay d ≥ 0 in samples.
    velocity_outputs
        ``"difference"`` or ``"exact"`` (step 1).

    Examples
    --------
    >>> from workbench.verify.simulation.sampled import DiscreteCompensator
    >>> dc = DiscreteCompensator.from_design("thesis-6.5-rotating-arm", rate=5000.0,
    ...                                      encoder_step=3.835e-5)
    >>> dc.rate, dc.form.nxi, dc.discretization
    (5000.0, 2, 'zoh')
    """

    system: SampledSystem
    T: float
    discretization: str
    Phi: np.ndarray
    Gamma_u: np.ndarray
    Gamma_y: np.ndarray
    Gamma_c: np.ndarray
    encoder_step: np.ndarray
    dac_step: float = 0.0
    saturation: float = math.inf
    delay_samples: int = 0
    velocity_outputs: str = "difference"

    # ---------------------------------------------------------------- construction
    @classmethod
    def from_system(cls, system: SampledSystem, rate: float, *, discretization: str = "zoh",
                    encoder_step: float | Sequence[float] = 0.0, dac_step: float = 0.0,
                    saturation: float = math.inf, delay_samples: int = 0,
                    velocity_outputs: str = "difference") -> DiscreteCompensator:
        """Discretise a :class:`SampledSystem`'s controller at ``rate`` [Hz] (> 0).

        ``encoder_step``: one step for every position channel or one per plant output [rad or
        m], ≥ 0.  Every bad value raises :class:`~workbench.errors.CompensatorError` naming the
        field.
        """
        from workbench.errors import CompensatorError

        fs = _number("rate", rate, strict=True)
        if discretization not in OBSERVER_METHODS:
            raise CompensatorError(f"discretization: expected one of {', '.join(OBSERVER_METHODS)}, "
                                   f"got {discretization!r}")
        if velocity_outputs not in ("difference", "exact"):
            raise CompensatorError(f"velocity_outputs: expected 'difference' or 'exact', got "
                                   f"{velocity_outputs!r}")
        if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)) \
                or delay_samples < 0:
            raise CompensatorError(f"delay_samples: must be an integer ≥ 0, got {delay_samples!r}")
        dac = _number("dac_step", dac_step)
        sat = _number("saturation", saturation, strict=True, allow_inf=True)
        form = system.form
        m_ext, m_plant = form.m_ext, system.C.shape[0]
        try:
            qarr = np.asarray(encoder_step, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise CompensatorError(f"encoder_step: must be a number ≥ 0 or one per output, got "
                                   f"{encoder_step!r}") from None
        if isinstance(encoder_step, (str, bool)) or not np.all(np.isfinite(qarr)) or np.any(qarr < 0):
            raise CompensatorError(f"encoder_step: must be finite numbers ≥ 0, got {encoder_step!r}")
        if qarr.size == 1:
            qch = np.full(m_ext, float(qarr[0]))
        elif qarr.size == m_plant:
            qch = np.r_[qarr, np.zeros(m_ext - m_plant)]
        else:
            raise CompensatorError(f"encoder_step: expected one number or {m_plant} (one per output), "
                                   f"got {qarr.size}")
        qch = np.where(form.deriv_of < 0, qch, 0.0)
        qch.setflags(write=False)
        d = discretise(form, 1.0 / fs, discretization)
        return cls(system=system, T=1.0 / fs, discretization=discretization, Phi=d.Phi,
                   Gamma_u=d.Gamma_u, Gamma_y=d.Gamma_y, Gamma_c=d.Gamma_c, encoder_step=qch,
                   dac_step=dac, saturation=sat, delay_samples=int(delay_samples),
                   velocity_outputs=velocity_outputs)

    @classmethod
    def from_design(cls, scenario: Any, gains: Any = None, *, rate: float,
                    overrides: Any = None, **options: Any) -> DiscreteCompensator:
        """The compensator of a scenario with its gains (or ``gains`` replacing them).

        Parameters
        ----------
        scenario
            A built-in scenario name / TOML path, a :class:`~workbench.models.scenario.Scenario`
            or a resolved scenario (then ``gains`` and ``overrides`` must be None).  Any number
            of contacts (the p-contact form for the structures that have one).
        gains
            Gains replacing the scenario's (a mapping, e.g. from a gain set:
            ``workbench.pipeline.gains_from_gainset``).
        rate
            Sample rate [Hz].
        overrides
            Design or plant parameter values.
        **options
            ``discretization``, ``encoder_step``, ``dac_step``, ``saturation``,
            ``delay_samples``, ``velocity_outputs`` (:meth:`from_system`).
        """
        from workbench.models.scenario import ResolvedScenario, Scenario, load_scenario

        if isinstance(scenario, ResolvedScenario):
            res = scenario
        else:
            sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
            res = sc.resolve(dict(overrides or {}), gains=gains)
        return cls.from_system(sampled_system(res), rate, **options)

    # ---------------------------------------------------------------- derived quantities
    @property
    def form(self) -> ControllerForm:
        """The continuous-time controller form."""
        return self.system.form

    @property
    def rate(self) -> float:
        """Sample rate 1/T [Hz]."""
        return 1.0 / self.T

    @property
    def n_obs(self) -> int:
        """Number of observer columns of the closed-loop state."""
        return len(self.system.state_names) - self.system.n

    @property
    def acts(self) -> tuple[bool, ...]:
        """Per compensation row: whether it acts (nonzero scale, velocity row and law)."""
        f, cps = self.form, self.system.compensations
        return tuple(f.s != 0.0 and bool(np.any(f.gw[j] != 0) or np.any(f.gy[j] != 0))
                     and bool(np.any(cps[j][:, [K.FC, K.FS, K.FV]] != 0)) for j in range(f.q))

    @property
    def rest_interval(self) -> tuple[np.ndarray, np.ndarray]:
        """(lo, hi) of every compensation row's value at w = 0 [6.11]: (−F̂s⁻, F̂s⁺)."""
        cps = self.system.compensations
        return -cps[:, 1, K.FS].copy(), cps[:, 0, K.FS].copy()

    def stacked(self) -> np.ndarray:
        """The per-sample linear map of [ξ; ỹ] as one matrix; rows w (q), h (q), u_lin (r),
        z_obs (n_obs), Φ ξ + Γ_y ỹ (nξ)."""
        f = self.form
        nxi, q, r = f.nxi, f.q, f.r
        n_obs = self.n_obs
        o = 2 * q + r
        M = np.zeros((o + n_obs + nxi, nxi + f.m_ext))
        M[:q, :nxi], M[:q, nxi:] = f.gw, f.gy
        M[q:2 * q, :nxi], M[q:2 * q, nxi:] = f.hw, f.hy
        M[2 * q:o, :nxi], M[2 * q:o, nxi:] = f.Nxi, f.Ny
        if nxi:
            M[o:o + n_obs, :nxi], M[o:o + n_obs, nxi:] = f.Dxi, f.Dy
            M[o + n_obs:, :nxi], M[o + n_obs:, nxi:] = self.Phi, self.Gamma_y
        return M

    def measure(self, x: np.ndarray) -> np.ndarray:
        """The sensors at a sample: ỹ = Cm x with every quantised channel read by a mid-tread
        encoder, y_q = q·⌊y/q + ½⌋ (derivative channels exact: the controller differences them)."""
        y = self.form.Cm @ np.asarray(x, dtype=float)
        for i, qi in enumerate(self.encoder_step):
            if qi > 0.0:
                y[i] = qi * math.floor(y[i] / qi + 0.5)
        return y

    def runner(self) -> CompensatorRun:
        """A fresh per-sample update (the Python reference of the firmware step)."""
        return CompensatorRun(self)

    def describe(self) -> dict[str, Any]:
        """JSON-ready description of the sampling set-up."""
        f = self.form
        return {"sample_rate_hz": self.rate, "sample_time_s": self.T,
                "discretization": self.discretization, "delay_samples": self.delay_samples,
                "encoder_step": [float(self.encoder_step[i]) for i in range(f.m_ext) if f.deriv_of[i] < 0],
                "quantised_outputs": [f.channel_names[i] for i in range(f.m_ext) if f.deriv_of[i] < 0],
                "dac_step": self.dac_step,
                "saturation": None if math.isinf(self.saturation) else self.saturation,
                "velocity_outputs": self.velocity_outputs}


class CompensatorRun:
    """The per-sample update of a :class:`DiscreteCompensator` (steps 1–5 of its docstring):
    the Python reference that the exported C step reproduces.

    Call :meth:`reset` once with the first readings and the observer's initial estimate, then
    :meth:`step` once per sample.  After each step ``w`` (the velocities at which F̂ was
    evaluated, 0 for a row that does not act), ``F_hat``, ``u_cmd`` (before the delay) and
    ``z_obs`` (the observer columns of the closed-loop state at this sample) describe it.

    Examples
    --------
    >>> from workbench.verify.simulation.sampled import DiscreteCompensator
    >>> dc = DiscreteCompensator.from_design("thesis-6.5-rotating-arm", rate=5000.0)
    >>> run = dc.runner(); run.reset(dc.measure([0.1, 0.0]), [0.0, 0.0])
    >>> u = run.step(dc.measure([0.1, 0.0])); u.shape
    (1,)
    """

    def __init__(self, comp: DiscreteCompensator) -> None:
        f = comp.form
        self.comp = comp
        self.M = comp.stacked()
        self.nxi, self.q, self.r = f.nxi, f.q, f.r
        self.n_obs = comp.n_obs
        o = 2 * self.q + self.r
        self._ru = slice(2 * self.q, o)
        self._robs = slice(o, o + self.n_obs)
        self._rxi = slice(o + self.n_obs, o + self.n_obs + self.nxi)
        self.cps = np.ascontiguousarray(comp.system.compensations, dtype=np.float64)
        self.lo, self.hi = comp.rest_interval
        self.acts = comp.acts
        self.has_comp = any(self.acts)
        self.s = float(f.s)
        self.alloc = f.alloc
        self.with_c = bool(np.any(comp.Gamma_c != 0))
        self.der = [(i, int(f.deriv_of[i])) for i in range(f.m_ext) if f.deriv_of[i] >= 0]
        self.diff = comp.velocity_outputs == "difference"
        self.T = comp.T
        self.dac, self.sat = comp.dac_step, comp.saturation
        self.reset(np.zeros(f.m_ext), np.zeros(self.n_obs))

    def reset(self, y0: Any, z_obs0: Any) -> None:
        """Start: ξ_0 displays the observer estimate ``z_obs0`` given the first readings ``y0``
        (m_ext entries; a derivative channel's entry is the initial velocity)."""
        y0 = np.asarray(y0, dtype=float).reshape(-1)
        self.xi = self.comp.form.xi0(z_obs0, y0) if self.nxi else np.zeros(0)
        self.k = 0
        self.y_prev = y0.copy()
        self.u_buf = [np.zeros(self.r) for _ in range(self.comp.delay_samples)]
        self.w = np.zeros(self.q)
        self.F_hat = np.zeros(self.q)
        self.u_cmd = np.zeros(self.r)
        self.z_obs = np.asarray(z_obs0, dtype=float).copy()

    def step(self, y: Any) -> np.ndarray:
        """One sample: the readings ``y`` (m_ext; derivative channels ignored after the first
        sample with ``velocity_outputs="difference"``) → the command applied until the next
        sample (r entries)."""
        yk = np.array(y, dtype=float).reshape(-1)
        if self.diff and self.k > 0:
            for i, j in self.der:
                yk[i] = (yk[j] - self.y_prev[j]) / self.T
        out = self.M @ np.concatenate((self.xi, yk))
        q = self.q
        Fh = self.F_hat
        for j in range(q):
            w = float(out[j]) if self.acts[j] else 0.0
            self.w[j] = w
            if not self.acts[j]:
                Fh[j] = 0.0
            elif w != 0.0:
                Fh[j] = K.law_force(self.cps[j], w)
            else:
                Fh[j] = min(max(float(out[q + j]), self.lo[j]), self.hi[j])
        sF = self.s * Fh
        u = out[self._ru] + self.alloc @ sF if self.has_comp else out[self._ru].copy()
        if self.dac > 0.0:
            u = self.dac * np.floor(u / self.dac + 0.5)
        if self.sat < math.inf:
            u = np.clip(u, -self.sat, self.sat)
        self.u_cmd = u
        if self.u_buf:
            self.u_buf.append(u)
            u_app = self.u_buf.pop(0)
        else:
            u_app = u
        self.z_obs = out[self._robs]
        if self.nxi:
            xi = out[self._rxi] + self.comp.Gamma_u @ (u_app - self.alloc @ sF if self.has_comp else u_app)
            if self.with_c:
                xi = xi + self.comp.Gamma_c @ sF
            self.xi = xi
        self.y_prev = yk
        self.k += 1
        return u_app


# =============================================================================================
# plant engines (between two samples)
# =============================================================================================
def _kernel_args(loop: ClosedLoop, rtol: float, atol: float, z_scale: float) -> tuple:
    """The leading argument of the kernel calls, exactly as simulate() builds it: ``(P,)``, the
    packed array (packed once here, so the compiled loop is the one simulate() uses — no second
    compilation of an unpacking entry point)."""
    return (loop.packed(method=K.METHOD_EXACT, rtol=rtol, atol=atol, z_scale=z_scale),)


def _rest_band(lo: Any, hi: Any, rtol: float) -> Any:
    """Margin inside a stick interval [lo, hi] (scalars or arrays) that a sticking force must
    keep for the sample-rest tests: the kernels' force tolerance max(100·rtol, 1e−12) plus
    1e−9, relative to max(|lo|, |hi|)."""
    return (max(100.0 * rtol, 1e-12) + 1e-9) * np.maximum(np.maximum(np.abs(lo), np.abs(hi)),
                                                           1e-300)


def _rest_params(loop: ClosedLoop, rtol: float) -> tuple:
    """(A, b, c, c·b, lo, hi, tol) of the rest test :func:`_one_contact_rest_test`."""
    Ap, bp, cpl = loop.A, loop.b, loop.c
    cb = float(cpl @ bp)
    lo_st, hi_st = loop.stick_interval()[:2]
    return Ap, bp, cpl, cb, float(lo_st), float(hi_st), float(_rest_band(lo_st, hi_st, rtol))


def _one_contact_rest_test(loop: ClosedLoop, rtol: float):
    """``rests(y)``: True when the stuck plant provably stays at rest over the whole sample:
    F_eq (the thesis's Fex, [3.2], [3.9]) is strictly inside the stick interval and the
    projected stick field (I − b c/(c b)) A y vanishes, so y is an equilibrium of the stick mode
    under the held input (1-DOF plants; never true while, e.g., the flexible servo's link still
    moves)."""
    Ap, bp, cpl, cb, lo_st, hi_st, tol_st = _rest_params(loop, rtol)

    def rests(y: np.ndarray) -> bool:
        Ay = Ap @ y
        Feq = float(cpl @ Ay) / cb
        if not (lo_st + tol_st < Feq < hi_st - tol_st):
            return False
        r = Ay - bp * Feq
        return float(np.max(np.abs(r))) <= 1e-12 * (float(np.max(np.abs(Ay))) + 1e-300)

    return rests


class _ChunkEngine:
    """What both compiled plant engines share: :meth:`advance` resumes the compiled event loop
    chunk by chunk up to the next sample instant.  A subclass gives the loop's state arrays
    (``_st``: time, step size; ``_started``: where the ist flag "segment start stored" lives) and
    one chunk (:meth:`_chunk`)."""

    _st: np.ndarray
    _ist: np.ndarray
    _started: int

    @property
    def t(self) -> float:
        return float(self._st[0])

    def _chunk(self, t1: float, pts: list, evs: list) -> int:   # pragma: no cover - abstract
        raise NotImplementedError

    def advance(self, t1: float):
        """Integrate to t1; returns (status, [(T, Z, F, M)], [(t, kind, z, from, to, contact)])."""
        self._ist[self._started] = 0       # store the segment start (after the input update)
        if self._st[1] < 1e-6 * (t1 - self._st[0]):
            # a step that just reached the previous sample instant can leave a tiny carried
            # step size; 0 makes the kernel re-estimate it
            self._st[1] = 0.0
        pts: list = []
        evs: list = []
        while True:
            status = self._chunk(t1, pts, evs)
            if status != K.ST_CONTINUE:
                return int(status), pts, evs


class _KernelEngine(_ChunkEngine):
    """Resumes the compiled event loop ``_event_loop.run_chunk`` between samples (the call simulate() makes, with
    preallocated buffers)."""

    name = "kernel"
    _CAP = 96

    def __init__(self, loop: ClosedLoop, y0: np.ndarray, t0: float, rtol: float, atol: float,
                 max_events: int, zeno_dt: float, hmax: float) -> None:
        self.nz = nz = loop.nz
        self.args = _kernel_args(loop, rtol, atol, float(np.max(np.abs(y0))))
        self.rtol, self.atol = float(rtol), float(atol)
        self.y = np.array(y0, dtype=float)
        self.st = np.array([float(t0), 0.0])
        self.ist = np.zeros(K.NIST, dtype=np.int64)
        fm, cm = K.initial_modes_p(self.y, *self.args)[:2]
        self.modes = np.array([fm, cm], dtype=np.int64)
        self.ring = np.zeros((K.ZENO_RINGS, K.ZENO_RING + 1))   # one Zeno ring per unit
        self.zt_last = np.full(K.ZENO_RINGS, -np.inf)
        self.max_events, self.zeno_dt, self.hmax = int(max_events), float(zeno_dt), float(hmax)
        self._rests = _one_contact_rest_test(loop, rtol)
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
        self._st, self._ist, self._started = self.st, self.ist, K.I_STARTED

    @property
    def code(self) -> int:
        """Plant mode code 10·fm (no compensation digit)."""
        return 10 * int(self.modes[0])

    def set_input(self, u: np.ndarray) -> None:
        self.y[self.nz - 1] = u[0]

    def rests(self) -> bool:
        return int(self.modes[0]) == K.STICK and self._rests(self.y)

    def skip_to(self, t1: float) -> None:
        """The plant rests (checked by the caller): only time advances."""
        self.st[0] = t1

    def _chunk(self, t1: float, pts: list, evs: list) -> int:
        status, n_p, n_e = K.run_chunk(
            *self.args, self.y, self.modes, self.st, self.ist, self.ring, self.zt_last,
            t1, self.rtol, self.atol, None, 1 << 40, 20_000, self.max_events,
            self.zeno_dt, self.hmax, self.T_out, self.Z_out, self.F_out, self.M_out,
            self.E_t, self.E_kind, self.E_z, self.E_from, self.E_to, None)
        pts.append((self.T_out[:n_p].copy(), self.Z_out[:n_p].copy(),
                    self.F_out[:n_p].copy(), self.M_out[:n_p].copy()))
        for i in range(n_e):
            evs.append((float(self.E_t[i]), int(self.E_kind[i]), self.E_z[i].copy(),
                        int(self.E_from[i]), int(self.E_to[i]), 0))
        return status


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
        self._rests = _one_contact_rest_test(loop, rtol)

    @property
    def code(self) -> int:
        return 10 * self._fm

    def set_input(self, u: np.ndarray) -> None:
        self.y[self.nz - 1] = u[0]

    def rests(self) -> bool:
        return self._fm == K.STICK and self._rests(self.y)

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
        evs = [(e.t, K.EVENT_NAMES.index(e.kind), np.array(e.z), e.from_mode, e.to_mode, 0)
               for e in tr.events]
        return status, [(np.array(tr.t), np.array(tr.z), np.array(tr.zdot), np.array(tr.modes))], evs


class _MultiEngine(_ChunkEngine):
    """p contacts (or several held inputs): resumes a
    :class:`~workbench.verify.simulation.multi.MultiRun` of the plant loop between samples."""

    name = "kernel (p contacts)"

    def __init__(self, loop: Any, y0: np.ndarray, t0: float, rtol: float, atol: float,
                 max_events: int, zeno_dt: float, hmax: float) -> None:
        from workbench.verify.simulation.multi import MultiRun

        self.loop = loop
        self.nz = loop.nz
        self.run = MultiRun(loop, y0, t0=t0, rtol=rtol, atol=atol, max_events=max_events,
                            zeno_dt=zeno_dt, h_max=hmax, z_scale=float(np.max(np.abs(y0))),
                            cap_points=96, cap_events=32)
        UP = self.run.data[7]
        self._fil = np.flatnonzero(UP[:, KM.UP_TYPE] == KM.FIL)
        lo, hi = UP[:, KM.UP_LO], UP[:, KM.UP_HI]
        self._lo, self._hi = lo, hi
        self._tol = _rest_band(lo, hi, rtol)
        U = UP.shape[0]
        self._W = np.zeros((U + 4, max(U, loop.nz, 1)))
        self._idx = np.empty(U, dtype=np.int64)
        self._f = np.empty(loop.nz)
        self._st, self._ist, self._started = self.run.st, self.run.ist, 1

    @property
    def y(self) -> np.ndarray:
        return self.run.y

    @property
    def code(self) -> int:
        return self.run.code

    def set_input(self, u: np.ndarray) -> None:
        r = len(u)
        self.run.y[self.loop.nz - r:] = u

    def rests(self) -> bool:
        """All frictional contacts held, their joint stick forces strictly inside the stick
        intervals and the field of the stick mode zero: the plant is an equilibrium under the
        held input (the p-contact form of :func:`_one_contact_rest_test`)."""
        run = self.run
        if self._fil.size == 0 or np.any(run.modes[self._fil] != KM.HELD):
            return False
        y = run.y
        KM.rhs_p(y, run.modes, False, run.P, self._f, self._W, self._idx)
        phi = self._W[0, :len(run.modes)]
        f = self._fil
        if not np.all((self._lo[f] + self._tol[f] < phi[f]) & (phi[f] < self._hi[f] - self._tol[f])):
            return False
        Ay = self.loop.A @ y
        return float(np.max(np.abs(self._f))) <= 1e-12 * (float(np.max(np.abs(Ay))) + 1e-300)

    def skip_to(self, t1: float) -> None:
        self.run.skip_to(t1)

    def _chunk(self, t1: float, pts: list, evs: list) -> int:
        status, P, E = self.run.chunk(t1)
        pts.append(P)
        for et, ek, ez, ef, eto, eu in zip(*E):
            evs.append((float(et), int(ek), ez, int(ef), int(eto), int(eu)))
        return status


def _plant_digits(code: Any, p: int) -> Any:
    """The friction digits 10·fmᵢ of a mode code Σᵢ (10·fmᵢ + cmᵢ)·100ⁱ (compensation digits
    cleared); works on ints and integer arrays."""
    out = code * 0
    for i in range(p):
        out = out + ((code // 100 ** i) % 100 // 10 * 10) * 100 ** i
    return out


# =============================================================================================
# the simulation
# =============================================================================================
def _run_compiled(comp, ctrl, eng, ploop, system, prev, label, cm_hist, us, obs_hist, n_samples,
                  final_sample, t_end, rtol, atol, max_events, zeno_dt, T, Tl, Zl, Fl, Ml, Kl, ev_raw,
                  n_skipped, wall0, max_wall_s):
    """Samples 1 … n of :func:`simulate_sampled` in the compiled driver
    (:func:`workbench.verify.simulation._sampled_kernel.sampled_block`), in blocks; appends to
    the caller's point and event lists like the Python loop.  Returns (status, samples done,
    samples skipped at rest, last mode digit, last observer columns, plant state)."""
    f = comp.form
    n, m, r = system.n, f.m_ext, f.r
    nz = eng.nz
    der = [(i, int(f.deriv_of[i])) for i in range(m) if f.deriv_of[i] >= 0]
    der_i = np.array([a for a, _ in der], dtype=np.int64)
    der_j = np.array([b for _, b in der], dtype=np.int64)
    d = comp.delay_samples
    u_line = np.array([np.asarray(u, dtype=float).reshape(r) for u in ctrl.u_buf]).reshape(d, r)
    ctl = np.array([0, ctrl.k], dtype=np.int64)
    if isinstance(eng, _MultiEngine):
        run = eng.run
        lead = (run.P, run.y, run.modes, run.st, run.ist, run.ring, run.zt_last, run.rtol, run.atol,
                run.max_events, run.zeno_dt, run.h_max, *run._pts, *run._evs, int(ploop.p))
        Ap = np.ascontiguousarray(ploop.A, dtype=float)
        bp, cpl, cb = np.zeros(nz), np.zeros(nz), 1.0
        lo_st, hi_st, tol_st = (np.ascontiguousarray(a, dtype=float) for a in (eng._lo, eng._hi, eng._tol))
    else:
        lead = (*eng.args, eng.y, eng.modes, eng.st, eng.ist, eng.ring, eng.zt_last, eng.rtol, eng.atol,
                eng.max_events, eng.zeno_dt, eng.hmax, eng.T_out, eng.Z_out, eng.F_out, eng.M_out,
                eng.E_t, eng.E_kind, eng.E_z, eng.E_from, eng.E_to, None, 1)
        Ap, bp, cpl, cb, lo_st, hi_st, tol_st = _rest_params(ploop, rtol)
        Ap, bp, cpl = (np.ascontiguousarray(a, dtype=float) for a in (Ap, bp, cpl))
    capP, capE = 1 << 16, 1 << 13
    PT, PZ, PF = np.empty(capP), np.empty((capP, nz)), np.empty((capP, nz))
    PM, PK = np.empty(capP, dtype=np.int64), np.empty(capP, dtype=np.int64)
    ET, EK, EZ = np.empty(capE), np.empty(capE, dtype=np.int64), np.empty((capE, nz))
    EF0, EF1, EKS, EU = (np.empty(capE, dtype=np.int64) for _ in range(4))
    EAT, ECold = np.empty(capE, dtype=np.int64), np.empty(capE, dtype=np.int64)
    counts = np.zeros(6, dtype=np.int64)
    xi = np.array(ctrl.xi, dtype=float)
    y_prev = np.array(ctrl.y_prev, dtype=float)
    prev_a = np.array(prev, dtype=np.int64)
    cm_prev = np.array([cm_hist[0]], dtype=np.int64)
    args_c = (np.ascontiguousarray(f.Cm, dtype=float), np.ascontiguousarray(comp.encoder_step, dtype=float),
              der_i, der_j, comp.velocity_outputs == "difference", float(T), float(comp.rate), float(t_end),
              int(n_samples))
    lo, hi = comp.rest_interval
    args_k = (np.ascontiguousarray(ctrl.M), f.nxi, comp.n_obs, np.array(ctrl.acts, dtype=np.bool_),
              ctrl.cps, np.ascontiguousarray(lo), np.ascontiguousarray(hi), float(f.s),
              np.ascontiguousarray(f.alloc, dtype=float), np.ascontiguousarray(comp.Gamma_u, dtype=float),
              np.ascontiguousarray(comp.Gamma_c, dtype=float), bool(np.any(comp.Gamma_c != 0)),
              float(comp.dac_step), float(comp.saturation))
    k, status = 1, K.ST_COMPLETED
    last = n_samples if final_sample or n_samples == 0 else n_samples - 1
    while k <= last:
        k1 = min(last + 1, k + 4096)
        counts[0] = counts[1] = 0
        k = int(SK.sampled_block(
            *lead, *args_c, k, k1, *args_k, xi, y_prev, u_line, ctl,
            np.array(label, dtype=np.bool_), prev_a, cm_prev, Ap, bp, cpl, cb, lo_st, hi_st, tol_st,
            us, obs_hist, cm_hist, PT, PZ, PF, PM, PK, ET, EK, EZ, EF0, EF1, EKS, EAT, EU, ECold, counts))
        npt, nev = int(counts[0]), int(counts[1])
        if counts[3] == -2:
            raise RuntimeError("compiled sampled driver: output buffers full inside one sample")
        if npt:
            Tl.append(PT[:npt].copy())
            Zl.append(PZ[:npt].copy())
            Fl.append(PF[:npt].copy())
            Ml.append(PM[:npt].copy())
            Kl.append(PK[:npt].copy())
            n_stored = sum(len(a) for a in Tl)
            while n_stored > MAX_POINTS:   # a block adds thousands of samples' points at once
                left = _thin_record((Tl, Zl, Fl, Ml, Kl))
                if left >= n_stored:
                    break
                n_stored = left
        for e in range(nev):
            ks = int(EKS[e])
            if EAT[e] >= 0:   # compensation crossing at a sample instant
                ev_raw.append((float(ET[e]), int(EK[e]), EZ[e].copy(), int(EF0[e]), int(EF1[e]), ks, True,
                               int(EAT[e]), int(ECold[e]), None))
            else:
                ev_raw.append((float(ET[e]), int(EK[e]), EZ[e].copy(), int(EF0[e]), int(EF1[e]), ks, False,
                               int(EU[e]), int(ECold[e]), int(ECold[e])))
        if counts[3] > 0 and counts[3] != K.ST_COMPLETED:
            status = int(counts[3])
            break
        if counts[5]:
            break
        if time.perf_counter() - wall0 > max_wall_s and k <= last:
            status = K.ST_WALL_TIME
            break
    k_done = int(counts[4]) + 1
    return (status, k_done, n_skipped + int(counts[2]), int(cm_hist[k_done - 1]),
            obs_hist[k_done - 1].copy(), eng.y[:n].copy())


def _thin_record(lists: tuple[list, ...]) -> int:
    """Every other stored point of the record so far (the last one kept), in place, as one chunk
    per list; returns the number of points left. A sampled run stores a few points per sample, so
    over a long horizon its record is thinned like the exact simulator's (at most
    :data:`~workbench.verify.simulation.simulator.MAX_POINTS` points); the events are kept apart
    and never thinned."""
    whole = [np.concatenate(lst) for lst in lists]
    k = len(whole[0])
    idx = np.unique(np.r_[np.arange(0, k, 2), k - 1])
    for lst, a in zip(lists, whole):
        lst[:] = [a[idx].copy()]
    return len(idx)


def _check_args(sample_rate: Any, quantisation: Any, delay_samples: Any, observer: Any,
                velocity_outputs: Any, rtol: Any, atol: Any, max_wall_s: Any) -> None:
    from workbench.errors import CompensatorError

    if isinstance(sample_rate, bool) or not isinstance(sample_rate, (int, float)) \
            or not math.isfinite(float(sample_rate)) or not float(sample_rate) > 0:
        raise CompensatorError(f"sample_rate: must be a finite number > 0 [Hz], got {sample_rate!r}")
    q = np.asarray(quantisation, dtype=float) if not isinstance(quantisation, str) else None
    if q is None or q.ndim > 1 or not np.all(np.isfinite(q)):
        raise CompensatorError(f"quantisation: must be a finite number ≥ 0 (or one per output), "
                         f"got {quantisation!r}")
    if np.any(q < 0):
        raise CompensatorError(f"quantisation: must be ≥ 0, got {quantisation!r}")
    if isinstance(delay_samples, bool) or not isinstance(delay_samples, (int, np.integer)) \
            or delay_samples < 0:
        raise CompensatorError(f"delay_samples: must be an integer ≥ 0, got {delay_samples!r}")
    if observer not in OBSERVER_METHODS:
        raise CompensatorError(f"observer: expected one of {', '.join(OBSERVER_METHODS)}, got {observer!r}")
    if velocity_outputs not in ("difference", "exact"):
        raise CompensatorError(f"velocity_outputs: expected 'difference' or 'exact', got {velocity_outputs!r}")
    if not (isinstance(rtol, (int, float)) and rtol > 0):
        raise CompensatorError(f"rtol: must be > 0, got {rtol!r}")
    if not (isinstance(atol, (int, float)) and atol > 0):
        raise CompensatorError(f"atol: must be > 0, got {atol!r}")
    if not (isinstance(max_wall_s, (int, float)) and max_wall_s > 0):
        raise CompensatorError(f"max_wall_s: must be > 0, got {max_wall_s!r}")


def simulate_sampled(resolved: ResolvedScenario | SampledSystem | DiscreteCompensator, z0: Any,
                     t_end: float, *,
                     sample_rate: float = LAB_SAMPLE_RATE,
                     quantisation: float | Sequence[float] = ENCODER_RESOLUTION,
                     delay_samples: int = 0, observer: str = "zoh",
                     velocity_outputs: str = "difference",
                     rtol: float = 1e-10, atol: float = 1e-12, max_wall_s: float = 120.0,
                     max_events: int = 10_000_000, engine: str = "auto",
                     controller: Any = None) -> Trajectory:
    """Simulate the scenario as the laboratory runs it: sampled controller, ZOH, quantised encoder,
    continuous plant with exact Filippov friction (module docstring; SPEC §6).

    Parameters
    ----------
    resolved
        A resolved scenario (structure S1 … S6, gains evaluated; for p > 1 friction contacts
        S1, S2, S3, S5), a :class:`SampledSystem` (e.g. two decoupled systems of
        :func:`stack_sampled`) or a :class:`DiscreteCompensator` (then its rate, encoder step,
        delay, discretisation, velocity channels, DAC step and saturation are used and
        ``sample_rate``, ``quantisation``, ``delay_samples``, ``observer`` and
        ``velocity_outputs`` are ignored).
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
        ``"compiled"`` (the Python controller, any number of contacts and inputs): samples 1 … n
        in one numba loop (:mod:`workbench.verify.simulation._sampled_kernel`: the same steps as
        the Python loop; results agree with ``"kernel"`` to round-off up to the first
        discontinuity a round-off difference decides — an encoder reading or the branch of F̂
        at w ≈ 0); with a ``controller`` it runs as ``"kernel"``.
        ``"kernel"``: resume the compiled event loop directly from the Python loop (the
        per-sample update in Python; for p > 1 contacts on a resumed
        :class:`~workbench.verify.simulation.multi.MultiRun`); ``"simulate"``: call the
        public simulate() per sample (the one-contact reference, the slowest); ``"auto"``
        (default): ``"compiled"`` where it applies (``controller=None``), else the kernel,
        falling back to simulate() if the one-contact kernel's calling convention is not the
        one this module knows (``stats["engine_note"]`` says so).  In every engine
        a sample over which the stuck plant provably rests (F_eq strictly inside the stick
        interval and a vanishing projected field) is not integrated: the state is kept, which
        is exact.
    controller
        The per-sample update to run in the loop: ``None`` (the Python reference
        :class:`CompensatorRun`) or a callable ``controller(compensator)`` returning an object
        with the same ``reset``/``step``/``w``/``z_obs`` interface (e.g. the compiled C step of
        :mod:`workbench.firmware`).

    Returns
    -------
    Trajectory
        ``method="sampled"``; ``regularisation`` states the sampled-data set-up (rate, ZOH,
        quantisation, observer discretisation) and that the friction itself is exact;
        ``stats`` holds the sample count, the input sequence ``u`` (per sample) and timings.
    """
    if isinstance(resolved, DiscreteCompensator):
        comp = resolved
        _check_args(comp.rate, 0.0, comp.delay_samples, comp.discretization, comp.velocity_outputs,
                    rtol, atol, max_wall_s)
    else:
        _check_args(sample_rate, quantisation, delay_samples, observer, velocity_outputs, rtol, atol,
                    max_wall_s)
        system = resolved if isinstance(resolved, SampledSystem) else sampled_system(resolved)
        comp = DiscreteCompensator.from_system(
            system, float(sample_rate), discretization=observer, encoder_step=quantisation,
            delay_samples=delay_samples, velocity_outputs=velocity_outputs)
    if engine not in ("auto", "kernel", "simulate", "compiled"):
        raise ValueError(f"engine: expected 'auto', 'kernel', 'simulate' or 'compiled', got {engine!r}")
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end: must be a finite number ≥ 0 [s], got {t_end!r}")
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget
    fs = comp.rate
    T = comp.T
    system = comp.system
    n, p = system.n, system.p
    form = system.form
    nxi, m_ext, q, r_in = form.nxi, form.m_ext, form.q, form.r
    names = system.state_names
    n_obs = len(names) - n
    multi = p > 1 or r_in > 1
    if multi and engine == "simulate":
        raise ValueError("engine: 'simulate' is the one-contact reference; use 'kernel' or 'auto' "
                         f"for {p} contacts")
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (n + n_obs,):
        raise ValueError(f"z0: expected {n + n_obs} entries (layout {list(names)}), got {z0.shape}")
    if not np.all(np.isfinite(z0)):
        raise ValueError("z0: non-finite entries")

    qch = comp.encoder_step
    deriv = form.deriv_of
    pos_ch = [i for i in range(m_ext) if deriv[i] < 0]
    der_ch = [(i, int(deriv[i])) for i in range(m_ext) if deriv[i] >= 0]
    use_diff = comp.velocity_outputs == "difference"
    delay_samples, observer = comp.delay_samples, comp.discretization

    # compensation per row j: whether it acts and is labelled
    acts = list(comp.acts)
    label = [a and not system.merged for a in acts]
    digit = [100 ** j for j in range(q)]

    ploop = system.plant_loop()
    n_samples = int(math.ceil(t_end * fs - 1e-9)) if t_end > 0 else 0
    zeno_dt = 1e-9 * max(1.0, t_end)
    engine_note = ""

    ctrl = comp.runner() if controller is None else controller(comp)
    x = z0[:n].copy()
    yk = comp.measure(x)
    ctrl.reset(yk, z0[n:])
    if n_samples + 1 > MAX_SAMPLES:
        from workbench.errors import CompensatorError

        raise CompensatorError(f"t_end: {t_end:g} s at {fs:g} Hz is {n_samples + 1:.3g} samples, more than the "
                               f"{MAX_SAMPLES:.3g} a sampled-data run records; shorten t_end or lower the rate")
    us = np.empty((n_samples + 1, r_in))
    obs_hist = np.empty((n_samples + 1, n_obs))
    cm_hist = np.zeros(n_samples + 1, dtype=np.int64)

    # ---- output buffers (plant part per segment; observer columns filled in at the end) ----
    nz_cl = n + n_obs
    Tl: list[np.ndarray] = []
    Zl: list[np.ndarray] = []
    Fl: list[np.ndarray] = []
    Ml: list[np.ndarray] = []
    Kl: list[np.ndarray] = []       # sample index of every stored point
    ev_raw: list[tuple] = []        # (t, kind, plant z, from, to, sample index, at sample, unit)
    status = K.ST_COMPLETED
    eng = None
    prev = [0] * q                  # sign class of every w_j at the previous sample
    z_obs = np.zeros(n_obs)
    cm = 0
    k_done = 0                      # controller updates performed
    n_skipped = 0                   # samples over which the plant provably rested
    n_stored = 0                    # points in Tl … Kl (thinned beyond MAX_POINTS)
    final_sample = n_samples > 0 and abs(n_samples / fs - t_end) <= 1e-12 * max(1.0, t_end)
    for k in range(n_samples + 1):
        t_k = k / fs
        if k == n_samples and not (final_sample or n_samples == 0):
            break                   # t_end is not a sample instant: the last input stays held
        if (k == 1 and engine in ("compiled", "auto") and isinstance(eng, (_KernelEngine, _MultiEngine))
                and controller is None):
            # samples 1 … n in the compiled driver (the same steps as this loop)
            engine_note = "samples 1 … n in the compiled driver (_sampled_kernel.sampled_block)"
            status, k_done, n_skipped, cm, z_obs, x = _run_compiled(
                comp, ctrl, eng, ploop, system, prev, label, cm_hist, us, obs_hist, n_samples,
                final_sample, t_end, rtol, atol, max_events, zeno_dt, T, Tl, Zl, Fl, Ml, Kl, ev_raw,
                n_skipped, wall0, max_wall_s)
            break
        if k > 0:
            yk = comp.measure(x)
        u_app = ctrl.step(yk)
        cm = 0
        wk = ctrl.w
        for j in range(q):
            w = float(wk[j]) if acts[j] else 0.0
            sign = (1 if w > 0 else (2 if w < 0 else 3)) if label[j] else 0
            if eng is not None and sign != prev[j] and prev[j] + sign == 3:
                ev_raw.append((t_k, K.EV_COMP_CROSSING, np.r_[x, 0.0], eng.code, eng.code, k,
                               True, j, cm_hist[k - 1], None))
            prev[j] = sign
            cm += sign * digit[j]
        u_app = np.array(u_app, dtype=float).reshape(r_in)
        us[k] = u_app
        k_done = k + 1
        z_obs = np.array(ctrl.z_obs, dtype=float).reshape(n_obs)
        obs_hist[k] = z_obs
        cm_hist[k] = cm
        if k == n_samples:
            break                   # final sample at t_end: estimate recorded, nothing to hold
        t_next = min((k + 1) / fs, t_end)
        if eng is None:
            y0p = np.r_[x, u_app]
            if multi:
                eng = _MultiEngine(ploop, y0p, 0.0, rtol, atol, max_events, zeno_dt, T)
                st_k, pts, evs = eng.advance(t_next)
            elif engine in ("auto", "kernel", "compiled"):
                try:
                    eng = _KernelEngine(ploop, y0p, 0.0, rtol, atol, max_events, zeno_dt, T)
                    st_k, pts, evs = eng.advance(t_next)
                except Exception as exc:   # kernel API not the one this module knows
                    if engine in ("kernel", "compiled"):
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
            if eng.rests():
                eng.skip_to(t_next)
                n_skipped += 1
                st_k, evs = K.ST_COMPLETED, ()
                yy = np.vstack((eng.y, eng.y))
                pts = ((np.array((t_k, t_next)), yy, np.zeros_like(yy),
                        np.full(2, eng.code, dtype=np.int64)),)
            else:
                st_k, pts, evs = eng.advance(t_next)
        for (Tt, Zz, Ff, Mm) in pts:
            if len(Tt):
                Tl.append(Tt)
                Zl.append(Zz)
                Fl.append(Ff)
                Ml.append(Mm)
                Kl.append(np.full(len(Tt), k))
                n_stored += len(Tt)
        if n_stored > MAX_POINTS:
            n_stored = _thin_record((Tl, Zl, Fl, Ml, Kl))
        for (te, ke, ze, f0, f1, unit) in evs:
            ev_raw.append((te, ke, ze, f0, f1, k, False, unit, cm, cm))
        x = eng.y[:n].copy()
        if st_k != K.ST_COMPLETED:
            status = st_k
            break
        if (k & 255) == 255 and time.perf_counter() - wall0 > max_wall_s:
            status = K.ST_WALL_TIME
            break

    if eng is not None:
        code_last = eng.code
    elif multi:
        from workbench.verify.simulation.multi import MultiRun

        code_last = MultiRun(ploop, np.r_[x, us[0]]).code
    else:
        code_last = 10 * int(ploop.initial_mode(np.r_[x, us[0]]) // 10)
    code_last = int(_plant_digits(code_last, p))
    if Tl:
        t_arr = np.concatenate(Tl)
        kk = np.concatenate(Kl)
        z_arr = np.empty((len(t_arr), nz_cl))
        z_arr[:, :n] = np.concatenate(Zl)[:, :n]
        z_arr[:, n:] = obs_hist[kk]
        f_arr = np.zeros((len(t_arr), nz_cl))
        f_arr[:, :n] = np.concatenate(Fl)[:, :n]
        m_arr = _plant_digits(np.concatenate(Ml).astype(np.int64), p) + cm_hist[kk]
    else:   # t_end = 0: the initial state only
        t_arr = np.array([0.0])
        z_arr = np.r_[x, z_obs].reshape(1, -1)
        f_arr = np.zeros((1, nz_cl))
        m_arr = np.array([code_last + cm], dtype=np.int64)
    events: list[Event] = []
    for (te, ke, ze, f0, f1, ks, at_sample, unit, c_old, c_new) in ev_raw:
        c_new = cm_hist[ks] if c_new is None else c_new
        args = (float(te), EventKind.from_code(ke), np.concatenate((ze[:n], obs_hist[ks])),
                int(_plant_digits(f0, p)) + int(c_old), int(_plant_digits(f1, p)) + int(c_new))
        if p > 1:
            from workbench.verify.simulation.multi import ContactEvent

            events.append(ContactEvent(*args, contact=int(unit), compensation=bool(at_sample)))
        else:
            events.append(Event(*args))
    t_reached = float(t_arr[-1])
    final = np.r_[z_arr[-1, :n], z_obs] if status == K.ST_COMPLETED else z_arr[-1].copy()
    if not np.array_equal(final, z_arr[-1]):
        # the update of the final sample at t_end (stored twice, like every sample instant)
        t_arr = np.append(t_arr, t_reached)
        z_arr = np.vstack([z_arr, final])
        f_arr = np.vstack([f_arr, f_arr[-1:]])
        m_arr = np.append(m_arr, code_last + cm)
    for a in (t_arr, z_arr, f_arr, m_arr, final):
        a.setflags(write=False)
    q_report = [float(qch[i]) for i in pos_ch]
    reg = {
        "name": "sampled-data: discrete controller with zero-order hold; plant friction exact "
                "(Filippov events, no regularisation)",
        "friction": "exact (set-valued, event-driven Filippov; no regularisation)"
                    + (f", {p} contacts" if p > 1 else ""),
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
        "dac_step": comp.dac_step,
        "saturation": None if math.isinf(comp.saturation) else comp.saturation,
        "rtol": rtol, "atol": atol,
    }
    u_rec = us[:k_done].copy()
    stats = {"samples": k_done, "t_reached": t_reached,
             "engine": ("compiled" if engine_note.startswith("samples 1") else eng.name)
             if eng is not None else "none", "engine_note": engine_note,
             "samples_at_rest_skipped": n_skipped,
             "u": u_rec[:, 0] if r_in == 1 else u_rec, "sample_times": np.arange(k_done) / fs,
             "contacts": p,
             "wall_per_sample_us": (time.perf_counter() - wall0) / max(1, k_done) * 1e6}
    final_mode = int(m_arr[-1])
    return Trajectory(t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
                      final_mode=final_mode, status=SimStatus.from_code(status), method="sampled",
                      regularisation=reg, monodromy=None,
                      wall_time_s=time.perf_counter() - wall0, zdot=f_arr, stats=stats)
