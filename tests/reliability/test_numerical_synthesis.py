"""Numerical edge cases of synthesis (SPEC §1, §4).

Every synthesis either returns a gain set whose certificate passed — re-verified here by two
independent routes: ``certify_plant_gains`` (its own KYP solve + checks) and the polynomial SPR
test of ``tests/synthesis/conftest.independent_spr`` (scipy.signal, no workbench code) — or
raises ``SynthesisError`` with a one-line reason. Plants are the Table 6.1 arm (library
``rotating-arm-6.1``) with ``[plant.params]``-style overrides.

Scale-awareness: a change of units is not a new design problem. Force units (every force,
torque, inertia and viscous coefficient × σ) leave (L, k) unchanged; time units (t = τ·t′:
J → J/τ², Fv → Fv/τ, vs → vs·τ) map L → diag(τ, τ²)·L and k → τ·k; output units (y → y/ε) map
k → k/ε, l2 → l2/ε. The SPR margin of T is invariant under all three (checked below with the
independent test), so the certificate's verdict must not change either.
"""
from __future__ import annotations

import math

import numpy as np
import pytest
import sympy as sp
from hypothesis import given
from hypothesis import strategies as st

from tests.synthesis.conftest import independent_spr
from workbench.models.friction import stribeck_rho
from workbench.models.library import get_plant
from workbench.models.plant import FrictionalPlant, FrictionSpec
from workbench.synthesis import SynthesisError, certify_plant_gains, synthesize

from .conftest import assert_one_line, fuzz, time_limit

ARM = get_plant("rotating-arm-6.1")
BASE = dict(ARM.params)
FORCES = ["J", "Fv", "Fs_p", "Fc_p", "dFv_p", "Fs_n", "Fc_n", "dFv_n"]
#: SPEC §4: the thesis's nominal design (Table 6.2) k = 98, l1 = 100, l2 = 80 is SPR; the
#: erratum example k = 120, l1 = 100, l2 = 80 is not (Re T(0) < 0)
THESIS = (np.array([[100.0], [80.0]]), 98.0)
ERRATUM = (np.array([[100.0], [80.0]]), 120.0)
KINDS = ("structural", "infeasible", "certificate", "solver", "input")
N_FREQ = 800


def force_units(sigma: float) -> dict[str, float]:
    return {k: BASE[k] * sigma for k in FORCES}


def time_units(tau: float) -> dict[str, float]:
    return {"J": BASE["J"] / tau ** 2, "Fv": BASE["Fv"] / tau, "dFv_p": BASE["dFv_p"] / tau,
            "dFv_n": BASE["dFv_n"] / tau, "vs_p": BASE["vs_p"] * tau, "vs_n": BASE["vs_n"] * tau}


def time_gains(L, k, tau):
    return np.asarray(L, float) * np.array([[tau], [tau ** 2]]), float(np.ravel(k)[0]) * tau


def independent(plant, L, k, params=None):
    num = plant.numeric(**(params or {}))
    lam = num.friction.sector_bound()
    return independent_spr(num.A, num.B, num.C, num.E, lam, np.asarray(L, float), np.atleast_2d(k))


def synthesize_or_explain(plant, **kw):
    """The contract: a re-verified certified gain set, or a one-line SynthesisError (returned)."""
    params = kw.get("params")
    with time_limit(60, "synthesize"):
        try:
            gs = synthesize(plant, n_freq=N_FREQ, **kw)
        except SynthesisError as exc:
            assert_one_line(exc)
            assert exc.kind in KINDS
            if exc.kind == "certificate" or (exc.kind == "structural" and "sector bound" not in str(exc)):
                assert exc.check is not None and exc.check.name in str(exc)  # names the failed check
            return exc
    assert gs.certificate["passed"] is True
    hur, re_min, hf, hb = independent(plant, gs.L, gs.k, params)
    assert hur and re_min > 0 and hf > 0 and hb > 0, "certified, but the independent SPR test fails"
    num = plant.numeric(**(params or {}))
    assert np.all(np.linalg.eigvals(num.A + num.B @ gs.N).real < 0), "A + BN not Hurwitz [Thm 6.4.2]"
    cert = certify_plant_gains(plant, gs.L, gs.k, params=params)
    assert cert.passed
    return gs


