"""IDIM-LS on the EMPS benchmark record against the benchmark's published IDIM-LS values.

Reference values: Janot, Gautier, Brunot, "Data set and reference models of EMPS" (2019), as
quoted in ../shared/data/emps/README.md: M = 95.1089 kg, Fv = 203.5034 N s/m, Fc = 20.3935 N,
offset = -3.1648 N. Tolerance 1 %: the benchmark filtered at 100 Hz, used every sample and
plain least squares; the default method here chooses its cutoff from the data, excludes the
samples below the velocity noise and instruments the acceleration by the recorded reference, and
these choices move the estimates by a few tenths of a percent (less than the 95 % intervals,
which are ~0.5 % for M and ~3 % for Fv and Fc).
"""
from __future__ import annotations

import pytest

from tests.identify.emps import COLUMNS, GAIN, emps_path

PUBLISHED = {"J": 95.1089, "Fv": 203.5034, "Fc": 20.3935, "offset": -3.1648}


@pytest.fixture(scope="module")
def emps():
    from workbench.identify import identify, load_record

    rec = load_record(emps_path(), COLUMNS, GAIN)
    return identify(rec)


def test_default_method_matches_the_published_idim_ls_values(emps):
    for name, ref in PUBLISHED.items():
        p = emps.parameters[name]
        assert p.identifiable, (name, p.reason)
        assert abs(p.value / ref - 1.0) < 0.01, (name, p.value, ref)
        assert p.low <= ref <= p.high, (name, p.low, p.high, ref)


def test_stribeck_drop_is_reported_not_identifiable(emps):
    assert emps.law == "coulomb"
    for name in ("Fs", "vs"):
        p = emps.parameters[name]
        assert not p.identifiable and p.value is None and p.low is None
        assert "fell back to Coulomb" in p.reason
    assert emps.fit["fallbacks"] and emps.fit["fallbacks"][0]["law"].startswith("stribeck-exp")


def test_intervals_are_hac_not_ordinary(emps):
    # the data README: residual lag-1 autocorrelation ~0.95, ordinary errors ~15-20x too small
    assert emps.fit["residual_lag1_autocorrelation"] > 0.9
    assert emps.fit["hac_over_ols_std"]["Fv"] > 5.0
    assert emps.to_dict()["parameters"]["J"]["unit"] == "kg"
