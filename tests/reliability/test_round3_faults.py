"""Reliability round 3: answers that stay true under faults, and nothing lost.

The comparison "without compensation" really runs at scale 0; the cache deletes only its own
files and survives special files; a damaged or unusable numba cache costs a recompilation,
never the run; huge integers in a gain set are one-line input errors; sampled runs keep the
trajectory cap.
"""
from __future__ import annotations

import json
import os
import pathlib

import numpy as np
import pytest

from .conftest import cli

ARM = "thesis-6.5-rotating-arm"
INEXACT = "thesis-7.5-inexact"


# ------------------------------------------------------------- "without compensation" is s = 0
def test_without_compensation_ignores_the_gain_files_scale(gainset_file, tmp_path):
    """A gain file that stores ``params.gains.scale = 1`` (as ``synthesize-and-verify -o``
    writes it): the comparison "without compensation" must still run at scale 0.

    Reference: the compensated analysis of the same gains with the scale gain set to 0
    explicitly (by definition the loop without compensation, another code path). Same loop,
    same initial state, same simulator: equal to round-off (1e-9 absolute against a final error
    of about 0.07; the bug gave the compensated loop's error, ≈ 1e-12)."""
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import analyse_loop, gains_from_gainset

    data = json.loads(gainset_file.read_text())
    data["params"]["gains"] = {"scale": 1.0}
    path = tmp_path / "g.json"
    path.write_text(json.dumps(data))
    sc = load_scenario(ARM)
    gains = gains_from_gainset(path, sc)
    assert float(gains["scale"]) == 1.0
    ref = analyse_loop(sc, gains={**gains, "scale": 0.0}).trajectories[0].final_error
    compensated = analyse_loop(sc, gains=gains).trajectories[0].final_error
    got = analyse_loop(sc, gains=gains, compensation=False).trajectories[0].final_error
    assert abs(ref) > 0.01 and abs(compensated) < 1e-6, (ref, compensated)
    assert got == pytest.approx(ref, abs=1e-9)
