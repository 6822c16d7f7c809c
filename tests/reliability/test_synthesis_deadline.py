"""A robust synthesis keeps its time limit: the ~2,000 plant builds and vertex checks of the
``--robust`` box (not LMI solves) stop at the deadline too, and a cut synthesis is
``incomplete`` (exit 4, phase ``synthesis``), never gains.

The library cases call :func:`workbench.pipeline.synthesize_gains` under
:func:`workbench.synthesis.time_limit.solver_time_limit` and
:func:`workbench.pipeline.synthesize_and_verify` under a wall-time budget; the command-line case
runs the installed entry point with a budget set just past the measured start-up.
"""
from __future__ import annotations

import dataclasses
import json
import time

import numpy as np
import pytest

from .conftest import cli

ARM = "thesis-6.5-rotating-arm"
STAGE = "two-contact-stage-scenario"
#: the exit status of a result cut short (docs/cli.md)
EXIT_INCOMPLETE = 4
#: the README's promise is budget + 10 %; the 50 ms absorb the loaded 2-core machine's
#: scheduling of the one step (a plant build, a vertex check, one solve's unpacking) that is
#: running when the deadline passes
SLACK, EXTRA_S = 1.10, 0.05


@dataclasses.dataclass(frozen=True)
class _Done:
    synthesised_gain_set: object = None


def _robust(sc: str = ARM) -> dict:
    from workbench.pipeline import synthesize_gains

    return synthesize_gains(sc, robust_pct=10.0)


@pytest.fixture(scope="module")
def uncut_robust_arm():
    """The robust arm design without a limit, with its wall time [s]: the shorter of two warm
    runs (a busy machine stretches one run; a budget set from a stretched time might not cut)."""
    _robust()
    times = []
    for _ in range(2):
        t0 = time.perf_counter()
        out = _robust()
        times.append(time.perf_counter() - t0)
    return out, min(times)


def test_robust_synthesis_stops_at_its_time_limit(uncut_robust_arm):
    """A quarter of the uncut robust synthesis's own time: the vertex builds (2^11 corners of
    the arm's box) ran to their end before the first solve looked at the clock; now the
    synthesis raises :class:`SolverTimeLimit` within the limit + 10 %."""
    from workbench.errors import SolverTimeLimit
    from workbench.synthesis.time_limit import solver_time_limit

    _, t_free = uncut_robust_arm
    limit = t_free / 4
    assert limit > 0.02, t_free                 # long enough that the check, not the clock's grain, decides
    t0 = time.perf_counter()
    with solver_time_limit(limit), pytest.raises(SolverTimeLimit) as info:
        _robust()
    took = time.perf_counter() - t0
    assert "time limit" in str(info.value), str(info.value)
    assert took <= SLACK * limit + EXTRA_S, (took, limit)


@pytest.mark.parametrize("share", [0.05, 0.3, 0.6, 0.9])
def test_robust_main_job_keeps_its_budget(uncut_robust_arm, share):
    """The main job's budget ends at several points of a robust synthesis (during the vertex
    builds, the vertex LMI solves, the controller's vertex checks): the command stops within
    budget + 10 %; cut, it is :class:`BudgetExhausted` of phase ``synthesis`` with nothing
    verified and no gains returned (a machine that ran this one much faster than the uncut
    runs may finish within the budget: then the gains are the whole design)."""
    import workbench.pipeline as pipeline
    from workbench.errors import BudgetExhausted
    from workbench.verify.budget import WORK_FRACTION, wall_time_budget

    _, t_free = uncut_robust_arm
    budget = share * t_free / WORK_FRACTION     # the synthesis gets WORK_FRACTION of the budget
    called = []

    def verify(*args, **kwargs):
        called.append(1)
        return _Done()

    t0 = time.perf_counter()
    try:
        with wall_time_budget(budget):
            report = pipeline.synthesize_and_verify(ARM, robust_pct=10.0, quick=True, verify=verify)
    except BudgetExhausted as exc:
        assert exc.phase == "synthesis" and exc.exit_code == EXIT_INCOMPLETE, str(exc)
        assert "by the synthesis" in str(exc) and called == [], str(exc)
    else:
        assert called == [1] and report.synthesised_gain_set is not None
        assert share >= 0.6, (share, t_free)      # a cut this early cannot be outrun
    took = time.perf_counter() - t0
    assert took <= SLACK * budget + EXTRA_S, (took, budget)


def test_robust_design_is_unchanged_by_a_limit_it_does_not_reach(uncut_robust_arm):
    """A limit that is not hit changes nothing: the same gains and certificate, bit for bit."""
    from workbench.synthesis.time_limit import solver_time_limit

    free, _ = uncut_robust_arm
    with solver_time_limit(600.0):
        kept = _robust()
    for key in ("N", "L", "k"):
        assert np.array_equal(np.asarray(free[key], float), np.asarray(kept[key], float)), key
    assert free["certificate"] == kept["certificate"]


def test_robust_synthesize_and_verify_keeps_its_budget_from_the_command_line(tmp_path):
    """``synthesize-and-verify --robust 10 --wall-time W`` on the two-contact stage (a robust
    synthesis of seconds: 2^11 corners) with W set so that the budget ends soon after the
    uninterruptible start-up (the imports, the simulator's load, the scenario's parse), which is
    measured first (``--wall-time 0.1`` stops right after it, naming it): the command stops
    within W + 10 %, exit 4, phase ``synthesis`` (it ran the whole synthesis first). When this
    run's start-up alone is longer than the measured one the command stops in phase
    ``start-up`` instead; then W is raised past it and the run repeated (four tries). (Before the
    vertex builds looked at the clock they overran the deadline by about a second: beyond the
    10 % of a budget of a few seconds, within it where the start-up alone takes ten.)"""
    probe = cli("synthesize-and-verify", STAGE, "--wall-time", "0.1", "--json", cwd=tmp_path, timeout=600)
    assert probe.returncode == EXIT_INCOMPLETE, probe.stderr[-1500:]
    start_up = json.loads(probe.stdout)["wall_time"]["elapsed_s"]
    phases = []
    for margin in (0.2, 0.4, 0.8, 1.6):       # seconds of work after the start-up, raised on each try
        budget = round((start_up + margin) / 0.9, 2)     # the work gets 0.9 of the budget
        proc = cli("synthesize-and-verify", STAGE, "--robust", "10", "--wall-time", f"{budget:g}", "--json",
                   cwd=tmp_path, timeout=600)
        assert proc.returncode in (1, EXIT_INCOMPLETE), proc.stderr[-1500:]
        data = json.loads(proc.stdout)
        info = data["wall_time"]
        phases.append(data.get("phase"))
        if data.get("phase") == "start-up":
            start_up = max(start_up, info["elapsed_s"])
            continue
        # the elapsed time is the command's own clock from the process's start; 0.25 s for the
        # report after the phase's end on a busy machine
        assert info["elapsed_s"] <= SLACK * budget + 0.25, (budget, info, data.get("phase"))
        break
    assert phases[-1] == "synthesis", phases
    assert data["status"] == "incomplete" and proc.returncode == EXIT_INCOMPLETE
    assert "gains" not in data and "L" not in data, sorted(data)
