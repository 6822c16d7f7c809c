"""Scenario loading and validation (SPEC §7), built-ins and one-line errors."""
from __future__ import annotations

import json
import pathlib

import numpy as np
import pytest
from typer.testing import CliRunner

from workbench.cli import app
from workbench.models.scenario import ScenarioError, builtin_scenarios, get_scenario, load_scenario, parse_scenario

EXAMPLES = pathlib.Path(__file__).resolve().parents[2] / "examples"

EXPECTED = {
    "thesis-3.2-flexible-servo": ("S1", {"Kc": 5e-4, "td": 0.03}),
    "thesis-3.3-furuta": ("S2", {"omega": 6.0, "zeta": 0.7}),
    "thesis-4.4-rotating-arm": ("S3", {"pc_re": -2.519, "pc_im": 1.911, "po_re": -2.519, "po_im": 1.198,
                                       "comp_scale": 1.0}),
    "thesis-4.5-rotating-arm": ("S3", {"r": 5.0, "alpha": 1.2, "comp_scale": 1.0}),
    "thesis-5.5-reduced-order": ("S4", {"n1": 0.4, "n2": 0.02, "L": 95.0, "r": 1.0}),
    "thesis-6.5-rotating-arm": ("S5", {"n1": -8.0, "n2": -0.9, "l1": 100.0, "l2": 80.0, "k": 98.0,
                                       "comp_scale": 1.0}),
    "thesis-7.5-inexact": ("S6", {"alpha": 1.2, "Kp": 1.0, "Kd": 0.2}),
    "two-contact-stage-scenario": ("S5", {"comp_scale": 1.0}),
}


def test_builtin_names_structures_and_defaults() -> None:
    assert builtin_scenarios() == sorted(EXPECTED)
    for name, (structure, design) in EXPECTED.items():
        sc = get_scenario(name)
        assert sc.structure == structure
        assert dict(sc.design) == pytest.approx(design)


def test_thesis_4_4_first_pole_set_gives_the_printed_gains() -> None:
    # SPEC §7.3: the first pole set gives N = [−0.26, −0.06], L = [2.3077, 1.4793]
    # (printed to the digits shown; tolerance = half a unit of the last printed digit, plus the
    # rounding of the printed poles themselves ~1e−3 relative).
    g = get_scenario("thesis-4.4-rotating-arm").resolve().gains
    np.testing.assert_allclose(g["N"].ravel(), [-0.26, -0.06], atol=5e-3)
    np.testing.assert_allclose(g["L"].ravel(), [2.3077, 1.4793], atol=2e-3)
    # The second printed design: controller −10 ± 4i, observer −12 ± 4i.
    g = get_scenario("thesis-4.4-rotating-arm").resolve(
        {"pc_re": -10, "pc_im": 4, "po_re": -12, "po_im": 4}).gains
    np.testing.assert_allclose(g["N"].ravel(), [-3.016, -0.449], atol=1e-3)
    # The printed L implies Fv/J = 2.7323 where Table 4.1 gives 0.0710/0.0260 = 2.7308: the thesis
    # computed with unrounded identified values, so allow 5e−4 relative (observed 2.8e−4).
    np.testing.assert_allclose(g["L"].ravel(), [21.2677, 101.8901], rtol=5e-4)


def test_thesis_4_5_poles_are_where_the_expressions_say() -> None:
    # SPEC §7.4: controller poles at distance r with 60°, observer alpha times faster.
    res = get_scenario("thesis-4.5-rotating-arm").resolve({"r": 7.0})
    p = res.plant
    ctrl = np.linalg.eigvals(p.A + p.B @ res.gains["N"])
    obs = np.linalg.eigvals(p.A - res.gains["L"] @ p.C)
    np.testing.assert_allclose(np.abs(ctrl), 7.0, rtol=1e-12)
    np.testing.assert_allclose(np.abs(np.angle(-ctrl)), np.pi / 3, rtol=1e-12)
    np.testing.assert_allclose(np.abs(obs), 1.2 * 7.0, rtol=1e-12)


