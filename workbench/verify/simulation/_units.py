"""Compiled (numba) unit encoding of the exact Filippov simulator for p frictional contacts: the
field, the guards, the joint stick solve and the transition rules that the one event loop
(:func:`workbench.verify.simulation._event_loop.run_chunk`, with an ``E_unit`` array) runs.

The loop (``workbench.verify.simulation.loop.ClosedLoop`` of p contacts, SPEC §2 "beyond the thesis") is written as
U switching *units*

    ż = A z − Σᵤ βᵤ·φᵤ,      φᵤ = σᵤ·Fᵤ(rᵤ·z)   (set-valued at rᵤ·z = 0),

one unit per friction contact (β = b_i, r = c_i, σ = 1) and one per compensation input
(β = −d_j, r = g_j, σ = s: the term + s·d_j·F̂_j(g_j·z)).  Every unit has a mode: +1 (r·z > 0,
φ = +σ·g⁺(r·z)), −1 (φ = −σ·g⁻(−r·z)) or 0 (held on r·z = 0).  The value of a held unit is

* type FIL (friction contacts, and compensation inputs whose own value enters ṙ·z, r·β ≠ 0):
  Filippov's equivalent value, the one that keeps rᵤ·ż = 0; all held FIL units are solved
  *together* from the linear system M_SS·φ_S = R_S·A·z − Σ_{u∉S} (R_S·βᵤ)·φᵤ with M = R·Bᵀ
  (M_SS is C_f·B_f for the contacts: the inverse-inertia matrix seen by the contacts);
* type CLIP (compensation inputs with r·β = 0, S3 and S5 of the arm): σ·clip(h·z) to the law's
  rest interval [6.11], held while |r·z| ≤ wtolᵤ.  The band wtolᵤ = max(1, ‖rᵤ‖₁)·(atol +
  rtol·|z0|∞) is what one accepted step may err in r·z (``loop._surface_band``, the 1-contact
  kernel's wtol too).  A free CLIP unit that
  reaches r·z = 0 crosses (its value does not enter ṙ·z) unless the state *rests* on the
  surface, |ṙ·z| ≤ wtolᵤ·max(1, ‖A‖∞): r·z would need longer than the loop's fastest time scale
  1/‖A‖∞ to leave the band; then it is held.  Without this rule a loop at rest (the two-contact
  stage after ≈ 6 s: |w₁| ≲ 1e−12, below what the integration resolves in w₁ = g₁·z with
  ‖g₁‖₁ ≈ 100) crossed the surface on integration noise every few milliseconds (~30 events/s)
  — not Filippov behaviour of the model, whose w₁ decays to 0 (the rule is
  ``_kernels.rests_on_surface``, the 1-contact kernel's too);
* type OFF (a contact without friction or an input without column): φ ≡ 0, no events.

Which modes follow an event (simultaneous sticking).  When a unit reaches its surface, or a held
unit's force leaves its interval, the units on their surfaces (the held FIL units and the one that
arrived) form a set K of k units, and the next modes of K solve a small mixed complementarity
problem: held units' forces may be held (``_kernels.may_hold``, the one hold rule of both
encodings: inside their intervals [lo − tolR, hi + tolR] (tolR: what the integration resolves
in the value, ``loop._hold_tolerances``), the same margins as the exit guards
``_kernels.hold_margins``, and m = r·β > 0, so a compensation
whose own value pushes w away is never held on arrival: repulsive sliding), units set to ±
moving off their surface in that direction (ṙ·z > 0 for +, < 0 for −, with the one-sided limit
φ = ±σ·g±(0)).  We solve it by **enumerating the 3ᵏ mode combinations**, those with more held
units first (so that, as for one contact, rest wins over slip where both are consistent, e.g. the
Coulomb + static law between Fc and Fs), and among the free modes the side the unit arrives
from first (where both sides are consistent, a repulsive surface, the state stays on its side,
as the 1-contact rule), each with one k×k solve.  Why enumeration and not a
pivoting LCP solver (Lemke) or a projected Gauss–Seidel: for the plants in scope p ≤ 4 and k ≤ 2p,
so at most a few hundred tiny solves per event (microseconds); it is exact (no iteration
tolerance), it handles the asymmetric intervals and the ± limits of the Stribeck branches
without a reformulation, and when M_SS is a P-matrix (true for mechanical contacts, M_SS = E M⁻¹
Eᵀ symmetric positive definite) the consistent combination with the most held units is the
unique solution of the LCP, so the order of the enumeration does not change the answer.  If no
combination is consistent (only within round-off of a boundary), each unit of K follows the
one-contact rule with the others held (slip in the direction of the violated bound).

Guards (mode valid while φ ≤ 0), two per unit, index 2u and 2u + 1:

    free +:   −r·z − vtol            free −:   r·z − vtol
    held FIL: φᵤ − hi − tolR, lo − φᵤ − tolR   (``_kernels.hold_margins``, as the 1-contact guards)
    held CLIP: r·z − wtolᵤ, −r·z − wtolᵤ

Per unit Zeno guard: ZENO_RING events of the same unit within ``zeno_dt`` are an accumulation;
it is resolved once per unit by holding it (FIL: when its equivalent force may be held,
``_kernels.may_hold`` with the band tolR of its exit guards; CLIP: |r·z| ≤ wtolᵤ, the band of
its guards), else the run stops with status "zeno".  Saltation matrices
S = I + (f⁺ − f⁻)∇φᵀ/(∇φᵀf⁻) of the triggering guard multiply Φ at every mode change, so the
monodromy matrix (SPEC §5) includes every switching surface of every contact.

``METHOD_SWITCH``: the switch model [2.13], [4.3] per unit: units with |r·z| ≤ η (FIL type) are
stuck with rᵤ·ż = −κᵤ·rᵤ·z, solved together; a stuck unit whose force exceeds its interval is
clamped at the violated bound and the rest re-solved (active set, at most U passes); CLIP units
use clip(h·z) at exactly r·z = 0.  It is a numerical device for cross-checks, not the model.

``METHOD_ARCTAN``: the arctan law [2.11] per contact, φᵤ = g(x)·(2/π)·arctan(ε·x) at x = rᵤ·z
(g the branch magnitude of the side x is on); the compensation units keep the discontinuous law
(its sign at w, clip(h·z) at w = 0), as the one-contact arctan method does.  A smooth ODE: no
events, a numerical device for cross-checks, not the model.

Data layout: the unit tables travel in one packed float64 array ``P`` (:func:`pack`, as the
1-contact encoding's ``P``): the hot path — the field (:func:`rhs_p`, six times per step) and the
guards (:func:`guards_p`, four times per step plus the root finding) — indexes it directly (calls
between compiled functions cost per array argument), the per-event logic works on the views of
:func:`unpack`.  Compiled with ``_kernels.njit`` (one specialisation per argument types).

Reused from :mod:`workbench.verify.simulation._kernels` by import (one home per formula): the friction
branches ``branch_g``/``branch_slope``, the dense output ``dense_eval``, the saltation update and
the rules of the event loop both encodings share — the root finder ``illinois``, the hold rule
(``may_hold``, on arrival, at a start and in the Zeno hold) with its exit margins
(``hold_margins``) and the rest rule on a surface (``rests_on_surface``); the
stepping, the step-size and NaN rule and the Zeno ring are the event loop's.  Written by hand here
(no library does it): the event logic of the units — the unit field, the joint stick solve, the
enumeration of the next modes and the Zeno hold.
"""
from __future__ import annotations

