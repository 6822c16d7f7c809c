"""Tests of workbench.models.friction (SPEC §1, docs/ARCHITECTURE.md).

Every reference value cites its source and the reason for its tolerance. Hypothesis runs
derandomised without an example database, so the suite is deterministic and writes nothing.
"""
from __future__ import annotations

import json
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar

from workbench.models import friction as fr
from workbench.models.friction import (
    Asymmetric, Coulomb, CoulombStatic, ExponentialStribeck, LuGre,
    NoFiniteSectorBound, RationalStribeck, ScaledLaw, SqrtStribeck, Viscous,
)

EPS = np.finfo(float).eps
HYP = settings(derandomize=True, database=None, deadline=None, max_examples=400,
               suppress_health_check=[HealthCheck.too_slow])

# SPEC §6, Table 5.1 (asymmetric, δ = 1, exponential); viscous terms left out of g here.
T51 = Asymmetric(ExponentialStribeck(Fc=0.3990, Fs=0.5735, vs=0.0688, delta=1.0),
                 ExponentialStribeck(Fc=0.3887, Fs=0.5123, vs=0.0817, delta=1.0))
# SPEC §6, Table 6.1, with the branch viscous coefficients kept inside the law.
T61 = Asymmetric(ExponentialStribeck(Fc=0.39, Fs=0.57, vs=0.07, delta=1.0, Fv=0.082),
                 ExponentialStribeck(Fc=0.38, Fs=0.51, vs=0.08, delta=1.0, Fv=0.079))
# SPEC §6, Table 4.1 (symmetric, δ = 2).
T41 = ExponentialStribeck(Fc=0.4195, Fs=0.5005, vs=0.1500, delta=2.0, Fv=0.0710)

# Laws with a finite λ, covering every kind and composition.
FINITE_LAWS = [
    Viscous(0.08),
    Coulomb(0.4),
    Coulomb(0.4, Fv=0.05),
    CoulombStatic(0.4, 0.4),  # Fs == Fc: Coulomb limit
    *[ExponentialStribeck(0.39, 0.57, 0.07, d, Fv=0.03) for d in (1.0, 1.5, 2.0, 3.0, 10.0)],
    *[RationalStribeck(0.39, 0.57, 0.07, d) for d in (1.0, 1.5, 2.0, 3.0, 10.0)],
    ExponentialStribeck(0.4, 0.4, 0.07, 0.5),  # no Stribeck drop: finite even for δ < 1
    SqrtStribeck(0.5, 0.0, Fv=0.02),  # Fd = 0: no singular slope
    T41, T51, T61,
    Asymmetric(RationalStribeck(0.3, 0.5, 0.1, 2.0), Coulomb(0.2)),
    T61.scaled(0.8),
    T41.scaled(1.2),
    Viscous(0.08).scaled(-1.5),
    T51.scaled(0.0),
]
NO_BOUND_LAWS = [
    ExponentialStribeck(0.39, 0.57, 0.07, 0.5),
    RationalStribeck(0.39, 0.57, 0.07, 0.5),
    SqrtStribeck(Fs=0.57, Fd=0.3),
    CoulombStatic(Fc=0.39, Fs=0.57),
    Asymmetric(ExponentialStribeck(0.39, 0.57, 0.07, 1.0), SqrtStribeck(0.5, 0.2)),
    Coulomb(0.4).scaled(-0.2),  # a negative scale turns the jump at 0 into a drop
    T61.scaled(-0.2),
]
ALL_LAWS = FINITE_LAWS + NO_BOUND_LAWS


def _law_id(law) -> str:
    return law.name + "(" + ",".join(f"{v:g}" for v in np.ravel(law.kernel_params()[:, 1:])[:5]) + ")"


def _max_abs_fv(law) -> float:
    """Largest |viscous coefficient| in the law (kernel column FV), times |scale|."""
    c = abs(getattr(law, "scale", 1.0))
    return c * float(np.max(np.abs(law.kernel_params()[:, fr.COL_FV])))


# ------------------------------------------------------------------------------------------
# Reference values of λ (SPEC §1, thesis §5 and §6.5.1)
# ------------------------------------------------------------------------------------------

