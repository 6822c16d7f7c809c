"""Shared helpers of the reliability suite.

* ``time_limit(seconds)``: a hard per-example / per-test wall-clock bound (SIGALRM through
  ``signal.setitimer``), so a hang is a test failure with a message, never a stuck CI job.
* ``FUZZ``: the hypothesis profile of every fuzz/property test here — derandomised (fixed seed:
  the same examples on every run), no example database (the suite writes nothing), no deadline
  (the time bound is ``time_limit``); each test sets ``max_examples`` explicitly.
* ``assert_one_line``: the "one line naming the field" contract of every loader error.
* ``builtin_scenario_data``: the parsed TOML of the built-in scenarios (the seeds of the fuzzers).
* ``cli``: run the installed ``workbench`` entry point (next to ``sys.executable``) in a
  subprocess with ``WORKBENCH_QUICK=1``.
* ``gainset_file``: a gain set written by ``workbench synthesize thesis-6.5-rotating-arm -o g.json``
  (once per session) — the seed of the gain-set fuzzer.
"""
from __future__ import annotations

import contextlib
import os
import pathlib
import signal
import subprocess
import sys
import tomllib
from collections.abc import Iterator

import pytest
from hypothesis import HealthCheck, settings

from workbench.models.scenario import _builtin_paths

BIN = pathlib.Path(sys.executable).with_name("workbench")
CLI_ENV = os.environ | {"WORKBENCH_QUICK": "1", "MPLBACKEND": "Agg", "PYTHONHASHSEED": "0"}

#: derandomised, no database, no deadline; max_examples is given per test
FUZZ = dict(derandomize=True, database=None, deadline=None,
            suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much,
                                   HealthCheck.data_too_large, HealthCheck.function_scoped_fixture])


#: WORKBENCH_FUZZ_SCALE=N multiplies every example count and draws fresh random examples (a long,
#: non-reproducible exploration run); unset — as in CI — the suite is seeded and bounded
FUZZ_SCALE = float(os.environ.get("WORKBENCH_FUZZ_SCALE", "1") or "1")


def fuzz(max_examples: int):
    """``@settings`` of the suite with an explicit example count."""
    if FUZZ_SCALE != 1.0:
        return settings(max_examples=max(1, int(max_examples * FUZZ_SCALE)), **(FUZZ | {"derandomize": False}))
    return settings(max_examples=max_examples, **FUZZ)


class Hang(AssertionError):
    """Raised by :func:`time_limit` when the bound is exceeded."""


@contextlib.contextmanager
def time_limit(seconds: float, what: str = "call") -> Iterator[None]:
    """Fail with :class:`Hang` if the block runs longer than ``seconds`` (main thread only).

    A previous timer (an enclosing ``time_limit``) is restored afterwards."""
    def handler(signum, frame):  # noqa: ARG001
        raise Hang(f"{what} did not finish within {seconds:g} s (hang)")

    old_handler = signal.signal(signal.SIGALRM, handler)
    old_timer = signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old_handler)
        if old_timer[0] > 0:
            signal.setitimer(signal.ITIMER_REAL, *old_timer)


def assert_one_line(exc: BaseException) -> str:
    """The loader contract: a non-empty one-line message of the form ``field: reason``."""
    msg = str(exc)
    assert msg, f"{type(exc).__name__} with an empty message"
    assert "\n" not in msg and "\r" not in msg, f"multi-line message: {msg!r}"
    assert ":" in msg, f"message does not name a field: {msg!r}"
    return msg


def builtin_scenario_data() -> dict[str, dict]:
    """name → parsed TOML of every built-in scenario."""
    return {name: tomllib.loads(path.read_text(encoding="utf-8"))
            for name, path in sorted(_builtin_paths().items())}


def builtin_scenario_text() -> dict[str, str]:
    return {name: path.read_text(encoding="utf-8") for name, path in sorted(_builtin_paths().items())}


def cli(*args: str, cwd: pathlib.Path | None = None, timeout: float = 300,
        env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """Run ``workbench *args`` (``env``: variables added to :data:`CLI_ENV`)."""
    return subprocess.run([str(BIN), *args], capture_output=True, text=True, timeout=timeout,
                          env=CLI_ENV | (env or {}), cwd=cwd)


def tree(root: pathlib.Path) -> dict[str, tuple[int, int]]:
    """Snapshot of every file and folder below ``root``: relative path → (size, mtime_ns)."""
    out = {}
    for p in sorted(root.rglob("*")):
        st = p.stat()
        out[str(p.relative_to(root))] = (st.st_size if p.is_file() else -1, st.st_mtime_ns)
    return out


@pytest.fixture(scope="session")
def gainset_file(tmp_path_factory) -> pathlib.Path:
    """``workbench synthesize thesis-6.5-rotating-arm -o g.json`` (the fuzzer's seed file)."""
    d = tmp_path_factory.mktemp("gainset")
    proc = cli("synthesize", "thesis-6.5-rotating-arm", "-o", "g.json", cwd=d)
    assert proc.returncode == 0, proc.stderr
    return d / "g.json"
