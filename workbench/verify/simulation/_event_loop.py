"""The one compiled event loop of the exact Filippov simulator, for every number of contacts.

:func:`run_chunk` integrates the closed loop (SPEC §3; for p contacts SPEC §2 "beyond the
thesis") with the Dormand–Prince 5(4) pair, locates the events on its dense output, applies the
Filippov transition rules (:func:`handle`), guards against Zeno accumulations and stores the
trajectory, for at most ``max_steps`` steps per call; Python calls it repeatedly to check the
wall-clock budget and to collect the output buffers.  The stepping, the event bookkeeping, the
step-size and NaN rule, the Zeno ring and the output are written here once for every p.

Two encodings of the loop data ``P`` reach it, chosen once per call by the type of ``E_unit``
(numba prunes the other encoding's branches before typing, so a run compiles only its own):

* ``E_unit`` None — the one-contact fast path: ``P`` is ``ClosedLoop.packed()``
  (:mod:`._kernels`: the scalar field of the common modes, the guards on scalar quartics, the
  Filippov decision table of :func:`._kernels.handle_event` [6.11], the S6 merged law, the
  switch and arctan regularisations [4.3], [2.11]); ``modes`` = [fm, cm]; a Zeno ring for
  each of its two units (the contact, the compensation: ``_kernels.ZENO_RINGS``);
* ``E_unit`` an int64 array — the unit encoding of p contacts: ``P`` is
  ``MultiClosedLoop.packed()`` (:mod:`._units`: the unit field, the joint stick solve, the
  enumeration of the next modes, the switch model); ``modes`` one per unit; one Zeno ring per
  unit; every event names its unit in ``E_unit``.

The Zeno ring is one rule for every p: one ring per unit (an accumulation is one surface's), the
event counted on the ring of the unit whose guard triggered it.

Written by hand: only the event logic (here the order of detection, handling and Zeno
resolution; in the two encodings the bookkeeping of their modes).  The rules both encodings
share are :mod:`._kernels`' ``detect``/``illinois`` (root finding on the dense output),
``step_bounds``/``step_control``/``step_after_event`` (step size and NaN),
``zeno_tick``/``zeno_may_resolve`` (the Zeno ring) and every Filippov decision at an event:
``may_hold`` (stick / slide on arrival, the re-check after a neighbour changed, the modes of
a start and the Zeno hold) and ``hold_margins`` (the exit guards of a held value: the same
test, so no value is held and released at one point) and ``rests_on_surface`` (the rest on
w = 0 when g·d = 0), with the tolerances of ``loop._hold_tolerances``,
``loop._surface_offset`` and ``loop._surface_band``.

Entry point (plain function of arrays and scalars): :func:`run_chunk`.
"""
from __future__ import annotations

import numpy as np

from workbench.verify.simulation import _kernels as K
from workbench.verify.simulation import _units as KU

njit = K.njit   # one specialisation per argument types (literal arguments widened)

_JIT = dict(cache=True, error_model="numpy")
_JIT_INLINE = dict(cache=True, error_model="numpy", inline="always")

ZENO_RING = K.ZENO_RING


# =============================================================================================
# the encoding-dependent pieces (inlined; the unused encoding is pruned by the type of E_unit)
# =============================================================================================
@njit(**_JIT_INLINE)
def _exact(P, E_unit):
    if E_unit is None:
        return P[P.shape[0] - 1, K.SC_METHOD] == K.METHOD_EXACT
    return KU.is_exact(P)


@njit(**_JIT_INLINE)
def _field(y, modes, sens, P, out, W, idx, E_unit):
    """out = f(y) in ``modes`` (with sens: and Φ' = Df·Φ)."""
    if E_unit is None:
        K.rhs(y, modes[0], modes[1], sens, P, out, W)
    else:
        KU.rhs_p(y, modes, sens, P, out, W, idx)


@njit(**_JIT_INLINE)
def _stage(y, fm, cm, sens, lean, modes, P, out, W, idx, E_unit):
    """The field of one Runge–Kutta stage: the one-contact scalar fields (``lean`` 1: slip modes,
    2: regularised) or the full field."""
    if E_unit is None:
        if lean == 1:
            K.rhs_slip(y, fm, cm, P, out)
        elif sens is not None and lean == 2:
            K.rhs_reg(y, P, out)
        else:
            K.rhs(y, fm, cm, sens, P, out, W)
    else:
        KU.rhs_p(y, modes, sens, P, out, W, idx)


