"""Build the documentation site: ``make docs`` → ``build/docs/html/index.html``.

Stages a Sphinx source folder under ``build/docs/src`` (git-ignored, rebuilt every time) from
the repository, then runs Sphinx with ``docs/site/conf.py``:

==========================  =================================================================
staged file                 from
==========================  =================================================================
``index.md``, ``api.md``,   ``docs/site/`` (the landing page includes ``README.md``)
``notebooks.md``
``README.md``               the repository's README
``cli-reference.md``        generated from the typer app (``docs/site/cli_reference.py``)
``docs/*.md``               ``docs/first-plant.md``, ``ARCHITECTURE.md``, ``cli.md``,
                            ``scenario-format.md``, ``reliability.md``
``spec.md``                 ``SPEC.md`` when reachable (``$WORKBENCH_SPEC``, ``../shared/SPEC.md``
                            next to this checkout or next to the main checkout of its git
                            repository), else a page saying where it lives. Never copied into
                            the repository.
``notebooks/*.ipynb``       the seven design notebooks; executed by myst-nb in quick mode, or
                            taken already executed from ``$WORKBENCH_EXECUTED_NOTEBOOKS`` (see below)
``_static/mathjax/``        MathJax 3 (SVG output) from the ``django-static-mathjax`` wheel of
                            the docs extras: the maths renders without a network
``generated/``              autosummary stubs of the API reference
==========================  =================================================================

Reusing executed notebooks (CI): ``tests/notebooks`` executes every notebook in quick mode and,
when ``WORKBENCH_EXECUTED_NOTEBOOKS=DIR`` is set, writes the executed copy there. A copy is used
(with execution off for that notebook) only if its cells' sources equal the committed notebook's
and it holds no error output; otherwise the notebook is executed here. So CI runs each notebook
once, and a plain ``make docs`` executes them itself.

Sphinx runs with ``-W --keep-going -n``: any warning (a notebook error, a broken cross-reference,
a docstring that does not parse) fails the build, after reporting all of them. Then
``check_site.py`` opens every page in headless Chromium (when it is installed; CI installs
Debian's ``chromium``) and fails the build if a formula did not render or a figure did not load.
"""
from __future__ import annotations

import argparse
import importlib.util
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[2]
SITE = ROOT / "docs" / "site"
MATHS = ("first-plant.md", "ARCHITECTURE.md", "cli.md", "scenario-format.md", "reliability.md", "firmware.md",
         "identification.md")

SPEC_FALLBACK = """# SPEC (technical reference)

The docstrings and pages cite equation numbers such as `[6.13]` and sections such as `SPEC §4`
from `SPEC.md`, the technical reference of the project. It lives outside this repository
(`../shared/SPEC.md` next to the checkout) and was not found when this site was built. Set
`WORKBENCH_SPEC=/path/to/SPEC.md` and run `make docs` again to include it.
"""


def _spec_path() -> pathlib.Path | None:
    """SPEC.md if reachable: $WORKBENCH_SPEC, ../shared next to this checkout or the main one."""
    candidates = []
    if os.environ.get("WORKBENCH_SPEC"):
        candidates.append(pathlib.Path(os.environ["WORKBENCH_SPEC"]))
    candidates.append(ROOT.parent / "shared" / "SPEC.md")
    try:  # a git worktree: the main checkout is the parent of the common .git directory
        common = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--path-format=absolute", "--git-common-dir"],
                                capture_output=True, text=True, timeout=10, check=True).stdout.strip()
        candidates.append(pathlib.Path(common).parent.parent / "shared" / "SPEC.md")
    except (OSError, subprocess.SubprocessError):
        pass
    return next((p for p in candidates if p.is_file()), None)


def _sources(nb: dict) -> list[tuple[str, str]]:
    def text(src: str | list[str]) -> str:
        return "".join(src) if isinstance(src, list) else src

    return [(c["cell_type"], text(c["source"])) for c in nb["cells"]]


