"""The closed loop every structure S1–S6 reduces to (docs/ARCHITECTURE.md, SPEC §3):

    ż = A z − b·F(c·z) + d·s·F̂(g·z)

``F`` is the plant friction (set-valued at v = c·z = 0, rest interval (−Fs⁻, Fs⁺)), ``F̂`` the
compensation law evaluated at w = g·z; at w = 0 it takes the value clip(h·z) to the comp law's
rest interval ([6.11]: min(|N x̂|, Fs)·sign(N x̂)).  With ``merged=True`` (S6) F̂ is evaluated at the
true contact velocity and the loop is the single law F − s·F̂ with the convexified rest set
(1 − s)·[−Fs⁻, Fs⁺] ([7.9]–[7.10]); ``d``, ``g``, ``h`` are then ignored.

The friction laws enter as their ``kernel_params()`` arrays: shape (2, 6), rows (+ branch,
− branch), columns ``KIND, FC, FS, VS, DELTA, FV``; the force is +g⁺(v) for v > 0 and −g⁻(|v|) for
v < 0 with g(s) = FC + (FS − FC)·shape(s/VS) + FV·s (KIND 0 Coulomb, 1 exponential, 2 rational,
3 square root g = FS − FC·√s + FV·s).

Mode codes used by :meth:`ClosedLoop.vector_field` and the simulator: ``10*fm + cm`` with the
friction mode fm (0 stick, 1 slip⁺, 2 slip⁻, 3 rest on a repulsive set) and the compensation mode
cm (0 none, 1 w > 0, 2 w < 0, 3 w ≡ 0); see :mod:`workbench.verify.simulation._kernels`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.models.friction import kernel_kind
from workbench.verify.simulation.aot import kernels as _kernels

K = _kernels()   # the compiled module of the kernels when built and fresh, else numba's JIT (aot.kernels)

__all__ = ["ClosedLoop", "mode_code", "mode_name", "FRICTION_MODES", "COMP_MODES"]

FRICTION_MODES = {K.STICK: "stick", K.SLIP_POS: "slip+", K.SLIP_NEG: "slip-",
                  K.REST_REPULSIVE: "rest(repulsive)"}
COMP_MODES = {K.COMP_NONE: "", K.COMP_POS: "comp+", K.COMP_NEG: "comp-", K.COMP_ZERO: "comp0"}


def mode_code(friction_mode: int, comp_mode: int = 0) -> int:
    """Combined mode code ``10*fm + cm``."""
    return 10 * int(friction_mode) + int(comp_mode)


def mode_name(code: int) -> str:
    """Readable name of a mode code, e.g. ``11 -> 'slip+/comp+'``."""
    fm, cm = divmod(int(code), 10)
    name = FRICTION_MODES.get(fm, f"?{fm}")
    return f"{name}/{COMP_MODES[cm]}" if COMP_MODES.get(cm) else name


def _vec(x, nz: int, name: str) -> np.ndarray:
    a = np.zeros(nz) if x is None else np.array(x, dtype=float).reshape(-1)
    if a.shape != (nz,):
        raise ValueError(f"ClosedLoop.{name} must have shape ({nz},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"ClosedLoop.{name} has non-finite entries")
    a.setflags(write=False)
    return a


def _law(x, name: str) -> np.ndarray:
    p = np.array(x, dtype=float)
    if p.shape != (2, 6):
        raise ValueError(f"ClosedLoop.{name} must be kernel params of shape (2, 6), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"ClosedLoop.{name} has non-finite entries")
    for r, row in enumerate(p):
        kind = row[K.KIND]
        try:
            known = kernel_kind(kind)          # the kinds of models.friction.KERNEL_KINDS
        except ValueError as exc:
            raise ValueError(f"ClosedLoop.{name}[{r}]: {exc}") from None
        if known.code not in K.TWIN_KINDS:
            raise ValueError(f"ClosedLoop.{name}[{r}]: kernel KIND {known.code} ({known.name}) has no compiled "
                             f"twin in workbench.verify.simulation._kernels (it evaluates {list(K.TWIN_KINDS)})")
        if row[K.FS] < 0 or row[K.FC] < 0:
            raise ValueError(f"ClosedLoop.{name}[{r}]: FC and FS must be ≥ 0")
        if kind in (1.0, 2.0):
            if row[K.VS] <= 0:
                raise ValueError(f"ClosedLoop.{name}[{r}]: Stribeck law needs VS > 0")
            if row[K.DELTA] <= 0:
                raise ValueError(f"ClosedLoop.{name}[{r}]: Stribeck law needs DELTA > 0")
    p.setflags(write=False)
    return p


@dataclass(frozen=True, eq=False)
class ClosedLoop:
    """ż = A z − b·F(c·z) + d·s·F̂(g·z) (field table in docs/ARCHITECTURE.md)."""

    A: np.ndarray
    b: np.ndarray
    c: np.ndarray
    friction: np.ndarray
    d: np.ndarray | None = None
    g: np.ndarray | None = None
    h: np.ndarray | None = None
    compensation: np.ndarray | None = None
    comp_scale: float = 0.0
    merged: bool = False
    position_index: int = 0
    state_names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        A = np.array(self.A, dtype=float)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise ValueError(f"ClosedLoop.A must be square (nz, nz), got shape {A.shape}")
        if not np.all(np.isfinite(A)):
            raise ValueError("ClosedLoop.A has non-finite entries")
        A.setflags(write=False)
        nz = A.shape[0]
        set_ = object.__setattr__
        set_(self, "A", A)
        for name in ("b", "c", "d", "g", "h"):
            set_(self, name, _vec(getattr(self, name), nz, name))
        set_(self, "friction", _law(self.friction, "friction"))
        s = float(self.comp_scale)
        if not np.isfinite(s):
            raise ValueError("ClosedLoop.comp_scale must be finite")
        set_(self, "comp_scale", s)
        if self.compensation is None:
            if s != 0.0:
                raise ValueError("ClosedLoop.compensation is required when comp_scale != 0")
            comp = np.zeros((2, 6))
        else:
            comp = self.compensation
        set_(self, "compensation", _law(comp, "compensation"))
        set_(self, "merged", bool(self.merged))
        cb = float(self.c @ self.b)
        if not cb > 0.0:
            raise ValueError(f"ClosedLoop needs c·b > 0 (friction opposes the contact velocity), "
                             f"got c·b = {cb:g}")
        pi = int(self.position_index)
        if not 0 <= pi < nz:
            raise ValueError(f"ClosedLoop.position_index {pi} out of range for nz = {nz}")
        set_(self, "position_index", pi)
        names = tuple(str(n) for n in self.state_names) or tuple(f"z{i + 1}" for i in range(nz))
        if len(names) != nz:
            raise ValueError(f"ClosedLoop.state_names has {len(names)} names for nz = {nz}")
        set_(self, "state_names", names)

    # ------------------------------------------------------------------ basic properties
    @property
    def nz(self) -> int:
        return self.A.shape[0]

    @property
    def has_compensation(self) -> bool:
        """True when the separate compensation term d·s·F̂(g·z) is active (not merged)."""
        return (not self.merged) and self.comp_scale != 0.0 and bool(np.any(self.d != 0.0))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ClosedLoop):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n))
                   for n in ("A", "b", "c", "friction", "d", "g", "h", "compensation")) and (
            self.comp_scale, self.merged, self.position_index, self.state_names) == (
            other.comp_scale, other.merged, other.position_index, other.state_names)

    def __hash__(self) -> int:
        return hash((self.A.tobytes(), self.b.tobytes(), self.c.tobytes(),
                     self.friction.tobytes(), self.comp_scale, self.merged))

    # ------------------------------------------------------------------ friction sets
    def rest_interval(self) -> tuple[float, float]:
        """The rest set of the (net) friction at v = 0 as documented: (−Fs⁻, Fs⁺), or for a
        merged loop (1 − s)·[−Fs⁻, Fs⁺] generalised to FS⁺ − s·F̂S⁺ and −(FS⁻ − s·F̂S⁻), sorted
        (ends flipped for s > 1)."""
        fr, cp = self.friction, self.compensation
        s = self.comp_scale if self.merged else 0.0
        hi = fr[0, K.FS] - s * cp[0, K.FS]
        lo = -(fr[1, K.FS] - s * cp[1, K.FS])
        return (min(lo, hi), max(lo, hi))

    def stick_interval(self) -> tuple[float, float, bool]:
        """(lo, hi, repulsive) used by the exact simulator for F_eq at v = 0.

        Attracting case: the rest interval united with the one-sided limits F(0±) (they agree
        for Stribeck laws; for Coulomb + static the static interval is wider, for an
        (unphysical) FS < FC law the Filippov hull of the limits is used so that stick/slip is
        consistent).  Repulsive case (the net limits satisfy F(0+) < F(0−), S6 with s > 1):
        (F(0+), F(0−)) and ``repulsive=True``: inside it both one-sided fields point away from
        v = 0."""
        fr, cp = self.friction, self.compensation
        s = self.comp_scale if self.merged else 0.0
        rest_p = fr[0, K.FS] - s * cp[0, K.FS]
        rest_m = -(fr[1, K.FS] - s * cp[1, K.FS])
        lim_p = K.branch_g0(fr, 0) - s * K.branch_g0(cp, 0)
        lim_m = -(K.branch_g0(fr, 1) - s * K.branch_g0(cp, 1))
        if rest_p >= rest_m:
            return (min(rest_m, lim_m), max(rest_p, lim_p), False)
        if lim_p < lim_m:
            return (lim_p, lim_m, True)
        return (lim_m, lim_p, False)

    def comp_rest_interval(self) -> tuple[float, float]:
        """Rest interval (−F̂s⁻, F̂s⁺) of the compensation law (clip of h·z at w = 0)."""
        cp = self.compensation
        return (-cp[1, K.FS], cp[0, K.FS])

    def friction_force(self, v) -> np.ndarray:
        """Net friction force for v ≠ 0 (F, or F − s·F̂ when merged); 0 at v = 0."""
        v = np.asarray(v, dtype=float)
        out = np.array([K.law_force(self.friction, float(x)) for x in v.reshape(-1)])
        if self.merged:
            out -= self.comp_scale * np.array(
                [K.law_force(self.compensation, float(x)) for x in v.reshape(-1)])
        return out.reshape(v.shape)

    # ------------------------------------------------------------------ kernel data
    def kernel_data(self, *, method: int = 0, rtol: float = 1e-10, atol: float = 1e-12,
                    eta: float = 1e-5, eps: float = 1e4, kappa: float | None = None,
                    z_scale: float = 1.0):
        """(A, V, fr, cp, sc): the arrays consumed by the compiled kernels (V: the rows b, c, d,
        g, h, Aᵀc, Aᵀg; sc: the scalar table ``_kernels.SC_*``).  ``packed()`` gives them as the
        single array the kernels use internally."""
        nz = self.nz
        V = np.zeros((K.NV, nz))
        V[K.VB] = self.b
        V[K.VC] = self.c
        comp = self.has_compensation
        if comp:
            V[K.VD] = self.d
            V[K.VG] = self.g
            V[K.VH] = self.h
        V[K.VCA] = self.A.T @ self.c
        V[K.VGA] = self.A.T @ V[K.VG]
        sc = np.zeros(K.NSC)
        s = self.comp_scale
        sc[K.SC_S] = s
        sc[K.SC_CB] = float(self.c @ self.b)
        sc[K.SC_CD] = float(self.c @ V[K.VD])
        sc[K.SC_GB] = float(V[K.VG] @ self.b)
        gd = float(V[K.VG] @ V[K.VD])
        if abs(gd) <= 1e-12 * (np.linalg.norm(V[K.VG]) * np.linalg.norm(V[K.VD]) + 1e-300):
            gd = 0.0
        sc[K.SC_GD] = gd
        lo, hi, rep = self.stick_interval()
        sc[K.SC_LO], sc[K.SC_HI], sc[K.SC_REPULSIVE] = lo, hi, float(rep)
        cp = self.compensation
        sc[K.SC_CPLO], sc[K.SC_CPHI] = self.comp_rest_interval()
        sc[K.SC_CHLO] = min(-cp[1, K.FS], -K.branch_g0(cp, 1))
        sc[K.SC_CHHI] = max(cp[0, K.FS], K.branch_g0(cp, 0))
        fscale = max(abs(lo), abs(hi), 1e-300)
        sc[K.SC_TOLF] = max(100.0 * rtol, 1e-12) * fscale
        sc[K.SC_TOLZ] = 1e-6 * fscale
        sc[K.SC_VTOL] = max(1e-3 * atol, 1e-15 * max(1.0, z_scale))
        # what one accepted step may err in w = g·z: the band of a held F̂ (g·d = 0), as the
        # p-contact kernel's wtolᵤ
        sc[K.SC_WTOL] = max(1.0, float(np.sum(np.abs(V[K.VG])))) * (atol + rtol * z_scale)
        sc[K.SC_ETA] = eta
        sc[K.SC_EPS] = eps
        if kappa is None:
            kappa = self.default_kappa()
        sc[K.SC_KAPPA] = kappa
        sc[K.SC_MERGED] = float(self.merged)
        sc[K.SC_HASCOMP] = float(comp)
        sc[K.SC_METHOD] = float(method)
        return (np.ascontiguousarray(self.A), V, np.ascontiguousarray(self.friction),
                np.ascontiguousarray(cp), sc)

    def packed(self, **kwargs) -> np.ndarray:
        """``_kernels.pack(*self.kernel_data(**kwargs))``."""
        return K.pack(*self.kernel_data(**kwargs))

    def default_kappa(self) -> float:
        """Stuck-phase decay rate of the switch model: κ = −(c·A·b)/(c·b), the loop's own
        velocity damping (Fv/J for the rotating arm, as in [4.4]–[4.5]); 0 if not positive."""
        k = -float(self.c @ self.A @ self.b) / float(self.c @ self.b)
        return max(k, 0.0)

    # ------------------------------------------------------------------ numpy conveniences
    def _check_z(self, z) -> np.ndarray:
        z = np.array(z, dtype=float).reshape(-1)
        if z.shape != (self.nz,):
            raise ValueError(f"state must have shape ({self.nz},), got {z.shape}")
        return z

    def equivalent_force(self, z, comp_mode: int | None = None) -> float:
        """F_eq = c·(A z + d·s·F̂)/(c·b): the friction force that keeps v̇ = 0 (the thesis's Fex)."""
        z = self._check_z(z)
        P = self.packed()
        if comp_mode is None:
            comp_mode = int(K.initial_modes_p(z, P)[1])
        F, _ = K.forces(z, K.STICK, int(comp_mode), P)
        return float(F)

    def initial_mode(self, z) -> int:
        """Mode code the exact simulator assigns to the state z."""
        z = self._check_z(z)
        fm, cm, _, _ = K.initial_modes_p(z, self.packed())
        return mode_code(fm, cm)

    @staticmethod
    def _modes(z: np.ndarray, mode: int | None, P: np.ndarray) -> tuple[int, int]:
        """(friction mode, compensation mode) of a mode code, or the ones z starts in."""
        if mode is None:
            fm, cm, _, _ = K.initial_modes_p(z, P)
        else:
            fm, cm = divmod(int(mode), 10)
        return int(fm), int(cm)

    def forces(self, z, mode: int | None = None) -> tuple[float, float]:
        """(F, s·F̂) the exact simulator applies at z in the given mode code (default: the mode
        :meth:`initial_mode` assigns): stick gives the equivalent force, a held compensation
        (w ≡ 0) its rest value clip(h·z) [6.11] or sliding value — not sign(w) of the state."""
        z = self._check_z(z)
        P = self.packed()
        fm, cm = self._modes(z, mode, P)
        F, Fh = K.forces(z, int(fm), int(cm), P)
        return float(F), float(Fh)

    def forces_along(self, z, modes) -> tuple[np.ndarray, np.ndarray]:
        """:meth:`forces` at every row of ``z`` (K, nz) in the mode codes ``modes`` (K,), e.g. the
        stored points of an exact :class:`~workbench.verify.simulation.trajectory.Trajectory`."""
        z = np.asarray(z, dtype=float).reshape(-1, self.nz)
        modes = np.asarray(modes, dtype=np.int64).reshape(-1)
        if modes.shape[0] != z.shape[0]:
            raise ValueError(f"modes has {modes.shape[0]} entries for {z.shape[0]} states")
        P = self.packed()
        F = np.empty(len(z))
        Fh = np.empty(len(z))
        for k in range(len(z)):
            fm, cm = divmod(int(modes[k]), 10)
            F[k], Fh[k] = K.forces(z[k], fm, cm, P)
        return F, Fh

    def vector_field(self, z, mode: int | None = None) -> np.ndarray:
        """ż in the given mode code (default: the mode :meth:`initial_mode` assigns)."""
        z = self._check_z(z)
        P = self.packed()
        fm, cm = self._modes(z, mode, P)
        out = np.empty(self.nz)
        K.field(z, int(fm), int(cm), P, out)
        return out

    def jacobian(self, z, mode: int | None = None) -> np.ndarray:
        """∂ż/∂z of the smooth field of a mode: A − b·F'(v)·c + d·s·F̂'(w)·g (stick: projected)."""
        z = self._check_z(z)
        P = self.packed()
        fm, cm = self._modes(z, mode, P)
        nz = self.nz
        W = np.empty((nz + 2, nz))
        K.jacobian(z, int(fm), int(cm), P, W)
        return W[2:].copy()

    def describe(self) -> dict[str, Any]:
        lo, hi = self.rest_interval()
        return {
            "nz": self.nz,
            "state_names": list(self.state_names),
            "A": self.A.tolist(), "b": self.b.tolist(), "c": self.c.tolist(),
            "d": self.d.tolist(), "g": self.g.tolist(), "h": self.h.tolist(),
            "friction": self.friction.tolist(), "compensation": self.compensation.tolist(),
            "comp_scale": self.comp_scale, "merged": self.merged,
            "position_index": self.position_index,
            "rest_interval": [lo, hi],
            "rest_repulsive": self.stick_interval()[2],
        }