@njit(**_JIT_INLINE)
def _unit_views(P, E_unit):
    """(UP, R, Bc, RB, p): the unit tables the per-step logic of the unit encoding reads, as views
    taken once per call (one contact: placeholders, and p = 1)."""
    if E_unit is None:
        d = P[0:1, 0:1]
        return d, d, d, d, 1
    return KU.held_views(P)


@njit(**_JIT_INLINE)
def _code(y, modes, sens, P, UP, p, E_unit):
    """The mode code stored with a point (one contact: 10·fm + cm, or the regularised label)."""
    if E_unit is None:
        return K._label(y, modes[0], modes[1], sens, P)
    return KU.code_of(modes, UP, p)


@njit(**_JIT_INLINE)
def _guards_now(y, modes, P, gv, W, idx, E_unit):
    """Every guard of ``modes`` at the state y into gv."""
    if E_unit is None:
        K.guards(y, modes[0], modes[1], P, gv)
    else:
        KU.guards_p(y, modes, P, gv, W, idx)


@njit(**_JIT_INLINE)
def _locate(rc, pc, gv, gbuf, zt, W, idx, modes, P, E_unit):
    """(guard, θ) of the earliest event on the dense output rc of the step, or (−1, 0.0)."""
    if E_unit is None:
        return K.locate_one(rc, pc, gv, gbuf, modes[0], modes[1], P)
    return KU.locate_units(rc, modes, P, zt, gv, gbuf, W, idx)


@njit(**_JIT_INLINE)
def _project_held(y, modes, P, held, UP, R, Bc, RB, E_unit):
    """The state back onto the surfaces it is held on, after a step without event."""
    if E_unit is None:
        K.project_rest(y, modes[0], modes[1], P)
    else:
        KU._fil_held(modes, UP, held)
        KU.project(y, held, R, Bc, RB)


@njit(**_JIT_INLINE)
def _unit_of(gid, E_unit):
    """The unit (Zeno ring) of guard gid: gid // 3 for one contact (0 the contact, 1 the
    compensation: ``_kernels.GUARDS_PER_UNIT``), gid // 2 for units."""
    if E_unit is None:
        return gid // K.GUARDS_PER_UNIT
    return gid // 2


@njit(**_JIT_INLINE)
def _event_margin(P, E_unit):
    """Free event slots a chunk keeps for one handled event and its Zeno record."""
    if E_unit is None:
        return 8
    return 2 * KU.n_units(P) + 8


@njit(**_JIT)
def handle(gid, t, y, modes, sens, P, E_t, E_kind, E_z, E_from, E_to, E_unit, n_ev, W):
    """Apply the Filippov transition rule of guard ``gid`` at (t, y), on its surface: the next
    modes into ``modes``, the events recorded from index n_ev; returns the new n_ev.  With sens
    the saltation matrix of the triggering guard multiplies Φ (SPEC §5).

    One contact: :func:`._kernels.handle_event` (the equivalent force against the stick
    interval, one-sided derivatives of w, repulsive sets, S6's extremal equilibria [7.12]);
    p contacts: :func:`._units.handle` (the consistent mode combination of the units on their
    surfaces, module docstring of ``_units``).  Both decide by the same rule functions (module
    docstring), so a 1-contact loop gives the same modes and events through either."""
    if E_unit is None:
        fm, cm, n_ev = K.handle_event(gid, t, y, modes[0], modes[1], sens, P, E_t, E_kind, E_z,
                                      E_from, E_to, n_ev)
        modes[0] = fm
        modes[1] = cm
        return n_ev
    return KU.handle_p(gid, t, y, modes, sens, P, E_t, E_kind, E_z, E_from, E_to, E_unit, n_ev,
                       W)


@njit(**_JIT_INLINE)
def _zeno_hold(gid, u, y, modes, P, W, held, E_unit):
    """Resolve an accumulation of events of guard gid (unit u) by holding the state on its
    surface; True when resolved (modes and y updated)."""
    if E_unit is None:
        ok, fm, cm = K.zeno_hold(gid, y, modes[0], modes[1], P)
        modes[0] = fm
        modes[1] = cm
        return ok
    return KU.zeno_hold_p(u, y, modes, P, W, held)


@njit(**_JIT)
def _record(t, kind, z, code_from, code_to, u, E_t, E_kind, E_z, E_from, E_to, E_unit, n_ev):
    n = K._record(t, kind, z, code_from, code_to, E_t, E_kind, E_z, E_from, E_to, n_ev)
    if E_unit is not None:
        E_unit[n_ev] = u
    return n


