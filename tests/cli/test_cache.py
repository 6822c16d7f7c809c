"""The content-keyed cache (workbench/cache.py): a hit gives exactly what a
rebuild gives, a changed input or changed code misses, and a broken entry or folder only costs
the rebuild. Every test uses its own temporary cache folder (never the user's)."""
from __future__ import annotations

import os
import pathlib
import subprocess
import sys
import warnings

import pytest

from workbench import cache

BIN = pathlib.Path(sys.executable).with_name("workbench")
ROOT = pathlib.Path(__file__).resolve().parents[2]


@pytest.fixture
def folder(tmp_path, monkeypatch) -> pathlib.Path:
    d = tmp_path / "cache"
    monkeypatch.setenv(cache.ENV_DIR, str(d))
    monkeypatch.delenv(cache.ENV_SWITCH, raising=False)
    return d


def _counting(value):
    calls = []

    def build():
        calls.append(1)
        return value

    return build, calls


def test_hit_returns_the_stored_value_without_building(folder):
    build, calls = _counting({"x": [0.1, 1e-300, float("inf")], "t": (1, "a")})
    first = cache.cached("unit", [0.1, "a"], build)
    second = cache.cached("unit", [0.1, "a"], build)
    assert calls == [1] and first == second
    assert second["t"] == (1, "a")            # pickled, so types survive (a tuple stays a tuple)
    assert len(list(folder.iterdir())) == 1   # one entry, no temporary file left behind


def test_other_parts_kind_or_code_miss(folder, monkeypatch):
    build, calls = _counting(1)
    cache.cached("unit", [0.1], build)
    cache.cached("unit", [0.1 + 1e-16], build)    # floats enter the key exactly
    cache.cached("other", [0.1], build)
    assert len(calls) == 3
    key = cache.entry_key("unit", [0.1])
    monkeypatch.setattr(cache, "_source_digest", lambda: "edited sources")
    assert cache.entry_key("unit", [0.1]) != key   # a change of the code misses every entry
    cache.cached("unit", [0.1], build)
    assert len(calls) == 4


