# clio-reach: every figure and table is regenerated from configs by make.
# `make run` (the main job) and `make test` install what they need into .venv.
#
# What depends on what:
#   sweeps   results/<name>/.done-<version>  <- its config and the package version: a sweep is
#            re-run only when one of them changed (resumed when the stored dataset has the same
#            config hash, started over when it holds another config's or version's results)
#   plans    results/plans/<exp>.json        <- configs/experiments.toml and the solver code
#   figures  results/figures/*               <- their sweep or plans and all the code: a code
#            change redraws, it never re-runs a sweep
# The venv is an order-only prerequisite of the results: creating or updating it re-runs nothing.

PY      ?= python3
VENV    := .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
JOBS    ?= 2
FIG     := results/figures
PLANS   := results/plans
VERSION := $(shell sed -n 's/^__version__ = "\(.*\)"/\1/p' clio_reach/__init__.py)
SRC     := $(wildcard clio_reach/*.py clio_reach/*/*.py)
# drawing and reporting code: a change here redraws figures but re-solves nothing
DRAW_SRC  := $(wildcard clio_reach/report/*.py) clio_reach/sweeps/grid_edges.py clio_reach/cli/plot.py \
             clio_reach/jump/plan_check.py
SOLVE_SRC := $(filter-out $(DRAW_SRC),$(SRC))
EXPERIMENTS := first exp1 exp2 exp3 exp4
# the paper's Fig. "targets": Table III's jumps around the pillar
TARGET_EXPERIMENTS := exp1 exp2 exp3 exp4

# nightly: thresholds of a regression (exit code 1), and how the sweep starts
NIGHTLY_REPORTS          ?= results/nightly
NIGHTLY_MAX_LOST         ?= 0
NIGHTLY_MAX_SLOWDOWN_PCT ?= 25
NIGHTLY_SWEEP            ?= daily
NIGHTLY_DATE             ?=

# a failed recipe leaves no half-written target behind
.DELETE_ON_ERROR:
# plans are kept even when only a figure asked for them
.PRECIOUS: $(PLANS)/%.json
.PHONY: run sweep test test-fast bench bench-study bench-fatrop figures nightly clean venv

venv: $(STAMP)
$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test,dask,fullbody]'
	@# the package's bytecode, as pip writes it for a regular install: with PYTHONDONTWRITEBYTECODE
	@# set (as in many containers) an editable install would compile every module at every start
	$(BIN)/python -m compileall -q clio_reach
	touch $@

# $(call sweep_cmd,CONFIG,OUT): the sweep, resumed or started over (see the top of this file);
# the recipe line is not echoed (it holds a python -c lookup), a short line says what runs
sweep_cmd = @echo "clio-reach sweep --config $(1) --jobs $(JOBS) --out $(2)"; \
  $(BIN)/clio-reach sweep --config $(1) --jobs $(JOBS) --out $(2) \
  $$($(BIN)/python -c "from clio_reach.report.nightly import sweep_flag; print(sweep_flag('$(1)', '$(2)'))")

# --- the main job: the default sweep and its map -------------------------------------------
run: $(FIG)/reachable-map-paper.png
	$(BIN)/clio-reach summary results/paper

results/paper/.done-$(VERSION): configs/paper.toml | $(STAMP)
	$(call sweep_cmd,configs/paper.toml,results/paper)
	rm -f results/paper/.done-*
	touch $@

results/friction-study/.done-$(VERSION): configs/friction-study.toml | $(STAMP)
	$(call sweep_cmd,configs/friction-study.toml,results/friction-study)
	rm -f results/friction-study/.done-*
	touch $@

sweep: results/paper/.done-$(VERSION)

$(FIG)/reachable-map-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot map results/paper --mu 0.7 -o $@

# --- figures of the paper's results section -------------------------------------------------
# one plan per [[experiments]] entry of configs/experiments.toml (solve --json, ~1.5 s each)
$(PLANS)/%.json: configs/experiments.toml $(SOLVE_SRC) | $(STAMP)
	@mkdir -p $(PLANS)
	$(BIN)/clio-reach solve --config configs/experiments.toml --json --experiment $* > $@.tmp
	mv $@.tmp $@

# the trajectory figure of one jump: 3-D path with pillar and friction wedge, Fr(t), and the
# error between the planned and the replayed path (the simplified-model validation)
$(FIG)/jump-%.png: $(PLANS)/%.json configs/experiments.toml $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot jump $< --config configs/experiments.toml -o $@

# the paper's validation figure: |planned - simulated| CoM path over time, simplified model and
# full body (MuJoCo), for the 12 m jump; fails when the full-body error exceeds the paper's 5 %
$(FIG)/validation.png: $(PLANS)/first.json configs/experiments.toml $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach validate --full-body $< --config configs/experiments.toml --figure $@

# the paper's targets figure: Table III's jumps around the pillar, with the friction wedges
$(FIG)/targets.png: $(TARGET_EXPERIMENTS:%=$(PLANS)/%.json) configs/experiments.toml $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot targets $(TARGET_EXPERIMENTS:%=$(PLANS)/%.json) \
	  --config configs/experiments.toml -o $@

# the friction study: share / area / median energy against mu (+ .csv and .md tables beside
# it), the maps of every mu as small multiples, and the region outlines on one map
$(FIG)/friction-study.png: results/friction-study/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot friction results/friction-study -o $@

$(FIG)/reachable-map-friction-study.png: results/friction-study/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot map results/friction-study -o $@

$(FIG)/reachable-outlines-friction-study.png: results/friction-study/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot map results/friction-study --overlay -o $@

# the friction threshold: per (X, Y) the smallest mu at which it is reachable (one map, all mu)
$(FIG)/mu-threshold-friction-study.png: results/friction-study/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot mu-threshold results/friction-study -o $@

# more views of the default sweep: the miss distance with iso-lines, Z slices, the side view
# (Y-Z) and the reachable volume in 3-D
$(FIG)/miss-map-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot miss results/paper --mu 0.7 -o $@

$(FIG)/slices-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot slices results/paper --mu 0.7 -o $@

$(FIG)/side-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot side results/paper --mu 0.7 -o $@

$(FIG)/volume-paper.png: results/paper/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot volume results/paper --mu 0.7 -o $@

# the rough rock wall (configs/rock-wall.toml): targets on the wall, seen facing it, on the
# relief (reachable coloured by winch energy, the others by their miss distance), and the wall in
# 3-D with the jump of median energy
results/rock-wall/.done-$(VERSION): configs/rock-wall.toml | $(STAMP)
	$(call sweep_cmd,configs/rock-wall.toml,results/rock-wall)
	rm -f results/rock-wall/.done-*
	touch $@

$(FIG)/wall-map-rock-wall.png: results/rock-wall/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall results/rock-wall --misses -o $@

$(FIG)/wall-3d-rock-wall.png: results/rock-wall/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall results/rock-wall --view 3d -o $@

# the same rock wall with the two-rope robot (configs/rock-wall-two-ropes.toml): the same maps
results/rock-wall-two-ropes/.done-$(VERSION): configs/rock-wall-two-ropes.toml | $(STAMP)
	$(call sweep_cmd,configs/rock-wall-two-ropes.toml,results/rock-wall-two-ropes)
	rm -f results/rock-wall-two-ropes/.done-*
	touch $@

$(FIG)/wall-map-rock-wall-two-ropes.png: results/rock-wall-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall results/rock-wall-two-ropes --misses -o $@

$(FIG)/wall-3d-rock-wall-two-ropes.png: results/rock-wall-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall results/rock-wall-two-ropes --view 3d -o $@

# the two-rope robot on the plane wall, targets on the wall (issue 11): the studies of
# configs/one-vs-two-ropes.toml (the first rope alone, both ropes) and configs/anchor-spacing.toml
# (the second anchor at Y = 2 ... 6 m), one dataset per value in results/<study>/<column>=<value>/
results/one-vs-two-ropes/.done-$(VERSION): configs/one-vs-two-ropes.toml | $(STAMP)
	$(call sweep_cmd,configs/one-vs-two-ropes.toml,results/one-vs-two-ropes)
	rm -f results/one-vs-two-ropes/.done-*
	touch $@

results/anchor-spacing/.done-$(VERSION): configs/anchor-spacing.toml | $(STAMP)
	$(call sweep_cmd,configs/anchor-spacing.toml,results/anchor-spacing)
	rm -f results/anchor-spacing/.done-*
	touch $@

# a study value's dataset folder: <column>_<value>, or <column>=<value> of a study stored before
study_value = $$(ls -d $(1)/$(2)_$(3) $(1)/$(2)=$(3) 2>/dev/null | head -1)

# the reachable wall area against the anchor spacing (+ .csv and .md beside it), the single rope
# (one-vs-two-ropes' first rope alone) as the dashed reference
$(FIG)/anchor-spacing.png: results/anchor-spacing/.done-$(VERSION) results/one-vs-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot study results/anchor-spacing --reference $(call study_value,results/one-vs-two-ropes,ropes,1) \
	  --reference-label "single rope" -o $@

# the front-view wall maps of one rope and of two (reachable by winch energy, the others by miss)
$(FIG)/wall-map-one-rope.png: results/one-vs-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall $(call study_value,results/one-vs-two-ropes,ropes,1) --misses -o $@

$(FIG)/wall-map-two-ropes.png: results/one-vs-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot wall $(call study_value,results/one-vs-two-ropes,ropes,2) --misses -o $@

# the jump graphs of issue 35 (docs/routes.md): the paper's single rope round the pillar
# (configs/routes-paper.toml) and the two-rope robot on the plane wall (configs/routes-two-ropes.toml),
# each resumed when interrupted and built afresh when its folder holds another config's edges;
# the wall area each reaches in <= 1 ... 4 jumps from a start patch (+ .csv and .md tables beside it)
graph_cmd = @echo "clio-reach graph --config $(1) --jobs $(JOBS) --out $(2)"; \
  if [ -n "$$($(BIN)/python -c "from clio_reach.report.nightly import graph_stale; print(graph_stale('$(1)', '$(2)'))")" ]; \
  then rm -rf $(2); fi; \
  $(BIN)/clio-reach graph --config $(1) --jobs $(JOBS) --out $(2) -q

results/routes-paper/.done-$(VERSION): configs/routes-paper.toml | $(STAMP)
	$(call graph_cmd,configs/routes-paper.toml,results/routes-paper)
	rm -f results/routes-paper/.done-*
	touch $@

results/routes-two-ropes/.done-$(VERSION): configs/routes-two-ropes.toml | $(STAMP)
	$(call graph_cmd,configs/routes-two-ropes.toml,results/routes-two-ropes)
	rm -f results/routes-two-ropes/.done-*
	touch $@

$(FIG)/reach-by-jumps.png: results/routes-paper/.done-$(VERSION) results/routes-two-ropes/.done-$(VERSION) $(SRC)
	@mkdir -p $(FIG)
	$(BIN)/clio-reach plot reach results/routes-paper results/routes-two-ropes --from -1 -9 --from 0 -12 \
	  --label "single rope (paper), pillar" --label "two ropes" --max-jumps 4 -o $@

FIGURES := $(FIG)/validation.png $(FIG)/targets.png $(EXPERIMENTS:%=$(FIG)/jump-%.png) \
           $(FIG)/reachable-map-paper.png $(FIG)/miss-map-paper.png $(FIG)/slices-paper.png \
           $(FIG)/side-paper.png $(FIG)/volume-paper.png $(FIG)/friction-study.png \
           $(FIG)/reachable-map-friction-study.png $(FIG)/reachable-outlines-friction-study.png \
           $(FIG)/mu-threshold-friction-study.png \
           $(FIG)/wall-map-rock-wall.png $(FIG)/wall-3d-rock-wall.png \
           $(FIG)/anchor-spacing.png $(FIG)/wall-map-one-rope.png $(FIG)/wall-map-two-ropes.png \
           $(FIG)/wall-map-rock-wall-two-ropes.png $(FIG)/wall-3d-rock-wall-two-ropes.png \
           $(FIG)/reach-by-jumps.png

figures: $(FIGURES)

# --- the nightly friction study ---------------------------------------------------------------
# Sweeps configs/friction-study.toml into results/friction-study (started over on the first run
# of a date, resumed by later runs of that date; NIGHTLY_SWEEP=resume never starts over), writes
# $(NIGHTLY_REPORTS)/YYYY-MM-DD/ and compares it with the previous report.  Exit code 1 when
# more than NIGHTLY_MAX_LOST targets became unreachable or the median solve time went up by more
# than NIGHTLY_MAX_SLOWDOWN_PCT % (judged over at least 30 targets solved in both); 2 on bad input.
nightly: | $(STAMP)
	$(BIN)/clio-reach nightly --config configs/friction-study.toml \
	  --out results/friction-study --reports $(NIGHTLY_REPORTS) --jobs $(JOBS) \
	  --sweep $(NIGHTLY_SWEEP) --max-lost $(NIGHTLY_MAX_LOST) \
	  --max-slowdown-pct $(NIGHTLY_MAX_SLOWDOWN_PCT) $(if $(NIGHTLY_DATE),--date $(NIGHTLY_DATE)) \
	  --stamp results/friction-study/.done-$(VERSION)

# --- checks -------------------------------------------------------------------------------
# --dist loadgroup: a test file runs in one worker, so a module's fixtures (its sweeps, its
# compiled NLPs) are made once, not once per worker, except the files whose tests share nothing
# costly, spread test by test; in the order of tests/conftest.py (longest first), not xdist's
TEST_DIST := --dist loadgroup --no-loadscope-reorder
test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto $(TEST_DIST)

# the hourly loop: the suite without its slow groups (the markers of tests/conftest.py; a
# minute and a half on 2 cores), still touching every module; `make test` runs them all
SLOW_MARKERS := sweep or faults or make or fullbody or fuzz or compiled or examples or slow
test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -n auto $(TEST_DIST) -m "not ($(SLOW_MARKERS))"

# BASELINE=DIR: a checkout of the baseline commit (git worktree add --detach DIR 3e9ce64) for
# the benchmarks that compare against one in the same run
bench: $(STAMP)
	$(BIN)/python benchmarks/bench_solver.py --solvers
	$(if $(BASELINE),$(BIN)/python benchmarks/bench_solver.py --against $(BASELINE) --against-mode fastest --against-only)
	$(BIN)/python benchmarks/bench_chain_steps.py
	$(BIN)/python benchmarks/bench_sweep.py --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_sweep.py --wall --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_sweep.py --ropes --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_sweep.py --compiled --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_sweep.py --fatrop --jobs $(JOBS) $(if $(BASELINE),--against $(BASELINE))
	$(BIN)/python benchmarks/bench_fullbody.py
	$(BIN)/python benchmarks/bench_results.py
	$(BIN)/python benchmarks/bench_replay.py --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_refine.py --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_refine.py --wall --jobs $(JOBS)
	$(BIN)/python benchmarks/bench_cli.py $(if $(BASELINE),--against $(BASELINE))
	$(BIN)/python benchmarks/bench_hessian.py

# issue 16: one jump by fatrop and IPOPT on the stage-wise NLP of bench_fatrop.py against the
# production's IPOPT (~30 s; the production's own fatrop: bench_sweep.py --fatrop, in make bench)
bench-fatrop: $(STAMP)
	$(BIN)/python benchmarks/bench_fatrop.py

# the friction study (8 mu) with JOBS workers: ~8 minutes on 2 cores
bench-study: $(STAMP)
	$(BIN)/python benchmarks/bench_sweep.py --study --jobs $(JOBS)

# the nightly reports are the history the next report compares with: not removed here
clean:
	rm -rf results/paper results/friction-study results/rock-wall results/one-vs-two-ropes results/anchor-spacing \
	  results/rock-wall-two-ropes results/figures results/plans .pytest_cache
