"""LuGre verification plant: a design made for a static friction law, tested against unmodelled
dynamic friction (beyond the thesis, SPEC §1; thesis §8.2 lists it as open).

The closed loop of :mod:`workbench.verify.simulation.assemble`,

    ż = A z − b·F(c·z) + d·s·F̂(g·z)                                  (SPEC §3, ARCHITECTURE.md)

is kept, except that the plant's static, set-valued friction F(v) is replaced by the LuGre
model (:class:`workbench.models.friction.LuGre`) with the *same* Stribeck curve per direction,
g(v) = g⁺(v) for v > 0 and g⁻(|v|) for v < 0 (the branches of the plant law, including the
branch viscous terms the linear part does not already hold; SPEC §6 Tables 5.1/6.1):

    ζ̇ = v − σ0·|v|·ζ / g(v),        F = σ0·ζ + σ1·ζ̇ + σ2·v,        v = c·z.

The bristle deflection ζ [rad or m] is appended to the state internally; the returned
:class:`~workbench.verify.simulation.trajectory.Trajectory` keeps the closed-loop layout and reports ζ in
``stats["bristle"]``.  At constant v the model reduces to g(v)·sign(v) + σ2·v (the static law,
plus σ2, which defaults to 0 because viscous friction already sits in A).  For σ0 → ∞ (stiff
bristles) a stuck body deflects by |Fex|/σ0 only, so LuGre approaches the exact static law;
the presliding displacement Fs/σ0 is the scale of the difference.

The compensation F̂ stays the static law the design assumed (S3–S5: at the estimated velocity
w = g·z; S6: at the true velocity, F̂ then enters through d = b with g = c).  F̂ jumps where w
changes sign, so the integration (scipy ``solve_ivp``, LSODA or Radau: the bristle dynamics are
stiff, rates up to σ0|v|/g and √(σ0·c·b)) is restarted at every zero of w located as a terminal
event; the branch after the event follows the sign of ẇ.  Where ẇ depends on F̂ (g·d ≠ 0, S6)
and the two one-sided fields point towards w = 0, the solution slides on w = 0 with Filippov's
equivalent value of F̂ (kept while it lies in the hull of the compensation's one-sided limits);
where both point away (S6 with LuGre: nothing set-valued absorbs α·F̂ at v = 0) the solution
is not unique, a ``repulsive`` event is recorded and the run continues on the side of the mean
field; for g·d = 0 (S3–S5) ẇ does not depend on F̂ and crossings are transversal (at a grazing
zero F̂ = clip(h·z), [6.11]).  No regularisation is used: the model is smooth apart from these events.

Default parameters (all overridable): σ0 = 1e4·Fs [N·m/rad per N·m], so the presliding
displacement at the breakaway torque is Fs/σ0 = 1e−4 rad; σ1 = 2·√(σ0·m) with m = 1/(c·b) the
inertia at the contact (critically damped presliding oscillation, for the arm m = J); σ2 = 0.
"""
from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from scipy.integrate import solve_ivp

from workbench.models import friction as fr_mod
from workbench.models.friction import LuGre

from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory

__all__ = ["simulate_lugre", "lugre_model", "law_from_kernel", "default_sigmas", "METHODS"]

METHODS = ("LSODA", "Radau", "BDF")


def law_from_kernel(params: np.ndarray) -> Any:
    """A static law object from (2, 6) kernel params (docs/ARCHITECTURE.md): rows of KIND 1
    (exponential), 2 (rational) or 0 with FC = FS (Coulomb); asymmetric when the rows differ.

    Raises
    ------
    ValueError
        For a row LuGre cannot use (Coulomb + static, square-root law).
    """
    P = np.asarray(params, dtype=float)

    def row(r: int):
        kind = fr_mod.kernel_kind(P[r, fr_mod.COL_KIND])     # an unknown kind raises ValueError
        law = kind.law(P[r])
        if not isinstance(law, fr_mod.LUGRE_CURVE_TYPES):
            raise ValueError(f"curve: kernel row {r} ({kind.name}, Fc={P[r, fr_mod.COL_FC]}, "
                             f"Fs={P[r, fr_mod.COL_FS]}) is not a Stribeck/Coulomb curve LuGre can use")
        return law

    pos, neg = row(0), row(1)
    if np.array_equal(P[0], P[1]):
        return pos
    return fr_mod.Asymmetric(positive=pos, negative=neg)


