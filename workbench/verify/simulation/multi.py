"""Closed loops with p frictional contacts and their exact Filippov simulation (SPEC §2, beyond
the thesis: ``ẋ = A x − B_f F(E_f x) + B u`` with one friction law per contact).

Every structure that makes sense for p contacts reduces to

    ż = A z − Σᵢ bᵢ·Fᵢ(cᵢ·z) + s·Σⱼ dⱼ·F̂ⱼ(gⱼ·z),      F̂ⱼ(0) = clip(hⱼ·z)  [6.11],

with the columns ``B`` (nz×p) and rows ``C`` (p×nz) of the contacts and the columns ``D``
(nz×q), rows ``G``, ``H`` (q×nz) of the compensation inputs (q = p or 0).  :class:`MultiClosedLoop`
holds it; :func:`simulate_multi` integrates it event-driven with a mode per contact and per
compensation input (``workbench.verify.simulation._units``, run by the one event loop ``_event_loop.run_chunk``: the choice of the joint stick solve is
explained there).  The result is the ordinary :class:`~workbench.verify.simulation.trajectory.Trajectory`;
its mode codes are Σᵢ (10·fmᵢ + cmᵢ)·100ⁱ (for p = 1 the 1-contact code 10·fm + cm), its events
are :class:`ContactEvent` (the 1-contact kinds plus the contact index).

A 1-contact :class:`~workbench.verify.simulation.loop.ClosedLoop` (not merged) converts with
:meth:`MultiClosedLoop.from_closed_loop`; the 1-contact simulator stays the fast path for p = 1.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _event_loop
from workbench.verify.simulation import _units as KM
from workbench.verify.simulation.flows import LoopFlow, _fd_jacobian
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.trajectory import Event, EventKind, SimStatus, Trajectory, check_horizon

__all__ = ["MultiClosedLoop", "ContactEvent", "MultiRun", "simulate_multi", "flow_multi", "mode_names",
           "stack_loops", "MultiLoopFlow", "unit_modes"]

_CHUNK_STEPS = 20_000
_CHUNK_EVENTS = 2_048
METHODS = {"exact": KM.METHOD_EXACT, "switch": KM.METHOD_SWITCH}


@dataclass(frozen=True)
class ContactEvent(Event):
    """An :class:`Event` of a p-contact run: ``contact`` is the contact the unit belongs to,
    ``compensation`` whether the unit is that contact's compensation input."""

    contact: int = 0
    compensation: bool = False

    def to_dict(self) -> dict[str, Any]:
        return {**super().to_dict(), "contact": int(self.contact),
                "compensation": bool(self.compensation)}


