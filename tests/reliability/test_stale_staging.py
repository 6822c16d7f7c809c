"""What a ``SIGKILL`` leaves of an output set's commit (no handler runs) is removed by the next
commit into the same folder once the killed process is gone, and a live process's staging is
never touched: the hidden staging folder of ``-o DIR`` (which holds the old set after the
folder swap, or the new set before the rename of a new folder) and the per-file way's temp files.

A child process commits a small :class:`workbench.io.OutputSet` and pauses at a commit point
(``WORKBENCH_TEST_COMMIT_PAUSE``), where the test kills it.
"""
from __future__ import annotations

import os
import pathlib
import signal
import subprocess
import sys
import time

import pytest

from workbench.io import OutputSet, remove_stale_stages

#: the child: commit files NAME=TEXT given as arguments (all the same TEXT) under the paths given
CHILD = """
import pathlib, sys
from workbench.io import OutputSet
text, paths = sys.argv[1], sys.argv[2:]
s = OutputSet()
for p in paths:
    s.add(p, lambda tmp, p=p: pathlib.Path(tmp).write_text(text + ":" + pathlib.Path(p).name))
s.commit()
"""


def _commit(paths, text: str) -> None:
    s = OutputSet()
    for p in paths:
        s.add(p, lambda tmp, p=p: pathlib.Path(tmp).write_text(text + ":" + pathlib.Path(p).name))
    s.commit()


def _paused_child(tmp_path: pathlib.Path, phase: str, paths, text: str = "new") -> subprocess.Popen:
    """The child, paused at ``phase`` of its commit (the marker file exists)."""
    marker = tmp_path / f"marker-{phase}-{time.monotonic_ns()}"
    env = os.environ | {"WORKBENCH_TEST_COMMIT_PAUSE": f"{phase}:{marker}"}
    proc = subprocess.Popen([sys.executable, "-c", CHILD, text, *map(str, paths)], cwd=tmp_path, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    t_end = time.monotonic() + 120.0
    while not marker.exists():
        if proc.poll() is not None:
            raise AssertionError(f"child ended before {phase}: {proc.stderr.read()[-1500:]}")
        assert time.monotonic() < t_end, "child did not reach the commit point"
        time.sleep(0.02)
    marker.unlink()
    return proc


def _kill(proc: subprocess.Popen) -> int:
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)
    return proc.pid


def _hidden(folder: pathlib.Path, name: str) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith(f".{name}."))


def _texts(folder: pathlib.Path) -> dict[str, str]:
    return {p.name: p.read_text() for p in folder.iterdir() if p.is_file()}


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the folder swap is Linux's renameat2")
def test_stage_left_by_a_sigkill_after_the_swap_is_removed_by_the_next_commit(tmp_path):
    """Killed just after the folder swap: ``out`` holds the new set and the hidden staging folder
    the old one (named with the killed process's id). The next commit into ``out`` removes it;
    the user's own file in ``out`` is kept throughout."""
    out = tmp_path / "out"
    paths = [out / "a.json", out / "b.txt"]
    _commit(paths, "old")
    (out / "notes.txt").write_text("mine")
    pid = _kill(_paused_child(tmp_path, "renaming", paths))
    left = _hidden(tmp_path, "out")
    assert len(left) == 1 and left[0].startswith(f".out.{pid}.") and left[0].endswith(".tmp"), left
    assert _texts(tmp_path / left[0])["a.json"] == "old:a.json"          # the old set, after the swap
    assert _texts(out) == {"a.json": "new:a.json", "b.txt": "new:b.txt", "notes.txt": "mine"}
    _commit(paths, "third")
    assert _hidden(tmp_path, "out") == []
    assert _texts(out) == {"a.json": "third:a.json", "b.txt": "third:b.txt", "notes.txt": "mine"}