import numpy as np

from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation._unit_pack import pack  # noqa: F401 - the writer of P (plain NumPy)

njit = K.njit   # one specialisation per argument types (literal arguments widened)

# unit types
FIL, CLIP, OFF = 0, 1, 2
# unit modes (same codes as the 1-contact kernel: STICK = 0, SLIP_POS = 1, SLIP_NEG = 2)
HELD, POS, NEG = 0, 1, 2
# columns of the unit table UP
UP_TYPE, UP_SCALE, UP_LO, UP_HI, UP_CLO, UP_CHI, UP_TOLR, UP_KAPPA, UP_KIND, UP_WTOL = range(10)
NUP = 10
# UP_KIND: 0 friction contact, 1 compensation input
# global scalars GS
GS_VTOL, GS_ETA, GS_METHOD, GS_P, GS_WREST, GS_EPS = range(6)
NGS = 6
METHOD_EXACT, METHOD_SWITCH, METHOD_ARCTAN = K.METHOD_EXACT, K.METHOD_SWITCH, K.METHOD_ARCTAN
ZENO_RING = K.ZENO_RING

_JIT = dict(cache=True, error_model="numpy")


# =============================================================================================
# small dense linear algebra
# =============================================================================================
@njit(**_JIT)
def _solve(M, b, k):
    """Solve M[:k, :k] x = b[:k] in place in b (Gaussian elimination, partial pivoting).
    Returns False when the matrix is numerically singular."""
    for c in range(k):
        piv = c
        best = abs(M[c, c])
        for r in range(c + 1, k):
            if abs(M[r, c]) > best:
                best = abs(M[r, c])
                piv = r
        if best <= 1e-300:
            return False
        if piv != c:
            for j in range(k):
                tmp = M[c, j]
                M[c, j] = M[piv, j]
                M[piv, j] = tmp
            tmp = b[c]
            b[c] = b[piv]
            b[piv] = tmp
        for r in range(c + 1, k):
            f = M[r, c] / M[c, c]
            if f != 0.0:
                for j in range(c, k):
                    M[r, j] -= f * M[c, j]
                b[r] -= f * b[c]
    for c in range(k - 1, -1, -1):
        acc = b[c]
        for j in range(c + 1, k):
            acc -= M[c, j] * b[j]
        b[c] = acc / M[c, c]
    return True


# =============================================================================================
# unit values, field, Jacobian
# =============================================================================================
@njit(**_JIT)
def _rows(R, z, out):
    """out[u] = R[u]·z over the columns of R."""
    for u in range(R.shape[0]):
        acc = 0.0
        for i in range(R.shape[1]):
            acc += R[u, i] * z[i]
        out[u] = acc


@njit(**_JIT)
def _free_value(u, m, x, LW, UP):
    """φ of a free unit in mode m at r·z = x (branches continued past the surface)."""
    sg = UP[u, UP_SCALE]
    if m == POS:
        return sg * K._gP(LW, 2 * u, x)
    return -sg * K._gP(LW, 2 * u + 1, -x)


@njit(**_JIT)
def _free_slope(u, m, x, LW, UP):
    sg = UP[u, UP_SCALE]
    if m == POS:
        return sg * K._gslP(LW, 2 * u, x)
    return sg * K._gslP(LW, 2 * u + 1, -x)


