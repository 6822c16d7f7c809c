"""Execute every design notebook (SPEC §7) in quick mode and check that it ran and wrote its gain sets.

Each notebook is copied to a temporary directory and executed there with nbclient (kernel
``python3``, ``WORKBENCH_QUICK=1``, ``MPLBACKEND=Agg``), so no outputs, figures or gain sets are
written into the repository. The committed notebooks must carry no outputs.

The kernel is the ``python3`` kernelspec that ipykernel installs into the environment's
``share/jupyter/kernels`` (``pip install -e .[dev]``); jupyter_client launches it with
``sys.executable`` (it replaces the spec's ``python``), which ``test_kernel_runs_this_interpreter``
checks. The numba kernels of the simulator are compiled (and cached on disk) once by a fixture
before the first notebook, so the per-notebook time budget measures the notebook, not the JIT.

With ``WORKBENCH_EXECUTED_NOTEBOOKS=DIR`` set, each notebook that passes is also written, executed,
to ``DIR`` (CI sets it; ``docs/site/build.py`` then shows these copies instead of executing the
notebooks a second time).
"""
from __future__ import annotations

import os
import pathlib
import shutil
import sys
import time

import ipykernel  # noqa: F401  (the kernel nbclient starts: the dev extra, as nbformat and nbclient)
import nbclient
import nbformat
import pytest

ROOT = pathlib.Path(__file__).resolve().parents[2]
NB_DIR = ROOT / "notebooks"

#: notebook → the gain sets it must write (under gainsets/ next to the notebook)
NOTEBOOKS: dict[str, tuple[str, ...]] = {
    "3.2-flexible-servo": ("3.2-flexible-servo.json",),
    "3.3-furuta": ("3.3-furuta.json",),
    "4.4-rotating-arm": ("4.4-rotating-arm-set1.json", "4.4-rotating-arm-set4.json"),
    "4.5-bifurcation": ("4.5-bifurcation.json",),
    "5.5-reduced-order": ("5.5-reduced-order.json",),
    "6.5-design": ("6.5-design.json", "6.5-nominal.json"),
    "7.5-inexact": ("7.5-inexact-undercompensated.json", "7.5-inexact-overcompensated-underdamped.json",
                    "7.5-inexact-overcompensated-overdamped.json"),
    "two-contact-stage": ("two-contact-stage.json",),   # p = 2 contacts
    "identification": ("identification.json",),          # record -> identified law -> robust design
    "first-plant": ("first-plant.json",),                # the user's linear axis (docs/first-plant.md)
}
CELL_TIMEOUT_S = 300          # per cell
NOTEBOOK_BUDGET_S = 150       # per notebook in quick mode (CI: all seven well under 8 min on 2 cores)
KERNEL = "python3"


def _kernel_name() -> str:
    from jupyter_client.kernelspec import KernelSpecManager, NoSuchKernel

    try:
        KernelSpecManager().get_kernel_spec(KERNEL)
    except NoSuchKernel:  # pragma: no cover - ipykernel installs the spec; say how to get it
        pytest.fail(f"no Jupyter kernel {KERNEL!r}: install the dev extras (pip install -e .[dev]) or run "
                    f"`{sys.executable} -m ipykernel install --sys-prefix`")
    return KERNEL


def _execute(nb, workdir: pathlib.Path) -> float:
    client = nbclient.NotebookClient(nb, kernel_name=_kernel_name(), timeout=CELL_TIMEOUT_S,
                                     resources={"metadata": {"path": str(workdir)}})
    t0 = time.perf_counter()
    client.execute()              # raises CellExecutionError naming the failing cell
    return time.perf_counter() - t0


