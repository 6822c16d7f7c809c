"""Reliability round 2 (issue 14) at the command line: markup in names, usage errors,
all-or-nothing outputs, counts, look-alike names, messages that name the field.

Every case runs the installed ``workbench`` entry point in a subprocess (WORKBENCH_QUICK=1) in
its own folder; the cases run two at a time (one per core) in one module fixture, so the module
costs about one CLI start-up per case divided by two.
"""
from __future__ import annotations

import json
import os
import pathlib
import tempfile
from concurrent.futures import ThreadPoolExecutor

import pytest

from .conftest import builtin_scenario_text, cli, tree

ARM = "thesis-6.5-rotating-arm"
INEXACT = "thesis-7.5-inexact"
TEXT = builtin_scenario_text()
MARKUP_NAME = "arm [/bold] x[/] [bold]b[/bold] :smile:"
MARKUP_DESC = "d [/] [red]r[/red] [/bold"


def _sys_unwritable() -> bool:
    try:
        fd, name = tempfile.mkstemp(dir="/sys")
    except OSError:
        return True
    os.close(fd)
    os.unlink(name)
    return False


def _markup_toml() -> str:
    text = TEXT[ARM]
    lines = text.splitlines()
    out = []
    for ln in lines:
        if ln.startswith("name = "):
            ln = f"name = {json.dumps(MARKUP_NAME)}"
        elif ln.startswith("description = "):
            ln = f"description = {json.dumps(MARKUP_DESC)}"
        out.append(ln)
    return "\n".join(out) + "\n"


def _setup(d: pathlib.Path, sweep_file: pathlib.Path) -> None:
    (d / "mk.toml").write_text(_markup_toml(), encoding="utf-8")
    (d / "s.parquet").write_bytes(sweep_file.read_bytes())
    raw = bytearray(sweep_file.read_bytes())
    mid = len(raw) // 2
    raw[mid:mid + 64] = b"\xa5" * 64          # corrupt the data pages, keep the footer
    (d / "bad.parquet").write_bytes(bytes(raw))


#: id → (arguments, expected exit status, text that must appear on stdout)
MARKUP = {
    "describe": (["describe", "mk.toml"], 0),
    "simulate": (["simulate", "mk.toml", "-o", "t.csv"], 0),
    "verify": (["verify", "mk.toml", "-o", "out"], 0),
    "verify-json": (["verify", "mk.toml", "--json", "-o", "out"], 0),
    "orbits": (["orbits", "mk.toml", "--n-initial", "2"], 0),
    "synthesize": (["synthesize", "mk.toml", "-o", "g.json"], 0),
}

#: id → (arguments, text that must appear in the one error line)
USAGE = {
    "bad-float": (["simulate", ARM, "--t-end", "abc"], "--t-end"),
    "bad-int": (["orbits", ARM, "--n-initial", "abc"], "--n-initial"),
    "unknown-option": (["simulate", ARM, "--nope"], "--nope"),
    "missing-option": (["bifurcate", ARM, "--from", "1", "--to", "2"], "--param-name"),
    "unknown-command": (["simulat", ARM], "simulat"),
}

#: id → (arguments, files that must not exist afterwards, text of the error line)
PARTIAL = {
    "simulate-plot-unwritable": (["simulate", ARM, "-o", "t.csv", "--plot", "/sys/p.png"], ["t.csv"], "/sys/p.png"),
    "map-robustness-unwritable": (["map", "s.parquet", "--x", "Kd", "-o", "m.png", "--robustness", "/sys/r.png"],
                                  ["m.png"], "/sys/r.png"),
    "map-corrupt-parquet": (["map", "bad.parquet", "--x", "Kd", "-o", "m.png"], ["m.png"], "bad.parquet"),
    "verify-dir-unwritable": (["verify", ARM, "-o", "/sys/out"], [], "/sys/out"),
}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> pathlib.Path:
    d = tmp_path_factory.mktemp("sweep")
    proc = cli("sweep", INEXACT, "--grid", "Kd=0.1:0.4:3", "--task", "simulate", "--scheduler", "serial",
               "-o", "s.parquet", "-q", cwd=d)
    assert proc.returncode == 0, proc.stderr
    return d / "s.parquet"


@pytest.fixture(scope="module")
def results(sweep_file, tmp_path_factory):
    root = tmp_path_factory.mktemp("round2")
    jobs = {}
    for group, cases in (("markup", MARKUP), ("usage", USAGE), ("partial", PARTIAL)):
        for cid, case in cases.items():
            d = root / f"{group}-{cid}"
            d.mkdir()
            _setup(d, sweep_file)
            jobs[(group, cid)] = (case[0], d)
    with ThreadPoolExecutor(max_workers=2) as pool:
        futs = {k: pool.submit(lambda a, d: (cli(*a, cwd=d), d), a, d) for k, (a, d) in jobs.items()}
        return {k: f.result() for k, f in futs.items()}


@pytest.mark.parametrize("cid", sorted(MARKUP))
def test_markup_in_names_is_printed_literally(results, cid):
    """Item 1: rich markup in the scenario's name/description is text, not markup (was exit 3,
    ``internal error: MarkupError``, after the -o files were written)."""
    proc, d = results[("markup", cid)]
    assert proc.returncode == MARKUP[cid][1], proc.stderr[-1500:]
    assert "internal error" not in proc.stderr
    if cid == "verify-json":
        assert json.loads(proc.stdout)["scenario"] == MARKUP_NAME
    else:
        assert MARKUP_NAME in proc.stdout, proc.stdout[:500]
    if cid == "describe":
        assert MARKUP_DESC in proc.stdout


@pytest.mark.parametrize("cid", sorted(USAGE))
def test_usage_errors_are_one_line(results, cid):
    """Item 6: a usage error is one ``error: ...`` line naming the option/command, exit 2 (was
    typer's 5–6 line boxed usage text)."""
    proc, _ = results[("usage", cid)]
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert USAGE[cid][1] in lines[0]
    assert proc.stdout == ""


def test_help_is_unchanged():
    proc = cli("simulate", "--help")
    assert proc.returncode == 0 and "Usage:" in proc.stdout and "--t-end" in proc.stdout
    bare = cli()
    assert "Usage:" in bare.stdout + bare.stderr and "simulate" in bare.stdout + bare.stderr


@pytest.mark.parametrize("cid", sorted(PARTIAL))
def test_outputs_are_all_or_nothing(results, cid):
    """Item 4: a failing output leaves none of the command's outputs behind, and the error
    names the user's path (never a temp file)."""
    args, absent, named = PARTIAL[cid]
    if "/sys/" in " ".join(args) and not _sys_unwritable():
        pytest.skip("/sys is writable here")
    proc, d = results[("partial", cid)]
    lines = proc.stderr.splitlines()
    assert proc.returncode == 2, proc.stderr[-1500:]
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], proc.stderr
    assert ".tmp" not in lines[0]
    for name in absent:
        assert not (d / name).exists(), f"{name} left behind"
    assert not [p for p in d.rglob("*") if p.name.startswith(".")], "temp files left behind"
