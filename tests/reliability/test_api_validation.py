"""The Python API validates as the CLI does and raises the project's errors.

Every misuse below is a call a notebook user makes by mistake: it must fail at once with an
:class:`~workbench.errors.InputError` (one line naming the argument), never a bare
``AttributeError``/``TypeError``/``IndexError`` from deep inside, and never run (a count of 0
"passing", an infinite tolerance ending ``nonfinite``). The limits are the CLI's
(``workbench.models.validate.LIMITS``).
"""
from __future__ import annotations

import math

import pytest

import workbench as wb
from workbench.errors import InputError, PlantError

from .conftest import assert_one_line

ARM = "thesis-6.5-rotating-arm"


@pytest.fixture(scope="module")
def arm():
    sc = wb.get_scenario(ARM)
    res = sc.resolve()
    return sc, res, wb.closed_loop(res)


MISUSES = {
    "get_plant-unknown": (lambda sc, res, loop: wb.get_plant("nope"), "plant"),
    "get_plant-list": (lambda sc, res, loop: wb.get_plant(["x"]), "plant"),
    "closed_loop-of-a-scenario": (lambda sc, res, loop: wb.closed_loop(sc), "resolve"),
    "closed_loop-None": (lambda sc, res, loop: wb.closed_loop(None), "resolved"),
    "synthesize-None": (lambda sc, res, loop: wb.synthesize(None), "plant"),
    "initial_state-index-5": (lambda sc, res, loop: wb.initial_state(res, 5), "index"),
    "initial_state-index-str": (lambda sc, res, loop: wb.initial_state(res, "a"), "index"),
    "initial_state-of-a-scenario": (lambda sc, res, loop: wb.initial_state(sc), "resolved"),
    "run_verification-gains-int": (lambda sc, res, loop: wb.run_verification(sc, gains=5), "gains"),
    "run_verification-missing-gain-file": (lambda sc, res, loop: wb.run_verification(sc, gains="missing.json"),
                                           "missing.json"),
    "run_verification-n_search-0": (lambda sc, res, loop: wb.run_verification(sc, n_search=0), "n_search"),
    "find_cycles-n_search--3": (lambda sc, res, loop: wb.find_cycles(sc, n_search=-3), "n_search"),
    "run_verification-of-a-resolved": (lambda sc, res, loop: wb.run_verification(res), "scenario"),
    "run_verification-int": (lambda sc, res, loop: wb.run_verification(5), "scenario"),
    "bifurcate-reversed-range": (lambda sc, res, loop: wb.bifurcate(sc, "k", 5, 1), "k"),
    "bifurcate-infinite-range": (lambda sc, res, loop: wb.bifurcate(sc, "k", 1, math.inf), "k"),
    "bifurcate-unknown-parameter": (lambda sc, res, loop: wb.bifurcate(sc, "zz", 1, 2), "param-name"),
    "tune-negative-margin": (lambda sc, res, loop: wb.tune_parameter(sc, "k", 50, 100, margin=-0.1), "margin"),
    "tune-reversed-range": (lambda sc, res, loop: wb.tune_parameter(sc, "k", 100, 50), "k"),
    "simulate-rtol-inf": (lambda sc, res, loop: wb.simulate(loop, wb.initial_state(res), 1.0, rtol=math.inf),
                          "rtol"),
    "simulate-atol-negative": (lambda sc, res, loop: wb.simulate(loop, wb.initial_state(res), 1.0, atol=-1.0),
                               "atol"),
    "simulate-not-a-loop": (lambda sc, res, loop: wb.simulate("loop", [1.0], 1.0), "loop"),
}


@pytest.mark.parametrize("case", list(MISUSES))
def test_api_misuse_is_an_input_error_naming_the_argument(arm, case):
    call, field = MISUSES[case]
    with pytest.raises(InputError) as info:
        call(*arm)
    msg = assert_one_line(info.value)
    assert field in msg, msg


def test_get_plant_unknown_is_a_plant_error_listing_the_choices():
    with pytest.raises(PlantError, match="choose from .*rotating-arm-6.1"):
        wb.get_plant("nope")


def test_run_verification_accepts_a_gain_set_path(gainset_file):
    """``gains=`` a gain-set file path reads the file (as ``--gains`` does): the same report as
    the gains read by :func:`workbench.pipeline.gains_from_gainset`."""
    from workbench.pipeline import gains_from_gainset

    sc = wb.get_scenario(ARM)
    by_path = wb.run_verification(sc, gains=str(gainset_file), n_search=2)
    by_map = wb.run_verification(sc, gains=gains_from_gainset(gainset_file, sc), n_search=2)
    assert by_path.verdict == by_map.verdict
    assert by_path.to_dict()["gains"] == by_map.to_dict()["gains"]
