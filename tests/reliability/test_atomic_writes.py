"""Atomic output files (README "Reliability": temp file + rename).

An interrupted write — the rename failing, the data write failing, Ctrl-C in between — must
leave the old file byte-for-byte and no temporary file behind; a successful one replaces it
completely. ``workbench.io.write_json`` / ``write_text`` and ``GainSet.save`` are tested here; the
other writers of the CLI are reproduced as strict xfails (files this suite may not edit).
"""
from __future__ import annotations

import json
import os
import pathlib

import numpy as np
import pytest

from workbench import io as wio
from workbench.synthesis.gainset import GainSet

OLD = '{"old": true}\n'


def _gainset() -> GainSet:
    # the thesis's nominal design of Table 6.2 (SPEC §4): N = [-8, -0.9], L = [100, 80], k = 98
    return GainSet(structure="S5", n=2, m=1, p=1, N=[[-8.0, -0.9]], L=[[100.0], [80.0]], k=[[98.0]],
                   lam=(-2.568,), plant="rotating-arm-6.1")


WRITERS = {
    "write_json": lambda p: wio.write_json(p, {"new": list(range(1000))}),
    "write_text": lambda p: wio.write_text(p, "new\n" * 1000),
    "GainSet.save": lambda p: _gainset().save(p),
}


class Interrupt(BaseException):
    """Stands for KeyboardInterrupt/SystemExit arriving mid-write (a BaseException)."""


def _fail_replace(*a, **k):
    raise OSError(28, "No space left on device (injected)")


def _interrupt(*a, **k):
    raise Interrupt()


def _left_over(folder: pathlib.Path, name: str) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name != name)


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize("where", ["replace-fails", "replace-interrupted", "fsync-fails", "write-fails",
                                   "write-interrupted"])
