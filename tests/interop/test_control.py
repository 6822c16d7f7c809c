"""python-control in and out: plants from ``control.StateSpace``, T(s), observer and
closed loop of a design as python-control systems, checked against the certificate and closed forms.

Independent references: the certificate's own frequency data (computed by
``workbench.synthesis.certificate`` with its own complex solves on its own grid), the KYP equations
with the certificate's P and Q [6.18], the closed form of T(s) for the Table 6.1 arm [6.32], the
separation principle (Thm 6.4.2) and python-control's own interconnection (``control.feedback``).
"""
from __future__ import annotations

import pathlib

import control
import numpy as np
import pytest

from workbench.models.library import get_plant
from workbench.models.plant import FrictionalPlant, FrictionSpec, PlantError
from workbench.models.scenario import load_scenario
from workbench.synthesis import SynthesisError, synthesize
from workbench.synthesis.gainset import GainSet, GainSetError

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

#: (library plant, objective): the certificate's SPR minimum is at ω = 0 for the arm (feasible),
#: at ω → ∞ for the two-mass drive and at an interior ω ≈ 3 rad/s for the flexible servo (min-gain),
#: so every branch of the comparison below is exercised.
CASES = [("rotating-arm-6.1", "feasible"), ("two-mass-drive", "feasible"), ("flexible-servo", "min-gain")]


def _round_trip(name: str) -> tuple[object, FrictionalPlant]:
    """The library plant's numeric form and the same plant rebuilt from a bare ``control.ss``."""
    num = get_plant(name).numeric()
    sys = control.ss(num.A, num.B, num.C, np.zeros((num.C.shape[0], 1)))
    return num, FrictionalPlant.from_statespace(sys, E=num.E, friction=num.friction, name=f"{name}-ss")


@pytest.mark.parametrize("name", ["rotating-arm-6.1", "two-mass-drive", "flexible-servo", "furuta"])
def test_round_trip_through_control_ss_gives_the_same_plant(name: str) -> None:
    num, plant = _round_trip(name)
    back = plant.numeric()
    # numeric() evaluates the stored Floats at 17 significant digits: the same doubles come back.
    for key in "ABCE":
        np.testing.assert_array_equal(getattr(back, key), getattr(num, key), err_msg=key)
    assert back.friction == num.friction
    assert back.friction.sector_bound() == num.friction.sector_bound()
    # to_statespace keeps the names, from_statespace takes them back
    named = FrictionalPlant.from_statespace(num.to_statespace(), E=num.E, friction=num.friction)
    assert named.state_names == num.state_names and named.output_names == num.output_names


def test_scenario_with_numeric_matrices_is_the_statespace_plant() -> None:
    sc = load_scenario(EXAMPLES / "s5-numeric-plant.toml")
    arm, plant = _round_trip("rotating-arm-6.1")
    got, want = sc.plant.numeric(), plant.numeric()
    # The file holds repr() of the arm's doubles (−Fv/J, 1/J): equal to the last bit.
    for key in "ABCE":
        np.testing.assert_array_equal(getattr(got, key), getattr(want, key), err_msg=key)
    # same law; the file writes Fv⁺ − Fv⁻ as 0.003 where the library computes 0.082 − 0.079
    # (= 0.003 + 2.7e-18): equal to 1e-15 relative
    for side in ("positive", "negative"):
        a, b = getattr(got.friction, side), getattr(arm.friction, side)
        assert type(a) is type(b)
        assert vars(a) == pytest.approx(vars(b), rel=1e-15, abs=1e-17)
    assert sc.plant.params == {}


def _normalised(T, w: np.ndarray) -> np.ndarray:
    """Re T(jω)·(ω² + ω_c²)/(HB·ω_c), the certificate's normalisation, from python-control."""
    wc = float(np.max(np.abs(control.poles(T))))
    hb = float((T.C @ T.B)[0, 0])
    re = control.frequency_response(T, w).complex.real.ravel()
    return re * (w ** 2 + wc ** 2) / (hb * wc)