@njit(**_JIT)
def values(z, modes, limits, A, R, Bc, Hr, RA, RB, LW, UP, phi, rz, M, rhsb, idx):
    """φ of every unit in the mode assignment ``modes``; rz = R·z.  ``limits[u] = 1`` evaluates a
    free unit at its one-sided limit (r·z = 0) instead of at r·z.  Returns False when the held
    FIL units' system is singular."""
    U = R.shape[0]
    nz = A.shape[0]
    _rows(R, z, rz)
    k = 0
    for u in range(U):
        t = UP[u, UP_TYPE]
        m = modes[u]
        if t == OFF:
            phi[u] = 0.0
        elif m == HELD:
            if t == CLIP:
                acc = 0.0
                for i in range(nz):
                    acc += Hr[u, i] * z[i]
                acc = min(max(acc, UP[u, UP_CLO]), UP[u, UP_CHI])
                phi[u] = UP[u, UP_SCALE] * acc
            else:
                phi[u] = 0.0
                idx[k] = u
                k += 1
        else:
            x = 0.0 if limits[u] else rz[u]
            phi[u] = _free_value(u, m, x, LW, UP)
    if k == 0:
        return True
    return _held_solve(z, RA, RB, phi, idx, k, M, rhsb)


@njit(**_JIT)
def _held_solve(z, RA, RB, phi, idx, k, M, rhsb):
    """The joint stick solve of the held FIL units idx[:k] (module docstring):
    M_SS·φ_S = R_S·A·z − Σ_{u∉S} (R_S·βᵤ)·φᵤ, their φ into ``phi`` (whose held entries are 0 on
    entry).  Returns False when M_SS is numerically singular."""
    nz = RA.shape[1]
    U = RB.shape[1]
    for a in range(k):
        ua = idx[a]
        acc = 0.0
        for i in range(nz):
            acc += RA[ua, i] * z[i]
        for u in range(U):
            acc -= RB[ua, u] * phi[u]   # held FIL entries are still 0
        rhsb[a] = acc
        for b in range(k):
            M[a, b] = RB[ua, idx[b]]
    if not _solve(M, rhsb, k):
        return False
    for a in range(k):
        phi[idx[a]] = rhsb[a]
    return True


@njit(**_JIT)
def _values_w(z, modes, A, R, Bc, Hr, RA, RB, LW, UP, W):
    """:func:`values` on the workspace W (rows φ, R·z, right-hand side, limits, then M); the
    limits row W[3] is set by the caller (see :func:`_no_limits`)."""
    U = R.shape[0]
    return values(z, modes, W[3], A, R, Bc, Hr, RA, RB, LW, UP, W[0], W[1], W[4:4 + U], W[2],
                  np.empty(U, dtype=np.int64))


@njit(**_JIT)
def _no_limits(W, U):
    for u in range(U):
        W[3, u] = 0.0


@njit(**_JIT)
def field_from(z, phi, A, Bc, out):
    """out = A z − Σ βᵤ φᵤ (first nz entries)."""
    nz = A.shape[0]
    U = Bc.shape[0]
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += A[i, j] * z[j]
        for u in range(U):
            acc -= Bc[u, i] * phi[u]
        out[i] = acc


@njit(**_JIT)
def grads(z, modes, rz, A, R, Bc, Hr, RA, RB, LW, UP, G, M, idx):
    """G[u] = ∇φᵤ in the mode assignment (held FIL units from the joint solve)."""
    U = R.shape[0]
    nz = A.shape[0]
    k = 0
    for u in range(U):
        t = UP[u, UP_TYPE]
        m = modes[u]
        for i in range(nz):
            G[u, i] = 0.0
        if t == OFF:
            continue
        if m == HELD:
            if t == CLIP:
                acc = 0.0
                for i in range(nz):
                    acc += Hr[u, i] * z[i]
                if UP[u, UP_CLO] < acc < UP[u, UP_CHI]:
                    for i in range(nz):
                        G[u, i] = UP[u, UP_SCALE] * Hr[u, i]
            else:
                idx[k] = u
                k += 1
        else:
            sl = _free_slope(u, m, rz[u], LW, UP)
            for i in range(nz):
                G[u, i] = sl * R[u, i]
    if k == 0:
        return True
    rb = np.empty(k)
    for i in range(nz):
        for a in range(k):
            ua = idx[a]
            acc = RA[ua, i]
            for u in range(U):
                acc -= RB[ua, u] * G[u, i]
            rb[a] = acc
            for b in range(k):
                M[a, b] = RB[ua, idx[b]]
        if not _solve(M, rb, k):
            return False
        for a in range(k):
            G[idx[a], i] = rb[a]
    return True


@njit(**_JIT)
def _switch_values(z, A, R, Bc, Hr, RA, RB, LW, UP, GS, phi, rz, M, rhsb, idx, clamp):
    """φ of the switch model (module docstring)."""
    U = R.shape[0]
    nz = A.shape[0]
    eta = GS[GS_ETA]
    _rows(R, z, rz)
    for u in range(U):
        clamp[u] = 0.0
    for _ in range(U + 1):
        k = 0
        for u in range(U):
            t = UP[u, UP_TYPE]
            x = rz[u]
            if t == OFF:
                phi[u] = 0.0
            elif t == FIL and abs(x) <= eta and clamp[u] == 0.0:
                phi[u] = 0.0
                idx[k] = u
                k += 1
            elif t == FIL and abs(x) <= eta:
                phi[u] = UP[u, UP_HI] if clamp[u] > 0.0 else UP[u, UP_LO]
            elif x > 0.0:
                phi[u] = _free_value(u, POS, x, LW, UP)
            elif x < 0.0:
                phi[u] = _free_value(u, NEG, x, LW, UP)
            else:
                acc = 0.0
                for i in range(nz):
                    acc += Hr[u, i] * z[i]
                phi[u] = UP[u, UP_SCALE] * min(max(acc, UP[u, UP_CLO]), UP[u, UP_CHI])
        if k == 0:
            return
        for a in range(k):
            ua = idx[a]
            acc = UP[ua, UP_KAPPA] * rz[ua]
            for i in range(nz):
                acc += RA[ua, i] * z[i]
            for u in range(U):
                acc -= RB[ua, u] * phi[u]
            rhsb[a] = acc
            for b in range(k):
                M[a, b] = RB[ua, idx[b]]
        if not _solve(M, rhsb, k):
            return
        worst = -1
        wv = 0.0
        for a in range(k):
            ua = idx[a]
            f = rhsb[a]
            phi[ua] = f
            over = max(f - UP[ua, UP_HI], UP[ua, UP_LO] - f)
            if over > wv:
                wv = over
                worst = a
        if worst < 0:
            return
        ua = idx[worst]
        clamp[ua] = 1.0 if phi[ua] > UP[ua, UP_HI] else -1.0


