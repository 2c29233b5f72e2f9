# clio-reach: every figure and table is regenerated from configs by make.
# `make run` (the main job) and `make test` install what they need into .venv.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
JOBS    ?= 2
FIG     := results/figures
VERSION := $(shell sed -n 's/^__version__ = "\(.*\)"/\1/p' clio_reach/__init__.py)
SRC     := $(wildcard clio_reach/*.py clio_reach/fullbody/*.py)

.PHONY: run sweep test bench figures nightly clean venv

venv: $(STAMP)
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dask,fullbody]'
	touch $@

# --- the main job: the default sweep and its map -------------------------------------------
run: $(FIG)/reachable-map-paper.png

# a sweep is re-run only when its config or the package version changed (then --resume
# skips every stored target of the same config hash)
results/paper/.done-$(VERSION): configs/paper.toml $(STAMP)
	$(BIN)/clio-reach sweep --config configs/paper.toml --jobs $(JOBS) --out results/paper
	touch $@

results/friction-study/.done-$(VERSION): configs/friction-study.toml $(STAMP)
	$(BIN)/clio-reach sweep --config configs/friction-study.toml --jobs $(JOBS) --out results/friction-study
	touch $@

$(FIG)/reachable-map-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot map results/paper --mu 0.7 -o $@
	$(BIN)/clio-reach summary results/paper

# --- figures of the paper's results section -------------------------------------------------
results/plans/%.json: configs/experiments.toml $(STAMP) $(SRC)
	@mkdir -p results/plans
	$(BIN)/clio-reach solve --config configs/experiments.toml --json \
	  $$($(BIN)/python -c "from clio_reach.config import load_config; e={x.name: x for x in load_config('configs/experiments.toml').experiments}['$*']; print('--from', *e.p0_m, '--target', *e.target_m)") > $@

$(FIG)/jump-%.png: results/plans/%.json
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot jump $< --config configs/experiments.toml -o $@

$(FIG)/friction-study.png: results/friction-study/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot friction results/friction-study -o $@
	$(BIN)/clio-reach plot map results/friction-study -o $(FIG)/reachable-map-friction-study.png

figures: $(FIG)/reachable-map-paper.png $(FIG)/jump-first.png $(FIG)/jump-exp1.png \
         $(FIG)/jump-exp2.png $(FIG)/jump-exp3.png $(FIG)/jump-exp4.png $(FIG)/friction-study.png

sweep: results/paper/.done-$(VERSION)

# --- checks -------------------------------------------------------------------------------
test: $(STAMP)
	$(BIN)/python -m pytest -q

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_solver.py
	$(BIN)/python benchmarks/bench_sweep.py --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_fullbody.py

clean:
	rm -rf results/paper results/friction-study results/figures results/plans .pytest_cache
