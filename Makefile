# The two commands of the README: `make quick` (set up + run the quick benchmark suite into runs/quick,
# report in runs/quick/report; runs/ is git-ignored, so a clone stays clean) and `make test` (set up +
# run the test suite). Both work on a fresh Debian 12 machine. `make reference-report` regenerates the
# committed reports/quick/ from runs/quick, on purpose only.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
PIP := $(VENV)/bin/pip
STAMP := $(VENV)/.rsd-installed

.PHONY: setup quick reference-report test lint bench clean

$(STAMP): pyproject.toml
	@bash .ci/system-deps
	$(PYTHON) -m venv $(VENV)
	$(PIP) install -q --upgrade pip
	# CPU build of torch first: it lies on this machine's disk; a plain `torch` would pull CUDA.
	$(PIP) install -q torch==2.13.0
	$(PIP) install -q -e '.[dev,ray,hf]'
	@touch $(STAMP)

setup: $(STAMP)

quick: setup
	$(VENV)/bin/rsd bench run quick --out runs/quick

reference-report: quick
	$(VENV)/bin/rsd report runs/quick --out reports/quick

test: setup
	$(VENV)/bin/python -m pytest -q -n 2

lint: setup
	$(VENV)/bin/ruff check rsd tests bench
	$(VENV)/bin/ruff format --check rsd tests bench
	$(VENV)/bin/mypy

clean:
	rm -rf $(VENV) .pytest_cache .mypy_cache .ruff_cache