def default_sigmas(loop: ClosedLoop, curve: Any) -> tuple[float, float]:
    """(σ0, σ1) defaults: σ0 = 1e4·max(Fs⁺, Fs⁻) [force per unit displacement], σ1 = 2√(σ0·m)
    with m = 1/(c·b) [force·s per unit displacement] (critically damped presliding)."""
    lo, hi = curve.rest_interval()
    fs = max(abs(lo), abs(hi))
    s0 = 1e4 * fs
    m = 1.0 / float(loop.c @ loop.b)
    return s0, 2.0 * math.sqrt(s0 * m)


def lugre_model(loop: ClosedLoop, curve: Any = None, *, sigma0: float | None = None,
                sigma1: float | None = None, sigma2: float = 0.0) -> LuGre:
    """The :class:`LuGre` model of a loop's plant friction (curve = the plant law's branches)."""
    if curve is None:
        curve = law_from_kernel(loop.friction)
    d0, d1 = default_sigmas(loop, curve)
    s0 = d0 if sigma0 is None else float(sigma0)
    if sigma1 is None:
        s1 = 2.0 * math.sqrt(s0 / float(loop.c @ loop.b)) if s0 > 0 else d1
    else:
        s1 = float(sigma1)
    for name, val in (("sigma0", s0), ("sigma1", s1), ("sigma2", sigma2)):
        if not math.isfinite(val):
            raise ValueError(f"{name}: must be finite, got {val!r}")
    if s0 <= 0:
        raise ValueError(f"sigma0: must be > 0, got {s0!r}")
    if s1 < 0:
        raise ValueError(f"sigma1: must be >= 0, got {s1!r}")
    if sigma2 < 0:
        raise ValueError(f"sigma2: must be >= 0, got {sigma2!r}")
    try:
        return LuGre(sigma0=s0, sigma1=s1, sigma2=float(sigma2), curve=curve)
    except ValueError as exc:
        raise ValueError(f"curve: {exc}") from None