def test_lambda_table_5_1():
    # SPEC §1 reference values λ⁺ = −2.536, λ⁻ = −1.513 (δ = 1, ρ = 1: λ = −(Fs − Fc)/vs).
    # The references are printed to 3 decimals, hence the 1e−3 tolerance.
    assert T51.positive.sector_bound(include_viscous=False) == pytest.approx(-2.536, abs=1e-3)
    assert T51.negative.sector_bound(include_viscous=False) == pytest.approx(-1.513, abs=1e-3)
    assert T51.sector_bound(include_viscous=False) == pytest.approx(-2.536, abs=1e-3)


def test_lambda_table_6_1():
    # SPEC §1 reference values λ⁺ = −2.572, λ⁻ = −1.625 (thesis §6.5.1), 3 printed decimals.
    # Exactly, λ⁺ = −0.18/0.07 = −2.5714…, 5.7e−4 from the print: inside the 1e−3 tolerance.
    assert T61.positive.sector_bound(include_viscous=False) == pytest.approx(-2.572, abs=1e-3)
    assert T61.negative.sector_bound(include_viscous=False) == pytest.approx(-1.625, abs=1e-3)
    # With the viscous terms kept inside F: λ = min(λ⁺ + Fv⁺, λ⁻ + Fv⁻) (SPEC §1, last bullet);
    # both sides are the same closed form, so only rounding (1e−12) separates them.
    assert T61.sector_bound() == pytest.approx(min(-0.18 / 0.07 + 0.082, -0.13 / 0.08 + 0.079), abs=1e-12)


def test_lambda_simple_laws():
    # SPEC §1: Coulomb λ = 0 (+Fv), viscous λ = Fv. Exact arithmetic: compare with ==.
    assert Coulomb(0.4).sector_bound() == 0.0
    assert Coulomb(0.4, Fv=0.05).sector_bound() == 0.05
    assert Coulomb(0.4, Fv=0.05).sector_bound(include_viscous=False) == 0.0
    assert Viscous(0.08).sector_bound() == 0.08
    assert CoulombStatic(0.4, 0.4).sector_bound() == 0.0
    # Scaled laws: c·λ for c ≥ 0 (ScaledLaw docstring); c = 0 is the zero law.
    assert T41.scaled(0.5).sector_bound() == pytest.approx(0.5 * T41.sector_bound(), rel=1e-15)
    assert T51.scaled(0.0).sector_bound() == 0.0
    assert Viscous(0.08).scaled(-1.5).sector_bound() == pytest.approx(-0.12, rel=1e-15)


# ------------------------------------------------------------------------------------------
# Closed forms ρ(δ), σ(δ) against numerical maximisation
# ------------------------------------------------------------------------------------------

def _numeric_max(f, lo=1e-12, hi=60.0) -> float:
    """Dense log grid, then bounded Brent refinement around the best grid point."""
    u = np.geomspace(lo, hi, 200_001)
    y = f(u)
    i = int(np.argmax(y))
    a, b = u[max(i - 1, 0)], u[min(i + 1, len(u) - 1)]
    res = minimize_scalar(lambda x: -f(np.array([x]))[0], bounds=(a, b), method="bounded",
                          options={"xatol": 1e-14})
    return max(float(y[i]), -float(res.fun))


@pytest.mark.parametrize("delta", [1.0, 1.5, 2.0, 3.0, 10.0])
def test_rho_matches_numerical_max(delta):
    # ρ = max_u δ u^(δ−1) exp(−u^δ) (SPEC §1 [6.6]). The numerical max lies below the true
    # supremum by O(h²·|f''|) from the grid spacing h (ratio 1+1e−4) before Brent refinement,
    # and by ≈ 1e−12 for δ = 1, where the supremum is the limit u → 0+ (grid starts at 1e−12):
    # 1e−9 relative is far above both and far below any formula error.
    f = lambda u: delta * u ** (delta - 1) * np.exp(-(u ** delta))  # noqa: E731
    num = _numeric_max(f)
    closed = fr.stribeck_rho(delta)
    assert num <= closed * (1 + 1e-12)  # closed form is an upper bound (it is the supremum)
    assert num == pytest.approx(closed, rel=1e-9)


