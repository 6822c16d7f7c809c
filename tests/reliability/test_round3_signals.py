"""Reliability round 3: SIGTERM/SIGINT while an output set is committed leave the old set or the
new one (never a mix), no temp file and no new folder, and the command exits 130; a signal while
the CLI shuts down does not print a KeyboardInterrupt from a finalizer.

The harness: the environment variable ``WORKBENCH_TEST_COMMIT_PAUSE=PHASE:MARKER`` makes
:meth:`workbench.io.OutputSet.commit` (or the CLI's shutdown) create MARKER and pause at PHASE;
the test waits for MARKER and sends the signal there.
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import time

import pytest

from .conftest import BIN, CLI_ENV

ARM = "thesis-6.5-rotating-arm"


def _run_and_signal(args, cwd: pathlib.Path, phase: str, sig: int, timeout: float = 240.0):
    marker = cwd / f".marker-{phase}"
    env = CLI_ENV | {"WORKBENCH_TEST_COMMIT_PAUSE": f"{phase}:{marker}"}
    proc = subprocess.Popen([str(BIN), *args], cwd=cwd, env=env, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    t_end = time.monotonic() + timeout
    while not marker.exists():
        if proc.poll() is not None or time.monotonic() > t_end:
            proc.kill()
            out, err = proc.communicate()
            pytest.fail(f"never reached the {phase} pause (rc {proc.returncode}): {err[-1500:]}")
        time.sleep(0.05)
    marker.unlink()
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    return proc.returncode, out, err


def _temps(root: pathlib.Path) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*") if ".tmp" in p.name)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_signal_before_the_renames_leaves_nothing(tmp_path, sig):
    """synthesize-and-verify -o NEW/DIR, signalled with every temp file written: no temp file,
    no NEW folder, exit 130 (SIGTERM left the .tmp files and the new folder)."""
    rc, out, err = _run_and_signal(["synthesize-and-verify", ARM, "-q", "-o", "new/dir"], tmp_path,
                                   "written", sig)
    assert rc == 130, err[-1500:]
    assert "error: interrupted" in err
    assert not (tmp_path / "new").exists()
    assert _temps(tmp_path) == []
    assert "Traceback" not in err and "Exception ignored" not in err


def test_signal_between_the_renames_never_mixes_old_and_new(tmp_path):
    """A second synthesize-and-verify -o DIR over an old set, SIGINT after the first of its four
    renames: the signal waits for the set to be complete (all four files new), then exit 130."""
    first = subprocess.run([str(BIN), "synthesize-and-verify", ARM, "-q", "-o", "out"], cwd=tmp_path,
                           env=CLI_ENV, capture_output=True, text=True, timeout=240)
    assert first.returncode == 0, first.stderr[-1500:]
    old = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").iterdir()}
    assert len(old) == 4
    time.sleep(0.05)
    rc, out, err = _run_and_signal(["synthesize-and-verify", ARM, "-q", "-o", "out"], tmp_path,
                                   "renaming", signal.SIGINT)
    assert rc == 130, err[-1500:]
    new = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").iterdir()}
    assert new.keys() == old.keys()
    assert all(new[k] != old[k] for k in old), (old, new)     # one set, all new
    assert _temps(tmp_path) == []


def test_chart_outputs_signalled_leave_nothing(tmp_path):
    """chart -o/--plot into a new folder, SIGTERM at the commit: nothing written, exit 130."""
    rc, out, err = _run_and_signal(["chart", "thesis-4.5-rotating-arm", "--params", "r,alpha", "--from",
                                    "12,1.17", "--to", "19,1.23", "--wall-time", "1", "-q",
                                    "-o", "c/chart.json", "--plot", "c/chart.png"], tmp_path,
                                   "written", signal.SIGTERM)
    assert rc == 130, err[-1500:]
    assert not (tmp_path / "c").exists() and _temps(tmp_path) == []


def test_sigint_at_exit_is_quiet(tmp_path):
    """SIGINT while the interpreter shuts down printed ``Exception ignored in: <finalize object>
    … KeyboardInterrupt`` with exit 0: now it ends at once with status 130, quietly."""
    rc, out, err = _run_and_signal(["describe", ARM, "--json"], tmp_path, "exit", signal.SIGINT)
    assert rc == 130
    assert "Exception ignored" not in err and "KeyboardInterrupt" not in err and "Traceback" not in err, err
    assert out.strip().startswith("{") and out.strip().endswith("}")   # the output was complete
