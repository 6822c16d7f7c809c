"""Input boundaries at the command line (README "Reliability", docs/cli.md exit statuses).

Bad input → exit status 2, exactly one stderr line starting ``error:``, no traceback, and nothing
written (the working folder is snapshotted before and after). Each case runs the installed
``workbench`` entry point in a subprocess with WORKBENCH_QUICK=1 in a fresh folder; the cases run
two at a time (one per core) in one module fixture.
"""
from __future__ import annotations

import errno
import json
import os
import pathlib
import shutil
import tempfile
from concurrent.futures import ThreadPoolExecutor

import pytest

from .conftest import builtin_scenario_text, cli, tree

ARM = "thesis-6.5-rotating-arm"
TEXT = builtin_scenario_text()


def _setup(d: pathlib.Path, gains: pathlib.Path, readonly: bool = True) -> None:
    (d / "adir.toml").mkdir()
    (d / "adir.json").mkdir()
    (d / "afile").write_text("not a folder\n")
    (d / "latin1.toml").write_bytes(TEXT[ARM].encode("utf-8").replace(b"Rotating", b"Rotat\xe9ng"))
    (d / "latin1.json").write_bytes(gains.read_bytes().replace(b"angle", b"\xe9ngle"))
    (d / "deep.toml").write_text("a = " + "[" * 3000 + "1" + "]" * 3000 + "\n")
    (d / "bigint.toml").write_text(TEXT[ARM].replace("t_end = 10.0", "t_end = " + "9" * 5000))
    shutil.copy(gains, d / "g.json")
    (d / "arm41-s5.toml").write_text(TEXT[ARM].replace('library = "rotating-arm-6.1"',
                                                       'library = "rotating-arm-4.1"'))
    if readonly:
        ro = d / "readonly"
        ro.mkdir()
        ro.chmod(0o555)


def _sysfs_unwritable() -> bool:
    try:
        fd, name = tempfile.mkstemp(dir="/sys")
    except OSError as exc:
        return exc.errno == errno.EACCES
    os.close(fd)
    os.unlink(name)
    return False


#: id → (arguments, text that must appear in the error line)
CASES = {
    "scenario-is-a-directory": (["simulate", "adir.toml"], "is a directory"),
    "scenario-not-utf8": (["simulate", "latin1.toml"], "not UTF-8"),
    "scenario-missing": (["simulate", "missing.toml"], "neither a built-in scenario"),
    "scenario-deeply-nested": (["describe", "deep.toml"], "nested too deeply"),      # was exit 3 (RecursionError)
    "scenario-huge-integer": (["describe", "bigint.toml"], "not valid TOML"),        # was ValueError w/o file name
    "gains-is-a-directory": (["verify", ARM, "--gains", "adir.json"], "cannot read"),
    "gains-not-utf8": (["verify", ARM, "--gains", "latin1.json"], "not UTF-8"),      # did not name the file
    "gains-missing": (["verify", ARM, "--gains", "none.json"], "cannot read"),
    "gains-for-another-structure": (["verify", "thesis-4.4-rotating-arm", "--gains", "g.json"], "gains are for S5"),
    "synthesize-wrong-extension": (["synthesize", ARM, "-o", "g.txt"], ".json"),
    "simulate-wrong-extension": (["simulate", ARM, "-o", "t.txt"], ".csv or .npz"),
    "plot-wrong-extension": (["simulate", ARM, "--plot", "p.jpg"], ".png"),
    "output-folder-is-a-file": (["synthesize", ARM, "-o", "afile/g.json"], "Not a directory"),
    "output-dir-is-a-file": (["synthesize-and-verify", ARM, "-o", "afile"], "not a directory"),
    "output-onto-a-directory": (["synthesize", ARM, "-o", "adir.json"], "Is a directory"),
    "output-folder-read-only": (["synthesize", ARM, "-o", "readonly/g.json"], "Permission denied"),
    "output-folder-sysfs": (["synthesize", ARM, "-o", "/sys/g.json"], "Permission denied"),  # even for root
    "param-not-a-number": (["describe", ARM, "--param", "k=abc"], "not a number"),
    "param-non-finite": (["describe", ARM, "--param", "k=inf"], "non-finite"),
    "param-unknown-name": (["describe", ARM, "--param", "nope=1"], "unknown name"),
}


@pytest.fixture(scope="module")
def results(gainset_file, tmp_path_factory):
    root = tmp_path_factory.mktemp("cli")

    def one(case):
        d = root / case
        d.mkdir()
        _setup(d, gainset_file)
        before = tree(d)
        proc = cli(*CASES[case][0], cwd=d)
        return case, (proc, before, tree(d), d)

    with ThreadPoolExecutor(max_workers=2) as pool:
        out = dict(pool.map(one, sorted(CASES)))
    yield out
    for case in CASES:
        (root / case / "readonly").chmod(0o755)


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exits_2_with_one_error_line_and_writes_nothing(case, results):
    proc, before, after, d = results[case]
    if case == "output-folder-read-only" and os.geteuid() == 0:
        pytest.skip("running as root: the read-only folder is writable (see output-folder-sysfs)")
    if case == "output-folder-sysfs" and not _sysfs_unwritable():
        pytest.skip("no read-only /sys here")
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, (proc.returncode, proc.stderr[-2000:])
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout == ""
    assert CASES[case][1] in lines[0], lines[0]
    assert after == before, f"files written: {sorted(set(after) - set(before))}"


def test_gain_set_for_another_plant_is_refused(tmp_path, gainset_file):
    # thesis-6.5 with the Table 4.1 arm instead of Table 6.1: same structure (S5) and size
    # (n = 2, m = 1), another plant. The gain set records plant "rotating-arm-6.1".
    d = tmp_path
    _setup(d, gainset_file, readonly=False)
    proc = cli("verify", "arm41-s5.toml", "--gains", "g.json", "--json", cwd=d)
    assert proc.returncode == 2 and proc.stderr.startswith("error: gain set field 'plant'"), proc.stderr[-500:]


def test_valid_runs_still_work(tmp_path, gainset_file):
    # control: the same entry point accepts the good versions of these inputs
    shutil.copy(gainset_file, tmp_path / "g.json")
    proc = cli("simulate", ARM, "--gains", "g.json", "-o", "t.csv", "--json", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["status"] == "completed"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.json", "t.csv"]  # no temp file left