@pytest.mark.parametrize("delta", [1.0, 1.5, 2.0, 3.0, 10.0])
def test_sigma_matches_numerical_max(delta):
    # σ = max_u δ u^(δ−1)/(1 + u^δ)² (SPEC §1 [6.7]); tolerance argument as for ρ.
    f = lambda u: delta * u ** (delta - 1) / (1 + u ** delta) ** 2  # noqa: E731
    num = _numeric_max(f)
    closed = fr.stribeck_sigma(delta)
    assert num <= closed * (1 + 1e-12)
    assert num == pytest.approx(closed, rel=1e-9)


def test_closed_form_special_values():
    # SPEC §1: ρ(2) = √2·e^(−1/2) ≈ 0.8578; ρ(1) = σ(1) = 1. Same expression, rounding only.
    assert fr.stribeck_rho(2.0) == pytest.approx(math.sqrt(2) * math.exp(-0.5), rel=1e-15)
    assert fr.stribeck_rho(2.0) == pytest.approx(0.8578, abs=5e-5)  # printed to 4 decimals
    assert fr.stribeck_rho(1.0) == 1.0 and fr.stribeck_sigma(1.0) == 1.0
    # σ(2) = 9/(8√3): from the maximiser u*² = 1/3 of 2u/(1 + u²)² (derived by hand).
    assert fr.stribeck_sigma(2.0) == pytest.approx(9 / (8 * math.sqrt(3)), rel=1e-15)
    # SPEC's printed form of ρ, (δ−1)·exp(−(δ−1)/δ)/((δ−1)/δ)^(1/δ), equals ours (rounding).
    for d in (1.5, 3.0, 10.0, 1e3):
        spec = (d - 1) * math.exp(-(d - 1) / d) / ((d - 1) / d) ** (1 / d)
        assert fr.stribeck_rho(d) == pytest.approx(spec, rel=1e-13)
    # Continuity at δ → 1+ (the formula's 0^0 limit): within O(δ − 1·log) of 1.
    assert fr.stribeck_rho(1 + 1e-9) == pytest.approx(1.0, abs=1e-7)
    assert fr.stribeck_sigma(1 + 1e-9) == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("law", FINITE_LAWS, ids=_law_id)
def test_lambda_is_min_slope_on_grid(law):
    # λ is the infimum of the smooth-branch slope (SPEC §1). On a dense grid the minimum slope
    # must be ≥ λ (up to rounding, 1e−9 relative) and come within 1e−3 relative of it (grid
    # spacing ~1e−4 relative around the minimiser; for δ = 1 the infimum is at 0+ and the grid
    # reaches 1e−9·vs, for jump-free/constant-slope laws the slope is exactly λ).
    lam = law.sector_bound()
    v = np.geomspace(1e-9, 50.0, 400_001)
    v = np.concatenate([-v[::-1], v])
    s = law.slope(v)
    scale = max(abs(lam), 1.0)
    assert np.min(s) >= lam - 1e-9 * scale
    if not isinstance(law, ScaledLaw) or law.scale >= 0:
        assert np.min(s) <= lam + 1e-3 * scale


# ------------------------------------------------------------------------------------------
# Incremental sector inequality [6.5]
# ------------------------------------------------------------------------------------------

def _velocity():
    # log-uniform magnitudes 1e−7 … 30 (around vs ≈ 0.07 and well beyond) plus uniform values
    log = st.builds(lambda s, e: s * 10.0 ** e, st.sampled_from([-1.0, 1.0]), st.floats(-7.0, 1.5))
    return st.one_of(log, st.floats(-2.0, 2.0, allow_nan=False))


