"""The documentation site's own machinery (docs/site): docstring clean-up, staging, notebook reuse.

The site itself is built by ``make docs`` in CI (``.ci/run``), which fails on any warning; these
tests pin the pieces that decide what the build sees, without running Sphinx.
"""
from __future__ import annotations

import json
import pathlib
import subprocess

import pytest

#: docutils comes with the docs extra (requirements-docs.lock: make install-docs, which .ci/run runs);
#: make test installs requirements-dev.lock only, so the two reST checks below skip without it
DOCUTILS_MISSING = "docutils is not installed: it is in the docs extra (make install-docs), not in make test's lock"

ROOT = pathlib.Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "site"


from tests.docs.site_modules import load as _load  # noqa: E402


conf = _load("conf")
build = _load("build")


def _rst_problems(lines: list[str]) -> list[str]:
    """docutils system messages (level ≥ warning) for the reST text, with substitutions unknown."""
    docutils_core = pytest.importorskip("docutils.core", reason=DOCUTILS_MISSING)
    doctree = docutils_core.publish_doctree("\n".join(lines), settings_overrides={
        "report_level": 5, "halt_level": 5, "warning_stream": False})
    return [m.astext() for m in doctree.findall(lambda n: n.tagname == "system_message") if m["level"] >= 2]


def test_bars_markdown_tables_and_simple_tables_become_valid_rest() -> None:
    doc = [
        "Friction F(v) = g(|v|)·sign(v), see ``abs(v) | 0`` and :math:`|x|`.",
        "",
        "| id | gains |",
        "|---|---|",
        "| S1 | ``Ky`` (1×m) |",
        "| S4 | ``n1``, ``n2`` |",
        "",
        "=====  ==========  ======",
        "law    force       ref",
        "=====  ==========  ======",
        "a      |v|·Fv      [2.1]",
        "b      g(|v|)      [2.6], [2.7]",
        "=====  ==========  ======",
        "",
        "Literal::",
        "",
        "    x = |y|",
        "",
        ">>> abs(-1) | 0",
        "1",
    ]
    assert _rst_problems(doc), "the raw text should not be valid reST (else this test proves nothing)"
    out = conf._rst_friendly(doc)
    assert _rst_problems(out) == []
    text = "\n".join(out)
    assert r"g(\|v\|)" in text and "``abs(v) | 0``" in text and ":math:`|x|`" in text
    assert ".. list-table::" in text and "* - S1" in text
    assert "    x = |y|" in text and ">>> abs(-1) | 0" in text   # literal block and doctest untouched
    docutils_core = pytest.importorskip("docutils.core", reason=DOCUTILS_MISSING)
    rendered = docutils_core.publish_string("\n".join(out), writer="html",
                                            settings_overrides={"report_level": 5}).decode()
    assert "g(|v|)" in rendered and "|v|·Fv" in rendered


def test_dataclass_factory_defaults_and_quoted_annotations_are_parseable() -> None:
    from workbench.verify.simulation.trajectory import Trajectory

    sig = "(t: 'np.ndarray', stats: 'dict[str, Any]' = <factory>)"
    new, ret = conf._process_signature(None, "class", "Trajectory", Trajectory, None, sig, "'None'")
    assert new == "(t: np.ndarray, stats: dict[str, Any] = dict())" and ret == "None"


def _notebook(source: str, outputs: list[dict]) -> dict:
    return {"cells": [{"cell_type": "markdown", "metadata": {}, "source": "# t"},
                      {"cell_type": "code", "metadata": {}, "source": source, "outputs": outputs,
                       "execution_count": 1 if outputs else None}],
            "metadata": {}, "nbformat": 4, "nbformat_minor": 5}


def test_an_executed_copy_is_reused_only_if_current_and_error_free(tmp_path: pathlib.Path) -> None:
    src, done = tmp_path / "src", tmp_path / "done"
    src.mkdir(), done.mkdir()
    ok = [{"output_type": "stream", "name": "stdout", "text": "1\n"}]
    (src / "a.ipynb").write_text(json.dumps(_notebook("print(1)", [])))
    (done / "a.ipynb").write_text(json.dumps(_notebook("print(1)", ok)))
    assert build._executed_copy(src / "a.ipynb", done) is not None
    assert build._executed_copy(src / "a.ipynb", None) is None
    (done / "a.ipynb").write_text(json.dumps(_notebook("print(2)", ok)))          # stale: other source
    assert build._executed_copy(src / "a.ipynb", done) is None
    err = [{"output_type": "error", "ename": "E", "evalue": "", "traceback": []}]
    (done / "a.ipynb").write_text(json.dumps(_notebook("print(1)", err)))         # failed run
    assert build._executed_copy(src / "a.ipynb", done) is None


def test_staging_without_spec_writes_the_fallback_page(tmp_path: pathlib.Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(build, "_spec_path", lambda: None)
    staged = build.stage(tmp_path / "src", None)
    assert staged["spec"] is None and "not found" in (tmp_path / "src" / "spec.md").read_text()
    assert sorted(staged["executed"]) == sorted(p.stem for p in (ROOT / "notebooks").glob("*.ipynb"))
    for name in ("index.md", "README.md", "api.md", "notebooks.md", "docs/ARCHITECTURE.md", "docs/cli.md",
                 "docs/scenario-format.md"):
        assert (tmp_path / "src" / name).is_file(), name
    # SPEC.md is staged into the build folder only, never tracked in the repository
    tracked = subprocess.run(["git", "-C", str(ROOT), "ls-files", "*SPEC.md"], capture_output=True, text=True)
    assert tracked.returncode != 0 or tracked.stdout.strip() == ""
