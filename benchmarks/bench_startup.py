"""Benchmark: the first run after an install and the warm start-up of the CLI, with the simulator's
kernels compiled ahead of time (``verify.simulation.aot``) against numba's JIT kernels.

Whole processes, measured from outside (``subprocess``), because what a user waits for is the
process: interpreter start, imports, numba cache loading and the work.

1. First run after an install.  The install's step is run first (``python -m
   workbench.verify.simulation.aot_build`` into a temporary folder, with a numba cache folder of
   its own); then, each with another empty ``NUMBA_CACHE_DIR`` (the strict cold case: not even
   the build's warm-up left a JIT kernel behind), ``workbench synthesize-and-verify`` (what
   ``make demo`` runs) and ``workbench verify two-contact-stage-scenario`` (a p-contact command:
   the event loop's p-contact specialisation) on the compiled module.  Baseline, in the same
   run: the same commands on the JIT kernels (``WORKBENCH_AOT=0``) with empty numba caches (the
   first run of an install without the step).  The accuracy column counts the kernels the run
   compiled (the compile notices on stderr; 0 when the compiled module covers the command).
   Goal: under 20 s on the 2-core development machine.
2. Warm ``workbench simulate thesis-7.5-inexact --json`` with the compiled kernels against the same
   command on the JIT kernels with a warm numba cache (``WORKBENCH_AOT=0``), run in turn, best of
   ``SIM_REPEAT`` fresh processes each; the entry says whether the goal is met.  Goal: under
   0.5 s wall.  With ``$WORKBENCH_BENCH_BEFORE`` naming the ``workbench`` of another install (the
   same sources, other locked versions: the install before a dependency change), that one runs in
   the same turns with the same compiled kernels and caches, and a second entry compares the two.
3. Warm start-up of every single-run command (``plants``, ``scenarios``, ``describe``,
   ``simulate --json`` of one and of p contacts, ``synthesize``, ``verify``,
   ``synthesize-and-verify``; compiled kernels)
   against ``python -c "import numpy"`` (the interpreter plus the one library every command
   needs).  Goal: each under 1 s.

Times are wall-clock seconds, best of ``REPEAT`` runs for the warm entries (one cold run: it is
cold only once); the accuracy column also gives the CPU seconds (user + sys) of the child, which
on a shared machine says more than the wall time, and the wall time of ``python -c pass``.
All runs use temporary numba cache folders, never the user's ``__pycache__``, and temporary
``WORKBENCH_CACHE_DIR`` folders (empty for the first runs); outputs go to a temporary directory.
``PYTHONDONTWRITEBYTECODE`` is removed from the children's environment: an installed package has
its bytecode, and the runs write it as an install would.
"""
from __future__ import annotations

import os
import pathlib
import resource
import shutil
import subprocess
import sys
import tempfile
import time

REPEAT = 3
SIM_REPEAT = 5
#: the warm ``simulate --json`` goal [s wall]
SIM_GOAL_S = 0.5
#: environment variable naming the ``workbench`` executable of another install to compare with
BEFORE_ENV = "WORKBENCH_BENCH_BEFORE"
SCENARIO = "thesis-6.5-rotating-arm"
#: the line the kernels print on stderr when numba compiles one of them (one per kernel)
COMPILING = "compiling the simulator, once:"


