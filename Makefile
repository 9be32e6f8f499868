# Set-up is automatic: every target bootstraps .venv from pyproject.toml on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed

.PHONY: demo test test-all bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

## Main job: reproduce every figure of the paper (figures, CSV data, checked report) into ./reproduction
demo: $(STAMP)
	MPLBACKEND=Agg $(BIN)/uav-secrecy reproduce --out reproduction

## Whole test suite
test: $(STAMP)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_static.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis
