"""Reduced-order observer rule of structure S4 (SPEC §3, thesis §5.3).

Hand-written closed-form rules, no library code:

* critical observer gain ``Lc = (−λ − Fv)/J`` [5.18]: for L > Lc the set-point of S4 is
  globally exponentially stable for all PD gains n1, n2 > 0 (cascade + ISS, [5.19]–[5.22]);
* uniqueness of solutions ``L + n1/L > (−λ − Fv)/J`` and ``r ≤ 1`` [5.11];
* a design helper returning L = Lc + Δ with a stated margin Δ.

λ is the sector slope of the friction law without the viscous part kept in A (for an
asymmetric law the worse branch, λ = min(λ⁺, λ⁻), which gives Lc = max(Lc⁺, Lc⁻)).
Reference: Table 5.1 (J = 0.026, observer Fv = 0.0809, λ⁺ = −2.536, λ⁻ = −1.513) gives
Lc⁺ = 94.4, Lc⁻ = 55.07, Lc = 94.4.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from .errors import Check, SynthesisError

__all__ = ["critical_observer_gain", "uniqueness_condition", "ReducedOrderDesign", "design_reduced_order"]


def _pos(name: str, x: float) -> float:
    x = float(x)
    if not math.isfinite(x) or x <= 0:
        raise SynthesisError(f"{name}: must be a positive finite number, got {x!r}", kind="input")
    return x


def critical_observer_gain(J: float, Fv: float, lam: float) -> float:
    """Critical reduced-order observer gain ``Lc = (−λ − Fv)/J`` [5.18] [1/s].

    Parameters
    ----------
    J : float
        Inertia [kg·m²].
    Fv : float
        Viscous coefficient used by the observer [N·m·s/rad].
    lam : float
        Sector slope λ of [6.5] (≤ 0 for Stribeck) [N·m·s/rad].
    """
    J = _pos("J", J)
    if not math.isfinite(float(lam)) or not math.isfinite(float(Fv)):
        raise SynthesisError("no finite sector bound λ (or Fv): [5.18] does not apply", kind="structural")
    return (-float(lam) - float(Fv)) / J


def uniqueness_condition(L: float, n1: float, r: float, J: float, Fv: float, lam: float) -> Check:
    """Uniqueness condition [5.11]: ``L + n1/L > (−λ − Fv)/J`` and ``r ≤ 1``.

    Returns a :class:`Check` whose value is ``L + n1/L − Lc`` [1/s] (threshold 0); it fails
    also when r > 1 (then value = 1 − r).
    """
    L = _pos("L", L)
    Lc = critical_observer_gain(J, Fv, lam)
    lhs = L + float(n1) / L
    if float(r) > 1.0:
        return Check("uniqueness_5_11", False, 1.0 - float(r), 0.0, ">",
                     "[5.11] needs r ≤ 1 (compensation scale); value = 1 − r")
    return Check("uniqueness_5_11", lhs > Lc, lhs - Lc, 0.0, ">",
                 f"[5.11] L + n1/L − (−λ − Fv)/J (Lc = {Lc:.4g} 1/s)")


@dataclass(frozen=True)
class ReducedOrderDesign:
    """S4 observer gain with its margin over the critical gain.

    Attributes
    ----------
    L : float
        Observer gain [1/s].
    Lc : float
        Critical gain [5.18] [1/s].
    margin_abs, margin_rel : float
        L − Lc [1/s] and (L − Lc)/max(|Lc|, Fv/J).
    checks : tuple of Check
        ``L_above_critical`` (GES for all n1, n2 > 0) and, when n1 is given, [5.11].
    """

    L: float
    Lc: float
    margin_abs: float
    margin_rel: float
    checks: tuple[Check, ...]

    def to_dict(self) -> dict[str, Any]:
        return {"L": self.L, "Lc": self.Lc, "margin_abs": self.margin_abs, "margin_rel": self.margin_rel,
                "checks": {c.name: c.to_dict() for c in self.checks}}


def design_reduced_order(J: float, Fv: float, lam: float, *, margin: float = 0.1,
                         n1: float | None = None, r: float = 1.0) -> ReducedOrderDesign:
    """Return L = Lc + Δ with Δ = margin·max(|Lc|, Fv/J) (S4, [5.18], [5.11]).

    Parameters
    ----------
    J, Fv, lam : float
        As in :func:`critical_observer_gain`.
    margin : float
        Relative margin (> 0) over the critical gain.
    n1 : float, optional
        Proportional PD gain (> 0) for the uniqueness check [5.11].
    r : float
        Compensation scale (uniqueness needs r ≤ 1).

    Raises
    ------
    SynthesisError
        If the margin is not positive or [5.11] fails (e.g. r > 1).
    """
    margin = _pos("margin", margin)
    J = _pos("J", J)
    Lc = critical_observer_gain(J, Fv, lam)
    scale = max(abs(Lc), abs(float(Fv)) / J, 1e-12)
    L = Lc + margin * scale
    if L <= 0:
        L = margin * scale
    checks = [Check("L_above_critical", L > Lc, (L - Lc) / scale, 0.0, ">",
                    "(L − Lc)/max(|Lc|, Fv/J): L > Lc gives GES for all n1, n2 > 0 [5.18]–[5.22]")]
    if n1 is not None:
        c = uniqueness_condition(L, _pos("n1", n1), r, J, Fv, lam)
        checks.append(c)
        if not c.passed:
            raise SynthesisError(f"reduced-order design refused: {c.describe()}", kind="structural", check=c)
    elif float(r) > 1.0:
        c = uniqueness_condition(L, 1.0, r, J, Fv, lam)
        raise SynthesisError(f"reduced-order design refused: {c.describe()}", kind="structural", check=c)
    return ReducedOrderDesign(L=float(L), Lc=float(Lc), margin_abs=float(L - Lc),
                              margin_rel=float((L - Lc) / scale), checks=tuple(checks))
