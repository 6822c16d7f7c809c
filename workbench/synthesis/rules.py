"""Closed-form design rules with sympy (SPEC §4 closed-form check, §6 Routh–Hurwitz).

Hand-written algorithms on top of sympy's polynomial arithmetic:

* :func:`observer_transfer` — T(s) = H(sI − M)⁻¹B with H = E − kC, M = A − LC − λBH [6.32];
* :func:`routh_hurwitz` — Routh array of a (symbolic) characteristic polynomial; the
  conditions are "every first-column entry > 0" (leading coefficient normalised positive);
* :func:`spr_conditions` — SPR conditions of a relative-degree-one T = n/d: d Hurwitz
  (Routh), ``q(ω²) = Re[n(jω)d(−jω)] > 0`` for all ω (q(0) > 0, leading coefficient > 0 —
  the latter is lim ω² Re T(jω) > 0 — and, for deg q = 2, the discriminant alternative);
* a simplifier that drops factors known to be positive (symbol assumptions, or equal to
  another condition) and conditions that are non-negative combinations of the others;
* :func:`arm_spr_conditions` — the 1-DOF arm of SPEC §4, which must give the exact set
  ``k > −(λ+Fv)/J, l1 > k, l2 > (kλ − l1(λ+Fv))/J`` (incl. the erratum l1 > k) and
  A + BN Hurwitz iff n1 < 0, n2 < Fv;
* :func:`hurwitz_interval` — the set of one design variable for which a numeric-coefficient
  polynomial is Hurwitz (flexible servo: 0 < Kc < 5.37e−4 with td = 0.03 s, [3.6]).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Iterable, Sequence

import sympy as sp

__all__ = [
    "observer_transfer",
    "routh_hurwitz",
    "spr_conditions",
    "SPRConditions",
    "simplify_conditions",
    "solve_condition",
    "arm_symbols",
    "arm_spr_conditions",
    "arm_controller_conditions",
    "hurwitz_interval",
    "closed_loop_polynomial",
]


# ---------------------------------------------------------------------------------------
# transfer function and Routh array
# ---------------------------------------------------------------------------------------
def observer_transfer(A: sp.Matrix, B: sp.Matrix, C: sp.Matrix, E: sp.Matrix, L: sp.Matrix,
                      k: Any, lam: Any, s: sp.Symbol) -> tuple[sp.Expr, sp.Expr]:
    """``T(s) = H(sI − M)⁻¹B`` with ``H = E − kC``, ``M = A − LC − λBH`` [6.32].

    Returns ``(num, den)`` polynomials in s with a common factor removed (``sympy.cancel``)
    and the leading coefficient of ``den`` made sign-definite where sympy can decide it.
    """
    A, B, C, E, L = (sp.Matrix(X) for X in (A, B, C, E, L))
    kk = sp.Matrix([[k]]) if not isinstance(k, sp.MatrixBase) else sp.Matrix(k)
    H = E - kk * C
    M = A - L * C - lam * B * H
    n = A.shape[0]
    sIM = s * sp.eye(n) - M
    num = sp.expand((H * sIM.adjugate() * B)[0, 0])
    den = sp.expand(sIM.det())
    T = sp.cancel(num / den)
    nu, de = sp.fraction(T)
    nu, de = sp.expand(nu), sp.expand(de)
    lc = sp.Poly(de, s).LC()
    if lc.is_negative:
        nu, de = -nu, -de
    return nu, de


def routh_hurwitz(poly: sp.Expr, s: sp.Symbol) -> list[sp.Expr]:
    """First column of the Routh array of ``poly`` (in s), each entry must be > 0.

    The polynomial is first multiplied by −1 when its leading coefficient is known to be
    negative; if the sign is unknown the leading coefficient is the first entry. Entries are
    rational functions of the parameters (simplified with ``sympy.cancel``).

    Raises
    ------
    ValueError
        If a first-column entry vanishes identically (singular Routh case).
    """
    P = sp.Poly(sp.expand(poly), s)
    coeffs = [sp.cancel(c) for c in P.all_coeffs()]
    if coeffs[0].is_negative:
        coeffs = [-c for c in coeffs]
    deg = len(coeffs) - 1
    r0 = coeffs[0::2]
    r1 = coeffs[1::2]
    width = len(r0)
    r1 = r1 + [sp.Integer(0)] * (width - len(r1))
    first = [r0[0], r1[0]] if deg >= 1 else [r0[0]]
    rows = [r0, r1]
    for _ in range(deg - 1):
        a, b = rows[-2], rows[-1]
        if sp.simplify(b[0]) == 0:
            raise ValueError("Routh array: zero in the first column (singular case)")
        new = [sp.cancel((b[0] * a[j + 1] - a[0] * b[j + 1]) / b[0]) for j in range(width - 1)]
        new.append(sp.Integer(0))
        rows.append(new)
        first.append(new[0])
    return first[: deg + 1]


# ---------------------------------------------------------------------------------------
# simplification of a set of strict inequalities expr > 0
# ---------------------------------------------------------------------------------------
def _strip_positive_factors(e: sp.Expr, known: Sequence[sp.Expr]) -> sp.Expr:
    """Remove factors of ``e`` known to be positive (assumptions or ∈ known conditions)."""
    e = sp.factor(sp.cancel(e))
    num, den = sp.fraction(e)
    out = sp.Integer(1)
    for part, power_sign in ((num, 1), (den, -1)):
        coeff, facs = sp.factor_list(part)
        sign = 1 if coeff > 0 else -1
        out *= sign
        for f, mult in facs:
            if f.is_positive:
                continue
            if f.is_negative:
                if mult % 2:
                    out *= -1
                continue
            if mult % 2 == 0:
                continue  # f² > 0 generically (f ≠ 0)
            if any(_same_up_to_positive(f, g) for g in known):
                continue
            if any(_same_up_to_positive(-f, g) for g in known):
                out *= -1
                continue
            out *= f
    return sp.expand(out)


def _same_up_to_positive(f: sp.Expr, g: sp.Expr) -> bool:
    r = sp.cancel(f / g)
    return bool(r.free_symbols.isdisjoint(f.free_symbols | g.free_symbols) or r.is_number) and bool(
        r.is_positive)


def _redundant(i: int, exprs: list[sp.Expr], gains: Sequence[sp.Symbol]) -> bool:
    """Is exprs[i] = Σ c_j exprs[j] + r with c_j ≥ 0, r ≥ 0 independent of the gains?"""
    others = [e for j, e in enumerate(exprs) if j != i]
    if not others or not gains:
        return False
    cs = sp.symbols(f"_c0:{len(others)}")
    resid = sp.expand(exprs[i] - sum(c * e for c, e in zip(cs, others)))
    try:
        P = sp.Poly(resid, *gains)
    except sp.PolynomialError:
        return False
    eqs = [coef for mon, coef in P.terms() if any(mon)]
    sol = sp.solve(eqs, cs, dict=True) if eqs else [{}]
    for so in sol:
        vals = [sp.simplify(so.get(c, c).subs({c2: 0 for c2 in cs})) for c in cs]
        if not all(v.is_nonnegative for v in vals):
            continue
        rem = sp.simplify(resid.subs(dict(zip(cs, vals))))
        if rem.free_symbols & set(gains):
            continue
        if rem.is_nonnegative:
            return True
    return False


def simplify_conditions(exprs: Iterable[sp.Expr], gains: Sequence[sp.Symbol] = ()) -> list[sp.Expr]:
    """Simplify a set of conditions ``e > 0``: drop positive factors, duplicates and
    conditions that are non-negative combinations of the others (linear in ``gains``)."""
    cur = [sp.expand(sp.cancel(e)) for e in exprs]
    for _ in range(4):
        changed = False
        new = []
        for i, e in enumerate(cur):
            known = [g for j, g in enumerate(cur) if j != i and g != e]
            e2 = _strip_positive_factors(e, known)
            if e2 != e:
                changed = True
            new.append(e2)
        cur = []
        for e in new:
            if e.is_positive or e == 1:
                changed = True
                continue
            if any(_same_up_to_positive(e, g) for g in cur):
                changed = True
                continue
            cur.append(e)
        if not changed:
            break
    i = 0
    while i < len(cur):
        if _redundant(i, cur, gains):
            cur.pop(i)
        else:
            i += 1
    return cur


def solve_condition(e: sp.Expr, order: Sequence[sp.Symbol]) -> sp.Rel:
    """Write ``e > 0`` as ``x > bound`` / ``x < bound`` for the first x in ``order`` whose
    coefficient in e (linear) has a known sign; otherwise return ``e > 0``."""
    for x in order:
        if x not in e.free_symbols:
            continue
        P = sp.Poly(e, x)
        if P.degree() != 1:
            continue
        a, b = P.all_coeffs()
        bound = sp.simplify(-b / a)
        if a.is_positive:
            return sp.StrictGreaterThan(x, bound)
        if a.is_negative:
            return sp.StrictLessThan(x, bound)
    return sp.StrictGreaterThan(e, 0)


# ---------------------------------------------------------------------------------------
# SPR conditions
# ---------------------------------------------------------------------------------------
@dataclass
class SPRConditions:
    """SPR conditions of T = num/den.

    Attributes
    ----------
    num, den : sympy expressions (polynomials in s)
    routh : list
        First-column Routh entries of den (each > 0).
    frequency : list
        ``q(0) > 0`` and ``lead(q) > 0`` (plus the deg-2 alternative) for
        q(x) = Re[n(jω)d(−jω)], x = ω².
    conditions : list
        Simplified set, as expressions e (meaning e > 0).
    q : sympy expression in x
    notes : list of str
    """

    num: sp.Expr
    den: sp.Expr
    routh: list[sp.Expr]
    frequency: list[Any]
    conditions: list[Any]
    q: sp.Expr
    x: sp.Symbol
    notes: list[str] = field(default_factory=list)

    def relations(self) -> list[Any]:
        return [c if isinstance(c, (sp.Rel, sp.Or, sp.And)) else sp.StrictGreaterThan(c, 0)
                for c in self.conditions]

    def holds(self, values: dict[Any, float]) -> bool:
        """Evaluate all conditions at numeric values."""
        return all(bool(r.subs(values)) for r in self.relations())


def _even_odd(p: sp.Expr, s: sp.Symbol, w: sp.Symbol) -> tuple[sp.Expr, sp.Expr]:
    """p(jω) = Ev(ω) + j·Od(ω) with real polynomials Ev, Od."""
    P = sp.Poly(p, s)
    ev = sp.Integer(0)
    od = sp.Integer(0)
    for (k,), c in P.terms():
        if k % 2 == 0:
            ev += c * (-1) ** (k // 2) * w ** k
        else:
            od += c * (-1) ** ((k - 1) // 2) * w ** k
    return sp.expand(ev), sp.expand(od)


def spr_conditions(num: sp.Expr, den: sp.Expr, s: sp.Symbol, gains: Sequence[sp.Symbol] = ()) -> SPRConditions:
    """SPR conditions of T = num/den (relative degree one), simplified w.r.t. ``gains``."""
    dn = sp.Poly(den, s).degree()
    nn = sp.Poly(num, s).degree()
    notes: list[str] = []
    if dn - nn != 1:
        notes.append(f"relative degree {dn - nn} ≠ 1: T cannot be SPR")
    routh = routh_hurwitz(den, s)
    w = sp.Symbol("omega", positive=True)
    x = sp.Symbol("x", nonnegative=True)
    en, on = _even_odd(num, s, w)
    ed, od = _even_odd(den, s, w)
    qw = sp.expand(en * ed + on * od)  # Re[n(jω) d(−jω)]
    q = sp.expand(qw.subs(w, sp.sqrt(x)))
    Q = sp.Poly(q, x)
    cs = Q.all_coeffs()[::-1]  # c0, c1, ...
    freq: list[Any] = [cs[0], Q.LC()]
    if Q.degree() == 2:
        c0, c1, c2 = cs
        freq.append(sp.Or(c1 > 0, 4 * c0 * c2 - c1 ** 2 > 0))
    elif Q.degree() > 2:
        notes.append(f"deg q = {Q.degree()} > 2: q(x) > 0 for x > 0 is not expanded symbolically "
                     "(check numerically)")
    exprs = [e for e in routh + freq if not isinstance(e, sp.Or)]
    simp = simplify_conditions(exprs, gains)
    ors = [e for e in freq if isinstance(e, sp.Or)]
    return SPRConditions(num=num, den=den, routh=routh, frequency=freq, conditions=simp + ors, q=q, x=x,
                         notes=notes)


# ---------------------------------------------------------------------------------------
# the 1-DOF rotating arm (SPEC §4, §6)
# ---------------------------------------------------------------------------------------
def arm_symbols() -> dict[str, sp.Symbol]:
    """Symbols of the arm: J, Fv > 0, λ < 0 (lam), gains k, l1, l2, n1, n2 (real), s."""
    return {
        "J": sp.Symbol("J", positive=True),
        "Fv": sp.Symbol("Fv", positive=True),
        "lam": sp.Symbol("lambda", negative=True),
        "k": sp.Symbol("k", real=True),
        "l1": sp.Symbol("l1", real=True),
        "l2": sp.Symbol("l2", real=True),
        "n1": sp.Symbol("n1", real=True),
        "n2": sp.Symbol("n2", real=True),
        "s": sp.Symbol("s"),
    }


def _arm_matrices(S: dict[str, sp.Symbol]):
    J, Fv = S["J"], S["Fv"]
    A = sp.Matrix([[0, 1], [0, -Fv / J]])
    B = sp.Matrix([[0], [1 / J]])
    C = sp.Matrix([[1, 0]])
    E = sp.Matrix([[0, 1]])
    return A, B, C, E


def arm_spr_conditions() -> dict[str, Any]:
    """SPR conditions of the S5 observer for the symbolic 1-DOF arm (SPEC §4, [6.32]).

    Returns
    -------
    dict
        ``symbols``, ``num``, ``den`` (T = num/den), ``spr`` (:class:`SPRConditions`),
        ``solved`` (dict gain → relation, e.g. ``l1 > k``), ``relations`` (list).
    """
    S = arm_symbols()
    A, B, C, E = _arm_matrices(S)
    L = sp.Matrix([[S["l1"]], [S["l2"]]])
    num, den = observer_transfer(A, B, C, E, L, S["k"], S["lam"], S["s"])
    gains = (S["l2"], S["l1"], S["k"])
    spr = spr_conditions(num, den, S["s"], gains)
    solved = {}
    for e in spr.conditions:
        r = solve_condition(e, gains) if not isinstance(e, sp.Or) else e
        lhs = r.lhs if isinstance(r, sp.Rel) else None
        name = str(lhs) if lhs in gains else str(r)
        solved[name] = r
    return {"symbols": S, "num": num, "den": den, "spr": spr, "solved": solved,
            "relations": list(solved.values())}


def closed_loop_polynomial(A: sp.Matrix, B: sp.Matrix, N: sp.Matrix, s: sp.Symbol) -> sp.Expr:
    """det(sI − (A + BN))."""
    A = sp.Matrix(A)
    return sp.expand((s * sp.eye(A.shape[0]) - A - sp.Matrix(B) * sp.Matrix(N)).det())


def arm_controller_conditions() -> dict[str, Any]:
    """A + BN Hurwitz for the arm with N = [n1, n2] (SPEC §4: iff n1 < 0 and n2 < Fv)."""
    S = arm_symbols()
    A, B, _, _ = _arm_matrices(S)
    N = sp.Matrix([[S["n1"], S["n2"]]])
    poly = closed_loop_polynomial(A, B, N, S["s"])
    conds = simplify_conditions(routh_hurwitz(poly, S["s"]), (S["n1"], S["n2"]))
    solved = {}
    for e in conds:
        r = solve_condition(e, (S["n1"], S["n2"]))
        solved[str(r.lhs) if isinstance(r, sp.Rel) else str(r)] = r
    return {"symbols": S, "poly": poly, "conditions": conds, "solved": solved}


def hurwitz_interval(poly: sp.Expr, s: sp.Symbol, var: sp.Symbol) -> sp.Set:
    """Set of real ``var`` for which ``poly`` (numeric except for var) is Hurwitz.

    Floats are converted to exact rationals first; the Routh conditions are solved with
    ``sympy.solve_univariate_inequality`` and intersected.
    """
    v = sp.Symbol(var.name, real=True)
    p = sp.nsimplify(sp.expand(poly).subs(var, v), rational=True)
    lead = sp.Poly(p, s).LC()
    region: sp.Set = sp.S.Reals
    if lead.free_symbols:
        region = region & sp.solve_univariate_inequality(lead > 0, v, relational=False)
        p_use = p
    else:
        p_use = p if lead > 0 else -p
    for e in routh_hurwitz(p_use, s):
        e = sp.cancel(e)
        if not e.free_symbols:
            if not e > 0:
                return sp.S.EmptySet
            continue
        region = region & sp.solve_univariate_inequality(e > 0, v, relational=False)
    return region
