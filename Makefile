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

# the install runs setup.py's build hook, which compiles the kernels ahead of time into src/uav_secrecy (uav_secrecy.aot)
$(STAMP): pyproject.toml setup.py
	@echo "make: [1/3] creating the virtual environment $(VENV) (once)"
	$(PYTHON) -m venv $(VENV)
	@echo "make: [2/3] installing uav-secrecy and its dependencies into $(VENV) (a few minutes the first time)"
	$(BIN)/python -m pip install --quiet -e ".[test]"
	touch $(STAMP)

# The same build as the hook's when a kernel source changes (nothing to do right after the install): CLI solves and
# certificates then start without numba; without a C compiler it is skipped with a warning and numba's JIT is used,
# with the same results
$(AOT): $(STAMP) $(KERNELS)
	@echo "make: [3/3] compiling the solver's kernels ahead of time (a minute or two; again only when they change)"
	-$(BIN)/python -m uav_secrecy.aot
	touch $(AOT)

## Main job: reproduce every figure of the paper (figures, CSV data, checked report) into ./reproduction
demo: $(AOT)
	@echo "make: reproducing every figure of the paper into reproduction/ (progress on stderr)"
	MPLBACKEND=Agg $(BIN)/uav-secrecy reproduce --out reproduction

## Whole test suite
test: $(AOT)
	MPLBACKEND=Agg $(BIN)/python -m pytest -q

bench: $(AOT)
	$(BIN)/python benchmarks/bench_static.py

clean:
	rm -rf $(VENV) .pytest_cache .hypothesis src/uav_secrecy/_aot_kernels_*