@pytest.mark.parametrize("damage", ["truncate", "flip", "garbage"])
def test_a_damaged_entry_is_rebuilt_and_replaced(folder, damage):
    build, calls = _counting([1.0, 2.0])
    cache.cached("unit", [], build)
    path = cache.entry_path("unit", [])
    raw = path.read_bytes()
    path.write_bytes({"truncate": raw[: len(raw) // 2], "flip": raw[:-1] + bytes([raw[-1] ^ 1]),
                      "garbage": b"not an entry"}[damage])
    assert cache.cached("unit", [], build) == [1.0, 2.0] and len(calls) == 2
    assert cache.cached("unit", [], build) == [1.0, 2.0] and len(calls) == 2   # replaced by a good one


def test_switched_off_builds_every_time_and_writes_nothing(folder, monkeypatch):
    monkeypatch.setenv(cache.ENV_SWITCH, "0")
    build, calls = _counting(3)
    assert cache.cached("unit", [], build) == 3 and cache.cached("unit", [], build) == 3
    assert len(calls) == 2 and not folder.exists()


def test_an_unwritable_folder_only_costs_the_rebuild(tmp_path, monkeypatch):
    blocker = tmp_path / "a-file"
    blocker.write_text("x")
    monkeypatch.setenv(cache.ENV_DIR, str(blocker / "cache"))   # below a file: cannot be created
    build, calls = _counting(4)
    assert cache.cached("unit", [], build) == 4 and cache.cached("unit", [], build) == 4
    assert len(calls) == 2


def test_a_failing_build_stores_nothing(folder):
    def build():
        raise ValueError("bad input")

    for _ in range(2):
        with pytest.raises(ValueError, match="bad input"):
            cache.cached("unit", [], build)
    assert not folder.exists() or not list(folder.iterdir())


def test_warnings_of_the_build_are_issued_again_on_a_hit(folder):
    def build():
        warnings.warn("overflow in something", RuntimeWarning)
        return 5

    seen = []
    for _ in range(2):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("default")
            assert cache.cached("unit", [], build) == 5
        seen.append([(w.category, str(w.message), w.filename, w.lineno) for w in caught])
    assert seen[0] == seen[1] and len(seen[0]) == 1 and seen[0][0][0] is RuntimeWarning


def test_default_folder_follows_xdg(monkeypatch, tmp_path):
    monkeypatch.delenv(cache.ENV_DIR, raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert cache.cache_dir() == tmp_path / "workbench"
    monkeypatch.delenv("XDG_CACHE_HOME")
    assert cache.cache_dir() == pathlib.Path.home() / ".cache" / "workbench"


# ----------------------------------------------------------------------------- through the CLI
def _run(args, folder: pathlib.Path, on: bool = True) -> subprocess.CompletedProcess:
    env = os.environ | {"WORKBENCH_QUICK": "1", "MPLBACKEND": "Agg", cache.ENV_DIR: str(folder),
                        cache.ENV_SWITCH: "1" if on else "0"}
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=300, env=env)


COMMANDS = [
    ["plants"],
    ["scenarios", "--json"],
    ["describe", "thesis-6.5-rotating-arm", "--json"],
    ["describe", "two-contact-stage-scenario"],
    ["describe", str(ROOT / "examples" / "s6-undercompensated.toml"), "--param", "Kp=0.3", "--json"],
]


@pytest.mark.parametrize("args", COMMANDS, ids=lambda a: " ".join(a[:2]))
def test_cli_output_is_identical_with_and_without_the_cache(args, tmp_path):
    folder = tmp_path / "cache"
    miss, hit, off = _run(args, folder), _run(args, folder), _run(args, folder, on=False)
    assert miss.returncode == 0, miss.stderr
    assert len(list(folder.iterdir())) == 1            # the miss stored one entry, the hit read it
    for proc in (hit, off):
        assert (proc.returncode, proc.stdout, proc.stderr) == (miss.returncode, miss.stdout, miss.stderr)


def test_a_changed_scenario_file_or_param_misses(tmp_path):
    folder = tmp_path / "cache"
    src = (ROOT / "workbench" / "models" / "library" / "scenarios" / "thesis-7.5-inexact.toml").read_text()
    path = tmp_path / "s.toml"
    path.write_text(src)
    import json

    first = json.loads(_run(["describe", str(path), "--json"], folder).stdout)
    path.write_text(src.replace("Kp = 1.0", "Kp = 2.0"))          # same path, new content
    second = json.loads(_run(["describe", str(path), "--json"], folder).stdout)
    third = json.loads(_run(["describe", str(path), "--json", "--param", "Kd=0.5"], folder).stdout)
    assert (first["design"]["Kp"], second["design"]["Kp"], third["design"]["Kd"]) == (1.0, 2.0, 0.5)
    assert len(list(folder.iterdir())) == 3
    # a bad value is reported from the real code path every time (never cached)
    for _ in range(2):
        bad = _run(["describe", str(path), "--param", "nope=1"], folder)
        assert bad.returncode == 2 and bad.stderr.startswith("error: param: unknown name 'nope'"), bad.stderr
    assert len(list(folder.iterdir())) == 3


# ----------------------------------------------------------------------------- the numeric closed loop
def test_closed_loop_is_bit_identical_from_the_cache(folder, monkeypatch):
    import numpy as np

    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation import assemble

    def closed_loop(res):
        assemble._numeric_form.cache_clear()     # the process's own memo: read the disk every time
        return assemble.closed_loop(res)

    fields = ("A", "b", "c", "d", "g", "h", "friction", "compensation")
    for name in ("thesis-6.5-rotating-arm", "thesis-7.5-inexact", "thesis-5.5-reduced-order"):
        res = get_scenario(name).resolve()
        miss, hit = closed_loop(res), closed_loop(res)
        monkeypatch.setenv(cache.ENV_SWITCH, "0")
        off = closed_loop(res)                   # lambdify's own function
        monkeypatch.delenv(cache.ENV_SWITCH)
        for f in fields:
            assert np.array_equal(getattr(miss, f), getattr(off, f)) and np.array_equal(getattr(hit, f), getattr(off, f))
            assert getattr(hit, f).tobytes() == getattr(off, f).tobytes()      # bit for bit
        assert (hit.merged, hit.comp_scale, hit.state_names) == (off.merged, off.comp_scale, off.state_names)
    n = len(list(folder.iterdir()))
    assert n == 3                             # one entry (lambdify's code) per structure and plant
    other = closed_loop(get_scenario("thesis-7.5-inexact").resolve({"Kd": 0.8}))   # other numbers: same code
    assert len(list(folder.iterdir())) == n and other.A[1, 1] != closed_loop(
        get_scenario("thesis-7.5-inexact").resolve()).A[1, 1]


def test_a_changed_plant_misses_the_closed_loop_cache(folder, tmp_path):
    import numpy as np

    from workbench.models.scenario import load_scenario
    from workbench.verify.simulation.assemble import _numeric_form, closed_loop

    _numeric_form.cache_clear()
    text = (ROOT / "examples" / "s3-custom-plant.toml").read_text()
    path = tmp_path / "plant.toml"
    loops = []
    for A in ('[["0", "1"], ["0", "-c/m"]]', '[["0", "1"], ["0", "-2*c/m"]]'):
        path.write_text(text.replace('[["0", "1"], ["0", "-c/m"]]', A))
        loops.append(closed_loop(load_scenario(path).resolve()))
    assert len(list(folder.iterdir())) == 2       # the symbolic plant is part of the key
    assert np.isclose(loops[1].A[1, 1], 2 * loops[0].A[1, 1])


def test_the_simulator_starts_without_scipy_linalg_which_still_works_afterwards():
    code = (
        "import sys, numpy as np\n"
        "from workbench.models.friction import law_from_spec\n"
        "from workbench.verify.simulation.loop import ClosedLoop\n"
        "from workbench.verify.simulation.simulator import simulate\n"
        "loop = ClosedLoop(A=np.array([[0.0, 1.0], [-1.0, -1.0]]), b=np.array([0.0, 1.0]), c=np.array([0.0, 1.0]),"
        " friction=law_from_spec('coulomb', Fc=0.1).kernel_params())\n"
        "assert str(simulate(loop, np.array([1.0, 0.0]), 0.1).status) == 'completed'\n"
        "assert 'scipy.linalg' not in sys.modules, 'numba imported scipy.linalg'\n"
        "import numba, scipy.linalg\n"
        "from scipy.linalg import cython_blas\n"
        "assert cython_blas is sys.modules['scipy.linalg.cython_blas']\n"
        "assert np.allclose(scipy.linalg.solve(2 * np.eye(2), np.ones(2)), 0.5)\n"
        "f = numba.njit(lambda a, b: a @ b)\n"                  # numba's BLAS through the same module
        "assert np.allclose(f(np.eye(3), np.ones((3, 2))), 1.0)\n"
        "print('ok')\n")
    env = os.environ | {"MPLBACKEND": "Agg"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr[-2000:]


def test_the_folder_is_bounded(folder, monkeypatch):
    monkeypatch.setattr(cache, "MAX_ENTRIES", 10)
    for i in range(25):
        cache.cached("unit", [i], lambda: i)
    assert 5 <= len(list(folder.iterdir())) <= 10
    assert cache.cached("unit", [24], lambda: -1) == 24      # the newest entries are kept


def test_no_home_folder_means_no_cache(monkeypatch):
    monkeypatch.delenv(cache.ENV_DIR, raising=False)
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)

    def no_home():
        raise RuntimeError("Could not determine home directory.")

    monkeypatch.setattr(pathlib.Path, "home", staticmethod(no_home))
    build, calls = _counting(6)
    assert cache.cached("unit", [], build) == 6 and len(calls) == 1


# ----------------------------------------------------------------------------- workbench simulate
def _timeless(text: str) -> str:
    """Output without the measured times (the wall-clock seconds of a run differ between any two
    runs, cache or not); everything else must match byte for byte."""
    import re

    text = re.sub(r'"([a-z_]+_time_s|elapsed_s|start_up_s|created)": ("[^"]*"|[-0-9.e+]+)', r'"\1": T', text)
    text = re.sub(r"\(solver ([A-Z]+), [0-9.]+ ms\)", r"(solver \1, T ms)", text)
    return re.sub(r" in [0-9.]+ ms", " in T ms", text)


SIMULATE = [
    ["simulate", "thesis-7.5-inexact", "--json"],
    ["simulate", "thesis-6.5-rotating-arm", "--param", "comp_scale=0.8", "--x0", "0.3,0", "--t-end", "5",
     "-o", "{tmp}/t.csv"],
    ["simulate", str(ROOT / "examples" / "s6-undercompensated.toml"), "--method", "switch", "--json",
     "-o", "{tmp}/t.npz"],
    ["simulate", "thesis-5.5-reduced-order", "--xhat0", "0.1", "--method", "sampled", "--t-end", "1", "--json"],
    ["simulate", "two-contact-stage-scenario", "--t-end", "2", "--json"],
]


def _three_ways(args, tmp_path):
    """(miss, hit, off) runs of a command with their output files' bytes; the entries
    the miss stored and the hit left alone."""
    folder = tmp_path / "cache"
    runs = []
    for on in (True, True, False):
        out = tmp_path / f"out{len(runs)}"
        out.mkdir()
        proc = _run([a.replace("{tmp}", str(out)) for a in args], folder, on=on)
        files = {p.name: p.read_bytes() for p in sorted(out.iterdir())}
        stderr = "".join(ln for ln in proc.stderr.splitlines(True)      # numba's first-use notice
                         if not ln.startswith("compiling the simulator, once"))
        text = (proc.returncode, _timeless(proc.stdout.replace(str(out), "OUT")), stderr)
        runs.append((text, files))
        if len(runs) == 1:
            entries = sorted(p.name for p in folder.iterdir())
    assert sorted(p.name for p in folder.iterdir()) == entries    # the hit wrote nothing
    return runs, entries


@pytest.mark.parametrize("args", SIMULATE, ids=lambda a: " ".join(a[1:2] + a[-2:]))
def test_simulate_output_is_identical_with_and_without_the_cache(args, tmp_path):
    (miss, hit, off), entries = _three_ways(args, tmp_path)
    assert miss[0][0] == 0, miss[0][2]
    assert sum(e.startswith("simulate-setup-") for e in entries) == 1
    assert hit == miss and off == miss
    assert (len(miss[1]) == 1) == ("-o" in args)               # the trajectory file was written


@pytest.mark.parametrize("args", [["simulate", "thesis-7.5-inexact", "--json"],
                                  ["simulate", "two-contact-stage-scenario", "--t-end", "1", "--json"],
                                  ["synthesize", "thesis-6.5-rotating-arm", "--json"]], ids=lambda a: " ".join(a[:2]))
def test_warm_simulate_and_synthesize_import_no_sympy(args, tmp_path):
    folder = tmp_path / "cache"
    assert _run(args, folder).returncode == 0        # the miss parses the scenario (with sympy)
    code = ("import sys\nfrom workbench.cli import app\n"
            f"sys.argv = ['workbench', *{args!r}]\n"
            "try:\n    app()\nexcept SystemExit as exc:\n    assert exc.code in (0, None), exc.code\n"
            "print('sympy' in sys.modules, file=sys.stderr)\n")
    env = os.environ | {"WORKBENCH_QUICK": "1", "MPLBACKEND": "Agg", cache.ENV_DIR: str(folder), cache.ENV_SWITCH: "1"}
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0 and proc.stderr.strip().splitlines()[-1] == "False", proc.stderr[-2000:]


def test_simulate_bad_input_is_reported_the_same_and_never_cached(tmp_path):
    folder = tmp_path / "cache"
    bad = [(["--param", "nope=1"], "error: param: unknown name 'nope'"),
           (["--gains", str(tmp_path / "missing.json")], "error: "),
           (["--x0", "1,2,3"], "error: --x0: expected 2 finite comma-separated numbers"),
           (["--xhat0", "1"], "error: --xhat0: structure S6 has no observer"),
           (["--method", "lugre", "--t-end", "0"], "error: --t-end: expected")]
    for extra, start in bad:
        procs = [_run(["simulate", "thesis-7.5-inexact", *extra], folder, on=on) for on in (True, True, False)]
        assert procs[0].returncode == 2 and procs[0].stderr.startswith(start), procs[0].stderr
        assert len(procs[0].stderr.splitlines()) == 1
        for p in procs[1:]:
            assert (p.returncode, p.stdout, p.stderr) == (procs[0].returncode, procs[0].stdout, procs[0].stderr)
    # only the valid set-ups (of the --x0/--xhat0/--t-end calls: one, the scenario's) were stored
    assert sum(p.name.startswith("simulate-setup-") for p in folder.iterdir()) == 1


def test_simulate_with_a_changed_gain_file_misses(tmp_path):
    import json

    folder = tmp_path / "cache"
    gains = tmp_path / "g.json"
    assert _run(["synthesize", "thesis-6.5-rotating-arm", "-o", str(gains), "--json"], folder).returncode == 0
    args = ["simulate", "thesis-6.5-rotating-arm", "--gains", str(gains), "--t-end", "1", "--json"]
    first = json.loads(_run(args, folder).stdout)
    data = json.loads(gains.read_text())
    data["k"] = [[2 * float(x) for x in row] for row in data["k"]] if isinstance(data["k"][0], list) \
        else [2 * float(x) for x in data["k"]]
    gains.write_text(json.dumps(data))                     # same path, other gains
    second = json.loads(_run(args, folder).stdout)
    third = json.loads(_run(args, folder, on=False).stdout)
    assert first["final_state"] != second["final_state"] and second["final_state"] == third["final_state"]


# ----------------------------------------------------------------------------- workbench synthesize
SYNTHESIZE = [
    ["synthesize", "thesis-6.5-rotating-arm", "--json", "-o", "{tmp}/g.json"],
    ["synthesize", "thesis-6.5-rotating-arm", "--param", "Fv=0.004", "--controller", "lqr", "--objective", "max-decay"],
    ["synthesize", str(ROOT / "examples" / "s5-design.toml"), "--json"],
]


@pytest.mark.parametrize("args", SYNTHESIZE, ids=lambda a: " ".join(a[1:2] + a[-2:]))
def test_synthesize_output_is_identical_with_and_without_the_cache(args, tmp_path):
    (miss, hit, off), entries = _three_ways(args, tmp_path)
    assert miss[0][0] == 0, miss[0][2]
    assert sum(e.startswith("synthesize-setup-") for e in entries) == 1
    assert hit[0] == miss[0] and off[0] == miss[0]
    for run in (hit, off):                # the gain-set file, apart from its creation time
        assert {k: _timeless(v.decode()) for k, v in run[1].items()} == {k: _timeless(v.decode()) for k, v in miss[1].items()}


def test_synthesize_bad_input_is_reported_the_same_and_never_cached(tmp_path):
    folder = tmp_path / "cache"
    bad = [(["thesis-6.5-rotating-arm", "--param", "nope=1"], "error: param: unknown name 'nope'", 0),
           (["thesis-6.5-rotating-arm", "--controller", "place"], "error: --controller place: give the 2 closed-loop", 1),
           (["thesis-6.5-rotating-arm", "--robust", "200"], "error: --robust: expected 0 < PCT < 100", 1),
           (["thesis-7.5-inexact"], "error: structure: synthesis designs the S5 structure", 2)]
    for extra, start, entries in bad:
        procs = [_run(["synthesize", *extra], folder, on=on) for on in (True, True, False)]
        assert procs[0].returncode == 2 and procs[0].stderr.startswith(start), procs[0].stderr
        assert len(procs[0].stderr.splitlines()) == 1
        for p in procs[1:]:
            assert (p.returncode, p.stdout, p.stderr) == (procs[0].returncode, procs[0].stdout, procs[0].stderr)
        # a scenario's valid set-up is stored (the error comes after it), a bad --param's never
        assert sum(p.name.startswith("synthesize-setup-") for p in folder.glob("*")) == entries