@HYP
@given(law=st.sampled_from(FINITE_LAWS), v1=_velocity(), v2=_velocity(), incl=st.booleans())
def test_incremental_sector_inequality(law, v1, v2, incl):
    # (F(v1) − F(v2))(v1 − v2) ≥ λ(v1 − v2)² [6.5] for v1, v2 ≠ 0 (the law's force).
    assume(v1 != 0.0 and v2 != 0.0 and v1 != v2)
    lam = law.sector_bound(include_viscous=incl)
    if not incl:
        # the inequality is a statement about F; without viscous terms use F minus Fv·v.
        rows = law.kernel_params().copy()
        rows[:, fr.COL_FV] = 0.0
        c = getattr(law, "scale", 1.0)
        F = lambda v: fr.kernel_force(rows, v, scale=c)  # noqa: E731
    else:
        F = law.force
    f1, f2 = F(v1), F(v2)
    dv = v1 - v2
    lhs = (f1 - f2) * dv
    rhs = lam * dv * dv
    # Tolerance: each force evaluation is exact to a few ulp of |F| plus the propagated
    # argument rounding |F'|·|v|·ulp, with |F'| ≤ |λ| + |Fv|; the product with |Δv| and λΔv²
    # (closed-form λ good to a few ulp) gives the bound below, with a generous factor 64.
    lip = abs(lam) + _max_abs_fv(law)
    tol = 64 * EPS * ((abs(f1) + abs(f2) + lip * (abs(v1) + abs(v2))) * abs(dv) + abs(rhs))
    assert lhs >= rhs - tol, (law, v1, v2, lhs, rhs)


@HYP
@given(law=st.sampled_from([l for l in FINITE_LAWS if not isinstance(l, ScaledLaw) or l.scale >= 0]),
       frac=st.floats(0.0, 1.0), v2=_velocity())
def test_sector_inequality_with_rest_set_values(law, frac, v2):
    # Set-valued version: at v1 = 0 the force may be any f0 in the rest interval; the upward jump
    # at 0 only helps (SPEC §1), so the inequality still holds with the same λ. Tolerance as above.
    assume(v2 != 0.0)
    lo, hi = law.rest_interval()
    f0 = lo + frac * (hi - lo)
    lam = law.sector_bound()
    f2 = law.force(v2)
    lhs = (f0 - f2) * (0.0 - v2)
    rhs = lam * v2 * v2
    lip = abs(lam) + _max_abs_fv(law)
    tol = 64 * EPS * ((abs(f0) + abs(f2) + lip * abs(v2)) * abs(v2) + abs(rhs))
    assert lhs >= rhs - tol


def _most_negative_quotient(law, hs=np.geomspace(1e-16, 1e-1, 301)) -> float:
    """min over h of the incremental quotient (F(2h) − F(h))/h, a pair of positive velocities."""
    q = (law.force(2 * hs) - law.force(hs)) / hs
    return float(np.min(q))


@pytest.mark.parametrize("law", [ExponentialStribeck(0.39, 0.57, 0.07, 0.5),
                                 RationalStribeck(0.39, 0.57, 0.07, 0.5),
                                 SqrtStribeck(Fs=0.57, Fd=0.3)], ids=_law_id)
def test_no_finite_lambda_violating_pairs_near_zero(law):
    # SPEC §1: for δ < 1 and the square-root law the slope is unbounded at 0+. For every
    # candidate λ a violating pair (v1, v2) = (2h, h) exists near 0: the quotient behaves like
    # −C·h^(δ−1) (−Fd(√2 − 1)/√h for the sqrt law), i.e. below −1e6 for h ≲ 1e−13 here.
    with pytest.raises(NoFiniteSectorBound) as exc:
        law.sector_bound()
    assert "unbounded" in exc.value.reason
    for lam in (-1e2, -1e4, -1e6):
        hs = np.geomspace(1e-16, 1e-1, 301)
        q = (law.force(2 * hs) - law.force(hs)) / hs
        i = int(np.argmax(q < lam))
        assert q[i] < lam, f"no violating pair for lambda={lam}"
        v1, v2 = 2 * hs[i], hs[i]
        assert (law.force(v1) - law.force(v2)) * (v1 - v2) < lam * (v1 - v2) ** 2
    # and the violating pairs do approach 0: the quotient keeps falling as h decreases
    assert _most_negative_quotient(law) < -1e6


