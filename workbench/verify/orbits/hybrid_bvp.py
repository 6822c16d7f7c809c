"""Periodic orbits of the Filippov closed loop as a multi-segment (hybrid) boundary-value problem.

SPEC §5 ("Shooting", "Bifurcations of periodic orbits"); the formulation is the one of COCO's
``hspo`` toolbox (Dankowicz & Schilder, *Recipes for Continuation*, ch. 4): a periodic orbit found
by shooting (:mod:`workbench.verify.orbits.shooting`) fixes a *mode sequence* — the modes it visits and
the switching surface that ends each visit (the events of its :class:`Trajectory`).  Segment k
runs in mode m_k from its initial state x_k for its duration T_k; the unknowns are all (x_k, T_k)
and the equations are

    x_{k+1} − φ_k(x_k, T_k) = 0            continuity (the last one: R·x_0 − φ(x, T) = 0)
    h_k(φ_k(x_k, T_k)) = 0                  the event condition ending segment k

with R = I over a full period, or R = −I over half a period for a symmetric orbit of an odd
loop (the half-period condition of orbits.py).  The guards h are the simulator's switching
functions (``_kernels.guards_s``) without their round-off offsets: c·z (v = 0: slip→stick or a
crossing), g·z (w = 0: compensation crossing) and F_eq(z) − hi, lo − F_eq(z) (stick→slip); a
stick segment flows with the stick reduction (the projected field that keeps v = 0, F = F_eq,
[2.10] and ``_kernels.forces_s``).  The phase is fixed by the event conditions (every segment
starts on a switching surface), so the system is square: m·(n + 1) equations for m·(n + 1)
unknowns, regular iff 1 is a simple multiplier of the orbit.

Within a segment φ_k is the classical fixed-step RK4 scheme with N_k steps of size T_k/N_k
(N_k fixed when the problem is built, from T_k and the stiffness of the loop matrix), written in
CasADi: the residual, its exact sparse Jacobian (by CasADi's AD, in the states and durations
and in the loop data D — the numbers of A, b, c, d, g, h and the friction rows), the monodromy
matrix and the fold-extended system are CasADi Functions evaluated once per Newton step.

The monodromy of the BVP is Π_k S_k·∂φ_k/∂x_k with the saltation matrix
S = I + (f⁺ − f⁻)∇hᵀ/(∇h·f⁻) of each segment end (Leine et al. 1998); over half a period the
full monodromy is its square (Φ_T = Φ_τ² for odd loops, orbits.py).

Hand-written here (no library does it): the extraction of the mode sequence from a trajectory,
the symbolic (CasADi) twin of the friction branch formula of ``_kernels._gs`` — tested against
it in tests/verify/orbits/test_hybrid_bvp.py — and a damped Newton on scipy's sparse LU.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from workbench.io import complex_pairs
from workbench.verify.simulation.aot import kernels as _kernels
from workbench.verify.simulation.loop import ClosedLoop, mode_name
from workbench.errors import HybridBVPError

K = _kernels()   # the one-contact field, compiled ahead of time when built (aot.kernels)

__all__ = ["HybridBVPError", "Segment", "ModeSequence", "LoopStructure", "loop_data", "HybridBVP",
           "HybridOrbit", "mode_sequence", "hybrid_orbit", "mirror_mode"]


# --------------------------------------------------------------------------------------------
# modes, guards, sequences
# --------------------------------------------------------------------------------------------

_MIRROR_FM = {K.STICK: K.STICK, K.SLIP_POS: K.SLIP_NEG, K.SLIP_NEG: K.SLIP_POS}
_MIRROR_CM = {K.COMP_NONE: K.COMP_NONE, K.COMP_POS: K.COMP_NEG, K.COMP_NEG: K.COMP_POS}
_MIRROR_GUARD = {"v": "v", "w": "w", "f_hi": "f_lo", "f_lo": "f_hi"}
GUARDS = ("v", "w", "f_hi", "f_lo")


def mirror_mode(code: int) -> int:
    """The mode of the mirror image −z (slip⁺ ↔ slip⁻, comp⁺ ↔ comp⁻)."""
    fm, cm = divmod(int(code), 10)
    return 10 * _MIRROR_FM[fm] + _MIRROR_CM[cm]


@dataclass(frozen=True)
class Segment:
    """One visit of a mode: ``mode`` (code 10·fm + cm), the ``guard`` whose zero ends it
    ('v': c·z, 'w': g·z, 'f_hi': F_eq − hi, 'f_lo': lo − F_eq) and the mode after the event."""

    mode: int
    guard: str
    next_mode: int

    def mirrored(self) -> "Segment":
        return Segment(mirror_mode(self.mode), _MIRROR_GUARD[self.guard], mirror_mode(self.next_mode))


@dataclass(frozen=True)
class ModeSequence:
    """The segments of one period (``half=False``) or of half a period of a symmetric orbit of an
    odd loop (``half=True``: the second half is the mirror image)."""

    segments: tuple[Segment, ...]
    half: bool = False

    @property
    def m(self) -> int:
        return len(self.segments)

    def names(self) -> list[str]:
        return [f"{mode_name(s.mode)} →[{s.guard}]" for s in self.segments]

    def full(self) -> tuple[Segment, ...]:
        """The segments of the whole period."""
        if not self.half:
            return self.segments
        return self.segments + tuple(s.mirrored() for s in self.segments)

    def stick_phases(self) -> int:
        return sum(1 for s in self.full() if s.mode // 10 == K.STICK)

    def to_dict(self) -> dict[str, Any]:
        return {"half_period": self.half,
                "segments": [{"mode": mode_name(s.mode), "code": s.mode, "ends_on": s.guard,
                              "next": mode_name(s.next_mode)} for s in self.segments]}


_SUPPORTED_FM = (K.STICK, K.SLIP_POS, K.SLIP_NEG)
_SUPPORTED_CM = (K.COMP_NONE, K.COMP_POS, K.COMP_NEG)


def _guard_of(kind: str, to_mode: int) -> str:
    if kind in ("slip_to_stick", "crossing"):
        return "v"
    if kind == "comp_crossing":
        return "w"
    if kind == "stick_to_slip":
        return "f_hi" if to_mode // 10 == K.SLIP_POS else "f_lo"
    raise HybridBVPError(f"event kind {kind!r} is not supported by the hybrid BVP "
                         f"(supported: slip_to_stick, stick_to_slip, crossing, comp_crossing)")


# --------------------------------------------------------------------------------------------
# loop data: what is numbers (an input of the CasADi Functions) and what is structure
# --------------------------------------------------------------------------------------------

_LAW_COLS = (K.FC, K.FS, K.VS, K.FV)


@dataclass(frozen=True)
class LoopStructure:
    """The structural part of a :class:`ClosedLoop`, fixed when a BVP is built: dimension, the
    friction branch kinds and exponents, merged/compensated flags and whether g·d = 0."""

    nz: int
    fr_kind: tuple[float, float]
    fr_delta: tuple[float, float]
    cp_kind: tuple[float, float]
    cp_delta: tuple[float, float]
    merged: bool
    has_comp: bool
    gd_zero: bool

    @classmethod
    def of(cls, loop: ClosedLoop) -> "LoopStructure":
        fr, cp = loop.friction, loop.compensation
        sc = loop.kernel_data()[4]
        return cls(nz=loop.nz, fr_kind=(float(fr[0, K.KIND]), float(fr[1, K.KIND])),
                   fr_delta=(float(fr[0, K.DELTA]), float(fr[1, K.DELTA])),
                   cp_kind=(float(cp[0, K.KIND]), float(cp[1, K.KIND])),
                   cp_delta=(float(cp[0, K.DELTA]), float(cp[1, K.DELTA])),
                   merged=bool(loop.merged), has_comp=bool(loop.has_compensation),
                   gd_zero=bool(sc[K.SC_GD] == 0.0))

    @property
    def n_data(self) -> int:
        return self.nz * self.nz + 5 * self.nz + 16 + 3


def loop_data(loop: ClosedLoop) -> np.ndarray:
    """The numbers of a loop in the order the BVP Functions take them: A (row-major), b, c, d,
    g, h, friction rows (FC, FS, VS, FV)×2, compensation rows ×2, s, stick interval lo, hi."""
    A, V, fr, cp, sc = loop.kernel_data()
    parts = [A.ravel(), V[K.VB], V[K.VC], V[K.VD], V[K.VG], V[K.VH],
             fr[:, _LAW_COLS].ravel(), cp[:, _LAW_COLS].ravel(),
             [sc[K.SC_S], sc[K.SC_LO], sc[K.SC_HI]]]
    return np.concatenate([np.asarray(p, dtype=float).ravel() for p in parts])


def _branch_expr(ca, kind: float, delta: float, fc, fs, vs, fv, s):
    """CasADi twin of ``_kernels._gs``: g(s) of one branch (s ≥ 0 in the mode; s < 0 only by
    round-off at a segment end, where δ = 1, 2 continue analytically and the others by the
    tangent, as in the kernel)."""
    if kind == 0.0:
        return fc + fv * s
    if kind == 3.0:
        sp = ca.fmax(s, 0.0)
        return fs - fc * ca.sqrt(sp) + fv * s
    u = s / vs
    if delta == 2.0:
        ud = u * u
    elif delta == 1.0:
        ud = u
    else:
        ud = ca.fmax(u, 0.0) ** delta
    if kind == 1.0:
        return fc + (fs - fc) * ca.exp(-ud) + fv * s
    if kind == 2.0:
        return fc + (fs - fc) / (1.0 + ud) + fv * s
    raise HybridBVPError(f"friction kernel kind {kind} is not supported")


class _Data:
    """Named views of the symbolic data vector D."""

    def __init__(self, ca, D, st: LoopStructure):
        n = st.nz
        i = 0

        def take(k):
            nonlocal i
            out = D[i:i + k]
            i += k
            return out
        self.A = ca.reshape(take(n * n), n, n).T          # row-major → CasADi column-major
        self.b, self.c, self.d, self.g, self.h = (take(n) for _ in range(5))
        self.fr = [take(4), take(4)]
        self.cp = [take(4), take(4)]
        self.s, self.lo, self.hi = take(1), take(1), take(1)
        self.st = st
        self.ca = ca

    def branch(self, law: str, r: int, s):
        rows, kinds, deltas = ((self.fr, self.st.fr_kind, self.st.fr_delta) if law == "fr"
                               else (self.cp, self.st.cp_kind, self.st.cp_delta))
        q = rows[r]
        return _branch_expr(self.ca, kinds[r], deltas[r], q[0], q[1], q[2], q[3], s)


def _forces(ca, z, fm: int, cm: int, P: _Data):
    """(F, Fh) in mode (fm, cm), as ``_kernels.forces_s`` (supported modes only)."""
    if fm not in _SUPPORTED_FM or cm not in _SUPPORTED_CM:
        raise HybridBVPError(f"mode {mode_name(10 * fm + cm)} is not supported by the hybrid BVP")
    dot = ca.dot
    v, w = dot(P.c, z), dot(P.g, z)
    Fh = 0
    if cm in (K.COMP_POS, K.COMP_NEG) and P.st.has_comp:
        r, sg = (0, 1.0) if cm == K.COMP_POS else (1, -1.0)
        Fh = sg * P.s * P.branch("cp", r, sg * w)
    if fm in (K.SLIP_POS, K.SLIP_NEG):
        r, sg = (0, 1.0) if fm == K.SLIP_POS else (1, -1.0)
        F = P.branch("fr", r, sg * v)
        if P.st.merged:
            F = F - P.s * P.branch("cp", r, sg * v)
        return sg * F, Fh
    # stick: c·ż = 0 → F = (c·A z + c·d·Fh)/(c·b)
    cAz = dot(P.c, ca.mtimes(P.A, z))
    return (cAz + dot(P.c, P.d) * Fh) / dot(P.c, P.b), Fh


def _field(ca, z, mode: int, P: _Data):
    fm, cm = divmod(int(mode), 10)
    F, Fh = _forces(ca, z, fm, cm, P)
    return ca.mtimes(P.A, z) - P.b * F + P.d * Fh


def _guard(ca, z, seg: Segment, P: _Data):
    fm, cm = divmod(int(seg.mode), 10)
    if seg.guard == "v":
        return ca.dot(P.c, z)
    if seg.guard == "w":
        return ca.dot(P.g, z)
    F, _ = _forces(ca, z, K.STICK, cm, P)
    if seg.guard == "f_hi":
        return F - P.hi
    if seg.guard == "f_lo":
        return P.lo - F
    raise HybridBVPError(f"unknown guard {seg.guard!r}")


def _inside(ca, z, mode: int, P: _Data):
    """Functions that must stay ≥ 0 inside a segment of ``mode`` (the guards of the mode with the
    sign 'valid'); used to detect a change of the mode sequence."""
    fm, cm = divmod(int(mode), 10)
    out = []
    v, w = ca.dot(P.c, z), ca.dot(P.g, z)
    if fm == K.SLIP_POS:
        out.append(v)
    elif fm == K.SLIP_NEG:
        out.append(-v)
    else:
        F, _ = _forces(ca, z, K.STICK, cm, P)
        out += [P.hi - F, F - P.lo]
    if P.st.has_comp:
        if cm == K.COMP_POS:
            out.append(w)
        elif cm == K.COMP_NEG:
            out.append(-w)
    return ca.vertcat(*out)


# --------------------------------------------------------------------------------------------
# mode sequence of a shooting orbit
# --------------------------------------------------------------------------------------------

def mode_sequence(loop: ClosedLoop, point: np.ndarray, period: float, *, half: bool | None = None,
                  rtol: float = 1e-11, atol: float = 1e-13) -> tuple[ModeSequence, np.ndarray, np.ndarray]:
    """The mode sequence of the periodic orbit through ``point`` with ``period`` (simulated once
    with the exact simulator), and the initial guesses: states at the segment starts (just after
    each event) and durations.  ``half`` None: the half-period form when the loop is odd and the
    second half of the sequence mirrors the first."""
    from workbench.verify.simulation.simulator import simulate

    point = np.asarray(point, dtype=float)
    tr = simulate(loop, point, 1.0 * period, rtol=rtol, atol=atol)
    if tr.status != "completed":
        raise HybridBVPError(f"simulation of the orbit stopped with status {tr.status!r}")
    evs = [e for e in tr.events if e.t < period * (1 - 1e-12)]
    if not evs:
        raise HybridBVPError("the orbit has no switching events: not a hybrid orbit")
    groups: list[list] = []
    for e in evs:
        if groups and abs(e.t - groups[-1][0].t) <= 1e-10 * period:
            groups[-1].append(e)
        else:
            groups.append([e])
    # a point on a switching surface can start with the event it sits on (at t ≈ 0, rounding
    # decides); that event then also ends the period: the same group once more, one period later
    if len(groups) > 1 and groups[0][0].t + period - groups[-1][0].t <= 1e-10 * period and \
            [(e.kind, e.from_mode, e.to_mode) for e in groups[-1]] == \
            [(e.kind, e.from_mode, e.to_mode) for e in groups[0]]:
        groups.pop()
    # the state just after an event group and its mode
    starts, ts, segs_modes, guards = [], [], [], []
    for g in groups:
        first, last = g[0], g[-1]
        guards.append(_guard_of(first.kind, first.to_mode))
        starts.append(np.asarray(last.z, dtype=float))
        ts.append(first.t)
        segs_modes.append(int(last.to_mode))
    m = len(groups)
    segs = []
    for k in range(m):
        nxt = (k + 1) % m
        segs.append(Segment(segs_modes[k], guards[nxt], segs_modes[nxt]))
    # rotate so that segment k starts after event k: segs[k] runs from event k to event k+1
    for k in range(m):
        fr_mode = int(groups[(k + 1) % m][0].from_mode)
        if fr_mode != segs_modes[k]:
            raise HybridBVPError(f"inconsistent event record: segment {k} runs in "
                                 f"{mode_name(segs_modes[k])} but the next event leaves {mode_name(fr_mode)}")
    durs = np.array([ts[k + 1] - ts[k] for k in range(m - 1)] + [ts[0] + period - ts[m - 1]])
    xs = np.array(starts)
    odd = bool(np.allclose(loop.friction[0], loop.friction[1])
               and (not loop.has_compensation or np.allclose(loop.compensation[0], loop.compensation[1])))
    mirrors = (m % 2 == 0 and all(segs[k + m // 2] == segs[k].mirrored() for k in range(m // 2))
               and np.allclose(xs[m // 2:], -xs[:m // 2], atol=1e-5 * max(1.0, float(np.max(np.abs(xs))))))
    use_half = (odd and mirrors) if half is None else bool(half)
    if use_half:
        if not (odd and mirrors):
            raise HybridBVPError("half-period form requested but the orbit is not a symmetric orbit "
                                 "of an odd loop")
        return ModeSequence(tuple(segs[:m // 2]), True), xs[:m // 2], durs[:m // 2]
    return ModeSequence(tuple(segs), False), xs, durs


# --------------------------------------------------------------------------------------------
# the BVP
# --------------------------------------------------------------------------------------------

def _to_scipy(ca, M):
    import scipy.sparse as sps

    M = ca.DM(M)
    r, c = M.sparsity().get_triplet()
    return sps.csc_matrix((np.asarray(M.nonzeros(), dtype=float), (r, c)), shape=M.shape)


class HybridBVP:
    """The multi-segment BVP of one mode sequence of one loop structure.

    Unknowns X = [x_0, …, x_{m−1}, T_0, …, T_{m−1}] (segment start states, durations); loop data
    D = :func:`loop_data` of the loop (the parameters).  ``steps`` are the RK4 steps per segment.
    """

    def __init__(self, structure: LoopStructure, seq: ModeSequence, steps: Sequence[int]):
        import casadi as ca

        self.ca = ca
        self.structure = structure
        self.seq = seq
        self.steps = tuple(int(s) for s in steps)
        if len(self.steps) != seq.m:
            raise HybridBVPError("one step count per segment needed")
        n, m = structure.nz, seq.m
        self.n, self.m = n, m
        self.N = m * (n + 1)
        nd = structure.n_data
        Ds = ca.SX.sym("D", nd)
        zs = ca.SX.sym("z", n)
        hs = ca.SX.sym("h")
        Pd = _Data(ca, Ds, structure)
        steppers, fields, guards, grads, insides = {}, {}, {}, {}, {}
        for seg in seq.segments:
            if seg.mode not in steppers:
                f = ca.Function("f", [zs, Ds], [_field(ca, zs, seg.mode, Pd)])
                k1 = f(zs, Ds)
                k2 = f(zs + 0.5 * hs * k1, Ds)
                k3 = f(zs + 0.5 * hs * k2, Ds)
                k4 = f(zs + hs * k3, Ds)
                znew = zs + hs / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
                steppers[seg.mode] = ca.Function("rk4", [zs, ca.vertcat(hs, Ds)], [znew])
                fields[seg.mode] = f
                insides[seg.mode] = ca.Function("inside", [zs, Ds], [_inside(ca, zs, seg.mode, Pd)])
            for mode in (seg.next_mode,):
                if mode not in fields:
                    fields[mode] = ca.Function("f", [zs, Ds], [_field(ca, zs, mode, Pd)])
            key = (seg.mode, seg.guard)
            if key not in guards:
                he = _guard(ca, zs, seg, Pd)
                guards[key] = ca.Function("h", [zs, Ds], [he])
                grads[key] = ca.Function("dh", [zs, Ds], [ca.jacobian(he, zs)])
        X = ca.MX.sym("X", self.N)
        D = ca.MX.sym("D", nd)
        xs = [X[k * n:(k + 1) * n] for k in range(m)]
        Ts = [X[m * n + k] for k in range(m)]
        R = -1.0 if seq.half else 1.0
        eqs, ends, trajs = [], [], []
        M = ca.MX.eye(n)
        for k, seg in enumerate(seq.segments):
            Nk = self.steps[k]
            acc = steppers[seg.mode].mapaccum("acc", Nk)
            q = ca.repmat(ca.vertcat(Ts[k] / Nk, D), 1, Nk)
            Zk = acc(xs[k], q)
            ze = Zk[:, Nk - 1]
            ends.append(ze)
            trajs.append(ca.horzcat(xs[k], Zk))
            nxt = xs[k + 1] if k + 1 < m else R * xs[0]
            eqs.append(nxt - ze)
            eqs.append(guards[(seg.mode, seg.guard)](ze, D))
        G = ca.vertcat(*eqs)
        JX = ca.jacobian(G, X)
        JD = ca.jacobian(G, D)
        self._res = ca.Function("res", [X, D], [G, JX, JD])
        self._G = ca.Function("G", [X, D], [G])
        # fold-extended system: G = 0, G_X·w = 0
        w = ca.MX.sym("w", self.N)
        Jw = ca.jtimes(G, X, w)
        self._fold = ca.Function("fold", [X, w, D], [G, Jw, JX, ca.jacobian(Jw, X), JD,
                                                     ca.jacobian(Jw, D)])
        # monodromy with saltation matrices
        for k, seg in enumerate(self.seq.segments):
            ze = ends[k]
            Phi = ca.jacobian(ze, X)[:, k * n:(k + 1) * n]
            fminus = fields[seg.mode](ze, D)
            fplus = fields[seg.next_mode](ze, D)
            nrm = grads[(seg.mode, seg.guard)](ze, D)
            S = ca.MX.eye(n) + ca.mtimes(fplus - fminus, nrm) / ca.mtimes(nrm, fminus)
            M = ca.mtimes(ca.mtimes(S, Phi), M)
        # Φ over the segment chain maps x_0 to φ(x) = R x_0; the half map of orbits.py is R·Φ
        self._mono = ca.Function("mono", [X, D], [M])
        ins = []
        for k, seg in enumerate(self.seq.segments):
            Zk = trajs[k][:, 1:trajs[k].size2() - 1] if self.steps[k] > 1 else trajs[k][:, :0]
            if Zk.size2():
                ins.append(ca.vec(insides[seg.mode].map(Zk.size2())(Zk, ca.repmat(D, 1, Zk.size2()))))
        self._inside = ca.Function("inside", [X, D], [ca.vertcat(*ins) if ins else ca.MX.zeros(0)])
        self._traj = ca.Function("traj", [X, D], trajs)

    # -- packing ----------------------------------------------------------------------------
    def pack(self, xs: np.ndarray, durations: np.ndarray) -> np.ndarray:
        return np.concatenate([np.asarray(xs, float).ravel(), np.asarray(durations, float).ravel()])

    def states(self, X: np.ndarray) -> np.ndarray:
        return np.asarray(X[:self.m * self.n]).reshape(self.m, self.n)

    def durations(self, X: np.ndarray) -> np.ndarray:
        return np.asarray(X[self.m * self.n:])

    def period(self, X: np.ndarray) -> float:
        T = float(np.sum(self.durations(X)))
        return 2 * T if self.seq.half else T

    # -- evaluation ---------------------------------------------------------------------------
    def residual(self, X: np.ndarray, D: np.ndarray):
        """(G, ∂G/∂X as scipy CSC, ∂G/∂D dense)."""
        G, JX, JD = self._res(X, D)
        return np.asarray(G).ravel(), _to_scipy(self.ca, JX), np.asarray(self.ca.DM(JD))

    def fold_terms(self, X: np.ndarray, w: np.ndarray, D: np.ndarray):
        """(G, G_X w, G_X, (G_X w)_X, G_D, (G_X w)_D): everything the fold-extended system needs."""
        G, Jw, JX, JwX, JD, JwD = self._fold(X, w, D)
        return (np.asarray(G).ravel(), np.asarray(Jw).ravel(), _to_scipy(self.ca, JX),
                _to_scipy(self.ca, JwX), np.asarray(self.ca.DM(JD)), np.asarray(self.ca.DM(JwD)))

    def solve(self, X0: np.ndarray, D: np.ndarray, *, tol: float = 1e-11, max_iter: int = 25) -> np.ndarray:
        """Damped Newton on G(X, D) = 0 (sparse LU). Converged when max|G| < tol."""
        import scipy.sparse.linalg as spla

        X = np.asarray(X0, dtype=float).copy()
        G, J, _ = self.residual(X, D)
        res = float(np.max(np.abs(G)))
        for it in range(max_iter):
            if res < tol:
                return X
            try:
                dX = spla.spsolve(J, -G)
            except RuntimeError as exc:  # singular factor
                raise HybridBVPError(f"singular BVP Jacobian ({exc})") from exc
            if not np.all(np.isfinite(dX)):
                raise HybridBVPError("singular BVP Jacobian")
            lam = 1.0
            while lam > 1e-3:
                Xt = X + lam * dX
                if np.all(self.durations(Xt) > 0):
                    Gt, Jt, _ = self.residual(Xt, D)
                    rt = float(np.max(np.abs(Gt)))
                    if np.isfinite(rt) and (rt < (1 - 1e-4 * lam) * res or rt < tol):
                        break
                lam *= 0.5
            else:
                raise HybridBVPError(f"BVP Newton: line search failed (residual {res:.3e})")
            X, G, J, res = Xt, Gt, Jt, rt
        if res < tol:
            return X
        raise HybridBVPError(f"BVP Newton: no convergence in {max_iter} iterations (residual {res:.3e})")

    def monodromy(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Full-period monodromy matrix at the start of segment 0 (saltation matrices included)."""
        M = np.asarray(self._mono(X, D))
        if self.seq.half:
            H = -M            # the half map of orbits.py: x ↦ −φ_τ(x)
            return H @ H
        return M

    def half_map(self, X: np.ndarray, D: np.ndarray) -> np.ndarray | None:
        """−Φ_τ for the half-period form (eigenvalue +1 trivial; a second +1 is a fold), else None."""
        return -np.asarray(self._mono(X, D)) if self.seq.half else None

    def multipliers(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """Floquet multipliers (eigenvalues of the full monodromy) by decreasing modulus."""
        w = np.linalg.eigvals(self.monodromy(X, D))
        return w[np.argsort(-np.abs(w), kind="stable")]

    def inside_margin(self, X: np.ndarray, D: np.ndarray) -> float:
        """min over the RK nodes inside all segments of the 'valid side' functions (negative: the
        solution crosses a switching surface inside a segment, i.e. the mode sequence changed)."""
        v = np.asarray(self._inside(X, D)).ravel()
        return float(v.min()) if v.size else float("inf")

    def samples(self, X: np.ndarray, D: np.ndarray) -> np.ndarray:
        """States at all RK nodes over the whole period (k, n)."""
        parts = [np.asarray(Z).T for Z in self._traj(X, D)]
        Z = np.vstack(parts)
        return np.vstack([Z, -Z]) if self.seq.half else Z


def _rk4_end(P: np.ndarray, z0: np.ndarray, mode: int, T: float, N: int) -> np.ndarray:
    fm, cm = divmod(int(mode), 10)
    z = np.asarray(z0, dtype=float).copy()
    h = T / N
    k1, k2, k3, k4 = (np.empty_like(z) for _ in range(4))
    for _ in range(N):
        K.field(z, fm, cm, P, k1)
        K.field(z + 0.5 * h * k1, fm, cm, P, k2)
        K.field(z + 0.5 * h * k2, fm, cm, P, k3)
        K.field(z + h * k3, fm, cm, P, k4)
        z = z + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return z


def _rk_steps(loop: ClosedLoop, seq: ModeSequence, xs: np.ndarray, durations: np.ndarray,
              h_rho: float = 0.02, err: float = 1e-11, min_steps: int = 16,
              max_steps: int = 20000) -> list[int]:
    """RK4 steps per segment: start from h·ρ = h_rho (ρ the spectral radius of the loop matrix)
    and double until the step-doubling estimate of the end-state error, |z_N − z_2N|/15, is below
    ``err``·max(1, |z|) (the friction branches vary fast near v = 0, so ρ alone underestimates)."""
    P = loop.packed()
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.A))))
    out = []
    for seg, x, T in zip(seq.segments, xs, durations):
        N = max(min_steps, int(math.ceil(T * rho / h_rho)))
        zN = _rk4_end(P, x, seg.mode, T, N)
        while N < max_steps:
            z2 = _rk4_end(P, x, seg.mode, T, 2 * N)
            if np.max(np.abs(zN - z2)) / 15 <= err * max(1.0, float(np.max(np.abs(z2)))):
                break
            N, zN = 2 * N, z2
        out.append(N)
    return out


