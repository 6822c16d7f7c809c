"""Signals: SIGTERM/SIGINT while an output set is committed leave the old set or the
new one (never a mix), no temp file and no new folder, and the command exits 130; a signal while
the CLI shuts down does not print a KeyboardInterrupt from a finalizer.

The harness: the environment variable ``WORKBENCH_TEST_COMMIT_PAUSE=PHASE:MARKER`` makes
:meth:`workbench.io.OutputSet.commit` (or the CLI's shutdown) create MARKER and pause at PHASE;
the test waits for MARKER and sends the signal there.
"""
from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import time

import pytest

from .conftest import BIN, CLI_ENV

ARM = "thesis-6.5-rotating-arm"


def _run_and_signal(args, cwd: pathlib.Path, phase: str, sig: int, timeout: float = 240.0):
    """Run the CLI with the pause at PHASE, send ``sig`` there; (exit status, stdout, stderr)."""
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


SWEEP = ["sweep", "thesis-7.5-inexact", "--grid", "Kd=0.1:0.4:6", "--scheduler", "serial", "-q",
         "-o", "r.parquet"]


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_sweep_signalled_at_its_commit_point_leaves_no_temp(tmp_path, sig):
    """``sweep`` left ``.r.parquet.PID.tmp`` files: signalled between writing its temp file and the
    rename, it now finishes the rename (signals held there), keeps the rows, exits 130 and leaves
    no temp file; ``--resume`` then completes the grid."""
    import pyarrow.parquet as pq

    rc, out, err = _run_and_signal(SWEEP, tmp_path, "sweep-flush", sig)
    assert rc == 130, err[-1500:]
    assert _temps(tmp_path) == []
    kept = pq.read_table(tmp_path / "r.parquet").num_rows
    assert 1 <= kept <= 6
    done = subprocess.run([str(BIN), *SWEEP, "--resume"], cwd=tmp_path, env=CLI_ENV, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-1500:]
    assert pq.read_table(tmp_path / "r.parquet").num_rows == 6 and _temps(tmp_path) == []


def test_temp_file_of_a_killed_sweep_is_removed_by_the_next(tmp_path):
    """SIGKILL runs no handler: the temp file of the killed sweep stays. The next sweep of the same
    file removes it (its process is gone), and keeps a temp file of a live process and any file
    not of its pattern."""
    rc, out, err = _run_and_signal(SWEEP, tmp_path, "sweep-flush", signal.SIGKILL)
    assert rc == -signal.SIGKILL
    stale = [p for p in _temps(tmp_path) if p.startswith(".r.parquet.")]
    assert len(stale) == 1, _temps(tmp_path)        # the harness reached the commit point
    live = tmp_path / f".r.parquet.{os.getpid()}.tmp"  # this test's own process: alive
    other = tmp_path / ".r.parquet.notes.tmp"          # a user's file
    live.write_text("x")
    other.write_text("y")
    done = subprocess.run([str(BIN), *SWEEP, "--resume"], cwd=tmp_path, env=CLI_ENV, capture_output=True,
                          text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-1500:]
    assert sorted(_temps(tmp_path)) == sorted([live.name, other.name])


def test_a_new_output_folder_appears_whole_or_not_at_all_even_on_sigkill(tmp_path):
    """``-o new/dir`` is written into a hidden staging folder renamed into place in one step: a
    SIGKILL (no handler runs) with every file written leaves no ``new`` folder — only the hidden
    staging folder — where the file-by-file scheme left ``new/dir`` holding temp files. The next
    run writes the complete set."""
    rc, out, err = _run_and_signal(["synthesize-and-verify", ARM, "-q", "-o", "new/dir"], tmp_path,
                                   "written", signal.SIGKILL)
    assert rc == -signal.SIGKILL
    assert not (tmp_path / "new").exists()
    staged = [p.name for p in tmp_path.iterdir() if p.name.startswith(".new.")]
    assert len(staged) == 1 and staged[0].endswith(".tmp"), sorted(p.name for p in tmp_path.iterdir())
    done = subprocess.run([str(BIN), "synthesize-and-verify", ARM, "-q", "-o", "new/dir"], cwd=tmp_path,
                          env=CLI_ENV, capture_output=True, text=True, timeout=240)
    assert done.returncode == 0, done.stderr[-1500:]
    assert sorted(p.name for p in (tmp_path / "new" / "dir").iterdir()) == [
        "gains.json", "phase_portrait.png", "report.json", "time_response.png"]


@pytest.fixture(scope="module")
def old_set(tmp_path_factory):
    """A folder ``out`` holding one synthesize-and-verify output set (the old set of a re-run)."""
    root = tmp_path_factory.mktemp("old-set")
    first = subprocess.run([str(BIN), "synthesize-and-verify", ARM, "-q", "-o", "out"], cwd=root,
                           env=CLI_ENV, capture_output=True, text=True, timeout=240)
    assert first.returncode == 0, first.stderr[-1500:]
    return root / "out"


@pytest.mark.skipif(not __import__("sys").platform.startswith("linux"), reason="renameat2 is Linux's")
@pytest.mark.parametrize("phase", ["written", "renaming"])
def test_sigkill_at_the_swap_leaves_the_old_set_or_the_new_one(tmp_path, old_set, phase):
    """A second synthesize-and-verify -o DIR over an old set, killed (SIGKILL: no handler runs)
    with the new set staged (``written``) or just after the folder swap (``renaming``): DIR holds
    the old set or the new one, whole, never a mix (file by file, a SIGKILL between two renames
    left one file new and three old). The user's own file in DIR is kept either way."""
    import shutil

    shutil.copytree(old_set, tmp_path / "out", copy_function=shutil.copy2)   # old mtimes kept
    (tmp_path / "out" / "notes.txt").write_text("mine")
    old = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").iterdir() if p.name != "notes.txt"}
    assert len(old) == 4
    time.sleep(0.05)
    rc, out, err = _run_and_signal(["synthesize-and-verify", ARM, "-q", "-o", "out"], tmp_path, phase,
                                   signal.SIGKILL)
    assert rc == -signal.SIGKILL, err[-1500:]
    now = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out").iterdir() if p.name != "notes.txt"}
    assert now.keys() == old.keys()
    assert (tmp_path / "out" / "notes.txt").read_text() == "mine"
    new = {k for k in old if now[k] != old[k]}
    assert new == (set() if phase == "written" else set(old)), (phase, sorted(new))   # one set, whole
    json.loads((tmp_path / "out" / "report.json").read_text())                      # and readable
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".out.")]
    assert len(leftovers) <= 1          # at most the hidden staging folder (the old or the new set)