def test_coulomb_static_and_negative_scale_have_no_bound():
    # CoulombStatic [2.5]: the pair (0 with F = Fs from the rest set, h with F = Fc) gives
    # (Fs − Fc)(−h) < λh² for h < (Fs − Fc)/|λ|: no finite λ (SPEC §1).
    law = CoulombStatic(Fc=0.39, Fs=0.57)
    with pytest.raises(NoFiniteSectorBound, match="drops"):
        law.sector_bound()
    for lam in (-1e2, -1e6):
        h = 0.1 * (0.57 - 0.39) / abs(lam)
        assert (law.rest_interval()[1] - law.force(h)) * (0.0 - h) < lam * h * h
    # A negatively scaled Coulomb law jumps downwards at 0: (F(h) − F(−h))·2h = −4|c|Fc·h.
    neg = Coulomb(0.4).scaled(-0.2)
    with pytest.raises(NoFiniteSectorBound, match="downward"):
        neg.sector_bound()
    h = 1e-9
    assert (neg.force(h) - neg.force(-h)) * (2 * h) < -1e6 * (2 * h) ** 2
    # NoFiniteSectorBound is a ValueError; asymmetric laws name the offending branch.
    assert issubclass(NoFiniteSectorBound, ValueError)
    with pytest.raises(NoFiniteSectorBound, match="negative branch"):
        NO_BOUND_LAWS[4].sector_bound()


# ------------------------------------------------------------------------------------------
# Set-valued behaviour at v = 0, stick/slip, vectorisation
# ------------------------------------------------------------------------------------------

def test_rest_interval_and_limits():
    # SPEC §1 table, column "at v = 0". Exact values: compare with ==.
    assert Viscous(0.1).rest_interval() == (0.0, 0.0)
    assert Coulomb(0.4).rest_interval() == (-0.4, 0.4)
    assert CoulombStatic(0.39, 0.57).rest_interval() == (-0.57, 0.57)
    assert T51.rest_interval() == (-0.5123, 0.5735)  # [−Fs⁻, Fs⁺]
    assert SqrtStribeck(0.57, 0.3).rest_interval() == (-0.57, 0.57)
    # ARCHITECTURE: limit_at_zero = +Fs for Stribeck, +Fc for Coulomb+static
    assert T51.limit_at_zero(+1) == 0.5735 and T51.limit_at_zero(-1) == -0.5123
    assert CoulombStatic(0.39, 0.57).limit_at_zero(+1) == 0.39
    assert Viscous(0.1).limit_at_zero(-1) == 0.0
    # force(0) = 0 by convention; slope is NaN at the set-valued point
    for law in ALL_LAWS:
        assert law.force(0.0) == 0.0
    assert math.isnan(T41.slope(0.0))
    assert Viscous(0.1).slope(0.0) == 0.1
    # one-sided limits agree with force near 0: |F(±1e−12) − limit| ≤ |λ|·1e−12 + ulp-level
    for law in FINITE_LAWS:
        for sgn in (+1, -1):
            lam = abs(law.sector_bound()) + _max_abs_fv(law)
            assert law.force(sgn * 1e-12) == pytest.approx(law.limit_at_zero(sgn), abs=lam * 1e-12 + 1e-15)
    with pytest.raises(ValueError, match="sign"):
        T41.limit_at_zero(0)
    # ScaledLaw with c < 0 swaps the ends (ARCHITECTURE: (c·hi, c·lo))
    assert T51.scaled(-2.0).rest_interval() == (-2 * 0.5735, 2 * 0.5123)


def test_stick_slip_force():
    # SPEC §1: min(|Fex|, Fs)·sign(Fex); asymmetric: clip to [−Fs⁻, Fs⁺]. Exact arithmetic.
    law = ExponentialStribeck(0.39, 0.57, 0.07, 1.0)
    assert law.stick_slip_force(0.3) == 0.3  # sticks
    assert law.stick_slip_force(-0.9) == -0.57  # slips, bound in the direction of Fex
    assert isinstance(law.stick_slip_force(0.3), float)
    np.testing.assert_array_equal(T51.stick_slip_force([-1.0, -0.5, 0.0, 0.55, 1.0]),
                                  [-0.5123, -0.5, 0.0, 0.55, 0.5735])
    fex = np.linspace(-2, 2, 41)
    np.testing.assert_array_equal(law.stick_slip_force(fex), np.minimum(np.abs(fex), 0.57) * np.sign(fex))
    assert T51.scaled(0.5).stick_slip_force(1.0) == 0.5 * 0.5735


