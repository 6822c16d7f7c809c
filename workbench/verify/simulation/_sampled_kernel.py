"""Compiled sampled-data driver: the per-sample update of a DiscreteCompensator and the exact
plant kernel between samples in one numba loop, for every number of contacts and inputs.

:func:`sampled_block` runs samples k0 … k1−1 of :func:`~workbench.verify.simulation.sampled.simulate_sampled`
(``engine="compiled"``): per sample the sensor (Cm x, mid-tread quantiser), the controller update
of :class:`~workbench.verify.simulation.sampled.CompensatorRun` (difference of the position
readings, the stacked linear map, F̂ at w or clip(h) at w = 0 [6.11], the allocation of s·F̂ to
the r inputs, DAC, saturation, delay line, observer update with Γ_u and Γ_c), the comp-crossing
record, the rest test of the stuck plant (one contact: ``sampled._one_contact_rest_test``; p
contacts: ``sampled._MultiEngine.rests``) and, unless the plant provably rests, the compiled
event loop :func:`~workbench.verify.simulation._event_loop.run_chunk` resumed to the next sample
instant — the calls the Python loop makes, in the same order.  The loop data ``P`` comes in the
event loop's two encodings, chosen by the type of ``E_unit`` (None: one contact,
``ClosedLoop.packed()``; an int64 array: the unit encoding of p contacts, whose events name
their contact in ``E_unit``); numba prunes the other encoding's branches.  It returns to Python
when its point or event buffers are nearly full, when the kernel stops, or at k1 (so the caller
checks the wall time between blocks).  The matrix products are written as loops (the Python
loop uses BLAS): results agree with the Python-driven engine to round-off, which a quantised
loop can amplify when a reading flips (tests/verify/simulation/test_sampled_compiled.py).
"""
from __future__ import annotations

import math

import numpy as np

from workbench.verify.simulation import _event_loop as L
from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _units as KU

njit = K.njit   # the kernels' njit: literal types widened, the on-disk cache best effort

_JIT = dict(cache=True, error_model="numpy")
_JIT_INLINE = dict(cache=True, error_model="numpy", inline="always")

I_STARTED, STICK, ST_CONTINUE, ST_COMPLETED = K.I_STARTED, K.STICK, K.ST_CONTINUE, K.ST_COMPLETED
EV_COMP = K.EV_COMP_CROSSING


@njit(**_JIT)
def _matvec(M, x, out, rows, cols):
    """out[:rows] = M[:rows, :cols] @ x[:cols], summed in index order (the per-sample products)."""
    for i in range(rows):
        acc = 0.0
        for j in range(cols):
            acc += M[i, j] * x[j]
        out[i] = acc


@njit(**_JIT_INLINE)
def _plant_code(modes, P, p, E_unit):
    """The plant's mode code (one contact: 10·fm; p contacts: ``_units.code_p``)."""
    if E_unit is None:
        return 10 * modes[0]
    return KU.code_p(modes, P, p)


@njit(**_JIT_INLINE)
def _rests(y, modes, P, Ap, bp, cpl, cb, lo_st, hi_st, tol_st, Ay, f, W, idx, E_unit):
    """The stuck plant provably rests over the sample under the held input: every contact held,
    its stick force (one contact: F_eq [3.2], [3.9]; p contacts: the joint stick solve) strictly
    inside its stick interval by ``tol_st`` and the field of the stick mode zero."""
    nz = y.shape[0]
    _matvec(Ap, y, Ay, nz, nz)
    amax = 0.0
    for i in range(nz):
        amax = max(amax, abs(Ay[i]))
    if E_unit is None:
        if modes[0] != STICK:
            return False
        Feq = 0.0
        for i in range(nz):
            Feq += cpl[i] * Ay[i]
        Feq /= cb
        if not (lo_st + tol_st < Feq < hi_st - tol_st):
            return False
        rmax = 0.0
        for i in range(nz):
            rmax = max(rmax, abs(Ay[i] - bp[i] * Feq))
        return rmax <= 1e-12 * (amax + 1e-300)
    UP = KU.unpack(P)[7]
    U = modes.shape[0]
    n_fil = 0
    for u in range(U):
        if UP[u, KU.UP_TYPE] == KU.FIL:
            n_fil += 1
            if modes[u] != KU.HELD:
                return False
    if n_fil == 0:
        return False
    KU.rhs_p(y, modes, False, P, f, W, idx)
    for u in range(U):
        if UP[u, KU.UP_TYPE] == KU.FIL:
            phi = W[0, u]
            if not (lo_st[u] + tol_st[u] < phi < hi_st[u] - tol_st[u]):
                return False
    fmax = 0.0
    for i in range(nz):
        fmax = max(fmax, abs(f[i]))
    return fmax <= 1e-12 * (amax + 1e-300)


