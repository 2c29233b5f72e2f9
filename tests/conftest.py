"""Shared fixtures: the paper's facts (tests/data/paper-facts.toml) and small configs; the
markers of the slow groups (:data:`MARKERS`), assigned here so that no test file has to carry
them (``make test-fast`` deselects them; ``pytest --markers`` lists them)."""

from __future__ import annotations

import inspect
import os
import re
import signal
import tomllib
from contextlib import contextmanager
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# the paper's facts, shipped with the tests (a copy of ../shared/reference/paper-facts.toml,
# whose header names the source), so that no test skips on a clone outside this workspace
FACTS_PATH = ROOT / "tests" / "data" / "paper-facts.toml"

os.environ.setdefault("MPLBACKEND", "Agg")

# The slow groups (registered in pyproject.toml's [tool.pytest.ini_options] markers), by test
# file; "sweep" also goes to every test (or a fixture it uses) that runs a whole sweep.
MARKERS = {
    "faults": {"test_faults.py", "test_hard_limit.py", "test_dask.py", "test_hostile.py", "test_hostile_workers.py"},
    "make": {"test_makefile.py"},
    "fullbody": {"test_fullbody.py", "test_patch_validate.py"},
    "fuzz": {"test_fuzz.py"},
    "compiled": {"test_compiled.py"},
    "examples": {"test_examples.py"},
    "sweep": {"test_sweep.py", "test_grow.py", "test_refine.py", "test_nightly.py", "test_store_ropes.py",
              "test_support_matrix.py"},
}
# fixtures that run a whole sweep in a way SWEEP_CALL does not see (the README's example, run
# in a subprocess)
SWEEP_FIXTURES = {"small_results", "tiny_graph"}  # tiny_graph: tests/test_graph.py's jump graph
# a call that runs a whole sweep (the engine, the API, a study, grow, refine, or the CLI's sweep)
SWEEP_CALL = re.compile(r"\b(run_sweep|run_study|grow_sweep|run_refine|build_graph|tiny_two_ropes_graph|clio_reach\.sweep|api\.sweep)\(|"
                        r"\[\s*[\"']sweep[\"']")
# tests of an otherwise quick file that a measurement of `make test-fast` found slow (the 25
# longest, 12-250 s each on 2 cores at a load average of 15), by "file::name" prefix, and the
# group each belongs to ("slow": a long test of one part, none of the groups above)
SLOW_TESTS = {
    "test_wall.py::test_a_flat_height_map_gives_the_reachable_set_of_the_plane_wall": "sweep",
    "test_plot_regions.py::test_sweep_warns_in_its_last_line": "sweep",
    "test_fatrop.py::test_compiled_fatrop_solvers_share_one_library": "compiled",
    "test_fatrop.py::test_a_damaged_fatrop_library_is_ignored": "compiled",
    "test_fatrop.py::test_a_damaged_fatrop_library_is_removed_with_a_notice": "compiled",
    "test_wall.py::test_refine_bisects_the_y_and_z_edges_of_a_one_x_box_grid": "sweep",
    "test_store.py::test_property_append_then_load_round_trips": "fuzz",
    "test_store.py::test_sigkill_at_a_random_moment": "faults",
    "test_store.py::test_write_killed_before_rename": "faults",
    "test_dispatch.py::test_follow_up_tasks_run_and_every_task_counts_once": "faults",
    "test_dispatch.py::test_an_interrupt_keeps_the_rows_planned": "faults",
    "test_robot_regression.py::test_single_rope_plans_are_the_stored_ones": "slow",
    "test_plots.py::test_cli_map_side_slices_write_files": "slow",
    "test_plots.py::test_cli_jump": "slow",
    "test_plots.py::test_same_data_same_bytes": "slow",
    "test_plots.py::test_overlay_draws_smooth_frontiers": "slow",
    "test_plot_regions.py::test_cli_new_plots_write_files": "slow",
    "test_plot_regions.py::test_grown_maps_titles_clear": "slow",
    "test_plot_regions.py::test_compare_draws_the_other_sweeps_frontier": "slow",
    "test_planner.py::test_shooting_and_collocation_plan_the_same_jumps": "slow",
    "test_planner.py::test_more_rk4_steps_per_interval_replay_closer": "slow",
    "test_fatrop.py::test_one_jump_outside_a_sweep_plans_with_ipopt_alone": "slow",
    "test_plan_ropes.py::test_plot_jump_draws_every_anchor_and_every_rope_force": "slow",
    "test_bad_input.py::test_issue13_bad_input_is_one_line_exit_2_and_writes_nothing[validate: 3 million": "slow",
    "test_bad_input.py::test_issue13_bad_input_is_one_line_exit_2_and_writes_nothing[plot: 3 million": "slow",
}