@njit(**_JIT)
def _arctan_values(z, R, Hr, LW, UP, GS, phi, rz):
    """φ of the arctan method (module docstring)."""
    U = R.shape[0]
    nz = R.shape[1]
    eps = GS[GS_EPS]
    _rows(R, z, rz)
    for u in range(U):
        t = UP[u, UP_TYPE]
        x = rz[u]
        if t == OFF:
            phi[u] = 0.0
        elif t == FIL:
            G = _free_value(u, POS, x, LW, UP) if x >= 0.0 else -_free_value(u, NEG, x, LW, UP)
            phi[u] = G * (2.0 / np.pi) * np.arctan(eps * x)
        elif x > 0.0:
            phi[u] = _free_value(u, POS, x, LW, UP)
        elif x < 0.0:
            phi[u] = _free_value(u, NEG, x, LW, UP)
        else:
            acc = 0.0
            for i in range(nz):
                acc += Hr[u, i] * z[i]
            phi[u] = UP[u, UP_SCALE] * min(max(acc, UP[u, UP_CLO]), UP[u, UP_CHI])


@njit(**_JIT)
def rhs(y, modes, sens, A, R, Bc, Hr, RA, RB, LW, UP, GS, out, W):
    """out = f(y) in the mode assignment; with sens also Φ' = Df·Φ (row-major in y[nz:]).
    W: workspace (U + 4 + nz, max(U, nz))."""
    nz = A.shape[0]
    U = R.shape[0]
    idx = np.empty(U, dtype=np.int64)
    if GS[GS_METHOD] == METHOD_SWITCH:
        _switch_values(y, A, R, Bc, Hr, RA, RB, LW, UP, GS, W[0], W[1], W[4:4 + U], W[2], idx,
                       W[3])
    elif GS[GS_METHOD] == METHOD_ARCTAN:
        _arctan_values(y, R, Hr, LW, UP, GS, W[0], W[1])
    else:
        _no_limits(W, U)
        _values_w(y, modes, A, R, Bc, Hr, RA, RB, LW, UP, W)
    field_from(y, W[0], A, Bc, out)
    if sens:
        G = np.empty((U, nz))
        grads(y, modes, W[1], A, R, Bc, Hr, RA, RB, LW, UP, G, W[4:4 + U], idx)
        J = np.empty((nz, nz))
        for i in range(nz):
            for j in range(nz):
                acc = A[i, j]
                for u in range(U):
                    acc -= Bc[u, i] * G[u, j]
                J[i, j] = acc
        for i in range(nz):
            for j in range(nz):
                acc = 0.0
                for k in range(nz):
                    acc += J[i, k] * y[nz + k * nz + j]
                out[nz + i * nz + j] = acc



# =============================================================================================
# the packed data array P and the hot path on it
# =============================================================================================
# pack (the plain-NumPy writer of P, no numba) lives in _unit_pack


@njit(**_JIT)
def unpack(P):
    """Views (A, R, Bc, Hr, RA, RB, LW, UP, GS) of the packed array (LW as (2U, 6) rows)."""
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    return (P[:nz, :nz], P[nz:nz + U, :nz], P[nz + U:nz + 2 * U, :nz],
            P[nz + 2 * U:nz + 3 * U, :nz], P[nz + 3 * U:nz + 4 * U, :nz],
            P[nz + 4 * U:nz + 5 * U, :U], P[nz + 5 * U:nz + 7 * U, :6],
            P[nz + 7 * U:nz + 8 * U, :NUP], P[-1, :NGS])


@njit(**_JIT)
def _values_p(z, modes, P, W, idx):
    """:func:`values` without limits on the packed array: φ into W[0, :U], r·z into W[1, :U]
    (the same arithmetic in the same order; the joint solve in W[4:4+U] and W[2])."""
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    oR, oH, oRA, oRB, oL, oU = nz, nz + 2 * U, nz + 3 * U, nz + 4 * U, nz + 5 * U, nz + 7 * U
    for u in range(U):
        acc = 0.0
        for i in range(nz):
            acc += P[oR + u, i] * z[i]
        W[1, u] = acc
    k = 0
    for u in range(U):
        t = P[oU + u, UP_TYPE]
        m = modes[u]
        if t == OFF:
            W[0, u] = 0.0
        elif m == HELD:
            if t == CLIP:
                acc = 0.0
                for i in range(nz):
                    acc += P[oH + u, i] * z[i]
                acc = min(max(acc, P[oU + u, UP_CLO]), P[oU + u, UP_CHI])
                W[0, u] = P[oU + u, UP_SCALE] * acc
            else:
                W[0, u] = 0.0
                idx[k] = u
                k += 1
        else:
            sg = P[oU + u, UP_SCALE]
            x = W[1, u]
            if m == POS:
                W[0, u] = sg * K._gP(P, oL + 2 * u, x)
            else:
                W[0, u] = -sg * K._gP(P, oL + 2 * u + 1, -x)
    if k == 0:
        return True
    return _held_solve(z, P[oRA:oRA + U, :nz], P[oRB:oRB + U, :U], W[0], idx, k, W[4:4 + U], W[2])


