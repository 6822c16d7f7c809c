"""The decay–noise front (workbench.pareto) and `workbench chart --pareto`.

Arm of Table 6.1 (§6.5 scenario), noise sampled at the rig's 5 kHz. Every point must be a design
that an independent check certifies at its decay, with J re-computed outside the workbench, and
above the closed-form floor of SPEC §4: the certified decay obeys ε < k − (|λ| − F_v)/J, so
√J ≥ |k| > ε + 95.75 1/s on this plant. On the two-mass drive (motor encoder) decays at or beyond
the fixed-mode bound c_s/(2 J_l) = 0.8333 1/s are refused with the bound named.
"""
from __future__ import annotations

import json
import math
import pathlib

import numpy as np
import pytest

from workbench.pareto import _gain_unit, decay_noise_chart, parse_decays, plot_decay_noise

from ..synthesis.test_min_noise import KMIN, NUM, _J_scipy
from ..verify.simulation.test_horizon import TWO_MASS
from .test_cli import run

ARM = "thesis-6.5-rotating-arm"


@pytest.fixture(scope="module")
def two_mass(tmp_path_factory) -> pathlib.Path:
    p = tmp_path_factory.mktemp("pareto") / "two-mass.toml"
    p.write_text(TWO_MASS)
    return p


@pytest.fixture(scope="module")
def arm_front():
    return decay_noise_chart(ARM, decays=[2.0, 20.0], sample_rate=5000.0)


def test_every_point_is_independently_certified_and_above_the_floor(arm_front):
    from workbench.models.library import get_plant
    from workbench.synthesis import certify_plant_gains

    f = arm_front
    assert f.status == "traced" and not f.refused and f.sample_time == pytest.approx(2e-4, rel=1e-12)
    assert f.units == {"decay": "1/s", "noise_rms_gain": "1/s", "sample_time": "s"}
    for p, g, b in zip(f.points, f.gains(), f.bounds()):
        cert = certify_plant_gains(get_plant("rotating-arm-6.1"), p.L, p.k)   # KYP/SPR re-check, own code path
        assert cert.decay_rate >= p.decay_requested
        # J of the gains by scipy.signal's impulse response alone (test_min_noise: 1e-4 relative)
        assert g ** 2 == pytest.approx(_J_scipy(p.L, p.k), rel=1e-4)
        assert g <= b * (1 + 1e-9)                    # the certified bound holds
        assert g > p.decay_requested + KMIN           # SPEC §4 floor
    # a faster observer costs noise: the minimised bounds are nested (1e-6: solver accuracy)
    assert f.bounds()[1] > f.bounds()[0] * (1 + 1e-6)
    ref = f.reference
    assert ref["objective"] == "min-gain" and ref["noise_rms_gain"] > ref["decay"] + KMIN
    json.dumps(f.to_dict(), allow_nan=False)


def test_the_reference_design_j_is_computed_at_the_front_s_sample_time(arm_front):
    ref = arm_front.reference
    L, k = np.asarray(ref["L"]), np.asarray(ref["k"])
    assert ref["noise_rms_gain"] ** 2 == pytest.approx(_J_scipy(L, k), rel=1e-4)   # _J_scipy: h = 2e-4 s


def test_two_mass_decays_beyond_the_fixed_modes_are_refused_and_the_default_grid_stays_below(two_mass):
    f = decay_noise_chart(str(two_mass), decays=[0.3, 0.9], reference=False)
    assert [p.decay_requested for p in f.points] == [0.3]
    (r,) = f.refused
    assert r["decay"] == 0.9 and r["kind"] == "input" and "out of reach" in r["reason"]
    assert f.decay_bound == pytest.approx(0.8333333, rel=1e-6) and "25.81" in f.fixed_modes
    g = decay_noise_chart(str(two_mass), reference=False, n_points=3)
    assert not g.refused and len(g.points) == 3 and max(g.decays) < f.decay_bound


def test_plot_has_units_on_both_axes(arm_front, monkeypatch, tmp_path):
    from workbench import style

    seen = {}

    def keep(fig, path):
        ax = fig.axes[0]
        seen.update(x=ax.get_xlabel(), y=ax.get_ylabel(), n=len(ax.lines))
        return pathlib.Path(path)

    monkeypatch.setattr(style, "save", keep)
    plot_decay_noise(arm_front, tmp_path / "f.png")
    assert seen["x"].endswith("[1/s]") and seen["y"].endswith("[1/s]") and seen["n"] >= 3


@pytest.mark.parametrize("states,outputs,E,m,unit", [
    (("angle [rad]", "rate [rad/s]"), ("angle [rad]",), [[0.0, 1.0]], 1, "1/s"),
    (("x [mm]", "v [m/s]"), ("x [mm]",), [[0.0, 1.0]], 1, "(m/s)/(mm)"),
    (("x [m]", "v [m/s]"), ("x [m]", "v [m/s]"), [[0.0, 1.0]], 2, "1"),
])
def test_gain_unit_from_the_plant_names(states, outputs, E, m, unit):
    assert _gain_unit(states, outputs, np.asarray(E), m) == unit


@pytest.mark.parametrize("text", ["1,x", "1,-2", "", "1,nan"])
def test_bad_decays_name_the_option(text):
    from workbench.errors import InputError

    with pytest.raises(InputError, match="--decays"):
        parse_decays(text)


def test_chart_pareto_writes_json_and_png(tmp_path):
    out, png = tmp_path / "f.json", tmp_path / "f.png"
    p = run("chart", "--pareto", ARM, "--decays", "3,30", "--rate", "5000", "-o", str(out), "--plot", str(png),
            "--json")
    assert p.returncode == 0, p.stderr
    data = json.loads(p.stdout)
    assert data == json.loads(out.read_text()) and png.stat().st_size > 0
    assert data["schema"] == "workbench.pareto/1" and data["status"] == "traced" and data["decay_bound"] == "inf"
    assert [q["decay_requested"] for q in data["points"]] == [3.0, 30.0]
    for q in data["points"]:
        assert q["decay_rate"] >= q["decay_requested"] and q["noise_J_check"] <= q["noise_J"]
        assert math.sqrt(q["noise_J_check"]) > q["decay_requested"] + KMIN
    assert data["reference"]["decay"] > 0 and data["units"]["noise_rms_gain"] == "1/s"


def test_chart_pareto_without_any_point_exits_1_with_the_reason(two_mass, tmp_path):
    p = run("chart", "--pareto", str(two_mass), "--decays", "0.9,2")
    assert p.returncode == 1
    assert len(p.stderr.strip().splitlines()) == 1 and "out of reach" in p.stderr and "0.8333" in p.stderr


@pytest.mark.parametrize("args,needle", [
    (["--pareto", ARM, "--decays", "1,x"], "--decays"),
    (["--pareto", ARM, "--rate", "-5"], "--rate"),
    (["--pareto", "thesis-4.4-rotating-arm"], "S3"),
    (["--pareto", "two-contact-stage-scenario"], "one friction contact"),
    (["--pareto", ARM, "-o", "front.txt"], "front.txt"),
    ([ARM], "--params"),
])
def test_chart_pareto_bad_input_is_one_line_exit_2(args, needle):
    p = run("chart", *args)
    assert p.returncode == 2, p.stderr
    assert needle in p.stderr and len(p.stderr.strip().splitlines()) == 1, p.stderr
