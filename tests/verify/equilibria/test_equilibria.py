"""Equilibrium sets: closed forms of SPEC §3/§6 vs the general numerical inclusion.

Reference values come from (a) the SPEC's closed forms ([3.5], [4.12]–[4.13], [5.17],
[5.18], [7.12]), (b) independent computations written out in this file (a plain bisection on
the scalar boundary equations; hand-derived linear algebra), (c) numbers printed in SPEC.
Each tolerance is justified where it is used.

Closed loops are built by hand in the ARCHITECTURE form ż = A z − b F(c z) + d s F̂(g z).
"""

from __future__ import annotations

import json
import math
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.signal import place_poles

from workbench.models.friction import branch_force
from workbench.verify.equilibria import sets as E
from workbench.verify.simulation.loop import ClosedLoop

# --------------------------------------------------------------------------------------------
# hand-built loops
# --------------------------------------------------------------------------------------------
ZERO_LAW = np.zeros((2, 6))
# Table 4.1 arm: exponential Stribeck δ = 2 (viscous Fv = 0.0710 is kept in A)
J41, FV41, FC41, FS41, VS41 = 0.0260, 0.0710, 0.4195, 0.5005, 0.15
T41 = np.array([[1, FC41, FS41, VS41, 2, 0.0]] * 2, float)
# Table 5.1 (asymmetric δ = 1): plant rows with Fv±, compensation without (see THESIS_5_5)
T51_PLANT = E.THESIS_5_5["plant_friction"]
T51_COMP = E.THESIS_5_5["compensation"]
# Table 6.1: observer uses Fv⁻ in A, g⁺ gets (Fv⁺ − Fv⁻) = 0.003 (SPEC §6)
T61 = np.array([[1, 0.39, 0.57, 0.07, 1, 0.003], [1, 0.38, 0.51, 0.08, 1, 0.0]])




def make_loop(**kw):
    """A ClosedLoop with the ARCHITECTURE fields (defaults: no compensation, position state 0)."""
    nz = np.asarray(kw["A"]).shape[0]
    base = dict(d=np.zeros(nz), g=np.zeros(nz), h=np.zeros(nz), compensation=ZERO_LAW,
                comp_scale=0.0, merged=False, position_index=0,
                state_names=tuple(f"z{i}" for i in range(nz)))
    base.update(kw)
    return ClosedLoop(**base)


def servo_loop(Kc=5e-4, td=0.03):
    """S1 flexible servo (SPEC §6, Table 3.1, td = 0.03 s erratum), u = −Kc x1 − Kc td x3."""
    Jl, Jm, K, Dl, Dm, Fc = 6.0e-5, 2.2e-5, 4.0e-4, 3.0e-5, 3.0e-5, 5.0e-4
    A = np.array([[0, 0, 1, 0], [0, 0, 0, 1], [-K / Jl, K / Jl, -Dl / Jl, 0],
                  [K / Jm, -K / Jm, 0, -Dm / Jm]])
    B = np.array([0, 0, 0, 1 / Jm])
    A = A + np.outer(B, [-Kc, 0, -Kc * td, 0])
    return make_loop(A=A, b=B, c=np.array([0, 0, 0, 1.0]),
                     friction=np.array([[0, Fc, Fc, 1, 1, 0]] * 2, float),
                     state_names=("x1", "x2", "x3", "x4"))


def arm_observer_loop(N, L, *, J=J41, Fv=FV41, friction=T41, comp=T41, s=1.0):
    """S3: z = [x1, x2, x̂1, x̂2], A_cl = [[A, BN], [LC, A − LC + BN]], b = d = [B; 0]."""
    A = np.array([[0, 1], [0, -Fv / J]])
    B = np.array([[0], [1 / J]])
    C = np.array([[1, 0]])
    Nm = np.asarray(N, float).reshape(1, 2)
    Lm = np.asarray(L, float).reshape(2, 1)
    Acl = np.block([[A, B @ Nm], [Lm @ C, A - Lm @ C + B @ Nm]])
    b = np.concatenate([B.ravel(), [0, 0]])
    return make_loop(A=Acl, b=b, c=np.array([0, 1, 0, 0.0]), friction=friction, d=b.copy(),
                     g=np.array([0, 0, 0, 1.0]), h=np.zeros(4), compensation=comp,
                     comp_scale=s, state_names=("x1", "x2", "xhat1", "xhat2"))


def s4_loop(L, r=1.0, J=0.026, Fv=0.0809, n1=0.4, n2=0.02):
    """S4 in x = [q, q̂̇, e] ([5.10]); plant J q̈ = u − F(q̇) (F carries Fv± of Table 5.1)."""
    A = np.array([[0, 1, 1], [-n1 / J, -(Fv + n2) / J, L], [0, Fv / J, -L]])
    b = np.array([0, 0, 1 / J])
    return make_loop(A=A, b=b, c=np.array([0, 1, 1.0]), friction=T51_PLANT, d=b.copy(),
                     g=np.array([0, 1, 0.0]), h=np.zeros(3), compensation=T51_COMP,
                     comp_scale=r, state_names=("q", "qhatdot", "e"))


def s5_loop(k=98.0, L=(100.0, 80.0), N=(-8.0, -0.9), J=0.026, Fv=0.079, compensate=True):
    """S5 (Table 6.1 nominal design, SPEC §4): z = [x, x̂], w = x̂2 + k(x1 − x̂1), h = [0, N]."""
    A = np.array([[0, 1], [0, -Fv / J]])
    B = np.array([[0], [1 / J]])
    C = np.array([[1, 0]])
    Nm = np.asarray(N, float).reshape(1, 2)
    Lm = np.asarray(L, float).reshape(2, 1)
    Acl = np.block([[A, B @ Nm], [Lm @ C, A + B @ Nm - Lm @ C]])
    b = np.concatenate([B.ravel(), [0, 0]])
    return make_loop(A=Acl, b=b, c=np.array([0, 1, 0, 0.0]), friction=T61,
                     d=b.copy() if compensate else np.zeros(4), g=np.array([k, 0, -k, 1.0]),
                     h=np.array([0, 0, N[0], N[1]]), compensation=T61,
                     comp_scale=1.0 if compensate else 0.0)


