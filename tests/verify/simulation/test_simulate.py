"""Tests of the exact Filippov simulator (workbench.verify.simulation.simulator) and its value types.

The closed loops are built by hand here (ARCHITECTURE.md ``ClosedLoop`` contract, SPEC §3):
S3 rotating arm (Table 4.1), S5 design loop (Table 6.1), S6 merged PD + scaled compensation,
1-DOF bodies.  Friction kernel params rows: KIND, FC, FS, VS, DELTA, FV.
"""
from __future__ import annotations

import time

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from workbench.verify.simulation.loop import ClosedLoop, mode_name
from workbench.verify.simulation.simulator import flow, simulate
from workbench.verify.simulation.trajectory import EVENT_KINDS

# --- Table 4.1 rotating arm ------------------------------------------------------------------
J, FV, FC, FS, VS = 0.0260, 0.0710, 0.4195, 0.5005, 0.15
LAW41 = np.array([[1, FC, FS, VS, 2, 0], [1, FC, FS, VS, 2, 0]], dtype=float)
# --- Table 6.1 (asymmetric, δ = 1; + branch carries the extra viscous 0.082 − 0.079) ---------
LAW61 = np.array([[1, 0.39, 0.57, 0.07, 1, 0.003], [1, 0.38, 0.51, 0.08, 1, 0.0]])


def arm(fv=FV, j=J):
    return np.array([[0, 1], [0, -fv / j]]), np.array([0, 1 / j]), np.array([1.0, 0])


def s3(N=(-0.26, -0.06), L=(2.3077, 1.4793), s=1.0):
    A, B, C = arm()
    N, L = np.array(N, float), np.array(L, float)
    Az = np.block([[A, np.outer(B, N)], [np.outer(L, C), A - np.outer(L, C) + np.outer(B, N)]])
    b = np.r_[B, 0, 0]
    return ClosedLoop(Az, b, np.array([0, 1.0, 0, 0]), LAW41, d=b.copy(),
                      g=np.array([0, 0, 0, 1.0]), h=np.zeros(4), compensation=LAW41,
                      comp_scale=s, position_index=0, state_names=("x1", "x2", "xh1", "xh2"))


def s3r(r, alpha=1.2):
    """§4.5 / §7.4 parametrisation: controller poles at distance r, observer α times faster."""
    N = (-J * r * r, FV - J * r)
    L = (alpha * r - FV / J, alpha ** 2 * r * r - (alpha * r - FV / J) * FV / J)
    return s3(N=N, L=L)


def s5(N=(-8.0, -0.9), L=(100.0, 80.0), k=98.0, s=1.0):
    A, B, C = arm(fv=0.079, j=0.026)
    N, L = np.array(N), np.array(L)
    Az = np.block([[A, np.outer(B, N)], [np.outer(L, C), A + np.outer(B, N) - np.outer(L, C)]])
    b = np.r_[B, 0, 0]
    return ClosedLoop(Az, b, np.array([0, 1.0, 0, 0]), LAW61, d=b.copy(),
                      g=np.array([k, 0, -k, 1.0]), h=np.r_[0, 0, N], compensation=LAW61,
                      comp_scale=s, position_index=0)


def s6(alpha, Kp, Kd):
    A = np.array([[0, 1], [-Kp / J, -(Kd + FV) / J]])
    return ClosedLoop(A, np.array([0, 1 / J]), np.array([0, 1.0]), LAW41,
                      compensation=LAW41, comp_scale=alpha, merged=True)


def pushed_body(u, law=LAW41):
    """1-DOF body J v' = u − Fv v − F(v), the constant push u carried as a state."""
    A = np.array([[0, 1, 0], [0, -FV / J, 1 / J], [0, 0, 0]])
    return ClosedLoop(A, np.array([0, 1 / J, 0]), np.array([0, 1.0, 0]), law), np.array([0, 0, u])


def fd_jacobian(loop, z0, T, delta=1e-6, **kw):
    n = len(z0)
    P = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = delta * max(1.0, abs(z0[j]))
        zp = flow(loop, z0 + e, T, sensitivity=False, **kw)[0]
        zm = flow(loop, z0 - e, T, sensitivity=False, **kw)[0]
        P[:, j] = (zp - zm) / (2 * e[j])
    return P


