"""One verdict rule for every number of friction contacts (docs/ARCHITECTURE.md, pipeline).

A limit-cycle search start that is neither at rest nor recurrent up to the horizon cap
(``undecided``), or one the search's wall-time cap skipped, makes the verdict fail with the same
reason for the two-contact stage (p = 2) as for the one-contact rotating arm (p = 1). The
searches are the real ones; only their budget is made too small for a decision:

* undecided: every start is followed for 1 ms with a horizon cap of 1 ms (``horizon`` and
  ``horizon_cap_factor`` of :func:`workbench.verify.orbits.search.search_cycles`), far below
  the loops' time constants (the stage rests after ~1 s, the arm after seconds), so no start can
  rest or recur;
* skipped: the search's wall-time cap :data:`workbench.pipeline.SEARCH_WALL_S` set to 0 s.

The trajectories from the scenarios' own initial conditions keep the full horizon, so the
search is the only failed condition.
"""
from __future__ import annotations

import re

import pytest

from workbench import pipeline
from workbench.pipeline import Verdict, run_verification
from workbench.verify.orbits import search as search_module

#: the two-contact stage (S5, p = 2) and a one-contact S5 design (the §6.5 arm) that both pass
#: with the default search (tests/cli/test_multi_cli.py, tests/end_to_end/test_verdicts.py)
P2, P1 = "two-contact-stage-scenario", "thesis-6.5-rotating-arm"


def _tiny_start_budget(monkeypatch: pytest.MonkeyPatch) -> None:
    real = search_module.search_cycles

    def search_cycles(flow, box, **kw):
        kw.update(horizon=1e-3, horizon_cap_factor=1.0)
        return real(flow, box, **kw)

    monkeypatch.setattr(search_module, "search_cycles", search_cycles)


def _reason(report, pattern: str) -> str:
    hits = [r for r in report.reasons if re.match(pattern, r)]
    assert len(hits) == 1, report.reasons
    return hits[0]


UNDECIDED = r"^(\d+) search start\(s\) undecided: neither at rest nor recurrent within the horizon cap (\S+) s$"
SKIPPED = (r"^search incomplete: wall-time limit reached \(status wall_time\): (\d+) of (\d+) search start\(s\) "
           r"not searched to the end \((\d+) skipped, (\d+) stopped early\)$")


def test_two_contact_design_passes_with_the_default_search():
    rep = run_verification(P2, quick=True)
    assert rep.verdict is Verdict.PASS, rep.reasons
    assert rep.search["outcomes"]["undecided"] == 0 and rep.search["outcomes"]["skipped_wall_time"] == 0


def test_undecided_search_start_fails_a_two_contact_design_as_a_one_contact_one(monkeypatch):
    _tiny_start_budget(monkeypatch)
    p2 = run_verification(P2, quick=True)
    p1 = run_verification(P1, quick=True)
    for rep in (p2, p1):
        assert rep.verdict is Verdict.FAIL and not rep.passed
        assert rep.to_dict()["verdict"] == "fail"
        assert rep.search["outcomes"]["undecided"] > 0
        assert all(tv.passed for tv in rep.trajectory_verdicts), rep.reasons
    r2, r1 = _reason(p2, UNDECIDED), _reason(p1, UNDECIDED)
    m2, m1 = re.match(UNDECIDED, r2), re.match(UNDECIDED, r1)
    assert int(m2.group(1)) == p2.search["outcomes"]["undecided"]
    assert int(m1.group(1)) == p1.search["outcomes"]["undecided"]
    # the same sentence, up to the count: the cap is 1 ms in both
    assert m2.group(2) == m1.group(2) == "0.001"
    assert r2.replace(m2.group(1), "N", 1) == r1.replace(m1.group(1), "N", 1)
    # the p = 2 search lists what it left undecided, as the 1-contact one does
    assert p2.search["undecided"] and p2.search["undecided"][0]["simulated_s"] == pytest.approx(1e-3)
    # the two-contact stage has no other failed condition (the arm's perturbation test of its
    # equilibrium set over 1 ms may add its own reason)
    assert p2.reasons == (r2,)


def test_skipped_search_starts_fail_a_two_contact_design_as_a_one_contact_one(monkeypatch):
    monkeypatch.setattr(pipeline, "SEARCH_WALL_S", 0.0)
    p2 = run_verification(P2, quick=True)
    p1 = run_verification(P1, quick=True)
    texts = []
    for rep in (p2, p1):
        assert rep.verdict is Verdict.FAIL
        r = _reason(rep, SKIPPED)
        m = re.match(SKIPPED, r)
        assert int(m.group(3)) == rep.search["outcomes"]["skipped_wall_time"] > 0
        assert int(m.group(1)) == int(m.group(3)) + int(m.group(4))
        texts.append(re.sub(r"\d+", "N", r))
    assert texts[0] == texts[1]
    assert p2.reasons == (_reason(p2, SKIPPED),)
