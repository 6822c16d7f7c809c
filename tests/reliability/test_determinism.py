"""Determinism: same inputs and seed → the same outputs, bit for bit.

Each computation runs twice in this process and once in a fresh interpreter (no cvxpy problem
cache, no numba dispatch state, another hash seed); floats are compared through ``float.hex``,
so "equal" means bit-identical. Timings and time stamps are the only fields left out.
"""
from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np

SCRIPT = r'''
import json, sys
import numpy as np

def hexify(x):
    if isinstance(x, dict):
        return {str(k): hexify(v) for k, v in sorted(x.items()) if k not in DROP}
    if isinstance(x, (list, tuple)):
        return [hexify(v) for v in x]
    if isinstance(x, np.ndarray):
        return hexify(x.tolist())
    if isinstance(x, (bool, np.bool_)) or x is None or isinstance(x, str):
        return x if not isinstance(x, np.bool_) else bool(x)
    if isinstance(x, (int, np.integer)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        return float(x).hex()
    return repr(x)

DROP = {"wall_time_s", "timings", "solve_time_s", "created", "stats", "timings_s", "timing", "time_s"}

def simulate_case():
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import simulate
    out = {}
    for name in ("thesis-4.4-rotating-arm", "thesis-6.5-rotating-arm", "thesis-7.5-inexact"):
        r = get_scenario(name).resolve()
        tr = simulate(closed_loop(r), initial_state(r), 20.0)
        out[name] = {"t": tr.t, "z": tr.z, "modes": tr.modes, "status": str(tr.status),
                     "events": [e.to_dict() for e in tr.events]}
    return out

def synthesize_case():
    from workbench.models.library import get_plant
    from workbench.synthesis import synthesize
    out = {}
    for objective in ("feasible", "min-gain", "max-decay"):
        gs = synthesize(get_plant("rotating-arm-6.1"), objective=objective)
        d = gs.to_dict()
        out[objective] = {k: d[k] for k in ("N", "L", "k", "decay_rate", "lambda", "certificate")}
    return out

def cycles_case():
    from workbench.pipeline import find_cycles
    return find_cycles("thesis-4.4-rotating-arm", quick=True, seed=3)

def verification_case():
    from workbench.pipeline import run_verification
    out = {}
    for name in ("thesis-4.4-rotating-arm", "thesis-6.5-rotating-arm"):
        rep = run_verification(name, quick=True, seed=1)
        d = rep.to_dict()
        out[name] = {k: d[k] for k in ("verdict", "reasons", "cycles", "steady_state_error_bound",
                                        "trajectories", "search", "certificate")}
    return out

CASES = {"simulate": simulate_case, "synthesize": synthesize_case, "cycles": cycles_case,
         "verification": verification_case}

if __name__ == "__main__":
    print(json.dumps({k: hexify(f()) for k, f in CASES.items()}))
'''

_NS: dict = {}
exec(compile(SCRIPT, "determinism_script", "exec"), _NS)


def _diff(a, b, path="") -> str | None:
    """First differing path between two hexified documents (None if identical)."""
    if type(a) is not type(b):
        return f"{path}: {a!r:.80} vs {b!r:.80}"
    if isinstance(a, dict):
        for k in sorted(set(a) | set(b)):
            if k not in a or k not in b:
                return f"{path}.{k}: missing on one side"
            d = _diff(a[k], b[k], f"{path}.{k}")
            if d:
                return d
        return None
    if isinstance(a, list):
        if len(a) != len(b):
            return f"{path}: length {len(a)} vs {len(b)}"
        for i, (x, y) in enumerate(zip(a, b)):
            d = _diff(x, y, f"{path}[{i}]")
            if d:
                return d
        return None
    return None if a == b else f"{path}: {a!r:.80} vs {b!r:.80}"


def _in_process() -> dict:
    return {k: _NS["hexify"](f()) for k, f in _NS["CASES"].items()}


def test_bit_identical_in_process_and_in_a_fresh_interpreter():
    first = _in_process()
    second = _in_process()
    for case in first:
        assert _diff(first[case], second[case]) is None, (case, _diff(first[case], second[case]))
    env = os.environ | {"PYTHONHASHSEED": "12345", "WORKBENCH_QUICK": "1"}
    proc = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    fresh = json.loads(proc.stdout)
    for case in first:
        assert _diff(first[case], fresh[case]) is None, (case, _diff(first[case], fresh[case]))
    # the comparison is not vacuous: the runs produced events, cycles and certified gains
    assert len(first["simulate"]["thesis-4.4-rotating-arm"]["events"]) > 10
    assert first["cycles"]["n_cycles"] >= 1
    assert first["verification"]["thesis-4.4-rotating-arm"]["verdict"] == "fail"
    assert first["verification"]["thesis-6.5-rotating-arm"]["verdict"] == "pass"
    assert first["synthesize"]["feasible"]["certificate"]["passed"] is True


def test_seed_changes_the_search_but_not_the_verdict():
    # control for the test above: another seed gives other initial states (so bit-identity is
    # not an accident of a seed-free search), while the verdict on thesis-4.4 (a robust
    # attracting cycle, SPEC §7.3) does not depend on it
    from workbench.pipeline import find_cycles
    from workbench.verify.orbits.search import initial_states
    a = find_cycles("thesis-4.4-rotating-arm", quick=True, seed=3)
    b = find_cycles("thesis-4.4-rotating-arm", quick=True, seed=4)
    box = (a["searched"]["box"]["lo"], a["searched"]["box"]["hi"])
    assert not np.array_equal(initial_states(box, 8, seed=3), initial_states(box, 8, seed=4))
    assert np.array_equal(initial_states(box, 8, seed=3), initial_states(box, 8, seed=3))
    assert a["n_cycles"] >= 1 and b["n_cycles"] >= 1
    assert np.isclose(a["cycles"][0]["period"], b["cycles"][0]["period"], rtol=1e-6)