# =============================================================================================
# ClosedLoop
# =============================================================================================
def test_closed_loop_validation():
    with pytest.raises(ValueError, match="c·b > 0"):
        ClosedLoop(np.eye(2), np.array([0, -1.0]), np.array([0, 1.0]), LAW41)
    with pytest.raises(ValueError, match="square"):
        ClosedLoop(np.ones((2, 3)), np.array([0, 1.0]), np.array([0, 1.0]), LAW41)
    with pytest.raises(ValueError, match=r"\(2, 6\)"):
        ClosedLoop(np.eye(2), np.array([0, 1.0]), np.array([0, 1.0]), LAW41[:, :5])
    with pytest.raises(ValueError, match="KIND"):
        bad = LAW41.copy()
        bad[0, 0] = 7
        ClosedLoop(np.eye(2), np.array([0, 1.0]), np.array([0, 1.0]), bad)
    with pytest.raises(ValueError, match="compensation"):
        ClosedLoop(np.eye(2), np.array([0, 1.0]), np.array([0, 1.0]), LAW41, comp_scale=1.0)
    with pytest.raises(ValueError, match="state_names"):
        ClosedLoop(np.eye(2), np.array([0, 1.0]), np.array([0, 1.0]), LAW41, state_names=("a",))
    loop = s3()
    with pytest.raises(Exception):
        loop.comp_scale = 2.0              # frozen
    assert not loop.A.flags.writeable
    assert loop.nz == 4 and loop.has_compensation
    assert loop == s3() and loop != s3(s=0.5)
    d = loop.describe()
    assert d["rest_interval"] == [-FS, FS] and d["rest_repulsive"] is False
    # merged S6: the convexified rest set (1 − s)·[−Fs, Fs], ends flipped for s > 1
    assert np.allclose(s6(0.8, 0.1, 0.1).rest_interval(), (-0.2 * FS, 0.2 * FS))
    lo, hi, rep = s6(1.2, 1, 0.8).stick_interval()
    assert rep and np.isclose(lo, -0.2 * FS) and np.isclose(hi, 0.2 * FS)
    assert mode_name(11) == "slip+/comp+" and mode_name(0) == "stick"


def test_vector_field_and_jacobian():
    loop = s3()
    z = np.array([0.3, 0.2, 0.25, -0.1])
    A, B, _ = arm()
    g = lambda s: FC + (FS - FC) * np.exp(-(s / VS) ** 2)
    expected = loop.A @ z - loop.b * g(0.2) + loop.d * (-g(0.1))
    assert np.allclose(loop.vector_field(z, 12), expected)
    assert loop.initial_mode(z) == 12
    # Jacobian of the mode field against central differences
    for mode in (12, 11, 22):
        Jm = loop.jacobian(z, mode)
        Jfd = np.column_stack([(loop.vector_field(z + e, mode) - loop.vector_field(z - e, mode))
                               / 2e-7 for e in 1e-7 * np.eye(4)])
        assert np.allclose(Jm, Jfd, atol=1e-6)
    # stick: the projected field keeps v̇ = 0, with the equivalent force F_eq = c·(Az + d s F̂)/(c·b)
    zs = np.array([0.3, 0.0, 0.25, -0.1])
    f = loop.vector_field(zs, 2)
    assert abs(f[1]) < 1e-12
    Feq = loop.equivalent_force(zs, 2)
    assert np.isclose(Feq, (loop.c @ (loop.A @ zs) + (loop.c @ loop.d) * (-g(0.1)))
                      / (loop.c @ loop.b))


# =============================================================================================
# physical sanity
# =============================================================================================
def test_body_pushed_below_static_friction_stays_exactly_at_rest():
    loop, z0 = pushed_body(0.9 * FS)
    tr = simulate(loop, z0, 20.0)
    assert tr.status == "completed"
    assert tr.events == []
    assert set(np.unique(tr.modes)) == {0}                 # stick throughout
    assert np.all(tr.z[:, 0] == 0.0) and np.all(np.abs(tr.z[:, 1]) < 1e-15)
    # also from the left side of the interval
    loop, z0 = pushed_body(-0.99 * FS)
    tr = simulate(loop, z0, 5.0)
    assert tr.events == [] and np.all(tr.z[:, 0] == 0.0)


