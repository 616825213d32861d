# sphbench: every target sets up its own virtualenv (.venv) with the pinned dependencies.
#
# What comes from the command line or the environment is data, never code: the values a
# user sets (MACHINE, PYTHON, SWEEP_ARGS, PORT, A, B, FACTOR, BENCH) reach the shell as typed
# ($(value ...): no make expansion) and single-quoted ($(call arg,...)), SWEEP_ARGS then
# split at blanks with globbing off, and the Makefile's own variables cannot be set from
# outside (override), so `make bench MACHINE='a;touch X'` runs nothing but the name check,
# which refuses it.
PYTHON ?= python3
.DEFAULT_GOAL := help
# a value as one single-quoted shell word ('\'' closes, escapes and reopens the quote)
quote = '$(subst ','\'',$(1))'
# a variable as one shell word: as typed where it came from the command line or the
# environment, its expansion where it is this Makefile's default (BENCH's $$)
arg = $(call quote,$(if $(filter file default,$(origin $(1))),$($(1)),$(value $(1))))
override VENV   := .venv
override BIN    := $(VENV)/bin
override STAMP  := $(VENV)/.installed-$(shell cat pyproject.toml | cksum | cut -d' ' -f1)
ifeq ($(origin MACHINE),undefined)
MACHINE := $(shell hostname)
endif
override ASV     := $(BIN)/asv
# the quick protocol: small N, few steps (recorded as such in every result)
override QUICK   := SPHBENCH_STEPS=60 SPHBENCH_WARMUP=10 SPHBENCH_N=1000,5000
# the machine name is checked by `make bench-machine` (benchmarks.common.machine_name)
# before asv sees it; every target that runs asv depends on bench-machine
override ASVRUN  = SPHBENCH_MACHINE=$(call arg,MACHINE) SPHBENCH_RESULTS_DIR=$(call quote,$(CURDIR)/.asv/results) \
           $(ASV) run --machine $(call arg,MACHINE) --record-samples --show-stderr

override RESULTS := .asv/results

override SWEEPS  := results/sweeps

.PHONY: help lint test-fast venv test bench bench-quick bench-spheric bench-machine bench-peers peers-study report sweep sweep-quick sweep-large rung-costs clean

help: ## this list
	@grep -E '^[a-z][a-z-]*:.*## ' $(MAKEFILE_LIST) | sed -E 's/^([a-z-]+):.*## (.*)/\1\t\2/' | \
	  awk -F'\t' '{printf "  make %-14s %s\n", $$1, $$2}'