def simulate_lugre(system: Any, z0: Any, t_end: float, *, sigma0: float | None = None,
                   sigma1: float | None = None, sigma2: float = 0.0, curve: Any = None,
                   bristle0: float = 0.0, method: str = "LSODA", rtol: float = 1e-8,
                   atol: float = 1e-10, max_step: float | None = None, max_events: int = 20_000,
                   zeno_window: float = 1e-7, max_wall_s: float = 120.0) -> Trajectory:
    """Simulate a closed loop with the plant's static friction replaced by LuGre (module docstring).

    Parameters
    ----------
    system
        A :class:`~workbench.models.scenario.ResolvedScenario` (its closed loop of assemble.py,
        curve = the plant's friction law) or a :class:`ClosedLoop` (curve from its kernel
        params unless ``curve`` is given).
    z0
        Closed-loop initial state (layout of assemble.py).
    t_end
        End time [s], ≥ 0.
    sigma0, sigma1, sigma2
        Bristle stiffness [N·m/rad], bristle damping [N·m·s/rad], extra viscous coefficient
        [N·m·s/rad]; defaults in :func:`default_sigmas` (σ2 = 0).
    curve
        Stribeck curve g(v) (a Coulomb/Stribeck law or an Asymmetric of them); default: the
        plant law.
    bristle0
        Initial bristle deflection ζ(0) [rad or m] (0: relaxed).
    method
        ``solve_ivp`` method for the stiff ODE: "LSODA" (default), "Radau" or "BDF".
    rtol, atol
        Integration tolerances (atol also applies to ζ, whose scale is Fs/σ0).
    max_step
        Largest step [s] (default: unlimited).
    max_events
        Stop with status ``"max_events"`` after this many compensation switchings.
    zeno_window
        64 switchings within this time span [s] without a slide are reported as ``"zeno"``.
    max_wall_s
        Wall-clock budget [s] (status ``"wall_time"``).

    Returns
    -------
    Trajectory
        ``method="lugre"``; ``regularisation`` states that no regularisation is used and gives
        the LuGre parameters; ``stats["bristle"]`` holds ζ at the stored times.
    """
    from workbench.models.scenario import ResolvedScenario

    if isinstance(system, ResolvedScenario):
        from workbench.verify.simulation.assemble import one_contact_loop
        loop = one_contact_loop(system, "the LuGre plant")
        if curve is None:
            curve = system.plant.friction
    elif isinstance(system, ClosedLoop):
        loop = system
    else:
        raise TypeError("simulate_lugre needs a ResolvedScenario or a ClosedLoop")
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"rtol, atol: must be > 0, got {rtol!r}, {atol!r}")
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end: must be a finite number >= 0 [s], got {t_end!r}")
    model = lugre_model(loop, curve, sigma0=sigma0, sigma1=sigma1, sigma2=sigma2)
    nz = loop.nz
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (nz,):
        raise ValueError(f"z0: expected shape ({nz},), got {z0.shape}")
    if not (np.all(np.isfinite(z0)) and math.isfinite(bristle0)):
        raise ValueError("z0: non-finite entries")
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget

    s0, s1, s2 = model.sigma0, model.sigma1, model.sigma2
    fr = np.ascontiguousarray(law_kernel(model.curve))
    g0p = K.branch_g(fr, 0, 0.0)
    A = np.asarray(loop.A)
    b, c = np.asarray(loop.b), np.asarray(loop.c)
    # the compensation term (S6: at the true velocity through d = b)
    s = float(loop.comp_scale)
    if loop.merged:
        d, gw, hw = b.copy(), c.copy(), np.zeros(nz)
    else:
        d, gw, hw = np.asarray(loop.d), np.asarray(loop.g), np.asarray(loop.h)
    has_comp = s != 0.0 and bool(np.any(d != 0)) and bool(np.any(gw != 0))
    cp = np.ascontiguousarray(loop.compensation)
    cp_lo, cp_hi = -float(cp[1, K.FS]), float(cp[0, K.FS])
    hull_lo = min(-cp[1, K.FS], -K.branch_g(cp, 1, 0.0))
    hull_hi = max(cp[0, K.FS], K.branch_g(cp, 0, 0.0))
    gd = float(gw @ d)
    if abs(gd) <= 1e-12 * (np.linalg.norm(gw) * np.linalg.norm(d) + 1e-300):
        gd = 0.0
    gb = float(gw @ b)
    gA = gw @ A

    def gfun(v: float) -> float:
        if v > 0.0:
            return K.branch_g(fr, 0, v)
        if v < 0.0:
            return K.branch_g(fr, 1, -v)
        return g0p

    def lugre_force(z: np.ndarray, zeta: float) -> tuple[float, float]:
        v = float(c @ z)
        zd = v - s0 * abs(v) * zeta / gfun(v)
        return s0 * zeta + s1 * zd + s2 * v, zd

    def comp_force(z: np.ndarray, cm: int, F: float) -> float:
        """s·F̂ in comp mode cm (1: w > 0 branch, 2: w < 0 branch, 3: w ≡ 0)."""
        if cm == 1:
            return s * K.branch_g(cp, 0, float(gw @ z))
        if cm == 2:
            return -s * K.branch_g(cp, 1, -float(gw @ z))
        if cm == 3:
            if gd != 0.0:
                return (gb * F - float(gA @ z)) / gd          # Filippov equivalent value
            return s * min(max(float(hw @ z), cp_lo), cp_hi)
        return 0.0

    def rhs_factory(cm: int):
        def rhs(t: float, Y: np.ndarray) -> np.ndarray:
            z = Y[:nz]
            F, zd = lugre_force(z, Y[nz])
            Fh = comp_force(z, cm, F) if has_comp else 0.0
            out = np.empty(nz + 1)
            out[:nz] = A @ z - b * F + d * Fh
            out[nz] = zd
            return out
        return rhs

    def comp_mode_at(z: np.ndarray, zeta: float, old: int) -> int:
        w = float(gw @ z)
        if w > 0:
            return 1
        if w < 0:
            return 2
        F, _ = lugre_force(z, zeta)
        wp = float(gw @ (A @ z - b * F + d * comp_force(z, 1, F)))
        wm = float(gw @ (A @ z - b * F + d * comp_force(z, 2, F)))
        if wp > 0 and wm > 0:
            return 1
        if wp < 0 and wm < 0:
            return 2
        if gd != 0.0 and wp <= 0 <= wm:
            return 3                                          # attracting: slide on w = 0
        if gd == 0.0:
            if wp == 0.0:                                     # grazing / resting on w = 0
                return 3
            return 1 if wp > 0 else 2
        return {1: 2, 2: 1}.get(old, 1)                       # repulsive: leave to the other side

    Y = np.r_[z0, float(bristle0)]
    cm = comp_mode_at(z0, float(bristle0), 0) if has_comp else 0
    t = 0.0
    Ts, Ys, modes = [np.array([0.0])], [Y.reshape(-1, 1)], [np.array([cm])]
    events: list[Event] = []
    ring: list[float] = []
    status = SimStatus.COMPLETED
    nfev = 0
    # ζ lives on the presliding scale Fs/σ0: its absolute tolerance is scaled to it
    zeta_scale = max(abs(x) for x in model.curve.rest_interval()) / s0
    atol_vec = np.r_[np.full(nz, atol), min(atol, 1e-6 * zeta_scale)]
    kw: dict[str, Any] = {"rtol": rtol, "atol": atol_vec}
    if max_step is not None:
        kw["max_step"] = float(max_step)
    while t < t_end:
        if time.perf_counter() - wall0 > max_wall_s:
            status = SimStatus.WALL_TIME
            break
        evs = []
        if has_comp:
            if cm in (1, 2):
                def ev_w(tt, YY, _cm=cm):
                    w = float(gw @ YY[:nz])
                    return -w if _cm == 1 else w
                ev_w.terminal, ev_w.direction = True, 1
                evs.append(ev_w)
            elif cm == 3:
                if gd != 0.0:
                    def ev_hi(tt, YY):
                        F, _ = lugre_force(YY[:nz], YY[nz])
                        return comp_force(YY[:nz], 3, F) / s - hull_hi
                    def ev_lo(tt, YY):
                        F, _ = lugre_force(YY[:nz], YY[nz])
                        return hull_lo - comp_force(YY[:nz], 3, F) / s
                    for e in (ev_hi, ev_lo):
                        e.terminal, e.direction = True, 1
                        evs.append(e)
                else:
                    def ev_off(tt, YY):
                        return abs(float(gw @ YY[:nz])) - atol
                    ev_off.terminal, ev_off.direction = True, 1
                    evs.append(ev_off)
        sol = solve_ivp(rhs_factory(cm), (t, t_end), Y, method=method, events=evs or None, **kw)
        nfev += int(sol.nfev)
        if sol.status == -1:
            status = SimStatus.STEP_SIZE_UNDERFLOW
            Ts.append(sol.t[1:]); Ys.append(sol.y[:, 1:]); modes.append(np.full(len(sol.t) - 1, cm))
            break
        Ts.append(sol.t[1:])
        Ys.append(sol.y[:, 1:])
        modes.append(np.full(len(sol.t) - 1, cm))
        t = float(sol.t[-1])
        Y = sol.y[:, -1].copy()
        if sol.status != 1:
            break
        # ---- a terminal event: switch the compensation branch -------------------------------
        te = next(float(x[0]) for x in sol.t_events if len(x))
        Ye = next(y[0] for y in sol.y_events if len(y))
        t, Y = te, Ye.copy()
        old = cm
        z = Y[:nz]
        F, _ = lugre_force(z, Y[nz])
        if gd == 0.0:
            # ẇ does not depend on F̂ (S3–S5): transversal crossing to the side ẇ points to;
            # leaving the rest on w = 0 goes to the side w has reached
            if old in (1, 2):
                wd = float(gA @ z) - gb * F
                new = 1 if wd > 0 else (2 if wd < 0 else 3)
            else:
                new = 1 if float(gw @ z) > 0 else 2
        else:
            # one-sided ẇ with either branch of F̂ (Filippov): both > 0 / both < 0 → that side;
            # pointing towards w = 0 from both sides → slide with the equivalent value
            wp = float(gw @ (A @ z - b * F + d * comp_force(z, 1, F)))
            wm = float(gw @ (A @ z - b * F + d * comp_force(z, 2, F)))
            if wp > 0 and wm > 0:
                new = 1
            elif wp < 0 and wm < 0:
                new = 2
            elif wp <= 0 <= wm and old in (1, 2):
                new = 3
            else:       # repulsive pair, or the slide ends at a grazing point: follow the mean
                new = 1 if wp + wm > 0 else 2
                if wp > 0 > wm:
                    # both one-sided fields point away from w = 0: the solution is not unique
                    # (reported like the exact engine does); we continue on the side of the mean
                    events.append(Event(t, EventKind.REPULSIVE, z.copy(), _code(c @ z, old),
                                        _code(c @ z, old)))
        if old in (1, 2):
            kind = EventKind.COMP_CROSSING if new in (1, 2) else EventKind.COMP_SLIDE
        else:
            kind = EventKind.COMP_RELEASE
        events.append(Event(t, kind, z.copy(), _code(c @ z, old), _code(c @ z, new)))
        Ts.append(np.array([t]))
        Ys.append(Y.reshape(-1, 1))
        modes.append(np.array([new]))
        cm = new
        ring.append(t)
        if len(ring) > 64:
            ring.pop(0)
            if ring[-1] - ring[0] <= zeno_window:
                status = SimStatus.ZENO
                break
        if len(events) >= max_events:
            status = SimStatus.MAX_EVENTS
            break
    t_arr = np.concatenate(Ts)
    Yall = np.concatenate(Ys, axis=1).T
    cms = np.concatenate(modes).astype(np.int64)
    z_arr = np.ascontiguousarray(Yall[:, :nz])
    zeta = Yall[:, nz].copy()
    f_arr = np.empty_like(z_arr)
    m_arr = np.empty(len(t_arr), dtype=np.int64)
    for i in range(len(t_arr)):
        f_arr[i] = rhs_factory(int(cms[i]))(t_arr[i], Yall[i])[:nz]
        m_arr[i] = _code(float(c @ z_arr[i]), int(cms[i]) if has_comp and not loop.merged else 0)
    final = z_arr[-1].copy()
    for a in (t_arr, z_arr, f_arr, m_arr, final, zeta):
        a.setflags(write=False)
    reg = {"name": "none: LuGre dynamic friction plant (beyond the thesis, SPEC §1), "
                   "not a regularisation",
           "model": model.describe(), "sigma0": s0, "sigma1": s1, "sigma2": s2,
           "presliding_scale": zeta_scale, "atol_bristle": float(atol_vec[-1]),
           "solver": f"scipy solve_ivp {method}", "rtol": rtol, "atol": atol,
           "compensation": "static law at the estimate; switchings located as events"}
    return Trajectory(t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
                      final_mode=int(m_arr[-1]), status=status, method="lugre",
                      regularisation=reg, monodromy=None,
                      wall_time_s=time.perf_counter() - wall0, zdot=f_arr,
                      stats={"bristle": zeta, "bristle_final": float(zeta[-1]), "nfev": nfev,
                             "t_reached": float(t_arr[-1]), "sigma0": s0, "sigma1": s1,
                             "sigma2": s2})


def law_kernel(curve: Any) -> np.ndarray:
    """Kernel params (2, 6) of a LuGre curve (the static law object)."""
    return np.asarray(curve.kernel_params(), dtype=float)


def _code(v: float, cm: int) -> int:
    fm = K.SLIP_POS if v > 0 else (K.SLIP_NEG if v < 0 else K.STICK)
    return 10 * fm + int(cm)
