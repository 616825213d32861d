# sphbench: every target sets up its own virtualenv (.venv) with the pinned dependencies.
PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
BENCH_N       ?= 1000 5000 10000 25000 50000 75000
BENCH_DRIVERS ?= numba-serial numba-parallel
BENCH_OUT     ?= results/bench

.PHONY: venv test bench clean

venv: $(STAMP)

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	rm -f $(VENV)/.installed-*
	touch $@

test: $(STAMP)
	$(BIN)/python -m pytest -q

# The thesis protocol (500 steps, first 50 dropped) for each available driver and N;
# one JSON result per run under $(BENCH_OUT)/.
bench: $(STAMP)
	mkdir -p $(BENCH_OUT)
	for d in $(BENCH_DRIVERS); do for n in $(BENCH_N); do \
	  echo "== $$d n=$$n"; \
	  $(BIN)/sphbench bench --driver $$d --n $$n --json --samples > $(BENCH_OUT)/$$d-$$n.json.tmp \
	    && mv $(BENCH_OUT)/$$d-$$n.json.tmp $(BENCH_OUT)/$$d-$$n.json \
	    || { rm -f $(BENCH_OUT)/$$d-$$n.json.tmp; echo "   failed or diverged"; }; \
	done; done

clean:
	rm -rf $(VENV) .pytest_cache build *.egg-info
