# The two set-up commands of the README work on a fresh machine: each creates .venv if missing
# and installs exactly the versions pinned in requirements.lock (the set CI tests).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
LOCK := requirements.lock
# `make lock` resolves against PyPI as it was on this date, so it reproduces the lock file
# until someone moves the date on purpose (then CI tests the new set).
LOCK_DATE ?= 2026-12-17T00:00:00Z
UV_VERSION := 0.13.15

.PHONY: demo test bench docs install lock clean

$(STAMP): pyproject.toml $(LOCK)
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -r $(LOCK)
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

install: $(STAMP)

demo: $(STAMP)
	$(BIN)/workbench synthesize-and-verify -o out/demo

test: $(STAMP)
	$(BIN)/python -m pytest

bench: $(STAMP)
	$(BIN)/python -m benchmarks.run

# The documentation site (Sphinx + myst-nb + numpydoc) -> build/docs/html/index.html; the notebooks
# run in quick mode. Any warning fails (a notebook error, a broken cross-reference).
docs: $(STAMP)
	WORKBENCH_QUICK=1 MPLBACKEND=Agg $(BIN)/python docs/site/build.py

lock:
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet uv==$(UV_VERSION)
	$(BIN)/uv pip compile pyproject.toml --quiet --extra dev --extra docs \
		--python-version 3.11 --exclude-newer $(LOCK_DATE) --output-file $(LOCK)

clean:
	rm -rf $(VENV) build *.egg-info
