"""The command line's messages and outputs: markup in names, usage errors,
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


def _gainset_variant(gains: dict, **changes) -> str:
    g = json.loads(json.dumps(gains))
    for key, value in changes.items():
        if key == "params_gains":
            g["params"]["gains"] = value
        else:
            g[key] = value
    return json.dumps(g).replace('"@1e999@"', "1e999")


def _setup(d: pathlib.Path, sweep_file: pathlib.Path, gains: pathlib.Path) -> None:
    g = json.loads(gains.read_text())
    (d / "g-str.json").write_text(_gainset_variant(g, params_gains={"scale": "__import__('os')"}))
    (d / "g-1e999.json").write_text(_gainset_variant(g, params_gains={"scale": "@1e999@"}))
    (d / "g-1e300.json").write_text(_gainset_variant(g, L=[[1e300], [1e300]], k=[[1e300]]))
    inexact = TEXT[INEXACT]
    (d / "look1.toml").write_text(inexact.replace('Kd = "Kd"', 'Kd = "\U0001d40ad"'), encoding="utf-8")
    (d / "look2.toml").write_text(inexact.replace('Kd = "Kd"', 'Kd = "\uff53\uff51\uff52\uff54(Kd)"'),
                                  encoding="utf-8")
    (d / "look3.toml").write_text(inexact.replace("[design]\n", '[design]\n"\U0001d40ad" = 0.5\n'),
                                  encoding="utf-8")
    custom = (pathlib.Path(__file__).parents[2] / "examples" / "s3-custom-plant.toml").read_text()
    (d / "negmass.toml").write_text(custom.replace('B = ["0", "1/m"]', 'B = ["0", "1/(m - 3)"]'))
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


#: id → (arguments, expected exit status, text that must appear in the error line, or — for exit
#: 0 — a file that must exist afterwards)
MESSAGES = {
    # item 7: messages that name the field
    "gainset-param-string": (["verify", ARM, "--gains", "g-str.json"], 2, "params.gains.scale"),
    "gainset-param-1e999": (["verify", ARM, "--gains", "g-1e999.json"], 2, "params.gains.scale"),
    "eta-negative": (["simulate", ARM, "--method", "switch", "--eta", "-1"], 2, "--eta"),
    "negative-mass-describe": (["describe", "negmass.toml"], 2, "plant.params.m"),
    "negative-mass-simulate": (["simulate", "negmass.toml"], 2, "plant.params.m"),
    # item 8: look-alike names are refused, naming the character
    "lookalike-expression": (["describe", "look1.toml"], 2, "U+1D40A"),
    "lookalike-function": (["describe", "look2.toml"], 2, "U+FF53"),
    "lookalike-design-key": (["describe", "look3.toml"], 2, "U+1D40A"),
    "lookalike-param": (["describe", INEXACT, "--param", "\U0001d40ad=0.3"], 2, "U+1D40A"),
    "lookalike-grid": (["sweep", INEXACT, "--grid", "\U0001d40ad=0.1:0.2:2"], 2, "U+1D40A"),
    # item 9: counts, one -o rule
    "seeds-negative": (["bifurcate", ARM, "--param-name", "k", "--from", "1", "--to", "2", "--seeds", "-3"], 2,
                       "--seeds"),
    "seed-negative": (["orbits", ARM, "--seed", "-1"], 2, "--seed"),
    "synthesize-missing-folder": (["synthesize", ARM, "-o", "new/dir/g.json"], 0, "new/dir/g.json"),
    "simulate-missing-folder": (["simulate", ARM, "-o", "new2/t.csv"], 0, "new2/t.csv"),
    # item 10: usable options
    "place-without-poles": (["synthesize", ARM, "--controller", "place"], 2, "--poles"),
    "place-with-poles": (["synthesize", ARM, "--controller", "place", "--poles", "-3+1j,-3-1j", "-o", "p.json"],
                         0, "p.json"),
    "robust-20": (["synthesize", ARM, "--robust", "20", "-o", "r.json"], 0, "r.json"),
}


@pytest.fixture(scope="module")
def sweep_file(tmp_path_factory) -> pathlib.Path:
    d = tmp_path_factory.mktemp("sweep")
    proc = cli("sweep", INEXACT, "--grid", "Kd=0.1:0.4:3", "--task", "simulate", "--scheduler", "serial",
               "-o", "s.parquet", "-q", cwd=d)
    assert proc.returncode == 0, proc.stderr
    return d / "s.parquet"


@pytest.fixture(scope="module")
def results(sweep_file, gainset_file, tmp_path_factory):
    root = tmp_path_factory.mktemp("cli-messages")
    jobs = {}
    jobs[("json", "warnings")] = (["simulate", ARM, "--gains", "g-1e300.json", "--json"], None)
    for group, cases in (("markup", MARKUP), ("usage", USAGE), ("partial", PARTIAL), ("messages", MESSAGES),
                         ("json", {"warnings": jobs.pop(("json", "warnings"))})):
        for cid, case in cases.items():
            d = root / f"{group}-{cid}"
            d.mkdir()
            _setup(d, sweep_file, gainset_file)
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
    lines = _not_compile_notice(proc.stderr)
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
    lines = _not_compile_notice(proc.stderr)
    assert proc.returncode == 2, proc.stderr[-1500:]
    assert len(lines) == 1 and lines[0].startswith("error: ") and named in lines[0], proc.stderr
    assert ".tmp" not in lines[0]
    for name in absent:
        assert not (d / name).exists(), f"{name} left behind"
    assert not [p for p in d.rglob("*") if p.name.startswith(".")], "temp files left behind"


@pytest.mark.parametrize("cid", sorted(MESSAGES))
def test_messages_counts_and_options(results, cid):
    """Items 7–10: one line naming the field/option/character (exit 2), or the command now works
    (exit 0, its file written)."""
    args, status, text = MESSAGES[cid]
    proc, d = results[("messages", cid)]
    assert proc.returncode == status, proc.stderr[-1500:]
    if status == 2:
        lines = _not_compile_notice(proc.stderr)
        assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
        assert text in lines[0], lines[0]
        assert "could not convert" not in lines[0] and "nan" not in lines[0].split(":")[-1]
    else:
        assert (d / text).is_file()


def test_runtime_warnings_go_into_the_json(results):
    """Item 9: RuntimeWarnings of an extreme gain set (L = k = 1e300) are reported in the JSON,
    not leaked to stderr."""
    proc, _ = results[("json", "warnings")]
    assert proc.returncode in (0, 1), proc.stderr[-1500:]
    assert _not_compile_notice(proc.stderr) == [], proc.stderr[-1500:]
    data = json.loads(proc.stdout)
    assert any(w.startswith("RuntimeWarning") for w in data["warnings"])


def test_solver_advice_names_a_real_option(monkeypatch):
    """Item 10: the advice on a solver failure names options the CLI has (it said "try
    solver=SCS", and there was no solver option)."""
    import cvxpy as cp
    from typer.testing import CliRunner

    from workbench.cli import app
    from workbench.pipeline import synthesize_gains
    from workbench.synthesis.errors import SynthesisError

    def fail(self, *a, **k):
        raise cp.error.SolverError("simulated numerical difficulty")

    monkeypatch.setattr(cp.Problem, "solve", fail)
    with pytest.raises(SynthesisError) as info:
        synthesize_gains(ARM, objective="max-decay")
    msg = str(info.value)
    assert "--solver SCS" in msg and "--decay" in msg
    helptext = CliRunner().invoke(app, ["synthesize", "--help"]).output
    assert "--solver" in helptext and "--poles" in helptext


def _not_compile_notice(stderr: str) -> list[str]:
    """stderr lines other than the one-off "compiling the simulator" notice of a cold cache."""
    return [ln for ln in stderr.splitlines() if not ln.startswith("compiling the simulator")]