def test_stage_of_a_new_folder_left_by_a_sigkill_is_removed_by_the_next_commit(tmp_path):
    """``-o new/dir``: killed with the set written into the staging folder, before the rename
    that makes it ``new``: no ``new``, one hidden staging folder; the next commit removes it and
    writes the whole set."""
    paths = [tmp_path / "new" / "dir" / "a.json", tmp_path / "new" / "dir" / "b.txt"]
    pid = _kill(_paused_child(tmp_path, "written", paths))
    assert not (tmp_path / "new").exists()
    left = _hidden(tmp_path, "new")
    assert len(left) == 1 and left[0].startswith(f".new.{pid}."), left
    _commit(paths, "next")
    assert _hidden(tmp_path, "new") == []
    assert _texts(tmp_path / "new" / "dir") == {"a.json": "next:a.json", "b.txt": "next:b.txt"}


def test_temp_files_of_the_per_file_way_left_by_a_sigkill_are_removed(tmp_path):
    """Targets in two existing folders take the per-file way: killed with the temp files
    written, each folder holds one hidden temp file of the killed process; the next commit of
    those files removes them."""
    (tmp_path / "x").mkdir()
    (tmp_path / "y").mkdir()
    paths = [tmp_path / "x" / "a.json", tmp_path / "y" / "b.txt"]
    pid = _kill(_paused_child(tmp_path, "written", paths))
    assert [len(_hidden(tmp_path / d, n)) for d, n in (("x", "a.json"), ("y", "b.txt"))] == [1, 1]
    assert _hidden(tmp_path / "x", "a.json")[0].startswith(f".a.json.{pid}.")
    _commit(paths, "next")
    assert _hidden(tmp_path / "x", "a.json") == [] and _hidden(tmp_path / "y", "b.txt") == []
    assert (tmp_path / "x" / "a.json").read_text() == "next:a.json"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="the folder swap is Linux's renameat2")
def test_a_live_process_staging_is_never_removed(tmp_path):
    """A commit into ``out`` while another process is paused with its set staged next to ``out``
    (alive): its staging folder is kept; once that process is killed, the next commit removes it."""
    out = tmp_path / "out"
    paths = [out / "a.json", out / "b.txt"]
    _commit(paths, "old")
    child = _paused_child(tmp_path, "written", paths, text="child")
    try:
        staged = _hidden(tmp_path, "out")
        assert len(staged) == 1 and staged[0].startswith(f".out.{child.pid}."), staged
        _commit(paths, "mine")
        assert _hidden(tmp_path, "out") == staged                 # the live one's, untouched
        assert _texts(tmp_path / staged[0])["a.json"] == "child:a.json"
    finally:
        _kill(child)
    _commit(paths, "after")
    assert _hidden(tmp_path, "out") == []
    assert _texts(out) == {"a.json": "after:a.json", "b.txt": "after:b.txt"}


def test_only_names_of_the_pattern_with_a_gone_process_are_removed(tmp_path):
    """The clean-up touches only ``.NAME.PID.XXXX.tmp`` (and ``.tmp.EXT`` files) of a process
    that is gone: not this process's, not a user's file of another shape, not a symbolic link."""
    gone = subprocess.Popen([sys.executable, "-c", "pass"])
    gone.wait()
    target = tmp_path / "out"
    keep = [f".out.{os.getpid()}.abc123.tmp", ".out.notes.tmp", f".out.{gone.pid}.tmp", ".outx.1.abc.tmp"]
    for name in keep:
        (tmp_path / name).mkdir()
    (tmp_path / "elsewhere").mkdir()
    (tmp_path / f".out.{gone.pid}.lnk123.tmp").symlink_to(tmp_path / "elsewhere")
    stale = tmp_path / f".out.{gone.pid}.q1w2e3.tmp"
    stale.mkdir()
    (stale / "a.json").write_text("x")
    removed = remove_stale_stages(target)
    assert removed == [stale] and not stale.exists()
    assert all((tmp_path / name).is_dir() for name in keep)
    assert (tmp_path / f".out.{gone.pid}.lnk123.tmp").is_symlink() and (tmp_path / "elsewhere").is_dir()
