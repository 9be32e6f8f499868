# Set-up is automatic: every target bootstraps .venv from pyproject.toml on first use.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
AOT    := $(VENV)/.aot
# the kernels compiled ahead of time (uav_secrecy.aot): rebuilt when their sources change
KERNELS := $(addprefix src/uav_secrecy/,aot.py power_kernels.py gains.py gains_jit.py trajectory/fast_kernels.py \
                                   trajectory/fast_ipm.py trajectory/fast_layout.py bounds/kernels.py bounds/rewards.py) \
           $(wildcard src/uav_secrecy/channels/*.py)

.PHONY: demo test test-all bench clean

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# Ahead-of-time compiled kernels: CLI solves and certificates start without numba (about 25 s to build; without a C compiler
# the build is skipped with a warning and numba's JIT is used, with the same results)
$(AOT): $(STAMP) $(KERNELS)
	-$(BIN)/python -m uav_secrecy.aot
	touch $(AOT)

## Main job: reproduce every figure of the paper (figures, CSV data, checked report) into ./reproduction
demo: $(AOT)
	MPLBACKEND=Agg $(BIN)/uav-secrecy reproduce --out reproduction

## Whole test suite
test: $(AOT)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

bench: $(AOT)
	$(BIN)/python benchmarks/bench_static.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis src/uav_secrecy/_aot_kernels_*
