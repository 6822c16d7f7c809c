"""The closed loop every structure S1–S6 reduces to, for p ≥ 1 friction contacts
(docs/ARCHITECTURE.md, SPEC §2, §3):

    ż = A z − Σᵢ bᵢ·Fᵢ(cᵢ·z) + s·Σⱼ dⱼ·F̂ⱼ(gⱼ·z),      F̂ⱼ(0) = clip(hⱼ·z)  [6.11],

with the columns ``B`` (nz×p) and rows ``C`` (p×nz) of the contacts and the columns ``D``
(nz×q), rows ``G``, ``H`` (q×nz) of the compensation inputs (q = 0 or p).  One contact (p = 1) is
the case the thesis treats, written ż = A z − b·F(c·z) + d·s·F̂(g·z): ``loop.b``, ``loop.c``,
``loop.friction``, ``loop.d``, ``loop.g``, ``loop.h`` and ``loop.compensation`` are the views of
that case (an ``AttributeError`` for p > 1), and ``ClosedLoop(A=..., b=..., c=..., friction=...)``
builds it (as python-control's ``StateSpace``: MIMO is the type, SISO its 1×1 case).

``F`` is the plant friction (set-valued at v = c·z = 0, rest interval (−Fs⁻, Fs⁺)), ``F̂`` the
compensation law evaluated at w = g·z; at w = 0 it takes the value clip(h·z) to the comp law's
rest interval ([6.11]: min(|N x̂|, Fs)·sign(N x̂)).  With ``merged=True`` (S6, one contact) F̂ is
evaluated at the true contact velocity and the loop is the single law F − s·F̂ with the
convexified rest set (1 − s)·[−Fs⁻, Fs⁺] ([7.9]–[7.10]); ``d``, ``g``, ``h`` are then ignored.

The friction laws enter as their ``kernel_params()`` arrays: shape (2, 6), rows (+ branch,
− branch), columns ``KIND, FC, FS, VS, DELTA, FV``; the force is +g⁺(v) for v > 0 and −g⁻(|v|) for
v < 0 with g(s) = FC + (FS − FC)·shape(s/VS) + FV·s (KIND 0 Coulomb, 1 exponential, 2 rational,
3 square root g = FS − FC·√s + FV·s).

Compiled kernels: a 1-contact loop (merged or not) runs on
:mod:`workbench.verify.simulation._kernels` (:meth:`ClosedLoop.kernel_data`), a loop of p > 1
contacts on :mod:`workbench.verify.simulation._units` (:meth:`ClosedLoop.kernel_data_multi`,
which also encodes a not merged 1-contact loop as p = 1 units, e.g. for
:func:`~workbench.verify.simulation.multi.simulate_multi`).

Mode codes used by :meth:`ClosedLoop.vector_field` and the simulator: ``10*fm + cm`` with the
friction mode fm (0 stick, 1 slip⁺, 2 slip⁻, 3 rest on a repulsive set) and the compensation mode
cm (0 none, 1 w > 0, 2 w < 0, 3 w ≡ 0); see :mod:`workbench.verify.simulation._kernels`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from workbench.models.friction import kernel_kind
from workbench.verify.simulation._unit_pack import pack as _pack_units
from workbench.verify.simulation.aot import kernels as _kernels

K = _kernels()   # the compiled module of the kernels when built and fresh, else numba's JIT (aot.kernels)


KM = _kernels("units")   # the p-contact unit encoding (``_units``), the same way (aot.kernels)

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


def _vec(x, nz: int, name: str) -> np.ndarray:
    a = np.zeros(nz) if x is None else np.array(x, dtype=float).reshape(-1)
    if a.shape != (nz,):
        raise ValueError(f"ClosedLoop.{name} must have shape ({nz},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"ClosedLoop.{name} has non-finite entries")
    a.setflags(write=False)
    return a


def _mat(x, shape: tuple[int, int], name: str) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(shape) if x is not None else np.zeros(shape)
    if a.shape != shape:
        raise ValueError(f"ClosedLoop.{name} must have shape {shape}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"ClosedLoop.{name} has non-finite entries")
    a.setflags(write=False)
    return a


def _laws(x, q: int, name: str) -> np.ndarray:
    a = np.array(x, dtype=float).reshape(q, 2, 6) if q else np.zeros((0, 2, 6))
    for j in range(q):
        _law(a[j], f"{name}[{j}]")
    a.setflags(write=False)
    return a


def _zero_law(L: np.ndarray) -> bool:
    return bool(np.all(L[:, [K.FC, K.FS, K.FV]] == 0.0))


def _hull(L: np.ndarray) -> tuple[float, float]:
    """Rest interval united with the one-sided limits of a law (``ClosedLoop.stick_interval``,
    attracting case)."""
    return (min(-L[1, K.FS], -K.branch_g0(L, 1)), max(L[0, K.FS], K.branch_g0(L, 0)))


#: the 1-contact spelling of the general fields (``loop.b`` is ``loop.B[:, 0]`` for p = 1, ...)
ONE_CONTACT_VIEWS = {"b": "B", "c": "C", "friction": "frictions", "d": "D", "g": "G", "h": "H",
                     "compensation": "compensations"}


def _hold_tolerances(lo: float, hi: float, rtol: float,
                     resolution: float = 0.0) -> tuple[float, float]:
    """(tolR, tolF) of a value held on its surface with interval [lo, hi], in the value's units.
    tolR = max(1e−12·max(|lo|, |hi|), resolution): the band of the one hold rule, used alike to
    hold a value (on arrival, at a start and in the Zeno resolution) and to release it, the
    larger of the round-off of the inequality and what the integration resolves in the value
    (``resolution``, :func:`_value_resolution`; ``_kernels.hold_margins`` says why this size);
    tolF = max(100·rtol, 1e−12)·max(|lo|, |hi|): the decisions at a repulsive stick interval of
    one contact (S6's extremal equilibria [7.12]).  Both encodings of the kernel take their
    tolerances from here (one contact: the stick interval and the compensation law's hull;
    units: every unit's interval).

    Examples
    --------
    >>> _hold_tolerances(-0.5, 0.5, 1e-10)
    (5e-13, 5e-09)
    """
    fscale = max(abs(float(lo)), abs(float(hi)), 1e-300)
    return max(1e-12 * fscale, float(resolution)), max(100.0 * rtol, 1e-12) * fscale


def _value_resolution(ra, rb: float, atol: float, rtol: float, z_scale: float) -> float:
    """What one accepted step may err in the equivalent value of a unit held on r·z = 0: its
    linear part (r·A·z)/(r·β) with z known to atol + rtol·|z0|∞ per component, so
    ‖r·A‖₁/|r·β|·(atol + rtol·|z0|∞) (the analogue for a held value of ``_surface_band`` for
    r·z).  The hold rule's band tolR is at least this (``_hold_tolerances``): a held value that
    exceeds its bound by less than the integration can resolve is not released.

    Examples
    --------
    >>> _value_resolution([-200.0, 200.0, -2.0], 1.0, 1e-12, 1e-10, 0.0)   # 402·1e−12 N
    4.02e-10
    """
    return float(np.sum(np.abs(np.asarray(ra, dtype=float)))) / abs(float(rb)) * (atol + rtol * z_scale)


def _surface_offset(atol: float, z_scale: float) -> float:
    """vtol: the offset of the guards of a free surface r·z = 0 (a state leaves a surface only
    by more than vtol, so round-off cannot re-trigger the surface just left), for both encodings.

    Examples
    --------
    >>> _surface_offset(1e-12, 1.0)   # the floor 1e−15·max(1, |z0|∞)
    1e-15
    """
    return max(1e-3 * atol, 1e-15 * max(1.0, z_scale))


def _surface_band(r, atol: float, rtol: float, z_scale: float) -> float:
    """wtol = max(1, ‖r‖₁)·(atol + rtol·|z0|∞): what one accepted step may err in r·z, the band
    of a compensation held on w = r·z = 0 whose value does not enter ẇ (``_kernels.
    rests_on_surface``, the guards ±w − wtol), for both encodings.

    Examples
    --------
    >>> _surface_band([0.0, 0.0, 0.0, 1.0], 1e-12, 1e-10, 0.0)
    1e-12
    """
    return max(1.0, float(np.sum(np.abs(np.asarray(r, dtype=float))))) * (atol + rtol * z_scale)


def _one_contact_view(name: str) -> property:
    general = ONE_CONTACT_VIEWS[name]

    def get(self: "ClosedLoop") -> np.ndarray:
        views = self.__dict__.get("_views")
        if views is None:
            raise AttributeError(f"ClosedLoop.{name} is the 1-contact view of {general}; this loop has "
                                 f"p = {self.p} contacts (use ClosedLoop.{general})")
        return views[name]

    get.__doc__ = f"The 1-contact view of ``{general}`` (p = 1; an ``AttributeError`` for p > 1)."
    return property(get)


@dataclass(frozen=True, eq=False, init=False)
class ClosedLoop:
    """ż = A z − B·F(C z) + s·D·F̂(G z), F̂ⱼ(0) = clip(Hⱼ z), for p ≥ 1 contacts (module
    docstring; field table in docs/ARCHITECTURE.md).

    Two spellings build it: the general one (``B`` (nz, p), ``C`` (p, nz), ``frictions``
    (p, 2, 6), ``D`` (nz, q), ``G``, ``H`` (q, nz), ``compensations`` (q, 2, 6), q = 0 or p) and
    the 1-contact one (vectors ``b``, ``c``, ``d``, ``g``, ``h`` of shape (nz,), laws ``friction``,
    ``compensation`` of shape (2, 6); positionally ``ClosedLoop(A, b, c, friction, d, g, h,
    compensation)``), which stores p = q = 1 (zeros where ``d``, ``g``, ``h`` or
    ``compensation`` are not given).  For p = 1 the attributes ``b``, ``c``, ``friction``, ``d``,
    ``g``, ``h``, ``compensation`` are the 1-contact views (zeros for q = 0).

    Attributes
    ----------
    A : (nz, nz)   linear part
    B : (nz, p)   columns through which the contact forces act
    C : (p, nz)   rows giving the contact velocities (cᵢ·bᵢ > 0)
    frictions : (p, 2, 6)   kernel params of the contacts' laws
    D : (nz, q), G, H : (q, nz), compensations : (q, 2, 6)   compensation inputs
    comp_scale : float   s
    merged : bool   S6 (p = 1 only): F̂ at the true contact velocity, one law F − s·F̂
    position_index : int   index of the controlled position in z
    state_names : tuple[str, ...]
    output_rows : (r, nz)   rows of the outputs whose steady-state error is reported (default:
        the unit row of ``position_index``)

    Examples
    --------
    >>> import numpy as np
    >>> from workbench.models import Coulomb
    >>> one = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, 0.0]]), b=[0.0, 1.0], c=[0.0, 1.0],
    ...                  friction=Coulomb(0.5).kernel_params())
    >>> one.p, one.B.shape, one.b.tolist()
    (1, (2, 1), [0.0, 1.0])
    >>> one == ClosedLoop(A=one.A, B=one.B, C=one.C, frictions=one.frictions, D=one.D, G=one.G,
    ...                   H=one.H, compensations=one.compensations)
    True
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    frictions: np.ndarray
    D: np.ndarray
    G: np.ndarray
    H: np.ndarray
    compensations: np.ndarray
    comp_scale: float = 0.0
    merged: bool = False
    position_index: int = 0
    state_names: tuple[str, ...] = field(default=())
    output_rows: np.ndarray | None = None

    def __init__(self, A, B=None, C=None, frictions=None, D=None, G=None, H=None,
                 compensations=None, comp_scale: float = 0.0, merged: bool = False,
                 position_index: int = 0, state_names: tuple[str, ...] = (),
                 output_rows=None, *, b=None, c=None, friction=None, d=None, g=None, h=None,
                 compensation=None) -> None:
        given = {"B": B, "C": C, "frictions": frictions, "D": D, "G": G, "H": H,
                 "compensations": compensations}
        ones = {"b": b, "c": c, "friction": friction, "d": d, "g": g, "h": h,
                "compensation": compensation}
        for one, general in ONE_CONTACT_VIEWS.items():
            if ones[one] is not None:
                if given[general] is not None:
                    raise TypeError(f"ClosedLoop: give {general} or {one}, not both")
                given[general] = ones[one]
        if given["frictions"] is None:
            raise TypeError("ClosedLoop needs the friction law(s): frictions (p, 2, 6) or friction (2, 6)")
        one_contact = any(v is not None for v in ones.values()) or np.ndim(given["frictions"]) == 2
        set_ = object.__setattr__
        A = np.array(A, dtype=float)
        if A.ndim != 2 or A.shape[0] != A.shape[1] or A.shape[0] < 1:
            raise ValueError(f"ClosedLoop.A must be square (nz, nz), got shape {A.shape}")
        if not np.all(np.isfinite(A)):
            raise ValueError("ClosedLoop.A has non-finite entries")
        A.setflags(write=False)
        nz = A.shape[0]
        set_(self, "A", A)
        s = float(comp_scale)
        if not np.isfinite(s):
            raise ValueError("ClosedLoop.comp_scale must be finite")
        set_(self, "comp_scale", s)
        if one_contact:
            vecs = {name: _vec(given[ONE_CONTACT_VIEWS[name]], nz, name) for name in ("b", "c", "d", "g", "h")}
            fr = _law(given["frictions"], "friction")
            if given["compensations"] is None:
                if s != 0.0:
                    raise ValueError("ClosedLoop.compensation is required when comp_scale != 0")
                cp = _law(np.zeros((2, 6)), "compensation")
            else:
                cp = _law(given["compensations"], "compensation")
            for general, x in (("B", vecs["b"][:, None]), ("C", vecs["c"][None, :]),
                               ("D", vecs["d"][:, None]), ("G", vecs["g"][None, :]),
                               ("H", vecs["h"][None, :]), ("frictions", fr[None]),
                               ("compensations", cp[None])):
                x = np.ascontiguousarray(x)
                x.setflags(write=False)
                set_(self, general, x)
        else:
            Bm = np.array(given["B"], dtype=float)
            Bm = Bm.reshape(nz, -1) if Bm.size % nz == 0 and Bm.size else Bm
            p = Bm.shape[1] if Bm.ndim == 2 else 0
            if p < 1:
                raise ValueError(f"ClosedLoop.B must have shape ({nz}, p), got {np.shape(given['B'])}")
            set_(self, "B", _mat(Bm, (nz, p), "B"))
            set_(self, "C", _mat(given["C"], (p, nz), "C"))
            set_(self, "frictions", _laws(given["frictions"], p, "frictions"))
            q = 0 if given["D"] is None else np.array(given["D"], dtype=float).reshape(nz, -1).shape[1]
            if q not in (0, p):
                raise ValueError(f"ClosedLoop.D must have 0 or p = {p} columns, got {q}")
            set_(self, "D", _mat(given["D"], (nz, q), "D"))
            set_(self, "G", _mat(given["G"], (q, nz), "G"))
            set_(self, "H", _mat(given["H"], (q, nz), "H"))
            comps = given["compensations"] if given["compensations"] is not None else np.zeros((q, 2, 6))
            set_(self, "compensations", _laws(comps, q, "compensations"))
        set_(self, "merged", bool(merged))
        p = self.B.shape[1]
        if self.merged and p != 1:
            raise ValueError(f"ClosedLoop.merged (S6) needs one contact, got p = {p}")
        for i in range(p):
            cb = float(self.C[i] @ self.B[:, i])
            if not cb > 0.0:
                raise ValueError(f"ClosedLoop needs c·b > 0 (friction opposes the contact velocity), "
                                 f"got c·b = {cb:g}" if p == 1 else
                                 f"ClosedLoop contact {i + 1} needs c·b > 0, got {cb:g}")
        pi = int(position_index)
        if not 0 <= pi < nz:
            raise ValueError(f"ClosedLoop.position_index {pi} out of range for nz = {nz}")
        set_(self, "position_index", pi)
        names = tuple(str(n) for n in state_names) or tuple(f"z{i + 1}" for i in range(nz))
        if len(names) != nz:
            raise ValueError(f"ClosedLoop.state_names has {len(names)} names for nz = {nz}")
        set_(self, "state_names", names)
        rows = np.eye(nz)[[pi]] if output_rows is None else output_rows
        set_(self, "output_rows", _mat(rows, (np.size(rows) // nz, nz), "output_rows"))
        if p == 1:
            views = {"b": self.B[:, 0], "c": self.C[0], "friction": self.frictions[0],
                     "d": self.D[:, 0] if self.q else np.zeros(nz),
                     "g": self.G[0] if self.q else np.zeros(nz),
                     "h": self.H[0] if self.q else np.zeros(nz),
                     "compensation": self.compensations[0] if self.q else np.zeros((2, 6))}
            for k, v in views.items():
                v = np.ascontiguousarray(v)
                v.setflags(write=False)
                views[k] = v
            set_(self, "_views", views)

    b = _one_contact_view("b")
    c = _one_contact_view("c")
    friction = _one_contact_view("friction")
    d = _one_contact_view("d")
    g = _one_contact_view("g")
    h = _one_contact_view("h")
    compensation = _one_contact_view("compensation")

    # ------------------------------------------------------------------ basic properties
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

    @property
    def has_compensation(self) -> bool:
        """True when the separate compensation term s·D·F̂(G z) is active (not merged)."""
        return (not self.merged) and self.comp_scale != 0.0 and bool(np.any(self.D != 0.0))

    _ARRAYS = ("A", "B", "C", "frictions", "D", "G", "H", "compensations", "output_rows")

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, ClosedLoop):
            return NotImplemented
        return all(np.array_equal(getattr(self, n), getattr(other, n)) for n in self._ARRAYS) and (
            self.comp_scale, self.merged, self.position_index, self.state_names) == (
            other.comp_scale, other.merged, other.position_index, other.state_names)

    def __hash__(self) -> int:
        return hash((self.A.tobytes(), self.B.tobytes(), self.C.tobytes(),
                     self.frictions.tobytes(), self.comp_scale, self.merged))

    def _one_contact(self, what: str) -> None:
        if self.p != 1:
            raise ValueError(f"ClosedLoop.{what} is defined for one contact; this loop has p = {self.p} "
                             "(the p-contact counterparts: rest_intervals, stick_intervals, unit_forces, "
                             "vector_field_multi, kernel_data_multi)")

    def _not_merged(self, what: str) -> None:
        if self.merged:
            raise ValueError(f"ClosedLoop.{what}: merged loops (S6) have no p-contact form")

    @classmethod
    def from_closed_loop(cls, loop: "ClosedLoop") -> "ClosedLoop":
        """The p-contact form of a (not merged) loop: for one contact the compensation row is
        dropped (q = 0) when it is inactive, as the p-contact kernel expects; p > 1 loops are
        returned as they are."""
        loop._not_merged("from_closed_loop")
        if loop.p > 1:
            return loop
        comp = loop.has_compensation
        return cls(A=loop.A, B=loop.B, C=loop.C, frictions=loop.frictions,
                   D=loop.D if comp else None, G=loop.G if comp else None,
                   H=loop.H if comp else None,
                   compensations=loop.compensations if comp else None,
                   comp_scale=loop.comp_scale if comp else 0.0,
                   position_index=loop.position_index, state_names=loop.state_names)

    def stick_intervals(self) -> np.ndarray:
        """(p, 2): every contact's stick interval (rest set united with the one-sided limits)."""
        return np.array([_hull(L) for L in self.frictions]).reshape(self.p, 2)

    def rest_intervals(self) -> np.ndarray:
        """(p, 2): every contact's rest set (−Fs⁻, Fs⁺) at v = 0."""
        return np.array([(-L[1, K.FS], L[0, K.FS]) for L in self.frictions]).reshape(self.p, 2)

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
        single array the kernels use internally.  A loop of p > 1 contacts gives its
        :meth:`kernel_data_multi` (``eps`` does not apply)."""
        if self.p > 1:
            return self.kernel_data_multi(method=method, rtol=rtol, atol=atol, eta=eta,
                                          z_scale=z_scale, kappa=kappa)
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
        sc[K.SC_TOLR], sc[K.SC_TOLF] = _hold_tolerances(
            lo, hi, rtol, _value_resolution(V[K.VCA], sc[K.SC_CB], atol, rtol, z_scale))
        # F̂ held on w = 0 (g·d ≠ 0): its equivalent value −(g·A·z − …)/(s·g·d), in the law's
        # units (the unit encoding holds s·F̂ with r·β = −g·d: the same band, times |s|)
        res_h = _value_resolution(V[K.VGA], s * gd, atol, rtol, z_scale) if gd * s != 0.0 else 0.0
        sc[K.SC_TOLRH], _ = _hold_tolerances(sc[K.SC_CHLO], sc[K.SC_CHHI], rtol, res_h)
        sc[K.SC_VTOL] = _surface_offset(atol, z_scale)
        sc[K.SC_WTOL] = _surface_band(V[K.VG], atol, rtol, z_scale)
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
        """``_kernels.pack(*self.kernel_data(**kwargs))`` (p > 1: :meth:`packed_multi`)."""
        if self.p > 1:
            kwargs.pop("eps", None)
            return self.packed_multi(**kwargs)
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

    def initial_mode(self, z, *, rtol: float = 1e-10, atol: float = 1e-12,
                     z_scale: float = 1.0) -> int:
        """Mode code the exact simulator assigns to the state z (one contact) with the tolerances
        of its run (``z_scale`` = max|z0|: with rtol and atol they set the bands of the start
        rule, ``_kernels.initial_modes_p``)."""
        z = self._check_z(z)
        fm, cm, _, _ = K.initial_modes_p(z, self.packed(rtol=rtol, atol=atol, z_scale=z_scale))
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
        (w ≡ 0) its rest value clip(h·z) [6.11] or sliding value — not sign(w) of the state.
        For p > 1 contacts: :meth:`unit_forces` (``mode``: the unit modes)."""
        if self.p > 1:
            return self.unit_forces(z, mode)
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
        """ż in the given mode code (default: the mode :meth:`initial_mode` assigns).  For p > 1
        contacts: :meth:`vector_field_multi` (``mode``: the unit modes)."""
        if self.p > 1:
            return self.vector_field_multi(z, mode)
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
        """The loop's numbers for ``describe --json`` (the 1-contact fields for p = 1, the
        general ones with the contacts' rest intervals for p > 1)."""
        if self.p > 1:
            return self._describe_multi()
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

    # ------------------------------------------------------------------ p-contact kernel data
    def packed_multi(self, **kwargs: Any) -> np.ndarray:
        """``_unit_pack.pack(*self.kernel_data_multi(**kwargs))``: the one array the p-contact
        kernels take."""
        return _pack_units(*self.kernel_data_multi(**kwargs))

    def kernel_data_multi(self, *, method: int | None = None, rtol: float = 1e-10,
                          atol: float = 1e-12, eta: float = 1e-5, z_scale: float = 1.0,
                          kappa: float | None = None, eps: float = 1e4):
        """(A, R, Bc, Hr, RA, RB, LW, UP, GS): the unit tables of ``_units`` (any p, not
        merged; for p = 1 the loop as one contact unit and q compensation units); ``method``
        one of ``_units.METHOD_*`` (default exact); ``eta`` the switch model's band, ``eps``
        the arctan law's steepness [s/m or s/rad]."""
        self._not_merged("kernel_data_multi")
        if method is None:
            method = KM.METHOD_EXACT
        nz, p, q = self.nz, self.p, self.q
        s = self.comp_scale
        U = p + q
        R = np.zeros((U, nz))
        Bc = np.zeros((U, nz))
        Hr = np.zeros((U, nz))
        LW = np.zeros((U, 2, 6))
        UP = np.zeros((U, KM.NUP))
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
            rb = float(R[u] @ Bc[u])
            # the value's resolution where it is an equivalent value (FIL: r·β ≠ 0)
            res = _value_resolution(R[u] @ self.A, rb, atol, rtol, z_scale) \
                if UP[u, KM.UP_TYPE] == KM.FIL else 0.0
            UP[u, KM.UP_TOLR], _ = _hold_tolerances(UP[u, KM.UP_LO], UP[u, KM.UP_HI], rtol, res)
            kap = -float(R[u] @ self.A @ Bc[u]) / rb if rb > 0 else 0.0
            UP[u, KM.UP_KAPPA] = max(kap, 0.0) if kappa is None else float(kappa)
            UP[u, KM.UP_WTOL] = _surface_band(R[u], atol, rtol, z_scale)
        GS = np.zeros(KM.NGS)
        GS[KM.GS_VTOL] = _surface_offset(atol, z_scale)
        GS[KM.GS_ETA] = eta
        GS[KM.GS_METHOD] = method
        GS[KM.GS_P] = p
        GS[KM.GS_WREST] = K.rest_scale(np.ascontiguousarray(self.A), nz)
        GS[KM.GS_EPS] = eps
        RA = R @ self.A
        RB = R @ Bc.T
        c = np.ascontiguousarray
        return tuple(c(x) for x in (self.A, R, Bc, Hr, RA, RB, LW, UP, GS))

    # ------------------------------------------------------------------ numpy conveniences
    def initial_modes(self, z, *, rtol: float = 1e-10, atol: float = 1e-12,
                      z_scale: float = 1.0) -> np.ndarray:
        """Mode of every unit (contacts, then compensation inputs) the simulator assigns to z:
        0 held, 1 positive, 2 negative (tolerances of the run as :meth:`initial_mode`)."""
        z = np.array(z, dtype=float).reshape(self.nz)
        return _initial_modes(self, z, self.kernel_data_multi(rtol=rtol, atol=atol, z_scale=z_scale))

    def unit_forces(self, z, modes=None) -> np.ndarray:
        """Unit values φ (contact forces Fᵢ, then s·F̂ⱼ) at z in ``modes`` (default: initial)."""
        z = np.array(z, dtype=float).reshape(self.nz)
        P = self.packed_multi()
        m = self.initial_modes(z) if modes is None else np.asarray(modes, dtype=np.int64)
        phi = np.zeros(self.p + self.q)
        KM.values_p(z, m, P, phi)
        return phi

    def vector_field_multi(self, z, modes=None) -> np.ndarray:
        """ż on the p-contact kernel in ``modes`` (default: the modes :meth:`initial_modes`
        assigns)."""
        z = np.array(z, dtype=float).reshape(self.nz)
        P = self.packed_multi()
        U = self.p + self.q
        m = self.initial_modes(z) if modes is None else np.asarray(modes, dtype=np.int64)
        out = np.empty(self.nz)
        W = np.zeros((U + 4, max(U, self.nz, 1)))
        KM.rhs_p(z, m, False, P, out, W, np.empty(U, dtype=np.int64))
        return out

    def _describe_multi(self) -> dict[str, Any]:
        return {"nz": self.nz, "p": self.p, "q": self.q, "state_names": list(self.state_names),
                "A": self.A.tolist(), "B": self.B.tolist(), "C": self.C.tolist(),
                "D": self.D.tolist(), "G": self.G.tolist(), "H": self.H.tolist(),
                "frictions": self.frictions.tolist(), "compensations": self.compensations.tolist(),
                "comp_scale": self.comp_scale, "position_index": self.position_index,
                "rest_intervals": self.rest_intervals().tolist()}


def _initial_modes(loop: ClosedLoop, z0: np.ndarray, data: tuple) -> np.ndarray:
    """Initial modes with the given kernel data."""
    U = data[1].shape[0]
    out = np.zeros(U, dtype=np.int64)
    W = np.zeros((U + 4, max(U, loop.nz, 1)))
    KM.classify_p(z0, _pack_units(*data), out, W)
    return out
