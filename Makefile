# sphbench: every target sets up its own virtualenv (.venv) with the pinned dependencies.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
MACHINE ?= $(shell hostname)
ASV     := $(BIN)/asv
# the quick protocol: small N, few steps (recorded as such in every result)
QUICK   := SPHBENCH_STEPS=60 SPHBENCH_WARMUP=10 SPHBENCH_N=1000,5000
ASVRUN  := SPHBENCH_MACHINE=$(MACHINE) SPHBENCH_RESULTS_DIR=$(CURDIR)/.asv/results \
           $(ASV) run --machine $(MACHINE) --record-samples --show-stderr

RESULTS := .asv/results

SWEEPS  := results/sweeps

.PHONY: venv test bench bench-quick bench-machine report sweep sweep-quick clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	rm -f $(VENV)/.installed-*
	touch $@

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

# Register this machine with asv, plus what asv does not record (GPU, its driver,
# Taichi arch, Numba threading layer) as machine extras.
bench-machine: $(STAMP)
	$(BIN)/python -m sph_core.asvsupport $(MACHINE)

# The full thesis protocol (500 steps, first 50 dropped, N = 1k ... 75k, every driver
# that runs here) on the current commit, per-step samples recorded.
bench: bench-machine
	$(ASVRUN) HEAD^!

# The same, shortened, for smoke runs.
bench-quick: bench-machine
	$(QUICK) $(ASVRUN) HEAD^!

# The accuracy and stability study: resumable sweeps, one record per case in $(SWEEPS)
# (a rerun skips finished cases; delete a record to run it again).
sweep: $(STAMP)
	$(BIN)/python -m sph_core.sweep stability --out $(SWEEPS)
	$(BIN)/python -m sph_core.sweep stiffness --out $(SWEEPS)
	$(BIN)/python -m sph_core.sweep accuracy --out $(SWEEPS)

sweep-quick: $(STAMP)
	$(BIN)/python -m sph_core.sweep stability --quick --out $(SWEEPS)-quick
	$(BIN)/python -m sph_core.sweep stiffness --quick --out $(SWEEPS)-quick
	$(BIN)/python -m sph_core.sweep accuracy --quick --out $(SWEEPS)-quick

# The main job: asv results -> reports/ (README.md, PNG, CSV). From stored results only;
# with no results at all it first runs the quick benchmark, and says so.
report: $(STAMP)
	@if ! ls $(RESULTS)/*/*.json 2>/dev/null | grep -qv '/machine.json$$'; then \
	  echo "make report: no benchmark results in $(RESULTS): running 'make bench-quick' first"; \
	  $(MAKE) bench-quick; \
	fi
	$(BIN)/python -m analysis.report --results $(RESULTS) --sweeps $(SWEEPS) --out reports

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info .asv/env .asv/html