def test_vectorisation_and_types():
    v = np.linspace(-1, 1, 11).reshape(11, 1)
    for law in ALL_LAWS:
        f = law.force(v)
        assert isinstance(f, np.ndarray) and f.shape == v.shape and f.dtype == np.float64
        assert isinstance(law.force(0.3), float) and isinstance(law.slope(0.3), float)
        assert isinstance(law.force(np.float64(0.3)), float)
        np.testing.assert_array_equal(f[:, 0], [law.force(x) for x in v[:, 0]])
        kp = law.kernel_params()
        assert kp.shape == (2, 6) and kp.dtype == np.float64
        assert isinstance(law.name, str)
    assert np.isnan(T51.force(np.nan))


def test_odd_symmetry_and_asymmetric_branches():
    # Symmetric laws are odd; the asymmetric law uses the positive branch for v > 0 and the
    # negative one for v < 0 ([5.2], [5.3]). Same formulas: exact equality.
    v = np.geomspace(1e-6, 10, 50)
    np.testing.assert_array_equal(T41.force(-v), -T41.force(v))
    np.testing.assert_array_equal(T51.force(v), T51.positive.force(v))
    np.testing.assert_array_equal(T51.force(-v), T51.negative.force(-v))


def test_slope_matches_finite_difference():
    # Central differences with step h = 1e−6·|v|: truncation O(h²|F'''|) and rounding
    # O(ulp·|F|/h) are both < 1e−5 relative to max(|F'|, 1) for these smooth branches.
    v = np.concatenate([np.geomspace(1e-3, 5, 60), -np.geomspace(1e-3, 5, 60)])
    for law in FINITE_LAWS + NO_BOUND_LAWS:
        h = 1e-6 * np.abs(v)
        fd = (law.force(v + h) - law.force(v - h)) / (2 * h)
        s = law.slope(v)
        np.testing.assert_allclose(s, fd, rtol=1e-5, atol=1e-5 * max(1.0, float(np.max(np.abs(s)))))