# ------------------------------------------------------------------------------ wide scales
@fuzz(max_examples=30)
@given(logJ=st.floats(-6.0, 3.0), logF=st.floats(-4.0, 3.0),
       objective=st.sampled_from(["feasible", "min-gain", "max-decay"]))
def test_plants_over_many_orders_certify_or_explain(logJ, logF, objective):
    # J from 1e-6 to 1e3 kg·m²; the friction (Fs, Fc of both branches) from 1e-4 to 1e3 × Table 6.1
    params = {"J": 10.0 ** logJ} | {k: BASE[k] * 10.0 ** logF for k in ("Fs_p", "Fc_p", "Fs_n", "Fc_n")}
    synthesize_or_explain(ARM, objective=objective, params=params)


@pytest.mark.parametrize("sigma", [1e-4, 1e-2, 1e2, 1e3])
def test_force_units_do_not_change_the_verdict(sigma):
    # the certified thesis design stays certified, the erratum design stays refused, for the
    # same reason; the independent SPR margin is the same number: its grid is fixed in ω/ω_c, so
    # only the rounding of the ss2tf polynomials differs (≤ 1e-11 relative seen; bound 1e-9)
    params = force_units(sigma)
    assert certify_plant_gains(ARM, *THESIS, params=params).passed
    with pytest.raises(SynthesisError) as exc:
        certify_plant_gains(ARM, *ERRATUM, params=params)
    assert exc.value.check.name == "spr_frequency"
    m0, m1 = independent(ARM, *THESIS)[1], independent(ARM, *THESIS, params)[1]
    assert m1 == pytest.approx(m0, rel=1e-9)


@pytest.mark.parametrize("sigma", [1e-2, 1e2, 1e3])
def test_design_of_a_force_scaled_plant_certifies_in_the_original_units(sigma):
    # a certified design of the scaled plant is a certified design of the nominal plant (gains
    # are force-unit free), and vice versa
    gs = synthesize_or_explain(ARM, params=force_units(sigma))
    assert not isinstance(gs, SynthesisError), gs
    assert certify_plant_gains(ARM, gs.L, gs.k).passed


@pytest.mark.parametrize("tau", [1e-3, 1e-2, 0.1, 3.0, 10.0])
def test_time_units_do_not_change_the_verdict(tau):
    params = time_units(tau)
    assert certify_plant_gains(ARM, *time_gains(*THESIS, tau), params=params).passed
    with pytest.raises(SynthesisError) as exc:
        certify_plant_gains(ARM, *time_gains(*ERRATUM, tau), params=params)
    assert exc.value.check.name == "spr_frequency"
    m0, m1 = independent(ARM, *THESIS)[1], independent(ARM, *time_gains(*THESIS, tau), params)[1]
    assert m1 == pytest.approx(m0, rel=1e-9)  # same normalised grid ω/ω_c; rounding in ss2tf (≤ 4e-11 seen)


@pytest.mark.parametrize("tau", [30.0, 100.0, 1000.0])
def test_thesis_design_in_slow_time_units_is_certified(tau):
    params = time_units(tau)
    L, k = time_gains(*THESIS, tau)
    assert independent(ARM, L, k, params)[1] > 0.14   # SPR, the same margin as at τ = 1
    assert certify_plant_gains(ARM, L, k, params=params).passed


@pytest.mark.parametrize("tau", [1e-3, 1e-2])
def test_design_of_a_time_scaled_plant_certifies_in_the_original_units(tau):
    gs = synthesize_or_explain(ARM, params=time_units(tau))
    assert not isinstance(gs, SynthesisError), gs
    L, k = time_gains(gs.L, gs.k, 1.0 / tau)
    assert certify_plant_gains(ARM, L, k).passed