def _cli() -> list[str]:
    """The ``workbench`` entry point of the running interpreter (the tree on ``sys.path``)."""
    exe = pathlib.Path(sys.executable).with_name("workbench")
    if exe.exists():
        return [str(exe)]
    return [sys.executable, "-c", "from workbench.cli import app; app()"]


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float, subprocess.CompletedProcess]:
    """(wall s, child CPU s, process) of one run; raises when the command fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=1800)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if proc.returncode not in (0, 1):          # 1: a verdict "fail" is still a finished run
        raise RuntimeError(f"{' '.join(cmd)} failed ({proc.returncode}): {proc.stderr[-500:]}")
    return wall, cpu, proc


def _best(cmd: list[str], env: dict[str, str], n: int = REPEAT) -> tuple[float, float]:
    """(best wall s, CPU s of that run)."""
    best = (float("inf"), float("inf"))
    for _ in range(n):
        wall, cpu, _ = _run(cmd, env)
        if wall < best[0]:
            best = (wall, cpu)
    return best


def run() -> list[dict]:
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="wb-bench-startup-"))
    try:
        return _entries(tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _entries(tmp: pathlib.Path) -> list[dict]:
    base_env = {k: v for k, v in os.environ.items()
                if k not in ("WORKBENCH_QUICK", "WORKBENCH_CACHE", "WORKBENCH_AOT", "WORKBENCH_AOT_DIR",
                             "PYTHONDONTWRITEBYTECODE")}       # an install has its bytecode
    base_env["MPLBACKEND"] = "Agg"
    folders = {k: tmp / k for k in ("numba-build", "numba-aot", "numba-jit", "wb-aot", "wb-jit", "aot")}
    for f in folders.values():
        f.mkdir()
    env = dict(base_env, NUMBA_CACHE_DIR=str(folders["numba-aot"]), WORKBENCH_CACHE_DIR=str(folders["wb-aot"]),
               WORKBENCH_AOT_DIR=str(folders["aot"]), WORKBENCH_AOT="1")
    jit_env = dict(base_env, NUMBA_CACHE_DIR=str(folders["numba-jit"]), WORKBENCH_CACHE_DIR=str(folders["wb-jit"]),
                   WORKBENCH_AOT="0")
    cli = _cli()
    build_wall, build_cpu, _ = _run([sys.executable, "-m", "workbench.verify.simulation.aot_build",
                                     "--dir", str(folders["aot"])], dict(env, NUMBA_CACHE_DIR=str(folders["numba-build"])))
    entries = []
    firsts = {"synthesize-and-verify": lambda kind: ["synthesize-and-verify", "-o", str(tmp / f"demo-{kind}")],
              "verify two-contact-stage-scenario": lambda kind: ["verify", "two-contact-stage-scenario"]}
    for label, args in firsts.items():
        cold = {}
        for kind, e in (("aot", env), ("jit", jit_env)):
            if entries:        # the first command runs on env's numba caches (still empty), later ones on new ones
                e = dict(e, NUMBA_CACHE_DIR=str(tmp / f"numba-cold-{kind}-{len(entries)}"),
                         WORKBENCH_CACHE_DIR=str(tmp / f"wb-cold-{kind}-{len(entries)}"))
                pathlib.Path(e["NUMBA_CACHE_DIR"]).mkdir()
            wall, cpu, proc = _run(cli + args(kind), e)
            cold[kind] = (wall, cpu, proc.stderr.count(COMPILING), "the simulator uses numba's JIT" not in proc.stderr)
        (a_wall, a_cpu, a_n, aot_used), (j_wall, j_cpu, j_n, _) = cold["aot"], cold["jit"]
        entries.append({
            "name": f"first run after install: {label}",
            "baseline": "the same, JIT kernels, empty numba cache",
            "time_s": a_wall, "baseline_time_s": j_wall, "ratio": j_wall / a_wall,
            "accuracy": (f"compiled kernels {a_wall:.1f} s wall / {a_cpu:.1f} s CPU, {a_n} kernels compiled "
                         f"(goal < 20 s; module {'loaded' if aot_used else 'NOT LOADED'}; empty numba cache), "
                         f"after the install step {build_wall:.0f} s wall / {build_cpu:.0f} s CPU; JIT "
                         f"{j_wall:.1f} s wall / {j_cpu:.1f} s CPU, {j_n} kernels compiled"),
        })

    entries += warm_simulate(cli, env, jit_env)

    base_wall, base_cpu = _best([sys.executable, "-c", "import numpy"], env)
    pass_wall, _ = _best([sys.executable, "-c", "pass"], env)
    gains = tmp / "gains.json"
    _run(cli + ["synthesize", SCENARIO, "-o", str(gains)], env)
    commands = {
        "plants": ["plants"],
        "scenarios": ["scenarios"],
        "describe": ["describe", SCENARIO, "--json"],
        "simulate --json": ["simulate", "thesis-7.5-inexact", "--json"],
        "simulate --json, p contacts": ["simulate", "two-contact-stage-scenario", "--json"],
        "synthesize": ["synthesize", SCENARIO, "--json"],
        "verify": ["verify", SCENARIO, "--gains", str(gains), "--json"],
        "synthesize-and-verify": ["synthesize-and-verify", "-o", str(tmp / "demo2"), "--json"],
    }
    for label, args in commands.items():
        _run(cli + args, env)                  # fills the workbench cache: the entries are warm runs
        wall, cpu = _best(cli + args, env)
        entries.append({
            "name": f"warm start-up: workbench {label}",
            "baseline": 'python -c "import numpy"',
            "time_s": wall, "baseline_time_s": base_wall, "ratio": base_wall / wall,
            "accuracy": (f"whole process {wall:.2f} s wall / {cpu:.2f} s CPU (goal < 1 s); "
                         f"baseline {base_wall:.2f} s wall / {base_cpu:.2f} s CPU; python -c pass "
                         f"{pass_wall:.2f} s; warm numba cache, best of {REPEAT}"),
        })
    return entries


def warm_simulate(cli: list[str], env: dict[str, str], jit_env: dict[str, str]) -> list[dict]:
    """Section 2: the warm ``simulate --json`` entries (compiled kernels in ``env``, JIT kernels
    in ``jit_env``; the install of ``$WORKBENCH_BENCH_BEFORE`` too when it is set)."""
    sim = ["simulate", "thesis-7.5-inexact", "--json"]
    runs = {"aot": (cli, env), "jit": (cli, jit_env)}
    before = os.environ.get(BEFORE_ENV)
    if before:
        runs["before"] = ([before], env)
    for cmd, e in runs.values():
        _run(cmd + sim, e)                     # all warm: the workbench cache and numba's filled
    best = {label: (float("inf"), 0.0) for label in runs}
    outputs = {}
    for _ in range(SIM_REPEAT):                # in turn, so that a drift of the machine hits all
        for label, (cmd, e) in runs.items():
            wall, cpu, p = _run(cmd + sim, e)
            outputs[label] = p.stdout
            if wall < best[label][0]:
                best[label] = (wall, cpu)
    wall, cpu = best["aot"]
    goal = f"goal < {SIM_GOAL_S} s wall: {'met' if wall < SIM_GOAL_S else 'NOT MET'}"
    entries = [{
        "name": "warm: workbench simulate --json, compiled kernels",
        "baseline": "the same, JIT kernels (warm numba cache)",
        "time_s": wall, "baseline_time_s": best["jit"][0], "ratio": best["jit"][0] / wall,
        "accuracy": (f"compiled {wall:.3f} s wall / {cpu:.3f} s CPU ({goal}; module "
                     f"{env.get('WORKBENCH_AOT_DIR') or 'of the package folder'}), JIT "
                     f"{best['jit'][0]:.3f} s wall / {best['jit'][1]:.3f} s CPU, best of {SIM_REPEAT} "
                     f"fresh processes each, in turn; JSON outputs {_same_summary(outputs['aot'], outputs['jit'])}"),
    }]
    if before:
        bw, bc = best["before"]
        entries.append({
            "name": "warm: workbench simulate --json, this install",
            "baseline": f"the same, the install of ${BEFORE_ENV}",
            "time_s": wall, "baseline_time_s": bw, "ratio": bw / wall,
            "accuracy": (f"this install {wall:.3f} s wall / {cpu:.3f} s CPU, {before} {bw:.3f} s wall / "
                         f"{bc:.3f} s CPU; both compiled kernels, best of {SIM_REPEAT} in turn; JSON outputs "
                         f"{_same_summary(outputs['aot'], outputs['before'])}"),
        })
    return entries


def _same_summary(a: str, b: str) -> str:
    """'identical' when the two JSON outputs agree in everything but their timings."""
    import json

    def strip(obj):
        if isinstance(obj, dict):
            return {k: strip(v) for k, v in obj.items() if "time" not in k and not k.endswith("_s")}
        if isinstance(obj, list):
            return [strip(v) for v in obj]
        return obj

    try:
        return "identical (but timings)" if strip(json.loads(a)) == strip(json.loads(b)) else "DIFFER"
    except ValueError:
        return "not JSON"


def run_warm() -> list[dict]:
    """Section 2 alone, on the compiled module already built (``$WORKBENCH_AOT_DIR`` or the
    package's own folder): ``python -m benchmarks.bench_startup --warm`` (which writes
    ``benchmarks/RESULTS-warm-simulate.md``). Fresh workbench caches
    in a temporary folder; numba's own cache of the install (the JIT entry compiles the simulator
    once if it is empty)."""
    tmp = pathlib.Path(tempfile.mkdtemp(prefix="wb-bench-startup-"))
    try:
        base_env = {k: v for k, v in os.environ.items()
                    if k not in ("WORKBENCH_QUICK", "WORKBENCH_CACHE", "WORKBENCH_AOT", "PYTHONDONTWRITEBYTECODE")}
        base_env["MPLBACKEND"] = "Agg"
        env = dict(base_env, WORKBENCH_CACHE_DIR=str(tmp / "wb-aot"), WORKBENCH_AOT="1")
        jit_env = dict(base_env, WORKBENCH_CACHE_DIR=str(tmp / "wb-jit"), WORKBENCH_AOT="0")
        return warm_simulate(_cli(), env, jit_env)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


#: the page ``--warm`` writes (``make bench`` writes ``RESULTS.md``, with section 2 in it too)
WARM_RESULTS = pathlib.Path(__file__).with_name("RESULTS-warm-simulate.md")


if __name__ == "__main__":
    warm = "--warm" in sys.argv[1:]
    found = run_warm() if warm else run()
    for e in found:
        print(e)
    if warm:
        from benchmarks.run import results_markdown

        WARM_RESULTS.write_text(results_markdown(found).replace(
            "Written by `make bench` (`benchmarks/run.py`)",
            "Written by `python -m benchmarks.bench_startup --warm` (section 2 of `bench_startup.py`)"))
        print(f"wrote {WARM_RESULTS}")