@njit(**_JIT)
def rhs_p(y, modes, sens, P, out, W, idx):
    """:func:`rhs` on the packed array; the exact method without sensitivities (the hot path)
    indexes P directly, the others run :func:`rhs` on the views."""
    if sens or P[-1, GS_METHOD] != METHOD_EXACT:
        A, R, Bc, Hr, RA, RB, LW, UP, GS = unpack(P)
        rhs(y, modes, sens, A, R, Bc, Hr, RA, RB, LW, UP, GS, out, W)
        return
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    oB = nz + U
    _values_p(y, modes, P, W, idx)
    for i in range(nz):
        acc = 0.0
        for j in range(nz):
            acc += P[i, j] * y[j]
        for u in range(U):
            acc -= P[oB + u, i] * W[0, u]
        out[i] = acc


@njit(**_JIT)
def guards_p(z, modes, P, out, W, idx):
    """Switching functions (two per unit, module docstring) on the packed array; inactive ones
    are −1."""
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    oR, oU = nz, nz + 7 * U
    held = False
    for u in range(U):
        if modes[u] == HELD and P[oU + u, UP_TYPE] == FIL:
            held = True
    if held:       # the held forces are needed
        _values_p(z, modes, P, W, idx)
    else:          # only the linear guards r·z
        for u in range(U):
            acc = 0.0
            for i in range(nz):
                acc += P[oR + u, i] * z[i]
            W[1, u] = acc
    vtol = P[-1, GS_VTOL]
    for u in range(U):
        out[2 * u] = -1.0
        out[2 * u + 1] = -1.0
        t = P[oU + u, UP_TYPE]
        if t == OFF:
            continue
        m = modes[u]
        rz = W[1, u]
        if m == POS:
            out[2 * u] = -rz - vtol
        elif m == NEG:
            out[2 * u] = rz - vtol
        elif t == CLIP:
            out[2 * u] = rz - P[oU + u, UP_WTOL]
            out[2 * u + 1] = -rz - P[oU + u, UP_WTOL]
        else:
            # leaving a held value: the margins of the one hold rule, as the one-contact guards
            up, down = K.hold_margins(W[0, u], P[oU + u, UP_LO], P[oU + u, UP_HI],
                                      P[oU + u, UP_TOLR])
            out[2 * u] = up
            out[2 * u + 1] = down


@njit(**_JIT)
def classify_p(z, P, out, W):
    """:func:`classify` on the packed array (the initial unit modes into ``out``)."""
    A, R, Bc, Hr, RA, RB, LW, UP, GS = unpack(P)
    classify(z, A, R, Bc, Hr, RA, RB, LW, UP, GS, out, W)


@njit(**_JIT)
def values_p(z, modes, P, phi):
    """Unit values φ at z in ``modes`` (no limits) on the packed array, into ``phi``."""
    U = int(P[-1, NGS + 1])
    nz = int(P[-1, NGS])
    W = np.zeros((U + 4, max(U, nz, 1)))
    _values_p(z, modes, P, W, np.empty(U, dtype=np.int64))
    for u in range(U):
        phi[u] = W[0, u]


@njit(**_JIT)
def code_p(modes, P, p):
    """:func:`code_of` on the packed array."""
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    return code_of(modes, P[nz + 7 * U:nz + 8 * U, :NUP], p)


# =============================================================================================
# guards, mode decisions
# =============================================================================================
@njit(**_JIT)
def project(z, modes, R, Bc, RB):
    """z ← z − B_S (R_S B_S)⁻¹ R_S z: onto the surfaces of the held FIL units (UP checked by the
    caller through ``modes``: pass HELD only for FIL units)."""
    U = R.shape[0]
    nz = R.shape[1]
    idx = np.empty(U, dtype=np.int64)
    k = 0
    for u in range(U):
        if modes[u] == HELD:
            idx[k] = u
            k += 1
    if k == 0:
        return
    M = np.empty((k, k))
    b = np.empty(k)
    for a in range(k):
        acc = 0.0
        for i in range(nz):
            acc += R[idx[a], i] * z[i]
        b[a] = acc
        for c in range(k):
            M[a, c] = RB[idx[a], idx[c]]
    if not _solve(M, b, k):
        return
    for a in range(k):
        for i in range(nz):
            z[i] -= Bc[idx[a], i] * b[a]


@njit(**_JIT)
def _fil_held(modes, UP, out):
    """out[u] = HELD for held FIL units, −1 otherwise (input of :func:`project`)."""
    for u in range(modes.shape[0]):
        out[u] = HELD if (modes[u] == HELD and UP[u, UP_TYPE] == FIL) else -1


@njit(**_JIT)
def _consistent(z, trial, A, R, Bc, Hr, RA, RB, LW, UP, kset, k, W):
    """Is the assignment ``trial`` consistent for the units kset[:k] on their surfaces?  A held
    unit by the one hold rule :func:`~._kernels.may_hold` (the band tolR of the exit guards), a
    free unit by the sign of ṙ·z at its one-sided limit."""
    U = R.shape[0]
    nz = A.shape[0]
    _no_limits(W, U)
    for a in range(k):
        W[3, kset[a]] = 1.0
    if not _values_w(z, trial, A, R, Bc, Hr, RA, RB, LW, UP, W):
        return False
    phi = W[0]
    for a in range(k):
        u = kset[a]
        m = trial[u]
        if m == HELD:
            if not K.may_hold(phi[u], UP[u, UP_LO], UP[u, UP_HI], UP[u, UP_TOLR], RB[u, u]):
                return False
        else:
            acc = 0.0
            for i in range(nz):
                acc += RA[u, i] * z[i]
            for v in range(U):
                acc -= RB[u, v] * phi[v]
            if m == POS and not acc > 0.0:
                return False
            if m == NEG and not acc < 0.0:
                return False
    return True