def test_body_pushed_above_static_friction_accelerates_like_the_smooth_ode():
    u = 1.2 * FS
    loop, z0 = pushed_body(u)
    tr = simulate(loop, z0, 2.0)
    assert tr.status == "completed" and tr.events == []
    assert tr.modes[0] == 10 and np.all(tr.modes == 10)     # slip+ from the start
    g = lambda v: FC + (FS - FC) * np.exp(-(v / VS) ** 2)
    ref = solve_ivp(lambda t, y: [y[1], (u - FV * y[1] - g(y[1])) / J], (0, 2.0), [0, 0],
                    rtol=1e-12, atol=1e-14, method="DOP853")
    assert np.allclose(tr.final_state[:2], ref.y[:, -1], rtol=1e-8, atol=1e-9)
    assert tr.final_state[1] > 1.0


def test_coulomb_static_law_sticks_by_the_static_interval():
    """Coulomb + static (KIND 0, FS > FC): at rest the body holds up to FS; once moving with
    FC < u it keeps accelerating; arriving at v = 0 with F_eq inside (−FS, FS) it sticks."""
    law = np.array([[0, 0.3, 0.5, 0, 1, 0], [0, 0.3, 0.5, 0, 1, 0]], float)
    loop, z0 = pushed_body(0.4, law)
    assert simulate(loop, z0, 5.0).events == []
    moving = simulate(loop, z0 + [0, 0.01, 0], 2.0)
    assert moving.events == [] and moving.final_mode == 10 and moving.final_state[1] > 1.0
    back = simulate(loop, z0 + [0, -0.01, 0], 2.0)
    assert [e.kind for e in back.events] == ["slip_to_stick"] and back.final_mode == 0


@pytest.mark.parametrize("law", [
    [3, 0.2, 0.5, 0, 1, 0.05],        # square root (Canudas de Wit), FC holds Fd
    [2, 0.3, 0.5, 0.1, 1.5, 0.0],     # rational Stribeck
    [1, 0.3, 0.5, 0.1, 0.7, 0.0],     # exponential, δ < 1 (infinite slope at 0+)
])
def test_other_law_kinds_oscillator_comes_to_rest(law):
    law = np.array([law, law], float)
    A = np.array([[0, 1], [-1 / J, -0.01 / J]])
    loop = ClosedLoop(A, np.array([0, 1 / J]), np.array([0, 1.0]), law)
    tr = simulate(loop, [3.0, 0.0], 30.0)
    c = tr.event_counts()
    assert tr.status == "completed" and c["crossing"] >= 2 and c["slip_to_stick"] == 1
    assert tr.final_mode == 0 and abs(tr.final_state[0]) <= law[0, 2] + 1e-9   # |x| ≤ Fs/k


def test_states_at_the_origin_stay_there():
    for loop in (s3(), s5(), s3r(2.5)):
        tr = simulate(loop, np.zeros(4), 5.0)
        assert tr.status == "completed" and tr.events == []
        assert tr.final_mode == 3 and np.array_equal(tr.final_state, np.zeros(4))


def test_mirror_symmetry_of_symmetric_loop():
    loop = s3r(2.5)
    z0 = np.array([3.1, 0.0, 3.0, 0.0])
    a = simulate(loop, z0, 15.0)
    b = simulate(loop, -z0, 15.0)
    tt = np.linspace(0, 15, 301)
    assert np.max(np.abs(a.at(tt) + b.at(tt))) < 1e-9
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    assert np.allclose(a.event_times(), b.event_times(), atol=1e-10)


def test_lyapunov_function_never_increases_undercompensated_s6():
    Kp = Kd = 0.1
    loop = s6(0.8, Kp, Kd)
    for z0 in ([3.0, 0.0], [-2.0, 1.5], [0.5, -3.0]):
        tr = simulate(loop, z0, 60.0)
        V = 0.5 * J * tr.z[:, 1] ** 2 + 0.5 * Kp * tr.z[:, 0] ** 2
        assert np.all(np.diff(V) <= 1e-12 * max(1.0, V[0])), z0
        assert tr.final_mode == 0