@pytest.mark.parametrize("name,objective", CASES)
def test_spr_transfer_matches_the_certificate_frequency_data(name: str, objective: str) -> None:
    _, plant = _round_trip(name)
    gs = synthesize(plant, objective=objective)
    T = gs.spr_transfer(plant)
    assert isinstance(T, control.StateSpace) and T.ninputs == T.noutputs == 1
    checks = gs.certificate["checks"]
    # T's realisation is the certificate's (M, H): the KYP equations hold with its P, Q [6.18]
    # to the certificate's own residual threshold (kyp_residual < 1e-9 relative).
    P, Q = np.array(gs.certificate["P"]), np.array(gs.certificate["Q"])
    scale = np.linalg.norm(P) * np.linalg.norm(T.A)
    assert np.linalg.norm(P @ T.A + T.A.T @ P + Q) < 1e-9 * scale
    assert np.linalg.norm(T.B.T @ P - T.C) < 1e-9 * np.linalg.norm(P) * np.linalg.norm(T.B)
    wc = float(np.max(np.abs(control.poles(T))))
    hb = float((T.C @ T.B)[0, 0])
    # ω = 0 and ω → ∞: both sides evaluate closed expressions of the same doubles (1e-9 relative).
    spr = checks["spr_frequency"]
    assert float(control.dcgain(T)) * wc / hb == pytest.approx(spr["at_zero"], rel=1e-9)
    assert float(-(T.C @ T.A @ T.B)[0, 0]) == pytest.approx(checks["spr_high_frequency"]["limit"], rel=1e-9)
    # The certificate's minimum is a global one: no point of an independent, denser and wider grid
    # (9 decades, 20000 points) lies below it by more than rounding (1e-9 relative).
    w = np.logspace(np.log10(wc) - 5, np.log10(wc) + 4, 20000)
    r = _normalised(T, w)
    assert r.min() >= spr["value"] * (1 - 1e-9)
    wmin = spr["omega_at_min"]
    if wmin is None:           # attained as ω → ∞: r approaches it from above, (ω_c/ω)² ~ 1e-8 at the end
        assert r[-1] == pytest.approx(spr["value"], rel=1e-6)
    elif wmin == 0.0:
        assert r[0] == pytest.approx(spr["value"], rel=1e-6)
    else:                      # interior: python-control's T at the certificate's ω gives its value
        assert _normalised(T, np.array([wmin]))[0] == pytest.approx(spr["value"], rel=1e-9)
        assert r.min() == pytest.approx(spr["value"], rel=1e-6)


def _nominal_gainset(plant) -> GainSet:
    """The thesis's nominal S5 design on the Table 6.1 arm (SPEC §4): k = 98, L = [100, 80], N = [−8, −0.9]."""
    lam = min(plant.numeric().friction.sector_bound(), 0.0)
    return GainSet(structure="S5", n=2, m=1, p=1, N=[[-8.0, -0.9]], L=[[100.0], [80.0]], k=[[98.0]],
                   lam=(lam,), lam_design=(lam,))


def test_spr_transfer_is_the_closed_form_6_32() -> None:
    plant = get_plant("rotating-arm-6.1")
    num = plant.numeric()
    gs = _nominal_gainset(plant)
    J, Fv = 1.0 / num.B[1, 0], -num.A[1, 1] / num.B[1, 0]
    lam, k, l1, l2 = gs.lam_design[0], 98.0, 100.0, 80.0
    T = gs.spr_transfer(plant, form="tf")
    assert isinstance(T, control.TransferFunction)
    numer, denom = (np.atleast_1d(np.squeeze(x)) for x in control.tfdata(T))
    # [6.32]: T(s) = (s + l1 − k) / (J s² + (J l1 + λ + Fv) s + J l2 + l1(λ + Fv) − λk), monic denominator
    want_num = np.array([1.0, l1 - k]) / J
    want_den = np.array([J, J * l1 + lam + Fv, J * l2 + l1 * (lam + Fv) - lam * k]) / J
    got_num, got_den = numer / denom[0], denom / denom[0]
    np.testing.assert_allclose(got_num[-2:], want_num, rtol=1e-12)   # ss2tf: rounding only
    np.testing.assert_allclose(got_den, want_den, rtol=1e-12)