def test_furuta_placement_realises_the_omega_polynomials() -> None:
    # SPEC §6 [3.14], [3.15]: A + BN poles (ω, 1.5ω), A − KC poles (2ω, 3ω), ζ = 0.7.
    res = get_scenario("thesis-3.3-furuta").resolve({"omega": 5.0})
    p = res.plant
    w = 5.0
    ctrl = np.sort(np.abs(np.linalg.eigvals(p.A + p.B @ res.gains["N"])))
    obs = np.sort(np.abs(np.linalg.eigvals(p.A - res.gains["K"] @ p.C)))
    np.testing.assert_allclose(ctrl, [w, w, 1.5 * w, 1.5 * w], rtol=1e-8)
    np.testing.assert_allclose(obs, [2 * w, 2 * w, 3 * w, 3 * w], rtol=1e-6)
    assert np.all(res.gains["K"][:, 1] == 0.0)  # driven by the arm angle alone


def test_every_builtin_describes_via_cli() -> None:
    runner = CliRunner()
    for name in EXPECTED:
        result = runner.invoke(app, ["describe", name, "--json"])
        assert result.exit_code == 0, result.output
        data = json.loads(result.output)
        assert data["scenario"] == name and data["structure"] == EXPECTED[name][0]


def test_describe_reports_table_6_1_sector_bounds() -> None:
    # SPEC §1 reference values for Table 6.1: λ⁺ = −2.572, λ⁻ = −1.625 (printed to 1e−3).
    result = CliRunner().invoke(app, ["describe", "thesis-6.5-rotating-arm", "--json"])
    data = json.loads(result.output)
    assert data["lambda_plus"] == pytest.approx(-2.572, abs=1e-3)
    assert data["lambda_minus"] == pytest.approx(-1.625, abs=1e-3)


def test_param_override_and_unknown_param() -> None:
    runner = CliRunner()
    ok = runner.invoke(app, ["describe", "thesis-4.5-rotating-arm", "--param", "r=10", "--json"])
    assert json.loads(ok.output)["design"]["r"] == 10.0
    bad = runner.invoke(app, ["describe", "thesis-4.5-rotating-arm", "--param", "rr=10"])
    assert bad.exit_code == 2 and "unknown name 'rr'" in bad.output
    bad = runner.invoke(app, ["describe", "thesis-4.5-rotating-arm", "--param", "r=abc"])
    assert bad.exit_code == 2 and "not a number" in bad.output


BASE = {
    "name": "t", "structure": "S6", "plant": {"library": "rotating-arm-4.1"},
    "design": {"alpha": 0.8, "Kp": 0.1, "Kd": 0.1},
    "gains": {"Kp": "Kp", "Kd": "Kd", "alpha": "alpha"},
    "initial": [{"x0": [0.1, 0.0]}],
}


def _with(**changes):
    data = json.loads(json.dumps(BASE))
    for path, value in changes.items():
        node = data
        keys = path.split("__")
        for k in keys[:-1]:
            node = node[k]
        if value is None:
            node.pop(keys[-1])
        else:
            node[keys[-1]] = value
    return data


@pytest.mark.parametrize("changes, needle", [
    ({"colour": "red"}, "colour: unknown key"),
    ({"structure": "S9"}, "structure: unknown structure 'S9'"),
    ({"plant__params": {"J": 0.0}}, "J: must be > 0"),
    ({"plant__params": {"J": -1.0}}, "J: must be > 0"),
    ({"plant__params": {"Fs": 0.1}}, "Fs"),
    ({"plant__params": {"vs": 0.0}}, "vs"),
    ({"plant__params": {"delta": -1.0}}, "delta"),
    ({"plant__params": {"mass": 1.0}}, "plant.params.mass"),
    ({"gains__Kp": "Kp + undeclared"}, "undeclared name 'undeclared'"),
    ({"gains__Kp": "__import__('os').system('true')"}, "gains.Kp"),
    ({"gains__Kp": [1, 2]}, "gains.Kp: expected a number"),
    ({"gains__N": [1, 2]}, "gains.N: not a gain of structure S6"),
    ({"initial": [{"x0": [0.1]}]}, "initial[0].x0"),
    ({"initial": [{"x0": [0.1, 0.0], "xhat0": [0, 0]}]}, "has no observer"),
    ({"t_end": -1.0}, "t_end"),
    ({"design__Kp": float("inf")}, "design.Kp: expected a finite number"),
    ({"plant": {"library": "flexible-servo"}}, "1-DOF plant"),
    ({"gains__alpha": "0.8"}, "compensation scale must be a design parameter"),
])
def test_validation_errors_are_one_line_and_name_the_field(changes, needle) -> None:
    with pytest.raises(ScenarioError) as info:
        parse_scenario(_with(**changes))
    msg = str(info.value)
    assert needle in msg, msg
    assert "\n" not in msg