# =============================================================================================
# thesis reference loops
# =============================================================================================
def test_s3_rotating_arm_limit_cycles():
    loop = s3()
    tr = simulate(loop, [3.1, 0.0, 3.0, 0.0], 60.0)
    assert tr.status == "completed" and tr.method == "exact"
    assert tr.regularisation["name"] == "none (exact Filippov events)"
    assert tr.regularisation["rtol"] == 1e-10 and tr.regularisation["atol"] == 1e-12
    late = [e for e in tr.events if e.t > 40.0]
    assert len(late) >= 10                                  # still switching after 40 s
    assert np.max(np.abs(tr.z[tr.t > 40.0, 0])) > 0.05      # not at rest
    counts = tr.event_counts()
    assert set(counts) == set(EVENT_KINDS)
    assert counts["comp_crossing"] > 10 and counts["crossing"] > 10
    # stick–slip cycles of the §4.5 family (two sticking phases per period)
    tr = simulate(s3r(2.5), [3.1, 0.0, 3.0, 0.0], 30.0)
    c = tr.event_counts()
    assert c["slip_to_stick"] >= 10 and c["stick_to_slip"] >= 10
    for e in tr.events_of("slip_to_stick"):
        assert e.z[1] == 0.0 or abs(e.z[1]) < 1e-15         # v projected onto the surface


def test_s5_design_loop_zero_error_with_compensation_and_stall_without():
    z0 = [-1.57, 0.0, -1.5, 0.0]
    tr = simulate(s5(s=1.0), z0, 10.0)
    assert tr.status == "completed"
    assert abs(tr.final_state[0]) < 1e-6
    loop0 = s5(s=0.0)
    tr0 = simulate(loop0, z0, 10.0)
    assert tr0.status == "completed" and tr0.final_mode == 0 and tr0.final_state[1] == 0.0
    x = tr0.final_state
    u = -8.0 * x[2] - 0.9 * x[3]                            # N x̂ = the force at rest
    assert -0.51 <= u <= 0.57                                # inside the rest interval
    assert abs(loop0.vector_field(x, 0)).max() < 1e-6        # (converging to) an equilibrium
    # inside the equilibrium set: |x1| ≤ ((l1 (n2 − Fv) − J l2)/n1 + 1)·Fs/(l1 Fv + J l2)
    l1, l2, n1, n2, fv, j = 100.0, 80.0, -8.0, -0.9, 0.079, 0.026
    gain = ((l1 * (n2 - fv) - j * l2) / n1 + 1) / (l1 * fv + j * l2)
    assert 0.05 < abs(x[0]) <= gain * 0.51 + 1e-9


def test_s6_undercompensated_rests_inside_equilibrium_set():
    alpha, Kp, Kd = 0.8, 0.1, 0.1
    for z0 in ([3.0, 0.0], [-4.0, 0.5]):
        tr = simulate(s6(alpha, Kp, Kd), z0, 80.0)
        assert tr.status == "completed" and tr.final_mode == 0
        assert abs(tr.final_state[0]) <= (1 - alpha) * FS / Kp + 1e-9
        assert tr.final_state[1] == 0.0


def test_s6_overcompensated_overdamped_reaches_extremal_equilibria():
    alpha, Kp, Kd = 1.2, 1.0, 0.8
    xe = (alpha - 1) * FS / Kp
    loop = s6(alpha, Kp, Kd)
    finals = []
    for z0 in ([1.0, 0.0], [-1.0, 0.0], [0.5, 2.0], [-0.3, -1.0]):
        tr = simulate(loop, z0, 40.0)
        assert tr.status == "completed"
        x, v = tr.final_state
        assert abs(abs(x) - xe) < 1e-6, (z0, x)
        assert abs(v) < 1e-6
        assert tr.event_counts()["zeno"] == 0
        finals.append(x)
        # never at rest on the repelling part of the set (|x| < xe)
        rest = tr.modes % 10 == 0
        rest &= tr.modes // 10 == 0
        assert np.all(np.abs(tr.z[rest, 0]) >= xe - 1e-6)
    assert min(finals) < 0 < max(finals)