@njit(**_JIT)
def decide(z, modes, kset, k, forbid, A, R, Bc, Hr, RA, RB, LW, UP, out, W):
    """Next modes (into ``out``) of the units kset[:k] on their surfaces: the first consistent of
    the 3ᵏ combinations, more held units first (module docstring); ``forbid`` (or −1) may not be
    held.  Returns True if a consistent combination was found, else applies the fallback.  The
    arrivals (:func:`handle`) and the classification of a start (:func:`classify`) decide by it
    alike."""
    U = R.shape[0]
    for u in range(U):
        out[u] = modes[u]
    ncomb = 1
    for _ in range(k):
        ncomb *= 3
    for nheld in range(k, -1, -1):
        for code in range(ncomb):
            c = code
            cnt = 0
            bad = False
            for a in range(k):
                dgt = c % 3
                c //= 3
                if dgt != HELD and modes[kset[a]] == NEG:
                    dgt = 3 - dgt   # the arrival side first (a repulsive surface: stay on it)
                out[kset[a]] = dgt
                if dgt == HELD:
                    cnt += 1
                    if kset[a] == forbid:
                        bad = True
            if bad or cnt != nheld:
                continue
            if _consistent(z, out, A, R, Bc, Hr, RA, RB, LW, UP, kset, k, W):
                return True
    # fallback: all of K held; each unit outside its interval slips towards the violated bound
    for a in range(k):
        out[kset[a]] = HELD
    _no_limits(W, U)
    _values_w(z, out, A, R, Bc, Hr, RA, RB, LW, UP, W)
    phi = W[0]
    for a in range(k):
        u = kset[a]
        up, down = K.hold_margins(phi[u], UP[u, UP_LO], UP[u, UP_HI], UP[u, UP_TOLR])
        if up > 0.0:
            out[u] = POS
        elif down > 0.0:
            out[u] = NEG
        elif u == forbid:
            out[u] = POS if phi[u] >= 0.5 * (UP[u, UP_HI] + UP[u, UP_LO]) else NEG
    return False


@njit(**_JIT)
def code_of(modes, UP, p):
    """Mode code Σᵢ (10·fmᵢ + cmᵢ)·100ⁱ over the contacts (cm as in the 1-contact kernel: 0 none,
    1 w > 0, 2 w < 0, 3 held on w = 0); for p = 1 the 1-contact code 10·fm + cm."""
    U = modes.shape[0]
    code = 0
    base = 1
    for i in range(p):
        fm = modes[i]
        if UP[i, UP_TYPE] == OFF:
            fm = 1
        cm = 0
        j = p + i
        if j < U and UP[j, UP_TYPE] != OFF:
            cm = 3 if modes[j] == HELD else modes[j]
        code += (10 * fm + cm) * base
        base *= 100
    return code


@njit(**_JIT)
def classify(z, A, R, Bc, Hr, RA, RB, LW, UP, GS, out, W):
    """Modes of an initial state (into ``out``), by the rules of an arrival (:func:`handle`): a
    start takes the mode the event loop would hold it in, so no event happens at t = 0.

    * A unit off its surface by more than the guard offset vtol (|r·z| > vtol) is free on its
      side.
    * The FIL units on their surfaces (|r·z| ≤ vtol: the free guards fire only past vtol, so the
      event loop cannot tell such a state from one on the surface; a start projected onto a
      surface lies there to round-off) are decided together by :func:`decide`, the enumeration of
      an arrival: held when :func:`~._kernels.may_hold` allows it (the band tolR of the exit
      guards), else free, the side r·z lies on first where both sides are consistent (the
      arrival side).
    * A CLIP unit on its surface is held when the state rests there
      (:func:`~._kernels.rests_on_surface`, the arrival rule of a compensation whose value does
      not enter ṙ·z), else free on the side ṙ·z points to.

    Two rounds, as the 1-contact ``_kernels.initial_modes_p`` (which decides a start by the same
    rules): the held forces depend on the compensation's side and the compensation's rate on the
    contacts' modes."""
    U = R.shape[0]
    nz = A.shape[0]
    vtol = GS[GS_VTOL]
    kset = np.empty(U, dtype=np.int64)
    k = 0
    cur = np.empty(U, dtype=np.int64)
    side = np.empty(U, dtype=np.int64)   # the side r·z lies on (HELD: exactly on the surface)
    on = np.zeros(U, dtype=np.bool_)     # within vtol of the surface
    for u in range(U):
        acc = 0.0
        for i in range(nz):
            acc += R[u, i] * z[i]
        t = UP[u, UP_TYPE]
        if t == OFF:
            side[u] = POS
        elif acc > 0.0:
            side[u] = POS
        elif acc < 0.0:
            side[u] = NEG
        else:
            side[u] = HELD
        cur[u] = side[u]
        if t != OFF and abs(acc) <= vtol:
            on[u] = True
            cur[u] = HELD
            if t == FIL:
                kset[k] = u
                k += 1
    tmp = np.empty(nz)
    trial = np.empty(U, dtype=np.int64)
    for _ in range(2):
        if k > 0:
            # the units of K enter the enumeration with the side they lie on (the arrival side)
            for u in range(U):
                trial[u] = cur[u]
            for a in range(k):
                trial[kset[a]] = side[kset[a]]
            decide(z, trial, kset, k, -1, A, R, Bc, Hr, RA, RB, LW, UP, out, W)
            for u in range(U):
                cur[u] = out[u]
        for u in range(U):
            if UP[u, UP_TYPE] == CLIP and on[u]:
                cur[u] = HELD
                rhs(z, cur, False, A, R, Bc, Hr, RA, RB, LW, UP, GS, tmp, W)
                acc = 0.0
                for i in range(nz):
                    acc += R[u, i] * tmp[i]
                if not K.rests_on_surface(acc, UP[u, UP_WTOL], GS[GS_WREST]):
                    if acc > 0.0:
                        cur[u] = POS
                    elif acc < 0.0:
                        cur[u] = NEG
    for u in range(U):
        out[u] = cur[u]


