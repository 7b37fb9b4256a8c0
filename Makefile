# The two commands of the README: `make main` runs the main job, `make test` runs the tests.
# Each creates a local virtual environment (.venv) with the pinned stack on first use.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: main test bench

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -e ".[test]"
	touch $(STAMP)

main: $(STAMP)
	$(PY) -m torchrl_lb.tabular

test: $(STAMP)
	$(PY) -m pytest

bench: $(STAMP)
	$(PY) benchmarks/bench_estimator.py
	$(PY) benchmarks/bench_write_path.py