def test_s6_overcompensated_underdamped_keeps_oscillating():
    alpha, Kp, Kd = 1.2, 1.0, 0.2
    tr = simulate(s6(alpha, Kp, Kd), [1.0, 0.0], 80.0)
    assert tr.status == "completed"
    xe = (alpha - 1) * FS / Kp
    w1 = (tr.t > 50) & (tr.t <= 65)
    w2 = tr.t > 65
    a1, a2 = np.max(np.abs(tr.z[w1, 0])), np.max(np.abs(tr.z[w2, 0]))
    v1, v2 = np.max(np.abs(tr.z[w1, 1])), np.max(np.abs(tr.z[w2, 1]))
    # a closed orbit around the set (it passes just outside ±xe), not decaying
    assert a1 > xe and abs(a1 - a2) < 1e-6 * a1
    assert v1 > 0.3 and abs(v1 - v2) < 1e-6 * v1
    crossings = tr.event_times("crossing")
    assert len(crossings[crossings > 60]) >= 5
    half = np.diff(crossings[-6:])                           # constant half period
    assert np.ptp(half) < 1e-6


def test_s6_at_rest_inside_repulsive_set_stays_and_is_flagged():
    loop = s6(1.2, 1.0, 0.8)
    tr = simulate(loop, [0.05, 0.0], 10.0)
    assert tr.status == "completed"
    assert tr.events[0].kind == "repulsive" and tr.events[0].t == 0.0
    assert tr.final_mode == 30                               # REST_REPULSIVE
    assert np.array_equal(tr.final_state, [0.05, 0.0])


def test_comp_sliding_on_w_zero_when_compensation_enters_w_dot():
    """A relay (sliding-mode) term on w = λx + v (g·d ≠ 0): Filippov sliding on w = 0 with the
    equivalent compensation value; on the surface x decays as exp(−λt)."""
    lam, K = 1.0, 2.0
    fr = np.array([[0, 0.2, 0.2, 0, 1, 0.1], [0, 0.2, 0.2, 0, 1, 0.1]], float)
    cp = np.array([[0, K, K, 0, 1, 0], [0, K, K, 0, 1, 0]], float)
    loop = ClosedLoop(np.array([[0, 1.0], [0, 0]]), np.array([0, 1.0]), np.array([0, 1.0]), fr,
                      d=np.array([0, 1.0]), g=np.array([lam, 1.0]), h=np.zeros(2),
                      compensation=cp, comp_scale=-1.0)
    tr = simulate(loop, [1.0, 0.0], 5.0)
    slides = tr.events_of("comp_slide")
    assert tr.status == "completed" and len(slides) == 1
    ts = slides[0].t
    xs = slides[0].z[0]
    tt = np.linspace(ts + 0.01, 5.0, 50)
    Z = tr.at(tt)
    assert np.max(np.abs(lam * Z[:, 0] + Z[:, 1])) < 1e-10
    assert np.max(np.abs(Z[:, 0] - xs * np.exp(-lam * (tt - ts)))) < 1e-7
    # saltation at the sliding entry against finite differences
    z0 = np.array([1.0, 0.1])
    kw = dict(rtol=1e-12, atol=1e-14)
    _, Phi, _ = flow(loop, z0, 3.0, **kw)
    assert np.allclose(Phi, fd_jacobian(loop, z0, 3.0, **kw), atol=1e-7)


# =============================================================================================
# regularisations
# =============================================================================================
def test_switch_model_converges_to_exact_as_eta_shrinks():
    loop = s3r(2.5)
    z0 = [3.1, 0.0, 3.0, 0.0]
    exact = simulate(loop, z0, 10.0)
    dist = []
    for eta in (1e-3, 1e-4, 1e-5):
        tr = simulate(loop, z0, 10.0, method="switch", eta=eta)
        assert tr.status == "completed" and tr.method == "switch"
        assert tr.regularisation["eta"] == eta and "switch" in tr.regularisation["name"]
        assert tr.regularisation["kappa"] == pytest.approx(FV / J)
        assert tr.events == []
        dist.append(np.max(np.abs(tr.final_state - exact.final_state)))
    assert dist[0] > dist[1] > dist[2] and dist[2] < 1e-3