# ------------------------------------------------------------------------------------------
# Kernel encoding
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("law", ALL_LAWS, ids=_law_id)
def test_kernel_params_reproduce_force(law):
    # ARCHITECTURE: +g⁺(v) for v > 0, −g⁻(|v|) for v < 0 from the rows; ScaledLaw passes its
    # scale separately. The two evaluations use algebraically equal expressions in a different
    # order: agreement to 1e−12 relative (plus 1e−15 absolute) is rounding level.
    kp = law.kernel_params()
    c = getattr(law, "scale", 1.0)
    s = np.concatenate([np.geomspace(1e-9, 20, 200), [0.07, 0.08, 1.0]])
    np.testing.assert_allclose(c * fr.branch_force(kp[fr.ROW_POSITIVE], s), law.force(s), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(-c * fr.branch_force(kp[fr.ROW_NEGATIVE], s), law.force(-s), rtol=1e-12, atol=1e-15)
    v = np.concatenate([-s, [0.0], s])
    np.testing.assert_allclose(fr.kernel_force(kp, v, scale=c), law.force(v), rtol=1e-12, atol=1e-15)
    # the FS column carries the rest interval in every kind
    assert fr.kernel_rest_interval(kp, scale=c) == pytest.approx(law.rest_interval(), abs=1e-15)
    # g(0+) from the kernel is the one-sided limit
    assert c * fr.branch_force(kp[0], 0.0) == pytest.approx(law.limit_at_zero(+1), abs=1e-15)
    assert -c * fr.branch_force(kp[1], 0.0) == pytest.approx(law.limit_at_zero(-1), abs=1e-15)


def test_kernel_constants_and_rows():
    assert (fr.KIND_COULOMB, fr.KIND_EXP, fr.KIND_RATIONAL, fr.KIND_SQRT) == (0, 1, 2, 3)
    assert (fr.COL_KIND, fr.COL_FC, fr.COL_FS, fr.COL_VS, fr.COL_DELTA, fr.COL_FV) == tuple(range(6))
    assert fr.KERNEL_COLUMNS == ("KIND", "FC", "FS", "VS", "DELTA", "FV")
    np.testing.assert_array_equal(T61.kernel_params(),
                                  [[1, 0.39, 0.57, 0.07, 1.0, 0.082], [1, 0.38, 0.51, 0.08, 1.0, 0.079]])
    np.testing.assert_array_equal(Viscous(0.2).kernel_params()[0], [0, 0, 0, 1, 1, 0.2])
    np.testing.assert_array_equal(CoulombStatic(0.3, 0.5).kernel_params()[1], [0, 0.3, 0.5, 1, 1, 0])
    np.testing.assert_array_equal(SqrtStribeck(0.5, 0.2).kernel_params()[0], [3, 0.2, 0.5, 1, 1, 0])
    # the returned array is a copy: mutating it does not change the law
    kp = T41.kernel_params()
    kp[:] = 0
    assert T41.kernel_params()[0, fr.COL_FS] == 0.5005
    with pytest.raises(ValueError, match="KIND"):
        fr.branch_force([7, 0, 0, 1, 1, 0], 0.1)


# ------------------------------------------------------------------------------------------
# Validation, construction, description
# ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("make, field", [
    (lambda: Viscous(float("nan")), "Fv"),
    (lambda: Coulomb(-0.1), "Fc"),
    (lambda: Coulomb(float("inf")), "Fc"),
    (lambda: CoulombStatic(0.5, 0.4), "Fs"),
    (lambda: ExponentialStribeck(0.4, 0.3, 0.1, 1.0), "Fs"),
    (lambda: ExponentialStribeck(0.3, 0.4, 0.0, 1.0), "vs"),
    (lambda: ExponentialStribeck(0.3, 0.4, -0.1, 1.0), "vs"),
    (lambda: ExponentialStribeck(0.3, 0.4, 0.1, 0.0), "delta"),
    (lambda: RationalStribeck(0.3, 0.4, 0.1, -1.0), "delta"),
    (lambda: RationalStribeck(-0.3, 0.4, 0.1, 1.0), "Fc"),
    (lambda: ExponentialStribeck(0.3, 0.4, 0.1, 1.0, Fv=float("nan")), "Fv"),
    (lambda: SqrtStribeck(-0.5, 0.1), "Fs"),
    (lambda: SqrtStribeck(0.5, -0.1), "Fd"),
    (lambda: ExponentialStribeck("0.3", 0.4, 0.1, 1.0), "Fc"),
    (lambda: Asymmetric(T41, T51), "negative"),
    (lambda: Asymmetric(T41.scaled(2), T41), "positive"),
    (lambda: ScaledLaw(T41, float("nan")), "scale"),
    (lambda: LuGre(0.0, 1.0, 0.0, T41), "sigma0"),
    (lambda: LuGre(1e5, -1.0, 0.0, T41), "sigma1"),
    (lambda: LuGre(1e5, 1.0, 0.0, SqrtStribeck(0.5, 0.1)), "curve"),
    (lambda: LuGre(1e5, 1.0, 0.0, ExponentialStribeck(0.0, 0.5, 0.1, 1.0)), "curve"),
])
def test_validation_errors_name_field(make, field):
    with pytest.raises(ValueError) as exc:
        make()
    msg = str(exc.value)
    assert f".{field}" in msg and "\n" not in msg


def test_valid_edge_cases():
    # Fs == Fc allowed (Coulomb limit); negative viscous corrections allowed (SPEC §6 Table 5.1
    # keeps Fv = 0.0809 in A, so the negative branch carries 0.0790 − 0.0809 < 0).
    law = ExponentialStribeck(0.4, 0.4, 0.1, 2.0, Fv=0.0790 - 0.0809)
    assert law.sector_bound() == pytest.approx(-0.0019, abs=1e-15)
    assert isinstance(ExponentialStribeck(np.float32(0.3), 1, 1, 2).Fc, float)  # coerced
    with pytest.raises(Exception):
        law.Fc = 1.0  # frozen