# =============================================================================================
# integration
# =============================================================================================
@njit(**_JIT)
def _guard_at(j, rc, th, modes, P, zt, gb, W, idx):
    nz = int(P[-1, NGS])
    K.dense_eval(rc, th, nz, zt)
    guards_p(zt, modes, P, gb, W, idx)
    return gb[j]


@njit(**_JIT)
def _guard_dense(th, a):
    """Guard j of ``modes`` on the dense output rc at θ: a = (j, (rc, modes, P, zt, gb, W, idx))."""
    b = a[1]
    return _guard_at(a[0], b[0], th, b[1], b[2], b[3], b[4], b[5], b[6])


@njit(**_JIT)
def _saltation(y, nrm, m0, m1, A, R, Bc, Hr, RA, RB, LW, UP, GS, W):
    """Φ ← (I + (f⁺ − f⁻)nᵀ/(nᵀf⁻))·Φ at the event point (Leine et al. 1998; SPEC §5)."""
    nz = A.shape[0]
    fa = np.empty(nz)
    fb = np.empty(nz)
    rhs(y[:nz], m0, False, A, R, Bc, Hr, RA, RB, LW, UP, GS, fa, W)
    rhs(y[:nz], m1, False, A, R, Bc, Hr, RA, RB, LW, UP, GS, fb, W)
    K.saltation_update(y, nrm, fa, fb)


# event kinds: the names of the 1-contact kernel (K.EVENT_NAMES)
@njit(**_JIT)
def _kind(u, m0, m1, UP):
    comp = UP[u, UP_KIND] == 1.0
    if m1 == HELD:
        if comp:
            return K.EV_COMP_SLIDE
        return K.EV_SLIP_TO_STICK
    if m0 == HELD:
        if comp:
            return K.EV_COMP_RELEASE
        return K.EV_STICK_TO_SLIP
    if comp:
        return K.EV_COMP_CROSSING
    return K.EV_CROSSING


@njit(**_JIT)
def handle(gid, t, y, modes, sens, A, R, Bc, Hr, RA, RB, LW, UP, GS, E_t, E_kind, E_z, E_from,
           E_to, E_unit, n_ev, W):
    """Apply the transition rule of guard ``gid`` at (t, y); updates ``modes``; returns n_ev."""
    nz = A.shape[0]
    U = R.shape[0]
    p = int(GS[GS_P])
    u = gid // 2
    m0 = modes.copy()
    t_u = UP[u, UP_TYPE]
    nrm = np.zeros(nz)
    new = modes.copy()
    held = np.empty(U, dtype=np.int64)
    if modes[u] != HELD and t_u == CLIP:
        # F̂ does not enter ẇ: the field is continuous across w = 0, a transversal crossing —
        # unless the state rests on w = 0 to the integration accuracy (|ẇ| ≤ wtol·‖A‖∞: w
        # would take longer than the loop's fastest time scale to leave the band |w| ≤ wtol);
        # then the input is held at clip(h·z) [6.11] (module docstring, "rest on w = 0")
        for i in range(nz):
            nrm[i] = R[u, i]
        zdot = np.empty(nz)
        rhs(y[:nz], modes, False, A, R, Bc, Hr, RA, RB, LW, UP, GS, zdot, W)
        wdot = 0.0
        for i in range(nz):
            wdot += R[u, i] * zdot[i]
        if K.rests_on_surface(wdot, UP[u, UP_WTOL], GS[GS_WREST]):
            new[u] = HELD
        else:
            new[u] = NEG if modes[u] == POS else POS
    elif modes[u] == HELD and t_u == CLIP:
        for i in range(nz):
            nrm[i] = R[u, i]
        new[u] = POS if gid % 2 == 0 else NEG
    else:
        forbid = -1
        if modes[u] != HELD:
            # arrival on r·z = 0: project onto it together with the held surfaces
            _fil_held(modes, UP, held)
            held[u] = HELD
            project(y, held, R, Bc, RB)
            for i in range(nz):
                nrm[i] = R[u, i]
        else:
            G = np.empty((U, nz))
            _no_limits(W, U)
            _values_w(y, modes, A, R, Bc, Hr, RA, RB, LW, UP, W)
            grads(y, modes, W[1], A, R, Bc, Hr, RA, RB, LW, UP, G, W[4:4 + U],
                  np.empty(U, dtype=np.int64))
            for i in range(nz):
                nrm[i] = G[u, i]
            forbid = u
        kset = np.empty(U, dtype=np.int64)
        k = 0
        for v in range(U):
            if UP[v, UP_TYPE] == FIL and (modes[v] == HELD or v == u):
                kset[k] = v
                k += 1
        out = np.empty(U, dtype=np.int64)
        decide(y, modes, kset, k, forbid, A, R, Bc, Hr, RA, RB, LW, UP, out, W)
        for v in range(U):
            new[v] = out[v]
    # a CLIP unit that changed makes the held forces jump: re-decide the held FIL units
    if t_u == CLIP and new[u] != modes[u]:
        kset = np.empty(U, dtype=np.int64)
        k = 0
        for v in range(U):
            if UP[v, UP_TYPE] == FIL and new[v] == HELD:
                kset[k] = v
                k += 1
        if k > 0:
            out = np.empty(U, dtype=np.int64)
            decide(y, new, kset, k, -1, A, R, Bc, Hr, RA, RB, LW, UP, out, W)
            for v in range(U):
                new[v] = out[v]
    changed = False
    for v in range(U):
        if new[v] != m0[v]:
            changed = True
    if not changed:
        return n_ev
    # the trigger first, then the other units that changed with it; every event records the
    # code before and after its own unit's change (the 1-contact records: a compensation
    # crossing while stuck, then the stick_to_slip it causes)
    cur = m0.copy()
    order = np.empty(U, dtype=np.int64)
    order[0] = u
    q = 1
    for v in range(U):
        if v != u:
            order[q] = v
            q += 1
    for a in range(U):
        v = order[a]
        if new[v] != m0[v] and n_ev < E_t.shape[0]:
            c0 = code_of(cur, UP, p)
            cur[v] = new[v]
            c1 = code_of(cur, UP, p)
            E_t[n_ev] = t
            E_kind[n_ev] = _kind(v, m0[v], new[v], UP)
            for i in range(nz):
                E_z[n_ev, i] = y[i]
            E_from[n_ev] = c0
            E_to[n_ev] = c1
            E_unit[n_ev] = v
            n_ev += 1
    if sens:
        _saltation(y, nrm, m0, new, A, R, Bc, Hr, RA, RB, LW, UP, GS, W)
    for v in range(U):
        modes[v] = new[v]
    return n_ev