def test_malformed_toml_file(tmp_path: pathlib.Path) -> None:
    bad = tmp_path / "bad.toml"
    bad.write_text("name = 'x'\nstructure = [unclosed\n")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(bad)
    with pytest.raises(ScenarioError, match="neither a built-in"):
        load_scenario(tmp_path / "missing.toml")
    result = CliRunner().invoke(app, ["describe", str(bad)])
    assert result.exit_code == 2
    assert result.output.count("\n") == 1 and "Traceback" not in result.output


def test_example_files_load() -> None:
    files = sorted(EXAMPLES.glob("*.toml"))
    assert len(files) >= 6
    structures = {load_scenario(f).structure for f in files}
    assert structures == {"S1", "S2", "S3", "S4", "S5", "S6"}


# ----------------------------------------------------------------------------- p contacts
_TWO_ARMS = """
name = "two-arms"
structure = "S1"
t_end = 2.0
[plant]
params = { J1 = 0.026, J2 = 0.05, Fv = 0.07 }
A = [[0, 0, 1, 0], [0, 0, 0, 1], [0, 0, "-Fv/J1", 0], [0, 0, 0, "-Fv/J2"]]
B = [0, 0, "1/J1", "1/J2"]
Bf = [[0, 0], [0, 0], ["1/J1", 0], [0, "1/J2"]]
C = [[1, 0, 0, 0], [0, 1, 0, 0]]
E = [[0, 0, 1, 0], [0, 0, 0, 1]]
%s
[gains]
Ky = [-1.0, -2.0]
[[initial]]
x0 = [0.5, -0.3, 0, 0]
"""
_ARRAY = """[[plant.friction]]
law = "coulomb"
Fc = 0.4
[[plant.friction]]
law = "stribeck-exp"
Fc = 0.3
Fs = 0.5
vs = 0.1
delta = 2.0
"""
_KEYED = """[plant.friction.shoulder]
law = "coulomb"
Fc = 0.4
[plant.friction.elbow]
law = "stribeck-exp"
Fc = 0.3
Fs = 0.5
vs = 0.1
delta = 2.0
"""


@pytest.mark.parametrize("friction", [_ARRAY, _KEYED], ids=["array-of-tables", "keyed"])
def test_custom_plant_with_two_contacts(friction) -> None:
    import tomllib

    sc = parse_scenario(tomllib.loads(_TWO_ARMS % friction))
    assert sc.contacts == 2
    r = sc.resolve()
    assert r.plant.contacts == 2 and r.plant.Ef.shape == (2, 4)
    assert [type(law).__name__ for law in r.plant.frictions] == ["Coulomb", "ExponentialStribeck"]
    assert r.plant.frictions[0].rest_interval() == (-0.4, 0.4)
    from workbench.verify.simulation.assemble_multi import scenario_loop
    loop = scenario_loop(r)
    assert loop.p == 2 and loop.output_rows.shape == (2, 4)


def test_p_contact_errors_name_the_field() -> None:
    import tomllib

    doc = tomllib.loads(_TWO_ARMS % _ARRAY)
    del doc["plant"]["Bf"]
    with pytest.raises(ScenarioError, match=r"^plant.Bf: missing \(E has 2 rows"):
        parse_scenario(doc)
    doc = tomllib.loads(_TWO_ARMS % _ARRAY)
    doc["plant"]["friction"] = doc["plant"]["friction"][:1]
    with pytest.raises(ScenarioError, match=r"^plant.friction: 1 friction law\(s\) for the 2 contact"):
        parse_scenario(doc)
    doc = tomllib.loads(_TWO_ARMS % _ARRAY)
    doc["structure"] = "S6"
    doc["gains"] = {"Kp": 1.0, "Kd": 1.0}
    with pytest.raises(ScenarioError, match="structure"):
        parse_scenario(doc)


def test_two_contact_stage_scenario_gains_have_p_rows() -> None:
    r = get_scenario("two-contact-stage-scenario").resolve()
    assert r.plant.contacts == 2 and r.gains["k"].shape == (2, 2) and r.gains["L"].shape == (4, 2)
    assert len(r.compensations) == 2
    from workbench.verify.simulation.assemble import closed_loop, one_contact_loop

    assert closed_loop(r).p == 2          # the p-contact ClosedLoop
    with pytest.raises(ValueError, match="has 2 friction contacts; chart handles one contact"):
        one_contact_loop(r, "chart")
