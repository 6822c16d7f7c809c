"""Keep gain sets under test: ``assert_verified(scenario, gains)`` in a team's own CI.

Example
-------
>>> from workbench.testing import assert_verified
>>> def test_arm_gains():
...     assert_verified("thesis-6.5-rotating-arm", "gains/arm.json")

The check is exactly ``workbench verify SCENARIO --gains FILE``: the certificate (where the
structure has one), the limit-cycle search and the steady-state bound must all pass. On failure
the assertion message lists every reason and what was searched.
"""
from __future__ import annotations

import os
from collections.abc import Mapping
from typing import Any

from workbench.pipeline import VerificationReport, run_verification

__all__ = ["assert_verified", "verify_gainset"]


def verify_gainset(scenario: Any, gains: str | os.PathLike[str] | Mapping[str, Any] | None = None, *,
                   params: Mapping[str, float] | None = None, quick: bool | None = None,
                   seed: int = 0) -> VerificationReport:
    """Run the verification of ``gains`` (a gain-set JSON path, a mapping of gains, or None for
    the scenario's own) on ``scenario`` (name, path or :class:`Scenario`)."""
    from workbench.models.scenario import as_scenario
    from workbench.pipeline import gains_from_gainset

    sc = as_scenario(scenario)
    g = gains if gains is None or isinstance(gains, Mapping) else gains_from_gainset(gains, sc)
    if gains is not None and not isinstance(gains, Mapping):
        from workbench.pipeline import design_from_gainset

        params = design_from_gainset(gains, sc) | dict(params or {})
    return run_verification(sc, params, gains=g, quick=quick, seed=seed)


def assert_verified(scenario: Any, gains: str | os.PathLike[str] | Mapping[str, Any] | None = None, *,
                    params: Mapping[str, float] | None = None, quick: bool | None = None,
                    seed: int = 0) -> VerificationReport:
    """Assert that the gain set verifies (verdict ``pass``); return the report."""
    report = verify_gainset(scenario, gains, params=params, quick=quick, seed=seed)
    if not report.passed:
        s = report.search
        raise AssertionError(
            f"{report.scenario}: verdict {report.verdict}: " + "; ".join(report.reasons)
            + f" [searched {s.get('n_initial')} initial states, horizon {s.get('horizon')} s, seed {s.get('seed')}]")
    return report
