"""The CI entry point, the Makefile and the lock files say the same thing as the README:
``make test`` is exactly what CI runs, and the three lock files pin one set of versions."""
from __future__ import annotations

import importlib.util
import pathlib
import re

ROOT = pathlib.Path(__file__).resolve().parents[2]


def _check_lock():
    spec = importlib.util.spec_from_file_location("check_lock", ROOT / ".ci" / "check_lock.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_lock_files_agree_with_each_other_and_pyproject() -> None:
    assert _check_lock().consistency_problems() == []


def test_consistency_check_catches_a_moved_pin(tmp_path: pathlib.Path) -> None:
    """A runtime pin that differs from the docs lock's is reported (the check can fail)."""
    for name in ("requirements.lock", "requirements-dev.lock", "requirements-docs.lock"):
        (tmp_path / name).write_text((ROOT / name).read_text())
    lock = tmp_path / "requirements.lock"
    text = lock.read_text()
    numpy = re.search(r"^numpy==(\S+)", text, re.M).group(1)
    lock.write_text(text.replace(f"numpy=={numpy}", "numpy==0.0.1"))
    bad = _check_lock().consistency_problems(tmp_path)
    assert any(b.startswith("numpy:") and "0.0.1" in b for b in bad), bad


def test_runtime_lock_holds_no_test_or_docs_tools() -> None:
    pinned = _check_lock().pins(ROOT / "requirements.lock")
    assert not {"pytest", "hypothesis", "sphinx", "myst-nb", "ipykernel", "nbclient"} & set(pinned)


def test_ci_runs_make_test_without_a_tier_switch() -> None:
    """No environment variable in .ci/run changes which tests run: the quick tier is the
    default of tests/conftest.py, so a user's `make test` is CI's."""
    run = (ROOT / ".ci" / "run").read_text()
    commands = [ln.strip() for ln in run.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    assert "make test" in commands
    assert not any("WORKBENCH_QUICK" in c or "PYTEST_ADDOPTS" in c for c in commands)
    make = (ROOT / "Makefile").read_text()
    assert re.search(r"^test: .*\n\t\$\(BIN\)/python -m pytest -n auto --dist loadfile\n", make, re.M)
    assert re.search(r"^test-all: .*\n\t\$\(BIN\)/python -m pytest --all -n auto --dist loadfile\n", make, re.M)