# =============================================================================================
# Dormand–Prince 5(4) step and start
# =============================================================================================
@njit(**_JIT_INLINE)
def dp_step(y, k1, h, modes, sens, P, W, idx, k2, k3, k4, k5, k6, k7, yt, yn, ev, E_unit):
    """One DP45 step from y (k1 = f(y)); yn the 5th-order solution, k7 = f(yn), ev the error
    combination (error = h·ev)."""
    n = y.shape[0]
    lean = 0
    fm = 0
    cm = 0
    if E_unit is None:
        fm = modes[0]
        cm = modes[1]
        if sens is not None and P[P.shape[0] - 1, K.SC_METHOD] != K.METHOD_EXACT:
            lean = 2
        elif (sens is None or not sens) and (fm == K.SLIP_POS or fm == K.SLIP_NEG) \
                and cm != K.COMP_ZERO:
            lean = 1
    for i in range(n):
        yt[i] = y[i] + h * K._A21 * k1[i]
    _stage(yt, fm, cm, sens, lean, modes, P, k2, W, idx, E_unit)
    for i in range(n):
        yt[i] = y[i] + h * (K._A31 * k1[i] + K._A32 * k2[i])
    _stage(yt, fm, cm, sens, lean, modes, P, k3, W, idx, E_unit)
    for i in range(n):
        yt[i] = y[i] + h * (K._A41 * k1[i] + K._A42 * k2[i] + K._A43 * k3[i])
    _stage(yt, fm, cm, sens, lean, modes, P, k4, W, idx, E_unit)
    for i in range(n):
        yt[i] = y[i] + h * (K._A51 * k1[i] + K._A52 * k2[i] + K._A53 * k3[i] + K._A54 * k4[i])
    _stage(yt, fm, cm, sens, lean, modes, P, k5, W, idx, E_unit)
    for i in range(n):
        yt[i] = y[i] + h * (K._A61 * k1[i] + K._A62 * k2[i] + K._A63 * k3[i] + K._A64 * k4[i]
                            + K._A65 * k5[i])
    _stage(yt, fm, cm, sens, lean, modes, P, k6, W, idx, E_unit)
    for i in range(n):
        yn[i] = y[i] + h * (K._A71 * k1[i] + K._A73 * k3[i] + K._A74 * k4[i] + K._A75 * k5[i]
                            + K._A76 * k6[i])
    _stage(yn, fm, cm, sens, lean, modes, P, k7, W, idx, E_unit)
    for i in range(n):
        ev[i] = (K._E1 * k1[i] + K._E3 * k3[i] + K._E4 * k4[i] + K._E5 * k5[i] + K._E6 * k6[i]
                 + K._E7 * k7[i])


@njit(**_JIT)
def initial_step(y, k1, modes, sens, P, W, idx, rtol, atol, hmax, work, k2, E_unit):
    """Hairer's starting step size heuristic (order 5)."""
    n = y.shape[0]
    d0 = 0.0
    d1 = 0.0
    for i in range(n):
        sk = atol + rtol * abs(y[i])
        d0 += (y[i] / sk) ** 2
        d1 += (k1[i] / sk) ** 2
    d0 = np.sqrt(d0 / n)
    d1 = np.sqrt(d1 / n)
    if d0 < 1e-5 or d1 < 1e-5:
        h0 = 1e-6
    else:
        h0 = 0.01 * d0 / d1
    h0 = min(h0, hmax)
    for i in range(n):
        work[i] = y[i] + h0 * k1[i]
    _field(work, modes, sens, P, k2, W, idx, E_unit)
    d2 = 0.0
    for i in range(n):
        sk = atol + rtol * abs(y[i])
        d2 += ((k2[i] - k1[i]) / sk) ** 2
    d2 = np.sqrt(d2 / n) / h0
    if max(d1, d2) <= 1e-15:
        h1 = max(1e-6, h0 * 1e-3)
    else:
        h1 = (0.01 / max(d1, d2)) ** 0.2
    return min(100.0 * h0, h1, hmax)