def _arm_with_position_unit(eps: float) -> FrictionalPlant:
    """ẋ1 = ε·x2 (the measured position in units 1/ε), otherwise the arm with Table 6.1's
    positive branch as a symmetric law."""
    e, a, J = sp.symbols("eps a J", real=True)
    return FrictionalPlant(
        name="arm-position-units", A=sp.Matrix([[0, e], [0, -a]]), B=sp.Matrix([[0], [1 / J]]),
        C=sp.Matrix([[1, 0]]), E=sp.Matrix([[0, 1]]),
        params={"eps": eps, "a": BASE["Fv"] / BASE["J"], "J": BASE["J"], "Fc": 0.39, "Fs": 0.57, "vs": 0.07,
                "delta": 1.0},
        friction=FrictionSpec("stribeck-exp", {"Fc": "Fc", "Fs": "Fs", "vs": "vs", "delta": "delta"}),
        positive=("J",))


@pytest.mark.parametrize("eps", [1.0, 0.1])
def test_output_units_do_not_change_the_verdict(eps):
    plant = _arm_with_position_unit(eps)
    L, k = np.array([[100.0], [80.0 / eps]]), 98.0 / eps
    assert independent(plant, L, k)[1] > 0.14
    assert certify_plant_gains(plant, L, k).passed


@pytest.mark.parametrize("eps", [1e-2, 1e-4])
def test_thesis_design_in_fine_output_units_is_certified(eps):
    plant = _arm_with_position_unit(eps)
    L, k = np.array([[100.0], [80.0 / eps]]), 98.0 / eps
    assert independent(plant, L, k)[1] > 0.14
    assert certify_plant_gains(plant, L, k).passed


def test_near_unobservable_pairs_are_refused_with_the_mode():
    # (C, A) with ẋ1 = ε x2: the PBH margin is ~ε; below the threshold 1e-9 (certificate.py
    # TOLERANCES) synthesis must refuse with the structural reason and name the mode s = −Fv/J
    for eps in (1e-11, 1e-14, 0.0):
        exc = synthesize_or_explain(_arm_with_position_unit(eps), controller=np.array([[-8.0, -0.9]]))
        assert isinstance(exc, SynthesisError) and exc.kind == "structural"
        assert "not observable" in str(exc) and "mode s = -3.038" in str(exc)
    gs = synthesize_or_explain(_arm_with_position_unit(1.0), controller=np.array([[-8.0, -0.9]]))
    assert not isinstance(gs, SynthesisError)


def test_near_unobservable_plant_with_spr_gains_is_designed():
    plant = _arm_with_position_unit(1e-4)
    assert independent(plant, np.array([[100.0], [8e5]]), 9.8e5)[1] > 0.14
    gs = synthesize(plant, controller=np.array([[-8.0, -0.9]]), n_freq=N_FREQ)
    assert gs.certificate["passed"]


def test_stribeck_drop_times_1000_is_designed():
    params = {k: BASE[k] * 1000 for k in ("Fs_p", "Fc_p", "Fs_n", "Fc_n")}
    lam = ARM.numeric(**params).friction.sector_bound()
    k = 1.5 * -(lam + BASE["Fv"]) / BASE["J"]
    l1 = 2 * k
    l2 = 2 * (k * lam - l1 * (lam + BASE["Fv"])) / BASE["J"]
    assert independent(ARM, [[l1], [l2]], k, params)[1] > 0       # SPR gains exist
    gs = synthesize(ARM, params=params, n_freq=N_FREQ)
    assert gs.certificate["passed"]