def _source(obj) -> str:
    try:
        return inspect.getsource(obj)
    except (OSError, TypeError):
        return ""


# quick tests of a slow group kept in `make test-fast`: the only quick test of a module there
# (`clio-reach compile`'s checks exit before compiling; the wall map's sweep is 6 targets)
QUICK_TESTS = ("test_compiled.py::test_clio_reach_compile_rejects_bad_input_in_one_line",
               "test_wall.py::test_the_wall_map_draws_targets_anchor_p0_outline_and_relief")


def _runs_a_sweep(item) -> bool:
    if SWEEP_CALL.search(_source(getattr(item, "function", None))):
        return True
    if SWEEP_FIXTURES & set(getattr(item, "fixturenames", ())):
        return True
    defs = getattr(getattr(item, "_fixtureinfo", None), "name2fixturedefs", {})
    return any(SWEEP_CALL.search(_source(d.func)) for fixturedefs in defs.values() for d in fixturedefs
               if d.baseid.startswith("tests"))


# How `make test` spreads the suite over its workers (--dist loadgroup --no-loadscope-reorder):
# a file is one unit of work, run whole by one worker (its module fixtures built once), except the
# SPLIT_FILES, whose tests are units of their own (they share nothing costly) and go one by one to
# whichever worker is free.  The units are handed out in collection order: FIRST_FILES (the
# longest units, from a measurement of `make test`: longest first, so that none starts last and
# leaves a worker alone at the end), the other files, then LAST_FILES (many short independent
# tests, which fill the workers' ends).
FIRST_FILES = ("test_compiled.py", "test_graph.py", "test_hostile_workers.py", "test_faults.py",
               "test_makefile.py", "test_fatrop.py", "test_hostile.py", "test_wall.py", "test_examples.py",
               "test_sweep.py")
LAST_FILES = ("test_bad_input.py", "test_support_matrix.py")
SPLIT_FILES = {"test_hostile_workers.py", "test_faults.py", "test_bad_input.py", "test_support_matrix.py"}


def _unit_order(item) -> int:
    name = item.path.name
    if name in FIRST_FILES:
        return FIRST_FILES.index(name)
    if name in LAST_FILES:
        return len(FIRST_FILES) + 1 + LAST_FILES.index(name)
    return len(FIRST_FILES)


def pytest_collection_modifyitems(config, items):
    items.sort(key=_unit_order)  # stable: every file's own order kept
    for item in items:
        name = item.path.name
        if name not in SPLIT_FILES:
            item.add_marker(pytest.mark.xdist_group(name))
        if f"{name}::{item.name}".startswith(QUICK_TESTS):
            continue
        for marker, files in MARKERS.items():
            if name in files:
                item.add_marker(marker)
        for prefix, marker in SLOW_TESTS.items():
            if f"{name}::{item.name}".startswith(prefix):
                item.add_marker(marker)
        if "sweep" not in item.keywords and _runs_a_sweep(item):
            item.add_marker("sweep")


@pytest.fixture(autouse=True, scope="session")
def _own_nlp_cache(tmp_path_factory):
    """The tests' own cache of compiled NLPs (clio_reach.jump.compiled), not the user's: a
    library in the cache serves every run of its NLP, so a test of the interpreted path must
    not find one there, and no test writes into the user's cache."""
    mp = pytest.MonkeyPatch()
    mp.setenv("CLIO_REACH_CACHE", str(tmp_path_factory.mktemp("nlp-cache")))
    # and no test compiles an NLP unless it asks to (tests/test_compiled.py): the default
    # compiled = true would compile dozens of them, in the background, across the run
    mp.setenv("CLIO_REACH_NO_COMPILE", "1")
    yield
    mp.undo()


@pytest.fixture(scope="session")
def facts():
    return tomllib.loads(FACTS_PATH.read_text())


SMALL_SWEEP = """
name = "small"
[ocp]
n_intervals = 30
[jump]
p0_m = [0.24, 0.0, -8.0]
[sweep]
mu = [0.7]
[sweep.grid]
x_m = [0.754, 1.508]
y_m = {{ start = 0.0, stop = 2.0, step = 0.5 }}
z_m = [-14.0, -18.0]
{extra}
"""


@pytest.fixture
def small_config(tmp_path):
    def make(extra: str = "", name="small.toml"):
        p = tmp_path / name
        p.write_text(SMALL_SWEEP.format(extra=extra))
        return p
    return make


@contextmanager
def alarm(seconds: int, what: str):
    """Fail (TimeoutError) instead of hanging the suite when a test runs past ``seconds``."""
    def expired(signum, frame):
        raise TimeoutError(f"{what}: a test ran for more than {seconds} s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