# =============================================================================================
# the loop
# =============================================================================================
@njit(**_JIT)
def run_chunk(P, y, modes, st, ist, ring, zt_last, t_end, rtol, atol, sens, store_every,
              max_steps, max_events, zeno_dt, hmax, T_out, Z_out, F_out, M_out, E_t, E_kind,
              E_z, E_from, E_to, E_unit):
    """Integrate from (st[0], y) in ``modes`` towards t_end for at most max_steps steps or until
    an output buffer is nearly full.  Returns (status, n_points, n_events) of this chunk.

    Parameters
    ----------
    P
        The packed loop data: ``ClosedLoop.packed()`` (E_unit None) or
        ``MultiClosedLoop.packed()`` (E_unit an array); module docstring.
    y
        State (nz,) or, with sensitivities, state and Φ row-major (nz + nz²,); updated.
    modes
        int64: [fm, cm] of the one contact, or one mode per unit; updated.
    st, ist, ring, zt_last
        State carried between calls: st = [t, h] (h ≤ 0: estimate the first step), ist the
        counters (``_kernels.I_*``), ring (R, ZENO_RING + 1) the times of the last ZENO_RING
        events of every Zeno ring and its event counter in the last column (one per unit:
        R = ``_kernels.ZENO_RINGS`` for one contact, U for units), zt_last (R,) the time of
        every ring's last Zeno resolution
        (−inf at the start).
    t_end, rtol, atol, hmax
        Horizon [s], tolerances of the error norm, largest step [s].
    sens
        None (one contact, exact method, no sensitivity: the variational and regularised code
        is pruned) or a bool (sensitivity as given).
    store_every, max_steps, max_events, zeno_dt
        Store every n-th accepted step; steps of this call; handled events of the run; the
        Zeno window [s] (ZENO_RING events of a ring within it are an accumulation).
    T_out, Z_out, F_out, M_out
        Point buffers: time, state, field, mode code.
    E_t, E_kind, E_z, E_from, E_to, E_unit
        Event buffers: time, kind (``_kernels.EV_*``), state, mode codes before/after and (for
        units) the unit; E_unit None selects the one-contact encoding.
    """
    nz = Z_out.shape[1]
    ny = y.shape[0]
    exact = _exact(P, E_unit)
    if E_unit is None and sens is None and not exact:
        raise ValueError("run_chunk: sens=None means the exact method; a regularised P needs a bool")
    cap_p = T_out.shape[0]
    cap_e = E_t.shape[0]
    ev_margin = _event_margin(P, E_unit)
    k1 = np.empty(ny)
    k2 = np.empty(ny)
    k3 = np.empty(ny)
    k4 = np.empty(ny)
    k5 = np.empty(ny)
    k6 = np.empty(ny)
    k7 = np.empty(ny)
    yt = np.empty(ny)
    yn = np.empty(ny)
    ev = np.empty(ny)
    rc = np.empty((5, ny))
    pc = np.empty((5, 5))
    zt = np.empty(nz)
    if E_unit is None:
        ng = K.NG
        W = np.empty((nz + 2, nz))
        nu = 1
    else:
        nu = KU.n_units(P)
        ng = 2 * nu
        W = np.zeros((nu + 4, max(nu, nz, 1)))
    gv = np.empty(ng)
    gbuf = np.empty(ng)
    idx = np.empty(nu, dtype=np.int64)
    held = np.empty(nu, dtype=np.int64)
    UP, R, Bc, RB, p = _unit_views(P, E_unit)

    t = st[0]
    h = st[1]
    n_p = 0
    n_e = 0
    _field(y, modes, sens, P, k1, W, idx, E_unit)
    if ist[K.I_STARTED] == 0:
        ist[K.I_STARTED] = 1
        n_p = K._store(t, y, k1, _code(y, modes, sens, P, UP, p, E_unit), T_out, Z_out, F_out, M_out,
                       n_p)
        ist[K.I_LASTST] = 1
        if h <= 0.0:
            h = initial_step(y, k1, modes, sens, P, W, idx, rtol, atol, min(hmax, t_end - t), yt,
                             k2, E_unit)
    status = K.ST_CONTINUE
    steps = 0
    check_start = True
    while True:
        if t >= t_end:
            status = K.ST_COMPLETED
            break
        if steps >= max_steps or n_p + 8 > cap_p or n_e + ev_margin > cap_e:
            status = K.ST_CONTINUE
            break
        if ist[K.I_NEV] >= max_events:
            status = K.ST_MAX_EVENTS
            break
        gid = -1
        theta_e = 0.0
        if exact and check_start:
            # a guard already violated at the start of the step (after an event, or at the
            # start of a chunk): a zero-length event.  After an ordinary step the guards were
            # checked at its end (θ = 1).
            _guards_now(y, modes, P, gv, W, idx, E_unit)
            gid = K.first_hit(gv)
            check_start = False
        if gid < 0:
            h, last, hmin, status = K.step_bounds(t, h, t_end)
            if status != K.ST_CONTINUE:
                break
            dp_step(y, k1, h, modes, sens, P, W, idx, k2, k3, k4, k5, k6, k7, yt, yn, ev, E_unit)
            steps += 1
            ist[K.I_NSTEP] += 1
            outcome, h, hnew = K.step_control(K._err_norm(y, yn, ev, h, rtol, atol), h, hmin,
                                              hmax)
            if outcome != K.STEP_ACCEPT:
                ist[K.I_NREJ] += 1
                if outcome == K.STEP_NONFINITE:
                    status = K.ST_NONFINITE
                    break
                continue
            if exact:
                # event detection on the dense output of the state (samples at θ = 1/4, 1/2,
                # 3/4, 1 of the guards, the fired ones located by illinois)
                K.dense_coeffs(y, yn, k1, k3, k4, k5, k6, k7, h, rc, nz)
                gid, theta_e = _locate(rc, pc, gv, gbuf, zt, W, idx, modes, P, E_unit)
            if gid < 0:
                t = t_end if last else t + h
                for i in range(ny):
                    y[i] = yn[i]
                    k1[i] = k7[i]
                if exact:
                    _project_held(y, modes, P, held, UP, R, Bc, RB, E_unit)
                h = hnew
                ist[K.I_SINCE] += 1
                ist[K.I_LASTST] = 0
                if ist[K.I_SINCE] >= store_every or t >= t_end:
                    ist[K.I_SINCE] = 0
                    n_p = K._store(t, y, k1, _code(y, modes, sens, P, UP, p, E_unit), T_out, Z_out,
                                   F_out, M_out, n_p)
                    ist[K.I_LASTST] = 1
                continue
            # an event inside the step: move to it on the dense output
            K.dense_coeffs(y, yn, k1, k3, k4, k5, k6, k7, h, rc, ny)
            K.dense_eval(rc, theta_e, ny, yt)
            for i in range(ny):
                y[i] = yt[i]
            t = t + theta_e * h
            if t > t_end:
                t = t_end
            h = K.step_after_event(hnew, h)
            _field(y, modes, sens, P, k1, W, idx, E_unit)
        # ---- handle the event gid at (t, y) -------------------------------------------
        u = _unit_of(gid, E_unit)
        n_p = K._store(t, y, k1, _code(y, modes, sens, P, UP, p, E_unit), T_out, Z_out, F_out, M_out,
                       n_p)
        n_before = n_e
        n_e = handle(gid, t, y, modes, sens, P, E_t, E_kind, E_z, E_from, E_to, E_unit, n_e, W)
        ist[K.I_NEV] += n_e - n_before
        # Zeno / chattering guard: ZENO_RING handled events of ring u within zeno_dt
        pos = int(ring[u, ZENO_RING])
        ring[u, ZENO_RING] = pos + 1
        if K.zeno_tick(ring[u], pos, t, zeno_dt):
            code0 = _code(y, modes, sens, P, UP, p, E_unit)
            resolved = False
            if K.zeno_may_resolve(t, zt_last[u], zeno_dt):
                zt_last[u] = t
                resolved = _zeno_hold(gid, u, y, modes, P, W, held, E_unit)
            if not resolved:
                n_e = _record(t, K.EV_ZENO, y, code0, code0, u, E_t, E_kind, E_z, E_from, E_to,
                              E_unit, n_e)
                ist[K.I_NEV] += 1
                _field(y, modes, sens, P, k1, W, idx, E_unit)
                n_p = K._store(t, y, k1, code0, T_out, Z_out, F_out, M_out, n_p)
                ist[K.I_LASTST] = 1
                status = K.ST_ZENO
                break
            n_e = _record(t, K.EV_ZENO, y, code0, _code(y, modes, sens, P, UP, p, E_unit), u, E_t,
                          E_kind, E_z, E_from, E_to, E_unit, n_e)
            ist[K.I_NEV] += 1
            ist[K.I_NZENO] += 1
            ring[u, ZENO_RING] = 0.0
        _field(y, modes, sens, P, k1, W, idx, E_unit)
        n_p = K._store(t, y, k1, _code(y, modes, sens, P, UP, p, E_unit), T_out, Z_out, F_out, M_out,
                       n_p)
        ist[K.I_LASTST] = 1
        check_start = True
    if status != K.ST_CONTINUE and ist[K.I_LASTST] == 0:
        n_p = K._store(t, y, k1, _code(y, modes, sens, P, UP, p, E_unit), T_out, Z_out, F_out, M_out,
                       n_p)
        ist[K.I_LASTST] = 1
    st[0] = t
    st[1] = h
    return status, n_p, n_e