def _mat(x, shape: tuple[int, int], name: str) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(shape) if x is not None else np.zeros(shape)
    if a.shape != shape:
        raise ValueError(f"MultiClosedLoop.{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"MultiClosedLoop.{name} has non-finite entries")
    a.setflags(write=False)
    return a


def _laws(x, q: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(q, 2, 6) if q else np.zeros((0, 2, 6))
    for j in range(q):
        # the 1-contact validation of one law (one home for the rules)
        from workbench.verify.simulation.loop import _law
        _law(a[j], f"{name}[{j}]")
    a.setflags(write=False)
    return a


def _zero_law(L: np.ndarray) -> bool:
    return bool(np.all(L[:, [K.FC, K.FS, K.FV]] == 0.0))


def _hull(L: np.ndarray) -> tuple[float, float]:
    """Rest interval united with the one-sided limits of a law (``ClosedLoop.stick_interval``,
    attracting case)."""
    return (min(-L[1, K.FS], -K.branch_g0(L, 1)), max(L[0, K.FS], K.branch_g0(L, 0)))


@dataclass(frozen=True, eq=False)
class MultiClosedLoop:
    """ż = A z − B·F(C z) + s·D·F̂(G z), F̂ⱼ(0) = clip(Hⱼ z) (module docstring).

    Attributes
    ----------
    A : (nz, nz)
    B : (nz, p)   columns through which the contact forces act
    C : (p, nz)   rows giving the contact velocities (cᵢ·bᵢ > 0)
    frictions : (p, 2, 6)   kernel params of the contacts' laws (docs/ARCHITECTURE.md)
    D : (nz, q), G, H : (q, nz), compensations : (q, 2, 6)   compensation inputs (q = 0 or p)
    comp_scale : float   s
    position_index : int   index of the controlled position in z
    output_rows : (r, nz)   rows of the outputs whose steady-state error is reported (default:
        the unit row of ``position_index``)
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    frictions: np.ndarray
    D: np.ndarray | None = None
    G: np.ndarray | None = None
    H: np.ndarray | None = None
    compensations: np.ndarray | None = None
    comp_scale: float = 0.0
    position_index: int = 0
    state_names: tuple[str, ...] = field(default=())
    output_rows: np.ndarray | None = None

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        A = np.array(self.A, dtype=float)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise ValueError(f"MultiClosedLoop.A must be square (nz, nz), got shape {A.shape}")
        nz = A.shape[0]
        set_(self, "A", _mat(A, (nz, nz), "A"))
        B = np.array(self.B, dtype=float)
        B = B.reshape(nz, -1) if B.size % nz == 0 and B.size else B
        p = B.shape[1] if B.ndim == 2 else 0
        if p < 1:
            raise ValueError(f"MultiClosedLoop.B must have shape ({nz}, p), got {np.shape(self.B)}")
        set_(self, "B", _mat(B, (nz, p), "B"))
        set_(self, "C", _mat(self.C, (p, nz), "C"))
        set_(self, "frictions", _laws(self.frictions, p, "frictions"))
        q = 0 if self.D is None else np.array(self.D, dtype=float).reshape(nz, -1).shape[1]
        if q not in (0, p):
            raise ValueError(f"MultiClosedLoop.D must have 0 or p = {p} columns, got {q}")
        set_(self, "D", _mat(self.D, (nz, q), "D"))
        set_(self, "G", _mat(self.G, (q, nz), "G"))
        set_(self, "H", _mat(self.H, (q, nz), "H"))
        comps = self.compensations if self.compensations is not None else np.zeros((q, 2, 6))
        set_(self, "compensations", _laws(comps, q, "compensations"))
        s = float(self.comp_scale)
        if not np.isfinite(s):
            raise ValueError("MultiClosedLoop.comp_scale must be finite")
        set_(self, "comp_scale", s)
        for i in range(p):
            cb = float(self.C[i] @ self.B[:, i])
            if not cb > 0.0:
                raise ValueError(f"MultiClosedLoop contact {i + 1} needs c·b > 0, got {cb:g}")
        pi = int(self.position_index)
        if not 0 <= pi < nz:
            raise ValueError(f"MultiClosedLoop.position_index {pi} out of range for nz = {nz}")
        set_(self, "position_index", pi)
        names = tuple(str(n) for n in self.state_names) or tuple(f"z{i + 1}" for i in range(nz))
        if len(names) != nz:
            raise ValueError(f"MultiClosedLoop.state_names has {len(names)} names for nz = {nz}")
        set_(self, "state_names", names)
        rows = np.eye(nz)[[pi]] if self.output_rows is None else self.output_rows
        set_(self, "output_rows", _mat(rows, (np.size(rows) // nz, nz), "output_rows"))

    # ------------------------------------------------------------------ properties
    @property
    def nz(self) -> int:
        return self.A.shape[0]

    @property
    def p(self) -> int:
        """Number of contacts."""
        return self.B.shape[1]

    @property
    def q(self) -> int:
        """Number of compensation inputs (0 or p)."""
        return self.D.shape[1]

    @classmethod
    def from_closed_loop(cls, loop: ClosedLoop) -> "MultiClosedLoop":
        """The p = 1 loop of a (not merged) 1-contact :class:`ClosedLoop`."""
        if loop.merged:
            raise ValueError("MultiClosedLoop: merged loops (S6) have no p-contact form")
        comp = loop.has_compensation
        return cls(A=loop.A, B=loop.b[:, None], C=loop.c[None, :], frictions=loop.friction[None],
                   D=loop.d[:, None] if comp else None, G=loop.g[None, :] if comp else None,
                   H=loop.h[None, :] if comp else None,
                   compensations=loop.compensation[None] if comp else None,
                   comp_scale=loop.comp_scale if comp else 0.0,
                   position_index=loop.position_index, state_names=loop.state_names)

    def stick_intervals(self) -> np.ndarray:
        """(p, 2): every contact's stick interval (rest set united with the one-sided limits)."""
        return np.array([_hull(L) for L in self.frictions]).reshape(self.p, 2)

    def rest_intervals(self) -> np.ndarray:
        """(p, 2): every contact's rest set (−Fs⁻, Fs⁺) at v = 0."""
        return np.array([(-L[1, K.FS], L[0, K.FS]) for L in self.frictions]).reshape(self.p, 2)

    # ------------------------------------------------------------------ kernel data
    def packed(self, **kwargs: Any) -> np.ndarray:
        """``_units.pack(*self.kernel_data(**kwargs))``: the one array the kernels take."""
        return KM.pack(*self.kernel_data(**kwargs))

    def kernel_data(self, *, method: int = KM.METHOD_EXACT, rtol: float = 1e-10,
                    atol: float = 1e-12, eta: float = 1e-5, z_scale: float = 1.0,
                    kappa: float | None = None):
        """(A, R, Bc, Hr, RA, RB, LW, UP, GS): the unit tables of ``_units``."""
        nz, p, q = self.nz, self.p, self.q
        s = self.comp_scale
        U = p + q
        R = np.zeros((U, nz))
        Bc = np.zeros((U, nz))
        Hr = np.zeros((U, nz))
        LW = np.zeros((U, 2, 6))
        UP = np.zeros((U, KM.NUP))
        ftol = max(100.0 * rtol, 1e-12)
        for i in range(p):
            R[i], Bc[i], LW[i] = self.C[i], self.B[:, i], self.frictions[i]
            lo, hi = _hull(self.frictions[i])
            UP[i, KM.UP_TYPE] = KM.OFF if _zero_law(self.frictions[i]) else KM.FIL
            UP[i, KM.UP_SCALE] = 1.0
            UP[i, KM.UP_LO], UP[i, KM.UP_HI] = lo, hi
        for j in range(q):
            u = p + j
            d, g = self.D[:, j], self.G[j]
            R[u], Bc[u], Hr[u], LW[u] = g, -d, self.H[j], self.compensations[j]
            UP[u, KM.UP_KIND] = 1.0
            UP[u, KM.UP_SCALE] = s
            cp = self.compensations[j]
            UP[u, KM.UP_CLO], UP[u, KM.UP_CHI] = -cp[1, K.FS], cp[0, K.FS]
            gd = float(g @ d)
            if abs(gd) <= 1e-12 * (np.linalg.norm(g) * np.linalg.norm(d) + 1e-300):
                gd = 0.0
            if s == 0.0 or not np.any(d != 0.0) or _zero_law(cp):
                UP[u, KM.UP_TYPE] = KM.OFF
            else:
                UP[u, KM.UP_TYPE] = KM.CLIP if gd == 0.0 else KM.FIL
            lo, hi = _hull(cp)
            UP[u, KM.UP_LO], UP[u, KM.UP_HI] = sorted((s * lo, s * hi))
        for u in range(U):
            fscale = max(abs(UP[u, KM.UP_LO]), abs(UP[u, KM.UP_HI]), 1e-300)
            UP[u, KM.UP_TOLF] = ftol * fscale
            UP[u, KM.UP_TOLZ] = 1e-6 * fscale
            rb = float(R[u] @ Bc[u])
            kap = -float(R[u] @ self.A @ Bc[u]) / rb if rb > 0 else 0.0
            UP[u, KM.UP_KAPPA] = max(kap, 0.0) if kappa is None else float(kappa)
            # what one accepted step may err in r·z (the band of a held CLIP unit)
            UP[u, KM.UP_WTOL] = max(1.0, float(np.sum(np.abs(R[u])))) * (atol + rtol * z_scale)
        GS = np.zeros(KM.NGS)
        GS[KM.GS_VTOL] = max(1e-3 * atol, 1e-15 * max(1.0, z_scale))
        GS[KM.GS_WTOL] = atol
        GS[KM.GS_ETA] = eta
        GS[KM.GS_METHOD] = method
        GS[KM.GS_P] = p
        GS[KM.GS_WREST] = max(1.0, float(np.max(np.sum(np.abs(self.A), axis=1))))
        RA = R @ self.A
        RB = R @ Bc.T
        c = np.ascontiguousarray
        return tuple(c(x) for x in (self.A, R, Bc, Hr, RA, RB, LW, UP, GS))

    # ------------------------------------------------------------------ numpy conveniences
    def initial_modes(self, z) -> np.ndarray:
        """Mode of every unit (contacts, then compensation inputs) the simulator assigns to z:
        0 held, 1 positive, 2 negative."""
        z = np.array(z, dtype=float).reshape(self.nz)
        return _initial_modes(self, z, self.kernel_data())

    def forces(self, z, modes=None) -> np.ndarray:
        """Unit values φ (contact forces Fᵢ, then s·F̂ⱼ) at z in ``modes`` (default: initial)."""
        z = np.array(z, dtype=float).reshape(self.nz)
        P = self.packed()
        m = self.initial_modes(z) if modes is None else np.asarray(modes, dtype=np.int64)
        phi = np.zeros(self.p + self.q)
        KM.values_p(z, m, P, phi)
        return phi

    def vector_field(self, z, modes=None) -> np.ndarray:
        """ż in ``modes`` (default: the modes :meth:`initial_modes` assigns)."""
        z = np.array(z, dtype=float).reshape(self.nz)
        P = self.packed()
        U = self.p + self.q
        m = self.initial_modes(z) if modes is None else np.asarray(modes, dtype=np.int64)
        out = np.empty(self.nz)
        W = np.zeros((U + 4, max(U, self.nz, 1)))
        KM.rhs_p(z, m, False, P, out, W, np.empty(U, dtype=np.int64))
        return out

    def describe(self) -> dict[str, Any]:
        return {"nz": self.nz, "p": self.p, "q": self.q, "state_names": list(self.state_names),
                "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "G": self.G.tolist(), "H": self.H.tolist(),
                "frictions": self.frictions.tolist(), "compensations": self.compensations.tolist(),
                "comp_scale": self.comp_scale, "position_index": self.position_index,
                "rest_intervals": self.rest_intervals().tolist()}


def stack_loops(a: MultiClosedLoop, b: MultiClosedLoop) -> MultiClosedLoop:
    """Two decoupled loops as one loop with p_a + p_b contacts (block-diagonal; a loop without
    compensation gets inputs of zeros).  Both must use the same compensation scale or none."""
    from scipy.linalg import block_diag

    def comp(x: MultiClosedLoop):
        if x.q:
            return x.D, x.G, x.H, x.compensations
        return (np.zeros((x.nz, x.p)), np.zeros((x.p, x.nz)), np.zeros((x.p, x.nz)),
                np.zeros((x.p, 2, 6)))

    s = a.comp_scale if a.q else b.comp_scale
    if a.q and b.q and a.comp_scale != b.comp_scale:
        raise ValueError("stack_loops: the two loops have different compensation scales")
    (Da, Ga, Ha, La), (Db, Gb, Hb, Lb) = comp(a), comp(b)
    q = a.q or b.q
    return MultiClosedLoop(
        A=block_diag(a.A, b.A), B=block_diag(a.B, b.B), C=block_diag(a.C, b.C),
        frictions=np.concatenate([a.frictions, b.frictions]),
        D=block_diag(Da, Db) if q else None, G=block_diag(Ga, Gb) if q else None,
        H=block_diag(Ha, Hb) if q else None,
        compensations=np.concatenate([La, Lb]) if q else None, comp_scale=s if q else 0.0,
        position_index=a.position_index, state_names=a.state_names + b.state_names)


def mode_names(code: int, p: int) -> list[str]:
    """Readable names of a p-contact mode code, one per contact (1-contact names)."""
    from workbench.verify.simulation.loop import mode_name
    return [mode_name((int(code) // 100 ** i) % 100) for i in range(p)]


def simulate_multi(loop: MultiClosedLoop, z0, t_end: float, *, method: str = "exact",
                   rtol: float = 1e-10, atol: float = 1e-12, eta: float = 1e-5,
                   max_events: int = 100_000, max_wall_s: float = 60.0,
                   sensitivity: bool = False, t0: float = 0.0, store_every: int = 1,
                   kappa: float | None = None, zeno_window: float | None = None,
                   h_max: float | None = None) -> Trajectory:
    """Simulate the p-contact ``loop`` from ``z0`` (arguments as
    :func:`workbench.verify.simulation.simulator.simulate`; ``method`` "exact" or "switch")."""
    if not isinstance(loop, MultiClosedLoop):
        raise TypeError("simulate_multi needs a MultiClosedLoop")
    if method not in METHODS:
        raise ValueError(f"method must be one of {sorted(METHODS)}, got {method!r}")
    if sensitivity and method != "exact":
        raise ValueError("sensitivity=True needs method='exact'")
    nz = loop.nz
    z0 = np.array(z0, dtype=float).reshape(-1)
    if z0.shape != (nz,) or not np.all(np.isfinite(z0)):
        raise ValueError(f"z0 must be finite with shape ({nz},), got {z0.shape}")
    t0, t_end = check_horizon(t0, t_end)
    for bad, message in ((not (rtol > 0 and atol > 0), "rtol and atol must be positive"),
                         (method == "switch" and not eta > 0, "eta must be positive")):
        if bad:
            raise ValueError(message)
    store_every = max(1, int(store_every))
    wall0 = time.perf_counter()
    from workbench.verify.budget import remaining as _budget_left

    max_wall_s = min(float(max_wall_s), _budget_left())   # the run's one wall-time budget
    run = MultiRun(loop, z0, t0=t0, method=method, rtol=rtol, atol=atol, eta=eta, kappa=kappa,
                   sensitivity=sensitivity, store_every=store_every, max_events=max_events,
                   zeno_dt=float(zeno_window) if zeno_window is not None
                   else 1e-9 * max(1.0, t_end - t0),
                   h_max=float(h_max) if h_max is not None else max(t_end - t0, 1e-300),
                   z_scale=float(np.max(np.abs(z0))))
    data, UP, y, modes, st, ist = run.data, run.data[7], run.y, run.modes, run.st, run.ist
    parts: list[tuple] = []
    while True:
        status, pts, evs = run.chunk(t_end)
        parts.append(pts + evs)
        if status != K.ST_CONTINUE:
            break
        if time.perf_counter() - wall0 > max_wall_s:
            status = K.ST_WALL_TIME
            break
    cols = list(zip(*parts))
    t_arr, z_arr, f_arr, m_arr = (np.concatenate(c) for c in cols[:4])
    code = run.code
    if status == K.ST_WALL_TIME and (len(t_arr) == 0 or t_arr[-1] != st[0]):
        t_arr = np.append(t_arr, st[0])
        z_arr = np.vstack([z_arr, y[:nz]])
        f_arr = np.vstack([f_arr, f_arr[-1:] if len(f_arr) else np.zeros((1, nz))])
        m_arr = np.append(m_arr, code)
    Et, Ek, Ez, Efr, Eto, Eu = (np.concatenate(c) for c in cols[4:])
    p = loop.p
    events: list[Event] = [
        ContactEvent(float(et), EventKind.from_code(ek), ez.copy(), int(ef), int(eto),
                     contact=int(eu) % p, compensation=bool(eu >= p))
        for et, ek, ez, ef, eto, eu in zip(Et, Ek, Ez, Efr, Eto, Eu)]
    final = y[:nz].copy()
    mono = y[nz:].reshape(nz, nz).copy() if sensitivity else None
    for a in (t_arr, z_arr, m_arr, f_arr, final):
        a.setflags(write=False)
    reg: dict[str, Any]
    if method == "exact":
        reg = {"name": "none (exact Filippov events, p contacts)", "rtol": rtol, "atol": atol,
               "stick_force_tolerance": [float(x) for x in UP[:, KM.UP_TOLF]],
               "surface_offset": float(data[8][KM.GS_VTOL]),
               "stick_solve": "enumeration of the mode combinations (held first)"}
    else:
        reg = {"name": "switch model [2.13], [4.3] per contact (Leine et al. 1998)", "eta": eta,
               "kappa": [float(x) for x in UP[:, KM.UP_KAPPA]], "rtol": rtol, "atol": atol,
               "note": "numerical device, not the model: bands |v_i| <= eta, stuck contacts "
                       "solved together with c_i·dz/dt = -kappa_i·v_i"}
    return Trajectory(
        t=t_arr, z=z_arr, modes=m_arr, events=events, final_state=final,
        final_mode=int(m_arr[-1]) if len(m_arr) else code, status=SimStatus.from_code(status),
        method=method, regularisation=reg, monodromy=mono,
        wall_time_s=time.perf_counter() - wall0, zdot=f_arr,
        stats={"steps": int(ist[2]), "rejected": int(ist[3]), "t_reached": float(st[0]),
               "contacts": p, "zeno_resolutions": int(ist[6])})


class MultiRun:
    """A resumable run of the p-contact kernel: the state the kernel carries between chunks
    (time, step size, unit modes, counters, Zeno rings) and preallocated output buffers.

    :func:`simulate_multi` runs one to the end; the sampled-data simulation
    (:mod:`workbench.verify.simulation.sampled`) resumes one between samples with a new held
    input (:meth:`set_state`).  Arguments as :func:`simulate_multi`; ``cap_points`` and
    ``cap_events`` size the buffers of one :meth:`chunk`.
    """

    def __init__(self, loop: MultiClosedLoop, z0: np.ndarray, *, t0: float = 0.0,
                 method: str = "exact", rtol: float = 1e-10, atol: float = 1e-12,
                 eta: float = 1e-5, kappa: float | None = None, sensitivity: bool = False,
                 store_every: int = 1, max_events: int = 100_000, zeno_dt: float = 1e-9,
                 h_max: float = 1e300, z_scale: float = 1.0, max_steps: int = _CHUNK_STEPS,
                 cap_points: int | None = None, cap_events: int = _CHUNK_EVENTS) -> None:
        self.loop = loop
        nz = self.nz = loop.nz
        self.data = loop.kernel_data(method=METHODS[method], rtol=rtol, atol=atol, eta=eta,
                                     z_scale=z_scale, kappa=kappa)
        self.P = KM.pack(*self.data)
        U = self.data[7].shape[0]
        z0 = np.asarray(z0, dtype=float).reshape(nz)
        self.modes = (_initial_modes(loop, z0, self.data) if method == "exact"
                      else np.ones(U, dtype=np.int64))
        self.sensitivity = bool(sensitivity)
        self.y = np.zeros(nz + nz * nz if sensitivity else nz)
        self.y[:nz] = z0
        if sensitivity:
            self.y[nz:] = np.eye(nz).reshape(-1)
        self.st = np.array([float(t0), 0.0])
        self.ist = np.zeros(7, dtype=np.int64)
        self.ring = np.zeros((U, KM.ZENO_RING + 1))
        self.zt_last = np.full(U, -np.inf)
        self.rtol, self.atol = float(rtol), float(atol)
        self.store_every, self.max_steps = max(1, int(store_every)), int(max_steps)
        self.max_events, self.zeno_dt, self.h_max = int(max_events), float(zeno_dt), float(h_max)
        cap_p = (cap_points if cap_points is not None
                 else self.max_steps // self.store_every + 4 * cap_events + 16)
        cap_e = max(int(cap_events), 2 * U + 16)
        self._pts = (np.empty(cap_p), np.empty((cap_p, nz)), np.empty((cap_p, nz)),
                     np.empty(cap_p, dtype=np.int64))
        self._evs = (np.empty(cap_e), np.empty(cap_e, dtype=np.int64), np.empty((cap_e, nz)),
                     np.empty(cap_e, dtype=np.int64), np.empty(cap_e, dtype=np.int64),
                     np.empty(cap_e, dtype=np.int64))

    @property
    def t(self) -> float:
        """Time reached [s]."""
        return float(self.st[0])

    @property
    def code(self) -> int:
        """The mode code of the current unit modes (module docstring)."""
        return int(KM.code_p(self.modes, self.P, self.loop.p))

    def set_state(self, index: int, value: float) -> None:
        """Set state entry ``index`` (e.g. a held input) before the next :meth:`chunk`; the
        segment start is stored again and the modes are re-decided at the start of the chunk
        (a guard violated by the jump is a zero-length event)."""
        self.y[index] = float(value)
        self.ist[1] = 0

    def skip_to(self, t1: float) -> None:
        """Advance the time only (the caller proved that the state rests)."""
        self.st[0] = float(t1)

    def chunk(self, t_end: float) -> tuple[int, tuple, tuple]:
        """One call of the kernel towards ``t_end``: ``(status, (t, z, ż, modes), (t, kind, z,
        from, to, unit))`` with copies of the filled parts of the buffers."""
        status, n_p, n_e = _event_loop.run_chunk(
            self.P, self.y, self.modes, self.st, self.ist, self.ring, self.zt_last,
            float(t_end), self.rtol, self.atol, self.sensitivity, self.store_every,
            self.max_steps, self.max_events, self.zeno_dt, self.h_max, *self._pts, *self._evs)
        return (int(status), tuple(a[:n_p].copy() for a in self._pts),
                tuple(a[:n_e].copy() for a in self._evs))



def _initial_modes(loop: MultiClosedLoop, z0: np.ndarray, data: tuple) -> np.ndarray:
    """Initial modes with the given kernel data."""
    U = data[1].shape[0]
    out = np.zeros(U, dtype=np.int64)
    W = np.zeros((U + 4, max(U, loop.nz, 1)))
    KM.classify_p(z0, KM.pack(*data), out, W)
    return out


def flow_multi(loop: MultiClosedLoop, z0, T: float, *, sensitivity: bool = True, **kwargs):
    """The flow map φ_T(z0): ``(zT, Phi, traj)`` (Phi with the saltation matrices of every
    switching surface of every contact); usable as a ``workbench.verify.orbits.shooting.CallableFlow``."""
    t0 = kwargs.pop("t0", 0.0)
    traj = simulate_multi(loop, z0, t0 + T, sensitivity=sensitivity, t0=t0, **kwargs)
    return (traj.final_state.copy(), None if traj.monodromy is None else traj.monodromy.copy(),
            traj)


def unit_modes(code: int, loop: MultiClosedLoop) -> np.ndarray:
    """The unit modes (contacts, then compensation inputs; 0 held, 1 +, 2 −) of a mode code."""
    p, q = loop.p, loop.q
    out = np.ones(p + q, dtype=np.int64)
    for i in range(p):
        pair = (int(code) // 100 ** i) % 100
        fm, cm = divmod(pair, 10)
        out[i] = fm if fm in (0, 1, 2) else 0
        if q:
            out[p + i] = 0 if cm == 3 else (cm if cm in (1, 2) else 1)
    return out


class MultiLoopFlow(LoopFlow):
    """A :class:`MultiClosedLoop` as a :class:`workbench.verify.orbits.shooting.Flow` (shooting, Floquet
    multipliers, the limit-cycle search work unchanged): the shared
    :class:`~workbench.verify.simulation.flows.LoopFlow` with :func:`simulate_multi` as the
    simulator; the Poincaré section is contact 1's velocity."""

    def __init__(self, loop: MultiClosedLoop, *, rtol: float = 1e-10, atol: float = 1e-12,
                 max_events: int | None = None, max_wall_s: float | None = 20.0,
                 odd: bool | None = None):
        self.loop = loop
        self.method = "exact"
        self.rtol, self.atol = rtol, atol
        self.max_events = max_events
        self.max_wall_s = max_wall_s
        self.n = loop.nz
        self.c = np.asarray(loop.C[0], dtype=float)
        nzc = np.flatnonzero(np.abs(self.c) > 0)
        self.section_index = int(nzc[0]) if nzc.size == 1 else int(np.argmax(np.abs(self.c)))
        self.state_names = loop.state_names
        if odd is None:
            laws = np.concatenate([loop.frictions, loop.compensations])
            odd = bool(np.allclose(laws[:, 0], laws[:, 1]))
        self.odd = bool(odd)

    def vector_field(self, z):
        return self.loop.vector_field(np.asarray(z, dtype=float))

    def vf_jacobian(self, z):
        return _fd_jacobian(self.vector_field, np.asarray(z, dtype=float), 1e-8)

    def _run(self, z0, t_end, **kw):
        return simulate_multi(self.loop, z0, t_end, **kw)