# ------------------------------------------------------------------------------ special plants
def test_coulomb_limit_fs_equals_fc():
    # Fs = Fc on both branches: a Coulomb law, λ = 0 (SPEC §1) — the + branch keeps its viscous
    # difference Fv⁺ − Fv⁻ = 0.003 > 0, the − branch none, so λ = min(0.003, 0) = 0 exactly
    params = {"Fs_p": BASE["Fc_p"], "Fs_n": BASE["Fc_n"]}
    assert ARM.numeric(**params).friction.sector_bound() == 0.0
    for objective in ("feasible", "min-gain", "max-decay"):
        gs = synthesize_or_explain(ARM, objective=objective, params=params)
        assert not isinstance(gs, SynthesisError), gs
        assert gs.lam_design == (0.0,)


def test_coulomb_static_jump_is_refused_structurally():
    # Coulomb + static (Fs > Fc, a drop at 0+): no finite λ, synthesis must refuse with that
    # reason (SPEC §1)
    J, Fv = sp.symbols("J Fv", real=True)
    plant = FrictionalPlant(name="stiction", A=sp.Matrix([[0, 1], [0, -Fv / J]]), B=sp.Matrix([[0], [1 / J]]),
                            C=sp.Matrix([[1, 0]]), E=sp.Matrix([[0, 1]]),
                            params={"J": 0.026, "Fv": 0.079, "Fc": 0.39, "Fs": 0.57},
                            friction=FrictionSpec("coulomb-static", {"Fc": "Fc", "Fs": "Fs"}), positive=("J",))
    exc = synthesize_or_explain(plant)
    assert isinstance(exc, SynthesisError) and exc.kind == "structural" and "sector bound" in str(exc)


@pytest.mark.parametrize("delta", [1.0, 2.0, 5.0, 20.0, 50.0])
def test_large_shaping_exponent(delta):
    # λ⁺ = −ρ(δ)(Fs⁺ − Fc⁺)/vs⁺ + (Fv⁺ − Fv⁻) with ρ(δ) = max_u δu^(δ−1)exp(−u^δ) (SPEC §1, [6.6]);
    # ρ is recomputed here by a dense grid maximum (relative accuracy ~1e-6 with 2e6 points
    # around the maximiser, which sits near u = 1 for large δ, and at 0+ for δ = 1: hence the
    # geometric part down to 1e-12), then synthesis certifies or explains
    u = np.concatenate([np.geomspace(1e-12, 1e-3, 1000), np.linspace(1e-3, 3.0, 2_000_001)])
    rho = float(np.max(delta * u ** (delta - 1) * np.exp(-u ** delta)))
    assert stribeck_rho(delta) == pytest.approx(rho, rel=1e-6)
    params = {"delta_p": delta, "delta_n": delta}
    lam = ARM.numeric(**params).friction.sector_bound()
    lam_p = -rho * (BASE["Fs_p"] - BASE["Fc_p"]) / BASE["vs_p"] + BASE["dFv_p"]
    lam_n = -rho * (BASE["Fs_n"] - BASE["Fc_n"]) / BASE["vs_n"] + BASE["dFv_n"]
    assert lam == pytest.approx(min(lam_p, lam_n), rel=1e-6)
    gs = synthesize_or_explain(ARM, objective="max-decay", params=params)
    if not isinstance(gs, SynthesisError):
        # the certified k meets the exact SPR condition k > −(λ + Fv)/J (SPEC §4)
        assert float(gs.k[0, 0]) > -(lam + BASE["Fv"]) / BASE["J"]
    for objective in ("feasible", "min-gain"):
        synthesize_or_explain(ARM, objective=objective, params=params)


def test_zero_viscous_damping():
    # Fv = 0 everywhere: A = [[0, 1], [0, 0]]; the exact SPR condition becomes k > −λ/J
    params = {"Fv": 0.0, "dFv_p": 0.0, "dFv_n": 0.0}
    lam = ARM.numeric(**params).friction.sector_bound()
    for objective in ("feasible", "min-gain", "max-decay"):
        gs = synthesize_or_explain(ARM, objective=objective, params=params)
        assert not isinstance(gs, SynthesisError), gs
        assert float(gs.k[0, 0]) > -lam / BASE["J"]


