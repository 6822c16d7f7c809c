"""Property-based tests across the stack.

* the incremental sector condition [6.5] across randomly generated laws of every kind, their
  asymmetric combinations and scalings (tests/models/test_friction.py checks a fixed list);
* simulation invariants of the exact Filippov simulator: rest under |u| < Fs, slip above,
  Lyapunov decrease for undercompensation (S6, α < 1), mirror symmetry for odd loops;
* shooting results are fixed points of the simulator's own flow to the stated tolerance.

(Certificates of random plants are verified independently in tests/synthesis/test_random.py; the
scale invariance of certificates is in test_numerical_synthesis.py.)
"""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from workbench.models import friction as fr
from workbench.models.scenario import get_scenario
from workbench.pipeline import find_cycles
from workbench.verify.simulation.assemble import closed_loop
from workbench.verify.simulation.loop import ClosedLoop
from workbench.verify.simulation.simulator import simulate

from .conftest import fuzz, time_limit

EPS = np.finfo(float).eps

# ---------------------------------------------------------------------------------- laws
pos = st.floats(1e-3, 10.0)
delta = st.one_of(st.just(1.0), st.floats(1.0, 50.0))


@st.composite
def elementary(draw):
    kind = draw(st.sampled_from(["viscous", "coulomb", "coulomb-limit", "exp", "rational", "sqrt-flat"]))
    Fv = draw(st.one_of(st.just(0.0), st.floats(0.0, 2.0)))
    if kind == "viscous":
        return fr.Viscous(draw(st.floats(0.0, 5.0)))
    Fc = draw(pos)
    if kind == "coulomb":
        return fr.Coulomb(Fc, Fv=Fv)
    if kind == "coulomb-limit":
        return fr.CoulombStatic(Fc, Fc)   # Fs = Fc: the Coulomb limit of [2.5], finite λ
    if kind == "sqrt-flat":
        return fr.SqrtStribeck(Fs=Fc, Fd=0.0, Fv=Fv)  # Fd = 0: the only sqrt law with a finite λ
    Fs = Fc * (1.0 + draw(st.floats(0.0, 3.0)))
    vs = draw(st.floats(1e-3, 1.0))
    cls = fr.ExponentialStribeck if kind == "exp" else fr.RationalStribeck
    return cls(Fc=Fc, Fs=Fs, vs=vs, delta=draw(delta), Fv=Fv)


@st.composite
def laws(draw):
    law = draw(elementary())
    if draw(st.booleans()):
        law = fr.Asymmetric(law, draw(elementary()))
    if draw(st.booleans()):   # compensation scales r, α, 1 − α of S3–S6 (a subnormal scale is no law)
        law = law.scaled(draw(st.one_of(st.just(0.0), st.floats(1e-3, 2.0))))
    return law


def velocity():
    # log-uniform magnitudes 1e−9 … 1e2 of both signs (around every vs above and far beyond)
    return st.builds(lambda s, e: s * 10.0 ** e, st.sampled_from([-1.0, 1.0]), st.floats(-9.0, 2.0))


def _tol(law, lam, f1, f2, v1, v2, rhs):
    # as in tests/models/test_friction.py::test_incremental_sector_inequality: a few ulp of each
    # force plus the propagated argument rounding |F'|·|v|·ulp, |F'| ≤ |λ| + |Fv| (times |scale|),
    # a generous factor 64; plus 64 subnormal steps, since below the normal range (|x| < 2.2e-308,
    # e.g. Fv = 5e-324) rounding is absolute, not relative
    c = abs(getattr(law, "scale", 1.0))
    lip = abs(lam) + c * float(np.max(np.abs(law.kernel_params()[:, fr.COL_FV])))
    return 64 * EPS * ((abs(f1) + abs(f2) + lip * (abs(v1) + abs(v2))) * abs(v1 - v2) + abs(rhs)) \
        + 64 * np.finfo(float).smallest_subnormal


@fuzz(max_examples=500)
@given(law=laws(), v1=velocity(), v2=velocity())
def test_sector_inequality_across_random_laws(law, v1, v2):
    assume(v1 != v2)
    lam = law.sector_bound()
    f1, f2 = law.force(v1), law.force(v2)
    lhs, rhs = (f1 - f2) * (v1 - v2), lam * (v1 - v2) ** 2
    assert lhs >= rhs - _tol(law, lam, f1, f2, v1, v2, rhs), (law, v1, v2, lhs, rhs)