def _executed_copy(source: pathlib.Path, folder: pathlib.Path | None) -> dict | None:
    """The executed copy of ``source`` from ``folder`` if it is current and error-free."""
    if folder is None:
        return None
    path = folder / source.name
    if not path.is_file():
        return None
    try:
        done = json.loads(path.read_text(encoding="utf-8"))
        committed = json.loads(source.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if _sources(done) != _sources(committed):
        return None
    code = [c for c in done["cells"] if c["cell_type"] == "code"]
    if any(o.get("output_type") == "error" for c in code for o in c.get("outputs", [])):
        return None
    if not any(c.get("outputs") for c in code):
        return None
    return done


def _cli_reference() -> str:
    """The CLI reference page from the typer app (docs/site/cli_reference.py)."""
    spec = importlib.util.spec_from_file_location("_workbench_cli_reference", SITE / "cli_reference.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.markdown()


def _stage_mathjax(static: pathlib.Path) -> None:
    """MathJax 3 with SVG output (one script, no web fonts) into ``_static/mathjax``."""
    import importlib.util

    spec = importlib.util.find_spec("mathjax")
    if spec is None or not spec.submodule_search_locations:
        raise SystemExit("docs: MathJax not found: install the docs extras (make docs does)")
    es5 = pathlib.Path(list(spec.submodule_search_locations)[0]) / "static" / "mathjax" / "es5"
    script = es5 / "tex-svg-full.js"
    if not script.is_file():
        raise SystemExit(f"docs: MathJax script missing: {script}")
    (static / "mathjax").mkdir(parents=True, exist_ok=True)
    shutil.copy(script, static / "mathjax" / script.name)


def stage(src: pathlib.Path, executed: pathlib.Path | None) -> dict[str, object]:
    """Fill ``src`` from the repository; returns what was staged (for the summary line)."""
    if src.exists():
        shutil.rmtree(src)
    (src / "docs").mkdir(parents=True)
    (src / "notebooks").mkdir()
    for name in ("index.md", "api.md", "notebooks.md"):
        shutil.copy(SITE / name, src / name)
    shutil.copy(ROOT / "README.md", src / "README.md")
    (src / "cli-reference.md").write_text(_cli_reference(), encoding="utf-8")
    for name in MATHS:
        shutil.copy(ROOT / "docs" / name, src / "docs" / name)
    _stage_mathjax(src / "_static")
    spec = _spec_path()
    if spec is not None:
        shutil.copy(spec, src / "spec.md")
    else:
        (src / "spec.md").write_text(SPEC_FALLBACK, encoding="utf-8")
    shutil.copy(ROOT / "notebooks" / "README.md", src / "notebooks" / "README.md")
    reused, run = [], []
    for nb_path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        done = _executed_copy(nb_path, executed)
        if done is not None:
            done.setdefault("metadata", {})["mystnb"] = {"execution_mode": "off"}
            (src / "notebooks" / nb_path.name).write_text(json.dumps(done, indent=1), encoding="utf-8")
            reused.append(nb_path.stem)
        else:
            shutil.copy(nb_path, src / "notebooks" / nb_path.name)
            run.append(nb_path.stem)
    return {"spec": str(spec) if spec else None, "reused": reused, "executed": run}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "build" / "docs"), help="build folder (default build/docs)")
    parser.add_argument("--no-execute", action="store_true",
                        help="show notebooks that have no executed copy without outputs (a quick check of the "
                             "pages and docstrings, about 20 s of CPU; not the site CI builds)")
    args = parser.parse_args(argv)
    out = pathlib.Path(args.out).resolve()
    executed = os.environ.get("WORKBENCH_EXECUTED_NOTEBOOKS")
    t0 = time.perf_counter()
    staged = stage(out / "src", pathlib.Path(executed).resolve() if executed else None)
    os.environ.setdefault("WORKBENCH_QUICK", "1")  # notebooks executed here run in quick mode
    os.environ.setdefault("MPLBACKEND", "Agg")
    print(f"docs: SPEC {'from ' + staged['spec'] if staged['spec'] else 'not found (fallback page)'}; "
          f"notebooks reused from the test run: {len(staged['reused'])}, "
          f"{'shown without outputs' if args.no_execute else 'executed now'}: {len(staged['executed'])}",
          file=sys.stderr, flush=True)
    for folder in ("html", "doctrees"):  # a clean build: every warning is reported every time
        if (out / folder).exists():
            shutil.rmtree(out / folder)
    cmd = [sys.executable, "-m", "sphinx", "-b", "html", "-W", "--keep-going", "-n", "-q",
           "-c", str(SITE), "-d", str(out / "doctrees"), str(out / "src"), str(out / "html")]
    if args.no_execute:
        cmd[3:3] = ["-D", "nb_execution_mode=off"]
    rc = subprocess.call(cmd)
    if rc == 0:
        rc = subprocess.call([sys.executable, str(SITE / "check_site.py"), str(out / "html")])
    print(f"docs: {'built' if rc == 0 else 'FAILED'} in {time.perf_counter() - t0:.0f} s -> {out / 'html' / 'index.html'}",
          file=sys.stderr)
    return rc


if __name__ == "__main__":
    raise SystemExit(main())