@pytest.fixture(scope="session")
def compiled_simulator() -> None:
    """Compile (and cache) the simulator's numba kernels once, outside the notebook budgets."""
    import numpy as np

    from workbench.models.scenario import get_scenario
    from workbench.verify.simulation.assemble import closed_loop, initial_state
    from workbench.verify.simulation.simulator import simulate

    for name in ("thesis-4.4-rotating-arm", "thesis-7.5-inexact"):
        res = get_scenario(name).resolve()
        loop = closed_loop(res)
        simulate(loop, initial_state(res), 1.0, sensitivity=True)
        simulate(loop, initial_state(res), 1.0, method="switch")
    assert np.isfinite(1.0)


@pytest.fixture()
def quick_env(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("WORKBENCH_QUICK", "1")
    monkeypatch.setenv("MPLBACKEND", "Agg")


def test_every_analysis_has_a_notebook() -> None:
    present = sorted(p.stem for p in NB_DIR.glob("*.ipynb"))
    assert present == sorted(NOTEBOOKS)


@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_committed_notebook_has_no_outputs(name: str) -> None:
    nb = nbformat.read(NB_DIR / f"{name}.ipynb", as_version=4)
    nbformat.validate(nb)
    code = [c for c in nb.cells if c.cell_type == "code"]
    assert code, "a notebook without code"
    assert all(not c.get("outputs") and c.get("execution_count") is None for c in code)
    assert nb.cells[0].cell_type == "markdown" and "SPEC" in nb.cells[0].source
    assert "Conclusions (computed)" in "".join(c.source for c in nb.cells if c.cell_type == "markdown")


def test_kernel_runs_this_interpreter(tmp_path: pathlib.Path) -> None:
    """The python3 kernel runs with this interpreter (so it imports this workbench)."""
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("import sys, workbench; print(sys.executable); print(workbench.__file__)")]
    _execute(nb, tmp_path)
    text = "".join(o.get("text", "") for o in nb.cells[0].outputs if o.get("output_type") == "stream")
    exe, pkg = text.split()[:2]
    assert os.path.realpath(exe) == os.path.realpath(sys.executable)
    assert pathlib.Path(pkg).resolve().is_relative_to(ROOT)


@pytest.mark.slow
@pytest.mark.parametrize("name", sorted(NOTEBOOKS))
def test_notebook_executes_in_quick_mode(name: str, tmp_path: pathlib.Path, quick_env: None,
                                         compiled_simulator: None) -> None:
    from workbench.synthesis.gainset import GainSet

    src = NB_DIR / f"{name}.ipynb"
    before = src.read_bytes()
    shutil.copy(src, tmp_path / src.name)
    nb = nbformat.read(tmp_path / src.name, as_version=4)
    elapsed = _execute(nb, tmp_path)

    errors = [o for c in nb.cells if c.cell_type == "code" for o in c.get("outputs", []) if o.get("output_type") == "error"]
    assert not errors
    assert src.read_bytes() == before, "the committed notebook was modified"
    for gs_name in NOTEBOOKS[name]:
        path = tmp_path / "gainsets" / gs_name
        assert path.is_file(), f"{name} did not write gainsets/{gs_name}"
        gs = GainSet.load(path)
        assert gs.params.get("scenario", "").startswith(("thesis-", "two-contact-stage", "identified-", "example-"))
        assert gs.params.get("verdict_in_notebook") in ("pass", "fail")
    assert list((tmp_path / "figures").glob("*.png")), "no figure written"
    # the last code cell prints the computed conclusions as Markdown
    last = [c for c in nb.cells if c.cell_type == "code"][-1]
    md_out = [o for o in last.outputs if o.get("output_type") == "display_data" and "text/markdown" in o.get("data", {})]
    assert md_out and md_out[0]["data"]["text/markdown"].count("* ") >= 3
    assert elapsed < NOTEBOOK_BUDGET_S, f"{name} took {elapsed:.0f} s in quick mode"
    keep = os.environ.get("WORKBENCH_EXECUTED_NOTEBOOKS")
    if keep:  # for the documentation site (docs/site/build.py), only once everything above passed
        pathlib.Path(keep).mkdir(parents=True, exist_ok=True)
        nbformat.write(nb, pathlib.Path(keep) / src.name)