@fuzz(max_examples=300)
@given(law=laws(), frac=st.floats(0.0, 1.0), v2=velocity())
def test_sector_inequality_with_the_rest_set_across_random_laws(law, frac, v2):
    # v1 = 0 with any force of the rest interval (set-valued law, SPEC §1)
    lo, hi = law.rest_interval()
    f0 = lo + frac * (hi - lo)
    lam = law.sector_bound()
    f2 = law.force(v2)
    lhs, rhs = (f0 - f2) * (0.0 - v2), lam * v2 * v2
    assert lhs >= rhs - _tol(law, lam, f0, f2, 0.0, v2, rhs)


@fuzz(max_examples=300)
@given(p=elementary(), n=elementary(), c=st.floats(0.0, 2.0))
def test_lambda_of_combinations(p, n, c):
    # SPEC §1: asymmetric λ = min(λ⁺, λ⁻); a scaled law c·F (c ≥ 0, S6's 1 − α) has c·λ
    # (closed forms: equal to rounding of one multiplication)
    a = fr.Asymmetric(p, n)
    assert a.sector_bound() == min(p.sector_bound(), n.sector_bound())
    assert a.scaled(c).sector_bound() == pytest.approx(c * a.sector_bound(), rel=4 * EPS, abs=0.0)


# ---------------------------------------------------------------------------------- rest / slip
def pushed_mass(J: float, law_rows: np.ndarray) -> ClosedLoop:
    """z = [x, v, u]: J v̇ = u − F(v), u̇ = 0 (a constant applied force as a state)."""
    return ClosedLoop(A=[[0, 1, 0], [0, 0, 1 / J], [0, 0, 0]], b=[0, 1 / J, 0], c=[0, 1, 0], friction=law_rows)


@st.composite
def stribeck_rows(draw):
    Fc = draw(st.floats(1e-2, 10.0))
    Fs = Fc * (1.0 + draw(st.floats(0.0, 2.0)))
    kind = draw(st.sampled_from([1.0, 2.0]))  # exponential, rational
    row = [kind, Fc, Fs, draw(st.floats(1e-3, 1.0)), draw(st.floats(1.0, 5.0)), draw(st.floats(0.0, 1.0))]
    return np.array([row, row]), Fc, Fs


@fuzz(max_examples=150)
@given(J=st.floats(-4.0, 2.0).map(lambda e: 10.0 ** e), law=stribeck_rows(),
       frac=st.floats(-1.0 + 1e-6, 1.0 - 1e-6), x0=st.floats(-10, 10))
def test_rest_under_a_force_below_stiction(J, law, frac, x0):
    # at rest with |u| < Fs the equivalent force F_eq = u is inside the rest set [2.5]: the body
    # sticks for ever, exactly (|frac| ≤ 1 − 1e-6 keeps u beyond the stick tolerance 1e-8·Fs)
    rows, Fc, Fs = law
    z0 = np.array([x0, 0.0, frac * Fs])
    with time_limit(20, "simulate"):
        tr = simulate(pushed_mass(J, rows), z0, 10.0)
    assert tr.status == "completed"
    assert np.array_equal(tr.final_state, z0)
    assert tr.event_counts()["stick_to_slip"] == 0 and tr.final_mode // 10 == 0


@fuzz(max_examples=100)
@given(J=st.floats(-4.0, 2.0).map(lambda e: 10.0 ** e), law=stribeck_rows(),
       frac=st.floats(1.001, 3.0), sign=st.sampled_from([-1.0, 1.0]))
def test_slip_under_a_force_above_stiction(J, law, frac, sign):
    rows, Fc, Fs = law
    u = sign * frac * Fs
    with time_limit(20, "simulate"):
        tr = simulate(pushed_mass(J, rows), [0.0, 0.0, u], 1.0)
    assert tr.status == "completed"
    assert np.sign(tr.final_state[1]) == sign and tr.final_mode // 10 == (1 if sign > 0 else 2)


def V0(low_exp: float):
    """0, or a velocity of magnitude 10^low_exp … 5 of either sign."""
    return st.one_of(st.just(0.0), st.builds(lambda s, e: s * 10.0 ** e, st.sampled_from([-1.0, 1.0]),
                                             st.floats(low_exp, 0.7)))


@fuzz(max_examples=100)
@given(J=st.floats(-3.0, 1.0).map(lambda e: 10.0 ** e), law=stribeck_rows(),
       frac=st.floats(-0.99, 0.99), v0=V0(-12.0))