def s6_loop(Kp, Kd, alpha, J=J41, Fv=FV41):
    """S6 merged, z = [x, ẋ], u = −Kp x − Kd ẋ + α F̂(ẋ)."""
    A = np.array([[0, 1], [-Kp / J, -(Kd + Fv) / J]])
    return make_loop(A=A, b=np.array([0, 1 / J]), c=np.array([0, 1.0]), friction=T41,
                     compensation=T41, comp_scale=alpha, merged=True,
                     state_names=("x", "xdot"))


def bisect(f, a, b, n=200):
    """Plain bisection (independent of scipy.brentq used by the module)."""
    fa = f(a)
    assert fa * f(b) < 0
    for _ in range(n):
        m = 0.5 * (a + b)
        fm = f(m)
        if fm == 0:
            return m
        if (fm < 0) == (fa < 0):
            a, fa = m, fm
        else:
            b = m
    return 0.5 * (a + b)


# --------------------------------------------------------------------------------------------
# kernel helpers
# --------------------------------------------------------------------------------------------


def test_rest_interval_from_kernel_matches_the_law_reference():
    """equilibria's rest interval of kernel rows equals workbench.models.friction's."""
    from workbench.models import friction

    for row in [T41[0], T51_PLANT[0], T51_PLANT[1], [2, 0.4, 0.6, 0.1, 1.5, 0.01],
                [3, 0.2, 0.5, 1.0, 1.0, 0.05], [0, 0.3, 0.3, 1.0, 1.0, 0.02]]:
        np.testing.assert_allclose(E.rest_interval_from_kernel(np.vstack([row, row])),
                                   friction.kernel_rest_interval(np.vstack([row, row])), rtol=0)


def test_branch_values_by_hand():
    """g(vs) for the exponential δ = 2 law is Fc + (Fs − Fc)/e ([2.6]); the signed force is odd."""
    assert branch_force(T41[0], VS41) == pytest.approx(FC41 + (FS41 - FC41) / math.e, rel=1e-15)
    np.testing.assert_allclose(E.signed_force(T41, [-0.2, 0.0, 0.2]),
                               [-branch_force(T41[1], 0.2), 0.0, branch_force(T41[0], 0.2)], rtol=0)
    assert E.rest_interval_from_kernel(T51_PLANT) == (-0.5123, 0.5735)


T61_P = [1, 0.39, 0.57, 0.07, 1, 0.0]
T61_M = [1, 0.38, 0.51, 0.08, 1, 0.0]


@pytest.mark.parametrize("row, ref, tol", [
    # SPEC §1 reference values, printed to 3 decimals. The thesis rounds loosely: Table 6.1's
    # exact λ⁺ = −0.18/0.07 = −2.5714 is printed −2.572, so the tolerance is 1e-3.
    (T51_COMP[0], -2.536, 1e-3), (T51_COMP[1], -1.513, 1e-3),
    (T61_P, -2.572, 1e-3), (T61_M, -1.625, 1e-3),
    # exact closed forms (SPEC §1): δ = 1 gives λ = −(Fs − Fc)/vs (ρ = 1), the infimum at 0+;
    # the numerical search starts at s = 1e-8·vs, so it is exact to ~1e-8 relative
    (T61_P, -0.18 / 0.07, 1e-7 * 2.6), (T51_COMP[0], -(0.5735 - 0.3990) / 0.0688, 1e-7 * 2.6),
    # δ = 2: ρ = √2·e^(−1/2), attained at an interior point: bounded minimiser to 1e-9
    (T41[0], -math.sqrt(2) * math.exp(-0.5) * (FS41 - FC41) / VS41, 1e-9),
])
def test_min_branch_slope_reference(row, ref, tol):
    assert E.min_branch_slope(row) == pytest.approx(ref, abs=tol)


def test_min_branch_slope_no_finite_bound():
    """δ < 1 and the square-root law have unbounded slope at 0+ (SPEC §1)."""
    assert E.min_branch_slope([1, 0.4, 0.5, 0.1, 0.5, 0]) == -math.inf
    assert E.min_branch_slope([3, 0.1, 0.5, 1, 1, 0]) == -math.inf


def test_inclusion_solver_nonmonotone_and_narrow():
    """lo ≤ G(u) ≤ hi for G = sin: intervals [asin 0.5, asin 0.9] and [π − asin 0.9, π − asin 0.5]
    (exact; brentq to 1e-12). A band crossed within one grid cell is still found."""
    ivs, reached = E._inclusion_intervals(np.sin, 0.5, 0.9, 4.0, 500)
    a, b = math.asin(0.5), math.asin(0.9)
    assert not reached
    np.testing.assert_allclose(np.array(ivs), [[a, b], [math.pi - b, math.pi - a]], atol=1e-12)
    ivs, _ = E._inclusion_intervals(lambda u: 1e6 * (u - 0.3), -1.0, 1.0, 1.0, 200)
    np.testing.assert_allclose(np.array(ivs), [[0.3 - 1e-6, 0.3 + 1e-6]], atol=1e-13)


# --------------------------------------------------------------------------------------------
# S1 flexible servo [3.5]
# --------------------------------------------------------------------------------------------


def test_s1_closed_form_and_general():
    """[3.5]: |x1 = x2| ≤ Fc/Kc = 5e-4/5e-4 = 1 rad, x3 = x4 = 0."""
    cf = E.flexible_servo_set(5e-4, 5e-4)
    ge = E.compute_equilibria(servo_loop())
    assert cf.bound == 1.0  # exact arithmetic: 5e-4/5e-4
    # the general one solves a 5×4 least-squares system with entries up to K/Jm ≈ 18:
    # rounding ~1e-15 relative, 1e-12 is a safe margin
    assert ge.bound == pytest.approx(1.0, rel=1e-12)
    assert len(ge.pieces) == 1 and ge.pieces[0].kind == "segment"
    ends = np.sort(np.asarray(ge.pieces[0].points), axis=0)
    np.testing.assert_allclose(ends, [[-1, -1, 0, 0], [1, 1, 0, 0]], atol=1e-12)
    assert ge.contains([0.3, 0.3, 0, 0], tol=1e-9) and cf.contains([0.3, 0.3, 0, 0])
    assert not ge.contains([0.3, 0.2, 0, 0], tol=1e-3)  # spring not relaxed: distance 0.0707
    assert not cf.contains([1.1, 1.1, 0, 0], tol=1e-3)  # beyond Fc/Kc
    assert cf.distance([1.1, 1.1, 0, 0]) == pytest.approx(0.1 * math.sqrt(2), rel=1e-12)


