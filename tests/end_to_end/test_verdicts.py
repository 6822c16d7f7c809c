"""Verdicts you can trust: the CLI's verdict on the thesis's own cases, with exit codes.

Each case runs ``workbench verify SCENARIO --param ... --json`` (the ``workbench`` next to
``sys.executable``) and checks the exit code (0 pass, 1 fail) and, for a fail, that the reasons
name a stable limit cycle. Where the expected verdicts come from:

* Section 4.5 (rotating arm, S3 with the decay parameter r): the stable symmetric cycle branch of
  the thesis's Fig. 4.8 exists for r up to the fold near r = 17.736 (our continuation,
  ``workbench bifurcate thesis-4.5-rotating-arm --param-name r``), so r = 12 and r = 15 fail;
  beyond the fold (r = 18.5) trajectories rest: pass. At r = 12 the cycle (amplitude ≈ 0.026 rad)
  coexists with a locally attracting rest point and is not reached from the box starts — only
  from the starts around the equilibrium set and the escaping perturbation starts.
* Section 3.2 (flexible servo, S1): Kc = 5.2e-4 oscillates (thesis §3.2, the limit cycle above the
  critical gain), Kc = 4.9e-4 rests.
* Section 5.5 (reduced-order observer, S4): L = 95 > Lc⁺ = 94.44 is the thesis's working design
  (unique equilibrium, bound 0); it must pass with the exact stick-leaving rule.
* Table 4.3 pole set 3 (S3): a stable cycle not reached from the scenario's own start; poles
  −10 ± 4i / −12 ± 4i: a small stable cycle coexisting with the attracting rest point.
* Section 7.5 (inexact compensation, S6, α = 1.2): Kd = 0.8 passes, Kd = 0.2 oscillates (Hopf-type
  boundary near Kd ≈ 0.2444, thesis Fig. 7.x).
* The default design (``workbench synthesize-and-verify``, Section 6.5) passes.

The verdict must not depend on quick mode for these cases: the quick search only has fewer box
starts; the equilibrium-set and perturbation starts that find the small cycles are the same.
"""
from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest

WORKBENCH = pathlib.Path(sys.executable).with_name("workbench")
ENV = dict(os.environ, MPLBACKEND="Agg")

CASES = [
    # (id, scenario, params, expected exit code)
    ("4.5-r12", "thesis-4.5-rotating-arm", {"r": 12}, 1),
    ("4.5-r15", "thesis-4.5-rotating-arm", {"r": 15}, 1),
    ("4.5-r18.5", "thesis-4.5-rotating-arm", {"r": 18.5}, 0),
    ("3.2-Kc5.2e-4", "thesis-3.2-flexible-servo", {"Kc": 5.2e-4}, 1),
    ("3.2-Kc4.9e-4", "thesis-3.2-flexible-servo", {"Kc": 4.9e-4}, 0),
    ("5.5-L95", "thesis-5.5-reduced-order", {"L": 95}, 0),
    ("4.3-set3", "thesis-4.4-rotating-arm", {"pc_re": -7, "pc_im": 3, "po_re": -6.519, "po_im": 1.260}, 1),
    ("4.4-small-cycle", "thesis-4.4-rotating-arm", {"pc_re": -10, "pc_im": 4, "po_re": -12, "po_im": 4}, 1),
    ("7.5-Kd0.8", "thesis-7.5-inexact", {"alpha": 1.2, "Kd": 0.8}, 0),
    ("7.5-Kd0.2", "thesis-7.5-inexact", {"alpha": 1.2, "Kd": 0.2}, 1),
]