def test_a_sliding_body_comes_to_rest_below_coulomb(J, law, frac, v0):
    # |u| < Fc ≤ g(v): the body decelerates at least at (Fc − |u|)/J, so it sticks before
    # J|v0|/(Fc − |u|); simulate twice that and check it is stuck at the end. (While stuck the
    # simulator projects onto v = 0 each step, which leaves |v| at the 1e-15 guard-offset level
    # of the arrival, shrinking by ~1e-16 per step — "numerically zero", not 0.0.)
    rows, Fc, Fs = law
    u = frac * Fc
    t_end = 2.0 * J * abs(v0) / (Fc - abs(u)) + 1e-3
    assume(t_end < 1e4)
    # an arrival at v = 0 sooner than ~1e-12 s after the start is the strict xfail below
    assume(v0 == 0.0 or J * abs(v0) / (Fs + abs(u) + rows[0, 5] * abs(v0)) > 1e-12)
    with time_limit(20, "simulate"):
        tr = simulate(pushed_mass(J, rows), [0.0, v0, u], t_end)
    assert tr.status == "completed"
    assert tr.final_mode // 10 == 0 and abs(tr.final_state[1]) <= 1e-15 * max(1.0, abs(v0))
    assert tr.event_counts()["slip_to_stick"] == (1 if v0 != 0 else 0)
    assert tr.event_counts()["stick_to_slip"] == 0


def _tiny_start(v0: float, J: float, loop: str):
    if loop == "S6":   # thesis-7.5 at the set-point with float noise in the velocity
        r = get_scenario("thesis-7.5-inexact").resolve({"alpha": 0.0, "J": J * 0.026})
        lp, z0 = closed_loop(r), [0.0, v0]
    else:
        rows = np.array([[1.0, 1.0, 2.0, 1.0, 1.0, 0.0]] * 2)   # Fc = 1, Fs = 2, exponential, δ = 1
        lp, z0 = pushed_mass(J, rows), [0.0, v0, 0.0]
    return simulate(lp, z0, 1.0)


@pytest.mark.parametrize("v0", [1e-16, 1e-15, -1e-15])
@pytest.mark.parametrize("loop", ["pushed-mass", "S6"])
def test_initial_velocity_within_the_guard_offset_sticks(v0, loop):
    # |v0| ≤ vtol = 1e-15 (loop._surface_offset at |z0|∞ ≤ 1): the guards cannot tell the start
    # from one on v = 0, so it takes the mode an arrival gives it (_kernels.classify_friction):
    # stuck from t = 0 (F_eq = 0 inside the stick interval), no event
    tr = _tiny_start(v0, 1.0, loop)
    assert tr.status == "completed" and tr.modes[0] // 10 == 0 and tr.final_mode // 10 == 0
    assert len(tr.events) == 0


@pytest.mark.xfail(strict=True, reason="verify/simulation/_event_loop.py run_chunk: when the arrival at v = 0 is due sooner "
                                        "than the smallest step hmin = 32·eps·max(1, |t|) ≈ 7e-15 s after the "
                                        "start (vtol < |v0| ≲ 3e-15, or |v0|·J/F ≲ 7e-15), the run stops at once with "
                                        "status step_size_underflow (0 steps) instead of sticking (found by "
                                        "test_a_sliding_body_comes_to_rest_below_coulomb and the Lyapunov test)")
@pytest.mark.parametrize("v0, J", [(-3e-15, 1.0), (-1e-11, 1e-3)])
@pytest.mark.parametrize("loop", ["pushed-mass", "S6"])
def test_tiny_initial_velocity_sticks(v0, J, loop):
    tr = _tiny_start(v0, J, loop)
    assert tr.status == "completed" and tr.final_mode // 10 == 0


# ---------------------------------------------------------------------------------- Lyapunov (S6)
S6 = get_scenario("thesis-7.5-inexact")


@fuzz(max_examples=100)
@given(alpha=st.floats(0.0, 0.99), Kp=st.floats(0.05, 5.0), Kd=st.floats(0.0, 2.0),
       x0=st.floats(-3.0, 3.0), v0=V0(-9.0))  # |v0| ≥ 1e-9: see the xfail above