def test_s1_uncontrolled_is_unbounded():
    """Kc = 0: no position feedback, A singular — every x1 = x2 is an equilibrium (F = 0)."""
    es = E.compute_equilibria(servo_loop(Kc=0.0))
    assert not es.bounded and es.bound == math.inf
    assert es.contains([5.0, 5.0, 0, 0]) and not es.contains([5.0, 4.0, 0, 0], tol=1e-3)


# --------------------------------------------------------------------------------------------
# S2 Furuta pendulum (observer-based output feedback, no compensation) [3.10]–[3.13]
# --------------------------------------------------------------------------------------------


def _furuta(omega=6.0, zeta=0.7):
    """Printed A of SPEC §6 (Table 3.2), ω pole placement [3.14]–[3.15], K from the arm angle."""
    I0, L0, J1, m1, l1, g, D = 0.026, 0.25, 0.0062, 0.207, 0.3, 9.8, 0.08
    D0 = I0 * (J1 + m1 * l1**2) + J1 * m1 * L0**2
    A = np.array([[0, 1, 0, 0], [0, -D * (J1 + m1 * l1**2) / D0, -m1**2 * l1**2 * L0 * g / D0, 0],
                  [0, 0, 0, 1], [0, 0, (I0 + m1 * L0**2) * m1 * l1 * g / D0, 0]])
    B = np.array([[0], [(J1 + m1 * l1**2) / D0], [0], [-m1 * l1 * L0 / D0]])

    def pair(w):
        return [complex(-zeta * w, w * math.sqrt(1 - zeta**2)),
                complex(-zeta * w, -w * math.sqrt(1 - zeta**2))]

    N = -place_poles(A, B, pair(omega) + pair(1.5 * omega)).gain_matrix
    C = np.array([[1.0, 0, 0, 0]])
    K = place_poles(A.T, C.T, pair(2 * omega) + pair(3 * omega)).gain_matrix.T
    return A, B, C, N, K


def test_s2_furuta_closed_form_vs_general():
    A, B, C, N, K = _furuta()
    Fs = 0.54
    cf = E.observer_feedback_set(A, B, C, N, K, Fs, E=[0, 1, 0, 0])
    Acl = np.block([[A, B @ N], [K @ C, A + B @ N - K @ C]])
    b = np.concatenate([B.ravel(), np.zeros(4)])
    ge = E.compute_equilibria(make_loop(A=Acl, b=b, c=np.r_[0, 1, 0, 0, np.zeros(4)],
                                        friction=np.array([[1, 0.385, Fs, 0.075, 1, 0]] * 2)))
    # two routes (e/x̂ decomposition vs SVD of the 9×8 stacked system); A_cl has entries ~1e3
    # and condition ~1e6, so agreement to ~1e-10 relative is what rounding allows
    assert ge.bound == pytest.approx(cf.bound, rel=1e-9)
    zc = np.sort(np.asarray(cf.pieces[0].points), axis=0)
    zg = np.sort(np.asarray(ge.pieces[0].points), axis=0)
    np.testing.assert_allclose(zg, zc, rtol=1e-9, atol=1e-9 * np.abs(zc).max())
    # at the end of the set the stick condition [3.9] is active: Fex = (a23/b2) x3 + u = ±Fs
    for z in cf.pieces[0].points:
        x, xh = z[:4], z[4:]
        assert x[1] == pytest.approx(0, abs=1e-12) and x[3] == pytest.approx(0, abs=1e-12)
        Fex = A[1, 2] / B[1, 0] * x[2] + float((N @ xh)[0])
        assert abs(Fex) == pytest.approx(Fs, rel=1e-12)


# --------------------------------------------------------------------------------------------
# S3 rotating arm (Table 4.1) [4.12]–[4.13]
# --------------------------------------------------------------------------------------------

S3_CASES = {
    # SPEC §7.3: controller −10±4i, observer −12±4i, "no limit cycling"
    "no-limit-cycle": ([-3.016, -0.449], [21.2677, 101.8901]),
    # SPEC §7.3: first pole set
    "first-pole-set": ([-0.26, -0.06], [2.3077, 1.4793]),
}


def _s3_reference(N, L):
    """Independent: x̂2 interval ends from k w = (Fs − Fc)(1 − exp(−(w/vs)²)) by bisection.

    For w > 0, G(w) = k w + g(w) ≤ Fs ⇔ h(w) := k w − (Fs − Fc)(1 − e^{−(w/vs)²}) ≤ 0; h is
    positive near 0 (h ≈ k w), dips below 0 once, and grows like k w: two roots w1 < w2.
    G ≥ −Fs always holds (G > 0). x1 = c1·x̂2 with c1 of [4.12].
    """
    (n1, n2), (l1, l2) = N, L
    k = J41 * l2 / l1 + FV41
    h = lambda w: k * w - (FS41 - FC41) * (1 - math.exp(-((w / VS41) ** 2)))  # noqa: E731
    grid = np.linspace(1e-6, 2.0, 20001)
    vals = np.array([h(w) for w in grid])
    i_min = int(np.argmin(vals))
    assert vals[i_min] < 0
    w1 = bisect(h, 1e-9, grid[i_min])
    w2 = bisect(h, grid[i_min], 2.0)
    c1 = (J41 * l2 + FV41 * l1 - n2 * l1 - n1) / (n1 * l1)
    return w1, w2, c1