@pytest.mark.parametrize("p1", [1e2, 1e4, 1e6])
def test_very_fast_controller_poles(p1):
    # place A + BN at (−p1, −2p1): for the arm s² + ((Fv − n2)/J)s − n1/J (thesis-4.4 TOML
    # comment) gives n1 = −J·p1·p2, n2 = Fv − J(p1 + p2); python-control's place is accurate to
    # ~1e-9 relative here (well-conditioned 2×2 problem)
    p2 = 2 * p1
    # the placement's numerics are under test: the feasible observer objective (the default
    # min-gain would ask the observer for half the controller rate, 5e5 1/s, which is infeasible)
    gs = synthesize_or_explain(ARM, controller="place", controller_options={"poles": [-p1, -p2]},
                               objective="feasible")
    assert not isinstance(gs, SynthesisError), gs
    J, Fv = BASE["J"], BASE["Fv"]
    assert gs.N[0] == pytest.approx([-J * p1 * p2, Fv - J * (p1 + p2)], rel=1e-9)


def test_edge_of_feasibility_in_the_gain_bound():
    # SPEC §4: the exact SPR set needs k > k_min = −(λ + Fv)/J = 95.75 for Table 6.1. With the
    # bound |k| ≤ f·k_min the LMI is feasible iff f > 1: every f < 1 must be refused (never a
    # certificate for an impossible design), f > 1 may certify (then with k_min < k ≤ f·k_min)
    lam = ARM.numeric().friction.sector_bound()
    kmin = -(lam + BASE["Fv"]) / BASE["J"]
    assert kmin == pytest.approx(95.7473, rel=1e-5)
    for f in (0.9, 0.99, 0.999, 0.9999):
        for objective in ("feasible", "min-gain", "max-decay"):
            exc = synthesize_or_explain(ARM, objective=objective, k_bound=f * kmin)
            assert isinstance(exc, SynthesisError) and exc.kind == "infeasible", (f, objective)
    for f in (1.5, 1.01, 1.001, 1.0001):
        for objective in ("feasible", "min-gain", "max-decay"):
            gs = synthesize_or_explain(ARM, objective=objective, k_bound=f * kmin)
            if not isinstance(gs, SynthesisError):
                k = float(gs.k[0, 0])
                assert kmin < k <= f * kmin * (1 + 1e-9), (f, objective, k)


def test_edge_of_feasibility_in_the_decay():
    # SPEC §4: with Y free the attainable decay is β < k − (|λ| − Fv)/J; with |k| ≤ 150 the
    # supremum is 150 − 95.75 = 54.25 1/s. The bisection finds it to DECAY_RTOL = 2e-3 (kyp.py);
    # requesting less certifies, requesting the supremum or more is refused.
    lam = ARM.numeric().friction.sector_bound()
    sup = 150.0 - (abs(lam) - BASE["Fv"]) / BASE["J"]
    gs = synthesize_or_explain(ARM, objective="max-decay", k_bound=150.0)
    assert gs.params["bounds"]["decay_sup"] == pytest.approx(sup, rel=2e-3)
    assert gs.decay_rate <= sup
    for f, ok in ((0.9, True), (0.99, True), (1.0, False), (1.01, False), (1.1, False)):
        res = synthesize_or_explain(ARM, objective="feasible", k_bound=150.0, decay=f * sup)
        assert isinstance(res, SynthesisError) != ok, (f, res)
        if ok:
            assert res.decay_rate >= f * sup * (1 - 1e-6)
        else:
            assert res.kind == "infeasible"


def test_synthesis_inputs_are_refused_in_one_line():
    for kw in ({"objective": "nope"}, {"decay": -1.0}, {"decay": math.nan}, {"k_bound": 0.0},
               {"robust_pct": 150.0}, {"solver": "MOSEK"}, {"params": {"J": -1.0}}, {"params": {"nope": 1.0}}):
        exc = synthesize_or_explain(ARM, **kw)
        assert isinstance(exc, SynthesisError) and exc.kind == "input", kw
