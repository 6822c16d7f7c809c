# The two set-up commands of the README (`make demo`, `make test`) work on a fresh machine: each
# creates .venv if missing and installs exactly the versions pinned in the lock files, only what
# it needs:
#   requirements.lock       the runtime ([project] dependencies): make demo, the workbench itself
#   requirements-dev.lock   runtime + the test tools ([dev] extra): make test, make test-all
#   requirements-docs.lock  runtime + dev + the site tools ([docs] extra): make docs, the set CI tests
# The three agree on every shared pin (.ci/check_lock.py checks it).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
PIP := $(BIN)/python -m pip install --disable-pip-version-check
STAMP := $(VENV)/.installed
DEV_STAMP := $(VENV)/.installed-dev
DOCS_STAMP := $(VENV)/.installed-docs
# `make lock` resolves against PyPI as it was on this date; uv keeps the versions already in the
# lock files (its preferences), so the files stay as they are until a pin is moved on purpose
# (delete requirements-docs.lock, or move the date, to re-resolve: then CI tests the new set).
LOCK_DATE ?= 2026-12-17T00:00:00Z
UV_VERSION := 0.13.15
UV_COMPILE = $(BIN)/uv pip compile pyproject.toml --quiet --python-version 3.11 \
	--exclude-newer $(LOCK_DATE) --annotation-style line

.PHONY: demo test test-all bench hostile-report docs install install-dev install-docs lock clean kernels

$(STAMP): pyproject.toml requirements.lock
	@test -x $(BIN)/python || { echo "== creating the virtual environment $(VENV) ($(PY) -m venv)"; \
		$(PY) -m venv $(VENV); }
	@echo "== installing the runtime dependencies ($$(grep -c '==' requirements.lock) pinned in requirements.lock) into $(VENV)"
	$(PIP) -r requirements.lock
	@echo "== installing workbench itself into $(VENV) (editable, dependencies above)"
	$(PIP) --no-deps -e .
	@echo "== compiling the simulator's kernels once, ahead of time (a few minutes; if it fails the simulator uses numba's JIT)"
	-$(BIN)/python -m workbench.verify.simulation.aot_build --if-missing
	touch $@

$(DEV_STAMP): $(STAMP) requirements-dev.lock
	@echo "== installing the test tools for make test (pytest, hypothesis, nbclient, ipykernel; requirements-dev.lock)"
	$(PIP) -r requirements-dev.lock
	touch $@

$(DOCS_STAMP): $(DEV_STAMP) requirements-docs.lock
	@echo "== installing the documentation tools for make docs (sphinx, myst-nb, numpydoc; requirements-docs.lock)"
	$(PIP) -r requirements-docs.lock
	touch $@

install: $(STAMP)
install-dev: $(DEV_STAMP)
install-docs: $(DOCS_STAMP)

demo: $(STAMP)
	@-$(BIN)/python -m workbench.verify.simulation.aot_build --if-missing --quiet
	$(BIN)/workbench synthesize-and-verify -o out/demo

# The simulator's kernels compiled ahead of time (workbench/verify/simulation/aot_build.py): built
# by the install, again by `make demo` after a change of the kernel sources; `make kernels` forces it.
kernels: $(STAMP)
	$(BIN)/python -m workbench.verify.simulation.aot_build

# The quick tier: what CI runs (tests/conftest.py: coarse searches, the full-tier tests skipped),
# one pytest-xdist worker per core, each test file kept on one worker (its module fixtures built once).
test: $(DEV_STAMP)
	$(BIN)/python -m pytest -n auto --dist loadfile

# Everything, with full-size searches (the one-truth walk of tests/end_to_end/test_verdicts.py
# alone is several CPU-minutes).
test-all: $(DEV_STAMP)
	$(BIN)/python -m pytest --all -n auto --dist loadfile

# Times whole commands in fresh processes and writes benchmarks/RESULTS.md.
bench: $(DEV_STAMP)
	$(BIN)/python -m benchmarks.run

# The hostile cases of the reliability suite: the classes of fault tried and their counts
# (collected, not run).
hostile-report: $(DEV_STAMP)
	$(BIN)/python -m tests.reliability.hostile_report

# The documentation site (Sphinx + myst-nb + numpydoc) -> build/docs/html/index.html; the notebooks
# run in quick mode. Any warning fails (a notebook error, a broken cross-reference).
docs: $(DOCS_STAMP)
	WORKBENCH_QUICK=1 MPLBACKEND=Agg $(BIN)/python docs/site/build.py

lock:
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(PIP) uv==$(UV_VERSION)
	$(UV_COMPILE) --extra dev --extra docs --output-file requirements-docs.lock
	$(UV_COMPILE) --constraint requirements-docs.lock --output-file requirements.lock
	$(UV_COMPILE) --extra dev --constraint requirements-docs.lock --output-file requirements-dev.lock
	$(BIN)/python .ci/check_lock.py --consistency-only

clean:
	rm -rf $(VENV) build *.egg-info
