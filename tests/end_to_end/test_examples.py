"""Every example says in its first lines which verdict it shows (and why, when it fails on
purpose), and shows it: the main job run on each file gives that verdict."""
from __future__ import annotations

import pathlib
import re

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").glob("*.toml"))


def _stated(path: pathlib.Path) -> tuple[str, str]:
    head = [ln for ln in path.read_text(encoding="utf-8").splitlines()[:8] if ln.startswith("#")]
    m = next((re.search(r"Expected verdict: (pass|fail)(.*)", ln) for ln in head
              if "Expected verdict:" in ln), None)
    assert m, f"{path.name}: no '# Expected verdict: pass|fail' in its first comment lines"
    return m.group(1), m.group(2)


@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_states_its_verdict(path: pathlib.Path) -> None:
    verdict, why = _stated(path)
    if verdict == "fail":
        assert "on purpose" in why, f"{path.name}: a failing example says why it fails"


@pytest.mark.slow
@pytest.mark.parametrize("path", EXAMPLES, ids=[p.stem for p in EXAMPLES])
def test_example_shows_the_stated_verdict(path: pathlib.Path) -> None:
    from workbench.models.scenario import load_scenario
    from workbench.pipeline import synthesize_and_verify

    verdict, _ = _stated(path)
    report = synthesize_and_verify(load_scenario(path))
    assert report.verdict == verdict, (path.name, report.reasons)
