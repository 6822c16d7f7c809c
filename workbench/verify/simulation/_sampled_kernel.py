"""Compiled sampled-data driver: the per-sample update of a DiscreteCompensator and the exact
plant kernel between samples in one numba loop (one contact, one input).

:func:`sampled_block` runs samples k0 … k1−1 of :func:`~workbench.verify.simulation.sampled.simulate_sampled`
(``engine="compiled"``): per sample the sensor (Cm x, mid-tread quantiser), the controller update
of :class:`~workbench.verify.simulation.sampled.CompensatorRun` (difference of the position
readings, the stacked linear map, F̂ at w or clip(h) at w = 0 [6.11], DAC, saturation, delay
line, observer update), the comp-crossing record, the rest test of the stuck plant
(``sampled._one_contact_rest_test``) and, unless the plant provably rests, the compiled kernel
:func:`~workbench.verify.simulation._event_loop.run_chunk` resumed to the next sample instant —
the calls the Python loop makes, in the same order.  It returns to Python when its point or
event buffers are nearly full, when the kernel stops, or at k1 (so the caller checks the wall
time between blocks).  The matrix products are written as loops (the Python loop uses BLAS):
results agree with the Python-driven engine to round-off, which a quantised loop can amplify
when a reading flips (tests/verify/simulation/test_sampled_compiled.py).
"""
from __future__ import annotations

import math

import numpy as np

from workbench.verify.simulation import _event_loop as L
from workbench.verify.simulation import _kernels as K

njit = K.njit   # the kernels' njit: literal types widened, the on-disk cache best effort

_JIT = dict(cache=True, error_model="numpy")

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


@njit(**_JIT)
def sampled_block(P, y, modes, st, ist, ring, zt_last, rtol, atol, max_events, zeno_dt, hmax,
                  T_out, Z_out, F_out, M_out, E_t, E_kind, E_z, E_from, E_to,
                  Cm, qch, der_i, der_j, use_diff, T, fs, t_end, n_samples, k0, k1,
                  Mbig, nxi, n_obs, acts, cps, lo, hi, s, alloc, Gu, dac, sat,
                  xi, y_prev, u_line, ctl, label, prev, cm_prev,
                  Ap, bp, cpl, cb, lo_st, hi_st, tol_st,
                  us, obs_hist, cm_hist,
                  PT, PZ, PF, PM, PK, ET, EK, EZ, EF0, EF1, EKS, EAT, ECold, counts):
    """Samples k0 … k1−1 (module docstring).  ``ctl`` = [delay head, samples done by the
    controller]; ``counts`` = [points stored, events stored, samples skipped at rest, status,
    last sample done, final-sample flag].  Returns the next sample index."""
    n = y.shape[0] - 1
    m = Cm.shape[0]
    nv = Mbig.shape[1]
    nrow = Mbig.shape[0]
    q = acts.shape[0]
    d = u_line.shape[0]
    o = 2 * q + 1
    v = np.empty(nv)
    out = np.empty(nrow)
    yk = np.empty(m)
    Fh = np.empty(q)
    nz = y.shape[0]
    Ay = np.empty(nz)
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
                for i in range(n):
                    EZ[e, i] = y[i]
                EZ[e, n] = 0.0
                EF0[e] = 10 * modes[0]
                EF1[e] = 10 * modes[0]
                EKS[e] = k
                EAT[e] = j
                ECold[e] = cm_prev[0]
                counts[1] = e + 1
            prev[j] = sign
            cm += sign * dig
            dig *= 100
        sF = 0.0
        for j in range(q):
            sF += alloc[0, j] * s * Fh[j]
        u = out[2 * q] + (sF if has_comp else 0.0)
        if dac > 0.0:
            u = dac * math.floor(u / dac + 0.5)
        if u > sat:
            u = sat
        if u < -sat:
            u = -sat
        if d > 0:
            u_app = u_line[ctl[0]]
            u_line[ctl[0]] = u
            ctl[0] = (ctl[0] + 1) % d
        else:
            u_app = u
        us[k, 0] = u_app
        for i in range(n_obs):
            obs_hist[k, i] = out[o + i]
        cm_hist[k] = cm
        cm_prev[0] = cm
        if nxi > 0:
            vin = u_app - sF if has_comp else u_app
            for i in range(nxi):
                xi[i] = out[o + n_obs + i] + Gu[i, 0] * vin
        for i in range(m):
            y_prev[i] = yk[i]
        ctl[1] += 1
        counts[4] = k
        if k == n_samples:
            counts[5] = 1
            return k + 1
        # ---- plant to the next sample
        t_next = min((k + 1) / fs, t_end)
        y[nz - 1] = u_app
        rests = False
        if modes[0] == STICK:
            _matvec(Ap, y, Ay, nz, nz)
            Feq = 0.0
            for i in range(nz):
                Feq += cpl[i] * Ay[i]
            Feq /= cb
            if lo_st + tol_st < Feq < hi_st - tol_st:
                rmax = 0.0
                amax = 0.0
                for i in range(nz):
                    rmax = max(rmax, abs(Ay[i] - bp[i] * Feq))
                    amax = max(amax, abs(Ay[i]))
                rests = rmax <= 1e-12 * (amax + 1e-300)
        if rests:
            st[0] = t_next
            counts[2] += 1
            p = counts[0]
            for r2 in range(2):
                PT[p] = t_k if r2 == 0 else t_next
                for i in range(nz):
                    PZ[p, i] = y[i]
                    PF[p, i] = 0.0
                PM[p] = 10 * modes[0]
                PK[p] = k
                p += 1
            counts[0] = p
            status = ST_COMPLETED
        else:
            ist[I_STARTED] = 0
            if st[1] < 1e-6 * (t_next - st[0]):
                st[1] = 0.0
            while True:
                status, n_p, n_e = L.run_chunk(
                    P, y, modes, st, ist, ring, zt_last, t_next, rtol, atol, None, 1 << 40, 20_000,
                    max_events, zeno_dt, hmax, T_out, Z_out, F_out, M_out, E_t, E_kind, E_z,
                    E_from, E_to, None)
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
