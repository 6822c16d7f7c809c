"""Static friction laws, their sector bounds, their kernel encoding and LuGre (SPEC §1).

Every static law is an immutable (frozen) dataclass implementing the :class:`FrictionLaw`
protocol of ``docs/ARCHITECTURE.md``. A law maps the contact velocity ``v`` to a friction force
``F(v)``; it is *set-valued* at ``v = 0``, where the force can take any value in
:meth:`~FrictionLaw.rest_interval` (Filippov form ``g(v)·Sign(v)`` [2.10]).

Units: velocities in m/s (rad/s for rotation), forces in N (N·m), viscous coefficients in
N·s/m (N·m·s/rad), ``vs`` in the unit of velocity, ``delta`` dimensionless. The module is unit
agnostic: any consistent system works.

======================  =============================================  ===========================
law                     force for v ≠ 0                                thesis
======================  =============================================  ===========================
:class:`Viscous`        Fv·v                                           [2.1]
:class:`Coulomb`        Fc·sign(v) (+ Fv·v)                            [2.2]–[2.4]
:class:`CoulombStatic`  Fc·sign(v) (+ Fv·v), rest set [−Fs, Fs]        [2.5]
ExponentialStribeck     g = Fc + (Fs − Fc)·exp(−|v/vs|^δ) + Fv·|v|     [2.6], [2.7], [6.3]
RationalStribeck        g = Fc + (Fs − Fc)/(1 + |v/vs|^δ) + Fv·|v|     [2.9], [6.4]
SqrtStribeck            g = Fs − Fd·|v|^½ + Fv·|v|                     [2.8]
:class:`Asymmetric`     one law for v > 0, another for v < 0           [5.2], [5.3], [6.28]–[6.30]
:class:`ScaledLaw`      c·F(v) (compensation scale, ``law.scaled(c)``)
======================  =============================================  ===========================

For the Stribeck laws ``F(v) = g(|v|)·sign(v)``. The incremental sector bound λ of [6.5]
(Assumption 6.2.1), ``(F(v1) − F(v2))(v1 − v2) ≥ λ(v1 − v2)²``, is the most negative slope of the
smooth branches (the upward jump at 0 only helps); it is given in closed form by
:meth:`~FrictionLaw.sector_bound`, see :func:`stribeck_rho` and :func:`stribeck_sigma`. Where no
finite λ exists (δ < 1, the square-root law, the stiction drop of [2.5]) the method raises
:class:`NoFiniteSectorBound` with the reason, and synthesis must refuse.

Viscous coefficients ``Fv`` may be negative: a branch often carries only the *difference* to the
viscous term already in the linear part ``A`` (SPEC §6, Tables 5.1 and 6.1). Forces (Fc, Fs,
Fd) must be ≥ 0.

Kernel encoding (consumed by the compiled kernels in :mod:`workbench.verify`):
:meth:`~FrictionLaw.kernel_params` returns a (2, 6) float64 array, row 0 = branch v > 0,
row 1 = branch v < 0, columns ``KIND, FC, FS, VS, DELTA, FV``. The branch force is ``+g⁺(v)``
for v > 0 and ``−g⁻(|v|)`` for v < 0 with ``g(s) = FC + (FS − FC)·shape(s/VS) + FV·s``;
``KIND`` 0 = Coulomb (shape ≡ 0; viscous has FC = FS = 0; Coulomb+static has FS > FC: g(0+) = FC
while the rest set uses FS), 1 = exponential ``exp(−u**DELTA)``, 2 = rational
``1/(1 + u**DELTA)``, 3 = square root (``g = FS − FC·sqrt(s) + FV·s``, FC holds Fd). In every
kind the rest interval is ``(−FS⁻, FS⁺)``. Columns a kind does not use hold 1.0.

This module holds the one NumPy reference of that encoding: :func:`branch_force` (g),
:func:`branch_slope` (dg/ds), :func:`kernel_force` (the signed force) and
:func:`kernel_rest_interval`. Its one compiled twin is ``workbench.verify.simulation._kernels`` (``_gs``,
``_gsl``, ``branch_g``, ``branch_slope``, ``law_force``), which reads the column constants
defined here; ``tests/models/test_kernel_twin.py`` checks that the two agree. Every other module
calls one of the two instead of writing g(s) again.

The regularised laws (the switch model [2.13], [4.3], with κ = 0 the Karnopp model, and the
arctan law [2.11]) are numerical devices, not friction models: they exist once, in the
simulator (``workbench.verify.simulation.simulator``, ``method="switch"`` / ``"arctan"``), which reports
them in every trajectory's ``regularisation``. :class:`LuGre` is a dynamic friction model used
as a verification plant (beyond the thesis, SPEC §1).

Examples
--------
>>> from workbench.models.friction import ExponentialStribeck, kernel_force
>>> law = ExponentialStribeck(Fc=0.39, Fs=0.57, vs=0.07, delta=2.0)
>>> round(float(law.force(0.07)), 6), law.rest_interval()
(0.456218, (-0.57, 0.57))
>>> round(float(kernel_force(law.kernel_params(), -0.07)), 6)
-0.456218
"""
from __future__ import annotations

import math
import numbers
from collections.abc import Callable, Mapping
from dataclasses import MISSING, dataclass, fields
from typing import Any, ClassVar, Protocol, runtime_checkable

import numpy as np
from numpy.typing import ArrayLike, NDArray

from workbench.errors import NoFiniteSectorBound

__all__ = [
    "law_in_words",
    # protocol, errors
    "FrictionLaw", "NoFiniteSectorBound",
    # static laws
    "Viscous", "Coulomb", "CoulombStatic", "ExponentialStribeck", "RationalStribeck",
    "SqrtStribeck", "Asymmetric", "ScaledLaw", "STATIC_LAW_TYPES", "ELEMENTARY_LAW_TYPES",
    # closed forms
    "stribeck_rho", "stribeck_sigma",
    # construction
    "law_from_spec", "law_from_dict", "asymmetric", "LAW_KINDS",
    # kernel encoding
    "KIND_COULOMB", "KIND_EXP", "KIND_RATIONAL", "KIND_SQRT", "KIND_NAMES",
    "COL_KIND", "COL_FC", "COL_FS", "COL_VS", "COL_DELTA", "COL_FV", "KERNEL_COLUMNS",
    "KIND", "FC", "FS", "VS", "DELTA", "FV", "ROW_POSITIVE", "ROW_NEGATIVE",
    "branch_force", "branch_slope", "kernel_force", "kernel_rest_interval",
    "KernelKind", "KERNEL_KINDS", "kernel_kind", "LAW_KIND_NAMES", "LUGRE_CURVE_TYPES",
    # dynamic friction
    "LuGre",
]

# --------------------------------------------------------------------------------------------
# Kernel encoding (docs/ARCHITECTURE.md, workbench.models.friction)
# --------------------------------------------------------------------------------------------

KIND_COULOMB: int = 0
"""Kernel kind: shape ≡ 0 (viscous, Coulomb, Coulomb+static)."""
KIND_EXP: int = 1
"""Kernel kind: exponential Stribeck, shape(u) = exp(−u**DELTA) [2.7], [6.3]."""
KIND_RATIONAL: int = 2
"""Kernel kind: rational Stribeck, shape(u) = 1/(1 + u**DELTA) [2.9], [6.4]."""
KIND_SQRT: int = 3
"""Kernel kind: square-root law, g = FS − FC·sqrt(s) + FV·s (FC holds Fd) [2.8]."""