def test_lyapunov_decrease_for_undercompensation(alpha, Kp, Kd, x0, v0):
    # S6 [7.7]–[7.10] with F̂ = F: J ẍ = −Kp x − (Kd + Fv) ẋ − (1 − α) F(ẋ), so
    # V = ½Jẋ² + ½Kp x² has V̇ = −(Kd + Fv)ẋ² − (1 − α) F(ẋ)ẋ ≤ 0 (F(v)v ≥ 0): V never increases.
    # Between consecutive stored states V can rise only by the local integration error
    # (rtol 1e-10 of |z| per step on a quadratic): tolerance 1e-8·V(0), 100× that.
    r = S6.resolve({"alpha": alpha, "Kp": Kp, "Kd": Kd})
    J, Fs = r.plant.params["J"], r.plant.params["Fs"]
    with time_limit(30, "simulate"):
        tr = simulate(closed_loop(r), [x0, v0], 20.0)
    assert tr.status == "completed"
    V = 0.5 * J * tr.z[:, 1] ** 2 + 0.5 * Kp * tr.z[:, 0] ** 2
    tol = 1e-8 * max(V[0], 1e-12)
    assert np.all(np.diff(V) <= tol), float(np.max(np.diff(V)))
    # and the rest it reaches lies in the equilibrium set |x| ≤ (1 − α)Fs/Kp [7.12]
    if tr.final_mode // 10 == 0:
        assert abs(tr.final_state[0]) <= (1 - alpha) * Fs / Kp * (1 + 1e-9) + 1e-12


# ---------------------------------------------------------------------------------- mirror symmetry
SYMMETRIC = ["thesis-4.4-rotating-arm", "thesis-4.5-rotating-arm", "thesis-7.5-inexact"]


@fuzz(max_examples=30)
@given(name=st.sampled_from(SYMMETRIC), data=st.data())
def test_mirror_symmetry_of_odd_loops(name, data):
    # symmetric friction and compensation laws (rows + and − equal, Table 4.1) make the loop odd:
    # z(t; −z0) = −z(t; z0). Both runs take the same steps and events, so the mirror is exact
    # in practice; the tolerance 1e-9·max|z| allows a different rounding order without hiding a
    # wrong branch (which would differ at O(1)).
    sc = get_scenario(name)
    loop = closed_loop(sc.resolve())
    assert np.array_equal(loop.friction[0], loop.friction[1])
    z0 = np.array([data.draw(st.floats(-4.0, 4.0)) for _ in range(loop.nz)])
    with time_limit(30, "simulate"):
        a = simulate(loop, z0, 10.0)
        b = simulate(loop, -z0, 10.0)
    scale = max(1.0, float(np.max(np.abs(a.z))))
    assert a.status == b.status == "completed"
    assert np.max(np.abs(a.final_state + b.final_state)) <= 1e-9 * scale
    assert [e.kind for e in a.events] == [e.kind for e in b.events]
    if a.t.shape == b.t.shape and np.array_equal(a.t, b.t):
        assert np.max(np.abs(a.z + b.z)) <= 1e-9 * scale


# ---------------------------------------------------------------------------------- shooting
@pytest.mark.parametrize("overrides", [{}, {"pc_im": 2.2}, {"comp_scale": 1.1}, {"po_re": -2.2}],
                         ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()) or "default")
def test_shooting_results_are_fixed_points_of_the_simulator(overrides):
    # thesis-4.4 limit-cycles (SPEC §7.3). Each reported cycle (point x*, period T) must satisfy
    # ‖φ_T(x*) − x*‖∞ ≤ the stated shooting tolerance (report "searched.tolerances.shooting"),
    # with φ the simulator's own exact flow at the search's tolerances (rtol 1e-10, atol 1e-12,
    # ClosedLoopFlow defaults); for a symmetric cycle also the half-period condition
    # φ_{T/2}(x*) = −x* to the same tolerance.
    sc = get_scenario("thesis-4.4-rotating-arm")
    with time_limit(120, "find_cycles"):
        res = find_cycles(sc, overrides, quick=True)
    assert res["n_cycles"] >= 1, res["outcomes"]
    tol = res["searched"]["tolerances"]["shooting"]
    loop = closed_loop(sc.resolve(overrides))
    for c in res["cycles"]:
        x, T = np.array(c["point"]), c["period"]
        tr = simulate(loop, x, T, rtol=1e-10, atol=1e-12)
        assert tr.status == "completed"
        assert np.max(np.abs(tr.final_state - x)) <= tol, (c["period"], tr.final_state - x)
        if c["symmetric"]:
            half = simulate(loop, x, T / 2, rtol=1e-10, atol=1e-12)
            assert np.max(np.abs(half.final_state + x)) <= tol
        # a periodic orbit has a Floquet multiplier 1 (the flow direction); the stated error of it
        assert c["trivial_error"] < 1e-3
