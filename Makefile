# Two commands on a fresh machine:  make fly  (the paper's Section V flown by the process pair)
#                                   make test (lint, format and import checks, the whole test suite)
# Both create .venv and install the project on first use.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-stamp
RUNS   := runs

.PHONY: fly sim test lint bench claims clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[dev]'
	touch $(STAMP)

fly: $(STAMP)
	$(BIN)/hytrack fly --scenario paper --duration 20 --run-dir $(RUNS)/paper
	$(BIN)/hytrack review $(RUNS)/paper/run.mcap --plot $(RUNS)/paper/plots > /dev/null
	@echo "plots: $(RUNS)/paper/plots/"

sim: $(STAMP)
	$(BIN)/hytrack sim --scenario paper --duration 20 --log $(RUNS)/paper-sim.mcap

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .
	$(BIN)/lint-imports --no-logo

test: lint
	$(BIN)/python -m pytest

# The README's claims table: 12,000 flights (some minutes on two cores).
claims: $(STAMP)
	$(BIN)/hytrack sweep --controllers hybrid,continuous,discontinuous,geometric --trials 1000 \
		--duration 20 --noise-levels 0,0.001,0.01 --seed 1 --out $(RUNS)/claims
	@echo "table: $(RUNS)/claims/claims.md, report: $(RUNS)/claims/report.html"

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_tracker.py
	$(BIN)/python benchmarks/bench_pair.py

clean:
	rm -rf $(VENV) $(RUNS) .pytest_cache .ruff_cache .import_linter_cache