@njit(**_JIT)
def sampled_block(P, y, modes, st, ist, ring, zt_last, rtol, atol, max_events, zeno_dt, hmax,
                  T_out, Z_out, F_out, M_out, E_t, E_kind, E_z, E_from, E_to, E_unit, p_contacts,
                  Cm, qch, der_i, der_j, use_diff, T, fs, t_end, n_samples, k0, k1,
                  Mbig, nxi, n_obs, acts, cps, lo, hi, s, alloc, Gu, Gc, with_c, dac, sat,
                  xi, y_prev, u_line, ctl, label, prev, cm_prev,
                  Ap, bp, cpl, cb, lo_st, hi_st, tol_st,
                  us, obs_hist, cm_hist,
                  PT, PZ, PF, PM, PK, ET, EK, EZ, EF0, EF1, EKS, EAT, EU, ECold, counts):
    """Samples k0 … k1−1 (module docstring).  ``ctl`` = [delay head, samples done by the
    controller]; ``u_line`` (d, r) the delay line; ``counts`` = [points stored, events stored,
    samples skipped at rest, status, last sample done, final-sample flag].  ``EAT`` is the
    compensation row of a comp crossing at a sample (−1 for a plant event), ``EU`` the contact of
    a plant event.  Returns the next sample index."""
    r = alloc.shape[0]
    nz = y.shape[0]
    n = nz - r
    m = Cm.shape[0]
    nv = Mbig.shape[1]
    nrow = Mbig.shape[0]
    q = acts.shape[0]
    d = u_line.shape[0]
    o = 2 * q + r
    v = np.empty(nv)
    out = np.empty(nrow)
    yk = np.empty(m)
    Fh = np.empty(q)
    sF = np.empty(r)
    u = np.empty(r)
    u_app = np.empty(r)
    Ay = np.empty(nz)
    f = np.empty(nz)
    U = modes.shape[0]
    W = np.zeros((U + 4, max(U, nz, 1)))
    idx = np.empty(U, dtype=np.int64)
    capP = PT.shape[0]
    capE = ET.shape[0]
    k = k0
    while k < k1:
        if counts[0] + 64 * T_out.shape[0] > capP or counts[1] + 64 * E_t.shape[0] + q > capE:
            return k                       # buffers nearly full: the caller empties them
        t_k = k / fs
        # ---- sensor
        for i in range(m):
            acc = 0.0
            for j in range(n):
                acc += Cm[i, j] * y[j]
            if qch[i] > 0.0:
                acc = qch[i] * math.floor(acc / qch[i] + 0.5)
            yk[i] = acc
        # ---- controller update (CompensatorRun.step)
        if use_diff and ctl[1] > 0:
            for a in range(der_i.shape[0]):
                yk[der_i[a]] = (yk[der_j[a]] - y_prev[der_j[a]]) / T
        for i in range(nxi):
            v[i] = xi[i]
        for i in range(m):
            v[nxi + i] = yk[i]
        _matvec(Mbig, v, out, nrow, nv)
        cm = 0
        dig = 1
        has_comp = False
        code = _plant_code(modes, P, p_contacts, E_unit)
        for j in range(q):
            w = out[j] if acts[j] else 0.0
            if acts[j]:
                has_comp = True
            if not acts[j]:
                Fh[j] = 0.0
            elif w != 0.0:
                Fh[j] = K.law_force(cps[j], w)
            else:
                Fh[j] = min(max(out[q + j], lo[j]), hi[j])
            sign = 0
            if label[j]:
                sign = 1 if w > 0 else (2 if w < 0 else 3)
            if k > 0 and sign != prev[j] and prev[j] + sign == 3:
                e = counts[1]
                ET[e] = t_k
                EK[e] = EV_COMP
                for i in range(nz):
                    EZ[e, i] = y[i] if i < n else 0.0
                EF0[e] = code
                EF1[e] = code
                EKS[e] = k
                EAT[e] = j
                EU[e] = j
                ECold[e] = cm_prev[0]
                counts[1] = e + 1
            prev[j] = sign
            cm += sign * dig
            dig *= 100
        for c in range(r):
            acc = 0.0
            for j in range(q):
                acc += alloc[c, j] * s * Fh[j]
            sF[c] = acc
            uc = out[2 * q + c] + (acc if has_comp else 0.0)
            if dac > 0.0:
                uc = dac * math.floor(uc / dac + 0.5)
            if uc > sat:
                uc = sat
            if uc < -sat:
                uc = -sat
            u[c] = uc
        if d > 0:
            for c in range(r):
                u_app[c] = u_line[ctl[0], c]
                u_line[ctl[0], c] = u[c]
            ctl[0] = (ctl[0] + 1) % d
        else:
            for c in range(r):
                u_app[c] = u[c]
        for c in range(r):
            us[k, c] = u_app[c]
        for i in range(n_obs):
            obs_hist[k, i] = out[o + i]
        cm_hist[k] = cm
        cm_prev[0] = cm
        if nxi > 0:
            for i in range(nxi):
                acc = 0.0
                for c in range(r):
                    acc += Gu[i, c] * (u_app[c] - sF[c] if has_comp else u_app[c])
                if with_c:
                    for j in range(q):
                        acc += Gc[i, j] * (s * Fh[j])
                xi[i] = out[o + n_obs + i] + acc
        for i in range(m):
            y_prev[i] = yk[i]
        ctl[1] += 1
        counts[4] = k
        if k == n_samples:
            counts[5] = 1
            return k + 1
        # ---- plant to the next sample
        t_next = min((k + 1) / fs, t_end)
        for c in range(r):
            y[n + c] = u_app[c]
        if _rests(y, modes, P, Ap, bp, cpl, cb, lo_st, hi_st, tol_st, Ay, f, W, idx, E_unit):
            st[0] = t_next
            counts[2] += 1
            p = counts[0]
            code = _plant_code(modes, P, p_contacts, E_unit)
            for r2 in range(2):
                PT[p] = t_k if r2 == 0 else t_next
                for i in range(nz):
                    PZ[p, i] = y[i]
                    PF[p, i] = 0.0
                PM[p] = code
                PK[p] = k
                p += 1
            counts[0] = p
            status = ST_COMPLETED
        else:
            ist[I_STARTED] = 0
            if st[1] < 1e-6 * (t_next - st[0]):
                st[1] = 0.0
            while True:
                if E_unit is None:
                    status, n_p, n_e = L.run_chunk(
                        P, y, modes, st, ist, ring, zt_last, t_next, rtol, atol, None, 1 << 40, 20_000,
                        max_events, zeno_dt, hmax, T_out, Z_out, F_out, M_out, E_t, E_kind, E_z,
                        E_from, E_to, None)
                else:
                    status, n_p, n_e = L.run_chunk(
                        P, y, modes, st, ist, ring, zt_last, t_next, rtol, atol, False, 1 << 40, 20_000,
                        max_events, zeno_dt, hmax, T_out, Z_out, F_out, M_out, E_t, E_kind, E_z,
                        E_from, E_to, E_unit)
                p = counts[0]
                for a in range(n_p):
                    PT[p] = T_out[a]
                    for i in range(nz):
                        PZ[p, i] = Z_out[a, i]
                        PF[p, i] = F_out[a, i]
                    PM[p] = M_out[a]
                    PK[p] = k
                    p += 1
                counts[0] = p
                e = counts[1]
                for a in range(n_e):
                    ET[e] = E_t[a]
                    EK[e] = E_kind[a]
                    for i in range(nz):
                        EZ[e, i] = E_z[a, i]
                    EF0[e] = E_from[a]
                    EF1[e] = E_to[a]
                    EKS[e] = k
                    EAT[e] = -1            # a plant event (not at a sample)
                    EU[e] = 0 if E_unit is None else E_unit[a]
                    ECold[e] = cm
                    e += 1
                counts[1] = e
                if status != ST_CONTINUE:
                    break
                if counts[0] + T_out.shape[0] > capP or counts[1] + E_t.shape[0] > capE:
                    counts[3] = -2         # buffers full inside a sample: the caller falls back
                    return k + 1
        if status != ST_COMPLETED:
            counts[3] = status
            return k + 1
        k += 1
    return k