venv: $(STAMP) ## the virtualenv .venv with the pinned dependencies

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(call arg,PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e ".[test,bench]"
	rm -f $(VENV)/.installed-*
	touch $@

# pytest-xdist: one worker per core (--dist loadgroup keeps the groups that
# tests/conftest.py names in one worker each: the Taichi tests, the quick study's users)
test: lint ## lint, then every test (one worker per core)
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

# the tests not marked slow (the compile matrix of every option in every driver, the
# quick study and the long runs are): the lane to run while editing
test-fast: lint ## lint, then the tests not marked slow
	$(BIN)/python -m pytest -q -n auto --dist loadgroup -m "not slow"

lint: $(STAMP) ## ruff: the checks and the formatting (ruff format . fixes the latter)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

# Register this machine with asv, plus what asv does not record (GPU, its driver,
# Taichi arch, Numba threading layer) as machine extras. A MACHINE name whose stored
# record (.asv/results/$(MACHINE)/machine.json, ~/.asv-machine.json) is other hardware
# is refused (exit 2, nothing written), with a free MACHINE=<name>-<cpu> to use instead.
bench-machine: $(STAMP) ## register this machine with asv (refuses a name bound to other hardware)
	$(BIN)/python -m benchmarks.common $(call arg,MACHINE)

# The full thesis protocol (500 steps, first 50 dropped, N = 1k ... 75k, every driver
# that runs here) on the current commit, per-step samples recorded.
bench: bench-machine ## the full thesis protocol on the current commit (asv)
	$(ASVRUN) HEAD^!

# The same, shortened, for smoke runs.
bench-quick: bench-machine ## the protocol shortened, for smoke runs
	$(QUICK) $(ASVRUN) HEAD^!

# SPHERIC Test 2 alone (asv SphericTest2: every driver at dx = 0.04 and 0.02 m, 200 steps
# of the collapse, 20 dropped), the rest of the protocol left as it is.
bench-spheric: bench-machine ## SPHERIC Test 2 in the protocol alone (every driver, dx 0.04 and 0.02)
	$(ASVRUN) HEAD^! --bench 'SphericTest2'

# Peers on the same scene and machine: the extra "peers" (SPlisHSPlasH, PySPH: PySPH builds
# from source, minutes on a first install) installed into
# .venv, then the Peers benchmark (benchmarks/bench_peers.py) in that environment for
# the current commit; SPHBENCH_PEERS_N picks the particle counts. The environment,
# existing-venv (analysis/asv_env.py), names the results by the checkout-relative path
# (<hash>-existing-py.venv_bin_python.json), the same wherever the checkout lies.
bench-peers: bench-machine ## the Peers benchmark (SPlisHSPlasH, the extra 'peers')
	@echo "bench-peers: installing the extra 'peers' (a first install builds PySPH from source: minutes)"
	$(BIN)/python -m pip install --quiet -e ".[peers]" || \
	  echo "bench-peers: the extra 'peers' did not install here: the peers are skipped with the reason"
	SPHBENCH_COMMIT=$$(git rev-parse HEAD) $(ASVRUN) --environment existing-venv:$(BIN)/python \
	  --set-commit-hash $$(git rev-parse HEAD) --bench 'bench_peers'

# The peers on the validation scenes, judged by the sweeps' metrics (results/peers); the
# extra's first install builds PySPH from source (about 3 minutes on 2 cores)
peers-study: $(STAMP) ## the peers on the validation scenes (results/peers)
	@echo "peers-study: installing the extra 'peers' (a first install builds PySPH from source: minutes)"
	$(BIN)/python -m pip install --quiet -e ".[peers]" || \
	  echo "peers-study: the extra 'peers' did not install here: the peers are skipped with the reason"
	$(BIN)/python -m sph_core.peers.study --out results/peers

# The accuracy and stability study: resumable sweeps, one record per case in $(SWEEPS)
# (a rerun skips finished cases; delete a record to run it again). The cases run on a
# local Dask cluster sized to this machine; SWEEP_ARGS="--scheduler tcp://HOST:8786"
# runs them on an existing Dask cluster, SWEEP_ARGS=--serial in one process.
# SWEEP_ARGS is split at blanks, never parsed as shell (no quotes, no globbing, no ;)
SWEEP_ARGS ?=
override SWEEP_SPLIT = set -f; SWEEP_ARGS=$(call arg,SWEEP_ARGS);
override SWEEPS_LARGE := results/sweeps-large

sweep: $(STAMP) ## the accuracy and stability study (results/sweeps, resumable, Dask)
	$(SWEEP_SPLIT) $(BIN)/python -m sph_core.study.sweep stability stiffness accuracy ladder --out $(SWEEPS) $$SWEEP_ARGS

sweep-quick: $(STAMP) ## the study's quick variant
	$(SWEEP_SPLIT) $(BIN)/python -m sph_core.study.sweep stability stiffness accuracy ladder --quick --out $(SWEEPS)-quick $$SWEEP_ARGS

# The cheapest model candidates at the dam break's finest resolutions and the largest
# still tanks (sph_core.study.sweep.LARGE_CANDIDATES, LARGE_SIZES): meant for a cluster.
sweep-large: $(STAMP) ## the study's largest cases, for a cluster
	$(SWEEP_SPLIT) $(BIN)/python -m sph_core.study.sweep large --out $(SWEEPS_LARGE) $$SWEEP_ARGS

# The price of each model rung: ms per step at 75,000 particles (numba-parallel, linear
# hash, f32), every option alone on the thesis model, in one run; the report reads it.
rung-costs: $(STAMP) ## ms per step of every model rung at 75,000 particles
	$(BIN)/python -m sph_core.bench.rungs --n 75000 --out results/rung_costs.json

# The main job: asv results -> reports/ (README.md, PNG, CSV). From stored results only;
# with no results at all it first runs the quick benchmark, and says so.
report: $(STAMP) ## stored results -> reports/ (markdown, PNG, CSV)
	@if ! ls $(RESULTS)/*/*.json 2>/dev/null | grep -qv '/machine.json$$'; then \
	  echo "make report: no benchmark results in $(RESULTS): running 'make bench-quick' first"; \
	  $(MAKE) bench-quick; \
	fi
	$(BIN)/python -m analysis.report --results $(RESULTS) --sweeps $(SWEEPS) --peers results/peers --out reports

# asv's dashboard of the committed results in .asv/html, its JavaScript and CSS served from
# the folder itself (the pinned npm files vendored in analysis/data/asv-www), so it renders
# with no network; make preview serves it on 127.0.0.1 (docs/protocol.md, the dashboard).
.PHONY: publish preview compare continuous
PORT ?= 0
publish: $(STAMP) ## asv's HTML dashboard of .asv/results in .asv/html, self-contained (no CDN)
	$(BIN)/python -m analysis.dashboard publish --html-dir .asv/html

preview: publish ## serve .asv/html on 127.0.0.1 (PORT=0: a free one) and print its address
	$(BIN)/python -m analysis.dashboard serve --html-dir .asv/html --port $(call arg,PORT)

# Regression checks (docs/protocol.md, compare and continuous). BENCH: the benchmarks
# compared, by default the time per step of every benchmark that times one; FACTOR: the
# ratio beyond which asv calls a change (rounds of the same code differ by up to ~11 % here).
BENCH  ?= \.(track_step_time|track_step_ms|track_floor_ms|track_ms_per_step)$$
FACTOR ?= 1.2
override CONTINUOUS := .asv/continuous

# asv compare of two revisions' committed results, on the one machine that has results of
# both (this host where several have; MACHINE=<name> chooses)
compare: $(STAMP) ## asv compare A=<rev> B=<rev> of the committed results (FACTOR, BENCH, MACHINE)
	$(BIN)/python -m analysis.regress compare $(call arg,A) $(call arg,B) --factor $(call arg,FACTOR) --bench $(call arg,BENCH) \
	  $(if $(filter command line environment,$(origin MACHINE)),--machine $(call arg,MACHINE))

# asv continuous: main and HEAD benchmarked side by side on the quick protocol, results in
# $(CONTINUOUS) (ignored, never mixed into the committed ones); exit 1 where a benchmark
# got slower beyond FACTOR
continuous: bench-machine ## asv continuous main HEAD, quick protocol (exit 1 on a regression beyond FACTOR)
	$(BIN)/python -m analysis.regress continuous-config $(CONTINUOUS) > /dev/null
	$(QUICK) SPHBENCH_MACHINE=$(call arg,MACHINE) SPHBENCH_RESULTS_DIR=$(call quote,$(CURDIR)/$(CONTINUOUS)) \
	  $(ASV) continuous --config $(CONTINUOUS)/asv.conf.json --machine $(call arg,MACHINE) --factor $(call arg,FACTOR) \
	  --bench $(call arg,BENCH) --split --record-samples --show-stderr main HEAD

clean: ## remove the virtualenv and build leftovers
	rm -rf $(VENV) .pytest_cache build *.egg-info .asv/env .asv/html