def test_arctan_and_switch_report_regularisation_and_rest_behaviour():
    loop = s6(0.8, 0.1, 0.1)
    tr = simulate(loop, [3.0, 0.0], 20.0, method="arctan", eps=1e3)
    assert tr.status == "completed" and tr.regularisation["name"].startswith("arctan")
    assert tr.regularisation["eps"] == 1e3
    # the arctan law cannot stick: it creeps
    assert abs(tr.final_state[1]) > 0
    sw = simulate(s6(1.2, 1.0, 0.8), [1.0, 0.0], 10.0, method="switch")
    assert "repulsive" in sw.regularisation["note"]
    with pytest.raises(ValueError, match="sensitivity"):
        simulate(loop, [3.0, 0.0], 1.0, method="switch", sensitivity=True)
    with pytest.raises(ValueError, match="method"):
        simulate(loop, [3.0, 0.0], 1.0, method="rk4")


# =============================================================================================
# sensitivities: saltation matrices against finite differences of the flow
# =============================================================================================
@pytest.mark.parametrize("name,loop,z0,T,min_events", [
    # stick entries, stick exits (also caused by a comp crossing while stuck), comp crossings
    ("S3 stick-slip", s3r(2.5), [3.1, -0.01, 3.0, -0.02], 6.0,
     {"slip_to_stick": 3, "stick_to_slip": 3, "comp_crossing": 3}),
    # transversal crossings of v = 0 and comp crossings
    ("S3 crossings", s3(), [3.1, -0.01, 3.0, -0.02], 2.5, {"crossing": 1, "comp_crossing": 1}),
    # merged S6 with s > 1: crossings where the net friction jumps the 'wrong' way
    ("S6 orbit", s6(1.2, 1.0, 0.2), [1.0, 0.1], 5.0, {"crossing": 3}),
    # S5: w = x̂2 + k(y − C x̂) crossings and a stick phase
    ("S5", s5(), [-1.57, 0.01, -1.5, 0.0], 1.3, {"comp_crossing": 1, "slip_to_stick": 1}),
])
def test_monodromy_with_saltation_matches_finite_differences(name, loop, z0, T, min_events):
    z0 = np.array(z0, float)
    kw = dict(rtol=1e-12, atol=1e-14)
    zT, Phi, tr = flow(loop, z0, T, **kw)
    assert tr.status == "completed" and Phi.shape == (loop.nz, loop.nz)
    assert np.array_equal(zT, tr.final_state) and np.array_equal(Phi, tr.monodromy)
    counts = tr.event_counts()
    for k, n in min_events.items():
        assert counts[k] >= n, (name, counts)
    P = fd_jacobian(loop, z0, T, **kw)
    err = np.max(np.abs(Phi - P)) / np.max(np.abs(P))
    assert err < 1e-4, (name, err)


def test_flow_without_sensitivity_and_identity_for_zero_time():
    loop = s3()
    z, Phi, tr = flow(loop, [1.0, 0.1, 1.0, 0.1], 0.0)
    assert np.allclose(Phi, np.eye(4)) and np.allclose(z, [1.0, 0.1, 1.0, 0.1])
    z, Phi, tr = flow(loop, [1.0, 0.1, 1.0, 0.1], 1.0, sensitivity=False)
    assert Phi is None and tr.monodromy is None


# =============================================================================================
# Trajectory
# =============================================================================================
def test_trajectory_dense_evaluation_and_event_records():
    loop = s3r(2.5)
    z0 = [3.1, 0.0, 3.0, 0.0]
    tr = simulate(loop, z0, 8.0)
    assert tr.t.shape[0] == tr.z.shape[0] == tr.modes.shape[0]
    assert np.all(np.diff(tr.t) >= 0) and tr.t[0] == 0.0 and tr.t[-1] == 8.0
    assert np.array_equal(tr.final_state, tr.z[-1]) and tr.final_mode == tr.modes[-1]
    for tq in (0.37, 2.0, 5.55):
        ref = simulate(loop, z0, tq).final_state
        assert np.allclose(tr.at(tq), ref, atol=1e-6)
    assert tr.at(np.array([0.1, 0.2])).shape == (2, 4)
    e = tr.events_of("stick_to_slip")[0]
    assert np.allclose(tr.at(e.t), e.z, atol=1e-12)
    assert tr.mode_at(e.t) == e.to_mode
    with pytest.raises(ValueError):
        tr.at(9.0)
    s = tr.summary()
    assert s["status"] == "completed" and s["events"] == tr.event_counts()
    assert isinstance(e.to_dict()["z"], list)
    # thinning keeps events and the end point
    thin = simulate(loop, z0, 8.0, store_every=50)
    assert len(thin.t) < len(tr.t) / 5 and thin.t[-1] == 8.0
    assert len(thin.events) == len(tr.events)
    assert np.allclose(thin.final_state, tr.final_state, atol=1e-12)


