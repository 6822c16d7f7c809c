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

from workbench.errors import NumericalError
from workbench.models import friction as fr_mod
from workbench.models.friction import LuGre

from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory

K = _kernels()   # the friction branches and constants, compiled ahead of time when built (aot.kernels)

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
    return _default_sigmas(float(loop.c @ loop.b), curve)


def _default_sigmas(cb: float, curve: Any) -> tuple[float, float]:
    """:func:`default_sigmas` of a contact with c·b = ``cb`` (m = 1/cb)."""
    lo, hi = curve.rest_interval()
    fs = max(abs(lo), abs(hi))
    s0 = 1e4 * fs
    return s0, 2.0 * math.sqrt(s0 / cb)


def lugre_model(loop: ClosedLoop, curve: Any = None, *, sigma0: float | None = None,
                sigma1: float | None = None, sigma2: float = 0.0) -> LuGre:
    """The :class:`LuGre` model of a loop's plant friction (curve = the plant law's branches)."""
    if curve is None:
        curve = law_from_kernel(loop.friction)
    return _contact_model(float(loop.c @ loop.b), curve, sigma0, sigma1, sigma2)


def _contact_model(cb: float, curve: Any, sigma0: float | None, sigma1: float | None,
                   sigma2: float) -> LuGre:
    """The LuGre model of one contact with c·b = ``cb`` (:func:`lugre_model`)."""
    d0, d1 = _default_sigmas(cb, curve)
    s0 = d0 if sigma0 is None else float(sigma0)
    if sigma1 is None:
        s1 = 2.0 * math.sqrt(s0 / cb) if s0 > 0 else d1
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


def _lugre_form(system: Any, curve: Any) -> tuple[Any, list[Any], dict[str, np.ndarray], bool]:
    """``(loop, curves, rows, multi)``: the closed loop, one static curve per contact, the matrices
    ``B`` (nz, p), ``C`` (p, nz), ``D`` (nz, q), ``G``, ``H`` (q, nz), ``comps`` (q, 2, 6) of the
    compensation rows (one contact: q = 1, S6's merged loop as d = b, g = c, h = 0), and whether
    the loop has p > 1 contacts."""
    from workbench.models.scenario import ResolvedScenario

    if isinstance(system, ResolvedScenario):
        from workbench.verify.simulation.assemble import closed_loop

        loop = closed_loop(system)
        if curve is None:
            curve = system.plant.friction if system.plant.contacts == 1 else tuple(system.plant.frictions)
    elif isinstance(system, ClosedLoop):
        loop = system
    else:
        raise TypeError("simulate_lugre needs a ResolvedScenario or a ClosedLoop")
    if loop.p > 1:
        p = loop.p
        curves = [law_from_kernel(L) for L in loop.frictions] if curve is None else list(
            curve if isinstance(curve, (list, tuple)) else (curve,) * p)
        if len(curves) != p:
            raise ValueError(f"curve: expected one curve per contact ({p}), got {len(curves)}")
        rows = {"B": loop.B, "C": loop.C, "D": loop.D, "G": loop.G, "H": loop.H, "comps": loop.compensations}
        return loop, curves, rows, True
    nz = loop.nz
    b, c = np.asarray(loop.b), np.asarray(loop.c)
    if loop.merged:      # S6: F̂ at the true velocity, through d = b
        d, g, h = b.copy(), c.copy(), np.zeros(nz)
    else:
        d, g, h = np.asarray(loop.d), np.asarray(loop.g), np.asarray(loop.h)
    rows = {"B": b[:, None], "C": c[None, :], "D": d[:, None], "G": g[None, :], "H": h[None, :],
            "comps": np.asarray(loop.compensation)[None]}
    return loop, [law_from_kernel(loop.friction) if curve is None else curve], rows, False