def test_law_from_spec_and_round_trip():
    law = fr.law_from_spec("stribeck-exp", Fc=0.39, Fs=0.57, vs=0.07, delta=1.0)
    assert law == ExponentialStribeck(0.39, 0.57, 0.07, 1.0)
    assert fr.law_from_spec("coulomb", Fc=0.4) == Coulomb(0.4)
    assert fr.law_from_spec("stribeck-sqrt", Fs=0.5, Fd=0.1).name == "stribeck-sqrt"
    assert fr.asymmetric(T51.positive, T51.negative) == T51
    with pytest.raises(ValueError, match="unknown"):
        fr.law_from_spec("stribeck-cubic", Fc=1)
    with pytest.raises(ValueError, match="'Fd'"):
        fr.law_from_spec("coulomb", Fc=0.4, Fd=1.0)
    with pytest.raises(ValueError, match="missing field 'vs'"):
        fr.law_from_spec("stribeck-rational", Fc=0.3, Fs=0.4, delta=1.0)
    for law in ALL_LAWS:
        d = law.describe()
        assert json.loads(json.dumps(d)) == d  # JSON-ready
        assert d["law"] == law.name and d["is_regularisation"] is False
        assert fr.law_from_dict(json.loads(json.dumps(d))) == law
        if law in NO_BOUND_LAWS:
            assert d["sector_bound"] is None and d["sector_bound_reason"]
        else:
            assert d["sector_bound"] == law.sector_bound() and d["sector_bound_reason"] is None


def test_scaled_law():
    s = T51.scaled(0.8)
    assert isinstance(s, ScaledLaw) and s.scale == 0.8
    np.testing.assert_array_equal(s.kernel_params(), T51.kernel_params())  # base rows
    assert s.force(0.1) == 0.8 * T51.force(0.1)
    assert s.rest_interval() == (0.8 * -0.5123, 0.8 * 0.5735)
    ss = s.scaled(0.5)  # flattened
    assert isinstance(ss.base, Asymmetric) and ss.scale == pytest.approx(0.4, rel=1e-15)
    assert s.limit_at_zero(+1) == 0.8 * 0.5735


# ------------------------------------------------------------------------------------------
# LuGre (beyond the thesis, SPEC §1)
# ------------------------------------------------------------------------------------------

def test_lugre_steady_state():
    curve = ExponentialStribeck(0.39, 0.57, 0.07, 2.0)
    lg = LuGre(sigma0=1e5, sigma1=300.0, sigma2=0.08, curve=curve)
    v = np.array([-1.0, -0.05, -1e-3, 1e-3, 0.07, 0.5])
    # SPEC §1 / LuGre definition: steady state g(v)·sign(v) + σ2·v; ż(v, z_ss) = 0 (rounding:
    # z_ss·σ0/g is 1 to a few ulp, times |v|).
    np.testing.assert_allclose(lg.steady_state_force(v), curve.force(v) + 0.08 * v, rtol=1e-14)
    np.testing.assert_allclose(lg.z_dot(v, lg.steady_state_z(v)), 0.0, atol=1e-15)
    np.testing.assert_allclose(lg.force(v, lg.steady_state_z(v)), lg.steady_state_force(v), rtol=1e-12)
    # Integrate ż at constant v from z = 0 (time constant g/(σ0|v|) ≤ 0.57/(1e5·1e−3) ≈ 6 ms;
    # 0.2 s is > 30 time constants, so the transient is < e^(−30)): the force settles on the
    # static law. Radau with rtol 1e−10 → 1e−8 relative is ample.
    for vi in v:
        sol = solve_ivp(lambda t, z: [lg.z_dot(vi, z[0])], (0.0, 0.2), [0.0], method="Radau",
                        rtol=1e-10, atol=1e-14)
        zT = sol.y[0, -1]
        assert lg.force(vi, zT) == pytest.approx(lg.steady_state_force(vi), rel=1e-8)
    d = lg.describe()
    assert json.loads(json.dumps(d)) == d and d["is_regularisation"] is False
    # asymmetric curve: g uses the branch of each direction
    lga = LuGre(1e5, 0.0, 0.0, T61)
    np.testing.assert_allclose(lga.steady_state_force(v), T61.force(v), rtol=1e-14)