@dataclass(frozen=True, eq=False)
class HybridOrbit:
    """A periodic orbit solved as a hybrid BVP: the problem, its solution X, the loop data D."""

    bvp: HybridBVP
    X: np.ndarray
    D: np.ndarray
    multipliers: np.ndarray = field(default=None)

    @property
    def period(self) -> float:
        return self.bvp.period(self.X)

    @property
    def point(self) -> np.ndarray:
        return self.bvp.states(self.X)[0].copy()

    def to_dict(self) -> dict[str, Any]:
        return {"period": self.period, "point": [float(v) for v in self.point],
                "durations": [float(v) for v in self.bvp.durations(self.X)],
                "floquet": complex_pairs(self.multipliers),
                "mode_sequence": self.bvp.seq.to_dict(), "rk4_steps": list(self.bvp.steps)}


def hybrid_orbit(loop: ClosedLoop, point: np.ndarray, period: float, *, half: bool | None = None,
                 h_rho: float = 0.02, err: float = 1e-12, tol: float = 1e-11) -> HybridOrbit:
    """Solve the hybrid BVP of the orbit through ``point`` (e.g. ``PeriodicOrbit.point`` from
    shooting) with ``period``; ``h_rho``, ``err``: the RK4 step selection (:func:`_rk_steps`)."""
    seq, xs, durs = mode_sequence(loop, point, period, half=half)
    bvp = HybridBVP(LoopStructure.of(loop), seq, _rk_steps(loop, seq, xs, durs, h_rho, err))
    D = loop_data(loop)
    X = bvp.solve(bvp.pack(xs, durs), D, tol=tol)
    return HybridOrbit(bvp, X, D, bvp.multipliers(X, D))