def simulate_lugre(system: Any, z0: Any, t_end: float, *, sigma0: float | None = None,
                   sigma1: float | None = None, sigma2: float = 0.0, curve: Any = None,
                   bristle0: Any = 0.0, method: str = "LSODA", rtol: float = 1e-8,
                   atol: float = 1e-10, max_step: float | None = None, max_events: int = 20_000,
                   zeno_window: float = 1e-7, max_wall_s: float = 120.0) -> Trajectory:
    """Simulate a closed loop with the plant's static friction replaced by LuGre (module docstring).

    For p friction contacts every contact i gets its own LuGre model (its own bristle state ζᵢ,
    curve gᵢ = its static law, defaults of :func:`default_sigmas` from its own cᵢ·bᵢ), and the
    compensation row j switches where wⱼ = Gⱼ z changes sign, each row by the rule of one
    contact. Rows whose rates depend on each other's estimates (G·D not diagonal) are allowed:
    a crossing of row j is decided by its one-sided rates with the other rows as they are, and
    the rows sliding on their wⱼ = 0 at the same time take their equivalent values together
    ((G·D)ₛₛ uₛ = Gₛ(B F − A z) − (G·D)ₛₙ uₙ; the Filippov hull of F̂ is a box, so this is
    its sliding field). A :class:`~workbench.errors.NumericalError` is raised where that
    sliding block is singular, or where a row with (G·D)ⱼⱼ = 0 would depend on its own estimate
    only through a sliding row with one-sided rates of opposite sign (neither is unique).

    Parameters
    ----------
    system
        A :class:`~workbench.models.scenario.ResolvedScenario` (its closed loop of assemble.py,
        curves = the plant's friction laws) or a :class:`ClosedLoop` (any p)
        (curves from its kernel params unless ``curve`` is given).
    z0
        Closed-loop initial state (layout of assemble.py).
    t_end
        End time [s], ≥ 0.
    sigma0, sigma1, sigma2
        Bristle stiffness [N·m/rad], bristle damping [N·m·s/rad], extra viscous coefficient
        [N·m·s/rad], the same for every contact; defaults in :func:`default_sigmas` (σ2 = 0).
    curve
        Stribeck curve g(v) (a Coulomb/Stribeck law or an Asymmetric of them); default: the
        plant law. p contacts: a sequence of p curves (or one for all).
    bristle0
        Initial bristle deflection ζ(0) [rad or m] (0: relaxed); p contacts: one or p values.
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
        the LuGre parameters; ``stats["bristle"]`` holds ζ at the stored times (p contacts: one
        column per contact; ``sigma0`` … and ``bristle_final`` then per contact).

    Examples
    --------
    >>> from workbench.models.scenario import get_scenario
    >>> from workbench.verify.simulation.assemble import initial_state
    >>> res = get_scenario("two-contact-stage-scenario").resolve()
    >>> tr = simulate_lugre(res, initial_state(res), 0.05)
    >>> tr.method, tr.stats["bristle"].shape[1]
    ('lugre', 2)
    """
    loop, curves, rows, multi = _lugre_form(system, curve)
    if method not in METHODS:
        raise ValueError(f"method: expected one of {', '.join(METHODS)}, got {method!r}")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"rtol, atol: must be > 0, got {rtol!r}, {atol!r}")
    t_end = float(t_end)
    if not (math.isfinite(t_end) and t_end >= 0):
        raise ValueError(f"t_end: must be a finite number >= 0 [s], got {t_end!r}")
    B, C, D, G, H, comps = (np.asarray(rows[k], dtype=float) for k in ("B", "C", "D", "G", "H", "comps"))
    nz, p, q = loop.nz, B.shape[1], D.shape[1]
    models = [_contact_model(float(C[i] @ B[:, i]), curves[i], sigma0, sigma1, sigma2) for i in range(p)]
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (nz,):
        raise ValueError(f"z0: expected shape ({nz},), got {z0.shape}")
    zeta0 = np.array(bristle0, dtype=float).reshape(-1)
    if zeta0.size == 1:
        zeta0 = np.full(p, float(zeta0[0]))
    if zeta0.shape != (p,):
        raise ValueError(f"bristle0: expected one value or {p} (one per contact), got {zeta0.size}")
    if not (np.all(np.isfinite(z0)) and np.all(np.isfinite(zeta0))):
        raise ValueError("z0: non-finite entries")
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget

    s0 = np.array([m.sigma0 for m in models])
    s1 = np.array([m.sigma1 for m in models])
    s2 = np.array([m.sigma2 for m in models])
    frs = [np.ascontiguousarray(law_kernel(m.curve)) for m in models]
    g0p = [K.branch_g(fr, 0, 0.0) for fr in frs]
    A = np.asarray(loop.A)
    # the compensation rows (S6: at the true velocity through d = b); row j belongs to contact j
    s = float(loop.comp_scale)
    active = [s != 0.0 and bool(np.any(D[:, j] != 0)) and bool(np.any(G[j] != 0)) for j in range(q)]
    has_comp = any(active)
    cps = [np.ascontiguousarray(comps[j]) for j in range(q)]
    cp_lo = [-float(cp[1, K.FS]) for cp in cps]
    cp_hi = [float(cp[0, K.FS]) for cp in cps]
    hull_lo = [min(-cp[1, K.FS], -K.branch_g(cp, 1, 0.0)) for cp in cps]
    hull_hi = [max(cp[0, K.FS], K.branch_g(cp, 0, 0.0)) for cp in cps]
    GD = G @ D
    small = 1e-12 * (np.linalg.norm(G, axis=1)[:, None] * np.linalg.norm(D, axis=0)[None, :] + 1e-300)
    GD = np.where(np.abs(GD) <= small, 0.0, GD)
    for j in range(q):          # an inactive row adds nothing: no coupling through it
        if not active[j]:
            GD[j, :] = 0.0
            GD[:, j] = 0.0
    gd = [float(GD[j, j]) for j in range(q)]
    # a row whose rate depends on its own F̂ (G·D diagonal ≠ 0) slides on w = 0 with Filippov's
    # equivalent value (``fil``), the rows sliding at the same time solved together when G·D
    # couples them; the other rows cross transversally or rest with [6.11]. A row is "coupled"
    # when G·D has an entry off the diagonal in its row or column.
    coupled = [bool(np.any(GD[j, np.arange(q) != j]) or np.any(GD[np.arange(q) != j, j])) for j in range(q)]
    fil = [gd[j] != 0.0 for j in range(q)]
    gB = G @ B
    gA = G @ A

    def gfun(i: int, v: float) -> float:
        if v > 0.0:
            return K.branch_g(frs[i], 0, v)
        if v < 0.0:
            return K.branch_g(frs[i], 1, -v)
        return g0p[i]

    def lugre_force(z: np.ndarray, zeta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        v = C @ z
        zd = np.array([v[i] - s0[i] * abs(v[i]) * zeta[i] / gfun(i, float(v[i])) for i in range(p)])
        return s0 * zeta + s1 * zd + s2 * v, zd

    def comp_values(z: np.ndarray, cms: tuple[int, ...], F: np.ndarray) -> np.ndarray:
        """s·F̂ⱼ of every row in its comp mode (1: w > 0 branch, 2: w < 0 branch, 3: w ≡ 0, 0:
        none). The rows sliding on w = 0 with Filippov's equivalent value (``fil``) solve
        Gₛ ż = 0 together: (G·D)ₛₛ uₛ = Gₛ(B F − A z) − (G·D)ₛₙ uₙ, uₙ the other rows' values."""
        u = np.zeros(q)
        S = []
        for j in range(q):
            cm = cms[j]
            if not active[j] or cm == 0:
                continue
            if cm == 1:
                u[j] = s * K.branch_g(cps[j], 0, float(G[j] @ z))
            elif cm == 2:
                u[j] = -s * K.branch_g(cps[j], 1, -float(G[j] @ z))
            elif fil[j]:
                S.append(j)
            else:
                u[j] = s * min(max(float(H[j] @ z), cp_lo[j]), cp_hi[j])
        for j in [j for j in S if not coupled[j]]:
            u[j] = (float(gB[j] @ F) - float(gA[j] @ z)) / gd[j]        # Filippov equivalent value
        S = [j for j in S if coupled[j]]
        if S:
            M = GD[np.ix_(S, S)]
            r = gB[S] @ F - gA[S] @ z - GD[S] @ u
            if not np.all(np.isfinite(M)) or np.linalg.cond(M) > 1e12:
                raise NumericalError(
                    f"system: compensation rows {', '.join(str(j + 1) for j in S)} slide on w = 0 together "
                    f"and their block of G·D is singular: the equivalent values (Filippov) are not unique")
            u[S] = np.linalg.solve(M, r)
        return u

    def comp_term(z: np.ndarray, cms: tuple[int, ...], F: np.ndarray, u: np.ndarray | None = None,
                  skip: int = -1) -> np.ndarray:
        """Σⱼ Dⱼ·uⱼ over the active rows (row ``skip`` left out)."""
        u = comp_values(z, cms, F) if u is None else u
        out = np.zeros(nz)
        for j in range(q):
            if active[j] and j != skip and cms[j]:
                out += D[:, j] * u[j]
        return out

    def rhs_factory(cms: tuple[int, ...]):
        def rhs(t: float, Y: np.ndarray) -> np.ndarray:
            z = Y[:nz]
            F, zd = lugre_force(z, Y[nz:])
            out = np.empty(nz + p)
            out[:nz] = A @ z - B @ F + comp_term(z, cms, F)
            out[nz:] = zd
            return out
        return rhs

    def one_sided(z: np.ndarray, j: int, cms: tuple[int, ...], F: np.ndarray) -> tuple[float, float]:
        """ẇⱼ with row j on its + and − branch (the other rows as they are; rows sliding on their
        w = 0 keep their equivalent values against row j's branch)."""
        out = []
        for br in (1, 2):
            c_ = cms[:j] + (br,) + cms[j + 1:]
            u = comp_values(z, c_, F)
            rest = A @ z - B @ F + comp_term(z, c_, F, u, skip=j)
            out.append(float(G[j] @ (rest + D[:, j] * u[j])))
        return out[0], out[1]

    def comp_mode_at(z: np.ndarray, zeta: np.ndarray, j: int, cms: tuple[int, ...]) -> int:
        w = float(G[j] @ z)
        if w > 0:
            return 1
        if w < 0:
            return 2
        F, _ = lugre_force(z, zeta)
        wp, wm = one_sided(z, j, cms, F)
        if wp > 0 and wm > 0:
            return 1
        if wp < 0 and wm < 0:
            return 2
        if fil[j] and wp <= 0 <= wm:
            return 3                                          # attracting: slide on w = 0
        if not fil[j]:
            if wp == 0.0:                                     # grazing / resting on w = 0
                return 3
            return 1 if wp > 0 else 2
        return 1                                              # repulsive: leave to one side

    Y = np.r_[z0, zeta0]
    cms: tuple[int, ...] = (0,) * q
    for j in range(q):
        if active[j]:
            cms = cms[:j] + (comp_mode_at(z0, zeta0, j, cms),) + cms[j + 1:]
    t = 0.0
    Ts, Ys, modes = [np.array([0.0])], [Y.reshape(-1, 1)], [[cms]]
    events: list[Event] = []
    ring: list[float] = []
    status = SimStatus.COMPLETED
    nfev = 0
    # ζᵢ lives on the presliding scale Fsᵢ/σ0ᵢ: its absolute tolerance is scaled to it
    zeta_scale = np.array([max(abs(x) for x in m.curve.rest_interval()) / m.sigma0 for m in models])
    atol_vec = np.r_[np.full(nz, atol), np.minimum(atol, 1e-6 * zeta_scale)]
    kw: dict[str, Any] = {"rtol": rtol, "atol": atol_vec}
    if max_step is not None:
        kw["max_step"] = float(max_step)

    def code(z: np.ndarray, cms_: tuple[int, ...], raw: bool = True) -> int:
        v = C @ z
        return sum(_code(float(v[i]), (cms_[i] if i < q and (raw or (active[i] and not loop_merged)) else 0))
                   * 100 ** i for i in range(p))

    loop_merged = bool(getattr(loop, "merged", False))
    while t < t_end:
        if time.perf_counter() - wall0 > max_wall_s:
            status = SimStatus.WALL_TIME
            break
        evs, rows_of = [], []
        for j in range(q):
            if not active[j]:
                continue
            cm = cms[j]
            if cm in (1, 2):
                def ev_w(tt, YY, _cm=cm, _j=j):
                    w = float(G[_j] @ YY[:nz])
                    return -w if _cm == 1 else w
                ev_w.terminal, ev_w.direction = True, 1
                evs.append(ev_w)
                rows_of.append(j)
            elif cm == 3:
                if fil[j]:
                    def ev_hi(tt, YY, _j=j, _cms=cms):
                        F, _ = lugre_force(YY[:nz], YY[nz:])
                        return comp_values(YY[:nz], _cms, F)[_j] / s - hull_hi[_j]
                    def ev_lo(tt, YY, _j=j, _cms=cms):
                        F, _ = lugre_force(YY[:nz], YY[nz:])
                        return hull_lo[_j] - comp_values(YY[:nz], _cms, F)[_j] / s
                    for e in (ev_hi, ev_lo):
                        e.terminal, e.direction = True, 1
                        evs.append(e)
                        rows_of.append(j)
                else:
                    def ev_off(tt, YY, _j=j):
                        return abs(float(G[_j] @ YY[:nz])) - atol
                    ev_off.terminal, ev_off.direction = True, 1
                    evs.append(ev_off)
                    rows_of.append(j)
        sol = solve_ivp(rhs_factory(cms), (t, t_end), Y, method=method, events=evs or None, **kw)
        nfev += int(sol.nfev)
        Ts.append(sol.t[1:])
        Ys.append(sol.y[:, 1:])
        modes.append([cms] * (len(sol.t) - 1))
        if sol.status == -1:
            status = SimStatus.STEP_SIZE_UNDERFLOW
            break
        t = float(sol.t[-1])
        Y = sol.y[:, -1].copy()
        if sol.status != 1:
            break
        # ---- a terminal event: switch that compensation row's branch ------------------------
        k = min((i for i, x in enumerate(sol.t_events) if len(x)), key=lambda i: float(sol.t_events[i][0]))
        j = rows_of[k]
        t, Y = float(sol.t_events[k][0]), sol.y_events[k][0].copy()
        old = cms[j]
        z = Y[:nz]
        F, _ = lugre_force(z, Y[nz:])
        if not fil[j]:
            # ẇ does not depend on F̂ (S3–S5): transversal crossing to the side ẇ points to;
            # leaving the rest on w = 0 goes to the side w has reached
            if old in (1, 2) and coupled[j]:
                # ẇⱼ may still depend on F̂ⱼ through a sliding row's equivalent value
                wp, wm = one_sided(z, j, cms, F)
                if (wp > 0) != (wm > 0) or (wp < 0) != (wm < 0):
                    raise NumericalError(
                        f"system: compensation row {j + 1} at t = {t:.6g} s: its rate depends on its own "
                        f"estimate only through another row sliding on w = 0 (G·D coupling), and the two "
                        f"one-sided rates {wp:.3g}, {wm:.3g} differ in sign: not handled by the LuGre plant")
                new = 1 if wp > 0 else (2 if wp < 0 else 3)
            elif old in (1, 2):
                wd = float(gA[j] @ z) - float(gB[j] @ F) + float(G[j] @ comp_term(z, cms[:j] + (0,) + cms[j + 1:], F))
                new = 1 if wd > 0 else (2 if wd < 0 else 3)
            else:
                new = 1 if float(G[j] @ z) > 0 else 2
        else:
            # one-sided ẇ with either branch of F̂ (Filippov): both > 0 / both < 0 → that side;
            # pointing towards w = 0 from both sides → slide with the equivalent value
            wp, wm = one_sided(z, j, cms, F)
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
                    events.append(_event(multi, t, EventKind.REPULSIVE, z, code(z, cms), code(z, cms), j))
        after = cms[:j] + (new,) + cms[j + 1:]
        if old in (1, 2):
            kind = EventKind.COMP_CROSSING if new in (1, 2) else EventKind.COMP_SLIDE
        else:
            kind = EventKind.COMP_RELEASE
        events.append(_event(multi, t, kind, z, code(z, cms), code(z, after), j))
        Ts.append(np.array([t]))
        Ys.append(Y.reshape(-1, 1))
        modes.append([after])
        cms = after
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
    cm_rows = [c_ for block in modes for c_ in block]
    z_arr = np.ascontiguousarray(Yall[:, :nz])
    zeta = Yall[:, nz:].copy()
    f_arr = np.empty_like(z_arr)
    m_arr = np.empty(len(t_arr), dtype=np.int64)
    for i in range(len(t_arr)):
        f_arr[i] = rhs_factory(cm_rows[i])(t_arr[i], Yall[i])[:nz]
        m_arr[i] = code(z_arr[i], cm_rows[i], raw=False)
    final = z_arr[-1].copy()
    if not multi:
        zeta = zeta[:, 0].copy()
    for a in (t_arr, z_arr, f_arr, m_arr, final, zeta):
        a.setflags(write=False)

    def per(x: np.ndarray) -> Any:
        return [float(v) for v in x] if multi else float(x[0])

    reg = {"name": "none: LuGre dynamic friction plant (beyond the thesis, SPEC §1), "
                   "not a regularisation" + (f", one bristle state per contact ({p} contacts)" if multi else ""),
           "model": [m.describe() for m in models] if multi else models[0].describe(),
           "sigma0": per(s0), "sigma1": per(s1), "sigma2": per(s2),
           "presliding_scale": per(zeta_scale), "atol_bristle": per(atol_vec[nz:]),
           "solver": f"scipy solve_ivp {method}", "rtol": rtol, "atol": atol,
           "compensation": "static law at the estimate; switchings located as events"}
    stats = {"bristle": zeta, "bristle_final": per(Yall[-1, nz:]), "nfev": nfev,
             "t_reached": float(t_arr[-1]), "sigma0": per(s0), "sigma1": per(s1), "sigma2": per(s2)}
    if multi:
        stats["contacts"] = p
    return Trajectory(t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
                      final_mode=int(m_arr[-1]), status=status, method="lugre",
                      regularisation=reg, monodromy=None,
                      wall_time_s=time.perf_counter() - wall0, zdot=f_arr, stats=stats)


def _event(multi: bool, t: float, kind: EventKind, z: np.ndarray, before: int, after: int, row: int) -> Event:
    """An event of compensation row ``row`` (p contacts: a ``ContactEvent`` naming its contact)."""
    if multi:
        from workbench.verify.simulation.multi import ContactEvent

        return ContactEvent(t, kind, z.copy(), before, after, contact=row, compensation=True)
    return Event(t, kind, z.copy(), before, after)


def law_kernel(curve: Any) -> np.ndarray:
    """Kernel params (2, 6) of a LuGre curve (the static law object)."""
    return np.asarray(curve.kernel_params(), dtype=float)


def _code(v: float, cm: int) -> int:
    fm = K.SLIP_POS if v > 0 else (K.SLIP_NEG if v < 0 else K.STICK)
    return 10 * fm + int(cm)