def test_closed_loop_poles_separate_and_match_the_interconnection() -> None:
    plant = get_plant("rotating-arm-6.1")
    num = plant.numeric()
    gs = _nominal_gainset(plant)
    cl = gs.closed_loop_ss(plant)
    N, L = np.asarray(gs.N), np.asarray(gs.L)
    # Thm 6.4.2: the poles are those of A + BN and of A − LC
    want = np.concatenate([np.linalg.eigvals(num.A + num.B @ N), np.linalg.eigvals(num.A - L @ num.C)])
    np.testing.assert_allclose(np.sort_complex(cl.poles()), np.sort_complex(want), rtol=1e-9)
    # python-control's own interconnection: plant (w → y) in positive feedback with the
    # observer-based controller (y → u_lin) gives the closed loop's w → y.
    obs = gs.observer_ss(plant)
    K = obs[obs.output_labels.index("u_lin"), :]
    ref = control.feedback(num.to_statespace(), K, sign=+1)
    w = np.array([0.01, 0.3, 2.0, 17.0, 400.0])
    got = control.frequency_response(cl[0, 0], w).complex.ravel()
    np.testing.assert_allclose(got, control.frequency_response(ref, w).complex.ravel(), rtol=1e-9)
    # the compensation argument in the loop is the observer's v̂ output driven by y
    vhat = control.frequency_response(cl[cl.output_labels.index("v_hat"), 0], w).complex.ravel()
    via_obs = (control.frequency_response(obs[obs.output_labels.index("v_hat"), :], w).complex.ravel() * got)
    np.testing.assert_allclose(vhat, via_obs, rtol=1e-9)


def test_bode_and_nyquist_plots_work_and_T_does_not_encircle_minus_one() -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    plant = get_plant("rotating-arm-6.1")
    gs = _nominal_gainset(plant)
    T = gs.spr_transfer(plant)
    control.bode_plot(T)
    control.bode_plot(gs.closed_loop_ss(plant)[0, 0])
    control.nyquist_plot(T)
    plt.close("all")
    # SPR: Re T(jω) > 0 everywhere, so the Nyquist curve cannot encircle −1
    assert control.nyquist_response(T).count == 0


@pytest.mark.parametrize("change,field", [
    ({"sys": "not a system"}, "sys:"),
    ({"sys": control.ss([[0, 1], [0, -1]], [[0, 0], [1, 1]], [[1, 0]], 0)}, "sys.B:"),
    ({"sys": control.ss([[0, 1], [0, -1]], [[0], [1]], [[1, 0]], [[0.5]])}, "sys.D:"),
    ({"sys": control.ss([[0, 1], [0, -1]], [[0], [1]], [[1, 0]], 0, 0.01)}, "sys.dt:"),
    ({"E": [[0, 1, 0]]}, "E:"),
    ({"friction": 3.0}, "friction:"),
    ({"friction": {"law": "stribeck-exp", "Fc": 1.0}}, "friction:"),
    ({"friction": FrictionSpec("coulomb", {"Fc": "Fc"})}, "friction:"),
])
def test_from_statespace_errors_name_the_field(change: dict, field: str) -> None:
    kwargs = {"sys": control.ss([[0, 1], [0, -1]], [[0], [1]], [[1, 0]], 0), "E": [0, 1],
              "friction": {"law": "coulomb", "Fc": 1.0}} | change
    with pytest.raises(PlantError) as err:
        FrictionalPlant.from_statespace(**kwargs)
    msg = str(err.value)
    assert msg.startswith(field) and "\n" not in msg


def test_design_systems_refuse_other_structures_and_plants() -> None:
    plant = get_plant("rotating-arm-6.1")
    s4 = GainSet(structure="S4", n=2, m=1, p=1, N=[[-1.0, -1.0]], L=[[50.0]])
    with pytest.raises(SynthesisError, match="structure S4"):
        s4.spr_transfer(plant)
    with pytest.raises(GainSetError, match="'n'"):
        _nominal_gainset(plant).spr_transfer(get_plant("two-mass-drive"))
    with pytest.raises(SynthesisError, match="form"):
        _nominal_gainset(plant).spr_transfer(plant, form="zpk")
