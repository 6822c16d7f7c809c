"""Benchmark: the first run after an install (cold numba cache) and warm start-up of the CLI.

Whole processes, measured from outside (``subprocess``), because what a user waits for is the
process: interpreter start, imports, numba cache loading and the work.

1. Cold vs warm compile.  ``workbench synthesize-and-verify`` (what ``make demo`` runs) with
   ``NUMBA_CACHE_DIR`` set to an empty temporary directory — every simulator kernel it uses is
   compiled — against the same command again with that directory now filled (cache loads only).
   The ratio is warm / cold (< 1: the cost of the one-time compilation).  Goal: the
   cold run under 20 s on the 2-core development machine.
2. Warm start-up of every single-run command (``plants``, ``scenarios``, ``describe``,
   ``simulate --json``, ``synthesize``, ``verify``, ``synthesize-and-verify``) against a named baseline measured in the
   same run: ``python -c "import numpy"`` (the interpreter plus the one library every command
   needs).  Goal: each under 1 s.

Times are wall-clock seconds, best of ``REPEAT`` runs for the warm entries (one cold run: it is
cold only once); the accuracy column also gives the CPU seconds (user + sys) of the child, which
on a shared machine says more than the wall time, and the wall time of ``python -c pass``.
All runs use the same temporary numba cache directory, never the user's ``__pycache__``, and a
temporary ``WORKBENCH_CACHE_DIR`` (warm: filled by the first run of each command); outputs go to a
temporary directory.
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
SCENARIO = "thesis-6.5-rotating-arm"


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
    cache = tmp / "numba-cache"
    cache.mkdir()
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), MPLBACKEND="Agg", WORKBENCH_CACHE_DIR=str(tmp / "wb-cache"))
    env.pop("WORKBENCH_QUICK", None)
    env.pop("WORKBENCH_CACHE", None)
    cli = _cli()
    demo = cli + ["synthesize-and-verify", "-o", str(tmp / "demo")]
    cold_wall, cold_cpu, proc = _run(demo, env)
    notice = "compiling the simulator, once" in proc.stderr
    warm_wall, warm_cpu = _best(demo, env)
    _, _, again = _run(demo, env)
    quiet = "compiling the simulator" not in again.stderr
    entries = [{
        "name": "first run: synthesize-and-verify, empty NUMBA_CACHE_DIR",
        "baseline": "the same command, warm numba cache",
        "time_s": cold_wall, "baseline_time_s": warm_wall, "ratio": warm_wall / cold_wall,
        "accuracy": (f"cold {cold_wall:.1f} s wall / {cold_cpu:.1f} s CPU (goal < 20 s), warm "
                     f"{warm_wall:.2f} s wall / {warm_cpu:.2f} s CPU: compilation costs "
                     f"{cold_cpu - warm_cpu:.1f} CPU-s once; compile notice on stderr: "
                     f"{'yes' if notice else 'NO'} (cold), {'none' if quiet else 'PRINTED'} (warm)"),
    }]

    base_wall, base_cpu = _best([sys.executable, "-c", "import numpy"], env)
    pass_wall, _ = _best([sys.executable, "-c", "pass"], env)
    gains = tmp / "gains.json"
    _run(cli + ["synthesize", SCENARIO, "-o", str(gains)], env)
    commands = {
        "plants": ["plants"],
        "scenarios": ["scenarios"],
        "describe": ["describe", SCENARIO, "--json"],
        "simulate --json": ["simulate", "thesis-7.5-inexact", "--json"],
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


if __name__ == "__main__":
    for e in run():
        print(e)