COL_KIND, COL_FC, COL_FS, COL_VS, COL_DELTA, COL_FV = range(6)
KERNEL_COLUMNS: tuple[str, ...] = ("KIND", "FC", "FS", "VS", "DELTA", "FV")
# Aliases spelled exactly as the column names of docs/ARCHITECTURE.md.
KIND, FC, FS, VS, DELTA, FV = COL_KIND, COL_FC, COL_FS, COL_VS, COL_DELTA, COL_FV
ROW_POSITIVE: int = 0
"""Kernel row of the branch v > 0."""
ROW_NEGATIVE: int = 1
"""Kernel row of the branch v < 0."""

_UNUSED = 1.0  # value of kernel columns a kind does not read


@runtime_checkable
class FrictionLaw(Protocol):
    """The contract of every static friction law (docs/ARCHITECTURE.md).

    Forces in N (N·m), velocities in m/s (rad/s).
    """

    @property
    def name(self) -> str:
        """Law kind, e.g. ``"stribeck-exp"``."""
        ...

    def force(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """Force for v ≠ 0, vectorised; 0 at exactly v = 0 (use :meth:`rest_interval`)."""
        ...

    def slope(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """dF/dv of the smooth branch for v ≠ 0 (NaN at v = 0 unless the law is smooth there)."""
        ...

    def rest_interval(self) -> tuple[float, float]:
        """``(lo, hi)``: the set of forces at v = 0."""
        ...

    def stick_slip_force(self, Fex: ArrayLike) -> float | NDArray[np.float64]:
        """Friction at rest under the external force ``Fex``: ``Fex`` clipped to the rest set."""
        ...

    def limit_at_zero(self, sign: int) -> float:
        """lim F(v) as v → 0± (``sign`` = +1 or −1)."""
        ...

    def sector_bound(self, include_viscous: bool = True) -> float:
        """λ of [6.5]; raises :class:`NoFiniteSectorBound` where none exists."""
        ...

    def scaled(self, c: float) -> "ScaledLaw":
        """The law multiplied by ``c``."""
        ...

    def kernel_params(self) -> NDArray[np.float64]:
        """(2, 6) float64 kernel rows, see the module docstring."""
        ...

    def describe(self) -> dict[str, Any]:
        """JSON-ready description."""
        ...


# --------------------------------------------------------------------------------------------
# Helpers
# --------------------------------------------------------------------------------------------

def _as_array(v: ArrayLike) -> tuple[NDArray[np.float64], bool]:
    a = np.asarray(v, dtype=np.float64)
    return a, a.ndim == 0


def _out(x: Any, scalar: bool) -> float | NDArray[np.float64]:
    return float(x) if scalar else np.asarray(x, dtype=np.float64)


def _real(owner: str, field: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{owner}.{field} must be a real number, got {value!r}")
    x = float(value)
    if not math.isfinite(x):
        raise ValueError(f"{owner}.{field} must be finite, got {value!r}")
    return x


def _set(obj: Any, field: str, value: Any) -> None:
    object.__setattr__(obj, field, value)


def _check_sign(sign: Any) -> int:
    if sign not in (1, -1) or isinstance(sign, bool):
        raise ValueError(f"sign must be +1 or -1, got {sign!r}")
    return int(sign)


def _stribeck_delta(owner: str, shape: str, delta: Any) -> float:
    """δ as a float for the closed forms ρ, σ: ValueError unless finite and > 0,
    :class:`NoFiniteSectorBound` for δ < 1 (the slope is unbounded at 0+)."""
    d = _real(owner, "delta", delta)
    if d <= 0:
        raise ValueError(f"{owner}.delta must be > 0, got {delta!r}")
    if d < 1:
        raise NoFiniteSectorBound(
            f"{shape} Stribeck with delta={d!r} < 1: the slope is unbounded at v -> 0+")
    return d


def stribeck_rho(delta: float) -> float:
    """ρ(δ) = max over u > 0 of δ·u^(δ−1)·exp(−u^δ), exponential Stribeck [6.6], [5.12], [5.13].

    The maximiser solves (δ − 1) − δ·u^δ = 0, i.e. w = u^δ = (δ − 1)/δ, so
    ρ = δ·w^((δ−1)/δ)·e^(−w) = (δ − 1)·exp(−(δ − 1)/δ)/((δ − 1)/δ)^(1/δ) (SPEC §1); ρ(1) = 1 (the
    supremum is the limit u → 0+), ρ(2) = √2·e^(−1/2).

    Parameters
    ----------
    delta
        Shaping exponent δ (dimensionless).

    Raises
    ------
    NoFiniteSectorBound
        For δ < 1 (the slope is unbounded at 0+).
    ValueError
        For non-finite δ or δ ≤ 0.
    """
    d = _stribeck_delta("stribeck_rho", "exponential", delta)
    if d == 1.0:
        return 1.0
    w = (d - 1.0) / d
    return d * w ** ((d - 1.0) / d) * math.exp(-w)


def stribeck_sigma(delta: float) -> float:
    """σ(δ) = max over u > 0 of δ·u^(δ−1)/(1 + u^δ)², rational Stribeck [6.7].

    d/du of the objective is δ·u^(δ−2)·(1 + u^δ)^(−3)·((δ − 1) − (δ + 1)·u^δ), so for δ > 1 the
    maximiser has w = u^δ = (δ − 1)/(δ + 1), and with 1 + w = 2δ/(δ + 1)

        σ = δ·w^((δ−1)/δ)/(1 + w)² = (δ + 1)²/(4δ)·((δ − 1)/(δ + 1))^((δ−1)/δ).

    For δ = 1 the objective 1/(1 + u)² decreases, σ = 1 is the limit u → 0+ (and the formula's
    limit). σ(2) = 9/(8√3).

    Raises
    ------
    NoFiniteSectorBound
        For δ < 1 (the slope is unbounded at 0+).
    ValueError
        For non-finite δ or δ ≤ 0.
    """
    d = _stribeck_delta("stribeck_sigma", "rational", delta)
    if d == 1.0:
        return 1.0
    w = (d - 1.0) / (d + 1.0)
    return (d + 1.0) ** 2 / (4.0 * d) * w ** ((d - 1.0) / d)


# --------------------------------------------------------------------------------------------
# Shared implementation
# --------------------------------------------------------------------------------------------

class _StaticLaw:
    """Members of the :class:`FrictionLaw` protocol shared by every static law."""

    __slots__ = ()
    _kind: ClassVar[str] = ""
    is_regularisation: ClassVar[bool] = False

    @property
    def name(self) -> str:
        """Law kind as accepted by :func:`law_from_spec` / :func:`law_from_dict`."""
        return self._kind

    # subclasses provide: force, slope, rest_interval, limit_at_zero, sector_bound,
    # kernel_params, _parameters, _slope_sup

    def stick_slip_force(self, Fex: ArrayLike) -> float | NDArray[np.float64]:
        """Friction force at rest under the external force ``Fex`` [N] ([2.5], [2.6], [3.2], [3.9]).

        ``min(|Fex|, Fs)·sign(Fex)`` for a symmetric law, i.e. ``Fex`` clipped to the rest
        interval: the body sticks (friction = Fex) while Fex is inside it and slips in the
        direction of Fex otherwise (friction = the violated bound). Vectorised.
        """
        a, scalar = _as_array(Fex)
        lo, hi = self.rest_interval()  # type: ignore[attr-defined]
        return _out(np.clip(a, lo, hi), scalar)

    def scaled(self, c: float) -> "ScaledLaw":
        """The law multiplied by ``c`` (compensation scale r, α or 1 − α of S4/S6)."""
        return ScaledLaw(self, c)  # type: ignore[arg-type]

    def describe(self) -> dict[str, Any]:
        """JSON-ready dict: law name, parameters, rest interval, limits at 0± and λ [6.5].

        ``sector_bound`` (viscous included) and ``sector_bound_without_viscous`` are floats, or
        ``None`` with the reason in ``sector_bound_reason``.
        """
        lo, hi = self.rest_interval()  # type: ignore[attr-defined]
        d: dict[str, Any] = {
            "law": self.name,
            "parameters": self._parameters(),  # type: ignore[attr-defined]
            "rest_interval": [lo, hi],
            "limits_at_zero": [self.limit_at_zero(-1), self.limit_at_zero(+1)],  # type: ignore[attr-defined]
            "is_regularisation": False,
        }
        try:
            d["sector_bound"] = float(self.sector_bound(include_viscous=True))  # type: ignore[attr-defined]
            d["sector_bound_without_viscous"] = float(
                self.sector_bound(include_viscous=False))  # type: ignore[attr-defined]
            d["sector_bound_reason"] = None
        except NoFiniteSectorBound as exc:
            d["sector_bound"] = None
            d["sector_bound_without_viscous"] = None
            d["sector_bound_reason"] = exc.reason
        return d


class _Elementary(_StaticLaw):
    """A symmetric law F(v) = g(|v|)·sign(v) given by g on s = |v| > 0."""

    __slots__ = ()
    _smooth_at_zero: ClassVar[bool] = False

    # -- the branch g(s), dg/ds: the kind table's (KERNEL_KINDS) on the law's kernel row ------
    def _g(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        row = np.asarray(self._kernel_row(), dtype=np.float64)
        return kernel_kind(row[COL_KIND]).g(row, s)

    def _dg(self, s: NDArray[np.float64]) -> NDArray[np.float64]:
        row = np.asarray(self._kernel_row(), dtype=np.float64)
        return np.asarray(kernel_kind(row[COL_KIND]).slope(row, s), dtype=np.float64) + np.zeros_like(s)

    # -- to be provided by subclasses ------------------------------------------------------

    def _g0(self) -> float:
        """g(0+) = lim F(v) as v → 0+."""
        raise NotImplementedError

    def _rest_half(self) -> float:
        """Half-width of the (symmetric) rest interval."""
        raise NotImplementedError

    def _kernel_row(self) -> list[float]:
        raise NotImplementedError

    def _lambda0(self) -> float:
        """λ without the viscous term (raises NoFiniteSectorBound)."""
        raise NotImplementedError

    def _fv(self) -> float:
        return float(getattr(self, "Fv", 0.0))

    def _parameters(self) -> dict[str, float]:
        return {f.name: float(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    # -- protocol ---------------------------------------------------------------------------
    def force(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """Friction force F(v) = g(|v|)·sign(v) for v ≠ 0, 0 at v = 0 [N]; vectorised."""
        a, scalar = _as_array(v)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            out = np.sign(a) * self._g(np.abs(a))
        out = np.where(a == 0.0, 0.0, out)
        return _out(out, scalar)

    def slope(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """dF/dv = g'(|v|) of the smooth branch for v ≠ 0 [N·s/m]; NaN at v = 0 (set-valued
        point) except for :class:`Viscous`, which is smooth there. Vectorised."""
        a, scalar = _as_array(v)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            out = np.asarray(self._dg(np.abs(a)), dtype=np.float64) + np.zeros_like(a)
        if not self._smooth_at_zero:
            out = np.where(a == 0.0, np.nan, out)
        return _out(out, scalar)

    def rest_interval(self) -> tuple[float, float]:
        """``(−F0, F0)``: the set of forces at v = 0 (F0 = Fs for the Stribeck laws) [N]."""
        h = self._rest_half()
        return (-h if h else 0.0, h)

    def limit_at_zero(self, sign: int) -> float:
        """lim F(v) as v → 0±: ±Fs (Stribeck), ±Fc (Coulomb, Coulomb+static), 0 (viscous) [N]."""
        s = _check_sign(sign)
        g0 = self._g0()
        return s * g0 if g0 else 0.0

    def sector_bound(self, include_viscous: bool = True) -> float:
        """λ of the incremental sector condition [6.5] in closed form [N·s/m].

        Parameters
        ----------
        include_viscous
            Add the viscous coefficient Fv of the law (kept inside F rather than in A).

        Raises
        ------
        NoFiniteSectorBound
            Where the smooth branch has unbounded negative slope or the law drops at 0+.
        """
        lam = self._lambda0()
        return lam + self._fv() if include_viscous else lam

    def _slope_sup(self, include_viscous: bool = True) -> float:
        """sup of the branch slope over s > 0: the Stribeck part never increases, so Fv (or 0)."""
        return self._fv() if include_viscous else 0.0

    def kernel_params(self) -> NDArray[np.float64]:
        """(2, 6) float64: the same row for both branches (see the module docstring)."""
        row = np.asarray(self._kernel_row(), dtype=np.float64)
        return np.vstack([row, row])


def _check_stribeck(owner: str, obj: Any) -> None:
    Fc = _real(owner, "Fc", obj.Fc)
    Fs = _real(owner, "Fs", obj.Fs)
    vs = _real(owner, "vs", obj.vs)
    delta = _real(owner, "delta", obj.delta)
    Fv = _real(owner, "Fv", obj.Fv)
    if Fc < 0:
        raise ValueError(f"{owner}.Fc must be >= 0, got {obj.Fc!r}")
    if Fs < Fc:
        raise ValueError(f"{owner}.Fs must be >= Fc={Fc!r}, got {obj.Fs!r}")
    if vs <= 0:
        raise ValueError(f"{owner}.vs must be > 0, got {obj.vs!r}")
    if delta <= 0:
        raise ValueError(f"{owner}.delta must be > 0, got {obj.delta!r}")
    for k, x in (("Fc", Fc), ("Fs", Fs), ("vs", vs), ("delta", delta), ("Fv", Fv)):
        _set(obj, k, x)


# --------------------------------------------------------------------------------------------
# Elementary laws
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Viscous(_Elementary):
    """Viscous friction F = Fv·v [2.1]; single-valued (rest set {0}).

    Parameters
    ----------
    Fv
        Viscous coefficient [N·s/m or N·m·s/rad]; any finite value (may be a correction).
    """

    Fv: float
    _kind: ClassVar[str] = "viscous"
    _smooth_at_zero: ClassVar[bool] = True

    def __post_init__(self) -> None:
        _set(self, "Fv", _real("Viscous", "Fv", self.Fv))

    def _g0(self) -> float:
        return 0.0

    def _rest_half(self) -> float:
        return 0.0

    def _kernel_row(self) -> list[float]:
        return [KIND_COULOMB, 0.0, 0.0, _UNUSED, _UNUSED, self.Fv]

    def _lambda0(self) -> float:
        # λ = Fv (the only slope); without the viscous term the law is identically 0.
        return 0.0


class _CoulombBranch:
    """The smooth branch g(s) = Fc + Fv·s shared by Coulomb [2.2] and Coulomb + static [2.5]."""

    Fc: float
    Fv: float

    def _g0(self) -> float:
        return self.Fc


@dataclass(frozen=True)
class Coulomb(_CoulombBranch, _Elementary):
    """Coulomb friction F = Fc·sign(v) (+ Fv·v), rest set [−Fc, Fc] [2.2]–[2.4].

    Parameters
    ----------
    Fc
        Coulomb level [N or N·m], ≥ 0.
    Fv
        Optional viscous coefficient [N·s/m], default 0.
    """

    Fc: float
    Fv: float = 0.0
    _kind: ClassVar[str] = "coulomb"

    def __post_init__(self) -> None:
        Fc = _real("Coulomb", "Fc", self.Fc)
        if Fc < 0:
            raise ValueError(f"Coulomb.Fc must be >= 0, got {self.Fc!r}")
        _set(self, "Fc", Fc)
        _set(self, "Fv", _real("Coulomb", "Fv", self.Fv))

    def _rest_half(self) -> float:
        return self.Fc

    def _kernel_row(self) -> list[float]:
        return [KIND_COULOMB, self.Fc, self.Fc, _UNUSED, _UNUSED, self.Fv]

    def _lambda0(self) -> float:
        return 0.0  # SPEC §1: Coulomb λ = 0 (the jump only helps)


@dataclass(frozen=True)
class CoulombStatic(_CoulombBranch, _Elementary):
    """Coulomb friction with a stiction jump [2.5]: Fc·sign(v) (+ Fv·v), rest set [−Fs, Fs].

    The force drops discontinuously from ±Fs (at rest) to ±Fc (sliding), so for Fs > Fc no finite
    sector bound exists (SPEC §1). Fs == Fc is the Coulomb limit (λ = 0).

    Parameters
    ----------
    Fc
        Sliding (Coulomb) level [N], ≥ 0.
    Fs
        Static level [N], ≥ Fc.
    Fv
        Optional viscous coefficient [N·s/m], default 0.
    """

    Fc: float
    Fs: float
    Fv: float = 0.0
    _kind: ClassVar[str] = "coulomb-static"

    def __post_init__(self) -> None:
        Fc = _real("CoulombStatic", "Fc", self.Fc)
        Fs = _real("CoulombStatic", "Fs", self.Fs)
        if Fc < 0:
            raise ValueError(f"CoulombStatic.Fc must be >= 0, got {self.Fc!r}")
        if Fs < Fc:
            raise ValueError(f"CoulombStatic.Fs must be >= Fc={Fc!r}, got {self.Fs!r}")
        _set(self, "Fc", Fc)
        _set(self, "Fs", Fs)
        _set(self, "Fv", _real("CoulombStatic", "Fv", self.Fv))

    def _rest_half(self) -> float:
        return self.Fs

    def _kernel_row(self) -> list[float]:
        return [KIND_COULOMB, self.Fc, self.Fs, _UNUSED, _UNUSED, self.Fv]

    def _lambda0(self) -> float:
        if self.Fs > self.Fc:
            raise NoFiniteSectorBound(
                f"coulomb-static with Fs={self.Fs!r} > Fc={self.Fc!r}: the force drops "
                "discontinuously from Fs at rest to Fc in slip [2.5], no finite lambda exists; to "
                "synthesise, identify a Stribeck curve from measurements (workbench identify), or "
                "state the Stribeck velocity vs (law stribeck-exp: lambda = -rho(delta)(Fs - Fc)/vs "
                f"[6.6], e.g. vs = 0.01 gives {-(self.Fs - self.Fc) / 0.01:.4g} for delta = 1), or "
                "design for the Coulomb level (law coulomb) and verify that design on this law "
                "(docs/scenario-format.md)")
        return 0.0


@dataclass(frozen=True)
class _Stribeck(_Elementary):
    """What the two Stribeck shapes [6.3], [6.4] share: parameters Fc, Fs, vs, δ, Fv (units in the
    subclasses), the rest interval [−Fs, Fs], the kernel row and λ = −c(δ)(Fs − Fc)/vs [6.6], [6.7]
    with the shape's constant c (ρ or σ), no finite λ for δ < 1 unless Fs == Fc."""

    Fc: float
    Fs: float
    vs: float
    delta: float
    Fv: float = 0.0
    _kernel_kind: ClassVar[int]

    def __post_init__(self) -> None:
        _check_stribeck(type(self).__name__, self)

    @staticmethod
    def _shape_constant(delta: float) -> float:
        """c(δ) of λ = −c(δ)(Fs − Fc)/vs: :func:`stribeck_rho` or :func:`stribeck_sigma`."""
        raise NotImplementedError

    def _g0(self) -> float:
        return self.Fs

    def _rest_half(self) -> float:
        return self.Fs

    def _kernel_row(self) -> list[float]:
        return [self._kernel_kind, self.Fc, self.Fs, self.vs, self.delta, self.Fv]

    def _lambda0(self) -> float:
        if self.Fs == self.Fc:
            return 0.0  # no Stribeck drop: the law is Coulomb, whatever δ
        if self.delta < 1:
            raise NoFiniteSectorBound(
                f"{self._kind} with delta={self.delta!r} < 1: the slope is unbounded at "
                "v -> 0+, no finite lambda exists")
        return -self._shape_constant(self.delta) * (self.Fs - self.Fc) / self.vs


@dataclass(frozen=True)
class ExponentialStribeck(_Stribeck):
    """Exponential Stribeck law [2.6], [2.7], [6.3]: g(v) = Fc + (Fs − Fc)·exp(−|v/vs|^δ) + Fv·|v|.

    δ = 1 Tustin, δ = 2 Gaussian (Armstrong); λ = −ρ(δ)(Fs − Fc)/vs (+ Fv) [6.6] with
    :func:`stribeck_rho`; no finite λ for δ < 1 (unless Fs == Fc).

    Parameters
    ----------
    Fc
        Coulomb level [N], ≥ 0.
    Fs
        Static level [N], ≥ Fc (Fs == Fc: Coulomb limit).
    vs
        Stribeck velocity [m/s], > 0.
    delta
        Shaping exponent δ [–], > 0.
    Fv
        Viscous coefficient [N·s/m], default 0 (usually kept in A).
    """

    _kind: ClassVar[str] = "stribeck-exp"
    _kernel_kind: ClassVar[int] = KIND_EXP
    _shape_constant = staticmethod(stribeck_rho)  # [6.6]


@dataclass(frozen=True)
class RationalStribeck(_Stribeck):
    """Rational Stribeck law [2.9], [6.4]: g(v) = Fc + (Fs − Fc)/(1 + |v/vs|^δ) + Fv·|v|.

    λ = −σ(δ)(Fs − Fc)/vs (+ Fv) [6.7] with :func:`stribeck_sigma`; no finite λ for δ < 1.
    Parameters and units as :class:`ExponentialStribeck`.
    """

    _kind: ClassVar[str] = "stribeck-rational"
    _kernel_kind: ClassVar[int] = KIND_RATIONAL
    _shape_constant = staticmethod(stribeck_sigma)  # [6.7]


@dataclass(frozen=True)
class SqrtStribeck(_Elementary):
    """Square-root Stribeck law (Canudas de Wit) [2.8]: g(v) = Fs − Fd·|v|^½ + Fv·|v|.

    The slope −Fd/(2√|v|) is unbounded at 0+, so for Fd > 0 no finite sector bound exists
    (SPEC §1). The formula is used as given; it turns negative for large |v| (for Fv = 0 beyond
    |v| = (Fs/Fd)²), which bounds its range of validity.

    Parameters
    ----------
    Fs
        Static level [N], ≥ 0.
    Fd
        Square-root coefficient [N·(s/m)^½], ≥ 0.
    Fv
        Viscous coefficient [N·s/m], default 0.
    """

    Fs: float
    Fd: float
    Fv: float = 0.0
    _kind: ClassVar[str] = "stribeck-sqrt"

    def __post_init__(self) -> None:
        Fs = _real("SqrtStribeck", "Fs", self.Fs)
        Fd = _real("SqrtStribeck", "Fd", self.Fd)
        if Fs < 0:
            raise ValueError(f"SqrtStribeck.Fs must be >= 0, got {self.Fs!r}")
        if Fd < 0:
            raise ValueError(f"SqrtStribeck.Fd must be >= 0, got {self.Fd!r}")
        _set(self, "Fs", Fs)
        _set(self, "Fd", Fd)
        _set(self, "Fv", _real("SqrtStribeck", "Fv", self.Fv))

    def _g0(self) -> float:
        return self.Fs

    def _rest_half(self) -> float:
        return self.Fs

    def _kernel_row(self) -> list[float]:
        return [KIND_SQRT, self.Fd, self.Fs, _UNUSED, _UNUSED, self.Fv]

    def _lambda0(self) -> float:
        if self.Fd > 0:
            raise NoFiniteSectorBound(
                f"stribeck-sqrt with Fd={self.Fd!r} > 0: the slope -Fd/(2*sqrt|v|) is unbounded "
                "at v -> 0+ [2.8], no finite lambda exists")
        return 0.0


#: The elementary (symmetric, one-branch) law classes, the branches an :class:`Asymmetric` law may hold.
ELEMENTARY_LAW_TYPES: tuple[type, ...] = (Viscous, Coulomb, CoulombStatic, ExponentialStribeck,
                                          RationalStribeck, SqrtStribeck)


# --------------------------------------------------------------------------------------------
# Composite laws
# --------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Asymmetric(_StaticLaw):
    """Asymmetric law [5.2], [5.3], [6.28]–[6.30]: ``positive`` for v > 0, ``negative`` for v < 0.

    F(v) = g⁺(v) for v > 0, −g⁻(|v|) for v < 0, rest set [−Fs⁻, Fs⁺];
    λ = min(λ⁺, λ⁻) over the branches (SPEC §1).

    Parameters
    ----------
    positive, negative
        Elementary laws (:data:`ELEMENTARY_LAW_TYPES`) whose v > 0 resp. v < 0 branches are used.
    """

    positive: _Elementary
    negative: _Elementary
    _kind: ClassVar[str] = "asymmetric"

    def __post_init__(self) -> None:
        for k in ("positive", "negative"):
            b = getattr(self, k)
            if not isinstance(b, ELEMENTARY_LAW_TYPES):
                raise ValueError(
                    f"Asymmetric.{k} must be an elementary friction law "
                    f"({', '.join(t.__name__ for t in ELEMENTARY_LAW_TYPES)}), got {b!r}")

    def _parameters(self) -> dict[str, Any]:
        return {"positive": self.positive.describe(), "negative": self.negative.describe()}

    def force(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """g⁺(v) for v > 0, −g⁻(|v|) for v < 0, 0 at v = 0 [N]; vectorised."""
        a, scalar = _as_array(v)
        out = np.where(a > 0, self.positive.force(a), np.where(a < 0, self.negative.force(a), 0.0))
        out = np.where(np.isnan(a), np.nan, out)
        return _out(out, scalar)

    def slope(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """Branch slope for v ≠ 0 [N·s/m]; NaN at v = 0. Vectorised."""
        a, scalar = _as_array(v)
        out = np.where(a > 0, self.positive.slope(a), np.where(a < 0, self.negative.slope(a), np.nan))
        return _out(out, scalar)

    def rest_interval(self) -> tuple[float, float]:
        """``(−Fs⁻, Fs⁺)`` [N]."""
        return (self.negative.rest_interval()[0], self.positive.rest_interval()[1])

    def limit_at_zero(self, sign: int) -> float:
        """lim F(v), v → 0±: the positive branch's for +1, the negative branch's for −1 [N]."""
        s = _check_sign(sign)
        return self.positive.limit_at_zero(+1) if s > 0 else self.negative.limit_at_zero(-1)

    def sector_bound(self, include_viscous: bool = True) -> float:
        """λ = min(λ⁺, λ⁻) over both branches [6.5] (SPEC §1) [N·s/m].

        Raises
        ------
        NoFiniteSectorBound
            If either branch has none (the message names the branch).
        """
        lams = []
        for k in ("positive", "negative"):
            try:
                lams.append(getattr(self, k).sector_bound(include_viscous=include_viscous))
            except NoFiniteSectorBound as exc:
                raise NoFiniteSectorBound(f"asymmetric {k} branch: {exc.reason}") from None
        return min(lams)

    def _slope_sup(self, include_viscous: bool = True) -> float:
        return max(self.positive._slope_sup(include_viscous), self.negative._slope_sup(include_viscous))

    def kernel_params(self) -> NDArray[np.float64]:
        """Row 0 from the positive law, row 1 from the negative law."""
        return np.vstack([self.positive.kernel_params()[ROW_POSITIVE],
                          self.negative.kernel_params()[ROW_NEGATIVE]])


@dataclass(frozen=True)
class ScaledLaw(_StaticLaw):
    """The law ``c·F(v)`` (returned by ``law.scaled(c)``): compensation scales r, α, 1 − α.

    Forces and the rest interval are multiplied by ``scale`` (for c < 0 the ends swap:
    ``(c·hi, c·lo)``). ``kernel_params()`` returns the *base* rows; the scale travels separately
    as the ``scale`` attribute (docs/ARCHITECTURE.md). A ScaledLaw of a ScaledLaw is flattened.

    Sector bound: ``c·λ_base`` for c > 0; 0 for c = 0 (the zero law). For c < 0 the slopes flip,
    so λ = c·sup(slope of the base's smooth branches) — but the upward jump of the base at v = 0
    (or a non-trivial rest set) becomes a *downward* jump, for which no finite λ exists (the
    pair v1 = h, v2 = −h gives (F(h) − F(−h))·2h ≈ 2c·(Fs⁺ + Fs⁻)·h < λ·4h² for small h). So c < 0
    has a finite λ only for a jump-free base (purely viscous); otherwise NoFiniteSectorBound.
    This is the overcompensated case of S6 (α > 1, [7.9]–[7.12]).

    Parameters
    ----------
    base
        Any static law.
    scale
        The factor c [–], any finite real.
    """

    base: _StaticLaw
    scale: float
    _kind: ClassVar[str] = "scaled"

    def __post_init__(self) -> None:
        if not isinstance(self.base, _StaticLaw):
            raise ValueError(f"ScaledLaw.base must be a static friction law, got {self.base!r}")
        c = _real("ScaledLaw", "scale", self.scale)
        if isinstance(self.base, ScaledLaw):  # flatten c·(c'·F) = (c·c')·F
            c = c * self.base.scale
            _set(self, "base", self.base.base)
        _set(self, "scale", c)

    def _parameters(self) -> dict[str, Any]:
        return {"scale": self.scale, "base": self.base.describe()}

    def force(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """c·F_base(v) [N]; vectorised."""
        a, scalar = _as_array(v)
        return _out(self.scale * np.asarray(self.base.force(a)), scalar)  # type: ignore[attr-defined]

    def slope(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """c·slope_base(v) [N·s/m]; vectorised."""
        a, scalar = _as_array(v)
        return _out(self.scale * np.asarray(self.base.slope(a)), scalar)  # type: ignore[attr-defined]

    def rest_interval(self) -> tuple[float, float]:
        """``(c·lo, c·hi)`` for c ≥ 0, ``(c·hi, c·lo)`` for c < 0 [N]."""
        lo, hi = self.base.rest_interval()  # type: ignore[attr-defined]
        c = self.scale
        a, b = (c * lo, c * hi) if c >= 0 else (c * hi, c * lo)
        return (a + 0.0, b + 0.0)  # + 0.0 turns −0.0 into 0.0

    def limit_at_zero(self, sign: int) -> float:
        """c·lim F_base(v) as v → 0± [N]."""
        return self.scale * self.base.limit_at_zero(_check_sign(sign)) + 0.0  # type: ignore[attr-defined]

    def sector_bound(self, include_viscous: bool = True) -> float:
        """λ of c·F [6.5]: c·λ_base (c > 0), 0 (c = 0), c·sup slope (c < 0, jump-free base).

        Raises
        ------
        NoFiniteSectorBound
            c > 0 and the base has none; c < 0 and the base jumps at v = 0 (or has a rest set).
        """
        c = self.scale
        if c == 0:
            return 0.0
        if c > 0:
            try:
                return c * self.base.sector_bound(include_viscous=include_viscous)  # type: ignore[attr-defined]
            except NoFiniteSectorBound as exc:
                raise NoFiniteSectorBound(f"scaled by {c!r}: {exc.reason}") from None
        lo, hi = self.base.rest_interval()  # type: ignore[attr-defined]
        jump = self.base.limit_at_zero(+1) - self.base.limit_at_zero(-1)  # type: ignore[attr-defined]
        if lo != 0.0 or hi != 0.0 or jump != 0.0:
            raise NoFiniteSectorBound(
                f"scaled by {c!r} < 0: the base law's upward jump at v = 0 (rest set "
                f"[{lo!r}, {hi!r}]) becomes a downward jump, no finite lambda exists")
        sup = self.base._slope_sup(include_viscous)  # type: ignore[attr-defined]
        if not math.isfinite(sup):
            raise NoFiniteSectorBound(
                f"scaled by {c!r} < 0: the base law's largest slope is unbounded")
        return c * sup + 0.0

    def kernel_params(self) -> NDArray[np.float64]:
        """The base law's (2, 6) rows; the scale is the ``scale`` attribute (docs/ARCHITECTURE.md)."""
        return self.base.kernel_params()  # type: ignore[attr-defined]


STATIC_LAW_TYPES: tuple[type, ...] = ELEMENTARY_LAW_TYPES + (Asymmetric, ScaledLaw)


# --------------------------------------------------------------------------------------------
# Kernel reference evaluator
# --------------------------------------------------------------------------------------------

def _row_and_speeds(params_row: ArrayLike, s: ArrayLike) -> tuple[NDArray[np.float64], NDArray[np.float64], bool]:
    """One kernel row (6,) checked, and the speeds as an array (with whether ``s`` was scalar)."""
    row = np.asarray(params_row, dtype=np.float64)
    if row.shape != (6,):
        raise ValueError(f"params_row must have shape (6,), got {row.shape}")
    a, scalar = _as_array(s)
    return row, a, scalar


def _g_coulomb(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return r[COL_FC] + r[COL_FV] * a


def _g_exp(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return r[COL_FC] + (r[COL_FS] - r[COL_FC]) * np.exp(-((a / r[COL_VS]) ** r[COL_DELTA])) + r[COL_FV] * a


def _g_rational(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return r[COL_FC] + (r[COL_FS] - r[COL_FC]) / (1.0 + (a / r[COL_VS]) ** r[COL_DELTA]) + r[COL_FV] * a


def _g_sqrt(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return r[COL_FS] - r[COL_FC] * np.sqrt(a) + r[COL_FV] * a


def _dg_coulomb(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.full_like(a, r[COL_FV])


def _dg_exp(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    u, d = a / r[COL_VS], r[COL_DELTA]
    # d/ds exp(−u^δ) = −(δ/vs)·u^(δ−1)·exp(−u^δ)
    return (r[COL_FS] - r[COL_FC]) * (-d * u ** (d - 1.0) * np.exp(-(u ** d))) / r[COL_VS] + r[COL_FV]


def _dg_rational(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    u, d = a / r[COL_VS], r[COL_DELTA]
    return (r[COL_FS] - r[COL_FC]) * (-d * u ** (d - 1.0) / (1.0 + u ** d) ** 2) / r[COL_VS] + r[COL_FV]


def _dg_sqrt(r: NDArray[np.float64], a: NDArray[np.float64]) -> NDArray[np.float64]:
    return -r[COL_FC] / (2.0 * np.sqrt(a)) + r[COL_FV]


def _stribeck_min_slope(r: NDArray[np.float64]) -> float | None:
    # δ < 1 with a Stribeck drop: the slope is unbounded at 0+ (SPEC §1); else found numerically
    return -math.inf if (r[COL_DELTA] < 1.0 and r[COL_FS] > r[COL_FC]) else None


def _coulomb_law(r: NDArray[np.float64]) -> Any:
    fc, fs, fv = float(r[COL_FC]), float(r[COL_FS]), float(r[COL_FV])
    if fc == fs == 0.0:
        return Viscous(Fv=fv)
    return Coulomb(Fc=fc, Fv=fv) if fs == fc else CoulombStatic(Fc=fc, Fs=fs, Fv=fv)


@dataclass(frozen=True)
class KernelKind:
    """What the workbench knows about one kernel ``KIND`` (one row of :data:`KERNEL_KINDS`).

    Every function takes one kernel row ``r`` (6,) (columns ``KIND, FC, FS, VS, DELTA, FV``).

    Attributes
    ----------
    code, name
        The ``KIND`` number and its name.
    g, slope
        ``g(r, s)`` and ``dg/ds (r, s)`` of the branch, vectorised in s = |v| ≥ 0 (> 0 for the
        slope) [N], [N·s/m].
    rest_bound
        ``rest_bound(r)``: the end of the rest (stick) interval of the branch at v = 0 [N].
    g_range
        ``g_range(r)``: (inf, sup) of g(s) − FV·s over s > 0 [N] (the p-contact equilibrium box).
    remainder
        ``remainder(r)``: (b0, b1) with |g(s) − FV·s| ≤ b0 + b1·√s for all s > 0 (the search
        radius of the equilibrium sets).
    min_slope
        ``min_slope(r)``: the most negative slope of the branch in closed form (λ of [6.5],
        −inf where none is finite), or None when it must be found numerically.
    law
        ``law(r)``: the elementary law object of the row (for LuGre's curve).
    """

    code: int
    name: str
    g: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
    slope: Callable[[NDArray[np.float64], NDArray[np.float64]], NDArray[np.float64]]
    rest_bound: Callable[[NDArray[np.float64]], float]
    g_range: Callable[[NDArray[np.float64]], tuple[float, float]]
    remainder: Callable[[NDArray[np.float64]], tuple[float, float]]
    min_slope: Callable[[NDArray[np.float64]], float | None]
    law: Callable[[NDArray[np.float64]], Any]


def _stribeck_kind(code: int, name: str, g: Callable, slope: Callable, law_type: type) -> "KernelKind":
    """The row of a Stribeck shape: rest bound FS, g − FV·s between FC and FS, a bounded
    remainder, λ in closed form only where none is finite (δ < 1), the law ``law_type``."""
    return KernelKind(
        code, name, g, slope, rest_bound=lambda r: float(r[COL_FS]),
        g_range=lambda r: (float(min(r[COL_FC], r[COL_FS])), float(max(r[COL_FC], r[COL_FS]))),
        remainder=lambda r: (float(max(abs(r[COL_FC]), abs(r[COL_FS]))), 0.0), min_slope=_stribeck_min_slope,
        law=lambda r: law_type(Fc=r[COL_FC], Fs=r[COL_FS], vs=r[COL_VS], delta=r[COL_DELTA], Fv=r[COL_FV]))


#: The one table of the kernel kinds (docs/ARCHITECTURE.md): a new friction shape is one more
#: row here, its twin in the compiled kernel (``workbench.verify.simulation._kernels._gs``) and
#: in the CasADi BVP (``workbench.verify.orbits.hybrid_bvp._branch_expr``); everything else asks
#: this table through :func:`kernel_kind` and refuses an unknown kind.
KERNEL_KINDS: dict[int, KernelKind] = {k.code: k for k in (
    KernelKind(KIND_COULOMB, "coulomb", _g_coulomb, _dg_coulomb,
               rest_bound=lambda r: float(max(r[COL_FC], r[COL_FS])),
               g_range=lambda r: (float(r[COL_FC]), float(r[COL_FC])),
               remainder=lambda r: (float(max(abs(r[COL_FC]), abs(r[COL_FS]))), 0.0),
               min_slope=lambda r: float(r[COL_FV]), law=_coulomb_law),
    _stribeck_kind(KIND_EXP, "exponential", _g_exp, _dg_exp, ExponentialStribeck),
    _stribeck_kind(KIND_RATIONAL, "rational", _g_rational, _dg_rational, RationalStribeck),
    # g = FS − Fd·√s + FV·s is unbounded below (for Fd > 0) and its slope unbounded at 0+
    KernelKind(KIND_SQRT, "sqrt", _g_sqrt, _dg_sqrt,
               rest_bound=lambda r: float(r[COL_FS]),
               g_range=lambda r: (-math.inf, float(r[COL_FS])),
               remainder=lambda r: (abs(float(r[COL_FS])), abs(float(r[COL_FC]))),
               min_slope=lambda r: -math.inf if r[COL_FC] > 0 else float(r[COL_FV]),
               law=lambda r: SqrtStribeck(Fs=r[COL_FS], Fd=r[COL_FC], Fv=r[COL_FV])),
)}


#: Names of the kernel kinds (the ``name`` column of :data:`KERNEL_KINDS`).
KIND_NAMES: dict[int, str] = {k: v.name for k, v in KERNEL_KINDS.items()}


def kernel_kind(code: Any) -> KernelKind:
    """The :class:`KernelKind` of a ``KIND`` value; a clear ``ValueError`` for an unknown one.

    Examples
    --------
    >>> kernel_kind(1).name
    'exponential'
    >>> kernel_kind(7)
    Traceback (most recent call last):
    ...
    ValueError: kernel KIND 7 is unknown (known: 0 coulomb, 1 exponential, 2 rational, 3 sqrt)
    """
    try:
        c = float(code)
    except (TypeError, ValueError):
        c = math.nan
    kind = KERNEL_KINDS.get(int(c)) if math.isfinite(c) and c == int(c) else None
    if kind is None:
        known = ", ".join(f"{k} {v.name}" for k, v in KERNEL_KINDS.items())
        shown = f"{c:g}" if math.isfinite(c) else repr(code)
        raise ValueError(f"kernel KIND {shown} is unknown (known: {known})")
    return kind


def branch_force(params_row: ArrayLike, s: ArrayLike) -> float | NDArray[np.float64]:
    """g(s) of one kernel row (the NumPy reference of the compiled kernel), s = |v| ≥ 0.

    ``g(s) = FC + (FS − FC)·shape(s/VS) + FV·s`` with shape 0 (KIND 0), exp(−u**DELTA) (KIND 1),
    1/(1 + u**DELTA) (KIND 2); KIND 3: ``g = FS − FC·sqrt(s) + FV·s`` (:data:`KERNEL_KINDS`).
    Vectorised in ``s``.

    Parameters
    ----------
    params_row
        One row (6,) of :meth:`FrictionLaw.kernel_params`.
    s
        Speed(s) |v| [m/s], ≥ 0.

    Returns
    -------
    float or ndarray
        g(s) [N]; at s = 0 the one-sided limit g(0+).
    """
    row, a, scalar = _row_and_speeds(params_row, s)
    kind = kernel_kind(row[COL_KIND])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out = kind.g(row, a)
    return _out(out, scalar)


def branch_slope(params_row: ArrayLike, s: ArrayLike) -> float | NDArray[np.float64]:
    """dg/ds of one kernel row for s = |v| > 0 (NumPy reference of the compiled kernel's slope).

    Parameters
    ----------
    params_row
        One row (6,) of :meth:`FrictionLaw.kernel_params`.
    s
        Speed(s) |v| [m/s], > 0 (at s = 0 the square-root law and δ < 1 give ±inf).

    Returns
    -------
    float or ndarray
        dg/ds [N·s/m]; includes FV.
    """
    row, a, scalar = _row_and_speeds(params_row, s)
    kind = kernel_kind(row[COL_KIND])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        out = np.asarray(kind.slope(row, a), dtype=np.float64) + np.zeros_like(a)
    return _out(out, scalar)


def kernel_force(params: ArrayLike, v: ArrayLike, scale: float = 1.0) -> float | NDArray[np.float64]:
    """Signed force from (2, 6) kernel params: scale·(+g⁺(v) for v > 0, −g⁻(|v|) for v < 0, 0 at 0)."""
    p = np.asarray(params, dtype=np.float64)
    if p.shape != (2, 6):
        raise ValueError(f"params must have shape (2, 6), got {p.shape}")
    a, scalar = _as_array(v)
    s = np.abs(a)
    out = np.where(a > 0, branch_force(p[ROW_POSITIVE], s),
                   np.where(a < 0, -np.asarray(branch_force(p[ROW_NEGATIVE], s)), 0.0))
    return _out(scale * out, scalar)


def kernel_rest_interval(params: ArrayLike, scale: float = 1.0) -> tuple[float, float]:
    """Rest interval ``(−FS⁻, FS⁺)`` from (2, 6) kernel params, times ``scale`` (ends swap if < 0)."""
    p = np.asarray(params, dtype=np.float64)
    lo, hi = -float(p[ROW_NEGATIVE, COL_FS]), float(p[ROW_POSITIVE, COL_FS])
    a, b = (scale * lo, scale * hi) if scale >= 0 else (scale * hi, scale * lo)
    return (a + 0.0, b + 0.0)


# --------------------------------------------------------------------------------------------
# Construction from specs / descriptions
# --------------------------------------------------------------------------------------------

#: Law kind (as in scenario files and :class:`~workbench.models.plant.FrictionSpec`) → class.
LAW_KINDS: dict[str, type] = {
    "viscous": Viscous,
    "coulomb": Coulomb,
    "coulomb-static": CoulombStatic,
    "stribeck-exp": ExponentialStribeck,
    "stribeck-rational": RationalStribeck,
    "stribeck-sqrt": SqrtStribeck,
}


#: Every law kind a scenario file or :class:`~workbench.models.plant.FrictionSpec` may name: the
#: elementary kinds of :data:`LAW_KINDS` and ``"asymmetric"`` (one of them per branch).
LAW_KIND_NAMES: tuple[str, ...] = (*LAW_KINDS, "asymmetric")


_LAW_WORDS = {"viscous": "viscous", "coulomb": "Coulomb", "coulomb-static": "Coulomb + static",
              "stribeck-exp": "exponential Stribeck", "stribeck-rational": "rational Stribeck",
              "stribeck-sqrt": "square-root Stribeck", "asymmetric": "asymmetric"}
_FIELD_WORDS = {"delta": "δ"}


def law_in_words(desc: Mapping[str, Any]) -> str:
    """One line for a law's ``describe()`` dict: its name in words and its parameters rounded
    to 4 significant digits (a zero viscous term left out), as ``workbench describe`` prints it.

    Examples
    --------
    >>> law_in_words(law_from_spec("stribeck-exp", Fc=3.0, Fs=3.6, vs=0.01, delta=2.0).describe())
    'exponential Stribeck: Fc = 3, Fs = 3.6, vs = 0.01, δ = 2'
    >>> law_in_words(law_from_spec("coulomb", Fc=0.4, Fv=0.0030000000000000027).describe())
    'Coulomb: Fc = 0.4, Fv = 0.003'
    """
    law = str(desc.get("law", "?"))
    params = desc.get("parameters", {}) or {}
    if law == "asymmetric":
        return (f"asymmetric: for v > 0 {law_in_words(params['positive'])}; "
                f"for v < 0 {law_in_words(params['negative'])}")
    items = [f"{_FIELD_WORDS.get(k, k)} = {float(v):.4g}" for k, v in params.items()
             if not (k == "Fv" and float(v) == 0.0)]
    return _LAW_WORDS.get(law, law) + (": " + ", ".join(items) if items else "")


def law_from_spec(kind: str, **fields_: float) -> _StaticLaw:
    """Build an elementary law from its kind and fields, e.g.
    ``law_from_spec("stribeck-exp", Fc=0.39, Fs=0.57, vs=0.07, delta=1.0)``.

    Parameters
    ----------
    kind
        One of :data:`LAW_KINDS`: ``"viscous"``, ``"coulomb"``, ``"coulomb-static"``,
        ``"stribeck-exp"``, ``"stribeck-rational"``, ``"stribeck-sqrt"``.
    **fields_
        The dataclass fields of that law (Fc, Fs, vs, delta, Fv, Fd).

    Raises
    ------
    ValueError
        One line, for an unknown kind, an unknown or missing field or an invalid value.
    """
    cls = LAW_KINDS.get(kind)
    if cls is None:
        raise ValueError(f"friction law kind {kind!r} is unknown; expected one of {', '.join(LAW_KINDS)}")
    allowed = [f.name for f in fields(cls)]
    unknown = [k for k in fields_ if k not in allowed]
    if unknown:
        raise ValueError(f"{kind}: unknown field {unknown[0]!r}; expected fields {', '.join(allowed)}")
    required = [f.name for f in fields(cls) if f.default is MISSING]
    missing = [k for k in required if k not in fields_]
    if missing:
        raise ValueError(f"{kind}: missing field {missing[0]!r}; required fields {', '.join(required)}")
    return cls(**fields_)


def asymmetric(pos: _StaticLaw, neg: _StaticLaw) -> Asymmetric:
    """``Asymmetric(pos, neg)``: ``pos`` for v > 0, ``neg`` for v < 0 [5.2], [5.3], [6.28]–[6.30]."""
    return Asymmetric(pos, neg)  # type: ignore[arg-type]


def law_from_dict(d: dict[str, Any]) -> _StaticLaw:
    """Inverse of ``describe()`` for static laws (only ``law`` and ``parameters`` are read)."""
    if not isinstance(d, dict) or "law" not in d:
        raise ValueError(f"law description must be a dict with a 'law' key, got {d!r}")
    kind = d["law"]
    p = d.get("parameters", {})
    if kind == "asymmetric":
        return Asymmetric(law_from_dict(p["positive"]), law_from_dict(p["negative"]))  # type: ignore[arg-type]
    if kind == "scaled":
        return ScaledLaw(law_from_dict(p["base"]), p["scale"])
    return law_from_spec(kind, **p)


# --------------------------------------------------------------------------------------------
# LuGre dynamic friction (beyond the thesis, SPEC §1)
# --------------------------------------------------------------------------------------------

#: The law types LuGre accepts as its Stribeck curve (g bounded away from 0 with Fc > 0).
LUGRE_CURVE_TYPES: tuple[type, ...] = (Coulomb, ExponentialStribeck, RationalStribeck)
_LUGRE_CURVES = LUGRE_CURVE_TYPES


@dataclass(frozen=True)
class LuGre:
    """LuGre dynamic friction with bristle state z (beyond the thesis, SPEC §1, §8.2 of the thesis).

        ż = v − σ0·|v|·z / g(v),        F = σ0·z + σ1·ż + σ2·v,

    with g(v) > 0 the Stribeck curve. At constant v ≠ 0 z tends to z_ss = sign(v)·g(v)/σ0 and
    F to g(v)·sign(v) + σ2·v (:meth:`steady_state_force`). Used as a verification plant: how a
    design made for a static law behaves against unmodelled dynamic friction.

    Parameters
    ----------
    sigma0
        Bristle stiffness σ0 [N/m or N·m/rad], > 0.
    sigma1
        Bristle damping σ1 [N·s/m], ≥ 0.
    sigma2
        Viscous coefficient σ2 [N·s/m], ≥ 0.
    curve
        Stribeck curve giving g(v) [N]: a Coulomb, ExponentialStribeck or RationalStribeck law
        with Fc > 0 (so g is bounded away from 0), or an Asymmetric of those. Normally with
        Fv = 0 (viscous friction is σ2); a curve Fv is part of g.

    Notes
    -----
    z is in m (rad), ż in m/s (rad/s).
    """

    sigma0: float
    sigma1: float
    sigma2: float
    curve: _StaticLaw
    is_regularisation: ClassVar[bool] = False

    def __post_init__(self) -> None:
        s0 = _real("LuGre", "sigma0", self.sigma0)
        s1 = _real("LuGre", "sigma1", self.sigma1)
        s2 = _real("LuGre", "sigma2", self.sigma2)
        if s0 <= 0:
            raise ValueError(f"LuGre.sigma0 must be > 0, got {self.sigma0!r}")
        if s1 < 0:
            raise ValueError(f"LuGre.sigma1 must be >= 0, got {self.sigma1!r}")
        if s2 < 0:
            raise ValueError(f"LuGre.sigma2 must be >= 0, got {self.sigma2!r}")
        branches = ((self.curve.positive, self.curve.negative) if isinstance(self.curve, Asymmetric)
                    else (self.curve,))
        for b in branches:
            if not isinstance(b, _LUGRE_CURVES):
                raise ValueError(f"LuGre.curve must be a Coulomb/Stribeck curve (or an Asymmetric of "
                                 f"them), got {self.curve!r}")
            if b.Fc <= 0 or b.Fv < 0:
                raise ValueError(f"LuGre.curve needs Fc > 0 and Fv >= 0 so that g(v) > 0, got {b!r}")
        _set(self, "sigma0", s0)
        _set(self, "sigma1", s1)
        _set(self, "sigma2", s2)

    @property
    def name(self) -> str:
        return "lugre"

    def g(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """Stribeck curve g(v) > 0 [N] (g(0) = the positive branch's limit g(0+)); vectorised."""
        a, scalar = _as_array(v)
        f = np.asarray(self.curve.force(a))  # type: ignore[attr-defined]
        out = np.where(a > 0, f, np.where(a < 0, -f, self.curve.limit_at_zero(+1)))  # type: ignore[attr-defined]
        return _out(out, scalar)

    def z_dot(self, v: ArrayLike, z: ArrayLike) -> float | NDArray[np.float64]:
        """ż = v − σ0·|v|·z/g(v) [m/s]; broadcasts."""
        a, sa = _as_array(v)
        zz, sz = _as_array(z)
        out = a - self.sigma0 * np.abs(a) * zz / np.asarray(self.g(a))
        return _out(out, sa and sz)

    def force(self, v: ArrayLike, z: ArrayLike, z_dot: ArrayLike | None = None) -> float | NDArray[np.float64]:
        """F = σ0·z + σ1·ż + σ2·v [N]; ż defaults to :meth:`z_dot` (v, z). Broadcasts."""
        a, sa = _as_array(v)
        zz, sz = _as_array(z)
        zd = np.asarray(self.z_dot(a, zz) if z_dot is None else np.asarray(z_dot, dtype=np.float64))
        scalar = sa and sz and zd.ndim == 0
        return _out(self.sigma0 * zz + self.sigma1 * zd + self.sigma2 * a, scalar)

    def steady_state_z(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """z_ss = sign(v)·g(v)/σ0 [m] (ż = 0 at constant v); 0 at v = 0."""
        a, scalar = _as_array(v)
        return _out(np.sign(a) * np.asarray(self.g(a)) / self.sigma0, scalar)

    def steady_state_force(self, v: ArrayLike) -> float | NDArray[np.float64]:
        """g(v)·sign(v) + σ2·v [N]: the static law the model reduces to at constant v."""
        a, scalar = _as_array(v)
        return _out(np.sign(a) * np.asarray(self.g(a)) + self.sigma2 * a, scalar)

    def describe(self) -> dict[str, Any]:
        return {"model": "lugre", "dynamic": True, "is_regularisation": False,
                "note": "dynamic friction model beyond the thesis (SPEC §1), used as a verification plant",
                "parameters": {"sigma0": self.sigma0, "sigma1": self.sigma1, "sigma2": self.sigma2},
                "units": {"sigma0": "N/m (N·m/rad)", "sigma1": "N·s/m (N·m·s/rad)",
                          "sigma2": "N·s/m (N·m·s/rad)", "z": "m (rad)"},
                "curve": self.curve.describe()}  # type: ignore[attr-defined]