def run(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([str(WORKBENCH), *args], capture_output=True, text=True, timeout=timeout, env=ENV)


def _params(p: dict) -> list[str]:
    out: list[str] = []
    for k, v in p.items():
        out += ["--param", f"{k}={v}"]
    return out


@pytest.mark.parametrize("case", CASES, ids=[c[0] for c in CASES])
def test_cli_verdict(case):
    _, scenario, params, code = case
    proc = run("verify", scenario, *_params(params), "--json")
    assert proc.returncode == code, (proc.returncode, proc.stdout[-2000:], proc.stderr[-2000:])
    rep = json.loads(proc.stdout)
    assert rep["verdict"] == ("pass" if code == 0 else "fail")
    searched = rep["search"]
    # the report says what was searched
    for key in ("origins", "equilibrium_radii_of_box", "horizon", "horizon_cap", "seed", "tolerances"):
        assert key in searched, key
    if code == 1:
        stable = [c for c in rep["cycles"] if c["stable"]]
        oscillating = [t for t in rep["trajectories"] if t["oscillating"]]
        assert stable or oscillating, rep["reasons"]
        assert any("stable" in r and "limit cycle found" in r for r in rep["reasons"]), rep["reasons"]
    else:
        assert rep["cycles"] == [] and rep["reasons"] == []
        assert searched["outcomes"]["undecided"] == 0


def test_table_4_3_set3_cycle_not_reached_from_own_start():
    """Pole set 3: the scenario's own trajectory rests, the cycle comes from the search."""
    proc = run("verify", "thesis-4.4-rotating-arm", *_params(CASES[6][2]), "--json")
    rep = json.loads(proc.stdout)
    assert proc.returncode == 1
    assert not any(t["oscillating"] for t in rep["trajectories"])
    assert [c for c in rep["cycles"] if c["stable"]]


def test_default_design_passes():
    proc = run("synthesize-and-verify", "--json")
    assert proc.returncode == 0, proc.stdout[-2000:]
    assert json.loads(proc.stdout)["verdict"] == "pass"


def test_section_5_5_final_error_shrinks_with_tolerance():
    """L = 95: with the exact stick-leaving rule the final error does not sit at the size of the
    simulator's force band (before: −2.4e−6 rad for every rtol ≥ 1e−10, i.e. stuck where
    |u| − Fs⁺ ≈ 5.5e−9 < tolF = 1e−8·Fs⁺). Independent reference: the equilibrium set is the
    single point 0 (bound 0, L > Lc⁺ [5.24]), so the error must tend to 0 and not grow as the
    tolerance is tightened beyond what the looser run can resolve: its final state is accurate to
    about its atol = 1e−2·rtol (the error itself, ~2.8e−10 rad, is below the 1e−10 of the rtol = 1e−8
    run), so each comparison allows the looser run's atol (it had 1e−12, which that run met only
    by chance: 2.4e−13 with one step-size rule after events, 2.3e−11 with another)."""
    from workbench.models.scenario import load_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.equilibria.sets import compute_equilibria
    from workbench.verify.simulation.simulator import simulate

    sc = load_scenario("thesis-5.5-reduced-order")
    res = sc.resolve({"L": 95.0})
    loop = closed_loop(res)
    assert compute_equilibria(loop).bound == 0.0
    errs = []
    rtols = (1e-8, 1e-10, 1e-12)
    for rtol in rtols:
        tr = simulate(loop, initial_state(res, 0), sc.t_end, rtol=rtol, atol=1e-2 * rtol)
        assert tr.completed
        errs.append(abs(float(tr.final_state[loop.position_index])))
    assert max(errs) < 1e-7             # well inside REST_TOL = 1e-6 (before: 2.4e-6 at rtol 1e-10)
    assert errs[2] <= errs[1] * (1 + 1e-3) + 1e-2 * rtols[1] and errs[1] <= errs[0] * (1 + 1e-3) + 1e-2 * rtols[0]


def test_stick_rule_shared_with_equilibrium_bound():
    """One rest test: the simulator's stick guards and the equilibrium-set bound use
    ``_kernels.rest_margins``; a force exactly at a bound is at rest, just past it is not."""
    from workbench.verify.simulation._kernels import rest_margins

    up, down = rest_margins(np.array([0.5735, 0.5735 + 1e-12, -0.5123, 0.0]), -0.5123, 0.5735)
    inside = (np.asarray(up) <= 0) & (np.asarray(down) <= 0)
    assert inside.tolist() == [True, False, True, True]
    u1, d1 = rest_margins(0.5735 + 1e-12, -0.5123, 0.5735)
    assert u1 > 0 and d1 < 0


def test_bifurcate_from_inside_the_branch_finds_the_fold_and_agrees_with_verify():
    """``bifurcate --from 12 --to 19`` starts inside the cycle branch: the seeds come from the
    strengthened search at several r, so the fold near r = 17.736 (our continuation of the
    Fig. 4.8 branch over [2, 19]) is found; tolerance 0.02 covers the continuation's
    step-size control. One truth: verify fails inside the interval (r = 17.5), passes beyond."""
    proc = run("bifurcate", "thesis-4.5-rotating-arm", "--param-name", "r", "--from", "12", "--to", "19", "--json")
    assert proc.returncode == 0, proc.stderr[-2000:]
    d = json.loads(proc.stdout)
    ivs = d["cycle_param_intervals"]
    assert ivs and abs(max(hi for _, hi in ivs) - 17.736) < 0.02, ivs
    assert min(lo for lo, _ in ivs) <= 12.0 + 1e-9
    p = run("verify", "thesis-4.5-rotating-arm", "--param", "r=17.5", "--json")
    assert p.returncode == 1, p.stdout[-1500:]


WALK = [
    # scenario, parameter, values, bifurcate range, fixed parameters
    ("thesis-4.5-rotating-arm", "r", (3, 6, 9, 12, 15, 17.5, 18.5), (2.0, 19.0), {}),
    ("thesis-3.2-flexible-servo", "Kc", (4.9e-4, 4.97e-4, 5.0e-4, 5.2e-4), (4.8e-4, 5.3e-4), {}),
    ("thesis-7.5-inexact", "Kd", (0.2, 0.23, 0.3), (0.15, 0.35), {"alpha": 1.2}),
]


@pytest.mark.slow
@pytest.mark.full  # ~6 CPU-minutes (three diagrams); the quick tier runs the CLI cases and the r ∈ [12, 19] diagram above
@pytest.mark.parametrize("walk", WALK, ids=[w[0] for w in WALK])
def test_one_truth_across_commands(walk):
    """Issue 13 item 2: for every value inside ``bifurcate``'s ``cycle_param_intervals`` the
    verdict fails and names a stable cycle; beyond the last fold it passes. The intervals are
    computed here by the continuation (not hard-coded); the values are the issue's (Section 4.5
    r; Section 3.2 Kc across the fold at Kc ≈ 4.985e-4; Section 7.5 Kd across ≈ 0.2444). A value
    within 1 % of the range of an interval end is not judged (the fold's location tolerance)."""
    from workbench.pipeline import bifurcate, run_verification

    scenario, name, values, (lo, hi), base = walk
    d = bifurcate(scenario, name, lo, hi, base).to_dict()
    ivs = [tuple(iv) for iv in d["cycle_param_intervals"]]
    assert ivs, d["notes"]
    margin = 0.01 * (hi - lo)
    last = max(b for _, b in ivs)
    for v in values:
        inside = any(a + margin < v < b - margin for a, b in ivs) or any(
            abs(a - lo) < 1e-12 and lo <= v < b - margin for a, b in ivs)
        beyond = v > last + margin
        if not (inside or beyond):
            continue
        rep = run_verification(scenario, base | {name: v})
        if inside:
            assert rep.verdict == "fail", (v, ivs)
            assert any(("limit cycle found" in r and "stable" in r) or "keeps oscillating" in r
                       for r in rep.reasons), (v, rep.reasons)
        else:
            assert rep.verdict == "pass", (v, ivs, rep.reasons)