def test_interrupted_write_keeps_the_old_file(writer, where, tmp_path, monkeypatch):
    target = tmp_path / "out.json"
    target.write_text(OLD)
    if where == "replace-fails":
        monkeypatch.setattr(os, "replace", _fail_replace)
    elif where == "replace-interrupted":
        monkeypatch.setattr(os, "replace", _interrupt)
    elif where == "fsync-fails":
        monkeypatch.setattr(os, "fsync", _fail_replace)
    else:
        real_fdopen = os.fdopen

        class Broken:
            def __init__(self, fh):
                self.fh = fh

            def __enter__(self):
                return self

            def __exit__(self, *exc):
                self.fh.close()
                return False

            def write(self, text):
                self.fh.write(text[: len(text) // 2])  # half the data reaches the temp file
                if where == "write-fails":
                    raise OSError(5, "I/O error (injected)")
                raise Interrupt()

            def __getattr__(self, name):
                return getattr(self.fh, name)

        monkeypatch.setattr(os, "fdopen", lambda *a, **k: Broken(real_fdopen(*a, **k)))
    with pytest.raises((OSError, Interrupt)):
        WRITERS[writer](target)
    monkeypatch.undo()
    assert target.read_text() == OLD
    assert _left_over(tmp_path, "out.json") == [], "temporary file left behind"


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_successful_write_replaces_completely_and_cleans_up(writer, tmp_path):
    target = tmp_path / "out.json"
    target.write_text(OLD * 10_000)  # the old file is longer than the new one
    WRITERS[writer](target)
    if writer != "write_text":
        json.loads(target.read_text())  # complete, valid JSON
    assert OLD not in target.read_text()
    assert _left_over(tmp_path, "out.json") == []


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_data_reaches_the_disk_before_the_rename(writer, tmp_path, monkeypatch):
    # Found by this suite: write_text renamed without fsync, so after a power loss the new name
    # could point at an empty file on file systems that reorder data and metadata.
    calls = []
    real_fsync, real_replace = os.fsync, os.replace
    monkeypatch.setattr(os, "fsync", lambda fd: (calls.append("fsync"), real_fsync(fd))[1])
    monkeypatch.setattr(os, "replace", lambda a, b: (calls.append("replace"), real_replace(a, b))[1])
    WRITERS[writer](tmp_path / "out.json")
    assert calls == ["fsync", "replace"]


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_output_files_get_the_usual_permissions(writer, tmp_path):
    # Found by this suite: the outputs kept mkstemp's mode 0o600 (gains.json, report.json not
    # readable by the group), unlike a file written directly (0o666 minus the umask)
    umask = os.umask(0o022)
    os.umask(umask)
    WRITERS[writer](tmp_path / "out.json")
    assert (tmp_path / "out.json").stat().st_mode & 0o777 == 0o666 & ~umask


def test_gainset_save_round_trip(tmp_path):
    gs = _gainset()
    path = gs.save(tmp_path / "g.json")
    again = GainSet.load(path)
    assert again.to_dict() == gs.to_dict()
    assert np.array_equal(again.L, gs.L)


# ------------------------------------------------------------------ writers outside this suite's files
def test_style_save_cleans_up_on_failure(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from workbench import style

    fig = plt.figure()
    monkeypatch.setattr(os, "replace", _fail_replace)
    with pytest.raises(OSError):
        style.save(fig, tmp_path / "p.png")
    plt.close("all")
    assert _left_over(tmp_path, "p.png") == []


def test_npz_trajectory_write_cleans_up_on_failure(tmp_path, monkeypatch):
    from workbench.cli import _write_trajectory
    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import simulate

    r = get_scenario("thesis-6.5-rotating-arm").resolve()
    loop = closed_loop(r)
    tr = simulate(loop, initial_state(r), 0.1)
    from workbench.io import OutputSet

    out = OutputSet()   # the CLI writes every output through one OutputSet
    out.add(tmp_path / "t.npz", lambda tmp: _write_trajectory(tmp, tr, loop.state_names))
    monkeypatch.setattr(os, "replace", _fail_replace)            # the per-file way
    monkeypatch.setattr("workbench.io._exchange", _fail_replace)  # the folder swap (Linux)
    with pytest.raises(OSError):
        out.commit()
    assert _left_over(tmp_path, "t.npz") == []


@pytest.mark.parametrize("how", ["swap", "exchange-refused", "no-renameat2"])
def test_output_set_over_an_existing_folder(tmp_path, monkeypatch, how):
    """Over an existing folder the set replaces its files and keeps the user's others, whether
    the folders are swapped (renameat2 RENAME_EXCHANGE), the file system refuses the exchange
    (EINVAL: the staged files are moved one by one) or the C library has no renameat2 (the
    per-file way); nothing is left next to the folder."""
    import errno

    import workbench.io as wio

    folder = tmp_path / "out"
    folder.mkdir()
    (folder / "a.json").write_text("old")
    (folder / "mine.txt").write_text("mine")
    inode = folder.stat().st_ino
    if how == "exchange-refused":
        def refuse(*a, **k):
            raise OSError(errno.EINVAL, "Invalid argument (injected)")
        monkeypatch.setattr(wio, "_exchange", refuse)
    elif how == "no-renameat2":
        monkeypatch.setattr(wio, "_renameat2", lambda: None)
    out = wio.OutputSet()
    out.add(folder / "a.json", lambda p: pathlib.Path(p).write_text("new"))
    out.add(folder / "b.json", lambda p: pathlib.Path(p).write_text("new b"))
    out.commit()
    assert sorted(p.name for p in folder.iterdir()) == ["a.json", "b.json", "mine.txt"]
    assert (folder / "a.json").read_text() == "new" and (folder / "mine.txt").read_text() == "mine"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out"]
    if how == "swap" and wio._renameat2() is not None:
        assert folder.stat().st_ino != inode          # one folder swapped for the other
    elif how != "swap":
        assert folder.stat().st_ino == inode


def test_report_outputs_are_all_or_nothing(tmp_path):
    import matplotlib
    matplotlib.use("Agg")
    import typer

    from workbench.cli import _report_out
    from workbench.pipeline import run_verification

    report = run_verification("thesis-6.5-rotating-arm", quick=True, n_search=2)
    out = tmp_path / "out"
    (out / "report.json").mkdir(parents=True)  # report.json cannot be written
    # refused up front (InputError → exit 2 in the CLI) or failing on write: either way nothing new
    with pytest.raises((OSError, ValueError, typer.Exit)):
        _report_out(report, str(out), json_out=True, quiet=True)
    assert sorted(p.name for p in out.iterdir()) == ["report.json"], "partial output written"
