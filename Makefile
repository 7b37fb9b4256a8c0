# The commands of the README: `make main` runs the main job, `make test` the tests, `make docs` the site.
# Each creates a local virtual environment (.venv) on first use, with the exact tested stack (constraints.txt).
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed

.PHONY: main test bench docs lint fixtures

$(STAMP): pyproject.toml constraints.txt
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -c constraints.txt -e ".[test]"
	touch $(STAMP)

# The main job: DQN at the RL Zoo's strength (experiment=cartpole_dqn) with and without lb-DR, 2 seeds each,
# two runs at a time with one thread each, then the learning-curve plot and the tables with interval estimates
# (outputs/main/learning_curves.png, outputs/main/summary.md).
MAIN_SWEEP ?= outputs/main
main: $(STAMP)
	$(PY) sota-implementations/train.py -m hydra/launcher=local hydra.launcher.n_jobs=2 num_threads=1 \
		experiment=cartpole_dqn method=none,lb_dr seed=0,1 hydra.sweep.dir=$(MAIN_SWEEP)
	$(PY) -m torchrl_lb.report $(MAIN_SWEEP) --threshold 475  # env.reward_threshold of cartpole

# The tests, spread over the machine's cores (pytest-xdist); `make test TEST_WORKERS=0` runs them in one process.
TEST_WORKERS ?= auto
test: $(STAMP)
	$(PY) -m pytest -n $(TEST_WORKERS)

# Re-records the same-logs fixtures (tests/data/fixed_seed_logs.json, composed_configs.json) after a change that
# alters a fixed-seed run or a bundle on purpose; review their diff with the change.
fixtures: $(STAMP)
	$(PY) benchmarks/record_runs.py

# The linter and the formatter's check (ruff, configured in pyproject.toml); `ruff format .` formats.
lint: $(STAMP)
	$(PY) -m ruff check .
	$(PY) -m ruff format --check .

# The documentation site (mkdocs.yml), strictly: a broken link or a missing reference fails (not with --quiet,
# which hides the warnings that strict mode counts).
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(PY) -m mkdocs build --strict

bench: $(STAMP)
	$(PY) benchmarks/bench_estimator.py
	$(PY) benchmarks/bench_write_path.py
	$(PY) benchmarks/bench_trainer.py
	$(PY) benchmarks/bench_related.py