@pytest.mark.parametrize("case", sorted(S3_CASES))
def test_s3_closed_form_vs_independent_and_general(case):
    N, L = S3_CASES[case]
    w1, w2, c1 = _s3_reference(N, L)
    cf = E.full_order_observer_set(J41, FV41, N, L, T41, FS41)
    ge = E.compute_equilibria(arm_observer_loop(N, L))
    for es in (cf, ge):
        # pieces: the origin (x̂2 = 0, F̂(0) = 0) and the mirror pair x̂2 ∈ ±[w1, w2]
        assert len(es.pieces) == 3
        curves = sorted((p for p in es.pieces if p.kind == "curve"), key=lambda p: p.params[0])
        assert len(curves) == 2
        # root ends: bisection to 2^-200 and brentq to 1e-15 relative; the general route adds
        # the rounding of the 5×4 SVD solve (entries ≤ 1e2): 1e-10 relative is safe
        np.testing.assert_allclose([curves[1].params.min(), curves[1].params.max()], [w1, w2],
                                   rtol=1e-10)
        np.testing.assert_allclose([curves[0].params.min(), curves[0].params.max()], [-w2, -w1],
                                   rtol=1e-10)
        assert es.bound == pytest.approx(abs(c1) * w2, rel=1e-10)
        assert es.contains([0, 0, 0, 0])
    # the general set's states on the curve follow [4.12] exactly: x2 = 0, x1 = c1 x̂2, x̂1 = c2 x̂2
    (n1, n2), (l1, l2) = N, L
    c2 = (J41 * l2 + FV41 * l1 - n2 * l1) / (n1 * l1)
    for p in ge.pieces:
        Z = np.asarray(p.points)
        np.testing.assert_allclose(Z[:, 0], c1 * Z[:, 3], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(Z[:, 2], c2 * Z[:, 3], rtol=1e-10, atol=1e-14)
        np.testing.assert_allclose(Z[:, 1], 0.0, atol=1e-12)
    # a point strictly inside the gap (0, w1) is not an equilibrium; one inside [w1, w2] is
    w_in, w_gap = 0.5 * (w1 + w2), 0.5 * w1
    z_in = np.array([c1 * w_in, 0, c2 * w_in, w_in])
    z_gap = np.array([c1 * w_gap, 0, c2 * w_gap, w_gap])
    assert cf.contains(z_in, 1e-9) and ge.contains(z_in, 1e-9)
    assert not ge.contains(z_gap, 1e-3 * w_gap)


def test_s3_no_limit_cycle_case_values():
    """Record the exact set of SPEC §7.3's no-limit-cycle gains (from the independent route):
    x̂2 ∈ {0} ∪ ±[0.058569, 0.413988] rad/s, |x1| ≤ 0.107941 rad."""
    w1, w2, c1 = _s3_reference(*S3_CASES["no-limit-cycle"])
    es = E.full_order_observer_set(J41, FV41, *S3_CASES["no-limit-cycle"], T41, FS41)
    assert (round(w1, 6), round(w2, 6)) == (0.058569, 0.413988)
    assert es.bound == pytest.approx(0.107941, abs=5e-7)  # 6 printed digits


# --------------------------------------------------------------------------------------------
# S4 reduced-order observer (Table 5.1, thesis §5.4–5.5) [5.14]–[5.18]
# --------------------------------------------------------------------------------------------
D55 = E.THESIS_5_5
REST51 = (-0.5123, 0.5735)


def test_s4_critical_gains_match_spec():
    """SPEC §3: Lc⁺ = 94.4, Lc⁻ = 55.07 (printed to 0.1 and 0.01)."""
    lcp, lcm = E.s4_critical_gains()
    assert lcp == pytest.approx(94.4, abs=0.05)
    assert lcm == pytest.approx(55.07, abs=0.01)


@pytest.mark.parametrize("L", [20.0, 40.0, 60.0, 95.0])
@pytest.mark.parametrize("r", [0.0, 1.0])
def test_s4_closed_form_vs_general(L, r):
    cf = E.reduced_order_observer_set(D55["J"], D55["Fv"], L, D55["n1"], D55["n2"], T51_COMP,
                                      REST51, r=r)
    ge = E.compute_equilibria(s4_loop(L, r))
    # same inclusion solved from [5.17] vs from the 4×3 linear solve: 1e-10 relative / 1e-12 abs
    np.testing.assert_allclose(ge.position, cf.position, rtol=1e-10, atol=1e-12)
    assert ge.bound == pytest.approx(cf.bound, rel=1e-10, abs=1e-12)


def test_s4_without_compensation_exact():
    """r = 0: x2 ∈ [−Fs⁻, Fs⁺]/(Fv + LJ), q = −((Fv + LJ + n2)/n1)·x2 ([5.17] with r = 0)."""
    J, Fv, n1, n2, L = D55["J"], D55["Fv"], D55["n1"], D55["n2"], 40.0
    a = Fv + L * J
    coef = (Fv + L * J + n2) / n1
    es = E.reduced_order_observer_set(J, Fv, L, n1, n2, T51_COMP, REST51, r=0.0)
    np.testing.assert_allclose(es.position, [-coef * 0.5735 / a, coef * 0.5123 / a], rtol=1e-14)


def test_s4_compensated_bounds_by_bisection():
    """L = 40 < Lc⁻ < Lc⁺, r = 1: each branch ends where (Fv + LJ)|x| + g±(|x|) = Fs±.

    f(x) = (Fv + LJ) x + g(x) − Fs is convex for δ = 1 with f(0) = 0 and f'(0) = Fv + LJ + λ < 0,
    so it has exactly one positive root (bisection on [1e-9, 1])."""
    J, Fv, n1, n2, L = D55["J"], D55["Fv"], D55["n1"], D55["n2"], 40.0
    a = Fv + L * J
    xp = bisect(lambda x: a * x + branch_force(T51_COMP[0], x) - 0.5735, 1e-9, 1.0)
    xm = bisect(lambda x: a * x + branch_force(T51_COMP[1], x) - 0.5123, 1e-9, 1.0)
    coef = (Fv + L * J + n2) / n1
    es = E.reduced_order_observer_set(J, Fv, L, n1, n2, T51_COMP, REST51, r=1.0)
    np.testing.assert_allclose(es.position, [-coef * xp, coef * xm], rtol=1e-11)


def test_s4_bound_vs_L_vanishes_at_critical_gains():
    """Figure 5.4 (SPEC §7.5): with compensation the q̂̇ < 0 branch vanishes at Lc⁻ and the
    q̂̇ > 0 branch at Lc⁺; without compensation the bound stays ≈ Fs/n1 (does not vanish)."""
    lcp, lcm = E.s4_critical_gains()
    Ls = [20.0, 40.0, lcm - 1.0, lcm + 1.0, 80.0, lcp - 1.0, lcp + 0.5, 120.0]
    with_c = E.s4_bound_vs_L(Ls, r=1.0)
    without = E.s4_bound_vs_L(Ls, r=0.0)
    bp, bm = with_c["bound_plus"], with_c["bound_minus"]
    assert np.all(bp[:6] > 0) and np.all(bp[6:] == 0)
    assert np.all(bm[:3] > 0) and np.all(bm[3:] == 0)
    assert np.all(np.diff(bp[:6]) < 0)  # shrinks monotonically towards Lc⁺
    np.testing.assert_allclose(with_c["bound"], np.maximum(bp, bm), rtol=0)
    # without compensation: bound = (Fv + LJ + n2)/n1 · Fs⁺/(Fv + LJ) (exact, [5.17] r = 0)
    J, Fv, n1, n2 = D55["J"], D55["Fv"], D55["n1"], D55["n2"]
    a = Fv + np.array(Ls) * J
    np.testing.assert_allclose(without["bound"], (a + n2) / n1 * 0.5735 / a, rtol=1e-13)


def test_s4_bound_near_lc_plus_asymptotic():
    """Just below Lc⁺: with a' = Fv + LJ + λ⁺ < 0 small, the root of a'x + (Fs−Fc)(e^{−u}−1+u) = 0
    (u = x/vs) is x ≈ 2 vs²|a'|/(Fs − Fc)·(1 + u/3): first-order formula accurate to ~u/3 ≈ 1e-4."""
    lcp, _ = E.s4_critical_gains()
    L = lcp - 0.01
    J, Fv, n1, n2 = D55["J"], D55["Fv"], D55["n1"], D55["n2"]
    lam = E.min_branch_slope(T51_COMP[0])
    ap = Fv + L * J + lam
    x_asym = 2 * 0.0688**2 * abs(ap) / (0.5735 - 0.3990)
    res = E.s4_bound_vs_L([L], r=1.0)
    assert res["bound_plus"][0] == pytest.approx((Fv + L * J + n2) / n1 * x_asym, rel=1e-3)


# --------------------------------------------------------------------------------------------
# S5 SPR design (Table 6.1) and its uncompensated loop
# --------------------------------------------------------------------------------------------


def test_s5_compensated_only_origin():
    """Nominal design k = 98, l1 = 100, l2 = 80, N = [−8, −0.9] (SPEC §4, SPR): the general
    inclusion has the single equilibrium 0 — zero steady-state error (Theorem 6.4.2)."""
    ge = E.compute_equilibria(s5_loop())
    assert len(ge.pieces) == 1 and ge.pieces[0].kind == "point"
    np.testing.assert_allclose(ge.pieces[0].points[0], 0.0, atol=1e-15)
    assert ge.bound == 0.0
    assert E.spr_design_set(2).bound == 0.0


def test_s5_uncompensated_segment():
    """s = 0: e1 = −F/(J l2 + Fv l1), x1 = −F (n1 + (n2 − Fv) l1 − J l2)/(n1 (J l2 + Fv l1))
    (hand derivation from ė = (A − LC)e − BF, x̂' = (A + BN)x̂ + LCe). The bound 0.771 rad is
    consistent with the experiment's error above 0.29 rad (SPEC §7.6)."""
    J, Fv, (l1, l2), (n1, n2) = 0.026, 0.079, (100.0, 80.0), (-8.0, -0.9)
    per_F = -(n1 + (n2 - Fv) * l1 - J * l2) / (n1 * (J * l2 + Fv * l1))
    ref = sorted([per_F * -0.51, per_F * 0.57])
    ge = E.compute_equilibria(s5_loop(compensate=False))
    A = np.array([[0, 1], [0, -Fv / J]])
    cf = E.observer_feedback_set(A, [0, 1 / J], [[1, 0]], [n1, n2], [l1, l2], (-0.51, 0.57),
                                 structure="S5 (s = 0)")
    np.testing.assert_allclose(ge.position, ref, rtol=1e-12)
    np.testing.assert_allclose(cf.position, ref, rtol=1e-12)
    assert ge.bound > 0.29


def test_s5_erratum_l1_below_k_gives_nonzero_set():
    """SPEC §4 erratum: with l1 < k (not SPR) the w ≠ 0 branch may carry equilibria.
    At w > 0 the rest balance is F = F̂(w) + w (J l2 + Fv l1)/(l1 − k): with k = 120, l1 = 100
    the slope is negative, so F ≤ Fs⁺ holds for some w > 0 — a nonzero equilibrium exists."""
    ge = E.compute_equilibria(s5_loop(k=120.0))
    assert ge.bound > 0.0


# --------------------------------------------------------------------------------------------
# S6 PD + scaled compensation [7.12]
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("alpha, Kp, Kd, half", [
    (0.8, 0.1, 0.1, 0.2 * FS41 / 0.1),  # undercompensated: (1 − α)Fs/Kp = 1.001 rad
    (1.2, 1.0, 0.8, 0.2 * FS41 / 1.0),  # overcompensated: (α − 1)Fs/Kp = 0.1001 rad
])
def test_s6_closed_form_and_general(alpha, Kp, Kd, half):
    cf = E.pd_compensation_set(Kp, alpha, FS41)
    ge = E.compute_equilibria(s6_loop(Kp, Kd, alpha))
    # closed form: two multiplications; general: 3×2 SVD solve — rounding only (1e-13)
    assert cf.bound == pytest.approx(half, rel=1e-13)
    assert ge.bound == pytest.approx(half, rel=1e-13)
    np.testing.assert_allclose(ge.position, (-half, half), rtol=1e-13)
    assert ge.contains([0.5 * half, 0.0]) and not ge.contains([1.01 * half, 0.0], tol=1e-6)
    assert not ge.contains([0.0, 1e-3], tol=1e-6)


# --------------------------------------------------------------------------------------------
# value-type behaviour, report
# --------------------------------------------------------------------------------------------


def test_to_dict_is_json_and_report():
    ge = E.compute_equilibria(arm_observer_loop(*S3_CASES["no-limit-cycle"]))
    d = json.loads(json.dumps(ge.to_dict()))
    assert d["n_pieces"] == 3 and d["bound"] == pytest.approx(ge.bound)
    rep = E.steady_state_report(arm_observer_loop(*S3_CASES["no-limit-cycle"]))
    json.dumps(rep)
    assert rep["equilibrium_bound"] == pytest.approx(ge.bound, rel=1e-14)
    assert E.steady_state_bound(s6_loop(0.1, 0.1, 0.8)) == pytest.approx(1.001, rel=1e-13)


def test_sample_and_extremes():
    es = E.full_order_observer_set(J41, FV41, *S3_CASES["no-limit-cycle"], T41, FS41)
    pts = es.sample(10, rng=1)
    assert pts.shape == (10, 4)
    # sampled states lie on the set (curve samples are interpolated between dense samples)
    assert max(es.distance(p) for p in pts) < 1e-6
    lo, hi = es.position
    np.testing.assert_allclose([pts[0, 0], pts[1, 0]], [lo, hi], rtol=1e-12)


def test_setpoint_shifts_error_interval():
    es = E.compute_equilibria(s6_loop(0.1, 0.1, 0.8), setpoint=0.5)
    np.testing.assert_allclose(es.error_interval, (-1.001 - 0.5, 1.001 - 0.5), rtol=1e-13)
    assert es.bound == pytest.approx(1.501, rel=1e-13)


# --------------------------------------------------------------------------------------------
# perturbation test of local stability (thesis §3.2.2)
# --------------------------------------------------------------------------------------------


def _fake_simulator(returns: bool):
    """Stand-in for simulate(): exponentially back onto the nearest set point, or away."""

    def sim(loop, z0, t_end, method="exact", **kw):
        es = E.compute_equilibria(loop)
        t = np.linspace(0, t_end, 401)
        z0 = np.asarray(z0, float)
        # nearest point of a segment set
        P = np.asarray(es.pieces[0].points)
        d = P[1] - P[0]
        target = P[0] + np.clip((z0 - P[0]) @ d / (d @ d), 0, 1) * d
        if returns:
            z = target + np.exp(-t / 0.5)[:, None] * (z0 - target)[None, :]
            z[-50:] = target
        else:
            z = target + np.exp(t / 2)[:, None] * (z0 - target)[None, :]
        return SimpleNamespace(t=t, z=z, final_state=z[-1], status="ok")

    return sim


def test_perturbation_bookkeeping_with_stand_in_simulator():
    loop = s6_loop(0.1, 0.1, 0.8)
    st = E.perturbation_stability(loop, n_points=5, radius=1e-2, t_end=10.0, tol=1e-9, seed=3,
                                  simulate_fn=_fake_simulator(True))
    assert st.classification == "attracting" and st.n_returned == 5
    assert st.initial_states.shape == (5, 2)
    np.testing.assert_allclose(np.linalg.norm(st.initial_states - st.base_points, axis=1), 1e-2,
                               rtol=1e-12)
    json.dumps(st.to_dict())
    st2 = E.perturbation_stability(loop, n_points=3, radius=1e-2, t_end=10.0,
                                   simulate_fn=_fake_simulator(False))
    assert st2.classification == "unstable" and st2.n_escaped == 3


def test_perturbation_with_simulator():
    """Undercompensated S6 (α = 0.8, Kp = Kd = 0.1): an attracting set (SPEC §7.7)."""
    from workbench.verify.simulation import simulator as sim
    from workbench.verify.simulation import loop as cl
    loop = cl.ClosedLoop(A=s6_loop(0.1, 0.1, 0.8).A, b=np.array([0, 1 / J41]),
                         c=np.array([0, 1.0]), friction=T41, d=np.zeros(2), g=np.zeros(2),
                         h=np.zeros(2), compensation=T41, comp_scale=0.8, merged=True,
                         position_index=0, state_names=("x", "xdot"))
    st = E.perturbation_stability(loop, n_points=4, radius=0.05, t_end=60.0, tol=1e-6, seed=0,
                                  simulate_fn=sim.simulate)
    assert st.classification == "attracting", st.to_dict()


# --------------------------------------------------------------------------------------------
# integration: loops assembled from the built-in scenarios (workbench.verify.simulation.assemble)
# --------------------------------------------------------------------------------------------


def _scenario_loop(name, **overrides):
    from workbench.models import scenario as scen
    from workbench.verify.simulation import assemble as asm
    rs = scen.get_scenario(name).resolve(overrides)
    return rs, asm.closed_loop(rs)


def test_scenario_servo_matches_3_5():
    """thesis-3.2-flexible-servo (Kc = 5e-4, Fc = 5e-4): [3.5] bound Fc/Kc = 1 rad."""
    _, loop = _scenario_loop("thesis-3.2-flexible-servo")
    assert E.compute_equilibria(loop).bound == pytest.approx(1.0, rel=1e-12)


def test_scenario_arm_s3_matches_4_12():
    """thesis-4.4 with the no-limit-cycle poles (−10±4i, −12±4i): the assembled loop and [4.13]
    with the scenario's own gains agree (same inclusion; 1e-10 as in the hand-built test)."""
    rs, loop = _scenario_loop("thesis-4.4-rotating-arm", pc_re=-10.0, pc_im=4.0, po_re=-12.0,
                              po_im=4.0)
    N = np.asarray(rs.gains["N"], float).ravel()
    L = np.asarray(rs.gains["L"], float).ravel()
    cf = E.full_order_observer_set(J41, FV41, N, L, loop.compensation,
                                   E.rest_interval_from_kernel(loop.friction))
    ge = E.compute_equilibria(loop)
    assert ge.bound == pytest.approx(cf.bound, rel=1e-10)
    np.testing.assert_allclose(ge.piece_intervals, cf.piece_intervals, rtol=1e-10, atol=1e-12)


def test_scenario_s5_and_s6():
    """thesis-6.5 nominal design: zero error (Theorem 6.4.2); thesis-7.5 defaults
    (α = 1.2, Kp = 1): [7.12] half-width (α − 1)Fs/Kp = 0.1001 rad."""
    _, loop5 = _scenario_loop("thesis-6.5-rotating-arm")
    assert E.compute_equilibria(loop5).bound == 0.0
    rs, loop6 = _scenario_loop("thesis-7.5-inexact")
    a, Kp = float(rs.gains["alpha"]), float(rs.gains["Kp"])
    ref = E.pd_compensation_set(Kp, a, E.rest_interval_from_kernel(loop6.friction)).bound
    assert E.compute_equilibria(loop6).bound == pytest.approx(ref, rel=1e-13)


def test_scenario_s4_matches_5_17():
    """thesis-5.5 at L = 40 (z = [q, q̇, q̂̇] there, [q, q̂̇, e] in the closed form): same set."""
    rs, loop = _scenario_loop("thesis-5.5-reduced-order", L=40.0)
    g = rs.gains
    cf = E.reduced_order_observer_set(D55["J"], float(g["Fv_obs"]), float(g["L"]),
                                      float(g["n1"]), float(g["n2"]), loop.compensation,
                                      E.rest_interval_from_kernel(loop.friction),
                                      r=float(g["r"]))
    ge = E.compute_equilibria(loop)
    np.testing.assert_allclose(ge.position, cf.position, rtol=1e-10)


# --------------------------------------------------------------------------------------------
# S3 "no-limit-cycle" gains: the isolated origin of the set is not attracting
# --------------------------------------------------------------------------------------------
Z0_CYCLE = [-0.01395163, -0.01036957, -0.00602635, 0.00784265]  # origin + 0.02 perturbation


def _independent_s3_filippov(N, L, z0, t_end):
    """Independent event-driven Filippov integration of S3 (solve_ivp, rtol 1e-11): modes slip±
    and stick (x2 = 0 while |u| ≤ Fs, u = N x̂ + F̂(x̂2) = Fex [3.9]); F̂ switches at x̂2 = 0,
    where the observer field is continuous (transversal crossing, [4.19])."""
    from scipy.integrate import solve_ivp

    (n1, n2), (l1, l2) = N, L
    g = lambda s: FC41 + (FS41 - FC41) * math.exp(-((s / VS41) ** 2))  # noqa: E731

    def u_of(z, sh):
        return n1 * z[2] + n2 * z[3] + sh * g(abs(z[3]))

    def rhs(t, z, mode, sh):
        u = u_of(z, sh)
        e = z[0] - z[2]
        dx2 = 0.0 if mode == 0 else (-FV41 * z[1] + u - mode * g(abs(z[1]))) / J41
        return [0.0 if mode == 0 else z[1], dx2, z[3] + l1 * e,
                (-FV41 * z[3] + n1 * z[2] + n2 * z[3]) / J41 + l2 * e]

    z, t = np.array(z0, float), 0.0
    sh, mode = int(np.sign(z[3])), int(np.sign(z[1]))
    ts, zs = [0.0], [z.copy()]
    while t < t_end:
        def ev_w(t, z, *a):
            return z[3]
        ev_w.terminal, ev_w.direction = True, -sh
        evs = [ev_w]
        if mode:
            def ev_v(t, z, *a):
                return z[1]
            ev_v.terminal, ev_v.direction = True, -mode
            evs.append(ev_v)
        else:
            def ev_hi(t, z, *a):
                return u_of(z, sh) - FS41

            def ev_lo(t, z, *a):
                return u_of(z, sh) + FS41
            ev_hi.terminal, ev_hi.direction = True, 1
            ev_lo.terminal, ev_lo.direction = True, -1
            evs += [ev_hi, ev_lo]
        sol = solve_ivp(rhs, (t, t_end), z, args=(mode, sh), events=evs, rtol=1e-11,
                        atol=1e-13, max_step=0.01)
        ts += list(sol.t[1:])
        zs += list(sol.y.T[1:])
        t, z = sol.t[-1], sol.y[:, -1].copy()
        if sol.status != 1:
            break
        k = next(i for i, te in enumerate(sol.t_events) if len(te))
        if k == 0:
            sh, z[3] = -sh, 0.0
            if mode == 0 and abs(u_of(z, sh)) > FS41:
                mode = int(np.sign(u_of(z, sh)))
        elif mode:
            z[1] = 0.0
            mode = 0 if abs(u_of(z, sh)) <= FS41 else int(np.sign(u_of(z, sh)))
        else:
            mode = int(np.sign(u_of(z, sh)))
    return SimpleNamespace(t=np.array(ts), z=np.array(zs))


def test_s3_no_limit_cycle_gains_have_a_small_cycle_at_the_origin():
    """Perturbing the isolated origin of the S3 set ({0} ∪ ±curves, SPEC §7.3 no-limit-cycle
    gains) by 0.02 leads to a sustained pure-slip cycle, both in an independent solve_ivp
    Filippov integration and in simulate(): period 0.61044 s, velocity amplitude 0.288 rad/s,
    position amplitude 0.0297 rad. The two integrations agree to ~1e-5 relative in period
    (event location tolerances ~1e-11 s accumulated over the run; 1e-4 allowed)."""
    from workbench.verify.simulation import checks as C

    N, L = S3_CASES["no-limit-cycle"]
    ref = C.detect_oscillation(_independent_s3_filippov(N, L, Z0_CYCLE, 20.0), section=1,
                               position_index=0)
    assert ref.oscillating and ref.periodic, ref.reason
    assert ref.period == pytest.approx(0.61044, rel=1e-4)
    from workbench.verify.simulation import simulator as sim
    loop = arm_observer_loop(N, L)
    tr = sim.simulate(loop, Z0_CYCLE, 20.0)
    got = C.detect_oscillation(tr, section=loop.c, position_index=0)
    assert got.oscillating
    assert got.period == pytest.approx(ref.period, rel=1e-4)
    assert got.amplitude == pytest.approx(ref.amplitude, rel=1e-3)  # sampled peaks
    assert got.position_amplitude == pytest.approx(ref.position_amplitude, rel=1e-3)
    # the perturbation study therefore calls the set unstable, through its origin piece
    es = E.compute_equilibria(loop)
    st = E.perturbation_stability(loop, es, n_points=6, radius=0.02, t_end=30.0, tol=1e-6,
                                  seed=0, simulate_fn=sim.simulate)
    origin = next(i for i, p in enumerate(es.pieces) if p.kind == "point")
    assert st.classification == "unstable"
    assert st.by_piece()[origin]["escaped"] >= 1
    curves = [i for i, p in enumerate(es.pieces) if p.kind == "curve"]
    assert all(st.by_piece().get(i, {"escaped": 0})["escaped"] == 0 for i in curves)


# --------------------------------------------------------------------------------------------
# property: every reported state satisfies the inclusion (independent of how it was computed)
# --------------------------------------------------------------------------------------------


def _static_comp_loop():
    """S3 variant with F̂ always at its rest value: g = 0, F̂ = clip(N x̂, ±Fs) (w ≡ 0 branch:
    unsaturated and saturated pieces, segments in (F, F̂))."""
    N, L = S3_CASES["no-limit-cycle"]
    lp = arm_observer_loop(N, L)
    return make_loop(A=lp.A, b=lp.b, c=lp.c, friction=T41, d=lp.d, g=np.zeros(4),
                     h=np.array([0, 0, N[0], N[1]]), compensation=T41, comp_scale=1.0)


def _inclusion_residual(loop, z):
    """max(|c z|, ‖A z − b F + s d F̂‖/‖A‖) with F̂ from its definition and F the least-squares
    rest force, plus how far F is outside the rest interval."""
    A, b, c, d = (np.asarray(getattr(loop, k), float) for k in ("A", "b", "c", "d"))
    g, h = np.asarray(loop.g, float), np.asarray(loop.h, float)
    lo, hi = E.rest_interval_from_kernel(loop.friction)
    if loop.merged:
        Fh, s = 0.0, 0.0
        lo, hi = sorted(((1 - loop.comp_scale) * lo, (1 - loop.comp_scale) * hi))
    else:
        s = loop.comp_scale
        w = g @ z
        if abs(w) <= 1e-9 * (1 + np.abs(z).max()):
            clo, chi = E.rest_interval_from_kernel(loop.compensation)
            Fh = float(np.clip(h @ z, clo, chi))
        else:
            Fh = float(E.signed_force(loop.compensation, w))
    r = A @ z + s * d * Fh
    F = float(b @ r / (b @ b))
    res = np.linalg.norm(r - b * F) / np.linalg.norm(A)
    out = max(lo - F, F - hi, 0.0)
    return max(abs(c @ z), res), out


@pytest.mark.parametrize("name, loop", [
    ("S1", servo_loop()), ("S3a", arm_observer_loop(*S3_CASES["no-limit-cycle"])),
    ("S3b", arm_observer_loop(*S3_CASES["first-pole-set"])), ("S4", s4_loop(40.0)),
    ("S5", s5_loop(k=120.0)), ("S6", s6_loop(1.0, 0.8, 1.2)), ("static", _static_comp_loop()),
])
def test_every_reported_state_is_an_equilibrium(name, loop):
    """Sampled states (curve samples, segment/point vertices, random points) satisfy
    0 = A z − b F + s d F̂(·), c z = 0, F ∈ rest: residual ≤ 1e-9 (relative to ‖A‖; the curve
    points are exact evaluations, segments are linear in F) and F inside to 1e-9 N·m."""
    es = E.compute_equilibria(loop)
    pts = [p for piece in es.pieces for p in np.asarray(piece.points)]
    pts += list(es.sample(20, rng=0)) if all(p.kind != "curve" for p in es.pieces) else []
    scale = max(1.0, max(np.abs(p).max() for p in pts))
    for z in pts:
        res, out = _inclusion_residual(loop, np.asarray(z))
        assert res <= 1e-9 * scale and out <= 1e-9, (name, z, res, out)


def test_static_compensation_set_by_hand():
    """F̂ = clip(N x̂, ±Fs) with g = 0 (no velocity dependence). At rest the plant row gives
    N x̂ = F − F̂ =: Δ and the linear part [4.12] with F replaced by Δ: x̂2 = Δ/k, x1 = c1·Δ/k
    (k = J l2/l1 + Fv). Unsaturated F̂ = clip(Δ) = Δ ⇒ F̂ = F/2; saturation would need
    |Δ| ≥ Fs, i.e. |F| ≥ 2 Fs: impossible. So the set is one segment, |x1| ≤ |c1|·Fs/(2k)."""
    (n1, n2), (l1, l2) = S3_CASES["no-limit-cycle"]
    k = J41 * l2 / l1 + FV41
    c1 = (J41 * l2 + FV41 * l1 - n2 * l1 - n1) / (n1 * l1)
    es = E.compute_equilibria(_static_comp_loop())
    assert [p.kind for p in es.pieces] == ["segment"]
    # linear algebra only: rounding of the 5×4 solve, 1e-12
    assert es.bound == pytest.approx(abs(c1) * FS41 / (2 * k), rel=1e-12)
    np.testing.assert_allclose(es.pieces[0].comp_force, (-FS41 / 2, FS41 / 2), rtol=1e-12)