@njit(**_JIT)
def locate_units(rc, modes, P, zt, gv, gb, W, idx):
    """(guard, θ) of the earliest event of the step on its dense output rc, or (−1, 0): the rule
    of :func:`~._kernels.detect` with the sampling of the unit guards written out (it runs at
    every step, and passing the seven work arrays through a function argument four times per
    step costs reference counting on each), the fired guards located by
    :func:`~._kernels.illinois`."""
    nz = int(P[-1, NGS])
    th_prev = 0.0
    for q in range(1, 5):
        th = 0.25 * q
        K.dense_eval(rc, th, nz, zt)
        guards_p(zt, modes, P, gv, W, idx)
        if K.first_hit(gv) >= 0:
            best = 2.0
            gid = -1
            for j in range(gv.shape[0]):
                if gv[j] > 0.0:
                    thj = K.illinois(_guard_dense, (j, (rc, modes, P, zt, gb, W, idx)), th_prev, th)
                    if thj < best:
                        best, gid = thj, j
            return gid, best
        th_prev = th
    return -1, 0.0


# =============================================================================================
# the unit encoding's pieces of the event loop (``_event_loop.run_chunk`` with an E_unit array)
# =============================================================================================
@njit(**_JIT)
def handle_p(gid, t, y, modes, sens, P, E_t, E_kind, E_z, E_from, E_to, E_unit, n_ev, W):
    """:func:`handle` on the packed array."""
    A, R, Bc, Hr, RA, RB, LW, UP, GS = unpack(P)
    return handle(gid, t, y, modes, sens, A, R, Bc, Hr, RA, RB, LW, UP, GS, E_t, E_kind, E_z,
                  E_from, E_to, E_unit, n_ev, W)


@njit(**_JIT)
def held_views(P):
    """(UP, R, Bc, RB, p): the views of the packed array the event loop reads at every step (the
    mode code, :func:`code_of`, and the projection onto the held surfaces, :func:`project`)."""
    nz = int(P[-1, NGS])
    U = int(P[-1, NGS + 1])
    return (P[nz + 7 * U:nz + 8 * U, :NUP], P[nz:nz + U, :nz], P[nz + U:nz + 2 * U, :nz],
            P[nz + 4 * U:nz + 5 * U, :U], int(P[-1, GS_P]))


@njit(**_JIT)
def zeno_hold_p(u, y, modes, P, W, held):
    """The Zeno resolution of unit u after an accumulation of its events (module docstring):
    hold it — a FIL unit when its equivalent force on the projected state may be held
    (:func:`~._kernels.may_hold`: the band tolR of its exit guards, so the hold is not released
    at once), and so may the values of the FIL units held with it (the joint solve changes
    them); y is then projected — a CLIP unit when |r·z| ≤ wtolᵤ (the band of its guards).  Returns True and the
    new modes in ``modes`` when resolved; else leaves y and modes as they are."""
    A, R, Bc, Hr, RA, RB, LW, UP, GS = unpack(P)
    nz = A.shape[0]
    U = R.shape[0]
    trial = modes.copy()
    trial[u] = HELD
    if UP[u, UP_TYPE] == FIL:
        _fil_held(trial, UP, held)
        ytry = y[:nz].copy()
        project(ytry, held, R, Bc, RB)
        _no_limits(W, U)
        ok = _values_w(ytry, trial, A, R, Bc, Hr, RA, RB, LW, UP, W)
        ok = ok and W[0, u] == W[0, u]
        # every held FIL unit (u and those held with it, whose values the joint solve changes)
        # passes the hold rule, so no exit guard releases one at the resolved state
        for v in range(U):
            if ok and held[v] == HELD:
                ok = K.may_hold(W[0, v], UP[v, UP_LO], UP[v, UP_HI], UP[v, UP_TOLR], RB[v, v])
        if not ok:
            return False
        for i in range(nz):
            y[i] = ytry[i]
    else:
        acc = 0.0
        for i in range(nz):
            acc += R[u, i] * y[i]
        if not abs(acc) <= UP[u, UP_WTOL]:
            return False
    for v in range(U):
        modes[v] = trial[v]
    return True


@njit(**_JIT)
def n_units(P):
    """The number of units U of the packed array."""
    return int(P[-1, NGS + 1])


@njit(**_JIT)
def is_exact(P):
    """True when the packed array is set up for the exact method."""
    return P[-1, GS_METHOD] == METHOD_EXACT
