"""The Python route takes what the CLI takes and gives the same answers: plain numbers for gains
and initial states, one set of synthesis defaults, the report's gain set as a GainSet, S5
scenarios that leave the synthesised gains out."""
from __future__ import annotations

import inspect
import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

from workbench.errors import ScenarioError
from workbench.models.plant import FrictionalPlant
from workbench.models.scenario import Scenario, load_scenario

ROOT = pathlib.Path(__file__).resolve().parents[2]
BIN = pathlib.Path(sys.executable).with_name("workbench")


def _axis() -> FrictionalPlant:
    """The 1-DOF linear axis of docs/first-plant: 2.5 kg, viscous 4 N·s/m, Stribeck 3 → 3.6 N."""
    import control

    m, c = 2.5, 4.0
    sys_ = control.ss([[0, 1], [0, -c / m]], [[0], [1 / m]], [[1, 0]], 0,
                      states=["position [m]", "velocity [m/s]"])
    return FrictionalPlant.from_statespace(
        sys_, E=[[0, 1]], name="axis",
        friction={"law": "stribeck-exp", "Fc": 3.0, "Fs": 3.6, "vs": 0.01, "delta": 2.0})


def test_scenario_takes_plain_numbers() -> None:
    """gains={"N": [-250, -31]} used to crash with AttributeError ('list' has no is_number)."""
    sc = Scenario(name="axis", plant=_axis(), structure="S5", gains={"N": [-250, -31]},
                  design={}, initial=[[0.05, 0.0]], t_end=5.0)
    res = sc.resolve(partial=True)
    np.testing.assert_array_equal(res.gains["N"], [[-250.0, -31.0]])
    assert res.gains["scale"] == 1.0                      # the structure's default scale
    assert sc.initial[0].x0 == (0.05, 0.0) and sc.initial[0].xhat0 == (0.0, 0.0)
    assert sc.synthesised_gains == ("L", "k")
    given = sc.resolve(gains={"L": np.array([[1.0], [2.0]]), "k": [[3]]})
    assert given.gains_dict()["L"] == [[1.0], [2.0]] and given.gains_dict()["k"] == [[3.0]]


def test_scenario_refuses_bad_python_input_naming_the_field() -> None:
    with pytest.raises(ScenarioError, match=r"gains\.K: not a gain of structure S5"):
        Scenario(name="x", plant=_axis(), structure="S5", gains={"K": [1, 2]}, design={}, initial=[[0, 0]])
    with pytest.raises(ScenarioError, match=r"initial\[0\]: expected x0"):
        Scenario(name="x", plant=_axis(), structure="S5", gains={"N": [-1, -1]}, design={},
                 initial=[["a", 0]])
    sc = Scenario(name="x", plant=_axis(), structure="S5", gains={"N": [-1, -1]}, design={}, initial=[[0, 0]])
    with pytest.raises(ScenarioError, match=r"gains\.L: not given; structure S5 synthesises L, k"):
        sc.resolve()


def test_one_set_of_synthesis_defaults() -> None:
    """synthesize_gains defaulted to 'feasible' and synthesis.synthesize to LQR while the CLI used
    min-gain: the same plant got different gains silently."""
    from workbench import cli, pipeline
    from workbench.synthesis import design
    from workbench.synthesis.defaults import DEFAULT_OBJECTIVE

    assert DEFAULT_OBJECTIVE == "min-gain"
    for fn in (pipeline.synthesize_gains, pipeline.synthesize_and_verify, design.synthesize):
        assert inspect.signature(fn).parameters["objective"].default == DEFAULT_OBJECTIVE, fn
    for fn in (pipeline.synthesize_gains, pipeline.synthesize_and_verify):
        assert inspect.signature(fn).parameters["controller"].default == "scenario", fn
    for fn in (cli.synthesize, cli.synthesize_and_verify):
        assert inspect.signature(fn).parameters["objective"].default.default == DEFAULT_OBJECTIVE, fn


@pytest.mark.slow
def test_python_and_cli_synthesise_the_same_gains(tmp_path: pathlib.Path) -> None:
    from workbench.pipeline import synthesize_and_verify, synthesize_gains

    env = os.environ | {"MPLBACKEND": "Agg"}
    p = subprocess.run([str(BIN), "synthesize", "thesis-6.5-rotating-arm", "--json"], capture_output=True,
                       text=True, env=env)
    assert p.returncode == 0, p.stderr
    cli_gains = json.loads(p.stdout)
    py = synthesize_gains("thesis-6.5-rotating-arm")
    # same solver, same data, same defaults: the same doubles up to the solver's reproducibility
    np.testing.assert_allclose(py["L"], cli_gains["L"], rtol=1e-9)
    np.testing.assert_allclose(py["k"], cli_gains["k"], rtol=1e-9)
    report = synthesize_and_verify("thesis-6.5-rotating-arm")
    np.testing.assert_allclose(report.gains["L"], cli_gains["L"], rtol=1e-9)


@pytest.mark.slow
def test_report_hands_back_a_gain_set_and_names_what_was_synthesised() -> None:
    from workbench.pipeline import synthesize_and_verify
    from workbench.synthesis.gainset import GainSet

    sc = load_scenario(ROOT / "examples" / "s5-design.toml")   # gives N only
    assert sc.synthesised_gains == ("L", "k")
    report = synthesize_and_verify(sc)
    assert report.synthesis["synthesised"] == ["L", "k"] and "replaced" not in report.synthesis
    gs = GainSet.from_dict(report.synthesis)               # failed: unknown field 'controller'
    assert isinstance(report.gain_set, GainSet)
    np.testing.assert_array_equal(gs.L, report.gain_set.L)
    np.testing.assert_allclose(np.asarray(report.gains["L"]), gs.L)
    np.testing.assert_allclose(np.asarray(report.gains["N"]), [[-8.0, -0.9]])


def test_coulomb_static_refusal_explains_the_options_and_exits_as_documented(tmp_path: pathlib.Path) -> None:
    """Coulomb + static friction, the data of a data sheet, has no finite sector bound: the
    refusal names the ways forward, and the exit status is the one docs/cli.md gives for a
    design with no certificate (1; 2 is for invalid input)."""
    toml = tmp_path / "cs.toml"
    toml.write_text('name = "axis-cs"\nstructure = "S5"\nt_end = 5.0\n[plant]\nname = "axis"\n'
                    'A = [[0, 1], [0, -1.6]]\nB = [0, 0.4]\nC = [[1, 0]]\nE = [[0, 1]]\n'
                    '[plant.friction]\nlaw = "coulomb-static"\nFc = 3.0\nFs = 3.6\n'
                    '[gains]\nN = [-250, -31]\n[[initial]]\nx0 = [0.05, 0.0]\n')
    p = subprocess.run([str(BIN), "synthesize", str(toml)], capture_output=True, text=True,
                       env=os.environ | {"MPLBACKEND": "Agg"})
    assert p.returncode == 1, (p.returncode, p.stderr)
    err = p.stderr.strip()
    assert err.startswith("error:") and len(err.splitlines()) == 1
    for option in ("no finite sector bound", "workbench identify", "Stribeck velocity vs", "-60",
                   "Coulomb level"):
        assert option in err, option
    doc = (ROOT / "docs" / "cli.md").read_text()
    assert "1 `fail` (a design that does not verify) or no certified design" in doc
    fmt = (ROOT / "docs" / "scenario-format.md").read_text()
    assert "| `coulomb-static` |" in fmt and "only when Fs = Fc" in fmt