def test_event_log_reads_like_the_list_of_its_events():
    """The simulator's events are an EventLog (arrays, no object per event): reading it gives the
    same Events as building them one by one from its rows, and counting/selecting by kind on the
    arrays agrees with doing it on those Events."""
    import pickle

    from workbench.verify.simulation.trajectory import Event, EventKind, EventLog

    tr = simulate(s3r(2.5), [3.1, 0.0, 3.0, 0.0], 8.0)
    log = tr.events
    assert isinstance(log, EventLog) and len(log) > 10
    one_by_one = [Event(float(log.t[i]), EventKind(EVENT_KINDS[log.kind_code[i]]), log.z[i].copy(),
                        int(log.from_mode[i]), int(log.to_mode[i])) for i in range(len(log))]
    assert log == one_by_one and list(log) == log
    assert log[-1].to_dict() == one_by_one[-1].to_dict() and log[len(log) - 1].t == log.t[-1]
    assert [e.t for e in log[2:5]] == [e.t for e in one_by_one[2:5]]
    with pytest.raises(IndexError):
        log[len(log)]
    counts = {k: sum(1 for e in one_by_one if e.kind == k) for k in EVENT_KINDS}
    assert tr.event_counts() == counts and sum(counts.values()) == len(log)
    assert [e.t for e in tr.events_of("crossing")] == [e.t for e in one_by_one if e.kind == "crossing"]
    assert np.array_equal(tr.event_times("slip_to_stick"),
                          [e.t for e in one_by_one if e.kind == "slip_to_stick"])
    assert log.kinds() == tuple(str(e.kind) for e in one_by_one)
    assert pickle.loads(pickle.dumps(log)) == log
    assert log != one_by_one[:-1] and log != []
    with pytest.raises(AttributeError):
        log.t = log.t
    assert not log.t.flags.writeable


def test_t0_offset_and_input_validation():
    loop = s3()
    a = simulate(loop, [1.0, 0.1, 1.0, 0.1], 3.0)
    b = simulate(loop, [1.0, 0.1, 1.0, 0.1], 13.0, t0=10.0)
    assert np.allclose(a.final_state, b.final_state, atol=1e-12) and b.t[0] == 10.0
    with pytest.raises(ValueError):
        simulate(loop, [1.0, 0.0], 1.0)
    with pytest.raises(ValueError):
        simulate(loop, [1.0, 0.0, np.nan, 0.0], 1.0)
    with pytest.raises(ValueError):
        simulate(loop, [1.0, 0.0, 0.0, 0.0], -1.0)
    from workbench.errors import InputError

    with pytest.raises(InputError):     # the project's bad-input error, naming the argument
        simulate("loop", [1.0], 1.0)


# =============================================================================================
# guards: never hang
# =============================================================================================
def test_event_budget_wall_time_and_zeno_guard_stop_cleanly():
    loop = s6(1.2, 1.0, 0.2)
    tr = simulate(loop, [1.0, 0.0], 1000.0, max_events=5)
    assert tr.status == "max_events" and 5 <= len(tr.events) <= 8
    assert tr.t[-1] < 1000.0 and np.array_equal(tr.final_state, tr.z[-1])
    t0 = time.perf_counter()
    tr = simulate(loop, [1.0, 0.0], 1e6, max_wall_s=0.2)
    assert tr.status == "wall_time" and time.perf_counter() - t0 < 5.0
    assert tr.stats["t_reached"] < 1e6
    # a forced accumulation test (every 64 events within a huge window count as accumulation):
    # crossings with F_eq outside the rest interval cannot be resolved by sticking → "zeno"
    tr = simulate(loop, [1.0, 0.0], 500.0, zeno_window=1e4)
    assert tr.status == "zeno" and tr.events[-1].kind == "zeno"
    assert tr.event_counts()["zeno"] == 1
